"""The layers point one way: robot/ never imports app/ or viser; core imports no stage."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# Which project packages each layer may import (besides itself).
ALLOWED: dict[str, set[str]] = {
    "robot.core": set(),
    "robot.sim": {"robot.core"},
    "robot.hardware": {"robot.core", "robot.sim"},
    "robot.perception": {"robot.core"},
    "robot.mapping": {"robot.core", "robot.perception"},
    "robot.planning": {"robot.core", "robot.perception", "robot.mapping"},
    "robot.runtime": {
        "robot.core",
        "robot.sim",
        "robot.hardware",
        "robot.perception",
        "robot.mapping",
        "robot.planning",
    },
    "robot.bench": {
        "robot.core",
        "robot.sim",
        "robot.perception",
        "robot.mapping",
        "robot.planning",
        "robot.runtime",
        "robot.hardware",
    },
}


def _imports(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.append(node.module)
    return names


def _layer(module: str) -> str:
    parts = module.split(".")
    return ".".join(parts[:2])


def test_robot_never_imports_app_or_viser() -> None:
    bad = []
    for path in (REPO / "robot").rglob("*.py"):
        for name in _imports(path):
            top = name.split(".")[0]
            if top in ("app", "viser"):
                bad.append(f"{path.relative_to(REPO)} imports {name}")
    assert not bad, "\n".join(bad)


def test_layers_point_down() -> None:
    bad = []
    for path in (REPO / "robot").rglob("*.py"):
        rel = path.relative_to(REPO).with_suffix("")
        module = ".".join(rel.parts)
        own = _layer(module)
        if own not in ALLOWED:
            if own != "robot.__init__":
                bad.append(f"{rel}: package {own} has no place in the layer table")
            continue
        for name in _imports(path):
            if not name.startswith("robot."):
                continue
            target = _layer(name)
            if target != own and target not in ALLOWED[own]:
                bad.append(f"{rel} ({own}) imports {name} ({target})")
    assert not bad, "\n".join(bad)
