"""Access control and the controls that command the robot.

Viser has no authentication, and ``disabled``/``visible`` flags protect
nothing: a forged message still fires a hidden button's callback. So every
control that can move the robot (drive, tasks, set home, refill) is created
in the GUI of ONE client (``client.gui``) and only after that client typed
the control token. Messages from other connections never reach those
handles (viser routes a client's messages to that client's own GUI and to
the shared GUI only). The shared GUI holds nothing that moves the robot:
status, images, layer switches, and the E-stop, which is for everyone.

Callbacks run in viser's thread pool; they only put commands on the
Robot's queue and never touch the runtime's state.
"""

from __future__ import annotations

import base64
import hmac
import html
import json
import sys
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import viser

from robot.runtime.commands import (
    Command,
    CommandQueue,
    EStop,
    ManualDrive,
    RefillTray,
    SetHome,
    StartTask,
    Stop,
    StopTask,
)

WEB_ASSETS = Path(__file__).resolve().parents[1] / "web_assets"
DRIVE_KEYS_JS = WEB_ASSETS / "drive_keys.js"
HOLD_HZ = 10.0
"""Rate at which a held drive button renews its command, Hz (the command
lives limits.command_ttl seconds, so releasing stops the robot)."""


@dataclass(frozen=True)
class DriveButton:
    """A hold-to-drive button and the arrow key that presses it."""

    label: str
    linear: float
    """Fraction of the manual speed, -1..1."""
    angular: float
    """Fraction of the manual turn rate, -1..1 (positive turns left)."""
    key: str
    """KeyboardEvent.key of the arrow key."""
    icon: viser.IconName


DRIVE_BUTTONS: tuple[DriveButton, ...] = (
    DriveButton("Forward", 1.0, 0.0, "ArrowUp", viser.Icon.ARROW_UP),
    DriveButton("Back", -1.0, 0.0, "ArrowDown", viser.Icon.ARROW_DOWN),
    DriveButton("Turn left", 0.0, 1.0, "ArrowLeft", viser.Icon.ARROW_BACK_UP),
    DriveButton("Turn right", 0.0, -1.0, "ArrowRight", viser.Icon.ARROW_FORWARD_UP),
)

TASK_LABELS = {"explore": "Start exploration", "serve": "Start serving"}
SET_HOME_LABEL = "Set home base"
REFILL_LABEL = "Refill tray"
STOP_TASK_LABEL = "Stop task"
STOP_LABEL = "Stop"
ESTOP_LABEL = "E-STOP"
RELEASE_LABEL = "Release E-stop"
TOKEN_LABEL = "Control token"


def task_label(name: str) -> str:
    """Button label of task ``name``."""
    return TASK_LABELS.get(name, f"Start task '{name}'")


def source_name(client_id: int | None) -> str:
    """Who sent a command, for the robot's event log."""
    return "page" if client_id is None else f"client {client_id}"


def token_matches(given: str, token: str) -> bool:
    """Constant-time comparison of an entered token with the real one."""
    return bool(token) and hmac.compare_digest(given.strip().encode(), token.encode())


def element_id(handle: viser.GuiButtonHandle) -> str:
    """DOM id of a button on the page (viser renders a button with id = its uuid;
    the uuid has no public accessor in viser 1.1)."""
    return str(handle._impl.uuid)


def keyboard_html(keys: dict[str, str], script: str) -> str:
    """HTML that runs ``script`` (web_assets/drive_keys.js) with the key map.

    Viser inserts GUI HTML with innerHTML, where <script> tags do not run;
    an image that fails to load runs its onerror handler instead.
    """
    code = base64.b64encode(script.encode()).decode()
    data = html.escape(json.dumps(keys), quote=True)
    return (
        '<div style="font-size: 0.8em; opacity: 0.75; padding: 0 0.75em 0.5em">'
        "Arrow keys drive while the 3D view has the focus.</div>"
        f'<img alt="" src="data:," style="display:none" data-drive-keys="{data}" '
        f"onerror=\"this.onerror=null;(0,eval)(atob('{code}'))(this)\">"
    )


@dataclass
class ClientControls:
    """The controls of one page (client): a token field until unlocked."""

    client_id: int
    token_field: viser.GuiTextHandle | None = None
    token_hint: viser.GuiMarkdownHandle | None = None
    granted: bool = False
    drive: dict[str, viser.GuiButtonHandle] = field(default_factory=dict)
    """Drive buttons by label, including 'Stop'."""
    tasks: dict[str, viser.GuiButtonHandle] = field(default_factory=dict)
    """Task-folder buttons by label."""
    keyboard: viser.GuiHtmlHandle | None = None
    lock: threading.Lock = field(default_factory=threading.Lock)


