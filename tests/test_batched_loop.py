"""The whole-motion path of the generic closed-loop reference (deltarod.models.batched_kinematics, batched_lu,
batched_loop) against Pinocchio, numpy and the per-sample path it replaces.

Tolerances, and why:
- placements and point positions 1e-12 m: products of a few rotations of unit-size numbers, ~1e-15 each;
- Jacobian columns, velocities and classical accelerations 1e-10 (m/s, m/s², rad/s...) for joint rates and
  accelerations of order 1: the same algebra as Pinocchio's in a different order, ~1e-14;
- configuration rates against central differences of ``q(t) = integrate(q, t v + t²/2 a)`` with step h = 1e-4 s:
  truncation ~h² |q'''| / 6 ~ 1e-8 and round-off ~1e-16 / h ~ 1e-12 for q'; for q'' truncation ~h² / 12 ~ 1e-9 and
  round-off ~4e-16 / h² ~ 4e-8 (measured on 15 seeds: 2.2e-8 and 4.4e-8): tolerances 1e-7 (q') and 1e-6 (q'');
- the LU against ``np.linalg.solve``: 1e-10 relative on systems of condition number below 1e4;
- the batched against the per-sample path: both Newton to 1e-13 on the same closures, so ~1e-12; asked 1e-10.
"""

from __future__ import annotations

import functools
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import linkages as L
from deltarod import preset
from deltarod import robot as robot_api
from deltarod.analysis import joint_motion
from deltarod.core import trajectories
from deltarod.core.errors import UnreachableError
from deltarod.core.joint_trajectories import JointTrajectory, quintic_moves
from deltarod.models import batched_kinematics as BK
from deltarod.models import batched_loop as BL
from deltarod.models import batched_lu as LU
from deltarod.models import generic, reference

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Examples per test scale with the profile's max_examples (100 in ``ci``, 2000 in ``long``).
SCALE = settings().max_examples / 100
SEEDS = st.integers(0, 2**32 - 1)
ROOT = Path(__file__).resolve().parents[1]


def examples(n: int) -> int:
    return max(1, int(n * SCALE))


# ---------------------------------------------------------------------------------------------- robots and trees
@functools.cache
def _delta():
    ref = reference.build(preset("paper"))
    return ref, generic.Robot(ref.robot_description())


@functools.cache
def _shipped(folder: str):
    return robot_api.load(ROOT / "urdf" / folder)


def _unit(rng: np.random.Generator, n: int = 3) -> np.ndarray:
    x = rng.normal(size=n)
    return x / np.linalg.norm(x)


def _se3(rng: np.random.Generator) -> pin.SE3:
    x, y, z, w = _unit(rng, 4)
    return pin.SE3(pin.Quaternion(w, x, y, z).matrix(), rng.normal(0.0, 0.3, 3))


def _every_kind(seed: int) -> pin.Model:
    """A tree with every joint kind the batched kinematics handles, chained and branched, at random placements,
    one frame at a random placement on every joint."""
    rng = np.random.default_rng(seed)
    m = pin.Model()
    add = lambda parent, joint, name: m.addJoint(parent, joint, _se3(rng), name)  # noqa: E731
    ff = add(0, pin.JointModelFreeFlyer(), "ff")
    rx0 = add(0, pin.JointModelRX(), "rx0")
    ry = add(0, pin.JointModelRY(), "ry")
    rx = add(ff, pin.JointModelRX(), "rx")
    ru = add(rx, pin.JointModelRevoluteUnaligned(_unit(rng)), "ru")
    sp = add(ru, pin.JointModelSpherical(), "sph")
    add(sp, pin.JointModelPX(), "px")
    pu = add(ry, pin.JointModelPrismaticUnaligned(_unit(rng)), "pu")
    rz = add(pu, pin.JointModelRZ(), "rz")
    add(rz, pin.JointModelPY(), "py")
    ff2 = add(rz, pin.JointModelFreeFlyer(), "ff2")
    add(ff2, pin.JointModelRY(), "ry2")
    pz = add(ff, pin.JointModelPZ(), "pz")
    add(pz, pin.JointModelSpherical(), "sph2")
    add(rx0, pin.JointModelRZ(), "rz0")
    for j in range(1, m.njoints):
        m.addFrame(pin.Frame(f"f{j}", j, _se3(rng), pin.FrameType.OP_FRAME))
    return m


