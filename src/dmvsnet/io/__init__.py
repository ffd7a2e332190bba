"""Readers and writers for the field's file formats (one module per format); each name loads its module
on first use (:mod:`dmvsnet.lazy`)."""
from dmvsnet.lazy import lazy_exports

_EXPORTS = {
    "atomic_dir": "atomic", "atomic_open": "atomic", "atomic_path": "atomic",
    "CamFile": "cams", "format_cam": "cams", "read_cam": "cams", "write_cam": "cams",
    "image_size": "images", "read_image": "images", "write_image": "images",
    "ViewPair": "pair", "read_pair": "pair", "write_pair": "pair",
    "read_pfm": "pfm", "read_pfm_with_scale": "pfm", "write_pfm": "pfm",
    "PointCloud": "ply", "read_ply": "ply", "write_ply": "ply",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = list(_EXPORTS)
