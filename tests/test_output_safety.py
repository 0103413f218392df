"""The output rule: deltarod never deletes or overwrites a file it did not write; every output set is written
whole or not at all; an interrupted or failed run leaves the earlier output as it was and no temporary behind.

Every check compares whole folder trees byte for byte (tests/safety.py) before and after, so nothing here has
a tolerance. Expensive computations are done once and reused (a validation run on a one-sample trajectory);
the failures are injected in the writing phase, where the rule matters.
"""

from __future__ import annotations

import concurrent.futures as cf
import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

import safety
from deltarod.analysis import studies
from deltarod.cli import main
from deltarod.core import figures, files, output, params, signals, stream, trajectories
from deltarod.core.errors import DeltarodError
from deltarod.core.output import MANIFEST, OutputConflict
from deltarod.reporting import campaign, report, study_report
from deltarod.robots.delta_rod import description

SRC = str(Path(__file__).resolve().parents[1] / "src")


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def one_error_line(res, *fragments) -> str:
    """The command failed with exit 2 and exactly one line on stderr, naming each fragment."""
    assert res.exit_code == 2, (res.exit_code, res.output)
    err = res.stderr.strip()
    assert len(err.splitlines()) == 1 and err.startswith("deltarod: error: ") and "Traceback" not in res.stderr, err
    for frag in fragments:
        assert frag in err, (frag, err)
    return err


def own_files(d: Path) -> dict[str, dict]:
    """The files of the output set of ``d`` (its manifest's "."), checked against the folder: every file in
    ``d`` but the manifest is listed there with its exact size and SHA-256, and every listed file exists."""
    doc = json.loads((d / MANIFEST).read_text())
    listed = doc["sets"]["."]["files"]
    present = sorted(p.relative_to(d).as_posix() for p in d.rglob("*") if p.is_file() and p.name != MANIFEST)
    assert present == sorted(listed), (present, sorted(listed))
    for rel, e in listed.items():
        assert e == output.manifest._entry(d / rel), rel
    return listed


# ------------------------------------------------------------------------------------------------ inputs
@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """Valid inputs for every command: a trajectory CSV, a campaign, a measurement and a joint log."""
    d = tmp_path_factory.mktemp("inputs")
    files.write_trajectory(d / "traj.csv", trajectories.standard("gate"))
    (d / "campaign.yaml").write_text("runs:\n  - trajectory: static:0,0,-0.8\n")
    assert invoke("measure", "--trajectory", "gate", "--out", d / "measured.csv").exit_code == 0
    assert invoke("synthetic-log", "--trajectory", "gate", "--out", d / "log.csv").exit_code == 0
    return d


@pytest.fixture(scope="module")
def static_run():
    """One validation run (computed once): the reference against the paper's model at one static pose."""
    return report.run(params.preset("paper"), "paper", trajectories.standard("static:0,0,-0.8"), command="test")


@pytest.fixture
def cached_run(monkeypatch, static_run):
    """``report.run`` returns the precomputed run: the commands then only write."""
    calls = []

    def run(*args, **kwargs):
        calls.append(args)
        return static_run

    monkeypatch.setattr(report, "run", run)
    return calls


