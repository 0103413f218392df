"""The leg with a four-bar knee (deltarod.robots.four_bar_knee): committed files current, the closed-form kinematics
closing the loop in Pinocchio and matching finite differences, the exact torques (Pinocchio's RNEA of the generated
URDFs projected by the closed-form kinematics) against statics by virtual work, written here in scalar arithmetic.
Tests at the end use the generic loaders and solver of issue 17 and are skipped, saying so, until those are merged."""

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
from deltarod.core.errors import ParameterError, UnreachableError
from deltarod.core.joint_trajectories import JointTrajectory
from deltarod.robots.four_bar_knee import description, kinematics, motion
from deltarod.robots.four_bar_knee import params as kp
from differences import five_point_errors

ROOT = Path(__file__).resolve().parents[1]
#: Examples per test scale with the profile's max_examples (100 in ``ci``, 2000 in ``long``; tests/conftest.py).
SCALE = settings().max_examples / 100
SLOW = [HealthCheck.too_slow, HealthCheck.filter_too_much]


def examples(n: int) -> int:
    return max(1, round(n * SCALE))


FOLDER = ROOT / "urdf" / "four_bar_knee"


@st.composite
def legs(draw) -> kp.KneeParams:
    """Valid legs: the coupler length drawn inside the range that closes the four-bar at home."""
    p = kp.preset()
    values = p.to_dict()
    values.update(
        l_t=draw(st.floats(0.15, 0.6)),
        l_s=draw(st.floats(0.15, 0.6)),
        r_c=draw(st.floats(0.02, 0.1)),
        l_v=draw(st.floats(0.02, 0.1)),
        lever=draw(st.floats(-2.8, -1.2)),
        hip_home=draw(st.floats(-0.6, 0.6)),
        knee_home=draw(st.floats(0.1, 1.2)),
        m_f=draw(st.floats(0.0, 2.0)),
        I_m=draw(st.floats(0.0, 0.05)),
        c_r=draw(st.floats(0.0, 0.3)),
        g=draw(st.sampled_from([0.0, 9.81])),
    )
    ps = kp.KneeParams
    psi_t = math.pi / 2 + values["hip_home"]
    knee = values["l_t"] * np.array([math.cos(psi_t), -math.sin(psi_t)])
    psi_v = psi_t + values["knee_home"] + values["lever"]
    lever_pt = knee + values["l_v"] * np.array([math.cos(psi_v), -math.sin(psi_v)])
    dist = float(np.linalg.norm(lever_pt))
    lo, hi = abs(dist - values["r_c"]), dist + values["r_c"]
    values["l_c"] = lo + draw(st.floats(0.2, 0.8)) * (hi - lo)
    try:
        return ps(**values)
    except ParameterError:
        assume(False)
        raise


def _state_or_reject(p, q, v, a, margin: float = 0.1):
    try:
        s = kinematics.motion(p, q, v, a)
    except UnreachableError:
        assume(False)
        raise
    assume(min(np.abs(x).min() for x in s.margins().values()) > margin)
    return s


def _full(model: pin.Model, s: kinematics.KneeState, k: int, which: str) -> np.ndarray:
    motor = {"q": s.q, "v": s.v, "a": s.a}[which][k]
    passive = {"q": s.passive_q, "v": s.passive_v, "a": s.passive_a}[which][k]
    vals = dict(zip(kinematics.JOINTS, [*motor, *passive]))
    x = np.zeros(model.nq if which == "q" else model.nv)
    for j in range(1, model.njoints):
        x[model.joints[j].idx_q if which == "q" else model.joints[j].idx_v] = vals[model.names[j]]
    return x


def pinocchio_torques(model: pin.Model, s: kinematics.KneeState) -> np.ndarray:
    """Motor torques (N, 2): G^T (RNEA of the open tree + the joints' damping and dry friction) along the closed-form
    motion, G the closed-form map from motor rates to every joint's rate."""
    D = s.dpsi_dq  # thigh, crank, coupler, shank
    data = model.createData()
    out = np.empty((len(s.q), 2))
    for k in range(len(s.q)):
        rows = {"hip": [1.0, 0.0], "knee_motor": [0.0, 1.0], "knee": D[k, 3] - D[k, 0], "coupler_pin": D[k, 2] - D[k, 1]}
        G = np.zeros((model.nv, 2))
        for j in range(1, model.njoints):
            G[model.joints[j].idx_v] = rows[model.names[j]]
        q, v, a = (_full(model, s, k, w) for w in "qva")
        out[k] = G.T @ (pin.rnea(model, data, q, v, a) + model.damping * v + model.friction * np.sign(v))
    return out


