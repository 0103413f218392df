"""3D view of the robot in meshcat: a live viewer that plays a trajectory, or a self-contained HTML page.

What is seen is what is computed: the scene is built from the URDF's ``<visual>`` elements through
Pinocchio's geometry model (``pin.buildGeomFromUrdfString(..., VISUAL)``), and every pose is Pinocchio's
forward kinematics of the reference's closed-loop configurations ``q`` (the same ``q`` the torques come
from). Scene tree, under meshcat's root ``/meshcat``::

    deltarod/robot/<link>                 one node per URDF link with a visual; its transform is the
                                          link frame in the world (``oMf``), animated
    deltarod/robot/<link>/<geometry>      the geometry's fixed placement in the link frame
    deltarod/closures/<closure>_a|_b      small spheres at both points of each loop closure (bar end /
                                          rod end: magenta; platform point: translucent cyan)
    deltarod/path                         the platform's path (yellow line)
    deltarod/rod_force                    optional arrow: the rod's force on the platform

Frames. Frame k shows the sample nearest to ``t0 + k * speed / fps``, k = 0 .. ceil(T fps / speed); the
time of the last frame is clamped to T, so the last frame always shows the last sample. The animation
plays at ``fps`` frames per second, i.e. ``speed`` times real time (see :func:`frame_indices`).

Torque colours. Each upper arm (all visuals of the link moved by a motor) is coloured by its torque on the
``coolwarm`` colormap over the symmetric range ``[-tau_max, +tau_max]`` (blue: -tau_max, light grey: 0,
red: +tau_max), ``tau_max`` being, unless given, the largest ``|tau|`` of the three legs over all samples.
Colours are quantised to :data:`COLOR_LEVELS` levels (steps of tau_max / 16): the animation switches
between pre-coloured copies of the arm (a visibility track), which works whatever the order in which the
page replays its commands.

Rod force. An arrow from the platform centre along F, of length ``|F| * force_scale`` (m, default
:data:`FORCE_SCALE` m/N); the head is 4 cm long (shorter, and thinner, for small forces).

Servers. meshcat's own server binds its HTTP port on every interface (tornado's ``listen(port)`` with no
address), whatever URL it prints. :class:`Server` therefore starts meshcat's ``ZMQWebSocketBridge`` in a
child process (:mod:`deltarod.viz.meshcat_bridge`) with both its ZeroMQ and its HTTP sockets bound to 127.0.0.1 only (and checks the URLs, and
with psutil the listening sockets, before use); the child is stopped (and reaped) when the server is
closed, and it dies with its parent (Linux ``PR_SET_PDEATHSIG``). The same child also fixes meshcat's
"wait for a browser" reply, which otherwise leaves the server deaf to the next request.
Nothing here keeps global state.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import io
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence
from urllib.parse import urlparse

import matplotlib
import meshcat
import meshcat.geometry as mg
import meshcat.transformations as tf
import numpy as np
import pinocchio as pin
import zmq
from meshcat.animation import Animation

from ..core import limits, optional
from ..core.errors import DeltarodError, shown
from ..core.files import write_text_atomic
from ..core.signals import raising
from ..models import paper_model, reference

#: Host every server of this module binds to. Not configurable on purpose.
HOST = "127.0.0.1"
DEFAULT_FPS = 60.0
#: Memory a frame takes while the page is built, bytes (measured: 30 kB; 4 kB in the written page).
FRAME_BYTES = 30_000.0
#: Number of torque colour levels (odd, so that zero torque has its own level).
COLOR_LEVELS = 33
COLORMAP = "coolwarm"
#: Length of the rod-force arrow per newton, m/N.
FORCE_SCALE = 0.02
ARROW_HEAD = 0.04
PREFIX = "deltarod"
COLOR_BY = ("none", "reference", "paper", "difference")

#: The meshcat server's program (a child process, run by its path: it imports meshcat only). argv: host, parent pid.
BRIDGE = Path(__file__).resolve().with_name("meshcat_bridge.py")


# ---------------------------------------------------------------------------------------------- scene
@dataclass(frozen=True)
class Visual:
    """One visual element: ``kind`` (cylinder along the link's local z, sphere or box), ``size`` (cylinder:
    length, radius; sphere: radius; box: lengths), ``local`` (4, 4) its placement in the link frame, ``rgba``."""

    name: str
    link: str
    kind: str
    size: tuple[float, ...]
    local: np.ndarray
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class Scene:
    """What is drawn: the model, its links with visuals (and their frame ids), the visuals, the closure
    point frames (name, frame of point a, frame of point b), and the three motor-driven links (legs 1-3)."""

    model: pin.Model
    links: tuple[str, ...]
    link_frames: tuple[int, ...]
    visuals: tuple[Visual, ...]
    closures: tuple[tuple[str, int, int], ...]
    arms: tuple[str, ...]

    def node(self, link: str) -> str:
        """The meshcat path (relative to the visualizer) of a link's node."""
        return f"{PREFIX}/robot/{link}"


