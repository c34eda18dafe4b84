"""The live pipeline, without ROS: what the anticipator node runs between its subscriptions and its publishers.

`InputGate` (gate.py) takes each incoming human pose, object pose, mesh and object name: it checks stamps,
frames, jumps and joint confidence, drops what cannot be used (counted, with its reason) and keeps the
history. `GuardedPredictor` (guarded.py) predicts a history with the model and constant velocity beside
it, publishes the fallback's choice of the two, and scores each prediction once its future has been seen.
`LivePipeline` (pipeline.py) builds both from the settings table (settings.py) and predicts on a worker
thread. The node (coopdiff_ros.anticipator) only moves messages in and out; `coopdiff-evaluate --methods
guarded` runs the same `GuardedPredictor` over recorded streams.
"""

from coopdiff_core.live.gate import STALE_INPUT_S, THROTTLE_S, GateLimits, InputGate, ThrottledLog
from coopdiff_core.live.guarded import GuardedPredictor, Step
from coopdiff_core.live.pipeline import LivePipeline

__all__ = ["STALE_INPUT_S", "THROTTLE_S", "GateLimits", "GuardedPredictor", "InputGate", "LivePipeline", "Step",
           "ThrottledLog"]
