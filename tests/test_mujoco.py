"""The second engine: MuJoCo's closed-loop inverse dynamics on the generated MJCF against the Pinocchio reference.

Tolerance of the engine comparison: 1e-9 N·m (see docs/mujoco.md). Both sides solve the same problem (the
MJCF's inertias, with 1e-12 kg·m² axial inertia, on both); their measured difference is ~1e-14 N·m on
torques of ~10 N·m, and the floors themselves move the torques by < 5e-13 N·m from the specification's robot.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

import pinocchio as pin  # noqa: E402
from click.testing import CliRunner  # noqa: E402

from deltarod import preset  # noqa: E402
from deltarod.cli import main  # noqa: E402
from deltarod.core import files, trajectories  # noqa: E402
from deltarod.core.errors import DeltarodError  # noqa: E402
from deltarod.core.terms import TERM_NAMES, read_terms  # noqa: E402
from deltarod.models import mujoco_reference as MR  # noqa: E402
from deltarod.models import reference  # noqa: E402
from deltarod.robots.delta_rod import description, mjcf  # noqa: E402

SETS = ("paper", "paper-identified")
NAMES = trajectories.STANDARD_NAMES
TOL = 1e-9  # N·m, engine against engine
#: mj_inverse with the equalities on, against the closed-loop torques, on the paper set's gate: measured
#: 6.116 N·m (docs/mujoco.md); asserted with margin.
EQ_ON_MIN_DIFF = 5.0


@pytest.fixture(scope="module")
def engines():
    return {s: MR.build(preset(s)) for s in SETS}


@pytest.fixture(scope="module")
def matched():
    return {s: MR.matched_reference(preset(s)) for s in SETS}


@pytest.fixture(scope="module")
def refs():
    return {s: reference.build(preset(s)) for s in SETS}


def _slender(model):
    """MuJoCo ids of the bodies whose specification inertia has no axial moment (bars, rods)."""
    names = [f"bar_{i}_{s}" for i in (1, 2, 3) for s in ("pos", "neg")] + ["upper_rod", "lower_rod"]
    return [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in names]


# ---------------------------------------------------------------------------------------------- agreement
@pytest.mark.parametrize("pset", SETS)
@pytest.mark.parametrize("name", NAMES)
def test_engines_agree(engines, matched, refs, pset, name):
    """MuJoCo and Pinocchio torques agree to 1e-9 N·m, both with axial inertia 1e-12 kg·m²; and against the
    the specification's own reference (axial inertia 0, massless crosses) to the same tolerance."""
    traj = trajectories.standard(name)
    eng, ref = engines[pset], matched[pset]
    assert mjcf.AXIAL <= 1e-12
    assert np.all(eng.model.body_inertia[_slender(eng.model), 2] <= 1e-12)
    for jname in ("bar_1_pos_tilt", "rod_tilt", "rod_slide"):
        assert ref.model.inertias[ref.model.getJointId(jname)].inertia[2, 2] <= 1e-12
    tau_mj = eng.torques(traj)
    tau_pin = ref.torques(traj)
    assert tau_mj.shape == (len(traj), 3) and np.abs(tau_pin).max() > 1.0
    assert np.abs(tau_mj - tau_pin).max() < TOL, np.abs(tau_mj - tau_pin).max()
    assert np.abs(tau_mj - refs[pset].torques(traj)).max() < TOL


@pytest.mark.parametrize("pset", SETS)
@pytest.mark.parametrize("name", NAMES)
def test_states_close_the_loops_in_mujoco(engines, pset, name):
    """The converted states are a closed-loop motion for MuJoCo's own kinematics (sites, velocities,
    accelerations): this is what checks the free joint's conventions."""
    eng, traj = engines[pset], trajectories.standard(name)
    ms = eng.states(traj)
    pos, vel, acc = eng.closure_residuals(ms)
    assert pos < 1e-12 and vel < 1e-12 and acc < 1e-10, (pos, vel, acc)
    # and the platform follows the trajectory (MuJoCo's free joint: world position, velocity, acceleration)
    j = mujoco.mj_name2id(eng.model, mujoco.mjtObj.mjOBJ_JOINT, "platform_free")
    kq, kv = eng.model.jnt_qposadr[j], eng.model.jnt_dofadr[j]
    assert np.array_equal(ms.qpos[:, kq : kq + 3], traj.p) and np.all(ms.qpos[:, kq + 3] == 1.0)
    assert np.abs(ms.qvel[:, kv : kv + 3] - traj.v).max() < 1e-15 and np.abs(ms.qacc[:, kv : kv + 3] - traj.a).max() < 1e-15


@pytest.mark.parametrize("pset", SETS)
def test_terms_agree(engines, matched, pset):
    traj = trajectories.standard("gate")
    eng = engines[pset]
    tt, rt = eng.terms(traj), matched[pset].terms(traj)
    for k in TERM_NAMES:
        assert np.abs(tt[k] - rt[k]).max() < TOL, k
    assert np.abs(tt.total - eng.torques(traj)).max() < 1e-12  # rne-per-group path against mj_inverse path
    if pset == "paper-identified":
        assert np.abs(tt["rod_damping"]).max() > 1e-3 and np.abs(tt["friction"]).max() > 0.5


