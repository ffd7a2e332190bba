"""What the training datasets share: scan lists, up-front file checks, per-stage ground truth, and the
sample layout the training loop reads.

A training sample is a dict::

    images      (V, 3, H, W) float32 in [0, 1], view 0 the reference
    intrinsics  (V, 3, 3) float32 at image resolution (H, W)
    extrinsics  (V, 4, 4) float32 world-to-camera
    planes      (N,) float32 plane-sweep depths of the reference view
    depth       [ (H/4, W/4), (H/2, W/2), (H, W) ] float32 ground truth per stage, coarse first
    mask        [ same shapes ] float32, 1 where the ground truth is valid
    id          str naming the sample (scan, light, view), for error messages
"""
from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Dict, Iterable, List, Optional, Sequence, Tuple, Union

import cv2
import numpy as np
from PIL import Image, UnidentifiedImageError
from torch.utils.data import Dataset

from dmvsnet.data.augment import Augmentation
from dmvsnet.errors import DMVSNetError, FormatError, PathLike
from dmvsnet.io import image_size, read_image

logger = logging.getLogger(__name__)

LISTS_DIR = Path(__file__).resolve().parent / "lists"
NUM_STAGES = 3

ListSpec = Union[str, "os.PathLike[str]", Sequence[str]]


def packaged_lists(dataset: str) -> List[str]:
    """Names of the scan lists shipped for ``dataset`` (``dtu``: train, val, test; ``blendedmvs``:
    train, val)."""
    folder = LISTS_DIR / dataset
    return sorted(p.stem for p in folder.glob("*.txt")) if folder.is_dir() else []


def read_scan_list(spec: ListSpec, dataset: str, available: Optional[Sequence[str]] = None) -> List[str]:
    """The scan names of a list.

    ``spec`` is a sequence of names, a text file (one name per line), the name of a packaged list of
    ``dataset`` (e.g. ``train``), or ``all`` for every scan in ``available`` (the data folder's scans).

    Raises:
        DMVSNetError: unknown list or an empty one.
    """
    if isinstance(spec, (list, tuple)):
        names, where = [str(s) for s in spec], "the scan list"
    else:
        text = os.fspath(spec)
        if text == "all":
            if available is None:
                raise DMVSNetError("the scan list 'all' needs a data folder to list")
            names, where = list(available), "the data folder's scans"
        else:
            path = Path(text)
            if not path.is_file() and (LISTS_DIR / dataset / f"{text}.txt").is_file():
                path = LISTS_DIR / dataset / f"{text}.txt"
            if not path.is_file():
                raise DMVSNetError(f"scan list {text!r} is neither a file nor one of the packaged {dataset} "
                                   f"lists {packaged_lists(dataset)} nor 'all'")
            try:
                names = [ln.strip() for ln in path.read_text().splitlines()]
            except (OSError, UnicodeDecodeError) as e:
                raise FormatError(path, f"cannot read the scan list: {e}") from None
            where = str(path)
    names = [n for n in names if n and not n.startswith("#")]
    if not names:
        raise DMVSNetError(f"{where}: the scan list is empty")
    return names


def require_files(paths: Iterable[Path], what: str) -> None:
    """Raise a FormatError naming the first of ``paths`` that is not a file."""
    for p in paths:
        if not p.is_file():
            raise FormatError(p, f"{what} not found")


