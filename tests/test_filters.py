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


# ------------------------------------------------------------------------------------------ the sampling of time stamps
#: Time offsets (0 to 2e9 s: Unix-epoch stamps are about 1.7e9 s) and rates (100 Hz to 10 kHz) of the sampling's
#: properties. At 2e9 s a double is resolved to u = 2.4e-7 s (np.spacing), 0.24 % of a 10 kHz step.
OFFSETS = st.floats(0.0, 2e9)
RATES = st.floats(100.0, 1e4)


@given(offset=OFFSETS, rate=RATES, n=st.integers(3, 3000))
def test_a_time_offset_changes_neither_the_uniformity_nor_the_step(offset, rate, n):
    """A grid ``offset + i / rate`` is uniform at any offset, as it is from 0, and its step is the one from 0 to
    within the stamps' resolution over the span: each stamp is the double nearest its time (within u/2, u =
    np.spacing of the last), so the span is within u and the step, span/(n - 1), within u/(n - 1); 1e-14 of the step
    more for the mean's round-off (its sum of exact differences errs by about log2(n) eps of the span)."""
    t0 = np.arange(n) / rate
    t = offset + t0
    a, b = filters.sampling(t0), filters.sampling(t)
    assert a.uniform and b.uniform
    u = float(np.spacing(t[-1]))
    assert abs(b.step - a.step) <= u / (n - 1) + 1e-14 * a.step
    assert abs(a.step * rate - 1) < 1e-12
    # the steps the stamps show do jitter at a large offset (by up to 2u): the decision is not a test of equal steps
    assert b.largest - b.smallest <= 2 * u + 1e-15 * a.step


@given(
    offset=OFFSETS,
    rate=RATES,
    n=st.integers(20, 3000),
    where=st.floats(0.05, 0.95),
    how=st.sampled_from(["a missing sample", "one stamp 2 % of a step late"]),
)
def test_a_truly_non_uniform_grid_is_non_uniform_at_any_offset(offset, rate, n, where, how):
    """A missing sample (one step twice as long) or one stamp late by 2 % of a step is non-uniform at any offset, as
    from 0: the stamps' allowance, 4u, is at most 0.95 % of a step here (u <= 2.4e-7 s, steps >= 1e-4 s), and the late
    stamp makes two steps differ by 4 % of one, less 2u <= 0.5 % for the stamps' rounding. The step is then the
    median, the same to within u (one step's rounding)."""
    t0 = np.arange(n) / rate
    i = min(max(1, int(where * n)), n - 2)
    t0 = np.delete(t0, i) if how == "a missing sample" else t0 + np.where(np.arange(n) == i, 0.02 / rate, 0.0)
    t = offset + t0
    a, b = filters.sampling(t0), filters.sampling(t)
    assert not a.uniform and not b.uniform, how
    assert abs(b.step - a.step) <= float(np.spacing(t[-1])) + 1e-15 * a.step


def test_the_stamps_allowance_is_their_resolution_and_no_more():
    """At 1.7e9 s a 1 kHz grid's steps read 0.99993 or 1.00017 ms (2.4e-7 s apart): uniform, at its mean step, while
    the same jitter from 0 (steps 1e-3 and 1e-3 + 2.4e-7 s, 2.4e-4 of a step) is more than 1e-6 of the step plus the
    stamps' 4 units (4.4e-16 s near 0.1 s): non-uniform there, as before."""
    t = 1.7e9 + np.arange(601) / 1000.0
    s = filters.sampling(t)
    assert s.uniform and s.smallest < 0.99994e-3 and s.largest > 1.00016e-3
    assert abs(s.step - 1e-3) <= np.spacing(t[-1]) / 0.6 * 1e-3 and s.rate_hz == pytest.approx(1000, rel=1e-6)
    jittered = np.arange(601) / 1000.0 + np.where(np.arange(601) % 2 == 1, 2.4e-7, 0.0)
    assert not filters.sampling(jittered).uniform
    one = filters.sampling(np.array([5.0]))
    assert one.uniform and math.isnan(one.step)