def _delta_model() -> pin.Model:
    return _delta()[0].robot_description().model


def _random_q(model: pin.Model, rng: np.random.Generator) -> np.ndarray:
    """A configuration: angles in [-pi, pi], prismatic joints in [-0.5, 0.5] m, unit quaternions, translations ~0.3 m."""
    q = np.zeros(model.nq)
    for j in range(1, model.njoints):
        jm = model.joints[j]
        i = jm.idx_q
        if jm.nq == 1:
            q[i] = rng.uniform(-np.pi, np.pi) if "R" in jm.shortname()[10:11] else rng.uniform(-0.5, 0.5)
        elif jm.nq == 4:
            q[i : i + 4] = _unit(rng, 4)
        else:
            assert jm.nq == 7, jm.shortname()
            q[i : i + 3] = rng.normal(0.0, 0.3, 3)
            q[i + 3 : i + 7] = _unit(rng, 4)
    return q


def _quaternion_columns(model: pin.Model):
    """(joint's first q index, first v index, is a free flyer) of every quaternion joint; the 1-D joints' (q, v)."""
    quats, ones = [], []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if jm.nq == 1:
            ones.append((jm.idx_q, jm.idx_v))
        else:
            quats.append((jm.idx_q, jm.idx_v, jm.nq == 7))
    return quats, ones


MODELS = {"delta": lambda seed: _delta_model(), "every kind": _every_kind}


# ---------------------------------------------------------------------------------------------- 1. kinematics
@pytest.mark.parametrize("which", list(MODELS))
@settings(max_examples=examples(15))
@given(seed=SEEDS)
def test_kinematics_equal_pinocchios_on_random_configurations(which, seed):
    model = MODELS[which](seed)
    tree = BK.tree_of(model)
    assert tree is not None
    rng = np.random.default_rng(seed)
    N = 3
    Q = np.stack([_random_q(model, rng) for _ in range(N)])
    V, A = rng.normal(size=(N, model.nv)), rng.normal(size=(N, model.nv))
    frames = list(range(len(model.frames)))
    pts = BK.points_of(model, tree, frames)
    R, p = BK.placements(tree, Q)
    x = BK.point_positions(pts, R, p)
    W, V0 = BK.motion_columns(tree, R, p)
    w, v0, al, a0 = BK.spatial_motion(tree, W, V0, V, A)
    acc = BK.point_accelerations(pts, x, w, v0, al, a0)
    data = model.createData()
    for n in range(N):
        pin.forwardKinematics(model, data, Q[n], V[n], A[n])
        pin.updateFramePlacements(model, data)
        pin.computeJointJacobians(model, data, Q[n])
        for j in range(model.njoints):
            s = tree.slot[j]
            assert np.abs(R[n, s] - data.oMi[j].rotation).max() < 1e-12, (model.names[j], n)
            assert np.abs(p[n, s] - data.oMi[j].translation).max() < 1e-12, (model.names[j], n)
        for i, f in enumerate(frames):
            s = pts.slot[i]
            assert np.abs(x[n, i] - data.oMf[f].translation).max() < 1e-12, (model.frames[f].name, n)
            # Jacobian columns: V0 + W × x on the columns that move the body, zero elsewhere
            cols = tree.support[s]
            J = pin.getFrameJacobian(model, data, f, LWA)[:3]
            mine = np.where(cols[:, None], V0[n] + np.cross(W[n], x[n, i]), 0.0)
            assert np.abs(mine.T - J).max() < 1e-10, (model.frames[f].name, n)
            vel = pin.getFrameVelocity(model, data, f, LWA)
            assert np.abs(mine.T @ V[n] - vel.linear).max() < 1e-10
            assert np.abs(v0[n, s] + np.cross(w[n, s], x[n, i]) - vel.linear).max() < 1e-10
            assert np.abs(w[n, s] - vel.angular).max() < 1e-10
            cla = pin.getFrameClassicalAcceleration(model, data, f, LWA)
            assert np.abs(acc[n, i] - cla.linear).max() < 1e-10, (model.frames[f].name, n)
            assert np.abs(al[n, s] - cla.angular).max() < 1e-10


