"""Rod kinematics (paper Sections 2.2.2, 2.3 B, 2.4 B): both coordinate systems, their Jacobians against finite
differences, the printed variants against what they should be, rates along trajectories, Figure 6."""

from __future__ import annotations

import numpy as np
import pytest

from deltarod.core import trajectories
from deltarod.core.errors import DeltarodError
from deltarod.robots.delta_rod import rod

RNG = np.random.default_rng(20220320)
# points below the base, the z axis included
POINTS = np.vstack(
    [RNG.uniform([-0.3, -0.3, -1.0], [0.3, 0.3, -0.5], size=(40, 3)), [[0.0, 0.0, -0.8], [0.1, 0.0, -0.8], [0.0, -0.1, -0.7]]]
)


def fd_jacobian(f, x, h=1e-6):
    """Central-difference dF/dx (N, 3, 3) of a map (N, 3) -> (N, 3)."""
    J = np.empty((x.shape[0], 3, 3))
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        J[:, :, k] = (f(x + e) - f(x - e)) / (2 * h)
    return J


def test_system_1_round_trip_and_definition():
    phi = rod.inverse_1(POINTS)
    assert np.allclose(rod.forward_1(phi), POINTS, atol=1e-15, rtol=0)
    # theta is the angle between the rod and -z; phi the azimuth of its XY projection
    d = POINTS / np.linalg.norm(POINTS, axis=1)[:, None]
    assert np.allclose(np.cos(phi[:, 1]), -d[:, 2], atol=1e-15)
    assert np.allclose(phi[:, 2], np.arctan2(POINTS[:, 1], POINTS[:, 0]), atol=0)
    assert np.all((phi[:, 1] >= 0) & (phi[:, 1] < np.pi / 2))


def test_system_2_round_trip_and_eq_4():
    phi = rod.inverse_2(POINTS)
    x, y, z = POINTS.T
    assert np.allclose(phi[:, 1], -np.arctan(x / z), atol=1e-15)  # eq. (4) as printed
    assert np.allclose(phi[:, 2], -np.arctan(y / z), atol=1e-15)
    assert np.allclose(rod.forward_2(phi), POINTS, atol=1e-15, rtol=0)


def test_printed_eq_5_is_not_the_inverse_of_eq_4():
    phi = rod.inverse_2(POINTS)
    printed = rod.forward_2_printed(phi)
    l = phi[:, 0]
    assert np.allclose(printed[:, 2], l**2 * (POINTS[:, 2] / l) ** 2)  # l^2/(1+T) = z^2: m^2, and positive
    assert np.all(printed[:, 2] > 0)
    # with the true z, eq. 5's x = z tan(theta) has the wrong sign: x = -z tan(theta)
    off = np.abs(POINTS[:, 0]) > 1e-3
    assert np.allclose(-POINTS[:, 2] * np.tan(phi[:, 1]), POINTS[:, 0], atol=1e-15)
    assert np.all(np.sign(POINTS[off, 2] * np.tan(phi[off, 1])) == -np.sign(POINTS[off, 0]))


def test_printed_eq_3_and_eq_15():
    phi = rod.inverse_1(POINTS)
    # eq. (3) as printed measures theta from +z: the same point is at pi - theta
    alt = phi.copy()
    alt[:, 1] = np.pi - phi[:, 1]
    assert np.allclose(rod.forward_1_printed(alt), POINTS, atol=1e-15)
    # eq. (15) as printed inverts eq. (3) away from y = 0 (with l < 0 where y < 0)
    away = np.abs(POINTS[:, 1]) > 1e-3
    back = rod.forward_1_printed(rod.inverse_1_printed(POINTS[away]))
    assert np.allclose(back, POINTS[away], atol=1e-14)
    lp = rod.inverse_1_printed(POINTS[away])[:, 0]
    assert np.all(np.sign(lp) == np.sign(POINTS[away, 1]))
    # ... and at y = 0 it gives another point
    bad = rod.forward_1_printed(rod.inverse_1_printed(np.array([[0.1, 0.0, -0.8]])))
    assert np.abs(bad - [0.1, 0.0, -0.8]).max() > 0.05


def test_jacobian_t1_against_finite_differences():
    phi = rod.inverse_1(POINTS[:-3])  # off the axis: phi is defined
    assert np.allclose(rod.jacobian_t1(phi), fd_jacobian(rod.forward_1, phi), atol=1e-9, rtol=0)


def test_printed_jacobian_t1_has_a_sign_error_in_entry_1_3():
    phi = rod.inverse_1(POINTS[:-3])
    phi[:, 1] = np.pi - phi[:, 1]  # the printed eq. 3's theta
    true = fd_jacobian(rod.forward_1_printed, phi)  # = eq. (19) in matrix form
    printed = rod.jacobian_t1_printed(phi)
    diff = np.abs(printed - true) > 1e-8
    expected = np.zeros((3, 3), dtype=bool)
    expected[0, 2] = True
    assert np.array_equal(diff.any(axis=0), expected)
    assert np.allclose(printed[:, 0, 2], -true[:, 0, 2], atol=1e-9)


def test_jacobian_t2_against_finite_differences_and_its_inverse():
    phi = rod.inverse_2(POINTS)
    J = rod.jacobian_t2(phi)
    assert np.allclose(J, fd_jacobian(rod.forward_2, phi), atol=1e-9, rtol=0)
    assert np.allclose(rod.jacobian_t2_inverse(POINTS) @ J, np.eye(3), atol=1e-13)


