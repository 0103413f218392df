"""A robot's actuated-joint motion from a file: :func:`from_file` reads a joint trajectory CSV
(:func:`deltarod.core.files.read_joint_trajectory`) and, when it holds only positions (the ``q_`` columns),
estimates the rates and accelerations with the project's smoothing differentiator (:data:`DIFFERENTIATOR`).

The differentiator is the Savitzky-Golay filter of the measured logs (:class:`deltarod.analysis.filters.SavitzkyGolay`,
docs/measured.md) with its defaults there: a polynomial of order 5 fitted over 0.025 s (25 samples at 1 kHz; at
least 7 samples at a coarser rate), differentiated analytically. Why these: order 5 is exact on polynomials of
degree <= 5, so a quintic rest-to-rest move (the standard motion of deltarod) is differentiated to round-off away
from the joints of its segments, where the jerk jumps and one window smears the jump; the short window keeps that
smear, and the lag-free (symmetric) fit, local; the same filter as the measured logs keeps one differentiator in
the project, with its noise gains stated there. A file of noisy measured positions may want a longer window: pass
another filter (any object with ``apply(t, x) -> (x, dx, ddx)``). The positions are kept as given (not smoothed),
as for the measured logs (:func:`deltarod.analysis.filters.joint_motion`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core import files
from ..core.errors import DeltarodError, InputFileError, shown
from ..core.joint_trajectories import JointTrajectory, quintic_moves
from ..models.generic import Robot
from .filters import Filter, SavitzkyGolay, joint_motion, sampling

#: The differentiator of a file with positions only: Savitzky-Golay, order 5, 0.025 s (see the module's docstring).
DIFFERENTIATOR = SavitzkyGolay(window_s=0.025, order=5)


def from_file(path: str | Path, joints: tuple[str, ...], filt: Filter = DIFFERENTIATOR) -> JointTrajectory:
    """The motion of the actuated ``joints`` (the robot's, in its order) in the joint trajectory CSV ``path``:
    as given when the file has ``v_`` and ``a_`` columns; with only ``q_`` columns, the rates and accelerations
    from ``filt`` (default :data:`DIFFERENTIATOR`), which needs uniformly spaced times (to within the resolution of
    the time stamps, :func:`deltarod.analysis.filters.sampling`) and enough samples for its window (one-line errors
    naming the file and the sample otherwise)."""
    cols = files.read_joint_trajectory(path, joints)
    if cols.v is not None:
        return cols.trajectory()
    t = cols.t
    s = sampling(t)
    if len(t) > 2 and not s.uniform:
        dt, step = np.diff(t), s.median
        # the steps' spread is above the tolerance, so some step is more than half of it from the median
        bad = np.flatnonzero(np.abs(dt - step) > s.tolerance / 2)
        if bad.size:
            k = int(bad[0]) + 1
            line = "" if cols.lines is None else f" line {int(cols.lines[k])}"
            raise InputFileError(
                f"{cols.path}{line}, sample {k} (t = {float(t[k])!r} s): time step {float(dt[k - 1])!r} s, expected "
                f"{step:.6g} s (the median step): a file of positions only (q_ columns) needs uniformly spaced "
                "times to estimate the rates",
                cols.path,
            )
    try:
        estimated = joint_motion(t, cols.q, filt)
    except DeltarodError as exc:
        raise InputFileError(f"{cols.path}: cannot estimate the rates from the q_ columns: {exc}", cols.path) from None
    return cols.trajectory(estimated)


def resolve(spec: str, robot: Robot) -> JointTrajectory:
    """The motion ``spec`` names for ``robot``: one of the standard motions its description lists (quintic moves of
    its actuated joints, analytic), or a joint trajectory CSV file (:func:`from_file`)."""
    motions = robot.description.motions
    if spec in motions:
        m = motions[spec]
        return quintic_moves(spec, robot.joints, m["waypoints"], m["durations"])
    path = Path(spec)
    if not path.exists():
        named = f"; robot {robot.name!r} names the motions {', '.join(motions)}" if motions else ""
        raise DeltarodError(f"motion {shown(spec)}: no such file{named} (expected a joint trajectory CSV or a motion's name)")
    return from_file(path, robot.joints)


def task(spec: str | Path, robot: Robot) -> JointTrajectory:
    """The actuated joints' motion that moves ``robot``'s end effector along the trajectory CSV ``spec`` (t, x, y, z
    and their rates and accelerations: :func:`deltarod.core.files.read_trajectory`)."""
    return robot.task_motion(files.read_trajectory(spec))
