"""Identification from measurements too long to hold (hours of a robot's log): each measurement read a chunk at a
time (a measurement file, CSV or Parquet, or a joint log recovered as ``validate --measured`` recovers one,
:mod:`deltarod.analysis.measured_stream`), each chunk's regressor and torques compressed into the R factor of the
stacked system (:class:`~deltarod.analysis.identification.fitting.Compressed`), and the fit made on it
(:func:`~deltarod.analysis.identification.fitting.least_squares` with ``rows``): the same steps, base parameters,
estimates and standard deviations as :func:`~deltarod.analysis.identification.steps.identify` on the whole
measurement, to round-off amplified by the fit's conditioning (tests/test_streaming.py). Memory is bounded by the
chunk; the report's figures get every k-th sample (:data:`FIGURE_SAMPLES` at most). Each pass over a long file shows
a progress bar on a terminal (:mod:`deltarod.analysis.progress`): a joint log's time stamps, then each step's
regressor and the verification. An error met in a chunk (its angles out of reach, its time stamps, a motion or a
result the models refuse) names the file, the line (a Parquet file's row) and the sample in the whole file, as the
file read whole does (:meth:`~deltarod.analysis.identification.measurements.Measurement.naming_errors`;
tests/test_identify_errors.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...core import stream
from ...core.errors import DeltarodError, shifted
from ...core.params import Params
from ...models import paper_model
from .. import filters, logs
from .. import measured_stream as MS
from .. import progress as bars
from .fitting import Compressed, joint_covariance, least_squares
from .measurements import MEASUREMENT_COLUMNS, Measurement, check_reach, warn_widened
from .regressors import Regressor, regressor
from .steps import Identification, Step, Verification, propagated, record, rod_system, start

#: At most this many samples of each step's data are kept for the report's figures (every k-th one).
FIGURE_SAMPLES = 20_000


@dataclass(frozen=True)
class Source:
    """A measurement as chunks: ``chunks()`` yields :class:`Measurement` objects of consecutive samples (each at least
    two), ``name`` the measurement's, ``samples`` its number of samples (an estimate for a file: for the figures'
    every k-th sample), ``info`` as a whole measurement's; ``rows()`` the samples the chunks hold, for a progress
    bar (a CSV file's estimated once its first chunk is read, :attr:`deltarod.core.stream.Reader.rows`), and
    ``progress`` whether a long one shows it."""

    name: str
    chunks: Callable[[], Iterator[Measurement]]
    samples: int
    info: dict
    rows: Callable[[], int | None] = bars.unknown
    progress: bool = False


def whole(m: Measurement) -> Source:
    """A measurement held in memory, as one chunk (no progress bar)."""
    return Source(m.name, lambda: iter([m]), len(m), m.info)


def measurement_file(
    path: str | Path, params: Params | None = None, rows: int = stream.CHUNK_ROWS, progress: bool = True
) -> Source:
    """A measurement file (:data:`MEASUREMENT_COLUMNS`, CSV or Parquet) read in chunks; its columns checked now.
    Each chunk is checked as :func:`~deltarod.analysis.identification.measurements.read_measurement` checks the whole
    file: its time stamps (across the chunks too) and, with ``params``, the robot's reach; every error names the file,
    the line and the sample in the whole file. ``progress``: a bar over each pass of a long one."""
    path = Path(path)
    reader = stream.open_table(path, MEASUREMENT_COLUMNS)
    total = reader.rows if reader.rows is not None else max(1, path.stat().st_size // 200)
    reader.close()
    read = [reader]  # the reader of the pass begun last (its estimate of the rows, for the bar)

    def chunks() -> Iterator[Measurement]:
        read[0] = stream.open_table(path, MEASUREMENT_COLUMNS)
        before: float | None = None  # the previous chunk's last time
        for c in _at_least_two(read[0].chunks(rows)):
            logs.check_stamps(path, c.columns["t"], c.lines, before)
            before = float(c.columns["t"][-1])
            th, dth, ddth, tau = (
                np.column_stack([c.columns[f"{k}{i}"] for i in (1, 2, 3)]) for k in ("theta", "dtheta", "ddtheta", "tau")
            )
            try:
                m = Measurement(c.columns["t"], th, dth, ddth, tau, path.stem, source=str(path), lines=c.lines, first=c.start)
            except DeltarodError as exc:
                raise DeltarodError(f"{path}: {shifted(exc, c.start)}") from None
            if params is not None:
                check_reach(params, m)
            yield m

    return Source(path.stem, chunks, total, {}, lambda: read[0].rows, progress)


def _at_least_two(parts: Iterable[stream.Chunk]) -> Iterator[stream.Chunk]:
    """The chunks, a last one of a single row joined to the one before it."""
    prev = None
    for c in parts:
        if prev is not None and len(c) < 2:
            cols = {k: np.concatenate([prev.columns[k], c.columns[k]]) for k in prev.columns}
            prev = stream.Chunk(prev.start, cols, np.concatenate([prev.lines, c.lines]))
            continue
        if prev is not None:
            yield prev
        prev = c
    if prev is not None:
        yield prev


def joint_log(
    path: str | Path,
    params: Params,
    window: float = 0.025,
    order: int = 5,
    deg: bool = False,
    torque_constants: tuple[float, float, float] | None = None,
    rows: int = stream.CHUNK_ROWS,
    progress: bool = True,
) -> Source:
    """A joint log read in chunks as :func:`~deltarod.analysis.identification.measurements.read_measurement` reads one
    whole: the robot's reach checked, the rates and accelerations from the Savitzky-Golay filter (each chunk with
    half a window of its neighbours), the first and last half-window dropped. Its time stamps are read now (a pass
    over the log). Raises :class:`~deltarod.analysis.measured_stream.NotUniform` for a log that needs resampling
    (read it whole). ``progress``: a bar over each pass of a long log."""
    log = MS.LogFile(path, deg, torque_constants, rows, progress)
    sc = MS.scan(log)
    if not sc.has_tau:
        raise DeltarodError(
            f"{path}: identification needs the motor torques: columns tau1..3 (or current1..3 with torque constants)"
        )
    if not sc.uniform:
        raise MS.NotUniform(f"{path}: not uniformly sampled (it is resampled onto a grid, whole)")
    N = sc.t.shape[0]
    dt = sc.sampling.step  # uniform: the mean step
    sg = filters.SavitzkyGolay(window, order)
    n = sg.samples(dt)
    if N < n:
        raise DeltarodError(f"the log is too short ({N} samples) for a {window:g} s smoothing window")
    kf = (n - 1) // 2  # the filter's half-window (its context)
    k = sg.samples(dt) // 2  # the samples dropped at each end (as the whole log's reader)
    warn_widened(path, sg, dt)
    name = Path(path).stem

    def chunks() -> Iterator[Measurement]:
        for r, own in MS.windows(log, kf):
            part = logs.JointLog(r.t[own], r.theta[own], None, None, str(log.path), r.lines[own])
            try:
                logs.check_reach(params, part)
            except DeltarodError as exc:
                raise shifted(exc, r.start + own.start) from None
            _, rate, accel = filters.savgol(r.theta, dt, window, order)
            lo, hi = max(own.start, k - r.start), min(own.stop, N - k - r.start)
            if hi - lo >= 2:
                s = slice(lo, hi)
                yield Measurement(
                    r.t[s], r.theta[s], rate[s], accel[s], r.tau[s], name,  # type: ignore[index]
                    source=str(log.path), lines=r.lines[s], first=r.start + lo,
                )  # fmt: skip

    info = {"from_log": True, "window_s": window, "order": order, "trimmed_samples_per_end": k, "resampled": False}
    return Source(name, chunks, N - 2 * k, info, lambda: N - 2 * k, progress)


def source(
    path: str | Path,
    params: Params,
    window: float,
    order: int,
    deg: bool,
    torque_constants,
    rows: int = stream.CHUNK_ROWS,
    progress: bool = True,
) -> Source:
    """A measurement file or a joint log (told apart as :func:`read_measurement` does: a file with ``ddtheta``
    columns is a measurement), in chunks; ``progress``: a bar over each pass of a long one."""
    if MS.LogFile(path).header.has & {"ddtheta1", "ddtheta2", "ddtheta3"}:
        return measurement_file(path, params, rows, progress)
    return joint_log(path, params, window, order, deg, torque_constants, rows, progress)


# ------------------------------------------------------------------------------------------------- the fit
def _every(n: int) -> int:
    return max(1, math.ceil(n / FIGURE_SAMPLES))


@dataclass
class _Kept:
    """The figures' data of a step: every ``step``-th sample's regressor and torques."""

    step: int
    t: list[np.ndarray]
    columns: list[np.ndarray]
    tau: list[np.ndarray]

    def add(self, Y: Regressor, tau: np.ndarray, first: int) -> None:
        pick = (first + np.arange(len(Y.t))) % self.step == 0
        self.t.append(Y.t[pick])
        self.columns.append(Y.columns[pick])
        self.tau.append(tau[pick])

    def data(self, names, fix) -> tuple[Regressor, np.ndarray]:
        return Regressor(np.concatenate(self.t), tuple(names), np.concatenate(self.columns), fix), np.concatenate(self.tau)


def _bar(src: Source, what: str) -> bars.Bar:
    """The progress bar of a pass over ``src`` (``what`` it computes)."""
    return bars.Bar(f"{src.name}: {what}", src.rows, src.progress)


def _system(src: Source, base: Params, fix, names, kept: _Kept, build: Callable, what: str) -> Compressed:
    """Pass over ``src``: each chunk's rows ``build(m, traj, Y)`` (r, q) compressed; ``what``: the bar's label."""
    c = Compressed()
    first = 0
    with _bar(src, what) as bar:
        for m in src.chunks():
            with m.naming_errors():
                traj = m.trajectory(base)
                Y = regressor(base, traj, fix, names)
                c.add(build(m, traj, Y))
            kept.add(Y, m.tau, first)
            first += len(m)
            bar.update(len(m))
    return c


def identify(
    measured: Source,
    base: Params,
    fix: Iterable[str] | str = frozenset(),
    *,
    without_rod: Source | None = None,
    rod: bool = True,
    rod_space: str = "torque",
) -> Identification:
    """:func:`deltarod.analysis.identification.steps.identify` on measurements read in chunks (see the module)."""
    fix = paper_model.as_fix(fix)
    all_names, delta_names, rod_names, prior, values, std = start(base, fix, rod_space)
    steps: list[Step] = []
    data = []
    put = lambda fit: record(values, std, fit)  # noqa: E731

    def fit_of(c: Compressed, cols: slice, b: int, names):
        assert c.matrix is not None
        return least_squares(c.matrix[:, cols], c.matrix[:, b], names, prior, rows=c.rows)

    torque_rows = lambda m, traj, Y: np.column_stack([Y.matrix, m.tau.reshape(-1)])  # noqa: E731
    if without_rod is None:
        if rod_space != "torque":
            raise DeltarodError("the xi-space of eq. (44) needs the two-step identification (a measurement without the rod)")
        names = all_names if rod else delta_names
        kept = _Kept(_every(measured.samples), [], [], [])
        c = _system(measured, base, fix, names, kept, torque_rows, "regressor")
        fit = fit_of(c, slice(0, len(names)), len(names), names)
        put(fit)
        label = "all parameters at once (with the rod)" if rod else "step 1: the Delta without its rod (eqs. 41-43)"
        steps.append(Step(label, measured.name, names, fit, samples=c.rows // 3))
        data.append(kept.data(names, fix))
        cov = joint_covariance(all_names, fit)
    else:
        if not rod:
            raise DeltarodError("rod=False means the measurement has no rod: there is no second step")
        kept1 = _Kept(_every(without_rod.samples), [], [], [])
        c1 = _system(without_rod, base, fix, delta_names, kept1, torque_rows, "regressor, step 1")
        fit1 = fit_of(c1, slice(0, len(delta_names)), len(delta_names), delta_names)
        put(fit1)
        steps.append(
            Step("step 1: the Delta without its rod (eqs. 41-43)", without_rod.name, delta_names, fit1, samples=c1.rows // 3)
        )
        data.append(kept1.data(delta_names, fix))
        nr = len(rod_names)

        def step2(m: Measurement, traj, Yall: Regressor) -> np.ndarray:
            A, b, Yd_proj = rod_system(base, traj, fix, m.tau, Yall, fit1, rod_names, rod_space)
            return np.column_stack([A, b, Yd_proj])  # the rod's columns, the residual, step 1's columns

        kept2 = _Kept(_every(measured.samples), [], [], [])
        c2 = _system(measured, base, fix, all_names, kept2, step2, "regressor, step 2")
        # step 1's uncertainty propagated on the compressed system (R of [A, b, Yd_proj])
        assert c2.matrix is not None
        fit2, cov = propagated(
            all_names, fit1, fit_of(c2, slice(0, nr), nr, rod_names), c2.matrix[:, :nr], c2.matrix[:, nr + 1 :]
        )
        put(fit2)
        steps.append(
            Step("step 2: the telescopic rod (eqs. 44-45)", measured.name, rod_names, fit2, space=rod_space, samples=c2.rows // 3)
        )
        data.append(kept2.data(all_names, fix))
    identified = tuple(k for s in steps for k, ok in zip(s.fit.names, s.fit.identifiable) if ok)
    return Identification(fix, base, all_names, values, std, tuple(steps), identified, tuple(data), cov)


def verify(ident: Identification, measurement: Source) -> Verification:
    """:func:`deltarod.analysis.identification.steps.verify` on a measurement read in chunks: its numbers (RMS, peak
    error, peak torque) from every sample, its series every k-th sample."""
    every = _every(measurement.samples)
    sq, mx, pk, n = np.zeros(3), np.zeros(3), np.zeros(3), 0
    t, meas, pred = [], [], []
    first = 0
    with _bar(measurement, "verification") as bar:
        for m in measurement.chunks():
            with m.naming_errors():
                p = ident.predict(m.trajectory(ident.base))
            e = p - m.tau
            sq, n = sq + (e * e).sum(axis=0), n + len(m)
            mx, pk = np.maximum(mx, np.abs(e).max(axis=0)), np.maximum(pk, np.abs(m.tau).max(axis=0))
            pick = (first + np.arange(len(m))) % every == 0
            t.append(m.t[pick])
            meas.append(m.tau[pick])
            pred.append(p[pick])
            first += len(m)
            bar.update(len(m))
    stats = (np.sqrt(sq / n), mx, pk)
    return Verification(measurement.name, np.concatenate(t), np.concatenate(meas), np.concatenate(pred), stats)
