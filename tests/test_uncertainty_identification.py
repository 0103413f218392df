"""The uncertainty study drawn from the covariance `identify` reports: identification.json's covariance block (the
estimates' covariance over the robot's keys, across the two steps), the draws' statistics, the zero covariance's
single case, correlation against the diagonal alone, bad files refused in one line, a killed run resumed, and the
commands end to end."""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import json
import os
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given
from hypothesis import strategies as st

import safety
from deltarod.analysis import excitation as X
from deltarod.analysis import identification as I
from deltarod.analysis.identification import covariance as C
from deltarod.analysis.studies import uncertainty as U
from deltarod.cli import main
from deltarod.core import params as P
from deltarod.core.errors import DeltarodError
from deltarod.models import paper_model, reference
from deltarod.reporting import identification as identification_report
from deltarod.reporting import uncertainty_report as R

ROOT = Path(__file__).resolve().parents[1]
NOISE = 0.05  # N·m


@pytest.fixture(scope="module")
def robot() -> P.Params:
    """Table 2's robot (friction, slide damping) with a rotor inertia well above 0: draws of I_m stay valid."""
    return P.preset("paper-identified").replace(I_m=0.005)


@pytest.fixture(scope="module")
def measured(robot):
    """Noisy measurements with and without the rod along a short excitation (2 harmonics, 2 s)."""
    d = X.design(robot, harmonics=3, period=2.0, seed=0, max_evaluations=40, restarts=1)
    return (
        I.measure(robot, d.trajectory, noise=NOISE, seed=1),
        I.measure(robot, d.trajectory, rod=False, noise=NOISE, seed=2),
    )


@pytest.fixture(scope="module")
def ident_file(robot, measured, tmp_path_factory) -> Path:
    ident = I.identify(measured[0], robot, "all", without_rod=measured[1])
    out = tmp_path_factory.mktemp("ident")
    prm, error = identification_report.write_report(ident, out)
    assert error is None
    return out / "identification.json"


def _write(path: Path, keys, estimate, matrix, prm: P.Params | None, schema: str = C.SCHEMA) -> Path:
    block = {"keys": list(keys), "estimate": list(estimate), "matrix": np.asarray(matrix).tolist()}
    block["params"] = None if prm is None else prm.to_dict()
    path.write_text(json.dumps({"schema": schema, "covariance": block}))
    return path


def _run(study: U.Uncertainty, out: Path) -> U.Summary:
    with cf.ThreadPoolExecutor(2) as ex:
        U.compute(study, out, ex, progress=False)
    return U.summarize(study, out)


# ------------------------------------------------------------------------------------------- identify's covariance
def test_identification_json_has_the_covariance_over_the_keys(robot, measured, ident_file):
    """The block's keys are the robot's (I_m for I_u), its diagonal the report's standard deviations (I_m's from the
    estimate table's own combination), its estimates the identified set's values, and its matrix is J C J^T of the
    identification's basis covariance stored beside it."""
    d = json.loads(ident_file.read_text())
    assert d["schema"] == "deltarod-identification/2"
    c = d["covariance"]
    assert c["keys"] == list(C.KEYS) and c["held"] == [] and c["model"] == "reference"
    std = {r["name"]: r["std"] for r in d["estimates"]}
    M = np.array(c["matrix"])
    assert np.allclose(np.sqrt(np.diag(M)), [std[k] for k in c["keys"]], rtol=1e-9, atol=0)
    prm = P.from_mapping(c["params"])
    assert [getattr(prm, k) for k in c["keys"]] == c["estimate"]
    b = c["basis"]
    assert b["names"] == list(I.parameter_names("all"))
    J = np.eye(len(b["names"]))
    J[0, 1], J[0, 2] = -(robot.a**2) / 3, -(robot.a**2)  # I_m = I_u - m_a a²/3 - m_b a² (the uniform arm)
    assert np.allclose(J @ np.array(b["matrix"]) @ J.T, M, rtol=1e-12, atol=1e-15 * np.abs(M).max())


