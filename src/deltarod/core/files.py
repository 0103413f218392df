"""The specification's file formats (CSV at 17 significant digits), read with checks and written atomically (through
:mod:`deltarod.core.output`: deltarod never overwrites a file it did not write)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import stream
from .errors import DeltarodError, InputFileError, cut, shown
from .joint_trajectories import JointTrajectory
from .output import MANIFEST, atomic_dir, atomic_path, claim_dir, output_set, remove_stale_temporaries, write_cached  # noqa: F401  (the one way outputs are written)
from .trajectories import Trajectory

TRAJECTORY_COLUMNS = ("t", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az")
JOINT_COLUMNS = ("t", "theta1", "theta2", "theta3", "dtheta1", "dtheta2", "dtheta3", "ddtheta1", "ddtheta2", "ddtheta3")
TORQUE_COLUMNS = ("t", "tau1", "tau2", "tau3")


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (nothing half-written is ever left behind)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def exists(path: str | Path) -> bool:
    """Whether ``path`` exists; False (not an exception) for a name the file system cannot hold (too long, NUL)."""
    try:
        return Path(path).exists()
    except (OSError, ValueError):
        return False


def read_text(path: str | Path, what: str = "file", max_bytes: int | None = None) -> str:
    """The UTF-8 text of an input file (a leading byte-order mark is dropped). One-line errors, naming the file,
    for a missing or unreadable file, one larger than ``max_bytes``, or one that is not UTF-8 text (binary,
    Latin-1): the line and byte where decoding fails."""
    path = Path(path)
    try:
        if max_bytes is not None:
            size = path.stat().st_size
            if size > max_bytes:
                raise InputFileError(f"{what} {path}: {size} bytes, more than the {max_bytes} a {what} may have", str(path))
        data = path.read_bytes()
    except OSError as exc:
        raise InputFileError(f"cannot read {what} {path}: {exc.strerror or exc}", str(path)) from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise InputFileError(
            f"{path} line {line}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}); expected a text {what}",
            str(path),
            line,
        ) from None


def format_csv(header: Sequence[str], data: np.ndarray) -> str:
    """CSV text of ``data`` (N, K) under ``header`` (K,), numbers at 17 significant digits."""
    data = np.asarray(data, dtype=float)
    if data.ndim != 2 or data.shape[1] != len(header):
        raise DeltarodError(f"internal: {len(header)} columns expected, data has shape {data.shape}")
    return ",".join(header) + "\n" + stream.format_rows(data)


def write_csv(path: str | Path, header: Sequence[str], data: np.ndarray) -> None:
    """Write a CSV file atomically."""
    write_text_atomic(path, format_csv(header, data))


def read_csv(
    path: str | Path,
    required: Sequence[str],
    *,
    time_column: str | None = "t",
    choose: Callable[[list[str]], Sequence[str]] | None = None,
) -> dict[str, np.ndarray]:
    """Read a CSV with a header; return the ``required`` columns (found by name) as float arrays (N,).

    ``choose``: a function of the header (its column names) returning the columns required instead, for a file
    whose columns depend on each other (it raises its own one-line error on a header it refuses).
    Every value must be a finite number and, if ``time_column`` is given, time must strictly increase.
    Errors name the file, the line (1-based, the header is line 1) and the column. (A file too long to hold is
    read in chunks by :func:`deltarod.core.stream.open_table`, with the same checks.)
    """
    return read_csv_lines(path, required, time_column=time_column, choose=choose)[0]


def read_csv_lines(
    path: str | Path,
    required: Sequence[str],
    *,
    time_column: str | None = "t",
    choose: Callable[[list[str]], Sequence[str]] | None = None,
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """:func:`read_csv`'s columns and the file line of each row (N,) (1-based, the header is line 1; blank and
    ``#`` comment lines are not rows), for messages about a row found wrong later."""
    path = Path(path)
    lines = read_text(path, "CSV file").splitlines()
    header, required = stream.header_columns(path, lines[0].split(",") if lines else None, required, choose)
    data, line_of = stream.parse_rows(path, header, lines[1:], 2)
    if not len(line_of):
        raise InputFileError(f"{path}: no data rows under the header", str(path))
    cols = {name: data[:, header.index(name)].copy() for name in required}
    if time_column is not None and time_column in cols:
        stream.check_time(path, cols[time_column], line_of, time_column)
    return cols, line_of


def read_trajectory(path: str | Path):
    """A platform trajectory from the specification's trajectory CSV (with each sample's file line, ``lines``)."""
    c, lines = read_csv_lines(path, TRAJECTORY_COLUMNS)
    stack = lambda *k: np.column_stack([c[x] for x in k])  # noqa: E731
    p, v, a = stack("x", "y", "z"), stack("vx", "vy", "vz"), stack("ax", "ay", "az")
    return Trajectory(c["t"], p, v, a, name=Path(path).stem, lines=lines)


def write_trajectory(path: str | Path, traj) -> None:
    write_csv(path, TRAJECTORY_COLUMNS, np.column_stack([traj.t, traj.p, traj.v, traj.a]))


#: The prefixes of a joint trajectory file's columns: position (rad or m), rate (rad/s or m/s), acceleration.
JOINT_PREFIXES = ("q_", "v_", "a_")


