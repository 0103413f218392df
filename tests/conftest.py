"""Shared fixtures for the foundation tests (parameters, trajectories, kinematics, files, CLI)."""

from __future__ import annotations

import pytest

from deltarod import params, trajectories


@pytest.fixture(scope="session")
def paper() -> params.Params:
    """The SPEC's ``paper`` parameter set."""
    return params.preset("paper")


@pytest.fixture(scope="session")
def gate() -> trajectories.Trajectory:
    """The standard ``gate`` trajectory (601 samples at 1 kHz)."""
    return trajectories.standard("gate")
