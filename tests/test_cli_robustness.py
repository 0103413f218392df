"""Every bad input is one line, with bounded resources (docs/robustness.md).

A table of (command, bad input, expected message fragment). Every row: a non-zero exit, exactly one line on
stderr (``deltarod: error: ...``), nothing on stdout, no traceback, and the folder that holds the inputs and the
output path exactly as it was before (every file and its bytes; a user's file there untouched). Rows run in
process (click's CliRunner, fast); a few run as real processes, and the resource cases run as real processes
whose peak memory and wall time are measured.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import safety
from deltarod.cli import main
from deltarod.core import files, params, trajectories

TRAJ_HEADER = ",".join(files.TRAJECTORY_COLUMNS)


# ------------------------------------------------------------------------------------------ helpers
def one_line_failure(code: int, stdout: str, stderr: str, fragment: str) -> str:
    """Assert the one-line failure contract; return the line."""
    assert code != 0, (stdout, stderr)
    assert "Traceback" not in stderr, stderr
    assert stdout == "", stdout
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("deltarod: error: "), lines[0]
    assert fragment in lines[0], (fragment, lines[0])
    return lines[0]


def write_traj(path: Path, t, p, v=None, a=None) -> Path:
    t = np.asarray(t, dtype=float)
    p = np.asarray(p, dtype=float).reshape(-1, 3)
    v = np.zeros_like(p) if v is None else np.asarray(v, dtype=float).reshape(-1, 3)
    a = np.zeros_like(p) if a is None else np.asarray(a, dtype=float).reshape(-1, 3)
    path.write_text(files.format_csv(files.TRAJECTORY_COLUMNS, np.column_stack([t, p, v, a])))
    return path


def gate_csv(d: Path, name: str = "gate.csv", rows: int | None = None) -> Path:
    """The gate trajectory as a CSV file (its first ``rows`` samples): a trajectory without analytic segments."""
    g = trajectories.standard("gate")
    lines = files.format_csv(files.TRAJECTORY_COLUMNS, np.column_stack([g.t, g.p, g.v, g.a])).splitlines()
    if rows is not None:
        lines = lines[: 1 + rows]
    (d / name).write_text("\n".join(lines) + "\n")
    return d / name


def yaml_file(d: Path, name: str, text: str) -> Path:
    (d / name).write_text(textwrap.dedent(text))
    return d / name


def synthetic_log(d: Path) -> Path:
    from deltarod.analysis import logs

    path = d / "log.csv"
    logs.write_log(path, logs.synthetic(params.preset("paper"), trajectories.standard("line"), 1000.0))
    return path


def edited_log(d: Path, edit: Callable[[list[list[str]]], None], name: str) -> Path:
    src = synthetic_log(d).read_text().splitlines()
    rows = [ln.split(",") for ln in src[1:]]
    edit(rows)
    (d / name).write_text("\n".join([src[0]] + [",".join(r) for r in rows]) + "\n")
    return d / name


def alias_bomb(d: Path, name: str = "bomb.yaml", key: str = "m_p", prefix: str = "base: paper\n") -> Path:
    """A "billion laughs" value: 9 levels of 9 aliases each, 9^9 = 387 million strings once expanded."""
    lines = [prefix.rstrip("\n"), f"{key}:", "  - &a ['lol','lol','lol','lol','lol','lol','lol','lol','lol']"]
    prev = "a"
    for name_ in "bcdefghi":
        lines.append(f"  - &{name_} [" + ",".join([f"*{prev}"] * 9) + "]")
        prev = name_
    (d / name).write_text("\n".join(l for l in lines if l) + "\n")
    return d / name


# ------------------------------------------------------------------------------------------ the table
@dataclass(frozen=True)
class Row:
    """``args(inputs, out)``: the command line; ``fragment``: a piece of the one-line message."""

    id: str
    args: Callable[[Path, Path], list]
    fragment: str


def _params(text: str, name: str = "p.yaml"):
    return lambda d: yaml_file(d, name, "base: paper\n" + text)


P = _params  # shorter in the table
#: The MuJoCo engine refuses the same inputs when it is installed (deltarod[mujoco], installed in CI).
MUJOCO = ("torques --model mujoco",) if importlib.util.find_spec("mujoco") else ()

ROWS = [
    # ---- section 4: these gave tracebacks
    Row(
        "binary trajectory",
        lambda d, o: ["torques", "--trajectory", _bytes(d, "bin.csv", b"\xff\xfe\x00\x01\x80binary"), "--out", o / "t.csv"],
        "bin.csv line 1: not UTF-8 text",
    ),
    Row(
        "Latin-1 trajectory",
        lambda d, o: [
            "torques",
            "--trajectory",
            _bytes(d, "latin.csv", (TRAJ_HEADER + "\n0,0,0,-0.8,0,0,0,0,0,0 é\n").encode("latin-1")),
            "--out",
            o / "t.csv",
        ],
        "latin.csv line 2: not UTF-8 text",
    ),
    Row(
        "measure --seed -1",
        lambda d, o: ["measure", "--trajectory", "gate", "--torque-noise", "0.1", "--seed", "-1", "--out", o / "m.csv"],
        "Invalid value for '--seed': -1 is not in the range x>=0",
    ),
    Row(
        "synthetic-log --seed -1",
        lambda d, o: ["synthetic-log", "--trajectory", "gate", "--seed", "-1", "--out", o / "s.csv"],
        "Invalid value for '--seed'",
    ),
    Row("excite --seed -1", lambda d, o: ["excite", "--seed", "-1", "--out", o / "e.csv"], "Invalid value for '--seed'"),
    Row(
        "trajectory fourier --seed -1",
        lambda d, o: ["trajectory", "fourier", "--seed", "-1", "--out", o / "e.csv"],
        "Invalid value for '--seed'",
    ),
    Row("control --seed -1", lambda d, o: ["control", "--seed", "-1", "--quiet", "--out", o / "c"], "Invalid value for '--seed'"),
    Row(
        "study workspace --x=0:1:inf",
        lambda d, o: ["study", "workspace", "--x=0:1:inf", "--quiet", "--out", o / "st"],
        "x: expected START:STOP:COUNT",
    ),
    Row(
        "control --servo-rate nan",
        lambda d, o: ["control", "--servo-rate", "nan", "--quiet", "--out", o / "c"],
        "'--servo-rate': 'nan' is not a finite number",
    ),
    Row(
        "control --servo-rate inf",
        lambda d, o: ["control", "--servo-rate", "inf", "--quiet", "--out", o / "c"],
        "'--servo-rate': 'inf' is not a finite number",
    ),
    Row(
        "control --plant-step nan",
        lambda d, o: ["control", "--plant-step", "nan", "--quiet", "--out", o / "c"],
        "'--plant-step': 'nan' is not a finite number",
    ),
    Row(
        "viz --speed 1e-300",
        lambda d, o: ["viz", "--trajectory", "gate", "--speed", "1e-300", "--html", o / "v.html"],
        "more than the limit of 30000 frames; pass --max-samples N to allow it",
    ),
    Row(
        "alpha_deg [0, 0, 0]",
        lambda d, o: ["torques", "--trajectory", "gate", "--params", P("alpha_deg: [0, 0, 0]\n")(d), "--out", o / "t.csv"],
        "p.yaml: alpha_deg [0, 0, 0]: legs 1 and 2 coincide",
    ),
    Row(
        "alpha_deg two legs 0.5 deg apart",
        lambda d, o: ["torques", "--trajectory", "gate", "--params", P("alpha_deg: [0, 0.5, 240]\n")(d), "--out", o / "t.csv"],
        "coincide",
    ),
    Row(
        "alpha_deg beyond 360",
        lambda d, o: ["torques", "--trajectory", "gate", "--params", P("alpha_deg: [0, 120, 1e9]\n")(d), "--out", o / "t.csv"],
        "within [-360, 360] deg",
    ),
    Row(
        "300-digit number",
        lambda d, o: ["torques", "--trajectory", "gate", "--params", P("m_p: " + "9" * 300 + "\n")(d), "--out", o / "t.csv"],
        "p.yaml: m_p must be at most 1e+06 kg",
    ),
    Row(
        "400-digit number",
        lambda d, o: ["torques", "--trajectory", "gate", "--params", P("m_p: " + "9" * 400 + "\n")(d), "--out", o / "t.csv"],
        "m_p must be finite, got an integer of 400 digits",
    ),
    Row(
        "deeply nested list",
        lambda d, o: [
            "torques",
            "--trajectory",
            "gate",
            "--params",
            P("m_p: " + "[" * 5000 + "]" * 5000 + "\n")(d),
            "--out",
            o / "t.csv",
        ],
        "p.yaml: nested too deeply",
    ),
    Row(
        "validate on 1 sample",
        lambda d, o: ["validate", "--trajectory", gate_csv(d, "one.csv", 1), "--quiet", "--out", o / "v"],
        "'one' has 1 sample: the power-balance check",
    ),
    Row(
        "validate on 2 samples",
        lambda d, o: ["validate", "--trajectory", gate_csv(d, "two.csv", 2), "--quiet", "--out", o / "v"],
        "needs at least 3 samples",
    ),
    Row(
        "validate --params m_p 1e308",
        lambda d, o: ["validate", "--params", P("m_p: 1.0e+308\n")(d), "--quiet", "--out", o / "v"],
        "m_p must be at most 1e+06 kg",
    ),
    Row(
        "study sweep m_p=1e308",
        lambda d, o: ["study", "sweep", "--param", "m_p=1e308", "--quiet", "--out", o / "st"],
        "sweep m_p=1e+308: invalid parameters: m_p must be at most",
    ),
    Row(
        "validate-measured dt 1e300",
        lambda d, o: ["validate-measured", "--measured", edited_log(d, _times_scaled(1e303), "dt.csv"), "--out", o / "vm"],
        "dt.csv line 3, column t: time 1e+300 s is beyond",
    ),
    Row(
        "validate-measured tau 1e308",
        lambda d, o: ["validate-measured", "--measured", edited_log(d, _set_column(4, "1e308"), "tau.csv"), "--out", o / "vm"],
        "tau.csv line 2, column tau1: torque 1e+308 N·m",
    ),
    Row(
        "validate --measured tau 1e308",
        lambda d, o: ["validate", "--measured", edited_log(d, _set_column(5, "-1e308"), "tau.csv"), "--out", o / "vm"],
        "column tau2",
    ),
    # ---- section 4, resources (also measured as real processes below)
    Row(
        "YAML alias bomb",
        lambda d, o: ["torques", "--trajectory", "gate", "--params", alias_bomb(d), "--out", o / "t.csv"],
        "bomb.yaml: YAML aliases expand to more than 10000 values",
    ),
    Row(
        "campaign alias bomb",
        lambda d, o: ["validate", "--campaign", alias_bomb(d, "camp.yaml", "runs", ""), "--quiet", "--out", o / "v"],
        "camp.yaml: YAML aliases",
    ),
    Row(
        "study workspace 100000 x 9",
        lambda d, o: ["study", "workspace", "--x=-0.2:0.2:100000", "--y=-0.2:0.2:9", "--quiet", "--out", o / "st"],
        "would need 3.6e+06 cases",
    ),
    Row(
        "viz --fps 1e9 --html",
        lambda d, o: ["viz", "--trajectory", "gate", "--fps", "1e9", "--html", o / "v.html"],
        "would need 6e+08 frames",
    ),
    Row(
        "synthetic-log --rate 1e9",
        lambda d, o: ["synthetic-log", "--trajectory", "gate", "--rate", "1e9", "--out", o / "s.csv"],
        "would need 6e+08 log samples",
    ),
    # ---- section 4, smaller ones
    Row(
        "I_u not a number names the file",
        lambda d, o: ["torques", "--trajectory", "gate", "--params", P("I_u: []\n", "iu.yaml")(d), "--out", o / "t.csv"],
        "iu.yaml: I_u must be a number (kg·m²), got []",
    ),
    Row(
        "warning before the error",
        lambda d, o: ["torques", "--trajectory", write_traj(d / "far.csv", [0.0], [1e200, 0, -0.8]), "--out", o / "t.csv"],
        "rod cannot reach",
    ),
    Row(
        "control --noise -1",
        lambda d, o: ["control", "--noise", "-1", "--quiet", "--out", o / "c"],
        "--noise expects one or two non-negative standard deviations",
    ),
    Row(
        "control --noise three values", lambda d, o: ["control", "--noise", "0.1,0.1,0.1", "--quiet", "--out", o / "c"], "--noise"
    ),
    Row(
        "--hold discrete with the paper feedforward",
        lambda d, o: ["control", "--hold", "discrete", "--quiet", "--out", o / "c"],
        "--hold discrete needs --feedforward reference",
    ),
    Row(
        "--hold discrete with --compare",
        lambda d, o: ["control", "--hold", "discrete", "--feedforward", "reference", "--compare", "--quiet", "--out", o / "c"],
        "--hold discrete needs",
    ),
    Row(
        "synthetic-log --time-offset 1e300",
        lambda d, o: ["synthetic-log", "--trajectory", "gate", "--time-offset", "1e300", "--out", o / "s.csv"],
        "time offset 1e+300 s",
    ),
    Row(
        "synthetic-log --time-offset 1e9 at 1 MHz",
        lambda d, o: [
            "synthetic-log",
            "--trajectory",
            "line",
            "--time-offset",
            "1e9",
            "--rate",
            "1e6",
            "--max-samples",
            "1e6",
            "--out",
            o / "s.csv",
        ],
        "too coarse for samples",
    ),
    # ---- section 3: absurd inputs, one line; the reference and the paper refuse the same
    *[
        Row(
            f"{cmd} speed 1e200",
            lambda d, o, cmd=cmd: [
                *cmd.split(),
                "--trajectory",
                write_traj(d / "fast.csv", [0, 1e-3], [[0, 0, -0.8]] * 2, [[1e200, 0, 0]] * 2),
                "--out",
                o / "x.csv",
            ],
            "platform speed 1e+200 m/s at sample 0 (t = 0 s) is more than 100 m/s",
        )
        for cmd in ("torques", "torques --model paper", "joints", "rod") + MUJOCO
    ],
    *[
        Row(
            f"{cmd} above the base",
            lambda d, o, cmd=cmd: [*cmd.split(), "--trajectory", "static:0,0,0.6", "--out", o / "x.csv"],
            "the platform is at or above the base at sample 0 (t = 0 s): z = 0.6 m",
        )
        for cmd in ("torques", "torques --model paper", "torques --model paper --fix all", "joints", "rod") + MUJOCO
    ],
    Row(
        "acceleration 1e6",
        lambda d, o: [
            "torques",
            "--trajectory",
            write_traj(d / "acc.csv", [0], [0, 0, -0.8], None, [0, 1e6, 0]),
            "--out",
            o / "t.csv",
        ],
        "platform acceleration 1e+06 m/s² at sample 0",
    ),
    Row(
        "time 1e300 in a trajectory",
        lambda d, o: ["torques", "--trajectory", write_traj(d / "late.csv", [1e300], [0, 0, -0.8]), "--out", o / "t.csv"],
        "time 1e+300 s is beyond",
    ),
    Row(
        "time steps of 1e-12 s",
        lambda d, o: [
            "torques",
            "--trajectory",
            write_traj(d / "dense.csv", [0, 1e-12], [[0, 0, -0.8]] * 2),
            "--out",
            o / "t.csv",
        ],
        "the shortest step deltarod computes with is 1e-09 s",
    ),
    Row(
        "torques m_p 1e308",
        lambda d, o: ["torques", "--trajectory", "gate", "--params", P("m_p: 1.0e+308\n")(d), "--out", o / "t.csv"],
        "m_p must be at most 1e+06 kg",
    ),
    Row(
        "rod --params g 1e5",
        lambda d, o: ["rod", "--trajectory", "gate", "--params", P("g: 1e5\n")(d), "--out", o / "r.csv"],
        "g must be at most 1000 m/s²",
    ),
    Row(
        "joints a 1e-9 m",
        lambda d, o: ["joints", "--trajectory", "gate", "--params", P("a: 1e-9\n")(d), "--out", o / "j.csv"],
        "a must be from 1e-06 m to 100 m",
    ),
    Row(
        "f_c 1e7",
        lambda d, o: ["torques", "--trajectory", "gate", "--params", P("f_c: 1e7\n")(d), "--out", o / "t.csv"],
        "f_c must be at most 1e+06 N·m",
    ),
    # ---- found by fuzzing every option of every command (nan, inf, negative, zero, huge, empty, wrong type)
    Row(
        "excite --period 1e300",
        lambda d, o: ["excite", "--period", "1e300", "--out", o / "e.csv"],
        "would need 1e+303 trajectory samples",
    ),
    Row(
        "excite --harmonics 1e6",
        lambda d, o: ["excite", "--harmonics", "1000000", "--out", o / "e.csv"],
        "the optimisation grid of 1000000 harmonics would need 6e+07",
    ),
    Row(
        "excite --bound nan",
        lambda d, o: ["excite", "--bound", "nan", "--out", o / "e.csv"],
        "'--bound': 'nan' is not a finite number",
    ),
    Row("excite --margin 1", lambda d, o: ["excite", "--margin", "1", "--out", o / "e.csv"], "Invalid value for '--margin'"),
    Row(
        "excite --restarts 0", lambda d, o: ["excite", "--restarts", "0", "--out", o / "e.csv"], "Invalid value for '--restarts'"
    ),
    Row(
        "control --servo-rate 1e9",
        lambda d, o: ["control", "--servo-rate", "1e9", "--quiet", "--out", o / "c"],
        "would need 6e+08 servo samples",
    ),
    Row(
        "control --saturation nan",
        lambda d, o: ["control", "--saturation", "nan", "--quiet", "--out", o / "c"],
        "not a finite number",
    ),
    Row("control --kp nan", lambda d, o: ["control", "--kp", "nan", "--quiet", "--out", o / "c"], "--kp expects one or three"),
    Row(
        "study sweep 1e9 values",
        lambda d, o: ["study", "sweep", "--param", "m_p=0:1:1e9", "--quiet", "--out", o / "st"],
        "would need 1e+09 cases",
    ),
    Row(
        "study speed 100x faster",
        lambda d, o: ["study", "speed", "--factors", "0.01", "--quiet", "--out", o / "st"],
        "time-scale factor 0.01: trajectory 'gate x0.01': platform speed",
    ),
    Row(
        "study workspace --width nan",
        lambda d, o: ["study", "workspace", "--width", "nan", "--quiet", "--out", o / "st"],
        "'--width': 'nan' is not a finite number",
    ),
    Row(
        "study --workers 0",
        lambda d, o: ["study", "sweep", "--param", "m_p=0.2", "--workers", "0", "--quiet", "--out", o / "st"],
        "Invalid value for '--workers'",
    ),
    Row(
        "viz --fps nan",
        lambda d, o: ["viz", "--trajectory", "gate", "--fps", "nan", "--html", o / "v.html"],
        "frame rate must be positive (frames per second), got nan",
    ),
    Row(
        "viz --max-samples 0",
        lambda d, o: ["viz", "--trajectory", "gate", "--max-samples", "0", "--html", o / "v.html"],
        "'--max-samples': 0 is less than 1",
    ),
    Row(
        "synthetic-log --max-samples x",
        lambda d, o: ["synthetic-log", "--trajectory", "gate", "--max-samples", "x", "--out", o / "s.csv"],
        "'--max-samples': 'x' is not a whole number",
    ),
    Row(
        "synthetic-log --torque-noise 1e300",
        lambda d, o: ["synthetic-log", "--trajectory", "gate", "--torque-noise", "1e300", "--out", o / "s.csv"],
        "noise that large leaves no signal",
    ),
    Row(
        "synthetic-log --angle-noise 10",
        lambda d, o: ["synthetic-log", "--trajectory", "gate", "--angle-noise", "10", "--out", o / "s.csv"],
        "--angle-noise 10 rad is more than",
    ),
    Row(
        "measure --torque-noise 1e300",
        lambda d, o: ["measure", "--trajectory", "gate", "--torque-noise", "1e300", "--out", o / "m.csv"],
        "noise that large leaves no signal",
    ),
    Row(
        "measure --counts 0",
        lambda d, o: ["measure", "--trajectory", "gate", "--counts", "0", "--out", o / "m.csv"],
        "Invalid value for '--counts'",
    ),
    Row(
        "measure --noise (the old spelling)",
        lambda d, o: ["measure", "--trajectory", "gate", "--noise", "0.1", "--out", o / "m.csv"],
        "--noise is spelt --torque-noise on every command: pass --torque-noise 0.1",
    ),
    Row(
        "synthetic-log --quantization (measure's old spelling)",
        lambda d, o: ["synthetic-log", "--trajectory", "gate", "--quantization", "64", "--out", o / "s.csv"],
        "--quantization is spelt --counts on every command: pass --counts 64",
    ),
    Row(
        "validate --kt without --measured",
        lambda d, o: ["validate", "--kt", "0.1", "--quiet", "--out", o / "v"],
        "--kt applies to --measured only",
    ),
    Row(
        "validate --window without --measured",
        lambda d, o: ["validate", "--window", "0.05", "--order", "3", "--quiet", "--out", o / "v"],
        "--window, --order apply to --measured only",
    ),
    Row(
        "validate --measured --order 1",
        lambda d, o: ["validate", "--measured", synthetic_log(d), "--order", "1", "--out", o / "v"],
        "Invalid value for '--order'",
    ),
    Row(
        "parameter file is a directory",
        lambda d, o: ["torques", "--trajectory", "gate", "--params", _dir(d, "p.yaml"), "--out", o / "t.csv"],
        "cannot read parameter file",
    ),
    Row(
        "binary parameter file",
        lambda d, o: ["torques", "--trajectory", "gate", "--params", _bytes(d, "p.yaml", b"m_p: \xff\n"), "--out", o / "t.csv"],
        "p.yaml line 1: not UTF-8 text",
    ),
    Row(
        "non-string parameter keys",
        lambda d, o: ["torques", "--trajectory", "gate", "--params", P("1: 2\nnull: 3\n")(d), "--out", o / "t.csv"],
        "unknown key(s) 1, None; expected keys",
    ),
    Row(
        "a parameter value of 10 kB is cut",
        lambda d, o: ["torques", "--trajectory", "gate", "--params", P("m_p: '" + "x" * 10000 + "'\n")(d), "--out", o / "t.csv"],
        "m_p must be a number (kg), got 'xxxx",
    ),
    Row(
        "parameter file of 2 MB",
        lambda d, o: [
            "torques",
            "--trajectory",
            "gate",
            "--params",
            _bytes(d, "big.yaml", b"#" * 2_000_000),
            "--out",
            o / "t.csv",
        ],
        "big.yaml: 2000000 bytes, more than",
    ),
    Row(
        "I_u: null",
        lambda d, o: ["torques", "--trajectory", "gate", "--params", P("I_u: null\n")(d), "--out", o / "t.csv"],
        "p.yaml: I_u must be a number (kg·m²), got None",
    ),
    Row(
        "1_000 in a CSV",
        lambda d, o: [
            "torques",
            "--trajectory",
            _text(d, "u.csv", TRAJ_HEADER + "\n0,0,0,-0_8,0,0,0,0,0,0\n"),
            "--out",
            o / "t.csv",
        ],
        "u.csv line 2, column z: '-0_8' is not a number",
    ),
    Row(
        "a CSV cell of 1 MB is cut",
        lambda d, o: [
            "torques",
            "--trajectory",
            _text(d, "w.csv", TRAJ_HEADER + "\n0,0,0,-0.8,0,0,0,0,0," + "x" * 10**6 + "\n"),
            "--out",
            o / "t.csv",
        ],
        "w.csv line 2, column az: 'xxxx",
    ),
    Row(
        "--kt for a log with torques",
        lambda d, o: ["validate-measured", "--measured", synthetic_log(d), "--kt", "0.1", "--out", o / "vm"],
        "torque constants were given, but the log has no current columns",
    ),
    Row(
        "measure --cutoff without --counts",
        lambda d, o: ["measure", "--trajectory", "gate", "--cutoff", "1e300", "--out", o / "m.csv"],
        "--cutoff applies with --counts only",
    ),
    Row("excite --bound 1e3", lambda d, o: ["excite", "--bound", "1e3", "--out", o / "e.csv"], "at most 100 m, got 1000"),
    Row(
        "synthetic-log of one sample",
        lambda d, o: ["synthetic-log", "--trajectory", "gate", "--rate", "1e-3", "--out", o / "s.csv"],
        "has 1 sample: a log needs at least two",
    ),
    Row(
        "campaign run with a mapping as trajectory",
        lambda d, o: [
            "validate",
            "--campaign",
            yaml_file(d, "c.yaml", "runs:\n  - trajectory: {a: 1}\n"),
            "--quiet",
            "--out",
            o / "v",
        ],
        "c.yaml: run 0: each trajectory must be a name",
    ),
    Row(
        "campaign of 22500 runs",
        lambda d, o: [
            "validate",
            "--campaign",
            _text(
                d,
                "c.yaml",
                "runs:\n  - trajectory: [" + ", ".join(["gate"] * 150) + "]\n    params: [" + ", ".join(["paper"] * 150) + "]\n",
            ),
            "--quiet",
            "--out",
            o / "v",
        ],
        "more than 10000 runs",
    ),
    Row(
        "unknown trajectory name of 1 MB is cut",
        lambda d, o: ["torques", "--trajectory", "z" * 10**6, "--out", o / "t.csv"],
        "trajectory 'zzzz",
    ),
    Row(
        "study case COUNT 1.5",
        lambda d, o: ["study", "workspace", "--y=0:1:1.5", "--quiet", "--out", o / "st"],
        "with a whole COUNT",
    ),
    # ---- click's usage errors are one line too
    Row("missing --out", lambda d, o: ["torques", "--trajectory", "gate"], "Missing option '--out'"),
    Row("unknown command", lambda d, o: ["torqes", "--out", o / "t.csv"], "No such command 'torqes'"),
    Row(
        "unknown option",
        lambda d, o: ["joints", "--trajectory", "gate", "--speed", "2", "--out", o / "j.csv"],
        "No such option '--speed'",
    ),
    Row("wrong type", lambda d, o: ["control", "--cycles", "two", "--out", o / "c"], "'--cycles': 'two' is not a valid integer"),
    Row(
        "bad choice",
        lambda d, o: ["torques", "--trajectory", "gate", "--model", "exakt", "--out", o / "t.csv"],
        "'--model': 'exakt' is not one of",
    ),
    Row(
        "a model's former name",
        lambda d, o: ["torques", "--trajectory", "gate", "--model", "exact", "--out", o / "t.csv"],
        "'exact' is the former name of the model 'reference': use 'reference'",
    ),
    Row(
        "a feedforward's former name",
        lambda d, o: ["control", "--feedforward", "exact", "--quiet", "--out", o / "c"],
        "'exact' is the former name of the model 'reference'",
    ),
    Row(
        "identify's former model name",
        lambda d, o: ["identify", "--measured", o / "m.csv", "--model", "exact", "--out", o / "i"],
        "'exact' is the former name of the model 'reference'",
    ),
    # ---- section 2: outputs that would delete or overwrite a user's file (the folder "out" holds mine.txt)
    Row("validate into a folder of the user's", lambda d, o: ["validate", "--quiet", "--out", o], "mine.txt"),
    Row("control into a folder of the user's", lambda d, o: ["control", "--quiet", "--out", o], "mine.txt"),
    Row("urdf into a folder of the user's", lambda d, o: ["urdf", "--out", o], "mine.txt"),
    Row("study into a folder of the user's", lambda d, o: ["study", "speed", "--quiet", "--out", o], "mine.txt"),
    Row("torques over a user's file", lambda d, o: ["torques", "--trajectory", "gate", "--out", o / "mine.txt"], "mine.txt"),
    Row(
        "--terms over a user's file",
        lambda d, o: ["torques", "--trajectory", "gate", "--out", o / "t.csv", "--terms", o / "mine.txt"],
        "mine.txt",
    ),
    Row(
        "a failed re-run leaves the earlier urdf output whole",
        lambda d, o: [*_earlier(o / "u", ["urdf", "--out", o / "u"]), "urdf", "--params", P("m_p: -1\n")(d), "--out", o / "u"],
        "m_p must not be negative",
    ),
    Row(
        "a failed re-run leaves the earlier torques whole",
        lambda d, o: [
            *_earlier(o / "t.csv", ["torques", "--trajectory", "line", "--out", o / "t.csv"]),
            "torques",
            "--trajectory",
            "static:0,0,-2",
            "--out",
            o / "t.csv",
        ],
        "at sample 0",
    ),
]


def _bytes(d: Path, name: str, data: bytes) -> Path:
    (d / name).write_bytes(data)
    return d / name


def _earlier(path: Path, args: list) -> list:
    """Write ``path`` with deltarod first (an earlier good output that the failing row must leave whole)."""
    r = CliRunner().invoke(main, [str(a) for a in args])
    assert r.exit_code == 0 and path.exists(), r.output
    return []


def _text(d: Path, name: str, text: str) -> Path:
    (d / name).write_text(text)
    return d / name


def _dir(d: Path, name: str) -> Path:
    (d / name).mkdir()
    return d / name


def _times_scaled(k: float):
    def edit(rows):
        for r in rows:
            r[0] = repr(float(r[0]) * k)

    return edit


def _set_column(j: int, value: str):
    def edit(rows):
        for r in rows:
            r[j] = value

    return edit


def _setup(tmp_path: Path, row: Row) -> tuple[list[str], Path]:
    """Inputs in tmp/in, the output path under tmp/out beside a user's file; returns the arguments."""
    d, o = tmp_path / "in", tmp_path / "out"
    d.mkdir()
    o.mkdir()
    (o / "mine.txt").write_text("a user's file: never touched\n")
    return [str(a) for a in row.args(d, o)], tmp_path


