"""meshcat's server in a child process bound to 127.0.0.1 (:mod:`deltarod.viz.meshcat_bridge`), and the live
viewer that plays the frames on it in real time."""

from __future__ import annotations

import atexit
import contextlib
import io
import os
import signal
import subprocess
import sys
import tempfile
import time
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import meshcat
import numpy as np
import zmq

from ..core import limits, optional
from ..core.errors import DeltarodError
from ..core.signals import raising
from .drawing import _pose, _Sink, decorate, draw, show_frame
from .geometry import _vis
from .legend import legend_html
from .timeline import DEFAULT_FPS, frames, range_text

#: Host every server of this module binds to. Not configurable on purpose.
HOST = "127.0.0.1"
#: The meshcat server's program (a child process, run by its path: it imports meshcat only). argv: host, parent pid.
BRIDGE = Path(__file__).resolve().with_name("meshcat_bridge.py")


class Server:
    """meshcat's server in a child process, bound to 127.0.0.1 only (ZeroMQ and HTTP). Use as a context
    manager; :meth:`close` stops and reaps the child (also run at interpreter exit)."""

    def __init__(self, timeout: float = 30.0, caption: str = ""):
        self.timeout = timeout
        self.caption = caption  # HTML put into the viewer's page (the live viewer's caption)
        self._caption_file: typing.IO[bytes] | None = None
        self.proc: subprocess.Popen | None = None
        self.zmq_url = self.web_url = ""
        self._log: typing.IO[bytes] | None = None
        self._sockets: list = []

    # -- life cycle
    def start(self) -> Server:
        if self.proc is not None:
            return self
        self._log = tempfile.TemporaryFile()
        atexit.register(self.close)
        argv = [sys.executable, "-u", str(BRIDGE), HOST, str(os.getpid())]
        if self.caption:
            self._caption_file = tempfile.NamedTemporaryFile(suffix=".html")
            self._caption_file.write(self.caption.encode("utf-8"))
            self._caption_file.flush()
            argv.append(self._caption_file.name)
        try:
            self.proc = subprocess.Popen(
                argv,
                stdin=subprocess.DEVNULL,
                stdout=self._log,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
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
        """What the child printed so far. Read with ``pread``: the child writes through the same open file, whose
        offset a ``seek`` here would move back, so that its next line would overwrite the one before (its
        ``zmq_url`` lost under ``web_url``, and the server never seen to start)."""
        if self._log is None:
            return ""
        fd = self._log.fileno()
        return os.pread(fd, os.fstat(fd).st_size, 0).decode("utf-8", "replace")

    def _check_host(self) -> None:
        for url in (self.zmq_url, self.web_url):
            host = urlparse(url).hostname
            if host != HOST:
                raise DeltarodError(f"the meshcat server is on {host!r}, not {HOST}: refusing it ({url})")
        psutil = optional.available("psutil")
        if psutil is None:  # pragma: no cover - psutil is only a cross-check
            return
        if self.proc is None:  # pragma: no cover - called after start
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
        for f in (self._log, self._caption_file):
            if f is not None:
                f.close()
        self._log = self._caption_file = None
        atexit.unregister(self.close)

    def __enter__(self) -> Server:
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


def live(
    model,
    q: np.ndarray,
    t: np.ndarray,
    *,
    speed: float = 1.0,
    loop: bool = False,
    fps: float = DEFAULT_FPS,
    torque: np.ndarray | None = None,
    tau_max: float | None = None,
    rod_force: np.ndarray | None = None,
    force_scale: float | None = None,
    wait_for_browser: bool = True,
    out: Callable[[str], Any] = lambda s: print(s, flush=True),
    max_samples: int = limits.MAX_FRAMES,
    title: str | None = None,
) -> bool:
    """Serve the scene on 127.0.0.1 (the page with the same caption and colour bar as :func:`static_html`'s, titled
    ``title``), print the URL (through ``out``), wait for a browser (unless told not to; then say that one opened
    the page), then play the frames in real time (``speed`` times real time; forever with ``loop``).

    Ctrl-C (SIGINT) or SIGTERM stops it; the server process is always stopped and reaped before returning.
    Returns True if interrupted, False if the playback ended."""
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

    with raising():  # SIGINT, SIGTERM raise (a KeyboardInterrupt), so that clean-up runs
        try:
            with Server(caption=legend_html(fr, title, live=True)) as server, _talking_to(server):
                vis = server.visualizer()
                decorate(vis, fr)
                draw(vis, fr)
                show_frame(vis, fr, 0)
                out(f"meshcat: {server.web_url} (listening on {HOST} only; Ctrl-C to stop)")
                if fr.tau_max is not None:
                    out(range_text(fr.tau_max))
                if wait_for_browser:
                    out("waiting for a browser to open the page...")
                    server.wait_for_browser(vis)
                    out("a browser opened the page: playing" + (" in a loop" if loop else ""))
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
