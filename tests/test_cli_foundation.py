"""The ``deltarod`` command's foundation: trajectory, params and joints, and how it fails."""

from __future__ import annotations

import importlib.metadata
import pathlib
import subprocess
import sys

import click
import numpy as np
import pytest
from click.testing import CliRunner

from deltarod.cli import main
from deltarod.core import files, params, trajectories
from deltarod.robots.delta_rod import kinematics

JOINT_HEADER = "t,theta1,theta2,theta3,dtheta1,dtheta2,dtheta3,ddtheta1,ddtheta2,ddtheta3"  # docs/specification.md
TRAJ_HEADER = "t,x,y,z,vx,vy,vz,ax,ay,az"  # docs/specification.md


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def all_files(d):
    """Every file under ``d`` but deltarod's lists of the files it wrote (.deltarod-output.json)."""
    return sorted(
        p.relative_to(d).as_posix() for p in pathlib.Path(d).rglob("*") if p.is_file() and p.name != ".deltarod-output.json"
    )


def assert_failed(result, *fragments):
    assert result.exit_code != 0
    assert result.stdout == ""
    err = result.stderr.strip()
    assert err.startswith("deltarod: error: ")
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in result.stderr
    for frag in fragments:
        assert frag in err, (frag, err)


# ---------------------------------------------------------------------------- successes
def test_trajectory_gate(tmp_path):
    out = tmp_path / "F.csv"
    r = run("trajectory", "gate", "--out", out)
    assert r.exit_code == 0, r.output
    assert str(out) in r.stdout
    assert out.read_text().splitlines()[0] == TRAJ_HEADER
    back, ref = files.read_trajectory(out), trajectories.standard("gate")
    for key in ("t", "p", "v", "a"):
        assert np.array_equal(getattr(back, key), getattr(ref, key)), key
    assert all_files(tmp_path) == ["F.csv"]


def test_trajectory_static_without_extension(tmp_path):
    out = tmp_path / "F"
    r = run("trajectory", "static:0,0,-0.8", "--out", out)
    assert r.exit_code == 0, r.output
    lines = out.read_text().splitlines()
    assert lines[0] == TRAJ_HEADER and len(lines) == 2
    assert [float(x) for x in lines[1].split(",")] == [0, 0, 0, -0.8, 0, 0, 0, 0, 0, 0]


@pytest.mark.parametrize("name", ["paper", "paper-identified"])
def test_params_preset_then_loadable(tmp_path, name):
    out = tmp_path / "F.yaml"
    r = run("params", name, "--out", out)
    assert r.exit_code == 0, r.output
    assert params.load(out) == params.preset(name)


def test_joints_gate(tmp_path, paper, gate):
    out = tmp_path / "J.csv"
    r = run("joints", "--trajectory", "gate", "--params", "paper", "--out", out)
    assert r.exit_code == 0, r.output
    lines = out.read_text().splitlines()
    assert lines[0] == JOINT_HEADER
    assert len(lines) == 1 + 601
    j = files.read_joints(out)
    jm = kinematics.trajectory_joints(paper, gate)
    assert np.array_equal(j["t"], gate.t)
    np.testing.assert_allclose(j["theta"], jm.theta, rtol=0, atol=1e-15)
    np.testing.assert_allclose(j["dtheta"], jm.dtheta, rtol=0, atol=1e-14)
    np.testing.assert_allclose(j["ddtheta"], jm.ddtheta, rtol=0, atol=1e-12)
    # home-like start: the gate starts at (-0.1525, 0, -0.8), legs 2 and 3 mirror each other in y = 0
    assert j["theta"][0, 1] == pytest.approx(j["theta"][0, 2], abs=1e-14)


def test_joints_from_a_trajectory_file_and_a_params_file(tmp_path, paper):
    traj_csv, prm_yaml = tmp_path / "line.csv", tmp_path / "p.yaml"
    assert run("trajectory", "line", "--out", traj_csv).exit_code == 0
    prm_yaml.write_text("base: paper\nm_p: 0.5\n")  # masses do not change kinematics
    r1 = run("joints", "--trajectory", traj_csv, "--params", prm_yaml, "--out", tmp_path / "J1.csv")
    r2 = run("joints", "--trajectory", "line", "--out", tmp_path / "J2.csv")  # default params: paper
    assert r1.exit_code == 0 and r2.exit_code == 0, (r1.output, r2.output)
    j1, j2 = files.read_joints(tmp_path / "J1.csv"), files.read_joints(tmp_path / "J2.csv")
    for key in ("t", "theta", "dtheta", "ddtheta"):
        np.testing.assert_allclose(j1[key], j2[key], rtol=0, atol=1e-13)
    jm = kinematics.trajectory_joints(paper, trajectories.standard("line"))
    np.testing.assert_allclose(j1["theta"], jm.theta, rtol=0, atol=1e-15)


def test_joints_with_a_geometry_file_changes_the_angles(tmp_path):
    prm_yaml = tmp_path / "p.yaml"
    prm_yaml.write_text("base: paper\na: 0.40\n")
    assert run("joints", "--trajectory", "static:0,0,-0.8", "--params", prm_yaml, "--out", tmp_path / "J.csv").exit_code == 0
    theta = files.read_joints(tmp_path / "J.csv")["theta"][0]
    expected = kinematics.inverse_kinematics(params.preset("paper").replace(a=0.40), [0, 0, -0.8])[0]
    np.testing.assert_allclose(theta, expected, rtol=0, atol=1e-15)
    assert abs(theta[0] - kinematics.inverse_kinematics(params.preset("paper"), [0, 0, -0.8])[0, 0]) > 1e-3


