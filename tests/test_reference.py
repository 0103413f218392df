"""The reference checks its own work: closures, power balance, statics by hand, forward consistency,
terms, and the generic closed-loop machinery on models that are not this robot."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from deltarod import preset
from deltarod.core import trajectories
from deltarod.core.errors import UnreachableError
from deltarod.core.trajectories import Trajectory
from deltarod.models import checks, reference, reference_terms
from deltarod.models import closed_loop as CL
from deltarod.robots.delta_rod import kinematics
from motions import long_gate as _long

SETS = ("paper", "paper-identified")
NAMES = trajectories.STANDARD_NAMES


@pytest.fixture(scope="module")
def refs():
    return {name: reference.build(preset(name)) for name in SETS}


@pytest.mark.parametrize("pset", SETS)
@pytest.mark.parametrize("name", NAMES)
def test_closure_residuals(refs, pset, name):
    """Every sample's q, v, a satisfy the seven point closures (Pinocchio's own kinematics)."""
    ref = refs[pset]
    pos, vel, acc = checks.closure_residuals(ref, ref.states(trajectories.standard(name)))
    assert pos < 1e-12 and vel < 1e-12 and acc < 1e-10, (pos, vel, acc)


@pytest.mark.parametrize("pset", SETS)
@pytest.mark.parametrize("name", NAMES)
def test_power_balance(refs, pset, name):
    """sum tau_i dtheta_i = dE/dt + rod damping power + friction power, to 1e-8 of the peak power."""
    ref = refs[pset]
    traj = trajectories.standard(name)
    st = ref.states(traj)
    rel, peak = checks.power_balance(ref, traj, st, ref.torques(traj, st))
    assert peak > 1.0  # the check is not vacuous
    assert rel < 1e-8, rel


def test_power_balance_detects_a_wrong_torque(refs):
    """The check can fail: 1 % more torque on one leg breaks the balance far beyond its tolerance."""
    ref = refs["paper"]
    traj = trajectories.standard("gate")
    st = ref.states(traj)
    tau = ref.torques(traj, st) * np.array([1.01, 1.0, 1.0])
    assert checks.power_balance(ref, traj, st, tau)[0] > 1e-4


def test_power_balance_sampled_trajectory(refs):
    """A trajectory read from a file has no analytic form: the sampled 4th-order check still holds to 1e-3."""
    ref = refs["paper"]
    g = trajectories.standard("gate")
    traj = Trajectory(g.t, g.p, g.v, g.a, name="from file")
    st = ref.states(traj)
    assert checks.power_balance(ref, traj, st, ref.torques(traj, st))[0] < checks.TOLERANCES["power_balance_sampled"]


def _static_by_hand(prm, P):
    """Holding torques (3,) N·m at P from the potential energy U(theta), written out by hand:
    tau = dU/dtheta = explicit part + J_r^-T dU/dP (virtual work, J_r tested against finite differences)."""
    g, a = prm.g, prm.a
    theta = kinematics.inverse_kinematics(prm, P[None])[0]
    # U = -g (m_a a/2 + m_b a) sum sin(theta_i)                     (arm centres; bar centres' elbow half)
    #   + g (3 m_b + m_p) z + g m_l1 (l1/2) z/l + g m_l2 (l - l2/2) z/l   (bars' platform half, platform, rods)
    explicit = -g * (prm.m_a * a / 2 + prm.m_b * a) * np.cos(theta)
    x, y, z = P
    l = np.linalg.norm(P)
    ez = np.array([0.0, 0.0, 1.0])
    d_zl = ez / l - z * P / l**3  # d(z/l)/dP
    grad = g * ((3 * prm.m_b + prm.m_p) * ez + prm.m_l1 * prm.l1 / 2 * d_zl + prm.m_l2 * (ez - prm.l2 / 2 * d_zl))
    J = kinematics.jacobian(prm, P[None], theta[None])[0]
    return explicit + np.linalg.solve(J.T, grad)


@pytest.mark.parametrize("pset", SETS)
@pytest.mark.parametrize("P", [(0.0, 0.0, -0.8), (0.1, -0.05, -0.75), (-0.15, 0.12, -0.9), (0.02, 0.2, -0.7)])
def test_statics_by_hand(refs, pset, P):
    P = np.array(P)
    tau = refs[pset].torques(trajectories.static(P))[0]
    assert np.abs(tau - _static_by_hand(preset(pset), P)).max() < 1e-10


def test_symmetric_pose_equal_torques(refs):
    tau = refs["paper"].torques(trajectories.static((0.0, 0.0, -0.8)))[0]
    assert tau[0] < 0  # holding the arms up
    assert np.ptp(tau) < 1e-12


@pytest.mark.parametrize("pset", SETS)
def test_vertical_rod_weight_on_platform(refs, pset):
    """Rod vertical, at rest: the prismatic slide passes no axial force, so the platform carries exactly the
    lower rod's weight m_l2 g (and nothing sideways)."""
    ref, prm = refs[pset], preset(pset)
    traj = trajectories.static((0.0, 0.0, -0.8))
    st = ref.states(traj)
    tau = ref.torques(traj, st)[0]
    data = ref.model.createData()
    lam = CL.constraint_forces(ref.loop, data, st.q[0], st.v[0], st.a[0], tau)
    k = ref.loop.names.index("rod_end")
    force_on_rod = lam[3 * k : 3 * k + 3]  # acts on the lower rod's end (point1), -lambda on the platform
    assert np.abs(force_on_rod - [0.0, 0.0, prm.m_l2 * prm.g]).max() < 1e-10


