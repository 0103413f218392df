"""Click commands for parameter identification (the paper's Section 5.2): ``excite``, ``measure``, ``identify``.

Argument handling only; the work is in :mod:`deltarod.analysis.excitation` and :mod:`deltarod.analysis.identification`. Bad
input raises :class:`~deltarod.core.errors.DeltarodError`; the main CLI turns it into one line on stderr. The
commands are plain :class:`click.Command` objects, to be added to the main group (``main.add_command``).
"""

from __future__ import annotations

import math
import sys

import click

from ..analysis import excitation as X
from ..analysis import identification as I
from ..analysis import measured_stream as MS
from ..analysis.identification import chunked as C
from ..core import files
from ..core import params as P
from ..core.errors import DeltarodError
from ..core.limits import MAX_SAMPLES
from ..models import registry
from ..reporting import identification as identification_report
from .measured import parse_kt
from .options import (
    PARAMS_HELP,
    SEED,
    Finite,
    ModelChoice,
    load_trajectory,
    max_samples_option,
    placement_options,
    quiet_option,
    renamed_option,
)


def _trajectory(spec: str, prm=None, centre_z=None, scale=None):
    return load_trajectory(spec, prm, centre_z, scale)


def _point(text: str, what: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise DeltarodError(f"{what} must be X,Y,Z: three finite numbers in m, got {text!r}")
    return values


def _command_line() -> str:
    return "deltarod " + " ".join(sys.argv[1:]) if sys.argv and "deltarod" in sys.argv[0] else ""


def _fix(model: str, fix: str | None):
    return I.model_fix(model, fix)


def _identifiable(model: registry.Model) -> bool:
    """Whether the identification can fit ``model`` (the paper's model with a set of switches)."""
    return model.name in I.MODELS


@click.command("excite")
@click.option("--harmonics", default=5, show_default=True, type=int, help="Number of harmonics H (>= 2).")
@click.option(
    "--period",
    default=None,
    type=Finite(min=0, min_open=True),
    help="Period T in s, a whole number of ms (default 10; the base frequency is 1/T).",
)
@click.option(
    "--base-frequency", default=None, type=Finite(min=0, min_open=True), help="Base frequency in Hz, instead of --period."
)
@click.option(
    "--optimize/--no-optimize",
    default=True,
    show_default=True,
    help="Minimise the regressor's condition number (--no-optimize: the seeded starting guess).",
)
@click.option("--seed", default=0, show_default=True, type=SEED, help="Seed of the starting guesses.")
@click.option("--params", "params_spec", default="paper", show_default=True, help=PARAMS_HELP + " (geometry).")
@click.option(
    "--model",
    type=ModelChoice(only=_identifiable),
    default=registry.EXACT,
    show_default=True,
    help="Model whose regressor is conditioned.",
)
@click.option("--fix", default=None, help="With --model paper: switches (comma-separated) or 'all'.")
@click.option("--max-speed", default=3.0, show_default=True, type=Finite(min=0, min_open=True), help="Joint speed limit, rad/s.")
@click.option(
    "--max-acceleration",
    default=30.0,
    show_default=True,
    type=Finite(min=0, min_open=True),
    help="Joint acceleration limit, rad/s².",
)
@click.option(
    "--margin",
    default=0.3,
    show_default=True,
    type=Finite(min=0, max=1, max_open=True),
    help="Smallest leg margin |s_i·t_i|/b (1: bar along the elbow's motion, 0: leg stretched or folded).",
)
@click.option("--rod-margin", default=0.05, show_default=True, type=Finite(min=0), help="Rod length kept below l1 + l2, m.")
@click.option(
    "--start",
    default=None,
    help="Start and end pose X,Y,Z (m), at rest (default 0,0,Z: the placement "
    "centre of the standard trajectories in this robot's workspace, docs/workspace.md; 0,0,-0.8 for paper).",
)
@click.option(
    "--bound", default=0.3, show_default=True, type=Finite(min=0, min_open=True), help="Largest |coefficient| of the series, m."
)
@click.option("--restarts", default=3, show_default=True, type=click.IntRange(1, 1000), help="Optimisation runs (seeded starts).")
@click.option(
    "--evaluations", default=1500, show_default=True, type=click.IntRange(0, 10**7), help="Objective evaluations per run."
)
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="Output trajectory CSV.")
@max_samples_option(MAX_SAMPLES, "trajectory samples")
def excite(
    harmonics,
    period,
    base_frequency,
    optimize,
    seed,
    params_spec,
    model,
    fix,
    max_speed,
    max_acceleration,
    margin,
    rod_margin,
    start,
    bound,
    restarts,
    evaluations,
    out,
    max_samples,
) -> None:
    """An excitation trajectory for identification: a Fourier series per axis, at rest at both ends, within
    the limits, optimised for the condition number of the identification regressor (the paper's ref. [26])."""
    if period is None and base_frequency is None:
        period = 10.0
    prm = P.resolve(params_spec)
    limits = X.Limits(max_speed, max_acceleration, margin, rod_margin)
    d = X.design(
        prm,
        harmonics,
        period,
        base_frequency=base_frequency,
        optimize=optimize,
        seed=seed,
        limits=limits,
        fix=_fix(model, fix),
        start=_point(start, "--start") if start is not None else None,
        bound=bound,
        restarts=restarts,
        max_evaluations=evaluations,
        max_samples=max_samples,
    )
    files.write_trajectory(out, d.trajectory)
    f = d.feasibility
    click.echo(f"wrote {out} ({len(d.trajectory)} samples, T = {d.series.period:g} s, {d.series.harmonics} harmonics)")
    click.echo(
        f"condition number (unit-norm columns, model {model}): starting guess {d.cond_initial:.4g}"
        + (f", optimised {d.cond:.4g} ({d.evaluations} evaluations, {d.restarts} runs)" if d.optimized else "")
    )
    click.echo(
        f"leg margin >= {f.margin:.3g}, rod length <= {f.rod_length:.4g} m, |dθ| <= {f.speed:.3g} rad/s, "
        f"|ddθ| <= {f.acceleration:.3g} rad/s², at rest at both ends"
    )


