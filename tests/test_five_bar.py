"""The planar five-bar (deltarod.robots.five_bar) and its lumped-mass model (deltarod.models.five_bar_lumped).

What is checked, and against what:
- the committed files in urdf/five_bar/ are what the generator writes now;
- the closed-form kinematics close the loop in Pinocchio's forward kinematics of every generated file (sidecar URDF,
  the 6D-weld and 3D example-parallel-robots URDFs, MJCF), and their rates, accelerations and Jacobian match finite
  differences of the positions;
- the model with its switch on equals an independent Newton-Euler derivation (free bodies with the joint reaction
  forces, written here) to 1e-10, and Pinocchio's RNEA of each generated file projected by the closed-form
  kinematics to 1e-10; without the switch it equals the exact statics by virtual work (written here), and differs
  in motion by exactly the lumping's inertia error, with the sign expected;
- bad parameters give one line naming the key.
Tests at the end use the generic loaders and solver (deltarod.robots.generic.load, deltarod.models.generic) and are
skipped, saying so, until those are merged.
"""

from __future__ import annotations

import importlib
import math
from pathlib import Path
from types import ModuleType

import numpy as np
import pinocchio as pin
import pytest
import yaml
import yourdfpy
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import committed
from deltarod.core import planar
from deltarod.core.errors import DeltarodError, ParameterError, UnreachableError
from deltarod.core.files import read_csv
from deltarod.core.joint_trajectories import JointTrajectory
from deltarod.models import five_bar_lumped as lumped
from deltarod.robots.five_bar import conventions, description, kinematics, motion
from deltarod.robots.five_bar import params as fb
from differences import five_point_errors

ROOT = Path(__file__).resolve().parents[1]
#: Examples per test scale with the profile's max_examples (100 in ``ci``, 2000 in ``long``; tests/conftest.py).
SCALE = settings().max_examples / 100
SLOW = [HealthCheck.too_slow, HealthCheck.filter_too_much]


def examples(n: int) -> int:
    return max(1, round(n * SCALE))


FOLDER = ROOT / "urdf" / "five_bar"


# ------------------------------------------------------------------------------------------------ strategies
@st.composite
def five_bars(draw) -> fb.FiveBarParams:
    """Valid five-bars: proximal links of 5-50 cm, distal ones 1/3 to 3 times as long, the home tip at a random
    fraction of the chains' reach, masses and inertias from 0 (a massless part) up, centres of mass anywhere on the
    distal link and on either side of the motor axis."""
    d = draw(st.floats(0.02, 0.3))
    l_p = draw(st.floats(0.05, 0.5))
    l_d = l_p * draw(st.floats(1 / 3, 3.0))  # links of comparable lengths, as five-bars have them
    lo, hi = max(abs(l_p - l_d), d) + 0.01, l_p + l_d - 0.01
    assume(hi > lo)
    s = lo + draw(st.floats(0.1, 0.9)) * (hi - lo)
    mass = st.floats(0.0, 3.0)
    values = dict(
        d=d,
        l_p=l_p,
        l_d=l_d,
        h_home=math.sqrt(s * s - d * d),
        m_p=draw(mass),
        c_p=draw(st.floats(-0.5, 1.0)) * l_p,
        I_p=draw(st.floats(0.0, 0.05)),
        m_d=draw(mass),
        c_d=draw(st.floats(0.0, 1.0)) * l_d,
        I_d=draw(st.floats(0.0, 0.05)),
        I_m=draw(st.floats(0.0, 0.05)),
        m_e=draw(mass),
        f_v=draw(st.floats(0.0, 1.0)),
        f_c=draw(st.floats(0.0, 1.0)),
        g=draw(st.sampled_from([0.0, 9.81, 24.8])),
    )
    try:
        return fb.FiveBarParams(**values)
    except ParameterError:
        assume(False)
        raise


