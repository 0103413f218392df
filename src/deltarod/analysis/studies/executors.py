"""Where a study's cases run: a local process pool (one thread per process), or Dask's distributed scheduler; and
:func:`run_tasks`, the one loop that runs a study's tasks there and stores each result as it comes back."""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import itertools
import multiprocessing as mp
import os
import select
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import forkserver
from pathlib import Path
from typing import Any, TypeVar

from tqdm import tqdm

from ...core import optional, signals
from ...core.errors import DeltarodError, shown


@contextlib.contextmanager
def open_executor(kind: str = "process", workers: int | None = None, scheduler: str | None = None) -> Iterator[cf.Executor]:
    """An executor for :func:`~deltarod.analysis.studies.running.compute`: ``process`` (a local process pool,
    every core by default, or ``workers``), or ``dask`` (Dask's distributed scheduler at ``scheduler``, e.g.
    ``tcp://host:8786``; without an address a local Dask cluster of ``workers`` processes). Dask is optional:
    ``pip install 'deltarod[distributed]'``."""
    _check_workers(workers)
    if kind == "process":
        if scheduler:
            raise DeltarodError("a scheduler address is for the dask executor, not the process pool")
        ex = process_pool(workers)
        try:
            yield ex
        except BaseException:
            stop_pool(ex)
            raise
        else:
            ex.shutdown(wait=True, cancel_futures=True)
        return
    if kind != "dask":
        raise DeltarodError(f"unknown executor {kind!r}; expected process or dask")
    distributed = optional.require("dask.distributed", "the dask executor (Dask's distributed scheduler)")
    Client, LocalCluster = distributed.Client, distributed.LocalCluster
    with contextlib.ExitStack() as stack:
        if scheduler:
            try:
                client = stack.enter_context(Client(scheduler, timeout="20s"))
            except (OSError, TimeoutError) as exc:
                raise DeltarodError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        else:
            cluster = stack.enter_context(
                LocalCluster(n_workers=workers or _cores(), threads_per_worker=1, processes=True, dashboard_address=None)
            )
            client = stack.enter_context(Client(cluster))
        yield client.get_executor()


def _check_workers(workers: int | None) -> None:
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise DeltarodError(f"workers must be a whole number >= 1, got {shown(workers)}")


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def process_pool(workers: int | None = None) -> cf.ProcessPoolExecutor:
    """A local process pool of ``workers`` processes (default: every core). Workers start from a fork server
    that has imported deltarod once (not from a fork of a process that may hold OpenMP threads). A worker ignores
    SIGINT (Ctrl-C reaches the whole process group; this process stops the pool: :func:`stop_pool`) and ends
    itself when this process has ended (:func:`_worker_start`)."""
    _check_workers(workers)
    with _environ(_ONE_THREAD):  # inherited by the fork server, hence by every worker
        ctx: mp.context.BaseContext
        try:
            ctx = mp.get_context("forkserver")
            ctx.set_forkserver_preload(["deltarod.analysis.studies"])
            forkserver.ensure_running()
        except ValueError:  # pragma: no cover - no fork server on this platform
            ctx = mp.get_context("spawn")
        return cf.ProcessPoolExecutor(
            max_workers=workers or _cores(), mp_context=ctx, initializer=_worker_start, initargs=(os.getpid(),)
        )


