"""The CLI group loads its command modules lazily (deltarod.cli.COMMANDS), and the README's commands parse.

* ``deltarod --help`` imports no command module and none of the heavy libraries (checked on ``sys.modules`` of a
  fresh interpreter, not on a time, which depends on the machine's load);
* the one-line help the group shows from its table is each command's own (its docstring's first paragraph);
* every ``deltarod ...`` command line of README.md and of the docs' code blocks parses with the CLI (click's
  ``make_context``, which checks the options, their values' types and the required ones, without running it),
  so that a renamed or removed option breaks this test.
"""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
import warnings
from pathlib import Path

import click
import pytest

from deltarod.cli import COMMANDS, load_command, main
from deltarod.core import files, trajectories

ROOT = Path(__file__).resolve().parents[1]
HEAVY = (
    "pinocchio",
    "matplotlib",
    "scipy",
    "meshcat",
    "deltarod.models",
    "deltarod.analysis",
    "deltarod.reporting",
    "deltarod.cli.motion",
    "deltarod.cli.studies",
)


def test_the_group_help_imports_no_command_module():
    code = (
        "import sys; from deltarod.cli import main\n"
        "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
        "import json; print(json.dumps(sorted(sys.modules)), file=sys.stderr)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        env={"PYTHONPATH": str(ROOT / "src"), "PATH": "/usr/bin:/bin"},
    )
    loaded = set(json.loads(out.stderr.strip().splitlines()[-1]))
    assert not [m for m in loaded if m.startswith(HEAVY)], "deltarod --help imported " + ", ".join(
        sorted(m for m in loaded if m.startswith(HEAVY))[:10]
    )
    for name, lazy in COMMANDS.items():
        assert (f"  {name} " in out.stdout) != lazy.hidden  # every command listed, but the hidden ones


