"""Dense multi-baseline stereo (Jose's Triclops, after Okutomi and Kanade 1993).

For every pixel of the reference image the matcher compares a small window
against the right image along the row and against the top image along the
column, on one common disparity axis: a point at right-pair disparity ``d``
appears at column ``u - d`` in the right image and at row
``v + d * top_ratio`` in the top image (:class:`robot.core.camera.TrinocularHead`).
The two cost curves are summed before the minimum is taken, so an erroneous
minimum of one pair (a repeated texture along the row, a horizontal edge) is
outvoted by the other pair. Without a top image the same code is plain
two-camera stereo.

Stages (integer arithmetic throughout, so two backends agree bit for bit):

1. Pixel costs. Per pair and disparity, the truncated absolute difference of
   the grey levels plus the absolute difference of the clipped Sobel
   derivative along the pair's epipolar direction (x for the right pair, y for
   the top pair); the derivative term makes the cost insensitive to a grey
   offset between the cameras. Where one pair's match leaves its image the
   other pair's cost counts twice (the sum runs over the baselines that see
   the point); where neither sees it the cost is the largest possible.
2. Window sums (SAD over ``window`` x ``window``, borders replicated): the
   Okutomi-Kanade SSSD-in-inverse-distance with absolute differences.
3. Semi-global aggregation (Hirschmueller 2008) along three scanline paths,
   left-to-right, right-to-left and top-to-bottom, with penalties ``p1`` for a
   one-pixel disparity change and ``p2`` for a larger jump (per camera pair).
   The three paths run in one top-down sweep with row buffers only (like
   OpenCV's 3-way mode); on the Middlebury sets they measured better than five
   or eight paths. The image is cut into ``strips`` horizontal strips matched
   in parallel threads, each top-down path warmed up over ``strip_overlap``
   rows above its strip.
4. Winner-takes-all; sub-pixel refinement by a parabola or an equiangular
   (V) fit through the window costs at the winner and its neighbours (the
   aggregated costs where the window costs have no minimum there); and
   invalidation: no clear minimum (``uniqueness``), left-right inconsistency
   (the right image's disparities come from the same aggregated costs, the
   check tolerates ``lr_max_diff`` px at either neighbour of the sub-pixel
   match), low texture along the epipolar direction(s) unless the match is
   confident, and speckles (``cv2.filterSpeckles``).

The sweep is compiled with numba when it is installed: the quality bars
need the SGM sweep, and as numpy steps over 240 rows and 320 columns it costs
about 50 times more (0.8 s against 15 ms for a 320x240 triple with 64
disparities). Without numba a vectorised numpy implementation computes the
same integers bit for bit, only slower.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from robot.core.camera import TrinocularHead
from robot.core.config import DenseStereoConfig
from robot.core.errors import ConfigError
from robot.core.jit import AVAILABLE as JIT_AVAILABLE
from robot.core.jit import jit, jit_inline
from robot.core.messages import SensorFrames

Backend = Literal["auto", "numba", "numpy"]

VALID = 0
"""Invalidation code: the pixel has a disparity."""
LOW_TEXTURE = 1
"""Invalidation code: too little texture along the epipolar direction(s)."""
AMBIGUOUS = 2
"""Invalidation code: no clear minimum (second-best cost too close)."""
INCONSISTENT = 3
"""Invalidation code: the left-right consistency check failed (occlusion, mismatch)."""
SPECKLE = 4
"""Invalidation code: part of a small isolated blob of disparities."""

FLAT_FRACTION = 0.25
"""A window with less texture than this fraction of texture_threshold is flat:
invalid whatever its confidence (border effects can make a flat curve look sure)."""

_TOP_WEIGHT_BITS = 8
"""Fixed-point precision of the top image's sub-row interpolation weights."""


# --------------------------------------------------------------------------- parameters


