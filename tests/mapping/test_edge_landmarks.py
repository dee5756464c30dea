"""Edge landmarks: covariances, association, the store, and the pose they correct."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robot.core.camera import TrinocularHead
from robot.core.config import Config, EdgeLandmarkConfig, WallModelConfig
from robot.core.geometry import SE2
from robot.mapping.edge_landmarks import (
    EdgeLandmarks,
    EdgeObservations,
    associate,
    point_covariance,
)
from robot.mapping.walls import WallMapper
from tests.mapping.support import image_order, make_matches


@pytest.fixture(scope="module")
def wcfg(config: Config) -> WallModelConfig:
    """The wall model with the landmarks on (config.yaml ships them off)."""
    walls = config.mapping.walls
    return dataclasses.replace(walls, landmarks=dataclasses.replace(walls.landmarks, enabled=True))


@pytest.fixture(scope="module")
def lcfg(wcfg: WallModelConfig) -> EdgeLandmarkConfig:
    return wcfg.landmarks


def observations(points, sigma=0.01, pose_sigma=0.0, sign=None, grey=None) -> EdgeObservations:
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    k = p.shape[0]
    ray = p / np.maximum(np.linalg.norm(p, axis=1), 1e-9)[:, None]
    return EdgeObservations(
        index=np.arange(k),
        points=p,
        cov=point_covariance(ray, np.full(k, sigma), np.full(k, sigma)),
        pose_cov=np.tile(np.eye(2) * pose_sigma**2, (k, 1, 1)),
        sign=np.ones(k, np.int8) if sign is None else np.asarray(sign, np.int8),
        grey=np.tile([80.0, 180.0], (k, 1)) if grey is None else np.asarray(grey, float),
    )


@settings(max_examples=50, deadline=None)
@given(
    st.floats(-math.pi, math.pi),
    st.floats(0.001, 0.5),
    st.floats(0.001, 0.5),
)
def test_point_covariance_has_the_range_along_the_ray_and_the_bearing_across(
    angle: float, s_r: float, s_b: float
) -> None:
    ray = np.array([[math.cos(angle), math.sin(angle)]])
    c = point_covariance(ray, np.array([s_r]), np.array([s_b]))
    assert c.shape == (1, 2, 2)
    np.testing.assert_allclose(c[0], c[0].T)
    n = np.array([-ray[0, 1], ray[0, 0]])
    assert ray[0] @ c[0] @ ray[0] == pytest.approx(s_r**2, rel=1e-9)
    assert n @ c[0] @ n == pytest.approx(s_b**2, rel=1e-9)
    assert ray[0] @ c[0] @ n == pytest.approx(0.0, abs=1e-12)


def test_association_needs_sign_grey_and_the_gate_and_refuses_ambiguity() -> None:
    obs = observations([[2.0, 0.0], [2.0, 1.0], [2.0, 2.0], [3.0, 0.0]], sign=[1, 1, -1, 1])
    lm = np.array([[2.005, 0.0], [2.0, 1.003], [2.0, 2.0], [2.0, 0.5], [3.0, 0.01], [3.0, -0.01]])
    cov = np.tile(np.eye(2) * 1e-4, (lm.shape[0], 1, 1))
    sign = np.array([1, 1, 1, 1, 1, 1], np.int8)
    grey = np.tile([80.0, 180.0], (lm.shape[0], 1))
    grey[1] = [150.0, 180.0]  # 70 grey levels off
    rows, cols, claimed = associate(obs, lm, cov, sign, grey, gate=3.0, grey_tolerance=40.0)
    # 0 pairs with 0; 1 differs in grey; 2 differs in sign; 3 sees two
    # landmarks within the gate (4 and 5): ambiguous, no pair, but claimed.
    assert rows.tolist() == [0]
    assert cols.tolist() == [0]
    assert claimed.tolist() == [True, False, False, True]
    far = associate(obs, lm + [0.2, 0.0], cov, sign, grey, 3.0, 40.0)
    assert far[0].shape == (0,)


def test_store_fuses_confirms_prunes_and_keeps_its_floor(lcfg) -> None:
    cfg = dataclasses.replace(lcfg, min_observations=3, prune_after=1.0, max_landmarks=100)
    store = EdgeLandmarks(cfg)
    rng = np.random.default_rng(4)
    truth = np.array([[2.0, 0.5], [3.0, -0.5]])
    for k in range(5):
        store.observe(
            observations(truth + rng.normal(0.0, 0.005, (2, 2)), pose_sigma=0.02),
            k * 0.1,
            (0.0, 0.0),
        )
        assert len(store) == 2
        assert store.positions.shape == ((2, 2) if k >= 2 else (0, 2))
    np.testing.assert_allclose(store.positions, truth, atol=0.01)
    # Never known better than the pose that placed it (0.02 m per axis).
    cov = store.covariances(np.arange(2))
    assert np.all(np.linalg.eigvalsh(cov) >= 0.02**2)
    # A lone new edge is dropped once unseen for prune_after; confirmed ones stay.
    store.observe(observations([[5.0, 1.0]]), 1.0, (0.0, 0.0))
    assert len(store) == 3
    store.observe(observations(np.zeros((0, 2))), 2.5, (0.0, 0.0))
    assert len(store) == 2
    # Turning the store turns the landmarks and their covariances.
    before = store.covariances(np.arange(2))
    store.rotate(math.pi / 2, np.zeros(2))
    np.testing.assert_allclose(
        store.positions, truth @ np.array([[0.0, 1.0], [-1.0, 0.0]]), atol=0.01
    )
    r = np.array([[0.0, -1.0], [1.0, 0.0]])
    np.testing.assert_allclose(store.covariances(np.arange(2)), r @ before @ r.T, atol=1e-12)


def test_store_cap_keeps_the_most_observed(lcfg) -> None:
    cfg = dataclasses.replace(lcfg, min_observations=2, prune_after=100.0, max_landmarks=2)
    store = EdgeLandmarks(cfg)
    a = [[2.0, 0.0], [2.0, 1.0]]
    store.observe(observations(a), 0.0, (0.0, 0.0))
    store.observe(observations(a), 0.1, (0.0, 0.0))
    store.observe(observations([[4.0, 3.0]]), 0.2, (0.0, 0.0))
    assert len(store) == 2
    np.testing.assert_allclose(np.sort(store.positions, axis=0), np.sort(np.array(a), axis=0))


# A corridor whose walls run along x: spines fix y and the heading, but only
# the edges seen again fix x. World edges at fixed places, each with its own
# grey levels (an edge keeps its appearance whatever else is in view).
_XS = np.arange(2.0, 12.0, 0.37)
_EDGES = np.concatenate(
    [
        np.column_stack([_XS, np.zeros_like(_XS)]),
        np.column_stack([_XS + 0.17, np.full_like(_XS, 2.4)]),
    ]
)
_LEFT = 30.0 + 25.0 * (np.arange(_EDGES.shape[0]) % 8)
_GREY = np.column_stack(
    [_LEFT, np.where(np.arange(_EDGES.shape[0]) % 2 == 0, _LEFT + 50.0, _LEFT - 20.0)]
)


def corridor_view(head: TrinocularHead, pose: SE2, t: float):
    local = pose.apply_inverse(_EDGES)
    rng = np.linalg.norm(local, axis=1)
    bearing = np.abs(np.arctan2(local[:, 1], local[:, 0]))
    keep = (local[:, 0] > 0.5) & (rng < 6.0) & (bearing < math.radians(40.0))
    pts, grey = local[keep], _GREY[keep]
    order = image_order(head, pts)
    side = pts[order, 1] > 0.0
    sim = np.where(side[1:] == side[:-1], 0.9, 0.1)
    return make_matches(head, pts, grey=grey, ribbon_similarity=sim, depth_sigma=0.01, t=t)


def drive(head: TrinocularHead, cfg: WallModelConfig) -> tuple[SE2, SE2]:
    """Start views, 3 m along the corridor with odometry that counts only 90 %
    of the travel (a poor odometry, and the filter knows it: 10 cm after 1 m),
    and back to the start (backwards, still facing the way out) with exact
    odometry; (true pose, model pose) at the end."""
    mapper = WallMapper(dataclasses.replace(cfg, odom_noise=0.1), head)
    true = SE2(0.5, 1.2, 0.0)
    t = 0.0
    for _ in range(cfg.start_views + 2):
        out = mapper.update(corridor_view(head, true, t), true, t)
        t += 0.1
    odom = true
    for step, counted in ((0.05, 0.045), (-0.05, -0.05)):
        for _ in range(60):
            true = true @ SE2(step, 0.0, 0.0)
            odom = odom @ SE2(counted, 0.0, 0.0)
            out = mapper.update(corridor_view(head, true, t), odom, t)
            t += 0.1
    return true, out.pose


def test_edges_seen_again_correct_the_pose_on_the_way_back(head, wcfg) -> None:
    off = dataclasses.replace(wcfg, landmarks=dataclasses.replace(wcfg.landmarks, enabled=False))
    true, without = drive(head, off)
    assert abs(without.x - true.x) > 0.2  # the spines along the corridor cannot see it
    true, with_lm = drive(head, wcfg)
    assert abs(with_lm.x - true.x) < 0.03
    assert abs(with_lm.y - true.y) < 0.03
    # Deterministic: the same views give the same pose.
    assert drive(head, wcfg)[1] == with_lm


def test_young_landmarks_do_not_correct_the_pose(head, wcfg, lcfg) -> None:
    """Within min_travel of where an edge was first seen the odometry rules."""
    never = dataclasses.replace(lcfg, min_travel=100.0, min_turn=100.0)
    true, pose = drive(head, dataclasses.replace(wcfg, landmarks=never))
    off = dataclasses.replace(lcfg, enabled=False)
    assert pose == drive(head, dataclasses.replace(wcfg, landmarks=off))[1]
