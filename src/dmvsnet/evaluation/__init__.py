"""Evaluation: the DTU and Tanks and Temples point-cloud protocols, depth-map metrics (including the
saddle-shaped / one-sided cell ratios) and pictures of depth maps."""
