"""Long inputs in chunks: tables read and written a chunk of rows at a time (deltarod.core.stream) give what the
whole-file reader gives, and the commands that stream (torques, joints, rod: deltarod.analysis.streaming; validate
--measured: deltarod.analysis.measured_stream) give the whole file's results bit for bit (or its numbers to 1e-12),
name a bad sample by its place in the whole file, write all their outputs or none, and keep their memory bounded by
the chunk (a subprocess's peak resident size)."""

from __future__ import annotations

import contextlib
import io
import json
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from deltarod import preset
from deltarod.analysis import identification as I
from deltarod.analysis import logs, streaming
from deltarod.analysis import measured as M
from deltarod.analysis import measured_stream as MS
from deltarod.analysis.identification import chunked as IC
from deltarod.cli import main
from deltarod.core import files, stream, trajectories
from deltarod.core.errors import DeltarodError, InputFileError, UnreachableError
from deltarod.models import reference
from deltarod.reporting import measured_report
from motions import SINGULAR_A, SINGULAR_POSE, SINGULAR_V, long_gate

ROOT = Path(__file__).resolve().parents[1]
ROWS = 1000  # rows per chunk in these tests: a 6 s trajectory at 1 kHz is seven chunks
LOG_COLUMNS = ("t", "theta1", "theta2", "theta3", "tau1", "tau2", "tau3")


@pytest.fixture(scope="module")
def traj_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("traj") / "long.csv"
    files.write_trajectory(path, long_gate(6.0))
    return path


# ------------------------------------------------------------------------------------------ tables in chunks
def test_chunks_read_what_the_whole_file_reader_reads(tmp_path):
    """Blank lines, comments, CRLF line ends and a byte-order mark: the chunks join to read_csv's columns, and each
    row carries its file line."""
    rows = [f"{k * 0.001!r},{float(np.sin(k))!r},{k}" for k in range(2500)]
    rows[7] = ""  # a blank line
    rows[1500] = "   "
    rows[1999] += " # a comment"
    text = "\ufefft,x,k\r\n" + "\r\n".join(rows) + "\r\n"
    path = tmp_path / "t.csv"
    path.write_bytes(text.encode())
    whole = files.read_csv(path, ["t", "x", "k"])
    chunks = list(stream.open_table(path, ["t", "x", "k"]).chunks(300))
    assert len(chunks) > 8
    for name in ("t", "x", "k"):
        assert np.array_equal(np.concatenate([c.columns[name] for c in chunks]), whole[name])
    lines = np.concatenate([c.lines for c in chunks])
    k = np.concatenate([c.columns["k"] for c in chunks]).astype(int)
    assert np.array_equal(lines, k + 2)  # the header is line 1, row k is line k + 2 (blank lines counted)
    assert [c.start for c in chunks] == list(np.cumsum([0] + [len(c) for c in chunks[:-1]]))


@pytest.mark.parametrize("read_bytes", [50, 997, stream.READ_BYTES])
def test_reads_cut_anywhere_in_a_line_give_the_same_rows_lines_and_errors(tmp_path, monkeypatch, read_bytes):
    """The CSV reader reads blocks of bytes (at most stream.READ_BYTES) and cuts them after their last whole line:
    blocks shorter than a line, or ending inside one (in a multi-byte character of a comment), give the rows and
    file lines the whole-file reader gives, and a bad byte or value later on names the same line. (A comment, alone
    on its line or after a row, with commas in it, is not a row: it neither shifts the lines nor is named as bad.)"""
    monkeypatch.setattr(stream, "READ_BYTES", read_bytes)
    rows = [f"{k * 0.001!r},{float(np.cos(k))!r},{k}" for k in range(3000)]
    rows[11], rows[1111], rows[2222] = "", "# a comment, a line that is not a row", rows[2222] + " # é, ü"
    path = tmp_path / "t.csv"
    path.write_text("t,x,k\n" + "\n".join(rows) + "\n", encoding="utf-8")
    whole = files.read_csv(path, ["t", "x", "k"])
    assert len(whole["k"]) == 2998  # the blank line and the comment line are not rows
    for n in (7, 1000, 5000):
        chunks = list(stream.open_table(path, ["t", "x", "k"]).chunks(n))
        assert np.array_equal(np.concatenate([c.columns["x"] for c in chunks]), whole["x"])
        k = np.concatenate([c.columns["k"] for c in chunks]).astype(int)
        assert np.array_equal(np.concatenate([c.lines for c in chunks]), k + 2)
    data = path.read_bytes()
    at = data.index(f"\n{2500 * 0.001!r},".encode()) + 1  # the start of row 2500: file line 2502
    for bad, message in (
        (data[:at] + b"\xff" + data[at:], "line 2502: not UTF-8"),
        (data[:at] + b"nan" + data[at:], "line 2502"),
    ):
        path.write_bytes(bad)
        with pytest.raises(InputFileError, match=message) as chunked:
            list(stream.open_table(path, ["t", "x", "k"]).chunks(300))
        with pytest.raises(InputFileError) as held:
            files.read_csv(path, ["t", "x", "k"])
        assert str(chunked.value) == str(held.value)


