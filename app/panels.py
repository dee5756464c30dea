"""Read-only panels of the page: status text, event log, camera images.

The text is made by pure functions of the Snapshot (tested without a
browser); the panel classes own the GUI handles, create them once and
assign new content only when it changed.
"""

from __future__ import annotations

import html
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import viser
from numpy.typing import NDArray

from robot.core.messages import SensorFrames
from robot.mapping.walls import WallModel
from robot.perception.visual_compass import CompassTurn
from robot.runtime.snapshot import Event, Snapshot

EVENTS_SHOWN = 8
"""Number of recent events listed on the page."""


def _md(text: str) -> str:
    """Text safe to put into markdown (no HTML, no markdown syntax)."""
    out = html.escape(text, quote=False)
    for ch in "\\`*_[]#|":
        out = out.replace(ch, "\\" + ch)
    return out


def _deg(rad: float) -> float:
    return math.degrees(rad)


def status_markdown(snap: Snapshot | None, *, problem: str = "", progress: str = "") -> str:
    """The status panel: mode, task status, exploration progress, pose (odometry,
    truth, wall model), the feature compass, speed, bumpers, battery, time,
    health. ``progress`` is one line of plain text."""
    head = f"**Problem:** {_md(problem)}\n\n" if problem else ""
    if snap is None:
        return head + "Waiting for the robot's first tick..."
    b = snap.base
    lines: list[str] = []
    if snap.estop:
        lines.append("**E-STOP ENGAGED**: all motion stopped until released")
    lines.append(f"**Mode:** {_md(snap.mode)}")
    if snap.task_status:
        lines.append(f"**Task status:** {_md(snap.task_status)}")
    if progress:
        lines.append(f"**Exploration:** {_md(progress)}")
    o = b.odom
    lines.append(f"**Pose (odometry):** x {o.x:.2f} m, y {o.y:.2f} m, heading {_deg(o.theta):.1f}°")
    if snap.truth_pose is not None:
        p = snap.truth_pose
        lines.append(
            f"**True pose (sim):** x {p.x:.2f} m, y {p.y:.2f} m, heading {_deg(p.theta):.1f}°"
        )
    walls = snap.layers.get("walls")
    if isinstance(walls, WallModel):
        m = walls.pose
        lines.append(
            f"**Pose (wall model):** x {m.x:.2f} m, y {m.y:.2f} m, heading {_deg(m.theta):.1f}°"
        )
    compass = snap.layers.get("compass")
    if isinstance(compass, CompassTurn):
        seen = f"{compass.pairs} pairs of {compass.tracked} tracked, {compass.features} features"
        lines.append(
            f"**Feature compass:** turn error {_deg(compass.turn):+.2f}° ({seen})"
            if compass.turn is not None
            else f"**Feature compass:** no measurement ({seen})"
        )
    lines.append(
        f"**Speed:** {b.v:.2f} m/s, turn {_deg(b.w):.1f}°/s "
        f"(command {snap.command.v:.2f} m/s, {_deg(snap.command.w):.1f}°/s)"
    )
    if b.bumpers.any:
        sides = " and ".join(
            s for s, on in (("left", b.bumpers.left), ("right", b.bumpers.right)) if on
        )
        lines.append(f"**Bumpers:** PRESSED ({sides})")
    else:
        lines.append("**Bumpers:** free")
    if b.wheel_drop:
        lines.append("**Wheel drop!**")
    pct = 100.0 * b.battery_mah / b.capacity_mah if b.capacity_mah > 0 else 0.0
    lines.append(
        f"**Battery:** {b.battery_mah:.0f} / {b.capacity_mah:.0f} mAh "
        f"({pct:.0f} %), {b.voltage_mv / 1000.0:.1f} V"
    )
    lines.append(f"**Time:** {snap.t:.1f} s robot time, {snap.real_time_factor:.2f}x real time")
    lines.append(
        f"**Base:** {_health(snap.base_health.ok, snap.base_health.message)}"
        f" (mode {_md(b.mode)}{', ' + _md(b.fault) if b.fault else ''})"
    )
    lines.append(f"**Cameras:** {_health(snap.camera_health.ok, snap.camera_health.message)}")
    lines.append(f"**Safety:** {_md(snap.stop_reason) if snap.stop_reason else 'free to move'}")
    s = snap.stats
    lines.append(
        f"**Run:** {s.distance_m:.2f} m driven, {s.bumper_hits} bumper hits, "
        f"{s.collisions} collisions, {s.sensor_sets} sensor sets, {s.ticks} ticks"
    )
    if snap.home is not None:
        lines.append(f"**Home base:** x {snap.home.x:.2f} m, y {snap.home.y:.2f} m")
    return head + "  \n".join(lines)