def scene_from_urdf(model: pin.Model, urdf: str, closures: Sequence[tuple[str, int, int]] = (),
                    actuated: Sequence[str] = ()) -> Scene:
    """The scene of a URDF (string) whose tree is ``model``; ``closures`` as (name, frame a, frame b),
    ``actuated`` the joints whose child links are coloured by torque."""
    try:
        gm = pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.VISUAL)
    except (ValueError, RuntimeError) as exc:
        raise DeltarodError(f"URDF visuals could not be loaded by Pinocchio: {exc}") from None
    visuals, links, frames = [], [], []
    for g in gm.geometryObjects:
        frame = model.frames[g.parentFrame]
        geom = g.geometry
        kind = type(geom).__name__
        if kind == "Cylinder":
            shape, size = "cylinder", (2.0 * float(geom.halfLength), float(geom.radius))
        elif kind == "Sphere":
            shape, size = "sphere", (float(geom.radius),)
        elif kind == "Box":
            shape, size = "box", tuple(float(x) for x in 2.0 * np.asarray(geom.halfSide))
        else:
            raise DeltarodError(f"visual {g.name!r} of link {frame.name!r}: geometry {kind} is not supported "
                                "(cylinders, spheres and boxes are)")
        local = (frame.placement.inverse() * g.placement).homogeneous
        rgba = tuple(float(x) for x in g.meshColor)
        visuals.append(Visual(g.name, frame.name, shape, size, local, rgba))  # type: ignore[arg-type]
        if frame.name not in links:
            links.append(frame.name)
            frames.append(int(g.parentFrame))
    arms = []
    for jname in actuated:
        jid = model.getJointId(jname)
        arms += [f.name for f in model.frames if f.parentJoint == jid and f.type == pin.FrameType.BODY
                 and f.name in links][:1]
    return Scene(model, tuple(links), tuple(frames), tuple(visuals), tuple(closures), tuple(arms))


def scene(ref) -> Scene:
    """The scene of a :class:`deltarod.models.reference.Reference` (its URDF, model and loop closures)."""
    loop = ref.loop
    closures = tuple(zip(loop.names, loop.points1, loop.points2))
    return scene_from_urdf(ref.model, ref.description.urdf, closures, ref.description.actuated)


def _as_scene(model) -> Scene:
    if isinstance(model, Scene):
        return model
    if hasattr(model, "description") and hasattr(model, "loop"):
        return scene(model)
    raise DeltarodError(f"expected a viz.Scene or a reference.Reference, got {type(model).__name__}")


def _vis(viewer_or_vis):
    """A meshcat.Visualizer from itself or from a Pinocchio MeshcatVisualizer (its ``viewer``)."""
    if isinstance(viewer_or_vis, meshcat.Visualizer):
        return viewer_or_vis
    inner = getattr(viewer_or_vis, "viewer", None)
    if isinstance(inner, meshcat.Visualizer):
        return inner
    raise DeltarodError(f"expected a meshcat.Visualizer (or pinocchio's MeshcatVisualizer), got {type(viewer_or_vis).__name__}")


def link_transforms(model, q: np.ndarray) -> dict[str, np.ndarray]:
    """World transforms of every link with a visual, exactly as sent to meshcat: ``{link: (4, 4)}`` for one
    configuration ``q`` (nq,), ``{link: (N, 4, 4)}`` for ``q`` (N, nq)."""
    sc = _as_scene(model)
    Q = np.atleast_2d(np.asarray(q, dtype=float))
    out = np.empty((Q.shape[0], len(sc.links), 4, 4))
    data = sc.model.createData()
    for n, qn in enumerate(Q):
        pin.framesForwardKinematics(sc.model, data, qn)
        for k, f in enumerate(sc.link_frames):
            out[n, k] = data.oMf[f].homogeneous
    single = np.asarray(q).ndim == 1
    return {link: out[0, k] if single else out[:, k] for k, link in enumerate(sc.links)}


def closure_points(model, q: np.ndarray) -> dict[str, np.ndarray]:
    """World positions of both points of each closure, as drawn: ``{"<name>_a": (3,), "<name>_b": (3,)}``
    for q (nq,), (N, 3) arrays for q (N, nq)."""
    sc = _as_scene(model)
    Q = np.atleast_2d(np.asarray(q, dtype=float))
    out = {f"{name}_{s}": np.empty((Q.shape[0], 3)) for name, *_ in sc.closures for s in "ab"}
    data = sc.model.createData()
    for n, qn in enumerate(Q):
        pin.framesForwardKinematics(sc.model, data, qn)
        for name, fa, fb in sc.closures:
            out[f"{name}_a"][n] = data.oMf[fa].translation
            out[f"{name}_b"][n] = data.oMf[fb].translation
    single = np.asarray(q).ndim == 1
    return {k: v[0] if single else v for k, v in out.items()}


