"""deltarod: how right is a simplified dynamics model of a Delta robot with a telescopic rod?

The exact reference (URDF tree + loop closures, Pinocchio) against the model of Zhang et al. (2022).
"""

from importlib.metadata import PackageNotFoundError, version

from .core.errors import DeltarodError, UnreachableError
from .core.params import Params, preset
from .core.params import load as load_params
from .core.trajectories import Trajectory
from .core.trajectories import standard as standard_trajectory

try:
    __version__ = version("deltarod")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"

__all__ = [
    "DeltarodError",
    "UnreachableError",
    "Params",
    "Trajectory",
    "load_params",
    "preset",
    "standard_trajectory",
    "__version__",
]
