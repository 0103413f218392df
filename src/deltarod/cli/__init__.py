"""The ``deltarod`` command: argument handling only; the work is in the library."""

from __future__ import annotations

import functools
import sys

import click
import numpy as np

from .cli_options import Finite, max_samples_option, placement_options
from .errors import DeltarodError, SizeError, cut, shown
from .limits import MAX_FRAMES


def _fail(message: str, code: int = 2) -> None:
    click.echo(f"deltarod: error: {' '.join(str(message).split())}", err=True)
    sys.exit(code)


#: Most warnings shown after a command that succeeded (a failed command shows its one error line only).
MAX_WARNINGS = 5


OUTPUT_OPTIONS = ("out", "terms_out", "html")  # the options that name what a command writes
INTO_EXISTING = "--into-existing"
INTO_EXISTING_HELP = ("Write into an --out folder that holds files deltarod did not write; they are left untouched "
                      "(without it such a folder is refused). deltarod's own earlier output there is replaced.")


def _command_line(ctx: click.Context) -> str:
    import shlex

    if sys.argv and "deltarod" in sys.argv[0]:
        return "deltarod " + shlex.join(sys.argv[1:])
    return ctx.command_path


def _check_outputs(ctx: click.Context, kwargs: dict) -> None:
    """Refuse, before any work, an output that would delete or overwrite a file deltarod did not write."""
    from . import output

    for p in ctx.command.params:
        value = kwargs.get(p.name)
        if p.name in OUTPUT_OPTIONS and isinstance(p.type, click.Path) and value is not None:
            if isinstance(value, str) and not value.strip():
                raise DeltarodError(f"{p.opts[0]} is empty: give a {'file' if p.type.file_okay else 'folder'} name"
                                    + ("" if p.type.file_okay else " (. for the current folder)"))
            (output.check_file if p.type.file_okay else output.check_dir)(value)


