"""Parameter sets: the specification's presets, validation of every bad input, YAML load/save."""

from __future__ import annotations

import math
import re

import pytest

from deltarod.core import params, trajectories
from deltarod.core.errors import DeltarodError, UnreachableError
from deltarod.robots.delta_rod import kinematics

# The specification's table, typed in from docs/specification.md (not read from the library).
SPEC_PAPER = {
    "R": 0.200,
    "r": 0.060,
    "a": 0.385,
    "b": 0.900,
    "h": 0.040,
    "alpha_deg": (0.0, 120.0, 240.0),
    "m_a": 0.34,
    "I_m": 0.0075,
    "m_b": 0.22,
    "m_p": 0.20,
    "l1": 0.600,
    "m_l1": 0.134,
    "l2": 0.523,
    "m_l2": 0.416,
    "c_d": 0.0,
    "f_v": 0.0,
    "f_c": 0.0,
    "g": 9.81,
}
SPEC_IDENTIFIED = {
    **SPEC_PAPER,
    "m_a": 0.524,
    "m_b": 0.433,
    "f_v": 0.451,
    "f_c": 0.832,
    "m_l1": 0.134,
    "m_l2": 0.416,
    "c_d": 0.233,
    "I_m": 0.0,
}
LENGTH_KEYS = ("R", "r", "a", "b", "h", "l1", "l2")


def full_mapping(**changes):
    """Every specification key, from the specification table (no ``base``), with some values changed."""
    data = {k: (list(v) if k == "alpha_deg" else v) for k, v in SPEC_PAPER.items()}
    data.update(changes)
    return data


# ---------------------------------------------------------------------------- presets
@pytest.mark.parametrize("name, table", [("paper", SPEC_PAPER), ("paper-identified", SPEC_IDENTIFIED)])
def test_preset_has_the_spec_values(name, table):
    p = params.preset(name)
    for key, value in table.items():
        assert getattr(p, key) == value, key
    assert p.alpha == pytest.approx((0.0, 2 * math.pi / 3, 4 * math.pi / 3), abs=1e-15)


def test_paper_identified_key_values():
    p = params.preset("paper-identified")
    assert (p.m_a, p.m_b, p.I_m, p.c_d) == (0.524, 0.433, 0.0, 0.233)
    assert (p.f_v, p.f_c) == (0.451, 0.832)
    # the rest as in `paper`
    q = params.preset("paper")
    assert (p.R, p.r, p.a, p.b, p.h, p.l1, p.l2, p.m_p, p.g) == (q.R, q.r, q.a, q.b, q.h, q.l1, q.l2, q.m_p, q.g)


def test_unknown_preset():
    with pytest.raises(DeltarodError, match=r"unknown parameter preset 'nope'.*paper"):
        params.preset("nope")


def test_I_u_property_is_eq_36(paper):
    assert paper.I_u == pytest.approx(0.0075 + 0.34 * 0.385**2 / 3 + 0.22 * 0.385**2, rel=1e-14)


# ---------------------------------------------------------------------------- from_mapping
def test_full_mapping_without_base_equals_preset():
    assert params.from_mapping(full_mapping()) == params.preset("paper")


def test_unknown_key():
    with pytest.raises(DeltarodError, match=r"unknown key\(s\) mass_x\b"):
        params.from_mapping({"base": "paper", "mass_x": 1.0})


def test_missing_key_names_it_and_mentions_base():
    data = full_mapping()
    del data["m_p"]
    with pytest.raises(DeltarodError, match=r"missing key\(s\) m_p\b.*base") as info:
        params.from_mapping(data)
    assert "m_l1" not in str(info.value)


def test_missing_keys_filled_from_base():
    p = params.from_mapping({"base": "paper", "m_p": 0.5, "alpha_deg": [10, 130, 250]})
    assert p == params.preset("paper").replace(m_p=0.5, alpha_deg=(10.0, 130.0, 250.0))
    assert p.m_p == 0.5 and p.alpha_deg == (10.0, 130.0, 250.0) and p.a == 0.385


def test_base_paper_identified():
    assert params.from_mapping({"base": "paper-identified"}) == params.preset("paper-identified")


@pytest.mark.parametrize("key", LENGTH_KEYS)
@pytest.mark.parametrize("value", [0.0, -0.1])
def test_non_positive_length(key, value):
    with pytest.raises(DeltarodError, match=rf"\b{key} must be positive"):
        params.from_mapping({"base": "paper", key: value})


