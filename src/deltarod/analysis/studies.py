"""Model error studies: the paper's model against the reference over many cases at once.

A validation report answers for one trajectory; a study answers over the workspace, over speed, or over the
parameters. Three kinds:

``workspace``
    A grid of platform positions (x, y, z ranges, m). At each grid point ``(x, y, z)`` the platform makes the
    gate shape scaled to a short move: from ``(x - w/2, y, z)`` up ``h`` to ``(x - w/2, y, z + h)``, across
    ``w`` in x to ``(x + w/2, y, z + h)``, and down to ``(x + w/2, y, z)``, in 0.1 s, 0.4 s, 0.1 s (601
    samples at 1 kHz). The grid point is the middle of the move's base line; defaults ``w = 0.1 m`` (width),
    ``h = 0.025 m`` (height, the standard gate's). Points where some sample is out of reach (a leg, a
    singular leg, or the telescopic rod) are kept, with status ``unreachable`` and the library's message.
``speed``
    A standard trajectory run at other speeds: time-scale factors ``f`` (``f > 1`` slower, as in
    :meth:`~deltarod.core.trajectories.Trajectory.time_scaled`), speed ``s = 1/f``. Every segment must stay a
    whole number of ms long (``f x duration``), so that the motion is exactly ``traj.time_scaled(f)``. The
    motion is evaluated at the *same path points* at every speed: the instants ``f t_k`` that correspond to
    the base trajectory's 1 kHz samples ``t_k`` (position unchanged, velocity ``/ f``, acceleration
    ``/ f^2``), so rows compare like with like: gravity parts do not change, inertial parts scale exactly
    with ``s^2`` (``f = 1`` is the trajectory's own 1 kHz sampling).
``sweep``
    One or two parameters (any :class:`~deltarod.core.params.Params` key but ``alpha_deg``) varied over
    ``NAME=START:STOP:COUNT`` on a standard trajectory (the gate by default). Every value is validated when the
    study is built: an invalid one raises :class:`~deltarod.core.errors.DeltarodError` before any case runs.

Each case computes the reference's torque terms and the paper model's at every rung of the ladder
(:func:`deltarod.analysis.compare.ladder_rungs`), and keeps per rung, specification term (and ``total``) and leg: the reference's
peak, the model's peak, the error's peak and RMS (all N·m; error = model - reference).

Execution: a study is a tuple of independent :class:`Case` objects (frozen, JSON-serialisable, ``key`` = hash
of their JSON). :func:`run` sends them in batches to a :class:`concurrent.futures.Executor` (a local process
pool by default, or Dask's ``Client(address).get_executor()``), stores each finished case atomically as
``OUT/cases/<key>.json`` as soon as it comes back (so an interrupted run loses none of them, and a re-run
skips them), then assembles the tidy table ``OUT/results.parquet`` (``results.csv`` without pyarrow), the
figures ``OUT/figures/*.png`` and ``OUT/summary.md``.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import csv
import dataclasses
import datetime as _dt
import functools
import hashlib
import itertools
import json
import math
import multiprocessing as mp
import os
import socket
import sys
import time
import uuid
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping, Sequence

from multiprocessing import forkserver

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch, Rectangle
from tqdm import tqdm

from ..core import files, limits, optional, params as params_mod, trajectories
from ..core.errors import DeltarodError, UnreachableError, shown
from ..core.figures import plt, save
from ..core.params import Params
from ..core.terms import TERM_NAMES
from ..core.trajectories import Segment, Trajectory
from ..models import paper_model, reference
from ..robots.delta_rod import kinematics, workspace as workspace_mod
from .compare import ladder_rungs

SCHEMA = "deltarod-study/1"
CASE_SCHEMA = "deltarod-study-case/1"
KINDS = ("workspace", "speed", "sweep")
#: The result's terms: the specification's ten, then their sum.
RESULT_TERMS = TERM_NAMES + ("total",)
#: (label, switches) of the ladder, in order: paper, +rod-inertia, +rod-metric, +platform-mass, +exact-bars, all four.
RUNGS: tuple[tuple[str, frozenset[str]], ...] = tuple(ladder_rungs())
RUNG_LABELS = tuple(label for label, _ in RUNGS)
STATUSES = ("ok", "unreachable", "error")
#: Memory a case takes in a study's list of cases, bytes (for the size a refused grid would need).
CASE_BYTES = 1000

#: Workspace defaults: axes (m) covering the gate's workspace, and the move at each point.
DEFAULT_X = "-0.2:0.2:9"
DEFAULT_Y = "-0.2:0.2:9"
DEFAULT_Z = "-0.95:-0.65:4"
DEFAULT_WIDTH = 0.1
DEFAULT_HEIGHT = 0.025
MOVE_MS = (100, 400, 100)
#: Speed defaults: time-scale factors from 2x faster (0.5) to 2x slower (2).
DEFAULT_FACTORS = (0.5, 0.75, 1.0, 1.25, 1.5, 2.0)
SWEEPABLE = tuple(k for k in params_mod.UNITS if k != "alpha_deg")


# ============================================================================================ axes
@dataclass(frozen=True)
class Axis:
    """``count`` evenly spaced values from ``start`` to ``stop`` inclusive (``numpy.linspace``) of ``name``."""

    name: str
    start: float
    stop: float
    count: int

    def __post_init__(self) -> None:
        for what in ("start", "stop"):
            v = getattr(self, what)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise DeltarodError(f"{self.name}: {what} must be a finite number, got {shown(v)}")
            object.__setattr__(self, what, float(v))
        if isinstance(self.count, bool) or not isinstance(self.count, int) or self.count < 1:
            raise DeltarodError(f"{self.name}: COUNT must be a whole number >= 1, got {shown(self.count)}")
        if self.count == 1 and self.start != self.stop:
            raise DeltarodError(f"{self.name}: COUNT 1 needs START = STOP (or give one value), got {self.text}")

    @property
    def values(self) -> tuple[float, ...]:
        if self.count == 1:
            return (self.start,)
        return tuple(float(v) for v in np.linspace(self.start, self.stop, self.count))

    @property
    def text(self) -> str:
        return f"{self.start:g}" if self.count == 1 else f"{self.start:g}:{self.stop:g}:{self.count}"


def parse_axis(name: str, spec: "str | Axis | float | Sequence") -> Axis:
    """An :class:`Axis` from ``"START:STOP:COUNT"``, a single number ``"VALUE"``, a number, or a
    (start, stop, count) triple. Raises :class:`DeltarodError` naming the axis."""
    if isinstance(spec, Axis):
        return Axis(name, spec.start, spec.stop, spec.count)
    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        return Axis(name, float(spec), float(spec), 1)
    if isinstance(spec, str):
        parts = [p.strip() for p in spec.split(":")]
        try:
            if len(parts) == 1:
                v = float(parts[0])
                return Axis(name, v, v, 1)
            if len(parts) == 3:
                start, stop = float(parts[0]), float(parts[1])
                count = float(parts[2])
                if not math.isfinite(count) or count != int(count):
                    raise ValueError
                return Axis(name, start, stop, int(count))
        except (ValueError, OverflowError):
            pass
        raise DeltarodError(f"{name}: expected START:STOP:COUNT (e.g. -0.2:0.2:9) with a whole COUNT, or one finite number, "
                            f"got {shown(spec)}")
    if isinstance(spec, Sequence) and len(spec) == 3:
        return Axis(name, spec[0], spec[1], spec[2])
    raise DeltarodError(f"{name}: expected START:STOP:COUNT or one number, got {shown(spec)}")


def parse_param_axis(spec: "str | Axis") -> Axis:
    """A sweep axis from ``"NAME=START:STOP:COUNT"`` (or ``"NAME=VALUE"``); NAME any Params key but alpha_deg."""
    if isinstance(spec, Axis):
        name, axis = spec.name, spec
    else:
        if not isinstance(spec, str) or "=" not in spec:
            raise DeltarodError(f"sweep parameter: expected NAME=START:STOP:COUNT (e.g. m_p=0:0.4:5), got {spec!r}")
        name, _, rng = spec.partition("=")
        name = name.strip()
        axis = None
    if name not in SWEEPABLE:
        hint = " (a list of angles cannot be swept)" if name == "alpha_deg" else ""
        raise DeltarodError(f"sweep parameter {name!r}{hint}: expected one of {', '.join(SWEEPABLE)}")
    return axis if axis is not None else parse_axis(name, rng)


# ============================================================================================ cases
@dataclass(frozen=True)
class Case:
    """One independent computation of a study: the paper model's ladder against the reference along one motion.

    ``kind``: the study kind; ``coords``: (name, value) pairs that place the case in its study (m for x, y, z;
    the time scale and speed; or swept parameter values in their specification units); ``params``: (key, value) pairs of
    the full parameter set (specification keys and units); the motion: rest-to-rest quintic segments through
    ``waypoints`` (K+1, 3) m lasting ``durations_ms`` (K,) whole ms, sampled at 1 kHz, then run at time scale
    ``time_scale`` at the corresponding instants (see the module docstring)."""

    kind: str
    coords: tuple[tuple[str, float], ...]
    params: tuple[tuple[str, Any], ...]
    trajectory: str
    waypoints: tuple[tuple[float, float, float], ...]
    durations_ms: tuple[int, ...]
    time_scale: float = 1.0

    def __post_init__(self) -> None:
        order = {k: i for i, k in enumerate(params_mod.UNITS)}
        object.__setattr__(self, "params", tuple(sorted(self.params, key=lambda kv: (order.get(kv[0], len(order)), kv[0]))))

    def to_dict(self) -> dict:
        """Plain JSON-ready data (the case file's ``case``); :meth:`from_dict` inverts it exactly."""
        return {"schema": CASE_SCHEMA, "kind": self.kind, "coords": [[k, v] for k, v in self.coords],
                "params": {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.params},
                "trajectory": {"name": self.trajectory, "waypoints": [list(w) for w in self.waypoints],
                               "durations_ms": list(self.durations_ms), "time_scale": self.time_scale}}

    @classmethod
    def from_dict(cls, d: Mapping) -> "Case":
        if d.get("schema") != CASE_SCHEMA:
            raise DeltarodError(f"not a study case of schema {CASE_SCHEMA}: {d.get('schema')!r}")
        tr = d["trajectory"]
        return cls(str(d["kind"]), tuple((str(k), float(v)) for k, v in d["coords"]),
                   tuple((k, tuple(v) if isinstance(v, list) else v) for k, v in d["params"].items()),
                   str(tr["name"]), tuple(tuple(float(x) for x in w) for w in tr["waypoints"]),
                   tuple(int(n) for n in tr["durations_ms"]), float(tr["time_scale"]))

    def to_json(self) -> str:
        """Canonical JSON (sorted keys, no spaces): what :attr:`key` hashes."""
        return json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))

    @property
    def key(self) -> str:
        """First 16 hex digits of the SHA-256 of :meth:`to_json`."""
        return hashlib.sha256(self.to_json().encode()).hexdigest()[:16]

    @property
    def coordinates(self) -> dict[str, float]:
        return dict(self.coords)

    def make_params(self) -> Params:
        return Params(**dict(self.params))

    def make_trajectory(self) -> Trajectory:
        """The case's motion: t (N,) s, p, v, a (N, 3) in m, m/s, m/s²."""
        base = trajectories.from_segments(self.trajectory, self.waypoints, [n / 1000 for n in self.durations_ms])
        f = self.time_scale
        if f == 1.0:
            return base
        segs = tuple(Segment(s.t0 * f, s.duration * f, s.start, s.end) for s in base.segments)
        return Trajectory(base.t * f, base.p, base.v / f, base.a / (f * f), name=f"{self.trajectory} x{f:g}", segments=segs)


