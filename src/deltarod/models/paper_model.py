"""The paper's simplified dynamics model (Zhang et al. 2022, eqs. 6-40) as the specification defines ``paper``, and its
ladder of four switches to the exact physics.

What is computed (specification sign conventions: theta_i positive below the horizontal, a torque positive towards
positive theta_i, so holding torques are negative; z up, gravity (0, 0, -g); dtheta = J v with J the
paper's J_r of eq. 18, from :mod:`deltarod.robots.delta_rod.kinematics`):

Delta (Section 3.2, eqs. 35-39, repaired per the specification)::

    tau_a,i = I_u ddtheta_i - g (m_a a_c + m_b l_a) cos theta_i + [J^-T 3 m_b (a_p - g_vec)]_i
              + f_v dtheta_i + f_c sign(dtheta_i)
    I_u = I_m + (I_ac + m_a a_c^2) + m_b a^2                                     (eq. 36)

The paper's arm is a uniform rod: ``a_c = a/2``, ``I_ac + m_a a_c^2 = m_a a^2/3`` (eq. 36), ``m_a g a/2``
(eq. 38), which is what the parameters give unless their optional ``a_c``, ``I_ac`` say otherwise (then these
exact rigid-body terms take the arm's own values: the paper's arm terms are exact, its I_u is a parameter it
identifies, Table 2; docs/modelling.md).

``m_b`` is one bar's mass: a leg's two bars put m_b/2 each at the elbow (2 m_b/2 = m_b per leg: eq. 36's
``m_b a^2`` and eq. 38's ``l_a m_b g cos``) and m_b/2 each at the platform (3 legs x 2 bars x m_b/2 = 3 m_b:
eq. 37's ``3 (J_r^T)^-1 m_b a_p``). Eq. (39)'s ``dtheta`` is the gravity vector: the lumped masses need the
force ``3 m_b (a_p - g_vec)`` with ``g_vec = (0, 0, -g)``, i.e. ``+3 m_b g e_z`` at rest (the sign the static
reference confirms: -3.227 N·m per motor at P = (0, 0, -0.8) with the ``paper`` set). Eq. (35)'s ``k dtheta`` is
the viscous friction f_v (docs/specification.md). No platform mass (the paper has none) unless ``platform-mass`` is on.

Rod (Section 3.1, eqs. 23-33, in system 2 of :mod:`deltarod.robots.delta_rod.rod`)::

    Lagrangian  L = G1 + G2 - E1 - E2                                                (eqs. 23, 31)
    G1 + G2 = 1/2 (I_1 + I_2(l)) (dtheta^2 + dphi^2) + 1/2 m_l2 dl^2                   (eqs. 27-28)
    I_1 = m_l1 l1^2/3,  I_2 = m_l2 l2^2/3 + m_l2 (l - l2)^2                            (eqs. 25-26)
    E1 + E2 = -(m_l1 l1/2 + m_l2 (l - l2/2)) g cos(psi),  cos(psi) = 1/s = -z/l      (eqs. 29-30, repaired:
              psi is the angle from vertical; s = sqrt(1 + tan^2 theta + tan^2 phi))
    xi = d/dt dL/d(dPhi) - dL/dPhi + (c_d dl, 0, 0)                                   (eqs. 24, 32)
    F = J_t2^-T xi,  tau_rod = J^-T F                               (eq. 33; eq. 34 repaired per the specification)

The switches (specification table), each alone or together; ``rod-inertia`` and ``rod-metric`` change the rod's
Lagrangian and xi is derived again from it:

* ``rod-inertia``: ``I_2 = m_l2 (l^2 - l l2 + l2^2/3)`` (exact for the slender lower rod about O).
* ``rod-metric``: rotational kinetic energy ``1/2 (I_1 + I_2) |dd/dt|^2`` with d = P/l the rod's direction
  (``|dd/dt|^2 = dPhi_a^T G(theta, phi) dPhi_a`` in system 2, G the metric of d; G = identity only on the axis).
* ``platform-mass``: the point mass m_p at P.
* ``exact-bars``: each bar a slender uniform bar (centre at the midpoint of its ends, transverse inertia
  m_b b^2/12, none about its own axis) instead of the half-and-half split.

All four on is the exact model of the specification, equal to :mod:`deltarod.models.reference` to round-off.

Derivations (written out so that nothing is 0/0 on the rod's axis x = y = 0):

* With q_x = x^2 + z^2, q_y = y^2 + z^2: ``dE/dl = m_l2 g z/l``, ``dE/dtheta = K g x q_x / l^3``,
  ``dE/dphi = K g y q_y / l^3`` with K = m_l1 l1/2 + m_l2 (l - l2/2) (the printed ``sin(arctan(sqrt T))/sqrt T``
  of eq. 32's dR/dtheta simplifies to 1/s).
* Paper metric: ``xi_l = m_l2 ddl - 1/2 I_2' (dtheta^2 + dphi^2)``, ``xi_theta = I ddtheta + I_2' dl dtheta``,
  ``xi_phi = I ddphi + I_2' dl dphi`` (I = I_1 + I_2, I_2' = dI_2/dl).
* Exact metric: for a kinetic energy ``1/2 I(l) |dd/dt|^2`` the Euler-Lagrange expression in a coordinate q_k is
  ``I dd2d/dt2 . dd/dq_k + I' dl dd/dt . dd/dq_k`` (and ``-1/2 I' |dd/dt|^2`` in l), and in system 2
  ``dd/dtheta = q_x (e_x - d_x d) / (-z l)``, ``dd/dphi = q_y (e_y - d_y d) / (-z l)``, so
  ``xi_theta = q_x/(-z l) (I (d2d_x + d_x |dd|^2) + I' dl dd_x)`` (d . d2d = -|dd|^2), likewise xi_phi.
* ``J_t2^-T`` has the columns grad l = P/l, grad theta = (-z, 0, x)/q_x, grad phi = (0, -z, y)/q_y.
* ``J^-T``: row i of J is s_i / (s_i . dB_i/dtheta_i) (s_i = C_i - B_i), so row i of J^-T is
  ``(s_i . dB_i) (s_j x s_k) / det[s_1; s_2; s_3]`` ((i, j, k) cyclic).
* Exact bars, by virtual work (the point-mass identity Q_k = m r'' . dr/dq_k for the centre c and for the
  direction e of each bar): for the two bars of leg i, mass m = 2 m_b, transverse inertia I = m_b b^2/6,
  centre c_i = (B_i + C_i)/2 (+ the constant offset), e_i = (C_i - B_i)/b::

      tau_bars = f_B,i . dB_i/dtheta_i + [J^-T sum_i f_P,i]_i,
      f_B,i = m (c_i'' - g_vec)/2 - I e_i''/b,    f_P,i = m (c_i'' - g_vec)/2 + I e_i''/b

  i.e. 2 m_b/3 at each end plus the cross term m_b/3 (KE = m/6 (|v_B|^2 + v_B . v_C + |v_C|^2) per bar);
  the half-and-half split is the same with I = m b^2/4 (the bars' mass at their ends).

The computation is one code path written in scalar arithmetic: it runs on (N,) numpy arrays for a
trajectory, and on Python floats (the ``math`` module) for a single sample, which keeps a one-sample
call cheap. No per-sample Python loop.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ..core import limits
from ..core.errors import DeltarodError, ModelError, require_finite, shown
from ..core.params import Params
from ..core.terms import TERM_NAMES, TorqueTerms
from ..core.trajectories import Trajectory
from ..robots.delta_rod import kinematics
from ..robots.delta_rod import rod as rodkin

#: The specification's switches from the paper's modelling choices to the exact physics, in specification order.
SWITCHES = ("rod-inertia", "rod-metric", "platform-mass", "exact-bars")
_ALL = frozenset(SWITCHES)


def parse_fix(text: str) -> frozenset[str]:
    """Switches from text: ``"rod-inertia,exact-bars"``, ``"all"``, or ``""`` / ``"none"`` for the paper as is.

    Raises :class:`~deltarod.core.errors.DeltarodError` naming an unknown switch and listing the valid ones."""
    if not isinstance(text, str):
        raise DeltarodError(f"switches must be given as text such as 'rod-inertia,exact-bars', got {text!r}")
    parts = [w.strip() for w in text.split(",")]
    parts = [w for w in parts if w]
    if not parts or parts == ["none"]:
        return frozenset()
    if "all" in parts:
        if len(parts) > 1:
            raise DeltarodError(f"switches {text!r}: 'all' cannot be combined with other switches")
        return _ALL
    bad = [w for w in parts if w not in _ALL]
    if bad:
        raise DeltarodError(
            f"unknown switch{'es' if len(bad) > 1 else ''} {', '.join(repr(w) for w in bad)}; "
            f"valid switches: {', '.join(SWITCHES)} (comma-separated), 'all', or '' for none"
        )
    return frozenset(parts)


def as_fix(fix: Iterable[str] | str) -> frozenset[str]:
    """Switches from text (:func:`parse_fix`) or from a set of names, checked against :data:`SWITCHES`."""
    if isinstance(fix, str):
        return parse_fix(fix)
    fix = frozenset(fix)
    if not fix <= _ALL:
        bad = sorted(fix - _ALL, key=str)
        raise DeltarodError(f"unknown switch(es) {', '.join(repr(w) for w in bad)}; valid switches: {', '.join(SWITCHES)}")
    return fix


# --------------------------------------------------------------------------------------------- constants
@dataclass(frozen=True)
class _Consts:
    legs: kinematics.LegConstants  # the legs' geometry, for kinematics.leg_motion
    a: float
    reach: float  # l1 + l2
    rod_min: float  # max(l1, l2): the rod can follow only max(l1, l2) <= |P| <= l1 + l2
    g: float
    mag_a: float  # m_a g a_c (m_a g a / 2 for the uniform arm)
    I_arm: float  # I_m + I_ac + m_a a_c^2 (I_m + m_a a^2/3 for the uniform arm)
    m_b: float
    mbga: float  # m_b g a
    mba2: float  # m_b a^2
    m_p: float
    m_l2: float
    l2: float
    I1: float  # m_l1 l1^2/3 (eq. 25)
    K0: float  # m_l1 l1/2 - m_l2 l2/2: K(l) = K0 + m_l2 l
    I2c: float  # m_l2 l2^2/3
    c_d: float
    f_v: float
    f_c: float


@functools.lru_cache(maxsize=64)
def _consts(p: Params) -> _Consts:
    legs = kinematics.leg_constants(p)
    return _Consts(
        legs=legs,
        a=p.a,
        reach=p.l1 + p.l2,
        rod_min=max(p.l1, p.l2),
        g=p.g,
        mag_a=p.arm_gravity_moment,
        I_arm=p.I_m + p.arm_inertia,
        m_b=p.m_b,
        mbga=p.m_b * p.g * p.a,
        mba2=p.m_b * p.a**2,
        m_p=p.m_p,
        m_l2=p.m_l2,
        l2=p.l2,
        I1=p.m_l1 * p.l1**2 / 3,
        K0=p.m_l1 * p.l1 / 2 - p.m_l2 * p.l2 / 2,
        I2c=p.m_l2 * p.l2**2 / 3,
        c_d=p.c_d,
        f_v=p.f_v,
        f_c=p.f_c,
    )


def constants(params: Params) -> _Consts:
    """The constants the model computes with for ``params`` (cached; what :mod:`deltarod.export` compiles in, so that
    the generated C computes with the very same numbers)."""
    return _consts(params)


_Scalar, _Array = kinematics.SCALAR, kinematics.ARRAY
_Bad = kinematics.NoSolution  # a sample out of reach: kinematics.trajectory_joints words the error


# --------------------------------------------------------------------------------------------- the rod
def _rod(k: _Consts, xp, x, y, z, vx, vy, vz, ax, ay, az, l, pp, pv, vv, pa, ri: bool, rm: bool) -> dict:
    """System-2 state, generalized forces xi (gravity, inertia, damping) and F = J_t2^-T xi of the rod.
    Scalars or (N,) arrays; every division is by l, q_x, q_y or z, none zero below the base."""
    dl = pv / l
    ddl = (vv + pa - dl * dl) / l
    qx = x * x + z * z
    qy = y * y + z * z
    dth = (x * vz - z * vx) / qx  # dPhi = J_t2^-1 v (eq. 21)
    dph = (y * vz - z * vy) / qy
    ddth = (x * az - z * ax) / qx - 2.0 * dth * (x * vx + z * vz) / qx
    ddph = (y * az - z * ay) / qy - 2.0 * dph * (y * vy + z * vz) / qy
    g, m2 = k.g, k.m_l2
    # gravity: dE/dPhi with E = -K(l) g cos(psi), cos(psi) = -z/l (eqs. 29-30 repaired, eq. 32's partials simplified)
    K = k.K0 + m2 * l
    l3 = l * pp
    xg_l = m2 * g * z / l
    xg_t = K * g * x * qx / l3
    xg_p = K * g * y * qy / l3
    # kinetic part (eqs. 25-28 and their switches)
    if ri:  # exact lower rod about O: m_l2 (l^2 - l l2 + l2^2/3)
        I2 = m2 * (l * l - l * k.l2) + k.I2c
        I2p = m2 * (2.0 * l - k.l2)
    else:  # eq. (26): m_l2 l2^2/3 + m_l2 (l - l2)^2
        e = l - k.l2
        I2 = k.I2c + m2 * e * e
        I2p = 2.0 * m2 * e
    It = k.I1 + I2
    if rm:  # 1/2 I |dd/dt|^2, d = P/l
        dx, dy, dz = x / l, y / l, z / l
        ex, ey, ez = (vx - dx * dl) / l, (vy - dy * dl) / l, (vz - dz * dl) / l  # dd/dt
        w2 = ex * ex + ey * ey + ez * ez
        fx = (ax - dx * ddl - 2.0 * ex * dl) / l  # d2d/dt2 (x, y components)
        fy = (ay - dy * ddl - 2.0 * ey * dl) / l
        zl = -z * l
        xi_l = m2 * ddl - 0.5 * I2p * w2
        xi_t = qx / zl * (It * (fx + dx * w2) + I2p * dl * ex)
        xi_p = qy / zl * (It * (fy + dy * w2) + I2p * dl * ey)
    else:  # eqs. (27)-(28): 1/2 I (dtheta^2 + dphi^2), the printed partials of eq. (32)
        xi_l = m2 * ddl - 0.5 * I2p * (dth * dth + dph * dph)
        xi_t = It * ddth + I2p * dl * dth
        xi_p = It * ddph + I2p * dl * dph
    xd_l = k.c_d * dl  # eq. (32): c_d dl in xi_1

    def to_f(a_l, a_t, a_p):  # F = J_t2^-T xi (eq. 33): xi_l grad l + xi_theta grad theta + xi_phi grad phi
        return (a_l * x / l - a_t * z / qx, a_l * y / l - a_p * z / qy, a_l * z / l + a_t * x / qx + a_p * y / qy)

    return dict(
        phi2=(l, xp.atan2(x, -z), xp.atan2(y, -z)),
        dphi2=(dl, dth, dph),
        ddphi2=(ddl, ddth, ddph),
        xi_gravity=(xg_l, xg_t, xg_p),
        xi_inertia=(xi_l, xi_t, xi_p),
        xi_damping=(xd_l, 0.0 * l, 0.0 * l),
        F_gravity=to_f(xg_l, xg_t, xg_p),
        F_inertia=to_f(xi_l, xi_t, xi_p),
        F_damping=(xd_l * x / l, xd_l * y / l, xd_l * z / l),
    )


# --------------------------------------------------------------------------------------------- the whole model
def _core(k: _Consts, xp, x, y, z, vx, vy, vz, ax, ay, az, fix: frozenset, rod: bool, want_rod: bool = False):
    """Torque terms as {name: (leg 1, leg 2, leg 3)} (scalars or (N,) arrays), and the rod's parts."""
    ri, rm, pm, eb = ("rod-inertia" in fix, "rod-metric" in fix, "platform-mass" in fix, "exact-bars" in fix)
    a, g = k.a, k.g
    pp = x * x + y * y + z * z
    pv = x * vx + y * vy + z * vz
    pa = x * ax + y * ay + z * az
    vv = vx * vx + vy * vy + vz * vz
    l = xp.sqrt(pp)
    if not xp.all((l <= k.reach) & (l >= k.rod_min) & (z < 0)):
        raise _Bad
    T = {name: [None, None, None] for name in TERM_NAMES}
    rows, scale, dths = [], [], []
    sbx = sby = sbz = 0.0  # sum over legs of the elbow accelerations (exact bars)
    for i in range(3):
        ux, uy = k.legs.ux[i], k.legs.uy[i]
        lm = kinematics.leg_motion(k.legs, xp, i, x, y, z, vx, vy, vz, ax, ay, az, pp, pv, pa, vv)
        c, sn, ddth, dth, ua = lm.cos, lm.sin, lm.ddtheta, lm.dtheta, lm.ua
        rows.append(lm.s)
        scale.append(lm.st)
        dths.append(dth)
        # upper arm with rotor (eqs. 36, 38): exact
        T["arms_gravity"][i] = -k.mag_a * c
        T["arms_inertia"][i] = k.I_arm * ddth
        # bars, elbow side: m_b at B_i (eq. 36's m_b a^2, eq. 38's l_a m_b g cos)
        T["bars_gravity"][i] = -k.mbga * c
        if eb:
            apdB = -a * (sn * ua + c * az)
            T["bars_inertia"][i] = (2.0 / 3.0) * k.mba2 * ddth + (k.m_b / 3.0) * apdB
            al = -a * (sn * ddth + c * dth * dth)
            sbx, sby, sbz = sbx + al * ux, sby + al * uy, sbz + a * (sn * dth * dth - c * ddth)
        else:
            T["bars_inertia"][i] = k.mba2 * ddth
        T["friction"][i] = k.f_v * dth + k.f_c * xp.sign(dth)
    # J^-T: row i = (s_i . dB_i) (s_j x s_k) / det S
    (s1x, s1y, s1z), (s2x, s2y, s2z), (s3x, s3y, s3z) = rows
    C = (
        (s2y * s3z - s2z * s3y, s2z * s3x - s2x * s3z, s2x * s3y - s2y * s3x),
        (s3y * s1z - s3z * s1y, s3z * s1x - s3x * s1z, s3x * s1y - s3y * s1x),
        (s1y * s2z - s1z * s2y, s1z * s2x - s1x * s2z, s1x * s2y - s1y * s2x),
    )
    det = s1x * C[0][0] + s1y * C[0][1] + s1z * C[0][2]
    Kr = [(cx * f, cy * f, cz * f) for (cx, cy, cz), f in ((C[i], scale[i] / det) for i in range(3))]

    def add(name, F):  # term += J^-T F
        fx, fy, fz = F
        for i in range(3):
            kx, ky, kz = Kr[i]
            T[name][i] = T[name][i] + (kx * fx + ky * fy + kz * fz)

    def put(name, F):  # term = J^-T F
        fx, fy, fz = F
        for i in range(3):
            kx, ky, kz = Kr[i]
            T[name][i] = kx * fx + ky * fy + kz * fz

    zero = 0.0 * l
    mb3 = 3.0 * k.m_b
    for i in range(3):  # bars, platform side: 3 m_b (a_p - g_vec) (eqs. 37-39)
        T["bars_gravity"][i] = T["bars_gravity"][i] + Kr[i][2] * (mb3 * g)
    if eb:
        add(
            "bars_inertia",
            (
                2.0 * k.m_b * ax + sbx * (k.m_b / 3.0),
                2.0 * k.m_b * ay + sby * (k.m_b / 3.0),
                2.0 * k.m_b * az + sbz * (k.m_b / 3.0),
            ),
        )
    else:
        add("bars_inertia", (mb3 * ax, mb3 * ay, mb3 * az))
    if pm:
        T["platform_gravity"] = [Kr[i][2] * (k.m_p * g) for i in range(3)]
        put("platform_inertia", (k.m_p * ax, k.m_p * ay, k.m_p * az))
    else:
        T["platform_gravity"] = [zero] * 3
        T["platform_inertia"] = [zero] * 3
    parts = None
    if rod or want_rod:
        parts = _rod(k, xp, x, y, z, vx, vy, vz, ax, ay, az, l, pp, pv, vv, pa, ri, rm)
    if rod:
        assert parts is not None
        put("rod_gravity", parts["F_gravity"])
        put("rod_inertia", parts["F_inertia"])
        put("rod_damping", parts["F_damping"])
    else:
        for name in ("rod_gravity", "rod_inertia", "rod_damping"):
            T[name] = [zero] * 3
    return T, parts