def test_the_cross_step_block_is_step_2s_dependence_on_step_1(robot, measured):
    """The estimates are linear in the measured torques: a change of step 1's measurement alone moves step 2's
    estimates by exactly the regression of step 2 on step 1 that the joint covariance holds
    (cov[rod, delta] cov[delta, delta]^-1), which a block-diagonal covariance would put at zero."""
    a = I.identify(measured[0], robot, "all", without_rod=measured[1])
    rng = np.random.default_rng(3)
    bumped = dataclasses.replace(measured[1], tau=measured[1].tau + 0.2 * rng.standard_normal(measured[1].tau.shape))
    b = I.identify(measured[0], robot, "all", without_rod=bumped)
    names = a.names
    d = [names.index(k) for k in I.parameter_names("all", rod=False)]
    r = [names.index(k) for k in I.ROD]
    delta = lambda ix: np.array([b.values[names[i]] - a.values[names[i]] for i in ix])  # noqa: E731
    predicted = a.cov[np.ix_(r, d)] @ np.linalg.solve(a.cov[np.ix_(d, d)], delta(d))
    assert np.abs(delta(r)).max() > 1e-4  # step 2 moved
    assert np.allclose(delta(r), predicted, rtol=1e-6, atol=1e-9 * np.abs(delta(r)).max())


def test_the_paper_models_covariance_holds_what_it_does_not_identify(robot, measured, tmp_path):
    """The paper's model has no platform mass: m_p is held (at the parameter set's value), not in the matrix."""
    ident = I.identify(measured[0], robot, "", without_rod=measured[1])
    kc = C.key_covariance(ident)
    assert "m_p" not in kc.keys and kc.held == ("m_p",)
    assert np.all(np.linalg.eigvalsh(kc.matrix) > -1e-12 * np.abs(kc.matrix).max())


# ------------------------------------------------------------------------------------------- the draws
def test_the_draws_have_the_files_covariance(ident_file):
    """20 000 draws: their sample mean and covariance are the file's, each entry within 5 standard errors (the
    sample covariance's: sqrt((C_ii C_jj + C_ij²) / n); the mean's: sqrt(C_ii / n)); and the correlated part is
    seen (the largest |correlation| of the file, above 0.9, is the draws' to 0.01)."""
    stdy = U.uncertainty(identification=ident_file, cases=20000)
    c = stdy.correlated
    assert c is not None and stdy.spreads == () and stdy.keys == C.KEYS
    x = np.array([[v[k] for k in c.keys] for v in (stdy.values(i) for i in range(stdy.cases))])
    n = len(x)
    Cf, mean = np.array(c.matrix), np.array(c.estimate)
    S = np.cov(x.T)
    se = np.sqrt((np.outer(np.diag(Cf), np.diag(Cf)) + Cf**2) / n)
    assert np.all(np.abs(S - Cf) <= 5 * se)
    assert np.all(np.abs(x.mean(axis=0) - mean) <= 5 * np.sqrt(np.diag(Cf) / n))
    s, sf = np.sqrt(np.diag(S)), np.sqrt(np.diag(Cf))
    R, Rf = S / np.outer(s, s), Cf / np.outer(sf, sf)
    i, j = np.unravel_index(np.argmax(np.abs(Rf - np.eye(len(Rf)))), Rf.shape)
    assert abs(Rf[i, j]) > 0.9 and abs(R[i, j] - Rf[i, j]) < 0.01


def test_a_zero_covariance_gives_the_single_case(robot, tmp_path):
    """Every draw of a zero covariance is the identified set: each row is the single case's numbers, the band has
    no width, and the independent spread of another key (zero too) leaves it so."""
    keys = ("m_p", "m_l2", "c_d")
    f = _write(tmp_path / "id.json", keys, [getattr(robot, k) for k in keys], np.zeros((3, 3)), robot)
    stdy = U.uncertainty(identification=f, spreads=["m_b=normal:0"], cases=6, batch=4, trajectory="line")
    s = _run(stdy, tmp_path / "out")
    traj = stdy.make_trajectory()
    tau = reference.build(robot).torques(traj)
    err = paper_model.torques(robot, traj) - tau
    t = U.table(stdy, tmp_path / "out")
    assert list(t["status"]) == ["ok"] * 6 and all(np.all(t[f"p_{k}"] == getattr(robot, k)) for k in keys)
    rms = np.sqrt(np.mean(err * err, axis=0))  # as a single case computes it
    for leg in U.LEGS:
        assert np.all(t[f"reference_peak_{leg}"] == np.abs(tau[:, leg - 1]).max())
        assert np.all(t[f"error_rms_{leg}"] == rms[leg - 1])
    assert np.array_equal(s.reference.min, tau) and np.array_equal(s.reference.max, tau)
    assert s.reference.std.max() < 1e-12 and np.array_equal(s.nominal_torque, tau)