@pytest.mark.parametrize("pset", SETS)
def test_forward_consistency(refs, pset):
    """constraintDynamics, given the computed torques, returns the planned accelerations on every sample of gate."""
    ref = refs[pset]
    traj = trajectories.standard("gate")
    st = ref.states(traj)
    assert checks.forward_consistency(ref, st, ref.torques(traj, st)) < 1e-8


@pytest.mark.parametrize("pset", SETS)
@pytest.mark.parametrize("name", NAMES)
def test_terms_add_up(refs, pset, name):
    traj = trajectories.standard(name)
    ref = refs[pset]
    terms = ref.terms(traj)
    tau = ref.torques(traj)
    assert np.abs(terms.total - tau).max() < 1e-12
    assert np.abs(terms["rod_inertia"]).max() > 1e-3 and np.abs(terms["bars_gravity"]).max() > 0.1


def test_fast_path_matches_generic(refs):
    """The batched closed form equals the per-sample generic machinery (G, Newton positions, accelerations, torques)."""
    ref = refs["paper-identified"]
    traj = trajectories.standard("gate")
    st = ref.states(traj)
    tau = ref.torques(traj, st)
    data = ref.model.createData()
    for k in (0, 57, 300, 543):
        q, v, a = st.q[k], st.v[k], st.a[k]
        G = CL.velocity_map(ref.loop, data, q)
        assert np.abs(G - st.G[k]).max() < 1e-10
        act = list(ref.loop.actuated_v)
        q_guess = q.copy()
        for name, iq in ref.iq.items():  # perturb the passive angles and the slide
            if name.startswith(("bar_", "rod_")):
                q_guess[iq] += 0.01
        qs = CL.solve_positions(ref.loop, q_guess)
        assert np.abs(CL.residual(ref.loop, data, qs)).max() < 1e-12
        assert np.abs(CL.complete_velocity(ref.loop, data, q, v[act]) - v).max() < 1e-10
        assert np.abs(CL.complete_acceleration(ref.loop, data, q, v, a[act]) - a).max() < 1e-8
        assert np.abs(CL.inverse_dynamics(ref.loop, data, q, v, a) - tau[k]).max() < 1e-10


def test_no_closure_reduces_to_rnea():
    """A serial robot with no closures: the closed-loop inverse dynamics is Pinocchio's rnea."""
    from importlib.metadata import distribution

    dist = distribution("example-robot-data")
    urdf = next(f for f in dist.files if str(f).endswith("ur_description/urdf/ur5_robot.urdf"))
    model = pin.buildModelFromUrdf(str(dist.locate_file(urdf)))
    names = [model.names[j] for j in range(1, model.njoints)]
    loop = CL.from_model(model, [], names)
    data = loop.model.createData()
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = pin.randomConfiguration(model)
        v, a = rng.normal(size=model.nv), rng.normal(size=model.nv)
        assert np.abs(CL.inverse_dynamics(loop, data, q, v, a) - pin.rnea(model, model.createData(), q, v, a)).max() < 1e-12


