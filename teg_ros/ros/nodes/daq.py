"""DAQ bridge node: a test bench's acquisition published in place of the exhaust and coolant
nodes (and, if the channel map gives TEG fields, of the TEG node). See docs/daq.md.

    teg-ros-daq --ros-args -p map:=config/daq/bench_example.yaml \
        [-p source:=udp] [-p bind:=127.0.0.1] [-p port:=50000] [-p allow_from:=ADDR,ADDR] \
        [-p source:=csv|tdms -p file:=LOG [-p pace:=1.0] [-p tdms_group:=NAME]] \
        [-p time_origin:=first|SECONDS] [-p report:=FILE.json] [-p follow_graph:=true] [-p live:=127.0.0.1:8765]

With ``follow_graph`` (the default) it runs behind a graph started without those nodes
(``teg-ros graph --realtime --nodes player,engine,teg,electrical,fuel``): it learns the
step rate and the number of steps from the player's /run_info, and publishes step k of
/exhaust and /coolant once the player has sent step k (its /clock, which precedes its
/cycle; so the player's window/ack protocol bounds the bridge) and the DAQ stream has
passed the step's DAQ time. Its publishers live on stand-in nodes named after the
producers they replace ("exhaust", "coolant", "teg"; :class:`StandIns`), so the launcher
sees the graph complete and every publisher its contract's subscribers; it refuses to
start publishing if another node already publishes one of its topics. It exits once the
run is done and the graph's player has gone. Without ``follow_graph`` it runs on its own
at ``rate_hz`` (``steps`` of them, 0 = until stopped), e.g. to check a channel map against
a live DAQ with ``ros2 topic echo /diagnostics``. docs/daq.md is the user's guide.

The input is read on a thread of its own (UDP: blocking receive, drained in batches;
files: paced on their timestamps, ``pace`` times real time, 0 = as fast as read); the
samples go through teg_ros.io.daq.DaqProcessor (parsing, channel map, units, validation,
resampling, bad-input policy). /diagnostics (diagnostic_msgs/DiagnosticArray) carries
every counter and channel state each ``diagnostics_period_s`` and at the end; ``report``
writes the same as JSON when the node exits. Exit codes: 0 done (or stopped by a
signal), 2 bad parameters or channel map, 1 a ``stop`` channel went stale (the run ends
there; the recorder's bag keeps the steps before) or the graph failed.
"""

from __future__ import annotations

import json
import math
import socket
import struct
import sys
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any

from teg_ros.io import daq, daq_input, daq_map
from teg_ros.errors import InputError, TegRosError
from teg_ros.ros.nodes.common import GraphError, declare, graph_options, player_present
from teg_ros.ros.nodes.lossless import LosslessPublisher, watch_readiness
from teg_ros.ros.nodes.messages import fill, msg_class, stamp_of
from teg_ros.ros.nodes.membership import RunMembership
from teg_ros.ros.nodes.spin import run_node

SOURCES = ("udp", "csv", "tdms")


