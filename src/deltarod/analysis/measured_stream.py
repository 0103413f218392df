"""Validation against a measured log too long to hold (``validate --measured`` on hours of a robot's log): the log
read a chunk at a time, its motion recovered chunk by chunk, every model evaluated on each chunk, and the report's
numbers accumulated as they go; memory is bounded by the chunk, not by the log.

It is the computation of :mod:`deltarod.analysis.measured`, in passes over the file: (0) the time stamps (the
sampling: its median step, gaps, time problems; the only thing kept whole, 8 bytes a sample), (1) the angles (the
robot's reach, and the filter's residual, whose spread is the angle-noise estimate), (2) everything (the filtered
rates and accelerations, the platform's motion, every model, the numbers, the CSV files); each pass over a long log
shows a progress bar of its own on a terminal (``time stamps``, ``angles``, ``models``;
:mod:`deltarod.analysis.progress`). The Savitzky-Golay filter
needs ``k = (n - 1) / 2`` neighbours on each side: each chunk is filtered with ``k`` samples of its neighbours on
either side, so that every sample is filtered over the same window as in the whole log (bit for bit: the filter is
a fixed convolution inside the log, its polynomial fit at the log's two ends). The models are samplewise. The sums
behind RMS values, means and correlations, and the Welch spectra (a segment at a time), are accumulated chunk by
chunk: they equal the whole log's to round-off (tests/test_streaming.py, 1e-12 relative).

The report's figures show every ``step``-th evaluated sample (a log longer than :data:`FIGURE_SAMPLES`); its CSV files
hold every sample. A log that is not uniformly sampled (it needs resampling onto a grid, a spline through the whole
log) is validated whole, as before (:func:`deltarod.analysis.measured.run`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.signal import welch

from ..core import files, stream
from ..core.errors import DeltarodError, shifted
from ..core.params import Params
from ..core.terms import TERM_NAMES, TorqueTerms
from ..core.trajectories import Trajectory
from ..models import registry
from . import compare, filters, logs
from . import measured as M
from . import progress as bars

#: At most this many samples of a long log are drawn in the report's figures (every ``step``-th one).
FIGURE_SAMPLES = 20_000
#: ``validate --measured`` reads a log of more bytes than this (about 200 000 samples), or a Parquet one, in chunks.
STREAM_BYTES = 16 << 20


def streamed(path: str | Path) -> bool:
    """Whether ``validate --measured`` reads the log at ``path`` in chunks (:data:`STREAM_BYTES`, or Parquet)."""
    p = Path(path)
    return stream.is_parquet(p) or (p.is_file() and p.stat().st_size > STREAM_BYTES)


# ------------------------------------------------------------------------------------------- accumulating
@dataclass
class Moments:
    """Running count, means and co-moments of two streams ``a``, ``b`` of (n, 3) samples (Chan et al.'s pairwise
    update), with the peaks of |a| and the sums of squares: what RMS values, means and correlations need."""

    n: int = 0
    ma: np.ndarray = field(default_factory=lambda: np.zeros(3))
    mb: np.ndarray = field(default_factory=lambda: np.zeros(3))
    saa: np.ndarray = field(default_factory=lambda: np.zeros(3))
    sbb: np.ndarray = field(default_factory=lambda: np.zeros(3))
    sab: np.ndarray = field(default_factory=lambda: np.zeros(3))
    sq: np.ndarray = field(default_factory=lambda: np.zeros(3))
    peak: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def add(self, a: np.ndarray, b: np.ndarray | None = None) -> None:
        b = a if b is None else b
        nb = a.shape[0]
        if nb == 0:
            return
        mA, mB = a.mean(axis=0), b.mean(axis=0)
        da, db = a - mA, b - mB
        saa, sbb, sab = (da * da).sum(axis=0), (db * db).sum(axis=0), (da * db).sum(axis=0)
        n = self.n + nb
        dA, dB = mA - self.ma, mB - self.mb
        f = self.n * nb / n
        self.saa, self.sbb, self.sab = self.saa + saa + dA * dA * f, self.sbb + sbb + dB * dB * f, self.sab + sab + dA * dB * f
        self.ma, self.mb = self.ma + dA * (nb / n), self.mb + dB * (nb / n)
        self.n = n
        self.sq = self.sq + (a * a).sum(axis=0)
        self.peak = np.maximum(self.peak, np.abs(a).max(axis=0))

    @property
    def rms(self) -> np.ndarray:
        return np.sqrt(self.sq / self.n)


def _error_stats(err: Moments, corr: Moments, measured: Moments) -> dict[str, list[float]]:
    """:func:`deltarod.analysis.measured.error_stats` from the accumulated error (predicted − measured), the
    predicted-and-measured co-moments and the measured torques."""
    scale = measured.peak
    den = np.sqrt(corr.saa * corr.sbb)
    return {
        "rms_error": err.rms.tolist(),
        "max_error": err.peak.tolist(),
        "mean_error": err.ma.tolist(),
        "correlation": [float(c / d) if d > 0 else float("nan") for c, d in zip(corr.sab, den)],
        "rms_error_relative": (err.rms / np.where(scale > 0, scale, 1.0)).tolist(),
    }


class Welch:
    """Welch's spectrum (as :func:`deltarod.analysis.measured.spectrum`: Hann window, half overlap, no detrending) of a
    stream of (n, 3) samples, a segment at a time; ``segment`` samples per segment."""

    def __init__(self, segment: int, fs: float) -> None:
        self.L, self.fs, self.step = segment, fs, segment - segment // 2
        self.buf = np.empty((0, 3))
        self.total: np.ndarray | None = None
        self.count = 0
        self.f: np.ndarray | None = None

    def add(self, x: np.ndarray) -> None:
        self.buf = np.concatenate([self.buf, x])
        while self.buf.shape[0] >= self.L:
            f, P = welch(self.buf[: self.L], fs=self.fs, window="hann", nperseg=self.L, noverlap=0, detrend=False, axis=0)
            self.f, self.total = f, (P if self.total is None else self.total + P)
            self.count += 1
            self.buf = self.buf[self.step :]

    def result(self) -> tuple[np.ndarray, np.ndarray]:
        assert self.total is not None and self.f is not None
        return self.f, self.total / self.count


@dataclass
class Terms:
    """The accumulated term table of the reference against the paper's model and the reference's rod effect."""

    ref: dict[str, Moments] = field(default_factory=lambda: {k: Moments() for k in TERM_NAMES})
    model: dict[str, Moments] = field(default_factory=lambda: {k: Moments() for k in TERM_NAMES})
    diff: dict[str, Moments] = field(default_factory=lambda: {k: Moments() for k in TERM_NAMES})
    total: Moments = field(default_factory=Moments)
    without: Moments = field(default_factory=Moments)
    rod: Moments = field(default_factory=Moments)

    def add(self, ref: TorqueTerms, model: TorqueTerms) -> None:
        for k in TERM_NAMES:
            self.ref[k].add(ref[k])
            self.model[k].add(model[k])
            self.diff[k].add(model[k] - ref[k])
        w, wo = ref.total, compare.without_rod(ref)
        self.total.add(w)
        self.without.add(wo)
        self.rod.add(w - wo)

    def table(self) -> list[dict]:
        """:func:`deltarod.analysis.compare.term_table`'s rows."""
        scale = self.total.peak
        rows = []
        for name in TERM_NAMES:
            r, m, d = self.ref[name], self.model[name], self.diff[name]
            for i in range(3):
                rows.append(
                    {
                        "term": name,
                        "leg": i + 1,
                        "reference_peak": float(r.peak[i]),
                        "reference_rms": float(r.rms[i]),
                        "model_peak": float(m.peak[i]),
                        "model_rms": float(m.rms[i]),
                        "diff_max": float(d.peak[i]),
                        "diff_rms": float(d.rms[i]),
                        "diff_relative": float(d.peak[i] / scale[i]) if scale[i] > 0 else 0.0,
                    }
                )
        return rows

    def rod_effect(self) -> dict[str, list[float]]:
        """:func:`deltarod.analysis.compare.rod_effect`'s numbers."""
        pw, po, rw, ro = self.total.peak, self.without.peak, self.total.rms, self.without.rms
        return {
            "peak_with": pw.tolist(),
            "peak_without": po.tolist(),
            "rms_with": rw.tolist(),
            "rms_without": ro.tolist(),
            "peak_increase_percent": (100 * (pw / po - 1)).tolist(),
            "rms_increase_percent": (100 * (rw / ro - 1)).tolist(),
            "rod_torque_peak": self.rod.peak.tolist(),
        }


