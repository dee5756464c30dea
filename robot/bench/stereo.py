"""Dense stereo against ground truth and OpenCV: Middlebury quality and trinocular speed.

``python launch.py bench stereo --middlebury DIR [--motorcycle] [--json FILE] [--speed]``

Quality: the project's matcher in binocular mode (``project``, the robot's
settings from config.yaml; only the disparity range is set per data set, from
its largest true disparity) runs beside OpenCV's StereoBM (block 11, default
settings) and StereoSGBM (block 5, 3-way, the settings of OpenCV's
stereo_match sample) on every Middlebury set in DIR and, with
``--motorcycle``, on scikit-image's motorcycle pair. Per set and method it
reports bad-1 and bad-2 (percent of known ground-truth pixels off by more
than 1 or 2 px, pixels without an estimate counted bad), the density and
the median time per pair.

Speed (``--speed``): trinocular matching of one 320x240 triple with 64
disparities against two StereoBM calls (one per baseline: the right pair,
and the top pair transposed so its epipolar lines are rows), timed
alternately in the same run. The triple comes from the simulator's renderer
(``robot.sim.render``) when it is present, else from a synthetic textured
scene.

Bars (issue 4): bad-2 at least 5 points below StereoBM and at most 3 points
above StereoSGBM on every set; trinocular time at most twice the two
StereoBM calls. The exit code is 0 when every bar measured is met.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from robot.bench.middlebury import StereoPair, find_middlebury_sets, load_motorcycle, score
from robot.core.camera import TrinocularHead
from robot.core.config import Config, load_config, parse_override
from robot.perception.dense_stereo import StereoParams, compute_disparity

METHODS = ("project", "StereoBM", "StereoSGBM")
"""Methods compared, in the order they are reported."""

BM_BLOCK = 11
"""StereoBM block size of the reference figures."""
SGBM_BLOCK = 5
"""StereoSGBM block size of the reference figures."""

BETTER_THAN_BM = 5.0
"""bad-2 must be at least this many points below StereoBM's."""
NEAR_SGBM = 3.0
"""bad-2 may exceed StereoSGBM's by at most this many points."""
SPEED_RATIO = 2.0
"""Trinocular time may be at most this multiple of two StereoBM calls."""

SPEED_SIZE = (240, 320)
"""(H, W) of the speed triple."""
SPEED_DISPARITIES = 64
"""Disparities of the speed comparison."""


# --------------------------------------------------------------------------- matchers


Matcher = Callable[[NDArray[np.uint8], NDArray[np.uint8]], NDArray[np.float32]]


def _opencv_disparity(raw: NDArray[np.int16]) -> NDArray[np.float32]:
    """OpenCV's fixed-point disparity (x16) to pixels, NaN where invalid (< 0)."""
    d = raw.astype(np.float32) / 16.0
    d[raw < 0] = np.nan
    return d


def stereo_bm(num_disparities: int) -> Matcher:
    """OpenCV StereoBM, block 11, default settings."""
    bm = cv2.StereoBM_create(numDisparities=num_disparities, blockSize=BM_BLOCK)
    return lambda left, right: _opencv_disparity(bm.compute(left, right))


def stereo_sgbm(num_disparities: int) -> Matcher:
    """OpenCV StereoSGBM, block 5, 3-way, the stereo_match sample's settings."""
    area = SGBM_BLOCK * SGBM_BLOCK
    sgbm = cv2.StereoSGBM_create(
        minDisparity=0,
        numDisparities=num_disparities,
        blockSize=SGBM_BLOCK,
        P1=8 * area,
        P2=32 * area,
        disp12MaxDiff=1,
        uniquenessRatio=10,
        speckleWindowSize=100,
        speckleRange=32,
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    )
    return lambda left, right: _opencv_disparity(sgbm.compute(left, right))


def project_matcher(cfg: Config, num_disparities: int) -> Matcher:
    """The robot's matcher in binocular mode with the config's settings."""
    params = StereoParams.from_config(cfg.perception.dense_stereo, 0.0, num_disparities)
    return lambda left, right: compute_disparity(left, right, None, params).disparity


def make_matchers(cfg: Config, num_disparities: int) -> dict[str, Matcher]:
    """The three methods for one disparity range."""
    return {
        "project": project_matcher(cfg, num_disparities),
        "StereoBM": stereo_bm(num_disparities),
        "StereoSGBM": stereo_sgbm(num_disparities),
    }


# --------------------------------------------------------------------------- quality


@dataclass(frozen=True)
class Result:
    """One row of the quality table."""

    set: str
    method: str
    bad1: float
    """Percent of known pixels off by more than 1 px."""
    bad2: float
    """Percent of known pixels off by more than 2 px."""
    density: float
    """Percent of known pixels with an estimate."""
    median_ms: float
    """Median time per pair, ms."""


def _timed(fn: Callable[[], Any], repeat: int) -> tuple[Any, list[float]]:
    """Result of ``fn`` and the wall times of ``repeat`` calls after one warm-up, s."""
    out = fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, times


