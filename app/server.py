"""The web application: a Viser server showing one Robot and taking its commands.

Threads: viser runs its own asyncio thread and calls GUI callbacks in a
thread pool (they only put commands on the robot's queue); the robot loop
runs in the PacedRunner's thread; this module adds ONE render thread that,
at ``rates.ui_hz``, takes ``robot.latest()`` and updates existing handles
(scene nodes inside a short ``server.atomic()``, then the panels).
"""

from __future__ import annotations

import secrets
import signal
import socket
import sys
import threading
import time
import traceback
from dataclasses import dataclass
from types import FrameType

import viser
import viser._messages as viser_messages

from app.controls import AccessControl, EStopControls
from app.layers import Layer, LayerRegistry, default_layers
from app.panels import CameraPanel, CameraView, events_markdown, status_markdown
from app.progress import ExploreProgress
from app.stage_layers import stage_layers
from robot.core.config import Config
from robot.core.geometry import SE2
from robot.runtime.build import Assembly
from robot.runtime.loop import PacedRunner
from robot.runtime.snapshot import Snapshot

PAGE_TITLE = "Servebot"
CAMERA_BACK = 2.5
"""The first view of the page looks down at the robot's start from this far behind, m."""
CAMERA_UP = 9.0
"""... and from this high (steep enough to see over the walls of a corridor), m."""
CAMERA_PANEL_WIDTH = 280.0
"""Width of the camera image column, pixels."""


@dataclass
class RenderStats:
    """What the render thread did (for tests and the lead's figures)."""

    ticks: int = 0
    """Render ticks that drew a new snapshot."""
    image_updates: int = 0
    """Sensor sets sent to the page."""
    total_ms: float = 0.0
    """Time spent drawing, ms (wall clock; figures only, never asserted)."""
    max_ms: float = 0.0
    last_seq: int = -1
    """Snapshot sequence number drawn last."""
    errors: int = 0
    panel_updates: int = 0
    """Panel-layer refreshes sent (the disparity image)."""


def _no_share_url(verbose: bool = True) -> None:
    """Stands in for ``ViserServer.request_share_url``: this app opens no tunnels."""
    del verbose


def disable_share_url(server: viser.ViserServer) -> None:
    """Make sure no page (and no code) can open a public share tunnel.

    Viser answers a client's ShareUrlRequest message by calling
    ``server.request_share_url()``, which opens a tunnel through a public
    relay that anyone with the link can use. The message handlers are
    replaced by no-ops and the method by one that refuses.
    """
    ws = server._websock_server  # viser 1.1 keeps the handler table here
    for message_cls in (viser_messages.ShareUrlRequest, viser_messages.ShareUrlDisconnect):
        if message_cls in ws._incoming_handlers:
            ws.unregister_handler(message_cls)
    ws.register_handler(viser_messages.ShareUrlRequest, lambda client_id, message: None)
    server.request_share_url = _no_share_url  # type: ignore[method-assign]