# ------------------------------------------------------------------------------------------- the log in chunks
@dataclass(frozen=True)
class Rows:
    """A chunk of a log, scaled to SI: ``start`` its first sample, file ``lines``, ``t`` (n,), ``theta`` (n, 3) and
    ``tau`` (n, 3) or None."""

    start: int
    lines: np.ndarray
    t: np.ndarray
    theta: np.ndarray
    tau: np.ndarray | None


class LogFile:
    """A joint log (:mod:`deltarod.analysis.logs`' format, CSV or Parquet) read in chunks of ``rows`` samples (its
    header checked when opened); each pass over a long one shows a progress bar (:meth:`bar`) unless ``progress``
    is false."""

    def __init__(
        self, path: str | Path, deg: bool = False, torque_constants=None, rows: int = stream.CHUNK_ROWS, progress: bool = True
    ) -> None:
        self.path, self.rows, self.progress = Path(path), rows, progress
        self._reader: stream.Reader | None = None  # the reader of the last pass begun
        if self.path.is_file() and self.path.stat().st_size == 0:
            raise DeltarodError(f"{self.path}: empty log; expected a header with t,theta1,theta2,theta3")
        reader = stream.open_table(self.path, [], time_column=None, what="log")
        reader.close()
        self.columns = reader.header
        self.header = logs.log_header(self.path, ",".join(self.columns), deg, torque_constants)

    def chunks(self, what: str = "all") -> Iterator[tuple[Rows, dict[str, np.ndarray]]]:
        """The log's chunks (torques not yet computed) and their scaled columns; ``what="angles"``: t and theta only."""
        h = self.header
        idx = {n: i for i, n in enumerate(h.names)}
        reader = self._reader = stream.open_table(self.path, self.columns, time_column=self.columns[idx["t"]], what="log")
        for c in reader.chunks(self.rows):
            keep = lambda n: what == "all" or n == "t" or n.startswith("theta")  # noqa: E731
            cols = {n: c.columns[self.columns[i]] * h.scales[i] for n, i in idx.items() if keep(n)}
            theta = np.column_stack([cols[f"theta{i}"] for i in (1, 2, 3)])
            yield Rows(c.start, c.lines, cols["t"], theta, None), cols

    def estimate(self) -> int | None:
        """The log's number of samples as the reader of the pass begun last knows it (a CSV log's, estimated once its
        first chunk is read), or None."""
        return None if self._reader is None else self._reader.rows

    def bar(self, what: str, samples: int | None = None) -> bars.Bar:
        """A progress bar over a pass (``what`` it computes) of ``samples`` samples (None: :meth:`estimate`)."""
        return bars.Bar(f"{self.path.stem}: {what}", self.estimate if samples is None else lambda: samples, self.progress)

    def rows_with_torques(self, what: str = "all") -> Iterator[Rows]:
        for r, cols in self.chunks(what):
            tau = logs.log_torques(self.path, self.header, cols, r.lines) if what == "all" else None
            yield Rows(r.start, r.lines, r.t, r.theta, tau)


