import numpy as np
import torch

from dmvsnet.geometry.camera import resized_intrinsics, scaled_intrinsics

K = np.array([[800.0, 0.5, 320.25], [0.0, 790.0, 240.75], [0.0, 0.0, 1.0]])


def _project(k: np.ndarray, point: np.ndarray) -> np.ndarray:
    p = k @ point
    return p[:2] / p[2]


def test_scaled_k_maps_the_scaled_pixel_of_a_point():
    point = np.array([0.3, -0.2, 2.5])  # camera frame
    x, y = _project(K, point)
    sx, sy = 0.5, 0.375
    np.testing.assert_allclose(_project(scaled_intrinsics(K, sx, sy), point), [sx * x, sy * y], rtol=1e-12)
    # enlarging too, and sy defaulting to sx
    np.testing.assert_allclose(_project(scaled_intrinsics(K, 3.0), point), [3 * x, 3 * y], rtol=1e-12)


def test_resized_intrinsics_take_the_size_ratios():
    got = resized_intrinsics(K, (480, 640), (240, 512))
    np.testing.assert_array_equal(got, scaled_intrinsics(K, 512 / 640, 240 / 480))
    assert got[2].tolist() == [0.0, 0.0, 1.0]


def test_copy_in_the_input_dtype_bit_identical_to_scaling_rows_in_place():
    k32 = K.astype(np.float32)
    before = k32.copy()
    want = k32.copy()
    want[:2] *= 0.7
    got = scaled_intrinsics(k32, 0.7)
    assert got.dtype == np.float32
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(k32, before)  # the input is untouched


def test_batched_tensor_matches_the_array():
    ks = np.stack([K, 2 * K]).astype(np.float32)[None]  # (1, 2, 3, 3)
    t = torch.from_numpy(ks)
    got = scaled_intrinsics(t, 0.25, 0.5)
    assert isinstance(got, torch.Tensor) and got.dtype == torch.float32
    np.testing.assert_array_equal(got.numpy(), scaled_intrinsics(ks, 0.25, 0.5))
    np.testing.assert_array_equal(t.numpy(), ks)
    # a power-of-two factor gives the quotient bit for bit (the network's stage scales)
    eighth = scaled_intrinsics(t, 1 / 8)
    np.testing.assert_array_equal(eighth[..., :2, :].numpy(), (t[..., :2, :] / 8).numpy())
