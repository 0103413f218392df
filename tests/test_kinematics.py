"""Kinematics against independent checks: round trips, a hand-solved pose, finite differences, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from deltarod.core import trajectories
from deltarod.core.errors import DeltarodError, UnreachableError
from deltarod.robots.delta_rod import kinematics as K

H = 1e-3  # trajectory sample step, s


def random_poses(paper, n, seed):
    """``n`` seeded random platform positions in the box x, y in [-0.2, 0.2], z in [-0.95, -0.65], keeping
    those the IK accepts (tried one by one so one bad pose does not discard the rest)."""
    rng = np.random.default_rng(seed)
    p = np.column_stack([rng.uniform(-0.2, 0.2, n), rng.uniform(-0.2, 0.2, n), rng.uniform(-0.95, -0.65, n)])
    keep = []
    for i in range(n):
        try:
            K.inverse_kinematics(paper, p[i])
        except UnreachableError:
            continue
        keep.append(i)
    return p[keep]


@pytest.fixture(scope="module")
def poses(paper):
    p = random_poses(paper, 5000, seed=20220036)
    assert len(p) >= 4000  # thousands of reachable poses
    return p


def test_ik_then_fk_returns_the_pose(paper, poses):
    theta = K.inverse_kinematics(paper, poses)
    assert theta.shape == poses.shape
    back = K.forward_kinematics(paper, theta)
    err = np.abs(back - poses).max()
    print(f"max |FK(IK(P)) - P| = {err:.3g} m over {len(poses)} poses")
    assert err < 1e-12


def test_ik_satisfies_the_loop_constraint(paper, poses):
    """|B_i - C_i| = b with B_i, C_i built from the specification's formulas directly."""
    theta = K.inverse_kinematics(paper, poses)
    al = np.radians([0.0, 120.0, 240.0])
    for i in range(3):
        u = np.array([math.cos(al[i]), math.sin(al[i]), 0.0])
        B = paper.R * u + paper.a * (np.cos(theta[:, i])[:, None] * u - np.sin(theta[:, i])[:, None] * np.array([0, 0, 1.0]))
        C = poses + paper.r * u
        assert np.abs(np.linalg.norm(B - C, axis=1) - paper.b).max() < 1e-14


def test_fk_then_ik_returns_the_angles(paper):
    # Angles drawn in a box that covers the IK's output over the workspace box (about -36 to +53 deg),
    # kept when FK puts the platform inside the workspace box of the IK test.
    rng = np.random.default_rng(7)
    theta = rng.uniform(-0.6, 0.9, (6000, 3))
    keep = []
    for i in range(len(theta)):
        try:
            p = K.forward_kinematics(paper, theta[i])[0]
        except UnreachableError:
            continue
        if abs(p[0]) <= 0.2 and abs(p[1]) <= 0.2 and -0.95 <= p[2] <= -0.65:
            keep.append(i)
    theta = theta[keep]
    assert len(theta) >= 1000
    p = K.forward_kinematics(paper, theta)
    back = K.inverse_kinematics(paper, p)
    err = np.abs(back - theta).max()
    print(f"max |IK(FK(theta)) - theta| = {err:.3g} rad over {len(theta)} samples")
    # Tolerance: FK returns P with an error of a few ulp (~1e-16 m); IK maps it to theta through J_r, whose
    # entries are at most ~4 rad/m in this box, plus a few ulp of its own arctan2: ~1e-15 rad expected.
    # 1e-10 rad leaves five orders of margin for the worse-conditioned corners (|s_i . dB_i| small)
    # while still catching a wrong branch or a wrong formula (errors of 1e-3 rad and up).
    assert err < 1e-10


def test_home_pose_by_hand(paper):
    """At P = (0, 0, -0.8) the three legs are alike; solve leg 1 in its own plane (y = 0) by hand:
    B = (R + a cos t, 0, -a sin t), C = (r, 0, -0.8), |B - C| = b."""
    R, r, a, b, z = 0.200, 0.060, 0.385, 0.900, -0.8

    def f(t):
        return (R + a * math.cos(t) - r) ** 2 + (-a * math.sin(t) - z) ** 2 - b * b

    # f is A + B cos(t - phi): two roots a period; f(0) > 0 > f(pi/2) brackets the elbow-out one
    # (the other is the arm folded up inward near -170 deg).
    assert f(0.0) > 0 > f(math.pi / 2)
    t_hand = brentq(f, 0.0, math.pi / 2, xtol=1e-15, rtol=4 * np.finfo(float).eps)
    theta = K.inverse_kinematics(paper, np.array([0.0, 0.0, z]))[0]
    assert theta[0] == pytest.approx(theta[1], abs=1e-14) and theta[0] == pytest.approx(theta[2], abs=1e-14)
    assert np.abs(theta - t_hand).max() < 1e-10
    deg = math.degrees(theta[0])
    assert 9.72 < deg < 9.74


