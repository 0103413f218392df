"""Your own Delta: a small robot validated on the standard trajectories placed in its workspace (the walk-through
of docs/own-robot.md, run as written), motions checked against the robot (a leg, the rod), and the optional
arm parameters (a_c, I_ac) and the rotor inertia through the reference, the paper's model, MuJoCo and
identification, with the defaults leaving every result as it was."""

from __future__ import annotations

import json
import math
import re
import shlex
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from deltarod.analysis import identification as I
from deltarod.cli import main
from deltarod.core import files, params, trajectories
from deltarod.core.errors import DeltarodError, UnreachableError
from deltarod.core.terms import TERM_NAMES
from deltarod.models import paper_model, reference
from deltarod.robots.delta_rod import description, mjcf, workspace
from deltarod.robots.delta_rod import kinematics as K

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "validation" / "small-delta.yaml"
DOC = ROOT / "docs" / "own-robot.md"


def run(*args):
    res = CliRunner().invoke(main, [str(a) for a in args])
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        raise res.exception
    return res


@pytest.fixture(scope="module")
def small() -> params.Params:
    return params.load(SMALL)


# ---------------------------------------------------------------------------------------- the walk-through
def _doc_commands() -> list[str]:
    blocks = re.findall(r"```bash\n(.*?)```", DOC.read_text(), flags=re.S)
    return [ln.strip() for b in blocks for ln in b.splitlines() if ln.strip().startswith("deltarod ")]


def _doc_yaml() -> dict:
    import yaml

    (block,) = re.findall(r"```yaml\n(.*?)```", DOC.read_text(), flags=re.S)
    return yaml.safe_load(block)


@pytest.fixture(scope="module")
def walk(tmp_path_factory, monkeypatch_module):
    """docs/own-robot.md run as written, in a fresh directory: every `deltarod` command of its bash blocks, with
    my.yaml edited to the yaml block of the page (which is validation/small-delta.yaml)."""
    d = tmp_path_factory.mktemp("walk")
    monkeypatch_module.chdir(d)
    outputs = {}
    for cmd in _doc_commands():
        args = shlex.split(cmd)[1:]
        res = run(*args)
        assert res.exit_code == 0, (cmd, res.output)
        outputs[cmd] = res.output
        if args[:2] == ["params", "paper"]:
            text = Path("my.yaml").read_text()
            assert "# a_c:" in text and "# I_ac:" in text  # the optional keys are shown, commented out
            values = params.load("my.yaml").to_dict()
            values.update(_doc_yaml())
            Path("my.yaml").write_text(json.dumps(values))  # JSON is YAML
    return d, outputs


@pytest.fixture(scope="module")
def monkeypatch_module():
    mp = pytest.MonkeyPatch()
    yield mp
    mp.undo()


def test_the_page_yaml_is_the_committed_parameter_file(small):
    assert params.from_mapping({"base": "paper", **_doc_yaml()}) == small
    assert all(
        getattr(small, k) == pytest.approx(getattr(params.preset("paper"), k) / 2, rel=0.02)
        for k in ("R", "r", "a", "b", "h", "l1", "l2")
    )  # about half the paper's lengths


def test_walkthrough_validates_the_small_robot_with_no_manual_step(walk, small):
    d, outputs = walk
    index = json.loads((d / "my-report" / "index.json").read_text())
    assert [e["run"] for e in index] == ["gate_my", "line_my", "line-axis_my"]
    assert all(e["checks_passed"] for e in index)
    for name in trajectories.STANDARD_NAMES:
        run_dir = d / "my-report" / f"{name}_my"
        m = json.loads((run_dir / "metrics.json").read_text())
        placed = workspace.resolve(name, small)
        assert m["run"]["placement"]["centre_z"] == placed.placement.centre_z
        assert m["run"]["placement"]["waypoints"] == [list(w) for w in placed.placement.waypoints]
        assert not m["run"]["placement"]["paper_waypoints"]
        assert m["run"]["trajectory_note"] in (run_dir / "report.md").read_text()
        # the report's torques are the reference's along the placed trajectory written beside it
        tr = files.read_trajectory(run_dir / "trajectory.csv")
        for k in "tpva":
            assert np.array_equal(getattr(tr, k), getattr(placed, k)), k  # 17 digits: read back equal
        t, tau = files.read_torques(run_dir / "torques_reference.csv")
        assert np.abs(tau - reference.build(small).torques(tr)).max() <= 1e-12  # the same arrays: round-off at most
        assert m["headline"]["all_switches_max_error"] < 1e-9
    assert (d / "my-workspace" / "workspace.png").exists() and (d / "my-gate.html").stat().st_size > 10000
    assert "| gate | -0.399426 | 1 |" in next(v for k, v in outputs.items() if k.startswith("deltarod workspace"))


