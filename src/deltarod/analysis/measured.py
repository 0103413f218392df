"""Validation against measurements: every model's predicted torques along the motion recovered from a measured
joint log, compared with the torques measured in it.

For a log (:mod:`deltarod.logs`) and a parameter set, :func:`run` recovers the platform motion (zero-phase
Savitzky-Golay smoothing and differentiation of the joint angles), evaluates each model on it (the reference,
the paper's model with no switch, with each switch alone and with all four, the traditional model without the
rod, and MuJoCo when it is installed) and compares the predictions with the measured torques per leg: RMS error,
peak error, correlation coefficient, and the spectrum of the residual (measured − predicted). The models are
also compared with each other term by term (:func:`deltarod.compare.term_table`), as for planned trajectories.

The first and last ``(n - 1) / 2`` samples of the filter's ``n``-sample window are left out of every number: the
filter is one-sided there and amplifies angle noise up to 14 times more than in the interior (docs/measured.md).

:func:`write` writes, atomically (a failed run leaves nothing behind): ``report.html`` (self-contained),
``report.md`` + ``figures/*.png``, ``metrics.json`` (keys in docs/measured.md) and the CSVs behind every number.
"""

from __future__ import annotations

import base64
import datetime as _dt
import hashlib
import html
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import compare, files, logs, paper_model, plots, reference, report
from .errors import DeltarodError
from .params import DESCRIPTIONS, UNITS, Params
from .terms import TERM_NAMES, TorqueTerms
from .trajectories import Trajectory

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
    "true one, outside the samples where Coulomb friction changes sign.")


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


def _mujoco(params: Params, traj: Trajectory) -> tuple[np.ndarray | None, str]:
    """MuJoCo's torques, or None and why not (the engine is optional: a missing one is skipped quietly)."""
    try:
        from . import mujoco_reference
    except ImportError as exc:
        return None, f"deltarod.mujoco_reference is not available ({exc})"
    try:
        mj = mujoco_reference.import_mujoco()
    except (DeltarodError, ImportError) as exc:
        return None, str(exc)
    return mujoco_reference.torques(params, traj), f"MuJoCo {getattr(mj, '__version__', '?')}"


def predictions(params: Params, traj: Trajectory, mujoco: bool = True) -> tuple[dict[str, Prediction], str]:
    """Every model's prediction along ``traj`` (labels in report order) and what became of MuJoCo."""
    out: dict[str, Prediction] = {}
    ref = reference.build(params)
    rt = ref.terms(traj)
    out["reference"] = Prediction("reference", "reference", "exact (Pinocchio closed loop)", (), rt.total, rt)
    for label, fix in report.ladder_rungs():
        pt = paper_model.terms(params, traj, fix)
        kind = "paper's model" + (" with " + ", ".join(sorted(fix)) if fix else "")
        out[label] = Prediction(label, report._slug(label), kind, tuple(sorted(fix)), pt.total, pt)
    tt = paper_model.terms(params, traj, rod=False)
    out["traditional"] = Prediction("traditional", "traditional", "paper's model without the rod (eq. 39)", (), tt.total, tt)
    status = "not asked for"
    if mujoco:
        tau, status = _mujoco(params, traj)
        if tau is not None:
            out["mujoco"] = Prediction("mujoco", "mujoco", "exact (MuJoCo)", (), tau)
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
    return logs.Recovered(Trajectory(tr.t[s], tr.p[s], tr.v[s], tr.a[s], name=tr.name), rec.theta[s], rec.dtheta[s],
                          rec.ddtheta[s], None if rec.tau is None else rec.tau[s], rec.resampled)


