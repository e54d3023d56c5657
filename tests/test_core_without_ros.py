"""bayesgrasp_core imports and works with rclpy (and every ROS package) made unimportable."""

from __future__ import annotations

import ast
import pkgutil
import subprocess
import sys
from pathlib import Path

import bayesgrasp_core
from helpers.import_block import import_blocker

ROS_PACKAGES = ("rclpy", "rosidl", "rcl_interfaces", "builtin_interfaces", "std_msgs", "geometry_msgs", "sensor_msgs",
                "trajectory_msgs", "tf2_msgs", "bayesgrasp_interfaces", "bayesgrasp_ros", "ament_index_python")
"""Every ROS package and our ROS-facing one: unimportable while the core (and the simulator's core) run."""

BLOCKER = import_blocker(ROS_PACKAGES + ("sim_bridge",)) + r"""
import pkgutil, importlib, bayesgrasp_core
names = [m.name for m in pkgutil.walk_packages(bayesgrasp_core.__path__, "bayesgrasp_core.")]
for n in names:
    importlib.import_module(n)
try:
    import rclpy
except ImportError:
    pass
else:
    raise SystemExit("rclpy was importable")
import torch
from bayesgrasp_core.manifolds import grasp_manifold
from bayesgrasp_core.samplers import GHMCConfig, geodesic_hmc
m = grasp_manifold((0, 0, 0), (0.3, 0.3, 0.3))
res = geodesic_hmc(m, m.random_uniform(4), lambda h: -(h[..., :3] ** 2).sum(-1), None,
                   GHMCConfig(num_transitions=5, burn_in=1))
print("imported", len(names), "modules")
"""


def test_core_imports_and_samples_without_ros() -> None:
    out = subprocess.run([sys.executable, "-c", BLOCKER], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "imported" in out.stdout


def test_no_ros_import_in_core_source() -> None:
    root = Path(bayesgrasp_core.__file__).parent
    ros_roots = {"rclpy", "rosidl_runtime_py", "std_msgs", "geometry_msgs", "sensor_msgs", "bayesgrasp_interfaces",
                 "bayesgrasp_ros", "sim_bridge"}
    files = list(root.rglob("*.py"))
    assert len(files) >= 8
    for path in files:
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                assert name.split(".")[0] not in ros_roots, f"{path} imports {name}"
    assert [m.name for m in pkgutil.iter_modules(bayesgrasp_core.__path__)]


SIM_BLOCKER = import_blocker(ROS_PACKAGES) + r"""
import importlib, pkgutil
import sim_bridge, sim_bridge.sim
names = [m.name for m in pkgutil.walk_packages(sim_bridge.sim.__path__, "sim_bridge.sim.")]
for n in names:
    importlib.import_module(n)
from sim_bridge.sim.world import SimWorld, SceneConfig
with SimWorld() as w:
    w.new_scene(SceneConfig(object_set="test", num_objects=1), seed=0)
print("imported", len(names), "modules")
"""


def test_sim_core_imports_and_runs_without_ros() -> None:
    """sim_bridge.sim (scenes, camera, arm, data, harness) needs no ROS either: only sim_node does."""
    out = subprocess.run([sys.executable, "-c", SIM_BLOCKER], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "imported" in out.stdout and int(out.stdout.split()[-2]) >= 8