@pytest.mark.parametrize("row", ROWS, ids=[r.id for r in ROWS])
def test_bad_input_is_one_line_and_leaves_everything_as_it_was(tmp_path, row):
    args, root = _setup(tmp_path, row)
    before = safety.snapshot(root)
    r = CliRunner().invoke(main, args)
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        raise AssertionError(f"{row.id}: {type(r.exception).__name__}: {r.exception}")
    one_line_failure(r.exit_code, r.stdout, r.stderr, row.fragment)
    safety.assert_unchanged(before, root)
    assert safety.temporaries(root) == []


def test_the_table_covers_every_command(tmp_path):
    """Every command whose options or inputs can be bad has rows (params, urdf and mjcf read the same parameter
    files as torques; identify reads the same files as validate-measured and measure)."""
    used = set()
    for k, row in enumerate(ROWS):
        d = tmp_path / str(k)
        d.mkdir()
        args = [str(a) for a in row.args(d, d)]
        used.add(" ".join(args[:2]) if args[0] == "study" else args[0])
    expected = {
        "trajectory",
        "joints",
        "torques",
        "validate",
        "viz",
        "rod",
        "control",
        "validate-measured",
        "synthetic-log",
        "excite",
        "measure",
        "study workspace",
        "study speed",
        "study sweep",
    }
    assert expected <= used, expected - used
    assert len(ROWS) >= 95, len(ROWS)


