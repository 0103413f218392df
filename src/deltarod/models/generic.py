"""The exact reference of any closed-loop robot: its tree in Pinocchio, its closures, its actuators.

Built from a :class:`~deltarod.robots.generic.description.RobotDescription` (any loader). Along a motion of the
actuated joints (:class:`~deltarod.core.joint_trajectories.JointTrajectory`) the passive joints follow by Newton on
the closure residuals, warm-started from the previous sample's predicted configuration, so that the assembly mode
found at the first sample is kept (a jump is refused, naming the sample), from the configuration
:mod:`deltarod.models.assembly` finds; the velocities and accelerations are the closures' minimum-norm completion
(:mod:`deltarod.models.closed_loop`); the torques are ``G^T (rnea + loads)`` with
``rnea`` batched over samples in C++. Robots :mod:`deltarod.models.batched_loop` handles are walked in compiled C
(:mod:`deltarod.models.compiled_loop`) where a compiler is found, else solved whole in numpy; the Pinocchio walk
takes over from any sample where their checks fail. The terms are each body group's gravity and inertia (inverse dynamics is
linear in the inertias), the joints' damping and their dry friction (docs/specification.md#any-closed-loop-robot).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..core.errors import DeltarodError, UnreachableError, require_finite
from ..core.joint_trajectories import JointTrajectory
from ..core.terms import TorqueTerms, group_term_names
from ..core.trajectories import Trajectory
from ..robots.generic.description import RobotDescription
from . import batched_loop as BL
from . import closed_loop as CL
from . import compiled_loop as CLK
from .assembly import assemble

#: Largest change of a passive joint (rad or m) the Newton corrector may make beyond the predicted configuration
#: before the step counts as a jump of assembly mode (a branch): the predictor is second order, its error at
#: 1 kHz is ~1e-6; branches of a linkage are apart by tenths of a radian.
BRANCH_JUMP = 0.05
#: Largest move of an actuated joint (rad or m) between two Newton solves when the first sample is reached from the
#: assembled configuration.
CONTINUATION_STEP = 0.05
#: Group that collects the bodies with mass no group of the description names.
OTHER_GROUP = "other"


@dataclass(frozen=True)
class States:
    """Closed-loop motion of the whole tree: ``q`` (N, nq), ``v`` (N, nv), ``a`` (N, nv), and the velocity map
    ``G`` (N, nv, n) (v = G v_act) along a motion of the n actuated joints."""

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    G: np.ndarray


class Robot:
    """The exact reference of one closed-loop robot. ``Robot(description)``; then :meth:`torques`, :meth:`terms`."""

    def __init__(self, description: RobotDescription, threads: int | None = None):
        self.description = description
        model = description.model
        self.loop = CL.from_frames(
            model, [(c.name, c.kind, c.frame1, c.frame2) for c in description.closures], description.actuated
        )
        self.threads = threads or max(1, min(os.cpu_count() or 1, 8))
        self.groups = _group_joints(description)
        self.group_models = CL.group_models(model, self.groups)
        self._data = model.createData()
        start = "the neutral configuration" if description.q0 is None else "the description's starting configuration (q0)"
        try:
            #: How the robot was assembled (:mod:`deltarod.models.assembly`: Newton from the start, perturbed starts where
            #: it lands on a singular configuration).
            self.assembly = assemble(self.loop, self._start(), start)
        except CL.LoopError as exc:
            raise DeltarodError(f"robot {description.name!r} ({description.source}) does not assemble: {exc}") from None
        self.q_assembled = self.assembly.q
        #: The per-sample solver (independent closure rows chosen at the assembled configuration).
        self.follower = CL.Follower(self.loop, self.q_assembled)
        #: Internal freedoms at the assembled configuration (resolved by the minimum-norm rule).
        self.internal = self.follower.internal
        #: The whole-motion solver (:mod:`deltarod.models.batched_loop`), None where it does not apply.
        self.batched = BL.prepare(self.follower, self.q_assembled)
        #: The same walk compiled (:mod:`deltarod.models.compiled_loop`), None without a C compiler or a batched path.
        self.compiled = CLK.walk(self.batched)

    # ------------------------------------------------------------------ what the robot is
    @property
    def model(self) -> pin.Model:
        return self.loop.model

    @property
    def name(self) -> str:
        return self.description.name

    @property
    def joints(self) -> tuple[str, ...]:
        """The actuated joints, in the order of the torques."""
        return tuple(self.description.actuated)

    @property
    def units(self) -> tuple[str, ...]:
        """The unit of each actuator's force: N·m (revolute) or N (prismatic)."""
        m = self.model
        return tuple("N" if "Prismatic" in m.joints[m.getJointId(j)].shortname() else "N·m" for j in self.joints)

    def _start(self) -> np.ndarray:
        q0 = self.description.q0
        return pin.neutral(self.model) if q0 is None else np.asarray(q0, dtype=float)

    def mobility(self, q: np.ndarray | None = None) -> CL.Mobility:
        """The closures' rank, mobility and internal freedoms at ``q`` (default: the assembled configuration)."""
        return CL.mobility(self.loop, self._data, self.q_assembled if q is None else q)

    def solver_text(self) -> str:
        """How motions are followed: the whole motion at once, or sample by sample and why."""
        if self.compiled is not None:
            return "motions walked sample by sample in compiled C (the Pinocchio walk only where a check fails)"
        if self.batched is not None:
            return "motions solved whole (vectorized over samples; sample by sample only where a check fails)"
        why = BL.unsupported(self.follower) or "the closures' passive block is not regular at the assembled configuration"
        return f"motions walked sample by sample: {why}"

    def actuated_positions(self, q: np.ndarray) -> np.ndarray:
        """The actuated joints' positions (n,) in configuration ``q``."""
        return self.loop.actuated_positions(q)

    def configuration(self, q_act: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """The configuration (nq,) with the actuated joints at ``q_act`` (n,), in the assembly mode of ``guess``
        (default: the assembled configuration): the actuated joints moved there from the guess's in steps of at most
        :data:`CONTINUATION_STEP` (rad or m), each predicted to first order by the velocity map and corrected by
        Newton (continuation keeps the mode where one far jump may not)."""
        q = self.q_assembled if guess is None else np.asarray(guess, dtype=float)
        start, goal = self.actuated_positions(q), np.asarray(q_act, dtype=float)
        steps = max(1, int(np.ceil(np.abs(goal - start).max(initial=0.0) / CONTINUATION_STEP)))
        fol, m = self.follower, self.model
        _, J = fol.evaluate(q)
        for s0, s1 in zip(np.linspace(0.0, 1.0, steps + 1)[:-1], np.linspace(0.0, 1.0, steps + 1)[1:]):
            try:
                pred = pin.integrate(m, q, fol.velocity_map(J) @ ((s1 - s0) * (goal - start)))
            except CL.LoopError:  # no velocity map here (a singular or over-actuated robot): Newton from q itself
                pred = q
            q, J = fol.newton(pred, start + s1 * (goal - start))
        return q

    # ------------------------------------------------------------------ motion
    def _order(self, motion: JointTrajectory) -> JointTrajectory:
        if motion.joints == self.joints:
            return motion
        missing = [j for j in self.joints if j not in motion.joints]
        extra = [j for j in motion.joints if j not in self.joints]
        if missing or extra:
            raise DeltarodError(
                f"motion {motion.name!r} gives joints {', '.join(motion.joints)}; robot {self.name!r} is actuated through "
                f"{', '.join(self.joints)}"
                + (f" (missing: {', '.join(missing)})" if missing else "")
                + (f" (not actuated: {', '.join(extra)})" if extra else "")
            )
        return motion.reordered(self.joints)

    def _refuse(self, motion: JointTrajectory, k: int, why: str) -> UnreachableError:
        return UnreachableError(
            f"robot {self.name!r} cannot follow motion {motion.name!r} at sample {k} ({motion.sample_text(k)}): {why}",
            k,
            float(motion.t[k]),
        )

    def _rates(self, q: np.ndarray, v_act: np.ndarray) -> np.ndarray:
        return self.follower.velocity_map(self.follower.evaluate(q)[1]) @ v_act

    def _integrate(self, q: np.ndarray, t0: float, t1: float, rate) -> np.ndarray:
        """RK4 of dq/dt = G(q) v_act(t) from t0 to t1 (the passive joints following the minimum-norm rule)."""
        m, h = self.model, t1 - t0
        k1 = self._rates(q, rate(t0))
        k2 = self._rates(pin.integrate(m, q, 0.5 * h * k1), rate(t0 + 0.5 * h))
        k3 = self._rates(pin.integrate(m, q, 0.5 * h * k2), rate(t0 + 0.5 * h))
        k4 = self._rates(pin.integrate(m, q, h * k3), rate(t1))
        return pin.integrate(m, q, h * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0)

    def follow(
        self, q_prev: np.ndarray, v_prev: np.ndarray, a_prev: np.ndarray, t0: float, t1: float, q_act: np.ndarray, rate
    ) -> tuple[np.ndarray, np.ndarray]:
        """The configuration at t1 from the one at t0, and the closure Jacobian there: predicted (second order; with
        internal freedoms, RK4 of the minimum-norm rule with the actuated rates ``rate(t)`` (n,)), then corrected by
        Newton with the actuated joints at ``q_act``. Raises :class:`~deltarod.models.closed_loop.LoopError` on a jump
        of assembly mode."""
        m, h = self.model, t1 - t0
        if self.internal:
            pred = self._integrate(q_prev, t0, t1, rate)
        else:
            pred = pin.integrate(m, q_prev, h * v_prev + 0.5 * h * h * a_prev)
        q, J = self.follower.newton(pred, q_act)
        jump = float(np.abs(pin.difference(m, pred, q)[list(self.loop.passive_v)]).max(initial=0.0))
        if jump > BRANCH_JUMP:
            raise CL.LoopError(
                f"the passive joints jump by {jump:.3g} from the predicted configuration (a change of assembly mode)"
            )
        return q, J

    def states(self, motion: JointTrajectory) -> States:
        """Positions, velocities, accelerations of every joint along ``motion``, satisfying the closures, in the
        assembly mode of the assembled configuration. Raises :class:`~deltarod.core.errors.UnreachableError` naming
        the sample where the robot cannot follow."""
        motion = self._order(motion)
        N, m = len(motion), self.model
        Q, V, A = np.empty((N, m.nq)), np.empty((N, m.nv)), np.empty((N, m.nv))
        Gs = np.empty((N, m.nv, len(self.joints)))
        rate = _rate_function(motion)
        fol = self.follower
        start = 0
        if self.batched is not None and N > 1:
            try:
                q0, _ = fol.newton(self.configuration(motion.q[0]), motion.q[0])
            except CL.LoopError as exc:
                raise self._refuse(motion, 0, str(exc)) from None
            if self.compiled is not None:
                res = self.compiled.follow(q0, motion.t, motion.q, motion.v, motion.a, BRANCH_JUMP, self.threads)
                start = res.good  # trusted up to there; sample by sample from there on
                Q[:start], V[:start], A[:start], Gs[:start] = res.Q[:start], res.V[:start], res.A[:start], res.G[:start]
            else:
                start = self._follow_blocks(motion, q0, Q, V, A, Gs)
        for k in range(start, N):
            try:
                if k == 0:
                    q, J = fol.newton(self.configuration(motion.q[0]), motion.q[0])
                else:
                    q, J = self.follow(Q[k - 1], V[k - 1], A[k - 1], motion.t[k - 1], motion.t[k], motion.q[k], rate)
                G = fol.velocity_map(J)
            except CL.LoopError as exc:
                raise self._refuse(motion, k, str(exc)) from None
            Q[k], Gs[k] = q, G
            V[k] = G @ motion.v[k]
            A[k] = fol.acceleration(q, V[k], motion.a[k], J)
        return States(Q, V, A, Gs)

    def _follow_blocks(self, motion: JointTrajectory, q0: np.ndarray, Q, V, A, Gs) -> int:
        """The numpy whole-motion path in blocks of ``BL.CHUNK`` samples, each from the previous one's last (its
        working set stays in cache); fills Q, V, A, Gs in place and returns up to which sample they are trusted."""
        assert self.batched is not None
        N, k0 = len(motion), 0
        while True:
            sl = slice(k0, min(N, k0 + BL.CHUNK))
            res = BL.follow(self.batched, self.follower, q0, motion.t[sl], motion.q[sl], motion.v[sl], motion.a[sl], BRANCH_JUMP)
            start = k0 + res.good
            Q[k0:start], V[k0:start], A[k0:start], Gs[k0:start] = (
                res.Q[: res.good],
                res.V[: res.good],
                res.A[: res.good],
                res.G[: res.good],
            )
            if start < sl.stop or sl.stop == N:
                return start
            k0, q0 = sl.stop - 1, Q[sl.stop - 1]

    def task_motion(self, traj: Trajectory) -> JointTrajectory:
        """The actuated joints' motion that moves the end-effector frame along ``traj`` (its position; Newton on the
        closures and the task together, warm-started). Needs the description to name an end effector."""
        frame = self.description.end_effector
        if frame is None:
            raise DeltarodError(
                f"robot {self.name!r} ({self.description.source}) names no end effector: a task-space motion needs one"
            )
        fid = self.model.getFrameId(frame)
        m, loop, data = self.model, self.loop, self._data
        n = len(self.joints)
        act = list(loop.actuated_v)
        qa, va, aa = (np.empty((len(traj), n)) for _ in range(3))
        q = self.q_assembled
        for k in range(len(traj)):
            for _ in range(50):
                r = np.concatenate([CL.residual(loop, data, q), data.oMf[fid].translation - traj.p[k]])
                if np.abs(r).max() < 1e-13:
                    break
                J = np.vstack([CL.jacobian(loop, data, q), pin.getFrameJacobian(m, data, fid, CL.LWA)[:3]])
                q = pin.integrate(m, q, -CL.pinv(J) @ r)
            else:
                raise UnreachableError(
                    f"robot {self.name!r}: the end effector cannot reach sample {k} ({traj.sample_text(k)})", k, float(traj.t[k])
                )
            J = np.vstack([CL.jacobian(loop, data, q), pin.getFrameJacobian(m, data, fid, CL.LWA)[:3]])
            P = CL.pinv(J)
            v = P @ np.concatenate([np.zeros(loop.n_closure_rows), traj.v[k]])
            if np.abs(J @ v - np.concatenate([np.zeros(loop.n_closure_rows), traj.v[k]])).max() > 1e-9 * (
                1 + np.abs(traj.v[k]).max()
            ):
                raise UnreachableError(
                    f"robot {self.name!r}: the end effector's velocity at sample {k} cannot be produced (a singular pose)",
                    k,
                    float(traj.t[k]),
                )
            pin.forwardKinematics(m, data, q, v, np.zeros(m.nv))
            pin.updateFramePlacements(m, data)
            drift = np.concatenate(
                [
                    CL.acceleration_residual(loop, data, q, v, np.zeros(m.nv)),
                    pin.getFrameClassicalAcceleration(m, data, fid, CL.LWA).linear,
                ]
            )
            a = P @ (np.concatenate([np.zeros(loop.n_closure_rows), traj.a[k]]) - drift)
            qa[k], va[k], aa[k] = loop.actuated_positions(q), v[act], a[act]
        return JointTrajectory(traj.t, qa, va, aa, self.joints, traj.name)

    # ------------------------------------------------------------------ dynamics
    def _project(self, st: States, tau_tree: np.ndarray) -> np.ndarray:
        return np.einsum("nvk,nv->nk", st.G, tau_tree)

    def torques(self, motion: JointTrajectory, states: States | None = None) -> np.ndarray:
        """Actuator forces (N, n) N·m or N along ``motion``: G^T (rnea + damping + friction)."""
        st = self.states(motion) if states is None else states
        tree = CL.batched_rnea(self.model, st.q, st.v, st.a, self.threads) + CL.generalized_loads(self.model, st.v)
        tau = self._project(st, tree)
        require_finite(f"torques of robot {self.name!r}", tau, motion.t, motion.sample_text)
        return tau

    def terms(self, motion: JointTrajectory, states: States | None = None) -> TorqueTerms:
        """The torques split by body group (gravity at rest, inertia with g = 0), damping and friction (each (N, n))."""
        st = self.states(motion) if states is None else states
        out: dict[str, np.ndarray] = {}
        for group, gm in self.group_models.items():
            out[f"{group}_gravity"] = self._project(st, CL.batched_rnea(gm, st.q, None, None, self.threads))
            out[f"{group}_inertia"] = self._project(st, CL.batched_rnea(gm, st.q, st.v, st.a, self.threads, no_gravity=True))
        out["damping"] = self._project(st, self.model.damping * st.v)
        out["friction"] = self._project(st, self.model.friction * np.sign(st.v))
        require_finite(f"torques of robot {self.name!r}", out, motion.t, motion.sample_text)
        return TorqueTerms(motion.t, out, group_term_names(self.group_models), self.joints)

    def closure_forces(self, states: States, tau: np.ndarray) -> np.ndarray:
        """Closure forces (N, rows) N and N·m (minimum-norm where rows are redundant), on frame1 of each closure."""
        return np.array(
            [CL.constraint_forces(self.loop, self._data, q, v, a, t) for q, v, a, t in zip(states.q, states.v, states.a, tau)]
        ).reshape(len(tau), -1)


def _group_joints(desc: RobotDescription) -> dict[str, set[int]]:
    """Body group -> the joints whose bodies it holds; bodies with mass that no group names go to :data:`OTHER_GROUP`.

    Pinocchio merges links joined by fixed joints into one body: links of two groups in one body are refused."""
    m = desc.model
    out: dict[str, set[int]] = {}
    owner: dict[int, str] = {}
    for group, links in desc.groups.items():
        out[group] = set()
        for link in links:
            if not m.existFrame(link):
                raise DeltarodError(f"group {group!r}: link {link!r} is not in robot {desc.name!r} ({desc.source})")
            j = m.frames[m.getFrameId(link)].parentJoint
            if j in owner and owner[j] != group:
                raise DeltarodError(
                    f"groups {owner[j]!r} and {group!r} share the body of joint {m.names[j]!r} (links joined by fixed joints "
                    f"are one body in Pinocchio): put link {link!r} in one group with them ({desc.source})"
                )
            owner[j] = group
            out[group].add(j)
    rest = {j for j in range(1, m.njoints) if j not in owner and m.inertias[j].mass > 0}
    if rest:
        out[OTHER_GROUP] = rest
    return out


def _rate_function(motion: JointTrajectory):
    """v_act(t) (n,) between samples: analytic with segments, else from the cubic Hermite interpolant of the samples."""
    if motion.segments:
        return lambda t: motion.at(np.array([t]))[1][0]
    t, q, v = motion.t, motion.q, motion.v

    def rate(x: float) -> np.ndarray:
        k = int(np.clip(np.searchsorted(t, x) - 1, 0, len(t) - 2)) if len(t) > 1 else 0
        if len(t) == 1:
            return v[0]
        h = t[k + 1] - t[k]
        s = (x - t[k]) / h
        dh00, dh10, dh01, dh11 = 6 * s * s - 6 * s, 3 * s * s - 4 * s + 1, -6 * s * s + 6 * s, 3 * s * s - 2 * s
        return (dh00 * q[k] + dh01 * q[k + 1]) / h + dh10 * v[k] + dh11 * v[k + 1]

    return rate
