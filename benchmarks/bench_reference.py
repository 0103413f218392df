"""Cost of the reference per trajectory sample, and of the whole ``deltarod torques`` process against a plain-numpy
model of the same robot (benchmarks/numpy_baseline.py: first principles, not deltarod's code).

Targets (60 s at 1 kHz, the same machine): reference torques <= 3 µs per sample, all terms <= 10 µs per sample, the
whole ``deltarod torques`` process <= 0.5 of the numpy model's process. Every figure is the best of several runs
(the machine may be shared: its load average is printed, and the ratios are what to read).

Run: python benchmarks/bench_reference.py [--repeat 7]

Measured (AMD EPYC, 2 cores, no other job, load average 1.0-1.2; best of 7): states 1.17, rnea 1.91, projection
0.10, torques 2.72, all terms 3.12 µs per sample (the terms by rnea group by group: 17.4). Again on 2026-12-24 (with
the elbows' check), six best-of-7 runs: torques 2.74-3.26 (five of them <= 3.0; the same spread as the code before
the check, 2.73-2.99, measured in turn), states 1.13-1.25, rnea 1.88-2.25, terms 2.94-3.38; the whole process 0.85 s
against 0.67 s (1.27), the floor 0.56 s (0.83) and 0.41 s (0.62). Earlier, on an Intel Xeon
of the same kind: states 1.70, rnea 1.52, torques 2.79, terms 3.94. On AMD, Pinocchio's batched rnea writes into a
Fortran-ordered array of ours (its returned array is a C-ordered copy: 2.1 -> 1.9 µs) and the states' blocks of 8192
run on two threads (numpy lets go of the GIL: 1.4 -> 1.0-1.2 µs).

The whole process, bytecode cached as an installed package has it: deltarod torques 0.84 s, the numpy model 0.66 s,
ratio 1.26 (from a source checkout with PYTHONDONTWRITEBYTECODE=1: 0.97 s, 1.47). Where it goes (deltarod / numpy,
s): start-up 0.37 / 0.11 (python 0.03, numpy 0.08, pinocchio 0.07, click and deltarod 0.19), reading the CSV 0.04 /
0.15 (pyarrow's reader for a chunk of 50 000 rows or more), computing 0.17 / 0.17, writing at 17 digits 0.15 /
0.21. The target 0.5 is below the floor: floor_process.py, a process with nothing of deltarod's and the states,
projection and checks for free (Python, numpy, Pinocchio, the URDF, the CSV in and out, Pinocchio's rnea), takes
0.53 s with numpy's CSV and CPython's 17-digit formatting (ratio 0.80) and 0.40 s with pyarrow's reader and writer,
whose shortest round-trip digits are not the specification's 17 (ratio 0.61). CPython's %-format over a chunk is the
fastest exact 17-digit formatting measured (0.094 s for 60 001 x 4 values on the Xeon; ','.join(map(repr)) 0.105,
str(list) 0.116, format/f-strings 0.113, np.savetxt 0.139). Reaching 0.5 would take a hand-written C reader, writer
and rigid-body dynamics in place of numpy's, CPython's and Pinocchio's.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import numpy as np  # noqa: E402

import numpy_baseline  # noqa: E402
from common import best_of, long_gate, machine  # noqa: E402
from deltarod import preset  # noqa: E402
from deltarod.analysis import streaming  # noqa: E402
from deltarod.core import files, stream, trajectories  # noqa: E402
from deltarod.models import closed_loop, reference, registry  # noqa: E402
from deltarod.robots.delta_rod import description  # noqa: E402


def per_sample(repeat: int) -> dict[str, float]:
    """µs per sample of each part of the reference on 60 s of the gate back and forth."""
    ref = reference.build(preset("paper"))
    traj = long_gate(60.0)
    n = len(traj)
    st = ref.states(traj)
    tree = ref._rnea(ref.model, st) + closed_loop.generalized_loads(ref.model, st.v)
    prm = preset("paper").to_dict()
    us = lambda f, r=repeat: best_of(f, r) / n * 1e6  # noqa: E731
    out = {
        "states (closed form, G's factors)": us(lambda: ref.states(traj)),
        "rnea (Pinocchio, batched)": us(lambda: ref._rnea(ref.model, st)),
        "projection G^T tau": us(lambda: ref._project(st, tree)),
        "torques (states + rnea + projection)": us(lambda: ref.torques(traj)),
        "all terms (one pass)": us(lambda: ref.terms(traj)),
        "all terms by rnea group by group (the check)": us(lambda: ref.terms_by_rnea(traj), 2),
        "numpy baseline model (in process)": us(lambda: numpy_baseline.model(prm, traj.t, traj.p, traj.v, traj.a)),
    }
    one = dataclasses.replace(ref, threads=1)
    out["rnea, one thread"] = us(lambda: one._rnea(one.model, st))
    out["torques, one thread"] = us(lambda: one.torques(traj))
    return out


def _env(cached: bool, tmp: Path) -> dict[str, str]:
    """The subprocesses' environment, deltarod's sources first on the path. ``cached``: with the bytecode cache an
    installed package has (pip compiles it at install; here written into ``tmp`` by a first run); else a source
    checkout run with PYTHONDONTWRITEBYTECODE=1 (a copy of the sources without __pycache__ in ``tmp``): deltarod's
    modules compiled again by every process, the installed packages' (numpy, pinocchio) read from their cache."""
    if cached:
        env = dict(os.environ, PYTHONPATH=str(HERE.parent / "src"), PYTHONPYCACHEPREFIX=str(tmp / "pycache"))
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        return env
    src = tmp / "src"
    if not src.exists():
        shutil.copytree(HERE.parent / "src", src, ignore=shutil.ignore_patterns("__pycache__"))
    env = dict(os.environ, PYTHONPATH=str(src), PYTHONDONTWRITEBYTECODE="1")
    env.pop("PYTHONPYCACHEPREFIX", None)
    return env


