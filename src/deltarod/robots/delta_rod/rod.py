"""Kinematics of the telescopic rod (Zhang et al. 2022, Sections 2.2.2, 2.3 B and 2.4 B), vectorized.

The rod joins O to the platform centre P = (x, y, z) (base frame, z up, z < 0 in the workspace). Its
state is described by the paper's "axis variables" Phi = (l, theta, phi) in one of two coordinate systems:

* **system 1** (eqs. 3, 15, Figure 4): ``l = |P|``, ``theta`` the angle between the rod and the *negative*
  z axis, ``phi = atan2(y, x)`` the azimuth of the rod's projection on the XY plane::

      x = l sin(theta) cos(phi),  y = l sin(theta) sin(phi),  z = -l cos(theta)

  This is the paper's definition in words; the printed eq. (3) writes ``z = l cos(theta)`` (theta then
  measured from +z, about pi in the workspace): see :func:`forward_1_printed` and docs/paper-errata.md.
  System 1 is singular on the z axis (theta = 0: phi undefined, ``det J_t1 = -l^2 sin(theta) = 0``).

* **system 2** (eqs. 4, 5, 16, Figure 5): ``l = |P|``, ``theta = -arctan(x/z)`` the angle of the rod's
  projection on the XZ plane from -z, ``phi = -arctan(y/z)`` that of its projection on the YZ plane::

      x = l tan(theta) / s,  y = l tan(phi) / s,  z = -l / s,   s = sqrt(1 + tan^2 theta + tan^2 phi)

  (the printed eq. (5) is wrong on two counts: :func:`forward_2_printed`). System 2 is regular for
  every rod below the base (|theta|, |phi| < pi/2, l > 0).

Shapes: points, velocities, accelerations and Phi are (N, 3) (a single (3,) is taken as N = 1);
Jacobians are (N, 3, 3) with ``J[n, i, k] = dP_i / dPhi_k``. Units: m, rad, s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...core.errors import DeltarodError, shown


def _rows(x: np.ndarray, what: str = "points") -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2 or x.shape[1] != 3:
        raise DeltarodError(f"{what} must have shape (N, 3), got {x.shape}")
    return x


def _below(p: np.ndarray) -> None:
    if not np.all(p[:, 2] < 0):
        n = int(np.argmax(~(p[:, 2] < 0)))
        raise DeltarodError(
            f"system 2 of the rod needs the platform below the base (z < 0); z = {shown(p[n, 2])} m at sample {n}"
        )


# ---------------------------------------------------------------------------------------------------- system 1
def forward_1(phi: np.ndarray) -> np.ndarray:
    """P (N, 3) m from system 1's Phi = (l, theta, phi) (N, 3); theta from -z (eq. 3 with z = -l cos theta)."""
    phi = _rows(phi, "Phi")
    l, th, ph = phi.T
    st = np.sin(th)
    return np.column_stack([l * st * np.cos(ph), l * st * np.sin(ph), -l * np.cos(th)])


def inverse_1(p: np.ndarray) -> np.ndarray:
    """System 1's Phi = (l, theta, phi) (N, 3) from P (N, 3): the inverse of :func:`forward_1` (eq. 15, repaired).

    ``theta = atan2(sqrt(x^2 + y^2), -z)`` in [0, pi]; ``phi = atan2(y, x)`` in (-pi, pi], 0 on the z axis,
    where it is undefined (the singularity)."""
    p = _rows(p)
    x, y, z = p.T
    rho = np.hypot(x, y)
    return np.column_stack([np.sqrt(x * x + y * y + z * z), np.arctan2(rho, -z), np.arctan2(y, x)])


def forward_1_printed(phi: np.ndarray) -> np.ndarray:
    """Eq. (3) as printed: x = l sin(theta) cos(phi), y = l sin(theta) sin(phi), z = l cos(theta)."""
    phi = _rows(phi, "Phi")
    l, th, ph = phi.T
    st = np.sin(th)
    return np.column_stack([l * st * np.cos(ph), l * st * np.sin(ph), l * np.cos(th)])