@pytest.mark.parametrize(
    "line, fix, message",
    [
        (1733, "0.5,oops,3", r"line 1733, column x: 'oops' is not a number"),
        (1733, "0.5,2", r"line 1733: 2 values, expected 3"),
        (1733, "0.5,inf,1", r"line 1733, column x: 'inf' is not a finite number"),
        (1202, "1.0,1,1", r"line 1202, column t: time 1\.0 s is not after the previous 1\.199 s"),  # a chunk's first row
    ],
)
def test_a_bad_row_in_a_later_chunk_names_its_line(tmp_path, line, fix, message):
    rows = [f"{k * 0.001!r},{k},{k}" for k in range(2000)]
    rows[line - 2] = fix
    path = tmp_path / "t.csv"
    path.write_text("t,x,k\n" + "\n".join(rows) + "\n")
    with pytest.raises(InputFileError, match=message) as whole:
        files.read_csv(path, ["t", "x", "k"])
    with pytest.raises(InputFileError, match=message) as chunked:
        list(stream.open_table(path, ["t", "x", "k"]).chunks(300))
    assert str(chunked.value) == str(whole.value) and chunked.value.line == line


def test_a_byte_that_is_not_utf8_late_in_a_file_names_its_line(tmp_path):
    body = "".join(f"{k},{k}\n" for k in range(500)).encode()
    at = body.index(b"\n400,") + 1
    path = tmp_path / "t.csv"
    path.write_bytes(b"t,x\n" + body[:at] + b"\xff" + body[at:])
    with pytest.raises(InputFileError, match=r"line 402: not UTF-8 text \(byte 0xff at offset \d+\)") as chunked:
        list(stream.open_table(path, ["t", "x"]).chunks(64))
    with pytest.raises(InputFileError) as whole:
        files.read_csv(path, ["t", "x"])
    assert str(chunked.value) == str(whole.value)


def test_parquet_in_and_out(tmp_path):
    pytest.importorskip("pyarrow")
    data = np.column_stack([np.arange(3000) * 1e-3, np.random.default_rng(1).normal(size=(3000, 2))])
    path = tmp_path / "t.parquet"
    with stream.writer(path, ["t", "a", "b"]) as w:
        for k in range(0, 3000, 700):
            w.write(data[k : k + 700])
    r = stream.open_table(path, ["t", "b"])
    assert r.rows == 3000
    got = r.read_all()
    assert np.array_equal(got["t"], data[:, 0]) and np.array_equal(got["b"], data[:, 2])
    with pytest.raises(InputFileError, match=r"t.parquet line 1: missing column\(s\) x"):
        stream.open_table(path, ["t", "x"])


def test_csv_written_in_chunks_is_the_whole_file_bytes(tmp_path):
    data = np.random.default_rng(2).normal(size=(2345, 4)) * 10.0 ** np.arange(-3, 1)
    with stream.writer(tmp_path / "a.csv", ["t", "a", "b", "c"]) as w:
        for k in range(0, len(data), 500):
            w.write(data[k : k + 500])
    files.write_csv(tmp_path / "b.csv", ["t", "a", "b", "c"], data)
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    buf = io.StringIO()
    np.savetxt(buf, data, fmt="%.17g", delimiter=",")
    assert (tmp_path / "a.csv").read_text() == "t,a,b,c\n" + buf.getvalue()  # numpy's own 17-digit text


