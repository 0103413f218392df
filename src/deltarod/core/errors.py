"""The exceptions users see: a message that says what was wrong and where, and attributes that carry the
same context for a caller (:class:`InputFileError`: file, line, column; :class:`ParameterError`: key, value;
:class:`UnreachableError`, :class:`NonFiniteError`: sample, time, leg; :class:`ModelError`: the model and
sample). All derive from :class:`DeltarodError`, which the CLI prints as one line.

Also the helpers every message uses: :func:`shown` (a value echoed back, plain and bounded) and
:func:`require_finite` (a computed result that is not finite is an error, never an output).
"""

from __future__ import annotations

import math
import numbers
import re
import reprlib
from collections.abc import Callable, Mapping
from typing import SupportsFloat, TypeVar

import numpy as np

#: Longest echo of a user's value in a message, in characters (a value is cut, never expanded in full).
ECHO_LIMIT = 80


class DeltarodError(ValueError):
    """Bad input or an impossible request; the message names the file, line, sample or value."""


class InputFileError(DeltarodError):
    """A file that cannot be read as what it should be: ``file`` (its path as given), ``line`` (1-based, or None
    for the whole file) and ``column`` (the column's name, or None)."""

    def __init__(self, message: str, file: str, line: int | None = None, column: str | None = None):
        super().__init__(message)
        self.file = file
        self.line = line
        self.column = column


class ParameterError(DeltarodError):
    """A robot parameter that is missing, unknown or out of range: ``key`` (the parameter's name, or None for
    the set as a whole), ``value`` (as given, or None) and ``source`` (the file or preset, or None)."""

    def __init__(self, message: str, key: str | None = None, value: object = None, source: str | None = None):
        super().__init__(message)
        self.key = key
        self.value = value
        self.source = source


class ModelError(DeltarodError):
    """A model that cannot evaluate a motion it was given: ``model`` (its name), ``index`` and ``time`` (s) of
    the first sample it cannot take (or None)."""

    def __init__(self, message: str, model: str, index: int | None = None, time: float | None = None):
        super().__init__(message)
        self.model = model
        self.index = index
        self.time = time


class UnreachableError(DeltarodError):
    """A platform pose (or joint angles) the mechanism cannot reach.

    Attributes give the first offending sample: ``index``, ``time`` (s, or None) and ``leg`` (1-based, or None
    when the rod is at fault, or not known); ``part`` says what could not follow (``"leg 2"``, ``"rod"``, or
    None), ``distance`` how far the pose is out of its reach (m, or None), and ``why`` the reason in words
    without the sample's place (for callers that word the place themselves).
    """

    def __init__(
        self,
        message: str,
        index: int,
        time: float | None = None,
        leg: int | None = None,
        distance: float | None = None,
        part: str | None = None,
        why: str | None = None,
    ):
        super().__init__(message)
        self.index = index
        self.time = time
        self.leg = leg
        self.distance = distance
        self.part = part if part is not None else (f"leg {leg}" if leg is not None else None)
        self.why = why


class NonFiniteError(DeltarodError):
    """A computed result holds NaN or infinity: ``index`` and ``time`` (s, or None) of the first bad sample."""

    def __init__(self, message: str, index: int, time: float | None = None):
        super().__init__(message)
        self.index = index
        self.time = time


class MotionError(DeltarodError):
    """A motion deltarod does not compute with (time stamps, speeds or accelerations beyond the bounds of
    :mod:`deltarod.core.limits`): ``index`` and ``time`` (s, or None) of the first bad sample."""

    def __init__(self, message: str, index: int, time: float | None = None):
        super().__init__(message)
        self.index = index
        self.time = time


class SizeError(DeltarodError):
    """A request that would need more than its budget: ``needed`` and ``limit`` in the request's own unit
    (samples, frames, cases); ``parameter`` names the library argument that raises the limit."""

    def __init__(self, message: str, needed: float, limit: int, parameter: str = "max_samples"):
        super().__init__(message)
        self.needed = needed
        self.limit = limit
        self.parameter = parameter


_repr = reprlib.Repr()
_repr.maxlevel = 3
_repr.maxlist = _repr.maxtuple = _repr.maxdict = _repr.maxset = 6
_repr.maxstring = _repr.maxother = ECHO_LIMIT
_repr.maxlong = 24


def number(x: SupportsFloat) -> str:
    """A number as a person writes it: ``0.5``, ``1e+308``, ``nan`` (never ``np.float64(0.5)``); the shortest
    text that reads back as the same double."""
    x = float(x)
    if not math.isfinite(x):
        return str(x)
    text = repr(x)
    if text.endswith(".0"):
        text = text[:-2]
    if abs(x) >= 1e6 or 0 < abs(x) < 1e-4:  # 1e+06, not 1000000 (as %g does)
        short = f"{x:g}"
        if float(short) == x:
            return short
    return text


def cut(text: str, limit: int = ECHO_LIMIT) -> str:
    """``text`` as it is, cut to ``limit`` characters (an ellipsis marks the cut)."""
    text = str(text)
    return text if len(text) <= limit else text[: limit - 1] + "…"


