"""The DMVSNet network and its parts."""
from dmvsnet.model.checkpoint import infer_options, load_network, save_checkpoint
from dmvsnet.model.dual_depth import (checkerboard_mask, checkerboard_select, depth_regression,
                                      dual_checkerboard_select, interval_confidence, min_select)
from dmvsnet.model.network import DMVSNet, DMVSNetOutput, StageOutput, count_parameters
from dmvsnet.model.options import PRESETS, VARIANTS, ModelOptions

__all__ = ["DMVSNet", "DMVSNetOutput", "StageOutput", "ModelOptions", "PRESETS", "VARIANTS",
           "count_parameters", "save_checkpoint", "load_network", "infer_options", "checkerboard_mask",
           "checkerboard_select", "depth_regression", "dual_checkerboard_select", "interval_confidence",
           "min_select"]
