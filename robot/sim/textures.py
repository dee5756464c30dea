"""Procedural surface textures for the 2.5D renderer.

Every texture is generated from a seed (same seed, same texels) and sampled
by the renderer in surface coordinates: metres along the surface ``s`` and
metres of height ``z`` for vertical faces, world ``x`` and ``y`` for
horizontal ones (floor, ceiling, box tops). A texel covers ``texel`` metres.

Texture images are stored with row ``i`` covering heights (or y)
``[i * texel, (i + 1) * texel)`` and column ``j`` covering ``s`` (or x)
``[j * texel, (j + 1) * texel)``: row 0 is the floor end of a wall. Widths of
periodic textures are multiples of 16 texels so that 5 mip levels halve
exactly.

The looks are meant for machine vision as much as for people: walls carry
fine noise (dense SAD stereo finds matches), posters, switches and door
frames (strong vertical edges and corners for edge stereo and SIFT),
skirting boards (a dark band at the foot of walls), and floors carry tiles,
planks or carpet grain.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from robot.sim.world import TEXTURES, HomeBase, Surface

ROLES = ("wall", "object", "floor", "ceiling", "top")
"""What a surface texture is for: ``wall`` (vertical, with skirting and wall
marks), ``object`` (vertical, furniture and pillars), ``floor``,
``ceiling`` and ``top`` (horizontal faces sampled at world x, y)."""

MIP_LEVELS = 5
"""Number of mip levels the renderer builds (texel, 2, 4, 8, 16 texels)."""

_ALIGN = 1 << (MIP_LEVELS - 1)

SKIRTING_HEIGHT = 0.10
"""Height of the skirting board at the foot of walls, m."""

_LUMA = np.array([0.299, 0.587, 0.114], dtype=np.float32)


@dataclass(frozen=True)
class TextureImage:
    """A texture: grey and colour texels of one surface."""

    grey: NDArray[np.uint8]
    """(h, w) brightness for the grey stereo cameras."""
    rgb: NDArray[np.uint8]
    """(h, w, 3) colour for the colour camera."""
    texel: float
    """Size of one texel, m."""
    wrap_s: bool
    """Columns repeat with period ``w * texel`` (along s or world x)."""
    wrap_t: bool
    """Rows repeat with period ``h * texel`` (along world y; horizontal tiles)."""

    @property
    def size(self) -> tuple[float, float]:
        """(along, up) extent of the texture, m."""
        return (self.grey.shape[1] * self.texel, self.grey.shape[0] * self.texel)


def texture_seed(*parts: object) -> int:
    """A stable seed from names and numbers (Python's ``hash`` is salted per run)."""
    return zlib.crc32("|".join(str(p) for p in parts).encode("utf-8"))


def aligned_pixels(length_m: float, texel: float) -> int:
    """Texels covering ``length_m`` rounded to a multiple of 16 (at least 16)."""
    n = int(round(length_m / texel / _ALIGN)) * _ALIGN
    return max(_ALIGN, n)


def frame_surface(wall: Surface) -> Surface:
    """The look of door frames set into a wall: contrasting painted wood."""
    if wall.grey > 115.0:
        return Surface("wood", 70.0, (92, 70, 52), wall.seed + 7919)
    return Surface("wood", 215.0, (228, 222, 208), wall.seed + 7919)


# --------------------------------------------------------------------------- public makers


def surface_texture(
    surface: Surface, role: str, size: tuple[float, float], texel: float
) -> TextureImage:
    """The texture of ``surface`` for ``role``, ``size`` = (along, up) metres.

    Vertical roles (wall, object) repeat along s and are clamped in height;
    horizontal roles (floor, ceiling, top) repeat along both world axes.
    """
    if surface.texture not in TEXTURES:
        raise ValueError(
            f"surface_texture: unknown texture {surface.texture!r} (known: {', '.join(TEXTURES)})"
        )
    if role not in ROLES:
        raise ValueError(f"surface_texture: unknown role {role!r} (known: {', '.join(ROLES)})")
    if not (texel > 0.0 and math.isfinite(texel)):
        raise ValueError(f"surface_texture: texel must be a positive size in m, got {texel}")
    horizontal = role in ("floor", "ceiling", "top")
    w = aligned_pixels(size[0], texel)
    h = aligned_pixels(size[1], texel) if horizontal else max(8, int(math.ceil(size[1] / texel)))
    rng = np.random.default_rng(texture_seed(surface.texture, surface.seed, role))
    canvas = _Canvas(h, w, texel, horizontal)
    _PAINTERS[surface.texture](canvas, rng, role)
    if role == "wall":
        _wall_marks(canvas, rng, surface)
        _skirting(canvas, surface)
    if role == "ceiling":
        _ceiling_lights(canvas, rng)
    return canvas.finish(surface, wrap_s=True, wrap_t=horizontal)


def door_texture(surface: Surface, width: float, height: float, texel: float) -> TextureImage:
    """A door leaf ``width`` x ``height`` m: frame, two panels, handle, kick plate.

    Column 0 is the hinge side; the handle sits near the free edge.
    """
    w = max(8, int(math.ceil(width / texel)))
    h = max(8, int(math.ceil(height / texel)))
    rng = np.random.default_rng(texture_seed("door", surface.seed, w, h))
    c = _Canvas(h, w, texel, horizontal=False)
    kind = surface.texture if surface.texture in _PAINTERS else "plain"
    _PAINTERS[kind if kind not in ("door", "posters") else "wood"](c, rng, "object")
    c.lum *= 1.0 + 0.03 * _band_noise(rng, h, w, 0.6)
    stile = 0.09
    # Recessed panels: a dark shadow line on top/left, a light one bottom/right.
    for z_lo, z_hi in ((0.25, 0.45 * height), (0.52 * height, height - 0.15)):
        s0, s1 = stile, width - stile
        if s1 - s0 < 0.1 or z_hi - z_lo < 0.1:
            continue
        c.rect_lum(s0, z_lo, s1, z_hi, 0.94)
        c.rect_lum(s0, z_hi - 0.02, s1, z_hi, 0.72)
        c.rect_lum(s0, z_lo, s0 + 0.02, z_hi, 0.78)
        c.rect_lum(s0, z_lo, s1, z_lo + 0.02, 1.12)
        c.rect_lum(s1 - 0.02, z_lo, s1, z_hi, 1.10)
    # Edge banding around the leaf.
    c.rect_lum(0.0, 0.0, 0.02, height, 0.8)
    c.rect_lum(width - 0.02, 0.0, width, height, 0.8)
    c.rect_lum(0.0, height - 0.02, width, height, 0.8)
    # Kick plate and handle (absolute colours: brushed metal).
    c.paint_rect(0.03, 0.0, width - 0.03, 0.2, (150, 150, 155), 0.6)
    hs = width - 0.08
    c.paint_rect(hs - 0.02, 0.93, hs + 0.02, 1.12, (200, 200, 205), 1.0)
    c.paint_rect(hs - 0.13, 1.0, hs + 0.02, 1.04, (230, 230, 235), 1.0)
    c.paint_rect(hs - 0.01, 0.86, hs + 0.01, 0.89, (20, 20, 22), 1.0)
    return c.finish(surface, wrap_s=False, wrap_t=False)


def head_texture(
    skin: tuple[int, int, int],
    hair: tuple[int, int, int],
    circumference: float,
    height: float,
    texel: float,
) -> TextureImage:
    """A head cylinder: skin all round, hair on the back and crown, a face.

    Columns run once around the head (periodic); the face is centred at
    ``s = circumference / 2``. Row 0 is the chin.
    """
    w = aligned_pixels(circumference, texel)
    h = max(8, int(math.ceil(height / texel)))
    period = w * texel
    rng = np.random.default_rng(texture_seed("head", skin, hair, w, h))
    c = _Canvas(h, w, texel, horizontal=False)
    c.lum *= 1.0 + 0.03 * _band_noise(rng, h, w, 0.8)
    mid = period / 2.0
    scale = period / circumference  # texture metres per metre of arc
    # Hair over the crown and round the back (more than half the circumference).
    back = 0.34 * period
    c.paint_rect(0.0, 0.0, mid - back, height, hair, 1.0)
    c.paint_rect(mid + back, 0.0, period, height, hair, 1.0)
    c.paint_rect(0.0, 0.78 * height, period, height, hair, 1.0)
    dark = (40, 28, 24)
    for side in (-1.0, 1.0):
        e = mid + side * 0.035 * scale
        c.paint_rect(e - 0.012 * scale, 0.58 * height, e + 0.012 * scale, 0.62 * height, dark, 1.0)
        c.paint_rect(e - 0.016 * scale, 0.66 * height, e + 0.016 * scale, 0.68 * height, hair, 1.0)
    mouth = tuple(int(0.7 * v) for v in skin)
    c.paint_rect(mid - 0.025 * scale, 0.24 * height, mid + 0.025 * scale, 0.28 * height, mouth, 1.0)
    surface = Surface("plain", float(np.dot(_LUMA, np.array(skin, np.float32))), skin, 0)
    return c.finish(surface, wrap_s=True, wrap_t=False)


def body_texture(
    shirt: tuple[int, int, int],
    trousers: tuple[int, int, int],
    circumference: float,
    shoulder: float,
    waist: float,
    texel: float,
    seed: int,
) -> TextureImage:
    """A person's body cylinder, floor to shoulder: shoes, trousers, belt, shirt.

    Columns run once around the body (periodic); row 0 is the floor.
    """
    w = aligned_pixels(circumference, texel)
    h = max(8, int(math.ceil(shoulder / texel)))
    rng = np.random.default_rng(texture_seed("body", seed, w, h))
    c = _Canvas(h, w, texel, horizontal=False)
    _fabric(c, rng, "object")
    period = w * texel
    c.paint_rect(0.0, 0.0, period, waist, trousers, 1.0)
    c.paint_rect(0.0, waist, period, shoulder, shirt, 1.0)
    c.paint_rect(0.0, 0.0, period, 0.08, (28, 24, 22), 1.0)
    c.paint_rect(0.0, waist - 0.02, period, waist + 0.015, (35, 28, 22), 1.0)
    # A placket or zip down the front (centre of the texture) for a vertical edge.
    c.paint_rect(
        period / 2 - 0.01,
        waist,
        period / 2 + 0.01,
        shoulder - 0.05,
        tuple(0.6 * v for v in shirt),
        1.0,
    )
    grey = float(np.dot(_LUMA, np.array(shirt, np.float32)))
    return c.finish(Surface("fabric", grey, shirt, seed), wrap_s=True, wrap_t=False)


def home_texture(home: HomeBase, period: float, texel: float) -> TextureImage:
    """World-aligned horizontal tile holding the home-base floor marking.

    The tile repeats every ``period`` m along world x and y; the marking is
    drawn at its world pose (modulo the period), so a box top sampled at
    world coordinates shows it in place: a yellow frame with black stripes
    and a black ``H`` on white.
    """
    px = aligned_pixels(period, texel)
    period = px * texel
    sx, sy = home.size
    # Local marking picture (row 0 = local +y edge), then warp into world tile.
    res = 0.01 if texel <= 0.01 else texel
    lw, lh = max(16, int(round(sx / res))), max(16, int(round(sy / res)))
    pic = np.full((lh, lw, 3), 235, np.uint8)
    border = max(2, int(round(0.08 / res)))
    pic[:border, :] = pic[-border:, :] = pic[:, :border] = pic[:, -border:] = (230, 190, 20)
    stripe = max(2, int(round(0.06 / res)))
    yy, xx = np.mgrid[0:lh, 0:lw]
    stripes = ((xx + yy) // stripe) % 2 == 0
    edge = (yy < border) | (yy >= lh - border) | (xx < border) | (xx >= lw - border)
    pic[edge & stripes] = (20, 20, 20)
    bar = max(2, int(round(0.06 / res)))
    x0, x1 = int(0.3 * lw), int(0.7 * lw)
    y0, y1 = int(0.25 * lh), int(0.75 * lh)
    pic[y0:y1, x0 : x0 + bar] = pic[y0:y1, x1 - bar : x1] = (15, 15, 15)
    ym = (y0 + y1) // 2
    pic[ym - bar // 2 : ym + bar // 2 + 1, x0:x1] = (15, 15, 15)
    # The arrow shows where the dock faces (local +x).
    tip = (int(0.92 * lw), lh // 2)
    cv2.fillConvexPoly(
        pic,
        np.array([tip, (int(0.8 * lw), int(0.4 * lh)), (int(0.8 * lw), int(0.6 * lh))], np.int32),
        (200, 30, 30),
    )
    # Affine map from world tile pixel (col, row) to local picture pixel.
    p = home.pose
    c, s = math.cos(p.theta), math.sin(p.theta)
    tile_rgb = np.zeros((px, px, 3), np.float32)
    alpha = np.zeros((px, px), np.float32)
    ox, oy = p.x % period, p.y % period
    for dx in (-period, 0.0, period):
        for dy in (-period, 0.0, period):
            cxw, cyw = ox + dx, oy + dy
            # world point of tile pixel centre: X = (col + .5) * texel, Y = (row + .5) * texel
            # local: lx = c (X - cx) + s (Y - cy), ly = -s (X - cx) + c (Y - cy)
            # picture: col_p = (lx + sx/2)/res - .5, row_p = (sy/2 - ly)/res - .5
            a = np.array(
                [
                    [c * texel / res, s * texel / res, 0.0],
                    [s * texel / res, -c * texel / res, 0.0],
                ]
            )
            x_off = (c * (0.5 * texel - cxw) + s * (0.5 * texel - cyw) + sx / 2) / res - 0.5
            y_off = (sy / 2 - (-s * (0.5 * texel - cxw) + c * (0.5 * texel - cyw))) / res - 0.5
            a[0, 2], a[1, 2] = x_off, y_off
            warped = cv2.warpAffine(
                pic.astype(np.float32),
                a,
                (px, px),
                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=(0, 0, 0),
            )
            m = cv2.warpAffine(
                np.ones((lh, lw), np.float32),
                a,
                (px, px),
                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                borderMode=cv2.BORDER_CONSTANT,
            )
            tile_rgb += warped
            alpha += m
    alpha = np.clip(alpha, 0.0, 1.0)
    rng = np.random.default_rng(texture_seed("home", p.x, p.y, p.theta))
    tile_rgb *= (1.0 + 0.03 * _band_noise(rng, px, px, 0.7))[..., None]
    rgb = np.clip(tile_rgb, 0, 255).astype(np.uint8)
    grey = np.clip(tile_rgb @ _LUMA, 0, 255).astype(np.uint8)
    del alpha  # outside the marking the tile is never sampled (box top clips it)
    return TextureImage(grey, rgb, texel, True, True)


def mip_levels(tex: TextureImage, levels: int = MIP_LEVELS) -> list[TextureImage]:
    """``levels`` textures of halving resolution (box-filtered), level 0 first."""
    out = [tex]
    for _ in range(1, levels):
        prev = out[-1]
        h, w = prev.grey.shape
        nh, nw = max(1, h // 2), max(1, w // 2)
        grey = cv2.resize(prev.grey, (nw, nh), interpolation=cv2.INTER_AREA)
        rgb = cv2.resize(prev.rgb, (nw, nh), interpolation=cv2.INTER_AREA)
        texel = prev.texel * (w / nw)
        out.append(TextureImage(grey, rgb, texel, prev.wrap_s, prev.wrap_t))
    return out


# --------------------------------------------------------------------------- canvas


class _Canvas:
    """Texture under construction: relative luminance plus absolute paint.

    ``lum`` multiplies the surface's own grey/colour; ``paint`` (absolute
    RGB) is blended over it with ``alpha`` and still modulated by ``lum``'s
    fine variation. Coordinates are metres, z (or y) up from row 0.
    """

    def __init__(self, h: int, w: int, texel: float, horizontal: bool) -> None:
        self.h, self.w, self.texel, self.horizontal = h, w, texel, horizontal
        self.lum = np.ones((h, w), np.float32)
        self.paint = np.zeros((h, w, 3), np.float32)
        self.alpha = np.zeros((h, w), np.float32)

    def px(self, metres: float) -> int:
        return int(round(metres / self.texel))

    def _box(self, s0: float, z0: float, s1: float, z1: float) -> tuple[slice, slice] | None:
        c0, c1 = max(0, self.px(s0)), min(self.w, max(self.px(s1), self.px(s0) + 1))
        r0, r1 = max(0, self.px(z0)), min(self.h, max(self.px(z1), self.px(z0) + 1))
        if c1 <= c0 or r1 <= r0:
            return None
        return slice(r0, r1), slice(c0, c1)

    def rect_lum(self, s0: float, z0: float, s1: float, z1: float, factor: float) -> None:
        box = self._box(s0, z0, s1, z1)
        if box is not None:
            self.lum[box] *= factor

    def paint_rect(
        self,
        s0: float,
        z0: float,
        s1: float,
        z1: float,
        rgb: tuple[int, int, int] | tuple[float, ...],
        alpha: float,
    ) -> None:
        box = self._box(s0, z0, s1, z1)
        if box is None:
            return
        a = self.alpha[box]
        self.paint[box] = self.paint[box] * (1 - alpha) + np.asarray(rgb, np.float32) * alpha
        self.alpha[box] = a + (1 - a) * alpha

    def finish(self, surface: Surface, *, wrap_s: bool, wrap_t: bool) -> TextureImage:
        base = np.asarray(surface.rgb, np.float32)
        g = float(surface.grey)
        rgb_base = base[None, None, :] * self.lum[..., None]
        a = self.alpha[..., None]
        # Paint keeps only the fine part of the luminance (not the surface's pattern).
        fine = np.clip(self.lum, 0.85, 1.15)[..., None]
        rgb = rgb_base * (1 - a) + self.paint * fine * a
        base_luma = float(np.dot(_LUMA, base))
        grey_base = g * self.lum
        paint_grey = (self.paint @ _LUMA) * fine[..., 0]
        # Paint brightness in the grey image follows the surface's grey/colour ratio.
        ratio = g / base_luma if base_luma > 1.0 else 1.0
        grey = grey_base * (1 - a[..., 0]) + np.clip(paint_grey * ratio, 0, 255) * a[..., 0]
        return TextureImage(
            np.ascontiguousarray(np.clip(grey, 0, 255).astype(np.uint8)),
            np.ascontiguousarray(np.clip(rgb, 0, 255).astype(np.uint8)),
            self.texel,
            wrap_s,
            wrap_t,
        )


def _band_noise(
    rng: np.random.Generator, h: int, w: int, sigma_px: float, sigma_px_t: float | None = None
) -> NDArray[np.float32]:
    """Periodic Gaussian-filtered white noise (h, w) of unit standard deviation.

    ``sigma_px`` is the blur along columns (s) and ``sigma_px_t`` along rows
    (defaults to the same); filtering in the Fourier domain makes the noise
    wrap seamlessly in both directions.
    """
    st = sigma_px if sigma_px_t is None else sigma_px_t
    white = rng.standard_normal((h, w)).astype(np.float32)
    spec = np.fft.rfft2(white)
    fr = np.fft.fftfreq(h)[:, None]
    fc = np.fft.rfftfreq(w)[None, :]
    gain = np.exp(-2.0 * (math.pi**2) * ((fc * sigma_px) ** 2 + (fr * st) ** 2))
    out = np.fft.irfft2(spec * gain, s=(h, w)).astype(np.float32)
    std = float(out.std())
    return out / std if std > 1e-12 else out


def _multi_noise(
    rng: np.random.Generator, c: _Canvas, octaves: tuple[tuple[float, float], ...]
) -> NDArray[np.float32]:
    """Sum of band noises: ``octaves`` = ((size m, amplitude), ...)."""
    out = np.zeros((c.h, c.w), np.float32)
    for size_m, amp in octaves:
        out += amp * _band_noise(rng, c.h, c.w, max(0.5, size_m / c.texel))
    return out


def _fine(rng: np.random.Generator, c: _Canvas, amp: float) -> None:
    """Texel-scale grain: what dense stereo matches on."""
    c.lum *= 1.0 + amp * _band_noise(rng, c.h, c.w, 0.7)


# --------------------------------------------------------------------------- texture kinds


def _plain(c: _Canvas, rng: np.random.Generator, role: str) -> None:
    c.lum *= 1.0 + _multi_noise(rng, c, ((0.6, 0.02), (0.12, 0.018)))
    _fine(rng, c, 0.05)
    _scuffs(c, rng, 0.15 if c.horizontal else 0.3)


def _posters(c: _Canvas, rng: np.random.Generator, role: str) -> None:
    _plain(c, rng, role)
    if c.horizontal or role != "wall":
        return
    length = c.w * c.texel
    s = float(rng.uniform(0.3, 1.5))
    while True:
        pw = float(rng.uniform(0.42, 1.0))
        ph = float(rng.uniform(0.55, 1.1))
        if s + pw > length - 0.2:
            break
        z0 = float(rng.uniform(0.95, 1.3))
        if z0 + ph <= c.h * c.texel - 0.05:
            _poster(c, rng, s, z0, pw, ph)
        s += pw + float(rng.uniform(0.6, 3.0))


_POSTER_COLOURS = (
    (200, 40, 40),
    (30, 90, 180),
    (240, 200, 40),
    (40, 140, 70),
    (240, 240, 235),
    (30, 30, 35),
    (230, 120, 30),
    (120, 60, 150),
    (90, 180, 200),
    (210, 190, 150),
)


def _poster(c: _Canvas, rng: np.random.Generator, s0: float, z0: float, w: float, h: float) -> None:
    """One poster in picture coordinates: background, header, picture, text lines."""
    wp, hp = max(8, c.px(w)), max(8, c.px(h))
    pic = np.empty((hp, wp, 3), np.uint8)
    cols = rng.permutation(len(_POSTER_COLOURS))
    bg = np.array(_POSTER_COLOURS[cols[0]], np.float32)
    ink = np.array(_POSTER_COLOURS[cols[1]], np.float32)
    accent = np.array(_POSTER_COLOURS[cols[2]], np.float32)
    if abs(float(bg @ _LUMA) - float(ink @ _LUMA)) < 60:
        ink = (
            np.array((20, 20, 20), np.float32)
            if bg @ _LUMA > 128
            else np.array((245, 245, 240), np.float32)
        )
    ink_c = [int(v) for v in ink]
    pic[:] = bg
    m = max(1, int(0.04 * wp))
    # Header band with a title.
    hb = max(3, int(0.16 * hp))
    pic[m : m + hb, m : wp - m] = accent
    font = cv2.FONT_HERSHEY_SIMPLEX
    title = "".join(chr(int(v)) for v in rng.integers(65, 91, int(rng.integers(3, 8))))
    scale = max(0.15, 0.8 * hb / 22.0)
    cv2.putText(
        pic,
        title,
        (m + 1, m + hb - max(1, hb // 6)),
        font,
        scale,
        ink_c,
        max(1, int(round(scale * 2))),
        cv2.LINE_AA,
    )
    # Picture block: random shapes.
    y0, y1 = m + hb + m, int(0.62 * hp)
    if y1 - y0 > 4:
        block = np.empty((y1 - y0, wp - 2 * m, 3), np.uint8)
        block[:] = _POSTER_COLOURS[cols[3]]
        bh, bw = block.shape[:2]
        for _ in range(int(rng.integers(2, 6))):
            col = list(_POSTER_COLOURS[int(rng.integers(len(_POSTER_COLOURS)))])
            kind = int(rng.integers(3))
            cx, cy = int(rng.integers(0, bw)), int(rng.integers(0, bh))
            size = int(rng.integers(max(2, bh // 6), max(3, bh // 2)))
            if kind == 0:
                cv2.circle(block, (cx, cy), size, col, -1, cv2.LINE_AA)
            elif kind == 1:
                cv2.rectangle(
                    block, (cx - size, cy - size // 2), (cx + size, cy + size // 2), col, -1
                )
            else:
                step = max(2, size // 3)
                for k in range(0, bw, 2 * step):
                    cv2.rectangle(block, (k, cy), (k + step - 1, min(bh - 1, cy + size)), col, -1)
        pic[y0:y1, m : wp - m] = block
    # Text lines: words of random letters.
    y = int(0.62 * hp) + m
    line_h = max(3, int(0.07 * hp))
    tscale = max(0.12, 0.9 * line_h / 22.0)
    while y + line_h < hp - m:
        x = m
        while x < wp - 2 * m:
            word = "".join(chr(int(v)) for v in rng.integers(97, 123, int(rng.integers(2, 8))))
            (tw, _), _ = cv2.getTextSize(word, font, tscale, 1)
            if x + tw > wp - m:
                break
            cv2.putText(pic, word, (x, y + line_h), font, tscale, ink_c, 1, cv2.LINE_AA)
            x += tw + max(2, line_h // 2)
        y += int(1.6 * line_h)
    # Thin dark border (the poster's edge against the wall).
    pic[:1, :] = pic[-1:, :] = pic[:, :1] = pic[:, -1:] = (25, 25, 25)
    c0, r0 = c.px(s0), c.px(z0)
    c1, r1 = min(c.w, c0 + wp), min(c.h, r0 + hp)
    # Picture rows run downwards; texture rows run upwards.
    c.paint[r0:r1, c0:c1] = pic[::-1][: r1 - r0, : c1 - c0]
    c.alpha[r0:r1, c0:c1] = 1.0


def _brick(c: _Canvas, rng: np.random.Generator, role: str) -> None:
    length = c.w * c.texel
    n = max(1, int(round(length / 0.225)))
    bl = length / n
    bh = 0.075
    rows = np.arange(c.h)
    cols = np.arange(c.w)
    course = (rows * c.texel // bh).astype(np.int64)
    zin = (rows * c.texel) % bh
    shift = np.where(course % 2 == 1, bl / 2, 0.0)
    sin_ = ((cols[None, :] * c.texel) + shift[:, None]) % length
    brick_id = (sin_ // bl).astype(np.int64)
    sin_b = sin_ % bl
    per = rng.normal(0.0, 0.09, (int(course.max()) + 1, n)).astype(np.float32)
    c.lum *= 1.0 + per[course[:, None], brick_id % n]
    mortar = (zin[:, None] < 0.011) | (sin_b < 0.011)
    c.lum[mortar] *= 1.28
    c.lum *= 1.0 + _multi_noise(rng, c, ((0.05, 0.05),))
    _fine(rng, c, 0.07)


def _panels(c: _Canvas, rng: np.random.Generator, role: str) -> None:
    length = c.w * c.texel
    if c.horizontal:
        # Suspended ceiling: 0.6 m acoustic tiles in a T-bar grid, pitted.
        n = max(1, int(round(length / 0.6)))
        step = length / n
        cols = (np.arange(c.w) * c.texel) % step
        rows = (np.arange(c.h) * c.texel) % step
        grid = (cols[None, :] < 0.02) | (rows[:, None] < 0.02)
        tile = ((np.arange(c.h) * c.texel) // step).astype(int)[:, None] * 131 + (
            (np.arange(c.w) * c.texel) // step
        ).astype(int)[None, :]
        per = rng.normal(0.0, 0.03, int(tile.max()) + 1).astype(np.float32)
        c.lum *= 1.0 + per[tile]
        pits = rng.random((c.h, c.w)) < 0.04
        c.lum[pits] *= 0.82
        c.lum[grid] *= 0.8
        _fine(rng, c, 0.04)
        return
    n = max(1, int(round(length / 1.2)))
    step = length / n
    cols = (np.arange(c.w) * c.texel) % step
    pid = ((np.arange(c.w) * c.texel) // step).astype(int)
    per = rng.normal(0.0, 0.05, n + 1).astype(np.float32)
    c.lum *= (1.0 + per[pid])[None, :]
    c.lum *= 1.0 + _multi_noise(rng, c, ((0.3, 0.02),))
    groove = cols < 0.015
    c.lum[:, groove] *= 0.55
    c.lum[:, (cols >= 0.015) & (cols < 0.025)] *= 1.12
    _fine(rng, c, 0.05)
    _scuffs(c, rng, 0.2)


def _wood(c: _Canvas, rng: np.random.Generator, role: str) -> None:
    grain = _band_noise(rng, c.h, c.w, max(0.5, 0.4 / c.texel), max(0.5, 0.006 / c.texel))
    rings = np.sin(6.0 * grain + 2.0 * _band_noise(rng, c.h, c.w, max(0.5, 0.1 / c.texel)))
    c.lum *= 1.0 + 0.07 * rings + 0.05 * grain
    plank = 0.14 if role in ("floor", "top") else 0.2
    n = max(1, int(round(c.h * c.texel / plank)))
    ph = c.h * c.texel / n
    rows = (np.arange(c.h) * c.texel) % ph
    pid = ((np.arange(c.h) * c.texel) // ph).astype(int)
    per = rng.normal(0.0, 0.08, n + 1).astype(np.float32)
    c.lum *= (1.0 + per[pid])[:, None]
    c.lum[rows < 0.006, :] *= 0.6
    if role in ("floor", "top"):
        # Staggered plank ends.
        plen = 1.2
        length = c.w * c.texel
        m = max(1, int(round(length / plen)))
        pl = length / m
        offs = rng.uniform(0, pl, n + 1)
        s = (np.arange(c.w)[None, :] * c.texel + offs[pid][:, None]) % pl
        c.lum[s < 0.006] *= 0.6
    _fine(rng, c, 0.05)


def _door_kind(c: _Canvas, rng: np.random.Generator, role: str) -> None:
    """'door' used on a wall or box: painted boarding with frames every metre."""
    _wood(c, rng, role)
    length = c.w * c.texel
    n = max(1, int(round(length / 1.0)))
    step = length / n
    cols = (np.arange(c.w) * c.texel) % step
    c.lum[:, cols < 0.04] *= 0.75
    c.lum[:, (cols >= 0.04) & (cols < 0.05)] *= 1.2


def _tiles(c: _Canvas, rng: np.random.Generator, role: str) -> None:
    length = c.w * c.texel
    size = 0.3 if c.horizontal else 0.15
    n = max(1, int(round(length / size)))
    step = length / n
    ncol = c.w * c.texel / step
    cols = (np.arange(c.w) * c.texel) % step
    rows = (np.arange(c.h) * c.texel) % step
    cid = ((np.arange(c.w) * c.texel) // step).astype(int)
    rid = ((np.arange(c.h) * c.texel) // step).astype(int)
    per = rng.normal(0.0, 0.07, (int(rid.max()) + 1, int(math.ceil(ncol)) + 1)).astype(np.float32)
    c.lum *= 1.0 + per[rid[:, None], cid[None, :]]
    c.lum *= 1.0 + _multi_noise(rng, c, ((0.04, 0.05),))
    speck = rng.random((c.h, c.w)) < 0.03
    c.lum[speck] *= rng.uniform(0.7, 1.2, int(speck.sum())).astype(np.float32)
    g = 0.006
    grout = (cols[None, :] < g) | (rows[:, None] < g)
    c.lum[grout] *= 0.7
    _fine(rng, c, 0.05)
    _scuffs(c, rng, 0.1)


def _carpet(c: _Canvas, rng: np.random.Generator, role: str) -> None:
    c.lum *= 1.0 + _multi_noise(rng, c, ((0.25, 0.05), (0.05, 0.06)))
    _fine(rng, c, 0.12)
    if c.horizontal:
        # Carpet tiles: the pile direction alternates, so brightness does.
        length = c.w * c.texel
        n = max(1, int(round(length / 0.5)))
        step = length / n
        cid = ((np.arange(c.w) * c.texel) // step).astype(int)
        rid = ((np.arange(c.h) * c.texel) // step).astype(int)
        chk = ((cid[None, :] + rid[:, None]) % 2).astype(np.float32)
        c.lum *= 1.0 + 0.05 * (chk - 0.5)
        seam = (((np.arange(c.w) * c.texel) % step) < 0.005)[None, :] | (
            ((np.arange(c.h) * c.texel) % step) < 0.005
        )[:, None]
        c.lum[seam] *= 0.85


def _concrete(c: _Canvas, rng: np.random.Generator, role: str) -> None:
    c.lum *= 1.0 + _multi_noise(rng, c, ((0.8, 0.05), (0.15, 0.05), (0.03, 0.04)))
    _fine(rng, c, 0.07)
    pores = rng.random((c.h, c.w)) < 0.01
    c.lum[pores] *= 0.6
    length = c.w * c.texel
    n = max(1, int(round(length / 1.2)))
    step = length / n
    cols = (np.arange(c.w) * c.texel) % step
    c.lum[:, cols < 0.008] *= 0.8
    if not c.horizontal:
        rows = (np.arange(c.h) * c.texel) % 0.6
        c.lum[rows < 0.006, :] *= 0.88


def _glass(c: _Canvas, rng: np.random.Generator, role: str) -> None:
    """A dark display-case front: reflections, a metal frame, goods behind."""
    c.lum *= 0.55
    rr, cc = np.mgrid[0 : c.h, 0 : c.w].astype(np.float32)
    diag = (cc + 0.6 * rr) * c.texel
    phase = float(rng.uniform(0, 10))
    streak = np.maximum(0.0, np.sin(2 * math.pi * diag / 0.9 + phase)) ** 8
    c.lum *= 1.0 + 0.9 * streak.astype(np.float32)
    c.lum *= 1.0 + _multi_noise(rng, c, ((0.3, 0.04),))
    _fine(rng, c, 0.04)
    if c.horizontal:
        return
    # Goods on shelves behind the glass: soft coloured blobs.
    height = c.h * c.texel
    for _ in range(int(c.w * c.texel / 0.15)):
        s = float(rng.uniform(0, c.w * c.texel - 0.1))
        z = float(rng.uniform(0.15, max(0.2, height - 0.2)))
        col = _POSTER_COLOURS[int(rng.integers(len(_POSTER_COLOURS)))]
        c.paint_rect(
            s,
            z,
            s + float(rng.uniform(0.04, 0.1)),
            z + float(rng.uniform(0.04, 0.12)),
            tuple(0.55 * v for v in col),
            0.7,
        )
    # Metal frame: bright top and bottom rails.
    c.paint_rect(0.0, 0.0, c.w * c.texel, 0.06, (190, 190, 195), 1.0)
    c.paint_rect(0.0, height - 0.04, c.w * c.texel, height, (190, 190, 195), 1.0)


def _fabric(c: _Canvas, rng: np.random.Generator, role: str) -> None:
    rr, cc = np.mgrid[0 : c.h, 0 : c.w]
    weave = (((rr // 1) + (cc // 1)) % 2).astype(np.float32) - 0.5
    c.lum *= 1.0 + 0.05 * weave
    c.lum *= 1.0 + _multi_noise(rng, c, ((0.2, 0.05), (0.04, 0.05)))
    _fine(rng, c, 0.08)
    if not c.horizontal:
        # Seams and folds.
        length = c.w * c.texel
        n = max(1, int(round(length / 0.45)))
        step = length / n
        cols = (np.arange(c.w) * c.texel) % step
        c.lum[:, cols < 0.01] *= 0.75


def _marble(c: _Canvas, rng: np.random.Generator, role: str) -> None:
    turb = _multi_noise(rng, c, ((0.5, 1.0), (0.12, 0.5), (0.03, 0.25)))
    rr, cc = np.mgrid[0 : c.h, 0 : c.w].astype(np.float32)
    length = c.w * c.texel
    k = 2 * math.pi * max(1, int(round(length / 0.7))) / length
    v = np.abs(np.sin(k * cc * c.texel + 0.35 * k * rr * c.texel * 0 + 2.5 * turb))
    veins = np.exp(-v / 0.06).astype(np.float32)
    c.lum *= 1.0 - 0.35 * veins
    c.lum *= 1.0 + 0.03 * turb
    _fine(rng, c, 0.03)
    n = max(1, int(round(length / 0.6)))
    step = length / n
    cols = (np.arange(c.w) * c.texel) % step
    c.lum[:, cols < 0.004] *= 0.75
    if c.horizontal:
        rows = (np.arange(c.h) * c.texel) % step
        c.lum[rows < 0.004, :] *= 0.75


_PAINTERS = {
    "plain": _plain,
    "posters": _posters,
    "brick": _brick,
    "panels": _panels,
    "wood": _wood,
    "door": _door_kind,
    "tiles": _tiles,
    "carpet": _carpet,
    "concrete": _concrete,
    "glass": _glass,
    "fabric": _fabric,
    "marble": _marble,
}
assert set(_PAINTERS) == set(TEXTURES), "every world texture needs a painter"


# --------------------------------------------------------------------------- marks


def _scuffs(c: _Canvas, rng: np.random.Generator, per_metre: float) -> None:
    """Sparse soft marks (dirt, scuffs) that make places distinguishable."""
    area_len = c.w * c.texel
    for _ in range(int(rng.poisson(per_metre * area_len))):
        s = float(rng.uniform(0, area_len))
        z = float(rng.uniform(0, c.h * c.texel))
        r = float(rng.uniform(0.02, 0.12))
        f = float(rng.uniform(0.82, 0.94)) if rng.random() < 0.8 else float(rng.uniform(1.05, 1.1))
        c.rect_lum(s - r, z - r / 3, s + r, z + r / 3, f)


def _wall_marks(c: _Canvas, rng: np.random.Generator, surface: Surface) -> None:
    """Switches, sockets, signs and notices: the small marks of real walls."""
    length = c.w * c.texel
    height = c.h * c.texel
    s = float(rng.uniform(0.5, 3.0))
    while s < length - 0.5:
        kind = int(rng.integers(4))
        if kind == 0 and height > 1.3:  # light switch
            c.paint_rect(s, 1.05, s + 0.08, 1.17, (238, 238, 232), 1.0)
            c.paint_rect(s + 0.03, 1.09, s + 0.05, 1.13, (150, 150, 150), 1.0)
        elif kind == 1:  # socket
            c.paint_rect(s, 0.25, s + 0.08, 0.33, (236, 236, 230), 1.0)
            c.paint_rect(s + 0.02, 0.28, s + 0.06, 0.30, (60, 60, 60), 1.0)
        elif kind == 2 and height > 2.2:  # exit sign / room sign
            col = (30, 150, 60) if rng.random() < 0.5 else (30, 60, 150)
            c.paint_rect(s, 1.9, s + 0.3, 2.05, col, 1.0)
            c.paint_rect(s + 0.04, 1.95, s + 0.26, 2.0, (240, 240, 240), 1.0)
        elif height > 1.8:  # a pinned notice
            c.paint_rect(s, 1.3, s + 0.21, 1.6, (245, 245, 238), 1.0)
            for k in range(6):
                z = 1.35 + 0.04 * k
                c.paint_rect(
                    s + 0.03,
                    z,
                    s + 0.03 + float(rng.uniform(0.08, 0.16)),
                    z + 0.012,
                    (50, 50, 60),
                    1.0,
                )
        s += float(rng.uniform(1.5, 5.0))


def _skirting(c: _Canvas, surface: Surface) -> None:
    """A dark skirting board with a light top edge at the foot of the wall."""
    dark = surface.grey > 90.0
    col = (52, 46, 42) if dark else (200, 196, 188)
    top = (0.8 * col[0] + 50, 0.8 * col[1] + 50, 0.8 * col[2] + 50) if dark else (120, 118, 112)
    c.paint_rect(0.0, 0.0, c.w * c.texel, SKIRTING_HEIGHT, col, 1.0)
    c.paint_rect(0.0, SKIRTING_HEIGHT - 0.012, c.w * c.texel, SKIRTING_HEIGHT, top, 1.0)


def _ceiling_lights(c: _Canvas, rng: np.random.Generator) -> None:
    """Bright light panels in the ceiling, on a 2.4 m grid."""
    length = c.w * c.texel
    n = max(1, int(round(length / 2.4)))
    step = length / n
    for i in range(n):
        for j in range(n):
            s, y = i * step + 0.6, j * step + 0.9
            c.paint_rect(s, y, s + 0.6, y + 1.2, (255, 255, 250), 1.0)
            c.paint_rect(s, y + 0.58, s + 0.6, y + 0.62, (200, 200, 200), 1.0)
