"""Model error studies (deltarod.analysis.studies, ``deltarod study``): a case re-run alone gives the table's numbers,
the speed law, unreachable points kept and named, resume after SIGKILL without recomputation, and the same
table from the process pool and from Dask."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from deltarod.analysis import studies
from deltarod.cli.studies import study
from deltarod.core.errors import DeltarodError
from deltarod.core.terms import TERM_NAMES
from deltarod.reporting import study_report

# x in {-0.5, 0, 0.5}, y = 0; z = -1.15: beyond the rod (l1 + l2 = 1.123 m); z = -0.75: reachable;
# z = -0.35: out of reach of the legs, and on the axis nearer O than the rod's shortest length (max(l1, l2) =
# 0.6 m), which is farther out of reach there.
WS = dict(x="-0.5:0.5:3", y="0", z="-1.15:-0.35:3")
WS_ARGS = ["--x", WS["x"], "--y", WS["y"], "--z", WS["z"]]
COLUMNS = [
    "case",
    "kind",
    "x",
    "y",
    "z",
    "status",
    "message",
    "rung",
    "term",
    "leg",
    "reference_peak",
    "model_peak",
    "error_peak",
    "error_rms",
]


def invoke(args):
    res = CliRunner().invoke(study, args)
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        raise res.exception
    assert res.exit_code == 0, res.output
    return res


def table_path(out: Path) -> Path:
    return next(p for p in (out / "results.parquet", out / "results.csv") if p.exists())


@pytest.fixture(scope="module")
def ws(tmp_path_factory):
    out = tmp_path_factory.mktemp("ws") / "study"
    res = invoke(["workspace", *WS_ARGS, "--workers", "2", "--quiet", "--out", str(out)])
    assert "9 cases (9 computed, 0 already stored); 3 ok, 6 unreachable" in res.output
    return out, studies.workspace("paper", **WS), studies.read_table(table_path(out))


# ------------------------------------------------------------------------------------------ outputs and the table
def test_workspace_outputs_and_columns(ws):
    out, st, table = ws
    assert table.names == COLUMNS
    n_rows = len(st.cases) * len(studies.RUNGS) * len(studies.RESULT_TERMS) * 3
    assert len(table) == n_rows
    assert set(table["term"]) == set(TERM_NAMES) | {"total"}
    assert list(dict.fromkeys(table["rung"])) == [
        "paper",
        "+rod-inertia",
        "+rod-metric",
        "+platform-mass",
        "+exact-bars",
        "all four",
    ]
    assert sorted(p.name for p in (out / "figures").glob("*.png")) == [
        "workspace_z-0.350.png",
        "workspace_z-0.750.png",
        "workspace_z-1.150.png",
    ]
    summary = (out / "summary.md").read_text()
    assert "The paper model is worst at" in summary and "the switch that explains it is" in summary
    assert len(list((out / "cases").glob("*.json"))) == 9
    ok = table.where(status="ok", rung="all four", term="total")
    assert np.all(ok["error_peak"] < 1e-9)  # the ladder is complete: all four switches = the reference


def test_a_case_rerun_alone_gives_the_tables_numbers(ws):
    out, st, table = ws
    ok_cases = [c for c in st.cases if table.where(case=c.key)["status"][0] == "ok"]
    assert len(ok_cases) == 3
    for case in ok_cases[:2]:
        again = studies.run_case(case)
        rows = table.where(case=case.key)
        assert again.status == "ok"
        np.testing.assert_array_equal(rows["model_peak"], again.model_peak.ravel())
        np.testing.assert_array_equal(rows["error_peak"], again.error_peak.ravel())
        np.testing.assert_array_equal(rows["error_rms"], again.error_rms.ravel())
        np.testing.assert_array_equal(
            rows["reference_peak"], np.broadcast_to(again.reference_peak, again.model_peak.shape).ravel()
        )
        # the case is its own JSON: the stored copy rebuilds the same case, with the same key
        stored = json.loads((out / "cases" / f"{case.key}.json").read_text())
        assert studies.Case.from_dict(stored["case"]) == case and studies.Case.from_dict(stored["case"]).key == case.key


def test_unreachable_points_are_kept_and_named(ws):
    _, st, table = ws
    for case in st.cases:
        rows = table.where(case=case.key)
        assert len(rows) == len(studies.RUNGS) * len(studies.RESULT_TERMS) * 3  # kept, not dropped
        status, message = rows["status"][0], rows["message"][0]
        z = case.coordinates["z"]
        if z == -0.75:
            assert status == "ok" and message == ""
            assert np.all(np.isfinite(rows["error_peak"]))
        else:
            assert status == "unreachable"
            if z == -1.15:
                assert "rod cannot reach" in message, message
            else:
                assert ("rod cannot follow" in message) if case.coordinates["x"] == 0 else ("leg" in message), message
            assert np.all(np.isnan(rows["error_peak"]))


def test_csv_without_pyarrow_reads_back_equal(ws, tmp_path, monkeypatch):
    _, _, table = ws
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    path = table.write(tmp_path / "results")
    assert path.suffix == ".csv"
    assert studies.read_table(path).equals(table)


# ------------------------------------------------------------------------------------------ speed
def test_speed_law(tmp_path):
    out = tmp_path / "speed"
    invoke(["speed", "--factors", "0.75,1,1.5", "--params", "paper-identified", "--quiet", "--out", str(out)])
    table = studies.read_table(table_path(out))
    assert set(table["status"]) == {"ok"}
    base = table.where(time_scale=1.0)
    checked = 0
    for f in (0.75, 1.5):
        rows = table.where(time_scale=f)
        assert np.all(rows["speed"] == 1 / f)
        assert list(rows["term"]) == list(base["term"]) and list(rows["rung"]) == list(base["rung"])
        gravity = np.char.endswith(base["term"].astype(str), "_gravity")
        np.testing.assert_allclose(rows["error_peak"][gravity], base["error_peak"][gravity], rtol=0, atol=1e-12)
        np.testing.assert_allclose(rows["reference_peak"][gravity], base["reference_peak"][gravity], rtol=0, atol=1e-12)
        inertia = np.char.endswith(base["term"].astype(str), "_inertia") & (base["error_peak"] > 1e-6)
        ratio = rows["error_peak"][inertia] / base["error_peak"][inertia]
        np.testing.assert_allclose(ratio, 1 / f**2, rtol=1e-9, atol=0)  # speed = 1/f: error ∝ speed²
        checked += int(inertia.sum())
    assert checked >= 20  # bars, platform and rod inertia, on several rungs and legs


def test_speed_factors_must_keep_whole_milliseconds():
    with pytest.raises(DeltarodError, match="whole"):
        studies.speed("paper", "gate", (1.0, 0.333))
    with pytest.raises(DeltarodError, match="positive"):
        studies.speed("paper", "gate", "1,-2")


# ------------------------------------------------------------------------------------------ sweep
def test_sweep_table_and_validation(tmp_path):
    out = tmp_path / "sweep"
    invoke(["sweep", "--param", "m_p=0:0.4:3", "--quiet", "--out", str(out)])
    table = studies.read_table(table_path(out))
    assert "m_p" in table.names and sorted(set(table["m_p"])) == [0.0, 0.2, 0.4]
    zero = table.where(m_p=0.0, rung="paper")
    assert np.all(zero.where(term="platform_gravity")["error_peak"] == 0)  # no platform, nothing missed
    assert np.all(table.where(m_p=0.4, rung="paper", term="platform_gravity")["error_peak"] > 0)
    for bad, what in (
        (["m_a=-0.1:0.3:3"], "m_a must be positive"),
        (["l1=0.1:0.6:3"], "rod cannot reach"),
        (["alpha_deg=0:1:2"], "cannot be swept"),
        (["nope=0:1:2"], "expected one of"),
        (["m_p=0:1:2", "m_b=0.1:1:2", "a=0.3:0.4:2"], "one or two"),
        (["m_p=0:1:2.5"], "START:STOP:COUNT"),
    ):
        target = tmp_path / f"bad{len(what)}"
        with pytest.raises(DeltarodError, match=what):
            invoke(["sweep", *sum((["--param", b] for b in bad), []), "--quiet", "--out", str(target)])
        assert not target.exists()  # refused before any case ran


# ------------------------------------------------------------------------------------------ resume after a kill
def test_interrupted_study_resumes_without_recomputing(tmp_path):
    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-c",
        "from deltarod.cli.studies import study; study()",
        "workspace",
        "--x",
        "-0.2:0.2:6",
        "--y",
        "-0.2:0.2:5",
        "--z",
        "-0.8",
        "--workers",
        "1",
        "--batch",
        "1",
        "--quiet",
        "--out",
        str(out),
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while len(list((out / "cases").glob("*.json"))) < 5:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no case stored within 60 s"
            time.sleep(0.002)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the study, its fork server and its worker
        proc.communicate()
    before = {d["key"]: (d["run_id"], d["computed_at"]) for d in studies.stored_cases(out)}
    assert 5 <= len(before) < 30
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert f"30 cases ({30 - len(before)} computed, {len(before)} already stored)" in done.stdout
    after = list(studies.stored_cases(out))
    assert len(after) == 30
    assert all(d["compute_count"] == 1 for d in after)  # no case was computed twice
    for d in after:
        if d["key"] in before:
            assert (d["run_id"], d["computed_at"]) == before[d["key"]]  # stored before the kill: kept as is
    assert len({d["run_id"] for d in after if d["key"] not in before}) == 1
    assert len(studies.read_table(table_path(out))) == 30 * len(studies.RUNGS) * len(studies.RESULT_TERMS) * 3


# ------------------------------------------------------------------------------------------ executors
def test_results_do_not_depend_on_the_executor(tmp_path):
    distributed = pytest.importorskip("distributed")
    st = studies.workspace("paper", x="-0.1:0.1:2", y="0", z="-1.15:-0.8:2")  # two reachable, two not
    a = study_report.run(st, tmp_path / "pool", workers=2, progress=False, figures=False)
    with (
        distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster,
        distributed.Client(cluster) as client,
    ):
        b = study_report.run(st, tmp_path / "dask", client.get_executor(), progress=False, figures=False)
    assert a.computed == b.computed == 4
    assert a.table.equals(b.table)
    assert studies.read_table(a.table_path).equals(studies.read_table(b.table_path))
    assert set(a.table["status"]) == {"ok", "unreachable"}


def test_dask_missing_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    with pytest.raises(DeltarodError, match=r"pip install 'deltarod\[distributed\]'"):
        with studies.open_executor("dask"):
            pass


def test_case_keys_are_hashes_of_their_json():
    st = studies.workspace("paper", x="-0.1:0.1:3", y="0", z="-0.8")
    keys = [c.key for c in st.cases]
    assert len(set(keys)) == 3
    for c in st.cases:
        back = studies.Case.from_dict(json.loads(c.to_json()))
        assert back == c and back.key == c.key
    assert studies.workspace("paper", x="-0.1:0.1:3", y="0", z="-0.8").cases[1].key == keys[1]  # stable
    assert studies.workspace("paper-identified", x="-0.1:0.1:3", y="0", z="-0.8").cases[1].key != keys[1]


def test_the_code_hash_covers_every_module_that_makes_a_cases_numbers():
    # each named module is read (a missing one is an error, not an empty hash), and the list holds the case's own
    # computation and the models it runs
    files = [studies.cases.module_file(m) for m in studies.NUMERIC_MODULES]
    assert all(f.is_file() for f in files), [str(f) for f in files if not f.is_file()]
    assert {
        "deltarod.analysis.studies.cases",
        "deltarod.models.reference",
        "deltarod.models.paper_model",
        "deltarod.analysis.compare",
    } <= set(studies.NUMERIC_MODULES)
    assert len(studies.code_hash()) == 16 and studies.code_hash() == studies.cases._hash_modules()
