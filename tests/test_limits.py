"""A wrong answer is an error, never an output: the non-finite check, the physical bounds of parameters and
motions (the reference, the paper model and MuJoCo refuse the same inputs with the same message), the size
budgets, and how values are echoed in messages (docs/robustness.md)."""

from __future__ import annotations

import importlib.util
import math
import re
import time

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deltarod import viz
from deltarod.analysis import logs, studies
from deltarod.cli import main
from deltarod.core import limits, params, trajectories
from deltarod.core.errors import DeltarodError, NonFiniteError, SizeError, UnreachableError, number, require_finite, shown
from deltarod.core.trajectories import Trajectory
from deltarod.models import paper_model, reference
from deltarod.robots.delta_rod import kinematics
from motions import SINGULAR_A, SINGULAR_POSE, SINGULAR_V

PAPER = params.preset("paper")
HAS_MUJOCO = importlib.util.find_spec("mujoco") is not None


@pytest.fixture(scope="module")
def ref():
    return reference.build(PAPER)


def one_sample(p, v=(0.0, 0.0, 0.0), a=(0.0, 0.0, 0.0), t=0.0, name="pose") -> Trajectory:
    return Trajectory(
        np.array([t]), np.array([p], dtype=float), np.array([v], dtype=float), np.array([a], dtype=float), name=name
    )


# ------------------------------------------------------------------------------------------ require_finite
def test_require_finite_names_the_first_bad_sample_its_time_leg_and_input():
    t = np.arange(6) / 1000
    tau = np.zeros((6, 3))
    tau[4, 0] = np.inf
    tau[3, 1] = np.nan  # the first bad sample is 3, leg 2
    with pytest.raises(NonFiniteError) as info:
        require_finite("some torques", tau, t, lambda i: f"input #{i}")
    e = info.value
    assert (e.index, e.time) == (3, 0.003)
    msg = str(e)
    assert msg.startswith("some torques is not finite at sample 3 (t = 0.003 s): nan, leg 2; the input there: input #3")
    assert "docs/robustness.md" in msg


def test_require_finite_over_named_arrays_reports_the_earliest_and_its_name():
    good = np.ones((5, 3))
    late, early = good.copy(), good.copy()
    late[4, 2] = np.nan
    early[2, 0] = -np.inf
    with pytest.raises(NonFiniteError, match=r"^x \(term b\) is not finite at sample 2: -inf, leg 1") as info:
        require_finite("x", {"a": late, "b": early, "c": np.arange(5)})
    assert info.value.index == 2 and info.value.time is None
    require_finite("x", {"a": good, "n": np.arange(5)})  # finite (and integer) arrays pass


def _nan_at(k: int):
    def patched(self, model, st, gravity_only=False, no_gravity=False):
        out = real_rnea(self, model, st, gravity_only, no_gravity)
        out[k, 0] = np.nan
        return out

    return patched


real_rnea = reference.Reference._rnea
real_terms = reference.Reference._terms


def _nan_term_at(k: int):
    def patched(self, st):
        out = real_terms(self, st)
        out["bars_inertia"][k, 1] = np.nan
        return out

    return patched


def test_the_reference_refuses_a_non_finite_result_naming_sample_and_pose(monkeypatch, ref):
    gate = trajectories.standard("gate")
    monkeypatch.setattr(reference.Reference, "_rnea", _nan_at(250))
    monkeypatch.setattr(reference.Reference, "_terms", _nan_term_at(250))
    for call in (ref.torques, ref.terms, ref.terms_by_rnea):
        with pytest.raises(NonFiniteError, match=r"^reference torques.* is not finite at sample 250 \(t = 0\.25 s\)") as info:
            call(gate)
        assert "the input there: P = (" in str(info.value) and "trajectory 'gate'" in str(info.value)
        assert info.value.index == 250


