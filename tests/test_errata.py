"""Numeric checks of the errata in docs/paper-errata.md that no other test holds: each test computes the
number the errata state (or the property they derive) with the library's own functions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deltarod.analysis import excitation, identification
from deltarod.core import params, trajectories
from deltarod.models import paper_model
from deltarod.robots.delta_rod import kinematics, rod

SETTINGS = settings(derandomize=True, max_examples=60, deadline=None)


def _M(alpha: float) -> np.ndarray:
    """Eq. (6)'s rotation from the base frame to leg i's frame U_i V_i W_i."""
    c, s = math.cos(alpha), math.sin(alpha)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


# ------------------------------------------------------------------------------------------ eqs. (6), (11)
@SETTINGS
@given(st.floats(-0.15, 0.15), st.floats(-0.15, 0.15), st.floats(-0.9, -0.7))
def test_eq6_gives_C_i_and_eq11_adds_r_again(x, y, z):
    """Eq. (6) with its + r is the leg's lower joint C_i seen from A_i, as eqs. (7)-(9) describe: the sum of the
    squares of (7) and (9) closes with eq. (6)'s p_ui (to round-off, 1e-12 m²). Eq. (11) as printed, with
    (p_ui + r), leaves the loop open by r (2 (p_ui - l_a cos θ_1i) + r), r times twice the bar's radial
    component plus r (more than 0.01 m² in this box)."""
    prm = params.preset("paper")
    p = np.array([x, y, z])
    theta = kinematics.inverse_kinematics(prm, p[None])[0]  # the project's sign: the paper's θ_1i is -theta
    a, b, r, R = prm.a, prm.b, prm.r, prm.R
    for i, al in enumerate(prm.alpha):
        pu, pv, pw = _M(al) @ p + [-R, 0.0, 0.0] + [r, 0.0, 0.0]  # eq. (6) as printed
        t1 = -theta[i]
        sin3_sq = 1.0 - (pv / b) ** 2  # eq. (8)

        def eq11(q: float, pw: float = pw, t1: float = t1, sin3_sq: float = sin3_sq) -> float:
            # eq. (11) with sin²θ_3i, for a given u-coordinate q (this leg's pw, θ_1i and sin²θ_3i)
            return q * q + pw * pw + a * a - 2 * a * q * math.cos(t1) - 2 * a * pw * math.sin(t1) - b * b * sin3_sq

        assert abs(eq11(pu)) < 1e-12
        assert abs(eq11(pu + r) - r * (2 * (pu - a * math.cos(t1)) + r)) < 1e-12
        assert abs(eq11(pu + r)) > 0.01


# ------------------------------------------------------------------------------------------ eqs. (17)-(18)
def test_eq18_rotates_each_row_by_its_own_leg():
    """J_r = J_b⁻¹ (J_a M) of eq. (18), built from the paper's leg angles θ_1i, θ_2i, θ_3i (eqs. 7-10), maps the
    platform velocity to the three upper arms' rates (θ̇_11, θ̇_12, θ̇_13) — kinematics.jacobian, up to the
    sign of θ — only when row i of J_a is rotated by its own leg's M(α_i); one M for all rows is off by more
    than the largest entry. Tolerance 1e-12 relative (round-off is 4e-16)."""
    prm = params.preset("paper")
    tr = trajectories.standard("line")
    p = tr.p[::50]
    theta = kinematics.inverse_kinematics(prm, p)
    legs = kinematics.leg_geometry(prm, p, theta)
    J = kinematics.jacobian(prm, p, theta)
    for n in range(p.shape[0]):
        rows_own, rows_one, jb = [], [], []
        for i, al in enumerate(prm.alpha):
            nl = _M(al) @ legs.s[n, i] / prm.b  # the bar's direction B_i -> C_i in leg i's frame
            t3 = math.acos(nl[1])  # eq. (10), + branch
            t2 = math.atan2(nl[2], nl[0])
            t1 = -theta[n, i]
            Ja = np.array([math.cos(t2) * math.sin(t3), math.cos(t3), math.sin(t2) * math.sin(t3)])
            jb.append(prm.a * math.sin(t2 - t1) * math.sin(t3))
            rows_own.append(Ja @ _M(al))
            rows_one.append(Ja @ _M(prm.alpha[0]))
        Jr_own = np.array(rows_own) / np.array(jb)[:, None]
        Jr_one = np.array(rows_one) / np.array(jb)[:, None]
        scale = np.abs(J[n]).max()
        assert np.abs(-Jr_own - J[n]).max() < 1e-12 * scale
        assert np.abs(-Jr_one - J[n])[1:].max() > scale  # legs 2 and 3 (1.1 x at least, along line)


# ------------------------------------------------------------------------------------------ eqs. (20), (22), Fig. 6
@SETTINGS
@given(st.floats(0.1, 1.2), st.floats(0.0, math.pi), st.floats(-math.pi, math.pi))
def test_printed_jacobian_t1_determinant(l, th, ph):
    """det of eq. (20)'s J_t1 as printed is l² sin θ cos 2φ (its (1, 3) sign error); the true J_t1's is
    -l² sin θ. Tolerance 1e-12 l²: the round-off of a 3 x 3 determinant of entries of size <= l."""
    phi = np.array([[l, th, ph]])
    assert abs(np.linalg.det(rod.jacobian_t1_printed(phi))[0] - l * l * math.sin(th) * math.cos(2 * ph)) < 1e-12 * l * l
    assert abs(np.linalg.det(rod.jacobian_t1(phi))[0] + l * l * math.sin(th)) < 1e-12 * l * l


def test_line_ends_are_the_printed_jacobians_singularities():
    """Along the paper's Fig. 6 line, system 1's φ runs from -45° to +45°, where cos 2φ = 0: the printed J_t1 is
    singular at both end points (and the rates it gives diverge towards them), while the true J_t1 stays
    regular along the whole line (no axis crossing)."""
    tr = trajectories.standard("line")
    ph1 = rod.inverse_1(tr.p)
    assert abs(ph1[0, 2] + math.pi / 4) < 1e-15 and abs(ph1[-1, 2] - math.pi / 4) < 1e-15
    php = ph1.copy()
    php[:, 1] = math.pi - ph1[:, 1]  # the printed eq. (3) measures θ from +z
    assert np.abs(rod.forward_1_printed(php) - tr.p).max() < 1e-14
    Jp = rod.jacobian_t1_printed(php)
    det_p = np.linalg.det(Jp)
    l2 = ph1[:, 0] ** 2
    assert abs(det_p[0]) < 1e-15 * l2[0] and abs(det_p[-1]) < 1e-15 * l2[-1]  # zero to round-off at the ends
    assert abs(det_p[250]) > 0.08  # l² sin θ at y = 0
    assert np.linalg.cond(Jp[[0, -1]]).min() > 1e15
    Jt = rod.jacobian_t1(ph1)
    assert np.abs(np.linalg.det(Jt)).min() > 0.08 and np.linalg.cond(Jt).max() < 10.0 + 1e-9
    assert np.sin(ph1[:, 1]).min() > 0.124  # θ >= 7.1°: the line keeps off the axis
    # rates through the printed Jacobian, one sample after the start: φ̇ ~ 1.5 rad / t, the truth ~ 2.4e-4 rad/s
    dphi_p = np.linalg.solve(Jp[1], tr.v[1])
    _, d1, _ = rod.rates_1(tr.p, tr.v, tr.a)
    assert abs(dphi_p[2]) > 1e3 and abs(d1[1, 2]) < 1e-3


# ------------------------------------------------------------------------------------------ eqs. (26), (30)
@SETTINGS
@given(st.floats(0.55, 1.1))
def test_eq26_lower_rod_inertia_about_O(l):
    """The slender lower rod spans [l - l2, l] from O. Gauss-Legendre quadrature (exact for these polynomials) of
    its first and second moments gives eq. (30)'s centre l - l2/2 and I_2 = m_l2 (l² - l l2 + l2²/3), which is the
    model's with ``rod-inertia``; the printed eq. (26) is short by m_l2 l2 (l - l2). I_2 is read back from
    paper_model.lagrangian on the axis (where the kinetic energy is 1/2 I θ̇² in both metrics). Tolerance 1e-12
    relative: round-off."""
    prm = params.preset("paper")
    m, l1, l2 = prm.m_l2, prm.l1, prm.l2
    xg, wg = np.polynomial.legendre.leggauss(4)
    r = (l - l2 / 2) + (l2 / 2) * xg
    w = (l2 / 2) * wg * (m / l2)
    first, second = float(w @ r), float(w @ r**2)
    assert math.isclose(first, m * (l - l2 / 2), rel_tol=1e-12)
    I1 = prm.m_l1 * l1**2 / 3

    def I2(fix: str) -> float:
        L1 = paper_model.lagrangian(prm, [l, 0.0, 0.0], [0.0, 1.0, 0.0], fix)[0]
        L0 = paper_model.lagrangian(prm, [l, 0.0, 0.0], [0.0, 0.0, 0.0], fix)[0]
        return 2.0 * (L1 - L0) - I1

    assert math.isclose(I2("rod-inertia"), second, rel_tol=1e-12)
    assert math.isclose(second - I2(""), m * l2 * (l - l2), rel_tol=1e-9, abs_tol=1e-14)


def test_eq26_numbers_at_l_08():
    """The errata's figures at l = 0.8 m with the paper set: 0.070 (printed) and 0.130 kg·m² (exact)."""
    prm = params.preset("paper")
    m, l2, l = prm.m_l2, prm.l2, 0.8
    printed, exact = m * l2**2 / 3 + m * (l - l2) ** 2, m * (l * l - l * l2 + l2**2 / 3)
    assert round(printed, 3) == 0.070 and round(exact, 3) == 0.130
    assert round(2 * m * (l - l2), 3) == 0.230 and round(m * (2 * l - l2), 3) == 0.448


