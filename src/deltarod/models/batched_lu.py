"""Solving many small sparse linear systems of one sparsity pattern at once: Gaussian elimination with the pivot
sequence chosen once, vectorized over the systems.

The closure Jacobians of a robot along a motion share one pattern (a joint moves only the closure points it
carries) and change slowly, so the pivots are chosen once on a reference matrix by threshold Markowitz pivoting
(among the entries at least :data:`THRESHOLD` of their column's largest, the one that makes the least fill-in) and
reused for every sample. A pivot that becomes small along the motion shows in the solution, which the callers check
against every equation (:mod:`deltarod.models.batched_loop`): static pivots cost no accuracy that goes unnoticed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: A pivot must be at least this fraction of the largest entry of its column (threshold partial pivoting).
THRESHOLD = 0.1


@dataclass(frozen=True)
class Step:
    """One elimination step: pivot row ``r`` and column ``c``; the rows it eliminates from and the columns the pivot
    row still holds (after fill-in)."""

    r: int
    c: int
    rows: np.ndarray
    cols: np.ndarray


@dataclass(frozen=True)
class Plan:
    """The pivot sequence for square systems (k, k) of one pattern."""

    k: int
    steps: tuple[Step, ...]


@dataclass(frozen=True)
class Factors:
    """The elimination of N systems: per step the pivots (N,), multipliers (N, rows) and pivot-row entries (N, cols)."""

    plan: Plan
    pivots: tuple[np.ndarray, ...]
    lower: tuple[np.ndarray, ...]
    upper: tuple[np.ndarray, ...]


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
    return Plan(k, tuple(steps))


def factor(pl: Plan, A: np.ndarray) -> Factors:
    """Eliminate N systems A (N, k, k) with the plan's pivots. A system whose pivot is zero gets non-finite factors
    (and solutions) without a warning: the callers check the solutions."""
    A = np.array(A, dtype=float)
    piv, low, up = [], [], []
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for s in pl.steps:
            d = A[:, s.r, s.c]
            u = A[:, s.r, s.cols]
            lmul = A[:, s.rows, s.c] / d[:, None]
            if s.rows.size and s.cols.size:
                A[:, s.rows[:, None], s.cols[None, :]] -= lmul[:, :, None] * u[:, None, :]
            piv.append(d)
            low.append(lmul)
            up.append(u)
    return Factors(pl, tuple(piv), tuple(low), tuple(up))


def solve(F: Factors, B: np.ndarray) -> np.ndarray:
    """X (N, k, m) with A X = B for B (N, k, m), from the factors of A."""
    b = np.array(B, dtype=float)
    steps = F.plan.steps
    x = np.empty_like(b)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # zero pivots: non-finite rows, see factor
        for s, lmul in zip(steps, F.lower):
            if s.rows.size:
                b[:, s.rows] -= lmul[:, :, None] * b[:, s.r][:, None, :]
        for s, d, u in zip(steps[::-1], F.pivots[::-1], F.upper[::-1]):
            rhs = b[:, s.r]
            if s.cols.size:
                rhs = rhs - np.einsum("nc,ncm->nm", u, x[:, s.cols])
            x[:, s.c] = rhs / d[:, None]
    return x