@dataclass(frozen=True)
class Scan:
    """Pass 0: the log's time stamps ``t`` (N,) and file ``lines``, their ``sampling`` (uniform or not, the step), and
    whether the log has torques."""

    t: np.ndarray
    lines: np.ndarray
    sampling: filters.Sampling
    has_tau: bool

    @property
    def uniform(self) -> bool:
        return self.sampling.uniform


def scan(log: LogFile, gap_factor: float = 5.0) -> Scan:
    """Read the log's time stamps and check its torques: the errors of :func:`deltarod.analysis.logs.read_log`, in its
    order (a value that is not a finite number, a time stamp, a gap, a torque beyond any motor)."""
    ts, ls = [], []
    prev: float | None = None
    torque_error: DeltarodError | None = None
    with log.bar("time stamps") as bar:
        for r, cols in log.chunks():
            logs.check_stamps(log.path, r.t, r.lines, prev)
            if torque_error is None:
                try:
                    logs.log_torques(log.path, log.header, cols, r.lines)
                except DeltarodError as exc:  # raised after the gaps are checked, as the whole log's reader does
                    torque_error = exc
            prev = float(r.t[-1])
            ts.append(r.t)
            ls.append(r.lines)
            bar.update(len(r.t))
    t, lines = np.concatenate(ts), np.concatenate(ls)
    logs.check_gaps(log.path, t, lines, gap_factor)
    if torque_error is not None:
        raise torque_error
    return Scan(t, lines, filters.sampling(t), "tau1" in log.header.has or "current1" in log.header.has)


