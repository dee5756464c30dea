"""Pictures of the stages' outputs: marks on camera images, colour maps, floor images.

Pure numpy/OpenCV, no viser: the stage layers in ``app.stage_layers`` send
what these functions return. Image coordinates are pixels with pixel
centres at integer positions (as the edge detector has them); floor images
follow the GridMap layout (row index along +y, column along +x).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

RGB = tuple[int, int, int]

# --------------------------------------------------------------------------- camera images

EDGE_RGB: RGB = (235, 235, 235)
"""Mark of an edge that found no partner."""
MARGINAL_RGB: RGB = (240, 60, 60)
"""Mark of an edge the matcher eliminated as marginal (seen in this image only)."""
BAND_RGB: RGB = (250, 215, 40)
"""Lines bounding the averaged horizon band."""
TICK_OUT = 7
"""A matched edge's tick reaches this far above and below the band, pixels."""
_SHIFT = 2
"""Fractional bits of the sub-pixel columns given to cv2.line (1/4 pixel)."""


def match_colours(u: NDArray[np.floating], width: int) -> NDArray[np.uint8]:
    """(N, 3) RGB colour of each match, a hue running with its reference column
    from red (left) to magenta (right): the same match gets the same colour
    on both images and in 3D."""
    u = np.asarray(u, dtype=np.float64).reshape(-1)
    if len(u) == 0:
        return np.zeros((0, 3), dtype=np.uint8)
    hue = np.clip(u / max(width - 1, 1), 0.0, 1.0) * 150.0  # OpenCV hue 0..179
    hsv = np.stack([hue, np.full_like(hue, 230.0), np.full_like(hue, 255.0)], axis=-1).astype(
        np.uint8
    )
    return cv2.cvtColor(hsv[None], cv2.COLOR_HSV2RGB)[0]


def _vline(
    img: NDArray[np.uint8], u: float, r0: int, r1: int, colour: tuple[int, ...], thickness: int = 1
) -> None:
    x = int(round(u * (1 << _SHIFT)))
    cv2.line(
        img,
        (x, r0 << _SHIFT),
        (x, r1 << _SHIFT),
        tuple(int(c) for c in colour),
        thickness,
        cv2.LINE_AA,
        _SHIFT,
    )


def draw_edge_marks(
    img: NDArray[np.uint8],
    band: tuple[int, int],
    positions: NDArray[np.floating],
    matched: NDArray[np.floating],
    colours: NDArray[np.uint8],
    marginal: NDArray[np.floating] | None = None,
) -> None:
    """Mark the edges of one image's horizon band, in place.

    ``img`` is (H, W, 3) RGB; ``band`` the averaged rows [r0, r1);
    ``positions`` (N,) every edge's sub-pixel column (a short white mark
    across the band); ``matched`` (M,) the columns of the matched edges in
    this image, drawn as ticks reaching past the band in ``colours`` (M, 3);
    ``marginal`` the columns of edges eliminated as marginal (red marks).
    """
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ValueError(f"draw_edge_marks: image must be (H, W, 3) uint8, got {img.shape}")
    h = img.shape[0]
    r0, r1 = int(band[0]), int(band[1]) - 1
    top, bottom = max(r0 - 1, 0), min(r1 + 1, h - 1)
    cv2.line(img, (0, top), (img.shape[1] - 1, top), BAND_RGB, 1)
    cv2.line(img, (0, bottom), (img.shape[1] - 1, bottom), BAND_RGB, 1)
    for u in np.asarray(positions, dtype=np.float64).reshape(-1):
        _vline(img, float(u), r0, r1, EDGE_RGB)
    if marginal is not None:
        for u in np.asarray(marginal, dtype=np.float64).reshape(-1):
            _vline(img, float(u), r0, r1, MARGINAL_RGB)
    lo, hi = max(r0 - TICK_OUT, 0), min(r1 + TICK_OUT, h - 1)
    for u, c in zip(np.asarray(matched, dtype=np.float64).reshape(-1), colours, strict=True):
        _vline(img, float(u), lo, hi, tuple(int(v) for v in c), 2)


def disparity_rgb(
    disparity: NDArray[np.floating], valid: NDArray[np.bool_], max_disparity: float
) -> NDArray[np.uint8]:
    """(H, W, 3) RGB picture of a disparity image: near (large disparity) red,
    far blue (OpenCV's turbo map over 0..``max_disparity``), invalid black."""
    d = np.asarray(disparity, dtype=np.float32)
    ok = np.asarray(valid, dtype=bool) & np.isfinite(d)
    scale = 255.0 / max(float(max_disparity), 1e-6)
    grey = np.clip(np.where(ok, d, 0.0) * scale, 0.0, 255.0).astype(np.uint8)
    rgb = cv2.cvtColor(cv2.applyColorMap(grey, cv2.COLORMAP_TURBO), cv2.COLOR_BGR2RGB)
    rgb[~ok] = 0
    return rgb


# --------------------------------------------------------------------------- floor images

