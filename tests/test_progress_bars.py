"""Progress bars of the commands that stream a long input (torques, joints, rod, validate --measured, identify;
deltarod.analysis.progress): a bar on stderr when it is a terminal and the input is long (at least PROGRESS_CHUNKS
chunks), none for a short input, none with --quiet, none when stderr is not a terminal; the outputs are byte for
byte the same with the bar and without it. A CSV file's length is known (estimated) only once its first chunk is
read: the bar is decided then (it used to be decided before, and a CSV file never showed one).

The bar's chunk (stream.CHUNK_ROWS) is made small here (:data:`CHUNK`), so that a long input is a few thousand
samples, and every log is read in chunks (MS.STREAM_BYTES 0, as a long log is); a terminal is a text stream whose
isatty() is true (tqdm's ``disable=None`` asks it)."""

from __future__ import annotations

import contextlib
import io
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from deltarod import preset
from deltarod.analysis import identification as I
from deltarod.analysis import logs, streaming
from deltarod.analysis import measured as M
from deltarod.analysis import measured_stream as MS
from deltarod.analysis import progress as bars
from deltarod.analysis.identification import chunked as IC
from deltarod.cli import main
from deltarod.core import files, stream
from motions import long_gate

CHUNK = 250  # rows per chunk in the bar's rule here: an input of 4 * 250 = 1000 samples or more is long
RATE = "sample/s"  # in every line tqdm draws (its rate), in nothing else the commands write


class Terminal(io.StringIO):
    """stderr on a terminal."""

    def isatty(self) -> bool:
        return True


@pytest.fixture(autouse=True)
def _small_chunks(monkeypatch):
    monkeypatch.setattr(stream, "CHUNK_ROWS", CHUNK)
    monkeypatch.setattr(MS, "STREAM_BYTES", 0)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict[str, Path]:
    """Long and short inputs of every kind: trajectories (6001 and 601 samples), joint logs and virtual measurements
    with the rod and without it (``-bare``; 1201 and 601 samples)."""
    d = tmp_path_factory.mktemp("inputs")
    prm, bare = preset("paper"), M.no_rod(preset("paper"))
    paths = {k: d / f"{k}.csv" for k in ("traj-long", "traj-short")}
    files.write_trajectory(paths["traj-long"], long_gate(6.0))
    files.write_trajectory(paths["traj-short"], long_gate(0.6))
    for size, seconds in (("long", 1.2), ("short", 0.6)):
        tr = long_gate(seconds)
        for bare_name, with_rod, seed in (("", True, 1), ("-bare", False, 2)):
            log, m = d / f"log{bare_name}-{size}.csv", d / f"m{bare_name}-{size}.csv"
            robot = prm if with_rod else bare
            logs.write_log(log, logs.synthetic(robot, tr, torque_noise=0.02, angle_noise=1e-5, seed=seed))
            I.write_measurement(m, I.measure(prm, tr, rod=with_rod, noise=0.01, seed=seed))
            paths[log.stem], paths[m.stem] = log, m
    return paths


# ------------------------------------------------------------------------------------------ the decision
def test_an_input_of_progress_chunks_chunks_is_long():
    n = bars.PROGRESS_CHUNKS * CHUNK
    assert not bars.worth(None) and not bars.worth(n - 1) and bars.worth(n)


def test_a_length_known_only_once_the_first_chunk_is_read_decides_the_bar_then(monkeypatch):
    """A CSV file's length is None until its first chunk is read: the bar is decided at the first update, not
    when it is made (then it would never be shown); a length known at once decides it at once; --quiet, never."""
    known: list[int | None] = [None]
    for total, shown in ((4 * CHUNK, True), (4 * CHUNK - 1, False)):
        term = Terminal()
        monkeypatch.setattr(sys, "stderr", term)
        known[0] = None
        with bars.Bar("f: torques", lambda: known[0]) as bar:
            assert not bar.shown and term.getvalue() == ""
            known[0] = total
            bar.update(CHUNK)
            assert bar.shown is shown and (RATE in term.getvalue()) is shown
            bar.update(total)  # more than estimated: the total grows to the count
            if shown:
                assert "f: torques" in term.getvalue()
        with bars.Bar("f: torques", lambda n=total: n) as bar:
            assert bar.shown is shown
        with bars.Bar("f: torques", lambda n=total: n, show=False) as bar:
            bar.update(total)
            assert not bar.shown
    plain = io.StringIO()
    monkeypatch.setattr(sys, "stderr", plain)
    with bars.Bar("f: torques", lambda: 4 * CHUNK) as bar:
        bar.update(CHUNK)
        assert not bar.shown
    assert plain.getvalue() == ""


