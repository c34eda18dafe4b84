"""Shared fixtures: a per-test watchdog, the real BEHAVE sample (skipped when absent) and small copies of it."""

from __future__ import annotations

import contextlib
import faulthandler
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest

BEHAVE_SAMPLE = Path(__file__).resolve().parents[1].parent / "shared" / "behave_sample"
REALDATA = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"
SAMPLE_NAME = "Date01_Sub01_backpack_back"
# The slowest test takes about a minute. A test still running after this long is hung: dump every
# thread's stack and end the run, so CI fails instead of waiting. faulthandler's watchdog is a C
# thread, so it fires even while the main thread waits for the GIL (a node test once hung so).
WATCHDOG_S = float(os.environ.get("COOPDIFF_TEST_WATCHDOG_S", 600))
_real_stderr = None
# Each pytest-xdist worker talks DDS in a domain of its own (scripts/test.sh picks the run's), so a node
# one worker starts never hears another worker's replay.
if os.environ.get("PYTEST_XDIST_WORKER", "gw0") != "gw0":
    _worker = int(os.environ["PYTEST_XDIST_WORKER"][2:])
    os.environ["ROS_DOMAIN_ID"] = str((int(os.environ.get("ROS_DOMAIN_ID", "10")) - 10 + 23 * _worker) % 90 + 10)
# The ONNX graphs of the run's models (coopdiff_core.model.onnx_network) go to a cache of this run
# only, shared with the nodes the tests start: a test never reads a graph an earlier run left.
_OWN_CACHE = None if "COOPDIFF_CACHE" in os.environ else tempfile.mkdtemp(prefix="coopdiff-test-cache-")
if _OWN_CACHE:
    os.environ["COOPDIFF_CACHE"] = _OWN_CACHE


# Test tiers (pytest -m unit|integration|system): unit tests need nothing but the library, integration
# tests write and read files (bags, checkpoints, converted data, training runs), system tests run ROS 2
# over DDS, colcon or the benchmark. Each module declares its tier (`pytestmark`); tests/test_layout.py checks.
TIERS = ("unit", "integration", "system")

# Under pytest-xdist (`-n 2 --dist loadgroup`, the README's test command) the tests that stream into a running
# node run one after another on one worker: two of them side by side would share the CPU their nodes keep
# time on. The other tests (start-up errors, colcon, the rest) share the second worker.
STREAMING = ("test_node", "test_node_reliability", "test_bench", "test_ros2_cli")


def pytest_collection_modifyitems(config, items):
    for item in items:
        module = item.module.__name__.rsplit(".", 1)[-1]
        if module in STREAMING:
            item.add_marker(pytest.mark.xdist_group("streaming"))


def pytest_unconfigure(config):
    if _OWN_CACHE:
        shutil.rmtree(_OWN_CACHE, ignore_errors=True)


def pytest_configure(config):
    global _real_stderr
    capture = config.pluginmanager.getplugin("capturemanager")  # None under -p no:capture
    # fd 2 itself, not pytest's capture file (lost when the watchdog ends the process)
    with capture.global_and_fixture_disabled() if capture else contextlib.nullcontext():
        _real_stderr = os.fdopen(os.dup(2), "w")


@pytest.fixture(autouse=True)
def watchdog():
    faulthandler.dump_traceback_later(WATCHDOG_S, exit=True, file=_real_stderr)
    yield
    faulthandler.cancel_dump_traceback_later()


@pytest.fixture(scope="session")
def behave_sample() -> Path:
    if not (BEHAVE_SAMPLE / "sequences" / SAMPLE_NAME).is_dir():
        pytest.skip(f"BEHAVE sample not found at {BEHAVE_SAMPLE}")
    return BEHAVE_SAMPLE


@pytest.fixture(scope="session")
def realdata() -> Path:
    if not (REALDATA / "interact" / "OMOMO").is_dir():
        pytest.skip(f"real interaction data not found at {REALDATA}")
    return REALDATA


def write_behave_copy(src: Path, dst: Path, frames: int, name: str = SAMPLE_NAME) -> Path:
    """A BEHAVE-layout folder in `dst` holding the first `frames` frames of the sample
    (test scratch only: BEHAVE data never goes into the repository)."""
    seq_dst = dst / "sequences" / name
    seq_dst.mkdir(parents=True)
    for fname in ("smpl_fit_all.npz", "object_fit_all.npz"):
        with np.load(src / "sequences" / SAMPLE_NAME / fname, allow_pickle=False) as data:
            arrays = {k: (data[k][:frames] if data[k].ndim else data[k]) for k in data.files}
        np.savez(seq_dst / fname, **arrays)
    obj_dst = dst / "objects" / "backpack"
    obj_dst.mkdir(parents=True)
    (obj_dst / "backpack_f1000.ply").write_bytes((src / "objects" / "backpack" / "backpack_f1000.ply").read_bytes())
    return dst


@pytest.fixture
def small_behave(behave_sample, tmp_path) -> Path:
    return write_behave_copy(behave_sample, tmp_path / "behave", frames=60)