def _friendly(func):
    """Turn library errors (and unexpected ones) into one line on stderr, unless --debug; check the outputs
    first and write them by the output rule (deltarod.output), beside foreign files with --into-existing.
    Python and numpy warnings are held back: after a success each distinct one is shown as one line; after a
    failure, none."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        import warnings

        from . import output

        ctx = click.get_current_context()
        debug = ctx.find_root().params.get("debug", False)
        into_existing = bool(kwargs.pop("into_existing", False))
        with warnings.catch_warnings(record=True) as caught:  # the filters in force decide what is recorded
            try:
                with output.policy(into_existing=into_existing or None, command=_command_line(ctx)):
                    _check_outputs(ctx, kwargs)
                    result = func(*args, **kwargs)
            except output.OutputConflict as exc:
                if debug:
                    raise
                hint = exc.beside and any(p.name == "into_existing" for p in ctx.command.params) and not into_existing
                _fail(str(exc) + (f", or pass {INTO_EXISTING} to write beside them (they are left untouched)" if hint else ""))
            except SizeError as exc:
                if debug:
                    raise
                option = "--" + exc.parameter.replace("_", "-")
                need = f"{exc.needed:.0f}" if exc.needed < 1e15 else "N"
                _fail(f"{exc}; pass {option} {need} to allow it")
            except DeltarodError as exc:
                if debug:
                    raise
                _fail(str(exc))
            except (OSError, MemoryError) as exc:
                if debug:
                    raise
                _fail(f"{type(exc).__name__}: {cut(str(exc), 300)}")
            except click.exceptions.ClickException:
                raise
            except Exception as exc:  # noqa: BLE001 - a bug is still one line (the traceback with --debug)
                if debug:
                    raise
                _fail(f"internal error ({type(exc).__name__}: {cut(str(exc), 200)}); run with --debug for the traceback "
                      "and please report it", code=1)
        seen: list[str] = []
        for w in caught:
            text = " ".join(str(w.message).split())
            if text not in seen:
                seen.append(text)
        for text in seen[:MAX_WARNINGS]:
            click.echo(f"deltarod: warning: {cut(text, 300)}", err=True)
        return result

    return wrapper


class _Main(click.Group):
    """The ``deltarod`` group: SIGINT, SIGTERM (and SIGHUP) stop a command cleanly, its temporaries removed
    and nothing half-written left, with the shell's exit status 128 + the signal number (130, 143, 129); click's
    usage errors (a missing option, a value of the wrong type, an unknown command) are one line on stderr too,
    like every other error."""

    def invoke(self, ctx: click.Context):
        import signal

        from . import output

        with output.raising():
            try:
                return super().invoke(ctx)
            except KeyboardInterrupt as exc:
                signum = exc.signum if isinstance(exc, output.Interrupted) else int(signal.SIGINT)
                click.echo(f"deltarod: stopped by {signal.Signals(signum).name}; nothing half-written was left", err=True)
                raise click.exceptions.Exit(128 + signum) from None

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        try:
            code = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click.exceptions.ClickException as exc:
            if type(exc).__name__ == "NoArgsIsHelpError":  # a group without a command: its help, as click shows it
                exc.show()
                sys.exit(exc.exit_code)
            ctx = getattr(exc, "ctx", None)
            hint = f" (see '{ctx.command_path} --help')" if ctx is not None else ""
            _fail(exc.format_message() + hint, exc.exit_code)
        except click.exceptions.Abort as exc:  # Ctrl-C outside a command (while click reads the arguments)
            interrupted = isinstance(exc.__cause__, KeyboardInterrupt)
            click.echo("deltarod: interrupted" if interrupted else "deltarod: aborted", err=True)
            sys.exit(130 if interrupted else 1)
        sys.exit(code if isinstance(code, int) and not isinstance(code, bool) else 0)  # an Exit's status, or 0


def load_trajectory(spec: str, prm=None, centre_z: float | None = None, scale: float | None = None):
    """A standard trajectory name, ``static:X,Y,Z``, or a trajectory CSV file; with the robot's parameters
    ``prm``, a standard one is placed in its workspace (``centre_z``, ``scale`` override the rule) and any one is
    checked against it. Says where a standard trajectory was placed when that is not the paper's way-points."""
    from .trajectories import resolve

    tr = resolve(spec, prm, centre_z, scale)
    if tr.placement is not None and not tr.placement.is_paper:
        click.echo(f"{tr.name}: placed with its centre at z = {tr.placement.centre_z:.6g} m, scale {tr.placement.scale:g} "
                   f"({'as given' if tr.placement.height_rule == 'given' and tr.placement.scale_rule == 'given' else 'the workspace rule, docs/workspace.md'})", err=True)
    return tr


TRAJ_HELP = "gate, line, line-axis, static:X,Y,Z, or a trajectory CSV file"
PARAMS_HELP = "preset (paper, paper-identified) or a YAML parameter file"


@click.group(cls=_Main, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--debug", is_flag=True, help="Show full tracebacks on errors.")
@click.version_option(package_name="deltarod")
def main(debug: bool) -> None:
    """deltarod: the paper's Delta-with-rod model against an exact Pinocchio reference."""


@main.command(context_settings={"ignore_unknown_options": True, "allow_extra_args": True})
@click.argument("name")
@click.option("--out", "out", default=None, type=click.Path(dir_okay=False), help="Output CSV.")
@click.option("--params", "params_spec", default=None,
              help=PARAMS_HELP + ": place the standard trajectory in this robot's workspace (default paper: the paper's way-points).")
@placement_options
@click.pass_context
@_friendly
def trajectory(ctx: click.Context, name: str, out: str | None, params_spec: str | None, centre_z: float | None,
               scale: float | None) -> None:
    """Write a standard trajectory NAME (gate, line, line-axis, static:X,Y,Z) as CSV; `trajectory fourier
    [OPTIONS]` writes a Fourier excitation trajectory (the options of `deltarod excite --help`)."""
    from . import files, params as P, trajectories

    if name == "fourier":
        if params_spec is not None:
            ctx.args = ["--params", params_spec] + list(ctx.args)
        if centre_z is not None or scale is not None:
            raise DeltarodError("--centre-z and --scale place a standard trajectory (gate, line, line-axis), not fourier")
        return ctx.invoke(main.commands["excite"], **_excite.make_context("fourier", list(ctx.args) + (["--out", out] if out else [])).params)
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
    files.write_trajectory(out, tr)
    click.echo(f"wrote {out}" + (f" ({tr.placement.reason})" if tr.placement is not None and not tr.placement.is_paper else ""))


@main.command()
@click.argument("name")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="Output YAML.")
@_friendly
def params(name: str, out: str) -> None:
    """Write the parameter preset NAME (paper, paper-identified) as YAML, for editing."""
    from . import params as P

    P.save(P.preset(name), out)
    click.echo(f"wrote {out}")


