"""Joint trajectory files of robots other than the Delta (deltarod.core.files.read_joint_trajectory,
write_joint_trajectory) and the motion they mean (deltarod.analysis.joint_motion.from_file): a round trip is exact,
every bad input is one line naming the file and the column or line, and a file of positions only is differentiated
by the project's Savitzky-Golay filter, exact on a quintic move to round-off (tolerances below)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import linkages as L
from deltarod.analysis import joint_motion
from deltarod.analysis.filters import SavitzkyGolay
from deltarod.core import files
from deltarod.core.errors import InputFileError, UnreachableError
from deltarod.core.joint_trajectories import quintic_moves
from deltarod.models import generic

JOINTS = ("left_motor", "right_motor")


def _motion(waypoints=((0.0, 0.0), (0.8, -0.4)), durations=(0.3,)):
    return quintic_moves("move", JOINTS, waypoints, durations)


def test_round_trip_is_exact_in_any_column_order(tmp_path):
    m = _motion(((0.0, 0.1), (0.8, -0.4), (0.2, 0.3)), (0.3, 0.2))
    path = tmp_path / "motion.csv"
    files.write_joint_trajectory(path, m)
    header = path.read_text().splitlines()[0]
    assert header == "t,q_left_motor,v_left_motor,a_left_motor,q_right_motor,v_right_motor,a_right_motor"
    back = joint_motion.from_file(path, JOINTS)
    for k in ("t", "q", "v", "a"):
        assert np.array_equal(getattr(back, k), getattr(m, k)), k  # 17 significant digits: exact
    assert back.joints == JOINTS and back.name == "motion"
    # another column order, and an extra column (ignored)
    cols = files.read_csv(path, files.joint_trajectory_columns(JOINTS))
    order = ["a_right_motor", "q_right_motor", "t", "note", "v_left_motor", "q_left_motor", "a_left_motor", "v_right_motor"]
    cols["note"] = np.zeros(len(m))
    files.write_csv(tmp_path / "shuffled.csv", order, np.column_stack([cols[c] for c in order]))
    again = joint_motion.from_file(tmp_path / "shuffled.csv", JOINTS)
    assert np.array_equal(again.q, m.q) and np.array_equal(again.a, m.a)
    # the robot's joint order, whatever the file's
    rev = joint_motion.from_file(path, JOINTS[::-1])
    assert np.array_equal(rev.q, m.q[:, ::-1]) and rev.joints == JOINTS[::-1]


def _write(path, text):
    path.write_text(text)
    return path


BAD = {
    "missing q column": ("t,q_left_motor\n0,0\n0.001,0\n", "line 1: missing column(s) q_right_motor; expected t, then q_"),
    "missing t": ("q_left_motor,q_right_motor\n0,0\n", "line 1: missing column(s) t"),
    "unknown joint": (
        "t,q_left_motor,q_right_motor,q_foo\n0,0,0,0\n",
        "line 1, column q_foo: joint 'foo' is not an actuated joint of the robot; expected q_/v_/a_ of: left_motor, right_motor",
    ),
    "rates of one joint only": (
        "t,q_left_motor,q_right_motor,v_left_motor,a_left_motor\n0,0,0,0,0\n",
        "line 1: v_/a_ columns for some joints only (missing v_right_motor, a_right_motor); give v_ and a_ for every",
    ),
    "rates without accelerations": (
        "t,q_left_motor,q_right_motor,v_left_motor,v_right_motor\n0,0,0,0,0\n",
        "missing a_left_motor, a_right_motor",
    ),
    "not finite": (
        "t,q_left_motor,q_right_motor\n0,0,0\n0.001,nan,0\n",
        "line 3, column q_left_motor: 'nan' is not a finite number",
    ),
    "not a number": ("t,q_left_motor,q_right_motor\n0,0,0\n0.001,0,x\n", "line 3, column q_right_motor: 'x' is not a number"),
    "time not increasing": (
        "t,q_left_motor,q_right_motor\n0,0,0\n0.001,0,0\n0.001,0,0\n",
        "line 4, column t: time 0.001 s is not after the previous 0.001 s",
    ),
    "duplicate column": ("t,q_left_motor,q_right_motor,q_left_motor\n0,0,0,0\n", "line 1: duplicate column(s) q_left_motor"),
    "empty": ("", "empty file"),
    "uneven time (q only)": (
        "t,q_left_motor,q_right_motor\n" + "".join(f"{t},0,0\n" for t in (0, 0.001, 0.002, 0.004, 0.005, 0.006, 0.007, 0.008)),
        "sample 3 (t = 0.004 s): time step 0.002 s, expected",
    ),
    "too short to differentiate (q only)": ("t,q_left_motor,q_right_motor\n0,0,0\n0.001,0,0\n", "too short"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_every_bad_file_is_one_line_naming_the_file(tmp_path, case):
    text, expected = BAD[case]
    path = _write(tmp_path / "bad.csv", text)
    with pytest.raises(InputFileError) as info:
        joint_motion.from_file(path, JOINTS)
    msg = str(info.value)
    assert "\n" not in msg and str(path) in msg and expected in msg, msg


#: Tolerances of the differentiator on a quintic move sampled at 1 kHz, relative to the peak rate and acceleration:
#: order 5 fits a quintic exactly, so what is left is round-off (measured: 2e-10 on rates, 1.1e-9 on accelerations,
#: the one-sided fits at the ends the largest); 10 and 100 times that. The round-off also grows with the positions'
#: size over the step (the fit's coefficients ~1/h, 1/h² applied to values of size |q| at 17 digits): a small move far
#: from 0 (-1.5 rad to -1.75 over 0.7 s) left 1.3e-9 on a peak rate of 0.67, hence :data:`POSITION_ROUNDOFF` times
#: max|q|/h and max|q|/h² beside them.
RATE_RTOL, ACC_RTOL = 2e-9, 1e-7
POSITION_ROUNDOFF = 1e-12
#: Within half a window of a joint of two moves the jerk jumps and the window smears it: measured 3.8 % of the peak
#: acceleration (2e-4 of the peak rate) on the moves below; the bound says the smear stays local and small.
JOINT_ACC_RTOL = 0.05


def _positions_only(tmp_path, m):
    path = tmp_path / "q.csv"
    files.write_csv(path, files.joint_trajectory_columns(m.joints, rates=False), np.column_stack([m.t, m.q]))
    return joint_motion.from_file(path, m.joints)


@given(
    st.lists(st.floats(-1.5, 1.5), min_size=2, max_size=2),
    st.lists(st.floats(-1.5, 1.5), min_size=2, max_size=2).filter(lambda w: max(abs(x) for x in w) > 0.1),
    st.integers(100, 800),
)
def test_the_differentiator_recovers_a_quintic_move(tmp_path_factory, start, step, n):
    m = _motion((start, [a + b for a, b in zip(start, step)]), (n / 1000,))
    got = _positions_only(tmp_path_factory.mktemp("q"), m)
    assert np.array_equal(got.q, m.q)  # positions kept as given
    vpeak, apeak, qmax, h = np.abs(m.v).max(), np.abs(m.a).max(), np.abs(m.q).max(), 1e-3
    assert np.abs(got.v - m.v).max() <= RATE_RTOL * vpeak + POSITION_ROUNDOFF * qmax / h
    assert np.abs(got.a - m.a).max() <= ACC_RTOL * apeak + POSITION_ROUNDOFF * qmax / h**2


def test_the_differentiator_smears_only_near_the_joints_of_moves(tmp_path):
    m = _motion(((0.0, 0.0), (1.0, -0.5), (0.3, 0.2)), (0.5, 0.4))
    got = _positions_only(tmp_path, m)
    half_window = SavitzkyGolay().samples(1e-3) // 2 / 1000
    near = np.abs(m.t - 0.5) <= half_window
    vpeak, apeak = np.abs(m.v).max(), np.abs(m.a).max()
    assert np.abs(got.v - m.v)[~near].max() <= RATE_RTOL * vpeak
    assert np.abs(got.a - m.a)[~near].max() <= ACC_RTOL * apeak
    err = np.abs(got.a - m.a)[near].max()
    assert 1e-3 * apeak < err <= JOINT_ACC_RTOL * apeak  # the smear is there (the test would see a change), and bounded


def test_a_positions_only_file_stamped_in_unix_time_is_differentiated_as_from_0(tmp_path):
    """A file of positions only stamped from 1.7e9 s: its steps read 0.99993 or 1.00017 ms (a double resolves 1.7e9 s
    to u = 2.4e-7 s), uniform to within the stamps' resolution, so it is accepted (it was refused as unevenly spaced)
    and differentiated at its mean step, within u / 0.3 s = 8e-7 (delta) of the step from 0 (the span is within u):
    the rates change by delta and the accelerations by 2 delta relative, 1e-12 more for round-off."""
    m = _motion()
    cols = files.joint_trajectory_columns(m.joints, rates=False)
    paths = {name: tmp_path / f"{name}.csv" for name in ("from0", "epoch")}
    files.write_csv(paths["from0"], cols, np.column_stack([m.t, m.q]))
    files.write_csv(paths["epoch"], cols, np.column_stack([m.t + 1.7e9, m.q]))
    a, b = (joint_motion.from_file(paths[n], m.joints) for n in ("from0", "epoch"))
    steps = np.diff(b.t)
    assert steps.min() < 0.99994e-3 < 1.00016e-3 < steps.max()  # what the stamps show
    delta = float(np.spacing(b.t[-1])) / (a.t[-1] - a.t[0])
    assert np.array_equal(a.q, b.q)
    assert np.abs(a.v - b.v).max() <= (delta + 1e-12) * np.abs(a.v).max()
    assert np.abs(a.a - b.a).max() <= (2 * delta + 1e-12) * np.abs(a.a).max()


@pytest.mark.parametrize("rates", [True, False])
def test_a_sample_a_robot_cannot_follow_is_named_by_its_file_line(tmp_path, rates):
    """A motion read from a file keeps each sample's line (after comment and blank lines too): the refusal of a
    sample beyond reach names the file and that line, with or without rates in the file."""
    robot = generic.Robot(L.four_bar(ground=0.4, crank=0.3, coupler=0.35, rocker=0.3))
    motion = quintic_moves("too-far", robot.joints, [[0.3], [2.8]], [0.4])
    path = tmp_path / "too-far.csv"
    files.write_joint_trajectory(path, motion)
    lines = path.read_text().splitlines()
    if not rates:
        lines = [
            ",".join(x for x, h in zip(ln.split(","), lines[0].split(",")) if not h.startswith(("v_", "a_"))) for ln in lines
        ]
    lines[1:1] = ["# a comment", ""]  # the samples start at line 4
    path.write_text("\n".join(lines) + "\n")
    read = joint_motion.from_file(path, robot.joints)
    with pytest.raises(UnreachableError) as exc:
        robot.states(read)
    k = exc.value.index
    assert 0 < k < len(read) - 1
    assert f"({path} line {k + 4})" in str(exc.value)
