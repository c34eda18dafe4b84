"""rosbag2 (MCAP storage) bags of `Sequence`s: written as rosbag2 writes them
(rosbag2_writer), read with rosbags.

The coopdiff_msgs types are registered in the typestore from the same .msg
files that build the live interface package (coopdiff_core/io/msg links to
msg_schemas/coopdiff_msgs/msg), so bag schemas and live types cannot drift.

Bag layout (one bag per sequence, all stamps from the sequence's frame times):
  /hoi/human/pose    coopdiff_msgs/msg/HumanPose     every frame
  /hoi/object/pose   geometry_msgs/msg/PoseStamped   every frame
  /hoi/contacts      coopdiff_msgs/msg/ContactSet    every frame (ground truth)
  /hoi/object/mesh   shape_msgs/msg/Mesh             once, transient-local
  /hoi/object/id     std_msgs/msg/String             once, transient-local
"""

from __future__ import annotations

import struct
from functools import lru_cache
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from coopdiff_core.sequence import Sequence
from coopdiff_core.io import messages as conv
from coopdiff_core.io.rosbag2_writer import Rosbag2Writer, qos_profile

MSG_DIR = Path(__file__).resolve().parent / "msg"
CUSTOM_TYPES = ("HumanPose", "ContactSet", "HOIPrediction", "PredictionQuality")

HUMAN_TOPIC = "/hoi/human/pose"
OBJECT_TOPIC = "/hoi/object/pose"
CONTACT_TOPIC = "/hoi/contacts"
MESH_TOPIC = "/hoi/object/mesh"
OBJECT_ID_TOPIC = "/hoi/object/id"
PREDICTION_TOPIC = "/hoi/prediction"

TOPIC_TYPES = {
    HUMAN_TOPIC: "coopdiff_msgs/msg/HumanPose",
    OBJECT_TOPIC: "geometry_msgs/msg/PoseStamped",
    CONTACT_TOPIC: "coopdiff_msgs/msg/ContactSet",
    MESH_TOPIC: "shape_msgs/msg/Mesh",
    OBJECT_ID_TOPIC: "std_msgs/msg/String",
}
LATCHED_TOPICS = (MESH_TOPIC, OBJECT_ID_TOPIC)


class BagError(ValueError):
    """A bag is missing, unreadable or lacks what a Sequence needs; the message names it."""


@lru_cache(maxsize=1)
def typestore():
    """ROS 2 Jazzy types plus coopdiff_msgs, from msg_schemas."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for name in CUSTOM_TYPES:
        path = MSG_DIR / f"{name}.msg"
        types.update(get_types_from_msg(path.read_text(), f"coopdiff_msgs/msg/{name}"))
    store.register(types)
    return store


def bag_types(name: str) -> type:
    """rosbags message classes by ROS type name, for `coopdiff_core.io.messages`."""
    return typestore().types[name]


def _ns(seconds: float) -> int:
    return int(round(seconds * 1e9))


def write_sequence_bag(seq: Sequence, out_dir: str | Path, overwrite: bool = False) -> Path:
    """Write `seq` as a rosbag2 bag directory `out_dir` (metadata.yaml + .mcap), stamped with
    the sequence's own frame times. Written under a temporary name and renamed when complete,
    so a failure leaves nothing half-written; an existing `out_dir` is refused unless `overwrite`."""
    t, fid = bag_types, seq.frame_id
    with Rosbag2Writer(out_dir, typestore(), overwrite) as bag:
        for topic, msgtype in TOPIC_TYPES.items():
            latched = topic in LATCHED_TOPICS
            bag.add_topic(topic, msgtype, [qos_profile(transient_local=latched, depth=1 if latched else 10)])

        def put(topic, seconds, msg):
            bag.write(topic, _ns(seconds), typestore().serialize_cdr(msg, TOPIC_TYPES[topic]))

        start = float(seq.stamps[0])
        put(OBJECT_ID_TOPIC, start, t("std_msgs/msg/String")(data=seq.template.name))
        put(MESH_TOPIC, start, conv.mesh_msg(t, seq.template))
        obj_verts = seq.object_vertices()
        for i, stamp in enumerate(seq.stamps):
            put(HUMAN_TOPIC, stamp, conv.human_pose_msg(t, stamp, fid, seq.body_model, seq.local_rotations[i],
                                                        seq.pelvis[i], seq.joints[i], seq.betas))
            put(OBJECT_TOPIC, stamp, conv.object_pose_msg(t, stamp, fid, seq.object_rotation[i],
                                                          seq.object_translation[i]))
            put(CONTACT_TOPIC, stamp, conv.contact_set_msg(t, stamp, fid, seq.template.name, seq.contact_threshold,
                                                           seq.contact_regions[i], obj_verts[i]))
    return Path(out_dir)


def header_stamp_ns(raw: bytes) -> int:
    """The header stamp of a serialised message that starts with a std_msgs/Header,
    without deserialising the rest: after the 4-byte CDR encapsulation, int32 sec
    and uint32 nanosec (little endian)."""
    if raw[:2] != b"\x00\x01":
        raise ValueError(f"not a little-endian CDR message (encapsulation {raw[:2].hex()})")
    sec, nanosec = struct.unpack_from("<iI", raw, 4)
    return sec * 1_000_000_000 + nanosec


def _fields(definition: str) -> list[str]:
    """The field lines of a message definition's own section, without comments and spacing."""
    own = definition.split("\n=")[0]
    return [" ".join(line.split("#")[0].split()) for line in own.splitlines() if line.split("#")[0].strip()]


