"""Training DMVSNet and its ablation variants: settings with presets, the loop (single process or
DDP under torchrun), checkpoints with exact resume, metrics and TensorBoard output."""
from dmvsnet.training.config import PRESETS, TrainConfig
from dmvsnet.training.loop import Trainer, TrainResult, train

__all__ = ["TrainConfig", "PRESETS", "Trainer", "TrainResult", "train"]
