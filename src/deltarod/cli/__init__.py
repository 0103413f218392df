"""The ``deltarod`` command: argument handling only; the work is in the library.

The group is here; its commands are in one module per group of commands (:mod:`deltarod.cli.motion`,
:mod:`deltarod.cli.robot`, :mod:`deltarod.cli.validate`, :mod:`deltarod.cli.viz`, :mod:`deltarod.cli.control`,
:mod:`deltarod.cli.identify`, :mod:`deltarod.cli.measured`, :mod:`deltarod.cli.studies`), each run in the one
wrapper of :mod:`deltarod.cli.wrapper`; the options they share are in :mod:`deltarod.cli.options`.
"""

from __future__ import annotations

import signal
import sys

import click

from ..core import signals
from . import control, identify, measured, motion, robot, studies, validate, viz
from .wrapper import add_into_existing, fail, friendly_copy


class _Main(click.Group):
    """The ``deltarod`` group: SIGINT, SIGTERM (and SIGHUP) stop a command cleanly, its temporaries removed
    and nothing half-written left, with the shell's exit status 128 + the signal number (130, 143, 129); click's
    usage errors (a missing option, a value of the wrong type, an unknown command) are one line on stderr too,
    like every other error."""

    def invoke(self, ctx: click.Context):
        with signals.raising():
            try:
                return super().invoke(ctx)
            except KeyboardInterrupt as exc:
                signum = exc.signum if isinstance(exc, signals.Interrupted) else int(signal.SIGINT)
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
            fail(exc.format_message() + hint, exc.exit_code)
        except click.exceptions.Abort as exc:  # Ctrl-C outside a command (while click reads the arguments)
            interrupted = isinstance(exc.__cause__, KeyboardInterrupt)
            click.echo("deltarod: interrupted" if interrupted else "deltarod: aborted", err=True)
            sys.exit(130 if interrupted else 1)
        sys.exit(code if isinstance(code, int) and not isinstance(code, bool) else 0)  # an Exit's status, or 0


@click.group(cls=_Main, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--debug", is_flag=True, help="Show full tracebacks on errors.")
@click.version_option(package_name="deltarod")
def main(debug: bool) -> None:
    """deltarod: the paper's Delta-with-rod model against an exact Pinocchio reference."""


for _cmd in (motion.trajectory, robot.params, motion.joints, robot.urdf, motion.torques, validate.validate, viz.viz,
             motion.rod, robot.workspace_command, robot.mjcf):
    main.add_command(_cmd)  # these commands run in the wrapper already (@friendly)
for _cmd in (control.control, studies.study, measured.validate_measured, measured.synthetic_log, identify.excite,
             identify.measure, identify.identify):
    main.add_command(friendly_copy(_cmd))  # a copy in the wrapper: the module's own command is left as it is
add_into_existing(main)


if __name__ == "__main__":  # pragma: no cover
    main()
