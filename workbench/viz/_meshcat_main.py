"""Entry point of the meshcat server subprocess started by :mod:`workbench.viz.server`.

meshcat's own ``meshcat-server`` listens for browsers on every interface and writes to pipes that
nobody reads; this one binds the web server to 127.0.0.1, silences its output once the URLs are
printed, and dies with the process that started it.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import signal
import sys

PR_SET_PDEATHSIG = 1


def _die_with_parent(parent_pid: int) -> None:
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:  # not Linux: the parent's atexit hook still stops us
        pass
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        sys.exit(0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--zmq-port", type=int, required=True)
    ap.add_argument("--web-port", type=int, required=True)
    ap.add_argument("--parent-pid", type=int, required=True)
    args = ap.parse_args()
    _die_with_parent(args.parent_pid)
    signal.signal(signal.SIGTERM, lambda *_: os._exit(0))

    import tornado.web

    listen = tornado.web.Application.listen

    def loopback_listen(self, port, address="127.0.0.1", **kwargs):
        return listen(self, port, address="127.0.0.1", **kwargs)

    tornado.web.Application.listen = loopback_listen
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    bridge = ZMQWebSocketBridge(zmq_url=f"tcp://127.0.0.1:{args.zmq_port}", host="127.0.0.1", port=args.web_port)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    bridge.run()


if __name__ == "__main__":
    main()
