"""What the command modules share: option types and options (per-motor values, finite numbers, counts, seeds,
``--max-samples``, the placement options), their help texts, and the trajectory argument (:func:`load_trajectory`)."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import click

from ..analysis import streaming
from ..core import files, stream, tool_motion
from ..core.errors import DeltarodError, shown
from ..core.files import exists
from ..core.tool_motion import ToolMotion
from ..core.trajectories import STANDARD_NAMES
from ..models import registry
from ..robots.delta_rod.workspace import resolve


def per_motor(text: str, option: str, what: str, positive: bool = False) -> tuple[float, float, float]:
    """``A,B,C`` (or one value for all three motors) as three finite numbers, non-negative (or ``positive``)."""
    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) == 1:
        vals *= 3
    ok = len(vals) == 3 and all(math.isfinite(v) and (v > 0 if positive else v >= 0) for v in vals)
    if not ok:
        kind = "positive" if positive else "non-negative"
        raise DeltarodError(f"--{option} expects one or three {kind} {what} separated by commas, got {shown(text)}")
    return tuple(vals)  # type: ignore[return-value]


class ModelChoice(click.Choice):
    """A model of :mod:`deltarod.models.registry`, read when the command runs (a model registered later, and the
    plug-in models, are offered too): ``before`` and ``after`` are choices that are not models (``none``,
    ``difference``), ``only`` keeps the models a command can use, ``delta`` only those with the Delta's form. A
    former name of a model is refused with one line naming its new name; a name ``module:function`` (or
    ``file.py:function``) is imported and registered (:func:`deltarod.models.registry.from_reference`)."""

    def __init__(
        self,
        before: tuple[str, ...] = (),
        after: tuple[str, ...] = (),
        only: Callable[[registry.Model], bool] | None = None,
        delta: bool = False,
    ) -> None:
        self.before, self.after, self.only, self.delta = before, after, only, delta
        super().__init__(())

    def _offered(self, m: registry.Model) -> bool:
        return (self.only is None or self.only(m)) and (not self.delta or m.terms is not None)

    @property
    def choices(self) -> tuple[str, ...]:
        models = tuple(m.name for m in registry.models() if self._offered(m))
        return self.before + models + self.after

    @choices.setter
    def choices(self, value) -> None:  # click.Choice.__init__ sets it; the registry is the list
        pass

    def convert(self, value, param, ctx):
        known = registry.registered(value) if isinstance(value, str) else None
        if known is not None and self._offered(known):  # a model registered in code: no plug-in scan needed
            return value
        if value in registry.RENAMED and value not in self.choices:
            self.fail(
                f"{value!r} is the former name of the model {registry.RENAMED[value]!r}: use {registry.RENAMED[value]!r}",
                param,
                ctx,
            )
        if isinstance(value, str) and ":" in value and value not in self.choices:
            try:
                m = registry.get(value)
            except DeltarodError as exc:
                self.fail(str(exc), param, ctx)
            if not self._offered(m):
                self.fail(f"the {m.label} cannot be used here" + (" (it has no Delta form)" if self.delta else ""), param, ctx)
            return m.name
        return super().convert(value, param, ctx)


class ModelOption(click.Option):
    """An option taking a model (:class:`ModelChoice`) whose help ends with the registered models' one-line
    descriptions, read when the help is shown (not when the command's module is imported, so that a model
    registered later, or a plug-in, is listed)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.help_prefix = self.help or ""

    def get_help_record(self, ctx):
        self.help = self.help_prefix + registry.help_text() + "."
        return super().get_help_record(ctx)


class Finite(click.FloatRange):
    """A finite number, optionally in a range (click's FloatRange lets nan and inf through)."""

    name = "finite number"

    def _describe_range(self) -> str:
        """The range for help texts: none when unbounded (click would print ``x<=None``)."""
        return "" if self.min is None and self.max is None else super()._describe_range()

    def convert(self, value, param, ctx):
        rv = super().convert(value, param, ctx)
        if not math.isfinite(rv):
            self.fail(f"{shown(value)} is not a finite number", param, ctx)
        return rv


