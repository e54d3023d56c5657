"""The simulated cell without ROS: a pybullet world with a table, packed or piled objects, and a depth camera.

:class:`SimWorld` owns the physics client (one per instance), the table and the world's numpy generator; it is put
together from three parts, each with its own module and explanation:

* :mod:`sim_bridge.sim.scene_building`: :class:`SceneConfig` and the scenes (VGN's packed and pile protocols,
  placement, settling, removal of objects outside the workspace);
* :mod:`sim_bridge.sim.scene_geometry`: :class:`SceneObject` and the ground truth (collision shapes, occupancy,
  surface samples);
* :mod:`sim_bridge.sim.camera`: :class:`NoiseConfig`, :class:`DepthFrame` and the depth camera (TinyRenderer, the
  "dex" noise model).

Every name is importable from here as before.
"""

from __future__ import annotations

import numpy as np
import pybullet as pb

from sim_bridge.sim import camera
from sim_bridge.sim.camera import DepthFrame, NoiseConfig
from sim_bridge.sim.geometry import CameraIntrinsics, WorkspaceConfig, transform_points
from sim_bridge.sim.scene_building import SceneBuilding, SceneConfig
from sim_bridge.sim.scene_geometry import SceneObject

__all__ = ["SceneConfig", "NoiseConfig", "DepthFrame", "SimWorld", "SceneObject"]

SIM_TIME_STEP_S = 1.0 / 240.0


class SimWorld(SceneBuilding):
    """A pybullet DIRECT world holding the table, the objects and the camera (one per instance).

    Scenes (``new_scene``, ``remove_object``, ``object_position_S``, ``remove_outside_workspace``) come from
    :class:`~sim_bridge.sim.scene_building.SceneBuilding`, the ground truth (``occupancy_S``, ``sample_surface_S``)
    from :class:`~sim_bridge.sim.scene_geometry.SceneGeometry`.

    Args:
        workspace: the workspace frame and size.
        seed: seed of the world's numpy generator (scenes, noise, viewpoints).
    """

    def __init__(self, workspace: WorkspaceConfig | None = None, seed: int = 0) -> None:
        self.workspace = workspace if workspace is not None else WorkspaceConfig()
        self.client = pb.connect(pb.DIRECT)
        self.rng = np.random.default_rng(seed)
        self.objects: dict[int, SceneObject] = {}
        self.table_id = -1
        self._reset_physics()

    # ------------------------------------------------------------------------------------------- lifecycle
    def close(self) -> None:
        """Disconnect the physics client."""
        if self.client >= 0:
            pb.disconnect(physicsClientId=self.client)
            self.client = -1

    def __enter__(self) -> "SimWorld":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _reset_physics(self) -> None:
        pb.resetSimulation(physicsClientId=self.client)
        # contact pairs in a fixed order: a trial re-run from the same snapshot then gives the same outcome
        # (measured: 1 of 200 trials flipped in 3 re-runs without it, 0 of 200 with it; docs/data_engine.md)
        pb.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=self.client)
        pb.setGravity(0.0, 0.0, -9.81, physicsClientId=self.client)
        pb.setTimeStep(SIM_TIME_STEP_S, physicsClientId=self.client)
        self.objects.clear()
        ws = self.workspace
        half = np.array([0.6, 0.6, 0.025])
        # The table: a thick box whose top is the table plane (z_S = table height), larger than the workspace.
        top_W = transform_points(ws.T_WS, np.array([[0.5 * ws.size_m, 0.5 * ws.size_m, ws.table_height_S_m]]))[0]
        shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half.tolist(), physicsClientId=self.client)
        visual = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half.tolist(), rgbaColor=[0.6, 0.6, 0.6, 1],
                                      physicsClientId=self.client)
        self.table_id = pb.createMultiBody(0.0, shape, visual, (top_W - np.array([0.0, 0.0, half[2]])).tolist(),
                                           physicsClientId=self.client)
        pb.changeDynamics(self.table_id, -1, lateralFriction=1.0, physicsClientId=self.client)

    def step(self, n: int = 1) -> None:
        """Advance the simulation by n steps of 1/240 s."""
        for _ in range(n):
            pb.stepSimulation(physicsClientId=self.client)

    def settle(self, duration_s: float, max_speed_m_s: float = 0.01) -> None:
        """Step until every object is slower than max_speed (checked each 0.1 s) or for duration_s at most."""
        check_every = max(1, int(0.1 / SIM_TIME_STEP_S))
        for _ in range(max(1, int(duration_s / SIM_TIME_STEP_S / check_every))):
            self.step(check_every)
            speeds = [np.linalg.norm(pb.getBaseVelocity(b, physicsClientId=self.client)[0]) for b in self.objects]
            if not speeds or max(speeds) < max_speed_m_s:
                break

    # ----------------------------------------------------------------------------------------------- camera
    def render_depth(self, intrinsics: CameraIntrinsics, T_WC: np.ndarray, noise: NoiseConfig | None = None) -> DepthFrame:
        """Render a metric depth frame (float32 metres, 0 = no reading) with its ground-truth object mask.

        See :func:`sim_bridge.sim.camera.render_depth`; the noise is drawn from the world's generator.
        """
        return camera.render_depth(self.client, intrinsics, T_WC, list(self.objects), noise, self.rng)

    # ------------------------------------------------------------------------------------------------ state
    def save_state(self) -> int:
        """pybullet snapshot id (valid while no body is added or removed)."""
        return pb.saveState(physicsClientId=self.client)

    def restore_state(self, state_id: int) -> None:
        """Restore a snapshot taken by save_state."""
        pb.restoreState(stateId=state_id, physicsClientId=self.client)
