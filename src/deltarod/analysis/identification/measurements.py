"""Measurements for identification: virtual ones (the reference's torques along a motion, with noise and encoder
quantisation), the measurement CSV, and a robot's joint log read as a measurement."""

from __future__ import annotations

import contextlib
import math
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...core import files, limits, stream
from ...core.errors import DeltarodError, placed, sample_of, shifted, shown
from ...core.params import Params, preset
from ...core.trajectories import Trajectory
from ...models import reference
from ...robots.delta_rod import kinematics
from .. import filters, logs

#: The measurement CSV: the specification's joint trajectory columns, then the motor torques.
MEASUREMENT_COLUMNS = files.JOINT_COLUMNS + ("tau1", "tau2", "tau3")


@dataclass(frozen=True)
class Measurement:
    """What the robot records along a motion: ``t`` (N,) s, motor angles ``theta`` (N, 3) rad, rates
    ``dtheta`` rad/s, accelerations ``ddtheta`` rad/s² and torques ``tau`` (N, 3) N·m (specification signs).

    ``info`` says how a virtual measurement was made (not stored in the CSV). A measurement read from a file (or a
    part of one) knows its ``source`` (the path), each sample's file ``lines`` (N,) (:attr:`~deltarod.core.stream.
    Chunk.lines`) and the index in the whole file of its first sample, ``first``: an error met computing on it
    names the file, the line and the sample in the whole file (:meth:`naming_errors`)."""

    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    ddtheta: np.ndarray
    tau: np.ndarray
    name: str = "measurement"
    info: dict = field(default_factory=dict, compare=False)
    source: str | None = field(default=None, compare=False)
    lines: np.ndarray | None = field(default=None, compare=False, repr=False)
    first: int = field(default=0, compare=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise DeltarodError(f"measurement {self.name!r}: needs a time vector of at least 2 samples")
        for key in ("theta", "dtheta", "ddtheta", "tau"):
            arr = np.asarray(getattr(self, key), dtype=float)
            if arr.shape != (t.size, 3):
                raise DeltarodError(f"measurement {self.name!r}: {key} must have shape ({t.size}, 3), got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                n, i = (int(x) for x in np.argwhere(~np.isfinite(arr))[0])
                raise DeltarodError(f"measurement {self.name!r}: {key}{i + 1} is not finite at sample {n} (t = {t[n]:.6g} s)")
            object.__setattr__(self, key, arr)
        if not np.all(np.isfinite(t)):
            raise DeltarodError(f"measurement {self.name!r}: time is not finite")
        if np.any(np.diff(t) <= 0):
            n = int(np.argmax(np.diff(t) <= 0)) + 1
            raise DeltarodError(f"measurement {self.name!r}: time is not strictly increasing at sample {n}")
        object.__setattr__(self, "t", t)
        if self.lines is not None and np.shape(self.lines) != (t.size,):
            raise DeltarodError(f"measurement {self.name!r}: lines must have shape ({t.size},), got {np.shape(self.lines)}")

    def __len__(self) -> int:
        return self.t.size

    def located(self, exc: DeltarodError) -> DeltarodError:
        """``exc``, met computing on this measurement, as its file names it: the samples it names counted in the whole
        file, led by the file and the line (a Parquet file's row) of its sample, unless it names the file already.
        A measurement not read from a file: ``exc`` as it is."""
        if self.source is None:
            return exc
        i = sample_of(exc)
        e = shifted(exc, self.first)
        if self.source in str(exc):
            return e
        known = self.lines is not None and i is not None and 0 <= i < len(self.lines)
        return placed(e, stream.place(self.source, int(self.lines[i])) if known else self.source)  # type: ignore[index]

    @contextlib.contextmanager
    def naming_errors(self) -> Iterator[None]:
        """The block's errors, met computing on this measurement, named as its file names them (:meth:`located`)."""
        try:
            yield
        except DeltarodError as exc:
            raise self.located(exc) from None

    def trajectory(self, params: Params) -> Trajectory:
        """The platform's motion that these joint angles, rates and accelerations mean (see :func:`platform_motion`)."""
        return platform_motion(params, self.t, self.theta, self.dtheta, self.ddtheta, name=self.name)


def platform_motion(
    params: Params, t: np.ndarray, theta: np.ndarray, dtheta: np.ndarray, ddtheta: np.ndarray, name: str = "measured"
) -> Trajectory:
    """Platform position (forward kinematics, eq. 1), velocity ``v = J_r^-1 dθ`` and acceleration from
    ``d/dt [s_i · (v - dB_i dθ_i)] = 0``: ``s_i · a = (s_i · dB_i) ddθ_i - |v - dB_i dθ_i|² + (s_i · ddB_i) dθ_i²``.

    Raises :class:`~deltarod.core.errors.DeltarodError` when the angles are out of reach or not on the elbow-out
    branch that every model uses."""
    p, v, a = kinematics.platform_motion(params, theta, dtheta, ddtheta, t)
    back = kinematics.inverse_kinematics(params, p, t)
    err = np.abs(back - theta).max(axis=1)
    if np.any(err > 1e-6):
        n = int(np.argmax(err > 1e-6))
        raise DeltarodError(
            f"measurement {name!r}: the joint angles at sample {n} (t = {t[n]:.6g} s) are not an "
            "elbow-out pose of this robot (its inverse kinematics gives back angles "
            f"{err[n]:.3g} rad away): wrong geometry in the parameters, or wrong angle convention"
        )
    return Trajectory(t, p, v, a, name=name)


def virtual_robot(params: Params, rod: bool = True) -> Params:
    """The robot measured: ``params``, or without its rod (m_l1 = m_l2 = c_d = 0)."""
    return params if rod else params.replace(m_l1=0.0, m_l2=0.0, c_d=0.0)


def measure(
    params: Params,
    traj: Trajectory,
    *,
    rod: bool = True,
    noise: float = 0.0,
    seed: int = 0,
    quantization: int | None = None,
    cutoff_hz: float = 20.0,
    name: str | None = None,
) -> Measurement:
    """A virtual measurement: the reference's motor torques along ``traj`` for ``params`` (friction f_v, f_c
    and slide damping c_d as the set says), without the rod if ``rod`` is False.

    ``noise``: standard deviation (N·m) of Gaussian noise added to each torque (seeded by ``seed``).
    ``quantization``: encoder counts per revolution; the angles are then rounded to whole counts, and the rates
    and accelerations are what a zero-phase estimator would give: the quantised angles low-passed (4th-order
    Butterworth at ``cutoff_hz``, forward and backward) and differentiated (second-order central differences).
    The torques are always those of the true motion."""
    if not (isinstance(noise, (int, float)) and math.isfinite(noise) and noise >= 0):
        raise DeltarodError(f"noise must be a finite standard deviation >= 0 N·m, got {shown(noise)}")
    if noise > limits.MAX_TORQUE:
        raise DeltarodError(f"noise {shown(noise)} N·m is more than {limits.MAX_TORQUE:g} N·m: noise that large leaves no signal")
    robot = virtual_robot(params, rod)
    ref = reference.build(robot)
    st = ref.states(traj)
    tau = ref.torques(traj, st)
    jm = st.joints
    theta, dtheta, ddtheta = jm.theta.copy(), jm.dtheta.copy(), jm.ddtheta.copy()
    rng = np.random.default_rng(seed)
    if noise > 0:
        tau = tau + rng.normal(0.0, noise, tau.shape)
    if quantization is not None:
        theta, dtheta, ddtheta = quantize(traj.t, theta, quantization, cutoff_hz)
    info = {
        "params": robot.to_dict(),
        "rod": rod,
        "noise": float(noise),
        "seed": int(seed),
        "quantization": quantization,
        "cutoff_hz": cutoff_hz if quantization is not None else None,
        "trajectory": traj.name,
    }
    return Measurement(traj.t, theta, dtheta, ddtheta, tau, name=name or f"{traj.name}{'' if rod else '-no-rod'}", info=info)


def quantize(t: np.ndarray, theta: np.ndarray, counts: int, cutoff_hz: float = 20.0):
    """Angles rounded to ``counts`` per revolution, and their rates and accelerations from the quantised angles
    (zero-phase 4th-order Butterworth low-pass at ``cutoff_hz``, then central differences)."""
    if isinstance(counts, bool) or not isinstance(counts, (int, np.integer)) or counts < 1:
        raise DeltarodError(f"quantization must be a whole number of encoder counts per revolution >= 1, got {shown(counts)}")
    q = 2.0 * math.pi / counts
    th_q = np.round(theta / q) * q
    try:
        return filters.joint_motion(t, th_q, filters.Butterworth(cutoff_hz, order=4))
    except DeltarodError as exc:
        raise DeltarodError(f"quantization: {exc}") from None


def write_measurement(path: str | Path, m: Measurement) -> None:
    """The measurement CSV (:data:`MEASUREMENT_COLUMNS`, 17 significant digits), atomically."""
    files.write_csv(path, MEASUREMENT_COLUMNS, np.column_stack([m.t, m.theta, m.dtheta, m.ddtheta, m.tau]))


def read_measurement(
    path: str | Path,
    params: Params | None = None,
    window: float = 0.025,
    order: int = 5,
    deg: bool = False,
    torque_constants: tuple[float, float, float] | None = None,
) -> Measurement:
    """Read a measurement CSV: columns found by name (any order, extra columns ignored); errors name the file,
    line and column of a missing column, a value that is not a finite number, or time that does not increase.

    A robot's joint log (docs/measured.md: t, theta1..3, tau1..3 or currents, no accelerations) is accepted too:
    its rates and accelerations come from the zero-phase Savitzky-Golay filter of :mod:`deltarod.analysis.logs`
    (``window`` s, ``order``), and the first and last half-window, where the filter is one-sided, are dropped."""
    if not any(_has_columns(path, (f"ddtheta{i}",)) for i in (1, 2, 3)) and _has_columns(path, ("t",)):
        return _from_log(path, params, window, order, deg, torque_constants)
    c, lines = files.read_csv_lines(path, MEASUREMENT_COLUMNS)
    logs.check_stamps(path, c["t"], lines)
    stack = lambda k: np.column_stack([c[f"{k}{i}"] for i in (1, 2, 3)])  # noqa: E731
    try:
        th, dth, ddth, tau = (stack(k) for k in ("theta", "dtheta", "ddtheta", "tau"))
        m = Measurement(c["t"], th, dth, ddth, tau, Path(path).stem, source=str(path), lines=lines)
    except DeltarodError as exc:
        raise DeltarodError(f"{path}: {exc}") from None
    if params is not None:
        check_reach(params, m)
    return m


def check_reach(params: Params, m: Measurement) -> None:
    """Raise, naming the file, line, sample and time (:func:`deltarod.analysis.logs.check_reach`), at the first sample of
    ``m`` whose angles the robot ``params`` cannot take (counted in the whole file: ``m`` may be a part of it)."""
    try:
        logs.check_reach(params, logs.JointLog(m.t, m.theta, None, None, m.source or m.name, m.lines))
    except DeltarodError as exc:
        raise shifted(exc, m.first) from None


def _has_columns(path: str | Path, names: Sequence[str]) -> bool:
    try:
        with open(path, encoding="utf-8-sig", errors="replace") as fh:  # the reader reports bad bytes
            header = [h.strip().split("[")[0].strip() for h in fh.readline(65536).split(",")]
    except OSError:
        return False
    return all(k in header for k in names)


def _from_log(path, params, window, order, deg, torque_constants) -> Measurement:
    """A measurement from a joint log: filtered rates and accelerations (logs.recover), ends trimmed."""
    log = logs.read_log(path, deg=deg, torque_constants=torque_constants)
    if log.tau is None:
        raise DeltarodError(
            f"{path}: identification needs the motor torques: columns tau1..3 (or current1..3 with torque constants)"
        )
    sg = filters.SavitzkyGolay(window, order)
    rec = logs.recover(params if params is not None else preset("paper"), log, sg)
    assert rec.tau is not None  # recover carries the log's torques, checked above
    dt = filters.sampling(rec.traj.t).step
    k = sg.samples(dt) // 2
    warn_widened(path, sg, dt)
    cut = slice(k, len(rec.traj.t) - k)
    return Measurement(
        rec.traj.t[cut],
        rec.theta[cut],
        rec.dtheta[cut],
        rec.ddtheta[cut],
        rec.tau[cut],
        name=Path(path).stem,
        info={"from_log": True, "window_s": window, "order": order, "trimmed_samples_per_end": k, "resampled": rec.resampled},
        source=str(path),
        lines=None if rec.resampled or log.lines is None else log.lines[cut],  # a resampled log's grid has no file lines
        first=k,
    )


def warn_widened(path: str | Path, sg: filters.SavitzkyGolay, dt: float) -> None:
    """Warn (one line) when the log's filter smooths over more than the window asked for (:func:`filters.widened`)."""
    note = sg.widened(dt)
    if note is not None:
        warnings.warn(f"{path}: {note}", stacklevel=3)


def is_measurement_file(path: str | Path) -> bool:
    """Whether a CSV's header has the measurement's torque columns."""
    try:
        with open(path, encoding="utf-8-sig", errors="replace") as fh:  # the reader reports bad bytes
            header = [h.strip() for h in fh.readline(65536).split(",")]
    except OSError:
        return False
    return all(k in header for k in ("tau1", "tau2", "tau3"))
