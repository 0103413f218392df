"""A second engine for the exact closed-loop inverse dynamics: MuJoCo's kinematics and tree dynamics on the
MJCF of :mod:`deltarod.robots.delta_rod.mjcf`, to cross-check the Pinocchio reference of :mod:`deltarod.models.reference`.

For each sample:

1. The closed-loop motion (every joint's q, v, a, satisfying the seven closures) is the reference's closed
   form (:meth:`deltarod.models.reference.Reference.states`), converted joint by joint, by name, to MuJoCo's
   conventions: hinge and slide scalars as they are; the platform's free joint from Pinocchio's
   (x, y, z, qx, qy, qz, qw), local linear and angular velocity, to MuJoCo's (x, y, z, qw, qx, qy, qz),
   world linear velocity, local angular velocity (and the linear acceleration becomes the classical
   acceleration of the platform's origin in the world).
2. ``mj_inverse`` with every constraint disabled (``mjDSBL_CONSTRAINT``: equalities, limits, frictionloss,
   contacts) gives the tree's generalized forces ``M qacc + c(q, v) - qfrc_passive``: the open tree's inverse
   dynamics plus the joint damping (rod slide ``c_d``, motors ``f_v``); the motors' Coulomb friction, a
   constraint in MuJoCo, is added by hand from the model's ``dof_frictionloss``: ``f_c sign(dtheta)``.
3. The map ``G`` from the motor rates to all of MuJoCo's joint rates comes from MuJoCo's own site Jacobians
   (``mj_jacSite`` of the two sites of each closure): ``J_c = J_site1 - J_site2`` (21 x 24), and
   ``G`` is its null space with the motors as coordinates, ``J_c G = 0``, ``G[motors] = I``.
4. ``tau_act = G^T (tree forces)``: the principle of virtual work, the same projection as the reference,
   but every ingredient (forward kinematics, Jacobians, mass distribution, Coriolis terms, gravity) from
   MuJoCo. Nothing of Pinocchio is used except the closed-form joint motion of step 1.

Why not ``mj_inverse`` with the equalities on: for a motion that satisfies the closures exactly, MuJoCo's
soft-constraint model computes the equality forces from the constraint's residual acceleration, not from
the load, so it does not return the closed-loop torques (:func:`MujocoReference.inverse_with_equalities`;
docs/mujoco.md gives the measured figure).

The specification's torque terms are computed as by the reference: inverse dynamics is linear in the inertias, so
each body group alone (the other bodies' masses and inertias set to zero in a copy of the model) gives its
part, at rest for gravity and with g = 0 (and no damping) for inertia. The universal joints' crosses
(massless in the specification, 1e-14 kg here) count with the body they carry, so the terms add up to the torque.

:func:`matched_reference` is the Pinocchio reference with exactly the MJCF's inertias (the same
:func:`deltarod.robots.delta_rod.mjcf.floored_inertia` applied to the URDF's): with it, the two engines solve the same
problem and agree to round-off.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import numpy as np
import pinocchio as pin

from ..core import optional
from ..core.errors import DeltarodError, require_finite
from ..core.params import Params
from ..core.terms import GROUPS, TorqueTerms
from ..core.trajectories import Trajectory
from ..robots.delta_rod import description, mjcf
from . import reference

INSTALL_HINT = optional.install_hint("mujoco")
#: A closure Jacobian whose passive block has a condition number above this is a singular pose.
SINGULAR_COND = 1e10


def import_mujoco() -> ModuleType:
    """The ``mujoco`` module, or a :class:`DeltarodError` that says how to install it."""
    return optional.require("mujoco", "the MuJoCo engine")


def _quat_to_matrix(wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of unit quaternions (N, 4) given as (w, x, y, z)."""
    w, x, y, z = (wxyz[:, k] for k in range(4))
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=-2,
    )


