"""The parts folder of an uncertainty study (``OUT/parts``, :mod:`~deltarod.analysis.studies.uncertainty`): which
study its parts belong to, recorded before any part is written, so that another study's run into the same folder
is refused before it overwrites some parts and leaves the rest."""

from __future__ import annotations

import functools
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ...core import files
from ...core.errors import DeltarodError
from .draws import Spread

PARTS_SCHEMA = "deltarod-uncertainty-parts/1"


def _parts_file(out: Path) -> Path:
    return out / "parts" / "_study.json"  # "_": left out of a dataset read by pyarrow


def claim_parts(out: str | Path, identity: dict[str, Any], key: str, cases: int) -> None:
    """Make ``OUT/parts`` the parts of the study of ``identity``
    (:meth:`~deltarod.analysis.studies.uncertainty.Uncertainty.identity`, hashed as ``key``) and ``cases`` draws,
    before any is computed: ``parts/_study.json`` records the study they belong to (its identity and the most draws
    asked). Parts of another study (other spreads, nominal, seed, trajectory, covariance or ``batch``), or of more
    draws than ``cases``, are refused in one line saying what differs: the two studies' parts would mix (a part
    computed anew over an old one, the others left), and the earlier study's report would describe parts that are no
    longer its own. The same study with more draws reuses the stored parts (a draw does not depend on their number)."""
    out = Path(out)
    path = _parts_file(out)
    held = sorted(p.name for p in (out / "parts").glob("part-*"))
    doc = None
    if path.exists() or held:
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
            if not isinstance(doc, dict) or doc.get("schema") != PARTS_SCHEMA:
                raise ValueError("not a study's record")
            stored, stored_cases = doc["identity"], int(doc["cases"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise DeltarodError(
                f"{out / 'parts'} holds {len(held)} part(s) of a study it cannot name ({path}: "
                f"{'missing' if not path.exists() else exc}): refusing to mix them with this one; give another output "
                f"folder (--out), or remove {out / 'parts'} to compute this study there"
            ) from None
        mine = identity
        if stored != mine:
            raise DeltarodError(
                f"{out / 'parts'} holds the parts of another uncertainty study ({_differences(mine, stored)}): refusing "
                f"to mix the two; give another output folder (--out), or remove {out / 'parts'} to compute this study "
                "there"
            )
        if stored_cases > cases:
            raise DeltarodError(
                f"{out / 'parts'} holds the parts of this study with {stored_cases} draws, more than the {cases} "
                f"asked: refusing to mix the two; ask --cases {stored_cases} or more (the stored draws are reused), "
                f"give another output folder (--out), or remove {out / 'parts'}"
            )
        if stored_cases == cases:
            return
    record = {"schema": PARTS_SCHEMA, "key": key, "cases": cases, "identity": identity}
    files.write_cached(path, json.dumps(record, indent=1) + "\n")


def _differences(mine: dict[str, Any], stored: dict[str, Any]) -> str:
    """What differs between two studies' identities, in words: ``the spreads (A here, B stored); ...``."""
    spread = lambda d: ", ".join(Spread(**x).text for x in d.get("spreads", [])) or "none"  # noqa: E731
    shown_as: dict[str, tuple[str, Callable[[dict[str, Any]], str]]] = {
        "spreads": ("the spreads", spread),
        "seed": ("--seed", lambda d: str(d.get("seed"))),
        "batch": ("--batch", lambda d: str(d.get("batch"))),
        "params": ("the nominal parameters", lambda d: str(d.get("params"))),
        "nominal": ("the nominal parameters' values", lambda d: "given"),
        "trajectory": ("the trajectory", lambda d: f"{d['trajectory']['name']} placed at {d['trajectory']['waypoints'][0]}"),
        "covariance": ("the identification's covariance", lambda d: d["covariance"]["source"] if "covariance" in d else "none"),
    }
    diffs = []
    for k in sorted(set(mine) | set(stored)):
        if mine.get(k) == stored.get(k):
            continue
        what, show = shown_as.get(k, (k, functools.partial(_value, k)))
        try:
            a, b = show(mine), show(stored)
        except (KeyError, TypeError, IndexError):
            a, b = "this one", "another"
        diffs.append(f"{what}: {a} here, {b} stored" if a != b else f"{what} differ")
    return "; ".join(diffs) or "another code's record"


def _value(key: str, d: dict[str, Any]) -> str:
    return str(d.get(key))
