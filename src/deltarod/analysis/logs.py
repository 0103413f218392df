"""Measured joint logs of a real robot: the log format and reader, the platform motion recovered from the
joints (zero-phase smoothing and differentiation), and synthetic logs for tests and the docs.

Log format (CSV, one header line, columns found by name):
  ``t`` (s), ``theta1..3`` (rad), optionally ``dtheta1..3`` (rad/s), ``tau1..3`` (N·m) or ``current1..3`` (A,
  with a torque constant per motor). A unit may follow a name in brackets: ``theta1[deg]``, ``dtheta1[deg/s]``,
  ``t[ms]``; ``--deg`` reads unbracketed angles and rates in degrees. Sampling may be non-uniform (reported;
  uniform means to within the resolution of the time stamps, :func:`deltarod.analysis.filters.sampling`).

Smoothing and differentiation (the default, chosen for servo logs; :mod:`deltarod.analysis.filters` has the filters): a
Savitzky-Golay filter of polynomial order
``order`` (default 5) over a window of ``window`` s (default 0.025 s, 25 samples at 1 kHz), applied to the angles
on a uniform grid (the log is resampled by cubic-spline interpolation of the angles and torques, at its median
step, if it is not uniform) and differentiated analytically: it is zero-phase (a symmetric, non-causal filter),
exact on polynomials of degree <= order, and its error on a smooth motion is ~ window^(order+1) times the
motion's (order+1)-th derivative. The platform's pose comes from the measured angles themselves (forward
kinematics), its velocity and acceleration from the filtered rates and accelerations.

Accuracy of the default on 1 kHz synthetic logs of the standard trajectories (tests/test_logs.py; errors are the
norm of the error vector over the peak norm of the true quantity; docs/measured.md has the table):

* no noise: position < 1e-9 m (2.9e-16 measured). Where the jerk jumps, at the joints of the rest-to-rest
  segments, the filter smears the acceleration over one window: within half a window of a joint the
  acceleration is within 10 % of its peak (8.9 % measured on gate) and the velocity within 1e-3 (5.4e-4);
  farther away within 1e-4 (3.2e-5) and 1e-6 (6.3e-8). On ``line``, which has no joint inside, the acceleration
  is within 1e-5 of its peak everywhere (5.8e-6; 3.8e-7 farther than half a window from its ends). The
  reference's torques along the recovered motion meet the true ones to the same accuracy: 1e-4 of the leg's peak
  far from the joints (2.4e-5), 10 % near them (5.9e-2), except where Coulomb friction changes sign: at an
  instant of rest the recovered rate is a small number of either sign, and ``f_c sign(dtheta)`` jumps by up to
  2 f_c there.
* white angle noise of standard deviation s (plus quantisation, q / sqrt(12) for a count of q rad): the joint
  accelerations carry noise of RMS ``G2 s``, G2 = :func:`deltarod.analysis.filters.noise_gains` ``[2]`` =
  30544 s^-2 for the default at 1 kHz (the rate's gain is 123 s^-1), everywhere but within half a window of the log's
  ends, where the fit is one-sided and the gain grows up to 14 times (the validation report leaves those samples
  out). With s = 1e-5 rad, 2^20 counts/rev and 0.02 N·m of torque noise, over 8 seeds: joint-acceleration RMS
  error <= 1.5 G2 s (1.30 G2 s measured on gate, 1.07 on line); platform acceleration RMS error <= 3 % of its peak
  on gate (1.8 %), <= 7 % on line (5.2 %); the reference's torques from the recovered motion within 0.12 N·m RMS
  per leg of the true ones for ``paper`` (0.083) and 0.17 N·m for ``paper-identified`` (0.122; its heavier arms
  and bars turn the same acceleration noise into more torque), Coulomb sign changes left out.
"""

from __future__ import annotations

import math
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from ..core import limits, stream
from ..core.errors import DeltarodError, InputFileError, UnreachableError, cut, shown
from ..core.files import read_csv_lines, read_text, write_csv
from ..core.params import Params
from ..core.trajectories import Trajectory, at_times
from ..models import reference
from ..robots.delta_rod import kinematics
from . import filters