def inverse_1_printed(p: np.ndarray) -> np.ndarray:
    """Eq. (15) as printed: phi = atan2(y, x), theta = atan2(y, z sin(phi)), l = z / cos(theta).

    It inverts the printed eq. (3) away from y = 0, but with l < 0 wherever y < 0, a jump of theta by
    about pi and of l's sign where y changes sign, and a wrong point at y = 0 exactly (atan2(0, -0) = pi
    whatever x is): the "big mutation" of the paper's Figure 6b along ``line``."""
    p = _rows(p)
    x, y, z = p.T
    ph = np.arctan2(y, x)
    th = np.arctan2(y, z * np.sin(ph))
    return np.column_stack([z / np.cos(th), th, ph])


def jacobian_t1(phi: np.ndarray) -> np.ndarray:
    """J_t1 = dP/dPhi (N, 3, 3) of system 1 (:func:`forward_1`), so that v = J_t1 dPhi/dt (eq. 20).

    Rows (eq. 19 with z = -l cos theta)::

        [ sin th cos ph,  l cos th cos ph,  -l sin th sin ph ]
        [ sin th sin ph,  l cos th sin ph,   l sin th cos ph ]
        [ -cos th,        l sin th,          0               ]
    """
    phi = _rows(phi, "Phi")
    l, th, ph = phi.T
    st, ct, sp, cp = np.sin(th), np.cos(th), np.sin(ph), np.cos(ph)
    J = np.empty((phi.shape[0], 3, 3))
    J[:, 0] = np.column_stack([st * cp, l * ct * cp, -l * st * sp])
    J[:, 1] = np.column_stack([st * sp, l * ct * sp, l * st * cp])
    J[:, 2] = np.column_stack([-ct, l * st, np.zeros_like(l)])
    return J


def jacobian_t1_printed(phi: np.ndarray) -> np.ndarray:
    """Eq. (20)'s J_t1 as printed (N, 3, 3), for the printed eq. (3) (z = l cos theta).

    It is eq. (19) in matrix form except the (1, 3) entry, printed ``+l sin th sin ph`` where eq. (19)
    (and the derivative of eq. 3) gives ``-l sin th sin ph``."""
    phi = _rows(phi, "Phi")
    l, th, ph = phi.T
    st, ct, sp, cp = np.sin(th), np.cos(th), np.sin(ph), np.cos(ph)
    J = np.empty((phi.shape[0], 3, 3))
    J[:, 0] = np.column_stack([st * cp, l * ct * cp, l * st * sp])  # (1,3): sign error, eq. (19) has -
    J[:, 1] = np.column_stack([st * sp, l * ct * sp, l * st * cp])
    J[:, 2] = np.column_stack([ct, -l * st, np.zeros_like(l)])
    return J


def det_jacobian_t1(phi: np.ndarray) -> np.ndarray:
    """det J_t1 (N,) = -l^2 sin(theta) (eq. 22): zero on the z axis (theta = 0) and at l = 0.
    (For the printed eq. 3, whose theta is measured from +z: +l^2 sin(theta), zero at theta = 0 and pi.)"""
    phi = _rows(phi, "Phi")
    return -(phi[:, 0] ** 2) * np.sin(phi[:, 1])


