"""Loading real stereo data and scoring disparity maps against it."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from robot.bench.middlebury import (
    LAYOUTS,
    find_middlebury_sets,
    load_middlebury_set,
    load_motorcycle,
    score,
)
from robot.core.errors import InputError


def _write_set(folder: Path, name: str, truth_px: np.ndarray) -> None:
    lay = LAYOUTS[name]
    folder.mkdir(parents=True)
    h, w = truth_px.shape
    rng = np.random.default_rng(0)
    cv2.imwrite(str(folder / lay.left), rng.integers(0, 255, (h, w, 3), dtype=np.uint8))
    cv2.imwrite(str(folder / lay.right), rng.integers(0, 255, (h, w, 3), dtype=np.uint8))
    stored = np.round(truth_px * lay.scale).astype(np.uint8)
    cv2.imwrite(str(folder / lay.truth), stored)


def test_set_is_loaded_with_its_scale_and_unknowns(tmp_path: Path) -> None:
    truth = np.full((10, 12), 5.0)
    truth[0, 0] = 0.0  # unknown
    truth[1, 1] = 2.5
    _write_set(tmp_path / "venus", "venus", truth)
    pair = load_middlebury_set(tmp_path / "venus")
    assert pair.name == "venus" and pair.left.dtype == np.uint8 and pair.left.ndim == 2
    assert np.isnan(pair.truth[0, 0])
    assert pair.truth[1, 1] == pytest.approx(2.5)
    assert pair.truth[5, 5] == pytest.approx(5.0)
    assert pair.max_disparity == pytest.approx(5.0)
    assert pair.disparity_range() == 16


def test_find_sets_and_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not found"):
        find_middlebury_sets(tmp_path / "missing")
    with pytest.raises(InputError, match="no Middlebury set"):
        find_middlebury_sets(tmp_path)
    _write_set(tmp_path / "teddy", "teddy", np.full((8, 8), 3.0))
    (tmp_path / "teddy" / LAYOUTS["teddy"].right).unlink()
    with pytest.raises(InputError, match="right image: file not found"):
        find_middlebury_sets(tmp_path)
    with pytest.raises(InputError, match="unknown Middlebury set"):
        load_middlebury_set(tmp_path / "teddy", "cones")


def test_score_counts_missing_estimates_as_bad() -> None:
    truth = np.array([[1.0, 2.0, np.nan, 4.0]])
    est = np.array([[1.5, 3.5, 7.0, np.nan]])
    s = score(est, truth)
    assert s.bad1 == pytest.approx(200.0 / 3)
    assert s.bad2 == pytest.approx(100.0 / 3)
    assert s.density == pytest.approx(200.0 / 3)
    with pytest.raises(ValueError, match="differ"):
        score(est[:, :2], truth)


def test_real_sets_load(shared_data: Path) -> None:
    pairs = find_middlebury_sets(shared_data / "middlebury")
    assert [p.name for p in pairs] == ["tsukuba", "venus", "teddy"]
    ranges = {p.name: p.disparity_range() for p in pairs}
    assert ranges == {"tsukuba": 16, "venus": 32, "teddy": 64}


def test_motorcycle_loads() -> None:
    pytest.importorskip("skimage")
    pair = load_motorcycle()
    assert pair.left.shape == pair.truth.shape == (500, 741)
    assert 0.85 < np.isfinite(pair.truth).mean() < 1.0
    assert pair.disparity_range() == 64