@main.command()
@click.option("--trajectory", "traj", required=True, help=TRAJ_HELP)
@click.option("--params", "params_spec", default="paper", show_default=True, help=PARAMS_HELP)
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="Output joint CSV.")
@placement_options
@_friendly
def joints(traj: str, params_spec: str, out: str, centre_z: float | None, scale: float | None) -> None:
    """Write the joint trajectory (angles, rates, accelerations) of a platform trajectory."""
    from . import files, kinematics, params as P

    prm = P.resolve(params_spec)
    tr = load_trajectory(traj, prm, centre_z, scale)
    jm = kinematics.trajectory_joints(prm, tr)
    files.write_joints(out, tr.t, jm.theta, jm.dtheta, jm.ddtheta)
    click.echo(f"wrote {out} ({len(tr)} samples)")


@main.command()
@click.option("--params", "params_spec", default="paper", show_default=True, help=PARAMS_HELP)
@click.option("--out", "out", required=True, type=click.Path(file_okay=False), help="Output directory.")
@_friendly
def urdf(params_spec: str, out: str) -> None:
    """Write the robot's URDF tree and its loop closures (YAML sidecar) for a parameter set."""
    from . import description, params as P

    paths = description.write(P.resolve(params_spec), out)
    click.echo("wrote " + ", ".join(str(p) for p in paths))


MODELS = ("reference", "paper", "mujoco")


def model_terms(model: str, prm, tr, fix: str | None):
    """Torque terms of ``model`` along ``tr`` (library dispatch shared by the commands)."""
    if model in ("reference", "mujoco"):
        if fix:
            raise DeltarodError("--fix applies to --model paper only")
        if model == "mujoco":
            from . import mujoco_reference

            return mujoco_reference.terms(prm, tr)
        from . import reference

        return reference.build(prm).terms(tr)
    from . import paper_model

    return paper_model.terms(prm, tr, paper_model.parse_fix(fix or ""))


@main.command()
@click.option("--trajectory", "traj", required=True, help=TRAJ_HELP)
@click.option("--params", "params_spec", default="paper", show_default=True, help=PARAMS_HELP)
@click.option("--model", type=click.Choice(MODELS), default="reference", show_default=True,
              help="reference: exact Pinocchio closed-loop model; paper: Zhang et al.'s model; "
              "mujoco: the exact model computed with MuJoCo (needs deltarod[mujoco]).")
@click.option("--fix", default=None, help="paper model only: switches to exact physics, comma-separated "
              "(rod-inertia, rod-metric, platform-mass, exact-bars) or 'all'.")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="Output torque CSV (t,tau1,tau2,tau3).")
@click.option("--terms", "terms_out", default=None, type=click.Path(dir_okay=False), help="Also write the torque terms CSV.")
@placement_options
@_friendly
def torques(traj: str, params_spec: str, model: str, fix: str | None, out: str, terms_out: str | None,
            centre_z: float | None, scale: float | None) -> None:
    """Actuator torques along a trajectory, from the reference or the paper's model."""
    from . import files, params as P

    prm = P.resolve(params_spec)
    tr = load_trajectory(traj, prm, centre_z, scale)
    if model in ("reference", "mujoco") and terms_out is None and not fix:
        if model == "mujoco":
            from . import mujoco_reference

            tau = mujoco_reference.torques(prm, tr)
        else:
            from . import reference

            tau = reference.build(prm).torques(tr)
        files.write_torques(out, tr.t, tau)
    else:
        terms = model_terms(model, prm, tr, fix)
        text_tau = files.format_csv(files.TORQUE_COLUMNS, np.column_stack([tr.t, terms.total]))
        with files.output_set():  # the torques and the terms: both files or neither
            if terms_out is not None:
                terms.write(terms_out)
            files.write_text_atomic(out, text_tau)
    click.echo(f"wrote {out}" + (f" and {terms_out}" if terms_out else "") + f" ({len(tr)} samples, model {model})")


