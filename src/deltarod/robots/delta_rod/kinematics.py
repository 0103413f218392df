"""Delta kinematics, vectorized over N samples: inverse (eqs. 6-14), forward (eq. 1), the Jacobian J_r
(eq. 18) and joint rates and accelerations.

Two arithmetic layouts of the same equations: the vectorized one (:func:`joint_motion`, arrays of legs,
with errors that name the sample and leg) and :func:`leg_motion`, one leg in scalar arithmetic that runs on
(N,) arrays or on Python floats (:data:`ARRAY`, :data:`SCALAR`), which keeps a one-sample call cheap (the
paper model's path); they agree to round-off (tests/test_kinematics.py).

Conventions (docs/specification.md): ``A_i = R u_i``; ``B_i = A_i + a (cos theta_i u_i - sin theta_i e_z)``;
``C_i = P + r u_i``; ``|B_i - C_i| = b``. Arrays of legs put the leg on axis -2: (N, 3 legs, 3 xyz).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from ...core import limits
from ...core.errors import DeltarodError, UnreachableError, number, require_finite, shown
from ...core.params import Params

EZ = np.array([0.0, 0.0, 1.0])


def leg_axes(params: Params) -> tuple[np.ndarray, np.ndarray]:
    """Radial ``u`` (3 legs, 3) and motor-axis ``v`` (3 legs, 3) unit vectors."""
    al = np.asarray(params.alpha)
    c, s, z = np.cos(al), np.sin(al), np.zeros(3)
    return np.column_stack([c, s, z]), np.column_stack([-s, c, z])


def _where(t: np.ndarray | None, i: int) -> str:
    return f" (t = {t[i]:.6g} s)" if t is not None else ""


def _as_points(p: np.ndarray) -> np.ndarray:
    p = np.asarray(p, dtype=float)
    if p.ndim == 1:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 3:
        raise DeltarodError(f"platform positions must have shape (N, 3), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise DeltarodError(f"platform position is not finite at sample {int(np.argwhere(~np.isfinite(p))[0, 0])}")
    return p


def inverse_kinematics(params: Params, p: np.ndarray, t: np.ndarray | None = None) -> np.ndarray:
    """Actuated angles theta (N, 3) rad for platform positions ``p`` (N, 3) m, elbow-out branch.

    Raises :class:`UnreachableError` naming the first sample (and its time, when ``t`` is given) and leg
    where no real solution exists.
    """
    p = _as_points(p)
    u, v = leg_axes(params)
    a, b = params.a, params.b
    d = p[:, None, :] + (params.r - params.R) * u  # C_i - A_i, eq. (6): P in leg i's frame U_i V_i W_i
    pu = np.einsum("nij,ij->ni", d, u)
    pw = d[..., 2]
    # |B_i - C_i|^2 = b^2 as E cos(theta) + F sin(theta) = G (eqs. 7-11, closed again: see docs/paper-errata.md)
    E = 2.0 * a * pu
    F = -2.0 * a * pw
    G = a * a + np.einsum("nij,nij->ni", d, d) - b * b
    disc = E * E + F * F - G * G
    bad = ~(disc >= 0.0)
    if bad.any():
        n, leg = (int(x) for x in np.argwhere(bad)[0])
        raise _leg_error(params, p, n, leg, t)
    # eq. (12) with h = tan(theta/2) (eq. 13): (G + E) h^2 - 2 F h + (G - E) = 0 ; its elbow-out root,
    # h = (F - sqrt(disc)) / (G + E), written in the rationalized form that never divides by 0 (eq. 14).
    return 2.0 * np.arctan2(G - E, F + np.sqrt(disc))


def elbows(params: Params, theta: np.ndarray) -> np.ndarray:
    """Elbow points B_i (N, 3, 3) m for angles theta (N, 3) rad."""
    u, _ = leg_axes(params)
    theta = np.asarray(theta, dtype=float).reshape(-1, 3)
    c, s = np.cos(theta)[..., None], np.sin(theta)[..., None]
    return params.R * u + params.a * (c * u - s * EZ)


def forward_kinematics(params: Params, theta: np.ndarray) -> np.ndarray:
    """Platform positions P (N, 3) m for angles theta (N, 3) rad: eq. (1), the three spheres of radius b
    centred at B_i - r u_i, on the branch below the base (the lower intersection)."""
    theta = np.asarray(theta, dtype=float).reshape(-1, 3)
    if not np.all(np.isfinite(theta)):
        raise DeltarodError(f"joint angles are not finite at sample {int(np.argwhere(~np.isfinite(theta))[0, 0])}")
    u, _ = leg_axes(params)
    c = elbows(params, theta) - params.r * u
    c1, c2, c3 = c[:, 0], c[:, 1], c[:, 2]
    d12 = c2 - c1
    d = np.linalg.norm(d12, axis=1)
    ex = d12 / d[:, None]
    d13 = c3 - c1
    i = np.einsum("nk,nk->n", ex, d13)
    ey = d13 - i[:, None] * ex
    j = np.linalg.norm(ey, axis=1)
    ey /= j[:, None]
    ez = np.cross(ex, ey)
    x = d / 2.0  # equal radii
    y = (i * i + j * j) / (2.0 * j) - i * x / j
    z2 = params.b**2 - x * x - y * y
    bad = ~(z2 >= 0)
    if bad.any():
        n = int(np.argmax(bad))
        raise UnreachableError(
            f"joint angles {tuple(np.round(theta[n], 6).tolist())} rad at sample {n}: the three legs do not meet", n
        )
    z = np.sqrt(z2)
    base = c1 + x[:, None] * ex + y[:, None] * ey
    pa, pb = base + z[:, None] * ez, base - z[:, None] * ez
    p = np.where((pa[:, 2] < pb[:, 2])[:, None], pa, pb)
    # one Newton step on |P - c_i|^2 = b^2 polishes the closed form to round-off
    r = p[:, None, :] - c
    f = np.einsum("nik,nik->ni", r, r) - params.b**2
    return p - np.linalg.solve(2.0 * r, f[..., None])[..., 0]


@dataclass(frozen=True)
class LegGeometry:
    """Per-sample leg vectors, each (N, 3 legs, 3): bar vector ``s = C_i - B_i``, ``dB = dB_i/dtheta_i``,
    ``ddB = d²B_i/dtheta_i²``; and ``st = s·dB`` (N, 3)."""

    s: np.ndarray
    dB: np.ndarray
    ddB: np.ndarray
    st: np.ndarray


def leg_geometry(params: Params, p: np.ndarray, theta: np.ndarray, t: np.ndarray | None = None) -> LegGeometry:
    """The vectors that the Jacobian and the rate equations use; raises at a singular (stretched or
    folded) leg, naming the sample."""
    u, _ = leg_axes(params)
    c, s_ = np.cos(theta)[..., None], np.sin(theta)[..., None]
    B = params.R * u + params.a * (c * u - s_ * EZ)
    s = p[:, None, :] + params.r * u - B
    dB = params.a * (-s_ * u - c * EZ)
    ddB = -params.a * (c * u - s_ * EZ)
    st = np.einsum("nik,nik->ni", s, dB)
    small = np.abs(st) < 1e-9 * params.a * params.b
    if small.any():
        n, leg = (int(x) for x in np.argwhere(small)[0])
        raise UnreachableError(
            f"leg {leg + 1} is singular (upper arm in line with its bars) at sample {n}{_where(t, n)}",
            n,
            None if t is None else float(t[n]),
            leg + 1,
        )
    return LegGeometry(s, dB, ddB, st)


def jacobian(params: Params, p: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """J_r (N, 3, 3) with dtheta = J_r v (eq. 18: J_r = J_b^-1 J_a M, row i = s_i^T / (s_i · dB_i/dtheta_i))."""
    g = leg_geometry(params, _as_points(p), np.asarray(theta, dtype=float).reshape(-1, 3))
    return g.s / g.st[..., None]


@dataclass(frozen=True)
class JointMotion:
    """Actuated joints along a trajectory: ``theta`` (N, 3) rad, ``dtheta`` (N, 3) rad/s, ``ddtheta`` (N, 3) rad/s²,
    with the Jacobian ``J`` (N, 3, 3) (dtheta = J v) and the leg vectors ``legs``."""

    theta: np.ndarray
    dtheta: np.ndarray
    ddtheta: np.ndarray
    J: np.ndarray
    legs: LegGeometry


def joint_motion(params: Params, p: np.ndarray, v: np.ndarray, a: np.ndarray, t: np.ndarray | None = None) -> JointMotion:
    """Joint angles, rates and accelerations from the platform's position (N, 3) m, velocity (N, 3) m/s and
    acceleration (N, 3) m/s²."""
    p = _as_points(p)
    v = np.asarray(v, dtype=float).reshape(p.shape)
    a = np.asarray(a, dtype=float).reshape(p.shape)
    theta = inverse_kinematics(params, p, t)
    g = leg_geometry(params, p, theta, t)
    J = g.s / g.st[..., None]
    dtheta = np.einsum("nij,nj->ni", J, v)  # eq. (18)
    # d/dt of s·(v - dB dtheta) = 0:  |w|^2 + s·a - (s·ddB) dtheta^2 - (s·dB) ddtheta = 0, w = v - dB dtheta
    w = v[:, None, :] - g.dB * dtheta[..., None]
    ddtheta = (
        np.einsum("nik,nik->ni", w, w) + np.einsum("nik,nk->ni", g.s, a) - np.einsum("nik,nik->ni", g.s, g.ddB) * dtheta**2
    ) / g.st
    check_elbows(params, dtheta, ddtheta, t)
    return JointMotion(theta, dtheta, ddtheta, J, g)


def _too_fast(a: float, dth, ddth, sqrt=np.sqrt):
    """Where an elbow (the upper arm's tip, ``a`` m from its motor) moves faster than
    :data:`~deltarod.core.limits.MAX_ELBOW_SPEED` or accelerates (tangentially ``a ddtheta``, towards the motor
    ``a dtheta²``) beyond :data:`~deltarod.core.limits.MAX_ELBOW_ACCELERATION`: a bool, or an array of them like
    ``dth`` (NaN is not: it is an error of its own); ``sqrt`` of the namespace. The one test of the fast path and of
    :func:`check_elbows`."""
    return (a * abs(dth) > limits.MAX_ELBOW_SPEED) | (a * sqrt(ddth * ddth + dth**4) > limits.MAX_ELBOW_ACCELERATION)


def check_elbows(params: Params, dtheta: np.ndarray, ddtheta: np.ndarray, t: np.ndarray | None = None) -> None:
    """Refuse a motion that drives an elbow beyond :data:`~deltarod.core.limits.MAX_ELBOW_SPEED` or
    :data:`~deltarod.core.limits.MAX_ELBOW_ACCELERATION`, naming the first sample and leg: near a singular leg (its
    upper arm nearly in line with its bars) a platform moving within its bounds turns the motor without bound
    (``dtheta = s·v / (s·dB/dtheta)``), and the torques (as dtheta²) mean nothing. ``dtheta``, ``ddtheta`` (N, 3)."""
    bad = _too_fast(params.a, dtheta, ddtheta)
    if not bad.any():
        return
    n, leg = (int(x) for x in np.argwhere(bad)[0])
    a = params.a
    speed, acc = a * abs(dtheta[n, leg]), a * math.sqrt(ddtheta[n, leg] ** 2 + dtheta[n, leg] ** 4)
    vmax, amax = number(limits.MAX_ELBOW_SPEED), number(limits.MAX_ELBOW_ACCELERATION)
    what = (
        f"its elbow moving at {shown(float(speed))} m/s (more than {vmax} m/s)"
        if speed > limits.MAX_ELBOW_SPEED
        else f"its elbow accelerating at {shown(float(acc))} m/s² (more than {amax} m/s²)"
    )
    why = (
        f"leg {leg + 1} would turn its motor at {shown(float(dtheta[n, leg]))} rad/s, {what}, ten times the platform's "
        "bounds: the pose is too near the leg's singular pose (upper arm in line with its bars) for this motion"
    )
    raise UnreachableError(f"{why} at sample {n}{_where(t, n)}", n, None if t is None else float(t[n]), leg + 1, why=why)


def platform_motion(
    params: Params, theta: np.ndarray, dtheta: np.ndarray, ddtheta: np.ndarray, t: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The inverse of :func:`joint_motion`: platform position (N, 3) m by forward kinematics (eq. 1), velocity
    v = J_r^-1 dtheta (N, 3) m/s (eq. 18) and acceleration (N, 3) m/s² from the same rate equation,
    ``s_i · a = (s_i·dB_i) ddtheta_i - |v - dB_i dtheta_i|² + (s_i·ddB_i) dtheta_i²``."""
    theta = np.asarray(theta, dtype=float).reshape(-1, 3)
    dtheta = np.asarray(dtheta, dtype=float).reshape(theta.shape)
    ddtheta = np.asarray(ddtheta, dtype=float).reshape(theta.shape)
    p = forward_kinematics(params, theta)
    g = leg_geometry(params, p, theta, t)
    v = np.linalg.solve(g.s / g.st[..., None], dtheta[..., None])[..., 0]
    w = v[:, None, :] - g.dB * dtheta[..., None]
    rhs = g.st * ddtheta - np.einsum("nik,nik->ni", w, w) + np.einsum("nik,nik->ni", g.s, g.ddB) * dtheta**2
    return p, v, np.linalg.solve(g.s, rhs[..., None])[..., 0]


def trajectory_joints(params: Params, traj) -> JointMotion:
    """:func:`joint_motion` along a :class:`~deltarod.core.trajectories.Trajectory`, after :func:`check_reach` (errors
    name the sample, its time, the leg or the rod, and how far out of reach)."""
    limits.check_motion(traj)  # times, speeds, accelerations, below the base: as the paper model
    check_reach(params, traj.p, traj.t)
    jm = joint_motion(params, traj.p, traj.v, traj.a, traj.t)
    require_finite("joint motion", {"theta": jm.theta, "dtheta": jm.dtheta, "ddtheta": jm.ddtheta}, traj.t, traj.sample_text)
    return jm


# ------------------------------------------------------------------------------ one leg in scalar arithmetic
class _ScalarMath:
    """Scalar namespace: one sample as Python floats."""

    sqrt, atan2, cos, sin = math.sqrt, math.atan2, math.cos, math.sin

    @staticmethod
    def sign(x: float) -> float:
        return float((x > 0) - (x < 0))

    @staticmethod
    def all(c) -> bool:
        return bool(c)

    @staticmethod
    def any(c) -> bool:
        return bool(c)


class _ArrayMath:
    """Array namespace: N samples as (N,) numpy arrays."""

    sqrt, atan2, cos, sin, sign = np.sqrt, np.arctan2, np.cos, np.sin, np.sign

    @staticmethod
    def all(c) -> bool:
        return bool(np.all(c))

    @staticmethod
    def any(c) -> bool:
        return bool(np.any(c))


#: The math of :func:`leg_motion` on Python floats (one sample).
SCALAR = _ScalarMath
#: The math of :func:`leg_motion` on (N,) numpy arrays.
ARRAY = _ArrayMath


class NoSolution(Exception):
    """Raised by :func:`leg_motion` where a sample is out of the leg's reach or the leg is singular; it carries
    nothing: the caller words the error with :func:`trajectory_joints` (sample, time, leg, how far). Also raised where
    an elbow would move beyond the bounds of any motion (:func:`check_elbows`)."""


@dataclass(frozen=True)
class LegConstants:
    """The geometry :func:`leg_motion` uses: a, a², r - R (m, m², m), ``G0 = a² + (r - R)² - b²`` (m²), the
    singular-leg threshold ``1e-9 a b`` (m²) of :func:`leg_geometry`, and the legs' radial unit vectors (x, y)."""

    a: float
    a2: float
    rR: float
    G0: float
    st_tol: float
    ux: tuple[float, float, float]
    uy: tuple[float, float, float]


@functools.lru_cache(maxsize=64)
def leg_constants(params: Params) -> LegConstants:
    """:class:`LegConstants` of ``params`` (cached)."""
    al = [math.radians(x) for x in params.alpha_deg]
    a, b, rR = params.a, params.b, params.r - params.R
    c, sn = [math.cos(x) for x in al], [math.sin(x) for x in al]
    return LegConstants(a, a * a, rR, a**2 + rR**2 - b**2, 1e-9 * a * b, (c[0], c[1], c[2]), (sn[0], sn[1], sn[2]))


class LegMotion(NamedTuple):
    """One leg at each sample (floats or (N,) arrays): ``theta`` rad, its ``cos`` and ``sin``, ``st = s·dB/dtheta``
    (m²), ``dtheta`` rad/s, ``ddtheta`` rad/s², the bar vector ``s = C_i - B_i`` (x, y, z) m, ``kk = r - R -
    a cos theta`` m, and the platform's velocity ``uv`` (m/s) and acceleration ``ua`` (m/s²) along u_i."""

    theta: Any
    cos: Any
    sin: Any
    st: Any
    dtheta: Any
    ddtheta: Any
    s: tuple[Any, Any, Any]
    kk: Any
    uv: Any
    ua: Any


def leg_motion(k: LegConstants, xp, i: int | None, x, y, z, vx, vy, vz, ax, ay, az, pp, pv, pa, vv) -> LegMotion:
    """Leg ``i`` (0-based) at platform position (x, y, z) m, velocity (vx, vy, vz) m/s, acceleration
    (ax, ay, az) m/s², with ``pp = |P|²``, ``pv = P·v``, ``pa = P·a``, ``vv = |v|²``: the inverse kinematics
    (eqs. 6-14, the loop closed again: docs/paper-errata.md), dtheta = J_r v (eq. 18) and ddtheta, as
    :func:`joint_motion` computes them. ``xp`` is :data:`SCALAR` or :data:`ARRAY`; with :data:`ARRAY` and ``i``
    None, the three legs at once, each result (3, N) (legs on axis 0; the inputs (N,) arrays). Raises
    :class:`NoSolution` out of reach or at a singular leg."""
    a = k.a
    ux: Any
    uy: Any
    if i is None:
        ux, uy = np.array(k.ux)[:, None], np.array(k.uy)[:, None]
    else:
        ux, uy = k.ux[i], k.uy[i]
    # inverse kinematics: E cos + F sin = G, solved in tan(theta/2)
    pu0 = x * ux + y * uy
    pu = pu0 + k.rR  # eq. (6): P in leg i's frame
    E = 2.0 * a * pu
    Fk = -2.0 * a * z
    G = k.G0 + pp + 2.0 * k.rR * pu0
    disc = E * E + Fk * Fk - G * G
    if not xp.all(disc >= 0.0):
        raise NoSolution
    th = 2.0 * xp.atan2(G - E, Fk + xp.sqrt(disc))  # eqs. (13)-(14), elbow out
    c, sn = xp.cos(th), xp.sin(th)
    st = -a * (sn * pu + c * z)  # s_i . dB_i/dtheta_i, s_i = C_i - B_i
    if not xp.all(abs(st) >= k.st_tol):
        raise NoSolution
    kk = k.rR - a * c
    uv = vx * ux + vy * uy
    ua = ax * ux + ay * uy
    dth = (pv + kk * uv + a * sn * vz) / st  # eq. (18): dtheta = J_r v, row i = s_i^T / (s_i . dB_i)
    dBv = -a * (sn * uv + c * vz)
    w2 = vv - 2.0 * dth * dBv + k.a2 * dth * dth  # |ds/dt|^2
    sddB = -a * (c * pu - sn * z - a)
    ddth = (w2 + pa + kk * ua + a * sn * az - sddB * dth * dth) / st
    if xp.any(_too_fast(a, dth, ddth, xp.sqrt)):
        raise NoSolution
    return LegMotion(th, c, sn, st, dth, ddth, (x + kk * ux, y + kk * uy, z + a * sn), kk, uv, ua)


# ------------------------------------------------------------------------------------------- reach
def rod_limits(params: Params) -> tuple[float, float]:
    """The rod lengths the telescopic rod can take, m: ``(max(l1, l2), l1 + l2)``.

    The outer tube (l1) hangs from O, the inner one (l2) slides in it and ends at P, so along the rod the outer
    tube spans [0, l1] and the inner one [l - l2, l]. They stay joined while l - l2 <= l1 (l <= l1 + l2); the
    outer tube does not pass through the platform while l1 <= l, and the inner one does not come out above O
    while l - l2 >= 0 (l >= l2)."""
    return max(params.l1, params.l2), params.l1 + params.l2


def leg_clearance(params: Params, p: np.ndarray) -> np.ndarray:
    """Signed distance (N, 3 legs) m from platform positions ``p`` (N, 3) to the boundary of each leg's reach:
    positive inside, negative outside (then how far the platform is out of that leg's reach).

    The elbow B_i runs on the circle of radius a about A_i in the plane (u_i, e_z); the leg reaches P when the
    platform joint C_i is at distance b from some point of it: ``d_min <= b <= d_max`` with
    ``d_min, d_max = sqrt((rho -+ a)² + c_v²)`` (rho: C_i's distance from A_i in that plane, c_v: its offset
    along v_i), the same condition as the inverse kinematics' discriminant ``>= 0``. Both are 1-Lipschitz in
    C_i and grow or shrink at rate 1 along the right line, so ``min(b - d_min, d_max - b)`` is the exact
    Euclidean distance to the boundary, where the leg is singular (arm in line with its bars)."""
    p = _as_points(p)
    u, _ = leg_axes(params)
    ux, uy, rR = u[:, :1], u[:, 1:2], params.r - params.R
    x, y = p[:, 0] + rR * ux, p[:, 1] + rR * uy  # C_i - A_i (x, y), each (3 legs, N); its z is P's
    rho = np.hypot(x * ux + y * uy, p[:, 2])
    cv = y * ux - x * uy  # along v_i = (-uy, ux, 0)
    return np.minimum(params.b - np.hypot(rho - params.a, cv), np.hypot(rho + params.a, cv) - params.b).T


def rod_clearance(params: Params, p: np.ndarray) -> np.ndarray:
    """Signed distance (N,) m from |P| to the rod's limits :func:`rod_limits` (positive inside): the exact
    Euclidean distance to the boundary of the spherical shell the rod can reach."""
    lo, hi = rod_limits(params)
    length = np.linalg.norm(_as_points(p), axis=1)
    return np.minimum(length - lo, hi - length)


def clearance(params: Params, p: np.ndarray) -> np.ndarray:
    """Signed distance (N,) m of each platform position to the boundary of the robot's reachable set (every leg
    and the rod; the smallest of :func:`leg_clearance` and :func:`rod_clearance`): negative out of reach."""
    return np.minimum(leg_clearance(params, p).min(axis=1), rod_clearance(params, p))


def _leg_error(params: Params, p: np.ndarray, n: int, leg: int, t: np.ndarray | None) -> UnreachableError:
    """The error for sample ``n`` out of reach of leg ``leg`` (0-based), with how far and why."""
    u, v = leg_axes(params)
    d = p[n] + (params.r - params.R) * u[leg]
    rho, cv = math.hypot(float(d @ u[leg]), float(d[2])), float(d @ v[leg])
    near, far = math.hypot(rho - params.a, cv), math.hypot(rho + params.a, cv)
    b = params.b
    if near - b >= b - far:
        dist = near - b
        why = (
            f"out of reach of leg {leg + 1} by {dist:.3g} m: its platform joint is {near:.6g} m from the nearest "
            f"elbow position, farther than the bars' length b = {b:.6g} m"
        )
    else:
        dist = b - far
        why = (
            f"out of reach of leg {leg + 1} by {dist:.3g} m: its platform joint is only {far:.6g} m from the "
            f"farthest elbow position, nearer than the bars' length b = {b:.6g} m"
        )
    return UnreachableError(
        f"platform position {tuple(np.round(p[n], 6).tolist())} m at sample {n}{_where(t, n)} is {why}",
        n,
        None if t is None else float(t[n]),
        leg + 1,
        max(dist, 0.0),
        f"leg {leg + 1}",
        why,
    )


def _rod_error(params: Params, p: np.ndarray, n: int, t: np.ndarray | None) -> UnreachableError:
    lo, hi = rod_limits(params)
    length = float(np.linalg.norm(p[n]))
    if length > hi:
        dist = length - hi
        why = (
            f"|P| = {length:.6g} m is longer than the rod fully extended, l1 + l2 = {hi:.6g} m, by {dist:.3g} m "
            "(the two tubes would come apart)"
        )
        head = "the telescopic rod cannot reach the platform"
    else:
        dist = lo - length
        tube = (
            "the outer tube (l1) would pass through the platform"
            if params.l1 >= params.l2
            else "the inner tube (l2) would come out of the top of the outer one, above O"
        )
        why = f"|P| = {length:.6g} m is shorter than the longer tube, max(l1, l2) = {lo:.6g} m, by {dist:.3g} m ({tube})"
        head = "the telescopic rod cannot follow the platform"
    return UnreachableError(
        f"{head} at sample {n}{_where(t, n)}: {why}", n, None if t is None else float(t[n]), None, dist, "rod", f"{head}: {why}"
    )


def check_reach(params: Params, p: np.ndarray, t: np.ndarray | None = None) -> None:
    """Raise :class:`UnreachableError` at the first platform position (N, 3) m that a leg or the rod cannot
    reach (see :func:`leg_clearance`, :func:`rod_limits`), naming the sample (and its time, given ``t``), the
    part farthest out of reach there, and by how much (m)."""
    p = _as_points(p)
    legs, rod = leg_clearance(params, p), rod_clearance(params, p)
    bad = ~(np.minimum(legs.min(axis=1), rod) >= 0.0)
    if not bad.any():
        return
    n = int(np.argmax(bad))
    if rod[n] <= legs[n].min():
        raise _rod_error(params, p, n, t)
    raise _leg_error(params, p, n, int(np.argmin(legs[n])), t)


def check_rod_reach(params: Params, p: np.ndarray, t: np.ndarray | None = None) -> None:
    """Raise when the telescopic rod cannot follow P: |P| outside [max(l1, l2), l1 + l2] (:func:`rod_limits`)."""
    p = _as_points(p)
    bad = ~(rod_clearance(params, p) >= 0.0)
    if bad.any():
        raise _rod_error(params, p, int(np.argmax(bad)), t)
