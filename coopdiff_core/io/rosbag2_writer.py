"""Write rosbag2 bags (MCAP storage) the way ROS 2 Jazzy's `ros2 bag record` does.

What rosbag2 itself writes and rosbags' writer leaves out: `ros_distro: jazzy`
in metadata.yaml and each MCAP channel's `topic_type_hash` (the RIHS01 hash of
its type) beside its `offered_qos_profiles`. Chunks are zstd-compressed
inside the MCAP file (rosbag2's storage-level compression, so metadata.yaml
names no file compression). The bag is written under a temporary name beside
`path` and renamed when complete.

    with Rosbag2Writer(path, typestore) as bag:
        bag.add_topic("/hoi/prediction", "coopdiff_msgs/msg/HOIPrediction", [qos_profile()])
        bag.write("/hoi/prediction", stamp_ns, cdr_bytes)
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

ROS_DISTRO = "jazzy"
METADATA_VERSION = 9  # rosbag2's metadata version in Jazzy


def qos_profile(reliable: bool = True, transient_local: bool = False, depth: int = 10) -> dict:
    """One offered QoS profile as rosbag2 stores it (every duration zero: the ROS defaults)."""
    zero = {"sec": 0, "nsec": 0}
    return {"history": "keep_last", "depth": depth, "reliability": "reliable" if reliable else "best_effort",
            "durability": "transient_local" if transient_local else "volatile", "deadline": zero,
            "lifespan": zero, "liveliness": "automatic", "liveliness_lease_duration": zero,
            "avoid_ros_namespace_conventions": False}


class Rosbag2Writer:
    def __init__(self, path: str | Path, typestore, overwrite: bool = False):
        self.path = Path(path)
        if self.path.exists() and not overwrite:
            raise FileExistsError(f"{self.path}: already exists (use --overwrite to replace it)")
        self.store = typestore
        self.topics: dict[str, dict] = {}
        self.times: list[int] = []

    def __enter__(self) -> "Rosbag2Writer":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._staging = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", dir=self.path.parent))
        self._bag = self._staging / self.path.name
        self._bag.mkdir()
        self._file = open(self._bag / f"{self.path.name}_0.mcap", "wb")
        self._mcap = Writer(self._file, compression=CompressionType.ZSTD)
        self._mcap.start(profile="ros2", library="coopdiff_ros")
        return self

    def add_topic(self, topic: str, msgtype: str, qos: list[dict]) -> None:
        msgdef, _ = self.store.generate_msgdef(msgtype, ros_version=2)
        type_hash = self.store.hash_rihs01(msgtype)
        schema = self._mcap.register_schema(msgtype, "ros2msg", msgdef.encode())
        qos_text = yaml.safe_dump(qos, sort_keys=False)
        channel = self._mcap.register_channel(topic, "cdr", schema,
                                              {"offered_qos_profiles": qos_text, "topic_type_hash": type_hash})
        self.topics[topic] = {"channel": channel, "type": msgtype, "qos": qos, "hash": type_hash, "count": 0}

    def write(self, topic: str, stamp_ns: int, raw: bytes) -> None:
        entry = self.topics[topic]
        self._mcap.add_message(entry["channel"], log_time=stamp_ns, data=raw, publish_time=stamp_ns,
                               sequence=entry["count"])
        entry["count"] += 1
        self.times.append(stamp_ns)

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self._mcap.finish()
            self._file.close()
            if exc_type is None:
                (self._bag / "metadata.yaml").write_text(yaml.safe_dump(self._metadata(), sort_keys=False))
                if self.path.exists():
                    shutil.rmtree(self.path)
                self._bag.rename(self.path)
        finally:
            shutil.rmtree(self._staging, ignore_errors=True)

    def _metadata(self) -> dict:
        start = min(self.times, default=0)
        duration = max(self.times, default=0) - start
        count = len(self.times)
        name = f"{self.path.name}_0.mcap"
        return {"rosbag2_bagfile_information": {
            "version": METADATA_VERSION, "storage_identifier": "mcap", "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start}, "message_count": count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": topic, "type": t["type"], "serialization_format": "cdr",
                                    "offered_qos_profiles": t["qos"], "type_description_hash": t["hash"]},
                 "message_count": t["count"]} for topic, t in self.topics.items()],
            "compression_format": "", "compression_mode": "", "relative_file_paths": [name],
            "files": [{"path": name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": count}],
            "custom_data": {}, "ros_distro": ROS_DISTRO}}
