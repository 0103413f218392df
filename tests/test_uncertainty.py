"""The uncertainty study (deltarod.analysis.studies.uncertainty): zero spread gives the nominal case, the band grows
with the spread, the table streamed in parts equals the one computed at once, and a run killed part-way resumes to
the same table."""

from __future__ import annotations

import concurrent.futures as cf
import os
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import safety
from deltarod import preset
from deltarod.analysis.studies import uncertainty as U
from deltarod.cli import main
from deltarod.core.errors import DeltarodError
from deltarod.models import paper_model, reference
from deltarod.reporting import uncertainty_report

ROOT = Path(__file__).resolve().parents[1]
SPREADS = ("m_p=normal:20%", "m_b=uniform:10%", "m_l2=normal:0.05")


def _run(study: U.Uncertainty, out: Path) -> U.Summary:
    with cf.ThreadPoolExecutor(2) as ex:
        U.compute(study, out, ex, progress=False)
    return U.summarize(study, out)


def test_zero_spread_gives_the_nominal_case(tmp_path):
    """Every draw of a zero spread is the nominal robot: each row is the single case's numbers, the band has no
    width and its mean is the nominal torque (to round-off of the mean of equal numbers)."""
    st = U.uncertainty("paper", ["m_p=normal:0", "m_b=uniform:0%"], cases=9, batch=4, trajectory="line")
    s = _run(st, tmp_path)
    traj = st.make_trajectory()
    tau = reference.build(preset("paper")).torques(traj)
    err = paper_model.torques(preset("paper"), traj) - tau
    t = U.table(st, tmp_path)
    assert list(t["status"]) == ["ok"] * 9
    for leg in U.LEGS:
        assert np.all(t[f"reference_peak_{leg}"] == np.abs(tau[:, leg - 1]).max())
        assert np.all(t[f"error_peak_{leg}"] == np.abs(err[:, leg - 1]).max())
    assert np.array_equal(s.reference.min, tau) and np.array_equal(s.reference.max, tau)
    assert np.abs(s.reference.mean - tau).max() < 1e-12 and s.reference.std.max() < 1e-12
    assert np.array_equal(s.error.min, err) and s.error.std.max() < 1e-12
    assert np.array_equal(s.nominal_error, err) and np.array_equal(s.ladder["paper"], np.abs(err).max(axis=0))


def test_the_band_grows_with_the_spread(tmp_path):
    """The same draws (seed) twice as wide: the torques are linear in the masses, so the band's width doubles."""
    width = {}
    for k in (1, 2):
        st = U.uncertainty("paper", [f"m_p=normal:{10 * k}%", f"m_l2=normal:{0.02 * k}"], cases=24, batch=8, trajectory="line")
        s = _run(st, tmp_path / str(k))
        assert s.counts["ok"] == 24
        width[k] = s.reference.std
    assert np.all(width[2] >= width[1]) and width[1].max() > 1e-3
    assert np.abs(width[2] - 2 * width[1]).max() < 1e-9 * width[2].max()


def test_the_table_in_parts_is_the_table_at_once(tmp_path):
    """Seven parts of three draws each and one part of all twenty: the same table, and the band to round-off (the
    parts' shares merged pairwise), with refused draws kept and named."""
    spreads = list(SPREADS) + ["f_v=normal:0.01"]  # f_v = 0 nominal: about half the draws are negative, refused
    parts = U.uncertainty("paper", spreads, cases=20, batch=3, trajectory="line")
    once = U.uncertainty("paper", spreads, cases=20, batch=20, trajectory="line")
    a, b = _run(parts, tmp_path / "parts"), _run(once, tmp_path / "once")
    assert len(list((tmp_path / "parts" / "parts").glob("part-*.npz"))) == 7
    ta, tb = U.table(parts, tmp_path / "parts"), U.table(once, tmp_path / "once")
    assert ta.equals(tb) and list(ta["draw"]) == list(range(20))
    refused = ta["status"] == "error"
    assert 0 < refused.sum() < 20 and all("f_v" in m for m in ta["message"][refused])
    assert a.counts == b.counts and a.reference.n == b.reference.n == 20 - refused.sum()
    for q in ("reference", "error"):
        x, y = getattr(a, q), getattr(b, q)
        assert np.array_equal(x.min, y.min) and np.array_equal(x.max, y.max)
        assert np.abs(x.mean - y.mean).max() < 1e-12 and np.abs(x.std - y.std).max() < 1e-12


