"""Scene layers: each draws one thing in the 3D view and is switched by one checkbox.

A layer creates its scene handles ONCE, under its own root node
``/<name>``, and afterwards only updates them from the newest Snapshot
(``handle.position``, ``.wxyz``, ``.points``, ``.image``...). It never
removes and re-adds nodes per frame and never invents a new node name per
frame: viser keeps every created node in its replay buffer for new clients.

A stage's drawing is a :class:`StageLayer` subclass that reads
``snapshot.layers[stage]`` (the stage layers live in ``app.stage_layers``);
a :class:`PanelLayer` draws into the camera column instead of the scene
(marks on the camera images, the disparity image). The registry gives
every layer one checkbox, and a legend where the layer has one.
"""

from __future__ import annotations

import abc
import math
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser
from numpy.typing import NDArray

from app.scene import MeshPart, map_floor_image, map_wall_mesh, robot_parts, world_parts
from robot.core.camera import Rig
from robot.core.config import BodyConfig
from robot.core.geometry import SE2
from robot.core.messages import Trajectory
from robot.runtime.snapshot import Snapshot
from robot.sim.world import World

ODOM_RGB = (40, 110, 230)
TRUTH_RGB = (240, 140, 20)
HOME_SET_RGB = (40, 190, 120)
FRUSTUM_RGB = (240, 200, 40)
LINE_THICKNESS = 0.03
"""Trajectory line thickness, m (world units)."""
LINE_Z = 0.02
"""Height of drawn trajectories above the floor, m."""


def yaw_wxyz(theta: float) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of a rotation by ``theta`` about +z."""
    return (math.cos(theta / 2.0), 0.0, 0.0, math.sin(theta / 2.0))


def matrix_wxyz(r: NDArray[np.float64]) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of a 3x3 rotation matrix."""
    return tuple(float(v) for v in viser.transforms.SO3.from_matrix(r).wxyz)  # type: ignore[return-value]


@dataclass(frozen=True)
class DisplayFrame:
    """Where things go in the scene, whose frame is the world frame.

    On hardware there is no world: the scene frame is the odometry frame.
    """

    world_from_odom: SE2
    """Pose of the odometry frame in the scene."""
    robot: SE2
    """Where the robot model is drawn: the true pose when the simulator
    offers one, else the odometry pose."""
    odom_robot: SE2
    """The odometry estimate of the robot pose, in the scene frame."""


class FrameTracker:
    """Derives the :class:`DisplayFrame` of each snapshot.

    The odometry frame is tied to the world once, at the first snapshot that
    carries a true pose (``truth * odom^-1``): the simulator's odometry starts
    where the robot truly stands, but it need not start at the origin.
    """

    def __init__(self) -> None:
        self._world_from_odom: SE2 | None = None

    def reset(self) -> None:
        self._world_from_odom = None

    def frame(self, snap: Snapshot) -> DisplayFrame:
        odom = snap.base.odom
        if self._world_from_odom is None and snap.truth_pose is not None:
            self._world_from_odom = snap.truth_pose @ odom.inverse()
        w_o = self._world_from_odom if self._world_from_odom is not None else SE2()
        odom_world = w_o @ odom
        robot = snap.truth_pose if snap.truth_pose is not None else odom_world
        return DisplayFrame(world_from_odom=w_o, robot=robot, odom_robot=odom_world)


def _add_part(scene: viser.SceneApi, root: str, part: MeshPart) -> viser.MeshHandle:
    return scene.add_mesh_simple(
        f"{root}/{part.name}",
        np.asarray(part.mesh.vertices, dtype=np.float32),
        np.asarray(part.mesh.faces, dtype=np.uint32),
        color=part.color,
        flat_shading=part.flat,
        opacity=part.opacity,
        side="double" if part.opacity is not None else "front",
        # The floor slab casting onto itself gives shadow acne.
        cast_shadow=not part.name.startswith("floor/"),
    )