# ------------------------------------------------------------------------------------------ the commands
@pytest.mark.parametrize(
    "what",
    ["torques reference", "terms reference", "torques paper", "terms paper rod-inertia", "torques traditional", "joints", "rod"],
)
def test_chunked_results_are_the_whole_file_results(tmp_path, traj_file, what):
    """Seven chunks of 1000 samples give, byte for byte, the file the whole trajectory gives in one chunk."""
    prm = preset("paper")
    kind, *rest = what.split()
    outs = {}
    for label, rows in (("chunked", ROWS), ("whole", 10**6)):
        src = streaming.trajectory_file(traj_file, prm, rows=rows)
        out, extra = tmp_path / f"{label}.csv", tmp_path / f"{label}-terms.csv"
        if kind in ("torques", "terms"):
            fix = rest[1] if len(rest) > 1 else None
            n = streaming.write_torques(rest[0], prm, src, out, extra if kind == "terms" else None, fix)
        elif kind == "joints":
            n = streaming.write_joints(prm, src, out)
        else:
            n = streaming.write_rod(prm, src, out)
        assert n == 6001
        outs[label] = (out.read_bytes(), extra.read_bytes() if extra.exists() else b"")
    assert outs["chunked"] == outs["whole"]
    assert np.array_equal(np.loadtxt(tmp_path / "whole.csv", delimiter=",", skiprows=1, usecols=0), long_gate(6.0).t)


def test_the_cli_streams_a_file_and_reads_parquet(tmp_path, traj_file):
    """`deltarod torques` on a trajectory file: the same torques as the reference on the trajectory in memory (to
    the 17 digits written); from a Parquet copy of the file, to a Parquet output, the same numbers."""
    r = CliRunner().invoke(main, ["torques", "--trajectory", str(traj_file), "--out", str(tmp_path / "tau.csv")])
    assert r.exit_code == 0, r.output
    tau = np.column_stack([v for k, v in files.read_csv(tmp_path / "tau.csv", files.TORQUE_COLUMNS).items() if k != "t"])
    tr = files.read_trajectory(traj_file)
    assert np.array_equal(tau, reference.build(preset("paper")).torques(tr))
    pytest.importorskip("pyarrow")
    with stream.writer(tmp_path / "traj.parquet", files.TRAJECTORY_COLUMNS) as w:
        w.write(np.column_stack([tr.t, tr.p, tr.v, tr.a]))
    args = ["torques", "--trajectory", str(tmp_path / "traj.parquet"), "--out", str(tmp_path / "tau.parquet")]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    got = stream.open_table(tmp_path / "tau.parquet", files.TORQUE_COLUMNS).read_all()
    assert np.array_equal(np.column_stack([got[f"tau{i}"] for i in (1, 2, 3)]), tau)


#: A Unix-epoch time stamp, s (resolved by a double to 2.4e-7 s: the steps of a 1 kHz file read 0.99993 or 1.00017 ms).
EPOCH = 1.7e9


def _shifted(path: Path, out: Path, columns, offset: float = EPOCH) -> Path:
    """The CSV at ``path`` with ``offset`` s added to its time column (17 digits, as deltarod writes)."""
    c = files.read_csv(path, columns)
    c["t"] = c["t"] + offset
    files.write_csv(out, list(columns), np.column_stack([c[n] for n in columns]))
    return out


def test_torques_of_a_trajectory_stamped_in_unix_time_are_those_from_0(tmp_path, traj_file):
    """The torques along the 6 s file stamped from 1.7e9 s, in chunks of 1000 rows: the trajectory gives its own v and
    a, so time enters only through the checks (strictly increasing, steps of at least 1 ns, across chunk boundaries
    too), which pass; every model's torques are the file's from 0 bit for bit, at the file's own time stamps; and
    `deltarod torques --trajectory` takes the file."""
    prm, epoch = preset("paper"), _shifted(traj_file, tmp_path / "epoch.csv", files.TRAJECTORY_COLUMNS)
    for model in ("reference", "paper", "traditional"):
        got = {}
        for name, src in (("from0", traj_file), ("epoch", epoch)):
            out = tmp_path / f"{name}-{model}.csv"
            streaming.write_torques(model, prm, streaming.trajectory_file(src, prm, rows=ROWS), out)
            got[name] = files.read_csv(out, files.TORQUE_COLUMNS)
        assert np.array_equal(got["epoch"]["t"], files.read_csv(epoch, ["t"])["t"])
        for i in (1, 2, 3):
            assert np.array_equal(got["epoch"][f"tau{i}"], got["from0"][f"tau{i}"]), (model, i)
    r = CliRunner().invoke(main, ["torques", "--trajectory", str(epoch), "--out", str(tmp_path / "cli.csv")])
    assert r.exit_code == 0, r.output
    cli, lib = (files.read_csv(tmp_path / f, files.TORQUE_COLUMNS) for f in ("cli.csv", "epoch-reference.csv"))
    assert all(np.array_equal(cli[k], lib[k]) for k in files.TORQUE_COLUMNS)


