"""``run_app``: prints the URL and the token, serves the page, stops on Ctrl-C."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
from pathlib import Path

from tests.app.support import ProtocolClient, wait_until

REPO = Path(__file__).resolve().parents[2]


class _Output:
    """Collects a process's output lines in a thread."""

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        self.lines: list[str] = []
        assert proc.stdout is not None
        self._thread = threading.Thread(target=self._read, args=(proc.stdout,), daemon=True)
        self._thread.start()

    def _read(self, stream) -> None:
        for line in stream:
            self.lines.append(line.rstrip("\n"))

    def find(self, pattern: str) -> re.Match[str] | None:
        for line in self.lines:
            m = re.search(pattern, line)
            if m:
                return m
        return None


def _start(*args: str) -> tuple[subprocess.Popen[str], _Output]:
    env = {**os.environ, "PYTHONPATH": str(REPO), "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "tests.app.run_fake_app", *args],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    return proc, _Output(proc)


def test_run_app_prints_url_and_fresh_token_and_stops_on_ctrl_c() -> None:
    proc, out = _start()
    try:
        url = wait_until(
            lambda: out.find(r"Robot page: (http://127\.0\.0\.1:(\d+))"),
            timeout=60,
            what="the URL line",
        )
        token = wait_until(lambda: out.find(r"Control token: (\S+)"), what="the token line")
        assert len(token.group(1)) >= 16
        page = ProtocolClient(int(url.group(2)))
        try:
            page.type_text("Control token", token.group(1))
            wait_until(lambda: "Forward" in page.buttons(), what="the drive buttons")
        finally:
            page.close()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0
        assert out.find("Stopping")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_run_app_uses_the_configured_token_and_stops_on_sigterm() -> None:
    proc, out = _start("configured-token-123")
    try:
        url = wait_until(
            lambda: out.find(r"Robot page: http://127\.0\.0\.1:(\d+)"),
            timeout=60,
            what="the URL line",
        )
        assert out.find(r"Control token: configured-token-123$")
        page = ProtocolClient(int(url.group(1)))
        try:
            page.type_text("Control token", "configured-token-123")
            forward = wait_until(lambda: page.buttons().get("Forward"), what="Forward")
            page.hold(forward)
        finally:
            page.close()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