_UNITS = {
    "rad": 1.0,
    "deg": math.pi / 180,
    "rad/s": 1.0,
    "deg/s": math.pi / 180,
    "s": 1.0,
    "ms": 1e-3,
    "N·m": 1.0,
    "Nm": 1.0,
    "N.m": 1.0,
    "A": 1.0,
    "mNm": 1e-3,
}
#: The units each kind of column may carry (a column of another name may carry any known unit).
_UNITS_OF = {
    "t": ("s", "ms"),
    "theta": ("rad", "deg"),
    "dtheta": ("rad/s", "deg/s"),
    "tau": ("N·m", "Nm", "N.m", "mNm"),
    "current": ("A",),
}
_COL = re.compile(r"^\s*([A-Za-z_]+?)([123])?\s*(?:\[(.+)\])?\s*$")


@dataclass(frozen=True)
class JointLog:
    """A measured log: ``t`` (N,) s, ``theta`` (N, 3) rad, optional ``dtheta`` (N, 3) rad/s and ``tau`` (N, 3) N·m."""

    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray | None
    tau: np.ndarray | None
    source: str = "log"
    #: The file line (1-based, the header is line 1; a Parquet file's row + 1, :attr:`deltarod.core.stream.Chunk.lines`)
    #: of each sample, when read from a file.
    lines: np.ndarray | None = field(default=None, compare=False, repr=False)

    def line(self, i: int) -> int | None:
        """The file line of sample ``i`` (None for a log not read from a file)."""
        return None if self.lines is None else int(self.lines[i])

    @property
    def sampling(self) -> filters.Sampling:
        """Whether the log is uniform, and its step (:func:`deltarod.analysis.filters.sampling`)."""
        return filters.sampling(self.t)

    @property
    def uniform(self) -> bool:
        return self.sampling.uniform

    @property
    def rate_hz(self) -> float:
        return self.sampling.rate_hz


@dataclass(frozen=True)
class LogHeader:
    """What a log's header says: each column's ``names`` (normalised: ``theta1``, ``tau2``, ...) and ``scales`` (to
    SI), whether it gives rates, torques or currents (with ``torque_constants``)."""

    names: list[str]
    scales: list[float]
    torque_constants: tuple[float, float, float] | None

    @property
    def has(self) -> set[str]:
        return set(self.names)


def log_header(path: Path, line: str, deg: bool = False, torque_constants: tuple[float, float, float] | None = None) -> LogHeader:
    """Read a log's header ``line``: its columns and units; one-line errors naming the file and column."""
    names, scales = [], []
    for raw in line.split(","):
        m = _COL.match(raw)
        if not m:
            raise DeltarodError(f"{path} line 1: cannot read column name {shown(raw.strip())}")
        base, leg, unit = m.group(1), m.group(2) or "", m.group(3)
        if unit is not None and unit not in _UNITS:
            raise DeltarodError(
                f"{path} line 1, column {cut(raw.strip())}: unknown unit {shown(unit)}; known: {', '.join(_UNITS)}"
            )
        if unit is not None and base in _UNITS_OF and unit not in _UNITS_OF[base]:
            raise DeltarodError(
                f"{path} line 1, column {cut(raw.strip())}: unit {shown(unit)} does not fit a {base} column; "
                f"expected one of {', '.join(_UNITS_OF[base])}"
            )
        scale = _UNITS[unit] if unit is not None else (math.pi / 180 if deg and base in ("theta", "dtheta") else 1.0)
        names.append(base + leg)
        scales.append(scale)
    need = ["t", "theta1", "theta2", "theta3"]
    missing = [c for c in need if c not in names]
    if missing:
        raise DeltarodError(f"{path} line 1: missing column(s) {', '.join(missing)}; a log needs t,theta1,theta2,theta3")
    for base in ("dtheta", "tau", "current"):
        have = [f"{base}{i}" for i in (1, 2, 3) if f"{base}{i}" in names]
        if have and len(have) < 3:
            lack = [f"{base}{i}" for i in (1, 2, 3) if f"{base}{i}" not in names]
            raise DeltarodError(f"{path} line 1: column(s) {', '.join(have)} without {', '.join(lack)}; give all three legs")
    if torque_constants is not None and "current1" not in names:
        raise DeltarodError(
            f"{path} line 1: torque constants were given, but the log has no current columns "
            "(current1..current3) for them to convert" + (" (it has torques tau1..tau3)" if "tau1" in names else "")
        )
    if "tau1" not in names and "current1" in names:
        if torque_constants is None:
            raise DeltarodError(
                f"{path} line 1, columns current1..current3: the log has motor currents: give the torque "
                "constants (N·m/A, one per motor) to turn them into torques"
            )
        if len(torque_constants) != 3 or not all(math.isfinite(k) and k > 0 for k in torque_constants):
            raise DeltarodError(f"torque constants must be three positive numbers (N·m/A), got {shown(tuple(torque_constants))}")
    return LogHeader(names, scales, torque_constants)


