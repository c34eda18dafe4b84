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
from tqdm import tqdm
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
    return latencies_ms([predictor], histories, warmup, repeats)[0]


def latencies_ms(predictors: list[Predictor], histories: list[History], warmup: int = 5, repeats: int = 50,
                 desc: str | None = None, block: int = 10) -> list[dict]:
    """`latency_ms` of each predictor, timed in rounds: per round a warm-up call and `block` timed calls of
    each in turn, so that a machine whose speed drifts during the run (a shared one) slows them all alike
    and their ratios hold, while each is timed with the caches its own calls left, as in a node that runs
    one of them. `desc`: a progress bar of the rounds with this label."""
    for i in range(warmup):
        for predictor in predictors:
            predictor.predict(histories[i % len(histories)])
    times = [[] for _ in predictors]
    for first in tqdm(range(0, repeats, block), desc=desc, disable=desc is None, unit="round"):
        for predictor, own in zip(predictors, times):
            predictor.predict(histories[first % len(histories)])
            for i in range(first, min(first + block, repeats)):
                start = time.perf_counter()
                predictor.predict(histories[i % len(histories)])
                own.append(1000 * (time.perf_counter() - start))
    return [{"p50_ms": round(float(np.percentile(t, 50)), 2), "p95_ms": round(float(np.percentile(t, 95)), 2),
             "predictions": repeats} for t in times]


def gflop_per_prediction(predictor: Predictor, history: History) -> float:
    """FLOPs torch counts in one prediction (matmuls and attention; the numpy
    contact geometry is not counted), in GFLOP."""
    with FlopCounterMode(display=False) as counter:
        predictor.predict(history)
    return counter.get_total_flops() / 1e9
