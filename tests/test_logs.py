"""Measured joint logs: the reader and its errors, the recovery of the platform motion (the filter's documented
accuracy, with and without noise, resampling, time offsets), and the validation report against a log."""

from __future__ import annotations

import json
import math
import re
import sys

import click
import numpy as np
import pytest
from click.testing import CliRunner

import browser
from deltarod.analysis import filters, logs, measured
from deltarod.analysis.robot_validation import TIE
from deltarod.cli.measured import parse_kt, synthetic_log, validate_measured
from deltarod.core import figures, files, params, trajectories
from deltarod.core.errors import DeltarodError
from deltarod.core.terms import TERM_NAMES, read_terms
from deltarod.core.trajectories import at_times
from deltarod.models import reference
from deltarod.reporting import measured_report
from deltarod.robots.delta_rod import kinematics

CLI = click.Group(commands={"validate-measured": validate_measured, "synthetic-log": synthetic_log})
PRESETS = ("paper", "paper-identified")
HALF = 0.0125  # half the default window, s
NOISE = dict(torque_noise=0.02, angle_noise=1e-5, counts_per_rev=2**20)
SEEDS = range(6)
#: A Unix-epoch time stamp, s: a double resolves it to U = 2^-22 s = 2.4e-7 s (np.spacing), 2.4e-4 of a 1 kHz step.
EPOCH = 1.7e9

# The documented bounds (logs.py's docstring, docs/measured.md; measured values in the comments).
NOISE_FREE = {  # fraction of the peak, "far" = farther than half a window from a joint of two segments
    "v_far": 1e-6,
    "v_all": 1e-3,  # 6.3e-8, 5.4e-4 (gate)
    "a_far": 1e-4,
    "a_all": 0.1,  # 3.2e-5, 8.9e-2 (gate)
    "tau_far": 1e-4,
    "tau_all": 0.1,  # 2.4e-5, 5.9e-2 (gate)
    "a_line": 1e-5,  # 5.8e-6 everywhere on line, which has no joint inside
}
NOISY_ACC_GAIN = 1.5  # RMS error of the joint accelerations <= 1.5 G2 sigma (1.29 gate, 1.06 line measured)
NOISY_A_REL = {"gate": 0.03, "line": 0.07}  # platform acceleration RMS error / peak (0.018, 0.052)
NOISY_TAU_RMS = {"paper": 0.12, "paper-identified": 0.17}  # N·m per leg against the truth (0.083, 0.122)


@pytest.fixture(scope="module")
def refs():
    return {name: reference.build(params.preset(name)) for name in PRESETS}


def _joints(tr: trajectories.Trajectory) -> np.ndarray:
    return np.array([s.t0 for s in tr.segments] + [tr.segments[-1].t0 + tr.segments[-1].duration])


def _far(t: np.ndarray, tr: trajectories.Trajectory, offset: float = 0.0) -> np.ndarray:
    return np.min(np.abs((t - offset)[:, None] - _joints(tr)[None, :]), axis=1) > HALF + 1e-9


def _same_sign(prm, rec, truth_joints) -> np.ndarray:
    """Samples where Coulomb friction has the same sign in the recovered and the true motion (all, without it)."""
    if prm.f_c == 0:
        return np.ones(len(rec.traj), bool)
    return np.all(np.sign(rec.dtheta) == np.sign(truth_joints.dtheta), axis=1)