def _joined_short(chunks: Iterator[Rows], n: int) -> Iterator[Rows]:
    """The chunks, a chunk shorter than ``n`` samples (the last one) joined to the one before it: every chunk holds a
    whole filter window, so that the filter's fit at the log's ends sees the same samples as in the whole log."""
    prev: Rows | None = None
    for c in chunks:
        if prev is not None and len(c.t) < n:
            prev = _cat([prev, c], prev.start)
            continue
        if prev is not None:
            yield prev
        prev = c
    if prev is not None:
        yield prev


def windows(log: LogFile, k: int, what: str = "all") -> Iterator[tuple[Rows, slice]]:
    """The log's chunks with ``k`` samples of their neighbours on each side (clipped at the log's ends): each as the
    rows with context and the slice of them that is the chunk's own."""
    chunks = _joined_short(log.rows_with_torques(what), 2 * k + 1)
    ahead: list[Rows] = []  # the chunks read after the current one
    head: Rows | None = None  # the last k samples before it
    done = False
    cur = next(chunks, None)
    while cur is not None:
        while not done and sum(len(c.t) for c in ahead) < k:
            nxt = next(chunks, None)
            done = nxt is None
            if nxt is not None:
                ahead.append(nxt)
        tail = _first(ahead, k) if ahead else None
        parts = ([head] if head is not None else []) + [cur] + ([tail] if tail is not None else [])
        before = len(head.t) if head is not None else 0
        yield _cat(parts, cur.start - before), slice(before, before + len(cur.t))
        joined = _cat(parts[:-1] if tail is not None else parts, 0)
        head = _last(joined, k)
        cur = ahead.pop(0) if ahead else None


def _cut(r: Rows, s: slice) -> Rows:
    return Rows(r.start, r.lines[s], r.t[s], r.theta[s], None if r.tau is None else r.tau[s])


def _first(parts: list[Rows], k: int) -> Rows:
    return _cut(_cat(parts, parts[0].start), slice(0, k))


def _last(r: Rows, k: int) -> Rows:
    return _cut(r, slice(max(0, len(r.t) - k), None))


def _cat(parts: list[Rows], start: int) -> Rows:
    tau = None if parts[0].tau is None else np.concatenate([p.tau for p in parts])
    return Rows(
        start,
        np.concatenate([p.lines for p in parts]),
        np.concatenate([p.t for p in parts]),
        np.concatenate([p.theta for p in parts]),
        tau,
    )


