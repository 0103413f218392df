"""A validation run of any closed-loop robot: a simplified model against the exact reference, term by term, with
the reference's self-checks and what its closures leave free. Nothing is written here (see
:mod:`deltarod.reporting.robot_report`).

The ladder of a model with switches: the model as it is, each switch alone, and all of them (which, for a model
whose switches make every simplification exact, must meet the reference: a check of the model's own derivation).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core import optional
from ..core.joint_trajectories import JointTrajectory
from ..core.terms import TorqueTerms
from ..models import closed_loop as CL
from ..models import mujoco_generic, robot_checks
from ..models.checks import Check
from ..models.generic import Robot, States
from ..models.registry import Model
from . import compare, provenance

#: Relative difference below which two joints' largest errors tie (round-off of the torques is ~1e-13 relative).
TIE = 1e-9


@dataclass(frozen=True)
class RobotRun:
    """Everything a robot's validation report shows: the ``robot`` and ``motion``, the ``model`` (with the switches
    ``fix``), the reference's ``states``, terms and checks, the model's terms, its ``ladder`` (label -> terms), the
    closure forces (N, rows), the ``mobility`` and the numbers (``metrics``)."""

    robot: Robot
    motion: JointTrajectory
    model: Model
    fix: frozenset[str]
    states: States
    ref_terms: TorqueTerms
    model_terms: TorqueTerms
    ladder: dict[str, TorqueTerms]
    checks: list[Check]
    mobility: CL.Mobility
    closure_forces: np.ndarray
    metrics: dict = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)


def ladder_rungs(model: Model, fix: frozenset[str]) -> list[tuple[str, frozenset[str]]]:
    """(label, switches): the model as asked, each of its switches alone, all of them."""
    rungs = [("as asked" if fix else "the model", fix)]
    if model.switches:
        rungs += [(f"+{s}", frozenset({s})) for s in model.switches if frozenset({s}) != fix]
        if frozenset(model.switches) != fix and len(model.switches) > 1:
            rungs.append(("all switches", frozenset(model.switches)))
    return rungs


def run(robot: Robot, motion: JointTrajectory, model: Model, fix: frozenset[str] = frozenset(), command: str = "") -> RobotRun:
    """Compute a validation run (nothing is written). Raises naming the sample where the robot cannot follow."""
    st = robot.states(motion)
    ref_terms = robot.terms(motion, st)
    tau = ref_terms.total
    ladder = {label: model.compute_robot(robot, motion, f) for label, f in ladder_rungs(model, frozenset(fix))}
    model_terms = ladder[next(iter(ladder))]
    checks = robot_checks.run_all(robot, motion, st, tau)
    engine = engine_check(robot, st, tau)
    if engine is not None:
        checks.append(engine)
    forces = robot.closure_forces(st, tau)
    r = RobotRun(robot, motion, model, frozenset(fix), st, ref_terms, model_terms, ladder, checks, robot.mobility(), forces)
    r.metrics.update(metrics(r, command))
    return r


#: Largest Pinocchio-MuJoCo torque difference accepted (as for the Delta, docs/mujoco.md): both engines solve the same
#: equations from the same file; round-off is ~1e-13 N·m.
ENGINE_TOLERANCE = 1e-9


def engine_check(robot: Robot, st, tau: np.ndarray) -> Check | None:
    """The reference against MuJoCo (:mod:`deltarod.models.mujoco_generic`), when MuJoCo is installed and the robot
    came from MJCF; None otherwise (the report says why)."""
    if not optional.available("mujoco") or mujoco_generic.reason(robot) is not None:
        return None
    diff = float(np.abs(mujoco_generic.torques(robot, st) - tau).max())
    return Check(
        "engine cross-check (MuJoCo)",
        diff,
        ENGINE_TOLERANCE,
        "N·m",
        "largest |tau_MuJoCo − tau_Pinocchio|: MuJoCo's tree forces and its equality rows' Jacobian on the same motion",
    )


def engine_note(robot: Robot) -> str:
    """Why the MuJoCo cross-check is not in a report (empty when it is)."""
    if not optional.available("mujoco"):
        return "MuJoCo is not installed (pip install 'deltarod[mujoco]'): no cross-check with a second engine."
    why = mujoco_generic.reason(robot)
    return f"No cross-check with MuJoCo: {why}." if why else ""


def term_rows(ref: TorqueTerms, model: TorqueTerms) -> list[dict]:
    """One row per term the two share and actuator, and the total (:func:`deltarod.analysis.compare.model_table`),
    then one row per term only one of them has (its peak, which the other misses or adds entirely)."""
    rows = compare.model_table(ref, model)
    for name in [n for n in ref.names if n not in model.names] + [n for n in model.names if n not in ref.names]:
        side = ref if name in ref.names else model
        for i, a in enumerate(side.actuators):
            rows.append(
                {
                    "term": name,
                    "leg": a,
                    "only_in": "reference" if side is ref else "model",
                    "peak": float(compare.peak(side[name][:, i])),
                }
            )
    return rows


def worst_joint(largest, relative) -> int:
    """The joint (index) a report names as the worst: the largest error ``largest`` (n,); among joints that tie to
    :data:`TIE` (a symmetric motion gives mirror joints the same error to round-off, which must not decide), the one
    whose error is the larger share of its peak torque ``relative`` (n,)."""
    peak = np.asarray(largest, dtype=float)
    tied = peak >= (1.0 - TIE) * peak.max(initial=0.0)
    return int(np.argmax(np.where(tied, np.asarray(relative, dtype=float), -np.inf)))


def metrics(r: RobotRun, command: str) -> dict:
    """The run's numbers as metrics.json holds them."""
    robot, m = r.robot, r.mobility
    ref_total = r.ref_terms.total
    err = compare.error_stats(ref_total, r.model_terms.total)
    worst = worst_joint(err["max"], err["relative"])
    return {
        "run": {
            "robot": robot.name,
            "source": robot.description.source,
            "motion": r.motion.name,
            "samples": len(r.motion),
            "duration_s": r.motion.duration,
            "model": r.model.name,
            "model_kind": r.model.kind,
            "fix": sorted(r.fix),
            "command": command,
            "versions": provenance.versions(),
        },
        "robot": {
            "joints": robot.model.njoints - 1,
            "nq": robot.model.nq,
            "nv": robot.model.nv,
            "closures": [
                {"name": c.name, "kind": c.kind, "frame1": c.frame1, "frame2": c.frame2} for c in robot.description.closures
            ],
            "closure_rows": m.rows,
            "closure_rank": m.rank,
            "mobility": m.mobility,
            "actuated": list(robot.joints),
            "internal_freedoms": m.internal,
            "internal_inertia": m.internal_inertia,
            "internal_inertia_ratio": m.inertia_ratio,
            "mass_kg": float(sum(robot.model.inertias[j].mass for j in range(1, robot.model.njoints))),
            "groups": {
                g: list(robot.description.groups.get(g, ())) or sorted(robot.model.names[j] for j in js)
                for g, js in robot.groups.items()
            },
            "notes": list(robot.description.notes),
            "assembly": robot.assembly.text(),
        },
        "checks": [
            {"name": c.name, "value": c.value, "tolerance": c.tolerance, "unit": c.unit, "passed": c.passed, "status": c.status}
            for c in r.checks
        ],
        "checks_passed": r.passed,
        "reference": {
            "peak": compare.peak(ref_total).tolist(),
            "rms": compare.rms(ref_total).tolist(),
            "units": list(robot.units),
            "closure_force_peak": float(np.abs(r.closure_forces).max(initial=0.0)),
        },
        "model": {
            **err,
            "worst_actuator": robot.joints[worst],
            "worst_max": err["max"][worst],
            "terms": term_rows(r.ref_terms, r.model_terms),
        },
        "ladder": {label: compare.error_stats(ref_total, t.total) for label, t in r.ladder.items()},
    }