FLOOR_MIN_PIXELS = 1024
"""Floor images are upsampled (np.repeat) to about this many pixels on the
long side: textures are filtered linearly, so big cells would blur."""
FLOOR_MAX_UPSAMPLE = 4
"""... but by at most this factor."""
FLOOR_MAX_CELLS = 2048
"""Grids larger than this on a side are pooled down (the most important class
of each block wins) so the PNG stays small."""
FLOOR_MARGIN_CELLS = 2
"""Cells kept around the region of interest when cropping."""

OCC_FREE_RGB: RGB = (236, 236, 236)
OCC_UNKNOWN_RGB: RGB = (140, 140, 150)
OCC_OCCUPIED_RGB: RGB = (25, 25, 35)
OCCUPANCY_PALETTE = np.array([OCC_UNKNOWN_RGB, OCC_FREE_RGB, OCC_OCCUPIED_RGB], dtype=np.uint8)
"""Colours of the occupancy classes 0 unknown, 1 free, 2 occupied."""

FREE_SPACE_PALETTE = np.array(
    [
        (0, 0, 0, 0),  # nothing known
        (120, 200, 140, 70),  # seen free once, eroded since
        (40, 200, 90, 150),  # merged free space
        (220, 50, 50, 200),  # solid evidence
        (250, 140, 0, 230),  # low obstacle seen in the floor band
    ],
    dtype=np.uint8,
)
"""RGBA of the free-space classes 0 none, 1 seen, 2 free, 3 obstacle, 4 low obstacle."""


@dataclass(frozen=True)
class GridPicture:
    """A grid drawn as an image lying on the floor of the grid's frame."""

    image: NDArray[np.uint8]
    """(h, w, C) RGB or RGBA; row index along +y, column along +x."""
    width: float
    """Size along x, m."""
    height: float
    """Size along y, m."""
    center: tuple[float, float]
    """Centre of the image in the grid's frame, m."""
    cells: tuple[int, int, int, int]
    """Cropped cell window [r0, c0, r1, c1) of the grid."""


