"""dmvsnet: DMVSNet multi-view stereo with dual depths and saddle-shaped depth cells."""
from dmvsnet.errors import DMVSNetError, FormatError

__version__ = "0.1.0"
__all__ = ["DMVSNetError", "FormatError", "__version__"]