@dataclass(frozen=True)
class MujocoStates:
    """The closed-loop motion in MuJoCo's coordinates: ``qpos`` (N, nq), ``qvel`` and ``qacc`` (N, nv)."""

    qpos: np.ndarray
    qvel: np.ndarray
    qacc: np.ndarray
    #: The reference's states they were converted from (Pinocchio's coordinates).
    source: reference.States


@dataclass
class MujocoReference:
    """MuJoCo's model of the robot for one parameter set, with what the inverse dynamics needs. Build it
    with :func:`build`."""

    params: Params
    #: The ``mujoco.MjModel`` (typed Any: the mujoco package ships no type information).
    model: Any
    states_from: reference.Reference
    xml: str
    #: MuJoCo body ids of each specification term group (the crosses count with the body they carry).
    groups: dict[str, tuple[int, ...]]
    motor_dofs: tuple[int, ...]
    sites: tuple[tuple[int, int], ...]
    #: The ``mujoco`` module (:func:`import_mujoco`).
    _mj: ModuleType = field(repr=False, default_factory=import_mujoco)

    # ------------------------------------------------------------------ states
    def convert(self, st: reference.States) -> MujocoStates:
        """The reference's closed-loop states, converted by joint name to MuJoCo's qpos, qvel, qacc."""
        mj, m = self._mj, self.model
        N = st.q.shape[0]
        qpos, qvel, qacc = np.zeros((N, m.nq)), np.zeros((N, m.nv)), np.zeros((N, m.nv))
        ref = self.states_from
        for j in range(m.njnt):
            name = mj.mj_id2name(m, mj.mjtObj.mjOBJ_JOINT, j)
            if name not in ref.iq:
                raise DeltarodError(f"MJCF joint {name!r} is not a joint of the reference's tree")
            pq, pv, mq, mv = ref.iq[name], ref.iv[name], m.jnt_qposadr[j], m.jnt_dofadr[j]
            kind = int(m.jnt_type[j])
            if kind in (int(mj.mjtJoint.mjJNT_HINGE), int(mj.mjtJoint.mjJNT_SLIDE)):
                qpos[:, mq], qvel[:, mv], qacc[:, mv] = st.q[:, pq], st.v[:, pv], st.a[:, pv]
            elif kind == int(mj.mjtJoint.mjJNT_FREE):
                xyzw = st.q[:, pq + 3 : pq + 7]
                wxyz = np.column_stack([xyzw[:, 3], xyzw[:, :3]])
                R = _quat_to_matrix(wxyz)
                v_lin, w = st.v[:, pv : pv + 3], st.v[:, pv + 3 : pv + 6]
                a_lin, dw = st.a[:, pv : pv + 3], st.a[:, pv + 3 : pv + 6]
                qpos[:, mq : mq + 3], qpos[:, mq + 3 : mq + 7] = st.q[:, pq : pq + 3], wxyz
                qvel[:, mv : mv + 3] = np.einsum("nij,nj->ni", R, v_lin)  # world linear velocity of the origin
                qvel[:, mv + 3 : mv + 6] = w  # local angular velocity, as Pinocchio's
                # Pinocchio's a is d/dt of the local components: the world acceleration is R (a + w x v)
                qacc[:, mv : mv + 3] = np.einsum("nij,nj->ni", R, a_lin + np.cross(w, v_lin))
                qacc[:, mv + 3 : mv + 6] = dw
            else:  # pragma: no cover - the MJCF has none
                raise DeltarodError(f"MJCF joint {name!r}: joint type {kind} is not supported")
        return MujocoStates(qpos, qvel, qacc, st)

    def states(self, traj: Trajectory) -> MujocoStates:
        return self.convert(self.states_from.states(traj))

    # ------------------------------------------------------------------ dynamics
    def _flags(self, model: Any, *bits: int) -> None:
        model.opt.disableflags = 0
        for b in bits:
            model.opt.disableflags |= int(b)

    def _tree_model(self, masses_of: tuple[int, ...] | None = None, gravity: bool = True) -> Any:
        """A copy of the model for tree inverse dynamics: every constraint off; only the bodies
        ``masses_of`` keep their inertia (all when None); optionally no gravity."""
        mj = self._mj
        m = copy.deepcopy(self.model)
        self._flags(m, mj.mjtDisableBit.mjDSBL_CONSTRAINT)
        if not gravity:
            m.opt.gravity[:] = 0.0
        if masses_of is not None:
            keep = set(masses_of)
            for b in range(1, m.nbody):
                if b not in keep:
                    m.body_mass[b] = 0.0
                    m.body_inertia[b] = 0.0
        return m

    def _run(
        self,
        model: Any,
        ms: MujocoStates,
        velocity: bool = True,
        acceleration: bool = True,
        jacobians: bool = False,
        friction: bool = False,
        rne_only: bool = False,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Tree inverse dynamics of ``model`` at every sample (N, nv), with the dry friction if asked, and the
        closure Jacobians (N, 21, nv) if asked (else an empty (N, 0, nv) array).

        ``mj_inverse`` by default; ``rne_only``: MuJoCo's recursive Newton-Euler alone (``mj_kinematics``,
        ``mj_comPos``, ``mj_comVel``, ``mj_rne``), without passive forces. The term groups need the latter: with
        some bodies' masses at zero the joint-space inertia is singular, and ``mj_inverse`` (which factors it)
        then returns wrong forces, with a warning, where ``mj_rne`` stays exact (checked: the groups add up)."""
        mj = self._mj
        d = mj.MjData(model)
        N, nv = ms.qpos.shape[0], model.nv
        out = np.empty((N, nv))
        Jc = np.empty((N, 3 * len(self.sites) if jacobians else 0, nv))
        ja, jb = np.empty((3, nv)), np.empty((3, nv))
        res = np.empty(nv)
        for n in range(N):
            d.qpos[:] = ms.qpos[n]
            d.qvel[:] = ms.qvel[n] if velocity else 0.0
            d.qacc[:] = ms.qacc[n] if acceleration else 0.0
            if rne_only:
                mj.mj_kinematics(model, d)
                mj.mj_comPos(model, d)
                mj.mj_comVel(model, d)
                mj.mj_rne(model, d, 1, res)
                out[n] = res
            else:
                mj.mj_inverse(model, d)
                out[n] = d.qfrc_inverse
            if jacobians:
                for k, (sa, sb) in enumerate(self.sites):
                    mj.mj_jacSite(model, d, ja, None, sa)
                    mj.mj_jacSite(model, d, jb, None, sb)
                    Jc[n, 3 * k : 3 * k + 3] = ja - jb
        if friction and velocity:
            out += model.dof_frictionloss * np.sign(ms.qvel)
        return out, Jc

    def velocity_map(self, Jc: np.ndarray) -> np.ndarray:
        """G (N, nv, 3) from the closure Jacobians (N, 21, nv): J_c G = 0 with G[motors] = I."""
        N, _, nv = Jc.shape
        act = list(self.motor_dofs)
        pas = [i for i in range(nv) if i not in set(act)]
        Jp, Ja = Jc[:, :, pas], Jc[:, :, act]
        if Jp.shape[1] != Jp.shape[2]:
            raise DeltarodError(f"MJCF: {Jp.shape[1]} closure rows for {Jp.shape[2]} passive joints; expected a square system")
        try:
            inv = np.linalg.inv(Jp)
            cond = np.abs(Jp).sum(axis=1).max(axis=-1) * np.abs(inv).sum(axis=1).max(axis=-1)  # 1-norm condition
        except np.linalg.LinAlgError:
            cond = np.linalg.cond(Jp)
        bad = ~(cond < SINGULAR_COND)
        if bad.any():
            n = int(np.argmax(bad))
            raise DeltarodError(f"closed loop is singular at sample {n} (MuJoCo closure Jacobian condition number {cond[n]:.3g})")
        G = np.zeros((N, nv, len(act)))
        G[:, act, :] = np.eye(len(act))
        G[:, pas, :] = -inv @ Ja
        return G

    def torques(self, traj: Trajectory, states: MujocoStates | None = None) -> np.ndarray:
        """Actuator torques (N, 3) N·m along ``traj`` (specification sign), from MuJoCo."""
        ms = self.states(traj) if states is None else states
        tree, Jc = self._run(self._tree_model(), ms, jacobians=True, friction=True)
        tau = np.einsum("nvk,nv->nk", self.velocity_map(Jc), tree)
        require_finite("MuJoCo torques", tau, traj.t, traj.sample_text)
        return tau

    def terms(self, traj: Trajectory, states: MujocoStates | None = None) -> TorqueTerms:
        """The specification's torque terms (each (N, 3) N·m), from MuJoCo, one body group at a time."""
        ms = self.states(traj) if states is None else states
        _, Jc = self._run(self._tree_model(), ms, velocity=False, acceleration=False, jacobians=True)
        G = self.velocity_map(Jc)
        project = lambda f: np.einsum("nvk,nv->nk", G, f)  # noqa: E731
        out: dict[str, np.ndarray] = {}
        for group in GROUPS:
            bodies = self.groups[group]
            out[f"{group}_gravity"] = project(
                self._run(self._tree_model(bodies), ms, velocity=False, acceleration=False, rne_only=True)[0]
            )
            out[f"{group}_inertia"] = project(self._run(self._tree_model(bodies, gravity=False), ms, rne_only=True)[0])
        damp = self.model.dof_damping * ms.qvel
        rod = np.zeros_like(damp)
        rod_dof = self.model.jnt_dofadr[self._mj.mj_name2id(self.model, self._mj.mjtObj.mjOBJ_JOINT, "rod_slide")]
        rod[:, rod_dof] = damp[:, rod_dof]
        out["rod_damping"] = project(rod)
        motors = np.zeros_like(damp)
        act = list(self.motor_dofs)
        motors[:, act] = damp[:, act] + self.model.dof_frictionloss[act] * np.sign(ms.qvel[:, act])
        out["friction"] = project(motors)
        require_finite("MuJoCo torques", out, traj.t, traj.sample_text)
        return TorqueTerms(traj.t, out)

    def inverse_with_equalities(self, traj: Trajectory, states: MujocoStates | None = None) -> np.ndarray:
        """What ``mj_inverse`` returns at the motors (N, 3) N·m with the seven equality constraints ON (contacts,
        limits and frictionloss off), for the exact closed-loop motion: NOT the closed-loop torques."""
        ms = self.states(traj) if states is None else states
        mj = self._mj
        m = copy.deepcopy(self.model)
        self._flags(m, mj.mjtDisableBit.mjDSBL_CONTACT, mj.mjtDisableBit.mjDSBL_LIMIT, mj.mjtDisableBit.mjDSBL_FRICTIONLOSS)
        out, _ = self._run(m, ms)
        return out[:, list(self.motor_dofs)]

    def closure_residuals(self, ms: MujocoStates) -> tuple[float, float, float]:
        """Largest closure residual in position (m), velocity (m/s) and acceleration (m/s²), measured with
        MuJoCo's kinematics (site positions, ``mj_objectVelocity``, ``mj_objectAcceleration``): checks that
        the converted states are a closed-loop motion for MuJoCo too."""
        mj = self._mj
        m = self._tree_model()
        d = mj.MjData(m)
        worst = np.zeros(3)
        site = mj.mjtObj.mjOBJ_SITE
        va, vb, aa, ab = (np.empty(6) for _ in range(4))
        for n in range(ms.qpos.shape[0]):
            d.qpos[:], d.qvel[:], d.qacc[:] = ms.qpos[n], ms.qvel[n], ms.qacc[n]
            mj.mj_inverse(m, d)
            mj.mj_rnePostConstraint(m, d)
            for sa, sb in self.sites:
                mj.mj_objectVelocity(m, d, site, sa, va, 0)
                mj.mj_objectVelocity(m, d, site, sb, vb, 0)
                mj.mj_objectAcceleration(m, d, site, sa, aa, 0)
                mj.mj_objectAcceleration(m, d, site, sb, ab, 0)
                worst = np.maximum(
                    worst,
                    [
                        np.abs(d.site_xpos[sa] - d.site_xpos[sb]).max(),
                        np.abs(va[3:] - vb[3:]).max(),
                        np.abs(aa[3:] - ab[3:]).max(),
                    ],
                )
        return float(worst[0]), float(worst[1]), float(worst[2])


