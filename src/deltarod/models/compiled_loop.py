"""The closed-loop walk compiled: the per-sample walk of :class:`~deltarod.models.closed_loop.Follower` (second-order
prediction, Newton on the closures, velocity map, accelerations, the same checks on every row and the same branch
test) in C, on the tree arrays of :mod:`deltarod.models.batched_kinematics`, for the robots
:mod:`deltarod.models.batched_loop` handles.

The C (:data:`~deltarod.models.compiled_loop_c.SOURCE`) is built once per source by the system's compiler
(:mod:`deltarod.core.cbuild`) into deltarod's cache folder (``$DELTAROD_CACHE``, else ``$XDG_CACHE_HOME/deltarod``,
else ``~/.cache/deltarod``), written whole under a name holding the source's hash. Without a compiler, or where the
build fails, :func:`library` is None and the numpy path is used: the results are the same to round-off either
way (tests/test_compiled_loop.py).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np

from ..core.cbuild import STRICT_FLAGS, compile_library
from ..core.errors import DeltarodError
from . import batched_loop as BL
from .compiled_loop_c import SOURCE

_KIND = {"R": 1, "P": 2, "S": 3, "F": 4}
#: The walk's build: strict C99, -O3 (17 % faster than -O2 here, the same results bit for bit; never -ffast-math).
FLAGS = STRICT_FLAGS + ("-O3",)
_P = np.ctypeslib.ndpointer
_state: dict[str, ctypes.CDLL | None] = {}


def cache_folder() -> Path:
    """Where deltarod keeps what it builds for itself."""
    if os.environ.get("DELTAROD_CACHE"):
        return Path(os.environ["DELTAROD_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "deltarod"


def library() -> ctypes.CDLL | None:
    """The compiled walk (built on first use), or None where it cannot be built (no compiler, a failed build)."""
    if "lib" in _state:
        return _state["lib"]
    lib = None
    try:
        digest = hashlib.sha256((SOURCE + " ".join(FLAGS)).encode()).hexdigest()[:16]
        folder = cache_folder()
        so = folder / f"closed_loop_walk-{digest}.so"
        if not so.exists():
            folder.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=folder) as tmp:
                c = Path(tmp) / "walk.c"
                c.write_text(SOURCE)
                built = compile_library(c, Path(tmp) / "walk.so", FLAGS)
                os.replace(built, so)  # whole or not at all
        lib = ctypes.CDLL(str(so))
        f = lib.dr_walk
        ints, reals = _P(np.int32, flags="C"), _P(np.float64, flags="C")
        f.argtypes = [ints, reals, reals, reals, ints, ctypes.c_int, *[reals] * 4, ctypes.c_double, ctypes.c_double, ctypes.c_int]
        f.argtypes += [reals] * 5
        f.restype = ctypes.c_int
    except (DeltarodError, OSError):
        lib = None
    _state["lib"] = lib
    return lib


class Walk:
    """The compiled walk of one prepared loop (:func:`deltarod.models.batched_loop.prepare`)."""

    def __init__(self, pr: BL.Prepared, lib: ctypes.CDLL):
        self.pr, self.lib = pr, lib
        tree = pr.tree
        ns = tree.nslots
        kind, parent, iq, iv = (np.zeros(ns, dtype=np.int32) for _ in range(4))
        D = np.zeros((ns, 3, 16))
        axis = np.zeros((ns, 3))
        for g in tree.groups:
            sl = slice(g.start, g.stop)
            kind[sl], parent[sl], iq[sl], iv[sl] = _KIND[g.kind], g.parents, g.iq, g.iv
            D[sl, 0], D[sl, 1], D[sl, 2] = g.D0.reshape(-1, 16), g.D1.reshape(-1, 16), g.D2.reshape(-1, 16)
            axis[sl] = g.axes
        n_act, n_pas, k = len(pr.act), len(pr.pas), len(pr.rows)
        self.ints = np.array([tree.nq, tree.nv, ns, len(pr.pts.slot), pr.n_closures, len(pr.cols), n_act, n_pas, k], np.int32)
        self.arrays = np.concatenate(
            [kind, parent, iq, iv, pr.pts.slot, pr.pair_pt, pr.cols, pr.act, pr.act_q, pr.pas, pr.rows]
        ).astype(np.int32)
        self.D, self.axis, self.pt_p = np.ascontiguousarray(D), np.ascontiguousarray(axis), np.ascontiguousarray(pr.pts.p)
        nc3 = 3 * pr.n_closures
        rest = 8 * (k * k + 6 * nc3 + 12 * ns + 3 * len(pr.pts.slot) + 64)
        self.work_size = 16 * ns + 3 * len(pr.pts.slot) + nc3 + 6 * tree.nv + nc3 * tree.nv + k * k + tree.nv + tree.nq + rest
        self.work_size += tree.nv + k + 8  # the integers after it

    def follow(
        self, q0: np.ndarray, t: np.ndarray, qa: np.ndarray, va: np.ndarray, aa: np.ndarray, branch_jump: float
    ) -> BL.Result:
        """As :func:`deltarod.models.batched_loop.follow`: all joints' motion from the first sample's configuration
        q0 (nq,), trusted for the samples ``[0, good)``."""
        N, n, tree = len(t), qa.shape[1], self.pr.tree
        Q = np.zeros((N, tree.nq))
        Q[0] = q0
        V, A = np.zeros((N, tree.nv)), np.zeros((N, tree.nv))
        G = np.zeros((N, tree.nv, n))
        work = np.zeros(self.work_size)
        c = np.ascontiguousarray
        good = self.lib.dr_walk(
            self.ints, self.D, self.axis, self.pt_p, self.arrays, N, c(t, dtype=float), c(qa, dtype=float),
            c(va, dtype=float), c(aa, dtype=float), float(branch_jump), BL.TOL, 30, Q, V, A, G, work,
        )  # fmt: skip
        return BL.Result(Q, V, A, G, int(good))


def walk(pr: BL.Prepared | None) -> Walk | None:
    """The compiled walk for a prepared loop, or None (no loop the batched path handles, or no compiled library)."""
    lib = library() if pr is not None else None
    return Walk(pr, lib) if pr is not None and lib is not None else None
