"""Validation against measurements: every model's predicted torques along the motion recovered from a measured
joint log, compared with the torques measured in it.

For a log (:mod:`deltarod.analysis.logs`) and a parameter set, :func:`run` recovers the platform motion (zero-phase
Savitzky-Golay smoothing and differentiation of the joint angles), evaluates each model on it (the reference,
the paper's model with no switch, with each switch alone and with all four, the traditional model without the
rod, and MuJoCo when it is installed) and compares the predictions with the measured torques per leg: RMS error,
peak error, correlation coefficient, and the spectrum of the residual (measured − predicted). The models are
also compared with each other term by term (:func:`deltarod.analysis.compare.term_table`), as for planned trajectories.

The first and last ``(n - 1) / 2`` samples of the filter's ``n``-sample window are left out of every number: the
filter is one-sided there and amplifies angle noise up to 14 times more than in the interior (docs/measured.md).

The report of a run (Markdown, HTML, figures, CSVs) is written by :mod:`deltarod.reporting.measured_report`.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.signal import welch

from ..core.errors import DeltarodError
from ..core.params import UNITS, Params
from ..core.terms import TorqueTerms
from ..core.trajectories import Trajectory
from ..models import registry
from . import compare, filters, logs, provenance
from .robot_validation import TIE

SCHEMA = "deltarod-measured/1"
DEFAULT_WINDOW = 0.025
DEFAULT_ORDER = 5
#: Upper edge of the motion's band, Hz: the standard trajectories' segments last 0.1 s or more, so a model's
#: error (which follows the motion) lies below it; sensor noise is spread over the whole spectrum.
LOW_BAND_HZ = 20.0
#: The accuracy of the default filter (0.025 s, order 5) on 1 kHz logs, measured in tests/test_logs.py and
#: tabulated in docs/measured.md.
DOCUMENTED_ACCURACY = (
    "Default filter (0.025 s, order 5) at 1 kHz, measured on synthetic logs of the standard trajectories "
    "(tests/test_logs.py, docs/measured.md). Without noise: platform position exact (from the measured angles, "
    "< 1e-9 m); platform acceleration within 1e-4 of its peak farther than half a window from a joint of "
    "rest-to-rest segments (where the jerk jumps; 3.2e-5 measured), within 10 % of its peak within half a window "
    "of one (8.9 % measured: the jump is smeared over one window); velocity within 1e-6 of its peak far from the "
    "joints and 1e-3 near them; the reference's torques within 1e-4 and 10 % of their peak likewise. With white angle noise of "
    "standard deviation s rad, the joint accelerations carry noise of RMS G2 * s (G2 = the filter's noise gain, "
    "30544 s^-2 for the default at 1 kHz): with s = 1e-5 rad, 2^20 counts/rev and 0.02 N·m torque noise, the "
    "platform acceleration's RMS error stays within 3 % (gate) and 7 % (line) of its peak and the torque "
    "predicted from the recovered motion within 0.12 N·m RMS (paper) and 0.17 N·m RMS (paper-identified) of the "
    "true one, outside the samples where Coulomb friction changes sign."
)


def no_rod(params: Params) -> Params:
    """The robot without its telescopic rod: the rod masses and the slide damping set to zero."""
    return params.replace(m_l1=0.0, m_l2=0.0, c_d=0.0)


# ------------------------------------------------------------------------------------------- the models
@dataclass(frozen=True)
class Prediction:
    """One model's torques (N, 3) N·m along the recovered motion; ``terms`` when the model gives them."""

    label: str
    slug: str
    kind: str
    fix: tuple[str, ...]
    tau: np.ndarray
    terms: TorqueTerms | None = None


_ENGINE_NAMES = {"mujoco": "MuJoCo"}


def predictions(params: Params, traj: Trajectory, mujoco: bool = True) -> tuple[dict[str, Prediction], str]:
    """Every registered model's prediction along ``traj`` (labels in report order: the paper's model as the rungs
    of its ladder) and what became of the models with an optional engine (MuJoCo): evaluated, skipped as not
    installed, or not asked for (``mujoco=False``)."""
    out: dict[str, Prediction] = {}
    status = "not asked for"
    for model in registry.for_delta():
        if model.name == "paper":
            for label, fix in compare.ladder_rungs():
                pt = model.compute(params, traj, fix)
                kind = model.kind + (" with " + ", ".join(sorted(fix)) if fix else "")
                out[label] = Prediction(label, compare.rung_slug(label), kind, tuple(sorted(fix)), pt.total, pt)
            continue
        if model.needs:
            if not mujoco:
                continue
            try:
                engine = model.require()
            except (DeltarodError, ImportError) as exc:  # an optional engine missing: skipped quietly
                status = str(exc)
                continue
            status = f"{_ENGINE_NAMES.get(model.needs[0], model.needs[0])} {getattr(engine, '__version__', '?')}"
            out[model.name] = Prediction(model.name, model.name, model.kind, (), model.total(params, traj))
            continue
        mt = model.compute(params, traj)
        out[model.name] = Prediction(model.name, model.name, model.kind, (), mt.total, mt)
    return out, status


