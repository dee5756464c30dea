"""Shared fixtures: the default config and the shared real-data folder."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

from robot.core.camera import TrinocularHead
from robot.core.config import Config, load_config

# No wall-clock limits in tests (the machines are shared): hypothesis's
# per-example deadline failed a trivial safety property once under load.
settings.register_profile("no-deadline", deadline=None)
settings.load_profile("no-deadline")

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("ROBOT_SHARED_DATA", REPO.parent / "shared" / "data"))


@pytest.fixture(scope="session")
def config() -> Config:
    """The repository's config.yaml, loaded and checked."""
    return load_config()


@pytest.fixture(scope="session")
def head(config: Config) -> TrinocularHead:
    """The stereo head of config.yaml's rig."""
    return TrinocularHead.from_config(config.rig)


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The ../shared/data folder of real images; skips the test when absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real data folder not found at {SHARED_DATA} (set ROBOT_SHARED_DATA)")
    return SHARED_DATA
