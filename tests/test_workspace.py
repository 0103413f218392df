"""The workspace: reach as a distance, the axial reach, the largest discs, where the standard trajectories are
placed (bit for bit the paper's way-points for the paper's robot), and ``deltarod workspace``."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from deltarod.cli import main
from deltarod.core import files, params, trajectories
from deltarod.core.errors import DeltarodError, UnreachableError
from deltarod.robots.delta_rod import kinematics as K
from deltarod.robots.delta_rod import workspace as W

SETTINGS = settings(derandomize=True, database=None, max_examples=40, deadline=None)


def half(prm: params.Params) -> params.Params:
    """The paper's robot with every length halved (masses unchanged: placement is geometry only)."""
    return prm.replace(**{k: getattr(prm, k) / 2 for k in ("R", "r", "a", "b", "h", "l1", "l2")})


# ---------------------------------------------------------------------------------------- the paper's robot
@pytest.mark.parametrize("preset", ["paper", "paper-identified"])
@pytest.mark.parametrize("name", trajectories.STANDARD_NAMES)
def test_paper_placement_is_bit_identical_to_the_paper_waypoints(preset, name):
    prm = params.preset(preset)
    today, placed = trajectories.standard(name), W.resolve(name, prm)
    for key in ("t", "p", "v", "a"):
        a, b = getattr(today, key), getattr(placed, key)
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), key
    pl = placed.placement
    assert pl.is_paper and pl.waypoints == trajectories.STANDARD_WAYPOINTS[name]
    assert (pl.centre_z, pl.scale, pl.height_rule, pl.scale_rule) == (-0.8, 1.0, "proportional", "fits")
    assert "the paper's own way-points" in pl.reason
    # the gate keeps 0.175 m from the boundary (the rod's shortest length 0.6 m below its top at z = -0.775)
    assert pl.required == pytest.approx(0.1 * 0.523) and pl.clearance >= 0.175 - 1e-12


def test_paper_axial_reach_is_the_rods_limits(paper):
    ax = W.axial_reach(paper)
    assert (ax.top, ax.bottom, ax.top_by, ax.bottom_by) == (-0.6, -(0.6 + 0.523), "rod", "rod")
    # the legs alone: |a - b| <= sqrt((R - r)^2 + z^2) <= a + b
    assert ax.legs == pytest.approx((math.sqrt(0.515**2 - 0.14**2), math.sqrt(1.285**2 - 0.14**2)), rel=1e-15)
    assert W.PAPER_FRACTION == pytest.approx(0.2 / 0.523, rel=1e-15)


def test_axial_reach_agrees_with_the_clearance_on_the_axis():
    prm = params.preset("paper").replace(a=0.2, l1=0.6, l2=0.6)  # legs |z| in [0.686, 1.091], rod [0.6, 1.2]
    ax = W.axial_reach(prm)
    assert (ax.top_by, ax.bottom_by) == ("legs", "legs")
    z = np.linspace(-1.6, -0.01, 4001)
    inside = K.clearance(prm, np.column_stack([0 * z, 0 * z, z])) >= 0
    assert z[inside].max() == pytest.approx(ax.top, abs=5e-4) and z[inside].min() == pytest.approx(ax.bottom, abs=5e-4)


# ---------------------------------------------------------------------------------------- clearance
robots = st.builds(
    lambda R, r, a, b, l1, l2: params.preset("paper").replace(R=R, r=r, a=a, b=b, l1=l1, l2=l2),
    st.floats(0.05, 0.4),
    st.floats(0.01, 0.1),
    st.floats(0.1, 0.6),
    st.floats(0.2, 1.2),
    st.floats(0.1, 0.8),
    st.floats(0.1, 0.8),
)
points = st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-1.5, -0.05))


@SETTINGS
@given(robots, points)
def test_leg_clearance_is_the_distance_to_the_reach_boundary(prm, point):
    """Its sign is the inverse kinematics' (discriminant >= 0); it is 1-Lipschitz with a unit gradient, and the
    boundary lies at that distance along it: so it is the Euclidean distance (m) to the boundary."""
    p = np.array([point])
    c = K.leg_clearance(prm, p)[0]
    for leg in range(3):
        if abs(c[leg]) < 1e-6:
            continue
        a0 = prm.alpha_deg[leg]  # this leg as leg 1 of a robot (legs must be distinct): its reach alone
        try:
            K.inverse_kinematics(prm.replace(alpha_deg=(a0, a0 - 120.0, a0 - 240.0)), p)
            reached = True
        except UnreachableError as exc:
            reached = exc.leg != 1  # the first failing leg is named: leg 1 unless it reaches
        assert reached == (c[leg] > 0)
    h = 1e-6
    grad = np.array([(K.leg_clearance(prm, p + h * e) - K.leg_clearance(prm, p - h * e))[0] / (2 * h) for e in np.eye(3)])
    for leg in range(3):
        g = grad[:, leg]
        if abs(np.linalg.norm(g) - 1) > 1e-4:  # at a kink (two boundary points equally near): skip that leg
            continue
        on = p - c[leg] * g  # step to the boundary along the gradient
        assert abs(K.leg_clearance(prm, on)[0, leg]) < 1e-6 * max(1.0, abs(c[leg]))
    q = p + np.array([[0.003, -0.002, 0.001]])
    assert np.all(np.abs(K.leg_clearance(prm, q) - K.leg_clearance(prm, p)) <= np.linalg.norm(q - p) * (1 + 1e-9))


