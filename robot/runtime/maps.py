"""Saving the maps a run built (``launch.py --save-map DIR``).

The occupancy grid of the run's last snapshot is written in the ROS
map_server format (``map.yaml`` + ``map.pgm``, trinary, occupied_thresh
0.65, free_thresh 0.196, origin in the grid frame), so it opens in ROS
tools (map_server, RViz) and loads back with
:func:`robot.mapping.occupancy.load_grid`.
"""

from __future__ import annotations

from pathlib import Path

from robot.core.errors import InputError
from robot.mapping.occupancy import OccupancyGrid, save_grid
from robot.runtime.build import Assembly

MAP_NAME = "map"
"""Base name of the files written: map.yaml and map.pgm."""


def save_run_map(assembly: Assembly, directory: str | Path) -> Path:
    """Write the grid of the run's last snapshot to ``directory``; return the yaml path."""
    snapshot = assembly.robot.latest()
    grid = None if snapshot is None else snapshot.layers.get("grid")
    if not isinstance(grid, OccupancyGrid):
        why = (
            "the robot has not run yet"
            if snapshot is None
            else "no occupancy grid was built in this run (it needs "
            "perception.dense_stereo.enabled: true and at least one sensor set)"
        )
        raise InputError("command line", "--save-map", f"nothing to save: {why}")
    out = Path(directory)
    if out.exists() and not out.is_dir():
        raise InputError("command line", "--save-map", f"{out} exists and is not a directory")
    try:
        return save_grid(grid, out, MAP_NAME)
    except OSError as exc:
        raise InputError(
            "command line", "--save-map", f"cannot write to {out}: {exc.strerror or exc}"
        ) from None