def _rel(err: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Norm of a (N, 3) error per sample over the peak norm of the true quantity."""
    return np.linalg.norm(err, axis=1) / np.linalg.norm(scale, axis=1).max()


# ------------------------------------------------------------------------------------------ accuracy
@pytest.mark.parametrize("pname", PRESETS)
@pytest.mark.parametrize("tname", ["gate", "line"])
def test_noise_free_log_recovers_the_motion_and_torques(pname, tname, refs):
    prm, tr = params.preset(pname), trajectories.standard(tname)
    log = logs.synthetic(prm, tr)
    rec = logs.recover(prm, log)
    assert not rec.resampled and len(rec.traj) == len(tr)
    truth = at_times(tr, rec.traj.t)
    jm = kinematics.trajectory_joints(prm, truth)
    far = _far(rec.traj.t, tr)
    assert np.abs(rec.traj.p - truth.p).max() < 1e-9
    ev, ea = _rel(rec.traj.v - truth.v, truth.v), _rel(rec.traj.a - truth.a, truth.a)
    assert ev[far].max() < NOISE_FREE["v_far"] and ev.max() < NOISE_FREE["v_all"]
    assert ea[far].max() < NOISE_FREE["a_far"] and ea.max() < NOISE_FREE["a_all"]
    if tname == "line":
        assert ea.max() < NOISE_FREE["a_line"]
    ok = _same_sign(prm, rec, jm)
    et = np.abs(refs[pname].torques(rec.traj) - log.tau) / np.abs(log.tau).max(axis=0)
    assert et[ok & far].max() < NOISE_FREE["tau_far"]
    assert et[ok].max() < NOISE_FREE["tau_all"]
    flip = np.sign(rec.dtheta) != np.sign(jm.dtheta)  # Coulomb friction's sign differs only where a joint is at rest
    assert not flip.any() or np.abs(jm.dtheta[flip]).max() < 1e-3 * np.abs(jm.dtheta).max()


@pytest.mark.parametrize("pname", PRESETS)
@pytest.mark.parametrize("tname", ["gate", "line"])
def test_noisy_quantised_log_stays_within_the_documented_bounds(pname, tname, refs):
    prm, tr = params.preset(pname), trajectories.standard(tname)
    clean = logs.synthetic(prm, tr)
    q = 2 * np.pi / NOISE["counts_per_rev"]
    sigma = np.hypot(NOISE["angle_noise"], q / np.sqrt(12))
    g2 = filters.noise_gains(1e-3)[2]
    assert g2 == pytest.approx(30543.66, rel=1e-6)
    for seed in SEEDS:
        log = logs.synthetic(prm, tr, **NOISE, seed=seed)
        rec = logs.recover(prm, log)
        s = slice(12, len(rec.traj) - 12)  # the report leaves out the filter's one-sided ends
        truth = at_times(tr, rec.traj.t)
        jm = kinematics.trajectory_joints(prm, truth)
        acc_rms = np.sqrt(np.mean((rec.ddtheta - jm.ddtheta)[s] ** 2))
        assert acc_rms < NOISY_ACC_GAIN * g2 * sigma, (seed, acc_rms)
        ea = _rel(rec.traj.a - truth.a, truth.a)[s]
        assert np.sqrt(np.mean(ea**2)) < NOISY_A_REL[tname], seed
        ok = _same_sign(prm, rec, jm)[s]
        tau = refs[pname].torques(rec.traj)[s]
        rms_true = np.sqrt(np.mean((tau - clean.tau[s])[ok] ** 2, axis=0))
        rms_meas = np.sqrt(np.mean((tau - log.tau[s])[ok] ** 2, axis=0))
        assert rms_true.max() < NOISY_TAU_RMS[pname], (seed, rms_true)
        assert rms_meas.max() < np.hypot(NOISY_TAU_RMS[pname], NOISE["torque_noise"]), (seed, rms_meas)
        # the report's estimate of the angle noise, from the filter's residual
        m = measured.prepare(prm, log)
        assert np.allclose(m.filter["angle_noise_estimate_rad"], sigma, rtol=0.15)


def _jittered(prm, tr, ref, seed=1, jitter=0.3):
    rng = np.random.default_rng(seed)
    t = tr.t + rng.uniform(-jitter, jitter, len(tr)) * 1e-3
    t[0], t[-1] = tr.t[0], tr.t[-1]
    s = at_times(tr, t)
    return logs.JointLog(t, kinematics.trajectory_joints(prm, s).theta, None, ref.torques(s), "jittered")


def test_non_uniform_sampling_is_resampled_and_reported(tmp_path, refs):
    prm, tr = params.preset("paper"), trajectories.standard("gate")
    path = tmp_path / "jitter.csv"
    logs.write_log(path, _jittered(prm, tr, refs["paper"]))
    log = logs.read_log(path)
    assert not log.uniform
    rec = logs.recover(prm, log)
    assert rec.resampled
    assert np.ptp(np.diff(rec.traj.t)) < 1e-12
    truth = at_times(tr, rec.traj.t)
    far = _far(rec.traj.t, tr)
    assert np.abs(rec.traj.p - truth.p).max() < 1e-8  # cubic-spline interpolation of the angles
    assert _rel(rec.traj.a - truth.a, truth.a)[far].max() < NOISE_FREE["a_far"]
    tt = refs["paper"].torques(truth)
    scale = np.abs(tt).max(axis=0)
    assert (np.abs(refs["paper"].torques(rec.traj) - tt) / scale)[far].max() < NOISE_FREE["tau_far"]
    assert (np.abs(rec.tau - tt) / scale)[far].max() < 1e-6  # the measured torques, interpolated
    m = measured.prepare(prm, log)
    assert m.sampling["resampled"] and not m.sampling["uniform"]
    text = measured_report.sampling_text({"sampling": m.sampling})
    assert "NON-UNIFORM" in text and "resampled" in text
    # stamped from 1.7e9 s, the jitter (up to 0.3 ms) is far beyond the stamps' resolution (2.4e-7 s): non-uniform still
    late = logs.JointLog(log.t + EPOCH, log.theta, None, log.tau, "jittered, epoch")
    assert not late.uniform and not measured.prepare(prm, late).sampling["uniform"]


def test_a_time_offset_changes_nothing(refs):
    prm, tr = params.preset("paper-identified"), trajectories.standard("gate")
    a = logs.synthetic(prm, tr, **NOISE, seed=2)
    b = logs.synthetic(prm, tr, **NOISE, seed=2, time_offset=1234.5)
    ra, rb = logs.recover(prm, a), logs.recover(prm, b)
    assert np.allclose(rb.traj.t - 1234.5, ra.traj.t, atol=1e-9)
    for x, y in ((ra.traj.p, rb.traj.p), (ra.traj.v, rb.traj.v), (ra.traj.a, rb.traj.a)):
        assert np.allclose(x, y, rtol=0, atol=1e-9 * np.abs(x).max())
    ta, tb = refs["paper-identified"].torques(ra.traj), refs["paper-identified"].torques(rb.traj)
    assert np.abs(ta - tb).max() < 1e-9
    ma = measured.run(prm, "paper-identified", a, mujoco=False).metrics["models"]
    mb = measured.run(prm, "paper-identified", b, mujoco=False).metrics["models"]
    for lab in ma:
        assert np.allclose(ma[lab]["rms_error"], mb[lab]["rms_error"], rtol=1e-9, atol=1e-12), lab


def _dynamic_torque(prm: params.Params, motion_csv) -> np.ndarray:
    """The reference's torque (N, 3) N·m along a recovered motion (``motion_recovered.csv``) less its torque in the
    same poses at rest: the part that changes with the rates and accelerations."""
    m = np.loadtxt(motion_csv, delimiter=",", skiprows=1, ndmin=2)
    t, p, v, a = m[:, 0], m[:, 1:4], m[:, 4:7], m[:, 7:10]
    ref = reference.build(prm)
    return ref.torques(trajectories.Trajectory(t, p, v, a)) - ref.torques(trajectories.Trajectory(t, p, 0 * v, 0 * a))


def test_a_unix_epoch_log_gives_the_results_of_the_same_log_from_0(tmp_path):
    """`validate --measured` and `identify --measured` on a 0.6 s log stamped from 1.7e9 s give the numbers of the
    same log from 0, to the stamps' resolution. Its steps read 0.99993 or 1.00017 ms, uniform to within the stamps'
    resolution: the log is uniform (not resampled at its median step, 1000.07 Hz, as it was) at its mean step.

    Tolerances. The span is within U of 0.6 s (each end within U/2), so the step, span / 600, is within
    delta = U / 0.6 s = 4.0e-7 of the log's from 0. The angles and torques are the same numbers; the filter's
    rates scale as 1/step and its accelerations as 1/step²: they change by delta and 2 delta relative. Every model's
    torque is linear in the accelerations and at most quadratic in the rates, so it changes by at most 2 delta of its
    dynamic part, D (its peak: the reference's torque less its torque at rest in the same poses, 5.7 N·m on this
    log): each model's RMS, peak and mean error change by at most 2 delta D (4.6e-6 N·m; 1.6e-6 measured, and
    8e-4 N·m before). An identified parameter moves by its standard deviation times the change of the fitted torques
    over the residual's deviation sigma: at most 2 delta ||dynamic torque||_2 / sigma of its deviation (first order;
    1.2e-3 here, 8e-5 measured, and 0.046 before); sigma itself by that change over the square root of the fit's
    degrees of freedom (2.9e-5 relative; 1.4e-4 before)."""
    from deltarod.cli import main

    prm, tr = params.preset("paper"), trajectories.standard("gate")
    runs = {}
    for name, offset in (("from0", 0.0), ("epoch", EPOCH)):
        log = tmp_path / f"{name}.csv"
        logs.write_log(log, logs.synthetic(prm, tr, **NOISE, seed=3, time_offset=offset))
        res = CliRunner().invoke(CLI, ["validate-measured", "--measured", str(log), "--out", str(tmp_path / name)])
        assert res.exit_code == 0, (res.output, res.exception)
        ident = ["identify", "--measured", str(log), "--model", "reference", "--clamp", "--out", str(tmp_path / f"id-{name}")]
        res2 = CliRunner().invoke(main, ident)
        assert res2.exit_code == 0, (res2.output, res2.exception)
        runs[name] = (
            res.output,
            json.loads((tmp_path / name / "metrics.json").read_text()),
            json.loads((tmp_path / f"id-{name}" / "identification.json").read_text()),
        )
    (text0, a, ia), (text, b, ib) = runs["from0"], runs["epoch"]
    # the report names the times with the digits they need, and the log as uniform
    assert "601 samples over 0.6 s, from t = 1700000000 s to 1700000000.6 s, uniform at 1000 Hz" in text
    assert "577 samples evaluated, from 1700000000.012 to 1700000000.588 s" in text and "NON-UNIFORM" not in text
    assert "from t = 0 s to 0.6 s, uniform at 1000 Hz" in text0
    for m in (a, b):
        assert m["sampling"]["uniform"] and not m["sampling"]["resampled"]
    U = float(np.spacing(EPOCH + 0.6))
    delta = U / 0.6
    assert abs(b["sampling"]["grid_step_s"] / a["sampling"]["grid_step_s"] - 1) <= delta
    assert b["sampling"]["step_min_s"] < 0.99994e-3 < 1.00016e-3 < b["sampling"]["step_max_s"]  # the stamps' jitter
    assert a["measured"] == b["measured"]  # the same samples evaluated
    dyn = _dynamic_torque(prm, tmp_path / "from0" / "motion_recovered.csv")
    tol = 2 * delta * np.abs(dyn).max()
    assert len(a["models"]) >= 8
    for lab in a["models"]:
        for key in ("rms_error", "max_error", "mean_error"):
            d = np.abs(np.subtract(a["models"][lab][key], b["models"][lab][key])).max()
            assert d <= tol, (lab, key, d, tol)
    step, change = ia["steps"][0], 2 * delta * np.linalg.norm(dyn)  # the bound on the fitted torques' change, N·m
    sigma, dof = step["sigma"], step["rows"] - step["rank"]
    assert abs(ib["steps"][0]["sigma"] - sigma) <= change / math.sqrt(dof)  # sigma = |residual| / sqrt(dof)
    for e, f in zip(ia["estimates"], ib["estimates"], strict=True):
        assert abs(e["estimate"] - f["estimate"]) <= e["std"] * change / sigma, e


def test_units_degrees_milliseconds_and_currents(tmp_path):
    prm, tr = params.preset("paper"), trajectories.standard("line")
    log = logs.synthetic(prm, tr)
    path = tmp_path / "deg.csv"
    kt = (0.5, 0.25, 2.0)
    data = np.column_stack([log.t * 1e3, np.degrees(log.theta), log.tau / np.array(kt)])
    files.write_csv(path, ["t[ms]", "theta1", "theta2", "theta3", "current1[A]", "current2", "current3"], data)
    got = logs.read_log(path, deg=True, torque_constants=kt)
    assert np.allclose(got.t, log.t, atol=1e-15) and np.allclose(got.theta, log.theta, atol=1e-14)
    assert np.allclose(got.tau, log.tau, atol=1e-13)
    assert parse_kt("0.5,0.25,2") == kt and parse_kt("0.3") == (0.3, 0.3, 0.3)
    with pytest.raises(DeltarodError, match="--kt"):
        parse_kt("1,2")


# ------------------------------------------------------------------------------------------ bad logs
GOOD = ["t,theta1,theta2,theta3,tau1,tau2,tau3"] + [f"{k / 1000},0.3,0.3,0.3,-5,-5,-5" for k in range(40)]


def _bad(tmp_path, lines, **kw):
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DeltarodError) as exc:
        logs.recover(params.preset("paper"), logs.read_log(path, **kw))
    msg = str(exc.value)
    assert "\n" not in msg and str(path) in msg
    return msg


def test_bad_logs_name_file_line_and_column(tmp_path):
    lines = list(GOOD)
    lines[6:] = [f"{k / 1000 + 0.05},0.3,0.3,0.3,-5,-5,-5" for k in range(5, 40)]
    assert re.search(r"line 7, column t: a gap in time of 0\.051 s", _bad(tmp_path, lines))
    lines = list(GOOD)
    lines[4] = "0.003,0.3,nan,0.3,-5,-5,-5"
    assert "line 5, column theta2: 'nan' is not a finite number" in _bad(tmp_path, lines)
    lines = list(GOOD)
    lines[10] = lines[9]
    assert re.search(r"line 11, column t: time .* is not after", _bad(tmp_path, lines))
    lines = list(GOOD)
    lines[20] = "0.019,3.0,0,0,-5,-5,-5"
    msg = _bad(tmp_path, lines)
    assert "line 21, columns theta1..theta3" in msg and "outside the reachable set" in msg and "do not meet" in msg
    lines[20] = "0.019,1.57,1.57,1.57,-5,-5,-5"
    assert "line 21, columns theta1..theta3" in (msg := _bad(tmp_path, lines)) and "rod cannot reach" in msg
    lines = [GOOD[0].replace(",theta3", "")] + [ln.replace("0.3,0.3,0.3", "0.3,0.3") for ln in GOOD[1:]]
    assert "line 1: missing column(s) theta3" in _bad(tmp_path, lines)
    lines = [GOOD[0].replace("tau", "current")] + GOOD[1:]
    assert "line 1, columns current1..current3" in (msg := _bad(tmp_path, lines)) and "torque constants" in msg
    lines = [GOOD[0].replace("theta1", "theta1[grad]")] + GOOD[1:]
    assert "line 1, column theta1[grad]: unknown unit 'grad'" in _bad(tmp_path, lines)
    lines = [GOOD[0].replace("t,", "t[deg],", 1)] + GOOD[1:]
    assert "line 1, column t[deg]: unit 'deg' does not fit a t column" in _bad(tmp_path, lines)
    lines = [GOOD[0].replace(",tau3", "")] + [ln.rsplit(",", 1)[0] for ln in GOOD[1:]]
    assert "line 1: column(s) tau1, tau2 without tau3" in _bad(tmp_path, lines)


def test_a_bad_log_row_is_named_by_its_file_line_after_comment_and_blank_lines(tmp_path):
    """Comment and blank lines are not rows: the row after them keeps its own file line in messages."""
    lines = list(GOOD)
    lines[6:] = [f"{k / 1000 + 0.05},0.3,0.3,0.3,-5,-5,-5" for k in range(5, 40)]
    lines[2:2] = ["# a comment line", ""]  # two lines more before the gap: it moves from line 7 to line 9
    assert re.search(r"line 9, column t: a gap in time of 0\.051 s", _bad(tmp_path, lines))


def test_cli_errors_are_library_errors(tmp_path):
    path = tmp_path / "notorque.csv"
    path.write_text("\n".join(ln.rsplit(",", 3)[0] for ln in GOOD) + "\n")
    res = CliRunner().invoke(CLI, ["validate-measured", "--measured", str(path), "--out", str(tmp_path / "o")])
    assert isinstance(res.exception, DeltarodError) and "no torques" in str(res.exception)
    res = CliRunner().invoke(CLI, ["validate-measured", "--measured", str(path), "--order", "1", "--out", str(tmp_path / "o")])
    assert isinstance(res.exception, DeltarodError) and "--order" in str(res.exception)
    res = CliRunner().invoke(CLI, ["synthetic-log", "--trajectory", "gate", "--rate", "0", "--out", str(tmp_path / "l.csv")])
    assert isinstance(res.exception, DeltarodError) and "--rate" in str(res.exception)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notorque.csv"]  # nothing half-written


# ------------------------------------------------------------------------------------------ the report
@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("measured")
    run = CliRunner()
    common = [
        "--trajectory",
        "gate",
        "--params",
        "paper-identified",
        "--torque-noise",
        "0.02",
        "--angle-noise",
        "1e-5",
        "--counts",
        str(2**20),
    ]
    for args in (["--seed", "3", "--out", str(d / "with.csv")], ["--seed", "4", "--no-rod", "--out", str(d / "without.csv")]):
        res = run.invoke(CLI, ["synthetic-log", *common, *args])
        assert res.exit_code == 0, res.output
    res = run.invoke(
        CLI,
        [
            "validate-measured",
            "--measured",
            str(d / "with.csv"),
            "--measured-without-rod",
            str(d / "without.csv"),
            "--params",
            "paper-identified",
            "--out",
            str(d / "rep"),
        ],
    )
    assert res.exit_code == 0, (res.output, res.exception)
    assert "reference" in res.output and "uniform at 1000 Hz" in res.output
    return d / "rep"


def _stats(meas, pred):
    e = pred - meas
    return {
        "rms_error": np.sqrt((e**2).mean(axis=0)),
        "max_error": np.abs(e).max(axis=0),
        "mean_error": e.mean(axis=0),
        "correlation": [np.corrcoef(pred[:, i], meas[:, i])[0, 1] for i in range(3)],
    }


def test_report_metrics_recomputed_from_its_csvs(report_dir):
    m = json.loads((report_dir / "metrics.json").read_text())
    assert m["schema"] == "deltarod-measured/1"
    t, meas = files.read_torques(report_dir / m["measured"]["csv"])
    assert len(t) == m["run"]["samples"] == m["sampling"]["evaluated_samples"] == 601 - 24
    assert m["sampling"]["uniform"] and not m["sampling"]["resampled"]
    assert m["filter"]["window_samples"] == 25 and m["filter"]["order"] == 5 and m["filter"]["default"]
    want = ["reference", "paper", "+rod-inertia", "+rod-metric", "+platform-mass", "+exact-bars", "all four", "traditional"]
    assert list(m["models"])[:8] == want
    assert ("mujoco" in m["models"]) == m["mujoco"]["available"]
    spec = files.read_csv(report_dir / "residual_spectra.csv", ["f_hz"], time_column=None)["f_hz"]
    for lab, v in m["models"].items():
        tt, pred = files.read_torques(report_dir / v["csv"])
        assert np.array_equal(tt, t)
        for key, val in _stats(meas, pred).items():
            assert np.allclose(v[key], val, rtol=1e-10, atol=1e-13), (lab, key)
        from scipy.signal import welch

        f, P = welch(
            meas - pred, fs=1 / np.mean(np.diff(t)), window="hann", nperseg=m["spectra"]["nperseg"], detrend=False, axis=0
        )
        slug = v["csv"][len("torques_") : -len(".csv")]
        cols = files.read_csv(report_dir / "residual_spectra.csv", [f"{slug}_{i}" for i in (1, 2, 3)], time_column=None)
        assert np.allclose(spec, f)
        assert np.allclose(np.column_stack([cols[f"{slug}_{i}"] for i in (1, 2, 3)]), P, rtol=1e-9, atol=1e-18), lab
        low = P[f <= m["spectra"]["low_band_hz"]].sum(axis=0) / P.sum(axis=0)
        assert np.allclose(m["spectra"]["models"][lab]["low_band_fraction"], low, rtol=1e-9)
    assert m["best_model"] in ("reference", "all four", "mujoco")
    ref = m["models"]["reference"]
    assert max(ref["rms_error"]) < 0.2 and min(ref["correlation"]) > 0.998  # noise, Coulomb friction at rest
    assert max(m["models"]["paper"]["rms_error"]) > 2 * max(ref["rms_error"])
    if "mujoco" in m["models"]:
        assert np.allclose(m["models"]["mujoco"]["rms_error"], ref["rms_error"], rtol=1e-9)
    # the paper's model residual follows the motion, the reference's is noise
    assert (
        min(m["spectra"]["models"]["paper"]["low_band_fraction"])
        > 0.5
        > max(m["spectra"]["models"]["reference"]["low_band_fraction"])
    )
    # term by term
    rt, pt = read_terms(report_dir / "terms_reference.csv"), read_terms(report_dir / "terms_paper.csv")
    _, rtau = files.read_torques(report_dir / "torques_reference.csv")
    assert np.abs(rt.total - rtau).max() < 1e-12
    rows = {(r["term"], r["leg"]): r for r in m["terms"]}
    assert len(rows) == 3 * len(TERM_NAMES)
    for name in TERM_NAMES:
        for i in range(3):
            assert rows[(name, i + 1)]["diff_max"] == pytest.approx(
                np.abs(pt[name][:, i] - rt[name][:, i]).max(), rel=1e-12, abs=1e-14
            )
    # Figure 12 from two measured logs
    _, without = files.read_torques(report_dir / "torques_measured_without_rod.csv")
    e = m["rod_effect"]
    assert e["source"] == "measured"
    assert np.allclose(e["peak_with"], np.abs(meas).max(axis=0)) and np.allclose(e["peak_without"], np.abs(without).max(axis=0))
    assert all(x > 0 for x in e["rms_increase_percent"])  # the rod makes the torques larger, as the paper says
    for lab, v in m["without_rod"]["models"].items():
        _, pred = files.read_torques(report_dir / v["csv"])
        assert np.allclose(v["rms_error"], _stats(without, pred)["rms_error"], rtol=1e-10), lab
    # the recovered motion
    tr = files.read_trajectory(report_dir / "motion_recovered.csv")
    assert np.array_equal(tr.t, t)
    md = (report_dir / "report.md").read_text()
    for png in (report_dir / "figures").glob("*.png"):
        assert f"figures/{png.name}" in md
    assert "Figure 12" in md and "Figure 13" in md and "Savitzky-Golay" in md and "uniform at 1000 Hz" in md


def test_best_model_ties_to_the_exact_one():
    """Mean RMS errors (N·m) within TIE (relative) of the smallest tie: a difference of 1e-12 relative, as round-off
    gives the reference and the paper's model with all switches, picks the exact model whichever is the smaller;
    without it among the tied, the first in the registry's order; apart by more than TIE, the smaller."""
    below, above = 0.1 * (1 - 1e-12), 0.1 * (1 + 1e-12)
    assert measured.best_model({"paper": 0.5, "reference": 0.1, "all four": below}) == "reference"
    assert measured.best_model({"paper": 0.5, "reference": below, "all four": 0.1}) == "reference"
    assert measured.best_model({"all four": 0.1, "reference": above, "paper": 0.5}) == "reference"
    assert measured.best_model({"reference": 0.2, "all four": 0.1, "mujoco": below}) == "all four"
    assert measured.best_model({"reference": 0.2, "mujoco": below, "all four": 0.1}) == "mujoco"
    assert measured.best_model({"reference": 0.1 * (1 + 10 * TIE), "all four": 0.1}) == "all four"
    assert measured.best_model({"paper": 0.0, "reference": 0.0}) == "reference"  # a perfect fit (0 N·m) too


