"""The food tray and the camera looking down at it (Jose's tray monitor).

As on Jose, the tray is solid black with a dull finish, so food shows as
bright blobs and the covered fraction can be measured by thresholding. A
hand reaching for food may enter the view: it is bright too, but the food
on the tray does not change until a piece is taken.

The tray camera looks straight down from a height chosen so that its image
spans the tray's width; the world is not needed to render it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from robot.core.camera import PinholeCamera

TRAY_SIZE = (0.40, 0.30)
"""Inner size of the tray (along image columns, along image rows), m."""

FULL_TRAY_PIECES = 16
"""Pieces of food on a full tray (about a third of the tray covered, as in
Jose's 34 %)."""

_FOOD_COLOURS = (
    (236, 200, 80),  # cheese
    (240, 140, 100),  # salmon
    (120, 180, 70),  # cucumber
    (245, 235, 215),  # cream
    (200, 80, 70),  # tomato
    (210, 160, 110),  # pastry
)
_TRAY_RGB = (14, 14, 16)
NOISE_SIGMA = 2.0
"""Sensor noise of the tray camera, grey levels (1 sigma)."""
_SKIN = (214, 160, 124)


@dataclass(frozen=True)
class FoodPiece:
    """One round canape on the tray."""

    x: float
    """Centre along the tray's width, m from its left edge."""
    y: float
    """Centre along the tray's depth, m from its top edge (image rows)."""
    radius: float
    """Radius, m."""
    rgb: tuple[int, int, int]
    """Colour, 0-255 each."""


@dataclass(frozen=True)
class Hand:
    """A hand reaching into the tray camera's view."""

    side: int
    """Edge it comes from: 0 left, 1 right, 2 top, 3 bottom of the image."""
    reach: float
    """How far into the tray it reaches, fraction of the tray's extent (0..1)."""
    offset: float
    """Position along that edge, fraction (0..1)."""


class Tray:
    """A food tray: pieces of food on a solid black, dull tray.

    ``take_one`` removes a piece (someone helped themselves), ``refill``
    restores the full layout (at the home base), ``fraction`` is the part
    of the tray area covered by food.
    """

    def __init__(self, pieces: list[FoodPiece], size: tuple[float, float] = TRAY_SIZE) -> None:
        if not (size[0] > 0 and size[1] > 0):
            raise ValueError(f"Tray: size must be positive, got {size}")
        for i, p in enumerate(pieces):
            if not (
                p.radius > 0
                and p.radius <= p.x <= size[0] - p.radius
                and p.radius <= p.y <= size[1] - p.radius
            ):
                raise ValueError(
                    f"Tray: piece {i} at ({p.x:.3f}, {p.y:.3f}) r {p.radius:.3f} "
                    f"is not inside the {size[0]} x {size[1]} m tray"
                )
        self.size = size
        self._full = list(pieces)
        self._pieces = list(pieces)
        self.hand: Hand | None = None
        """A hand in the view, or None."""
        self._shading: dict[PinholeCamera, NDArray[np.float32]] = {}
        self._noise = np.zeros(0, np.float32)

    @staticmethod
    def full(
        rng: np.random.Generator,
        pieces: int = FULL_TRAY_PIECES,
        size: tuple[float, float] = TRAY_SIZE,
    ) -> Tray:
        """A full tray of ``pieces`` non-overlapping pieces laid out at random."""
        if pieces < 0:
            raise ValueError(f"Tray.full: pieces must be >= 0, got {pieces}")
        laid: list[FoodPiece] = []
        for _ in range(200 * max(1, pieces)):
            if len(laid) == pieces:
                break
            r = float(rng.uniform(0.022, 0.03))
            x = float(rng.uniform(r + 0.01, size[0] - r - 0.01))
            y = float(rng.uniform(r + 0.01, size[1] - r - 0.01))
            if all(math.hypot(x - p.x, y - p.y) > r + p.radius + 0.008 for p in laid):
                rgb = _FOOD_COLOURS[int(rng.integers(len(_FOOD_COLOURS)))]
                laid.append(FoodPiece(x, y, r, rgb))
        if len(laid) < pieces:
            raise ValueError(
                f"Tray.full: {pieces} pieces do not fit on a {size[0]} x {size[1]} m tray"
            )
        return Tray(laid, size)

    @property
    def pieces(self) -> tuple[FoodPiece, ...]:
        """The food now on the tray."""
        return tuple(self._pieces)

    @property
    def count(self) -> int:
        """Number of pieces on the tray."""
        return len(self._pieces)

    @property
    def capacity(self) -> int:
        """Number of pieces on the full tray."""
        return len(self._full)

    @property
    def fraction(self) -> float:
        """Fraction of the tray area covered by food (0..1); pieces never overlap."""
        area = sum(math.pi * p.radius**2 for p in self._pieces)
        return area / (self.size[0] * self.size[1])

    def take_one(self, rng: np.random.Generator) -> bool:
        """Someone takes a random piece; False when the tray was already empty."""
        if not self._pieces:
            return False
        self._pieces.pop(int(rng.integers(len(self._pieces))))
        return True

    def refill(self) -> None:
        """Put the full layout back (done at the home base)."""
        self._pieces = list(self._full)

    def show_hand(self, rng: np.random.Generator, reach: float = 0.45) -> None:
        """A hand enters the view from a random edge, ``reach`` (0..1) into the tray."""
        if not 0.0 <= reach <= 1.0:
            raise ValueError(f"Tray.show_hand: reach must be within 0..1, got {reach}")
        self.hand = Hand(int(rng.integers(4)), reach, float(rng.uniform(0.2, 0.8)))

    def hide_hand(self) -> None:
        """The hand leaves the view."""
        self.hand = None

    def render(
        self, tray_camera: PinholeCamera, rng: np.random.Generator, noise: float = NOISE_SIGMA
    ) -> NDArray[np.uint8]:
        """RGB image (H, W, 3) uint8 of the tray seen by ``tray_camera`` from above.

        The camera sits over the tray's centre at the height where its image
        width spans the tray's width (image columns along the tray's width).
        ``noise`` is the sensor noise, grey levels (1 sigma; the simulator
        passes sim.image_noise).
        """
        k = tray_camera
        if not isinstance(k, PinholeCamera):
            raise TypeError(
                f"Tray.render: tray_camera must be a PinholeCamera, got {type(k).__name__}"
            )
        if not (16 <= k.width <= 4096 and 12 <= k.height <= 4096):
            raise ValueError(
                f"Tray.render: image size {k.width}x{k.height} outside 16x12 .. 4096x4096 pixels"
            )
        h, w = k.height, k.width
        height = k.fx * self.size[0] / w  # camera height above the tray, m
        px_x = k.fx / height  # pixels per metre along columns
        px_y = k.fy / height

        def to_px(x: float, y: float) -> tuple[float, float]:
            return (k.cx + (x - self.size[0] / 2) * px_x, k.cy + (y - self.size[1] / 2) * px_y)

        shift = 4
        one = 1 << shift
        img = np.empty((h, w, 3), np.uint8)
        img[:] = _TRAY_RGB
        for p in self._pieces:
            u, v = to_px(p.x, p.y)
            axes = (int(round(p.radius * px_x * one)), int(round(p.radius * px_y * one)))
            centre = (int(round(u * one)), int(round(v * one)))
            cv2.ellipse(img, centre, axes, 0.0, 0.0, 360.0, p.rgb, -1, cv2.LINE_AA, shift)
            hl = tuple(int(min(255, c * 0.3 + 190)) for c in p.rgb)
            hc = (
                int(round((u - 0.35 * p.radius * px_x) * one)),
                int(round((v - 0.35 * p.radius * px_y) * one)),
            )
            ha = (max(1, axes[0] // 3), max(1, axes[1] // 3))
            cv2.ellipse(img, hc, ha, 0.0, 0.0, 360.0, hl, -1, cv2.LINE_AA, shift)
        if self.hand is not None:
            self._draw_hand(img, self.hand)
        shading = self._shading.get(k)
        if shading is None:
            # Dull finish: soft shading towards the corners.
            yy = (np.arange(h, dtype=np.float32)[:, None] - k.cy) / h
            xx = (np.arange(w, dtype=np.float32)[None, :] - k.cx) / w
            shading = np.repeat((1.0 - 0.25 * (xx * xx + yy * yy))[..., None], 3, axis=2)
            self._shading[k] = shading
        out = img * shading
        # Sensor noise: a slice at a random offset of a fixed pool of normal samples.
        n = out.size
        if noise > 0.0:
            if self._noise.size < 4 * n:
                pool = np.random.default_rng(0x7A4).standard_normal(4 * n + 4096)
                self._noise = pool.astype(np.float32)
            off = int(rng.integers(0, self._noise.size - n))
            out += np.float32(noise) * self._noise[off : off + n].reshape(out.shape)
        return cv2.convertScaleAbs(cv2.max(out, 0.0))

    @staticmethod
    def _draw_hand(img: NDArray[np.uint8], hand: Hand) -> None:
        """A palm and four fingers reaching in from one edge of the image."""
        h, w = img.shape[:2]
        horizontal = hand.side in (0, 1)
        extent = w if horizontal else h
        across = h if horizontal else w
        depth = hand.reach * extent
        pos = hand.offset * across
        palm_len = 0.25 * extent
        palm_w = 0.22 * min(h, w)

        def pt(d: float, a: float) -> tuple[int, int]:
            """Point ``d`` pixels in from the edge, ``a`` along it."""
            if hand.side == 0:
                x, y = d, a
            elif hand.side == 1:
                x, y = w - 1 - d, a
            elif hand.side == 2:
                x, y = a, d
            else:
                x, y = a, h - 1 - d
            return (int(round(x)), int(round(y)))

        arm = np.array(
            [
                pt(-5, pos - palm_w / 2),
                pt(max(0.0, depth - palm_len), pos - palm_w / 2),
                pt(max(0.0, depth - palm_len), pos + palm_w / 2),
                pt(-5, pos + palm_w / 2),
            ],
            np.int32,
        )
        cv2.fillConvexPoly(img, arm, _SKIN, cv2.LINE_AA)
        for i in range(4):
            a = pos - palm_w / 2 + (i + 0.5) * palm_w / 4
            tip = depth - (0.0 if i in (1, 2) else 0.05 * extent)
            cv2.line(
                img,
                pt(max(0.0, depth - palm_len), a),
                pt(max(0.0, tip), a),
                _SKIN,
                max(2, int(palm_w / 5)),
                cv2.LINE_AA,
            )
