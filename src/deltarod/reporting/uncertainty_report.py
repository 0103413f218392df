"""The report of an uncertainty study (:mod:`deltarod.analysis.studies.uncertainty`): the study's output folder,
written whole, with ``study.json``, the band over time ``band.csv``, the figure ``figures/band.png`` and
``summary.md``; the table is the study's parts (``parts/part-*.parquet``, or ``.csv``), the analysis's cache."""

from __future__ import annotations

import concurrent.futures as cf
import json
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..analysis.studies import uncertainty as U
from ..core import files
from ..core.figures import LEG_COLORS, fig_legend, plt, save
from ..core.figures import figure as figure_function
from ..core.output import check_dir
from . import tables

#: The band's width in standard deviations (two: about 95 % of a normal spread).
SIGMAS = 2.0
#: A band of the reference's torque no wider than this share of the largest nominal torque is round-off, not a
#: spread: draws of the same torque computed anew differ by ~1e-15 of it (float64), merged over batches by ~1e-14;
#: 1e-9 is far above that and far below any spread a parameter's uncertainty makes (or anyone could measure).
ROUND_OFF = 1e-9
#: More than this share of the draws refused (a negative mass, damping...) is warned of: the distribution studied is
#: then visibly not the one given (a tenth of it cut away).
REFUSED_SHARE = 0.1


@dataclass(frozen=True)
class UncertaintyResult:
    """What :func:`run` did: the ``summary``, batches ``computed`` now and ``reused``, the files written, the
    ``headline`` sentence and ``seconds`` of wall time."""

    out: Path
    summary: U.Summary
    computed: int
    reused: int
    band: Path
    figure: Path | None
    summary_path: Path
    headline: str
    seconds: float


def run(
    study: U.Uncertainty,
    out: str | Path,
    executor: cf.Executor | None = None,
    *,
    workers: int | None = None,
    progress: bool = True,
    figures: bool = True,
) -> UncertaintyResult:
    """Run ``study`` into ``out`` (the batches not stored yet: :func:`~deltarod.analysis.studies.uncertainty.compute`),
    then write its summary, band and figure (one output set, replacing the earlier one; ``parts/`` is kept)."""
    t0 = time.perf_counter()
    out = Path(out)
    names = ["study.json", "band.csv", "summary.md"] + (["figures/band.png"] if figures else [])
    check_dir(out, names)  # a file of the user's in the way (kept by --into-existing) is refused before the work
    done = U.compute(study, out, executor, workers=workers, progress=progress)
    s = U.summarize(study, out)
    line = headline(s)
    if caveat(s):
        warnings.warn(str(caveat(s)), stacklevel=2)
    with files.atomic_dir(out, keep=("parts",)) as tmp:
        files.write_text_atomic(tmp / "study.json", json.dumps(study.to_dict(), indent=1) + "\n")
        header, data = band_table(s)
        files.write_csv(tmp / "band.csv", header, data)
        fig = None
        if figures:
            fig = tmp / "figures" / "band.png"
            save(figure(s), fig)
        files.write_text_atomic(tmp / "summary.md", summary_text(s, line, fig is not None))
    final = lambda p: out / Path(p).relative_to(tmp)  # noqa: E731
    return UncertaintyResult(
        out,
        s,
        done.computed,
        done.reused,
        final(tmp / "band.csv"),
        final(fig) if fig is not None else None,
        final(tmp / "summary.md"),
        line,
        time.perf_counter() - t0,
    )


def band_table(s: U.Summary) -> tuple[list[str], np.ndarray]:
    """``band.csv``: t, then per quantity (reference, error), statistic (mean, std, min, max) and leg, then the
    nominal reference's torque and the paper model's error there, N·m."""
    header, cols = ["t"], [s.t]
    for q, band in (("reference", s.reference), ("error", s.error)):
        for stat in ("mean", "std", "min", "max"):
            header += [f"{q}_{stat}_{leg}" for leg in U.LEGS]
            cols.append(getattr(band, stat))
    header += [f"nominal_reference_{leg}" for leg in U.LEGS] + [f"nominal_error_{leg}" for leg in U.LEGS]
    cols += [s.nominal_torque, s.nominal_error]
    return header, np.column_stack(cols)


def _widths(s: U.Summary) -> tuple[np.ndarray, np.ndarray]:
    """Per leg: the largest SIGMAS-standard-deviation half-width of the reference's torque over the trajectory, and
    of the paper model's error, N·m."""
    widths = []
    for band in (s.reference, s.error):
        widths.append(SIGMAS * np.nanmax(band.std, axis=0) if band.n else np.full(band.std.shape[1], np.nan))
    return widths[0], widths[1]


def headline(s: U.Summary) -> str:
    """The study's answer in one sentence: the paper model's structural error against the reference's spread."""
    if s.reference.n == 0:
        return f"no draw could be computed ({_reasons(s) or 'see the table messages'})"
    structural = s.ladder["paper"]
    ref_w, _ = _widths(s)
    k = int(np.argmax(structural))
    j = int(np.argmax(ref_w))
    size = float(np.abs(s.nominal_torque).max())
    if not ref_w[j] > ROUND_OFF * size:
        return (
            f"the reference's torque does not vary under this spread (its {SIGMAS:g}-sigma band is at most "
            f"{tables.fmt(ref_w[j])} N·m, round-off of torques up to {tables.fmt(size)} N·m): there is no uncertainty to "
            f"set the paper model's structural error (peak {tables.fmt(structural[k])} N·m, leg {k + 1}) against"
        )
    ratio = float(structural[k] / ref_w[j]) if ref_w[j] > 0 else float("inf")
    verdict = "larger than" if ratio > 1 else "within"
    return (
        f"the paper model's structural error (peak {tables.fmt(structural[k])} N·m, leg {k + 1}) is {tables.fmt(ratio)} times "
        f"the reference's own spread under these parameter uncertainties ({SIGMAS:g} sigma of its torque, up to "
        f"{tables.fmt(ref_w[j])} N·m, leg {j + 1}): the simplification is {verdict} what is not known about the robot"
    )


