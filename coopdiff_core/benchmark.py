"""Speed measurements of `Predictor`: latency, FLOPs, the machine's peak
matmul throughput and a description of the machine. `coopdiff-bench`
(coopdiff_ros/tools/bench_cli.py) puts them together with accuracy and the node's
end-to-end latency; nothing here is a timed test."""

from __future__ import annotations

import os
import platform
import time

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from coopdiff_core.predictor import History, Predictor


def machine_info() -> dict:
    """What the figures were measured on."""
    model = ""
    try:
        with open("/proc/cpuinfo") as f:
            model = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), "")
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = []
    return {"cpu": model or platform.processor(), "logical_cores": os.cpu_count(), "usable_cores": usable,
            "torch": torch.__version__, "torch_threads": torch.get_num_threads(), "python": platform.python_version(),
            "platform": platform.platform(), "load_average_at_start": load}


def peak_matmul_gflops(size: int = 1024, seconds: float = 2.0) -> float:
    """Best float32 matmul throughput over repeated (size x size) products, GFLOP/s."""
    a, b = torch.randn(size, size), torch.randn(size, size)
    torch.mm(a, b)
    best, deadline = float("inf"), time.perf_counter() + seconds
    while time.perf_counter() < deadline:
        start = time.perf_counter()
        torch.mm(a, b)
        best = min(best, time.perf_counter() - start)
    return 2 * size ** 3 / best / 1e9


def latency_ms(predictor: Predictor, histories: list[History], warmup: int = 5, repeats: int = 50) -> dict:
    """p50/p95 of `predictor.predict` over `repeats` calls after `warmup`, cycling through `histories`."""
    for i in range(warmup):
        predictor.predict(histories[i % len(histories)])
    times = []
    for i in range(repeats):
        start = time.perf_counter()
        predictor.predict(histories[i % len(histories)])
        times.append(1000 * (time.perf_counter() - start))
    return {"p50_ms": round(float(np.percentile(times, 50)), 2), "p95_ms": round(float(np.percentile(times, 95)), 2),
            "predictions": repeats}


def gflop_per_prediction(predictor: Predictor, history: History) -> float:
    """FLOPs torch counts in one prediction (matmuls and attention; the numpy
    contact geometry is not counted), in GFLOP."""
    with FlopCounterMode(display=False) as counter:
        predictor.predict(history)
    return counter.get_total_flops() / 1e9
