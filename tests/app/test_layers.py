"""Scene layers: created once, updated in place, switched by checkboxes (no browser)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import viser

from app.layers import (
    FrameTracker,
    LayerRegistry,
    StageLayer,
    default_layers,
    trajectory_segments,
    yaw_wxyz,
)
from robot.core.camera import Rig
from robot.core.geometry import SE2
from robot.core.messages import Trajectory
from robot.runtime.commands import ManualDrive
from robot.runtime.snapshot import Snapshot
from tests.app.support import fake_assembly, map_world, small_world


@pytest.fixture()
def server() -> Iterator[viser.ViserServer]:
    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        yield s
    finally:
        s.stop()


def buffer_size(server: viser.ViserServer) -> int:
    """Messages viser keeps to replay to every new page."""
    return len(server._websock_server._broadcast_buffer.message_from_id)


def drive(robot, ticks: int, linear: float = 1.0, angular: float = 0.3) -> Snapshot:
    snap = robot.latest()
    t = snap.t if snap is not None else 0.0
    for _ in range(ticks):
        robot.commands.put(ManualDrive(linear, angular))
        t += 0.05
        snap = robot.tick(t)
    return snap


def test_frame_tracker_ties_odometry_to_the_world(assembly) -> None:
    snap = drive(assembly.robot, 5)
    frame = FrameTracker().frame(snap)
    start = assembly.world.start
    assert frame.world_from_odom.x == pytest.approx(start.x)
    assert frame.robot == snap.truth_pose
    assert frame.odom_robot.x == pytest.approx(snap.truth_pose.x)
    # Without ground truth (hardware) the scene frame is the odometry frame.
    no_truth = Snapshot(**{**snap.__dict__, "truth_pose": None, "truth_trajectory": None})
    frame = FrameTracker().frame(no_truth)
    assert frame.world_from_odom == SE2() and frame.robot == snap.base.odom


def test_trajectory_segments_shapes() -> None:
    assert trajectory_segments(Trajectory()).shape == (1, 2, 3)
    one = Trajectory(np.zeros(1), np.array([[1.0, 2.0]]))
    assert trajectory_segments(one).shape == (1, 2, 3)
    many = Trajectory(np.arange(5.0), np.stack([np.arange(5.0), np.zeros(5)], axis=1))
    seg = trajectory_segments(many)
    assert seg.shape == (4, 2, 3)
    np.testing.assert_allclose(seg[:, 1, 0] - seg[:, 0, 0], 1.0)


def test_default_layers_build_once_and_update_in_place(server, assembly, config) -> None:
    registry = LayerRegistry(server.scene)
    for layer in default_layers(assembly.world, config.body, assembly.rig):
        registry.add(layer)
    assert [layer.name for layer in registry] == [
        "sim_truth",
        "grid",
        "trajectory",
        "home",
        "robot",
    ]
    assert server.scene.get_handle_by_name("/sim_truth/walls/0") is not None
    robot = assembly.robot
    sizes = []
    # Many frames of motion: handles change, nothing new accumulates (viser
    # keeps one message per node and property).
    for _ in range(60):
        snap = drive(robot, 2)
        registry.update(snap)
        sizes.append(buffer_size(server))
    assert sizes[-1] == sizes[10]
    root = registry["robot"].root
    pose = snap.truth_pose
    np.testing.assert_allclose(root.position, (pose.x, pose.y, 0.0), atol=1e-6)
    np.testing.assert_allclose(root.wxyz, yaw_wxyz(pose.theta), atol=1e-6)
    odom_path = server.scene.get_handle_by_name("/trajectory/odom/path")
    assert len(odom_path.points) == len(snap.trajectory.xy) - 1
    truth_path = server.scene.get_handle_by_name("/trajectory/truth")
    assert truth_path.visible and len(truth_path.points) > 10


def test_home_marker_appears_when_home_is_set(server, assembly, config) -> None:
    from robot.runtime.commands import SetHome

    registry = LayerRegistry(server.scene)
    for layer in default_layers(assembly.world, config.body, assembly.rig):
        registry.add(layer)
    robot = assembly.robot
    registry.update(drive(robot, 3))
    marker = server.scene.get_handle_by_name("/home/marker")
    assert not marker.visible
    robot.commands.put(SetHome())
    snap = drive(robot, 1, 0.0, 0.0)
    registry.update(snap)
    assert marker.visible
    expected = assembly.world.start @ snap.home
    np.testing.assert_allclose(marker.position[:2], (expected.x, expected.y), atol=1e-6)


def test_checkboxes_switch_layers(server, assembly, config) -> None:
    registry = LayerRegistry(server.scene)
    for layer in default_layers(assembly.world, config.body, assembly.rig):
        registry.add(layer)
    registry.add_checkboxes(server.gui)
    box = registry.checkboxes["sim_truth"]
    assert box.value and registry["sim_truth"].visible
    assert "ground truth" in box.label.lower()
    box.value = False
    assert not registry["sim_truth"].visible
    assert not server.scene.get_handle_by_name("/sim_truth").visible
    box.value = True
    assert registry["sim_truth"].visible
    # The floor grid is off in the simulator, on for hardware (no world).
    assert not registry["grid"].visible


def test_hardware_has_no_ground_truth_layer(server, config) -> None:
    a = fake_assembly(config, None)
    names = [layer.name for layer in default_layers(None, config.body, a.rig)]
    assert "sim_truth" not in names
    registry = LayerRegistry(server.scene)
    for layer in default_layers(None, config.body, a.rig):
        registry.add(layer)
    assert registry["grid"].visible
    snap = drive(a.robot, 3)
    registry.update(snap)
    np.testing.assert_allclose(
        registry["robot"].root.position[:2], (snap.base.odom.x, snap.base.odom.y), atol=1e-6
    )


def test_map_world_is_a_floor_image_and_one_wall_mesh(server, config) -> None:
    world = map_world()
    registry = LayerRegistry(server.scene)
    layers = default_layers(world, config.body, Rig.from_config(config.rig))
    for layer in layers:
        registry.add(layer)
    assert server.scene.get_handle_by_name("/sim_truth/map_floor") is not None
    assert server.scene.get_handle_by_name("/sim_truth/map_walls/0") is not None
    assert server.scene.get_handle_by_name("/sim_truth/map_walls/1") is None
    world_layer = registry["sim_truth"]
    assert world_layer.node_count <= 4  # image + walls + floor slab


def test_duplicate_layer_names_are_refused(server, assembly, config) -> None:
    registry = LayerRegistry(server.scene)
    layers = default_layers(assembly.world, config.body, assembly.rig)
    registry.add(layers[0])
    with pytest.raises(ValueError, match="duplicate"):
        registry.add(default_layers(assembly.world, config.body, assembly.rig)[0])


class _PointsLayer(StageLayer):
    """A stand-in for a later stage's layer: draws points from snapshot.layers."""

    name = "demo_points"
    label = "Demo points"
    stage = "demo"

    def create_content(self, scene: viser.SceneApi, root: str) -> None:
        self.cloud = scene.add_point_cloud(
            f"{root}/points", np.zeros((1, 3), np.float32), colors=(255, 0, 0), point_size=0.05
        )
        self.draws = 0

    def draw(self, output: Any, snap: Snapshot, frame: Any) -> None:
        self.cloud.points = np.asarray(output, dtype=np.float32)
        self.draws += 1


