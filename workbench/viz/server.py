"""A meshcat server owned by this Python process, bound to 127.0.0.1.

Start it with :func:`shared_server` (one per kernel, reused when cells run again) or use
:class:`MeshcatServer` as a context manager. The subprocess dies with its parent (Linux parent
death signal) and is stopped at interpreter exit, so a killed kernel leaves nothing running.
"""

from __future__ import annotations

import atexit
import os
import socket
import subprocess
import sys
import time

_SERVER_MODULE = "workbench.viz._meshcat_main"
#: How long a visualizer waits for the server to take one command: far longer than any scene
#: takes (a 10,000-brick column's mesh: 15 to 20 ms), so only a server that hangs reaches it.
VIEW_TIMEOUT_S = 10.0


class ViewerGone(RuntimeError):
    """The meshcat server a visualizer talks to has stopped, or did not answer in time."""


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class MeshcatServer:
    """A meshcat ZMQ/websocket bridge subprocess on 127.0.0.1."""

    def __init__(self, start_timeout_s: float = 20.0):
        self.start_timeout_s = start_timeout_s
        self.proc: subprocess.Popen | None = None
        self.zmq_url = ""
        self.web_url = ""

    @property
    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def start(self) -> "MeshcatServer":
        if self.running:
            return self
        zmq_port, web_port = _free_port(), _free_port()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", _SERVER_MODULE, "--zmq-port", str(zmq_port), "--web-port", str(web_port),
             "--parent-pid", str(os.getpid())],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL, text=True,
        )
        deadline = time.monotonic() + self.start_timeout_s
        urls = {}
        while len(urls) < 2:
            line = self.proc.stdout.readline()
            if not line:
                self.stop()
                raise RuntimeError("the meshcat server exited before it was ready")
            key, _, value = line.strip().partition("=")
            if key in ("zmq_url", "web_url"):
                urls[key] = value
            if time.monotonic() > deadline:
                self.stop()
                raise RuntimeError(f"the meshcat server did not start within {self.start_timeout_s} s")
        self.proc.stdout.close()
        self.zmq_url, self.web_url = urls["zmq_url"], urls["web_url"]
        atexit.register(self.stop)
        return self

    def visualizer(self, timeout_s: float = VIEW_TIMEOUT_S):
        """A ``meshcat.Visualizer`` connected to this server whose commands raise
        :class:`ViewerGone` once the server has stopped, or when it does not answer within
        ``timeout_s``, rather than wait for it for ever. meshcat's request socket waits for each
        reply without end: a view updated after its server stopped (a designer's analysis that
        lands late) blocked that thread, and the interpreter's exit behind it, for good."""
        import io
        from contextlib import redirect_stdout

        import meshcat
        import zmq

        self.start()
        with redirect_stdout(io.StringIO()):  # it prints the URL; the panel shows the view instead
            vis = meshcat.Visualizer(zmq_url=self.zmq_url)
        window, timeout_ms = vis.window, max(1, int(round(1e3 * timeout_s)))
        for option, value in ((zmq.RCVTIMEO, timeout_ms), (zmq.SNDTIMEO, timeout_ms), (zmq.LINGER, 0),
                              (zmq.REQ_RELAXED, 1), (zmq.REQ_CORRELATE, 1)):
            window.zmq_socket.setsockopt(option, value)  # relaxed: a request after one timed out is allowed

        def bounded(command, send=window.send):
            if not self.running:
                raise ViewerGone("the 3D viewer's server (meshcat) has stopped")
            try:
                return send(command)
            except zmq.Again:
                raise ViewerGone(f"the 3D viewer's server (meshcat) did not answer within {timeout_s:g} s") from None

        window.send = bounded
        return vis

    def stop(self) -> None:
        proc, self.proc = self.proc, None
        if proc is None:
            return
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)

    def __enter__(self) -> "MeshcatServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


_shared: MeshcatServer | None = None


def shared_server() -> MeshcatServer:
    """The kernel's meshcat server, started on first use."""
    global _shared
    if _shared is None or not _shared.running:
        _shared = MeshcatServer().start()
    return _shared