@pytest.mark.parametrize("which", list(MODELS))
@settings(max_examples=examples(15))
@given(seed=SEEDS)
def test_configuration_rates_are_the_derivatives_of_the_integrated_curve(which, seed):
    model = MODELS[which](seed)
    tree = BK.tree_of(model)
    rng = np.random.default_rng(seed)
    N, h = 3, 1e-4
    Q = np.stack([_random_q(model, rng) for _ in range(N)])
    V, A = rng.normal(size=(N, model.nv)), rng.normal(size=(N, model.nv))
    dQ, ddQ = BK.configuration_rates(tree, Q, V, A)
    for n in range(N):
        q = lambda t: pin.integrate(model, Q[n], t * V[n] + 0.5 * t * t * A[n])  # noqa: E731, B023
        d1 = (q(h) - q(-h)) / (2 * h)
        d2 = (q(h) - 2 * q(0.0) + q(-h)) / (h * h)
        assert np.abs(dQ[n] - d1).max() < 1e-7
        assert np.abs(ddQ[n] - d2).max() < 1e-6


@pytest.mark.parametrize("which", list(MODELS))
@pytest.mark.parametrize("size", [0.5, 1e-3])
@settings(max_examples=examples(15))
@given(seed=SEEDS)
def test_integrate_and_distance_against_pinocchio(which, size, seed):
    """integrate: 1-D joints and every rotation as Pinocchio's (1e-12); a free flyer's translation within
    |dv|² (its first-order step R v against Pinocchio's R V(ω) v, |V(ω) - I| <= |ω|/2). distance: |Δq| of the 1-D
    joints (1e-12), the relative rotation's angle = |log3| on each angular column (1e-10), and a free flyer's local
    translation within |dv|² of |difference| (whose linear part is V(ω)⁻¹ of it)."""
    model = MODELS[which](seed)
    tree = BK.tree_of(model)
    rng = np.random.default_rng(seed)
    N = 4
    Qa = np.stack([_random_q(model, rng) for _ in range(N)])
    dv = size * rng.normal(size=(N, model.nv))
    mine = BK.integrate(tree, Qa, dv)
    quats, ones = _quaternion_columns(model)
    iq1, iv1 = (np.array([c[k] for c in ones], dtype=int) for k in (0, 1))
    for n in range(N):
        ref = pin.integrate(model, Qa[n], dv[n])
        assert np.abs(mine[n, iq1] - ref[iq1]).max(initial=0.0) < 1e-12
        for iq, iv, free in quats:
            qo = iq + (3 if free else 0)
            a, b = mine[n, qo : qo + 4], ref[qo : qo + 4]
            assert min(np.abs(a - b).max(), np.abs(a + b).max()) < 1e-12
            if free:
                bound = np.sum(dv[n, iv : iv + 6] ** 2)
                assert np.abs(mine[n, iq : iq + 3] - ref[iq : iq + 3]).max() <= bound
    Qb = np.stack([pin.integrate(model, Qa[n], dv[n]) for n in range(N)])
    dist = BK.distance(tree, Qa, Qb)
    for n in range(N):
        diff = pin.difference(model, Qa[n], Qb[n])
        assert np.abs(dist[n, iv1] - np.abs(diff[iv1])).max(initial=0.0) < 1e-12
        for _, iv, free in quats:
            ang = iv + (3 if free else 0)
            assert np.abs(dist[n, ang : ang + 3] - np.linalg.norm(diff[ang : ang + 3])).max() < 1e-10
            if free:
                bound = np.sum(dv[n, iv : iv + 6] ** 2)
                assert np.abs(dist[n, iv : iv + 3] - np.abs(diff[iv : iv + 3])).max() <= bound


