"""Running the network over scenes (``dmvsnet predict``)."""
from dmvsnet.inference.options import PREDICT_PRESETS, PredictOptions
from dmvsnet.inference.runner import SceneResult, list_scenes, predict_scene

__all__ = ["PredictOptions", "PREDICT_PRESETS", "SceneResult", "list_scenes", "predict_scene"]
