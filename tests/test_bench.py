"""coopdiff-bench runs end to end and writes the documented JSON layout (no timing is asserted)."""

import json

from coopdiff_ros.bench_cli import main as bench_main


def test_quick_bench_writes_the_documented_layout(tmp_path):
    out = tmp_path / "bench.json"
    bench_main(["--json", str(out), "--quick"])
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


def test_node_only_run_with_the_correction(tmp_path):
    out = tmp_path / "node.json"
    bench_main(["--json", str(out), "--node-only", "--node-correction"])
    node = json.loads(out.read_text())["node"]
    assert node["parameters"]["correction"] == "true" and node["predictions"] > 0
    assert node["inference_p50_ms"] > 0