class Layer(abc.ABC):
    """One switchable thing in the 3D view."""

    name: str
    """Scene root node is ``/<name>``; also the registry key."""
    label: str
    """Text of the layer's checkbox."""
    visible_by_default: bool = True

    def __init__(self) -> None:
        self._root: viser.FrameHandle | None = None

    def attach(self, scene: viser.SceneApi) -> None:
        """Create the root node and every handle of the layer (once)."""
        if self._root is not None:
            raise RuntimeError(f"layer '{self.name}' is already attached")
        self._root = scene.add_frame(
            f"/{self.name}", show_axes=False, visible=self.visible_by_default
        )
        self.create(scene, f"/{self.name}")

    @property
    def root(self) -> viser.FrameHandle:
        if self._root is None:
            raise RuntimeError(f"layer '{self.name}' is not attached")
        return self._root

    @property
    def visible(self) -> bool:
        return bool(self.root.visible)

    @visible.setter
    def visible(self, value: bool) -> None:
        self.root.visible = bool(value)

    @abc.abstractmethod
    def create(self, scene: viser.SceneApi, root: str) -> None:
        """Add the layer's scene nodes under ``root``."""

    def update(self, snap: Snapshot, frame: DisplayFrame) -> None:
        """Move or refill the existing handles from ``snap`` (default: static layer)."""
        del snap, frame

    def legend_html(self) -> str | None:
        """HTML shown under the layer's checkbox (colour key), or None."""
        return None


class StageLayer(Layer):
    """A layer that draws one pipeline stage's output (``snapshot.layers[stage]``).

    Subclasses set ``stage`` and implement :meth:`draw`; while the stage has
    produced nothing the layer's content is hidden. A new output is drawn
    once; with ``period`` > 0 (heavy layers: floor images) at most once per
    ``period`` seconds of robot time, the newest output when it is due.
    """

    stage: str
    """Key of the stage output in ``Snapshot.layers``."""
    period: float = 0.0
    """Least robot time between two draws, s (0: every new output)."""

    def __init__(self) -> None:
        super().__init__()
        self._last: Any = None
        self._drawn_t: float | None = None
        self._content: viser.FrameHandle | None = None
        self.draw_count = 0
        """Outputs drawn so far (for tests and figures)."""

    def attach(self, scene: viser.SceneApi) -> None:
        super().attach(scene)
        self._content = scene.add_frame(f"/{self.name}/content", show_axes=False, visible=False)
        self.create_content(scene, f"/{self.name}/content")

    @property
    def content(self) -> viser.FrameHandle:
        """The node holding everything the layer draws (hidden without output)."""
        if self._content is None:
            raise RuntimeError(f"layer '{self.name}' is not attached")
        return self._content

    def create(self, scene: viser.SceneApi, root: str) -> None:
        del scene, root

    @abc.abstractmethod
    def create_content(self, scene: viser.SceneApi, root: str) -> None:
        """Add the (initially empty) handles that :meth:`draw` fills."""

    @abc.abstractmethod
    def draw(self, output: Any, snap: Snapshot, frame: DisplayFrame) -> None:
        """Update the handles from the stage's output message."""

    def output(self, snap: Snapshot) -> Any:
        """The stage's output in ``snap`` (None when there is none)."""
        return snap.layers.get(self.stage)

    def update(self, snap: Snapshot, frame: DisplayFrame) -> None:
        output = self.output(snap)
        content = self.content
        if output is None:
            content.visible = False
            return
        # A heavy layer drawn recently waits: the newest output goes out when due.
        due = self._drawn_t is None or not (0.0 <= snap.t - self._drawn_t < self.period)
        if output is not self._last and due:
            self.draw(output, snap, frame)
            self._last = output
            self._drawn_t = snap.t
            self.draw_count += 1
        content.visible = self._last is not None


Annotator = Callable[[NDArray[np.uint8]], None]
"""Draws into an (H, W, 3) RGB copy of a camera image, in place."""


class PanelLayer(Layer):
    """A switchable drawing in the camera column instead of the 3D scene.

    It has no scene node. The page calls :meth:`attach_gui` once inside the
    camera column, :meth:`annotators` whenever it sends a new set of camera
    images, and :meth:`update_panel` at the image rate.
    """

    def __init__(self) -> None:
        super().__init__()
        self._shown = self.visible_by_default
        self._attached = False

    def attach(self, scene: viser.SceneApi) -> None:
        del scene
        if self._attached:
            raise RuntimeError(f"layer '{self.name}' is already attached")
        self._attached = True

    def create(self, scene: viser.SceneApi, root: str) -> None:
        del scene, root

    @property
    def root(self) -> viser.FrameHandle:
        raise RuntimeError(f"layer '{self.name}' draws in the panel, it has no scene node")

    @property
    def visible(self) -> bool:
        return self._shown

    @visible.setter
    def visible(self, value: bool) -> None:
        self._shown = bool(value)
        self.on_visible(self._shown)

    def on_visible(self, visible: bool) -> None:
        """Show or hide the layer's GUI elements (default: nothing to do)."""
        del visible

    def attach_gui(self, gui: viser.GuiApi, order: float | None) -> None:
        """Add the layer's GUI elements (default: none) at ``order``."""
        del gui, order

    def annotators(self, snap: Snapshot) -> dict[str, Annotator]:
        """Drawings onto the camera images of ``snap.frames``, by image key."""
        del snap
        return {}

    def update_panel(self, snap: Snapshot) -> bool:
        """Refresh the layer's GUI elements; True when something was sent."""
        del snap
        return False


