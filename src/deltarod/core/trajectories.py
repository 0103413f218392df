"""The specification's standard platform trajectories: quintic rest-to-rest segments sampled at 1 kHz.

A :class:`Trajectory` holds samples; when it was made from segments it keeps them, so that the
motion can be evaluated analytically between samples (:func:`at_times`; used for exact derivatives in checks).
A trajectory file is read by :func:`deltarod.core.files.read_trajectory`; a trajectory named by a user is placed in
a robot's workspace by :func:`deltarod.robots.delta_rod.workspace.resolve`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import DeltarodError, shown

RATE_HZ = 1000
#: Way-points of the standard trajectories, m (base frame).
STANDARD_WAYPOINTS: dict[str, tuple[tuple[float, float, float], ...]] = {
    "gate": ((-0.1525, 0.0, -0.800), (-0.1525, 0.0, -0.775), (0.1525, 0.0, -0.775), (0.1525, 0.0, -0.800)),
    "line": ((0.100, -0.100, -0.800), (0.100, 0.100, -0.800)),
    "line-axis": ((0.0, -0.100, -0.800), (0.0, 0.100, -0.800)),
}
#: Segment durations of the standard trajectories, in samples at 1 kHz.
STANDARD_SAMPLES: dict[str, tuple[int, ...]] = {"gate": (100, 400, 100), "line": (500,), "line-axis": (500,)}
STANDARD_NAMES = tuple(STANDARD_WAYPOINTS)


def quintic(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The specification's time law s = 10 tau^3 - 15 tau^4 + 6 tau^5 and its first three tau-derivatives."""
    s = tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
    ds = 30.0 * tau**2 * (1.0 - tau) ** 2
    dds = 60.0 * tau * (1.0 + tau * (-3.0 + 2.0 * tau))
    ddds = 60.0 + tau * (-360.0 + 360.0 * tau)
    return s, ds, dds, ddds


