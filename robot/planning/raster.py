"""Raster helpers for planning on free-space grids: clearance, pooling,
shortest paths (Dijkstra over an 8-connected grid) and swept-footprint checks.

Grids follow :class:`robot.core.gridmap.GridMap`: ``a[i, j]`` is the cell
whose lower-left corner is at ``origin + (j, i) * resolution`` (row i along
+y). Distances are metres unless a name says cells.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import cv2
import numpy as np
import scipy.sparse as sparse
from numpy.typing import NDArray
from scipy.sparse.csgraph import dijkstra

_NEIGHBOURS = ((0, 1, 1.0), (1, 0, 1.0), (1, 1, math.sqrt(2.0)), (1, -1, math.sqrt(2.0)))
"""Half of the 8-neighbourhood (the graph is undirected): (di, dj, length in cells)."""


def clearance(free: NDArray[np.bool_], resolution: float) -> NDArray[np.float32]:
    """Distance from each free cell's centre to the nearest non-free cell's
    edge (H, W), m; 0 outside the free cells. The grid border counts as
    non-free."""
    if free.size == 0:
        return np.zeros(free.shape, np.float32)
    padded = np.pad(free.astype(np.uint8), 1, constant_values=0)
    dt = cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    # The exact transform's squared distances are whole cells; its float32
    # square root differs in the last bit with OpenCV's thread count, which
    # would make the same seed give another run on another machine.
    dt = np.sqrt(np.rint(dt.astype(np.float64) ** 2)).astype(np.float32)
    out = (dt - 0.5) * resolution
    out[~free] = 0.0
    return np.maximum(out, 0.0).astype(np.float32)


def pool(a: NDArray[np.generic], k: int, how: str) -> NDArray[np.generic]:
    """Block ``how`` ('max' or 'min') over k x k blocks; the grid is padded at
    its far edges with the neutral value so every cell falls in a block."""
    if k == 1:
        return a.copy()
    h, w = a.shape
    hp, wp = -(-h // k) * k, -(-w // k) * k
    neutral = -np.inf if how == "max" else np.inf
    fill: float | bool = (how == "min") if a.dtype == np.bool_ else neutral
    padded = np.full((hp, wp), fill, dtype=a.dtype)
    padded[:h, :w] = a
    blocks = padded.reshape(hp // k, k, wp // k, k)
    return blocks.max(axis=(1, 3)) if how == "max" else blocks.min(axis=(1, 3))


def pool_argmax(a: NDArray[np.floating], k: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Row and column (full resolution) of each k x k block's largest value
    (both (H/k, W/k), blocks padded like :func:`pool`)."""
    h, w = a.shape
    hp, wp = -(-h // k) * k, -(-w // k) * k
    padded = np.full((hp, wp), -np.inf)
    padded[:h, :w] = a
    blocks = (
        padded.reshape(hp // k, k, wp // k, k)
        .transpose(0, 2, 1, 3)
        .reshape(hp // k, wp // k, k * k)
    )
    best = np.argmax(blocks, axis=2)
    bi, bj = np.divmod(best, k)
    rows = np.arange(hp // k)[:, None] * k + bi
    cols = np.arange(wp // k)[None, :] * k + bj
    return rows.astype(np.int64), cols.astype(np.int64)


def geodesic(
    passable: NDArray[np.bool_],
    cell_cost: NDArray[np.float64],
    start: tuple[int, int],
    resolution: float,
    limit: float = math.inf,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Shortest-path cost from ``start`` (row, col) over the passable cells.

    8-connected; moving between two cells costs their distance times the
    mean of their ``cell_cost`` (>= 1: 1 is plain distance). Returns the cost
    (H, W), m-equivalent, inf where unreachable, and the predecessor of each
    cell as a flat index (-1 none).
    """
    h, w = passable.shape
    ids = np.full((h, w), -1, dtype=np.int64)
    n = int(np.count_nonzero(passable))
    dist = np.full((h, w), np.inf)
    pred = np.full((h, w), -1, dtype=np.int64)
    si, sj = start
    if n == 0 or not (0 <= si < h and 0 <= sj < w) or not passable[si, sj]:
        return dist, pred
    ii, jj = np.nonzero(passable)
    ids[ii, jj] = np.arange(n)
    rows, cols, weights = [], [], []
    for di, dj, length in _NEIGHBOURS:
        ti, tj = ii + di, jj + dj
        ok = (ti >= 0) & (ti < h) & (tj >= 0) & (tj < w)
        ok[ok] = passable[ti[ok], tj[ok]]
        a, b = ids[ii[ok], jj[ok]], ids[ti[ok], tj[ok]]
        c = 0.5 * (cell_cost[ii[ok], jj[ok]] + cell_cost[ti[ok], tj[ok]]) * length * resolution
        rows.append(a)
        cols.append(b)
        weights.append(c)
    graph = sparse.csr_matrix(
        (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    )
    d, p = dijkstra(
        graph, directed=False, indices=int(ids[si, sj]), return_predecessors=True, limit=limit
    )
    dist[ii, jj] = d
    flat = ii * w + jj
    pred_ok = p >= 0
    pf = np.full(n, -1, dtype=np.int64)
    pf[pred_ok] = flat[p[pred_ok]]
    pred[ii, jj] = pf
    return dist, pred


def trace(pred: NDArray[np.int64], target: tuple[int, int]) -> NDArray[np.int64]:
    """Cells (K, 2) (row, col) from the start to ``target`` along ``pred``."""
    h, w = pred.shape
    out = []
    cur = target[0] * w + target[1]
    seen = 0
    while cur >= 0 and seen <= h * w:
        out.append((cur // w, cur % w))
        cur = int(pred[cur // w, cur % w])
        seen += 1
    return np.array(out[::-1], dtype=np.int64).reshape(-1, 2)


def sample_segment(
    a: NDArray[np.float64], b: NDArray[np.float64], step: float
) -> NDArray[np.float64]:
    """Points (K, 2) from ``a`` to ``b`` (both included) at most ``step`` apart."""
    length = float(np.linalg.norm(b - a))
    k = max(1, int(math.ceil(length / max(step, 1e-9))))
    f = np.linspace(0.0, 1.0, k + 1)[:, None]
    return a[None, :] * (1.0 - f) + b[None, :] * f


def values_at(
    grid: NDArray[np.floating],
    origin: tuple[float, float],
    resolution: float,
    pts: NDArray[np.float64],
    outside: float = 0.0,
) -> NDArray[np.float64]:
    """Grid values at points (K, 2) (the cell each point falls in)."""
    h, w = grid.shape
    j = np.floor((pts[:, 0] - origin[0]) / resolution).astype(np.int64)
    i = np.floor((pts[:, 1] - origin[1]) / resolution).astype(np.int64)
    ok = (i >= 0) & (i < h) & (j >= 0) & (j < w)
    out = np.full(pts.shape[0], outside, dtype=np.float64)
    out[ok] = grid[i[ok], j[ok]]
    return out


def swept_clear(
    clear: NDArray[np.floating],
    origin: tuple[float, float],
    resolution: float,
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    required: Callable[[NDArray[np.float64]], NDArray[np.float64]],
) -> bool:
    """Whether a disc moved straight from ``a`` to ``b`` stays in free space.

    ``clear`` is the clearance grid (m); ``required(s)`` gives the clearance
    needed at distances ``s`` (m) from ``a`` (the robot's radius plus its
    margin). Samples every half cell.
    """
    pts = sample_segment(a, b, 0.5 * resolution)
    s = np.linalg.norm(pts - a[None, :], axis=1)
    have = values_at(clear, origin, resolution, pts)
    return bool(np.all(have >= required(s) - 1e-9))
