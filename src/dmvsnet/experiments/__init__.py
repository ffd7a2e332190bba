"""The paper's experiments on depth geometry: equal depth error in three geometries fused and evaluated
(section 3.2, Table 1) and the expected interpolation error of a cell (Appendix A)."""
