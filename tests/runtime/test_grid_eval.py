"""Grid quality against the true map: the definitions, the seen cells, the report keys."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot.core.config import Config, load_config
from robot.core.geometry import SE2
from robot.core.gridmap import FREE, OCCUPIED, UNKNOWN, GridMap
from robot.mapping.occupancy import OccupancyGrid, logit
from robot.perception.radial_map import RadialMap
from robot.runtime.grid_eval import SeenRaster, recall_by_view, score_grid, thin_walls
from robot.runtime.headless import comparable, run_headless
from robot.sim.worldfile import load_world

RES = 0.1


def truth_with_wall() -> GridMap:
    """10 x 10 cells: a wall along row 5, outside (unknown) beyond row 7."""
    cells = np.full((10, 10), FREE, dtype=np.int8)
    cells[5, :] = OCCUPIED
    cells[8:, :] = UNKNOWN
    return GridMap(cells, RES, (0.0, 0.0, 0.0))


def grid_of(occupied: np.ndarray, free: np.ndarray | None = None) -> OccupancyGrid:
    lo = np.zeros(occupied.shape, dtype=np.float32)
    lo[occupied] = 2.0
    if free is not None:
        lo[free] = -2.0
    return OccupancyGrid(0.0, lo, RES, (0.0, 0.0), logit(0.65), logit(0.196))


def test_a_grid_one_cell_off_still_matches() -> None:
    truth = truth_with_wall()
    seen = np.zeros((10, 10), dtype=bool)
    seen[5, 2:8] = True
    occ = np.zeros((10, 10), dtype=bool)
    occ[6, 2:8] = True  # one cell off the wall
    s = score_grid(grid_of(occ), truth, seen)
    assert s.precision == 1.0 and s.recall == 1.0 and s.missed_obstacles == 0.0
    assert (s.occupied_cells, s.seen_obstacle_cells, s.occupied_outside) == (6, 6, 0)


def test_two_cells_off_is_wrong_and_outside_cells_are_set_apart() -> None:
    truth = truth_with_wall()
    seen = np.zeros((10, 10), dtype=bool)
    seen[5, 2:8] = True
    occ = np.zeros((10, 10), dtype=bool)
    occ[3, 2:8] = True  # two cells in front of the wall: false
    occ[9, 0:4] = True  # outside the building: left out
    free = np.zeros((10, 10), dtype=bool)
    free[5, 2:5] = True  # three seen wall cells marked free
    s = score_grid(grid_of(occ, free), truth, seen)
    assert s.precision == 0.0
    assert s.occupied_outside == 4 and s.occupied_cells == 10
    assert s.recall == 0.0
    assert s.missed_obstacles == pytest.approx(0.5)


def test_occupied_cells_beyond_the_true_map_are_outside() -> None:
    truth = truth_with_wall()
    lo = np.zeros((10, 20), dtype=np.float32)
    lo[5, 15] = 2.0  # x = 1.55 m: beyond the 1 m true map
    grid = OccupancyGrid(0.0, lo, RES, (0.0, 0.0), logit(0.65), logit(0.196))
    s = score_grid(grid, truth, np.zeros((10, 10), dtype=bool))
    assert s.precision is None and s.occupied_outside == 1
    assert s.recall is None and s.missed_obstacles is None


def test_seen_cells_run_from_the_camera_to_the_first_surface() -> None:
    truth = GridMap(np.zeros((40, 40), dtype=np.int8), RES, (0.0, 0.0, 0.0))
    bearing = np.radians(np.linspace(10.0, -10.0, 41))
    view = RadialMap(
        t=0.0,
        origin=np.zeros(2),
        bearing=bearing,
        range=np.full(41, 2.0),
        free_range=np.full(41, 2.0),
        points=np.zeros((41, 2)),
        point_columns=np.arange(41),
        heights=np.full(41, 0.5),
        max_range=6.0,
    )
    raster = SeenRaster(truth)
    raster.add(view, SE2(0.5, 2.0, 0.0))
    seen = raster.seen
    assert seen[20, 10] and seen[20, 24]  # along the ray, up to the surface at x = 2.5
    assert not seen[20, 27]  # behind it
    assert not seen[30, 15]  # outside the field of view
    assert raster.nearest[20, 24] == pytest.approx(1.95, abs=0.06)
    occ = np.zeros((40, 40), dtype=bool)
    occ[20, 24] = True
    truth_occ = GridMap(np.where(occ, OCCUPIED, FREE).astype(np.int8), RES, (0.0, 0.0, 0.0))
    by_view = recall_by_view(grid_of(occ), truth_occ, raster.nearest)
    assert by_view["0-2"] == 1.0 and by_view["2-3"] is None


def test_thin_walls_are_thin(config: Config) -> None:
    world = load_world("hallway")
    thin = thin_walls(world)
    assert all(w.thickness < 0.01 for w in thin.walls)
    assert all(d.thickness < 0.01 for d in thin.doors)
    assert thin.boxes == world.boxes and thin.people == world.people


@pytest.mark.slow
def test_headless_report_has_the_grid_figures() -> None:
    cfg = load_config(overrides={"sim.world": "reception", "sim.seed": 2})
    report = run_headless(cfg, task="drive", duration=2.0).report
    for key in ("grid_precision", "grid_recall", "grid_missed_obstacles"):
        for suffix in ("", "_true_pose"):
            v = report[key + suffix]
            assert v is None or 0.0 <= v <= 1.0, (key + suffix, v)
    assert report["grid_seen_obstacle_cells_true_pose"] > 0
    assert report["grid_update_ms_median"] > 0
    assert math.isfinite(report["grid_recall_true_pose"])
    diag = report["grid_diagnostics"]
    assert set(diag) >= {"thin_walls", "recall_by_view_m", "odometry_pose"}
    assert 0.0 <= diag["odometry_pose"]["grid_recall"] <= 1.0
    # Wall-clock figures aside, the report is a function of the seed.
    again = run_headless(cfg, task="drive", duration=2.0).report
    assert comparable(again) == comparable(report)
