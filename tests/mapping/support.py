"""Constructed edge matches for the wall-model and free-space tests."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from robot.core.camera import TrinocularHead
from robot.perception.edge_stereo import EdgeMatches
from robot.perception.edges import EdgeList


def make_matches(
    head: TrinocularHead,
    points: ArrayLike,
    *,
    grey: ArrayLike | None = None,
    ribbon_similarity: ArrayLike | float = 0.9,
    depth_sigma: float = 0.01,
    occluding: ArrayLike | None = None,
    t: float = 0.0,
) -> EdgeMatches:
    """EdgeMatches seen by ``head`` at robot-frame points (N, 2) at horizon height.

    The matches are sorted left to right in the image (as the matcher
    delivers them). ``grey`` (N, 2) gives the grey level left and right of
    each edge in that order (default: alternating steps); the edge sign
    follows from it. ``ribbon_similarity`` is a scalar or (N-1,) in image order.
    """
    cam = head.reference
    k = head.intrinsics
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    xyz = np.column_stack([p, np.full(p.shape[0], cam.mount.z)])
    opt = cam.from_robot(xyz)
    uv, front = k.project(opt)
    inside = front & (uv[:, 0] >= 0) & (uv[:, 0] <= k.width - 1)
    assert np.all(inside), f"points outside the field of view: {p[~inside]}"
    order = np.argsort(uv[:, 0], kind="stable")
    p, opt, uv = p[order], opt[order], uv[order]
    n = p.shape[0]
    depth = opt[:, 2]
    disp = head.disparity_from_depth(depth)
    if grey is None:
        g = np.zeros((n, 2))
        g[:, 0] = np.where(np.arange(n) % 2 == 0, 80.0, 180.0)
        g[:, 1] = np.where(np.arange(n) % 2 == 0, 180.0, 80.0)
    else:
        g = np.asarray(grey, dtype=np.float64).reshape(n, 2)[order]
    sign = np.where(g[:, 1] > g[:, 0], 1, -1).astype(np.int8)
    rib = np.broadcast_to(np.asarray(ribbon_similarity, dtype=np.float64), (max(0, n - 1),)).copy()
    occ = np.zeros(n, np.int8) if occluding is None else np.asarray(occluding, np.int8)[order]
    edges = EdgeList(
        positions=uv[:, 0].copy(),
        sign=sign,
        quality=np.full(n, 50.0),
        left_grey=g[:, 0].copy(),
        right_grey=g[:, 1].copy(),
        sigma=np.full(n, 0.05),
        fit=np.ones(n),
        line=np.full(k.width, 128.0),
        row=cam.horizon_row(),
    )
    fb = k.fx * head.baseline_right
    empty_i = np.zeros(0, np.intp)
    return EdgeMatches(
        t=t,
        left_index=np.arange(n, dtype=np.intp),
        right_index=np.arange(n, dtype=np.intp),
        u_ref=uv[:, 0].copy(),
        u_right=uv[:, 0] - disp,
        disparity=disp,
        disparity_sigma=depth_sigma * disp**2 / fb,
        depth=depth,
        depth_sigma=np.full(n, depth_sigma),
        points=cam.to_robot(opt),
        sign=sign,
        grey_ref=g.copy(),
        grey_right=g.copy(),
        similarity=np.ones(n),
        occluding=occ,
        confidence=np.ones(n),
        group=np.zeros(n, np.intp),
        group_score=np.full(n, 10.0),
        ribbon_similarity=rib,
        ribbon_grey_ref=np.full(max(0, n - 1), 128.0),
        ribbon_grey_right=np.full(max(0, n - 1), 128.0),
        ribbon_std_ref=np.full(max(0, n - 1), 10.0),
        ribbon_linked=np.ones(max(0, n - 1), dtype=bool),
        alt_match=empty_i,
        alt_left_index=empty_i,
        alt_right_index=empty_i,
        alt_disparity=np.zeros(0),
        alt_support=np.zeros(0),
        left_edges=edges,
        right_edges=edges,
        eliminated_left=empty_i,
        eliminated_right=empty_i,
    )


def image_order(head: TrinocularHead, points: ArrayLike) -> np.ndarray:
    """Indices that sort robot-frame points (N, 2) left to right in the reference image."""
    cam = head.reference
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    xyz = np.column_stack([p, np.full(p.shape[0], cam.mount.z)])
    uv, _ = head.intrinsics.project(cam.from_robot(xyz))
    return np.argsort(uv[:, 0], kind="stable")


def wall_points(y: float, x0: float, x1: float, step: float) -> np.ndarray:
    """Points (N, 2) along the line y = const from x0 to x1."""
    xs = np.arange(x0, x1 + 1e-9, step)
    return np.column_stack([xs, np.full(xs.shape, y)])
