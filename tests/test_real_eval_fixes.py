"""The evaluation fixes of the real-data work: object points keyed by content, and ground truth
labelled from the same object points as the predictions."""

import numpy as np
import pytest

from coopdiff_core.body import global_rotations
from coopdiff_core.data.windows import WindowConfig
from coopdiff_core.evaluate import evaluation_windows, ground_truth
from coopdiff_core.metrics import window_metrics
from coopdiff_core.objects import ObjectTemplate
from coopdiff_core.predictor import Predictor

from .test_bags import handmade_sequence

pytestmark = pytest.mark.unit


def test_object_points_of_same_named_objects_of_other_sizes_differ():
    predictor = Predictor.baseline("constant_velocity")
    small = handmade_sequence().template
    large = ObjectTemplate(small.name, 3.0 * small.vertices, small.faces)  # same name, same vertex count
    p_small, p_large = predictor._object_points(small), predictor._object_points(large)
    assert np.allclose(p_large, 3.0 * p_small)
    assert np.allclose(predictor._object_points(small), p_small)


def test_the_true_future_scores_precision_and_recall_one():
    seq = handmade_sequence(frames=80)
    cfg = WindowConfig()
    windows = evaluation_windows([seq], cfg)
    touched = 0
    for s, start in windows:
        gt, points = ground_truth(s, start, cfg)
        pred = {k: v[None] for k, v in gt.items() if k in ("joints", "local_rotations", "object_rotation",
                                                             "object_translation")}
        pred["global_rotations"] = global_rotations(gt["local_rotations"])[None]
        pred["contact_labels"] = gt["contact_labels"][None].astype(np.float32)
        m = window_metrics(pred, gt, points)
        touched += int(gt["contact_labels"].any())
        if gt["contact_labels"].any():
            assert m["tp"][0] > 0 and m["fp"][0] == 0 and m["fn"][0] == 0
    assert touched > 0
