"""Parameter identification (the paper's Section 5.2) against the reference as the virtual robot.

A short optimised excitation (3 harmonics, 3 s) keeps the module fast; the robot is ``paper-identified``
(Table 2's values, with friction and slide damping, and the specification's platform mass)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

import deltarod
from deltarod.analysis import excitation as X
from deltarod.analysis import identification as I
from deltarod.core import params, trajectories
from deltarod.core.errors import DeltarodError
from deltarod.core.params import preset
from deltarod.models import paper_model
from deltarod.reporting import identification as identification_report
from deltarod.robots.delta_rod import kinematics

NOISE = 0.05  # N·m, std of the torque noise


@pytest.fixture(scope="module")
def robot() -> params.Params:
    return params.preset("paper-identified")


@pytest.fixture(scope="module")
def design(robot) -> X.Design:
    return X.design(robot, harmonics=3, period=3.0, seed=0, max_evaluations=250, restarts=1)


@pytest.fixture(scope="module")
def excite(design):
    return design.trajectory


@pytest.fixture(scope="module")
def clean(robot, excite):
    """Noise-free measurements (with the rod, without it)."""
    return I.measure(robot, excite), I.measure(robot, excite, rod=False)


@pytest.fixture(scope="module")
def truth(robot) -> dict:
    return I.parameter_values(robot)


def _rel(ident, truth):
    return {k: abs(ident.values[k] - truth[k]) / abs(truth[k]) for k in ident.names}


# ------------------------------------------------------------------------------------------- regressor
@pytest.mark.parametrize("fix", ["", "all", "platform-mass", "rod-inertia,rod-metric", "exact-bars"])
def test_regressor_is_the_model(robot, excite, truth, fix):
    Y = I.regressor(robot, excite, fix)
    tau = paper_model.torques(robot, excite, fix)
    assert np.abs(Y.predict(truth) - tau).max() <= 1e-12 * np.abs(tau).max()
    assert ("m_p" in Y.names) == ("platform-mass" in paper_model.parse_fix(fix))


def test_eq45_K_derived_and_printed(robot, excite):
    """K of eq. (45) written out equals the model's xi per unit parameter; the printed K differs exactly in
    K_22, K_31 and K_32; K_11 = 0 holds (the upper rod's Lagrangian does not depend on l)."""
    K = I.rod_regressor_xi(robot, excite)
    Ka = I.eq45_K(robot, excite)
    scale = np.abs(K).max()
    assert np.abs(Ka - K).max() <= 1e-12 * scale
    diff = np.abs(I.eq45_K(robot, excite, printed=True) - K).max(axis=0) / scale
    wrong = {(i + 1, j + 1) for i in range(3) for j in range(3) if diff[i, j] > 1e-6}
    assert wrong == {(2, 2), (3, 1), (3, 2)}
    for fix in ("", "all"):
        assert np.abs(I.rod_regressor_xi(robot, excite, fix)[:, 0, 0]).max() == 0.0
    # eq. (44) with the repaired eq. (34): xi = J_t2^T J_r^T tau_rod
    rs = paper_model.rod_state(robot, excite)
    assert np.abs(np.einsum("nij,nj->ni", I.xi_map(robot, excite), rs.tau) - rs.xi).max() <= 1e-12 * np.abs(rs.xi).max()


# ------------------------------------------------------------------------------------------- exact model
@pytest.mark.parametrize("how", ["two-step", "two-step-xi", "one-step"])
def test_exact_model_recovers_the_truth(robot, clean, truth, how):
    m, m0 = clean
    if how == "one-step":
        ident = I.identify(m, robot, "all")
    else:
        ident = I.identify(m, robot, "all", without_rod=m0, rod_space="xi" if how.endswith("xi") else "torque")
    assert set(ident.names) == set(I.PARAMETERS)
    assert all(s.fit.rank == len(s.names) for s in ident.steps)
    rel = _rel(ident, truth)
    assert max(rel.values()) < 1e-6, rel


def test_exact_model_without_rod_only(robot, clean, truth):
    ident = I.identify(clean[1], robot, "all", rod=False)
    assert ident.identified == I.DELTA
    assert max(_rel(ident, truth)[k] for k in I.DELTA) < 1e-6
    assert all(ident.values[k] == truth[k] for k in I.ROD)  # kept from the base set


def test_noise_within_three_sigma(robot, excite, truth):
    """With noise, over 5 seeds, the truth lies within 3 std of each estimate. The std are calibrated (mean
    z² near 1), so among 5 x 9 = 45 values, one beyond 3 std is allowed (chance about 11 %), none beyond 4."""
    z = []
    for seed in range(5):
        m = I.measure(robot, excite, noise=NOISE, seed=2 * seed)
        m0 = I.measure(robot, excite, rod=False, noise=NOISE, seed=2 * seed + 1)
        ident = I.identify(m, robot, "all", without_rod=m0)
        z += [(ident.values[k] - truth[k]) / ident.std[k] for k in ident.names]
    z = np.abs(np.array(z))
    assert np.sum(z > 3) <= 1 and z.max() < 4, np.round(z, 2)
    assert 0.4 < np.mean(z**2) < 1.8


def test_verification_on_gate(robot, clean):
    gate = trajectories.standard("gate")
    vm = I.measure(robot, gate)
    exact = I.verify(I.identify(clean[0], robot, "all", without_rod=clean[1]), vm)
    paper = I.verify(I.identify(clean[0], robot, "", without_rod=clean[1]), vm)
    assert exact.rms.max() < 1e-9 * exact.peak.max()
    assert paper.rms.min() > 1e-2  # the paper's model cannot predict gate exactly


# ------------------------------------------------------------------------------------------- paper model
def test_paper_model_is_biased(robot, excite, clean, truth, tmp_path):
    """The paper's model (no switches) on exact data: estimates off the truth by more than 3 std, noise-free
    and with low noise; the report gives the bias of every parameter."""
    for m, m0 in (clean, (I.measure(robot, excite, noise=0.01, seed=7), I.measure(robot, excite, rod=False, noise=0.01, seed=8))):
        ident = I.identify(m, robot, "", without_rod=m0)
        assert "m_p" not in ident.names
        rows = {r["name"]: r for r in I.estimate_table(ident, robot)}
        assert {"m_a", "m_b", "I_u"} <= {k for k, r in rows.items() if r["significant"]}
        assert abs(rows["m_b"]["bias_sigmas"]) > 3 and rows["m_b"]["bias"] > 0  # the bars take the platform's mass
    prm, error = identification_report.write_report(ident, tmp_path, truth=robot, truth_name="paper-identified")
    assert prm is None and "I_m" in error and "significantly negative" in error  # like Table 2, I_u < m_a a²/3 + m_b a²
    text = (tmp_path / "report.md").read_text()
    assert "| parameter | unit | estimate | std | truth | bias | bias / std | bias / truth |" in text
    data = json.loads((tmp_path / "identification.json").read_text())
    by_name = {r["name"]: r for r in data["estimates"]}
    assert set(ident.names) | {"I_m"} == set(by_name)
    for k in ident.names:
        assert f"| {k} |" in text
        assert math.isclose(by_name[k]["bias"], ident.values[k] - truth[k], rel_tol=1e-12)
    assert "Biased" in text and "m_b" in text.split("Biased")[1].split("\n")[0]


def test_base_parameters_when_rank_deficient(robot, excite, truth):
    """paper + platform-mass: point masses at the elbow and the platform cannot be told apart from the arm's and
    the bars' lumped masses: rank 5 of 6, and the base combination comes back exact on the model's own data."""
    fix = "platform-mass"
    jm = kinematics.trajectory_joints(robot, excite)
    tau = paper_model.torques(robot, excite, fix, rod=False)
    m = I.Measurement(excite.t, jm.theta, jm.dtheta, jm.ddtheta, tau, name="model")
    ident = I.identify(m, robot, fix, rod=False)
    fit = ident.steps[0].fit
    assert fit.rank == 5 and math.isinf(fit.cond_normalized)
    assert sum(not ok for ok in fit.identifiable) == 1  # one of m_a, m_b, m_p is set to its prior ...
    combos = [b for b in fit.base if b.coefficients]
    assert {b.name for b in combos} | set(combos[0].coefficients) == {"m_a", "m_b", "m_p"}  # ... the others absorb it
    for b in fit.base:
        want = truth[b.name] + sum(c * truth[k] for k, c in b.coefficients.items())
        assert abs(b.value - want) <= 1e-8 * abs(want)


# ------------------------------------------------------------------------------------------- excitation
def test_excitation_design(robot, design):
    tr = design.trajectory
    lim = design.limits
    assert design.optimized and design.cond < design.cond_initial
    feas = X.check(robot, tr, lim)
    assert feas.ok, feas.problems
    jm = kinematics.trajectory_joints(robot, tr)  # inverse kinematics succeeds everywhere
    assert np.abs(jm.dtheta).max() <= lim.max_speed and np.abs(jm.ddtheta).max() <= lim.max_acceleration
    assert X.leg_margins(robot, tr.p).min() >= lim.margin
    assert np.linalg.norm(tr.p, axis=1).max() <= robot.l1 + robot.l2 - lim.rod_margin
    # rest at both ends by construction, and the start pose
    p, v, a = design.series.evaluate(np.array([0.0, design.series.period]))
    assert np.abs(v).max() < 1e-12 and np.abs(a).max() < 1e-10
    assert np.allclose(p, X.DEFAULT_START, atol=1e-12)
    assert tr.t[1] - tr.t[0] == pytest.approx(1e-3) and tr.duration == pytest.approx(3.0)
    # the recorded condition numbers are those of the 1 kHz trajectories
    assert design.cond == pytest.approx(X.regressor_condition(robot, tr, "all"))
    assert design.cond_initial == pytest.approx(X.regressor_condition(robot, design.initial.trajectory(), "all"))
    assert X.check(robot, design.initial.trajectory(), lim).ok


def test_excitation_options_and_errors(robot):
    d = X.design(robot, 2, base_frequency=0.5, period=None, optimize=False, seed=3)
    assert d.series.period == 2.0 and not d.optimized and d.cond == d.cond_initial
    assert X.design(robot, 2, base_frequency=0.5, period=None, optimize=False, seed=3).series.A.tolist() == d.series.A.tolist()
    with pytest.raises(DeltarodError, match="harmonics"):
        X.design(robot, 1, 2.0)
    with pytest.raises(DeltarodError, match="disagree"):
        X.design(robot, 3, 2.0, base_frequency=1.0)
    with pytest.raises(DeltarodError, match="whole number of milliseconds"):
        X.design(robot, 3, 2.0005)
    with pytest.raises(DeltarodError, match="start pose"):
        X.design(robot, 3, 2.0, start=(0.0, 0.0, -1.2))
    with pytest.raises(DeltarodError, match="max_speed"):
        X.Limits(max_speed=0.0)


# ------------------------------------------------------------------------------------------- files
def test_parameter_file_reproduces_the_identified_torques(robot, excite, clean, tmp_path):
    ident = I.identify(clean[0], robot, "all", without_rod=clean[1])
    prm, error = identification_report.write_report(ident, tmp_path, truth=robot)
    assert error is None
    loaded = params.load(tmp_path / "identified.yaml")
    assert loaded == prm
    for traj in (excite, trajectories.standard("gate")):
        want = ident.predict(traj)
        assert np.abs(paper_model.torques(loaded, traj, "all") - want).max() <= 1e-9 * np.abs(want).max()
    assert (tmp_path / "report.md").exists() and (tmp_path / "identification.json").exists()
    # paper model: the file needs clamping (I_m < 0); with it, still a valid set
    paper = I.identify(clean[0], robot, "", without_rod=clean[1])
    with pytest.raises(DeltarodError, match="I_m"):
        paper.params()
    clamped, notes = paper.params(clamp=True)
    assert clamped.I_m == 0.0 and any("clamped" in n for n in notes)
    assert any("m_p is not in the paper model" in n for n in notes)


def test_measurement_csv_roundtrip_and_quantization(robot, excite, tmp_path):
    m = I.measure(robot, excite, noise=0.01, seed=1)
    path = tmp_path / "m.csv"
    I.write_measurement(path, m)
    back = I.read_measurement(path)
    for key in ("t", "theta", "dtheta", "ddtheta", "tau"):
        assert np.array_equal(getattr(back, key), getattr(m, key))
    assert path.read_text().splitlines()[0] == ",".join(I.MEASUREMENT_COLUMNS)
    counts = 2**16
    mq = I.measure(robot, excite, quantization=counts)
    q = 2 * math.pi / counts
    assert np.abs(mq.theta / q - np.round(mq.theta / q)).max() < 1e-6
    assert np.abs(mq.dtheta - m.dtheta).max() < 0.05
    ident = I.identify(mq, robot, "all", without_rod=I.measure(robot, excite, rod=False, quantization=counts))
    rel = _rel(ident, I.parameter_values(robot))
    assert 1e-6 < max(rel.values()) < 0.05  # close, not exact


def test_bad_inputs(robot, excite, tmp_path):
    m = I.measure(robot, excite)
    good = tmp_path / "good.csv"
    I.write_measurement(good, m)
    lines = good.read_text().splitlines()
    head = lines[0].split(",")
    # a missing column
    drop = head.index("ddtheta2")
    bad = tmp_path / "missing.csv"
    bad.write_text("\n".join(",".join(c for j, c in enumerate(ln.split(",")) if j != drop) for ln in lines) + "\n")
    with pytest.raises(DeltarodError, match=r"missing column\(s\) ddtheta2"):
        I.read_measurement(bad)
    # NaN
    rows = [ln.split(",") for ln in lines]
    rows[5][head.index("tau3")] = "nan"
    nan = tmp_path / "nan.csv"
    nan.write_text("\n".join(",".join(r) for r in rows) + "\n")
    with pytest.raises(DeltarodError, match=r"line 6, column tau3: 'nan' is not a finite number"):
        I.read_measurement(nan)
    with pytest.raises(DeltarodError, match="tau2 is not finite at sample 3"):
        tau = m.tau.copy()
        tau[3, 1] = np.nan
        I.Measurement(m.t, m.theta, m.dtheta, m.ddtheta, tau)
    # angles no Delta of this geometry reaches, and too few samples
    far = I.Measurement(m.t[:4], m.theta[:4] + 1.5, m.dtheta[:4], m.ddtheta[:4], m.tau[:4])
    with pytest.raises(DeltarodError):
        I.identify(far, robot, "all")
    with pytest.raises(DeltarodError, match="at least 2 samples"):
        I.Measurement(m.t[:1], m.theta[:1], m.dtheta[:1], m.ddtheta[:1], m.tau[:1])
    with pytest.raises(DeltarodError, match="3 torque samples cannot identify 3 parameters"):
        I.least_squares(np.eye(3), np.ones(3), ("a", "b", "c"))
    with pytest.raises(DeltarodError, match="excites none"):
        I.least_squares(np.zeros((5, 2)), np.ones(5), ("a", "b"))
    static = I.measure(robot, trajectories.static((0.05, 0.0, -0.8), duration=0.05))
    fit = I.identify(static, robot, "all").steps[0].fit  # at rest only gravity acts: rank deficient, not an error
    assert fit.rank < len(fit.names)
    with pytest.raises(DeltarodError, match="unknown model"):
        I.model_fix("simple")
    with pytest.raises(DeltarodError, match="switches apply to the paper model only"):
        I.model_fix("reference", "rod-inertia")
    with pytest.raises(DeltarodError, match="now called 'reference'"):  # the former name: refused, not reinterpreted
        I.model_fix("exact")
    with pytest.raises(DeltarodError, match="noise"):
        I.measure(robot, excite, noise=-1.0)
    with pytest.raises(DeltarodError, match="quantization"):
        I.measure(robot, excite, quantization=0)


# ------------------------------------------------------------------------------------------- CLI
def test_cli_commands(robot, tmp_path):
    import click

    from deltarod.cli.identify import excite, identify, measure

    assert all(isinstance(c, click.Command) for c in (excite, measure, identify))
    cli = click.Group("deltarod", commands={c.name: c for c in (excite, measure, identify)})
    run = CliRunner()
    ex, m, m0 = (str(tmp_path / n) for n in ("ex.csv", "m.csv", "m0.csv"))
    r = run.invoke(
        cli,
        [
            "excite",
            "--harmonics",
            "2",
            "--period",
            "2",
            "--evaluations",
            "60",
            "--restarts",
            "1",
            "--seed",
            "1",
            "--params",
            "paper-identified",
            "--out",
            ex,
        ],
    )
    assert r.exit_code == 0, r.output
    assert "optimised" in r.output and len(trajectories_from(ex)) == 2001
    for out, extra in ((m, []), (m0, ["--no-rod"])):
        r = run.invoke(
            cli,
            ["measure", "--trajectory", ex, "--params", "paper-identified", "--torque-noise", "0.01", "--seed", "3", "--out", out]
            + extra,
        )
        assert r.exit_code == 0, r.output
    out = tmp_path / "id"
    r = run.invoke(
        cli,
        [
            "identify",
            "--measured",
            m,
            "--measured-without-rod",
            m0,
            "--model",
            "reference",
            "--params",
            "paper-identified",
            "--truth",
            "paper-identified",
            "--verify",
            "gate",
            "--out",
            str(out),
        ],
    )
    assert r.exit_code == 0, r.output
    assert "verification on gate" in r.output
    for name in (
        "report.md",
        "identified.yaml",
        "identification.json",
        "verification.csv",
        "figures/verification.png",
        "figures/estimates.png",
        "figures/conditioning.png",
    ):
        assert (out / name).exists(), name
    params.load(out / "identified.yaml")
    # bad input: a DeltarodError, for the main CLI to print as one line
    r = run.invoke(cli, ["identify", "--measured", m, "--verify", "gate", "--out", str(tmp_path / "x")])
    assert isinstance(r.exception, DeltarodError) and "--truth" in str(r.exception)
    r = run.invoke(cli, ["identify", "--measured", str(tmp_path / "nope.csv"), "--out", str(tmp_path / "y")])
    assert isinstance(r.exception, DeltarodError) and "nope.csv" in str(r.exception)
    r = run.invoke(cli, ["excite", "--harmonics", "1", "--out", ex])
    assert isinstance(r.exception, DeltarodError)


def trajectories_from(path):
    from deltarod.core import files

    return files.read_trajectory(path)


def test_identify_from_joint_logs(tmp_path):
    """`deltarod identify` on robot joint logs (t, theta, tau: no rates): filtered as docs/measured.md says,
    the exact model recovers a noise-free virtual robot closely (the filter's accuracy, not round-off)."""
    from click.testing import CliRunner

    from deltarod.analysis import logs
    from deltarod.cli import main

    robot = preset("paper-identified")
    ex = tmp_path / "ex.csv"
    res = CliRunner().invoke(
        main, ["trajectory", "fourier", "--harmonics", "4", "--period", "3", "--seed", "0", "--out", str(ex)]
    )
    assert res.exit_code == 0, res.output
    from deltarod.core import files

    traj = files.read_trajectory(ex)
    logs.write_log(tmp_path / "l1.csv", logs.synthetic(robot, traj))
    logs.write_log(tmp_path / "l0.csv", logs.synthetic(I.virtual_robot(robot, rod=False), traj))
    out = tmp_path / "id"
    res = CliRunner().invoke(
        main,
        [
            "identify",
            "--measured",
            str(tmp_path / "l1.csv"),
            "--measured-without-rod",
            str(tmp_path / "l0.csv"),
            "--model",
            "reference",
            "--params",
            "paper-identified",
            "--out",
            str(out),
        ],
    )
    assert res.exit_code == 0, res.output
    got = deltarod.load_params(out / "identified.yaml")
    for key in ("m_a", "m_b", "m_l1", "m_l2", "f_v"):
        assert abs(getattr(got, key) / getattr(robot, key) - 1) < 1e-3, key