def test_a_killed_run_resumes_to_the_same_table(tmp_path):
    """`deltarod study uncertainty` killed (SIGKILL, its workers too) after a few batches are stored, then run again:
    it computes only the missing batches, and the table is the uninterrupted run's."""
    out = tmp_path / "study"
    args = ["study", "uncertainty", *[a for s in SPREADS for a in ("--spread", s)], "--cases", "240", "--batch", "3"]
    args += ["--trajectory", "line", "--out", str(out), "--workers", "1", "--quiet"]
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), OMP_NUM_THREADS="1")
    safety.kill_when(args, lambda: len(list((out / "parts").glob("*.npz"))) >= 3, env)
    st = U.uncertainty("paper", list(SPREADS), cases=240, batch=3, trajectory="line")
    left = U.pending(st, out)
    assert 0 < len(left) < st.batches  # stopped part-way, with some batches stored
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    assert f"({len(left)} computed, {st.batches - len(left)} already stored)" in r.output
    whole = U.run_batch(U.uncertainty("paper", list(SPREADS), cases=240, batch=240, trajectory="line").to_dict(), 0)
    assert U.table(st, out).equals(U._table(st, whole["rows"]))
    assert (out / "summary.md").exists() and (out / "band.csv").exists()


@pytest.mark.parametrize(
    "spread, message",
    [
        ("m_p", "expected KEY=normal:SIGMA"),
        ("m_p=gauss:1", "expected KEY=normal:SIGMA"),
        ("alpha_deg=normal:1", "a list of angles cannot vary"),
        ("nope=normal:1", "expected one of R, r"),
        ("m_p=normal:-1", "must be a finite number >= 0"),
        ("a_c=normal:0.01", "do not give a_c"),
    ],
)
def test_bad_spreads_are_refused(spread, message):
    with pytest.raises(DeltarodError, match=message):
        U.uncertainty("paper", [spread], cases=3)
    with pytest.raises(DeltarodError, match="given twice"):
        U.uncertainty("paper", ["m_p=normal:1%", "m_p=uniform:1%"], cases=3)
    with pytest.raises(DeltarodError, match="more than"):
        U.uncertainty("paper", ["m_p=normal:1%"], cases=11, max_samples=10)


def _dataset_rows(out: Path) -> list[int]:
    """The draws of the table read the documented way (a Parquet dataset of OUT/parts)."""
    ds = pytest.importorskip("pyarrow.dataset")
    return sorted(ds.dataset(str(out / "parts"), format="parquet", exclude_invalid_files=True).to_table()["draw"].to_pylist())


@pytest.mark.parametrize(
    "change, named",
    [
        ({"batch": 4}, "--batch: 4 here, 3 stored"),
        ({"spreads": ["m_p=normal:20%"]}, "the spreads: m_p=normal:20% here, m_p=normal:20%, m_b=uniform:10%"),
        ({"seed": 1}, "--seed: 1 here, 0 stored"),
        ({"cases": 6}, "with 9 draws, more than the 6 asked"),
    ],
)
def test_another_study_into_the_same_folder_is_refused_before_any_work(tmp_path, change, named):
    """A study whose parts differ from the stored ones (another batching, spread or seed; or fewer draws, which
    would leave the others' parts in the dataset) is refused in one line naming the folder and what differs, and
    the earlier study's folder is left exactly as it was."""
    base = {"params": "paper", "spreads": list(SPREADS[:2]), "cases": 9, "batch": 3, "trajectory": "line"}
    _run(U.uncertainty(**base), tmp_path)
    before = safety.snapshot(tmp_path)
    other = U.uncertainty(**(base | change))
    with pytest.raises(DeltarodError, match="refusing to mix") as exc:
        _run(other, tmp_path)
    assert str(tmp_path / "parts") in str(exc.value) and named in str(exc.value) and "\n" not in str(exc.value)
    safety.assert_unchanged(before, tmp_path)
    assert _dataset_rows(tmp_path) == list(range(9))


def test_the_same_study_with_more_draws_reuses_the_stored_parts(tmp_path):
    """10 draws in parts of 4, then 14: the two full parts are reused, the last (2 draws of 4) is computed again,
    and the table is the one of 14 draws computed at once; the dataset holds each draw once."""
    base = {"params": "paper", "spreads": list(SPREADS[:2]), "batch": 4, "trajectory": "line"}
    _run(U.uncertainty(**base, cases=10), tmp_path / "a")
    more = U.uncertainty(**base, cases=14)
    assert U.pending(more, tmp_path / "a") == [2, 3]
    with cf.ThreadPoolExecutor(2) as ex:
        done = U.compute(more, tmp_path / "a", ex, progress=False)
    assert (done.computed, done.reused) == (2, 2)
    _run(more, tmp_path / "b")
    assert U.table(more, tmp_path / "a").equals(U.table(more, tmp_path / "b"))
    assert _dataset_rows(tmp_path / "a") == list(range(14))


