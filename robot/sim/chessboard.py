"""Rendered chessboard image pairs from a known stereo camera (calibration tests).

A planar board seen by a pinhole camera is a homography of the board plane,
so each view is one ``cv2.warpPerspective`` of a high-resolution board
texture into a supersampled image, area-averaged down to the camera's
resolution (anti-aliasing), then blurred and given sensor noise. Poses are
random but keep the whole board (with its white margin) inside both
images. The ground truth (intrinsics, baseline, board poses, true corner
positions) comes back with the images.

Conventions: camera optical frame (x right, y down, z forward); the board
lies in its own z = 0 plane with the inner corners at ``(i * square,
j * square)``, i < cols, j < rows; the right camera centre is at
``(baseline, 0, 0)`` in the left camera frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

TEXELS_PER_SQUARE = 128
"""Board texture resolution: texels per chessboard square."""


@dataclass(frozen=True)
class StereoRigTruth:
    """The true stereo camera that rendered the pairs."""

    K: NDArray[np.float64]
    """Intrinsics (3, 3) of both cameras, pixels."""
    width: int
    height: int
    baseline: float
    """Distance between the camera centres, m."""
    R: NDArray[np.float64]
    """Rotation (3, 3) of the right camera: x_right = R @ x_left + T."""
    T: NDArray[np.float64]
    """Translation (3,) of the right camera, m (= -R @ (baseline, 0, 0))."""


@dataclass(frozen=True)
class ChessboardPair:
    """One rendered stereo view of the board."""

    left: NDArray[np.uint8]
    """Left grey image (H, W)."""
    right: NDArray[np.uint8]
    """Right grey image (H, W)."""
    board_to_left: NDArray[np.float64]
    """4x4 pose of the board in the left camera frame."""
    corners_left: NDArray[np.float64]
    """True inner-corner pixels (rows*cols, 2) in the left image."""
    corners_right: NDArray[np.float64]
    """True inner-corner pixels (rows*cols, 2) in the right image."""


def board_corners(board: tuple[int, int], square: float) -> NDArray[np.float64]:
    """Inner corners (cols*rows, 3) on the board plane, row-major, metres."""
    cols, rows = board
    jj, ii = np.mgrid[0:rows, 0:cols]
    return np.stack([ii.ravel() * square, jj.ravel() * square, np.zeros(cols * rows)], axis=-1)


def _rot(rx: float, ry: float, rz: float) -> NDArray[np.float64]:
    r, _ = cv2.Rodrigues(np.array([rx, ry, rz], dtype=np.float64))
    return r


def _texture(board: tuple[int, int]) -> NDArray[np.uint8]:
    """Board texture: (cols+1) x (rows+1) squares inside a one-square white margin."""
    cols, rows = board
    n = TEXELS_PER_SQUARE
    sq_x, sq_y = cols + 1, rows + 1
    yy, xx = np.mgrid[0 : sq_y * n, 0 : sq_x * n]
    black = ((xx // n + yy // n) % 2) == 0
    inner = np.where(black, 0, 255).astype(np.uint8)
    return cv2.copyMakeBorder(inner, n, n, n, n, cv2.BORDER_CONSTANT, value=255)


def _outline(board: tuple[int, int], square: float) -> NDArray[np.float64]:
    """Outer corners (4, 3) of the board including its white margin, metres."""
    cols, rows = board
    lo_x, lo_y = -2 * square, -2 * square
    hi_x, hi_y = (cols + 1) * square, (rows + 1) * square
    return np.array([[lo_x, lo_y, 0], [hi_x, lo_y, 0], [hi_x, hi_y, 0], [lo_x, hi_y, 0]], float)


def _project(
    K: NDArray[np.float64], R: NDArray[np.float64], t: NDArray[np.float64], pts: NDArray[np.float64]
) -> NDArray[np.float64]:
    cam = pts @ R.T + t
    uv = cam @ K.T
    return uv[:, :2] / uv[:, 2:3]


def render_view(
    K: NDArray[np.float64],
    size: tuple[int, int],
    R: NDArray[np.float64],
    t: NDArray[np.float64],
    board: tuple[int, int],
    square: float,
    rng: np.random.Generator,
    *,
    blur_sigma: float = 0.6,
    noise_sigma: float = 2.0,
    supersample: int = 4,
) -> NDArray[np.uint8]:
    """Grey image (H, W) of the board at pose (R, t) in this camera's frame."""
    w, h = size
    n = TEXELS_PER_SQUARE
    tex = _texture(board)
    # Texel centre (u, v) -> board plane point (X, Y, 1), metres.
    a = np.array(
        [
            [square / n, 0.0, -2 * square + 0.5 * square / n],
            [0.0, square / n, -2 * square + 0.5 * square / n],
            [0.0, 0.0, 1.0],
        ]
    )
    plane_to_image = K @ np.column_stack([R[:, 0], R[:, 1], t])
    ss = supersample
    fine = np.array([[ss, 0.0, (ss - 1) / 2.0], [0.0, ss, (ss - 1) / 2.0], [0.0, 0.0, 1.0]])
    hmat = fine @ plane_to_image @ a
    background = float(rng.uniform(70, 140))
    warped = cv2.warpPerspective(
        tex.astype(np.float32),
        hmat,
        (w * ss, h * ss),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=background,
    )
    img = cv2.resize(warped, (w, h), interpolation=cv2.INTER_AREA)
    # Uneven lighting and contrast: a gentle gain ramp across the image.
    gain = rng.uniform(0.75, 1.0) + rng.uniform(-0.1, 0.1) * np.linspace(-1, 1, w)[None, :]
    img = img * gain + rng.uniform(0, 20)
    if blur_sigma > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_sigma)
    img = img + rng.normal(0.0, noise_sigma, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def random_board_pose(
    rng: np.random.Generator,
    truth: StereoRigTruth,
    board: tuple[int, int],
    square: float,
    *,
    distance: tuple[float, float] | None = None,
    max_tilt_deg: float = 35.0,
    margin: float = 10.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A board pose (R, t) in the left camera frame visible whole in both images."""
    k = truth.K
    cols, rows = board
    extent = math.hypot((cols + 3) * square, (rows + 3) * square)
    if distance is None:
        # The board's diagonal spans about 90% down to 55% of the image width.
        near = k[0, 0] * extent / (0.9 * truth.width)
        distance = (near, 1.6 * near)
    outline = _outline(board, square)
    centre = np.array([(cols - 1) * square / 2, (rows - 1) * square / 2, 0.0])
    for attempt in range(2000):
        tilt = math.radians(max_tilt_deg)
        r = _rot(rng.uniform(-tilt, tilt), rng.uniform(-tilt, tilt), rng.uniform(-0.35, 0.35))
        # Step back gradually when the range is too close for both cameras.
        z = rng.uniform(*distance) * (1.0 + attempt / 400.0)
        x = rng.uniform(-0.25, 0.25) * z * truth.width / k[0, 0] + truth.baseline / 2
        y = rng.uniform(-0.25, 0.25) * z * truth.height / k[1, 1]
        t = np.array([x, y, z]) - r @ centre
        ok = True
        for rc, tc in ((np.eye(3), np.zeros(3)), (truth.R, truth.T)):
            rr, tt = rc @ r, rc @ t + tc
            cam = outline @ rr.T + tt
            if np.any(cam[:, 2] < 0.05):
                ok = False
                break
            uv = _project(k, rr, tt, outline)
            if (
                uv.min() < margin
                or uv[:, 0].max() > truth.width - 1 - margin
                or uv[:, 1].max() > truth.height - 1 - margin
            ):
                ok = False
                break
        if ok:
            return r, t
    raise ValueError("random_board_pose: no pose keeps the board inside both images")


def make_rig(
    K: NDArray[np.float64],
    size: tuple[int, int],
    baseline: float,
    right_rotation_deg: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> StereoRigTruth:
    """A stereo rig: right camera ``baseline`` m along the left camera's +x."""
    r = _rot(*(math.radians(a) for a in right_rotation_deg))
    t = -r @ np.array([baseline, 0.0, 0.0])
    return StereoRigTruth(np.asarray(K, float), size[0], size[1], baseline, r, t)


def render_chessboard_pairs(
    rng: np.random.Generator,
    truth: StereoRigTruth,
    count: int,
    board: tuple[int, int] = (9, 6),
    square: float = 0.025,
    *,
    blur_sigma: float = 0.6,
    noise_sigma: float = 2.0,
    supersample: int = 4,
) -> list[ChessboardPair]:
    """``count`` stereo views of the board at random poses."""
    if count < 1:
        raise ValueError(f"render_chessboard_pairs: count must be >= 1, got {count}")
    corners = board_corners(board, square)
    size = (truth.width, truth.height)
    pairs = []
    for _ in range(count):
        r, t = random_board_pose(rng, truth, board, square)
        rr, tr = truth.R @ r, truth.R @ t + truth.T
        kw = {"blur_sigma": blur_sigma, "noise_sigma": noise_sigma, "supersample": supersample}
        left = render_view(truth.K, size, r, t, board, square, rng, **kw)
        right = render_view(truth.K, size, rr, tr, board, square, rng, **kw)
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = r, t
        pairs.append(
            ChessboardPair(
                left=left,
                right=right,
                board_to_left=pose,
                corners_left=_project(truth.K, r, t, corners),
                corners_right=_project(truth.K, rr, tr, corners),
            )
        )
    return pairs