def _upgrader(msgtype: str, definition: str):
    """A function from a raw message written with an older definition of a coopdiff type to
    the same message in today's definition (a field added since is left empty), or None when
    the bag's definition is today's. Bags keep their converted data across message changes."""
    name = msgtype.rsplit("/", 1)[-1]
    if name not in CUSTOM_TYPES or _fields(definition) == _fields((MSG_DIR / f"{name}.msg").read_text()):
        return None
    old = get_typestore(Stores.ROS2_JAZZY)
    old.register(get_types_from_msg(definition.split("\n=")[0], msgtype))
    new_type = typestore().types[msgtype]

    def upgrade(raw: bytes) -> bytes:
        msg = old.deserialize_cdr(raw, msgtype)
        values = {}
        for field in new_type.__dataclass_fields__:
            if hasattr(msg, field):
                values[field] = getattr(msg, field)
            elif field in ADDED_ARRAY_FIELDS:
                values[field] = np.zeros(0, dtype=np.float32)
            else:
                raise BagError(f"the bag's {msgtype} lacks the field '{field}', which has no default")
        return bytes(typestore().serialize_cdr(new_type(**values), msgtype))

    return upgrade


# Fields added to the coopdiff messages since bags were first written, all float32[] (empty: unknown).
ADDED_ARRAY_FIELDS = ("joint_confidence",)


def read_raw(bag: str | Path, topics, required: bool = True) -> list[tuple[int, str, str, bytes]]:
    """(timestamp ns, topic, type, raw CDR) of the messages on `topics`, in time order, in
    today's message definitions (`_upgrader`). With `required`, a bag lacking one of the
    topics is an error."""
    bag = Path(bag)
    if not (bag / "metadata.yaml").is_file():
        raise BagError(f"{bag}: not a rosbag2 directory (no metadata.yaml)")
    wanted = set(topics)
    try:
        with Reader(bag) as reader:
            conns = [c for c in reader.connections if c.topic in wanted]
            missing = sorted(wanted - {c.topic for c in conns})
            if required and missing:
                raise BagError(f"{bag}: missing topics {missing}")
            upgrades = {c.id: _upgrader(c.msgtype, c.msgdef.data) for c in conns}
            return [(ts, c.topic, c.msgtype, upgrades[c.id](bytes(raw)) if upgrades[c.id] else bytes(raw))
                    for c, ts, raw in reader.messages(connections=conns)]
    except BagError:
        raise
    except Exception as exc:  # rosbags raises several reader errors, some over several lines (YAML)
        raise BagError(f"{bag}: cannot read bag ({' '.join(str(exc).split())})") from exc


def read_sequence_bag(bag_dir: str | Path) -> Sequence:
    """Read a bag written by `write_sequence_bag` (or converted BEHAVE) back into a Sequence."""
    bag_dir = Path(bag_dir)
    store = typestore()
    msgs: dict[str, list] = {topic: [] for topic in TOPIC_TYPES}
    for _, topic, msgtype, raw in read_raw(bag_dir, TOPIC_TYPES):
        try:
            msgs[topic].append(store.deserialize_cdr(raw, msgtype))
        except Exception as exc:  # rosbags raises several decoder errors
            raise BagError(f"{bag_dir}: cannot decode a {msgtype} message on {topic} ({exc})") from exc

    humans, objects, contacts = msgs[HUMAN_TOPIC], msgs[OBJECT_TOPIC], msgs[CONTACT_TOPIC]
    if not (len(humans) == len(objects) == len(contacts)) or not humans:
        raise BagError(f"{bag_dir}: frame counts differ or are zero: {len(humans)} human, {len(objects)} object, "
                       f"{len(contacts)} contact messages")
    if not msgs[MESH_TOPIC] or not msgs[OBJECT_ID_TOPIC]:
        raise BagError(f"{bag_dir}: no object mesh or id message")
    template = conv.template_from_mesh(msgs[OBJECT_ID_TOPIC][0].data, msgs[MESH_TOPIC][0])
    stamps = np.array([conv.stamp_seconds(m.header.stamp) for m in humans])
    object_stamps = np.array([conv.stamp_seconds(m.header.stamp) for m in objects])
    if not np.allclose(stamps, object_stamps, atol=1e-6):
        raise BagError(f"{bag_dir}: human and object stamps are not paired frame by frame")
    try:
        human = [conv.human_pose_arrays(m) for m in humans]
        poses = [conv.pose_arrays(m.pose) for m in objects]
        regions = np.stack([conv.contact_regions_array(m, len(template.vertices)) for m in contacts])
    except ValueError as exc:
        raise BagError(f"{bag_dir}: {exc}") from exc
    return Sequence(
        name=bag_dir.name, stamps=stamps,
        local_rotations=np.stack([h["local_rotations"] for h in human]),
        pelvis=np.stack([h["pelvis"] for h in human]), joints=np.stack([h["joints"] for h in human]),
        object_rotation=np.stack([p[0] for p in poses]), object_translation=np.stack([p[1] for p in poses]),
        template=template, contact_regions=regions, betas=human[0]["betas"], body_model=humans[0].body_model,
        contact_threshold=round(float(contacts[0].threshold), 6), frame_id=humans[0].header.frame_id)


def find_bags(paths) -> list[Path]:
    """Bag directories given directly or found below the given folders, sorted."""
    found = []
    for p in map(Path, paths):
        if (p / "metadata.yaml").is_file():
            found.append(p)
        elif p.is_dir():
            found.extend(sorted(m.parent for m in p.rglob("metadata.yaml")))
        elif p.is_file() and p.suffix == ".mcap":
            raise BagError(f"{p}: give the bag's folder (the one holding metadata.yaml), not its .mcap file")
        elif p.exists():
            raise BagError(f"{p}: not a bag folder (no metadata.yaml)")
        else:
            raise BagError(f"{p}: no such bag or folder")
    return found
