"""Cost of the paper model (deltarod.models.paper_model): per sample over a long trajectory, and per single-sample call.

Run:  python benchmarks/bench_paper_model.py [--samples-seconds 100] [--calls 20000]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time

import numpy as np

from deltarod import preset
from deltarod.core import trajectories
from deltarod.core.trajectories import Trajectory
from deltarod.models import paper_model as pm


def long_trajectory(seconds: float) -> Trajectory:
    """Rest-to-rest quintic moves through random way-points of the workspace, 0.5 s each, at 1 kHz."""
    rng = np.random.default_rng(2022)
    k = max(1, round(seconds / 0.5))
    pts = [(0.0, 0.0, -0.8)] + [tuple(rng.uniform([-0.15, -0.15, -0.85], [0.15, 0.15, -0.72])) for _ in range(k)]
    return trajectories.from_segments("bench", pts, [0.5] * k)


def best_of(f, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t)
    return best


def median_call(f, calls: int) -> float:
    for _ in range(200):  # warm up
        f()
    times = []
    for _ in range(calls):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples-seconds", type=float, default=100.0, help="length of the long trajectory, s (1 kHz)")
    ap.add_argument("--calls", type=int, default=20000, help="single-sample calls timed (median)")
    ap.add_argument("--repeat", type=int, default=5, help="repeats of the long run (best kept)")
    args = ap.parse_args()

    model = ""
    try:
        with open("/proc/cpuinfo") as f:
            model = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), "")
    except OSError:
        pass
    print(
        f"machine: platform.processor() = {platform.processor()!r} ({platform.machine()}{', ' + model if model else ''}), "
        f"os.cpu_count() = {os.cpu_count()}, {platform.system()} {platform.release()}"
    )
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}")
    params = preset("paper")
    tr = long_trajectory(args.samples_seconds)
    n = len(tr)
    one = Trajectory(tr.t[1234:1235], tr.p[1234:1235], tr.v[1234:1235], tr.a[1234:1235], name="one")
    print(f"long trajectory: {n} samples ({tr.duration:g} s at 1 kHz); single sample: index 1234")
    print(f"{'call':<28}{'switches':<10}{'per sample (long)':>20}{'single call (median)':>24}")
    for label, fix in (("none", frozenset()), ("all", frozenset(pm.SWITCHES))):
        for name, fn in (("torques", pm.torques), ("terms", pm.terms), ("torques (no rod, eq. 39)", None)):
            if fn is None:
                call = lambda t, f=fix: pm.torques(params, t, f, rod=False)  # noqa: E731
            else:
                call = lambda t, f=fix, g=fn: g(params, t, f)  # noqa: E731
            long_s = best_of(lambda c=call: c(tr), args.repeat)
            one_s = median_call(lambda c=call: c(one), args.calls)
            print(f"{name:<28}{label:<10}{long_s / n * 1e6:>17.3f} µs{one_s * 1e6:>21.2f} µs")


if __name__ == "__main__":
    main()
