"""Headless Chromium for the tests (Debian's `chromium`; .ci/run installs it)."""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

FLAGS = [
    "--headless",
    "--no-sandbox",
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-gpu-sandbox",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--hide-scrollbars",
]


def chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.skip("Debian's chromium is not installed (bash .ci/run installs it)")
    return exe


def run(page: Path, *extra: str, budget_ms: int = 5000, timeout: float = 90) -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory() as profile:
        cmd = [
            chromium(),
            *FLAGS,
            f"--user-data-dir={profile}",
            f"--virtual-time-budget={budget_ms}",
            *extra,
            page.resolve().as_uri(),
        ]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def dump_dom(page: Path) -> str:
    return run(page, "--dump-dom", "--enable-logging=stderr", "--v=0").stdout


def screenshot(page: Path, out: Path, size=(1000, 1400)) -> Path:
    res = run(page, f"--window-size={size[0]},{size[1]}", f"--screenshot={out}")
    assert out.exists(), res.stderr[-2000:]
    return out