# ------------------------------------------------------------------------------------------- the log
@dataclass(frozen=True)
class Measured:
    """A log recovered and trimmed to the samples the filter treats symmetrically."""

    log: logs.JointLog
    rec: logs.Recovered
    tau: np.ndarray
    sampling: dict
    filter: dict


def _trim(rec: logs.Recovered, k: int) -> logs.Recovered:
    s = slice(k, len(rec.traj) - k)
    tr = rec.traj
    return logs.Recovered(
        Trajectory(tr.t[s], tr.p[s], tr.v[s], tr.a[s], name=tr.name),
        rec.theta[s],
        rec.dtheta[s],
        rec.ddtheta[s],
        None if rec.tau is None else rec.tau[s],
        rec.resampled,
    )


def sampling_info(
    samples: int,
    start: float,
    end: float,
    steps: filters.Sampling,
    resampled: bool,
    dt: float,
    grid: int,
    evaluated: int,
    evaluated_start: float,
    evaluated_end: float,
    k: int,
) -> dict:
    """The metrics' ``sampling``: the log's samples, span and ``steps`` (s; its rate is a uniform log's mean step's,
    else the median's), the grid it was evaluated on, the samples evaluated and the ``k`` trimmed at each end."""
    return {
        "samples_in_log": int(samples),
        "log_start_s": start,
        "log_end_s": end,
        "rate_hz": float(steps.rate_hz),
        "step_median_s": steps.median,
        "step_min_s": steps.smallest,
        "step_max_s": steps.largest,
        "uniform": bool(steps.uniform),
        "resampled": bool(resampled),
        "resampling": (
            "cubic-spline interpolation of the angles and torques onto a uniform grid at the median step"
            if resampled
            else "none (uniform)"
        ),
        "grid_step_s": dt,
        "grid_rate_hz": 1.0 / dt,
        "grid_samples": int(grid),
        "evaluated_samples": int(evaluated),
        "evaluated_start_s": evaluated_start,
        "evaluated_end_s": evaluated_end,
        "trimmed_each_end": int(k),
    }


def filter_info(window: float, order: int, n: int, dt: float, resid_std: np.ndarray) -> dict:
    """The metrics' ``filter``: the Savitzky-Golay filter of ``n`` samples at step ``dt`` s, its noise gains, and the
    angle noise estimated from the residual's standard deviation ``resid_std`` (3,) rad over the evaluated samples."""
    g0, g1, g2 = filters.noise_gains(dt, window, order)
    sigma = (np.asarray(resid_std) / math.sqrt(max(1.0 - g0 * g0, 1e-12))).tolist()
    default = window == DEFAULT_WINDOW and order == DEFAULT_ORDER and abs(1.0 / dt - 1000.0) < 1.0
    return {
        "method": "Savitzky-Golay, zero-phase (symmetric window), derivatives analytic",
        "window_s": float(window),
        "window_samples": int(n),
        "order": int(order),
        "default": bool(default),
        "noise_gain_value": g0,
        "noise_gain_rate_per_s": g1,
        "noise_gain_acceleration_per_s2": g2,
        "angle_noise_estimate_rad": sigma,
        "acceleration_noise_estimate_rad_s2": [g2 * s for s in sigma],
        "documented_accuracy": DOCUMENTED_ACCURACY
        if default
        else (
            "Not the default filter (or not a 1 kHz log): the documented accuracy is for 0.025 s, order 5 at 1 kHz; "
            "docs/measured.md tabulates other windows and orders. " + DOCUMENTED_ACCURACY
        ),
    }


