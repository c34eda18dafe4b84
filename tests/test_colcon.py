"""A clone in a colcon workspace builds both ROS packages with plain `colcon build`; the installed
anticipator starts on the workspace's own messages and code (the --symlink-install build and the
`ros2` command line are in test_ros2_cli)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from .test_ros2_cli import clone_files, sourced_env

pytestmark = pytest.mark.system


def test_plain_colcon_build_of_a_clone_installs_both_packages_and_a_starting_anticipator(tmp_path):
    colcon = Path(sys.executable).parent / "colcon"
    assert colcon.exists(), "scripts/setup_env.sh installs colcon"
    clone_files(tmp_path / "src" / "coopdiff-ros")
    base = dict(os.environ, AMENT_PREFIX_PATH=sys.prefix, CMAKE_PREFIX_PATH=sys.prefix, PYTHONUNBUFFERED="1")
    done = subprocess.run([str(colcon), "build", "--cmake-args", "-DBUILD_TESTING=OFF",
                           f"-DPython3_EXECUTABLE={sys.executable}"],
                          cwd=tmp_path, env=base, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    install = tmp_path / "install"
    exe = install / "coopdiff_ros" / "lib" / "coopdiff_ros" / "anticipator"
    assert exe.is_file() and os.access(exe, os.X_OK)
    for package in ("coopdiff_ros", "coopdiff_msgs"):
        assert (install / package / "share" / "ament_index" / "resource_index" / "packages" / package).is_file()
    env = sourced_env(install / "setup.bash", base)
    proc = subprocess.Popen([str(exe), "--ros-args", "-p", "checkpoint:=constant_velocity"], cwd=tmp_path,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    try:
        deadline, out = time.monotonic() + 60, ""
        while "predicting with" not in out and time.monotonic() < deadline and proc.poll() is None:
            out += proc.stdout.readline()
        assert "predicting with 'constant_velocity'" in out, out
        assert "mesh receiver" not in out, out  # its child process started from the install too
        assert proc.poll() is None
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=20)
    # the installed copies are the ones that ran: code and messages from the workspace, not the venv
    probe = subprocess.run([sys.executable, "-c", "import coopdiff_ros, coopdiff_msgs; "
                            "print(coopdiff_ros.__file__); print(coopdiff_msgs.__file__)"],
                           env=env, capture_output=True, text=True, cwd=tmp_path)
    paths = probe.stdout.split()
    assert len(paths) == 2 and all(p.startswith(str(install)) for p in paths), probe.stdout + probe.stderr