@dataclass(frozen=True)
class CaseResult:
    """What one case gives. ``status``: ``ok``, ``unreachable`` (some pose out of reach: ``message`` names the
    sample, time and leg or the rod) or ``error`` (another model limit, e.g. the platform above the base).
    Arrays (NaN unless ``ok``), N·m, axes (rung of :data:`RUNGS`, term of :data:`RESULT_TERMS`, leg 1-3):
    ``reference_peak`` (11, 3); ``model_peak``, ``error_peak``, ``error_rms`` (6, 11, 3). ``seconds``: compute
    time."""

    key: str
    status: str
    message: str
    reference_peak: np.ndarray
    model_peak: np.ndarray
    error_peak: np.ndarray
    error_rms: np.ndarray
    seconds: float = 0.0

    def to_dict(self) -> dict:
        ok = self.status == "ok"
        arr = lambda a: a.tolist() if ok else None  # noqa: E731
        return {"key": self.key, "status": self.status, "message": self.message, "seconds": self.seconds,
                "rungs": list(RUNG_LABELS), "terms": list(RESULT_TERMS),
                "reference_peak": arr(self.reference_peak), "model_peak": arr(self.model_peak),
                "error_peak": arr(self.error_peak), "error_rms": arr(self.error_rms)}

    @classmethod
    def from_dict(cls, d: Mapping) -> "CaseResult":
        if list(d["rungs"]) != list(RUNG_LABELS) or list(d["terms"]) != list(RESULT_TERMS):
            raise DeltarodError(f"case {d.get('key')}: stored with other rungs or terms")
        R, T = len(RUNGS), len(RESULT_TERMS)
        get = lambda k, shape: (np.asarray(d[k], dtype=float).reshape(shape) if d[k] is not None  # noqa: E731
                                else np.full(shape, np.nan))
        return cls(d["key"], d["status"], d["message"], get("reference_peak", (T, 3)), get("model_peak", (R, T, 3)),
                   get("error_peak", (R, T, 3)), get("error_rms", (R, T, 3)), float(d.get("seconds", 0.0)))


@functools.lru_cache(maxsize=16)
def _reference(prm: Params) -> reference.Reference:
    """The reference for a parameter set, built once per process; one thread (the study parallelises cases)."""
    return dataclasses.replace(reference.build(prm), threads=1)


def _stack(terms) -> np.ndarray:
    """(11, N, 3): the specification terms then the total."""
    return np.stack([terms[name] for name in TERM_NAMES] + [terms.total])