def test_a_damaged_part_is_computed_again(tmp_path):
    """A stored part cut short (its table, or its band) is deltarod's cache: the next run computes that batch again
    and the table is the undamaged one; read before that, it is one line naming the file, not an internal error."""
    st = U.uncertainty("paper", list(SPREADS[:2]), cases=9, batch=3, trajectory="line")
    _run(st, tmp_path)
    whole = U.table(st, tmp_path)
    for name in ("part-000001.parquet", "part-000002.npz"):
        path = tmp_path / "parts" / name
        with open(path, "r+b") as fh:
            fh.truncate(100)
    with pytest.raises(DeltarodError, match=r"part-000001\.parquet: not a readable part of the table"):
        U.table(st, tmp_path)
    assert U.pending(st, tmp_path) == [1, 2]
    with cf.ThreadPoolExecutor(2) as ex:
        done = U.compute(st, tmp_path, ex, progress=False)
    assert (done.computed, done.reused) == (2, 1)
    assert U.table(st, tmp_path).equals(whole)


@pytest.mark.parametrize("spread", ["m_p=normal:0", "h=normal:200%"])
def test_a_spread_that_changes_no_torque_says_so_not_a_round_off_ratio(tmp_path, spread):
    """No spread (a zero width; a key no torque depends on): the reference's band is round-off (~1e-14 N·m), and
    the headline says the reference does not vary, not "1e+14 times"."""
    st = U.uncertainty("paper", [spread], cases=6, batch=3, trajectory="line")
    s = _run(st, tmp_path)
    assert s.reference.std.max() < uncertainty_report.ROUND_OFF * np.abs(s.nominal_torque).max()
    line = uncertainty_report.headline(s)
    assert line.startswith("the reference's torque does not vary under this spread") and "times" not in line


def test_a_spread_in_percent_of_a_nominal_zero_is_a_warning():
    with pytest.warns(UserWarning, match=r"f_v=normal:10%: the nominal f_v is 0, and 10 % of 0 is 0"):
        U.uncertainty("paper", ["f_v=normal:10%"], cases=3)


def test_the_help_says_what_the_uncertainty_study_writes():
    """--out names parts/ and band.csv (not the grid studies' cases/ and results.parquet); --batch its default."""
    r = CliRunner().invoke(main, ["study", "uncertainty", "--help"], terminal_width=400)
    assert r.exit_code == 0, r.output
    assert "parts/" in r.output and "band.csv" in r.output and f"(default: {U.DEFAULT_BATCH})" in r.output
    assert "cases/" not in r.output and "results.parquet" not in r.output and "at most 8" not in r.output
    grid = CliRunner().invoke(main, ["study", "sweep", "--help"], terminal_width=400)
    assert "cases/ (one file per finished case)" in grid.output and "at most 8" in grid.output


def test_one_draw_above_the_limit_says_the_exact_number():
    """100001 draws against 100000: the message says 100001 (rounded to 3 digits it read "1e+05 ... more than 100000")."""
    with pytest.raises(DeltarodError, match=r"would need 100001 cases .*more than the limit of 100000 cases"):
        U.uncertainty("paper", ["m_p=normal:1%"], cases=100001, max_samples=100000)


def test_a_users_file_in_the_way_is_refused_before_any_work(tmp_path):
    """--into-existing keeps a user's files: one named like an output (summary.md) is refused before any draw is
    computed (it was found only after the whole computation), and left as it was."""
    out = tmp_path / "d"
    out.mkdir()
    (out / "summary.md").write_text("mine\n")
    args = ["study", "uncertainty", "--spread", "m_p=normal:1%", "--cases", "4", "--batch", "2", "--trajectory", "line"]
    r = CliRunner().invoke(main, [*args, "--workers", "1", "--quiet", "--into-existing", "--out", str(out)])
    assert r.exit_code != 0 and f"refusing to overwrite {out / 'summary.md'}" in r.output, r.output
    assert (out / "summary.md").read_text() == "mine\n"
    assert not list(out.glob("parts/part-*")), "the draws were computed before the clash was found"
