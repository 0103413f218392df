"""The robot's reachable workspace, and where the standard trajectories are placed in it (docs/workspace.md).

**Reach.** A platform position P is reachable when every leg reaches it and the telescopic rod can follow it
(:func:`deltarod.robots.delta_rod.kinematics.clearance`: the signed distance, m, to the boundary of that set; the legs are
singular on it). The *axial reach* is the part of the robot's axis x = y = 0 inside it: on the axis every
leg sees its platform joint at ``rho = sqrt((R - r)² + z²)`` from its motor in its own plane, so it reaches
when ``|a - b| <= rho <= a + b``, and the rod when ``max(l1, l2) <= |z| <= l1 + l2``.

**Placement.** ``gate``, ``line`` and ``line-axis`` are the paper's way-points, for the paper's robot: their
*placement centre* is the point (0, 0, -0.8) m (the gate's base line and the lines' height, on the axis).
For a robot, each keeps its shape and timing and is moved so that the centre goes to (0, 0, z_c), and
scaled by k about it (every way-point ``w -> w + (0, 0, z_c + 0.8) + (k - 1) (w - (0, 0, -0.8))``):

* ``z_c``: the paper's -0.8 m lies the fraction ``f = (top_P + 0.8) / (top_P - bottom_P)`` of the way down
  the paper robot's axial reach (from ``top_P = -0.6`` to ``bottom_P = -1.123`` m: its rod's limits); z_c is
  the same fraction of this robot's: ``z_c = top - f (top - bottom)``.
* ``k``: 1 (the paper's size: the gate is the industry's 25 x 305 x 25 mm pick-and-place cycle) if every
  sample then stays at least :data:`CLEARANCE_FRACTION` of the axial reach's length inside the workspace;
  otherwise the largest multiple of :data:`SCALE_STEP` below 1 that does.

The centre height is computed as ``-0.8 + [(top - top_P) - f ((top - bottom) - (top_P - bottom_P))]``, the
same number written so that a robot with the paper's geometry gets exactly 0 in the bracket, and with k = 1
its way-points are the paper's to the bit. Either value may be given instead (``centre_z``, ``scale``); the
placed motion is always checked against the robot (an unreachable sample raises, naming it).

**A trajectory argument.** :func:`resolve` turns what a user names (a standard trajectory, ``static:X,Y,Z`` or a
trajectory CSV file) into a :class:`~deltarod.core.trajectories.Trajectory`, placed in and checked against a robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...core import files
from ...core.errors import DeltarodError, UnreachableError, shown
from ...core.params import Params, preset
from ...core.trajectories import (
    RATE_HZ,
    STANDARD_NAMES,
    STANDARD_SAMPLES,
    STANDARD_WAYPOINTS,
    Trajectory,
    from_segments,
    standard,
)
from . import kinematics

#: Height of the paper's way-points, m: the placement centre of every standard trajectory is (0, 0, this).
PAPER_HEIGHT = -0.8
#: The clearance (m) a placed standard trajectory keeps from the workspace's boundary, as a fraction of the
#: length of the robot's axial reach (0.0523 m for the paper's robot, whose gate keeps 0.175 m).
CLEARANCE_FRACTION = 0.1
#: Scales tried, when the paper's size does not fit: 0.99, 0.98, ..., 0.01.
SCALE_STEP = 0.01


# ============================================================================================ axial reach
@dataclass(frozen=True)
class AxialReach:
    """The part of the axis x = y = 0 the robot reaches: z from ``top`` down to ``bottom`` (m, both < 0), with
    what sets each end (``"legs"`` or ``"rod"``), and the legs' and the rod's own ranges of |z| (m)."""

    top: float
    bottom: float
    top_by: str
    bottom_by: str
    legs: tuple[float, float]
    rod: tuple[float, float]

    @property
    def length(self) -> float:
        return self.top - self.bottom


def axial_reach(params: Params) -> AxialReach:
    """The robot's reach along its axis (closed form, see the module). Raises when it reaches no point of it."""
    p = params
    off2 = (p.R - p.r) ** 2
    legs_lo = math.sqrt(max(0.0, (p.a - p.b) ** 2 - off2))
    legs_hi = math.sqrt((p.a + p.b) ** 2 - off2) if (p.a + p.b) ** 2 > off2 else -math.inf
    rod_lo, rod_hi = kinematics.rod_limits(p)
    lo, hi = max(legs_lo, rod_lo), min(legs_hi, rod_hi)
    if not lo < hi:
        raise DeltarodError(
            f"this robot reaches no point of its axis: its legs reach |z| from {legs_lo:.4g} to {legs_hi:.4g} m there, "
            f"its rod from max(l1, l2) = {rod_lo:.4g} to l1 + l2 = {rod_hi:.4g} m; a standard trajectory cannot be "
            "placed by the rule (give its centre height and scale, or use a trajectory file)"
        )
    return AxialReach(
        -lo,
        -hi,
        "legs" if legs_lo > rod_lo else "rod",
        "legs" if legs_hi < rod_hi else "rod",
        (legs_lo, legs_hi),
        (rod_lo, rod_hi),
    )