# ------------------------------------------------------------------------------------------ real processes
def _run(args: list[str], cwd: Path, timeout: float = 60) -> tuple[subprocess.CompletedProcess, float, float]:
    """Run ``python -m deltarod ARGS`` in a fresh child of a fresh wrapper process, so that the wrapper's
    RUSAGE_CHILDREN maximum is this command's own peak RSS; returns (result, wall s, peak MB)."""
    wrapper = textwrap.dedent("""
        import json, resource, subprocess, sys, time
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, "-m", "deltarod"] + sys.argv[1:], capture_output=True, text=True)
        wall = time.perf_counter() - t0
        peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024  # kB on Linux
        print(json.dumps({"code": p.returncode, "stdout": p.stdout, "stderr": p.stderr, "wall": wall, "peak_mb": peak}))
    """)
    env = {"MPLBACKEND": "Agg", "PATH": "/usr/bin:/bin", "PYTHONPATH": ":".join(p for p in sys.path if p)}
    proc = subprocess.run(
        [sys.executable, "-c", wrapper, *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=timeout
    )
    assert proc.returncode == 0, proc.stderr
    d = json.loads(proc.stdout)
    return subprocess.CompletedProcess(args, d["code"], d["stdout"], d["stderr"]), d["wall"], d["peak_mb"]


RESOURCE_ROWS = [
    r
    for r in ROWS
    if r.id
    in (
        "YAML alias bomb",
        "campaign alias bomb",
        "study workspace 100000 x 9",
        "viz --fps 1e9 --html",
        "synthetic-log --rate 1e9",
        "viz --speed 1e-300",
        "control --servo-rate 1e9",
        "excite --period 1e300",
        "study sweep 1e9 values",
    )
]
#: The refusal bound of issue 14: each resource case exits within 5 s under 500 MB (not a benchmark).
WALL_S, PEAK_MB = 5.0, 500.0


@pytest.mark.parametrize("row", RESOURCE_ROWS, ids=[r.id for r in RESOURCE_ROWS])
def test_resource_refusals_are_quick_and_small_in_a_real_process(tmp_path, row):
    args, root = _setup(tmp_path, row)
    before = safety.snapshot(root)
    r, wall, peak = _run(args, root)
    one_line_failure(r.returncode, r.stdout, r.stderr, row.fragment)
    safety.assert_unchanged(before, root)
    assert safety.temporaries(root) == []
    assert wall < WALL_S, f"{row.id}: {wall:.2f} s"
    assert peak < PEAK_MB, f"{row.id}: {peak:.0f} MB"


def test_the_rss_measure_sees_a_big_allocation(tmp_path):
    """The measure above can fail: a child that allocates 600 MB is seen as more than 500 MB."""
    wrapper = textwrap.dedent("""
        import resource, subprocess, sys
        subprocess.run([sys.executable, "-c", "import numpy as np; a = np.ones(75_000_000); print(a.sum())"], check=True,
                       capture_output=True)
        print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024)
    """)
    peak = float(subprocess.run([sys.executable, "-c", wrapper], capture_output=True, text=True, check=True).stdout)
    assert peak > PEAK_MB


@pytest.mark.parametrize(
    "row",
    [
        r
        for r in ROWS
        if r.id
        in ("binary trajectory", "missing --out", "torques above the base", "alpha_deg [0, 0, 0]", "control --servo-rate nan")
    ],
    ids=lambda r: r.id,
)
def test_a_real_process_gives_the_same_one_line(tmp_path, row):
    args, root = _setup(tmp_path, row)
    before = safety.snapshot(root)
    r, _, _ = _run(args, root)
    line = one_line_failure(r.returncode, r.stdout, r.stderr, row.fragment)
    assert r.returncode == 2, line  # input errors exit 2 (1 is kept for internal errors)
    safety.assert_unchanged(before, root)
    assert safety.temporaries(root) == []


# ------------------------------------------------------------------------------------------ accepted now
def test_a_csv_with_a_byte_order_mark_reads_as_without(tmp_path):
    plain = gate_csv(tmp_path, "plain.csv")
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes())
    a, b = files.read_trajectory(plain), files.read_trajectory(bom)
    assert np.array_equal(a.p, b.p) and np.array_equal(a.t, b.t)
    r = CliRunner().invoke(main, ["torques", "--trajectory", str(bom), "--out", str(tmp_path / "t.csv")])
    assert r.exit_code == 0, r.output
    assert files.read_torques(tmp_path / "t.csv")[1].shape == (601, 3)


