"""Edge stereo matcher along the horizon line (Mobi, Triendl and Kriegman 1987).

The matcher follows the paper's stages, each a pure function here:

1. :func:`propose_matches`: every pair of a reference edge and a right edge
   of the same sign within the disparity range whose grey level on the left
   *or* on the right side is similar, or whose grey-level curve around the
   edge is similar. One similar side is enough, which keeps occluding edges
   seen against different backgrounds. A proposal's similarity is the
   grey-level comparison of the curves around both edges; an occluding edge
   is judged on its similar side only and weighs ``occlusion_weight`` in its
   group.
2. :func:`link_matches`: local consistency. The grey-level comparison
   function (:func:`compare_intervals`, a normalised cross-correlation that
   also weighs differences of standard deviation, mean and interval length)
   is applied to the intervals between each match and its first and second
   neighbours to the left in both images: 4 combinations per match. A
   combination that skips a neighbour pinpoints a marginal edge seen in one
   image only.
3. :func:`group_support`: the links form paths; dynamic programming over
   them sums match qualities along the path of maximal consistency through
   every proposal (constraint propagation). Equal bars that are entirely
   visible get the largest group at the right disparity.
4. :func:`decide_matches`: the final decision is the one-to-one choice of
   maximal summed support (a bipartite assignment). Left-to-right ordering
   is preferred, not enforced: ordered neighbours support each other
   through their links, and a match out of order with a better-supported
   one needs its support times ``order_factor`` to stay above
   ``min_score`` (a pillar in front of a wall still matches). Edges skipped
   by links between chosen matches are eliminated as marginal; an occluding
   edge whose background side holds a nearer match is a false claim and is
   excluded. Competing choices are kept as alternatives with their
   support; the margin of a match's group over the best competitor, times
   the match's similarity, is its confidence, and matches below
   ``min_confidence`` are dropped.
5. :func:`build_matches`: disparities, depths and robot-frame points at
   horizon height, plus the ribbon information (similarity and brightness of
   the interval between neighbouring matches in both images) that the wall
   model needs.

The reference camera is the left one; a point at depth Z appears in the
right image at ``u_ref - d`` with ``d = fx * baseline / Z``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from robot.core.camera import TrinocularHead
from robot.core.config import EdgeConfig, EdgeStereoConfig, PerceptionConfig
from robot.core.errors import check_stage_input, check_stage_time
from robot.core.jit import AVAILABLE as JIT_AVAILABLE
from robot.core.jit import jit
from robot.core.messages import SensorFrames
from robot.perception.edges import EdgeList, check_grey_image, detect_image_edges

COMBINATIONS = ((1, 1), (1, 2), (2, 1), (2, 2))
"""(reference, right) neighbour steps to the left tried by local consistency."""


# --------------------------------------------------------------------------- messages


@dataclass(frozen=True)
class EdgeMatches:
    """Matched vertical edges of one stereo pair, sorted by reference column.

    Neighbouring matches (consecutive entries) bound the ribbons the wall
    model and the free space are made of; ribbon ``k`` lies between match
    ``k`` and match ``k + 1``.
    """

    t: float
    """Capture time of the stereo pair, s."""
    left_index: NDArray[np.intp]
    """Index of the matched edge in ``left_edges`` (N,)."""
    right_index: NDArray[np.intp]
    """Index of the matched edge in ``right_edges`` (N,)."""
    u_ref: NDArray[np.float64]
    """Sub-pixel column in the reference image (N,), pixels, increasing."""
    u_right: NDArray[np.float64]
    """Sub-pixel column in the right image (N,), pixels."""
    disparity: NDArray[np.float64]
    """``u_ref - u_right`` (N,), pixels."""
    disparity_sigma: NDArray[np.float64]
    """Disparity error from both edges' localisation errors (N,), pixels (1 sigma)."""
    depth: NDArray[np.float64]
    """Depth along the reference optical axis (N,), m."""
    depth_sigma: NDArray[np.float64]
    """Depth error propagated from ``disparity_sigma`` (N,), m (1 sigma)."""
    points: NDArray[np.float64]
    """Matched edges (N, 3) in the robot frame at horizon (camera) height, m."""
    sign: NDArray[np.int8]
    """Edge direction (N,): +1 dark-to-bright, -1 bright-to-dark, left to right."""
    grey_ref: NDArray[np.float64]
    """Grey levels left and right of the edge in the reference image (N, 2), 0-255."""
    grey_right: NDArray[np.float64]
    """Grey levels left and right of the edge in the right image (N, 2), 0-255."""
    similarity: NDArray[np.float64]
    """Grey-level similarity of the two edges' curves (N,), 0..1 (of the similar
    side only for an occluding edge)."""
    occluding: NDArray[np.int8]
    """Occluding-edge claim (N,): +1 the near surface is right of the edge (the
    left sides differ between the images), -1 left of it, 0 none."""
    confidence: NDArray[np.float64]
    """Confidence of the final decision (N,), 0..1: similarity times the group's
    margin over the best competing choice."""
    group: NDArray[np.intp]
    """Group (consistent path of neighbour links) each match belongs to (N,)."""
    group_score: NDArray[np.float64]
    """Summed quality of the match's group (N,), quality units."""
    ribbon_similarity: NDArray[np.float64]
    """Grey-level comparison of the interval between matches k and k+1 in both
    images (N-1,), 0..1 (0 where the right image reverses their order)."""
    ribbon_grey_ref: NDArray[np.float64]
    """Mean grey level of the interval between matches k and k+1, reference image (N-1,)."""
    ribbon_grey_right: NDArray[np.float64]
    """Mean grey level of the same interval in the right image (N-1,)."""
    ribbon_std_ref: NDArray[np.float64]
    """Standard deviation of the interval's grey levels, reference image (N-1,)."""
    ribbon_linked: NDArray[np.bool_]
    """Matches k and k+1 are linked neighbours of one group (N-1,)."""
    alt_match: NDArray[np.intp]
    """For each kept alternative choice (K,): the match (index into these arrays)
    it competes with."""
    alt_left_index: NDArray[np.intp]
    """Reference edge of the alternative (K,)."""
    alt_right_index: NDArray[np.intp]
    """Right edge of the alternative (K,)."""
    alt_disparity: NDArray[np.float64]
    """Disparity of the alternative (K,), pixels."""
    alt_support: NDArray[np.float64]
    """Summed group quality supporting the alternative (K,), quality units."""
    left_edges: EdgeList
    """All edges of the reference image's horizon line."""
    right_edges: EdgeList
    """All edges of the right image's horizon line."""
    eliminated_left: NDArray[np.intp]
    """Reference edges eliminated as marginal (seen in this image only)."""
    eliminated_right: NDArray[np.intp]
    """Right edges eliminated as marginal."""

    def __len__(self) -> int:
        return int(self.u_ref.shape[0])

    @property
    def ambiguous(self) -> NDArray[np.bool_]:
        """Matches (N,) that have at least one kept alternative."""
        out = np.zeros(len(self), dtype=bool)
        out[self.alt_match] = True
        return out


