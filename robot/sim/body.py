"""True kinematics of the round differential-drive base, with collisions.

:class:`Obstacles` is the world as a round robot feels it: every solid thing
as simple exact shapes (wall pieces and door leaves as capsules, pillars and
people as circles, boxes as rectangles, the solid cells of a map world as
the straight boundary edges between solid and free cells). It answers exact
distance questions quickly: a broad phase on bounding boxes, then vectorised
closest-point formulas on the few shapes that can matter.

:class:`SimBody` moves the robot's disk through that world: each step is an
exact arc of the differential drive; a step that would bring the rim into an
obstacle is shortened to the contact, so the robot never passes through
anything and never ends a step inside an obstacle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robot.core.config import BodyConfig
from robot.core.errors import ConfigError, WorldError
from robot.core.geometry import SE2, points_in_polygon, wrap_angle
from robot.sim.world import World

CONTACT_GAP = 1e-3
"""An obstacle closer than this to the rim counts as touching it, m."""
_TOL = 1e-9
"""Numerical slack of the contact test, m (states stay within it of the rim)."""
_MOVE_EPS = 1e-12
"""Motion shorter than this from the start of a chord counts as none, m."""
_MAX_CHORD_ANGLE = 0.005
"""Arcs are checked as chords turning at most this much, rad (sagitta < 1 um
for a physics tick)."""
_BUDGET_REACH = 0.5
"""How far beyond the rim a clearance query looks for the free-motion budget, m."""
_BISECT_STEPS = 32
_BUCKET = 1.0
"""Cell size of the spatial index of large shape sets, m."""
_INDEX_MIN = 256
"""Shape sets larger than this get a spatial index."""
_CHUNK = 200_000
"""Largest (points x shapes) block evaluated at once, elements."""


# --------------------------------------------------------------------------- shapes


class _Segments:
    """A set of capsules: segments a-b with a half thickness, and an owner each."""

    def __init__(
        self,
        a: NDArray[np.float64],
        b: NDArray[np.float64],
        half: NDArray[np.float64],
        owner: NDArray[np.int64],
    ) -> None:
        self.a = np.asarray(a, dtype=np.float64).reshape(-1, 2)
        self.b = np.asarray(b, dtype=np.float64).reshape(-1, 2)
        self.half = np.asarray(half, dtype=np.float64).reshape(-1)
        self.owner = np.asarray(owner, dtype=np.int64).reshape(-1)
        self.lo = np.minimum(self.a, self.b) - self.half[:, None]
        self.hi = np.maximum(self.a, self.b) + self.half[:, None]
        self._keys: NDArray[np.int64] | None = None
        self._members = np.zeros(0, dtype=np.int64)
        if len(self.half) > _INDEX_MIN:
            self._build_index()

    def __len__(self) -> int:
        return len(self.half)

    def _build_index(self) -> None:
        """Buckets of _BUCKET metres: sorted (bucket key, member) pairs."""
        lo = np.floor(self.lo / _BUCKET).astype(np.int64)
        hi = np.floor(self.hi / _BUCKET).astype(np.int64)
        self._origin = lo.min(axis=0)
        self._span = int(hi[:, 1].max() - self._origin[1] + 1)
        nx = hi[:, 0] - lo[:, 0] + 1
        ny = hi[:, 1] - lo[:, 1] + 1
        count = nx * ny
        member = np.repeat(np.arange(len(count)), count)
        k = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
        bx = lo[member, 0] + k // ny[member]
        by = lo[member, 1] + k % ny[member]
        keys = (bx - self._origin[0]) * self._span + (by - self._origin[1])
        order = np.argsort(keys, kind="stable")
        self._keys = keys[order]
        self._members = member[order]

    def select(self, lo: NDArray[np.float64], hi: NDArray[np.float64]) -> NDArray[np.int64]:
        """Indices of capsules whose bounding box meets the box lo-hi."""
        if len(self) == 0:
            return np.zeros(0, dtype=np.int64)
        cand: NDArray[np.int64] | None = None
        if self._keys is not None and np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)):
            blo = np.floor(lo / _BUCKET).astype(np.int64) - self._origin
            bhi = np.floor(hi / _BUCKET).astype(np.int64) - self._origin
            blo[1] = max(blo[1], 0)
            bhi[1] = min(bhi[1], self._span - 1)
            if (bhi[0] - blo[0] + 1) * (bhi[1] - blo[1] + 1) <= 64:
                if bhi[1] < blo[1]:
                    return np.zeros(0, dtype=np.int64)
                bx = np.arange(blo[0], bhi[0] + 1)
                first = bx * self._span + blo[1]
                last = bx * self._span + bhi[1]
                left = np.searchsorted(self._keys, first, side="left")
                right = np.searchsorted(self._keys, last, side="right")
                parts = [self._members[a:b] for a, b in zip(left, right, strict=True) if b > a]
                if not parts:
                    return np.zeros(0, dtype=np.int64)
                cand = np.unique(np.concatenate(parts))
        if cand is None:
            cand = np.arange(len(self))
        sl, sh = self.lo[cand], self.hi[cand]
        hit = (sl[:, 0] <= hi[0]) & (sh[:, 0] >= lo[0]) & (sl[:, 1] <= hi[1]) & (sh[:, 1] >= lo[1])
        return cand[hit]


def _closest_on_segments(
    p: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Closest points (N, M, 2) on segments a[j]-b[j] (M, 2) to points p (N, 2)."""
    ab = b - a
    denom = np.maximum(np.sum(ab * ab, axis=-1), 1e-300)
    t = np.clip(np.einsum("nmk,mk->nm", p[:, None, :] - a[None], ab) / denom, 0.0, 1.0)
    return a[None] + t[..., None] * ab[None]