# ---------------------------------------------------------------------------------------------- frames
def frame_indices(t: np.ndarray, fps: float = DEFAULT_FPS, speed: float = 1.0,
                  max_samples: int = limits.MAX_FRAMES) -> np.ndarray:
    """The sample shown by each frame: frame k shows the sample nearest to ``t0 + min(k speed / fps, T)``,
    k = 0 .. ceil(T fps / speed). So the first and last frames show the first and last samples, and a
    trajectory of one sample gives one frame. More than ``max_samples`` frames are refused
    (:class:`~deltarod.core.errors.SizeError`) before any is made."""
    t = np.asarray(t, dtype=float)
    if not (np.isfinite(fps) and fps > 0):
        raise DeltarodError(f"frame rate must be positive (frames per second), got {shown(fps)}")
    if not (np.isfinite(speed) and speed > 0):
        raise DeltarodError(f"speed factor must be positive, got {shown(speed)}")
    if t.ndim != 1 or t.size == 0:
        raise DeltarodError("need a 1-D time vector with at least one sample")
    T = float(t[-1] - t[0])
    if T <= 0:
        return np.zeros(1, dtype=int)
    dt = speed / fps
    with np.errstate(over="ignore"):
        needed = T / dt + 1 if dt > 0 else math.inf
    limits.check_size(f"a {T:.6g} s animation at {fps:.6g} fps and speed x{speed:.6g}", needed, max_samples, "frames",
                      FRAME_BYTES)
    n = int(np.ceil(T / dt - 1e-9))
    times = np.minimum(t[0] + np.arange(n + 1) * dt, t[-1])
    i = np.clip(np.searchsorted(t, times), 1, t.size - 1)
    left = times - t[i - 1] <= t[i] - times
    return np.where(left, i - 1, i)


def torque_levels(torque: np.ndarray, tau_max: float | None = None) -> tuple[np.ndarray, float]:
    """Colour level (N, 3) of each torque in 0 .. COLOR_LEVELS - 1 (middle: zero), and the range tau_max used."""
    torque = np.asarray(torque, dtype=float)
    if torque.ndim != 2 or torque.shape[1] != 3:
        raise DeltarodError(f"torques must have shape (N, 3), got {torque.shape}")
    if tau_max is None:
        tau_max = float(np.max(np.abs(torque))) if torque.size else 0.0
        tau_max = tau_max if tau_max > 0 else 1.0
    elif not (np.isfinite(tau_max) and tau_max > 0):
        raise DeltarodError(f"torque colour range must be positive, got {shown(tau_max)}")
    x = (np.clip(torque / tau_max, -1.0, 1.0) + 1.0) / 2.0
    return np.rint(x * (COLOR_LEVELS - 1)).astype(int), float(tau_max)


def level_rgb(level: int) -> tuple[float, float, float]:
    """RGB (0..1) of a colour level on :data:`COLORMAP`."""
    r, g, b, _ = matplotlib.colormaps[COLORMAP](level / (COLOR_LEVELS - 1))
    return float(r), float(g), float(b)


@dataclass(frozen=True)
class Frames:
    """Everything shown, frame by frame: ``indices`` (F,) samples, ``links`` (F, L, 4, 4), closure points
    ``points_a``/``points_b`` (F, m, 3), torque ``levels`` (F, 3) or None with ``tau_max``, rod-force arrows
    (``arrow`` (F, 4, 4) placement, ``arrow_length`` (F,) m) or None, and the platform path (N, 3)."""

    scene: Scene
    indices: np.ndarray
    fps: float
    speed: float
    links: np.ndarray
    points_a: np.ndarray
    points_b: np.ndarray
    path: np.ndarray
    levels: np.ndarray | None
    tau_max: float | None
    arrow: np.ndarray | None
    arrow_length: np.ndarray | None
    force_scale: float = FORCE_SCALE

    def __len__(self) -> int:
        return int(self.indices.shape[0])


def _rot_y_to(d: np.ndarray) -> np.ndarray:
    """A rotation whose y axis is the unit vector d."""
    a = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(d, a)
    x /= np.linalg.norm(x)
    z = np.cross(x, d)
    return np.column_stack([x, d, z])


