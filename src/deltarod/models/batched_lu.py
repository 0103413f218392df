"""Solving many small sparse linear systems of one sparsity pattern at once: Gaussian elimination with the pivot
sequence chosen once, vectorized over the systems.

The closure Jacobians of a robot along a motion share one pattern (a joint moves only the closure points it
carries) and change slowly, so the pivots are chosen once on a reference matrix by threshold Markowitz pivoting
(among the entries at least :data:`THRESHOLD` of their column's largest, the one that makes the least fill-in) and
reused for every sample; steps that touch disjoint rows (the legs of a parallel robot) run together, as one
operation. Where a pivot becomes small along the motion (a multiplier above :data:`GROWTH`, or not
finite: a symmetric pose can zero an entry exactly) that system is solved densely with partial pivoting instead
(LAPACK through numpy); and the callers check every solution against every equation
(:mod:`deltarod.models.batched_loop`), so static pivots cost no accuracy that goes unnoticed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: A pivot must be at least this fraction of the largest entry of its column (threshold partial pivoting).
THRESHOLD = 0.1
#: Largest multiplier accepted in a system (1 / THRESHOLD at the reference; looser along the motion).
GROWTH = 100.0


@dataclass(frozen=True)
class Step:
    """One elimination step: pivot row ``r`` and column ``c``; the rows it eliminates from and the columns the pivot
    row still holds (after fill-in)."""

    r: int
    c: int
    rows: np.ndarray
    cols: np.ndarray


@dataclass(frozen=True)
class Batch:
    """Steps done as one operation (independent, with as many rows and columns each): pivots ``r``, ``c`` (W,),
    ``rows`` (W, nr), ``cols`` (W, nc)."""

    r: np.ndarray
    c: np.ndarray
    rows: np.ndarray
    cols: np.ndarray


@dataclass(frozen=True)
class Plan:
    """The pivot sequence for square systems (k, k) of one pattern, and its batches in an order that respects
    every dependency (``batches``)."""

    k: int
    steps: tuple[Step, ...]
    batches: tuple[Batch, ...]


@dataclass(frozen=True)
class Factors:
    """The elimination of N systems: per batch the pivots (N, W), multipliers (N, W, nr) and pivot-row entries
    (N, W, nc); ``weak`` (N,): the systems whose static pivots grew (solved densely), with their matrices ``dense``."""

    plan: Plan
    pivots: tuple[np.ndarray, ...]
    lower: tuple[np.ndarray, ...]
    upper: tuple[np.ndarray, ...]
    weak: np.ndarray
    dense: np.ndarray


def _batches(steps: list[Step]) -> tuple[Batch, ...]:
    """Waves of steps that neither read what another writes (disjoint pivot-and-eliminated rows; neither's pivot
    column among the other's remaining columns, for the back substitution), split by size."""
    wave: list[int] = []
    for i, s in enumerate(steps):
        touched = {s.r, *s.rows.tolist()}
        w = 0
        for j in range(i):
            t = steps[j]
            if touched & {t.r, *t.rows.tolist()} or t.c in s.cols or s.c in t.cols:
                w = max(w, wave[j] + 1)
        wave.append(w)
    out = []
    for w in range(max(wave, default=-1) + 1):
        members = [s for s, x in zip(steps, wave) if x == w]
        for size in sorted({(len(s.rows), len(s.cols)) for s in members}):
            group = [s for s in members if (len(s.rows), len(s.cols)) == size]
            out.append(
                Batch(
                    np.array([s.r for s in group]),
                    np.array([s.c for s in group]),
                    np.array([s.rows for s in group], dtype=int).reshape(len(group), size[0]),
                    np.array([s.cols for s in group], dtype=int).reshape(len(group), size[1]),
                )
            )
    return tuple(out)


def plan(A: np.ndarray, pattern: np.ndarray) -> Plan | None:
    """The pivot sequence for the pattern (k, k) bool (entries that may be nonzero), chosen on the reference
    matrix A (k, k); None where A is singular (no pivot above round-off left)."""
    k = A.shape[0]
    A, P = np.array(A, dtype=float), np.array(pattern, dtype=bool) | (A != 0)
    rows_left, cols_left = np.ones(k, dtype=bool), np.ones(k, dtype=bool)
    scale = float(np.abs(A).max(initial=0.0))
    steps = []
    for _ in range(k):
        sub = np.where(P & rows_left[:, None] & cols_left[None, :], np.abs(A), 0.0)
        colmax = sub.max(axis=0)
        ok = (sub >= THRESHOLD * colmax[None, :]) & (sub > 1e-12 * scale)
        if not ok.any():
            return None
        nr = (P & rows_left[:, None] & cols_left[None, :]).sum(axis=1)
        nc = (P & rows_left[:, None] & cols_left[None, :]).sum(axis=0)
        cost = np.where(ok, (nr[:, None] - 1) * (nc[None, :] - 1) - sub / (colmax[None, :] + 1e-300), np.inf)
        r, c = (int(i) for i in np.unravel_index(np.argmin(cost), cost.shape))
        rows_left[r], cols_left[c] = False, False
        rows = np.flatnonzero(P[:, c] & rows_left)
        cols = np.flatnonzero(P[r] & cols_left)
        if rows.size:
            lmul = A[rows, c] / A[r, c]
            A[np.ix_(rows, cols)] -= np.outer(lmul, A[r, cols])
            P[np.ix_(rows, cols)] = True
        steps.append(Step(r, c, rows, cols))
    return Plan(k, tuple(steps), _batches(steps))


def factor(pl: Plan, A: np.ndarray) -> Factors:
    """Eliminate N systems A (N, k, k) with the plan's pivots."""
    A0 = np.asarray(A, dtype=float)
    A = A0.copy()
    piv, low, up = [], [], []
    weak = np.zeros(len(A), dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for b in pl.batches:
            d = A[:, b.r, b.c]  # (N, W)
            u = A[:, b.r[:, None], b.cols]  # (N, W, nc)
            lmul = A[:, b.rows, b.c[:, None]] / d[..., None]  # (N, W, nr)
            weak |= ~(np.abs(lmul).max(axis=(1, 2), initial=0.0) <= GROWTH) | np.any(d == 0.0, axis=1)
            if b.rows.shape[1] and b.cols.shape[1]:
                A[:, b.rows[:, :, None], b.cols[:, None, :]] -= lmul[..., None] * u[:, :, None, :]
            piv.append(d)
            low.append(lmul)
            up.append(u)
    return Factors(pl, tuple(piv), tuple(low), tuple(up), weak, A0[weak])


def solve(F: Factors, B: np.ndarray) -> np.ndarray:
    """X (N, k, m) with A X = B for B (N, k, m), from the factors of A."""
    b = np.array(B, dtype=float)
    batches = F.plan.batches
    x = np.empty_like(b)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # the weak systems, replaced below
        for bt, lmul in zip(batches, F.lower):
            if bt.rows.shape[1]:
                b[:, bt.rows] -= lmul[..., None] * b[:, bt.r][:, :, None, :]
        for bt, d, u in zip(batches[::-1], F.pivots[::-1], F.upper[::-1]):
            rhs = b[:, bt.r]  # (N, W, m)
            if bt.cols.shape[1]:
                rhs = rhs - np.einsum("nwc,nwcm->nwm", u, x[:, bt.cols])
            x[:, bt.c] = rhs / d[..., None]
    if F.weak.any():
        try:
            x[F.weak] = np.linalg.solve(F.dense, np.asarray(B, dtype=float)[F.weak])
        except np.linalg.LinAlgError:  # singular there: no solution, which the callers' checks refuse
            x[F.weak] = np.nan
    return x
