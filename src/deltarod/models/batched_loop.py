"""Following a closed loop along a whole motion at once: Newton on the closures for every sample together, then
the velocity map and the accelerations, vectorized over samples (:mod:`deltarod.models.batched_kinematics`,
:mod:`deltarod.models.batched_lu`).

The per-sample path (:class:`deltarod.models.closed_loop.Follower` in :meth:`deltarod.models.generic.Robot.states`)
walks the samples in order, each Newton solve warm-started from the previous sample. Here Newton runs on many
samples together, coarse to fine (:func:`follow`): every 64th sample from its nearest solved predecessor moved to
first order by the velocity map, then the samples between from quintic Hermite guesses, most of which need no
Newton step. That can only be trusted where the result is the one the per-sample walk would reach, so the same
checks decide: every closure row's residual below the tolerance, ``J_c G = 0`` and ``J_c a + drift = 0`` on every
row, and between consecutive samples no passive joint further than :data:`~deltarod.models.generic.BRANCH_JUMP`
from the second-order prediction (the assembly mode kept). The result says up to which sample it passed them; the
caller continues sample by sample from there (docs/specification.md#any-closed-loop-robot).

It applies to robots whose closures are all 3D points, whose joints :func:`~deltarod.models.batched_kinematics.tree_of`
handles, whose actuated joints are 1-D and without internal freedoms; :func:`prepare` returns None otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import batched_kinematics as BK
from . import batched_lu as LU
from . import closed_loop as CL

#: Newton iterations at most; residual tolerance (m) as the per-sample solve's.
MAX_ITER = 20
TOL = 1e-13


@dataclass(frozen=True)
class Prepared:
    """What the batched path needs of one closed loop: its tree, closure points, the independent rows and the
    elimination plan of the passive block, the actuated and passive columns and position indices."""

    tree: BK.Tree
    pts: BK.Points
    n_closures: int
    rows: np.ndarray
    act: np.ndarray
    pas: np.ndarray
    act_q: np.ndarray
    plan: LU.Plan
    cols: np.ndarray  # (E,) velocity column of each (point, column) pair
    pair_pt: np.ndarray  # (E,) its point
    #: Whether every closure row is independent (no row left out of the solves).
    all_rows: bool
    #: (flat index into J (N, 3 nc nv), pairs) for the pairs of frame1 (+) and of frame2 (-): unique indices in each
    scatter: tuple[tuple[np.ndarray, np.ndarray], ...]


def unsupported(fol: CL.Follower) -> str | None:
    """Why the batched path does not apply to the loop of ``fol`` (a phrase), or None where its structure allows it."""
    cl = fol.cl
    if not cl.frames1:
        return "the robot has no closure"
    if fol.internal:
        return f"it has {fol.internal} internal freedom{'s' if fol.internal != 1 else ''} (the minimum-norm rule is walked)"
    if set(cl.kinds) != {"3d"}:
        return "a closure is 6D"
    if any(cl.actuated_circle):
        return "an actuated joint is continuous (cos, sin)"
    joint = BK.unsupported_joint(cl.model)
    return f"joint {joint} is of a kind the batched kinematics does not handle" if joint else None


def prepare(fol: CL.Follower, q_ref: np.ndarray) -> Prepared | None:
    """The batched path for the loop of ``fol`` (pivots chosen at ``q_ref``), or None where it does not apply
    (:func:`unsupported`, or a passive block not square and regular at ``q_ref``)."""
    cl = fol.cl
    if unsupported(fol) is not None:
        return None
    tree = BK.tree_of(cl.model)
    if tree is None:
        return None
    nc = len(cl.frames1)
    pts = BK.points_of(cl.model, tree, list(cl.frames1) + list(cl.frames2))
    pair_pt, cols = [], []
    for i, j in enumerate(pts.slot):
        for c in np.flatnonzero(tree.support[j]):
            pair_pt.append(i)
            cols.append(c)
    act, pas = np.array(cl.actuated_v), np.array(cl.passive_v)
    rows = np.asarray(fol.rows)
    _, J = fol.evaluate(q_ref)
    pattern = np.zeros((3 * nc, cl.model.nv), dtype=bool)
    for i, c in zip(pair_pt, cols):
        pattern[3 * (i % nc) : 3 * (i % nc) + 3, c] = True
    A = J[np.ix_(rows, pas)]
    if A.shape[0] != A.shape[1]:
        return None
    pl = LU.plan(A, pattern[np.ix_(rows, pas)])
    if pl is None:
        return None
    pair_pt_a, cols_a = np.array(pair_pt), np.array(cols)
    scatter = []
    for first in (True, False):
        e = np.flatnonzero((pair_pt_a < nc) == first)
        dest = (3 * (pair_pt_a[e] % nc)[:, None] + np.arange(3)[None, :]) * cl.model.nv + cols_a[e][:, None]  # (|e|, 3)
        scatter.append((dest.ravel(), e))
    all_rows = bool(np.array_equal(rows, np.arange(3 * nc)))
    return Prepared(tree, pts, nc, rows, act, pas, np.array(cl.actuated_q), pl, cols_a, pair_pt_a, all_rows, tuple(scatter))


def _residual_jacobian(pr: Prepared, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
    """Closure residuals (N, 3 nc) m, the closure Jacobian (N, 3 nc, nv), and the kinematics they came from: the
    points (N, 2 nc, 3) m and the motion columns W, V0 (N, nv, 3)."""
    R, p = BK.placements(pr.tree, Q)
    x = BK.point_positions(pr.pts, R, p)
    N, nc, nv = len(Q), pr.n_closures, pr.tree.nv
    r = (x[:, :nc] - x[:, nc:]).reshape(N, 3 * nc)
    W, V0 = BK.motion_columns(pr.tree, R, p)
    Jg = V0[:, pr.cols] + BK.cross(W[:, pr.cols], x[:, pr.pair_pt])  # (N, E, 3)
    flat = np.zeros((N, 3 * nc * nv))
    (dest1, e1), (dest2, e2) = pr.scatter
    flat[:, dest1] = Jg[:, e1].reshape(N, -1)
    flat[:, dest2] -= Jg[:, e2].reshape(N, -1)
    return r, flat.reshape(N, 3 * nc, nv), (x, W, V0)


@dataclass(frozen=True)
class Result:
    """The batched solve: Q (N, nq), V, A (N, nv), G (N, nv, n), trusted for samples ``[0, good)``."""

    Q: np.ndarray
    V: np.ndarray
    A: np.ndarray
    G: np.ndarray
    good: int


#: Each level of the solve takes every RATIO-th sample of the one below; the top level every TOP_STRIDE-th.
RATIO = 4
TOP_STRIDE = 64


def _levels(N: int) -> list[np.ndarray]:
    """Sample indices of each level, coarsest first: every :data:`TOP_STRIDE`-th sample and the last, then every
    sample a :data:`RATIO` finer stride adds, down to every sample; each level's new samples lie between two of the
    levels above."""
    stride = TOP_STRIDE
    while stride > 1 and stride >= N:
        stride //= RATIO
    out: list[np.ndarray] = []
    done = np.zeros(N, dtype=bool)
    while stride >= 1:
        idx = np.arange(0, N, stride)
        if not out:
            idx = np.union1d(idx, [N - 1])
        new = idx[~done[idx]]
        done[new] = True
        out.append(new)
        stride //= RATIO
    return out


def _hermite(t: np.ndarray, k0: np.ndarray, k1: np.ndarray, t_all: np.ndarray, X: np.ndarray, dX: np.ndarray, ddX: np.ndarray):
    """Quintic Hermite interpolation at times t (m,) between samples k0 and k1 (m,) of X (N, d) with its first and
    second time derivatives."""
    h = (t_all[k1] - t_all[k0])[:, None]
    s = (t - t_all[k0])[:, None] / h
    s2, s3 = s * s, s * s * s
    s4, s5 = s3 * s, s3 * s2
    return (
        (1 - 10 * s3 + 15 * s4 - 6 * s5) * X[k0]
        + (s - 6 * s3 + 8 * s4 - 3 * s5) * h * dX[k0]
        + 0.5 * (s2 - 3 * s3 + 3 * s4 - s5) * h * h * ddX[k0]
        + (10 * s3 - 15 * s4 + 6 * s5) * X[k1]
        + (-4 * s3 + 7 * s4 - 3 * s5) * h * dX[k1]
        + 0.5 * (s3 - 2 * s4 + s5) * h * h * ddX[k1]
    )


def _newton(pr: Prepared, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
    """Newton on the closures from Q (m, nq) (the actuated joints held): the configurations, whether each converged
    (m,), and at them the Jacobian (m, 3 nc, nv) and the kinematics (x, W, V0), from the last evaluation."""
    nv = pr.tree.nv
    r, J, (x, W, V0) = _residual_jacobian(pr, Q)
    conv = np.abs(r).max(axis=1) < TOL
    if conv.all():  # the guesses were solutions (most of the finest level's)
        return Q, conv, J, (x, W, V0)
    Q, J, x, W, V0 = Q.copy(), J.copy(), x.copy(), W.copy(), V0.copy()
    todo, r = np.flatnonzero(~conv), r[~conv]
    Jt = J[todo]
    for _ in range(MAX_ITER):
        F = LU.factor(pr.plan, _block(pr, Jt, pr.pas))
        dv = np.zeros((len(todo), nv))
        dv[:, pr.pas] = -LU.solve(F, r[:, pr.rows, None])[..., 0]
        fine = np.all(np.isfinite(dv), axis=1)
        todo, dv = todo[fine], dv[fine]
        if not todo.size:
            break
        Q[todo] = BK.integrate(pr.tree, Q[todo], dv)
        r, Jt, (xt, Wt, Vt) = _residual_jacobian(pr, Q[todo])
        done = np.abs(r).max(axis=1) < TOL
        k = todo[done]
        conv[k], J[k], x[k], W[k], V0[k] = True, Jt[done], xt[done], Wt[done], Vt[done]
        todo, r, Jt = todo[~done], r[~done], Jt[~done]
        if not todo.size:
            break
    return Q, conv, J, (x, W, V0)


def _block(pr: Prepared, J: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """The independent rows of J (m, rows, nv) at the columns ``cols``."""
    return J[:, :, cols] if pr.all_rows else J[:, pr.rows][:, :, cols]


def _complete(pr: Prepared, J: np.ndarray, kin: tuple, va: np.ndarray, aa: np.ndarray) -> tuple[np.ndarray, ...]:
    """The velocity map G (m, nv, n), velocities V and accelerations A (m, nv) at converged configurations from
    their Jacobians J and kinematics, and whether each passed the checks on every closure row (m,)."""
    x, W, V0 = kin
    m, n, nv, nc = len(J), va.shape[1], pr.tree.nv, pr.n_closures
    F = LU.factor(pr.plan, _block(pr, J, pr.pas))
    G = np.zeros((m, nv, n))
    G[:, pr.act, np.arange(n)] = 1.0
    G[:, pr.pas] = -LU.solve(F, _block(pr, J, pr.act))
    ok = np.abs(J @ G).max(axis=(1, 2), initial=0.0) <= 1e-7 * np.maximum(np.abs(J).max(axis=(1, 2)), 1.0)
    V = np.einsum("nvk,nk->nv", G, va)
    A = np.zeros((m, nv))
    A[:, pr.act] = aa
    w, v0, al, a0 = BK.spatial_motion(pr.tree, W, V0, V, A)
    acc = BK.point_accelerations(pr.pts, x, w, v0, al, a0)
    drift = (acc[:, :nc] - acc[:, nc:]).reshape(m, 3 * nc)
    A[:, pr.pas] = -LU.solve(F, (drift if pr.all_rows else drift[:, pr.rows])[..., None])[..., 0]
    # J_c a + drift = 0 on every row (the rows left out of the solve included)
    miss = np.abs(np.einsum("nrv,nv->nr", J[:, :, pr.pas], A[:, pr.pas]) + drift).max(axis=1)
    ok &= miss <= 1e-8 * (1.0 + np.abs(drift).max(axis=1))
    ok &= np.all(np.isfinite(A), axis=1) & np.all(np.isfinite(V), axis=1)
    return G, V, A, ok


#: Samples solved together at most (longer motions go in blocks, each from the last sample of the one before):
#: the arrays of a block (~16 kB a sample) then stay within the processor's caches.
CHUNK = 1024
#: Rounds of the top level at most (each continues from the samples the round before solved).
TOP_ROUNDS = 8


def follow(
    pr: Prepared,
    fol: CL.Follower,
    q0: np.ndarray,
    t: np.ndarray,
    qa: np.ndarray,
    va: np.ndarray,
    aa: np.ndarray,
    branch_jump: float,
) -> Result:
    """All joints' motion along the actuated motion qa, va, aa (N, n) at times t (N,) s from the first sample's
    configuration q0 (nq,), assembled, in its assembly mode.

    Coarse to fine (:func:`_levels`). A sample of the top level starts from the nearest solved sample before it,
    moved to first order by the velocity map there, ``q_k ⊕ G_k (q_act - q_act,k)``; the first round goes from
    sample 0, and where one fails the next round goes on from the samples solved before it. A sample of a finer
    level starts from the quintic Hermite interpolation of its two neighbours of the levels above (configuration,
    velocity, acceleration), close enough at 1 kHz that most need no Newton step, or, where Newton fails from there,
    from its nearer neighbour to first order."""
    N, n, nq, nv = len(qa), qa.shape[1], len(q0), pr.tree.nv
    Q, V, A = np.zeros((N, nq)), np.zeros((N, nv)), np.zeros((N, nv))
    G = np.zeros((N, nv, n))
    dQ, ddQ = np.zeros((N, nq)), np.zeros((N, nq))
    ok = np.zeros(N, dtype=bool)

    def solve(idx: np.ndarray, guess: np.ndarray, rates: bool = True) -> np.ndarray:
        """Newton and the completion at samples idx from the guesses; stores what passes (and its configuration's
        rates, for the Hermite guesses of a finer level); returns that mask."""
        guess[:, pr.act_q] = qa[idx]
        q, conv, J, kin = _newton(pr, guess)
        q = BK.unwrapped(pr.tree, q, guess)  # a Newton run that went far may come back a whole turn away
        g, v, a, good = _complete(pr, J, kin, va[idx], aa[idx])
        good &= conv
        k = idx[good]
        Q[k], V[k], A[k], G[k], ok[k] = q[good], v[good], a[good], g[good], True
        if rates:
            dQ[k], ddQ[k] = BK.configuration_rates(pr.tree, q[good], v[good], a[good])
        return good

    def first_order(idx: np.ndarray, k0: np.ndarray) -> np.ndarray:
        return BK.integrate(pr.tree, Q[k0], np.einsum("nvk,nk->nv", G[k0], qa[idx] - qa[k0]))

    levels = _levels(N)
    if not solve(np.array([0]), q0[None, :].copy())[0]:
        return Result(Q, V, A, G, 0)  # the actuators cannot move independently there: the per-sample path says so
    pending = levels[0][levels[0] != 0]
    for _ in range(TOP_ROUNDS):
        if not pending.size:
            break
        known = np.flatnonzero(ok)
        good = solve(pending, first_order(pending, known[np.searchsorted(known, pending) - 1]))
        first_bad = int(np.argmin(good)) if not good.all() else len(good)
        ok[pending[first_bad:]] = False  # beyond a failure the next round starts again from what was solved
        pending = pending[first_bad:]
        if first_bad == 0:
            break
    for level, idx in enumerate(levels[1:], start=2):
        finer = level < len(levels)  # a level below this one will interpolate between its samples
        known = np.flatnonzero(ok)
        if not known.size:
            break
        pos = np.clip(np.searchsorted(known, idx), 1, len(known) - 1)
        k0, k1 = known[pos - 1], known[pos]
        inside = (k0 < idx) & (idx < k1)
        idx, k0, k1 = idx[inside], k0[inside], k1[inside]
        good = solve(idx, BK.normalized(pr.tree, _hermite(t[idx], k0, k1, t, Q, dQ, ddQ)), finer)
        if not good.all():
            idx, k0, k1 = idx[~good], k0[~good], k1[~good]
            near = np.where(t[idx] - t[k0] <= t[k1] - t[idx], k0, k1)
            solve(idx, first_order(idx, near), finer)
    failed = ~ok
    # the assembly mode kept: each sample within branch_jump of the previous one's second-order prediction
    if N > 1:
        h = np.diff(t)[:, None]
        pred = BK.integrate(pr.tree, Q[:-1], h * V[:-1] + 0.5 * h * h * A[:-1])
        jump = BK.distance(pr.tree, pred, Q[1:])[:, pr.pas].max(axis=1, initial=0.0)
        failed[1:] |= ~(jump <= branch_jump)
    good_until = int(np.argmax(failed)) if failed.any() else N
    return Result(Q, V, A, G, good_until)
