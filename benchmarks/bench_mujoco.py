"""Cost per trajectory sample of the MuJoCo closed-loop inverse dynamics on the gate, step by step, beside
the Pinocchio reference's.

Run: python benchmarks/bench_mujoco.py   (needs deltarod[mujoco])
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from common import best_of, machine  # noqa: E402
from deltarod import preset  # noqa: E402
from deltarod.core import trajectories
from deltarod.models import mujoco_reference as MR
from deltarod.models import reference


def main() -> None:
    mujoco = MR.import_mujoco()
    print(f"machine: {machine()}")
    print(f"mujoco {mujoco.__version__}")
    prm = preset("paper")
    traj = trajectories.standard("gate")
    n = len(traj)
    t_build = best_of(lambda: MR.build(prm), repeat=3)
    eng = MR.build(prm)
    st = eng.states_from.states(traj)
    ms = eng.convert(st)
    tree_model = eng._tree_model()
    _, Jc = eng._run(tree_model, ms, jacobians=True)
    rows = [
        ("closed-loop states (reference's closed form)", best_of(lambda: eng.states_from.states(traj))),
        ("conversion to MuJoCo's qpos/qvel/qacc", best_of(lambda: eng.convert(st))),
        ("mj_inverse (constraints off) per sample", best_of(lambda: eng._run(tree_model, ms))),
        ("mj_inverse + 14 mj_jacSite per sample", best_of(lambda: eng._run(tree_model, ms, jacobians=True))),
        ("G from the closure Jacobians (cond + solve)", best_of(lambda: eng.velocity_map(Jc))),
        ("torques, all steps from the states", best_of(lambda: eng.torques(traj, ms))),
        ("torques, all steps from the trajectory", best_of(lambda: eng.torques(traj))),
        ("terms (10 terms: 9 passes)", best_of(lambda: eng.terms(traj, ms), repeat=3)),
    ]
    print(f"gate: {n} samples; building the MuJoCo model (MJCF text + compile + Pinocchio states model): {t_build * 1e3:.1f} ms")
    for label, t in rows:
        print(f"  {label:<48} {t / n * 1e6:8.2f} µs/sample")
    ref = reference.build(prm)
    print(f"  {'Pinocchio reference torques, for comparison':<48} {best_of(lambda: ref.torques(traj)) / n * 1e6:8.2f} µs/sample")


if __name__ == "__main__":
    main()
