"""Stopping a study that runs on its own process pool (deltarod.analysis.studies.executors): SIGINT ends it within
seconds with status 130 and no process of its left (the workers are terminated, not waited for), and a SIGKILL of
the command leaves no worker, fork server or resource tracker behind (the workers end with the command)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil

ROOT = Path(__file__).resolve().parents[1]
#: A batch of this many draws takes a worker tens of seconds (about 20 draws/s on this machine): long past the bound.
BATCH = 1000
#: How long a stopped command may take to end, and its processes to be gone (s). Terminating the workers takes well
#: under a second; before, a SIGINT waited for the workers' batches (here a minute). Generous for a loaded machine.
BOUND = 10.0


def _start(out: Path) -> tuple[subprocess.Popen, list[psutil.Process]]:
    """The uncertainty study on 2 workers, its session of its own, once both workers have been computing for a
    second of CPU time; and its processes (workers, fork server, resource tracker). Its stderr goes to the file
    ``OUT.stderr`` (not a pipe: workers left behind would hold a pipe open, and reading it would never end)."""
    args = [sys.executable, "-m", "deltarod", "study", "uncertainty", "--spread", "m_p=normal:10%", "--cases", "4000"]
    args += ["--batch", str(BATCH), "--out", str(out), "--workers", "2", "--quiet"]
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    with open(f"{out}.stderr", "wb") as err:
        proc = subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=err, start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        kids = psutil.Process(proc.pid).children(recursive=True)
        busy = [k for k in kids if _cpu(k) > 1.0 and "forkserver" in " ".join(_cmdline(k))]
        if len(busy) >= 2:
            return proc, kids
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    raise AssertionError(f"the study did not start computing: {_stderr(out)[-500:]}")


def _stderr(out: Path) -> str:
    return Path(f"{out}.stderr").read_text(errors="replace")


def _cpu(p: psutil.Process) -> float:
    try:
        t = p.cpu_times()
    except psutil.Error:
        return 0.0
    return t.user + t.system


def _cmdline(p: psutil.Process) -> list[str]:
    try:
        return p.cmdline()
    except psutil.Error:
        return []


def _left(kids: list[psutil.Process], bound: float) -> list[int]:
    """The processes of ``kids`` still alive (not zombies) after waiting up to ``bound`` s; they are killed."""
    deadline = time.monotonic() + bound
    alive = kids
    while alive and time.monotonic() < deadline:
        alive = [k for k in alive if k.is_running() and k.status() != psutil.STATUS_ZOMBIE]
        time.sleep(0.1)
    for k in alive:
        k.kill()
    return [k.pid for k in alive]


def test_sigint_stops_the_study_at_once_with_status_130_and_no_process_left(tmp_path):
    """SIGINT to the command alone (``kill -INT``: the workers do not get it) while both workers are in a batch."""
    out = tmp_path / "out"
    proc, kids = _start(out)
    t0 = time.monotonic()
    os.kill(proc.pid, signal.SIGINT)
    _wait(proc, kids, "SIGINT")
    assert proc.returncode == 130, _stderr(out)[-500:]
    assert "stopped by SIGINT" in _stderr(out)
    assert _left(kids, BOUND - (time.monotonic() - t0) + 1) == []


def _wait(proc: subprocess.Popen, kids: list[psutil.Process], what: str) -> None:
    """Wait up to BOUND s for the command to end; if it does not, kill it and its processes and fail."""
    try:
        proc.wait(timeout=BOUND)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        _left(kids, 0)
        raise AssertionError(f"still running {BOUND} s after {what}") from None


def test_ctrl_c_to_the_process_group_is_one_line_and_no_process_left(tmp_path):
    """Ctrl-C reaches every process of the group: the workers ignore it (no traceback of theirs), the command stops."""
    out = tmp_path / "out"
    proc, kids = _start(out)
    os.killpg(proc.pid, signal.SIGINT)
    _wait(proc, kids, "Ctrl-C")
    err = _stderr(out)
    assert proc.returncode == 130
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err[-800:]
    assert _left(kids, BOUND) == []


def test_a_killed_command_leaves_no_worker_behind(tmp_path):
    """SIGKILL of the command alone: its workers end with it, and then the fork server and the resource tracker."""
    proc, kids = _start(tmp_path / "out")
    proc.kill()
    proc.wait()
    assert len(kids) >= 3
    assert _left(kids, BOUND) == []