@pytest.mark.parametrize("joint", [pin.JointModelRUBX(), pin.JointModelPlanar(), pin.JointModelTranslation()])
def test_tree_of_refuses_an_unsupported_joint(joint):
    m = pin.Model()
    j = m.addJoint(0, pin.JointModelRY(), pin.SE3.Identity(), "ry")
    m.addJoint(j, joint, pin.SE3.Identity(), "other")
    assert BK.tree_of(m) is None
    assert BK.unsupported_joint(m) == f"other ({joint.shortname()})"  # named, as the robot's summary says it
    m2 = pin.Model()
    m2.addJoint(0, pin.JointModelRY(), pin.SE3.Identity(), "ry")
    assert BK.tree_of(m2) is not None  # the same tree without it is handled
    assert BK.unsupported_joint(m2) is None


# ---------------------------------------------------------------------------------------------- 2. sparse LU
def _sparse_system(seed: int, k: int, density: float):
    """A random pattern (k, k) holding a random permutation (structurally nonsingular) and about ``density`` of the
    other entries; N members on that pattern: a reference and 10 % perturbations of it."""
    rng = np.random.default_rng(seed)
    pattern = rng.random((k, k)) < density
    pattern[np.arange(k), rng.permutation(k)] = True
    A_ref = np.where(pattern, rng.normal(size=(k, k)), 0.0)
    N = 6
    members = A_ref * (1.0 + 0.1 * rng.normal(size=(N, k, k)))
    members[0] = A_ref
    return rng, pattern, A_ref, members


@settings(max_examples=examples(60))
@given(seed=SEEDS, k=st.integers(1, 12), density=st.floats(0.05, 0.6), m=st.integers(1, 4))
def test_lu_solves_every_member_of_a_pattern(seed, k, density, m):
    rng, pattern, A_ref, members = _sparse_system(seed, k, density)
    if max(np.linalg.cond(a) for a in members) > 1e4:
        return  # ill-conditioned draws say nothing about the elimination (assume() would reject too many)
    pl = LU.plan(A_ref, pattern)
    assert pl is not None
    B = rng.normal(size=(len(members), k, m))
    X = LU.solve(LU.factor(pl, members), B)
    X_np = np.linalg.solve(members, B)
    assert np.abs(X - X_np).max() <= 1e-10 * np.abs(X_np).max()
    # one right-hand side at a time gives the same columns
    X1 = LU.solve(LU.factor(pl, members), B[:, :, :1])
    assert np.abs(X1[..., 0] - X[..., 0]).max() <= 1e-12 * np.abs(X_np).max()


@settings(max_examples=examples(30))
@given(seed=SEEDS, k=st.integers(2, 10), density=st.floats(0.2, 0.8), how=st.sampled_from(["row", "column", "rank"]))
def test_lu_plan_refuses_a_singular_reference(seed, k, density, how):
    rng, pattern, A_ref, _ = _sparse_system(seed, k, density)
    A = A_ref.copy()
    i, j = rng.choice(k, 2, replace=False)
    if how == "row":  # two equal rows
        A[i] = A[j]
        pattern[i] |= pattern[j]
        pattern[j] = pattern[i]
    elif how == "column":  # an empty column
        A[:, i] = 0.0
        pattern[:, i] = False
    else:  # rank k - 1, every entry in the pattern
        A = rng.normal(size=(k, k - 1)) @ rng.normal(size=(k - 1, k))
        pattern[:] = True
    assert LU.plan(A, pattern) is None


def test_lu_zero_pivot_gives_non_finite_solutions_without_a_warning():
    """A member whose pivot vanishes (the plan chosen on another) solves to inf/NaN, which the callers check; numpy
    says nothing (a warning would reach the command line's user)."""
    A_ref = np.array([[2.0, 1.0], [1.0, 3.0]])
    pl = LU.plan(A_ref, np.ones((2, 2), dtype=bool))
    members = np.stack([A_ref, np.array([[0.0, 1.0], [0.0, 3.0]])])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        X = LU.solve(LU.factor(pl, members), np.ones((2, 2, 1)))
    assert np.all(np.isfinite(X[0])) and not np.all(np.isfinite(X[1]))
    assert np.abs(X[0] - np.linalg.solve(A_ref, np.ones((2, 1)))).max() < 1e-15