@st.composite
def states(draw, n: int = 12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Samples (q, v, a), each (n, 2): motor angles within 0.25 rad of home, rates to 6 rad/s, accelerations to
    80 rad/s² (inverse dynamics is pointwise: the three need not come from one motion)."""
    arr = lambda lim: np.array(draw(st.lists(st.floats(-lim, lim), min_size=2 * n, max_size=2 * n))).reshape(n, 2)  # noqa: E731
    return arr(0.25), arr(6.0), arr(80.0)


def _motion(q, v, a, name="random") -> JointTrajectory:
    return JointTrajectory(np.arange(len(q)) * 1e-3, q, v, a, kinematics.ACTUATED, name)


def _state_or_reject(p, q, v, a, margin: float = 0.05):
    try:
        s = kinematics.motion(p, q, v, a)
    except UnreachableError:
        assume(False)
        raise
    m = s.margins()
    assume(min(np.abs(x).min() for x in m.values()) > margin)  # away from singularities (the Jacobian blows up there)
    return s


# ------------------------------------------------------------------------------------------------ files
def test_committed_files_are_current():
    """urdf/five_bar/ holds the description of the `standard` set: regenerate with `python -c "from
    deltarod.robots.five_bar import description, params; description.write(params.preset(), 'urdf/five_bar')"`."""
    desc = description.build(fb.preset())
    for name, text in (
        (description.PARAMS_NAME, desc.params),
        (description.URDF_NAME, desc.urdf),
        (description.CLOSURES_NAME, desc.sidecar),
    ):
        diff = committed.same_to_round_off((FOLDER / name).read_text(), text)
        assert diff is None, f"urdf/five_bar/{name} is stale ({diff}): regenerate it (see this test's docstring)"
    assert fb.load(FOLDER / description.PARAMS_NAME) == fb.preset()


def test_sidecar_names_what_the_urdf_has():
    doc = yaml.safe_load((FOLDER / description.CLOSURES_NAME).read_text())
    assert doc["format"] == "deltarod-closures/2" and doc["kind"] == "five_bar" and doc["urdf"] == description.URDF_NAME
    robot = yourdfpy.URDF.load(str(FOLDER / description.URDF_NAME), build_scene_graph=True, load_meshes=False)
    links = set(robot.link_map)
    assert {c["link1"] for c in doc["closures"]} | {c["link2"] for c in doc["closures"]} <= links
    assert {x for v in doc["groups"].values() for x in v} == links - {"base"}, "every link with mass in one group"
    assert doc["actuated"] == list(kinematics.ACTUATED) and set(doc["q0"]) == set(kinematics.JOINTS)
    assert fb.from_mapping(doc["parameters"]) == fb.preset()
    assert doc["gravity"] == [0.0, 0.0, -9.81]
    model = pin.buildModelFromUrdf(str(FOLDER / description.URDF_NAME))
    assert model.nq == 4 and [model.names[j] for j in range(1, 5)] == ["motor_left", "elbow_left", "motor_right", "elbow_right"]
    assert list(model.damping) == [0.02, 0.0, 0.02, 0.0] and list(model.friction) == [0.05, 0.0, 0.05, 0.0]


def test_write_is_whole_and_refuses_a_foreign_folder(tmp_path):
    out = tmp_path / "fb"
    paths = description.write(fb.preset(), out)
    assert [p.name for p in paths] == ["params.yaml", "five_bar.urdf", "deltarod_closures.yaml"]
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(DeltarodError):
        description.write(fb.preset(), foreign)
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]


# ------------------------------------------------------------------------------------------------ Pinocchio's view
def _models(tmp_path, p) -> dict[str, pin.Model]:
    """Pinocchio models of every generated file of ``p``."""
    out = {}
    u = tmp_path / "own.urdf"
    u.write_text(description.urdf(p))
    out["sidecar"] = pin.buildModelFromUrdf(str(u))
    for kind in ("6d", "3d"):
        conventions.write_epr(p, tmp_path / f"epr{kind}", kind)
        out[kind] = pin.buildModelFromUrdf(str(tmp_path / f"epr{kind}" / conventions.EPR_URDF))
    x = conventions.write_mjcf(p, tmp_path / "five_bar.xml")
    out["mjcf"] = pin.buildModelAndConstraintsFromMJCF(str(x))[0]
    return out


def _full(model: pin.Model, p: fb.FiveBarParams, s: kinematics.FiveBarState, k: int, which: str = "q") -> np.ndarray:
    """Sample k of the state as the model's configuration (``q``), velocity (``v``) or acceleration (``a``)."""
    motor = {"q": s.q, "v": s.v, "a": s.a}[which][k]
    passive = {"q": s.passive_q, "v": s.passive_v, "a": s.passive_a}[which][k]
    vals = dict(zip(kinematics.JOINTS, [*motor, *passive]))
    # the 6D variant's cut joint turns the cut body from the left distal link's angle to the right one's
    d = {"q": s.psi_d, "v": s.dpsi_d, "a": s.ddpsi_d}[which][k]
    vals["tip_free"] = d[1] - d[0] - ((p.home.psi_d[1] - p.home.psi_d[0]) if which == "q" else 0.0)
    x = np.zeros(model.nq if which == "q" else model.nv)
    for j in range(1, model.njoints):
        x[model.joints[j].idx_q if which == "q" else model.joints[j].idx_v] = vals[model.names[j]]
    return x


def _passive_map(model: pin.Model, s: kinematics.FiveBarState, k: int) -> np.ndarray:
    """G (nv, 2): every joint's rate per motor rate at sample k (the closed-form kinematics' derivatives)."""
    rows = {"motor_left": [1.0, 0.0], "motor_right": [0.0, 1.0]}
    dd = s.dpsi_d_dq[k]  # d psi_d / d q (link, motor)
    rows["elbow_left"] = list(dd[0] - [1.0, 0.0])
    rows["elbow_right"] = list(dd[1] - [0.0, 1.0])
    rows["tip_free"] = list(dd[1] - dd[0])
    G = np.zeros((model.nv, 2))
    for j in range(1, model.njoints):
        G[model.joints[j].idx_v] = rows[model.names[j]]
    return G


def pinocchio_torques(model: pin.Model, p: fb.FiveBarParams, s: kinematics.FiveBarState) -> np.ndarray:
    """Motor torques (N, 2) from Pinocchio's RNEA of the open tree along the closed-form motion, projected by G
    (virtual power: tau = G^T rnea), plus the model's own damping and dry friction at the motors."""
    data = model.createData()
    out = np.empty((len(s.q), 2))
    for k in range(len(s.q)):
        q, v, a = (_full(model, p, s, k, w) for w in "qva")
        G = _passive_map(model, s, k)
        out[k] = G.T @ (pin.rnea(model, data, q, v, a) + model.damping * v + model.friction * np.sign(v))
    return out


def test_forward_kinematics_closes_every_generated_loop(tmp_path):
    """At closed-form configurations along the standard motion, the generated files' closure frames coincide in
    Pinocchio's forward kinematics (the 6D weld's whole frame; the points otherwise), to 1e-12 m or rad."""
    p = fb.preset()
    s = kinematics.of_trajectory(p, motion.standard(p))
    models = _models(tmp_path, p)
    for name, model in models.items():
        data = model.createData()
        worst = 0.0
        for k in range(0, len(s.q), 50):
            pin.framesForwardKinematics(model, data, _full(model, p, s, k))
            if name == "6d":
                a, b = (data.oMf[model.getFrameId(f)] for f in ("tip_cut", "tip_right"))
                err = float(np.linalg.norm(pin.log6(a.actInv(b)).vector))
            elif name == "mjcf":
                tips = [data.oMf[model.getFrameId(f"distal_{side}")].act(np.array([p.l_d, 0, 0])) for side in ("left", "right")]
                err = float(np.linalg.norm(tips[0] - tips[1]))
            else:
                f1, f2 = ("tip_left", "tip_right") if name == "3d" else ("distal_left", "distal_right")
                off = np.zeros(3) if name == "3d" else np.array([p.l_d, 0, 0])
                err = float(np.linalg.norm(data.oMf[model.getFrameId(f1)].act(off) - data.oMf[model.getFrameId(f2)].act(off)))
            tip = data.oMf[model.getFrameId("distal_left")].act(np.array([p.l_d, 0, 0]))
            err = max(err, float(np.linalg.norm(tip[[0, 2]] - s.tip[k])), abs(tip[1]))
            worst = max(worst, err)
        assert worst < 1e-12, f"{name}: closure residual {worst:.3g}"


def test_forward_and_inverse_kinematics_agree():
    p = fb.preset()
    tips = motion.tip_waypoints(p)
    q = kinematics.inverse(p, tips)
    np.testing.assert_allclose(kinematics.forward(p, q)[0], tips, atol=1e-14)
    np.testing.assert_allclose(q[0], 0.0, atol=1e-14)  # home is all zeros
    with pytest.raises(UnreachableError, match=r"^five-bar: sample 1: tip \(0, -1\) m is out of reach"):
        kinematics.inverse(p, [[0, -0.3], [0, -1.0]])
    wide = p.replace(d=0.2)  # elbows up to 0.8 m apart, more than the distal links' 0.6 m
    q = [[np.pi - wide.home.psi_p[0], -wide.home.psi_p[1]]]  # both proximal links horizontal, outwards
    with pytest.raises(
        UnreachableError, match=r"^five-bar: sample 0 \(t = 2 s\): motor angles .* rad cannot be assembled: the elbows are 0.8 m"
    ):
        kinematics.forward(wide, q, t=np.array([2.0]))


@settings(max_examples=examples(40), suppress_health_check=SLOW)
@given(p=five_bars(), data=st.data())
def test_rates_accelerations_and_jacobian_match_finite_differences(p, data):
    """Along q(t) = q0 + v0 t + a0 t²/2 + j t³/6, five-point differences (h = 1 ms) of the closed-form positions give
    the closed-form rates and accelerations to 1e-5 of their size (truncation h^4 times the fifth or sixth
    derivative, round-off 1e-16/h²: both far below); central differences in q give the Jacobian to 1e-7."""
    q0, v0, a0 = data.draw(states(n=1))
    jerk = np.array(data.draw(st.lists(st.floats(-500, 500), min_size=2, max_size=2)))
    s = _state_or_reject(p, q0, v0, a0, margin=0.3)

    def at(t):
        q = q0 + v0 * t + a0 * t * t / 2 + jerk * t**3 / 6
        tip, _, psi_p, psi_d = kinematics.forward(p, q)
        return np.concatenate([tip[0], psi_p[0], psi_d[0]])

    got_v = np.concatenate([s.tip_v[0], s.dpsi_p[0], s.dpsi_d[0]])
    got_a = np.concatenate([s.tip_a[0], s.ddpsi_p[0], s.ddpsi_d[0]])
    scale = 1 + np.abs(got_v).max() ** 2 + np.abs(got_a).max()
    err_v, err_a = five_point_errors(at, got_v, got_a)
    assert err_v < 1e-6 * scale
    assert err_a < 1e-6 * scale
    eps = 1e-6
    for j in range(2):
        dq = np.zeros(2)
        dq[j] = eps
        tp, _, _, dp = kinematics.forward(p, q0 + dq)
        tm, _, _, dm = kinematics.forward(p, q0 - dq)
        np.testing.assert_allclose((tp - tm)[0] / (2 * eps), s.jacobian[0, :, j], atol=1e-7 * (1 + np.abs(s.jacobian).max()))
        np.testing.assert_allclose((dp - dm)[0] / (2 * eps), s.dpsi_d_dq[0, :, j], atol=1e-7 * (1 + np.abs(s.dpsi_d_dq).max()))


def test_standard_motion_is_inside_the_workspace_away_from_singularities(tmp_path):
    p = fb.preset()
    traj = motion.standard(p)
    assert traj.name == "five-bar-gate" and traj.joints == kinematics.ACTUATED
    assert len(traj) == 1101 and np.allclose(np.diff(traj.t), 1e-3)
    s = kinematics.of_trajectory(p, traj)
    assert min(np.abs(x).min() for x in s.margins().values()) > 0.9  # every sine of the singular angles
    np.testing.assert_allclose(traj.q[[0, -1]], 0.0, atol=1e-14)
    np.testing.assert_allclose(traj.v[[0, -1]], 0.0, atol=1e-14)
    assert 0.2 < np.abs(traj.q).max() < 1.0 and np.abs(s.tip_a).max() < 20.0
    path = tmp_path / "gate.csv"
    motion.write(path, traj)
    cols = read_csv(
        path, ["t", "q_motor_left", "q_motor_right", "v_motor_left", "v_motor_right", "a_motor_left", "a_motor_right"]
    )
    np.testing.assert_array_equal(cols["a_motor_right"], traj.a[:, 1])
    assert (
        path.read_text().splitlines()[0] == "t,q_motor_left,v_motor_left,a_motor_left,q_motor_right,v_motor_right,a_motor_right"
    )


# ------------------------------------------------------------------------------------------------ independent derivations
def newton_euler(p: fb.FiveBarParams, s: kinematics.FiveBarState) -> np.ndarray:
    """The exact motor torques (N, 2) by Newton-Euler on free bodies: each distal link's moment balance about its
    elbow (the elbow's force drops out) gives the tip pin's force F (that of the right link on the left one); each
    distal link's force balance its elbow force; each proximal link's moment balance about its motor axis the motor
    torque. The end effector is a point mass on the left distal link's tip. Friction: f_v q' + f_c sign(q')."""
    g = np.array([0.0, -p.g])
    kappa = p.c_d / p.l_d
    ed = planar.e(s.psi_d)  # (N, 2, 2)
    r = s.tip[:, None, :] - s.elbows  # tip - elbow
    Gd = s.elbows + p.c_d * ed  # distal centres of mass
    aGd = (1 - kappa) * s.elbows_a + kappa * s.tip_a[:, None, :]
    ee = p.m_e * (s.tip_a - g)  # what the end effector needs from the left distal link's tip
    # moments about E_i:  cross(r_L, F - ee) + cross(Gd_L - E_L, m g) = I_d psi''_L + cross(Gd_L - E_L, m aG_L)
    #                     cross(r_R, -F)     + cross(Gd_R - E_R, m g) = I_d psi''_R + cross(Gd_R - E_R, m aG_R)
    lever = Gd - s.elbows
    b = p.I_d * s.ddpsi_d + planar.cross(lever, p.m_d * (aGd - g))
    b[:, 0] += planar.cross(r[:, 0], ee)
    A = np.stack([np.stack([r[:, 0, 1], -r[:, 0, 0]], -1), -np.stack([r[:, 1, 1], -r[:, 1, 0]], -1)], axis=1)
    F = np.linalg.solve(A, b[..., None])[..., 0]
    FE = p.m_d * (aGd - g)  # force of proximal_i on distal_i at E_i
    FE[:, 0] += ee - F
    FE[:, 1] += F
    A_pts = kinematics.motors(p)[None]
    Gp = A_pts + p.c_p * planar.e(s.psi_p)
    I_A = p.I_m + p.I_p + p.m_p * p.c_p**2
    tau = I_A * s.ddpsi_p + planar.cross(s.elbows - A_pts, FE) - planar.cross(Gp - A_pts, p.m_p * np.broadcast_to(g, Gp.shape))
    return tau + p.f_v * s.v + p.f_c * np.sign(s.v)


def hand_statics(p: fb.FiveBarParams, qL: float, qR: float) -> tuple[float, float]:
    """Motor torques holding the five-bar at rest against gravity, by virtual work, in scalar arithmetic:
    tau_j = dV/dq_j with V = g (m_p (z_Gp,L + z_Gp,R) + m_d (z_Gd,L + z_Gd,R) + m_e z_T). The tip's virtual
    displacement dT follows from (T - E_i) . (dT - dE_i) = 0 for both distal links (two equations, Cramer's rule)."""
    pl, pr = p.home.psi_p[0] + qL, p.home.psi_p[1] + qR
    E = [(-p.d + p.l_p * math.cos(pl), -p.l_p * math.sin(pl)), (p.d + p.l_p * math.cos(pr), -p.l_p * math.sin(pr))]
    dx, dz = E[1][0] - E[0][0], E[1][1] - E[0][1]
    dist = math.hypot(dx, dz)
    h = math.sqrt(p.l_d**2 - dist**2 / 4)
    T = (E[0][0] + dx / 2 + h * dz / dist, E[0][1] + dz / 2 - h * dx / dist)  # the "down" branch
    r = [(T[0] - E[i][0], T[1] - E[i][1]) for i in range(2)]
    dE = [(-p.l_p * math.sin(pl), -p.l_p * math.cos(pl)), (-p.l_p * math.sin(pr), -p.l_p * math.cos(pr))]
    det = r[0][0] * r[1][1] - r[0][1] * r[1][0]
    kappa = p.c_d / p.l_d
    tau = []
    for j in range(2):
        rhs = [r[i][0] * dE[i][0] * (i == j) + r[i][1] * dE[i][1] * (i == j) for i in range(2)]
        dTz = (r[0][0] * rhs[1] - r[1][0] * rhs[0]) / det
        dEz = [dE[i][1] * (i == j) for i in range(2)]
        dGpz = [p.c_p / p.l_p * dEz[i] for i in range(2)]
        dGdz = [(1 - kappa) * dEz[i] + kappa * dTz for i in range(2)]
        tau.append(p.g * (p.m_p * sum(dGpz) + p.m_d * sum(dGdz) + p.m_e * dTz))
    return tau[0], tau[1]


@settings(max_examples=examples(60), suppress_health_check=SLOW)
@given(p=five_bars(), x=states())
def test_all_switches_on_is_the_newton_euler_dynamics(p, x):
    """With distal-rotation on, the model is the exact rigid-body dynamics: it equals the Newton-Euler derivation
    above to 1e-10 of the torques' size (both are closed-form: only round-off separates them)."""
    q, v, a = x
    s = _state_or_reject(p, q, v, a)
    exact = newton_euler(p, s)
    model = lumped.torques(p, _motion(q, v, a), {"distal-rotation"})
    assert np.abs(model - exact).max() <= 1e-10 * max(1.0, np.abs(exact).max())


@settings(max_examples=examples(30), suppress_health_check=SLOW)
@given(p=five_bars(), x=states(n=4))
def test_exact_model_is_pinocchios_rnea_of_the_generated_files(tmp_path_factory, p, x):
    """Pinocchio's RNEA of each generated file (own URDF, 6D and 3D example-parallel-robots URDFs, MJCF), projected
    by the closed-form kinematics, equals the model with its switch on to 1e-10 of the torques' size: the files
    hold the parameters' masses, inertias, friction and geometry."""
    q, v, a = x
    s = _state_or_reject(p, q, v, a)
    model = lumped.torques(p, _motion(q, v, a), "all")
    scale = max(1.0, np.abs(model).max())
    for name, m in _models(tmp_path_factory.mktemp("fb"), p).items():
        m.gravity.linear = np.array([0.0, 0.0, -p.g])  # the example-parallel-robots files carry no gravity
        assert np.abs(pinocchio_torques(m, p, s) - model).max() <= 1e-10 * scale, name


@settings(max_examples=examples(60), suppress_health_check=SLOW)
@given(p=five_bars(), x=states(n=3))
def test_lumped_statics_are_the_exact_statics(p, x):
    """At rest the lumped model is exact for any distal mass: the split by the centre of mass keeps each distal
    link's mass and first moment, and the weight depends on nothing else. Checked against the virtual-work statics
    (to 1e-10 of the size); with distal mass the torques do depend on it (the check is not vacuous)."""
    q = x[0]
    zero = np.zeros_like(q)
    _state_or_reject(p, q, zero, zero)
    hand = np.array([hand_statics(p, *row) for row in q])
    got = lumped.torques(p, _motion(q, zero, zero))
    assert np.abs(got - hand).max() <= 1e-10 * max(1.0, np.abs(hand).max())
    np.testing.assert_allclose(lumped.torques(p, _motion(q, zero, zero), "all"), got, atol=1e-10 * max(1.0, np.abs(hand).max()))
    if p.m_d > 0.1 and p.g > 0:
        light = p.replace(m_d=0.0)
        assert np.abs(lumped.torques(light, _motion(q, zero, zero)) - got).max() > 1e-6


@settings(max_examples=examples(60), suppress_health_check=SLOW)
@given(p=five_bars(), x=states())
def test_the_lumping_error_is_the_distal_links_rotational_inertia(p, x):
    """Lumped minus exact is (m_d c_d (l_d - c_d) - I_d) (d psi_d/dq)^T psi_d'' summed over the distal links, in the
    distal group's inertia term only; zero with massless distal links. For uniform links (I_d = m_d l_d²/12, c_d =
    l_d/2) the lumped links are too heavy to turn: from rest without gravity, q''.(tau_lumped - tau_exact) >= 0."""
    q, v, a = x
    s = _state_or_reject(p, q, v, a)
    mot = _motion(q, v, a)
    lump, exact = lumped.terms(p, mot), lumped.terms(p, mot, {"distal-rotation"})
    dI = p.m_d * p.c_d * (p.l_d - p.c_d) - p.I_d
    expected = dI * np.einsum("nlj,nl->nj", s.dpsi_d_dq, s.ddpsi_d)
    scale = max(1.0, np.abs(exact.total).max())
    assert np.abs((lump.total - exact.total) - expected).max() <= 1e-10 * scale
    for name in lumped.NAMES:
        if name != "distal_inertia":
            assert np.abs(lump[name] - exact[name]).max() <= 1e-10 * scale, name
    massless = p.replace(m_d=0.0, I_d=0.0)
    np.testing.assert_allclose(lumped.torques(massless, mot), lumped.torques(massless, mot, "all"), atol=1e-12 * scale)
    uniform = p.replace(c_d=p.l_d / 2, I_d=p.m_d * p.l_d**2 / 12, g=0.0)
    rest = _motion(q, np.zeros_like(v), a)
    gap = lumped.torques(uniform, rest) - lumped.torques(uniform, rest, "all")
    assert np.all(np.einsum("nj,nj->n", a, gap) >= -1e-12 * scale)


def test_standard_robot_lumping_error_on_the_standard_motion():
    """The finding on the standard robot and motion, stated so that a change shows: the lumped model's largest error
    is 0.067 N·m, 2.9 % of the largest exact torque and 7.1 % of the largest exact distal inertia torque (the distal
    links and the payload; measured, the window is +-20 %), all of it in the distal group, zero where the motion
    rests."""
    p = fb.preset()
    traj = motion.standard(p)
    lump, exact = lumped.terms(p, traj), lumped.terms(p, traj, "all")
    err = np.abs(lump.total - exact.total)
    assert 0.8 * 0.0671 < err.max() < 1.2 * 0.0671
    assert 0.8 * 0.029 < err.max() / np.abs(exact.total).max() < 1.2 * 0.029
    assert 0.8 * 0.0713 < err.max() / np.abs(exact["distal_inertia"]).max() < 1.2 * 0.0713
    assert np.abs(lump.group("distal") - exact.group("distal")).max() == pytest.approx(err.max(), rel=1e-12)
    assert err[0].max() < 1e-12 and err[-1].max() < 1e-12


# ------------------------------------------------------------------------------------------------ the model's interface
def test_terms_interface():
    p = fb.preset()
    traj = motion.standard(p)
    t = lumped.terms(p.to_dict(), traj)  # a robot description's parameters (a mapping) work as well
    assert t.names == ("proximal_gravity", "proximal_inertia", "distal_gravity", "distal_inertia", "damping", "friction")
    assert t.actuators == ("motor_left", "motor_right") and t.groups == ("proximal", "distal")
    assert t.total.shape == (len(traj), 2)
    assert lumped.SWITCHES == ("distal-rotation",)
    with pytest.raises(DeltarodError, match=r"^the five-bar lumped model has no switch 'rod-inertia'; valid: distal-rotation$"):
        lumped.terms(p, traj, {"rod-inertia"})
    swapped = JointTrajectory(traj.t, traj.q[:, ::-1], traj.v[:, ::-1], traj.a[:, ::-1], ("motor_right", "motor_left"))
    np.testing.assert_array_equal(lumped.torques(p, swapped), lumped.torques(p, traj))  # columns found by name
    with pytest.raises(DeltarodError, match=r"has no joint 'motor_right'"):
        lumped.terms(p, JointTrajectory(traj.t, traj.q[:, :1], traj.v[:, :1], traj.a[:, :1], ("motor_left",)))


# ------------------------------------------------------------------------------------------------ parameters
@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"l_p": -0.2}, r"^five-bar parameters: l_p must be positive and at most 100 m \(proximal link length"),
        ({"m_d": -1.0}, r"^five-bar parameters: m_d must not be negative \(mass of one distal link, kg\), got -1$"),
        ({"I_d": float("nan")}, r"^five-bar parameters: I_d must be finite"),
        ({"g": "9.81"}, r"^five-bar parameters: g must be a number"),
        ({"c_d": 0.4}, r"^five-bar parameters: c_d must lie within \[0, l_d\] = \[0, 0.3\] m"),
        ({"h_home": 0.9}, r"^five-bar parameters: h_home = 0.9 m puts the tip .* out of the reach \[0.1, 0.5\] m"),
        ({"h_home": 0.0 + 1e-3}, r"^five-bar parameters: the home pose of h_home = 0.001 m is near a singularity"),
    ],
)
def test_bad_parameters_name_the_key(change, message):
    with pytest.raises(ParameterError, match=message) as info:
        fb.preset().replace(**change)
    assert "\n" not in str(info.value) and info.value.key == next(iter(change))


