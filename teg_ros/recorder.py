"""Recorder node: every topic of the graph into a rosbag2 MCAP bag (rosbags Writer).

    teg-ros-recorder --ros-args -p bag:=bags/my_run [-p chunk_s:=0.5] [-p chunk_bytes:=65536]

Subscribes to every topic of teg_ros.msgs.TOPICS with the contract's QoS, takes the
messages serialized (no deserialization on the way) and writes them with the simulated
time of their header as the bag timestamp (/clock: its own time, /run_info: 0). The bag
directory is created by the writer (it must not exist); metadata.yaml is written when the
bag is closed: when /run_info has arrived and every data topic holds all of its steps
(then the recorder exits 0 by itself), or on SIGINT/SIGTERM -- after writing every
message already queued on its subscriptions (the launcher stops the simulation nodes
first, so on Ctrl-C the bag holds every step they finished). The chunk in progress is
closed and flushed to disk every ``chunk_s`` seconds or once it holds ``chunk_bytes``, so a
recorder killed outright loses at most that much and the file stays readable by
``teg-ros analyze`` up to the damage.
"""

from __future__ import annotations

import signal
import struct
import sys
import time
from pathlib import Path

from teg_ros import msgs
from teg_ros.nodes.common import declare, msg_class, report_run_info_recorded, run_node, take_one

DATA_TOPICS = tuple(s.topic for s in msgs.TOPICS if s.topic not in ("/clock", "/run_info"))
_STAMP = struct.Struct("<iI")


# an MCAP Message record's head: opcode 0x05, record length, channel id, sequence (0, as
# rosbags writes it), log time, publish time
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
_MESSAGE_FIXED = _MESSAGE_HEAD.size - 9
_CHUNK_LIMIT = 2**20  # rosbags' own: it closes a chunk past 1 MiB


class MessageWriter:
    """``writer.write(conn, ...)`` of a rosbags MCAP Writer without compression, for one
    connection, at a fraction of its cost per message: the same bytes and the same
    bookkeeping (counts, the writer's and the storage's time ranges, the chunk's message index), without its per-message
    connection lookup and BytesIO (tests/test_recorder_writer.py holds it to rosbags' own
    bytes). The chunk is read from the storage at each call: close_chunk replaces it."""

    def __init__(self, writer, conn) -> None:
        self.writer = writer
        self.storage = writer.storage
        self.cid = conn.id

    def __call__(self, timestamp: int, data: bytes) -> None:
        writer, storage, cid = self.writer, self.storage, self.cid
        writer.counts[cid] += 1
        if timestamp < writer.min_timestamp:
            writer.min_timestamp = timestamp
        if timestamp > writer.max_timestamp:
            writer.max_timestamp = timestamp
        if timestamp < storage.message_start_time:
            storage.message_start_time = timestamp
        if timestamp > storage.message_end_time:
            storage.message_end_time = timestamp
        storage.channel_stats[cid] += 1
        chunk = storage.chunk
        if timestamp < chunk.message_start_time:
            chunk.message_start_time = timestamp
        if timestamp > chunk.message_end_time:
            chunk.message_end_time = timestamp
        bio = chunk.bio
        chunk.msgs[cid].append((timestamp, bio.tell()))
        bio.write(_MESSAGE_HEAD.pack(0x05, _MESSAGE_FIXED + len(data), cid, 0, timestamp, timestamp))
        bio.write(data)
        if bio.tell() > _CHUNK_LIMIT:
            storage.close_chunk()


def message_writer(writer, conn):
    """The fast per-connection write of :class:`MessageWriter` where the writer is the
    uncompressed MCAP one it mirrors, else the writer's own ``write``."""
    from rosbags.rosbag2 import CompressionMode
    from rosbags.rosbag2.storage_mcap import McapWriter

    if (isinstance(writer.storage, McapWriter) and writer.compression_mode == CompressionMode.NONE
            and writer.storage.compression == ""):
        return MessageWriter(writer, conn)
    return lambda timestamp, data: writer.write(conn, timestamp, data)


def stamp_ns(raw: bytes) -> int:
    """Nanoseconds of the leading builtin_interfaces/Time of a CDR message (its header)."""
    sec, nsec = _STAMP.unpack_from(raw, 4)
    return max(sec, 0) * 1_000_000_000 + nsec


