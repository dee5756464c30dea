"""The README's Quick start shows the commands CI runs."""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _ci_test_command() -> str:
    lines = (REPO / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    commands = [ln for ln in lines if ln.startswith("python -m pip install")]
    assert len(commands) == 1, "expected one test command line in .ci/run"
    return commands[0]


def test_readme_shows_the_ci_test_command() -> None:
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    assert f"\n{_ci_test_command()}\n" in readme


def test_readme_quick_start_has_an_install_and_start_command() -> None:
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    quick = readme.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    assert "python launch.py" in quick and "pip install" in quick
