"""Vertical edges as point landmarks for the wall model's pose filter.

Seen from above, a matched vertical edge is a point: a jamb, a poster's
border, a corner, a table leg. The spines measure the robot's distance
from a wall only, so along a corridor nothing but its far end corrects the
odometry, and in a lobby without long walls nothing does. The same edge
seen again from elsewhere measures the whole pose: its bearing (precise to
a fraction of a pixel) and its range.

:class:`EdgeLandmarks` keeps the well localised edges of the views in the
model frame. Each landmark fuses its observations (information form of
the points' covariances: range along the ray, bearing across it), plus two
errors no number of views averages away: the least pose uncertainty it was
seen with (a landmark is never known better than the pose that placed it)
and ``systematic_sigma`` (an edge's own error that repeats in every view:
its localisation on a texture, the range bias far away). Once confirmed, a
landmark fuses only views that know it better than it is known (an
observation from a drifted pose would drag it along).
A landmark is used for the pose after ``min_observations`` views (a
mismatch rarely repeats), and only once the robot has driven
``min_travel`` or turned ``min_turn`` since it first saw it: over a short
way the wheels know the motion better than a chain of new landmarks,
whose far ranges are biased a little (edges farther than about 3 m come out
a few centimetres near in the simulator) and would pull the pose along
with every handover. What the landmarks add is the return: a place seen
again after a loop or a turn on the spot. Unconfirmed landmarks are dropped
after ``prune_after`` seconds unseen.

Association (:func:`associate`): a view's edge and a landmark pair when
they have the same sign and grey levels (``grey_tolerance``) and the
Mahalanobis distance of their positions, with the pose's, the point's and
the landmark's covariances, is within ``gate``, unambiguously both ways.
Occluding edges are left out: the far side's grey level and, on a round
object, the position change with the viewpoint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robot.core.config import EdgeLandmarkConfig


@dataclass(frozen=True)
class EdgeObservations:
    """A view's landmark candidates in the model frame."""

    index: NDArray[np.intp]
    """Index of each candidate among the view's matches (K,)."""
    points: NDArray[np.float64]
    """Positions in the model frame (K, 2), m."""
    cov: NDArray[np.float64]
    """Covariance of each position from the match alone (K, 2, 2), m^2."""
    pose_cov: NDArray[np.float64]
    """Covariance of each position from the pose's uncertainty (K, 2, 2), m^2."""
    sign: NDArray[np.int8]
    """Edge direction (K,), as ``EdgeMatches.sign``."""
    grey: NDArray[np.float64]
    """Grey levels left and right of the edge (K, 2), 0-255."""

    def __len__(self) -> int:
        return int(self.index.shape[0])


