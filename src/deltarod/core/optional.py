"""The optional dependencies: imported when a feature needs them, with the way to install them when missing.

deltarod runs without them; a feature that needs one says so in one line (a :class:`~deltarod.core.errors.DeltarodError`
naming the pip command), and a feature that can do without (the parquet format of a study table, the cross-check
of the meshcat server's sockets) asks :func:`available`. These are the only imports deltarod makes inside a
function (tests/test_architecture.py checks it).
"""

from __future__ import annotations

import importlib
from types import ModuleType

from .errors import DeltarodError

#: Each optional module: the pip argument that installs it (an extra of deltarod where there is one).
INSTALL = {
    "mujoco": "'deltarod[mujoco]'",
    "dask.distributed": "'deltarod[distributed]'",
    "pyarrow": "'deltarod[parquet]'",
    "pyarrow.parquet": "'deltarod[parquet]'",
    "pyarrow.csv": "'deltarod[parquet]'",
    "pandas": "pandas",
    "psutil": "psutil",
    "casadi": "'deltarod[export]'",
}


def install_hint(module: str) -> str:
    """``pip install ...`` for an optional module of :data:`INSTALL`."""
    return f"pip install {INSTALL[module]}"


def available(module: str) -> ModuleType | None:
    """The optional ``module`` (a key of :data:`INSTALL`), or None when it cannot be imported."""
    if module not in INSTALL:
        raise KeyError(f"internal: {module!r} is not an optional dependency of deltarod")
    try:
        return importlib.import_module(module)
    except ImportError:
        return None


def require(module: str, what: str) -> ModuleType:
    """The optional ``module``, or a DeltarodError: ``what`` needs it, and how to install it."""
    if module not in INSTALL:
        raise KeyError(f"internal: {module!r} is not an optional dependency of deltarod")
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        package = module.split(".")[-1] if module.startswith("dask.") else module.split(".")[0]
        raise DeltarodError(
            f"{what} needs the {package} package, which is not installed ({exc}); install it with: {install_hint(module)}"
        ) from None