# --------------------------------------------------------------------------- intermediate results


@dataclass(frozen=True)
class Proposals:
    """Candidate matches of stage 1."""

    left: NDArray[np.intp]
    """Reference edge of each proposal (M,), sorted by it (then by right edge)."""
    right: NDArray[np.intp]
    """Right edge of each proposal (M,)."""
    disparity: NDArray[np.float64]
    """Disparity (M,), pixels."""
    similarity: NDArray[np.float64]
    """Grey-level comparison of the curves around both edges (M,), 0..1, or of
    the similar side only for an occluding edge (``side`` != 0)."""
    quality: NDArray[np.float64]
    """Weight of the proposal in its group (M,), 0..1: ``similarity``, times
    ``occlusion_weight`` for an occluding edge."""
    side: NDArray[np.int8]
    """Occlusion claim (M,): +1 the quality comes from the right sides (near
    surface on the right, background on the left), -1 from the left sides,
    0 from the whole grey-level curve."""
    index: NDArray[np.intp]
    """Proposal id of each (reference edge, right edge) pair (NL, NR); -1 = none."""

    def __len__(self) -> int:
        return int(self.left.shape[0])


@dataclass(frozen=True)
class Links:
    """Local-consistency links of each proposal to its left neighbour matches."""

    pred: NDArray[np.intp]
    """Linked proposal for each of the 4 neighbour combinations (M, 4); -1 = none."""
    similarity: NDArray[np.float64]
    """Grey-level comparison of the intervals of each combination (M, 4), 0..1."""
    gain: NDArray[np.float64]
    """Score added by following the link (M, 4): similarity minus the skip cost."""


@dataclass(frozen=True)
class Groups:
    """Constraint propagation: best consistent paths through each proposal."""

    forward: NDArray[np.float64]
    """Best summed quality of a path ending at the proposal (M,)."""
    backward: NDArray[np.float64]
    """Best summed quality of a path starting at the proposal (M,)."""
    support: NDArray[np.float64]
    """Best summed quality of a path through the proposal (M,)."""
    parent: NDArray[np.intp]
    """Next proposal to the left on the best path (M,); -1 = none."""
    child: NDArray[np.intp]
    """Next proposal to the right on the best path (M,); -1 = none."""


@dataclass(frozen=True)
class Decision:
    """The final choice of matches."""

    chosen: NDArray[np.intp]
    """Accepted proposal ids (N,)."""
    group: NDArray[np.intp]
    """Group number of each accepted proposal (N,)."""
    group_score: NDArray[np.float64]
    """Summed quality of its group (N,)."""
    linked_to: NDArray[np.intp]
    """Accepted proposal it is linked to on the left inside its group (N,); -1 = none."""
    competitor: NDArray[np.float64]
    """Best support of a competing proposal sharing one of its edges (N,); 0 = none."""
    eliminated_left: NDArray[np.intp]
    """Reference edges eliminated as marginal."""
    eliminated_right: NDArray[np.intp]
    """Right edges eliminated as marginal."""
    support: NDArray[np.float64]
    """Support of every proposal (M,), as in :class:`Groups`, for the alternatives."""


# --------------------------------------------------------------------------- grey-level comparison


