r"""Motion planning for the Franka Panda: a top-down grasp in, joint trajectories out (no ROS).

Pipeline (:func:`plan_grasp_motion`)::

    q_current --(RRTConnect, or the straight line)--> q_pregrasp --(line)--> q_grasp --(line)--> q_lift

each segment then time-parametrized by Ruckig and sampled at a fixed period.

Robot model
-----------
example-robot-data's Panda URDF (``panda.urdf``, found without importing ``example_robot_data``, which has no Python
module in 6.x) is loaded by Pinocchio with its collision geometry (convex-hull meshes of 100-150 vertices per link,
boxes for the fingers). The two finger joints are locked at the open position (:attr:`PlanningConfig.finger_open_m`)
with ``pinocchio.buildReducedModel``, so :math:`q \in \mathbb{R}^7` (``panda_joint1..7``).

The TCP [E] is ``panda_hand_tcp`` moved :data:`GRASPTARGET_MINUS_PINOCCHIO_TCP_Z_M` = 1.6 mm along its own z (the
approach axis), so that it coincides with the simulator's ``panda_grasptarget`` (0.105 m along ``panda_hand`` z,
whereas Franka's nominal TCP is 0.1034 m):

.. math:: T_{W,E}(q) = T_{W,\mathrm{base}}\;\mathrm{FK}_{\mathrm{panda\_hand\_tcp}}(q)\;\mathrm{Trans}(0, 0, 0.0016).

``panda_link0`` is the base; :attr:`PlanningConfig.T_W_base` is identity by default (the base at the world origin).

Inverse kinematics (:func:`solve_ik`)
-------------------------------------
Damped least squares on the SE(3) logarithm of the error expressed in the current TCP frame:

.. math::
    e = \log_6\!\big(T_{W,E}(q)^{-1}\,T^\star\big) \in \mathbb{R}^6,\qquad
    J_e = J_{\log_6}(T_{W,E}^{-1} T^\star)\; J_E^{\mathrm{local}}(q),

.. math::
    \Delta q = J_e^\top (J_e J_e^\top + \lambda^2 I_6)^{-1}\, e,\qquad
    q \leftarrow \mathrm{clip}\big(q + \alpha\,\mathrm{clip}(\Delta q, \pm\Delta_{\max}),\; q_{\min} + m,\; q_{\max} - m\big),

with :math:`m` the joint-limit margin. Converged when :math:`\lVert p - p^\star\rVert \le` 1 mm and
:math:`\lVert \log_3(R^\top R^\star)\rVert \le` 0.01 rad. It is run from several seeds (the caller's, the Panda
ready pose, the ready pose with joint 7 turned to the target's yaw, seeded random perturbations of the
caller's seed and the ready pose); the converged solution (optionally also collision-free) nearest
to the caller's seed (Euclidean in joint space) is returned.

Collision checking (:class:`StateValidityChecker`)
--------------------------------------------------
One Pinocchio ``GeometryModel`` holds the robot's collision geometry, the table and the obstacle cloud, and one
``pinocchio.computeCollisions(..., stop_at_first_collision=True)`` call (all in C++/coal) answers a query:

* **self-collision**: the links are grouped into bodies ``link0 .. link7, hand`` (hand = ``panda_hand`` and both
  fingers, rigid once the fingers are locked); every pair of geometries whose bodies are not adjacent in the chain
  is checked (84 pairs). No SRDF is used. Measured on the example-robot-data meshes: none of these pairs touch at the
  ready pose; over 500 uniform random configurations the most frequent colliding pairs are link5-hand (8 %) and
  link5-link7 (6 %), genuine contacts near :math:`q_6 \approx 0`; so no pair had to be disabled.
* **table**: a ``coal.Box`` whose top face is at :math:`z_W` = :attr:`PlanningConfig.table_top_z_m`, spanning the
  base and the workspace (x_W in [0.35, 0.65], y_W in [-0.15, 0.15]); checked against every geometry except
  ``panda_link0``, which stands on it. A coal security margin (:attr:`PlanningConfig.table_margin_m`) applies.
* **obstacle cloud** :math:`(N, 3)` in W: turned into a ``coal.OcTree`` (``coal.makeOctree``, voxel edge
  :attr:`PlanningConfig.cloud_voxel_m`) so that each link mesh is tested against the
  occupied voxels by coal's octree-vs-BVH collision, with a security margin :attr:`PlanningConfig.cloud_margin_m`.
  ``link0`` is not checked against the cloud (it cannot move, and points on it are the robot itself).
  The grasped object is in the cloud: for the **hand and fingers only**, points within
  :attr:`PlanningConfig.ignore_cloud_within_m` of the grasp TCP position are dropped (a second octree);
  ``link1 .. link7`` always see the whole cloud. One checker with that rule serves all three segments.

A configuration is valid iff it lies within the (shrunk) joint limits and is collision-free. A straight joint-space
segment is valid iff its states at joint-space (L2) spacing :attr:`PlanningConfig.validity_resolution_rad` are
(the same discretisation OMPL's discrete motion validator uses with the resolution we give it).

Measured on this 2-core CPU (500 random configurations near the ready pose): about 80 us per validity check with
self-collision and the table only, 90-115 us with a 1k- to 20k-point cloud; a checker with a 20k-point cloud
builds in about 7 ms (two octrees).

Path planning (:func:`plan_path`)
---------------------------------
The straight joint-space line is tried first; if invalid, OMPL's RRTConnect in a 7-D ``RealVectorStateSpace``
bounded by the shrunk joint limits, with the checker above (OMPL 2.x nanobind API), then OMPL's path simplifier.

Time parametrization (:func:`time_parametrize`)
-----------------------------------------------
Segment by segment, rest to rest: Ruckig's open-source build accepts no intermediate positions (it says so: "maximum
number of waypoints 0"), so each pair of consecutive waypoints gets a jerk-limited, time-optimal rest-to-rest
profile. The profile is computed for the path parameter :math:`s \in [0, 1]` of :math:`q(s) = q_k + s\,d`,
:math:`d = q_{k+1} - q_k`, with :math:`v_s = \min_i v_i/|d_i|` (likewise acceleration and jerk), the Panda's limits
scaled by :attr:`PlanningConfig.dynamics_scale`: every joint respects its limits and the motion stays exactly on
the straight joint-space line that was collision-checked. (Ruckig's own 7-DoF phase synchronization was tried
first: it left the line by up to 9 mrad.)
The concatenation is sampled at :attr:`PlanningConfig.sample_period_s`, the exact end state appended. The robot
stops at each waypoint (simple and safe; slower than a blended trajectory).

Failure handling: :func:`plan_grasp_motion` raises nothing for planning failures; it returns a :class:`GraspMotion`
with ``success=False`` and a human-readable ``reason``.

Modules
-------
* :mod:`.config`: :class:`PlanningConfig`, the Panda's constants and limits, :func:`panda_urdf_path`.
* :mod:`.kinematics`: :class:`PandaKinematics`, :func:`load_panda`, :func:`forward_kinematics`,
  :class:`IKResult`, :func:`solve_ik`.
* :mod:`.collision`: :class:`StateValidityChecker`, :func:`interpolate_segment`.
* :mod:`.path`: :func:`plan_path`.
* :mod:`.timing`: :class:`Trajectory`, :func:`time_parametrize`.
* :mod:`.grasp_motion`: :class:`GraspMotion`, :func:`top_down_grasp_pose`, :func:`plan_grasp_motion`.

The public names are re-exported here: import them from ``bayesgrasp_core.planning``.
"""

