"""Recorder node: every topic of the graph into a rosbag2 MCAP bag (teg_ros.ros.bag_writer).

    teg-ros-recorder --ros-args -p bag:=bags/my_run [-p chunk_s:=0.5] [-p chunk_bytes:=65536]

Subscribes to every topic of teg_ros.ros.msgs.TOPICS with the contract's QoS, takes the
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

import json
import signal
import struct
import sys
import time
from pathlib import Path

from teg_ros.ros import msgs
from teg_ros.ros.nodes.common import RECORDED_PERIOD_S, RECORDED_SUFFIX, _write_ready_file, declare, \
    leave_spin, report_run_info_recorded
from teg_ros.ros.nodes.lossless import take_one
from teg_ros.ros.nodes.messages import msg_class
from teg_ros.ros.nodes.membership import RunMembership
from teg_ros.ros.nodes.spin import run_node
from teg_ros.ros.run_identity import FOREIGN_METADATA, step_and_run_id

DATA_TOPICS = tuple(s.topic for s in msgs.TOPICS if s.topic not in ("/clock", "/run_info"))
_STAMP = struct.Struct("<iI")


def stamp_ns(raw: bytes) -> int:
    """Nanoseconds of the leading builtin_interfaces/Time of a CDR message (its header)."""
    sec, nsec = _STAMP.unpack_from(raw, 4)
    return max(sec, 0) * 1_000_000_000 + nsec


#: At most this many messages of one topic in a row (the others wait no longer than that).
TAKE_BOUND = 256


class Recorder:
    def __init__(self, node) -> None:
        from teg_ros.ros.bag_writer import BagWriter
        from teg_ros.ros.nodes.common import batch_wait
        from teg_ros.ros.ros_env import qos_latched, qos_lossless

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
        self.batch_wait_s = batch_wait(node)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.writer = BagWriter(self.path, chunk_bytes=self.chunk_bytes)
        self.counts = {s.topic: 0 for s in msgs.TOPICS}
        # only its run's messages (teg_ros.ros.run_identity); those before its /run_info wait
        self.member = RunMembership(node, None, listen=False)
        self.pending: list[tuple[str, bytes]] = []
        self.clock_stamps: set[int] = set()
        self.rate_hz = 0.0
        self.n_steps: int | None = None
        self.complete_at: float | None = None
        self.closed = False
        self.last_flush = time.monotonic()
        self.reported_total, self.reported_at = 0, 0.0  # the last RECORDED_SUFFIX file written
        self.subs = []
        self.handlers = []
        self.topic_index = {spec.topic: i for i, spec in enumerate(msgs.TOPICS)}
        for spec in msgs.TOPICS:
            conn = self.writer.add_topic(spec.topic, spec.msg_type, spec.qos)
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
        # SIGINT/SIGTERM: drain the queues, close, leave -- in the timer's callback (the
        # executor serves no guard condition), never inside a signal handler that may
        # interrupt a write
        self.stop_requested = False
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)
        node.get_logger().info(f"recording to {self.path}")

    def _on_signal(self, signum, _frame) -> None:
        self.stop_requested = True

    def drain_and_stop(self) -> None:
        self.take_queued()
        self.close()
        leave_spin(self.node)

    def _draining(self, handler):
        def receive(raw: bytes) -> None:
            if self.closed:  # the spin ends after this wake-up (leave_spin)
                return
            handler(raw)
            if self.batch_wait_s:
                time.sleep(self.batch_wait_s)
            self.take_queued()

        return receive

    def take_queued(self) -> None:
        """Write every message already queued on any topic (one executor wake-up for many)."""
        more = True
        while more and not self.closed:
            more = False
            self.report_recorded(time.monotonic())  # this loop can run for seconds while a lagging recorder catches up
            # each topic's queue up to a bound, then the next: a round robin over the nine
            # topics took three times as often as there were messages (most topics are empty
            # at any turn; an empty take costs as much as a full one)
            for sub, handler in zip(self.subs, self.handlers):
                for _ in range(TAKE_BOUND):
                    raw = take_one(sub)
                    if raw is None:
                        break
                    handler(raw)
                    more = True

    def _receiver(self, topic: str, channel: int):
        counts = self.counts
        writer = self.writer

        def write(timestamp: int, raw: bytes) -> None:
            writer.write(channel, timestamp, raw)

        member = self.member
        if topic == "/run_info":
            def receive(raw: bytes) -> None:
                info = msgs.typestore().deserialize_cdr(raw, "teg_msgs/msg/RunInfo")
                if not member.join(info) or self.n_steps is not None:
                    return
                write(stamp_ns(raw), raw)
                counts[topic] += 1
                self.n_steps, self.rate_hz = int(info.steps), float(info.rate_hz)
                report_run_info_recorded(self.node)
                pending, self.pending = self.pending, []
                for t, r in pending:
                    self.handlers[self.topic_index[t]](r)
                self.check()
        elif topic == "/clock":
            def receive(raw: bytes) -> None:
                if self.n_steps is None:
                    self.pending.append((topic, raw))
                elif self._clock_of_run(stamp_ns(raw)):
                    write(stamp_ns(raw), raw)
                    counts[topic] += 1
        else:
            def receive(raw: bytes) -> None:
                run_id = step_and_run_id(raw)[1]
                if run_id != member.run_id or not run_id:
                    if not member.run_id:
                        self.pending.append((topic, raw))
                        return
                    if not member.accept(topic, run_id):
                        return
                write(stamp_ns(raw), raw)
                counts[topic] += 1
                if topic == "/fuel" and counts[topic] == self.n_steps:
                    self.check()
        return receive

    def _clock_of_run(self, ns: int) -> bool:
        """A /clock carries no run id: the run's are one per step, at its steps' times (a
        repeated or off-step time is another player's, counted as foreign, run id 0)."""
        k = round(ns * self.rate_hz * 1e-9)
        if 0 <= k < self.n_steps and abs(ns - k * 1e9 / self.rate_hz) < 1e3 and ns not in self.clock_stamps:
            self.clock_stamps.add(ns)
            return True
        self.member.accept("/clock", 0)
        return False

    def report_recorded(self, now: float) -> None:
        """Keep the launcher's count of what is recorded (RECORDED_SUFFIX) at most every
        RECORDED_PERIOD_S: its stall clock follows it."""
        if now - self.reported_at < RECORDED_PERIOD_S:
            return
        total = sum(self.counts.values())
        if total != self.reported_total:
            _write_ready_file(self.node, RECORDED_SUFFIX, str(total),
                              "the launcher may call a lagging recorder a stall")
            self.reported_total, self.reported_at = total, now

    def flush(self) -> None:
        self.writer.flush()
        self.last_flush = time.monotonic()

    def check(self) -> None:
        if self.closed:
            return
        if self.stop_requested:
            self.drain_and_stop()
            return
        now = time.monotonic()
        if now - self.last_flush >= self.chunk_s:
            self.flush()
        self.report_recorded(now)
        n = self.n_steps
        if n is None or any(self.counts[t] < n for t in DATA_TOPICS):
            return
        if self.complete_at is None:
            self.complete_at = now
        if self.counts["/clock"] < n and now - self.complete_at < self.clock_grace_s:
            return
        self.close()
        self.node.get_logger().info(f"bag complete: {n} steps, {sum(self.counts.values())} messages")
        leave_spin(self.node)

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            foreign = self.member.foreign
            if foreign.total():  # in the bag: analyze names them (teg_ros.studies.analyze)
                self.writer.add_metadata(FOREIGN_METADATA, {"run_id": str(self.member.run_id),
                                                            "foreign": json.dumps(foreign.as_dict())})
                print(f"recorder: dropped messages not of run {self.member.run_id}:\n{foreign.text()}",
                      file=sys.stderr, flush=True)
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
