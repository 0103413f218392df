"""URDF text, written by hand: numbers that read back to the same floats, and the elements of a link and a joint.

Shared by the robots' description generators (the Delta's :mod:`deltarod.robots.delta_rod.description`, the
example robots'); each writes its tree with these so that every generated URDF reads the same way.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .output import atomic_dir

#: What :func:`quoteattr` escapes (besides the quote), as ``xml.sax.saxutils.quoteattr`` does.
_ESCAPES = (("&", "&amp;"), ("<", "&lt;"), (">", "&gt;"), ("\n", "&#10;"), ("\r", "&#13;"), ("\t", "&#9;"))


def quoteattr(text: str) -> str:
    """``text`` as a quoted XML attribute value, character for character as ``xml.sax.saxutils.quoteattr`` writes it
    (that module imports urllib.request, http and ssl: 10 ms of every start-up that builds the reference)."""
    for char, entity in _ESCAPES:
        text = text.replace(char, entity)
    if '"' not in text:
        return f'"{text}"'
    return f"'{text}'" if "'" not in text else '"' + text.replace('"', "&quot;") + '"'


def fmt(x: float) -> str:
    """A number as URDF/MJCF text: the shortest repr that reads back to the same float."""
    return repr(float(x))


def fmt_vec(v) -> str:
    """Numbers as space-separated URDF/MJCF text (see :func:`fmt`)."""
    return " ".join(fmt(x) for x in v)


def inertial(mass: float, com, ixx: float, iyy: float, izz: float) -> str:
    """An ``<inertial>`` element: ``mass`` kg at ``com`` (m, in the link frame), principal moments about the
    centre of mass along the link frame's axes (kg·m²)."""
    return (
        f'    <inertial>\n      <origin xyz="{fmt_vec(com)}" rpy="0 0 0"/>\n      <mass value="{fmt(mass)}"/>\n'
        f'      <inertia ixx="{fmt(ixx)}" ixy="0" ixz="0" iyy="{fmt(iyy)}" iyz="0" izz="{fmt(izz)}"/>\n    </inertial>\n'
    )


def visual(shape: str, xyz=(0, 0, 0), rpy=(0, 0, 0), color="grey") -> str:
    """A ``<visual>`` element of ``shape`` (a geometry element's text, :func:`cylinder`, :func:`sphere`)."""
    return (
        f'    <visual>\n      <origin xyz="{fmt_vec(xyz)}" rpy="{fmt_vec(rpy)}"/>\n      <geometry>{shape}</geometry>\n'
        f'      <material name="{color}"/>\n    </visual>\n'
    )


def link(name: str, body: str = "") -> str:
    """A ``<link>`` holding ``body`` (its inertial and visual elements; none: a massless frame)."""
    return f"  <link name={quoteattr(name)}>\n{body}  </link>\n"


def joint(
    name: str, kind: str, parent: str, child: str, xyz=(0, 0, 0), rpy=(0, 0, 0), axis=None, limit=None, dynamics=None
) -> str:
    """A ``<joint>`` of type ``kind``; ``limit`` (lower, upper), ``dynamics`` (viscous damping, dry friction)."""
    out = f'  <joint name={quoteattr(name)} type="{kind}">\n    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
    out += f'    <origin xyz="{fmt_vec(xyz)}" rpy="{fmt_vec(rpy)}"/>\n'
    if axis is not None:
        out += f'    <axis xyz="{fmt_vec(axis)}"/>\n'
    if limit is not None:
        lo, hi = limit
        out += f'    <limit lower="{fmt(lo)}" upper="{fmt(hi)}" effort="1000" velocity="100"/>\n'
    if dynamics is not None:
        out += f'    <dynamics damping="{fmt(dynamics[0])}" friction="{fmt(dynamics[1])}"/>\n'
    return out + "  </joint>\n"


def cylinder(radius: float, length: float) -> str:
    """A cylinder geometry (along its frame's z axis)."""
    return f'<cylinder radius="{fmt(radius)}" length="{fmt(length)}"/>'


def sphere(radius: float) -> str:
    """A sphere geometry."""
    return f'<sphere radius="{fmt(radius)}"/>'


def box(size) -> str:
    """A box geometry of edge lengths ``size`` (3,) m along its frame's axes."""
    return f'<box size="{fmt_vec(size)}"/>'


#: The materials the example robots' URDFs name (grey, blue, orange, dark).
MATERIALS = (
    '  <material name="grey"><color rgba="0.6 0.6 0.65 1"/></material>\n'
    '  <material name="blue"><color rgba="0.2 0.4 0.8 1"/></material>\n'
    '  <material name="orange"><color rgba="0.9 0.5 0.1 1"/></material>\n'
    '  <material name="dark"><color rgba="0.25 0.25 0.25 1"/></material>\n'
)


@dataclass(frozen=True)
class GeneratedFiles:
    """A generated robot's files as text: ``urdf``, ``sidecar`` (the closures file) and ``params`` (the parameter
    file)."""

    urdf: str
    sidecar: str
    params: str

    def write(self, out_dir: str | Path, params_name: str, urdf_name: str, sidecar_name: str) -> tuple[Path, Path, Path]:
        """Write the three files into the output folder ``out_dir``: all three or none
        (:func:`deltarod.core.output.atomic_dir`). Returns their paths (parameters, URDF, sidecar)."""
        out_dir = Path(out_dir)
        with atomic_dir(out_dir) as tmp:
            (tmp / params_name).write_text(self.params)
            (tmp / urdf_name).write_text(self.urdf)
            (tmp / sidecar_name).write_text(self.sidecar)
        return out_dir / params_name, out_dir / urdf_name, out_dir / sidecar_name
