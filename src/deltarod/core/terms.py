"""The one container both models fill: the actuator torques split into the specification's terms."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import DeltarodError
from .files import read_csv, write_csv

TERM_NAMES = (
    "arms_gravity",
    "arms_inertia",
    "bars_gravity",
    "bars_inertia",
    "platform_gravity",
    "platform_inertia",
    "rod_gravity",
    "rod_inertia",
    "rod_damping",
    "friction",
)
GROUPS = ("arms", "bars", "platform", "rod")


@dataclass(frozen=True)
class TorqueTerms:
    """``t`` (N,) s and, for each name of :data:`TERM_NAMES`, the torque (N, 3) N·m it adds at the three motors.

    The terms of a leg add up to its torque (:attr:`total`)."""

    t: np.ndarray
    terms: Mapping[str, np.ndarray]

    def __post_init__(self) -> None:
        missing = [k for k in TERM_NAMES if k not in self.terms]
        if missing:
            raise DeltarodError(f"torque terms missing: {', '.join(missing)}")

    def __getitem__(self, name: str) -> np.ndarray:
        return self.terms[name]

    @property
    def total(self) -> np.ndarray:
        """Sum of all terms (N, 3) N·m."""
        return np.sum([self.terms[k] for k in TERM_NAMES], axis=0)

    def group(self, name: str) -> np.ndarray:
        """Gravity + inertia (+ damping for the rod) of a body group (N, 3) N·m."""
        keys = [k for k in TERM_NAMES if k.startswith(name + "_")]
        return np.sum([self.terms[k] for k in keys], axis=0)

    @property
    def header(self) -> list[str]:
        return ["t"] + [f"{k}_{i}" for i in (1, 2, 3) for k in TERM_NAMES]

    def table(self) -> np.ndarray:
        """(N, 1 + 30) in :attr:`header` order."""
        return np.column_stack([self.t] + [self.terms[k][:, i] for i in range(3) for k in TERM_NAMES])

    def write(self, path: str | Path) -> None:
        """The specification's torque-terms CSV, atomically."""
        write_csv(path, self.header, self.table())


def read_terms(path: str | Path) -> TorqueTerms:
    """Read a torque-terms CSV (columns found by name)."""
    cols = read_csv(path, ["t"] + [f"{k}_{i}" for i in (1, 2, 3) for k in TERM_NAMES])
    return TorqueTerms(cols["t"], {k: np.column_stack([cols[f"{k}_{i}"] for i in (1, 2, 3)]) for k in TERM_NAMES})