@dataclass(frozen=True)
class Segment:
    """A straight rest-to-rest move from ``start`` to ``end`` (m) over [t0, t0 + duration] (s)."""

    t0: float
    duration: float
    start: tuple[float, float, float]
    end: tuple[float, float, float]

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration and jerk at times ``t`` (N,), each (N, 3).

        The polynomial is used as is outside [t0, t0 + duration] (smooth continuation)."""
        tau = (np.asarray(t, dtype=float) - self.t0) / self.duration
        return self._at(tau)

    def _at(self, tau: np.ndarray):
        s, ds, dds, ddds = quintic(tau)
        p0, p1 = np.asarray(self.start), np.asarray(self.end)
        d = p1 - p0
        T = self.duration
        p = p0 * (1.0 - s)[:, None] + p1 * s[:, None]  # exact at both ends
        return p, d * (ds / T)[:, None], d * (dds / T**2)[:, None], d * (ddds / T**3)[:, None]


@dataclass(frozen=True)
class Trajectory:
    """Platform centre P(t) and its derivatives: ``t`` (N,) s, ``p`` (N, 3) m, ``v`` (N, 3) m/s, ``a`` (N, 3) m/s².

    ``placement``: for a standard trajectory placed in a robot's workspace, where and why
    (:class:`deltarod.robots.delta_rod.workspace.Placement`); None otherwise (the paper's way-points as they are, or a file).
    ``lines``: for a trajectory read from a file, the file line of each sample (N,) (1-based, the header is line 1;
    blank and comment lines are not samples); None otherwise."""

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    name: str = "trajectory"
    segments: tuple[Segment, ...] = field(default=(), compare=False)
    placement: Any = field(default=None, compare=False)
    lines: np.ndarray | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        n = t.shape[0] if t.ndim == 1 else -1
        for key in ("p", "v", "a"):
            arr = np.asarray(getattr(self, key), dtype=float)
            if arr.shape != (n, 3):
                raise DeltarodError(f"trajectory {self.name!r}: {key} must have shape ({n}, 3), got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                i = int(np.argwhere(~np.isfinite(arr))[0, 0])
                raise DeltarodError(f"trajectory {self.name!r}: {key} is not finite at sample {i}")
            object.__setattr__(self, key, arr)
        if n < 1:
            raise DeltarodError(f"trajectory {self.name!r}: needs at least one sample with a 1-D time vector")
        if not np.all(np.isfinite(t)):
            i = int(np.argmax(~np.isfinite(t)))
            raise DeltarodError(f"trajectory {self.name!r}: t is not finite at sample {i}")
        if n > 1 and np.any(np.diff(t) <= 0):
            i = int(np.argmax(np.diff(t) <= 0)) + 1
            raise DeltarodError(
                f"trajectory {self.name!r}: time is not strictly increasing at sample {i} (t = {float(t[i])!r} s)"
            )
        object.__setattr__(self, "t", t)
        if self.lines is not None:
            lines = np.asarray(self.lines, dtype=np.int64)
            if lines.shape != (n,):
                raise DeltarodError(f"trajectory {self.name!r}: lines must have shape ({n},), got {lines.shape}")
            object.__setattr__(self, "lines", lines)

    def __len__(self) -> int:
        return self.t.shape[0]

    def line(self, i: int) -> int | None:
        """The file line of sample ``i`` (None for a trajectory not read from a file)."""
        return None if self.lines is None else int(self.lines[i])

    def sample_text(self, i: int) -> str:
        """The motion at sample ``i`` in words (for messages): the platform's position, velocity, acceleration."""
        vec = lambda x: "(" + ", ".join(f"{c:.6g}" for c in x) + ")"  # noqa: E731
        return f"P = {vec(self.p[i])} m, v = {vec(self.v[i])} m/s, a = {vec(self.a[i])} m/s² of trajectory {self.name!r}"

    @property
    def duration(self) -> float:
        """T, s."""
        return float(self.t[-1] - self.t[0])

    def segment_of(self) -> np.ndarray:
        """For each sample, the index of the segment it belongs to (N,); needs ``segments``."""
        if not self.segments:
            raise DeltarodError(f"trajectory {self.name!r} has no analytic segments")
        ends = np.array([s.t0 + s.duration for s in self.segments])
        return np.minimum(np.searchsorted(ends, self.t - 1e-12), len(self.segments) - 1)

    def time_scaled(self, factor: float) -> Trajectory:
        """The same path run ``factor`` times slower (factor > 1) or faster, sampled at 1 kHz."""
        if not factor > 0 or not self.segments:
            raise DeltarodError("time scaling needs a positive factor and an analytic trajectory")
        segs = [(s.start, s.end, s.duration * factor) for s in self.segments]
        return from_segments(self.name + f"x{factor:g}", [segs[0][0]] + [e for _, e, _ in segs], [d for *_, d in segs])


def from_segments(name: str, waypoints, durations, rate_hz: int = RATE_HZ) -> Trajectory:
    """Rest-to-rest quintic moves through ``waypoints`` (K+1, 3) m with ``durations`` (K,) s, sampled at
    ``rate_hz`` from 0 to T inclusive. Durations must be whole numbers of samples."""
    waypoints = [tuple(float(x) for x in w) for w in waypoints]
    counts = []
    for d in durations:
        n = round(float(d) * rate_hz)
        if n < 1 or abs(n - float(d) * rate_hz) > 1e-9 * max(1, n):
            raise DeltarodError(
                f"trajectory {name!r}: segment duration {d!r} s is not a positive whole number of samples at {rate_hz} Hz"
            )
        counts.append(n)
    if len(waypoints) != len(counts) + 1:
        raise DeltarodError(
            f"trajectory {name!r}: {len(waypoints)} way-points need {len(waypoints) - 1} durations, got {len(counts)}"
        )
    total = sum(counts)
    k = np.arange(total + 1)
    t = k / rate_hz
    p, v, a = (np.empty((total + 1, 3)) for _ in range(3))
    segments = []
    k0 = 0
    for i, n in enumerate(counts):
        seg = Segment(k0 / rate_hz, n / rate_hz, waypoints[i], waypoints[i + 1])
        segments.append(seg)
        sel = slice(k0 + (1 if i else 0), k0 + n + 1)  # a shared boundary belongs to the earlier segment
        tau = (k[sel] - k0) / n  # from integers: tau is exactly 0 and 1 at the ends
        p[sel], v[sel], a[sel], _ = seg._at(tau)
        k0 += n
    return Trajectory(t, p, v, a, name=name, segments=tuple(segments))


def standard(name: str) -> Trajectory:
    """A standard trajectory of the specification: ``gate``, ``line``, ``line-axis``, or ``static:X,Y,Z``."""
    if name.startswith("static:"):
        return static(_parse_point(name[len("static:") :], name))
    if name not in STANDARD_WAYPOINTS:
        raise DeltarodError(
            f"unknown trajectory {shown(name)}; expected one of {', '.join(STANDARD_NAMES)}, static:X,Y,Z, or a CSV file"
        )
    durations = [n / RATE_HZ for n in STANDARD_SAMPLES[name]]
    return from_segments(name, STANDARD_WAYPOINTS[name], durations)


def static(point, duration: float = 0.0, rate_hz: int = RATE_HZ) -> Trajectory:
    """The platform held at ``point`` (3,) m: zero velocity and acceleration; one sample when duration is 0."""
    point = np.asarray(point, dtype=float).reshape(3)
    n = round(duration * rate_hz) + 1
    t = np.arange(n) / rate_hz
    p = np.tile(point, (n, 1))
    x, y, z = point
    seg = Segment(0.0, max(duration, 1.0 / rate_hz), (x, y, z), (x, y, z))
    return Trajectory(t, p, np.zeros_like(p), np.zeros_like(p), name=f"static:{x:g},{y:g},{z:g}", segments=(seg,))


def _parse_point(text: str, name: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        values = tuple(float(x) for x in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(np.isfinite(values)):
        raise DeltarodError(f"static pose {shown(name)}: expected static:X,Y,Z with three finite numbers in m")
    return values[0], values[1], values[2]


def at_times(traj: Trajectory, t: np.ndarray) -> Trajectory:
    """The trajectory evaluated at times ``t`` (analytically when it has segments, else interpolated linearly)."""
    t = np.asarray(t, dtype=float)
    if traj.segments:
        ends = np.array([s.t0 + s.duration for s in traj.segments])
        seg = np.minimum(np.searchsorted(ends, t - 1e-12), len(traj.segments) - 1)
        p, v, a = (np.empty((len(t), 3)) for _ in range(3))
        for j, s in enumerate(traj.segments):
            sel = seg == j
            tt = np.clip(t[sel], s.t0, s.t0 + s.duration)  # hold the end pose after the last segment
            p[sel], v[sel], a[sel], _ = s.evaluate(tt)
            rest = t[sel] > s.t0 + s.duration
            v[np.flatnonzero(sel)[rest]] = 0.0
            a[np.flatnonzero(sel)[rest]] = 0.0
        return Trajectory(t, p, v, a, name=traj.name, segments=traj.segments)
    p, v, a = (np.column_stack([np.interp(t, traj.t, x[:, k]) for k in range(3)]) for x in (traj.p, traj.v, traj.a))
    return Trajectory(t, p, v, a, name=traj.name)
