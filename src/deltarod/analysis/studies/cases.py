"""A study's unit of work: a :class:`Case` (frozen, JSON-serialisable, ``key`` = hash of its JSON), its computation
(:func:`run_case`: the reference's torque terms and the paper model's at every rung of the ladder) and its
:class:`CaseResult`, and the hash of the code that makes a case's numbers."""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
import socket
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...core import params as params_mod
from ...core import trajectories
from ...core.errors import DeltarodError, UnreachableError
from ...core.params import Params
from ...core.terms import TERM_NAMES
from ...core.trajectories import Segment, Trajectory
from ...models import paper_model, reference
from ..compare import ladder_rungs

CASE_SCHEMA = "deltarod-study-case/1"
#: The result's terms: the specification's ten, then their sum.
RESULT_TERMS = TERM_NAMES + ("total",)
#: (label, switches) of the ladder, in order: paper, +rod-inertia, +rod-metric, +platform-mass, +exact-bars, all four.
RUNGS: tuple[tuple[str, frozenset[str]], ...] = tuple(ladder_rungs())
RUNG_LABELS = tuple(label for label, _ in RUNGS)
STATUSES = ("ok", "unreachable", "error")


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
        return {
            "schema": CASE_SCHEMA,
            "kind": self.kind,
            "coords": [[k, v] for k, v in self.coords],
            "params": {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.params},
            "trajectory": {
                "name": self.trajectory,
                "waypoints": [list(w) for w in self.waypoints],
                "durations_ms": list(self.durations_ms),
                "time_scale": self.time_scale,
            },
        }

    @classmethod
    def from_dict(cls, d: Mapping) -> Case:
        if d.get("schema") != CASE_SCHEMA:
            raise DeltarodError(f"not a study case of schema {CASE_SCHEMA}: {d.get('schema')!r}")
        tr = d["trajectory"]
        return cls(
            str(d["kind"]),
            tuple((str(k), float(v)) for k, v in d["coords"]),
            tuple((k, tuple(v) if isinstance(v, list) else v) for k, v in d["params"].items()),
            str(tr["name"]),
            tuple((float(x), float(y), float(z)) for x, y, z in tr["waypoints"]),
            tuple(int(n) for n in tr["durations_ms"]),
            float(tr["time_scale"]),
        )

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
        return {
            "key": self.key,
            "status": self.status,
            "message": self.message,
            "seconds": self.seconds,
            "rungs": list(RUNG_LABELS),
            "terms": list(RESULT_TERMS),
            "reference_peak": arr(self.reference_peak),
            "model_peak": arr(self.model_peak),
            "error_peak": arr(self.error_peak),
            "error_rms": arr(self.error_rms),
        }

    @classmethod
    def from_dict(cls, d: Mapping) -> CaseResult:
        if list(d["rungs"]) != list(RUNG_LABELS) or list(d["terms"]) != list(RESULT_TERMS):
            raise DeltarodError(f"case {d.get('key')}: stored with other rungs or terms")
        R, T = len(RUNGS), len(RESULT_TERMS)
        get = lambda k, shape: (
            np.asarray(d[k], dtype=float).reshape(shape)
            if d[k] is not None  # noqa: E731
            else np.full(shape, np.nan)
        )
        return cls(
            d["key"],
            d["status"],
            d["message"],
            get("reference_peak", (T, 3)),
            get("model_peak", (R, T, 3)),
            get("error_peak", (R, T, 3)),
            get("error_rms", (R, T, 3)),
            float(d.get("seconds", 0.0)),
        )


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
    return CaseResult(
        case.key,
        "ok",
        "",
        np.abs(ref).max(axis=1),
        np.abs(models).max(axis=2),
        np.abs(err).max(axis=2),
        np.sqrt(np.mean(err * err, axis=2)),
        time.perf_counter() - t0,
    )


#: The modules whose code makes a case's numbers (what :func:`code_hash` covers).
NUMERIC_MODULES = (
    "deltarod.analysis.studies.cases",
    "deltarod.analysis.compare",
    "deltarod.models.reference",
    "deltarod.models.paper_model",
    "deltarod.models.closed_loop",
    "deltarod.robots.delta_rod.kinematics",
    "deltarod.robots.delta_rod.description",
    "deltarod.robots.delta_rod.rod",
    "deltarod.core.trajectories",
    "deltarod.core.params",
    "deltarod.core.terms",
    "deltarod.core.limits",
    "deltarod.core.errors",
)


def module_file(name: str) -> Path:
    """The source file of a module of deltarod (``deltarod.core.errors`` -> ``.../deltarod/core/errors.py``)."""
    path = Path(__file__).resolve().parents[2].joinpath(*name.split(".")[1:])
    return path / "__init__.py" if path.is_dir() else path.with_suffix(".py")


def _hash_modules() -> str:
    h = hashlib.sha256()
    for name in NUMERIC_MODULES:
        h.update(name.encode() + b"\0" + module_file(name).read_bytes() + b"\0")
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