def build(params: Params) -> MujocoReference:
    """MuJoCo's model of the robot for ``params`` (from :func:`deltarod.robots.delta_rod.mjcf.build`)."""
    mj = import_mujoco()
    xml = mjcf.build(params)
    try:
        model = mj.MjModel.from_xml_string(xml)
    except ValueError as exc:
        raise DeltarodError(f"MuJoCo refused the generated MJCF: {exc}") from None
    desc = description.build(params)
    body = lambda name: mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, name)  # noqa: E731
    groups = {g: [body(link) for link in links] for g, links in desc.groups.items()}
    for b in range(1, model.nbody):  # the crosses count with the body they carry
        if any(b in ids for ids in groups.values()) or model.body_jntnum[b] == 0:
            continue
        child = [c for c in range(model.nbody) if model.body_parentid[c] == b]
        owner = [g for g, ids in groups.items() if child and child[0] in ids]
        if not owner:
            raise DeltarodError(f"MJCF body {mj.mj_id2name(model, mj.mjtObj.mjOBJ_BODY, b)!r} belongs to no term group")
        groups[owner[0]].append(b)
    motors = tuple(int(model.jnt_dofadr[mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, a)]) for a in desc.actuated)
    site = lambda name: mj.mj_name2id(model, mj.mjtObj.mjOBJ_SITE, name)  # noqa: E731
    sites = tuple((site(a), site(b)) for _, a, b in mjcf.closure_sites(params))
    return MujocoReference(
        params, model, reference.build(params), xml, {g: tuple(v) for g, v in groups.items()}, motors, sites, mj
    )