def prepare(params: Params, log: logs.JointLog, window: float = DEFAULT_WINDOW, order: int = DEFAULT_ORDER) -> Measured:
    """Recover the motion of a log, trim the filter's one-sided ends, describe the sampling and the filter."""
    if log.tau is None:
        raise DeltarodError(
            f"{log.source}: the log has no torques: a validation needs tau1..tau3 (N·m) or current1..current3 "
            "(A, with the torque constants)"
        )
    if log.t.shape[0] < 3:
        raise DeltarodError(f"{log.source}: {log.t.shape[0]} samples: too short a log to validate")
    steps = log.sampling
    dt0 = steps.step
    sg = filters.SavitzkyGolay(window, order)
    n = sg.samples(dt0)
    if log.t.shape[0] < 2 * n:
        raise DeltarodError(
            f"{log.source}: {log.t.shape[0]} samples: a {window:g} s smoothing window takes {n} samples and "
            f"the log needs at least twice as many"
        )
    full = logs.recover(params, log, sg)
    t = full.traj.t
    dt = float(np.mean(np.diff(t)))
    n = sg.samples(dt)
    k = (n - 1) // 2
    rec = _trim(full, k)
    smooth = sg.apply(t, full.theta)[0]
    resid = (full.theta - smooth)[k : len(t) - k]
    sampling = sampling_info(
        log.t.shape[0], float(log.t[0]), float(log.t[-1]), steps, full.resampled, dt, len(t), len(rec.traj),
        float(rec.traj.t[0]), float(rec.traj.t[-1]), k,
    )  # fmt: skip
    filt = filter_info(window, order, n, dt, np.std(resid, axis=0))
    return Measured(log, rec, rec.tau, sampling, filt)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------------------- numbers
def error_stats(measured: np.ndarray, predicted: np.ndarray) -> dict[str, list[float]]:
    """Per leg: RMS and peak of predicted − measured (N·m), its mean, the correlation coefficient of predicted with
    measured, and the RMS error relative to the leg's peak measured torque."""
    e = predicted - measured
    scale = compare.peak(measured)
    corr = []
    for i in range(3):
        a, b = predicted[:, i] - predicted[:, i].mean(), measured[:, i] - measured[:, i].mean()
        den = math.sqrt(float(a @ a) * float(b @ b))
        corr.append(float(a @ b) / den if den > 0 else float("nan"))
    return {
        "rms_error": compare.rms(e).tolist(),
        "max_error": compare.peak(e).tolist(),
        "mean_error": e.mean(axis=0).tolist(),
        "correlation": corr,
        "rms_error_relative": (compare.rms(e) / np.where(scale > 0, scale, 1.0)).tolist(),
    }


#: Longest segment of Welch's spectra, samples (65.5 s at 1 kHz: a resolution of 0.015 Hz): a log longer than four
#: of them is averaged over more segments, so that its spectrum is computed a segment at a time.
MAX_SEGMENT = 65_536