@pytest.mark.parametrize("text, value", [("1e-3", 1e-3), ("2E+2", 200.0), ("-1.5e-1", None), (".5e1", 5.0), ("1_0e-1", 1.0)])
def test_yaml_floats_without_a_dot_are_numbers(tmp_path, text, value):
    f = yaml_file(tmp_path, "p.yaml", f"base: paper\nm_p: {text}\n")
    if value is None:  # a negative mass is refused as such, not as "not a number"
        with pytest.raises(Exception, match="m_p must not be negative"):
            params.load(f)
    else:
        assert params.load(f).m_p == value


def test_quoted_numbers_stay_strings(tmp_path):
    f = yaml_file(tmp_path, "p.yaml", "base: paper\nm_p: '1e-3'\n")
    with pytest.raises(Exception, match=r"m_p must be a number \(kg\), got '1e-3'"):
        params.load(f)


def test_warnings_are_shown_after_a_success_one_line_each(tmp_path, monkeypatch):
    """A warning raised during a successful command is one line after the output; none after a failure."""
    import warnings

    from deltarod.robots.delta_rod import kinematics

    real = kinematics.trajectory_joints

    def noisy(prm, tr):
        warnings.warn("something to know", RuntimeWarning, stacklevel=1)
        # the same text from a second line: the filters record both, the CLI shows it once
        warnings.warn("something to know", RuntimeWarning, stacklevel=1)
        return real(prm, tr)

    monkeypatch.setattr(kinematics, "trajectory_joints", noisy)
    r = CliRunner().invoke(main, ["joints", "--trajectory", "gate", "--out", str(tmp_path / "j.csv")])
    assert r.exit_code == 0
    assert r.stderr.splitlines() == ["deltarod: warning: something to know"]
    r = CliRunner().invoke(main, ["joints", "--trajectory", "static:0,0,-2", "--out", str(tmp_path / "k.csv")])
    one_line_failure(r.exit_code, r.stdout, r.stderr, "rod cannot reach")


