"""The ROS package builds with colcon (ament_python) and its installed executable starts."""

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_colcon_build_installs_a_starting_anticipator(tmp_path):
    colcon = Path(sys.executable).parent / "colcon"
    assert colcon.exists(), "scripts/setup_env.sh installs colcon"
    env = dict(os.environ, AMENT_PREFIX_PATH=os.environ.get("AMENT_PREFIX_PATH", str(Path(sys.prefix))))
    source = tmp_path / "src"
    shutil.copytree(REPO, source, ignore=shutil.ignore_patterns(".venv", ".git", "build", "install", "log", "out",
                                                                 "runs", "*.egg-info", "__pycache__", "bags"))
    done = subprocess.run([str(colcon), "build", "--base-paths", str(source), "--packages-select", "coopdiff_ros"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    install = tmp_path / "install" / "coopdiff_ros"
    exe = install / "lib" / "coopdiff_ros" / "anticipator"
    assert exe.is_file() and os.access(exe, os.X_OK)
    assert (install / "share" / "ament_index" / "resource_index" / "packages" / "coopdiff_ros").is_file()
    assert (install / "share" / "coopdiff_ros" / "package.xml").is_file()
    site = next(install.glob("lib/python3*/site-packages"))
    run_env = dict(env, PYTHONPATH=str(site), PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([str(exe), "--ros-args", "-p", "checkpoint:=constant_velocity"], cwd=tmp_path,
                            env=run_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    try:
        deadline, out = time.monotonic() + 60, ""
        while "predicting with" not in out and time.monotonic() < deadline and proc.poll() is None:
            out += proc.stdout.readline()
        assert "predicting with 'constant_velocity'" in out, out
        assert proc.poll() is None
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=20)
    # the installed copy is the one that ran
    probe = subprocess.run([sys.executable, "-c", "import coopdiff_ros, sys; print(coopdiff_ros.__file__)"],
                           env=run_env, capture_output=True, text=True, cwd=tmp_path)
    assert str(tmp_path) in probe.stdout
