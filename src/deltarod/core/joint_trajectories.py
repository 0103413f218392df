"""Motions of a robot's actuated joints: the input of every robot that is not the Delta.

A :class:`JointTrajectory` holds samples of the actuated joints' positions, rates and accelerations (rad or m,
per joint). When it was made from quintic rest-to-rest moves (:func:`quintic_moves`) it keeps them, so that the
motion can be evaluated analytically between samples (:meth:`JointTrajectory.at`; the power-balance check
differentiates energies with it). Files: :func:`deltarod.core.files.read_joint_trajectory`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from .errors import DeltarodError
from .trajectories import RATE_HZ, quintic


@dataclass(frozen=True)
class JointSegment:
    """A rest-to-rest quintic move of every actuated joint from ``start`` to ``end`` (n,) over [t0, t0 + duration] s."""

    t0: float
    duration: float
    start: tuple[float, ...]
    end: tuple[float, ...]

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, rates, accelerations (N, n) at times ``t`` (N,); the polynomial continued outside the segment."""
        tau = (np.asarray(t, dtype=float) - self.t0) / self.duration
        s, ds, dds, _ = quintic(tau)
        q0, q1 = np.asarray(self.start), np.asarray(self.end)
        d, T = q1 - q0, self.duration
        return q0 * (1.0 - s)[:, None] + q1 * s[:, None], d * (ds / T)[:, None], d * (dds / T**2)[:, None]


@dataclass(frozen=True)
class JointTrajectory:
    """``t`` (N,) s and the actuated joints' ``q`` (N, n) rad or m, ``v`` (N, n) rad/s or m/s, ``a`` (N, n) rad/s² or
    m/s², in the order of ``joints`` (their names in the robot's description). ``segments``: the analytic moves it
    was sampled from, if any. ``source`` and ``lines``: for a motion read from a file, its path and each sample's
    file line (N,) (1-based, the header is line 1), which messages about a sample name."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    joints: tuple[str, ...]
    name: str = "motion"
    segments: tuple[JointSegment, ...] = field(default=(), compare=False)
    source: str | None = field(default=None, compare=False)
    lines: np.ndarray | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or t.shape[0] < 1:
            raise DeltarodError(f"joint trajectory {self.name!r}: needs at least one sample with a 1-D time vector")
        n = (t.shape[0], len(self.joints))
        for key in ("q", "v", "a"):
            arr = np.asarray(getattr(self, key), dtype=float)
            if arr.shape != n:
                raise DeltarodError(f"joint trajectory {self.name!r}: {key} must have shape {n}, got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                i, j = (int(x) for x in np.argwhere(~np.isfinite(arr))[0])
                raise DeltarodError(f"joint trajectory {self.name!r}: {key}_{self.joints[j]} is not finite at sample {i}")
            object.__setattr__(self, key, arr)
        if not np.all(np.isfinite(t)):
            raise DeltarodError(f"joint trajectory {self.name!r}: t is not finite at sample {int(np.argmax(~np.isfinite(t)))}")
        if t.shape[0] > 1 and np.any(np.diff(t) <= 0):
            i = int(np.argmax(np.diff(t) <= 0)) + 1
            raise DeltarodError(f"joint trajectory {self.name!r}: time is not strictly increasing at sample {i} (t = {t[i]!r} s)")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "joints", tuple(self.joints))
        if self.lines is not None:
            lines = np.asarray(self.lines, dtype=np.int64)
            if lines.shape != (t.shape[0],):
                raise DeltarodError(f"joint trajectory {self.name!r}: lines must have shape ({t.shape[0]},), got {lines.shape}")
            object.__setattr__(self, "lines", lines)

    def __len__(self) -> int:
        return self.t.shape[0]

    @property
    def duration(self) -> float:
        """T, s."""
        return float(self.t[-1] - self.t[0])

    def sample_text(self, i: int) -> str:
        """The motion at sample ``i`` in words, for messages."""
        q = ", ".join(f"{j} = {x:.6g}" for j, x in zip(self.joints, self.q[i]))
        where = f" ({self.source} line {int(self.lines[i])})" if self.source and self.lines is not None else ""
        return f"t = {self.t[i]:.6g} s ({q}) of motion {self.name!r}{where}"

    def reordered(self, joints: tuple[str, ...]) -> JointTrajectory:
        """The same motion with its joints' columns in the order of ``joints`` (the same names)."""
        k = [self.joints.index(j) for j in joints]
        return dataclasses.replace(self, q=self.q[:, k], v=self.v[:, k], a=self.a[:, k], joints=tuple(joints), segments=())

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, v, a) (M, n) at times ``t`` (M,): analytic with segments (each time in the segment of the nearest
        sample, continued smoothly), else linear interpolation of the samples."""
        t = np.asarray(t, dtype=float)
        if not self.segments:
            return tuple(  # type: ignore[return-value]
                np.column_stack([np.interp(t, self.t, x[:, k]) for k in range(x.shape[1])]) for x in (self.q, self.v, self.a)
            )
        ends = np.array([s.t0 + s.duration for s in self.segments])
        seg = np.minimum(np.searchsorted(ends, t - 1e-12), len(self.segments) - 1)
        out = [np.empty((len(t), len(self.joints))) for _ in range(3)]
        for j, s in enumerate(self.segments):
            sel = seg == j
            for o, x in zip(out, s.evaluate(t[sel])):
                o[sel] = x
        return out[0], out[1], out[2]

    def shifted(self, dt: float, seg_of: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, v, a) (N, n) at ``t + dt``, each sample's own segment continued (analytic trajectories only): the
        smooth neighbourhood of every sample, for time derivatives by finite differences."""
        if not self.segments:
            raise DeltarodError(f"joint trajectory {self.name!r} has no analytic segments")
        seg = self.segment_of() if seg_of is None else seg_of
        out = [np.empty_like(self.q) for _ in range(3)]
        for j, s in enumerate(self.segments):
            sel = seg == j
            for o, x in zip(out, s.evaluate(self.t[sel] + dt)):
                o[sel] = x
        return out[0], out[1], out[2]

    def time_scaled(self, factor: float, rate_hz: int = RATE_HZ) -> JointTrajectory:
        """The same moves ``factor`` times slower (factor > 1) or faster, sampled at ``rate_hz`` (analytic only; each
        move must stay a whole number of samples)."""
        if not self.segments or not factor > 0:
            raise DeltarodError(f"joint trajectory {self.name!r}: time scaling needs a positive factor and analytic moves")
        W = [self.segments[0].start] + [s.end for s in self.segments]
        return quintic_moves(f"{self.name}x{factor:g}", self.joints, W, [s.duration * factor for s in self.segments], rate_hz)

    def segment_of(self) -> np.ndarray:
        """For each sample, the index of its segment (N,) (a shared boundary belongs to the earlier one)."""
        ends = np.array([s.t0 + s.duration for s in self.segments])
        return np.minimum(np.searchsorted(ends, self.t - 1e-12), len(self.segments) - 1)


