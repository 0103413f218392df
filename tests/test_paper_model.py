"""The paper's model (the ``paper`` model of docs/specification.md) and its four switches, against the exact
reference and against the paper's own equations coded independently here."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from deltarod import preset
from deltarod.core import trajectories
from deltarod.core.errors import DeltarodError, UnreachableError
from deltarod.core.terms import TERM_NAMES
from deltarod.core.trajectories import Trajectory
from deltarod.models import paper_model as pm
from deltarod.models import reference
from deltarod.robots.delta_rod import kinematics, rod

PARAM_SETS = ("paper", "paper-identified")
TRAJS = ("gate", "line", "line-axis")
ALL_FIXES = [frozenset(c) for n in range(5) for c in itertools.combinations(pm.SWITCHES, n)]
EZ = np.array([0.0, 0.0, 1.0])


def diagonal() -> Trajectory:
    """A move in x, y and z at once, off both axes: theta and phi of system 2 both change (the metric's
    cross term acts)."""
    return trajectories.from_segments("diagonal", [(-0.1, -0.12, -0.78), (0.12, 0.1, -0.85), (0.05, -0.1, -0.75)], [0.3, 0.2])


def trajectory(name: str) -> Trajectory:
    return diagonal() if name == "diagonal" else trajectories.standard(name)


@pytest.fixture(scope="module")
def refs():
    return {name: reference.build(preset(name)) for name in PARAM_SETS}


@pytest.fixture(scope="module")
def ref_terms(refs):
    return {(ps, tn): refs[ps].terms(trajectories.standard(tn)) for ps in PARAM_SETS for tn in TRAJS}


def sample(tr: Trajectory, n: int) -> Trajectory:
    return Trajectory(tr.t[n : n + 1], tr.p[n : n + 1], tr.v[n : n + 1], tr.a[n : n + 1], name=f"{tr.name}[{n}]")


# ------------------------------------------------------------------------------------------ against the reference
@pytest.mark.parametrize("ps", PARAM_SETS)
@pytest.mark.parametrize("tn", TRAJS + ("diagonal",))
def test_all_switches_equal_the_reference_term_by_term(ps, tn, ref_terms, refs):
    ref = ref_terms[(ps, tn)] if tn in TRAJS else refs[ps].terms(diagonal())
    model = pm.terms(preset(ps), trajectory(tn), "all")
    for name in TERM_NAMES:
        err = np.abs(model[name] - ref[name]).max(axis=0)  # per leg
        assert np.all(err < 1e-9), f"{name}: {err}"
    assert np.abs(model.total - ref.total).max() < 1e-9


@pytest.mark.parametrize("ps", PARAM_SETS)
@pytest.mark.parametrize("tn", TRAJS)
def test_upper_arm_and_gravity_terms_without_switches(ps, tn, ref_terms):
    """The upper arm is exact in the paper; every gravity part (the pose at rest) is exact too, the platform's
    apart (the paper has no platform mass): the half-and-half split is exact statics, and the rod's potential
    uses the angle from vertical (specification repair)."""
    ref = ref_terms[(ps, tn)]
    model = pm.terms(preset(ps), trajectories.standard(tn))
    for name in ("arms_gravity", "arms_inertia", "bars_gravity", "rod_gravity", "rod_damping", "friction"):
        assert np.abs(model[name] - ref[name]).max() < 1e-12, name
    assert np.all(model["platform_gravity"] == 0) and np.all(model["platform_inertia"] == 0)


@pytest.mark.parametrize("ps", PARAM_SETS)
@pytest.mark.parametrize("point", [(0.0, 0.0, -0.8), (0.1, -0.05, -0.75), (-0.15, 0.12, -0.9)])
def test_static_pose_with_platform_mass_equals_the_reference(ps, point, refs):
    # three samples: Reference.terms fails on a one-sample trajectory (rneaInParallel returns a 1-D array then)
    st = trajectories.static(point, duration=0.002)
    ref = refs[ps].terms(st)
    model = pm.terms(preset(ps), st, "platform-mass")
    assert np.abs(model.total - ref.total).max() < 1e-10
    for name in TERM_NAMES:
        assert np.abs(model[name] - ref[name]).max() < 1e-10, name
    one = trajectories.static(point)  # the single-sample path, against the reference's torques
    assert np.abs(pm.torques(preset(ps), one, "platform-mass") - refs[ps].torques(one)).max() < 1e-10
    if ps == "paper" and point == (0.0, 0.0, -0.8):
        assert model.total[0] == pytest.approx([-3.22695535] * 3, abs=1e-8)


@pytest.mark.parametrize("tn", TRAJS)
def test_rod_with_both_rod_switches_equals_the_reference_rod(tn, ref_terms):
    """paper-identified has c_d = 0.233: the slide damping is exercised."""
    params = preset("paper-identified")
    tr = trajectories.standard(tn)
    ref = ref_terms[("paper-identified", tn)]
    fix = {"rod-inertia", "rod-metric"}
    model = pm.terms(params, tr, fix)
    for name in ("rod_gravity", "rod_inertia", "rod_damping"):
        assert np.abs(model[name] - ref[name]).max() < 1e-10, name
    ref_rod = ref.group("rod")
    state = pm.rod_state(params, tr, fix)
    assert np.abs(state.tau - ref_rod).max() < 1e-10
    # the same by hand: F = J_t2^-T xi (eq. 33), tau = J^-T F (eq. 34 repaired)
    J2 = rod.jacobian_t2(state.phi2)
    F = np.linalg.solve(np.swapaxes(J2, 1, 2), state.xi[..., None])[..., 0]
    assert np.allclose(F, state.F, atol=1e-12)
    jm = kinematics.trajectory_joints(params, tr)
    tau = np.linalg.solve(np.swapaxes(jm.J, 1, 2), F[..., None])[..., 0]
    assert np.abs(tau - ref_rod).max() < 1e-10
    assert np.abs(state.xi_damping[:, 0]).max() > 0.01  # damping really is there


def test_each_switch_moves_the_model_towards_the_reference_where_it_acts(ref_terms):
    """Each switch alone fixes exactly the terms it is about, and leaves the others as the paper has them."""
    params, tr = preset("paper-identified"), trajectories.standard("line")
    ref = ref_terms[("paper-identified", "line")]
    base = pm.terms(params, tr)
    touched = {
        "rod-inertia": ("rod_inertia",),
        "rod-metric": ("rod_inertia",),
        "platform-mass": ("platform_gravity", "platform_inertia"),
        "exact-bars": ("bars_inertia",),
    }
    for switch, names in touched.items():
        model = pm.terms(params, tr, {switch})
        for name in TERM_NAMES:
            if name in names:
                assert np.abs(model[name] - base[name]).max() > 1e-6, (switch, name)
            else:
                assert np.array_equal(model[name], base[name]), (switch, name)
        if switch in ("platform-mass", "exact-bars"):
            for name in names:
                assert np.abs(model[name] - ref[name]).max() < 1e-10, (switch, name)


# ------------------------------------------------------------------------------------------ the paper's equations
def eq39(params, tr):
    """Eqs. (36)-(39) coded from the paper with the specification's repairs, using the kinematics module's J."""
    jm = kinematics.trajectory_joints(params, tr)
    I_u = params.I_m + params.m_a * params.a**2 / 3 + params.m_b * params.a**2  # eq. (36)
    F = 3 * params.m_b * (tr.a + params.g * EZ)  # eqs. (37)-(39): 3 m_b (a_p - g_vec)
    tau_p = np.linalg.solve(np.swapaxes(jm.J, 1, 2), F[..., None])[..., 0]
    return (
        I_u * jm.ddtheta
        - params.a * params.g * (params.m_a / 2 + params.m_b) * np.cos(jm.theta)
        + tau_p
        + params.f_v * jm.dtheta
        + params.f_c * np.sign(jm.dtheta)
    )


@pytest.mark.parametrize("ps", PARAM_SETS)
@pytest.mark.parametrize("tn", TRAJS)
def test_traditional_model_is_eq_39(ps, tn):
    params, tr = preset(ps), trajectories.standard(tn)
    model = pm.terms(params, tr, rod=False)
    for name in ("rod_gravity", "rod_inertia", "rod_damping"):
        assert np.all(model[name] == 0)
    assert np.abs(model.total - eq39(params, tr)).max() < 1e-12
    assert np.abs(pm.torques(params, tr, rod=False) - model.total).max() < 1e-14


def lagrangian_by_hand(params, q, dq, fix):
    """L = Gamma - E of the rod in system 2 (eqs. 25-31), rod direction d = P/l from the forward map (eq. 5
    corrected), dd/dt by complex-step differentiation, E = sum of m g z of the rods' centres: independent of
    the model's formulas."""
    l, th, ph = q
    dl, dth, dph = dq

    h = 1e-30
    d_th = np.imag(_forward_c(th + 1j * h, ph)) / h
    d_ph = np.imag(_forward_c(th, ph + 1j * h)) / h
    dd = d_th * dth + d_ph * dph
    I1 = params.m_l1 * params.l1**2 / 3
    if "rod-inertia" in fix:  # integral of m_l2/l2 r^2 dr over [l - l2, l]
        I2 = params.m_l2 * (l**3 - (l - params.l2) ** 3) / (3 * params.l2)
    else:
        I2 = params.m_l2 * params.l2**2 / 3 + params.m_l2 * (l - params.l2) ** 2  # eq. (26)
    w2 = dd @ dd if "rod-metric" in fix else dth**2 + dph**2
    kinetic = 0.5 * (I1 + I2) * w2 + 0.5 * params.m_l2 * dl**2
    d = _forward_c(th, ph)
    potential = params.g * (params.m_l1 * params.l1 / 2 + params.m_l2 * (l - params.l2 / 2)) * d[2]  # m g z of centres
    return kinetic - potential


