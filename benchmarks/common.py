"""Shared helpers for the benchmark scripts: the machine, a long trajectory, a timer."""

from __future__ import annotations

import os
import platform
import time

import numpy as np

from deltarod.core import trajectories


def machine() -> str:
    """One line naming the machine the figures were measured on."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), cpu)
    except OSError:
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}, "
        f"{platform.system()} {platform.release()}"
    )


def long_gate(seconds: float = 60.0) -> trajectories.Trajectory:
    """The gate repeated back and forth for ``seconds`` (a multiple of 0.6 s), 1 kHz."""
    base = trajectories.STANDARD_WAYPOINTS["gate"]
    reps = int(round(seconds / 0.6))
    pts, durs = [base[0]], []
    for r in range(reps):
        seq = base[1:] if r % 2 == 0 else tuple(reversed(base))[1:]
        pts += list(seq)
        durs += [0.1, 0.4, 0.1]
    return trajectories.from_segments(f"gate x{reps}", pts, durs)


def best_of(fn, repeat: int = 5) -> float:
    """Smallest wall time of ``repeat`` calls, s."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best
