"""The compiled closed-loop walk (deltarod.models.compiled_loop): built once into deltarod's cache, it gives the
per-sample Pinocchio walk's states to round-off (the same Newton tolerance, 1e-13 m: q, v, a, G to 1e-10) and the
Delta's closed-form torques to 1e-10 N·m, refuses what the walk refuses at the same sample, hands over to the
Pinocchio walk where a check fails, and is simply absent — the numpy path used — where no C compiler is found."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import linkages as L
from deltarod import preset
from deltarod import robot as robot_api
from deltarod.analysis import joint_motion
from deltarod.core import trajectories
from deltarod.core.errors import UnreachableError
from deltarod.core.joint_trajectories import JointTrajectory, quintic_moves
from deltarod.models import batched_loop as BL
from deltarod.models import compiled_loop as CLK
from deltarod.models import generic, reference

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(CLK.library() is None, reason="no C compiler here (CI installs one: .ci/run)")


def _walked(robot: generic.Robot, motion: JointTrajectory) -> generic.States:
    """The per-sample Pinocchio walk (no batched and no compiled path)."""
    keep = robot.batched, robot.compiled
    robot.batched, robot.compiled = None, None
    try:
        return robot.states(motion)
    finally:
        robot.batched, robot.compiled = keep


def _same(a: generic.States, b: generic.States, tol: float = 1e-10) -> None:
    for name in ("q", "v", "a", "G"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.abs(x - y).max() < tol, (name, float(np.abs(x - y).max()))


class _Spy:
    """Records the ``good`` of each compiled walk (so a test knows the compiled path produced the samples)."""

    def __init__(self, robot: generic.Robot, monkeypatch, change=None):
        self.goods: list[int] = []
        real = robot.compiled.follow

        def follow(*args, **kwargs):
            res = real(*args, **kwargs)
            res = change(res) if change else res
            self.goods.append(res.good)
            return res

        monkeypatch.setattr(robot.compiled, "follow", follow)


@pytest.fixture(scope="module")
def delta():
    ref = reference.build(preset("paper"))
    return ref, generic.Robot(ref.robot_description())


def _motion(ref, robot, name: str):
    traj = trajectories.standard(name)
    jm = ref.states(traj).joints
    return traj, JointTrajectory(traj.t, jm.theta, jm.dtheta, jm.ddtheta, robot.joints, name)


@pytest.mark.parametrize("name", trajectories.STANDARD_NAMES)
def test_compiled_walk_equals_the_pinocchio_walk_and_the_closed_form(delta, name, monkeypatch):
    ref, robot = delta
    assert robot.compiled is not None and robot.solver_text().startswith("motions walked sample by sample in compiled C")
    traj, motion = _motion(ref, robot, name)
    spy = _Spy(robot, monkeypatch)
    st = robot.states(motion)
    assert spy.goods == [len(motion)]  # every sample from the compiled walk
    _same(st, _walked(robot, motion))
    assert np.abs(robot.torques(motion, st) - ref.torques(traj)).max() < 1e-10


@pytest.mark.parametrize("folder", ["five_bar", "four_bar_knee"])
def test_compiled_walk_equals_the_pinocchio_walk_on_the_shipped_robots(folder, monkeypatch):
    robot = robot_api.load(ROOT / "urdf" / folder)
    assert robot.compiled is not None
    for name in robot.description.motions:
        motion = joint_motion.resolve(name, robot)
        spy = _Spy(robot, monkeypatch)
        st = robot.states(motion)
        assert spy.goods == [len(motion)], name
        _same(st, _walked(robot, motion))


def test_compiled_walk_equals_the_numpy_path(delta):
    ref, robot = delta
    _, motion = _motion(ref, robot, "gate")
    compiled = robot.states(motion)
    keep = robot.compiled
    robot.compiled = None
    try:
        numpy_path = robot.states(motion)
    finally:
        robot.compiled = keep
    _same(compiled, numpy_path)


def test_the_pinocchio_walk_takes_over_where_a_check_fails(delta, monkeypatch):
    """A compiled result whose second half is garbage, trusted up to N//2: the states are still the walk's."""
    ref, robot = delta
    _, motion = _motion(ref, robot, "gate")
    N = len(motion)

    def garbage(res: BL.Result) -> BL.Result:
        rng = np.random.default_rng(1)
        Q, V, A, G = (np.array(x) for x in (res.Q, res.V, res.A, res.G))
        for x in (Q, V, A, G):
            x[N // 2 :] = rng.normal(size=x[N // 2 :].shape)
        return BL.Result(Q, V, A, G, N // 2)

    spy = _Spy(robot, monkeypatch, garbage)
    st = robot.states(motion)
    assert spy.goods == [N // 2]
    _same(st, _walked(robot, motion))


def test_a_tiny_branch_jump_stops_the_compiled_walk(delta):
    ref, robot = delta
    _, motion = _motion(ref, robot, "line")
    q0, _ = robot.follower.newton(robot.configuration(motion.q[0]), motion.q[0])
    args = (q0, motion.t, motion.q, motion.v, motion.a)
    assert robot.compiled.follow(*args, generic.BRANCH_JUMP).good == len(motion)
    assert robot.compiled.follow(*args, 1e-12).good == 1  # sample 1 moves more than 1e-12 from its prediction


def test_a_motion_beyond_reach_is_refused_at_the_same_sample():
    robot = generic.Robot(L.four_bar(ground=0.4, crank=0.3, coupler=0.35, rocker=0.3))
    assert robot.compiled is not None
    motion = quintic_moves("too-far", robot.joints, [[0.3], [2.8]], [0.4])
    with pytest.raises(UnreachableError) as compiled:
        robot.states(motion)
    with pytest.raises(UnreachableError) as walked:
        _walked(robot, motion)
    assert compiled.value.index == walked.value.index and 0 < walked.value.index < len(motion) - 1


def test_without_a_compiler_the_numpy_path_is_used(tmp_path, monkeypatch):
    """No compiler on the PATH and an empty cache: no library, nothing left in the cache, and the robot follows its
    motions by the numpy path with the same states."""
    monkeypatch.setenv("CC", "no-such-compiler-deltarod")
    monkeypatch.setenv("DELTAROD_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(CLK, "_state", {})
    assert CLK.library() is None
    assert not any((tmp_path / "cache").rglob("*.so"))
    robot = robot_api.load(ROOT / "urdf" / "five_bar")
    assert robot.compiled is None and robot.batched is not None
    assert robot.solver_text().startswith("motions solved whole")
    motion = joint_motion.resolve("five-bar-gate", robot)
    _same(robot.states(motion), _walked(robot, motion))


def test_the_library_is_built_once_into_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("DELTAROD_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(CLK, "_state", {})
    assert CLK.library() is not None
    built = sorted((tmp_path / "cache").iterdir())
    assert len(built) == 1 and built[0].name.startswith("closed_loop_walk-") and built[0].suffix == ".so"  # no temporaries
    stamp = built[0].stat().st_mtime_ns
    monkeypatch.setattr(CLK, "_state", {})
    assert CLK.library() is not None and built[0].stat().st_mtime_ns == stamp  # loaded, not built again


def _long_motion(ref, robot, seconds: float = 6.0):
    """The gate back and forth for ``seconds`` at 1 kHz (several segments once SEGMENT_SAMPLES is lowered)."""
    base = trajectories.STANDARD_WAYPOINTS["gate"]
    pts, durs = [base[0]], []
    for r in range(round(seconds / 0.6)):
        pts += list(base[1:] if r % 2 == 0 else tuple(reversed(base))[1:])
        durs += [0.1, 0.4, 0.1]
    traj = trajectories.from_segments("long gate", pts, durs)
    jm = ref.states(traj).joints
    return traj, JointTrajectory(traj.t, jm.theta, jm.dtheta, jm.ddtheta, robot.joints, "long gate")


@pytest.mark.parametrize("threads", [2, 3])
def test_segments_on_threads_equal_one_walk(delta, monkeypatch, threads):
    """A long motion walked in segments at once (their starts from the coarse walk, every junction checked) gives
    one walk's states to round-off and the closed form's torques (1e-10 N·m)."""
    ref, robot = delta
    traj, motion = _long_motion(ref, robot)
    q0, _ = robot.follower.newton(robot.configuration(motion.q[0]), motion.q[0])
    args = (q0, motion.t, motion.q, motion.v, motion.a, generic.BRANCH_JUMP)
    monkeypatch.setattr(CLK, "SEGMENT_SAMPLES", 1000)
    calls: list[int] = []
    real = robot.compiled._walk
    monkeypatch.setattr(robot.compiled, "_walk", lambda *a: calls.append(len(a[1])) or real(*a))
    seg = robot.compiled.follow(*args, threads=threads)
    assert len(calls) == 1 + threads and calls[0] < len(motion) // 32  # the coarse walk, then the segments
    one = real(*args)
    assert seg.good == one.good == len(motion)
    for name in ("Q", "V", "A", "G"):
        assert np.abs(getattr(seg, name) - getattr(one, name)).max() < 1e-10, name
    st = generic.States(seg.Q, seg.V, seg.A, seg.G)
    assert np.abs(robot.torques(motion, st) - ref.torques(traj)).max() < 1e-10


def test_a_junction_that_does_not_meet_falls_back_to_one_walk(delta, monkeypatch):
    """Where the walk before a segment does not arrive at its start (JUNCTION), the motion is walked whole: the same
    result as one thread, bit for bit."""
    ref, robot = delta
    _, motion = _long_motion(ref, robot)
    q0, _ = robot.follower.newton(robot.configuration(motion.q[0]), motion.q[0])
    args = (q0, motion.t, motion.q, motion.v, motion.a, generic.BRANCH_JUMP)
    monkeypatch.setattr(CLK, "SEGMENT_SAMPLES", 1000)
    monkeypatch.setattr(CLK, "JUNCTION", -1.0)  # no junction meets
    seg, one = robot.compiled.follow(*args, threads=2), robot.compiled.follow(*args)
    assert seg.good == one.good and all(np.array_equal(getattr(seg, k), getattr(one, k)) for k in ("Q", "V", "A", "G"))


def test_a_failure_in_a_later_segment_is_at_the_same_sample(delta, monkeypatch):
    """A check that fails in the second segment ends the trusted samples where one walk's end (a tiny branch jump
    there: the walk stops at the segment's second sample, as one walk stops at its first moving sample)."""
    ref, robot = delta
    _, motion = _long_motion(ref, robot)
    monkeypatch.setattr(CLK, "SEGMENT_SAMPLES", 1000)
    q0, _ = robot.follower.newton(robot.configuration(motion.q[0]), motion.q[0])
    N = len(motion)
    start = (N // 2) // CLK.COARSE * CLK.COARSE
    real = robot.compiled._walk

    def strict_second(q, t, qa, va, aa, jump):
        return real(q, t, qa, va, aa, 1e-12 if len(t) == N - start else jump)

    monkeypatch.setattr(robot.compiled, "_walk", strict_second)
    res = robot.compiled.follow(q0, motion.t, motion.q, motion.v, motion.a, generic.BRANCH_JUMP, threads=2)
    assert res.good == start + 1
