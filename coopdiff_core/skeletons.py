"""Tracker skeletons onto the model's 22 SMPL-H body joints, and back.

A robot's body tracker gives 3D positions of its own skeleton's joints, often
with a confidence each, and leaves out the occluded ones. `Skeleton.to_body`
maps one such frame onto the 22 joints the model reads:
  1. a joint the tracker has (or the mean of some of its joints: COCO's head
     is the mean of its ears) is taken from it when it is usable, i.e. finite
     with a confidence of at least `min_confidence`;
  2. joints a tracker lacks are derived from the usable ones: the pelvis from
     the hips, the neck from the shoulders, spine2 between spine1 and spine3
     where both are given, else spine1-3 along the pelvis-neck line, the collars along the neck-shoulder lines, the head above the neck
     and the feet ahead of the ankles, at proportions measured on the real
     training clips (OFFSETS, ALONG);
  3. a joint still missing is filled from the previous frame (its offset from
     its parent then, put on its parent now), or, without one, from the rest
     skeleton turned to the body's heading.
Steps 1 and 2 give the frame's usable joints; a caller rejects a frame with
too few. `Skeleton.from_body` goes the other way (the evaluation makes tracker
input from real clips with it): each tracker joint is put at the body joint it
maps to, and one with no counterpart (eyes, heels, hand tips) at the nearest
one, its alias.

Joint lists follow the trackers' documentation: COCO-17 keypoints, MediaPipe
BlazePose's 33 pose landmarks, Azure Kinect (and Orbbec) body tracking's 32
joints, Stereolabs ZED BODY_34 and BODY_38, OpenPose BODY_25, and the 21 joints of the
Human-Object Interaction recordings of Wan et al. 2022 (`hoi21`, all but spine2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coopdiff_core.body import FREE_REST_JOINTS, JOINT, JOINT_NAMES, NUM_JOINTS, PARENTS
from coopdiff_core.geometry import unit

COCO17 = ("nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder", "right_shoulder",
          "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hip", "right_hip", "left_knee",
          "right_knee", "left_ankle", "right_ankle")
BLAZEPOSE33 = ("nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye",
               "right_eye_outer", "left_ear", "right_ear", "mouth_left", "mouth_right", "left_shoulder",
               "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_pinky",
               "right_pinky", "left_index", "right_index", "left_thumb", "right_thumb", "left_hip", "right_hip",
               "left_knee", "right_knee", "left_ankle", "right_ankle", "left_heel", "right_heel",
               "left_foot_index", "right_foot_index")
AZURE_KINECT32 = ("PELVIS", "SPINE_NAVEL", "SPINE_CHEST", "NECK", "CLAVICLE_LEFT", "SHOULDER_LEFT", "ELBOW_LEFT",
                  "WRIST_LEFT", "HAND_LEFT", "HANDTIP_LEFT", "THUMB_LEFT", "CLAVICLE_RIGHT", "SHOULDER_RIGHT",
                  "ELBOW_RIGHT", "WRIST_RIGHT", "HAND_RIGHT", "HANDTIP_RIGHT", "THUMB_RIGHT", "HIP_LEFT",
                  "KNEE_LEFT", "ANKLE_LEFT", "FOOT_LEFT", "HIP_RIGHT", "KNEE_RIGHT", "ANKLE_RIGHT", "FOOT_RIGHT",
                  "HEAD", "NOSE", "EYE_LEFT", "EAR_LEFT", "EYE_RIGHT", "EAR_RIGHT")
ZED34 = ("PELVIS", "NAVAL_SPINE", "CHEST_SPINE", "NECK", "LEFT_CLAVICLE", "LEFT_SHOULDER", "LEFT_ELBOW",
         "LEFT_WRIST", "LEFT_HAND", "LEFT_HANDTIP", "LEFT_THUMB", "RIGHT_CLAVICLE", "RIGHT_SHOULDER",
         "RIGHT_ELBOW", "RIGHT_WRIST", "RIGHT_HAND", "RIGHT_HANDTIP", "RIGHT_THUMB", "LEFT_HIP", "LEFT_KNEE",
         "LEFT_ANKLE", "LEFT_FOOT", "RIGHT_HIP", "RIGHT_KNEE", "RIGHT_ANKLE", "RIGHT_FOOT", "HEAD", "NOSE",
         "LEFT_EYE", "LEFT_EAR", "RIGHT_EYE", "RIGHT_EAR", "LEFT_HEEL", "RIGHT_HEEL")
ZED38 = ("PELVIS", "SPINE_1", "SPINE_2", "SPINE_3", "NECK", "NOSE", "LEFT_EYE", "RIGHT_EYE", "LEFT_EAR",
         "RIGHT_EAR", "LEFT_CLAVICLE", "RIGHT_CLAVICLE", "LEFT_SHOULDER", "RIGHT_SHOULDER", "LEFT_ELBOW",
         "RIGHT_ELBOW", "LEFT_WRIST", "RIGHT_WRIST", "LEFT_HIP", "RIGHT_HIP", "LEFT_KNEE", "RIGHT_KNEE",
         "LEFT_ANKLE", "RIGHT_ANKLE", "LEFT_BIG_TOE", "RIGHT_BIG_TOE", "LEFT_SMALL_TOE", "RIGHT_SMALL_TOE",
         "LEFT_HEEL", "RIGHT_HEEL", "LEFT_HAND_THUMB_4", "RIGHT_HAND_THUMB_4", "LEFT_HAND_INDEX_1",
         "RIGHT_HAND_INDEX_1", "LEFT_HAND_MIDDLE_4", "RIGHT_HAND_MIDDLE_4", "LEFT_HAND_PINKY_1",
         "RIGHT_HAND_PINKY_1")
# Wan et al. 2022's Human-Object Interaction recordings (the paper's skeleton benchmark); the names are
# ours, from the joint tree of the dataset's own code (its rest bone directions tell the sides)
HOI21 = ("pelvis", "spine", "chest", "neck", "head", "left_clavicle", "left_shoulder", "left_elbow", "left_wrist",
         "right_clavicle", "right_shoulder", "right_elbow", "right_wrist", "left_hip", "left_knee", "left_ankle",
         "right_hip", "right_knee", "right_ankle", "left_foot", "right_foot")
OPENPOSE25 = ("Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "MidHip", "RHip",
              "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye", "REar", "LEar", "LBigToe",
              "LSmallToe", "LHeel", "RBigToe", "RSmallToe", "RHeel")

LIMBS = ("hip", "knee", "ankle", "shoulder", "elbow", "wrist")


def _sides(pattern: str, parts=LIMBS) -> dict[str, str]:
    """{left_knee: pattern with side and part filled in, ...}, e.g. "{SIDE}_{PART}" -> LEFT_KNEE."""
    out = {}
    for side in ("left", "right"):
        for part in parts:
            out[f"{side}_{part}"] = pattern.format(side=side, SIDE=side.upper(), S=side[0].upper(), part=part,
                                                   PART=part.upper(), Part=part.capitalize())
    return out


# body joint -> the tracker joint(s) it is taken from (a tuple: their mean)
BODY_FROM = {
    "coco17": {**_sides("{side}_{part}"), "head": ("left_ear", "right_ear")},
    "blazepose33": {**_sides("{side}_{part}"), "head": ("left_ear", "right_ear"),
                    "left_foot": "left_foot_index", "right_foot": "right_foot_index"},
    "azure_kinect32": {**_sides("{PART}_{SIDE}"), "pelvis": "PELVIS", "spine2": "SPINE_NAVEL",
                       "spine3": "SPINE_CHEST", "neck": "NECK", "left_collar": "CLAVICLE_LEFT",
                       "right_collar": "CLAVICLE_RIGHT", "head": "HEAD", "left_foot": "FOOT_LEFT",
                       "right_foot": "FOOT_RIGHT"},
    "zed34": {**_sides("{SIDE}_{PART}"), "pelvis": "PELVIS", "spine2": "NAVAL_SPINE", "spine3": "CHEST_SPINE",
              "neck": "NECK", "left_collar": "LEFT_CLAVICLE", "right_collar": "RIGHT_CLAVICLE", "head": "HEAD",
              "left_foot": "LEFT_FOOT", "right_foot": "RIGHT_FOOT"},
    "zed38": {**_sides("{SIDE}_{PART}"), "pelvis": "PELVIS", "spine1": "SPINE_1", "spine2": "SPINE_2",
              "spine3": "SPINE_3", "neck": "NECK", "left_collar": "LEFT_CLAVICLE", "right_collar": "RIGHT_CLAVICLE",
              "head": ("LEFT_EAR", "RIGHT_EAR"), "left_foot": ("LEFT_BIG_TOE", "LEFT_SMALL_TOE"),
              "right_foot": ("RIGHT_BIG_TOE", "RIGHT_SMALL_TOE")},
    "hoi21": {**_sides("{side}_{part}"), "pelvis": "pelvis", "spine1": "spine", "spine3": "chest", "neck": "neck",
              "head": "head", "left_collar": "left_clavicle", "right_collar": "right_clavicle",
              "left_foot": "left_foot", "right_foot": "right_foot"},
    # OpenPose's Neck and MidHip are the shoulders' and hips' midpoints, not SMPL's neck and pelvis
    "openpose25": {**_sides("{S}{Part}"), "head": ("LEar", "REar"),
                   "left_foot": ("LBigToe", "LSmallToe"), "right_foot": ("RBigToe", "RSmallToe")},
}
TRACKER_JOINTS = {"coco17": COCO17, "blazepose33": BLAZEPOSE33, "azure_kinect32": AZURE_KINECT32, "zed34": ZED34,
                  "zed38": ZED38, "openpose25": OPENPOSE25, "hoi21": HOI21}
SKELETONS = ("smplh", *TRACKER_JOINTS)  # smplh: the 22 body joints themselves


def body_frame(left_hip, right_hip, pelvis, neck) -> np.ndarray:
    """(3, 3) columns: left, up, forward of a body (up from the pelvis to the neck)."""
    up = unit(neck - pelvis)
    left = unit(left_hip - right_hip)
    left = unit(left - up * (left @ up))
    return np.stack([left, up, np.cross(left, up)], axis=1)


REST = FREE_REST_JOINTS
REST_FRAME = body_frame(REST[JOINT["left_hip"]], REST[JOINT["right_hip"]], REST[JOINT["pelvis"]], REST[JOINT["neck"]])


@dataclass(frozen=True)
class Skeleton:
    """One input layout: `smplh` (the 22 body joints) or a tracker's (TRACKER_JOINTS)."""

    name: str = "smplh"

    def __post_init__(self):
        if self.name not in SKELETONS:
            raise ValueError(f"unknown skeleton '{self.name}', expected one of {', '.join(SKELETONS)}")

    @property
    def joint_names(self) -> tuple[str, ...]:
        return JOINT_NAMES if self.name == "smplh" else TRACKER_JOINTS[self.name]

    @property
    def _sources(self) -> dict[int, list[int]]:
        """body joint index -> indices of the tracker joints it is the mean of."""
        if self.name == "smplh":
            return {j: [j] for j in range(NUM_JOINTS)}
        index = {n: i for i, n in enumerate(self.joint_names)}
        return {JOINT[body]: [index[n] for n in ((src,) if isinstance(src, str) else src)]
                for body, src in BODY_FROM[self.name].items()}

    def to_body(self, positions: np.ndarray, confidence: np.ndarray | None = None, min_confidence: float = 0.0,
                previous: np.ndarray | None = None) -> tuple[np.ndarray, int, int]:
        """One frame of this layout's joints (J, 3) (NaN: missing), their confidences (J,) or None
        (all 1) -> the 22 body joints (22, 3), how many of them came from usable input (seen, or
        derived from seen joints; module docstring), and how many of those the layout gives were
        not seen. `previous` (22, 3) is the last frame's result, for filling."""
        positions = np.asarray(positions, dtype=np.float64)
        if positions.shape != (len(self.joint_names), 3):
            raise ValueError(f"{self.name} needs {len(self.joint_names)} joint positions, got {positions.shape[0]}")
        usable = np.all(np.isfinite(positions), axis=-1)
        if confidence is not None:
            confidence = np.asarray(confidence, dtype=np.float64)
            if confidence.shape != (len(self.joint_names),):
                raise ValueError(f"joint_confidence has {confidence.shape[0]} values for {len(self.joint_names)} "
                                 "joints")
            usable &= np.nan_to_num(confidence, nan=-1.0) >= min_confidence
        body = np.full((NUM_JOINTS, 3), np.nan)
        unseen = 0
        for j, sources in self._sources.items():
            if usable[sources].all():
                body[j] = positions[sources].mean(axis=0)
            else:
                unseen += 1
        _derive(body)
        got = np.all(np.isfinite(body), axis=-1)
        _fill(body, previous)
        return body, int(got.sum()), unseen

    def from_body(self, joints: np.ndarray) -> np.ndarray:
        """(..., 22, 3) body joints -> (..., J, 3) this layout's joints, each at the body joint it
        maps to or, without one, at its alias (the nearest body joint at rest of the named part)."""
        if self.name == "smplh":
            return np.array(joints, dtype=np.float64)
        index = [ALIASES[self.name].get(n) for n in self.joint_names]
        for body, src in BODY_FROM[self.name].items():
            for n in ((src,) if isinstance(src, str) else src):
                index[self.joint_names.index(n)] = JOINT[body]
        return np.asarray(joints, dtype=np.float64)[..., index, :]


