"""coopdiff-bench runs end to end and writes the documented JSON layout (no timing is asserted)."""

import json
import os

import pytest

from coopdiff_ros.tools.bench_cli import main as bench_main

pytestmark = pytest.mark.system


@pytest.fixture(autouse=True)
def own_domain(monkeypatch):
    """The bench's nodes in a DDS domain of their own: a stopped node stays in the graph's discovery
    for its lease, and must not meet the nodes of the tests that follow."""
    # scripts/test.sh takes the run's domain from 10-99; this one is another of those (below 102, clear
    # of Linux's ephemeral ports)
    monkeypatch.setenv("ROS_DOMAIN_ID", str((int(os.environ.get("ROS_DOMAIN_ID", "10")) - 10 + 45) % 90 + 10))


def test_quick_bench_writes_the_documented_layout(tmp_path):
    out = tmp_path / "bench.json"
    bench_main(["--json", str(out), "--quick", "--runtime", "torch"])  # no export of the paper-size model
    result = json.loads(out.read_text())
    assert set(result) >= {"machine", "predictor", "peak_gflops", "node"}
    assert {"cpu", "logical_cores", "torch", "torch_threads"} <= set(result["machine"])
    assert result["peak_gflops"] > 0
    keys = {"config", "sampler", "steps", "samples", "p50_ms", "p95_ms", "mpjpe_h_mm", "trans_mm", "gflop"}
    assert all(keys <= set(row) for row in result["predictor"])
    shipped = [r for r in result["predictor"] if r["config"] == "shipped"]
    paper = [r for r in result["predictor"] if r["config"] == "paper"]
    assert shipped and paper and all(r["mpjpe_h_mm"] > 0 for r in shipped)
    # FLOPs grow with steps, samples and size
    by = {(r["config"], r["steps"], r["samples"]): r["gflop"] for r in result["predictor"]}
    assert by["shipped", 10, 1] > by["shipped", 5, 1] and by["shipped", 5, 8] > by["shipped", 5, 1]
    assert by["paper", 5, 1] > 10 * by["shipped", 5, 1]
    node = result["node"]
    assert {"p50_ms", "p95_ms", "backlog"} <= set(node) and node["predictions"] > 0
    assert "| shipped | ddim | 5 | 1 |" in out.with_suffix(".md").read_text()
    assert out.with_suffix(".png").stat().st_size > 10_000


def test_targets_run_writes_every_target_and_prints_them(tmp_path, capsys):
    """--targets --quick: the layout of the one-run target check (the node with the correction
    on and a core kept busy, as in the full run, but for a few seconds)."""
    out = tmp_path / "targets.json"
    bench_main(["--json", str(out), "--targets", "--quick", "--node-seconds", "3"])
    result = json.loads(out.read_text())
    targets = result["targets"]
    assert set(targets) == {"k1_p50_ms", "k8_p50_ms", "k1_correction_p50_ms", "speedup_vs_eager",
                            "student_k1_p50_ms", "student_k8_p50_ms", "student_k1_correction_p50_ms",
                            "student_k8_over_teacher_k1", "student_k1_over_teacher_k1",
                            "student_k1_correction_over_teacher_k1_correction",
                            "node_predicted_fraction", "node_history_resets", "node_p95_ms"}
    plan = {(r["model"], r["steps"], r["runtime"], r["num_samples"], r["correction"]) for r in result["rows"]}
    assert plan == ({("teacher", 5, r, k, c) for r in ("torch", "onnxruntime") for k in (1, 8) for c in (False, True)}
                    | {("student", 1, "onnxruntime", k, c) for k in (1, 8) for c in (False, True)})
    # the ratios are of the same run's rows
    assert targets["student_k1_over_teacher_k1"] == round(targets["student_k1_p50_ms"] / targets["k1_p50_ms"], 3)
    assert all(r["p50_ms"] > 0 for r in result["rows"])
    assert result["max_abs_difference_m"] < 1e-2  # the two paths predict the same futures
    node = result["node"]
    assert node["busy_core"] and node["parameters"]["correction"] == "true" and node["predictions"] > 0
    assert node["parameters"]["num_samples"] == 8  # the node run is at K = 8
    floor = result["arithmetic_floor"]  # K = 8 does 8 times K = 1's arithmetic
    assert floor["k1_gflop"] > 0 and abs(floor["k8_gflop"] / floor["k1_gflop"] - 8) < 0.5
    assert abs(floor["k8_ms"] - 1000 * floor["k8_gflop"] / floor["peak_gflops"]) < 0.05
    printed = capsys.readouterr().out
    assert "| k1_p50_ms | <= 5.0 |" in printed and "| node_history_resets | <= 0 |" in printed
    assert "| student_k1_over_teacher_k1 | <= 0.25 |" in printed
    assert "arithmetic alone at this core's peak" in printed


def test_recovery_run_times_each_class_and_counts_it(tmp_path, capsys):
    out = tmp_path / "recovery.json"
    bench_main(["--json", str(out), "--recovery", "--quick"])
    result = json.loads(out.read_text())["recovery"]
    rows = {r["class"]: r for r in result["classes"]}
    assert set(rows) == {"jump of 1e6 m", "mesh of 2,000,000 vertices"}
    assert result["all_recovered"] and result["all_running"]
    # refused from its size and counted; whether the history also restarts depends on how busy the machine
    # is while the 48 MB arrive (a benchmark's figure, docs/performance.md), so it is not asserted here
    assert "rejected" in rows["mesh of 2,000,000 vertices"]["counted"]
    assert "jumps" in rows["jump of 1e6 m"]["counted"]
    assert "| jump of 1e6 m |" in capsys.readouterr().out