def _forward_c(t, f):
    t1, t2 = np.tan(t), np.tan(f)
    s = np.sqrt(1 + t1 * t1 + t2 * t2)
    return np.array([t1 / s, t2 / s, -1 / s])


def _d5(f, x0, h):
    return (-f(x0 + 2 * h) + 8 * f(x0 + h) - 8 * f(x0 - h) + f(x0 - 2 * h)) / (12 * h)


@pytest.mark.parametrize(
    "fix",
    [frozenset(), {"rod-inertia"}, {"rod-metric"}, {"rod-inertia", "rod-metric"}],
    ids=["paper", "rod-inertia", "rod-metric", "both"],
)
@pytest.mark.parametrize("tn", TRAJS + ("diagonal",))
def test_xi_is_the_euler_lagrange_expression(fix, tn):
    """xi (eq. 32) against d/dt dL/d(dq) - dL/dq + (c_d dl, 0, 0) by finite differences along the analytic path."""
    params = preset("paper-identified")
    tr = trajectory(tn)
    state = pm.rod_state(params, tr, fix)
    seg_of = tr.segment_of()

    def q_dq(t, seg):
        p, v, a, _ = seg.evaluate(np.atleast_1d(t))
        ph, dph, _ = rod.rates_2(p, v, a)
        return ph[0], dph[0]

    for n in (37, 120, 250, 299, 333, 461):
        seg = tr.segments[seg_of[n]]
        t0 = tr.t[n]

        def momentum(t, k, seg=seg):
            q, dq = q_dq(t, seg)
            e = np.zeros(3)
            e[k] = 1e-2  # L is quadratic in dq: the central difference is exact
            return (lagrangian_by_hand(params, q, dq + e, fix) - lagrangian_by_hand(params, q, dq - e, fix)) / 2e-2

        q0, dq0 = q_dq(t0, seg)
        el = np.empty(3)
        for k in range(3):
            e = np.zeros(3)
            e[k] = 1.0
            dLdq = _d5(lambda s, q0=q0, e=e, dq0=dq0: lagrangian_by_hand(params, q0 + s * e, dq0, fix), 0.0, 1e-4)
            el[k] = _d5(lambda t, k=k: momentum(t, k), t0, 2e-4) - dLdq
        el[0] += params.c_d * dq0[0]
        assert np.allclose(state.xi[n], el, atol=1e-7, rtol=1e-7), (n, state.xi[n], el)
        # the model's own Lagrangian is the same function
        assert pm.lagrangian(params, q0, dq0, fix)[0] == pytest.approx(lagrangian_by_hand(params, q0, dq0, fix), abs=1e-13)


