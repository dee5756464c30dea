"""Ground truth of a simulated world, for evaluating mapping and exploration.

- :func:`true_occupancy`: which cells of a grid an obstacle occupies within a
  band of heights above the floor (exact overlap of each shape with each
  square cell).
- :func:`reachable_floor`: the floor the robot's round footprint can reach
  from the start (what a complete exploration can see as free).
- :func:`true_walls`, :func:`true_doors`: the wall lines (for the spine
  error of the wall model) and the doors, in the world frame.

Grids follow :class:`~robot.core.gridmap.GridMap` (row i along +y, column j
along +x, cell (0, 0) at ``origin``) and cover the world's bounds plus a
margin; their origin sits on a multiple of the resolution (or, in a map
world, on the map's own cell grid).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from robot.core.gridmap import FREE, OCCUPIED, UNKNOWN, GridMap
from robot.sim.body import Obstacles, segment_segment
from robot.sim.world import World

_EPS = 1e-9
"""Shapes that only touch a cell (no common area) leave it free, m."""
MARGIN_CELLS = 2
"""Cells of margin around the world bounds."""


@dataclass(frozen=True)
class TrueWall:
    """One straight segment of a wall, doorways included (a wall spine piece)."""

    wall: str
    """Name of the wall."""
    segment: int
    """Index of the segment along the wall's polyline."""
    start: tuple[float, float]
    """Start point (x, y), world frame, m."""
    end: tuple[float, float]
    """End point (x, y), world frame, m."""
    height: float
    """Wall height, m."""

    @property
    def length(self) -> float:
        return math.dist(self.start, self.end)

    @property
    def direction(self) -> float:
        """Direction of the segment, rad."""
        return math.atan2(self.end[1] - self.start[1], self.end[0] - self.start[0])


@dataclass(frozen=True)
class TrueDoor:
    """A door as a mapper should find it."""

    name: str
    wall: str
    """Name of the wall the door sits in."""
    center: tuple[float, float]
    """Middle of the doorway (x, y), world frame, m."""
    width: float
    """Doorway width, m."""
    is_open: bool
    """The leaf is swung open (more than 5 degrees)."""
    open_deg: float
    """Opening angle as in the world file, degrees."""
    jambs: tuple[tuple[float, float], tuple[float, float]]
    """The two jambs (x, y), world frame, m, in the wall's direction."""
    direction: float
    """Direction of the wall at the door, rad."""


def true_walls(world: World) -> list[TrueWall]:
    """Every straight wall segment of the world (empty for a map world)."""
    out: list[TrueWall] = []
    for w in world.walls:
        for k, (a, b) in enumerate(w.segments()):
            out.append(
                TrueWall(
                    w.name, k, (float(a[0]), float(a[1])), (float(b[0]), float(b[1])), w.height
                )
            )
    return out


def true_doors(world: World) -> list[TrueDoor]:
    """Every door of the world with its doorway (empty for a map world)."""
    out: list[TrueDoor] = []
    for d in world.doors:
        gap = d.gap_segment()
        a, b = (gap[0], gap[1]) if d.hinge_at_start else (gap[1], gap[0])
        centre = 0.5 * (a + b)
        out.append(
            TrueDoor(
                d.name,
                d.wall,
                (float(centre[0]), float(centre[1])),
                d.width,
                d.is_open,
                d.open_deg,
                ((float(a[0]), float(a[1])), (float(b[0]), float(b[1]))),
                math.atan2(b[1] - a[1], b[0] - a[0]),
            )
        )
    return out


def raster_frame(
    world: World, resolution: float, margin_cells: int = MARGIN_CELLS
) -> tuple[tuple[float, float], tuple[int, int]]:
    """Origin (x, y) and shape (H, W) of a grid covering the world's bounds."""
    if not (resolution > 0 and math.isfinite(resolution)):
        raise ValueError(f"resolution must be a positive number, got {resolution}")
    xmin, ymin, xmax, ymax = world.bounds()
    ax, ay = (world.solid.origin[0], world.solid.origin[1]) if world.solid is not None else (0, 0)
    j0 = math.floor((xmin - ax) / resolution + 1e-9) - margin_cells
    i0 = math.floor((ymin - ay) / resolution + 1e-9) - margin_cells
    j1 = math.ceil((xmax - ax) / resolution - 1e-9) + margin_cells
    i1 = math.ceil((ymax - ay) / resolution - 1e-9) + margin_cells
    return (ax + j0 * resolution, ay + i0 * resolution), (i1 - i0, j1 - j0)


