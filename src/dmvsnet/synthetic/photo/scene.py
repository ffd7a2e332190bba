"""Geometry, materials, lights and cameras of one photographic scene.

A closed room (floor, four walls, ceiling: every ray hits a surface, as in a photograph) holds objects
of varied shapes and sizes: boxes, spheres, cylinders, tori, displaced blobs, heightfield blocks,
thin rods and plates, some lifted off the floor and tilted so they occlude each other. Each surface
gets a crop of a real photograph, projected triplanarly. Lengths are in room units times the scene's
random ``scale``, so depth ranges vary by orders of magnitude between scenes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List

import numpy as np

from dmvsnet.synthetic.photo.bank import photo_bank, random_crop
from dmvsnet.synthetic.photo.options import PhotoOptions
from dmvsnet.synthetic.cameras import Camera, intrinsics, look_at
from dmvsnet.synthetic.scene_mesh import merge_parts
from dmvsnet.synthetic.render import RayCaster
from dmvsnet.synthetic.shapes import (Part, blob, box, cylinder, heightfield, place_objects, sphere,
                                           torus)

_KINDS = ("box", "sphere", "cylinder", "torus", "blob", "heightfield", "rod", "plate")
_KIND_WEIGHTS = np.array([3, 2, 2, 1, 2, 2, 2, 1], float)


@dataclass
class Material:
    """Albedo from ``photo`` (h, w, 3) projected triplanarly with ``texel`` units per texel and
    ``offsets`` (3, 2); ``tint`` (3,) and ``contrast`` change its colours (low contrast: weak texture);
    Blinn-Phong highlight of ``specular`` strength and ``shininess``."""

    photo: np.ndarray
    texel: float
    offsets: np.ndarray
    tint: np.ndarray
    contrast: float
    specular: float
    shininess: float


@dataclass
class PhotoScene:
    """Surface (``vertices`` (N, 3), ``faces`` (F, 3), shading ``normals`` (N, 3), ``face_part`` (F,)),
    one :class:`Material` per part, a key light (unit ``light_dir`` towards it, ``light`` (3,) colour
    intensity), ``ambient`` (3,), the ``cameras`` and the scene ``scale``."""

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    face_part: np.ndarray
    materials: List[Material]
    light_dir: np.ndarray
    light: np.ndarray
    ambient: np.ndarray
    cameras: List[Camera]
    layout: str
    scale: float

    @property
    def caster(self) -> RayCaster:
        if not hasattr(self, "_caster"):
            self._caster = RayCaster(self.vertices, self.faces)
        return self._caster


def _quad(kind: str, corners: np.ndarray, normal) -> Part:
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    return Part(kind, np.asarray(corners, float), faces, np.tile(np.asarray(normal, float), (4, 1)), False)


def room(half: float, height: float) -> List[Part]:
    """Floor (z = 0), ceiling and four walls of a square room, facing inwards."""
    h, z = half, height
    return [
        _quad("floor", [[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]], [0, 0, 1]),
        _quad("ceiling", [[-h, -h, z], [-h, h, z], [h, h, z], [h, -h, z]], [0, 0, -1]),
        _quad("wall", [[-h, -h, 0], [-h, h, 0], [-h, h, z], [-h, -h, z]], [1, 0, 0]),
        _quad("wall", [[h, -h, 0], [h, -h, z], [h, h, z], [h, h, 0]], [-1, 0, 0]),
        _quad("wall", [[-h, -h, 0], [-h, -h, z], [h, -h, z], [h, -h, 0]], [0, 1, 0]),
        _quad("wall", [[-h, h, 0], [h, h, 0], [h, h, z], [-h, h, z]], [0, -1, 0]),
    ]


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def random_object(rng: np.random.Generator) -> Part:
    """One object of a random kind with a log-uniform size between 0.15 and 1.6 room units."""
    kind = str(rng.choice(_KINDS, p=_KIND_WEIGHTS / _KIND_WEIGHTS.sum()))
    s = float(np.exp(rng.uniform(np.log(0.15), np.log(1.6))))
    u = lambda a, b: float(rng.uniform(a, b))  # noqa: E731
    if kind == "box":
        part = box((s * u(0.3, 1.0), s * u(0.3, 1.0), s * u(0.2, 1.0)))
    elif kind == "sphere":
        r = s * u(0.25, 0.5)
        part = sphere(r, 3).transformed(np.eye(3), [0.0, 0.0, r])
    elif kind == "cylinder":
        part = cylinder(s * u(0.1, 0.35), s * u(0.4, 1.2), segments=48)
    elif kind == "torus":
        major = s * u(0.3, 0.45)
        part = torus(major, major * u(0.1, 0.35), segments=48, rings=16)
    elif kind == "blob":
        part = blob(s * u(0.3, 0.45), rng, 3)
        part = part.transformed(np.eye(3), [0.0, 0.0, -part.vertices[:, 2].min()])
    elif kind == "heightfield":
        part = heightfield(s * u(0.8, 1.6), s * u(0.8, 1.6), s * u(0.05, 0.3), s * u(0.05, 0.2), rng)
    elif kind == "rod":  # thin structure: 1-4 % of its length across
        part = cylinder(s * u(0.01, 0.04), s * u(0.6, 1.5), segments=12)
    else:  # a thin standing sheet
        part = box((s * u(0.5, 1.0), s * u(0.02, 0.05), s * u(0.4, 0.9)))
    part.kind = kind
    if rng.uniform() < 0.3:  # tilted
        part = part.transformed(_rotation(rng.normal(size=3), u(0.2, 1.2)), np.zeros(3))
    return part


def random_material(rng: np.random.Generator, options: PhotoOptions, photos, footprint: float) -> Material:
    """A material whose texels span 0.5 to 4 pixels at the cameras' typical distance (``footprint``:
    room units per pixel there), so textures range from fine to coarse without aliasing badly."""
    photo = random_crop(photos[int(rng.integers(len(photos)))], rng)
    weak = rng.uniform() < 0.12
    return Material(photo=photo, texel=footprint * float(np.exp(rng.uniform(np.log(0.5), np.log(4.0)))),
                    offsets=rng.uniform(0, 4096, (3, 2)), tint=rng.uniform(0.75, 1.0, 3),
                    contrast=float(rng.uniform(0.05, 0.2) if weak else rng.uniform(0.7, 1.3)),
                    specular=float(rng.uniform(0, options.specular) * (rng.uniform() < 0.6)),
                    shininess=float(np.exp(rng.uniform(np.log(8), np.log(200)))))


def _view_count(options: PhotoOptions, layout: str, rng: np.random.Generator) -> int:
    return 2 if layout == "pair" else int(rng.integers(max(3, options.views[0]), options.views[1] + 1))


def make_cameras(layout: str, count: int, options: PhotoOptions, rng: np.random.Generator,
                 objects_radius: float, half: float, height: float) -> List[Camera]:
    """``count`` cameras of ``layout`` inside the room, outside the objects' circle (room units)."""
    h, w = options.height, options.width
    focal = float(rng.uniform(*options.focal))
    principal = tuple(rng.uniform(-0.02, 0.02, 2))
    K = intrinsics(h, w, focal, principal)
    dist = float(rng.uniform(objects_radius + 1.2, half - 0.3))
    azimuth = float(rng.uniform(0, 2 * np.pi))
    target = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(0.1, 0.8)])
    cams = []
    if layout == "orbit":
        elevation = math.radians(rng.uniform(8, 50))
        step = math.radians(rng.uniform(4, 15)) * (1 if rng.uniform() < 0.5 else -1)
        for i in range(count):
            a = azimuth + i * step
            e = elevation + math.radians(rng.uniform(-4, 4))
            eye = np.array([dist * math.cos(e) * math.cos(a), dist * math.cos(e) * math.sin(a),
                            min(dist * math.sin(e) + target[2], height - 0.2)])
            cams.append(Camera(K, look_at(eye, target, roll_deg=rng.uniform(-5, 5)), h, w))
        return cams
    eye0 = np.array([dist * math.cos(azimuth), dist * math.sin(azimuth),
                     rng.uniform(0.3, min(2.0, height - 0.3))])
    look = look_at(eye0, target + rng.normal(0, 0.3, 3), roll_deg=rng.uniform(-4, 4))
    right, down = look[0, :3], look[1, :3]
    depth_scale = np.linalg.norm(target - eye0)
    if layout == "pair":  # rectified: same rotation and intrinsics, baseline along the image rows
        baseline = depth_scale * rng.uniform(0.03, 0.15)
        for eye in (eye0, eye0 + baseline * right):
            E = look.copy()
            E[:3, 3] = -E[:3, :3] @ eye
            cams.append(Camera(K, E, h, w))
        return cams
    radius = depth_scale * rng.uniform(*options.baseline)
    for _ in range(count):
        r, phi = radius * math.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
        eye = eye0 + r * (math.cos(phi) * right + 0.6 * math.sin(phi) * down)
        aim = target + rng.normal(0, 0.05 * depth_scale, 3)
        cams.append(Camera(K, look_at(eye, aim, roll_deg=rng.uniform(-3, 3)), h, w))
    return cams