def test_the_paper_model_and_the_joints_refuse_a_non_finite_result(monkeypatch):
    gate = trajectories.standard("gate")
    real = paper_model._evaluate

    def nan_term(*args, **kwargs):
        T, parts = real(*args, **kwargs)
        T["arms_inertia"][1][7] = np.nan
        return T, parts

    monkeypatch.setattr(paper_model, "_evaluate", nan_term)
    for call in (paper_model.terms, paper_model.torques):
        with pytest.raises(NonFiniteError, match=r"^paper model torques.* at sample 7 \(t = 0\.007 s\): nan, leg 2"):
            call(PAPER, gate)
    monkeypatch.undo()
    real_jm = kinematics.joint_motion

    def nan_joints(*args):
        jm = real_jm(*args)
        jm.ddtheta[9, 2] = np.inf
        return jm

    monkeypatch.setattr(kinematics, "joint_motion", nan_joints)
    with pytest.raises(NonFiniteError, match=r"^joint motion \(term ddtheta\) is not finite at sample 9"):
        kinematics.trajectory_joints(PAPER, gate)


def test_a_non_finite_result_is_one_line_and_nothing_is_written(monkeypatch, tmp_path):
    monkeypatch.setattr(reference.Reference, "_rnea", _nan_at(3))
    monkeypatch.setattr(reference.Reference, "_terms", _nan_term_at(3))
    for extra in ([], ["--terms", str(tmp_path / "terms.csv")]):
        r = CliRunner().invoke(main, ["torques", "--trajectory", "line", "--out", str(tmp_path / "t.csv"), *extra])
        assert r.exit_code == 2 and r.stdout == ""
        lines = r.stderr.splitlines()
        assert len(lines) == 1 and "reference torques" in lines[0] and "sample 3 (t = 0.003 s)" in lines[0], r.stderr
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------------------------ the same refusals
ENGINES = ["reference", "paper", "paper exact"] + (["mujoco"] if HAS_MUJOCO else [])


def _engine_torques(engine: str, ref, tr):
    if engine == "reference":
        return ref.torques(tr)
    if engine == "mujoco":
        return _mj(ref).torques(tr)
    return paper_model.torques(PAPER, tr, "all" if engine == "paper exact" else "")


_MJ = {}


def _mj(ref):
    from deltarod.models import mujoco_reference

    if "m" not in _MJ:
        _MJ["m"] = mujoco_reference.build(PAPER)
    return _MJ["m"]


def _outcome(engine, ref, tr):
    try:
        tau = _engine_torques(engine, ref, tr)
    except DeltarodError as exc:
        return type(exc).__name__, str(exc)
    assert np.all(np.isfinite(tau))
    return "ok", None


@pytest.mark.parametrize(
    "tr, fragment",
    [
        (one_sample((0, 0, 0.6)), "at or above the base at sample 0 (t = 0 s): z = 0.6 m"),  # the legs reach it
        (one_sample((0, 0, 0.0)), "at or above the base"),
        (one_sample((0, 0, -0.8), v=(0, 0, 1e3)), "platform speed 1000 m/s at sample 0"),
        (one_sample((0, 0, -0.8), v=(1e200, 1e200, 0)), "platform speed 1.41421e+200 m/s"),
        (one_sample((0, 0, -0.8), a=(2e5, 0, 0)), "platform acceleration 200000 m/s²"),
        (one_sample((0, 0, -0.8), t=1e300), "time 1e+300 s is beyond"),
        (one_sample((0, 0, -2.0)), "rod cannot reach"),
    ],
)
@pytest.mark.parametrize("engine", ENGINES)
def test_every_engine_refuses_an_absurd_motion_with_the_same_message(ref, tr, fragment, engine):
    kind, msg = _outcome(engine, ref, tr)
    assert kind != "ok" and fragment in msg, msg
    assert (kind, msg) == _outcome("reference", ref, tr)


