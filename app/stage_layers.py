"""Layers that draw the pipeline's outputs: edges and matches, the wall model,
free space, the planned move, the occupancy grid, disparity and the radial map.

Each layer reads one stage output from ``Snapshot.layers`` (the names are
the pipeline's, see ``robot/runtime/stages.py``), creates its scene nodes
once and refills them in place when the output is new. Nodes whose item
count changes (points, segments, boxes) are hidden while empty instead of
being removed.

Frames: the wall model and the free space are in the model frame, the
occupancy grid in its grid frame (the odometry frame corrected by the wall
model and/or scan matching); all equal the odometry frame at the start, so
they hang under a node placed at ``DisplayFrame.world_from_odom``.
Robot-frame outputs (edge matches, the radial map) hang under a node placed
at the pose where the robot model is drawn (``DisplayFrame.robot``) when the
output is drawn.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np
import trimesh
import viser
from numpy.typing import NDArray

from app.layers import Annotator, DisplayFrame, Layer, PanelLayer, StageLayer, yaw_wxyz
from app.overlays import (
    FREE_SPACE_PALETTE,
    OCC_FREE_RGB,
    OCC_OCCUPIED_RGB,
    OCC_UNKNOWN_RGB,
    OCCUPANCY_PALETTE,
    GridPicture,
    command_arc,
    disparity_rgb,
    draw_edge_marks,
    extend_segments,
    free_space_classes,
    grid_picture,
    match_colours,
    occupancy_classes,
    polyline_segments,
    ring_segments,
    segment_boxes,
    segments_3d,
    turn_arc,
)
from app.panels import as_rgb
from robot.core.camera import Rig
from robot.core.config import Config
from robot.core.geometry import SE2
from robot.mapping.walls import KINDS
from robot.perception.edges import band_rows
from robot.planning.explore import ExploreStep
from robot.runtime.snapshot import Snapshot

RGB = tuple[int, int, int]

KIND_RGB: dict[str, RGB] = {
    "wall": (70, 120, 210),
    "closed_door": (200, 60, 40),
    "open_door": (0, 160, 150),
    "door": (240, 160, 30),
    "other": (150, 90, 200),
}
"""Colour of each wall-model segment kind (names as robot.mapping.walls.KINDS)."""
KIND_LABEL = {
    "wall": "wall",
    "closed_door": "closed door",
    "open_door": "open door",
    "door": "door",
    "other": "other object",
}
SPINE_RGB: RGB = (230, 40, 200)
VIEW_POLYGON_RGB: RGB = (250, 215, 40)
PATH_RGB: RGB = (20, 200, 220)
GOAL_RGB: RGB = (20, 200, 220)
WAYPOINT_RGB: RGB = (255, 255, 255)
FRONTIER_RGB: RGB = (255, 120, 0)
COMMAND_RGB: RGB = (230, 50, 40)
RADIAL_RGB: RGB = (255, 90, 30)

WALL_HEIGHT = 1.2
"""Height of a drawn wall slab or other object, m (below the simulator's walls)."""
DOOR_HEIGHT = 2.0
"""Height of a drawn door, m."""
SLAB_THICKNESS = 0.08
"""Thickness of a drawn wall slab or door, centred on the seen face, m."""
OPEN_DOOR_OPACITY = 0.45
SPINE_EXTEND = 1.5
"""A spine is drawn this far beyond its observed extent at both ends, m (spines are
unbounded planes)."""
SPINE_Z = 0.03
SPINE_THICKNESS = 0.025
OCCUPANCY_Z = 0.002
"""Height of the occupancy grid image, m (over the map world's floor image)."""
FREE_SPACE_Z = 0.006
"""Height of the merged free-space image, m (over the occupancy grid)."""
VIEW_POLYGON_Z = 0.04
PLAN_Z = 0.06
MATCH_POINT_SIZE = 0.07
LANDMARK_POINT_SIZE = 0.05
LANDMARK_RGB: RGB = (255, 200, 0)
RADIAL_POINT_SIZE = 0.05
FRONTIER_POINT_SIZE = 0.12
COMMAND_HORIZON = 2.0
"""The commanded motion is drawn as the path of the next this many seconds."""
TURN_ON_SPOT_SPEED = 0.02
"""Below this forward speed the command is drawn as a turn on the spot, m/s."""
TURN_ARC_RADIUS = 0.45
"""Radius of the arc that shows a turn on the spot, m (outside the robot's base)."""

_EMPTY_SEGMENTS = np.zeros((1, 2, 3), dtype=np.float32)
_ORIGIN_POINT = np.zeros((1, 3), dtype=np.float32)
_IDENTITY_WXYZ = np.array([[1.0, 0.0, 0.0, 0.0]], dtype=np.float32)
_UNIT_BOX = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
_CLEAR_PIXEL = np.zeros((1, 1, 4), dtype=np.uint8)


HUE_RAMP_CSS = "linear-gradient(90deg,#ff1a1a,#ffff1a,#1aff1a,#1affff,#1a1aff,#ff1aff)"
"""The legend's swatch of the match colours (a hue ramp, as match_colours makes)."""


def legend_html(items: Sequence[tuple[RGB | None, str]]) -> str:
    """A colour key: one small square and its text per item (None: the hue ramp
    of the match colours)."""
    rows = []
    for rgb, text in items:
        fill = HUE_RAMP_CSS if rgb is None else "rgb({},{},{})".format(*rgb)
        width = "1.6em" if rgb is None else "0.8em"
        rows.append(
            f'<span style="display:inline-block;width:{width};height:0.8em;'
            f"background:{fill};border:1px solid #888;margin-right:0.35em;"
            'vertical-align:middle"></span>'
            f"{html.escape(text)}"
        )
    return (
        '<div style="font-size:0.8em;opacity:0.85;padding:0 0.75em 0.5em 2.2em;'
        'line-height:1.5">' + "<br>".join(rows) + "</div>"
    )


def place(handle: viser.SceneNodeHandle, pose: SE2, z: float = 0.0) -> None:
    """Put a node at a floor pose (unchanged values are not resent)."""
    handle.position = (pose.x, pose.y, z)
    handle.wxyz = yaw_wxyz(pose.theta)


# --------------------------------------------------------------------------- resizable nodes


class Segments:
    """A line-segments node in one colour whose segment count changes; hidden while empty."""

    def __init__(self, scene: viser.SceneApi, name: str, colour: RGB, thickness: float) -> None:
        self.handle = scene.add_line_segments(
            name, _EMPTY_SEGMENTS, colour, thickness=thickness, visible=False
        )
        self.count = 0

    def set(self, segments: NDArray[np.floating]) -> None:
        seg = np.asarray(segments, dtype=np.float32).reshape(-1, 2, 3)
        self.count = len(seg)
        if self.count == 0:
            self.handle.visible = False
            return
        self.handle.points = seg
        self.handle.visible = True


class Points:
    """A point cloud whose point count changes; hidden while empty."""

    def __init__(self, scene: viser.SceneApi, name: str, colour: RGB, size: float) -> None:
        self.handle = scene.add_point_cloud(
            name,
            _ORIGIN_POINT,
            colors=colour,
            point_size=size,
            point_shape="circle",
            visible=False,
        )
        self.count = 0

    def set(self, points: NDArray[np.floating], colours: NDArray[np.uint8] | None = None) -> None:
        pts = np.asarray(points, dtype=np.float32).reshape(-1, 3)
        self.count = len(pts)
        if self.count == 0:
            self.handle.visible = False
            return
        # Inside the render tick's server.atomic(): the page applies both together.
        self.handle.points = pts
        if colours is not None:
            self.handle.colors = np.asarray(colours, dtype=np.uint8).reshape(-1, 3)
        self.handle.visible = True


class Boxes:
    """Boxes of one colour as one batched mesh of a unit box; hidden while empty."""

    def __init__(
        self, scene: viser.SceneApi, name: str, colour: RGB, opacity: float | None = None
    ) -> None:
        self.handle = scene.add_batched_meshes_simple(
            name,
            np.asarray(_UNIT_BOX.vertices, dtype=np.float32),
            np.asarray(_UNIT_BOX.faces, dtype=np.uint32),
            batched_wxyzs=_IDENTITY_WXYZ,
            batched_positions=_ORIGIN_POINT,
            batched_scales=np.ones((1, 3), dtype=np.float32),
            batched_colors=colour,
            opacity=opacity,
            flat_shading=True,
            lod="off",
            cast_shadow=False,
            receive_shadow=False,
            visible=False,
        )
        self.count = 0

    def set(
        self,
        centres: NDArray[np.floating],
        wxyzs: NDArray[np.floating],
        extents: NDArray[np.floating],
    ) -> None:
        c = np.asarray(centres, dtype=np.float32).reshape(-1, 3)
        self.count = len(c)
        if self.count == 0:
            self.handle.visible = False
            return
        self.handle.batched_positions = c
        self.handle.batched_wxyzs = np.asarray(wxyzs, dtype=np.float32).reshape(-1, 4)
        self.handle.batched_scales = np.asarray(extents, dtype=np.float32).reshape(-1, 3)
        self.handle.visible = True


class FloorImage:
    """An image lying on the floor that is re-sent only when its pixels changed."""

    def __init__(self, scene: viser.SceneApi, name: str, z: float) -> None:
        self._z = z
        self.handle = scene.add_image(
            name,
            _CLEAR_PIXEL,
            1.0,
            1.0,
            format="png",
            position=(0.0, 0.0, z),
            cast_shadow=False,
            receive_shadow=False,
            visible=False,
        )
        self._pixels: NDArray[np.uint8] | None = None
        self.sends = 0
        """Images encoded and sent so far."""
        self.bytes_sent = 0
        """PNG bytes sent so far."""

    def set(self, picture: GridPicture | None) -> None:
        if picture is None:
            self.handle.visible = False
            return
        h = self.handle
        h.render_width = picture.width
        h.render_height = picture.height
        h.position = (picture.center[0], picture.center[1], self._z)
        if self._pixels is None or not np.array_equal(self._pixels, picture.image):
            h.image = picture.image
            self._pixels = picture.image
            self.sends += 1
            self.bytes_sent += len(h._data)
        h.visible = True


# --------------------------------------------------------------------------- edges and matches


class MatchesLayer(StageLayer):
    """The current stereo pair's matched edges as 3D points (robot frame, placed
    at the robot's pose), each on a vertical line down to the floor."""

    name = "matches"
    label = "Edge matches (3D points)"
    stage = "matches"

    def __init__(self, image_width: int) -> None:
        super().__init__()
        self._width = image_width

    def create_content(self, scene: viser.SceneApi, root: str) -> None:
        self.pose = scene.add_frame(f"{root}/pose", show_axes=False)
        self.points = Points(scene, f"{root}/pose/points", (255, 255, 255), MATCH_POINT_SIZE)
        self.lines = scene.add_line_segments(
            f"{root}/pose/lines", _EMPTY_SEGMENTS, (200, 200, 200), thickness=0.008, visible=False
        )

    def draw(self, output: Any, snap: Snapshot, frame: DisplayFrame) -> None:
        place(self.pose, frame.robot)
        pts = np.asarray(output.points, dtype=np.float64).reshape(-1, 3)
        colours = match_colours(output.u_ref, self._width)
        self.points.set(pts, colours)
        if len(pts) == 0:
            self.lines.visible = False
            return
        foot = pts.copy()
        foot[:, 2] = 0.0
        self.lines.points = np.stack([foot, pts], axis=1).astype(np.float32)
        self.lines.colors = np.repeat(colours[:, None, :], 2, axis=1)
        self.lines.visible = True

    def legend_html(self) -> str:
        return legend_html(
            [(None, "colour of the image column, as the ticks on the camera images")]
        )


class EdgeOverlayLayer(PanelLayer):
    """Marks on the reference and right images: the averaged horizon band,
    every edge, marginal edges, and a coloured tick per matched pair."""

    name = "edges_on_images"
    label = "Edges and matches on the camera images"
    stage = "matches"

    def __init__(self, image_shape: tuple[int, int], band: int) -> None:
        super().__init__()
        self._height, self._width = image_shape
        self._band = band

    def annotators(self, snap: Snapshot) -> dict[str, Annotator]:
        m = snap.layers.get(self.stage)
        frames = snap.frames
        if m is None or frames is None or m.t != frames.t:
            return {}  # the marks must belong to the images shown
        colours = match_colours(m.u_ref, self._width)

        def marks(edges: Any, matched: Any, eliminated: Any) -> Annotator:
            band = band_rows(self._height, float(edges.row), self._band)
            positions = np.asarray(edges.positions, dtype=np.float64)
            marginal = positions[np.asarray(eliminated, dtype=np.intp)]

            def draw(img: NDArray[np.uint8]) -> None:
                draw_edge_marks(img, band, positions, matched, colours, marginal)

            return draw

        return {
            "ref": marks(m.left_edges, m.u_ref, m.eliminated_left),
            "right": marks(m.right_edges, m.u_right, m.eliminated_right),
        }

    def legend_html(self) -> str:
        return legend_html(
            [
                ((250, 215, 40), "averaged horizon band"),
                ((235, 235, 235), "edge"),
                ((240, 60, 60), "marginal edge (seen in one image only)"),
                (None, "matched pair: one colour in both images (and in 3D)"),
            ]
        )


# --------------------------------------------------------------------------- wall model


class SpinesLayer(StageLayer):
    """The wall model's spines: long lines on the floor through the walls (model frame)."""

    name = "wall_spines"
    label = "Wall spines (long lines)"
    stage = "walls"

    def create_content(self, scene: viser.SceneApi, root: str) -> None:
        self.lines = Segments(scene, f"{root}/lines", SPINE_RGB, SPINE_THICKNESS)

    def draw(self, output: Any, snap: Snapshot, frame: DisplayFrame) -> None:
        place(self.content, frame.world_from_odom)
        ends = np.asarray(output.spine_endpoints(), dtype=np.float64).reshape(-1, 2, 2)
        ends = ends[np.all(np.isfinite(ends), axis=(1, 2))]
        self.lines.set(segments_3d(extend_segments(ends, SPINE_EXTEND), SPINE_Z))


class LandmarksLayer(StageLayer):
    """The wall model's edge landmarks: vertical edges seen in several views,
    which correct the pose when seen again (points at the cameras' height,
    model frame)."""

    name = "edge_landmarks"
    label = "Edge landmarks (points)"
    stage = "walls"

    def __init__(self, height: float) -> None:
        super().__init__()
        self._z = height

    def create_content(self, scene: viser.SceneApi, root: str) -> None:
        self.points = Points(scene, f"{root}/points", LANDMARK_RGB, LANDMARK_POINT_SIZE)

    def draw(self, output: Any, snap: Snapshot, frame: DisplayFrame) -> None:
        place(self.content, frame.world_from_odom)
        p = np.asarray(output.landmarks, dtype=np.float64).reshape(-1, 2)
        self.points.set(np.column_stack([p, np.full(p.shape[0], self._z)]))


class WallsLayer(StageLayer):
    """Wall slabs, doors and other objects as boxes coloured by kind (model frame)."""

    name = "walls"
    label = "Walls and doors (boxes by kind)"
    stage = "walls"

    def create_content(self, scene: viser.SceneApi, root: str) -> None:
        self.boxes: dict[str, Boxes] = {}
        for kind in KINDS:
            opacity = OPEN_DOOR_OPACITY if kind == "open_door" else None
            self.boxes[kind] = Boxes(
                scene, f"{root}/{kind}", KIND_RGB.get(kind, (128, 128, 128)), opacity
            )

    def draw(self, output: Any, snap: Snapshot, frame: DisplayFrame) -> None:
        place(self.content, frame.world_from_odom)
        start = np.asarray(output.segment_start, dtype=np.float64).reshape(-1, 2)
        end = np.asarray(output.segment_end, dtype=np.float64).reshape(-1, 2)
        kind = np.asarray(output.segment_kind).reshape(-1)
        for k, name in enumerate(KINDS):
            sel = kind == k
            top = WALL_HEIGHT if name in ("wall", "other") else DOOR_HEIGHT
            self.boxes[name].set(*segment_boxes(start[sel], end[sel], SLAB_THICKNESS, 0.0, top))

    def legend_html(self) -> str:
        return legend_html(
            [(KIND_RGB.get(k, (128, 128, 128)), KIND_LABEL.get(k, k)) for k in KINDS]
        )


# --------------------------------------------------------------------------- free space


class ViewPolygonLayer(StageLayer):
    """The current view's free-space polygon, outlined just above the floor (model frame)."""

    name = "view_free_space"
    label = "Free space of the current view (outline)"
    stage = "free_space"

    def create_content(self, scene: viser.SceneApi, root: str) -> None:
        self.outline = Segments(scene, f"{root}/outline", VIEW_POLYGON_RGB, 0.025)

    def draw(self, output: Any, snap: Snapshot, frame: DisplayFrame) -> None:
        place(self.content, frame.world_from_odom)
        self.outline.set(polyline_segments(output.polygon, VIEW_POLYGON_Z, closed=True))


class FreeSpaceLayer(StageLayer):
    """The merged free space as a floor image (model frame), at the map rate."""

    name = "free_space"
    label = "Merged free space (floor image)"
    stage = "free_space"

    def __init__(self, period: float) -> None:
        super().__init__()
        self.period = period

    def create_content(self, scene: viser.SceneApi, root: str) -> None:
        self.image = FloorImage(scene, f"{root}/image", FREE_SPACE_Z)

    def draw(self, output: Any, snap: Snapshot, frame: DisplayFrame) -> None:
        place(self.content, frame.world_from_odom)
        low = getattr(output, "low", None)  # low obstacles in the floor band, when mapped
        classes = free_space_classes(output.seen, output.free, output.obstacle, low)
        self.image.set(
            grid_picture(classes, FREE_SPACE_PALETTE, output.origin, output.resolution, classes > 0)
        )

    def legend_html(self) -> str:
        def rgb(k: int) -> RGB:
            r, g, b = (int(v) for v in FREE_SPACE_PALETTE[k, :3])
            return (r, g, b)

        return legend_html(
            [
                (rgb(2), "merged free space"),
                (rgb(1), "seen free, shrunk since"),
                (rgb(3), "solid evidence"),
                (rgb(4), "low obstacle"),
            ]
        )


# --------------------------------------------------------------------------- planned move


def explore_step(snap: Snapshot) -> ExploreStep | None:
    """The exploration planner's step among the snapshot's layers, if published
    (under 'explore' or 'plan', or any name)."""
    for key in ("explore", "plan"):
        value = snap.layers.get(key)
        if isinstance(value, ExploreStep):
            return value
    for value in snap.layers.values():
        if isinstance(value, ExploreStep):
            return value
    return None


class PlanLayer(Layer):
    """The robot's planned move: the explore planner's path, goal, next waypoint
    and frontiers (model frame, when the planner's step is published), and the
    commanded motion of the next seconds (always)."""

    name = "plan"
    label = "Planned move (path, goal, frontiers; commanded motion)"

    def __init__(self) -> None:
        super().__init__()
        self._step: ExploreStep | None = None
        self._command: tuple[float, float] | None = None

    def create(self, scene: viser.SceneApi, root: str) -> None:
        self.model = scene.add_frame(f"{root}/model", show_axes=False, visible=False)
        self.path = Segments(scene, f"{root}/model/path", PATH_RGB, 0.04)
        self.goal = scene.add_frame(f"{root}/model/goal", show_axes=False, visible=False)
        scene.add_line_segments(
            f"{root}/model/goal/ring", ring_segments(0.25, PLAN_Z), GOAL_RGB, thickness=0.04
        )
        self.waypoint = scene.add_frame(f"{root}/model/waypoint", show_axes=False, visible=False)
        scene.add_line_segments(
            f"{root}/model/waypoint/ring",
            ring_segments(0.12, PLAN_Z, 20),
            WAYPOINT_RGB,
            thickness=0.03,
        )
        self.frontiers = Points(scene, f"{root}/model/frontiers", FRONTIER_RGB, FRONTIER_POINT_SIZE)
        self.command_pose = scene.add_frame(f"{root}/command", show_axes=False)
        self.command = Segments(scene, f"{root}/command/arc", COMMAND_RGB, 0.03)

    def update(self, snap: Snapshot, frame: DisplayFrame) -> None:
        step = explore_step(snap)
        if step is None:
            self.model.visible = False
            self._step = None
        elif step is not self._step:
            self._draw_step(step, frame)
            self._step = step
        cmd = snap.command
        place(self.command_pose, frame.robot)
        key = (cmd.v, cmd.w)
        if key != self._command:
            self._command = key
            if cmd.is_stop:
                self.command.set(np.zeros((0, 2, 3)))
            elif abs(cmd.v) < TURN_ON_SPOT_SPEED:
                arc = turn_arc(cmd.w, COMMAND_HORIZON, TURN_ARC_RADIUS)
                self.command.set(polyline_segments(arc, PLAN_Z, closed=False))
            else:
                arc = command_arc(cmd.v, cmd.w, COMMAND_HORIZON)
                self.command.set(polyline_segments(arc, PLAN_Z, closed=False))

    def _draw_step(self, step: ExploreStep, frame: DisplayFrame) -> None:
        place(self.model, frame.world_from_odom)
        self.path.set(polyline_segments(np.asarray(step.path).reshape(-1, 2), PLAN_Z, False))
        for node, xy in ((self.goal, step.goal), (self.waypoint, step.waypoint)):
            if xy is None:
                node.visible = False
            else:
                node.position = (float(xy[0]), float(xy[1]), 0.0)
                node.visible = True
        f = np.asarray(step.frontiers, dtype=np.float64).reshape(-1, 2)
        self.frontiers.set(np.column_stack([f, np.full(len(f), PLAN_Z)]))
        self.model.visible = True

    def legend_html(self) -> str:
        return legend_html(
            [
                (PATH_RGB, "planned path and goal"),
                (WAYPOINT_RGB, "end of the current move"),
                (FRONTIER_RGB, "frontiers to unexplored space"),
                (COMMAND_RGB, f"commanded motion, next {COMMAND_HORIZON:g} s"),
            ]
        )


# --------------------------------------------------------------------------- dense stereo, grid


class OccupancyLayer(StageLayer):
    """The occupancy grid as a floor image (grid frame), at the map rate."""

    name = "occupancy"
    label = "Occupancy grid (floor image)"
    stage = "grid"

    def __init__(self, period: float) -> None:
        super().__init__()
        self.period = period

    def create_content(self, scene: viser.SceneApi, root: str) -> None:
        self.image = FloorImage(scene, f"{root}/image", OCCUPANCY_Z)

    def draw(self, output: Any, snap: Snapshot, frame: DisplayFrame) -> None:
        place(self.content, frame.world_from_odom)
        classes = occupancy_classes(output.free, output.occupied)
        self.image.set(
            grid_picture(classes, OCCUPANCY_PALETTE, output.origin, output.resolution, classes > 0)
        )

    def legend_html(self) -> str:
        return legend_html(
            [(OCC_FREE_RGB, "free"), (OCC_UNKNOWN_RGB, "unknown"), (OCC_OCCUPIED_RGB, "occupied")]
        )


class RadialLayer(StageLayer):
    """The radial map's obstacle points at their estimated heights (robot frame,
    placed at the robot's pose)."""

    name = "radial"
    label = "Radial map (obstacle points)"
    stage = "radial"

    def create_content(self, scene: viser.SceneApi, root: str) -> None:
        self.pose = scene.add_frame(f"{root}/pose", show_axes=False)
        self.points = Points(scene, f"{root}/pose/points", RADIAL_RGB, RADIAL_POINT_SIZE)

    def draw(self, output: Any, snap: Snapshot, frame: DisplayFrame) -> None:
        place(self.pose, frame.robot)
        xy = np.asarray(output.points, dtype=np.float64).reshape(-1, 2)
        z = np.maximum(np.asarray(output.heights, dtype=np.float64).reshape(-1), 0.02)
        if len(z) != len(xy):
            z = np.full(len(xy), 0.02)
        self.points.set(np.column_stack([xy, z]))


class DisparityLayer(PanelLayer):
    """The current disparity image in the camera column (colour-mapped, invalid black)."""

    name = "disparity"
    label = "Disparity image (camera column)"
    stage = "disparity"

    def __init__(
        self, shape: tuple[int, int], max_disparity: float, *, scale: float, jpeg_quality: int
    ) -> None:
        super().__init__()
        self._shape = shape
        self._max = max_disparity
        self._scale = scale
        self._quality = jpeg_quality
        self._t: float | None = None
        self.image: viser.GuiImageHandle | None = None
        self.updates = 0

    def attach_gui(self, gui: viser.GuiApi, order: float | None) -> None:
        self.image = gui.add_image(
            as_rgb(None, self._shape, self._scale, "waiting for disparity"),
            label="Disparity (near red, far blue, none black)",
            format="jpeg",
            jpeg_quality=self._quality,
            order=order,
            visible=self.visible,
        )

    def on_visible(self, visible: bool) -> None:
        if self.image is not None:
            self.image.visible = visible

    def update_panel(self, snap: Snapshot) -> bool:
        d = snap.layers.get(self.stage)
        if d is None or self.image is None or d.t == self._t:
            return False
        self._t = d.t
        rgb = disparity_rgb(d.disparity, d.valid, self._max)
        if self._scale != 1.0:
            h, w = rgb.shape[:2]
            size = (max(1, round(w * self._scale)), max(1, round(h * self._scale)))
            rgb = cv2.resize(rgb, size, interpolation=cv2.INTER_NEAREST)
        self.image.image = rgb
        self.updates += 1
        return True


# --------------------------------------------------------------------------- the set


def stage_layers(config: Config, rig: Rig, stages: Sequence[str]) -> list[Layer]:
    """The layers of the stages the pipeline runs (``stages``: its layer names),
    in drawing order, and the planned move."""
    k = rig.stereo.intrinsics
    shape = (k.height, k.width)
    map_period = 1.0 / config.server.map_hz
    have = set(stages)
    layers: list[Layer] = []
    if "grid" in have:
        layers.append(OccupancyLayer(map_period))
    if "free_space" in have:
        layers += [FreeSpaceLayer(map_period), ViewPolygonLayer()]
    if "walls" in have:
        layers += [SpinesLayer(), WallsLayer(), LandmarksLayer(rig.stereo.reference.mount.z)]
    if "matches" in have:
        layers.append(MatchesLayer(k.width))
    if "radial" in have:
        layers.append(RadialLayer())
    layers.append(PlanLayer())
    if "matches" in have:
        layers.append(EdgeOverlayLayer(shape, config.perception.edges.band_rows))
    if "disparity" in have:
        layers.append(
            DisparityLayer(
                shape,
                float(config.perception.dense_stereo.num_disparities),
                scale=config.server.image_scale,
                jpeg_quality=config.server.jpeg_quality,
            )
        )
    return layers
