"""Command-line client of the grasp-request service: ``ros2 run bayesgrasp_ros request_grasp [options]``.

Calls ``bayesgrasp_interfaces/srv/RequestGrasp`` (default ``/bayesgrasp/request_grasp``), prints the outcome and the
ranked candidates (one line each: x y z in metres in the workspace frame, yaw in degrees, log posterior), and exits
0 on success, 1 when the service answered success = false, 2 when no service answered in time.
"""

from __future__ import annotations

import argparse
import math
import sys

import rclpy
from rclpy.node import Node

from bayesgrasp_interfaces.srv import RequestGrasp
from bayesgrasp_ros.conversions import msg_to_scored_grasp, seconds_to_duration
from bayesgrasp_ros.node_main import stopped_by_signal

EXIT_OK = 0
EXIT_NO_GRASP = 1
EXIT_NO_SERVICE = 2


def _parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="request_grasp", description=__doc__.splitlines()[0])
    parser.add_argument("--service", default="/bayesgrasp/request_grasp", help="service name")
    parser.add_argument("--num-samples", type=int, default=0, help="posterior samples (0: the node's default)")
    parser.add_argument("--timeout", type=float, default=0.0, help="server-side timeout, s (0: the node's default)")
    parser.add_argument("--max-candidates", type=int, default=0, help="candidates to return (0: node default)")
    parser.add_argument("--wait", type=float, default=10.0, help="how long to wait for the service, s")
    args = parser.parse_args(argv)
    if args.num_samples < 0 or args.max_candidates < 0 or args.timeout < 0.0 or args.wait <= 0.0:
        parser.error("counts and timeouts must be non-negative (--wait positive)")
    return args


def format_response(response: RequestGrasp.Response) -> str:
    """A human-readable multi-line summary of a RequestGrasp response."""
    lines = [f"success: {response.success}", f"message: {response.message}"]
    for rank, candidate in enumerate(response.candidates):
        grasp = msg_to_scored_grasp(candidate)
        x, y, z = grasp.x_S
        lines.append(
            f"#{rank:02d} x={x:.4f} y={y:.4f} z={z:.4f} m  yaw={math.degrees(grasp.yaw_rad):7.2f} deg  "
            f"log_posterior={grasp.log_posterior:.3f}  [{candidate.pose.header.frame_id}]"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit code."""
    args_ros = sys.argv if argv is None else argv
    rclpy.init(args=args_ros)
    node: Node | None = None
    try:
        args = _parse(rclpy.utilities.remove_ros_args(args_ros)[1:])
        node = Node("request_grasp_client")
        client = node.create_client(RequestGrasp, args.service)
        if not client.wait_for_service(timeout_sec=args.wait):
            print(f"no service {args.service} after {args.wait:.1f} s", file=sys.stderr)
            return EXIT_NO_SERVICE
        request = RequestGrasp.Request(
            num_samples=args.num_samples,
            timeout=seconds_to_duration(args.timeout),
            max_candidates=args.max_candidates,
        )
        future = client.call_async(request)
        # The server bounds its own work by the request timeout; allow a margin for transport on top.
        rclpy.spin_until_future_complete(node, future, timeout_sec=args.wait + args.timeout)
        if not future.done() or future.result() is None:
            print(f"no response from {args.service}", file=sys.stderr)
            return EXIT_NO_SERVICE
        response = future.result()
        print(format_response(response))
        return EXIT_OK if response.success else EXIT_NO_GRASP
    except BaseException as err:  # noqa: BLE001 - a signal (any way rclpy reports it) ends the call; others re-raised
        if not stopped_by_signal(err):
            raise
        return EXIT_NO_SERVICE
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
