"""Drawing the frames in meshcat: the scene's objects (with a pre-coloured copy of each arm per torque level),
the camera and grid, one frame put in place, and a ``meshcat.animation.Animation`` of all of them."""

from __future__ import annotations

import meshcat.geometry as mg
import meshcat.transformations as tf
import numpy as np
from meshcat.animation import Animation

from ..core import limits
from .geometry import PREFIX, Scene, Visual, _vis
from .timeline import DEFAULT_FPS, FORCE_SCALE, Frames, frames, level_rgb

ARROW_HEAD = 0.04


def _mesh_geometry(v: Visual):
    if v.kind == "cylinder":
        return _ZCylinder(v.size[0], v.size[1])
    if v.kind == "sphere":
        return mg.Sphere(v.size[0])
    return mg.Box(list(v.size))


class _ZCylinder(mg.Cylinder):
    """A meshcat (three.js) cylinder, whose axis is y, turned to lie along z like URDF's and Pinocchio's."""

    def intrinsic_transform(self):
        return np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])


def _hex(rgb) -> int:
    r, g, b = (int(round(255 * min(max(float(c), 0.0), 1.0))) for c in rgb[:3])
    return (r << 16) | (g << 8) | b


def _material(rgba, **kw):
    return mg.MeshPhongMaterial(color=_hex(rgba), opacity=float(rgba[3]) if len(rgba) > 3 else 1.0, **kw)


def _level_node(sc: Scene, v: Visual, level: int) -> str:
    return f"{sc.node(v.link)}/{v.name}/level_{level:02d}"


def _used_levels(fr: Frames, arm: int) -> list[int]:
    """The colour levels arm ``arm`` (0-2) takes in some frame: only those get a coloured copy."""
    assert fr.levels is not None, "only frames coloured by torque have levels"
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
        vis[f"{PREFIX}/path"].set_object(
            mg.Line(mg.PointsGeometry(fr.path.T.astype(np.float32)), mg.LineBasicMaterial(color=0xFFDD00, linewidth=2))
        )
    if fr.arrow is not None:
        red = (0.9, 0.1, 0.1, 1.0)
        vis[f"{PREFIX}/rod_force/shaft"].set_object(mg.Cylinder(1.0, 0.005), _material(red))
        vis[f"{PREFIX}/rod_force/head"].set_object(mg.Cylinder(ARROW_HEAD, radiusTop=0.0, radiusBottom=0.014), _material(red))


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
    if fr.arrow is not None and fr.arrow_length is not None:
        sink.transform(f"{PREFIX}/rod_force", fr.arrow[k])
        S, H = _arrow_parts(float(fr.arrow_length[k]))
        sink.scaled(f"{PREFIX}/rod_force/shaft", S)
        sink.scaled(f"{PREFIX}/rod_force/head", H)


def show_frame(vis, fr: Frames, k: int = 0) -> None:
    """Put the scene of ``vis`` at frame k (static transforms and visibilities)."""
    _pose(_Sink(_vis(vis), animated=False), fr, k, None)


def animate(
    viewer_or_vis,
    model,
    q: np.ndarray,
    t: np.ndarray,
    *,
    fps: float = DEFAULT_FPS,
    speed: float = 1.0,
    torque: np.ndarray | None = None,
    tau_max: float | None = None,
    rod_force: np.ndarray | None = None,
    force_scale: float = FORCE_SCALE,
    draw_scene: bool = True,
    max_samples: int = limits.MAX_FRAMES,
):
    """Draw the scene (unless ``draw_scene`` is False), put it at the first frame, and return a
    ``meshcat.animation.Animation`` with one frame per displayed sample (:func:`frame_indices`) at ``fps``.

    ``model``: a :class:`Scene` or a reference; ``q`` (N, nq) closed-loop configurations at ``t`` (N,) s;
    ``torque`` (N, 3) N·m colours the upper arms (range ±``tau_max``, default max |torque|); ``rod_force``
    (N, 3) N draws the arrow, ``force_scale`` m/N long. Give it to the viewer with
    ``vis.set_animation(anim, play=False)``."""
    fr = frames(
        model,
        q,
        t,
        fps=fps,
        speed=speed,
        torque=torque,
        tau_max=tau_max,
        rod_force=rod_force,
        force_scale=force_scale,
        max_samples=max_samples,
    )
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