def _with_unreachable(path: Path, tmp: Path, k: int) -> Path:
    c = files.read_csv(path, files.TRAJECTORY_COLUMNS)
    c["x"][k] = 0.9  # far out of every leg's reach
    bad = tmp / "bad.csv"
    files.write_csv(bad, files.TRAJECTORY_COLUMNS, np.column_stack([c[n] for n in files.TRAJECTORY_COLUMNS]))
    return bad


def test_a_sample_out_of_reach_in_a_later_chunk_names_the_file_line_and_leaves_no_output(tmp_path, traj_file):
    """An unreachable sample in the fifth chunk: the error names its line and sample in the whole file (as the
    whole-file reader does), after the first chunks were written to the temporaries; the earlier output stays."""
    bad = _with_unreachable(traj_file, tmp_path, 4321)
    out, terms = tmp_path / "tau.csv", tmp_path / "terms.csv"
    files.write_torques(out, np.zeros(1), np.zeros((1, 3)))
    before = out.read_bytes()
    src = streaming.trajectory_file(bad, preset("paper"), rows=ROWS)
    with pytest.raises(UnreachableError) as info:
        streaming.write_torques("reference", preset("paper"), src, out, terms)
    assert str(info.value).startswith(f"{bad} line 4323: ") and "sample 4321 (t = 4.321 s)" in str(info.value)
    assert info.value.index == 4321
    assert out.read_bytes() == before and not terms.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [".deltarod-output.json", "bad.csv", "tau.csv"]  # no temporaries


def test_a_parquet_file_names_a_bad_sample_by_its_row_as_its_reader_does(tmp_path, traj_file, joint_logs):
    """A Parquet file has no header line: a sample out of reach in a later chunk is named by its 1-based row, the
    row its reader names for a value that is not a number (stream.place), for a trajectory streamed to torques
    and for a joint log validated in chunks."""
    pytest.importorskip("pyarrow")
    c = files.read_csv(traj_file, files.TRAJECTORY_COLUMNS)
    data = np.column_stack([c[n] for n in files.TRAJECTORY_COLUMNS])
    bad, nan = data.copy(), data.copy()
    bad[4321, 1], nan[4321, 1] = 0.9, np.nan  # x far out of every leg's reach; x not a number
    for name, d in (("bad.parquet", bad), ("nan.parquet", nan)):
        with stream.writer(tmp_path / name, files.TRAJECTORY_COLUMNS) as w:
            w.write(d)
    with pytest.raises(InputFileError, match=r"nan\.parquet row 4322, column x: nan is not a finite number"):
        list(streaming.trajectory_file(tmp_path / "nan.parquet", rows=ROWS).pieces())
    src = streaming.trajectory_file(tmp_path / "bad.parquet", preset("paper"), rows=ROWS)
    with pytest.raises(UnreachableError) as info:
        streaming.write_torques("reference", preset("paper"), src, tmp_path / "tau.csv")
    assert str(info.value).startswith(f"{tmp_path / 'bad.parquet'} row 4322: ") and info.value.index == 4321
    log = files.read_csv(joint_logs[0], ["t", "theta1", "theta2", "theta3", "tau1", "tau2", "tau3"])
    log["theta1"][1000] = 3.0  # the legs do not meet
    with stream.writer(tmp_path / "log.parquet", list(log)) as w:
        w.write(np.column_stack(list(log.values())))
    with pytest.raises(UnreachableError) as info:
        measured_report.write_streamed(
            lambda sink: MS.run(preset("paper"), "paper", tmp_path / "log.parquet", sink, rows=60), tmp_path / "out"
        )
    assert str(info.value).startswith(f"{tmp_path / 'log.parquet'} row 1001, columns theta1..theta3: ")
    assert "at sample 1000 (t = " in str(info.value) and info.value.index == 1000


