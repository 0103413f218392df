"""The generated description: committed files up to date, loadable by Pinocchio and yourdfpy, the specification's
inertias, visual geometry, and clear errors for a malformed description."""

from __future__ import annotations

import io
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from hypothesis import given
from hypothesis import strategies as st

import committed
from deltarod import preset
from deltarod.core import urdf_text
from deltarod.core.errors import DeltarodError
from deltarod.models import reference
from deltarod.robots.delta_rod import description

ROOT = Path(__file__).resolve().parents[1]


def test_committed_urdf_is_current():
    """urdf/ holds the description of the `paper` set; regenerate with `deltarod urdf --out urdf`."""
    desc = description.build(preset("paper"))
    for name, text in ((description.URDF_NAME, desc.urdf), (description.CLOSURES_NAME, desc.sidecar())):
        diff = committed.same_to_round_off((ROOT / "urdf" / name).read_text(), text)
        assert diff is None, f"urdf/{name} is stale ({diff}): run `deltarod urdf --out urdf`"


def test_committed_files_load_in_pinocchio_and_yourdfpy():
    urdf = ROOT / "urdf" / description.URDF_NAME
    model = pin.buildModelFromUrdf(str(urdf))
    assert model.nv == 24 and model.nq == 25  # 3 motors, 6 bars x 2, free platform 6, rod 2 + 1
    robot = yourdfpy.URDF.load(str(urdf), build_scene_graph=True, load_meshes=False)
    assert len(robot.link_map) == 20
    assert {"motor_1", "motor_2", "motor_3", "rod_slide", "platform_free"} <= set(robot.joint_map)
    desc = description.load(urdf)
    assert len(desc.closures) == 7 and desc.actuated == ("motor_1", "motor_2", "motor_3")


@given(st.text(alphabet=st.sampled_from("ab \"'&<>\n\r\t;#é"), max_size=12) | st.text(max_size=12))
def test_attribute_values_are_quoted_as_the_standard_library_quotes_them(text):
    """urdf_text.quoteattr (written out to keep xml.sax, which imports urllib.request, off the reference's start-up)
    gives what xml.sax.saxutils.quoteattr gives, on names with quotes of both kinds, markup and control characters."""
    assert urdf_text.quoteattr(text) == quoteattr(text)


def test_visual_geometry_present():
    robot = yourdfpy.URDF.load(io.StringIO(description.build(preset("paper")).urdf), load_meshes=False)
    shapes = {
        type(g).__name__
        for link in robot.link_map.values()
        for vis in link.visuals
        for g in (vis.geometry.cylinder, vis.geometry.sphere)
        if g is not None
    }
    assert shapes == {"Cylinder", "Sphere"}
    for link in ("upper_arm_1", "bar_2_neg", "platform", "upper_rod", "lower_rod", "base"):
        assert robot.link_map[link].visuals, link


@pytest.mark.parametrize("pset", ["paper", "paper-identified"])
def test_inertias_as_spec(pset):
    """Total mass, and each slender body's inertia about its joint as the specification says."""
    prm = preset(pset)
    model = pin.buildModelFromXML(description.build(prm).urdf)
    total = sum(model.inertias[j].mass for j in range(1, model.njoints))
    assert total == pytest.approx(3 * prm.m_a + 6 * prm.m_b + prm.m_p + prm.m_l1 + prm.m_l2, abs=1e-12)
    arm = model.inertias[model.getJointId("motor_1")]
    # about the motor axis (local y) through A: m a²/3 + I_m
    Iy = arm.inertia[1, 1] + arm.mass * (arm.lever[0] ** 2 + arm.lever[2] ** 2)
    assert Iy == pytest.approx(prm.m_a * prm.a**2 / 3 + prm.I_m, abs=1e-14)
    bar = model.inertias[model.getJointId("bar_1_pos_tilt")]
    assert bar.inertia[2, 2] == 0.0 and bar.inertia[0, 0] == pytest.approx(prm.m_b * prm.b**2 / 12, abs=1e-15)
    assert np.allclose(bar.lever, [0, 0, -prm.b / 2])
    low = model.inertias[model.getJointId("rod_slide")]
    assert low.mass == prm.m_l2 and np.allclose(low.lever, [0, 0, prm.l2 / 2])
    assert model.damping[model.joints[model.getJointId("rod_slide")].idx_v] == prm.c_d


def test_loaded_description_gives_same_torques(tmp_path):
    """What is written to disk is what is computed: the reference built from the files equals the in-memory one."""
    from deltarod.core import trajectories

    prm = preset("paper-identified")
    urdf, _ = description.write(prm, tmp_path)
    traj = trajectories.standard("line")
    a = reference.from_description(prm, description.load(urdf)).torques(traj)
    b = reference.build(prm).torques(traj)
    assert np.array_equal(a, b)


def test_malformed_sidecar_errors(tmp_path):
    (tmp_path / "x_closures.yaml").write_text("actuated: [motor_1]\nclosures:\n  - name: c\n    link1: a\n")
    with pytest.raises(DeltarodError, match=r"x_closures.yaml: closure 0 is malformed"):
        description.read_sidecar(tmp_path / "x_closures.yaml")
    (tmp_path / "y_closures.yaml").write_text("just: text\n")
    with pytest.raises(DeltarodError, match="expected a mapping with keys 'actuated' and 'closures'"):
        description.read_sidecar(tmp_path / "y_closures.yaml")


def test_closure_on_unknown_link_errors():
    from deltarod.models import closed_loop

    model = pin.buildModelFromXML(description.build(preset("paper")).urdf)
    with pytest.raises(DeltarodError, match="link 'nope' is not in the model"):
        closed_loop.from_model(model, [("c", "nope", (0, 0, 0), "platform", (0, 0, 0))], ["motor_1"])


def test_malformed_urdf_errors(tmp_path):
    prm = preset("paper")
    bad = description.Description("<robot name='x'><link name='a'>", (), ("motor_1",), {})
    with pytest.raises(DeltarodError, match="URDF"):
        reference.from_description(prm, bad)
