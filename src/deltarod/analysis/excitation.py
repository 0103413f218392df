"""Excitation trajectories for identification: a finite Fourier series per Cartesian axis of the platform
(Swevers et al. 1997, the paper's ref. [26]), optimised for the condition number of the identification regressor.

**The series.** With ``w = 2 pi f``, ``f = 1/T`` the base frequency and H harmonics, each axis k of the platform
centre is::

    p_k(t) = p0_k + sum_{l=1..H} [ A_kl sin(l w t) + B_kl (cos(l w t) - 1) ]

so ``p(0) = p(T) = p0`` (the start pose) whatever the coefficients, and it is periodic. *Rest at both ends is
built in*: ``v(0) = w sum_l l A_kl`` and ``a(0) = -w² sum_l l² B_kl``, so the first harmonic's coefficients
are not free but set to ``A_k1 = -sum_{l>=2} l A_kl`` and ``B_k1 = -sum_{l>=2} l² B_kl``; by periodicity the
motion is at rest at t = T as well. The free coefficients are A_kl, B_kl for l = 2..H (6 (H - 1) numbers, in m).
(The jerk is not zero at the ends.)

**The constraints**, checked on every sample of the 1 kHz trajectory:

* reach with a margin: every leg's *margin* ``mu_i = |s_i . t_i| / b >= margin``, where ``s_i = C_i - B_i`` is
  the bar and ``t_i = dB_i/dtheta_i / a`` the unit direction in which the elbow moves. ``mu_i`` is 1 when the
  bar is along the elbow's motion and 0 when the bar lies in the upper arm's line (stretched or folded): that
  is both the boundary of the leg's reach (the inverse kinematics' discriminant is ``(2 a b mu_i)²``) and the
  leg singularity where ``J_r`` is infinite. It is also small when the bar is nearly along the motor axis.
  Off the reach ``mu_i`` is continued with a negative sign (``-sqrt(-disc) / (2 a b)``) so the optimiser sees
  how far out a pose is;
* the rod: ``max(l1, l2) + rod_margin <= |P| <= l1 + l2 - rod_margin`` (the lengths it can take, with a margin);
* joint speed ``|dtheta_i| <= max_speed`` and acceleration ``|ddtheta_i| <= max_acceleration``.

**The criterion** is the condition number of the regressor of :mod:`deltarod.analysis.identification` (all the model's
parameters, Delta and rod: a column subset's condition number never exceeds the whole's, so this also bounds
the two steps' regressors) *with its columns scaled to unit norm*, which makes it independent of the units of
the parameters. It is minimised with Nelder-Mead (bounded coefficients, a bounded number of evaluations,
several seeded restarts), on a coarse time grid, with penalties for the constraints; only points that satisfy
them count. The *starting guess* is a seeded random direction of coefficients (weighted 1/l), scaled to the
largest amplitude that satisfies the constraints, then 0.9 of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize

from ..core import limits as limits_mod
from ..core.errors import DeltarodError, UnreachableError, shown
from ..core.params import Params
from ..core.trajectories import RATE_HZ, Trajectory
from ..models import paper_model
from ..robots.delta_rod import kinematics
from ..robots.delta_rod.workspace import centre_height
from . import identification

DEFAULT_START = (0.0, 0.0, -0.8)  # the paper robot's; other robots start at their placement centre (design)


@dataclass(frozen=True)
class Limits:
    """The excitation's constraints: ``max_speed`` rad/s and ``max_acceleration`` rad/s² of each motor,
    ``margin`` the smallest leg margin mu (see the module), ``rod_margin`` m within the rod's lengths (below its full
    length l1 + l2, above its shortest max(l1, l2))."""

    max_speed: float = 3.0
    max_acceleration: float = 30.0
    margin: float = 0.3
    rod_margin: float = 0.05

    def __post_init__(self) -> None:
        for key in ("max_speed", "max_acceleration"):
            x = getattr(self, key)
            if not (isinstance(x, (int, float)) and math.isfinite(x) and x > 0):
                raise DeltarodError(f"{key} must be a positive number, got {shown(x)}")
        if not (isinstance(self.margin, (int, float)) and 0 <= self.margin < 1):
            raise DeltarodError(f"margin must be in [0, 1), got {shown(self.margin)}")
        if not (isinstance(self.rod_margin, (int, float)) and self.rod_margin >= 0):
            raise DeltarodError(f"rod_margin must be >= 0 m, got {shown(self.rod_margin)}")


@dataclass(frozen=True)
class FourierSeries:
    """The series of the module: ``period`` T s, ``start`` p0 (3,) m, coefficients ``A`` and ``B`` (3, H) m
    (the first column is derived from the others by the rest conditions)."""

    period: float
    start: tuple[float, float, float]
    A: np.ndarray
    B: np.ndarray

    @property
    def harmonics(self) -> int:
        return self.A.shape[1]

    @property
    def base_frequency(self) -> float:
        return 1.0 / self.period

    @staticmethod
    def from_free(x: np.ndarray, period: float, start, harmonics: int) -> FourierSeries:
        """From the 6 (H - 1) free coefficients (A_k2..A_kH, B_k2..B_kH for k = x, y, z)."""
        H = harmonics
        x = np.asarray(x, dtype=float).reshape(3, 2, H - 1)
        l = np.arange(2, H + 1)
        A = np.empty((3, H))
        B = np.empty((3, H))
        A[:, 1:], B[:, 1:] = x[:, 0], x[:, 1]
        A[:, 0] = -(A[:, 1:] * l).sum(axis=1)
        B[:, 0] = -(B[:, 1:] * l**2).sum(axis=1)
        x0, y0, z0 = (float(s) for s in start)
        return FourierSeries(float(period), (x0, y0, z0), A, B)

    @property
    def free(self) -> np.ndarray:
        return np.stack([self.A[:, 1:], self.B[:, 1:]], axis=1).reshape(-1)

    def scaled(self, c: float) -> FourierSeries:
        return FourierSeries(self.period, self.start, self.A * c, self.B * c)

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position (N, 3) m, velocity m/s and acceleration m/s² at times ``t`` (N,) s."""
        t = np.asarray(t, dtype=float)
        w = 2.0 * math.pi / self.period
        lw = w * np.arange(1, self.harmonics + 1)
        arg = t[:, None] * lw[None, :]
        s, c = np.sin(arg), np.cos(arg)
        p = np.asarray(self.start) + s @ self.A.T + (c - 1.0) @ self.B.T
        v = (c * lw) @ self.A.T - (s * lw) @ self.B.T
        a = -(s * lw**2) @ self.A.T - (c * lw**2) @ self.B.T
        return p, v, a

    def trajectory(self, rate_hz: int = RATE_HZ, name: str = "fourier", samples: int | None = None) -> Trajectory:
        """Sampled at ``rate_hz`` from 0 to T inclusive (or at ``samples`` evenly spaced times)."""
        if samples is None:
            n = round(self.period * rate_hz)
            if abs(n - self.period * rate_hz) > 1e-9 * max(1, n):
                raise DeltarodError(f"the period {shown(self.period)} s is not a whole number of samples at {rate_hz} Hz")
            t = np.arange(n + 1) / rate_hz
        else:
            t = np.linspace(0.0, self.period, samples)
        p, v, a = self.evaluate(t)
        v[0] = a[0] = v[-1] = a[-1] = 0.0  # exactly at rest (they are round-off away from it)
        return Trajectory(t, p, v, a, name=name)

    def to_dict(self) -> dict:
        return {
            "period": self.period,
            "base_frequency": self.base_frequency,
            "harmonics": self.harmonics,
            "start": list(self.start),
            "A": self.A.tolist(),
            "B": self.B.tolist(),
        }