def test_parameter_files(tmp_path):
    p = fb.preset()
    path = tmp_path / "p.yaml"
    fb.save(p, path)
    assert fb.load(path) == p
    path.write_text("base: standard\nm_e: 0.5\n")
    assert fb.load(path) == p.replace(m_e=0.5)
    path.write_text("base: standard\nm_x: 0.5\n")
    with pytest.raises(ParameterError, match=r"p.yaml: unknown key 'm_x'; expected keys: d, l_p"):
        fb.load(path)
    path.write_text("d: 0.1\n")
    with pytest.raises(ParameterError, match=r"p.yaml: missing key l_p \(proximal link length"):
        fb.load(path)
    path.write_text("base: standard\nm_p: -2\n")
    with pytest.raises(ParameterError, match=r"^\S*p.yaml: m_p must not be negative"):
        fb.load(path)


# ------------------------------------------------------------------------------------------------ after merge: the generic path
def _generic() -> tuple[object, object]:
    """The loader and the generic solver of issue 17, or a skip saying they are not merged yet."""
    try:
        solver = importlib.import_module("deltarod.models.generic")
        pkg = importlib.import_module("deltarod.robots.generic")
        load = getattr(pkg, "load", None)
        if load is None:
            load = importlib.import_module("deltarod.robots.generic.load")
    except ImportError as exc:
        pytest.skip(f"the generic loaders and solver are not merged yet ({exc})")
    if isinstance(load, ModuleType):
        load = load.load
    return load, solver.Robot


