"""Standard trajectories: way-points, timing, rest at the ends, derivatives consistent with position."""

from __future__ import annotations

import numpy as np
import pytest

from deltarod.core import trajectories
from deltarod.core.errors import DeltarodError

H = 1e-3  # sample step at 1 kHz

# From docs/specification.md, typed by hand: way-points (m), segment boundaries (sample index) and T (s).
GATE = ((-0.1525, 0.0, -0.800), (-0.1525, 0.0, -0.775), (0.1525, 0.0, -0.775), (0.1525, 0.0, -0.800))
SPEC = {
    "gate": (GATE, (0, 100, 500, 600), 0.6),
    "line": (((0.100, -0.100, -0.800), (0.100, 0.100, -0.800)), (0, 500), 0.5),
    "line-axis": (((0.0, -0.100, -0.800), (0.0, 0.100, -0.800)), (0, 500), 0.5),
}
NAMES = tuple(SPEC)


def s_law(tau):
    """The specification's time law and its tau-derivatives, written out independently of the library."""
    return (
        10 * tau**3 - 15 * tau**4 + 6 * tau**5,
        30 * tau**2 - 60 * tau**3 + 30 * tau**4,
        60 * tau - 180 * tau**2 + 120 * tau**3,
    )


@pytest.fixture(scope="module", params=NAMES)
def std(request):
    return request.param, trajectories.standard(request.param)


def test_waypoints_table_matches_spec():
    assert set(trajectories.STANDARD_WAYPOINTS) == set(SPEC)
    for name, (pts, _, _) in SPEC.items():
        assert trajectories.STANDARD_WAYPOINTS[name] == pts
    # gate: up 0.025 m, across +0.305 m in x, down 0.025 m
    g = np.array(GATE)
    assert np.allclose(np.diff(g, axis=0), [[0, 0, 0.025], [0.305, 0, 0], [0, 0, -0.025]], atol=1e-15, rtol=0)


def test_sampled_at_1khz_from_0_to_T_inclusive(std):
    name, tr = std
    _, bounds, T = SPEC[name]
    n = bounds[-1] + 1
    assert len(tr) == n and tr.t.shape == (n,) and tr.p.shape == tr.v.shape == tr.a.shape == (n, 3)
    assert tr.t[0] == 0.0 and tr.t[-1] == T
    np.testing.assert_array_equal(tr.t, np.arange(n) / 1000.0)
    assert np.allclose(np.diff(tr.t), H, rtol=1e-9, atol=0)
    assert tr.duration == T


def test_hits_waypoints_exactly_at_boundaries(std):
    name, tr = std
    pts, bounds, _ = SPEC[name]
    for k, w in zip(bounds, pts):
        assert tuple(tr.p[k]) == w, (name, k)
        # every segment is rest-to-rest: at rest at every boundary, exactly
        assert np.all(tr.v[k] == 0.0) and np.all(tr.a[k] == 0.0), (name, k)


def test_starts_and_ends_at_rest(std):
    _, tr = std
    for k in (0, -1):
        assert np.all(tr.v[k] == 0.0)
        assert np.all(tr.a[k] == 0.0)
    assert np.abs(tr.v).max() > 0.1  # it moves


def test_path_and_time_law(std):
    """Inside segment j, P = W_j + s(tau) (W_{j+1} - W_j) with the specification's quintic, and derivatives by the chain rule."""
    name, tr = std
    pts, bounds, _ = SPEC[name]
    for j in range(len(bounds) - 1):
        k0, k1 = bounds[j], bounds[j + 1]
        k = np.arange(k0, k1 + 1)
        dur = (k1 - k0) * H
        tau = (k - k0) / (k1 - k0)
        s, ds, dds = s_law(tau)
        w0, d = np.array(pts[j]), np.array(pts[j + 1]) - np.array(pts[j])
        # expanded vs Horner forms of s differ by ~ 15 eps (terms up to 15 tau^4 cancel): 1e-14 m
        np.testing.assert_allclose(tr.p[k], w0 + s[:, None] * d, rtol=0, atol=1e-14)
        np.testing.assert_allclose(tr.v[k], (ds / dur)[:, None] * d, rtol=0, atol=1e-13)
        np.testing.assert_allclose(tr.a[k], (dds / dur**2)[:, None] * d, rtol=0, atol=1e-11)


