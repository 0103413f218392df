"""Where a run's numbers come from: the versions of deltarod and of the libraries that computed them, and a hash
of the code that makes a report (a committed report whose hash differs from the code's is stale)."""

from __future__ import annotations

import hashlib
import platform
from pathlib import Path

import numpy as np
import pinocchio

from .. import __version__
from ..core import optional

#: The package's folder (src/deltarod).
PACKAGE_DIR = Path(__file__).resolve().parents[1]

#: The modules whose code makes a report: the import closure of :mod:`deltarod.reporting.report` and
#: :mod:`deltarod.reporting.campaign` (a test checks the list against the sources), and the meshcat server that
#: draws its animation. A committed report is stale when their hash changes.
REPORT_MODULES = (
    "deltarod", "deltarod.core.errors", "deltarod.core.figures", "deltarod.core.files", "deltarod.core.limits",
    "deltarod.core.optional", "deltarod.core.output", "deltarod.core.params", "deltarod.core.terms",
    "deltarod.core.trajectories", "deltarod.robots.delta_rod.description", "deltarod.robots.delta_rod.kinematics",
    "deltarod.robots.delta_rod.mjcf", "deltarod.robots.delta_rod.rod", "deltarod.robots.delta_rod.workspace",
    "deltarod.models.checks", "deltarod.models.closed_loop", "deltarod.models.mujoco_reference",
    "deltarod.models.paper_model", "deltarod.models.reference", "deltarod.analysis.compare",
    "deltarod.analysis.provenance", "deltarod.viz", "deltarod.viz.meshcat_bridge", "deltarod.reporting.campaign",
    "deltarod.reporting.plots", "deltarod.reporting.report", "deltarod.reporting.tables")


def module_file(name: str) -> Path:
    """The source file of a module of deltarod (``deltarod.core.errors`` -> ``.../deltarod/core/errors.py``)."""
    path = PACKAGE_DIR.joinpath(*name.split(".")[1:])
    return path / "__init__.py" if path.is_dir() else path.with_suffix(".py")


def inputs_hash(extra: str = "") -> str:
    """SHA-256 of the code that makes a report (:data:`REPORT_MODULES`) and ``extra`` (e.g. a campaign file)."""
    h = hashlib.sha256()
    for name in sorted(REPORT_MODULES):
        path = module_file(name)
        h.update(path.relative_to(PACKAGE_DIR).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    h.update(extra.encode())
    return h.hexdigest()


def versions() -> dict[str, str]:
    """The versions of deltarod, Pinocchio, numpy, Python and MuJoCo (or how to install it)."""
    out = {"deltarod": __version__, "pinocchio": pinocchio.__version__, "numpy": np.__version__,
           "python": platform.python_version()}
    mujoco = optional.available("mujoco")
    out["mujoco"] = (mujoco.__version__ if mujoco is not None else
                     f"not installed ({optional.install_hint('mujoco')} for the engine cross-check)")
    return out
