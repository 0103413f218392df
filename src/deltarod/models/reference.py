"""The exact reference: the specification's robot as a Pinocchio tree plus loop closures, solved for the
actuator torques, vectorized over trajectory samples.

The closed-loop state of every joint is written in closed form (:mod:`deltarod.models.reference_states`: numpy
over all samples, with the map ``G`` from motor rates to all joint rates from the same pass); the tree's inverse
dynamics is Pinocchio's ``rnea`` batched in C++ (``rneaInParallel``); the projection onto the actuators is
``tau = G^T (rnea + damping)``, through G's factors. The torque terms come from each body's spatial force in one
pass (:mod:`deltarod.models.reference_terms`), checked against ``rnea`` on each body group alone
(:meth:`Reference.terms_by_rnea`). Long trajectories are computed in blocks of :data:`BLOCK` samples. See
:mod:`deltarod.models.closed_loop` for the generic, per-sample version it is tested against.
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import os
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..core import limits
from ..core.errors import DeltarodError, require_finite
from ..core.params import Params
from ..core.terms import GROUPS, TERM_NAMES, TorqueTerms
from ..core.trajectories import Trajectory
from ..robots.delta_rod import description, kinematics
from ..robots.generic.description import Closure, RobotDescription
from . import closed_loop, reference_states, reference_terms

#: Samples per block of the closed-form states and the terms (:meth:`Reference.states`, :meth:`~Reference.terms`): a
#: block's temporaries stay in the processor's cache and below the allocator's threshold for fresh pages (2.3 times
#: faster than one block of 60 000 samples), and the states' blocks run on the reference's threads (8192 on two
#: threads: 1.0 µs a sample, against 1.4 for 4096 on one; AMD EPYC). The torques' batched rnea runs once over all the
#: samples (one parallel region: on a shared machine each one waits for its slowest thread).
BLOCK = 8192


@dataclass(frozen=True)
class States:
    """Closed-loop motion of the whole tree: ``q`` (N, nq), ``v`` (N, nv), ``a`` (N, nv); the velocity map
    ``vmap`` (:class:`~deltarod.models.reference_states.VelocityMap`), ``G`` (N, nv, 3) (v = G dtheta) made from it
    on first use, and the actuated joints' motion ``joints`` (:class:`kinematics.JointMotion`, on first use), from
    ``legs``. States made by hand (``q``, ``v``, ``a`` only) have neither."""

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    vmap: reference_states.VelocityMap | None = None
    legs: reference_states.Legs | None = None
    layout: reference_states.Layout | None = None

    @property
    def velocity_map(self) -> reference_states.VelocityMap:
        """``vmap`` (an error for states given by hand)."""
        if self.vmap is None:
            raise DeltarodError("states given by hand have no velocity map G")
        return self.vmap

    @functools.cached_property
    def G(self) -> np.ndarray:
        if self.layout is None:
            raise DeltarodError("states given by hand have no velocity map G")
        return self.velocity_map.matrix(self.layout)

    @functools.cached_property
    def joints(self) -> kinematics.JointMotion:
        if self.legs is None:
            raise DeltarodError("states given by hand have no joint motion")
        return self.legs.joint_motion()

    @property
    def dtheta(self) -> np.ndarray:
        """The motor rates (N, 3) rad/s."""
        return self.joints.dtheta if self.legs is None else self.legs.dtheta.T


@dataclass(frozen=True)
class Reference:
    """The reference model for one parameter set. Build it with :func:`build`. ``threads``: how many threads its
    long trajectories are computed on (the states' blocks, Pinocchio's batched rnea); 1 in a study's workers."""

    params: Params
    description: description.Description
    loop: closed_loop.ClosedLoop
    iq: dict[str, int]
    iv: dict[str, int]
    group_models: dict[str, pin.Model]
    layout: reference_states.Layout
    threads: int = field(default_factory=lambda: max(1, min(os.cpu_count() or 1, 8)))

    @property
    def model(self) -> pin.Model:
        return self.loop.model

    @functools.cached_property
    def bodies(self) -> reference_terms.Bodies | None:
        """The tree's bodies for the one-pass terms (:func:`reference_terms.bodies`), read from the model on first use;
        None for a tree they do not describe (its terms then come from ``rnea`` group by group)."""
        return reference_terms.bodies(self.model, self.description.groups)

    def robot_description(self) -> RobotDescription:
        """This Delta as any closed-loop robot (the same tree, closures, actuators and groups), for the generic path
        (:class:`deltarod.models.generic.Robot`), which must give the same torques."""
        m, loop = self.model, self.loop
        closures = tuple(
            Closure(name, kind, m.frames[a].name, m.frames[b].name)
            for name, kind, a, b in zip(loop.names, loop.kinds, loop.frames1, loop.frames2)
        )
        return RobotDescription(
            "delta_rod",
            pin.Model(m),
            closures,
            tuple(self.description.actuated),
            dict(self.description.groups),
            self.description.source,
            urdf=self.description.urdf,
            kind="delta_rod",
        )

    # ------------------------------------------------------------------ states
    def states(self, traj: Trajectory) -> States:
        """Positions, velocities, accelerations of every joint along ``traj``, satisfying the closures.

        Raises :class:`~deltarod.core.errors.UnreachableError` naming the sample where a pose is out of reach."""
        q, v, a, blocks = self._motion(traj)
        if len(blocks) == 1:
            return _states(blocks[0][1], self.layout)
        vmap = reference_states.joined([m.vmap for _, m in blocks])
        return States(q.T, v.T, a.T, vmap, reference_states.joined([m.legs for _, m in blocks]), self.layout)

    def _motion(self, traj: Trajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[tuple[slice, reference_states.Motion]]]:
        """The closed-form motion block by block (:data:`BLOCK` samples each), written into q (nq, N), v, a (nv, N) in
        Fortran order (what the batched rnea takes): ``(q, v, a, [(samples, block's motion)])``. The motion's checks run
        on the whole trajectory first, the reach's block by block; an error in a block is raised as the whole
        trajectory's (naming its sample)."""
        N, lay = len(traj), self.layout
        q, v, a = (np.empty((n, N), order="F") for n in (lay.nq, lay.nv, lay.nv))
        if N <= BLOCK:
            return q, v, a, [(slice(0, N), reference_states.closed_form(self.params, lay, traj, out=(q, v, a)))]
        limits.check_motion(traj)  # (the steps between blocks too); each block checks its own reach
        spans = [slice(k0, min(N, k0 + BLOCK)) for k0 in range(0, N, BLOCK)]

        def block(s: slice) -> reference_states.Motion:
            sub = Trajectory(traj.t[s], traj.p[s], traj.v[s], traj.a[s], name=traj.name)
            return reference_states.closed_form(self.params, lay, sub, out=(q[:, s], v[:, s], a[:, s]))

        # the blocks on self.threads threads: numpy lets go of the GIL in its loops, and each block writes its own
        # columns of q, v, a (1.3 to 1.9 times faster on two cores); their results, and a block's error, taken in order
        with cf.ThreadPoolExecutor(min(self.threads, len(spans))) as pool:
            try:
                motions = list(pool.map(block, spans))
            except DeltarodError:
                reference_states.closed_form(self.params, lay, traj)  # raises, naming the whole one's sample
                raise
        return q, v, a, list(zip(spans, motions))

    # ------------------------------------------------------------------ dynamics
    def _rnea(self, model: pin.Model, st: States, gravity_only: bool = False, no_gravity: bool = False) -> np.ndarray:
        """Batched rnea (N, nv) of ``model`` along the states."""
        if gravity_only:
            return closed_loop.batched_rnea(model, st.q, None, None, self.threads)
        return closed_loop.batched_rnea(model, st.q, st.v, st.a, self.threads, no_gravity)

    def _project(self, st: States, tau_tree: np.ndarray) -> np.ndarray:
        """``G^T tau_tree`` (N, 3) for joint forces ``tau_tree`` (N, nv)."""
        lay, rows = self.layout, tau_tree.T
        return st.velocity_map.project(
            rows[lay.motor_v],
            rows[lay.swing_v[0]] + rows[lay.swing_v[1]],
            rows[lay.tilt_v[0]] + rows[lay.tilt_v[1]],
            rows[lay.rod_v],
            rows[lay.platform_v : lay.platform_v + 3],
        )

    def _torques(self, st: States) -> np.ndarray:
        tree = self._rnea(self.model, st)
        self._add_loads(tree, st.v)
        return self._project(st, tree)

    @functools.cached_property
    def _loaded(self) -> np.ndarray:
        """The joints with damping or dry friction (the motors, the rod's slide)."""
        return np.flatnonzero((self.model.damping != 0) | (self.model.friction != 0))

    def _add_loads(self, tree: np.ndarray, v: np.ndarray) -> None:
        """Add to the tree's joint forces (N, nv) :func:`closed_loop.generalized_loads` at velocities ``v`` (N, nv),
        computed at the joints that have damping or friction only."""
        k = self._loaded
        if k.size:
            loads = _Loads(self.model.damping[k], self.model.friction[k])
            tree[:, k] += closed_loop.generalized_loads(loads, v[:, k])

    def torques(self, traj: Trajectory, states: States | None = None) -> np.ndarray:
        """Actuator torques (N, 3) N·m along ``traj`` (specification sign: positive towards positive theta)."""
        if states is not None:
            tau = self._torques(states)
        else:  # the blocks' motion in one batched rnea (one parallel region), projected block by block
            q, v, a, blocks = self._motion(traj)
            tree = self._rnea(self.model, States(q.T, v.T, a.T))
            self._add_loads(tree, v.T)
            tau = np.empty((len(traj), 3))
            for s, m in blocks:
                tau[s] = self._project(States(q.T[s], v.T[s], a.T[s], m.vmap, m.legs, self.layout), tree[s])
        require_finite("reference torques", tau, traj.t, traj.sample_text)
        return tau

    def terms(self, traj: Trajectory, states: States | None = None) -> TorqueTerms:
        """The specification's torque terms (each (N, 3) N·m), from the reference itself: each body group's share of
        the tree's joint forces (inverse dynamics is linear in the bodies' forces), its weight for the gravity part
        and the rest for the inertia part (:mod:`~deltarod.models.reference_terms`; a tree not built as the
        specification builds it: group by group with ``rnea``, :meth:`terms_by_rnea`)."""
        if self.bodies is None:
            return self.terms_by_rnea(traj, states)
        if states is not None:
            out = self._terms(states)
        else:
            out = {k: np.empty((len(traj), 3)) for k in TERM_NAMES}
            for s, m in self._motion(traj)[3]:
                for k, x in self._terms(_states(m, self.layout)).items():
                    out[k][s] = x
        require_finite("reference torques", out, traj.t, traj.sample_text)
        return TorqueTerms(traj.t, out)

    def _terms(self, st: States) -> dict[str, np.ndarray]:
        assert self.bodies is not None
        forces = reference_terms.joint_forces(self.bodies, self.layout, st.q.T, st.v.T, st.a.T)
        out: dict[str, np.ndarray] = {}
        for group in GROUPS:
            for part in ("gravity", "inertia"):
                parts = [f for (body, p), f in forces.items() if p == part and self.bodies.group[body] == group]
                total = sum(parts[1:], parts[0]) if parts else reference_terms.GroupForces()
                out[f"{group}_{part}"] = st.velocity_map.project(*total.parts())
        self._dissipation(st, out)
        return out

    def _dissipation(self, st: States, out: dict[str, np.ndarray]) -> None:
        """The rod's damping and the motors' friction terms, into ``out``."""
        k = self.iv["rod_slide"]
        slide = self.model.damping[k] * st.v[:, k]
        zero = np.zeros_like(slide)
        out["rod_damping"] = st.velocity_map.project(0.0, 0.0, 0.0, np.stack([zero, zero, slide]), 0.0)
        dth = st.dtheta
        out["friction"] = self.params.f_v * dth + self.params.f_c * np.sign(dth)

    def terms_by_rnea(self, traj: Trajectory, states: States | None = None) -> TorqueTerms:
        """:meth:`terms` group by group with Pinocchio's ``rnea``: each group's inertias alone, at rest for the gravity
        part and with g = 0 for the rest (two batched ``rnea`` per group; the check of :meth:`terms`)."""
        st = self.states(traj) if states is None else states
        out: dict[str, np.ndarray] = {}
        for group in GROUPS:
            m = self.group_models[group]
            out[f"{group}_gravity"] = self._project(st, self._rnea(m, st, gravity_only=True))
            out[f"{group}_inertia"] = self._project(st, self._rnea(m, st, no_gravity=True))
        self._dissipation(st, out)
        require_finite("reference torques", out, traj.t, traj.sample_text)
        return TorqueTerms(traj.t, out)