# --------------------------------------------------------------------------------------------- constraints
def leg_margins(params: Params, p: np.ndarray) -> np.ndarray:
    """The legs' margins mu (N, 3) at platform positions ``p`` (N, 3): ``|s_i . t_i| / b`` where reachable,
    ``-sqrt(-disc)/(2 a b)`` where not (see the module)."""
    u, _ = kinematics.leg_axes(params)
    a, b = params.a, params.b
    d = np.asarray(p, dtype=float)[:, None, :] + (params.r - params.R) * u
    E = 2.0 * a * np.einsum("nij,ij->ni", d, u)
    F = -2.0 * a * d[..., 2]
    G = a * a + np.einsum("nij,nij->ni", d, d) - b * b
    disc = E * E + F * F - G * G
    return np.sign(disc) * np.sqrt(np.abs(disc)) / (2.0 * a * b)


@dataclass(frozen=True)
class Feasibility:
    """How a trajectory meets the :class:`Limits`: smallest leg margin, largest rod length (m), joint speed
    (rad/s) and acceleration (rad/s²), whether it starts and ends at rest, and the problems found (empty if ok)."""

    margin: float
    rod_length: float
    speed: float
    acceleration: float
    at_rest: bool
    problems: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return not self.problems


def check(params: Params, traj: Trajectory, limits: Limits = Limits()) -> Feasibility:
    """Check every sample of ``traj`` against ``limits`` (reach with margin, rod, speeds, accelerations, rest)."""
    problems = []
    mu = leg_margins(params, traj.p)
    m = float(mu.min())
    if m < limits.margin:
        n, i = np.unravel_index(int(np.argmin(mu)), mu.shape)
        problems.append(f"leg {i + 1} margin {m:.3g} < {limits.margin:g} at t = {traj.t[n]:.6g} s")
    lmax = float(np.linalg.norm(traj.p, axis=1).max())
    if lmax > params.l1 + params.l2 - limits.rod_margin:
        problems.append(
            f"rod length {lmax:.4g} m > l1 + l2 - {limits.rod_margin:g} m = {params.l1 + params.l2 - limits.rod_margin:.4g} m"
        )
    lmin = float(np.linalg.norm(traj.p, axis=1).min())
    shortest = max(params.l1, params.l2) + limits.rod_margin
    if lmin < shortest:
        problems.append(f"rod length {lmin:.4g} m < max(l1, l2) + {limits.rod_margin:g} m = {shortest:.4g} m")
    speed = acc = math.inf
    try:
        jm = kinematics.trajectory_joints(params, traj)
        speed, acc = float(np.abs(jm.dtheta).max()), float(np.abs(jm.ddtheta).max())
    except UnreachableError as exc:
        problems.append(str(exc))
    if speed > limits.max_speed:
        problems.append(f"joint speed {speed:.4g} rad/s > {limits.max_speed:g} rad/s")
    if acc > limits.max_acceleration:
        problems.append(f"joint acceleration {acc:.4g} rad/s² > {limits.max_acceleration:g} rad/s²")
    rest = bool(np.all(traj.v[[0, -1]] == 0) and np.all(traj.a[[0, -1]] == 0))
    if not rest:
        problems.append("does not start and end at rest")
    return Feasibility(m, lmax, speed, acc, rest, tuple(problems))


