"""The distributions of the uncertainty study's parameter draws: independent spreads per key (:class:`Spread`:
``KEY=normal:SIGMA``, ``KEY=uniform:HALF``) and a correlated normal from the covariance an identification reports
(:class:`Correlated`, read from ``identification.json`` by :mod:`deltarod.analysis.identification.covariance`).

Draw ``i`` of seed ``s`` comes from ``numpy.random.default_rng([s, i])`` alone: first one standard normal and one
uniform on [-1, 1] per spread (as before a covariance could be given: the spreads' draws do not change when one
is added), then one standard normal per key of the covariance, ``x = estimate + L w`` with ``L L^T`` the
covariance (:func:`~deltarod.analysis.identification.covariance.check`)."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...core.errors import DeltarodError, shown
from ..identification import covariance as cov_mod
from .kinds import SWEEPABLE

DISTRIBUTIONS = ("normal", "uniform")
_SPREAD = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(normal|uniform)\s*:\s*([^%\s]+)\s*(%?)\s*$")


@dataclass(frozen=True)
class Spread:
    """How one parameter varies: ``kind`` ``normal`` (``width`` its standard deviation) or ``uniform`` (``width``
    its half-width), in the key's unit, or in % of the nominal value when ``relative``."""

    key: str
    kind: str
    width: float
    relative: bool = False

    def scale(self, nominal: float) -> float:
        return self.width / 100.0 * abs(nominal) if self.relative else self.width

    @property
    def text(self) -> str:
        return f"{self.key}={self.kind}:{self.width:g}{'%' if self.relative else ''}"


def parse_spread(spec: str | Spread) -> Spread:
    """A :class:`Spread` from ``KEY=normal:SIGMA``, ``KEY=uniform:HALF`` (``%`` after the number: relative to the
    nominal value); KEY any parameter key but ``alpha_deg``."""
    if isinstance(spec, Spread):
        return spec
    m = _SPREAD.match(spec) if isinstance(spec, str) else None
    if m is None:
        raise DeltarodError(
            f"parameter spread: expected KEY=normal:SIGMA or KEY=uniform:HALF (a % after the number: relative), "
            f"e.g. m_p=normal:5%, got {shown(spec)}"
        )
    key, kind, width, rel = m.groups()
    if key not in SWEEPABLE:
        hint = " (a list of angles cannot vary)" if key == "alpha_deg" else ""
        raise DeltarodError(f"parameter spread {key!r}{hint}: expected one of {', '.join(SWEEPABLE)}")
    try:
        w = float(width)
    except ValueError:
        w = math.nan
    if not (math.isfinite(w) and w >= 0):
        raise DeltarodError(f"parameter spread {key}: the width must be a finite number >= 0, got {shown(width)}")
    return Spread(key, kind, w, bool(rel))


@dataclass(frozen=True)
class Correlated:
    """A multivariate normal over ``keys``: mean ``estimate`` (k,), covariance ``matrix`` (k, k) and its factor
    ``factor`` (k, k, ``L L^T = matrix``), SI units, as plain tuples (a study's JSON); from the identification
    ``source`` (the file as given) of the model ``model``, its ``held`` keys left at the nominal value."""

    source: str
    keys: tuple[str, ...]
    estimate: tuple[float, ...]
    matrix: tuple[tuple[float, ...], ...]
    factor: tuple[tuple[float, ...], ...]
    held: tuple[str, ...] = ()
    model: str = ""

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """One draw (k,) from ``rng`` (k standard normals)."""
        w = rng.standard_normal(len(self.keys))
        return np.asarray(self.estimate) + np.asarray(self.factor).reshape(len(self.keys), -1) @ w

    @property
    def text(self) -> str:
        return f"the covariance of {', '.join(self.keys)} from {self.source}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "source": self.source,
            "keys": list(self.keys),
            "estimate": list(self.estimate),
            "matrix": [list(r) for r in self.matrix],
            "factor": [list(r) for r in self.factor],
            "held": list(self.held),
            "model": self.model,
        }

    @staticmethod
    def from_dict(d: dict[str, Any]) -> Correlated:
        tup = lambda rows: tuple(tuple(float(x) for x in r) for r in rows)  # noqa: E731
        return Correlated(
            str(d["source"]),
            tuple(str(k) for k in d["keys"]),
            tuple(float(x) for x in d["estimate"]),
            tup(d["matrix"]),
            tup(d["factor"]),
            tuple(str(k) for k in d.get("held", ())),
            str(d.get("model", "")),
        )


def from_identification(path: str | Path) -> tuple[Correlated, Any]:
    """The correlated normal of an ``identification.json``'s covariance block, and the parameter set it belongs to
    (the identified one: the study's nominal). One line naming the file for anything that is not a valid
    covariance (see :func:`~deltarod.analysis.identification.covariance.read`)."""
    kc, factor = cov_mod.read(path, SWEEPABLE)
    tup = lambda a: tuple(tuple(float(x) for x in r) for r in a)  # noqa: E731
    c = Correlated(str(path), kc.keys, tuple(float(x) for x in kc.estimate), tup(kc.matrix), tup(factor), kc.held, kc.model)
    return c, kc.params


def sample(
    seed: int, i: int, spreads: tuple[Spread, ...], nominal: dict[str, Any], correlated: Correlated | None = None
) -> dict[str, float]:
    """The drawn values of draw ``i`` (see the module), by key (in the keys' units): the spreads around
    ``nominal`` (the nominal parameter set's values by key), then the correlated keys."""
    rng = np.random.default_rng([seed, i])
    z = rng.standard_normal(len(spreads))
    u = rng.uniform(-1.0, 1.0, len(spreads))
    out = {}
    for k, s in enumerate(spreads):
        x = float(nominal[s.key])
        out[s.key] = x + s.scale(x) * float(z[k] if s.kind == "normal" else u[k])
    if correlated is not None:
        out.update(zip(correlated.keys, (float(x) for x in correlated.sample(rng))))
    return out