def _alias(name: str) -> int:
    """The body joint a tracker joint without a counterpart stands at, by the part its name names."""
    low = name.lower()
    if "left" in low or "right" in low:
        side = "left" if "left" in low else "right"
    else:  # OpenPose: LHeel, RBigToe
        side = "left" if name[0] == "L" else "right"
    for parts, body in ((("heel", "toe", "foot"), f"{side}_foot"),
                        (("hand", "thumb", "index", "pinky", "middle", "tip"), f"{side}_wrist"),
                        (("eye", "ear", "nose", "mouth"), "head"), (("naval", "navel"), "spine2"),
                        (("chest",), "spine3"), (("midhip",), "pelvis"), (("neck",), "neck")):
        if any(p in low for p in parts):
            return JOINT[body]
    raise KeyError(f"no body joint for the tracker joint '{name}'")


ALIASES = {layout: {n: _alias(n) for n in names
                    if not any(n == s or (isinstance(s, tuple) and n in s) for s in BODY_FROM[layout].values())}
           for layout, names in TRACKER_JOINTS.items()}

# Where the derived joints sit: mean offsets in the body's frame (left, up, forward; metres) and
# fractions along segments, measured on the real training clips by
# research/fit_skeleton_proportions.py. The right side mirrors the left (x negated).
OFFSETS = {"pelvis_from_hips": (0.0012, 0.0594, -0.0203), "neck_from_shoulders": (-0.0030, 0.0765, -0.0005),
           "head_from_neck": (0.0112, 0.1166, 0.0391), "foot_from_ankle": (0.0473, -0.0348, 0.1278)}
