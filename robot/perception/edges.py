"""Vertical edges along the horizon line (Mobi, Triendl and Kriegman 1987).

Two stages, as in the paper:

1. A vertical averaging filter over ``band_rows`` rows centred on the
   horizon row turns the image into one grey-level line ``(W,)``: vertical
   edges keep their acuity, slanted ones blur, horizontal ones vanish and
   noise drops by ``sqrt(band_rows)``.
2. The edge appearance model compares a 5-pixel window of that line with
   the image an ideal step edge would give through the lens and pixel
   pipeline (a Gaussian point spread function of ``psf_sigma`` pixels
   followed by the pixel's box integration). A least-squares fit of (left
   grey, right grey, sub-pixel position) to every window centred on a
   gradient peak (Gauss-Newton on the position, the grey levels solved
   linearly) gives each edge its position, direction, grey levels, quality
   (goodness of fit times contrast) and localisation error (from the fit's
   covariance with the residual or the line noise, whichever is larger).
   Optionally (``min_step_gain``) a window must be explained clearly better
   by the step than by a straight ramp, which rejects smooth shading.

Pixel centres are at integer coordinates: pixel ``k`` covers
``[k - 0.5, k + 0.5]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtr

from robot.core.config import EdgeConfig
from robot.core.jit import AVAILABLE as JIT_AVAILABLE
from robot.core.jit import jit, normal_cdf

WINDOW = 5
"""Width of the edge appearance model's window, pixels (the paper's 5 x 1)."""
_HALF = WINDOW // 2
_ONES5 = np.ones(WINDOW)
_MEAN5 = _ONES5 / WINDOW
_RAMP = np.arange(-_HALF, _HALF + 1, dtype=np.float64)
_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)
_RAMP_SS = float(_RAMP @ _RAMP)


@dataclass(frozen=True)
class EdgeList:
    """Vertical edges found along one image's horizon line, sorted by position."""

    positions: NDArray[np.float64]
    """Sub-pixel column of each edge (N,), pixels, increasing."""
    sign: NDArray[np.int8]
    """Direction (N,): +1 dark-to-bright, -1 bright-to-dark, left to right."""
    quality: NDArray[np.float64]
    """Goodness of fit (R^2 of the step model, 0..1) times contrast (N,), grey levels."""
    left_grey: NDArray[np.float64]
    """Fitted grey level left of the edge (N,), 0-255."""
    right_grey: NDArray[np.float64]
    """Fitted grey level right of the edge (N,), 0-255."""
    sigma: NDArray[np.float64]
    """Estimated localisation error (N,), pixels (1 sigma)."""
    fit: NDArray[np.float64]
    """Goodness of fit R^2 of the blurred-step model over the window (N,), 0..1."""
    line: NDArray[np.float64]
    """The vertically filtered horizon line, the grey-level curve (W,), 0-255."""
    row: float
    """Centre row of the averaged band, pixels (the horizon row, clipped to the image)."""

    def __len__(self) -> int:
        return int(self.positions.shape[0])

    @property
    def contrast(self) -> NDArray[np.float64]:
        """Absolute grey-level step of each edge (N,), grey levels."""
        return np.abs(self.right_grey - self.left_grey)


# --------------------------------------------------------------------------- stage 1


def band_rows(height: int, horizon_row: float, rows: int) -> tuple[int, int]:
    """First and one-past-last image row of the averaging band around the horizon.

    The band has ``rows`` rows centred as closely as possible on
    ``horizon_row`` and is shifted (not shrunk) to stay inside the image.
    """
    if height <= 0 or rows <= 0:
        raise ValueError(f"band_rows: need height > 0 and rows > 0, got {height}, {rows}")
    if not math.isfinite(horizon_row):
        raise ValueError(f"band_rows: horizon row must be finite, got {horizon_row}")
    n = min(rows, height)
    start = int(math.floor(horizon_row - (n - 1) / 2.0 + 0.5))
    start = min(max(start, 0), height - n)
    return start, start + n