class AccessControl:
    """Per-client controls behind the control token."""

    def __init__(
        self,
        commands: CommandQueue,
        token: str,
        task_names: Sequence[str],
        container: viser.GuiFolderHandle,
    ) -> None:
        if not token:
            raise ValueError("AccessControl: the control token must not be empty")
        self._commands = commands
        self._token = token
        self._task_names = tuple(task_names)
        self._container = container
        self._clients: dict[int, ClientControls] = {}
        self._lock = threading.Lock()
        if DRIVE_KEYS_JS.is_file():
            self._script = DRIVE_KEYS_JS.read_text(encoding="utf-8")
        else:
            self._script = ""
            print(
                f"warning: {DRIVE_KEYS_JS} not found: the arrow keys will not drive",
                file=sys.stderr,
            )

    # ------------------------------------------------------------------ bookkeeping

    def controls(self, client_id: int) -> ClientControls | None:
        """The controls of a connected client (None once it left)."""
        with self._lock:
            return self._clients.get(client_id)

    def granted_clients(self) -> list[int]:
        with self._lock:
            return [c.client_id for c in self._clients.values() if c.granted]

    def _put(self, command: Command, client_id: int | None) -> None:
        self._commands.put(command, source_name(client_id))

    # ------------------------------------------------------------------ lifecycle

    def on_connect(self, client: viser.ClientHandle) -> None:
        """Give a new page the token field (inside the shared Control folder)."""
        ctl = ClientControls(client.client_id)
        with self._lock:
            self._clients[client.client_id] = ctl
        with self._container:
            ctl.token_hint = client.gui.add_markdown(
                "Watching only. Enter the control token printed in the terminal to drive.",
                order=1.0,
            )
            ctl.token_field = client.gui.add_text(
                TOKEN_LABEL, initial_value="", order=2.0, hint="printed where the app was started"
            )

        def entered(event: viser.GuiEvent[viser.GuiTextHandle]) -> None:
            self.try_unlock(client, event.target.value)

        ctl.token_field.on_update(entered)

    def on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            self._clients.pop(client.client_id, None)

    def try_unlock(self, client: viser.ClientHandle, entered: str) -> bool:
        """Add the robot controls to ``client`` if ``entered`` is the token."""
        ctl = self.controls(client.client_id)
        if ctl is None or not token_matches(entered, self._token):
            return False
        with ctl.lock:
            if ctl.granted:
                return True
            ctl.granted = True
            for handle in (ctl.token_field, ctl.token_hint):
                if handle is not None:
                    handle.remove()
            ctl.token_field = ctl.token_hint = None
            with self._container:
                self._add_drive(client, ctl)
                self._add_tasks(client, ctl)
        return True

    # ------------------------------------------------------------------ the controls

    def _add_drive(self, client: viser.ClientHandle, ctl: ClientControls) -> None:
        gui = client.gui
        gui.add_markdown("**You have control.** Hold a button to drive; release stops.", order=1.0)
        for i, spec in enumerate(DRIVE_BUTTONS):
            button = gui.add_button(
                spec.label,
                icon=spec.icon,
                order=2.0 + 0.1 * i,
                hint=f"hold to drive (arrow key: {spec.key[5:].lower()})",
            )
            command = ManualDrive(spec.linear, spec.angular)

            def drive(
                event: viser.GuiEvent[viser.GuiButtonHandle], command: ManualDrive = command
            ) -> None:
                self._put(command, event.client_id)

            button.on_hold(drive, callback_hz=HOLD_HZ)
            # A click (or button.value = True in tests) drives for one command
            # lifetime, like one tick of a hold.
            button.on_click(drive)
            ctl.drive[spec.label] = button
        stop = gui.add_button(STOP_LABEL, icon=viser.Icon.PLAYER_STOP, order=2.5)
        stop.on_click(lambda event: self._put(Stop(), event.client_id))
        ctl.drive[STOP_LABEL] = stop
        if self._script:
            keys = {spec.key: element_id(ctl.drive[spec.label]) for spec in DRIVE_BUTTONS}
            ctl.keyboard = gui.add_html(keyboard_html(keys, self._script), order=2.6)

    def _add_tasks(self, client: viser.ClientHandle, ctl: ClientControls) -> None:
        gui = client.gui
        with gui.add_folder("Tasks", order=3.0):
            buttons: list[tuple[str, Command, viser.IconName]] = [
                (SET_HOME_LABEL, SetHome(), viser.Icon.HOME),
                (REFILL_LABEL, RefillTray(), viser.Icon.BOWL),
            ]
            for name in self._task_names:
                buttons.append((task_label(name), StartTask(name), viser.Icon.PLAYER_PLAY))  # type: ignore[arg-type]
            buttons.append((STOP_TASK_LABEL, StopTask(), viser.Icon.PLAYER_STOP))
            for label, command, icon in buttons:
                button = gui.add_button(label, icon=icon)

                def send(
                    event: viser.GuiEvent[viser.GuiButtonHandle], command: Command = command
                ) -> None:
                    self._put(command, event.client_id)

                button.on_click(send)
                ctl.tasks[label] = button


class EStopControls:
    """The E-stop: in the shared GUI, for every page, token or not."""

    def __init__(self, gui: viser.GuiApi, commands: CommandQueue) -> None:
        self._commands = commands
        self.engage = gui.add_button(
            ESTOP_LABEL,
            color="red",
            icon=viser.Icon.HAND_STOP,
            hint="stop all motion until released",
            order=0.0,
        )
        self.release = gui.add_button(
            RELEASE_LABEL, color="green", icon=viser.Icon.LOCK_OPEN, visible=False, order=0.1
        )
        self.engage.on_click(lambda event: commands.put(EStop(True), source_name(event.client_id)))
        self.release.on_click(
            lambda event: commands.put(EStop(False), source_name(event.client_id))
        )
        self._engaged: bool | None = None

    def show(self, engaged: bool) -> None:
        """Offer 'Release' only while the E-stop is engaged."""
        if engaged != self._engaged:
            self.release.visible = engaged
            self._engaged = engaged