def log_torques(path: Path, header: LogHeader, cols: dict[str, np.ndarray], line_of: np.ndarray) -> np.ndarray | None:
    """The log's torques (N, 3) N·m from its scaled columns ``cols`` (tau, or currents times the torque constants),
    or None; a torque beyond any motor is one line naming the file line and column."""
    tau = None
    if "tau1" in cols:
        tau = np.column_stack([cols[f"tau{i}"] for i in (1, 2, 3)])
    elif "current1" in cols:
        kt = header.torque_constants
        assert kt is not None
        tau = np.column_stack([cols[f"current{i}"] * kt[i - 1] for i in (1, 2, 3)])
    if tau is not None:
        with np.errstate(over="ignore", invalid="ignore"):
            bad = ~(np.abs(tau) <= limits.MAX_TORQUE)
        if bad.any():
            k, leg = (int(x) for x in np.argwhere(bad)[0])
            col = f"tau{leg + 1}" if "tau1" in cols else f"current{leg + 1} (times its torque constant)"
            raise DeltarodError(
                f"{path} line {line_of[k]}, column {col}: torque {tau[k, leg]:.6g} N·m is more than "
                f"{limits.MAX_TORQUE:g} N·m in size, beyond any motor"
            )
    return tau


def check_gaps(path: Path, t: np.ndarray, line_of: np.ndarray, gap_factor: float = 5.0) -> None:
    """A gap in time longer than ``gap_factor`` times the median step: one line naming the file line."""
    dt = np.diff(t)
    if dt.size and np.any(dt > gap_factor * np.median(dt)):
        k = int(np.argmax(dt > gap_factor * np.median(dt))) + 1
        raise DeltarodError(
            f"{path} line {line_of[k]}, column t: a gap in time of {dt[k - 1]:.6g} s after t = {t[k - 1]:.6g} s "
            f"(more than {gap_factor:g} x the median step {np.median(dt):.3g} s)"
        )


def check_stamps(path: str | Path, t: np.ndarray, lines: np.ndarray, before: float | None = None) -> None:
    """Time stamps deltarod computes with (:func:`deltarod.core.limits.time_problem`) along ``t`` (N,) s, the rows
    at file ``lines`` (N,) of ``path`` (a part of it: ``before`` the previous part's last time, or None), or one
    line naming the file line (a Parquet file's row) where they are not."""
    bad = limits.time_problem(t if before is None else np.concatenate([[before], t]))
    if bad is None:
        return
    k, why = bad
    line = int(lines[k if before is None else k - 1])
    raise InputFileError(
        f"{stream.place(path, line)}, column t: {why}: not a time stamp deltarod computes with",
        str(path),
        None if stream.is_parquet(path) else line,
        "t",
    )