@SETTINGS
@given(robots, points)
def test_check_reach_names_the_part_and_the_distance(prm, point):
    p = np.array([[0.0, 0.0, W.centre_height(prm)] if _axis(prm) else [0.0, 0.0, -0.5], point])
    legs, rod = K.leg_clearance(prm, p), K.rod_clearance(prm, p)
    worst = np.minimum(legs.min(axis=1), rod)
    if worst.min() >= 0:
        K.check_reach(prm, p)
        return
    with pytest.raises(UnreachableError) as info:
        K.check_reach(prm, p, np.array([0.0, 0.001]))
    e = info.value
    n = int(np.argmax(worst < 0))
    assert e.index == n and e.time == [0.0, 0.001][n] and f"sample {n}" in str(e)
    assert e.distance == pytest.approx(-worst[n], rel=1e-9, abs=1e-12) and f"by {e.distance:.3g} m" in str(e)
    if rod[n] <= legs[n].min():
        assert e.part == "rod" and e.leg is None and "rod" in str(e)
    else:
        assert e.part == f"leg {e.leg}" and e.leg == int(np.argmin(legs[n])) + 1 and f"leg {e.leg}" in str(e)


def _axis(prm) -> bool:
    try:
        W.axial_reach(prm)
        return True
    except DeltarodError:
        return False


def test_rod_limits_rule(paper):
    # |P| in [max(l1, l2), l1 + l2]: the tubes stay joined, the outer does not pass the platform, the inner
    # does not come out above O
    for l1, l2 in ((0.6, 0.523), (0.3, 0.5)):
        prm = paper.replace(l1=l1, l2=l2)
        lo, hi = K.rod_limits(prm)
        assert (lo, hi) == (max(l1, l2), l1 + l2)
        ends = np.array([[0, 0, -lo], [0, 0, -hi]])
        assert np.allclose(K.rod_clearance(prm, ends), 0, atol=1e-15)
        with pytest.raises(UnreachableError, match="cannot follow") as info:
            K.check_rod_reach(prm, np.array([[0, 0, -lo + 0.01]]))
        assert info.value.distance == pytest.approx(0.01)
        assert ("outer tube (l1)" if l1 >= l2 else "inner tube (l2)") in str(info.value)


# ---------------------------------------------------------------------------------------- other robots
def test_half_size_robot_gets_the_half_height_and_the_paper_size(paper):
    small = half(paper)
    tr = W.resolve("gate", small)
    pl = tr.placement
    assert pl.centre_z == pytest.approx(-0.4, rel=1e-12) and pl.scale == 1.0 and pl.scale_rule == "fits"
    assert not pl.is_paper and pl.clearance >= pl.required
    # shape and timing kept: the same motion shifted by (0, 0, 0.4)
    ref = trajectories.standard("gate")
    assert np.array_equal(tr.t, ref.t)
    assert np.allclose(tr.p - ref.p, [0, 0, pl.centre_z + 0.8], atol=1e-15)
    assert np.allclose(tr.v, ref.v, atol=1e-13) and np.allclose(tr.a, ref.a, atol=1e-11)


def test_scale_is_reduced_only_as_much_as_needed(paper):
    tiny = paper.replace(**{k: getattr(paper, k) / 8 for k in ("R", "r", "a", "b", "h", "l1", "l2")})
    tr = W.resolve("gate", tiny)
    pl = tr.placement
    assert pl.scale_rule == "reduced" and 0 < pl.scale < 1
    assert pl.scale == round(pl.scale, 2)
    assert pl.clearance >= pl.required
    bigger = W.place("gate", tiny, centre_z=pl.centre_z, scale=round(pl.scale + 0.01, 2))
    assert K.clearance(tiny, bigger.p).min() < pl.required  # the next step up would not keep the clearance
    # the shape is the paper's, scaled about the placement centre
    wp = np.array(pl.waypoints)
    paper_wp = np.array(trajectories.STANDARD_WAYPOINTS["gate"])
    assert np.allclose(wp - [0, 0, pl.centre_z], pl.scale * (paper_wp - [0, 0, -0.8]), atol=1e-15)
    assert "largest scale" in pl.reason