@pytest.fixture(scope="module")
def loaded(tmp_path_factory):
    """The standard five-bar loaded four ways: its sidecar, the 6D and 3D example-parallel-robots folders, MJCF."""
    load, Robot = _generic()
    tmp = tmp_path_factory.mktemp("fb_loaded")
    p = fb.preset()
    conventions.write_epr(p, tmp / "weld", "6d")
    conventions.write_epr(p, tmp / "point", "3d")
    x = conventions.write_mjcf(p, tmp / "five_bar.xml")
    paths = {"sidecar": FOLDER, "6d": tmp / "weld", "3d": tmp / "point", "mjcf": x}
    return {k: Robot(load(v)) for k, v in paths.items()}


def test_loaded_five_bar_gives_the_same_torques_every_way(loaded):
    """(After merge.) The four descriptions give the same torques along the standard motion to 1e-9 N·m (the 6D weld
    and the 3D point closure to 1e-10 N·m), and equal the model with its switch on to 1e-10 N·m."""
    traj = motion.standard(fb.preset())
    tau = {k: np.asarray(r.torques(traj)) for k, r in loaded.items()}
    exact = lumped.torques(fb.preset(), traj, "all")
    assert np.abs(tau["sidecar"] - exact).max() < 1e-10
    for k, x in tau.items():
        assert np.abs(x - tau["sidecar"]).max() < 1e-9, k
    assert np.abs(tau["6d"] - tau["3d"]).max() < 1e-10  # the bound for the weld against the point closure