@click.command("measure")
@click.option("--trajectory", "traj", required=True, help="gate, line, line-axis, static:X,Y,Z, or a trajectory CSV file")
@click.option("--params", "params_spec", default="paper", show_default=True, help=PARAMS_HELP + " (the virtual robot).")
@click.option("--no-rod", is_flag=True, help="Measure the robot without its telescopic rod (m_l1 = m_l2 = c_d = 0).")
@click.option(
    "--torque-noise", "noise", default=0.0, show_default=True, type=Finite(min=0), help="Std of Gaussian torque noise, N·m."
)
@click.option("--seed", default=0, show_default=True, type=SEED, help="Seed of the noise.")
@click.option(
    "--counts",
    "quantization",
    default=None,
    type=click.IntRange(min=1),
    help="Encoder counts per revolution (angles rounded; rates and accelerations estimated from them).",
)
@click.option(
    "--cutoff",
    default=20.0,
    show_default=True,
    type=Finite(min=0, min_open=True),
    help="With --counts: low-pass cutoff (Hz) of the rate estimator.",
)
@renamed_option("--noise", "--torque-noise")
@renamed_option("--quantization", "--counts")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="Output measurement CSV.")
@placement_options
def measure(traj, params_spec, no_rod, noise, seed, quantization, cutoff, out, centre_z, scale) -> None:
    """A virtual measurement: the reference's motor torques along a trajectory, with the angles, rates and
    accelerations an encoder would give (CSV: t, theta1..3, dtheta1..3, ddtheta1..3, tau1..3)."""
    if (
        quantization is None
        and click.get_current_context().get_parameter_source("cutoff") is click.core.ParameterSource.COMMANDLINE
    ):
        raise DeltarodError("--cutoff applies with --counts only (the rate estimator of quantised angles)")
    prm = P.resolve(params_spec)
    m = I.measure(
        prm,
        _trajectory(traj, prm, centre_z, scale),
        rod=not no_rod,
        noise=noise,
        seed=seed,
        quantization=quantization,
        cutoff_hz=cutoff,
    )
    I.write_measurement(out, m)
    click.echo(
        f"wrote {out} ({len(m)} samples, {'without' if no_rod else 'with'} the rod, noise {noise:g} N·m"
        + (f", {quantization} counts/rev" if quantization else "")
        + ")"
    )