def test_a_model_error_in_a_later_chunk_names_the_whole_file_sample(tmp_path, traj_file, monkeypatch):
    """A refusal inside a chunk's computation (here: a speed beyond any motor) names the sample in the whole file."""
    c = files.read_csv(traj_file, files.TRAJECTORY_COLUMNS)
    c["vx"][3456] = 150.0
    fast = tmp_path / "fast.csv"
    files.write_csv(fast, files.TRAJECTORY_COLUMNS, np.column_stack([c[n] for n in files.TRAJECTORY_COLUMNS]))
    for model in ("reference", "paper"):
        with pytest.raises(
            DeltarodError, match=rf"^{re.escape(str(fast))} line 3458: .*platform speed 150 m/s at sample 3456 \(t = 3\.456 s\)"
        ):
            streaming.write_torques(model, preset("paper"), streaming.trajectory_file(fast, rows=ROWS), tmp_path / "t.csv")


def test_a_refusal_in_a_later_chunk_names_the_file_line_after_comment_lines(tmp_path, traj_file):
    """Comment and blank lines move the file's lines away from the samples: the line named is the file's own (here
    a pose too near a singular leg for its motion, refused by the joint motion of every model)."""
    c = files.read_csv(traj_file, files.TRAJECTORY_COLUMNS)
    n = 2 * ROWS + 17
    c["x"][n], c["y"][n], c["z"][n] = SINGULAR_POSE
    c["vx"][n], c["vy"][n], c["vz"][n] = SINGULAR_V
    c["ax"][n], c["ay"][n], c["az"][n] = SINGULAR_A
    rows = [",".join(repr(float(c[k][i])) for k in files.TRAJECTORY_COLUMNS) for i in range(len(c["t"]))]
    text = ",".join(files.TRAJECTORY_COLUMNS) + "\n# a comment\n\n" + "\n".join(rows) + "\n"
    path = tmp_path / "near.csv"
    path.write_text(text)
    for model in ("reference", "paper"):
        with pytest.raises(UnreachableError, match=rf"^{re.escape(str(path))} line {n + 4}: leg 3 would turn its motor") as info:
            streaming.write_torques(model, preset("paper"), streaming.trajectory_file(path, rows=ROWS), tmp_path / "t.csv")
        assert info.value.index == n and info.value.leg == 3
        assert not (tmp_path / "t.csv").exists()


def test_time_steps_across_chunk_boundaries_are_checked(tmp_path, traj_file):
    """Two samples 0.1 ns apart on either side of a chunk boundary: refused as in one chunk (the one-sample overlap)."""
    c = files.read_csv(traj_file, files.TRAJECTORY_COLUMNS)
    c["t"][ROWS] = c["t"][ROWS - 1] + 1e-10
    path = tmp_path / "close.csv"
    files.write_csv(path, files.TRAJECTORY_COLUMNS, np.column_stack([c[n] for n in files.TRAJECTORY_COLUMNS]))
    with pytest.raises(DeltarodError, match=rf"at sample {ROWS}, time .* is only 1e-10 s after the previous sample"):
        streaming.write_torques("reference", preset("paper"), streaming.trajectory_file(path, rows=ROWS), tmp_path / "t.csv")


# ------------------------------------------------------------------------------------------ memory
_PEAK = textwrap.dedent(
    """
    import json, resource, sys
    from deltarod import preset
    from deltarod.analysis import streaming
    path, rows, terms = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "terms"
    src = streaming.trajectory_file(path, preset("paper"), rows=rows)
    streaming.write_torques("reference", preset("paper"), src, path + ".tau.csv", path + ".terms.csv" if terms else None)
    print(json.dumps(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss))
    """
)
#: The chunk of the memory test and the bound: 10 chunks may take at most this much more memory than one (kB of
#: peak resident size). Measured: 3 MB more (torques), 7 MB more (with the terms); the same file read in one chunk
#: takes 50 MB more (torques) and 230 MB more (with the terms).
MEM_ROWS, MEM_SLACK_KB = 8_192, 30_000


@pytest.mark.parametrize("terms", ["torques", "terms"])
def test_peak_memory_is_bounded_by_the_chunk(tmp_path, terms):
    """The peak resident size of a process computing the torques (and terms) of a log 10 chunks long is within
    MEM_SLACK_KB of that of a log one chunk long."""
    base = long_gate(16.8)  # 16 801 samples
    peaks = {}
    for reps in (1, 10):
        path = tmp_path / f"log{reps}.csv"
        with stream.writer(path, files.TRAJECTORY_COLUMNS) as w:
            for r in range(reps):
                n = MEM_ROWS if reps > 1 else MEM_ROWS - 1
                w.write(np.column_stack([base.t[:n] + r * n * 1e-3, base.p[:n], base.v[:n], base.a[:n]]))
        out = subprocess.run(
            [sys.executable, "-c", _PEAK, str(path), str(MEM_ROWS), terms],
            capture_output=True,
            text=True,
            check=True,
            env={"PYTHONPATH": str(ROOT / "src"), "PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1"},
        )
        peaks[reps] = json.loads(out.stdout.strip().splitlines()[-1])
    assert peaks[10] - peaks[1] < MEM_SLACK_KB, peaks