def hand_statics(p: kp.KneeParams, s: kinematics.KneeState, k: int) -> tuple[float, float]:
    """Motor torques holding the leg at rest, by virtual work: tau_j = g sum m dz/dq_j. The coupler's and the lever's
    virtual turns follow from the loop B + l_c e(psi_r) = K + l_v e(psi_v) dotted with e(psi_v) (which removes the
    lever's turn) and with e(psi_r) (which removes the coupler's):
    d psi_r = (dK - dB).e_v / (l_c e'_r.e_v), d psi_v = (dB - dK).e_r / (l_v e'_v.e_r)."""
    pt, pc, pr, ps = (float(x) for x in s.psi[k])
    pv = ps + p.lever
    e = lambda a: (math.cos(a), -math.sin(a))  # noqa: E731
    de = lambda a: (-math.sin(a), -math.cos(a))  # noqa: E731
    dot = lambda u, w: u[0] * w[0] + u[1] * w[1]  # noqa: E731
    tau = []
    for j in range(2):
        dK = tuple(p.l_t * c * (j == 0) for c in de(pt))
        dB = tuple(p.r_c * c * (j == 1) for c in de(pc))
        diff = (dK[0] - dB[0], dK[1] - dB[1])
        dpr = dot(diff, e(pv)) / (p.l_c * dot(de(pr), e(pv)))
        dpv = -dot(diff, e(pr)) / (p.l_v * dot(de(pv), e(pr)))
        dz = {
            "thigh": p.c_t * de(pt)[1] * (j == 0),
            "crank": p.c_k * de(pc)[1] * (j == 1),
            "coupler": dB[1] + p.c_r * de(pr)[1] * dpr,
            "shank": dK[1] + p.c_s * de(ps)[1] * dpv,
            "foot": dK[1] + p.l_s * de(ps)[1] * dpv,
        }
        mass = {"thigh": p.m_t, "crank": p.m_k, "coupler": p.m_r, "shank": p.m_s, "foot": p.m_f}
        tau.append(p.g * sum(mass[b] * dz[b] for b in dz))
    return tau[0], tau[1]


def _model(tmp_path: Path, p: kp.KneeParams, epr: bool = False) -> pin.Model:
    if epr:
        description.write_epr(p, tmp_path / "epr")
        return pin.buildModelFromUrdf(str(tmp_path / "epr" / description.EPR_URDF))
    path = tmp_path / "knee.urdf"
    path.write_text(description.urdf(p))
    return pin.buildModelFromUrdf(str(path))


# ------------------------------------------------------------------------------------------------ files
def test_committed_files_are_current():
    """urdf/four_bar_knee/ holds the description of the `standard` set: regenerate with `python -c "from
    deltarod.robots.four_bar_knee import description, params; description.write(params.preset(), 'urdf/four_bar_knee')"`."""
    desc = description.build(kp.preset())
    for name, text in (
        (description.PARAMS_NAME, desc.params),
        (description.URDF_NAME, desc.urdf),
        (description.CLOSURES_NAME, desc.sidecar),
    ):
        diff = committed.same_to_round_off((FOLDER / name).read_text(), text)
        assert diff is None, f"urdf/four_bar_knee/{name} is stale ({diff}): regenerate it (see this test's docstring)"
    assert kp.load(FOLDER / description.PARAMS_NAME) == kp.preset()


def test_sidecar_names_what_the_urdf_has():
    doc = yaml.safe_load((FOLDER / description.CLOSURES_NAME).read_text())
    assert doc["format"] == "deltarod-closures/2" and doc["kind"] == "four_bar_knee"
    robot = yourdfpy.URDF.load(str(FOLDER / description.URDF_NAME), build_scene_graph=True, load_meshes=False)
    links = set(robot.link_map)
    assert {doc["closures"][0]["link1"], doc["closures"][0]["link2"]} <= links
    assert {x for v in doc["groups"].values() for x in v} == links - {"base"}
    assert doc["actuated"] == ["hip", "knee_motor"] and set(doc["q0"]) == set(kinematics.JOINTS)
    assert kp.from_mapping(doc["parameters"]) == kp.preset()
    model = pin.buildModelFromUrdf(str(FOLDER / description.URDF_NAME))
    assert sorted(model.names[j] for j in range(1, model.njoints)) == sorted(kinematics.JOINTS)


