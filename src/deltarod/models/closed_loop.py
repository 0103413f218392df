"""Closed kinematic loops on a Pinocchio tree: any model, any set of 3D point closures.

This is the generic machinery (not tied to the Delta): closure residuals and Jacobians, the map G from
actuated to all joint velocities, consistent velocities and accelerations, a Newton solve for positions,
and inverse dynamics ``tau_act = G^T (rnea(q, v, a) + damping + friction)`` (Pinocchio has none built in:
see NOTES-pinocchio). With no closure it reduces to ``rnea`` on the actuated joints.
All functions work on one sample (1-D arrays); the Delta's fast path batches them (see ``reference``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..core.errors import DeltarodError

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class ClosedLoop:
    """A Pinocchio model whose frames ``points1[k]`` and ``points2[k]`` must coincide (3D point closures),
    actuated through the joints whose velocity indices are ``actuated_v``."""

    model: pin.Model
    points1: tuple[int, ...]
    points2: tuple[int, ...]
    actuated_v: tuple[int, ...]
    names: tuple[str, ...] = ()
    passive_v: tuple[int, ...] = field(init=False)

    def __post_init__(self) -> None:
        act = set(self.actuated_v)
        object.__setattr__(self, "passive_v", tuple(i for i in range(self.model.nv) if i not in act))

    @property
    def n_closure_rows(self) -> int:
        return 3 * len(self.points1)

    def constraint_models(self) -> tuple[pin.StdVec_RigidConstraintModel, pin.StdVec_RigidConstraintData]:
        """Pinocchio's rigid 3D constraint models (and datas) for ``constraintDynamics``."""
        cms = pin.StdVec_RigidConstraintModel()
        for f1, f2 in zip(self.points1, self.points2):
            a, b = self.model.frames[f1], self.model.frames[f2]
            cms.append(
                pin.RigidConstraintModel(
                    pin.ContactType.CONTACT_3D, self.model, a.parentJoint, a.placement, b.parentJoint, b.placement, LWA
                )
            )
        cds = pin.StdVec_RigidConstraintData()
        for cm in cms:
            cds.append(cm.createData())
        return cms, cds


def from_model(
    model: pin.Model, closures: Sequence[tuple[str, str, Sequence[float], str, Sequence[float]]], actuated: Sequence[str]
) -> ClosedLoop:
    """Add one frame per closure point and return the closed-loop model.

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
    act_v = []
    for jname in actuated:
        if not model.existJointName(jname):
            raise DeltarodError(f"actuated joint {jname!r} is not in the model")
        joint = model.joints[model.getJointId(jname)]
        if joint.nv != 1:
            raise DeltarodError(f"actuated joint {jname!r} must have one degree of freedom, has {joint.nv}")
        act_v.append(joint.idx_v)
    return ClosedLoop(model, tuple(p1), tuple(p2), tuple(act_v), tuple(names))


def residual(cl: ClosedLoop, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """Closure position residuals (3m,) m: point1 - point2, world frame."""
    pin.framesForwardKinematics(cl.model, data, q)
    return (
        np.concatenate([data.oMf[a].translation - data.oMf[b].translation for a, b in zip(cl.points1, cl.points2)])
        if cl.points1
        else np.zeros(0)
    )


def jacobian(cl: ClosedLoop, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """Closure Jacobian J_c (3m, nv): d(point1 - point2)/dt = J_c v (world-aligned linear velocities)."""
    if not cl.points1:
        return np.zeros((0, cl.model.nv))
    pin.computeJointJacobians(cl.model, data, q)
    pin.updateFramePlacements(cl.model, data)
    return np.vstack(
        [
            pin.getFrameJacobian(cl.model, data, a, LWA)[:3] - pin.getFrameJacobian(cl.model, data, b, LWA)[:3]
            for a, b in zip(cl.points1, cl.points2)
        ]
    )


def velocity_residual(cl: ClosedLoop, data: pin.Data, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Closure velocity residuals (3m,) m/s."""
    pin.forwardKinematics(cl.model, data, q, v)
    return (
        np.concatenate(
            [
                pin.getFrameVelocity(cl.model, data, a, LWA).linear - pin.getFrameVelocity(cl.model, data, b, LWA).linear
                for a, b in zip(cl.points1, cl.points2)
            ]
        )
        if cl.points1
        else np.zeros(0)
    )