def horizon_line(image: NDArray[np.uint8], horizon_row: float, rows: int) -> NDArray[np.float64]:
    """Vertical 1 x ``rows`` average of a grey image around the horizon row, (W,)."""
    r0, r1 = band_rows(image.shape[0], horizon_row, rows)
    band = image[r0:r1]
    # Summing uint8 rows in an integer accumulator is exact and fast.
    return band.sum(axis=0, dtype=np.int64).astype(np.float64) / float(r1 - r0)


# --------------------------------------------------------------------------- stage 2


def step_response(x: NDArray[np.float64], psf_sigma: float) -> NDArray[np.float64]:
    """Pixel value of a unit step blurred by the lens and integrated by the pixel.

    ``x`` is the pixel centre minus the edge position, pixels. The step goes
    from 0 (left) to 1 (right); the lens is a Gaussian of ``psf_sigma``
    pixels and each pixel averages the blurred image over its width.
    """
    s = psf_sigma
    zp = (x + 0.5) / s
    zm = (x - 0.5) / s
    return s * (_g(zp) - _g(zm))


def step_slope(x: NDArray[np.float64], psf_sigma: float) -> NDArray[np.float64]:
    """Derivative of :func:`step_response` with respect to ``x``, per pixel."""
    s = psf_sigma
    return ndtr((x + 0.5) / s) - ndtr((x - 0.5) / s)


def _g(z: NDArray[np.float64]) -> NDArray[np.float64]:
    """Antiderivative of the standard normal CDF: z Phi(z) + phi(z)."""
    return z * ndtr(z) + _INV_SQRT_2PI * np.exp(-0.5 * z * z)


def gradient_threshold(cfg: EdgeConfig) -> float:
    """Central-difference peak that a step of ``min_contrast`` produces, halved.

    Gradient peaks below it cannot belong to an edge the fit would accept,
    so they are not fitted at all.
    """
    s = cfg.psf_sigma

    def g(z: float) -> float:
        cdf = 0.5 * (1.0 + math.erf(z / math.sqrt(2.0)))
        return z * cdf + _INV_SQRT_2PI * math.exp(-0.5 * z * z)

    # S(1) - S(-1) = 1 - 2 S(-1) for the symmetric step response.
    s_minus = s * (g(-0.5 / s) - g(-1.5 / s))
    return 0.5 * cfg.min_contrast * (1.0 - 2.0 * s_minus)


def edge_candidates(line: NDArray[np.float64], min_gradient: float) -> NDArray[np.intp]:
    """Columns (K,) where the central-difference gradient has a local peak.

    Only columns whose whole 5-pixel window lies inside the line are kept.
    """
    w = line.shape[0]
    if w < WINDOW:
        return np.zeros(0, dtype=np.intp)
    g = np.abs(line[2:] - line[:-2])  # g[k-1] is the gradient at column k
    core = g[1:-1]  # columns 2 .. w-3
    peak = (core > g[:-2]) & (core >= g[2:]) & (core >= min_gradient)
    return np.flatnonzero(peak).astype(np.intp) + 2


def fit_edges(
    line: NDArray[np.float64],
    centres: NDArray[np.intp],
    cfg: EdgeConfig,
) -> tuple[NDArray[np.float64], ...]:
    """Fit the blurred-step model to the 5-pixel window around each centre.

    Returns ``(position, left, right, fit, sigma, step_gain, ok)``, each (K,):
    sub-pixel position (pixels), fitted grey levels left and right, R^2
    goodness of fit, localisation error (pixels), how much better the step
    explains the window than a straight ramp (ratio of residuals, each plus
    the noise expected with 2 degrees of freedom) and whether the fit
    converged to an edge inside its window.

    The model is ``y_k = a + c S(k - p)``. For a given position the grey
    levels are a linear least-squares fit; the position takes Gauss-Newton
    steps on the problem with the levels eliminated (variable projection),
    whose normal equation also gives the position's variance.
    """
    k = centres.shape[0]
    if JIT_AVAILABLE:
        out = np.empty((6, k))
        ok = np.empty(k, dtype=np.bool_)
        _k_fit_edges(
            np.ascontiguousarray(line, dtype=np.float64),
            centres.astype(np.int64),
            cfg.psf_sigma,
            cfg.iterations,
            cfg.noise,
            cfg.sigma_floor,
            out,
            ok,
        )
        return out[0], out[1], out[2], out[3], out[4], out[5], ok
    return fit_edges_numpy(line, centres, cfg)


