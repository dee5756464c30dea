"""``--save-map``: the grid of a short headless run written in the ROS map_server format."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robot.core.config import load_config
from robot.core.errors import InputError
from robot.core.gridmap import load_ros_map
from robot.mapping.occupancy import OccupancyGrid, load_grid
from robot.runtime.build import build
from robot.runtime.headless import run_headless
from robot.runtime.maps import save_run_map


@pytest.mark.slow
def test_save_map_of_a_short_headless_run(tmp_path: Path) -> None:
    cfg = load_config(overrides={"sim.world": "reception", "sim.seed": 1})
    result = run_headless(cfg, task="drive", duration=1.5)
    snap = result.assembly.robot.latest()
    assert snap is not None
    grid = snap.layers["grid"]
    assert isinstance(grid, OccupancyGrid) and grid.occupied.any() and grid.free.any()
    path = save_run_map(result.assembly, tmp_path / "maps")
    assert path == tmp_path / "maps" / "map.yaml"
    assert (tmp_path / "maps" / "map.pgm").is_file()
    back = load_grid(path, cfg.mapping.occupancy)
    assert back.origin == grid.origin and back.shape == grid.shape
    np.testing.assert_array_equal(back.occupied, grid.occupied)
    np.testing.assert_array_equal(back.free, grid.free)
    ros = load_ros_map(path)
    assert ros.origin == (grid.origin[0], grid.origin[1], 0.0)
    np.testing.assert_array_equal(ros.unknown, grid.unknown)


def test_save_map_without_a_grid_says_why(tmp_path: Path) -> None:
    cfg = load_config(overrides={"perception.dense_stereo.enabled": False})
    assembly = build(cfg)
    try:
        with pytest.raises(InputError, match="--save-map: nothing to save: the robot has not run"):
            save_run_map(assembly, tmp_path)
        assembly.robot.tick(0.0)
        with pytest.raises(InputError, match="no occupancy grid.*dense_stereo.enabled"):
            save_run_map(assembly, tmp_path)
    finally:
        assembly.close()
    assert not (tmp_path / "map.yaml").exists()


@pytest.mark.slow
def test_launch_headless_save_map(tmp_path: Path) -> None:
    import launch

    out = tmp_path / "run"
    code = launch.main(
        ["--headless", "--world", "reception", "--duration", "1", "--save-map", str(out)]
    )
    assert code == 0
    assert (out / "map.yaml").is_file() and (out / "map.pgm").is_file()
    assert "mode: trinary" in (out / "map.yaml").read_text()
