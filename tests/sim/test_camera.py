import numpy as np
import pytest

from workbench.perception.camera import backproject_depth, transform_points
from workbench.sim.camera import DepthCamera
from workbench.sim.camera_model import CameraSpec, depth_buffer_to_m, intrinsics_K
from workbench.sim.world import SimWorld


def test_depth_buffer_conversion_inverts_the_projection():
    near, far = 0.05, 1.5
    z = np.array([0.1, 0.4, 1.2])
    d = (far / (far - near)) * (1 - near / z)  # OpenGL depth of a point at z-depth z
    assert np.allclose(depth_buffer_to_m(d, near, far), z)
    assert np.isnan(depth_buffer_to_m(1.0, near, far))


def test_principal_point_follows_the_renderer():
    spec = CameraSpec(width_px=640, height_px=480)
    K_tiny, K_egl = intrinsics_K(spec, "tiny"), intrinsics_K(spec, "egl")
    assert K_egl[0, 2] == 320.0 and K_egl[1, 2] == 240.0
    assert K_tiny[0, 2] == 320.5 and K_tiny[1, 2] == 239.5
    assert K_tiny[0, 0] == K_tiny[1, 1] == pytest.approx(618.62)


@pytest.mark.parametrize("offset", [(0.0, 0.0), (0.07, 0.07)])
@pytest.mark.parametrize("renderer", ["tiny", "egl"])
def test_K_reproduces_known_geometry(renderer, offset):
    """A brick at a known pose, rendered and back-projected with our K and cam2world, comes
    back where it is: top-face centroid within 0.5 mm, depth within 0.2 mm."""
    try:
        world = SimWorld(renderer=renderer)
    except RuntimeError:
        pytest.skip("EGL renderer not available")
    try:
        for yaw, centre in ((0.0, (0.31, -0.395)), (0.7, (0.27, -0.43))):
            body = world.spawn_brick([centre[0], centre[1], 0.0125], yaw)
            camera = DepthCamera(world, CameraSpec(target_m=(0.3, -0.4, 0.0), offset_xy_m=offset,
                                                   depth_noise_m=0.0))
            frame = camera.capture()
            np.testing.assert_allclose(frame.cam2world[:3, 3], (0.3 + offset[0], -0.4 + offset[1], 0.45))
            points, _, _ = backproject_depth(frame.depth_m, frame.K)
            points = transform_points(frame.cam2world, points)
            top = points[np.abs(points[:, 2] - 0.025) < 0.002]
            ground = points[np.abs(points[:, 2]) < 0.002]
            assert len(top) > 1000
            assert np.linalg.norm(top[:, :2].mean(axis=0) - centre) < 0.0005
            assert abs(np.median(top[:, 2]) - 0.025) < 0.0002
            assert abs(np.median(ground[:, 2])) < 0.0002
            # the top face spans the brick: extent along its long axis about 0.10 m
            axis = np.array([np.cos(yaw), np.sin(yaw)])
            span = np.ptp((top[:, :2] - centre) @ axis)
            assert abs(span - 0.10) < 0.003
            world.remove(body)
    finally:
        world.close()


def test_blank_frame_has_no_readings():
    with SimWorld(renderer="tiny") as world:
        frame = DepthCamera(world, CameraSpec(target_m=(0.0, 0.0, 0.0))).capture(blank=True)
        assert np.all(np.isnan(frame.depth_m))
        assert frame.depth_m.shape == (480, 640)


@pytest.mark.parametrize("renderer", ["tiny", "egl"])
def test_window_readout_is_the_crop_of_the_full_frame(renderer):
    """An AOI frame has the full frame's pixels there and the K that back-projects them alike."""
    try:
        world = SimWorld(renderer=renderer)
    except RuntimeError:
        pytest.skip("EGL renderer not available")
    try:
        world.spawn_brick([0.31, -0.395, 0.0125], 0.4)
        # straight above: no side face in view, whose depths change so fast across a pixel
        # that EGL's float32 frustum puts crop and window 1e-4 m apart there
        camera = DepthCamera(world, CameraSpec(target_m=(0.3, -0.4, 0.0), offset_xy_m=(0.0, 0.0),
                                               depth_noise_m=0.0))
        full = camera.capture()
        for window in ((140, 340, 220, 420), (0, 100, 540, 640), (5, 6, 7, 9)):
            r0, r1, c0, c1 = window
            part = camera.capture(window_px=window)
            assert part.window_px == window and part.depth_m.shape == (r1 - r0, c1 - c0)
            crop = full.depth_m[r0:r1, c0:c1]
            assert np.array_equal(np.isnan(part.depth_m), np.isnan(crop))
            assert np.nanmax(np.abs(part.depth_m - crop), initial=0.0) < 1e-5
            points_part, _, _ = backproject_depth(part.depth_m, part.K)
            points_crop, _, _ = backproject_depth(crop, np.array([[1, 0, -c0], [0, 1, -r0], [0, 0, 1.0]]) @ full.K)
            assert np.allclose(points_part, points_crop, atol=1e-5)
        assert full.window_px == (0, 480, 0, 640)
        for bad in ((0, 0, 0, 10), (-1, 10, 0, 10), (0, 481, 0, 10), (0, 10, 600, 641)):
            with pytest.raises(ValueError, match="window_px must be"):
                camera.capture(window_px=bad)
    finally:
        world.close()


def test_the_egl_renderer_prints_nothing_on_the_process_streams():
    """Mesa says "ven = Mesa/X.org" from one of the first EGL frames and the plugin "Destroy EGL
    OpenGL window." when it goes, from C, into the process' stdout (a notebook's stderr): a
    fresh process that draws frames and closes the world prints none of it."""
    import subprocess
    import sys

    code = ("from workbench.sim.world import SimWorld\n"
            "from workbench.sim.camera import DepthCamera\n"
            "from workbench.sim.camera_model import CameraSpec\n"
            "w = SimWorld(renderer='auto')\n"
            "print('RENDERER', w.renderer, flush=True)\n"
            "cam = DepthCamera(w, CameraSpec())\n"
            "[cam.capture() for _ in range(3)]\n"
            "w.close()\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    if "RENDERER egl" not in out.stdout:
        pytest.skip("no EGL on this machine: the TinyRenderer prints nothing")
    printed = (out.stdout + out.stderr).replace("RENDERER egl\n", "")
    assert "ven =" not in printed and "EGL" not in printed, printed