class StandIns:
    """Nodes named after the graph's producers that this process replaces, with their
    contract interface: the launcher sees every node of the graph, and every publisher
    finds the subscribers the contract (teg_ros.ros.msgs.TOPICS) gives it -- the engine's
    /engine waits for the exhaust and coolant nodes, so a stand-in for them subscribes to
    /engine as they would (raw, messages dropped), and the player waits for their /clock
    readers before step 0 (nodes.lossless.clock_readers). The stand-in nodes carry the
    names, the publishers (``publisher_node(name)``) and those subscriptions, so publishers
    that wait for their contract subscribers by name find them; the owner exposes them as
    ``extra_nodes`` for run_node's executor to spin. ``on_clock`` (a callback of message
    and message info) is the first stand-in's /clock reader: lossless (reliable,
    KEEP_ALL), so no step's time is lost; the others drop theirs."""

    def __init__(self, node, names, on_clock=None) -> None:
        import rclpy
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        from teg_ros.ros import msgs
        from teg_ros.ros.ros_env import qos_latched, qos_lossless

        self.names = tuple(names)
        self.nodes = {n: rclpy.create_node(n, context=node.context, use_global_arguments=False,
                                           start_parameter_services=False, enable_rosout=False) for n in self.names}
        self.subscriptions = []
        for spec in msgs.TOPICS:
            for i, name in enumerate(self.names):
                if name not in spec.subscribers:
                    continue
                if spec.topic == "/clock":
                    reader = on_clock is not None and i == 0
                    # the reader of the step times keeps every /clock (lossless: KEEP_ALL) until it is
                    # taken: with a history of 100, an executor that came to it late (20 s once, in
                    # a bench flow) found step 28's as its first and dated step 0 from that stamp
                    qos = qos_lossless() if reader else QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST,
                                                                   reliability=ReliabilityPolicy.RELIABLE)
                    self.subscriptions.append(self.nodes[name].create_subscription(
                        msg_class(spec.msg_type), spec.topic, on_clock if reader else _drop, qos, raw=not reader))
                    continue
                qos = qos_latched() if spec.qos == msgs.QOS_LATCHED else qos_lossless()
                self.subscriptions.append(self.nodes[name].create_subscription(
                    msg_class(spec.msg_type), spec.topic, _drop, qos, raw=True))

    def publisher_node(self, name: str):
        return self.nodes[name]


def _drop(_msg) -> None:
    pass


#: Datagrams queued at most before the graph's step 0 (a minute at 1 kHz): older ones are
#: counted before_start as they leave the queue.
PRESTART_MAX = 60_000

_SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35 if sys.platform.startswith("linux") else None)


def _datagram_queued(sock: socket.socket) -> bool:
    """A datagram is in the socket, not read yet (False for a closed socket)."""
    import select

    try:
        return bool(select.select([sock], [], [], 0)[0])
    except (OSError, ValueError):
        return False


def _receiver(sock: socket.socket, size: int):
    """``receive(block) -> (data, addr, received_ns)``: one datagram with the kernel's
    receive time (SO_TIMESTAMPNS, system clock, as DDS source timestamps), or the time it
    was read where the kernel gives none. ``block`` False: BlockingIOError at once when
    none is queued. (A socket with a timeout waits that long for one first, MSG_DONTWAIT
    or not: the input thread's drain, under the bridge's lock, then went on for as long as
    datagrams kept coming within 0.1 s, and the executor waited for the lock -- 20.5 s,
    the whole stream, in 8 of 60 bench flows.)"""
    dontwait = socket.MSG_DONTWAIT
    if _SO_TIMESTAMPNS is not None:
        try:
            sock.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
        except OSError:
            pass
        else:
            anc = socket.CMSG_SPACE(16)

            def receive(block: bool):
                if not block and not _datagram_queued(sock):
                    raise BlockingIOError
                data, ancdata, _flags, addr = sock.recvmsg(size, anc, 0 if block else dontwait)
                for level, kind, value in ancdata:
                    if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS and len(value) >= 16:
                        sec, nsec = struct.unpack("qq", value[:16])
                        return data, addr, sec * 1_000_000_000 + nsec
                return data, addr, time.time_ns()

            return receive

    def receive(block: bool):
        if not block and not _datagram_queued(sock):
            raise BlockingIOError
        data, addr = sock.recvfrom(size, 0 if block else dontwait)
        return data, addr, time.time_ns()

    return receive


class BridgeStopped(TegRosError):
    """The bridge ended the run (a stale channel under on_stale: stop, or its input failed)."""


def _origin(value: Any) -> float | None:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    text = str(value).strip()
    if text in ("", "first"):
        return None
    try:
        x = float(text)
    except ValueError:
        raise InputError(f"time_origin {text!r}", "is not 'first' or a DAQ time in seconds", "e.g. first or 0.0") from None
    if not math.isfinite(x):
        raise InputError(f"time_origin {text!r}", "must be finite", "")
    return x