def test_lu_plan_uses_fill_in():
    """An arrow matrix whose dense row and column come first: the plan's pivots avoid the fill or carry it."""
    k = 8
    A = np.eye(k) * 4.0
    A[0, :] = A[:, 0] = 1.0
    A[0, 0] = 4.0
    pl = LU.plan(A, A != 0)
    B = np.arange(k, dtype=float)[None, :, None]
    X = LU.solve(LU.factor(pl, A[None]), B)
    assert np.abs(X[0] - np.linalg.solve(A, B[0])).max() < 1e-14


# ---------------------------------------------------------------------------------------------- 3. batched = per-sample
class _Spy:
    """Wraps batched_loop.follow to record each Result's ``good`` (so a test knows the batched path was used)."""

    def __init__(self, monkeypatch, change=None):
        self.goods: list[int] = []
        real = BL.follow

        def follow(*args, **kwargs):
            res = real(*args, **kwargs)
            if change is not None:
                res = change(res)
            self.goods.append(res.good)
            return res

        monkeypatch.setattr(BL, "follow", follow)


def _all_batched(goods: list[int], N: int) -> bool:
    """Every block of the batched solve trusted whole, and together they cover the N samples (each block from the
    previous one's last sample)."""
    return sum(goods) - (len(goods) - 1) == N and all(g == BL.CHUNK for g in goods[:-1])


def _per_sample(robot: generic.Robot, motion: JointTrajectory) -> generic.States:
    keep = robot.batched
    robot.batched = None
    try:
        return robot.states(motion)
    finally:
        robot.batched = keep