# (name, argv given the output path and the inputs folder, kind of output)
COMMANDS = [
    ("validate", lambda o, i: ["validate", "--trajectory", "static:0,0,-0.8", "--out", o, "--quiet"], "dir"),
    ("validate-campaign", lambda o, i: ["validate", "--campaign", i / "campaign.yaml", "--out", o, "--quiet"], "dir"),
    ("validate-trajectories", lambda o, i: ["validate", "--trajectory", "gate", "--trajectory", "line", "--out", o], "dir"),
    ("validate-measured-option", lambda o, i: ["validate", "--measured", i / "log.csv", "--out", o], "dir"),
    ("validate-measured", lambda o, i: ["validate-measured", "--measured", i / "log.csv", "--out", o], "dir"),
    ("identify", lambda o, i: ["identify", "--measured", i / "measured.csv", "--no-rod", "--out", o], "dir"),
    ("control", lambda o, i: ["control", "--trajectory", "gate", "--out", o, "--quiet"], "dir"),
    ("study-workspace", lambda o, i: ["study", "workspace", "--x", "0", "--y", "0", "--z", "-0.8", "--out", o], "dir"),
    ("study-speed", lambda o, i: ["study", "speed", "--factors", "1", "--out", o], "dir"),
    ("study-sweep", lambda o, i: ["study", "sweep", "--param", "m_p=0.1:0.2:2", "--out", o], "dir"),
    ("urdf", lambda o, i: ["urdf", "--out", o], "dir"),
    ("torques", lambda o, i: ["torques", "--trajectory", "gate", "--out", o], "file"),
    ("torques-terms", lambda o, i: ["torques", "--trajectory", "gate", "--out", o.with_name("tau.csv"), "--terms", o], "file"),
    (
        "torques-out-with-terms",
        lambda o, i: ["torques", "--trajectory", "gate", "--terms", o.with_name("t.csv"), "--out", o],
        "file",
    ),
    ("joints", lambda o, i: ["joints", "--trajectory", "gate", "--out", o], "file"),
    ("rod", lambda o, i: ["rod", "--trajectory", "gate", "--out", o], "file"),
    ("trajectory", lambda o, i: ["trajectory", "gate", "--out", o], "file"),
    ("trajectory-fourier", lambda o, i: ["trajectory", "fourier", "--no-optimize", "--out", o], "file"),
    ("params", lambda o, i: ["params", "paper", "--out", o], "file"),
    ("measure", lambda o, i: ["measure", "--trajectory", "gate", "--out", o], "file"),
    ("synthetic-log", lambda o, i: ["synthetic-log", "--trajectory", "gate", "--out", o], "file"),
    ("excite", lambda o, i: ["excite", "--no-optimize", "--out", o], "file"),
    ("viz-html", lambda o, i: ["viz", "--trajectory", "gate", "--html", o], "file"),
    ("mjcf", lambda o, i: ["mjcf", "--out", o], "file"),
]


@pytest.mark.parametrize("argv, kind", [c[1:] for c in COMMANDS], ids=[c[0] for c in COMMANDS])
def test_a_foreign_file_in_the_output_survives_every_command(tmp_path, inputs, argv, kind):
    """Refused up front with one line naming the foreign file; the folder tree is byte-identical after."""
    work = tmp_path / "work"
    work.mkdir()
    if kind == "dir":
        out = work / "out"
        out.mkdir()
        (out / "notes.txt").write_text("my notes\n")
        fragments = ["refusing to write into", "notes.txt", "not written by deltarod", "--into-existing"]
    else:
        out = work / "mine.csv"
        out.write_text("t,tau1\n0,1\n")
        fragments = ["refusing to overwrite", str(out), "not written by deltarod"]
    before = safety.snapshot(work)
    t0 = time.perf_counter()
    res = invoke(*argv(out, inputs))
    one_error_line(res, *fragments)
    safety.assert_unchanged(before, work)
    assert time.perf_counter() - t0 < 20  # refused before the work (a generous bound on a loaded machine)


@pytest.mark.parametrize("kind", ["dir", "file"])
def test_a_file_deltarod_wrote_and_the_user_changed_is_theirs(tmp_path, kind):
    if kind == "dir":
        out = tmp_path / "u"
        assert invoke("urdf", "--out", out).exit_code == 0
        edited = out / description.URDF_NAME
        argv = ["urdf", "--out", out]
    else:
        out = edited = tmp_path / "gate.csv"
        assert invoke("trajectory", "gate", "--out", out).exit_code == 0
        argv = ["trajectory", "gate", "--out", out]
    edited.write_text(edited.read_text() + "<!-- mine -->\n")
    before = safety.snapshot(tmp_path)
    one_error_line(invoke(*argv), str(edited.name), "changed since deltarod wrote it")
    if kind == "dir":  # beside a changed file: still not overwritten (the new output would replace it)
        one_error_line(invoke(*argv, "--into-existing"), "refusing to overwrite", str(edited))
    safety.assert_unchanged(before, tmp_path)


