"""Validation reports: metrics agree with the CSVs behind them, the HTML renders, failures leave nothing, and
the committed campaign report is current."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import browser
import import_graph
from deltarod.core import files
from deltarod.models import checks
from deltarod.analysis import compare, provenance
from deltarod.reporting import campaign
from deltarod.cli import main
from deltarod.core.terms import TERM_NAMES, read_terms

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def gate_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "gate"
    res = CliRunner().invoke(main, ["validate", "--trajectory", "gate", "--params", "paper-identified", "--out", str(out), "--quiet"])
    assert res.exit_code == 0, res.output
    assert "main cause" in res.output and "PASS" in res.output  # the terminal summary table
    return out


def test_outputs_exist(gate_report):
    for name in ("report.html", "report.md", "metrics.json", "animation.html", "torques_reference.csv", "terms_reference.csv", "terms_paper.csv",
                 "torques_paper.csv", "torques_paper_fix-all.csv"):
        assert (gate_report / name).is_file(), name
    pngs = sorted(p.name for p in (gate_report / "figures").glob("*.png"))
    assert len(pngs) == 6
    md = (gate_report / "report.md").read_text()
    for png in pngs:
        assert f"figures/{png}" in md
    assert "Errata" in md and "## 2. The reference checks its own work" in md and "engine cross-check (MuJoCo)" in md


def test_metrics_recomputed_from_csvs(gate_report):
    """Every ladder and term number in metrics.json follows from the CSVs the run wrote."""
    m = json.loads((gate_report / "metrics.json").read_text())
    t, ref = files.read_torques(gate_report / "torques_reference.csv")
    assert m["run"]["samples"] == len(t) == 601
    for label, rung in m["ladder"].items():
        slug = compare.rung_slug(label)
        assert (gate_report / f"torques_{slug}.csv").is_file()
        _, tau = files.read_torques(gate_report / f"torques_{slug}.csv")
        e = tau - ref
        assert np.allclose(rung["max"], np.abs(e).max(axis=0), rtol=1e-12, atol=1e-14)
        assert np.allclose(rung["rms"], np.sqrt((e**2).mean(axis=0)), rtol=1e-12, atol=1e-14)
    rt, pt = read_terms(gate_report / "terms_reference.csv"), read_terms(gate_report / "terms_paper.csv")
    assert np.abs(rt.total - ref).max() < 1e-12
    rows = {(r["term"], r["leg"]): r for r in m["terms"]}
    assert len(rows) == 3 * len(TERM_NAMES)
    for name in TERM_NAMES:
        for i in range(3):
            d = pt[name][:, i] - rt[name][:, i]
            assert rows[(name, i + 1)]["diff_max"] == pytest.approx(np.abs(d).max(), rel=1e-12, abs=1e-14)
            assert rows[(name, i + 1)]["reference_peak"] == pytest.approx(np.abs(rt[name][:, i]).max(), rel=1e-12, abs=1e-14)
    head = m["headline"]
    assert head["paper_max_error"] == pytest.approx(max(m["ladder"]["paper"]["max"]))
    assert head["all_switches_max_error"] < 1e-9  # the ladder is complete
    assert len(m["ladder"]) == 10  # paper, four switches alone, all four, and four "exact but"
    own = {s: m["ladder"][f"exact but {s}"]["max"][head["worst_leg"] - 1] for s in head["error_of_choice_alone"]}
    assert head["main_cause"] == max(own, key=own.get)
    # Figures 9-10: the rod's share follows from the terms
    without = rt.total - rt["rod_gravity"] - rt["rod_inertia"] - rt["rod_damping"]
    assert np.allclose(m["rod_effect"]["reference"]["peak_without"], np.abs(without).max(axis=0), rtol=1e-12)
    assert all(c["passed"] for c in m["checks"]) and m["checks_passed"]


def test_html_renders_in_chromium(gate_report, tmp_path):
    page = gate_report / "report.html"
    dom = browser.dump_dom(page)
    images = re.search(r'data-images="(\d+)/(\d+)"', dom)
    assert images, dom[:500]
    assert images.group(1) == images.group(2) == "6"  # every image decoded
    assert "data-errors" not in dom
    png = browser.screenshot(page, tmp_path / "shot.png")
    import matplotlib.image as mpimg

    img = mpimg.imread(png)
    assert img.shape[0] > 500 and img[..., :3].std() > 0.05  # not blank


def test_unreachable_run_leaves_nothing(tmp_path):
    out = tmp_path / "rep"
    res = CliRunner().invoke(main, ["validate", "--trajectory", "static:0,0,-0.1", "--out", str(out), "--quiet"])
    assert res.exit_code != 0
    assert "sample 0" in res.output
    assert list(tmp_path.iterdir()) == []


def test_failed_self_check_exits_nonzero_and_says_so(tmp_path, monkeypatch):
    monkeypatch.setitem(checks.TOLERANCES, "closure_position", 0.0)  # no residual is exactly 0 on every sample
    out = tmp_path / "rep"
    res = CliRunner().invoke(main, ["validate", "--trajectory", "line", "--out", str(out), "--quiet"])
    assert res.exit_code != 0 and "failed its self-checks" in res.output
    md = (out / "report.md").read_text().splitlines()
    assert "FAIL" in md[2]  # at the top
    assert json.loads((out / "metrics.json").read_text())["checks_passed"] is False


def test_bad_campaign_file(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("runs: []\n")
    res = CliRunner().invoke(main, ["validate", "--campaign", str(f), "--out", str(tmp_path / "o")])
    assert res.exit_code != 0 and "non-empty list 'runs'" in res.output


def test_committed_campaign_report_is_current():
    """validation/latest was made by the current code from validation/campaign.yaml (regenerate:
    deltarod validate --campaign validation/campaign.yaml --out validation/latest)."""
    specs, text = campaign.load(ROOT / "validation" / "campaign.yaml")
    want = provenance.inputs_hash(text)
    index = json.loads((ROOT / "validation" / "latest" / "index.json").read_text())
    names = campaign.slugs(specs)
    assert [e["run"] for e in index] == names
    for slug in names:
        m = json.loads((ROOT / "validation" / "latest" / slug / "metrics.json").read_text())
        assert m["run"]["inputs_hash"] == want, f"validation/latest/{slug} is stale: regenerate the campaign report"
        assert m["checks_passed"]


def test_report_modules_cover_the_import_closure():
    """Every package module the report imports (directly or through another) is in the input hash."""
    graph = import_graph.build()
    seen = graph.closure(["deltarod.reporting.report", "deltarod.reporting.campaign"])
    assert {"deltarod.reporting.report", "deltarod.analysis.compare", "deltarod.models.reference",
            "deltarod.core.errors", "deltarod.viz"} <= seen  # the walk sees the layers
    assert seen <= set(provenance.REPORT_MODULES), sorted(seen - set(provenance.REPORT_MODULES))
    assert all(provenance.module_file(m).is_file() for m in provenance.REPORT_MODULES)
