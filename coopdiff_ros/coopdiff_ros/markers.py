"""RViz / Foxglove markers of a prediction (visualization_msgs/MarkerArray): skeleton lines, the
object mesh, contact spheres, one namespace per sample; and the calibrated regions of sample 0 at one
future frame as translucent spheres (namespace `regions`)."""

from __future__ import annotations

import numpy as np

from coopdiff_core.body import PARENTS
from coopdiff_core.io.messages import header_msg, point_msgs, pose_msg
from coopdiff_ros.message_types import live_types as types

SKELETON_FRAMES = (4, 14, 24)   # future frames drawn (0.17, 0.5, 0.83 s ahead)
LIFETIME_S = 1.0                 # stale markers vanish when predictions stop


def _color(rgb, alpha: float):
    return types("std_msgs/msg/ColorRGBA")(r=float(rgb[0]), g=float(rgb[1]), b=float(rgb[2]), a=float(alpha))


def prediction_markers(seconds: float, frame_id: str, pred, template, regions: tuple | None = None,
                       region_frame: int = 0) -> object:
    """The markers of `pred`; `regions` as HOIPrediction carries them, drawn at future frame `region_frame`
    (1-based; 0: the last)."""
    marker_cls = types("visualization_msgs/msg/Marker")
    header = header_msg(types, seconds, frame_id)
    lifetime = types("builtin_interfaces/msg/Duration")(sec=int(LIFETIME_S), nanosec=0)
    identity = pose_msg(types, np.eye(3), np.zeros(3))
    bones = [(j, p) for j, p in enumerate(PARENTS) if p >= 0]
    tris = template.vertices[template.faces.ravel()] if len(template.faces) else template.vertices
    markers = []
    frames = [f for f in SKELETON_FRAMES if f < pred.joints.shape[1]] or [pred.joints.shape[1] - 1]
    for k in range(pred.joints.shape[0]):
        alpha = 1.0 if k == 0 else 0.35
        ns = f"sample_{k}"
        segs = np.array([[pred.joints[k, f, j], pred.joints[k, f, p]] for f in frames for j, p in bones])
        markers.append(marker_cls(header=header, ns=ns, id=0, type=marker_cls.LINE_LIST, action=marker_cls.ADD,
                                  pose=identity, scale=types("geometry_msgs/msg/Vector3")(x=0.02, y=0.0, z=0.0),
                                  color=_color((0.15, 0.4, 0.9), alpha), lifetime=lifetime,
                                  points=point_msgs(types, segs.reshape(-1, 3))))
        last = pred.joints.shape[1] - 1
        mesh = len(template.faces) > 0
        size = 1.0 if mesh else 0.01  # triangles are drawn at scale 1; bare vertices as 1 cm spheres
        markers.append(marker_cls(header=header, ns=ns, id=1,
                                  type=marker_cls.TRIANGLE_LIST if mesh else marker_cls.SPHERE_LIST,
                                  action=marker_cls.ADD,
                                  pose=pose_msg(types, pred.object_rotation[k, last], pred.object_translation[k, last]),
                                  scale=types("geometry_msgs/msg/Vector3")(x=size, y=size, z=size),
                                  color=_color((0.95, 0.55, 0.1), 0.8 * alpha), lifetime=lifetime,
                                  points=point_msgs(types, tris)))
        touching = pred.contact_points[k][pred.contact_labels[k] > 0.5]
        markers.append(marker_cls(header=header, ns=ns, id=2, type=marker_cls.SPHERE_LIST, action=marker_cls.ADD,
                                  pose=identity, scale=types("geometry_msgs/msg/Vector3")(x=0.04, y=0.04, z=0.04),
                                  color=_color((0.85, 0.1, 0.1), alpha), lifetime=lifetime,
                                  points=point_msgs(types, touching.reshape(-1, 3))))
    if regions is not None:
        _, joint_radius, object_radius = regions
        f = min(region_frame, len(object_radius)) - 1 if region_frame else len(object_radius) - 1
        centres = np.concatenate([pred.joints[0, f], pred.object_translation[0, f][None]])
        radii = np.concatenate([joint_radius[f], object_radius[f:f + 1]])
        for i, (centre, r) in enumerate(zip(centres, radii)):
            d = float(2 * r)  # a sphere marker's scale is its diameter
            markers.append(marker_cls(header=header, ns="regions", id=i, type=marker_cls.SPHERE, action=marker_cls.ADD,
                                      pose=pose_msg(types, np.eye(3), centre),
                                      scale=types("geometry_msgs/msg/Vector3")(x=d, y=d, z=d),
                                      color=_color((0.2, 0.8, 0.3) if i < len(joint_radius[f]) else (0.95, 0.55, 0.1),
                                                   0.15), lifetime=lifetime))
    return types("visualization_msgs/msg/MarkerArray")(markers=markers)
