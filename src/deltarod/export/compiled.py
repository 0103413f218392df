"""Generated C, compiled and called from Python: :func:`~deltarod.core.cbuild.compile_library` runs the system's C compiler on a
``<name>.c`` (strict C99, warnings as errors), :class:`Compiled` loads the shared library with ctypes and calls its
functions one sample at a time, as a controller would, and :func:`build` does both for an :class:`~deltarod.export.Export`.

This is how deltarod proves the C equal to its Python models (tests/test_export.py) and how ``deltarod control``
runs its feedforward through the compiled function.
"""

from __future__ import annotations

import ctypes
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.cbuild import compile_library
from ..core.errors import DeltarodError, UnreachableError
from ..core.trajectories import Trajectory
from ..models import registry
from ..robots.delta_rod import kinematics
from . import ccode
from .source import Export

_D3 = ctypes.POINTER(ctypes.c_double)


@dataclass(frozen=True)
class Compiled:
    """The functions of a compiled export: ``name`` (the C prefix) in the shared library at ``path``."""

    name: str
    path: Path
    lib: ctypes.CDLL = field(repr=False, compare=False)

    @classmethod
    def load(cls, path: str | Path, name: str) -> Compiled:
        """The library at ``path`` holding the functions ``<name>_torques``, ``<name>_torques_joints``, ``<name>_joints`` and
        ``<name>_error``."""
        lib = ctypes.CDLL(str(Path(path).resolve()))
        for fn in ("torques", "torques_joints"):
            f = getattr(lib, f"{name}_{fn}")
            f.argtypes = [_D3, _D3, _D3, _D3]
            f.restype = ctypes.c_int
        joints = getattr(lib, f"{name}_joints")
        joints.argtypes = [_D3] * 6
        joints.restype = ctypes.c_int
        err = getattr(lib, f"{name}_error")
        err.argtypes = [ctypes.c_int]
        err.restype = ctypes.c_char_p
        return cls(name, Path(path), lib)

    def error(self, code: int) -> str:
        """What the return code ``code`` means (the library's own text)."""
        return getattr(self.lib, f"{self.name}_error")(code).decode()

    def _call(self, fn: str, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x, y, z = (np.ascontiguousarray(np.asarray(w, dtype=float).reshape(-1, 3)) for w in (x, y, z))
        if not x.shape == y.shape == z.shape:
            raise DeltarodError(f"the three inputs must have one shape (N, 3), got {x.shape}, {y.shape}, {z.shape}")
        f = getattr(self.lib, f"{self.name}_{fn}")
        n = x.shape[0]
        tau = np.zeros((n, 3))
        codes = np.zeros(n, dtype=int)
        for i in range(n):
            codes[i] = f(x[i].ctypes.data_as(_D3), y[i].ctypes.data_as(_D3), z[i].ctypes.data_as(_D3), tau[i].ctypes.data_as(_D3))
        return codes, tau

    def torques(self, p, v, a) -> tuple[np.ndarray, np.ndarray]:
        """Return codes (N,) and torques (N, 3) N·m for platform positions, velocities, accelerations (N, 3), one
        ``<name>_torques`` call per sample."""
        return self._call("torques", p, v, a)

    def torques_joints(self, q, dq, ddq) -> tuple[np.ndarray, np.ndarray]:
        """Return codes (N,) and torques (N, 3) N·m for motor angles, rates, accelerations (N, 3), one
        ``<name>_torques_joints`` call per sample."""
        return self._call("torques_joints", q, dq, ddq)

    def joints(self, p, v, a) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return codes (N,) and the motor angles, rates and accelerations (each (N, 3): rad, rad/s, rad/s²) of
        platform motions (N, 3), one ``<name>_joints`` call per sample."""
        p, v, a = (np.ascontiguousarray(np.asarray(w, dtype=float).reshape(-1, 3)) for w in (p, v, a))
        if not p.shape == v.shape == a.shape:
            raise DeltarodError(f"the three inputs must have one shape (N, 3), got {p.shape}, {v.shape}, {a.shape}")
        f = getattr(self.lib, f"{self.name}_joints")
        out = [np.zeros_like(p) for _ in range(3)]
        codes = np.zeros(len(p), dtype=int)
        for i in range(len(p)):
            codes[i] = f(*(w[i].ctypes.data_as(_D3) for w in (p, v, a, *out)))
        return codes, out[0], out[1], out[2]

    def along(self, traj: Trajectory) -> np.ndarray:
        """Torques (N, 3) N·m along ``traj``, one call per sample; the first sample the function refuses raises
        (:class:`~deltarod.core.errors.UnreachableError` for a pose out of reach, else a DeltarodError), naming it."""
        codes, tau = self.torques(traj.p, traj.v, traj.a)
        bad = np.flatnonzero(codes)
        if bad.size:
            n = int(bad[0])
            code = int(codes[n])
            msg = (
                f"the compiled {self.name} refused sample {n} (t = {traj.t[n]:.6g} s) of {traj.name!r}: "
                f"code {code}, {self.error(code)}"
            )
            if any(e.value == code and e.unreachable for e in ccode.ERRORS):
                raise UnreachableError(msg, n, float(traj.t[n]))
            raise DeltarodError(msg)
        return tau


def build(export: Export) -> Compiled:
    """Compile the export in a temporary folder and load it; the folder is removed once the library is loaded (the
    loaded library stays valid)."""
    d = Path(tempfile.mkdtemp(prefix=f"deltarod-{export.name}-"))
    try:
        for fname, text in export.files().items():
            (d / fname).write_text(text)
        lib = compile_library(d / f"{export.name}.c", d / f"lib{export.name}.so")
        return Compiled.load(lib, export.name)
    finally:
        shutil.rmtree(d, ignore_errors=True)


#: How closely the compiled code must equal the Python model (relative, per sample; see :class:`Difference`): both
#: compute in double precision, so they agree to round-off (measured: below 1e-13).
EQUAL = 1e-12
#: Below this torque (N·m) a sample's difference is measured against it instead (a robot at rest without gravity).
TORQUE_FLOOR = 1e-6


@dataclass(frozen=True)
class Difference:
    """The compiled function against the Python model along a motion: the largest ``relative`` difference over the
    samples (each sample's largest |tau_C - tau_Python| over its largest |tau_Python|, or :data:`TORQUE_FLOOR`),
    the largest ``absolute`` one (N·m), at ``sample``, over ``samples`` samples."""

    relative: float
    absolute: float
    sample: int
    samples: int


def difference(got: np.ndarray, want: np.ndarray) -> Difference:
    """:class:`Difference` of torques ``got`` (N, 3) against ``want`` (N, 3), N·m."""
    d = np.abs(got - want).max(axis=1)
    rel = d / np.maximum(np.abs(want).max(axis=1), TORQUE_FLOOR)
    n = int(np.argmax(rel))
    return Difference(float(rel[n]), float(d.max()), n, int(len(d)))


def python_torques(export: Export, traj: Trajectory, rates: np.ndarray | None = None) -> np.ndarray:
    """The Python model's torques (N, 3) N·m the export must equal: the registered model, with the export's switches;
    with ``rates`` (N, 3) rad/s, its friction taken at those motor rates (as the joint-space entry point takes it at
    the rates it is given: the sign of f_c sign(dtheta) must not be decided by the round-off of a conversion)."""
    model = registry.get(export.model)
    if rates is None:
        return model.total(export.params, traj, export.fix)
    terms = model.compute(export.params, traj, export.fix)
    p = export.params
    rest = np.sum([terms[k] for k in terms.names if k != "friction"], axis=0)
    return rest + (p.f_v * rates + p.f_c * np.sign(rates))


def compare(compiled: Compiled, export: Export, traj: Trajectory, joints: bool = False) -> Difference:
    """The compiled ``export`` against its Python model along ``traj`` (reachable), called with the platform's
    motion; or, with ``joints``, with the motors' motion (inverse kinematics of ``traj``), against the Python model
    along the platform motion that Python makes of it (:func:`deltarod.robots.delta_rod.kinematics.platform_motion`),
    its friction at the motors' rates (:func:`python_torques`)."""
    rates = None
    if joints:
        jm = kinematics.trajectory_joints(export.params, traj)
        codes, tau = compiled.torques_joints(jm.theta, jm.dtheta, jm.ddtheta)
        p, v, a = kinematics.platform_motion(export.params, jm.theta, jm.dtheta, jm.ddtheta, traj.t)
        traj, rates = Trajectory(traj.t, p, v, a, name=traj.name), jm.dtheta
    else:
        codes, tau = compiled.torques(traj.p, traj.v, traj.a)
    if codes.any():
        n = int(np.flatnonzero(codes)[0])
        raise DeltarodError(f"the compiled {compiled.name} refused sample {n} of {traj.name!r}: {compiled.error(int(codes[n]))}")
    return difference(tau, python_torques(export, traj, rates))
