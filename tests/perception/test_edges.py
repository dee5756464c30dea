"""Vertical edge detector: synthetic horizon lines and images with known edges."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robot.bench.edges import Facet, LineScene, render_line
from robot.core.config import Config, EdgeConfig
from robot.perception.edges import (
    EdgeList,
    band_rows,
    detect_edges,
    detect_image_edges,
    horizon_line,
    step_response,
    step_slope,
)

W = 320
FX, CX = 160.0, 159.5
EIGHTH = 0.125


@pytest.fixture(scope="module")
def cfg(config: Config) -> EdgeConfig:
    return config.perception.edges


def scene_line(columns: list[float], greys: list[float], psf: float) -> np.ndarray:
    """Noise-free horizon line of a wall at 2 m whose grey steps at ``columns``,
    rendered through a Gaussian lens blur of ``psf`` pixels and pixel integration."""
    z = 2.0
    x = [(u - CX) / FX * z for u in columns]
    x0, x1 = -50.0, 50.0
    breaks = tuple((xi - x0) / (x1 - x0) for xi in x)
    line, _ = render_line(
        LineScene((Facet(x0, z, x1, z, tuple(greys), breaks),)), 0.0, FX, CX, W, psf, supersample=32
    )
    return line


def noisy(line: np.ndarray, sigma: float, seed: int) -> np.ndarray:
    return line + np.random.default_rng(seed).normal(0.0, sigma, line.shape)


def test_step_model_is_a_blurred_box_step() -> None:
    x = np.linspace(-6, 6, 241)
    s = step_response(x, 0.5)
    assert np.all(np.diff(s) >= 0) and s[0] == pytest.approx(0, abs=1e-9)
    assert s[-1] == pytest.approx(1, abs=1e-9)
    assert step_response(np.array([0.0]), 0.5)[0] == pytest.approx(0.5)
    # Symmetric about the edge, slope is the numerical derivative.
    assert np.allclose(s + s[::-1], 1.0)
    num = np.gradient(s, x)
    assert np.allclose(step_slope(x, 0.5), num, atol=2e-3)
    # A tiny blur tends to the pixel box: a linear ramp over one pixel.
    assert step_response(np.array([0.25]), 0.05)[0] == pytest.approx(0.75, abs=1e-3)


def test_known_edges_position_sign_grey(cfg: EdgeConfig) -> None:
    columns = [40.3, 81.77, 120.5, 170.12, 230.9, 290.45]
    greys = [60.0, 190.0, 100.0, 210.0, 40.0, 150.0, 90.0]
    line = noisy(scene_line(columns, greys, cfg.psf_sigma), 2.0 / math.sqrt(10), 0)
    e = detect_edges(line, cfg)
    assert isinstance(e, EdgeList)
    assert len(e) == len(columns)
    assert np.allclose(e.positions, columns, atol=EIGHTH)
    assert e.sign.tolist() == [1, -1, 1, -1, 1, -1]
    assert np.allclose(e.left_grey, greys[:-1], atol=2.0)
    assert np.allclose(e.right_grey, greys[1:], atol=2.0)
    # Good edges: localisation error about 1/8 pixel or better, fit nearly perfect.
    assert np.all(e.sigma < EIGHTH) and np.all(e.sigma > 0)
    assert np.all(e.fit > 0.98)
    assert np.allclose(e.quality, e.fit * e.contrast)
    assert e.line is line or np.array_equal(e.line, line)


@pytest.mark.parametrize(("factor", "tol"), [(0.25, EIGHTH), (1.75, EIGHTH), (2.5, 0.2)])
def test_position_robust_to_blur_mismatch(cfg: EdgeConfig, factor: float, tol: float) -> None:
    # A camera blurring less or more than the model assumes (psf_sigma):
    # positions stay within 1/8 pixel up to 1.75x the blur, 0.2 px at 2.5x.
    columns = [60.2, 140.65, 200.4, 260.9]
    greys = [50.0, 170.0, 80.0, 200.0, 120.0]
    e = detect_edges(noisy(scene_line(columns, greys, factor * cfg.psf_sigma), 0.6, 1), cfg)
    assert len(e) == 4
    assert np.allclose(e.positions, columns, atol=tol)


@settings(max_examples=60, deadline=None)
@given(
    u=st.floats(20.0, 300.0),
    a=st.floats(20.0, 235.0),
    delta=st.floats(25.0, 150.0),
    rising=st.booleans(),
    seed=st.integers(0, 2**16),
)
def test_single_edge_sub_pixel_property(
    cfg: EdgeConfig, u: float, a: float, delta: float, rising: bool, seed: int
) -> None:
    b = min(a + delta, 255.0) if rising else max(a - delta, 0.0)
    if abs(b - a) < 25.0:
        return
    line = noisy(scene_line([u], [a, b], cfg.psf_sigma), 2.0 / math.sqrt(10), seed)
    e = detect_edges(line, cfg)
    assert len(e) == 1
    assert abs(e.positions[0] - u) <= EIGHTH
    assert e.sign[0] == (1 if b > a else -1)
    # The error estimate is honest: the true error is within 4 sigma.
    assert abs(e.positions[0] - u) <= 4.0 * e.sigma[0] + 0.02


def test_error_estimate_grows_with_noise_and_falls_with_contrast(cfg: EdgeConfig) -> None:
    strong = detect_edges(noisy(scene_line([150.3], [60.0, 200.0], cfg.psf_sigma), 0.6, 2), cfg)
    weak = detect_edges(noisy(scene_line([150.3], [100.0, 115.0], cfg.psf_sigma), 0.6, 2), cfg)
    noisier = detect_edges(noisy(scene_line([150.3], [100.0, 115.0], cfg.psf_sigma), 2.0, 2), cfg)
    assert len(strong) == len(weak) == 1
    k = int(np.argmin(np.abs(noisier.positions - 150.3)))
    assert abs(noisier.positions[k] - 150.3) < 0.5
    assert strong.sigma[0] < weak.sigma[0] < noisier.sigma[k]
    assert strong.quality[0] > weak.quality[0]


def test_noise_and_low_contrast_give_no_edges(cfg: EdgeConfig) -> None:
    flat = np.full(W, 120.0)
    assert len(detect_edges(noisy(flat, 0.7, 3), cfg)) == 0
    faint = scene_line([160.0], [120.0, 120.0 + 0.5 * cfg.min_contrast], cfg.psf_sigma)
    assert len(detect_edges(faint, cfg)) == 0


def test_ramp_is_not_a_step(cfg: EdgeConfig) -> None:
    # A slow 60-grey ramp over 20 pixels has gradient peaks but fits no step.
    u = np.arange(W, dtype=np.float64)
    ramp = np.clip((u - 150.0) * 3.0, 0.0, 60.0) + 100.0
    e = detect_edges(ramp, cfg)
    assert np.all(e.contrast < 30.0)


def test_close_edges_of_a_narrow_bar(cfg: EdgeConfig) -> None:
    line = noisy(scene_line([150.25, 156.75], [180.0, 40.0, 180.0], cfg.psf_sigma), 0.6, 4)
    e = detect_edges(line, cfg)
    assert len(e) == 2
    assert np.allclose(e.positions, [150.25, 156.75], atol=EIGHTH)
    assert e.sign.tolist() == [-1, 1]


def test_image_band_average_keeps_vertical_edges_only(cfg: EdgeConfig) -> None:
    rng = np.random.default_rng(5)
    h, row = 240, 60.0
    line = scene_line([100.4, 200.6], [70.0, 180.0, 90.0], cfg.psf_sigma)
    img = np.broadcast_to(line, (h, W)).copy()
    # A horizontal edge inside the band, and a slanted edge (2 px per row).
    img[int(row) + 2 :, 250:] = 30.0
    for r in range(h):
        img[r, : max(0, min(W, 30 + 2 * (r - int(row))))] = 200.0
    noisy_img = np.clip(np.rint(img + rng.normal(0, 2.0, img.shape)), 0, 255).astype(np.uint8)
    e = detect_image_edges(noisy_img, row, cfg)
    r0, r1 = band_rows(h, row, cfg.band_rows)
    assert (r1 - r0) == cfg.band_rows and r0 <= row < r1
    assert e.row == pytest.approx(0.5 * (r0 + r1 - 1))
    # The averaged line has sqrt(band_rows) less noise than a single row.
    flat = horizon_line(np.full((h, W), 128, np.uint8), row, cfg.band_rows)
    assert np.all(flat == 128.0)
    found = e.positions[(e.positions > 50) & (e.positions < 245)]
    assert np.allclose(found, [100.4, 200.6], atol=EIGHTH)
    # The slanted edge is smeared over 20 pixels: no step is found there.
    assert not np.any((e.positions > 15) & (e.positions < 45) & (e.contrast > 30))
    # The horizontal step inside the band becomes a weaker vertical edge at
    # the corner (column 249.5): (fraction of the band below it) x (90 - 30).
    # It is an unblurred step, so the blurred-step fit is off by a few grey levels.
    near = np.abs(e.positions - 249.5) < 0.25
    frac = (r1 - (row + 2)) / (r1 - r0)
    assert np.sum(near) == 1
    assert e.contrast[near][0] == pytest.approx(frac * 60.0, abs=4.0)


def test_band_rows_clipped_to_image() -> None:
    assert band_rows(240, 60.0, 10) == (56, 66)
    assert band_rows(240, 1.0, 10) == (0, 10)
    assert band_rows(240, 238.0, 10) == (230, 240)
    assert band_rows(6, 3.0, 10) == (0, 6)
    with pytest.raises(ValueError, match="finite"):
        band_rows(240, float("nan"), 10)
    with pytest.raises(ValueError, match="rows > 0"):
        band_rows(240, 60.0, 0)


def test_bad_input(cfg: EdgeConfig) -> None:
    with pytest.raises(ValueError, match=r"\(H, W\) uint8"):
        detect_image_edges(np.zeros((240, 320, 3), np.uint8), 60.0, cfg)
    with pytest.raises(ValueError, match=r"\(H, W\) uint8"):
        detect_image_edges(np.zeros((240, 320), np.float32), 60.0, cfg)
    with pytest.raises(ValueError, match="numpy array"):
        detect_image_edges([[1, 2, 3]], 60.0, cfg)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="too small"):
        detect_image_edges(np.zeros((10, 3), np.uint8), 5.0, cfg)
    with pytest.raises(ValueError, match="1-D"):
        detect_edges(np.zeros((4, 4)), cfg)
    with pytest.raises(ValueError, match="NaN"):
        detect_edges(np.array([1.0, np.nan, 3.0, 4.0, 5.0, 6.0]), cfg)
    # Lines shorter than the 5-pixel window have no edges, without error.
    assert len(detect_edges(np.array([0.0, 255.0, 0.0]), cfg)) == 0


def test_shapes_dtypes_and_determinism(cfg: EdgeConfig) -> None:
    rng = np.random.default_rng(7)
    cols = np.sort(rng.uniform(10, 310, 12))
    cols = cols[np.concatenate([[True], np.diff(cols) > 8])]
    greys = rng.uniform(30, 220, cols.shape[0] + 1)
    line = noisy(scene_line(cols.tolist(), greys.tolist(), cfg.psf_sigma), 0.6, 8)
    a = detect_edges(line, cfg)
    b = detect_edges(line.copy(), cfg)
    n = len(a)
    assert n > 0
    for f in dataclasses.fields(EdgeList):
        va = getattr(a, f.name)
        if isinstance(va, np.ndarray):
            assert np.array_equal(va, getattr(b, f.name)), f.name
            if f.name != "line":
                assert va.shape == (n,), f.name
    assert a.line.shape == (W,)
    assert a.sign.dtype == np.int8
    assert a.positions.dtype == np.float64
    assert np.all(np.diff(a.positions) > 0)
    assert set(np.unique(a.sign).tolist()) <= {-1, 1}
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.row = 3.0  # type: ignore[misc]


def test_compiled_fit_equals_numpy_reference(cfg: EdgeConfig) -> None:
    """The compiled window fit gives the vectorised numpy fit's answers."""
    from robot.perception.edges import (
        edge_candidates,
        fit_edges,
        fit_edges_numpy,
        gradient_threshold,
    )

    rng = np.random.default_rng(7)
    for _ in range(20):
        steps = rng.integers(0, 2, W) * rng.normal(0.0, 40.0, W)
        line = np.convolve(np.cumsum(rng.normal(0.0, 2.0, W) + steps), np.ones(3) / 3, "same")
        centres = edge_candidates(line, gradient_threshold(cfg))
        got, want = fit_edges(line, centres, cfg), fit_edges_numpy(line, centres, cfg)
        assert len(got) == len(want) == 7
        for g, w in zip(got[:6], want[:6], strict=True):
            assert g.shape == w.shape == centres.shape
            np.testing.assert_allclose(g, w, rtol=1e-9, atol=1e-9)
        np.testing.assert_array_equal(got[6], want[6])