# ------------------------------------------------------------------------------------------ validate --measured
@pytest.fixture(scope="module")
def joint_logs(tmp_path_factory) -> tuple[Path, Path]:
    """Two noisy 1.2 s logs of the gate back and forth (with and without the rod), 1 kHz."""
    d = tmp_path_factory.mktemp("logs")
    tr = long_gate(1.2)
    for name, prm, seed in (("with.csv", preset("paper"), 1), ("without.csv", M.no_rod(preset("paper")), 2)):
        logs.write_log(d / name, logs.synthetic(prm, tr, torque_noise=0.02, angle_noise=1e-5, counts_per_rev=2**20, seed=seed))
    return d / "with.csv", d / "without.csv"


def _differences(a, b, path=""):
    """Where two metrics documents differ (numbers beyond 1e-12 relative), as a list of paths."""
    if isinstance(a, dict):
        return [p for k in set(a) | set(b) if k != "date" for p in _differences(a.get(k), b.get(k), f"{path}/{k}")]
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [p for i, (x, y) in enumerate(zip(a, b)) for p in _differences(x, y, f"{path}[{i}]")]
    if isinstance(a, float) and isinstance(b, float):
        same = a == b or abs(a - b) <= 1e-12 * max(abs(a), abs(b)) or (np.isnan(a) and np.isnan(b))
        return [] if same else [f"{path}: {a!r} != {b!r}"]
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


def _csv(path: Path) -> np.ndarray:
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def test_a_log_validated_in_chunks_gives_the_whole_log_report(tmp_path, joint_logs):
    """A 1.2 s log (and its log without the rod) in chunks of 60 samples, each filtered with 12 samples of its
    neighbours on either side: every per-sample file is the whole log's run bit for bit (the filter's output at
    every chunk edge, the recovered motion, every model's torques and terms), and every metric equal to 1e-12
    (sums of squares, co-moments and Welch's segments accumulated chunk by chunk)."""
    prm = preset("paper")
    with_rod, without = joint_logs
    r = M.run(prm, "paper", logs.read_log(with_rod), without_rod_log=logs.read_log(without), command="c", mujoco=False)
    out = tmp_path / "chunks"
    out.mkdir()
    with contextlib.ExitStack() as stack:
        sink = lambda name, header: stack.enter_context(stream.writer(out / name, header))  # noqa: E731
        c = MS.run(prm, "paper", with_rod, sink, without_rod_path=without, command="c", mujoco=False, rows=60)
    a, b = r.metrics, json.loads(json.dumps(c.metrics))
    assert a["best_model"] == b["best_model"] == "reference"  # all four ties with it to round-off: the exact one
    assert _differences(json.loads(json.dumps(a)), b) == []
    m, t = r.measured, r.t
    expected = {
        "torques_measured.csv": np.column_stack([t, m.tau]),
        "motion_recovered.csv": np.column_stack([t, m.rec.traj.p, m.rec.traj.v, m.rec.traj.a]),
        "joints_recovered.csv": np.column_stack([t, m.rec.theta, m.rec.dtheta, m.rec.ddtheta]),
        "terms_reference.csv": r.ref_terms.table(),
        "terms_paper.csv": r.paper_terms.table(),
        **{f"torques_{p.slug}.csv": np.column_stack([t, p.tau]) for p in r.predictions.values()},
    }
    w = r.without_rod
    assert w is not None
    expected["torques_measured_without_rod.csv"] = np.column_stack([w.measured.rec.traj.t, w.measured.tau])
    for p in w.predictions.values():
        expected[f"torques_{p.slug}_without_rod.csv"] = np.column_stack([w.measured.rec.traj.t, p.tau])
    assert len(expected) > 12
    for name, x in expected.items():
        assert np.array_equal(_csv(out / name), x), name  # 17 significant digits: the numbers themselves
    for lab, (f, P) in r.spectra.items():
        f2, P2 = c.spectra[lab]
        assert np.array_equal(f, f2) and np.abs(P - P2).max() <= 1e-12 * np.abs(P).max(), lab


