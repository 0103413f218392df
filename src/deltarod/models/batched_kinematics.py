"""Kinematics of a Pinocchio tree over many samples at once, in numpy: joint placements, closure points, their
Jacobians, spatial velocities and the closures' acceleration drift, each an array over samples.

Pinocchio's kinematics works on one configuration per call; following a closed loop along a motion needs several
such calls per sample, and their Python cost (~200 µs per sample on the Delta) dwarfs the arithmetic. Here the same
quantities are computed for all N samples together, joints of one depth and kind in one numpy operation. It covers
the joints of the robots deltarod loads: revolute and prismatic (any axis), spherical and free-flyer (quaternion);
:func:`tree_of` returns None for a model with any other joint, whose robots keep the per-sample path.

Conventions are Pinocchio's (docs/specification.md#any-closed-loop-robot): ``oMi = oMparent · jointPlacement ·
joint(q)``; a free flyer's and a spherical joint's velocity is in the joint's frame (linear, then angular), their
positions a translation and a quaternion (x, y, z, w). Spatial quantities are in the world frame at the world
origin: a joint's motion column is (ω, v0) with the velocity of a point x moved by it ``v0 + ω × x``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

#: Pinocchio joints this module handles, by kind: R revolute, P prismatic, S spherical, F free flyer.
_KINDS = {
    "JointModelRX": ("R", (1.0, 0.0, 0.0)),
    "JointModelRY": ("R", (0.0, 1.0, 0.0)),
    "JointModelRZ": ("R", (0.0, 0.0, 1.0)),
    "JointModelRevoluteUnaligned": ("R", None),
    "JointModelPX": ("P", (1.0, 0.0, 0.0)),
    "JointModelPY": ("P", (0.0, 1.0, 0.0)),
    "JointModelPZ": ("P", (0.0, 0.0, 1.0)),
    "JointModelPrismaticUnaligned": ("P", None),
    "JointModelSpherical": ("S", None),
    "JointModelFreeFlyer": ("F", None),
}


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def cross(a: np.ndarray, b: np.ndarray, axis: int = -1) -> np.ndarray:
    """The cross product along ``axis`` (of length 3) of broadcastable arrays (numpy's moves axes and copies)."""
    if axis != -1:
        return np.moveaxis(cross(np.moveaxis(a, axis, -1), np.moveaxis(b, axis, -1)), -1, axis)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


@dataclass(frozen=True)
class Group:
    """Joints of one depth and kind, handled in one operation: they sit at slots ``start:stop`` of the placement
    arrays (their parents at ``parents``), with their first position and velocity indices ``iq``, ``iv``. R and P:
    the local transform ``jointPlacement · joint(q)`` (k, 4, 4) is ``D0 + sin q D1 + (1 - cos q) D2`` (revolute) or
    ``D0 + q D1`` (prismatic); ``axes`` (k, 3) in the joint frames. S and F: ``D0`` is the joint placement."""

    kind: str
    start: int
    stop: int
    parents: np.ndarray
    iq: np.ndarray
    iv: np.ndarray
    axes: np.ndarray
    D0: np.ndarray
    D1: np.ndarray
    D2: np.ndarray


@dataclass(frozen=True)
class Tree:
    """A Pinocchio model's tree as arrays: ``groups`` in an order where parents come first, each joint at a slot of
    the placement arrays (``slot`` (nj,): joint index -> slot; slot 0 the world); ``support`` (slots, nv): the
    velocity columns that move the body at each slot; ``nq``, ``nv``."""

    groups: tuple[Group, ...]
    slot: np.ndarray
    support: np.ndarray
    nq: int
    nv: int

    @property
    def nslots(self) -> int:
        return len(self.support)


def _homogeneous(R: np.ndarray, p: np.ndarray, corner: float = 1.0) -> np.ndarray:
    out = np.zeros(R.shape[:-2] + (4, 4))
    out[..., :3, :3], out[..., :3, 3], out[..., 3, 3] = R, p, corner
    return out


def unsupported_joint(model: pin.Model) -> str | None:
    """The first joint of a kind this module does not handle, as ``name (kind)``; None where it handles them all."""
    for j in range(1, model.njoints):
        if model.joints[j].shortname() not in _KINDS:
            return f"{model.names[j]} ({model.joints[j].shortname()})"
    return None


def tree_of(model: pin.Model) -> Tree | None:
    """The model's tree, or None if a joint is of a kind this module does not handle."""
    nj = model.njoints
    info: dict[int, tuple[str, np.ndarray]] = {}
    depth = np.zeros(nj, dtype=int)
    for j in range(1, nj):
        jm = model.joints[j]
        known = _KINDS.get(jm.shortname())
        if known is None:
            return None
        letter, fixed_axis = known
        axis = np.asarray(jm.extract().axis if fixed_axis is None and letter in "RP" else (fixed_axis or (0.0, 0.0, 1.0)), float)
        info[j] = (letter, axis / np.linalg.norm(axis))
        depth[j] = depth[model.parents[j]] + 1
    order = [0]
    plan = []
    for d in range(1, int(depth.max(initial=0)) + 1):
        for kind in "FSRP":
            jl = [j for j in range(1, nj) if depth[j] == d and info[j][0] == kind]
            if jl:
                plan.append((kind, len(order), jl))
                order += jl
    slot = np.zeros(nj, dtype=int)
    slot[order] = np.arange(nj)
    support = np.zeros((nj, model.nv), dtype=bool)
    for j in range(1, nj):  # parents before children in Pinocchio's order
        jm = model.joints[j]
        support[slot[j]] = support[slot[model.parents[j]]]
        support[slot[j], jm.idx_v : jm.idx_v + jm.nv] = True
    groups = []
    for kind, start, jl in plan:
        axes = np.stack([info[j][1] for j in jl])
        Rg = np.stack([model.jointPlacements[j].rotation for j in jl])
        pg = np.stack([model.jointPlacements[j].translation for j in jl])
        D0 = _homogeneous(Rg, pg)
        D1 = np.zeros_like(D0)
        D2 = np.zeros_like(D0)
        if kind == "R":
            K = np.stack([_skew(a) for a in axes])
            D1[..., :3, :3], D2[..., :3, :3] = Rg @ K, Rg @ K @ K
        elif kind == "P":
            D1[..., :3, 3] = (Rg @ axes[:, :, None])[..., 0]
        groups.append(
            Group(
                kind,
                start,
                start + len(jl),
                slot[[model.parents[j] for j in jl]],
                np.array([model.joints[j].idx_q for j in jl]),
                np.array([model.joints[j].idx_v for j in jl]),
                axes,
                D0,
                D1,
                D2,
            )
        )
    return Tree(tuple(groups), slot, support, model.nq, model.nv)


def quat_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) ordered (x, y, z, w)."""
    x, y, z, w = np.moveaxis(quat, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def quat_step(quat: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The unit quaternions (..., 4) of ``R · exp(w)`` for rotations ``quat`` (..., 4) and local rotation vectors
    ``w`` (..., 3) rad (the right product: ``w`` in the rotated frame, as Pinocchio's integrate)."""
    th = np.linalg.norm(w, axis=-1, keepdims=True)
    half = 0.5 * th
    # sin(θ/2)/θ, by its series below 1e-4 rad (error < 1e-17)
    k = np.where(th > 1e-4, np.sin(half) / np.where(th > 1e-4, th, 1.0), 0.5 - th * th / 48.0)
    b, bw = k * w, np.cos(half)[..., 0]
    a, aw = quat[..., :3], quat[..., 3]
    vec = aw[..., None] * b + bw[..., None] * a + np.cross(a, b)
    out = np.concatenate([vec, (aw * bw - np.einsum("...i,...i->...", a, b))[..., None]], axis=-1)
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def placements(tree: Tree, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World placements of the joints' frames by slot: rotations (N, slots, 3, 3) and origins (N, slots, 3) m, at
    the configurations Q (N, nq) (views into one array of homogeneous transforms)."""
    N = len(Q)
    T = np.empty((N, tree.nslots, 4, 4))
    T[:, 0] = np.eye(4)
    for g in tree.groups:
        if g.kind == "R":
            q = Q[:, g.iq][..., None, None]
            local = g.D0 + np.sin(q) * g.D1 + (1.0 - np.cos(q)) * g.D2
        elif g.kind == "P":
            local = g.D0 + Q[:, g.iq][..., None, None] * g.D1
        elif g.kind == "S":
            local = g.D0 @ _homogeneous(quat_matrix(Q[:, g.iq[:, None] + np.arange(4)]), np.zeros(3))
        else:  # F
            qi = g.iq[:, None]
            local = g.D0 @ _homogeneous(quat_matrix(Q[:, qi + np.arange(3, 7)]), Q[:, qi + np.arange(3)])
        T[:, g.start : g.stop] = T[:, g.parents] @ local
    return T[..., :3, :3], T[..., :3, 3]


def motion_columns(tree: Tree, R: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every velocity column's motion in the world at the origin: angular W (N, nv, 3) rad/s and linear V0
    (N, nv, 3) m/s per unit joint rate (so that a point x of a body it moves gets ``V0 + W × x``)."""
    N = len(R)
    W = np.zeros((N, tree.nv, 3))
    V0 = np.zeros((N, tree.nv, 3))
    for g in tree.groups:
        Rj, pj = R[:, g.start : g.stop], p[:, g.start : g.stop]  # (N, k, 3, 3), (N, k, 3)
        if g.kind in "RP":
            u = (Rj @ g.axes[:, :, None])[..., 0]  # the axis in the world (N, k, 3)
            if g.kind == "R":
                W[:, g.iv] = u
                V0[:, g.iv] = cross(pj, u)
            else:
                V0[:, g.iv] = u
            continue
        ang = g.iv[:, None] + (np.arange(3) if g.kind == "S" else np.arange(3, 6))  # (k, 3) columns
        axes = Rj.swapaxes(2, 3)  # (N, k, c, 3): column c of R, the world direction of local axis c
        W[:, ang] = axes
        V0[:, ang] = cross(pj[:, :, None, :], axes)
        if g.kind == "F":
            V0[:, g.iv[:, None] + np.arange(3)] = axes
    return W, V0


def spatial_motion(tree: Tree, W: np.ndarray, V0: np.ndarray, v: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, ...]:
    """Every body's spatial velocity (ω, v0) and spatial acceleration (α, a0) in the world at the origin, each
    (N, slots, 3), for joint velocities v and accelerations a (N, nv): ``V_j = Σ S_c v_c`` and
    ``A_j = Σ (S_c a_c + (V_j × S_c) v_c)`` over the columns c that move body j (a column fixed in body j changes
    as ``V_j ×`` it)."""
    N, ns = len(v), tree.nslots
    w, v0 = np.zeros((N, ns, 3)), np.zeros((N, ns, 3))
    al, a0 = np.zeros((N, ns, 3)), np.zeros((N, ns, 3))
    for g in tree.groups:
        sl = slice(g.start, g.stop)
        if g.kind in "RP":  # one column each: (N, k, 3) directly
            Wc, Vc = W[:, g.iv], V0[:, g.iv]
            vc, ac = v[:, g.iv][..., None], a[:, g.iv][..., None]
            wj, vj = w[:, g.parents] + Wc * vc, v0[:, g.parents] + Vc * vc
            if g.kind == "R":  # (V_j × S_c): angular ω × W_c, linear ω × V_c + v0 × W_c
                al[:, sl] = al[:, g.parents] + Wc * ac + cross(wj, Wc) * vc
                a0[:, sl] = a0[:, g.parents] + Vc * ac + (cross(wj, Vc) + cross(vj, Wc)) * vc
            else:  # W_c = 0
                al[:, sl] = al[:, g.parents]
                a0[:, sl] = a0[:, g.parents] + Vc * ac + cross(wj, Vc) * vc
            w[:, sl], v0[:, sl] = wj, vj
            continue
        cols = g.iv[:, None] + np.arange(3 if g.kind == "S" else 6)  # (k, c)
        Wc, Vc = W[:, cols], V0[:, cols]  # (N, k, c, 3)
        vc, ac = v[:, cols][..., None], a[:, cols][..., None]  # (N, k, c, 1)
        wj = w[:, g.parents] + (Wc * vc).sum(2)
        vj = v0[:, g.parents] + (Vc * vc).sum(2)
        dW = cross(wj[:, :, None], Wc)
        dV = cross(wj[:, :, None], Vc) + cross(vj[:, :, None], Wc)
        w[:, sl], v0[:, sl] = wj, vj
        al[:, sl] = al[:, g.parents] + (Wc * ac + dW * vc).sum(2)
        a0[:, sl] = a0[:, g.parents] + (Vc * ac + dV * vc).sum(2)
    return w, v0, al, a0


@dataclass(frozen=True)
class Points:
    """Points fixed to bodies (closure points): each one's body by slot of the placement arrays ``slot`` (m,), and
    its position in that joint's frame ``p`` (m, 3) m."""

    slot: np.ndarray
    p: np.ndarray


def points_of(model: pin.Model, tree: Tree, frames) -> Points:
    """The origins of Pinocchio frames ``frames`` (ids) as points of the tree."""
    fs = [model.frames[f] for f in frames]
    return Points(
        tree.slot[[f.parentJoint for f in fs]].astype(int),
        np.stack([f.placement.translation for f in fs]) if fs else np.zeros((0, 3)),
    )


def point_positions(pts: Points, R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """World positions (N, m, 3) m of the points."""
    return p[:, pts.slot] + (R[:, pts.slot] @ pts.p[:, :, None])[..., 0]


def point_accelerations(pts: Points, x: np.ndarray, w: np.ndarray, v0: np.ndarray, al: np.ndarray, a0: np.ndarray) -> np.ndarray:
    """Classical accelerations (N, m, 3) m/s² of the points at x (N, m, 3) from their bodies' spatial velocity and
    acceleration: ``a0 + α × x + ω × (v0 + ω × x)``."""
    j = pts.slot
    wj = w[:, j]
    return a0[:, j] + cross(al[:, j], x) + cross(wj, v0[:, j] + cross(wj, x))


def integrate(tree: Tree, Q: np.ndarray, dv: np.ndarray) -> np.ndarray:
    """Configurations Q (N, nq) moved by dv (N, nv): 1-D joints add, quaternion joints turn by ``R · exp(ω)`` (the
    free flyer's translation by ``R v``, first order: a retraction, which is all Newton needs)."""
    out = Q.copy()
    for g in tree.groups:
        if g.kind in "RP":
            out[:, g.iq] += dv[:, g.iv]
            continue
        off = 0 if g.kind == "S" else 3
        qi = g.iq[:, None] + off + np.arange(4)
        wi = g.iv[:, None] + off + np.arange(3)
        if g.kind == "F":
            ti = g.iq[:, None] + np.arange(3)
            Rm = quat_matrix(Q[:, qi])
            out[:, ti] += np.einsum("nkab,nkb->nka", Rm, dv[:, g.iv[:, None] + np.arange(3)])
        out[:, qi] = quat_step(Q[:, qi], dv[:, wi])
    return out


def distance(tree: Tree, Qa: np.ndarray, Qb: np.ndarray) -> np.ndarray:
    """How far configurations Qb are from Qa (N, nq), per velocity column (N, nv): |Δq| for 1-D joints; for a
    quaternion joint its relative rotation's angle (rad) on its angular columns and, for a free flyer, the
    translation in Qa's frame (m) on its linear ones (first order the same as Pinocchio's ``difference``)."""
    out = np.zeros((len(Qa), tree.nv))
    for g in tree.groups:
        if g.kind in "RP":
            out[:, g.iv] = np.abs(Qb[:, g.iq] - Qa[:, g.iq])
            continue
        off = 0 if g.kind == "S" else 3
        qi = g.iq[:, None] + off + np.arange(4)
        dot = np.abs(np.einsum("nkc,nkc->nk", Qa[:, qi], Qb[:, qi]))
        out[:, g.iv[:, None] + off + np.arange(3)] = (2.0 * np.arccos(np.clip(dot, 0.0, 1.0)))[..., None]
        if g.kind == "F":
            ti = g.iq[:, None] + np.arange(3)
            local = np.einsum("nkba,nkb->nka", quat_matrix(Qa[:, qi]), Qb[:, ti] - Qa[:, ti])
            out[:, g.iv[:, None] + np.arange(3)] = np.abs(local)
    return out


def configuration_rates(tree: Tree, Q: np.ndarray, V: np.ndarray, A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The time derivatives (N, nq) of the configuration vectors Q along velocities V and accelerations A (N, nv):
    q' = v and q'' = a for 1-D joints; for a quaternion ``q' = ½ q ⊗ ω`` and ``q'' = ½ q ⊗ ω' - ¼ |ω|² q`` (ω in the
    joint's frame); a free flyer's translation ``p' = R v``, ``p'' = R (a + ω × v)``."""
    dQ, ddQ = np.zeros_like(Q), np.zeros_like(Q)
    for g in tree.groups:
        if g.kind in "RP":
            dQ[:, g.iq], ddQ[:, g.iq] = V[:, g.iv], A[:, g.iv]
            continue
        off = 0 if g.kind == "S" else 3
        qi = g.iq[:, None] + off + np.arange(4)
        wi = g.iv[:, None] + off + np.arange(3)
        quat, w, dw = Q[:, qi], V[:, wi], A[:, wi]
        dQ[:, qi] = 0.5 * _times_pure(quat, w)
        ddQ[:, qi] = 0.5 * _times_pure(quat, dw) - 0.25 * np.einsum("nkc,nkc->nk", w, w)[..., None] * quat
        if g.kind == "F":
            ti, li = g.iq[:, None] + np.arange(3), g.iv[:, None] + np.arange(3)
            Rm = quat_matrix(quat)
            dQ[:, ti] = (Rm @ V[:, li][..., None])[..., 0]
            ddQ[:, ti] = (Rm @ (A[:, li] + cross(w, V[:, li]))[..., None])[..., 0]
    return dQ, ddQ


def _times_pure(quat: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The quaternion product ``quat ⊗ (w, 0)`` (..., 4), (x, y, z, w) order."""
    a, aw = quat[..., :3], quat[..., 3:]
    return np.concatenate([aw * w + cross(a, w), -np.einsum("...c,...c->...", a, w)[..., None]], axis=-1)


def normalized(tree: Tree, Q: np.ndarray) -> np.ndarray:
    """Q (N, nq) with its quaternions scaled to unit length, in place; returned."""
    for g in tree.groups:
        if g.kind in "SF":
            qi = g.iq[:, None] + (0 if g.kind == "S" else 3) + np.arange(4)
            Q[:, qi] /= np.linalg.norm(Q[:, qi], axis=-1, keepdims=True)
    return Q


def unwrapped(tree: Tree, Q: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Q (N, nq) with each revolute joint's angle moved by whole turns to within π of ``ref``'s (the same pose)."""
    out = Q.copy()
    for g in tree.groups:
        if g.kind == "R":
            out[:, g.iq] -= 2 * np.pi * np.round((Q[:, g.iq] - ref[:, g.iq]) / (2 * np.pi))
    return out
