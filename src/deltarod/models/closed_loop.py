"""Closed kinematic loops on a Pinocchio tree: any model, 3D point and 6D frame closures.

This is the generic machinery (not tied to the Delta): closure residuals and Jacobians, their rank (mobility,
internal freedoms), the map G from actuated to all joint velocities, consistent velocities and accelerations, a
Newton solve for positions, and inverse dynamics ``tau_act = G^T (rnea(q, v, a) + damping + friction)`` (Pinocchio
has none built in). With no closure it reduces to ``rnea`` on the actuated joints. All functions work on one sample
(1-D arrays); the Delta's fast path batches them (:mod:`deltarod.models.reference`), any other robot's path loops
over samples (:mod:`deltarod.models.generic`).

**Rank.** A 6D closure cut inside a planar loop has 6 rows of rank 3, a 3D one 3 rows of rank 2: the constraint
Jacobian J_c is rank-deficient by design. Every solve here is rank-revealing: singular values below
:data:`RANK_TOL` times the largest are zero (the Jacobian's entries are lengths of order 0.1-1 m and 1, computed to
~1e-15; Newton leaves residuals ~1e-13; a true rank drop is many orders above).

**Internal freedoms.** Motions of the passive joints that the closures allow with the actuators still (a rod
spinning between two ball joints) are resolved by the rule *no internal motion*: the passive rates are the
minimum-norm solution, ``v_pas = -pinv(J_pas) J_act v_act`` (docs/specification.md#any-closed-loop-robot), and the
accelerations are that rule's exact time derivative (:func:`complete_acceleration`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..core.errors import DeltarodError

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
LOCAL = pin.ReferenceFrame.LOCAL
#: Relative singular-value threshold of every rank decision (see the module's docstring).
RANK_TOL = 1e-9
#: Rows of each closure kind.
ROWS = {"3d": 3, "6d": 6}


class LoopError(DeltarodError):
    """The closures cannot be satisfied or do not determine the motion (no assembly, a singular configuration,
    actuators that cannot move independently)."""


@dataclass(frozen=True)
class ClosedLoop:
    """A Pinocchio model whose frames ``frames1[k]`` and ``frames2[k]`` must coincide — their origins (kind ``3d``)
    or the whole frames (``6d``) — actuated through the joints whose velocity indices are ``actuated_v``."""

    model: pin.Model
    frames1: tuple[int, ...]
    frames2: tuple[int, ...]
    actuated_v: tuple[int, ...]
    names: tuple[str, ...] = ()
    kinds: tuple[str, ...] = ()
    passive_v: tuple[int, ...] = field(init=False)
    actuated_q: tuple[int, ...] = field(init=False)
    #: Actuated joints whose position is (cos, sin) of their angle (continuous joints: nq 2, nv 1).
    actuated_circle: tuple[bool, ...] = field(init=False)

    def __post_init__(self) -> None:
        if not self.kinds:
            object.__setattr__(self, "kinds", ("3d",) * len(self.frames1))
        bad = [k for k in self.kinds if k not in ROWS]
        if bad or len(self.kinds) != len(self.frames1):
            raise DeltarodError(f"closure kinds must be one of 3d, 6d per closure, got {self.kinds}")
        act = set(self.actuated_v)
        object.__setattr__(self, "passive_v", tuple(i for i in range(self.model.nv) if i not in act))
        by_v = {self.model.joints[j].idx_v: self.model.joints[j].idx_q for j in range(1, self.model.njoints)}
        object.__setattr__(self, "actuated_q", tuple(by_v[i] for i in self.actuated_v))
        nq_of = {self.model.joints[j].idx_v: self.model.joints[j].nq for j in range(1, self.model.njoints)}
        object.__setattr__(self, "actuated_circle", tuple(nq_of[i] == 2 for i in self.actuated_v))

    def actuated_positions(self, q: np.ndarray) -> np.ndarray:
        """The actuated joints' positions (n,) rad or m in configuration ``q`` (a continuous joint's angle from its
        cos and sin)."""
        q = np.asarray(q)
        return np.array(
            [np.arctan2(q[i + 1], q[i]) if c else q[i] for i, c in zip(self.actuated_q, self.actuated_circle)], dtype=float
        )

    def set_actuated(self, q: np.ndarray, values) -> None:
        """Put the actuated joints at ``values`` (n,) rad or m in ``q`` (nq,), in place."""
        for i, c, x in zip(self.actuated_q, self.actuated_circle, np.asarray(values, dtype=float)):
            if c:
                q[i], q[i + 1] = np.cos(x), np.sin(x)
            else:
                q[i] = x

    @property
    def n_closure_rows(self) -> int:
        return sum(ROWS[k] for k in self.kinds)

    def constraint_models(self) -> tuple[pin.StdVec_RigidConstraintModel, pin.StdVec_RigidConstraintData]:
        """Pinocchio's rigid constraint models (3D at the points, 6D between the frames) and datas for
        ``constraintDynamics``."""
        cms = pin.StdVec_RigidConstraintModel()
        for f1, f2, kind in zip(self.frames1, self.frames2, self.kinds):
            a, b = self.model.frames[f1], self.model.frames[f2]
            ctype, ref = (pin.ContactType.CONTACT_3D, LWA) if kind == "3d" else (pin.ContactType.CONTACT_6D, LOCAL)
            cms.append(pin.RigidConstraintModel(ctype, self.model, a.parentJoint, a.placement, b.parentJoint, b.placement, ref))
        cds = pin.StdVec_RigidConstraintData()
        for cm in cms:
            cds.append(cm.createData())
        return cms, cds


def _actuated_v(model: pin.Model, actuated: Sequence[str]) -> tuple[int, ...]:
    act_v = []
    for jname in actuated:
        if not model.existJointName(jname):
            raise DeltarodError(f"actuated joint {jname!r} is not in the model")
        joint = model.joints[model.getJointId(jname)]
        if joint.nv != 1:
            raise DeltarodError(f"actuated joint {jname!r} must have one degree of freedom, has {joint.nv}")
        act_v.append(joint.idx_v)
    return tuple(act_v)


def from_model(
    model: pin.Model, closures: Sequence[tuple[str, str, Sequence[float], str, Sequence[float]]], actuated: Sequence[str]
) -> ClosedLoop:
    """Add one frame per closure point and return the closed-loop model (3D point closures).

    ``closures``: (name, link1, xyz1, link2, xyz2) with points in the links' frames (m); ``actuated``: joint names.
    The model is copied, not changed.
    """
    model = pin.Model(model)
    p1, p2, names = [], [], []
    for name, link1, xyz1, link2, xyz2 in closures:
        ids = []
        for link, xyz, tag in ((link1, xyz1, "a"), (link2, xyz2, "b")):
            if not model.existFrame(link):
                raise DeltarodError(f"closure {name!r}: link {link!r} is not in the model")
            body = model.frames[model.getFrameId(link)]
            placement = body.placement * pin.SE3(np.eye(3), np.asarray(xyz, dtype=float))
            ids.append(model.addFrame(pin.Frame(f"closure_{name}_{tag}", body.parentJoint, placement, pin.FrameType.OP_FRAME)))
        p1.append(ids[0])
        p2.append(ids[1])
        names.append(name)
    return ClosedLoop(model, tuple(p1), tuple(p2), _actuated_v(model, actuated), tuple(names))


def from_frames(model: pin.Model, closures: Sequence[tuple[str, str, str, str]], actuated: Sequence[str]) -> ClosedLoop:
    """The closed loop of closures (name, kind ``3d``/``6d``, frame1, frame2) between existing frames of ``model``."""
    f1, f2, names, kinds = [], [], [], []
    for name, kind, a, b in closures:
        for frame in (a, b):
            if not model.existFrame(frame):
                raise DeltarodError(f"closure {name!r}: frame {frame!r} is not in the model")
        f1.append(model.getFrameId(a))
        f2.append(model.getFrameId(b))
        names.append(name)
        kinds.append(kind)
    return ClosedLoop(model, tuple(f1), tuple(f2), _actuated_v(model, actuated), tuple(names), tuple(kinds))


def _relative(data: pin.Data, a: int, b: int) -> pin.SE3:
    return data.oMf[a].actInv(data.oMf[b])  # aMb


def residual(cl: ClosedLoop, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """Closure position residuals (rows,): point1 - point2 in the world (m) for ``3d``, ``log6(aMb)`` (m, rad) for ``6d``."""
    pin.framesForwardKinematics(cl.model, data, q)
    out = [
        data.oMf[a].translation - data.oMf[b].translation if kind == "3d" else pin.log6(_relative(data, a, b)).vector
        for a, b, kind in zip(cl.frames1, cl.frames2, cl.kinds)
    ]
    return np.concatenate(out) if out else np.zeros(0)


def _jacobian_rows(cl: ClosedLoop, data: pin.Data) -> np.ndarray:
    """J_c from data holding computeJointJacobians + updateFramePlacements."""
    m, rows = cl.model, []
    for a, b, kind in zip(cl.frames1, cl.frames2, cl.kinds):
        if kind == "3d":
            rows.append(pin.getFrameJacobian(m, data, a, LWA)[:3] - pin.getFrameJacobian(m, data, b, LWA)[:3])
        else:
            aMb = _relative(data, a, b)
            Ja, Jb = pin.getFrameJacobian(m, data, a, LOCAL), pin.getFrameJacobian(m, data, b, LOCAL)
            rows.append(pin.Jlog6(aMb) @ (Jb - aMb.toActionMatrixInverse() @ Ja))
    return np.vstack(rows) if rows else np.zeros((0, m.nv))


def jacobian(cl: ClosedLoop, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """Closure Jacobian J_c (rows, nv): d(residual)/dt = J_c v."""
    if not cl.frames1:
        return np.zeros((0, cl.model.nv))
    pin.computeJointJacobians(cl.model, data, q)
    pin.updateFramePlacements(cl.model, data)
    return _jacobian_rows(cl, data)


def velocity_residual(cl: ClosedLoop, data: pin.Data, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Closure velocity residuals (rows,): the points' relative velocity (m/s) or the frames' relative twist."""
    pin.forwardKinematics(cl.model, data, q, v)
    pin.updateFramePlacements(cl.model, data)
    m, out = cl.model, []
    for a, b, kind in zip(cl.frames1, cl.frames2, cl.kinds):
        if kind == "3d":
            out.append(pin.getFrameVelocity(m, data, a, LWA).linear - pin.getFrameVelocity(m, data, b, LWA).linear)
        else:
            aMb = _relative(data, a, b)
            rel = pin.getFrameVelocity(m, data, b, LOCAL) - aMb.actInv(pin.getFrameVelocity(m, data, a, LOCAL))
            out.append(pin.Jlog6(aMb) @ rel.vector)
    return np.concatenate(out) if out else np.zeros(0)


