"""``deltarod study``: the model error studies (workspace, speed, sweep) from the command line.

Argument handling only; the work is in :mod:`deltarod.analysis.studies`. Errors are raised as
:class:`~deltarod.core.errors.DeltarodError` (the main ``deltarod`` command prints them as one line on stderr).
"""

from __future__ import annotations

import functools

import click

from ..analysis import robot_speed, studies
from ..analysis.studies import uncertainty as U
from ..core.errors import DeltarodError
from ..core.limits import MAX_CASES
from ..reporting import robot_report, study_report, uncertainty_report
from . import any_robot
from .options import PARAMS_HELP, Finite, ModelChoice, ModelOption, max_samples_option, placement_options, quiet_option

RANGE_HELP = "START:STOP:COUNT (m, inclusive) or one value"


#: --out, --batch and --max-samples of the grid studies (workspace, speed, sweep): one file per case.
GRID_HELP = {
    "out": "Study directory: cases/ (one file per finished case), results.parquet (or .csv), figures/, summary.md. "
    "Re-running into the same directory computes only the cases not stored yet.",
    "batch": "Cases per task (default: automatic, at most 8).",
    "max_samples": "cases (points of the study's grid)",
}
#: The same of the uncertainty study: batches of draws, each a part of the table.
UNCERTAINTY_HELP = {
    "out": "Study directory: parts/ (the table, one Parquet part of --batch draws each with its share of the band), "
    "band.csv (the band over time), figures/band.png, summary.md, study.json. Re-running the same study into it "
    "computes only the batches not stored yet (with more --cases, only the new draws); another study is refused.",
    "batch": f"Draws per batch: a part of the table and a task of the executor (default: {U.DEFAULT_BATCH}).",
    "max_samples": "draws (--cases)",
}


def _options(helps: dict[str, str]):
    """The options every study takes, with the help of ``helps`` (:data:`GRID_HELP`, :data:`UNCERTAINTY_HELP`)."""
    return functools.partial(_with_options, helps=helps)


def _with_options(func, helps: dict[str, str]):
    @click.option("--out", "out", required=True, type=click.Path(file_okay=False), help=helps["out"])
    @click.option("--params", "params_spec", default="paper", show_default=True, help=PARAMS_HELP)
    @click.option(
        "--executor",
        type=click.Choice(["process", "dask"]),
        default=None,
        help="process: a local process pool (the default); dask: Dask's distributed scheduler "
        "(needs: pip install 'deltarod[distributed]').",
    )
    @click.option(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="Dask scheduler address (e.g. tcp://10.0.0.5:8786); implies --executor dask. Without it, "
        "--executor dask starts a local Dask cluster.",
    )
    @click.option(
        "--workers",
        type=click.IntRange(min=1),
        default=None,
        help="Worker processes (default: every core); ignored with --scheduler.",
    )
    @click.option("--batch", type=click.IntRange(min=1), default=None, help=helps["batch"])
    @quiet_option
    @max_samples_option(MAX_CASES, helps["max_samples"])
    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        return func(*args, **kwargs)

    return wrapper


_common = _options(GRID_HELP)


def _execute(st, out, executor, scheduler, workers, batch, quiet) -> None:
    if executor is None:
        executor = "dask" if scheduler else "process"
    if executor == "process" and scheduler:
        raise DeltarodError("--scheduler is for --executor dask")
    if workers is not None and workers < 1:
        raise DeltarodError(f"--workers must be at least 1, got {workers}")
    if batch is not None and batch < 1:
        raise DeltarodError(f"--batch must be at least 1, got {batch}")
    if executor == "process":
        res = study_report.run(st, out, workers=workers, batch=batch, progress=not quiet)
    else:
        with studies.open_executor("dask", None if scheduler else workers, scheduler) as ex:
            res = study_report.run(st, out, ex, batch=batch, progress=not quiet)
    c = res.status_counts
    click.echo(
        f"{st.kind} study: {len(st.cases)} cases ({res.computed} computed, {res.reused} already stored); "
        f"{c['ok']} ok, {c['unreachable']} unreachable"
        + (f", {c['error']} error" if c["error"] else "")
        + f"; {res.seconds:.1f} s"
    )
    click.echo(res.headline)
    click.echo(f"table: {res.table_path}")
    click.echo(f"summary: {res.summary}")