def read_log(
    path: str | Path, deg: bool = False, torque_constants: tuple[float, float, float] | None = None, gap_factor: float = 5.0
) -> JointLog:
    """Read a joint log; errors name the file, the line and the column."""
    path = Path(path)
    lines = read_text(path, "log").splitlines()
    if not lines:
        raise DeltarodError(f"{path}: empty log; expected a header with t,theta1,theta2,theta3")
    h = log_header(path, lines[0], deg, torque_constants)
    names, scales = h.names, h.scales
    tmp = "\n".join([",".join(names)] + lines[1:])
    cols, line_of = _read_renamed(path, tmp, names)
    cols = {k: v * scales[names.index(k)] for k, v in cols.items()}
    t = cols["t"]
    check_stamps(path, t, line_of)
    check_gaps(path, t, line_of, gap_factor)
    theta = np.column_stack([cols[f"theta{i}"] for i in (1, 2, 3)])
    dtheta = np.column_stack([cols[f"dtheta{i}"] for i in (1, 2, 3)]) if "dtheta1" in cols else None
    tau = log_torques(path, h, cols, line_of)
    return JointLog(t, theta, dtheta, tau, str(path), line_of)


def _read_renamed(path: Path, text: str, names: list[str]) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """:func:`~deltarod.core.files.read_csv_lines` on the text with normalised names (the file's own lines: blank and
    comment lines are not rows), errors still naming ``path``."""
    with tempfile.NamedTemporaryFile("w", suffix=".csv", delete=False) as f:
        f.write(text)
        tmp = Path(f.name)
    try:
        return read_csv_lines(tmp, [n for n in names if n], time_column="t")
    except DeltarodError as exc:
        raise DeltarodError(str(exc).replace(str(tmp), str(path))) from None
    finally:
        tmp.unlink(missing_ok=True)


@dataclass(frozen=True)
class Recovered:
    """Motion recovered from a log: the platform trajectory and the smoothed joint motion (uniform grid)."""

    traj: Trajectory
    theta: np.ndarray
    dtheta: np.ndarray
    ddtheta: np.ndarray
    tau: np.ndarray | None
    resampled: bool


