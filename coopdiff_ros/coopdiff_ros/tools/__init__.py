"""Tools that run the anticipator node, apart from the node's own modules: the benchmark
(bench_cli, recovery), the main job (demo) and the scoring of a recorded bag (evaluate_bag)."""
