"""The house rules of the package layout: coopdiff_core never imports ROS, and coopdiff_ros holds only
what touches ROS (each of its modules imports rclpy or ROS messages, or another module that does)."""

import ast
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

REPO = Path(__file__).resolve().parents[1]
ROS_MODULES = ("rclpy", "coopdiff_msgs", "coopdiff_ros", "geometry_msgs", "std_msgs", "shape_msgs", "diagnostic_msgs",
               "visualization_msgs", "builtin_interfaces", "rosgraph_msgs", "rcl_interfaces", "launch", "launch_ros")


def imported(path: Path) -> set[str]:
    """Top-level module names a file imports (import x.y / from x.y import z -> x), and coopdiff_ros.* in full."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            full = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            full = [node.module]
        else:
            continue
        for name in full:
            names.add(name.split(".")[0])
            if name.startswith("coopdiff_ros."):
                names.add(name)
    return names


def test_core_never_imports_ros():
    offenders = {str(p.relative_to(REPO)): sorted(imported(p) & set(ROS_MODULES))
                 for p in (REPO / "coopdiff_core").rglob("*.py")}
    assert not {k: v for k, v in offenders.items() if v}


def test_every_ros_module_touches_ros():
    package = REPO / "coopdiff_ros" / "coopdiff_ros"
    modules = {".".join(p.relative_to(package).with_suffix("").parts): imported(p) for p in package.rglob("*.py")
               if p.stem != "__init__"}
    touching = {m for m, names in modules.items() if names & (set(ROS_MODULES) - {"coopdiff_ros"})}
    grew = True
    while grew:  # a module built on one that touches ROS (the demo runs the node) counts too
        more = {m for m, names in modules.items() if any(f"coopdiff_ros.{t}" in names for t in touching)}
        grew = not more <= touching
        touching |= more
    assert set(modules) - touching == set(), "modules in coopdiff_ros that do not touch ROS"


def test_the_distribution_lists_every_package_and_the_ros_package_sits_at_the_top():
    import tomllib

    setuptools = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    folders = {"coopdiff_core": REPO / "coopdiff_core", "coopdiff_ros": REPO / "coopdiff_ros" / "coopdiff_ros"}
    assert setuptools["package-dir"] == {"coopdiff_ros": "coopdiff_ros/coopdiff_ros"}
    found = {".".join((name, *init.parent.relative_to(folder).parts)) for name, folder in folders.items()
             for init in folder.rglob("__init__.py")}
    assert set(setuptools["packages"]) == found  # a package left out is missing from a wheel install
    assert (REPO / "coopdiff_ros" / "package.xml").is_file() and (REPO / "coopdiff_ros" / "setup.py").is_file()
    tools = {p.stem for p in (REPO / "coopdiff_ros" / "coopdiff_ros" / "tools").glob("*.py")} - {"__init__"}
    assert tools == {"bench_cli", "recovery", "demo", "evaluate_bag"}  # the tools that run the node, apart


def declared_tiers(path: Path) -> list[str]:
    """The tiers (conftest.TIERS) a test module's `pytestmark` names."""
    from .conftest import TIERS

    for node in ast.parse(path.read_text(), str(path)).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "pytestmark" for t in node.targets):
            return [n.attr for n in ast.walk(node.value) if isinstance(n, ast.Attribute) and n.attr in TIERS]
    return []


def test_each_test_module_declares_one_tier_and_those_that_run_ros_are_not_unit():
    for path in (REPO / "tests").glob("test_*.py"):
        tiers = declared_tiers(path)
        assert len(tiers) == 1, f"{path.name}: pytestmark names {tiers or 'no tier'}"
        ros = "rclpy" in imported(path) or any(n.startswith("coopdiff_ros.") and n != "coopdiff_ros.parameters"
                                               for n in imported(path))
        if ros and path.stem != "test_layout":
            assert tiers != ["unit"], f"{path.name} runs ROS: not a unit test"


def test_set_up_leaves_shared_untouched():
    """scripts/setup_env.sh (which ran before the tests) builds the ros2 tools from a copy: ../shared is
    read-only, and setuptools would write build/ and *.egg-info beside the sources."""
    tools = REPO.parent / "shared" / "ros2_tools"
    if not tools.is_dir():
        pytest.skip("no ../shared/ros2_tools")
    written = [str(p.relative_to(tools)) for p in tools.rglob("*") if p.is_dir() and
               (p.name == "build" or p.name.endswith(".egg-info"))]
    assert not written, written
