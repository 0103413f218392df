"""The studies' one executor loop (deltarod.analysis.studies.executors.run_tasks): each result is stored as it comes
back, in whatever order the tasks finish; no more than ``window`` tasks are in flight; a worker that dies is a
one-line error naming where the finished work is stored; the loop's own pool is shut down when ``store`` fails,
and a pool that was given is left open."""

from __future__ import annotations

import concurrent.futures as cf
import os
import subprocess
import sys
import textwrap
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from deltarod.analysis.studies import executors
from deltarod.core.errors import DeltarodError

#: How long the scripted executor waits for the loop before the test fails (s): generous, the loop's steps take µs.
PATIENCE = 10.0


class Scripted(cf.Executor):
    """Runs nothing by itself: a thread finishes the tasks in flight one at a time, the last submitted first
    (so the completion order is not the submission order), each once the window is full again (or nothing is left
    to submit) and the previous result is stored. Records the most tasks ever in flight."""

    def __init__(self, n: int, window: int) -> None:
        self.n, self.window = n, window
        self.pending: list[tuple[cf.Future, Callable[..., Any], tuple]] = []
        self.submitted = self.stored = 0
        self.most_in_flight = 0
        self.finished: list[Any] = []  # results, in the order their futures were completed
        self.cond = threading.Condition()
        self.failure: str | None = None
        self.thread = threading.Thread(target=self._finish_all, daemon=True)
        self.thread.start()

    def submit(self, fn, /, *args, **kwargs):  # type: ignore[override]
        fut: cf.Future = cf.Future()
        with self.cond:
            self.pending.append((fut, fn, args))
            self.submitted += 1
            self.most_in_flight = max(self.most_in_flight, len(self.pending))
            self.cond.notify_all()
        return fut

    def note_stored(self) -> None:
        with self.cond:
            self.stored += 1
            self.cond.notify_all()

    def _finish_all(self) -> None:
        for k in range(self.n):
            with self.cond:
                ready = self.cond.wait_for(
                    lambda k=k: self.stored == k and len(self.pending) == min(self.window, self.n - k), PATIENCE
                )
                if not ready:  # fail the tasks in flight, so that the loop ends and the test says why
                    self.failure = f"task {k}: {len(self.pending)} in flight, {self.stored} stored"
                    for fut, _, _ in self.pending:
                        fut.set_exception(AssertionError(self.failure))
                    return
                fut, fn, args = self.pending.pop()  # the last submitted
            result = fn(*args)
            self.finished.append(result)
            fut.set_result(result)


def test_each_result_is_stored_as_it_comes_back_with_at_most_window_in_flight(capsys, tmp_path):
    n, window = 8, 3
    ex = Scripted(n, window)
    stored: list[int] = []

    def store(res: int) -> int:
        stored.append(res)
        ex.note_stored()
        return 2  # two cases a task

    executors.run_tasks(
        lambda i: 10 * i,
        ((i,) for i in range(n)),
        store,
        ex,
        window=window,
        desc="scripted study",
        total=2 * n + 4,
        initial=4,
        progress=True,
        finished="cases",
        stored_in=tmp_path,
    )
    ex.thread.join(PATIENCE)
    assert ex.failure is None, ex.failure
    # last submitted first: 2, then each newly submitted one, then the two left from the first window
    assert ex.finished == [20, 30, 40, 50, 60, 70, 10, 0]
    assert stored == ex.finished  # each stored when it came back, in that order, once
    assert ex.submitted == n
    assert ex.most_in_flight == window  # the window is filled, never exceeded
    err = capsys.readouterr().err
    assert "scripted study: 100%" in err and "20/20" in err  # 4 already done + 8 tasks x 2 cases


