"""Wall time of the standard validation campaign (3 trajectories x 2 parameter sets). Target: < 60 s.

Run: python benchmarks/bench_validation.py
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from common import machine  # noqa: E402
from deltarod.reporting import campaign  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    print(f"machine: {machine()}")
    specs, text = campaign.load(ROOT / "validation" / "campaign.yaml")
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        campaign.run_many(specs, tmp, command="benchmark", extra_hash=text, progress=False)
        dt = time.perf_counter() - t0
    print(f"campaign of {len(specs)} runs (reports, figures, CSVs): {dt:.1f} s, {dt / len(specs):.1f} s per run")


if __name__ == "__main__":
    main()