def frames(model, q: np.ndarray, t: np.ndarray, *, fps: float = DEFAULT_FPS, speed: float = 1.0,
           torque: np.ndarray | None = None, tau_max: float | None = None, rod_force: np.ndarray | None = None,
           force_scale: float = FORCE_SCALE, max_samples: int = limits.MAX_FRAMES) -> Frames:
    """The frames shown for the closed-loop configurations ``q`` (N, nq) at times ``t`` (N,) s, with optional
    arm torques (N, 3) N·m and rod force on the platform (N, 3) N; at most ``max_samples`` frames."""
    sc = _as_scene(model)
    q = np.asarray(q, dtype=float)
    t = np.asarray(t, dtype=float)
    if q.ndim != 2 or q.shape[1] != sc.model.nq or q.shape[0] != t.shape[0]:
        raise DeltarodError(f"q must have shape ({t.shape[0]}, {sc.model.nq}), got {q.shape}")
    idx = frame_indices(t, fps, speed, max_samples)
    for name, arr in (("torque", torque), ("rod force", rod_force)):
        if arr is not None and np.shape(arr) != (t.shape[0], 3):
            raise DeltarodError(f"{name} must have shape ({t.shape[0]}, 3), got {np.shape(arr)}")
    shown = q[idx]
    lt = link_transforms(sc, shown)
    links = np.stack([lt[name] for name in sc.links], axis=1)
    cp = closure_points(sc, shown)
    pa = np.stack([cp[f"{name}_a"] for name, *_ in sc.closures], axis=1) if sc.closures else np.zeros((len(idx), 0, 3))
    pb = np.stack([cp[f"{name}_b"] for name, *_ in sc.closures], axis=1) if sc.closures else np.zeros((len(idx), 0, 3))
    platform = "platform" if "platform" in sc.links else None
    if platform is not None:
        path = link_transforms(sc, q)[platform][:, :3, 3]
    else:
        path = np.zeros((0, 3))
    levels, tmax = (None, None)
    if torque is not None:
        if len(sc.arms) != 3:
            raise DeltarodError(f"torque colouring needs three motor-driven links with visuals, found {len(sc.arms)}")
        lv, tmax = torque_levels(torque, tau_max)
        levels = lv[idx]
    arrow = length = None
    if rod_force is not None:
        if not (np.isfinite(force_scale) and force_scale > 0):
            raise DeltarodError(f"force scale must be positive (m/N), got {shown(force_scale)}")
        if platform is None:
            raise DeltarodError("the rod-force arrow needs a link named 'platform'")
        F = np.asarray(rod_force, dtype=float)[idx]
        if not np.all(np.isfinite(F)):
            raise DeltarodError("rod force is not finite")
        mag = np.linalg.norm(F, axis=1)
        length = mag * float(force_scale)
        arrow = np.tile(np.eye(4), (len(idx), 1, 1))
        pk = sc.links.index(platform)
        for k in range(len(idx)):
            arrow[k, :3, 3] = links[k, pk, :3, 3]
            if mag[k] > 0:
                arrow[k, :3, :3] = _rot_y_to(F[k] / mag[k])
    return Frames(sc, idx, float(fps), float(speed), links, pa, pb, path, levels, tmax, arrow, length,
                  float(force_scale))


# ---------------------------------------------------------------------------------------------- drawing
def _mesh_geometry(v: Visual):
    if v.kind == "cylinder":
        return _ZCylinder(v.size[0], v.size[1])
    if v.kind == "sphere":
        return mg.Sphere(v.size[0])
    return mg.Box(list(v.size))


@functools.lru_cache(maxsize=None)
def _zcylinder_class():
    class ZCylinder(mg.Cylinder):
        """A meshcat (three.js) cylinder, whose axis is y, turned to lie along z like URDF's and Pinocchio's."""

        def intrinsic_transform(self):
            return np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])

    return ZCylinder


def _ZCylinder(height: float, radius: float):
    return _zcylinder_class()(height, radius)


def _hex(rgb) -> int:
    r, g, b = (int(round(255 * min(max(float(c), 0.0), 1.0))) for c in rgb[:3])
    return (r << 16) | (g << 8) | b


def _material(rgba, **kw):
    return mg.MeshPhongMaterial(color=_hex(rgba), opacity=float(rgba[3]) if len(rgba) > 3 else 1.0, **kw)


def _level_node(sc: Scene, v: Visual, level: int) -> str:
    return f"{sc.node(v.link)}/{v.name}/level_{level:02d}"


def _used_levels(fr: Frames, arm: int) -> list[int]:
    """The colour levels arm ``arm`` (0-2) takes in some frame: only those get a coloured copy."""
    return [int(x) for x in np.unique(fr.levels[:, arm])]


def decorate(vis) -> None:
    """Camera and grid used by :func:`live` and :func:`static_html`: the camera looks at the base from the
    front right, at the base's height; the grid is the floor at z = -1 m."""
    vis = _vis(vis)
    # meshcat's camera orbits the world origin (the base centre); in its y-up frame, this is the world
    # position (1.1, -1.1, 0): the robot fills the lower half of the view
    vis["/Cameras/default/rotated/<object>"].set_property("position", [1.1, 0.0, 1.1])
    vis["/Grid"].set_transform(tf.translation_matrix([0.0, 0.0, -1.0]))


