"""Offscreen rendering (headless with MUJOCO_GL=egl), MP4 video and MuJoCo's live viewer.

`locoqp.simulation` sets MUJOCO_GL=egl when no display is present and MuJoCo has not been imported yet.
Video encoding uses the `imageio-ffmpeg` wheel (it ships an ffmpeg binary): ``pip install imageio-ffmpeg``.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np


class PlantRenderer:
    """Renders a plant from a camera that follows the robot's base (tracking camera)."""

    def __init__(self, plant, width: int = 640, height: int = 480, distance_m: float = 3.5,
                 azimuth_deg: float = 135.0, elevation_deg: float = -15.0):
        m = plant.model
        if width > m.vis.global_.offwidth or height > m.vis.global_.offheight:
            raise ValueError(f"renderer size {width}x{height} exceeds the offscreen buffer "
                             f"{m.vis.global_.offwidth}x{m.vis.global_.offheight}")
        self.plant = plant
        self.renderer = mujoco.Renderer(m, height=height, width=width)
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = plant.root_body_id
        cam.distance = distance_m
        cam.azimuth = azimuth_deg
        cam.elevation = elevation_deg
        self.camera = cam
        self.option = mujoco.MjvOption()
        self.option.geomgroup[:] = [1, 1, 1, 0, 0, 0]  # world, visuals, foot contacts; not collision geoms
        self.width, self.height = width, height

    def render(self) -> np.ndarray:
        """RGB image (height, width, 3) uint8 of the current state."""
        self.renderer.update_scene(self.plant.data, camera=self.camera, scene_option=self.option)
        return self.renderer.render()

    def close(self):
        self.renderer.close()


class VideoRecorder:
    """Record an MP4 of a plant at `fps` (frames taken on `capture()` calls when their time has come).

        with VideoRecorder(plant, "run.mp4") as rec:
            for k in range(n):
                plant.step(tau); rec.capture()
    """

    def __init__(self, plant, path, fps: int = 30, width: int = 640, height: int = 480, **camera):
        try:
            import imageio_ffmpeg  # optional at import time: only --video needs it (one clear error without it)
        except ImportError:
            raise ImportError("video recording needs the imageio-ffmpeg package: pip install imageio-ffmpeg") from None
        self.plant = plant
        self.path = str(path)
        self.fps = fps
        self.view = plant.renderer(width, height, **camera)  # MuJoCo's PlantRenderer, or Drake's VTK one
        self._writer = imageio_ffmpeg.write_frames(self.path, (width, height), fps=fps, codec="libx264",
                                                   pix_fmt_out="yuv420p", macro_block_size=8, quality=7)
        self._writer.send(None)
        self._next_t = plant.time
        self.n_frames = 0

    def capture(self, force: bool = False) -> bool:
        if not force and self.plant.time + 1e-12 < self._next_t:
            return False
        self._writer.send(np.ascontiguousarray(self.view.render()))
        self.n_frames += 1
        self._next_t += 1.0 / self.fps
        return True

    def close(self):
        if self._writer is not None:
            self._writer.close()
            self._writer = None
            self.view.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def launch_viewer(plant):
    """MuJoCo's passive viewer on the plant; raises RuntimeError without a display."""
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise RuntimeError("no display (DISPLAY/WAYLAND_DISPLAY unset): use PlantRenderer/VideoRecorder instead")
    import mujoco.viewer  # optional: loads GLFW, which needs a display

    return mujoco.viewer.launch_passive(plant.model, plant.data)
