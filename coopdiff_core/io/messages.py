"""Messages <-> core arrays, for both live rclpy types and rosbags bag types.

Both libraries build messages from keyword arguments with the same field
names, so every function here takes `types`: a callable mapping a ROS type
name ('geometry_msgs/msg/Point') to its class. `bag_types()` (coopdiff_core.io.bags) and
`live_types()` (coopdiff_ros.message_types, rclpy) provide one.
"""

from __future__ import annotations

import array
from typing import Callable

import numpy as np

from coopdiff_core.body import JOINT_NAMES, NUM_JOINTS
from coopdiff_core.geometry import matrix_to_quaternion, quaternion_to_matrix
from coopdiff_core.io.mesh_cdr import mesh_layout
from coopdiff_core.objects import ObjectTemplate
from coopdiff_core.skeletons import Skeleton

TypeLookup = Callable[[str], type]


def stamp_msg(types: TypeLookup, seconds: float):
    ns = int(round(seconds * 1e9))
    return types("builtin_interfaces/msg/Time")(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def duration_msg(types: TypeLookup, seconds: float):
    ns = int(round(seconds * 1e9))
    return types("builtin_interfaces/msg/Duration")(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_nanoseconds(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def header_msg(types: TypeLookup, seconds: float, frame_id: str):
    return types("std_msgs/msg/Header")(stamp=stamp_msg(types, seconds), frame_id=frame_id)


def point_msgs(types: TypeLookup, xyz: np.ndarray) -> list:
    point = types("geometry_msgs/msg/Point")
    return [point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in xyz]


def quaternion_msgs(types: TypeLookup, xyzw: np.ndarray) -> list:
    quat = types("geometry_msgs/msg/Quaternion")
    return [quat(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])) for q in xyzw]


def points_array(points) -> np.ndarray:
    return np.array([[p.x, p.y, p.z] for p in points], dtype=np.float64).reshape(-1, 3)


def quaternions_array(quats) -> np.ndarray:
    return np.array([[q.x, q.y, q.z, q.w] for q in quats], dtype=np.float64).reshape(-1, 4)


def pose_msg(types: TypeLookup, rotation: np.ndarray, translation: np.ndarray):
    return pose_msgs(types, np.asarray(rotation)[None], np.asarray(translation)[None])[0]


def pose_msgs(types: TypeLookup, rotations: np.ndarray, translations: np.ndarray) -> list:
    """Poses for rotations (N, 3, 3) and translations (N, 3), converted in one call."""
    pose = types("geometry_msgs/msg/Pose")
    return [pose(position=p, orientation=q) for p, q in
            zip(point_msgs(types, translations), quaternion_msgs(types, matrix_to_quaternion(rotations)))]


def pose_arrays(pose) -> tuple[np.ndarray, np.ndarray]:
    """geometry_msgs/Pose -> (3x3 rotation, translation)."""
    q = quaternions_array([pose.orientation])[0]
    norm = np.linalg.norm(q)
    if not np.isfinite(norm) or norm < 1e-6:
        raise ValueError(f"pose orientation is not a valid quaternion: {q}")
    return quaternion_to_matrix(q / norm), points_array([pose.position])[0]


def human_pose_msg(types: TypeLookup, seconds: float, frame_id: str, body_model: str, local_rotations: np.ndarray | None,
                   pelvis: np.ndarray, joints: np.ndarray, betas: np.ndarray, joint_names=JOINT_NAMES,
                   confidence: np.ndarray | None = None):
    """A HumanPose; `local_rotations` None: positions only (a tracker's `joint_names`, `confidence`)."""
    (root,) = point_msgs(types, np.asarray(pelvis)[None])
    rotations = [] if local_rotations is None else quaternion_msgs(types, matrix_to_quaternion(local_rotations))
    return types("coopdiff_msgs/msg/HumanPose")(
        header=header_msg(types, seconds, frame_id), body_model=body_model, joint_names=list(joint_names),
        root_translation=root, local_rotations=rotations, joint_positions=point_msgs(types, joints),
        betas=np.asarray(betas, dtype=np.float32),
        joint_confidence=np.asarray([] if confidence is None else confidence, dtype=np.float32))


def joint_names_mismatch(names: tuple[str, ...], expected: tuple[str, ...] = JOINT_NAMES) -> str:
    """What is wrong with a joint-name list, in a few words."""
    if len(names) != len(expected):
        return f"got {len(names)} names"
    i = next(i for i, (a, b) in enumerate(zip(names, expected)) if a != b)
    if sorted(names) == sorted(expected):
        return f"got the right names in another order ('{names[i]}' at index {i}, expected '{expected[i]}')"
    return f"got '{names[i]}' at index {i}, expected '{expected[i]}'"


def human_pose_arrays(msg) -> dict[str, np.ndarray]:
    """HumanPose -> local rotations (22,3,3), pelvis (3,), joints (22,3), betas.
    Raises ValueError when the joint set or values are unusable."""
    names = tuple(msg.joint_names)
    if names != JOINT_NAMES:
        raise ValueError(f"HumanPose joint_names must be the {NUM_JOINTS} SMPL-H body joints in order: "
                         f"{joint_names_mismatch(names)}")
    quats = quaternions_array(msg.local_rotations)
    joints = points_array(msg.joint_positions)
    if len(quats) != NUM_JOINTS or len(joints) != NUM_JOINTS:
        raise ValueError(f"HumanPose needs {NUM_JOINTS} rotations and positions, got {len(quats)} and {len(joints)}")
    pelvis = points_array([msg.root_translation])[0]
    if not (np.all(np.isfinite(quats)) and np.all(np.isfinite(joints)) and np.all(np.isfinite(pelvis))):
        raise ValueError("HumanPose contains NaN or inf")
    norms = np.linalg.norm(quats, axis=1)
    if np.any(norms < 1e-6):
        raise ValueError("HumanPose has a zero quaternion")
    return {"local_rotations": quaternion_to_matrix(quats / norms[:, None]), "pelvis": pelvis, "joints": joints,
            "betas": np.asarray(msg.betas, dtype=np.float32)}


def tracked_pose_arrays(msg, skeleton: Skeleton) -> dict:
    """HumanPose as the node reads it with its `skeleton` parameter: positions (J, 3) of the
    layout's joints, NaN where not seen (NaN or inf in the message); confidence (J,) or None
    (empty: all 1); local rotations (22, 3, 3), or None when the message has none (positions
    only, always so for a tracker). Raises ValueError when the message cannot be read so."""
    names = tuple(msg.joint_names)
    if names != skeleton.joint_names:
        what = "the 22 SMPL-H body joints" if skeleton.name == "smplh" else f"the {skeleton.name} joints"
        raise ValueError(f"HumanPose joint_names must be {what} in order (parameter skeleton): "
                         f"{joint_names_mismatch(names, skeleton.joint_names)}")
    positions = points_array(msg.joint_positions).astype(np.float64)
    if len(positions) != len(names):
        raise ValueError(f"HumanPose has {len(positions)} joint positions for {len(names)} joint names")
    positions[~np.isfinite(positions).all(axis=-1)] = np.nan
    confidence = np.asarray(msg.joint_confidence, dtype=np.float64)
    if len(confidence) and len(confidence) != len(names):
        raise ValueError(f"HumanPose has {len(confidence)} joint confidences for {len(names)} joints")
    quats = quaternions_array(msg.local_rotations)
    rotations = None
    if len(quats):
        if skeleton.name != "smplh":
            raise ValueError(f"HumanPose local_rotations must be empty with skeleton {skeleton.name}")
        if len(quats) != NUM_JOINTS:
            raise ValueError(f"HumanPose needs {NUM_JOINTS} rotations or none, got {len(quats)}")
        norms = np.linalg.norm(quats, axis=1)
        if not np.all(np.isfinite(quats)) or np.any(norms < 1e-6):
            raise ValueError("HumanPose has a NaN, inf or zero quaternion")
        rotations = quaternion_to_matrix(quats / norms[:, None])
    return {"positions": positions, "confidence": confidence if len(confidence) else None,
            "local_rotations": rotations}


def object_pose_msg(types: TypeLookup, seconds: float, frame_id: str, rotation, translation):
    return types("geometry_msgs/msg/PoseStamped")(header=header_msg(types, seconds, frame_id),
                                                  pose=pose_msg(types, rotation, translation))


def mesh_msg(types: TypeLookup, template: ObjectTemplate):
    tri = types("shape_msgs/msg/MeshTriangle")
    triangles = [tri(vertex_indices=np.asarray(f, dtype=np.uint32)) for f in template.faces]
    return types("shape_msgs/msg/Mesh")(triangles=triangles, vertices=point_msgs(types, template.vertices))


def template_from_mesh(name: str, msg) -> ObjectTemplate:
    faces = np.array([list(t.vertex_indices) for t in msg.triangles], dtype=np.int64).reshape(-1, 3)
    return ObjectTemplate(name, points_array(msg.vertices), faces)


def template_from_mesh_cdr(name: str, raw: bytes) -> ObjectTemplate:
    """A serialised shape_msgs/Mesh (little-endian CDR, layout in `mesh_cdr`) -> template, decoded with numpy."""
    n_tri, n_vert, tri_at, vert_at = mesh_layout(raw)
    faces = np.frombuffer(raw, dtype="<u4", count=3 * n_tri, offset=tri_at).reshape(-1, 3).astype(np.int64)
    verts = np.frombuffer(raw, dtype="<f8", count=3 * n_vert, offset=vert_at).reshape(-1, 3).copy()
    return ObjectTemplate(name, verts, faces)


def contact_set_msg(types: TypeLookup, seconds: float, frame_id: str, object_id: str, threshold: float,
                    regions: np.ndarray, object_vertices: np.ndarray):
    """regions: (V,) joint index per template vertex (-1 = none); object_vertices (V, 3) world."""
    idx = np.flatnonzero(regions >= 0)
    labels = np.zeros(NUM_JOINTS, dtype=bool)
    labels[regions[idx]] = True
    return types("coopdiff_msgs/msg/ContactSet")(
        header=header_msg(types, seconds, frame_id), object_id=object_id, threshold=float(threshold),
        region_names=list(JOINT_NAMES), region_in_contact=labels,
        template_indices=idx.astype(np.uint32), point_regions=regions[idx].astype(np.uint8),
        points=point_msgs(types, object_vertices[idx]))


def contact_regions_array(msg, num_vertices: int) -> np.ndarray:
    """ContactSet -> (V,) int8 region per template vertex (-1 = none)."""
    out = np.full(num_vertices, -1, dtype=np.int8)
    idx = np.asarray(msg.template_indices, dtype=np.int64)
    if len(idx) and idx.max() >= num_vertices:
        raise ValueError(f"ContactSet names vertex {idx.max()} but the template has {num_vertices}")
    out[idx] = np.asarray(msg.point_regions, dtype=np.int8)
    return out


def prediction_msg(types: TypeLookup, seconds: float, frame_id: str, object_id: str, pred, method: str = "",
                   object_method: str | None = None, regions: tuple | None = None) -> object:
    """coopdiff_core.predictor.Prediction -> HOIPrediction (layouts in the .msg file);
    `method`: the name of what predicted the body, `object_method` the object's (default: `method`);
    `regions`: (coverage, joint radius (Tf, 22), object radius (Tf,)) in metres, or None."""
    k, t = pred.joints.shape[:2]
    origin = np.asarray(pred.joints[0, 0, 0], dtype=np.float64)  # float32 offsets from here keep millimetres
    poses = pose_msgs(types, pred.object_rotation.reshape(k * t, 3, 3), pred.object_translation.reshape(k * t, 3))
    quats = matrix_to_quaternion(pred.global_rotations)
    message = types("coopdiff_msgs/msg/HOIPrediction")
    floats = _float32_sequence(message)
    return message(
        header=header_msg(types, seconds, frame_id),
        frame_period=duration_msg(types, pred.frame_period),
        horizon=t, num_samples=k, object_id=object_id, method=method,
        object_method=method if object_method is None else object_method,
        origin=point_msgs(types, origin[None])[0], joint_names=list(JOINT_NAMES),
        joint_positions=floats(pred.joints - origin), joint_rotations=floats(quats), object_poses=poses,
        contact_probability=floats(pred.contact_labels), contact_points=floats(pred.contact_points - origin),
        coverage=float(regions[0]) if regions else 0.0,
        joint_radius=floats(regions[1] if regions else []), object_radius=floats(regions[2] if regions else []))


def _float32_sequence(message: type) -> Callable[[object], object]:
    """How `message` takes a float32[] field: an rclpy class as array.array, the one form its generated
    code does not check element by element (a K = 8 prediction holds about 40,000 floats); a rosbags class
    as a numpy array."""
    if hasattr(message, "get_fields_and_field_types"):  # rosidl-generated (rclpy)
        return lambda values: array.array("f", np.ascontiguousarray(values, dtype=np.float32).tobytes())
    return lambda values: np.asarray(values, dtype=np.float32).ravel()


def prediction_arrays(msg) -> dict[str, np.ndarray]:
    """HOIPrediction -> arrays shaped (K, T, ...), for planners and scoring."""
    k, t, j = msg.num_samples, msg.horizon, len(msg.joint_names)
    rot_t = [pose_arrays(p) for p in msg.object_poses]
    origin = points_array([msg.origin])[0]
    return {
        "joints": np.asarray(msg.joint_positions, dtype=np.float64).reshape(k, t, j, 3) + origin,
        "joint_rotations": np.asarray(msg.joint_rotations, dtype=np.float64).reshape(k, t, j, 4),
        "object_rotation": np.stack([r for r, _ in rot_t]).reshape(k, t, 3, 3),
        "object_translation": np.stack([p for _, p in rot_t]).reshape(k, t, 3),
        "contact_probability": np.asarray(msg.contact_probability, dtype=np.float64).reshape(k, t, j),
        "contact_points": np.asarray(msg.contact_points, dtype=np.float64).reshape(k, t, j, 3) + origin,
        "frame_period": msg.frame_period.sec + msg.frame_period.nanosec * 1e-9,
        "coverage": float(msg.coverage),
        # (horizon, J) and (horizon,), metres; None without regions
        "joint_radius": np.asarray(msg.joint_radius, dtype=np.float64).reshape(t, j) if len(msg.joint_radius) else None,
        "object_radius": np.asarray(msg.object_radius, dtype=np.float64) if len(msg.object_radius) else None,
    }