_PAPER_AXIS = axial_reach(preset("paper"))
#: Where the paper's way-points sit in the paper robot's axial reach: the fraction of the way down.
PAPER_FRACTION = (_PAPER_AXIS.top - PAPER_HEIGHT) / _PAPER_AXIS.length


def _rule_dz(axis: AxialReach) -> float:
    """The rule's centre height less -0.8 (m): exactly 0 for the paper robot's axial reach (see the module)."""
    P = _PAPER_AXIS
    return (axis.top - P.top) - PAPER_FRACTION * (axis.length - P.length)


def centre_height(params: Params) -> float:
    """The rule's height (m) of the standard trajectories' placement centre for this robot (-0.8 for the paper's)."""
    return PAPER_HEIGHT + _rule_dz(axial_reach(params))


# ============================================================================================ placement
@dataclass(frozen=True)
class Placement:
    """Where a standard trajectory was put for a robot, and why.

    ``centre_z``: the height (m) of its placement centre (the paper's (0, 0, -0.8)); ``scale``: the factor
    about it; ``clearance``: the smallest distance (m) of its samples to the workspace's boundary;
    ``required``: the clearance the rule asks (m); ``height_rule``: ``"proportional"`` or ``"given"``;
    ``scale_rule``: ``"fits"`` (1 fits), ``"reduced"`` (1 did not; the largest that fits), ``"given"``;
    ``reason``: all of it in words; ``waypoints``: the placed way-points (m)."""

    trajectory: str
    centre_z: float
    scale: float
    clearance: float
    required: float
    height_rule: str
    scale_rule: str
    reason: str
    waypoints: tuple[tuple[float, float, float], ...] = field(default=())

    @property
    def is_paper(self) -> bool:
        """True when the way-points are the paper's, unchanged."""
        return self.waypoints == STANDARD_WAYPOINTS[self.trajectory]

    def to_dict(self) -> dict:
        return {
            "trajectory": self.trajectory,
            "centre_z": self.centre_z,
            "scale": self.scale,
            "clearance": self.clearance,
            "required_clearance": self.required,
            "height_rule": self.height_rule,
            "scale_rule": self.scale_rule,
            "paper_waypoints": self.is_paper,
            "reason": self.reason,
            "waypoints": [list(w) for w in self.waypoints],
        }


def _waypoints(name: str, dz: float, k: float) -> tuple[tuple[float, float, float], ...]:
    paper = STANDARD_WAYPOINTS[name]
    if dz == 0.0 and k == 1.0:
        return paper  # the identity, exactly
    return tuple((k * x, k * y, z + dz + (k - 1.0) * (z - PAPER_HEIGHT)) for x, y, z in paper)


