"""Fusion of depth maps into point clouds: vanilla and dynamic geometric consistency."""
from dmvsnet.fusion.fuse import FusionResult, fuse_scene, fuse_views
from dmvsnet.fusion.options import FUSION_PRESETS, FusionOptions
from dmvsnet.fusion.views import FusionView, ViewStore, load_view

__all__ = ["FusionOptions", "FUSION_PRESETS", "FusionView", "ViewStore", "load_view", "FusionResult",
           "fuse_views", "fuse_scene"]
