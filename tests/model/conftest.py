"""Shared inputs of the cost-volume tests: cameras with a wide baseline and smooth feature maps."""
import numpy as np
import pytest
import torch

from dmvsnet.geometry.homography import projection_matrix, source_from_reference


def make_cameras(views: int, h: int, w: int):
    """Source-from-reference matrices ``(1, 4, 4)`` of ``views - 1`` sources around a reference."""
    k = torch.tensor([[w * 0.9, 0, w / 2], [0, w * 0.9, h / 2], [0, 0, 1.0]])
    projs = []
    for i in range(views):
        a = 0.08 * i
        e = torch.eye(4)
        e[:3, :3] = torch.tensor([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]],
                                 dtype=torch.float32)
        e[0, 3] = -40.0 * i  # wide baseline: part of each hypothesis falls outside the source image
        projs.append(projection_matrix(k[None], e[None]))
    return [source_from_reference(p, projs[0]) for p in projs[1:]]


def smooth_features(c: int, h: int, w: int, gen: torch.Generator) -> torch.Tensor:
    # features vary smoothly, as CNN features do: position rounding then changes values little
    coarse = torch.randn(1, c, h // 4 + 1, w // 4 + 1, generator=gen)
    return torch.nn.functional.interpolate(coarse, size=(h, w), mode="bilinear", align_corners=True)



@pytest.fixture
def cameras():
    return make_cameras


@pytest.fixture
def features():
    return smooth_features