@dataclass(frozen=True)
class StereoParams:
    """Matcher settings in pixel and grey-level units (see DenseStereoConfig)."""

    num_disparities: int
    """Disparities searched, 0 .. num_disparities - 1, pixels (right pair)."""
    window: int
    """Side of the square SAD window, pixels (odd)."""
    intensity_truncation: int
    """Cap of a pixel's grey-level absolute difference, grey levels."""
    gradient_cap: int
    """Clip of the Sobel derivative before its absolute difference, grey levels; 0 = off."""
    p1: int
    """SGM penalty for a 1 px disparity change between neighbours, per camera pair."""
    p2: int
    """SGM penalty for a larger disparity jump, per camera pair."""
    uniqueness: int
    """Second-best cost (beyond +-1 px) must exceed the best by this, percent."""
    lr_max_diff: int
    """Largest left-right disparity disagreement kept, pixels."""
    texture_threshold: float
    """Least mean |derivative| over the texture window, grey levels per pixel; 0 = off."""
    texture_window: int
    """Side of the window over which texture is averaged, pixels (odd)."""
    texture_confidence: float
    """A low-texture pixel stays valid when its confidence reaches this (0..1)."""
    speckle_size: int
    """Blobs of at most this many pixels are removed, pixels; 0 = off."""
    speckle_range: float
    """Disparity step that separates blobs, pixels."""
    subpixel: Literal["parabola", "equiangular"]
    """Curve fitted through the costs at the winner and its neighbours."""
    strips: int
    """Horizontal strips matched in parallel (the top-down path restarts in each)."""
    strip_overlap: int
    """Rows above a strip that warm its top-down path up, pixels."""
    top_ratio: float
    """Top-pair disparity per unit right-pair disparity (0 when there is no top camera)."""

    def __post_init__(self) -> None:
        if self.num_disparities < 2:
            raise ValueError(
                f"StereoParams: num_disparities must be >= 2, got {self.num_disparities}"
            )
        for name in ("window", "texture_window"):
            w = getattr(self, name)
            if w < 1 or w % 2 == 0:
                raise ValueError(f"StereoParams: {name} must be odd and >= 1, got {w}")
        if not self.p2 >= self.p1 >= 0:
            raise ValueError(f"StereoParams: need p2 >= p1 >= 0, got p1={self.p1} p2={self.p2}")
        if self.strips < 1 or self.strip_overlap < 0:
            raise ValueError("StereoParams: strips >= 1 and strip_overlap >= 0 needed")
        if self.intensity_truncation < 1 or self.gradient_cap < 0:
            raise ValueError("StereoParams: intensity_truncation >= 1 and gradient_cap >= 0 needed")
        if self.top_ratio < 0 or not math.isfinite(self.top_ratio):
            raise ValueError(
                f"StereoParams: top_ratio must be finite and >= 0, got {self.top_ratio}"
            )
        bound = cost_bound(self, 2)
        if bound >= COST_LIMIT:
            raise ValueError(
                "StereoParams: window, intensity_truncation, gradient_cap and p2 allow "
                f"aggregated costs up to {bound} >= {COST_LIMIT} (16-bit sweep): "
                "lower one of them (3 * (window^2 * (truncation + 2 * gradient_cap) * 2 + 2 * p2))"
            )

    @staticmethod
    def from_config(
        cfg: DenseStereoConfig, top_ratio: float, num_disparities: int | None = None
    ) -> StereoParams:
        """Settings from config; ``num_disparities`` overrides the configured range."""
        return StereoParams(
            num_disparities=cfg.num_disparities if num_disparities is None else num_disparities,
            window=cfg.window,
            intensity_truncation=cfg.intensity_truncation,
            gradient_cap=cfg.gradient_cap,
            p1=cfg.p1,
            p2=cfg.p2,
            uniqueness=cfg.uniqueness,
            lr_max_diff=cfg.lr_max_diff,
            texture_threshold=cfg.texture_threshold,
            texture_window=cfg.texture_window,
            texture_confidence=cfg.texture_confidence,
            speckle_size=cfg.speckle_size,
            speckle_range=cfg.speckle_range,
            subpixel=cfg.subpixel,
            strips=cfg.strips,
            strip_overlap=cfg.strip_overlap,
            top_ratio=top_ratio,
        )


@dataclass(frozen=True)
class StereoResult:
    """Output of :func:`compute_disparity` for one image set."""

    disparity: NDArray[np.float32]
    """Right-pair disparity of each reference pixel (H, W), pixels; NaN = invalid."""
    confidence: NDArray[np.float32]
    """(second best - best) / second best aggregated cost (H, W), 0..1; 0 where invalid."""
    code: NDArray[np.uint8]
    """Why a pixel is invalid (H, W): VALID, LOW_TEXTURE, AMBIGUOUS, INCONSISTENT, SPECKLE."""


# --------------------------------------------------------------------------- messages


@dataclass(frozen=True)
class DisparityImage:
    """Dense disparity of the reference camera for one sensor set."""

    t: float
    """Capture time of the stereo images, s."""
    disparity: NDArray[np.float32]
    """Right-pair disparity (H, W), pixels, NaN where invalid; depth is
    ``fx * baseline_right / disparity`` metres along the optical axis."""
    valid: NDArray[np.bool_]
    """Pixels with a disparity (H, W)."""
    confidence: NDArray[np.float32]
    """Relative margin of the best aggregated cost over the second best (H, W), 0..1."""
    code: NDArray[np.uint8]
    """Invalidation reason per pixel (H, W), see the module's VALID .. SPECKLE codes."""
    trinocular: bool
    """True when the top camera took part."""


# --------------------------------------------------------------------------- features


@dataclass(frozen=True)
class _Features:
    """Integer per-pixel features of one camera pair, channels first."""

    ref: NDArray[np.int32]
    """Reference features (K, H, W)."""
    other: NDArray[np.int32]
    """Other camera's features (K, H, W), same axes as the reference."""
    caps: NDArray[np.int32]
    """Per-channel truncation of the absolute difference (K,)."""


def _features(
    ref: NDArray[np.uint8], other: NDArray[np.uint8], axis: int, p: StereoParams
) -> _Features:
    """Grey level and clipped Sobel derivative along ``axis`` (1: x, 0: y)."""
    chans_ref = [ref.astype(np.int32)]
    chans_other = [other.astype(np.int32)]
    caps = [p.intensity_truncation]
    if p.gradient_cap > 0:
        dx, dy = (1, 0) if axis == 1 else (0, 1)
        for img, out in ((ref, chans_ref), (other, chans_other)):
            g = cv2.Sobel(img, cv2.CV_16S, dx, dy, ksize=3, borderType=cv2.BORDER_REPLICATE)
            out.append(np.clip(g.astype(np.int32), -p.gradient_cap, p.gradient_cap))
        caps.append(2 * p.gradient_cap)
    return _Features(np.stack(chans_ref), np.stack(chans_other), np.asarray(caps, np.int32))