def _explain(params: Params, traj: Trajectory) -> None:
    """Raise the library's own error for the first sample the model could not take."""
    kinematics.trajectory_joints(params, traj)  # rod reach, reach of each leg, singular legs, with sample and time
    bad = ~(traj.p[:, 2] < 0)
    if bad.any():
        n = int(np.argmax(bad))
        raise ModelError(
            f"the paper's rod coordinates (system 2) need the platform below the base: z = {shown(traj.p[n, 2])} m "
            f"at sample {n} (t = {traj.t[n]:.6g} s)",
            "paper",
            n,
            float(traj.t[n]),
        )
    # the closed form met a sample at round-off from a leg's reach or singular pose, which the careful kinematics
    # takes: found sample by sample (an error path; the reference computes such a sample)
    kc = kinematics.leg_constants(params)
    for n, (x, y, z, vx, vy, vz, ax, ay, az) in enumerate(np.column_stack(_columns(traj)).tolist()):
        pp, pv, pa, vv = x * x + y * y + z * z, x * vx + y * vy + z * vz, x * ax + y * ay + z * az, vx * vx + vy * vy + vz * vz
        for i in range(3):
            try:
                kinematics.leg_motion(kc, kinematics.SCALAR, i, x, y, z, vx, vy, vz, ax, ay, az, pp, pv, pa, vv)
            except (kinematics.NoSolution, ValueError, ZeroDivisionError):
                raise ModelError(
                    f"the paper model cannot evaluate sample {n} (t = {traj.t[n]:.6g} s): leg {i + 1} is within round-off "
                    "of the edge of its reach or of its singular pose, where the paper's closed form (eqs. 6-14) has no "
                    "solution (the reference computes it)",
                    "paper",
                    n,
                    float(traj.t[n]),
                ) from None
    raise ModelError("the paper model cannot evaluate this trajectory", "paper")  # pragma: no cover