def rates_1(p: np.ndarray, v: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """System 1's Phi, dPhi/dt and d2Phi/dt2, each (N, 3), from P (m), v (m/s), a (m/s^2), each (N, 3).

    dPhi = J_t1^-1 v written out (rho = sqrt(x^2 + y^2))::

        dl = P.v / l,   dtheta = (rho dz - z drho) / l^2,   dphi = (x dy - y dx) / rho^2,
        drho = (x dx + y dy) / rho,

    and their time derivatives. On the z axis (rho = 0) the rates are NaN: system 1 is singular there."""
    p, v, a = _rows(p), _rows(v, "velocities"), _rows(a, "accelerations")
    x, y, z = p.T
    vx, vy, vz = v.T
    ax, ay, az = a.T
    phi = inverse_1(p)
    l = phi[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = np.hypot(x, y)
        dl = (x * vx + y * vy + z * vz) / l
        ddl = (vx * vx + vy * vy + vz * vz + x * ax + y * ay + z * az - dl * dl) / l
        drho = (x * vx + y * vy) / rho
        ddrho = (vx * vx + vy * vy + x * ax + y * ay - drho * drho) / rho
        dth = (rho * vz - z * drho) / l**2
        ddth = (rho * az - z * ddrho) / l**2 - 2.0 * dth * dl / l
        dph = (x * vy - y * vx) / rho**2
        ddph = (x * ay - y * ax) / rho**2 - 2.0 * dph * drho / rho
        axis = rho == 0
        for arr in (drho, ddrho, dth, ddth, dph, ddph):
            arr[axis] = np.nan
    return phi, np.column_stack([dl, dth, dph]), np.column_stack([ddl, ddth, ddph])


# ---------------------------------------------------------------------------------------------------- system 2
def forward_2(phi: np.ndarray) -> np.ndarray:
    """P (N, 3) m from system 2's Phi = (l, theta, phi) (N, 3): the inverse of eq. (16).

    From eq. (4), tan(theta) = -x/z and tan(phi) = -y/z, so x = -z tan(theta), y = -z tan(phi), and
    l^2 = z^2 (1 + tan^2 theta + tan^2 phi) gives z = -l / sqrt(1 + tan^2 theta + tan^2 phi) below the base."""
    phi = _rows(phi, "Phi")
    l, th, ph = phi.T
    t1, t2 = np.tan(th), np.tan(ph)
    z = -l / np.sqrt(1.0 + t1 * t1 + t2 * t2)
    return np.column_stack([-z * t1, -z * t2, z])


def inverse_2(p: np.ndarray) -> np.ndarray:
    """System 2's Phi (N, 3) from P (N, 3), eqs. (4) and (16): l = |P|, theta = -arctan(x/z),
    phi = -arctan(y/z), computed as atan2(x, -z), atan2(y, -z) (equal for z < 0, never 0/0)."""
    p = _rows(p)
    _below(p)
    x, y, z = p.T
    return np.column_stack([np.sqrt(x * x + y * y + z * z), np.arctan2(x, -z), np.arctan2(y, -z)])


def forward_2_printed(phi: np.ndarray) -> np.ndarray:
    """Eq. (5) as printed: x = z tan(theta), y = z tan(phi), z = l^2 / (1 + tan^2 theta + tan^2 phi).

    Not the inverse of eq. (4): z has the wrong sign and the wrong dimension (m^2), x and y the wrong sign."""
    phi = _rows(phi, "Phi")
    l, th, ph = phi.T
    t1, t2 = np.tan(th), np.tan(ph)
    z = l**2 / (1.0 + t1 * t1 + t2 * t2)
    return np.column_stack([z * t1, z * t2, z])


def jacobian_t2(phi: np.ndarray) -> np.ndarray:
    """J_t2 = dP/dPhi (N, 3, 3) of system 2 (:func:`forward_2`): v = J_t2 dPhi/dt (eq. 21, repaired per the specification).

    With t1 = tan(theta), t2 = tan(phi), s = sqrt(1 + t1^2 + t2^2) and the rod direction d = (t1, t2, -1)/s,
    P = l d and the columns are d, l dd/dtheta, l dd/dphi with
    ``dd/dtheta = sec^2(theta) (e_x - d_x d) / s`` and ``dd/dphi = sec^2(phi) (e_y - d_y d) / s``."""
    phi = _rows(phi, "Phi")
    l, th, ph = phi.T
    t1, t2 = np.tan(th), np.tan(ph)
    s = np.sqrt(1.0 + t1 * t1 + t2 * t2)
    d = np.column_stack([t1, t2, -np.ones_like(t1)]) / s[:, None]
    ex, ey = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    c_th = (l * (1.0 + t1 * t1) / s)[:, None] * (ex - d[:, 0:1] * d)
    c_ph = (l * (1.0 + t2 * t2) / s)[:, None] * (ey - d[:, 1:2] * d)
    return np.stack([d, c_th, c_ph], axis=-1)


def jacobian_t2_inverse(p: np.ndarray) -> np.ndarray:
    """J_t2^-1 = dPhi/dP (N, 3, 3) at P (N, 3): rows grad l = P/l, grad theta = (-z, 0, x)/(x^2 + z^2),
    grad phi = (0, -z, y)/(y^2 + z^2). Regular for z < 0. ``F = J_t2^-T xi`` (eq. 33) is
    ``xi_l grad l + xi_theta grad theta + xi_phi grad phi``."""
    p = _rows(p)
    _below(p)
    x, y, z = p.T
    l = np.sqrt(x * x + y * y + z * z)
    qx, qy = x * x + z * z, y * y + z * z
    zero = np.zeros_like(x)
    return np.stack(
        [
            np.column_stack([x / l, y / l, z / l]),
            np.column_stack([-z / qx, zero, x / qx]),
            np.column_stack([zero, -z / qy, y / qy]),
        ],
        axis=1,
    )


def jacobian_t2_printed(phi: np.ndarray, dphi: np.ndarray, z: np.ndarray | None = None) -> np.ndarray:
    """Eq. (21)'s J_t2 as printed (N, 3, 3): it holds the rates dtheta, dphi and is not dP/dPhi::

        [ 0,                       z sec^2 th,                     0                         ]
        [ 0,                       0,                              z sec^2 ph                ]
        [ 2l(1+T)/(1+T),  -2 l^2 sec^2 th dth/(1+T),  -2 l^2 sec^2 ph dph/(1+T) ],  T = tan^2 th + tan^2 ph

    ``z`` (N,) defaults to the platform's z from :func:`forward_2`."""
    phi, dphi = _rows(phi, "Phi"), _rows(dphi, "dPhi")
    l, th, ph = phi.T
    _, dth, dph = dphi.T
    if z is None:
        z = forward_2(phi)[:, 2]
    sec2t, sec2p = 1.0 / np.cos(th) ** 2, 1.0 / np.cos(ph) ** 2
    T1 = 1.0 + np.tan(th) ** 2 + np.tan(ph) ** 2
    zero = np.zeros_like(l)
    return np.stack(
        [
            np.column_stack([zero, z * sec2t, zero]),
            np.column_stack([zero, zero, z * sec2p]),
            np.column_stack([2 * l * T1 / T1, -2 * l**2 * sec2t * dth / T1, -2 * l**2 * sec2p * dph / T1]),
        ],
        axis=1,
    )


def det_jacobian_t2(phi: np.ndarray) -> np.ndarray:
    """det J_t2 (N,) = -l^2 sec^2(theta) sec^2(phi) / s^3 = -l^2 cos(th) cos(ph) / (cos^2 th + cos^2 ph
    - cos^2 th cos^2 ph)^(3/2) (eq. 22): never zero for a rod below the base (|theta|, |phi| < pi/2, l > 0);
    it vanishes only at l = 0 and tends to zero as the rod becomes horizontal."""
    phi = _rows(phi, "Phi")
    l, th, ph = phi.T
    c1, c2 = np.cos(th) ** 2, np.cos(ph) ** 2
    return -(l**2) * np.cos(th) * np.cos(ph) / (c1 + c2 - c1 * c2) ** 1.5


def rates_2(p: np.ndarray, v: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """System 2's Phi, dPhi/dt and d2Phi/dt2, each (N, 3), from P (m), v (m/s), a (m/s^2), each (N, 3).

    dPhi = J_t2^-1 v (rows of :func:`jacobian_t2_inverse`) and its derivative, with q_x = x^2 + z^2::

        dl = P.v / l,                      ddl = (|v|^2 + P.a - dl^2) / l
        dtheta = (x dz - z dx) / q_x,      ddtheta = (x ddz - z ddx) / q_x - 2 dtheta (x dx + z dz) / q_x

    and likewise for phi with y. Regular everywhere below the base, the z axis included."""
    p, v, a = _rows(p), _rows(v, "velocities"), _rows(a, "accelerations")
    _below(p)
    x, y, z = p.T
    vx, vy, vz = v.T
    ax, ay, az = a.T
    l = np.sqrt(x * x + y * y + z * z)
    dl = (x * vx + y * vy + z * vz) / l
    ddl = (vx * vx + vy * vy + vz * vz + x * ax + y * ay + z * az - dl * dl) / l
    qx, qy = x * x + z * z, y * y + z * z
    dth = (x * vz - z * vx) / qx
    ddth = (x * az - z * ax) / qx - 2.0 * dth * (x * vx + z * vz) / qx
    dph = (y * vz - z * vy) / qy
    ddph = (y * az - z * ay) / qy - 2.0 * dph * (y * vy + z * vz) / qy
    phi = np.column_stack([l, np.arctan2(x, -z), np.arctan2(y, -z)])
    return phi, np.column_stack([dl, dth, dph]), np.column_stack([ddl, ddth, ddph])


@dataclass(frozen=True)
class RodMotion:
    """Phi (N, 3), its rate dphi (N, 3) and acceleration ddphi (N, 3) in one coordinate system (1 or 2)."""

    system: int
    phi: np.ndarray
    dphi: np.ndarray
    ddphi: np.ndarray


def motion(traj, system: int = 2) -> RodMotion:
    """The rod's axis variables along a :class:`~deltarod.core.trajectories.Trajectory` in system 1 or 2."""
    if system not in (1, 2):
        raise DeltarodError(f"the rod has coordinate systems 1 and 2, not {system!r}")
    f = rates_1 if system == 1 else rates_2
    return RodMotion(system, *f(traj.p, traj.v, traj.a))


# ---------------------------------------------------------------------------------------------------- Figure 6
def _max_step(x: np.ndarray) -> tuple[float, int]:
    if x.shape[0] < 2:
        return 0.0, 0
    step = np.abs(np.diff(x))
    k = int(np.nanargmax(step))
    return float(step[k]), k + 1


@dataclass(frozen=True)
class SingularityReport:
    """Sample-to-sample steps of the axis variables along a trajectory (the paper's Figure 6) and the
    conditioning of both Jacobians.

    ``steps_1``, ``steps_1_printed``, ``steps_2``: largest |Phi[n] - Phi[n-1]| of (l, theta, phi), in m and rad,
    for system 1 (definition), system 1 by the printed eq. (15), and system 2; ``at_*`` the sample n where
    the largest step of phi (theta for the printed eq. 15) occurs. ``min_sin_theta_1`` = min |det J_t1| / l^2
    and its sample ``at_min_1``; ``singular_1``: some sample has theta_1 = 0 (on the axis, phi undefined) or
    the rates of system 1 are not finite; ``min_det_2``: min |det J_t2| (m^2)."""

    name: str
    steps_1: tuple[float, float, float]
    at_1: int
    steps_1_printed: tuple[float, float, float]
    at_1_printed: int
    steps_2: tuple[float, float, float]
    at_2: int
    min_sin_theta_1: float
    at_min_1: int
    singular_1: bool
    min_det_2: float

    def summary(self) -> str:
        f = lambda s: "(" + ", ".join(f"{x:.4g}" for x in s) + ")"  # noqa: E731
        return (
            f"{self.name}: largest step of (l, theta, phi): system 1 {f(self.steps_1)} (phi at sample {self.at_1}), "
            f"eq. 15 as printed {f(self.steps_1_printed)} (theta at sample {self.at_1_printed}), "
            f"system 2 {f(self.steps_2)}; min sin(theta_1) = {self.min_sin_theta_1:.3g} at sample {self.at_min_1}"
            f"{' (system 1 singular)' if self.singular_1 else ''}; min |det J_t2| = {self.min_det_2:.4g} m^2"
        )


def singularity_report(traj) -> SingularityReport:
    """Figure 6 of the paper, in numbers, for a trajectory: how Phi moves from sample to sample in each system."""
    p = traj.p
    ph1 = inverse_1(p)
    ph1p = inverse_1_printed(p)
    ph2 = inverse_2(p)

    def steps(ph: np.ndarray) -> tuple[float, float, float]:
        return _max_step(ph[:, 0])[0], _max_step(ph[:, 1])[0], _max_step(ph[:, 2])[0]

    s1, s1p, s2 = steps(ph1), steps(ph1p), steps(ph2)
    sin1 = np.abs(np.sin(ph1[:, 1]))
    k1 = int(np.argmin(sin1))
    _, d1, dd1 = rates_1(p, traj.v, traj.a)
    singular = bool(np.any(ph1[:, 1] == 0.0) or not (np.all(np.isfinite(d1)) and np.all(np.isfinite(dd1))))
    return SingularityReport(
        traj.name,
        s1,
        _max_step(ph1[:, 2])[1],
        s1p,
        _max_step(ph1p[:, 1])[1],
        s2,
        _max_step(ph2[:, 2])[1],
        float(sin1[k1]),
        k1,
        singular,
        float(np.min(np.abs(det_jacobian_t2(ph2)))),
    )
