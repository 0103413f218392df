"""The one wrapper every command runs in: library errors (and unexpected ones) as one line on stderr, outputs
checked before any work and written by the output rule (:mod:`deltarod.core.output`), warnings held back until a
success, and the same ``--into-existing`` flag on every command that writes a folder."""

from __future__ import annotations

import copy
import functools
import os
import shlex
import sys
import warnings

import click

from ..core import output
from ..core.errors import DeltarodError, SizeError, cut


def fail(message: str, code: int = 2) -> None:
    """Print ``message`` as one line on stderr and exit with ``code``."""
    click.echo(f"deltarod: error: {' '.join(str(message).split())}", err=True)
    sys.exit(code)


def show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning met outside a command's run (while the group reads its options: a plug-in model that could not be
    loaded, say) as one line on stderr, as :func:`friendly` shows those of a command (``warnings.showwarning``)."""
    click.echo(f"deltarod: warning: {cut(' '.join(str(message).split()), 300)}", err=True)


#: Most warnings shown after a command that succeeded (a failed command shows its one error line only).
MAX_WARNINGS = 5


OUTPUT_OPTIONS = ("out", "terms_out", "html")  # the options that name what a command writes
INTO_EXISTING = "--into-existing"
INTO_EXISTING_HELP = (
    "Write into an --out folder that holds files deltarod did not write; they are left untouched "
    "(without it such a folder is refused). deltarod's own earlier output there is replaced."
)


def _command_line(ctx: click.Context) -> str:
    if sys.argv and "deltarod" in sys.argv[0]:
        return "deltarod " + shlex.join(sys.argv[1:])
    return ctx.command_path


def _inputs(ctx: click.Context, kwargs: dict) -> list[tuple[str, str]]:
    """The command's input files: ``(option, path)`` for each value of an option but the outputs that names an
    existing file."""
    found = []
    for p in ctx.command.params:
        value = kwargs.get(p.name)
        if p.name in OUTPUT_OPTIONS or value is None:
            continue
        for v in value if isinstance(value, (tuple, list)) else (value,):
            if isinstance(v, (str, os.PathLike)) and str(v) and os.path.isfile(v):
                found.append((p.opts[0] if p.opts else p.name or "", str(v)))
    return found


def _check_outputs(ctx: click.Context, kwargs: dict) -> None:
    """Refuse, before any work, an output that would delete or overwrite a file deltarod did not write, or replace one
    of the command's own inputs."""
    inputs = _inputs(ctx, kwargs)
    for p in ctx.command.params:
        value = kwargs.get(p.name)
        if p.name in OUTPUT_OPTIONS and isinstance(p.type, click.Path) and value is not None:
            if isinstance(value, str) and not value.strip():
                raise DeltarodError(
                    f"{p.opts[0]} is empty: give a {'file' if p.type.file_okay else 'folder'} name"
                    + ("" if p.type.file_okay else " (. for the current folder)")
                )
            if p.type.file_okay and str(value).endswith(("/", os.sep)):
                raise DeltarodError(f"{p.opts[0]} {value} names a folder (it ends with /): give a file name")
            (output.check_file if p.type.file_okay else output.check_dir)(value)
            output.check_inputs(value, not p.type.file_okay, inputs)


def friendly(func):
    """Turn library errors (and unexpected ones) into one line on stderr, unless --debug; check the outputs
    first and write them by the output rule (deltarod.core.output), beside foreign files with --into-existing.
    Python and numpy warnings are held back: after a success each distinct one is shown as one line; after a
    failure, none."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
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
                fail(str(exc) + (f", or pass {INTO_EXISTING} to write beside them (they are left untouched)" if hint else ""))
            except SizeError as exc:
                if debug:
                    raise
                option = "--" + exc.parameter.replace("_", "-")
                need = f"{exc.needed:.0f}" if exc.needed < 1e15 else "N"
                fail(f"{exc}; pass {option} {need} to allow it")
            except DeltarodError as exc:
                if debug:
                    raise
                fail(str(exc))
            except (OSError, MemoryError) as exc:
                if debug:
                    raise
                fail(f"{type(exc).__name__}: {cut(str(exc), 300)}")
            except click.exceptions.ClickException:
                raise
            except Exception as exc:  # noqa: BLE001 - a bug is still one line (the traceback with --debug)
                if debug:
                    raise
                fail(
                    f"internal error ({type(exc).__name__}: {cut(str(exc), 200)}); run with --debug for the traceback "
                    "and please report it",
                    code=1,
                )
        seen: list[str] = []
        for w in caught:
            text = " ".join(str(w.message).split())
            if text not in seen:
                seen.append(text)
        for text in seen[:MAX_WARNINGS]:
            click.echo(f"deltarod: warning: {cut(text, 300)}", err=True)
        return result

    return wrapper


def friendly_copy(cmd: click.Command) -> click.Command:
    """A copy of a command (or group) whose callbacks report errors as one line; the original is left as it is."""
    new = copy.copy(cmd)
    new.params = list(cmd.params)  # options added to the copy (--into-existing) stay off the original
    if isinstance(cmd, click.Group) and isinstance(new, click.Group):
        new.commands = {name: friendly_copy(sub) for name, sub in cmd.commands.items()}
    elif cmd.callback is not None:
        new.callback = friendly(cmd.callback)
    return new


def add_into_existing(cmd: click.Command) -> None:
    """Give every command that writes an output folder (--out of a folder) the same --into-existing flag."""
    if isinstance(cmd, click.Group):
        for sub in cmd.commands.values():
            add_into_existing(sub)
        return
    writes_folder = any(p.name in OUTPUT_OPTIONS and isinstance(p.type, click.Path) and not p.type.file_okay for p in cmd.params)
    if writes_folder and not any(p.name == "into_existing" for p in cmd.params):
        cmd.params.append(click.Option([INTO_EXISTING, "into_existing"], is_flag=True, help=INTO_EXISTING_HELP))
