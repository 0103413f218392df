"""The exact reference of any closed-loop robot (deltarod.models.generic): against the Delta's closed form, against
hand statics, 6D welds against 3D points, internal freedoms, and refusals naming the sample.

Tolerances: the generic and the closed-form paths solve the same equations by different means (Newton to 1e-13 and
LU solves against closed forms), so torques of ~10 N·m agree to ~1e-12; the issue asks 1e-10 N·m. Power balance:
1e-8 of peak power (energies differentiated to ~1e-12 along the analytic motion)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg
from hypothesis import Phase, given, settings
from hypothesis import strategies as st

import linkages as L
from deltarod import robot as robot_api
from deltarod.core import params as P
from deltarod.core.errors import DeltarodError, UnreachableError
from deltarod.core.joint_trajectories import JointTrajectory, quintic_moves
from deltarod.core.trajectories import standard
from deltarod.models import assembly, generic, reference, robot_checks
from deltarod.models import closed_loop as CL


def _delta(preset: str):
    ref = reference.build(P.preset(preset))
    return ref, generic.Robot(ref.robot_description())


def _joint_motion(ref, traj) -> JointTrajectory:
    jm = ref.states(traj).joints
    return JointTrajectory(traj.t, jm.theta, jm.dtheta, jm.ddtheta, tuple(ref.description.actuated), traj.name)


@pytest.mark.parametrize("preset", ["paper", "paper-identified"])
@pytest.mark.parametrize("name", ["gate", "line", "line-axis"])
def test_generic_path_equals_the_deltas_closed_form(preset, name):
    ref, robot = _delta(preset)
    traj = standard(name)
    motion = _joint_motion(ref, traj)
    st = robot.states(motion)
    closed = ref.terms(traj)
    terms = robot.terms(motion, st)
    assert np.abs(terms.total - closed.total).max() < 1e-10
    assert np.abs(robot.torques(motion, st) - closed.total).max() < 1e-10
    for group in ("arms", "bars", "platform"):
        for part in ("gravity", "inertia"):
            assert np.abs(terms[f"{group}_{part}"] - closed[f"{group}_{part}"]).max() < 1e-10, (group, part)
    # the rod's damping is a term of its own in the Delta's terms, part of `damping` in the generic ones
    assert np.abs(terms["rod_gravity"] + terms["rod_inertia"] - closed["rod_gravity"] - closed["rod_inertia"]).max() < 1e-10
    assert np.abs(terms["damping"] + terms["friction"] - closed["rod_damping"] - closed["friction"]).max() < 1e-10


def test_the_delta_as_any_robot_reports_its_mobility_and_passes_its_checks():
    ref, robot = _delta("paper")
    mob = robot.mobility()
    assert (mob.rows, mob.rank, mob.mobility, mob.actuated, mob.internal) == (21, 21, 3, 3, 0)
    motion = quintic_moves("m", robot.joints, [[0.2, 0.3, 0.1], [0.5, 0.1, 0.4]], [0.1])
    checks = robot_checks.run_all(robot, motion)
    assert all(c.passed and c.applies for c in checks), [(c.name, c.value) for c in checks]


def test_task_space_motion_gives_the_deltas_motor_angles():
    ref, robot = _delta("paper")
    desc = ref.robot_description()
    m = desc.model
    platform = m.frames[m.getFrameId("platform")]
    m.addFrame(__import__("pinocchio").Frame("end_effector", platform.parentJoint, platform.placement, platform.type))
    robot = generic.Robot(type(desc)(**{**desc.__dict__, "end_effector": "end_effector"}))
    traj = standard("line")
    motion = robot.task_motion(traj)
    jm = ref.states(traj).joints
    assert np.abs(motion.q - jm.theta).max() < 1e-11
    assert np.abs(motion.v - jm.dtheta).max() < 1e-9
    assert np.abs(motion.a - jm.ddtheta).max() < 1e-7


@pytest.mark.parametrize("weld", [False, True])
def test_four_bar_statics_equal_the_hand_derivation(weld):
    robot = generic.Robot(L.four_bar(weld=weld))
    mob = robot.mobility()
    assert (mob.rows, mob.rank, mob.mobility, mob.internal) == ((6, 3, 1, 0) if weld else (3, 2, 1, 0))
    for theta in (0.0, 0.7, 2.0, 4.0):
        rest = quintic_moves("rest", ("crank",), [[theta], [theta]], [0.001])
        expected = L.four_bar_static_torque(0.4, 0.1, 0.35, 0.3, (0.5, 0.8, 0.6), theta)
        assert abs(robot.torques(rest)[0, 0] - expected) < 1e-9


def test_a_6d_weld_and_a_3d_point_give_the_same_torques():
    motion = quintic_moves("m", ("crank",), [[0.3], [2.5], [0.8]], [0.25, 0.25])
    a = generic.Robot(L.four_bar(weld=False, damping=0.01)).torques(motion)
    b = generic.Robot(L.four_bar(weld=True, damping=0.01)).torques(motion)
    assert np.abs(a - b).max() < 1e-10


@given(
    m=st.integers(1, 24),
    n=st.integers(1, 24),
    rank=st.integers(0, 24),
    seed=st.integers(0, 2**32 - 1),
    repeated=st.lists(st.tuples(st.integers(0, 23), st.sampled_from([-2.0, 0.5, 1.0])), max_size=4),
)
def test_the_closure_rows_kept_are_those_a_pivoted_qr_keeps(m, n, rank, seed, repeated):
    """The Follower's independent closure rows (closed_loop.independent_rows, numpy only) are chosen as LAPACK's
    column-pivoted QR of J_pas^T (scipy.linalg.qr, pivoting=True) chooses them, on random matrices of every shape
    and rank, with rows repeated or scaled copies of others (as redundant closure rows are): at each step a row of the
    longest part orthogonal to those chosen (to 1e-9 relative), and the rows LAPACK picks wherever no two rows tie.
    An exact copy (factor 1) ties: there LAPACK's pick follows its norms' round-off, which depends on the BLAS
    kernel and the rows' places in memory (seen on AMD EPYC: the copy's twin), and deltarod's is the first of
    equals."""
    rng = np.random.default_rng(seed)
    r = min(rank, m, n)
    A = rng.normal(size=(m, r)) @ rng.normal(size=(r, n)) * rng.uniform(0.1, 2.0, size=(m, 1))
    ties = False
    for k, factor in repeated:
        if k < m and m > 1:
            A[k] = A[(k + 1) % m] * factor
            ties |= factor == 1.0
    kept = CL.rank(A)
    rows = CL.independent_rows(A, kept)
    assert CL.rank(A[rows]) == kept  # the rows kept span what all of them span
    chosen: list[int] = []  # greedy: each kept row is one of the longest orthogonal to the ones before it
    for _ in range(kept):
        Q = np.linalg.qr(A[chosen].T)[0] if chosen else np.zeros((n, 0))
        rest = A - (A @ Q) @ Q.T
        norms = np.linalg.norm(rest, axis=1)
        norms[chosen] = -1.0
        best = [i for i in rows if i not in chosen and norms[i] >= (1 - 1e-9) * norms.max()]
        assert best, (chosen, rows)
        chosen.append(best[0])
    if not ties:
        piv = scipy.linalg.qr(A.T, pivoting=True, mode="economic")[2] if A.size else np.zeros(0, dtype=int)
        assert rows.tolist() == sorted(piv[:kept].tolist())


@settings(max_examples=12, deadline=None, phases=(Phase.explicit, Phase.generate))  # each example ~0.5 s: no shrinking
@given(
    crank=st.floats(0.05, 0.12),
    coupler=st.floats(0.3, 0.45),
    rocker=st.floats(0.25, 0.4),
    masses=st.tuples(st.floats(0.0, 2.0), st.floats(0.01, 2.0), st.floats(0.01, 2.0)),
    moves=st.lists(st.floats(-6.0, 6.0), min_size=1, max_size=3),
)
def test_random_four_bars_balance_power_and_agree_across_closures(crank, coupler, rocker, masses, moves):
    ground = 0.4
    if crank + ground > coupler + rocker or crank + max(coupler, rocker) > ground + min(coupler, rocker) + 0.05:
        return  # not a crank-rocker with margin: the crank cannot turn fully (Grashof)
    kw = dict(ground=ground, crank=crank, coupler=coupler, rocker=rocker, masses=masses, damping=0.02)
    waypoints = np.cumsum([0.3] + moves)[:, None]
    motion = quintic_moves("m", ("crank",), waypoints, [0.1] * len(moves))
    a, b = generic.Robot(L.four_bar(**kw)), generic.Robot(L.four_bar(weld=True, **kw))
    tau = a.torques(motion)
    assert np.abs(tau - b.torques(motion)).max() < 1e-10 * max(1.0, np.abs(tau).max())
    st_ = a.states(motion)
    pb, peak, _ = robot_checks.power_balance(a, motion, st_, tau)
    assert pb < 1e-8, (pb, peak)


@pytest.mark.parametrize("axial", [0.0, 1e-4])
def test_a_rod_between_ball_joints_spins_by_the_no_internal_motion_rule(axial):
    robot = generic.Robot(L.rssr(axial))
    mob = robot.mobility()
    assert (mob.mobility, mob.actuated, mob.internal) == (2, 1, 1)
    assert (mob.inertia_ratio > 1e-6) == (axial > 0)
    motion = quintic_moves("m", ("motor",), [[0.0], [0.6], [0.1]], [0.2, 0.2])
    st_ = robot.states(motion)
    # the rule: the passive rates have no component along the internal freedom
    data = robot.model.createData()
    pas = list(robot.loop.passive_v)
    for k in range(0, len(motion), 50):
        N = CL.null_basis(CL.jacobian(robot.loop, data, st_.q[k])[:, pas], len(pas))
        assert N.shape[1] == 1
        assert abs(float(N[:, 0] @ st_.v[k, pas])) < 1e-12
    checks = {c.name: c for c in robot_checks.run_all(robot, motion, st_)}
    assert checks["power balance"].value < 1e-8
    assert checks["closure velocity residual"].passed
    fc = checks["forward consistency"]
    assert fc.applies == (axial == 0.0)
    assert fc.passed if axial == 0.0 else fc.status == "n/a"


def test_a_motion_the_linkage_cannot_follow_is_refused_naming_the_sample():
    robot = generic.Robot(L.four_bar(crank=0.1, coupler=0.2, rocker=0.15, ground=0.3))  # a double rocker: limited crank
    motion = quintic_moves("m", ("crank",), [[0.3], [3.0]], [0.2])
    with pytest.raises(UnreachableError, match=r"at sample \d+ \(t = [0-9.]+ s \(crank = "):
        robot.states(motion)


def test_a_jump_of_assembly_mode_is_refused():
    robot = generic.Robot(L.four_bar())
    t = np.array([0.0, 0.001, 0.002])
    q = np.array([[0.3], [0.3], [3.0]])  # the crank jumps by 2.7 rad between two samples
    motion = JointTrajectory(t, q, np.zeros((3, 1)), np.zeros((3, 1)), ("crank",), "jump")
    with pytest.raises(UnreachableError, match="sample 2"):
        robot.states(motion)


def test_a_motion_of_other_joints_is_refused_in_one_line():
    robot = generic.Robot(L.four_bar())
    motion = quintic_moves("m", ("elbow",), [[0.0], [0.1]], [0.01])
    with pytest.raises(DeltarodError, match="actuated through crank") as err:
        robot.states(motion)
    assert "\n" not in str(err.value)


# ---------------------------------------------------------------------------------------------------- assembly
def _flat_four_bar(folder, ground=0.4, crank=0.1, coupler=0.25):
    """A four-bar in the example-parallel-robots convention whose URDF zero configuration is closed and singular: the
    crank stands up from the origin (about y), the coupler and the rocker lie on one line from the crank's tip to the
    rocker's pivot at (ground, 0, 0) (stretched: the crank at the end of its range, the elbow and the rocker free to
    first order). Newton from there does nothing: the neutral configuration is its own assembly, a singular one."""
    E, G_ = np.array([0.0, 0.0, crank]), np.array([ground, 0.0, 0.0])
    u = (G_ - E) / np.linalg.norm(G_ - E)
    rocker = float(np.linalg.norm(G_ - E)) - coupler
    xyz = lambda v: " ".join(repr(float(x)) for x in v)  # noqa: E731
    bar = lambda m, c: (  # noqa: E731  a bar of mass m (kg) with its centre at c (m, in its link's frame)
        f'<inertial><origin xyz="{xyz(c)}"/><mass value="{m}"/>'
        '<inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial>'
    )
    joint = lambda n, p, c, at, kind="revolute": (  # noqa: E731
        f'<joint name="{n}" type="{kind}"><parent link="{p}"/><child link="{c}"/><origin xyz="{xyz(at)}"/>'
        + ('<axis xyz="0 1 0"/><limit effort="10" velocity="10"/>' if kind == "revolute" else "")
        + "</joint>"
    )
    urdf = (
        '<robot name="flat">'
        '<link name="base"/>'
        f'<link name="crank">{bar(0.4, E / 2)}</link>'
        f'<link name="coupler">{bar(0.6, coupler * u / 2)}</link>'
        f'<link name="rocker">{bar(0.5, -rocker * u / 2)}</link>'
        '<link name="coupler_end"/><link name="rocker_end"/>'
        + joint("motor", "base", "crank", np.zeros(3))
        + joint("elbow", "crank", "coupler", E)
        + joint("rock", "base", "rocker", G_)
        + joint("coupler_end_frame", "coupler", "coupler_end", coupler * u, "fixed")
        + joint("rocker_end_frame", "rocker", "rocker_end", -rocker * u, "fixed")
        + "</robot>\n"
    )
    folder.mkdir()
    (folder / "robot.urdf").write_text(urdf)
    (folder / "robot.yaml").write_text("closed_loop: [['coupler_end', 'rocker_end']]\ntype: ['3d']\nname_mot: ['motor']\n")
    return folder


def test_a_robot_whose_neutral_configuration_is_a_singular_assembly_is_assembled_elsewhere(tmp_path):
    """Newton from the neutral configuration lands on a singular pose (there: mobility 1 with 1 spurious internal
    freedom, and the crank cannot move), so the robot is assembled from the first perturbed start that is regular
    (deltarod.models.assembly); there the crank drives the loop, with no internal freedom, and a motion passes its
    checks. Loading twice gives the same configuration (the perturbations are deterministic)."""
    folder = _flat_four_bar(tmp_path / "flat")
    robot = robot_api.load(folder)
    loop, data = robot.loop, robot.model.createData()
    neutral = pin.neutral(robot.model)
    assert np.abs(CL.residual(loop, data, neutral)).max() < 1e-15  # closed as written ...
    at_neutral = CL.mobility(loop, data, CL.solve_positions(loop, neutral, free_actuated=True))
    assert (at_neutral.mobility, at_neutral.internal, at_neutral.determined) == (1, 1, False)  # ... and singular
    mob = robot.mobility()
    assert (mob.rows, mob.rank, mob.mobility, mob.internal, mob.determined) == (3, 2, 1, 0, True)
    a = robot.assembly
    assert a.chosen >= 1 and a.first is not None and not a.first.determined
    assert "singular configuration" in a.text() and f"perturbed start {a.chosen}" in a.text()
    assert np.array_equal(robot_api.load(folder).q_assembled, robot.q_assembled)
    # well away from the singular pose: the passive joints' Jacobian is well conditioned there
    s = np.linalg.svd(CL.jacobian(loop, data, robot.q_assembled)[[0, 2]][:, list(loop.passive_v)], compute_uv=False)
    assert s[-1] > 0.05 * s[0], s
    # a small crank move away from the singular pose passes every check
    start = float(robot.actuated_positions(robot.q_assembled)[0])
    away = np.sign(start - float(robot.actuated_positions(neutral)[0]))
    motion = quintic_moves("away", ("motor",), [[start], [start + 0.05 * away], [start]], [0.1, 0.1])
    checks = {c.name: c for c in robot_checks.run_all(robot, motion)}
    assert all(c.passed and c.applies for c in checks.values()), [(c.name, c.value) for c in checks.values()]


def test_a_regular_assembly_is_kept_and_an_over_actuated_robot_is_said_to_be_one():
    robot = generic.Robot(L.four_bar())
    assert (robot.assembly.tried, robot.assembly.chosen) == (0, 0)  # regular at once: no perturbed start tried
    assert robot.assembly.text().startswith("assembled by Newton from the description's starting configuration (q0)")
    desc = L.four_bar()
    both = generic.Robot(dataclasses.replace(desc, actuated=("crank", "rocker")))  # 1 degree of freedom, 2 motors
    mob = both.mobility()
    assert (mob.mobility, mob.actuated, mob.determined) == (1, 2, False)
    assert "the actuators do not determine the motion" in mob.text()
    assert both.assembly.tried == assembly.TRIES and both.assembly.chosen == 0  # kept: no start is better
    assert "over- or under-actuated" in both.assembly.text()
    q = both.actuated_positions(both.q_assembled)
    motion = quintic_moves("m", ("crank", "rocker"), [q, q + 0.01], [0.05])
    with pytest.raises(UnreachableError, match="at sample 0 .*cannot move independently"):
        both.states(motion)