def _scaled(cam: Camera, scale: float) -> Camera:
    E = cam.extrinsic.copy()
    E[:3, 3] *= scale
    return Camera(cam.intrinsic, E, cam.height, cam.width)


def build_scene(options: PhotoOptions, rng: np.random.Generator) -> PhotoScene:
    """A random scene of ``options`` (see the module doc)."""
    _, photos = photo_bank(options.installed_photos)
    count = int(rng.integers(options.num_objects[0], options.num_objects[1] + 1))
    objects_radius = float(rng.uniform(1.2, 3.0))
    objects = place_objects([random_object(rng) for _ in range(count)], objects_radius, rng, tries=60)
    for i, part in enumerate(objects):
        if rng.uniform() < 0.25:  # lifted off the floor: floating occluders
            objects[i] = part.transformed(np.eye(3), [0.0, 0.0, float(rng.uniform(0.2, 1.5))])
    half = float(rng.uniform(objects_radius + 2.0, objects_radius + 7.0))
    height = float(rng.uniform(3.0, 7.0))
    parts = room(half, height) + objects
    layouts = options.layouts
    weights = np.asarray(options.layout_weights, float)
    layout = str(rng.choice(layouts, p=weights / weights.sum()))
    cameras = make_cameras(layout, _view_count(options, layout, rng), options, rng, objects_radius, half,
                           height)
    scale = float(np.exp(rng.uniform(np.log(options.scale[0]), np.log(options.scale[1]))))
    vertices, faces, normals, face_part = merge_parts(parts)
    vertices = (vertices * scale).astype(np.float32).astype(np.float64)
    centres = np.stack([c.center for c in cameras])
    footprint = float(np.median(np.linalg.norm(centres, axis=1))) / cameras[0].intrinsic[0, 0]
    materials = [random_material(rng, options, photos, footprint) for _ in parts]
    elevation, azimuth = math.radians(rng.uniform(25, 80)), rng.uniform(0, 2 * np.pi)
    light_dir = np.array([math.cos(elevation) * math.cos(azimuth), math.cos(elevation) * math.sin(azimuth),
                          math.sin(elevation)])
    warm = rng.uniform(0.85, 1.0, 3)
    light = warm / warm.max() * rng.uniform(0.5, 0.9)
    ambient = rng.uniform(0.25, 0.5) * rng.uniform(0.85, 1.0, 3)
    return PhotoScene(vertices, faces, normals, face_part, materials, light_dir, light, ambient,
                      [_scaled(c, scale) for c in cameras], layout, scale)


__all__ = ["Material", "PhotoScene", "room", "random_object", "random_material", "make_cameras",
           "build_scene"]