def stage_maps(full: np.ndarray, num_stages: int = NUM_STAGES) -> List[np.ndarray]:
    """Nearest-neighbour pyramid of an ``(H, W)`` map for the cascade: ``[1/4, 1/2, 1]`` (coarse first)."""
    h, w = full.shape
    out = []
    for s in range(num_stages):
        scale = 2 ** (num_stages - 1 - s)
        out.append(full if scale == 1 else
                   cv2.resize(full, (w // scale, h // scale), interpolation=cv2.INTER_NEAREST))
    return out


def read_mask_image(path: PathLike, threshold: float = 10) -> np.ndarray:
    """A visibility image (e.g. DTU ``depth_visual_NNNN.png``) as a float32 0/1 mask: 1 where > threshold
    (any channel of a colour image)."""
    try:
        with Image.open(path) as img:
            arr = np.array(img, dtype=np.float32)
    except FileNotFoundError:
        raise FormatError(path, "mask image not found") from None
    except (UnidentifiedImageError, OSError, SyntaxError) as e:
        raise FormatError(path, f"not a readable image: {e}") from None
    mask = arr > threshold
    if mask.ndim == 3:
        mask = mask.any(axis=2)
    return mask.astype(np.float32)


def make_sample(images: Sequence[np.ndarray], intrinsics: Sequence[np.ndarray],
                extrinsics: Sequence[np.ndarray], planes: np.ndarray, depth: np.ndarray, mask: np.ndarray,
                sample_id: str) -> Dict:
    """Assemble a training sample (see the module doc) from per-view ``(H, W, 3)`` images and 3x3 / 4x4
    cameras, and the reference view's full-resolution ``(H, W)`` depth and mask."""
    imgs = np.stack([np.ascontiguousarray(im.transpose(2, 0, 1)) for im in images]).astype(np.float32)
    if depth.shape != imgs.shape[2:] or mask.shape != depth.shape:
        raise DMVSNetError(f"{sample_id}: depth {depth.shape} / mask {mask.shape} do not match the images "
                           f"{imgs.shape[2:]}")
    return {"images": imgs, "intrinsics": np.stack(intrinsics).astype(np.float32),
            "extrinsics": np.stack(extrinsics).astype(np.float32), "planes": planes.astype(np.float32),
            "depth": [d.astype(np.float32) for d in stage_maps(depth)],
            "mask": [m.astype(np.float32) for m in stage_maps(mask)], "id": sample_id}


def common_image_size(paths: Iterable[Path], what: str = "scans") -> Tuple[int, int]:
    """``(H, W)`` shared by the images ``paths`` (one per scan); both sides must be multiples of 32."""
    shape = None
    for path in paths:
        size = image_size(path)
        if size[0] % 32 or size[1] % 32:
            raise FormatError(path, f"image is {size[1]}x{size[0]}; training needs both sides multiples "
                                    "of 32")
        if shape is not None and size != shape:
            raise FormatError(path, f"image is {size[1]}x{size[0]}, other {what}' are {shape[1]}x{shape[0]}")
        shape = size
    if shape is None:
        raise DMVSNetError(f"no {what} to read")
    return shape


class TrainDataset(Dataset):
    """Base of the training datasets: the epoch (for reproducible augmentation) and the per-sample
    random generator, seeded by (seed, epoch, index) so a resumed run draws the same augmentations."""

    def __init__(self, augmentation: Optional[Augmentation] = None, seed: int = 0):
        self.augmentation = augmentation
        self.seed = int(seed)
        self.epoch = 0
        self.metas: list = []
        self.image_shape: Tuple[int, int] = (0, 0)

    def __len__(self) -> int:
        return len(self.metas)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def rng(self, index: int) -> np.random.Generator:
        return np.random.default_rng([self.seed, self.epoch, int(index)])

    def load_image(self, path: Path, rng: np.random.Generator) -> np.ndarray:
        """A view's image, checked against the dataset's size, augmented if enabled."""
        image = read_image(path)
        if image.shape[:2] != self.image_shape:
            raise FormatError(path, f"image is {image.shape[1]}x{image.shape[0]}, expected "
                                    f"{self.image_shape[1]}x{self.image_shape[0]}")
        return image if self.augmentation is None else self.augmentation(image, rng)


__all__ = ["LISTS_DIR", "NUM_STAGES", "packaged_lists", "read_scan_list", "require_files", "stage_maps",
           "read_mask_image", "make_sample", "common_image_size", "TrainDataset"]
