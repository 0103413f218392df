"""Wall time of the closed-loop simulation per simulated second (1 kHz control, default plant step). Target: <= 1 s.

Run: python benchmarks/bench_control.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from common import long_gate, machine  # noqa: E402
from deltarod import preset  # noqa: E402
from deltarod.analysis import control


def main() -> None:
    print(f"machine: {machine()}")
    traj = long_gate(3.0)
    plant = control.Plant(preset("paper-identified"))
    for ff in ("none", "paper", "exact"):
        t0 = time.perf_counter()
        r = control.simulate(plant, traj, ff)
        dt = time.perf_counter() - t0
        print(
            f"feedforward {ff:<6}: {traj.duration:.1f} s simulated in {dt:.2f} s wall -> "
            f"{dt / traj.duration:.3f} s per simulated s "
            f"(1 kHz control, plant step 1 ms RK4); closure residual {r.residual.max():.1e} m"
        )


if __name__ == "__main__":
    main()