def _columns(traj: Trajectory):
    p, v, a = traj.p, traj.v, traj.a
    return p[:, 0], p[:, 1], p[:, 2], v[:, 0], v[:, 1], v[:, 2], a[:, 0], a[:, 1], a[:, 2]


def _evaluate(params: Params, traj: Trajectory, fix, rod: bool, want_rod: bool = False):
    """The terms as {name: (leg 1, leg 2, leg 3)} (floats for one sample, else (N,) arrays) and the rod's parts."""
    k = _consts(params)
    fix = as_fix(fix)
    limits.check_motion(traj)  # the reference refuses the same (kinematics.trajectory_joints)
    try:
        if traj.t.shape[0] == 1 and not want_rod:
            args = traj.p[0].tolist() + traj.v[0].tolist() + traj.a[0].tolist()
            return _core(k, _Scalar, *args, fix, rod)  # type: ignore[call-arg]  # mypy cannot count a list's *args
        with np.errstate(invalid="ignore", divide="ignore"):  # a bad sample is reported by name below
            return _core(k, _Array, *_columns(traj), fix, rod, want_rod)  # type: ignore[call-arg]  # (the same)
    except (_Bad, ValueError, ZeroDivisionError):
        _explain(params, traj)
        raise  # pragma: no cover


def _stack(n: int, cols) -> np.ndarray:
    if n == 1 and isinstance(cols[0], float):
        return np.array([cols], dtype=float)
    out = np.empty((n, 3))
    out[:, 0], out[:, 1], out[:, 2] = cols
    return out


