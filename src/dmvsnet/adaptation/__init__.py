"""Self-supervised test-time adaptation: the network fine-tuned on a scene's own images (no ground
truth) before it predicts that scene's depth maps."""
from dmvsnet.adaptation.loop import AdaptResult, adapt_to_views
from dmvsnet.adaptation.options import AdaptOptions

__all__ = ["AdaptOptions", "AdaptResult", "adapt_to_views"]
