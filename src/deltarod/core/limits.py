"""What deltarod computes at all: physical ranges of the parameters and of a motion, and the size budgets.

Inside these bounds every result is a finite double; outside them the numbers would mean nothing (a
platform moving faster than any motor can drive it, a 1e308 kg platform) or would need more memory than a
workstation has. Each bound is generous: orders of magnitude beyond any Delta robot, orders of magnitude
below where double precision breaks. docs/robustness.md lists them with the messages they give.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import DeltarodError, MotionError, SizeError, UnreachableError, number, shown

# ------------------------------------------------------------------------------------------ parameters
#: Lengths (R, r, a, b, h, l1, l2), m: from a micrometre (below it a rigid-body model means nothing) to 100 m
#: (the largest Delta robots are about 2 m across).
LENGTH_RANGE = (1e-6, 100.0)
#: Masses (kg), the rotor inertia (kg·m²), the rod's damping (N·s/m) and the actuators' friction (N·m·s/rad,
#: N·m): at most a million in SI units. The presets' largest such value is 0.832; products of a few of these
#: with lengths, speeds and accelerations inside their bounds stay far below the largest double (1.8e308).
MAX_MASS = 1e6
MAX_INERTIA = 1e6
MAX_DISSIPATION = 1e6
#: Gravity, m/s²: from 0 (in space) to 1000 (about 100 g; Jupiter's is 24.8).
MAX_GRAVITY = 1e3
#: Leg angles alpha_i, deg: each within [-360, 360]; two legs closer than this (modulo 360) coincide.
ALPHA_LIMIT = 360.0
MIN_LEG_SEPARATION_DEG = 1.0

# ------------------------------------------------------------------------------------------ motions
#: Platform speed, m/s: ten times the fastest industrial Delta robots (about 10 m/s).
MAX_SPEED = 100.0
#: Platform acceleration, m/s²: 1e5 (10 000 g), some 500 times the fastest Delta robots (about 150 m/s²).
MAX_ACCELERATION = 1e5
#: The elbows (the upper arms' tips), m/s and m/s²: ten times the platform's bounds. Away from a singular leg an elbow
#: moves at about the platform's speed (the legs' transmission is of order 1); near one (the upper arm in line with its
#: bars) a motion within the platform's bounds turns the motor without bound, and its torques (as dtheta²) mean
#: nothing: such a pose is refused for that motion (:func:`deltarod.robots.delta_rod.kinematics.check_elbows`).
MAX_ELBOW_SPEED = 10 * MAX_SPEED
MAX_ELBOW_ACCELERATION = 10 * MAX_ACCELERATION
#: Time stamps, s: within ±1e10 s (317 years; Unix-epoch stamps in s are about 1.7e9).
MAX_TIME = 1e10
#: Shortest time step, s: a nanosecond (no servo samples at a GHz; below it differences lose their digits).
MIN_TIME_STEP = 1e-9
#: Measured torques, N·m: at most a million (the largest servo motors give about 1e4 N·m).
MAX_TORQUE = 1e6

# ------------------------------------------------------------------------------------------ sizes
#: Default budgets of the commands that choose a size from their options (raise with ``max_samples``, on the
#: command line ``--max-samples N``). Each is about 1 GB of memory at most:
#: samples of a computed motion (reference states and torques take about 3 kB per sample),
MAX_SAMPLES = 300_000
#: frames of an animation (about 30 kB per frame while the page is built, 4 kB in the page),
MAX_FRAMES = 30_000
#: cases of a study (each a 601-sample motion; the case list takes about 1 kB per case, the run 0.1 s per
#: case and core).
MAX_CASES = 100_000


def check_length(key: str, value: float) -> str | None:
    """Why ``value`` m is not a length deltarod computes with (None if it is)."""
    lo, hi = LENGTH_RANGE
    if not lo <= value <= hi:
        return f"must be from {number(lo)} m to {number(hi)} m"
    return None


def check_at_most(value: float, limit: float, unit: str) -> str | None:
    if value > limit:
        return f"must be at most {number(limit)} {unit}"
    return None


def check_alpha(alpha_deg: tuple[float, float, float]) -> str | None:
    """Why three leg angles (deg) make no Delta (None if they do): out of range, or two legs coinciding."""
    for x in alpha_deg:
        if abs(x) > ALPHA_LIMIT:
            return f"each leg angle must be within [-{ALPHA_LIMIT:g}, {ALPHA_LIMIT:g}] deg, got {number(x)}"
    for i in range(3):
        for j in range(i + 1, 3):
            gap = abs((alpha_deg[i] - alpha_deg[j] + 180.0) % 360.0 - 180.0)
            if gap < MIN_LEG_SEPARATION_DEG:
                return (
                    f"legs {i + 1} and {j + 1} coincide (alpha {number(alpha_deg[i])} and {number(alpha_deg[j])} deg are "
                    f"{gap:.3g} deg apart, less than {MIN_LEG_SEPARATION_DEG:g} deg): the three legs must be distinct "
                    "(the mechanism is degenerate, its Jacobian singular everywhere)"
                )
    return None


def _first(mask: np.ndarray) -> int:
    return int(np.argmax(mask))


def _norms(arr: np.ndarray) -> np.ndarray:
    """Euclidean norm of each row (N, 3) -> (N,), without overflow for rows near the largest double."""
    if not arr.size:
        return np.zeros(arr.shape[0])
    big = np.max(np.abs(arr), axis=1)
    with np.errstate(invalid="ignore"):
        scale = np.where(big > 0, big, 1.0)
        return big * np.linalg.norm(arr / scale[:, None], axis=1)


def time_problem(t: np.ndarray) -> tuple[int, str] | None:
    """The first sample whose time stamp deltarod does not compute with, and why (None if all are fine): beyond
    ±:data:`MAX_TIME`, or less than :data:`MIN_TIME_STEP` after the previous one."""
    big = ~(np.abs(t) <= MAX_TIME)
    if big.any():
        i = _first(big)
        return i, f"time {number(t[i])} s is beyond ±{number(MAX_TIME)} s (317 years)"
    if t.size > 1:
        short = np.diff(t) < MIN_TIME_STEP
        if short.any():
            i = _first(short) + 1
            return i, (
                f"time {number(t[i])} s is only {float(t[i] - t[i - 1]):.3g} s after the previous sample "
                f"(the shortest step deltarod computes with is {MIN_TIME_STEP:g} s)"
            )
    return None


def check_motion(traj) -> None:
    """Refuse a motion that no Delta makes, naming its first bad sample: time stamps beyond :data:`MAX_TIME` or
    closer than :data:`MIN_TIME_STEP`, a platform speed above :data:`MAX_SPEED` or acceleration above
    :data:`MAX_ACCELERATION` (beyond what any motor drives), or the platform at or above the base (z >= 0; the
    robot hangs below its base, and the paper's rod coordinates do not exist there: this one is an
    :class:`UnreachableError`). Every model calls it first, so that the reference, the paper model and MuJoCo
    refuse the same inputs with the same message."""
    name, t = traj.name, traj.t
    bad_t = time_problem(t)
    if bad_t is not None:
        i, why = bad_t
        raise MotionError(f"trajectory {name!r}: at sample {i}, {why}: not a time deltarod computes with", i, None)
    for what, arr, limit, unit in (("speed", traj.v, MAX_SPEED, "m/s"), ("acceleration", traj.a, MAX_ACCELERATION, "m/s²")):
        with np.errstate(over="ignore", invalid="ignore"):  # a huge or non-finite value fails the test: measured below
            if np.all(np.einsum("ij,ij->i", arr, arr) <= limit * limit):
                continue
        size = _norms(arr)
        bad = ~(size <= limit)
        if bad.any():
            i = _first(bad)
            raise MotionError(
                f"trajectory {name!r}: platform {what} {float(size[i]):.6g} {unit} at sample {i} (t = {number(t[i])} s) "
                f"is more than {number(limit)} {unit}, beyond what any motor drives (docs/robustness.md)",
                i,
                float(t[i]),
            )
    above = ~(traj.p[:, 2] < 0)
    if above.any():
        i = _first(above)
        raise UnreachableError(
            f"trajectory {name!r}: the platform is at or above the base at sample {i} (t = {number(t[i])} s): "
            f"z = {number(traj.p[i, 2])} m; the robot hangs below its base (z < 0)",
            i,
            float(t[i]),
        )


def check_size(
    what: str, needed: float, limit: int, unit: str, per_unit_bytes: float | None = None, parameter: str = "max_samples"
) -> None:
    """Refuse, before any memory is spent, a request of ``needed`` units (samples, frames, cases) above
    ``limit``; the message gives the size it would need and how to allow it."""
    if isinstance(limit, bool) or not isinstance(limit, (int, np.integer)) or limit < 1:
        raise DeltarodError(f"{parameter} must be a whole number >= 1, got {shown(limit)}")
    if not math.isfinite(needed) or needed > limit:
        mem = ""
        if per_unit_bytes is not None and math.isfinite(needed):
            mem = f" (about {_bytes(needed * per_unit_bytes)})"
        amount = f"{needed:.3g}" if math.isfinite(needed) else "infinitely many"
        if math.isfinite(needed) and float(amount) <= limit:  # rounded to the limit or below it (1e+05 of 100000)
            amount = f"{int(needed)}" if float(needed).is_integer() else f"{needed:.{len(str(limit)) + 3}g}"
        raise SizeError(
            f"{what} would need {amount} {unit}{mem}, more than the limit of {limit} {unit}", needed, int(limit), parameter
        )


def _bytes(n: float) -> str:
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"