def quintic_moves(name: str, joints: tuple[str, ...], waypoints, durations, rate_hz: int = RATE_HZ) -> JointTrajectory:
    """Rest-to-rest quintic moves of the actuated ``joints`` through ``waypoints`` (K+1, n) rad or m with ``durations``
    (K,) s (whole numbers of samples), sampled at ``rate_hz`` from 0 to T inclusive."""
    W = np.asarray(waypoints, dtype=float)
    if W.ndim != 2 or W.shape[1] != len(joints) or W.shape[0] != len(durations) + 1:
        raise DeltarodError(
            f"motion {name!r}: way-points must be ({len(durations) + 1}, {len(joints)}) for {len(durations)} moves of "
            f"joints {', '.join(joints)}; got {W.shape}"
        )
    counts = []
    for d in durations:
        n = round(float(d) * rate_hz)
        if n < 1 or abs(n - float(d) * rate_hz) > 1e-9 * max(1, n):
            raise DeltarodError(
                f"motion {name!r}: move duration {d!r} s is not a positive whole number of samples at {rate_hz} Hz"
            )
        counts.append(n)
    k = np.arange(sum(counts) + 1)
    segments, k0 = [], 0
    for i, n in enumerate(counts):
        segments.append(JointSegment(k0 / rate_hz, n / rate_hz, tuple(W[i]), tuple(W[i + 1])))
        k0 += n
    t = k / rate_hz
    traj = JointTrajectory(
        t,
        np.zeros((len(t), len(joints))),
        np.zeros((len(t), len(joints))),
        np.zeros((len(t), len(joints))),
        tuple(joints),
        name,
        tuple(segments),
    )
    q, v, a = traj.shifted(0.0)
    ends = np.cumsum(counts)
    q[ends] = W[1:]  # exact at the way-points
    q[0] = W[0]
    return JointTrajectory(t, q, v, a, tuple(joints), name, tuple(segments))
