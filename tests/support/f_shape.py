"""The viewer tests' flat, asymmetric "F" on the plane z = 5 (world up is +y): which points belong to
it, and the same F as a triangle mesh."""
import numpy as np

from dmvsnet.mesh import Mesh

GREEN = (40, 170, 60)


def in_f(x, y):
    """Whether points (x, y) of the plane z = 5 belong to the F."""
    return (x >= -1) & (x <= 1) & (y >= -1) & (y <= 1) & (
        (x < -0.5) | (y > 0.5) | ((y > -0.2) & (y < 0.2) & (x < 0.4)))


def f_grid_mesh(cell=0.05):
    """The F as a surface: the grid cells of the plane z = 5 whose centres lie in it, two triangles
    each, coloured :data:`GREEN` (unlike the cloud, so what is drawn tells which one)."""
    n = int(round(2 / cell))
    xs = np.linspace(-1, 1, n + 1)
    gx, gy = np.meshgrid(xs, xs, indexing="xy")
    vertices = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, 5.0)])
    cx, cy = np.meshgrid(xs[:-1] + cell / 2, xs[:-1] + cell / 2, indexing="xy")
    j, i = np.nonzero(in_f(cx, cy))  # (row = y index, column = x index)
    a = j * (n + 1) + i
    b, c, d = a + 1, a + n + 2, a + n + 1
    faces = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return Mesh(vertices, faces, np.tile(np.array([GREEN], np.uint8), (len(vertices), 1)))