def test_walkthrough_numbers_are_the_pages(walk):
    """The figures the page quotes (error, leg, share, placement, cause) are what the run gives."""
    d, _ = walk
    m = json.loads((d / "my-report" / "gate_my" / "metrics.json").read_text())
    h = m["headline"]
    text = DOC.read_text()
    assert f"{h['paper_max_error']:.3f} N·m" in text and f"leg {h['worst_leg']}" in text
    assert f"{100 * h['paper_max_error_relative']:.1f} %" in text and f"`{h['main_cause']}`" in text
    assert f"z = {m['run']['placement']['centre_z']:.4f} m" in text


def test_the_placed_gate_csv_gives_the_same_torques(walk, small):
    d, _ = walk
    res = run("torques", "--trajectory", d / "my-gate.csv", "--params", SMALL, "--out", d / "tau-csv.csv")
    assert res.exit_code == 0, res.output
    tr = files.read_trajectory(d / "my-gate.csv")
    assert tr.placement is None  # a file is used as it is
    _, tau = files.read_torques(d / "tau-csv.csv")
    assert np.abs(tau - reference.build(small).torques(tr)).max() <= 1e-12


# ---------------------------------------------------------------------------------------- motions checked
def _write(path, tr):
    files.write_trajectory(path, tr)
    return path


def test_a_user_csv_within_reach_of_a_small_robot_is_accepted(tmp_path, small):
    # a 10 cm move at z = -0.45 m: far from the paper's z = -0.8 m, out of the paper robot's rod's reach
    tr = trajectories.from_segments("mine", [(-0.05, 0.02, -0.45), (0.05, -0.02, -0.42)], [0.3])
    f = _write(tmp_path / "mine.csv", tr)
    res = run("torques", "--trajectory", f, "--params", SMALL, "--model", "paper", "--out", tmp_path / "tau.csv")
    assert res.exit_code == 0, res.output
    assert (tmp_path / "tau.csv").exists()
    res = run("torques", "--trajectory", f, "--params", "paper", "--out", tmp_path / "tau-paper.csv")
    assert res.exit_code != 0 and "cannot follow" in res.output  # |P| < max(l1, l2) = 0.6 m on the paper's robot


def test_one_sample_out_of_reach_is_refused_naming_it(tmp_path, small):
    tr = trajectories.from_segments("mine", [(-0.05, 0.0, -0.42), (0.05, 0.0, -0.42)], [0.3])
    p = tr.p.copy()
    p[123] = (-0.2, -0.45, -0.2)  # legs 1 and 2 cannot reach it (leg 1 by 0.023 m); the rod can (|P| = 0.53 m)
    assert K.rod_clearance(small, p[123:124])[0] > 0 and K.leg_clearance(small, p[123:124]).min() < 0
    f = _write(tmp_path / "bad.csv", trajectories.Trajectory(tr.t, p, tr.v, tr.a))
    for cmd in (["torques", "--model", "reference"], ["torques", "--model", "paper"], ["validate"], ["joints"]):
        out = tmp_path / ("o" if cmd[0] == "validate" else "o.csv")
        res = run(*cmd, "--trajectory", f, "--params", SMALL, "--out", out)
        assert res.exit_code != 0
        msg = res.output.strip()
        assert len(msg.splitlines()) == 1 and str(f) in msg and "line 125" in msg and "sample 123 (t = 0.123 s)" in msg, msg
        assert re.search(r"out of reach of leg 1 by 0\.0\d+ m", msg), msg
        assert not out.exists()
    with pytest.raises(UnreachableError) as info:  # the library says the same, with the numbers as attributes
        workspace.resolve(str(f), small)
    e = info.value
    assert (e.index, e.time, e.leg, e.part) == (123, 0.123, 1, "leg 1")
    assert e.distance == pytest.approx(-K.leg_clearance(small, p[123:124])[0, 0], rel=1e-12)