ALONG = {"spine1": (0.1567, (0.0028, 0.0019, -0.0677)),   # pelvis -> neck
         "spine2": (0.5322, (0.0104, 0.0037, -0.0622)),
         "spine3": (0.7608, (0.0070, 0.0048, -0.0292)),
         "collar": (0.3362, (-0.0280, -0.0765, -0.0155))}  # neck -> shoulder
MIRROR = np.array([-1.0, 1.0, 1.0])
_S1, _S2, _S3 = (REST[JOINT[n]] for n in ("spine1", "spine2", "spine3"))
SPINE2_BETWEEN = float(np.linalg.norm(_S2 - _S1) / (np.linalg.norm(_S2 - _S1) + np.linalg.norm(_S3 - _S2)))


def _derive(body: np.ndarray) -> None:
    """Step 2 of the module docstring, in place, from the finite joints only."""
    def have(*names):
        return all(np.isfinite(body[JOINT[n]]).all() for n in names)

    def put(name, value):
        if not np.isfinite(body[JOINT[name]]).all():
            body[JOINT[name]] = value

    def at(name):
        return body[JOINT[name]]

    frame = None
    if have("left_hip", "right_hip", "left_shoulder", "right_shoulder"):
        hips, shoulders = (at("left_hip") + at("right_hip")) / 2, (at("left_shoulder") + at("right_shoulder")) / 2
        frame = body_frame(at("left_hip"), at("right_hip"), hips, shoulders)
        put("pelvis", hips + frame @ OFFSETS["pelvis_from_hips"])
        put("neck", shoulders + frame @ OFFSETS["neck_from_shoulders"])
    elif have("left_hip", "right_hip"):
        put("pelvis", (at("left_hip") + at("right_hip")) / 2)
    elif have("left_shoulder", "right_shoulder"):
        put("neck", (at("left_shoulder") + at("right_shoulder")) / 2)
    if frame is None:
        frame = _frame_of(body)

    def turned(vector, side="left"):  # a body-frame offset in the world (none without a frame)
        return np.zeros(3) if frame is None else frame @ (np.asarray(vector) * (MIRROR if side == "right" else 1))

    if have("spine1", "spine3"):  # between them, as in the rest skeleton (hoi21 has both, not spine2)
        put("spine2", at("spine1") + SPINE2_BETWEEN * (at("spine3") - at("spine1")))
    if have("pelvis", "neck"):
        for name in ("spine1", "spine2", "spine3"):
            fraction, rest = ALONG[name]
            put(name, at("pelvis") + fraction * (at("neck") - at("pelvis")) + turned(rest))
    if have("neck"):
        fraction, rest = ALONG["collar"]
        for side in ("left", "right"):
            if have(f"{side}_shoulder"):
                put(f"{side}_collar", at("neck") + fraction * (at(f"{side}_shoulder") - at("neck")) + turned(rest, side))
    if frame is not None:
        if have("neck"):
            put("head", at("neck") + turned(OFFSETS["head_from_neck"]))
        for side in ("left", "right"):
            if have(f"{side}_ankle"):
                put(f"{side}_foot", at(f"{side}_ankle") + turned(OFFSETS["foot_from_ankle"], side))


