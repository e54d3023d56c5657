# Ranked grasp candidates from one observation, best first (descending log_posterior).
# header.stamp is the stamp of the depth frame they were inferred from; header.frame_id the workspace frame.
std_msgs/Header header
GraspCandidate[] candidates