def test_a_rod_too_short_for_the_motion_is_refused_naming_the_sample(tmp_path, small):
    # on the axis at z = -0.28 m the legs reach (their axial reach starts at |z| = 0.2504 m), but the rod's
    # outer tube (l1 = 0.3 m) would pass through the platform: |P| must be >= max(l1, l2) = 0.3 m
    tr = trajectories.from_segments("up", [(0.0, 0.0, -0.42), (0.0, 0.0, -0.28)], [0.2])
    n = int(np.argmax(np.linalg.norm(tr.p, axis=1) < 0.3))
    assert K.leg_clearance(small, tr.p).min() > 0 and n > 0
    f = _write(tmp_path / "up.csv", tr)
    res = run("torques", "--trajectory", f, "--params", SMALL, "--out", tmp_path / "tau.csv")
    msg = res.output.strip()
    assert res.exit_code != 0 and f"sample {n} (t = {tr.t[n]:.6g} s)" in msg and f"line {n + 2}" in msg, msg
    assert "the telescopic rod cannot follow the platform" in msg and "max(l1, l2) = 0.3 m" in msg
    assert "the outer tube (l1) would pass through the platform" in msg
    # every entry point that takes both the robot and the motion refuses it the same way
    for compute in (
        lambda: reference.build(small).torques(tr),
        lambda: paper_model.terms(small, tr),
        lambda: paper_model.rod_state(small, tr),
        lambda: K.trajectory_joints(small, tr),
    ):
        with pytest.raises(UnreachableError, match=rf"cannot follow the platform at sample {n} ") as info:
            compute()
        assert info.value.part == "rod" and info.value.distance == pytest.approx(0.3 - np.linalg.norm(tr.p[n]))
    # the same motion on a robot whose rod is short enough is fine
    K.trajectory_joints(small.replace(l1=0.26, l2=0.26), tr)


# ---------------------------------------------------------------------------------------- the arm's parameters
def _static(points) -> trajectories.Trajectory:
    p = np.asarray(points, dtype=float)
    return trajectories.Trajectory(np.arange(len(p)) / 1000.0, p, np.zeros_like(p), np.zeros_like(p), name="poses")


POSES = [(0.0, 0.0, -0.8), (0.15, -0.1, -0.75), (-0.2, 0.12, -0.9)]


def test_moving_the_arms_centre_of_mass_changes_only_the_arm_terms(paper):
    """At static poses, against the hand derivation: the arm's centre of mass at A_i + a_c (cos θ u_i - sin θ e_z)
    has potential m_a g z = -m_a g a_c sin θ + const, so its holding torque is dV/dθ = -m_a g a_c cos θ; every
    other term is that of the uniform arm, to the bit (the other bodies' models do not change)."""
    tr = _static(POSES)
    theta = K.trajectory_joints(paper, tr).theta
    base = reference.build(paper).terms(tr)
    for a_c in (0.25, -0.05, 0.385):
        moved = reference.build(paper.replace(a_c=a_c)).terms(tr)
        hand = -paper.m_a * paper.g * a_c * np.cos(theta)
        assert np.abs(moved["arms_gravity"] - hand).max() < 1e-13
        for name in TERM_NAMES:
            if name != "arms_gravity":
                assert np.array_equal(moved[name], base[name]), name
        pm = paper_model.terms(paper.replace(a_c=a_c), tr)
        assert np.abs(pm["arms_gravity"] - hand).max() < 1e-13
    # the uniform arm's own: -m_a g (a/2) cos θ
    assert np.abs(base["arms_gravity"] + paper.m_a * paper.g * paper.a / 2 * np.cos(theta)).max() < 1e-13


