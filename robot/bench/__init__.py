"""robot/bench package."""

from __future__ import annotations

import argparse
from typing import Any

from robot.core.config import parse_override


def add_config_args(parser: argparse.ArgumentParser) -> None:
    """``--config FILE`` and repeatable ``--set KEY=VALUE`` (into ``overrides``)."""
    parser.add_argument("--config", default=None, help="config.yaml to use")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one config value",
    )


def config_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The ``--set`` overrides of :func:`add_config_args` as a dotted-key dict."""
    out: dict[str, Any] = {}
    for text in args.overrides:
        key, value = parse_override(text)
        out[key] = value
    return out