@settings(derandomize=True, max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    x=st.floats(-0.7, 0.7),
    y=st.floats(-0.7, 0.7),
    z=st.floats(-1.3, 0.9),
    speed=st.sampled_from([0.0, 1.0, 99.0, 101.0, 1e4]),
    acc=st.sampled_from([0.0, 50.0, 9.9e4, 1.1e5]),
)
def test_the_models_accept_and_refuse_the_same_motions(ref, x, y, z, speed, acc):
    """Random poses around the workspace and beyond it (above the base, out of the rod's and the legs' reach),
    at speeds and accelerations on both sides of the bounds: each engine gives torques, or the same error."""
    d = np.array([0.6, -0.8, 0.0])
    tr = one_sample((x, y, z), v=tuple(speed * d), a=tuple(acc * d[::-1]))
    outcomes = {e: _outcome(e, ref, tr) for e in ENGINES}
    assert len(set(outcomes.values())) == 1, outcomes


# ------------------------------------------------------------------------------------------ parameter bounds
BOUNDS = [  # key, largest value accepted, unit text of the message
    *[(k, 100.0, "m") for k in ("R", "r", "a", "b", "h", "l1", "l2")],
    *[(k, 1e6, "kg") for k in ("m_a", "m_b", "m_p", "m_l1", "m_l2")],
    ("I_m", 1e6, "kg·m²"),
    ("c_d", 1e6, "N·s/m"),
    ("f_v", 1e6, "N·m·s/rad"),
    ("f_c", 1e6, "N·m"),
    ("g", 1e3, "m/s²"),
]


@pytest.mark.parametrize("key, top, unit", BOUNDS, ids=[b[0] for b in BOUNDS])
def test_each_parameter_has_a_physical_upper_bound(key, top, unit):
    assert getattr(PAPER.replace(**{key: top}), key) == top
    over = math.nextafter(top, math.inf)
    with pytest.raises(
        DeltarodError,
        match=rf"^{key} must (be at most {re.escape(number(top))} {unit}|be from 1e-06 m to 100 m) .*got "
        rf"{re.escape(number(over))}: outside the physical range",
    ):
        PAPER.replace(**{key: over})
    with pytest.raises(DeltarodError, match=rf"^{key} must"):
        PAPER.replace(**{key: 1e308})


@pytest.mark.parametrize("key", ["R", "r", "a", "b", "h"])
def test_lengths_below_a_micrometre_are_refused(key):
    assert getattr(PAPER.replace(**{key: 1e-6}), key) == 1e-6
    with pytest.raises(DeltarodError, match=rf"^{key} must be from 1e-06 m to 100 m"):
        PAPER.replace(**{key: 0.99e-6})


@pytest.mark.parametrize("alpha", [(0, 0, 120), (0, 360, 120), (10, 10.9, 250), (-120, 240, 0), (0, 120, 120.5)])
def test_legs_that_coincide_are_refused(alpha):
    with pytest.raises(DeltarodError, match=r"alpha_deg \[.*\]: legs \d and \d coincide .* less than 1 deg"):
        PAPER.replace(alpha_deg=alpha)


@pytest.mark.parametrize("alpha", [(10, 130, 250), (0, 120, -120), (0, 1, 240), (-360, 90, 360 - 1e-9 - 180)])
def test_distinct_legs_are_accepted(alpha):
    assert PAPER.replace(alpha_deg=alpha).alpha_deg == tuple(float(a) for a in alpha)


def test_a_leg_angle_beyond_a_turn_is_refused():
    with pytest.raises(DeltarodError, match=r"within \[-360, 360\] deg, got 1e\+09"):
        PAPER.replace(alpha_deg=(0, 120, 1e9))


