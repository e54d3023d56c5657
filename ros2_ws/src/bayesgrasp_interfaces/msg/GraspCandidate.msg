# One 4-DoF grasp h = (x, q) of a parallel-jaw gripper, with its posterior score.
#
# pose: the tool centre point (TCP, between the fingertips) in the workspace frame (header.frame_id,
#   default "workspace"). position = x in metres; orientation = Rz(theta) * Rx(pi): the approach is straight down
#   (-z of the workspace frame) and theta is the yaw about z, q = (cos theta, sin theta). theta and theta + pi are
#   the same physical grasp for a symmetric jaw.
geometry_msgs/PoseStamped pose

# Yaw theta of the grasp about the workspace z axis, radians, in (-pi, pi] (redundant with pose, for convenience).
float64 yaw

# Opening of the gripper before closing, metres (the hand closes until contact; this is the pre-grasp width).
float64 width

# log p^(h | S=1, o=1, P) up to a constant = log_ratio + log_prior (natural log). Higher is better.
float64 log_posterior
# log r(S=1 | h, o, P): the ratio ensemble's log likelihood-to-evidence ratio.
float64 log_ratio
# log p(h | o, P): the occupancy prior's log density (up to a constant).
float64 log_prior
# The occupancy network's maximum in the hand's swept volume, from the pre-grasp down to the grasp, in [0, 1]
# (bayesgrasp_core.approach_occupancy; 0 when the plan was made with approach_weight 0).
float64 approach_occupancy
# The ranking score log_posterior - approach_weight * approach_occupancy (infer_node's approach_weight parameter,
# bayesgrasp_core.plan_types); infer_node lists candidates by descending score.
float64 score
# The ratio ensemble's success probability sigma(mean_k (f_1 - f_0)) from both heads of every member, against a
# scene base rate of 1/2 (bayesgrasp_core.plan_types.PlanResult.success_probability_map), for the end points of the
# MAP ascent (with infer_node's choose_by "success_odds" they lead the candidates by it); -1 where not computed.
float64 success_probability