def true_occupancy(world: World, resolution: float, z_max: float, people: bool = True) -> GridMap:
    """Cells where an obstacle reaches into the band from the floor to ``z_max``.

    100 where any obstacle's footprint overlaps the cell (positive common
    area) and the obstacle's vertical extent meets [0, z_max]; 0 elsewhere
    inside the building; -1 outside it (cells connected to the grid border
    without crossing an obstacle). Walls above doorways (lintels) count from
    the door's height up; open leaves as they stand. ``people=False`` leaves
    the people out (the static map).
    """
    origin, shape = raster_frame(world, resolution)
    occ = np.zeros(shape, dtype=bool)
    ras = _Raster(origin, shape, resolution)

    def meets(z_lo: float, z_hi: float) -> bool:
        return z_lo < z_max and z_hi > 0.0

    for piece in world.wall_pieces():
        if meets(0.0, piece.owner.height):
            ras.capsule(
                occ,
                piece.start,
                piece.end,
                piece.owner.thickness / 2.0,
                flush_a=not piece.starts_at_vertex,
                flush_b=not piece.ends_at_vertex,
            )
    for d in world.doors:
        wall = world.wall(d.wall)
        if meets(d.height, wall.height):
            g = d.gap_segment()
            ras.capsule(occ, g[0], g[1], wall.thickness / 2.0, flush_a=True, flush_b=True)
        if meets(0.0, d.height):
            leaf = d.leaf_segment()
            ras.capsule(occ, leaf[0], leaf[1], d.thickness / 2.0, flush_a=True, flush_b=True)
    for p in world.pillars:
        if meets(0.0, p.height):
            ras.circle(occ, np.array(p.center), p.radius)
    if people:
        for person in world.people:
            if meets(0.0, person.height):
                ras.circle(occ, np.array(person.position), person.radius)
    for b in world.boxes:
        if meets(0.0, b.height):
            ras.polygon(occ, b.corners())
    if world.solid is not None and meets(0.0, world.ceiling_height):
        ras.grid(occ, world.solid)

    cells = np.where(occ, OCCUPIED, FREE).astype(np.int8)
    labels, _ = ndimage.label(~occ)
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    border = border[border > 0]
    cells[np.isin(labels, border)] = UNKNOWN
    return GridMap(cells, resolution, (origin[0], origin[1], 0.0))


def reachable_centres(
    world: World, radius: float, resolution: float, body_height: float = 0.0, people: bool = True
) -> GridMap:
    """Cells whose centre the robot's centre can reach from the start: 0, else 100.

    A centre is reachable when the disk of ``radius`` fits there (clearance
    >= radius) and it connects to the start through such cells (4-connected
    flood fill). Lintels lower than ``body_height`` close their doorways.
    """
    origin, _, reach = _reachable(world, radius, resolution, body_height, people)
    return GridMap(
        np.where(reach, FREE, OCCUPIED).astype(np.int8), resolution, (origin[0], origin[1], 0.0)
    )


def reachable_floor(
    world: World, radius: float, resolution: float, body_height: float = 0.0, people: bool = True
) -> GridMap:
    """Floor the robot's footprint can cover from the start: 0, else 100.

    The reachable centres (:func:`reachable_centres`) dilated by ``radius``.
    The reachable region extends beyond its outermost cell centres by their
    clearance in excess of ``radius`` (at most a cell); the dilation adds
    that slack, so a flat wall's floor edge is exact and not a cell short.
    """
    origin, clear, reach = _reachable(world, radius, resolution, body_height, people)
    if not np.any(reach):
        return GridMap(
            np.full(reach.shape, OCCUPIED, dtype=np.int8), resolution, (origin[0], origin[1], 0.0)
        )
    dist, idx = ndimage.distance_transform_edt(~reach, sampling=resolution, return_indices=True)
    slack = np.clip(clear[idx[0], idx[1]] - radius, 0.0, resolution)
    floor = (dist - slack <= radius + 1e-9) & (clear > 0.0)
    return GridMap(
        np.where(floor, FREE, OCCUPIED).astype(np.int8), resolution, (origin[0], origin[1], 0.0)
    )