def _best_process(cmd: list[str], env: dict[str, str], repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, env=env)
        best = min(best, time.perf_counter() - t0)
    return best


def processes(repeat: int, cached: bool = True, floors: bool = False) -> tuple[dict[str, float], float]:
    """Best wall time (s) of the ``deltarod torques`` process and of the numpy model's process on the same 60 s
    trajectory CSV, run alternately (with the bytecode cache or without, :func:`_env`); with ``floors``, also of the
    floor processes (floor_process.py, numpy's and pyarrow's CSV); and the largest difference of deltarod's and the
    numpy model's torques (N·m)."""
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        files.write_trajectory(t / "long.csv", long_gate(60.0))
        (t / "params.json").write_text(json.dumps(preset("paper").to_dict()))
        urdf, _ = description.write(preset("paper"), t / "urdf")
        env = _env(cached, t)
        py, csv = sys.executable, str(t / "long.csv")
        cmds = {
            "deltarod": [py, "-m", "deltarod", "torques", "--trajectory", csv, "--out", str(t / "a.csv")],
            "numpy": [py, str(HERE / "numpy_baseline.py"), str(t / "params.json"), csv, str(t / "b.csv")],
        }
        if floors:
            for io in ("numpy", "arrow"):
                cmds[f"floor ({io})"] = [py, str(HERE / "floor_process.py"), str(urdf), csv, str(t / f"{io}.csv"), io]
        best = dict.fromkeys(cmds, float("inf"))
        for _ in range(repeat + 1):  # (the first run of each writes the bytecode cache)
            for name, cmd in cmds.items():
                best[name] = min(best[name], _best_process(cmd, env, 1))
        a = np.loadtxt(t / "a.csv", delimiter=",", skiprows=1)
        b = np.loadtxt(t / "b.csv", delimiter=",", skiprows=1)
    return best, float(np.abs(a - b).max())


#: Start-up processes, each the one before plus what it names (the bytecode cached, :func:`_env`).
STARTS = {
    "python -c pass": "pass",
    "+ import numpy": "import numpy",
    "+ import pinocchio": "import numpy, pinocchio",
    "+ deltarod's torques command (click, deltarod)": "import numpy, pinocchio, deltarod.cli.motion",
}


