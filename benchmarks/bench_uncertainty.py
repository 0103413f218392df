"""Cost of the uncertainty study (deltarod.analysis.studies.uncertainty) at scale: N draws (default 100 000) of the
masses around ``paper`` along the gate (601 samples each: the reference and the paper model per draw), on the local
process pool and on a local Dask cluster of two workers; wall time, cost per case, and the peak memory of this
process and of all its workers (their resident sizes summed, sampled every 0.2 s with psutil).

Run: python benchmarks/bench_uncertainty.py [--cases 100000] [--workers 2] [--executor process|dask|both]

Measured (AMD EPYC, 2 cores, no other job, load average 1.0 at the start; 2026-12-24, with the study's parts record
and the workers' stop on Ctrl-C): 100 000 cases in 400 batches of 250, process pool 298.7 s (2.99 ms per case, 5.97
ms of worker time), peak 652 MB; local Dask, two workers, 335.4 s (3.35 ms), peak 877 MB; the table's parts 66 MB on
disk (the session before: 304.3 s / 735 MB and 363.6 s / 957 MB). Earlier, on an Intel Xeon of the same kind: 228.7 s and
261.4 s (peaks 654 and 869 MB); with other jobs on the machine, load average 3-4: 422.6 to 501.9 s.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import psutil  # noqa: E402

from common import machine  # noqa: E402
from deltarod.analysis import studies  # noqa: E402
from deltarod.analysis.studies import uncertainty as U  # noqa: E402
from deltarod.reporting import uncertainty_report  # noqa: E402

SPREADS = ["m_p=normal:10%", "m_l1=normal:10%", "m_l2=normal:10%", "m_b=uniform:5%", "m_a=uniform:5%"]


class Peak:
    """The largest summed resident size (MB) of this process and its descendants, sampled in a thread."""

    def __init__(self) -> None:
        self.peak, self._stop = 0.0, threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        me = psutil.Process()
        while not self._stop.is_set():
            total = 0
            for p in [me] + me.children(recursive=True):
                try:
                    total += p.memory_info().rss
                except psutil.Error:
                    pass
            self.peak = max(self.peak, total / 2**20)
            self._stop.wait(0.2)

    def __enter__(self) -> Peak:
        self._t.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._t.join()


def one(kind: str, cases: int, workers: int, batch: int) -> None:
    st = U.uncertainty("paper", SPREADS, cases=cases, batch=batch)
    with tempfile.TemporaryDirectory() as tmp, Peak() as peak:
        t0 = time.perf_counter()
        if kind == "process":
            res = uncertainty_report.run(st, Path(tmp) / "unc", workers=workers, progress=False)
        else:
            with studies.open_executor("dask", workers) as ex:
                res = uncertainty_report.run(st, Path(tmp) / "unc", ex, progress=False)
        wall = time.perf_counter() - t0
        parts = sum(p.stat().st_size for p in (Path(tmp) / "unc" / "parts").iterdir()) / 1e6
    c = res.summary.counts
    print(
        f"{kind:>7} ({workers} workers): {cases} cases in {st.batches} batches of {batch}: {wall:.1f} s wall, "
        f"{1e3 * wall / cases:.2f} ms per case ({1e3 * wall * workers / cases:.2f} ms of worker time); "
        f"{c['ok']} ok, {c['unreachable']} unreachable, {c['error']} refused; peak memory (this process and its workers) "
        f"{peak.peak:.0f} MB; parts on disk {parts:.0f} MB"
    )
    print(f"         {res.headline}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=100_000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--batch", type=int, default=U.DEFAULT_BATCH)
    ap.add_argument("--executor", choices=("process", "dask", "both"), default="both")
    args = ap.parse_args()
    print(f"machine: {machine()}; load average {os.getloadavg()[0]:.2f} (at the start)")
    for kind in ("process", "dask") if args.executor == "both" else (args.executor,):
        one(kind, args.cases, args.workers, args.batch)
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
