"""The report of a study (:mod:`deltarod.analysis.studies`): the study's output folder, written whole, with
``study.json``, the tidy table ``results.parquet`` (``results.csv`` without pyarrow), the figures
``figures/*.png`` and ``summary.md``; the cases' cache ``cases/`` is the analysis's."""

from __future__ import annotations

import concurrent.futures as cf
import json
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch, Rectangle
from matplotlib.ticker import NullLocator

from ..analysis import studies
from ..analysis.studies import RESULT_TERMS, RUNG_LABELS, RUNGS, STATUSES, Collected, Study, Table
from ..core import figures as core_figures
from ..core import files
from ..core import params as params_mod
from ..core.figures import figure as figure_function
from ..core.figures import legend, lines, plt
from ..models import paper_model
from . import tables
from .pages import markdown_page


@dataclass(frozen=True)
class StudyResult:
    """What :func:`run` did: the ``table`` (and its ``table_path``), ``computed`` / ``reused`` case counts,
    ``status_counts``, the ``figures`` and ``summary`` paths, the ``headline`` sentence and ``seconds`` of wall
    time."""

    out: Path
    table: Table
    table_path: Path
    computed: int
    reused: int
    status_counts: Mapping[str, int]
    figures: tuple[Path, ...]
    summary: Path
    headline: str
    seconds: float


def run(
    study: Study,
    out: str | Path,
    executor: cf.Executor | None = None,
    *,
    workers: int | None = None,
    batch: int | None = None,
    progress: bool = True,
    figures: bool = True,
) -> StudyResult:
    """Run ``study`` into directory ``out``: compute the cases not stored yet, storing each as it finishes
    (:func:`deltarod.analysis.studies.compute`, which ``executor``, ``workers``, ``batch`` and ``progress`` are
    passed to); then write the table, the figures (unless ``figures`` is false) and ``summary.md``."""
    t_start = time.perf_counter()
    out = Path(out)
    done = studies.compute(study, out, executor, workers=workers, batch=batch, progress=progress)
    col, todo, reused = done.collected, done.computed, done.reused
    table = col.table()
    headline = _headline(col)
    with files.atomic_dir(out, keep=("cases",)) as tmp:  # the study's outputs: all of them, replacing the earlier ones
        files.write_text_atomic(tmp / "study.json", json.dumps(study.to_dict(), indent=1) + "\n")
        table_path = table.write(tmp / "results")
        figs = tuple(write_figures(col, tmp / "figures")) if figures else ()
        summary = write_summary(col, tmp / "summary.md", figs, table_path)
    final = lambda p: out / p.relative_to(tmp)  # noqa: E731
    counts = {s: int(np.sum(col.status == s)) for s in STATUSES}
    return StudyResult(
        out,
        table,
        final(table_path),
        todo,
        reused,
        counts,
        tuple(final(p) for p in figs),
        final(summary),
        headline,
        time.perf_counter() - t_start,
    )


# ============================================================================================ figures
_SWITCH_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


def _grid(values: Sequence[float]) -> tuple[np.ndarray, float]:
    v = np.asarray(values, dtype=float)
    step = float(np.min(np.diff(v))) if len(v) > 1 else 0.05
    return v, step


def _extent(xs, ys):
    (x, dx), (y, dy) = _grid(xs), _grid(ys)
    return [x[0] - dx / 2, x[-1] + dx / 2, y[0] - dy / 2, y[-1] + dy / 2], dx, dy