# --------------------------------------------------------------------------------------------- public API
def terms(params: Params, traj: Trajectory, fix: Iterable[str] | str = frozenset(), rod: bool = True) -> TorqueTerms:
    """The specification's torque terms (each (N, 3) N·m) of the paper's model along ``traj``.

    ``fix``: switches of :data:`SWITCHES` (a set, or text for :func:`parse_fix`). ``rod=False`` is the paper's
    "traditional" model without the telescopic rod (eq. 39 alone): the rod terms are zero.
    Raises :class:`~deltarod.core.errors.UnreachableError` naming the first sample out of reach."""
    T, _ = _evaluate(params, traj, fix, rod)
    n = traj.t.shape[0]
    out = {name: _stack(n, cols) for name, cols in T.items()}
    require_finite("paper model torques", out, traj.t, traj.sample_text)
    return TorqueTerms(traj.t, out)


def torques(params: Params, traj: Trajectory, fix: Iterable[str] | str = frozenset(), rod: bool = True) -> np.ndarray:
    """Actuator torques (N, 3) N·m of the paper's model (eq. 40 with the specification's repairs); see :func:`terms`."""
    T, _ = _evaluate(params, traj, fix, rod)
    cols = [sum(T[name][i] for name in TERM_NAMES) for i in range(3)]
    tau = _stack(traj.t.shape[0], cols)
    require_finite("paper model torques", tau, traj.t, traj.sample_text)
    return tau