def test_arm_inertia_and_rotor_act_through_the_arm_inertia_term_only(paper, gate):
    """The arm turns about the fixed axis v_i: its inertia torque is (I_m + I_ac + m_a a_c²) ddθ exactly."""
    ddth = K.trajectory_joints(paper, gate).ddtheta
    base = reference.build(paper).terms(gate)
    for change in ({"I_ac": 0.02}, {"a_c": 0.3}, {"a_c": 0.1, "I_ac": 0.0}, {"I_m": 0.03}):
        prm = paper.replace(**change)
        J = prm.I_m + (prm.I_ac if prm.I_ac is not None else prm.m_a * prm.a**2 / 12) + prm.m_a * prm.arm_com**2
        t = reference.build(prm).terms(gate)
        assert np.abs(t["arms_inertia"] - J * ddth).max() <= 1e-12 * np.abs(J * ddth).max()
        for name in TERM_NAMES:
            if name not in ("arms_inertia", "arms_gravity"):
                assert np.array_equal(t[name], base[name]), (change, name)
        assert np.abs(paper_model.terms(prm, gate)["arms_inertia"] - J * ddth).max() <= 1e-12 * np.abs(J * ddth).max()


def test_defaults_are_the_uniform_arm_bit_for_bit(paper):
    p = paper
    assert p.a_c is None and p.I_ac is None and "a_c" not in p.to_dict()
    assert p.arm_com == p.a / 2 and p.arm_inertia == p.m_a * p.a**2 / 3
    assert p.I_u == p.I_m + p.m_a * p.a**2 / 3 + p.m_b * p.a**2  # eq. (36) as it always was
    k = paper_model._consts(p)
    assert k.mag_a == p.m_a * p.g * p.a / 2 and k.I_arm == p.I_m + p.m_a * p.a**2 / 3
    assert description.arm_inertial(p) == (p.a / 2, p.m_a * p.a**2 / 12.0)
    arm = mjcf.inertials(p)["upper_arm_1"]
    ia = p.m_a * p.a**2 / 12.0
    assert arm.com == (p.a / 2, 0.0, 0.0) and arm.diag == (p.I_m, ia + p.I_m, ia + p.I_m)
    assert '<origin xyz="0.1925 0.0 0.0" rpy="0 0 0"/>' in description.build(p).urdf


def test_explicit_uniform_values_equal_the_defaults(paper, gate):
    """Given as numbers, the uniform arm's a/2 and m_a a²/12 give the defaults' results to round-off (computed
    through I_ac + m_a a_c² instead of m_a a²/3: a few ulp)."""
    same = paper.replace(a_c=paper.a / 2, I_ac=paper.m_a * paper.a**2 / 12)
    ref0, ref1 = reference.build(paper).torques(gate), reference.build(same).torques(gate)
    assert np.abs(ref1 - ref0).max() <= 1e-13 * np.abs(ref0).max()
    for fix in ("", "all"):
        t0, t1 = paper_model.torques(paper, gate, fix), paper_model.torques(same, gate, fix)
        assert np.abs(t1 - t0).max() <= 1e-13 * np.abs(t0).max()


def test_h_does_nothing_for_the_dynamics(paper, gate):
    """The two bars of a leg are each other moved by 2h along the fixed, horizontal v_i: their kinetic and
    potential energies do not depend on h, nor do the kinematics, hence nor the torques."""
    tau = reference.build(paper).torques(gate)
    for h in (0.0 + 1e-6, 0.01, 0.2):
        other = reference.build(paper.replace(h=h)).torques(gate)
        assert np.abs(other - tau).max() <= 1e-12 * np.abs(tau).max()


arm_sets = st.builds(
    lambda m_a, f_c, I_ac, I_m, m_b, m_p: params.preset("paper").replace(
        m_a=m_a, a_c=f_c * 0.385, I_ac=I_ac, I_m=I_m, m_b=m_b, m_p=m_p
    ),
    # |a_c| >= 3.85 mm or 0: MuJoCo takes a centre of mass within 1e-6 m of its body's frame to be at it
    # (docs/mujoco.md), an engine limit this test is not about
    st.floats(0.05, 1.0),
    st.one_of(st.floats(-0.3, -0.01), st.just(0.0), st.floats(0.01, 1.2)),
    st.floats(0.0, 0.02),
    st.floats(0.0, 0.02),
    st.floats(0.05, 0.5),
    st.one_of(st.just(0.0), st.floats(0.01, 0.5)),
)  # MuJoCo refuses masses in (0, 1e-15] kg: not this test's subject


