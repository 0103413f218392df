"""`deltarod identify` on inputs it cannot use, and on a result it cannot write as parameters:

* an error met inside a chunk of a streamed measurement (angles the robot cannot take, a motion beyond any motor,
  a result that is not finite, time stamps too close across a chunk boundary) names the file, its line (a Parquet
  file's row), the sample in the whole file and its time, whichever of the files it is in, as the file read whole
  does (the same message);
* a failed identification never replaces an output folder that holds a parameter file (the folder is left byte for
  byte as it was, and the one error line says so and why); into a new folder, or over an earlier failure's report,
  it writes the failure's report;
* a smoothing window shorter than the filter takes is said in one warning line.

The chunks are short (:data:`ROWS` samples, by the readers' ``rows``) so that a 3 s measurement is six of them, and
``validate --measured``'s size threshold is lowered so that the command streams a small CSV as it streams a long one.
"""

from __future__ import annotations

import functools
import json
import re
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import safety
from deltarod import preset
from deltarod.analysis import filters, logs
from deltarod.analysis import identification as I
from deltarod.analysis import measured_stream as MS
from deltarod.analysis.identification import chunked as IC
from deltarod.cli import main
from deltarod.core import files, stream, trajectories
from deltarod.core.errors import DeltarodError, UnreachableError
from deltarod.reporting import identification as identification_report
from motions import long_gate

ROWS = 500  # samples per chunk: the 3 s measurements below (3001 samples at 1 kHz) are six (the last sample joins the sixth)
BAD = 2345  # the bad sample: index 345 of the fifth chunk; file line 2347, t = 2.345 s


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    """Measurements (3 s, with and without the rod, noise-free) along the gate back and forth."""
    d = tmp_path_factory.mktemp("good")
    prm, tr = preset("paper"), long_gate(3.0)
    I.write_measurement(d / "with.csv", I.measure(prm, tr))
    I.write_measurement(d / "without.csv", I.measure(prm, tr, rod=False))
    return d


def _changed(src: Path, out: Path, parquet: bool = False, **cells: tuple[int, float]) -> Path:
    """``src`` with ``column=(sample, value)`` changed, as CSV (or Parquet)."""
    c = files.read_csv(src, I.MEASUREMENT_COLUMNS)
    for name, (i, value) in cells.items():
        c[name][i] = value
    data = np.column_stack([c[n] for n in I.MEASUREMENT_COLUMNS])
    if parquet:
        pytest.importorskip("pyarrow")
        with stream.writer(out, list(I.MEASUREMENT_COLUMNS)) as w:
            w.write(data)
    else:
        files.write_csv(out, I.MEASUREMENT_COLUMNS, data)
    return out


@pytest.fixture
def chunked(monkeypatch):
    """`deltarod identify` reads every measurement in chunks of ROWS samples (a small CSV too)."""
    monkeypatch.setattr(MS, "STREAM_BYTES", 0)
    monkeypatch.setattr(IC, "source", functools.partial(IC.source, rows=ROWS))


def _identify(*args) -> str:
    """`deltarod identify ARGS`: it fails with exit 2 and one error line, returned without its prefix."""
    r = CliRunner().invoke(main, ["identify", *map(str, args)])
    assert r.exit_code == 2, r.output
    err = r.stderr.strip()
    assert len(err.splitlines()) == 1 and err.startswith("deltarod: error: "), err
    return err.removeprefix("deltarod: error: ")


