"""Benchmark of the edge pipeline: speed of detection + matching, and precision.

``python launch.py bench edges`` times vertical-edge detection on both
images of a 320x240 stereo pair plus edge stereo matching (median over
repeats, with a per-stage table; the bar is 5 ms) and measures the match
precision: the fraction of matches whose disparity is within 1 pixel of the
ground truth. Frames come from the simulator's renderer when it is present
(``robot.sim.render``) and from synthetic horizon-line scenes otherwise.

The synthetic scenes are 1-D: vertical planar facets seen at camera height
(segments in the reference camera's x-z plane) with piecewise-constant grey
textures, ray-cast into both cameras with super-sampling (the pixel's box
integration), blurred by a Gaussian lens and corrupted with pixel noise.
Vertical edges of such a scene are image columns, as in a real level camera.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robot.core.camera import CameraMount, MountedCamera, PinholeCamera, TrinocularHead
from robot.core.config import REPO_ROOT, Config, EdgeConfig, EdgeStereoConfig, load_config
from robot.core.geometry import SE2
from robot.perception import edge_stereo as es
from robot.perception import edges as ed
from robot.perception.edges import band_rows

BAR_MS = 5.0
"""Speed bar of issue 3: median detection + matching per 320x240 pair, ms."""


# --------------------------------------------------------------------------- synthetic scenes


@dataclass(frozen=True)
class Facet:
    """A vertical planar strip of the scene, seen along the horizon line.

    Coordinates are in the reference camera's optical frame seen from above:
    x to the right, z forward, metres. The texture is piecewise constant
    along the strip: ``greys[k]`` between ``breaks[k-1]`` and ``breaks[k]``
    (fractions 0..1 of the way from end 0 to end 1).
    """

    x0: float
    z0: float
    x1: float
    z1: float
    greys: tuple[float, ...]
    """Grey levels of the texture pieces, 0-255; one more than ``breaks``."""
    breaks: tuple[float, ...] = ()
    """Increasing fractions (0..1) along the strip where the grey level changes."""
    right_greys: tuple[float, ...] | None = None
    """Grey levels the right camera sees instead (a view-dependent reflection);
    None = the same as ``greys``."""


@dataclass(frozen=True)
class Mark:
    """An additive grey-level change seen by one camera only (a glint, a reflection)."""

    u0: float
    """First column covered, pixels."""
    u1: float
    """Last column covered, pixels."""
    delta: float
    """Added grey level."""


@dataclass(frozen=True)
class LineScene:
    """A 1-D scene: facets in front of a uniform background at infinity."""

    facets: tuple[Facet, ...]
    background: float = 128.0
    """Grey level where no facet is hit."""
    ref_marks: tuple[Mark, ...] = ()
    """Marks added to the reference image only."""
    right_marks: tuple[Mark, ...] = ()
    """Marks added to the right image only."""


@dataclass(frozen=True)
class SyntheticPair:
    """A rendered stereo pair with its ground truth."""

    ref: NDArray[np.uint8]
    """Reference image (H, W)."""
    right: NDArray[np.uint8]
    """Right image (H, W)."""
    depth: NDArray[np.float64]
    """True depth along the reference camera's horizon, per column (W,), m (inf = none)."""
    ref_line: NDArray[np.float64]
    """Noise-free reference horizon line (W,), grey levels."""
    right_line: NDArray[np.float64]
    """Noise-free right horizon line (W,), grey levels."""