def test_derivatives_agree_with_finite_differences(std):
    """Central differences at 1 kHz inside each segment (all three samples in one quintic).

    For a polynomial, (f(t+h) - f(t-h)) / 2h = f' + h^2/6 f''' + h^4/120 f^(5) exactly. Along a segment of
    length L and duration D, |p'''| <= 60 L / D^3, |p^(4)| <= 360 L / D^4, |p^(5)| <= 720 L / D^5, |p^(6)| <= 720 L / D^6
    (max over tau in [0, 1] of |s'''| = 60, |s''''| = 360, |s^(5)| = 720). So the velocity column agrees with
    the FD of position to h^2/6 * 60 L/D^3 + h^4/120 * 720 L/D^5, and the acceleration column with the FD of
    velocity to h^2/6 * 360 L/D^4 + h^4/120 * 720 L/D^6 (|v^(5)| = |p^(6)| is 0 for a quintic, bounded anyway),
    plus round-off, ~ eps |p| / h = 1e-12 m/s (and eps |v| / h for a).
    """
    name, tr = std
    pts, bounds, _ = SPEC[name]
    checked = 0
    for j in range(len(bounds) - 1):
        k0, k1 = bounds[j], bounds[j + 1]
        L = float(np.linalg.norm(np.subtract(pts[j + 1], pts[j])))
        D = (k1 - k0) * H
        k = np.arange(k0 + 1, k1)  # neighbours k-1, k+1 inside [k0, k1]
        fd_v = (tr.p[k + 1] - tr.p[k - 1]) / (2 * H)
        fd_a = (tr.v[k + 1] - tr.v[k - 1]) / (2 * H)
        tol_v = H**2 / 6 * 60 * L / D**3 + H**4 / 120 * 720 * L / D**5 + 1e-11
        tol_a = H**2 / 6 * 360 * L / D**4 + H**4 / 120 * 720 * L / D**6 + 1e-8
        err_v = np.abs(fd_v - tr.v[k]).max()
        err_a = np.abs(fd_a - tr.a[k]).max()
        assert err_v <= tol_v, (name, j, err_v, tol_v)
        assert err_a <= tol_a, (name, j, err_a, tol_a)
        # the bound is not vacuous: it is small against the motion itself
        assert tol_v < 1e-3 * np.abs(tr.v[k]).max() and tol_a < 5e-3 * np.abs(tr.a[k]).max()
        checked += k.size
    assert checked == len(tr) - len(bounds)