def test_tree_dynamics_agree_in_random_states(engines, matched):
    """Away from the closed loop too, with the platform rotated: MuJoCo's mj_inverse (constraints off) on the
    converted state equals Pinocchio's rnea + damping, the free joint's forces mapped by its rotation."""
    eng, ref = engines["paper-identified"], matched["paper-identified"]
    model, rng = ref.model, np.random.default_rng(7)
    N = 20
    q = rng.uniform(-1.0, 1.0, (N, model.nq))
    v, a = rng.normal(size=(N, model.nv)), rng.normal(size=(N, model.nv))
    kq = ref.iq["platform_free"]
    quat = rng.normal(size=(N, 4))
    q[:, kq + 3 : kq + 7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    ms = eng.convert(reference.States(q, v, a, None, None))
    tree, _ = eng._run(eng._tree_model(), ms, friction=True)
    data = model.createData()
    for n in range(N):
        expected = pin.rnea(model, data, q[n], v[n], a[n]) + model.damping * v[n] + model.friction * np.sign(v[n])
        R = pin.Quaternion(q[n, kq + 6], *q[n, kq + 3 : kq + 6]).matrix()
        for j in range(1, model.njoints):
            name, iv, nv = model.names[j], model.joints[j].idx_v, model.joints[j].nv
            mv = eng.model.jnt_dofadr[mujoco.mj_name2id(eng.model, mujoco.mjtObj.mjOBJ_JOINT, name)]
            got = tree[n, mv : mv + nv]
            if name == "platform_free":  # MuJoCo's force is dual to the world linear velocity
                got = np.concatenate([R.T @ got[:3], got[3:]])
            assert np.abs(got - expected[iv : iv + nv]).max() < 1e-11 * (1 + np.abs(expected).max()), name


# ---------------------------------------------------------------------------------------------- the MJCF
@pytest.mark.parametrize("pset", SETS)
def test_mjcf_same_mass_and_joints_as_urdf(engines, pset):
    prm = preset(pset)
    urdf = pin.buildModelFromXML(description.build(prm).urdf)
    m = engines[pset].model
    # the crosses (7) carry 1e-14 kg each in the MJCF
    assert abs(m.body_mass.sum() - pin.computeTotalMass(urdf)) < 1e-12
    assert (m.nv, m.nq, m.njnt) == (urdf.nv, urdf.nq, urdf.njoints - 1) == (24, 25, 19)
    names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)}
    assert names == set(list(urdf.names)[1:])
    assert m.neq == 7 and {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_EQUALITY, k) for k in range(7)} == {
        c.name for c in description.build(prm).closures
    }
    motor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "motor_1")
    slide = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "rod_slide")
    assert m.dof_damping[m.jnt_dofadr[motor]] == prm.f_v and m.dof_frictionloss[m.jnt_dofadr[motor]] == prm.f_c
    assert m.dof_damping[m.jnt_dofadr[slide]] == prm.c_d


def test_mjcf_write_and_load(tmp_path):
    path = mjcf.write(preset("paper"), tmp_path / "sub" / "robot.xml")
    assert path.read_text() == mjcf.build(preset("paper"))
    assert mujoco.MjModel.from_xml_path(str(path)).nv == 24
    assert sorted(p.name for p in path.parent.iterdir()) == [".deltarod-output.json", "robot.xml"]  # nothing temporary left


def test_mjcf_loads_in_pinocchio_parser(tmp_path, matched):
    """Pinocchio's MJCF parser (4.1) reads only the first body under <worldbody>: the `base` tree, without the
    platform (a MuJoCo free joint must be a top-level body). What it reads is the URDF's tree: the same
    joints, masses, and inverse dynamics, and the closure sites where MuJoCo puts them."""
    path = mjcf.write(preset("paper"), tmp_path / "deltarod.xml")
    pm = pin.buildModelFromMJCF(str(path))
    ref = matched["paper"]
    um = ref.model
    assert set(pm.names) == set(um.names) - {"platform_free"} and pm.nv == um.nv - 6
    assert abs(pin.computeTotalMass(pm) - (pin.computeTotalMass(um) - preset("paper").m_p)) < 1e-12
    rng = np.random.default_rng(3)
    pd, ud = pm.createData(), um.createData()
    eng_m = mujoco.MjModel.from_xml_path(str(path))
    eng_d = mujoco.MjData(eng_m)
    for _ in range(5):
        qu, vu, au = pin.neutral(um), rng.normal(size=um.nv), rng.normal(size=um.nv)
        qp, vp, ap = pin.neutral(pm), np.zeros(pm.nv), np.zeros(pm.nv)
        for j in range(1, pm.njoints):
            ju = um.joints[um.getJointId(pm.names[j])]
            qu[ju.idx_q] = qp[pm.joints[j].idx_q] = rng.uniform(-1.0, 1.0)
            vp[pm.joints[j].idx_v], ap[pm.joints[j].idx_v] = vu[ju.idx_v], au[ju.idx_v]
        tau_u, tau_p = pin.rnea(um, ud, qu, vu, au), pin.rnea(pm, pd, qp, vp, ap)
        for j in range(1, pm.njoints):  # the platform is a branch of its own: the other joints do not see it
            ju = um.joints[um.getJointId(pm.names[j])]
            assert abs(tau_p[pm.joints[j].idx_v] - tau_u[ju.idx_v]) < 1e-12, pm.names[j]
        # the closure sites: Pinocchio's frames at MuJoCo's site positions
        pin.framesForwardKinematics(pm, pd, qp)
        for j in range(1, pm.njoints):
            mj_j = mujoco.mj_name2id(eng_m, mujoco.mjtObj.mjOBJ_JOINT, pm.names[j])
            eng_d.qpos[eng_m.jnt_qposadr[mj_j]] = qp[pm.joints[j].idx_q]
        mujoco.mj_kinematics(eng_m, eng_d)
        for k in range(eng_m.nsite):
            name = mujoco.mj_id2name(eng_m, mujoco.mjtObj.mjOBJ_SITE, k)
            if name.endswith("_a"):
                assert np.abs(pd.oMf[pm.getFrameId(name)].translation - eng_d.site_xpos[k]).max() < 1e-12, name