FOURBAR = """<robot name="fourbar">
 <link name="ground"/>
 <link name="crank"><inertial><origin xyz="{h} 0 0"/><mass value="{m1}"/>
  <inertia ixx="0" ixy="0" ixz="0" iyy="{i1}" iyz="0" izz="{i1}"/></inertial></link>
 <link name="coupler"><inertial><origin xyz="{hd} 0 0"/><mass value="{mc}"/>
  <inertia ixx="0" ixy="0" ixz="0" iyy="{ic}" iyz="0" izz="{ic}"/></inertial></link>
 <link name="rocker"><inertial><origin xyz="{h} 0 0"/><mass value="{m3}"/>
  <inertia ixx="0" ixy="0" ixz="0" iyy="{i3}" iyz="0" izz="{i3}"/></inertial></link>
 <joint name="crank_joint" type="revolute"><parent link="ground"/><child link="crank"/><axis xyz="0 1 0"/>
  <limit lower="-4" upper="4" effort="1" velocity="1"/></joint>
 <joint name="coupler_joint" type="revolute"><parent link="crank"/><child link="coupler"/><origin xyz="{L} 0 0"/>
  <axis xyz="0 1 0"/><limit lower="-4" upper="4" effort="1" velocity="1"/></joint>
 <joint name="rocker_joint" type="revolute"><parent link="ground"/><child link="rocker"/><origin xyz="{d} 0 0"/>
  <axis xyz="0 1 0"/><limit lower="-4" upper="4" effort="1" velocity="1"/></joint>
</robot>"""


def test_planar_four_bar_by_hand():
    """A parallelogram four-bar (crank = rocker = L, coupler = ground = d) in a vertical plane: the coupler
    translates, so tau = (m1 L²/3 + m3 L²/3 + mc L²) q'' - g L (m1/2 + m3/2 + mc) cos q  (q about +y: z = -L sin q)."""
    L, d, m1, mc, m3, g = 0.3, 0.5, 1.2, 0.7, 0.9, 9.81
    urdf = FOURBAR.format(
        L=L, h=L / 2, d=d, hd=d / 2, m1=m1, mc=mc, m3=m3, i1=m1 * L**2 / 12, ic=mc * d**2 / 12, i3=m3 * L**2 / 12
    )
    model = pin.buildModelFromXML(urdf)
    loop = CL.from_model(model, [("tip", "coupler", (d, 0, 0), "rocker", (L, 0, 0))], ["crank_joint"])
    data = loop.model.createData()
    m = loop.model
    iq = {m.names[j]: m.joints[j].idx_q for j in range(1, m.njoints)}
    for q0, dq, ddq in ((0.9, 1.3, -2.0), (-1.2, -0.4, 3.0), (2.0, 0.0, 0.0)):
        guess = np.zeros(m.nq)
        guess[iq["crank_joint"]], guess[iq["coupler_joint"]], guess[iq["rocker_joint"]] = q0, -q0 + 0.05, q0 - 0.05
        q = CL.solve_positions(loop, guess)
        assert abs(q[iq["rocker_joint"]] - q0) < 1e-10 and abs(q[iq["coupler_joint"]] + q0) < 1e-10
        v = CL.complete_velocity(loop, data, q, [dq])
        a = CL.complete_acceleration(loop, data, q, v, [ddq])
        tau = CL.inverse_dynamics(loop, data, q, v, a)[0]
        hand = (m1 * L**2 / 3 + m3 * L**2 / 3 + mc * L**2) * ddq - g * L * (m1 / 2 + m3 / 2 + mc) * np.cos(q0)
        assert abs(tau - hand) < 1e-10


def test_unreachable_names_sample(refs):
    p = np.array([[0.0, 0.0, -0.8], [0.0, 0.0, -0.8], [-0.5, -0.9, -0.3]])  # the rod follows, legs 1 and 2 cannot reach
    traj = Trajectory(np.array([0.0, 0.001, 0.002]), p, np.zeros_like(p), np.zeros_like(p), name="bad")
    with pytest.raises(UnreachableError, match="sample 2") as info:
        refs["paper"].torques(traj)
    assert info.value.index == 2 and info.value.leg is not None and info.value.time == 0.002


