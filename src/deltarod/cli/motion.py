"""``deltarod trajectory``, ``joints``, ``torques`` and ``rod``: what the models compute along one trajectory."""

from __future__ import annotations

import click
import numpy as np

from ..analysis import four_axis as axis4
from ..analysis import streaming
from ..core import files, tool_motion, trajectories
from ..core import params as P
from ..core.errors import DeltarodError, cut, shown
from ..models import paper_model, registry
from .options import (
    PARAMS_HELP,
    TRAJ_HELP,
    ModelChoice,
    ModelOption,
    has_tool_columns,
    load_tool,
    load_trajectory,
    placement_options,
    quiet_option,
    refuse_robot_options,
    robot_options,
    tool_option,
    trajectory_source,
)
from .wrapper import friendly

FILE_HELP = " (CSV; Parquet when it ends in .parquet)"


def _group(ctx: click.Context) -> click.Group:
    root = ctx.find_root().command
    assert isinstance(root, click.Group)
    return root


@click.command(context_settings={"ignore_unknown_options": True, "allow_extra_args": True})
@click.argument("name")
@click.option("--out", "out", default=None, type=click.Path(dir_okay=False), help="Output CSV.")
@click.option(
    "--params",
    "params_spec",
    default=None,
    help=PARAMS_HELP + ": place the standard trajectory in this robot's workspace (default paper: the paper's way-points).",
)
@placement_options
@tool_option
@click.pass_context
@friendly
def trajectory(
    ctx: click.Context,
    name: str,
    out: str | None,
    params_spec: str | None,
    centre_z: float | None,
    scale: float | None,
    tool_turn: float | None,
) -> None:
    """Write a standard trajectory NAME (gate, line, line-axis, static:X,Y,Z) as CSV.

    `trajectory fourier [OPTIONS]` is an alias of `deltarod excite [OPTIONS]` (a Fourier excitation
    trajectory; its options in `deltarod excite --help`)."""
    if name == "fourier":
        if params_spec is not None:
            ctx.args = ["--params", params_spec] + list(ctx.args)
        if centre_z is not None or scale is not None or tool_turn is not None:
            raise DeltarodError(
                "--centre-z, --scale and --tool-turn apply to a standard trajectory (gate, line, line-axis), not fourier"
            )
        alias = _group(ctx).get_command(ctx, "excite")  # the group's copy, in the wrapper
        assert alias is not None
        return ctx.invoke(alias, **alias.make_context("fourier", list(ctx.args) + (["--out", out] if out else [])).params)
    if ctx.args:
        raise DeltarodError(f"unexpected option(s) {cut(' '.join(ctx.args))} for trajectory {shown(name)}")
    if out is None:
        raise DeltarodError("missing option --out FILE.csv")
    if name not in trajectories.STANDARD_NAMES and not name.startswith("static:"):
        trajectories.standard(name)  # the error for an unknown name
    if params_spec is None and centre_z is None and scale is None:
        tr = trajectories.standard(name)  # the paper's way-points, no robot to check against
    else:
        tr = load_trajectory(name, P.resolve(params_spec or "paper"), centre_z, scale)
    if tool_turn is not None:  # with the tool's columns psi, dpsi, ddpsi
        tool_motion.write(out, tr, tool_motion.turn(tr, tool_turn))
    else:
        files.write_trajectory(out, tr)
    click.echo(f"wrote {out}" + (f" ({tr.placement.reason})" if tr.placement is not None and not tr.placement.is_paper else ""))


@click.command()
@click.option("--trajectory", "traj", required=True, help=TRAJ_HELP)
@click.option("--params", "params_spec", default="paper", show_default=True, help=PARAMS_HELP)
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="Output joint file" + FILE_HELP + ".")
@quiet_option
@placement_options
@friendly
def joints(traj: str, params_spec: str, out: str, quiet: bool, centre_z: float | None, scale: float | None) -> None:
    """Write the joint trajectory (angles, rates, accelerations) of a platform trajectory."""
    prm = P.resolve(params_spec)
    n = streaming.write_joints(prm, trajectory_source(traj, prm, centre_z, scale), out, progress=not quiet)
    click.echo(f"wrote {out} ({n} samples)")


