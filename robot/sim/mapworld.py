"""A ROS map_server map (map.yaml + .pgm/.png) as a simulator world.

Free cells are floor; occupied and unknown cells are solid from the floor to
the ceiling (``World.solid``: 100 solid, 0 floor). The robot starts at the
given pose or, when none is given, on the free cell farthest from anything
solid (a distance transform), facing +x.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from robot.core.errors import WorldError
from robot.core.geometry import SE2
from robot.core.gridmap import FREE, OCCUPIED, GridMap, load_ros_map
from robot.sim.world import Surface, World

MAP_CEILING_HEIGHT = 2.6
"""Ceiling height of a map world, m (maps carry no heights)."""
MAP_WALL_SURFACE = Surface("posters", 170.0, (190, 180, 165), 0)
"""Look of the grid walls of a map world: textured so that stereo works."""


def load_map_world(path: str | Path, start: SE2 | None = None) -> World:
    """Load the map at ``path`` as a World; ``start`` overrides the chosen start pose."""
    p = Path(path)
    grid = load_ros_map(p)
    free = grid.free
    if not np.any(free):
        raise WorldError(p, "", "the map has no free cells: nothing to drive on")
    cells = np.where(free, FREE, OCCUPIED).astype(np.int8)
    solid = GridMap(np.ascontiguousarray(cells), grid.resolution, grid.origin)
    if start is None:
        start = most_clearance_pose(solid)
    else:
        rows, cols = solid.world_to_cell(np.array([[start.x, start.y]]))
        if not solid.inside(rows, cols)[0]:
            raise WorldError(p, "start", f"({start.x:g}, {start.y:g}) lies outside the map")
        if solid.cells[rows[0], cols[0]] != FREE:
            raise WorldError(
                p, "start", f"({start.x:g}, {start.y:g}) lies on a solid cell (occupied or unknown)"
            )
    return World(
        name=p.stem,
        source=str(p),
        start=start,
        solid=solid,
        ceiling_height=MAP_CEILING_HEIGHT,
        solid_surface=MAP_WALL_SURFACE,
    )


def most_clearance_pose(solid: GridMap) -> SE2:
    """Centre of the free cell farthest from any solid cell (the map border counts
    as solid), facing +x in the map frame."""
    free = (solid.cells == FREE).astype(np.uint8)
    padded = np.pad(free, 1, constant_values=0)
    dist = cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    r, c = np.unravel_index(int(np.argmax(dist)), dist.shape)
    xy = solid.cell_centers(np.array([r]), np.array([c]))[0]
    yaw = solid.origin[2]
    return SE2(float(xy[0]), float(xy[1]), math.remainder(yaw, 2 * math.pi))
