"""Model error studies: the paper's model against the reference over many cases at once.

A validation report answers for one trajectory; a study answers over the workspace, over speed, or over the
parameters (three kinds, below), or under parameter uncertainty (:mod:`~deltarod.analysis.studies.uncertainty`:
thousands of random parameter sets, streamed to a table written in parts). The three kinds:

``workspace``
    A grid of platform positions (x, y, z ranges, m). At each grid point ``(x, y, z)`` the platform makes the
    gate shape scaled to a short move: from ``(x - w/2, y, z)`` up ``h`` to ``(x - w/2, y, z + h)``, across
    ``w`` in x to ``(x + w/2, y, z + h)``, and down to ``(x + w/2, y, z)``, in 0.1 s, 0.4 s, 0.1 s (601
    samples at 1 kHz). The grid point is the middle of the move's base line; defaults ``w = 0.1 m`` (width),
    ``h = 0.025 m`` (height, the standard gate's). Points where some sample is out of reach (a leg, a
    singular leg, or the telescopic rod) are kept, with status ``unreachable`` and the library's message.
``speed``
    A standard trajectory run at other speeds: time-scale factors ``f`` (``f > 1`` slower, as in
    :meth:`~deltarod.core.trajectories.Trajectory.time_scaled`), speed ``s = 1/f``. Every segment must stay a
    whole number of ms long (``f x duration``), so that the motion is exactly ``traj.time_scaled(f)``. The
    motion is evaluated at the *same path points* at every speed: the instants ``f t_k`` that correspond to
    the base trajectory's 1 kHz samples ``t_k`` (position unchanged, velocity ``/ f``, acceleration
    ``/ f^2``), so rows compare like with like: gravity parts do not change, inertial parts scale exactly
    with ``s^2`` (``f = 1`` is the trajectory's own 1 kHz sampling).
``sweep``
    One or two parameters (any :class:`~deltarod.core.params.Params` key but ``alpha_deg``) varied over
    ``NAME=START:STOP:COUNT`` on a standard trajectory (the gate by default). Every value is validated when the
    study is built: an invalid one raises :class:`~deltarod.core.errors.DeltarodError` before any case runs.

Each case computes the reference's torque terms and the paper model's at every rung of the ladder
(:func:`deltarod.analysis.compare.ladder_rungs`), and keeps per rung, specification term (and ``total``) and leg: the reference's
peak, the model's peak, the error's peak and RMS (all N·m; error = model - reference).

Execution: a study is a tuple of independent :class:`Case` objects (frozen, JSON-serialisable, ``key`` = hash
of their JSON). :func:`compute` sends them in batches to a :class:`concurrent.futures.Executor` (a local process
pool by default, or Dask's ``Client(address).get_executor()``), stores each finished case atomically as
``OUT/cases/<key>.json`` as soon as it comes back (so an interrupted run loses none of them, and a re-run
skips them), then reads them all back; :func:`deltarod.reporting.study_report.run` does that and assembles
the tidy table ``OUT/results.parquet`` (``results.csv`` without pyarrow), the figures ``OUT/figures/*.png``
and ``OUT/summary.md``.

The package, by what each module does: :mod:`~deltarod.analysis.studies.kinds` (the kinds, their axes and
the :class:`Study`), :mod:`~deltarod.analysis.studies.cases` (a case, its computation and result, the code
hash), :mod:`~deltarod.analysis.studies.executors` (process pool, Dask, and the one loop that runs a study's
tasks there), :mod:`~deltarod.analysis.studies.store` (the stored cases, read back),
:mod:`~deltarod.analysis.studies.table` (the tidy table), :mod:`~deltarod.analysis.studies.running` (computing a
study). Its public names are imported from here.
"""

from .cases import CASE_SCHEMA, NUMERIC_MODULES, RESULT_TERMS, RUNG_LABELS, RUNGS, STATUSES, Case, CaseResult, code_hash, run_case
from .executors import open_executor, process_pool
from .kinds import (
    CASE_BYTES,
    DEFAULT_FACTORS,
    DEFAULT_HEIGHT,
    DEFAULT_WIDTH,
    DEFAULT_X,
    DEFAULT_Y,
    DEFAULT_Z,
    KINDS,
    MOVE_MS,
    SCHEMA,
    SWEEPABLE,
    Axis,
    Study,
    parse_axis,
    parse_param_axis,
    speed,
    sweep,
    workspace,
)
from .running import Computed, compute
from .store import Collected, collect, load_study, pending, stored_cases
from .table import Table, read_table

__all__ = [
    "CASE_BYTES",
    "CASE_SCHEMA",
    "DEFAULT_FACTORS",
    "DEFAULT_HEIGHT",
    "DEFAULT_WIDTH",
    "DEFAULT_X",
    "DEFAULT_Y",
    "DEFAULT_Z",
    "KINDS",
    "MOVE_MS",
    "NUMERIC_MODULES",
    "RESULT_TERMS",
    "RUNGS",
    "RUNG_LABELS",
    "SCHEMA",
    "STATUSES",
    "SWEEPABLE",
    "Axis",
    "Case",
    "CaseResult",
    "Collected",
    "Computed",
    "Study",
    "Table",
    "code_hash",
    "collect",
    "compute",
    "load_study",
    "open_executor",
    "parse_axis",
    "parse_param_axis",
    "pending",
    "process_pool",
    "read_table",
    "run_case",
    "speed",
    "stored_cases",
    "sweep",
    "workspace",
]