# --------------------------------------------------------------------------- built-in layers


class WorldLayer(Layer):
    """The simulator's ground truth: the building as the world file describes it."""

    name = "sim_truth"
    label = "Simulator ground truth (world file)"

    def __init__(self, world: World) -> None:
        super().__init__()
        self._world = world
        self.node_count = 0
        """Number of scene nodes the building needed (for tests and figures)."""
        self.triangle_count = 0

    def create(self, scene: viser.SceneApi, root: str) -> None:
        world = self._world
        parts = world_parts(world)
        if world.solid is not None:
            floor = map_floor_image(world.solid)
            scene.add_image(
                f"{root}/map_floor",
                floor.image,
                floor.width,
                floor.height,
                format="png",
                position=floor.center,
                wxyz=yaw_wxyz(floor.yaw),
                cast_shadow=False,
                receive_shadow=False,
            )
            self.node_count += 1
            mesh = map_wall_mesh(world.solid, world.ceiling_height)
            if mesh is not None:
                parts.append(MeshPart("map_walls/0", mesh, world.solid_surface.rgb, True))
        for part in parts:
            _add_part(scene, root, part)
            self.triangle_count += len(part.mesh.faces)
        self.node_count += len(parts)
        xmin, ymin, xmax, ymax = world.bounds()
        scene.add_label(
            f"{root}/label",
            f"Simulator ground truth: {world.name}",
            position=(xmin, ymax, world.ceiling_height + 0.3),
            anchor="bottom-left",
        )


class GridLayer(Layer):
    """A 1 m floor grid, for scale."""

    name = "grid"
    label = "Floor grid (1 m)"

    def __init__(self, bounds: tuple[float, float, float, float], visible: bool) -> None:
        super().__init__()
        self._bounds = bounds
        self.visible_by_default = visible

    def create(self, scene: viser.SceneApi, root: str) -> None:
        xmin, ymin, xmax, ymax = self._bounds
        w = math.ceil(xmax - xmin) + 2.0
        h = math.ceil(ymax - ymin) + 2.0
        scene.add_grid(
            f"{root}/lines",
            width=w,
            height=h,
            cell_size=1.0,
            section_size=5.0,
            position=((xmin + xmax) / 2.0, (ymin + ymax) / 2.0, 0.003),
        )


class RobotLayer(Layer):
    """The robot model (base, mast, camera head, heading marker) and its view."""

    name = "robot"
    label = "Robot"

    def __init__(self, body: BodyConfig, rig: Rig) -> None:
        super().__init__()
        self._body = body
        self._rig = rig
        self._pose: SE2 | None = None

    def create(self, scene: viser.SceneApi, root: str) -> None:
        for part in robot_parts(self._body, self._rig):
            _add_part(scene, root, part)
        ref = self._rig.stereo.reference
        k = ref.intrinsics
        vfov = 2.0 * math.atan2(k.height / 2.0, k.fy)
        scene.add_camera_frustum(
            f"{root}/view",
            fov=vfov,
            aspect=k.width / k.height,
            scale=0.35,
            color=FRUSTUM_RGB,
            position=tuple(ref.mount.position),
            wxyz=matrix_wxyz(ref.mount.rotation()),
            thickness=0.01,
        )

    def update(self, snap: Snapshot, frame: DisplayFrame) -> None:
        pose = frame.robot
        if pose == self._pose:
            return
        self._pose = pose
        self.root.position = (pose.x, pose.y, 0.0)
        self.root.wxyz = yaw_wxyz(pose.theta)


def _circle_segments(radius: float, n: int = 40) -> NDArray[np.float32]:
    a = np.linspace(0.0, 2.0 * math.pi, n + 1)
    p = np.stack([radius * np.cos(a), radius * np.sin(a), np.full_like(a, LINE_Z)], axis=-1)
    heading = np.array([[[0.0, 0.0, LINE_Z], [radius * 1.3, 0.0, LINE_Z]]])
    return np.concatenate([np.stack([p[:-1], p[1:]], axis=1), heading]).astype(np.float32)