# ------------------------------------------------------------------------------------------- errors in a chunk
def test_unreachable_angles_in_a_later_chunk_name_the_file_line_sample_and_time(tmp_path, good, chunked):
    """theta1 = 3 rad (the legs do not meet) at sample 2345, in the fifth chunk: the error names the file, line
    2347 (a Parquet file: row 2346, its 1-based row), sample 2345 of the whole file (not 345 of its chunk) and
    t = 2.345 s; the message is the one of the file read whole."""
    bad = _changed(good / "with.csv", tmp_path / "bad.csv", theta1=(BAD, 3.0))
    pq = _changed(good / "with.csv", tmp_path / "bad.parquet", parquet=True, theta1=(BAD, 3.0))
    err = _identify("--measured", bad, "--measured-without-rod", good / "without.csv", "--out", tmp_path / "o")
    assert err.startswith(f"{bad} line {BAD + 2}, columns theta1..theta3: joint angles (3, ")
    assert f"at sample {BAD} (t = 2.345 s) are outside the reachable set: the three legs do not meet" in err
    assert "sample 345 " not in err
    err_pq = _identify("--measured", pq, "--measured-without-rod", good / "without.csv", "--out", tmp_path / "o")
    assert err_pq == err.replace(f"{bad} line {BAD + 2}", f"{pq} row {BAD + 1}")
    with pytest.raises(UnreachableError) as whole:  # the file read whole: the same error
        I.read_measurement(bad, preset("paper"))
    assert str(whole.value) == err and whole.value.index == BAD and whole.value.time == pytest.approx(2.345, abs=1e-12)
    with pytest.raises(UnreachableError) as part:  # the library's own chunks: the index in the whole file too
        list(IC.measurement_file(bad, preset("paper"), rows=ROWS).chunks())
    assert str(part.value) == err and part.value.index == BAD
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("which", ["--measured", "--measured-without-rod", "--verify"])
def test_the_error_names_the_file_it_is_in(tmp_path, good, chunked, which):
    """The same bad sample in either measurement (or the verification's): the message names that file, not the
    other, with the sample and time in it."""
    bad = _changed(
        good / ("without.csv" if which == "--measured-without-rod" else "with.csv"), tmp_path / "b.csv", theta2=(BAD, 3.0)
    )
    given = {"--measured": good / "with.csv", "--measured-without-rod": good / "without.csv", which: bad}
    if which == "--verify":
        given["--measured-without-rod"] = good / "without.csv"
    err = _identify(*[x for k, v in given.items() for x in (k, v)], "--out", tmp_path / "o")
    assert err.startswith(f"{bad} line {BAD + 2}, columns theta1..theta3: ") and f"sample {BAD} (t = 2.345 s)" in err
    assert "with.csv" not in err and "without.csv" not in err


# (what is wrong, cells changed, what the message says after its place)
COMPUTED = [
    ("a motion beyond any motor", {"dtheta1": (BAD, 1e4)}, rf"platform speed [0-9.]+ m/s at sample {BAD} \(t = 2\.345 s\)"),
    (
        "an acceleration beyond any motor",
        {"ddtheta2": (BAD, 1e9)},
        rf"acceleration [0-9.e+]+ m/s² at sample {BAD} \(t = 2\.345 s\)",
    ),
    ("a result that is not finite", {"dtheta3": (BAD, 1e300)}, rf"is not finite at sample {BAD}\b"),
]


@pytest.mark.parametrize("cells, says", [c[1:] for c in COMPUTED], ids=[c[0] for c in COMPUTED])
@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_an_error_computing_a_later_chunk_names_its_file_line_and_sample(tmp_path, good, chunked, cells, says, suffix):
    """Refused inside a chunk's computation (the platform's motion, the models' checks): led by the file and its
    line (row), naming the sample in the whole file; the same message as the file read whole (CSV)."""
    bad = _changed(good / "without.csv", tmp_path / f"bad{suffix}", suffix == ".parquet", **cells)
    err = _identify("--measured", good / "with.csv", "--measured-without-rod", bad, "--out", tmp_path / "o")
    place = f"{bad} line {BAD + 2}" if suffix == ".csv" else f"{bad} row {BAD + 1}"
    assert err.startswith(f"{place}: ") and re.search(says, err), err
    if suffix == ".csv":
        with np.errstate(all="ignore"), pytest.raises(DeltarodError) as whole:
            I.identify(I.read_measurement(good / "with.csv"), preset("paper"), without_rod=I.read_measurement(bad))
        assert str(whole.value) == err


