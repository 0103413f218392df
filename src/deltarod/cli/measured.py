"""``deltarod validate-measured`` and ``deltarod synthetic-log``: argument handling for the validation against
measured joint logs (the work is in :mod:`deltarod.analysis.measured` and :mod:`deltarod.analysis.logs`)."""

from __future__ import annotations

import math
import sys

import click

from ..analysis import logs
from ..analysis import measured as M
from ..analysis import measured_stream as MS
from ..core import params as P
from ..core import stream
from ..core.errors import DeltarodError, shown
from ..core.limits import MAX_SAMPLES, MAX_TORQUE
from ..reporting import measured_report
from .options import (
    PARAMS_HELP,
    SEED,
    load_trajectory,
    max_samples_option,
    per_motor,
    placement_options,
    quiet_option,
    renamed_option,
)

LOG_HELP = (
    "joint log CSV: t, theta1..3, optionally dtheta1..3, and tau1..3 (N·m) or current1..3 (A, with --kt); "
    "units may follow names in brackets, e.g. theta1[deg], t[ms]"
)


def parse_kt(text: str | None) -> tuple[float, float, float] | None:
    """``K1,K2,K3`` (or one K for all three motors), N·m/A, positive."""
    return None if text is None else per_motor(text, "kt", "torque constants (N·m/A)", positive=True)


def _command_line(default: str) -> str:
    return "deltarod " + " ".join(sys.argv[1:]) if sys.argv and "deltarod" in sys.argv[0] else default


def run_validate_measured(
    measured: str,
    measured_without_rod: str | None = None,
    params_spec: str = "paper",
    deg: bool = False,
    kt: str | None = None,
    window: float = 0.025,
    order: int = 5,
    out: str = "measured-report",
    command: str | None = None,
    echo=click.echo,
    progress: bool = True,
) -> dict:
    """What ``validate-measured`` (and ``validate --measured``) do; returns the metrics. ``progress``: a bar over
    each pass of a long log read in chunks (:func:`deltarod.analysis.measured_stream.run`)."""
    if not (window > 0 and math.isfinite(window)):
        raise DeltarodError(f"--window must be a positive time in s, got {shown(window)}")
    if not 2 <= order <= 12:
        raise DeltarodError(f"--order must be from 2 to 12 (the accelerations need 2), got {shown(order)}")
    prm = P.resolve(params_spec)
    constants = parse_kt(kt)
    command = command or _command_line("deltarod validate-measured")
    r = None
    if MS.streamed(measured) or (measured_without_rod is not None and MS.streamed(measured_without_rod)):
        try:
            r = measured_report.write_streamed(
                lambda sink: MS.run(
                    prm,
                    params_spec,
                    measured,
                    sink,
                    window,
                    order,
                    measured_without_rod,
                    command,
                    True,
                    deg,
                    constants,
                    progress=progress,
                ),
                out,
            )
        except MS.NotUniform:
            if stream.is_parquet(measured) or (measured_without_rod is not None and stream.is_parquet(measured_without_rod)):
                raise
    if r is None:  # a log held whole (short, or to be resampled onto a uniform grid)
        log = logs.read_log(measured, deg=deg, torque_constants=constants)
        log2 = logs.read_log(measured_without_rod, deg=deg, torque_constants=constants) if measured_without_rod else None
        r = M.run(prm, params_spec, log, window, order, log2, command)
        measured_report.write(r, out)
    echo(measured_report.sampling_text(r.metrics))
    echo(measured_report.summary_table(r.metrics))
    echo(f"report: {out}/report.html")
    return r.metrics


