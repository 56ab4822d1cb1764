"""A rosbag2 bag (version 9, storage MCAP, uncompressed) written through foxglove-sdk's MCAP writer.

The bag directory holds ``<name>.mcap`` and, once closed, ``metadata.yaml`` -- the layout
and the fields rosbags' Writer gives a bag (tests/test_recorder_writer.py reads one back
with rosbags' Reader and with mcap-ros2-support). The MCAP file has the ``ros2`` profile,
one ``ros2msg`` schema per type (the typestore's message definition), one ``cdr`` channel
per topic with its offered QoS in the channel metadata, the messages in chunks, and the
``rosbag2`` metadata record. The writer closes a chunk once it holds ``chunk_bytes``, and
:meth:`flush` closes the one in progress and writes it to the file, so a writer killed
outright leaves every chunk before it readable (teg_ros.io.bag_series salvages such a file).
rosbags' Writer has no public way to close a chunk before 1 MiB. foxglove-sdk's writer (its
compiled mcap core, public API: ``open_mcap``, ``Channel.log``) takes a message in ~0.8 us,
mcap's pure-Python Writer in ~5.7 us: the recorder writes 8 messages per step.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from teg_ros.ros import msgs

VERSION = 9  # rosbag2's metadata version


def _yaml_text(data) -> str:
    import yaml

    return yaml.safe_dump(data, default_flow_style=False, sort_keys=True)


def qos_dicts(kind: str) -> list[dict]:
    """The offered QoS profiles of a topic of QoS ``kind`` (msgs.bag_qos) as rosbag2
    version 9 writes them."""
    def time(t) -> dict:
        return {"sec": t.sec, "nsec": t.nsec}

    return [{"history": q.history.name.lower(), "depth": q.depth, "reliability": q.reliability.name.lower(),
             "durability": q.durability.name.lower(), "deadline": time(q.deadline), "lifespan": time(q.lifespan),
             "liveliness": q.liveliness.name.lower(), "liveliness_lease_duration": time(q.liveliness_lease_duration),
             "avoid_ros_namespace_conventions": q.avoid_ros_namespace_conventions}
            for q in msgs.bag_qos(kind)]


class BagWriter:
    """``add_topic(topic, msg_type, qos_kind) -> channel``, ``write(channel, timestamp_ns,
    cdr_bytes)``, ``flush()``, ``close()``. The directory ``path`` must not exist."""

    def __init__(self, path: str | Path, chunk_bytes: int = 1 << 20) -> None:
        import foxglove
        from foxglove.mcap import MCAPWriteOptions

        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"{self.path} exists already: a bag is written into a new directory")
        self.path.mkdir()
        self.file_name = f"{self.path.name}.mcap"
        # a context of its own: its channels log to this bag only
        self._context = foxglove.Context()
        self._mcap = foxglove.open_mcap(self.path / self.file_name, context=self._context,
                                        writer_options=MCAPWriteOptions(compression=None, profile="ros2",
                                                                        chunk_size=chunk_bytes))
        self._schemas: dict[str, Any] = {}
        self._channels: list[Any] = []  # per channel id - 1
        self.topics: list[dict] = []  # per channel id - 1: its topic_metadata
        self.counts: list[int] = []
        self.min_timestamp = 2**63 - 1
        self.max_timestamp = 0
        self.closed = False

    def add_topic(self, topic: str, msg_type: str, qos_kind: str) -> int:
        import foxglove

        store = msgs.typestore()
        schema = self._schemas.get(msg_type)
        if schema is None:
            text, _ = store.generate_msgdef(msg_type, ros_version=2)
            schema = self._schemas[msg_type] = foxglove.Schema(name=msg_type, encoding="ros2msg", data=text.encode())
        qos = qos_dicts(qos_kind)
        self._channels.append(foxglove.Channel(topic, message_encoding="cdr", schema=schema, context=self._context,
                                               metadata={"offered_qos_profiles": _yaml_text(qos).strip()}))
        self.topics.append({"name": topic, "type": msg_type, "serialization_format": "cdr",
                            "offered_qos_profiles": qos, "type_description_hash": store.hash_rihs01(msg_type)})
        self.counts.append(0)
        return len(self._channels)

    def write(self, channel: int, timestamp: int, data: bytes) -> None:
        """One message, ``timestamp`` (ns) as its log and publish time."""
        self._channels[channel - 1].log(data, log_time=timestamp)
        self.counts[channel - 1] += 1
        if timestamp < self.min_timestamp:
            self.min_timestamp = timestamp
        if timestamp > self.max_timestamp:
            self.max_timestamp = timestamp

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """An MCAP metadata record (``name``, string pairs) of the bag."""
        self._mcap.write_metadata(name, data)

    def flush(self) -> None:
        """Close the chunk in progress (if it holds a message) and write it to the file."""
        self._mcap.flush()

    def metadata(self) -> dict:
        """rosbag2_bagfile_information, as rosbags' Writer gives it."""
        count = sum(self.counts)
        start = self.min_timestamp if count else 2**63 - 1
        duration = max(0, self.max_timestamp - self.min_timestamp) if count else 0
        return {
            "version": VERSION, "storage_identifier": "mcap", "relative_file_paths": [self.file_name],
            "duration": {"nanoseconds": duration}, "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [{"topic_metadata": t, "message_count": n}
                                          for t, n in zip(self.topics, self.counts)],
            "compression_format": "", "compression_mode": "",
            "files": [{"path": self.file_name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": count}],
            "custom_data": None, "ros_distro": "rosbags",
        }

    def close(self) -> None:
        """The summary, the rosbag2 metadata record, then metadata.yaml (atomically)."""
        if self.closed:
            return
        self.closed = True
        info = self.metadata()
        self._mcap.write_metadata("rosbag2", {"serialized_metadata": _yaml_text(info).strip()})
        self._mcap.close()
        meta = self.path / "metadata.yaml"
        tmp = meta.with_suffix(".yaml.tmp")
        tmp.write_text(_yaml_text({"rosbag2_bagfile_information": info}), encoding="utf-8")
        tmp.replace(meta)
