# bayesgrasp for a real cell on a regular ROS 2 Jazzy install (apt ROS from the ros:jazzy image, pip for the rest).
#
#   docker build -f docker/Dockerfile -t bayesgrasp .
#   docker run --rm -it --network host --ipc host bayesgrasp       # the default command (see CMD)
#   (--ipc host: Fast DDS shared memory with the camera driver's container; see config/fastdds_large_messages.xml)
#   docker run --rm -it --network host bayesgrasp bash scripts/run_tests.sh
#
# scripts/setup.sh sees the sourced Jazzy (ROS_DISTRO=jazzy) and builds a venv with --system-site-packages on the
# image's Python 3.12: apt's rclpy, ros2cli, launch and rosbag2 are used, no ROS wheel is installed, numpy stays at
# the 1.26 the apt message packages are built against, and torch comes from the CPU index (no CUDA download).
FROM ros:jazzy

SHELL ["/bin/bash", "-o", "pipefail", "-c"]
RUN apt-get update \
 && apt-get install -y --no-install-recommends python3-venv python3-dev python3-pip build-essential cmake git \
 && rm -rf /var/lib/apt/lists/*

ENV BAYESGRASP_VENV=/opt/bayesgrasp-venv \
    BAYESGRASP_TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu \
    ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET
WORKDIR /opt/bayesgrasp
COPY . /opt/bayesgrasp
RUN source /opt/ros/jazzy/setup.bash && bash scripts/setup.sh

# Every shell of the image has the project's environment.
RUN echo "source /opt/bayesgrasp/ros2_ws/setup_env.bash" >> /etc/bash.bashrc
ENTRYPOINT ["/bin/bash", "-c", "source /opt/ros/jazzy/setup.bash && source /opt/bayesgrasp/ros2_ws/setup_env.bash && exec \"$@\"", "--"]
# A real cell runs the inference node by default (with the camera driver and the arm controller beside it).
CMD ["ros2", "run", "bayesgrasp_ros", "infer_node", "--ros-args", "--params-file", "/opt/bayesgrasp/bayesgrasp_ros/config/infer_node.yaml"]