def test_printed_jacobian_t2_is_not_the_jacobian():
    tr = trajectories.standard("line")
    ph, dph, _ = rod.rates_2(tr.p, tr.v, tr.a)
    k = slice(100, 400)
    printed = rod.jacobian_t2_printed(ph[k], dph[k])
    v_printed = np.einsum("nij,nj->ni", printed, dph[k])
    assert np.abs(v_printed - tr.v[k]).max() > 0.1  # it does not give the velocity ...
    v_true = np.einsum("nij,nj->ni", rod.jacobian_t2(ph[k]), dph[k])
    assert np.allclose(v_true, tr.v[k], atol=1e-14)  # ... the true Jacobian does (eq. 21)


def test_determinants_eq_22():
    phi1 = rod.inverse_1(POINTS)
    phi2 = rod.inverse_2(POINTS)
    assert np.allclose(rod.det_jacobian_t1(phi1), np.linalg.det(rod.jacobian_t1(phi1)), atol=1e-14)
    assert np.allclose(rod.det_jacobian_t2(phi2), np.linalg.det(rod.jacobian_t2(phi2)), atol=1e-14)
    on_axis = np.array([[0.0, 0.0, -0.8]])
    assert rod.det_jacobian_t1(rod.inverse_1(on_axis))[0] == 0.0  # theta = 0: singular
    assert rod.det_jacobian_t2(rod.inverse_2(on_axis))[0] == pytest.approx(-0.64)  # regular: -l^2 on the axis
    assert np.all(rod.det_jacobian_t2(phi2) < 0)
    # system 2 degenerates only as the rod becomes horizontal
    assert abs(rod.det_jacobian_t2(np.array([[1.0, np.pi / 2 - 1e-6, 0.0]]))[0]) < 1e-5


@pytest.mark.parametrize("name", ["gate", "line", "line-axis"])
def test_rates_system_2(name):
    tr = trajectories.standard(name)
    ph, dph, ddph = rod.rates_2(tr.p, tr.v, tr.a)
    assert np.all(np.isfinite(ph)) and np.all(np.isfinite(dph)) and np.all(np.isfinite(ddph))
    assert np.allclose(ph, rod.inverse_2(tr.p), atol=0)
    # dPhi = J_t2^-1 v
    assert np.allclose(dph, np.linalg.solve(rod.jacobian_t2(ph), tr.v[..., None])[..., 0], atol=1e-12)
    # ddPhi = d/dt dPhi, on the analytic segments
    _check_acceleration(tr, rod.rates_2, ddph)


@pytest.mark.parametrize("name", ["gate", "line", "line-axis"])
def test_rates_system_1(name):
    tr = trajectories.standard(name)
    ph, dph, ddph = rod.rates_1(tr.p, tr.v, tr.a)
    ok = np.hypot(tr.p[:, 0], tr.p[:, 1]) > 1e-3
    J = rod.jacobian_t1(ph[ok])
    assert np.allclose(dph[ok], np.linalg.solve(J, tr.v[ok][..., None])[..., 0], atol=1e-10)
    _check_acceleration(tr, rod.rates_1, ddph, ok)
    if name in ("gate", "line-axis"):  # both cross the z axis at their middle sample: system 1 is singular there
        mid = (len(tr) - 1) // 2
        assert ph[mid, 1] == 0.0 and np.isnan(dph[mid]).any()


def _check_acceleration(tr, rates, ddph, mask=None, h=1e-5):
    seg_of = tr.segment_of()
    idx = np.arange(len(tr)) if mask is None else np.flatnonzero(mask)
    idx = idx[(idx > 0) & (idx < len(tr) - 1)]
    plus, minus = np.empty((len(idx), 3)), np.empty((len(idx), 3))
    for s_i, seg in enumerate(tr.segments):
        sel = seg_of[idx] == s_i
        if not sel.any():
            continue
        t = tr.t[idx[sel]]
        for sign, out in ((1, plus), (-1, minus)):
            p, v, a, _ = seg.evaluate(t + sign * h)
            out[sel] = rates(p, v, a)[1]
    fd = (plus - minus) / (2 * h)
    scale = np.abs(ddph[idx]).max() + 1.0
    assert np.abs(fd - ddph[idx]).max() < 1e-6 * scale


def test_system_2_rejects_points_above_the_base():
    with pytest.raises(DeltarodError, match="below the base"):
        rod.inverse_2(np.array([[0.1, 0.0, 0.2]]))
    with pytest.raises(DeltarodError, match="1 and 2"):
        rod.motion(trajectories.standard("line"), system=3)


def test_figure_6_line():
    """The paper's Figure 6: along ``line`` phi_1 = atan2(y, x) is continuous (x = 0.1 never vanishes); the
    "big mutation" comes from the printed eq. (15) (theta jumps by about pi where y changes sign); system 2
    moves smoothly."""
    rep = rod.singularity_report(trajectories.standard("line"))
    assert rep.steps_1[2] < 0.01  # no jump of phi in system 1 ...
    assert rep.steps_1_printed[1] > 2.5 and rep.at_1_printed == 250  # ... but eq. 15 as printed jumps
    assert max(rep.steps_2) < 0.01
    assert not rep.singular_1
    assert rep.min_sin_theta_1 > 0.1
    assert rep.min_det_2 > 0.6
    assert "system 2" in rep.summary()


@pytest.mark.parametrize("name", ["line-axis", "gate"])
def test_figure_6_through_the_axis(name):
    tr = trajectories.standard(name)
    rep = rod.singularity_report(tr)
    mid = (len(tr) - 1) // 2
    assert rep.singular_1 and rep.min_sin_theta_1 == 0.0 and rep.at_min_1 == mid
    assert rep.steps_1[2] >= np.pi / 2 - 1e-12  # phi_1 jumps where the path crosses the axis
    assert max(rep.steps_2) < 0.01  # system 2: no jump
    assert rep.min_det_2 > 0.5