def _top_offsets(p: StereoParams) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Row offset and fixed-point weight of the top image for each disparity.

    The top match of disparity ``d`` is at row ``v + d * top_ratio``: rows
    ``v + off[d]`` and ``v + off[d] + 1`` mixed with weight ``w[d] / 256``.
    """
    shift = np.arange(p.num_disparities, dtype=np.float64) * p.top_ratio
    scale = 1 << _TOP_WEIGHT_BITS
    fixed = np.round(shift * scale).astype(np.int64)
    off = fixed >> _TOP_WEIGHT_BITS
    w = fixed - (off << _TOP_WEIGHT_BITS)
    return off, w


# --------------------------------------------------------------------------- input checks


def _check_image(img: object, name: str, shape: tuple[int, int] | None) -> NDArray[np.uint8]:
    if not isinstance(img, np.ndarray):
        raise ValueError(
            f"compute_disparity: {name} must be a numpy array, got {type(img).__name__}"
        )
    if img.dtype != np.uint8 or img.ndim != 2:
        raise ValueError(
            f"compute_disparity: {name} must be (H, W) uint8, got {img.shape} {img.dtype}"
        )
    if shape is not None and img.shape != shape:
        raise ValueError(f"compute_disparity: {name} is {img.shape}, the reference is {shape}")
    return np.ascontiguousarray(img)


# --------------------------------------------------------------------------- numpy backend


def pixel_cost_volume(
    ref: NDArray[np.uint8], right: NDArray[np.uint8], top: NDArray[np.uint8] | None, p: StereoParams
) -> NDArray[np.int32]:
    """Pixel costs (H, W, D) of the camera pairs, before window sums (numpy reference).

    A pair whose match falls outside its image has no say: the other pair's
    cost counts twice (Okutomi and Kanade sum over the baselines that see the
    point), and a disparity neither pair sees gets the largest cost.
    """
    h, w = ref.shape
    d = np.arange(p.num_disparities)
    fr = _features(ref, right, 1, p)
    max_cost = int(fr.caps.sum())
    cols = np.arange(w)[:, None] - d[None, :]
    seen_r = np.broadcast_to((cols >= 0)[None], (h, w, p.num_disparities))
    cols = np.clip(cols, 0, None)
    cost_r = np.zeros((h, w, p.num_disparities), np.int32)
    for k in range(len(fr.caps)):
        a = fr.ref[k][:, :, None]
        cost_r += np.minimum(np.abs(a - fr.other[k][:, cols]), fr.caps[k])
    if top is None:
        return np.where(seen_r, cost_r, max_cost).astype(np.int32)
    ft = _features(ref, top, 0, p)
    off, wt = _top_offsets(p)
    r0 = np.arange(h)[:, None] + off[None, :]
    r1 = r0 + (wt > 0)[None, :]
    seen_t = np.broadcast_to((r1 <= h - 1)[:, None, :], (h, w, p.num_disparities))
    r0c, r1c = np.clip(r0, 0, h - 1), np.clip(r1, 0, h - 1)
    scale = 1 << _TOP_WEIGHT_BITS
    half = scale >> 1
    cost_t = np.zeros((h, w, p.num_disparities), np.int32)
    for k in range(len(ft.caps)):
        img = ft.other[k]
        v0 = img[r0c].transpose(0, 2, 1)  # (H, W, D)
        v1 = img[r1c].transpose(0, 2, 1)
        b = (v0 * (scale - wt) + v1 * wt + half) >> _TOP_WEIGHT_BITS
        cost_t += np.minimum(np.abs(ft.ref[k][:, :, None] - b), ft.caps[k])
    both = np.where(seen_t, cost_r + cost_t, 2 * cost_r)
    only_t = np.where(seen_t, 2 * cost_t, 2 * max_cost)
    return np.where(seen_r, both, only_t).astype(np.int32)


def window_sums(cost: NDArray[np.int32], window: int) -> NDArray[np.int32]:
    """Sum of ``cost`` (H, W, D) over a window x window box, borders replicated."""
    r = window // 2
    if r == 0:
        return cost.copy()
    pad = np.pad(cost, ((r, r), (r, r), (0, 0)), mode="edge")
    s = np.cumsum(pad, axis=0, dtype=np.int64)
    s = np.concatenate([np.zeros_like(s[:1]), s], axis=0)
    s = s[window:] - s[:-window]
    s = np.cumsum(s, axis=1)
    s = np.concatenate([np.zeros_like(s[:, :1]), s], axis=1)
    s = s[:, window:] - s[:, :-window]
    return s.astype(np.int32)


def _path_step(
    prev: NDArray[np.int32], cost: NDArray[np.int32], p1: int, p2: int
) -> NDArray[np.int32]:
    """One SGM recursion step: L = C + min(L', L'(d+-1) + p1, min L' + p2) - min L'."""
    m = prev.min(axis=-1, keepdims=True)
    big = np.iinfo(np.int32).max // 4
    pad = np.full(prev.shape[:-1] + (prev.shape[-1] + 2,), big, np.int32)
    pad[..., 1:-1] = prev
    best = np.minimum(np.minimum(prev, np.minimum(pad[..., :-2], pad[..., 2:]) + p1), m + p2)
    return cost + best - m


def aggregate_costs(
    cost: NDArray[np.int32],
    p1: int,
    p2: int,
    strips: tuple[tuple[int, int, int], ...] | None = None,
) -> NDArray[np.int32]:
    """Sum of the SGM path costs left-right, right-left and top-down (H, W, D).

    ``strips`` (see :func:`strip_bounds`) restart the top-down path at each
    strip's first row; None = one strip over the whole image.
    """
    h, w, _ = cost.shape
    if strips is None:
        strips = ((0, 0, h),)
    total = np.empty_like(cost)
    lr = cost[:, 0].copy()
    total[:, 0] = lr
    for x in range(1, w):
        lr = _path_step(lr, cost[:, x], p1, p2)
        total[:, x] = lr
    rl = cost[:, w - 1].copy()
    total[:, w - 1] += rl
    for x in range(w - 2, -1, -1):
        rl = _path_step(rl, cost[:, x], p1, p2)
        total[:, x] += rl
    for y_begin, y_out, y_end in strips:
        tb = cost[y_begin].copy()
        if y_begin >= y_out:
            total[y_begin] += tb
        for y in range(y_begin + 1, y_end):
            tb = _path_step(tb, cost[y], p1, p2)
            if y >= y_out:
                total[y] += tb
    return total


def _subpixel_numpy(
    cm: NDArray[np.float64], c0: NDArray[np.float64], cp: NDArray[np.float64], equiangular: bool
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Offset of the minimum from the fit through three costs, and where it holds."""
    den = np.maximum(cm, cp) - c0 if equiangular else cm + cp - 2.0 * c0
    ok = (den > 0) & (c0 <= cm) & (c0 <= cp)
    return np.where(ok, (cm - cp) / np.where(ok, 2.0 * den, 1.0), 0.0), ok


def _select_numpy(
    s: NDArray[np.int32], c: NDArray[np.int32], p: StereoParams
) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.uint8]]:
    """Winner-takes-all, uniqueness, sub-pixel refinement and left-right check."""
    h, w, nd = s.shape
    yy, xx = np.mgrid[:h, :w]
    d0 = np.argmin(s, axis=2)
    smin = s[yy, xx, d0].astype(np.int64)
    dd = np.arange(nd)[None, None, :]
    far = np.abs(dd - d0[:, :, None]) > 1
    s2 = np.where(far, s, np.iinfo(np.int32).max).min(axis=2).astype(np.int64)
    unique = s2 * 100 > smin * (100 + p.uniqueness)
    # Sub-pixel: fit the window cost (the Okutomi-Kanade SAD curve) around the
    # winner; where it has no minimum there, fit the aggregated cost.
    inner = (d0 > 0) & (d0 < nd - 1)
    dm, dp = np.clip(d0 - 1, 0, nd - 1), np.clip(d0 + 1, 0, nd - 1)
    equi = p.subpixel == "equiangular"

    def three(v: NDArray[np.int32]) -> tuple[NDArray[np.float64], ...]:
        return tuple(v[yy, xx, k].astype(np.float64) for k in (dm, d0, dp))

    delta_c, ok_c = _subpixel_numpy(*three(c), equi)
    delta_s, _ = _subpixel_numpy(*three(s), equi)
    delta = np.where(inner, np.where(ok_c, delta_c, delta_s), 0.0)
    disp = d0 + delta
    # Disparity of the right image from the same costs: min over d of s[y, xr + d, d].
    cols = xx[:, :, None] + dd
    sr = np.where(cols < w, s[yy[:, :, None], np.clip(cols, 0, w - 1), dd], np.iinfo(np.int32).max)
    d_right = np.argmin(sr, axis=2)
    xf = xx - disp
    x1 = np.clip(np.floor(xf).astype(np.int64), 0, w - 1)
    x2 = np.clip(np.ceil(xf).astype(np.int64), 0, w - 1)
    consistent = (np.abs(d0 - d_right[yy, x1]) <= p.lr_max_diff) | (
        np.abs(d0 - d_right[yy, x2]) <= p.lr_max_diff
    )
    code = np.full((h, w), VALID, np.uint8)
    code[~consistent] = INCONSISTENT
    code[~unique] = AMBIGUOUS
    with np.errstate(divide="ignore", invalid="ignore"):
        conf = np.where(s2 > 0, (s2 - smin) / s2.astype(np.float64), 0.0)
    return disp.astype(np.float32), conf.astype(np.float32), code