def test_xi_gravity_is_the_potential_gradient_and_printed_partials():
    """Eq. (32)'s printed dR/dtheta, with its sin(arctan(sqrt T))/sqrt T, equals the smooth form off the axis."""
    params = preset("paper")
    tr = trajectories.standard("line")
    state = pm.rod_state(params, tr)
    l, th, ph = state.phi2.T
    T = np.tan(th) ** 2 + np.tan(ph) ** 2
    K = params.m_l1 * params.l1 / 2 + params.m_l2 * (l - params.l2 / 2)
    common = np.sin(np.arctan(np.sqrt(T))) / ((1 + T) * np.sqrt(T))
    dR_dth = -K * params.g * common * np.tan(th) / np.cos(th) ** 2
    dR_dph = -K * params.g * common * np.tan(ph) / np.cos(ph) ** 2
    dR_dl_grav = params.m_l2 * params.g * np.cos(np.arctan(np.sqrt(T)))
    assert np.allclose(state.xi_gravity, np.column_stack([-dR_dl_grav, -dR_dth, -dR_dph]), atol=1e-12)


@pytest.mark.parametrize("fix", ALL_FIXES, ids=lambda f: ",".join(sorted(f)) or "none")
def test_nothing_is_nan_through_the_axis(fix):
    params = preset("paper-identified")
    tr = trajectories.standard("line-axis")
    model = pm.terms(params, tr, fix)
    for name in TERM_NAMES:
        assert np.all(np.isfinite(model[name])), name
    state = pm.rod_state(params, tr, fix)
    for field in ("phi2", "dphi2", "ddphi2", "xi", "xi_gravity", "xi_inertia", "xi_damping", "F", "tau"):
        assert np.all(np.isfinite(getattr(state, field))), field
    assert np.all(np.isfinite(state.phi1))
    mid = (len(tr) - 1) // 2
    assert state.phi2[mid, 1] == 0.0 and state.phi2[mid, 2] == 0.0
    one = pm.terms(params, sample(tr, mid), fix)  # the single-sample path on the axis
    assert all(np.all(np.isfinite(one[name])) for name in TERM_NAMES)


