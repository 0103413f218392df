"""The floor of any process that computes the Delta's torques with Pinocchio, for bench_reference.py: nothing of
deltarod's, and the parts deltarod must do but this does not (the closed-loop states, the projection G^T tau, the
checks) taken as free. It starts Python, numpy and Pinocchio, builds the tree from the URDF, reads the trajectory
CSV, runs Pinocchio's batched rnea (two threads, in place) on one configuration per sample, and writes t and three
torques a sample exactly (every double round-trips).

Run: python floor_process.py URDF TRAJECTORY.csv OUT.csv [numpy|arrow]

``numpy``: numpy's CSV parser and CPython's 17-digit %-formatting (the fastest exact formatting measured with numpy,
bench_reference.py's docstring); ``arrow``: pyarrow's multithreaded CSV reader and writer (shortest round-trip
digits), its import included.
"""

from __future__ import annotations

import sys

import numpy as np
import pinocchio as pin


def main() -> None:
    urdf, traj_csv, out_csv = sys.argv[1:4]
    io = sys.argv[4] if len(sys.argv) > 4 else "numpy"
    model = pin.buildModelFromUrdf(urdf)
    if io == "arrow":
        import pyarrow as pa
        import pyarrow.csv as pc

        table = pc.read_csv(traj_csv)
        t = table.column("t").to_numpy()
    else:
        t = np.loadtxt(traj_csv, delimiter=",", skiprows=1)[:, 0]
    n = len(t)
    q = np.asfortranarray(np.repeat(pin.neutral(model)[:, None], n, axis=1))
    zero = np.zeros((model.nv, n), order="F")
    tau = np.empty((model.nv, n), order="F")
    pin.rneaInParallel(2, pin.ModelPool(model, 2), q, zero, zero, tau)
    if io == "arrow":
        pc.write_csv(pa.table({"t": t, "tau1": tau[0], "tau2": tau[1], "tau3": tau[2]}), out_csv)
    else:
        rows = np.column_stack([t, tau[:3].T])
        with open(out_csv, "w") as fh:
            fh.write("t,tau1,tau2,tau3\n")
            fh.write(("%.17g,%.17g,%.17g,%.17g\n" * n) % tuple(rows.ravel().tolist()))


if __name__ == "__main__":
    main()
