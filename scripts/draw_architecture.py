"""Draw docs/architecture.png: the nodes of a cell, the topics, services and actions between them.

``python scripts/draw_architecture.py [--out docs/architecture.png]``

The names are the defaults of the nodes' YAML files (bayesgrasp_ros/config, sim_bridge/config); a real cell swaps
sim_node for its camera driver and its ros2_control controllers, which speak the same names.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyBboxPatch  # noqa: E402

NODES = {
    # name: (x, y, subtitle, colour)
    "sim_node": (0.10, 0.55, "sim_bridge: pybullet camera + Panda\n(a real cell: camera driver,\nros2_control controllers)", "#f3e3c3"),
    "segmentation_node": (0.40, 0.85, "U-Net mask, object cloud in S", "#cfe3f7"),
    "infer_node": (0.70, 0.85, "ConvONet prior, ratio ensemble,\ngHMC, MAP", "#cfe3f7"),
    "planner_node": (0.70, 0.30, "Pinocchio IK, OMPL path,\nRuckig timing", "#cfe3f7"),
    "cell / your task": (0.40, 0.08, "the pick loop (ros2 run bayesgrasp_ros cell)", "#e2efd9"),
}
EDGES = [
    # (from, to, label, style)
    ("sim_node", "segmentation_node", "/camera/depth/image_raw\n/camera/depth/camera_info", "topic"),
    ("segmentation_node", "infer_node", "/bayesgrasp/object_points\n/bayesgrasp/mask", "topic"),
    ("sim_node", "infer_node", "/tf, /tf_static\n(camera pose at the frame's stamp)", "topic"),
    ("cell / your task", "infer_node", "srv /bayesgrasp/request_grasp", "service"),
    ("cell / your task", "planner_node", "action /bayesgrasp/execute_grasp", "action"),
    ("planner_node", "sim_node", "action /panda_arm_controller/follow_joint_trajectory\n"
                                 "action /panda_hand_controller/gripper_cmd", "action"),
    ("sim_node", "planner_node", "/joint_states", "topic"),
]
STYLE = {"topic": dict(color="#1f4e79", ls="-"), "service": dict(color="#7f3f00", ls="--"),
         "action": dict(color="#2e6b2e", ls="-.")}
BOX_W, BOX_H = 0.22, 0.11
GAP = 0.012
"""Space between a box's outline and an arrow's end (axes units)."""


def _edge_point(centre: tuple[float, float], towards: tuple[float, float]) -> tuple[float, float]:
    """Where the ray from a box's centre towards another point leaves the box (plus GAP)."""
    (x, y), (tx, ty) = centre, towards
    dx, dy = tx - x, ty - y
    scale = min((BOX_W / 2 + GAP) / abs(dx) if dx else float("inf"), (BOX_H / 2 + GAP) / abs(dy) if dy else float("inf"))
    return x + dx * scale, y + dy * scale


def draw(out: Path) -> None:
    """Write the diagram to out (PNG)."""
    fig, ax = plt.subplots(figsize=(12, 7.5))
    ax.set_xlim(-0.05, 0.95)
    ax.set_ylim(-0.05, 1.0)
    ax.axis("off")
    for name, (x, y, sub, colour) in NODES.items():
        ax.add_patch(FancyBboxPatch((x - BOX_W / 2, y - BOX_H / 2), BOX_W, BOX_H, boxstyle="round,pad=0.01",
                                    fc=colour, ec="0.3"))
        ax.text(x, y + 0.025, name, ha="center", va="center", fontsize=11, weight="bold")
        ax.text(x, y - 0.02, sub, ha="center", va="center", fontsize=7.5)
    seen: dict[tuple[str, str], int] = {}
    for a, b, label, kind in EDGES:
        ca, cb = NODES[a][:2], NODES[b][:2]
        k = seen.get((b, a), 0)
        seen[(a, b)] = 1
        (xa, ya), (xb, yb) = _edge_point(ca, cb), _edge_point(cb, ca)
        bend = 0.2 if k else 0.0
        ax.annotate("", xy=(xb, yb), xytext=(xa, ya),
                    arrowprops=dict(arrowstyle="-|>", lw=1.6, connectionstyle=f"arc3,rad={bend}", **STYLE[kind]))
        above = 0.08 if abs(ya - yb) < 1e-6 else 0.0  # a short horizontal arrow keeps its label above it
        ax.text((xa + xb) / 2 + (0.05 if k else 0.0), (ya + yb) / 2 + (-0.04 if k else above), label, ha="center",
                va="center", fontsize=7.5, color=STYLE[kind]["color"],
                bbox=dict(fc="white", ec="none", alpha=0.85, pad=1))
    for i, (kind, st) in enumerate(STYLE.items()):
        ax.plot([0.70, 0.76], [0.07 - 0.04 * i] * 2, lw=1.6, **st)
        ax.text(0.77, 0.07 - 0.04 * i, kind, va="center", fontsize=9)
    ax.set_title("bayesgrasp: nodes and interfaces of a cell (default names; all remappable)", fontsize=12)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "architecture.png")
    draw(parser.parse_args().out)


if __name__ == "__main__":
    main()
