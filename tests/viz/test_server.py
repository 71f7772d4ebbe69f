"""The meshcat server: loopback only, usable, stopped with its owner."""

import subprocess
import sys
import textwrap
import time

import psutil

from workbench.design import generate_column, preset
from workbench.viz.scene import ColumnScene
from workbench.viz.server import MeshcatServer


def _listening_addresses(pid):
    return {c.laddr.ip for c in psutil.Process(pid).net_connections(kind="inet") if c.status == psutil.CONN_LISTEN}


def test_server_binds_loopback_and_serves_a_scene():
    with MeshcatServer() as server:
        assert server.zmq_url.startswith("tcp://127.0.0.1:") and server.web_url.startswith("http://127.0.0.1:")
        deadline = time.monotonic() + 5
        while len(_listening_addresses(server.proc.pid)) == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _listening_addresses(server.proc.pid) == {"127.0.0.1"}
        vis = server.visualizer()
        ColumnScene(vis).setup().show_column(generate_column(preset("square", layers=2)))
        html = vis.static_html()
        assert "<html" in html.lower() and len(html) > 10_000
        pid = server.proc.pid
    assert not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE


def test_server_dies_with_a_killed_parent():
    code = textwrap.dedent(
        """
        from workbench.viz.server import shared_server
        s = shared_server()
        print(s.proc.pid, flush=True)
        import time; time.sleep(60)
        """
    )
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    child_pid = int(parent.stdout.readline())
    assert psutil.pid_exists(child_pid)
    parent.kill()  # like nbval killing a kernel: no atexit hooks run
    parent.wait()
    deadline = time.monotonic() + 10
    while psutil.pid_exists(child_pid) and psutil.Process(child_pid).status() != psutil.STATUS_ZOMBIE:
        assert time.monotonic() < deadline, "meshcat server outlived its killed parent"
        time.sleep(0.1)
