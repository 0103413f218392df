"""What colours the arms and draws the arrow, from the models: the arm torques of a model (or their difference)
and the rod's force on the platform."""

from __future__ import annotations

import numpy as np

from ..core.errors import DeltarodError
from ..models import paper_model, reference

COLOR_BY = ("none", "reference", "paper", "difference")


def arm_torques(color_by: str, params, traj, ref=None) -> np.ndarray | None:
    """Torques (N, 3) N·m that colour the arms: ``none`` (None), ``reference``, ``paper`` (the paper's model)
    or ``difference`` (paper minus reference)."""
    if color_by not in COLOR_BY:
        raise DeltarodError(f"colour by {color_by!r}: expected one of {', '.join(COLOR_BY)}")
    if color_by == "none":
        return None
    tau_ref = None
    if color_by in ("reference", "difference"):
        if ref is None:
            ref = reference.build(params)
        tau_ref = ref.torques(traj)
        if color_by == "reference":
            return tau_ref
    tau_paper = np.asarray(paper_model.terms(params, traj).total, dtype=float)
    return tau_paper if color_by == "paper" else tau_paper - tau_ref


def rod_force(params, traj) -> np.ndarray:
    """The rod's force on the platform (N, 3) N, from the paper's model."""
    return np.asarray(paper_model.rod_state(params, traj).F, dtype=float)