@pytest.mark.parametrize("key", ["m_a", "m_b"])
@pytest.mark.parametrize("value", [0.0, -0.3])
def test_non_positive_arm_masses(key, value):
    with pytest.raises(DeltarodError, match=rf"\b{key} must be positive"):
        params.from_mapping({"base": "paper", key: value})


@pytest.mark.parametrize("key", ["m_p", "m_l1", "m_l2", "c_d", "f_v", "f_c", "g"])
def test_negative_other_values(key):
    with pytest.raises(DeltarodError, match=rf"\b{key} must not be negative"):
        params.from_mapping({"base": "paper", key: -1.0})


@pytest.mark.parametrize("key", ["m_p", "m_l1", "m_l2"])
def test_zero_optional_masses_are_allowed(key):
    assert getattr(params.from_mapping({"base": "paper", key: 0.0}), key) == 0.0


def test_negative_I_m():
    with pytest.raises(DeltarodError, match=r"I_m must not be negative.*inertia"):
        params.from_mapping({"base": "paper", "I_m": -0.001})


def test_I_u_of_table_2_leaves_negative_rotor_inertia():
    # eq. (36) by hand: I_m = I_u - m_a a^2/3 - m_b a^2 with Table 2's values, about -0.0015 (docs/specification.md).
    a, m_a, m_b, I_u = 0.385, 0.524, 0.433, 0.0886
    I_m = I_u - a * a * (m_a / 3 + m_b)
    assert -0.0016 < I_m < -0.0014
    with pytest.raises(DeltarodError, match=r"I_u.*negative rotor inertia I_m = -0\.0014"):
        params.from_mapping({"base": "paper-identified", "I_u": I_u})


def test_I_u_large_enough_gives_I_m():
    a, m_a, m_b, I_u = 0.385, 0.524, 0.433, 0.1
    p = params.from_mapping({"base": "paper-identified", "I_u": I_u})
    assert p.I_m == pytest.approx(I_u - a * a * (m_a / 3 + m_b), rel=1e-12)
    assert 0.0099 < p.I_m < 0.0100  # 0.1 - (0.0886 + 0.00147...)
    assert p.I_u == pytest.approx(I_u, rel=1e-14)


def test_I_u_without_base_needs_no_I_m():
    data = full_mapping()
    del data["I_m"]
    data["I_u"] = 0.06
    p = params.from_mapping(data)
    assert p.I_m == pytest.approx(0.06 - 0.385**2 * (0.34 / 3 + 0.22), rel=1e-12)


def test_I_m_and_I_u_both_given():
    with pytest.raises(DeltarodError, match=r"I_m or I_u, not both"):
        params.from_mapping({"base": "paper", "I_m": 0.001, "I_u": 0.1})


@pytest.mark.parametrize("alpha", [[0, 120], [0, 120, 240, 360], "0,120,240", 5.0, []])
def test_alpha_deg_not_three_angles(alpha):
    with pytest.raises(DeltarodError, match=r"alpha_deg must be a list of three angles"):
        params.from_mapping({"base": "paper", "alpha_deg": alpha})


def test_alpha_deg_with_a_non_number():
    with pytest.raises(DeltarodError, match=r"alpha_deg must be a number"):
        params.from_mapping({"base": "paper", "alpha_deg": [0, "x", 240]})


@pytest.mark.parametrize("value", ["heavy", True, None, [0.3]])
def test_value_not_a_number(value):
    with pytest.raises(DeltarodError, match=r"m_a must be a number"):
        params.from_mapping({"base": "paper", "m_a": value})


@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_value_not_finite(value):
    with pytest.raises(DeltarodError, match=r"g must be finite"):
        params.from_mapping({"base": "paper", "g": value})


def test_not_a_mapping():
    with pytest.raises(DeltarodError, match=r"src\.yaml: expected a mapping"):
        params.from_mapping([1, 2, 3], source="src.yaml")


