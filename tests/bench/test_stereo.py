"""The stereo benchmark: its table and JSON, the quality bars on real data."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from robot.bench import stereo
from robot.bench.middlebury import find_middlebury_sets
from robot.core.config import Config


def _args(**kw: object) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    stereo.add_args(p)
    ns = p.parse_args([])
    ns.config = None
    ns.set = []
    for k, v in kw.items():
        setattr(ns, k, v)
    return ns


def test_nothing_to_do_is_an_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert stereo.run(_args()) == 2
    assert "nothing to do" in capsys.readouterr().out


def test_speed_json_has_the_issue_keys(tmp_path: Path) -> None:
    out = tmp_path / "speed.json"
    stereo.run(_args(speed=True, synthetic=True, speed_repeat=2, json=str(out)))
    report = json.loads(out.read_text())
    assert set(report["speed"]) == {"project_ms", "two_stereobm_ms", "ratio"}
    assert report["speed"]["ratio"] == pytest.approx(
        report["speed"]["project_ms"] / report["speed"]["two_stereobm_ms"]
    )
    assert "synthetic" in report["speed_source"]


def test_synthetic_triple_ramp_is_matched(config: Config) -> None:
    from robot.core.camera import TrinocularHead
    from robot.perception.dense_stereo import StereoParams, compute_disparity

    head = TrinocularHead.from_config(config.rig)
    t = stereo.synthetic_triple(head.top_ratio, 0)
    p = StereoParams.from_config(config.perception.dense_stereo, head.top_ratio, 64)
    d = compute_disparity(t.ref, t.right, t.top, p).disparity
    ramp = np.linspace(4, 40, 240)[:, None]
    assert np.nanmedian(np.abs(d[150:200, 100:300] - ramp[150:200])) < 0.5


def test_middlebury_quality_bars(shared_data: Path, config: Config, tmp_path: Path) -> None:
    """Issue 4's quality bars on the real Middlebury sets, against OpenCV in the same run."""
    results = []
    for pair in find_middlebury_sets(shared_data / "middlebury"):
        results.extend(stereo.evaluate_pair(pair, config, repeat=1))
    assert {r.method for r in results} == set(stereo.METHODS)
    bars = stereo.quality_bars(results)
    assert set(bars) == {"tsukuba", "venus", "teddy"}
    for name, bar in bars.items():
        assert bar["met"], f"{name}: project bad-2 {bar['project_bad2']:.2f} > {bar['limit']:.2f}"
    for r in results:
        assert 0.0 <= r.bad2 <= r.bad1 <= 100.0 and 0.0 <= r.density <= 100.0


def test_run_writes_results_json(shared_data: Path, tmp_path: Path) -> None:
    out = tmp_path / "q.json"
    code = stereo.run(_args(middlebury=str(shared_data / "middlebury"), repeat=1, json=str(out)))
    report = json.loads(out.read_text())
    rows = report["results"]
    assert len(rows) == 9
    assert set(rows[0]) == {"set", "method", "bad1", "bad2", "density", "median_ms"}
    assert code == (0 if all(b["met"] for b in report["bars"].values()) else 1)