def draw(vis, fr: Frames) -> None:
    """Create the scene's objects (robot, closure spheres, path, optional arrow and colour copies)."""
    vis = _vis(vis)
    sc = fr.scene
    vis[PREFIX].delete()
    coloured = set(sc.arms) if fr.levels is not None else set()
    for v in sc.visuals:
        node = vis[f"{sc.node(v.link)}/{v.name}"]
        node.set_transform(v.local)
        if v.link in coloured:
            for level in _used_levels(fr, sc.arms.index(v.link)):
                vis[_level_node(sc, v, level)].set_object(_mesh_geometry(v), _material(level_rgb(level) + (1.0,)))
        else:
            node.set_object(_mesh_geometry(v), _material(v.rgba))
    for name, *_ in sc.closures:
        vis[f"{PREFIX}/closures/{name}_a"].set_object(mg.Sphere(0.0135), _material((0.85, 0.1, 0.85, 1.0)))
        vis[f"{PREFIX}/closures/{name}_b"].set_object(mg.Sphere(0.018), _material((0.1, 0.85, 0.9, 0.4)))
    if fr.path.shape[0] > 1:
        vis[f"{PREFIX}/path"].set_object(mg.Line(mg.PointsGeometry(fr.path.T.astype(np.float32)),
                                                 mg.LineBasicMaterial(color=0xffdd00, linewidth=2)))
    if fr.arrow is not None:
        red = (0.9, 0.1, 0.1, 1.0)
        vis[f"{PREFIX}/rod_force/shaft"].set_object(mg.Cylinder(1.0, 0.005), _material(red))
        vis[f"{PREFIX}/rod_force/head"].set_object(mg.Cylinder(ARROW_HEAD, radiusTop=0.0, radiusBottom=0.014),
                                                   _material(red))


def _arrow_parts(length: float) -> tuple[np.ndarray, np.ndarray]:
    """Shaft and head transforms in the arrow's frame (along y) for an arrow of ``length`` m."""
    head = min(ARROW_HEAD, length)
    s = max(head / ARROW_HEAD, 1e-6)
    shaft = max(length - head, 1e-6)
    S = np.diag([1.0, shaft, 1.0, 1.0])
    S[1, 3] = shaft / 2.0
    H = np.diag([s, s, s, 1.0])
    H[1, 3] = shaft + head / 2.0
    return S, H


class _Sink:
    """Where a frame goes: a visualizer (live, static commands) or one frame of an animation (tracks)."""

    def __init__(self, target, animated: bool):
        self.target, self.animated = target, animated

    def transform(self, path: str, T: np.ndarray) -> None:
        """A rigid transform (in an animation: position and quaternion tracks)."""
        self.target[path].set_transform(T)

    def scaled(self, path: str, T: np.ndarray) -> None:
        """A transform with a (diagonal) scale."""
        if self.animated:
            scale = np.linalg.norm(T[:3, :3], axis=0)
            R = np.eye(4)
            R[:3, :3] = T[:3, :3] / scale
            R[:3, 3] = T[:3, 3]
            self.target[path].set_transform(R)
            self.target[path].set_property("scale", "vector3", [float(x) for x in scale])
        else:
            self.target[path].set_transform(T)

    def visible(self, path: str, on: bool) -> None:
        if self.animated:
            self.target[path].set_property("visible", "boolean", bool(on))
        else:
            self.target[path].set_property("visible", bool(on))


def _pose(sink: _Sink, fr: Frames, k: int, previous: int | None, last: bool = False) -> None:
    """Write frame k (visibility keys only where the level changed since frame ``previous``, or all when
    ``previous`` is None; ``last`` repeats them so that every track spans the whole clip)."""
    sc = fr.scene
    for j, link in enumerate(sc.links):
        sink.transform(sc.node(link), fr.links[k, j])
    for c, (name, *_) in enumerate(sc.closures):
        for side, pts in (("a", fr.points_a), ("b", fr.points_b)):
            T = np.eye(4)
            T[:3, 3] = pts[k, c]
            sink.transform(f"{PREFIX}/closures/{name}_{side}", T)
    if fr.levels is not None:
        for i, arm in enumerate(sc.arms):
            now = int(fr.levels[k, i])
            before = None if previous is None else int(fr.levels[previous, i])
            for v in sc.visuals:
                if v.link != arm:
                    continue
                if before is None or last:
                    for level in _used_levels(fr, i):
                        sink.visible(_level_node(sc, v, level), level == now)
                elif before != now:
                    sink.visible(_level_node(sc, v, before), False)
                    sink.visible(_level_node(sc, v, now), True)
    if fr.arrow is not None:
        sink.transform(f"{PREFIX}/rod_force", fr.arrow[k])
        S, H = _arrow_parts(float(fr.arrow_length[k]))
        sink.scaled(f"{PREFIX}/rod_force/shaft", S)
        sink.scaled(f"{PREFIX}/rod_force/head", H)