def test_a_stage_layer_plugs_in_and_draws_only_new_outputs(server, assembly, config) -> None:
    registry = LayerRegistry(server.scene)
    extra = _PointsLayer()
    for layer in default_layers(assembly.world, config.body, assembly.rig, extra=[extra]):
        registry.add(layer)
    snap = drive(assembly.robot, 1)
    registry.update(snap)
    content = server.scene.get_handle_by_name("/demo_points/content")
    assert not content.visible and extra.draws == 0
    pts = np.array([[1.0, 2.0, 0.5], [2.0, 1.0, 0.5]])
    with_output = Snapshot(**{**snap.__dict__, "layers": {"demo": pts}})
    registry.update(with_output)
    registry.update(with_output)
    assert content.visible and extra.draws == 1
    np.testing.assert_allclose(extra.cloud.points, pts)


def test_yaw_quaternion() -> None:
    w, x, y, z = yaw_wxyz(math.pi / 2.0)
    assert (x, y) == (0.0, 0.0) and w == pytest.approx(z)
    rot = viser.transforms.SO3(np.array(yaw_wxyz(0.3))).as_matrix()
    np.testing.assert_allclose(
        rot[:2, :2], [[math.cos(0.3), -math.sin(0.3)], [math.sin(0.3), math.cos(0.3)]], atol=1e-12
    )


def test_small_world_fixture_is_consistent() -> None:
    world = small_world()
    assert world.doors[0].wall == "inner"
    np.testing.assert_allclose(world.doors[0].hinge, (5.0, 2.0))
