"""Runs ``app.server.run_app`` on the fake robot (for tests/app/test_run_app.py).

Usage: python -m tests.app.run_fake_app [TOKEN]; serves on 127.0.0.1, a free port.
"""

from __future__ import annotations

import sys

from app.server import run_app
from robot.core.config import load_config
from tests.app.support import fake_assembly, small_world


def main(argv: list[str]) -> int:
    token = argv[0] if argv else ""
    config = load_config(
        overrides={"server.host": "127.0.0.1", "server.port": 0, "server.token": token}
    )
    return run_app(fake_assembly(config, small_world()), config)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