@click.command("validate-measured")
@click.option("--measured", "measured", required=True, type=click.Path(dir_okay=False), help=LOG_HELP)
@click.option(
    "--measured-without-rod",
    "measured_without_rod",
    default=None,
    type=click.Path(dir_okay=False),
    help="a second log of the same motion, the robot without its rod (the paper's Figure 12).",
)
@click.option("--params", "params_spec", default="paper", show_default=True, help=PARAMS_HELP)
@click.option("--deg", is_flag=True, help="angles and rates without a bracketed unit are in degrees.")
@click.option("--kt", default=None, help="torque constants K1,K2,K3 (N·m/A) when the log has currents.")
@click.option("--window", default=0.025, show_default=True, type=float, help="Savitzky-Golay window, s.")
@click.option("--order", default=5, show_default=True, type=int, help="Savitzky-Golay polynomial order.")
@click.option("--out", "out", required=True, type=click.Path(file_okay=False), help="output directory")
@quiet_option
def validate_measured(measured, measured_without_rod, params_spec, deg, kt, window, order, out, quiet):
    """Validation against a measured joint log: every model's torques along the recovered motion against the measured ones.

    An alias of `deltarod validate --measured LOG` (the same options and report)."""
    run_validate_measured(measured, measured_without_rod, params_spec, deg, kt, window, order, out, progress=not quiet)


@click.command("synthetic-log")
@click.option("--trajectory", "traj", required=True, help="gate, line, line-axis, static:X,Y,Z, or a trajectory CSV file")
@click.option("--params", "params_spec", default="paper", show_default=True, help=PARAMS_HELP)
@click.option("--rate", default=1000.0, show_default=True, type=float, help="sampling rate, Hz.")
@click.option("--torque-noise", default=0.0, show_default=True, type=float, help="Gaussian torque noise, std N·m.")
@click.option("--angle-noise", default=0.0, show_default=True, type=float, help="Gaussian angle noise, std rad.")
@click.option("--counts", default=None, type=int, help="encoder counts per revolution (quantisation of the angles).")
@click.option("--time-offset", default=0.0, show_default=True, type=float, help="added to every time stamp, s.")
@click.option("--seed", default=0, show_default=True, type=SEED)
@click.option("--no-rod", "no_rod", is_flag=True, help="the robot without its rod (rod masses and slide damping zero).")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="output log CSV")
@max_samples_option(MAX_SAMPLES, "log samples")
@placement_options
@renamed_option("--noise", "--torque-noise")
@renamed_option("--quantization", "--counts")
def synthetic_log(
    traj, params_spec, rate, torque_noise, angle_noise, counts, time_offset, seed, no_rod, out, centre_z, scale, max_samples
):
    """A synthetic joint log whose truth is known: the reference's motion and torques, with noise and quantisation."""
    if not (rate > 0 and math.isfinite(rate)):
        raise DeltarodError(f"--rate must be a positive number of Hz, got {shown(rate)}")
    for name, val, most, unit in (
        ("torque-noise", torque_noise, MAX_TORQUE, "N·m"),
        ("angle-noise", angle_noise, math.pi, "rad"),
    ):
        if not (val >= 0 and math.isfinite(val)):
            raise DeltarodError(f"--{name} must be a non-negative standard deviation, got {shown(val)}")
        if val > most:
            raise DeltarodError(f"--{name} {shown(val)} {unit} is more than {most:.6g} {unit}: noise that large leaves no signal")
    if counts is not None and counts < 1:
        raise DeltarodError(f"--counts must be a positive number of counts per revolution, got {shown(counts)}")
    if not math.isfinite(time_offset):
        raise DeltarodError(f"--time-offset must be a finite time in s, got {shown(time_offset)}")
    prm = P.resolve(params_spec)
    if no_rod:
        prm = M.no_rod(prm)
    tr = load_trajectory(traj, prm, centre_z, scale)
    if tr.duration <= 0:
        raise DeltarodError(f"trajectory {traj!r} lasts 0 s: a log needs a motion of some duration")
    log = logs.synthetic(prm, tr, rate, torque_noise, angle_noise, counts, time_offset, seed, max_samples=max_samples)
    logs.write_log(out, log)
    click.echo(f"wrote {out} ({log.t.shape[0]} samples at {rate:g} Hz{', robot without its rod' if no_rod else ''})")
