"""deltarod.core.prefetch: an iterator run one item ahead in a background thread gives what the iterator gives, in
order, with its error at the same place, and stops (its source closed) when the caller stops early."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deltarod.core import prefetch, stream
from deltarod.core.errors import InputFileError


class Boom(Exception):
    pass


def numbers(n: int, fail_at: int | None = None, log: list | None = None):
    """0..n-1, raising Boom instead of item ``fail_at``; ``log`` records what was made and whether it was closed."""
    try:
        for i in range(n):
            if i == fail_at:
                raise Boom(i)
            if log is not None:
                log.append(i)
            yield i
    finally:
        if log is not None:
            log.append("closed")


@settings(max_examples=40, deadline=None)
@given(n=st.integers(0, 30), fail=st.one_of(st.none(), st.integers(0, 30)), depth=st.integers(1, 3))
def test_same_items_and_the_error_at_the_same_place(n, fail, depth):
    got, error = [], None
    try:
        for x in prefetch.ahead(numbers(n, fail), depth):
            got.append(x)
    except Boom as exc:
        error = exc.args[0]
    fails = fail is not None and fail < n
    assert got == list(range(fail if fails else n))
    assert error == (fail if fails else None)


def test_at_most_depth_items_are_made_ahead():
    log: list = []
    it = prefetch.ahead(numbers(100, log=log), depth=2)
    assert next(it) == 0
    time.sleep(0.3)  # time for the thread to run ahead as far as it may
    made = [x for x in log if x != "closed"]
    # item 0 taken; 2 waiting in the queue; one more made and waiting to be put
    assert len(made) <= 1 + 2 + 1, made
    it.close()


def test_closing_early_stops_the_thread_and_closes_the_source():
    log: list = []
    before = threading.active_count()
    it = prefetch.ahead(numbers(10_000, log=log))
    for x in it:
        if x == 3:
            break
    it.close()
    assert log[-1] == "closed"  # the source's finally ran before close() returned
    assert threading.active_count() == before
    assert max(x for x in log if x != "closed") < 10


def test_an_error_in_the_caller_stops_the_thread():
    log: list = []
    with pytest.raises(ZeroDivisionError):
        for x in prefetch.ahead(numbers(10_000, log=log)):
            if x == 2:
                1 / 0  # noqa: B018
    assert log[-1] == "closed"


def test_a_csv_read_ahead_gives_the_whole_file_and_its_errors(tmp_path):
    """Several chunks read ahead equal the file; a bad row in a later chunk is the same one-line error, raised after
    the chunks before it were handed out."""
    path = tmp_path / "t.csv"
    x = np.column_stack([np.arange(1000) * 1e-3, np.random.default_rng(0).normal(size=(1000, 2))])
    with stream.writer(path, ["t", "a", "b"]) as w:
        w.write(x)
    reader = stream.open_table(path, ["t", "a", "b"])
    parts = list(reader.chunks(rows=97))
    assert [p.start for p in parts] == list(range(0, 1000, 97))
    got = np.column_stack([np.concatenate([p.columns[c] for p in parts]) for c in ("t", "a", "b")])
    assert np.array_equal(got, x)
    lines = path.read_text().splitlines()
    lines[700] = "0.7,1,oops"
    path.write_text("\n".join(lines) + "\n")
    seen = []
    with pytest.raises(InputFileError, match=r"line 701, column b: 'oops' is not a number"):
        for p in stream.open_table(path, ["t", "a", "b"]).chunks(rows=97):
            seen.append(p.start)
    assert seen == list(range(0, 679, 97))  # the chunks before the bad row's were handed out first
