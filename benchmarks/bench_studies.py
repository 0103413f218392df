"""Cost of a workspace study (deltarod.analysis.studies): a 21 x 21 map at one height, 441 cases of 601 samples, each the
reference's terms and the paper model with the full ladder (six rungs), on the local process pool.

Target: under 30 s of wall time on a 2-core laptop.

Run:  python benchmarks/bench_studies.py [--n 21] [--z -0.8] [--workers N] [--out DIR]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import machine  # noqa: E402
from deltarod.analysis import studies  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=21, help="grid points along x and along y")
    ap.add_argument("--z", type=float, default=-0.8, help="height of the map, m")
    ap.add_argument("--workers", type=int, default=None, help="worker processes (default: every core)")
    ap.add_argument("--out", default=None, help="study directory (default: a fresh temporary one)")
    args = ap.parse_args()

    st = studies.workspace("paper", x=f"-0.2:0.2:{args.n}", y=f"-0.2:0.2:{args.n}", z=str(args.z))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out) if args.out else Path(tmp) / "workspace"
        t0 = time.perf_counter()
        res = studies.run(st, out, workers=args.workers, progress=False)
        wall = time.perf_counter() - t0
        compute = [d["seconds"] for d in studies.stored_cases(out)]
    workers = args.workers or len(os.sched_getaffinity(0))
    n = len(st.cases)
    print(f"machine: {machine()}")
    print(
        f"workspace map {args.n} x {args.n} at z = {args.z} m: {n} cases of 601 samples, reference + paper model "
        f"x {len(studies.RUNGS)} rungs, {workers} worker process(es)"
    )
    print(
        f"wall time: {wall:.2f} s (target < 30 s), computed {res.computed}, reused {res.reused}; "
        f"{res.status_counts['ok']} ok, {res.status_counts['unreachable']} unreachable"
    )
    print(
        f"per case: {1000 * wall / n:.1f} ms of wall time, {1000 * wall * workers / n:.1f} ms of worker time "
        f"(compute alone: median {1000 * statistics.median(compute):.1f} ms, mean {1000 * statistics.mean(compute):.1f} ms)"
    )
    print(f"headline: {res.headline}")


if __name__ == "__main__":
    main()