@main.command()
@click.option("--trajectory", "trajs", multiple=True, help=TRAJ_HELP + " (repeatable; default gate)")
@click.option("--params", "params_spec", default="paper", show_default=True, help=PARAMS_HELP)
@click.option("--campaign", "campaign_file", default=None, type=click.Path(dir_okay=False),
              help="A campaign YAML (e.g. validation/campaign.yaml): a list of runs.")
@click.option("--measured", default=None, type=click.Path(dir_okay=False),
              help="A measured joint log (docs/measured.md): validate the models against it instead.")
@click.option("--measured-without-rod", default=None, type=click.Path(dir_okay=False),
              help="with --measured: a second log of the same motion without the rod (the paper's Figure 12).")
@click.option("--deg", is_flag=True, help="with --measured: unbracketed angles and rates are in degrees.")
@click.option("--kt", default=None, help="with --measured: torque constants K1,K2,K3 (N·m/A) when the log has currents.")
@click.option("--window", default=0.025, show_default=True, type=Finite(min=0, min_open=True), help="with --measured: Savitzky-Golay window, s.")
@click.option("--order", default=5, show_default=True, type=click.IntRange(2, 12), help="with --measured: Savitzky-Golay order.")
@click.option("--out", "out", required=True, type=click.Path(file_okay=False), help="Output directory.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@placement_options
@_friendly
def validate(trajs: tuple[str, ...], params_spec: str, campaign_file: str | None, measured: str | None,
             measured_without_rod: str | None, deg: bool, kt: str | None, window: float, order: int, out: str,
             quiet: bool, centre_z: float | None, scale: float | None) -> None:
    """Validation report(s): the paper's model against the reference, term by term, with the reference's checks;
    or, with --measured, every model against a measured joint log."""
    from . import campaign, report

    command = "deltarod " + " ".join(sys.argv[1:]) if sys.argv and "deltarod" in sys.argv[0] else "deltarod validate"
    if measured is None:
        ctx = click.get_current_context()
        given = [f"--{name.replace('_', '-')}" for name in ("measured_without_rod", "deg", "kt", "window", "order")
                 if ctx.get_parameter_source(name) is click.core.ParameterSource.COMMANDLINE]
        if given:
            raise DeltarodError(f"{', '.join(given)} appl{'y' if len(given) > 1 else 'ies'} to --measured only (a joint log)")
    placing = centre_z is not None or scale is not None
    if measured is not None:
        if trajs or campaign_file:
            raise DeltarodError("give --measured, or --trajectory/--campaign, not both")
        if placing:
            raise DeltarodError("--centre-z and --scale place a standard trajectory; a measured log is used as it is")
        from .cli_measured import run_validate_measured

        run_validate_measured(measured, measured_without_rod, params_spec, deg, kt, window, order, out, command)
        return
    if campaign_file is not None:
        if trajs:
            raise DeltarodError("give --campaign or --trajectory, not both")
        if placing:
            raise DeltarodError("--centre-z and --scale apply to --trajectory, not to a campaign (its runs use the workspace rule)")
        specs, text = campaign.load(campaign_file)
        results = campaign.run_many(specs, out, command=command, extra_hash=text, progress=not quiet)
        where = f"{out}/index.html"
    elif len(trajs) > 1:
        specs = [campaign.RunSpec(t, params_spec) for t in trajs]
        results = campaign.run_many(specs, out, command=command, progress=not quiet,
                                    load_trajectory=lambda spec, prm: load_trajectory(spec, prm, centre_z, scale))
        where = f"{out}/index.html"
    else:
        from . import params as P

        prm = P.resolve(params_spec)
        r = report.run(prm, params_spec, load_trajectory(trajs[0] if trajs else "gate", prm, centre_z, scale), command=command)
        report.write(r, out)
        results, where = [r.metrics], f"{out}/report.html"
    click.echo(report.summary_table(results))
    click.echo(f"report: {where}")
    failed = [m["run"]["trajectory"] + "/" + m["run"]["params"] for m in results if not m["checks_passed"]]
    if failed:
        _fail("the reference failed its self-checks in: " + ", ".join(failed) + " (see section 2 of the report)")


@main.command()
@click.option("--trajectory", "traj", required=True, help=TRAJ_HELP)
@click.option("--params", "params_spec", default="paper", show_default=True, help=PARAMS_HELP)
@click.option("--speed", type=float, default=1.0, show_default=True, help="Playback speed, times real time.")
@click.option("--loop", is_flag=True, help="Live viewer: play again and again until Ctrl-C.")
@click.option("--color-by", "color_by", type=click.Choice(("none", "reference", "paper", "difference")),
              default="none", show_default=True,
              help="Colour each upper arm by its torque (difference: paper minus reference).")
@click.option("--rod-force", "show_force", is_flag=True, help="Show the rod's force on the platform (paper model).")
@click.option("--fps", type=float, default=60.0, show_default=True, help="Frames per second shown.")
@click.option("--html", "html", default=None, type=click.Path(dir_okay=False),
              help="Write a self-contained HTML page instead of serving a live viewer.")
@placement_options
@max_samples_option(MAX_FRAMES, "frames")
@_friendly
def viz(traj: str, params_spec: str, speed: float, loop: bool, color_by: str, show_force: bool, fps: float,
        html: str | None, centre_z: float | None, scale: float | None, max_samples: int) -> None:
    """3D view of the robot along a trajectory: a live meshcat viewer on 127.0.0.1, or an HTML page."""
    from . import params as P, reference, viz as V

    prm = P.resolve(params_spec)
    tr = load_trajectory(traj, prm, centre_z, scale)
    V.frame_indices(tr.t, fps, speed, max_samples)  # the size check, before anything is computed
    ref = reference.build(prm)
    q = ref.states(tr).q
    torque = V.arm_torques(color_by, prm, tr, ref)
    force = V.rod_force(prm, tr) if show_force else None
    if html is not None:
        if loop:
            raise DeltarodError("--loop applies to the live viewer only, not with --html")
        res = V.static_html(html, ref, q, tr.t, fps=fps, speed=speed, torque=torque, rod_force=force,
                            title=f"{tr.name} ({params_spec})", max_samples=max_samples)
        click.echo(f"wrote {html} ({res.frames} frame{'s' if res.frames != 1 else ''} at {fps:g} fps, speed x{speed:g}, {res.size / 1e6:.2f} MB)")
        if res.tau_max is not None:
            click.echo(V.range_text(res.tau_max))
        return
    if V.live(ref, q, tr.t, speed=speed, loop=loop, fps=fps, torque=torque, rod_force=force, out=click.echo,
              max_samples=max_samples):
        from . import output

        raise output.Interrupted(output.last_signal or 2)  # stopped by Ctrl-C (or SIGTERM): the shell's status


@main.command()
@click.option("--trajectory", "traj", required=True, help=TRAJ_HELP)
@click.option("--params", "params_spec", default="paper", show_default=True, help=PARAMS_HELP)
@click.option("--fix", default=None, help="ladder switches (rod-inertia, rod-metric change xi) or 'all'.")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="Output CSV.")
@placement_options
@_friendly
def rod(traj: str, params_spec: str, fix: str | None, out: str, centre_z: float | None, scale: float | None) -> None:
    """The rod's axis variables in coordinate systems 1 and 2, their rates and accelerations, xi and F (eqs. 3-33).

    System 1's rates are NaN where it is singular (the rod vertical, on the z axis)."""
    from . import files, paper_model, params as P

    prm = P.resolve(params_spec)
    tr = load_trajectory(traj, prm, centre_z, scale)
    rs = paper_model.rod_state(prm, tr, paper_model.parse_fix(fix or ""))
    header, cols = ["t"], [tr.t]
    for sysname, arrs in (("s1", (rs.phi1, rs.dphi1, rs.ddphi1)), ("s2", (rs.phi2, rs.dphi2, rs.ddphi2))):
        for prefix, arr in zip(("", "d", "dd"), arrs):
            header += [f"{sysname}_{prefix}{v}" for v in ("l", "theta", "phi")]
            cols.append(arr)
    header += ["xi_l", "xi_theta", "xi_phi", "Fx", "Fy", "Fz"]
    cols += [rs.xi, rs.F]
    files.write_csv(out, header, np.column_stack(cols))
    click.echo(f"wrote {out} ({len(tr)} samples)")