def _reasons(s: U.Summary) -> str:
    """Why draws were refused, by reason: ``c_d must not be negative: 484 draws``."""
    return "; ".join(f"{r}: {n} draw{'s' if n != 1 else ''}" for r, n in s.refused.items())


def caveat(s: U.Summary) -> str | None:
    """A warning when more than :data:`REFUSED_SHARE` of the draws was refused: the band and the answer are then
    over a distribution cut at the parameters' bounds, not over the one given."""
    n, refused = sum(s.counts.values()), s.counts["error"]
    if not n or refused <= REFUSED_SHARE * n:
        return None
    return (
        f"{refused} of the {n} draws ({100 * refused / n:.0f} %) were refused by the parameters ({_reasons(s)}): the band "
        f"and the answer are over the {s.counts['ok']} ok draws, the given distribution cut at the parameters' bounds, "
        "not over the distribution itself"
    )


def summary_text(s: U.Summary, line: str, with_figure: bool = True) -> str:
    st = s.study
    ref_w, err_w = _widths(s)
    rows = [[label] + [tables.fmt(x) for x in peak] for label, peak in s.ladder.items()]
    quant = [
        [name] + [" / ".join(tables.fmt(v) for v in s.quantiles[f"{name}_{leg}"]) for leg in U.LEGS]
        for name in ("reference_peak", "reference_rms", "error_peak", "error_rms")
    ]
    text = [
        f"# Uncertainty study: {st.cases} draws around {st.params_name}, along {st.trajectory}",
        "",
        f"**Answer:** {line}.",
        "",
        f"Distribution of the draws: {st.distribution}; seed {st.seed}. Every other parameter at the nominal value "
        f"({st.params_name}).",
        "",
        f"Cases: {s.counts['ok']} ok, {s.counts['unreachable']} unreachable, {s.counts['error']} refused by the parameters"
        + (f" ({_reasons(s)})" if s.refused else "")
        + f"; the band is over the {s.reference.n} ok ones.",
        "",
    ]
    if caveat(s):  # next to the answer it qualifies
        text[4:4] = [f"**Warning:** {caveat(s)}.", ""]
    text += [
        "## The model's structural error (nominal parameters), peak |model - reference| per leg, N·m",
        "",
        tables.md_table(["rung"] + [f"leg {leg}" for leg in U.LEGS], rows),
        "",
        f"## What is not known: {SIGMAS:g} standard deviations over the draws, largest along the trajectory, N·m",
        "",
        tables.md_table(
            ["quantity"] + [f"leg {leg}" for leg in U.LEGS],
            [["reference torque"] + [tables.fmt(x) for x in ref_w], ["paper model's error"] + [tables.fmt(x) for x in err_w]],
        ),
        "",
        "## Per draw: 5 % / 50 % / 95 % quantiles over the ok draws, N·m",
        "",
        tables.md_table(["number"] + [f"leg {leg}" for leg in U.LEGS], quant),
        "",
        "Files: `band.csv` (the band over time), `parts/` (the table, one file per batch of draws), `study.json`.",
    ]
    if with_figure:
        text += ["", "![band](figures/band.png)"]
    return "\n".join(text) + "\n"


@figure_function
def figure(s: U.Summary):
    """Per leg: the reference's torque band (mean ± SIGMAS std, and min-max) with the nominal torque, and the
    paper model's error band with its nominal (structural) error; one legend below the panels."""
    fig, axs = plt.subplots(2, 3, figsize=(15, 7.5), sharex=True)
    for j, leg in enumerate(U.LEGS):
        for row, (band, nominal, what) in enumerate(
            ((s.reference, s.nominal_torque, "reference torque"), (s.error, s.nominal_error, "paper model's error"))
        ):
            ax = axs[row, j]
            c = LEG_COLORS[j]
            ax.fill_between(s.t, band.min[:, j], band.max[:, j], color=c, alpha=0.15, lw=0, label="min-max over the draws")
            lo, hi = band.mean[:, j] - SIGMAS * band.std[:, j], band.mean[:, j] + SIGMAS * band.std[:, j]
            ax.fill_between(s.t, lo, hi, color=c, alpha=0.35, lw=0, label=f"mean ± {SIGMAS:g} sigma")
            ax.plot(s.t, nominal[:, j], color="k", lw=1.0, label="nominal parameters")
            ax.set_title(f"leg {leg}: {what}")
            ax.grid(alpha=0.3)
            ax.set_ylabel(f"{what} (N·m)")
            if row == 1:
                ax.set_xlabel("t (s)")
    fig_legend(fig, axs[0, 0])
    st = s.study
    drawn = [sp.text for sp in st.spreads] + ([f"covariance of {', '.join(st.correlated.keys)}"] if st.correlated else [])
    fig.suptitle(f"{st.trajectory}: {s.reference.n} draws ({', '.join(drawn)})")
    return fig