def show_frame(vis, fr: Frames, k: int = 0) -> None:
    """Put the scene of ``vis`` at frame k (static transforms and visibilities)."""
    _pose(_Sink(_vis(vis), animated=False), fr, k, None)


def animate(viewer_or_vis, model, q: np.ndarray, t: np.ndarray, *, fps: float = DEFAULT_FPS, speed: float = 1.0,
            torque: np.ndarray | None = None, tau_max: float | None = None, rod_force: np.ndarray | None = None,
            force_scale: float = FORCE_SCALE, draw_scene: bool = True, max_samples: int = limits.MAX_FRAMES):
    """Draw the scene (unless ``draw_scene`` is False), put it at the first frame, and return a
    ``meshcat.animation.Animation`` with one frame per displayed sample (:func:`frame_indices`) at ``fps``.

    ``model``: a :class:`Scene` or a reference; ``q`` (N, nq) closed-loop configurations at ``t`` (N,) s;
    ``torque`` (N, 3) N·m colours the upper arms (range ±``tau_max``, default max |torque|); ``rod_force``
    (N, 3) N draws the arrow, ``force_scale`` m/N long. Give it to the viewer with
    ``vis.set_animation(anim, play=False)``."""
    fr = frames(model, q, t, fps=fps, speed=speed, torque=torque, tau_max=tau_max, rod_force=rod_force,
                force_scale=force_scale, max_samples=max_samples)
    return animation(viewer_or_vis, fr, draw_scene=draw_scene)


def animation(viewer_or_vis, fr: Frames, draw_scene: bool = True):
    """:func:`animate` for frames already computed with :func:`frames`."""
    vis = _vis(viewer_or_vis)
    if draw_scene:
        draw(vis, fr)
    show_frame(vis, fr, 0)
    anim = Animation(default_framerate=fr.fps)
    n = len(fr)
    for k in range(n):
        with anim.at_frame(vis, k) as target:
            _pose(_Sink(target, animated=True), fr, k, None if k == 0 else k - 1, last=(k == n - 1 and k > 0))
    return anim


# ---------------------------------------------------------------------------------------------- servers
class Server:
    """meshcat's server in a child process, bound to 127.0.0.1 only (ZeroMQ and HTTP). Use as a context
    manager; :meth:`close` stops and reaps the child (also run at interpreter exit)."""

    def __init__(self, timeout: float = 30.0):
        self.timeout = timeout
        self.proc: subprocess.Popen | None = None
        self.zmq_url = self.web_url = ""
        self._log = None
        self._sockets: list = []

    # -- life cycle
    def start(self) -> "Server":
        if self.proc is not None:
            return self
        self._log = tempfile.TemporaryFile()
        atexit.register(self.close)
        try:
            self.proc = subprocess.Popen([sys.executable, "-u", str(BRIDGE), HOST, str(os.getpid())],
                                         stdin=subprocess.DEVNULL, stdout=self._log, stderr=subprocess.STDOUT,
                                         start_new_session=True)
            deadline = time.monotonic() + self.timeout
            while True:
                text = self._output()
                lines = dict(line.split("=", 1) for line in text.splitlines() if "=" in line and line[:3] in ("zmq", "web"))
                if "zmq_url" in lines and "web_url" in lines:
                    self.zmq_url, self.web_url = lines["zmq_url"].strip(), lines["web_url"].strip()
                    break
                if self.proc.poll() is not None:
                    raise DeltarodError(f"the meshcat server exited with code {self.proc.returncode}: {text[-1500:]}")
                if time.monotonic() > deadline:
                    raise DeltarodError(f"the meshcat server did not start within {self.timeout:g} s: {text[-1500:]}")
                time.sleep(0.02)
            self._check_host()
        except BaseException:
            self.close()
            raise
        return self

    def _output(self) -> str:
        self._log.seek(0)
        return self._log.read().decode("utf-8", "replace")

    def _check_host(self) -> None:
        for url in (self.zmq_url, self.web_url):
            host = urlparse(url).hostname
            if host != HOST:
                raise DeltarodError(f"the meshcat server is on {host!r}, not {HOST}: refusing it ({url})")
        psutil = optional.available("psutil")
        if psutil is None:  # pragma: no cover - psutil is only a cross-check
            return
        try:
            conns = psutil.Process(self.proc.pid).net_connections(kind="inet")
        except (psutil.Error, AttributeError):  # pragma: no cover
            return
        wide = [c.laddr for c in conns if c.status == psutil.CONN_LISTEN and c.laddr.ip != HOST]
        if wide:
            raise DeltarodError(f"the meshcat server listens beyond {HOST}: {wide}; refusing it")

    def close(self) -> None:
        """Stop the server (SIGTERM, then SIGKILL after 5 s) and wait for it; close our sockets."""
        for sock in self._sockets:
            with contextlib.suppress(Exception):
                sock.close(linger=0)
        self._sockets.clear()
        proc, self.proc = self.proc, None
        if proc is not None:
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGTERM)
                try:
                    proc.wait(5.0)
                except subprocess.TimeoutExpired:
                    with contextlib.suppress(ProcessLookupError):
                        os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait()
            else:
                proc.wait()
        if self._log is not None:
            self._log.close()
            self._log = None
        atexit.unregister(self.close)

    def __enter__(self) -> "Server":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def pid(self) -> int | None:
        return None if self.proc is None else self.proc.pid

    # -- clients
    def visualizer(self):
        """A ``meshcat.Visualizer`` connected to this server (requests time out after ``timeout`` s)."""
        if self.proc is None:
            self.start()
        with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL; callers decide
            vis = meshcat.Visualizer(zmq_url=self.zmq_url)
        sock = vis.window.zmq_socket
        sock.setsockopt(zmq.LINGER, 0)
        sock.setsockopt(zmq.RCVTIMEO, int(self.timeout * 1000))
        sock.setsockopt(zmq.SNDTIMEO, int(self.timeout * 1000))
        self._sockets.append(sock)
        return vis

    def wait_for_browser(self, vis, poll: float = 0.2) -> None:
        """Block until a browser has opened the page (interruptible; raises if the server dies)."""
        sock = _vis(vis).window.zmq_socket
        sock.send(b"wait")
        while not sock.poll(int(poll * 1000), zmq.POLLIN):
            if self.proc is None or self.proc.poll() is not None:
                raise DeltarodError("the meshcat server stopped")
        sock.recv()


