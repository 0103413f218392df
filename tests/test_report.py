"""Validation reports: metrics agree with the CSVs behind them, the HTML renders, failures leave nothing, and
the committed campaign report reproduces."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import browser
from deltarod.analysis import compare
from deltarod.cli import main
from deltarod.core import files
from deltarod.core import params as params_mod
from deltarod.core.terms import TERM_NAMES, read_terms
from deltarod.models import checks
from deltarod.reporting import campaign, report
from deltarod.robots.delta_rod.workspace import resolve

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def gate_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "gate"
    res = CliRunner().invoke(
        main, ["validate", "--trajectory", "gate", "--params", "paper-identified", "--out", str(out), "--quiet"]
    )
    assert res.exit_code == 0, res.output
    assert "main cause" in res.output and "PASS" in res.output  # the terminal summary table
    return out


def test_outputs_exist(gate_report):
    for name in (
        "report.html",
        "report.md",
        "metrics.json",
        "animation.html",
        "torques_reference.csv",
        "terms_reference.csv",
        "terms_paper.csv",
        "torques_paper.csv",
        "torques_paper_fix-all.csv",
    ):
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
    assert head["main_causes"][0] == max(own, key=own.get)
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


PROBE = """<script>addEventListener('load', () => {
  const d = document.documentElement, text = document.body.cloneNode(true);
  text.querySelectorAll('code, script, style').forEach(e => e.remove());
  d.dataset.scrollWidth = d.scrollWidth;
  d.dataset.innerWidth = window.innerWidth;
  d.dataset.sections = [...document.querySelectorAll('h2')].map(h => h.textContent.trim()).join('|');
  d.dataset.markdownLeft = (text.textContent.match(/`|[*][*]/g) || []).length;
  d.dataset.preTables = [...document.querySelectorAll('pre')].filter(p => /[|]\\s*---/.test(p.textContent)).length;
  d.dataset.tables = document.querySelectorAll('table').length;
  d.dataset.rightText = [...document.querySelectorAll('td')].filter(c => getComputedStyle(c).textAlign === 'right'
    && /[a-z]{4,}/.test(c.textContent) && !/^[-+\\d.e ]/.test(c.textContent)).length;
});</script>"""


def _numbered_in_order(titles: list[str]) -> bool:
    """Section titles ``1. ...``, ``2. ...``, ``5a. ...``, ``5b. ...``: numbered, each the one before or the next."""
    keys = []
    for t in titles:
        m = re.match(r"(\d+)([a-z]?)\. ", t)
        if m is None:
            return False
        keys.append((int(m.group(1)), m.group(2)))
    return keys[0][0] == 1 and all(b[0] in (a[0], a[0] + 1) and b > a for a, b in zip(keys, keys[1:]))


def test_report_page_reads_as_html(gate_report, tmp_path):
    """report.html as a reader sees it at 1280 px in Chromium: every section numbered in order, as in report.md (the
    errata too, rendered: no <pre> of Markdown tables), no Markdown left in the text (backticks, **), every image
    decoded, no horizontal scrolling, text columns not right-aligned; a table of contents links each section."""
    html = (gate_report / "report.html").read_text()
    page = tmp_path / "probe.html"
    page.write_text(html.replace("</body>", PROBE + "</body>"))
    dom = browser.run(page, "--dump-dom", "--window-size=1280,1000").stdout
    data = dict(re.findall(r'data-([a-z-]+)="([^"]*)"', dom[: dom.find(">", dom.find("<html")) + 1]))
    titles = data["sections"].split("|")
    md_titles = [
        line[3:].replace("`", "") for line in (gate_report / "report.md").read_text().splitlines() if line.startswith("## ")
    ]
    print(f"\nsections: {titles}; page {data['scroll-width']} px wide in a {data['inner-width']} px window")
    assert titles == md_titles and len(titles) >= 8 and _numbered_in_order(titles)
    assert "Errata" in titles[-1] and "6. Files" in titles
    assert data["pre-tables"] == "0" and "<pre" not in html
    assert data["markdown-left"] == "0"
    assert data["images"] == "6/6"
    assert int(data["scroll-width"]) <= int(data["inner-width"]) == 1280
    assert int(data["tables"]) >= 9 and data["right-text"] == "0"  # six of the report's, three of the errata's
    toc = html[html.index("<nav class='toc'>") : html.index("</nav>")]
    assert [re.sub(r"<[^>]+>", "", a) for a in re.findall(r'<a href="#[^"]+">(.*?)</a>', toc)] == titles


def test_numbering_check_sees_a_gap():
    assert _numbered_in_order(["1. a", "2. b", "3. c", "3b. d", "4. e", "5a. f", "5b. g", "6. h"])
    assert not _numbered_in_order(["1. a", "2. b", "5b. g"]) and not _numbered_in_order(["1. a", "Files"])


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


#: Fields of metrics.json that say when, where and how a run was made, not what it computed. ``inputs_hash`` is of
#: the inputs' exact bits: the placed standard trajectories come from numpy's vectorized trigonometry, whose last bits
#: depend on the processor's SIMD kernels (tests/committed.py), so the hash is reproduced on a machine like the one
#: that made the campaign, not on every one; the inputs are checked through every number they give (RTOL).
PROVENANCE = {"command", "date", "versions", "inputs_hash"}
#: Reproduction tolerance for the committed campaign's numbers: they are recomputed on this machine with the
#: same code path (no figure or animation); the libraries' round-off (BLAS, Pinocchio, MuJoCo versions) may
#: move the last digits, never more than this. A change of the physics moves them by far more (1e-3 N·m for a
#: g of 9.80665 instead of 9.81).
RTOL, ATOL = 1e-9, 1e-12


def _numbers_agree(old, new, where: str, bad: list[str]) -> None:
    if isinstance(old, dict) and isinstance(new, dict):
        if set(old) != set(new):
            bad.append(f"{where}: keys {sorted(set(old) ^ set(new))}")
        for k in sorted(set(old) & set(new)):
            if k not in PROVENANCE:
                _numbers_agree(old[k], new[k], f"{where}.{k}", bad)
    elif isinstance(old, list) and isinstance(new, list):
        if len(old) != len(new):
            bad.append(f"{where}: {len(old)} items, now {len(new)}")
        for i, (a, b) in enumerate(zip(old, new)):
            _numbers_agree(a, b, f"{where}[{i}]", bad)
    elif isinstance(old, (int, float)) and isinstance(new, (int, float)) and not isinstance(old, bool):
        if not np.isclose(old, new, rtol=RTOL, atol=ATOL):
            bad.append(f"{where}: committed {old!r}, now {new!r}")
    elif old != new:
        bad.append(f"{where}: committed {str(old)[:80]!r}, now {str(new)[:80]!r}")


def test_committed_campaign_reproduces():
    """validation/latest holds what the current code computes from validation/campaign.yaml: every number of
    every run's metrics.json is recomputed and compared (regenerate with
    deltarod validate --campaign validation/campaign.yaml --out validation/latest)."""
    specs, text = campaign.load(ROOT / "validation" / "campaign.yaml")
    latest = ROOT / "validation" / "latest"
    index = json.loads((latest / "index.json").read_text())
    names = campaign.slugs(specs)
    assert [e["run"] for e in index] == names, "the committed campaign's runs are not the campaign file's"
    bad: list[str] = []
    for spec, slug in zip(specs, names):
        committed = json.loads((latest / slug / "metrics.json").read_text())
        prm = params_mod.resolve(spec.params)
        r = report.run(prm, spec.params, resolve(spec.trajectory, prm), extra_hash=text)
        fresh = json.loads(json.dumps(r.metrics))  # as metrics.json holds it
        _numbers_agree(committed, fresh, slug, bad)
        assert committed["checks_passed"]
    assert not bad, "validation/latest does not match the code (regenerate it):\n" + "\n".join(bad[:20])


def test_committed_robot_runs_reproduce():
    """The campaign's other robots (the five-bar with its lumped model, the four-bar knee): each committed run's
    metrics.json is what the code computes now, and the index lists them."""
    robots = campaign.load_robots(ROOT / "validation" / "campaign.yaml")
    latest = ROOT / "validation" / "latest"
    listed = json.loads((latest / "robots.json").read_text())
    assert [e["run"] for e in listed] == [r.slug for r in robots] and len(robots) >= 2
    bad: list[str] = []
    for spec in robots:
        committed = json.loads((latest / spec.slug / "metrics.json").read_text())
        fresh = json.loads(json.dumps(spec.run().metrics))
        for volatile in ("command", "versions"):
            committed["run"].pop(volatile), fresh["run"].pop(volatile)
        _numbers_agree(committed, fresh, spec.slug, bad)
        assert committed["checks_passed"], spec.slug
        assert (latest / spec.slug / "report.md").is_file()
    assert not bad, "validation/latest does not match the code (regenerate it):\n" + "\n".join(bad[:20])
    index = (latest / "index.md").read_text()
    assert "## Other robots" in index and all(f"({r.slug}/report.md)" in index for r in robots)


def test_the_number_check_sees_a_change():
    """The comparison above fails on a number that moved beyond the tolerance, and on a changed text."""
    bad: list[str] = []
    _numbers_agree({"a": [1.0, 2.0], "s": "x", "date": 1}, {"a": [1.0, 2.0 + 1e-6], "s": "y", "date": 2}, "m", bad)
    assert len(bad) == 2 and "m.a[1]" in bad[0] and "m.s" in bad[1]
    bad = []
    _numbers_agree({"a": 1.0}, {"a": 1.0 + 1e-13}, "m", bad)
    assert bad == []


# ------------------------------------------------------------------------------- the headline against metrics.json
_NUM = r"[-+]?\d[\d.]*(?:e[-+]?\d+)?"


def _headline_of(md: str) -> str:
    """The report's headline: the bold paragraph after the status line."""
    lines = [ln for ln in md.splitlines() if ln.startswith("**The paper's model is off by up to")]
    assert len(lines) == 1, "report.md has no headline (or more than one)"
    return lines[0].strip("*")


def _check_headline(text: str, h: dict, where: str) -> None:
    """What the headline says is what metrics.json's ``headline`` holds, and what follows from its ladder
    numbers by the stated rules (worst leg by absolute error, a tie below the stated fraction, no best switch
    when none helps)."""
    m = re.match(rf"The paper's model is off by up to ({_NUM}) N·m on legs? (\d+(?:(?:, | and )\d+)*)", text)
    assert m, f"{where}: {text[:120]}"
    assert m.group(1) == f"{h['paper_max_error']:.3g}", where
    legs = [int(x) for x in re.findall(r"\d", m.group(2))]
    assert legs == h["worst_legs"] and h["worst_leg"] == legs[0], where
    shares = re.findall(rf"({_NUM}) %", text.split("peak torque")[0])
    assert shares == [f"{100 * x:.1f}" for x in h["worst_legs_relative"]], where
    # the rule, recomputed from the error per leg: largest absolute error, legs within 1e-9 (relative) tie
    own = {s: e[legs[0] - 1] for s, e in h["error_of_choice_alone"].items()}
    ranked = sorted(own, key=lambda s: -own[s])
    margin = own[ranked[0]] - own[ranked[1]]
    tie = margin < h["cause_tie_fraction"] * h["paper_max_error"]
    assert h["cause_tie"] is tie and h["runner_up"] == ranked[1] and h["cause_margin"] == pytest.approx(margin), where
    assert f"below the {100 * h['cause_tie_fraction']:g} %" in text or f"below {100 * h['cause_tie_fraction']:g} %" in text
    share = f"{100 * margin / h['paper_max_error']:.2g} % of the error"
    assert f"{margin:.3g} N·m" in text and share in text, where
    if tie:
        named = re.search(r"a tie between (.+?): alone", text)
        assert named, where
        assert re.findall(r"`([a-z-]+)`", named.group(1)) == h["main_causes"] and h["main_cause"] is None, where
        assert h["main_causes"][:2] == ranked[:2], where
    else:
        assert f"Its main cause is `{ranked[0]}`:" in text and f"the runner-up, `{ranked[1]}`" in text, where
        assert h["main_cause"] == ranked[0] and h["main_causes"] == [ranked[0]], where
    reductions = {s: r[legs[0] - 1] for s, r in h["reduction_by_switch"].items()}
    best = max(reductions, key=lambda s: reductions[s])
    if reductions[best] < 1e-9:
        assert h["best_single_switch"] is None and "No single switch reduces it" in text, where
    else:
        assert h["best_single_switch"] == best and f"helps most is `{best}`" in text, where
    assert ("errors partly cancel" in text) is (h["paper_max_error"] < own[ranked[0]]) is h["choices_cancel"], where


def test_every_committed_headline_is_its_metrics():
    """On every run of the committed campaign (validation/latest), the headline of report.md states what
    metrics.json holds (error, leg(s) and their shares, main cause or tie with the runner-up and margin, the best
    single switch or none), and the index's row too."""
    latest = ROOT / "validation" / "latest"
    index = (latest / "index.md").read_text()
    runs = json.loads((latest / "index.json").read_text())
    assert len(runs) >= 9
    for entry in runs:
        d = latest / entry["run"]
        h = json.loads((d / "metrics.json").read_text())["headline"]
        assert h == entry["headline"], entry["run"]
        _check_headline(_headline_of((d / "report.md").read_text()), h, entry["run"])
        row = next(ln for ln in index.splitlines() if f"({entry['run']}/report.md)" in ln)
        assert f"`{report.cause_label(h)}`" in row and f"{h['paper_max_error']:.3f} N·m" in row, entry["run"]
    # the runs the issue named: gate/paper is a tie, gate/paper-identified has no helping switch, line/
    # paper-identified names legs 2 and 3 together
    by = {e["run"]: e["headline"] for e in runs}
    assert by["gate_paper"]["cause_tie"] and set(by["gate_paper"]["main_causes"]) == {"platform-mass", "exact-bars"}
    assert by["gate_paper-identified"]["best_single_switch"] is None
    assert by["line_paper-identified"]["worst_legs"] == [2, 3]


def test_the_headline_check_sees_a_wrong_cause():
    """The check above fails when the text names another cause than metrics.json's numbers give."""
    d = ROOT / "validation" / "latest" / "line_paper"
    h = json.loads((d / "metrics.json").read_text())["headline"]
    text = _headline_of((d / "report.md").read_text())
    _check_headline(text, h, "line_paper")
    with pytest.raises(AssertionError):
        _check_headline(text.replace(f"main cause is `{h['main_cause']}`", "main cause is `rod-inertia`"), h, "x")
    with pytest.raises(AssertionError):
        _check_headline(text, {**h, "best_single_switch": None}, "x")


def test_readme_shows_the_committed_campaign():
    """README.md's headline table is validation/latest/index.md's (its first six columns, the same rows)."""
    index = [
        r
        for r in (ROOT / "validation" / "latest" / "index.md").read_text().splitlines()
        if r.startswith("| [") and len(r.strip("|").split("|")) == 7  # the Delta's table (not the other robots')
    ]
    readme = [r for r in (ROOT / "README.md").read_text().splitlines() if r.startswith("| [") and "validation/latest/" in r]
    cells = lambda row: [c.strip() for c in row.strip("|").split("|")]  # noqa: E731
    assert len(readme) == len(index) > 0
    for a, b in zip(readme, index):
        assert cells(a)[0] == cells(b)[0].replace("](", "](validation/latest/") and cells(a)[1:] == cells(b)[1:6]