def _map_pair(fig, axs, xs, ys, err, cause, bad, xlabel, ylabel, vmax, worst=None):
    """Two panels: the paper model's peak error (N·m) and the switch that removes most of it; ``bad`` cells
    (not ok) hatched."""
    extent, dx, dy = _extent(xs, ys)
    cmap = plt.get_cmap("viridis").with_extremes(bad="white")
    im = axs[0].imshow(
        np.ma.masked_invalid(err),
        origin="lower",
        extent=extent,
        cmap=cmap,
        vmin=0,
        vmax=vmax,
        aspect="auto",
        interpolation="nearest",
    )
    fig.colorbar(im, ax=axs[0], label="paper model: max |τ − τ_ref| (N·m)")
    ccmap = ListedColormap(_SWITCH_COLORS).with_extremes(bad="white")
    axs[1].imshow(
        np.ma.masked_less(cause.astype(float), 0),
        origin="lower",
        extent=extent,
        cmap=ccmap,
        vmin=-0.5,
        vmax=len(_SWITCH_COLORS) - 0.5,
        aspect="auto",
        interpolation="nearest",
    )
    handles = [Patch(color=c, label=s) for c, s in zip(_SWITCH_COLORS, paper_model.SWITCHES)]
    if bad.any():
        handles.append(Patch(facecolor="white", edgecolor="0.3", hatch="xx", label="unreachable"))
    axs[1].legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    for ax in axs:
        for j, i in zip(*np.nonzero(bad)):
            ax.add_patch(Rectangle((xs[i] - dx / 2, ys[j] - dy / 2), dx, dy, fill=False, hatch="xx", edgecolor="0.35", lw=0))
        if worst is not None:
            ax.plot(*worst, marker="*", color="red", markersize=12, markeredgecolor="k")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
    axs[0].set_title("paper model's largest error (worst leg)")
    axs[1].set_title("switch that removes most of it")


def write_figures(col: Collected, fig_dir: str | Path) -> list[Path]:
    """The study's figures as PNG into ``fig_dir``: workspace maps per z level, speed curves, sweep curves or
    maps. Returns the paths."""
    fig_dir = Path(fig_dir)
    st = col.study
    paths: list[Path] = []
    err, _ = col.paper_error()
    cause = col.main_cause()
    ok = col.status == "ok"
    if st.kind == "workspace" or (st.kind == "sweep" and len(st.coord_names) == 2):
        if st.kind == "workspace":
            xn, yn, xs, ys = "x", "y", st.setting["x_values"], st.setting["y_values"]
            levels: list[tuple[str | None, Any]] = [("z", z) for z in st.setting["z_values"]]
        else:
            (xn, yn), vals = st.coord_names, st.setting["values"]
            xs, ys = vals[st.coord_names[0]], vals[st.coord_names[1]]
            levels = [(None, None)]
        vmax = float(np.nanmax(err)) if ok.any() else 1.0
        ix = {v: i for i, v in enumerate(xs)}
        iy = {v: j for j, v in enumerate(ys)}
        for lname, lval in levels:
            sel = np.ones(len(st.cases), dtype=bool) if lname is None else col.coords[lname] == lval
            E = np.full((len(ys), len(xs)), np.nan)
            K = np.full((len(ys), len(xs)), -1)
            B = np.zeros((len(ys), len(xs)), dtype=bool)
            for c in np.flatnonzero(sel):
                i, j = ix[col.coords[xn][c]], iy[col.coords[yn][c]]
                E[j, i], K[j, i], B[j, i] = err[c], cause[c], not ok[c]
            name = f"workspace_z{lval:+.3f}.png" if st.kind == "workspace" else "sweep.png"
            core_figures.save(map_figure(st, (xn, yn), (list(xs), list(ys)), (E, K, B), vmax, lval), fig_dir / name)
            paths.append(fig_dir / name)
    elif st.kind == "speed":
        core_figures.save(speed_figure(col), fig_dir / "speed.png")
        paths.append(fig_dir / "speed.png")
    else:  # one-parameter sweep
        core_figures.save(sweep_figure(col), fig_dir / "sweep.png")
        paths.append(fig_dir / "sweep.png")
    return paths


@figure_function
def map_figure(st: Study, names: tuple[str, str], values: tuple[list, list], maps, vmax: float, level=None):
    """A workspace level or a two-parameter sweep: the paper model's largest error on the grid and the switch that
    removes most of it (``maps``: error, cause index, not-ok mask, each (len(y), len(x)))."""
    (xn, yn), (xs, ys), (E, K, B) = names, values, maps
    worst = None
    if np.isfinite(E).any():
        jw, iw = np.unravel_index(np.nanargmax(E), E.shape)
        worst = (xs[iw], ys[jw])
    fig, axs = plt.subplots(1, 2, figsize=(12, 4.8))
    unit = lambda n: " (m)" if n in ("x", "y", "z") else f" ({params_mod.UNITS[n]})"  # noqa: E731
    _map_pair(fig, axs, xs, ys, E, K, B, xn + unit(xn), yn + unit(yn), vmax, worst)
    if st.kind == "workspace":
        fig.suptitle(
            f"Workspace, z = {level:.3f} m: {st.setting['width']:g} m × {st.setting['height']:g} m gate "
            f"centred at each point, params {st.setting['params']}"
        )
    else:
        fig.suptitle(f"Sweep of {xn} and {yn} on {st.setting['trajectory']}, params {st.setting['params']}")
    return fig


