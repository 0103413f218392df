"""Helpers for tests of the output rule (deltarod never deletes or overwrites a file it did not write): take a
snapshot of a folder tree and assert that a command left it exactly as it was, or find temporaries left behind.

    before = safety.snapshot(out)
    ... run a command that must fail ...
    safety.assert_unchanged(before, out)      # same paths, same bytes, same kinds (file, folder, link)
    assert safety.temporaries(out.parent) == []

Import it from a test module in tests/ with ``import safety`` (tests/ is on the path, as for ``browser``).

For a table of bad inputs, make the folder's earlier content with deltarod itself (e.g. ``deltarod urdf --out
OUT``) or leave ``OUT`` absent: a file deltarod did not write in ``OUT`` makes every command stop before it reads
any input (``refusing to write into OUT ...``), which would hide the input's own message.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from deltarod.core import output

FOLDER = "<folder>"


def snapshot(root: str | Path) -> dict[str, object] | None:
    """Every entry under ``root`` (not following links): relative POSIX path -> the file's bytes, ``FOLDER``,
    or ``("link", target)``; None when ``root`` does not exist. A file ``root`` maps ``"."`` to its bytes."""
    root = Path(root)
    if not root.exists() and not root.is_symlink():
        return None
    if root.is_symlink():
        return {".": ("link", os.readlink(root))}
    if root.is_file():
        return {".": root.read_bytes()}
    snap: dict[str, object] = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            rel = p.relative_to(root).as_posix()
            if p.is_symlink():
                snap[rel] = ("link", os.readlink(p))
            elif p.is_dir():
                snap[rel] = FOLDER
            else:
                snap[rel] = p.read_bytes()
    return snap


def differences(before: dict | None, after: dict | None) -> list[str]:
    """Readable differences between two snapshots (empty when equal)."""
    if before is None or after is None:
        return [] if before is after else [f"{'created' if before is None else 'removed'} (the whole tree)"]
    out = [f"removed {k}" for k in sorted(set(before) - set(after))]
    out += [f"added {k}" for k in sorted(set(after) - set(before))]
    out += [f"changed {k}" for k in sorted(set(before) & set(after)) if before[k] != after[k]]
    return out


def assert_unchanged(before: dict | None, root: str | Path) -> None:
    """``root`` is exactly as in ``before`` (a :func:`snapshot`): same entries, same bytes."""
    diff = differences(before, snapshot(root))
    assert not diff, f"{root} was changed: " + "; ".join(diff[:10])


def temporaries(root: str | Path) -> list[str]:
    """deltarod temporaries (``.<name>.deltarod-tmp-<pid>-<random>``) anywhere under ``root``, and entries that
    look like the temporaries of earlier versions (``.<name>.<random>.tmp``, ``..old.``)."""
    root = Path(root)
    found = []
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            if output.is_temporary(name) or (name.startswith(".") and (name.endswith(".tmp") or ".old." in name)):
                found.append((Path(dirpath) / name).relative_to(root).as_posix())
    return sorted(found)


def kill_when(args: list[str], ready: Callable[[], bool], env: dict[str, str] | None = None, timeout: float = 60.0) -> None:
    """Run ``python -m deltarod ARGS`` in a session of its own and SIGKILL it (with its pool's workers) as soon as
    ``ready()`` holds, it ends, or ``timeout`` s pass: a run stopped the hard way, for tests of resuming."""
    proc = subprocess.Popen([sys.executable, "-m", "deltarod", *args], env=env, start_new_session=True)
    try:
        deadline = time.monotonic() + timeout
        while not ready() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the command and the pool it started
        proc.wait()