def test_the_reference_and_the_paper_model_run_at_the_bounds():
    """At the largest masses and gravity, a motion at its largest speed and acceleration: finite torques."""
    heavy = PAPER.replace(m_a=1e6, m_b=1e6, m_p=1e6, m_l1=1e6, m_l2=1e6, I_m=1e6, c_d=1e6, f_v=1e6, f_c=1e6, g=1e3)
    d = np.array([0.6, 0.0, 0.8])
    tr = one_sample((0.05, 0.02, -0.8), v=tuple(100 * d), a=tuple(1e5 * d))
    for tau in (reference.build(heavy).torques(tr), paper_model.torques(heavy, tr, "all"), paper_model.torques(heavy, tr)):
        assert np.all(np.isfinite(tau)) and np.abs(tau).max() > 1e6


# ------------------------------------------------------------------------------------------ motion bounds
def test_motion_bounds_are_inclusive():
    d = np.array([0.6, 0.0, 0.8])
    limits.check_motion(one_sample((0, 0, -0.8), v=tuple(100 * d), a=tuple(1e5 * d), t=1e10))
    limits.check_motion(Trajectory(np.array([0.0, 1e-9]), np.array([[0, 0, -0.8]] * 2), np.zeros((2, 3)), np.zeros((2, 3))))
    for tr, frag in [
        (one_sample((0, 0, -0.8), v=tuple(100.0001 * d)), "speed 100 m/s"),
        (one_sample((0, 0, -0.8), a=tuple(1.000001e5 * d)), "acceleration 100000 m/s²"),
        (one_sample((0, 0, -0.8), t=-1.0001e10), "beyond ±1e+10 s"),
        (one_sample((0, 0, -1e-300)), None),
    ]:
        if frag is None:
            limits.check_motion(tr)  # just below the base is below it
            continue
        with pytest.raises(DeltarodError, match=re.escape(frag)):
            limits.check_motion(tr)
    dense = Trajectory(np.array([0.0, 0.9e-9]), np.array([[0, 0, -0.8]] * 2), np.zeros((2, 3)), np.zeros((2, 3)), name="dense")
    with pytest.raises(DeltarodError, match=r"'dense': at sample 1, time 9e-10 s is only 9e-10 s after"):
        limits.check_motion(dense)


def test_above_the_base_is_unreachable_with_sample_and_time():
    with pytest.raises(UnreachableError) as info:
        limits.check_motion(
            Trajectory(np.array([0.0, 0.5]), np.array([[0, 0, -0.8], [0, 0, 0.1]]), np.zeros((2, 3)), np.zeros((2, 3)))
        )
    assert (info.value.index, info.value.time, info.value.leg) == (1, 0.5, None)


def test_a_study_marks_an_absurd_case_and_goes_on():
    """A case whose motion is refused is an 'error' case of the study, not a crash and not NaN numbers."""
    case = studies.workspace("paper", "0", "0", "-0.8").cases[0]
    fast = studies.Case(case.kind, case.coords, case.params, case.trajectory, case.waypoints, case.durations_ms, 0.001)
    res = studies.run_case(fast)
    assert res.status == "error" and "platform speed" in res.message


# ------------------------------------------------------------------------------------------ size budgets
def test_size_refusals_happen_before_memory_is_spent():
    line = trajectories.standard("line")
    cases = [
        (lambda: logs.synthetic(PAPER, line, 1e12), "log samples", 300_000),
        (lambda: viz.frame_indices(line.t, fps=1e12), "frames", 30_000),
        (lambda: studies.workspace("paper", "0:1:1000", "0:1:1000", "-0.8"), "cases", 100_000),
        (lambda: studies.sweep("paper", ["m_p=0:1:1000", "m_l1=0:1:1000"]), "cases", 100_000),
    ]
    for call, unit, limit in cases:
        start = time.perf_counter()
        with pytest.raises(SizeError) as info:
            call()
        assert time.perf_counter() - start < 1.0
        e = info.value
        assert unit in str(e) and e.limit == limit and e.needed > limit and e.parameter == "max_samples"
        assert "--" not in str(e)  # a library error names no command-line flag
    assert len(viz.frame_indices(line.t, fps=1e5, max_samples=50_001)) == 50_001