@figure_function
def speed_figure(col: Collected):
    """A speed study: the paper model's error per term against speed (left), each rung's total error (right)."""
    st = col.study
    ok = col.status == "ok"
    s = col.coords["speed"]
    order = np.argsort(s)
    s = s[order]
    fig, axs = plt.subplots(1, 2, figsize=(12, 5.2))
    ax = axs[0]
    E = col.error_peak[order][:, 0].max(axis=2)  # (C, 11): paper rung, worst leg
    scale = np.nanmax(E[:, -1]) if np.isfinite(E).any() else 1.0
    lines(
        ax,
        s,
        [
            (name, E[:, t], {"marker": "o", "lw": 1.2} if name != "total" else {"color": "k", "lw": 2})
            for t, name in enumerate(RESULT_TERMS)
            if np.all(np.isfinite(E[:, t])) and E[:, t].max() > 1e-9 * scale
        ],
    )
    if ok.any() and len(s) > 1:
        s1 = 1.0 if np.any(np.isclose(s, 1.0)) else float(s[len(s) // 2])
        ref_y = np.nanmax(E[np.argmin(np.abs(s - s1)), :-1])
        ax.plot(s, 1.6 * ref_y * (s / s1) ** 2, "k:", label="slope 2 guide (∝ speed²)")  # offset: not on a curve
    ax.set_xlabel("speed (1 / time scale)")
    ax.set_ylabel("max |error| over legs (N·m)")
    ax.set_title("paper model: error per term")
    legend(ax, "below", ncol=3)
    ax = axs[1]
    rungs = [(label, col.error_peak[order][:, r, -1].max(axis=1)) for r, label in enumerate(RUNG_LABELS[:-1])]
    lines(ax, s, [(label, np.maximum(y, 1e-16), {"marker": "o"}) for label, y in rungs if np.all(np.isfinite(y))])
    ax.set_xlabel("speed (1 / time scale)")
    ax.set_ylabel("max |τ − τ_ref| over legs (N·m)")
    ax.set_title(f"total torque error per rung (all four: ≤ {_fmt(_all_four_max(col))} N·m)")
    legend(ax, "below", ncol=3)
    for ax in axs:
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks(s, [f"{x:g}" for x in s])
        ax.xaxis.set_minor_locator(NullLocator())
        ax.grid(alpha=0.3, which="both")
    fig.suptitle(f"Speed: {st.setting['trajectory']} time-scaled, params {st.setting['params']}")
    return fig


@figure_function
def sweep_figure(col: Collected):
    """A one-parameter sweep: each rung's total torque error against the parameter."""
    st = col.study
    ok = col.status == "ok"
    name = st.coord_names[0]
    v = col.coords[name]
    fig, ax = plt.subplots(figsize=(9, 4.6))
    # "all four" is round-off: in the legend's title
    lines(ax, v, [(label, col.error_peak[:, r, -1].max(axis=1), {"marker": "o"}) for r, label in enumerate(RUNG_LABELS[:-1])])
    for c in np.flatnonzero(~ok):
        ax.axvline(v[c], color="0.6", ls="--", lw=0.8)
    ax.set_ylim(bottom=0)
    ax.set_xlabel(f"{name} ({params_mod.UNITS[name]})")
    ax.set_ylabel("max |τ − τ_ref| over legs (N·m)")
    legend(ax, "right", title=f"all four: ≤ {_fmt(_all_four_max(col))} N·m", title_fontsize=8)
    ax.set_title(
        f"Sweep of {name} on {st.setting['trajectory']}, params {st.setting['params']}"
        + (" (dashed: not ok)" if (~ok).any() else "")
    )
    return fig


# ============================================================================================ summary
def _all_four_max(col: Collected) -> float:
    """Largest total-torque error with all four switches over the ok cases (N·m; NaN if none): round-off."""
    e = col.error_peak[col.status == "ok"][:, -1, -1]
    return float(e.max()) if e.size else float("nan")


def _fmt(x: float) -> str:
    return tables.fmt(float(x))


def _where(col: Collected, c: int) -> str:
    return ", ".join(f"{n} = {col.coords[n][c]:.4g}" for n in col.study.coord_names)


def _headline(col: Collected) -> str:
    """One sentence: where the paper model is worst and which switch explains it."""
    err, leg = col.paper_error()
    ok = col.status == "ok"
    if not ok.any():
        return f"No case of the {col.study.kind} study could be computed (every case is {', '.join(sorted(set(col.status)))})."
    c = int(np.nanargmax(err))
    red = col.reductions()[c]
    first, second = np.argsort(-red)[:2]
    rel = err[c] / col.reference_peak[c, -1, leg[c]] if col.reference_peak[c, -1, leg[c]] > 0 else np.nan
    where = "at " + _where(col, c) + (" m" if col.study.kind == "workspace" else "")
    return (
        f"The paper model is worst {where}: {_fmt(err[c])} N·m on leg {leg[c] + 1} ({100 * rel:.1f} % of that leg's peak "
        f"torque); the switch that explains it is `{paper_model.SWITCHES[first]}` (alone it removes {_fmt(red[first])} N·m; "
        f"next `{paper_model.SWITCHES[second]}`, {_fmt(red[second])} N·m)."
    )


def write_summary(col: Collected, path: str | Path, figures: Sequence[Path] = (), table_path: Path | None = None) -> Path:
    """``summary.md``: the headline, the main causes, and a table per kind."""
    path = Path(path)
    st = col.study
    err, leg = col.paper_error()
    cause = col.main_cause()
    ok = col.status == "ok"
    n = len(st.cases)
    settings = ", ".join(f"{k} = {v}" for k, v in st.setting.items() if not k.endswith("_values") and k != "values")
    md = [
        f"# deltarod {st.kind} study",
        "",
        f"{n} cases ({settings}); {int(ok.sum())} ok, "
        f"{int(np.sum(col.status == 'unreachable'))} unreachable, {int(np.sum(col.status == 'error'))} error.",
        "",
        "**" + _headline(col) + "**",
        "",
    ]
    if ok.any():
        counts = {s: int(np.sum(cause[ok] == k)) for k, s in enumerate(paper_model.SWITCHES)}
        md += [
            "Main cause of the paper model's error (the switch that alone removes most of it, on the worst leg), "
            "by number of cases: " + ", ".join(f"`{s}` {k}" for s, k in counts.items() if k) + ".",
            "",
        ]
        allfour = _all_four_max(col)
        md += [
            f"With all four switches the model meets the reference to {allfour:.1e} N·m in every case (the ladder is complete).",
            "",
        ]
    if st.kind == "workspace":
        md += [
            "## Worst point per z level",
            "",
            "| z (m) | worst x, y (m) | paper max error (N·m) | leg | main cause | unreachable points |",
            "|---|---|---|---|---|---|",
        ]
        for z in st.setting["z_values"]:
            sel = col.coords["z"] == z
            bad = int(np.sum(sel & ~ok))
            good = np.flatnonzero(sel & ok)
            if good.size:
                c = good[np.argmax(err[good])]
                md.append(
                    f"| {z:.3f} | {col.coords['x'][c]:.3f}, {col.coords['y'][c]:.3f} | {_fmt(err[c])} | {leg[c] + 1} | "
                    f"`{paper_model.SWITCHES[cause[c]]}` | {bad} |"
                )
            else:
                md.append(f"| {z:.3f} | – | – | – | – | {bad} |")
    else:
        names = st.coord_names
        md += [
            "## Cases",
            "",
            "| "
            + " | ".join(names)
            + " | status | paper max error (N·m) | leg | main cause | "
            + " | ".join(RUNG_LABELS[1:])
            + " |",
            "|" + "---|" * (len(names) + 4 + len(RUNG_LABELS) - 1),
        ]
        for c in range(n):
            rungs = [_fmt(float(col.error_peak[c, r, -1].max())) for r in range(1, len(RUNGS))]
            who = f"{leg[c] + 1} | `{paper_model.SWITCHES[cause[c]]}`" if ok[c] else "– | –"
            md.append(
                "| "
                + " | ".join(f"{col.coords[k][c]:.4g}" for k in names)
                + f" | {col.status[c]} | {_fmt(err[c])} | "
                + who
                + " | "
                + " | ".join(rungs)
                + " |"
            )
        if st.kind == "speed" and ok.sum() >= 2:
            s = col.coords["speed"][ok]
            E = col.error_peak[ok][:, 0].max(axis=2)  # (C_ok, 11)
            lo, hi = int(np.argmin(s)), int(np.argmax(s))
            md += [
                "",
                "## How each term's error grows with speed (paper model, worst leg)",
                "",
                f"Slope of log(error) against log(speed) between speeds {s[lo]:.3g} and {s[hi]:.3g}: gravity parts stay "
                "(slope 0), inertial parts grow with the square of speed (slope 2).",
                "",
                "| term | error at slowest (N·m) | error at fastest (N·m) | slope |",
                "|---|---|---|---|",
            ]
            scale = float(np.max(E[:, -1]))
            for t, name in enumerate(RESULT_TERMS):
                a, b = E[lo, t], E[hi, t]
                slope = (math.log(b / a) / math.log(s[hi] / s[lo])) if a > 1e-9 * scale and b > 1e-9 * scale else float("nan")
                md.append(f"| {name} | {_fmt(a)} | {_fmt(b)} | {'–' if not np.isfinite(slope) else f'{slope:.3f}'} |")
    failed = np.flatnonzero(~ok)
    if failed.size:
        md += [
            "",
            "## Cases not computed",
            "",
            "| " + " | ".join(st.coord_names) + " | status | message |",
            "|" + "---|" * (len(st.coord_names) + 2),
        ]
        for c in failed[:50]:
            where = " | ".join(f"{col.coords[k][c]:.4g}" for k in st.coord_names)
            md.append(f"| {where} | {col.status[c]} | {col.message[c]} |")
        if failed.size > 50:
            md.append(f"| … {failed.size - 50} more in the table | | |")
    if figures:
        md += ["", "## Figures", ""]
        for p in figures:
            md += [f"![{figure_caption(col, p)}](figures/{p.name})", "", f"*{figure_caption(col, p)}*", ""]
    if table_path is not None:
        md += ["", f"All numbers: `{table_path.name}` (a row per case, rung, term and leg; see docs/studies.md)."]
    text = "\n".join(_numbered(md)) + "\n"
    files.write_text_atomic(path, text)
    files.write_text_atomic(path.with_suffix(".html"), markdown_page(f"deltarod {st.kind} study", text, path.parent))
    return path


def _numbered(md: list[str]) -> list[str]:
    """The summary's ``##`` sections numbered in order."""
    out, k = [], 0
    for line in md:
        if line.startswith("## "):
            k += 1
            line = f"## {k}. {line[3:]}"
        out.append(line)
    return out


def figure_caption(col: Collected, path: Path) -> str:
    """What a study figure shows, as its caption says it (``path``: the figure written by :func:`write_figures`)."""
    st = col.study
    if path.name.startswith("workspace_z"):
        z = path.stem[len("workspace_z") :]
        return (
            f"At z = {float(z):.3f} m, left: the paper model's largest torque error at each point of the grid (N·m, the "
            "red star marks the worst); right: the switch that, made exact alone, removes most of it there."
        )
    if st.kind == "speed":
        return (
            "Left: the paper model's error per term against speed; the gravity terms stay flat and the inertial ones grow "
            "as speed² (the dotted guide). Right: the total error of each rung of the ladder against speed."
        )
    if len(st.coord_names) == 2:
        return (
            f"Left: the paper model's largest torque error over the {st.coord_names[0]}-{st.coord_names[1]} grid (N·m, the "
            "red star marks the worst); right: the switch that, made exact alone, removes most of it."
        )
    return f"The total torque error of each rung of the ladder against {st.coord_names[0]}: where each switch matters."
