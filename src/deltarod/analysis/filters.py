"""The filters of measured joint angles: one interface, ``apply(t, x) -> (x, dx, ddx)``, zero-phase smoothing and
differentiation of samples (N, k) on a uniform grid of times ``t`` (N,) s, and two filters:

* :class:`SavitzkyGolay` (the default of joint logs, :mod:`deltarod.analysis.logs`): a polynomial of order
  ``order`` fitted over a window of ``window_s`` s, derivatives analytic;
* :class:`Butterworth` (the rate estimator of the virtual encoders of :func:`deltarod.analysis.identification.measure`):
  a Butterworth low-pass of order ``order`` at ``cutoff_hz`` run forward and backward, then second-order central
  differences.

:func:`sampling` decides whether time stamps are such a grid, and its step, for every reader of measured times (joint
logs, whole or in chunks, and joint trajectory files of positions only): the steps may differ by 1e-6 of their mean
plus the resolution of the time stamps themselves, a few units in the last place of the largest ``|t|``
(``np.spacing``: 2.4e-7 s at a Unix-epoch time of 1.7e9 s, where a 1 kHz log's steps read 0.99993 or 1.00017 ms).
A uniform grid's step is the mean of its steps, ``(t[-1] - t[0]) / (N - 1)`` to round-off, so that a time offset
changes it by at most ``spacing(|t|) / (t[-1] - t[0])`` relative (4e-7 on a 0.6 s log at 1.7e9 s).

:func:`joint_motion` is the measurement pipeline's middle step: the angles as measured (the platform's pose is
computed from them), their rates and accelerations from the filter; the platform motion then follows by
:func:`deltarod.robots.delta_rod.kinematics.platform_motion`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import scipy.signal
from scipy.signal import savgol_coeffs, savgol_filter

from ..core.errors import DeltarodError, shown

Triple = tuple[np.ndarray, np.ndarray, np.ndarray]


class Filter(Protocol):
    """A zero-phase filter with derivatives: ``apply(t, x)`` returns the smoothed ``x`` (N, k), its first
    derivative (per s) and its second (per s²), for samples ``x`` (N, k) at uniformly spaced times ``t`` (N,) s."""

    def apply(self, t: np.ndarray, x: np.ndarray) -> Triple: ...


#: Steps of a uniform grid may differ by this share of their mean (a grid written at 17 digits passes; a missing
#: sample or a jittered clock does not) ...
STEP_RTOL = 1e-6
#: ... plus this many units in the last place of the largest ``|t|``: each time stamp is the double nearest its
#: time, within half a unit, so a step is within one unit of its true value and two steps within two; four allow a
#: logger that rounds twice (its own sum, then the stamp). Four units of 2e9 s are 9.5e-7 s, 0.95 % of a 10 kHz
#: step; a missing sample (a step twice as long) is seen as long as a unit is below a sixth of the step.
STAMP_ULPS = 4


@dataclass(frozen=True)
class Sampling:
    """How time stamps ``t`` (N,) s are sampled: ``uniform`` (their steps' spread within ``tolerance`` s), the
    ``step`` s a filter runs at (a uniform grid's mean step; else the median step, the grid it is resampled onto), and
    the steps' ``median``, ``smallest`` and ``largest`` s (NaN without a step)."""

    uniform: bool
    step: float
    median: float
    smallest: float
    largest: float
    tolerance: float

    @property
    def rate_hz(self) -> float:
        return 1.0 / self.step


def sampling(t: np.ndarray) -> Sampling:
    """The :class:`Sampling` of strictly increasing time stamps ``t`` (N,) s: uniform when the spread of the steps
    is at most :data:`STEP_RTOL` of their mean plus :data:`STAMP_ULPS` units in the last place of the largest
    ``|t|``: the steps are then equal to within what the stamps resolve, and a time offset changes neither the
    decision nor (beyond that resolution) the step."""
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        nan = float("nan")
        return Sampling(True, nan, nan, nan, nan, 0.0)
    dt = np.diff(t)
    mean, median = float(np.mean(dt)), float(np.median(dt))
    ulp = float(np.spacing(max(abs(float(t[0])), abs(float(t[-1])))))
    tol = STEP_RTOL * mean + STAMP_ULPS * ulp
    uniform = bool(np.ptp(dt) <= tol)
    return Sampling(uniform, mean if uniform else median, median, float(dt.min()), float(dt.max()), tol)


def window_samples(dt: float, window: float = 0.025, order: int = 5) -> int:
    """The odd number of samples :func:`savgol` uses for a ``window`` s at step ``dt`` s (at least order + 2)."""
    if not (window > 0 and math.isfinite(window)):
        raise DeltarodError(f"the smoothing window must be a positive time in s, got {shown(window)}")
    if not (isinstance(order, (int, np.integer)) and not isinstance(order, bool) and 2 <= order <= 12):
        raise DeltarodError(
            f"the filter's polynomial order must be an integer from 2 to 12 (accelerations need 2), got {shown(order)}"
        )
    n = int(round(window / dt)) | 1
    return max(n, order + 2 + (order % 2 == 0))


def widened(dt: float, window: float = 0.025, order: int = 5) -> str | None:
    """Why :func:`savgol` smooths over more than ``window`` s at step ``dt`` s, in words (None when it does not):
    the window holds fewer samples than a polynomial of ``order`` needs, and the filter takes that many."""
    n = window_samples(dt, window, order)
    if n <= (int(round(window / dt)) | 1):
        return None
    return (
        f"a {window:g} s smoothing window is {window / dt:.3g} samples at {1 / dt:.6g} Hz, fewer than the {n} a "
        f"filter of order {order} takes: it smooths over {n} samples ({n * dt:.3g} s)"
    )


def noise_gains(dt: float, window: float = 0.025, order: int = 5) -> tuple[float, float, float]:
    """How much white noise of standard deviation 1 on the angles becomes on the filter's value, rate and
    acceleration away from the log's ends: the 2-norms of the filter's three impulse responses (1, 1/s, 1/s²)."""
    n = window_samples(dt, window, order)
    g0, g1, g2 = (float(np.linalg.norm(savgol_coeffs(n, order, deriv=d, delta=dt))) for d in (0, 1, 2))
    return g0, g1, g2


def savgol(y: np.ndarray, dt: float, window: float = 0.025, order: int = 5) -> Triple:
    """Zero-phase Savitzky-Golay smoothing of ``y`` (N, k) on a uniform grid of step ``dt``: value, first and second
    derivatives. Ends use the filter's polynomial fit (``mode='interp'``)."""
    n = window_samples(dt, window, order)
    if n > y.shape[0]:
        raise DeltarodError(f"the log is too short ({y.shape[0]} samples) for a {window:g} s smoothing window")
    value, rate, accel = (savgol_filter(y, n, order, deriv=d, delta=dt, axis=0, mode="interp") for d in (0, 1, 2))
    return value, rate, accel


@dataclass(frozen=True)
class SavitzkyGolay:
    """Savitzky-Golay smoothing over ``window_s`` s with a polynomial of order ``order`` (2 to 12), derivatives
    analytic: zero-phase (a symmetric window), exact on polynomials of degree <= order. The grid step is the mean
    of ``t``'s steps."""

    window_s: float = 0.025
    order: int = 5

    def samples(self, dt: float) -> int:
        """The window's odd number of samples at step ``dt`` s."""
        return window_samples(dt, self.window_s, self.order)

    def widened(self, dt: float) -> str | None:
        """:func:`widened`: why this filter smooths over more than its window at step ``dt`` s (None if it does not)."""
        return widened(dt, self.window_s, self.order)

    def noise_gains(self, dt: float) -> tuple[float, float, float]:
        """:func:`noise_gains` of this filter at step ``dt`` s."""
        return noise_gains(dt, self.window_s, self.order)

    def apply(self, t: np.ndarray, x: np.ndarray) -> Triple:
        return savgol(x, float(np.mean(np.diff(t))), self.window_s, self.order)


@dataclass(frozen=True)
class Butterworth:
    """A Butterworth low-pass of order ``order`` at ``cutoff_hz`` run forward and backward (zero-phase), then
    differentiated twice by second-order central differences (one-sided second order at the ends)."""

    cutoff_hz: float = 20.0
    order: int = 4

    def apply(self, t: np.ndarray, x: np.ndarray) -> Triple:
        dt = np.diff(t)
        if not np.allclose(dt, dt[0], rtol=1e-6, atol=1e-12):
            raise DeltarodError("the Butterworth rate estimator needs uniformly sampled time")
        fs = 1.0 / dt[0]
        if not (isinstance(self.cutoff_hz, (int, float)) and 0 < self.cutoff_hz < fs / 2):
            raise DeltarodError(f"cutoff must be between 0 and the Nyquist frequency {fs / 2:g} Hz, got {shown(self.cutoff_hz)}")
        b, a = scipy.signal.butter(self.order, self.cutoff_hz / (fs / 2))
        if len(t) <= 3 * max(len(a), len(b)):
            raise DeltarodError(f"the Butterworth rate estimator needs more than {3 * max(len(a), len(b))} samples")
        xf = scipy.signal.filtfilt(b, a, x, axis=0)
        dx = np.gradient(xf, t, axis=0, edge_order=2)
        ddx = np.gradient(dx, t, axis=0, edge_order=2)
        return xf, dx, ddx


def joint_motion(t: np.ndarray, theta: np.ndarray, filt: Filter) -> Triple:
    """The joint motion a measurement means: the angles ``theta`` (N, 3) rad as measured, their rates (rad/s) and
    accelerations (rad/s²) from ``filt``."""
    _, dtheta, ddtheta = filt.apply(t, theta)
    return theta, dtheta, ddtheta