@dataclass(frozen=True)
class RodState:
    """The rod along a trajectory in the paper's model, each array (N, 3).

    ``phi1, dphi1, ddphi1``: Phi = (l, theta, phi) of system 1 (m, rad) and its rates (NaN on the z axis, where
    system 1 is singular); ``phi2, dphi2, ddphi2``: the same in system 2 (regular everywhere below the base).
    ``xi``: the generalized forces of eq. (32) (N, N·m, N·m) in system 2, ``xi = xi_gravity + xi_inertia +
    xi_damping``: what must act on the rod along (l, theta, phi) to move it so.
    ``F = J_t2^-T xi`` (eq. 33), N: the force the platform must exert on the rod at P (the rod pushes the
    platform with -F), with its parts ``F_gravity``, ``F_inertia``, ``F_damping``.
    ``tau = J^-T F`` (N·m): what the rod adds to the motor torques (rod_gravity + rod_inertia + rod_damping)."""

    fix: frozenset
    phi1: np.ndarray
    dphi1: np.ndarray
    ddphi1: np.ndarray
    phi2: np.ndarray
    dphi2: np.ndarray
    ddphi2: np.ndarray
    xi: np.ndarray
    xi_gravity: np.ndarray
    xi_inertia: np.ndarray
    xi_damping: np.ndarray
    F: np.ndarray
    F_gravity: np.ndarray
    F_inertia: np.ndarray
    F_damping: np.ndarray
    tau: np.ndarray