class Count(click.ParamType):
    """A whole number >= ``minimum``, also written like ``1e6``."""

    name = "count"

    def __init__(self, minimum: int = 1):
        self.minimum = minimum

    def convert(self, value, param, ctx):
        n: int | None
        if isinstance(value, int) and not isinstance(value, bool):
            n = value
        else:
            try:
                x = float(str(value).strip())
                n = int(x) if math.isfinite(x) and x == int(x) else None
            except (ValueError, OverflowError):
                n = None
            if n is None:
                self.fail(f"{shown(value)} is not a whole number", param, ctx)
        if n < self.minimum:
            self.fail(f"{n} is less than {self.minimum}", param, ctx)
        return n


def renamed_option(old: str, new: str):
    """A hidden option ``old`` (taking a value) that is refused with a one-line hint to its spelling ``new``:
    one spelling per concept on every command (``--torque-noise``, ``--counts``)."""

    def refuse(ctx: click.Context, param: click.Parameter, value) -> None:
        if value is not None:
            raise click.UsageError(f"{old} is spelt {new} on every command: pass {new} {value}", ctx)

    return click.option(
        old,
        "renamed_" + old.strip("-").replace("-", "_"),
        default=None,
        hidden=True,
        expose_value=False,
        is_eager=True,
        callback=refuse,
    )


#: A random seed: numpy takes any non-negative whole number.
SEED = click.IntRange(min=0)


def max_samples_option(default: int, unit: str):
    """The ``--max-samples N`` option of every command whose options choose a size (docs/robustness.md)."""
    return click.option(
        "--max-samples",
        "max_samples",
        type=Count(1),
        default=default,
        show_default=True,
        help=f"Largest number of {unit} to compute: a bigger request is refused before any memory is "
        "spent (raise it to ask for more).",
    )


def quiet_option(func):
    """``--quiet``: no progress bar (one spelling on every command that shows one)."""
    return click.option("--quiet", is_flag=True, help="No progress bar.")(func)


#: Help of the placement options (the same on every command that takes a trajectory).
CENTRE_Z_HELP = (
    "Place a standard trajectory (gate, line, line-axis) with its centre (the paper's (0, 0, -0.8) m) at "
    "height Z, m (default: the workspace rule, docs/workspace.md)."
)
SCALE_HELP = "Scale a standard trajectory's shape about its centre by K (default: 1 if it fits the workspace, docs/workspace.md)."


def placement_options(func):
    """``--centre-z Z`` and ``--scale K``: where a standard trajectory is placed (one spelling on every command)."""

    func = click.option("--scale", "scale", type=float, default=None, metavar="K", help=SCALE_HELP)(func)
    return click.option("--centre-z", "centre_z", type=float, default=None, metavar="Z", help=CENTRE_Z_HELP)(func)


#: Help of the options that name a trajectory and a parameter set (the same on every command).
TRAJ_HELP = "gate, line, line-axis, static:X,Y,Z, or a trajectory CSV file"
PARAMS_HELP = "preset (paper, paper-identified) or a YAML parameter file"


def has_tool_columns(spec: str) -> bool:
    """Whether the trajectory ``spec`` is a file with the tool's columns (psi, dpsi, ddpsi: the four-axis robot)."""
    named = spec in STANDARD_NAMES or spec.startswith("static:")
    if named or not files.exists(spec) or not Path(spec).is_file():
        return False
    try:
        reader = stream.open_table(spec, [], time_column=None)
    except DeltarodError:
        return False  # its reader says what is wrong with it
    reader.close()
    return any(c in reader.header for c in tool_motion.COLUMNS)


