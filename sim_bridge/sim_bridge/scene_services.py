"""sim_node's scene services: ``/sim/new_scene`` (bayesgrasp_interfaces/srv/NewScene) and ``/sim/scene_status``.

:class:`SceneServices` builds scenes in the :class:`sim_bridge.sim.cell.SimCell` and answers for them. A NewScene
request's empty fields (``scene_type``, ``object_set``, zero ``num_objects``) take the node's parameters; a negative
``seed`` takes the next one of the node's own sequence (``seed``, ``seed + 1``, ...; the first scene, built at start,
takes ``seed``). A bad request (unknown object set, more than :data:`MAX_SCENE_OBJECTS` objects) is answered with
``success = false`` and the reason, logged, and leaves the current scene as it is.
"""

from __future__ import annotations

from collections.abc import Callable

import pybullet
from rclpy.node import Node

from bayesgrasp_interfaces.srv import NewScene, SceneStatus
from sim_bridge.sim.cell import SimCell
from sim_bridge.sim.world import SceneConfig

__all__ = ["MAX_SCENE_OBJECTS", "SceneServices"]

MAX_SCENE_OBJECTS = 20
"""Objects a NewScene request may ask for (placement tries grow with N; the cell uses 5)."""


class SceneServices:
    """The scene services of ``node`` over ``cell``; ``default_scene`` fills a request's empty fields."""

    def __init__(self, node: Node, cell: SimCell, default_scene: SceneConfig, first_seed: int) -> None:
        self.node = node
        self.cell = cell
        self.scene = default_scene
        self.next_seed = first_seed
        self._cancel_motion: Callable[[str], None] = lambda reason: None

    def take_seed(self) -> int:
        """The next seed of the node's sequence."""
        seed = self.next_seed
        self.next_seed += 1
        return seed

    def serve(self, new_scene_service: str, scene_status_service: str, cancel_motion: Callable[[str], None]) -> None:
        """Create both services; ``cancel_motion(reason)`` stops a running trajectory before a new scene."""
        self._cancel_motion = cancel_motion
        self.node.create_service(NewScene, new_scene_service, self.on_new_scene)
        self.node.create_service(SceneStatus, scene_status_service, self.on_scene_status)

    def on_new_scene(self, request: NewScene.Request, response: NewScene.Response) -> NewScene.Response:
        """Build the requested scene (or refuse it with the reason)."""
        seed = int(request.seed) if request.seed >= 0 else self.take_seed()
        try:
            scene = SceneConfig(scene_type=request.scene_type or self.scene.scene_type,
                                num_objects=request.num_objects or self.scene.num_objects,
                                object_set=request.object_set or self.scene.object_set)
            if not 0 < scene.num_objects <= MAX_SCENE_OBJECTS:
                raise ValueError(f"num_objects {scene.num_objects} is beyond {MAX_SCENE_OBJECTS}")
            self._cancel_motion("a new scene")
            names = self.cell.new_scene(scene, seed=seed)
        except (ValueError, FileNotFoundError, OSError, pybullet.error) as err:
            response.success, response.message = False, f"new scene refused: {err}"
            self.node.get_logger().error(response.message)
            return response
        response.success = True
        response.num_objects = len(names)
        response.object_names = names
        response.message = f"seed {seed}: {len(names)} objects ({scene.scene_type}, {scene.object_set})"
        self.node.get_logger().info(response.message)
        return response

    def on_scene_status(self, request: SceneStatus.Request, response: SceneStatus.Response) -> SceneStatus.Response:
        """What is left in the scene and what the last grasp did."""
        response.remaining_objects = self.cell.remaining_objects()
        response.holding = self.cell.holding() >= 0
        response.last_grasp_held = self.cell.last_grasp_held
        response.last_grasp_object = self.cell.last_grasp_object
        response.grasps_attempted = self.cell.grasps_attempted
        return response
