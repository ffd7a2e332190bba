"""Readers and writers for the field's file formats (one module per format)."""
from dmvsnet.io.atomic import atomic_dir, atomic_open, atomic_path
from dmvsnet.io.cams import CamFile, format_cam, read_cam, write_cam
from dmvsnet.io.images import image_size, read_image, write_image
from dmvsnet.io.pair import ViewPair, read_pair, write_pair
from dmvsnet.io.pfm import read_pfm, read_pfm_with_scale, write_pfm
from dmvsnet.io.ply import PointCloud, read_ply, write_ply

__all__ = [
    "atomic_dir", "atomic_open", "atomic_path", "CamFile", "format_cam", "read_cam", "write_cam",
    "image_size", "read_image", "write_image", "ViewPair", "read_pair", "write_pair", "read_pfm",
    "read_pfm_with_scale", "write_pfm", "PointCloud", "read_ply", "write_ply",
]
