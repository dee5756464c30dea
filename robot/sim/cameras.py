"""Simulated cameras: the :class:`~robot.core.interfaces.CameraSource` of the simulator.

Each ``grab(t)`` that is due (at most ``rates.camera_hz``) renders one full
sensor set at the true pose the pose function returns: the three stereo
cameras, the colour camera and the tray camera. The ground truth of the
last set (depth of any world camera, the pose used) stays available for
evaluation.
"""

from __future__ import annotations

from collections.abc import Callable, Collection

import numpy as np
from numpy.typing import NDArray

from robot.core.camera import Rig
from robot.core.config import Config
from robot.core.geometry import SE2
from robot.core.messages import DeviceHealth, SensorFrames
from robot.sim.render import RayCast, Renderer
from robot.sim.tray import Tray
from robot.sim.world import World

CAMERA_NAMES = ("ref", "right", "top", "colour", "tray")
"""Every camera of the simulated rig."""


class SimCameras:
    """Camera rig of the simulated robot, rendered from the world.

    ``pose_fn`` returns the robot's true pose (world frame) at the moment of
    a grab; ``rng`` drives the image noise (same seed, same images).
    ``cameras`` names the cameras to render (default: all of
    :data:`CAMERA_NAMES`); the reference and right images are always made.
    Headless runs render only what their stages read: the images nobody
    looks at cost as much time as the rest of the loop.
    """

    def __init__(
        self,
        config: Config,
        world: World,
        pose_fn: Callable[[], SE2],
        rng: np.random.Generator,
        tray: Tray | None = None,
        cameras: Collection[str] | None = None,
    ) -> None:
        wanted = set(CAMERA_NAMES if cameras is None else cameras)
        unknown = wanted - set(CAMERA_NAMES)
        if unknown:
            raise ValueError(
                f"SimCameras: unknown cameras {sorted(unknown)} (known: {', '.join(CAMERA_NAMES)})"
            )
        self.cameras = frozenset(wanted | {"ref", "right"})
        """The cameras rendered on each grab."""
        self.rig = Rig.from_config(config.rig)
        self.renderer = Renderer(world, self.rig, config.sim)
        """The renderer (for ground truth of any pose)."""
        self.tray = tray
        """The food tray the tray camera looks at; None = no tray image."""
        self._pose_fn = pose_fn
        self._rng = rng
        self._period = 1.0 / config.rates.camera_hz
        self._noise = config.sim.image_noise
        self._next_t: float | None = None
        self._last_t: float | None = None
        self._last_cast: RayCast | None = None
        self._sets = 0
        self._closed = False

    def grab(self, t: float) -> SensorFrames | None:
        """A new sensor set when one is due at time ``t`` (s), else None."""
        if self._closed:
            return None
        if self._last_t is not None and t < self._last_t:
            self._next_t = None  # time went backwards: a new run, restart the schedule
        if self._next_t is not None and t < self._next_t - 1e-9:
            return None
        pose = self._pose_fn()
        r, rng, want = self.renderer, self._rng, self.cameras
        cast = r.cast(pose)
        ref = r.grey("ref", cast, t, rng)
        right = r.grey("right", cast, t, rng)
        top = r.grey("top", cast, t, rng) if "top" in want and "top" in r.camera_names else None
        colour = r.colour(cast, t, rng) if "colour" in want else None
        tray = None
        if self.tray is not None and "tray" in want:
            tray = self.tray.render(self.rig.tray, rng, self._noise)
        if self._next_t is None or t - self._next_t >= self._period:
            self._next_t = t + self._period
        else:
            self._next_t += self._period
        self._last_t = t
        self._last_cast = cast
        self._sets += 1
        return SensorFrames(
            t=t, ref=ref, right=right, top=top, colour=colour, tray=tray, colour_t=t, tray_t=t
        )

    def health(self) -> DeviceHealth:
        """Simulated cameras are always healthy while open."""
        if self._closed:
            return DeviceHealth(False, "simulated cameras closed")
        return DeviceHealth(True, f"simulated cameras: {self._sets} sets rendered")

    def close(self) -> None:
        """Stop delivering frames."""
        self._closed = True

    @property
    def last_pose(self) -> SE2 | None:
        """True robot pose (world frame) of the last grabbed set; None before the first."""
        return None if self._last_cast is None else self._last_cast.pose

    @property
    def last_time(self) -> float | None:
        """Capture time of the last grabbed set, s."""
        return self._last_t

    def truth_depth(self, camera: str = "ref") -> NDArray[np.float32]:
        """Ground-truth depth (H, W) of ``camera`` for the last grabbed set:
        metres along the optical axis, inf where nothing is hit."""
        if self._last_cast is None:
            raise RuntimeError("SimCameras.truth_depth: no sensor set grabbed yet")
        return self.renderer.depth(camera, self._last_cast)