def joint_trajectory_columns(joints: Sequence[str], rates: bool = True) -> list[str]:
    """The columns of a joint trajectory file: ``t``, then ``q_<joint>``, ``v_<joint>``, ``a_<joint>`` for each
    joint in turn (only the ``q_`` ones without ``rates``)."""
    prefixes = JOINT_PREFIXES if rates else JOINT_PREFIXES[:1]
    return ["t"] + [p + j for j in joints for p in prefixes]


@dataclass(frozen=True)
class JointColumns:
    """What a joint trajectory file holds: ``t`` (N,) s, ``q`` (N, n) rad or m of the actuated ``joints`` (in their
    order, whatever the file's column order), and ``v``, ``a`` (N, n) when the file gives them, else None
    (:func:`deltarod.analysis.joint_motion.from_file` then differentiates ``q``). ``name``: the file's stem."""

    path: str
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray | None
    a: np.ndarray | None
    joints: tuple[str, ...]
    name: str
    lines: np.ndarray | None = None

    def trajectory(self, estimated: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> JointTrajectory:
        """The motion as a :class:`JointTrajectory`, with the file's path and lines: as the file gives it, or
        ``estimated`` (q, v, a) (N, n) each, from a filter of its ``q`` (a file with no rates)."""
        q, v, a = (self.q, self.v, self.a) if estimated is None else estimated
        if v is None or a is None:
            raise InputFileError(f"{self.path}: only q_ columns; the rates and accelerations must be estimated", self.path)
        return JointTrajectory(self.t, q, v, a, self.joints, self.name, source=self.path, lines=self.lines)


def _joint_header(path: Path, joints: tuple[str, ...]) -> Callable[[list[str]], list[str]]:
    def choose(header: list[str]) -> list[str]:
        expected = f"expected q_/v_/a_ of: {', '.join(joints)}"
        for c in header:
            if c[:2] in JOINT_PREFIXES and c[2:] not in joints:
                raise InputFileError(
                    f"{path} line 1, column {cut(c)}: joint {shown(c[2:])} is not an actuated joint of the robot; {expected}",
                    str(path),
                    1,
                    c,
                )
        missing = [c for c in joint_trajectory_columns(joints, rates=False) if c not in header]
        if missing:
            raise InputFileError(
                f"{path} line 1: missing column(s) {', '.join(missing)}; expected t, then q_ (and v_, a_) of: "
                + ", ".join(joints),
                str(path),
                1,
            )
        rates = [c for c in header if c[:2] in JOINT_PREFIXES[1:]]
        if not rates:
            return joint_trajectory_columns(joints, rates=False)
        full = joint_trajectory_columns(joints)
        absent = [c for c in full if c not in header]
        if absent:
            raise InputFileError(
                f"{path} line 1: v_/a_ columns for some joints only (missing {cut(', '.join(absent))}); give v_ and a_ "
                "for every actuated joint, or only the q_ columns",
                str(path),
                1,
            )
        return full

    return choose


def read_joint_trajectory(path: str | Path, joints: Sequence[str]) -> JointColumns:
    """A joint trajectory file of a robot whose actuated joints are ``joints``: ``t``, then ``q_<joint>``,
    ``v_<joint>``, ``a_<joint>`` (SI: rad or m, per s, per s²) for every actuated joint, in any column order;
    or only the ``q_`` columns. One-line errors naming the file and the column or line: a missing column, a
    column of a joint that is not actuated, ``v_``/``a_`` for some joints only, a value that is not a finite
    number, time not strictly increasing."""
    path, joints = Path(path), tuple(joints)
    if not joints:
        raise DeltarodError(f"{path}: the robot has no actuated joint to read a motion of")
    c, lines = read_csv_lines(path, ["t"], choose=_joint_header(path, joints))
    stack = lambda p: np.column_stack([c[p + j] for j in joints])  # noqa: E731
    rates = "v_" + joints[0] in c
    return JointColumns(
        str(path),
        c["t"],
        stack("q_"),
        stack("v_") if rates else None,
        stack("a_") if rates else None,
        joints,
        path.stem,
        lines,
    )


def write_joint_trajectory(path: str | Path, motion: JointTrajectory) -> None:
    """A joint trajectory file (:func:`read_joint_trajectory`) of ``motion``, atomically."""
    cols = [motion.t] + [x[:, k] for k in range(len(motion.joints)) for x in (motion.q, motion.v, motion.a)]
    write_csv(path, joint_trajectory_columns(motion.joints), np.column_stack(cols))


def write_joints(path: str | Path, t: np.ndarray, theta: np.ndarray, dtheta: np.ndarray, ddtheta: np.ndarray) -> None:
    """The specification's joint trajectory: t (N,), and (N, 3) angles rad, rates rad/s, accelerations rad/s²."""
    write_csv(path, JOINT_COLUMNS, np.column_stack([t, theta, dtheta, ddtheta]))


def read_joints(path: str | Path) -> dict[str, np.ndarray]:
    c = read_csv(path, JOINT_COLUMNS)
    return {"t": c["t"], **{k: np.column_stack([c[f"{k}{i}"] for i in (1, 2, 3)]) for k in ("theta", "dtheta", "ddtheta")}}


def write_torques(path: str | Path, t: np.ndarray, tau: np.ndarray) -> None:
    """The specification's torque file: t (N,), tau (N, 3) N·m."""
    write_csv(path, TORQUE_COLUMNS, np.column_stack([t, tau]))


def read_torques(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    c = read_csv(path, TORQUE_COLUMNS)
    return c["t"], np.column_stack([c["tau1"], c["tau2"], c["tau3"]])