def fit_edges_numpy(
    line: NDArray[np.float64],
    centres: NDArray[np.intp],
    cfg: EdgeConfig,
) -> tuple[NDArray[np.float64], ...]:
    """:func:`fit_edges` in vectorised numpy (the compiled kernel's reference)."""
    k = centres.shape[0]
    if k == 0:
        z = np.zeros(0)
        return z, z, z, z, z, z, np.zeros(0, dtype=bool)
    idx = centres[:, None] + np.arange(-_HALF, _HALF + 1)[None, :]
    y = line[idx]  # (K, 5)
    cols = centres.astype(np.float64)
    # Row sums as matrix products: much cheaper than reductions on small arrays.
    y_mean = y @ _MEAN5
    yc = y - y_mean[:, None]
    sst = (yc * yc) @ _ONES5

    # Initial guess: parabolic vertex of the gradient magnitude at the centre.
    g0 = np.abs(y[:, 2] - y[:, 0])
    g1 = np.abs(y[:, 3] - y[:, 1])
    g2 = np.abs(y[:, 4] - y[:, 2])
    den = g0 - 2.0 * g1 + g2
    with np.errstate(divide="ignore", invalid="ignore"):
        delta = np.where(den < -1e-12, 0.5 * (g0 - g2) / den, 0.0)
    p = cols + np.clip(delta, -0.5, 0.5)

    s = cfg.psf_sigma
    # Pixel boundaries of the window, relative to the centre column (6,).
    bounds = np.arange(-_HALF - 0.5, _HALF + 1.0, 1.0)
    for it in range(cfg.iterations + 1):
        zb = (bounds[None, :] + (cols - p)[:, None]) / s  # (K, 6)
        cdf = ndtr(zb)
        g = zb * cdf + _INV_SQRT_2PI * np.exp(-0.5 * zb * zb)
        st = s * (g[:, 1:] - g[:, :-1])  # step response at the 5 pixels
        slope = cdf[:, 1:] - cdf[:, :-1]  # its derivative in x
        st_mean = st @ _MEAN5
        sc = st - st_mean[:, None]
        var_s = np.maximum((sc * sc) @ _ONES5, 1e-12)
        c = ((sc * yc) @ _ONES5) / var_s
        res = yc - c[:, None] * sc
        # d res / d p = c S'(x); project out the level directions (1 and S).
        jac = c[:, None] * slope
        jc = jac - (jac @ _MEAN5)[:, None]
        jp = jc - (((jc * sc) @ _ONES5) / var_s)[:, None] * sc
        info = np.maximum((jp * jp) @ _ONES5, 1e-12)
        if it == cfg.iterations:
            break
        p = np.clip(p - ((jp * res) @ _ONES5) / info, cols - 1.5, cols + 1.5)

    a = y_mean - c * st_mean
    b = a + c
    ssr = (res * res) @ _ONES5
    with np.errstate(divide="ignore", invalid="ignore"):
        fit = np.where(sst > 1e-12, np.clip(1.0 - ssr / sst, 0.0, 1.0), 0.0)
    # Residual variance (dof = 5 - 3) or the line noise, whichever is larger.
    var_noise = np.maximum(ssr / (WINDOW - 3), cfg.noise**2)
    sigma = np.sqrt(var_noise / info + cfg.sigma_floor**2)
    # The alternative explanation of the window: a straight ramp (shading).
    sxy = yc @ _RAMP
    ssr_line = np.maximum(sst - sxy * sxy / (_RAMP @ _RAMP), 0.0)
    n2 = (WINDOW - 3) * cfg.noise**2
    step_gain = (ssr_line + n2) / (ssr + n2)
    ok = (np.abs(p - cols) <= 1.0) & np.isfinite(sigma) & np.isfinite(p) & (c != 0.0)
    return p, a, b, fit, sigma, step_gain, ok