# ---------------------------------------------------------------------------------------------- mj_inverse
def test_mj_inverse_with_equalities_is_not_closed_loop(engines):
    """With the equalities on, mj_inverse computes the constraint forces from the constraint's residual
    acceleration (soft constraints), not from the load. Measured on the gate: 6.12 N·m from the closed-loop
    torques with MuJoCo 4.0 (where the residual of an exact motion is zero: it returns the open tree's
    torques), 5.93 N·m with 3.2 (where the forces are D J'v instead). At rest, with any version, the
    closures carry nothing and mj_inverse returns the open tree's torques (arm and bars hanging free)."""
    eng = engines["paper"]
    traj = trajectories.standard("gate")
    ms = eng.states(traj)
    tau, eq = eng.torques(traj, ms), eng.inverse_with_equalities(traj, ms)
    assert np.abs(eq - tau).max() > EQ_ON_MIN_DIFF
    rest = trajectories.static((0.0, 0.0, -0.8))
    mr = eng.states(rest)
    held, eq_rest = eng.torques(rest, mr), eng.inverse_with_equalities(rest, mr)
    tree = eng._run(eng._tree_model(), mr)[0][:, list(eng.motor_dofs)]
    assert np.abs(eq_rest - tree).max() < 1e-12
    assert np.all(held < -3.0) and np.all(np.abs(eq_rest - held) > 2.0)


# ---------------------------------------------------------------------------------------------- errors, CLI
def test_missing_mujoco_says_how_to_install(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco now raises ImportError
    with pytest.raises(DeltarodError, match=r"pip install 'deltarod\[mujoco\]'"):
        MR.torques(preset("paper"), trajectories.standard("gate"))
    out = CliRunner().invoke(main, ["torques", "--trajectory", "gate", "--model", "mujoco", "--out", str(tmp_path / "x.csv")])
    assert out.exit_code != 0 and "deltarod[mujoco]" in out.output and not (tmp_path / "x.csv").exists()


def test_unreachable_names_the_sample(engines):
    with pytest.raises(DeltarodError, match="sample 0"):
        engines["paper"].torques(trajectories.static((0.0, 0.0, -0.1)))


def test_cli_mjcf(tmp_path):
    out = tmp_path / "F.xml"
    res = CliRunner().invoke(main, ["mjcf", "--params", "paper-identified", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert out.read_text() == mjcf.build(preset("paper-identified"))
    assert mujoco.MjModel.from_xml_path(str(out)).neq == 7


def test_cli_torques_mujoco(tmp_path, refs):
    out, terms, fast = tmp_path / "tau.csv", tmp_path / "terms.csv", tmp_path / "fast.csv"
    args = ["torques", "--trajectory", "line", "--params", "paper-identified", "--model", "mujoco"]
    res = CliRunner().invoke(main, args + ["--out", str(out), "--terms", str(terms)])
    assert res.exit_code == 0, res.output
    assert "model mujoco" in res.output
    t, tau = files.read_torques(out)
    expected = refs["paper-identified"].torques(trajectories.standard("line"))
    assert t.shape == (501,) and np.abs(tau - expected).max() < TOL
    assert np.abs(read_terms(terms).total - tau).max() < 1e-12
    res = CliRunner().invoke(main, args + ["--out", str(fast)])
    assert res.exit_code == 0, res.output
    assert np.abs(files.read_torques(fast)[1] - tau).max() < 1e-12
    res = CliRunner().invoke(main, args + ["--fix", "all", "--out", str(tmp_path / "no.csv")])
    assert res.exit_code != 0 and "--fix applies to --model paper only" in res.output