def _reachable(
    world: World, radius: float, resolution: float, body_height: float, people: bool
) -> tuple[tuple[float, float], NDArray[np.float64], NDArray[np.bool_]]:
    """Raster origin, clearance raster (capped) and the reachable-centre mask."""
    if not (radius > 0 and math.isfinite(radius)):
        raise ValueError(f"radius must be a positive number, got {radius}")
    origin, shape = raster_frame(world, resolution)
    obstacles = Obstacles.from_world(world, z_max=body_height, people=people)
    clear = obstacles.clearance_raster(origin, shape, resolution, cap=radius + 2 * resolution)
    fits = clear >= radius - 1e-9
    labels, _ = ndimage.label(fits)
    sx, sy = world.start.x, world.start.y
    j = (sx - origin[0]) / resolution - 0.5
    i = (sy - origin[1]) / resolution - 0.5
    # The start cell, or failing that the nearest fitting cell within 1.5 cells.
    best: tuple[float, int] | None = None
    for di in (0, -1, 1, -2, 2):
        for dj in (0, -1, 1, -2, 2):
            ii, jj = int(round(i)) + di, int(round(j)) + dj
            if 0 <= ii < shape[0] and 0 <= jj < shape[1] and labels[ii, jj] > 0:
                dist = math.hypot(ii - i, jj - j)
                if dist <= 1.5 and (best is None or dist < best[0]):
                    best = (dist, int(labels[ii, jj]))
    reach = labels == best[1] if best is not None else np.zeros(shape, dtype=bool)
    return origin, clear, reach


def floor_area(grid: GridMap) -> float:
    """Area of the free (0) cells of a grid, m^2."""
    return float(np.count_nonzero(grid.cells == FREE)) * grid.resolution**2


# --------------------------------------------------------------------------- raster