def test_ik_threefold_symmetry(paper, poses):
    """Turning P by +120 deg about z carries leg 1's situation to leg 2: theta(Rz P) = (theta3, theta1, theta2)(P)."""
    c, s = math.cos(2 * math.pi / 3), math.sin(2 * math.pi / 3)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    p = poses[:500]
    th = K.inverse_kinematics(paper, p)
    th_rot = K.inverse_kinematics(paper, p @ rot.T)
    np.testing.assert_allclose(th_rot, th[:, [2, 0, 1]], rtol=0, atol=1e-13)


def test_jacobian_against_finite_differences(paper, poses):
    """dtheta = J_r v: column j of J_r is d theta / d P_j, by central differences of the IK.

    Step 1e-5 m: the truncation error is h^2/6 |theta'''| (theta''' ~ 1e2 rad/m^3 here, so ~2e-9) and the
    round-off is ~eps |theta| / h ~ 1e-11; 1e-5 sits near the optimum (eps / M)^(1/3) and both are far below 1e-7.
    """
    p = poses[:1000]
    theta = K.inverse_kinematics(paper, p)
    J = K.jacobian(paper, p, theta)
    assert J.shape == (len(p), 3, 3)
    h = 1e-5
    fd = np.stack(
        [(K.inverse_kinematics(paper, p + h * e) - K.inverse_kinematics(paper, p - h * e)) / (2 * h) for e in np.eye(3)], axis=-1
    )
    err = np.abs(fd - J).max()
    print(f"max |J_r - FD(IK)| = {err:.3g} rad/m (max |J_r| = {np.abs(J).max():.3g})")
    assert err < 1e-7
    assert np.abs(J).max() > 1.0  # not trivially small


def test_joint_motion_rates_are_J_v(paper, gate):
    jm = K.trajectory_joints(paper, gate)
    np.testing.assert_array_equal(jm.theta, K.inverse_kinematics(paper, gate.p))
    np.testing.assert_allclose(
        jm.dtheta, np.einsum("nij,nj->ni", K.jacobian(paper, gate.p, jm.theta), gate.v), rtol=0, atol=1e-14
    )
    for k in (0, 100, 500, 600):  # at rest at every segment boundary
        assert np.all(jm.dtheta[k] == 0) and np.abs(jm.ddtheta[k]).max() < 1e-13


def _inside(traj, width):
    """Sample indices k with k-width..k+width all in one segment (boundaries belong to the earlier one)."""
    seg = traj.segment_of()
    k = np.arange(width, len(traj) - width)
    ok = np.ones(k.size, bool)
    for o in range(-width, width + 1):
        ok &= seg[k + o] == seg[k]
    # a boundary sample k0 is the end of its segment, and k0 + 1 starts the next: exclude those too
    return k[ok], seg[k[ok]]


@pytest.mark.parametrize("name", ["gate", "line", "line-axis"])
def test_joint_rates_and_accelerations_against_finite_differences(paper, name):
    """ddtheta (and dtheta) against central differences of the 1 kHz samples inside each segment.

    Central difference error: (x(t+h) - x(t-h)) / 2h - x'(t) = h^2/6 x'''(xi). For x = dtheta that is
    h^2/6 |theta^(4)|, with theta^(4) estimated independently of the tested columns by the fourth difference
    of theta itself (Delta^4 theta / h^4; its round-off, ~16 eps |theta| / h^4 ~ 1e-3 rad/s^4, is nil here).
    Tolerance per segment: 1.5 h^2/6 max|theta^(4)| (the 1.5 covers the max between samples and the
    h^4 term); for the gate's short 0.1 s segments that is ~0.06 rad/s^2 against |ddtheta| ~ 40 rad/s^2,
    and a missing term in ddtheta (e.g. the |w|^2 centripetal part, ~1 to 10 rad/s^2) would not pass.
    Same for dtheta against theta with h^2/6 |theta'''| and theta''' from the third difference of theta.
    """
    tr = trajectories.standard(name)
    jm = K.trajectory_joints(paper, tr)
    th = jm.theta
    k, seg = _inside(tr, 2)
    d4 = (th[k + 2] - 4 * th[k + 1] + 6 * th[k] - 4 * th[k - 1] + th[k - 2]) / H**4
    d3 = (th[k + 2] - 2 * th[k + 1] + 2 * th[k - 1] - th[k - 2]) / (2 * H**3)
    k1, seg1 = _inside(tr, 1)
    fd_dd = (jm.dtheta[k1 + 1] - jm.dtheta[k1 - 1]) / (2 * H)
    fd_d = (th[k1 + 1] - th[k1 - 1]) / (2 * H)
    worst = 0.0
    for j in range(len(tr.segments)):
        m4 = np.abs(d4[seg == j]).max()
        m3 = np.abs(d3[seg == j]).max()
        sel = seg1 == j
        err_dd = np.abs(fd_dd[sel] - jm.ddtheta[k1[sel]]).max()
        err_d = np.abs(fd_d[sel] - jm.dtheta[k1[sel]]).max()
        tol_dd = 1.5 * H**2 / 6 * m4 + 1e-9
        tol_d = 1.5 * H**2 / 6 * m3 + 1e-11
        assert err_dd <= tol_dd, (name, j, err_dd, tol_dd)
        assert err_d <= tol_d, (name, j, err_d, tol_d)
        assert tol_dd < 2e-3 * np.abs(jm.ddtheta[k1[sel]]).max()  # the check is not vacuous
        worst = max(worst, err_dd)
    print(f"{name}: max |ddtheta - FD(dtheta)| = {worst:.3g} rad/s^2 at h = 1 ms")