def test_a_log_stamped_in_unix_time_is_still_validated_in_chunks(tmp_path, joint_logs):
    """The 1.2 s log stamped from 1.7e9 s (its steps read 0.99993 or 1.00017 ms): uniform to within its stamps'
    resolution, so it is validated in chunks of 60 samples (not refused as needing resampling, which is read whole),
    with every metric of the whole log's run to 1e-12, the sampling uniform and not resampled. Identification from it
    in chunks of 80 is the whole log's too."""
    prm, log = preset("paper"), _shifted(joint_logs[0], tmp_path / "epoch.csv", LOG_COLUMNS)
    scan = MS.scan(MS.LogFile(log))
    assert scan.uniform and scan.sampling.smallest < 0.99994e-3 < 1.00016e-3 < scan.sampling.largest
    whole = M.run(prm, "paper", logs.read_log(log), command="c", mujoco=False)
    with contextlib.ExitStack() as stack:
        sink = lambda name, header: stack.enter_context(stream.writer(tmp_path / name, header))  # noqa: E731
        c = MS.run(prm, "paper", log, sink, command="c", mujoco=False, rows=60)
    assert _differences(json.loads(json.dumps(whole.metrics)), json.loads(json.dumps(c.metrics))) == []
    assert c.metrics["sampling"]["uniform"] and not c.metrics["sampling"]["resampled"]
    a = I.identify(I.read_measurement(log, prm), prm)
    _same_identification(a, IC.identify(IC.source(log, prm, 0.025, 5, False, None, rows=80), prm))


def test_validate_measured_streams_a_parquet_log(tmp_path, joint_logs):
    """A Parquet log is always read in chunks (`validate --measured` dispatches on MS.streamed): its report has the
    numbers of the CSV log read whole. (MuJoCo is left out: with it, the report's figures draw the reference and
    MuJoCo as one line without a note, which the figure checks refuse, whole log or chunks alike.)"""
    pytest.importorskip("pyarrow")
    c = files.read_csv(joint_logs[0], ["t", "theta1", "theta2", "theta3", "tau1", "tau2", "tau3"])
    log = tmp_path / "log.parquet"
    with stream.writer(log, list(c)) as w:
        w.write(np.column_stack(list(c.values())))
    assert MS.streamed(log) and not MS.streamed(joint_logs[0])
    run = lambda sink: MS.run(preset("paper"), "paper", log, sink, mujoco=False)  # noqa: E731
    got = measured_report.write_streamed(run, tmp_path / "rep").metrics
    whole = M.run(preset("paper"), "paper", logs.read_log(joint_logs[0]), mujoco=False).metrics
    assert abs(got["models"]["paper"]["rms_error"][0] - whole["models"]["paper"]["rms_error"][0]) < 1e-12
    assert got["run"]["samples"] == whole["run"]["samples"] and (tmp_path / "rep" / "report.html").exists()


def test_a_bad_sample_of_a_log_in_chunks_names_its_line(tmp_path, joint_logs):
    """Angles the robot cannot take in a later chunk: the error names the file's line, as for the log read whole."""
    text = joint_logs[0].read_text().splitlines()
    cells = text[1000].split(",")
    cells[1] = "3.0"  # theta1 far out: the legs do not meet
    text[1000] = ",".join(cells)
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(text) + "\n")
    with pytest.raises(UnreachableError) as whole:
        M.run(preset("paper"), "paper", logs.read_log(bad))
    with pytest.raises(UnreachableError) as chunked:
        measured_report.write_streamed(lambda sink: MS.run(preset("paper"), "paper", bad, sink, rows=60), tmp_path / "out")
    assert str(chunked.value) == str(whole.value) and f"{bad} line 1001," in str(chunked.value)
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------------------ identify
@pytest.fixture(scope="module")
def measurements(tmp_path_factory) -> Path:
    """Virtual measurements along gate with and without the rod (noisy), and a joint log of it."""
    d = tmp_path_factory.mktemp("measurements")
    prm, tr = preset("paper"), trajectories.standard("gate")
    I.write_measurement(d / "with.csv", I.measure(prm, tr, noise=0.01, seed=1))
    I.write_measurement(d / "without.csv", I.measure(prm, tr, rod=False, noise=0.01, seed=2))
    logs.write_log(d / "log.csv", logs.synthetic(prm, tr, torque_noise=0.01, angle_noise=1e-5, seed=4))
    return d