def test_segments_and_evaluate_agree_with_samples(std):
    name, tr = std
    pts, bounds, _ = SPEC[name]
    assert len(tr.segments) == len(bounds) - 1
    for j, seg in enumerate(tr.segments):
        assert seg.t0 == pytest.approx(bounds[j] * H, abs=1e-15)
        assert seg.duration == pytest.approx((bounds[j + 1] - bounds[j]) * H, abs=1e-15)
        assert seg.start == pts[j] and seg.end == pts[j + 1]
        k = np.arange(bounds[j], bounds[j + 1] + 1)
        p, v, a, jerk = seg.evaluate(tr.t[k])
        np.testing.assert_allclose(p, tr.p[k], rtol=0, atol=1e-14)
        np.testing.assert_allclose(v, tr.v[k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(a, tr.a[k], rtol=0, atol=1e-10)
        # jerk: FD of the analytic acceleration, error h^2/6 |p^(5)| <= 1e-12/6 * 720 L / D^5 with h = 1e-6
        L = float(np.linalg.norm(np.subtract(pts[j + 1], pts[j])))
        e = 1e-6
        fd_j = (seg.evaluate(tr.t[k] + e)[2] - seg.evaluate(tr.t[k] - e)[2]) / (2 * e)
        np.testing.assert_allclose(jerk, fd_j, rtol=0, atol=e**2 / 6 * 720 * L / seg.duration**5 + 1e-4)


def test_segment_of_puts_shared_boundary_in_earlier_segment(gate):
    seg = gate.segment_of()
    assert seg[0] == 0 and seg[100] == 0 and seg[101] == 1 and seg[500] == 1 and seg[501] == 2 and seg[600] == 2
    assert np.all(np.diff(seg) >= 0)


def test_quintic_function():
    tau = np.linspace(0.0, 1.0, 11)
    s, ds, dds, ddds = trajectories.quintic(tau)
    es, eds, edds = s_law(tau)
    np.testing.assert_allclose(s, es, atol=1e-15)
    np.testing.assert_allclose(ds, eds, atol=1e-13)
    np.testing.assert_allclose(dds, edds, atol=1e-12)
    np.testing.assert_allclose(ddds, 60 - 360 * tau + 360 * tau**2, atol=1e-12)
    assert (s[0], s[-1], ds[0], ds[-1], dds[0], dds[-1]) == (0.0, 1.0, 0.0, 0.0, 0.0, 0.0)


def test_static_pose():
    tr = trajectories.standard("static:0,0,-0.8")
    assert len(tr) == 1 and tr.t[0] == 0.0
    assert tuple(tr.p[0]) == (0.0, 0.0, -0.8)
    assert np.all(tr.v == 0) and np.all(tr.a == 0)
    held = trajectories.static((0.05, -0.02, -0.7), duration=0.01)
    assert len(held) == 11 and held.t[-1] == 0.01
    assert np.all(held.p == np.array([0.05, -0.02, -0.7])) and np.all(held.v == 0) and np.all(held.a == 0)


@pytest.mark.parametrize("name", ["static:0,0", "static:0,0,x", "static:0,0,nan", "static:", "static:1,2,3,4"])
def test_bad_static_pose(name):
    with pytest.raises(DeltarodError, match=r"static pose .*expected static:X,Y,Z"):
        trajectories.standard(name)


def test_unknown_trajectory_name():
    with pytest.raises(DeltarodError, match=r"unknown trajectory 'zigzag'.*gate"):
        trajectories.standard("zigzag")


def test_from_segments_rejects_fractional_sample_durations():
    with pytest.raises(DeltarodError, match=r"not a positive whole number of samples"):
        trajectories.from_segments("x", [(0, 0, -0.8), (0.1, 0, -0.8)], [0.0005])
    with pytest.raises(DeltarodError, match=r"3 way-points need 2 durations"):
        trajectories.from_segments("x", [(0, 0, -0.8), (0.1, 0, -0.8), (0, 0, -0.8)], [0.1])


def test_trajectory_validation():
    t = np.array([0.0, 0.001, 0.001])
    p = np.zeros((3, 3))
    with pytest.raises(DeltarodError, match=r"not strictly increasing at sample 2 \(t = 0\.001 s\)"):
        trajectories.Trajectory(t, p, p, p)
    bad = p.copy()
    bad[1, 2] = np.nan
    with pytest.raises(DeltarodError, match=r"v is not finite at sample 1"):
        trajectories.Trajectory(np.arange(3.0), p, bad, p)
    with pytest.raises(DeltarodError, match=r"a must have shape \(3, 3\)"):
        trajectories.Trajectory(np.arange(3.0), p, p, np.zeros((2, 3)))


def test_time_scaled(gate):
    slow = gate.time_scaled(2.0)
    assert len(slow) == 1201 and slow.t[-1] == 1.2
    np.testing.assert_allclose(slow.p[::2], gate.p, atol=1e-15)
    np.testing.assert_allclose(slow.v[::2], gate.v / 2, atol=1e-13)
    np.testing.assert_allclose(slow.a[::2], gate.a / 4, atol=1e-11)
