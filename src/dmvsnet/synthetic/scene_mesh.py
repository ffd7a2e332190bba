"""A scene's geometry and materials: all parts merged into one triangle soup with per-face part ids.

Part 0 is the ground (z = 0, facing up); parts 1.. are the objects. Vertex coordinates are rounded to
float32 values once here, so the ray caster (float32) and every float64 computation see the same surface.
"""
from __future__ import annotations

import functools
import logging
from dataclasses import dataclass
from typing import List, Sequence

import numpy as np

from dmvsnet.synthetic.lighting import LightCondition, light_conditions
from dmvsnet.synthetic.options import SynthOptions
from dmvsnet.synthetic.shapes import OBJECT_KINDS, Part, ground, make_object, normalised, place_objects
from dmvsnet.synthetic.textures import Texture, TextureBank, assign_textures, make_bank

logger = logging.getLogger(__name__)

# Every scene has a box, something round, a heightfield and a thin part; the rest is drawn at random.
_REQUIRED_KINDS = ("box", "sphere", "heightfield", "rod")
_EXTRA_KINDS = ("box", "sphere", "cylinder", "torus", "blob", "heightfield", "rod", "plate")


@dataclass
class SceneGeometry:
    """Merged scene surface.

    ``vertices`` (Nv, 3) float64 (float32-representable), ``faces`` (F, 3), ``normals`` (Nv, 3) unit
    shading normals, ``face_part`` (F,) index into ``parts``/``textures``; ``object_bounds`` (2, 3) min and
    max corner of the objects (ground excluded); ``lights`` the light conditions.
    """

    parts: List[Part]
    textures: List[Texture]
    bank: TextureBank
    lights: List[LightCondition]
    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    face_part: np.ndarray
    ground_size: float

    @property
    def ground_plane(self) -> np.ndarray:
        """(4,) plane [a, b, c, d] of the ground, a x + b y + c z + d = 0, positive above."""
        return np.array([0.0, 0.0, 1.0, 0.0])

    @property
    def object_bounds(self) -> np.ndarray:
        obj = self.vertices[self.faces[self.face_part > 0].ravel()]
        return np.stack([obj.min(axis=0), obj.max(axis=0)])

    @functools.cached_property
    def normals32(self) -> np.ndarray:
        return self.normals.astype(np.float32)

    @functools.cached_property
    def face_normals(self) -> np.ndarray:
        """(F, 3) unit geometric normals (face winding)."""
        tri = self.vertices[self.faces]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)

    @functools.cached_property
    def face_oriented(self) -> np.ndarray:
        """(F,) bool: the face belongs to an outward-wound part (invisible from behind)."""
        return np.array([p.oriented for p in self.parts])[self.face_part]

    @functools.cached_property
    def caster(self):
        from dmvsnet.synthetic.render import RayCaster

        return RayCaster(self.vertices, self.faces)

    @property
    def mesh(self):
        """The scene as a ``trimesh.Trimesh`` (unmerged vertices, shading normals attached)."""
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, vertex_normals=self.normals, process=False)


def merge_parts(parts: Sequence[Part]):
    """(vertices, faces, normals, face_part) of the parts concatenated."""
    offsets = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
    vertices = np.concatenate([p.vertices for p in parts]).astype(np.float32).astype(np.float64)
    faces = np.concatenate([p.faces + o for p, o in zip(parts, offsets)])
    normals = np.concatenate([p.normals for p in parts])
    face_part = np.concatenate([np.full(len(p.faces), i) for i, p in enumerate(parts)])
    return vertices, faces, normals, face_part


def choose_kinds(count: int, rng: np.random.Generator) -> List[str]:
    kinds = list(_REQUIRED_KINDS[:count])
    kinds += [str(k) for k in rng.choice(_EXTRA_KINDS, size=max(0, count - len(kinds)))]
    return kinds


def build_geometry(options: SynthOptions, rng: np.random.Generator,
                   user_parts: Sequence[Part] = ()) -> SceneGeometry:
    """Objects of varied shape (plus the user meshes, scaled to the object sizes) on the ground."""
    count = int(rng.integers(options.num_objects[0], options.num_objects[1] + 1))
    objects = []
    for kind in choose_kinds(count, rng):
        assert kind in OBJECT_KINDS
        size = float(rng.uniform(*options.object_size))
        objects.append(make_object(kind, size, rng, options.sphere_subdivisions))
    for part in user_parts:
        objects.append(normalised(part, float(rng.uniform(*options.object_size))))
    objects = place_objects(objects, options.placement_radius, rng)
    parts = [ground(options.ground_size)] + objects
    bank = make_bank(rng)
    # Weakly textured ground patches beside the objects, where the cameras see them.
    angles = rng.uniform(0, 2 * np.pi, 2)
    dist = options.placement_radius + rng.uniform(10.0, 40.0, 2)
    weak = [np.array([d * np.cos(a), d * np.sin(a), 0.0]) for a, d in zip(angles, dist)]
    textures = assign_textures(len(objects), bank, rng, weak)
    vertices, faces, normals, face_part = merge_parts(parts)
    logger.debug("scene: %s, %d triangles", ", ".join(p.kind for p in objects), len(faces))
    return SceneGeometry(parts, textures, bank, light_conditions(options.num_lights), vertices, faces,
                         normals, face_part, options.ground_size)


__all__ = ["SceneGeometry", "build_geometry", "merge_parts", "choose_kinds"]
