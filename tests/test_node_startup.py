"""Bad start-up parameters stop the node with one line and exit code 2, never a traceback."""

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.system

ANTICIPATOR = Path(sys.executable).parent / "anticipator"


@pytest.mark.parametrize("param, message", [
    ("checkpoint:=/nonexistent.safetensors", "checkpoint not found"),
    ("sampling_steps:=-1", "sampling_steps"),
    ("template_file:=/nonexistent.obj", "cannot read object mesh"),
    ("num_samples:=0", "num_samples out of range"),
    ("device:=cuda:0", "no CUDA device"),
    ("num_samples:=abc", "num_samples"),
    ("fallback:=sometimes", "fallback must be one of"),
])
def test_bad_parameter_gives_one_line_and_exit_2(param, message, tmp_path):
    if param.startswith("device") and __import__("torch").cuda.is_available():
        pytest.skip("this machine has CUDA")
    done = subprocess.run([str(ANTICIPATOR), "--ros-args", "-p", param], capture_output=True, text=True, timeout=120,
                          cwd=tmp_path)
    out = (done.stdout + done.stderr).strip().splitlines()
    assert done.returncode == 2, out
    assert len(out) == 1 and out[0].startswith("error: anticipator:") and message in out[0], out


def test_truncated_checkpoint_gives_one_line_and_exit_2(tmp_path):
    from coopdiff_core.predictor import EMBEDDED_CHECKPOINT

    truncated = tmp_path / "truncated.safetensors"
    truncated.write_bytes(EMBEDDED_CHECKPOINT.read_bytes()[:5000])
    done = subprocess.run([str(ANTICIPATOR), "--ros-args", "-p", f"checkpoint:={truncated}"], capture_output=True,
                          text=True, timeout=120, cwd=tmp_path)
    out = (done.stdout + done.stderr).strip().splitlines()
    assert done.returncode == 2 and len(out) == 1 and "truncated.safetensors" in out[0], out
