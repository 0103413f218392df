"""Where a study's cases run: a local process pool (one thread per process), or Dask's distributed scheduler."""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing as mp
import os
from collections.abc import Iterator, Mapping
from multiprocessing import forkserver

from ...core import optional
from ...core.errors import DeltarodError, shown


@contextlib.contextmanager
def open_executor(kind: str = "process", workers: int | None = None, scheduler: str | None = None) -> Iterator[cf.Executor]:
    """An executor for :func:`~deltarod.analysis.studies.running.compute`: ``process`` (a local process pool,
    every core by default, or ``workers``), or ``dask`` (Dask's distributed scheduler at ``scheduler``, e.g.
    ``tcp://host:8786``; without an address a local Dask cluster of ``workers`` processes). Dask is optional:
    ``pip install 'deltarod[distributed]'``."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise DeltarodError(f"workers must be a whole number >= 1, got {shown(workers)}")
    if kind == "process":
        if scheduler:
            raise DeltarodError("a scheduler address is for the dask executor, not the process pool")
        ex = process_pool(workers)
        try:
            yield ex
        finally:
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


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def process_pool(workers: int | None = None) -> cf.ProcessPoolExecutor:
    """A local process pool of ``workers`` processes (default: every core). Workers start from a fork server
    that has imported deltarod once (not from a fork of a process that may hold OpenMP threads)."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise DeltarodError(f"workers must be a whole number >= 1, got {shown(workers)}")
    with _environ(_ONE_THREAD):  # inherited by the fork server, hence by every worker
        ctx: mp.context.BaseContext
        try:
            ctx = mp.get_context("forkserver")
            ctx.set_forkserver_preload(["deltarod.analysis.studies"])
            forkserver.ensure_running()
        except ValueError:  # pragma: no cover - no fork server on this platform
            ctx = mp.get_context("spawn")
        return cf.ProcessPoolExecutor(max_workers=workers or _cores(), mp_context=ctx)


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