def _violation(params: Params, traj: Trajectory, limits: Limits, safety: float) -> tuple[float, bool]:
    """Sum of the relative constraint violations on ``traj`` (0 if feasible), and whether the legs reach."""
    mu = float(leg_margins(params, traj.p).min())
    viol = max(0.0, (limits.margin / safety - mu)) / max(limits.margin, 0.05)
    lmax = float(np.linalg.norm(traj.p, axis=1).max())
    viol += max(0.0, lmax - (params.l1 + params.l2 - limits.rod_margin / safety)) / 0.05
    lmin = float(np.linalg.norm(traj.p, axis=1).min())
    viol += max(0.0, max(params.l1, params.l2) + limits.rod_margin / safety - lmin) / 0.05
    if mu <= 0.0:
        return viol + 1.0, False
    try:
        jm = kinematics.joint_motion(params, traj.p, traj.v, traj.a)
    except UnreachableError:
        return viol + 1.0, False
    viol += max(0.0, float(np.abs(jm.dtheta).max()) / (limits.max_speed * safety) - 1.0)
    viol += max(0.0, float(np.abs(jm.ddtheta).max()) / (limits.max_acceleration * safety) - 1.0)
    return viol, True


def regressor_condition(params: Params, traj: Trajectory, fix="all") -> float:
    """Condition number of the column-normalised identification regressor of the model ``fix`` along ``traj``
    (every parameter of the model, Delta and rod)."""
    Y = identification.regressor(params, traj, fix).matrix
    return identification.conditioning(Y)[1]