def test_forward_kinematics_closes_the_loop(tmp_path):
    """At closed-form configurations along the standard motion the closure points coincide in Pinocchio's forward
    kinematics of both URDFs (own and example-parallel-robots), to 1e-12 m."""
    p = kp.preset()
    s = kinematics.of_trajectory(p, motion.standard(p))
    for epr in (False, True):
        model = _model(tmp_path, p, epr)
        data = model.createData()
        worst = 0.0
        for k in range(0, len(s.q), 50):
            pin.framesForwardKinematics(model, data, _full(model, s, k, "q"))
            if epr:
                a, b = (data.oMf[model.getFrameId(f)].translation for f in ("knee_rod_A", "knee_rod_B"))
            else:
                a = data.oMf[model.getFrameId("coupler")].act(np.array([p.l_c, 0, 0]))
                b = data.oMf[model.getFrameId("shank")].act(np.array(description.lever_point(p)))
            knee = data.oMf[model.getFrameId("shank")].translation
            worst = max(worst, float(np.linalg.norm(a - b)), float(np.linalg.norm(knee[[0, 2]] - s.knee[k])))
        assert worst < 1e-12, f"epr={epr}: closure residual {worst:.3g}"


@settings(max_examples=examples(40), suppress_health_check=SLOW)
@given(p=legs(), data=st.data())
def test_rates_accelerations_and_jacobian_match_finite_differences(p, data):
    """Along a cubic motion of the motors, five-point differences of the closed-form angles give the closed-form
    rates and accelerations to 1e-6 of their size (the smallest error over three steps, tests/differences.py);
    central differences in q give the Jacobian to 1e-7. Only states whose transmission sines exceed 0.3."""
    f = lambda lim: np.array(data.draw(st.lists(st.floats(-lim, lim), min_size=2, max_size=2)))  # noqa: E731
    q0, v0, a0, jerk = f(0.3), f(5.0), f(60.0), f(500.0)
    s = _state_or_reject(p, q0, v0, a0, margin=0.3)

    def at(t):
        return kinematics.motion(p, q0 + v0 * t + a0 * t * t / 2 + jerk * t**3 / 6, np.zeros(2), np.zeros(2)).psi[0]

    scale = 1 + np.abs(s.dpsi).max() ** 2 + np.abs(s.ddpsi).max()
    err_v, err_a = five_point_errors(at, s.dpsi[0], s.ddpsi[0])
    assert err_v < 1e-6 * scale
    assert err_a < 1e-6 * scale
    eps = 1e-6
    for j in range(2):
        dq = np.zeros(2)
        dq[j] = eps
        fd = (kinematics.motion(p, q0 + dq, v0, a0).psi - kinematics.motion(p, q0 - dq, v0, a0).psi)[0] / (2 * eps)
        assert np.abs(fd - s.dpsi_dq[0, :, j]).max() < 1e-7 * (1 + np.abs(s.dpsi_dq).max())


@settings(max_examples=examples(40), suppress_health_check=SLOW)
@given(p=legs(), data=st.data())
def test_exact_statics_equal_virtual_work(tmp_path_factory, p, data):
    """At rest, Pinocchio's RNEA of the generated URDF projected by the closed-form kinematics (the exact torques)
    equals the virtual-work statics, in both conventions, to 1e-10 of the size."""
    q = np.array(data.draw(st.lists(st.floats(-0.3, 0.3), min_size=2, max_size=2)))[None]
    s = _state_or_reject(p, q, np.zeros_like(q), np.zeros_like(q))
    hand = np.array(hand_statics(p, s, 0))
    tmp = tmp_path_factory.mktemp("knee")
    for epr in (False, True):
        model = _model(tmp, p, epr)
        model.gravity.linear = np.array([0.0, 0.0, -p.g])
        got = pinocchio_torques(model, s)[0]
        assert np.abs(got - hand).max() <= 1e-10 * max(1.0, np.abs(hand).max()), f"epr={epr}"