from .collision import StateValidityChecker, interpolate_segment
from .config import (
    GRASPTARGET_MINUS_PINOCCHIO_TCP_Z_M,
    PANDA_MAX_ACCELERATION,
    PANDA_MAX_JERK,
    PANDA_MAX_VELOCITY,
    PANDA_READY_Q,
    PlanningConfig,
    panda_urdf_path,
)
from .grasp_motion import GraspMotion, plan_grasp_motion, top_down_grasp_pose
from .kinematics import IKResult, PandaKinematics, forward_kinematics, load_panda, solve_ik
from .path import plan_path
from .timing import Trajectory, time_parametrize

__all__ = [
    "GRASPTARGET_MINUS_PINOCCHIO_TCP_Z_M",
    "PANDA_READY_Q",
    "PANDA_MAX_VELOCITY",
    "PANDA_MAX_ACCELERATION",
    "PANDA_MAX_JERK",
    "PlanningConfig",
    "PandaKinematics",
    "IKResult",
    "StateValidityChecker",
    "Trajectory",
    "GraspMotion",
    "panda_urdf_path",
    "load_panda",
    "forward_kinematics",
    "solve_ik",
    "interpolate_segment",
    "plan_path",
    "time_parametrize",
    "top_down_grasp_pose",
    "plan_grasp_motion",
]