class _Raster:
    """Marks the cells of an axis-aligned grid that a shape overlaps."""

    def __init__(
        self, origin: tuple[float, float], shape: tuple[int, int], resolution: float
    ) -> None:
        self.ox, self.oy = origin
        self.h, self.w = shape
        self.res = resolution

    def _window(
        self, lo: NDArray[np.float64], hi: NDArray[np.float64]
    ) -> tuple[int, int, int, int] | None:
        j0 = max(0, math.floor((lo[0] - self.ox) / self.res))
        j1 = min(self.w, math.ceil((hi[0] - self.ox) / self.res))
        i0 = max(0, math.floor((lo[1] - self.oy) / self.res))
        i1 = min(self.h, math.ceil((hi[1] - self.oy) / self.res))
        if j0 >= j1 or i0 >= i1:
            return None
        return i0, i1, j0, j1

    def _centres(self, i0: int, i1: int, j0: int, j1: int) -> NDArray[np.float64]:
        xs = self.ox + (np.arange(j0, j1) + 0.5) * self.res
        ys = self.oy + (np.arange(i0, i1) + 0.5) * self.res
        return np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)

    def capsule(
        self,
        occ: NDArray[np.bool_],
        a: NDArray[np.float64],
        b: NDArray[np.float64],
        half: float,
        flush_a: bool,
        flush_b: bool,
    ) -> None:
        """A wall piece: the rectangle of width 2*half along a-b, with round caps at
        wall vertices (where pieces join) and flat ends at jambs."""
        a = np.asarray(a, dtype=np.float64)
        b = np.asarray(b, dtype=np.float64)
        length = float(np.linalg.norm(b - a))
        if length > 0 and (flush_a or flush_b):
            u = (b - a) / length
            n = np.array([-u[1], u[0]])
            ra = a if flush_a else a - half * u
            rb = b if flush_b else b + half * u
            self.polygon(
                occ, np.array([ra + half * n, ra - half * n, rb - half * n, rb + half * n])
            )
            if not flush_a:
                self.circle(occ, a, half)
            if not flush_b:
                self.circle(occ, b, half)
            return
        win = self._window(np.minimum(a, b) - half, np.maximum(a, b) + half)
        if win is None:
            return
        i0, i1, j0, j1 = win
        c = self._centres(*win)
        h = self.res / 2.0 - _EPS
        inside = np.all(np.abs(c - a) <= h, axis=1)
        corners = np.array([[-h, -h], [h, -h], [h, h], [-h, h]])
        q0 = (c[:, None, :] + corners[None]).reshape(-1, 2)
        q1 = (c[:, None, :] + np.roll(corners, -1, axis=0)[None]).reshape(-1, 2)
        dist, _ = segment_segment(a[None], b[None], q0, q1)
        d = dist.reshape(-1, 4).min(axis=1)
        hit = inside | (d < half)
        occ[i0:i1, j0:j1] |= hit.reshape(i1 - i0, j1 - j0)

    def circle(self, occ: NDArray[np.bool_], c: NDArray[np.float64], r: float) -> None:
        win = self._window(c - r, c + r)
        if win is None:
            return
        i0, i1, j0, j1 = win
        p = self._centres(*win)
        h = self.res / 2.0 - _EPS
        nearest = np.clip(c[None], p - h, p + h)
        hit = np.linalg.norm(nearest - c[None], axis=1) < r
        occ[i0:i1, j0:j1] |= hit.reshape(i1 - i0, j1 - j0)

    def polygon(self, occ: NDArray[np.bool_], poly: NDArray[np.float64]) -> None:
        """A convex polygon (K, 2): separating-axis test against each cell square."""
        win = self._window(poly.min(axis=0), poly.max(axis=0))
        if win is None:
            return
        i0, i1, j0, j1 = win
        p = self._centres(*win)
        h = self.res / 2.0 - _EPS
        edges = np.roll(poly, -1, axis=0) - poly
        axes = [np.array([1.0, 0.0]), np.array([0.0, 1.0])]
        for e in edges:
            n = np.array([-e[1], e[0]])
            norm = float(np.linalg.norm(n))
            if norm > 0:
                axes.append(n / norm)
        hit = np.ones(len(p), dtype=bool)
        for ax in axes:
            proj = poly @ ax
            lo, hi = proj.min(), proj.max()
            cp = p @ ax
            rad = h * (abs(ax[0]) + abs(ax[1]))
            hit &= (cp + rad > lo) & (cp - rad < hi)
        occ[i0:i1, j0:j1] |= hit.reshape(i1 - i0, j1 - j0)

    def grid(self, occ: NDArray[np.bool_], solid: GridMap) -> None:
        """The solid cells of a map world (outside the map counts as solid)."""
        mask = np.pad(solid.occupied, 1, constant_values=True)
        sr = solid.resolution
        ox, oy, yaw = solid.origin
        if abs(yaw) > 1e-12:
            self._grid_sampled(occ, solid)
            return
        ox, oy = ox - sr, oy - sr
        rows, cols = np.nonzero(mask)
        # Index ranges of target cells overlapping each solid source cell.
        c0 = np.floor((ox + cols * sr - self.ox) / self.res + 1e-7).astype(np.int64)
        c1 = np.ceil((ox + (cols + 1) * sr - self.ox) / self.res - 1e-7).astype(np.int64)
        r0 = np.floor((oy + rows * sr - self.oy) / self.res + 1e-7).astype(np.int64)
        r1 = np.ceil((oy + (rows + 1) * sr - self.oy) / self.res - 1e-7).astype(np.int64)
        c0, c1 = np.clip(c0, 0, self.w), np.clip(c1, 0, self.w)
        r0, r1 = np.clip(r0, 0, self.h), np.clip(r1, 0, self.h)
        ok = (c1 > c0) & (r1 > r0)
        c0, c1, r0, r1 = c0[ok], c1[ok], r0[ok], r1[ok]
        diff = np.zeros((self.h + 1, self.w + 1), dtype=np.int32)
        np.add.at(diff, (r0, c0), 1)
        np.add.at(diff, (r0, c1), -1)
        np.add.at(diff, (r1, c0), -1)
        np.add.at(diff, (r1, c1), 1)
        cover = np.cumsum(np.cumsum(diff, axis=0), axis=1)[: self.h, : self.w]
        occ |= cover > 0
        # Cells reaching beyond the map are solid too (the map's edge is a wall).
        sh, sw = solid.shape
        x0, y0 = solid.origin[0], solid.origin[1]
        xs = self.ox + np.arange(self.w) * self.res
        ys = self.oy + np.arange(self.h) * self.res
        in_x = (xs >= x0 - 1e-7) & (xs + self.res <= x0 + sw * sr + 1e-7)
        in_y = (ys >= y0 - 1e-7) & (ys + self.res <= y0 + sh * sr + 1e-7)
        occ |= ~(in_y[:, None] & in_x[None, :])

    def _grid_sampled(self, occ: NDArray[np.bool_], solid: GridMap) -> None:
        """Rotated maps: a cell is solid when any of 4x4 samples in it is."""
        k = 4
        offs = (np.arange(k) + 0.5) / k
        hit = np.zeros((self.h, self.w), dtype=bool)
        xs = self.ox + np.arange(self.w) * self.res
        ys = self.oy + np.arange(self.h) * self.res
        for fy in offs:
            for fx in offs:
                pts = np.stack(np.meshgrid(xs + fx * self.res, ys + fy * self.res), axis=-1)
                r, c = solid.world_to_cell(pts.reshape(-1, 2))
                inside = solid.inside(r, c)
                s = np.ones(len(r), dtype=bool)
                s[inside] = solid.occupied[r[inside], c[inside]]
                hit |= s.reshape(self.h, self.w)
        occ |= hit