def _sweep_numpy(
    ref: NDArray[np.uint8], right: NDArray[np.uint8], top: NDArray[np.uint8] | None, p: StereoParams
) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.uint8]]:
    pairs = 1 if top is None else 2
    cost = window_sums(pixel_cost_volume(ref, right, top, p), p.window)
    total = aggregate_costs(cost, p.p1 * pairs, p.p2 * pairs, strip_bounds(ref.shape[0], p))
    return _select_numpy(total, cost, p)


# --------------------------------------------------------------------------- compiled backend
#
# The sweep below runs under numba only (the numpy backend above is the
# reference it is tested against, bit for bit). One top-down pass over the
# rows keeps only row buffers: a ring of the window's pixel-cost rows, their
# column sums, the top-down path of the previous row, and the current row's
# aggregated costs, laid out (W, D) so every inner loop runs over contiguous
# disparities. Everything is int16 with explicit casts (numba would widen to
# int64 and lose three quarters of the SIMD lanes); the config is checked so
# that aggregated costs stay below COST_LIMIT.

COST_LIMIT = 2**14
"""Aggregated costs (three paths) must stay below this for the 16-bit sweep."""
_INF16 = 2**15 - 1
"""Larger than any aggregated cost."""

TOP_NONE = 0
"""Sweep mode: binocular."""
TOP_UNIT = 1
"""Sweep mode: the top shift equals the right-pair disparity (top_ratio 1)."""
TOP_INTERP = 2
"""Sweep mode: any other top ratio, sub-row interpolation of the top image."""

_I16 = np.int16
_U64 = np.uint64  # Unsigned indices: numba's negative-index handling blocks SIMD.