@pytest.mark.parametrize("fix", [frozenset(), frozenset(pm.SWITCHES), {"rod-metric", "exact-bars"}])
def test_single_sample_path_equals_the_array_path(fix):
    params = preset("paper-identified")
    for tn in TRAJS:
        tr = trajectories.standard(tn)
        full = pm.terms(params, tr, fix)
        for n in (0, 1, 77, 250, len(tr) - 2):
            one = pm.terms(params, sample(tr, n), fix)
            for name in TERM_NAMES:
                assert one[name].shape == (1, 3)
                assert np.allclose(one[name][0], full[name][n], atol=1e-13, rtol=0), (tn, n, name)
            assert np.allclose(pm.torques(params, sample(tr, n), fix)[0], full.total[n], atol=1e-13)


def test_terms_add_up_and_torques_agree():
    params, tr = preset("paper-identified"), trajectories.standard("gate")
    for fix in ALL_FIXES:
        model = pm.terms(params, tr, fix)
        assert np.abs(pm.torques(params, tr, fix) - model.total).max() < 1e-13


def test_power_balance_of_the_rod():
    """tau . dtheta = F . v: the rod's actuator torques do the work of the platform's force on it."""
    params, tr = preset("paper-identified"), trajectories.standard("line")
    state = pm.rod_state(params, tr, "all")
    jm = kinematics.trajectory_joints(params, tr)
    assert np.allclose(np.sum(state.tau * jm.dtheta, axis=1), np.sum(state.F * tr.v, axis=1), atol=1e-12)


# ------------------------------------------------------------------------------------------ inputs and errors
def test_parse_fix():
    assert pm.parse_fix("") == frozenset()
    assert pm.parse_fix("none") == frozenset()
    assert pm.parse_fix("all") == frozenset(pm.SWITCHES)
    assert pm.parse_fix(" rod-inertia , exact-bars ") == {"rod-inertia", "exact-bars"}
    with pytest.raises(DeltarodError) as exc:
        pm.parse_fix("rod-inertia,rod-mass")
    msg = str(exc.value)
    assert "'rod-mass'" in msg and all(s in msg for s in pm.SWITCHES)
    with pytest.raises(DeltarodError, match="all"):
        pm.parse_fix("all,rod-metric")
    with pytest.raises(DeltarodError, match="bogus"):
        pm.terms(preset("paper"), trajectories.static((0, 0, -0.8)), {"bogus"})
    with pytest.raises(DeltarodError):
        pm.parse_fix(None)  # type: ignore[arg-type]
    # text is accepted wherever switches are
    st = trajectories.static((0.05, 0.0, -0.8))
    assert np.array_equal(pm.torques(preset("paper"), st, "platform-mass"), pm.torques(preset("paper"), st, {"platform-mass"}))


def test_out_of_reach_names_the_sample():
    params = preset("paper")
    good = trajectories.standard("line")
    p = good.p.copy()
    p[123] = (0.0, 0.0, -1.5)  # beyond the legs
    bad = Trajectory(good.t, p, good.v, good.a, name="bad")
    with pytest.raises(UnreachableError) as exc:
        pm.terms(params, bad)
    assert exc.value.index == 123
    with pytest.raises(UnreachableError):
        pm.torques(params, trajectories.static((0.0, 0.0, -1.5)))
    with pytest.raises(UnreachableError):
        pm.rod_state(params, trajectories.static((0.0, 0.0, -1.5)))
