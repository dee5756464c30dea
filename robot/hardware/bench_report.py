"""Figures and their bars, printed as a table or as JSON, for the hardware benchmarks."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class Figure:
    """One measured figure and its bar."""

    name: str
    value: float
    unit: str
    bar: str
    ok: bool | None
    """True/False against the bar; None for information only."""


Section = tuple[str, Callable[[], list[Figure]]]
"""A titled group of figures, measured when the callable runs."""


def run_sections(
    sections: Sequence[Section], *, as_json: bool, unit_width: int, bar_width: int
) -> int:
    """Measure each section in turn, print the figures; 1 if any bar is missed."""
    figures: list[Figure] = []
    for title, measure in sections:
        if not as_json:
            print(f"[{title}]", flush=True)
        got = measure()
        figures += got
        if not as_json:
            for f in got:
                verdict = "" if f.ok is None else ("PASS" if f.ok else "FAIL")
                print(
                    f"  {f.name:42s} {f.value:12.4f} {f.unit:{unit_width}s} "
                    f"{f.bar:{bar_width}s} {verdict}"
                )
    failed = [f for f in figures if f.ok is False]
    if as_json:
        print(json.dumps([_plain(f) for f in figures]))
    else:
        print("all bars met" if not failed else f"{len(failed)} bar(s) missed")
    return 1 if failed else 0


def _plain(f: Figure) -> dict[str, object]:
    """The figure with numpy scalars turned into JSON numbers and booleans."""
    return {
        "name": f.name,
        "value": float(f.value),
        "unit": f.unit,
        "bar": f.bar,
        "ok": None if f.ok is None else bool(f.ok),
    }