def test_correlation_narrows_the_band_as_the_linear_model_says(robot, tmp_path):
    """m_p and m_l2 (both carried with the platform) anticorrelated (rho = -0.95) against the same variances
    uncorrelated: the reference's torque is linear in the masses, tau = tau_0 + G(t) dm, so its band's variance is
    G C G^T; 300 draws each: the band's largest standard deviation is that prediction within 20 % (the sample
    std's relative error is about 1/sqrt(2 n) = 4 %), and the correlated band is under half the uncorrelated."""
    keys, sd, rho = ("m_p", "m_l2"), np.array([0.03, 0.03]), -0.95
    corr = np.outer(sd, sd) * np.array([[1, rho], [rho, 1]])
    est = [getattr(robot, k) for k in keys]
    traj = U.uncertainty(identification=_write(tmp_path / "c.json", keys, est, corr, robot), cases=1, trajectory="line")
    tau0 = reference.build(robot).torques(traj.make_trajectory())
    G = np.stack(
        [reference.build(robot.replace(**{k: getattr(robot, k) + 1.0})).torques(traj.make_trajectory()) - tau0 for k in keys], -1
    )
    width = {}
    for name, cov in (("correlated", corr), ("diagonal", np.diag(np.diag(corr)))):
        f = _write(tmp_path / f"{name}.json", keys, est, cov, robot)
        s = _run(U.uncertainty(identification=f, cases=300, batch=100, trajectory="line"), tmp_path / name)
        assert s.counts["ok"] == 300
        predicted = np.sqrt(np.einsum("nlk,kj,nlj->nl", G, cov, G))
        width[name] = s.reference.std.max()
        assert abs(width[name] / predicted.max() - 1) < 0.2, (name, width[name], predicted.max())
    assert width["correlated"] < 0.5 * width["diagonal"]


@given(
    n=st.integers(1, 6),
    seed=st.integers(0, 2**32 - 1),
    rank=st.integers(0, 6),
    log_scale=st.floats(-8, 2),
)
def test_any_covariance_is_factored_and_a_non_psd_one_refused(n, seed, rank, log_scale):
    """Property: A A^T (any size, rank, scale across keys) passes the check and its factor gives it back; pushing its
    smallest eigenvalue (of the correlation matrix) to -1e-6 is refused, naming the keys."""
    rng = np.random.default_rng(seed)
    keys = C.KEYS[:n]
    units = 10.0 ** rng.uniform(log_scale - 3, log_scale, n)  # keys in different units
    A = rng.standard_normal((n, min(rank, n))) * units[:, None]
    M = A @ A.T
    L = C.check(keys, M, "f.json")
    assert np.allclose(L @ L.T, M, rtol=0, atol=1e-10 * max(np.abs(M).max(), 1e-300))
    d = np.sqrt(np.diag(M))
    if n >= 2 and np.all(d > 0):
        R = M / np.outer(d, d)
        lam, V = np.linalg.eigh(0.5 * (R + R.T))
        bad = np.outer(d, d) * (R + (-1e-6 - lam[0]) * np.outer(V[:, 0], V[:, 0]))
        with pytest.raises(DeltarodError, match=r"^f\.json: the covariance is not positive semi-definite.*mostly along"):
            C.check(keys, 0.5 * (bad + bad.T), "f.json")


# ------------------------------------------------------------------------------------------- bad files
def _edit(src: Path, dst: Path, change) -> Path:
    d = json.loads(src.read_text())
    change(d)
    dst.write_text(json.dumps(d))
    return dst


