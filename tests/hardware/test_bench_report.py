"""The hardware benchmarks' figure table and JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robot.hardware.bench_report import Figure, run_sections


def test_json_output_takes_numpy_values_and_a_missed_bar_fails(
    capsys: pytest.CaptureFixture[str],
) -> None:
    err = np.float64(0.7)
    sections = [("s", lambda: [Figure("err", err, "mm", "< 1 mm", err < 1.0)])]
    assert run_sections(sections, as_json=True, unit_width=4, bar_width=8) == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert row == {"name": "err", "value": 0.7, "unit": "mm", "bar": "< 1 mm", "ok": True}

    bad = [("s", lambda: [Figure("err", 2.0, "mm", "< 1 mm", False)])]
    assert run_sections(bad, as_json=False, unit_width=4, bar_width=8) == 1
    out = capsys.readouterr().out
    assert "FAIL" in out and "1 bar(s) missed" in out
