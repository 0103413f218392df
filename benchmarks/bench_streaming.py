"""Peak memory and wall time of ``deltarod torques`` on a one-hour log at 1 kHz (3 600 001 samples), with and
without ``--terms``: the file is read and the outputs written a chunk at a time (deltarod.analysis.streaming).

Targets: peak memory <= 1 GB with and without the terms, <= 30 s for the torques. The peak resident size is the
command's own (``resource.getrusage(RUSAGE_CHILDREN)`` in a wrapper process that runs it alone).

Run: python benchmarks/bench_streaming.py [--hours 1] [--parquet]

Measured (AMD EPYC, 2 cores, no other job, load average 1.0-1.5; 2026-12-24, with the elbows' check and the
progress bars): torques 22.1-25.5 s, peak 404-464 MB; torques and terms 78.3-87.3 s, peak 497-503 MB (a 374 MB log;
outputs 274 MB and 1.9 GB). The session before: 23.7 s / 436 MB and 94.0 s / 512 MB; at its start: torques 33.3 s,
peak 307 MB: the time went on numpy's CSV parser (2.5 µs a row), now pyarrow's for long chunks (0.4 µs a row;
its import and buffers are the 130 MB more), and on the states, now on two threads. Profiled on 10 minutes: 17-digit
CSV formatting 2.2 µs a sample, batched rnea 2.1, closed-form states 1.4 (one thread), pyarrow's parser 0.5, the reach
checks 0.3. Earlier, on an Intel Xeon of the same kind with numpy's parser: torques 24.6-28.2 s, peak 301-312 MB.
Before streaming: 600 s at 1 kHz took 1.6 GB (torques).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import numpy as np  # noqa: E402

from common import long_gate, machine  # noqa: E402
from deltarod.core import files, stream  # noqa: E402

_WRAP = (
    "import json, resource, subprocess, sys, time\n"
    "t0 = time.perf_counter(); subprocess.run(sys.argv[1:], check=True, stdout=subprocess.DEVNULL)\n"
    "print(json.dumps([time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss]))\n"
)


def write_log(path: Path, hours: float) -> int:
    """The gate back and forth for ``hours`` at 1 kHz, written a minute at a time; returns its samples."""
    minute = long_gate(60.0)
    n = len(minute) - 1  # 60 000 samples a minute (the last one is the next minute's first)
    total = 0
    with stream.writer(path, files.TRAJECTORY_COLUMNS) as w:
        for m in range(round(hours * 60)):
            k = slice(0, n + (1 if m == round(hours * 60) - 1 else 0))
            w.write(np.column_stack([minute.t[k] + 60.0 * m, minute.p[k], minute.v[k], minute.a[k]]))
            total += k.stop
    return total


def run(cmd: list[str]) -> tuple[float, float]:
    """Wall time (s) and peak resident size (MB) of ``cmd`` run alone."""
    env = dict(os.environ, PYTHONPATH=str(HERE.parent / "src"))
    out = subprocess.run([sys.executable, "-c", _WRAP, *cmd], check=True, capture_output=True, text=True, env=env)
    wall, kb = json.loads(out.stdout.strip().splitlines()[-1])
    return wall, kb / 1024


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--parquet", action="store_true", help="the log and the outputs as Parquet instead of CSV")
    args = ap.parse_args()
    print(f"machine: {machine()}; load average {os.getloadavg()[0]:.2f} (at the start)")
    ext = ".parquet" if args.parquet else ".csv"
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        log = t / f"log{ext}"
        t0 = time.perf_counter()
        n = write_log(log, args.hours)
        size, took = log.stat().st_size / 1e6, time.perf_counter() - t0
        print(f"log: {n} samples ({args.hours:g} h at 1 kHz), {size:.0f} MB {ext[1:]}, written in {took:.1f} s")
        base = [sys.executable, "-m", "deltarod", "torques", "--trajectory", str(log), "--out", str(t / f"tau{ext}")]
        for label, extra in (("torques", []), ("torques and terms", ["--terms", str(t / f"terms{ext}")])):
            wall, mb = run(base + extra)
            ok_mem = mb <= 1024
            ok_time = wall <= 30 or label != "torques"
            print(
                f"{label}: {wall:.1f} s, peak resident {mb:.0f} MB ({n / wall / 1e3:.0f} k samples/s) -- "
                f"memory target <= 1 GB {'met' if ok_mem else 'NOT met'}"
                + (f", time target <= 30 s {'met' if ok_time else 'NOT met'}" if label == "torques" else "")
            )
        sizes = [(t / f"{k}{ext}").stat().st_size / 1e6 for k in ("tau", "terms")]
        print(f"outputs: tau {sizes[0]:.0f} MB, terms {sizes[1]:.0f} MB")
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