def _worker_start(owner: int) -> None:
    """Pool initializer: ignore SIGINT, and on Linux end this worker as soon as process ``owner`` (the one that
    made the pool) has ended, even by SIGKILL. The worker's parent is the fork server, which lives as long as a
    worker does, so PR_SET_PDEATHSIG would never fire: a daemon thread waits on a pidfd of ``owner`` instead."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        fd = os.pidfd_open(owner)
    except (AttributeError, OSError):  # not Linux >= 5.3, or ``owner`` is gone already
        if not _alive(owner):
            os._exit(1)
        return
    threading.Thread(target=_end_with, args=(fd,), name="deltarod-owner-watch", daemon=True).start()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def _end_with(fd: int) -> None:
    """Block until the process of pidfd ``fd`` ends, then end this one (nothing of a worker's is worth keeping)."""
    select.select([fd], [], [])
    os._exit(1)


#: How long :func:`stop_pool` waits for a terminated worker before killing it (s): SIGTERM ends a worker at once.
STOP_PATIENCE = 5.0


def stop_pool(ex: cf.Executor) -> None:
    """Stop ``ex`` now, on an interrupt or an error: the tasks not started are cancelled, a process pool's workers
    are terminated (their tasks' results would not be stored; waiting for them kept a stopped run alive until
    they finished) and the pool shut down. Stop signals are held back meanwhile, then acted on (a second Ctrl-C
    cannot cut the shutdown in two and leave a pool's thread for the interpreter's exit to wait on forever)."""
    with signals.deferred():
        procs = list((getattr(ex, "_processes", None) or {}).values())
        if not procs:
            ex.shutdown(wait=True, cancel_futures=True)
            return
        ex.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            with contextlib.suppress(Exception):
                p.terminate()
        for p in procs:
            with contextlib.suppress(Exception):
                p.join(STOP_PATIENCE)
                if p.is_alive():
                    p.kill()
                    p.join(STOP_PATIENCE)
        ex.shutdown(wait=True, cancel_futures=True)


#: One BLAS / OpenMP thread per worker process: the study runs one case per core already, and a second
#: thread per process (numpy's OpenBLAS spins) made a 2-core run four times slower.
_ONE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@contextlib.contextmanager
def _environ(values: Mapping[str, str]) -> Iterator[None]:
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _executor_size(ex: cf.Executor) -> int:
    n = getattr(ex, "_max_workers", None)
    if n:
        return int(n)
    client = getattr(ex, "_client", None)
    if client is not None:
        with contextlib.suppress(Exception):
            return max(1, sum(client.nthreads().values()))
    return _cores()


def run_size(executor: cf.Executor | None, workers: int | None = None) -> int:
    """How many tasks run at once on ``executor``, or (None) on the local pool of ``workers`` processes (default
    every core) that :func:`run_tasks` opens; ``workers`` is checked."""
    if executor is not None:
        return _executor_size(executor)
    _check_workers(workers)
    return workers or _cores()


R = TypeVar("R")


def run_tasks(
    task: Callable[..., R],
    args: Iterable[tuple[Any, ...]],
    store: Callable[[R], int],
    executor: cf.Executor | None = None,
    *,
    workers: int | None = None,
    window: int | None = None,
    desc: str,
    total: int,
    initial: int = 0,
    unit: str = "case",
    progress: bool = True,
    finished: str,
    stored_in: Path,
) -> None:
    """Run ``task(*a)`` for each ``a`` of ``args`` on ``executor`` (or on a local process pool of ``workers``
    processes, shut down at the end), at most ``window`` tasks in flight at once (default: twice the executor's
    workers; ``args`` is read only as tasks are submitted, so memory does not grow with the study), and call
    ``store(result)`` on each result as it comes back, in any order; ``store`` returns how many ``unit`` the
    result completes. A tqdm bar on stderr (``desc``, ``total``, starting at ``initial``; hidden unless
    ``progress``) counts them. A worker process that dies is a one-line :class:`DeltarodError` saying that the
    ``finished`` results (e.g. ``cases``) are stored in ``stored_in``, and to run again to resume. On any exit
    the tasks not finished are cancelled; on an interrupt or an error the loop's own pool is stopped at once
    (:func:`stop_pool`)."""
    if window is not None and (isinstance(window, bool) or not isinstance(window, int) or window < 1):
        raise DeltarodError(f"the tasks in flight must be a whole number >= 1, got {shown(window)}")
    own = executor is None
    ex = process_pool(workers) if executor is None else executor
    running: set[cf.Future[R]] = set()
    finished_ok = False
    try:
        with tqdm(
            total=total,
            initial=initial,
            desc=desc,
            unit=unit,
            disable=not progress,
            file=sys.stderr,
            smoothing=0.05,
            dynamic_ncols=True,
        ) as bar:
            queue = iter(args)
            running.update(ex.submit(task, *a) for a in itertools.islice(queue, window or 2 * _executor_size(ex)))
            while running:
                done, running = cf.wait(running, return_when=cf.FIRST_COMPLETED)
                for fut in done:
                    try:
                        res = fut.result()
                    except BrokenProcessPool as exc:  # imported: cf.process is there only once a process pool was made
                        raise DeltarodError(
                            f"a worker process died ({exc}); the finished {finished} are stored in {stored_in}: "
                            "run the study again to resume"
                        ) from None
                    for a in itertools.islice(queue, 1):  # the next task first: the workers are not kept waiting
                        running.add(ex.submit(task, *a))
                    bar.update(store(res))
        finished_ok = True
    finally:
        for f in running:
            f.cancel()
        if own:
            if finished_ok:
                ex.shutdown(wait=True, cancel_futures=True)
            else:
                stop_pool(ex)