def test_explicit_placement_and_its_checks(paper):
    small = half(paper)
    tr = W.place("line", small, centre_z=-0.45, scale=0.5)
    assert tr.placement.height_rule == tr.placement.scale_rule == "given"
    assert tr.placement.waypoints == ((0.05, -0.05, -0.45), (0.05, 0.05, -0.45))
    with pytest.raises(UnreachableError, match=r"cannot reach the platform at sample 0 \(t = 0 s\)") as info:
        W.place("line", small, centre_z=-0.7, scale=1.0)  # below the rod's full length, 0.5615 m
    assert info.value.part == "rod" and info.value.distance == pytest.approx(math.hypot(0.7, 0.1, 0.1) - 0.5615)
    with pytest.raises(DeltarodError, match="does not fit this robot's workspace at z = -0.7 m"):
        W.place("line", small, centre_z=-0.7)  # no scale keeps it inside there
    with pytest.raises(DeltarodError, match="below the base"):
        W.place("gate", small, centre_z=0.1)
    with pytest.raises(DeltarodError, match="positive finite"):
        W.place("gate", small, scale=0.0)
    with pytest.raises(DeltarodError, match="only a standard trajectory"):
        W.resolve("static:0,0,-0.4", small, centre_z=-0.4)
    with pytest.raises(DeltarodError, match="needs the robot"):
        W.resolve("gate", None, scale=0.5)


def test_a_robot_with_no_axial_reach_is_told_so(paper):
    odd = paper.replace(l1=1.3, l2=0.1)  # the rod needs |P| >= 1.3 m, the legs reach |z| <= 1.277 m on the axis
    with pytest.raises(DeltarodError, match="reaches no point of its axis"):
        W.resolve("gate", odd)


def test_an_unreachable_sample_of_a_file_is_named_by_its_file_line(paper, tmp_path):
    """Comment and blank lines before the sample do not count: the error names the line its row is on, 8 (header 1,
    comment 2, row 0 on 3, blank 4 and 5, comment 6, row 1 on 7, the unreachable row 2 on 8), not 4 (header + 2)."""
    rows = files.format_csv(
        files.TRAJECTORY_COLUMNS,
        np.array([[0.0, 0, 0, -0.8] + [0.0] * 6, [0.1, 0, 0, -0.8] + [0.0] * 6, [0.2, 0, 0, -2.0] + [0.0] * 6]),
    ).splitlines()
    path = tmp_path / "far.csv"
    path.write_text(
        "\n".join([rows[0], "# moved out of reach at t = 0.2 s", rows[1], "", "  ", "# next", rows[2], rows[3]]) + "\n"
    )
    with pytest.raises(UnreachableError, match=rf"^{re.escape(str(path))} line 8: .*sample 2 \(t = 0\.2 s\)") as info:
        W.resolve(str(path), paper)
    assert info.value.index == 2 and info.value.part == "rod"
    assert files.read_trajectory(path).line(2) == 8


# ---------------------------------------------------------------------------------------- discs and the command
def test_disc_radius_is_the_largest_reachable_disc(paper):
    small = half(paper)
    for z in (-0.33, -0.4, -0.5):
        r, bound = W.disc_radius(small, z)
        assert r > 0 and (bound == "rod" or bound.startswith("leg "))
        ang = np.linspace(0, 2 * np.pi, 2000, endpoint=False)
        ring = lambda rr, ang=ang, z=z: np.column_stack([rr * np.cos(ang), rr * np.sin(ang), np.full_like(ang, z)])
        for f in (0.0, 0.5, 0.999):
            assert K.clearance(small, ring(f * r)).min() >= 0
        assert K.clearance(small, ring(1.002 * r)).min() < 0  # just outside, some point is not reachable
    lo, hi = K.rod_limits(paper)
    assert W.disc_radius(paper, -0.8)[0] <= math.sqrt(hi**2 - 0.8**2) + 1e-9
    assert W.disc_radius(paper, -0.5)[0] == 0.0  # the axis point is nearer O than the rod's shortest length


def test_workspace_command_writes_figure_and_table(tmp_path):
    out = tmp_path / "ws"
    res = CliRunner().invoke(main, ["workspace", "--params", "validation/small-delta.yaml", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in out.iterdir() if p.name != ".deltarod-output.json") == [
        "discs.csv",
        "workspace.json",
        "workspace.md",
        "workspace.png",
    ]
    assert (out / "workspace.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and (out / "workspace.png").stat().st_size > 20000
    doc = json.loads((out / "workspace.json").read_text())
    prm = params.load("validation/small-delta.yaml")
    assert doc["rod"] == {"min_length": 0.3, "max_length": 0.56}
    assert doc["axis"]["top"] == -0.3 and doc["axis"]["bottom"] == -0.56
    assert doc["z_range"]["top"] < 0 and doc["z_range"]["bottom"] == pytest.approx(-0.56, abs=1e-6)
    for name in trajectories.STANDARD_NAMES:
        pl = doc["placements"][name]
        assert pl["centre_z"] == W.resolve(name, prm).placement.centre_z
        assert pl["centre_z"] in [d["z"] for d in doc["discs"]]  # the table has a row at each placement height
    md = (out / "workspace.md").read_text()
    assert "largest horizontal disc" in md and "| gate | -0.399426 | 1 |" in md and "max(l1, l2) = 0.3000 m" in md
    assert "Workspace" in res.output  # the table is printed too
    # without --out: the table only
    res = CliRunner().invoke(main, ["workspace", "--params", "paper"])
    assert res.exit_code == 0 and "| gate | -0.8 | 1 |" in res.output