def trajectory_segments(traj: Trajectory) -> NDArray[np.float32]:
    """Line segments (N-1, 2, 3) through the trajectory points at LINE_Z.

    A single point (or none) gives one degenerate segment, so that the scene
    node keeps a valid shape.
    """
    xy = np.asarray(traj.xy, dtype=np.float32).reshape(-1, 2)
    if len(xy) == 0:
        xy = np.zeros((1, 2), dtype=np.float32)
    if len(xy) == 1:
        xy = np.concatenate([xy, xy])
    p = np.concatenate([xy, np.full((len(xy), 1), LINE_Z, dtype=np.float32)], axis=1)
    return np.stack([p[:-1], p[1:]], axis=1)


class TrajectoryLayer(Layer):
    """Where the robot went: by odometry (blue) and, in the simulator, truly (orange).

    The odometry line and a ring at the current odometry pose hang under a
    node placed at the odometry frame, so the points go in unchanged.
    """

    name = "trajectory"
    label = "Trajectory (odometry blue, true orange)"

    def __init__(self, radius: float) -> None:
        super().__init__()
        self._radius = radius
        self._odom_key: tuple[int, float, float] | None = None
        self._truth_key: tuple[int, float, float] | None = None
        self._odom_frame_pose: SE2 | None = None
        self._odom_pose: SE2 | None = None

    def create(self, scene: viser.SceneApi, root: str) -> None:
        empty = trajectory_segments(Trajectory())
        self._odom_frame = scene.add_frame(f"{root}/odom", show_axes=False)
        self._odom = scene.add_line_segments(
            f"{root}/odom/path", empty, ODOM_RGB, thickness=LINE_THICKNESS
        )
        self._odom_ring = scene.add_frame(f"{root}/odom/pose", show_axes=False)
        scene.add_line_segments(
            f"{root}/odom/pose/ring", _circle_segments(self._radius), ODOM_RGB, thickness=0.015
        )
        self._truth = scene.add_line_segments(
            f"{root}/truth", empty, TRUTH_RGB, thickness=LINE_THICKNESS, visible=False
        )

    @staticmethod
    def _key(traj: Trajectory) -> tuple[int, float, float]:
        n = len(traj.xy)
        if n == 0:
            return (0, 0.0, 0.0)
        return (n, float(traj.xy[-1, 0]), float(traj.xy[-1, 1]))

    def update(self, snap: Snapshot, frame: DisplayFrame) -> None:
        if frame.world_from_odom != self._odom_frame_pose:
            w = frame.world_from_odom
            self._odom_frame.position = (w.x, w.y, 0.0)
            self._odom_frame.wxyz = yaw_wxyz(w.theta)
            self._odom_frame_pose = w
        odom = snap.base.odom
        if odom != self._odom_pose:
            self._odom_ring.position = (odom.x, odom.y, 0.0)
            self._odom_ring.wxyz = yaw_wxyz(odom.theta)
            self._odom_pose = odom
        key = self._key(snap.trajectory)
        if key != self._odom_key:
            self._odom.points = trajectory_segments(snap.trajectory)
            self._odom_key = key
        truth = snap.truth_trajectory
        if truth is not None:
            key = self._key(truth)
            if key != self._truth_key:
                self._truth.points = trajectory_segments(truth)
                self._truth.visible = True
                self._truth_key = key


class HomeLayer(Layer):
    """The home base the operator set ('Set home base'), odometry frame."""

    name = "home"
    label = "Home base (as set)"

    def __init__(self) -> None:
        super().__init__()
        self._home: SE2 | None = None
        self._shown = False

    def create(self, scene: viser.SceneApi, root: str) -> None:
        self._marker = scene.add_frame(f"{root}/marker", show_axes=False, visible=False)
        ring = _circle_segments(0.45, 48)
        scene.add_line_segments(f"{root}/marker/ring", ring, HOME_SET_RGB, thickness=0.04)
        scene.add_label(
            f"{root}/marker/label", "home", position=(0.0, 0.0, 0.3), anchor="bottom-center"
        )

    def update(self, snap: Snapshot, frame: DisplayFrame) -> None:
        if snap.home is None:
            if self._shown:
                self._marker.visible = False
                self._shown = False
            return
        if snap.home != self._home or not self._shown:
            pose = frame.world_from_odom @ snap.home
            self._marker.position = (pose.x, pose.y, 0.0)
            self._marker.wxyz = yaw_wxyz(pose.theta)
            self._marker.visible = True
            self._home = snap.home
            self._shown = True


# --------------------------------------------------------------------------- registry