def platform_motion(
    params: Params, theta: np.ndarray, dtheta: np.ndarray, ddtheta: np.ndarray, t: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Platform position (N, 3) m by forward kinematics, velocity v = J^-1 dtheta and acceleration from the
    differentiated closure s_i·(a - ...) (the inverse of kinematics.joint_motion's rate equations)."""
    try:
        return kinematics.platform_motion(params, theta, dtheta, ddtheta, t)
    except UnreachableError as exc:
        where = f" (t = {t[exc.index]:.6g} s)" if t is not None else ""
        raise UnreachableError(
            f"joint angles at sample {exc.index}{where} are outside the reachable set: {exc}",
            exc.index,
            None if t is None else float(t[exc.index]),
        ) from None


def check_reach(params: Params, log: JointLog) -> None:
    """Raise, naming the file, line (``row`` of a Parquet file, :func:`deltarod.core.stream.place`), columns, sample
    and time, at the first sample whose angles the robot cannot take: the three legs do not meet, a leg is
    stretched or folded (singular), or the rod cannot reach the platform."""

    def fail(i: int, why: str) -> None:
        where = stream.place(log.source, int(log.lines[i])) if log.lines is not None else log.source
        raise UnreachableError(
            f"{where}, columns theta1..theta3: joint angles ({', '.join(f'{x:.6g}' for x in log.theta[i])}) rad "
            f"at sample {i} (t = {log.t[i]:.6g} s) are outside the reachable set: {why}",
            i,
            float(log.t[i]),
        ) from None

    try:
        p = kinematics.forward_kinematics(params, log.theta)
    except UnreachableError as exc:
        fail(exc.index, "the three legs do not meet")
    try:
        kinematics.leg_geometry(params, p, log.theta)
    except UnreachableError as exc:
        fail(exc.index, f"leg {exc.leg} is singular (its upper arm in line with its bars)")
    try:
        kinematics.check_rod_reach(params, p)
    except UnreachableError as exc:
        fail(exc.index, exc.why or str(exc))
    above = ~(p[:, 2] < 0)
    if above.any():
        i = int(np.argmax(above))
        fail(i, f"the platform would be at or above the base (z = {p[i, 2]:.6g} m; it hangs below, z < 0)")


def recover(params: Params, log: JointLog, filt: filters.Filter = filters.SavitzkyGolay()) -> Recovered:
    """Smooth and differentiate the log's angles with ``filt`` (:mod:`deltarod.analysis.filters`; the
    Savitzky-Golay filter of the module's docstring by default), then the platform motion (every model can be
    evaluated on it)."""
    check_reach(params, log)
    t, theta, tau = log.t, log.theta, log.tau
    s = log.sampling
    resampled = not s.uniform
    if resampled:
        dt = s.step  # the median step
        grid = t[0] + dt * np.arange(int(math.floor((t[-1] - t[0]) / dt)) + 1)
        theta = CubicSpline(t, theta, axis=0)(grid)
        tau = None if tau is None else CubicSpline(t, tau, axis=0)(grid)
        t = grid
    # the pose from the measured angles themselves (exact on a noise-free log), the rates from the filter
    theta, dth, ddth = filters.joint_motion(t, theta, filt)
    p, v, a = platform_motion(params, theta, dth, ddth, t)
    return Recovered(Trajectory(t, p, v, a, name=Path(log.source).stem), theta, dth, ddth, tau, resampled)


def synthetic(
    params: Params,
    traj: Trajectory,
    rate_hz: float = 1000.0,
    torque_noise: float = 0.0,
    angle_noise: float = 0.0,
    counts_per_rev: int | None = None,
    time_offset: float = 0.0,
    seed: int = 0,
    max_samples: int = limits.MAX_SAMPLES,
) -> JointLog:
    """A "measured" log whose truth is known: the reference's motion and torques along ``traj`` sampled at
    ``rate_hz``, with Gaussian torque and angle noise, encoder quantisation and a time offset. More than
    ``max_samples`` samples are refused (:class:`~deltarod.core.errors.SizeError`) before any is computed; so is a time
    offset so large that the time stamps could not be told apart in double precision."""
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, (int, float)) or not (math.isfinite(rate_hz) and rate_hz > 0):
        raise DeltarodError(f"the sampling rate must be a positive number of Hz, got {shown(rate_hz)}")
    if not math.isfinite(time_offset):
        raise DeltarodError(f"the time offset must be a finite time in s, got {shown(time_offset)}")
    limits.check_size(
        f"a {traj.duration:.6g} s log at {rate_hz:.6g} Hz", traj.duration * rate_hz + 1, max_samples, "log samples", 3000.0
    )
    end = max(abs(traj.t[0] + time_offset), abs(traj.t[-1] + time_offset))
    if end > limits.MAX_TIME or np.spacing(end) > 1e-3 / rate_hz:  # jitter below 0.1 % of a step
        raise DeltarodError(
            f"time offset {shown(time_offset)} s: time stamps near {end:.3g} s are "
            + (
                f"beyond ±{limits.MAX_TIME:g} s"
                if end > limits.MAX_TIME
                else f"{float(np.spacing(end)):.3g} s apart in double precision, "
                f"too coarse for samples {1 / rate_hz:.3g} s apart "
                "(they would repeat or jitter)"
            )
        )
    n = int(round(traj.duration * rate_hz)) + 1
    if n < 2:
        raise DeltarodError(f"a {traj.duration:.6g} s log at {rate_hz:.6g} Hz has {n} sample: a log needs at least two")
    tt = traj.t[0] + np.arange(n) / rate_hz
    sampled = at_times(traj, tt)
    jm = kinematics.trajectory_joints(params, sampled)
    tau = reference.build(params).torques(sampled)
    rng = np.random.default_rng(seed)
    theta = jm.theta + angle_noise * rng.standard_normal(jm.theta.shape)
    if counts_per_rev:
        q = 2 * math.pi / counts_per_rev
        theta = np.round(theta / q) * q
    tau = tau + torque_noise * rng.standard_normal(tau.shape)
    return JointLog(tt + time_offset, theta, None, tau, f"synthetic {traj.name}")


def write_log(path: str | Path, log: JointLog) -> None:
    """Write a log in the format above (rad, rad/s, N·m)."""
    header, cols = ["t", "theta1", "theta2", "theta3"], [log.t, log.theta]
    if log.dtheta is not None:
        header += ["dtheta1", "dtheta2", "dtheta3"]
        cols.append(log.dtheta)
    if log.tau is not None:
        header += ["tau1", "tau2", "tau3"]
        cols.append(log.tau)
    write_csv(path, header, np.column_stack(cols))
