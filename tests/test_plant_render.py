"""Offscreen rendering and MP4 recording (headless: MUJOCO_GL=egl). Skipped where no GL backend works."""

import numpy as np
import pytest

from locoqp.robots import Robot
from locoqp.simulation import Plant


@pytest.fixture(scope="module")
def plant():
    return Plant(Robot.load("atlas"), visual_meshes=False)


@pytest.fixture(scope="module")
def view(plant):
    try:
        return plant.renderer(160, 120)
    except Exception as e:  # no EGL/OSMesa on this machine
        pytest.skip(f"offscreen rendering unavailable: {e}")


def test_tracking_camera_renders_the_robot(plant, view):
    img = view.render()
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    # the robot (orange links) is in the middle of the frame
    centre = img[30:90, 50:110].reshape(-1, 3).astype(int)
    orange = (centre[:, 0] > 150) & (centre[:, 1] < 140) & (centre[:, 2] < 80)
    assert orange.mean() > 0.02


def test_video_recorder_writes_frames_at_its_rate(plant, view, tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    from locoqp.simulation.rendering import VideoRecorder

    plant.reset()
    path = tmp_path / "clip.mp4"
    with VideoRecorder(plant, path, fps=20, width=160, height=120) as rec:
        for _ in range(200):  # 0.2 s at 1 kHz
            plant.step(np.zeros(plant.robot.nu))
            rec.capture()
    assert rec.n_frames == 5  # at t = 0.001 (first capture), 0.05, 0.10, 0.15, 0.20
    assert path.stat().st_size > 1000


def test_headless_backend_is_chosen_before_any_subpackage_imports_mujoco():
    """MuJoCo fixes its GL backend at import; `locoqp.robots` imports it (MJCF input) before `locoqp.simulation`
    does, so the EGL default must come from the package root. Without it the render tests above skip and `--video`
    fails on a headless machine."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "MUJOCO_GL")}
    code = "import sys, os, locoqp.robots; print('mujoco' in sys.modules, os.environ.get('MUJOCO_GL'))"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
    assert out.split() == ["True", "egl"]