def evaluate_pair(pair: StereoPair, cfg: Config, repeat: int) -> list[Result]:
    """Every method on one pair, with its disparity range from the pair's truth."""
    nd = pair.disparity_range()
    rows = []
    for name, match in make_matchers(cfg, nd).items():
        disp, times = _timed(lambda m=match: m(pair.left, pair.right), repeat)
        s = score(disp, pair.truth)
        rows.append(
            Result(pair.name, name, s.bad1, s.bad2, s.density, 1e3 * float(np.median(times)))
        )
    return rows


def quality_bars(results: list[Result]) -> dict[str, dict[str, Any]]:
    """Per set: project's bad-2 against the StereoBM and StereoSGBM bars."""
    out: dict[str, dict[str, Any]] = {}
    for set_name in dict.fromkeys(r.set for r in results):
        by = {r.method: r.bad2 for r in results if r.set == set_name}
        if not all(m in by for m in METHODS):
            continue
        limit = min(by["StereoBM"] - BETTER_THAN_BM, by["StereoSGBM"] + NEAR_SGBM)
        out[set_name] = {
            "project_bad2": by["project"],
            "limit": limit,
            "met": by["project"] <= limit,
            "at_or_below_sgbm": by["project"] <= by["StereoSGBM"],
        }
    return out


# --------------------------------------------------------------------------- speed


@dataclass(frozen=True)
class Triple:
    """A trinocular image set for the speed comparison."""

    ref: NDArray[np.uint8]
    right: NDArray[np.uint8]
    top: NDArray[np.uint8]
    source: str
    """Where the images came from."""


