"""A classical reference for any calibrated pair of views: rectify, OpenCV's semi-global matching, and
the depth mapped back onto the reference view's own pixel grid.

The photo path's target is stated against StereoSGBM on the same photos; this gives SGBM the true
cameras (what a user with a calibrated rig would run), whatever the direction of the baseline:
``cv2.stereoRectify`` turns both views so that the baseline is the rectified x (or y) axis; the pair is
transposed or mirrored so that the source lies to the right of the reference, as SGBM expects; and each
reference pixel reads the rectified depth where its ray lands.
"""
from __future__ import annotations

from typing import Tuple

import cv2
import numpy as np

Camera = Tuple[np.ndarray, np.ndarray]  # (K (3, 3), world-to-camera extrinsic (4, 4))


def sgbm_disparity(left: np.ndarray, right: np.ndarray, min_disparity: int, num_disparities: int,
                   block: int = 5) -> np.ndarray:
    """Left disparity (H, W) float32 of a rectified pair by StereoSGBM (HH mode); NaN where it finds none.

    ``num_disparities`` is rounded up to a multiple of 16, as OpenCV requires. The smoothness penalties
    are those of OpenCV's stereo sample for 3 channels (8 and 32 x 3 x block^2), for grey images too.
    """
    num = max(16, -(-int(num_disparities) // 16) * 16)
    matcher = cv2.StereoSGBM_create(minDisparity=int(min_disparity), numDisparities=num, blockSize=block,
                                    P1=8 * 3 * block ** 2, P2=32 * 3 * block ** 2,
                                    disp12MaxDiff=1, uniquenessRatio=10, speckleWindowSize=100,
                                    speckleRange=2, mode=cv2.STEREO_SGBM_MODE_HH)
    disparity = matcher.compute(np.ascontiguousarray(left), np.ascontiguousarray(right)).astype(np.float32)
    disparity /= 16.0
    disparity[disparity < min_disparity] = np.nan  # (OpenCV marks a miss as min_disparity - 1)
    return disparity


def relative_pose(ref: Camera, src: Camera) -> Tuple[np.ndarray, np.ndarray]:
    """``(R, t)``: a point in the reference camera's frame to the source's, X_src = R X_ref + t."""
    e_ref, e_src = np.asarray(ref[1], np.float64), np.asarray(src[1], np.float64)
    r = e_src[:3, :3] @ e_ref[:3, :3].T
    return r, e_src[:3, 3] - r @ e_ref[:3, 3]


def sgbm_view_depth(ref_image: np.ndarray, src_image: np.ndarray, ref: Camera, src: Camera,
                    depth_range: Tuple[float, float], block: int = 5) -> np.ndarray:
    """Depth (H, W) float32 of the reference view by StereoSGBM on the rectified pair; 0 where none.

    Args:
        ref_image, src_image: ``(H, W, 3)`` uint8, the same size, without lens distortion.
        ref, src: ``(K, world-to-camera extrinsic)`` of each view, in the images' pixels.
        depth_range: ``(near, far)`` of the scene, which bounds the disparities searched.
    """
    h, w = ref_image.shape[:2]
    if ref_image.dtype != np.uint8 or src_image.dtype != np.uint8:
        raise ValueError(f"SGBM matches uint8 images, not {ref_image.dtype} and {src_image.dtype}")
    if src_image.shape[:2] != (h, w):
        raise ValueError(f"the views differ in size: {ref_image.shape[:2]} against {src_image.shape[:2]}")
    k_ref, k_src = (np.asarray(c[0], np.float64) for c in (ref, src))
    r, t = relative_pose(ref, src)
    none = np.zeros(5)  # (no lens distortion)

    def rectify(size):
        return cv2.stereoRectify(k_ref, none, k_src, none, (w, h), r, t.reshape(3, 1),
                                 flags=cv2.CALIB_ZERO_DISPARITY, alpha=1, newImageSize=size)[:4]

    # alpha=1 keeps every reference pixel, shrinking the views where the rectification turns them far;
    # the rectified size is then grown so that their resolution is the originals'
    p1 = rectify((w, h))[2]
    grow = max(1.0, float(k_ref[0, 0]) / p1[0, 0])
    size = (int(np.ceil(w * grow)), int(np.ceil(h * grow)))
    r1, r2, p1, p2 = rectify(size)
    maps = [cv2.initUndistortRectifyMap(k, none, rr, p, size, cv2.CV_32FC1)
            for k, rr, p in ((k_ref, r1, p1), (k_src, r2, p2))]
    left, right = (cv2.remap(img, mx, my, cv2.INTER_LINEAR)
                   for img, (mx, my) in zip((ref_image, src_image), maps))
    # where the rectified source holds no pixel of its photo: a match landing there is none
    seen = cv2.remap(np.ones((h, w), np.uint8), *maps[1], cv2.INTER_NEAREST) > 0
    vertical = abs(p2[1, 3]) > abs(p2[0, 3])
    shift = p2[1, 3] if vertical else p2[0, 3]  # -f * baseline where the source lies at +axis
    if vertical:
        left, right, seen = left.transpose(1, 0, 2), right.transpose(1, 0, 2), seen.T
    mirrored = shift > 0
    if mirrored:  # the source lies at -axis: mirror both so that it lies to the right
        left, right, seen = left[:, ::-1], right[:, ::-1], seen[:, ::-1]
    f_b = abs(shift)  # focal length times baseline (rectified pixels x scene units)
    near, far = depth_range
    d_lo, d_hi = f_b / far, f_b / near
    disparity = sgbm_disparity(left, right, int(np.floor(d_lo)), int(np.ceil(d_hi - np.floor(d_lo))) + 1,
                               block)
    rows, cols = np.nonzero(np.isfinite(disparity))
    match = np.rint(cols - disparity[rows, cols]).astype(np.int64)
    inside = (match >= 0) & (match < seen.shape[1])
    lost = ~inside
    lost[inside] = ~seen[rows[inside], match[inside]]
    disparity[rows[lost], cols[lost]] = np.nan
    if mirrored:
        disparity = disparity[:, ::-1]
    if vertical:
        disparity = disparity.T
    with np.errstate(divide="ignore", invalid="ignore"):
        z_rect = np.where(disparity > 0, f_b / disparity, 0).astype(np.float32)
    # each reference pixel's ray in the rectified frame, where it lands there, and the depth read there
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    rays = np.linalg.inv(k_ref) @ np.stack([u.ravel(), v.ravel(), np.ones(u.size)])
    turned = r1 @ rays
    landed = p1[:, :3] @ turned
    x = (landed[0] / landed[2]).reshape(h, w).astype(np.float32)
    y = (landed[1] / landed[2]).reshape(h, w).astype(np.float32)
    z = cv2.remap(z_rect, x, y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    # the rectified depth is along the turned axis; the reference's depth along its own (rays have z = 1)
    depth = z / turned[2].reshape(h, w)
    return np.where(z > 0, depth, 0).astype(np.float32)


__all__ = ["sgbm_disparity", "relative_pose", "sgbm_view_depth"]