def _pool_max(classes: NDArray[np.uint8], factor: int) -> NDArray[np.uint8]:
    h, w = classes.shape
    hp, wp = -(-h // factor) * factor, -(-w // factor) * factor
    padded = np.zeros((hp, wp), dtype=classes.dtype)
    padded[:h, :w] = classes
    return padded.reshape(hp // factor, factor, wp // factor, factor).max(axis=(1, 3))


def grid_picture(
    classes: NDArray[np.uint8],
    palette: NDArray[np.uint8],
    origin: tuple[float, float],
    resolution: float,
    interest: NDArray[np.bool_],
) -> GridPicture | None:
    """The cells of ``interest`` (and a margin) of a class raster as a floor image.

    ``classes`` (H, W) holds small class numbers, higher = more important
    (kept when a large grid is pooled down); ``palette`` (K, C) their
    colours; the cell (i, j) has its lower-left corner at ``origin + (j, i) *
    resolution``. Returns None when nothing is of interest.
    """
    classes = np.asarray(classes)
    mask = np.asarray(interest, dtype=bool)
    if classes.ndim != 2 or mask.shape != classes.shape:
        raise ValueError(
            f"grid_picture: classes and interest must be the same 2D shape, "
            f"got {classes.shape} and {mask.shape}"
        )
    rows = np.flatnonzero(mask.any(axis=1))
    if len(rows) == 0:
        return None
    cols = np.flatnonzero(mask.any(axis=0))
    h, w = classes.shape
    m = FLOOR_MARGIN_CELLS
    r0, r1 = max(int(rows[0]) - m, 0), min(int(rows[-1]) + 1 + m, h)
    c0, c1 = max(int(cols[0]) - m, 0), min(int(cols[-1]) + 1 + m, w)
    crop = classes[r0:r1, c0:c1].astype(np.uint8)
    pool = math.ceil(max(crop.shape) / FLOOR_MAX_CELLS)
    if pool > 1:
        crop = _pool_max(crop, pool)
    image = np.asarray(palette, dtype=np.uint8)[np.minimum(crop, len(palette) - 1)]
    k = int(min(max(FLOOR_MIN_PIXELS // max(crop.shape), 1), FLOOR_MAX_UPSAMPLE))
    if k > 1:
        image = np.repeat(np.repeat(image, k, axis=0), k, axis=1)
    width = (c1 - c0) * resolution
    height = (r1 - r0) * resolution
    cx = origin[0] + c0 * resolution + width / 2.0
    cy = origin[1] + r0 * resolution + height / 2.0
    return GridPicture(
        image=np.ascontiguousarray(image),
        width=width,
        height=height,
        center=(cx, cy),
        cells=(r0, c0, r1, c1),
    )


def occupancy_classes(free: NDArray[np.bool_], occupied: NDArray[np.bool_]) -> NDArray[np.uint8]:
    """(H, W) 0 unknown, 1 free, 2 occupied."""
    out = np.zeros(np.shape(free), dtype=np.uint8)
    out[np.asarray(free, dtype=bool)] = 1
    out[np.asarray(occupied, dtype=bool)] = 2
    return out


def free_space_classes(
    seen: NDArray[np.bool_],
    free: NDArray[np.bool_],
    obstacle: NDArray[np.bool_],
    low: NDArray[np.bool_] | None = None,
) -> NDArray[np.uint8]:
    """(H, W) 0 nothing, 1 seen only, 2 merged free space, 3 solid evidence,
    4 low obstacle (when ``low`` is given)."""
    out = np.zeros(np.shape(free), dtype=np.uint8)
    out[np.asarray(seen, dtype=bool)] = 1
    out[np.asarray(free, dtype=bool)] = 2
    out[np.asarray(obstacle, dtype=bool)] = 3
    if low is not None:
        out[np.asarray(low, dtype=bool)] = 4
    return out


# --------------------------------------------------------------------------- geometry


def yaw_quaternions(yaw: NDArray[np.floating]) -> NDArray[np.float32]:
    """(K, 4) quaternions (w, x, y, z) of rotations about +z by ``yaw`` (K,)."""
    half = 0.5 * np.asarray(yaw, dtype=np.float64).reshape(-1)
    z = np.zeros_like(half)
    return np.stack([np.cos(half), z, z, np.sin(half)], axis=-1).astype(np.float32)


def segment_boxes(
    start: NDArray[np.floating],
    end: NDArray[np.floating],
    thickness: float,
    z0: float,
    z1: float,
    min_length: float = 0.02,
) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.float32]]:
    """Boxes standing on floor segments: centres (K, 3), quaternions (K, 4) and
    extents (K, 3) (length, ``thickness``, height) for a unit box, metres."""
    a = np.asarray(start, dtype=np.float64).reshape(-1, 2)
    b = np.asarray(end, dtype=np.float64).reshape(-1, 2)
    d = b - a
    length = np.maximum(np.hypot(d[:, 0], d[:, 1]), min_length)
    mid = 0.5 * (a + b)
    centres = np.column_stack([mid, np.full(len(a), 0.5 * (z0 + z1))]).astype(np.float32)
    extents = np.column_stack(
        [length, np.full(len(a), thickness), np.full(len(a), z1 - z0)]
    ).astype(np.float32)
    return centres, yaw_quaternions(np.arctan2(d[:, 1], d[:, 0])), extents


def segments_3d(ends: NDArray[np.floating], z: float) -> NDArray[np.float32]:
    """(K, 2, 3) line segments at height ``z`` from floor segments (K, 2, 2)."""
    e = np.asarray(ends, dtype=np.float64).reshape(-1, 2, 2)
    return np.concatenate([e, np.full((len(e), 2, 1), z)], axis=2).astype(np.float32)


def polyline_segments(xy: NDArray[np.floating], z: float, closed: bool) -> NDArray[np.float32]:
    """(K, 2, 3) segments through the points (N, 2) at height ``z``; ``closed``
    joins the last point to the first."""
    p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if len(p) < 2:
        return np.zeros((0, 2, 3), dtype=np.float32)
    nxt = np.roll(p, -1, axis=0) if closed else p[1:]
    cur = p if closed else p[:-1]
    return segments_3d(np.stack([cur, nxt], axis=1), z)


def extend_segments(ends: NDArray[np.floating], by: float) -> NDArray[np.float64]:
    """Floor segments (K, 2, 2) lengthened by ``by`` metres at both ends."""
    e = np.asarray(ends, dtype=np.float64).reshape(-1, 2, 2)
    d = e[:, 1] - e[:, 0]
    n = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)[:, None]
    u = d / n
    return np.stack([e[:, 0] - by * u, e[:, 1] + by * u], axis=1)


def command_arc(v: float, w: float, horizon: float, n: int = 24) -> NDArray[np.float64]:
    """(n + 1, 2) robot-frame points of the path that holding body velocity
    (``v`` m/s, ``w`` rad/s) for ``horizon`` seconds drives, from the origin."""
    t = np.linspace(0.0, horizon, n + 1)
    theta = w * t
    if abs(w) < 1e-6:
        return np.column_stack([v * t, np.zeros_like(t)])
    r = v / w
    return np.column_stack([r * np.sin(theta), r * (1.0 - np.cos(theta))])


def turn_arc(w: float, horizon: float, radius: float, n: int = 24) -> NDArray[np.float64]:
    """(n + 1, 2) robot-frame points of an arc of ``radius`` from straight ahead
    through the angle a turn on the spot at ``w`` rad/s covers in ``horizon``
    seconds (at most 1.5 turns): how a rotation in place is drawn."""
    sweep = float(np.clip(w * horizon, -3.0 * math.pi, 3.0 * math.pi))
    a = np.linspace(0.0, sweep, n + 1)
    return np.column_stack([radius * np.cos(a), radius * np.sin(a)])


def ring_segments(radius: float, z: float, n: int = 32) -> NDArray[np.float32]:
    """(n, 2, 3) segments of a circle of ``radius`` around the origin at height ``z``."""
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return polyline_segments(np.column_stack([radius * np.cos(a), radius * np.sin(a)]), z, True)
