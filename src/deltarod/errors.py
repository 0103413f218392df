"""The one exception type users see: a message that says what was wrong and where."""

from __future__ import annotations


class DeltarodError(ValueError):
    """Bad input or an impossible request; the message names the file, line, sample or value."""


class UnreachableError(DeltarodError):
    """A platform pose (or joint angles) the mechanism cannot reach.

    Attributes give the first offending sample: ``index``, ``time`` (s, or None) and ``leg`` (1-based, or None
    when the rod is at fault, or not known); ``part`` says what could not follow (``"leg 2"``, ``"rod"``, or
    None), ``distance`` how far the pose is out of its reach (m, or None), and ``why`` the reason in words
    without the sample's place (for callers that word the place themselves).
    """

    def __init__(self, message: str, index: int, time: float | None = None, leg: int | None = None,
                 distance: float | None = None, part: str | None = None, why: str | None = None):
        super().__init__(message)
        self.index = index
        self.time = time
        self.leg = leg
        self.distance = distance
        self.part = part if part is not None else (f"leg {leg}" if leg is not None else None)
        self.why = why
