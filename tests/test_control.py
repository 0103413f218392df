"""The closed-loop simulation: a plant that conserves energy and keeps its closures, exact feedforward that
tracks to the hold error, PD alone that is stable but worse."""

from __future__ import annotations

import numpy as np
import pytest

from deltarod import control, preset, trajectories


@pytest.fixture(scope="module")
def plant():
    return control.Plant(preset("paper"))


def test_free_fall_conserves_energy(plant):
    """Zero torque, no friction or damping: 1 s of free fall from rest at (0, 0, -0.6) keeps E to 1e-6 relative
    and the closures to 1e-9 m (RK4, 0.25 ms steps; the motion swings down to z = -1.27 m and back)."""
    q, v = plant.initial_state(trajectories.static((0.0, 0.0, -0.6)))
    E0 = plant.energy(q, v)
    worst_e, worst_r, lowest = 0.0, 0.0, 0.0
    for _ in range(4000):
        q, v = plant.step(q, v, np.zeros(3), 2.5e-4)
        worst_e = max(worst_e, abs(plant.energy(q, v) - E0))
        worst_r = max(worst_r, plant.residual(q))
        lowest = min(lowest, q[plant.ref.iq["platform_free"] + 2])
    assert lowest < -1.0  # it really fell
    assert worst_e < 1e-6 * abs(E0) and worst_r < 1e-9


def test_exact_feedforward_tracks_to_the_hold_error(plant):
    """Exact feedforward from a consistent start: only the zero-order hold's error remains, O(T²): it falls by
    4x when the servo period halves, and is below 1e-6 rad from 2 kHz on."""
    gate = trajectories.standard("gate")
    errs = {rate: np.abs(control.simulate(plant, gate, "exact", servo_rate=rate).error).max() for rate in (1000, 2000, 4000)}
    assert errs[1000] < 5e-6
    assert errs[2000] < 1e-6 and errs[4000] < 0.3e-6
    assert 3.5 < errs[1000] / errs[2000] < 4.5 and 3.5 < errs[2000] / errs[4000] < 4.5


def test_pd_only_is_stable_and_worse(plant):
    gate = trajectories.standard("gate")
    pd = control.simulate(plant, gate, "none")
    exact = control.simulate(plant, gate, "exact")
    assert np.all(np.isfinite(pd.theta)) and np.abs(pd.error[-1]).max() < np.abs(pd.error).max()  # decays at the end
    assert np.abs(pd.error).max() > 100 * np.abs(exact.error).max()
    assert pd.residual.max() < 1e-9


def test_controller_sees_only_measurements(plant, monkeypatch):
    """Measurement noise changes the commands: the controller acts on the measured angles, not the state."""
    gate = trajectories.standard("line")
    a = control.simulate(plant, gate, "exact", noise=(1e-4, 0.0), seed=1)
    b = control.simulate(plant, gate, "exact", noise=(1e-4, 0.0), seed=2)
    c = control.simulate(plant, gate, "exact")
    assert np.abs(a.tau - b.tau).max() > 0.01 and np.abs(c.error).max() < np.abs(a.error).max()
