"""Where a study's cases are kept: one file per finished case, ``OUT/cases/<key>.json``, written atomically as it
comes back; which cases are still to compute; and every stored case read back as arrays (:class:`Collected`)."""

from __future__ import annotations

import datetime as _dt
import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...core import files
from ...core.errors import DeltarodError
from ...models import paper_model
from .cases import CASE_SCHEMA, RESULT_TERMS, RUNG_LABELS, RUNGS, STATUSES, Case, CaseResult, code_hash
from .kinds import Study
from .table import Table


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
            "kind": np.repeat(np.array([self.study.kind] * C, dtype=object), per),
        }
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
        single = self.error_peak[idx, 1 : 1 + len(paper_model.SWITCHES), -1, leg]  # (C, 4)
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


def _stored_result(d: dict | None, key: str) -> CaseResult | None:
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
                raise DeltarodError(
                    f"{path}: not a case file of this study's shape (stale or corrupt: run the study again to compute it anew)"
                )
            cache[case.key] = r
        r = cache[case.key]
        status[i], message[i] = r.status, r.message
        refp[i], mp[i], ep[i], er[i] = r.reference_peak, r.model_peak, r.error_peak, r.error_rms
    coords = {name: np.array([c.coordinates[name] for c in study.cases], dtype=float) for name in study.coord_names}
    return Collected(study, status, message, coords, refp, mp, ep, er)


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
    doc = {
        "schema": CASE_SCHEMA,
        **res,
        "case": case.to_dict(),
        "compute_count": count,
        "run_id": run_id,
        "computed_at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="microseconds"),
    }
    files.write_cached(path, json.dumps(doc) + "\n")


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
