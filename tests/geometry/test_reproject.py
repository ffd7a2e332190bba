"""warp_by_depth: the source image seen through a depth map, against shifts worked out by hand."""
import torch

from dmvsnet.geometry.homography import projection_matrix, source_from_reference
from dmvsnet.geometry.reproject import warp_by_depth

H, W, F = 24, 40, 30.0


def _pair(baseline: float):
    """source-from-reference (1, 4, 4) of a source camera ``baseline`` to the right of the reference."""
    k = torch.tensor([[[F, 0, W / 2], [0, F, H / 2], [0, 0, 1.0]]])
    ref, src = torch.eye(4)[None], torch.eye(4)[None].clone()
    src[0, 0, 3] = -baseline  # world-to-camera: the source centre sits at x = +baseline
    return source_from_reference(projection_matrix(k, src), projection_matrix(k, ref))


def test_same_camera_returns_the_image():
    image = torch.rand(1, 3, H, W)
    warped, valid = warp_by_depth(image, torch.full((1, H, W), 7.0), _pair(0.0))
    assert torch.allclose(warped, image, atol=1e-5) and bool(valid.all())


def test_a_plane_seen_from_a_shifted_camera_moves_by_its_disparity():
    depth = 15.0  # disparity F * b / d = 2 px for b = 1
    image = torch.rand(1, 3, H, W)
    warped, valid = warp_by_depth(image, torch.full((1, H, W), depth), _pair(1.0))
    # a reference pixel x lands at x - 2 in the source
    assert torch.allclose(warped[..., 2:], image[..., :-2], atol=1e-4)
    assert not bool(valid[..., :2].any()) and bool(valid[..., 2:].all())


def test_points_behind_the_source_camera_are_invalid():
    depth = torch.full((1, H, W), 5.0)
    depth[0, :, :10] = -5.0
    _, valid = warp_by_depth(torch.rand(1, 3, H, W), depth, _pair(0.5))
    assert not bool(valid[0, 0, :, :10].any())


def test_the_warp_is_differentiable_in_the_depth():
    depth = torch.full((1, H, W), 15.0, requires_grad=True)
    image = torch.linspace(0, 1, W).expand(1, 3, H, W).contiguous()  # a ramp: shifts change values
    warped, _ = warp_by_depth(image, depth, _pair(1.0))
    warped.sum().backward()
    assert depth.grad is not None and float(depth.grad.abs().sum()) > 0