# --------------------------------------------------------------------------------------------- design
@dataclass(frozen=True)
class Design:
    """An excitation: the ``series`` and its 1 kHz ``trajectory``, the starting guess ``initial``, the condition
    numbers (column-normalised regressor, 1 kHz) of both, the model used, the feasibility report, and how the
    optimisation went (``evaluations``, ``restarts``, ``optimized``)."""

    series: FourierSeries
    trajectory: Trajectory
    initial: FourierSeries
    cond: float
    cond_initial: float
    fix: frozenset
    limits: Limits
    feasibility: Feasibility
    optimized: bool
    evaluations: int = 0
    restarts: int = 0
    seed: int = 0
    history: tuple[float, ...] = field(default=(), repr=False)


def _period(period: float | None, base_frequency: float | None) -> float:
    if base_frequency is not None:
        if not (isinstance(base_frequency, (int, float)) and base_frequency > 0 and math.isfinite(base_frequency)):
            raise DeltarodError(f"base frequency must be positive (Hz), got {shown(base_frequency)}")
        T = 1.0 / base_frequency
        if period is not None and abs(period - T) > 1e-9 * T:
            raise DeltarodError(
                f"period {shown(period)} s and base frequency {shown(base_frequency)} Hz disagree (the period is 1/f)"
            )
        period = T
    if period is None or not (isinstance(period, (int, float)) and period > 0 and math.isfinite(period)):
        raise DeltarodError(f"the period must be a positive number of seconds, got {shown(period)}")
    n = round(period * RATE_HZ)
    if n < 10 or abs(n - period * RATE_HZ) > 1e-6:
        raise DeltarodError(f"the period {shown(period)} s must be a whole number of milliseconds (at least 10 ms)")
    return n / RATE_HZ