def prepare(params: Params, log: logs.JointLog, window: float = DEFAULT_WINDOW, order: int = DEFAULT_ORDER) -> Measured:
    """Recover the motion of a log, trim the filter's one-sided ends, describe the sampling and the filter."""
    if log.tau is None:
        raise DeltarodError(f"{log.source}: the log has no torques: a validation needs tau1..tau3 (N·m) or current1..current3 "
                            "(A, with the torque constants)")
    if log.t.shape[0] < 3:
        raise DeltarodError(f"{log.source}: {log.t.shape[0]} samples: too short a log to validate")
    steps = np.diff(log.t)
    dt0 = float(np.median(steps))
    n = logs.window_samples(dt0, window, order)
    if log.t.shape[0] < 2 * n:
        raise DeltarodError(f"{log.source}: {log.t.shape[0]} samples: a {window:g} s smoothing window takes {n} samples and "
                            f"the log needs at least twice as many")
    full = logs.recover(params, log, window, order)
    t = full.traj.t
    dt = float(np.mean(np.diff(t)))
    n = logs.window_samples(dt, window, order)
    k = (n - 1) // 2
    rec = _trim(full, k)
    g0, g1, g2 = logs.noise_gains(dt, window, order)
    smooth = logs.savgol(full.theta, dt, window, order)[0]
    resid = (full.theta - smooth)[k:len(t) - k]
    sigma = (np.std(resid, axis=0) / math.sqrt(max(1.0 - g0 * g0, 1e-12))).tolist()
    sampling = {
        "samples_in_log": int(log.t.shape[0]), "log_start_s": float(log.t[0]), "log_end_s": float(log.t[-1]),
        "rate_hz": log.rate_hz, "step_median_s": dt0, "step_min_s": float(steps.min()), "step_max_s": float(steps.max()),
        "uniform": log.uniform, "resampled": full.resampled,
        "resampling": ("cubic-spline interpolation of the angles and torques onto a uniform grid at the median step"
                       if full.resampled else "none (uniform)"),
        "grid_step_s": dt, "grid_rate_hz": 1.0 / dt, "grid_samples": int(len(t)),
        "evaluated_samples": int(len(rec.traj)), "evaluated_start_s": float(rec.traj.t[0]),
        "evaluated_end_s": float(rec.traj.t[-1]), "trimmed_each_end": int(k),
    }
    default = window == DEFAULT_WINDOW and order == DEFAULT_ORDER and abs(1.0 / dt - 1000.0) < 1.0
    filt = {
        "method": "Savitzky-Golay, zero-phase (symmetric window), derivatives analytic", "window_s": float(window),
        "window_samples": int(n), "order": int(order), "default": bool(default),
        "noise_gain_value": g0, "noise_gain_rate_per_s": g1, "noise_gain_acceleration_per_s2": g2,
        "angle_noise_estimate_rad": sigma,
        "acceleration_noise_estimate_rad_s2": [g2 * s for s in sigma],
        "documented_accuracy": DOCUMENTED_ACCURACY if default else
        ("Not the default filter (or not a 1 kHz log): the documented accuracy is for 0.025 s, order 5 at 1 kHz; "
         "docs/measured.md tabulates other windows and orders. " + DOCUMENTED_ACCURACY),
    }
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
    return {"rms_error": compare.rms(e).tolist(), "max_error": compare.peak(e).tolist(), "mean_error": e.mean(axis=0).tolist(),
            "correlation": corr, "rms_error_relative": (compare.rms(e) / np.where(scale > 0, scale, 1.0)).tolist()}