@contextlib.contextmanager
def _talking_to(server: Server):
    """Turn a lost or silent server (ZeroMQ errors, time-outs) into a DeltarodError."""
    try:
        yield
    except zmq.ZMQError as exc:
        state = "stopped" if server.proc is None or server.proc.poll() is not None else "not answering"
        raise DeltarodError(f"the meshcat server is {state} ({exc})") from None


def live(model, q: np.ndarray, t: np.ndarray, *, speed: float = 1.0, loop: bool = False, fps: float = DEFAULT_FPS,
         torque: np.ndarray | None = None, tau_max: float | None = None, rod_force: np.ndarray | None = None,
         force_scale: float = FORCE_SCALE, wait_for_browser: bool = True,
         out: Callable[[str], Any] = lambda s: print(s, flush=True), max_samples: int = limits.MAX_FRAMES) -> bool:
    """Serve the scene on 127.0.0.1, print the URL (through ``out``), wait for a browser (unless told not to),
    then play the frames in real time (``speed`` times real time; forever with ``loop``).

    Ctrl-C (SIGINT) or SIGTERM stops it; the server process is always stopped and reaped before returning.
    Returns True if interrupted, False if the playback ended."""
    fr = frames(model, q, t, fps=fps, speed=speed, torque=torque, tau_max=tau_max, rod_force=rod_force,
                force_scale=force_scale, max_samples=max_samples)

    with raising():  # SIGINT, SIGTERM raise (a KeyboardInterrupt), so that clean-up runs
        try:
            with Server() as server, _talking_to(server):
                vis = server.visualizer()
                decorate(vis)
                draw(vis, fr)
                show_frame(vis, fr, 0)
                out(f"meshcat: {server.web_url} (listening on {HOST} only; Ctrl-C to stop)")
                if fr.tau_max is not None:
                    out(range_text(fr.tau_max))
                if wait_for_browser:
                    out("waiting for a browser to open the page...")
                    server.wait_for_browser(vis)
                sink = _Sink(vis, animated=False)
                while True:
                    start = time.monotonic()
                    shown = None
                    for k in range(len(fr)):
                        due = start + k / fr.fps
                        lag = time.monotonic() - due
                        if lag > 1.0 / fr.fps and k < len(fr) - 1:
                            continue  # behind real time: skip this frame
                        if lag < 0:
                            time.sleep(-lag)
                        _pose(sink, fr, k, shown)
                        shown = k
                    if not loop:
                        break
                out("playback done")
                return False
        except KeyboardInterrupt:
            out("stopped")
            return True


def range_text(tau_max: float) -> str:
    return (f"arm colours: {COLORMAP}, blue = -{tau_max:.4g} N·m, grey = 0, red = +{tau_max:.4g} N·m "
            f"({COLOR_LEVELS} levels)")