@click.group("study", context_settings={"help_option_names": ["-h", "--help"]})
def study() -> None:
    """Model error studies: the paper's model against the reference over the workspace, over speed, over the
    parameters (every rung of the ladder, per leg and term), or under parameter uncertainty."""


@study.command()
@click.option("--x", "x", default="-0.2:0.2:9", show_default=True, help="Grid of x, " + RANGE_HELP)
@click.option("--y", "y", default="-0.2:0.2:9", show_default=True, help="Grid of y, " + RANGE_HELP)
@click.option("--z", "z", default="-0.95:-0.65:4", show_default=True, help="Grid of z, " + RANGE_HELP)
@click.option(
    "--width",
    type=Finite(min=0, min_open=True),
    default=0.1,
    show_default=True,
    help="Width of the gate-shaped move at each point (m, along x).",
)
@click.option("--height", type=Finite(min=0), default=0.025, show_default=True, help="Height of the move (m).")
@_common
def workspace(x, y, z, width, height, out, params_spec, executor, scheduler, workers, batch, quiet, max_samples) -> None:
    """Over a grid of platform positions: at each point a short gate-shaped move (0.1 s up, 0.4 s across,
    0.1 s down), centred there. Unreachable points are kept, marked."""
    st = studies.workspace(params_spec, x, y, z, width, height, max_samples=max_samples)
    _execute(st, out, executor, scheduler, workers, batch, quiet)


@study.command()
@click.option("--trajectory", "traj", default="gate", show_default=True, help="A standard trajectory: gate, line, line-axis.")
@click.option(
    "--factors",
    default="0.5,0.75,1,1.25,1.5,2",
    show_default=True,
    help="Time-scale factors, comma-separated (f > 1 slower; speed = 1/f); each segment must stay whole ms.",
)
@any_robot.robot_options
@click.option("--model", cls=ModelOption, type=ModelChoice(), default=None, help="with --robot: the model to study. ")
@click.option("--fix", default=None, help="with --robot: the model's switches to exact physics, or 'all'.")
@placement_options
@_common
def speed(
    traj,
    factors,
    robot_path,
    joints,
    task,
    model,
    fix,
    out,
    params_spec,
    executor,
    scheduler,
    workers,
    batch,
    quiet,
    centre_z,
    scale,
    max_samples,
) -> None:
    """The same trajectory time-scaled: how each term's error grows with speed (the paper's Delta, or any robot
    with --robot and one of its analytic motions, --joints NAME)."""
    if robot_path is not None:
        robot, motion = any_robot.load(robot_path, joints, task)
        m = any_robot.robot_model(model)
        reason = m.reason(robot.description)
        if reason is not None:
            raise DeltarodError(reason)
        st_ = robot_speed.speed(robot, motion, m, factors, m.fix(fix))
        robot_report.write_speed(st_, out)
        click.echo(f"speed study of {robot.name!r}: {len(st_.factors)} speeds; summary: {out}/summary.md")
        return
    any_robot.refuse_robot_options(joints, task)
    if model is not None or fix is not None:
        raise DeltarodError("--model and --fix apply with --robot (the Delta's study covers every rung of the paper's model)")
    st = studies.speed(params_spec, traj, factors, centre_z=centre_z, scale=scale, max_samples=max_samples)
    _execute(st, out, executor, scheduler, workers, batch, quiet)