def test_a_short_rod_makes_valid_parameters_and_the_motion_is_checked():
    # Reach is not a property of the parameters: the paper's gate corner (+-0.1525, 0, -0.8) is 0.8145 m from
    # O, beyond this rod's l1 + l2 = 0.81 m, yet the parameter set is valid; the gate's way-points as printed
    # are refused when they meet the robot, naming the first sample beyond the rod and by how much.
    short = params.from_mapping({"base": "paper", "l1": 0.3, "l2": 0.51})
    assert short.l1 + short.l2 == pytest.approx(0.81)
    gate = trajectories.standard("gate")
    with pytest.raises(
        UnreachableError,
        match=r"telescopic rod cannot reach the platform at sample 0 \(t = 0 s\).*"
        r"l1 \+ l2 = 0\.81 m, by 0\.00441 m",
    ) as info:
        kinematics.check_reach(short, gate.p, gate.t)
    assert (info.value.index, info.value.part) == (0, "rod")
    assert info.value.distance == pytest.approx(math.hypot(0.1525, 0.8) - 0.81, rel=1e-12)


def test_replace_validates_again(paper):
    with pytest.raises(DeltarodError, match=r"b must be positive"):
        paper.replace(b=-1.0)


# ---------------------------------------------------------------------------- YAML files
def test_yaml_syntax_error_names_file_and_line(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("base: paper\nm_a: 0.3\nm_b: 0.2: 0.3\ng: 9.8\n")  # the error is on line 3
    with pytest.raises(DeltarodError, match=re.escape(str(f)) + r" line 3: not valid YAML"):
        params.load(f)


def test_yaml_error_in_a_value_names_the_file(tmp_path):
    f = tmp_path / "neg.yaml"
    f.write_text("base: paper\nm_b: -0.2\n")
    with pytest.raises(DeltarodError, match=re.escape(str(f)) + r": m_b must be positive"):
        params.load(f)


def test_yaml_unknown_key_names_the_file(tmp_path):
    f = tmp_path / "unk.yaml"
    f.write_text("base: paper\nlength_a: 0.4\n")
    with pytest.raises(DeltarodError, match=re.escape(str(f)) + r": unknown key\(s\) length_a"):
        params.load(f)


def test_yaml_missing_file(tmp_path):
    with pytest.raises(DeltarodError, match=r"cannot read parameter file .*nothere\.yaml"):
        params.load(tmp_path / "nothere.yaml")


def test_yaml_base_fills_missing_keys(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("base: paper\nm_p: 0.35\n")
    assert params.load(f) == params.preset("paper").replace(m_p=0.35)


def test_yaml_empty_file_reports_missing_keys(tmp_path):
    f = tmp_path / "empty.yaml"
    f.write_text("")
    with pytest.raises(DeltarodError, match=r"missing key\(s\) R, r, a, b.*base"):
        params.load(f)


@pytest.mark.parametrize("name", ["paper", "paper-identified"])
def test_save_load_round_trip_presets(tmp_path, name):
    p = params.preset(name)
    f = tmp_path / f"{name}.yaml"
    params.save(p, f)
    q = params.load(f)
    assert q == p
    assert q.to_dict() == p.to_dict()


def test_save_load_round_trip_is_exact_for_awkward_floats(tmp_path, paper):
    p = paper.replace(m_p=1 / 3, c_d=math.pi / 10, alpha_deg=(0.1, 120 + 1e-13, 240 - 2**-40), g=9.80665)
    f = tmp_path / "odd.yaml"
    params.save(p, f)
    q = params.load(f)
    assert q == p
    assert (q.m_p, q.c_d, q.alpha_deg) == (1 / 3, math.pi / 10, (0.1, 120 + 1e-13, 240 - 2**-40))
    assert sorted(x.name for x in tmp_path.iterdir()) == [".deltarod-output.json", "odd.yaml"]  # no temp file left


def test_saved_file_marks_assumed_values(tmp_path, paper):
    f = tmp_path / "p.yaml"
    params.save(paper, f)
    lines = {ln.split(":")[0]: ln for ln in f.read_text().splitlines() if not ln.startswith("#")}
    assert set(lines) == set(SPEC_PAPER)
    assert "(assumed)" in lines["h"] and "(assumed)" in lines["m_p"]
    assert "(assumed)" not in lines["m_a"]


def test_resolve(tmp_path, paper):
    assert params.resolve("paper") == paper
    assert params.resolve(paper) is paper
    f = tmp_path / "q.yaml"
    params.save(paper.replace(m_p=0.0), f)
    assert params.resolve(str(f)).m_p == 0.0
    with pytest.raises(DeltarodError, match=r"neither a preset .* nor an existing file"):
        params.resolve(str(tmp_path / "missing.yaml"))