def test_a_csv_files_length_is_estimated_from_its_first_chunk(inputs):
    """Unknown when the file is opened; after its first chunk, the file's size over the mean length of the lines
    read: within 3 % of the 6001 rows of the long trajectory (its lines differ in length by a few digits)."""
    reader = stream.open_table(inputs["traj-long"], files.TRAJECTORY_COLUMNS)
    assert reader.rows is None
    chunks = reader.chunks(CHUNK)
    next(chunks)
    assert reader.rows is not None and abs(reader.rows - 6001) <= 0.03 * 6001, reader.rows
    chunks.close()


# ------------------------------------------------------------------------------------------ every pass, in chunks
@pytest.fixture
def counted(monkeypatch) -> dict[bars.Bar, list[tuple[int, bool]]]:
    """Each bar's updates (samples, and whether the bar was shown then)."""
    seen: dict[bars.Bar, list[tuple[int, bool]]] = {}
    update = bars.Bar.update

    def spy(self, n: int) -> None:
        update(self, n)
        seen.setdefault(self, []).append((n, self.shown))

    monkeypatch.setattr(bars.Bar, "update", spy)
    return seen


def _passes(prm, inputs: dict[str, Path], size: str, d: Path) -> tuple:
    """Torques, validate --measured (with a log without the rod) and identify in two steps with a verification, on
    the ``size`` inputs in chunks of :data:`CHUNK` samples; their files in ``d`` and numbers."""
    src = streaming.trajectory_file(inputs[f"traj-{size}"], prm, rows=CHUNK)
    streaming.write_torques("paper", prm, src, d / "tau.csv", d / "terms.csv")
    log, bare = inputs[f"log-{size}"], inputs[f"log-bare-{size}"]
    with contextlib.ExitStack() as stack:
        sink = lambda name, header: stack.enter_context(stream.writer(d / name, header))  # noqa: E731
        run = MS.run(prm, "paper", log, sink, without_rod_path=bare, mujoco=False, rows=CHUNK)
    two = IC.measurement_file(inputs[f"m-bare-{size}"], rows=CHUNK)
    ident = IC.identify(IC.source(log, prm, 0.025, 5, False, None, rows=CHUNK), prm, without_rod=two)
    ver = IC.verify(ident, IC.measurement_file(inputs[f"m-{size}"], rows=CHUNK))
    return {f.name: f.read_bytes() for f in sorted(d.iterdir())}, run.metrics["models"], ident.values, ver.rms


@pytest.mark.parametrize("size", ["long", "short"])
def test_each_pass_in_chunks_counts_every_sample_once_and_changes_nothing(tmp_path, inputs, counted, monkeypatch, size):
    """In chunks of 250 samples: torques (6001 or 601 samples, 25 or 3 chunks); validate --measured (1201 or 601
    samples: time stamps, angles, models, for both logs); identify (the regressor of each step, the verification; a
    joint log's time stamps). Every bar counts every sample of its pass once. On a terminal, for the long inputs
    every bar is shown from its first chunk on (a CSV file's length known then); for the short ones, none; without a
    terminal, none; the files and numbers are the same on a terminal and without one."""
    prm = preset("paper")
    N, chunks = (1201, 5) if size == "long" else (601, 3)
    evaluated = N - 2 * 12  # the log's samples less the half-windows trimmed at its ends
    log, bare = f"log-{size}", f"log-bare-{size}"
    expected = sorted(
        [(f"traj-{size}: torques (paper)", 6001 if size == "long" else 601, 25 if size == "long" else 3)]
        + [(f"{lg}: {what}", N, chunks) for lg in (log, bare) for what in ("time stamps", "angles", "models")]
        + [(f"{log}: time stamps", N, chunks)]  # identify reads the log's time stamps again
        + [(f"{log}: regressor, step 2", evaluated, chunks), (f"m-bare-{size}: regressor, step 1", N, chunks)]
        + [(f"m-{size}: verification", N, chunks)]
    )
    results = {}
    for label, err in (("terminal", Terminal()), ("plain", io.StringIO())):
        counted.clear()
        d = tmp_path / label
        d.mkdir()
        with monkeypatch.context() as m:
            m.setattr(sys, "stderr", err)
            results[label] = _passes(prm, inputs, size, d)
        assert sorted((b.desc, sum(n for n, _ in v), len(v)) for b, v in counted.items()) == expected
        shown = {b.desc: {s for _, s in v} for b, v in counted.items()}
        assert all(s == {label == "terminal" and size == "long"} for s in shown.values()), shown
        if label == "terminal" and size == "long":
            assert all(f"\r{desc}: " in err.getvalue() for desc, _, _ in expected)
        else:
            assert err.getvalue() == ""
    (fa, ma, ia, va), (fb, mb, ib, vb) = results["terminal"], results["plain"]
    assert fa == fb and len(fa) > 10 and ma == mb and ia == ib and np.array_equal(va, vb)


