"""The stage layers with constructed messages: created once, refilled in place,
hidden without output or when switched off (no browser)."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import viser

from app.layers import Layer, LayerRegistry, PanelLayer, StageLayer, default_layers, yaw_wxyz
from app.overlays import FREE_SPACE_PALETTE, OCCUPANCY_PALETTE, match_colours
from app.panels import as_rgb
from app.stage_layers import (
    KIND_LABEL,
    KIND_RGB,
    SPINE_EXTEND,
    DisparityLayer,
    EdgeOverlayLayer,
    FreeSpaceLayer,
    LandmarksLayer,
    MatchesLayer,
    OccupancyLayer,
    PlanLayer,
    RadialLayer,
    SpinesLayer,
    ViewPolygonLayer,
    WallsLayer,
    explore_step,
    stage_layers,
)
from robot.core.messages import VelocityCommand
from robot.runtime.snapshot import Snapshot
from tests.app import messages as msg
from tests.app.test_layers import buffer_size, drive

ALL_STAGES = ("matches", "walls", "free_space", "disparity", "radial", "grid")


@pytest.fixture()
def server() -> Iterator[viser.ViserServer]:
    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        yield s
    finally:
        s.stop()


@pytest.fixture()
def base_snap(assembly) -> Snapshot:
    """A snapshot of the fake robot after a short drive (truth placed at the world's start)."""
    return drive(assembly.robot, 4)


def with_layers(snap: Snapshot, t: float | None = None, **layers: Any) -> Snapshot:
    t = snap.t if t is None else t
    return dataclasses.replace(snap, seq=snap.seq + 1, t=t, layers=dict(layers))


def registry_of(server: viser.ViserServer, *layers: Layer) -> LayerRegistry:
    registry = LayerRegistry(server.scene)
    for layer in layers:
        registry.add(layer)
    registry.add_checkboxes(server.gui)
    return registry


def node(server: viser.ViserServer, name: str) -> Any:
    handle = server.scene.get_handle_by_name(name)
    assert handle is not None, f"no scene node {name}"
    return handle


# --------------------------------------------------------------------------- the set


def test_the_page_gets_the_layers_of_the_stages_it_runs(config, assembly) -> None:
    names = [layer.name for layer in stage_layers(config, assembly.rig, ALL_STAGES)]
    assert names == [
        "occupancy",
        "free_space",
        "view_free_space",
        "wall_spines",
        "walls",
        "edge_landmarks",
        "matches",
        "radial",
        "plan",
        "edges_on_images",
        "disparity",
    ]
    edges_only = [layer.name for layer in stage_layers(config, assembly.rig, ALL_STAGES[:3])]
    assert "occupancy" not in edges_only and "disparity" not in edges_only
    assert [layer.name for layer in stage_layers(config, assembly.rig, ())] == ["plan"]
    heavy = {
        layer.name: layer.period
        for layer in stage_layers(config, assembly.rig, ALL_STAGES)
        if isinstance(layer, StageLayer) and layer.period > 0
    }
    assert heavy == {
        "occupancy": pytest.approx(1.0 / config.server.map_hz),
        "free_space": pytest.approx(1.0 / config.server.map_hz),
    }


def _frame(k: int, t0: float) -> dict[str, Any]:
    """Outputs of frame ``k`` whose item counts vary from frame to frame."""
    t = t0 + 0.1 * k
    kinds = ["wall", "door", "closed_door", "open_door", "other", "wall"][: 1 + k % 6]
    return {
        "matches": msg.edge_matches(3 + k % 7, t, eliminated=k % 3),
        "walls": msg.wall_model(kinds, t, spines=1 + k % 4),
        "free_space": msg.free_space(
            (5, 5, 10 + k, 30), t=t, polygon=np.random.default_rng(k).uniform(-1, 1, (4 + k % 5, 2))
        ),
        "grid": msg.occupancy_grid(t=t, occupied=[(12, 12 + k % 20)]),
        "radial": msg.radial_map(5 + k % 11, t),
        "explore": msg.explore_step(2 + k % 6, k % 4),
    }


def test_scene_layers_refill_in_place_without_growing_the_buffer(
    server, config, assembly, base_snap
) -> None:
    layers = [
        layer
        for layer in stage_layers(config, assembly.rig, ALL_STAGES)
        if not isinstance(layer, PanelLayer)
    ]
    registry = registry_of(server, *layers)
    names_before = set(server.scene._handle_from_node_name)
    sizes = []
    for k in range(60):
        snap = with_layers(base_snap, base_snap.t + 0.1 * k, **_frame(k, base_snap.t))
        registry.update(snap)
        sizes.append(buffer_size(server))
    # Every node was made at start; the messages kept for new pages stay as many.
    assert set(server.scene._handle_from_node_name) == names_before
    assert sizes[-1] == sizes[15] and max(sizes[15:]) == sizes[15]
    for layer in layers:
        if isinstance(layer, StageLayer):
            assert layer.content.visible, layer.name
            assert layer.draw_count > 0, layer.name
    # The floor images were drawn at the map rate, not on every frame.
    occupancy = registry["occupancy"]
    assert isinstance(occupancy, OccupancyLayer)
    assert 5 <= occupancy.draw_count <= 7  # 6 s of robot time at 1 Hz


def test_switched_off_layers_hide_and_catch_up_when_shown(server, base_snap) -> None:
    layer = MatchesLayer(320)
    registry = registry_of(server, layer)
    registry.update(with_layers(base_snap, matches=msg.edge_matches(4)))
    box = registry.checkboxes["matches"]
    box.value = False
    assert not node(server, "/matches").visible
    newer = msg.edge_matches(9, t=2.0)
    registry.update(with_layers(base_snap, matches=newer))
    assert layer.points.count == 4  # hidden layers are not refilled ...
    box.value = True
    registry.update(with_layers(base_snap, matches=newer))
    assert node(server, "/matches").visible and layer.points.count == 9  # ... until shown


def test_stage_layers_hide_their_content_without_output(server, base_snap) -> None:
    layers = [
        MatchesLayer(320),
        SpinesLayer(),
        WallsLayer(),
        LandmarksLayer(1.27),
        ViewPolygonLayer(),
        RadialLayer(),
    ]
    registry = registry_of(server, *layers)
    registry.update(base_snap)
    for layer in layers:
        assert not layer.content.visible
    registry.update(
        with_layers(
            base_snap,
            matches=msg.edge_matches(3),
            walls=msg.wall_model(["wall"]),
            free_space=msg.free_space(None),
            radial=msg.radial_map(4),
        )
    )
    assert all(layer.content.visible for layer in layers)
    registry.update(with_layers(base_snap))
    assert not any(layer.content.visible for layer in layers)


# --------------------------------------------------------------------------- edges and matches


def test_matches_are_points_at_the_robot_pose_coloured_by_column(server, base_snap) -> None:
    layer = MatchesLayer(320)
    registry = registry_of(server, layer)
    m = msg.edge_matches(6)
    frame = registry.update(with_layers(base_snap, matches=m))
    pose = node(server, "/matches/content/pose")
    robot = frame.robot  # where the robot model is drawn (the true pose here)
    np.testing.assert_allclose(pose.position, (robot.x, robot.y, 0.0), atol=1e-6)
    np.testing.assert_allclose(pose.wxyz, yaw_wxyz(robot.theta), atol=1e-6)
    points = node(server, "/matches/content/pose/points")
    np.testing.assert_allclose(points.points, m.points, rtol=1e-3)  # sent as float16
    np.testing.assert_array_equal(points.colors, match_colours(m.u_ref, 320))
    lines = node(server, "/matches/content/pose/lines")
    assert lines.points.shape == (6, 2, 3) and np.all(lines.points[:, 0, 2] == 0.0)
    registry.update(with_layers(base_snap, matches=msg.edge_matches(0, t=2.0)))
    assert not points.visible and not lines.visible


def test_edge_overlay_marks_both_images_of_the_same_pair(base_snap) -> None:
    layer = EdgeOverlayLayer((240, 320), 10)
    frames = base_snap.frames
    assert frames is not None
    m = msg.edge_matches(5, t=frames.t, eliminated=2)
    snap = with_layers(base_snap, matches=m)
    marks = layer.annotators(snap)
    assert set(marks) == {"ref", "right"}
    plain = as_rgb(frames.ref, (240, 320), 1.0, "x")
    marked = as_rgb(frames.ref, (240, 320), 1.0, "x", [marks["ref"]])
    np.testing.assert_array_equal(frames.ref, plain[..., 0])  # the sensor image is untouched
    changed = np.any(marked != plain, axis=-1)
    rows = np.flatnonzero(changed.any(axis=1))
    assert rows.min() >= 60 - 5 - 10 and rows.max() <= 60 + 5 + 10  # at the horizon band
    colours = match_colours(m.u_ref, 320)
    for u, c in zip(m.u_ref, colours, strict=True):
        np.testing.assert_allclose(marked[60, round(u)], c, atol=60)
    right = as_rgb(frames.right, (240, 320), 1.0, "x", [marks["right"]])
    for u, c in zip(m.u_right, colours, strict=True):
        np.testing.assert_allclose(right[60, round(u)], c, atol=60)
    # Marks of another pair are never drawn on these images.
    assert (
        layer.annotators(with_layers(base_snap, matches=msg.edge_matches(5, t=frames.t + 1))) == {}
    )
    assert layer.annotators(base_snap) == {}


def test_edge_overlay_is_switched_by_its_checkbox(server, base_snap) -> None:
    layer = EdgeOverlayLayer((240, 320), 10)
    registry = registry_of(server, layer)
    assert base_snap.frames is not None
    snap = with_layers(base_snap, matches=msg.edge_matches(3, t=base_snap.frames.t))
    assert set(registry.annotators(snap)) == {"ref", "right"}
    registry.checkboxes["edges_on_images"].value = False
    assert not layer.visible and registry.annotators(snap) == {}
    assert "marginal" in registry.legends["edges_on_images"].content
    with pytest.raises(RuntimeError, match="no scene node"):
        _ = layer.root


# --------------------------------------------------------------------------- wall model


def test_walls_are_boxes_by_kind_in_the_model_frame(server, assembly, base_snap) -> None:
    walls, spines = WallsLayer(), SpinesLayer()
    registry = registry_of(server, spines, walls)
    kinds = ["wall", "wall", "closed_door", "open_door", "door", "other", "wall"]
    frame = registry.update(with_layers(base_snap, walls=msg.wall_model(kinds)))
    # The model frame equals the odometry frame at the start: placed in the world there.
    start = assembly.world.start
    assert frame.world_from_odom.distance_to(start) < 1e-9
    np.testing.assert_allclose(node(server, "/walls/content").position, (start.x, start.y, 0.0))
    for kind, count in {"wall": 3, "closed_door": 1, "open_door": 1, "door": 1, "other": 1}.items():
        boxes = walls.boxes[kind]
        assert boxes.count == count and boxes.handle.visible, kind
        assert tuple(boxes.handle.batched_colors) == KIND_RGB[kind]
    wall = walls.boxes["wall"].handle
    np.testing.assert_allclose(wall.batched_positions[:, :2], [[0.5, 0.0], [0.5, 1.0], [0.5, 6.0]])
    np.testing.assert_allclose(wall.batched_scales[:, 0], 1.0)
    legend = registry.legends["walls"].content
    for kind in KIND_RGB:
        assert KIND_LABEL[kind] in legend
        assert "rgb({},{},{})".format(*KIND_RGB[kind]) in legend
    # Spines: one long line each, past the seen extent at both ends.
    lines = node(server, "/wall_spines/content/lines")
    assert lines.points.shape == (2, 2, 3)
    length = np.linalg.norm(lines.points[:, 1, :2] - lines.points[:, 0, :2], axis=1)
    np.testing.assert_allclose(length, 3.0 + 2 * SPINE_EXTEND, atol=1e-5)
    # A model without doors hides the door boxes.
    registry.update(with_layers(base_snap, walls=msg.wall_model(["wall"], t=2.0, spines=0)))
    assert walls.boxes["wall"].count == 1 and not walls.boxes["door"].handle.visible
    assert not lines.visible


def test_edge_landmarks_are_points_at_the_cameras_height(server, base_snap) -> None:
    layer = LandmarksLayer(1.27)
    registry = registry_of(server, layer)
    model = dataclasses.replace(
        msg.wall_model(["wall"]), landmarks=np.array([[1.0, 2.0], [3.0, -1.0], [4.0, 0.5]])
    )
    registry.update(with_layers(base_snap, walls=model))
    assert layer.points.count == 3 and layer.content.visible
    pts = layer.points.handle.points
    np.testing.assert_allclose(pts[:, :2], model.landmarks, atol=5e-3)  # sent as float16
    np.testing.assert_allclose(pts[:, 2], 1.27, atol=5e-3)
    # A model without landmarks hides the points.
    registry.update(with_layers(base_snap, walls=msg.wall_model(["wall"], t=2.0)))
    assert layer.points.count == 0 and not layer.points.handle.visible


# --------------------------------------------------------------------------- free space


def test_view_polygon_is_a_closed_outline_above_the_floor(server, base_snap) -> None:
    layer = ViewPolygonLayer()
    registry = registry_of(server, layer)
    poly = np.array([[0.0, 0.0], [3.0, -1.0], [3.5, 0.0], [3.0, 1.0]])
    registry.update(with_layers(base_snap, free_space=msg.free_space(None, polygon=poly)))
    outline = node(server, "/view_free_space/content/outline")
    assert outline.points.shape == (4, 2, 3)
    np.testing.assert_allclose(outline.points[-1, 1, :2], poly[0])
    assert np.all(outline.points[..., 2] > 0.0)
    registry.update(with_layers(base_snap, free_space=msg.free_space(None, t=2.0, polygon=[])))
    assert not outline.visible


def test_merged_free_space_is_a_floor_image_at_the_map_rate(server, base_snap) -> None:
    layer = FreeSpaceLayer(period=1.0)
    registry = registry_of(server, layer)
    t0 = base_snap.t
    fs = msg.free_space((10, 20, 30, 60), t=t0, obstacle_cell=(40, 50), low_cell=(25, 40))
    registry.update(with_layers(base_snap, t0, free_space=fs))
    image = node(server, "/free_space/content/image")
    assert image.visible and layer.image.sends == 1
    # The image covers the cells of interest (and a margin) where they lie.
    r0, c0, r1, c1 = 8, 18, 43, 62
    ox, oy = fs.origin
    assert image.render_width == pytest.approx((c1 - c0) * fs.resolution)
    assert image.render_height == pytest.approx((r1 - r0) * fs.resolution)
    np.testing.assert_allclose(
        image.position[:2],
        (ox + (c0 + c1) / 2 * fs.resolution, oy + (r0 + r1) / 2 * fs.resolution),
        atol=1e-6,
    )
    px = image.image
    k = px.shape[0] // (r1 - r0)
    np.testing.assert_array_equal(px[(20 - r0) * k, (30 - c0) * k], FREE_SPACE_PALETTE[2])
    np.testing.assert_array_equal(px[(40 - r0) * k, (50 - c0) * k], FREE_SPACE_PALETTE[3])
    np.testing.assert_array_equal(px[(25 - r0) * k, (40 - c0) * k], FREE_SPACE_PALETTE[4])
    assert px[0, 0, 3] == 0  # nothing known: transparent
    # New outputs 0.1 s apart: drawn once a second (at 0, 1 and 2 s), the newest when due.
    for k in range(1, 25):
        fs_k = msg.free_space((10, 20, 30 + k, 60), t=t0 + 0.1 * k)
        registry.update(with_layers(base_snap, t0 + 0.1 * k, free_space=fs_k))
    assert layer.draw_count == 3 and layer.image.sends == 3
    # The cells last drawn (at 2 s), in a new message: not encoded again.
    same = msg.free_space((10, 20, 30 + 20, 60), t=t0 + 5.0)
    registry.update(with_layers(base_snap, t0 + 5.0, free_space=same))
    assert layer.draw_count == 4 and layer.image.sends == 3


def test_a_heavy_layer_draws_the_last_output_once_it_is_due(server, base_snap) -> None:
    layer = OccupancyLayer(period=1.0)
    registry = registry_of(server, layer)
    t0 = base_snap.t
    registry.update(with_layers(base_snap, t0, grid=msg.occupancy_grid(t=t0)))
    last = msg.occupancy_grid(t=t0 + 0.2, occupied=[(15, 15)])
    registry.update(with_layers(base_snap, t0 + 0.2, grid=last))
    assert layer.draw_count == 1  # not yet due
    registry.update(with_layers(base_snap, t0 + 1.1, grid=last))
    assert layer.draw_count == 2  # the same, newest output, once due
    registry.update(with_layers(base_snap, t0 + 3.0, grid=last))
    assert layer.draw_count == 2


# --------------------------------------------------------------------------- occupancy, radial


def test_occupancy_grid_shows_three_shades_on_the_floor(server, assembly, base_snap) -> None:
    layer = OccupancyLayer(period=1.0)
    registry = registry_of(server, layer)
    grid = msg.occupancy_grid(free=(10, 10, 30, 50), occupied=[(20, 30)])
    registry.update(with_layers(base_snap, grid=grid))
    image = node(server, "/occupancy/content/image")
    assert image.visible
    start = assembly.world.start  # the odometry frame, placed in the world
    np.testing.assert_allclose(node(server, "/occupancy/content").position, (start.x, start.y, 0))
    px = image.image
    r0, c0 = 8, 8  # the known cells and two cells of margin
    k = px.shape[0] // (32 - r0)
    shade = {
        "free": px[(12 - r0) * k, (12 - c0) * k],
        "occupied": px[(20 - r0) * k, (30 - c0) * k],
        "unknown": px[0, 0],
    }
    np.testing.assert_array_equal(shade["free"], OCCUPANCY_PALETTE[1])
    np.testing.assert_array_equal(shade["occupied"], OCCUPANCY_PALETTE[2])
    np.testing.assert_array_equal(shade["unknown"], OCCUPANCY_PALETTE[0])
    grey = {name: float(np.mean(c[:3])) for name, c in shade.items()}
    assert grey["free"] - grey["unknown"] > 60 and grey["unknown"] - grey["occupied"] > 60
    # Row index along +y: the occupied cell's row maps to its y.
    y = image.position[1] - image.render_height / 2 + (20 - r0 + 0.5) * grid.resolution
    assert y == pytest.approx(grid.origin[1] + 20.5 * grid.resolution)
    assert "occupied" in registry.legends["occupancy"].content


def test_radial_points_stand_at_their_heights_around_the_robot(server, base_snap) -> None:
    layer = RadialLayer()
    registry = registry_of(server, layer)
    frame = registry.update(with_layers(base_snap, radial=msg.radial_map(12)))
    points = node(server, "/radial/content/pose/points")
    assert points.points.shape == (12, 3)
    np.testing.assert_allclose(points.points[:, 2], 0.3, atol=1e-3)
    np.testing.assert_allclose(
        node(server, "/radial/content/pose").position[:2], (frame.robot.x, frame.robot.y)
    )
    registry.update(with_layers(base_snap, radial=msg.radial_map(0, t=2.0)))
    assert not points.visible


# --------------------------------------------------------------------------- planned move


def test_plan_layer_draws_the_planner_step_when_published(server, base_snap) -> None:
    layer = PlanLayer()
    registry = registry_of(server, layer)
    moving = dataclasses.replace(base_snap, command=VelocityCommand(0.3, 0.2))
    registry.update(with_layers(moving))
    model = node(server, "/plan/model")
    arc = node(server, "/plan/command/arc")
    assert not model.visible  # no planner step among the layers
    assert arc.visible and len(arc.points) > 10
    step = msg.explore_step(path_points=6, frontiers=4, goal=(2.0, 1.0))
    registry.update(with_layers(moving, explore=step))
    assert model.visible
    assert node(server, "/plan/model/path").points.shape == (5, 2, 3)
    np.testing.assert_allclose(node(server, "/plan/model/goal").position[:2], (2.0, 1.0))
    assert node(server, "/plan/model/waypoint").visible
    assert node(server, "/plan/model/frontiers").points.shape == (4, 3)
    # Found under any layer name; no goal hides the goal marker.
    other = msg.explore_step(goal=None)
    registry.update(with_layers(moving, planner=other))
    assert model.visible and not node(server, "/plan/model/goal").visible
    # A turn on the spot is an arc around the robot; standing still hides it.
    turning = dataclasses.replace(base_snap, command=VelocityCommand(0.0, 0.5))
    registry.update(with_layers(turning))
    r = np.linalg.norm(arc.points[:, :, :2], axis=-1)
    np.testing.assert_allclose(r, r.flat[0], atol=1e-5)
    registry.update(with_layers(dataclasses.replace(base_snap, command=VelocityCommand())))
    assert not arc.visible


def test_explore_step_lookup(base_snap) -> None:
    step = msg.explore_step()
    assert explore_step(with_layers(base_snap, explore=step)) is step
    assert explore_step(with_layers(base_snap, anything=step)) is step
    assert explore_step(with_layers(base_snap, explore="not a step")) is None


# --------------------------------------------------------------------------- disparity


def test_disparity_image_beside_the_cameras(server, base_snap) -> None:
    layer = DisparityLayer((240, 320), 64.0, scale=1.0, jpeg_quality=80)
    registry = registry_of(server, layer)
    registry.attach_gui(server.gui, order=5.0)
    assert layer.image is not None and layer.image.visible
    assert layer.image.order == pytest.approx(5.0)
    d = msg.disparity_image()
    snap = with_layers(base_snap, disparity=d)
    assert registry.update_panels(snap) and layer.updates == 1
    assert not registry.update_panels(snap)  # the same image is not sent again
    shown = layer.image.image
    assert shown.shape == (240, 320, 3)
    assert not shown[:, :80].any()  # invalid pixels are black
    near, far = shown[100, 315].astype(int), shown[100, 85].astype(int)
    assert near[0] > near[2] and far[2] > far[0]
    registry.checkboxes["disparity"].value = False
    assert not layer.image.visible
    assert not registry.update_panels(with_layers(base_snap, disparity=msg.disparity_image(2.0)))
    registry.checkboxes["disparity"].value = True
    assert layer.image.visible
    assert registry.update_panels(with_layers(base_snap, disparity=msg.disparity_image(2.0)))


def test_panel_layers_fit_the_registry_of_a_page(server, config, assembly) -> None:
    layers = default_layers(
        assembly.world,
        config.body,
        assembly.rig,
        extra=stage_layers(config, assembly.rig, ALL_STAGES),
    )
    registry = registry_of(server, *layers)
    panels = {layer.name for layer in registry.panel_layers()}
    assert panels == {"edges_on_images", "disparity"}
    assert set(registry.checkboxes) == {layer.name for layer in layers}
    assert server.scene.get_handle_by_name("/disparity") is None


def test_two_floor_images_are_never_encoded_in_the_same_tick(server, base_snap) -> None:
    occupancy, free = OccupancyLayer(period=1.0), FreeSpaceLayer(period=1.0)
    registry = registry_of(server, occupancy, free)
    t0 = base_snap.t
    for k in range(30):
        t = t0 + 0.1 * k
        before = occupancy.draw_count + free.draw_count
        registry.update(
            with_layers(
                base_snap,
                t,
                grid=msg.occupancy_grid(t=t, occupied=[(12, 12 + k % 20)]),
                free_space=msg.free_space((5, 5, 10 + k, 30), t=t),
            )
        )
        assert occupancy.draw_count + free.draw_count - before <= 1
    # Both still keep to the map rate (one tick apart).
    assert occupancy.draw_count == 3 and free.draw_count == 3