def textured_image(
    shape: tuple[int, int], rng: np.random.Generator, blur: float = 1.2
) -> NDArray[np.float32]:
    """A random grey texture (H, W) float32, 0-255, with detail at several scales."""
    h, w = shape
    img = np.zeros(shape, np.float32)
    for scale, weight in ((1, 0.5), (4, 0.3), (16, 0.2)):
        small = rng.random((h // scale + 2, w // scale + 2)).astype(np.float32)
        img += (
            weight
            * cv2.resize(small, (w + 2 * scale, h + 2 * scale), interpolation=cv2.INTER_CUBIC)[
                scale : scale + h, scale : scale + w
            ]
        )
    if blur > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    img -= img.min()
    img *= 255.0 / max(float(img.max()), 1e-6)
    return img


def warp_views(
    texture: NDArray[np.float32], disparity: NDArray[np.float64], top_ratio: float
) -> tuple[NDArray[np.uint8], NDArray[np.uint8], NDArray[np.uint8]]:
    """Reference, right and top views of ``texture`` painted on a surface of
    per-pixel ``disparity`` (H, W) given in the *other* views' coordinates
    (the right view samples the texture at x + d, the top view at y - d * ratio)."""
    h, w = texture.shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    d = disparity.astype(np.float32)
    right = cv2.remap(texture, xx + d, yy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    top = cv2.remap(
        texture, xx, yy - d * np.float32(top_ratio), cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT
    )

    def grey(a: NDArray[np.float32]) -> NDArray[np.uint8]:
        return np.clip(np.round(a), 0, 255).astype(np.uint8)

    return grey(texture), grey(right), grey(top)


def synthetic_triple(top_ratio: float, seed: int) -> Triple:
    """A textured plane slanted like a floor: disparity 4..40 px down the rows.

    With disparity ``d(v) = a + b v`` linear in the reference row, the right
    view samples the texture at ``(u + d(v), v)`` and the top view at row
    ``(v' - a * r) / (1 + b * r)`` (r = ``top_ratio``): an exact scene.
    """
    rng = np.random.default_rng(seed)
    h, w = SPEED_SIZE
    tex = textured_image((h, w), rng)
    a, b = 4.0, 36.0 / (h - 1)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    right = cv2.remap(tex, xx + np.float32(a) + np.float32(b) * yy, yy, cv2.INTER_LINEAR,
                      borderMode=cv2.BORDER_REFLECT)  # fmt: skip
    r = np.float32(top_ratio)
    top = cv2.remap(tex, xx, (yy - np.float32(a) * r) / (1 + np.float32(b) * r), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_REFLECT)  # fmt: skip

    def grey(img: NDArray[np.float32]) -> NDArray[np.uint8]:
        return np.clip(np.round(img), 0, 255).astype(np.uint8)

    return Triple(grey(tex), grey(right), grey(top), "synthetic slanted plane (no renderer)")


def rendered_triple(cfg: Config, seed: int) -> Triple:
    """The hallway seen from its start pose by the simulator's renderer.

    Raises ImportError when the simulator is not available.
    """
    from robot.core.camera import Rig
    from robot.sim.render import Renderer
    from robot.sim.worldfile import load_world

    world = load_world("hallway")
    rig = Rig.from_config(cfg.rig)
    views = Renderer(world, rig, cfg.sim).render(world.start, 0.0, np.random.default_rng(seed))
    if views.top is None:
        raise ImportError("the configured head has no top camera")
    return Triple(views.ref, views.right, views.top, "simulator renderer, hallway start pose")


def speed_comparison(cfg: Config, triple: Triple, repeat: int) -> dict[str, float]:
    """Median trinocular time against two StereoBM calls, alternated in one loop, ms."""
    head = TrinocularHead.from_config(cfg.rig)
    params = StereoParams.from_config(
        cfg.perception.dense_stereo, head.top_ratio, SPEED_DISPARITIES
    )
    bm = cv2.StereoBM_create(numDisparities=SPEED_DISPARITIES, blockSize=BM_BLOCK)
    # The top pair for StereoBM: transposed and mirrored so that the top
    # image's match lies at x - d along rows, as StereoBM expects.
    ref_t = np.ascontiguousarray(triple.ref.T[:, ::-1])
    top_t = np.ascontiguousarray(triple.top.T[:, ::-1])

    def project() -> None:
        compute_disparity(triple.ref, triple.right, triple.top, params)

    def two_bm() -> None:
        bm.compute(triple.ref, triple.right)
        bm.compute(ref_t, top_t)

    project()
    two_bm()
    t_project, t_bm = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        project()
        t1 = time.perf_counter()
        two_bm()
        t2 = time.perf_counter()
        t_project.append(t1 - t0)
        t_bm.append(t2 - t1)
    project_ms = 1e3 * float(np.median(t_project))
    bm_ms = 1e3 * float(np.median(t_bm))
    return {"project_ms": project_ms, "two_stereobm_ms": bm_ms, "ratio": project_ms / bm_ms}


# --------------------------------------------------------------------------- command


def add_args(parser: argparse.ArgumentParser) -> None:
    """Options of ``bench stereo``."""
    parser.add_argument("--middlebury", metavar="DIR", help="folder with Middlebury set folders")
    parser.add_argument(
        "--motorcycle", action="store_true", help="add scikit-image's motorcycle pair"
    )
    parser.add_argument("--json", metavar="FILE", help="write the numbers as JSON")
    parser.add_argument(
        "--speed", action="store_true", help="time trinocular 320x240x64 against 2x StereoBM"
    )
    parser.add_argument("--repeat", type=int, default=5, help="timed runs per pair (quality)")
    parser.add_argument("--speed-repeat", type=int, default=40, help="timed runs (speed)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the rendered noise")
    parser.add_argument(
        "--synthetic", action="store_true", help="synthetic speed triple even if a renderer exists"
    )


def _load(args: argparse.Namespace) -> Config:
    overrides = dict(parse_override(s) for s in (getattr(args, "set", None) or []))
    return load_config(getattr(args, "config", None), overrides or None)


def _print_table(results: list[Result]) -> None:
    print(f"{'set':<12}{'method':<12}{'bad1 %':>8}{'bad2 %':>8}{'density %':>11}{'median ms':>11}")
    for r in results:
        print(
            f"{r.set:<12}{r.method:<12}{r.bad1:>8.2f}{r.bad2:>8.2f}{r.density:>11.1f}"
            f"{r.median_ms:>11.1f}"
        )


def run(args: argparse.Namespace) -> int:
    """Run the benchmark and print the tables; 0 when every measured bar is met."""
    if not (args.middlebury or args.motorcycle or args.speed):
        print("bench stereo: nothing to do; give --middlebury DIR, --motorcycle and/or --speed")
        return 2
    cfg = _load(args)
    pairs: list[StereoPair] = []
    if args.middlebury:
        pairs.extend(find_middlebury_sets(args.middlebury))
    if args.motorcycle:
        pairs.append(load_motorcycle())
    results: list[Result] = []
    for pair in pairs:
        results.extend(evaluate_pair(pair, cfg, max(1, args.repeat)))
    ok = True
    report: dict[str, Any] = {"results": [asdict(r) for r in results]}
    if results:
        _print_table(results)
        bars = quality_bars(results)
        report["bars"] = bars
        for name, b in bars.items():
            state = "met" if b["met"] else "NOT met"
            print(
                f"bar {name}: project bad-2 {b['project_bad2']:.2f} <= {b['limit']:.2f} {state}"
                + ("; at or below SGBM" if b["at_or_below_sgbm"] else "")
            )
            ok &= bool(b["met"])
    if args.speed:
        triple = None
        if not args.synthetic:
            try:
                triple = rendered_triple(cfg, args.seed)
            except ImportError as exc:
                print(f"renderer not usable ({exc}); using a synthetic scene")
        if triple is None:
            triple = synthetic_triple(TrinocularHead.from_config(cfg.rig).top_ratio, args.seed)
        speed = speed_comparison(cfg, triple, max(1, args.speed_repeat))
        report["speed"] = speed
        report["speed_source"] = triple.source
        met = speed["ratio"] <= SPEED_RATIO
        ok &= met
        print(
            f"speed ({triple.source}): trinocular {speed['project_ms']:.2f} ms, "
            f"two StereoBM {speed['two_stereobm_ms']:.2f} ms, ratio {speed['ratio']:.2f} "
            f"(bar <= {SPEED_RATIO}) {'met' if met else 'NOT met'}"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    return 0 if ok else 1
