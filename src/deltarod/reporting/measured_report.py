"""The report of a validation against measurements (:mod:`deltarod.analysis.measured`): figures, tables and text.

:func:`write` writes, atomically (a failed run leaves nothing behind): ``report.html`` (self-contained),
``report.md`` + ``figures/*.png``, ``metrics.json`` (keys in docs/measured.md) and the CSVs behind every number.
"""

from __future__ import annotations

import contextlib
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..analysis import compare
from ..analysis.measured import LOW_BAND_HZ, MeasuredRun
from ..core import figures, files, stream
from ..core.figures import LEG_COLORS, fig_legend, legend, lines, plt
from ..core.figures import figure as figure_function
from ..core.params import DESCRIPTIONS
from ..core.terms import TERM_NAMES
from . import plots
from .pages import markdown_page
from .tables import fmt as _fmt
from .tables import md_table as _md_table

# ------------------------------------------------------------------------------------------- figures
SHOWN = ("reference", "paper", "traditional", "mujoco")
STYLE = {
    "reference": ("tab:red", "-"),
    "paper": ("tab:blue", "--"),
    "traditional": ("tab:green", ":"),
    "mujoco": ("tab:purple", "-."),
}


@figure_function
def fig_predicted_vs_measured(r: MeasuredRun, title: str):
    """The paper's Figure 13: predicted against measured torques per leg, with the residuals below."""
    fig, axs = plt.subplots(2, 3, figsize=(13, 6.4), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    t = r.t
    for i in range(3):
        axs[1, i].sharey(axs[1, 0])
        shown = [lab for lab in SHOWN if lab in r.predictions]
        # models that coincide (the reference and MuJoCo) are drawn over each other with a note (core.figures.lines)
        top = [("measured", r.measured.tau[:, i], {"color": "0.3", "lw": 1.4})]
        top += [
            (f"predicted: {lab}", r.predictions[lab].tau[:, i], {"color": STYLE[lab][0], "ls": STYLE[lab][1], "lw": 1})
            for lab in shown
        ]
        lines(axs[0, i], t, top)
        bottom = [
            (lab, r.predictions[lab].tau[:, i] - r.measured.tau[:, i], {"color": STYLE[lab][0], "ls": STYLE[lab][1], "lw": 0.8})
            for lab in shown
        ]
        lines(axs[1, i], t, bottom)
        axs[0, i].set_title(f"leg {i + 1}")
        axs[0, i].set_ylabel("τ (N·m)")
        axs[1, i].set_ylabel("predicted − measured (N·m)")
        axs[1, i].set_xlabel("t (s)")
    fig_legend(fig, axs[0, 0])
    fig.suptitle(f"Predicted against measured actuator torques (the paper's Figure 13), residuals on one scale — {title}")
    return fig


@figure_function
def fig_with_without_rod(r: MeasuredRun, title: str):
    """The paper's Figure 12: torques with and without the rod, measured when a second log is given, else the
    reference's prediction with and without its rod terms (labelled as predicted)."""
    fig, axs = plt.subplots(1, 3, figsize=(13, 4.4), sharey=True)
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
            ax.plot(
                t, compare.without_rod(r.ref_terms)[:, i], "--", color="tab:blue", label="2: without rod (PREDICTED, reference)"
            )
        with_rod, without = (
            (r.measured.tau[:, i], r.without_rod.measured.tau[:, i])
            if r.without_rod is not None
            else (r.ref_terms.total[:, i], compare.without_rod(r.ref_terms)[:, i])
        )
        change = 100.0 * (np.abs(with_rod).max() / max(float(np.abs(without).max()), 1e-300) - 1.0)
        ax.set_title(f"leg {i + 1}: peak {change:+.0f} % with the rod")
        ax.set_xlabel("t from the first evaluated sample (s)")
    axs[0].set_ylabel("τ (N·m)")
    fig_legend(fig, axs[0])
    what = (
        "measured, two logs"
        if r.without_rod is not None
        else "\nPREDICTED by the reference, not measured: no log without the rod was given (--measured-without-rod)"
    )
    fig.suptitle(f"Actuator torques with and without the telescopic rod (the paper's Figure 12), {what} — {title}")
    return fig


@figure_function
def fig_spectra(r: MeasuredRun, title: str):
    """Welch PSD of measured − predicted per leg, for the main models."""
    fig, axs = plt.subplots(1, 3, figsize=(13, 4.3), sharey=True)
    for i in range(3):
        ax = axs[i]
        shown = [lab for lab in SHOWN if lab in r.spectra]
        if shown:  # one frequency grid (one log); models that coincide are drawn over each other with a note
            f = r.spectra[shown[0]][0]
            series = [
                (lab, np.maximum(r.spectra[lab][1][1:, i], 1e-30), {"color": STYLE[lab][0], "ls": STYLE[lab][1], "lw": 1})
                for lab in shown
            ]
            lines(ax, f[1:], series)
        ax.set_yscale("log")
        ax.axvline(LOW_BAND_HZ, color="0.5", lw=0.8)
        ax.set_xscale("log")
        ax.set_title(f"leg {i + 1}")
        ax.set_xlabel("frequency (Hz)")
        ax.grid(alpha=0.3, which="both")
    axs[0].set_ylabel("PSD of measured − predicted ((N·m)²/Hz)")
    fig_legend(fig, axs[0])
    fig.suptitle(f"Residual spectra (Welch); the grey line is the motion's band edge {LOW_BAND_HZ:g} Hz — {title}")
    return fig


@figure_function
def fig_errors(r: MeasuredRun, title: str):
    """RMS error against the measurement per model and leg."""
    labels = list(r.metrics["models"])
    err = np.array([r.metrics["models"][lab]["rms_error"] for lab in labels])
    fig, ax = plt.subplots(figsize=(11, 3.9))
    x = np.arange(len(labels))
    for i in range(3):
        ax.bar(x + (i - 1) * 0.27, np.maximum(err[:, i], 1e-16), 0.27, color=LEG_COLORS[i], label=f"leg {i + 1}")
    ax.set_xticks(x, labels, rotation=15)
    ax.set_xlabel("model")
    ax.set_ylabel("RMS(measured − predicted) (N·m)")
    ax.grid(alpha=0.3, axis="y")
    legend(ax, "right")
    ax.set_title(f"Each model against the measurement — {title}")
    return fig


@figure_function
def fig_joints(r: MeasuredRun, title: str):
    """The joint motion as filtered: angles, rates, accelerations."""
    rec = r.measured.rec
    fig, axs = plt.subplots(1, 3, figsize=(13, 4.0), sharex=True)
    for ax, y, lab in zip(
        axs,
        (rec.theta, rec.dtheta, rec.ddtheta),
        ("θ (rad), as measured", "dθ/dt (rad/s), filtered", "d²θ/dt² (rad/s²), filtered"),
    ):
        lines(ax, rec.traj.t, [(f"leg {i + 1}", y[:, i], {"color": LEG_COLORS[i]}) for i in range(3)])
        ax.set_xlabel("t (s)")
        ax.set_ylabel(lab)
    fig_legend(fig, axs[0])
    f = r.measured.filter
    fig.suptitle(
        f"Joint motion, Savitzky-Golay {f['window_s']:g} s ({f['window_samples']} samples), order {f['order']} — {title}"
    )
    return fig


def _figures(r: MeasuredRun) -> list[tuple[str, str, object]]:
    title = f"{Path(r.measured.log.source).name}, {r.params_name}"
    tr = r.measured.rec.traj
    fig12 = "Actuator torques with and without the rod (the paper's Figure 12): " + (
        "both measured" if r.without_rod is not None else "PREDICTED by the reference, no log without the rod was given"
    )
    return [
        (
            "platform_motion",
            (
                "Platform motion recovered from the joint log (forward kinematics of the measured angles, "
                "rates and accelerations of the filtered ones)"
            ),
            lambda: plots.platform_motion(tr.t, tr.p, tr.v, tr.a, title + ", recovered"),
        ),
        ("joint_motion", "Joint motion: measured angles, filtered rates and accelerations", lambda: fig_joints(r, title)),
        (
            "fig13_predicted_vs_measured",
            "Predicted against measured torques per leg (the paper's Figure 13), residuals below",
            lambda: fig_predicted_vs_measured(r, title),
        ),
        ("errors_by_model", "RMS error of each model against the measurement, per leg", lambda: fig_errors(r, title)),
        ("residual_spectra", "Spectra of measured − predicted per leg (Welch)", lambda: fig_spectra(r, title)),
        ("fig12_with_without_rod", fig12, lambda: fig_with_without_rod(r, title)),
        (
            "terms_reference",
            "The reference's torque along the recovered motion split into the specification's terms",
            lambda: plots.stacked_terms(tr.t, {k: r.ref_terms[k] for k in TERM_NAMES}, title),
        ),
    ]


# ------------------------------------------------------------------------------------------- text
def _legs(x: list[float], fmt=_fmt) -> list[str]:
    return [fmt(v) for v in x]


def time_text(t: float, step: float) -> str:
    """A time stamp ``t`` s to a tenth of the log's ``step`` s, in fixed point: ``1700000000.012`` (a Unix-epoch
    time), not ``1.7e+09``; ``0.012``, ``0.6`` on a log from 0."""
    decimals = max(0, math.ceil(-math.log10(step / 10))) if step > 0 and math.isfinite(step) else 6
    text = f"{t:.{decimals}f}"
    return text.rstrip("0").rstrip(".") if "." in text else text


def sampling_text(m: dict) -> str:
    s = m["sampling"]
    how = (
        f"uniform at {s['rate_hz']:.6g} Hz"
        if s["uniform"]
        else f"NON-UNIFORM (steps {s['step_min_s']:.4g} to {s['step_max_s']:.4g} s, median {s['step_median_s']:.4g} s): "
        f"resampled by {s['resampling']}, {s['grid_rate_hz']:.6g} Hz"
    )
    at = lambda key: time_text(s[key], s["grid_step_s"])  # noqa: E731
    span = time_text(s["log_end_s"] - s["log_start_s"], s["grid_step_s"])
    return (
        f"{s['samples_in_log']} samples over {span} s, from t = {at('log_start_s')} s to {at('log_end_s')} s, {how}; "
        f"{s['evaluated_samples']} samples evaluated, from {at('evaluated_start_s')} to {at('evaluated_end_s')} s "
        f"({s['trimmed_each_end']} left out at each end, where the filter is one-sided)."
    )


def filter_text(m: dict) -> str:
    f = m["filter"]
    sig = ", ".join(f"{x:.2g}" for x in f["angle_noise_estimate_rad"])
    acc = ", ".join(f"{x:.2g}" for x in f["acceleration_noise_estimate_rad_s2"])
    return (
        f"{f['method']}: window {f['window_s']:g} s = {f['window_samples']} samples, polynomial order {f['order']}"
        f"{' (the default)' if f['default'] else ''}. Noise gains: rate {f['noise_gain_rate_per_s']:.4g} s⁻¹, acceleration "
        f"{f['noise_gain_acceleration_per_s2']:.4g} s⁻² per rad of white angle noise. Angle noise estimated from the "
        f"filter's residual (an upper bound: it includes the filter's own error): {sig} rad per leg, so about {acc} "
        f"rad/s² of noise on the joint accelerations."
    )


def headline(m: dict) -> str:
    mods = m["models"]
    part = lambda lab: f"{lab} {', '.join(_legs(mods[lab]['rms_error']))}"
    shown = [lab for lab in ("reference", "paper", "all four", "traditional", "mujoco") if lab in mods]
    ref = m["spectra"]["models"]["reference"]["low_band_fraction"]
    where = (
        "mostly in the motion's band: a model or parameter error rather than sensor noise"
        if min(ref) > 0.5
        else "spread over the spectrum: mostly noise"
    )
    return (
        "RMS error against the measured torques per leg (N·m): "
        + "; ".join(part(lab) for lab in shown)
        + f". Best: {m['best_model']}. The reference's residual is {where} "
        f"({', '.join(f'{100 * x:.0f} %' for x in ref)} of its power below {m['spectra']['low_band_hz']:g} Hz)."
    )


def _tables(r: MeasuredRun) -> dict[str, tuple[list[str], list[list[str]]]]:
    m = r.metrics
    s, f = m["sampling"], m["filter"]
    out = {}
    out["run"] = (
        ["quantity", "value"],
        [
            ["log", m["run"]["log"]],
            ["log SHA-256", str(m["run"]["log_sha256"])],
            ["parameters", m["run"]["params"]],
            ["sampling", sampling_text(m)],
            ["filter", filter_text(m)],
            ["documented accuracy of the filter", f["documented_accuracy"]],
            [
                "samples near rest (a joint rate within 3 noise deviations of 0: the sign of Coulomb friction uncertain)",
                str(m["measured"]["near_rest_samples"]),
            ],
            ["MuJoCo", ("evaluated: " if m["mujoco"]["available"] else "skipped: ") + m["mujoco"]["status"]],
            ["peak measured torque per leg (N·m)", ", ".join(_legs(m["measured"]["peak"]))],
            ["grid", f"{s['grid_samples']} samples, step {s['grid_step_s']:.6g} s"],
        ],
    )
    out["params"] = (
        ["key", "value", "unit", "meaning"],
        [
            [
                k,
                (", ".join(_fmt(x) for x in v["value"]) if isinstance(v["value"], list) else _fmt(v["value"]))
                + (" (assumed)" if v["assumed"] else ""),
                v["unit"],
                DESCRIPTIONS[k],
            ]
            for k, v in m["parameters"].items()
        ],
    )
    out["models"] = (
        [
            "model",
            "RMS err leg 1",
            "leg 2",
            "leg 3",
            "peak err leg 1",
            "leg 2",
            "leg 3",
            "corr leg 1",
            "leg 2",
            "leg 3",
            "RMS / peak τ (worst leg)",
        ],
        [
            [lab]
            + _legs(v["rms_error"])
            + _legs(v["max_error"])
            + [f"{c:.4f}" for c in v["correlation"]]
            + [f"{100 * max(v['rms_error_relative']):.2f} %"]
            for lab, v in m["models"].items()
        ],
    )
    sp = m["spectra"]
    out["spectra"] = (
        ["model", "PSD peak at, leg 1 (Hz)", "leg 2", "leg 3", f"power ≤ {sp['low_band_hz']:g} Hz, leg 1", "leg 2", "leg 3"],
        [
            [lab] + [f"{x:.3g}" for x in v["peak_frequency_hz"]] + [f"{100 * x:.1f} %" for x in v["low_band_fraction"]]
            for lab, v in sp["models"].items()
        ],
    )
    out["terms"] = (
        ["term", "leg", "ref peak", "ref RMS", "paper peak", "paper RMS", "diff max", "diff RMS", "diff / peak τ"],
        [
            [row["term"], str(row["leg"])]
            + [_fmt(row[k]) for k in ("reference_peak", "reference_rms", "model_peak", "model_rms", "diff_max", "diff_rms")]
            + [f"{100 * row['diff_relative']:.2f} %"]
            for row in m["terms"]
        ],
    )
    e = m["rod_effect"]
    out["rod_effect"] = (
        ["leg", "peak without rod", "peak with", "change", "RMS without", "RMS with", "change", "source"],
        [
            [
                str(i + 1),
                _fmt(e["peak_without"][i]),
                _fmt(e["peak_with"][i]),
                f"{e['peak_increase_percent'][i]:+.1f} %",
                _fmt(e["rms_without"][i]),
                _fmt(e["rms_with"][i]),
                f"{e['rms_increase_percent'][i]:+.1f} %",
                e["source"],
            ]
            for i in range(3)
        ],
    )
    if m["without_rod"] is not None:
        w = m["without_rod"]
        out["without_rod"] = (
            [
                "model (robot without rod)",
                "RMS err leg 1",
                "leg 2",
                "leg 3",
                "peak err leg 1",
                "leg 2",
                "leg 3",
                "corr leg 1",
                "leg 2",
                "leg 3",
            ],
            [
                [lab] + _legs(v["rms_error"]) + _legs(v["max_error"]) + [f"{c:.4f}" for c in v["correlation"]]
                for lab, v in w["models"].items()
            ],
        )
    return out


def _sections(r: MeasuredRun) -> list[tuple[str, list[str], list[str], str]]:
    """(title, table keys, figure names, text) of each section."""
    wr = r.without_rod is not None
    return [
        (
            "1. The log and how it was processed",
            ["run"],
            ["platform_motion", "joint_motion"],
            (
                "Every model is evaluated on the platform motion recovered from the measured joint angles: the pose by forward "
                "kinematics of the measured angles, velocity and acceleration from the filtered joint rates and accelerations."
            ),
        ),
        (
            "2. Predicted against measured (the paper's Figure 13)",
            ["models"],
            ["fig13_predicted_vs_measured", "errors_by_model"],
            (
                "Errors are predicted − measured; the correlation is Pearson's, of the predicted with the measured torque. "
                "'paper' is the paper's model, '+switch' that model with one of its choices made exact, 'all four' the exact "
                "model written the paper's way (equal to the reference), 'traditional' the paper's model without the rod."
            ),
        ),
        (
            "3. Residual spectra",
            ["spectra"],
            ["residual_spectra"],
            (
                f"Welch's estimate (Hann window, {r.metrics['spectra']['nperseg']} samples per segment, half overlap, "
                f"no detrending, resolution {r.metrics['spectra']['resolution_hz']:.3g} Hz) of the PSD of measured − predicted. "
                f"A model's error follows the motion and lies below about {LOW_BAND_HZ:g} Hz; sensor noise is spread over "
                "the whole spectrum."
            ),
        ),
        (
            "4. The rod: torques with and without it (the paper's Figure 12)",
            ["rod_effect"] + (["without_rod"] if wr else []),
            ["fig12_with_without_rod"],
            (
                "Both measured: this log with the rod, the second log without it (each against time from its first "
                "evaluated sample)."
                " The second table compares the models of the robot without its rod with the second log."
                if wr
                else "PREDICTED, not measured: no log without the rod was given (--measured-without-rod), so the reference's "
                "prediction along this log's motion is shown with and without its rod terms."
            ),
        ),
        (
            "5. Term by term: reference against the paper's model along the recovered motion",
            ["terms"],
            ["terms_reference"],
            "The same breakdown as for planned trajectories (compare.term_table).",
        ),
        ("6. Parameters", ["params"], [], ""),
    ]


# ------------------------------------------------------------------------------------------- writing
def write(r: MeasuredRun, out_dir: str | Path) -> Path:
    """Write the run's report into ``out_dir`` atomically (replacing a previous report there)."""
    out_dir = Path(out_dir)
    with files.atomic_dir(out_dir) as tmp:
        _write_into(r, tmp)
    return out_dir


def write_streamed(
    compute: Callable[[Callable[[str, list[str]], stream.Writer]], MeasuredRun], out_dir: str | Path
) -> MeasuredRun:
    """Write the report of a run computed by ``compute(sink)`` (:func:`deltarod.analysis.measured_stream.run`), which
    writes its per-sample CSV files through ``sink(name, header)`` into the report's folder as it goes; the report
    (its figures from the run's decimated series) is written after it, all of it atomically."""
    out_dir = Path(out_dir)
    with files.atomic_dir(out_dir) as tmp:
        with contextlib.ExitStack() as stack:
            r = compute(lambda name, header: stack.enter_context(stream.writer(tmp / name, header)))
        _write_into(r, tmp, csvs=False)
    return r


def _write_spectra(r: MeasuredRun, d: Path) -> None:
    f = next(iter(r.spectra.values()))[0]
    header = ["f_hz"] + [f"{r.predictions[lab].slug}_{i}" for lab in r.spectra for i in (1, 2, 3)]
    files.write_csv(d / "residual_spectra.csv", header, np.column_stack([f] + [P for _, P in r.spectra.values()]))


def _write_csvs(r: MeasuredRun, d: Path) -> None:
    t, m = r.t, r.measured
    files.write_torques(d / "torques_measured.csv", t, m.tau)
    for p in r.predictions.values():
        files.write_torques(d / f"torques_{p.slug}.csv", t, p.tau)
    r.ref_terms.write(d / "terms_reference.csv")
    r.paper_terms.write(d / "terms_paper.csv")
    files.write_trajectory(d / "motion_recovered.csv", m.rec.traj)
    files.write_joints(d / "joints_recovered.csv", t, m.rec.theta, m.rec.dtheta, m.rec.ddtheta)
    _write_spectra(r, d)
    if r.without_rod is not None:
        w = r.without_rod
        files.write_torques(d / "torques_measured_without_rod.csv", w.measured.rec.traj.t, w.measured.tau)
        files.write_trajectory(d / "motion_recovered_without_rod.csv", w.measured.rec.traj)
        for p in w.predictions.values():
            files.write_torques(d / f"torques_{p.slug}_without_rod.csv", w.measured.rec.traj.t, p.tau)


def _write_into(r: MeasuredRun, d: Path, csvs: bool = True) -> None:
    (d / "figures").mkdir()
    if csvs:
        _write_csvs(r, d)
    else:  # written as the run was computed (write_streamed): the spectra are known only at its end
        _write_spectra(r, d)
    files.write_text_atomic(d / "metrics.json", json.dumps(r.metrics, indent=1) + "\n")
    captions = figures.save_all(_figures(r), d / "figures")
    tables = _tables(r)
    m = r.metrics
    v = m["run"]["versions"]
    title = f"Validation against measurements: `{Path(m['run']['log']).name}` with `{m['run']['params']}`"
    meta = (
        f"deltarod {v['deltarod']}, Pinocchio {v['pinocchio']}, numpy {v['numpy']}, Python {v['python']}; {m['run']['date']}; "
        f"{m['run']['samples']} samples over {m['run']['duration_s']:.3g} s; command: `{m['run']['command']}`"
    )
    md = [
        f"# {title}",
        "",
        "**" + headline(m) + "**",
        "",
        "Sampling: " + sampling_text(m),
        "",
        "Filter: " + filter_text(m),
        "",
        meta,
        "",
    ]
    for sec, keys, fig_names, text in _sections(r):
        md += ["", f"## {sec}", ""] + ([text, ""] if text else [])
        for k in keys:
            md += [_md_table(*tables[k]), ""]
        md += [f"![{captions[f]}](figures/{f}.png)\n\n*{captions[f]}*\n" for f in fig_names]
    md += ["", "## 7. Files", "", _files_text(r)]
    text = "\n".join(md) + "\n"
    files.write_text_atomic(d / "report.md", text)
    files.write_text_atomic(
        d / "report.html",
        markdown_page(f"deltarod measured validation — {Path(m['run']['log']).name}, {m['run']['params']}", text, d),
    )


def _files_text(r: MeasuredRun) -> str:
    names = ", ".join(f"`torques_{p.slug}.csv`" for p in r.predictions.values())
    extra = (
        " The log without the rod: `torques_measured_without_rod.csv`, `motion_recovered_without_rod.csv`, "
        "`torques_reference_without_rod.csv`, `torques_traditional_without_rod.csv`."
        if r.without_rod is not None
        else ""
    )
    return (
        "Every number follows from these files (all on the evaluated samples): the measured torques "
        "`torques_measured.csv`; the predictions " + names + "; the terms `terms_reference.csv`, `terms_paper.csv`; the "
        "recovered motion `motion_recovered.csv` (platform) and `joints_recovered.csv` (joints); the residual PSDs "
        "`residual_spectra.csv` (column `<model>_<leg>`, (N·m)²/Hz); all numbers in `metrics.json` (keys: docs/measured.md)."
        + extra
    )


def summary_table(m: dict) -> str:
    """Terminal summary: one line per model."""
    head = f"{'model':<16} {'RMS error per leg (N·m)':>30} {'peak error per leg (N·m)':>30} {'correlation':>22}"
    lines = [head, "-" * len(head)]
    for lab, v in m["models"].items():
        lines.append(
            f"{lab:<16} {' '.join(f'{x:9.4f}' for x in v['rms_error']):>30} {' '.join(f'{x:9.4f}' for x in v['max_error']):>30} "
            f"{' '.join(f'{x:7.4f}' for x in v['correlation']):>22}"
        )
    return "\n".join(lines)
