"""Dependencies run one way: the product (bayesgrasp_ros) installs and runs on a real cell without the simulator.

* every module of bayesgrasp_ros imports with ``pybullet`` and ``sim_bridge`` unimportable (a meta path finder that
  refuses them, in a subprocess), and no module names them in an import statement, not even inside a function;
* ``launch/cell.launch.py`` with ``sim:=false`` never looks up sim_bridge's share directory (evaluated with the real
  ``launch`` where it is installed, else with recording stand-ins for the few launch classes it uses: the PyPI ROS
  has no ``launch`` / ``launch_ros``).
"""

from __future__ import annotations

import ast
import importlib.util
import subprocess
import sys
import types
from pathlib import Path

import pytest

from helpers.import_block import import_blocker

ROOT = Path(__file__).resolve().parents[1]
PRODUCT_SRC = ROOT / "bayesgrasp_ros"
LAUNCH_FILE = ROOT / "bayesgrasp_ros" / "launch" / "cell.launch.py"
SIMULATOR = ("sim_bridge", "pybullet")

BLOCKER = import_blocker(("sim_bridge", "pybullet", "pybullet_data")) + r"""
sys.path.insert(0, sys.argv[1])  # the source tree, not the colcon copy
import bayesgrasp_ros
assert bayesgrasp_ros.__file__.startswith(sys.argv[1]), bayesgrasp_ros.__file__
names = [m.name for m in pkgutil.walk_packages(bayesgrasp_ros.__path__, "bayesgrasp_ros.")]
for n in names:
    importlib.import_module(n)
leaked = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
assert not leaked, leaked
print("imported", len(names), "modules:", " ".join(names))
"""


@pytest.mark.ros
def test_every_product_module_imports_without_the_simulator(ros_env: dict[str, str]) -> None:
    out = subprocess.run([sys.executable, "-c", BLOCKER, str(PRODUCT_SRC)], capture_output=True, text=True,
                         timeout=300, env=ros_env)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-4000:]
    assert "bayesgrasp_ros.cell" in out.stdout and "bayesgrasp_ros.infer_node" in out.stdout, out.stdout


def _imported_roots(path: Path) -> set[str]:
    roots = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            roots |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            roots.add(node.module.split(".")[0])
    return roots


def test_no_product_source_imports_the_simulator() -> None:
    files = sorted((PRODUCT_SRC / "bayesgrasp_ros").rglob("*.py")) + [LAUNCH_FILE]
    assert len(files) > 10
    offenders = {str(f.relative_to(ROOT)): sorted(_imported_roots(f) & set(SIMULATOR)) for f in files}
    assert not {f: r for f, r in offenders.items() if r}


# ------------------------------------------------------------------------------------------------ launch file
class _Recorded:
    """A launch action or description stand-in that keeps its arguments."""

    def __init__(self, *args, **kwargs) -> None:  # noqa: ANN002, ANN003
        self.args, self.kwargs = args, kwargs


def _stand_in_launch_modules() -> dict[str, types.ModuleType]:
    launch = types.ModuleType("launch")
    launch.LaunchDescription = type("LaunchDescription", (_Recorded,), {})
    actions = types.ModuleType("launch.actions")
    actions.DeclareLaunchArgument = type("DeclareLaunchArgument", (_Recorded,), {})
    actions.OpaqueFunction = type("OpaqueFunction", (_Recorded,), {})
    launch_ros, ros_actions = types.ModuleType("launch_ros"), types.ModuleType("launch_ros.actions")
    ros_actions.Node = type("Node", (_Recorded,), {})
    return {"launch": launch, "launch.actions": actions, "launch_ros": launch_ros, "launch_ros.actions": ros_actions}


def _real_launch_available() -> bool:
    try:
        import launch.actions  # noqa: F401
        import launch_ros.actions  # noqa: F401
    except ImportError:
        return False
    return True


REAL_LAUNCH = _real_launch_available()
"""Checked once, before any test puts stand-ins into sys.modules."""


@pytest.fixture
def launch_file(monkeypatch: pytest.MonkeyPatch):  # noqa: ANN201
    """The launch file's module, with sim_bridge absent from the ament index (every lookup of it recorded)."""
    import ament_index_python.packages as index

    if not REAL_LAUNCH:
        for name, module in _stand_in_launch_modules().items():
            monkeypatch.setitem(sys.modules, name, module)
    looked_up: list[str] = []

    def share(package: str) -> str:
        looked_up.append(package)
        if package == "sim_bridge":
            raise index.PackageNotFoundError(f"package '{package}' not found (the test removed it)")
        return f"/opt/share/{package}"

    monkeypatch.setattr(index, "get_package_share_directory", share)
    spec = importlib.util.spec_from_file_location("cell_launch_under_test", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.looked_up = looked_up
    return module


def _sim_function(description):  # noqa: ANN001, ANN202
    """The OpaqueFunction of the description, as a callable of a launch context (real launch: its execute)."""
    entities = description.entities if hasattr(description, "entities") else description.args[0]
    opaque = [e for e in entities if type(e).__name__ == "OpaqueFunction"]
    assert len(opaque) == 1
    return opaque[0].execute if REAL_LAUNCH else opaque[0].kwargs["function"]


def _context(**configurations: str):  # noqa: ANN202
    if REAL_LAUNCH:
        from launch import LaunchContext

        context = LaunchContext()
        context.launch_configurations.update(configurations)
        return context
    return types.SimpleNamespace(launch_configurations=dict(configurations))


def test_launch_without_the_simulator_never_looks_up_sim_bridge(launch_file) -> None:  # noqa: ANN001
    description = launch_file.generate_launch_description()
    assert launch_file.looked_up == ["bayesgrasp_ros"]
    sim_nodes = _sim_function(description)
    for value in ("false", "False", "0"):
        assert sim_nodes(_context(sim=value)) == []
    assert "sim_bridge" not in launch_file.looked_up


def test_launch_with_the_simulator_needs_sim_bridge_and_passes_the_camera_file(launch_file) -> None:  # noqa: ANN001
    sim_nodes = _sim_function(launch_file.generate_launch_description())
    import ament_index_python.packages as index

    with pytest.raises(index.PackageNotFoundError):
        sim_nodes(_context(sim="true"))
    with pytest.raises(ValueError, match="sim:='maybe'"):
        sim_nodes(_context(sim="maybe"))
    launch_file.get_package_share_directory = lambda package: f"/opt/share/{package}"
    (node,) = sim_nodes(_context(sim="true", camera_file="/cams/mine.yaml"))
    if not REAL_LAUNCH:
        assert node.kwargs["package"] == "sim_bridge" and node.kwargs["executable"] == "sim_node"
        assert node.kwargs["parameters"] == ["/opt/share/sim_bridge/config/sim_node.yaml",
                                             {"camera_file": "/cams/mine.yaml"}]