def interval_bins(
    line: NDArray[np.float64], x0: NDArray[np.float64], x1: NDArray[np.float64], bins: int
) -> NDArray[np.float64]:
    """Box-averaged grey levels of ``bins`` equal parts of each interval (K, bins).

    The line is read as piecewise constant over pixels (pixel ``k`` covers
    ``[k - 0.5, k + 0.5]``), so sub-pixel interval ends and intervals of any
    length resample without aliasing.
    """
    if JIT_AVAILABLE:
        out = np.empty((x0.shape[0], bins))
        _k_interval_bins(
            np.ascontiguousarray(line, dtype=np.float64),
            np.asarray(x0, dtype=np.float64),
            np.asarray(x1, dtype=np.float64),
            out,
        )
        return out
    w = line.shape[0]
    cum = np.zeros(w + 1)
    np.cumsum(line, out=cum[1:])
    lo = np.clip(np.minimum(x0, x1), -0.5, w - 0.5)
    hi = np.clip(np.maximum(x0, x1), -0.5, w - 0.5)
    t = np.arange(bins + 1, dtype=np.float64) / bins
    xs = lo[:, None] + (hi - lo)[:, None] * t[None, :]
    # Integral of the line from its left end (-0.5) to xs, exact and linear per pixel.
    i = np.minimum((xs + 0.5).astype(np.intp), w - 1)
    f = cum[i] + (xs + 0.5 - i) * line[i]
    width = np.maximum((hi - lo) / bins, 1e-9)
    vals = (f[:, 1:] - f[:, :-1]) / width[:, None]
    # Degenerate (zero-length) intervals read the pixel they sit on.
    flat = (hi - lo) < 1e-6
    if np.any(flat):
        col = np.clip(np.rint(lo[flat]).astype(np.intp), 0, w - 1)
        vals[flat] = line[col][:, None]
    return vals


def compare_intervals(
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    len_x: NDArray[np.float64],
    len_y: NDArray[np.float64],
    cfg: EdgeStereoConfig,
) -> NDArray[np.float64]:
    """Grey-level comparison of interval pairs, 0..1 (K,).

    ``x`` and ``y`` are (K, bins) resampled grey levels, ``len_x`` and
    ``len_y`` the interval lengths in pixels. The result is the product of a
    normalised cross-correlation (regularised by ``flat_std`` so two flat
    intervals correlate), a standard-deviation term ``2 sx sy / (sx^2 +
    sy^2)``, a mean term ``exp(-dmean^2 / 2 grey_tolerance^2)`` and the
    length ratio ``min / max``.
    """
    if JIT_AVAILABLE:
        out = np.empty(x.shape[0])
        _k_compare_intervals(
            np.asarray(x, dtype=np.float64),
            np.asarray(y, dtype=np.float64),
            np.asarray(len_x, dtype=np.float64),
            np.asarray(len_y, dtype=np.float64),
            cfg.flat_std,
            cfg.grey_tolerance,
            out,
        )
        return out
    # Row means as matrix products: far cheaper than reductions on small arrays.
    avg = np.full(x.shape[1], 1.0 / x.shape[1])
    mx = x @ avg
    my = y @ avg
    dx = x - mx[:, None]
    dy = y - my[:, None]
    vx = (dx * dx) @ avg
    vy = (dy * dy) @ avg
    cov = (dx * dy) @ avg
    c2 = cfg.flat_std**2
    sxy = np.sqrt(vx * vy)
    ncc = (cov + 0.5 * c2) / (sxy + 0.5 * c2)
    std_term = (2.0 * sxy + c2) / (vx + vy + c2)
    dm = (mx - my) / cfg.grey_tolerance
    mean_term = np.exp(-0.5 * dm * dm)
    lx, ly = np.maximum(len_x, 1e-9), np.maximum(len_y, 1e-9)
    len_term = np.minimum(lx, ly) / np.maximum(lx, ly)
    return np.clip(ncc, 0.0, 1.0) * std_term * mean_term * len_term


@jit
def _k_interval_bins(
    line: NDArray[np.float64],
    x0: NDArray[np.float64],
    x1: NDArray[np.float64],
    out: NDArray[np.float64],
) -> None:
    """:func:`interval_bins` one interval at a time into ``out`` (K, bins)."""
    w = line.shape[0]
    bins = out.shape[1]
    cum = np.zeros(w + 1)
    for k in range(w):
        cum[k + 1] = cum[k] + line[k]
    for k in range(x0.shape[0]):
        lo = min(max(min(x0[k], x1[k]), -0.5), w - 0.5)
        hi = min(max(max(x0[k], x1[k]), -0.5), w - 0.5)
        if hi - lo < 1e-6:
            col = min(max(int(np.rint(lo)), 0), w - 1)
            for b in range(bins):
                out[k, b] = line[col]
            continue
        width = max((hi - lo) / bins, 1e-9)
        prev = 0.0
        for b in range(bins + 1):
            xs = lo + (hi - lo) * (b / bins)
            i = min(int(xs + 0.5), w - 1)
            f = cum[i] + (xs + 0.5 - i) * line[i]
            if b > 0:
                out[k, b - 1] = (f - prev) / width
            prev = f


@jit
def _k_compare_intervals(
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    len_x: NDArray[np.float64],
    len_y: NDArray[np.float64],
    flat_std: float,
    grey_tolerance: float,
    out: NDArray[np.float64],
) -> None:
    """:func:`compare_intervals` one pair at a time into ``out`` (K,)."""
    n = x.shape[1]
    c2 = flat_std * flat_std
    for k in range(x.shape[0]):
        mx = 0.0
        my = 0.0
        for b in range(n):
            mx += x[k, b]
            my += y[k, b]
        mx /= n
        my /= n
        vx = 0.0
        vy = 0.0
        cov = 0.0
        for b in range(n):
            dx = x[k, b] - mx
            dy = y[k, b] - my
            vx += dx * dx
            vy += dy * dy
            cov += dx * dy
        vx /= n
        vy /= n
        cov /= n
        sxy = math.sqrt(vx * vy)
        ncc = min(max((cov + 0.5 * c2) / (sxy + 0.5 * c2), 0.0), 1.0)
        std_term = (2.0 * sxy + c2) / (vx + vy + c2)
        dm = (mx - my) / grey_tolerance
        lx = max(len_x[k], 1e-9)
        ly = max(len_y[k], 1e-9)
        out[k] = ncc * std_term * math.exp(-0.5 * dm * dm) * (min(lx, ly) / max(lx, ly))


