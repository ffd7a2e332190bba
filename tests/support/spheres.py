"""Points spread evenly on a sphere with outward normals and two colours: a cloud whose surface is known."""
import numpy as np

from dmvsnet.io.ply import PointCloud


def sphere_cloud(n=2000, seed=0, radius=1.0):
    """``n`` points on a sphere of ``radius`` (a Fibonacci spiral, turned by ``seed``): outward unit normals,
    red where z > 0 and blue below."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = np.pi * (1 + 5 ** 0.5) * i + seed
    normals = np.c_[np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z]
    colors = np.where(normals[:, 2:] > 0, [[255, 0, 0]], [[0, 0, 255]]).astype(np.uint8)
    return PointCloud(radius * normals, colors, normals)
