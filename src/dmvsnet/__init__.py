"""dmvsnet: DMVSNet multi-view stereo with dual depths and saddle-shaped depth cells.

The API (:mod:`dmvsnet.api`) loads on first use, so ``import dmvsnet`` and the command line's
``--help`` stay fast: ``dmvsnet.load_model``, ``dmvsnet.predict``, ``dmvsnet.predict_folder``,
``dmvsnet.fuse``, ``dmvsnet.reconstruct``.
"""
from dmvsnet.errors import DMVSNetError, FormatError

__version__ = "0.1.0"
_API = ("Model", "Prediction", "load_model", "predict", "predict_folder", "fuse", "reconstruct")
__all__ = ["DMVSNetError", "FormatError", "__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        from dmvsnet import api
        return getattr(api, name)
    raise AttributeError(f"module 'dmvsnet' has no attribute {name!r}")
