"""ROS map_server files: round trip, hand-written maps, negate, origin, bad input."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from robot.core.errors import MapError
from robot.core.gridmap import FREE, OCCUPIED, UNKNOWN, GridMap, load_ros_map, save_ros_map


def _grid() -> GridMap:
    rng = np.random.default_rng(0)
    cells = rng.choice(np.array([UNKNOWN, FREE, OCCUPIED], dtype=np.int8), size=(37, 53))
    return GridMap(cells, 0.05, (-1.25, 2.5, 0.0))


def test_round_trip_is_identical(tmp_path: Path) -> None:
    g = _grid()
    path = save_ros_map(g, tmp_path, "m")
    back = load_ros_map(path)
    np.testing.assert_array_equal(back.cells, g.cells)
    assert back.resolution == g.resolution and back.origin == g.origin


def test_hand_written_map_with_negate_and_origin(tmp_path: Path) -> None:
    # Image rows are stored top (max y) first: the black pixel at the top-left
    # is the cell at the largest y and smallest x.
    img = np.full((4, 5), 255, np.uint8)
    img[0, 0] = 0
    img[3, 4] = 128
    cv2.imwrite(str(tmp_path / "hand.png"), img)
    (tmp_path / "hand.yaml").write_text(
        "image: hand.png\nresolution: 0.5\norigin: [10.0, -2.0, 0.0]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    g = load_ros_map(tmp_path / "hand.yaml")
    assert g.shape == (4, 5)
    assert g.cells[3, 0] == OCCUPIED
    assert g.cells[0, 4] == UNKNOWN
    assert (g.cells == FREE).sum() == 18
    np.testing.assert_allclose(g.cell_centers([3], [0]), [[10.25, -0.25]])
    r, c = g.world_to_cell([[10.25, -0.25]])
    assert (r[0], c[0]) == (3, 0)
    (tmp_path / "neg.yaml").write_text(
        "image: hand.png\nresolution: 0.5\norigin: [0, 0, 0]\nnegate: 1\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    neg = load_ros_map(tmp_path / "neg.yaml")
    assert neg.cells[3, 0] == FREE and neg.cells[0, 0] == OCCUPIED


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("resolution: 0.05\norigin: [0, 0, 0]\n", "image: missing"),
        ("image: x.pgm\nresolution: -1\norigin: [0, 0, 0]\n", "resolution: must be > 0"),
        ("image: x.pgm\nresolution: 0.05\norigin: [0, 0]\n", "origin: expected"),
        ("image: nothere.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n", "image file not found"),
        ("image: x.pgm\nresolution: 0.05\norigin: [0, 0, 0]\ncolour: red\n", "colour: unknown"),
    ],
)
def test_bad_map_yaml(tmp_path: Path, text: str, match: str) -> None:
    (tmp_path / "x.pgm").write_bytes(b"P5\n2 2\n255\n\x00\x00\x00\x00")
    (tmp_path / "m.yaml").write_text(text)
    with pytest.raises(MapError, match=match):
        load_ros_map(tmp_path / "m.yaml")


def test_unreadable_image(tmp_path: Path) -> None:
    (tmp_path / "x.pgm").write_bytes(b"not an image")
    (tmp_path / "m.yaml").write_text("image: x.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(MapError, match="cannot decode"):
        load_ros_map(tmp_path / "m.yaml")


def test_real_willow_map_loads(shared_data: Path) -> None:
    g = load_ros_map(shared_data / "maps/willow/willow-full-0.05.yaml")
    assert g.shape == (945, 1165)
    assert 0.3 < g.free.mean() < 0.7