@jit
def _k_row_costs(
    fa: NDArray[np.int16],
    fb_rev: NDArray[np.int16],
    ta: NDArray[np.int16],
    tb_t: NDArray[np.int16],
    c0: np.int16,
    c1: np.int16,
    top_mode: int,
    top_off: NDArray[np.int64],
    top_w: NDArray[np.int64],
    yy: int,
    buf: NDArray[np.int16],
    col: NDArray[np.int16],
    tmp: NDArray[np.int16],
    tmp_t: NDArray[np.int16],
) -> None:
    """Pixel costs of reference row ``yy`` into ``buf`` (W, D); col += new - old.

    ``buf`` holds the costs of the row leaving the window (zeros at the start).
    """
    nk = fa.shape[0]
    h = fa.shape[1]
    w = fa.shape[2]
    nd = buf.shape[1]
    max_cost = _I16(c0 + c1)
    tv = 0
    if top_mode != TOP_NONE:
        for d in range(nd):
            if yy + top_off[d] + (1 if top_w[d] > 0 else 0) <= h - 1:
                tv = d + 1
    s0 = fb_rev[0, yy]
    s1 = fb_rev[nk - 1, yy]
    for x in range(w):
        dv = min(nd, x + 1)
        base = w - 1 - x
        a0 = fa[0, yy, x]
        a1 = fa[nk - 1, yy, x]
        if nk > 1:
            for d in range(dv):
                j = _U64(base + d)
                u = _I16(a0 - s0[j])
                v = _I16(a1 - s1[j])
                tmp[d] = _I16(min(max(u, _I16(-u)), c0) + min(max(v, _I16(-v)), c1))
        else:
            for d in range(dv):
                u = _I16(a0 - s0[_U64(base + d)])
                tmp[d] = min(max(u, _I16(-u)), c0)
        if top_mode == TOP_NONE:
            for d in range(dv, nd):
                tmp[d] = max_cost
        else:
            b0 = ta[0, yy, x]
            b1 = ta[nk - 1, yy, x]
            t0 = tb_t[0, x]
            t1 = tb_t[nk - 1, x]
            if top_mode == TOP_UNIT and nk > 1 and dv == nd and tv == nd:
                # Interior: both pairs see every disparity; add in place.
                for d in range(nd):
                    j = _U64(yy + d)
                    u = _I16(b0 - t0[j])
                    v = _I16(b1 - t1[j])
                    tmp[d] = _I16(tmp[d] + min(max(u, _I16(-u)), c0) + min(max(v, _I16(-v)), c1))
            elif top_mode == TOP_UNIT and nk > 1:
                for d in range(tv):
                    j = _U64(yy + d)
                    u = _I16(b0 - t0[j])
                    v = _I16(b1 - t1[j])
                    tmp_t[d] = _I16(min(max(u, _I16(-u)), c0) + min(max(v, _I16(-v)), c1))
            elif top_mode == TOP_UNIT:
                for d in range(tv):
                    u = _I16(b0 - t0[_U64(yy + d)])
                    tmp_t[d] = min(max(u, _I16(-u)), c0)
            else:
                for d in range(tv):
                    r0 = yy + top_off[d]
                    wt = top_w[d]
                    q = (t0[r0] * (256 - wt) + t0[r0 + 1] * wt + 128) >> 8
                    acc = min(abs(b0 - q), c0)
                    if nk > 1:
                        q = (t1[r0] * (256 - wt) + t1[r0 + 1] * wt + 128) >> 8
                        acc += min(abs(b1 - q), c1)
                    tmp_t[d] = _I16(acc)
            if not (top_mode == TOP_UNIT and nk > 1 and dv == nd and tv == nd):
                # A pair whose match leaves its image has no say: the other counts twice.
                both = min(dv, tv)
                for d in range(both):
                    tmp[d] = _I16(tmp[d] + tmp_t[d])
                for d in range(both, dv):
                    tmp[d] = _I16(2 * tmp[d])
                for d in range(both, tv):
                    tmp[d] = _I16(2 * tmp_t[d])
                for d in range(max(dv, tv), nd):
                    tmp[d] = _I16(2 * max_cost)
        bx = buf[x]
        cx = col[x]
        for d in range(nd):
            cx[d] = _I16(cx[d] + tmp[d] - bx[d])
            bx[d] = tmp[d]


@jit
def _k_row_box(col: NDArray[np.int16], radius: int, c_row: NDArray[np.int16]) -> None:
    """Horizontal window sums of the column sums, borders replicated."""
    w = col.shape[0]
    nd = col.shape[1]
    c = c_row[0]
    for d in range(nd):
        c[d] = 0
    for i in range(-radius, radius + 1):
        ci = col[min(max(i, 0), w - 1)]
        for d in range(nd):
            c[d] = _I16(c[d] + ci[d])
    for x in range(1, w):
        add = col[min(x + radius, w - 1)]
        sub = col[max(x - radius - 1, 0)]
        prev = c_row[x - 1]
        c = c_row[x]
        for d in range(nd):
            c[d] = _I16(prev[d] + add[d] - sub[d])


@jit_inline
def _k_path(
    c: NDArray[np.int16],
    prev: NDArray[np.int16],
    prev_min: np.int16,
    out: NDArray[np.int16],
    p1: np.int16,
    p2: np.int16,
    big: np.int16,
) -> np.int16:
    """One SGM step; ``prev``/``out`` are (D + 2) with ``big`` at both ends."""
    nd = c.shape[0]
    jump = _I16(prev_min + p2)
    m = big
    for d in range(nd):
        a = _I16(min(prev[d], prev[d + 2]) + p1)
        b = min(prev[d + 1], a)
        v = _I16(c[d] + min(b, jump) - prev_min)
        out[d + 1] = v
        m = min(m, v)
    out[0] = big
    out[nd + 1] = big
    return m


@jit_inline
def _k_start(c: NDArray[np.int16], out: NDArray[np.int16], big: np.int16) -> np.int16:
    """First step of a path: its cost is the pixel's cost."""
    nd = c.shape[0]
    m = big
    for d in range(nd):
        v = c[d]
        out[d + 1] = v
        m = min(m, v)
    out[0] = big
    out[nd + 1] = big
    return m


@jit_inline
def _k_subpixel(cm_i: int, c0_i: int, cp_i: int, equiangular: bool) -> tuple[float, bool]:
    """Offset of the minimum from the fit through three costs, and whether it holds."""
    cm = np.float64(cm_i)
    c0 = np.float64(c0_i)
    cp = np.float64(cp_i)
    den = max(cm, cp) - c0 if equiangular else cm + cp - 2.0 * c0
    if den > 0 and c0 <= cm and c0 <= cp:
        return (cm - cp) / (2.0 * den), True
    return 0.0, False