def breakdown(repeat: int) -> tuple[dict[str, float], dict[str, tuple[float, float]]]:
    """Where the two processes' time goes, s: the start-up layers (:data:`STARTS`, processes that only import), and
    the parts of each run on the 60 s CSV measured in process (best of ``repeat``): start-up, reading the CSV,
    computing the torques, writing the CSV (deltarod's as ``deltarod torques`` does them: the streamed reader with
    its checks, the registry's model per chunk, the streamed writer committing its file; the baseline's as its
    script does: np.loadtxt, the model, np.savetxt)."""
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        env = _env(True, t)
        starts = {}
        for label, code in STARTS.items():
            _best_process([sys.executable, "-c", code], env, 1)  # the bytecode cache written
            starts[label] = _best_process([sys.executable, "-c", code], env, repeat)
        csv, prm = t / "long.csv", preset("paper")
        files.write_trajectory(csv, long_gate(60.0))
        model = registry.get(registry.EXACT)
        read = lambda: [pc.traj for pc in streaming.trajectory_file(csv, prm).pieces()]  # noqa: E731
        trajs = read()
        tables = [np.column_stack([tr.t, model.total(prm, tr)]) for tr in trajs]

        def write() -> None:
            with files.output_set(), stream.writer(t / "tau.csv", list(files.TORQUE_COLUMNS)) as w:
                for table in tables:
                    w.write(table)

        x = np.loadtxt(csv, delimiter=",", skiprows=1)
        d = prm.to_dict()
        tau = np.column_stack([x[:, 0], numpy_baseline.model(d, x[:, 0], x[:, 1:4], x[:, 4:7], x[:, 7:10])])
        parts = {
            "start-up (interpreter and imports)": (
                starts["+ deltarod's torques command (click, deltarod)"],
                _best_process([sys.executable, "-c", "import json, sys, numpy"], env, repeat),
            ),
            "read the CSV (and check it)": (
                best_of(read, repeat),
                best_of(lambda: np.loadtxt(csv, delimiter=",", skiprows=1), repeat),
            ),
            "compute the torques": (
                best_of(lambda: [model.total(prm, tr) for tr in trajs], repeat),
                best_of(lambda: numpy_baseline.model(d, x[:, 0], x[:, 1:4], x[:, 4:7], x[:, 7:10]), repeat),
            ),
            "write the CSV (17 digits)": (
                best_of(write, repeat),
                best_of(
                    lambda: np.savetxt(t / "b.csv", tau, fmt="%.17g", delimiter=",", header="t,tau1,tau2,tau3", comments=""),
                    repeat,
                ),
            ),
        }
    return starts, parts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    print(f"machine: {machine()}; load average {os.getloadavg()[0]:.2f} (at the start)")
    print(f"threads for batched rnea: {reference.build(preset('paper')).threads}")
    gate = trajectories.standard("gate")
    ref = reference.build(preset("paper"))
    print(f"gate, {len(gate)} samples: torques {best_of(lambda: ref.torques(gate)) / len(gate) * 1e6:.2f} µs/sample")
    costs = per_sample(args.repeat)
    print("60 s at 1 kHz (60 001 samples), µs per sample:")
    for k, v in costs.items():
        print(f"  {k:<48} {v:7.3f}")
    tau, terms, rnea = (
        costs["torques (states + rnea + projection)"],
        costs["all terms (one pass)"],
        costs["rnea (Pinocchio, batched)"],
    )
    print(f"target torques <= 3 µs/sample: {tau:.2f} ({'met' if tau <= 3 else 'NOT met'}); torques / rnea = {tau / rnea:.2f}")
    print(f"target all terms <= 10 µs/sample: {terms:.2f} ({'met' if terms <= 10 else 'NOT met'})")
    best, diff = processes(args.repeat, floors=True)
    ours, base = best["deltarod"], best["numpy"]
    ratio = ours / base
    print(
        f"whole process on the 60 s trajectory CSV (start-up, CSV in and out), best of {args.repeat}, bytecode cached (as "
        f"installed): deltarod torques {ours:.2f} s, numpy baseline {base:.2f} s; ratio {ratio:.2f} (target <= 0.5: "
        f"{'met' if ratio <= 0.5 else 'NOT met'}); their torques differ by {diff:.2g} N·m at most"
    )
    for io in ("numpy", "arrow"):
        floor = best[f"floor ({io})"]
        print(
            f"  the floor, with {io}'s CSV (floor_process.py: Python, numpy, Pinocchio, the CSV in and out and Pinocchio's "
            f"rnea, nothing else): {floor:.2f} s, ratio {floor / base:.2f} to the numpy baseline"
        )
    cold_best, _ = processes(args.repeat, cached=False)
    cold, cold_base = cold_best["deltarod"], cold_best["numpy"]
    print(
        f"  the same from a source checkout with PYTHONDONTWRITEBYTECODE=1 (deltarod's modules compiled by every run): "
        f"deltarod torques {cold:.2f} s, numpy baseline {cold_base:.2f} s; ratio {cold / cold_base:.2f}"
    )
    starts, parts = breakdown(args.repeat)
    print("start-up, best of processes that only import (each line adds to the one before):")
    for label, sec in starts.items():
        print(f"  {label:<48} {sec:6.3f} s")
    print(f"the two processes' parts, s (best of {args.repeat}; in process but the start-up):")
    print(f"  {'':<40} {'deltarod':>9} {'numpy':>9}")
    for label, (a, b) in parts.items():
        print(f"  {label:<40} {a:9.3f} {b:9.3f}")
    sums = [sum(p[k] for p in parts.values()) for k in (0, 1)]
    print(f"  {'sum of the parts':<40} {sums[0]:9.3f} {sums[1]:9.3f}  (ratio {sums[0] / sums[1]:.2f})")
    print(f"  {'whole process, measured':<40} {ours:9.3f} {base:9.3f}")
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