def test_an_unexpected_exception_is_one_line_and_debug_shows_it(tmp_path, monkeypatch):
    from deltarod.robots.delta_rod import kinematics

    def broken(prm, tr):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(kinematics, "trajectory_joints", broken)
    r = CliRunner().invoke(main, ["joints", "--trajectory", "gate", "--out", str(tmp_path / "j.csv")])
    assert r.exit_code == 1
    one_line_failure(r.exit_code, r.stdout, r.stderr, "internal error (ZeroDivisionError: a bug); run with --debug")
    r = CliRunner().invoke(main, ["--debug", "joints", "--trajectory", "gate", "--out", str(tmp_path / "j.csv")])
    assert isinstance(r.exception, ZeroDivisionError)
    assert not (tmp_path / "j.csv").exists()


def test_max_samples_allows_what_the_default_refuses(tmp_path):
    out = tmp_path / "s.csv"
    args = ["synthetic-log", "--trajectory", "line", "--rate", "1e6"]
    r = CliRunner().invoke(main, args + ["--out", str(out)])
    one_line_failure(r.exit_code, r.stdout, r.stderr, "pass --max-samples 500001 to allow it")
    r = CliRunner().invoke(main, args + ["--max-samples", "5e5", "--out", str(out)])
    one_line_failure(r.exit_code, r.stdout, r.stderr, "more than the limit of 500000 log samples")
    start = time.perf_counter()
    r = CliRunner().invoke(main, args[:4] + ["2e4", "--max-samples", "10001", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert len(out.read_text().splitlines()) == 1 + 10001
    assert time.perf_counter() - start < 60


def test_a_stale_or_corrupt_case_file_is_computed_again(tmp_path):
    """A case file of a study that is valid JSON of the wrong shape is stale: the next run computes it again."""
    out = tmp_path / "st"
    args = ["study", "sweep", "--param", "m_p=0.2:0.3:2", "--workers", "1", "--quiet", "--out", str(out)]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    cases = sorted((out / "cases").glob("*.json"))
    assert len(cases) == 2
    good = json.loads(cases[1].read_text())
    cases[0].write_text("[1, 2, 3]\n")
    wrong = dict(good, error_peak=[1.0, 2.0])  # right keys, wrong shape
    cases[1].write_text(json.dumps(wrong))
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    assert "2 computed, 0 already stored" in r.stdout
    again = [json.loads(p.read_text()) for p in cases]
    assert all(isinstance(d, dict) and d["status"] == "ok" for d in again)
    assert np.array_equal(np.asarray(again[1]["error_peak"]), np.asarray(good["error_peak"]))
