"""Option parsing shared by the command modules."""

from __future__ import annotations

import math

from .errors import DeltarodError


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
        raise DeltarodError(f"--{option} expects one or three {kind} {what} separated by commas, got {text!r}")
    return tuple(vals)  # type: ignore[return-value]


#: Help of the placement options (the same on every command that takes a trajectory).
CENTRE_Z_HELP = ("Place a standard trajectory (gate, line, line-axis) with its centre (the paper's (0, 0, -0.8) m) at "
                 "height Z, m (default: the workspace rule, docs/workspace.md).")
SCALE_HELP = "Scale a standard trajectory's shape about its centre by K (default: 1 if it fits the workspace, docs/workspace.md)."


def placement_options(func):
    """``--centre-z Z`` and ``--scale K``: where a standard trajectory is placed (one spelling on every command)."""
    import click

    func = click.option("--scale", "scale", type=float, default=None, metavar="K", help=SCALE_HELP)(func)
    return click.option("--centre-z", "centre_z", type=float, default=None, metavar="Z", help=CENTRE_Z_HELP)(func)