@jit
def _k_row_forward(
    c_row: NDArray[np.int16],
    y: int,
    tb_prev: NDArray[np.int16],
    tbm_prev: NDArray[np.int16],
    tb_cur: NDArray[np.int16],
    tbm_cur: NDArray[np.int16],
    hz_a: NDArray[np.int16],
    hz_b: NDArray[np.int16],
    total: NDArray[np.int16],
    p1: np.int16,
    p2: np.int16,
    big: np.int16,
) -> None:
    """Top-down and left-to-right paths of one row; ``total`` = their sum."""
    w = c_row.shape[0]
    # Branches between path start and path step stay outside the pixel loops
    # (inside they stop the loops from vectorising); the two paths share one
    # loop so the top-down work fills the latency of the left-right chain.
    if y == 0:
        for x in range(w):
            tbm_cur[x] = _k_start(c_row[x], tb_cur[x], big)
        hz_min = _k_start(c_row[0], hz_a, big)
        _k_add(total[0], tb_cur[0], hz_a)
        for x in range(1, w):
            src, dst = (hz_a, hz_b) if x % 2 == 1 else (hz_b, hz_a)
            hz_min = _k_path(c_row[x], src, hz_min, dst, p1, p2, big)
            _k_add(total[x], tb_cur[x], dst)
        return
    tbm_cur[0] = _k_path(c_row[0], tb_prev[0], tbm_prev[0], tb_cur[0], p1, p2, big)
    hz_min = _k_start(c_row[0], hz_a, big)
    _k_add(total[0], tb_cur[0], hz_a)
    for x in range(1, w):
        c = c_row[x]
        tbm_cur[x] = _k_path(c, tb_prev[x], tbm_prev[x], tb_cur[x], p1, p2, big)
        src, dst = (hz_a, hz_b) if x % 2 == 1 else (hz_b, hz_a)
        hz_min = _k_path(c, src, hz_min, dst, p1, p2, big)
        _k_add(total[x], tb_cur[x], dst)


@jit_inline
def _k_add(t: NDArray[np.int16], a: NDArray[np.int16], b: NDArray[np.int16]) -> None:
    """t = a + b over the disparities (a, b padded by one at both ends)."""
    for d in range(t.shape[0]):
        t[d] = _I16(a[d + 1] + b[d + 1])


@jit
def _k_row_backward(
    c_row: NDArray[np.int16],
    y: int,
    hz_a: NDArray[np.int16],
    hz_b: NDArray[np.int16],
    total: NDArray[np.int16],
    dvals: NDArray[np.int16],
    p1: np.int16,
    p2: np.int16,
    big: np.int16,
    uniqueness: int,
    lr_max_diff: int,
    equiangular: bool,
    right_key: NDArray[np.int32],
    d_left: NDArray[np.int64],
    disp_row: NDArray[np.float64],
    disp_out: NDArray[np.float32],
    conf_out: NDArray[np.float32],
    code_out: NDArray[np.uint8],
) -> None:
    """Right-to-left path, then winner-takes-all, uniqueness, sub-pixel and LR check."""
    w = c_row.shape[0]
    nd = c_row.shape[1]
    inf = _I16(_INF16)
    nd16 = _I16(nd)
    hz_min = _k_start(c_row[w - 1], hz_a, big)
    t = total[w - 1]
    for d in range(nd):
        t[d] = _I16(t[d] + hz_a[d + 1])
    for xi in range(w - 1):
        # Counting up and deriving x vectorises better than range(w - 2, -1, -1).
        x = w - 2 - xi
        if xi % 2 == 0:
            src = hz_a
            dst = hz_b
        else:
            src = hz_b
            dst = hz_a
        hz_min = _k_path(c_row[x], src, hz_min, dst, p1, p2, big)
        t = total[x]
        for d in range(nd):
            t[d] = _I16(t[d] + dst[d + 1])
    for x in range(w):
        right_key[x] = np.int32(2**30)
    for x in range(w):
        t = total[x]
        # The right image's disparities come from the same costs: per right
        # column the smallest key cost * 256 + d, so ties go to the smallest
        # d like numpy's argmin (the order of x does not matter).
        for d in range(min(nd, x + 1)):
            i = _U64(x - d)
            right_key[i] = min(right_key[i], (np.int32(t[d]) << 8) | np.int32(d))
        best = inf
        for d in range(nd):
            best = min(best, t[d])
        d0 = nd16
        for d in range(nd):
            d0 = min(d0, dvals[d] if t[d] == best else nd16)
        lo = _I16(d0 - 1)
        hi = _I16(d0 + 1)
        second = inf
        for d in range(nd):
            dd = dvals[d]
            far = (dd < lo) | (dd > hi)
            second = min(second, t[d] if far else inf)
        di = int(d0)
        delta = 0.0
        if 0 < di < nd - 1:
            c = c_row[x]
            delta, ok = _k_subpixel(c[di - 1], c[di], c[di + 1], equiangular)
            if not ok:
                delta, ok = _k_subpixel(t[di - 1], t[di], t[di + 1], equiangular)
        disp_row[x] = di + delta
        d_left[x] = di
        unique = np.int64(second) * 100 > np.int64(best) * (100 + uniqueness)
        code_out[y, x] = VALID if unique else AMBIGUOUS
        s2 = np.int64(second)
        conf_out[y, x] = (s2 - np.int64(best)) / np.float64(s2) if s2 > 0 else 0.0
    for x in range(w):
        dx = disp_row[x]
        disp_out[y, x] = dx
        if code_out[y, x] == VALID:
            xf = x - dx
            x1 = min(max(int(math.floor(xf)), 0), w - 1)
            x2 = min(max(int(math.ceil(xf)), 0), w - 1)
            di = d_left[x]
            r1 = right_key[x1] & 255
            r2 = right_key[x2] & 255
            if abs(di - r1) > lr_max_diff and abs(di - r2) > lr_max_diff:
                code_out[y, x] = INCONSISTENT