def trajectory_source(spec: str, prm=None, centre_z: float | None = None, scale: float | None = None) -> streaming.Source:
    """:func:`load_trajectory` as a source of chunks (:mod:`deltarod.analysis.streaming`): a trajectory file is read a
    chunk at a time (checked against ``prm``, as a file read whole is); a standard one is one chunk."""
    named = spec in STANDARD_NAMES or spec.startswith("static:")
    if not named and centre_z is None and scale is None and files.exists(spec):
        return streaming.trajectory_file(spec, prm)
    return streaming.whole(load_trajectory(spec, prm, centre_z, scale))


def load_trajectory(spec: str, prm=None, centre_z: float | None = None, scale: float | None = None):
    """A standard trajectory name, ``static:X,Y,Z``, or a trajectory CSV file; with the robot's parameters
    ``prm``, a standard one is placed in its workspace (``centre_z``, ``scale`` override the rule) and any one is
    checked against it. Says where a standard trajectory was placed when that is not the paper's way-points."""
    tr = resolve(spec, prm, centre_z, scale)
    if tr.placement is not None and not tr.placement.is_paper:
        given = tr.placement.height_rule == "given" and tr.placement.scale_rule == "given"
        click.echo(
            f"{tr.name}: placed with its centre at z = {tr.placement.centre_z:.6g} m, scale {tr.placement.scale:g} "
            f"({'as given' if given else 'the workspace rule, docs/workspace.md'})",
            err=True,
        )
    return tr


#: Help of ``--tool-turn`` (the same on every command that takes it).
TOOL_TURN_HELP = (
    "Turn the tool (the fourth axis) by DEG, rest to rest with the quintic law, over the trajectory's middle segment "
    "(the gate's traverse; the line's only one): the four-axis robot (docs/specification.md#the-fourth-axis). A "
    "trajectory CSV may carry the tool's angle instead (columns psi, dpsi, ddpsi)."
)


def tool_option(func):
    """``--tool-turn DEG``: the tool's rotation along the trajectory (the four-axis robot)."""
    return click.option("--tool-turn", "tool_turn", type=Finite(), default=None, metavar="DEG", help=TOOL_TURN_HELP)(func)


def load_tool(spec: str, traj, tool_turn: float | None) -> ToolMotion | None:
    """The tool's motion along ``traj``: ``--tool-turn`` (DEG) over its middle segment, else the optional tool columns
    of a trajectory CSV ``spec``; None when neither gives one."""
    if tool_turn is not None:
        return tool_motion.turn(traj, tool_turn)
    if spec not in STANDARD_NAMES and not spec.startswith("static:") and exists(Path(spec)):
        return tool_motion.read(spec, traj)
    return None


# ------------------------------------------------------------------------------------------ any robot
ROBOT_HELP = (
    "Any closed-loop robot instead of the paper's Delta: a URDF with its closure sidecar (or the folder holding them), "
    "a folder with robot.urdf + robot.yaml (example-parallel-robots), or an MJCF file (docs/robots.md)."
)
JOINTS_HELP = "with --robot: the motion of its actuated joints, a joint trajectory CSV (t, q_<joint>, ...) or a motion it names."
TASK_HELP = "with --robot: a trajectory CSV of its end effector (t, x, y, z, ...) instead of --joints."


def robot_options(func):
    """``--robot PATH``, ``--joints SPEC``, ``--task FILE``."""
    func = click.option("--task", "task", default=None, type=click.Path(dir_okay=False), help=TASK_HELP)(func)
    func = click.option("--joints", "joints", default=None, help=JOINTS_HELP)(func)
    return click.option("--robot", "robot_path", default=None, type=click.Path(exists=False), help=ROBOT_HELP)(func)


def refuse_robot_options(joints: str | None, task: str | None) -> None:
    """``--joints`` and ``--task`` need ``--robot``."""
    given = [o for o, v in (("--joints", joints), ("--task", task)) if v is not None]
    if given:
        raise DeltarodError(
            f"{' and '.join(given)} appl{'y' if len(given) > 1 else 'ies'} with --robot only (the Delta takes --trajectory)"
        )
