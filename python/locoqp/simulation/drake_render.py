"""Offscreen rendering of a `DrakePlant` with Drake's VTK render engine (headless), for `VideoRecorder`.

The camera follows the robot's base as MuJoCo's tracking camera of `rendering.PlantRenderer` does: it looks
at the base origin p_WB from p_WB - distance * f, f = (cos el cos az, cos el sin az, sin el) (azimuth az and
elevation el in degrees). Drake's camera frame C has +z along the view direction, +x right and +y down.
"""

from __future__ import annotations

import math

import numpy as np

from .factory import SimulatorUnavailableError

RENDERER_NAME = "locoqp_vtk"


def add_renderer(scene_graph) -> None:
    """Give the scene graph a VTK render engine; SimulatorUnavailableError (one line) if VTK cannot start here."""
    from pydrake.geometry import MakeRenderEngineVtk, RenderEngineVtkParams

    try:
        scene_graph.AddRenderer(RENDERER_NAME, MakeRenderEngineVtk(RenderEngineVtkParams()))
    except Exception as exc:  # e.g. no OpenGL / EGL context on this machine
        raise SimulatorUnavailableError(f"Drake's VTK renderer does not run here ({exc}); run without --video") from None


def camera_pose_W(p_W_target, distance_m: float, azimuth_deg: float, elevation_deg: float):
    """X_WC of a camera at distance_m from p_W_target looking at it (see the module docstring)."""
    from pydrake.math import RigidTransform, RotationMatrix

    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    f = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    x = np.cross(f, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(f, x)
    return RigidTransform(RotationMatrix(np.column_stack([x, y, f])), np.asarray(p_W_target, float) - distance_m * f)


class DrakeRenderer:
    """``render() -> (height, width, 3) uint8`` of a `DrakePlant` built with visual_meshes=True."""

    def __init__(self, plant, width: int = 640, height: int = 480, distance_m: float = 3.5, azimuth_deg: float = 135.0,
                 elevation_deg: float = -15.0):
        from pydrake.geometry import ClippingRange, ColorRenderCamera, RenderCameraCore
        from pydrake.math import RigidTransform
        from pydrake.systems.sensors import CameraInfo

        if not plant._with_visuals:
            raise ValueError("DrakePlant.renderer needs a plant built with visual_meshes=True")
        self.plant = plant
        self.camera = ColorRenderCamera(RenderCameraCore(RENDERER_NAME, CameraInfo(width, height, math.radians(45.0)),
                                                         ClippingRange(0.05, 60.0), RigidTransform()), False)
        self.view = (distance_m, azimuth_deg, elevation_deg)
        self._sg_context = plant.scene_graph.GetMyContextFromRoot(plant.context)
        self.target_W = None  # (3,) m: a fixed point to look at instead of following the base


    def render(self) -> np.ndarray:
        p = self.plant
        p_WB = (p.plant.EvalBodyPoseInWorld(p.plant_context, p._root_body).translation() if self.target_W is None
                else self.target_W)
        query = p.scene_graph.get_query_output_port().Eval(self._sg_context)
        img = query.RenderColorImage(self.camera, p.scene_graph.world_frame_id(), camera_pose_W(p_WB, *self.view))
        return np.array(img.data[..., :3], dtype=np.uint8)

    def close(self):
        pass