@jit
def _k_sweep(
    fa: NDArray[np.int16],
    fb_rev: NDArray[np.int16],
    ta: NDArray[np.int16],
    tb_t: NDArray[np.int16],
    c0: np.int16,
    c1: np.int16,
    top_mode: int,
    top_off: NDArray[np.int64],
    top_w: NDArray[np.int64],
    radius: int,
    p1: np.int16,
    p2: np.int16,
    uniqueness: int,
    lr_max_diff: int,
    equiangular: bool,
    y_begin: int,
    y_out: int,
    y_end: int,
    ring: NDArray[np.int16],
    rows: NDArray[np.int16],
    tb: NDArray[np.int16],
    hz: NDArray[np.int16],
    disp_out: NDArray[np.float32],
    conf_out: NDArray[np.float32],
    code_out: NDArray[np.uint8],
) -> None:
    """The whole matcher in one top-down sweep over rows ``y_begin .. y_end - 1``.

    The top-down path starts at ``y_begin``; results are written for rows
    ``y_out`` and below only (the rows above warm the path up).

    Row buffers, int16 and C-contiguous so the loops vectorise: ``ring``
    (win, W, D) pixel costs of the window's rows; ``rows`` (3, W, D) column
    sums, window sums and aggregated costs; ``tb`` (2, W, D + 2) the top-down
    path of the previous and the current row; ``hz`` (2, D + 2) the
    horizontal path at the previous and the current pixel.
    """
    h = fa.shape[1]
    w = fa.shape[2]
    nd = ring.shape[2]
    win = 2 * radius + 1
    big = _I16(COST_LIMIT)
    col = rows[0]
    c_row = rows[1]
    total = rows[2]
    col[:, :] = 0
    tmp = np.empty(nd, np.int16)
    tmp_t = np.empty(nd, np.int16)
    dvals = np.arange(nd).astype(np.int16)
    tbm = np.empty((2, w), np.int16)
    right_key = np.empty(w, np.int32)
    d_left = np.empty(w, np.int64)
    disp_row = np.empty(w, np.float64)
    for i in range(win):
        yy = min(max(y_begin + i - radius, 0), h - 1)
        _k_row_costs(
            fa, fb_rev, ta, tb_t, c0, c1, top_mode, top_off, top_w, yy, ring[i], col, tmp, tmp_t
        )
    for y in range(y_begin, y_end):
        if y > y_begin:
            slot = (y - y_begin - 1) % win
            yy = min(y + radius, h - 1)
            _k_row_costs(
                fa,
                fb_rev,
                ta,
                tb_t,
                c0,
                c1,
                top_mode,
                top_off,
                top_w,
                yy,
                ring[slot],
                col,
                tmp,
                tmp_t,
            )
        _k_row_box(col, radius, c_row)
        cur = y % 2
        _k_row_forward(
            c_row,
            y - y_begin,
            tb[1 - cur],
            tbm[1 - cur],
            tb[cur],
            tbm[cur],
            hz[0],
            hz[1],
            total,
            p1,
            p2,
            big,
        )
        if y < y_out:
            continue
        _k_row_backward(
            c_row,
            y,
            hz[0],
            hz[1],
            total,
            dvals,
            p1,
            p2,
            big,
            uniqueness,
            lr_max_diff,
            equiangular,
            right_key,
            d_left,
            disp_row,
            disp_out,
            conf_out,
            code_out,
        )


def numba_available() -> bool:
    """True when the compiled sweep can be used."""
    return JIT_AVAILABLE


def strip_bounds(height: int, p: StereoParams) -> tuple[tuple[int, int, int], ...]:
    """(first row, first output row, end row) of each horizontal strip.

    Strips are matched independently (in parallel threads); each one's
    top-down path starts ``strip_overlap`` rows above its first output row.
    The split depends on the settings only, so results never depend on the
    number of CPU cores.
    """
    n = max(1, min(p.strips, height))
    cuts = [round(k * height / n) for k in range(n + 1)]
    return tuple(
        (max(0, cuts[k] - (p.strip_overlap if k > 0 else 0)), cuts[k], cuts[k + 1])
        for k in range(n)
    )


def cost_bound(p: StereoParams, pairs: int) -> int:
    """Largest aggregated cost (three paths) the settings can produce, cost units."""
    caps = p.intensity_truncation + (2 * p.gradient_cap if p.gradient_cap > 0 else 0)
    c_max = p.window * p.window * caps * pairs
    return 3 * (c_max + p.p2 * pairs)


def _sweep_numba(
    ref: NDArray[np.uint8], right: NDArray[np.uint8], top: NDArray[np.uint8] | None, p: StereoParams
) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.uint8]]:
    h, w = ref.shape
    nd = p.num_disparities
    fr = _features(ref, right, 1, p)
    fa = fr.ref.astype(np.int16)
    fb_rev = np.ascontiguousarray(fr.other[:, :, ::-1], dtype=np.int16)
    off, wt = _top_offsets(p)
    if top is not None:
        ft = _features(ref, top, 0, p)
        ta = ft.ref.astype(np.int16)
        tb_t = np.empty((ft.other.shape[0], w, h + 1), np.int16)
        tb_t[:, :, :h] = ft.other.transpose(0, 2, 1)
        tb_t[:, :, h] = ft.other[:, h - 1, :]
        unit = bool(np.all(wt == 0) and np.array_equal(off, np.arange(nd)))
        mode = TOP_UNIT if unit else TOP_INTERP
    else:
        ta = np.zeros((1, 1, 1), np.int16)
        tb_t = np.zeros((1, 1, 2), np.int16)
        mode = TOP_NONE
    pairs = 1 if top is None else 2
    caps = fr.caps
    c1 = int(caps[1]) if len(caps) > 1 else 0
    disp = np.empty((h, w), np.float32)
    conf = np.empty((h, w), np.float32)
    code = np.empty((h, w), np.uint8)
    i16 = np.int16

    def sweep(bounds: tuple[int, int, int]) -> None:
        ring = np.zeros((p.window, w, nd), np.int16)
        rows = np.empty((3, w, nd), np.int16)
        tb = np.empty((2, w, nd + 2), np.int16)
        hz = np.empty((2, nd + 2), np.int16)
        _k_sweep(
            fa, fb_rev, ta, tb_t, i16(caps[0]), i16(c1), mode, off, wt, p.window // 2,
            i16(p.p1 * pairs), i16(p.p2 * pairs), p.uniqueness, p.lr_max_diff,
            p.subpixel == "equiangular", *bounds,
            ring, rows, tb, hz, disp, conf, code,
        )  # fmt: skip

    # Strips write disjoint rows; the compiled sweep releases the GIL.
    bounds = strip_bounds(h, p)
    workers = [threading.Thread(target=sweep, args=(b,)) for b in bounds[1:]]
    for t in workers:
        t.start()
    sweep(bounds[0])
    for t in workers:
        t.join()
    return disp, conf, code