def test_help_and_version():
    assert run("--help").exit_code == 0
    r = run("--version")
    assert r.exit_code == 0 and importlib.metadata.version("deltarod") in r.stdout


def test_every_commands_help_reads_without_click_placeholders():
    """Each command's --help: no range printed for an unbounded number (click wrote ``[x<=None]``)."""
    names = list(main.list_commands(click.Context(main)))
    assert len(names) > 15
    for name in names:
        r = run(name, "--help")
        assert r.exit_code == 0, (name, r.output)
        assert "None]" not in r.output and "<=None" not in r.output, name


# ---------------------------------------------------------------------------- failures
def _bad_params(d):
    f = d / "bad.yaml"
    f.write_text("base: paper\nmass_a: 0.3\n")
    return f


def _bad_yaml(d):
    f = d / "broken.yaml"
    f.write_text("base: paper\nm_a: 0.3: 1\n")
    return f


def _bad_csv(d):
    f = d / "bad.csv"
    f.write_text(TRAJ_HEADER + "\n0,0,0,-0.8,0,0,0,0,0,0\n0.001,0,0,-0.8,0,nan,0,0,0,0\n")
    return f


FAILURES = {
    # name: (extra arguments given the input directory, fragments the one-line message must hold)
    "unreachable static": (lambda d: ["--trajectory", "static:0,0,-2"], ["sample 0", "rod cannot reach"]),
    # 0.2 m below the base: within the rod's range, but the legs (b = 0.9 m) cannot fold that short
    # legs 1 and 2 cannot reach it (leg 1 by 0.0558 m), the rod can follow it (|P| = 1.07 m)
    "unreachable leg": (lambda d: ["--trajectory", "static:-0.5,-0.9,-0.3"], ["sample 0", "out of reach of leg 1 by 0.0558 m"]),
    "bad params file": (lambda d: ["--trajectory", "gate", "--params", _bad_params(d)], ["bad.yaml", "mass_a"]),
    "params YAML syntax": (lambda d: ["--trajectory", "gate", "--params", _bad_yaml(d)], ["broken.yaml line 2", "YAML"]),
    "missing params": (lambda d: ["--trajectory", "gate", "--params", d / "none.yaml"], ["neither a preset"]),
    "bad trajectory CSV": (lambda d: ["--trajectory", _bad_csv(d)], ["bad.csv line 3, column vy", "not a finite number"]),
    "missing trajectory": (lambda d: ["--trajectory", d / "none.csv"], ["not a standard trajectory"]),
    "bad static": (lambda d: ["--trajectory", "static:0,0"], ["expected static:X,Y,Z"]),
}


@pytest.mark.parametrize("where", ["here", "existing dir", "new dir"])
@pytest.mark.parametrize("case", list(FAILURES))
def test_joints_failure_leaves_no_output(tmp_path, case, where):
    inputs = tmp_path / "in"
    inputs.mkdir()
    extra, fragments = FAILURES[case]
    args = extra(inputs)
    before = all_files(inputs)
    outdir = {"here": tmp_path, "existing dir": tmp_path / "out", "new dir": tmp_path / "new" / "sub"}[where]
    if where == "existing dir":
        outdir.mkdir()
    out = outdir / "J.csv"
    r = run("joints", *args, "--out", out)
    assert_failed(r, *fragments)
    assert not out.exists()
    assert all_files(inputs) == before
    assert all_files(tmp_path) == ["in/" + f for f in before]  # no output, no temp file, anywhere


def test_failure_keeps_an_existing_output_file(tmp_path):
    out = tmp_path / "J.csv"
    out.write_text("old\n")
    assert_failed(run("joints", "--trajectory", "static:0,0,-2", "--out", out))
    assert out.read_text() == "old\n"
    assert all_files(tmp_path) == ["J.csv"]


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["trajectory", "zigzag"], "unknown trajectory 'zigzag'"),
        (["trajectory", "static:0,x,0"], "expected static:X,Y,Z"),
        (["params", "nope"], "unknown parameter preset 'nope'"),
    ],
)
def test_other_command_failures_leave_no_output(tmp_path, args, fragment):
    out = tmp_path / "sub" / "F.out"
    assert_failed(run(*args, "--out", out), fragment)
    assert all_files(tmp_path) == []


def test_real_process_error_is_one_line_on_stderr(tmp_path):
    exe = pathlib.Path(sys.executable).parent / "deltarod"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "deltarod.cli"]
    out = tmp_path / "J.csv"
    proc = subprocess.run(
        cmd + ["joints", "--trajectory", "static:0,0,-2", "--out", str(out)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode != 0
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("deltarod: error: ") and "rod cannot reach" in lines[0]
    assert "Traceback" not in proc.stderr
    assert not out.exists() and all_files(tmp_path) == []


def test_real_process_module_entry_point_succeeds(tmp_path):
    out = tmp_path / "F.csv"
    proc = subprocess.run(
        [sys.executable, "-m", "deltarod.cli", "trajectory", "line-axis", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert np.array_equal(files.read_trajectory(out).p, trajectories.standard("line-axis").p)