def _same_identification(a, b, tol: float = 1e-10) -> None:
    """Equal steps (ranks, identifiable parameters, samples) and estimates, standard deviations and the joint
    covariance (across the steps) to ``tol`` relative (round-off amplified by the fit's conditioning: about 1e-12
    measured)."""
    assert [(s.fit.rank, s.fit.identifiable, s.samples) for s in a.steps] == [
        (s.fit.rank, s.fit.identifiable, s.samples) for s in b.steps
    ]
    assert a.identified == b.identified
    for k in a.values:
        assert abs(a.values[k] - b.values[k]) <= tol * max(abs(a.values[k]), 1e-9), k
        if np.isfinite(a.std[k]):
            assert abs(a.std[k] - b.std[k]) <= tol * a.std[k], k
    scale = np.sqrt(np.outer(np.diag(a.cov), np.diag(a.cov)))
    assert np.all(np.abs(a.cov - b.cov) <= tol * scale)


@pytest.mark.parametrize("two_steps, space", [(False, "torque"), (True, "torque"), (True, "xi")])
def test_identification_in_chunks_is_the_whole_measurement_one(measurements, two_steps, space):
    """The regressor compressed chunk by chunk (chunks of 97 and 89 samples) gives the whole measurement's fit, with
    the paper model's dependent platform mass (rank 8 of 9 at once)."""
    prm, fix, d = preset("paper"), frozenset({"platform-mass"}), measurements
    m0 = I.read_measurement(d / "without.csv") if two_steps else None
    a = I.identify(I.read_measurement(d / "with.csv"), prm, fix, without_rod=m0, rod_space=space)
    s0 = IC.measurement_file(d / "without.csv", rows=89) if two_steps else None
    b = IC.identify(IC.measurement_file(d / "with.csv", rows=97), prm, fix, without_rod=s0, rod_space=space)
    _same_identification(a, b)
    va, vb = I.verify(a, I.read_measurement(d / "with.csv")), IC.verify(a, IC.measurement_file(d / "with.csv", rows=97))
    assert np.abs(va.rms - vb.rms).max() < 1e-12 and np.array_equal(va.max, vb.max) and np.array_equal(va.peak, vb.peak)


def test_identification_from_a_joint_log_in_chunks(measurements):
    """A joint log in chunks of 80 samples (each filtered with half a window of its neighbours): the whole log's fit."""
    prm = preset("paper")
    a = I.identify(I.read_measurement(measurements / "log.csv", prm), prm)
    b = IC.identify(IC.source(measurements / "log.csv", prm, 0.025, 5, False, None, rows=80), prm)
    _same_identification(a, b)


def test_identify_streams_a_parquet_measurement(tmp_path, measurements):
    """`deltarod identify --measured M.parquet`: read in chunks, the same estimates as the CSV read whole."""
    pytest.importorskip("pyarrow")
    c = files.read_csv(measurements / "with.csv", I.MEASUREMENT_COLUMNS)
    with stream.writer(tmp_path / "m.parquet", list(c)) as w:
        w.write(np.column_stack(list(c.values())))
    for name, src in (("csv", measurements / "with.csv"), ("parquet", tmp_path / "m.parquet")):
        r = CliRunner().invoke(main, ["identify", "--measured", str(src), "--model", "reference", "--out", str(tmp_path / name)])
        assert r.exit_code == 0, r.output
    a, b = (json.loads((tmp_path / n / "identification.json").read_text()) for n in ("csv", "parquet"))
    for x, y in zip(a["estimates"], b["estimates"]):
        assert x["name"] == y["name"] and abs(x["estimate"] - y["estimate"]) <= 1e-10 * max(abs(x["estimate"]), 1e-9)


def test_the_measured_report_with_mujoco_draws_the_models_that_coincide_with_a_note(tmp_path, joint_logs):
    """With MuJoCo, its torques and the reference's coincide: the report's figures draw both (one over the other,
    its label saying so), which the figure checks of tests/conftest.py hold every saved figure to."""
    pytest.importorskip("mujoco", reason="MuJoCo is an optional engine (pip install 'deltarod[mujoco]')")
    r = M.run(preset("paper"), "paper", logs.read_log(joint_logs[0]), command="c", mujoco=True)
    assert "mujoco" in r.predictions
    measured_report.write(r, tmp_path / "report")
    assert (tmp_path / "report" / "report.md").is_file()