def acceleration_residual(cl: ClosedLoop, data: pin.Data, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Closure acceleration residuals (rows,): the points' relative classical acceleration (m/s²) for ``3d``; for
    ``6d`` the frames' relative spatial acceleration ``a_b - Ad(bMa) a_a`` (exact where the closure and its velocity
    hold, which is where it is used)."""
    pin.forwardKinematics(cl.model, data, q, v, a)
    pin.updateFramePlacements(cl.model, data)
    m, out = cl.model, []
    for fa, fb, kind in zip(cl.frames1, cl.frames2, cl.kinds):
        if kind == "3d":
            acc = lambda f: pin.getFrameClassicalAcceleration(m, data, f, LWA).linear  # noqa: E731
            out.append(acc(fa) - acc(fb))
        else:
            aMb = _relative(data, fa, fb)
            out.append(
                (pin.getFrameAcceleration(m, data, fb, LOCAL) - aMb.actInv(pin.getFrameAcceleration(m, data, fa, LOCAL))).vector
            )
    return np.concatenate(out) if out else np.zeros(0)


def pinv(A: np.ndarray) -> np.ndarray:
    """The pseudo-inverse with the rank decided by :data:`RANK_TOL`."""
    return np.linalg.pinv(A, rtol=RANK_TOL) if A.size else np.zeros(A.shape[::-1])


def rank(A: np.ndarray) -> int:
    """Rank with the relative tolerance :data:`RANK_TOL` (0 for an empty matrix)."""
    if not A.size:
        return 0
    s = np.linalg.svd(A, compute_uv=False)
    return int(np.sum(s > RANK_TOL * s[0])) if s[0] > 0 else 0


def independent_rows(A: np.ndarray, r: int) -> np.ndarray:
    """Indices (r,), sorted, of r rows of ``A`` (m, n) chosen as a column-pivoted QR of ``A.T`` chooses them
    (LAPACK's geqp3): at each step the row whose part orthogonal to the rows chosen so far is the longest (the first
    of equals), by Gram–Schmidt with one re-orthogonalization (numpy only; ``r`` is the rank, from :func:`rank`)."""
    W = np.array(A, dtype=float)
    chosen: list[int] = []
    Q = np.zeros((0, W.shape[1]))
    for _ in range(min(r, W.shape[0])):
        norms = np.einsum("ij,ij->i", W, W)
        norms[chosen] = -1.0
        j = int(np.argmax(norms))
        chosen.append(j)
        q = W[j] - Q.T @ (Q @ W[j])  # the second pass of Gram–Schmidt: orthogonal to working precision
        q /= np.linalg.norm(q)
        Q = np.vstack([Q, q])
        W -= np.outer(W @ q, q)
    return np.sort(np.array(chosen, dtype=int))


def null_basis(A: np.ndarray, n: int) -> np.ndarray:
    """An orthonormal basis (n, k) of the null space of ``A`` (m, n), rank by :data:`RANK_TOL`."""
    if not A.size:
        return np.eye(n)
    _, s, Vt = np.linalg.svd(A)
    r = int(np.sum(s > RANK_TOL * s[0])) if s.size and s[0] > 0 else 0
    return Vt[r:].T


def velocity_map(cl: ClosedLoop, data: pin.Data, q: np.ndarray, Jc: np.ndarray | None = None) -> np.ndarray:
    """G (nv, n_act): all joint velocities from the actuated ones, v = G v_act, with J_c G = 0 and the passive rates
    of minimum norm (no internal motion).

    Raises :class:`LoopError` where the actuators cannot move independently (an over-constrained robot or a
    singular configuration): there J_c G = 0 has no solution."""
    act, pas = list(cl.actuated_v), list(cl.passive_v)
    G = np.zeros((cl.model.nv, len(act)))
    G[act, range(len(act))] = 1.0
    if not cl.frames1:
        return G
    Jc = jacobian(cl, data, q) if Jc is None else Jc
    G[pas] = -pinv(Jc[:, pas]) @ Jc[:, act]
    miss = float(np.abs(Jc @ G).max(initial=0.0))
    scale = float(np.abs(Jc).max(initial=1.0))
    if miss > 1e-7 * scale:
        raise LoopError(
            f"the actuated joints cannot move independently here (|J_c G| = {miss:.3g}): the robot is over-constrained "
            "or at a singular configuration"
        )
    return G


def complete_velocity(cl: ClosedLoop, data: pin.Data, q: np.ndarray, v_act: np.ndarray) -> np.ndarray:
    """All joint velocities (nv,) that satisfy the closures, given the actuated ones (passive rates of minimum norm)."""
    return velocity_map(cl, data, q) @ np.asarray(v_act, dtype=float)


def _jacobian_rate(cl: ClosedLoop, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """dJ_c/dt (rows, nv) along v, by central differences in q (step 1e-5 rad or m of the fastest joint: truncation
    ~1e-10, round-off ~1e-11 relative)."""
    speed = float(np.abs(v).max(initial=0.0))
    if speed == 0.0:
        return np.zeros((cl.n_closure_rows, cl.model.nv))
    h = 1e-5 / speed
    data = cl.model.createData()
    Jp = jacobian(cl, data, pin.integrate(cl.model, q, h * v))
    Jm = jacobian(cl, data, pin.integrate(cl.model, q, -h * v))
    return (Jp - Jm) / (2.0 * h)


def complete_acceleration(cl: ClosedLoop, data: pin.Data, q: np.ndarray, v: np.ndarray, a_act: np.ndarray) -> np.ndarray:
    """All joint accelerations (nv,) with J_c a + drift = 0, given the actuated ones, and, where internal freedoms
    exist, the time derivative of the minimum-norm rule (``P_N a_pas = P_N dJ_pas^T pinv(J_pas)^T v_pas``, the
    derivative of ``P_N v_pas = 0`` with P_N the projector on J_pas's null space)."""
    a = np.zeros(cl.model.nv)
    a[list(cl.actuated_v)] = a_act
    if not cl.frames1:
        return a
    drift = acceleration_residual(cl, data, q, v, a)  # the closures' acceleration with the passive part at 0
    Jc = jacobian(cl, data, q)
    pas = list(cl.passive_v)
    Jp = Jc[:, pas]
    P = pinv(Jp)
    a[pas] = -P @ drift
    N = null_basis(Jp, len(pas))
    if N.shape[1]:
        dJp = _jacobian_rate(cl, q, v)[:, pas]
        a[pas] += N @ (N.T @ (dJp.T @ (P.T @ v[pas])))
    return a


@dataclass(frozen=True)
class Mobility:
    """What the closures leave free at a configuration: ``rows`` of J_c, their ``rank``, ``nv``; ``mobility`` = nv -
    rank; ``actuated`` joints; ``internal`` freedoms (passive motions with the actuators still); ``internal_inertia``:
    the largest eigenvalue of the mass matrix restricted to them (kg·m² or kg; 0 without), and ``inertia_ratio``: that
    over the largest eigenvalue of the whole mass matrix."""

    rows: int
    rank: int
    nv: int
    mobility: int
    actuated: int
    internal: int
    internal_inertia: float
    inertia_ratio: float

    @property
    def determined(self) -> bool:
        """The actuators determine every motion but the internal freedoms (no over- or under-actuation)."""
        return self.mobility - self.internal == self.actuated

    def text(self) -> str:
        s = (
            f"mobility {self.mobility} (nv {self.nv} - rank {self.rank} of {self.rows} closure rows) for {self.actuated} "
            f"actuated joint{'s' if self.actuated != 1 else ''}; {self.internal} internal freedom"
            f"{'s' if self.internal != 1 else ''}"
        )
        if self.internal:
            s += f" carrying inertia up to {self.internal_inertia:.3g} ({self.inertia_ratio:.2g} of the largest)"
        if not self.determined:
            s += " - the actuators do not determine the motion here"
        return s


def mobility(cl: ClosedLoop, data: pin.Data, q: np.ndarray) -> Mobility:
    """The closures' rank, the mobility and the internal freedoms at ``q``."""
    nv = cl.model.nv
    Jc = jacobian(cl, data, q)
    r = rank(Jc)
    pas = list(cl.passive_v)
    N = null_basis(Jc[:, pas], len(pas))
    inertia, ratio = 0.0, 0.0
    if N.shape[1]:
        M = pin.crba(cl.model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        Mpp = M[np.ix_(pas, pas)]
        inertia = float(np.linalg.eigvalsh(N.T @ Mpp @ N).max())
        ratio = inertia / float(np.linalg.eigvalsh(M).max())
    return Mobility(Jc.shape[0], r, nv, nv - r, len(cl.actuated_v), N.shape[1], inertia, ratio)


def solve_positions(
    cl: ClosedLoop,
    q0: np.ndarray,
    q_act: np.ndarray | None = None,
    tol: float = 1e-13,
    max_iter: int = 50,
    free_actuated: bool = False,
) -> np.ndarray:
    """Newton's method (minimum-norm steps, rank-revealing) on the closures from ``q0``: the actuated joints held (at
    ``q_act`` if given), or free too with ``free_actuated`` (assembly from a configuration whose closures are apart).

    Raises :class:`LoopError` when the residual does not fall below ``tol`` (m, rad) in ``max_iter`` iterations."""
    model, data = cl.model, cl.model.createData()
    q = np.array(q0, dtype=float)
    if q_act is not None:
        cl.set_actuated(q, q_act)
    free = list(range(model.nv)) if free_actuated else list(cl.passive_v)
    r = residual(cl, data, q)
    for _ in range(max_iter):
        if np.max(np.abs(r), initial=0.0) < tol:
            return q
        Jc = jacobian(cl, data, q)
        dv = np.zeros(model.nv)
        dv[free] = -pinv(Jc[:, free]) @ r
        q = pin.integrate(model, q, dv)
        r = residual(cl, data, q)
    if np.max(np.abs(r), initial=0.0) < tol:
        return q
    raise LoopError(f"closure solve did not converge: residual {np.max(np.abs(r)):.3g} after {max_iter} iterations")


def batched_rnea(
    model: pin.Model, q: np.ndarray, v: np.ndarray | None, a: np.ndarray | None, threads: int, no_gravity: bool = False
) -> np.ndarray:
    """Pinocchio's rnea (N, nv) over samples q (N, nq), v, a (N, nv), in C++ threads (``rneaInParallel``); v = a =
    None: at rest (the gravity part); ``no_gravity``: with g = 0 (the inertia part)."""
    if no_gravity:
        model = pin.Model(model)
        model.gravity = pin.Motion.Zero()
    pool = pin.ModelPool(model, threads)
    Q = np.asfortranarray(q.T)
    # written in place, in Fortran order: the returned array is a C-ordered copy (a quarter of the call's time)
    out = np.empty((model.nv, q.shape[0]), order="F")
    if v is None or a is None:
        Z = np.zeros((model.nv, q.shape[0]), order="F")
        pin.rneaInParallel(threads, pool, Q, Z, Z, out)
    else:
        pin.rneaInParallel(threads, pool, Q, np.asfortranarray(v.T), np.asfortranarray(a.T), out)
    return out.T


def group_models(model: pin.Model, groups: dict[str, set[int]]) -> dict[str, pin.Model]:
    """For each group (name -> the joints whose bodies it holds), a copy of ``model`` with every other body's inertia
    zeroed: inverse dynamics is linear in the inertias, so the groups' torques add up to the whole."""
    out = {}
    for name, keep in groups.items():
        gm = pin.Model(model)
        for j in range(1, gm.njoints):
            if j not in keep:
                gm.inertias[j] = pin.Inertia.Zero()
        out[name] = gm
    return out


def generalized_loads(model: pin.Model, v: np.ndarray) -> np.ndarray:
    """The joint forces (..., nv) the actuators must supply against the joint damping and dry friction, v (..., nv)."""
    return model.damping * v + model.friction * np.sign(v)


def inverse_dynamics(cl: ClosedLoop, data: pin.Data, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Actuator forces (n_act,) for a motion (q, v, a) that satisfies the closures: G^T (rnea + damping + friction)."""
    tau_tree = pin.rnea(cl.model, data, q, v, a) + generalized_loads(cl.model, v)
    return velocity_map(cl, data, q).T @ tau_tree


class ForwardDynamics:
    """Accelerations (nv,) of a closed loop under generalized forces ``u`` (nv,) N, N·m: ``M a + nle = u + J_c^T
    lambda`` with the closures' accelerations ``J_c a + drift = -Kp e - Kd de`` (e, de the closures' position and
    velocity residuals; Baumgarte gains ``baumgarte`` = (Kp, Kd), 0 by default).

    Pinocchio's ``constraintDynamics`` (sparse) when every joint carries some mass (itself or below it): its
    factorization pivots on those masses, and returns NaN when a body and all it carries are massless (a zero
    platform or lower-rod mass, allowed by the parameters), and it needs closures of full row rank. Otherwise the
    same KKT system is solved densely (least squares when the closure rows are redundant: the accelerations are still
    unique where the loop has inertia along every motion the closures allow)."""

    def __init__(self, cl: ClosedLoop, accuracy: float = 1e-12, baumgarte: tuple[float, float] = (0.0, 0.0)):
        self.cl = cl
        self.data = cl.model.createData()
        self.kp, self.kd = (float(x) for x in baumgarte)
        pin.computeSubtreeMasses(cl.model, self.data)
        #: Whether Pinocchio's constraintDynamics is used (else the dense KKT solve).
        self.sparse = bool(min(self.data.mass[1:], default=1.0) > 0.0)
        self.full_rank: bool | None = None
        if self.sparse:
            self.cms, self.cds = cl.constraint_models()
            for cm in self.cms:
                cm.m_baumgarte_parameters.Kp = self.kp  # scalar gains in pin 4.1 (NOTES-pinocchio)
                cm.m_baumgarte_parameters.Kd = self.kd
            pin.initConstraintDynamics(cl.model, self.data, self.cms, self.cds)
            self.settings = pin.ProximalSettings(accuracy, 0.0, 10)

    def __call__(self, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> np.ndarray:
        cl, data = self.cl, self.data
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v)) and np.all(np.isfinite(u))):
            return np.full(cl.model.nv, np.nan)  # a diverged simulation: NaN, as constraintDynamics gives
        if self.sparse and self.full_rank is None:  # decided once, at the first configuration asked
            Jc = jacobian(cl, data, q)
            self.full_rank = rank(Jc) == Jc.shape[0]
            if not self.full_rank:
                self.sparse = False
        if self.sparse:
            a = pin.constraintDynamics(cl.model, data, q, v, u, self.cms, self.cds, self.settings)
            if np.all(np.isfinite(a)):
                return a
            # a singular mass matrix (a massless internal freedom): the dense least-squares solve below
        nv = cl.model.nv
        M = pin.crba(cl.model, data, q)
        M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle
        b = pin.nonLinearEffects(cl.model, data, q, v)
        Jc = jacobian(cl, data, q)
        target = -acceleration_residual(cl, data, q, v, np.zeros(nv))  # J_c a must cancel the drift ...
        if self.kp or self.kd:  # ... and, with Baumgarte, pull the residuals back
            target -= self.kp * residual(cl, data, q) + self.kd * velocity_residual(cl, data, q, v)
        k = Jc.shape[0]
        K = np.block([[M, Jc.T], [Jc, np.zeros((k, k))]])
        rhs = np.concatenate([u - b, target])
        if rank(Jc) == k and rank(K) == K.shape[0]:
            return np.linalg.solve(K, rhs)[:nv]
        return np.linalg.lstsq(K, rhs, rcond=RANK_TOL)[0][:nv]  # redundant rows: the multipliers are not unique


def constraint_forces(
    cl: ClosedLoop, data: pin.Data, q: np.ndarray, v: np.ndarray, a: np.ndarray, tau_act: np.ndarray
) -> np.ndarray:
    """Closure forces lambda (rows,) N (and N·m for ``6d``) with rnea + loads = S^T tau_act + J_c^T lambda (on frame1;
    the opposite on frame2); the minimum-norm ones where the closure rows are redundant."""
    rhs = pin.rnea(cl.model, data, q, v, a) + generalized_loads(cl.model, v)
    rhs[list(cl.actuated_v)] -= tau_act
    Jc = jacobian(cl, data, q)
    return np.linalg.lstsq(Jc.T, rhs, rcond=RANK_TOL)[0]


class Follower:
    """The per-sample work of following a motion, done with as few Pinocchio calls as it can: one pass gives the
    residuals and the Jacobian together; the independent closure rows are chosen once (pivoted QR of J_pas at a
    reference configuration, rank by :data:`RANK_TOL`) and solved by LU, where no internal freedom exists, instead of
    a pseudo-inverse per call. Every result is checked against all rows (:meth:`velocity_map` refuses a map that does
    not satisfy them), so a row dropped wrongly cannot go unnoticed."""

    def __init__(self, cl: ClosedLoop, q_ref: np.ndarray):
        self.cl, self.data = cl, cl.model.createData()
        self.act, self.pas = list(cl.actuated_v), list(cl.passive_v)
        J = jacobian(cl, self.data, q_ref)
        Jp = J[:, self.pas]
        r = rank(Jp)
        self.rows = independent_rows(Jp, r)
        #: Internal freedoms (passive motions the closures allow with the actuators still).
        self.internal = len(self.pas) - r
        self._points = list(cl.frames1) + list(cl.frames2) if cl.frames1 and set(cl.kinds) == {"3d"} else None

    def evaluate(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals (rows,) and Jacobian (rows, nv) at q, from one kinematics pass."""
        cl, data = self.cl, self.data
        pin.computeJointJacobians(cl.model, data, q)
        pin.updateFramePlacements(cl.model, data)
        if self._points is not None:  # only 3D closures: every frame at once
            m, frames, k = cl.model, self._points, len(cl.frames1)
            oMf = data.oMf
            x = np.array([oMf[f].translation for f in frames])
            J = np.array([pin.getFrameJacobian(m, data, f, LWA)[:3] for f in frames])
            return (x[:k] - x[k:]).ravel(), (J[:k] - J[k:]).reshape(3 * k, m.nv)
        out = [
            data.oMf[a].translation - data.oMf[b].translation if kind == "3d" else pin.log6(_relative(data, a, b)).vector
            for a, b, kind in zip(cl.frames1, cl.frames2, cl.kinds)
        ]
        return (np.concatenate(out) if out else np.zeros(0)), _jacobian_rows(cl, data)

    def _solve(self, Jp: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        """The minimum-norm X with Jp[rows] X = rhs[rows] (LU when square, else least squares: the normal equations
        would square the condition number)."""
        A, b = Jp[self.rows], rhs[self.rows]
        if not self.internal:
            return np.linalg.solve(A, b)
        return np.linalg.lstsq(A, b, rcond=None)[0]  # full row rank: the minimum-norm solution

    def newton(self, q: np.ndarray, q_act: np.ndarray, tol: float = 1e-13, max_iter: int = 30) -> tuple[np.ndarray, np.ndarray]:
        """The configuration with the actuated joints at ``q_act`` (Newton from ``q``) and the Jacobian there.

        The Jacobian is the one at the configuration returned (the velocities built on it satisfy the closures to
        round-off), so the last evaluation is at the converged configuration."""
        model = self.cl.model
        q = np.array(q, dtype=float)
        self.cl.set_actuated(q, q_act)
        for _ in range(max_iter):
            r, J = self.evaluate(q)
            err = float(np.abs(r).max(initial=0.0))
            if err < tol:
                return q, J
            dv = np.zeros(model.nv)
            dv[self.pas] = -self._solve(J[:, self.pas], r)
            q = pin.integrate(model, q, dv)
        raise LoopError(f"closure solve did not converge: residual {err:.3g} after {max_iter} iterations")

    def velocity_map(self, J: np.ndarray) -> np.ndarray:
        """G (nv, n_act) from the Jacobian (minimum-norm passive rates); :class:`LoopError` if J G = 0 fails."""
        G = np.zeros((self.cl.model.nv, len(self.act)))
        G[self.act, range(len(self.act))] = 1.0
        if not J.size:
            return G
        G[self.pas] = -self._solve(J[:, self.pas], J[:, self.act])
        miss = float(np.abs(J @ G).max(initial=0.0))
        if miss > 1e-7 * float(np.abs(J).max(initial=1.0)):
            raise LoopError(
                f"the actuated joints cannot move independently here (|J_c G| = {miss:.3g}): the robot is over-constrained "
                "or at a singular configuration"
            )
        return G

    def acceleration(self, q: np.ndarray, v: np.ndarray, a_act: np.ndarray, J: np.ndarray) -> np.ndarray:
        """All joint accelerations (nv,): as :func:`complete_acceleration`, with the Jacobian J at q given."""
        if self.internal:
            return complete_acceleration(self.cl, self.data, q, v, a_act)
        a = np.zeros(self.cl.model.nv)
        a[self.act] = a_act
        if J.size:
            a[self.pas] = -self._solve(J[:, self.pas], acceleration_residual(self.cl, self.data, q, v, a))
        return a