def design(
    params: Params,
    harmonics: int = 5,
    period: float | None = 10.0,
    *,
    base_frequency: float | None = None,
    optimize: bool = True,
    seed: int = 0,
    limits: Limits = Limits(),
    fix="all",
    start=None,
    bound: float = 0.3,
    restarts: int = 3,
    max_evaluations: int = 1500,
    samples: int | None = None,
    name: str = "fourier",
    max_samples: int = limits_mod.MAX_SAMPLES,
) -> Design:
    """An excitation trajectory (see the module). ``harmonics`` H >= 2; ``period`` T s (or ``base_frequency``
    1/T Hz), a whole number of ms; ``start`` the pose it starts and ends at, at rest (default: (0, 0, z_c), the
    placement centre of the standard trajectories in this robot's workspace,
    :func:`deltarod.robots.delta_rod.workspace.centre_height`:
    (0, 0, -0.8) for the paper's robot); ``bound`` m the largest
    |coefficient|; ``fix`` the model whose regressor is conditioned (``"all"``: exact, ``""``: the paper's);
    ``samples`` the coarse grid of the optimisation (default max(300, 60 H)).
    With ``optimize=False`` the starting guess is returned. Deterministic for a given ``seed``."""
    if isinstance(harmonics, bool) or not isinstance(harmonics, (int, np.integer)) or harmonics < 2:
        raise DeltarodError(
            f"harmonics must be a whole number >= 2 (the first harmonic is fixed by the rest conditions), got {shown(harmonics)}"
        )
    for key, val in (("restarts", restarts), ("max_evaluations", max_evaluations)):
        if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < (1 if key == "restarts" else 0):
            raise DeltarodError(f"{key} must be a whole number >= {1 if key == 'restarts' else 0}, got {shown(val)}")
    if not (isinstance(bound, (int, float)) and math.isfinite(bound) and 0 < bound <= limits_mod.LENGTH_RANGE[1]):
        raise DeltarodError(
            f"bound must be a positive amplitude in m, at most {limits_mod.LENGTH_RANGE[1]:g} m, got {shown(bound)}"
        )
    T = _period(period, base_frequency)
    limits_mod.check_size(f"a {T:.6g} s excitation at {RATE_HZ} Hz", T * RATE_HZ + 1, max_samples, "trajectory samples", 3000.0)
    limits_mod.check_size(
        f"the optimisation grid of {harmonics} harmonics", max(300, 60 * harmonics), max_samples, "trajectory samples", 3000.0
    )
    fix = paper_model.as_fix(fix)
    if start is None:
        start = (0.0, 0.0, centre_height(params))
    start = tuple(float(x) for x in np.asarray(start, dtype=float).reshape(3))
    H = int(harmonics)
    samples = int(samples or max(300, 60 * H))
    home = check(params, Trajectory(np.zeros(1), np.array([start]), np.zeros((1, 3)), np.zeros((1, 3))), limits)
    bad = [p for p in home.problems if "rest" not in p]
    if bad:
        raise DeltarodError(f"the start pose {start} m does not meet the limits: {'; '.join(bad)}")
    rng = np.random.default_rng(seed)
    nfree = 6 * (H - 1)
    weights = np.tile(np.repeat(1.0 / np.arange(2, H + 1)[None, :], 2, axis=0).reshape(-1), 3)

    def coarse(series: FourierSeries) -> Trajectory:
        return series.trajectory(samples=samples, name=name)

    def feasible_scale(direction: np.ndarray) -> FourierSeries:
        unit = FourierSeries.from_free(direction / np.abs(direction).max(), T, start, H)
        lo, hi = 0.0, bound
        if _violation(params, coarse(unit.scaled(hi)), limits, 0.99)[0] == 0.0:
            lo = hi
        else:
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                if _violation(params, coarse(unit.scaled(mid)), limits, 0.99)[0] == 0.0:
                    lo = mid
                else:
                    hi = mid
        return unit.scaled(0.9 * lo)

    def polish(series: FourierSeries) -> tuple[FourierSeries, Trajectory, Feasibility]:
        """The 1 kHz trajectory, shrunk until every sample meets the limits."""
        for _ in range(200):
            traj = series.trajectory(name=name)
            feas = check(params, traj, limits)
            if feas.ok:
                return series, traj, feas
            series = series.scaled(0.99)
        raise DeltarodError("could not make the excitation meet its limits: " + "; ".join(feas.problems))  # pragma: no cover

    def cond_of(traj: Trajectory) -> float:
        return identification.conditioning(identification.regressor(params, traj, fix).matrix)[1]

    best: dict = {"f": math.inf, "x": None}
    history: list[float] = []
    evaluations = 0

    def objective(x: np.ndarray) -> float:
        nonlocal evaluations
        evaluations += 1
        series = FourierSeries.from_free(x, T, start, H)
        traj = coarse(series)
        viol, reach = _violation(params, traj, limits, 0.99)
        if not reach:
            return 60.0 + 100.0 * viol
        c = cond_of(traj)
        lc = math.log(c) if math.isfinite(c) else 50.0
        if viol == 0.0 and lc < best["f"]:
            best["f"], best["x"] = lc, np.array(x, dtype=float)
            history.append(c)
        return lc + 10.0 * viol + 1e3 * viol * viol

    initial = feasible_scale(rng.standard_normal(nfree) * weights)
    initial, init_traj, _ = polish(initial)
    cond_initial = cond_of(init_traj)
    if not optimize or max_evaluations == 0:
        return Design(
            initial,
            init_traj,
            initial,
            cond_initial,
            cond_initial,
            fix,
            limits,
            check(params, init_traj, limits),
            False,
            0,
            0,
            int(seed),
        )
    objective(initial.free)
    starts = [initial.free] + [feasible_scale(rng.standard_normal(nfree) * weights).free for _ in range(restarts - 1)]
    bounds = [(-bound, bound)] * nfree
    for x0 in starts:
        scipy.optimize.minimize(
            objective,
            np.clip(x0, -bound, bound),
            method="Nelder-Mead",
            bounds=bounds,
            options={"maxfev": int(max_evaluations), "adaptive": True, "xatol": 1e-7, "fatol": 1e-7},
        )
    series, traj, feas = polish(FourierSeries.from_free(best["x"], T, start, H))
    cond = cond_of(traj)
    if cond > cond_initial:  # the coarse grid misjudged: keep the starting guess
        series, traj, feas, cond = initial, init_traj, check(params, init_traj, limits), cond_initial
    return Design(
        series, traj, initial, cond, cond_initial, fix, limits, feas, True, evaluations, len(starts), int(seed), tuple(history)
    )