class DaqBridge:
    #: its /clock callback takes the message info (the player's stamp of step 0), which
    #: only rclpy's SingleThreadedExecutor serves (nodes.spin.spin_single_threaded)
    needs_message_info = True

    def __init__(self, node) -> None:
        self.node = node
        self.log = node.get_logger()
        self.left = False  # _leave has ended the spin
        rate, origin, max_bytes, allow, opts = self._read_parameters(node)
        self._prepare_input(node, rate, origin, max_bytes, allow)
        self._create_publishers(node, opts)
        self._init_run_state()
        self._subscribe_and_schedule(node)
        self._start_running(rate)

    def _read_parameters(self, node):
        """The node's parameters, checked (InputError names the bad one); those kept in no
        attribute are returned: (rate, origin, max_bytes, allow, opts)."""
        self.map_path = str(declare(node, "map", ""))
        if not self.map_path:
            raise InputError("parameter map", "is not set", "-p map:=config/daq/bench_example.yaml")
        self.cmap = daq_map.ChannelMap.load(self.map_path)
        self.source = str(declare(node, "source", "udp"))
        if self.source not in SOURCES:
            raise InputError(f"parameter source {self.source!r}", "is not an input", f"use {', '.join(SOURCES)}")
        self.follow = bool(declare(node, "follow_graph", True))
        self.pace = float(declare(node, "pace", 1.0))
        if not (self.pace >= 0 and math.isfinite(self.pace)):
            raise InputError(f"parameter pace {self.pace!r}", "must be >= 0", "1 = real time, 0 = as fast as read")
        self.input_timeout_s = float(declare(node, "input_timeout_s", 1.0))
        self.exit_when_done = bool(declare(node, "exit_when_done", True))
        self.done_linger_s = float(declare(node, "done_linger_s", 60.0))
        # on a stop, how long the graph may take to finish the steps already published
        # (their /fuel), so the bag holds them complete before the bridge leaves
        self.drain_timeout_s = float(declare(node, "drain_timeout_s", 20.0))
        self.last_graph_check = 0.0
        self.report_path = str(declare(node, "report", ""))
        self.viewer = None
        self.live_address = str(declare(node, "live", ""))
        if self.live_address:  # checked here, started once every other parameter is
            from teg_ros.ros import live

            live.check_address(*live.parse_address(self.live_address, "parameter live"), "parameter live")
        self.diag_period_s = float(declare(node, "diagnostics_period_s", 1.0))
        origin = _origin(declare(node, "time_origin", "first"))
        max_bytes = int(declare(node, "max_datagram_bytes", 1024))
        allow = daq_input.parse_allow_from(declare(node, "allow_from", ""))
        opts = graph_options(node)
        self.n_steps: int | None = None
        rate = None
        if not self.follow:
            rate = float(declare(node, "rate_hz", 10.0))
            steps = int(declare(node, "steps", 0))
            self.n_steps = steps if steps > 0 else None
            if opts["min_subscribers"] < 0:
                opts["min_subscribers"] = 0
        return rate, origin, max_bytes, allow, opts

    def _prepare_input(self, node, rate, origin, max_bytes, allow) -> None:
        """The DaqProcessor, the input thread's shared state, and the opened input (self.describe)."""
        # file inputs are aligned on the graph's step 0 (their pacing starts there); a
        # live input with a fixed time origin is taken from the start
        accepting = (not self.follow) or (origin is not None and self.source == "udp")
        # A live input with time_origin "first" behind the graph: the datagrams that come
        # before the bridge knows when the player sent step 0 wait here, with the kernel's
        # receive time; once it knows (on_clock), those received before that moment are
        # before_start and the first one after it is step 0's time origin -- the same,
        # however late the bridge learnt of step 0.
        self.prestart: deque | None = deque() if (self.follow and origin is None and self.source == "udp") else None
        self.step0_wall_ns: int | None = None  # when the player sent step 0 (system clock)
        self.proc = daq.DaqProcessor(self.cmap, rate, time_origin=origin, allow_from=allow,
                                     max_datagram_bytes=max_bytes, accepting=accepting)
        self.lock = threading.Lock()
        self.stop_event = threading.Event()
        self.thread: threading.Thread | None = None
        self.sock: socket.socket | None = None
        self.rows = None
        self.input_error: str | None = None
        self.wall_last: float | None = None  # wall time of the last accepted sample
        self.describe = self._open_input(node)

    def _create_publishers(self, node, opts) -> None:
        """The publishers, on stand-ins named after the producers they replace, and /diagnostics."""
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        from teg_ros.ros import msgs

        producers = {t: msgs.topic_spec(t).publisher for t in self.cmap.topics}
        self.standins = StandIns(node, producers.values(), self.on_clock if self.follow else None)
        self.extra_nodes = tuple(self.standins.nodes.values())
        self.pubs: dict[str, LosslessPublisher] = {
            t: LosslessPublisher(self.standins.publisher_node(p), t, **opts) for t, p in producers.items()}
        watch_readiness(node, self.pubs.values())
        self.checked_publishers = False
        self.diag_pub = node.create_publisher(msg_class("diagnostic_msgs/msg/DiagnosticArray"), "/diagnostics",
                                              QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                                                         reliability=ReliabilityPolicy.RELIABLE))

    def _init_run_state(self) -> None:
        """The run's progress: the player's step, the steps published and accounted, the stop."""
        self.clock_s = -1.0  # latest /clock of the player
        self.max_cycle_step = -1
        self.started = False
        self.player_seen = False
        self.player_missing_since: float | None = None
        self.done_at: float | None = None
        self.finished = False
        self.published = 0
        self.fuel_steps = 0  # the graph's /fuel has accounted steps 0 .. fuel_steps - 1
        self.stopping: str | None = None
        self.stop_deadline = 0.0

    def _subscribe_and_schedule(self, node) -> None:
        """Behind the graph, /run_info and /fuel; the pump and diagnostics timers (steady clock)."""
        from rclpy.clock import Clock, ClockType
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        from teg_ros.ros.ros_env import qos_latched

        # its run (teg_ros.ros.run_identity): the run_id parameter, or the first /run_info
        self.member = RunMembership(node, None, listen=False)
        if self.follow:
            # The player's step comes from /clock, read by the first stand-in (StandIns):
            # the player waits for the stand-ins' /clock readers before its step 0.
            node.create_subscription(msg_class("/run_info"), "/run_info", self.on_run_info, qos_latched())
            # the end of each step's chain; only its step number is read
            node.create_subscription(msg_class("/fuel"), "/fuel", self.on_fuel,
                                     QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST,
                                                reliability=ReliabilityPolicy.RELIABLE))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        # the input thread wakes the executor when a step is due (a task of the executor: it
        # serves no guard condition); the timer only looks for silence and the graph's end
        self.woken_for = -1
        self.timer = node.create_timer(0.1, self.pump, clock=steady)
        self.diag_timer = node.create_timer(max(self.diag_period_s, 0.05), self.publish_diagnostics, clock=steady)

    def _start_running(self, rate) -> None:
        """The input thread (UDP, or a file on its own), the start line in the log, the live view."""
        if self.source == "udp":
            self._start_thread(self._udp_loop)
        elif not self.follow:
            self._start_thread(self._file_loop)
        what = "the graph's /run_info and /cycle" if self.follow else f"{rate:g} Hz on its own"
        self.log.info(f"DAQ bridge: {self.describe}, map {self.map_path} ({self.cmap.resample}, hold "
                      f"{self.cmap.hold_max_samples}, on_stale {self.cmap.on_stale}); publishing "
                      f"{', '.join(self.cmap.topics)}, following {what}")
        self.viewer = self._start_viewer(self.live_address)

    # -- input ---------------------------------------------------------------------------

    def _start_viewer(self, address: str):
        """``-p live:=[HOST:]PORT``: the live view (teg_ros.ros.live) as a child process, serving
        the run's topics and this bridge's /diagnostics to Foxglove; stopped with the bridge."""
        if not address:
            return None
        import os
        import tempfile

        from teg_ros.ros import live

        viewer = live.LiveChild(address, dict(os.environ), Path(tempfile.mkdtemp(prefix="teg-ros-daq-live-")))
        viewer.start()
        self.log.info(f"live view: ws://{viewer.host}:{viewer.port} (log {viewer.log_path})")
        return viewer

    def _open_input(self, node) -> str:
        names = list(self.cmap.channels)
        if self.source == "udp":
            bind = str(declare(node, "bind", "127.0.0.1"))
            port = int(declare(node, "port", 50000))
            rcvbuf = int(declare(node, "rcvbuf_bytes", 4 << 20))
            self.sock = daq_input.open_udp(bind, port, rcvbuf)
            host, got_port = self.sock.getsockname()[:2]
            self.rcvbuf = self.sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
            # the line tests and scripts wait for (port 0 picks a free port)
            print(f"teg-ros-daq: listening on udp {host}:{got_port}", file=sys.stderr, flush=True)
            allowed = ", ".join(self.proc.allow_from) if self.proc.allow_from else "any source"
            return f"udp {host}:{got_port} ({allowed}, max {self.proc.max_datagram_bytes} B, rcvbuf {self.rcvbuf} B)"
        path = str(declare(node, "file", ""))
        if not path:
            raise InputError(f"parameter file (source {self.source})", "is not set", "-p file:=PATH")
        if self.source == "csv":
            self.rows = daq_input.read_csv(path, self.cmap.timestamp, names)
        else:
            group = str(declare(node, "tdms_group", "")) or None
            self.rows = daq_input.read_tdms(path, self.cmap.timestamp, names, group)
        pace = "as fast as read" if self.pace == 0 else f"{self.pace:g} x real time"
        return f"{self.source} {Path(path).resolve()} ({pace})"

    def _start_thread(self, target) -> None:
        if self.thread is None:
            self.thread = threading.Thread(target=target, name="daq-input", daemon=True)
            self.thread.start()

    def _udp_loop(self) -> None:
        sock = self.sock
        assert sock is not None
        sock.settimeout(0.1)
        size = self.proc.max_datagram_bytes + 1  # one byte more: a larger datagram shows as oversized
        lock, stop = self.lock, self.stop_event
        receive = _receiver(sock, size)
        while not stop.is_set():
            try:
                got = receive(True)
            except socket.timeout:
                continue
            except OSError as exc:
                if stop.is_set():
                    return
                self.input_error = f"UDP receive failed: {exc}"
                time.sleep(0.01)
                continue
            with lock:
                before = self.proc.counts["accepted"]
                self._take(*got)
                for _ in range(512):  # drain what is queued under one lock
                    try:
                        more = receive(False)
                    except (BlockingIOError, InterruptedError):
                        break
                    except OSError:
                        break
                    self._take(*more)
                if self.proc.counts["accepted"] != before:
                    self.wall_last = time.monotonic()
                    self._wake_if_due()

    def _input_waiting(self) -> bool:
        """A datagram is in the socket, not read yet: the input is not silent, its thread is
        behind (a loaded machine can starve it for more than input_timeout_s)."""
        return _datagram_queued(self.sock)

    def _take(self, data: bytes, addr, received_ns: int) -> None:
        """(Under the lock) one datagram: to the processor, or to the pre-start queue."""
        if self.prestart is None:
            self.proc.feed_datagram(data, addr)
            return
        self.prestart.append((received_ns, data, addr))
        if len(self.prestart) > PRESTART_MAX:  # a long wait for the graph: the oldest is surely before its start
            _, old, old_addr = self.prestart.popleft()
            self.proc.feed_datagram(old, old_addr)  # counted before_start (the processor is not accepting)

    def _release_prestart(self, step0_wall_ns: int) -> None:
        """(Under the lock) the player sent step 0 at ``step0_wall_ns``: feed the queued
        datagrams, those received before it as before_start, then accept every later one."""
        queued, self.prestart = self.prestart or (), None
        proc = self.proc
        for received_ns, data, addr in queued:
            if received_ns >= step0_wall_ns and not proc.accepting:
                proc.start()
            proc.feed_datagram(data, addr)
        proc.start()
        if proc.counts["accepted"]:
            self.wall_last = time.monotonic()

    def _file_loop(self) -> None:
        proc, lock, stop = self.proc, self.lock, self.stop_event
        pace = self.pace
        wall0 = time.monotonic()
        t_first = None
        try:
            for row in self.rows:
                if stop.is_set():
                    return
                if pace > 0 and not isinstance(row, daq_input.MalformedSample):
                    if t_first is None:
                        t_first = row[0]
                    due = wall0 + (row[0] - t_first) / pace
                    while not stop.is_set():
                        wait = due - time.monotonic()
                        if wait <= 0:
                            break
                        time.sleep(min(wait, 0.05))
                with lock:
                    proc.feed_row(row)
                    self._wake_if_due()
        except Exception as exc:  # noqa: BLE001 - an unreadable file ends the input, named
            self.input_error = f"reading the input failed: {type(exc).__name__}: {exc}"
        with lock:
            proc.end_of_input()
            self._wake_if_due()

    def _wake_if_due(self) -> None:
        """(Under the lock) trigger one pump for the next step once the stream passed it."""
        proc = self.proc
        k = proc.next_step
        if k != self.woken_for and proc.t0 is not None and proc.rate_hz is not None and \
                proc.step_time(k) <= proc.t_stream:
            self.woken_for = k
            executor = self.node.executor  # None until the node spins: the timer pumps then
            if executor is not None:
                try:
                    executor.create_task(self.pump)
                except Exception:  # noqa: BLE001 - the node is gone (the run ended with an error): stop reading
                    self.stop_event.set()

    # -- the graph -----------------------------------------------------------------------

    def on_run_info(self, msg) -> None:
        if not self.member.join(msg) or self.n_steps is not None:
            return
        with self.lock:
            self.proc.set_rate(float(msg.rate_hz), int(msg.steps))
        self.n_steps = int(msg.steps)
        self.log.info(f"run: {msg.cycle} / {msg.scenario}, {msg.steps} steps at {msg.rate_hz:g} Hz")

    def on_clock(self, msg, info) -> None:
        """The player has sent the step of this time (its /clock precedes its /cycle). The
        moment it sent step 0 is the source timestamp of that step's /clock (the player
        waits for this reader before step 0, so the first /clock is step 0's; for a later
        one the real-time player's pacing gives it: the stamp less the step's time)."""
        sim_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        self.clock_s = max(self.clock_s, sim_ns * 1e-9)
        if not self.started:
            self.started = True
            self.step0_wall_ns = int(info["source_timestamp"]) - sim_ns
            with self.lock:
                if self.prestart is not None:
                    self._release_prestart(self.step0_wall_ns)
                else:
                    self.proc.start()
            if sim_ns:
                self.log.warning(f"the first /clock seen is of {sim_ns * 1e-9:g} s, not step 0's: the time of "
                                 "step 0 is taken from its stamp less that time")
            late_s = (time.time_ns() - int(info["source_timestamp"])) * 1e-9
            if late_s > 1.0:  # the executor came late to it (the stamp, not the arrival, dates step 0)
                self.log.warning(f"the first /clock was taken {late_s:.1f} s after the player sent it")
            if self.source != "udp":
                self._start_thread(self._file_loop)
        self.pump()

    def on_fuel(self, msg) -> None:
        if not self.member.run_id or not self.member.accept("/fuel", int(msg.run_id)):
            return
        self.fuel_steps = max(self.fuel_steps, int(msg.step) + 1)
        if self.stopping is not None:
            self.pump()

    def pump(self) -> None:
        now = time.monotonic()
        if self.stopping is not None:
            self._drain(now)
            return
        if self.left:
            return
        if self.follow and now - self.last_graph_check >= 0.5:
            self.last_graph_check = now
            self._check_graph(now)
        if self.finished:
            self._maybe_exit(now)
            return
        with self.lock:
            proc = self.proc
            if (self.source == "udp" and self.wall_last is not None and proc.t_last is not None
                    and now - self.wall_last > self.input_timeout_s and not self._input_waiting()):
                proc.silence(proc.t_last + (now - self.wall_last))
            if self.follow:
                if proc.rate_hz is not None and self.clock_s >= 0:
                    self.max_cycle_step = int(round(self.clock_s * proc.rate_hz))
                limit = self.max_cycle_step
                if self.n_steps is not None:
                    limit = min(limit, self.n_steps - 1)
                if not self.member.verified:  # the run's id goes on every message: not before it is known
                    limit = -1
            else:
                limit = None if self.n_steps is None else self.n_steps - 1
            steps = proc.pop_steps(limit) if limit is None or limit >= proc.next_step else []
            stopped = proc.stopped
            ended_empty = proc.ended and proc.t0 is None
        if steps:
            self._publish(steps)
        if stopped or ended_empty or self.input_error:
            reason = stopped or self.input_error or "the input ended without a single sample"
            self._stop(reason)
        if self.n_steps is not None and self.published >= self.n_steps and not self.finished:
            self.finished = True
            self.done_at = now
            self.log.info(f"all {self.n_steps} steps published")
            self.publish_diagnostics()

    def _check_graph(self, now: float) -> None:
        """Follow mode: the graph's player came and went (the launcher stopped the run)."""
        present = player_present(self.node)
        if present:
            self.player_seen = True
            self.player_missing_since = None
            return
        if not self.player_seen:
            return
        if self.player_missing_since is None:
            self.player_missing_since = now
        if now - self.player_missing_since < 1.0:
            return
        if self.finished:
            self._leave()
            return
        if self.exit_when_done:
            self._stop(f"the graph ended (its player left) after {self.published} of {self.n_steps} steps")

    def _publish(self, steps) -> None:
        rate = self.proc.rate_hz
        dt = 1.0 / rate
        if not self.checked_publishers:
            for topic, pub in self.pubs.items():
                pub.wait_for_subscribers()
                others = self.node.count_publishers(topic) - 1
                if others > 0:
                    raise GraphError(f"{topic} has {others} other publisher(s): is the {topic.strip('/')} node of "
                                     "the graph running? start the graph without it (--nodes ...)")
            self.checked_publishers = True
        classes = {t: msg_class(t) for t in self.pubs}
        for s in steps:
            stamp = stamp_of(s.step, dt)
            for topic, pub in self.pubs.items():
                pub.publish(fill(classes[topic](), s.values[topic], s.step, stamp, self.member.run_id))
            self.published = s.step + 1

    def _stop(self, reason: str) -> None:
        """End the run. Behind a graph that is still running, first let it finish the steps
        already published (up to drain_timeout_s): the launcher tears the graph down as soon
        as this node leaves, and the steps still in its pipeline would be lost to the bag."""
        if self.follow and self.published > self.fuel_steps and player_present(self.node):
            self.stopping = reason
            self.stop_deadline = time.monotonic() + self.drain_timeout_s
            self.log.error(f"DAQ bridge stops: {reason}; waiting for the graph to finish the "
                           f"{self.published} step(s) published")
            return
        self._leave_stopped(reason)

    def _drain(self, now: float) -> None:
        if self.fuel_steps >= self.published:
            self._leave_stopped(self.stopping)
        if now >= self.stop_deadline or not player_present(self.node):
            self.log.warning(f"the graph accounted {self.fuel_steps} of the {self.published} step(s) published "
                             f"(drain_timeout_s {self.drain_timeout_s:g} s)")
            self._leave_stopped(self.stopping)

    def _leave_stopped(self, reason: str) -> None:
        self.log.error(f"DAQ bridge stops: {reason}")
        self.publish_diagnostics(final_error=reason)
        time.sleep(0.3)  # let /diagnostics go out
        self.stop_event.set()  # the input thread stops before the node goes
        raise BridgeStopped(reason)

    def _maybe_exit(self, now: float) -> None:
        """Done: in follow mode leave once the graph has ended (its player is gone: the
        launcher stops it after the recorder closed the bag, so the launcher never sees a
        node of the run leave early), or after done_linger_s; on its own, at once."""
        if not self.exit_when_done or self.done_at is None:
            return
        if self.follow and now - self.done_at < self.done_linger_s:
            return  # _check_graph leaves when the player is gone
        if not self.follow and now - self.done_at < 0.5:
            return
        self._leave()

    def _leave(self) -> None:
        """The bridge's normal end: its last diagnostics, then the spin ends (leave_spin)."""
        from teg_ros.ros.nodes.common import leave_spin

        if self.left:
            return
        self.left = True
        self.publish_diagnostics()
        time.sleep(0.2)
        leave_spin(self.node)

    # -- reporting -----------------------------------------------------------------------

    def report(self) -> dict[str, Any]:
        with self.lock:
            rep = self.proc.report()
        rep["source"] = self.describe
        rep["map"] = self.map_path
        rep["steps"]["expected"] = self.n_steps
        rep["steps"]["player_step"] = self.max_cycle_step if self.follow else None
        rep["input_error"] = self.input_error
        if getattr(self, "viewer_report", None) is not None:
            rep["live_view"] = self.viewer_report
        return rep

    def publish_diagnostics(self, final_error: str | None = None) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        rep = self.report()
        arr = DiagnosticArray()
        arr.header.stamp = self.node.get_clock().now().to_msg()

        def status(name, level, message, values):
            st = DiagnosticStatus(level=level, name=f"teg_ros daq: {name}", message=message,
                                  hardware_id=self.describe)
            st.values = [KeyValue(key=str(k), value=json.dumps(v) if not isinstance(v, str) else v)
                         for k, v in values.items()]
            return st

        OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
        inp = rep["input"]
        bad = rep["dropped"] + inp["unknown_channel"] + inp["gaps"]
        level = ERROR if (final_error or rep["stopped"] or rep["input_error"]) else (WARN if bad else OK)
        msg = final_error or rep["stopped"] or rep["input_error"] or (
            f"{inp['accepted']} samples, {rep['dropped']} datagrams dropped, {inp['unknown_channel']} unknown "
            f"channel items, {inp['gaps']} gaps")
        statuses = [status("input", level, msg, {**inp, "dropped": rep["dropped"],
                                                  "unknown_channels": ",".join(rep["unknown_channels"]),
                                                  "last_malformed": rep["last_malformed"] or ""})]
        for name, ch in rep["channels"].items():
            lvl = {"ok": OK, "held": WARN, "waiting": WARN, "stale": ERROR}[ch["state"]]
            text = ch["state"] if ch["state"] != "stale" else f"stale since DAQ time {ch['stale_since_s']:.6g} s"
            statuses.append(status(f"channel {name}", lvl, f"{ch['field']}: {text}", ch))
        st = rep["steps"]
        lvl = ERROR if rep["stopped"] else (WARN if st["held"] or st["stale"] else OK)
        statuses.append(status("steps", lvl, f"{st['published']} of {st['expected']} steps published "
                                             f"({st['held']} with held values, {st['stale']} with stale ones)",
                               {**st, "time_origin_s": rep["time_origin_s"], "last_sample_s": rep["last_sample_s"]}))
        arr.status = statuses
        try:
            self.diag_pub.publish(arr)
        except Exception:  # noqa: BLE001 - diagnostics never take the bridge down
            pass

    def write_report(self) -> None:
        if self.report_path:
            try:
                Path(self.report_path).write_text(json.dumps(self.report(), indent=1, default=str))
            except OSError as exc:
                print(f"teg-ros-daq: cannot write the report {self.report_path}: {exc}", file=sys.stderr)

    def close(self) -> None:
        self.stop_event.set()
        if self.thread is not None:
            self.thread.join(timeout=2.0)
        if self.sock is not None:
            self.sock.close()
        if self.viewer is not None:
            self.viewer_report = self.viewer.stop_and_report("teg-ros-daq")
            self.viewer = None
        self.write_report()


def main(args: list[str] | None = None) -> int:
    holder: list[DaqBridge] = []

    def make(node) -> DaqBridge:
        holder.append(DaqBridge(node))
        return holder[-1]  # run_node spins its stand-in nodes too (extra_nodes)

    try:
        return run_node("daq", make, args)
    finally:
        for bridge in holder:
            bridge.close()


if __name__ == "__main__":
    sys.exit(main())
