"""The meshcat views: scene tree and frames of the HTML page, closures as drawn, rendering in headless
Chromium, and the live server's binding and clean stop."""

from __future__ import annotations

import base64
import importlib.util
import os
import queue
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import urllib.request
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import psutil
import pytest
import umsgpack
from click.testing import CliRunner
from PIL import Image

import browser
from deltarod import DeltarodError, preset, viz
from deltarod.cli import main
from deltarod.core import trajectories
from deltarod.models import reference

CHROMIUM = Path("/usr/bin/chromium")
FORCE_SCALE = 0.02


# ------------------------------------------------------------------------------------------ helpers
def commands(html: str) -> list[dict]:
    """The scene commands embedded in a meshcat static page, decoded."""
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([^"]*)"\)', html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def clips(cmds: list[dict]) -> dict[str, dict]:
    anims = [c for c in cmds if c["type"] == "set_animation"]
    assert len(anims) == 1
    return {a["path"]: a["clip"] for a in anims[0]["animations"]}


def track(clip: dict, name: str) -> tuple[np.ndarray, np.ndarray]:
    (tr,) = [t for t in clip["tracks"] if t["name"] == "." + name]
    return np.array([k["time"] for k in tr["keys"]]), np.array([k["value"] for k in tr["keys"]])


def transforms_of(clip: dict) -> np.ndarray:
    """(F, 4, 4) from a clip's position and quaternion (x, y, z, w) tracks."""
    _, pos = track(clip, "position")
    _, quat = track(clip, "quaternion")
    T = np.tile(np.eye(4), (len(pos), 1, 1))
    for k, (p, (x, y, z, w)) in enumerate(zip(pos, quat)):
        T[k, :3, :3] = pin.Quaternion(w, x, y, z).toRotationMatrix()
        T[k, :3, 3] = p
    return T


def value_at(times: np.ndarray, values: np.ndarray, frame: int):
    """A discrete track's value at ``frame`` (the last key at or before it)."""
    return values[np.searchsorted(times, frame, side="right") - 1]


def node(link: str) -> str:
    return f"/meshcat/{viz.PREFIX}/robot/{link}"


@pytest.fixture(scope="module")
def ref():
    return reference.build(preset("paper"))


@pytest.fixture(scope="module")
def gate():
    return trajectories.standard("gate")


@pytest.fixture(scope="module")
def q(ref, gate):
    return ref.states(gate).q


@pytest.fixture(scope="module")
def force(gate):
    """A made-up rod force (N, 3) N that turns and grows, for the arrow."""
    s = gate.t / gate.t[-1]
    return np.column_stack([3.0 * np.cos(4 * s), 3.0 * np.sin(4 * s), -2.0 - 8.0 * s])


@pytest.fixture(scope="module")
def page(tmp_path_factory, ref, gate, q, force):
    path = tmp_path_factory.mktemp("viz") / "gate.html"
    res = viz.static_html(path, ref, q, gate.t, torque=ref.torques(gate), rod_force=force, force_scale=FORCE_SCALE, title="gate")
    assert res.path == path and path.stat().st_size == res.size
    print(f"\nHTML page: {res.size / 1e6:.3f} MB, {res.frames} frames")
    return res, path.read_text()


# ------------------------------------------------------------------------------------------ the page
def test_page_has_every_link_and_one_frame_per_displayed_sample(ref, gate, page):
    res, html = page
    cmds = commands(html)
    objects = [c["path"] for c in cmds if c["type"] == "set_object"]
    root = ET.fromstring(ref.description.urdf)
    with_visual = {ln.get("name"): len(ln.findall("visual")) for ln in root.findall("link") if ln.findall("visual")}
    assert len(with_visual) == 13  # base, 3 upper arms, 6 bars, platform, 2 rods
    arms = {f"upper_arm_{i}" for i in (1, 2, 3)}
    for link, n_visuals in with_visual.items():
        mine = [p for p in objects if p.startswith(node(link) + "/")]
        visuals = {p[len(node(link)) + 1 :].split("/")[0] for p in mine}
        assert len(visuals) == n_visuals, (link, visuals)
        if link not in arms:
            assert len(mine) == n_visuals
    for name in ref.loop.names:
        for side in "ab":
            assert f"/meshcat/{viz.PREFIX}/closures/{name}_{side}" in objects
    assert f"/meshcat/{viz.PREFIX}/path" in objects
    # one animation frame per displayed sample: 0.6 s at 60 fps -> frames 0..36
    idx = viz.frame_indices(gate.t, 60, 1.0)
    assert res.frames == len(idx) == 37 and idx[0] == 0 and idx[-1] == len(gate) - 1
    assert np.array_equal(idx, np.rint(np.arange(37) * 1000 / 60).astype(int))
    cl = clips(cmds)
    for link in with_visual:
        clip = cl[node(link)]
        assert clip["fps"] == 60
        times, _ = track(clip, "position")
        assert np.array_equal(times, np.arange(37))
    assert all(t["keys"][-1]["time"] == 36 for c in cl.values() for t in c["tracks"])  # every track spans the clip
    # the page is self-contained: three.js inside, nothing fetched from elsewhere
    assert "MeshCat.Viewer" in html and not re.search(r'src="https?://', html)


def test_frame_indices_rule():
    t = np.arange(1001) / 1000.0
    assert len(viz.frame_indices(t, 60)) == 61 and viz.frame_indices(t, 60)[-1] == 1000
    idx = viz.frame_indices(t, 30, speed=0.5)  # 1 s shown over 2 s: 61 frames, every 1/60 s of motion
    assert len(idx) == 61 and np.array_equal(idx, np.rint(np.arange(61) * 1000 / 60).astype(int))
    assert viz.frame_indices(t[:1]).tolist() == [0]
    idx = viz.frame_indices(np.arange(26) / 1000.0, 60)  # 25 ms: frames at 0, 16.7, 25 (clamped) ms
    assert idx.tolist() == [0, 17, 25]
    with pytest.raises(DeltarodError, match="speed"):
        viz.frame_indices(t, 60, speed=0)


def test_bar_ends_coincide_with_platform_points_as_sent(ref, gate, q, page):
    _, html = page
    cmds = commands(html)
    cl = clips(cmds)
    b = ref.params.b
    closures = {c.name: c for c in ref.description.closures}
    platform = transforms_of(cl[node("platform")])
    worst = 0.0
    for c in closures.values():
        bar = transforms_of(cl[node(c.link1)])
        end = bar[:, :3, :3] @ np.asarray(c.xyz1) + bar[:, :3, 3]
        point = platform[:, :3, :3] @ np.asarray(c.xyz2) + platform[:, :3, 3]
        worst = max(worst, float(np.abs(end - point).max()))
        if c.link1.startswith("bar_"):
            assert c.xyz1 == (0.0, 0.0, -b)
    assert worst < 1e-9
    # the static pose of the page (first frame) and link_transforms at the first and last samples
    static = {c["path"]: np.array(c["matrix"]).reshape(4, 4).T for c in cmds if c["type"] == "set_transform"}
    for k in (0, len(gate) - 1):
        T = viz.link_transforms(ref, q[k])
        for c in closures.values():
            end = T[c.link1] @ np.r_[c.xyz1, 1.0]
            point = T[c.link2] @ np.r_[c.xyz2, 1.0]
            worst = max(worst, float(np.abs(end - point).max()))
            if k == 0:
                s_end = static[node(c.link1)] @ np.r_[c.xyz1, 1.0]
                s_point = static[node(c.link2)] @ np.r_[c.xyz2, 1.0]
                worst = max(worst, float(np.abs(s_end - s_point).max()))
    print(f"\nbar-end / rod-end coincidence error as sent to meshcat: {worst:.2e} m")
    assert worst < 1e-9
    # the closure spheres are where the closure points are
    a = transforms_of(cl[f"/meshcat/{viz.PREFIX}/closures/bar_2_neg_end_a"])[:, :3, 3]
    pts = viz.closure_points(ref, q[viz.frame_indices(gate.t)])
    assert np.abs(a - pts["bar_2_neg_end_a"]).max() < 1e-12


def test_what_is_seen_is_pinocchios_geometry(ref, q):
    sc = viz.scene(ref)
    gm = pin.buildGeomFromUrdfString(ref.model, ref.description.urdf, pin.GeometryType.VISUAL)
    gd = gm.createData()
    data = ref.model.createData()
    k = 300
    pin.forwardKinematics(ref.model, data, q[k])
    pin.updateGeometryPlacements(ref.model, data, gm, gd)
    T = viz.link_transforms(sc, q[k])
    assert len(sc.visuals) == gm.ngeoms
    for v in sc.visuals:
        assert np.abs(T[v.link] @ v.local - gd.oMg[gm.getGeometryId(v.name)].homogeneous).max() < 1e-14
    assert sc.arms == ("upper_arm_1", "upper_arm_2", "upper_arm_3")


def test_arm_colours_follow_the_torque(ref, gate, page):
    _, html = page
    cmds = commands(html)
    cl = clips(cmds)
    tau = ref.torques(gate)
    levels, tau_max = viz.torque_levels(tau)
    assert tau_max == pytest.approx(np.abs(tau).max()) and 9 < tau_max < 11
    idx = viz.frame_indices(gate.t)
    colors = {c["path"]: c["object"]["materials"][0]["color"] for c in cmds if c["type"] == "set_object"}
    for i in range(3):
        prefix = node(f"upper_arm_{i + 1}") + f"/upper_arm_{i + 1}_0/level_"
        tracks = {int(p[len(prefix) :]): track(c, "visible") for p, c in cl.items() if p.startswith(prefix)}
        assert len(set(levels[idx, i])) > 2  # the colour does change along the gate
        for k, sample in enumerate(idx):
            shown = [lv for lv, (times, values) in tracks.items() if value_at(times, values, k)]
            assert shown == [levels[sample, i]], (i, k)
        for lv in tracks:
            assert colors[f"{prefix}{lv:02d}"] == viz.drawing._hex(viz.level_rgb(lv))
    assert viz.level_rgb((viz.COLOR_LEVELS - 1) // 2) == pytest.approx(viz.level_rgb(16))  # zero torque: middle


def test_rod_force_arrow(ref, gate, q, force, page):
    _, html = page
    cl = clips(commands(html))
    idx = viz.frame_indices(gate.t)
    arrow = transforms_of(cl[f"/meshcat/{viz.PREFIX}/rod_force"])
    platform = transforms_of(cl[node("platform")])
    assert np.abs(arrow[:, :3, 3] - platform[:, :3, 3]).max() < 1e-12
    F = force[idx]
    direction = arrow[:, :3, 1]
    assert np.abs(direction - F / np.linalg.norm(F, axis=1)[:, None]).max() < 1e-12
    _, shaft = track(cl[f"/meshcat/{viz.PREFIX}/rod_force/shaft"], "scale")
    _, head = track(cl[f"/meshcat/{viz.PREFIX}/rod_force/head"], "scale")
    length = shaft[:, 1] + head[:, 1] * viz.ARROW_HEAD
    assert np.abs(length - FORCE_SCALE * np.linalg.norm(F, axis=1)).max() < 1e-12


# ------------------------------------------------------------------------------------------ rendering
SEEK = """<script>
(function seek() {
  var a = viewer.animator;
  var p = viewer.scene_tree.find(["meshcat", "deltarod", "robot", "platform", "platform_0", "<object>"]).object;
  if (a.duration > 0 && p.type === "Mesh") {
    setTimeout(function () { a.play(); a.seek(%s); a.pause(); }, 200);
  } else { setTimeout(seek, 50); }
})();
</script>"""


def _shoot(pages: dict[str, Path], out: Path) -> dict[str, np.ndarray]:
    from PIL import Image

    procs = {}
    for name, html in pages.items():
        profile = tempfile.mkdtemp(dir=out)
        procs[name] = subprocess.Popen(
            [
                str(CHROMIUM),
                "--headless",
                "--no-sandbox",
                "--use-gl=angle",
                "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--no-first-run",
                f"--user-data-dir={profile}",
                "--window-size=800,600",
                "--virtual-time-budget=5000",
                f"--screenshot={out / (name + '.png')}",
                html.resolve().as_uri(),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
    shots = {}
    for name, proc in procs.items():
        _, err = proc.communicate(timeout=90)
        png = out / (name + ".png")
        assert png.exists(), err.decode(errors="replace")[-2000:]
        shots[name] = np.asarray(Image.open(png).convert("RGB")).astype(int)
    return shots


def test_chromium_shows_the_robot_at_first_and_last_frames(tmp_path, ref, gate, q, page):
    if not CHROMIUM.exists():
        pytest.skip("/usr/bin/chromium is not installed (CI installs Debian's chromium)")
    _, html = page
    k = html.rfind("</body>")
    assert viz.empty_html(tmp_path / "empty.html") > 10_000  # the viewer alone, nothing drawn
    pages = {
        "first": tmp_path / "first.html",
        "last": tmp_path / "last.html",
        "hidden": tmp_path / "hidden.html",
    }
    pages["first"].write_text(html[:k] + SEEK % "0" + html[k:])
    pages["last"].write_text(html[:k] + SEEK % "a.duration" + html[k:])
    pages["hidden"].write_text(html[:k] + SEEK % "0" + HIDE + html[k:])
    shots = _shoot(pages, tmp_path)
    assert all(s.shape == (600, 800, 3) for s in shots.values())
    differ = lambda a, b: np.abs(shots[a] - shots[b]).max(axis=2) > 40  # noqa: E731
    first, last, moved = differ("first", "hidden").sum(), differ("last", "hidden").sum(), differ("first", "last").sum()
    print(f"\ndiffering pixels vs the scene without the robot: first frame {first}, last frame {last}; first vs last {moved}")
    assert first > 3000 and last > 3000
    assert moved > 500  # the robot did move
    # the camera frames the robot: its pixels (the first frame against the same page with the robot hidden) span
    # a box that fills at least a third of the view and lies inside it, clear of its edges
    rows, cols = np.nonzero(differ("first", "hidden"))
    top, bottom, left, right = rows.min(), rows.max(), cols.min(), cols.max()
    fill = (bottom - top + 1) * (right - left + 1) / (600 * 800)
    print(f"robot's box on the screen: rows {top}-{bottom}, columns {left}-{right}, {100 * fill:.0f} % of the view")
    assert fill >= 1 / 3
    assert top > 2 and left > 2 and bottom < 597 and right < 797


HIDE = """<script>
(function hide() {
  var n = viewer.scene_tree.find(["meshcat", "deltarod"]).object;
  if (viewer.animator.duration > 0) { setTimeout(function () { n.visible = false; viewer.set_dirty(); }, 300); }
  else { setTimeout(hide, 50); }
})();
</script>"""


def test_the_page_plays_on_open_and_loops(tmp_path, page):
    """Nobody clicks: two screenshots of the page as written, at different virtual times, differ where the robot is
    (the animation advances by itself); the clip is set to play and to repeat without end."""
    if not CHROMIUM.exists():
        pytest.skip("/usr/bin/chromium is not installed (CI installs Debian's chromium)")
    res, html = page
    (anim,) = [c for c in commands(html) if c["type"] == "set_animation"]
    assert anim["options"]["play"] is True and anim["options"]["repetitions"] == float("inf")
    assert 'id="deltarod-play"' in html and "playing on open, looping" in html
    path = tmp_path / "page.html"
    path.write_text(html)
    shots = {}

    def shot(budget: int) -> np.ndarray:
        if budget not in shots:
            out = tmp_path / f"at{budget}.png"
            browser.run(path, "--window-size=800,600", f"--screenshot={out}", budget_ms=budget)
            shots[budget] = np.asarray(Image.open(out).convert("RGB")).astype(int)
        return shots[budget]

    # a loaded machine may render few frames in a short budget: later pairs give it more virtual time
    for early, late in ((300, 900), (300, 1700), (700, 2600)):
        changed = int((np.abs(shot(early) - shot(late)).max(axis=2) > 40).sum())
        print(f"\npixels changed between {early / 1000} s and {late / 1000} s of virtual time: {changed}")
        if changed > 500:
            break
    assert changed > 500


# ------------------------------------------------------------------------------------------ live server
def _tree(pid: int) -> list[psutil.Process]:
    p = psutil.Process(pid)
    return [p] + p.children(recursive=True)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_live_server_is_local_and_gone_after(sig):
    proc = subprocess.Popen(
        [sys.executable, "-m", "deltarod", "viz", "--trajectory", "gate", "--color-by", "reference"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    lines: queue.Queue = queue.Queue()
    reader = threading.Thread(target=lambda: [lines.put(ln) for ln in proc.stdout], daemon=True)
    reader.start()
    try:
        url = None
        while url is None:
            line = lines.get(timeout=30)
            m = re.search(r"(http://\S+)", line)
            url = m.group(1) if m else None
        port = int(re.search(r":(\d+)/", url).group(1))
        assert url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(url, timeout=10) as r:  # the page is served, with the caption of the HTML pages
            body = r.read()
            assert r.status == 200 and b"MeshCat" in body
            assert b'id="deltarod-legend"' in body and b"played live by deltarod" in body and b"arm torque" in body
        tree = _tree(proc.pid)
        assert len(tree) == 2  # the command and its meshcat server
        listening = [c.laddr for p in tree for c in p.net_connections(kind="inet") if c.status == psutil.CONN_LISTEN]
        assert {a.port for a in listening} >= {port} and len(listening) == 2  # HTTP and ZeroMQ
        assert all(a.ip == "127.0.0.1" for a in listening), listening
        children = [p.pid for p in tree[1:]]
        proc.send_signal(sig)
        assert proc.wait(timeout=15) == 128 + sig  # stopped by a signal: the shell's status, 130 or 143
        reader.join(timeout=5)
        assert "stopped" in "".join(lines.queue)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert not [pid for pid in children if psutil.pid_exists(pid)]
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection(("127.0.0.1", port), timeout=5).close()


# ------------------------------------------------------------------------------------------ command line
def test_cli_html_and_errors(tmp_path):
    out = tmp_path / "v.html"
    res = CliRunner().invoke(main, ["viz", "--trajectory", "gate", "--html", str(out), "--color-by", "reference", "--fps", "30"])
    assert res.exit_code == 0, res.output
    assert "19 frames at 30 fps" in res.output and "N·m" in res.output
    assert len(clips(commands(out.read_text()))[node("platform")]["tracks"][0]["keys"]) == 19
    assert not [
        p
        for p in psutil.Process().children(recursive=True)  # the temporary server is gone
        if "meshcat_bridge" in " ".join(p.cmdline())
    ]
    for args, message in (
        (["--loop"], "--loop applies to the live viewer only"),
        (["--speed", "0"], "speed factor must be positive"),
        (["--fps", "-1"], "frame rate must be positive"),
    ):
        res = CliRunner().invoke(main, ["viz", "--trajectory", "gate", "--html", str(tmp_path / "x.html"), *args])
        assert res.exit_code == 2 and message in res.output, res.output
    assert not (tmp_path / "x.html").exists()
    paper = ["viz", "--trajectory", "gate", "--html", str(tmp_path / "p.html"), "--color-by", "difference", "--rod-force"]
    res = CliRunner().invoke(main, paper)
    if importlib.util.find_spec("deltarod.models.paper_model") is None:
        assert res.exit_code == 2 and "needs the paper's model (deltarod.models.paper_model)" in res.output
    else:
        assert res.exit_code == 0, res.output


def test_meshcats_import_warning_is_not_shown(tmp_path):
    """meshcat imports zmq.eventloop.ioloop, which pyzmq deprecates with a DeprecationWarning at import: with
    warnings on (-W default), ``deltarod viz`` refusing a request prints its one error line and nothing else, and
    the server's child (its imports, run by path as the server runs it) prints nothing. Fresh processes: this one
    has imported meshcat already, and the warning comes once, at the import. The probe sees the warning when
    meshcat is imported bare."""
    run = lambda *args: subprocess.run([sys.executable, "-W", "default", *args], capture_output=True, text=True, timeout=120)  # noqa: E731
    bare = run("-c", "import meshcat")
    assert "zmq.eventloop.ioloop is deprecated" in bare.stderr, bare.stderr
    refused = run("-m", "deltarod", "viz", "--trajectory", "gate", "--speed", "1e-300", "--html", str(tmp_path / "v.html"))
    assert refused.returncode == 2 and refused.stdout == ""
    assert refused.stderr.splitlines() == [refused.stderr.strip()] and "deltarod: error: " in refused.stderr, refused.stderr
    child = run("-c", f"import runpy; runpy.run_path({str(viz.BRIDGE)!r})")  # not as __main__: imports, no server
    assert child.returncode == 0 and child.stdout == child.stderr == "", child.stderr


def test_reading_the_servers_output_does_not_move_its_writes():
    """The child prints its two URLs through the same open file the parent reads (one shared offset): reading must
    leave that offset where the child's next write goes, or a read between its two lines sends the second over the
    first (the server then never seen to start: a timeout, seen once in CI). Here the offset is put mid-file, as
    between a child's writes, and read: it stays, and what the child writes next lands after the first line."""
    srv = viz.Server()
    srv._log = tempfile.TemporaryFile()
    try:
        fd = srv._log.fileno()
        os.write(fd, b"zmq_url=tcp://127.0.0.1:6000\n")
        assert srv._output() == "zmq_url=tcp://127.0.0.1:6000\n"
        assert os.lseek(fd, 0, os.SEEK_CUR) == 29  # the child's offset, untouched by the read
        os.lseek(fd, 8, os.SEEK_SET)
        srv._output()
        assert os.lseek(fd, 0, os.SEEK_CUR) == 8  # wherever it is
        os.lseek(fd, 29, os.SEEK_SET)
        os.write(fd, b"web_url=http://127.0.0.1:7000/static/\n")
        assert srv._output().splitlines() == ["zmq_url=tcp://127.0.0.1:6000", "web_url=http://127.0.0.1:7000/static/"]
    finally:
        srv._log.close()
        srv._log = None
