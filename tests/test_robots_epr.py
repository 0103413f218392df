"""The Delta with ball-jointed bars in the example-parallel-robots convention (tests/robots_epr.py): assembled at
its neutral configuration, closure frames present; it loads with mobility 9 (6 internal freedoms, the bars'
spins) for 3 motors, and, its bars having no axial inertia, gives the Delta reference's torques."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import yaml

import robots_epr
from deltarod import preset
from deltarod.core import trajectories
from deltarod.core.joint_trajectories import JointTrajectory
from deltarod.models import reference
from deltarod.models.generic import Robot
from deltarod.robots.delta_rod import kinematics
from deltarod.robots.generic.load import load


@pytest.mark.parametrize("rod", [False, True])
@pytest.mark.parametrize("pset", ["paper", "paper-identified"])
def test_delta_with_ball_joints_is_assembled_at_its_neutral_configuration(tmp_path, pset, rod):
    """With every joint at 0 (the arms horizontal) each closure's two frames coincide to 1e-12 m, the platform's
    centre lies below the base's centre at the depth the bars reach, and every name robot.yaml gives is in the URDF."""
    p = preset(pset)
    folder = robots_epr.write_delta(p, tmp_path, rod=rod)
    doc = yaml.safe_load((folder / robots_epr.YAML_NAME).read_text())
    model = pin.buildModelFromUrdf(str(folder / robots_epr.URDF_NAME))  # ball joints as their revolute placeholders
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    assert len(doc["closed_loop"]) == len(doc["type"]) == 5 + rod and set(doc["type"]) == {"3d"}
    assert len(doc["joint_name"]) == 7 and set(doc["joint_type"]) == {"SPHERICAL"}
    for name in doc["joint_name"] + doc["name_mot"]:
        assert model.existJointName(name), name
    for a, b in doc["closed_loop"]:
        gap = data.oMf[model.getFrameId(a)].translation - data.oMf[model.getFrameId(b)].translation
        assert np.linalg.norm(gap) < 1e-12, (a, b)
    centre = data.oMf[model.getFrameId("platform")].act(-(p.r * np.array([1.0, 0, 0]) + p.h * np.array([0, 1.0, 0])))
    np.testing.assert_allclose(centre, [0.0, 0.0, robots_epr.home_depth(p)], atol=1e-12)
    np.testing.assert_allclose(data.oMf[model.getFrameId("platform")].rotation, np.eye(3), atol=1e-12)
    mass = sum(model.inertias[j].mass for j in range(1, model.njoints))
    assert mass == pytest.approx(3 * p.m_a + 6 * p.m_b + p.m_p + rod * (p.m_l1 + p.m_l2), rel=1e-12)


@pytest.mark.parametrize("rod", [False, True])
def test_delta_with_ball_joints_gives_the_reference_torques(tmp_path, rod):
    """Mobility 9 for 3 motors (the six bars' spins are internal freedoms, carrying no inertia here);
    along the standard gate the torques equal the Delta reference's to 1e-9 N·m (without the rod: the reference of
    the same robot with the rod's masses and damping set to 0)."""
    p = preset("paper")
    if not rod:
        p = p.replace(m_l1=0.0, m_l2=0.0, c_d=0.0)
    robot = Robot(load(robots_epr.write_delta(p, tmp_path, rod=rod)))
    mob = robot.mobility()
    assert (mob.mobility, mob.internal) == (9, 6) and mob.inertia_ratio < 1e-12
    assert robot.solver_text() == "motions walked sample by sample: it has 6 internal freedoms (the minimum-norm rule is walked)"
    traj = trajectories.standard("gate")
    jm = kinematics.trajectory_joints(p, traj)
    motion = JointTrajectory(traj.t, jm.theta, jm.dtheta, jm.ddtheta, ("motor_1", "motor_2", "motor_3"), "gate")
    ref = reference.build(p).torques(traj)
    assert np.abs(robot.torques(motion) - ref).max() < 1e-9
