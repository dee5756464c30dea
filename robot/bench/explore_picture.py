"""The end state of an exploration run as a picture, against the simulator's truth.

``python launch.py bench explore --pictures DIR`` writes one per run. It is
what tells why a run stopped short: a doorway the free space closed behind
the robot, low-obstacle marks and their shadows in a doorway, a room seen
only through a wedge. Drawn in the world frame (which the merged free space
shares in the simulator), ``scale`` pixels per free-space cell, north up.

Colours (BGR):

- dark grey: truly solid in the robot's height band; light grey: floor the
  robot's footprint can reach from the start (what coverage counts);
- pale orange: seen but not free; light green: merged free space; green:
  free space where the robot's centre fits (clearance of the body radius in
  the free space alone, without the planner's doorway passages and track);
- red: free space on a truly solid cell (``free_space_false_m2``);
- orange: well localised obstacle marks; magenta: low-obstacle marks;
- blue: the true path; magenta rings: the planner's last frontiers;
- the wall model's segments: walls black, closed doors dark red, open doors
  cyan, doors yellow, other objects olive.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from robot.mapping.free_space import FREE, LOW, OBSTACLE, SEEN, FreeSpace
from robot.mapping.walls import CLOSED_DOOR, DOOR, OPEN_DOOR, OTHER, WALL, WallModel
from robot.planning import raster
from robot.sim import truth
from robot.sim.world import World

_KIND_COLOURS = {
    WALL: (0, 0, 0),
    CLOSED_DOOR: (0, 0, 160),
    OPEN_DOOR: (255, 255, 0),
    DOOR: (0, 220, 255),
    OTHER: (0, 128, 128),
}


def end_state_picture(
    world: World,
    free: FreeSpace,
    *,
    radius: float,
    body_height: float,
    path: NDArray[np.float64],
    walls: WallModel | None = None,
    frontiers: NDArray[np.float64] | None = None,
    scale: int = 4,
) -> NDArray[np.uint8]:
    """The picture (H, W, 3) uint8 BGR of ``free`` over ``world``'s truth.

    ``path`` (N, 2) are true positions (world frame, m), ``frontiers`` (F, 2)
    the planner's frontier centres (model frame, m), ``radius`` and
    ``body_height`` the robot's (m).
    """
    path = np.asarray(path, dtype=np.float64)
    if path.ndim != 2 or path.shape[1] != 2:
        raise ValueError(f"end_state_picture: path must be (N, 2), got {path.shape}")
    if not (isinstance(scale, int) and 1 <= scale <= 16):
        raise ValueError(f"end_state_picture: scale must be an int in 1..16, got {scale!r}")
    res = free.resolution
    reach = truth.reachable_floor(world, radius, res, body_height)
    occ = truth.true_occupancy(world, res, body_height)
    h, w = reach.cells.shape
    ox, oy = reach.origin[0], reach.origin[1]
    img = np.full((h, w, 3), 255, np.uint8)
    img[reach.cells == 0] = (225, 225, 225)
    solid = occ.cells == 100
    img[solid] = (90, 90, 90)

    # The free-space cell under each truth cell's centre.
    ys, xs = np.mgrid[0:h, 0:w]
    j = np.floor((ox + (xs + 0.5) * res - free.origin[0]) / res).astype(np.intp)
    i = np.floor((oy + (ys + 0.5) * res - free.origin[1]) / res).astype(np.intp)
    fh, fw = free.shape
    inside = (i >= 0) & (i < fh) & (j >= 0) & (j < fw)
    cells = np.zeros((h, w), np.uint8)
    cells[inside] = free.cells[i[inside], j[inside]]
    centre_fits = np.zeros((h, w), bool)
    fits = raster.clearance(free.free, res) >= radius
    centre_fits[inside] = fits[i[inside], j[inside]]
    is_free = (cells & FREE) > 0
    img[((cells & SEEN) > 0) & ~is_free] = (200, 230, 255)
    img[is_free] = (140, 230, 140)
    img[is_free & centre_fits] = (60, 170, 60)
    img[is_free & solid] = (0, 0, 255)
    img[(cells & OBSTACLE) > 0] = (0, 140, 255)
    img[(cells & LOW) > 0] = (200, 0, 200)

    img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)

    def px(p: NDArray[np.float64]) -> tuple[int, int]:
        return (int((p[0] - ox) / res * scale), int((p[1] - oy) / res * scale))

    if walls is not None:
        segs = zip(walls.segment_start, walls.segment_end, walls.segment_kind, strict=True)
        for a, b, kind in segs:
            colour = _KIND_COLOURS.get(int(kind), (0, 0, 0))
            cv2.line(img, px(a), px(b), colour, max(1, scale // 2))
    if path.shape[0] >= 2:
        pts = np.array([px(p) for p in path], np.int32).reshape(-1, 1, 2)
        cv2.polylines(img, [pts], False, (255, 0, 0), 1)
    if frontiers is not None:
        for f in np.asarray(frontiers, dtype=np.float64).reshape(-1, 2):
            cv2.circle(img, px(f), 2 * scale, (255, 0, 255), max(1, scale // 2))
    return np.ascontiguousarray(img[::-1])