def _health(ok: bool, message: str) -> str:
    return ("ok" if ok else "**FAULT**") + (f" ({_md(message)})" if message else "")


def events_markdown(events: tuple[Event, ...], shown: int = EVENTS_SHOWN) -> str:
    """The newest events, newest first; warnings and errors in bold."""
    if not events:
        return "No events yet."
    rows = []
    for e in reversed(events[-shown:]):
        text = f"{e.t:.1f} s: {_md(e.text)}"
        rows.append(f"**{text}**" if e.level in ("warning", "error") else text)
    return "  \n".join(rows)


# --------------------------------------------------------------------------- images


@dataclass(frozen=True)
class CameraView:
    """One image slot on the page."""

    key: str
    """Field of SensorFrames: ref, right, top, colour, tray."""
    label: str
    shape: tuple[int, int]
    """(H, W) of the images from the rig, pixels."""


def as_rgb(
    image: NDArray[np.uint8] | None,
    shape: tuple[int, int],
    scale: float,
    missing: str,
    annotate: Sequence[Callable[[NDArray[np.uint8]], None]] = (),
) -> NDArray[np.uint8]:
    """An (H, W, 3) uint8 image for the page; a grey card naming ``missing``
    when there is no image. ``annotate`` draw into a copy of the image at its
    own size, before it is scaled (never into the sensor's array)."""
    h, w = shape
    if image is None:
        card = np.full((h, w, 3), 48, dtype=np.uint8)
        cv2.putText(
            card,
            missing,
            (8, h // 2),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.45,
            (200, 200, 200),
            1,
            cv2.LINE_AA,
        )
        out = card
    else:
        img = np.asarray(image)
        if img.dtype != np.uint8:
            img = np.clip(img, 0, 255).astype(np.uint8)
        if img.ndim == 2:
            out = np.repeat(img[:, :, None], 3, axis=2)
        elif img.ndim == 3 and img.shape[2] >= 3:
            out = np.ascontiguousarray(img[:, :, :3])
        else:
            raise ValueError(f"as_rgb: expected (H, W) or (H, W, 3) image, got {img.shape}")
        if annotate:
            if np.may_share_memory(out, img):
                out = out.copy()
            for draw in annotate:
                draw(out)
    if scale != 1.0:
        size = (max(1, round(out.shape[1] * scale)), max(1, round(out.shape[0] * scale)))
        out = cv2.resize(out, size, interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)
    return out


class CameraPanel:
    """The camera images, updated in place when a new sensor set arrived."""

    def __init__(
        self, gui: viser.GuiApi, views: list[CameraView], *, scale: float, jpeg_quality: int
    ) -> None:
        self._views = views
        self._scale = scale
        self._last_t: float | None = None
        self.images: dict[str, viser.GuiImageHandle] = {}
        for v in views:
            self.images[v.key] = gui.add_image(
                as_rgb(None, v.shape, scale, "waiting for images"),
                label=v.label,
                format="jpeg",
                jpeg_quality=jpeg_quality,
            )
        self.updates = 0
        """Number of sensor sets shown so far."""

    def update(
        self,
        frames: SensorFrames | None,
        annotate: Mapping[str, Sequence[Callable[[NDArray[np.uint8]], None]]] | None = None,
    ) -> bool:
        """Show ``frames`` if they are new, with the drawings of ``annotate`` (by
        image key) on them; returns True when images were sent."""
        if frames is None or frames.t == self._last_t:
            return False
        self._last_t = frames.t
        marks = annotate or {}
        for v in self._views:
            img = getattr(frames, v.key)
            self.images[v.key].image = as_rgb(
                img, v.shape, self._scale, f"no {v.label.lower()}", marks.get(v.key, ())
            )
        self.updates += 1
        return True
