"""A colcon workspace holding a clone of the repository, used with the real `ros2` command line.

The workspace builds both ROS packages (coopdiff_msgs and coopdiff_ros) with --symlink-install and the
messages come from it, not from the venv's copy. Then, as a user would type them: ros2 pkg executables,
ros2 interface show, ros2 launch (replaying a bundled bag in a namespace), ros2 topic echo --once,
ros2 param get/set and ros2 run. Skipped without ../shared/ros2_tools (set-up installs `ros2` from it)."""

from __future__ import annotations

import os
import random
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from .processes import LoggedProcess

REPO = Path(__file__).resolve().parents[1]
ROS2_TOOLS = REPO.parent / "shared" / "ros2_tools"
VENV_BIN = Path(sys.executable).parent
TEST_BAG = REPO / "bags" / "synthetic" / "test" / "synth_s1_0001_cylinder_carry"

pytestmark = [pytest.mark.system,
              pytest.mark.skipif(not (ROS2_TOOLS.is_dir() and (VENV_BIN / "ros2").exists()),
                                 reason="needs ../shared/ros2_tools and `ros2` in the venv (scripts/setup_env.sh)")]


def clone_files(dest: Path) -> None:
    """What a fresh clone holds: tracked files and untracked ones git does not ignore."""
    listed = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=REPO, capture_output=True,
                            check=True).stdout.split(b"\0")
    for rel in filter(None, listed):
        src = REPO / rel.decode()
        if src.is_file() or src.is_symlink():
            (dest / rel.decode()).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel.decode(), follow_symlinks=False)