def _trim(
    x0: NDArray[np.float64], x1: NDArray[np.float64], margin: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Interval ends moved inwards by ``margin`` (at most a quarter of the length)."""
    m = np.minimum(margin, 0.25 * np.abs(x1 - x0))
    return x0 + m, x1 - m


def compare_line_intervals(
    line_a: NDArray[np.float64],
    a0: NDArray[np.float64],
    a1: NDArray[np.float64],
    line_b: NDArray[np.float64],
    b0: NDArray[np.float64],
    b1: NDArray[np.float64],
    cfg: EdgeStereoConfig,
) -> NDArray[np.float64]:
    """:func:`compare_intervals` of ``line_a[a0:a1]`` and ``line_b[b0:b1]`` (K,).

    Interval ends are edge positions; the edges' blur is trimmed off before
    the grey levels are compared, the lengths compared are edge to edge.
    """
    if a0.shape[0] == 0:
        return np.zeros(0)
    ta0, ta1 = _trim(a0, a1, cfg.edge_margin)
    tb0, tb1 = _trim(b0, b1, cfg.edge_margin)
    xa = interval_bins(line_a, ta0, ta1, cfg.bins)
    xb = interval_bins(line_b, tb0, tb1, cfg.bins)
    return compare_intervals(xa, xb, np.abs(a1 - a0), np.abs(b1 - b0), cfg)


# --------------------------------------------------------------------------- stage 1


def propose_matches(left: EdgeList, right: EdgeList, cfg: EdgeStereoConfig) -> Proposals:
    """All same-sign pairs in the disparity range with a similar side or curve."""
    nl, nr = len(left), len(right)
    index = np.full((nl, nr), -1, dtype=np.intp)
    empty = Proposals(
        np.zeros(0, np.intp),
        np.zeros(0, np.intp),
        np.zeros(0),
        np.zeros(0),
        np.zeros(0),
        np.zeros(0, np.int8),
        index,
    )
    if nl == 0 or nr == 0:
        return empty
    d = left.positions[:, None] - right.positions[None, :]
    gate = (left.sign[:, None] == right.sign[None, :]) & (d >= cfg.min_disparity)
    gate &= d <= cfg.max_disparity
    ii, jj = np.nonzero(gate)
    if ii.shape[0] == 0:
        return empty
    tol = cfg.grey_tolerance
    s_left = np.exp(-0.5 * ((left.left_grey[ii] - right.left_grey[jj]) / tol) ** 2)
    s_right = np.exp(-0.5 * ((left.right_grey[ii] - right.right_grey[jj]) / tol) ** 2)
    # Grey-level curves around every edge, resampled once per edge: the whole
    # window, and each half without the bin next to the edge (its blur).
    h = cfg.curve_halfwidth
    nb = max(cfg.bins // 2, 2)
    wl = interval_bins(left.line, left.positions - h, left.positions + h, 2 * nb)[ii]
    wr = interval_bins(right.line, right.positions - h, right.positions + h, 2 * nb)[jj]
    full_len = np.full(ii.shape[0], 2.0 * h)
    curve = compare_intervals(wl, wr, full_len, full_len, cfg)
    half_len = 0.5 * full_len
    c_left = compare_intervals(wl[:, : nb - 1], wr[:, : nb - 1], half_len, half_len, cfg)
    c_right = compare_intervals(wl[:, nb + 1 :], wr[:, nb + 1 :], half_len, half_len, cfg)
    left_ok = s_left >= cfg.side_min
    right_ok = s_right >= cfg.side_min
    keep = left_ok | right_ok | (curve >= cfg.curve_min)
    ii, jj = ii[keep], jj[keep]
    curve = curve[keep]
    # One similar side only: an occluding edge seen against two backgrounds.
    one_l = np.where(left_ok[keep], c_left[keep], 0.0)
    one_r = np.where(right_ok[keep], c_right[keep], 0.0)
    one = np.maximum(one_l, one_r)
    occluding = cfg.occlusion_weight * one > curve
    similarity = np.where(occluding, one, curve)
    quality = np.where(occluding, cfg.occlusion_weight * one, curve)
    side = np.where(occluding, np.where(one_r > one_l, 1, -1), 0).astype(np.int8)
    index[ii, jj] = np.arange(ii.shape[0])
    return Proposals(ii, jj, d[ii, jj], similarity, quality, side, index)


# --------------------------------------------------------------------------- stage 2


def link_matches(left: EdgeList, right: EdgeList, props: Proposals, cfg: EdgeStereoConfig) -> Links:
    """Compare the intervals to the first and second left neighbours (4 combinations)."""
    m = len(props)
    pred = np.full((m, len(COMBINATIONS)), -1, dtype=np.intp)
    sim = np.zeros((m, len(COMBINATIONS)))
    if m == 0:
        return Links(pred, sim, sim.copy())
    rows, cols, ids = [], [], []
    for c, (k, l) in enumerate(COMBINATIONS):
        pi, pj = props.left - k, props.right - l
        ok = (pi >= 0) & (pj >= 0)
        pid = np.full(m, -1, dtype=np.intp)
        pid[ok] = props.index[pi[ok], pj[ok]]
        sel = np.flatnonzero(pid >= 0)
        rows.append(sel)
        cols.append(np.full(sel.shape[0], c, dtype=np.intp))
        ids.append(pid[sel])
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    p = np.concatenate(ids)
    lp, rp = left.positions, right.positions
    s = compare_line_intervals(
        left.line,
        lp[props.left[p]],
        lp[props.left[r]],
        right.line,
        rp[props.right[p]],
        rp[props.right[r]],
        cfg,
    )
    good = s >= cfg.link_min
    pred[r[good], c[good]] = p[good]
    sim[r, c] = s
    skips = np.array([k + l - 2 for k, l in COMBINATIONS], dtype=np.float64)
    gain = np.where(pred >= 0, sim - cfg.skip_cost * skips[None, :], 0.0)
    return Links(pred, sim, gain)


# --------------------------------------------------------------------------- stage 3


def group_support(props: Proposals, links: Links) -> Groups:
    """Dynamic programming over the neighbour links (constraint propagation).

    ``forward[m]`` is the best sum of qualities and link gains over paths
    that end at proposal ``m`` coming from the left, ``backward[m]`` the same
    for paths that start at ``m`` going right; their sum minus ``m``'s own
    quality is the support of the best consistent group through ``m``.
    """
    m = len(props)
    q = np.ascontiguousarray(props.quality, dtype=np.float64)
    pred = np.ascontiguousarray(links.pred, dtype=np.intp)
    gain = np.ascontiguousarray(links.gain, dtype=np.float64)
    f = np.empty(m)
    bw = np.empty(m)
    parent = np.empty(m, dtype=np.intp)
    child = np.empty(m, dtype=np.intp)
    _k_group_paths(q, pred, gain, f, bw, parent, child)
    return Groups(
        forward=f,
        backward=bw,
        support=f + bw - props.quality,
        parent=parent,
        child=child,
    )


@jit
def _k_group_paths(
    q: NDArray[np.float64],
    pred: NDArray[np.intp],
    gain: NDArray[np.float64],
    fwd: NDArray[np.float64],
    bwd: NDArray[np.float64],
    parent: NDArray[np.intp],
    child: NDArray[np.intp],
) -> None:
    """The two dynamic-programming passes of :func:`group_support`, in place.

    Scalar float64 arithmetic in the same order as the plain-Python loops it
    replaced, so the results are identical.
    """
    m = q.shape[0]
    nc = pred.shape[1]
    for i in range(m):
        fwd[i] = q[i]
        bwd[i] = q[i]
        parent[i] = -1
        child[i] = -1
    # Proposals are sorted by reference edge and every link goes to a smaller
    # reference edge, so one pass in id order (and one reversed) suffices.
    for i in range(m):
        best = 0.0
        arg = -1
        for c in range(nc):
            p = pred[i, c]
            if p >= 0:
                v = gain[i, c] + fwd[p]
                if v > best:
                    best = v
                    arg = p
        fwd[i] = q[i] + best
        parent[i] = arg
    for i in range(m - 1, -1, -1):
        b = bwd[i]
        for c in range(nc):
            p = pred[i, c]
            if p >= 0:
                v = q[p] + gain[i, c] + b
                if v > bwd[p]:
                    bwd[p] = v
                    child[p] = i


# --------------------------------------------------------------------------- stage 4


def decide_matches(
    left: EdgeList,
    right: EdgeList,
    props: Proposals,
    links: Links,
    groups: Groups,
    cfg: EdgeStereoConfig,
) -> Decision:
    """Final decision over the supported proposals (see the module doc).

    1. The choice that maximises the summed group support with every edge
       used at most once (a maximum-weight bipartite assignment). Groups of
       consistent neighbours support each other, so order-preserving
       interpretations are preferred without forbidding violations.
    2. A match in the opposite left-to-right order to a better-supported
       match is kept only if its support times ``order_factor`` still
       reaches ``min_score``.
    3. Edges skipped by a link between two chosen matches are marginal
       (seen in one image only) and are eliminated.
    4. A match proposed on one similar side only claims an occlusion: its
       similar side is the near surface, the other side a farther
       background. When the neighbouring match on the background side is
       nearer (by more than ``occlusion_tolerance``) the claim is false,
       typically a half-occluded background edge paired with the occluding
       edge: the proposal is excluded and the decision repeated.
    """
    m = len(props)
    nl, nr = len(left), len(right)
    excluded = np.zeros(m, dtype=bool)
    while True:
        chosen = _assign(nl, nr, props, groups.support, excluded, cfg)
        chosen = _order_check(props, groups.support, chosen, cfg)
        chosen, linked, elim_l, elim_r = _links_and_marginals(nl, nr, props, links, chosen)
        bad = _false_occlusions(props, chosen, cfg)
        if bad.shape[0] == 0:
            break
        excluded[bad] = True
    group, score = _groups_of(props, links, chosen, linked)
    # Whole groups whose realised summed quality is too small go (their links
    # stay inside the group, so the other groups are unaffected).
    keep = score >= cfg.min_score
    chosen, group, score, linked = chosen[keep], group[keep], score[keep], linked[keep]
    support = np.where(excluded, 0.0, groups.support)
    # Best competing support: a proposal that shares one edge with a choice
    # and whose other edge is not taken by another choice (a feasible swap).
    used_l = np.zeros(nl, dtype=bool)
    used_r = np.zeros(nr, dtype=bool)
    used_l[props.left[chosen]] = True
    used_r[props.right[chosen]] = True
    best_l = np.zeros(nl)
    best_r = np.zeros(nr)
    if m:
        free = ~excluded
        free[chosen] = False
        free &= _occlusion_feasible(props, chosen, cfg)
        alt_l = free & ~used_r[props.right]
        alt_r = free & ~used_l[props.left]
        np.maximum.at(best_l, props.left[alt_l], support[alt_l])
        np.maximum.at(best_r, props.right[alt_r], support[alt_r])
    comp = np.maximum(best_l[props.left[chosen]], best_r[props.right[chosen]])
    return Decision(
        chosen=chosen,
        group=group,
        group_score=score,
        linked_to=linked,
        competitor=comp,
        eliminated_left=np.flatnonzero(elim_l),
        eliminated_right=np.flatnonzero(elim_r),
        support=support,
    )


def _assign(
    nl: int,
    nr: int,
    props: Proposals,
    support: NDArray[np.float64],
    excluded: NDArray[np.bool_],
    cfg: EdgeStereoConfig,
) -> NDArray[np.intp]:
    """Proposals (sorted ids) of the maximum-support one-to-one assignment."""
    valid = (support >= cfg.min_score) & ~excluded
    if not np.any(valid):
        return np.zeros(0, dtype=np.intp)
    weight = np.zeros((nl, nr))
    weight[props.left[valid], props.right[valid]] = support[valid]
    rows, cols = linear_sum_assignment(weight, maximize=True)
    ids = props.index[rows, cols]
    ids = ids[ids >= 0]
    return np.sort(ids[valid[ids]])


def _order_check(
    props: Proposals,
    support: NDArray[np.float64],
    chosen: NDArray[np.intp],
    cfg: EdgeStereoConfig,
) -> NDArray[np.intp]:
    """Drop matches out of order with a better-supported match unless strong enough."""
    if chosen.shape[0] < 2 or cfg.order_factor >= 1.0:
        return chosen
    li, rj, s = props.left[chosen], props.right[chosen], support[chosen]
    crossed = (li[:, None] - li[None, :]) * (rj[:, None] - rj[None, :]) < 0
    weaker = crossed & (s[:, None] < s[None, :])
    drop = np.any(weaker, axis=1) & (s * cfg.order_factor < cfg.min_score)
    return chosen[~drop]


def _links_and_marginals(
    nl: int, nr: int, props: Proposals, links: Links, chosen: NDArray[np.intp]
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.bool_], NDArray[np.bool_]]:
    """Link chosen matches to chosen left neighbours; eliminate the edges skipped.

    Returns the remaining choices, the chosen match each is linked to on
    the left (-1 = none) and the eliminated reference and right edges.
    """
    elim_l = np.zeros(nl, dtype=bool)
    elim_r = np.zeros(nr, dtype=bool)
    linked = _best_chosen_pred(props, links, chosen)
    has = linked >= 0
    if np.any(has):
        for a, b in zip(props.left[linked[has]], props.left[chosen[has]], strict=True):
            elim_l[a + 1 : b] = True
        for a, b in zip(props.right[linked[has]], props.right[chosen[has]], strict=True):
            elim_r[a + 1 : b] = True
        gone = elim_l[props.left[chosen]] | elim_r[props.right[chosen]]
        if np.any(gone):
            chosen = chosen[~gone]
            linked = _best_chosen_pred(props, links, chosen)
    return chosen, linked, elim_l, elim_r


def _best_chosen_pred(props: Proposals, links: Links, chosen: NDArray[np.intp]) -> NDArray[np.intp]:
    """For each chosen proposal, the chosen left neighbour with the best link gain."""
    if chosen.shape[0] == 0:
        return np.zeros(0, dtype=np.intp)
    is_chosen = np.zeros(len(props), dtype=bool)
    is_chosen[chosen] = True
    pred = links.pred[chosen]
    ok = pred >= 0
    ok[ok] = is_chosen[pred[ok]]
    gain = np.where(ok, links.gain[chosen], -np.inf)
    best = np.argmax(gain, axis=1)
    row = np.arange(chosen.shape[0])
    return np.where(ok[row, best], pred[row, best], -1).astype(np.intp)


def _false_occlusions(
    props: Proposals, chosen: NDArray[np.intp], cfg: EdgeStereoConfig
) -> NDArray[np.intp]:
    """Chosen one-sided matches whose background side holds a nearer match."""
    if chosen.shape[0] < 2:
        return np.zeros(0, dtype=np.intp)
    order = chosen[np.argsort(props.left[chosen], kind="stable")]
    d = props.disparity[order]
    side = props.side[order]
    tol = cfg.occlusion_tolerance
    bad = np.zeros(order.shape[0], dtype=bool)
    # Near surface on the left (side -1): the next match to the right must be farther.
    bad[:-1] |= (side[:-1] < 0) & (d[1:] > d[:-1] + tol)
    # Near surface on the right (side +1): the previous match to the left must be farther.
    bad[1:] |= (side[1:] > 0) & (d[:-1] > d[1:] + tol)
    return order[bad]


def _occlusion_feasible(
    props: Proposals, chosen: NDArray[np.intp], cfg: EdgeStereoConfig
) -> NDArray[np.bool_]:
    """Proposals (M,) whose occlusion claim the chosen matches do not contradict.

    The neighbour on a one-sided proposal's background side is the nearest
    chosen match in that direction (in reference order) that does not share
    the proposal's right edge.
    """
    m = len(props)
    ok = np.ones(m, dtype=bool)
    if chosen.shape[0] == 0 or m == 0:
        return ok
    order = chosen[np.argsort(props.left[chosen], kind="stable")]
    cl, cr, cd = props.left[order], props.right[order], props.disparity[order]
    n = order.shape[0]
    tol = cfg.occlusion_tolerance
    for side in (-1, 1):
        sel = np.flatnonzero(props.side == side)
        if sel.shape[0] == 0:
            continue
        li, rj, d = props.left[sel], props.right[sel], props.disparity[sel]
        if side < 0:  # background on the right: next chosen to the right
            k = np.searchsorted(cl, li, side="right")
            k = np.where((k < n) & (cr[np.minimum(k, n - 1)] == rj), k + 1, k)
            has = k < n
        else:  # background on the left: previous chosen to the left
            k = np.searchsorted(cl, li, side="left") - 1
            k = np.where((k >= 0) & (cr[np.maximum(k, 0)] == rj), k - 1, k)
            has = k >= 0
        kk = np.clip(k, 0, n - 1)
        ok[sel] = ~(has & (cd[kk] > d + tol))
    return ok


def _groups_of(
    props: Proposals, links: Links, chosen: NDArray[np.intp], linked: NDArray[np.intp]
) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
    """Group number and summed quality (qualities plus link gains) of each choice."""
    n = chosen.shape[0]
    pos = {c: k for k, c in enumerate(chosen.tolist())}
    groups = [-1] * n
    n_groups = 0
    # ``chosen`` is sorted by proposal id, hence by reference edge: parents come first.
    for k, p in enumerate(linked.tolist()):
        if p >= 0:
            groups[k] = groups[pos[p]]
        else:
            groups[k] = n_groups
            n_groups += 1
    group = np.asarray(groups, dtype=np.intp).reshape(n)
    # The gain of the link to the parent (its first slot in the link table).
    has = linked >= 0
    pred = links.pred[chosen]
    slot = np.argmax(pred == linked[:, None], axis=1)
    gain_in = np.where(has, links.gain[chosen, slot], 0.0) if n else np.zeros(0)
    per_node = props.quality[chosen] + gain_in
    totals = np.zeros(n_groups)
    np.add.at(totals, group, per_node)
    return group, totals[group]


# --------------------------------------------------------------------------- stage 5


def build_matches(
    left: EdgeList,
    right: EdgeList,
    props: Proposals,
    dec: Decision,
    head: TrinocularHead,
    cfg: EdgeStereoConfig,
    t: float,
) -> EdgeMatches:
    """Geometry, confidence, alternatives and ribbons of the accepted matches."""
    sim = props.similarity[dec.chosen]
    margin = np.maximum(dec.group_score - dec.competitor, 0.0)
    conf = sim * (1.0 - np.exp(-margin / cfg.confidence_scale))
    keep = conf >= cfg.min_confidence
    li = props.left[dec.chosen][keep]
    ri = props.right[dec.chosen][keep]
    u_ref = left.positions[li]
    order = np.argsort(u_ref, kind="stable")
    sel = np.flatnonzero(keep)[order]
    li, ri, u_ref = li[order], ri[order], u_ref[order]
    chosen = dec.chosen[sel]
    u_right = right.positions[ri]
    disp = u_ref - u_right
    dsig = np.hypot(left.sigma[li], right.sigma[ri])
    k = head.intrinsics
    depth = head.depth_from_disparity(disp)
    fb = k.fx * head.baseline_right
    depth_sigma = depth * depth / fb * dsig
    row = head.reference.horizon_row()
    pts_cam = head.triangulate(u_ref, np.full(u_ref.shape, row), disp)
    points = head.reference.to_robot(pts_cam) if len(u_ref) else np.zeros((0, 3))

    # Ribbons between neighbouring matches.
    n = len(u_ref)
    if n > 1:
        a0, a1 = u_ref[:-1], u_ref[1:]
        b0, b1 = u_right[:-1], u_right[1:]
        ta0, ta1 = _trim(a0, a1, cfg.edge_margin)
        tb0, tb1 = _trim(np.minimum(b0, b1), np.maximum(b0, b1), cfg.edge_margin)
        xa = interval_bins(left.line, ta0, ta1, cfg.bins)
        xb = interval_bins(right.line, tb0, tb1, cfg.bins)
        rib_sim = compare_intervals(xa, xb, a1 - a0, np.abs(b1 - b0), cfg)
        rib_sim = np.where(b1 > b0, rib_sim, 0.0)
        rib_ref, rib_right, rib_std = xa.mean(axis=1), xb.mean(axis=1), xa.std(axis=1)
    else:
        rib_sim = rib_ref = rib_right = rib_std = np.zeros(0)
    linked_to = dec.linked_to[sel]
    rib_linked = linked_to[1:] == chosen[:-1] if n > 1 else np.zeros(0, dtype=bool)

    # Alternatives: competitors sharing an edge whose support is close to the group's.
    pos = np.full(len(props), -1, dtype=np.intp)
    pos[chosen] = np.arange(n)
    alt_m, alt_p = _alternatives(props, dec, sel, pos, cfg)
    return EdgeMatches(
        t=float(t),
        left_index=li,
        right_index=ri,
        u_ref=u_ref,
        u_right=u_right,
        disparity=disp,
        disparity_sigma=dsig,
        depth=depth,
        depth_sigma=depth_sigma,
        points=points,
        sign=left.sign[li],
        grey_ref=np.stack([left.left_grey[li], left.right_grey[li]], axis=-1),
        grey_right=np.stack([right.left_grey[ri], right.right_grey[ri]], axis=-1),
        similarity=sim[sel],
        occluding=props.side[chosen],
        confidence=conf[sel],
        group=dec.group[sel],
        group_score=dec.group_score[sel],
        ribbon_similarity=rib_sim,
        ribbon_grey_ref=rib_ref,
        ribbon_grey_right=rib_right,
        ribbon_std_ref=rib_std,
        ribbon_linked=np.asarray(rib_linked, dtype=bool),
        alt_match=alt_m,
        alt_left_index=props.left[alt_p],
        alt_right_index=props.right[alt_p],
        alt_disparity=props.disparity[alt_p],
        alt_support=dec.support[alt_p],
        left_edges=left,
        right_edges=right,
        eliminated_left=dec.eliminated_left,
        eliminated_right=dec.eliminated_right,
    )


def _alternatives(
    props: Proposals,
    dec: Decision,
    sel: NDArray[np.intp],
    pos: NDArray[np.intp],
    cfg: EdgeStereoConfig,
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """(match index, proposal id) of competitors with support >= ambiguity_ratio * group."""
    if sel.shape[0] == 0 or len(props) == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    chosen = dec.chosen[sel]
    bar = cfg.ambiguity_ratio * dec.group_score[sel]
    # (match, proposal) pairs that share the reference or the right edge.
    share = (props.left[None, :] == props.left[chosen][:, None]) | (
        props.right[None, :] == props.right[chosen][:, None]
    )
    share &= pos[None, :] < 0
    share &= dec.support[None, :] >= bar[:, None]
    mi, pi = np.nonzero(share)
    return mi.astype(np.intp), pi.astype(np.intp)


# --------------------------------------------------------------------------- pipeline


def match_edges(
    left: EdgeList,
    right: EdgeList,
    cfg: EdgeStereoConfig,
    head: TrinocularHead,
    t: float = 0.0,
) -> EdgeMatches:
    """Match the reference camera's edges with the right camera's (all stages)."""
    props = propose_matches(left, right, cfg)
    links = link_matches(left, right, props, cfg)
    groups = group_support(props, links)
    dec = decide_matches(left, right, props, links, groups, cfg)
    return build_matches(left, right, props, dec, head, cfg, t)


def match_frame(
    ref: NDArray[np.uint8],
    right: NDArray[np.uint8],
    edge_cfg: EdgeConfig,
    cfg: EdgeStereoConfig,
    head: TrinocularHead,
    t: float = 0.0,
) -> EdgeMatches:
    """Detect edges along the horizon of both images and match them."""
    where = "match_frame"
    check_grey_image(ref, where)
    check_grey_image(right, where)
    if ref.shape != head.intrinsics.shape or right.shape != head.intrinsics.shape:
        raise ValueError(
            f"{where}: images must be {head.intrinsics.shape} like the stereo head, "
            f"got ref {ref.shape} and right {right.shape}"
        )
    left_edges = detect_image_edges(ref, head.reference.horizon_row(), edge_cfg)
    right_edges = detect_image_edges(right, head.right.horizon_row(), edge_cfg)
    return match_edges(left_edges, right_edges, cfg, head, t)


class EdgeStereo:
    """The edge pipeline's perception stage: horizon edges of both images, matched.

    Takes the perception section of the config and reads only its
    ``edges`` and ``edge_stereo`` parts. The stage keeps no state between
    frames; :meth:`reset` exists for the runtime's uniform stage interface.
    """

    def __init__(self, cfg: PerceptionConfig, head: TrinocularHead) -> None:
        self.edge_cfg: EdgeConfig = cfg.edges
        self.cfg: EdgeStereoConfig = cfg.edge_stereo
        self.head = head
        if self.cfg.min_disparity >= self.cfg.max_disparity:
            raise ValueError(
                "EdgeStereo: edge_stereo.min_disparity must be below max_disparity, got "
                f"{self.cfg.min_disparity} >= {self.cfg.max_disparity}"
            )

    def update(self, frames: SensorFrames, t: float) -> EdgeMatches:
        """Edge matches of the stereo pair in ``frames`` (stamped with ``frames.t``)."""
        check_stage_input("EdgeStereo.update", "frames", frames, SensorFrames)
        check_stage_time("EdgeStereo.update", t)
        check_grey_image(frames.ref, "EdgeStereo.update: frames.ref")
        check_grey_image(frames.right, "EdgeStereo.update: frames.right")
        return match_frame(frames.ref, frames.right, self.edge_cfg, self.cfg, self.head, frames.t)

    def reset(self) -> None:
        """Nothing to clear: each stereo pair is matched on its own."""