def welch_segment(n: int) -> int:
    """Welch's segment length for ``n`` samples: 256, a quarter of the log when longer (at most :data:`MAX_SEGMENT`),
    all of it when shorter."""
    return int(min(n, MAX_SEGMENT, max(256, n // 4)))


def spectrum(residual: np.ndarray, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Welch's power spectral density (N·m)²/Hz of a residual (N, 3), per leg: Hann window, half overlap, no
    detrending (a constant bias shows at 0 Hz)."""
    f, P = welch(residual, fs=rate_hz, window="hann", nperseg=welch_segment(residual.shape[0]), detrend=False, axis=0)
    return f, P


def spectrum_summary(f: np.ndarray, P: np.ndarray) -> dict[str, list[float]]:
    """Where a residual's power is: the frequency of its largest PSD value and the share of its power up to
    :data:`LOW_BAND_HZ`, per leg."""
    tot = P.sum(axis=0)
    low = P[f <= LOW_BAND_HZ].sum(axis=0)
    return {
        "peak_frequency_hz": f[np.argmax(P, axis=0)].tolist(),
        "low_band_fraction": (low / np.where(tot > 0, tot, 1.0)).tolist(),
    }


def _rod_effect(pw: np.ndarray, po: np.ndarray, rw: np.ndarray, ro: np.ndarray) -> dict[str, list[float]]:
    """The measured effect of the rod from the peaks and RMS of the torques with (``pw``, ``rw``) and without it."""
    return {
        "peak_with": pw.tolist(),
        "peak_without": po.tolist(),
        "rms_with": rw.tolist(),
        "rms_without": ro.tolist(),
        "peak_increase_percent": (100 * (pw / po - 1)).tolist(),
        "rms_increase_percent": (100 * (rw / ro - 1)).tolist(),
    }


@dataclass(frozen=True)
class Numbers:
    """The numbers a validation's metrics are made of, whatever computed them (the arrays of a run, :func:`numbers`, or
    a log read in chunks, :mod:`deltarod.analysis.measured_stream`): ``samples`` evaluated and their ``duration`` s;
    per model :func:`error_stats`; the measured torques' peak and RMS per leg; the reference against the paper's
    model term by term (:func:`compare.term_table`) and the rod's effect on the reference
    (:func:`compare.rod_effect`); the samples near rest; and for a log without the rod, its measured peak and RMS
    and its models' :func:`error_stats` (else None)."""

    samples: int
    duration: float
    models: dict[str, dict[str, list[float]]]
    measured_peak: np.ndarray
    measured_rms: np.ndarray
    terms: list[dict]
    rod_effect: dict[str, list[float]]
    near_rest: int
    without_peak: np.ndarray | None = None
    without_rms: np.ndarray | None = None
    without_models: dict[str, dict[str, list[float]]] | None = None


def rate_noise(filt: dict) -> np.ndarray:
    """The joint rates' noise (3,) rad/s the filter leaves (its angle noise estimate times its rate gain)."""
    return np.array(filt["angle_noise_estimate_rad"]) * filt["noise_gain_rate_per_s"]


def near_rest(dtheta: np.ndarray, noise: np.ndarray) -> int:
    """Samples where some joint rate is within 3 noise deviations of zero (Coulomb friction's sign uncertain)."""
    return int(np.any(np.abs(dtheta) <= 3 * noise, axis=1).sum())


def numbers(r: MeasuredRun) -> Numbers:
    """The :class:`Numbers` of a run held in memory."""
    m, w = r.measured, r.without_rod
    return Numbers(
        int(len(r.t)),
        float(r.t[-1] - r.t[0]),
        {lab: error_stats(m.tau, p.tau) for lab, p in r.predictions.items()},
        compare.peak(m.tau),
        compare.rms(m.tau),
        compare.term_table(r.ref_terms, r.paper_terms),
        compare.rod_effect(r.ref_terms),
        near_rest(m.rec.dtheta, rate_noise(m.filter)),
        None if w is None else compare.peak(w.measured.tau),
        None if w is None else compare.rms(w.measured.tau),
        None if w is None else {lab: error_stats(w.measured.tau, p.tau) for lab, p in w.predictions.items()},
    )


@dataclass(frozen=True)
class WithoutRod:
    """The second log, of the robot without its rod, and the models for that robot along its motion."""

    measured: Measured
    predictions: dict[str, Prediction]


@dataclass(frozen=True)
class MeasuredRun:
    """Everything one validation against a log computed (arrays for the figures and CSVs, and the metrics)."""

    params: Params
    params_name: str
    measured: Measured
    predictions: dict[str, Prediction]
    mujoco_status: str
    spectra: dict[str, tuple[np.ndarray, np.ndarray]]
    without_rod: WithoutRod | None
    metrics: dict = field(default_factory=dict)

    @property
    def t(self) -> np.ndarray:
        return self.measured.rec.traj.t

    @property
    def ref_terms(self) -> TorqueTerms:
        return self.predictions[registry.EXACT].terms  # type: ignore[return-value]

    @property
    def paper_terms(self) -> TorqueTerms:
        return self.predictions["paper"].terms  # type: ignore[return-value]


def run(
    params: Params,
    params_name: str,
    log: logs.JointLog,
    window: float = DEFAULT_WINDOW,
    order: int = DEFAULT_ORDER,
    without_rod_log: logs.JointLog | None = None,
    command: str = "",
    mujoco: bool = True,
) -> MeasuredRun:
    """Validate the models against a measured log (nothing is written)."""
    m = prepare(params, log, window, order)
    preds, status = predictions(params, m.rec.traj, mujoco)
    rate = m.sampling["grid_rate_hz"]
    spectra = {lab: spectrum(m.tau - p.tau, rate) for lab, p in preds.items()}
    wr = None
    if without_rod_log is not None:
        m2 = prepare(params, without_rod_log, window, order)
        nr = no_rod(params)
        exact, trad = registry.get(registry.EXACT), registry.get("traditional")
        p2 = {
            exact.name: Prediction(exact.name, exact.name, "exact, rod removed", (), exact.total(nr, m2.rec.traj)),
            trad.name: Prediction(trad.name, trad.name, trad.kind, (), trad.total(params, m2.rec.traj)),
        }
        wr = WithoutRod(m2, p2)
    r = MeasuredRun(params, params_name, m, preds, status, spectra, wr)
    r.metrics.update(metrics(r, command))
    return r


def _sha256(path: str) -> str | None:
    """The SHA-256 of a file, read a megabyte at a time (None when it is not a file)."""
    p = Path(path)
    if not p.is_file():
        return None
    h = hashlib.sha256()
    with open(p, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def best_model(mean_rms: dict[str, float]) -> str:
    """The label with the smallest mean RMS error (N·m) of ``mean_rms`` (labels in the registry's order, as
    :func:`predictions` gives them). Models within :data:`~deltarod.analysis.robot_validation.TIE` (relative) of
    the smallest tie -- the reference and the paper's model with all its switches agree to round-off, which must
    not decide: among them the exact model (``registry.EXACT``), else the first in that order."""
    low = min(mean_rms.values())
    tied = [lab for lab, v in mean_rms.items() if v - low <= TIE * low]
    return registry.EXACT if registry.EXACT in tied else tied[0]


def metrics(r: MeasuredRun, command: str, nums: Numbers | None = None) -> dict:
    """Every number of the report, machine-readable (keys in docs/measured.md), from ``nums`` (default: the run's
    own arrays, :func:`numbers`)."""
    nums = numbers(r) if nums is None else nums
    m, prm = r.measured, r.params
    models: dict[str, dict[str, Any]] = {}
    for lab, p in r.predictions.items():
        models[lab] = {"kind": p.kind, "fix": list(p.fix), "csv": f"torques_{p.slug}.csv", **nums.models[lab]}
    f0 = next(iter(r.spectra.values()))[0]
    spectra = {
        "csv": "residual_spectra.csv",
        "nperseg": welch_segment(nums.samples),
        "resolution_hz": float(f0[1] - f0[0]),
        "low_band_hz": LOW_BAND_HZ,
        "detrend": False,
        "window": "hann",
        "models": {lab: spectrum_summary(f, P) for lab, (f, P) in r.spectra.items()},
    }
    mean_rms = {lab: float(np.mean(v["rms_error"])) for lab, v in models.items()}
    best = best_model(mean_rms)
    rod_fx = {registry.EXACT: nums.rod_effect}
    if r.without_rod is not None:
        w = r.without_rod
        assert nums.without_peak is not None and nums.without_rms is not None and nums.without_models is not None
        effect = {"source": "measured", **_rod_effect(nums.measured_peak, nums.without_peak, nums.measured_rms, nums.without_rms)}
        without = {
            "log": w.measured.log.source,
            "log_sha256": _sha256(w.measured.log.source),
            "sampling": w.measured.sampling,
            "csv_measured": "torques_measured_without_rod.csv",
            "models": {
                lab: {"kind": p.kind, "csv": f"torques_{p.slug}_without_rod.csv", **nums.without_models[lab]}
                for lab, p in w.predictions.items()
            },
        }
    else:
        eff = nums.rod_effect
        effect = {
            "source": "predicted by the reference (with and without its rod terms), not measured",
            **{
                k: eff[k]
                for k in ("peak_with", "peak_without", "rms_with", "rms_without", "peak_increase_percent", "rms_increase_percent")
            },
        }
        without = None
    sha = _sha256(m.log.source)
    return {
        "schema": SCHEMA,
        "run": {
            "log": m.log.source,
            "log_sha256": sha,
            "params": r.params_name,
            "samples": nums.samples,
            "duration_s": nums.duration,
            "command": command,
            "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "versions": provenance.versions(),
            "inputs_hash": provenance.inputs_hash(sha, prm.to_dict(), m.filter["window_s"], m.filter["order"]),
        },
        "sampling": m.sampling,
        "filter": m.filter,
        "parameters": {
            k: {"value": (list(v) if isinstance(v, tuple) else v), "unit": UNITS[k], "assumed": k in prm.assumed}
            for k, v in prm.to_dict().items()
        },
        "measured": {
            "csv": "torques_measured.csv",
            "peak": nums.measured_peak.tolist(),
            "rms": nums.measured_rms.tolist(),
            "near_rest_samples": nums.near_rest,
        },
        "models": models,
        "mujoco": {"available": "mujoco" in r.predictions, "status": r.mujoco_status},
        "best_model": best,
        "spectra": spectra,
        "terms": nums.terms,
        "rod_effect": effect,
        "rod_effect_predicted": rod_fx,
        "without_rod": without,
    }
