"""Linear least squares with identifiability: base parameters by QR with column pivoting of the column-normalised
regressor, standard deviations from the residual, condition numbers."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ...core.errors import DeltarodError


@dataclass(frozen=True)
class BaseParameter:
    """An identifiable combination ``name + sum(coefficients[k] * k)``, its estimate and standard deviation."""

    name: str
    coefficients: dict[str, float]
    value: float
    std: float

    @property
    def expression(self) -> str:
        out = self.name
        for k, c in self.coefficients.items():
            out += f" {'+' if c >= 0 else '-'} {abs(c):.4g} {k}"
        return out


@dataclass(frozen=True)
class Fit:
    """A least-squares fit ``y ≈ Y pi`` with its identifiability.

    ``estimate`` (p,): identified parameters, and the dependent ones (not identifiable alone) at their prior
    value; ``cov`` (p, p): covariance of ``estimate`` (zero rows for the dependent ones); ``base``: one
    :class:`BaseParameter` per independent column; ``rank``; ``cond`` the condition number of Y and
    ``cond_normalized`` of Y with unit columns (``inf`` when rank deficient), ``cond_base`` of its independent
    columns; ``sigma`` the residual standard deviation (N·m), ``dof`` = rows - rank."""

    names: tuple[str, ...]
    estimate: np.ndarray
    cov: np.ndarray
    identifiable: tuple[bool, ...]
    base: tuple[BaseParameter, ...]
    rank: int
    cond: float
    cond_normalized: float
    cond_base: float
    sigma: float
    residual_rms: float
    rows: int
    singular_values: np.ndarray

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.maximum(np.diag(self.cov), 0.0))

    def value(self, name: str) -> float:
        return float(self.estimate[self.names.index(name)])


def _safe_cond(s: np.ndarray) -> float:
    return float(s[0] / s[-1]) if s.size and s[-1] > 0 else math.inf


def conditioning(Y: np.ndarray, rows: int | None = None) -> tuple[float, float]:
    """(cond of Y, cond of Y with unit-norm columns); ``inf`` when rank deficient. ``rows``: the number of rows Y
    stands for (a :class:`Compressed` system's), else its own."""
    norms = np.linalg.norm(Y, axis=0)
    s = np.linalg.svd(Y, compute_uv=False)
    sn = np.linalg.svd(Y / np.where(norms > 0, norms, 1.0), compute_uv=False)
    rtol = max(rows or Y.shape[0], Y.shape[1]) * np.finfo(float).eps
    c = _safe_cond(s) if s.size and s[-1] > rtol * s[0] else math.inf
    cn = _safe_cond(sn) if sn.size and sn[-1] > rtol * sn[0] else math.inf
    return c, cn


def least_squares(
    Y: np.ndarray,
    y: np.ndarray,
    names: Sequence[str],
    prior: Mapping[str, float] | None = None,
    rtol: float = 1e-9,
    rows: int | None = None,
) -> Fit:
    """Fit ``y (n,) ≈ Y (n, p) pi``, finding the base parameters by QR with column pivoting of the
    column-normalised Y (a column is dependent when its pivot is below ``rtol`` times the first).

    A column whose norm is below ``rtol`` times the largest one's (in the parameters' SI units) is round-off, not
    excitation -- the upper rod's mass on a motion along the rod's axis, where the rod does not turn -- and is not
    identified: normalised to unit norm it would look independent and be given a made-up value.

    ``rows``: Y and y are a system of ``rows`` equations compressed (:class:`Compressed`: the same Gram matrix of
    ``[Y | y]``, few rows), for a measurement too long to hold; the fit is the same to round-off."""
    names = tuple(names)
    Y = np.asarray(Y, dtype=float)
    y = np.asarray(y, dtype=float).reshape(-1)
    n, p = (Y.shape[0] if rows is None else rows), Y.shape[1]
    if not (np.all(np.isfinite(Y)) and np.all(np.isfinite(y))):
        raise DeltarodError("identification: the regressor or the measured torques are not finite")
    norms = np.linalg.norm(Y, axis=0)
    excited = norms > rtol * norms.max(initial=0.0)
    scale = np.where(excited, norms, 1.0)
    Yn = np.where(excited, Y / scale, 0.0)
    _, R, piv = scipy.linalg.qr(Yn, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    if d.size == 0 or d[0] == 0:
        raise DeltarodError(f"identification: the regressor is zero — the trajectory excites none of {', '.join(names)}")
    rank = int(np.sum(d > rtol * d[0]))
    if n <= rank:
        raise DeltarodError(f"identification: {n} torque samples cannot identify {rank} parameters (need more than {rank})")
    ind = sorted(int(i) for i in piv[:rank])
    dep = [i for i in range(p) if i not in ind]
    prior = dict(prior or {})
    missing = [names[i] for i in dep if names[i] not in prior]
    if missing:
        raise DeltarodError(f"identification: {', '.join(missing)} cannot be identified alone and have no prior value")
    Yi = Yn[:, ind]
    xn, *_ = np.linalg.lstsq(Yi, y, rcond=None)
    theta = xn / scale[ind]
    r = y - Yi @ xn
    dof = n - rank
    sigma2 = float(r @ r) / dof
    # The covariance from the pivoted QR's triangular factor, not by inverting the Gram matrix (which squares the
    # condition number, and on a badly conditioned Y came out not symmetric positive semi-definite, refused by the
    # uncertainty study): Yi is Yn[:, piv[:rank]] with its columns sorted, so inv(Yi^T Yi) = Li Li^T with Li the
    # rows of inv(R11) in that order; L is Li unscaled to the parameters' units, and L L^T is PSD by construction.
    order = np.argsort(piv[:rank])
    L = scipy.linalg.solve_triangular(R[:rank, :rank], np.eye(rank))[order] / scale[ind][:, None]
    cov_b = sigma2 * (L @ L.T)
    cov_b = 0.5 * (cov_b + cov_b.T)  # exactly symmetric, whatever the product's order of summation
    beta = np.zeros((rank, len(dep)))
    if dep:
        bn, *_ = np.linalg.lstsq(Yi, Yn[:, dep], rcond=None)
        beta = bn * scale[dep][None, :] / scale[ind][:, None]
        beta[np.abs(bn) < 1e-9] = 0.0
    pri = np.array([prior[names[i]] for i in dep]) if dep else np.zeros(0)
    est = np.zeros(p)
    est[ind] = theta - beta @ pri
    est[dep] = pri
    cov = np.zeros((p, p))
    cov[np.ix_(ind, ind)] = cov_b
    bases = tuple(
        BaseParameter(
            names[i],
            {names[dep[k]]: float(beta[j, k]) for k in range(len(dep)) if beta[j, k] != 0},
            float(theta[j]),
            float(math.sqrt(max(cov_b[j, j], 0.0))),
        )
        for j, i in enumerate(ind)
    )
    c, cn = conditioning(Y, n)
    s = np.linalg.svd(Yn, compute_uv=False)
    sb = np.linalg.svd(Yi, compute_uv=False)
    return Fit(
        names,
        est,
        cov,
        tuple(i in ind for i in range(p)),
        bases,
        rank,
        c,
        cn,
        _safe_cond(sb),
        math.sqrt(sigma2),
        float(np.sqrt(np.mean(r * r))) if rows is None else math.sqrt(float(r @ r) / n),
        n,
        s,
    )


class Compressed:
    """A least-squares system ``[A | b ...]`` of many rows, compressed a chunk of rows at a time: ``matrix`` (k, m),
    k <= m, has the same Gram matrix (``matrix.T @ matrix``) as all the rows given (the R of their QR
    factorisation), and ``rows`` counts them. Any fit or projection of the columns on each other is then computed on
    ``matrix`` (:func:`least_squares` with ``rows``)."""

    def __init__(self) -> None:
        self.matrix: np.ndarray | None = None
        self.rows = 0

    def add(self, block: np.ndarray) -> None:
        """Add rows ``block`` (r, m)."""
        block = np.asarray(block, dtype=float)
        if not np.all(np.isfinite(block)):
            raise DeltarodError("identification: the regressor or the measured torques are not finite")
        stacked = block if self.matrix is None else np.vstack([self.matrix, block])
        self.matrix = np.asarray(np.linalg.qr(stacked, mode="r"))
        self.rows += block.shape[0]


def with_extra_cov(fit: Fit, cov_b_extra: np.ndarray) -> Fit:
    """The fit with ``cov_b_extra`` (rank, rank) added to its base parameters' covariance."""
    ind = [i for i, ok in enumerate(fit.identifiable) if ok]
    cov = fit.cov.copy()
    cov[np.ix_(ind, ind)] += cov_b_extra
    bases = tuple(
        BaseParameter(b.name, b.coefficients, b.value, float(math.sqrt(max(cov[i, i], 0.0)))) for b, i in zip(fit.base, ind)
    )
    return Fit(
        fit.names,
        fit.estimate,
        cov,
        fit.identifiable,
        bases,
        fit.rank,
        fit.cond,
        fit.cond_normalized,
        fit.cond_base,
        fit.sigma,
        fit.residual_rms,
        fit.rows,
        fit.singular_values,
    )


def joint_covariance(names: Sequence[str], fit1: Fit, fit2: Fit | None = None, M: np.ndarray | None = None) -> np.ndarray:
    """Covariance (p, p) of the estimates of ``names`` from one fit, or from two steps: ``fit2`` fitted to the
    measurement less ``fit1``'s prediction, so that ``d theta_2 = -M d pi_1 + (its own noise)`` with ``M``
    (rank of fit2, len(fit1.names)) the projection of fit1's columns on fit2's independent ones. The cross-step
    block is then ``-M cov_1`` (fit2's covariance already holds ``M cov_1 M^T``). Names of neither fit: zero
    rows (not identified); so are the dependent parameters'."""
    names = tuple(names)
    cov = np.zeros((len(names), len(names)))
    i1 = [names.index(n) for n in fit1.names]
    cov[np.ix_(i1, i1)] = fit1.cov
    if fit2 is not None:
        i2 = [names.index(n) for n in fit2.names]
        cov[np.ix_(i2, i2)] = fit2.cov
        if M is not None:
            ind = [i2[j] for j, ok in enumerate(fit2.identifiable) if ok]
            cross = -np.asarray(M) @ fit1.cov  # (rank 2, p1)
            cov[np.ix_(ind, i1)] = cross
            cov[np.ix_(i1, ind)] = cross.T
    return 0.5 * (cov + cov.T)