@study.command()
@click.option(
    "--param",
    "changes",
    multiple=True,
    required=True,
    metavar="NAME=START:STOP:COUNT",
    help="A parameter to vary (any parameter key but alpha_deg, specification units); repeat for a second one.",
)
@click.option("--trajectory", "traj", default="gate", show_default=True, help="A standard trajectory: gate, line, line-axis.")
@placement_options
@_common
def sweep(changes, traj, out, params_spec, executor, scheduler, workers, batch, quiet, centre_z, scale, max_samples) -> None:
    """One or two parameters varied: the error of every rung of the ladder against them (the trajectory placed
    in the workspace of --params, the same motion for every value)."""
    st = studies.sweep(params_spec, list(changes), traj, centre_z=centre_z, scale=scale, max_samples=max_samples)
    _execute(st, out, executor, scheduler, workers, batch, quiet)


@study.command("uncertainty")
@click.option(
    "--spread",
    "spreads",
    multiple=True,
    metavar="KEY=normal:SIGMA",
    help="A parameter's spread: KEY=normal:SIGMA (standard deviation) or KEY=uniform:HALF (half-width), in the key's "
    "unit, or in % of the nominal value (e.g. m_p=normal:5%); repeat for more keys (independent).",
)
@click.option(
    "--from-identification",
    "identification",
    default=None,
    metavar="FILE",
    help="An identification.json of deltarod identify: its estimated keys drawn from the multivariate normal of "
    "its estimates and covariance, around its identified parameter set (then no --params); --spread adds other keys.",
)
@click.option("--cases", type=click.IntRange(min=1), default=1000, show_default=True, help="Number of parameter draws.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seed of the draws.")
@click.option("--trajectory", "traj", default="gate", show_default=True, help="A standard trajectory: gate, line, line-axis.")
@placement_options
@_options(UNCERTAINTY_HELP)
def uncertainty(
    spreads,
    identification,
    cases,
    seed,
    traj,
    centre_z,
    scale,
    out,
    params_spec,
    executor,
    scheduler,
    workers,
    batch,
    quiet,
    max_samples,
) -> None:
    """Parameter uncertainty: the band of the reference's torques and of the paper model's error over random
    parameter sets around --params, set against the model's structural error (is the paper's simplification larger
    than what is not known about the robot?).

    The cases run in batches (--batch draws each, default 250), each stored as a part of the table in OUT/parts as it
    finishes: a stopped study resumes where it stopped."""
    given = click.get_current_context().get_parameter_source("params_spec") != click.core.ParameterSource.DEFAULT
    if identification is not None and given:
        raise DeltarodError("--params and --from-identification: the identification's parameter set is the nominal")
    if identification is None and not spreads:
        raise DeltarodError("give --spread KEY=normal:SIGMA (repeat for more keys) or --from-identification FILE")
    st = U.uncertainty(
        None if identification is not None else params_spec,
        list(spreads),
        cases,
        seed,
        traj,
        centre_z=centre_z,
        scale=scale,
        batch=batch or U.DEFAULT_BATCH,
        max_samples=max_samples,
        identification=identification,
    )
    if executor is None:
        executor = "dask" if scheduler else "process"
    if executor == "process" and scheduler:
        raise DeltarodError("--scheduler is for --executor dask")
    if executor == "process":
        res = uncertainty_report.run(st, out, workers=workers, progress=not quiet)
    else:
        with studies.open_executor("dask", None if scheduler else workers, scheduler) as ex:
            res = uncertainty_report.run(st, out, ex, progress=not quiet)
    c = res.summary.counts
    click.echo(
        f"uncertainty study: {st.cases} draws in {st.batches} batches ({res.computed} computed, {res.reused} already "
        f"stored); {c['ok']} ok, {c['unreachable']} unreachable, {c['error']} refused; {res.seconds:.1f} s"
    )
    click.echo(res.headline)
    click.echo(f"summary: {res.summary_path}")


if __name__ == "__main__":  # pragma: no cover
    study()
