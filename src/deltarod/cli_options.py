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