def test_gate_peaks_plausible(refs):
    """Orientation figures (NOTES): ~9.8 N·m on leg 1 near t = 0.579 s, ~8.7 N·m on legs 2, 3 near 0.021 s."""
    traj = trajectories.standard("gate")
    tau = np.abs(refs["paper"].torques(traj))
    k = tau.argmax(axis=0)
    assert abs(tau[k[0], 0] - 9.8) < 0.05 and abs(traj.t[k[0]] - 0.579) < 0.003
    assert abs(tau[k[1], 1] - 8.7) < 0.05 and abs(traj.t[k[1]] - 0.021) < 0.003


def test_single_sample_terms(refs):
    """A one-sample trajectory (a controller's call) gives terms of shape (1, 3) that add up."""
    traj = trajectories.static((0.05, -0.02, -0.85))
    terms = refs["paper"].terms(traj)
    assert terms["bars_gravity"].shape == (1, 3)
    assert np.abs(terms.total - refs["paper"].torques(traj)).max() < 1e-12


# ------------------------------------------------------------------------------------------ the fast paths


@pytest.mark.parametrize("pset", SETS)
@pytest.mark.parametrize("name", NAMES)
def test_terms_in_one_pass_equal_rnea_group_by_group(refs, pset, name):
    """The terms from the bodies' spatial forces (one pass) equal those of Pinocchio's rnea run on each group's
    inertias alone (two batched rnea per group), term by term, to 1e-12 N·m (round-off: both are sums of a few
    hundred products of numbers below 10)."""
    ref = refs[pset]
    assert ref.bodies is not None  # the generated tree takes the one-pass path
    traj = trajectories.standard(name)
    st = ref.states(traj)
    fast, slow = ref.terms(traj, st), ref.terms_by_rnea(traj, st)
    for k in fast.names:
        assert np.abs(fast[k] - slow[k]).max() < 1e-12, k
    assert np.abs(fast["rod_inertia"]).max() > 1e-3 and np.abs(fast["arms_inertia"]).max() > 1e-3  # not vacuous


def test_a_tree_of_another_shape_takes_the_rnea_path(refs):
    """A tree the one-pass terms do not describe (here: a massive cross on a bar) is computed group by group."""
    ref = refs["paper"]
    model = pin.Model(ref.model)
    j = model.getJointId("bar_1_pos_swing")
    model.inertias[j] = pin.Inertia(0.05, np.zeros(3), np.eye(3) * 1e-4)
    assert reference_terms.bodies(model, ref.description.groups) is None
    assert reference_terms.bodies(ref.model, ref.description.groups) is not None
    split = dict(
        ref.description.groups, bars=ref.description.groups["bars"][1:], rod=ref.description.groups["rod"] + ("bar_1_neg",)
    )
    assert reference_terms.bodies(ref.model, split) is None  # one bar in another group than its leg's others


def test_blocks_give_the_one_block_results(refs):
    """A trajectory of several blocks (reference.BLOCK samples each) gives the states, torques and terms of the
    same computation in one block, bit for bit (every sample's arithmetic is the same)."""
    ref = refs["paper-identified"]
    traj = _long(26.4)  # three blocks and a part
    assert len(traj) > 2 * reference.BLOCK
    whole = reference._states(reference.reference_states.closed_form(ref.params, ref.layout, traj), ref.layout)
    st = ref.states(traj)
    for k in ("q", "v", "a", "G"):
        assert np.array_equal(getattr(st, k), getattr(whole, k)), k
    assert np.array_equal(ref.torques(traj), ref.torques(traj, whole))
    blocked, one = ref.terms(traj), ref.terms(traj, whole)
    assert all(np.array_equal(blocked[k], one[k]) for k in blocked.names)


def test_an_error_in_a_block_names_the_whole_trajectory_sample(refs, monkeypatch):
    """A refusal met inside a block is reported as the whole trajectory's (its sample, not the block's)."""
    ref = refs["paper"]
    traj = _long(26.4)  # three blocks and a part
    real = reference.reference_states.closed_form

    def refusing(params, lay, tr, checked=False, out=None):
        if tr.t[0] <= 20.0 <= tr.t[-1]:
            k = int(np.argmin(np.abs(tr.t - 20.0)))
            raise UnreachableError(f"singular at sample {k}", k, float(tr.t[k]))
        return real(params, lay, tr, checked, out)

    monkeypatch.setattr(reference.reference_states, "closed_form", refusing)
    for call in (ref.torques, ref.terms, ref.states):
        with pytest.raises(UnreachableError, match="sample 20000$") as info:
            call(traj)
        assert info.value.index == 20000