# ------------------------------------------------------------------------------------------ eqs. (35)-(38)
@pytest.mark.parametrize("point", [(0.0, 0.0, -0.8), (0.05, 0.02, -0.8), (-0.1, 0.08, -0.75)])
def test_eq35_to_38_put_m_b_at_the_elbow_and_3_m_b_on_the_platform(point):
    """The bars' gravity torque of the paper's model (eqs. 36-38) is that of point masses m_b at each B_i plus
    3 m_b at the platform (virtual work, central differences of the potential through forward kinematics, to
    1e-7 N·m: the O(h²) error at h = 1e-6 rad), not the text's "concentrated at the joints B_i": the platform share
    is about half the term."""
    prm = params.preset("paper")
    bars = paper_model.terms(prm, trajectories.static(point), rod=False)["bars_gravity"][0]
    theta = kinematics.inverse_kinematics(prm, np.array([point]))[0]

    def V(th: np.ndarray, platform: bool) -> float:
        z_b = kinematics.elbows(prm, th)[0][:, 2].sum()
        z_p = kinematics.forward_kinematics(prm, th)[0, 2]
        return prm.g * prm.m_b * (z_b + (3.0 * z_p if platform else 0.0))

    h = 1e-6
    e = np.eye(3)
    both = np.array([(V(theta + h * e[i], True) - V(theta - h * e[i], True)) / (2 * h) for i in range(3)])
    elbows = np.array([(V(theta + h * e[i], False) - V(theta - h * e[i], False)) / (2 * h) for i in range(3)])
    assert np.abs(bars - both).max() < 1e-7
    share = (bars - elbows) / bars
    assert np.all((share > 0.4) & (share < 0.65))
    if point == (0.0, 0.0, -0.8):
        assert np.allclose(bars, -1.737, atol=5e-4) and np.allclose(elbows, -0.819, atol=5e-4)


