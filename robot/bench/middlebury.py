"""Real stereo pairs with ground truth: the Middlebury sets and scikit-image's motorcycle.

Middlebury (Scharstein and Szeliski 2002, 2003) sets live in one folder each
under a data directory, with the file names and the ground-truth scale of
the original distribution (``../shared/data/middlebury/README.md``): 0 in a
ground-truth image means unknown. scikit-image ships the Middlebury 2014
"motorcycle" pair (``skimage.data.stereo_motorcycle``, inf = unknown); it is
loaded only when asked for, so scikit-image stays a test/benchmark extra.

Every loader returns grey uint8 images and a float32 ground truth in pixels
with NaN where the disparity is unknown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from robot.core.errors import InputError


@dataclass(frozen=True)
class SetLayout:
    """File names and ground-truth encoding of one Middlebury set."""

    left: str
    right: str
    truth: str
    scale: float
    """Stored ground-truth value per pixel of disparity."""


LAYOUTS: dict[str, SetLayout] = {
    "tsukuba": SetLayout("im3.png", "im4.png", "disp3.pgm", 16.0),
    "venus": SetLayout("im2.png", "im6.png", "disp2.pgm", 8.0),
    "teddy": SetLayout("im2.png", "im6.png", "disp2.png", 4.0),
}
"""The sets the benchmark knows, in the order they are reported."""


@dataclass(frozen=True)
class StereoPair:
    """A rectified grey stereo pair and the left image's true disparity."""

    name: str
    left: NDArray[np.uint8]
    """Left (reference) image, grey (H, W)."""
    right: NDArray[np.uint8]
    """Right image, grey (H, W)."""
    truth: NDArray[np.float32]
    """Disparity of the left image (H, W), pixels; NaN = unknown."""

    @property
    def max_disparity(self) -> float:
        """Largest known true disparity, pixels."""
        return float(np.nanmax(self.truth))

    def disparity_range(self, multiple: int = 16) -> int:
        """Disparities to search for this set: the set's largest true
        disparity plus one, rounded up to ``multiple`` (OpenCV needs 16)."""
        return int(math.ceil((self.max_disparity + 1.0) / multiple) * multiple)


def _read(path: Path, flags: int, what: str) -> NDArray[np.generic]:
    if not path.is_file():
        raise InputError(path, what, "file not found")
    img = cv2.imread(str(path), flags)
    if img is None:
        raise InputError(path, what, "not a readable image")
    return img


def load_middlebury_set(folder: str | Path, name: str | None = None) -> StereoPair:
    """Load one Middlebury set from ``folder`` (named after the set by default)."""
    folder = Path(folder)
    name = folder.name if name is None else name
    if name not in LAYOUTS:
        known = ", ".join(LAYOUTS)
        raise InputError(folder, name, f"unknown Middlebury set (known: {known})")
    lay = LAYOUTS[name]
    left = _read(folder / lay.left, cv2.IMREAD_GRAYSCALE, "left image")
    right = _read(folder / lay.right, cv2.IMREAD_GRAYSCALE, "right image")
    raw = _read(folder / lay.truth, cv2.IMREAD_UNCHANGED, "ground truth")
    if raw.ndim == 3:
        raw = raw[..., 0]
    if left.shape != right.shape or raw.shape != left.shape:
        raise InputError(
            folder, name, f"sizes differ: left {left.shape}, right {right.shape}, truth {raw.shape}"
        )
    truth = raw.astype(np.float32) / np.float32(lay.scale)
    truth[raw == 0] = np.nan
    if not np.isfinite(truth).any():
        raise InputError(folder / lay.truth, "ground truth", "no known disparity")
    return StereoPair(name, left, right, truth)


def find_middlebury_sets(directory: str | Path) -> list[StereoPair]:
    """Every known set found in ``directory`` (one sub-folder per set)."""
    directory = Path(directory)
    if not directory.is_dir():
        raise InputError(directory, "", "Middlebury directory not found")
    pairs = [
        load_middlebury_set(directory / name, name)
        for name in LAYOUTS
        if (directory / name).is_dir()
    ]
    if not pairs:
        known = ", ".join(LAYOUTS)
        raise InputError(directory, "", f"no Middlebury set folder in it (looked for {known})")
    return pairs


def load_motorcycle() -> StereoPair:
    """scikit-image's Middlebury 2014 motorcycle pair (needs scikit-image)."""
    try:
        from skimage import data
    except ImportError as exc:
        raise InputError("skimage", "stereo_motorcycle", f"scikit-image is needed: {exc}") from None
    left, right, disp = data.stereo_motorcycle()
    grey_l = cv2.cvtColor(np.ascontiguousarray(left), cv2.COLOR_RGB2GRAY)
    grey_r = cv2.cvtColor(np.ascontiguousarray(right), cv2.COLOR_RGB2GRAY)
    truth = np.asarray(disp, dtype=np.float32).copy()
    truth[~np.isfinite(truth)] = np.nan
    return StereoPair("motorcycle", grey_l, grey_r, truth)


@dataclass(frozen=True)
class Scores:
    """Error rates of one disparity map against ground truth."""

    bad1: float
    """Percent of known pixels off by more than 1 px (no estimate = bad)."""
    bad2: float
    """Percent of known pixels off by more than 2 px (no estimate = bad)."""
    density: float
    """Percent of known pixels that have an estimate."""


def score(disparity: NDArray[np.floating], truth: NDArray[np.floating]) -> Scores:
    """bad-1, bad-2 and density of ``disparity`` (NaN = no estimate) on known truth."""
    if disparity.shape != truth.shape:
        raise ValueError(f"score: disparity {disparity.shape} and truth {truth.shape} differ")
    known = np.isfinite(truth)
    n = int(known.sum())
    if n == 0:
        raise ValueError("score: the ground truth has no known pixel")
    est = disparity[known].astype(np.float64)
    has = np.isfinite(est)
    err = np.where(has, np.abs(est - truth[known]), np.inf)
    return Scores(
        bad1=100.0 * float(np.count_nonzero(err > 1.0)) / n,
        bad2=100.0 * float(np.count_nonzero(err > 2.0)) / n,
        density=100.0 * float(np.count_nonzero(has)) / n,
    )
