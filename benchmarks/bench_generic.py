"""Cost of the generic closed-loop path (any robot: the whole motion at once where it applies, else per-sample
Newton; velocity map, accelerations, batched rnea) against the Delta's closed-form path on the same robot, per
trajectory sample; and per sample on the example robots. The two paths agree to 1e-10 N·m (tests/test_generic.py,
tests/test_batched_loop.py).

Run: python benchmarks/bench_generic.py [--long 60]   (target from issue 17: the generic path on the Delta within 5x
of the closed-form path per sample)

Measured (Intel Xeon, 2 cores, Python 3.11.7, numpy 2.4.6, gcc 12, load average 1.1-1.7), with the compiled walk: the
Delta's gate (601 samples) closed form 3.9 µs/sample, generic 14.8 (states 12.0): ratio 3.8; the gate for 60 s
(60 001 samples) closed form 3.1, generic 11.8: ratio 3.8; agreement 1.1e-12 N·m. The same states by the numpy
whole-motion path 67.1, by the Pinocchio walk 187.6 µs/sample. The five-bar and the knee 1.7 µs/sample (the
Pinocchio walk: 118 and 117).

Measured (AMD EPYC, 2 cores, the same software, load average 0.5-1.2; a noisy machine, the closed form 2.9-4.0 µs on
60 s): the gate closed form 4.1-4.9, generic 17.5-20.1 (states 15.0-16.3): ratio 4.0-4.2; 60 s closed form 2.9-4.0,
generic 12.7-14.2 (states 7.7-10.3, the walk in two segments at once; 12.1 walked whole): ratio 3.2-3.8, 5.0 before
the segments; the numpy whole-motion path 80-90, the Pinocchio walk 318-345 µs/sample; the five-bar and the knee
1.8-2.4.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

from common import best_of, long_gate, machine  # noqa: E402
from deltarod import preset  # noqa: E402
from deltarod import robot as robot_api  # noqa: E402
from deltarod.analysis import joint_motion  # noqa: E402
from deltarod.core import trajectories  # noqa: E402
from deltarod.core.joint_trajectories import JointTrajectory  # noqa: E402
from deltarod.models import generic, reference  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _delta(traj, ref, robot, per_sample: bool) -> None:
    jm = ref.states(traj).joints
    motion = JointTrajectory(traj.t, jm.theta, jm.dtheta, jm.ddtheta, robot.joints, traj.name)
    n = len(traj)
    closed = best_of(lambda: ref.torques(traj)) / n * 1e6
    gen = best_of(lambda: robot.torques(motion), repeat=3) / n * 1e6
    states = best_of(lambda: robot.states(motion), repeat=3) / n * 1e6
    diff = float(np.abs(robot.torques(motion) - ref.torques(traj)).max())
    line = (
        f"Delta, {traj.name} ({n} samples): closed form {closed:.1f} µs/sample | generic {gen:.1f} µs/sample "
        f"(states {states:.1f}) | ratio {gen / closed:.1f} (target <= 5) | largest difference {diff:.2g} N·m"
    )
    if per_sample:
        compiled, robot.compiled = robot.compiled, None
        whole = best_of(lambda: robot.states(motion), repeat=3) / n * 1e6
        batched, robot.batched = robot.batched, None
        walk = best_of(lambda: robot.states(motion), repeat=3) / n * 1e6
        robot.batched, robot.compiled = batched, compiled
        line += f" | states: numpy whole motion {whole:.1f}, Pinocchio walk {walk:.1f} µs/sample"
    print(line)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--long", type=float, default=60.0, help="seconds of the long gate at 1 kHz (0: skip)")
    args = ap.parse_args()
    print(f"machine: {machine()}")
    ref = reference.build(preset("paper"))
    robot = generic.Robot(ref.robot_description())
    print(robot.solver_text())
    _delta(trajectories.standard("gate"), ref, robot, per_sample=True)
    if args.long:
        _delta(long_gate(args.long), ref, robot, per_sample=False)
    for folder in ("five_bar", "four_bar_knee"):
        path = ROOT / "urdf" / folder
        if not path.exists():
            continue
        rb = robot_api.load(path)
        for name in rb.description.motions:
            m = joint_motion.resolve(name, rb)
            t = best_of(lambda rb=rb, m=m: rb.torques(m), repeat=3) / len(m) * 1e6
            print(f"{rb.name}, {name} ({len(m)} samples): generic {t:.1f} µs/sample; {rb.mobility().text()}")


if __name__ == "__main__":
    main()