def rod_state(params: Params, traj: Trajectory, fix: Iterable[str] | str = frozenset()) -> RodState:
    """The rod's coordinates, rates, generalized forces and platform force along ``traj`` (see :class:`RodState`)."""
    fix = as_fix(fix)
    T, parts = _evaluate(params, traj, fix, True, want_rod=True)
    n = traj.t.shape[0]
    P = {key: _stack(n, val) for key, val in parts.items()}
    out = {name: _stack(n, T[name]) for name in ("rod_gravity", "rod_inertia", "rod_damping")}
    phi1, dphi1, ddphi1 = rodkin.rates_1(traj.p, traj.v, traj.a)
    require_finite("paper model rod state", {**P, **out}, traj.t, traj.sample_text)  # system 1 is NaN on its axis
    return RodState(
        fix,
        phi1,
        dphi1,
        ddphi1,
        P["phi2"],
        P["dphi2"],
        P["ddphi2"],
        P["xi_gravity"] + P["xi_inertia"] + P["xi_damping"],
        P["xi_gravity"],
        P["xi_inertia"],
        P["xi_damping"],
        P["F_gravity"] + P["F_inertia"] + P["F_damping"],
        P["F_gravity"],
        P["F_inertia"],
        P["F_damping"],
        out["rod_gravity"] + out["rod_inertia"] + out["rod_damping"],
    )