def _frame_of(body: np.ndarray) -> np.ndarray | None:
    names = ("left_hip", "right_hip", "pelvis", "neck")
    if not all(np.isfinite(body[JOINT[n]]).all() for n in names):
        return None
    return body_frame(*(body[JOINT[n]] for n in names))


# Without hips and a neck to turn to: upright in a REP-103 frame (z up), facing x.
UPRIGHT = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # columns: left (y), up (z), forward (x)


def _fill(body: np.ndarray, previous: np.ndarray | None) -> None:
    """Step 3 of the module docstring, in place: parents before children. Nothing usable and
    no previous frame leaves NaN (the caller rejects such a frame: no usable joint)."""
    frame = _frame_of(body)
    if frame is None and previous is not None:
        frame = _frame_of(previous)
    turn = (UPRIGHT if frame is None else frame) @ REST_FRAME.T
    finite = np.all(np.isfinite(body), axis=-1)
    for j in range(NUM_JOINTS):
        if np.isfinite(body[j]).all():
            continue
        p = PARENTS[j]
        if p < 0:  # the pelvis, with neither hips nor a neck: where it was, or amid what is there
            if previous is not None:
                body[j] = previous[j]
            elif finite.any():
                body[j] = body[finite].mean(axis=0)
            else:
                return
            continue
        offset = previous[j] - previous[p] if previous is not None else turn @ (REST[j] - REST[p])
        body[j] = body[p] + offset
