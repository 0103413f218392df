"""The joint-angle filters' one interface (deltarod.analysis.filters): each filter's ``apply(t, x)`` returns the
value and two derivatives; Savitzky-Golay is exact on polynomials of its order, Butterworth on a slow sine
within its documented behaviour; the pipeline (logs.recover) runs with either, and the identification's quantised
encoders are the Butterworth filter applied to the rounded angles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from deltarod.analysis import filters, logs
from deltarod.analysis import identification as I
from deltarod.core import params, trajectories
from deltarod.core.errors import DeltarodError
from deltarod.core.trajectories import at_times
from deltarod.robots.delta_rod import kinematics

T = np.arange(0.0, 1.0 + 1e-12, 1e-3)


@given(order=st.integers(2, 7), coef=st.lists(st.floats(-2, 2), min_size=8, max_size=8))
def test_savitzky_golay_is_exact_on_polynomials_of_its_order(order, coef):
    """A polynomial of degree <= order and its derivatives come back to round-off: within 1e-6 S / w^d for the
    d-th derivative, S = 1 + sum |c| bounding the polynomial on [0, 1] and w = 0.025 s the window (the filter's
    least squares conditioned worse as the order grows; 3.5e-6 of the acceleration's peak measured at order 7,
    ten times below the bound)."""
    c = np.array(coef[: order + 1])
    x = np.polynomial.polynomial.polyval(T, c)[:, None] * np.ones(3)
    dx = np.polynomial.polynomial.polyval(T, np.polynomial.polynomial.polyder(c))
    ddx = np.polynomial.polynomial.polyval(T, np.polynomial.polynomial.polyder(c, 2))
    got = filters.SavitzkyGolay(0.025, order).apply(T, x)
    S = 1.0 + np.abs(c).sum()
    for d, (g, want) in enumerate(zip(got, (x[:, 0], dx, ddx))):
        assert np.abs(g - want[:, None]).max() < 1e-6 * S / 0.025**d


def test_butterworth_differentiates_a_slow_sine():
    """A 1 Hz sine under a 20 Hz cutoff, farther than 0.3 s from the ends (the forward-backward pass's edge
    transients: 7e-2 of the acceleration's peak 0.1 s from an end, 6e-4 at 0.2 s): the value within 1e-7, the rate
    and acceleration within 2e-5 and 5e-5 of their peaks (central differences at 1 kHz err by (2π f dt)²/6 =
    6.6e-6 on the rate, 1.3e-5 measured on the acceleration)."""
    w = 2 * math.pi
    x = np.sin(w * T)[:, None] * np.ones(3)
    v, dv, ddv = filters.Butterworth(20.0, 4).apply(T, x)
    inner = slice(300, -300)
    assert np.abs(v - x)[inner].max() < 1e-7
    assert np.abs(dv[:, 0] - w * np.cos(w * T))[inner].max() < 2e-5 * w
    assert np.abs(ddv[:, 0] + w * w * np.sin(w * T))[inner].max() < 5e-5 * w * w
    with pytest.raises(DeltarodError, match="Nyquist"):
        filters.Butterworth(600.0).apply(T, x)
    with pytest.raises(DeltarodError, match="uniformly sampled"):
        filters.Butterworth().apply(T**2, x)


def test_the_pipeline_takes_either_filter():
    """logs.recover with the default filter is logs.recover with SavitzkyGolay(0.025, 5); with Butterworth(40 Hz)
    on the noise-free gate log the pose is the measured angles' (exact) and the platform acceleration's error is
    below 1e-3 of its peak on the median sample (3.3e-4 measured) and below 5 % on nine samples in ten (3.0 %; the
    low-pass smears the jerk's jumps at the segment joints, as the Savitzky-Golay window does)."""
    prm, tr = params.preset("paper"), trajectories.standard("gate")
    log = logs.synthetic(prm, tr)
    a, b = logs.recover(prm, log), logs.recover(prm, log, filters.SavitzkyGolay(0.025, 5))
    assert np.array_equal(a.traj.a, b.traj.a) and np.array_equal(a.ddtheta, b.ddtheta)
    bw = logs.recover(prm, log, filters.Butterworth(40.0))
    truth = at_times(tr, bw.traj.t)
    assert np.array_equal(bw.theta, log.theta) and np.abs(bw.traj.p - truth.p).max() < 1e-9
    err = np.linalg.norm(bw.traj.a - truth.a, axis=1) / np.linalg.norm(truth.a, axis=1).max()
    assert np.median(err) < 1e-3 and np.percentile(err, 90) < 0.05


def test_quantised_encoders_are_the_butterworth_filter_of_the_rounded_angles():
    prm, tr = params.preset("paper"), trajectories.standard("gate")
    th = kinematics.trajectory_joints(prm, tr).theta
    counts = 2**14
    q = 2 * math.pi / counts
    got = I.quantize(tr.t, th, counts, 20.0)
    want = filters.joint_motion(tr.t, np.round(th / q) * q, filters.Butterworth(20.0, 4))
    for g, w in zip(got, want):
        assert np.array_equal(g, w)
    with pytest.raises(DeltarodError, match=r"^quantization: cutoff must be between 0 and the Nyquist"):
        I.quantize(tr.t, th, counts, 1e6)