class LayerRegistry:
    """The layers of one page, in drawing order, each with one checkbox."""

    def __init__(self, scene: viser.SceneApi) -> None:
        self._scene = scene
        self._layers: dict[str, Layer] = {}
        self._frames = FrameTracker()
        self._last_frame: DisplayFrame | None = None
        self.checkboxes: dict[str, viser.GuiCheckboxHandle] = {}
        self.legends: dict[str, viser.GuiHtmlHandle] = {}
        self.layer_ms: dict[str, float] = {}
        """Wall-clock time spent updating each layer so far, ms (figures only)."""

    def add(self, layer: Layer) -> Layer:
        """Attach ``layer`` (creates its handles) and register it."""
        if layer.name in self._layers:
            raise ValueError(f"LayerRegistry: duplicate layer name '{layer.name}'")
        layer.attach(self._scene)
        self._layers[layer.name] = layer
        return layer

    def __getitem__(self, name: str) -> Layer:
        return self._layers[name]

    def __contains__(self, name: object) -> bool:
        return name in self._layers

    def __iter__(self) -> Iterator[Layer]:
        return iter(self._layers.values())

    def add_checkboxes(self, gui: viser.GuiApi) -> None:
        """One checkbox per layer (and its legend) in the current GUI container
        (shared by all pages)."""
        for layer in self._layers.values():
            box = gui.add_checkbox(layer.label, initial_value=layer.visible)

            def toggle(
                event: viser.GuiEvent[viser.GuiCheckboxHandle], layer: Layer = layer
            ) -> None:
                layer.visible = bool(event.target.value)

            box.on_update(toggle)
            self.checkboxes[layer.name] = box
            legend = layer.legend_html()
            if legend:
                self.legends[layer.name] = gui.add_html(legend)

    def panel_layers(self) -> list[PanelLayer]:
        return [layer for layer in self._layers.values() if isinstance(layer, PanelLayer)]

    def attach_gui(self, gui: viser.GuiApi, order: float | None = None) -> None:
        """Let the panel layers add their GUI elements (inside the camera column)."""
        for i, layer in enumerate(self.panel_layers()):
            layer.attach_gui(gui, None if order is None else order + 0.01 * i)

    def annotators(self, snap: Snapshot) -> dict[str, list[Annotator]]:
        """The visible panel layers' drawings onto the camera images, by image key."""
        out: dict[str, list[Annotator]] = {}
        for layer in self.panel_layers():
            if layer.visible:
                for key, fn in layer.annotators(snap).items():
                    out.setdefault(key, []).append(fn)
        return out

    def update_panels(self, snap: Snapshot) -> bool:
        """Refresh the visible panel layers; True when one sent something."""
        sent = False
        for layer in self.panel_layers():
            if layer.visible:
                sent = layer.update_panel(snap) or sent
        return sent

    @property
    def last_frame(self) -> DisplayFrame | None:
        """The display frame of the last snapshot drawn."""
        return self._last_frame

    def update(self, snap: Snapshot) -> DisplayFrame:
        """Update every visible layer from ``snap``; hidden layers catch up when shown.

        At most one heavy layer (a floor image, ``StageLayer.period`` > 0) draws
        per update: the others are still due and draw on the next ones, so two
        PNGs are never encoded in the same render tick.
        """
        frame = self._frames.frame(snap)
        self._last_frame = frame
        heavy_drawn = False
        for layer in self._layers.values():
            if layer.visible:
                heavy = isinstance(layer, StageLayer) and layer.period > 0
                if heavy and heavy_drawn:
                    continue
                start = time.perf_counter()
                before = layer.draw_count if heavy else 0
                layer.update(snap, frame)
                if heavy and layer.draw_count != before:
                    heavy_drawn = True
                ms = (time.perf_counter() - start) * 1000.0
                self.layer_ms[layer.name] = self.layer_ms.get(layer.name, 0.0) + ms
        return frame


def default_layers(
    world: World | None, body: BodyConfig, rig: Rig, extra: Sequence[Layer] = ()
) -> list[Layer]:
    """The layers of the page, in order: ground truth, grid, trajectory,
    home, robot, then the stage layers in ``extra``."""
    layers: list[Layer] = []
    if world is not None:
        layers.append(WorldLayer(world))
        bounds = world.bounds()
    else:
        bounds = (-10.0, -10.0, 10.0, 10.0)
    layers.append(GridLayer(bounds, visible=world is None))
    layers += [TrajectoryLayer(body.radius), HomeLayer(), RobotLayer(body, rig)]
    layers += list(extra)
    return layers