def test_joint_accelerations_converge_with_analytic_segments(paper, gate):
    """With the segments evaluated off the grid, the FD error of ddtheta falls as h^2: a tight check."""
    seg = gate.segments[1]
    t = np.linspace(seg.t0 + 0.01, seg.t0 + seg.duration - 0.01, 50)
    jm = K.joint_motion(paper, *seg.evaluate(t)[:3])
    errs = []
    for h in (1e-3, 1e-5):
        plus = K.joint_motion(paper, *seg.evaluate(t + h)[:3])
        minus = K.joint_motion(paper, *seg.evaluate(t - h)[:3])
        errs.append(np.abs((plus.dtheta - minus.dtheta) / (2 * h) - jm.ddtheta).max())
    # h^2 law: a factor 1e4 for h / 100 (measured 1.4e-3 -> 1.4e-7 rad/s^2); round-off at 1e-5 s is
    # ~ eps |dtheta| / h ~ 1e-10 rad/s^2
    assert errs[1] < 1e-6
    assert errs[1] < errs[0] / 5000


def test_unreachable_pose_names_sample_time_and_leg(paper):
    # A pose beyond leg 2 (direction -u_2, 0.88 m out, 0.8 m down): by the circle-sphere test below only
    # leg 2 fails; sample 3 of a trajectory otherwise at home.
    al2 = math.radians(120)
    bad = np.array([-0.88 * math.cos(al2), -0.88 * math.sin(al2), -0.8])

    def leg_reaches(p, alpha_deg):
        al = math.radians(alpha_deg)
        u = np.array([math.cos(al), math.sin(al), 0.0])
        v = np.array([-math.sin(al), math.cos(al), 0.0])
        d = p + (paper.r - paper.R) * u  # C_i - A_i
        pv = d @ v  # offset from the arm's plane
        rho = math.hypot(d @ u, d[2])  # in-plane distance from A_i
        if paper.b**2 < pv**2:
            return False
        q = math.sqrt(paper.b**2 - pv**2)  # the bar sphere cut by the arm's plane
        return abs(rho - q) <= paper.a <= rho + q

    assert [leg_reaches(bad, al) for al in (0, 120, 240)] == [True, False, True]
    p = np.tile([0.0, 0.0, -0.8], (6, 1))
    p[3] = bad
    p[5] = bad
    t = np.arange(6) / 1000.0 + 0.25
    with pytest.raises(UnreachableError, match=r"sample 3 \(t = 0\.253 s\).*leg 2") as info:
        K.inverse_kinematics(paper, p, t)
    err = info.value
    assert (err.index, err.time, err.leg) == (3, t[3], 2)
    assert isinstance(err, DeltarodError)
    assert "(0.44, -0.762102, -0.8) m" in str(err)  # plain numbers, not numpy reprs
    # also through a trajectory (with a rod long enough not to be the first complaint, and short enough to
    # follow the other samples: |P| in [max(l1, l2), l1 + l2] = [0.6, 1.2] m)
    long_rod = paper.replace(l2=0.6)
    tr = trajectories.Trajectory(t, p, np.zeros_like(p), np.zeros_like(p))
    with pytest.raises(UnreachableError, match=r"leg 2") as info:
        K.trajectory_joints(long_rod, tr)
    assert (info.value.index, info.value.time, info.value.leg) == (3, t[3], 2)