def render_line(
    scene: LineScene,
    camera_x: float,
    fx: float,
    cx: float,
    width: int,
    psf_sigma: float,
    right_view: bool = False,
    supersample: int = 16,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Horizon line (W,) and depth at pixel centres (W,) of a camera at ``camera_x``.

    The camera looks along +z from ``(camera_x, 0)``; each pixel averages
    ``supersample`` rays across its width after a Gaussian lens blur of
    ``psf_sigma`` pixels. ``right_view`` selects the facets' ``right_greys``.
    """
    n = width * supersample
    u = (np.arange(n, dtype=np.float64) + 0.5) / supersample - 0.5
    grey, _ = _cast(scene, camera_x, (u - cx) / fx, right_view)
    if psf_sigma > 0:
        rad = int(math.ceil(4 * psf_sigma * supersample))
        k = np.exp(-0.5 * (np.arange(-rad, rad + 1) / (psf_sigma * supersample)) ** 2)
        k /= k.sum()
        grey = np.convolve(np.pad(grey, rad, mode="edge"), k, mode="valid")
    line = grey.reshape(width, supersample).mean(axis=1)
    _, depth = _cast(scene, camera_x, (np.arange(width) - cx) / fx)
    return line, depth


def _cast(
    scene: LineScene, camera_x: float, slopes: NDArray[np.float64], right_view: bool = False
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Grey level and depth of the nearest facet along rays ``x = camera_x + slope z``."""
    grey = np.full(slopes.shape, float(scene.background))
    depth = np.full(slopes.shape, np.inf)
    for f in scene.facets:
        ex, ez = f.x1 - f.x0, f.z1 - f.z0
        # camera_x + s*lam = x0 + t*ex ; lam = z0 + t*ez  ->  t (ex - s ez) = camera_x - x0 + s z0
        den = ex - slopes * ez
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (camera_x - f.x0 + slopes * f.z0) / den
        z = f.z0 + t * ez
        hit = (np.abs(den) > 1e-12) & (t >= 0.0) & (t <= 1.0) & (z > 1e-6) & (z < depth)
        piece = np.searchsorted(np.asarray(f.breaks, dtype=np.float64), t[hit], side="right")
        greys = f.right_greys if right_view and f.right_greys is not None else f.greys
        grey[hit] = np.asarray(greys, dtype=np.float64)[piece]
        depth[hit] = z[hit]
    return grey, depth


def render_pair(
    scene: LineScene,
    head: TrinocularHead,
    rng: np.random.Generator,
    noise: float = 2.0,
    psf_sigma: float = 0.5,
    gain_right: float = 1.0,
) -> SyntheticPair:
    """Render ``scene`` into the head's reference and right cameras.

    Every row of an image shows the same horizon line (vertical edges are
    columns) plus independent Gaussian pixel noise of ``noise`` grey levels;
    ``gain_right`` scales the right camera's brightness.
    """
    k = head.intrinsics
    ref_line, depth = render_line(scene, 0.0, k.fx, k.cx, k.width, psf_sigma)
    right_line, _ = render_line(
        scene, head.baseline_right, k.fx, k.cx, k.width, psf_sigma, right_view=True
    )
    right_line = right_line * gain_right
    ref_line = ref_line + _marks(scene.ref_marks, k.width)
    right_line = right_line + _marks(scene.right_marks, k.width)

    def image(line: NDArray[np.float64]) -> NDArray[np.uint8]:
        img = np.broadcast_to(line, (k.height, k.width)) + rng.normal(0.0, noise, k.shape)
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)

    return SyntheticPair(image(ref_line), image(right_line), depth, ref_line, right_line)


def _marks(marks: Sequence[Mark], width: int) -> NDArray[np.float64]:
    out = np.zeros(width)
    u = np.arange(width)
    for m in marks:
        out[(u >= m.u0) & (u <= m.u1)] += m.delta
    return out


def panel_wall(
    x0: float,
    z0: float,
    x1: float,
    z1: float,
    rng: np.random.Generator,
    pieces: int,
    grey_range: tuple[float, float] = (40.0, 220.0),
) -> Facet:
    """A facet split into ``pieces`` panels of random grey levels at random breaks."""
    breaks = np.sort(rng.uniform(0.02, 0.98, pieces - 1)) if pieces > 1 else np.zeros(0)
    greys = rng.uniform(grey_range[0], grey_range[1], pieces)
    return Facet(x0, z0, x1, z1, tuple(greys.tolist()), tuple(breaks.tolist()))


def hallway_scene(rng: np.random.Generator) -> LineScene:
    """A random hallway: two long side walls with panels, doors and posters,
    an end wall, and sometimes a pillar or a thin pole in between."""
    left_x = -rng.uniform(0.8, 1.4)
    right_x = rng.uniform(0.8, 1.4)
    end_z = rng.uniform(8.0, 20.0)
    facets = [
        panel_wall(left_x, end_z, left_x, 0.3, rng, int(rng.integers(6, 16))),
        panel_wall(right_x, 0.3, right_x, end_z, rng, int(rng.integers(6, 16))),
        panel_wall(left_x, end_z, right_x, end_z, rng, int(rng.integers(2, 7))),
    ]
    if rng.random() < 0.6:
        px = rng.uniform(left_x + 0.4, right_x - 0.4)
        pz = rng.uniform(1.5, 5.0)
        hw = rng.uniform(0.1, 0.25)
        g = float(rng.uniform(30.0, 230.0))
        facets.insert(0, Facet(px - hw, pz, px + hw, pz, (g,)))
    return LineScene(tuple(facets), background=float(rng.uniform(60, 200)))