@settings(derandomize=True, database=None, max_examples=12, deadline=None)
@given(arm_sets)
def test_random_arms_agree_across_the_reference_paper_model_and_mujoco(prm):
    """For random arms (centre of mass anywhere on the arm's line, even behind the motor; any inertia about it)
    and rotors: the reference's arm terms are the hand formulas, the paper's model with all four switches is the
    reference (1e-9 N·m: round-off is ~1e-13), and so is MuJoCo (1e-9 N·m, docs/mujoco.md)."""
    from deltarod.models import mujoco_reference

    tr = trajectories.standard("gate")
    tr = trajectories.Trajectory(tr.t[::25], tr.p[::25], tr.v[::25], tr.a[::25], name="gate/25")
    jm = K.trajectory_joints(prm, tr)
    ref = reference.build(prm)
    terms = ref.terms(tr)
    J = prm.I_m + prm.I_ac + prm.m_a * prm.a_c**2
    assert np.abs(terms["arms_inertia"] - J * jm.ddtheta).max() < 1e-11
    assert np.abs(terms["arms_gravity"] + prm.m_a * prm.g * prm.a_c * np.cos(jm.theta)).max() < 1e-12
    tau = ref.torques(tr)
    assert np.abs(paper_model.torques(prm, tr, "all") - tau).max() < 1e-9
    assert np.abs(mujoco_reference.torques(prm, tr) - tau).max() < 1e-9


def test_identification_with_a_non_uniform_arm(small):
    """The small robot (a_c, I_ac given) identified from its own noise-free torques: the exact model recovers
    every parameter, and the parameter file's I_m (eq. 36 with the arm's own I_ac + m_a a_c²) is the truth's."""
    from deltarod.analysis import excitation as X

    d = X.design(small, harmonics=3, period=3.0, seed=0, optimize=False)
    assert d.series.start == (0.0, 0.0, workspace.resolve("gate", small).placement.centre_z)
    m, m0 = I.measure(small, d.trajectory), I.measure(small, d.trajectory, rod=False)
    ident = I.identify(m, small, "all", without_rod=m0)
    truth = I.parameter_values(small)
    assert truth["I_u"] == small.I_m + small.I_ac + small.m_a * small.a_c**2 + small.m_b * small.a**2
    for k in ident.names:
        assert ident.values[k] == pytest.approx(truth[k], rel=1e-8, abs=1e-12), k
    prm, _ = ident.params()
    assert prm.I_m == pytest.approx(small.I_m, rel=1e-8) and (prm.a_c, prm.I_ac) == (small.a_c, small.I_ac)


def test_parameter_files_with_the_optional_keys(tmp_path, small, paper):
    f = tmp_path / "s.yaml"
    params.save(small, f)
    assert params.load(f) == small and "a_c: 0.127" in f.read_text()
    # I_u instead of I_m takes the arm's own inertia
    got = params.from_mapping({"base": "paper", "a_c": 0.2, "I_ac": 0.004, "I_u": 0.1})
    assert got.I_u == pytest.approx(0.1, rel=1e-14) and got.I_m == pytest.approx(0.1 - 0.004 - 0.34 * 0.04 - 0.22 * 0.385**2)
    with pytest.raises(DeltarodError, match=r"I_ac \+ m_a a_c² \+ m_b a²"):
        params.from_mapping({"base": "paper", "a_c": 0.385, "I_u": 0.05})
    with pytest.raises(DeltarodError, match="I_ac must not be negative"):
        paper.replace(I_ac=-1e-3)
    with pytest.raises(DeltarodError, match="a_c must be finite"):
        params.from_mapping({"base": "paper", "a_c": math.inf})
