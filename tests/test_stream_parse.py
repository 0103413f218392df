"""CSV rows parsed by pyarrow's reader (long chunks, where pyarrow is installed) equal numpy's reader's, double for
double, in every way a number can be written; and whatever pyarrow is strict about (quotes, comments, blank lines,
missing values, rows of another length, words) goes to numpy's reader and the one-line errors, as before.

Tolerance: none, the doubles are compared bit for bit: both readers round correctly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deltarod.core import optional, stream
from deltarod.core.errors import InputFileError

pytest.importorskip("pyarrow")

HEADER = ["t", "a", "b"]
FORMATS = ("%.17g", "%r", "%.3f", "%.6e", "%.12E", "%+.9g", "%g", "%d")


def _text(x: float, fmt: str) -> str:
    return fmt % (int(x) if fmt == "%d" else x)


numbers = st.floats(allow_nan=False, allow_infinity=False, width=64, min_value=-1e300, max_value=1e300)
rows = st.lists(st.tuples(numbers, numbers, numbers), min_size=1, max_size=40)


@settings(max_examples=150, deadline=None)
@given(rows=rows, fmts=st.lists(st.sampled_from(FORMATS), min_size=3, max_size=3), pad=st.booleans())
def test_pyarrow_reads_every_number_as_numpy_does(rows, fmts, pad):
    sp = " " if pad else ""
    lines = [",".join(sp + _text(x, f) + sp for x, f in zip(r, fmts)) for r in rows]
    ours = stream._arrow_rows(HEADER, lines)
    theirs = np.loadtxt(lines, delimiter=",", ndmin=2, dtype=float)
    assert ours is not None
    assert ours.shape == theirs.shape and ours.tobytes() == theirs.tobytes()


@pytest.mark.parametrize(
    "bad",
    [
        '"1",2,3',  # quoted
        "# a comment",
        "",  # a blank line
        "1,2",  # a row too short
        "1,2,3,4",  # too long
        "1,,3",  # a missing value
        "1,NA,3",  # pyarrow's default null
        "1,null,3",
        "1,abc,3",
        "1,1_000,3",
        "1,0x10,3",
        "1,2 # comment,3",
    ],
)
def test_what_pyarrow_would_read_otherwise_goes_to_numpy(bad):
    lines = ["0,1,2", bad, "2,3,4"]
    assert stream._arrow_rows(HEADER, lines) is None


def _file_rows(tmp_path: Path, lines: list[str]):
    path = tmp_path / "x.csv"
    path.write_text("\n".join(["t,a,b"] + lines) + "\n")
    return stream.parse_rows(path, HEADER, lines, 2)


@settings(max_examples=60, deadline=None)
@given(
    rows=st.lists(st.tuples(numbers, numbers, numbers), min_size=1, max_size=30),
    extra=st.lists(st.tuples(st.integers(0, 30), st.sampled_from(["", "# c", "  "])), max_size=3),
)
def test_parse_rows_is_the_same_with_and_without_pyarrow(tmp_path_factory, rows, extra):
    """With every chunk long enough for pyarrow (ARROW_ROWS = 1) and without pyarrow: the same numbers and lines."""
    lines = [",".join(f"{x:.17g}" for x in r) for r in rows]
    for at, text in sorted(extra, reverse=True):
        lines.insert(min(at, len(lines)), text)
    tmp = tmp_path_factory.mktemp("p")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(stream, "ARROW_ROWS", 1)
        fast = _file_rows(tmp, lines)
        mp.setattr(optional, "available", lambda module: None)
        slow = _file_rows(tmp, lines)
    assert fast[0].tobytes() == slow[0].tobytes() and np.array_equal(fast[1], slow[1])
    assert len(fast[1]) == len(rows)


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ("0.5,nan,1", r"line 3, column a: 'nan' is not a finite number"),
        ("0.5,1e999,1", r"line 3, column a: '1e999' is not a finite number"),
        ('0.5,"1",1', r"""line 3, column a: '"1"' is not a number"""),
        ("0.5,1", r"line 3: 2 values, expected 3"),
    ],
)
def test_the_errors_are_numpys_with_pyarrow_in_front(tmp_path, monkeypatch, bad, message):
    monkeypatch.setattr(stream, "ARROW_ROWS", 1)
    with pytest.raises(InputFileError, match=message):
        _file_rows(tmp_path, ["0,1,2", bad, "1,2,3"])
