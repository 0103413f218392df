"""`deltarod torques` and `deltarod urdf` from the command line."""

from __future__ import annotations

import numpy as np
from click.testing import CliRunner

from deltarod import preset
from deltarod.cli import main
from deltarod.core import files, trajectories
from deltarod.core.terms import read_terms
from deltarod.models import reference


def test_torques_reference_files(tmp_path):
    out, terms = tmp_path / "tau.csv", tmp_path / "terms.csv"
    res = CliRunner().invoke(
        main,
        [
            "torques",
            "--trajectory",
            "gate",
            "--params",
            "paper-identified",
            "--model",
            "reference",
            "--out",
            str(out),
            "--terms",
            str(terms),
        ],
    )
    assert res.exit_code == 0, res.output
    t, tau = files.read_torques(out)
    expected = reference.build(preset("paper-identified")).torques(trajectories.standard("gate"))
    assert t.shape == (601,) and np.abs(tau - expected).max() < 1e-12
    tt = read_terms(terms)
    assert np.abs(tt.total - tau).max() < 1e-12
    assert np.abs(tt["friction"]).max() > 0.5  # paper-identified has friction


def test_torques_unreachable_leaves_nothing(tmp_path):
    out = tmp_path / "tau.csv"
    res = CliRunner().invoke(
        main, ["torques", "--trajectory", "static:-0.5,-0.9,-0.3", "--out", str(out), "--terms", str(tmp_path / "terms.csv")]
    )
    assert res.exit_code != 0
    assert "sample 0" in res.output and "out of reach of leg" in res.output
    assert list(tmp_path.iterdir()) == []


def test_fix_needs_paper_model(tmp_path):
    res = CliRunner().invoke(main, ["torques", "--trajectory", "gate", "--fix", "all", "--out", str(tmp_path / "x.csv")])
    assert res.exit_code != 0 and "--fix applies to --model paper only" in res.output
    assert list(tmp_path.iterdir()) == []


def test_urdf_command(tmp_path):
    res = CliRunner().invoke(main, ["urdf", "--params", "paper", "--out", str(tmp_path / "d")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "d" / "deltarod.urdf").read_text().startswith("<?xml")
    assert "closures:" in (tmp_path / "d" / "deltarod_closures.yaml").read_text()