def run_case(case: Case) -> CaseResult:
    """Compute one case (pure: the same case gives the same numbers wherever it runs)."""
    t0 = time.perf_counter()
    R, T = len(RUNGS), len(RESULT_TERMS)
    prm = case.make_params()
    traj = case.make_trajectory()
    try:
        ref = _stack(_reference(prm).terms(traj))
        models = np.stack([_stack(paper_model.terms(prm, traj, fix)) for _, fix in RUNGS])  # (R, 11, N, 3)
    except (DeltarodError, ArithmeticError, np.linalg.LinAlgError) as exc:
        nan = np.full((R, T, 3), np.nan)
        status = "unreachable" if isinstance(exc, UnreachableError) else "error"
        message = str(exc) if isinstance(exc, DeltarodError) else f"{type(exc).__name__}: {exc}"
        return CaseResult(case.key, status, message, np.full((T, 3), np.nan), nan, nan, nan, time.perf_counter() - t0)
    err = models - ref[None]
    return CaseResult(case.key, "ok", "", np.abs(ref).max(axis=1), np.abs(models).max(axis=2), np.abs(err).max(axis=2),
                      np.sqrt(np.mean(err * err, axis=2)), time.perf_counter() - t0)


#: The modules whose code makes a case's numbers (what :func:`code_hash` covers).
NUMERIC_MODULES = ("studies", "reference", "paper_model", "kinematics", "trajectories", "params", "terms", "limits",
                   "description", "closed_loop", "rod", "errors")


def _hash_modules() -> str:
    h = hashlib.sha256()
    here = Path(__file__).resolve().parent
    for name in NUMERIC_MODULES:
        path = here / f"{name}.py"
        h.update(name.encode() + b"\0" + (path.read_bytes() if path.exists() else b"") + b"\0")
    return h.hexdigest()[:16]


_CODE_HASH = _hash_modules()  # at import: the code this process runs


def code_hash() -> str:
    """Hash of the modules that make a case's numbers (:data:`NUMERIC_MODULES`) as this process imported them.
    A stored case made by other code is computed again."""
    return _CODE_HASH


def _run_batch(case_dicts: list[dict]) -> list[dict]:
    """Worker task: compute a batch of cases (given as :meth:`Case.to_dict`), return their results as dicts."""
    out = []
    for d in case_dicts:
        with np.errstate(all="ignore"):  # a worker's stderr is the user's terminal: a bad case says so in its status
            res = run_case(Case.from_dict(d)).to_dict()
        res["code"] = code_hash()
        res["worker"] = f"{socket.gethostname()}:{os.getpid()}"
        out.append(res)
    return out


# ============================================================================================ studies
@dataclass(frozen=True)
class Study:
    """A list of cases and what they are a study of. ``coord_names``: the table's coordinate columns;
    ``settings``: (name, value) pairs describing the study (JSON-ready)."""

    kind: str
    coord_names: tuple[str, ...]
    cases: tuple[Case, ...]
    settings: tuple[tuple[str, Any], ...]

    @property
    def setting(self) -> dict[str, Any]:
        return dict(self.settings)

    def to_dict(self) -> dict:
        return {"schema": SCHEMA, "kind": self.kind, "coordinates": list(self.coord_names), "settings": self.setting,
                "cases": [c.key for c in self.cases]}


def _params(spec) -> tuple[Params, str]:
    prm = params_mod.resolve(spec)
    return prm, (str(spec) if not isinstance(spec, Params) else "custom")


def _pairs(prm: Params) -> tuple[tuple[str, Any], ...]:
    return tuple((k, tuple(v) if isinstance(v, list) else v) for k, v in prm.to_dict().items())


def _standard_motion(name: str, prm: Params, centre_z: float | None = None,
                     scale: float | None = None) -> tuple[tuple, tuple[int, ...]]:
    """Way-points and durations (ms) of the standard trajectory ``name`` placed in ``prm``'s workspace."""
    if name not in trajectories.STANDARD_NAMES:
        names = ", ".join(trajectories.STANDARD_NAMES)
        raise DeltarodError(f"trajectory {name!r}: a study runs on a standard trajectory ({names})")
    tr = workspace_mod.resolve(name, prm, centre_z, scale)
    waypoints = (tr.segments[0].start,) + tuple(s.end for s in tr.segments)
    return waypoints, tuple(round(s.duration * 1000) for s in tr.segments)