@click.command("identify")
@click.option("--measured", required=True, help="Measurement CSV with the rod (without it, with --no-rod).")
@click.option(
    "--measured-without-rod",
    "without",
    default=None,
    help="Measurement CSV without the rod: then the paper's two steps (Delta, then rod).",
)
@click.option("--no-rod", is_flag=True, help="--measured is without the rod: identify the Delta only.")
@click.option(
    "--model",
    type=ModelChoice(only=_identifiable),
    default="paper",
    show_default=True,
    help=f"paper: the paper's model (with --fix switches); {registry.EXACT}: the exact model (the paper's "
    "with all four switches).",
)
@click.option(
    "--fix",
    default=None,
    help="With --model paper: switches to exact physics, comma-separated "
    "(rod-inertia, rod-metric, platform-mass, exact-bars) or 'all'.",
)
@click.option(
    "--params",
    "params_spec",
    default="paper",
    show_default=True,
    help=PARAMS_HELP + ": geometry, g, and the values not identified.",
)
@click.option(
    "--truth",
    "truth_spec",
    default=None,
    help=PARAMS_HELP + ": the virtual robot, for the truth column and for --verify with a trajectory.",
)
@click.option(
    "--verify",
    "verify_spec",
    default=None,
    help="Verification: a measurement CSV, or a trajectory (name or CSV) measured on --truth without noise.",
)
@click.option(
    "--rod-space",
    type=click.Choice(["torque", "xi"]),
    default="torque",
    show_default=True,
    help="Step 2 in torque space, or in the paper's xi-space (eq. 44).",
)
@click.option(
    "--clamp",
    is_flag=True,
    help="Write significantly negative I_m, m_p, rod masses, damping or friction "
    "as 0 (as the specification's paper-identified does with Table 2's I_m) instead of failing.",
)
@click.option(
    "--window",
    default=0.025,
    show_default=True,
    type=float,
    help="For joint logs (no acceleration columns): Savitzky-Golay window, s (docs/measured.md).",
)
@click.option("--order", default=5, show_default=True, type=int, help="For joint logs: Savitzky-Golay order.")
@click.option("--deg", is_flag=True, help="For joint logs: unbracketed angles and rates are in degrees.")
@click.option("--kt", default=None, help="For joint logs with currents: torque constants K1,K2,K3 (N·m/A).")
@click.option("--out", "out", required=True, type=click.Path(file_okay=False), help="Output directory.")
@quiet_option
@placement_options
def identify(
    measured,
    without,
    no_rod,
    model,
    fix,
    params_spec,
    truth_spec,
    verify_spec,
    rod_space,
    clamp,
    window,
    order,
    deg,
    kt,
    out,
    quiet,
    centre_z,
    scale,
) -> None:
    """Identify the model's parameters (the paper's Section 5.2) from measurements; write the parameter YAML,
    a report (Markdown + figures) and its numbers (JSON)."""
    if no_rod and without:
        raise DeltarodError("--no-rod says --measured has no rod; --measured-without-rod is then meaningless")
    base = P.resolve(params_spec)
    truth = P.resolve(truth_spec) if truth_spec is not None else None
    fixset = _fix(model, fix)
    if (centre_z is not None or scale is not None) and (verify_spec is None or I.is_measurement_file(verify_spec)):
        raise DeltarodError("--centre-z and --scale place the --verify trajectory (a standard one, measured on --truth)")

    read = lambda f: I.read_measurement(f, base, window, order, deg, parse_kt(kt))  # noqa: E731
    verify_file = verify_spec is not None and I.is_measurement_file(verify_spec)
    virtual = None  # a --verify trajectory, measured on the virtual robot
    if verify_spec is not None and not verify_file:
        if truth is None:
            raise DeltarodError(f"--verify {verify_spec}: measuring a trajectory needs the virtual robot: give --truth PARAMS")
        virtual = I.measure(truth, _trajectory(verify_spec, truth, centre_z, scale), rod=not no_rod)
    inputs = [f for f in (measured, without, verify_spec if verify_file else None) if f is not None]
    ver: I.Verification | None = None
    if any(MS.streamed(f) for f in inputs):  # a long measurement: every one read in chunks
        src = lambda f: _chunks(f, base, window, order, deg, parse_kt(kt), read, not quiet)  # noqa: E731
        m0s = src(without) if without else None
        ident = C.identify(src(measured), base, fixset, without_rod=m0s, rod=not no_rod, rod_space=rod_space)
        vs = src(verify_spec) if verify_file else (C.whole(virtual) if virtual is not None else None)
        ver = C.verify(ident, vs) if vs is not None else None
    else:
        m0 = read(without) if without else None
        ident = I.identify(read(measured), base, fixset, without_rod=m0, rod=not no_rod, rod_space=rod_space)
        vm = read(verify_spec) if verify_file else virtual
        ver = I.verify(ident, vm) if vm is not None else None
    click.echo(summary(ident, truth, ver))
    try:
        prm, error = identification_report.write_report(
            ident,
            out,
            truth=truth,
            truth_name=truth_spec or "",
            base_name=params_spec,
            verification=ver,
            command=_command_line(),
            clamp=clamp,
        )
    except identification_report.KeptEarlier as exc:  # a folder holding an earlier good result is left as it was
        raise DeltarodError(f"{exc} (--out){_clamp_hint(ident, ', or ')}") from None
    click.echo(f"report: {out}/report.md" + (f", parameters: {out}/identified.yaml" if prm is not None else ""))
    if error is not None:
        raise DeltarodError(f"no parameter file written (the report is): {error}{_clamp_hint(ident, '; ')}")