@click.command()
@click.option("--trajectory", "traj", default=None, help=TRAJ_HELP + " (the Delta; or --robot)")
@click.option("--params", "params_spec", default="paper", show_default=True, help=PARAMS_HELP)
@robot_options
@click.option("--model", cls=ModelOption, type=ModelChoice(), default=registry.EXACT, show_default=True, help="")
@click.option(
    "--fix",
    default=None,
    help="paper model only: switches to exact physics, comma-separated "
    "(rod-inertia, rod-metric, platform-mass, exact-bars) or 'all'.",
)
@click.option(
    "--out",
    "out",
    required=True,
    type=click.Path(dir_okay=False),
    help="Output torque file (t,tau1,tau2,tau3; t,tau_<joint>...)" + FILE_HELP + ".",
)
@click.option(
    "--terms",
    "terms_out",
    default=None,
    type=click.Path(dir_okay=False),
    help="Also write the torque terms"
    + FILE_HELP
    + "; --out then holds their sum (the torques without --terms to round-off, about 1e-14 N·m).",
)
@click.option(
    "--forces", "forces_out", default=None, type=click.Path(dir_okay=False), help="with --robot: also the closure forces CSV."
)
@quiet_option
@placement_options
@tool_option
@click.pass_context
@friendly
def torques(
    ctx: click.Context,
    traj: str | None,
    params_spec: str,
    robot_path: str | None,
    joints: str | None,
    task: str | None,
    model: str,
    fix: str | None,
    out: str,
    terms_out: str | None,
    forces_out: str | None,
    quiet: bool,
    centre_z: float | None,
    scale: float | None,
    tool_turn: float | None,
) -> None:
    """Actuator torques along a trajectory, from the reference, the paper's model or another registered model; of the
    paper's Delta (--trajectory) or of any closed-loop robot (--robot with --joints or --task).

    With the tool turning (--tool-turn, or a trajectory CSV's tool columns), the four-axis robot's: tau1..tau4.
    Otherwise a trajectory file is read, and the torques written, a chunk of samples at a time (memory does not
    grow with its length); CSV, or Parquet for a file ending in .parquet."""
    if robot_path is not None and tool_turn is not None:
        raise DeltarodError("--tool-turn turns the Delta's tool (--trajectory); a robot's joints are given by --joints")
    if robot_path is not None:
        if traj is not None:
            raise DeltarodError("--robot takes the motion of its joints (--joints or --task), not --trajectory")
        cmd = _group(ctx).get_command(ctx, "robot-torques")  # the any-robot path, loaded only for it
        assert cmd is not None
        kwargs = dict(robot_path=robot_path, joints=joints, task=task, model=model, fix=fix, out=out)
        return ctx.invoke(cmd, **kwargs, terms_out=terms_out, forces_out=forces_out)
    refuse_robot_options(joints, task)
    if forces_out is not None:
        raise DeltarodError("--forces applies with --robot only")
    if traj is None:
        raise DeltarodError("missing option --trajectory (or --robot with --joints)")
    prm = P.resolve(params_spec)
    if tool_turn is not None or has_tool_columns(traj):  # the four-axis robot: the trajectory held whole
        tr = load_trajectory(traj, prm, centre_z, scale)
        tool = load_tool(traj, tr, tool_turn)
        assert tool is not None
        terms4 = axis4.terms(prm, tr, tool, model, paper_model.parse_fix(fix or ""))
        text_tau = files.format_csv(axis4.TORQUE_COLUMNS, np.column_stack([tr.t, terms4.total]))
        with files.output_set():
            if terms_out is not None:
                terms4.write(terms_out)
            files.write_text_atomic(out, text_tau)
        click.echo(
            f"wrote {out}" + (f" and {terms_out}" if terms_out else "") + f" ({len(tr)} samples, four axes, model {model})"
        )
        return
    n = streaming.write_torques(model, prm, trajectory_source(traj, prm, centre_z, scale), out, terms_out, fix, not quiet)
    click.echo(f"wrote {out}" + (f" and {terms_out}" if terms_out else "") + f" ({n} samples, model {model})")


@click.command()
@click.option("--trajectory", "traj", required=True, help=TRAJ_HELP)
@click.option("--params", "params_spec", default="paper", show_default=True, help=PARAMS_HELP)
@click.option("--fix", default=None, help="ladder switches (rod-inertia, rod-metric change xi) or 'all'.")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="Output file" + FILE_HELP + ".")
@quiet_option
@placement_options
@friendly
def rod(traj: str, params_spec: str, fix: str | None, out: str, quiet: bool, centre_z: float | None, scale: float | None) -> None:
    """The rod's axis variables in coordinate systems 1 and 2, their rates and accelerations, xi and F (eqs. 3-33).

    System 1's rates are NaN where it is singular (the rod vertical, on the z axis)."""
    prm = P.resolve(params_spec)
    n = streaming.write_rod(prm, trajectory_source(traj, prm, centre_z, scale), out, fix, progress=not quiet)
    click.echo(f"wrote {out} ({n} samples)")