def _set(path, value):
    def change(d):
        node = d
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value

    return change


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: d.pop("covariance"), r"no covariance of the estimates \(schema deltarod-identification/2"),
        (_set(["covariance", "keys", 2], "m_bar"), "covariance key 'm_bar' is not a parameter that can vary"),
        (_set(["covariance", "keys", 2], "alpha_deg"), "covariance key 'alpha_deg' is not a parameter"),
        (_set(["covariance", "matrix", 1, 2], float("nan")), r"covariance entry \[m_a, m_b\] is nan: expected a finite"),
        (_set(["covariance", "matrix", 1, 2], 1e-3), r"covariance entry \[m_a, m_b\] = 0.001 but \[m_b, m_a\]"),
        (_set(["covariance", "matrix", 4, 4], -1e-6), "the variance of f_v is -1e-06: negative"),
        (_set(["covariance", "estimate", 3], float("inf")), "the estimate of m_p is inf"),
        (_set(["covariance", "matrix", 0], [0.0]), "the covariance's row I_m must be a list of 9 numbers"),
        (_set(["covariance", "params"], None), "the identification gave no valid parameter set"),
        (lambda d: d.update(schema="other/1"), "not an identification file of deltarod"),
    ],
)
def test_bad_identification_files_are_refused_in_one_line(ident_file, tmp_path, change, message):
    f = _edit(ident_file, tmp_path / "bad.json", change)
    if "schema" in message:  # the schema-/1 file of an older deltarod: written like that before the covariance
        f = _edit(f, f, _set(["schema"], "deltarod-identification/1"))
        message = message.replace("/2", "/1")
    with pytest.raises(DeltarodError) as exc:
        U.uncertainty(identification=f, cases=3)
    text = str(exc.value)
    assert "\n" not in text and text.startswith(f"{f}: ")
    assert re.search(message, text), text


def test_a_non_psd_covariance_and_a_key_given_twice_are_refused(ident_file, tmp_path, robot):
    rho = np.array([[1.0, 1.2], [1.2, 1.0]]) * 0.01**2  # correlation 1.2: not a covariance
    f = _write(tmp_path / "x.json", ("m_p", "m_l2"), [robot.m_p, robot.m_l2], rho, robot)
    with pytest.raises(DeltarodError, match=r"x\.json: the covariance is not positive semi-definite: .* -0\.2 .*m_p, m_l2"):
        U.uncertainty(identification=f, cases=3)
    with pytest.raises(DeltarodError, match="parameter spread m_p: m_p is drawn from the covariance of .* already"):
        U.uncertainty(identification=ident_file, spreads=["m_p=normal:1%"], cases=3)
    with pytest.raises(DeltarodError, match="give no other parameter set"):
        U.uncertainty("paper", identification=ident_file, cases=3)
    r = CliRunner().invoke(main, ["study", "uncertainty", "--from-identification", str(f), "--out", str(tmp_path / "o")])
    assert r.exit_code != 0 and r.stdout == ""
    assert r.stderr.startswith(f"deltarod: error: {f}: the covariance is not positive") and r.stderr.count("\n") == 1
    r = CliRunner().invoke(
        main, ["study", "uncertainty", "--from-identification", str(f), "--params", "paper", "--out", str(tmp_path / "o")]
    )
    assert r.exit_code != 0 and "--params and --from-identification" in r.stderr
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------------------------------- resume, end to end
def test_a_killed_run_from_an_identification_resumes_to_the_same_table(ident_file, tmp_path):
    """As tests/test_uncertainty.py's: killed after a few batches are stored, run again; the table is the one batch
    computed at once (the draws do not depend on the batching), with an independent spread added."""
    out = tmp_path / "study"
    args = ["study", "uncertainty", "--from-identification", str(ident_file), "--spread", "g=normal:0.01"]
    args += ["--cases", "120", "--batch", "3", "--trajectory", "line", "--out", str(out), "--workers", "1", "--quiet"]
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), OMP_NUM_THREADS="1")
    safety.kill_when(args, lambda: len(list((out / "parts").glob("*.npz"))) >= 3, env)
    stdy = U.uncertainty(identification=ident_file, spreads=["g=normal:0.01"], cases=120, batch=3, trajectory="line")
    left = U.pending(stdy, out)
    assert 0 < len(left) < stdy.batches
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    assert f"({len(left)} computed, {stdy.batches - len(left)} already stored)" in r.output
    whole = U.run_batch(dataclasses.replace(stdy, batch=120).to_dict(), 0)
    t = U.table(stdy, out)
    assert t.equals(U._table(stdy, whole["rows"])) and list(t.columns)[3:5] == ["p_g", "p_I_m"]


