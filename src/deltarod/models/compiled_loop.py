"""The closed-loop walk compiled: the per-sample walk of :class:`~deltarod.models.closed_loop.Follower` (second-order
prediction, Newton on the closures, velocity map, accelerations, the same checks on every row and the same branch
test) in C, on the tree arrays of :mod:`deltarod.models.batched_kinematics`, for the robots
:mod:`deltarod.models.batched_loop` handles.

The C (:data:`~deltarod.models.compiled_loop_c.SOURCE`) is built once per source by the system's compiler
(:mod:`deltarod.core.cbuild`) into deltarod's cache folder (``$DELTAROD_CACHE``, else ``$XDG_CACHE_HOME/deltarod``,
else ``~/.cache/deltarod``), written whole under a name holding the source's hash. Without a compiler, or where the
build fails, :func:`library` is None and the numpy path is used: the results are the same to round-off either
way (tests/test_compiled_loop.py). A long motion is walked in segments on several threads (:meth:`Walk.follow`).
"""

from __future__ import annotations

import concurrent.futures as cf
import ctypes
import dataclasses
import hashlib
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from ..core.cbuild import STRICT_FLAGS, compile_library
from ..core.errors import DeltarodError
from . import batched_kinematics as BK
from . import batched_loop as BL
from .compiled_loop_c import SOURCE

_KIND = {"R": 1, "P": 2, "S": 3, "F": 4}
#: The walk's build: strict C99, -O3 (17 % faster than -O2 here, the same results bit for bit; never -ffast-math).
FLAGS = STRICT_FLAGS + ("-O3",)
_P = np.ctypeslib.ndpointer
#: The fewest samples walked in segments on several threads (:meth:`Walk.follow`).
SEGMENT_SAMPLES = 16_384
#: The coarse walk that finds the segments' starts takes every COARSE-th sample.
COARSE = 64
#: Largest distance (rad, m; per passive joint) between a segment's start and where the walk before it arrives at the
#: same sample: both are solves of the same closures to 1e-13 m, so more than round-off is another assembly mode.
JUNCTION = 1e-9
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
        self,
        q0: np.ndarray,
        t: np.ndarray,
        qa: np.ndarray,
        va: np.ndarray,
        aa: np.ndarray,
        branch_jump: float,
        threads: int = 1,
    ) -> BL.Result:
        """As :func:`deltarod.models.batched_loop.follow`: all joints' motion from the first sample's configuration
        q0 (nq,), trusted for the samples ``[0, good)``.

        A motion of :data:`SEGMENT_SAMPLES` or more is walked in ``threads`` segments at once (the C runs without
        the GIL). Each segment starts where a first, coarse walk (every :data:`COARSE`-th sample, no branch test)
        reached, and each junction is checked: the walk before it must arrive within :data:`JUNCTION` of that
        start, so every segment continues the assembly mode the first one follows. Where the coarse walk or a
        junction fails, the motion is walked whole, as with one thread. Either way each sample is a converged solve
        of its closures with the same checks; the two ways agree to round-off (tests/test_compiled_loop.py)."""
        N = len(t)
        if threads < 2 or N < SEGMENT_SAMPLES:
            return self._walk(q0, t, qa, va, aa, branch_jump)
        starts = [(N * i // threads) // COARSE * COARSE for i in range(threads)]
        coarse = np.arange(0, starts[-1] + 1, COARSE)
        # no branch test on the coarse walk (64 ms apart, its predictions are far off): the junctions are its test
        walked = self._walk(q0, t[coarse], qa[coarse], va[coarse], aa[coarse], math.inf)
        if walked.good < len(coarse):
            return self._walk(q0, t, qa, va, aa, branch_jump)
        firsts = [q0] + [walked.Q[k // COARSE] for k in starts[1:]]
        ends = starts[1:] + [N - 1]  # each segment walks to the next one's start, inclusive: the junction

        def segment(i: int) -> BL.Result:
            sl = slice(starts[i], ends[i] + 1)
            return self._walk(firsts[i], t[sl], qa[sl], va[sl], aa[sl], branch_jump)

        with cf.ThreadPoolExecutor(threads) as pool:
            parts = list(pool.map(segment, range(threads)))
        tree, pas = self.pr.tree, self.pr.pas
        Q, V, A, G = (np.empty((N, *x.shape[1:])) for x in (parts[0].Q, parts[0].V, parts[0].A, parts[0].G))
        out = BL.Result(Q, V, A, G, N)
        for i, part in enumerate(parts):
            k0, k1 = starts[i], ends[i] + 1
            for name in ("Q", "V", "A", "G"):
                getattr(out, name)[k0:k1] = getattr(part, name)
            if part.good < k1 - k0:
                return dataclasses.replace(out, good=k0 + part.good)
            if i + 1 < threads:
                gap = BK.distance(tree, part.Q[-1:], firsts[i + 1][None, :])[0, pas].max(initial=0.0)
                if not gap <= JUNCTION:
                    return self._walk(q0, t, qa, va, aa, branch_jump)
        return out

    def _walk(
        self, q0: np.ndarray, t: np.ndarray, qa: np.ndarray, va: np.ndarray, aa: np.ndarray, branch_jump: float
    ) -> BL.Result:
        """The walk from q0 over every sample, in one call of the C."""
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
