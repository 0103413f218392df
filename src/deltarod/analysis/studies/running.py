"""Running a study: its cases not stored yet computed on an executor, in batches (a bounded number in flight:
:func:`~deltarod.analysis.studies.executors.run_tasks`), each stored as it comes back (an interrupted run loses
none; a re-run skips them), then all read back."""

from __future__ import annotations

import concurrent.futures as cf
import uuid
import warnings
from dataclasses import dataclass
from pathlib import Path

from ...core import files
from ...core.errors import DeltarodError, shown
from .cases import _run_batch, code_hash
from .executors import run_size, run_tasks
from .kinds import Study
from .store import Collected, _store, collect, pending


@dataclass(frozen=True)
class Computed:
    """What :func:`compute` did: every case read back (``collected``), and how many were ``computed`` now or
    ``reused`` (stored by an earlier run of this code)."""

    collected: Collected
    computed: int
    reused: int


def compute(
    study: Study,
    out: str | Path,
    executor: cf.Executor | None = None,
    *,
    workers: int | None = None,
    batch: int | None = None,
    progress: bool = True,
) -> Computed:
    """Compute the cases of ``study`` not stored yet in directory ``out`` (on ``executor``, or on a local
    process pool of ``workers`` processes, default every core), ``batch`` cases per task (default: enough tasks
    to keep every worker busy, at most 8 cases each), storing each as it finishes; then read them all back.
    A tqdm bar on stderr shows cases done and the rate unless ``progress`` is false. The study's report
    (table, figures, summary) is written by :func:`deltarod.reporting.study_report.run`."""
    out = Path(out)
    files.claim_dir(out, "cases")  # refuses a folder of foreign files; cases/ is deltarod's cache, kept across runs
    files.remove_stale_temporaries(out / "cases")  # left by a run killed while writing
    todo = pending(study, out)
    n_unique = len({c.key for c in study.cases})
    reused = n_unique - len(todo)
    run_id = uuid.uuid4().hex[:12]
    code = code_hash()
    by_key = {c.key: c for c in todo}
    foreign = 0  # cases computed by workers running other code than this process

    def store(results: list[dict]) -> int:
        """Store a finished task's cases; how many."""
        nonlocal foreign
        for res in results:
            if res.get("code") != code:
                foreign += 1
            _store(out, by_key[res["key"]], res, run_id)
        return len(results)

    if todo:
        size = run_size(executor, workers)
        if batch is None:
            batch = max(1, min(8, len(todo) // (4 * size)))
        if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
            raise DeltarodError(f"batch must be a whole number >= 1, got {shown(batch)}")
        run_tasks(
            _run_batch,
            (([c.to_dict() for c in todo[i : i + batch]],) for i in range(0, len(todo), batch)),
            store,
            executor,
            workers=workers,
            desc=f"{study.kind} study",
            total=n_unique,
            initial=reused,
            progress=progress,
            finished="cases",
            stored_in=out / "cases",
        )
    if foreign:
        warnings.warn(
            f"{foreign} case(s) were computed by workers running other deltarod code than this process; "
            "they will be computed again on the next run",
            stacklevel=2,
        )
    col = collect(study, out)
    return Computed(col, len(todo), reused)
