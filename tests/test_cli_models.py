"""The paper model, rod and control commands from the command line."""

from __future__ import annotations

import json

import numpy as np
from click.testing import CliRunner

from deltarod import preset
from deltarod.cli import main
from deltarod.core import files, trajectories
from deltarod.core.terms import read_terms
from deltarod.models import paper_model, reference


def test_torques_paper_model_with_fix(tmp_path):
    out, terms = tmp_path / "tau.csv", tmp_path / "terms.csv"
    res = CliRunner().invoke(
        main,
        [
            "torques",
            "--trajectory",
            "line",
            "--model",
            "paper",
            "--fix",
            "platform-mass,rod-inertia",
            "--out",
            str(out),
            "--terms",
            str(terms),
        ],
    )
    assert res.exit_code == 0, res.output
    _, tau = files.read_torques(out)
    want = paper_model.torques(preset("paper"), trajectories.standard("line"), frozenset({"platform-mass", "rod-inertia"}))
    assert np.abs(tau - want).max() < 1e-12
    assert np.abs(read_terms(terms).total - tau).max() < 1e-12


def test_torques_paper_fix_all_is_the_reference(tmp_path):
    out = tmp_path / "tau.csv"
    res = CliRunner().invoke(main, ["torques", "--trajectory", "gate", "--model", "paper", "--fix", "all", "--out", str(out)])
    assert res.exit_code == 0, res.output
    _, tau = files.read_torques(out)
    assert np.abs(tau - reference.build(preset("paper")).torques(trajectories.standard("gate"))).max() < 1e-9


def test_bad_switch_is_one_line(tmp_path):
    res = CliRunner().invoke(
        main, ["torques", "--trajectory", "gate", "--model", "paper", "--fix", "rod-mass", "--out", str(tmp_path / "t.csv")]
    )
    assert res.exit_code != 0 and "rod-mass" in res.output and "rod-inertia" in res.output
    assert list(tmp_path.iterdir()) == []


def test_rod_command(tmp_path):
    out = tmp_path / "rod.csv"
    res = CliRunner().invoke(main, ["rod", "--trajectory", "line-axis", "--out", str(out)])
    assert res.exit_code == 0, res.output
    header = out.read_text().splitlines()[0].split(",")
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    s2 = [header.index(c) for c in header if c.startswith("s2_") or c.startswith(("xi", "F"))]
    assert np.all(np.isfinite(data[:, s2]))  # system 2, xi and F are finite through the axis
    phi1 = data[:, header.index("s1_phi")]
    assert np.abs(np.diff(phi1)).max() > 1.5  # system 1's phi jumps by pi at the axis, over two samples (Figure 6)
    assert abs(phi1[-1] - phi1[0] - np.pi) < 1e-12
    assert np.abs(np.diff(data[:, header.index("s2_phi")])).max() < 0.01


def test_control_compare(tmp_path):
    res = CliRunner().invoke(
        main, ["control", "--compare", "--trajectory", "line", "--plant", "paper", "--out", str(tmp_path / "c"), "--quiet"]
    )
    assert res.exit_code == 0, res.output
    m = json.loads((tmp_path / "c" / "metrics.json").read_text())
    assert set(m["results"]) == {"traditional", "paper"}
    assert len(m["ratio_rms_paper_over_traditional"]) == 3
    assert (tmp_path / "c" / "tracking.png").stat().st_size > 10000
    t = files.read_csv(tmp_path / "c" / "tracking_paper.csv", ["t", "theta1", "theta_d1", "tau1"])
    assert len(t["t"]) == 501
    assert "claim" in res.output


def test_control_bad_gain(tmp_path):
    res = CliRunner().invoke(main, ["control", "--kp", "1,2", "--out", str(tmp_path / "c")])
    assert res.exit_code != 0 and "--kp expects one or three" in res.output