# ------------------------------------------------------------------------------------------ eq. (36), Table 2
def test_table2_I_m_and_what_identification_reproduces():
    """Table 2 by eq. (36): I_m = 0.0886 - m_a a²/3 - m_b a² = -0.00147 kg·m². The paper's model, identifying a
    virtual robot (noise-free, a short excitation), also gives a negative I_m, from either truth (I_m = 0 or
    +0.0075), but several times Table 2's: the sign matches, the size does not. The exact model returns the
    truth (1e-9 relative on I_u: the conditioning of this short excitation times round-off)."""
    pi = params.preset("paper-identified")
    a2 = pi.a**2
    assert round(0.0886 - pi.m_a * a2 / 3 - pi.m_b * a2, 5) == -0.00147
    for name in ("paper-identified", "paper"):
        robot = params.preset(name)
        traj = excitation.design(robot, harmonics=3, period=3.0, seed=0, optimize=False).trajectory
        m, m0 = identification.measure(robot, traj), identification.measure(robot, traj, rod=False)
        for fix in ("", "all"):
            v = identification.identify(m, robot, fix, without_rod=m0).values
            I_m = v["I_u"] - v["m_a"] * a2 / 3 - v["m_b"] * a2
            if fix:
                assert math.isclose(v["I_u"], robot.I_m + robot.m_a * a2 / 3 + robot.m_b * a2, rel_tol=1e-9)
            else:
                assert I_m < 3 * -0.00147