# --------------------------------------------------------------------------- post-processing


def texture_map(ref: NDArray[np.uint8], trinocular: bool, window: int) -> NDArray[np.float32]:
    """Mean |derivative| along the epipolar direction(s) (H, W), grey levels per pixel.

    Binocular stereo can only use changes along rows; with the top camera a
    change along the columns is enough too, so the larger of the two counts.
    """
    gx = np.abs(cv2.Sobel(ref, cv2.CV_32F, 1, 0, ksize=3, borderType=cv2.BORDER_REPLICATE)) / 8
    tex = cv2.boxFilter(gx, -1, (window, window), borderType=cv2.BORDER_REPLICATE)
    if trinocular:
        gy = np.abs(cv2.Sobel(ref, cv2.CV_32F, 0, 1, ksize=3, borderType=cv2.BORDER_REPLICATE)) / 8
        tex = np.maximum(
            tex, cv2.boxFilter(gy, -1, (window, window), borderType=cv2.BORDER_REPLICATE)
        )
    return tex


def _remove_speckles(
    disp: NDArray[np.float32], valid: NDArray[np.bool_], p: StereoParams
) -> NDArray[np.bool_]:
    """Valid pixels that belong to blobs larger than ``speckle_size``."""
    if p.speckle_size <= 0:
        return valid
    fixed = np.where(valid, np.round(disp * 16.0), -16).astype(np.int16)
    cv2.filterSpeckles(fixed, -16, p.speckle_size, max(1.0, p.speckle_range * 16.0))
    return valid & (fixed != -16)


def compute_disparity(
    ref: NDArray[np.uint8],
    right: NDArray[np.uint8],
    top: NDArray[np.uint8] | None,
    params: StereoParams,
    backend: Backend = "auto",
) -> StereoResult:
    """Dense disparity of ``ref`` against ``right`` (and ``top`` when given).

    Images are rectified grey (H, W) uint8 of one size; ``right`` is displaced
    along the reference's +x, ``top`` along its -y with ``params.top_ratio``
    top pixels per right-pair pixel. ``backend`` picks the compiled sweep or
    the numpy reference ("auto": numba when installed); both give the same
    result bit for bit.
    """
    ref = _check_image(ref, "ref", None)
    right = _check_image(right, "right", ref.shape)
    if top is not None:
        top = _check_image(top, "top", ref.shape)
        if params.top_ratio <= 0:
            raise ValueError("compute_disparity: a top image needs params.top_ratio > 0")
    h, w = ref.shape
    if h < 2 or w < 2:
        raise ValueError(f"compute_disparity: images must be at least 2x2, got {ref.shape}")
    if backend == "auto":
        backend = "numba" if numba_available() else "numpy"
    if backend == "numba":
        if not numba_available():
            raise ValueError(
                "compute_disparity: backend 'numba' asked for but numba is not installed"
            )
        disp, conf, code = _sweep_numba(ref, right, top, params)
    elif backend == "numpy":
        disp, conf, code = _sweep_numpy(ref, right, top, params)
    else:
        raise ValueError(f"compute_disparity: unknown backend {backend!r}")
    if params.texture_threshold > 0:
        tex = texture_map(ref, top is not None, params.texture_window)
        low = tex < params.texture_threshold
        flat = tex < params.texture_threshold * FLAT_FRACTION
        weak = low & ((conf < params.texture_confidence) | flat)
        code[weak & (code == VALID)] = LOW_TEXTURE
    valid = code == VALID
    kept = _remove_speckles(disp, valid, params)
    code[valid & ~kept] = SPECKLE
    valid = kept
    disp = np.where(valid, disp, np.float32(np.nan)).astype(np.float32)
    conf = np.where(valid, conf, np.float32(0.0)).astype(np.float32)
    return StereoResult(disparity=disp, confidence=conf, code=code)


# --------------------------------------------------------------------------- stage


class DenseStereo:
    """Pipeline stage: sensor frames -> disparity image of the reference camera.

    Trinocular when the head has a top camera and the frames carry its image,
    binocular otherwise. Stateless between frames; ``reset`` exists for the
    runtime's uniform stage interface.
    """

    def __init__(self, cfg: DenseStereoConfig, head: TrinocularHead) -> None:
        self.cfg = cfg
        self.head = head
        try:
            self.params = StereoParams.from_config(
                cfg, head.top_ratio if head.top is not None else 0.0
            )
        except ValueError as exc:
            raise ConfigError("config", "perception.dense_stereo", str(exc)) from None

    def reset(self) -> None:
        """Nothing is kept between frames."""

    def update(self, frames: SensorFrames, t: float) -> DisparityImage:
        """Disparity of ``frames`` (reference, right and, when present, top)."""
        shape = self.head.intrinsics.shape
        for name in ("ref", "right", "top"):
            img = getattr(frames, name)
            if img is None and name == "top":
                continue
            if not isinstance(img, np.ndarray) or img.dtype != np.uint8 or img.shape != shape:
                got = (
                    f"{img.shape} {img.dtype}"
                    if isinstance(img, np.ndarray)
                    else type(img).__name__
                )
                raise ValueError(
                    f"DenseStereo.update: frames.{name} must be {shape} uint8 grey, got {got}"
                )
        use_top = frames.top is not None and self.head.top is not None
        result = compute_disparity(
            frames.ref, frames.right, frames.top if use_top else None, self.params
        )
        return DisparityImage(
            t=float(t),
            disparity=result.disparity,
            valid=np.isfinite(result.disparity),
            confidence=result.confidence,
            code=result.code,
            trinocular=use_top,
        )