def test_the_delta_torques_command_loads_no_report_or_any_robot_path():
    """`deltarod torques`, `joints` and `rod` on the Delta import neither the reports (matplotlib), nor the filters of
    measured logs (scipy.signal), nor the any-robot path (its loaders and reports): a process's start-up is part of
    their cost (benchmarks/bench_reference.py)."""
    code = "import sys, deltarod.cli.motion, json; print(json.dumps(sorted(sys.modules)))"
    env = {"PYTHONPATH": str(ROOT / "src"), "PATH": "/usr/bin:/bin"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    loaded = set(json.loads(out.stdout.strip().splitlines()[-1]))
    avoid = ("matplotlib", "scipy.signal", "scipy.stats", "deltarod.reporting", "deltarod.cli.any_robot", "deltarod.cli.identify")
    assert not [m for m in loaded if m.startswith(avoid)], sorted(m for m in loaded if m.startswith(avoid))[:10]


#: What a run of `deltarod torques` on the Delta must not import: nothing of it needs them, and their imports are
#: a large part of a short run's time (scipy alone was 0.2 s; xml.sax pulls in urllib.request, http and ssl).
NOT_FOR_TORQUES = (
    "scipy",
    "matplotlib",
    "pandas",
    "pyarrow",
    "mujoco",
    "casadi",
    "meshcat",
    "xml.sax",
    "urllib.request",
    "deltarod.reporting",
    "deltarod.viz",
    "deltarod.cli.any_robot",
    "deltarod.cli.identify",
    "deltarod.analysis.identification",
    "deltarod.analysis.filters",
)


def test_a_torques_run_imports_only_what_it_needs(tmp_path):
    """`deltarod torques --trajectory FILE.csv` run whole in a fresh interpreter (the CSV read, the reference's
    torques, the CSV written) imports none of :data:`NOT_FOR_TORQUES`, and does not read the installed packages'
    entry points for plug-in models (the model asked for is a built-in one)."""
    traj = tmp_path / "line.csv"
    files.write_trajectory(traj, trajectories.standard("line"))
    code = (
        "import sys, json\nfrom deltarod.cli import main\nfrom deltarod.models import registry\n"
        f"try:\n    main(['torques', '--trajectory', {str(traj)!r}, '--out', {str(tmp_path / 'tau.csv')!r}])\n"
        "except SystemExit as exc:\n    assert not exc.code, exc.code\n"
        "print(json.dumps([sorted(sys.modules), registry._LOADED]))"
    )
    env = {"PYTHONPATH": str(ROOT / "src"), "PATH": "/usr/bin:/bin"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    modules, scanned = json.loads(out.stdout.strip().splitlines()[-1])
    assert (tmp_path / "tau.csv").exists() and "pinocchio" in modules  # the run did its work
    assert not [m for m in modules if m.startswith(NOT_FOR_TORQUES)], sorted(m for m in modules if m.startswith(NOT_FOR_TORQUES))
    assert scanned == [], "the plug-in entry points were read for a built-in model"


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_the_table_says_what_each_command_says(name):
    cmd = load_command(name)
    assert cmd.name == name
    assert COMMANDS[name].help == " ".join((cmd.help or "").split("\n\n")[0].split())
    assert main.get_command(click.Context(main), name) is not None


def test_an_unknown_command_is_one_line(capsys):
    with pytest.raises(SystemExit) as info:
        main(["no-such-command"], prog_name="deltarod")
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.count("\n") == 1 and err.startswith("deltarod: error: No such command")


def _command_lines(text: str) -> list[tuple[bool, str]]:
    """``deltarod ...`` command lines, each with whether it is a whole command: in fenced code blocks
    (continuation lines joined, comments dropped: whole) and in `code spans` (the prose may name a command and
    some of its options only). Lines with ``...``, ``|`` or a placeholder in capitals (FILE, LOG) are sketches,
    not commands, and are left out."""
    found = [(False, m.group(1)) for m in re.finditer(r"`(deltarod [^`]+)`", text)]
    for block in re.findall(r"```[a-z]*\n(.*?)```", text, re.S):
        joined = re.sub(r"\\\n\s*", " ", block)
        for line in joined.splitlines():
            line = line.split(" #")[0].strip().lstrip("$ ").strip()
            if line.startswith("deltarod "):
                found.append((True, line))
    return [
        (whole, c)
        for whole, c in found
        if "..." not in c and not re.search(r"\b[A-Z]{2,}\b", c) and "<" not in c and "|" not in c
    ]


def _rest(ctx: click.Context) -> list[str]:
    """The arguments a context left to its subcommand (click < 9 keeps the subcommand's name apart)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return list(getattr(ctx, "protected_args", [])) + list(ctx.args)


def _parse(args: list[str]) -> None:
    """Parse ``deltarod ARGS`` down to the command that would run (groups and the `trajectory fourier` alias
    included), without running it."""
    ctx = main.make_context("deltarod", list(args), resilient_parsing=False)
    cmd, rest = main, _rest(ctx)
    while isinstance(cmd, click.Group) and rest:
        sub = cmd.get_command(ctx, rest[0])
        assert sub is not None, f"no command {rest[0]!r}"
        ctx = sub.make_context(rest[0], rest[1:], parent=ctx, resilient_parsing=False)
        cmd, rest = sub, _rest(ctx)
    if cmd.name == "trajectory" and ctx.params["name"] == "fourier":  # the alias of excite: its options
        excite = main.get_command(ctx, "excite")
        excite.make_context(
            "fourier", rest + (["--out", ctx.params["out"]] if ctx.params["out"] else []), parent=ctx, resilient_parsing=False
        )
    elif rest:
        raise click.UsageError(f"unexpected arguments {rest}")


DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINES = [(p.name, whole, line) for p in DOCS for whole, line in _command_lines(p.read_text(encoding="utf-8"))]


def test_the_readme_has_commands_to_check():
    readme = [line for name, _, line in LINES if name == "README.md"]
    assert len(readme) >= 20 and any("measure" in line for line in readme)
    assert sum(whole for _, whole, _ in LINES) >= 20  # whole command lines in the docs' code blocks


@pytest.mark.parametrize("where,whole,line", LINES, ids=[f"{n}:{line[9:40]}" for n, _, line in LINES])
def test_a_documented_command_parses(where, whole, line):
    """Every command, option and value must be the CLI's; a command line of a code block must be complete
    (its required options given); a `span` in the prose may name a command and a few of its options only."""
    args = shlex.split(line)[1:]
    try:
        _parse(args)
    except click.exceptions.Exit:  # --help, --version
        pass
    except click.MissingParameter as exc:
        if whole:
            pytest.fail(f"{where}: `{line}`: {exc.format_message()}")
    except click.BadOptionUsage as exc:  # the prose names an option without its value: `torques --out`
        if whole or not (exc.option_name == args[-1] and "requires an argument" in exc.message):
            pytest.fail(f"{where}: `{line}`: {exc.format_message()}")
    except click.ClickException as exc:
        pytest.fail(f"{where}: `{line}`: {exc.format_message()}")


def test_a_renamed_option_would_fail_the_check():
    with pytest.raises(click.UsageError, match="--noise is spelt --torque-noise"):
        _parse(["measure", "--trajectory", "gate", "--noise", "0.1", "--out", "m.csv"])
    with pytest.raises(click.NoSuchOption):
        _parse(["torques", "--trajectory", "gate", "--modle", "paper", "--out", "t.csv"])
    with pytest.raises(click.MissingParameter):
        _parse(["joints", "--trajectory", "gate"])
