"""The identification regressor ``tau = Y(q, dq, ddq) pi``, built from the model's own torque terms, and the
rod's regressor in the paper's xi-space (eqs. 44-45)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ...core.errors import DeltarodError
from ...core.params import Params
from ...core.trajectories import Trajectory
from ...models import paper_model
from ...robots.delta_rod import kinematics
from ...robots.delta_rod import rod as rodkin
from .parameters import PARAMETERS, model_label, parameter_names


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

    def select(self, names: Sequence[str]) -> Regressor:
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


def regressor(
    base: Params, traj: Trajectory, fix: Iterable[str] | str = frozenset(), names: Sequence[str] | None = None
) -> Regressor:
    """The identification regressor of the model with switches ``fix`` along ``traj`` (geometry and g from
    ``base``; its masses do not matter). ``names`` defaults to :func:`parameter_names`.

    Built from the model's torque terms at unit parameters: ``arms_gravity`` at m_a = 1 is m_a's column (with
    I_u identified, m_a's inertia belongs to I_u); ``arms_inertia`` at I_m = 1, m_a = 1 is ``(1 + a²/3) ddθ``
    (the arm's own inertia in place of a²/3 with the optional arm keys), I_u's column is ``ddθ``; the bars'
    terms at m_b = 1 less ``a² ddθ`` are m_b's column; the platform's at m_p = 1; the friction term at f_v = 1,
    f_c = 0 is ``dθ`` and f_c's column ``sign(dθ)``; the rod's terms at (m_l1, m_l2, c_d) = (1, 0, 1) and
    (0, 1, 0). Raises :class:`~deltarod.core.errors.UnreachableError` naming the first sample out of reach."""
    fix = paper_model.as_fix(fix)
    names = tuple(parameter_names(fix) if names is None else names)
    one, two = _unit_sets(base)
    T1 = paper_model.terms(one, traj, fix)
    a2 = base.a**2
    # arms_inertia at I_m = 1, m_a = 1 is (1 + the arm's own inertia) ddθ: never 0, even for an arm with its mass
    # on the motor axis and no inertia of its own (a_c = I_ac = 0), which left I_u's column 0/0 at I_m = 0
    ddth = T1["arms_inertia"] / (one.I_m + one.arm_inertia)
    cols = {
        "I_u": ddth,
        "m_a": T1["arms_gravity"],
        "m_b": T1["bars_gravity"] + T1["bars_inertia"] - a2 * ddth,
        "m_p": T1["platform_gravity"] + T1["platform_inertia"],
        "f_v": T1["friction"],
        "f_c": np.sign(T1["friction"]),
        "m_l1": T1["rod_gravity"] + T1["rod_inertia"],
        "c_d": T1["rod_damping"],
    }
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
    fix = paper_model.as_fix(fix)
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
        K[:, 1] = np.column_stack(
            [l1**2 / 3 * ddth + 0.5 * l1 * grav_t, I2 * ddth + 2 * (l - l2) * ddth + (l - l2 / 2) * grav_t, zero]
        )
        K[:, 2] = np.column_stack(
            [
                l1**2 / 3 * ddph + 0.5 * l1 * grav_t_as_row_2,
                I2 * ddph + 2 * (l - l2) * dl * dph + (l - l2 / 2) * grav_t_as_row_2 / g,
                zero,
            ]
        )
    else:
        K[:, 1] = np.column_stack(
            [l1**2 / 3 * ddth + 0.5 * l1 * grav_t, I2 * ddth + 2 * (l - l2) * dl * dth + (l - l2 / 2) * grav_t, zero]
        )
        K[:, 2] = np.column_stack(
            [l1**2 / 3 * ddph + 0.5 * l1 * grav_p, I2 * ddph + 2 * (l - l2) * dl * dph + (l - l2 / 2) * grav_p, zero]
        )
    return K


def xi_map(params: Params, traj: Trajectory) -> np.ndarray:
    """W (N, 3, 3) with ``xi = W (tau - tau_a)``: eq. (44) with the repaired eq. (34), ``W = J_t2^T J_r^T``."""
    jm = kinematics.trajectory_joints(params, traj)
    Jt2 = rodkin.jacobian_t2(rodkin.inverse_2(traj.p))
    return np.einsum("nki,nkj->nij", Jt2, np.transpose(jm.J, (0, 2, 1)))