def _clamp_hint(ident: I.Identification, lead: str) -> str:
    """``lead`` and what --clamp does, when it would write a parameter set (its values are valid but for significantly
    negative ones), else nothing (a mass that is not positive is never clamped)."""
    try:
        I.to_params(ident, clamp=True)
    except DeltarodError:
        return ""
    return f"{lead}--clamp writes it with 0 instead"


def _chunks(path: str, base, window: float, order: int, deg: bool, kt, read, progress: bool) -> C.Source:
    """A measurement or joint log read in chunks (one that needs resampling: whole, as one chunk); ``progress``: a bar
    over each pass of a long one."""
    try:
        return C.source(path, base, window, order, deg, kt, progress=progress)
    except MS.NotUniform:
        return C.whole(read(path))


def summary(ident, truth=None, ver=None) -> str:
    """A plain-text table of the estimates (and truth), for the terminal."""
    rows = I.estimate_table(ident, truth)
    head = f"{'parameter':<10} {'estimate':>12} {'std':>10}" + (f" {'truth':>10} {'bias/std':>9}" if truth else "")
    lines = [
        f"model {ident.model}: "
        + "; ".join(
            f"{s.label.split(':')[0]} rank {s.fit.rank}/{len(s.names)}, cond {s.fit.cond_normalized:.3g}" for s in ident.steps
        ),
        head,
    ]
    for r in rows:
        line = f"{r['name']:<10} {r['estimate']:>12.6g} {r['std']:>10.3g}"
        if truth:
            line += f" {r['truth']:>10.6g} {r['bias_sigmas']:>9.3g}"
        lines.append(line)
    if ver is not None:
        lines.append(f"verification on {ver.name}: RMS error per leg " + ", ".join(f"{x:.3g}" for x in ver.rms) + " N·m")
    return "\n".join(lines)