# --------------------------------------------------------------------------- measurement


@dataclass(frozen=True)
class Frame:
    """One stereo pair with its true depth along the reference horizon."""

    ref: NDArray[np.uint8]
    right: NDArray[np.uint8]
    depth: NDArray[np.float64]
    """True depth of the reference camera's averaging band (R, W) or of its
    horizon row (W,), m (inf = nothing)."""


def correct_matches(
    matches: es.EdgeMatches, depth: NDArray[np.float64], head: TrinocularHead, tol: float = 1.0
) -> NDArray[np.bool_]:
    """Which matches (N,) have a disparity within ``tol`` pixels of the truth.

    ``depth`` is the true depth of the rows the detector averages (R, W), or
    of the horizon row only (W,). An edge lies on the boundary between two
    columns, an occluding edge belongs to the nearer surface, and an edge may
    come from any row of the averaging band (a sign, a table top), so the
    truth is every surface seen within one column of the edge in the band,
    and any of them may agree.
    """
    d2 = np.atleast_2d(depth)
    w = d2.shape[1]
    u = np.rint(matches.u_ref).astype(np.intp)
    cols = np.clip(u[:, None] + np.arange(-1, 2)[None, :], 0, w - 1)  # (N, 3)
    true_d = head.disparity_from_depth(d2[:, cols])  # (R, N, 3)
    err = np.abs(true_d - matches.disparity[None, :, None])
    return np.any(err <= tol, axis=(0, 2))


def synthetic_frames(
    head: TrinocularHead, n: int, seed: int, noise: float, psf_sigma: float
) -> list[Frame]:
    """``n`` random hallway pairs rendered into the head's cameras."""
    rng = np.random.default_rng(seed)
    frames = []
    for _ in range(n):
        pair = render_pair(hallway_scene(rng), head, rng, noise=noise, psf_sigma=psf_sigma)
        frames.append(Frame(pair.ref, pair.right, pair.depth))
    return frames