def test_loaded_five_bar_terms_by_group_and_statics(loaded):
    """(After merge.) The exact terms by body group equal the switch-on model's group by group to 1e-10 N·m, and
    the statics at rest equal the virtual-work derivation."""
    p = fb.preset()
    traj = motion.standard(p)
    ref = loaded["sidecar"].terms(traj)
    model = lumped.terms(p, traj, "all")
    for g in lumped.GROUPS:
        assert np.abs(ref.group(g) - model.group(g)).max() < 1e-10, g
    for q in ([0.0, 0.0], [0.3, -0.2], [-0.25, 0.1]):  # one pose per motion: the solver follows a motion's samples
        rest = _motion(np.array([q]), np.zeros((1, 2)), np.zeros((1, 2)))
        assert np.abs(np.asarray(loaded["sidecar"].torques(rest))[0] - hand_statics(p, *q)).max() < 1e-10


def test_robot_form_on_the_loaded_five_bar(loaded):
    """(After merge.) The model in robot form takes a loaded five-bar's parameters from its description: the same
    terms as from the parameter set; it applies to the five-bar and says why not to another robot."""
    traj = motion.standard(fb.preset())
    robot = loaded["sidecar"]
    assert lumped.applies(robot.description) is None
    a, b = lumped.robot_terms(robot, traj), lumped.terms(fb.preset(), traj)
    assert a.names == b.names and all(np.array_equal(a[k], b[k]) for k in a.names)
    assert lumped.robot_terms(robot, traj, "all").actuators == tuple(robot.joints)
    why = lumped.applies(loaded["mjcf"].description)  # MJCF carries no kind nor parameters
    assert why is not None and why.startswith("the five-bar lumped model is for robots of kind 'five_bar'")


def test_the_robot_summary_says_how_motions_are_solved(loaded):
    """Point closures and no internal freedom: compiled C (or, without a compiler, the whole motion at once in numpy);
    a 6D weld: the Pinocchio walk, saying why."""
    fast = ("motions walked sample by sample in compiled C", "motions solved whole")
    assert loaded["sidecar"].solver_text().startswith(fast)
    assert loaded["3d"].solver_text().startswith(fast)
    assert loaded["6d"].solver_text() == "motions walked sample by sample: a closure is 6D"
