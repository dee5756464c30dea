"""Feature visual compass: ORB stereo features and the turn between views."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from robot.core.camera import Rig, TrinocularHead
from robot.core.config import Config, VisualCompassConfig
from robot.core.geometry import SE2
from robot.perception.visual_compass import (
    CompassTurn,
    FeatureCompass,
    best_matches,
    refine_motion,
    stereo_features,
)


@pytest.fixture(scope="module")
def vc_cfg(config: Config) -> VisualCompassConfig:
    return config.perception.visual_compass


def _renderer(config: Config, world_name: str):  # noqa: ANN202 - the sim's Renderer
    from robot.sim.render import Renderer
    from robot.sim.worldfile import load_world

    world = load_world(world_name)
    return world, Renderer(world, Rig.from_config(config.rig), config.sim)


def _drive(
    config: Config, world_name: str, seed: int, n: int = 30, turn_in_place: bool = False
) -> list[tuple[float, CompassTurn]]:
    """A rendered drive with a known odometry turn error per view: (true
    correction rad, the compass's measurement) for each view after the first."""
    world, r = _renderer(config, world_name)
    rng = np.random.default_rng(seed)
    compass = FeatureCompass(Rig.from_config(config.rig).stereo, config.perception.visual_compass)
    pose, odom = world.start, SE2(0.0, 0.0, 0.0)
    out = []
    for i in range(n):
        step = (
            SE2(0.0, 0.0, math.radians(1.0))
            if turn_in_place
            else SE2(0.03, 0.0, math.radians(0.3 if i % 10 < 5 else -1.0))
        )
        err = math.radians(float(rng.normal(0.0, 0.6)))
        pose = pose @ step
        odom = odom @ SE2(step.x, step.y, step.theta + err)
        cast = r.cast(pose)
        turn = compass.update(
            r.grey("ref", cast, 0.0, rng), r.grey("right", cast, 0.0, rng), odom, i * 0.1
        )
        if i:
            out.append((-err, turn))
    return out


@pytest.mark.parametrize("world_name", ["reception", "office"])
def test_the_turn_error_is_measured_against_the_simulators_truth(
    config: Config, world_name: str
) -> None:
    """The odometry's turn is off by 0.6 degrees (1 sigma) per view; the
    compass measures that error to a tenth of a degree in nearly every view."""
    got = _drive(config, world_name, seed=5)
    measured = [(true, t.turn) for true, t in got if t.turn is not None]
    assert len(measured) >= 0.9 * len(got)
    err = np.degrees([abs(m - true) for true, m in measured])
    assert float(np.median(err)) < 0.08
    assert float(np.max(err)) < 0.25
    for _, t in got:
        assert t.features > 50 and t.tracked >= t.pairs


def test_a_long_turn_on_the_spot_does_not_add_up_the_views_errors(config: Config) -> None:
    """Sixty views of a turn on the spot (1 degree each, the odometry 0.6
    degrees off per view): measured against a key view, the corrections'
    errors do not add up as a random walk (about 0.05 degrees per view,
    0.4 after sixty, view to view)."""
    got = _drive(config, "office", seed=3, n=60, turn_in_place=True)
    drift = np.cumsum([t.turn - true for true, t in got if t.turn is not None])
    assert sum(t.turn is not None for _, t in got) >= 0.9 * len(got)
    assert float(np.max(np.abs(np.degrees(drift)))) < 0.3


def test_refine_motion_recovers_a_known_motion(head: TrinocularHead) -> None:
    rng = np.random.default_rng(4)
    pts = np.column_stack(
        [rng.uniform(1.5, 6.0, 80), rng.uniform(-3.0, 3.0, 80), rng.uniform(0.3, 2.0, 80)]
    )
    truth = np.array([0.31, -0.04, math.radians(7.0)])
    from robot.perception.visual_compass import _columns_after

    u = _columns_after(head, pts, truth)
    odo = SE2(0.30, -0.03, math.radians(5.0))  # 1 cm off each way, 2 degrees
    x, cov, res = refine_motion(pts, u, odo, 0.02, head, 0.7)
    # The odometry's translation is the prior: the data pull it to within a millimetre.
    assert np.allclose(x[:2], truth[:2], atol=1e-3)
    assert math.degrees(abs(x[2] - truth[2])) < 0.02
    assert float(np.max(np.abs(res))) < 0.05
    assert cov.shape == (3, 3) and 0.0 < cov[2, 2] < math.radians(0.1) ** 2


def test_stereo_points_lie_at_the_true_depth(config: Config, head: TrinocularHead) -> None:
    world, r = _renderer(config, "reception")
    rng = np.random.default_rng(1)
    cast = r.cast(world.start)
    ref, right = r.grey("ref", cast, 0.0, rng), r.grey("right", cast, 0.0, rng)
    f = stereo_features(ref, right, head, config.perception.visual_compass)
    n = len(f)
    assert n > 50
    assert f.uv.shape == (n, 2) and f.points.shape == (n, 3) and f.descriptors.shape == (n, 32)
    assert f.descriptors.dtype == np.uint8
    depth = r.depth("ref", cast)
    u = np.clip(np.rint(f.uv[:, 0]).astype(int), 0, depth.shape[1] - 1)
    v = np.clip(np.rint(f.uv[:, 1]).astype(int), 0, depth.shape[0] - 1)
    z = head.reference.from_robot(f.points)[:, 2]
    err = np.abs(head.disparity_from_depth(z) - head.disparity_from_depth(depth[v, u]))
    # ORB keypoints lie on whole pixels of their pyramid level; some sit on an
    # object's rim, where the true depth at the rounded pixel is the background's.
    assert float(np.median(err)) < 0.75
    assert float(np.mean(err < 1.5)) > 0.8


def test_a_blank_view_measures_nothing(head: TrinocularHead, vc_cfg: VisualCompassConfig) -> None:
    compass = FeatureCompass(head, vc_cfg)
    blank = np.full((240, 320), 128, np.uint8)
    for i in range(3):
        out = compass.update(blank, blank, SE2(0.01 * i, 0.0, 0.0), 0.1 * i)
        assert out.turn is None and math.isinf(out.variance) and out.features == 0


def test_the_first_view_measures_no_turn(config: Config, head: TrinocularHead) -> None:
    world, r = _renderer(config, "office")
    rng = np.random.default_rng(2)
    cast = r.cast(world.start)
    compass = FeatureCompass(head, config.perception.visual_compass)
    out = compass.update(
        r.grey("ref", cast, 0.0, rng), r.grey("right", cast, 0.0, rng), SE2(0, 0, 0), 0.0
    )
    assert out.turn is None and out.features > 0 and out.tracked == 0


def test_it_is_deterministic(config: Config) -> None:
    a = _drive(config, "hallway", seed=9, n=8)
    b = _drive(config, "hallway", seed=9, n=8)
    assert a == b


def test_best_matches_takes_the_nearest_clear_and_unclaimed_match() -> None:
    rng = np.random.default_rng(0)
    b = rng.integers(0, 256, (4, 32), dtype=np.uint8)
    a = b[[2, 0, 0, 3]].copy()
    a[3, :4] ^= 0xFF  # 32 bits off its twin
    allowed = np.ones((4, 4), bool)
    got = best_matches(a, b, allowed, max_distance=20, ratio=0.8)
    # Row 0 -> 2; rows 1 and 2 both want 0: the first keeps it; row 3 is too far.
    assert got.tolist() == [2, 0, -1, -1]
    allowed[0, 2] = False
    assert best_matches(a, b, allowed, 20, 0.8)[0] == -1
    assert best_matches(a[:0], b, allowed[:0], 20, 0.8).shape == (0,)


def test_bad_input_names_the_item(head: TrinocularHead, vc_cfg: VisualCompassConfig) -> None:
    compass = FeatureCompass(head, vc_cfg)
    img = np.zeros((240, 320), np.uint8)
    with pytest.raises(ValueError, match="ref must be"):
        compass.update(img.astype(np.float32), img, SE2(0, 0, 0), 0.0)
    with pytest.raises(ValueError, match="differ in shape"):
        compass.update(img, img[:100], SE2(0, 0, 0), 0.0)
    with pytest.raises(ValueError, match="odom"):
        compass.update(img, img, (0.0, 0.0, 0.0), 0.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="finite"):
        compass.update(img, img, SE2(0, 0, 0), math.nan)


def test_the_wall_model_takes_the_compass_turn(config: Config, head: TrinocularHead) -> None:
    """With no far edges for its own compass, the wall model's heading follows
    the feature compass's correction of the odometry's turn."""
    from robot.mapping.walls import WallMapper
    from tests.mapping.support import make_matches

    near = make_matches(head, [[1.0, 0.3], [1.2, -0.3]])
    fix = CompassTurn(0.1, math.radians(-1.5), math.radians(0.05) ** 2, 40, 60, 200)
    turned = SE2(0.05, 0.0, math.radians(2.0))
    with_fix, plain = WallMapper(config.mapping.walls, head), WallMapper(config.mapping.walls, head)
    for m in (with_fix, plain):
        m.update(near, SE2(0.0, 0.0, 0.0), 0.0)
    with_fix.update(near, turned, 0.1, compass=fix)
    plain.update(near, turned, 0.1)
    assert with_fix.pose is not None and plain.pose is not None
    assert math.degrees(with_fix.pose.theta) == pytest.approx(0.5, abs=0.01)
    assert math.degrees(plain.pose.theta) == pytest.approx(2.0, abs=1e-9)
    with pytest.raises(ValueError, match="compass"):
        with_fix.update(near, turned, 0.2, compass="no")  # type: ignore[arg-type]


def test_config_keys_are_checked(config: Config) -> None:
    assert dataclasses.is_dataclass(config.perception.visual_compass)
    from robot.core.config import load_config
    from robot.core.errors import ConfigError

    with pytest.raises(ConfigError, match="visual_compass.features"):
        load_config(overrides={"perception.visual_compass.features": 2})
