"""The food tray: its image, taking and refilling food, a hand in the view."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot.core.camera import PinholeCamera, Rig
from robot.core.config import Config
from robot.sim.tray import FULL_TRAY_PIECES, TRAY_SIZE, FoodPiece, Tray


@pytest.fixture(scope="module")
def camera(config: Config) -> PinholeCamera:
    return Rig.from_config(config.rig).tray


def food_pixels(img: np.ndarray) -> float:
    """Jose's tray monitor: the fraction of non-black pixels."""
    return float((img.astype(np.float32).mean(axis=2) > 80).mean())


def test_full_tray_image_shows_the_covered_fraction(camera: PinholeCamera) -> None:
    rng = np.random.default_rng(1)
    tray = Tray.full(rng)
    assert tray.count == tray.capacity == FULL_TRAY_PIECES
    assert 0.2 < tray.fraction < 0.4  # Jose's tray started at 34 %
    img = tray.render(camera, rng)
    assert img.shape == (camera.height, camera.width, 3) and img.dtype == np.uint8
    assert food_pixels(img) == pytest.approx(tray.fraction, abs=0.03)
    # The tray itself is solid black and dull.
    dark = img.astype(np.float32).mean(axis=2) < 80
    assert float(np.median(img[dark])) < 25


def test_take_one_and_refill_change_the_fraction(camera: PinholeCamera) -> None:
    rng = np.random.default_rng(2)
    tray = Tray.full(rng)
    full = tray.fraction
    before = food_pixels(tray.render(camera, rng))
    assert tray.take_one(rng)
    assert tray.count == FULL_TRAY_PIECES - 1
    assert tray.fraction < full
    after = food_pixels(tray.render(camera, rng))
    assert after < before - 0.005
    while tray.count:
        assert tray.take_one(rng)
    assert tray.fraction == 0.0 and not tray.take_one(rng)
    assert food_pixels(tray.render(camera, rng)) < 0.002
    tray.refill()
    assert tray.count == FULL_TRAY_PIECES and tray.fraction == pytest.approx(full)


def test_fraction_is_the_area_of_the_pieces() -> None:
    pieces = [FoodPiece(0.1, 0.1, 0.03, (240, 200, 80)), FoodPiece(0.3, 0.2, 0.02, (240, 140, 100))]
    tray = Tray(pieces)
    area = math.pi * (0.03**2 + 0.02**2)
    assert tray.fraction == pytest.approx(area / (TRAY_SIZE[0] * TRAY_SIZE[1]))


def test_a_hand_adds_bright_pixels_but_not_food(camera: PinholeCamera) -> None:
    rng = np.random.default_rng(3)
    tray = Tray.full(rng)
    fraction = tray.fraction
    plain = food_pixels(tray.render(camera, rng))
    tray.show_hand(rng, reach=0.5)
    with_hand = food_pixels(tray.render(camera, rng))
    assert with_hand > plain + 0.03
    assert tray.fraction == fraction
    tray.hide_hand()
    assert food_pixels(tray.render(camera, rng)) == pytest.approx(plain, abs=0.005)


def test_same_seed_same_tray_and_image(camera: PinholeCamera) -> None:
    a = Tray.full(np.random.default_rng(5))
    b = Tray.full(np.random.default_rng(5))
    assert a.pieces == b.pieces
    assert np.array_equal(
        a.render(camera, np.random.default_rng(9)), b.render(camera, np.random.default_rng(9))
    )
    assert not np.array_equal(
        a.render(camera, np.random.default_rng(9)), a.render(camera, np.random.default_rng(10))
    )


def test_bad_tray_input_is_refused() -> None:
    with pytest.raises(ValueError, match="piece 0 .* is not inside"):
        Tray([FoodPiece(0.0, 0.1, 0.03, (255, 255, 255))])
    with pytest.raises(ValueError, match="do not fit"):
        Tray.full(np.random.default_rng(0), pieces=500)
    tray = Tray.full(np.random.default_rng(0))
    with pytest.raises(ValueError, match="image size 8x6"):
        tray.render(PinholeCamera(8, 6, 10.0, 10.0, 4.0, 3.0), np.random.default_rng(0))
    with pytest.raises(TypeError, match="PinholeCamera"):
        tray.render("tray", np.random.default_rng(0))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="reach must be within"):
        tray.show_hand(np.random.default_rng(0), reach=1.5)
