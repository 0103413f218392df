"""The identification itself (the paper's two steps, eqs. 41-45), the identified parameter set, the verification
on another measurement (the paper's Figure 13) and the tables of estimates and base parameters."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from ...core.errors import DeltarodError
from ...core.params import UNITS as _PARAM_UNITS
from ...core.params import Params, arm_inertia
from ...core.trajectories import Trajectory
from ...models import paper_model
from .fitting import Fit, joint_covariance, least_squares, with_extra_cov
from .measurements import Measurement
from .parameters import PARAMETERS, POSITIVE, UNITS, model_label, parameter_names, parameter_values
from .regressors import Regressor, regressor, rod_regressor_xi, xi_map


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
    ``fix``: the model's switches; ``regressors`` and ``measured``: the data of each step (for figures);
    ``cov`` (p, p): the covariance of ``values`` over ``names`` (SI units), across the steps too (step 2's
    estimates depend on step 1's: their cross block is kept), zero rows for those not identified alone."""

    fix: frozenset
    base: Params
    names: tuple[str, ...]
    values: dict[str, float]
    std: dict[str, float]
    steps: tuple[Step, ...]
    identified: tuple[str, ...]
    data: tuple[tuple[Regressor, np.ndarray], ...] = field(default=(), compare=False, repr=False)
    cov: np.ndarray | None = field(default=None, compare=False, repr=False)

    @property
    def model(self) -> str:
        return model_label(self.fix)

    def predict(self, traj: Trajectory) -> np.ndarray:
        """The identified model's torques (N, 3) N·m along ``traj``."""
        return regressor(self.base, traj, self.fix, self.names).predict(self.values)

    def params(self, clamp: bool = False) -> tuple[Params, list[str]]:
        """The identified parameter set (see :func:`to_params`) and notes on values set to zero."""
        return to_params(self, clamp=clamp)


def identify(
    measured: Measurement,
    base: Params,
    fix: Iterable[str] | str = frozenset(),
    *,
    without_rod: Measurement | None = None,
    rod: bool = True,
    rod_space: str = "torque",
) -> Identification:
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
    fix = paper_model.as_fix(fix)
    all_names, delta_names, rod_names, prior, values, std = start(base, fix, rod_space)
    steps: list[Step] = []
    data = []
    put = lambda fit: record(values, std, fit)  # noqa: E731

    if without_rod is None:
        if rod_space != "torque":
            raise DeltarodError("the xi-space of eq. (44) needs the two-step identification (a measurement without the rod)")
        names = all_names if rod else delta_names
        with measured.naming_errors():
            traj = measured.trajectory(base)
            Y = regressor(base, traj, fix, names)
        fit = least_squares(Y.matrix, measured.tau.reshape(-1), names, prior)
        put(fit)
        label = "all parameters at once (with the rod)" if rod else "step 1: the Delta without its rod (eqs. 41-43)"
        steps.append(Step(label, measured.name, names, fit, samples=len(measured)))
        data.append((Y, measured.tau))
        cov = joint_covariance(all_names, fit)
    else:
        if not rod:
            raise DeltarodError("rod=False means the measurement has no rod: there is no second step")
        with without_rod.naming_errors():
            tr1 = without_rod.trajectory(base)
            Y1 = regressor(base, tr1, fix, delta_names)
        fit1 = least_squares(Y1.matrix, without_rod.tau.reshape(-1), delta_names, prior)
        put(fit1)
        steps.append(
            Step("step 1: the Delta without its rod (eqs. 41-43)", without_rod.name, delta_names, fit1, samples=len(without_rod))
        )
        data.append((Y1, without_rod.tau))
        with measured.naming_errors():
            tr2 = measured.trajectory(base)
            Yall = regressor(base, tr2, fix, all_names)
            A, b, Yd_proj = rod_system(base, tr2, fix, measured.tau, Yall, fit1, rod_names, rod_space)
        fit2, cov = propagated(all_names, fit1, least_squares(A, b, rod_names, prior), A, Yd_proj)
        put(fit2)
        steps.append(
            Step(
                "step 2: the telescopic rod (eqs. 44-45)", measured.name, rod_names, fit2, space=rod_space, samples=len(measured)
            )
        )
        data.append((Yall, measured.tau))
    identified = tuple(k for s in steps for k, ok in zip(s.fit.names, s.fit.identifiable) if ok)
    return Identification(fix, base, all_names, values, std, tuple(steps), identified, tuple(data), cov)


