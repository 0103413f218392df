"""Any robot on the command line: deltarod robot, torques/validate/viz/study speed --robot, with what each writes
and the one-line refusals of options that do not go together."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from deltarod import robot as robot_api
from deltarod.analysis import joint_motion
from deltarod.analysis.robot_validation import TIE, worst_joint
from deltarod.cli import main
from deltarod.core import files
from deltarod.robots.five_bar import conventions, params

ROOT = Path(__file__).resolve().parents[1]
FIVE_BAR = str(ROOT / "urdf" / "five_bar")


def _cli(*args) -> tuple[int, str]:
    r = CliRunner().invoke(main, [str(a) for a in args])
    return r.exit_code, r.output


@pytest.fixture(scope="module")
def short_motion(tmp_path_factory) -> Path:
    """The five-bar's standard motion's first move, as a joint CSV (sampled: no analytic moves)."""
    robot = robot_api.load(FIVE_BAR)
    m = joint_motion.resolve("five-bar-gate", robot)
    k = int(round(robot.description.motions["five-bar-gate"]["durations"][0] * 1000)) + 1
    path = tmp_path_factory.mktemp("motion") / "five_bar.csv"
    cut = type(m)(m.t[:k], m.q[:k], m.v[:k], m.a[:k], m.joints, "first-move")
    files.write_joint_trajectory(path, cut)
    return path


def test_robot_command_says_what_the_description_holds():
    code, out = _cli("robot", FIVE_BAR)
    assert code == 0, out
    assert "mobility 2 (nv 4 - rank 2 of 3 closure rows) for 2 actuated joints; 0 internal freedoms" in out
    assert "motions: five-bar-gate" in out and "five-bar-lumped" in out


def test_torques_of_any_robot_with_terms_and_closure_forces(tmp_path, short_motion):
    tau, terms, forces = tmp_path / "tau.csv", tmp_path / "terms.csv", tmp_path / "forces.csv"
    code, out = _cli("torques", "--robot", FIVE_BAR, "--joints", short_motion, "--out", tau, "--terms", terms, "--forces", forces)
    assert code == 0, out
    head = tau.read_text().splitlines()[0]
    assert head == "t,tau_motor_left,tau_motor_right"
    t = np.loadtxt(tau, delimiter=",", skiprows=1)
    parts = np.loadtxt(terms, delimiter=",", skiprows=1)
    names = terms.read_text().splitlines()[0].split(",")[1:]
    left = [i for i, n in enumerate(names) if n.endswith("_motor_left")]
    assert np.abs(parts[:, 1:][:, left].sum(axis=1) - t[:, 1]).max() < 1e-12  # the terms add up to the torque
    assert forces.read_text().splitlines()[0] == "t,tip_fx,tip_fy,tip_fz"
    code, out = _cli(
        "torques", "--robot", FIVE_BAR, "--joints", short_motion, "--model", "five-bar-lumped", "--out", tmp_path / "l.csv"
    )
    assert code == 0, out
    lumped = np.loadtxt(tmp_path / "l.csv", delimiter=",", skiprows=1)
    assert 1e-4 < np.abs(lumped[:, 1:] - t[:, 1:]).max() < 0.2  # the lumped model differs, by its distal inertia


def test_validate_any_robot_writes_the_whole_report(tmp_path):
    out = tmp_path / "report"
    code, text = _cli("validate", "--robot", FIVE_BAR, "--joints", "five-bar-gate", "--model", "five-bar-lumped", "--out", out)
    assert code == 0, text
    assert "PASS The five-bar-lumped model is off the reference by at most" in text
    for name in ("report.md", "report.html", "metrics.json", "motion.csv", "torques_reference.csv", "terms_model.csv"):
        assert (out / name).is_file(), name
    m = json.loads((out / "metrics.json").read_text())
    assert m["checks_passed"] and m["run"]["model"] == "five-bar-lumped"
    assert m["ladder"]["+distal-rotation"]["max"][0] < 1e-10  # the switch makes the model exact
    assert len(list((out / "figures").glob("*.png"))) == 4


def test_viz_and_study_speed_of_any_robot(tmp_path, short_motion):
    code, out = _cli("viz", "--robot", FIVE_BAR, "--joints", short_motion, "--html", tmp_path / "page.html")
    assert code == 0, out
    assert (tmp_path / "page.html").stat().st_size > 10_000
    code, out = _cli(
        "study",
        "speed",
        "--robot",
        FIVE_BAR,
        "--joints",
        "five-bar-gate",
        "--model",
        "five-bar-lumped",
        "--factors",
        "1,2",
        "--out",
        tmp_path / "sp",
    )
    assert code == 0, out
    rows = np.loadtxt(tmp_path / "sp" / "results.csv", delimiter=",", skiprows=1)
    err = {(r[0], int(r[2])): r[4] for r in rows}
    assert err[(2.0, 0)] == pytest.approx(err[(1.0, 0)] / 4, rel=1e-6)  # an inertial error: speed squared


@pytest.mark.parametrize(
    "args, message",
    [
        (["torques", "--trajectory", "gate", "--joints", "x.csv", "--out", "t.csv"], "--joints applies with --robot only"),
        (["torques", "--robot", FIVE_BAR, "--out", "t.csv"], "--robot needs the motion of its actuated joints"),
        (["torques", "--robot", FIVE_BAR, "--joints", "nowhere.csv", "--out", "t.csv"], "motion 'nowhere.csv': no such file"),
        (
            ["torques", "--robot", FIVE_BAR, "--joints", "five-bar-gate", "--model", "paper", "--out", "t.csv"],
            "written for the Delta",
        ),
        (["torques", "--robot", "nowhere", "--joints", "x", "--out", "t.csv"], "nowhere"),
        (["validate", "--robot", FIVE_BAR, "--joints", "five-bar-gate", "--trajectory", "gate", "--out", "r"], "--robot takes"),
        (["validate", "--trajectory", "gate", "--fix", "all", "--out", "r"], "--fix applies with --robot"),
    ],
)
def test_options_that_do_not_go_together_are_one_line(tmp_path, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    code, out = _cli(*args)
    assert code != 0
    lines = [ln for ln in out.splitlines() if ln.strip() and "DeprecationWarning" not in ln and "is deprecated" not in ln]
    assert len(lines) == 1 and message in lines[0], out
    assert not (tmp_path / "t.csv").exists() and not (tmp_path / "r").exists()


def test_a_robot_from_mjcf_is_cross_checked_with_mujoco(tmp_path, short_motion):
    pytest.importorskip("mujoco", reason="MuJoCo is an optional engine (pip install 'deltarod[mujoco]')")
    xml = conventions.write_mjcf(params.preset(), tmp_path / "five_bar.xml")
    code, out = _cli("validate", "--robot", xml, "--joints", short_motion, "--out", tmp_path / "r")
    assert code == 0, out
    checks = {c["name"]: c for c in json.loads((tmp_path / "r" / "metrics.json").read_text())["checks"]}
    engine = checks["engine cross-check (MuJoCo)"]
    assert engine["passed"] and engine["value"] < 1e-9
    code, out = _cli("validate", "--robot", FIVE_BAR, "--joints", short_motion, "--out", tmp_path / "s")
    assert "engine cross-check (MuJoCo)" not in (tmp_path / "s" / "metrics.json").read_text()
    assert "No cross-check with MuJoCo: the robot was not loaded from MJCF" in (tmp_path / "s" / "report.md").read_text()


def test_the_worst_joint_is_the_largest_error_and_ties_go_to_the_larger_share_of_the_peak():
    assert worst_joint([0.1, 0.3, 0.2], [0.9, 0.1, 0.5]) == 1  # no tie: the largest error, whatever its share
    assert worst_joint([0.3, 0.3 * (1 + TIE / 10), 0.2], [0.02, 0.01, 0.5]) == 0  # a tie to round-off: the larger share
    assert worst_joint([0.3, 0.3 * (1 + TIE / 10)], [0.01, 0.02]) == 1
    assert worst_joint([0.3, 0.3 * (1 + 10 * TIE)], [0.02, 0.01]) == 1  # apart by more than TIE: no tie
    assert worst_joint([0.0, 0.0], [0.0, 0.0]) == 0