def segment_segment(
    p0: NDArray[np.float64],
    p1: NDArray[np.float64],
    q0: NDArray[np.float64],
    q1: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Distances between segments p0-p1 (N, 2) and q0-q1 (M, 2): (N, M), and the
    parameter (N, M) in [0, 1] of the closest point on each p segment.

    Closest points of two segments after Ericson, Real-Time Collision
    Detection, section 5.1.9, vectorised over every pair; either segment may
    be a single point.
    """
    d1 = (p1 - p0)[:, None, :]
    d2 = (q1 - q0)[None, :, :]
    r = p0[:, None, :] - q0[None, :, :]
    a = np.broadcast_to(np.sum(d1 * d1, axis=-1), r.shape[:2])
    e = np.broadcast_to(np.sum(d2 * d2, axis=-1), r.shape[:2])
    f = np.sum(d2 * r, axis=-1)
    c = np.sum(d1 * r, axis=-1)
    b = np.sum(d1 * d2, axis=-1)
    a_pt = a <= 1e-300
    e_pt = e <= 1e-300
    a_safe = np.where(a_pt, 1.0, a)
    e_safe = np.where(e_pt, 1.0, e)
    denom = a * e - b * b
    general = denom > 1e-12 * a * e
    s = np.where(general, np.clip((b * f - c * e) / np.where(general, denom, 1.0), 0.0, 1.0), 0.0)
    t = (b * s + f) / e_safe
    s = np.where(
        t < 0.0,
        np.clip(-c / a_safe, 0.0, 1.0),
        np.where(t > 1.0, np.clip((b - c) / a_safe, 0.0, 1.0), s),
    )
    t = np.clip(t, 0.0, 1.0)
    # A point p against segment q, segment p against a point q, point to point.
    s = np.where(a_pt, 0.0, np.where(e_pt, np.clip(-c / a_safe, 0.0, 1.0), s))
    t = np.where(e_pt, 0.0, np.where(a_pt, np.clip(f / e_safe, 0.0, 1.0), t))
    c1 = p0[:, None, :] + s[..., None] * d1
    c2 = q0[None, :, :] + t[..., None] * d2
    dist = np.linalg.norm(c1 - c2, axis=-1)
    # (Nearly) parallel pairs: the closest points include an endpoint, so the
    # four endpoint-to-segment distances are exact where the formula above
    # loses precision. Taking the minimum is safe everywhere.
    t0 = np.clip(f / e_safe, 0.0, 1.0) * ~e_pt  # p0 onto q
    t1 = np.clip((f + b) / e_safe, 0.0, 1.0) * ~e_pt  # p1 onto q
    s0 = np.clip(-c / a_safe, 0.0, 1.0) * ~a_pt  # q0 onto p
    s1 = np.clip((b - c) / a_safe, 0.0, 1.0) * ~a_pt  # q1 onto p
    q0b, q1b, p0b = q0[None, :, :], q1[None, :, :], p0[:, None, :]
    cands = (
        (np.linalg.norm(p0b - (q0b + t0[..., None] * d2), axis=-1), np.zeros_like(s)),
        (np.linalg.norm(p0b + d1 - (q0b + t1[..., None] * d2), axis=-1), np.ones_like(s)),
        (np.linalg.norm(p0b + s0[..., None] * d1 - q0b, axis=-1), s0),
        (np.linalg.norm(p0b + s1[..., None] * d1 - q1b, axis=-1), s1),
    )
    for d_end, s_end in cands:
        use = d_end < dist
        dist = np.where(use, d_end, dist)
        s = np.where(use, s_end, s)
    return dist, s


@dataclass(frozen=True)
class Touch:
    """One obstacle within reach of a point: for contacts and bumpers."""

    name: str
    """What is touched, e.g. 'wall w3', 'person anna'."""
    gap: float
    """Distance from the point to the obstacle's surface, m."""
    direction: tuple[float, float]
    """Unit vector (world frame) from the point towards the obstacle."""


class Obstacles:
    """Every solid thing of a world in a band of heights, for a round robot.

    Built from a :class:`World` by :meth:`from_world`. All distances are to
    obstacle surfaces, in metres; a negative clearance means the point lies
    inside an obstacle.
    """

    def __init__(
        self,
        names: list[str],
        capsules: _Segments,
        edges: _Segments,
        grid_edges: _Segments,
        circles_c: NDArray[np.float64],
        circles_r: NDArray[np.float64],
        circles_owner: NDArray[np.int64],
        boxes: NDArray[np.float64],
        boxes_owner: NDArray[np.int64],
        world: World,
    ) -> None:
        self.names = names
        """Display name of each owner id."""
        self.capsules = capsules
        """Wall pieces, lintels and door leaves."""
        self.edges = edges
        """Box outlines (owner = box index into :attr:`boxes`)."""
        self.grid_edges = grid_edges
        """Boundary edges of a map world's solid cells."""
        self.circles_c = circles_c
        self.circles_r = circles_r
        self.circles_owner = circles_owner
        self.boxes = boxes
        """Box footprints (B, 4, 2)."""
        self.boxes_owner = boxes_owner
        self.world = world
        self._solid = world.solid.occupied if world.solid is not None else None

    # ------------------------------------------------------------------ building

    @staticmethod
    def from_world(world: World, z_max: float = math.inf, people: bool = True) -> Obstacles:
        """The obstacles of ``world`` that reach into the band from the floor to ``z_max``.

        ``z_max`` is the top of the robot (a lintel lower than that blocks
        its doorway). ``people=False`` leaves the people out (for the
        static-map ground truth).
        """
        names: list[str] = []
        ca: list[NDArray[np.float64]] = []
        cb: list[NDArray[np.float64]] = []
        ch: list[float] = []
        co: list[int] = []

        def capsule(
            a: NDArray[np.float64], b: NDArray[np.float64], half: float, owner: int
        ) -> None:
            ca.append(np.asarray(a, dtype=np.float64))
            cb.append(np.asarray(b, dtype=np.float64))
            ch.append(half)
            co.append(owner)

        wall_id: dict[str, int] = {}
        for w in world.walls:
            wall_id[w.name] = len(names)
            names.append(f"wall {w.name}")
        for piece in world.wall_pieces():
            half = piece.owner.thickness / 2.0
            a, b = _trim(
                piece.start,
                piece.end,
                0.0 if piece.starts_at_vertex else half,
                0.0 if piece.ends_at_vertex else half,
            )
            capsule(a, b, half, wall_id[piece.wall])
        for d in world.doors:
            wall = world.wall(d.wall)
            if d.height < z_max and wall.height > d.height:
                gap = d.gap_segment()
                capsule(gap[0], gap[1], wall.thickness / 2.0, wall_id[wall.name])
            owner = len(names)
            names.append(f"door {d.name}")
            leaf = d.leaf_segment()
            a, b = _trim(leaf[0], leaf[1], d.thickness / 2.0, d.thickness / 2.0)
            capsule(a, b, d.thickness / 2.0, owner)
        capsules = _Segments(
            np.array(ca).reshape(-1, 2),
            np.array(cb).reshape(-1, 2),
            np.array(ch),
            np.array(co, dtype=np.int64),
        )

        cc: list[tuple[float, float]] = []
        cr: list[float] = []
        cown: list[int] = []
        for p in world.pillars:
            cc.append(p.center)
            cr.append(p.radius)
            cown.append(len(names))
            names.append(f"pillar {p.name}")
        if people:
            for person in world.people:
                cc.append(person.position)
                cr.append(person.radius)
                cown.append(len(names))
                names.append(f"person {person.name}")

        boxes = np.array([b.corners() for b in world.boxes]).reshape(-1, 4, 2)
        box_owner = np.arange(len(names), len(names) + len(world.boxes), dtype=np.int64)
        names.extend(f"{b.kind} {b.name}" for b in world.boxes)
        ea = boxes.reshape(-1, 2)
        eb = np.roll(boxes, -1, axis=1).reshape(-1, 2)
        edges = _Segments(ea, eb, np.zeros(len(ea)), np.repeat(np.arange(len(boxes)), 4))

        if world.solid is not None:
            ga, gb = grid_boundary(world.solid.occupied, world.solid.resolution, world.solid.origin)
            gown = len(names)
            names.append("solid cells")
            grid_edges = _Segments(ga, gb, np.zeros(len(ga)), np.full(len(ga), gown))
        else:
            grid_edges = _Segments(
                np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=np.int64)
            )
        return Obstacles(
            names,
            capsules,
            edges,
            grid_edges,
            np.array(cc, dtype=np.float64).reshape(-1, 2),
            np.array(cr, dtype=np.float64),
            np.array(cown, dtype=np.int64),
            boxes,
            box_owner,
            world,
        )

    # ------------------------------------------------------------------ queries

    def clearance(self, xy: ArrayLike, cap: float = math.inf) -> NDArray[np.float64]:
        """Distance (N,) from points (N, 2) to the nearest obstacle surface, m.

        Negative inside an obstacle. With a finite ``cap`` values above it
        are only known to be >= cap (and are returned as cap): the query
        then looks at nearby shapes only, which is much faster.
        """
        p = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        out = np.empty(len(p))
        step = max(1, _CHUNK // max(1, len(self.grid_edges) + len(self.capsules) + 1))
        step = max(step, 64)
        for i in range(0, len(p), step):
            out[i : i + step] = self._clearance(p[i : i + step], cap)
        return out

    def _clearance(self, p: NDArray[np.float64], cap: float) -> NDArray[np.float64]:
        d = np.full(len(p), cap)
        lo = p.min(axis=0) - cap
        hi = p.max(axis=0) + cap
        if not math.isfinite(cap):
            lo = np.full(2, -np.inf)
            hi = np.full(2, np.inf)
        for segs in (self.capsules, self.grid_edges):
            idx = segs.select(lo, hi)
            if len(idx):
                dist = self._point_dist(p, segs, idx)
                d = np.minimum(d, dist)
        if len(self.circles_r):
            dc = np.linalg.norm(p[:, None, :] - self.circles_c[None], axis=-1) - self.circles_r
            d = np.minimum(d, dc.min(axis=1))
        if len(self.boxes):
            idx = self.edges.select(lo, hi)
            if len(idx):
                dist = np.linalg.norm(
                    p[:, None, :] - _closest_on_segments(p, self.edges.a[idx], self.edges.b[idx]),
                    axis=-1,
                )
                owners = self.edges.owner[idx]
                for k in np.unique(owners):
                    dk = dist[:, owners == k].min(axis=1)
                    inside = points_in_polygon(p, self.boxes[k])
                    d = np.minimum(d, np.where(inside, -dk, dk))
        if self._solid is not None:
            inside = self.in_solid_cells(p)
            if np.any(inside):
                idx = np.arange(len(self.grid_edges))
                dg = self._point_dist(p[inside], self.grid_edges, idx)
                d[inside] = np.minimum(d[inside], -dg)
        return d

    @staticmethod
    def _point_dist(
        p: NDArray[np.float64], segs: _Segments, idx: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        a, b = segs.a[idx], segs.b[idx]
        close = _closest_on_segments(p, a, b)
        return (np.linalg.norm(p[:, None, :] - close, axis=-1) - segs.half[idx]).min(axis=1)

    def in_solid_cells(self, xy: ArrayLike) -> NDArray[np.bool_]:
        """(N,) points in a solid cell of a map world (outside the grid counts as solid)."""
        p = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        if self._solid is None or self.world.solid is None:
            return np.zeros(len(p), dtype=bool)
        rows, cols = self.world.solid.world_to_cell(p)
        ok = self.world.solid.inside(rows, cols)
        out = np.ones(len(p), dtype=bool)
        out[ok] = self._solid[rows[ok], cols[ok]]
        return out

    def nearest(self, xy: ArrayLike) -> tuple[float, str]:
        """Clearance of one point and the name of the nearest obstacle."""
        p = np.asarray(xy, dtype=np.float64).reshape(1, 2)
        best, name = math.inf, ""
        for segs in (self.capsules, self.grid_edges, self.edges):
            if len(segs):
                close = _closest_on_segments(p, segs.a, segs.b)[0]
                dist = np.linalg.norm(p[0] - close, axis=-1) - segs.half
                k = int(np.argmin(dist))
                owner = int(segs.owner[k])
                if segs is self.edges:
                    owner = int(self.boxes_owner[owner])
                if dist[k] < best:
                    best, name = float(dist[k]), self.names[owner]
        if len(self.circles_r):
            dc = np.linalg.norm(self.circles_c - p[0], axis=-1) - self.circles_r
            k = int(np.argmin(dc))
            if dc[k] < best:
                best, name = float(dc[k]), self.names[int(self.circles_owner[k])]
        for k in range(len(self.boxes)):
            if points_in_polygon(p, self.boxes[k])[0]:
                return -0.0, self.names[int(self.boxes_owner[k])]
        if self.in_solid_cells(p)[0]:
            return -0.0, "solid cells"
        return best, name

    def local(self, lo: ArrayLike, hi: ArrayLike) -> LocalObstacles:
        """The shapes whose bounding boxes meet the box lo-hi (x, y each), m."""
        lo_ = np.asarray(lo, dtype=np.float64)
        hi_ = np.asarray(hi, dtype=np.float64)
        a, b, half, owner = [], [], [], []
        for segs in (self.capsules, self.grid_edges, self.edges):
            idx = segs.select(lo_, hi_)
            if len(idx):
                a.append(segs.a[idx])
                b.append(segs.b[idx])
                half.append(segs.half[idx])
                own = segs.owner[idx]
                owner.append(self.boxes_owner[own] if segs is self.edges else own)
        if len(self.circles_r):
            c, r = self.circles_c, self.circles_r[:, None]
            near = np.flatnonzero(np.all((c + r >= lo_) & (c - r <= hi_), axis=1))
        else:
            near = np.zeros(0, dtype=np.int64)
        return LocalObstacles(
            np.concatenate(a) if a else np.zeros((0, 2)),
            np.concatenate(b) if b else np.zeros((0, 2)),
            np.concatenate(half) if half else np.zeros(0),
            np.concatenate(owner) if owner else np.zeros(0, dtype=np.int64),
            self.circles_c[near],
            self.circles_r[near],
            self.circles_owner[near],
            self.names,
        )

    def touches(self, xy: ArrayLike, reach: float) -> list[Touch]:
        """Every obstacle whose surface is within ``reach`` of the point."""
        p = np.asarray(xy, dtype=np.float64).reshape(2)
        return self.local(p - reach, p + reach).touches(p, reach)

    def path_clear(self, vertices: ArrayLike, radius: float) -> bool:
        """Whether a disk of ``radius`` can slide along the polyline (K, 2).

        The disk may start touching (within the numerical slack) and move
        away or along; it may not come closer than ``radius`` to anything.
        """
        v = np.asarray(vertices, dtype=np.float64).reshape(-1, 2)
        return self.local(v.min(axis=0) - radius, v.max(axis=0) + radius).path_clear(v, radius)

    def clearance_raster(
        self, origin: tuple[float, float], shape: tuple[int, int], resolution: float, cap: float
    ) -> NDArray[np.float64]:
        """min(clearance, cap) at the centres of an axis-aligned raster (H, W).

        Cell (i, j) has its centre at ``origin + ((j + 0.5), (i + 0.5)) *
        resolution``. Works shape by shape on the cells near each one, so a
        map world with many thousands of edges stays fast.
        """
        h, w = shape
        ox, oy = origin
        out = np.full((h, w), float(cap))

        def window(
            lo: NDArray[np.float64], hi: NDArray[np.float64]
        ) -> tuple[slice, slice, NDArray[np.float64]] | None:
            j0 = max(0, int(math.floor((lo[0] - ox) / resolution - 0.5)))
            j1 = min(w, int(math.ceil((hi[0] - ox) / resolution + 0.5)))
            i0 = max(0, int(math.floor((lo[1] - oy) / resolution - 0.5)))
            i1 = min(h, int(math.ceil((hi[1] - oy) / resolution + 0.5)))
            if j0 >= j1 or i0 >= i1:
                return None
            xs = ox + (np.arange(j0, j1) + 0.5) * resolution
            ys = oy + (np.arange(i0, i1) + 0.5) * resolution
            pts = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
            return slice(i0, i1), slice(j0, j1), pts

        aligned = self._grid_aligned(origin, resolution)
        if aligned is not None:
            np.minimum(out, self._grid_clearance(aligned, shape, resolution, cap), out=out)
        for segs in (self.capsules,) if aligned is not None else (self.capsules, self.grid_edges):
            for k in range(len(segs)):
                win = window(segs.lo[k] - cap, segs.hi[k] + cap)
                if win is None:
                    continue
                rs, cs, pts = win
                close = _closest_on_segments(pts, segs.a[k : k + 1], segs.b[k : k + 1])[:, 0]
                dist = np.linalg.norm(pts - close, axis=-1) - segs.half[k]
                block = out[rs, cs]
                np.minimum(block, dist.reshape(block.shape), out=block)
        for k in range(len(self.circles_r)):
            c, r = self.circles_c[k], self.circles_r[k]
            win = window(c - r - cap, c + r + cap)
            if win is None:
                continue
            rs, cs, pts = win
            dist = np.linalg.norm(pts - c, axis=-1) - r
            block = out[rs, cs]
            np.minimum(block, dist.reshape(block.shape), out=block)
        for k in range(len(self.boxes)):
            poly = self.boxes[k]
            win = window(poly.min(axis=0) - cap, poly.max(axis=0) + cap)
            if win is None:
                continue
            rs, cs, pts = win
            a, b = poly, np.roll(poly, -1, axis=0)
            dist = np.linalg.norm(pts[:, None, :] - _closest_on_segments(pts, a, b), axis=-1).min(
                axis=1
            )
            dist = np.where(points_in_polygon(pts, poly), -dist, dist)
            block = out[rs, cs]
            np.minimum(block, dist.reshape(block.shape), out=block)
        if self._solid is not None and aligned is None:
            xs = ox + (np.arange(w) + 0.5) * resolution
            ys = oy + (np.arange(h) + 0.5) * resolution
            pts = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
            inside = self.in_solid_cells(pts).reshape(h, w)
            out[inside] = np.minimum(out[inside], -resolution)
        return out

    def _grid_aligned(
        self, origin: tuple[float, float], resolution: float
    ) -> tuple[int, int] | None:
        """Cell offset (rows, cols) of a raster that shares the map's cells, else None."""
        solid = self.world.solid
        if solid is None or abs(solid.origin[2]) > 1e-12:
            return None
        if abs(solid.resolution - resolution) > 1e-9 * resolution:
            return None
        fj = (origin[0] - solid.origin[0]) / resolution
        fi = (origin[1] - solid.origin[1]) / resolution
        if abs(fj - round(fj)) > 1e-6 or abs(fi - round(fi)) > 1e-6:
            return None
        return round(fi), round(fj)

    def _grid_clearance(
        self, offset: tuple[int, int], shape: tuple[int, int], resolution: float, cap: float
    ) -> NDArray[np.float64]:
        """min(exact distance to the solid squares, cap) at the map's own cell centres.

        The distance from a cell centre to the square of the cell (di, dj)
        away is res * hypot(max(|di| - 1/2, 0), max(|dj| - 1/2, 0)); one
        shifted whole-grid mask per offset within ``cap``.
        """
        assert self._solid is not None
        h, w = shape
        k = int(math.ceil(cap / resolution)) + 1
        si, sj = offset
        sh, sw = self._solid.shape
        # Solid mask on the raster, padded by k; outside the map counts as solid.
        mask = np.ones((h + 2 * k, w + 2 * k), dtype=bool)
        r0, r1 = max(0, si), min(sh, si + h)
        c0, c1 = max(0, sj), min(sw, sj + w)
        if r1 > r0 and c1 > c0:
            mask[k + r0 - si : k + r1 - si, k + c0 - sj : k + c1 - sj] = self._solid[r0:r1, c0:c1]
        out = np.full((h, w), float(cap))
        inside = mask[k : k + h, k : k + w]
        for di in range(-k, k + 1):
            for dj in range(-k, k + 1):
                if di == 0 and dj == 0:
                    continue
                f = resolution * math.hypot(max(abs(di) - 0.5, 0.0), max(abs(dj) - 0.5, 0.0))
                if f >= cap:
                    continue
                view = mask[k + di : k + di + h, k + dj : k + dj + w]
                np.minimum(out, f, out=out, where=view)
        out[inside] = -resolution
        return out


@dataclass(frozen=True)
class LocalObstacles:
    """A few nearby shapes of :class:`Obstacles`, gathered once and queried often."""

    a: NDArray[np.float64]
    """Segment starts (S, 2), m (wall pieces, leaves, lintels, box and grid edges)."""
    b: NDArray[np.float64]
    """Segment ends (S, 2), m."""
    half: NDArray[np.float64]
    """Half thickness (S,), m."""
    owner: NDArray[np.int64]
    """Owner id (S,) into ``names``."""
    cc: NDArray[np.float64]
    """Circle centres (C, 2), m (pillars, people)."""
    cr: NDArray[np.float64]
    """Circle radii (C,), m."""
    cown: NDArray[np.int64]
    """Owner id (C,) into ``names``."""
    names: list[str]

    def path_clear(self, vertices: NDArray[np.float64], radius: float) -> bool:
        """See :meth:`Obstacles.path_clear` (only these shapes are checked)."""
        p0, p1 = vertices[:-1], vertices[1:]
        lengths = np.linalg.norm(p1 - p0, axis=-1)[:, None]
        limit = radius - _TOL
        if len(self.half):
            dist, s = segment_segment(p0, p1, self.a, self.b)
            if np.any((dist - self.half < limit) & (s * lengths > _MOVE_EPS)):
                return False
        if len(self.cr):
            d = p1 - p0
            a2 = np.maximum(np.sum(d * d, axis=-1), 1e-300)[:, None]
            t = np.clip(np.einsum("nmk,nk->nm", self.cc[None] - p0[:, None], d) / a2, 0.0, 1.0)
            closest = p0[:, None, :] + t[..., None] * d[:, None, :]
            dist = np.linalg.norm(closest - self.cc[None], axis=-1) - self.cr
            if np.any((dist < limit) & (t * lengths > _MOVE_EPS)):
                return False
        return True

    def touches(self, p: NDArray[np.float64], reach: float) -> list[Touch]:
        """Shapes whose surface is within ``reach`` of point p (2,)."""
        out: list[Touch] = []
        if len(self.half):
            close = _closest_on_segments(p[None], self.a, self.b)[0]
            vec = close - p
            dist = np.linalg.norm(vec, axis=-1)
            gap = dist - self.half
            for k in np.flatnonzero(gap < reach):
                u = vec[k] / dist[k] if dist[k] > 0 else np.array([1.0, 0.0])
                out.append(
                    Touch(self.names[int(self.owner[k])], float(gap[k]), (float(u[0]), float(u[1])))
                )
        if len(self.cr):
            vec = self.cc - p
            dist = np.linalg.norm(vec, axis=-1)
            gap = dist - self.cr
            for k in np.flatnonzero(gap < reach):
                u = vec[k] / dist[k] if dist[k] > 0 else np.array([1.0, 0.0])
                out.append(
                    Touch(self.names[int(self.cown[k])], float(gap[k]), (float(u[0]), float(u[1])))
                )
        return out


def _trim(
    a: NDArray[np.float64], b: NDArray[np.float64], at_a: float, at_b: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Shorten segment a-b by ``at_a`` and ``at_b`` so round capsule caps end flush."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    length = float(np.linalg.norm(b - a))
    if length <= 0.0:
        return a.copy(), b.copy()
    if at_a + at_b >= length:
        mid = a + (b - a) * (at_a / (at_a + at_b) if at_a + at_b > 0 else 0.5)
        return mid, mid.copy()
    u = (b - a) / length
    return a + at_a * u, b - at_b * u


def grid_boundary(
    solid: NDArray[np.bool_], resolution: float, origin: tuple[float, float, float]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Straight edges between solid and free cells of a grid, world frame.

    Everything outside the grid counts as solid. Collinear neighbouring
    edges are merged into one segment, so a straight wall of a map is a few
    long segments. Returns start and end points, each (E, 2), metres.
    """
    occ = np.asarray(solid, dtype=bool)
    pad = np.pad(occ, 1, constant_values=True)
    starts: list[NDArray[np.float64]] = []
    ends: list[NDArray[np.float64]] = []
    # Horizontal edges: hdiff[i, j] is the edge at local y = i between cells
    # (i - 1, j) and (i, j), spanning local x = j .. j + 1.
    hdiff = pad[1:, 1:-1] != pad[:-1, 1:-1]
    rows, c0, c1 = _runs(hdiff)
    starts.append(np.stack([c0, rows], axis=-1))
    ends.append(np.stack([c1, rows], axis=-1))
    # Vertical edges: vdiff[i, j] is the edge at local x = j, spanning y = i .. i + 1.
    vdiff = pad[1:-1, 1:] != pad[1:-1, :-1]
    cols, r0, r1 = _runs(vdiff.T)
    starts.append(np.stack([cols, r0], axis=-1))
    ends.append(np.stack([cols, r1], axis=-1))
    s = np.concatenate(starts).astype(np.float64) * resolution
    e = np.concatenate(ends).astype(np.float64) * resolution
    ox, oy, yaw = origin
    pose = SE2(ox, oy, yaw)
    return pose.apply(s).reshape(-1, 2), pose.apply(e).reshape(-1, 2)


def _runs(
    mask: NDArray[np.bool_],
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Runs of True along each row: (row, first, one past last) arrays."""
    m = np.pad(mask.astype(np.int8), ((0, 0), (1, 1)))
    d = np.diff(m, axis=1)
    r_on, c_on = np.nonzero(d == 1)
    r_off, c_off = np.nonzero(d == -1)
    return r_on, c_on, c_off


# --------------------------------------------------------------------------- body


@dataclass(frozen=True)
class Contact:
    """What the rim felt during one step of the body."""

    bump_left: bool = False
    """Left bumper pressed: a contact on the front arc, left of the heading."""
    bump_right: bool = False
    """Right bumper pressed: a contact on the front arc, right of the heading."""
    touching: bool = False
    """The rim touches an obstacle (anywhere around it) at the end of the step."""
    bearing: float | None = None
    """Bearing of the nearest contact point in the robot frame, rad
    (0 ahead, positive to the left); None when not touching."""
    blocked: bool = False
    """The step was shortened because the rim reached an obstacle."""
    fraction: float = 1.0
    """Fraction of the commanded arc actually driven, 0..1."""
    obstacle: str = ""
    """Name of the nearest touched obstacle ('' when not touching)."""

    @property
    def bumped(self) -> bool:
        return self.bump_left or self.bump_right


class SimBody:
    """The round differential-drive base as it truly moves in the world.

    ``pose`` is the true pose (world frame). :meth:`step` drives both wheels
    for ``dt`` seconds along the exact arc; collisions shorten the step to
    the first contact of the disk of radius ``config.radius``.
    """

    def __init__(self, world: World, config: BodyConfig, pose: SE2 | None = None) -> None:
        self.world = world
        self.config = config
        self.radius = float(config.radius)
        self.wheelbase = float(config.wheelbase)
        if config.bumper_centre_deg > config.bumper_arc_deg:
            raise ConfigError(
                "config",
                "body.bumper_centre_deg",
                f"must be <= body.bumper_arc_deg ({config.bumper_arc_deg:g}), "
                f"got {config.bumper_centre_deg:g}",
            )
        self._half_arc = math.radians(config.bumper_arc_deg) / 2.0
        self._half_centre = math.radians(config.bumper_centre_deg) / 2.0
        self.obstacles = Obstacles.from_world(world, z_max=config.height)
        self._pose = SE2()
        self._budget = 0.0
        self._last = Contact()
        self.place(pose if pose is not None else world.start)

    @property
    def pose(self) -> SE2:
        """True pose of the robot centre, world frame."""
        return self._pose

    @property
    def last_contact(self) -> Contact:
        """The contact state after the latest step (or placement)."""
        return self._last

    def place(self, pose: SE2) -> None:
        """Put the robot at ``pose``; raises WorldError when its disk would overlap anything."""
        c, name = self.obstacles.nearest((pose.x, pose.y))
        if c < self.radius - _TOL:
            raise WorldError(
                self.world.source,
                "start",
                f"the robot (radius {self.radius:.3f} m) at ({pose.x:.2f}, {pose.y:.2f}) "
                f"overlaps {name} (clearance {max(c, 0.0):.3f} m)",
            )
        self._pose = pose
        self._refresh_budget()
        self._last = self._contact(False, 1.0)

    def clearance(self, xy: ArrayLike) -> float:
        """Distance from a point (x, y) to the nearest obstacle surface, m (negative inside)."""
        return float(self.obstacles.clearance(np.asarray(xy, dtype=np.float64).reshape(1, 2))[0])

    def step(self, v_left: float, v_right: float, dt: float) -> Contact:
        """Drive the wheels at ``v_left``/``v_right`` (m/s) for ``dt`` seconds."""
        if not (math.isfinite(v_left) and math.isfinite(v_right) and math.isfinite(dt)):
            raise ValueError(f"SimBody.step: values must be finite, got {v_left}, {v_right}, {dt}")
        if dt < 0.0:
            raise ValueError(f"SimBody.step: dt must be >= 0, got {dt}")
        v = 0.5 * (v_left + v_right)
        w = (v_right - v_left) / self.wheelbase
        length = abs(v) * dt
        fraction, blocked = 1.0, False
        local: LocalObstacles | None = None
        checked = length > 0.0 and length > self._budget
        if checked:
            full = self._arc_vertices(v * dt, w * dt)
            reach = self.radius + CONTACT_GAP
            local = self.obstacles.local(full.min(axis=0) - reach, full.max(axis=0) + reach)
            if not local.path_clear(full, self.radius):
                blocked = True
                fraction = self._contact_fraction(local, v * dt, w * dt, length)
        self._pose = self._pose @ arc_motion(v * dt * fraction, w * dt * fraction)
        if checked:
            self._refresh_budget()
        else:
            self._budget -= length
        self._last = self._contact(blocked, fraction, local)
        return self._last

    # ------------------------------------------------------------------ internals

    def _arc_vertices(self, distance: float, angle: float) -> NDArray[np.float64]:
        """World positions (K, 2) along the arc from the current pose, ends included."""
        n = max(1, math.ceil(abs(angle) / _MAX_CHORD_ANGLE))
        k = np.linspace(0.0, 1.0, n + 1)
        a = angle * k
        small = np.abs(a) < 1e-9
        a_safe = np.where(small, 1.0, a)
        d = distance * k
        x = np.where(small, d * (1.0 - a * a / 6.0), d * np.sin(a) / a_safe)
        y = np.where(small, d * a / 2.0, d * (1.0 - np.cos(a)) / a_safe)
        return self._pose.apply(np.stack([x, y], axis=-1))

    def _contact_fraction(
        self, local: LocalObstacles, distance: float, angle: float, length: float
    ) -> float:
        """Largest fraction of the arc the disk can drive before touching."""

        def clear(f: float) -> bool:
            return local.path_clear(self._arc_vertices(distance * f, angle * f), self.radius)

        first = min(1.0, 1e-9 / length)
        if not clear(first):
            return 0.0
        lo, hi = first, 1.0
        for _ in range(_BISECT_STEPS):
            mid = 0.5 * (lo + hi)
            if clear(mid):
                lo = mid
            else:
                hi = mid
            if (hi - lo) * length < 1e-10:
                break
        return lo

    def _refresh_budget(self) -> None:
        c = self.obstacles.clearance(
            np.array([[self._pose.x, self._pose.y]]), cap=self.radius + _BUDGET_REACH
        )[0]
        self._budget = max(0.0, float(c) - self.radius)

    def _contact(
        self, blocked: bool, fraction: float, local: LocalObstacles | None = None
    ) -> Contact:
        if self._budget >= CONTACT_GAP and not blocked:
            return Contact(fraction=fraction)
        p = np.array([self._pose.x, self._pose.y])
        reach = self.radius + CONTACT_GAP
        touches = local.touches(p, reach) if local is not None else self.obstacles.touches(p, reach)
        if not touches:
            return Contact(blocked=blocked, fraction=fraction)
        left = right = False
        for t in touches:
            bearing = wrap_angle(math.atan2(t.direction[1], t.direction[0]) - self._pose.theta)
            if abs(bearing) <= self._half_arc:
                if abs(bearing) <= self._half_centre:
                    left = right = True
                elif bearing > 0.0:
                    left = True
                else:
                    right = True
        nearest = min(touches, key=lambda t: t.gap)
        bearing = wrap_angle(
            math.atan2(nearest.direction[1], nearest.direction[0]) - self._pose.theta
        )
        return Contact(left, right, True, bearing, blocked, fraction, nearest.name)


def arc_motion(distance: float, angle: float) -> SE2:
    """Exact motion of a differential drive along an arc, robot frame.

    ``distance`` is the signed arc length of the centre, m; ``angle`` the
    heading change, rad. Straight motion and turning on the spot are the
    limits ``angle -> 0`` and ``distance -> 0``.
    """
    if abs(angle) < 1e-9:
        return SE2(distance * (1.0 - angle * angle / 6.0), distance * angle / 2.0, angle)
    return SE2(
        distance * math.sin(angle) / angle,
        distance * (1.0 - math.cos(angle)) / angle,
        angle,
    )