def start(base: Params, fix, rod_space: str) -> tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...], dict, dict, dict]:
    """An identification's names (all, the Delta's, the rod's), the base set's values as the prior, and the running
    values and standard deviations (NaN until estimated); refuses an unknown ``rod_space``."""
    if rod_space not in ("torque", "xi"):
        raise DeltarodError(f"rod_space must be 'torque' or 'xi', got {rod_space!r}")
    all_names = parameter_names(fix)
    prior = parameter_values(base)
    values = {k: prior[k] for k in all_names}
    std = {k: math.nan for k in all_names}
    return all_names, parameter_names(fix, rod=False), parameter_names(fix, delta=False), prior, values, std


def record(values: dict, std: dict, fit: Fit) -> None:
    """Put a fit's estimates and standard deviations (NaN where not identifiable) in ``values`` and ``std``."""
    for k, v, s, ok in zip(fit.names, fit.estimate, fit.std, fit.identifiable):
        values[k] = float(v)
        std[k] = float(s) if ok else math.nan


def rod_system(
    base: Params, traj: Trajectory, fix, tau: np.ndarray, Yall: Regressor, fit1: Fit, rod_names, rod_space: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step 2's least-squares system (eqs. 44-45) along a measured motion: the rod's regressor A, the measured torques
    (N, 3) less step 1's Delta, b, in torque space or the xi-space of eq. (44), and step 1's columns in the same
    space (for the propagation of step 1's uncertainty)."""
    delta_names = fit1.names
    Yd, Yr = Yall.select(delta_names), Yall.select(rod_names)
    resid = tau - Yd.columns @ fit1.estimate  # step 1's Delta along the measured motion
    if rod_space == "torque":
        return Yr.matrix, resid.reshape(-1), Yd.matrix
    W = xi_map(base, traj)
    A = rod_regressor_xi(base, traj, fix).reshape(-1, len(rod_names))
    b = np.einsum("nij,nj->ni", W, resid).reshape(-1)
    return A, b, np.einsum("nij,njk->nik", W, Yd.columns).reshape(-1, len(delta_names))


def propagated(all_names, fit1: Fit, fit2: Fit, A: np.ndarray, Yd_proj: np.ndarray) -> tuple[Fit, np.ndarray]:
    """Step 2's fit with step 1's uncertainty propagated, ``d(theta_2) = -pinv(A_ind) Yd d(pi_1)``, and the joint
    covariance of both steps (their cross block included)."""
    ind = [i for i, ok in enumerate(fit2.identifiable) if ok]
    M, *_ = np.linalg.lstsq(A[:, ind], Yd_proj, rcond=None)
    fit2 = with_extra_cov(fit2, M @ fit1.cov @ M.T)
    return fit2, joint_covariance(all_names, fit1, fit2, M)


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
        if k in POSITIVE:
            if not x > 0:
                raise DeltarodError(
                    f"the identified {k} = {x:.6g} {unit} is not positive: not a valid "
                    "parameter set (is the model right for these data, and the trajectory exciting?)"
                )
        elif x < 0:
            sd = s.get(k, math.nan)
            tol = max(clamp_sigmas * sd if math.isfinite(sd) else 0.0, 1e-9 * max(1.0, abs(v.get("I_u", 1.0))))
            what = (
                f"I_u = {v['I_u']:.6g} kg·m² is smaller than the identified masses' own m_a a²/3 + m_b a² = "
                f"{v['I_u'] - I_m:.6g} kg·m², so I_m = {x:.4g} ± {sd:.2g} kg·m²"
                if k == "I_m"
                else f"{k} = {x:.4g} ± {sd:.2g} {unit}"
            )
            if -x <= tol:
                notes.append(f"{what} is not significantly negative: set to 0")
            elif clamp:
                notes.append(
                    f"{what} is significantly negative: set to 0 (clamped; the file's torques differ from the identified model's)"
                )
            else:
                raise DeltarodError(
                    f"the identified {what} is significantly negative: not a valid parameter set "
                    "(the model's parameters are inconsistent with these data; clamping writes 0)"
                )
            x = 0.0
        changes[k] = x
    kept = [k for k in PARAMETERS if k != "I_u" and k not in changes and not (k == "I_m")]
    if "m_p" in kept:
        notes.append(
            f"m_p is not in the {ident.model} model: kept at the base set's {base.m_p:g} kg (the identified "
            "bar masses stand in for the platform's)"
        )
    try:
        return base.replace(**changes, assumed=tuple(k for k in base.assumed if k not in changes)), notes
    except DeltarodError as exc:
        raise DeltarodError(f"the identified parameters are not a valid parameter set: {exc}") from None


def _combined_std(ident: Identification, coef: Mapping[str, float]) -> float:
    """Standard deviation of ``sum(coef[k] * pi_k)``, from the joint covariance (else from the step that
    identified those parameters, without the cross-step block)."""
    if ident.cov is not None:
        c = np.array([coef.get(k, 0.0) for k in ident.names])
        return math.sqrt(max(float(c @ ident.cov @ c), 0.0))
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
    #: (rms, max, peak) of every sample, when the series are every k-th one of a long measurement
    #: (:func:`deltarod.analysis.identification.chunked.verify`); else computed from them.
    stats: tuple[np.ndarray, np.ndarray, np.ndarray] | None = field(default=None, compare=False)

    @property
    def error(self) -> np.ndarray:
        return self.predicted - self.measured

    @property
    def rms(self) -> np.ndarray:
        return np.sqrt(np.mean(self.error**2, axis=0)) if self.stats is None else self.stats[0]

    @property
    def max(self) -> np.ndarray:
        return np.abs(self.error).max(axis=0) if self.stats is None else self.stats[1]

    @property
    def peak(self) -> np.ndarray:
        return np.abs(self.measured).max(axis=0) if self.stats is None else self.stats[2]


def verify(ident: Identification, measurement: Measurement) -> Verification:
    """Predict the torques of ``measurement``'s motion with the identified model and compare."""
    with measurement.naming_errors():
        predicted = ident.predict(measurement.trajectory(ident.base))
    return Verification(measurement.name, measurement.t, measurement.tau, predicted)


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
    stds["I_m"] = (
        _combined_std(ident, {"I_u": 1.0, "m_a": -_arm_per_mass(ident.base), "m_b": -a2})
        if all(k in ident.identified for k in ("I_u", "m_a", "m_b"))
        else math.nan
    )
    if truth is not None:
        tv["I_m"] = truth.I_m
    for k in list(ident.names) + ["I_m"]:
        row = {
            "name": k,
            "unit": UNITS.get(k, _PARAM_UNITS.get(k, "")),
            "estimate": vals[k],
            "std": stds[k],
            "identified": k in ident.identified or (k == "I_m" and math.isfinite(stds["I_m"])),
            "derived": k == "I_m",
        }
        if truth is not None:
            t = tv[k]
            bias = vals[k] - t
            sd = stds[k]
            row.update(
                truth=t,
                bias=bias,
                bias_sigmas=(bias / sd) if sd > 0 else (math.inf if bias else 0.0),
                relative=(bias / t) if t != 0 else math.nan,
                # beyond 3 std, and beyond round-off (1e-9 of the value, or of I_u for a zero truth)
                significant=bool(
                    math.isfinite(sd) and abs(bias) > 3 * sd and abs(bias) > 1e-9 * max(abs(t), abs(tv.get("I_u", 0.0)), 1e-6)
                ),
            )
        rows.append(row)
    return rows


def base_table(ident: Identification) -> list[dict]:
    """Every base parameter of every step: expression, value, std."""
    out = []
    for step in ident.steps:
        for b in step.fit.base:
            out.append(
                {
                    "step": step.label,
                    "expression": b.expression,
                    "value": b.value,
                    "std": b.std,
                    "combination": bool(b.coefficients),
                }
            )
    return out
