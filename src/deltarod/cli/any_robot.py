"""Any closed-loop robot on the command line: the ``--robot``/``--joints``/``--task`` options that ``torques``,
``validate``, ``viz`` and ``study speed`` share, what those commands do with them, and ``deltarod robot PATH`` (what
a description holds: joints, closures, masses, mobility, internal freedoms, motions)."""

from __future__ import annotations

import sys

import click
import numpy as np

from .. import robot as robot_api
from ..analysis import joint_motion, robot_validation
from ..core import files
from ..core.errors import DeltarodError
from ..core.joint_trajectories import JointTrajectory
from ..models import registry
from ..models.generic import Robot
from ..reporting import robot_report
from .options import JOINTS_HELP, ROBOT_HELP, TASK_HELP, refuse_robot_options, robot_options  # noqa: F401  (defined in cli.options)
from .wrapper import friendly


def load(robot_path: str, joints: str | None, task: str | None) -> tuple[Robot, JointTrajectory]:
    """The robot at ``robot_path`` and the motion asked (``--joints`` or ``--task``, exactly one)."""
    if (joints is None) == (task is None):
        raise DeltarodError(
            "--robot needs the motion of its actuated joints: --joints FILE.csv (or a motion it names), or --task FILE.csv"
        )
    robot = robot_api.load(robot_path)
    motion = joint_motion.resolve(joints, robot) if joints is not None else joint_motion.task(task, robot)  # type: ignore[arg-type]
    return robot, motion


def robot_model(model: str | None) -> registry.Model:
    """The model ``--model`` names, for a loaded robot (default: the reference)."""
    return registry.get(model or registry.EXACT)


def write_torques(
    robot: Robot,
    motion: JointTrajectory,
    model_name: str | None,
    fix: str | None,
    out: str,
    terms_out: str | None,
    forces_out: str | None,
) -> str:
    """``torques --robot``: the model's torques (t, tau_<joint>), its terms and the reference's closure forces."""
    model = robot_model(model_name)
    reason = model.reason(robot.description)
    if reason is not None:
        raise DeltarodError(reason)
    terms = model.compute_robot(robot, motion, fix)
    header = ["t"] + [f"tau_{j}" for j in robot.joints]
    text_tau = files.format_csv(header, np.column_stack([motion.t, terms.total]))
    with files.output_set():  # every file asked, or none
        if terms_out is not None:
            files.write_csv(terms_out, terms.header, terms.table())
        if forces_out is not None:
            st = robot.states(motion)
            lam = robot.closure_forces(st, robot.torques(motion, st))
            cols = [
                f"{c.name}_{k}"
                for c in robot.description.closures
                for k in (("fx", "fy", "fz") + (("mx", "my", "mz") if c.kind == "6d" else ()))
            ]
            files.write_csv(forces_out, ["t"] + cols, np.column_stack([motion.t, lam]))
        files.write_text_atomic(out, text_tau)
    extra = "".join(f" and {p}" for p in (terms_out, forces_out) if p)
    return f"wrote {out}{extra} ({len(motion)} samples of {robot.name!r}, model {model.name})"


def validate(
    robot: Robot, motion: JointTrajectory, model_name: str | None, fix: str | None, out: str
) -> robot_validation.RobotRun:
    """``validate --robot``: the report of the model against the robot's reference."""
    model = robot_model(model_name)
    reason = model.reason(robot.description)
    if reason is not None:
        raise DeltarodError(reason)
    command = "deltarod " + " ".join(sys.argv[1:]) if sys.argv and "deltarod" in sys.argv[0] else "deltarod validate"
    r = robot_validation.run(robot, motion, model, model.fix(fix), command)
    robot_report.write(r, out)
    return r


@click.command("robot")
@click.argument("path", type=click.Path(exists=False))
@friendly
def robot_command(path: str) -> None:
    """What a robot description holds: joints, closures, masses, mobility and internal freedoms, its motions and the
    models that apply to it."""
    robot = robot_api.load(path)
    click.echo(robot.description.summary())
    click.echo(robot.mobility().text())
    click.echo(robot.assembly.text())
    click.echo(robot.solver_text())
    if robot.description.motions:
        click.echo("motions: " + ", ".join(robot.description.motions))
    click.echo("models: " + ", ".join(m.name for m in registry.for_robot(robot.description)))
