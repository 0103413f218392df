"""least_squares' covariance of the estimates: the textbook ``sigma² (Y^T Y)^-1`` on a well-conditioned regressor
(also with a dependent column and from a compressed system), and symmetric positive semi-definite on a badly
conditioned one that is still of full rank by the ``rtol`` rule (where inverting the Gram matrix is not)."""

from __future__ import annotations

import numpy as np

from deltarod.analysis import identification as I
from deltarod.analysis.identification import covariance as C
from deltarod.analysis.identification.fitting import Compressed

NAMES = ("a", "b", "c", "d", "e", "f")
#: Columns of very different norms (as the parameters' SI units give), so that the pivoted QR's order is not theirs.
SCALES = np.array([1e-2, 1e3, 1.0, 1e-2, 30.0, 1.0])


def _regressor(seed: int, n: int = 400) -> np.ndarray:
    return np.random.default_rng(seed).standard_normal((n, len(NAMES))) * SCALES


def _textbook(Y: np.ndarray, y: np.ndarray, ind: list[int]) -> np.ndarray:
    """sigma² (Yi^T Yi)^-1 on the independent columns ``ind``, the formula least_squares used to evaluate."""
    Yi = Y[:, ind]
    x, *_ = np.linalg.lstsq(Yi, y, rcond=None)
    r = y - Yi @ x
    return float(r @ r) / (Y.shape[0] - len(ind)) * np.linalg.inv(Yi.T @ Yi)


def _badly_conditioned() -> tuple[np.ndarray, np.ndarray]:
    """Two pairs of columns equal to 1e-8 of their norm: cond of the normalised regressor ~2e8, its last QR pivot
    ~1e-8 of the first, above rtol = 1e-9 -- full rank, and its Gram matrix (cond ~1e16) beyond inverting."""
    rng = np.random.default_rng(0)
    Y = rng.standard_normal((400, len(NAMES)))
    Y[:, 5] = Y[:, 4] + 1e-8 * Y[:, 5]
    Y[:, 3] = Y[:, 2] + 1e-8 * rng.standard_normal(400)
    Y *= np.array([1e3, 1.0, 1e-2, 1e-2, 1.0, 1.0])
    return Y, Y @ np.ones(len(NAMES)) + 0.01 * rng.standard_normal(400)


def test_covariance_is_the_textbook_one_when_well_conditioned():
    """Relative 1e-10 of the largest entry: both are sigma² (Y^T Y)^-1 evaluated in double precision, cond(Y) ~1e3
    here, so they differ by ~cond² eps ~1e-10 at worst; the dependent column's row and column are zero."""
    Y = _regressor(1)
    y = Y @ np.arange(1.0, 7.0) + 0.1 * np.random.default_rng(2).standard_normal(Y.shape[0])
    fit = I.least_squares(Y, y, NAMES)
    want = _textbook(Y, y, list(range(6)))
    assert fit.rank == 6
    assert np.abs(fit.cov - want).max() <= 1e-10 * np.abs(want).max()

    Yd = Y.copy()
    Yd[:, 3] = 2.0 * Yd[:, 0] - 1e-4 * Yd[:, 4]  # dependent on a and e: held at its prior
    fit = I.least_squares(Yd, y, NAMES, prior={"a": 0.0, "d": 0.0, "e": 0.0})
    ind = [i for i, ok in enumerate(fit.identifiable) if ok]
    assert fit.rank == 5 and len(ind) == 5
    want = _textbook(Yd, y, ind)
    assert np.abs(fit.cov[np.ix_(ind, ind)] - want).max() <= 1e-10 * np.abs(want).max()
    dep = [i for i, ok in enumerate(fit.identifiable) if not ok]
    assert np.all(fit.cov[dep] == 0) and np.all(fit.cov[:, dep] == 0)


def test_covariance_of_a_compressed_system_is_the_full_ones():
    """A Compressed system (7 rows, the same Gram matrix of [Y | y]) gives the full system's covariance to
    round-off (relative 1e-10 of the largest entry; the compression is a QR, backward stable)."""
    Y = _regressor(3, n=1000)
    y = Y @ np.ones(6) + 0.1 * np.random.default_rng(4).standard_normal(Y.shape[0])
    c = Compressed()
    for k in range(0, Y.shape[0], 300):
        c.add(np.column_stack([Y[k : k + 300], y[k : k + 300]]))
    assert c.matrix is not None and c.matrix.shape[0] == 7
    full = I.least_squares(Y, y, NAMES)
    compressed = I.least_squares(c.matrix[:, :6], c.matrix[:, 6], NAMES, rows=c.rows)
    assert compressed.rank == 6 and compressed.rows == 1000
    assert np.abs(compressed.cov - full.cov).max() <= 1e-10 * np.abs(full.cov).max()


def test_covariance_is_symmetric_psd_when_badly_conditioned():
    """Exactly symmetric, and its smallest eigenvalue not below -1e-12 of the largest (an eigensolver's own
    round-off is ~eps = 2e-16 of the largest); the uncertainty study's check accepts it. (Inverting the Gram
    matrix gave asymmetries of 1e9 and an eigenvalue of -1e-4 of the largest here.)"""
    Y, y = _badly_conditioned()
    fit = I.least_squares(Y, y, NAMES)
    assert fit.rank == 6 and 1e8 < fit.cond_normalized < 1e9
    assert np.array_equal(fit.cov, fit.cov.T)
    lam = np.linalg.eigvalsh(fit.cov)
    assert lam[0] >= -1e-12 * lam[-1]
    C.check(NAMES, fit.cov, "fit")  # raises on an asymmetric or not positive semi-definite covariance
