"""Cost of the reference per trajectory sample, and of the whole ``deltarod torques`` process.

Run: python benchmarks/bench_reference.py   (targets: <= 10 µs/sample over 60 s at 1 kHz; process < 2 s)
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from common import best_of, long_gate, machine  # noqa: E402
from deltarod import preset  # noqa: E402
from deltarod.core import files, trajectories
from deltarod.models import reference


def main() -> None:
    print(f"machine: {machine()}")
    ref = reference.build(preset("paper"))
    print(f"threads for batched rnea: {ref.threads}")
    for traj in (trajectories.standard("gate"), long_gate(60.0)):
        n = len(traj)
        t_states = best_of(lambda tr=traj: ref.states(tr))
        t_tau = best_of(lambda tr=traj: ref.torques(tr))
        t_terms = best_of(lambda tr=traj: ref.terms(tr), repeat=3)
        print(
            f"{traj.name:>10}: {n} samples | states {t_states / n * 1e6:.2f} µs/sample | "
            f"torques (states + rnea + projection) {t_tau / n * 1e6:.2f} µs/sample | all terms {t_terms / n * 1e6:.2f} µs/sample"
        )
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "long.csv"
        files.write_trajectory(csv, long_gate(60.0))
        cmd = [sys.executable, "-m", "deltarod.cli", "torques", "--trajectory", str(csv), "--out", str(Path(tmp) / "tau.csv")]
        best = float("inf")
        for _ in range(3):
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            best = min(best, time.perf_counter() - t0)
        print(f"whole process `deltarod torques` on the 60 s trajectory (start-up, CSV in and out): {best:.2f} s (best of 3)")


if __name__ == "__main__":
    main()