# ------------------------------------------------------------------------------------------- the validation
Sink = Callable[[str, list[str]], stream.Writer]


@dataclass
class _Model:
    """What is accumulated of one model: its error, its correlation with the measurement, its spectrum, its torques'
    writer, and its decimated torques (and terms) for the figures."""

    label: str
    slug: str
    kind: str
    fix: tuple[str, ...]
    err: Moments = field(default_factory=Moments)
    corr: Moments = field(default_factory=Moments)
    welch: Welch | None = None
    writer: stream.Writer | None = None
    tau: list[np.ndarray] = field(default_factory=list)
    terms: list[TorqueTerms] = field(default_factory=list)


def _prepare(params: Params, log: LogFile, window: float, order: int) -> tuple[Scan, float, int, dict]:
    """Passes 0 and 1: the sampling, the filter and its angle-noise estimate (the errors of
    :func:`deltarod.analysis.measured.prepare`)."""
    sc = scan(log)
    N = sc.t.shape[0]
    if not sc.has_tau:
        raise DeltarodError(
            f"{log.path}: the log has no torques: a validation needs tau1..tau3 (N·m) or current1..current3 "
            "(A, with the torque constants)"
        )
    if N < 3:
        raise DeltarodError(f"{log.path}: {N} samples: too short a log to validate")
    sg = filters.SavitzkyGolay(window, order)
    dt = sc.sampling.step  # a uniform log's mean step, as the whole log's filter (SavitzkyGolay.apply) takes it
    n = sg.samples(dt)
    if N < 2 * n:
        raise DeltarodError(
            f"{log.path}: {N} samples: a {window:g} s smoothing window takes {n} samples and the log needs at least twice as many"
        )
    k = (n - 1) // 2
    if log.rows < 2 * n:
        raise DeltarodError(f"chunks of {log.rows} samples are too short for a filter of {n} samples")
    resid = Moments()
    with log.bar("angles", N) as bar:
        for rows, own in windows(log, k, "angles"):
            part = logs.JointLog(rows.t[own], rows.theta[own], None, None, str(log.path), rows.lines[own])
            try:
                logs.check_reach(params, part)
            except DeltarodError as exc:
                raise shifted(exc, rows.start + own.start) from None
            smooth = filters.savgol(rows.theta, dt, window, order)[0][own]
            i = rows.start + own.start + np.arange(own.stop - own.start)
            inside = (i >= k) & (i < N - k)
            resid.add((rows.theta[own] - smooth)[inside])
            bar.update(own.stop - own.start)
    filt = M.filter_info(window, order, n, dt, np.sqrt(resid.saa / resid.n))
    return sc, dt, k, filt