def sourced_env(setup: Path, base: dict) -> dict:
    out = subprocess.run(["bash", "-c", f". {setup} && env -0"], env=base, capture_output=True, check=True).stdout
    return dict(line.split("=", 1) for line in out.decode().split("\0") if "=" in line)


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    ws = tmp_path_factory.mktemp("ws")
    clone_files(ws / "src" / "coopdiff-ros")
    base = dict(os.environ, PATH=f"{VENV_BIN}:{os.environ['PATH']}", AMENT_PREFIX_PATH=sys.prefix,
                CMAKE_PREFIX_PATH=sys.prefix, ROS_DOMAIN_ID=str(random.randint(1, 200)),
                ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    built = subprocess.run([str(VENV_BIN / "colcon"), "build", "--symlink-install",
                            "--cmake-args", "-DBUILD_TESTING=OFF", f"-DPython3_EXECUTABLE={sys.executable}"],
                           cwd=ws, env=base, capture_output=True, text=True, timeout=900)
    assert built.returncode == 0, built.stdout[-3000:] + built.stderr[-3000:]
    assert "Finished <<< coopdiff_msgs" in built.stdout and "Finished <<< coopdiff_ros" in built.stdout, built.stdout
    env = sourced_env(ws / "install" / "setup.bash", base)
    yield ws, env
    subprocess.run(["ros2", "daemon", "stop"], env=env, capture_output=True, timeout=60)


def ros2(env, *args, timeout=60) -> subprocess.CompletedProcess:
    return subprocess.run(["ros2", *args], env=env, capture_output=True, text=True, timeout=timeout)


def test_the_workspace_holds_both_packages_and_its_messages_are_used(workspace):
    ws, env = workspace
    where = subprocess.run([sys.executable, "-c", "import coopdiff_msgs, coopdiff_ros; "
                            "print(coopdiff_msgs.__file__); print(coopdiff_ros.__file__)"],
                           env=env, capture_output=True, text=True, check=True).stdout.split()
    assert all(path.startswith(str(ws)) for path in where), where
    assert (ws / "install" / "coopdiff_ros" / "share" / "coopdiff_ros" / "launch" / "anticipator.launch.py").exists()
    assert (ws / "install" / "coopdiff_ros" / "share" / "coopdiff_ros" / "config" / "anticipator.yaml").exists()


def test_ros2_pkg_executables_and_interface_show(workspace):
    _, env = workspace
    done = ros2(env, "pkg", "executables", "coopdiff_ros")
    assert done.returncode == 0, done.stderr
    assert set(done.stdout.split()) == {"coopdiff_ros", "anticipator", "replay", "evaluate_bag"}, done.stdout
    done = ros2(env, "interface", "show", "coopdiff_msgs/msg/HOIPrediction")
    assert done.returncode == 0, done.stderr
    msg = (REPO / "msg_schemas" / "coopdiff_msgs" / "msg" / "HOIPrediction.msg").read_text()
    fields = [line.split()[1] for line in msg.splitlines() if line.strip() and not line.startswith("#")]
    assert all(f in done.stdout for f in fields), done.stdout


def until(probe, text: str, timeout: float = 60) -> str:
    """probe() again until its output holds `text`: the graph is discovered over DDS, so a node
    that has just started may not be known to the `ros2` daemon yet."""
    deadline = time.monotonic() + timeout
    out = probe()
    while text not in out and time.monotonic() < deadline:
        time.sleep(1.0)
        out = probe()
    return out


class Launched(LoggedProcess):
    """`ros2 launch ...` (or `ros2 run ...`) in its own process group, with its output in a file."""

    def __init__(self, env, tmp_path, *args):
        super().__init__(["ros2", *args], tmp_path / "launch.log", stop_timeout=20.0, env=env, cwd=REPO)

    def wait_for(self, text: str, timeout: float = 90) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and self.proc.poll() is None:
            out = self.text()
            if text in out:
                return out
            time.sleep(0.2)
        raise AssertionError(f"'{text}' not seen:\n{self.text()[-3000:]}")


def test_ros2_launch_replays_a_bag_in_a_namespace_and_parameters_change_at_run_time(workspace, tmp_path):
    _, env = workspace
    launched = Launched(env, tmp_path, "launch", "coopdiff_ros", "anticipator.launch.py", f"bag:={TEST_BAG}",
                        "bag_loop:=true", "namespace:=robot1", "num_samples:=2", "fallback:=off")
    try:
        launched.wait_for("predicting with 'coopdiff'")
        echo = ros2(env, "topic", "echo", "/robot1/hoi/prediction", "coopdiff_msgs/msg/HOIPrediction", "--once",
                    "--no-arr", timeout=90)
        assert echo.returncode == 0, echo.stderr
        assert "object_id: synth_cylinder" in echo.stdout and "num_samples: 2" in echo.stdout, echo.stdout[:2000]
        node = "/robot1/anticipator"
        got = until(lambda: ros2(env, "param", "get", node, "num_samples").stdout, "Integer value")
        assert "Integer value is: 2" in got, got
        assert "Boolean value is: True" in ros2(env, "param", "get", node, "use_sim_time").stdout
        done = ros2(env, "param", "set", node, "num_samples", "3")
        assert "Set parameter successful" in done.stdout, done.stdout + done.stderr
        assert "Integer value is: 3" in ros2(env, "param", "get", node, "num_samples").stdout
        echo = ros2(env, "topic", "echo", "/robot1/hoi/prediction", "coopdiff_msgs/msg/HOIPrediction", "--once",
                    "--no-arr", timeout=90)
        assert "num_samples: 3" in echo.stdout, echo.stdout[:2000]
        for name, value, why in (("num_samples", "0", "range"), ("checkpoint", "x.safetensors", "read-only"),
                                 ("sampling_steps", "abc", "type")):
            done = ros2(env, "param", "set", node, name, value)
            assert "Set parameter successful" not in done.stdout, (name, done.stdout)
            assert "failed" in (done.stdout + done.stderr).lower(), (name, why, done.stdout + done.stderr)
        assert "Integer value is: 3" in ros2(env, "param", "get", node, "num_samples").stdout
    finally:
        launched.stop()


def test_ros2_run_with_a_params_file_and_a_namespace(workspace, tmp_path):
    _, env = workspace
    params = tmp_path / "params.yaml"
    params.write_text("/**:\n  ros__parameters:\n    checkpoint: constant_velocity\n    num_samples: 4\n")
    run = Launched(env, tmp_path, "run", "coopdiff_ros", "anticipator", "--ros-args", "--params-file", str(params),
                   "-r", "__ns:=/robot2")
    try:
        out = run.wait_for("predicting with 'constant_velocity'")
        assert "K=4" in out
        topics = until(lambda: ros2(env, "node", "info", "/robot2/anticipator").stdout, "/robot2/diagnostics")
        for topic in ("/robot2/hoi/prediction", "/robot2/hoi/human/pose", "/robot2/hoi/object/pose",
                      "/robot2/diagnostics"):
            assert topic in topics, topics
        # the mesh is received by the node's child process, in the same namespace
        receiver = until(lambda: ros2(env, "node", "info", "/robot2/anticipator_mesh_receiver").stdout,
                         "/robot2/hoi/object/mesh")
        assert "/robot2/hoi/object/mesh: shape_msgs/msg/Mesh" in receiver, receiver
        done = ros2(env, "param", "set", "/robot2/anticipator", "correction", "true")
        assert "does not sample" in done.stdout + done.stderr, done.stdout + done.stderr
    finally:
        run.stop()
