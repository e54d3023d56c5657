"""Test double of the grasp-request server, for the cross-process service tests only (not a product node).

Serves bayesgrasp_interfaces/srv/RequestGrasp on --service. Each answer echoes the request so the test can check
what crossed the wire: max_candidates candidates (default 2) at x = (0.1 + 0.01 k, 0.15, 0.05) m in frame
"workspace", yaw = 0.1 k rad, log_posterior = -k, and the message "fixture: num_samples=N timeout=T".
A request with num_samples == 13 gets success = false (the failure path). Prints "ready" once serving.
"""

from __future__ import annotations

import argparse
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from std_msgs.msg import Header

from bayesgrasp_interfaces.srv import RequestGrasp
from bayesgrasp_ros.conversions import ScoredGrasp, duration_to_seconds, scored_grasp_to_msg

FAILING_NUM_SAMPLES = 13


class FixtureServer(Node):
    def __init__(self, service: str) -> None:
        super().__init__("grasp_service_fixture")
        self.create_service(RequestGrasp, service, self._serve)

    def _serve(self, request: RequestGrasp.Request, response: RequestGrasp.Response) -> RequestGrasp.Response:
        timeout_s = duration_to_seconds(request.timeout)
        response.message = f"fixture: num_samples={request.num_samples} timeout={timeout_s:.3f}"
        if request.num_samples == FAILING_NUM_SAMPLES:
            response.success = False
            return response
        header = Header(frame_id="workspace", stamp=self.get_clock().now().to_msg())
        count = request.max_candidates or 2
        response.candidates = [
            scored_grasp_to_msg(ScoredGrasp((0.1 + 0.01 * k, 0.15, 0.05), 0.1 * k, 0.08, -float(k), -0.5 * k,
                                            -0.5 * k), header)
            for k in range(count)
        ]
        response.best = response.candidates[0]
        response.observation_stamp = header.stamp
        response.success = True
        return response


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--service", default="/bayesgrasp/request_grasp")
    args = parser.parse_args(rclpy.utilities.remove_ros_args(sys.argv)[1:])
    rclpy.init()
    node = FixtureServer(args.service)
    print("ready", flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