def _pass(
    params: Params, log: LogFile, sc: Scan, dt: float, k: int, filt: dict, sink: Sink, suffix: str, models: Callable
) -> tuple[dict[str, _Model], Moments, Terms | None, int, float, float, str, list]:
    """Pass 2: the recovered motion, every model (``models(traj) -> (predictions, status)``), the numbers and the
    CSV files (through ``sink(name, header)``)."""
    N = sc.t.shape[0]
    evaluated = N - 2 * k
    step = max(1, math.ceil(evaluated / FIGURE_SAMPLES))
    seg = M.welch_segment(evaluated)
    noise = M.rate_noise(filt)
    window, order = filt["window_s"], filt["order"]
    measured = Moments()
    out: dict[str, _Model] = {}
    terms = Terms() if not suffix else None
    near = 0
    status = ""
    figs: list[tuple[np.ndarray, ...]] = []
    w_meas = sink(f"torques_measured{suffix}.csv", list(files.TORQUE_COLUMNS))
    w_motion = sink(f"motion_recovered{suffix}.csv", list(files.TRAJECTORY_COLUMNS))
    w_joints = sink("joints_recovered.csv", list(files.JOINT_COLUMNS)) if not suffix else None
    w_terms = {} if suffix else {lab: sink(f"terms_{lab}.csv", _terms_header()) for lab in ("reference", "paper")}
    with log.bar("models", N) as bar:
        for rows, own in windows(log, k):
            _, rate, accel = filters.savgol(rows.theta, dt, window, order)
            lo, hi = max(own.start, k - rows.start), min(own.stop, N - k - rows.start)
            if hi <= lo:  # all of it in the half-windows trimmed at the log's ends
                bar.update(own.stop - own.start)
                continue
            sel = slice(lo, hi)
            t, theta, dth, ddth, tau = rows.t[sel], rows.theta[sel], rate[sel], accel[sel], rows.tau[sel]  # type: ignore[index]
            try:
                p, v, a = M.logs.platform_motion(params, theta, dth, ddth, t)
            except DeltarodError as exc:
                raise shifted(exc, rows.start + lo) from None
            traj = Trajectory(t, p, v, a, name=log.path.stem)
            try:
                preds, status = models(traj)
            except DeltarodError as exc:
                raise shifted(exc, rows.start + lo - k) from None
            measured.add(tau)
            near += M.near_rest(dth, noise)
            w_meas.write(np.column_stack([t, tau]))
            w_motion.write(np.column_stack([t, p, v, a]))
            if w_joints is not None:
                w_joints.write(np.column_stack([t, theta, dth, ddth]))
            pick = ((rows.start + np.arange(lo, hi)) - k) % step == 0
            figs.append((t[pick], theta[pick], dth[pick], ddth[pick], tau[pick], p[pick], v[pick], a[pick]))
            for lab, pr in preds.items():
                mo = out.get(lab)
                if mo is None:
                    mo = out[lab] = _Model(lab, pr.slug, pr.kind, pr.fix, welch=Welch(seg, 1.0 / dt))
                    mo.writer = sink(f"torques_{pr.slug}{suffix}.csv", list(files.TORQUE_COLUMNS))
                mo.err.add(pr.tau - tau)
                mo.corr.add(pr.tau, tau)
                if not suffix:
                    mo.welch.add(tau - pr.tau)  # type: ignore[union-attr]
                mo.writer.write(np.column_stack([t, pr.tau]))  # type: ignore[union-attr]
                mo.tau.append(pr.tau[pick])
                if pr.terms is not None and not suffix:
                    mo.terms.append(
                        TorqueTerms(t[pick], {n: pr.terms[n][pick] for n in pr.terms.names}, pr.terms.names, pr.terms.actuators)
                    )
            if terms is not None:
                ref, paper = preds[registry.EXACT].terms, preds["paper"].terms
                terms.add(ref, paper)
                w_terms["reference"].write(ref.table())
                w_terms["paper"].write(paper.table())
            bar.update(own.stop - own.start)
    t_first, t_last = float(sc.t[k]), float(sc.t[N - k - 1])
    return out, measured, terms, near, t_first, t_last, status, figs


def _terms_header() -> list[str]:
    empty = np.empty((0, 3))
    return TorqueTerms(np.empty(0), {k: empty for k in TERM_NAMES}).header


class NotUniform(DeltarodError):
    """A log that needs resampling: validated whole (:func:`deltarod.analysis.measured.run`; a CSV log only)."""


def _assemble(log: LogFile, sc: Scan, k: int, dt: float, filt: dict, figs: list, out: dict[str, _Model], spectra: bool):
    """The decimated measurement and predictions (for the figures) and the spectra."""
    t, theta, dth, ddth, tau, p, v, a = (np.concatenate([f[j] for f in figs]) for j in range(8))
    N = sc.t.shape[0]
    sampling = M.sampling_info(
        N, float(sc.t[0]), float(sc.t[-1]), sc.sampling, False, dt, N, N - 2 * k, float(sc.t[k]), float(sc.t[N - k - 1]), k
    )
    rec = logs.Recovered(Trajectory(t, p, v, a, name=log.path.stem), theta, dth, ddth, tau, False)
    measured = M.Measured(logs.JointLog(t, theta, None, tau, str(log.path)), rec, tau, sampling, filt)
    preds = {}
    for lab, mo in out.items():
        terms = None
        if mo.terms:
            first = mo.terms[0]
            joined = {n: np.concatenate([x[n] for x in mo.terms]) for n in first.names}
            terms = TorqueTerms(np.concatenate([x.t for x in mo.terms]), joined, first.names, first.actuators)
        preds[lab] = M.Prediction(lab, mo.slug, mo.kind, mo.fix, np.concatenate(mo.tau), terms)
    spec = {lab: mo.welch.result() for lab, mo in out.items() if spectra and mo.welch is not None}
    return measured, preds, spec


