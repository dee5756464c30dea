"""End-state picture of an exploration run: each class of cell in its colour,
the path drawn, bad input named."""

from __future__ import annotations

import numpy as np
import pytest

from robot.bench.explore_picture import end_state_picture
from robot.core.geometry import SE2
from robot.core.gridmap import GridMap
from robot.mapping.free_space import FREE, LOW, SEEN, FreeSpace
from robot.sim import truth
from robot.sim.world import World

RES = 0.05


def room() -> World:
    """A 4 x 3 m room with a solid border two cells thick."""
    cells = np.zeros((60, 80), dtype=np.int8)
    cells[:2, :] = cells[-2:, :] = cells[:, :2] = cells[:, -2:] = 100
    return World(
        name="room",
        source="room.yaml",
        start=SE2(1.0, 1.5, 0.0),
        solid=GridMap(cells, RES, (0.0, 0.0, 0.0)),
    )


def free_space() -> FreeSpace:
    """Free x 0.5..2.5, y 0.5..2.5, spilling onto the west wall at y 1.0..1.5;
    a low-obstacle mark at x 3.0..3.2, y 1.0..1.2 (seen, not free)."""
    cells = np.zeros((60, 80), np.uint8)
    cells[10:50, 10:50] = FREE | SEEN
    cells[20:30, 0:10] = FREE | SEEN
    cells[20:24, 60:64] = SEEN | LOW
    return FreeSpace(0.0, np.zeros((0, 2)), cells, (0.0, 0.0), RES, SE2(), 0.0)


def pixel(img: np.ndarray, x: float, y: float, scale: int) -> tuple[int, int, int]:
    """BGR of the picture at world (x, y): it covers the truth rasters' frame,
    north up."""
    (ox, oy), _ = truth.raster_frame(room(), RES)
    row = img.shape[0] - 1 - int((y - oy) / RES * scale)
    col = int((x - ox) / RES * scale)
    b, g, r = img[row, col]
    return int(b), int(g), int(r)


def test_each_kind_of_cell_has_its_colour() -> None:
    scale = 2
    img = end_state_picture(
        room(),
        free_space(),
        radius=0.3,
        body_height=1.35,
        path=np.array([[1.0, 2.8], [3.5, 2.8]]),
        scale=scale,
    )
    _, (h, w) = truth.raster_frame(room(), RES)
    assert img.shape == (h * scale, w * scale, 3) and img.dtype == np.uint8
    assert pixel(img, 1.5, 1.5, scale) == (60, 170, 60)  # free, the centre fits
    assert pixel(img, 0.6, 0.6, scale) == (140, 230, 140)  # free, too near its edge
    assert pixel(img, 0.02, 1.2, scale) == (0, 0, 255)  # free on the true wall
    assert pixel(img, 3.1, 1.1, scale) == (200, 0, 200)  # low-obstacle mark
    assert pixel(img, 3.5, 0.6, scale) == (225, 225, 225)  # reachable, not covered
    assert pixel(img, 3.98, 2.5, scale) == (90, 90, 90)  # solid
    assert pixel(img, 2.0, 2.8, scale) == (255, 0, 0)  # the path


def test_bad_input_is_named() -> None:
    with pytest.raises(ValueError, match="path must be"):
        end_state_picture(room(), free_space(), radius=0.3, body_height=1.35, path=np.zeros(4))
    with pytest.raises(ValueError, match="scale must be"):
        end_state_picture(
            room(), free_space(), radius=0.3, body_height=1.35, path=np.zeros((0, 2)), scale=0
        )