def lagrangian(params: Params, phi: np.ndarray, dphi: np.ndarray, fix: Iterable[str] | str = frozenset()) -> np.ndarray:
    """The rod's Lagrangian L = Gamma - E (eq. 31, J) at Phi (N, 3), dPhi (N, 3) of system 2, with the switches
    ``rod-inertia`` and ``rod-metric`` taken into account (for checks: xi is its Euler-Lagrange expression,
    plus the slide damping c_d dl)."""
    fix = as_fix(fix)
    phi, dphi = np.atleast_2d(np.asarray(phi, dtype=float)), np.atleast_2d(np.asarray(dphi, dtype=float))
    l, th, ph = phi.T
    dl, dth, dph = dphi.T
    p = params
    t1, t2 = np.tan(th), np.tan(ph)
    s = np.sqrt(1.0 + t1 * t1 + t2 * t2)
    if "rod-inertia" in fix:
        I2 = p.m_l2 * (l * l - l * p.l2 + p.l2**2 / 3)
    else:
        I2 = p.m_l2 * p.l2**2 / 3 + p.m_l2 * (l - p.l2) ** 2
    I = p.m_l1 * p.l1**2 / 3 + I2
    if "rod-metric" in fix:  # |dd/dt|^2 with d = (t1, t2, -1)/s: metric G of the unit sphere in (theta, phi)
        a1, a2 = 1.0 + t1 * t1, 1.0 + t2 * t2
        s4 = s**4
        w2 = (a1 * a1 * a2 * dth * dth - 2.0 * a1 * a2 * t1 * t2 * dth * dph + a2 * a2 * a1 * dph * dph) / s4
    else:
        w2 = dth * dth + dph * dph
    gamma = 0.5 * I * w2 + 0.5 * p.m_l2 * dl * dl
    E = -(p.m_l1 * p.l1 / 2 + p.m_l2 * (l - p.l2 / 2)) * p.g / s
    return gamma - E