def rendered_frames(cfg: Config, world: str, n: int, seed: int) -> list[Frame]:
    """``n`` frames of the simulator's renderer at random reachable poses of ``world``.

    Poses are drawn (seeded) among the cells the robot's centre can reach
    from the start, with random headings; the truth is the renderer's depth
    along the reference camera's horizon row. Raises ImportError when the
    simulator is not available.
    """
    from robot.core.camera import Rig
    from robot.sim.render import Renderer
    from robot.sim.truth import reachable_centres
    from robot.sim.worldfile import load_world

    w = load_world(world)
    rig = Rig.from_config(cfg.rig)
    renderer = Renderer(w, rig, cfg.sim)
    reach = reachable_centres(w, cfg.body.radius, 0.1, cfg.body.height)
    rows, cols = np.nonzero(reach.free)
    centres = reach.cell_centers(rows, cols)
    rng = np.random.default_rng(seed)
    k = rig.stereo.intrinsics
    r0, r1 = band_rows(k.height, rig.stereo.reference.horizon_row(), cfg.perception.edges.band_rows)
    frames = []
    for i in range(n):
        x, y = centres[int(rng.integers(0, centres.shape[0]))]
        pose = SE2(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
        views = renderer.render(pose, float(i), rng)
        depth = renderer.depth("ref", views.cast)[r0:r1].astype(np.float64)
        frames.append(Frame(views.ref, views.right, depth))
    return frames


MIDDLEBURY = (
    ("tsukuba", "im3.png", "im4.png", "disp3.pgm", 16.0),
    ("venus", "im2.png", "im6.png", "disp2.pgm", 8.0),
    ("teddy", "im2.png", "im6.png", "disp2.png", 4.0),
)
"""Middlebury pairs in ``shared/data/middlebury``: name, left, right, truth, scale."""


def band_precision(
    left: NDArray[np.uint8],
    right: NDArray[np.uint8],
    truth: NDArray[np.float64],
    edge_cfg: EdgeConfig,
    stereo_cfg: EdgeStereoConfig,
    row_step: int,
) -> tuple[int, int]:
    """(matches with known truth, correct ones) over bands every ``row_step`` rows.

    Any rectified pair works: every band of ``edge_cfg.band_rows`` rows is
    used as a horizon line. ``truth`` is the left image's disparity (H, W),
    pixels, 0 or less = unknown. A match is correct when it is within 1
    pixel of a known truth within one column in its band.
    """
    h, w = left.shape
    k = PinholeCamera(w, h, 1.0, 1.0, 0.5 * (w - 1), 0.5 * (h - 1))
    mount = CameraMount()
    # Only disparities are evaluated: the head's focal length and baseline are placeholders.
    head = TrinocularHead(
        MountedCamera("ref", k, mount), MountedCamera("right", k, mount), None, 1.0, 0.0
    )
    n = good = 0
    margin = edge_cfg.band_rows
    for row in range(margin, h - margin, row_step):
        le = ed.detect_image_edges(left, float(row), edge_cfg)
        re = ed.detect_image_edges(right, float(row), edge_cfg)
        m = es.match_edges(le, re, stereo_cfg, head)
        r0, r1 = band_rows(h, float(row), edge_cfg.band_rows)
        u = np.rint(m.u_ref).astype(np.intp)
        cols = np.clip(u[:, None] + np.arange(-1, 2)[None, :], 0, w - 1)
        gt = truth[r0:r1][:, cols]  # (R, N, 3)
        known = gt > 0
        close = known & (np.abs(gt - m.disparity[None, :, None]) <= 1.0)
        has = np.any(known, axis=(0, 2))
        n += int(has.sum())
        good += int(np.any(close, axis=(0, 2)).sum())
    return n, good


def middlebury_precision(
    folder: Path, edge_cfg: EdgeConfig, stereo_cfg: EdgeStereoConfig, row_step: int = 6
) -> list[tuple[str, int, int]]:
    """(name, matches, correct) on the Middlebury pairs found under ``folder``."""
    import cv2

    out = []
    for name, lname, rname, gname, scale in MIDDLEBURY:
        d = folder / name
        left = cv2.imread(str(d / lname), cv2.IMREAD_GRAYSCALE)
        right = cv2.imread(str(d / rname), cv2.IMREAD_GRAYSCALE)
        gt = cv2.imread(str(d / gname), cv2.IMREAD_GRAYSCALE)
        if left is None or right is None or gt is None:
            continue
        wide = dataclasses.replace(stereo_cfg, max_disparity=max(stereo_cfg.max_disparity, 64.0))
        n, good = band_precision(
            left, right, gt.astype(np.float64) / scale, edge_cfg, wide, row_step
        )
        out.append((name, n, good))
    return out


@dataclass
class StageTimes:
    """Per-stage wall-clock times of repeated runs, seconds."""

    samples: dict[str, list[float]] = field(default_factory=dict)

    def add(self, name: str, seconds: float) -> None:
        self.samples.setdefault(name, []).append(seconds)

    def median_ms(self, name: str) -> float:
        return 1e3 * float(np.median(self.samples[name]))


def run_pipeline_timed(
    frame: Frame,
    edge_cfg: EdgeConfig,
    stereo_cfg: EdgeStereoConfig,
    head: TrinocularHead,
    times: StageTimes,
) -> es.EdgeMatches:
    """Run detection + matching stage by stage, recording each stage's time."""
    clock = time.perf_counter
    row = head.reference.horizon_row()
    cpu0 = time.process_time()
    total0 = clock()

    def timed(name: str, fn: Callable[..., Any], *a: Any) -> Any:
        t0 = clock()
        out = fn(*a)
        times.add(name, clock() - t0)
        return out

    left = timed("detect ref", ed.detect_image_edges, frame.ref, row, edge_cfg)
    right = timed("detect right", ed.detect_image_edges, frame.right, row, edge_cfg)
    props = timed("propose", es.propose_matches, left, right, stereo_cfg)
    links = timed("links", es.link_matches, left, right, props, stereo_cfg)
    groups = timed("groups", es.group_support, props, links)
    dec = timed("decide", es.decide_matches, left, right, props, links, groups, stereo_cfg)
    out = timed("output", es.build_matches, left, right, props, dec, head, stereo_cfg, 0.0)
    times.add("total", clock() - total0)
    times.add("total (cpu)", time.process_time() - cpu0)
    return out


def add_args(parser: argparse.ArgumentParser) -> None:
    """Options of ``bench edges``."""
    parser.add_argument("--frames", type=int, default=20, help="stereo pairs to measure")
    parser.add_argument("--repeat", type=int, default=20, help="timed runs per pair")
    parser.add_argument("--seed", type=int, default=0, help="seed of scenes and noise")
    parser.add_argument("--noise", type=float, default=2.0, help="synthetic pixel noise, grey")
    parser.add_argument("--world", default="hallway", help="world for rendered frames")
    parser.add_argument(
        "--synthetic", action="store_true", help="use synthetic scenes even if a renderer exists"
    )
    parser.add_argument("--config", default=None, help="config.yaml to use")
    parser.add_argument(
        "--shared-data",
        default=os.environ.get("ROBOT_SHARED_DATA", str(REPO_ROOT.parent / "shared" / "data")),
        help="folder with middlebury/ for the real-image precision (skipped when absent)",
    )


def run(args: argparse.Namespace) -> int:
    """Run the benchmark, print the tables; 0 when the speed bar is met, 1 otherwise."""
    cfg = load_config(args.config)
    head = TrinocularHead.from_config(cfg.rig)
    source = "synthetic hallway scenes"
    frames: list[Frame] = []
    if not args.synthetic:
        try:
            frames = rendered_frames(cfg, args.world, args.frames, args.seed)
            source = f"simulator renderer, world {args.world}"
        except ImportError as exc:
            print(f"renderer not usable ({type(exc).__name__}: {exc}); using synthetic scenes")
    if not frames:
        frames = synthetic_frames(
            head, args.frames, args.seed, args.noise, cfg.perception.edges.psf_sigma
        )

    pcfg = cfg.perception
    times = StageTimes()
    n_match = n_correct = 0
    n_left = n_right = 0
    for frame in frames:
        out = es.match_frame(frame.ref, frame.right, pcfg.edges, pcfg.edge_stereo, head, 0.0)
        ok = correct_matches(out, frame.depth, head)
        n_match += len(out)
        n_correct += int(ok.sum())
        n_left += len(out.left_edges)
        n_right += len(out.right_edges)
        for _ in range(args.repeat):
            run_pipeline_timed(frame, pcfg.edges, pcfg.edge_stereo, head, times)

    k = head.intrinsics
    print(
        f"edge pipeline benchmark: {len(frames)} pairs {k.width}x{k.height} ({source}), "
        f"{args.repeat} runs each"
    )
    print(f"{'stage':<14}{'median ms':>10}{'p90 ms':>10}")
    for name in times.samples:
        p90 = 1e3 * float(np.percentile(times.samples[name], 90))
        print(f"{name:<14}{times.median_ms(name):>10.3f}{p90:>10.3f}")
    total = times.median_ms("total")
    precision = n_correct / n_match if n_match else float("nan")
    print(f"edges per image: {n_left / len(frames):.1f} ref, {n_right / len(frames):.1f} right")
    print(f"matches per frame: {n_match / len(frames):.1f}")
    print(f"match precision (|d - d_true| <= 1 px): {precision:.3f} ({n_correct}/{n_match})")
    mb = Path(args.shared_data) / "middlebury"
    if mb.is_dir():
        for name, n, good in middlebury_precision(mb, pcfg.edges, pcfg.edge_stereo):
            prec = good / n if n else float("nan")
            print(
                f"real images, Middlebury {name}: {n} matches in bands every 6 rows, "
                f"precision {prec:.3f}"
            )
    else:
        print(f"real images: no {mb}, skipped")
    verdict = "PASS" if total < BAR_MS else "FAIL"
    print(f"speed bar: median {total:.3f} ms per pair < {BAR_MS:.1f} ms: {verdict}")
    return 0 if total < BAR_MS else 1
