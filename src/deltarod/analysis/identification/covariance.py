"""The covariance of an identification's estimates over the robot's parameter keys: the ``covariance`` block of
``identification.json`` (schema ``deltarod-identification/2``), written by the report and read back by the
uncertainty study (:mod:`deltarod.analysis.studies.uncertainty`), with its checks.

**Which covariance.** The fit's is over the identification's parameters (:attr:`Identification.names`: ``I_u,
m_a, m_b, [m_p], f_v, f_c, m_l1, m_l2, c_d``, the basis of Table 2), across the steps (:attr:`Identification.cov`).
A robot's parameter set has ``I_m`` in place of ``I_u``: ``I_m = I_u - k_a m_a - a² m_b`` (eq. 36; ``k_a`` is
``a²/3`` for the uniform arm, ``a²/12 + a_c²`` with ``a_c`` alone, ``a_c²`` with ``I_ac`` given). The map is
linear, so the keys' covariance is exactly ``J C J^T`` (``J`` its Jacobian, identity for the other keys). Its keys
are those identified (``I_m`` when ``I_u`` is). A parameter that cannot be identified alone (a dependent column:
e.g. one of ``m_a, m_b, m_p`` with ``platform-mass`` but without ``exact-bars``) keeps its prior, and the
identified ones' estimates and covariance are *conditional on it at that value* (the data say nothing about the
direction it spans): it is left out of the matrix, listed in ``held``, as is ``m_p`` when the model has no platform
mass. Drawing from ``N(estimate, covariance)`` with the held keys at their value is then what the data support.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...core import files
from ...core import params as params_mod
from ...core.errors import DeltarodError, InputFileError, shown
from .steps import Identification, _arm_per_mass, _rotor_inertia

#: The schema of ``identification.json`` with a ``covariance`` block (``/1`` files have none; every field of
#: ``/1`` is kept as it was).
SCHEMA = "deltarod-identification/2"
#: The robot's parameter keys an identification estimates, in the block's order.
KEYS = ("I_m", "m_a", "m_b", "m_p", "f_v", "f_c", "m_l1", "m_l2", "c_d")
#: Tolerance of the checks on a covariance read back, relative: asymmetry ``|C_ij - C_ji|`` and a negative
#: eigenvalue of the correlation matrix ``C_ij / sqrt(C_ii C_jj)`` (unit diagonal) at most this.
TOLERANCE = 1e-9
#: Largest identification file read, bytes.
MAX_BYTES = 20_000_000


@dataclass(frozen=True)
class KeyCovariance:
    """The estimates of parameter ``keys`` (k,) and their covariance ``matrix`` (k, k), SI units (kg, kg·m²,
    N·m·s/rad, N·m, N·s/m); ``held``: the model's keys not identified alone (kept at the parameter set's value);
    ``model``: the identified model's label; ``params``: the parameter set the estimates belong to (the
    identified one, as ``identified.yaml``; None when the estimates are not a valid set)."""

    keys: tuple[str, ...]
    estimate: np.ndarray
    matrix: np.ndarray
    held: tuple[str, ...]
    model: str
    params: params_mod.Params | None = None

    def to_dict(self, basis: Identification | None = None) -> dict[str, Any]:
        """The block of ``identification.json`` (with ``basis``: also the covariance in the identification's
        parameters, ``basis``)."""
        out: dict[str, Any] = {
            "keys": list(self.keys),
            "units": [params_mod.UNITS[k] for k in self.keys],
            "estimate": [float(x) for x in self.estimate],
            "matrix": [[float(x) for x in row] for row in self.matrix],
            "held": list(self.held),
            "model": self.model,
            "params": None if self.params is None else self.params.to_dict(),
        }
        if basis is not None and basis.cov is not None:
            out["basis"] = {
                "names": list(basis.names),
                "estimate": [float(basis.values[n]) for n in basis.names],
                "matrix": [[float(x) for x in row] for row in basis.cov],
            }
        return out


def key_covariance(ident: Identification, params: params_mod.Params | None = None) -> KeyCovariance:
    """The covariance of ``ident``'s estimates over the robot's parameter keys (see the module); ``params``: the
    identified parameter set, to be stored with it."""
    if ident.cov is None:
        raise DeltarodError("internal: the identification has no covariance")
    names = ident.names
    keys = tuple(k for k in KEYS if (("I_u" if k == "I_m" else k) in ident.identified))
    J = np.zeros((len(keys), len(names)))
    for r, k in enumerate(keys):
        if k == "I_m":
            for n, c in (("I_u", 1.0), ("m_a", -_arm_per_mass(ident.base)), ("m_b", -(ident.base.a**2))):
                J[r, names.index(n)] = c
        else:
            J[r, names.index(k)] = 1.0
    v = ident.values
    est = np.array([_rotor_inertia(ident.base, v["I_u"], v["m_a"], v["m_b"]) if k == "I_m" else v[k] for k in keys])
    C = J @ ident.cov @ J.T
    held = tuple(k for k in KEYS if k not in keys)
    return KeyCovariance(keys, est, 0.5 * (C + C.T), held, ident.model, params)


# ============================================================================================ reading back
def check(keys: tuple[str, ...], matrix: np.ndarray, source: str) -> np.ndarray:
    """Check a covariance (k, k) of ``keys`` read from ``source`` and return its factor ``L`` (k, k), ``L L^T =
    matrix`` (from the correlation matrix's eigen-decomposition, negative round-off eigenvalues as 0). One line
    naming ``source`` and the entry for a non-finite entry, a negative variance, an asymmetry or a negative
    eigenvalue beyond :data:`TOLERANCE`."""
    C = np.asarray(matrix, dtype=float)
    k = len(keys)
    if C.shape != (k, k):
        raise InputFileError(f"{source}: the covariance is {'x'.join(map(str, C.shape))}, expected {k}x{k} (one per key)", source)
    bad = np.argwhere(~np.isfinite(C))
    if bad.size:
        i, j = bad[0]
        raise InputFileError(f"{source}: covariance entry [{keys[i]}, {keys[j]}] is {C[i, j]}: expected a finite number", source)
    d = np.diag(C)
    for i in range(k):
        if d[i] < 0:
            raise InputFileError(f"{source}: the variance of {keys[i]} is {d[i]:.6g}: negative", source)
    s = np.sqrt(d)
    scale = np.outer(s, s)
    asym = np.abs(C - C.T) - TOLERANCE * scale
    if np.any(asym > 0):
        i, j = np.unravel_index(int(np.argmax(asym)), asym.shape)
        raise InputFileError(
            f"{source}: covariance entry [{keys[i]}, {keys[j]}] = {C[i, j]:.6g} but [{keys[j]}, {keys[i]}] = {C[j, i]:.6g}: "
            f"not symmetric (tolerance {TOLERANCE:g} of sqrt(C_ii C_jj))",
            source,
        )
    pos = d > 0
    for i in range(k):  # a zero variance: its row must be zero (Cauchy-Schwarz)
        if not pos[i] and np.any(C[i] != 0):
            j = int(np.argmax(np.abs(C[i])))
            raise InputFileError(
                f"{source}: covariance entry [{keys[i]}, {keys[j]}] = {C[i, j]:.6g} with the variance of {keys[i]} zero: "
                "not positive semi-definite",
                source,
            )
    L = np.zeros((k, k))
    idx = np.flatnonzero(pos)
    if idx.size:
        R = C[np.ix_(idx, idx)] / scale[np.ix_(idx, idx)]
        R = 0.5 * (R + R.T)
        lam, V = np.linalg.eigh(R)
        if lam[0] < -TOLERANCE:
            along = np.argsort(-np.abs(V[:, 0]))[:2]
            raise InputFileError(
                f"{source}: the covariance is not positive semi-definite: its correlation matrix has the eigenvalue "
                f"{lam[0]:.3g} (below -{TOLERANCE:g}), mostly along {', '.join(keys[idx[a]] for a in along)}",
                source,
            )
        L[idx[:, None], np.arange(idx.size)[None, :]] = s[idx][:, None] * V * np.sqrt(np.maximum(lam, 0.0))
    return L


def _numbers(x: Any, n: int, what: str, source: str) -> list[float]:
    if not isinstance(x, list) or len(x) != n or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in x):
        raise InputFileError(f"{source}: the covariance's {what} must be a list of {n} numbers, got {shown(x)}", source)
    return [float(v) for v in x]


def read(path: str | Path, allowed: tuple[str, ...] | None = None) -> tuple[KeyCovariance, np.ndarray]:
    """The covariance block of an ``identification.json`` and its factor (:func:`check`). ``allowed``: the keys
    that may vary (default :data:`KEYS`'s superset, every parameter key but ``alpha_deg``). The block's
    ``params`` is the parameter set around which the estimates are drawn; it must be there."""
    source = str(path)
    text = files.read_text(path, "identification file", MAX_BYTES)
    try:
        d = json.loads(text)
    except ValueError as exc:
        raise InputFileError(f"{source}: not JSON ({exc})", source) from None
    schema = d.get("schema") if isinstance(d, dict) else None
    if not (isinstance(schema, str) and schema.startswith("deltarod-identification/")):
        raise InputFileError(f"{source}: not an identification file of deltarod (no schema deltarod-identification/N)", source)
    if "covariance" not in d:
        raise InputFileError(
            f"{source}: no covariance of the estimates (schema {schema}; {SCHEMA} has it): identify again with this deltarod",
            source,
        )
    c = d["covariance"]
    if not isinstance(c, dict):
        raise InputFileError(f"{source}: the covariance must be a mapping (keys, estimate, matrix, params)", source)
    keys = c.get("keys")
    if not isinstance(keys, list) or not keys or not all(isinstance(k, str) for k in keys):
        raise InputFileError(
            f"{source}: the covariance's keys must be a non-empty list of parameter keys, got {shown(keys)}", source
        )
    allowed = allowed or tuple(k for k in params_mod.UNITS if k != "alpha_deg")
    for k in keys:
        if k not in allowed:
            raise InputFileError(
                f"{source}: covariance key {k!r} is not a parameter that can vary (expected one of {', '.join(allowed)})", source
            )
    if len(set(keys)) != len(keys):
        raise InputFileError(f"{source}: covariance key {next(k for k in keys if keys.count(k) > 1)!r} given twice", source)
    est = _numbers(c.get("estimate"), len(keys), "estimate", source)
    for k, x in zip(keys, est):
        if not math.isfinite(x):
            raise InputFileError(f"{source}: the estimate of {k} is {x}: expected a finite number", source)
    rows = c.get("matrix")
    if not isinstance(rows, list) or len(rows) != len(keys):
        raise InputFileError(
            f"{source}: the covariance's matrix must be {len(keys)} rows (one per key), got {shown(rows)}", source
        )
    matrix = np.array([_numbers(r, len(keys), f"row {k}", source) for k, r in zip(keys, rows)])
    factor = check(tuple(keys), matrix, source)
    if c.get("params") is None:
        raise InputFileError(
            f"{source}: the identification gave no valid parameter set to draw around "
            f"({(d.get('params_file') or {}).get('error') or 'no params in its covariance'})",
            source,
        )
    prm = params_mod.from_mapping(c["params"], f"{source}'s parameter set")
    held = tuple(str(k) for k in c.get("held", ()) or ())
    return KeyCovariance(tuple(keys), np.array(est), matrix, held, str(c.get("model", "")), prm), factor
