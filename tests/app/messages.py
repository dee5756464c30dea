"""Stage output messages built by hand for the layer tests.

Only the fields a test cares about are given; every other field of the
frozen dataclass gets an empty value of its documented type, so the
builders keep working when a stage gains a field the page does not draw.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from robot.core.geometry import SE2
from robot.core.messages import VelocityCommand
from robot.mapping.free_space import FREE, LOW, OBSTACLE, SEEN, FreeSpace
from robot.mapping.occupancy import OccupancyGrid
from robot.mapping.walls import KINDS, WallModel
from robot.perception.dense_stereo import DisparityImage
from robot.perception.edge_stereo import EdgeMatches
from robot.perception.edges import EdgeList
from robot.perception.radial_map import RadialMap
from robot.planning.explore import ExploreStep

_DTYPES = {
    "np.bool_": np.bool_,
    "np.int8": np.int8,
    "np.int32": np.int32,
    "np.int64": np.int64,
    "np.intp": np.intp,
    "np.uint8": np.uint8,
    "np.float32": np.float32,
}


def _blank(annotation: str) -> Any:
    """An empty value of the type named by a field annotation."""
    a = str(annotation).replace(" ", "")
    if "|None" in a or a.startswith("None|") or a.startswith("Optional"):
        return None
    if a.startswith("NDArray"):
        dtype = next((d for name, d in _DTYPES.items() if name in a), np.float64)
        return np.zeros(0, dtype=dtype)
    if a == "EdgeList":
        return edge_list(np.zeros(0))
    if a == "SE2":
        return SE2()
    if a == "VelocityCommand":
        return VelocityCommand()
    if a.startswith("tuple[float,float]"):
        return (0.0, 0.0)
    return {"float": 0.0, "int": 0, "bool": False, "str": ""}.get(a)


def build(cls: type, **given: Any) -> Any:
    """``cls`` with the ``given`` fields and blanks for the rest."""
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if f.name in given:
            kwargs[f.name] = given.pop(f.name)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            kwargs[f.name] = _blank(f.type)
    if given:
        raise TypeError(f"{cls.__name__} has no fields {sorted(given)}")
    return cls(**kwargs)


def edge_list(positions: Any, row: float = 60.0) -> EdgeList:
    p = np.asarray(positions, dtype=np.float64)
    return build(
        EdgeList,
        positions=p,
        sign=np.ones(len(p), dtype=np.int8),
        line=np.zeros(320),
        row=row,
    )


def edge_matches(
    n: int, t: float = 1.0, *, width: int = 320, eliminated: int = 0, row: float = 60.0
) -> EdgeMatches:
    """``n`` matches spread over the image, 2 m ahead, plus ``eliminated``
    marginal edges in each image."""
    u_ref = np.linspace(20.0, width - 20.0, n) if n else np.zeros(0)
    u_right = u_ref - 8.0
    extra = np.linspace(5.0, width - 5.0, eliminated) if eliminated else np.zeros(0)
    left = np.sort(np.concatenate([u_ref, extra]))
    right = np.sort(np.concatenate([u_right, extra]))
    y = np.linspace(1.0, -1.0, n) if n else np.zeros(0)
    points = np.column_stack([np.full(n, 2.0), y, np.full(n, 1.15)])
    return build(
        EdgeMatches,
        t=t,
        left_index=np.searchsorted(left, u_ref),
        right_index=np.searchsorted(right, u_right),
        u_ref=u_ref,
        u_right=u_right,
        disparity=u_ref - u_right,
        points=points,
        left_edges=edge_list(left, row),
        right_edges=edge_list(right, row),
        eliminated_left=np.searchsorted(left, extra).astype(np.intp),
        eliminated_right=np.searchsorted(right, extra).astype(np.intp),
    )


def wall_model(kinds: list[str], t: float = 1.0, spines: int = 2) -> WallModel:
    """One 1 m segment per entry of ``kinds`` along y = k, and ``spines``
    spines along x (offsets 0, 1, ...) seen from 0 to 3 m."""
    k = len(kinds)
    start = np.column_stack([np.zeros(k), np.arange(k, dtype=float)])
    end = start + np.array([1.0, 0.0])
    return build(
        WallModel,
        t=t,
        pose=SE2(),
        correction=SE2(),
        main_direction=0.0,
        spine_direction=np.zeros(spines),
        spine_offset=np.arange(spines, dtype=float),
        spine_sigma=np.full(spines, 0.01),
        spine_extent=np.tile([0.0, 3.0], (spines, 1)),
        spine_support=np.ones(spines),
        spine_side=np.ones(spines, dtype=np.int8),
        segment_start=start,
        segment_end=end,
        segment_kind=np.array([KINDS.index(name) for name in kinds], dtype=np.int8),
        segment_spine=np.zeros(k, dtype=np.intp),
        segment_observations=np.ones(k, dtype=np.int32),
        view_walls=np.zeros((0, 2, 2)),
    )


def free_space(
    free_box: tuple[int, int, int, int] | None,
    *,
    t: float = 1.0,
    shape: tuple[int, int] = (80, 100),
    origin: tuple[float, float] = (-2.0, -1.0),
    resolution: float = 0.05,
    polygon: Any = None,
    obstacle_cell: tuple[int, int] | None = None,
    low_cell: tuple[int, int] | None = None,
) -> FreeSpace:
    """Free space whose cells [r0:r1, c0:c1) of ``free_box`` are free and seen."""
    cells = np.zeros(shape, dtype=np.uint8)
    if free_box is not None:
        r0, c0, r1, c1 = free_box
        cells[r0:r1, c0:c1] = FREE | SEEN
    if obstacle_cell is not None:
        cells[obstacle_cell] = OBSTACLE
    if low_cell is not None:
        cells[low_cell] = LOW
    if polygon is None:
        polygon = np.array([[0.0, 0.0], [2.0, -1.0], [2.0, 1.0]])
    return build(
        FreeSpace,
        t=t,
        polygon=np.asarray(polygon, dtype=np.float64),
        cells=cells,
        origin=origin,
        resolution=resolution,
        pose=SE2(),
        erosion=0.0,
    )


def occupancy_grid(
    *,
    t: float = 1.0,
    shape: tuple[int, int] = (60, 80),
    origin: tuple[float, float] = (-1.0, -2.0),
    resolution: float = 0.05,
    free: tuple[int, int, int, int] | None = (10, 10, 30, 50),
    occupied: list[tuple[int, int]] = (),  # type: ignore[assignment]
) -> OccupancyGrid:
    """Unknown everywhere but the ``free`` box and the ``occupied`` cells."""
    lo = np.zeros(shape, dtype=np.float32)
    if free is not None:
        r0, c0, r1, c1 = free
        lo[r0:r1, c0:c1] = -2.0
    for cell in occupied:
        lo[cell] = 2.5
    return OccupancyGrid(
        t=t,
        log_odds=lo,
        resolution=resolution,
        origin=origin,
        occupied_logodds=math.log(0.65 / 0.35),
        free_logodds=math.log(0.196 / 0.804),
    )


def disparity_image(t: float = 1.0, shape: tuple[int, int] = (240, 320)) -> DisparityImage:
    """A ramp of disparities, invalid in the left quarter."""
    h, w = shape
    d = np.tile(np.linspace(1.0, 40.0, w, dtype=np.float32), (h, 1))
    valid = np.ones(shape, dtype=bool)
    valid[:, : w // 4] = False
    d[~valid] = np.nan
    return build(
        DisparityImage,
        t=t,
        disparity=d,
        valid=valid,
        confidence=np.ones(shape, dtype=np.float32),
        code=np.zeros(shape, dtype=np.uint8),
        trinocular=True,
    )


def radial_map(n: int, t: float = 1.0) -> RadialMap:
    """``n`` obstacle points on an arc 1.5 m ahead, at 0.3 m height."""
    a = np.linspace(-0.5, 0.5, n) if n else np.zeros(0)
    pts = np.column_stack([1.5 * np.cos(a), 1.5 * np.sin(a)])
    return build(
        RadialMap,
        t=t,
        origin=np.zeros(2),
        bearing=np.zeros(320),
        range=np.full(320, np.inf),
        free_range=np.zeros(320),
        points=pts,
        point_columns=np.arange(n, dtype=np.intp),
        heights=np.full(n, 0.3),
        max_range=8.0,
    )


def explore_step(
    path_points: int = 5, frontiers: int = 3, goal: tuple[float, float] | None = (2.0, 1.0)
) -> ExploreStep:
    """A step moving along a straight path to ``goal``."""
    g = None if goal is None else np.asarray(goal, dtype=np.float64)
    path = np.linspace([0.0, 0.0], g if g is not None else [1.0, 0.0], path_points)
    return build(
        ExploreStep,
        command=VelocityCommand(0.2, 0.0),
        mode="move",
        status="moving to a frontier",
        done=False,
        goal=g,
        waypoint=None if g is None else path[len(path) // 2].copy(),
        path=path,
        frontiers=np.column_stack([np.arange(frontiers, dtype=float), np.full(frontiers, 3.0)]),
    )