class Recorder:
    def __init__(self, node) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        from teg_ros.ros_env import qos_latched, qos_lossless

        self.node = node
        bag = str(declare(node, "bag", ""))
        if not bag:
            bag = f"bags/recording_{time.strftime('%Y%m%d_%H%M%S')}"
        self.path = Path(bag)
        self.chunk_s = float(declare(node, "chunk_s", 0.5))
        # ... and once it holds this many bytes: a fast run (the short test cycle takes well
        # under a second now) would otherwise be one chunk, all lost to one truncation
        self.chunk_bytes = int(declare(node, "chunk_bytes", 65536))
        self.clock_grace_s = float(declare(node, "clock_grace_s", 2.0))
        self.path.parent.mkdir(parents=True, exist_ok=True)
        store = msgs.typestore()
        self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.counts = {s.topic: 0 for s in msgs.TOPICS}
        self.n_steps: int | None = None
        self.complete_at: float | None = None
        self.closed = False
        self.last_flush = time.monotonic()
        self.subs = []
        self.handlers = []
        for spec in msgs.TOPICS:
            conn = self.writer.add_connection(spec.topic, spec.msg_type, typestore=store,
                                              offered_qos_profiles=msgs.bag_qos(spec.qos))
            qos = qos_latched() if spec.qos == msgs.QOS_LATCHED else qos_lossless()
            handler = self._receiver(spec.topic, conn)
            sub = node.create_subscription(msg_class(spec.msg_type), spec.topic, self._draining(handler), qos,
                                           raw=True)
            self.subs.append(sub)
            self.handlers.append(handler)
        from rclpy.clock import Clock, ClockType

        # wall-clock timer: /clock stops at the end (the launcher starts the recorder without
        # use_sim_time: it records /clock, but its own ROS time is never read)
        self.timer = node.create_timer(0.1, self.check, clock=Clock(clock_type=ClockType.STEADY_TIME))
        # SIGINT/SIGTERM: drain the queues, close, leave -- in the executor (a guard
        # condition), never inside a signal handler that may interrupt a write
        self.stop_requested = node.create_guard_condition(self.drain_and_stop)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)
        node.get_logger().info(f"recording to {self.path}")

    def _on_signal(self, signum, _frame) -> None:
        self.stop_requested.trigger()

    def drain_and_stop(self) -> None:
        self.take_queued()
        self.close()
        from rclpy.executors import ExternalShutdownException

        raise ExternalShutdownException()

    #: set by spin_lean, which takes every queued message itself: a callback then only writes
    deferred = False

    def after_wake(self) -> None:
        """Close the chunk in progress once it holds chunk_bytes (see flush)."""
        if self.closed:
            return
        chunk = getattr(getattr(self.writer, "storage", None), "chunk", None)
        if chunk is not None and chunk.bio.tell() >= self.chunk_bytes:
            self.flush()

    def _draining(self, handler):
        def receive(raw: bytes) -> None:
            handler(raw)
            if not self.deferred:
                self.take_queued()
                self.after_wake()

        return receive

    def take_queued(self) -> None:
        """Write every message already queued on any topic (one executor wake-up for many)."""
        more = True
        while more and not self.closed:
            more = False
            for sub, handler in zip(self.subs, self.handlers):
                raw = take_one(sub)
                if raw is not None:
                    handler(raw)
                    more = True

    def _receiver(self, topic: str, conn):
        counts = self.counts
        write = message_writer(self.writer, conn)

        if topic == "/run_info":
            def receive(raw: bytes) -> None:
                write(stamp_ns(raw), raw)
                counts[topic] += 1
                info = msgs.typestore().deserialize_cdr(raw, "teg_msgs/msg/RunInfo")
                self.n_steps = int(info.steps)
                report_run_info_recorded(self.node)
                self.check()
        else:
            def receive(raw: bytes) -> None:
                write(stamp_ns(raw), raw)
                counts[topic] += 1
                if topic == "/fuel" and counts[topic] == self.n_steps:
                    self.check()
        return receive

    def flush(self) -> None:
        storage = getattr(self.writer, "storage", None)
        chunk = getattr(storage, "chunk", None)
        if chunk is not None and chunk.bio.tell() and hasattr(storage, "close_chunk"):
            storage.close_chunk()
            storage.bio.flush()
        self.last_flush = time.monotonic()

    def check(self) -> None:
        if self.closed:
            return
        now = time.monotonic()
        if now - self.last_flush >= self.chunk_s:
            self.flush()
        n = self.n_steps
        if n is None or any(self.counts[t] < n for t in DATA_TOPICS):
            return
        if self.complete_at is None:
            self.complete_at = now
        if self.counts["/clock"] < n and now - self.complete_at < self.clock_grace_s:
            return
        self.close()
        self.node.get_logger().info(f"bag complete: {n} steps, {sum(self.counts.values())} messages")
        from rclpy.executors import ExternalShutdownException

        raise ExternalShutdownException()

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.writer.close()
            counts = ", ".join(f"{t} {c}" for t, c in self.counts.items())
            print(f"recorder: closed {self.path} (of {self.n_steps} steps: {counts})", file=sys.stderr, flush=True)


def main() -> int:
    holder: list[Recorder] = []

    def make(node):
        holder.append(Recorder(node))
        return holder[-1]

    try:
        return run_node("recorder", make)
    finally:
        for rec in holder:
            rec.close()


if __name__ == "__main__":
    sys.exit(main())