def torques(params: Params, traj: Trajectory) -> np.ndarray:
    """Actuator torques (N, 3) N·m along ``traj``, computed with MuJoCo (specification sign)."""
    return build(params).torques(traj)


def terms(params: Params, traj: Trajectory) -> TorqueTerms:
    """The specification's torque terms along ``traj``, computed with MuJoCo."""
    return build(params).terms(traj)


def matched_reference(params: Params) -> reference.Reference:
    """The Pinocchio reference with exactly the MJCF's inertias: each body's inertia of the URDF passed through
    :func:`deltarod.robots.delta_rod.mjcf.floored_inertia` (axial moments 1e-12 kg·m², crosses 1e-14 kg), for comparing
    the two engines on the same problem."""
    ref = reference.build(params)
    model = pin.Model(ref.model)
    for j in range(1, model.njoints):
        Y = model.inertias[j]
        I = np.array(Y.inertia)
        if np.abs(I - np.diag(np.diag(I))).max() > 0.0:  # pragma: no cover - every body here is diagonal
            raise DeltarodError(f"joint {model.names[j]}: inertia not diagonal in its frame")
        mass, diag = mjcf.floored_inertia(Y.mass, np.diag(I))
        model.inertias[j] = pin.Inertia(mass, np.array(Y.lever), np.diag(diag))
    loop = dataclasses.replace(ref.loop, model=model)
    groups = {}
    desc = ref.description
    for group, links in desc.groups.items():
        gm = pin.Model(model)
        keep = {model.frames[model.getFrameId(link)].parentJoint for link in links}
        # a massless cross (floored to CROSS_MASS) counts with the body it carries, as in the MuJoCo terms
        keep |= {model.parents[j] for j in keep if model.parents[j] > 0 and ref.model.inertias[model.parents[j]].mass == 0.0}
        for j in range(1, gm.njoints):
            if j not in keep:
                gm.inertias[j] = pin.Inertia.Zero()
        groups[group] = gm
    return dataclasses.replace(ref, loop=loop, group_models=groups)
