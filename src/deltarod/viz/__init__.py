"""3D view of the robot in meshcat: a live viewer that plays a trajectory, or a self-contained HTML page.

What is seen is what is computed: the scene is built from the URDF's ``<visual>`` elements through
Pinocchio's geometry model (``pin.buildGeomFromUrdfString(..., VISUAL)``), and every pose is Pinocchio's
forward kinematics of the reference's closed-loop configurations ``q`` (the same ``q`` the torques come
from). Scene tree, under meshcat's root ``/meshcat``::

    deltarod                              the robot's world, shifted so that the point the camera looks at
                                          is the viewer's origin (a translation)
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

Rod force. An arrow from the platform centre along F, of length ``|F| * force_scale`` (m; by default the largest
force is :data:`~deltarod.viz.timeline.FORCE_FRACTION` of the scene's size); its head and shaft in proportion to
the scene (:func:`~deltarod.viz.drawing.camera_view` frames the same scene).

Camera. From above and to the front right, looking at the centre of the robot's projection, as close as keeps every
part of the robot in every frame within the view (:func:`~deltarod.viz.drawing.camera_view`); the robot's node is
shifted so that this point is the viewer's origin, which meshcat's camera orbits. The HTML page plays on open and
loops; the live viewer's page carries the same caption (:mod:`deltarod.viz.legend`).

Servers. meshcat's own server binds its HTTP port on every interface (tornado's ``listen(port)`` with no address),
whatever URL it prints. :class:`Server` therefore starts meshcat's ``ZMQWebSocketBridge`` in a child process
(:mod:`deltarod.viz.meshcat_bridge`) with both its ZeroMQ and its HTTP sockets bound to 127.0.0.1 only (and checks
the URLs, and with psutil the listening sockets, before use); the child is stopped (and reaped) when the server is
closed, and it dies with its parent (Linux ``PR_SET_PDEATHSIG``). The same child also fixes meshcat's "wait for a
browser" reply, which otherwise leaves the server deaf to the next request.
Nothing here keeps global state.

The package, by what each module does: :mod:`~deltarod.viz.geometry` (the scene and its poses),
:mod:`~deltarod.viz.timeline` (the frames), :mod:`~deltarod.viz.drawing` (meshcat objects and animations),
:mod:`~deltarod.viz.server` (the server and the live viewer), :mod:`~deltarod.viz.page` (the HTML page),
:mod:`~deltarod.viz.sources` (the torques and forces shown, from the models). Its public names are imported
from here.
"""

# ruff: noqa: E402  (meshcat is imported first, with one warning of its import filtered, before the modules below)

import warnings

# meshcat 0.3 (meshcat/servers/zmqserver.py, imported by ``import meshcat``) imports zmq.eventloop.ioloop, which
# pyzmq >= 17 deprecates with a DeprecationWarning at import: meshcat's, not the user's, yet shown by ``deltarod viz``
# as a warning line whenever warnings are on (python -X dev, PYTHONWARNINGS=default, pytest). Filtered here, at
# deltarod's first import of meshcat (the modules below find it imported), and in the server's child
# (meshcat_bridge.py, which imports meshcat alone).
with warnings.catch_warnings():
    warnings.filterwarnings("ignore", message="zmq.eventloop.ioloop is deprecated", category=DeprecationWarning)
    import meshcat  # noqa: F401

from .drawing import ARROW_HEAD, animate, animation, decorate, draw, show_frame
from .geometry import PREFIX, Scene, Visual, closure_points, link_transforms, robot_scene, scene, scene_from_urdf
from .page import HtmlResult, empty_html, static_html
from .server import BRIDGE, HOST, Server, live
from .sources import DIFFERENCE, NO_COLOR, arm_torques, color_by_choices, rod_force
from .timeline import (
    COLOR_LEVELS,
    COLORMAP,
    DEFAULT_FPS,
    FORCE_SCALE,
    FRAME_BYTES,
    Frames,
    frame_indices,
    frames,
    level_rgb,
    range_text,
    torque_levels,
)

__all__ = [
    "ARROW_HEAD",
    "BRIDGE",
    "COLORMAP",
    "COLOR_LEVELS",
    "DIFFERENCE",
    "NO_COLOR",
    "DEFAULT_FPS",
    "FORCE_SCALE",
    "FRAME_BYTES",
    "HOST",
    "PREFIX",
    "Frames",
    "HtmlResult",
    "Scene",
    "Server",
    "Visual",
    "robot_scene",
    "animate",
    "animation",
    "arm_torques",
    "closure_points",
    "color_by_choices",
    "decorate",
    "draw",
    "empty_html",
    "frame_indices",
    "frames",
    "level_rgb",
    "link_transforms",
    "live",
    "range_text",
    "rod_force",
    "scene",
    "scene_from_urdf",
    "show_frame",
    "static_html",
    "torque_levels",
]
