"""Motions longer than memory, computed in chunks: a trajectory file read a chunk of samples at a time
(:func:`deltarod.core.stream.open_table`, CSV or Parquet), each chunk's torques, joint motion or rod state computed
and written out before the next is read (:func:`deltarod.core.stream.writer`, into a temporary committed at the
end), so that memory is bounded by the chunk, not by the file.

Each chunk is computed with the last sample of the one before it in front (an overlap of one sample, dropped from
the output), so that the checks of consecutive samples (time steps) see every pair. Every model that says it is
``samplewise`` (each sample's result from that sample's motion alone: the reference, the paper's model, the
traditional model, MuJoCo) then gives, chunk by chunk, the whole file's results bit for bit
(tests/test_streaming.py); another model is given the whole trajectory at once. An error met in a chunk names
its sample in the whole file (:func:`deltarod.core.errors.shifted`); a sample out of the robot's reach names the
file's line, as for a file read whole (:func:`deltarod.robots.delta_rod.workspace.resolve`).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core import files, stream
from ..core.errors import DeltarodError, UnreachableError, placed, sample_of, shifted
from ..core.params import Params
from ..core.trajectories import Trajectory
from ..models import paper_model, registry
from ..robots.delta_rod import kinematics
from . import progress as bars


@dataclass(frozen=True)
class Piece:
    """A chunk of a motion: ``traj`` its samples (the overlap first), ``keep`` the slice of them that are this
    chunk's own, ``first`` the index in the whole motion of ``traj``'s first sample."""

    traj: Trajectory
    keep: slice
    first: int
    path: str = ""
    lines: np.ndarray | None = None

    def error(self, exc: DeltarodError) -> DeltarodError:
        """``exc``, met on this piece, with its sample counted in the whole motion and (read from a file: ``path``, each
        sample's file ``lines``) led by the file's line (or Parquet row) when it names a sample."""
        e = shifted(exc, self.first)
        k = sample_of(exc)
        if self.lines is None or k is None or not 0 <= k < len(self.lines):
            return e
        return placed(e, stream.place(self.path, self.lines[k]))


@dataclass(frozen=True)
class Source:
    """A motion as chunks: ``pieces()`` yields them in order, once; ``name``; ``rows``: its number of samples
    when known (a CSV file's is estimated once its first chunk is read), for progress bars; ``chunked``: read from a
    file in chunks (else one piece holding it all, and no bar)."""

    name: str
    pieces: Callable[[], Iterator[Piece]]
    rows: Callable[[], int | None]
    chunked: bool


def whole(traj: Trajectory) -> Source:
    """A motion held in memory, as one piece."""
    return Source(traj.name, lambda: iter([Piece(traj, slice(0, None), 0)]), lambda: len(traj), False)


def trajectory_file(path: str | Path, params: Params | None = None, rows: int = stream.CHUNK_ROWS) -> Source:
    """A trajectory file (CSV or Parquet: t, x, y, z, vx, vy, vz, ax, ay, az) read in chunks of ``rows``
    samples, each checked against the robot ``params`` as :func:`~deltarod.robots.delta_rod.workspace.resolve`
    checks a file read whole (an unreachable sample names the file's line). The header is checked now."""
    path = Path(path)
    reader = stream.open_table(path, files.TRAJECTORY_COLUMNS)
    if rows < 2:
        raise DeltarodError(f"a chunk needs at least 2 samples, got {rows}")

    def pieces() -> Iterator[Piece]:
        tail: tuple[np.ndarray, np.ndarray] | None = None  # the previous chunk's last sample and its line
        for chunk in reader.chunks(rows):
            c = chunk.columns
            data = np.column_stack([c[k] for k in files.TRAJECTORY_COLUMNS])
            lines = chunk.lines
            if tail is not None:
                data, lines = np.concatenate([tail[0], data]), np.concatenate([tail[1], lines])
            before = 0 if tail is None else 1
            tail = data[-1:], lines[-1:]
            traj = Trajectory(data[:, 0], data[:, 1:4], data[:, 4:7], data[:, 7:10], name=path.stem)
            first = chunk.start - before
            if params is not None:
                try:
                    kinematics.check_reach(params, traj.p, traj.t)
                except UnreachableError as exc:  # the file's line (as workspace.resolve names it)
                    raise placed(shifted(exc, first), stream.place(path, lines[exc.index])) from None
            yield Piece(traj, slice(before, None), first, str(path), lines)

    return Source(path.stem, pieces, lambda: reader.rows, True)


Table = tuple[list[str], np.ndarray]


def each(
    source: Source, compute: Callable[[Trajectory], list[Table]], outputs: list[str | Path], what: str, progress: bool = True
) -> int:
    """Compute every piece of ``source`` (``compute(traj)`` -> one (header, (n, K) table) per output) and write each
    table's own rows (the overlap dropped) to its output file (CSV or Parquet by its suffix; all of them or none,
    :func:`~deltarod.core.output.output_set`); returns the number of samples. An error met in a piece names its
    sample in the whole motion. A file read in chunks shows a progress bar labelled with its name and ``what``
    (:class:`deltarod.analysis.progress.Bar`; none when ``progress`` is false)."""
    n = 0
    with contextlib.ExitStack() as stack:
        stack.enter_context(files.output_set())
        bar = stack.enter_context(bars.Bar(f"{source.name}: {what}", source.rows, progress and source.chunked))
        writers: list[stream.Writer] = []
        for pc in source.pieces():
            try:
                tables = compute(pc.traj)
            except DeltarodError as exc:
                raise pc.error(exc) from None
            if not writers:  # opened on the first chunk, with the headers it gives
                writers = [stack.enter_context(stream.writer(path, header)) for path, (header, _) in zip(outputs, tables)]
            for w, (_, table) in zip(writers, tables):
                w.write(table[pc.keep])
            k = len(pc.traj) - (pc.keep.start or 0)
            n += k
            bar.update(k)
    return n


def gathered(source: Source) -> Trajectory:
    """The whole motion of ``source`` in memory (for a model that needs it all at once)."""
    parts = [(pc.traj.t[pc.keep], pc.traj.p[pc.keep], pc.traj.v[pc.keep], pc.traj.a[pc.keep]) for pc in source.pieces()]
    t, p, v, a = (np.concatenate([x[k] for x in parts]) for k in range(4))
    return Trajectory(t, p, v, a, name=source.name)


# ------------------------------------------------------------------------------------------ what is computed
def write_torques(
    model: str,
    params: Params,
    source: Source,
    out: str | Path,
    terms_out: str | Path | None = None,
    fix: str | None = None,
    progress: bool = True,
) -> int:
    """The ``model``'s torques (t, tau1..3) along ``source`` into ``out``, and its terms into ``terms_out`` (both
    files or neither); returns the number of samples. ``progress``: a bar for a long file (:func:`each`)."""
    m = registry.get(model)
    if fix and not m.switches:
        raise DeltarodError(f"--fix applies to --model {', '.join(x.name for x in registry.for_delta() if x.switches)} only")
    if not m.samplewise and source.chunked:
        source = whole(gathered(source))
    tau_header = list(files.TORQUE_COLUMNS)

    def compute(tr: Trajectory) -> list[Table]:
        if terms_out is None and not fix:
            return [(tau_header, np.column_stack([tr.t, m.total(params, tr)]))]
        terms = m.compute(params, tr, fix)
        tables = [(tau_header, np.column_stack([tr.t, terms.total]))]
        return tables + ([(terms.header, terms.table())] if terms_out is not None else [])

    return each(source, compute, [out] + ([terms_out] if terms_out is not None else []), f"torques ({m.name})", progress)


def write_joints(params: Params, source: Source, out: str | Path, progress: bool = True) -> int:
    """The joint motion (t, theta1..3, dtheta1..3, ddtheta1..3) along ``source`` into ``out``; ``progress``: a bar
    for a long file (:func:`each`)."""

    def compute(tr: Trajectory) -> list[Table]:
        jm = kinematics.trajectory_joints(params, tr)
        return [(list(files.JOINT_COLUMNS), np.column_stack([tr.t, jm.theta, jm.dtheta, jm.ddtheta]))]

    return each(source, compute, [out], "joints", progress)


#: The columns of the rod's state file (``deltarod rod``).
ROD_COLUMNS = (
    ["t"]
    + [f"{s}_{d}{v}" for s in ("s1", "s2") for d in ("", "d", "dd") for v in ("l", "theta", "phi")]
    + ["xi_l", "xi_theta", "xi_phi", "Fx", "Fy", "Fz"]
)


def write_rod(params: Params, source: Source, out: str | Path, fix: str | None = None, progress: bool = True) -> int:
    """The rod's axis variables in systems 1 and 2, their rates and accelerations, xi and F (eqs. 3-33) along
    ``source`` into ``out`` (:data:`ROD_COLUMNS`); ``progress``: a bar for a long file (:func:`each`)."""
    switches = paper_model.parse_fix(fix or "")

    def compute(tr: Trajectory) -> list[Table]:
        rs = paper_model.rod_state(params, tr, switches)
        cols = [tr.t, rs.phi1, rs.dphi1, rs.ddphi1, rs.phi2, rs.dphi2, rs.ddphi2, rs.xi, rs.F]
        return [(ROD_COLUMNS, np.column_stack(cols))]

    return each(source, compute, [out], "rod", progress)
