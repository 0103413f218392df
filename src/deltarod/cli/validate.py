"""``deltarod validate``: validation reports, against the reference or against a measured joint log."""

from __future__ import annotations

import sys

import click

from ..core import params as P
from ..core.errors import DeltarodError
from ..reporting import campaign, report
from . import any_robot
from .measured import run_validate_measured
from .options import (
    PARAMS_HELP,
    TRAJ_HELP,
    Finite,
    ModelChoice,
    ModelOption,
    load_tool,
    load_trajectory,
    placement_options,
    quiet_option,
    tool_option,
)
from .wrapper import fail, friendly


@click.command()
@click.option("--trajectory", "trajs", multiple=True, help=TRAJ_HELP + " (repeatable; default gate)")
@click.option("--params", "params_spec", default="paper", show_default=True, help=PARAMS_HELP)
@any_robot.robot_options
@click.option(
    "--model",
    cls=ModelOption,
    type=ModelChoice(),
    default=None,
    help="With --robot: the model to validate against its reference (default: the reference itself). Else: a model "
    "to validate against the reference too (its terms, its error), besides the paper's model and its "
    "ladder: a registered model, a plug-in, or module:function (docs/own-model.md). ",
)
@click.option(
    "--campaign",
    "campaign_file",
    default=None,
    type=click.Path(dir_okay=False),
    help="A campaign YAML (e.g. validation/campaign.yaml): a list of runs.",
)
@click.option(
    "--measured",
    default=None,
    type=click.Path(dir_okay=False),
    help="A measured joint log (docs/measured.md): validate the models against it instead.",
)
@click.option(
    "--measured-without-rod",
    default=None,
    type=click.Path(dir_okay=False),
    help="with --measured: a second log of the same motion without the rod (the paper's Figure 12).",
)
@click.option("--deg", is_flag=True, help="with --measured: unbracketed angles and rates are in degrees.")
@click.option("--kt", default=None, help="with --measured: torque constants K1,K2,K3 (N·m/A) when the log has currents.")
@click.option(
    "--window",
    default=0.025,
    show_default=True,
    type=Finite(min=0, min_open=True),
    help="with --measured: Savitzky-Golay window, s.",
)
@click.option("--order", default=5, show_default=True, type=click.IntRange(2, 12), help="with --measured: Savitzky-Golay order.")
@click.option("--fix", default=None, help="with --robot: the model's switches to exact physics, comma-separated, or 'all'.")
@click.option("--out", "out", required=True, type=click.Path(file_okay=False), help="Output directory.")
@quiet_option
@placement_options
@tool_option
@friendly
def validate(
    trajs: tuple[str, ...],
    params_spec: str,
    robot_path: str | None,
    joints: str | None,
    task: str | None,
    model: str | None,
    campaign_file: str | None,
    measured: str | None,
    measured_without_rod: str | None,
    deg: bool,
    kt: str | None,
    window: float,
    order: int,
    fix: str | None,
    out: str,
    quiet: bool,
    centre_z: float | None,
    scale: float | None,
    tool_turn: float | None,
) -> None:
    """Validation report(s): the paper's model against the reference, term by term, with the reference's checks;
    or, with --measured, every model against a measured joint log."""
    command = "deltarod " + " ".join(sys.argv[1:]) if sys.argv and "deltarod" in sys.argv[0] else "deltarod validate"
    if tool_turn is not None and (robot_path is not None or campaign_file or measured or len(trajs) > 1):
        raise DeltarodError("--tool-turn applies to one --trajectory of the Delta (the four-axis robot's report)")
    if robot_path is not None:
        if trajs or campaign_file or measured:
            raise DeltarodError(
                "--robot takes the motion of its joints (--joints or --task), not --trajectory, --campaign or --measured"
            )
        robot, motion = any_robot.load(robot_path, joints, task)
        rr = any_robot.validate(robot, motion, model, fix, out)
        click.echo(("PASS " if rr.passed else "FAIL ") + any_robot.robot_report.headline(rr))
        click.echo(f"report: {out}/report.html")
        if not rr.passed:
            fail("the reference failed its self-checks (see section 2 of the report)")
        return
    any_robot.refuse_robot_options(joints, task)
    if fix is not None:
        raise DeltarodError("--fix applies with --robot (the Delta's report shows every switch of the paper's model)")
    if measured is None:
        ctx = click.get_current_context()
        given = [
            f"--{name.replace('_', '-')}"
            for name in ("measured_without_rod", "deg", "kt", "window", "order")
            if ctx.get_parameter_source(name) is click.core.ParameterSource.COMMANDLINE
        ]
        if given:
            raise DeltarodError(f"{', '.join(given)} appl{'y' if len(given) > 1 else 'ies'} to --measured only (a joint log)")
    placing = centre_z is not None or scale is not None
    if measured is not None:
        if trajs or campaign_file:
            raise DeltarodError("give --measured, or --trajectory/--campaign, not both")
        if placing:
            raise DeltarodError("--centre-z and --scale place a standard trajectory; a measured log is used as it is")
        if model is not None:
            raise DeltarodError(
                "--measured validates every registered model already; --model applies to --trajectory and --campaign"
            )

        run_validate_measured(
            measured, measured_without_rod, params_spec, deg, kt, window, order, out, command, progress=not quiet
        )
        return
    if campaign_file is not None:
        if trajs:
            raise DeltarodError("give --campaign or --trajectory, not both")
        if placing:
            raise DeltarodError(
                "--centre-z and --scale apply to --trajectory, not to a campaign (its runs use the workspace rule)"
            )
        specs, text = campaign.load(campaign_file)
        results = campaign.run_many(
            specs,
            out,
            command=command,
            extra_hash=text,
            progress=not quiet,
            model=model,
            robots=campaign.load_robots(campaign_file),
        )
        where = f"{out}/index.html"
    elif len(trajs) > 1:
        specs = [campaign.RunSpec(t, params_spec) for t in trajs]
        results = campaign.run_many(
            specs,
            out,
            command=command,
            progress=not quiet,
            load_trajectory=lambda spec, prm: load_trajectory(spec, prm, centre_z, scale),
            model=model,
        )
        where = f"{out}/index.html"
    else:
        prm = P.resolve(params_spec)
        spec = trajs[0] if trajs else "gate"
        tr = load_trajectory(spec, prm, centre_z, scale)
        r = report.run(prm, params_spec, tr, command=command, model=model, tool=load_tool(spec, tr, tool_turn))
        report.write(r, out)
        results, where = [r.metrics], f"{out}/report.html"
    click.echo(report.summary_table(results))
    for m in results:
        if "fourth_axis" in m:
            click.echo(report.axis4_report.headline(m["fourth_axis"]))
        if "model" in m:
            click.echo(f"{m['run']['trajectory']}/{m['run']['params']}: " + report.model_headline(m["model"]).replace("`", ""))
    click.echo(f"report: {where}")
    failed = [m["run"]["trajectory"] + "/" + m["run"]["params"] for m in results if not m["checks_passed"]]
    if failed:
        fail("the reference failed its self-checks in: " + ", ".join(failed) + " (see section 2 of the report)")