def _motion(name: str, dz: float, k: float) -> Trajectory:
    return from_segments(name, _waypoints(name, dz, k), [n / RATE_HZ for n in STANDARD_SAMPLES[name]])


def _finite(value, what: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or (positive and not value > 0):
        raise DeltarodError(f"{what} must be a {'positive ' if positive else ''}finite number, got {value!r}")
    return float(value)


def place(name: str, params: Params, centre_z: float | None = None, scale: float | None = None) -> Trajectory:
    """The standard trajectory ``name`` placed in ``params``' workspace (see the module); ``centre_z`` (m) and
    ``scale`` replace the rule's values when given. The result carries its :class:`Placement` (``.placement``).

    Raises :class:`~deltarod.core.errors.UnreachableError` when the placed motion leaves the workspace (naming the
    sample), :class:`~deltarod.core.errors.DeltarodError` when the rule finds no scale that fits."""
    if name not in STANDARD_NAMES:
        raise DeltarodError(f"only a standard trajectory ({', '.join(STANDARD_NAMES)}) is placed, not {name!r}")
    if centre_z is not None:
        centre_z = _finite(centre_z, "the placement centre's height")
        if not centre_z < 0:
            raise DeltarodError(f"the placement centre's height must be below the base (z < 0), got {centre_z!r} m")
    if scale is not None:
        scale = _finite(scale, "the trajectory's scale", positive=True)
    axis = axial_reach(params) if centre_z is None or scale is None else None
    P = _PAPER_AXIS
    if centre_z is None:
        assert axis is not None  # computed just above whenever the height is the rule's
        dz = _rule_dz(axis)
        height_rule = "proportional"
        why_z = (
            f"the paper's z = {PAPER_HEIGHT:g} m lies {100 * PAPER_FRACTION:.1f} % of the way down the paper robot's "
            f"reach along its axis (z from {P.top:.4g} to {P.bottom:.4g} m); the same fraction of this robot's "
            f"(z from {axis.top:.4g} m, set by its {axis.top_by}, to {axis.bottom:.4g} m, set by its {axis.bottom_by}) "
            f"is z = {PAPER_HEIGHT + dz:.4g} m"
        )
    else:
        dz = centre_z - PAPER_HEIGHT
        height_rule = "given"
        why_z = f"centre height z = {centre_z:.6g} m as given"
    required = CLEARANCE_FRACTION * axis.length if axis is not None else 0.0
    if scale is None:
        tr = _motion(name, dz, 1.0)
        c1 = float(kinematics.clearance(params, tr.p).min())
        k, scale_rule = 1.0, "fits"
        if not c1 >= required:
            scale_rule = "reduced"
            for j in range(1, round(1.0 / SCALE_STEP)):
                k = round(1.0 - j * SCALE_STEP, 10)
                tr = _motion(name, dz, k)
                if float(kinematics.clearance(params, tr.p).min()) >= required:
                    break
            else:
                raise DeltarodError(
                    f"the standard trajectory {name!r} does not fit this robot's workspace at z = {PAPER_HEIGHT + dz:.4g} m "
                    f"with a clearance of {required:.3g} m even at scale {SCALE_STEP:g}; give its centre height and scale, "
                    "or use a trajectory file"
                )
        what = f"{100 * CLEARANCE_FRACTION:g} % of its axial reach"
        why_k = (
            f"scale 1 (the paper's size): every sample keeps at least {required:.3g} m ({what}) from the workspace's boundary"
            if scale_rule == "fits"
            else f"scale {k:g}: at the paper's size a sample comes within {max(c1, 0.0):.3g} m of the workspace's boundary "
            f"(or leaves it), less than the {required:.3g} m ({what}) the rule keeps; {k:g} is the largest scale in "
            f"steps of {SCALE_STEP:g} that keeps it"
        )
    else:
        k, scale_rule = scale, "given"
        tr = _motion(name, dz, k)
        why_k = f"scale {k:g} as given"
    kinematics.check_reach(params, tr.p, tr.t)
    clear = float(kinematics.clearance(params, tr.p).min())
    wp = _waypoints(name, dz, k)
    same = " — the paper's own way-points" if wp == STANDARD_WAYPOINTS[name] else ""
    reason = (
        f"{name} placed with its centre (the paper's (0, 0, {PAPER_HEIGHT:g}) m) at (0, 0, {PAPER_HEIGHT + dz:.6g}) m, "
        f"scale {k:g}{same}: {why_z}; {why_k}. Smallest clearance along it: {clear:.3g} m."
    )
    placement = Placement(name, PAPER_HEIGHT + dz, k, clear, required, height_rule, scale_rule, reason, wp)
    return Trajectory(tr.t, tr.p, tr.v, tr.a, name=name, segments=tr.segments, placement=placement)


def resolve(spec: str, params: Params | None = None, centre_z: float | None = None, scale: float | None = None) -> Trajectory:
    """A standard trajectory name, ``static:X,Y,Z``, or the path of a trajectory CSV file.

    With ``params`` (a :class:`~deltarod.core.params.Params`), a standard trajectory is placed in that robot's
    workspace (:func:`place`; ``centre_z`` m and ``scale`` replace the rule's values), and
    any trajectory is checked against the robot (an unreachable sample raises, naming it). Without, the
    paper's way-points are returned as they are. A static pose or a file is used as it is: placing one is an
    error."""
    placing = centre_z is not None or scale is not None
    if spec in STANDARD_NAMES and params is not None:
        return place(spec, params, centre_z, scale)
    if placing:
        if spec in STANDARD_NAMES:
            raise DeltarodError(f"placing trajectory {spec!r} (centre height, scale) needs the robot's parameters")
        raise DeltarodError(
            f"trajectory {spec!r}: only a standard trajectory ({', '.join(STANDARD_NAMES)}) is placed "
            "with a centre height or scale; a static pose or a file is used as it is"
        )
    if spec in STANDARD_NAMES or spec.startswith("static:"):
        return _checked(standard(spec), params)
    path = Path(spec)
    if not files.exists(path):
        raise DeltarodError(
            f"trajectory {shown(spec)}: not a standard trajectory ({', '.join(STANDARD_NAMES)}, static:X,Y,Z) "
            "nor an existing file"
        )
    traj = files.read_trajectory(path)
    try:
        return _checked(traj, params)
    except UnreachableError as exc:  # name the file and the sample's line (blank and comment lines skipped)
        raise UnreachableError(
            f"{path} line {traj.line(exc.index)}: {exc}", exc.index, exc.time, exc.leg, exc.distance, exc.part, exc.why
        ) from None


def _checked(traj: Trajectory, params: Params | None) -> Trajectory:
    if params is not None:
        kinematics.check_reach(params, traj.p, traj.t)
    return traj


# ============================================================================================ the workspace
#: Directions (around the axis) and radial steps of the horizontal scans.
ANGLES = 360
STEPS = 400


def _ring(params: Params, z: float, radii: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Clearance (A, S) m on the circles of ``radii`` (S,) at height z, in directions ``angles`` (A,) rad."""
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    pts = np.stack(np.broadcast_arrays(c * radii, s * radii, np.full((1, radii.size), z)), axis=-1)
    return kinematics.clearance(params, pts.reshape(-1, 3)).reshape(angles.size, radii.size)


def disc_radius(params: Params, z: float, angles: int = ANGLES, steps: int = STEPS) -> tuple[float, str]:
    """The largest horizontal disc centred on the axis at height ``z`` (m) whose every point is reachable: its
    radius (m; 0 when the axis point itself is not) and what bounds it (``"leg i"`` or ``"rod"``).

    Scanned outward in ``angles`` directions with ``steps`` steps up to l1 + l2, the first crossing refined
    by bisection (the radius is the smallest over the directions: to about 1e-4 of it at 1 degree apart)."""
    lmax = kinematics.rod_limits(params)[1]
    ang = np.linspace(0.0, 2 * math.pi, angles, endpoint=False)
    radii = np.linspace(0.0, lmax, steps + 1)
    c = _ring(params, z, radii, ang)
    if not c[0, 0] >= 0:
        return 0.0, _bound(params, np.array([[0.0, 0.0, z]]))
    bad = ~(c >= 0)
    first = np.where(bad.any(axis=1), np.argmax(bad, axis=1), steps + 1)
    lo = radii[np.clip(first - 1, 0, steps)]
    hi = np.where(first <= steps, radii[np.clip(first, 0, steps)], lmax)
    cs, sn = np.cos(ang), np.sin(ang)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        ok = kinematics.clearance(params, np.column_stack([cs * mid, sn * mid, np.full_like(mid, z)])) >= 0
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    j = int(np.argmin(lo))
    edge = np.array([[cs[j] * hi[j], sn[j] * hi[j], z]])
    return float(lo[j]), _bound(params, edge)


def _bound(params: Params, p: np.ndarray) -> str:
    legs, rod = kinematics.leg_clearance(params, p)[0], float(kinematics.rod_clearance(params, p)[0])
    return "rod" if rod <= legs.min() else f"leg {int(np.argmin(legs)) + 1}"


def z_range(params: Params, angles: int = 72, steps: int = 200, planes: int = 100) -> tuple[float, float]:
    """Highest and lowest z (m) of any reachable point below the base (each horizontal plane scanned in ``angles``
    directions, ``steps`` radial steps; ``planes`` planes, then bisection): to about (l1 + l2) / ``steps``² m."""
    lmax = kinematics.rod_limits(params)[1]
    ang = np.linspace(0.0, 2 * math.pi, angles, endpoint=False)
    radii = np.linspace(0.0, lmax, steps + 1)
    any_at = lambda z: bool((_ring(params, z, radii, ang) >= 0).any())  # noqa: E731
    zs = np.linspace(-lmax, 0.0, planes + 1)[:-1]
    hit = np.array([any_at(z) for z in zs])
    if not hit.any():
        raise DeltarodError("this robot reaches no platform position below its base")
    i, j = int(np.argmax(hit)), int(len(hit) - 1 - np.argmax(hit[::-1]))

    def edge(inside: float, outside: float) -> float:
        for _ in range(25):
            mid = 0.5 * (inside + outside)
            inside, outside = (mid, outside) if any_at(mid) else (inside, mid)
        return inside

    top = edge(zs[j], zs[j + 1] if j + 1 < len(zs) else 0.0)
    bottom = edge(zs[i], zs[i - 1]) if i > 0 else zs[0]
    return float(top), float(bottom)


@dataclass(frozen=True)
class Workspace:
    """What :func:`analyse` finds: the axial reach, the z range of the whole workspace (m), the rod's limits
    (m), the largest disc at each height (``heights`` (M,) m, ``radii`` (M,) m, ``bounds`` what sets each), and
    the standard trajectories placed (name to :class:`Placement`, or to the reason none could be)."""

    params_name: str
    axis: AxialReach
    top: float
    bottom: float
    rod: tuple[float, float]
    heights: np.ndarray
    radii: np.ndarray
    bounds: tuple[str, ...]
    placements: dict

    def to_dict(self) -> dict:
        return {
            "schema": "deltarod-workspace/1",
            "params": self.params_name,
            "z_range": {"top": self.top, "bottom": self.bottom},
            "axis": {
                "top": self.axis.top,
                "bottom": self.axis.bottom,
                "top_set_by": self.axis.top_by,
                "bottom_set_by": self.axis.bottom_by,
                "legs_abs_z": list(self.axis.legs),
                "rod_abs_z": list(self.axis.rod),
            },
            "rod": {"min_length": self.rod[0], "max_length": self.rod[1]},
            "discs": [{"z": float(z), "radius": float(r), "set_by": b} for z, r, b in zip(self.heights, self.radii, self.bounds)],
            "placements": {k: (v.to_dict() if isinstance(v, Placement) else {"error": v}) for k, v in self.placements.items()},
        }


def analyse(params: Params, params_name: str = "", rows: int = 11) -> Workspace:
    """The workspace of ``params``: z range, axial reach, rod limits, the largest disc at ``rows`` heights
    evenly spaced over the axial reach (above and below it the axis point is out of reach: no disc) and at each
    placement height, and the standard trajectories placed."""
    axis = axial_reach(params)
    top, bottom = z_range(params)
    placements: dict = {}
    for name in STANDARD_NAMES:
        try:
            placements[name] = place(name, params).placement
        except DeltarodError as exc:
            placements[name] = str(exc)
    zs = set(np.linspace(axis.top, axis.bottom, rows).tolist())
    zs |= {pl.centre_z for pl in placements.values() if isinstance(pl, Placement)}
    heights = np.array(sorted(zs, reverse=True))
    discs = [disc_radius(params, float(z)) for z in heights]
    return Workspace(
        params_name,
        axis,
        top,
        bottom,
        kinematics.rod_limits(params),
        heights,
        np.array([d[0] for d in discs]),
        tuple(d[1] for d in discs),
        placements,
    )


def _m(x: float) -> str:
    return f"{round(x, 4) + 0.0:.4f}"  # no "-0.0000"


def table(ws: Workspace) -> str:
    """The workspace as Markdown: the ranges, the disc at each height, the placements."""
    lo, hi = ws.rod
    a = ws.axis
    lines = [
        f"# Workspace of `{ws.params_name}`" if ws.params_name else "# Workspace",
        "",
        "| quantity | value |",
        "|---|---|",
        f"| z range of the workspace (below the base) | {_m(ws.top)} to {_m(ws.bottom)} m |",
        f"| reach along the axis (x = y = 0) | z from {_m(a.top)} m (set by the {a.top_by}) "
        f"to {_m(a.bottom)} m (set by the {a.bottom_by}) |",
        f"| legs alone, on the axis | \\|z\\| from {_m(a.legs[0])} to {_m(a.legs[1])} m |",
        f"| the rod's limits | max(l1, l2) = {_m(lo)} m <= \\|P\\| <= l1 + l2 = {_m(hi)} m "
        "(the outer tube may not pass the platform, the inner may not leave the outer) |",
        "",
        "## The largest horizontal disc reachable at each height",
        "",
        "Centred on the axis, every point of it reachable; over the reach along the axis (above and below it the "
        "axis point itself is out of reach: no disc).",
        "",
        "| z (m) | disc radius (m) | set by |",
        "|---|---|---|",
    ]
    placed = {round(pl.centre_z, 12) for pl in ws.placements.values() if isinstance(pl, Placement)}
    for z, r, b in zip(ws.heights, ws.radii, ws.bounds):
        mark = " (a placement height)" if round(float(z), 12) in placed else ""
        lines.append(f"| {_m(z)}{mark} | {_m(r)} | {b} |")
    lines += [
        "",
        "## Where the standard trajectories are placed",
        "",
        "| trajectory | centre z (m) | scale | clearance (m) | height | scale rule |",
        "|---|---|---|---|---|---|",
    ]
    why = []
    for name, pl in ws.placements.items():
        if isinstance(pl, Placement):
            lines.append(
                f"| {name} | {pl.centre_z:.6g} | {pl.scale:g} | {pl.clearance:.3g} | {pl.height_rule} | {pl.scale_rule} |"
            )
            why.append(f"- {pl.reason}")
        else:
            lines.append(f"| {name} | — | — | — | not placed | |")
            why.append(f"- {name}: {pl}")
    return "\n".join(lines + [""] + why) + "\n"