def test_into_existing_writes_beside_foreign_files_and_replaces_only_its_own(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n")
    (out / "sub").mkdir()
    (out / "sub" / "data.bin").write_bytes(b"\x00\x01")
    (out / "empty").mkdir()
    theirs = {k: v for k, v in safety.snapshot(out).items()}
    assert invoke("control", "--trajectory", "gate", "--compare", "--out", out, "--quiet", "--into-existing").exit_code == 0
    assert {"tracking_traditional.csv", "tracking_paper.csv", "metrics.json", "tracking.png"} <= {p.name for p in out.iterdir()}
    assert invoke("urdf", "--out", out, "--into-existing").exit_code == 0
    after = safety.snapshot(out)
    assert {k: after[k] for k in theirs} == theirs  # the user's files, untouched
    doc = json.loads((out / MANIFEST).read_text())
    assert sorted(doc["sets"]["."]["files"]) == [description.URDF_NAME, description.CLOSURES_NAME]
    assert sorted(set(after) - set(theirs)) == sorted([MANIFEST, description.URDF_NAME, description.CLOSURES_NAME])
    assert safety.temporaries(tmp_path) == []


# ----------------------------------------------------------------------------------- whole or not at all
def boom_after_first(monkeypatch, module, name):
    """Make ``module.name`` do its work once, then raise (a failure in the middle of writing a set)."""
    real = getattr(module, name)
    calls = []

    def fail(*args, **kwargs):
        calls.append(1)
        if len(calls) > 1:
            raise OSError(28, "No space left on device")
        return real(*args, **kwargs)

    monkeypatch.setattr(module, name, fail)
    return calls


def test_validate_failing_rerun_leaves_the_earlier_report_whole(tmp_path, cached_run, monkeypatch):
    out = tmp_path / "report"
    assert invoke("validate", "--trajectory", "static:0,0,-0.8", "--out", out, "--quiet").exit_code == 0
    own_files(out)
    before = safety.snapshot(tmp_path)
    calls = boom_after_first(monkeypatch, figures, "save")
    res = invoke("validate", "--trajectory", "static:0,0,-0.8", "--out", out, "--quiet")
    one_error_line(res, "No space left on device")
    assert len(calls) == 2  # it failed in the middle of writing the figures
    safety.assert_unchanged(before, tmp_path)


def test_campaign_failing_at_run_2_writes_nothing(tmp_path, inputs, cached_run):
    """The campaign is one output set: run 1 is computed and written (in the temporary), run 2 fails; the earlier
    output is byte-identical, with neither run 1's folder nor an index."""
    out = tmp_path / "camp"
    assert invoke("urdf", "--out", out).exit_code == 0  # an earlier deltarod output there
    camp = tmp_path / "c.yaml"
    camp.write_text(f"runs:\n  - trajectory: static:0,0,-0.8\n  - trajectory: {tmp_path / 'missing.csv'}\n")
    before = safety.snapshot(tmp_path)
    one_error_line(invoke("validate", "--campaign", camp, "--out", out, "--quiet"), "missing.csv")
    assert len(cached_run) == 1
    safety.assert_unchanged(before, tmp_path)


def test_identify_failing_rerun_keeps_the_earlier_set_and_a_rerun_leaves_no_stale_file(tmp_path, inputs, monkeypatch):
    out = tmp_path / "id"
    base = ["identify", "--measured", inputs / "measured.csv", "--model", "reference", "--clamp", "--out", out]
    assert invoke(*base, "--verify", "gate", "--truth", "paper").exit_code == 0
    assert {"identified.yaml", "verification.csv", "report.md"} <= set(own_files(out))
    assert (out / "figures" / "verification.png").exists()
    before = safety.snapshot(tmp_path)
    boom_after_first(monkeypatch, figures, "save")
    one_error_line(invoke(*base), "No space left on device")
    safety.assert_unchanged(before, tmp_path)
    monkeypatch.undo()
    assert invoke(*base).exit_code == 0  # without --verify: the verification files must go
    listed = own_files(out)
    assert "verification.csv" not in listed and "figures/verification.png" not in listed
    assert not (out / "verification.csv").exists() and not (out / "figures" / "verification.png").exists()
    assert safety.temporaries(tmp_path) == []


def test_control_failing_rerun_leaves_nothing_and_a_rerun_replaces_completely(tmp_path, monkeypatch):
    from deltarod.analysis import control

    out = tmp_path / "ctl"
    assert invoke("control", "--trajectory", "gate", "--compare", "--out", out, "--quiet").exit_code == 0
    assert {"tracking_traditional.csv", "tracking_paper.csv"} <= set(own_files(out))
    before = safety.snapshot(tmp_path)

    def no_figure(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(control, "figure", no_figure)
    one_error_line(
        invoke("control", "--trajectory", "gate", "--feedforward", "reference", "--out", out, "--quiet"),
        "No space left on device",
    )
    safety.assert_unchanged(before, tmp_path)  # not metrics.json and the log without the figure
    fresh = tmp_path / "fresh"
    one_error_line(invoke("control", "--trajectory", "gate", "--out", fresh, "--quiet"), "No space left")
    assert not fresh.exists()  # a failing control into a new folder leaves nothing at all
    monkeypatch.undo()
    assert invoke("control", "--trajectory", "gate", "--feedforward", "reference", "--out", out, "--quiet").exit_code == 0
    assert sorted(own_files(out)) == ["metrics.json", "tracking.png", "tracking_reference.csv"]


def test_urdf_writes_both_files_or_neither(tmp_path, monkeypatch):
    out = tmp_path / "u"
    assert invoke("urdf", "--out", out).exit_code == 0
    assert invoke("urdf", "--params", "paper-identified", "--out", tmp_path / "new").exit_code == 0
    before = safety.snapshot(tmp_path)

    def broken(self):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(description.Description, "sidecar", broken)
    for where in (out, tmp_path / "other"):
        one_error_line(invoke("urdf", "--params", "paper-identified", "--out", where), "No space left on device")
    safety.assert_unchanged(before, tmp_path)


def test_torques_with_terms_writes_both_files_or_neither(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder\n")
    before = safety.snapshot(tmp_path)
    res = invoke("torques", "--trajectory", "gate", "--terms", tmp_path / "ok.csv", "--out", blocker / "tau.csv")
    one_error_line(res, str(blocker))
    safety.assert_unchanged(before, tmp_path)  # no ok.csv
    # and when the second file fails while being written (after the first one was): neither is put in place
    assert invoke("torques", "--trajectory", "gate", "--terms", tmp_path / "ok.csv", "--out", tmp_path / "tau.csv").exit_code == 0
    before = safety.snapshot(tmp_path)
    with pytest.raises(DeltarodError, match=r"cannot write .*tau\.csv: No space left on device"):
        with files.output_set():
            files.write_text_atomic(tmp_path / "ok.csv", "t\n1\n")
            with files.atomic_path(tmp_path / "tau.csv") as tmp:
                tmp.write_text("t\n")
                raise OSError(28, "No space left on device")
    safety.assert_unchanged(before, tmp_path)


def test_study_outputs_are_one_set_and_its_cases_a_cache(tmp_path, monkeypatch):
    st = studies.workspace("paper", "0", "0", "-0.8")
    out = tmp_path / "ws"
    with cf.ThreadPoolExecutor(1) as ex:
        res = study_report.run(st, out, ex, progress=False)
    assert (
        res.table_path.parent == out
        and res.summary == out / "summary.md"
        and all(p.parent == out / "figures" for p in res.figures)
    )
    doc = json.loads((out / MANIFEST).read_text())
    assert doc["caches"] == ["cases"] and "summary.md" in doc["sets"]["."]["files"]
    before = safety.snapshot(tmp_path)

    def broken(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(study_report, "write_summary", broken)
    with pytest.raises(DeltarodError, match=f"cannot write {out}: No space left on device"), cf.ThreadPoolExecutor(1) as ex:
        study_report.run(st, out, ex, progress=False)
    safety.assert_unchanged(before, tmp_path)  # every case was stored already: nothing at all changed


# ------------------------------------------------------------------------------------ re-runs, folders
def test_a_rerun_into_an_earlier_campaign_leaves_no_stale_file_and_collisions_get_own_folders(tmp_path, inputs):
    """``static:0,0,-0.8`` and ``-0.9`` (same file stem), ``paper`` and ``paper.yaml`` (same stem): each run has
    its own folder, and each index row links to its own report."""
    assert invoke("params", "paper-identified", "--out", tmp_path / "paper.yaml").exit_code == 0
    camp = tmp_path / "c.yaml"
    camp.write_text(
        "runs:\n  - trajectory: ['static:0,0,-0.8', 'static:0,0,-0.9']\n"
        f"  - trajectory: static:0,0,-0.8\n    params: {tmp_path / 'paper.yaml'}\n"
    )
    out = tmp_path / "camp"
    assert invoke("validate", "--campaign", camp, "--out", out, "--quiet").exit_code == 0
    specs, _ = campaign.load(camp)
    names = campaign.slugs(specs)
    assert len(set(names)) == 3 and names[1] == "static-0_0_-0.9_paper"
    index = json.loads((out / "index.json").read_text())
    assert [e["run"] for e in index] == names
    md = (out / "index.md").read_text()
    html = (out / "index.html").read_text()
    for spec, name in zip(specs, names):
        m = json.loads((out / name / "metrics.json").read_text())
        assert (m["run"]["trajectory"], m["run"]["params"]) == (spec.trajectory, spec.params)
        assert md.count(f"]({name}/report.md)") == 1 and html.count(f'href="{name}/report.html"') == 1
    own_files(out)
    # a single validation into the campaign's folder replaces it completely
    assert invoke("validate", "--trajectory", "static:0,0,-0.8", "--out", out, "--quiet").exit_code == 0
    listed = own_files(out)
    assert "index.json" not in listed and not any((out / n).exists() for n in names)
    assert safety.temporaries(tmp_path) == []


def test_campaign_folder_names():
    S = campaign.RunSpec
    specs = [
        S("static:0,0,-0.8", "paper"),
        S("static:0,0,-0.9", "paper"),
        S("a/x.csv", "paper"),
        S("b/x.csv", "paper"),
        S("gate", "paper"),
        S("gate", "paper.yaml"),
        S("gate", "paper"),
        S("line", "paper-identified"),
    ]
    names = campaign.slugs(specs)
    assert len({n.lower() for n in names}) == len(names)
    assert names[:2] == ["static-0_0_-0.8_paper", "static-0_0_-0.9_paper"]  # unique base names are kept as they are
    assert names[2].startswith("x_paper-") and names[3].startswith("x_paper-") and names[2] != names[3]
    assert names[4].startswith("gate_paper-") and names[5].startswith("gate_paper-") and names[6] == names[4] + "-2"
    assert names[7] == "line_paper-identified"
    assert campaign.slugs(specs) == names  # deterministic
    assert campaign.slugs([S("gate", "paper"), S("line", "paper")]) == ["gate_paper", "line_paper"]
    assert all(n[0] != "." and "/" not in n for n in campaign.slugs([S("../.hidden/x y.csv", "p:q.yaml")]))


@pytest.mark.parametrize("where", [".", ""])
def test_the_current_folder_works_and_an_empty_path_is_refused(tmp_path, monkeypatch, where):
    monkeypatch.chdir(tmp_path)
    if where == "":
        one_error_line(invoke("urdf", "--out", ""), "--out is empty")
        one_error_line(invoke("trajectory", "gate", "--out", ""), "--out is empty")
        assert list(tmp_path.iterdir()) == []
        return
    assert invoke("urdf", "--out", ".").exit_code == 0
    assert invoke("urdf", "--params", "paper-identified", "--out", ".").exit_code == 0
    assert sorted(own_files(tmp_path)) == sorted([description.CLOSURES_NAME, description.URDF_NAME])
    (tmp_path / "mine.txt").write_text("x\n")
    one_error_line(invoke("urdf", "--out", "."), "refusing to write into .", "mine.txt")
    assert invoke("urdf", "--out", ".", "--into-existing").exit_code == 0
    assert (tmp_path / "mine.txt").read_text() == "x\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [MANIFEST, "mine.txt", description.URDF_NAME, description.CLOSURES_NAME]
    )


# --------------------------------------------------------------------------------- the library's rule
def test_output_dir_rule_in_the_library(tmp_path):
    d = tmp_path / "d"
    with files.atomic_dir(d) as tmp:
        (tmp / "a.txt").write_text("1")
        (tmp / "sub").mkdir()
        (tmp / "sub" / "b.txt").write_text("2")
    assert sorted(own_files(d)) == ["a.txt", "sub/b.txt"]
    with files.atomic_dir(d) as tmp:  # replaced completely: no a.txt, no sub/ (and an empty folder is not kept)
        (tmp / "c.txt").write_text("3")
        (tmp / "empty" / "deeper").mkdir(parents=True)
    assert sorted(p.relative_to(d).as_posix() for p in d.rglob("*")) == sorted([MANIFEST, "c.txt"])
    (d / "theirs.txt").write_text("keep")
    with pytest.raises(OutputConflict, match="theirs.txt") as info:
        with files.atomic_dir(d) as tmp:
            raise AssertionError("the block must not run")
    assert info.value.beside and info.value.path == str(d / "theirs.txt")
    with output.policy(into_existing=True):
        with files.atomic_dir(d) as tmp:
            (tmp / "e.txt").write_text("5")
        with pytest.raises(OutputConflict, match="refusing to overwrite .*theirs.txt"):
            with files.atomic_dir(d) as tmp:
                (tmp / "theirs.txt").write_text("would replace theirs")
    assert sorted(p.name for p in d.iterdir()) == sorted([MANIFEST, "e.txt", "theirs.txt"])
    assert (d / "theirs.txt").read_text() == "keep"
    assert safety.temporaries(tmp_path) == []


def test_links_empty_folders_and_an_unreadable_list_are_foreign(tmp_path):
    for name, make in (
        ("link", lambda d: (d / "l").symlink_to("/etc/hostname")),
        ("empty folder", lambda d: (d / "mine").mkdir()),
        ("unreadable list", lambda d: (d / MANIFEST).write_text("{not json")),
    ):
        d = tmp_path / name.replace(" ", "_")
        with files.atomic_dir(d) as tmp:
            (tmp / "x").write_text("x")
        make(d)
        before = safety.snapshot(d)
        with pytest.raises(OutputConflict):
            with files.atomic_dir(d) as tmp:
                (tmp / "x").write_text("y")
        safety.assert_unchanged(before, d)


def test_output_file_rule_in_the_library(tmp_path):
    f = tmp_path / "f.csv"
    files.write_text_atomic(f, "1\n")
    files.write_text_atomic(f, "2\n")  # its own: replaced
    assert f.read_text() == "2\n"
    g = tmp_path / "g.csv"
    g.write_text("theirs\n")
    with pytest.raises(OutputConflict, match="not written by deltarod"):
        files.write_text_atomic(g, "x\n")
    f.write_text("edited\n")
    with pytest.raises(OutputConflict, match="changed since deltarod wrote it"):
        files.write_text_atomic(f, "3\n")
    with pytest.raises(DeltarodError, match="empty"):
        files.write_text_atomic("", "x")
    assert (g.read_text(), f.read_text()) == ("theirs\n", "edited\n")
    assert safety.temporaries(tmp_path) == []


def test_outputs_written_at_once_into_one_folder_are_all_listed(tmp_path):
    """Eight writers at once (threads; processes take the same lock on the folder): no entry of the list is lost."""
    names = [f"f{k}.csv" for k in range(8)]
    with cf.ThreadPoolExecutor(8) as ex:
        list(ex.map(lambda n: files.write_text_atomic(tmp_path / n, n * 20000), names))
    doc = json.loads((tmp_path / MANIFEST).read_text())
    assert sorted(doc["sets"]) == names and "pending" not in doc
    for n in names:
        files.write_text_atomic(tmp_path / n, "again")  # each still recognised as deltarod's


@pytest.mark.parametrize("exchange", [True, False], ids=["renameat2", "two-renames"])
def test_a_folder_holding_only_its_earlier_output_is_swapped(tmp_path, monkeypatch, exchange):
    if not exchange:
        monkeypatch.setattr(output.commit, "_exchange", lambda a, b: False)
    d = tmp_path / "d"
    for text in ("1", "2"):
        with files.atomic_dir(d) as tmp:
            (tmp / f"f{text}").write_text(text)
    assert sorted(own_files(d)) == ["f2"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d"]


def test_a_commit_cut_short_is_finished_by_the_next_run(tmp_path, monkeypatch):
    """An in-place commit that dies after moving one file leaves old and new files, all still recognised as
    deltarod's (the list holds both until the commit ends): the next run replaces them all."""
    d = tmp_path / "d"
    (tmp_path / "d").mkdir()
    (d / "theirs.txt").write_text("keep")
    with output.policy(into_existing=True):
        with files.atomic_dir(d) as tmp:
            for n in ("a", "b", "c"):
                (tmp / n).write_text("old " + n)
        real = os.replace
        moved = []

        def cut(src, dst):
            if Path(dst).parent == d and Path(dst).name in "abc":
                if moved:
                    raise SystemExit("killed")
                moved.append(dst)
            return real(src, dst)

        monkeypatch.setattr(output.commit.os, "replace", cut)
        with pytest.raises(SystemExit):
            with files.atomic_dir(d) as tmp:
                for n in ("a", "b", "c"):
                    (tmp / n).write_text("new " + n)
        monkeypatch.undo()
        assert (d / "a").read_text() == "new a" and (d / "b").read_text() == "old b"
        with files.atomic_dir(d) as tmp:
            (tmp / "z").write_text("z")
    assert sorted(p.name for p in d.iterdir()) == sorted([MANIFEST, "theirs.txt", "z"])
    assert (d / "theirs.txt").read_text() == "keep"


def test_stale_temporaries_of_dead_processes_are_removed_live_ones_kept(tmp_path):
    """In a folder of the user's, writing ``out.csv`` removes the temporaries a dead deltarod process left for
    ``out.csv`` only: another output's stay until that output is written, a live process's stay, and a file of the
    user's named like a temporary of another name is never touched."""
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)
    stale_file = tmp_path / f".out.csv.deltarod-tmp-{pid}-abc12345"
    stale_dir = tmp_path / f".rep.deltarod-tmp-{pid}-def45678"
    live = tmp_path / f".out.csv.deltarod-tmp-{os.getppid()}-ghi78901"  # the parent of this process is alive
    stale_file.write_text("half")
    stale_dir.mkdir()
    (stale_dir / "x").write_text("x")
    live.write_text("being written")
    lookalikes = [tmp_path / ".notes.tmp", tmp_path / f".notes.deltarod-tmp-{pid}-abcdefgh"]
    for f in lookalikes:
        f.write_text("mine")
    files.write_text_atomic(tmp_path / "out.csv", "1\n")
    mine = [f.name for f in lookalikes]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([MANIFEST, "out.csv", live.name, stale_dir.name, *mine])
    with files.atomic_dir(tmp_path / "rep") as d:
        (d / "r.md").write_text("r")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([MANIFEST, "out.csv", "rep", live.name, *mine])
    assert all(f.read_text() == "mine" for f in lookalikes)
    # a folder of the user's written into beside their files: its own and its list's temporaries go, theirs stay
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    user = theirs / f".notes.deltarod-tmp-{pid}-abcdefgh"
    user.write_text("mine")
    own = [theirs / f".theirs.deltarod-tmp-{pid}-abc12345", theirs / f".{MANIFEST}.deltarod-tmp-{pid}-def45678"]
    for f in own:
        f.write_text("half")
    with output.policy(into_existing=True), files.atomic_dir(theirs) as d:
        (d / "r.md").write_text("r")
    assert sorted(p.name for p in theirs.iterdir()) == sorted([MANIFEST, "r.md", user.name]) and user.read_text() == "mine"


def test_signals_are_held_back_during_a_commit():
    reached = []
    with signals.raising():
        with pytest.raises(signals.Interrupted) as info:
            with signals.deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)
                reached.append(True)
    assert reached and info.value.signum == signal.SIGTERM and info.value.exit_code == 143


# ------------------------------------------------------------------------------------ signals, killed runs
DRIVER = textwrap.dedent("""
    import pathlib, sys, time
    from deltarod.core import output
    real = pathlib.Path.write_text

    def slow(self, data, *args, **kwargs):  # write half the data, say so, then stall (a large, slow write)
        if output.TMP_MARK in str(self) and output.MANIFEST not in self.name:
            real(self, data[: len(data) // 2], *args, **kwargs)
            print("WRITING", self, flush=True)
            time.sleep(120)
        return real(self, data, *args, **kwargs)

    pathlib.Path.write_text = slow
    from deltarod.cli import main
    main(sys.argv[1:], prog_name="deltarod")
""")


def start_stalled(argv, cwd):
    """Run the command in a subprocess whose writes stall half-way; return it once it is writing."""
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""), MPLBACKEND="Agg")
    proc = subprocess.Popen(
        [sys.executable, "-c", DRIVER, *map(str, argv)],
        cwd=cwd,
        env=env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    line = proc.stdout.readline()
    assert line.startswith("WRITING"), (line, proc.stderr.read() if proc.poll() is not None else "")
    return proc, Path(line.split(" ", 1)[1].strip())


@pytest.mark.parametrize(
    "sig, argv",
    [
        (signal.SIGTERM, ["trajectory", "gate", "--out", "t.csv"]),
        (signal.SIGINT, ["trajectory", "gate", "--out", "t.csv"]),
        (signal.SIGTERM, ["urdf", "--out", "u"]),
    ],
    ids=["SIGTERM-file", "SIGINT-file", "SIGTERM-folder"],
)
def test_a_signal_during_a_write_removes_the_temporaries(tmp_path, sig, argv):
    assert invoke(*argv[:-1], tmp_path / argv[-1]).exit_code == 0  # an earlier output
    before = safety.snapshot(tmp_path)
    proc, tmp = start_stalled(argv, tmp_path)
    assert tmp.exists() and output.is_temporary(tmp.name if argv[0] != "urdf" else tmp.parent.name)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, err
    assert err.strip() == f"deltarod: stopped by {signal.Signals(sig).name}; nothing half-written was left"
    assert safety.temporaries(tmp_path) == []
    safety.assert_unchanged(before, tmp_path)


def test_the_next_run_removes_what_a_killed_run_left(tmp_path):
    for argv in (["trajectory", "gate", "--out", "t.csv"], ["urdf", "--out", "u"]):
        work = tmp_path / argv[0]
        work.mkdir()
        assert invoke(*argv[:-1], work / argv[-1]).exit_code == 0
        before = safety.snapshot(work)
        proc, tmp = start_stalled(argv, work)
        proc.kill()
        proc.communicate(timeout=60)
        assert tmp.exists() and len(safety.temporaries(work)) == 1  # SIGKILL cannot be handled: the temporary stays,
        assert {k: v for k, v in safety.snapshot(work).items() if k in before} == before  # the output is whole,
        assert invoke(*argv[:-1], work / argv[-1]).exit_code == 0
        assert safety.temporaries(work) == []  # and the next run removes the temporary


# ------------------------------------------------------------------------------------ a command's own inputs
def test_an_output_that_is_the_commands_own_input_is_refused(tmp_path):
    """deltarod wrote the trajectory, so the output rule alone would let ``torques --out`` replace it: the command's
    own input is refused by name, through a link too, and the file is left as it was."""
    g = tmp_path / "g.csv"
    assert invoke("trajectory", "gate", "--out", g).exit_code == 0
    before = safety.snapshot(tmp_path)
    one_error_line(invoke("torques", "--trajectory", g, "--out", g), f"refusing to write {g}", f"input --trajectory {g}")
    (tmp_path / "link.csv").symlink_to(g)
    one_error_line(invoke("torques", "--trajectory", tmp_path / "link.csv", "--out", g), "input --trajectory")
    (tmp_path / "link.csv").unlink()
    assert safety.snapshot(tmp_path) == before
    assert invoke("torques", "--trajectory", g, "--out", tmp_path / "tau.csv").exit_code == 0


def test_an_output_folder_whose_earlier_set_holds_an_input_is_refused(tmp_path):
    """A parameter file deltarod wrote into a folder (an identification's, say) given as the input of a command
    whose --out is that folder: replacing the folder's earlier set would delete it, so the run is refused and the
    folder left byte for byte; the same input into another folder is fine."""
    z = tmp_path / "z"
    with files.atomic_dir(z) as d:
        (d / "identified.yaml").write_text(params.dumps(params.preset("paper")))
        (d / "report.md").write_text("an earlier report\n")
    before = safety.snapshot(tmp_path)
    res = invoke("validate", "--trajectory", "static:0,0,-0.8", "--params", z / "identified.yaml", "--out", z)
    one_error_line(res, f"refusing to write into {z}", f"--params {z / 'identified.yaml'}")
    assert safety.snapshot(tmp_path) == before
    res = invoke("validate", "--trajectory", "static:0,0,-0.8", "--params", z / "identified.yaml", "--out", tmp_path / "r")
    assert res.exit_code == 0, res.output


def test_a_full_disk_names_the_output_and_leaves_the_earlier_one(tmp_path, monkeypatch):
    """A write the disk refuses (ENOSPC: the error names no file) is one line naming the output being written; the
    earlier output is byte for byte as it was and no temporary is left."""
    tau = tmp_path / "tau.csv"
    assert invoke("torques", "--trajectory", "gate", "--out", tau).exit_code == 0
    before = safety.snapshot(tmp_path)

    def full(self, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(stream._CsvWriter, "_write", full)
    res = invoke("torques", "--trajectory", "line", "--out", tau)
    one_error_line(res, f"cannot write {tau}: No space left on device", "earlier output is as it was")
    assert safety.snapshot(tmp_path) == before


def test_an_output_file_named_as_a_folder_is_refused(tmp_path):
    """``--out newdir/`` for a command that writes a file: refused before any work (it wrote a file called newdir)."""
    one_error_line(invoke("torques", "--trajectory", "gate", "--out", f"{tmp_path}/newdir/"), "names a folder (it ends with /)")
    assert list(tmp_path.iterdir()) == []
