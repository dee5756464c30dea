"""Smoke test of `python launch.py bench sim` (figures are the benchmark's job)."""

from __future__ import annotations

import json
from pathlib import Path

from launch import main


def test_bench_sim_writes_figures(tmp_path: Path, capsys) -> None:
    out = tmp_path / "sim.json"
    main(
        [
            "bench",
            "sim",
            "--sets",
            "3",
            "--warmup",
            "1",
            "--headless-seconds",
            "2",
            "--json",
            str(out),
        ]
    )
    figures = json.loads(out.read_text())
    assert figures["sets"] == 3
    assert figures["parts"]["set"]["median_ms"] > 0
    assert figures["headless"]["sim_seconds"] >= 2.0
    assert "sensor sets per second" in capsys.readouterr().out