def workspace(params: "str | Path | Params" = "paper", x=DEFAULT_X, y=DEFAULT_Y, z=DEFAULT_Z,
              width: float = DEFAULT_WIDTH, height: float = DEFAULT_HEIGHT, max_samples: int = limits.MAX_CASES) -> Study:
    """The workspace study: the short gate-shaped move (``width`` m across in x, ``height`` m up; 0.1 s up,
    0.4 s across, 0.1 s down) centred at each point of the grid ``x`` x ``y`` x ``z`` (m; axes as for
    :func:`parse_axis`). Cases are ordered z, then y, then x. A grid of more than ``max_samples`` cases is refused
    (:class:`~deltarod.core.errors.SizeError`) before any is made."""
    prm, pname = _params(params)
    ax, ay, az = parse_axis("x", x), parse_axis("y", y), parse_axis("z", z)
    limits.check_size(f"the workspace study's grid of {ax.count:.6g} x {ay.count:.6g} x {az.count:.6g} points",
                      ax.count * ay.count * az.count, max_samples, "cases", CASE_BYTES)
    for what, v in (("width", width), ("height", height)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise DeltarodError(f"workspace move {what} must be a finite number >= 0 m, got {shown(v)}")
    if not width > 0:
        raise DeltarodError(f"workspace move width must be positive, got {shown(width)} m")
    top = max(az.values) + height
    if not top < 0:
        raise DeltarodError(f"workspace: the platform hangs below the base (z < 0), but z up to {max(az.values):g} m "
                            f"plus the move's height {height:g} m reaches {top:g} m")
    pairs = _pairs(prm)
    w2, h = width / 2, height
    cases = []
    for zz in az.values:
        for yy in ay.values:
            for xx in ax.values:
                wp = ((xx - w2, yy, zz), (xx - w2, yy, zz + h), (xx + w2, yy, zz + h), (xx + w2, yy, zz))
                cases.append(Case("workspace", (("x", xx), ("y", yy), ("z", zz)), pairs, "workspace-gate", wp, MOVE_MS))
    settings = (("params", pname), ("x", ax.text), ("y", ay.text), ("z", az.text), ("x_values", list(ax.values)),
                ("y_values", list(ay.values)), ("z_values", list(az.values)), ("width", float(width)),
                ("height", float(height)), ("durations_ms", list(MOVE_MS)))
    return Study("workspace", ("x", "y", "z"), tuple(cases), settings)


def _factor_list(factors) -> tuple[float, ...]:
    if isinstance(factors, str):
        try:
            factors = [float(f) for f in factors.split(",") if f.strip()]
        except ValueError:
            raise DeltarodError(f"time-scale factors: expected comma-separated numbers (e.g. 0.5,1,2), got {shown(factors)}") from None
    out = []
    for f in factors:
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not math.isfinite(f) or not f > 0:
            raise DeltarodError(f"time-scale factor {shown(f)}: must be a positive number (f > 1 slower, speed = 1/f)")
        out.append(float(f))
    if not out:
        raise DeltarodError("speed study: give at least one time-scale factor")
    if len(set(out)) != len(out):
        raise DeltarodError(f"time-scale factors repeat: {', '.join(f'{f:g}' for f in out)}")
    return tuple(out)


def speed(params: "str | Path | Params" = "paper", trajectory: str = "gate", factors=DEFAULT_FACTORS,
          centre_z: float | None = None, scale: float | None = None, max_samples: int = limits.MAX_CASES) -> Study:
    """The speed study: ``trajectory`` (a standard name, placed in the robot's workspace: ``centre_z``, ``scale``
    as for :func:`deltarod.robots.delta_rod.workspace.place`) at each time-scale factor ``f`` (speed ``1/f``), evaluated at the
    path points of its 1 kHz samples. Every segment must last ``f x duration`` = whole ms."""
    prm, pname = _params(params)
    fs = _factor_list(factors)
    limits.check_size("the speed study", len(fs), max_samples, "cases", CASE_BYTES)
    waypoints, ms = _standard_motion(trajectory, prm, centre_z, scale)
    if all(a == b for a, b in zip(waypoints, waypoints[1:])):
        raise DeltarodError(f"speed study: trajectory {trajectory!r} does not move")
    for f in fs:
        for n in ms:
            if abs(f * n - round(f * n)) > 1e-9 * f * n or round(f * n) < 1:
                raise DeltarodError(
                    f"time-scale factor {f:g} makes the {n} ms segment of {trajectory!r} {f * n:g} ms long: the time law must "
                    f"stay on whole milliseconds (1 kHz), so f x {n} must be a whole number")
    pairs = _pairs(prm)
    cases = tuple(Case("speed", (("time_scale", f), ("speed", 1.0 / f)), pairs, trajectory, waypoints, ms, f) for f in fs)
    for f, case in zip(fs, cases):
        try:
            limits.check_motion(case.make_trajectory())  # speeds and accelerations no motor reaches
        except DeltarodError as exc:
            raise DeltarodError(f"time-scale factor {f:g}: {exc}") from None
    settings = (("params", pname), ("trajectory", trajectory), ("factors", list(fs)), ("durations_ms", list(ms)))
    return Study("speed", ("time_scale", "speed"), cases, settings)


def sweep(params: "str | Path | Params" = "paper", changes: "Sequence[str | Axis] | str" = ("m_p=0:0.4:5",),
          trajectory: str = "gate", centre_z: float | None = None, scale: float | None = None,
          max_samples: int = limits.MAX_CASES) -> Study:
    """The parameter sweep: one or two parameters (``"NAME=START:STOP:COUNT"`` or :class:`Axis` named by a
    Params key) over their grid (the first one outer), on ``trajectory`` placed in the workspace of ``params``
    (the same motion for every value). Every parameter set is validated here, and the motion checked against
    it: an invalid value, or one that cannot follow the motion, raises :class:`DeltarodError` naming it before
    any case runs; a grid of more than ``max_samples`` cases is refused (:class:`~deltarod.core.errors.SizeError`)
    before any is made."""
    prm, pname = _params(params)
    if isinstance(changes, (str, Axis)):
        changes = [changes]
    axes = [parse_param_axis(c) for c in changes]
    if not 1 <= len(axes) <= 2:
        raise DeltarodError(f"sweep: give one or two parameters, got {len(axes)}")
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise DeltarodError(f"sweep: parameter {names[0]!r} given twice")
    limits.check_size("the sweep's grid of " + " x ".join(f"{a.count:.6g} {a.name}" for a in axes) + " values",
                      math.prod(a.count for a in axes), max_samples, "cases", CASE_BYTES)
    waypoints, ms = _standard_motion(trajectory, prm, centre_z, scale)
    motion = trajectories.from_segments(trajectory, waypoints, [n / 1000 for n in ms])
    cases = []
    for combo in itertools.product(*(a.values for a in axes)):
        change = dict(zip(names, combo))
        where = ", ".join(f"{k}={v:g}" for k, v in change.items())
        try:
            p = prm.replace(**change)
        except DeltarodError as exc:
            raise DeltarodError(f"sweep {where}: invalid parameters: {exc}") from None
        try:
            kinematics.check_reach(p, motion.p, motion.t)
        except DeltarodError as exc:
            raise DeltarodError(f"sweep {where}: this robot cannot follow {trajectory!r}: {exc}") from None
        cases.append(Case("sweep", tuple(change.items()), _pairs(p), trajectory, waypoints, ms))
    settings = (("params", pname), ("trajectory", trajectory), ("parameters", [[a.name, a.text] for a in axes]),
                ("values", {a.name: list(a.values) for a in axes}), ("durations_ms", list(ms)))
    return Study("sweep", tuple(names), tuple(cases), settings)


# ============================================================================================ the table
@dataclass(frozen=True)
class Table:
    """A tidy table: ``columns`` maps a column name to a (rows,) numpy array (float64, int64 for ``leg``,
    object arrays of str). Columns in order: ``case``, ``kind``, the study's coordinates, ``status``,
    ``message``, ``rung``, ``term``, ``leg``, ``reference_peak``, ``model_peak``, ``error_peak``, ``error_rms``
    (N·m)."""

    columns: Mapping[str, np.ndarray]

    def __len__(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    @property
    def names(self) -> list[str]:
        return list(self.columns)

    def where(self, **equal) -> "Table":
        """Rows whose columns equal the given values, e.g. ``table.where(rung="paper", term="total")``."""
        mask = np.ones(len(self), dtype=bool)
        for k, v in equal.items():
            mask &= self.columns[k] == v
        return Table({k: c[mask] for k, c in self.columns.items()})

    def equals(self, other: "Table") -> bool:
        """Same columns, same values (NaN equal to NaN)."""
        if self.names != other.names or len(self) != len(other):
            return False
        for k in self.names:
            a, b = self.columns[k], other.columns[k]
            if a.dtype.kind == "f":
                if not np.array_equal(a, b, equal_nan=True):
                    return False
            elif not np.array_equal(a, b):
                return False
        return True

    def to_pandas(self):
        """A pandas DataFrame (pandas needed)."""
        pd = optional.require("pandas", "a study table as a DataFrame")
        return pd.DataFrame(dict(self.columns))

    def write(self, path_without_suffix: str | Path) -> Path:
        """Write ``<path>.parquet`` if pyarrow is importable, else ``<path>.csv`` (17 significant digits); atomic."""
        base = Path(path_without_suffix)
        pa, pq = optional.available("pyarrow"), optional.available("pyarrow.parquet")
        if pa is None or pq is None:
            path = base.with_suffix(".csv")
            with files.atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(self.names)
                cols = [c.tolist() for c in self.columns.values()]
                fmt = [(lambda v: "%.17g" % v) if c.dtype.kind == "f" else str for c in self.columns.values()]
                for row in zip(*cols):
                    w.writerow([f(v) for f, v in zip(fmt, row)])
            return path
        path = base.with_suffix(".parquet")
        arrays = {k: (pa.array(c.tolist(), type=pa.string()) if c.dtype.kind == "O" else pa.array(c))
                  for k, c in self.columns.items()}
        with files.atomic_path(path) as tmp:
            pq.write_table(pa.table(arrays), tmp)
        return path


def read_table(path: str | Path) -> Table:
    """Read a study table written by :meth:`Table.write` (``.parquet`` or ``.csv``)."""
    path = Path(path)
    if not path.exists():
        raise DeltarodError(f"no study table at {path}")
    if path.suffix == ".parquet":
        pq = optional.require("pyarrow.parquet", f"reading the study table {path}")
        t = pq.read_table(path)
        cols = {}
        for name in t.column_names:
            c = t.column(name)
            cols[name] = (np.array(c.to_pylist(), dtype=object) if str(c.type) == "string" else c.to_numpy())
        return Table(cols)
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    cols = {}
    text = {"case", "kind", "status", "message", "rung", "term"}
    for j, name in enumerate(header):
        vals = [r[j] for r in body]
        if name in text:
            cols[name] = np.array(vals, dtype=object)
        elif name == "leg":
            cols[name] = np.array([int(v) for v in vals], dtype=np.int64)
        else:
            cols[name] = np.array([float(v) for v in vals], dtype=float)
    return Table(cols)


@dataclass(frozen=True)
class Collected:
    """A study's results in array form (what the table, figures and summary are made from). ``status``,
    ``message`` (C,); ``coords`` {name: (C,)}; ``reference_peak`` (C, 11, 3); ``model_peak``, ``error_peak``,
    ``error_rms`` (C, 6, 11, 3), N·m."""

    study: Study
    status: np.ndarray
    message: np.ndarray
    coords: Mapping[str, np.ndarray]
    reference_peak: np.ndarray
    model_peak: np.ndarray
    error_peak: np.ndarray
    error_rms: np.ndarray

    def table(self) -> Table:
        C, R, T, L = self.model_peak.shape
        per = R * T * L
        cols: dict[str, np.ndarray] = {
            "case": np.repeat(np.array([c.key for c in self.study.cases], dtype=object), per),
            "kind": np.repeat(np.array([self.study.kind] * C, dtype=object), per)}
        for name in self.study.coord_names:
            cols[name] = np.repeat(self.coords[name], per)
        cols["status"] = np.repeat(self.status, per)
        cols["message"] = np.repeat(self.message, per)
        cols["rung"] = np.tile(np.repeat(np.array(RUNG_LABELS, dtype=object), T * L), C)
        cols["term"] = np.tile(np.repeat(np.array(RESULT_TERMS, dtype=object), L), C * R)
        cols["leg"] = np.tile(np.arange(1, L + 1, dtype=np.int64), C * R * T)
        cols["reference_peak"] = np.broadcast_to(self.reference_peak[:, None], self.model_peak.shape).ravel().copy()
        cols["model_peak"] = self.model_peak.ravel().copy()
        cols["error_peak"] = self.error_peak.ravel().copy()
        cols["error_rms"] = self.error_rms.ravel().copy()
        return Table(cols)

    # per-case headline numbers ---------------------------------------------------------------------------
    def paper_error(self) -> tuple[np.ndarray, np.ndarray]:
        """The paper model's largest total-torque error over the legs (C,) N·m (NaN unless ok), and its leg (C,)
        (0-based; 0 where not ok)."""
        e = self.error_peak[:, 0, -1, :]
        ok = np.isfinite(e).all(axis=1)
        leg = np.where(ok, np.argmax(np.where(np.isfinite(e), e, -1.0), axis=1), 0)
        return np.where(ok, e.max(axis=1, initial=-np.inf, where=np.isfinite(e)), np.nan), leg

    def reductions(self) -> np.ndarray:
        """How much of the paper's error on its worst leg each switch alone removes (C, 4) N·m (NaN unless ok)."""
        base, leg = self.paper_error()
        C = len(base)
        idx = np.arange(C)
        single = self.error_peak[idx, 1:1 + len(paper_model.SWITCHES), -1, leg]  # (C, 4)
        return base[:, None] - single

    def main_cause(self) -> np.ndarray:
        """Index into :data:`paper_model.SWITCHES` of the switch that removes most of the paper's error (C,), -1
        where not ok."""
        red = self.reductions()
        ok = np.isfinite(red).all(axis=1)
        return np.where(ok, np.argmax(np.where(ok[:, None], red, 0.0), axis=1), -1)


def _case_path(out: Path, key: str) -> Path:
    return out / "cases" / f"{key}.json"


def _read_case_file(path: Path) -> dict | None:
    """A stored JSON object, or None when the file is missing, unreadable, not JSON or not a JSON object."""
    try:
        d = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    return d if isinstance(d, dict) else None


def _stored_result(d: dict | None, key: str) -> "CaseResult | None":
    """The result of a stored case file, or None if it is not a whole case of this code's shape (stale or
    corrupt: it is computed again)."""
    if d is None or d.get("key") != key or d.get("status") not in STATUSES:
        return None
    try:
        return CaseResult.from_dict(d)
    except (KeyError, TypeError, ValueError, AttributeError):
        return None


def collect(study: Study, out: str | Path) -> Collected:
    """Read every case of ``study`` from ``OUT/cases`` (all must be stored)."""
    out = Path(out)
    R, T = len(RUNGS), len(RESULT_TERMS)
    C = len(study.cases)
    status = np.empty(C, dtype=object)
    message = np.empty(C, dtype=object)
    refp = np.empty((C, T, 3))
    mp, ep, er = (np.empty((C, R, T, 3)) for _ in range(3))
    cache: dict[str, CaseResult] = {}
    for i, case in enumerate(study.cases):
        if case.key not in cache:
            path = _case_path(out, case.key)
            d = _read_case_file(path)
            if d is None:
                raise DeltarodError(f"case {case.key} of the study is not stored in {out / 'cases'} (run the study first)")
            r = _stored_result(d, case.key)
            if r is None:
                raise DeltarodError(f"{path}: not a case file of this study's shape (stale or corrupt: run the study again "
                                    "to compute it anew)")
            cache[case.key] = r
        r = cache[case.key]
        status[i], message[i] = r.status, r.message
        refp[i], mp[i], ep[i], er[i] = r.reference_peak, r.model_peak, r.error_peak, r.error_rms
    coords = {name: np.array([c.coordinates[name] for c in study.cases], dtype=float) for name in study.coord_names}
    return Collected(study, status, message, coords, refp, mp, ep, er)


# ============================================================================================ running
@contextlib.contextmanager
def open_executor(kind: str = "process", workers: int | None = None, scheduler: str | None = None) -> Iterator[cf.Executor]:
    """An executor for :func:`run`: ``process`` (a local process pool, every core by default, or ``workers``), or
    ``dask`` (Dask's distributed scheduler at ``scheduler``, e.g. ``tcp://host:8786``; without an address a
    local Dask cluster of ``workers`` processes). Dask is optional: ``pip install 'deltarod[distributed]'``."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise DeltarodError(f"workers must be a whole number >= 1, got {shown(workers)}")
    if kind == "process":
        if scheduler:
            raise DeltarodError("a scheduler address is for the dask executor (--executor dask)")
        ex = process_pool(workers)
        try:
            yield ex
        finally:
            ex.shutdown(wait=True, cancel_futures=True)
        return
    if kind != "dask":
        raise DeltarodError(f"unknown executor {kind!r}; expected process or dask")
    distributed = optional.require("dask.distributed", "the dask executor (Dask's distributed scheduler)")
    Client, LocalCluster = distributed.Client, distributed.LocalCluster
    with contextlib.ExitStack() as stack:
        if scheduler:
            try:
                client = stack.enter_context(Client(scheduler, timeout="20s"))
            except (OSError, TimeoutError) as exc:
                raise DeltarodError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        else:
            cluster = stack.enter_context(LocalCluster(n_workers=workers or _cores(), threads_per_worker=1,
                                                       processes=True, dashboard_address=None))
            client = stack.enter_context(Client(cluster))
        yield client.get_executor()


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def process_pool(workers: int | None = None) -> cf.ProcessPoolExecutor:
    """A local process pool of ``workers`` processes (default: every core). Workers start from a fork server
    that has imported deltarod once (not from a fork of a process that may hold OpenMP threads)."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise DeltarodError(f"workers must be a whole number >= 1, got {shown(workers)}")
    with _environ(_ONE_THREAD):  # inherited by the fork server, hence by every worker
        try:
            ctx = mp.get_context("forkserver")
            ctx.set_forkserver_preload(["deltarod.analysis.studies"])
            forkserver.ensure_running()
        except ValueError:  # pragma: no cover - no fork server on this platform
            ctx = mp.get_context("spawn")
        return cf.ProcessPoolExecutor(max_workers=workers or _cores(), mp_context=ctx)


#: One BLAS / OpenMP thread per worker process: the study runs one case per core already, and a second
#: thread per process (numpy's OpenBLAS spins) made a 2-core run four times slower.
_ONE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@contextlib.contextmanager
def _environ(values: Mapping[str, str]) -> Iterator[None]:
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _executor_size(ex: cf.Executor) -> int:
    n = getattr(ex, "_max_workers", None)
    if n:
        return int(n)
    client = getattr(ex, "_client", None)
    if client is not None:
        with contextlib.suppress(Exception):
            return max(1, sum(client.nthreads().values()))
    return _cores()


@dataclass(frozen=True)
class StudyResult:
    """What :func:`run` did: the ``table`` (and its ``table_path``), ``computed`` / ``reused`` case counts,
    ``status_counts``, the ``figures`` and ``summary`` paths, the ``headline`` sentence and ``seconds`` of wall
    time."""

    out: Path
    table: Table
    table_path: Path
    computed: int
    reused: int
    status_counts: Mapping[str, int]
    figures: tuple[Path, ...]
    summary: Path
    headline: str
    seconds: float


def pending(study: Study, out: str | Path) -> list[Case]:
    """The study's cases not yet stored in ``OUT/cases`` by this code (each key once, in study order)."""
    out = Path(out)
    todo, seen = [], set()
    code = code_hash()
    for case in study.cases:
        if case.key in seen:
            continue
        seen.add(case.key)
        d = _read_case_file(_case_path(out, case.key))
        if d is None or d.get("code") != code or _stored_result(d, case.key) is None:
            todo.append(case)
    return todo


def _store(out: Path, case: Case, res: dict, run_id: str) -> None:
    """Write one finished case atomically; ``compute_count`` counts how often this case file was written."""
    path = _case_path(out, case.key)
    old = _read_case_file(path) if path.exists() else None
    previous = old.get("compute_count", 0) if old else 0
    count = (previous if isinstance(previous, int) and not isinstance(previous, bool) and previous >= 0 else 0) + 1
    doc = {"schema": CASE_SCHEMA, **res, "case": case.to_dict(), "compute_count": count, "run_id": run_id,
           "computed_at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="microseconds")}
    files.write_cached(path, json.dumps(doc) + "\n")


def run(study: Study, out: str | Path, executor: cf.Executor | None = None, *, workers: int | None = None,
        batch: int | None = None, progress: bool = True, figures: bool = True) -> StudyResult:
    """Run ``study`` into directory ``out``: compute the cases not stored yet (on ``executor``, or on a local
    process pool of ``workers`` processes, default every core), ``batch`` cases per task (default: enough tasks
    to keep every worker busy, at most 8 cases each), storing each as it finishes; then write the table, the
    figures and ``summary.md``. A tqdm bar on stderr shows cases done and the rate unless ``progress`` is false."""
    t_start = time.perf_counter()
    out = Path(out)
    files.claim_dir(out, "cases")  # refuses a folder of foreign files; cases/ is deltarod's cache, kept across runs
    files.remove_stale_temporaries(out / "cases")  # left by a run killed while writing
    todo = pending(study, out)
    n_unique = len({c.key for c in study.cases})
    reused = n_unique - len(todo)
    run_id = uuid.uuid4().hex[:12]
    code = code_hash()
    foreign = 0
    if todo:
        own = executor is None
        ex = process_pool(workers) if own else executor
        size = _executor_size(ex)
        if batch is None:
            batch = max(1, min(8, len(todo) // (4 * size)))
        if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
            raise DeltarodError(f"batch must be a whole number >= 1, got {shown(batch)}")
        by_key = {c.key: c for c in todo}
        chunks = [todo[i:i + batch] for i in range(0, len(todo), batch)]
        bar = tqdm(total=n_unique, initial=reused, desc=f"{study.kind} study", unit="case", disable=not progress,
                   file=sys.stderr, smoothing=0.05, dynamic_ncols=True)
        futures: list[cf.Future] = []
        try:
            futures = [ex.submit(_run_batch, [c.to_dict() for c in chunk]) for chunk in chunks]
            for fut in cf.as_completed(futures):
                try:
                    results = fut.result()
                except cf.process.BrokenProcessPool as exc:
                    raise DeltarodError(f"a worker process died ({exc}); the finished cases are stored in {out / 'cases'}: "
                                        "run the study again to resume") from None
                for res in results:
                    if res.get("code") != code:
                        foreign += 1
                    _store(out, by_key[res["key"]], res, run_id)
                bar.update(len(results))
        finally:
            bar.close()
            for f in futures:
                f.cancel()
            if own:
                ex.shutdown(wait=True, cancel_futures=True)
    if foreign:
        warnings.warn(f"{foreign} case(s) were computed by workers running other deltarod code than this process; "
                      "they will be computed again on the next run", stacklevel=2)
    col = collect(study, out)
    table = col.table()
    headline = _headline(col)
    with files.atomic_dir(out, keep=("cases",)) as tmp:  # the study's outputs: all of them, replacing the earlier ones
        files.write_text_atomic(tmp / "study.json", json.dumps(study.to_dict(), indent=1) + "\n")
        table_path = table.write(tmp / "results")
        figs = tuple(write_figures(col, tmp / "figures")) if figures else ()
        summary = write_summary(col, tmp / "summary.md", figs, table_path)
    final = lambda p: out / p.relative_to(tmp)  # noqa: E731
    counts = {s: int(np.sum(col.status == s)) for s in STATUSES}
    return StudyResult(out, table, final(table_path), len(todo), reused, counts, tuple(final(p) for p in figs),
                       final(summary), headline, time.perf_counter() - t_start)


# ============================================================================================ figures
_SWITCH_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


def _grid(values: Sequence[float]) -> tuple[np.ndarray, float]:
    v = np.asarray(values, dtype=float)
    step = float(np.min(np.diff(v))) if len(v) > 1 else 0.05
    return v, step


def _extent(xs, ys):
    (x, dx), (y, dy) = _grid(xs), _grid(ys)
    return [x[0] - dx / 2, x[-1] + dx / 2, y[0] - dy / 2, y[-1] + dy / 2], dx, dy


def _map_pair(fig, axs, xs, ys, err, cause, bad, xlabel, ylabel, vmax, worst=None):
    """Two panels: the paper model's peak error (N·m) and the switch that removes most of it; ``bad`` cells
    (not ok) hatched."""
    extent, dx, dy = _extent(xs, ys)
    cmap = plt.get_cmap("viridis").with_extremes(bad="white")
    im = axs[0].imshow(np.ma.masked_invalid(err), origin="lower", extent=extent, cmap=cmap, vmin=0, vmax=vmax,
                       aspect="auto", interpolation="nearest")
    fig.colorbar(im, ax=axs[0], label="paper model: max |τ − τ_ref| (N·m)")
    ccmap = ListedColormap(_SWITCH_COLORS).with_extremes(bad="white")
    axs[1].imshow(np.ma.masked_less(cause.astype(float), 0), origin="lower", extent=extent, cmap=ccmap, vmin=-0.5,
                  vmax=len(_SWITCH_COLORS) - 0.5, aspect="auto", interpolation="nearest")
    handles = [Patch(color=c, label=s) for c, s in zip(_SWITCH_COLORS, paper_model.SWITCHES)]
    if bad.any():
        handles.append(Patch(facecolor="white", edgecolor="0.3", hatch="xx", label="unreachable"))
    axs[1].legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    for ax in axs:
        for j, i in zip(*np.nonzero(bad)):
            ax.add_patch(Rectangle((xs[i] - dx / 2, ys[j] - dy / 2), dx, dy, fill=False, hatch="xx",
                                   edgecolor="0.35", lw=0))
        if worst is not None:
            ax.plot(*worst, marker="*", color="red", markersize=12, markeredgecolor="k")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
    axs[0].set_title("paper model's largest error (worst leg)")
    axs[1].set_title("switch that removes most of it")


def write_figures(col: Collected, fig_dir: str | Path) -> list[Path]:
    """The study's figures as PNG into ``fig_dir``: workspace maps per z level, speed curves, sweep curves or
    maps. Returns the paths."""
    fig_dir = Path(fig_dir)
    st = col.study
    paths: list[Path] = []
    err, _ = col.paper_error()
    cause = col.main_cause()
    ok = col.status == "ok"
    if st.kind == "workspace" or (st.kind == "sweep" and len(st.coord_names) == 2):
        if st.kind == "workspace":
            xn, yn, xs, ys = "x", "y", st.setting["x_values"], st.setting["y_values"]
            levels = [("z", z) for z in st.setting["z_values"]]
        else:
            (xn, yn), vals = st.coord_names, st.setting["values"]
            xs, ys = vals[st.coord_names[0]], vals[st.coord_names[1]]
            levels = [(None, None)]
        vmax = float(np.nanmax(err)) if ok.any() else 1.0
        ix = {v: i for i, v in enumerate(xs)}
        iy = {v: j for j, v in enumerate(ys)}
        for lname, lval in levels:
            sel = np.ones(len(st.cases), dtype=bool) if lname is None else col.coords[lname] == lval
            E = np.full((len(ys), len(xs)), np.nan)
            K = np.full((len(ys), len(xs)), -1)
            B = np.zeros((len(ys), len(xs)), dtype=bool)
            for c in np.flatnonzero(sel):
                i, j = ix[col.coords[xn][c]], iy[col.coords[yn][c]]
                E[j, i], K[j, i], B[j, i] = err[c], cause[c], not ok[c]
            worst = None
            if np.isfinite(E).any():
                j, i = np.unravel_index(np.nanargmax(E), E.shape)
                worst = (xs[i], ys[j])
            fig, axs = plt.subplots(1, 2, figsize=(12, 4.8), constrained_layout=True)
            unit = lambda n: " (m)" if n in ("x", "y", "z") else f" ({params_mod.UNITS[n]})"  # noqa: E731
            _map_pair(fig, axs, list(xs), list(ys), E, K, B, xn + unit(xn), yn + unit(yn), vmax, worst)
            if st.kind == "workspace":
                fig.suptitle(f"Workspace, z = {lval:.3f} m: {st.setting['width']:g} m × {st.setting['height']:g} m gate "
                             f"centred at each point, params {st.setting['params']}")
                name = f"workspace_z{lval:+.3f}.png"
            else:
                fig.suptitle(f"Sweep of {xn} and {yn} on {st.setting['trajectory']}, params {st.setting['params']}")
                name = "sweep.png"
            save(fig, fig_dir / name)
            paths.append(fig_dir / name)
    elif st.kind == "speed":
        s = col.coords["speed"]
        order = np.argsort(s)
        s = s[order]
        fig, axs = plt.subplots(1, 2, figsize=(12, 4.6), constrained_layout=True)
        ax = axs[0]
        E = col.error_peak[order][:, 0].max(axis=2)  # (C, 11): paper rung, worst leg
        scale = np.nanmax(E[:, -1]) if np.isfinite(E).any() else 1.0
        for t, name in enumerate(RESULT_TERMS):
            y = E[:, t]
            if np.all(np.isfinite(y)) and y.max() > 1e-9 * scale:
                ax.loglog(s, y, "o-" if name != "total" else "k-", lw=2 if name == "total" else 1.2, label=name)
        if ok.any() and len(s) > 1:
            s1 = 1.0 if np.any(np.isclose(s, 1.0)) else float(s[len(s) // 2])
            ref_y = np.nanmax(E[np.argmin(np.abs(s - s1)), :-1])
            ax.loglog(s, 1.6 * ref_y * (s / s1) ** 2, "k:", label="slope 2 guide (∝ speed²)")  # offset: not on a curve
        ax.set_xlabel("speed (1 / time scale)")
        ax.set_ylabel("max |error| over legs (N·m)")
        ax.set_title("paper model: error per term")
        ax.legend(fontsize=7)
        ax = axs[1]
        for r, label in enumerate(RUNG_LABELS[:-1]):  # "all four" is round-off: in the title
            y = col.error_peak[order][:, r, -1].max(axis=1)
            if np.all(np.isfinite(y)):
                ax.loglog(s, np.maximum(y, 1e-16), "o-", label=label)
        ax.set_xlabel("speed (1 / time scale)")
        ax.set_ylabel("max |τ − τ_ref| over legs (N·m)")
        ax.set_title(f"total torque error per rung (all four: ≤ {_fmt(_all_four_max(col))} N·m)")
        ax.legend(fontsize=7)
        for ax in axs:
            ax.grid(alpha=0.3, which="both")
        fig.suptitle(f"Speed: {st.setting['trajectory']} time-scaled, params {st.setting['params']}")
        save(fig, fig_dir / "speed.png")
        paths.append(fig_dir / "speed.png")
    else:  # one-parameter sweep
        name = st.coord_names[0]
        v = col.coords[name]
        fig, ax = plt.subplots(figsize=(8, 4.6), constrained_layout=True)
        for r, label in enumerate(RUNG_LABELS[:-1]):  # "all four" is round-off: in the legend's title
            ax.plot(v, col.error_peak[:, r, -1].max(axis=1), "o-", label=label)
        for c in np.flatnonzero(~ok):
            ax.axvline(v[c], color="0.6", ls="--", lw=0.8)
        ax.set_ylim(bottom=0)
        ax.set_xlabel(f"{name} ({params_mod.UNITS[name]})")
        ax.set_ylabel("max |τ − τ_ref| over legs (N·m)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, title=f"all four: ≤ {_fmt(_all_four_max(col))} N·m", title_fontsize=8)
        ax.set_title(f"Sweep of {name} on {st.setting['trajectory']}, params {st.setting['params']}"
                     + (" (dashed: not ok)" if (~ok).any() else ""))
        save(fig, fig_dir / "sweep.png")
        paths.append(fig_dir / "sweep.png")
    return paths


# ============================================================================================ summary
def _all_four_max(col: Collected) -> float:
    """Largest total-torque error with all four switches over the ok cases (N·m; NaN if none): round-off."""
    e = col.error_peak[col.status == "ok"][:, -1, -1]
    return float(e.max()) if e.size else float("nan")


def _fmt(x: float) -> str:
    if not np.isfinite(x):
        return "–"
    return f"{x:.3g}" if (x == 0 or 1e-3 <= abs(x) < 1e4) else f"{x:.2e}"


def _where(col: Collected, c: int) -> str:
    return ", ".join(f"{n} = {col.coords[n][c]:.4g}" for n in col.study.coord_names)


def _headline(col: Collected) -> str:
    """One sentence: where the paper model is worst and which switch explains it."""
    err, leg = col.paper_error()
    ok = col.status == "ok"
    if not ok.any():
        return f"No case of the {col.study.kind} study could be computed (every case is {', '.join(sorted(set(col.status)))})."
    c = int(np.nanargmax(err))
    red = col.reductions()[c]
    first, second = np.argsort(-red)[:2]
    rel = err[c] / col.reference_peak[c, -1, leg[c]] if col.reference_peak[c, -1, leg[c]] > 0 else np.nan
    where = "at " + _where(col, c) + (" m" if col.study.kind == "workspace" else "")
    return (f"The paper model is worst {where}: {_fmt(err[c])} N·m on leg {leg[c] + 1} ({100 * rel:.1f} % of that leg's peak "
            f"torque); the switch that explains it is `{paper_model.SWITCHES[first]}` (alone it removes {_fmt(red[first])} N·m; "
            f"next `{paper_model.SWITCHES[second]}`, {_fmt(red[second])} N·m).")


def write_summary(col: Collected, path: str | Path, figures: Sequence[Path] = (), table_path: Path | None = None) -> Path:
    """``summary.md``: the headline, the main causes, and a table per kind."""
    path = Path(path)
    st = col.study
    err, leg = col.paper_error()
    cause = col.main_cause()
    ok = col.status == "ok"
    n = len(st.cases)
    settings = ", ".join(f"{k} = {v}" for k, v in st.setting.items() if not k.endswith("_values") and k != "values")
    md = [f"# deltarod {st.kind} study", "", f"{n} cases ({settings}); {int(ok.sum())} ok, "
          f"{int(np.sum(col.status == 'unreachable'))} unreachable, {int(np.sum(col.status == 'error'))} error.", "",
          "**" + _headline(col) + "**", ""]
    if ok.any():
        counts = {s: int(np.sum(cause[ok] == k)) for k, s in enumerate(paper_model.SWITCHES)}
        md += ["Main cause of the paper model's error (the switch that alone removes most of it, on the worst leg), "
               "by number of cases: " + ", ".join(f"`{s}` {k}" for s, k in counts.items() if k) + ".", ""]
        allfour = _all_four_max(col)
        md += [f"With all four switches the model meets the reference to {allfour:.1e} N·m in every case "
               "(the ladder is complete).", ""]
    if st.kind == "workspace":
        md += ["## Worst point per z level", "", "| z (m) | worst x, y (m) | paper max error (N·m) | leg | main cause | "
               "unreachable points |", "|---|---|---|---|---|---|"]
        for z in st.setting["z_values"]:
            sel = col.coords["z"] == z
            bad = int(np.sum(sel & ~ok))
            good = np.flatnonzero(sel & ok)
            if good.size:
                c = good[np.argmax(err[good])]
                md.append(f"| {z:.3f} | {col.coords['x'][c]:.3f}, {col.coords['y'][c]:.3f} | {_fmt(err[c])} | {leg[c] + 1} | "
                          f"`{paper_model.SWITCHES[cause[c]]}` | {bad} |")
            else:
                md.append(f"| {z:.3f} | – | – | – | – | {bad} |")
    else:
        names = st.coord_names
        md += ["## Cases", "", "| " + " | ".join(names) + " | status | paper max error (N·m) | leg | main cause | "
               + " | ".join(RUNG_LABELS[1:]) + " |", "|" + "---|" * (len(names) + 4 + len(RUNG_LABELS) - 1)]
        for c in range(n):
            rungs = [_fmt(float(col.error_peak[c, r, -1].max())) for r in range(1, len(RUNGS))]
            who = f"{leg[c] + 1} | `{paper_model.SWITCHES[cause[c]]}`" if ok[c] else "– | –"
            md.append("| " + " | ".join(f"{col.coords[k][c]:.4g}" for k in names) + f" | {col.status[c]} | {_fmt(err[c])} | "
                      + who + " | " + " | ".join(rungs) + " |")
        if st.kind == "speed" and ok.sum() >= 2:
            s = col.coords["speed"][ok]
            E = col.error_peak[ok][:, 0].max(axis=2)  # (C_ok, 11)
            lo, hi = int(np.argmin(s)), int(np.argmax(s))
            md += ["", "## How each term's error grows with speed (paper model, worst leg)", "",
                   f"Slope of log(error) against log(speed) between speeds {s[lo]:.3g} and {s[hi]:.3g}: gravity parts stay "
                   "(slope 0), inertial parts grow with the square of speed (slope 2).", "",
                   "| term | error at slowest (N·m) | error at fastest (N·m) | slope |", "|---|---|---|---|"]
            scale = float(np.max(E[:, -1]))
            for t, name in enumerate(RESULT_TERMS):
                a, b = E[lo, t], E[hi, t]
                slope = (math.log(b / a) / math.log(s[hi] / s[lo])) if a > 1e-9 * scale and b > 1e-9 * scale else float("nan")
                md.append(f"| {name} | {_fmt(a)} | {_fmt(b)} | {'–' if not np.isfinite(slope) else f'{slope:.3f}'} |")
    bad = np.flatnonzero(~ok)
    if bad.size:
        md += ["", "## Cases not computed", "", "| " + " | ".join(st.coord_names) + " | status | message |",
               "|" + "---|" * (len(st.coord_names) + 2)]
        for c in bad[:50]:
            where = " | ".join(f"{col.coords[k][c]:.4g}" for k in st.coord_names)
            md.append(f"| {where} | {col.status[c]} | {col.message[c]} |")
        if bad.size > 50:
            md.append(f"| … {bad.size - 50} more in the table | | |")
    if figures:
        md += ["", "## Figures", ""] + [f"![{p.stem}](figures/{p.name})" for p in figures]
    if table_path is not None:
        md += ["", f"All numbers: `{table_path.name}` (a row per case, rung, term and leg; see docs/studies.md)."]
    files.write_text_atomic(path, "\n".join(md) + "\n")
    return path


def load_study(out: str | Path) -> dict:
    """The ``study.json`` of a study directory (kind, coordinates, settings, case keys)."""
    d = _read_case_file(Path(out) / "study.json")
    if d is None:
        raise DeltarodError(f"no study.json in {out}")
    return d


def stored_cases(out: str | Path) -> Iterable[dict]:
    """Every stored case file of a study directory, as dicts (``case``, ``status``, results, ``compute_count``,
    ``run_id``, ``computed_at``, ``code``, ``worker``, ``seconds``)."""
    for p in sorted((Path(out) / "cases").glob("*.json")):
        d = _read_case_file(p)
        if d is not None:
            yield d