def shown(value: object, limit: int = ECHO_LIMIT) -> str:
    """``value`` echoed in a message: numbers plainly (numpy scalars too), anything else as a bounded repr cut
    to ``limit`` characters. Never builds the full text of a huge or deeply nested (or aliased) value."""
    if isinstance(value, bool) or value is None:
        return repr(value)
    if isinstance(value, numbers.Integral):
        digits = len(str(abs(int(value)))) if int(value).bit_length() < 4000 else None
        if digits is None or digits > 24:
            return f"an integer of {digits or 'over 1200'} digits"
        return str(int(value))
    if isinstance(value, numbers.Real):
        return number(value)
    if (
        isinstance(value, (list, tuple))
        and value
        and len(value) <= 6
        and all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in value)
    ):
        text = "[" + ", ".join(number(v) for v in value) + "]"
    elif isinstance(value, np.ndarray) and value.size <= 6 and value.dtype.kind in "fiu":
        text = "[" + ", ".join(number(v) for v in value.ravel()) + "]"
    else:
        try:
            text = _repr.repr(value)
        except Exception:  # noqa: BLE001 - a value whose repr fails is still shown as something
            text = f"<{type(value).__name__}>"
    return cut(text, limit)


def require_finite(
    what: str,
    values: np.ndarray | Mapping[str, np.ndarray],
    t: np.ndarray | None = None,
    inputs: Callable[[int], str] | None = None,
) -> None:
    """Raise :class:`NonFiniteError` if any value of a computed result is NaN or infinite.

    ``what`` names the result (e.g. "reference torques"); ``values`` is one array with samples on axis 0, or a
    mapping of named arrays (each with samples on axis 0; the message names the first bad one); ``t`` (N,) s
    gives the time of the sample; ``inputs(i)`` describes the input at sample ``i`` (e.g. the platform's pose,
    velocity and acceleration) so that the message says what caused it."""
    items = values.items() if isinstance(values, Mapping) else [(None, values)]
    first: tuple[int, str | None, str] | None = None
    for name, arr in items:
        a = np.asarray(arr)
        if a.dtype.kind not in "fc":
            continue
        ok = np.isfinite(a)
        if ok.all():
            continue
        bad = ~ok.reshape(a.shape[0], -1).all(axis=1) if a.ndim else np.array([True])
        i = int(np.argmax(bad))
        if first is None or i < first[0]:
            flat = a.reshape(a.shape[0], -1)[i] if a.ndim else a.reshape(1)
            k = int(np.argmax(~np.isfinite(flat)))
            col = f", leg {k + 1}" if a.ndim == 2 and a.shape[1] == 3 else (f", column {k + 1}" if flat.size > 1 else "")
            first = (i, name, f"{number(flat[k])}{col}")
    if first is None:
        return
    i, name, detail = first
    when = f" (t = {number(t[i])} s)" if t is not None and i < len(t) else ""
    term = f" (term {name})" if name else ""
    cause = f"; the input there: {inputs(i)}" if inputs is not None else ""
    raise NonFiniteError(
        f"{what}{term} is not finite at sample {i}{when}: {detail}{cause}. The numbers overflow "
        "double precision: the input or the parameters are outside the range deltarod computes "
        "(docs/robustness.md)",
        i,
        None if t is None or i >= len(t) else float(t[i]),
    )


_SAMPLE = re.compile(r"\bsample (\d+)\b")


_E = TypeVar("_E", bound=DeltarodError)


def shifted(exc: _E, offset: int) -> _E:
    """The error ``exc`` met on a part of a motion whose first sample is sample ``offset`` of the whole: the same
    error with its ``index`` (if it has one) and the samples its message names (``sample N``, counted in the part)
    counted in the whole. An error naming no sample is returned as it is."""
    index = getattr(exc, "index", None)
    message = _SAMPLE.sub(lambda m: f"sample {int(m.group(1)) + offset}", str(exc))
    if not offset or (message == str(exc) and not isinstance(index, int)):
        return exc
    return _remade(exc, message, index + offset if isinstance(index, int) else None)


def placed(exc: _E, where: str) -> _E:
    """The error ``exc`` with its message led by ``where`` (the file and line it was met at, e.g. ``"log.csv line
    12"``): the same type and attributes."""
    return _remade(exc, f"{where}: {exc}", None)


def sample_of(exc: DeltarodError) -> int | None:
    """The sample an error was met at: its ``index``, else the first ``sample N`` its message names (None if none)."""
    index = getattr(exc, "index", None)
    if isinstance(index, int):
        return index
    m = _SAMPLE.search(str(exc))
    return int(m.group(1)) if m else None


def _remade(exc: _E, message: str, index: int | None) -> _E:
    """A copy of ``exc`` (its type and attributes) with ``message``, and ``index`` when given."""
    new = type(exc).__new__(type(exc))
    new.__dict__.update(exc.__dict__)
    if index is not None:
        new.index = index  # type: ignore[attr-defined]
    new.args = (message,)
    return new