def _assert_same(a: generic.States, b: generic.States, tol: float = 1e-10) -> None:
    for name in ("q", "v", "a", "G"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.abs(x - y).max() < tol, (name, float(np.abs(x - y).max()))


def _delta_motion(name: str) -> tuple[trajectories.Trajectory, JointTrajectory]:
    ref, robot = _delta()
    traj = trajectories.standard(name)
    jm = ref.states(traj).joints
    return traj, JointTrajectory(traj.t, jm.theta, jm.dtheta, jm.ddtheta, robot.joints, name)


@pytest.mark.parametrize("name", trajectories.STANDARD_NAMES)
def test_batched_path_equals_per_sample_path_and_closed_form_on_the_delta(name, monkeypatch):
    ref, robot = _delta()
    assert robot.batched is not None
    traj, motion = _delta_motion(name)
    monkeypatch.setattr(robot, "compiled", None)  # the numpy path (tests/test_compiled_loop.py: the C)
    spy = _Spy(monkeypatch)
    batched = robot.states(motion)
    assert _all_batched(spy.goods, len(motion))  # every sample from the batched solve
    _assert_same(batched, _per_sample(robot, motion))
    assert np.abs(robot.torques(motion, batched) - ref.torques(traj)).max() < 1e-10


@pytest.mark.parametrize("folder", ["five_bar", "four_bar_knee"])
def test_batched_path_equals_per_sample_path_on_the_shipped_robots(folder, monkeypatch):
    robot = _shipped(folder)
    assert robot.batched is not None
    assert robot.description.motions
    for name in robot.description.motions:
        motion = joint_motion.resolve(name, robot)
        monkeypatch.setattr(robot, "compiled", None)  # the numpy path (tests/test_compiled_loop.py: the C)
        spy = _Spy(monkeypatch)
        batched = robot.states(motion)
        assert _all_batched(spy.goods, len(motion)), name
        per = _per_sample(robot, motion)
        _assert_same(batched, per)
        assert np.abs(robot.torques(motion, batched) - robot.torques(motion, per)).max() < 1e-10


def test_a_long_motion_goes_in_blocks_that_equal_the_walk(monkeypatch):
    """Blocks of BL.CHUNK samples, each from the previous block's last sample: the same states as one block and as
    the per-sample walk (block size 100 on the 601-sample gate: 7 blocks)."""
    ref, robot = _delta()
    traj, motion = _delta_motion("gate")
    whole = robot.states(motion)
    monkeypatch.setattr(BL, "CHUNK", 100)
    monkeypatch.setattr(robot, "compiled", None)  # the numpy path (tests/test_compiled_loop.py: the C)
    spy = _Spy(monkeypatch)
    blocks = robot.states(motion)
    assert spy.goods == [100] * 6 + [7]  # 100 samples a block, the last sample of each repeated as the next's first
    _assert_same(blocks, whole)
    _assert_same(blocks, _per_sample(robot, motion))
    assert np.abs(robot.torques(motion, blocks) - ref.torques(traj)).max() < 1e-10


# ---------------------------------------------------------------------------------------------- 4. fallback
def test_follow_reports_a_branch_check_it_fails():
    ref, robot = _delta()
    _, motion = _delta_motion("line")
    q0, _ = robot.follower.newton(robot.configuration(motion.q[0]), motion.q[0])
    args = (robot.batched, robot.follower, q0, motion.t, motion.q, motion.v, motion.a)
    assert BL.follow(*args, generic.BRANCH_JUMP).good == len(motion)
    tiny = BL.follow(*args, 1e-12)
    assert tiny.good < len(motion)


def test_states_continue_sample_by_sample_after_the_last_trusted_sample(monkeypatch):
    _, robot = _delta()
    _, motion = _delta_motion("gate")
    N = len(motion)

    def garbage(res: BL.Result) -> BL.Result:
        rng = np.random.default_rng(0)
        Q, V, A, G = (np.array(x) for x in (res.Q, res.V, res.A, res.G))
        for x in (Q, V, A, G):
            x[N // 2 :] = rng.normal(size=x[N // 2 :].shape) * 10
        return BL.Result(Q, V, A, G, N // 2)

    monkeypatch.setattr(robot, "compiled", None)  # the numpy path (tests/test_compiled_loop.py: the C)

    spy = _Spy(monkeypatch, garbage)
    mixed = robot.states(motion)
    assert spy.goods == [N // 2]
    _assert_same(mixed, _per_sample(robot, motion))


def test_a_motion_beyond_reach_is_refused_at_the_same_sample_with_and_without_the_batched_path(monkeypatch):
    """A four-bar whose crank cannot turn past 2.373 rad (ground 0.4, crank 0.3, coupler 0.35, rocker 0.3 m: the
    coupler and the rocker stretch out there) driven from 0.3 to 2.8 rad."""
    desc = L.four_bar(ground=0.4, crank=0.3, coupler=0.35, rocker=0.3)
    robot = generic.Robot(desc)
    assert robot.batched is not None
    motion = quintic_moves("too-far", robot.joints, [[0.3], [2.8]], [0.4])
    monkeypatch.setattr(robot, "compiled", None)  # the numpy path (tests/test_compiled_loop.py: the C)
    spy = _Spy(monkeypatch)
    with pytest.raises(UnreachableError) as batched:
        robot.states(motion)
    assert spy.goods and spy.goods[0] < len(motion)
    with pytest.raises(UnreachableError) as per:
        _per_sample(robot, motion)
    assert batched.value.index == per.value.index
    assert 0 < per.value.index < len(motion) - 1
    assert f"at sample {per.value.index} " in str(batched.value)
    # the crank angle where it stops is just short of the limit
    assert 2.2 < motion.q[per.value.index, 0] < 2.38


# ---------------------------------------------------------------------------------------------- 5. levels
@settings(max_examples=examples(100))
@given(N=st.integers(1, 2000))
def test_levels_cover_every_sample_once_coarse_to_fine(N):
    levels = BL._levels(N)
    flat = np.concatenate(levels)
    assert np.array_equal(np.sort(flat), np.arange(N))
    assert 0 in levels[0] and N - 1 in levels[0]
    assert np.all(np.diff(levels[0]) <= BL.TOP_STRIDE)  # the top level's samples at most TOP_STRIDE apart
    known = np.asarray(levels[0])
    for lev in levels[1:]:
        assert lev.size
        pos = np.searchsorted(np.sort(known), lev)
        assert np.all(pos > 0) and np.all(pos < len(known))  # strictly between two earlier samples
        known = np.union1d(known, lev)
