"""Parameter identification (the paper's Section 5.2, eqs. 41-45, Table 2) against a virtual robot.

The reference (:mod:`deltarod.models.reference`) plays the real robot: :func:`measure` records its actuator torques
along a trajectory (with the parameter set's friction and slide damping, optional Gaussian torque noise and
encoder quantisation), with or without the telescopic rod. :func:`identify` fits the model's inertial and
friction parameters to such measurements by linear least squares, in the paper's two steps (the Delta without
its rod, eqs. 41-43; then the rod, eqs. 44-45), and :func:`verify` predicts the torques of another trajectory
with the identified values (the paper's Figure 13).

**The parameters.** The model of :mod:`deltarod.models.paper_model` (with any of its switches) is linear in

==========  =========================================================================================
``I_u``     upper-arm inertia about the motor axis of eq. (36), ``I_m + m_a a²/3 + m_b a²`` (kg·m²)
``m_a``     upper-arm mass (kg): with ``I_u`` given, it acts through gravity only (``-a g/2 cos θ``)
``m_b``     mass of one parallelogram bar (kg), with its elbow inertia ``m_b a²`` counted in ``I_u``
``m_p``     platform mass (kg): only when the ``platform-mass`` switch is on (the paper has none)
``f_v``     viscous actuator friction (N·m·s/rad);  ``f_c`` Coulomb actuator friction (N·m)
``m_l1``    upper rod mass, ``m_l2`` lower rod mass (kg), ``c_d`` slide damping (N·s/m)
==========  =========================================================================================

so that ``tau = Y(q, dq, ddq) pi``. The identification is in the paper's basis: **I_u is identified** (as in
Table 2), and ``I_m = I_u - m_a a²/3 - m_b a²`` is derived from it for the parameter file. Column k of Y is the
model's torque with parameter k at 1 and the others at 0, taken from the model's own torque terms (each term is
linear in its bodies' masses), so the regressor is the model, whatever switches are on.

**Identifiability.** Parameters whose columns are linear combinations of others (e.g. ``m_a``, ``m_b`` and
``m_p`` with ``platform-mass`` on but ``exact-bars`` off: point masses at the elbow and at the platform cannot
be told apart) are found by QR with column pivoting of the column-normalised regressor; the independent ones
then identify *base parameters* (e.g. ``m_b + 0.333 m_p``), and the dependent ones keep the base set's values.
Standard deviations are ``sigma sqrt(diag((Y^T Y)^-1))`` with ``sigma² = |r|²/(n - rank)`` from the residual;
step 2's covariance adds the propagated uncertainty of step 1's estimates.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np
import scipy.linalg
import scipy.signal

from ..core import figures, files, limits, params as P
from ..core.errors import DeltarodError, shown
from ..core.figures import LEG_COLORS, plt
from ..core.params import preset, DESCRIPTIONS as _PARAM_DESCRIPTIONS, UNITS as _PARAM_UNITS, Params, arm_inertia
from ..core.trajectories import Trajectory
from ..models import paper_model, reference
from ..robots.delta_rod import kinematics, rod as rodkin
from . import logs

# --------------------------------------------------------------------------------------------- parameters
#: Every parameter the models are linear in, in table order.
PARAMETERS = ("I_u", "m_a", "m_b", "m_p", "f_v", "f_c", "m_l1", "m_l2", "c_d")
#: Step 1 (the Delta without its rod, eqs. 41-43).
DELTA = ("I_u", "m_a", "m_b", "m_p", "f_v", "f_c")
#: Step 2 (the telescopic rod, eqs. 44-45).
ROD = ("m_l1", "m_l2", "c_d")
UNITS = {"I_u": "kg·m²", **{k: _PARAM_UNITS[k] for k in PARAMETERS if k != "I_u"}}
DESCRIPTIONS = {"I_u": "upper-arm inertia about the motor axis, I_m + m_a a²/3 + m_b a² (eq. 36)",
                **{k: _PARAM_DESCRIPTIONS[k] for k in PARAMETERS if k != "I_u"}}
#: Parameters that a valid :class:`~deltarod.core.params.Params` needs strictly positive (the others non-negative).
_POSITIVE = ("m_a", "m_b")

#: The measurement CSV: the specification's joint trajectory columns, then the motor torques.
MEASUREMENT_COLUMNS = files.JOINT_COLUMNS + ("tau1", "tau2", "tau3")
MODELS = {"paper": frozenset(), "exact": frozenset(paper_model.SWITCHES)}


def model_fix(model: str = "paper", fix: Iterable[str] | str | None = None) -> frozenset[str]:
    """The switches of a model: ``paper`` (none, or ``fix``) or ``exact`` (all four; ``fix`` must be empty)."""
    if model not in MODELS:
        raise DeltarodError(f"unknown model {model!r}; expected one of {', '.join(MODELS)}")
    extra = paper_model.parse_fix(fix) if isinstance(fix, str) else frozenset(fix or ())
    if model == "exact":
        if extra and extra != MODELS["exact"]:
            raise DeltarodError("the exact model has all four switches on already: give --fix with --model paper only")
        return MODELS["exact"]
    return frozenset(paper_model._as_fix(extra))


def model_label(fix: frozenset[str]) -> str:
    """``paper``, ``exact`` or ``paper+rod-inertia+...``."""
    fix = frozenset(fix)
    if not fix:
        return "paper"
    if fix == MODELS["exact"]:
        return "exact"
    return "paper+" + "+".join(s for s in paper_model.SWITCHES if s in fix)


def parameter_names(fix: Iterable[str] | str = frozenset(), delta: bool = True, rod: bool = True) -> tuple[str, ...]:
    """The parameters of the model with switches ``fix``: ``m_p`` only with ``platform-mass``."""
    fix = paper_model._as_fix(fix)
    keep = (DELTA if delta else ()) + (ROD if rod else ())
    return tuple(k for k in keep if k != "m_p" or "platform-mass" in fix)


def parameter_values(params: Params) -> dict[str, float]:
    """The identification parameters of a parameter set (``I_u`` by eq. 36)."""
    return {"I_u": params.I_u, **{k: float(getattr(params, k)) for k in PARAMETERS if k != "I_u"}}


# --------------------------------------------------------------------------------------------- regressor
@dataclass(frozen=True)
class Regressor:
    """``columns`` (N, 3 legs, p): the torque of each leg per unit of each parameter of ``names``, along the
    samples ``t`` (N,), for the model with switches ``fix``. ``tau = columns @ pi``."""

    t: np.ndarray
    names: tuple[str, ...]
    columns: np.ndarray
    fix: frozenset

    @property
    def matrix(self) -> np.ndarray:
        """(3N, p): rows sample by sample, legs 1-3 within a sample (as ``tau.reshape(-1)``)."""
        return self.columns.reshape(-1, len(self.names))

    def select(self, names: Sequence[str]) -> "Regressor":
        missing = [n for n in names if n not in self.names]
        if missing:
            raise DeltarodError(f"the {model_label(self.fix)} model has no parameter(s) {', '.join(missing)}")
        idx = [self.names.index(n) for n in names]
        return Regressor(self.t, tuple(names), self.columns[..., idx], self.fix)

    def predict(self, values: Mapping[str, float]) -> np.ndarray:
        """Torques (N, 3) N·m for parameter ``values`` (every name of :attr:`names`)."""
        return self.columns @ np.array([float(values[n]) for n in self.names])


def _unit_sets(base: Params) -> tuple[Params, Params]:
    one = base.replace(I_m=1.0, m_a=1.0, m_b=1.0, m_p=1.0, m_l1=1.0, m_l2=0.0, c_d=1.0, f_v=1.0, f_c=0.0)
    return one, one.replace(m_l1=0.0, m_l2=1.0, c_d=0.0)


def regressor(base: Params, traj: Trajectory, fix: Iterable[str] | str = frozenset(),
              names: Sequence[str] | None = None) -> Regressor:
    """The identification regressor of the model with switches ``fix`` along ``traj`` (geometry and g from
    ``base``; its masses do not matter). ``names`` defaults to :func:`parameter_names`.

    Built from the model's torque terms at unit parameters: ``arms_gravity`` at m_a = 1 is m_a's column (with
    I_u identified, m_a's inertia belongs to I_u); ``arms_inertia`` at I_m = 1, m_a = 1 is ``(1 + a²/3) ddθ``
    (the arm's own inertia in place of a²/3 with the optional arm keys), I_u's column is ``ddθ``; the bars' terms at m_b = 1 less ``a² ddθ`` are m_b's column; the platform's at m_p = 1;
    the friction term at f_v = 1, f_c = 0 is ``dθ`` and f_c's column ``sign(dθ)``; the rod's terms at
    (m_l1, m_l2, c_d) = (1, 0, 1) and (0, 1, 0). Raises :class:`~deltarod.core.errors.UnreachableError` naming the
    first sample out of reach."""
    fix = paper_model._as_fix(fix)
    names = tuple(parameter_names(fix) if names is None else names)
    one, two = _unit_sets(base)
    T1 = paper_model.terms(one, traj, fix)
    a2 = base.a**2
    # arms_inertia at I_m = 1, m_a = 1 is (1 + the arm's own inertia) ddθ: never 0, even for an arm with its mass
    # on the motor axis and no inertia of its own (a_c = I_ac = 0), which left I_u's column 0/0 at I_m = 0
    ddth = T1["arms_inertia"] / (one.I_m + one.arm_inertia)
    cols = {"I_u": ddth, "m_a": T1["arms_gravity"], "m_b": T1["bars_gravity"] + T1["bars_inertia"] - a2 * ddth,
            "m_p": T1["platform_gravity"] + T1["platform_inertia"], "f_v": T1["friction"], "f_c": np.sign(T1["friction"]),
            "m_l1": T1["rod_gravity"] + T1["rod_inertia"], "c_d": T1["rod_damping"]}
    if "m_l2" in names:
        T2 = paper_model.terms(two, traj, fix)
        cols["m_l2"] = T2["rod_gravity"] + T2["rod_inertia"]
    unknown = [n for n in names if n not in PARAMETERS]
    if unknown:
        raise DeltarodError(f"unknown parameter(s) {', '.join(unknown)}; expected some of {', '.join(PARAMETERS)}")
    return Regressor(traj.t, names, np.stack([cols[n] for n in names], axis=-1), fix)


def rod_regressor_xi(base: Params, traj: Trajectory, fix: Iterable[str] | str = frozenset()) -> np.ndarray:
    """Eq. (45)'s K along ``traj`` from the model itself: (N, 3, 3), ``K[n] @ (m_l1, m_l2, c_d) = xi[n]`` with
    xi = (xi_l, xi_theta, xi_phi) the rod's generalized forces in system 2 (eq. 32, with the rod switches of ``fix``)."""
    fix = paper_model._as_fix(fix)
    one, two = _unit_sets(base)
    s1 = paper_model.rod_state(one, traj, fix)
    s2 = paper_model.rod_state(two, traj, fix)
    return np.stack([s1.xi_gravity + s1.xi_inertia, s2.xi_gravity + s2.xi_inertia, s1.xi_damping], axis=-1)


def eq45_K(base: Params, traj: Trajectory, printed: bool = False) -> np.ndarray:
    """Eq. (45)'s K (N, 3, 3) written out for the paper's rod (no switches), in system 2, as derived here from
    eq. (32) — or, with ``printed``, as the paper prints it (for the errata: K_22's ``2(l-l2) θ̈`` for
    ``2(l-l2) l̇ θ̇``, K_31 and K_32's ``tan θ`` and ``cos² θ`` for ``tan φ`` and ``cos² φ``, K_32 without g).

    Rows are xi_l, xi_theta, xi_phi; columns m_l1, m_l2, c_d. The gravity terms keep the printed form
    ``g sin(arctan √T) tan θ / ((1 + T) cos²θ √T)``, T = tan²θ + tan²φ; on the rod's axis (T = 0), where it is
    0/0, ``sin(arctan √T)/√T`` takes its limit 1."""
    phi, dphi, ddphi = rodkin.rates_2(traj.p, traj.v, traj.a)
    l, th, ph = phi.T
    dl, dth, dph = dphi.T
    ddl, ddth, ddph = ddphi.T
    g, l1, l2 = base.g, base.l1, base.l2
    t1, t2 = np.tan(th), np.tan(ph)
    T = t1 * t1 + t2 * t2
    rt = np.sqrt(T)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(T > 0, np.sin(np.arctan(rt)) / rt, 1.0)  # sin(arctan √T) / √T
    grav_t = g * ratio * t1 / ((1 + T) * np.cos(th) ** 2)
    grav_p = g * ratio * t2 / ((1 + T) * np.cos(ph) ** 2)
    grav_t_as_row_2 = grav_t  # K_31, K_32 as printed copy row 2's tan θ and cos² θ
    zero = np.zeros_like(l)
    I2 = l2**2 / 3 + (l - l2) ** 2
    K = np.empty((len(l), 3, 3))
    K[:, 0] = np.column_stack([zero, ddl - (dth**2 + dph**2) * (l - l2) - g * np.cos(np.arctan(rt)), dl])
    if printed:
        K[:, 1] = np.column_stack([l1**2 / 3 * ddth + 0.5 * l1 * grav_t,
                                   I2 * ddth + 2 * (l - l2) * ddth + (l - l2 / 2) * grav_t, zero])
        K[:, 2] = np.column_stack([l1**2 / 3 * ddph + 0.5 * l1 * grav_t_as_row_2,
                                   I2 * ddph + 2 * (l - l2) * dl * dph + (l - l2 / 2) * grav_t_as_row_2 / g, zero])
    else:
        K[:, 1] = np.column_stack([l1**2 / 3 * ddth + 0.5 * l1 * grav_t,
                                   I2 * ddth + 2 * (l - l2) * dl * dth + (l - l2 / 2) * grav_t, zero])
        K[:, 2] = np.column_stack([l1**2 / 3 * ddph + 0.5 * l1 * grav_p,
                                   I2 * ddph + 2 * (l - l2) * dl * dph + (l - l2 / 2) * grav_p, zero])
    return K


def xi_map(params: Params, traj: Trajectory) -> np.ndarray:
    """W (N, 3, 3) with ``xi = W (tau - tau_a)``: eq. (44) with the repaired eq. (34), ``W = J_t2^T J_r^T``."""
    jm = kinematics.trajectory_joints(params, traj)
    Jt2 = rodkin.jacobian_t2(rodkin.inverse_2(traj.p))
    return np.einsum("nki,nkj->nij", Jt2, np.transpose(jm.J, (0, 2, 1)))


# --------------------------------------------------------------------------------------------- least squares
@dataclass(frozen=True)
class BaseParameter:
    """An identifiable combination ``name + sum(coefficients[k] * k)``, its estimate and standard deviation."""

    name: str
    coefficients: dict[str, float]
    value: float
    std: float

    @property
    def expression(self) -> str:
        out = self.name
        for k, c in self.coefficients.items():
            out += f" {'+' if c >= 0 else '-'} {abs(c):.4g} {k}"
        return out


@dataclass(frozen=True)
class Fit:
    """A least-squares fit ``y ≈ Y pi`` with its identifiability.

    ``estimate`` (p,): identified parameters, and the dependent ones (not identifiable alone) at their prior
    value; ``cov`` (p, p): covariance of ``estimate`` (zero rows for the dependent ones); ``base``: one
    :class:`BaseParameter` per independent column; ``rank``; ``cond`` the condition number of Y and
    ``cond_normalized`` of Y with unit columns (``inf`` when rank deficient), ``cond_base`` of its independent
    columns; ``sigma`` the residual standard deviation (N·m), ``dof`` = rows - rank."""

    names: tuple[str, ...]
    estimate: np.ndarray
    cov: np.ndarray
    identifiable: tuple[bool, ...]
    base: tuple[BaseParameter, ...]
    rank: int
    cond: float
    cond_normalized: float
    cond_base: float
    sigma: float
    residual_rms: float
    rows: int
    singular_values: np.ndarray

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.maximum(np.diag(self.cov), 0.0))

    def value(self, name: str) -> float:
        return float(self.estimate[self.names.index(name)])


def _safe_cond(s: np.ndarray) -> float:
    return float(s[0] / s[-1]) if s.size and s[-1] > 0 else math.inf


def conditioning(Y: np.ndarray) -> tuple[float, float]:
    """(cond of Y, cond of Y with unit-norm columns); ``inf`` when rank deficient."""
    norms = np.linalg.norm(Y, axis=0)
    s = np.linalg.svd(Y, compute_uv=False)
    sn = np.linalg.svd(Y / np.where(norms > 0, norms, 1.0), compute_uv=False)
    rtol = max(Y.shape) * np.finfo(float).eps
    c = _safe_cond(s) if s.size and s[-1] > rtol * s[0] else math.inf
    cn = _safe_cond(sn) if sn.size and sn[-1] > rtol * sn[0] else math.inf
    return c, cn


def least_squares(Y: np.ndarray, y: np.ndarray, names: Sequence[str], prior: Mapping[str, float] | None = None,
                  rtol: float = 1e-9) -> Fit:
    """Fit ``y (n,) ≈ Y (n, p) pi``, finding the base parameters by QR with column pivoting of the
    column-normalised Y (a column is dependent when its pivot is below ``rtol`` times the first).

    A column whose norm is below ``rtol`` times the largest one's (in the parameters' SI units) is round-off, not
    excitation -- the upper rod's mass on a motion along the rod's axis, where the rod does not turn -- and is not
    identified: normalised to unit norm it would look independent and be given a made-up value."""
    names = tuple(names)
    Y = np.asarray(Y, dtype=float)
    y = np.asarray(y, dtype=float).reshape(-1)
    n, p = Y.shape
    if not (np.all(np.isfinite(Y)) and np.all(np.isfinite(y))):
        raise DeltarodError("identification: the regressor or the measured torques are not finite")
    norms = np.linalg.norm(Y, axis=0)
    excited = norms > rtol * norms.max(initial=0.0)
    scale = np.where(excited, norms, 1.0)
    Yn = np.where(excited, Y / scale, 0.0)
    _, R, piv = scipy.linalg.qr(Yn, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    if d.size == 0 or d[0] == 0:
        raise DeltarodError("identification: the regressor is zero — the trajectory excites none of "
                            f"{', '.join(names)}")
    rank = int(np.sum(d > rtol * d[0]))
    if n <= rank:
        raise DeltarodError(f"identification: {n} torque samples cannot identify {rank} parameters (need more than {rank})")
    ind = sorted(int(i) for i in piv[:rank])
    dep = [i for i in range(p) if i not in ind]
    prior = dict(prior or {})
    missing = [names[i] for i in dep if names[i] not in prior]
    if missing:
        raise DeltarodError(f"identification: {', '.join(missing)} cannot be identified alone and have no prior value")
    Yi = Yn[:, ind]
    xn, *_ = np.linalg.lstsq(Yi, y, rcond=None)
    theta = xn / scale[ind]
    r = y - Yi @ xn
    dof = n - rank
    sigma2 = float(r @ r) / dof
    G = np.linalg.inv(Yi.T @ Yi)
    cov_b = sigma2 * G / np.outer(scale[ind], scale[ind])
    beta = np.zeros((rank, len(dep)))
    if dep:
        bn, *_ = np.linalg.lstsq(Yi, Yn[:, dep], rcond=None)
        beta = bn * scale[dep][None, :] / scale[ind][:, None]
        beta[np.abs(bn) < 1e-9] = 0.0
    pri = np.array([prior[names[i]] for i in dep]) if dep else np.zeros(0)
    est = np.zeros(p)
    est[ind] = theta - beta @ pri
    est[dep] = pri
    cov = np.zeros((p, p))
    cov[np.ix_(ind, ind)] = cov_b
    bases = tuple(BaseParameter(names[i], {names[dep[k]]: float(beta[j, k]) for k in range(len(dep)) if beta[j, k] != 0},
                                float(theta[j]), float(math.sqrt(max(cov_b[j, j], 0.0)))) for j, i in enumerate(ind))
    c, cn = conditioning(Y)
    s = np.linalg.svd(Yn, compute_uv=False)
    sb = np.linalg.svd(Yi, compute_uv=False)
    return Fit(names, est, cov, tuple(i in ind for i in range(p)), bases, rank, c, cn, _safe_cond(sb),
               math.sqrt(sigma2), float(np.sqrt(np.mean(r * r))), n, s)


def _with_extra_cov(fit: Fit, cov_b_extra: np.ndarray) -> Fit:
    """The fit with ``cov_b_extra`` (rank, rank) added to its base parameters' covariance."""
    ind = [i for i, ok in enumerate(fit.identifiable) if ok]
    cov = fit.cov.copy()
    cov[np.ix_(ind, ind)] += cov_b_extra
    bases = tuple(BaseParameter(b.name, b.coefficients, b.value, float(math.sqrt(max(cov[i, i], 0.0))))
                  for b, i in zip(fit.base, ind))
    return Fit(fit.names, fit.estimate, cov, fit.identifiable, bases, fit.rank, fit.cond, fit.cond_normalized,
               fit.cond_base, fit.sigma, fit.residual_rms, fit.rows, fit.singular_values)


# --------------------------------------------------------------------------------------------- measurements
@dataclass(frozen=True)
class Measurement:
    """What the robot records along a motion: ``t`` (N,) s, motor angles ``theta`` (N, 3) rad, rates
    ``dtheta`` rad/s, accelerations ``ddtheta`` rad/s² and torques ``tau`` (N, 3) N·m (specification signs).

    ``info`` says how a virtual measurement was made (not stored in the CSV)."""

    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    ddtheta: np.ndarray
    tau: np.ndarray
    name: str = "measurement"
    info: dict = field(default_factory=dict, compare=False)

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

    def __len__(self) -> int:
        return self.t.size

    def trajectory(self, params: Params) -> Trajectory:
        """The platform's motion that these joint angles, rates and accelerations mean (see :func:`platform_motion`)."""
        return platform_motion(params, self.t, self.theta, self.dtheta, self.ddtheta, name=self.name)


def platform_motion(params: Params, t: np.ndarray, theta: np.ndarray, dtheta: np.ndarray, ddtheta: np.ndarray,
                    name: str = "measured") -> Trajectory:
    """Platform position (forward kinematics, eq. 1), velocity ``v = J_r^-1 dθ`` and acceleration from
    ``d/dt [s_i · (v - dB_i dθ_i)] = 0``: ``s_i · a = (s_i · dB_i) ddθ_i - |v - dB_i dθ_i|² + (s_i · ddB_i) dθ_i²``.

    Raises :class:`~deltarod.core.errors.DeltarodError` when the angles are out of reach or not on the elbow-out
    branch that every model uses."""
    p, v, a = kinematics.platform_motion(params, theta, dtheta, ddtheta, t)
    back = kinematics.inverse_kinematics(params, p, t)
    err = np.abs(back - theta).max(axis=1)
    if np.any(err > 1e-6):
        n = int(np.argmax(err > 1e-6))
        raise DeltarodError(f"measurement {name!r}: the joint angles at sample {n} (t = {t[n]:.6g} s) are not an "
                            "elbow-out pose of this robot (its inverse kinematics gives back angles "
                            f"{err[n]:.3g} rad away): wrong geometry in the parameters, or wrong angle convention")
    return Trajectory(t, p, v, a, name=name)


def virtual_robot(params: Params, rod: bool = True) -> Params:
    """The robot measured: ``params``, or without its rod (m_l1 = m_l2 = c_d = 0)."""
    return params if rod else params.replace(m_l1=0.0, m_l2=0.0, c_d=0.0)


def measure(params: Params, traj: Trajectory, *, rod: bool = True, noise: float = 0.0, seed: int = 0,
            quantization: int | None = None, cutoff_hz: float = 20.0, name: str | None = None) -> Measurement:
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
    info = {"params": robot.to_dict(), "rod": rod, "noise": float(noise), "seed": int(seed),
            "quantization": quantization, "cutoff_hz": cutoff_hz if quantization is not None else None,
            "trajectory": traj.name}
    return Measurement(traj.t, theta, dtheta, ddtheta, tau, name=name or f"{traj.name}{'' if rod else '-no-rod'}", info=info)


def quantize(t: np.ndarray, theta: np.ndarray, counts: int, cutoff_hz: float = 20.0):
    """Angles rounded to ``counts`` per revolution, and their rates and accelerations from the quantised angles
    (zero-phase 4th-order Butterworth low-pass at ``cutoff_hz``, then central differences)."""
    if isinstance(counts, bool) or not isinstance(counts, (int, np.integer)) or counts < 1:
        raise DeltarodError(f"quantization must be a whole number of encoder counts per revolution >= 1, got {shown(counts)}")
    dt = np.diff(t)
    if not np.allclose(dt, dt[0], rtol=1e-6, atol=1e-12):
        raise DeltarodError("quantization needs uniformly sampled time (the rates are estimated by filtering)")
    fs = 1.0 / dt[0]
    if not (isinstance(cutoff_hz, (int, float)) and 0 < cutoff_hz < fs / 2):
        raise DeltarodError(f"cutoff must be between 0 and the Nyquist frequency {fs / 2:g} Hz, got {shown(cutoff_hz)}")
    q = 2.0 * math.pi / counts
    th_q = np.round(theta / q) * q
    b, a = scipy.signal.butter(4, cutoff_hz / (fs / 2))
    if len(t) <= 3 * max(len(a), len(b)):
        raise DeltarodError(f"quantization with rate estimation needs more than {3 * max(len(a), len(b))} samples")
    th_f = scipy.signal.filtfilt(b, a, th_q, axis=0)
    dth = np.gradient(th_f, t, axis=0, edge_order=2)
    ddth = np.gradient(dth, t, axis=0, edge_order=2)
    return th_q, dth, ddth


def write_measurement(path: str | Path, m: Measurement) -> None:
    """The measurement CSV (:data:`MEASUREMENT_COLUMNS`, 17 significant digits), atomically."""
    files.write_csv(path, MEASUREMENT_COLUMNS, np.column_stack([m.t, m.theta, m.dtheta, m.ddtheta, m.tau]))


def read_measurement(path: str | Path, params: Params | None = None, window: float = 0.025, order: int = 5,
                     deg: bool = False, torque_constants: tuple[float, float, float] | None = None) -> Measurement:
    """Read a measurement CSV: columns found by name (any order, extra columns ignored); errors name the file,
    line and column of a missing column, a value that is not a finite number, or time that does not increase.

    A robot's joint log (docs/measured.md: t, theta1..3, tau1..3 or currents, no accelerations) is accepted too:
    its rates and accelerations come from the zero-phase Savitzky-Golay filter of :mod:`deltarod.analysis.logs`
    (``window`` s, ``order``), and the first and last half-window, where the filter is one-sided, are dropped."""
    if not any(_has_columns(path, (f"ddtheta{i}",)) for i in (1, 2, 3)) and _has_columns(path, ("t",)):
        return _from_log(path, params, window, order, deg, torque_constants)
    c = files.read_csv(path, MEASUREMENT_COLUMNS)
    stack = lambda k: np.column_stack([c[f"{k}{i}"] for i in (1, 2, 3)])  # noqa: E731
    try:
        return Measurement(c["t"], stack("theta"), stack("dtheta"), stack("ddtheta"), stack("tau"), name=Path(path).stem)
    except DeltarodError as exc:
        raise DeltarodError(f"{path}: {exc}") from None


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
        raise DeltarodError(f"{path}: identification needs the motor torques: columns tau1..3 (or current1..3 with torque constants)")
    rec = logs.recover(params if params is not None else preset("paper"), log, window, order)
    k = logs.window_samples(float(np.median(np.diff(rec.traj.t))), window, order) // 2
    cut = slice(k, len(rec.traj.t) - k)
    return Measurement(rec.traj.t[cut], rec.theta[cut], rec.dtheta[cut], rec.ddtheta[cut], rec.tau[cut], name=Path(path).stem,
                       info={"from_log": True, "window_s": window, "order": order, "trimmed_samples_per_end": k,
                             "resampled": rec.resampled})


def is_measurement_file(path: str | Path) -> bool:
    """Whether a CSV's header has the measurement's torque columns."""
    try:
        with open(path, encoding="utf-8-sig", errors="replace") as fh:  # the reader reports bad bytes
            header = [h.strip() for h in fh.readline(65536).split(",")]
    except OSError:
        return False
    return all(k in header for k in ("tau1", "tau2", "tau3"))


# --------------------------------------------------------------------------------------------- identification
@dataclass(frozen=True)
class Step:
    """One least-squares step: its ``label``, the measurement it used, what it identified and its fit."""

    label: str
    measurement: str
    names: tuple[str, ...]
    fit: Fit
    space: str = "torque"
    samples: int = 0


@dataclass(frozen=True)
class Identification:
    """The result of :func:`identify`.

    ``values``: every parameter of the model (identified, else the base set's); ``std``: the standard deviation
    of each identified one (NaN for those not identified alone); ``steps``; ``base``: the base parameter set;
    ``fix``: the model's switches; ``regressors`` and ``measured``: the data of each step (for figures)."""

    fix: frozenset
    base: Params
    names: tuple[str, ...]
    values: dict[str, float]
    std: dict[str, float]
    steps: tuple[Step, ...]
    identified: tuple[str, ...]
    data: tuple[tuple[Regressor, np.ndarray], ...] = field(default=(), compare=False, repr=False)

    @property
    def model(self) -> str:
        return model_label(self.fix)

    def predict(self, traj: Trajectory) -> np.ndarray:
        """The identified model's torques (N, 3) N·m along ``traj``."""
        return regressor(self.base, traj, self.fix, self.names).predict(self.values)

    def params(self, clamp: bool = False) -> tuple[Params, list[str]]:
        """The identified parameter set (see :func:`to_params`) and notes on values set to zero."""
        return to_params(self, clamp=clamp)


def identify(measured: Measurement, base: Params, fix: Iterable[str] | str = frozenset(), *,
             without_rod: Measurement | None = None, rod: bool = True, rod_space: str = "torque") -> Identification:
    """Identify the model's parameters from measurements.

    * ``without_rod`` given: the paper's two steps. Step 1 (eqs. 41-43): the Delta's parameters (I_u, m_a, m_b,
      m_p with ``platform-mass``, f_v, f_c) from ``without_rod``. Step 2 (eqs. 44-45): the rod's (m_l1, m_l2,
      c_d) from ``measured`` (with the rod), less step 1's Delta torques; in torque space (``rod_space="torque"``,
      the least squares of the torque residual) or in the paper's xi-space (``"xi"``: ``xi = J_t2^T J_r^T (tau
      - tau_a)`` against K of eq. 45; the two agree on exact data, but only torque space has i.i.d. noise).
    * no ``without_rod`` and ``rod``: every parameter at once from ``measured``.
    * ``rod=False``: ``measured`` is without the rod; step 1 only, the rod keeps the base set's values.

    ``base`` gives the geometry, g, the prior of parameters that cannot be identified alone, and the values of
    those not identified. Raises :class:`~deltarod.core.errors.DeltarodError` on bad input (out of reach,
    too few samples, unknown space)."""
    fix = paper_model._as_fix(fix)
    if rod_space not in ("torque", "xi"):
        raise DeltarodError(f"rod_space must be 'torque' or 'xi', got {rod_space!r}")
    all_names = parameter_names(fix)
    delta_names = parameter_names(fix, rod=False)
    rod_names = parameter_names(fix, delta=False)
    prior = parameter_values(base)
    values = {k: prior[k] for k in all_names}
    std = {k: math.nan for k in all_names}
    steps: list[Step] = []
    data = []

    def put(fit: Fit) -> None:
        for k, v, s, ok in zip(fit.names, fit.estimate, fit.std, fit.identifiable):
            values[k] = float(v)
            std[k] = float(s) if ok else math.nan

    if without_rod is None:
        if rod_space != "torque":
            raise DeltarodError("the xi-space of eq. (44) needs the two-step identification (a measurement without the rod)")
        names = all_names if rod else delta_names
        traj = measured.trajectory(base)
        Y = regressor(base, traj, fix, names)
        fit = least_squares(Y.matrix, measured.tau.reshape(-1), names, prior)
        put(fit)
        label = "all parameters at once (with the rod)" if rod else "step 1: the Delta without its rod (eqs. 41-43)"
        steps.append(Step(label, measured.name, names, fit, samples=len(measured)))
        data.append((Y, measured.tau))
    else:
        if not rod:
            raise DeltarodError("rod=False means the measurement has no rod: there is no second step")
        tr1 = without_rod.trajectory(base)
        Y1 = regressor(base, tr1, fix, delta_names)
        fit1 = least_squares(Y1.matrix, without_rod.tau.reshape(-1), delta_names, prior)
        put(fit1)
        steps.append(Step("step 1: the Delta without its rod (eqs. 41-43)", without_rod.name, delta_names, fit1,
                          samples=len(without_rod)))
        data.append((Y1, without_rod.tau))
        tr2 = measured.trajectory(base)
        Yall = regressor(base, tr2, fix, all_names)
        Yd, Yr = Yall.select(delta_names), Yall.select(rod_names)
        tau_a = Yd.columns @ fit1.estimate  # step 1's Delta along the measured motion
        resid = measured.tau - tau_a
        if rod_space == "torque":
            A, b, Yd_proj = Yr.matrix, resid.reshape(-1), Yd.matrix
        else:
            W = xi_map(base, tr2)
            A = rod_regressor_xi(base, tr2, fix).reshape(-1, len(rod_names))
            b = np.einsum("nij,nj->ni", W, resid).reshape(-1)
            Yd_proj = np.einsum("nij,njk->nik", W, Yd.columns).reshape(-1, len(delta_names))
        fit2 = least_squares(A, b, rod_names, prior)
        # step 1's uncertainty, propagated: d(theta_2) = -pinv(A_ind) Yd d(pi_1)
        ind = [i for i, ok in enumerate(fit2.identifiable) if ok]
        M, *_ = np.linalg.lstsq(A[:, ind], Yd_proj, rcond=None)
        fit2 = _with_extra_cov(fit2, M @ fit1.cov @ M.T)
        put(fit2)
        steps.append(Step("step 2: the telescopic rod (eqs. 44-45)", measured.name, rod_names, fit2, space=rod_space,
                          samples=len(measured)))
        data.append((Yall, measured.tau))
    identified = tuple(k for s in steps for k, ok in zip(s.fit.names, s.fit.identifiable) if ok)
    return Identification(fix, base, all_names, values, std, tuple(steps), identified, tuple(data))


def _rotor_inertia(base: Params, I_u: float, m_a: float, m_b: float) -> float:
    """``I_m = I_u - (I_ac + m_a a_c²) - m_b a²`` (eq. 36) with the base set's arm (``m_a a²/3`` when uniform)."""
    return I_u - arm_inertia(m_a, base.a, base.a_c, base.I_ac) - m_b * base.a**2


def _arm_per_mass(base: Params) -> float:
    """d(arm inertia)/d m_a, m²: a²/3 for the uniform arm; a²/12 + a_c² with a_c alone; a_c² with I_ac given
    (then I_ac is the base set's, not scaled by the identified m_a)."""
    if base.a_c is None and base.I_ac is None:
        return base.a**2 / 3
    return (base.a**2 / 12 if base.I_ac is None else 0.0) + base.arm_com**2


def to_params(ident: Identification, clamp_sigmas: float = 3.0, clamp: bool = False) -> tuple[Params, list[str]]:
    """The base set with the identified values (``I_m = I_u - m_a a²/3 - m_b a²``, eq. 36).

    A value that must not be negative (I_m, m_p, the rod's masses, damping and friction) but is, by less than
    ``clamp_sigmas`` standard deviations (or round-off), is set to 0 and noted. A significantly negative one
    raises :class:`~deltarod.core.errors.DeltarodError`, unless ``clamp``: then it is set to 0 too (as the specification's
    ``paper-identified`` does with Table 2's I_m), noted, and the file no longer reproduces the identified
    torques exactly. A mass m_a or m_b that is not positive always raises."""
    v = dict(ident.values)
    s = dict(ident.std)
    base = ident.base
    a2 = base.a**2
    I_m = _rotor_inertia(base, v["I_u"], v["m_a"], v["m_b"])
    s["I_m"] = _combined_std(ident, {"I_u": 1.0, "m_a": -_arm_per_mass(base), "m_b": -a2})
    v["I_m"] = I_m
    notes: list[str] = []
    changes: dict[str, float] = {}
    for k in ("I_m", "m_a", "m_b", "m_p", "f_v", "f_c", "m_l1", "m_l2", "c_d"):
        if k not in v:
            continue
        x = v[k]
        unit = _PARAM_UNITS[k]
        if k in _POSITIVE:
            if not x > 0:
                raise DeltarodError(f"the identified {k} = {x:.6g} {unit} is not positive: not a valid "
                                    "parameter set (is the model right for these data, and the trajectory exciting?)")
        elif x < 0:
            sd = s.get(k, math.nan)
            tol = max(clamp_sigmas * sd if math.isfinite(sd) else 0.0, 1e-9 * max(1.0, abs(v.get("I_u", 1.0))))
            what = (f"I_u = {v['I_u']:.6g} kg·m² is smaller than the identified masses' own m_a a²/3 + m_b a² = "
                    f"{v['I_u'] - I_m:.6g} kg·m², so I_m = {x:.4g} ± {sd:.2g} kg·m²" if k == "I_m"
                    else f"{k} = {x:.4g} ± {sd:.2g} {unit}")
            if -x <= tol:
                notes.append(f"{what} is not significantly negative: set to 0")
            elif clamp:
                notes.append(f"{what} is significantly negative: set to 0 (clamped; the file's torques differ from "
                             "the identified model's)")
            else:
                raise DeltarodError(f"the identified {what} is significantly negative: not a valid parameter set "
                                    "(the model's parameters are inconsistent with these data; clamping writes 0)")
            x = 0.0
        changes[k] = x
    kept = [k for k in PARAMETERS if k != "I_u" and k not in changes and not (k == "I_m")]
    if "m_p" in kept:
        notes.append(f"m_p is not in the {ident.model} model: kept at the base set's {base.m_p:g} kg (the identified "
                     "bar masses stand in for the platform's)")
    try:
        return base.replace(**changes, assumed=tuple(k for k in base.assumed if k not in changes)), notes
    except DeltarodError as exc:
        raise DeltarodError(f"the identified parameters are not a valid parameter set: {exc}") from None


def _combined_std(ident: Identification, coef: Mapping[str, float]) -> float:
    """Standard deviation of ``sum(coef[k] * pi_k)``, from the step that identified those parameters
    (cross-step covariances are not kept: the steps use different data)."""
    var = 0.0
    for step in ident.steps:
        names = step.fit.names
        c = np.array([coef.get(k, 0.0) for k in names])
        var += float(c @ step.fit.cov @ c)
    return math.sqrt(max(var, 0.0))


# --------------------------------------------------------------------------------------------- verification
@dataclass(frozen=True)
class Verification:
    """The identified model's prediction against a measurement (the paper's Figure 13): ``t`` (N,),
    ``measured`` and ``predicted`` (N, 3) N·m, ``rms`` and ``max`` error per leg, ``peak`` |measured| per leg."""

    name: str
    t: np.ndarray
    measured: np.ndarray
    predicted: np.ndarray

    @property
    def error(self) -> np.ndarray:
        return self.predicted - self.measured

    @property
    def rms(self) -> np.ndarray:
        return np.sqrt(np.mean(self.error**2, axis=0))

    @property
    def max(self) -> np.ndarray:
        return np.abs(self.error).max(axis=0)

    @property
    def peak(self) -> np.ndarray:
        return np.abs(self.measured).max(axis=0)


def verify(ident: Identification, measurement: Measurement) -> Verification:
    """Predict the torques of ``measurement``'s motion with the identified model and compare."""
    traj = measurement.trajectory(ident.base)
    return Verification(measurement.name, measurement.t, measurement.tau, ident.predict(traj))


# --------------------------------------------------------------------------------------------- tables
def estimate_table(ident: Identification, truth: Params | None = None) -> list[dict]:
    """One row per parameter of the model: estimate, std, and with ``truth`` the true value, the bias
    (estimate - truth), bias / std and the relative bias. Also ``I_m`` derived (eq. 36)."""
    tv = parameter_values(truth) if truth is not None else {}
    rows = []
    a2 = ident.base.a**2
    vals = dict(ident.values)
    stds = dict(ident.std)
    vals["I_m"] = _rotor_inertia(ident.base, vals["I_u"], vals["m_a"], vals["m_b"])
    stds["I_m"] = _combined_std(ident, {"I_u": 1.0, "m_a": -_arm_per_mass(ident.base), "m_b": -a2}) if all(
        k in ident.identified for k in ("I_u", "m_a", "m_b")) else math.nan
    if truth is not None:
        tv["I_m"] = truth.I_m
    for k in list(ident.names) + ["I_m"]:
        row = {"name": k, "unit": UNITS.get(k, _PARAM_UNITS.get(k, "")), "estimate": vals[k], "std": stds[k],
               "identified": k in ident.identified or (k == "I_m" and math.isfinite(stds["I_m"])),
               "derived": k == "I_m"}
        if truth is not None:
            t = tv[k]
            bias = vals[k] - t
            sd = stds[k]
            row.update(truth=t, bias=bias, bias_sigmas=(bias / sd) if sd > 0 else (math.inf if bias else 0.0),
                       relative=(bias / t) if t != 0 else math.nan,
                       # beyond 3 std, and beyond round-off (1e-9 of the value, or of I_u for a zero truth)
                       significant=bool(math.isfinite(sd) and abs(bias) > 3 * sd
                                        and abs(bias) > 1e-9 * max(abs(t), abs(tv.get("I_u", 0.0)), 1e-6)))
        rows.append(row)
    return rows


def base_table(ident: Identification) -> list[dict]:
    """Every base parameter of every step: expression, value, std."""
    out = []
    for step in ident.steps:
        for b in step.fit.base:
            out.append({"step": step.label, "expression": b.expression, "value": b.value, "std": b.std,
                        "combination": bool(b.coefficients)})
    return out


# --------------------------------------------------------------------------------------------- report
def _fmt(x: float, digits: int = 4) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    if isinstance(x, float) and math.isinf(x):
        return "∞"
    if x == 0 or 1e-3 <= abs(x) < 1e5:
        return f"{x:.{digits}g}"
    return f"{x:.{max(digits - 1, 1)}e}"


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(out)


def _figure_verification(v: Verification, title: str):
    fig, axs = plt.subplots(2, 3, figsize=(13, 5.5), sharex=True, constrained_layout=True,
                            gridspec_kw={"height_ratios": [2, 1]})
    for i in range(3):
        ax = axs[0, i]
        ax.plot(v.t, v.predicted[:, i], color=LEG_COLORS[i], label=f"1: predicted τ{i + 1}")
        ax.plot(v.t, v.measured[:, i], "--", color="k", lw=1, label=f"2: measured τ{i + 1}")
        ax.set_title(f"({'abc'[i]}) joint {i + 1}: RMS error {v.rms[i]:.3g} N·m")
        ax.set_ylabel("τ (N·m)")
        ax.legend(fontsize=8)
        axs[1, i].plot(v.t, v.error[:, i], color=LEG_COLORS[i])
        axs[1, i].set_ylabel("predicted − measured (N·m)")
        axs[1, i].set_xlabel("t (s)")
        for a in axs[:, i]:
            a.grid(alpha=0.3)
    fig.suptitle(f"Predicted against measured actuator torques (the paper's Figure 13) — {title}")
    return fig


def _figure_estimates(rows: list[dict], title: str):
    rows = [r for r in rows if r.get("truth") not in (None, 0.0) and math.isfinite(r.get("relative", math.nan))]
    fig, ax = plt.subplots(figsize=(9, 3.8), constrained_layout=True)
    x = np.arange(len(rows))
    rel = np.array([100 * r["relative"] for r in rows])
    err = np.array([300 * r["std"] / abs(r["truth"]) if math.isfinite(r["std"]) else 0.0 for r in rows])
    ax.bar(x, rel, color=["tab:red" if r["significant"] else "tab:blue" for r in rows])
    ax.errorbar(x, rel, yerr=err, fmt="none", ecolor="k", capsize=4, label="± 3 std")
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xticks(x, [r["name"] for r in rows])
    ax.set_ylabel("(estimate − truth) / truth (%)")
    ax.grid(alpha=0.3, axis="y")
    ax.legend()
    ax.set_title(f"Identified against true values (red: beyond 3 std) — {title}", fontsize=10)
    return fig


def _figure_conditioning(ident: Identification, title: str):
    fig, ax = plt.subplots(figsize=(8, 3.6), constrained_layout=True)
    for step in ident.steps:
        s = step.fit.singular_values
        ax.semilogy(np.arange(1, s.size + 1), np.maximum(s / s[0], 1e-17), "o-",
                    label=f"{step.label.split(':')[0]}: cond {_fmt(step.fit.cond_normalized, 3)}")
    ax.set_xlabel("singular value #")
    ax.set_ylabel("σ_k / σ_1 (unit-norm columns)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Singular values of the regressors — {title}", fontsize=10)
    return fig


def _figure_fit(ident: Identification, title: str):
    n = len(ident.data)
    fig, axs = plt.subplots(n, 1, figsize=(11, 3.0 * n), squeeze=False, constrained_layout=True)
    for ax, (Y, tau), step in zip(axs[:, 0], ident.data, ident.steps):
        pred = Y.predict(ident.values)
        for i in range(3):
            ax.plot(Y.t, tau[:, i] - pred[:, i], color=LEG_COLORS[i], lw=0.8, label=f"leg {i + 1}")
        ax.set_title(f"{step.label}: measured − identified model on the identification data "
                     f"(RMS {np.sqrt(np.mean((tau - pred) ** 2)):.3g} N·m)", fontsize=9)
        ax.set_ylabel("residual (N·m)")
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"Residuals of the fit — {title}")
    return fig


def report_data(ident: Identification, truth: Params | None = None, verification: Verification | None = None,
                params_result: tuple[Params | None, list[str], str | None] | None = None, command: str = "") -> dict:
    """Every number of the identification report, machine-readable (``identification.json``)."""
    rows = estimate_table(ident, truth)
    out = {
        "schema": "deltarod-identification/1",
        "command": command,
        "model": ident.model,
        "fix": sorted(ident.fix),
        "steps": [{"label": s.label, "measurement": s.measurement, "samples": s.samples, "space": s.space,
                   "parameters": list(s.names), "rows": s.fit.rows, "rank": s.fit.rank,
                   "cond": s.fit.cond, "cond_normalized": s.fit.cond_normalized, "cond_base": s.fit.cond_base,
                   "sigma": s.fit.sigma, "residual_rms": s.fit.residual_rms,
                   "identifiable": dict(zip(s.names, s.fit.identifiable)),
                   "base_parameters": [{"expression": b.expression, "value": b.value, "std": b.std}
                                       for b in s.fit.base]} for s in ident.steps],
        "estimates": rows,
    }
    if verification is not None:
        out["verification"] = {"measurement": verification.name, "rms": verification.rms.tolist(),
                               "max": verification.max.tolist(), "peak": verification.peak.tolist()}
    if params_result is not None:
        prm, notes, error = params_result
        out["params_file"] = {"written": prm is not None, "notes": notes, "error": error}
    return out


def write_report(ident: Identification, out_dir: str | Path, *, truth: Params | None = None,
                 truth_name: str = "truth", base_name: str = "base", verification: Verification | None = None,
                 command: str = "", clamp: bool = False) -> tuple[Params | None, str | None]:
    """Write ``out_dir``: ``identified.yaml`` (when the result is a valid parameter set), ``report.md`` with
    ``figures/*.png``, ``identification.json`` and ``verification.csv``. Returns the identified parameters
    (or None) and the error that prevented them (or None). Written as a whole or not at all; a run into
    the folder of an earlier one replaces it completely (:func:`deltarod.core.output.atomic_dir`)."""
    with files.atomic_dir(out_dir) as out:
        return _write_report_into(out, ident, truth, truth_name, base_name, verification, command, clamp)


def _write_report_into(out: Path, ident: Identification, truth: Params | None, truth_name: str, base_name: str,
                       verification: Verification | None, command: str, clamp: bool) -> tuple[Params | None, str | None]:
    (out / "figures").mkdir()
    try:
        prm, notes = to_params(ident, clamp=clamp)
        error = None
    except DeltarodError as exc:
        prm, notes, error = None, [], str(exc)
    if prm is not None:
        P.save(prm, out / "identified.yaml")
    title = f"model {ident.model}" + (f", virtual robot {truth_name}" if truth is not None else "")
    rows = estimate_table(ident, truth)
    figs = []
    if verification is not None:
        figures.save(_figure_verification(verification, f"{verification.name}, {title}"), out / "figures" / "verification.png")
        figs.append(("verification.png", f"Verification on `{verification.name}` (the paper's Figure 13)"))
        files.write_csv(out / "verification.csv", ("t", "tau1_measured", "tau2_measured", "tau3_measured",
                                                    "tau1_predicted", "tau2_predicted", "tau3_predicted"),
                        np.column_stack([verification.t, verification.measured, verification.predicted]))
    if truth is not None:
        figures.save(_figure_estimates(rows, title), out / "figures" / "estimates.png")
        figs.append(("estimates.png", "Identified against true values, with ± 3 standard deviations"))
    figures.save(_figure_conditioning(ident, title), out / "figures" / "conditioning.png")
    figs.append(("conditioning.png", "Singular values of the (column-normalised) regressors"))
    figures.save(_figure_fit(ident, title), out / "figures" / "residuals.png")
    figs.append(("residuals.png", "Residuals of the fit on the identification data"))

    md = [f"# Identification — model `{ident.model}`", ""]
    if command:
        md += [f"Command: `{command}`", ""]
    md += [f"Model: `{ident.model}` (switches: {', '.join(sorted(ident.fix)) or 'none'}). Base parameter set "
           f"(geometry, g, and every value not identified): `{base_name}`."
           + (f" Virtual robot (truth): `{truth_name}`." if truth is not None else ""), ""]
    md += ["Steps: " + "; ".join(f"{s.label} from `{s.measurement}` ({s.samples} samples"
                                  + (", xi-space of eq. 44" if s.space == "xi" else "") + ")" for s in ident.steps) + ".", ""]
    md += ["## Estimates", "",
           "I_u is identified (the paper's Table 2); I_m = I_u − m_a a²/3 − m_b a² (eq. 36) is derived. A "
           "standard deviation is σ √diag((YᵀY)⁻¹) with σ from the residual; step 2's includes step 1's, propagated. "
           "'—' marks a parameter that is not identifiable alone (it keeps the base set's value; see the base "
           "parameters).", ""]
    head = ["parameter", "unit", "estimate", "std"]
    if truth is not None:
        head += ["truth", "bias", "bias / std", "bias / truth"]
    table = []
    for r in rows:
        row = [r["name"] + (" (derived)" if r["derived"] else ""), r["unit"], _fmt(r["estimate"], 6), _fmt(r["std"], 3)]
        if truth is not None:
            row += [_fmt(r["truth"], 6), _fmt(r["bias"], 3), _fmt(r["bias_sigmas"], 3),
                    "—" if not math.isfinite(r["relative"]) else f"{100 * r['relative']:.3g} %"]
        table.append(row)
    md += [_md_table(head, table), ""]
    if truth is not None:
        biased = [r["name"] for r in rows if r["identified"] and r["significant"]]
        md += [("Biased (beyond 3 standard deviations and round-off): " + ", ".join(biased) + ".") if biased
               else "Every identified value is within 3 standard deviations (or round-off) of the truth.", ""]
    md += ["## Identifiability", ""]
    md += [_md_table(["step", "parameters", "rows", "rank", "cond(Y)", "cond(Y), unit columns", "cond, base columns",
                      "residual σ (N·m)"],
                     [[s.label, ", ".join(s.names), str(s.fit.rows), f"{s.fit.rank} of {len(s.names)}", _fmt(s.fit.cond, 4),
                       _fmt(s.fit.cond_normalized, 4), _fmt(s.fit.cond_base, 4),
                       _fmt(s.fit.sigma, 3) + (" (ξ: N and N·m)" if s.space == "xi" else "")]
                      for s in ident.steps]), ""]
    combos = [b for b in base_table(ident) if b["combination"]]
    if combos:
        md += ["Only these combinations are identifiable (base parameters, by QR with column pivoting):", "",
               _md_table(["step", "base parameter", "value", "std"],
                         [[b["step"], b["expression"], _fmt(b["value"], 6), _fmt(b["std"], 3)] for b in combos]), ""]
    else:
        md += ["Every parameter is identifiable alone (full rank).", ""]
    if verification is not None:
        v = verification
        md += [f"## Verification on `{v.name}` (the paper's Figure 13)", "",
               "The identified model predicts the torques of a trajectory it was not fitted to.", "",
               _md_table(["leg", "RMS error (N·m)", "max error (N·m)", "peak |τ| (N·m)", "RMS / peak"],
                         [[str(i + 1), _fmt(float(v.rms[i]), 3), _fmt(float(v.max[i]), 3), _fmt(float(v.peak[i]), 4),
                           f"{100 * v.rms[i] / v.peak[i]:.3g} %"] for i in range(3)]), ""]
    md += ["## Parameter file", ""]
    if prm is not None:
        md += ["`identified.yaml`: the base set with the identified values (usable as `--params` by every command)."]
        md += [f"- {n}" for n in notes]
    else:
        md += [f"Not written: {error}"]
    md += ["", "## Figures", ""]
    for name, caption in figs:
        md += [f"### {caption}", "", f"![{caption}](figures/{name})", ""]
    files.write_text_atomic(out / "report.md", "\n".join(md))
    data = report_data(ident, truth, verification, (prm, notes, error), command)
    files.write_text_atomic(out / "identification.json", json.dumps(_jsonable(data), indent=1, allow_nan=False))
    return prm, error


def _jsonable(x):
    """Plain JSON: numpy scalars as numbers, non-finite numbers as null."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    return x