def test_rod_out_of_reach(paper):
    # |P| = 1.1746 m > l1 + l2 = 1.123 m, yet every leg reaches it (0.86 m out towards -u_2, 0.8 m down)
    al2 = math.radians(120)
    far = np.array([-0.86 * math.cos(al2), -0.86 * math.sin(al2), -0.8])
    assert np.linalg.norm(far) > paper.l1 + paper.l2
    K.inverse_kinematics(paper, far)  # the legs are fine
    p = np.vstack([[0.0, 0.0, -0.8], [0.0, 0.0, -0.8], far])
    tr = trajectories.Trajectory(np.arange(3) / 1000.0, p, np.zeros_like(p), np.zeros_like(p))
    with pytest.raises(UnreachableError, match=r"telescopic rod cannot reach the platform at sample 2 \(t = 0\.002 s\)") as info:
        K.trajectory_joints(paper, tr)
    assert (info.value.index, info.value.time, info.value.leg) == (2, 0.002, None)


def test_fk_legs_that_do_not_meet(paper):
    # With the paper's b = 0.9 m the three bar spheres always meet (their centres B_i - r u_i are at most
    # R + a - r = 0.525 m from the axis, less than b). With b = 0.3 m and the arms horizontal they are
    # 0.525 m from the axis, more than b: no common point. With the arms 80 deg down they are
    # R + a cos 80 - r = 0.207 m from the axis, less than b: they meet.
    short = paper.replace(b=0.3)
    theta = np.array([[math.radians(80)] * 3, [0.0, 0.0, 0.0]])
    with pytest.raises(UnreachableError, match=r"sample 1: the three legs do not meet") as info:
        K.forward_kinematics(short, theta)
    assert info.value.index == 1
    assert "joint angles (0.0, 0.0, 0.0) rad" in str(info.value)
    K.forward_kinematics(short, theta[:1])


def test_bad_inputs(paper):
    with pytest.raises(DeltarodError, match=r"shape \(N, 3\)"):
        K.inverse_kinematics(paper, np.zeros((4, 2)))
    with pytest.raises(DeltarodError, match=r"not finite at sample 1"):
        K.inverse_kinematics(paper, np.array([[0, 0, -0.8], [0, np.nan, -0.8]]))
    with pytest.raises(DeltarodError, match=r"joint angles are not finite at sample 0"):
        K.forward_kinematics(paper, np.array([np.inf, 0, 0]))


def test_platform_motion_inverts_joint_motion(paper, gate):
    """kinematics.platform_motion (used for measured logs) gives back the platform motion joint_motion started from."""
    from deltarod.robots.delta_rod import kinematics

    jm = kinematics.trajectory_joints(paper, gate)
    p, v, a = kinematics.platform_motion(paper, jm.theta, jm.dtheta, jm.ddtheta, gate.t)
    assert np.abs(p - gate.p).max() < 1e-12
    assert np.abs(v - gate.v).max() < 1e-12 * max(1.0, np.abs(gate.v).max())
    assert np.abs(a - gate.a).max() < 1e-10 * max(1.0, np.abs(gate.a).max())


def test_leg_motion_is_joint_motion_on_arrays_and_on_floats(paper, poses):
    """The scalar layout (kinematics.leg_motion, the paper model's path) and the vectorized one
    (joint_motion, the reference's) are the same equations: they agree to round-off (1e-12 relative to the
    largest value of each quantity; the formulas group the same terms differently), on (N,) arrays and on
    one sample as Python floats."""
    rng = np.random.default_rng(16)
    p = poses[:2000]
    v, a = rng.normal(0, 1.0, p.shape), rng.normal(0, 10.0, p.shape)
    jm = K.joint_motion(paper, p, v, a)
    k = K.leg_constants(paper)
    cols = [*p.T, *v.T, *a.T]
    sums = (np.einsum("ni,ni->n", p, p), np.einsum("ni,ni->n", p, v), np.einsum("ni,ni->n", p, a), np.einsum("ni,ni->n", v, v))
    for i in range(3):
        lm = K.leg_motion(k, K.ARRAY, i, *cols, *sums)
        for got, want in (
            (lm.theta, jm.theta[:, i]),
            (lm.dtheta, jm.dtheta[:, i]),
            (lm.ddtheta, jm.ddtheta[:, i]),
            (lm.st, jm.legs.st[:, i]),
            (np.column_stack(lm.s), jm.legs.s[:, i]),
        ):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())
        one = K.leg_motion(k, K.SCALAR, i, *(float(c[7]) for c in cols), *(float(s[7]) for s in sums))
        assert isinstance(one.theta, float) and isinstance(one.ddtheta, float)
        assert one.theta == pytest.approx(jm.theta[7, i], abs=1e-12)
        assert one.ddtheta == pytest.approx(jm.ddtheta[7, i], rel=1e-12, abs=1e-12)


def test_leg_motion_refuses_out_of_reach(paper):
    k = K.leg_constants(paper)
    far = (0.0, 0.0, -5.0)
    with pytest.raises(K.NoSolution):
        K.leg_motion(k, K.SCALAR, 0, *far, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 25.0, 0.0, 0.0, 0.0)