def test_the_vectorized_layout_takes_over_where_the_scalar_one_refuses(refs, monkeypatch):
    """Where the legs' scalar arithmetic (kinematics.leg_motion) refuses a pose that the vectorized layout
    accepts (they decide at round-off), the latter's joint motion is used: the same torques to 1e-12 N·m."""
    ref = refs["paper"]
    traj = trajectories.standard("gate")
    tau = ref.torques(traj)

    def refuse(*args, **kwargs):
        raise kinematics.NoSolution

    monkeypatch.setattr(kinematics, "leg_motion", refuse)
    assert np.abs(ref.torques(traj) - tau).max() < 1e-12
    st = ref.states(traj)
    assert np.abs(st.joints.theta - kinematics.trajectory_joints(ref.params, traj).theta).max() == 0


def test_the_states_depend_on_the_geometry_only(refs):
    """Two parameter sets equal in reference_states.GEOMETRY have the same states (every other key changed); each
    geometry key but the rod's lengths changes them (those decide whether the rod reaches: a motion a shorter rod cannot
    follow is refused). (The uncertainty study shares the states of draws that differ in masses only.)"""
    base = preset("paper-identified")
    traj = trajectories.standard("gate")
    st = reference.build(base).states(traj)
    others = {k: v for k, v in base.to_dict().items() if k not in reference.reference_states.GEOMETRY and isinstance(v, float)}
    changed = base.replace(**{k: v * 1.1 + 0.01 for k, v in others.items()})
    st2 = reference.build(changed).states(traj)
    assert all(np.array_equal(getattr(st, k), getattr(st2, k)) for k in ("q", "v", "a", "G"))
    for k in reference.reference_states.GEOMETRY:
        if k in ("l1", "l2"):
            short = base.replace(**{k: 0.3 * getattr(base, k)})
            with pytest.raises(UnreachableError, match="rod"):
                reference.build(short).states(traj)
            continue
        value = getattr(base, k)
        moved = base.replace(
            **{k: tuple(x + 1.0 for x in value) if k == "alpha_deg" else value * (1.002 if k != "l2" else 0.998)}
        )
        assert not np.array_equal(reference.build(moved).states(traj).q, st.q), k


def test_a_reference_with_another_model_reads_its_bodies_from_it(refs):
    """The one-pass terms' bodies come from the reference's own model: a reference given another model (as MuJoCo's
    matched one, with massive crosses) takes the rnea path."""
    ref = refs["paper"]
    model = pin.Model(ref.model)
    model.inertias[model.getJointId("rod_swing")] = pin.Inertia(1e-6, np.zeros(3), np.eye(3) * 1e-9)
    other = dataclasses.replace(ref, loop=dataclasses.replace(ref.loop, model=model))
    assert ref.bodies is not None and other.bodies is None
    traj = trajectories.standard("line")
    assert np.abs(other.terms(traj).total - other.torques(traj)).max() < 1e-12


def test_a_pose_out_of_reach_in_a_later_block_names_the_whole_trajectory_sample(refs):
    """The reach is checked block by block: a pose out of reach in the third block is reported as the whole
    trajectory's sample, as when the whole trajectory is checked at once."""
    traj = _long(26.4)  # three blocks and a part
    p = traj.p.copy()
    assert 2 * reference.BLOCK <= 20000 < 3 * reference.BLOCK
    p[20000] = (0.0, 0.0, -2.5)  # far below the legs and the rod
    bad = Trajectory(traj.t, p, traj.v, traj.a, name="bad")
    with pytest.raises(UnreachableError) as whole:
        kinematics.check_reach(refs["paper"].params, bad.p, bad.t)
    for call in (refs["paper"].torques, refs["paper"].terms, refs["paper"].states):
        with pytest.raises(UnreachableError) as info:
            call(bad)
        assert str(info.value) == str(whole.value) and info.value.index == 20000