def test_power_balance_of_the_projected_torques(tmp_path):
    """A check that the projection is consistent (no term is lost): along the standard motion the power tau . q'
    equals the rate of change of the open tree's kinetic plus potential energy (Pinocchio's), central differences at
    1 kHz, to 1e-4 of the peak power (the differences' truncation at this step), without friction."""
    p = kp.preset().replace(f_v=0.0, f_c=0.0)
    traj = motion.standard(p)
    s = kinematics.of_trajectory(p, traj)
    model = _model(tmp_path, p)
    data = model.createData()
    tau = pinocchio_torques(model, s)
    energy = np.empty(len(s.q))
    for k in range(len(s.q)):
        q, v = _full(model, s, k, "q"), _full(model, s, k, "v")
        energy[k] = pin.computeKineticEnergy(model, data, q, v) + pin.computePotentialEnergy(model, data, q)
    power = np.einsum("nj,nj->n", tau, s.v)
    dE = np.gradient(energy, traj.t)
    assert np.abs(power - dE)[1:-1].max() < 1e-4 * np.abs(power).max()


def test_standard_motion_stays_away_from_dead_points():
    p = kp.preset()
    traj = motion.standard(p)
    assert traj.name == "knee-step" and traj.joints == ("hip", "knee_motor") and len(traj) == 1301
    s = kinematics.of_trajectory(p, traj)
    assert min(np.abs(x).min() for x in s.margins().values()) > 0.8
    assert 0.5 < np.ptp(s.passive_q[:, 0]) < 1.2  # the knee folds and opens
    with pytest.raises(
        UnreachableError, match=r"^four-bar knee: sample \d+ \(t = .* s\): motor angles .* cannot close the four-bar"
    ):
        motion.standard(p.replace(l_v=0.03))  # a lever shorter than the crank: the crank cannot turn so far


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"r_c": 0.0}, r"^four-bar knee parameters: r_c must be positive"),
        ({"m_s": -0.1}, r"^four-bar knee parameters: m_s must not be negative \(shank mass, kg\)"),
        ({"lever": 10.0}, r"^four-bar knee parameters: lever must be within \[-2 pi, 2 pi\] rad"),
        ({"l_c": 1.0}, r"^four-bar knee parameters: l_c = 1 m cannot close the four-bar at the home pose"),
    ],
)
def test_bad_parameters_name_the_key(change, message):
    with pytest.raises(ParameterError, match=message) as info:
        kp.preset().replace(**change)
    assert info.value.key == next(iter(change))


def test_parameter_files(tmp_path):
    path = tmp_path / "knee.yaml"
    kp.save(kp.preset(), path)
    assert kp.load(path) == kp.preset()
    path.write_text("base: standard\nm_f: 1.5\n")
    assert kp.load(path) == kp.preset().replace(m_f=1.5)


# ------------------------------------------------------------------------------------------------ after merge
def _generic():
    try:
        solver = importlib.import_module("deltarod.models.generic")
        pkg = importlib.import_module("deltarod.robots.generic")
        load = getattr(pkg, "load", None) or importlib.import_module("deltarod.robots.generic.load")
    except ImportError as exc:
        pytest.skip(f"the generic loaders and solver are not merged yet ({exc})")
    return (load.load if isinstance(load, ModuleType) else load), solver.Robot


def test_loaded_knee_torques_and_statics(tmp_path):
    """(After merge.) The leg loaded from its sidecar and from the example-parallel-robots folder gives the same
    torques along the standard motion (1e-9 N·m), equal to the projection of Pinocchio's RNEA above (1e-10 N·m);
    at rest, the virtual-work statics."""
    load, Robot = _generic()
    p = kp.preset()
    description.write_epr(p, tmp_path / "epr")
    robots = {"sidecar": Robot(load(FOLDER)), "epr": Robot(load(tmp_path / "epr"))}
    traj = motion.standard(p)
    ref = pinocchio_torques(_model(tmp_path, p), kinematics.of_trajectory(p, traj))
    tau = {k: np.asarray(r.torques(traj)) for k, r in robots.items()}
    assert np.abs(tau["sidecar"] - ref).max() < 1e-10
    assert np.abs(tau["epr"] - tau["sidecar"]).max() < 1e-9
    for q in ([0.0, 0.0], [0.2, 0.5]):  # one pose per motion: the solver follows a motion's samples
        x, zero = np.array([q]), np.zeros((1, 2))
        rest = JointTrajectory(np.array([0.0]), x, zero, zero, kinematics.ACTUATED)
        hand = np.array(hand_statics(p, kinematics.motion(p, x, zero, zero), 0))
        assert np.abs(np.asarray(robots["sidecar"].torques(rest))[0] - hand).max() < 1e-10