def test_report_html_renders_in_chromium(report_dir):
    dom = browser.dump_dom(report_dir / "report.html")
    images = re.search(r'data-images="(\d+)/(\d+)"', dom)
    assert images, dom[:500]
    n = len(list((report_dir / "figures").glob("*.png")))
    assert images.group(1) == images.group(2) == str(n) == "7"
    assert "data-errors" not in dom


def test_figure_12_without_a_second_log_is_labelled_predicted(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # the engine missing (import mujoco fails): skipped quietly
    prm = params.preset("paper")
    r = measured.run(prm, "paper", logs.synthetic(prm, trajectories.standard("line"), **NOISE, seed=0))
    m = r.metrics
    assert "mujoco" not in m["models"] and not m["mujoco"]["available"]
    assert m["rod_effect"]["source"].startswith("predicted") and m["without_rod"] is None
    assert "PREDICTED" in measured_report._figures(r)[5][1]
    fig = measured_report.fig_with_without_rod(r, "line")
    assert "PREDICTED" in fig._suptitle.get_text()
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_failed_write_leaves_nothing(tmp_path, monkeypatch):
    prm = params.preset("paper")
    r = measured.run(prm, "paper", logs.synthetic(prm, trajectories.standard("line")), mujoco=False)

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(figures, "save", boom)
    with pytest.raises(RuntimeError):
        measured_report.write(r, tmp_path / "rep")
    assert list(tmp_path.iterdir()) == []