def test_the_window_defaults_to_twice_the_workers(tmp_path):
    """On a pool of 2 threads whose tasks wait until 4 are in flight (so none finishes before the window is full),
    a counting ``submit`` sees at most 4 (in flight: submitted and not done)."""
    release = threading.Event()

    class Counting(cf.ThreadPoolExecutor):
        def __init__(self, workers: int) -> None:
            super().__init__(workers)
            self.futures: list[cf.Future] = []
            self.peak = 0

        def submit(self, fn, /, *args, **kwargs):  # type: ignore[override]
            fut = super().submit(fn, *args, **kwargs)
            self.futures.append(fut)
            in_flight = sum(not f.done() for f in self.futures)
            self.peak = max(self.peak, in_flight)
            if in_flight >= 4:
                release.set()
            return fut

    def task(i: int) -> int:
        release.wait(PATIENCE)
        return i

    got: list[int] = []
    with Counting(2) as ex:
        executors.run_tasks(
            task, ((i,) for i in range(30)), lambda r: got.append(r) or 1, ex,
            desc="d", total=30, progress=False, finished="cases", stored_in=tmp_path,
        )  # fmt: skip
    assert sorted(got) == list(range(30))  # each once
    assert ex.peak == 4  # 2 x 2 workers


def test_a_worker_that_dies_is_one_line_naming_the_stored_work(tmp_path):
    where = tmp_path / "parts"
    with pytest.raises(DeltarodError) as info:
        executors.run_tasks(
            os._exit, [(3,)], lambda r: 1, workers=1,
            desc="d", total=1, progress=False, finished="batches", stored_in=where,
        )  # fmt: skip
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith("a worker process died (")
    assert f"the finished batches are stored in {where}: run the study again to resume" in msg


def test_a_task_error_on_a_given_executor_is_the_task_s_own():
    """In a process that never made a process pool (``concurrent.futures.process`` not imported: a thread pool or
    Dask's executor given), a task's exception comes out as it is, not as an AttributeError of the loop's
    ``except`` clause (what ``cf.process.BrokenProcessPool`` there gave). A fresh interpreter: this one has
    made process pools."""
    code = textwrap.dedent(
        """
        import concurrent.futures as cf, sys
        from pathlib import Path
        from deltarod.analysis.studies import executors
        def task(i):
            raise ValueError(f"case {i} failed")
        with cf.ThreadPoolExecutor(1) as ex:
            try:
                executors.run_tasks(task, [(7,)], lambda r: 1, ex, desc="d", total=1, progress=False,
                                    finished="cases", stored_in=Path("."))
            except ValueError as exc:
                print("ValueError:", exc)
        """
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ValueError: case 7 failed"


def test_the_own_pool_is_shut_down_when_store_fails_and_a_given_one_is_left_open(monkeypatch, tmp_path):
    shutdowns: list[tuple[bool, bool]] = []
    ran: list[int] = []

    class Recording(cf.ThreadPoolExecutor):
        def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
            shutdowns.append((wait, cancel_futures))
            super().shutdown(wait=wait, cancel_futures=cancel_futures)

    def failing_store(res: int) -> int:
        raise OSError(f"disk full storing {res}")

    def task(i: int) -> int:
        ran.append(i)
        return i

    monkeypatch.setattr(executors, "process_pool", lambda workers=None: Recording(workers))
    kw: dict[str, Any] = dict(desc="d", total=40, progress=False, finished="cases", stored_in=Path(tmp_path))
    with pytest.raises(OSError, match="disk full"):
        executors.run_tasks(task, ((i,) for i in range(40)), failing_store, workers=1, window=2, **kw)
    assert shutdowns == [(True, True)]
    assert len(ran) <= 3  # the window (2) and the one submitted before the failing store: the rest never ran
    given = Recording(1)
    with pytest.raises(OSError, match="disk full"):
        executors.run_tasks(task, ((i,) for i in range(40)), failing_store, given, window=2, **kw)
    assert shutdowns == [(True, True)]  # not the caller's
    assert given.submit(task, 99).result(PATIENCE) == 99
    given.shutdown()


def test_a_window_not_a_whole_number_is_refused(tmp_path):
    with cf.ThreadPoolExecutor(1) as ex, pytest.raises(DeltarodError, match=r"in flight must be a whole number >= 1, got 0"):
        executors.run_tasks(
            abs, [(1,)], lambda r: 1, ex, window=0,
            desc="d", total=1, progress=False, finished="cases", stored_in=tmp_path,
        )  # fmt: skip
