"""Occupancy grid from radial maps (Jose, section 4.1.1; Moravec and Elfes).

A 2D grid holds the log-odds that each cell is occupied; every cell starts
at 0 (probability 50%). Each radial map, placed at the robot's pose in the
grid frame, is one sensor reading.

The grid frame is the odometry frame corrected for its drift, and equals it
at the start. The pose of a reading is predicted from a reference pose when
one is given (the pipeline gives the wall model's pose: the odometry with
its heading corrected by the walls, ``mapping.occupancy.wall_model_pose``),
else from the odometry; when ``scan_match.enabled`` the prediction is then
matched against the grid built so far (:mod:`robot.mapping.scan_match`)
and corrected where the match is well conditioned. The correction from
odometry to grid is ``OccupancyGrid.correction``; without either the grid
stays in the odometry frame (``frame`` 'odom').

The inverse sensor model of a reading, per image column:

- Uncertainty region. Stereo range error grows with the square of the
  range: a disparity error ``disparity_sigma`` gives ``sigma_r = r^2 /
  (fx * baseline) * disparity_sigma`` (floored at ``min_range_sigma``). The
  radial map's column maximum of noisy disparities reads ranges short, so
  the obstacle is expected at the depth of the reported disparity less
  ``range_bias``. With the surface at D ~ N(r, sigma_r) and the obstacle
  solid for ``obstacle_depth`` behind it, a cell at distance s along the ray
  is free when D > s, occupied when it lies in the obstacle and occluded
  (no information) behind that (:func:`ray_logodds`). From ``hit_sigmas``
  sigmas before the expected range to ``obstacle_depth`` behind it the
  probability rises smoothly from free to occupied; a single reading moves a
  cell by at most ``hit_logodds`` up or ``miss_logodds`` down.
- Free ray. Nearer than the region the ray is plainly free (``-miss_logodds``),
  from where the level head's view reaches down to ``low_obstacle_height``
  (nearer, it looks over low obstacles). A column without an obstacle is
  free up to its free extent less the same margin, or, when that extent
  reaches the radial map's range limit (the view ends there, not at an
  obstacle), up to the limit. Only cells wholly inside
  the seen region are freed, so a ray grazing a surface does not free the
  cells the surface cuts.
- Obstacles are judged at the far side of each cell along the ray (a cell
  is occupied when an obstacle reaches into any part of it, as in the true
  map). A cell several columns touch takes the largest change: an obstacle
  seen by one column is not erased by its neighbour's ray.
- Readings beyond ``max_range`` add nothing. A column just beyond an
  occluding edge (its range exceeds a neighbour's within ``edge_columns`` by
  more than ``edge_jump``: stereo windows there mix foreground and background
  depths) adds no obstacle evidence and is freed only up to the occluder's
  range less the margin, so its mixed reading neither invents an obstacle
  behind the edge nor frees the occluder's cells.
- The right camera's occlusion band: just left of a foreground object's left
  edge the right camera cannot see the background, over a band as wide as
  the disparity step, and the matcher spreads the foreground's disparity
  over it (the object looks wider to the left). Those columns
  (:func:`left_rim`: ``occlusion_spread`` times the step, at most
  ``occlusion_columns``) add no obstacle evidence and are freed only up to
  their range less the margin, when the object goes on beyond the band; an
  object narrower than its band keeps all its columns.
- Range-weighted hits: beyond ``hit_full_range`` a reading's obstacle evidence
  falls with the square of its range (as its range uncertainty grows), so a
  far obstacle takes several consistent readings to mark, while free
  evidence keeps its weight.

Readings at 10 Hz from nearly one viewpoint are far from independent: a
change ``e`` takes a cell no further than ``evidence_repeats * e``
(:func:`integrate`), and changes below ``min_evidence`` are dropped, so weak
evidence repeated many times does not pile up into certainty. Log-odds are
clamped to ``[min_logodds, max_logodds]``: probabilities stay bounded and a
cell flips within a few readings when an obstacle appears or leaves.
Obstacles are the cells above ``occupied_threshold``, free space the cells
below ``free_threshold``; the rest is unknown.

Fast: the seen region of a reading is one polygon filled with
``cv2.fillPoly`` and eroded by one cell; the column rules and the sampling of
the uncertainty regions (at half-cell steps along every column with an
obstacle) are compiled loops (:func:`_k_column_ends`, :func:`_k_hit_band`)
whose numpy twins give identical results where numba is missing. The grid grows
in steps (``grow_margin``) when a reading reaches beyond it, up to
``max_size``; its origin always lies on a multiple of the resolution, so its
cells line up with any grid of that resolution anchored at the frame origin.

Maps are saved and loaded in the ROS map_server format (trinary,
occupied_thresh 0.65, free_thresh 0.196) through :mod:`robot.core.gridmap`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtr

from robot.core.camera import TrinocularHead
from robot.core.config import OccupancyConfig
from robot.core.errors import MapError, check_stage_input, check_stage_time
from robot.core.geometry import SE2
from robot.core.gridmap import FREE, OCCUPIED, UNKNOWN, GridMap, load_ros_map, save_ros_map
from robot.core.jit import AVAILABLE as JIT_AVAILABLE
from robot.core.jit import jit, normal_cdf
from robot.mapping.scan_match import (
    MatchResult,
    covariance_floor,
    match,
    match_points,
    odometry_noise,
)
from robot.perception.radial_map import RadialMap

_SHIFT = 4
"""Fractional bits of the polygon vertices given to cv2.fillPoly (1/16 cell)."""
_CELL_NEIGHBOURS = np.ones((3, 3), dtype=np.uint8)
"""A cell and its eight neighbours."""
_ROS_OCCUPIED = 0.65
"""occupied_thresh of the saved ROS map."""
_ROS_FREE = 0.196
"""free_thresh of the saved ROS map."""


def logit(p: float) -> float:
    """Log-odds of a probability in (0, 1)."""
    return math.log(p / (1.0 - p))


# --------------------------------------------------------------------------- message


@dataclass(frozen=True)
class OccupancyGrid:
    """The occupancy grid at one instant (grid frame, axis-aligned).

    Layout as :class:`robot.core.gridmap.GridMap`: ``log_odds[i, j]`` is the
    cell whose lower-left corner is at ``origin + (j, i) * resolution``.
    Positions are in the frame named by ``frame``: 'grid' (the odometry
    frame corrected by scan matching; ``correction`` maps odometry-frame
    poses into it) or 'odom' (no matching; ``correction`` is the identity).
    Both equal the odometry frame at the start.
    """

    t: float
    """Time of the last reading integrated, s."""
    log_odds: NDArray[np.float32]
    """(H, W) log-odds of occupancy, row i along +y, column j along +x; 0 = 50%."""
    resolution: float
    """Cell size, m."""
    origin: tuple[float, float]
    """Grid-frame position (x, y) of the lower-left corner of cell (0, 0), m."""
    occupied_logodds: float
    """Cells above this log-odds are obstacles."""
    free_logodds: float
    """Cells below this log-odds are free."""
    updates: int = 0
    """Readings integrated so far."""
    frame: str = "odom"
    """Frame of ``origin`` and the cells: 'grid' (the odometry frame corrected by a
    reference pose and/or scan matching) or 'odom' (the odometry frame itself)."""
    correction: SE2 = SE2()
    """Grid-from-odometry transform at ``t``: a pose ``p`` in the odometry frame is
    ``correction @ p`` in the grid frame (identity in frame 'odom')."""
    pose: SE2 | None = None
    """Robot pose in the grid frame of the last reading (None if unknown)."""

    def __post_init__(self) -> None:
        lo = self.log_odds
        if not isinstance(lo, np.ndarray) or lo.ndim != 2 or lo.size == 0:
            got = getattr(lo, "shape", type(lo).__name__)
            raise ValueError(f"OccupancyGrid.log_odds must be a non-empty 2D array, got {got}")
        if not (self.resolution > 0 and math.isfinite(self.resolution)):
            raise ValueError(f"OccupancyGrid.resolution must be positive, got {self.resolution}")
        if not self.free_logodds < self.occupied_logodds:
            raise ValueError(
                "OccupancyGrid: free_logodds must be below occupied_logodds, got "
                f"{self.free_logodds} and {self.occupied_logodds}"
            )
        lo.flags.writeable = False

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) cells."""
        return (int(self.log_odds.shape[0]), int(self.log_odds.shape[1]))

    @cached_property
    def probability(self) -> NDArray[np.float32]:
        """(H, W) probability of occupancy, 0..1."""
        return (1.0 / (1.0 + np.exp(-self.log_odds))).astype(np.float32)

    @cached_property
    def occupied(self) -> NDArray[np.bool_]:
        """(H, W) obstacle cells (probability above the occupied threshold)."""
        return self.log_odds > self.occupied_logodds

    @cached_property
    def free(self) -> NDArray[np.bool_]:
        """(H, W) free cells (probability below the free threshold)."""
        return self.log_odds < self.free_logodds

    @cached_property
    def unknown(self) -> NDArray[np.bool_]:
        """(H, W) cells neither occupied nor free."""
        return ~(self.occupied | self.free)

    def world_to_cell(
        self, xy: NDArray[np.floating]
    ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Row and column (may lie outside the grid) of grid-frame points (N, 2)."""
        p = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        return (
            np.floor((p[:, 1] - self.origin[1]) / self.resolution).astype(np.int64),
            np.floor((p[:, 0] - self.origin[0]) / self.resolution).astype(np.int64),
        )

    def to_gridmap(self) -> GridMap:
        """The grid as a ROS-style GridMap with the same three classes.

        Occupied cells get 65..100 and free cells 0..20 (their probability in
        percent, clipped into the class), every other cell -1 (unknown), so
        ``GridMap.occupied/free/unknown`` equal this grid's masks whatever the
        configured thresholds.
        """
        pct = np.rint(100.0 * self.probability)
        cells = np.full(self.shape, UNKNOWN, dtype=np.int8)
        occ_lo = round(_ROS_OCCUPIED * 100)
        free_hi = round(_ROS_FREE * 100)
        cells[self.occupied] = np.clip(pct[self.occupied], occ_lo, OCCUPIED).astype(np.int8)
        cells[self.free] = np.clip(pct[self.free], FREE, free_hi).astype(np.int8)
        return GridMap(
            cells, self.resolution, (self.origin[0], self.origin[1], 0.0), _ROS_OCCUPIED, _ROS_FREE
        )

    @staticmethod
    def from_gridmap(
        grid: GridMap, cfg: OccupancyConfig, t: float = 0.0, source: str | Path = "GridMap"
    ) -> OccupancyGrid:
        """A grid from a GridMap (e.g. a loaded ROS map) with the same three classes.

        Occupied cells get ``max_logodds``, free cells ``min_logodds`` and
        unknown cells 0; graded cells in between (ROS ``scale`` mode) keep
        their probability, clamped into the class they belong to.
        """
        _check_config(cfg)
        ox, oy, yaw = grid.origin
        if abs(yaw) > 1e-12:
            raise MapError(source, "origin", f"the occupancy grid needs yaw 0, got {yaw} rad")
        if abs(grid.resolution - cfg.resolution) > 1e-9 * cfg.resolution:
            raise MapError(
                source,
                "resolution",
                f"map has {grid.resolution} m cells, mapping.occupancy.resolution is "
                f"{cfg.resolution} m",
            )
        occ_l = logit(cfg.occupied_threshold)
        free_l = logit(cfg.free_threshold)
        cells = grid.cells.astype(np.float64)
        p = np.clip(cells / 100.0, 1e-6, 1.0 - 1e-6)
        lo = np.log(p / (1.0 - p))
        out = np.zeros(grid.shape, dtype=np.float32)
        occ, free = grid.occupied, grid.free
        # Keep each class: occupied strictly above its threshold, free strictly below.
        out[occ] = np.clip(lo[occ], np.nextafter(occ_l, np.inf), cfg.max_logodds)
        out[free] = np.clip(lo[free], cfg.min_logodds, np.nextafter(free_l, -np.inf))
        return OccupancyGrid(
            t=float(t),
            log_odds=out,
            resolution=float(grid.resolution),
            origin=(float(ox), float(oy)),
            occupied_logodds=occ_l,
            free_logodds=free_l,
        )


def save_grid(grid: OccupancyGrid, directory: str | Path, name: str = "map") -> Path:
    """Write ``name.yaml`` + ``name.pgm`` in the ROS map_server format; return the yaml path."""
    return save_ros_map(grid.to_gridmap(), directory, name)


def load_grid(yaml_path: str | Path, cfg: OccupancyConfig) -> OccupancyGrid:
    """Load a ROS map_server map as an occupancy grid (see OccupancyGrid.from_gridmap)."""
    return OccupancyGrid.from_gridmap(load_ros_map(yaml_path), cfg, source=yaml_path)


# --------------------------------------------------------------------------- sensor model


def range_sigma(r: NDArray[np.floating], fb: float, cfg: OccupancyConfig) -> NDArray[np.float64]:
    """Range uncertainty (1 sigma, m) of stereo ranges ``r`` (m); ``fb`` = fx * baseline, px m."""
    rr = np.asarray(r, dtype=np.float64)
    return np.hypot(cfg.min_range_sigma, rr * rr / fb * cfg.disparity_sigma)


def near_limit(head: TrinocularHead, height: float) -> float:
    """Horizontal distance from the reference camera at which its lowest image row
    reaches down to ``height`` above the floor, m (0 when it always does; inf when
    it never does)."""
    cam = head.reference
    k = cam.intrinsics
    ray = k.backproject(np.array([[k.cx, k.height - 1.0]]), np.array([1.0]))
    d = cam.mount.rotation() @ ray[0]
    drop = cam.mount.z - height
    if drop <= 0:
        return 0.0
    slope = -d[2] / math.hypot(d[0], d[1])
    if slope <= 0:
        return math.inf
    return drop / slope


def expected_range(r: NDArray[np.floating], fb: float, bias: float) -> NDArray[np.float64]:
    """Where an obstacle reported at range ``r`` (m) is expected, m: the depth of the
    reported disparity less ``bias`` pixels (inf when that leaves no disparity)."""
    d = fb / np.asarray(r, dtype=np.float64) - bias
    with np.errstate(divide="ignore"):
        return np.where(d > 0, fb / np.where(d > 0, d, 1.0), np.inf)


def ray_logodds(
    s: NDArray[np.floating],
    r: NDArray[np.floating],
    sigma: NDArray[np.floating],
    cfg: OccupancyConfig,
) -> NDArray[np.float64]:
    """Log-odds change of a cell at distance ``s`` along a ray whose obstacle is
    expected at ``r`` with uncertainty ``sigma`` (all m, broadcast together).

    With the surface at D ~ N(r, sigma) and the obstacle solid from D to
    D + obstacle_depth, the cell is free when D > s, occupied when
    D <= s <= D + depth and occluded (50%) when s > D + depth:
    q = P(occupied) = Phi(z) - Phi(z - depth / sigma) / 2, z = (s - r) / sigma.
    A single reading is never certain: q is scaled linearly into
    [p_miss, p_hit], the probabilities of ``miss_logodds`` and ``hit_logodds``,
    so a cell just before the expected surface gets weak free evidence and one
    far before it the full ``-miss_logodds``.
    """
    z = (np.asarray(s, dtype=np.float64) - r) / sigma
    q = ndtr(z) - 0.5 * ndtr(z - cfg.obstacle_depth / sigma)
    p_miss = 1.0 / (1.0 + math.exp(cfg.miss_logodds))
    qc = np.clip(q, 1e-9, 1.0 - 1e-9)
    occupied = np.minimum(np.log(qc / (1.0 - qc)), cfg.hit_logodds)
    p = 0.5 + (q - 0.5) * (1.0 - 2.0 * p_miss)
    return np.where(q < 0.5, np.log(p / (1.0 - p)), occupied)


def nearest_neighbour_range(r: NDArray[np.float64], columns: int) -> NDArray[np.float64]:
    """(W,) the smallest range (m, inf = none) among the ``columns`` columns on
    either side of each column (the column itself excluded)."""
    nearest = np.full_like(r, np.inf)
    for k in range(1, columns + 1):
        nearest[k:] = np.minimum(nearest[k:], r[:-k])
        nearest[:-k] = np.minimum(nearest[:-k], r[k:])
    return nearest


def beyond_edge(r: NDArray[np.float64], columns: int, jump: float) -> NDArray[np.bool_]:
    """(W,) columns whose range ``r`` (m, inf = none) exceeds that of a column within
    ``columns`` on either side by more than ``jump``: just beyond an occluding edge."""
    nearest = nearest_neighbour_range(r, columns)
    with np.errstate(invalid="ignore"):
        return np.isfinite(r) & (r - nearest > jump)


_RIM_LOOKBACK = 3
"""Columns left of a left edge searched for the background (mixed columns between)."""


def left_rim(
    r: NDArray[np.float64], fb: float, columns: int, spread: float, jump: float, far: float
) -> NDArray[np.bool_]:
    """(W,) columns in the right camera's occlusion band left of a nearer surface.

    Just left of a foreground object's left edge, the right camera's view of
    the background is hidden behind the object over a band as wide as the
    disparity step, and the matcher's windows and smoothing spread the
    foreground's disparity over it (and somewhat beyond). With ranges ``r``
    (m; inf = none, taken as ``far``) and ``fb`` = fx * baseline (px m): a
    left edge e is the first of a run of columns more than ``jump`` nearer than
    one of the ``_RIM_LOOKBACK`` columns to their left (mixed columns may lie
    between); its band is the ``spread`` x (disparity step) columns from e, at
    most ``columns``. The band is flagged only when the surface goes on beyond
    it (within ``jump`` of the foreground's range): an object narrower than
    its band keeps its columns, so nothing thin is lost.
    """
    w = r.shape[0]
    out = np.zeros(w, dtype=bool)
    if columns <= 0 or w < 3:
        return out
    rf = np.minimum(np.where(np.isfinite(r), r, far), far)
    has = np.isfinite(r)
    left = np.full(w, -np.inf)
    for k in range(1, _RIM_LOOKBACK + 1):
        left[k:] = np.maximum(left[k:], rf[:-k])
    cand = has & (left - rf > jump)
    first = cand.copy()
    first[1:] &= ~cand[:-1]
    for e in np.flatnonzero(first):
        # The foreground: the nearest of the edge's first columns (a ramp of
        # mixed columns may lead down to it).
        near = float(rf[e : e + _RIM_LOOKBACK + 1].min())
        step = fb / near - fb / left[e]
        band = min(columns, int(math.ceil(spread * step)))
        beyond = e + band
        if beyond < w and has[beyond] and abs(r[beyond] - near) <= jump:
            out[e:beyond] = True
    return out & has


@dataclass(frozen=True)
class Reading:
    """One radial map rasterised for a grid: the log-odds change of each cell it touches."""

    box: tuple[int, int, int, int]
    """(i0, i1, j0, j1) cell window of the grid the reading touches."""
    delta: NDArray[np.float32]
    """(i1 - i0, j1 - j0) log-odds change per cell (0 = untouched)."""


def column_ends(
    radial: RadialMap, fb: float, cfg: OccupancyConfig, near: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Per column of ``radial``: ``(r, sigma, end, hit)``, each (W,).

    ``r`` is the expected obstacle range (m, inf = none), ``sigma`` the range
    uncertainty of the column's extent (m), ``end`` where its free ray ends
    (m from the camera, at least ``near``) and ``hit`` whether it adds
    obstacle evidence (an obstacle within ``max_range``, neither mixed beyond
    an occluding edge nor in a left rim's occlusion band). See
    :func:`rasterise` and the module docstring for the rules.
    """
    if JIT_AVAILABLE:
        w = radial.width
        r, sigma, end = np.empty(w), np.empty(w), np.empty(w)
        hit = np.empty(w, dtype=np.bool_)
        _k_column_ends(
            np.ascontiguousarray(radial.range, dtype=np.float64),
            np.ascontiguousarray(radial.free_range, dtype=np.float64),
            float(radial.max_range),
            fb,
            near,
            cfg.range_bias,
            cfg.min_range_sigma,
            cfg.disparity_sigma,
            cfg.hit_sigmas,
            cfg.max_range,
            cfg.edge_columns,
            cfg.edge_jump,
            cfg.occlusion_columns,
            cfg.occlusion_spread,
            r,
            sigma,
            end,
            hit,
        )
        return r, sigma, end, hit
    return column_ends_numpy(radial, fb, cfg, near)


def column_ends_numpy(
    radial: RadialMap, fb: float, cfg: OccupancyConfig, near: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """:func:`column_ends` in numpy (where numba is missing; the tests' reference)."""
    has = np.isfinite(radial.range)
    r = np.where(has, expected_range(np.where(has, radial.range, 1.0), fb, cfg.range_bias), np.inf)
    has &= np.isfinite(r)
    extent = np.where(has, r, radial.free_range)
    sigma = range_sigma(extent, fb, cfg)
    end = np.where(has, r, extent - cfg.hit_sigmas * sigma)
    # Beyond max_range: no obstacle, and free space only as far as max_range.
    far = extent > cfg.max_range
    end[far] = np.minimum(extent[far] - cfg.hit_sigmas * sigma[far], cfg.max_range)
    has &= ~far
    # A column seen free out to the radial map's range limit ends at that limit,
    # not at an obstacle: free up to it (within max_range) without the margin.
    limit = ~has & (radial.free_range >= radial.max_range - cfg.hit_sigmas * sigma)
    end[limit] = np.minimum(radial.free_range[limit], cfg.max_range)
    # Just beyond an occluding edge the stereo windows mix the occluder's depth
    # with the background's: such a column is free only up to the occluder.
    occluder = nearest_neighbour_range(np.where(has, r, np.inf), cfg.edge_columns)
    with np.errstate(invalid="ignore"):
        mixed = has & (r - occluder > cfg.edge_jump)
    end[mixed] = occluder[mixed] - cfg.hit_sigmas * range_sigma(occluder[mixed], fb, cfg)
    # The left rim of a foreground object: the background there is hidden from
    # the right camera, and the matcher spreads the foreground's disparity
    # over it. Its ray is free up to the rim's range (less the margin).
    rim = (
        has
        & ~mixed
        & left_rim(
            np.where(has, r, np.inf),
            fb,
            cfg.occlusion_columns,
            cfg.occlusion_spread,
            cfg.edge_jump,
            cfg.max_range,
        )
    )
    end[rim] = r[rim] - cfg.hit_sigmas * sigma[rim]
    mixed |= rim
    end = np.maximum(end, near)
    end[~np.isfinite(end)] = near

    return r, sigma, end, has & ~mixed


@jit
def _k_column_ends(
    rng: NDArray[np.float64],
    free_range: NDArray[np.float64],
    radial_max: float,
    fb: float,
    near: float,
    bias: float,
    min_sigma: float,
    disparity_sigma: float,
    hit_sigmas: float,
    max_range: float,
    edge_columns: int,
    edge_jump: float,
    occlusion_columns: int,
    occlusion_spread: float,
    r: NDArray[np.float64],
    sigma: NDArray[np.float64],
    end: NDArray[np.float64],
    hit: NDArray[np.bool_],
) -> None:
    """:func:`column_ends_numpy`, column by column, into ``r``, ``sigma``, ``end``, ``hit``."""
    w = rng.shape[0]
    has = np.zeros(w, dtype=np.bool_)
    mixed = np.zeros(w, dtype=np.bool_)
    for k in range(w):
        rk = math.inf
        if math.isfinite(rng[k]):
            d = fb / rng[k] - bias
            if d > 0:
                rk = fb / d
        has[k] = math.isfinite(rk)
        r[k] = rk
        extent = rk if has[k] else free_range[k]
        sigma[k] = math.hypot(min_sigma, extent * extent / fb * disparity_sigma)
        e = rk if has[k] else extent - hit_sigmas * sigma[k]
        if extent > max_range:
            e = min(extent - hit_sigmas * sigma[k], max_range)
            has[k] = False
        if not has[k] and free_range[k] >= radial_max - hit_sigmas * sigma[k]:
            e = min(free_range[k], max_range)
        end[k] = e
    # Mixed columns just beyond an occluding edge: free up to the occluder.
    for k in range(w):
        if not has[k]:
            continue
        occluder = math.inf
        for m in range(max(0, k - edge_columns), min(w, k + edge_columns + 1)):
            if m != k and has[m] and r[m] < occluder:
                occluder = r[m]
        if r[k] - occluder > edge_jump:
            mixed[k] = True
            o_sigma = math.hypot(min_sigma, occluder * occluder / fb * disparity_sigma)
            end[k] = occluder - hit_sigmas * o_sigma
    # Left rims (left_rim), taken among the columns not mixed.
    if occlusion_columns > 0 and w >= 3:
        rf = np.empty(w)
        for k in range(w):
            rf[k] = min(r[k], max_range) if has[k] else max_range
        rim = np.zeros(w, dtype=np.bool_)
        before = False
        for e in range(w):
            left = -math.inf
            for m in range(max(0, e - _RIM_LOOKBACK), e):
                left = max(left, rf[m])
            cand = has[e] and left - rf[e] > edge_jump
            if cand and not before:
                fg = rf[e]
                for m in range(e + 1, min(w, e + _RIM_LOOKBACK + 1)):
                    fg = min(fg, rf[m])
                band = min(
                    occlusion_columns, int(math.ceil(occlusion_spread * (fb / fg - fb / left)))
                )
                beyond = e + band
                if beyond < w and has[beyond] and abs(r[beyond] - fg) <= edge_jump:
                    for m in range(e, beyond):
                        rim[m] = True
            before = cand
        for k in range(w):
            if rim[k] and has[k] and not mixed[k]:
                end[k] = r[k] - hit_sigmas * sigma[k]
                mixed[k] = True
    for k in range(w):
        if not math.isfinite(end[k]) or end[k] < near:
            end[k] = near
        hit[k] = has[k] and not mixed[k]


@dataclass(frozen=True)
class HitRays:
    """The columns of a reading with an obstacle, for sampling their uncertainty regions."""

    ox: float
    """Camera position x, grid frame, m."""
    oy: float
    """Camera position y, grid frame, m."""
    c: NDArray[np.float64]
    """(K,) cosine of each ray's bearing, grid frame."""
    s: NDArray[np.float64]
    """(K,) sine of each ray's bearing."""
    r: NDArray[np.float64]
    """(K,) expected obstacle range, m."""
    sigma: NDArray[np.float64]
    """(K,) its uncertainty (1 sigma), m."""
    lo: NDArray[np.float64]
    """(K,) where each ray's samples start, m from the camera."""
    hi: NDArray[np.float64]
    """(K,) where they end, m."""
    weight: NDArray[np.float64]
    """(K,) factor on each ray's obstacle (positive) evidence."""
    samples: int
    """Samples per ray, evenly spaced from lo to hi (at most half a cell apart)."""


def hit_band(
    hits: HitRays,
    res: float,
    origin: tuple[float, float],
    corner: tuple[int, int],
    shape: tuple[int, int],
    cfg: OccupancyConfig,
) -> NDArray[np.float32]:
    """``shape`` window (its first cell at grid cell ``corner`` = (i0, j0) of a
    grid anchored at ``origin``): each cell's largest :func:`ray_logodds` change
    among the hit rays' samples in it, -inf where none falls."""
    band = np.full(shape, -np.inf, dtype=np.float32)
    if JIT_AVAILABLE:
        _k_hit_band(
            hits.ox,
            hits.oy,
            hits.c,
            hits.s,
            hits.r,
            hits.sigma,
            hits.lo,
            hits.hi,
            hits.weight,
            hits.samples,
            res,
            origin[0],
            origin[1],
            corner[0],
            corner[1],
            cfg.obstacle_depth,
            cfg.hit_logodds,
            cfg.miss_logodds,
            cfg.min_evidence,
            band,
        )
    else:
        hit_band_numpy(hits, res, origin, corner, cfg, band)
    return band


def hit_band_numpy(
    hits: HitRays,
    res: float,
    origin: tuple[float, float],
    corner: tuple[int, int],
    cfg: OccupancyConfig,
    band: NDArray[np.float32],
) -> None:
    """:func:`hit_band` in numpy, raising the cells of ``band`` in place, each
    sample judged at the far side of its cell (where numba is missing; the
    tests' reference; :func:`_k_hit_band` computes the same one sample at a time)."""
    u = np.linspace(0.0, 1.0, hits.samples)
    dist = hits.lo[:, None] + (hits.hi - hits.lo)[:, None] * u[None, :]
    hx = (hits.ox + dist * hits.c[:, None]).ravel()
    hy = (hits.oy + dist * hits.s[:, None]).ravel()
    reach = 0.5 * res * (np.abs(hits.c) + np.abs(hits.s))
    value = ray_logodds(dist + reach[:, None], hits.r[:, None], hits.sigma[:, None], cfg)
    value = np.where(value > 0.0, value * hits.weight[:, None], value)
    value[np.abs(value) < cfg.min_evidence] = 0.0
    hj = np.rint((hx - origin[0]) / res - 0.5).astype(np.int64) - corner[1]
    hi = np.rint((hy - origin[1]) / res - 0.5).astype(np.int64) - corner[0]
    np.maximum.at(band.ravel(), hi * band.shape[1] + hj, value.ravel().astype(np.float32))


@jit
def _k_hit_band(
    ox: float,
    oy: float,
    c: NDArray[np.float64],
    s: NDArray[np.float64],
    r: NDArray[np.float64],
    sigma: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    weight: NDArray[np.float64],
    samples: int,
    res: float,
    origin_x: float,
    origin_y: float,
    i0: int,
    j0: int,
    depth: float,
    hit_logodds: float,
    miss_logodds: float,
    min_evidence: float,
    band: NDArray[np.float32],
) -> None:
    """:func:`hit_band_numpy`, one sample at a time (no (K, samples) temporaries)."""
    p_miss = 1.0 / (1.0 + math.exp(miss_logodds))
    step = 1.0 / (samples - 1) if samples > 1 else 0.0
    for k in range(c.shape[0]):
        span = hi[k] - lo[k]
        reach = 0.5 * res * (abs(c[k]) + abs(s[k]))
        for m in range(samples):
            u = 1.0 if m == samples - 1 and samples > 1 else m * step
            d = lo[k] + span * u
            z = (d + reach - r[k]) / sigma[k]
            q = normal_cdf(z) - 0.5 * normal_cdf(z - depth / sigma[k])
            if q < 0.5:
                p = 0.5 + (q - 0.5) * (1.0 - 2.0 * p_miss)
                v = math.log(p / (1.0 - p))
            else:
                qc = min(max(q, 1e-9), 1.0 - 1e-9)
                v = min(math.log(qc / (1.0 - qc)), hit_logodds)
                if v > 0.0:
                    v *= weight[k]
            if abs(v) < min_evidence:
                v = 0.0
            j = int(np.rint((ox + d * c[k] - origin_x) / res - 0.5)) - j0
            i = int(np.rint((oy + d * s[k] - origin_y) / res - 0.5)) - i0
            f = np.float32(v)
            if f > band[i, j]:
                band[i, j] = f


def rasterise(
    radial: RadialMap,
    pose: SE2,
    origin: tuple[float, float],
    resolution: float,
    fb: float,
    cfg: OccupancyConfig,
    near: float,
) -> Reading | None:
    """The log-odds change a radial map at ``pose`` makes to a grid anchored at ``origin``.

    ``fb`` is fx * baseline_right (px m), ``near`` the distance from the camera
    where the free rays start (m). Returns None when the reading holds nothing.

    The seen region is one polygon: from the near limit out to each column's
    expected obstacle (or, without one, to its free extent less ``hit_sigmas``
    sigmas; never beyond ``max_range``). A cell is freed only when all of it
    lies inside (the polygon's mask eroded by one cell). Along each column
    with an obstacle :func:`ray_logodds` is sampled every half cell from
    ``hit_sigmas`` sigmas before the obstacle to ``obstacle_depth`` behind
    it, each sample judged at the far side of its cell; a cell takes its
    largest sample, and negative samples apply only inside the freed region.
    Changes weaker than ``min_evidence`` are dropped.
    """
    res = float(resolution)
    o = pose.apply(radial.origin)
    ang = radial.bearing + pose.theta
    c, s = np.cos(ang), np.sin(ang)
    r, sigma, end, hit = column_ends(radial, fb, cfg, near)

    hc = np.flatnonzero(hit)
    hits: HitRays | None = None
    hx = hy = np.zeros(0)
    if hc.size:
        lo = np.maximum(r[hc] - cfg.hit_sigmas * sigma[hc], 0.0)
        hi = r[hc] + cfg.obstacle_depth
        hits = HitRays(
            ox=float(o[0]),
            oy=float(o[1]),
            c=c[hc],
            s=s[hc],
            r=r[hc],
            sigma=sigma[hc],
            lo=lo,
            hi=hi,
            weight=np.minimum(1.0, (cfg.hit_full_range / r[hc]) ** 2),
            samples=int(math.ceil(float((hi - lo).max()) / (0.5 * res))) + 1,
        )
        # The samples of a ray lie between its two ends: they bound the window.
        far = lo + (hi - lo)
        hx = np.concatenate([o[0] + lo * hits.c, o[0] + far * hits.c])
        hy = np.concatenate([o[1] + lo * hits.s, o[1] + far * hits.s])

    free_any = math.isfinite(near) and bool(np.any(end > near))
    if not hc.size and not free_any:
        return None
    # Polygon: the near arc, then the far ends back along the columns.
    if free_any:
        px = np.concatenate([o[0] + near * c, (o[0] + end * c)[::-1]])
        py = np.concatenate([o[1] + near * s, (o[1] + end * s)[::-1]])
    else:
        px = py = np.zeros(0)
    # Cell coordinates (pixel centres at integers, as cv2 expects), one cell of margin.
    gx = (np.concatenate([px, hx]) - origin[0]) / res - 0.5
    gy = (np.concatenate([py, hy]) - origin[1]) / res - 0.5
    j0, j1 = math.floor(gx.min()) - 1, math.ceil(gx.max()) + 2
    i0, i1 = math.floor(gy.min()) - 1, math.ceil(gy.max()) + 2
    shape = (i1 - i0, j1 - j0)

    seen = np.zeros(shape, dtype=np.uint8)
    if free_any:
        poly = np.stack([gx[: px.size] - j0, gy[: px.size] - i0], axis=-1)
        pts = np.rint(poly * (1 << _SHIFT)).astype(np.int32)
        cv2.fillPoly(seen, [pts], 1, lineType=cv2.LINE_8, shift=_SHIFT)
    free = cv2.erode(seen, _CELL_NEIGHBOURS).view(bool)
    delta = np.where(free, np.float32(-cfg.miss_logodds), np.float32(0.0))
    if hits is not None:
        band = hit_band(hits, res, origin, (i0, j0), shape, cfg)
        use = (band > 0) | (free & (band > -np.inf))
        delta[use] = band[use]
    return Reading((i0, i1, j0, j1), delta.astype(np.float32, copy=False))


def integrate(
    log_odds: NDArray[np.float32], delta: NDArray[np.float32], cfg: OccupancyConfig
) -> NDArray[np.float32]:
    """Cells' log-odds after a reading's changes ``delta`` (same shape).

    Evidence adds up, but a change ``e`` takes a cell no further than
    ``evidence_repeats * e`` on its own: a cell already beyond that keeps its
    value, evidence of the other sign moves it at once. The result is clamped
    to [min_logodds, max_logodds].
    """
    added = log_odds + delta
    cap = np.float32(cfg.evidence_repeats) * delta
    out = np.where(
        delta >= 0,
        np.maximum(log_odds, np.minimum(added, cap)),
        np.minimum(log_odds, np.maximum(added, cap)),
    )
    return np.clip(out, cfg.min_logodds, cfg.max_logodds).astype(np.float32, copy=False)


# --------------------------------------------------------------------------- stage


def _check_config(cfg: OccupancyConfig) -> None:
    if not cfg.min_logodds < logit(cfg.free_threshold):
        raise ValueError(
            f"mapping.occupancy: min_logodds {cfg.min_logodds} must lie below the log-odds "
            f"of free_threshold ({logit(cfg.free_threshold):.3f}), or no cell could be free"
        )
    if not cfg.max_logodds > logit(cfg.occupied_threshold):
        raise ValueError(
            f"mapping.occupancy: max_logodds {cfg.max_logodds} must exceed the log-odds of "
            f"occupied_threshold ({logit(cfg.occupied_threshold):.3f}), or no cell could be "
            "occupied"
        )
    if cfg.max_size < cfg.initial_size:
        raise ValueError(
            f"mapping.occupancy: max_size {cfg.max_size} m must be >= initial_size "
            f"{cfg.initial_size} m"
        )


class OccupancyMapper:
    """Pipeline stage: radial maps at odometry poses -> occupancy grid (grid frame).

    ``head`` is the stereo head the radial maps come from (its f * b sets the
    range uncertainty, its lowest image row the near limit of the free rays).
    ``localise`` False turns the scan matching off whatever the config says
    (for grids built at known poses).
    """

    def __init__(
        self, cfg: OccupancyConfig, head: TrinocularHead, *, localise: bool = True
    ) -> None:
        _check_config(cfg)
        self.cfg = cfg
        self.localise = bool(localise and cfg.scan_match.enabled)
        """Radial maps are matched against the grid (frame 'grid'), else frame 'odom'."""
        self.head = head
        self.fb = float(head.intrinsics.fx * head.baseline_right)
        """fx * baseline_right, px m."""
        self.near = near_limit(head, cfg.low_obstacle_height)
        """Free rays start this far from the camera, m."""
        self._occ_l = logit(cfg.occupied_threshold)
        self._free_l = logit(cfg.free_threshold)
        self.reset()

    def reset(self, start: OccupancyGrid | None = None) -> None:
        """Forget the map, or start from ``start`` (e.g. a loaded map)."""
        self._L: NDArray[np.float32] | None = None
        self._hits: NDArray[np.float32] | None = None  # obstacle points per cell, all readings
        self._seen: NDArray[np.float32] | None = None  # readings that saw each cell
        self._cell0 = (0, 0)  # (column, row) of cell (0, 0) counted from the frame origin
        self._updates = 0
        self._t = 0.0
        self._correction = SE2()  # grid from odometry, after the last reading
        self._match = SE2()  # grid from the prediction's frame (the scan matcher's part)
        self._referenced = False  # readings came with a reference pose
        self._pose: SE2 | None = None
        self._last_odom: SE2 | None = None
        self._cov = covariance_floor(self.cfg.scan_match)  # of the grid pose (x, y, theta)
        self.last_match: MatchResult | None = None
        """The scan match of the last reading (None when none was tried)."""
        if start is not None:
            if abs(start.resolution - self.cfg.resolution) > 1e-9 * self.cfg.resolution:
                raise ValueError(
                    f"OccupancyMapper.reset: grid has {start.resolution} m cells, "
                    f"config {self.cfg.resolution} m"
                )
            self._L = np.clip(start.log_odds, self.cfg.min_logodds, self.cfg.max_logodds).astype(
                np.float32
            )
            self._hits = np.zeros_like(self._L)
            self._seen = np.zeros_like(self._L)
            res = self.cfg.resolution
            cj, ci = round(start.origin[0] / res), round(start.origin[1] / res)
            if max(abs(cj * res - start.origin[0]), abs(ci * res - start.origin[1])) > 1e-6:
                raise ValueError(
                    f"OccupancyMapper.reset: grid origin {start.origin} must lie on a "
                    f"multiple of the resolution {res} m"
                )
            self._cell0 = (cj, ci)
            self._t = start.t
            self._correction = start.correction
            self._match = start.correction

    @property
    def grid(self) -> OccupancyGrid | None:
        """The current grid (a copy), None before the first reading."""
        return None if self._L is None else self._message()

    @property
    def correction(self) -> SE2:
        """Grid-from-odometry transform after the last reading."""
        return self._correction

    def update(
        self, radial: RadialMap, odom_pose: SE2, t: float, reference: SE2 | None = None
    ) -> OccupancyGrid:
        """Integrate one radial map taken at ``odom_pose`` (odometry frame).

        ``reference`` is the robot's pose in a corrected odometry frame that
        equals the odometry frame at the start (the wall model's pose, when
        it runs): it predicts the grid pose instead of the raw odometry. The
        prediction is matched against the grid (when localising), and the
        reading placed at the resulting grid-frame pose.
        """
        check_stage_input("OccupancyMapper.update", "radial", radial, RadialMap)
        check_stage_input("OccupancyMapper.update", "odom_pose", odom_pose, SE2, "an SE2")
        check_stage_time("OccupancyMapper.update", t)
        w = radial.width
        for name in ("bearing", "range", "free_range"):
            a = getattr(radial, name)
            if not isinstance(a, np.ndarray) or a.shape != (w,):
                raise ValueError(f"OccupancyMapper.update: radial.{name} must be ({w},)")
        if np.isnan(radial.range).any() or np.isnan(radial.free_range).any():
            raise ValueError("OccupancyMapper.update: radial map ranges contain NaN")
        if not np.isfinite(radial.bearing).all() or not np.isfinite(radial.origin).all():
            raise ValueError("OccupancyMapper.update: radial map bearings/origin must be finite")
        if (radial.range < 0).any() or (radial.free_range < 0).any():
            raise ValueError("OccupancyMapper.update: radial map ranges must be >= 0")

        if reference is not None:
            check_stage_input("OccupancyMapper.update", "reference", reference, SE2, "an SE2")
        self._referenced |= reference is not None
        pose = self._localise(radial, odom_pose if reference is None else reference)
        self._correction = pose @ odom_pose.inverse()
        if self._L is None:
            self._allocate(pose)
        assert self._L is not None
        reading = rasterise(
            radial, pose, self._origin(), self.cfg.resolution, self.fb, self.cfg, self.near
        )
        if reading is not None:
            reading = self._fit(reading)
        if reading is not None:
            i0, i1, j0, j1 = reading.box
            sub = self._L[i0:i1, j0:j1]
            sub[...] = integrate(sub, reading.delta, self.cfg)
            if self.localise:
                self._count(radial, pose, reading)
        self._updates += 1
        self._t = float(t)
        return self._message()

    # ------------------------------------------------------------------ internals

    def _localise(self, radial: RadialMap, odom_pose: SE2) -> SE2:
        """The robot's grid-frame pose for a reading at ``odom_pose`` (odometry, or
        the reference pose): the prediction, corrected by matching the reading
        against the grid.

        The prediction's covariance is the odometry noise accumulated since the
        last accepted match (the grid itself, built from the poses before,
        defines the frame: what matters is the error relative to it). The
        points are the radial map's obstacle points at their reported ranges:
        a grid's surfaces sit where the nearer of the scattered readings put
        them, which is where the reported (short-biased) ranges fall.
        """
        mc = self.cfg.scan_match
        if self._last_odom is not None:
            step = self._last_odom.between(odom_pose)
            self._cov = self._cov + odometry_noise(math.hypot(step.x, step.y), abs(step.theta), mc)
        self._last_odom = odom_pose
        predicted = self._match @ odom_pose
        self.last_match = None
        if not self.localise or self._L is None:
            self._pose = predicted
            return predicted
        r = np.where(np.isfinite(radial.range), radial.range, np.inf)
        r[r > self.cfg.max_range] = np.inf
        r[beyond_edge(r, self.cfg.edge_columns, self.cfg.edge_jump)] = np.inf
        xy = radial.origin[None, :] + np.where(np.isfinite(r), r, 0.0)[:, None] * np.stack(
            [np.cos(radial.bearing), np.sin(radial.bearing)], axis=-1
        )
        pts = match_points(xy, r, self.fb, self.cfg.disparity_sigma, mc)
        assert self._hits is not None and self._seen is not None
        result = match(
            pts,
            self._hits,
            self._seen,
            self._origin(),
            self.cfg.resolution,
            predicted,
            self._cov,
            mc,
        )
        self.last_match = result
        if result.accepted:
            self._match = result.pose @ odom_pose.inverse()
            self._cov = covariance_floor(mc)
        self._pose = result.pose
        return result.pose

    def _count(self, radial: RadialMap, pose: SE2, reading: Reading) -> None:
        """Add a reading at ``pose`` to the counts the matcher uses: its obstacle
        points within the matcher's range (hits) and the cells it changed (seen)."""
        assert self._hits is not None and self._seen is not None
        i0, i1, j0, j1 = reading.box
        self._seen[i0:i1, j0:j1] += reading.delta != 0.0
        r = radial.range
        has = np.isfinite(r) & (r <= self.cfg.scan_match.max_range)
        if not has.any():
            return
        o = pose.apply(radial.origin)
        ang = radial.bearing[has] + pose.theta
        res = self.cfg.resolution
        ox, oy = self._origin()
        cj = np.floor((o[0] + r[has] * np.cos(ang) - ox) / res).astype(np.int64)
        ci = np.floor((o[1] + r[has] * np.sin(ang) - oy) / res).astype(np.int64)
        h, w = self._hits.shape
        ok = (ci >= 0) & (ci < h) & (cj >= 0) & (cj < w)
        np.add.at(self._hits.ravel(), ci[ok] * w + cj[ok], np.float32(1.0))

    def _origin(self) -> tuple[float, float]:
        res = self.cfg.resolution
        return (self._cell0[0] * res, self._cell0[1] * res)

    def _message(self) -> OccupancyGrid:
        assert self._L is not None
        return OccupancyGrid(
            t=self._t,
            log_odds=self._L.copy(),
            resolution=self.cfg.resolution,
            origin=self._origin(),
            occupied_logodds=self._occ_l,
            free_logodds=self._free_l,
            updates=self._updates,
            frame="grid" if self.localise or self._referenced else "odom",
            correction=self._correction,
            pose=self._pose,
        )

    def _allocate(self, pose: SE2) -> None:
        res = self.cfg.resolution
        n = max(1, int(math.ceil(self.cfg.initial_size / res)))
        self._cell0 = (math.floor(pose.x / res) - n // 2, math.floor(pose.y / res) - n // 2)
        self._L = np.zeros((n, n), dtype=np.float32)
        self._hits = np.zeros((n, n), dtype=np.float32)
        self._seen = np.zeros((n, n), dtype=np.float32)

    def _fit(self, reading: Reading) -> Reading | None:
        """Grow the grid to hold ``reading`` (within max_size) and clip the reading to it."""
        assert self._L is not None
        res = self.cfg.resolution
        h, w = self._L.shape
        i0, i1, j0, j1 = reading.box
        if i0 < 0 or j0 < 0 or i1 > h or j1 > w:
            margin = int(math.ceil(self.cfg.grow_margin / res))
            limit = max(h, w, int(self.cfg.max_size / res))
            add_lo_i = max(0, -i0 + margin) if i0 < 0 else 0
            add_hi_i = max(0, i1 - h + margin) if i1 > h else 0
            add_lo_j = max(0, -j0 + margin) if j0 < 0 else 0
            add_hi_j = max(0, j1 - w + margin) if j1 > w else 0
            # Within max_size: trim the growth, the far side first.
            over_i = h + add_lo_i + add_hi_i - limit
            if over_i > 0:
                cut = min(add_hi_i, over_i)
                add_hi_i -= cut
                add_lo_i -= min(add_lo_i, over_i - cut)
            over_j = w + add_lo_j + add_hi_j - limit
            if over_j > 0:
                cut = min(add_hi_j, over_j)
                add_hi_j -= cut
                add_lo_j -= min(add_lo_j, over_j - cut)
            if add_lo_i or add_hi_i or add_lo_j or add_hi_j:
                grow = ((add_lo_i, add_hi_i), (add_lo_j, add_hi_j))
                self._L = np.pad(self._L, grow)
                self._hits = np.pad(self._hits, grow)
                self._seen = np.pad(self._seen, grow)
                self._cell0 = (self._cell0[0] - add_lo_j, self._cell0[1] - add_lo_i)
                i0, i1, j0, j1 = i0 + add_lo_i, i1 + add_lo_i, j0 + add_lo_j, j1 + add_lo_j
                h, w = self._L.shape
        # Clip to the grid (readings beyond max_size are dropped).
        ci0, ci1, cj0, cj1 = max(i0, 0), min(i1, h), max(j0, 0), min(j1, w)
        if ci0 >= ci1 or cj0 >= cj1:
            return None
        sl = (slice(ci0 - i0, ci1 - i0), slice(cj0 - j0, cj1 - j0))
        return Reading((ci0, ci1, cj0, cj1), reading.delta[sl])
