"""InterDiff's metrics on future frames, in the window's canonical frame.

Per window and sample (lower is better unless noted):
  mpjpe_h_mm        mean L2 over the 22 body joints, mm
  mpjpe_o_mm        mean L2 over object surface points (the template sample), mm
  trans_mm          L2 of the object centroid, mm
  rot_q1e3          min(|q - q_gt|_1, |q + q_gt|_1) x 1000 (the paper's tables)
  rot_deg           geodesic angle of the object rotation, degrees
  pene_permille     share of object surface points inside the body surface, x 1000
  contact_dist_mm   on frames with ground-truth contact: gap between the predicted
                    object and the predicted body surface (0 when touching or inside), mm
  contact_precision / contact_recall (higher is better): predicted per-frame region
                    labels against ground truth, pooled over all windows
One sample (sample 0) and best-of-K (each metric's own best over K samples).
"""

from __future__ import annotations

import numpy as np

from coopdiff_core.body import FreeBody
from coopdiff_core.geometry import matrix_to_quaternion, quaternion_distance_l1

LOWER_IS_BETTER = ("mpjpe_h_mm", "mpjpe_o_mm", "trans_mm", "rot_q1e3", "rot_deg", "pene_permille", "contact_dist_mm")
COUNTS = ("tp", "fp", "fn")


def window_metrics(pred: dict, gt: dict, object_points: np.ndarray, body=None,
                   surface: bool = True) -> dict[str, np.ndarray]:
    """Metrics (K,) of K predicted futures against one ground-truth future.

    pred: joints (K,T,22,3), global_rotations (K,T,22,3,3) of the joints, object_rotation (K,T,3,3),
          object_translation (K,T,3), contact_labels (K,T,22);
    gt:   the same keys without K (contact_labels as bool); object_points (P, 3) in the object frame.
    surface=False leaves out what needs the body surface (pene_permille, contact_dist_mm and the
    contact counts), the costly part."""
    body = body or FreeBody()
    out = {}
    out["mpjpe_h_mm"] = 1000 * np.linalg.norm(pred["joints"] - gt["joints"], axis=-1).mean(axis=(1, 2))
    pts = np.einsum("ktab,pb->ktpa", pred["object_rotation"], object_points) + pred["object_translation"][..., None, :]
    pts_gt = np.einsum("tab,pb->tpa", gt["object_rotation"], object_points) + gt["object_translation"][:, None, :]
    out["mpjpe_o_mm"] = 1000 * np.linalg.norm(pts - pts_gt, axis=-1).mean(axis=(1, 2))
    out["trans_mm"] = 1000 * np.linalg.norm(pred["object_translation"] - gt["object_translation"], axis=-1).mean(1)
    q = matrix_to_quaternion(pred["object_rotation"])
    q_gt = matrix_to_quaternion(gt["object_rotation"])
    out["rot_q1e3"] = 1000 * quaternion_distance_l1(q, q_gt).mean(1)
    rel = np.einsum("ktji,tjl->ktil", pred["object_rotation"], gt["object_rotation"])  # R^T R_gt
    cos = np.clip((np.trace(rel, axis1=-2, axis2=-1) - 1) / 2, -1.0, 1.0)
    out["rot_deg"] = np.degrees(np.arccos(cos)).mean(1)
    if not surface:
        return out

    k, t = pred["joints"].shape[:2]
    glob = pred["global_rotations"]
    sdf = body.signed_distance(pred["joints"].reshape(k * t, -1, 3), glob.reshape(k * t, -1, 3, 3),
                               pts.reshape(k * t, -1, 3)).reshape(k, t, -1)
    out["pene_permille"] = 1000 * (sdf < 0).mean(axis=(1, 2))
    touching = gt["contact_labels"].any(-1)  # (T,)
    gap = np.maximum(sdf.min(-1), 0.0)      # (K, T)
    out["contact_dist_mm"] = (1000 * gap[:, touching].mean(1) if touching.any() else np.full(k, np.nan))

    predicted = pred["contact_labels"] > 0.5
    truth = gt["contact_labels"].astype(bool)[None]
    out["tp"] = (predicted & truth).sum(axis=(1, 2)).astype(float)
    out["fp"] = (predicted & ~truth).sum(axis=(1, 2)).astype(float)
    out["fn"] = (~predicted & truth).sum(axis=(1, 2)).astype(float)
    return out


def aggregate(per_window: list[dict[str, np.ndarray]]) -> dict[str, float]:
    """Mean over windows for sample 0 and for the best of K; precision/recall pooled."""
    if not per_window:
        raise ValueError("no windows to aggregate")
    k = len(per_window[0]["mpjpe_h_mm"])
    result: dict[str, float] = {}
    for name in LOWER_IS_BETTER:
        values = np.array([w[name] for w in per_window])  # (W, K)
        result[name] = float(np.nanmean(values[:, 0])) if np.isfinite(values[:, 0]).any() else float("nan")
        if k > 1:
            best = np.nanmin(np.where(np.isfinite(values), values, np.inf), axis=1)
            best = best[np.isfinite(best)]
            result[f"{name}_best_of_{k}"] = float(best.mean()) if len(best) else float("nan")
    counts = {c: np.array([w[c] for w in per_window]) for c in COUNTS}  # (W, K)

    def pr(tp, fp, fn):
        precision = tp / (tp + fp) if tp + fp else float("nan")
        recall = tp / (tp + fn) if tp + fn else float("nan")
        return precision, recall

    p, r = pr(*(counts[c][:, 0].sum() for c in COUNTS))
    result["contact_precision"], result["contact_recall"] = float(p), float(r)
    if k > 1:
        f1 = 2 * counts["tp"] / np.maximum(2 * counts["tp"] + counts["fp"] + counts["fn"], 1)
        best = f1.argmax(axis=1)
        pick = {c: counts[c][np.arange(len(best)), best].sum() for c in COUNTS}
        p, r = pr(pick["tp"], pick["fp"], pick["fn"])
        result[f"contact_precision_best_of_{k}"], result[f"contact_recall_best_of_{k}"] = float(p), float(r)
    return result