def _friendly_copy(cmd: click.Command) -> click.Command:
    """A copy of a command (or group) whose callbacks report errors as one line; the original is left as it is."""
    import copy

    new = copy.copy(cmd)
    new.params = list(cmd.params)  # options added to the copy (--into-existing) stay off the original
    if isinstance(cmd, click.Group):
        new.commands = {name: _friendly_copy(sub) for name, sub in cmd.commands.items()}
    elif cmd.callback is not None:
        new.callback = _friendly(cmd.callback)
    return new


def _register(cmd: click.Command) -> None:
    """Add a command defined in another module, with the same one-line error handling."""
    main.add_command(_friendly_copy(cmd))


from .cli_control import control as _control  # noqa: E402
from .cli_identify import excite as _excite, identify as _identify, measure as _measure  # noqa: E402
from .cli_measured import synthetic_log as _synthetic_log, validate_measured as _validate_measured  # noqa: E402
from .cli_studies import study as _study  # noqa: E402

for _cmd in (_control, _study, _validate_measured, _synthetic_log, _excite, _measure, _identify):
    _register(_cmd)


@main.command("workspace")
@click.option("--params", "params_spec", default="paper", show_default=True, help=PARAMS_HELP)
@click.option("--out", "out", default=None, type=click.Path(file_okay=False),
              help="Output directory: workspace.png, workspace.md, workspace.json, discs.csv (default: the table only).")
