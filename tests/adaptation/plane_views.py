"""A hand-made scene for the adaptation's losses: a textured fronto-parallel plane at DEPTH seen by a
reference camera and a source camera ``baseline`` to its right (disparity ``F * baseline / DEPTH``)."""
import torch

from dmvsnet.geometry.homography import projection_matrix, source_from_reference

H, W, F, DEPTH = 32, 48, 40.0, 20.0


def intrinsic(scale: int = 1) -> torch.Tensor:
    """``(3, 3)`` at 1/``scale`` of the size."""
    return torch.tensor([[F / scale, 0, W / 2 / scale], [0, F / scale, H / 2 / scale], [0, 0, 1.0]])


def source_extrinsic(baseline: float) -> torch.Tensor:
    """``(4, 4)`` world-to-camera of the source (the reference's is the identity)."""
    src = torch.eye(4)
    src[0, 3] = -baseline
    return src


def source_matrix(baseline: float, scale: int = 1) -> torch.Tensor:
    """``(1, 4, 4)`` source-from-reference at 1/``scale`` of the size."""
    k = intrinsic(scale)[None]
    return source_from_reference(projection_matrix(k, source_extrinsic(baseline)[None]),
                                 projection_matrix(k, torch.eye(4)[None]))


def texture(width: int = W, shift: float = 0.0) -> torch.Tensor:
    """(1, 3, H, width) smooth texture (sines along x and y), moved left by ``shift`` pixels."""
    y, x = torch.meshgrid(torch.arange(H, dtype=torch.float32), torch.arange(width, dtype=torch.float32),
                          indexing="ij")
    x = x + shift
    channels = [0.5 + 0.4 * torch.sin(x / 3.1 + c) * torch.cos(y / 4.3 - c) for c in range(3)]
    return torch.stack(channels)[None]