def test_time_stamps_too_close_across_a_chunk_boundary_are_refused_by_line(tmp_path, good, chunked):
    """Sample 2000 (the first of the fifth chunk) 0.1 ns after sample 1999 (the last of the fourth): refused, naming
    its line, as the file read whole refuses it (the chunks are checked across their boundaries)."""
    t = files.read_csv(good / "with.csv", ["t"])["t"]
    bad = _changed(good / "with.csv", tmp_path / "close.csv", t=(4 * ROWS, t[4 * ROWS - 1] + 1e-10))
    err = _identify("--measured", bad, "--no-rod", "--out", tmp_path / "o")
    assert err.startswith(f"{bad} line {4 * ROWS + 2}, column t: ") and "is only 1e-10 s after the previous sample" in err
    with pytest.raises(DeltarodError) as whole:
        I.read_measurement(bad)
    assert str(whole.value) == err


def test_a_joint_log_in_chunks_names_the_whole_files_sample(tmp_path):
    """A joint log (no accelerations: filtered in chunks, its ends trimmed): a jump in theta1 that drives the
    platform beyond any motor names the file line of the sample it names, in the whole file, as the log read whole."""
    prm = preset("paper")
    logs.write_log(tmp_path / "log.csv", logs.synthetic(prm, long_gate(3.0), torque_noise=0.01, seed=1))
    text = (tmp_path / "log.csv").read_text().splitlines()
    for i in range(BAD, BAD + 3):
        c = text[i + 1].split(",")
        c[1] = repr(float(c[1]) + 0.5)
        text[i + 1] = ",".join(c)
    bad = tmp_path / "jump.csv"
    bad.write_text("\n".join(text) + "\n")
    with pytest.raises(DeltarodError) as part:
        IC.identify(IC.source(bad, prm, 0.007, 5, False, None, rows=ROWS), prm)
    with pytest.raises(DeltarodError) as whole:
        I.identify(I.read_measurement(bad, prm, 0.007, 5), prm)
    msg = str(part.value)
    m = re.match(rf"{re.escape(str(bad))} line (\d+): .*platform speed .* at sample (\d+) \(t = ([0-9.]+) s\)", msg)
    assert m is not None, msg
    line, sample, t = int(m.group(1)), int(m.group(2)), float(m.group(3))
    assert line == sample + 2 and abs(sample - BAD) <= 5 and t == pytest.approx(sample / 1000, abs=1e-9)
    assert str(whole.value) == msg


# ------------------------------------------------------------------------------------------- the output folder
@pytest.fixture(scope="module")
def noisy_log(tmp_path_factory) -> Path:
    """A 0.6 s joint log without the rod, 1e-4 rad of angle noise: identified with the default 25-sample window,
    but not with a 7-sample one (its accelerations too noisy: a negative I_m)."""
    path = tmp_path_factory.mktemp("noisy") / "log.csv"
    logs.write_log(
        path, logs.synthetic(I.virtual_robot(preset("paper"), rod=False), trajectories.standard("gate"), angle_noise=1e-4)
    )
    return path