@_friendly
def workspace_command(params_spec: str, out: str | None) -> None:
    """The robot's reachable workspace: z range, the largest horizontal disc at each height, the rod's limits, and
    where the standard trajectories are placed (docs/workspace.md)."""
    from . import params as P, workspace as W

    prm = P.resolve(params_spec)
    ws = W.analyse(prm, params_spec)
    click.echo(W.table(ws), nl=False)
    if out is not None:
        W.write(ws, prm, out)
        click.echo(f"wrote {out}/workspace.png, workspace.md, workspace.json, discs.csv")


@main.command()
@click.option("--params", "params_spec", default="paper", show_default=True, help=PARAMS_HELP)
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="Output MJCF (.xml).")
@_friendly
def mjcf(params_spec: str, out: str) -> None:
    """Write the robot's MJCF for MuJoCo (the URDF's tree, closures as equality constraints) for a parameter set."""
    from . import mjcf as M, params as P

    click.echo(f"wrote {M.write(P.resolve(params_spec), out)}")


def _add_into_existing(cmd: click.Command) -> None:
    """Give every command that writes an output folder (--out of a folder) the same --into-existing flag."""
    if isinstance(cmd, click.Group):
        for sub in cmd.commands.values():
            _add_into_existing(sub)
        return
    writes_folder = any(p.name in OUTPUT_OPTIONS and isinstance(p.type, click.Path) and not p.type.file_okay
                        for p in cmd.params)
    if writes_folder and not any(p.name == "into_existing" for p in cmd.params):
        cmd.params.append(click.Option([INTO_EXISTING, "into_existing"], is_flag=True, help=INTO_EXISTING_HELP))


_add_into_existing(main)


if __name__ == "__main__":  # pragma: no cover
    main()