def acceleration_residual(cl: ClosedLoop, data: pin.Data, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Closure acceleration residuals (3m,) m/s²: difference of the points' classical accelerations."""
    pin.forwardKinematics(cl.model, data, q, v, a)
    acc = lambda f: pin.getFrameClassicalAcceleration(cl.model, data, f, LWA).linear  # noqa: E731
    return np.concatenate([acc(p) - acc(r) for p, r in zip(cl.points1, cl.points2)]) if cl.points1 else np.zeros(0)


def velocity_map(cl: ClosedLoop, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """G (nv, n_act): all joint velocities from the actuated ones, v = G v_act, with J_c G = 0.

    Raises when the passive joints are not determined by the actuated ones (a singular configuration)."""
    nv, act, pas = cl.model.nv, list(cl.actuated_v), list(cl.passive_v)
    G = np.zeros((nv, len(act)))
    G[act, range(len(act))] = 1.0
    if not cl.points1:
        return G
    Jc = jacobian(cl, data, q)
    Jp = Jc[:, pas]
    sol, _, rank, _ = np.linalg.lstsq(Jp, -Jc[:, act], rcond=None)
    if rank < len(pas):
        raise DeltarodError(f"closed loop is singular: the passive joints are not determined (rank {rank} < {len(pas)})")
    G[pas] = sol
    return G


def complete_velocity(cl: ClosedLoop, data: pin.Data, q: np.ndarray, v_act: np.ndarray) -> np.ndarray:
    """All joint velocities (nv,) that satisfy the closures, given the actuated ones."""
    return velocity_map(cl, data, q) @ np.asarray(v_act, dtype=float)


def complete_acceleration(cl: ClosedLoop, data: pin.Data, q: np.ndarray, v: np.ndarray, a_act: np.ndarray) -> np.ndarray:
    """All joint accelerations (nv,) with J_c a + drift = 0, given the actuated ones."""
    a = np.zeros(cl.model.nv)
    a[list(cl.actuated_v)] = a_act
    if not cl.points1:
        return a
    drift = acceleration_residual(cl, data, q, v, a)  # the closures' acceleration with the passive part at 0
    Jc = jacobian(cl, data, q)
    pas = list(cl.passive_v)
    a[pas] = np.linalg.lstsq(Jc[:, pas], -drift, rcond=None)[0]
    return a


def solve_positions(
    cl: ClosedLoop, q0: np.ndarray, q_act: np.ndarray | None = None, tol: float = 1e-13, max_iter: int = 50
) -> np.ndarray:
    """Newton's method on the closures from ``q0``, the actuated joints held (at ``q_act`` if given)."""
    model, data = cl.model, cl.model.createData()
    q = np.array(q0, dtype=float)
    if q_act is not None:
        for k, iv in enumerate(cl.actuated_v):
            jid = next(j for j in range(1, model.njoints) if model.joints[j].idx_v == iv)
            q[model.joints[jid].idx_q] = q_act[k]
    pas = list(cl.passive_v)
    for _ in range(max_iter):
        r = residual(cl, data, q)
        if np.max(np.abs(r), initial=0.0) < tol:
            return q
        Jc = jacobian(cl, data, q)
        dv = np.zeros(model.nv)
        dv[pas] = -np.linalg.lstsq(Jc[:, pas], r, rcond=None)[0]
        q = pin.integrate(model, q, dv)
    raise DeltarodError(f"closure solve did not converge: residual {np.max(np.abs(r)):.3g} m after {max_iter} iterations")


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
    platform or lower-rod mass, allowed by the parameters). Then the same KKT system is solved densely, which needs
    only that the loop has inertia along every motion the closures allow."""

    def __init__(self, cl: ClosedLoop, accuracy: float = 1e-12, baumgarte: tuple[float, float] = (0.0, 0.0)):
        self.cl = cl
        self.data = cl.model.createData()
        self.kp, self.kd = (float(x) for x in baumgarte)
        pin.computeSubtreeMasses(cl.model, self.data)
        #: Whether Pinocchio's constraintDynamics is used (else the dense KKT solve).
        self.sparse = bool(min(self.data.mass[1:], default=1.0) > 0.0)
        if self.sparse:
            self.cms, self.cds = cl.constraint_models()
            for cm in self.cms:
                cm.m_baumgarte_parameters.Kp = self.kp  # scalar gains in pin 4.1 (NOTES-pinocchio)
                cm.m_baumgarte_parameters.Kd = self.kd
            pin.initConstraintDynamics(cl.model, self.data, self.cms, self.cds)
            self.settings = pin.ProximalSettings(accuracy, 0.0, 10)

    def __call__(self, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> np.ndarray:
        cl, data = self.cl, self.data
        if self.sparse:
            return pin.constraintDynamics(cl.model, data, q, v, u, self.cms, self.cds, self.settings)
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
        return np.linalg.solve(K, np.concatenate([u - b, target]))[:nv]


def constraint_forces(
    cl: ClosedLoop, data: pin.Data, q: np.ndarray, v: np.ndarray, a: np.ndarray, tau_act: np.ndarray
) -> np.ndarray:
    """Closure forces lambda (3m,) N with rnea + loads = S^T tau_act + J_c^T lambda (on point1; -lambda on point2)."""
    rhs = pin.rnea(cl.model, data, q, v, a) + generalized_loads(cl.model, v)
    rhs[list(cl.actuated_v)] -= tau_act
    Jc = jacobian(cl, data, q)
    return np.linalg.lstsq(Jc.T, rhs, rcond=None)[0]