@jit
def _k_fit_edges(
    line: NDArray[np.float64],
    centres: NDArray[np.int64],
    s: float,
    iterations: int,
    noise: float,
    sigma_floor: float,
    out: NDArray[np.float64],
    ok: NDArray[np.bool_],
) -> None:
    """:func:`fit_edges_numpy`, one window at a time: ``out`` (6, K) gets
    position, left, right, fit, sigma and step gain, ``ok`` (K,) the check."""
    y = np.empty(WINDOW)
    yc = np.empty(WINDOW)
    cdf = np.empty(WINDOW + 1)
    g = np.empty(WINDOW + 1)
    sc = np.empty(WINDOW)
    slope = np.empty(WINDOW)
    res = np.empty(WINDOW)
    jc = np.empty(WINDOW)
    for k in range(centres.shape[0]):
        col = centres[k]
        cols = float(col)
        y_mean = 0.0
        for i in range(WINDOW):
            y[i] = line[col - _HALF + i]
            y_mean += y[i]
        y_mean /= WINDOW
        sst = 0.0
        sxy = 0.0
        for i in range(WINDOW):
            yc[i] = y[i] - y_mean
            sst += yc[i] * yc[i]
            sxy += yc[i] * (i - _HALF)
        g0 = abs(y[2] - y[0])
        g1 = abs(y[3] - y[1])
        g2 = abs(y[4] - y[2])
        den = g0 - 2.0 * g1 + g2
        delta = 0.5 * (g0 - g2) / den if den < -1e-12 else 0.0
        p = cols + min(max(delta, -0.5), 0.5)
        c = 0.0
        st_mean = 0.0
        info = 1e-12
        for it in range(iterations + 1):
            for i in range(WINDOW + 1):
                zb = (i - _HALF - 0.5 + (cols - p)) / s
                cdf[i] = normal_cdf(zb)
                g[i] = zb * cdf[i] + _INV_SQRT_2PI * math.exp(-0.5 * zb * zb)
            st_mean = 0.0
            for i in range(WINDOW):
                sc[i] = s * (g[i + 1] - g[i])
                slope[i] = cdf[i + 1] - cdf[i]
                st_mean += sc[i]
            st_mean /= WINDOW
            var_s = 0.0
            cov = 0.0
            for i in range(WINDOW):
                sc[i] -= st_mean
                var_s += sc[i] * sc[i]
                cov += sc[i] * yc[i]
            var_s = max(var_s, 1e-12)
            c = cov / var_s
            jac_mean = 0.0
            for i in range(WINDOW):
                res[i] = yc[i] - c * sc[i]
                jac_mean += c * slope[i]
            jac_mean /= WINDOW
            jsc = 0.0
            for i in range(WINDOW):
                jc[i] = c * slope[i] - jac_mean
                jsc += jc[i] * sc[i]
            info = 0.0
            step = 0.0
            for i in range(WINDOW):
                jp = jc[i] - (jsc / var_s) * sc[i]
                info += jp * jp
                step += jp * res[i]
            info = max(info, 1e-12)
            if it == iterations:
                break
            p = min(max(p - step / info, cols - 1.5), cols + 1.5)
        a = y_mean - c * st_mean
        ssr = 0.0
        for i in range(WINDOW):
            ssr += res[i] * res[i]
        fit = min(max(1.0 - ssr / sst, 0.0), 1.0) if sst > 1e-12 else 0.0
        var_noise = max(ssr / (WINDOW - 3), noise * noise)
        sigma = math.sqrt(var_noise / info + sigma_floor * sigma_floor)
        ssr_line = max(sst - sxy * sxy / _RAMP_SS, 0.0)
        n2 = (WINDOW - 3) * noise * noise
        out[0, k] = p
        out[1, k] = a
        out[2, k] = a + c
        out[3, k] = fit
        out[4, k] = sigma
        out[5, k] = (ssr_line + n2) / (ssr + n2)
        ok[k] = abs(p - cols) <= 1.0 and math.isfinite(sigma) and math.isfinite(p) and c != 0.0