@dataclass(frozen=True)
class _Loads:
    """The damping and dry friction of some joints, as :func:`closed_loop.generalized_loads` reads them."""

    damping: np.ndarray
    friction: np.ndarray


def _states(m: reference_states.Motion, lay: reference_states.Layout) -> States:
    return States(m.q.T, m.v.T, m.a.T, m.vmap, m.legs, lay)


def build(params: Params) -> Reference:
    """The reference for ``params``: URDF + closures generated from them, loaded into Pinocchio."""
    desc = description.build(params)
    return from_description(params, desc)


def from_description(params: Params, desc: description.Description) -> Reference:
    try:
        model = pin.buildModelFromXML(desc.urdf)
    except (ValueError, RuntimeError) as exc:
        raise DeltarodError(f"URDF ({desc.source}) could not be loaded by Pinocchio: {exc}") from None
    model.gravity = pin.Motion(np.array([0.0, 0.0, -params.g]), np.zeros(3))  # the parameters' g, not Pinocchio's 9.81
    loop = closed_loop.from_model(model, [(c.name, c.link1, c.xyz1, c.link2, c.xyz2) for c in desc.closures], desc.actuated)
    m = loop.model
    iq = {m.names[j]: m.joints[j].idx_q for j in range(1, m.njoints)}
    iv = {m.names[j]: m.joints[j].idx_v for j in range(1, m.njoints)}
    groups = closed_loop.group_models(
        m, {g: {m.frames[m.getFrameId(link)].parentJoint for link in links} for g, links in desc.groups.items()}
    )
    return Reference(params, desc, loop, iq, iv, groups, reference_states.layout(iq, iv, m.nq, m.nv))