# ------------------------------------------------------------------------------------------ the commands
def _args(command: str, inputs: dict[str, Path], size: str, out: Path) -> tuple[list[str], list[str]]:
    """The command line of ``command`` on its ``size`` input into ``out``, and the labels of its bars."""
    traj, log, m = (str(inputs[f"{k}-{size}"]) for k in ("traj", "log", "m"))
    name = f"traj-{size}"
    if command == "torques":
        return ["torques", "--trajectory", traj, "--out", str(out / "tau.csv"), "--terms", str(out / "terms.csv")], [
            f"{name}: torques (reference)"
        ]
    if command in ("joints", "rod"):
        return [command, "--trajectory", traj, "--out", str(out / f"{command}.csv")], [f"{name}: {command}"]
    if command == "validate":
        labels = [f"log-{size}: {what}" for what in ("time stamps", "angles", "models")]
        return ["validate", "--measured", log, "--out", str(out / "report")], labels
    labels = [f"log-{size}: time stamps", f"log-{size}: regressor", f"m-{size}: verification"]
    return ["identify", "--measured", log, "--model", "reference", "--verify", m, "--out", str(out / "report")], labels


DATE = re.compile(rb"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(\.\d+)?[+-]\d\d:\d\d")


def _outputs(out: Path) -> dict[str, bytes]:
    """Every file written under ``out``, the dates of the run (in the reports and their numbers) blanked; not the
    output manifest (.deltarod-output.json: the files' hashes, which the dates change)."""
    return {
        str(f.relative_to(out)): DATE.sub(b"DATE", f.read_bytes())
        for f in sorted(out.rglob("*"))
        if f.is_file() and f.name != ".deltarod-output.json"
    }


@pytest.mark.parametrize("command", ["torques", "joints", "rod", "validate", "identify"])
def test_a_command_shows_a_bar_on_a_terminal_for_a_long_input_only(tmp_path, inputs, monkeypatch, command):
    """Long input, stderr a terminal: every bar of the command drawn there (with its label). With --quiet, not a
    bar; nor without a terminal, nor for a short input (601 samples): validate and identify are run on those only
    in the test above (their passes, without the report: a run of theirs takes seconds). The files written are the
    same with the bar, with --quiet and without a terminal, byte for byte (the reports' dates aside)."""
    written = {}
    runs = [("bar", "long", Terminal(), []), ("quiet", "long", Terminal(), ["--quiet"])]
    if command not in ("validate", "identify"):
        runs += [("plain", "long", io.StringIO(), []), ("short", "short", Terminal(), [])]
    for label, size, err, extra in runs:
        out = tmp_path / label
        out.mkdir()
        args, labels = _args(command, inputs, size, out)
        with monkeypatch.context() as m:
            m.setattr(sys, "stderr", err)
            main.main(args + extra, standalone_mode=False)
        text = err.getvalue()
        if label == "bar":
            assert RATE in text and all(f"\r{b}: " in text for b in labels), text
        else:
            assert RATE not in text and not any(b in text for b in labels), (label, text)
        written[label] = _outputs(out)
    assert written["bar"] == written["quiet"] == written.get("plain", written["bar"])
    assert len(written["bar"]) >= (1 if command in ("joints", "rod") else 2)
