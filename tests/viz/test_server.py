"""The meshcat server: loopback only, usable, stopped with its owner."""

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time

import psutil
import pytest

from workbench.design import generate_column, preset
from workbench.viz.scene import ColumnScene
from workbench.viz.server import MeshcatServer, ViewerGone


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



def _within(seconds: float, fn, *args):
    """fn(*args) in a thread: its result or its exception, or a failure where it takes longer
    (a view that waits for ever would hang the test run rather than fail it)."""
    out = {}

    def run():
        try:
            out["value"] = fn(*args)
        except BaseException as exc:  # handed to the test
            out["error"] = exc

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), f"still waiting after {seconds} s"
    if "error" in out:
        raise out["error"]
    return out.get("value")


def test_a_view_whose_server_stopped_or_hangs_raises_rather_than_waits_for_ever():
    # meshcat's request socket waits for each reply without end: a designer's analysis landing
    # after its server stopped blocked that thread and the interpreter's exit for good
    column = generate_column(preset("square", layers=2))
    with MeshcatServer() as server:
        vis = server.visualizer(timeout_s=0.5)
        scene = ColumnScene(vis).setup()
        scene.show_column(column)
        os.kill(server.proc.pid, signal.SIGSTOP)  # a server that does not answer
        try:
            with pytest.raises(ViewerGone, match="did not answer within 0.5 s"):
                _within(5, scene.show_column, column)
        finally:
            os.kill(server.proc.pid, signal.SIGCONT)
        time.sleep(0.2)
        scene.show_column(column)  # the request after one that timed out is allowed: it draws again
        assert "<html" in vis.static_html().lower()
    with pytest.raises(ViewerGone, match="has stopped"):
        _within(5, scene.show_column, column)


def test_a_designer_whose_view_went_away_says_so_and_still_analyses():
    from workbench.viz.panel import DesignerPanel

    with MeshcatServer() as server:
        scene = ColumnScene(server.visualizer()).setup()
    # its first refresh draws on a stopped server
    panel = _within(30, DesignerPanel, scene, preset("parallel", layers=6))
    message = panel.message.value  # what happened and what to do, without a class name
    assert "The 3D view could not be updated:</b> the 3D viewer&#x27;s server (meshcat) has stopped" in message
    assert "up to date; run the designer's cell again" in message
    assert "ViewerGone" not in message and "Not applied" not in message
    assert panel.wait_for_analysis(60)  # the analysis lands (its colours cannot be drawn) and is shown
    assert panel.report.equilibrium is not None and "DOES NOT STAND dry" in panel.summary.value
    panel.controls["layers"].value = 5
    assert panel.wait_for_analysis(60) and panel.report.n_bricks == 40
    assert "The 3D view could not be updated" in panel.message.value