def run(
    params: Params,
    params_name: str,
    path: str | Path,
    sink: Sink,
    window: float = M.DEFAULT_WINDOW,
    order: int = M.DEFAULT_ORDER,
    without_rod_path: str | Path | None = None,
    command: str = "",
    mujoco: bool = True,
    deg: bool = False,
    torque_constants: tuple[float, float, float] | None = None,
    rows: int = stream.CHUNK_ROWS,
    progress: bool = True,
) -> M.MeasuredRun:
    """:func:`deltarod.analysis.measured.run` on a log read in chunks of ``rows`` samples: the per-sample CSV files
    written through ``sink(name, header)`` as they are computed, the numbers accumulated; the run returned holds the
    decimated series for the figures. Raises :class:`NotUniform` for a log that needs resampling. Each pass over a
    long log shows a progress bar on a terminal (:meth:`LogFile.bar`) unless ``progress`` is false."""
    log = LogFile(path, deg, torque_constants, rows, progress)
    sc, dt, k, filt = _prepare(params, log, window, order)
    if not sc.uniform:
        raise NotUniform(f"{log.path}: not uniformly sampled (it is resampled onto a grid, whole)")
    out, measured, terms, near, t0, t1, status, figs = _pass(
        params, log, sc, dt, k, filt, sink, "", lambda tr: M.predictions(params, tr, mujoco)
    )
    assert terms is not None
    m, preds, spectra = _assemble(log, sc, k, dt, filt, figs, out, True)
    N = sc.t.shape[0]
    wr, w_peak, w_rms, w_models = None, None, None, None
    if without_rod_path is not None:
        log2 = LogFile(without_rod_path, deg, torque_constants, rows, progress)
        sc2, dt2, k2, filt2 = _prepare(params, log2, window, order)
        if not sc2.uniform:
            raise NotUniform(f"{log2.path}: not uniformly sampled (it is resampled onto a grid, whole)")
        nr = M.no_rod(params)
        exact, trad = registry.get(registry.EXACT), registry.get("traditional")

        def pair(tr: Trajectory):
            return {
                exact.name: M.Prediction(exact.name, exact.name, "exact, rod removed", (), exact.total(nr, tr)),
                trad.name: M.Prediction(trad.name, trad.name, trad.kind, (), trad.total(params, tr)),
            }, ""

        out2, measured2, _, _, _, _, _, figs2 = _pass(params, log2, sc2, dt2, k2, filt2, sink, "_without_rod", pair)
        m2, preds2, _ = _assemble(log2, sc2, k2, dt2, filt2, figs2, out2, False)
        wr = M.WithoutRod(m2, preds2)
        w_peak, w_rms = measured2.peak, measured2.rms
        w_models = {lab: _error_stats(mo.err, mo.corr, measured2) for lab, mo in out2.items()}
    r = M.MeasuredRun(params, params_name, m, preds, status, spectra, wr)
    nums = M.Numbers(
        N - 2 * k,
        t1 - t0,
        {lab: _error_stats(mo.err, mo.corr, measured) for lab, mo in out.items()},
        measured.peak,
        measured.rms,
        terms.table(),
        terms.rod_effect(),
        near,
        w_peak,
        w_rms,
        w_models,
    )
    r.metrics.update(M.metrics(r, command, nums))
    return r
