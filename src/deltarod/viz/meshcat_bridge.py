"""meshcat's server bound to one host: the child process that :class:`deltarod.viz.Server` starts.

Run by its path, ``python meshcat_bridge.py HOST PARENT_PID [CAPTION_FILE]`` (so that the child imports meshcat only, not
deltarod): meshcat's ``ZMQWebSocketBridge`` with both its ZeroMQ and its HTTP sockets bound to HOST (meshcat's
own binds its HTTP port on every interface: tornado's ``listen(port)`` with no address). The child ends with its
parent (Linux ``PR_SET_PDEATHSIG``), prints ``zmq_url=...`` and ``web_url=...`` and serves until stopped. It
also fixes meshcat's "wait for a browser" reply, which otherwise leaves the server deaf to the next request, and
serves the viewer's page with deltarod's caption (the HTML of CAPTION_FILE) in it.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import warnings

import tornado.routing
import tornado.web

# zmqserver imports zmq.eventloop.ioloop, deprecated by pyzmq >= 17 with a DeprecationWarning at import: meshcat's,
# and noise in this child's output, which a failed start quotes (filtered as in deltarod/viz/__init__.py, which this
# program, importing meshcat alone, cannot import)
with warnings.catch_warnings():
    warnings.filterwarnings("ignore", message="zmq.eventloop.ioloop is deprecated", category=DeprecationWarning)
    from meshcat.servers import zmqserver


class Page(tornado.web.RequestHandler):
    """meshcat's viewer page with deltarod's caption inserted (the same as on the HTML pages)."""

    def initialize(self, snippet: str):
        self.snippet = snippet

    def get(self, *_):
        with open(os.path.join(zmqserver.VIEWER_ROOT, zmqserver.VIEWER_HTML), encoding="utf-8") as f:
            html = f.read()
        k = html.rfind("</body>")
        self.set_header("Cache-Control", "no-store")
        self.write(html[:k] + self.snippet + html[k:] if k >= 0 else html + self.snippet)


class Bridge(zmqserver.ZMQWebSocketBridge):
    """meshcat's bridge with its HTTP server listening on ``host`` only (its ZeroMQ socket already is), serving its
    page with ``snippet`` (HTML) inserted."""

    def __init__(self, *args, snippet: str = "", **kwargs):
        self.snippet = snippet
        super().__init__(*args, **kwargs)

    def make_app(self):
        app = super().make_app()
        if self.snippet:
            app.wildcard_router.rules.insert(
                0, tornado.routing.Rule(tornado.routing.PathMatches(r"/static/(index\.html)?$"), Page, {"snippet": self.snippet})
            )
        listen = app.listen

        def listen_on_host(port, **kwargs):
            kwargs["address"] = self.host
            return listen(port, **kwargs)

        app.listen = listen_on_host
        return app

    def wait_for_websockets(self):
        # meshcat sends this late reply on the bare socket, outside the ZMQStream, whose edge-triggered
        # poller then misses the next request (the client hangs): reply through the stream
        if len(self.websocket_pool) > 0:
            self.zmq_stream.send(b"ok")
        else:
            self.ioloop.call_later(0.1, self.wait_for_websockets)


def main(argv: list[str]) -> None:
    """Serve on ``argv[0]`` (the host) while the process ``argv[1]`` (the parent's pid) lives; ``argv[2]``, if
    given, is a file whose HTML goes into the viewer's page (the caption)."""
    host, parent = argv[0], int(argv[1])
    snippet = ""
    if len(argv) > 2:
        with open(argv[2], encoding="utf-8") as f:
            snippet = f.read()
    try:
        ctypes.CDLL(None).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG: end with the parent
    except Exception:  # noqa: BLE001 - not Linux: the parent stops the child itself
        pass
    if os.getppid() != parent:
        sys.exit(0)
    bridge = Bridge(host=host, snippet=snippet)
    print("zmq_url=" + bridge.zmq_url, flush=True)
    print("web_url=" + bridge.web_url, flush=True)
    bridge.run()


if __name__ == "__main__":
    main(sys.argv[1:])
