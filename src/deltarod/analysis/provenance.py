"""Where a run's numbers come from: the versions of deltarod and of the libraries that computed them, and a hash
of the run's inputs (parameters, motion, campaign file)."""

from __future__ import annotations

import hashlib
import json
import platform
from pathlib import Path

import numpy as np
import pinocchio

from .. import __version__
from ..core import optional

#: The package's folder (src/deltarod).
PACKAGE_DIR = Path(__file__).resolve().parents[1]


def inputs_hash(*parts: object) -> str:
    """SHA-256 of what a run was computed from (not of the code): each part is text, bytes, a numpy array (its
    dtype, shape and bytes) or anything JSON can write (e.g. a parameter mapping). Two runs with the same hash
    had the same inputs; whether the code still gives the same numbers is checked by regenerating them
    (tests/test_report.py compares the committed campaign's metrics with a fresh run's)."""
    h = hashlib.sha256()
    for part in parts:
        if isinstance(part, np.ndarray):
            data = f"{part.dtype.str}{part.shape}".encode() + np.ascontiguousarray(part).tobytes()
        elif isinstance(part, bytes):
            data = part
        elif isinstance(part, str):
            data = part.encode()
        else:
            data = json.dumps(part, sort_keys=True).encode()
        h.update(len(data).to_bytes(8, "little") + data)
    return h.hexdigest()


def versions() -> dict[str, str]:
    """The versions of deltarod, Pinocchio, numpy, Python and MuJoCo (or how to install it)."""
    out = {
        "deltarod": __version__,
        "pinocchio": pinocchio.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }
    mujoco = optional.available("mujoco")
    out["mujoco"] = (
        mujoco.__version__
        if mujoco is not None
        else f"not installed ({optional.install_hint('mujoco')} for the engine cross-check)"
    )
    return out