def test_identify_then_the_study_from_its_file(robot, measured, tmp_path):
    """`deltarod identify` on measurement files, then `deltarod study uncertainty --from-identification` of its
    identification.json (16 draws): the nominal is the identified set, the summary names the file and the keys."""
    for name, m in (("with.csv", measured[0]), ("without.csv", measured[1])):
        I.write_measurement(tmp_path / name, m)
    P.save(robot, tmp_path / "robot.yaml")
    r = CliRunner().invoke(
        main,
        ["identify", "--measured", str(tmp_path / "with.csv"), "--measured-without-rod", str(tmp_path / "without.csv")]
        + ["--model", "reference", "--params", str(tmp_path / "robot.yaml"), "--out", str(tmp_path / "id")],
    )
    assert r.exit_code == 0, r.output
    f = tmp_path / "id" / "identification.json"
    r = CliRunner().invoke(
        main,
        ["study", "uncertainty", "--from-identification", str(f), "--cases", "16", "--batch", "8", "--workers", "1"]
        + ["--trajectory", "line", "--quiet", "--out", str(tmp_path / "unc")],
    )
    assert r.exit_code == 0, r.output
    assert "uncertainty study: 16 draws in 2 batches (2 computed, 0 already stored); 16 ok" in r.output
    text = (tmp_path / "unc" / "summary.md").read_text()
    assert f"the multivariate normal of `{f}`" in text and "over I_m, m_a, m_b, m_p, f_v, f_c, m_l1, m_l2, c_d" in text
    identified = P.load(tmp_path / "id" / "identified.yaml")
    study = json.loads((tmp_path / "unc" / "study.json").read_text())
    assert P.from_mapping(study["nominal"]) == identified and study["covariance"]["source"] == str(f)
    assert np.all(np.abs(np.array(study["covariance"]["estimate"]) - [getattr(identified, k) for k in C.KEYS]) == 0)


@pytest.mark.parametrize("sigma, share", [(0.002, 0.0), (0.02, 0.5)])
def test_refused_draws_are_named_and_a_large_share_is_warned_of(robot, tmp_path, sigma, share):
    """An estimate of c_d at 0 (a bound) with a spread: about half the draws are refused. The summary names the
    parameter that refused them with its count, and more than REFUSED_SHARE refused is a warning (in the summary and
    raised); a negative estimate far below 0 refuses every draw, and the headline says why."""
    keys = ("m_p", "c_d")
    est = [robot.m_p, 0.0 if share else 0.05]
    f = _write(tmp_path / "id.json", keys, est, np.diag([1e-8, sigma**2]), robot)
    st = U.uncertainty(identification=f, cases=40, batch=20, trajectory="line")
    s = _run(st, tmp_path / "out")
    refused = s.counts["error"]
    assert s.refused == ({"c_d must not be negative": refused} if refused else {})
    text = R.summary_text(s, R.headline(s))
    if share:
        assert 10 < refused < 30  # 40 draws, about half below 0: 10..30 holds but for a 1e-3 chance
        assert f"c_d must not be negative: {refused} draws" in text and "**Warning:**" in text
        with pytest.warns(UserWarning, match=rf"{refused} of the 40 draws \(\d+ %\) were refused"):
            R.run(st, tmp_path / "out", figures=False, progress=False)
    else:
        assert refused == 0 and "**Warning:**" not in text and R.caveat(s) is None
    f2 = _write(tmp_path / "id2.json", keys, [robot.m_p, -0.059], np.diag([1e-8, 0.02**2]), robot)
    s2 = _run(U.uncertainty(identification=f2, cases=10, batch=10, trajectory="line"), tmp_path / "out2")
    assert s2.counts["error"] == 10  # each draw >= 0 with probability 0.16 % (2.95 sigma); seeded, so fixed
    assert R.headline(s2) == "no draw could be computed (c_d must not be negative: 10 draws)"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "All-NaN slice encountered" leaking out
        R.summary_text(s2, R.headline(s2))
        header, data = R.band_table(s2)
    band = data[:, [i for i, h in enumerate(header) if h.startswith(("reference_", "error_"))]]
    assert np.isnan(band).all()  # not a mean of 0 and a min of inf over no draw