def test_a_failed_identification_leaves_an_earlier_good_result_byte_for_byte(tmp_path, noisy_log):
    """A good run, then a failing one into the same folder: every file (the parameter file, the report, the
    manifest) is as it was, and the one error line names the reason and the folder kept."""
    out = tmp_path / "z"
    r = CliRunner().invoke(main, ["identify", "--measured", str(noisy_log), "--no-rod", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert (out / "identified.yaml").is_file()
    before = safety.snapshot(tmp_path)
    err = _identify("--measured", noisy_log, "--no-rod", "--window", "1e-6", "--out", out)
    safety.assert_unchanged(before, tmp_path)
    assert err.startswith("no parameter file written: the identified ") and "not a valid parameter set" in err
    assert f"{out} is left as it was, with the parameter file of an earlier identification ({out}/identified.yaml)" in err
    assert safety.temporaries(tmp_path) == []
    with pytest.warns(UserWarning, match=r"a 1e-06 s smoothing window is 0\.001 samples .* it smooths over 7 samples"):
        m = I.read_measurement(noisy_log, preset("paper"), 1e-6)
    ident = I.identify(m, preset("paper"), rod=False)
    with pytest.raises(identification_report.KeptEarlier) as kept:  # the library's writer: the same rule
        identification_report.write_report(ident, out)
    assert kept.value.reason in err and kept.value.folder == str(out)
    safety.assert_unchanged(before, tmp_path)


def test_the_error_offers_clamp_only_where_it_would_write_the_parameters(tmp_path, noisy_log):
    """A bar mass that is not positive is never clamped: with it (and a negative I_m, the error's first), no --clamp
    hint. A significantly negative I_m alone (a 60 Hz log of the line, the filter widened to 7 samples): the hint,
    and --clamp then writes the file."""
    err = _identify("--measured", noisy_log, "--no-rod", "--window", "1e-6", "--out", tmp_path / "a")
    rows = json.loads((tmp_path / "a" / "identification.json").read_text())["estimates"]
    assert next(r["estimate"] for r in rows if r["name"] == "m_b") < 0
    assert "so I_m = -" in err and "--clamp" not in err
    log = tmp_path / "line60.csv"
    logs.write_log(log, logs.synthetic(I.virtual_robot(preset("paper"), rod=False), trajectories.standard("line"), 60.0))
    err = _identify("--measured", log, "--no-rod", "--out", tmp_path / "b")
    assert "so I_m = -" in err and err.endswith("; --clamp writes it with 0 instead")
    r = CliRunner().invoke(main, ["identify", "--measured", str(log), "--no-rod", "--clamp", "--out", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "b" / "identified.yaml").is_file()


def test_a_failed_identification_writes_its_report_into_a_new_folder_or_over_a_failure(tmp_path, noisy_log):
    """Into a new folder: the failure's report (no parameter file; its numbers say why). Over that report: the new
    failure's report replaces it (the earlier failure had no parameter file to keep)."""
    out = tmp_path / "f"
    err = _identify("--measured", noisy_log, "--no-rod", "--window", "1e-6", "--out", out)
    assert err.startswith("no parameter file written (the report is): the identified ")
    assert not (out / "identified.yaml").exists() and (out / "report.md").is_file()
    data = json.loads((out / "identification.json").read_text())
    assert data["params_file"]["written"] is False and data["params_file"]["error"] in err
    _identify("--measured", noisy_log, "--no-rod", "--window", "0.011", "--out", out)  # 11 samples: fails too
    again = json.loads((out / "identification.json").read_text())
    assert again["params_file"]["written"] is False and not (out / "identified.yaml").exists()
    assert again["estimates"] != data["estimates"]  # the new failure's report, not the earlier one


def test_a_good_run_still_replaces_an_earlier_good_result(tmp_path, noisy_log):
    """The rule keeps a good result from a failure only: a good run over a good one replaces it."""
    out = tmp_path / "g"
    for order in ("5", "4"):
        r = CliRunner().invoke(main, ["identify", "--measured", str(noisy_log), "--no-rod", "--order", order, "--out", str(out)])
        assert r.exit_code == 0, r.output
        if order == "5":
            first = (out / "identification.json").read_bytes()
    assert (out / "identification.json").read_bytes() != first and (out / "identified.yaml").is_file()


# ------------------------------------------------------------------------------------------- the window
def test_a_window_shorter_than_the_filter_takes_is_said_in_one_warning(tmp_path):
    """At 60 Hz the default 0.025 s window is 1.5 samples: the filter of order 5 takes 7 (0.117 s), and the
    command says so in one warning line; at 1 kHz (25 samples) nothing is said."""
    assert filters.widened(1e-3, 0.025, 5) is None
    assert "it smooths over 7 samples (0.007 s)" in (filters.widened(1e-3, 1e-6, 5) or "")
    prm = I.virtual_robot(preset("paper"), rod=False)
    for rate, warned in ((60.0, True), (1000.0, False)):
        log = tmp_path / f"log{rate:g}.csv"
        logs.write_log(log, logs.synthetic(prm, trajectories.standard("gate"), rate_hz=rate))
        argv = ["identify", "--measured", str(log), "--no-rod", "--model", "reference", "--out", str(tmp_path / f"o{rate:g}")]
        r = CliRunner().invoke(main, argv)
        assert r.exit_code == 0, r.output
        warnings = [ln for ln in r.stderr.splitlines() if ln.startswith("deltarod: warning: ")]
        if warned:
            assert warnings == [
                f"deltarod: warning: {log}: a 0.025 s smoothing window is 1.5 samples at 60 Hz, fewer than the 7 a "
                "filter of order 5 takes: it smooths over 7 samples (0.117 s)"
            ]
        else:
            assert warnings == []