def point_covariance(
    ray: NDArray[np.float64], sigma_range: NDArray[np.float64], sigma_bearing: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Covariance (K, 2, 2) of points with ``sigma_range`` along their unit
    ``ray`` (K, 2) and ``sigma_bearing`` across it (K,), m."""
    u = ray
    n = np.stack([-u[:, 1], u[:, 0]], axis=1)
    return (sigma_range**2)[:, None, None] * (u[:, :, None] * u[:, None, :]) + (sigma_bearing**2)[
        :, None, None
    ] * (n[:, :, None] * n[:, None, :])


def _inv2(c: NDArray[np.float64]) -> NDArray[np.float64]:
    """Inverses of symmetric 2x2 matrices (..., 2, 2)."""
    a, b, d = c[..., 0, 0], c[..., 0, 1], c[..., 1, 1]
    det = np.maximum(a * d - b * b, 1e-18)
    out = np.empty_like(c)
    out[..., 0, 0] = d / det
    out[..., 1, 1] = a / det
    out[..., 0, 1] = -b / det
    out[..., 1, 0] = -b / det
    return out


def associate(
    obs: EdgeObservations,
    points: NDArray[np.float64],
    cov: NDArray[np.float64],
    sign: NDArray[np.int8],
    grey: NDArray[np.float64],
    gate: float,
    grey_tolerance: float,
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.bool_]]:
    """Unambiguous pairs (observation indices, landmark indices) of ``obs``
    with the landmarks ``points`` (L, 2) of covariance ``cov`` (L, 2, 2),
    ``sign`` (L,) and ``grey`` (L, 2): same sign, grey levels within
    ``grey_tolerance`` (summed over both sides) and Mahalanobis distance at
    most ``gate`` (sigmas) with all three covariances; and which observations
    (K,) have any candidate (an ambiguous one starts no new landmark)."""
    k, m = len(obs), points.shape[0]
    if k == 0 or m == 0:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty, np.zeros(k, dtype=bool)
    d = obs.points[:, None, :] - points[None, :, :]  # (K, L, 2)
    s = (obs.cov + obs.pose_cov)[:, None] + cov[None]  # (K, L, 2, 2)
    si = _inv2(s)
    d2 = np.einsum("kli,klij,klj->kl", d, si, d)
    ok = (
        (d2 <= gate * gate)
        & (obs.sign[:, None] == sign[None, :])
        & (np.abs(obs.grey[:, None, :] - grey[None, :, :]).sum(axis=2) <= grey_tolerance)
    )
    one = ok.sum(axis=1) == 1
    cols = np.argmax(ok, axis=1)
    unique = one & (ok.sum(axis=0)[cols] == 1)
    rows = np.flatnonzero(unique)
    return rows.astype(np.intp), cols[rows].astype(np.intp), ok.any(axis=1)


class EdgeLandmarks:
    """The landmark store (stateful): positions, covariances and appearance."""

    def __init__(self, cfg: EdgeLandmarkConfig) -> None:
        self.cfg = cfg
        self.reset()

    def reset(self) -> None:
        """Forget every landmark."""
        self._pos = np.zeros((0, 2))
        self._info = np.zeros((0, 2, 2))
        """Summed information of the observations' point covariances, 1/m^2."""
        self._floor = np.zeros(0)
        """Least pose variance (per axis) the landmark was seen with, m^2."""
        self._sign = np.zeros(0, dtype=np.int8)
        self._grey = np.zeros((0, 2))
        self._n = np.zeros(0, dtype=np.int64)
        self._last = np.zeros(0)
        self._born = np.zeros((0, 2))
        """Odometer (distance driven m, angle turned rad) when first seen."""

    def __len__(self) -> int:
        return int(self._pos.shape[0])

    @property
    def positions(self) -> NDArray[np.float64]:
        """Confirmed landmarks (seen in ``min_observations`` views) (L, 2), model frame, m."""
        return self._pos[self._n >= self.cfg.min_observations].copy()

    def positions_of(self, idx: NDArray[np.intp]) -> NDArray[np.float64]:
        """Positions of landmarks ``idx`` (K, 2), model frame, m."""
        return self._pos[idx]

    def floors(self, idx: NDArray[np.intp]) -> NDArray[np.float64]:
        """The variance (per axis) of landmarks ``idx`` that no view averages
        away (K,): the least pose variance they were placed with plus
        ``systematic_sigma`` squared, m^2."""
        return self._floor[idx] + self.cfg.systematic_sigma**2

    def covariances(self, idx: NDArray[np.intp]) -> NDArray[np.float64]:
        """Covariance of landmarks ``idx`` (K, 2, 2), m^2."""
        return _inv2(self._info[idx]) + self.floors(idx)[:, None, None] * np.eye(2)[None]

    def pairs(
        self, obs: EdgeObservations, odometer: tuple[float, float]
    ) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Pairs of ``obs`` with the landmarks that may correct the pose
        (observation indices, landmark indices): confirmed, and first seen at
        least ``min_travel`` or ``min_turn`` ago on the ``odometer``
        (distance driven m, angle turned rad)."""
        rows, lms, _ = self._pairs(obs, odometer)
        return rows, lms

    def _pairs(
        self, obs: EdgeObservations, odometer: tuple[float, float] | None
    ) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.bool_]]:
        cfg = self.cfg
        if len(obs) == 0 or len(self) == 0:
            empty = np.zeros(0, dtype=np.intp)
            return empty, empty, np.zeros(len(obs), dtype=bool)
        lo = obs.points.min(axis=0) - cfg.search_radius
        hi = obs.points.max(axis=0) + cfg.search_radius
        near = np.all((self._pos >= lo) & (self._pos <= hi), axis=1)
        if odometer is not None:
            near &= self._n >= cfg.min_observations
            near &= (odometer[0] - self._born[:, 0] >= cfg.min_travel) | (
                odometer[1] - self._born[:, 1] >= cfg.min_turn
            )
        cand = np.flatnonzero(near)
        rows, cols, claimed = associate(
            obs,
            self._pos[cand],
            self.covariances(cand),
            self._sign[cand],
            self._grey[cand],
            cfg.gate,
            cfg.grey_tolerance,
        )
        return rows, cand[cols], claimed

    def observe(self, obs: EdgeObservations, t: float, odometer: tuple[float, float]) -> None:
        """Merge a view (at its corrected pose) at time ``t`` (s) and
        ``odometer`` (distance driven m, angle turned rad) into the
        landmarks: paired observations refine theirs, the others start new
        landmarks."""
        cfg = self.cfg
        rows, lms, claimed = self._pairs(obs, None)
        floor = 0.5 * np.trace(obs.pose_cov, axis1=1, axis2=2)
        if rows.shape[0]:
            n = self._n[lms]
            self._grey[lms] = (self._grey[lms] * n[:, None] + obs.grey[rows]) / (n[:, None] + 1)
            self._n[lms] = n + 1
            self._last[lms] = t
            # A confirmed landmark moves only for a view that knows it better
            # than it is known: fusing views from the poses it corrected
            # would let it follow the robot's drift.
            seen = 0.5 * np.trace(obs.cov[rows] + obs.pose_cov[rows], axis1=1, axis2=2)
            known = 0.5 * np.trace(self.covariances(lms), axis1=1, axis2=2)
            better = (n < cfg.min_observations) | (seen < known)
            rows, lms = rows[better], lms[better]
            w = _inv2(obs.cov[rows])
            info = self._info[lms] + w
            eta = np.einsum("kij,kj->ki", self._info[lms], self._pos[lms]) + np.einsum(
                "kij,kj->ki", w, obs.points[rows]
            )
            self._pos[lms] = np.einsum("kij,kj->ki", _inv2(info), eta)
            self._info[lms] = info
            self._floor[lms] = np.minimum(self._floor[lms], floor[rows])
        new = ~claimed
        if np.any(new):
            self._pos = np.concatenate([self._pos, obs.points[new]])
            self._info = np.concatenate([self._info, _inv2(obs.cov[new])])
            self._floor = np.concatenate([self._floor, floor[new]])
            self._sign = np.concatenate([self._sign, obs.sign[new]])
            self._grey = np.concatenate([self._grey, obs.grey[new]])
            self._n = np.concatenate([self._n, np.ones(int(new.sum()), dtype=np.int64)])
            self._last = np.concatenate([self._last, np.full(int(new.sum()), float(t))])
            self._born = np.concatenate([self._born, np.tile(odometer, (int(new.sum()), 1))])
        self._prune(t)

    def _prune(self, t: float) -> None:
        cfg = self.cfg
        keep = (self._n >= cfg.min_observations) | (t - self._last <= cfg.prune_after)
        if keep.shape[0] - int(keep.sum()) or keep.shape[0] > cfg.max_landmarks:
            idx = np.flatnonzero(keep)
            if idx.shape[0] > cfg.max_landmarks:
                # The most observed, then the most recently seen, stay.
                order = np.lexsort((-self._last[idx], -self._n[idx]))
                idx = np.sort(idx[order[: cfg.max_landmarks]])
            self._select(idx)

    def _select(self, idx: NDArray[np.intp]) -> None:
        self._pos = self._pos[idx]
        self._info = self._info[idx]
        self._floor = self._floor[idx]
        self._sign = self._sign[idx]
        self._grey = self._grey[idx]
        self._n = self._n[idx]
        self._last = self._last[idx]
        self._born = self._born[idx]

    def rotate(self, angle: float, centre: NDArray[np.float64]) -> None:
        """Rotate every landmark by ``angle`` (rad) about ``centre`` (2,), model frame."""
        c, s = math.cos(angle), math.sin(angle)
        r = np.array([[c, -s], [s, c]])
        self._pos = (self._pos - centre) @ r.T + centre
        self._info = r @ self._info @ r.T