def detect_edges(line: NDArray[np.float64], cfg: EdgeConfig, row: float = 0.0) -> EdgeList:
    """Vertical edges of a filtered horizon line ``(W,)`` (see the module doc)."""
    arr = np.asarray(line)
    if arr.ndim != 1 or not np.issubdtype(arr.dtype, np.number):
        raise ValueError(f"detect_edges: line must be a 1-D numeric array, got shape {arr.shape}")
    arr = arr.astype(np.float64, copy=False)
    if not np.all(np.isfinite(arr)):
        raise ValueError("detect_edges: line contains NaN or infinite values")
    centres = edge_candidates(arr, gradient_threshold(cfg))
    # A window whose ends differ by less than half the smallest contrast holds
    # no acceptable step (the fitted levels lie close to the end samples).
    span = np.abs(arr[centres + _HALF] - arr[centres - _HALF])
    centres = centres[span >= 0.5 * cfg.min_contrast]
    p, a, b, fit, sigma, step_gain, ok = fit_edges(arr, centres, cfg)
    contrast = np.abs(b - a)
    quality = fit * contrast
    keep = ok & (contrast >= cfg.min_contrast) & (fit >= cfg.min_fit)
    keep &= step_gain >= cfg.min_step_gain
    keep &= quality >= cfg.min_quality
    keep &= sigma <= cfg.max_sigma
    p, a, b, fit, sigma, quality = p[keep], a[keep], b[keep], fit[keep], sigma[keep], quality[keep]
    p, a, b, fit, sigma, quality = _suppress_duplicates(p, a, b, fit, sigma, quality)
    order = np.argsort(p, kind="stable")
    return EdgeList(
        positions=p[order],
        sign=np.where(b[order] > a[order], 1, -1).astype(np.int8),
        quality=quality[order],
        left_grey=a[order],
        right_grey=b[order],
        sigma=sigma[order],
        fit=fit[order],
        line=arr,
        row=float(row),
    )


def _suppress_duplicates(
    p: NDArray[np.float64], *rest: NDArray[np.float64]
) -> tuple[NDArray[np.float64], ...]:
    """Drop an edge that converged within half a pixel of a better one of the same sign."""
    if p.shape[0] < 2:
        return (p, *rest)
    quality = rest[-1]
    sign = np.sign(rest[1] - rest[0])
    order = np.argsort(p, kind="stable")
    ps, qs, ss = p[order], quality[order], sign[order]
    close = (np.diff(ps) < 0.5) & (ss[1:] == ss[:-1])
    if not np.any(close):
        return (p, *rest)
    drop = np.zeros(ps.shape[0], dtype=bool)
    worse_right = qs[1:] <= qs[:-1]
    drop[1:] |= close & worse_right
    drop[:-1] |= close & ~worse_right
    keep = np.ones(p.shape[0], dtype=bool)
    keep[order[drop]] = False
    return (p[keep], *(r[keep] for r in rest))


def detect_image_edges(image: NDArray[np.uint8], horizon_row: float, cfg: EdgeConfig) -> EdgeList:
    """Filter ``image`` around ``horizon_row`` and detect the vertical edges on it."""
    check_grey_image(image, "detect_image_edges")
    r0, r1 = band_rows(image.shape[0], horizon_row, cfg.band_rows)
    line = horizon_line(image, horizon_row, cfg.band_rows)
    return detect_edges(line, cfg, row=0.5 * (r0 + r1 - 1))


def check_grey_image(image: object, where: str) -> None:
    """Raise ValueError unless ``image`` is a non-empty (H, W) uint8 array."""
    if not isinstance(image, np.ndarray):
        raise ValueError(f"{where}: image must be a numpy array, got {type(image).__name__}")
    if image.ndim != 2 or image.dtype != np.uint8:
        raise ValueError(f"{where}: image must be (H, W) uint8, got {image.shape} {image.dtype}")
    if image.shape[0] < 1 or image.shape[1] < WINDOW:
        raise ValueError(f"{where}: image too small for edge detection, got {image.shape}")
