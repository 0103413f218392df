"""The identification report: ``identified.yaml``, ``report.md`` with its figures (the paper's Figure 13, the
estimates against the truth, the regressors' singular values, the fit's residuals), ``identification.json`` and
``verification.csv``, for an identification of :mod:`deltarod.analysis.identification`."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.identification import Identification, Verification, base_table, estimate_table, to_params
from ..analysis.identification import covariance as cov_mod
from ..core import figures, files, output
from ..core import params as P
from ..core.errors import DeltarodError
from ..core.figures import LEG_COLORS, fig_legend, legend, lines, plt
from ..core.figures import figure as figure_function
from ..core.params import Params
from . import tables
from .pages import markdown_page


def _fmt(x: float | None, digits: int = 4) -> str:
    """The identification report's numbers: 4 significant digits, scientific outside [1e-3, 1e5)."""
    return tables.fmt(x, digits, upper=1e5)


@figure_function
def _figure_verification(v: Verification, title: str):
    fig, axs = plt.subplots(2, 3, figsize=(13, 5.9), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    for i in range(3):
        axs[1, i].sharey(axs[1, 0])
        ax = axs[0, i]
        lines(
            ax,
            v.t,
            [
                ("1: predicted τ", v.predicted[:, i], {"color": LEG_COLORS[i]}),
                ("2: measured τ", v.measured[:, i], {"color": "k", "ls": "--", "lw": 1}),
            ],
        )
        ax.set_title(f"({'abc'[i]}) joint {i + 1}: RMS error {v.rms[i]:.3g} N·m")
        ax.set_ylabel("τ (N·m)")
        axs[1, i].plot(v.t, v.error[:, i], color=LEG_COLORS[i])
        axs[1, i].set_ylabel("predicted − measured (N·m)")
        axs[1, i].set_xlabel("t (s)")
    fig_legend(fig, axs[0, 0])
    fig.suptitle(f"Predicted against measured actuator torques (the paper's Figure 13), errors on one scale — {title}")
    return fig


@figure_function
def _figure_estimates(rows: list[dict], title: str):
    rows = [r for r in rows if r.get("truth") not in (None, 0.0) and math.isfinite(r.get("relative", math.nan))]
    fig, ax = plt.subplots(figsize=(10, 3.8))
    x = np.arange(len(rows))
    rel = np.array([100 * r["relative"] for r in rows])
    err = np.array([300 * r["std"] / abs(r["truth"]) if math.isfinite(r["std"]) else 0.0 for r in rows])
    ax.bar(x, rel, color=["tab:red" if r["significant"] else "tab:blue" for r in rows])
    ax.errorbar(x, rel, yerr=err, fmt="none", ecolor="k", capsize=4, label="± 3 std")
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xticks(x, [r["name"] for r in rows])
    ax.set_xlabel("parameter")
    ax.set_ylabel("(estimate − truth) / truth (%)")
    ax.grid(alpha=0.3, axis="y")
    legend(ax, "right")
    ax.set_title(f"Identified against true values (red: beyond 3 std) — {title}", fontsize=10)
    return fig


@figure_function
def _figure_conditioning(ident: Identification, title: str):
    fig, ax = plt.subplots(figsize=(10, 3.6))
    for step in ident.steps:
        s = step.fit.singular_values
        ax.semilogy(
            np.arange(1, s.size + 1),
            np.maximum(s / s[0], 1e-17),
            "o-",
            label=f"{step.label.split(':')[0]}: cond {_fmt(step.fit.cond_normalized, 3)}",
        )
    ax.set_xlabel("singular value #")
    ax.set_ylabel("σ_k / σ_1 (unit-norm columns)")
    legend(ax, "right")
    ax.set_title(f"Singular values of the regressors — {title}", fontsize=10)
    return fig


@figure_function
def _figure_fit(ident: Identification, title: str):
    n = len(ident.data)
    fig, axs = plt.subplots(n, 1, figsize=(12, 3.0 * n), squeeze=False)
    for ax, (Y, tau), step in zip(axs[:, 0], ident.data, ident.steps):
        pred = Y.predict(ident.values)
        lines(ax, Y.t, [(f"leg {i + 1}", tau[:, i] - pred[:, i], {"color": LEG_COLORS[i], "lw": 0.8}) for i in range(3)])
        ax.set_title(
            f"{step.label}: measured − identified model on the identification data "
            f"(RMS {np.sqrt(np.mean((tau - pred) ** 2)):.3g} N·m)",
            fontsize=9,
        )
        ax.set_ylabel("residual (N·m)")
        ax.set_xlabel("t (s)")
        legend(ax, "right")
    fig.suptitle(f"Residuals of the fit — {title}")
    return fig


def report_data(
    ident: Identification,
    truth: Params | None = None,
    verification: Verification | None = None,
    params_result: tuple[Params | None, list[str], str | None] | None = None,
    command: str = "",
) -> dict:
    """Every number of the identification report, machine-readable (``identification.json``): since schema
    ``/2`` also ``covariance``, the estimates' covariance over the parameter keys
    (:mod:`deltarod.analysis.identification.covariance`)."""
    rows = estimate_table(ident, truth)
    out: dict[str, Any] = {
        "schema": cov_mod.SCHEMA,
        "command": command,
        "model": ident.model,
        "fix": sorted(ident.fix),
        "steps": [
            {
                "label": s.label,
                "measurement": s.measurement,
                "samples": s.samples,
                "space": s.space,
                "parameters": list(s.names),
                "rows": s.fit.rows,
                "rank": s.fit.rank,
                "cond": s.fit.cond,
                "cond_normalized": s.fit.cond_normalized,
                "cond_base": s.fit.cond_base,
                "sigma": s.fit.sigma,
                "residual_rms": s.fit.residual_rms,
                "identifiable": dict(zip(s.names, s.fit.identifiable)),
                "base_parameters": [{"expression": b.expression, "value": b.value, "std": b.std} for b in s.fit.base],
            }
            for s in ident.steps
        ],
        "estimates": rows,
    }
    if ident.cov is not None:
        prm = params_result[0] if params_result is not None else None
        out["covariance"] = cov_mod.key_covariance(ident, prm).to_dict(ident)
    if verification is not None:
        out["verification"] = {
            "measurement": verification.name,
            "rms": verification.rms.tolist(),
            "max": verification.max.tolist(),
            "peak": verification.peak.tolist(),
        }
    if params_result is not None:
        prm, notes, error = params_result
        out["params_file"] = {"written": prm is not None, "notes": notes, "error": error}
    return out


#: The identified parameter file of a report folder.
PARAMETER_FILE = "identified.yaml"


class KeptEarlier(DeltarodError):
    """An identification that gives no parameter set, not written over a folder that holds an earlier one's
    parameter file (the folder is left as it was): ``reason`` why there is no parameter set, ``folder`` the folder."""

    def __init__(self, reason: str, folder: str):
        super().__init__(
            f"no parameter file written: {reason}; {folder} is left as it was, with the parameter file of an earlier "
            f"identification ({Path(folder) / PARAMETER_FILE}): give another folder for this run's report"
        )
        self.reason = reason
        self.folder = folder


def write_report(
    ident: Identification,
    out_dir: str | Path,
    *,
    truth: Params | None = None,
    truth_name: str = "truth",
    base_name: str = "base",
    verification: Verification | None = None,
    command: str = "",
    clamp: bool = False,
) -> tuple[Params | None, str | None]:
    """Write ``out_dir``: ``identified.yaml`` (when the result is a valid parameter set), ``report.md`` with
    ``figures/*.png``, ``identification.json`` and ``verification.csv``. Returns the identified parameters
    (or None) and the error that prevented them (or None). Written as a whole or not at all; a run into
    the folder of an earlier one replaces it completely (:func:`deltarod.core.output.atomic_dir`), except that a
    result with no parameter set never replaces one with a parameter file: it raises :class:`KeptEarlier`, the
    folder left as it was (into a new folder, or over an earlier failure's report, its report is written)."""
    try:
        prm, notes = to_params(ident, clamp=clamp)
        error = None
    except DeltarodError as exc:
        prm, notes, error = None, [], str(exc)
    if error is not None and PARAMETER_FILE in output.own_files(out_dir):
        raise KeptEarlier(error, str(out_dir))
    with files.atomic_dir(out_dir) as out:
        _write_report_into(out, ident, (prm, notes, error), truth, truth_name, base_name, verification, command)
    return prm, error


def _write_report_into(
    out: Path,
    ident: Identification,
    params_result: tuple[Params | None, list[str], str | None],
    truth: Params | None,
    truth_name: str,
    base_name: str,
    verification: Verification | None,
    command: str,
) -> None:
    (out / "figures").mkdir()
    prm, notes, error = params_result
    if prm is not None:
        P.save(prm, out / PARAMETER_FILE)
    title = f"model {ident.model}" + (f", virtual robot {truth_name}" if truth is not None else "")
    rows = estimate_table(ident, truth)
    figs = []
    if verification is not None:
        figures.save(_figure_verification(verification, f"{verification.name}, {title}"), out / "figures" / "verification.png")
        figs.append(
            (
                "verification.png",
                f"Verification on `{verification.name}`, a motion the model was not fitted to (the paper's Figure 13): the "
                f"identified model predicts the measured torques to an RMS error of "
                + ", ".join(f"{x:.3g}" for x in verification.rms)
                + " N·m per joint.",
            )
        )
        files.write_csv(
            out / "verification.csv",
            ("t", "tau1_measured", "tau2_measured", "tau3_measured", "tau1_predicted", "tau2_predicted", "tau3_predicted"),
            np.column_stack([verification.t, verification.measured, verification.predicted]),
        )
    if truth is not None:
        figures.save(_figure_estimates(rows, title), out / "figures" / "estimates.png")
        biased_names = [r["name"] for r in rows if r.get("identified") and r.get("significant")]
        figs.append(
            (
                "estimates.png",
                "Each identified value against the truth, with ± 3 standard deviations: "
                + (
                    f"{', '.join(biased_names)} biased beyond them (red)."
                    if biased_names
                    else "every one within them (blue) of the truth."
                ),
            )
        )
    figures.save(_figure_conditioning(ident, title), out / "figures" / "conditioning.png")
    figs.append(
        (
            "conditioning.png",
            "Singular values of each step's (column-normalised) regressor: a steep fall marks a parameter the data barely "
            "identify; the legend gives each step's condition number.",
        )
    )
    figures.save(_figure_fit(ident, title), out / "figures" / "residuals.png")
    figs.append(
        ("residuals.png", "What the fit leaves on the identification data: measured − identified model, per step and leg.")
    )

    md = [f"# Identification — model `{ident.model}`", ""]
    if command:
        md += [f"Command: `{command}`", ""]
    md += [
        f"Model: `{ident.model}` (switches: {', '.join(sorted(ident.fix)) or 'none'}). Base parameter set "
        f"(geometry, g, and every value not identified): `{base_name}`."
        + (f" Virtual robot (truth): `{truth_name}`." if truth is not None else ""),
        "",
    ]
    md += [
        "Steps: "
        + "; ".join(
            f"{s.label} from `{s.measurement}` ({s.samples} samples" + (", xi-space of eq. 44" if s.space == "xi" else "") + ")"
            for s in ident.steps
        )
        + ".",
        "",
    ]
    md += [
        "## 1. Estimates",
        "",
        "I_u is identified (the paper's Table 2); I_m = I_u − m_a a²/3 − m_b a² (eq. 36) is derived. A "
        "standard deviation is σ √diag((YᵀY)⁻¹) with σ from the residual; step 2's includes step 1's, propagated. "
        "'—' marks a parameter that is not identifiable alone (it keeps the base set's value; see the base "
        "parameters).",
        "",
    ]
    head = ["parameter", "unit", "estimate", "std"]
    if truth is not None:
        head += ["truth", "bias", "bias / std", "bias / truth"]
    table = []
    for r in rows:
        row = [r["name"] + (" (derived)" if r["derived"] else ""), r["unit"], _fmt(r["estimate"], 6), _fmt(r["std"], 3)]
        if truth is not None:
            row += [
                _fmt(r["truth"], 6),
                _fmt(r["bias"], 3),
                _fmt(r["bias_sigmas"], 3),
                "—" if not math.isfinite(r["relative"]) else f"{100 * r['relative']:.3g} %",
            ]
        table.append(row)
    md += [tables.md_table(head, table), ""]
    if truth is not None:
        biased = [r["name"] for r in rows if r["identified"] and r["significant"]]
        md += [
            ("Biased (beyond 3 standard deviations and round-off): " + ", ".join(biased) + ".")
            if biased
            else "Every identified value is within 3 standard deviations (or round-off) of the truth.",
            "",
        ]
    md += ["## 2. Identifiability", ""]
    md += [
        tables.md_table(
            ["step", "parameters", "rows", "rank", "cond(Y)", "cond(Y), unit columns", "cond, base columns", "residual σ (N·m)"],
            [
                [
                    s.label,
                    ", ".join(s.names),
                    str(s.fit.rows),
                    f"{s.fit.rank} of {len(s.names)}",
                    _fmt(s.fit.cond, 4),
                    _fmt(s.fit.cond_normalized, 4),
                    _fmt(s.fit.cond_base, 4),
                    _fmt(s.fit.sigma, 3) + (" (ξ: N and N·m)" if s.space == "xi" else ""),
                ]
                for s in ident.steps
            ],
        ),
        "",
    ]
    combos = [b for b in base_table(ident) if b["combination"]]
    if combos:
        md += [
            "Only these combinations are identifiable (base parameters, by QR with column pivoting):",
            "",
            tables.md_table(
                ["step", "base parameter", "value", "std"],
                [[b["step"], b["expression"], _fmt(b["value"], 6), _fmt(b["std"], 3)] for b in combos],
            ),
            "",
        ]
    else:
        md += ["Every parameter is identifiable alone (full rank).", ""]
    if verification is not None:
        v = verification
        md += [
            f"## 3. Verification on `{v.name}` (the paper's Figure 13)",
            "",
            "The identified model predicts the torques of a trajectory it was not fitted to.",
            "",
            tables.md_table(
                ["leg", "RMS error (N·m)", "max error (N·m)", "peak |τ| (N·m)", "RMS / peak"],
                [
                    [
                        str(i + 1),
                        _fmt(float(v.rms[i]), 3),
                        _fmt(float(v.max[i]), 3),
                        _fmt(float(v.peak[i]), 4),
                        f"{100 * v.rms[i] / v.peak[i]:.3g} %",
                    ]
                    for i in range(3)
                ],
            ),
            "",
        ]
    number = 4 if verification is not None else 3
    md += [f"## {number}. Parameter file", ""]
    if prm is not None:
        md += ["`identified.yaml`: the base set with the identified values (usable as `--params` by every command)."]
        md += [f"- {n}" for n in notes]
    else:
        md += [f"Not written: {error}"]
    md += ["", f"## {number + 1}. Figures", ""]
    for name, caption in figs:
        md += [f"![{caption}](figures/{name})", "", f"*{caption}*", ""]
    text = "\n".join(md)
    files.write_text_atomic(out / "report.md", text)
    files.write_text_atomic(out / "report.html", markdown_page(f"deltarod identification — model {ident.model}", text, out))
    data = report_data(ident, truth, verification, (prm, notes, error), command)
    files.write_text_atomic(out / "identification.json", json.dumps(tables.jsonable(data), indent=1, allow_nan=False))