def test_a_time_offset_that_would_repeat_time_stamps_is_refused():
    line = trajectories.standard("line")
    with pytest.raises(DeltarodError, match=r"time offset 1e\+12 s: time stamps near 1e\+12 s are beyond"):
        logs.synthetic(PAPER, line, time_offset=1e12)
    with pytest.raises(DeltarodError, match=r"too coarse for samples 0\.001 s apart"):
        logs.synthetic(PAPER, line, time_offset=9e9)
    log = logs.synthetic(PAPER, line, time_offset=1.7e9)  # a Unix-epoch stamp: 2.4e-7 s jitter on 1 ms steps
    assert np.all(np.diff(log.t) > 0.999e-3) and np.all(np.diff(log.t) < 1.001e-3)


# ------------------------------------------------------------------------------------------ echoed values
def test_numbers_are_written_plainly():
    assert number(np.float64(0.5)) == "0.5" and number(2.0) == "2" and number(1e308) == "1e+308"
    assert number(1e6) == "1e+06" and number(1000.0) == "1000" and number(1e6 + 2**-33) == "1000000.0000000001"
    assert number(np.float32(0.25)) == "0.25" and number(float("nan")) == "nan" and number(-0.0) == "-0"
    assert shown(np.float64(0.5)) == "0.5" and shown(np.int64(7)) == "7" and shown(10**400) == "an integer of 401 digits"
    assert shown([np.float64(1.5), 2]) == "[1.5, 2]" and shown(np.array([0.1, 0.2])) == "[0.1, 0.2]"
    with pytest.raises(DeltarodError) as info:
        PAPER.replace(m_a=np.float64(-0.5))
    assert "np.float64" not in str(info.value) and "-0.5" in str(info.value)


def test_echoed_values_are_bounded_even_when_huge_or_shared():
    x = ["lol"] * 9
    for _ in range(9):  # 9^10 strings if expanded; shown never expands it
        x = [x] * 9
    start = time.perf_counter()
    text = shown(x)
    assert len(text) <= 80 and time.perf_counter() - start < 0.1
    loop: list = [1]
    loop.append(loop)
    assert len(shown(loop)) <= 80
    assert len(shown("y" * 10**6)) <= 80


def test_yaml_aliases_are_refused_before_they_expand(tmp_path):
    lines = ["base: paper", "m_p:", "  - &a [0, 0, 0, 0, 0, 0, 0, 0, 0]"]
    prev = "a"
    for name in "bcdefghijklmnop":
        lines.append(f"  - &{name} [" + ",".join([f"*{prev}"] * 9) + "]")
        prev = name
    f = tmp_path / "bomb.yaml"
    f.write_text("\n".join(lines) + "\n")
    start = time.perf_counter()
    with pytest.raises(DeltarodError, match=r"bomb\.yaml: YAML aliases expand to more than 10000 values"):
        params.load(f)
    assert time.perf_counter() - start < 1.0
    small = tmp_path / "small.yaml"
    small.write_text("base: paper\nalpha_deg: &angles [0, 120, 240]\n")  # an alias-free anchor is fine
    assert params.load(small).alpha_deg == (0.0, 120.0, 240.0)
    assert params.parse_yaml("a: &x [1, 2]\nb: *x\n", "s") == {"a": [1, 2], "b": [1, 2]}