class RobotApp:
    """The page of one robot: 3D scene, panels, controls, access control."""

    def __init__(
        self,
        assembly: Assembly,
        *,
        host: str,
        port: int,
        token: str,
        layers: list[Layer] | None = None,
    ) -> None:
        if not token:
            raise ValueError("RobotApp: the control token must not be empty")
        self._assembly = assembly
        self._config: Config = assembly.config
        self._host = host
        self._requested_port = port
        self._token = token
        self._extra_layers = layers
        self._server: viser.ViserServer | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._problem = ""
        self._display_problem = ""
        self._status_text = ""
        self._events_text = ""
        self.stats = RenderStats()
        self.layers: LayerRegistry | None = None
        self.access: AccessControl | None = None
        self.estop: EStopControls | None = None
        self.cameras: CameraPanel | None = None
        self.status: viser.GuiMarkdownHandle | None = None
        self.events: viser.GuiMarkdownHandle | None = None
        self.progress: ExploreProgress | None = None

    # ------------------------------------------------------------------ properties

    @property
    def server(self) -> viser.ViserServer:
        if self._server is None:
            raise RuntimeError("RobotApp is not started")
        return self._server

    @property
    def port(self) -> int:
        """The port actually served (viser moves on when the asked one is busy)."""
        return self.server.get_port()

    @property
    def url(self) -> str:
        host = self._host
        if host in ("0.0.0.0", "::", ""):
            host = "localhost"
        if ":" in host:
            host = f"[{host}]"
        return f"http://{host}:{self.port}"

    @property
    def token(self) -> str:
        return self._token

    def report_problem(self, text: str) -> None:
        """Show a problem (e.g. the robot loop died) at the top of the status panel."""
        self._problem = text

    def _problems(self) -> str:
        return "; ".join(p for p in (self._problem, self._display_problem) if p)

    # ------------------------------------------------------------------ lifecycle

    def start(self) -> None:
        """Start the server, build the scene and GUI, start the render thread."""
        if self._server is not None:
            raise RuntimeError("RobotApp already started")
        server = viser.ViserServer(
            host=self._host, port=self._requested_port, label=PAGE_TITLE, verbose=False
        )
        self._server = server
        disable_share_url(server)
        cfg = self._config
        # The reachable floor (coverage in the status panel) is computed once.
        self.progress = ExploreProgress(
            self._assembly.world,
            cfg.body.radius,
            cfg.mapping.free_space.resolution,
            cfg.body.height,
        )
        server.gui.configure_theme(show_share_button=False, brand_color=(40, 110, 230))
        self._build_scene(server)
        self._build_gui(server)
        assert self.access is not None
        server.on_client_connect(self.access.on_connect)
        server.on_client_disconnect(self.access.on_disconnect)
        self._stop.clear()
        self._thread = threading.Thread(target=self._render_loop, name="app-render", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the render thread and the server (the robot runner is the caller's)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        if self._server is not None:
            self._server.stop()

    # ------------------------------------------------------------------ building

    def _build_scene(self, server: viser.ViserServer) -> None:
        a = self._assembly
        self.layers = LayerRegistry(server.scene)
        extra = stage_layers(self._config, a.rig, a.robot.pipeline.stage_names)
        extra += list(self._extra_layers or ())
        for layer in default_layers(a.world, self._config.body, a.rig, extra=extra):
            self.layers.add(layer)
        # Start the view behind and above the robot's start, looking at it.
        start = a.world.start if a.world is not None else SE2()
        back = start.apply([-CAMERA_BACK, 0.0])
        server.initial_camera.look_at = (start.x, start.y, 0.5)
        server.initial_camera.position = (float(back[0]), float(back[1]), CAMERA_UP)
        server.initial_camera.up = (0.0, 0.0, 1.0)
        # Image-based (environment) lighting washes the colours out and costs a
        # software-rendering browser most of its frame rate: use a hemisphere
        # light (sky above, floor-coloured bounce below) with the default lights.
        server.scene.configure_environment_map(None)
        server.scene.add_light_hemisphere(
            "/lights/hemisphere",
            sky_color=(255, 255, 255),
            ground_color=(120, 110, 100),
            intensity=1.5,
            position=(0.0, 0.0, 1.0),
        )

    def _build_gui(self, server: viser.ViserServer) -> None:
        gui = server.gui
        robot = self._assembly.robot
        self.estop = EStopControls(gui, robot.commands)
        control = gui.add_folder("Control", order=1.0)
        self.access = AccessControl(robot.commands, self._token, robot.task_names, control)
        with gui.add_folder("Status", order=2.0):
            self.status = gui.add_markdown(status_markdown(None))
            with gui.add_folder("Recent events", expand_by_default=True):
                self.events = gui.add_markdown(events_markdown(()))
        with gui.add_folder("Layers", order=4.0, expand_by_default=False):
            assert self.layers is not None
            self.layers.add_checkboxes(gui)
        # The camera images get their own column on the left, beside the 3D view.
        panel = gui.add_panel()
        with panel.add_tab("Cameras", icon=viser.Icon.CAMERA):
            self.cameras = CameraPanel(
                gui,
                self._camera_views(),
                scale=self._config.server.image_scale,
                jpeg_quality=self._config.server.jpeg_quality,
            )
            # Panel layers (the disparity image) go right after the right image.
            self.layers.attach_gui(gui, order=self.cameras.images["right"].order + 0.5)
        panel.dock_left()
        panel.set_width(CAMERA_PANEL_WIDTH)
        gui.main_panel.dock_right()

    def _camera_views(self) -> list[CameraView]:
        rig = self._assembly.rig
        stereo = rig.stereo.intrinsics.shape
        views = [
            CameraView("ref", "Reference (left)", stereo),
            CameraView("right", "Right", stereo),
        ]
        if rig.stereo.top is not None:
            views.append(CameraView("top", "Top", stereo))
        views += [
            CameraView("colour", "Colour", rig.colour.intrinsics.shape),
            CameraView("tray", "Tray", rig.tray.shape),
        ]
        return views

    # ------------------------------------------------------------------ the render tick

    def _render_loop(self) -> None:
        period = 1.0 / self._config.rates.ui_hz
        image_period = 1.0 / min(self._config.server.image_hz, self._config.rates.ui_hz)
        next_tick = time.monotonic()
        next_image = next_tick
        while not self._stop.is_set():
            now = time.monotonic()
            try:
                self.render_once(images=now >= next_image)
            except Exception as exc:  # shown on the page; the loop keeps going
                self.stats.errors += 1
                if self.stats.errors == 1:
                    traceback.print_exc()
                self._display_problem = f"display error: {type(exc).__name__}: {exc}"
            if now >= next_image:
                next_image = now + image_period
            next_tick += period
            delay = next_tick - time.monotonic()
            if delay < -1.0:
                next_tick = time.monotonic()  # fell far behind: do not burst
            self._stop.wait(max(delay, 0.0))

    def render_once(self, *, images: bool = True) -> bool:
        """Draw the newest snapshot (if new); returns True when something was drawn."""
        snap = self._assembly.robot.latest()
        self._update_text(snap)
        if snap is None:
            return False
        assert self.layers is not None and self.estop is not None and self.cameras is not None
        start = time.perf_counter()
        drew = False
        if snap.seq != self.stats.last_seq:
            with self.server.atomic():
                self.layers.update(snap)
            self.estop.show(snap.estop)
            self.stats.ticks += 1
            self.stats.last_seq = snap.seq
            drew = True
        # Images go out at their own (lower) rate, whenever a new set is there,
        # with the visible panel layers' marks drawn on them.
        if images:
            if self.cameras.update(snap.frames, self.layers.annotators(snap)):
                self.stats.image_updates += 1
                drew = True
            if self.layers.update_panels(snap):
                self.stats.panel_updates += 1
                drew = True
        if drew:
            ms = (time.perf_counter() - start) * 1000.0
            self.stats.total_ms += ms
            self.stats.max_ms = max(self.stats.max_ms, ms)
        return drew

    def _update_text(self, snap: Snapshot | None) -> None:
        assert self.status is not None and self.events is not None
        progress = ""
        if self.progress is not None and self.layers is not None:
            frame = self.layers.last_frame
            progress = self.progress.line(snap, frame.world_from_odom if frame else None)
        text = status_markdown(snap, problem=self._problems(), progress=progress)
        if text != self._status_text:
            self.status.content = text
            self._status_text = text
        events = events_markdown(snap.events if snap is not None else ())
        if events != self._events_text:
            self.events.content = events
            self._events_text = events


# --------------------------------------------------------------------------- run_app


def _lan_hint(host: str, port: int) -> str:
    if host not in ("0.0.0.0", "::"):
        return ""
    try:
        name = socket.gethostname()
    except OSError:
        return ""
    return f" (from other machines: http://{name}:{port})"


def run_app(assembly: Assembly, config: Config) -> int:
    """Serve the page, run the robot paced to the wall clock, block until Ctrl-C.

    When the robot loop dies the page keeps showing the error until Ctrl-C.
    Returns the process exit code: 0 after a clean run, 1 when the loop died.
    """
    token = config.server.token or secrets.token_urlsafe(12)
    app = RobotApp(assembly, host=config.server.host, port=config.server.port, token=token)
    failed = threading.Event()

    def on_error(exc: BaseException) -> None:
        app.report_problem(f"the robot loop stopped: {type(exc).__name__}: {exc}")
        failed.set()
        print(
            f"The robot loop stopped with an error: {exc!r} (the page shows it; Ctrl-C to quit)",
            file=sys.stderr,
            flush=True,
        )

    runner = PacedRunner(assembly.robot, simulated=assembly.simulated_time, on_error=on_error)
    stop = threading.Event()
    previous = None
    if threading.current_thread() is threading.main_thread():

        def on_term(signum: int, frame: FrameType | None) -> None:
            del signum, frame
            stop.set()

        previous = signal.signal(signal.SIGTERM, on_term)
    try:
        app.start()
        runner.start()
        print(f"Robot page: {app.url}{_lan_hint(config.server.host, app.port)}", flush=True)
        print(f"Control token: {token}", flush=True)
        print("Press Ctrl-C to stop.", flush=True)
        while not stop.is_set():
            stop.wait(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        print("Stopping...", flush=True)
        runner.stop()
        app.stop()
        assembly.close()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    return 1 if failed.is_set() else 0