def welch_segment(n: int) -> int:
    """Welch's segment length for ``n`` samples: 256, a quarter of the log when longer, all of it when shorter."""
    return int(min(n, max(256, n // 4)))


def spectrum(residual: np.ndarray, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Welch's power spectral density (N·m)²/Hz of a residual (N, 3), per leg: Hann window, half overlap, no
    detrending (a constant bias shows at 0 Hz)."""
    from scipy.signal import welch

    f, P = welch(residual, fs=rate_hz, window="hann", nperseg=welch_segment(residual.shape[0]), detrend=False, axis=0)
    return f, P


def spectrum_summary(f: np.ndarray, P: np.ndarray) -> dict[str, list[float]]:
    """Where a residual's power is: the frequency of its largest PSD value and the share of its power up to
    :data:`LOW_BAND_HZ`, per leg."""
    tot = P.sum(axis=0)
    low = P[f <= LOW_BAND_HZ].sum(axis=0)
    return {"peak_frequency_hz": f[np.argmax(P, axis=0)].tolist(),
            "low_band_fraction": (low / np.where(tot > 0, tot, 1.0)).tolist()}


def _rod_effect(with_rod: np.ndarray, without: np.ndarray) -> dict[str, list[float]]:
    pw, po, rw, ro = compare.peak(with_rod), compare.peak(without), compare.rms(with_rod), compare.rms(without)
    return {"peak_with": pw.tolist(), "peak_without": po.tolist(), "rms_with": rw.tolist(), "rms_without": ro.tolist(),
            "peak_increase_percent": (100 * (pw / po - 1)).tolist(), "rms_increase_percent": (100 * (rw / ro - 1)).tolist()}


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
        return self.predictions["reference"].terms  # type: ignore[return-value]

    @property
    def paper_terms(self) -> TorqueTerms:
        return self.predictions["paper"].terms  # type: ignore[return-value]


def _sha256(path: str) -> str | None:
    p = Path(path)
    return hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else None


def run(params: Params, params_name: str, log: logs.JointLog, window: float = DEFAULT_WINDOW, order: int = DEFAULT_ORDER,
        without_rod_log: logs.JointLog | None = None, command: str = "", mujoco: bool = True) -> MeasuredRun:
    """Validate the models against a measured log (nothing is written)."""
    m = prepare(params, log, window, order)
    preds, status = predictions(params, m.rec.traj, mujoco)
    rate = m.sampling["grid_rate_hz"]
    spectra = {lab: spectrum(m.tau - p.tau, rate) for lab, p in preds.items()}
    wr = None
    if without_rod_log is not None:
        m2 = prepare(params, without_rod_log, window, order)
        nr = no_rod(params)
        rt = reference.build(nr).torques(m2.rec.traj)
        p2 = {"reference": Prediction("reference", "reference", "exact, rod removed", (), rt),
              "traditional": Prediction("traditional", "traditional", "paper's model without the rod (eq. 39)", (),
                                        paper_model.torques(params, m2.rec.traj, rod=False))}
        wr = WithoutRod(m2, p2)
    r = MeasuredRun(params, params_name, m, preds, status, spectra, wr)
    r.metrics.update(metrics(r, command))
    return r


def metrics(r: MeasuredRun, command: str) -> dict:
    """Every number of the report, machine-readable (keys in docs/measured.md)."""
    m, prm = r.measured, r.params
    models = {}
    for lab, p in r.predictions.items():
        models[lab] = {"kind": p.kind, "fix": list(p.fix), "csv": f"torques_{p.slug}.csv", **error_stats(m.tau, p.tau)}
    f0 = next(iter(r.spectra.values()))[0]
    spectra = {"csv": "residual_spectra.csv", "nperseg": welch_segment(len(r.t)), "resolution_hz": float(f0[1] - f0[0]),
               "low_band_hz": LOW_BAND_HZ, "detrend": False, "window": "hann",
               "models": {lab: spectrum_summary(f, P) for lab, (f, P) in r.spectra.items()}}
    mean_rms = {lab: float(np.mean(v["rms_error"])) for lab, v in models.items()}
    best = min(mean_rms, key=mean_rms.get)  # type: ignore[arg-type]
    rod_fx = {"reference": compare.rod_effect(r.ref_terms)}
    if r.without_rod is not None:
        w = r.without_rod
        effect = {"source": "measured", **_rod_effect(m.tau, w.measured.tau)}
        without = {"log": w.measured.log.source, "log_sha256": _sha256(w.measured.log.source),
                   "sampling": w.measured.sampling, "csv_measured": "torques_measured_without_rod.csv",
                   "models": {lab: {"kind": p.kind, "csv": f"torques_{p.slug}_without_rod.csv", **error_stats(w.measured.tau, p.tau)}
                              for lab, p in w.predictions.items()}}
    else:
        eff = compare.rod_effect(r.ref_terms)
        effect = {"source": "predicted by the reference (with and without its rod terms), not measured",
                  **{k: eff[k] for k in ("peak_with", "peak_without", "rms_with", "rms_without", "peak_increase_percent",
                                         "rms_increase_percent")}}
        without = None
    # where Coulomb friction's sign is uncertain: a rate within 3 noise deviations of zero
    rate_noise = np.array(m.filter["angle_noise_estimate_rad"]) * m.filter["noise_gain_rate_per_s"]
    near_rest = int(np.any(np.abs(m.rec.dtheta) <= 3 * rate_noise, axis=1).sum())
    return {
        "schema": SCHEMA,
        "run": {"log": m.log.source, "log_sha256": _sha256(m.log.source), "params": r.params_name,
                "samples": int(len(r.t)), "duration_s": float(r.t[-1] - r.t[0]), "command": command,
                "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"), "versions": report._versions(),
                "inputs_hash": report.inputs_hash(json.dumps([_sha256(m.log.source), prm.to_dict(), m.filter["window_s"],
                                                              m.filter["order"]], sort_keys=True))},
        "sampling": m.sampling,
        "filter": m.filter,
        "parameters": {k: {"value": (list(v) if isinstance(v, tuple) else v), "unit": UNITS[k], "assumed": k in prm.assumed}
                       for k, v in prm.to_dict().items()},
        "measured": {"csv": "torques_measured.csv", "peak": compare.peak(m.tau).tolist(), "rms": compare.rms(m.tau).tolist(),
                     "near_rest_samples": near_rest},
        "models": models,
        "mujoco": {"available": "mujoco" in r.predictions, "status": r.mujoco_status},
        "best_model": best,
        "spectra": spectra,
        "terms": compare.term_table(r.ref_terms, r.paper_terms),
        "rod_effect": effect,
        "rod_effect_predicted": rod_fx,
        "without_rod": without,
    }


# ------------------------------------------------------------------------------------------- figures
def _plt():
    import matplotlib.pyplot as plt  # plots has chosen the Agg backend

    return plt


SHOWN = ("reference", "paper", "traditional", "mujoco")
STYLE = {"reference": ("tab:red", "-"), "paper": ("tab:blue", "--"), "traditional": ("tab:green", ":"),
         "mujoco": ("tab:purple", "-.")}


def fig_predicted_vs_measured(r: MeasuredRun, title: str):
    """The paper's Figure 13: predicted against measured torques per leg, with the residuals below."""
    plt = _plt()
    fig, axs = plt.subplots(2, 3, figsize=(13, 6), sharex=True, constrained_layout=True, gridspec_kw={"height_ratios": [2, 1]})
    t = r.t
    for i in range(3):
        axs[0, i].plot(t, r.measured.tau[:, i], color="0.3", lw=1.4, label="measured")
        for lab in SHOWN:
            if lab in r.predictions:
                c, ls = STYLE[lab]
                axs[0, i].plot(t, r.predictions[lab].tau[:, i], ls, color=c, lw=1, label=f"predicted: {lab}")
                axs[1, i].plot(t, r.predictions[lab].tau[:, i] - r.measured.tau[:, i], ls, color=c, lw=0.8, label=lab)
        axs[0, i].set_title(f"leg {i + 1}")
        axs[0, i].set_ylabel("τ (N·m)")
        axs[1, i].set_ylabel("predicted − measured (N·m)")
        axs[1, i].set_xlabel("t (s)")
        for ax in axs[:, i]:
            ax.grid(alpha=0.3)
    axs[0, 0].legend(fontsize=7)
    fig.suptitle(f"Predicted against measured actuator torques (the paper's Figure 13) — {title}")
    return fig


def fig_with_without_rod(r: MeasuredRun, title: str):
    """The paper's Figure 12: torques with and without the rod, measured when a second log is given, else the
    reference's prediction with and without its rod terms (labelled as predicted)."""
    plt = _plt()
    fig, axs = plt.subplots(1, 3, figsize=(13, 3.9), constrained_layout=True)
    t = r.t - r.t[0]
    for i in range(3):
        ax = axs[i]
        if r.without_rod is not None:
            w = r.without_rod.measured
            ax.plot(t, r.measured.tau[:, i], color="tab:red", label="1: with rod (measured)")
            ax.plot(w.rec.traj.t - w.rec.traj.t[0], w.tau[:, i], color="tab:blue", label="2: without rod (measured)")
        else:
            ax.plot(t, r.measured.tau[:, i], color="0.75", lw=2.5, label="measured, with rod")
            ax.plot(t, r.ref_terms.total[:, i], color="tab:red", label="1: with rod (PREDICTED, reference)")
            ax.plot(t, compare.without_rod(r.ref_terms)[:, i], "--", color="tab:blue", label="2: without rod (PREDICTED, reference)")
        ax.set_title(f"leg {i + 1}")
        ax.set_xlabel("t from the log's first evaluated sample (s)")
        ax.set_ylabel("τ (N·m)")
        ax.grid(alpha=0.3)
    axs[0].legend(fontsize=7)
    what = ("measured, two logs" if r.without_rod is not None else
            "\nPREDICTED by the reference, not measured: no log without the rod was given (--measured-without-rod)")
    fig.suptitle(f"Actuator torques with and without the telescopic rod (the paper's Figure 12), {what} — {title}")
    return fig


def fig_spectra(r: MeasuredRun, title: str):
    """Welch PSD of measured − predicted per leg, for the main models."""
    plt = _plt()
    fig, axs = plt.subplots(1, 3, figsize=(13, 3.9), sharey=True, constrained_layout=True)
    for i in range(3):
        ax = axs[i]
        for lab in SHOWN:
            if lab in r.spectra:
                f, P = r.spectra[lab]
                c, ls = STYLE[lab]
                ax.semilogy(f[1:], np.maximum(P[1:, i], 1e-30), ls, color=c, lw=1, label=lab)
        ax.axvline(LOW_BAND_HZ, color="0.5", lw=0.8)
        ax.set_xscale("log")
        ax.set_title(f"leg {i + 1}")
        ax.set_xlabel("frequency (Hz)")
        ax.grid(alpha=0.3, which="both")
    axs[0].set_ylabel("PSD of measured − predicted ((N·m)²/Hz)")
    axs[0].legend(fontsize=7)
    fig.suptitle(f"Residual spectra (Welch); the grey line is the motion's band edge {LOW_BAND_HZ:g} Hz — {title}")
    return fig


def fig_errors(r: MeasuredRun, title: str):
    """RMS error against the measurement per model and leg."""
    plt = _plt()
    labels = list(r.metrics["models"])
    err = np.array([r.metrics["models"][lab]["rms_error"] for lab in labels])
    fig, ax = plt.subplots(figsize=(10, 3.9), constrained_layout=True)
    x = np.arange(len(labels))
    for i in range(3):
        ax.bar(x + (i - 1) * 0.27, np.maximum(err[:, i], 1e-16), 0.27, color=plots.LEG_COLORS[i], label=f"leg {i + 1}")
    ax.set_xticks(x, labels, rotation=15)
    ax.set_ylabel("RMS(measured − predicted) (N·m)")
    ax.grid(alpha=0.3, axis="y")
    ax.legend()
    ax.set_title(f"Each model against the measurement — {title}")
    return fig


def fig_joints(r: MeasuredRun, title: str):
    """The joint motion as filtered: angles, rates, accelerations."""
    plt = _plt()
    rec = r.measured.rec
    fig, axs = plt.subplots(1, 3, figsize=(13, 3.6), constrained_layout=True)
    for ax, y, lab in zip(axs, (rec.theta, rec.dtheta, rec.ddtheta), ("θ (rad), as measured", "dθ/dt (rad/s), filtered",
                                                                       "d²θ/dt² (rad/s²), filtered")):
        for i in range(3):
            ax.plot(rec.traj.t, y[:, i], color=plots.LEG_COLORS[i], label=f"leg {i + 1}")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    f = r.measured.filter
    fig.suptitle(f"Joint motion, Savitzky-Golay {f['window_s']:g} s ({f['window_samples']} samples), order {f['order']} — {title}")
    return fig


def _figures(r: MeasuredRun) -> list[tuple[str, str, object]]:
    title = f"{Path(r.measured.log.source).name}, {r.params_name}"
    tr = r.measured.rec.traj
    fig12 = ("Actuator torques with and without the rod (the paper's Figure 12): " +
             ("both measured" if r.without_rod is not None else "PREDICTED by the reference, no log without the rod was given"))
    return [
        ("platform_motion", ("Platform motion recovered from the joint log (forward kinematics of the measured angles, "
         "rates and accelerations of the filtered ones)"), lambda: plots.platform_motion(tr.t, tr.p, tr.v, tr.a, title + ", recovered")),
        ("joint_motion", "Joint motion: measured angles, filtered rates and accelerations", lambda: fig_joints(r, title)),
        ("fig13_predicted_vs_measured", "Predicted against measured torques per leg (the paper's Figure 13), residuals below",
         lambda: fig_predicted_vs_measured(r, title)),
        ("errors_by_model", "RMS error of each model against the measurement, per leg", lambda: fig_errors(r, title)),
        ("residual_spectra", "Spectra of measured − predicted per leg (Welch)", lambda: fig_spectra(r, title)),
        ("fig12_with_without_rod", fig12, lambda: fig_with_without_rod(r, title)),
        ("terms_reference", "The reference's torque along the recovered motion split into the SPEC's terms",
         lambda: plots.stacked_terms(tr.t, {k: r.ref_terms[k] for k in TERM_NAMES}, title)),
    ]


# ------------------------------------------------------------------------------------------- text
_fmt = report._fmt


def _legs(x: list[float], fmt=_fmt) -> list[str]:
    return [fmt(v) for v in x]


def sampling_text(m: dict) -> str:
    s = m["sampling"]
    how = (f"uniform at {s['rate_hz']:.6g} Hz" if s["uniform"] else
           f"NON-UNIFORM (steps {s['step_min_s']:.4g} to {s['step_max_s']:.4g} s, median {s['step_median_s']:.4g} s): "
           f"resampled by {s['resampling']}, {s['grid_rate_hz']:.6g} Hz")
    return (f"{s['samples_in_log']} samples from t = {s['log_start_s']:.6g} s to {s['log_end_s']:.6g} s, {how}; "
            f"{s['evaluated_samples']} samples evaluated, from {s['evaluated_start_s']:.6g} to {s['evaluated_end_s']:.6g} s "
            f"({s['trimmed_each_end']} left out at each end, where the filter is one-sided).")


def filter_text(m: dict) -> str:
    f = m["filter"]
    sig = ", ".join(f"{x:.2g}" for x in f["angle_noise_estimate_rad"])
    acc = ", ".join(f"{x:.2g}" for x in f["acceleration_noise_estimate_rad_s2"])
    return (f"{f['method']}: window {f['window_s']:g} s = {f['window_samples']} samples, polynomial order {f['order']}"
            f"{' (the default)' if f['default'] else ''}. Noise gains: rate {f['noise_gain_rate_per_s']:.4g} s⁻¹, acceleration "
            f"{f['noise_gain_acceleration_per_s2']:.4g} s⁻² per rad of white angle noise. Angle noise estimated from the "
            f"filter's residual (an upper bound: it includes the filter's own error): {sig} rad per leg, so about {acc} "
            f"rad/s² of noise on the joint accelerations.")


def headline(m: dict) -> str:
    mods = m["models"]
    part = lambda lab: f"{lab} {', '.join(_legs(mods[lab]['rms_error']))}"
    shown = [lab for lab in ("reference", "paper", "all four", "traditional", "mujoco") if lab in mods]
    ref = m["spectra"]["models"]["reference"]["low_band_fraction"]
    where = ("mostly in the motion's band: a model or parameter error rather than sensor noise" if min(ref) > 0.5 else
             "spread over the spectrum: mostly noise")
    return ("RMS error against the measured torques per leg (N·m): " + "; ".join(part(lab) for lab in shown) +
            f". Best: {m['best_model']}. The reference's residual is {where} "
            f"({', '.join(f'{100 * x:.0f} %' for x in ref)} of its power below {m['spectra']['low_band_hz']:g} Hz).")


def _tables(r: MeasuredRun) -> dict[str, tuple[list[str], list[list[str]]]]:
    m = r.metrics
    s, f = m["sampling"], m["filter"]
    out = {}
    out["run"] = (["quantity", "value"], [
        ["log", m["run"]["log"]], ["log SHA-256", str(m["run"]["log_sha256"])], ["parameters", m["run"]["params"]],
        ["sampling", sampling_text(m)], ["filter", filter_text(m)], ["documented accuracy of the filter", f["documented_accuracy"]],
        ["samples near rest (a joint rate within 3 noise deviations of 0: the sign of Coulomb friction uncertain)",
         str(m["measured"]["near_rest_samples"])],
        ["MuJoCo", ("evaluated: " if m["mujoco"]["available"] else "skipped: ") + m["mujoco"]["status"]],
        ["peak measured torque per leg (N·m)", ", ".join(_legs(m["measured"]["peak"]))],
        ["grid", f"{s['grid_samples']} samples, step {s['grid_step_s']:.6g} s"]])
    out["params"] = (["key", "value", "unit", "meaning"],
                     [[k, (", ".join(_fmt(x) for x in v["value"]) if isinstance(v["value"], list) else _fmt(v["value"]))
                       + (" (assumed)" if v["assumed"] else ""), v["unit"], DESCRIPTIONS[k]] for k, v in m["parameters"].items()])
    out["models"] = (["model", "RMS err leg 1", "leg 2", "leg 3", "peak err leg 1", "leg 2", "leg 3", "corr leg 1", "leg 2",
                      "leg 3", "RMS / peak τ (worst leg)"],
                     [[lab] + _legs(v["rms_error"]) + _legs(v["max_error"]) + [f"{c:.4f}" for c in v["correlation"]]
                      + [f"{100 * max(v['rms_error_relative']):.2f} %"] for lab, v in m["models"].items()])
    sp = m["spectra"]
    out["spectra"] = (["model", "PSD peak at, leg 1 (Hz)", "leg 2", "leg 3", f"power ≤ {sp['low_band_hz']:g} Hz, leg 1", "leg 2", "leg 3"],
                      [[lab] + [f"{x:.3g}" for x in v["peak_frequency_hz"]] + [f"{100 * x:.1f} %" for x in v["low_band_fraction"]]
                       for lab, v in sp["models"].items()])
    out["terms"] = (["term", "leg", "ref peak", "ref RMS", "paper peak", "paper RMS", "diff max", "diff RMS", "diff / peak τ"],
                    [[row["term"], str(row["leg"])] + [_fmt(row[k]) for k in ("reference_peak", "reference_rms", "model_peak",
                                                                                 "model_rms", "diff_max", "diff_rms")]
                     + [f"{100 * row['diff_relative']:.2f} %"] for row in m["terms"]])
    e = m["rod_effect"]
    out["rod_effect"] = (["leg", "peak without rod", "peak with", "change", "RMS without", "RMS with", "change", "source"],
                         [[str(i + 1), _fmt(e["peak_without"][i]), _fmt(e["peak_with"][i]), f"{e['peak_increase_percent'][i]:+.1f} %",
                           _fmt(e["rms_without"][i]), _fmt(e["rms_with"][i]), f"{e['rms_increase_percent'][i]:+.1f} %", e["source"]]
                          for i in range(3)])
    if m["without_rod"] is not None:
        w = m["without_rod"]
        out["without_rod"] = (["model (robot without rod)", "RMS err leg 1", "leg 2", "leg 3", "peak err leg 1", "leg 2", "leg 3",
                               "corr leg 1", "leg 2", "leg 3"],
                              [[lab] + _legs(v["rms_error"]) + _legs(v["max_error"]) + [f"{c:.4f}" for c in v["correlation"]]
                               for lab, v in w["models"].items()])
    return out


def _sections(r: MeasuredRun) -> list[tuple[str, list[str], list[str], str]]:
    """(title, table keys, figure names, text) of each section."""
    wr = r.without_rod is not None
    return [
        ("1. The log and how it was processed", ["run"], ["platform_motion", "joint_motion"],
         ("Every model is evaluated on the platform motion recovered from the measured joint angles: the pose by forward "
         "kinematics of the measured angles, velocity and acceleration from the filtered joint rates and accelerations.")),
        ("2. Predicted against measured (the paper's Figure 13)", ["models"], ["fig13_predicted_vs_measured", "errors_by_model"],
         ("Errors are predicted − measured; the correlation is Pearson's, of the predicted with the measured torque. "
         "'paper' is the paper's model, '+switch' that model with one of its choices made exact, 'all four' the exact "
         "model written the paper's way (equal to the reference), 'traditional' the paper's model without the rod.")),
        ("3. Residual spectra", ["spectra"], ["residual_spectra"],
         (f"Welch's estimate (Hann window, {r.metrics['spectra']['nperseg']} samples per segment, half overlap, no detrending, "
         f"resolution {r.metrics['spectra']['resolution_hz']:.3g} Hz) of the PSD of measured − predicted. A model's error "
         f"follows the motion and lies below about {LOW_BAND_HZ:g} Hz; sensor noise is spread over the whole spectrum.")),
        ("4. The rod: torques with and without it (the paper's Figure 12)", ["rod_effect"] + (["without_rod"] if wr else []),
         ["fig12_with_without_rod"],
         ("Both measured: this log with the rod, the second log without it (each against time from its first evaluated sample)."
          " The second table compares the models of the robot without its rod with the second log." if wr else
          "PREDICTED, not measured: no log without the rod was given (--measured-without-rod), so the reference's "
          "prediction along this log's motion is shown with and without its rod terms.")),
        ("5. Term by term: reference against the paper's model along the recovered motion", ["terms"], ["terms_reference"],
         "The same breakdown as for planned trajectories (compare.term_table)."),
        ("6. Parameters", ["params"], [], ""),
    ]


# ------------------------------------------------------------------------------------------- writing
def write(r: MeasuredRun, out_dir: str | Path) -> Path:
    """Write the run's report into ``out_dir`` atomically (replacing a previous report there)."""
    out_dir = Path(out_dir)
    with files.atomic_dir(out_dir) as tmp:
        _write_into(r, tmp)
    return out_dir


def _write_csvs(r: MeasuredRun, d: Path) -> None:
    t, m = r.t, r.measured
    files.write_torques(d / "torques_measured.csv", t, m.tau)
    for p in r.predictions.values():
        files.write_torques(d / f"torques_{p.slug}.csv", t, p.tau)
    r.ref_terms.write(d / "terms_reference.csv")
    r.paper_terms.write(d / "terms_paper.csv")
    files.write_trajectory(d / "motion_recovered.csv", m.rec.traj)
    files.write_joints(d / "joints_recovered.csv", t, m.rec.theta, m.rec.dtheta, m.rec.ddtheta)
    f = next(iter(r.spectra.values()))[0]
    header = ["f_hz"] + [f"{r.predictions[lab].slug}_{i}" for lab in r.spectra for i in (1, 2, 3)]
    files.write_csv(d / "residual_spectra.csv", header, np.column_stack([f] + [P for _, P in r.spectra.values()]))
    if r.without_rod is not None:
        w = r.without_rod
        files.write_torques(d / "torques_measured_without_rod.csv", w.measured.rec.traj.t, w.measured.tau)
        files.write_trajectory(d / "motion_recovered_without_rod.csv", w.measured.rec.traj)
        for p in w.predictions.values():
            files.write_torques(d / f"torques_{p.slug}_without_rod.csv", w.measured.rec.traj.t, p.tau)


def _write_into(r: MeasuredRun, d: Path) -> None:
    (d / "figures").mkdir()
    _write_csvs(r, d)
    files.write_text_atomic(d / "metrics.json", json.dumps(r.metrics, indent=1) + "\n")
    captions = plots.save_all(_figures(r), d / "figures")
    tables = _tables(r)
    m = r.metrics
    v = m["run"]["versions"]
    title = f"Validation against measurements: `{Path(m['run']['log']).name}` with `{m['run']['params']}`"
    meta = (f"deltarod {v['deltarod']}, Pinocchio {v['pinocchio']}, numpy {v['numpy']}, Python {v['python']}; {m['run']['date']}; "
            f"{m['run']['samples']} samples over {m['run']['duration_s']:.3g} s; command: `{m['run']['command']}`")
    md = [f"# {title}", "", "**" + headline(m) + "**", "", "Sampling: " + sampling_text(m), "", "Filter: " + filter_text(m), "", meta, ""]
    for sec, keys, fig_names, text in _sections(r):
        md += ["", f"## {sec}", ""] + ([text, ""] if text else [])
        for k in keys:
            md += [_md_table(*tables[k]), ""]
        md += [f"![{captions[f]}](figures/{f}.png)\n\n*{captions[f]}*\n" for f in fig_names]
    md += ["", "## 7. Files", "", _files_text(r)]
    files.write_text_atomic(d / "report.md", "\n".join(md) + "\n")
    body = [f"<h1>{html.escape(title.replace('`', ''))}</h1>", f"<p class='headline'>{html.escape(headline(m))}</p>",
            f"<p><b>Sampling:</b> {html.escape(sampling_text(m))}</p>", f"<p><b>Filter:</b> {html.escape(filter_text(m))}</p>",
            f"<p class='meta'>{html.escape(meta)}</p>"]
    for sec, keys, fig_names, text in _sections(r):
        body.append(f"<h2>{html.escape(sec)}</h2>")
        if text:
            body.append(f"<p>{html.escape(text)}</p>")
        body += [report._html_table(*tables[k]) for k in keys]
        for f in fig_names:
            data = base64.b64encode((d / "figures" / f"{f}.png").read_bytes()).decode()
            body.append(f"<figure><img alt='{html.escape(captions[f])}' src='data:image/png;base64,{data}'/>"
                        f"<figcaption>{html.escape(captions[f])}</figcaption></figure>")
    body += ["<h2>7. Files</h2>", f"<p>{html.escape(_files_text(r))}</p>"]
    files.write_text_atomic(d / "report.html", report._page(f"deltarod measured validation — {Path(m['run']['log']).name}, "
                                                                f"{m['run']['params']}", body))


_md_table = report._md_table


def _files_text(r: MeasuredRun) -> str:
    names = ", ".join(f"`torques_{p.slug}.csv`" for p in r.predictions.values())
    extra = (" The log without the rod: `torques_measured_without_rod.csv`, `motion_recovered_without_rod.csv`, "
             "`torques_reference_without_rod.csv`, `torques_traditional_without_rod.csv`." if r.without_rod is not None else "")
    return ("Every number follows from these files (all on the evaluated samples): the measured torques "
            "`torques_measured.csv`; the predictions " + names + "; the terms `terms_reference.csv`, `terms_paper.csv`; the "
            "recovered motion `motion_recovered.csv` (platform) and `joints_recovered.csv` (joints); the residual PSDs "
            "`residual_spectra.csv` (column `<model>_<leg>`, (N·m)²/Hz); all numbers in `metrics.json` (keys: docs/measured.md)."
            + extra)


def summary_table(m: dict) -> str:
    """Terminal summary: one line per model."""
    head = f"{'model':<16} {'RMS error per leg (N·m)':>30} {'peak error per leg (N·m)':>30} {'correlation':>22}"
    lines = [head, "-" * len(head)]
    for lab, v in m["models"].items():
        lines.append(f"{lab:<16} {' '.join(f'{x:9.4f}' for x in v['rms_error']):>30} {' '.join(f'{x:9.4f}' for x in v['max_error']):>30} "
                     f"{' '.join(f'{x:7.4f}' for x in v['correlation']):>22}")
    return "\n".join(lines)