def _legend(fr: Frames, title: str | None) -> str:
    lines = []
    if title:
        lines.append(f"<b>{_escape(title)}</b>")
    lines.append(f"{len(fr)} frame{'s' if len(fr) != 1 else ''} at {fr.fps:g} fps, speed ×{fr.speed:g} (Open Controls ▸ Animations ▸ play)")
    if fr.tau_max is not None:
        stops = ", ".join(f"rgb({int(255 * r)},{int(255 * g)},{int(255 * b)})"
                          for r, g, b in (level_rgb(k) for k in range(0, COLOR_LEVELS, 4)))
        lines.append(f"arm torque: −{fr.tau_max:.3g} N·m <span style=\"display:inline-block;width:120px;height:10px;"
                     f"background:linear-gradient(to right,{stops})\"></span> +{fr.tau_max:.3g} N·m")
    if fr.arrow is not None:
        lines.append(f"red arrow: rod force on the platform, {100 * fr.force_scale:.3g} cm per N "
                     f"(largest {_max_force(fr):.3g} N)")
    body = "<br>".join(lines)
    return ('<div id="deltarod-legend" style="position:absolute;left:8px;top:8px;padding:4px 8px;'
            'font:12px sans-serif;color:#fff;background:rgba(0,0,0,0.45);border-radius:4px">' + body + "</div>")


def _max_force(fr: Frames) -> float:
    """Largest force shown, N."""
    if fr.arrow_length is None or not fr.arrow_length.size:
        return 0.0
    return float(np.max(fr.arrow_length)) / fr.force_scale


def _escape(s: str) -> str:
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


@dataclass(frozen=True)
class HtmlResult:
    """What :func:`static_html` wrote: the file, its size in bytes, the frames and the torque range."""

    path: Path
    size: int
    frames: int
    indices: np.ndarray
    tau_max: float | None


def static_html(path: str | Path, model, q: np.ndarray, t: np.ndarray, *, fps: float = DEFAULT_FPS,
                speed: float = 1.0, torque: np.ndarray | None = None, tau_max: float | None = None,
                rod_force: np.ndarray | None = None, force_scale: float = FORCE_SCALE,
                title: str | None = None, legend: bool = True, max_samples: int = limits.MAX_FRAMES) -> HtmlResult:
    """Write a self-contained HTML page (three.js inside, works offline) with the animation, paused at the
    first frame (play it from Open Controls ▸ Animations). Written atomically; the temporary meshcat server
    is stopped before this returns. Arguments as :func:`animate`."""
    fr = frames(model, q, t, fps=fps, speed=speed, torque=torque, tau_max=tau_max, rod_force=rod_force,
                force_scale=force_scale, max_samples=max_samples)
    with Server() as server, _talking_to(server):
        vis = server.visualizer()
        decorate(vis)
        vis.set_animation(animation(vis, fr), play=False)
        html = vis.static_html()
    if legend:
        html = _insert_before_body_end(html, _legend(fr, title))
    write_text_atomic(path, html)
    return HtmlResult(Path(path), len(html.encode("utf-8")), len(fr), fr.indices, fr.tau_max)


def empty_html(path: str | Path) -> int:
    """The page :func:`static_html` makes, with nothing drawn (same camera and grid); returns its size."""
    with Server() as server, _talking_to(server):
        vis = server.visualizer()
        decorate(vis)
        html = vis.static_html()
    write_text_atomic(path, html)
    return len(html.encode("utf-8"))


def _insert_before_body_end(html: str, snippet: str) -> str:
    k = html.rfind("</body>")
    return html + snippet if k < 0 else html[:k] + snippet + html[k:]


# ---------------------------------------------------------------------------------------------- sources
def arm_torques(color_by: str, params, traj, ref=None) -> np.ndarray | None:
    """Torques (N, 3) N·m that colour the arms: ``none`` (None), ``reference``, ``paper`` (the paper's model)
    or ``difference`` (paper minus reference)."""
    if color_by not in COLOR_BY:
        raise DeltarodError(f"colour by {color_by!r}: expected one of {', '.join(COLOR_BY)}")
    if color_by == "none":
        return None
    tau_ref = None
    if color_by in ("reference", "difference"):
        if ref is None:
            ref = reference.build(params)
        tau_ref = ref.torques(traj)
        if color_by == "reference":
            return tau_ref
    tau_paper = np.asarray(paper_model.terms(params, traj).total, dtype=float)
    return tau_paper if color_by == "paper" else tau_paper - tau_ref


def rod_force(params, traj) -> np.ndarray:
    """The rod's force on the platform (N, 3) N, from the paper's model."""
    return np.asarray(paper_model.rod_state(params, traj).F, dtype=float)
