"""The robot's description for MuJoCo: an MJCF generated from the parameters, the same tree as the URDF of
:mod:`deltarod.robots.delta_rod.description`, with the loop closures as MuJoCo equality constraints.

What is the same as the URDF: the tree, the body and joint names, the joint axes and placements, the masses,
centres of mass and inertias (written here again from the specification's formulas, not copied from the URDF, so that
the cross-check of :mod:`deltarod.models.mujoco_reference` also checks the URDF), the rod slide's damping ``c_d``
and the motors' friction (``damping = f_v``, ``frictionloss = f_c``), and the seven 3D point closures, as
``<equality><connect site1 site2/></equality>`` between sites at the closure points (sites, not
``body1/anchor``: MuJoCo takes a body-anchored connect to hold at ``qpos0``, which is not a closed pose).

What MuJoCo forces to differ, and how little it weighs:

* **Positive inertia.** MuJoCo refuses a moving body whose mass or any principal moment is below
  ``mjMINVAL = 1e-15``, and requires ``A + B >= C``. The slender bodies (bars, rods; the upper arm too
  when ``I_m = 0``) have no inertia about their own axis in the specification: they get :data:`AXIAL` = 1e-12 kg·m².
  The massless cross of each universal joint (the body between its two hinges) gets :data:`CROSS_MASS`
  = 1e-14 kg at the joint centre and :data:`CROSS_INERTIA` = 1e-14 kg·m² about each axis (ten times
  MuJoCo's floor; a zero platform or rod mass, allowed by the parameters, would become the same). Measured
  on every standard trajectory and both parameter sets, the axial inertia alone moves the actuator torques
  by at most 1.5e-13 N·m and both floors together by at most 4.8e-13 N·m (the crosses' share scales with
  their mass: 3.9e-11 N·m at 1e-12 kg), far below the 1e-9 N·m at which the two engines are compared (see
  docs/mujoco.md). For an exact comparison the Pinocchio side is given the very same values by
  :func:`floored_inertia` (see :func:`deltarod.models.mujoco_reference.matched_reference`).
* **The platform's free joint is a top-level body.** MuJoCo allows a free joint only in a child of
  ``worldbody``, so the MJCF has two top-level bodies: ``base`` (no joint, welded to the world, as the
  URDF's base link) with the arms, bars and rod under it, and ``platform`` with its free joint
  ``platform_free``. Its qpos is (x, y, z, qw, qx, qy, qz) and its qvel (linear velocity in the world,
  angular velocity in the platform's frame), where Pinocchio has (x, y, z, qx, qy, qz, qw) and both
  velocities in the platform's frame.
* **Pinocchio's MJCF parser** (``pin.buildModelFromMJCF``, Pinocchio 4.1) reads only the first body under
  ``worldbody``: it loads the ``base`` tree (every joint but ``platform_free``) and skips the platform.
  That is a limit of that parser, not of the file; the tests check that what it loads matches the URDF.
  (``pin.buildModelAndConstraintsFromMJCF`` then returns the seven closures with their platform point on the
  world at the origin: unusable. Pinocchio's description of the robot stays the URDF and its sidecar.)

Geometry is visual only (``contype = conaffinity = 0``), and ``inertiafromgeom="false"``: the geoms carry no
mass. Angles are in radians (``<compiler angle="radian">``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...core.errors import UnreachableError
from ...core.files import write_text_atomic
from ...core.params import Params
from ...core.urdf_text import quoteattr
from . import kinematics
from .description import FLANGE, MAX_TURN, MOTOR_4, PLATFORM_ROT_INERTIA, ROTOR, SIDES, TOOL_SPIN, YOKE, fmt, fmt_vec

MJCF_NAME = "deltarod.xml"
#: The weld closing the four-axis robot's rod on its flange (:data:`deltarod.robots.delta_rod.four_axis.WELD`).
WELD = "tool_end"
#: Inertia (kg·m²) given to a slender body about its own axis, where the specification has none (MuJoCo refuses 0).
AXIAL = 1e-12
#: Mass (kg) of the cross of a universal joint, massless in the specification, at the joint centre (MuJoCo refuses 0,
#: and anything up to mjMINVAL = 1e-15; this is ten times that).
CROSS_MASS = 1e-14
#: Principal moments (kg·m²) of the cross of a universal joint.
CROSS_INERTIA = 1e-14


@dataclass(frozen=True)
class Inertial:
    """Mass (kg), centre of mass (m, body frame) and principal moments about it (kg·m², body axes)."""

    mass: float
    com: tuple[float, float, float]
    diag: tuple[float, float, float]


def floored_inertia(mass: float, diag) -> tuple[float, tuple[float, float, float]]:
    """The mass and principal moments MuJoCo is given for a body with ``mass`` and moments ``diag``: a zero
    mass becomes :data:`CROSS_MASS` (and its moments :data:`CROSS_INERTIA`), a zero moment :data:`AXIAL`.

    The one rule used on both sides of the engine comparison (this MJCF and the matched Pinocchio model)."""
    diag = tuple(float(x) for x in diag)
    if mass <= 0.0:
        return CROSS_MASS, tuple(max(x, CROSS_INERTIA) for x in diag)
    return float(mass), tuple(max(x, AXIAL) for x in diag)


def inertials(params: Params, four_axis: bool = False) -> dict[str, Inertial]:
    """Every moving body's inertia from the specification (before :func:`floored_inertia`), by body name; with
    ``four_axis``, the fourth axis's bodies and the tubes' axial inertias too."""
    p = params
    out: dict[str, Inertial] = {}
    ac = p.a / 2 if p.a_c is None else p.a_c  # the arm's centre of mass and inertia about it (default: uniform rod)
    ia = p.m_a * p.a**2 / 12.0 if p.I_ac is None else p.I_ac
    ib = p.m_b * p.b**2 / 12.0
    for i in (1, 2, 3):
        # slender arm along its x; the rotor I_m about y (v_i), and I_m about x and z (as the URDF: never acting,
        # and strictly inside MuJoCo's A + B >= C, which a thin disc's I_m/2 meets only with equality)
        out[f"upper_arm_{i}"] = Inertial(p.m_a, (ac, 0.0, 0.0), (p.I_m, ia + p.I_m, ia + p.I_m))
        for side, _ in SIDES:
            out[f"bar_{i}_{side}_cross"] = Inertial(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
            out[f"bar_{i}_{side}"] = Inertial(p.m_b, (0.0, 0.0, -p.b / 2), (ib, ib, 0.0))
    j = PLATFORM_ROT_INERTIA
    out["platform"] = Inertial(p.m_p, (0.0, 0.0, 0.0), (j, j, j))
    out["rod_cross"] = Inertial(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    i1, i2 = p.m_l1 * p.l1**2 / 12.0, p.m_l2 * p.l2**2 / 12.0
    fa = p.fourth_axis
    out["upper_rod"] = Inertial(p.m_l1, (0.0, 0.0, -p.l1 / 2), (i1, i1, fa.I_l1_ax if four_axis else 0.0))
    out["lower_rod"] = Inertial(p.m_l2, (0.0, 0.0, p.l2 / 2), (i2, i2, fa.I_l2_ax if four_axis else 0.0))
    if four_axis:
        out[ROTOR] = Inertial(0.0, (0.0, 0.0, 0.0), (fa.I_m4,) * 3)
        out["tool_cross"] = Inertial(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        out[YOKE] = Inertial(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        out[FLANGE] = Inertial(0.0, (0.0, 0.0, 0.0), (fa.I_tool,) * 3)
    return out


def closure_sites(params: Params) -> list[tuple[str, str, str]]:
    """(closure name, site on the first body, site on the platform) of the seven point closures, with the
    closure names of :mod:`deltarod.robots.delta_rod.description`."""
    out = [
        (f"bar_{i}_{side}_end", f"closure_bar_{i}_{side}_end_a", f"closure_bar_{i}_{side}_end_b")
        for i in (1, 2, 3)
        for side, _ in SIDES
    ]
    return out + [("rod_end", "closure_rod_end_a", "closure_rod_end_b")]


def _inertial(pad: str, inertial: Inertial) -> str:
    mass, diag = floored_inertia(inertial.mass, inertial.diag)
    return f'{pad}<inertial pos="{fmt_vec(inertial.com)}" mass="{fmt(mass)}" diaginertia="{fmt_vec(diag)}"/>\n'


def _joint(pad: str, name: str, kind: str, axis, lo: float, hi: float, damping: float = 0.0, frictionloss: float = 0.0) -> str:
    extra = (f' damping="{fmt(damping)}"' if damping else "") + (f' frictionloss="{fmt(frictionloss)}"' if frictionloss else "")
    return f'{pad}<joint name={quoteattr(name)} type="{kind}" axis="{fmt_vec(axis)}" range="{fmt(lo)} {fmt(hi)}"{extra}/>\n'


def _capsule(pad: str, a, b, radius: float, rgba: str) -> str:
    return (
        f'{pad}<geom type="capsule" fromto="{fmt_vec(tuple(a) + tuple(b))}" size="{fmt(radius)}" rgba="{rgba}" '
        f'contype="0" conaffinity="0"/>\n'
    )


def _cylinder(pad: str, pos, radius: float, half: float, rgba: str, quat=(1, 0, 0, 0)) -> str:
    return (
        f'{pad}<geom type="cylinder" pos="{fmt_vec(pos)}" quat="{fmt_vec(quat)}" size="{fmt(radius)} {fmt(half)}" '
        f'rgba="{rgba}" contype="0" conaffinity="0"/>\n'
    )


BLUE, GREY, GREEN, DARK, ORANGE = "0.2 0.4 0.8 1", "0.6 0.6 0.65 1", "0.2 0.7 0.3 1", "0.25 0.25 0.25 1", "0.9 0.5 0.1 1"


def _home(params: Params) -> np.ndarray:
    """The platform's position in ``qpos0`` (m): where the arms are horizontal, or, for a robot whose bars are too
    short for that pose (b < R + a - r), at the height of the bars' ends as they hang in ``qpos0``. Only a starting
    pose for viewers: the closures are sites, so nothing assumes that ``qpos0`` is closed."""
    try:
        return kinematics.forward_kinematics(params, np.zeros(3))[0]
    except UnreachableError:
        return np.array([0.0, 0.0, -params.b])


def _quat_z(angle: float) -> tuple[float, float, float, float]:
    """The quaternion (w, x, y, z) of a turn by ``angle`` rad about z."""
    return (math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2))


def build(params: Params, four_axis: bool = False) -> str:
    """The MJCF text of the specification's robot for ``params`` (loads in MuJoCo; see the module docstring); with
    ``four_axis``, the four-axis robot of :mod:`deltarod.robots.delta_rod.four_axis` (motor 4 and its rotor, the tubes'
    spin, the lower universal joint and the flange; its rod closed on the flange by a site ``weld``; four motors in
    ``<actuator>``)."""
    p = params
    inert = inertials(p, four_axis)
    fa = p.fourth_axis
    half_pi = math.pi / 2
    u, v = kinematics.leg_axes(p)
    out = [
        '<?xml version="1.0"?>\n',
        "<!-- Delta robot with telescopic rod (Zhang et al. 2022), generated by deltarod from its parameters: the\n"
        "     URDF's tree, names and inertias, closures as equality constraints. Do not edit by hand. -->\n",
        '<mujoco model="deltarod">\n',
        '  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>\n',
        f'  <option gravity="0 0 {fmt(-p.g)}"/>\n',
        "  <worldbody>\n",
        '    <body name="base">\n',
        '      <inertial pos="0 0 0" mass="0" diaginertia="0 0 0"/>\n',
        _cylinder("      ", (0, 0, 0.005), p.R + 0.04, 0.005, DARK),
    ]
    for i, alpha in enumerate(p.alpha, start=1):
        arm = f"upper_arm_{i}"
        A = p.R * u[i - 1]
        quat = (math.cos(alpha / 2), 0.0, 0.0, math.sin(alpha / 2))  # the arm frame: x radial, y = v_i
        out.append(f'      <body name="{arm}" pos="{fmt_vec(A)}" quat="{fmt_vec(quat)}">\n')
        pad = "        "
        out.append(_joint(pad, f"motor_{i}", "hinge", (0, 1, 0), -math.pi, math.pi, p.f_v, p.f_c))
        out.append(_inertial(pad, inert[arm]))
        out.append(_capsule(pad, (0, 0, 0), (p.a, 0, 0), 0.012, BLUE))
        out.append(_cylinder(pad, (0, 0, 0), 0.03, 0.025, DARK, (math.cos(half_pi / 2), math.sin(half_pi / 2), 0, 0)))
        for side, s in SIDES:
            bar = f"bar_{i}_{side}"
            out.append(f'{pad}<body name="{bar}_cross" pos="{fmt_vec((p.a, s * p.h, 0.0))}">\n')
            out.append(_joint(pad + "  ", f"{bar}_swing", "hinge", (0, 1, 0), -math.pi, math.pi))
            out.append(_inertial(pad + "  ", inert[f"{bar}_cross"]))
            out.append(f'{pad}  <body name="{bar}">\n')
            q = pad + "    "
            out.append(_joint(q, f"{bar}_tilt", "hinge", (1, 0, 0), -half_pi, half_pi))
            out.append(_inertial(q, inert[bar]))
            out.append(_capsule(q, (0, 0, 0), (0, 0, -p.b), 0.006, GREY))
            out.append(f'{q}<site name="closure_{bar}_end_a" pos="{fmt_vec((0.0, 0.0, -p.b))}" size="0.012" rgba="{ORANGE}"/>\n')
            out.append(f"{pad}  </body>\n{pad}</body>\n")
        out.append("      </body>\n")
    # telescopic rod: universal joint at O, upper rod along -z from O, lower rod sliding out of it (q = l)
    if four_axis:  # on motor 4's shaft
        out.append(f'      <body name="{ROTOR}">\n')
        out.append(_joint("      ", MOTOR_4, "hinge", (0, 0, 1), -MAX_TURN, MAX_TURN, fa.f_v4, fa.f_c4))
        out.append(_inertial("      ", inert[ROTOR]))
        out.append(_cylinder("      ", (0, 0, 0.03), 0.022, 0.015, DARK))
    out.append('      <body name="rod_cross">\n')
    out.append(_joint("        ", "rod_swing", "hinge", (0, 1, 0), -half_pi, half_pi))
    out.append(_inertial("        ", inert["rod_cross"]))
    out.append('        <body name="upper_rod">\n')
    out.append(_joint("          ", "rod_tilt", "hinge", (1, 0, 0), -half_pi, half_pi))
    out.append(_inertial("          ", inert["upper_rod"]))
    out.append(_capsule("          ", (0, 0, 0), (0, 0, -p.l1), 0.015, DARK))
    out.append('          <body name="lower_rod">\n')
    out.append(_joint("            ", "rod_slide", "slide", (0, 0, -1), max(p.l1, p.l2), p.l1 + p.l2, p.c_d))
    out.append(_inertial("            ", inert["lower_rod"]))
    out.append(_capsule("            ", (0, 0, 0), (0, 0, p.l2), 0.009, GREY))
    if four_axis:  # the lower universal joint, its first axis turned by the yoke phase; the weld's site on its yoke
        out.append(f'            <body name="tool_cross" quat="{fmt_vec(_quat_z(fa.phase))}">\n')
        out.append(_joint("              ", "tool_tilt", "hinge", (1, 0, 0), -half_pi, half_pi))
        out.append(_inertial("              ", inert["tool_cross"]))
        out.append(f'              <body name="{YOKE}">\n')
        out.append(_joint("                ", "tool_swing", "hinge", (0, 1, 0), -half_pi, half_pi))
        out.append(_inertial("                ", inert[YOKE]))
        out.append(f'                <site name="closure_{WELD}_a" quat="{fmt_vec(_quat_z(-fa.phase))}" size="0.01"/>\n')
        out.append("              </body>\n            </body>\n")
    else:
        out.append('            <site name="closure_rod_end_a" pos="0 0 0" size="0.012"/>\n')
    out.append("          </body>\n        </body>\n      </body>\n")
    out.append("      </body>\n    </body>\n" if four_axis else "    </body>\n")
    # platform: a point mass at P, free (a free joint must be a top-level body in MuJoCo), held by the closures
    out.append(f'    <body name="platform" pos="{fmt_vec(_home(p))}">\n')
    out.append('      <freejoint name="platform_free"/>\n')
    out.append(_inertial("      ", inert["platform"]))
    out.append(_cylinder("      ", (0, 0, 0), p.r + 0.015, 0.006, GREEN))
    for i in (1, 2, 3):
        for side, s in SIDES:
            pt = p.r * u[i - 1] + s * p.h * v[i - 1]
            out.append(f'      <site name="closure_bar_{i}_{side}_end_b" pos="{fmt_vec(pt)}" size="0.012" rgba="{ORANGE}"/>\n')
    if four_axis:  # the flange turning about z on the platform
        out.append(f'      <body name="{FLANGE}">\n')
        out.append(_joint("        ", TOOL_SPIN, "hinge", (0, 0, 1), -MAX_TURN, MAX_TURN))
        out.append(_inertial("        ", inert[FLANGE]))
        out.append(_cylinder("        ", (0, 0, -0.011), 0.03, 0.005, ORANGE))
        out.append(f'        <site name="closure_{WELD}_b" size="0.01"/>\n')
        out.append("      </body>\n")
    else:
        out.append('      <site name="closure_rod_end_b" pos="0 0 0" size="0.012"/>\n')
    out.append("    </body>\n  </worldbody>\n  <equality>\n")
    for name, s1, s2 in closure_sites(p):
        if not (four_axis and name == "rod_end"):
            out.append(f'    <connect name="{name}" site1="{s1}" site2="{s2}"/>\n')
    if four_axis:
        out.append(f'    <weld name="{WELD}" site1="closure_{WELD}_a" site2="closure_{WELD}_b"/>\n')
    out.append("  </equality>\n")
    if four_axis:
        out.append("  <actuator>\n")
        out += [f'    <motor name="{j}" joint="{j}"/>\n' for j in ("motor_1", "motor_2", "motor_3", MOTOR_4)]
        out.append("  </actuator>\n")
    out.append("</mujoco>\n")
    return "".join(out)


def write(params: Params, path: str | Path) -> Path:
    """Write the MJCF of ``params`` to ``path`` (atomically) and return the path."""
    path = Path(path)
    write_text_atomic(path, build(params))
    return path