# ------------------------------------------------------------------------------------------ near a singular leg
def test_the_elbow_bounds_are_inclusive_name_leg_and_sample_and_leave_nan_to_its_own_error():
    """:func:`kinematics.check_elbows` by hand: an elbow ``a`` m from its motor at exactly ten times the platform's
    speed bound (a dtheta = 1000 m/s; on a robot with a = 2 m, where the centripetal a dtheta² = 5e5 m/s² stays below
    its bound) or acceleration bound (a sqrt(ddtheta² + dtheta⁴) = 1e6 m/s²) passes; one part in 1e12 more is refused,
    naming the leg and the sample; NaN is not refused here (require_finite names it)."""
    big = PAPER.replace(a=2.0)
    at_speed = np.zeros((3, 3))
    at_speed[1, 2] = -limits.MAX_ELBOW_SPEED / big.a
    kinematics.check_elbows(big, at_speed, np.zeros((3, 3)))
    want = r"leg 3 would turn its motor at -500\.000000000\d* rad/s, its elbow moving at 1000\.000000001\d* m/s"
    with pytest.raises(UnreachableError, match=want) as info:
        kinematics.check_elbows(big, at_speed * (1 + 1e-12), np.zeros((3, 3)), np.array([0.0, 0.5, 1.0]))
    assert (info.value.index, info.value.leg, info.value.time) == (1, 3, 0.5)
    a = PAPER.a
    at_acc = np.zeros((3, 3))
    at_acc[2, 0] = limits.MAX_ELBOW_ACCELERATION / a
    kinematics.check_elbows(PAPER, np.zeros((3, 3)), at_acc)
    with pytest.raises(UnreachableError, match=r"leg 1 .* its elbow accelerating at .* m/s² \(more than 1e\+06 m/s²\)"):
        kinematics.check_elbows(PAPER, np.zeros((3, 3)), at_acc * (1 + 1e-12))
    # centripetal alone: a dtheta² over the bound while a dtheta stays below its own
    spin = np.full((1, 3), math.sqrt(1.01 * limits.MAX_ELBOW_ACCELERATION / a))
    assert (a * spin < limits.MAX_ELBOW_SPEED).all()
    with pytest.raises(UnreachableError, match="accelerating"):
        kinematics.check_elbows(PAPER, spin, np.zeros((1, 3)))
    kinematics.check_elbows(PAPER, np.full((1, 3), np.nan), np.full((1, 3), np.nan))


@pytest.mark.parametrize("engine", ENGINES)
def test_a_pose_too_near_a_singular_leg_is_refused_by_every_model_alike(engine):
    """At a reachable pose within about 1e-8 of a singular leg, a motion of 0.37 m/s would turn motor 3 at 5.6e7
    rad/s: every model refuses it at the same sample, leg and words (the reference wrote 7e21 N·m, the paper model
    failed naming nothing). The same pose with a motion a billion times slower (elbow accelerations, as dtheta² over
    the leg's transmission, 1e6 times smaller) is computed, finite."""
    ref = reference.build(PAPER)
    ok = one_sample((0.0, 0.0, -0.8))
    p = np.array([ok.p[0], SINGULAR_POSE, ok.p[0]])
    v = np.array([ok.v[0], SINGULAR_V, ok.v[0]])
    acc = np.array([ok.a[0], SINGULAR_A, ok.a[0]])
    tr = Trajectory(np.array([0.0, 0.001, 0.002]), p, v, acc, name="near")
    with pytest.raises(UnreachableError) as info:
        _engine_torques(engine, ref, tr)
    with pytest.raises(UnreachableError) as joints:
        kinematics.trajectory_joints(PAPER, tr)
    assert (info.value.index, info.value.leg) == (1, 3) and str(info.value) == str(joints.value)
    assert "leg 3 would turn its motor at -563936" in str(info.value) and "at sample 1 (t = 0.001 s)" in str(info.value)
    slow = Trajectory(tr.t, p, v * 1e-9, acc * 1e-15, name="slow")
    if engine.startswith("paper"):  # the pose is within round-off of leg 3's reach, where eqs. 6-14 have no solution
        with pytest.raises(DeltarodError, match=r"cannot evaluate sample 1 \(t = 0\.001 s\): leg 3 is within round-off"):
            _engine_torques(engine, ref, slow)
        return
    tau = _engine_torques(engine, ref, slow)
    assert np.isfinite(tau).all()
