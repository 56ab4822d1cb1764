"""Lossless publishing, and the player's side of the step protocol (StepWindow).

RELIABLE + KEEP_ALL topics (teg_ros.ros.ros_env.qos_lossless); before its first message a
publisher waits until the contract's subscribers of its topic (teg_ros.ros.msgs.TOPICS,
recorder included) have matched, so nothing is sent into the void; ``RCLError: cannot
publish data`` (a reader lags) is retried, never dropped. Every wait has a timeout after
which the node exits non-zero (the launcher reports it).
"""

from __future__ import annotations

import time

from teg_ros.ros import msgs
from teg_ros.ros.nodes.common import BY_HAND_SUFFIX, INPUTS_SUFFIX, PROGRESS_PERIOD_S, PROGRESS_SUFFIX, READY_DIR_ENV, \
    STOP, GraphError, _report_started, _steady_clock, _write_ready_file
from teg_ros.ros.nodes.messages import msg_class
from teg_ros.ros.run_identity import step_and_run_id

CONTRACT_SUBSCRIBERS = {spec.topic: len(spec.subscribers) for spec in msgs.TOPICS}
CONTRACT_SUBSCRIBER_NAMES = {spec.topic: frozenset(spec.subscribers) for spec in msgs.TOPICS}


# -- lossless publishing --------------------------------------------------------------------

_SETTLE, _WAIT = "settle", "wait"  # LosslessPublisher._unconfirmed_readers


#: How long LosslessPublisher.wait_for_known_readers wants its match to hold.
KNOWN_READERS_SETTLE_S = 0.1


class LosslessPublisher:
    """A RELIABLE/KEEP_ALL publisher that waits for its subscribers once and never drops.

    Ready to send when its matched subscription count has been at least ``need`` for
    ``settle_s``: the writer side matches a reader slightly before (or after) the reader
    side matches the writer, and a VOLATILE reader drops what a writer sent before the
    reader knew it. ``poll()`` (called from a timer at start-up) notes when the count was
    reached, so a publisher matched long before its first message does not wait again."""

    def __init__(self, node, topic: str, min_subscribers: int, startup_timeout_s: float,
                 publish_timeout_s: float, settle_s: float = 1.0, qos=None) -> None:
        from teg_ros.ros.ros_env import qos_lossless

        self.node = node
        self.topic = topic
        self.pub = node.create_publisher(msg_class(topic), topic, qos or qos_lossless())
        self.need = CONTRACT_SUBSCRIBERS.get(topic, 1) if min_subscribers < 0 else min_subscribers
        # By default the contract's subscriber nodes must be there by name: a count alone
        # can be made up by an extra reader (the launcher's /fuel monitor, a tool) while a
        # node of the graph has not matched yet, which then misses the first steps.
        self.need_names = CONTRACT_SUBSCRIBER_NAMES.get(topic, frozenset()) if min_subscribers < 0 else frozenset()
        self.startup_timeout_s = startup_timeout_s
        self.publish_timeout_s = publish_timeout_s
        self.settle_s = settle_s
        self.created = time.monotonic()
        self.matched_since: float | None = None
        self.ready = self.need == 0

    def poll(self) -> bool:
        """Update the readiness; True once ready."""
        if self.ready:
            return True
        now = time.monotonic()
        if self._matched():
            if self.matched_since is None:
                self.matched_since = now
            unconfirmed = self._unconfirmed_readers()
            if not unconfirmed or (now - self.matched_since >= self.settle_s and unconfirmed is _SETTLE):
                self.ready = True
        else:
            self.matched_since = None
        return self.ready

    def _matched(self) -> bool:
        if self.pub.get_subscription_count() < self.need:
            return False
        if not self.need_names:
            return True
        present = {info.node_name for info in self.node.get_subscriptions_info_by_topic(self.topic)}
        return self.need_names <= present

    def _unconfirmed_readers(self):
        """Falsy once every contract subscriber node has said that its readers matched their
        writers (:func:`watch_inputs`): the reader side of the link. Until then _SETTLE
        where the settling time may stand in for it (no launcher, or a reader node the
        launcher left to be started by hand), else _WAIT: a launcher-started node always
        says so, and a VOLATILE reader that matches late loses what was sent before."""
        import os

        ready_dir = os.environ.get(READY_DIR_ENV)
        if not ready_dir or not self.need_names:
            return _SETTLE
        missing = [n for n in self.need_names if not os.path.exists(os.path.join(ready_dir, n + INPUTS_SUFFIX))]
        if not missing:
            return None
        if any(os.path.exists(os.path.join(ready_dir, n + BY_HAND_SUFFIX)) for n in missing):
            return _SETTLE
        return _WAIT

    def wait_for_subscribers(self) -> None:
        deadline = time.monotonic() + self.startup_timeout_s
        while not self.poll():
            STOP.raise_if_requested()
            if time.monotonic() > deadline:
                raise GraphError(f"{self.topic}: only {self.pub.get_subscription_count()} of {self.need} subscribers "
                                 f"matched after {self.startup_timeout_s:g} s: {self.missing_readers()}")
            time.sleep(0.005)

    def missing_readers(self) -> str:
        """Which of the topic's readers this writer still lacks, and why, in words: a
        contract reader node absent from the domain is not running (or runs in another
        ROS_DOMAIN_ID or discovery range); one that is present but not matched has a reader
        that did not match this writer (its QoS, or a transport that did not connect); one
        matched that has not confirmed its own inputs is still starting."""
        import os

        infos = self.node.get_subscriptions_info_by_topic(self.topic)
        present = {info.node_name for info in infos}
        absent = sorted(self.need_names - present)
        parts = []
        if absent:
            parts.append(f"no reader in the domain from {', '.join(absent)} (not running, or in another "
                         f"ROS_DOMAIN_ID ({os.environ.get('ROS_DOMAIN_ID', 'unset')}) or discovery range)")
        matched = self.pub.get_subscription_count()
        if matched < len(infos):
            parts.append(f"{len(infos) - matched} of the {len(infos)} readers in the domain "
                         f"({', '.join(sorted(present)) or 'none'}) have not matched this writer "
                         "(their QoS, or a transport that did not connect)")
        if not parts and self._unconfirmed_readers() is _WAIT:
            ready_dir = os.environ.get(READY_DIR_ENV, "")
            waiting = sorted(n for n in self.need_names
                             if not os.path.exists(os.path.join(ready_dir, n + INPUTS_SUFFIX)))
            parts.append(f"{', '.join(waiting)} matched but never said its own inputs matched (still starting?)")
        if not parts:
            parts.append(f"{matched} matched, {self.need} needed: is every node of the graph running?")
        return "; ".join(parts)

    def wait_for_known_readers(self, names=frozenset(), timeout_s: float | None = None, log=None) -> None:
        """Wait until the writer has matched every reader of the topic the graph knows of,
        those of the nodes ``names`` among them. For a publisher that waits for no
        subscriber (/clock): its readers then get every message from the first step.
        With ``log`` (a logger), a wait of more than 2 s names the nodes it waits for,
        every 5 s. The match must hold for KNOWN_READERS_SETTLE_S: the writer's count can
        include a reader discovery has not listed yet, which then stands in for a listed
        one not matched yet (seen once in a bench flow: the DAQ bridge's first /clock was of
        2.8 s)."""
        timeout_s = self.startup_timeout_s if timeout_s is None else timeout_s
        start = time.monotonic()
        deadline = start + timeout_s
        next_note = start + 2.0
        held_since = None
        while True:
            STOP.raise_if_requested()
            infos = self.node.get_subscriptions_info_by_topic(self.topic)
            present = {info.node_name for info in infos}
            now = time.monotonic()
            if set(names) <= present and self.pub.get_subscription_count() >= len(infos):
                held_since = now if held_since is None else held_since
                if now - held_since >= KNOWN_READERS_SETTLE_S:
                    return
                time.sleep(0.002)
                continue
            held_since = None
            missing = ", ".join(sorted(set(names) - present)) or "none by name"
            if now > deadline:
                raise GraphError(f"{self.topic}: the writer has matched {self.pub.get_subscription_count()} of "
                                 f"{len(infos)} readers after {timeout_s:g} s (readers missing: {missing}; "
                                 "is every node of the run, or the DAQ bridge standing in for some, running?)")
            if log is not None and now >= next_note:
                log.info(f"waiting {now - start:.0f} s for the {self.topic} readers of: {missing} "
                         f"({self.pub.get_subscription_count()} of {len(infos)} known readers matched)")
                next_note = now + 5.0
            time.sleep(0.002)

    def publish(self, msg) -> None:
        from rclpy._rclpy_pybind11 import RCLError

        if not self.ready:
            self.wait_for_subscribers()
        deadline = None
        while True:
            try:
                self.pub.publish(msg)
                return
            except RCLError:  # KEEP_ALL history full: a reader lags; wait and retry
                STOP.raise_if_requested()
                now = time.monotonic()
                if deadline is None:
                    deadline = now + self.publish_timeout_s
                elif now > deadline:
                    raise GraphError(f"{self.topic}: a subscriber has taken nothing for "
                                     f"{self.publish_timeout_s:g} s") from None
                time.sleep(0.001)


def watch_readiness(node, pubs) -> None:
    """Poll the publishers' matching every 20 ms until all are ready (see LosslessPublisher)."""
    pubs = list(pubs)
    timer = None

    def tick() -> None:
        if all([p.poll() for p in pubs]) and timer is not None:
            timer.cancel()

    timer = node.create_timer(0.02, tick, clock=_steady_clock())


def watch_inputs(node) -> None:
    """Under the launcher (READY_DIR_ENV set): write ``<ready dir>/<node>.inputs`` once every
    subscription of the node (/clock aside under use_sim_time) has matched a publisher, so
    that the publishers of the graph know their readers are matched on the reader side
    too (LosslessPublisher) and need not wait out their settling time. Polled every 10 ms."""
    import os

    ready_dir = os.environ.get(READY_DIR_ENV)
    if not ready_dir:
        return
    timer = None

    sim_time = node.get_parameter("use_sim_time").value

    def tick() -> None:
        subs = [x for x in node.subscriptions if not (sim_time and x.topic_name == "/clock")]
        if not subs or any(x.get_publisher_count() < 1 for x in subs):
            return
        _write_ready_file(node, INPUTS_SUFFIX, str(os.getpid()), "its publishers settle for settle_s")
        timer.cancel()

    timer = node.create_timer(0.01, tick, clock=_steady_clock())


def take_one(sub):
    """The next queued message of a subscription, or None: what the executor would hand to
    the callback next, taken directly (the executor's wake-up costs far more than a take).
    The handle's take is called outside its ``with``: that guard against a handle destroyed
    by another thread cost ~1.2 us of a take's 1.95 us, and every caller takes on the one
    thread that spins and destroys its node."""
    got = sub.handle.take_message(sub.msg_type, sub.raw)
    return None if got is None else got[0]


class StepWindow:
    """The player's side of the step protocol, shared by the player and the replayer:
    step k is sent only once /fuel has acknowledged step k - window; as fast as the
    acknowledgements come (``pace_hz`` None) or paced on the wall clock at ``pace_hz``
    steps per second. A subclass sets ``n_steps``, ``window``, ``pace_hz``, ``fuel_sub``
    (raw: CDR bytes, or messages), ``member`` (its run:
    nodes.membership.RunMembership.own) and its LosslessPublishers
    ``clock_pub`` and ``cycle_pub``, implements ``send(k)`` and ``ready()`` (wait for its
    publishers' subscribers), and calls start_window."""

    done_text = "steps"

    def start_window(self, node) -> None:
        self.node = node
        self.next_step = 0
        self.acked = 0
        self.started = False
        self.done_logged = False
        self.reported_acked, self.reported_at = 0, 0.0  # the last progress file written
        self.t0: float | None = None
        steady = _steady_clock()
        if self.pace_hz:
            self.timer = node.create_timer(min(0.5 / self.pace_hz, 0.05), self.tick, clock=steady)
        else:
            self.timer = node.create_timer(0.0, self.start, clock=steady)

    def send(self, k: int) -> None:  # pragma: no cover
        raise NotImplementedError

    def ready(self) -> None:  # pragma: no cover
        raise NotImplementedError

    def ready_to_start(self) -> None:
        """ready(), then /clock: its writer must have matched the /clock reader of every
        node of the run before step 0 (clock_readers), so that every reader has every
        step's time -- the recorder, and a DAQ bridge that takes its time origin from the
        player's step 0 -- however long discovery takes; then every other /clock reader
        the graph knows of."""
        self.ready()
        names = clock_readers(self.cycle_pub.need_names)
        if names:
            self.clock_pub.wait_for_known_readers(names, log=self.node.get_logger())

    def start(self) -> None:
        """Fast mode: once the subscribers are there, fill the window."""
        self.timer.cancel()
        self.ready_to_start()
        self.started = True
        _report_started(self.node)
        self.pump()

    def pump(self) -> None:
        limit = min(self.n_steps, self.acked + self.window)
        while self.next_step < limit:
            self.send(self.next_step)
            self.next_step += 1

    def tick(self) -> None:
        """Paced mode: send every step whose wall-clock time has come (window allowing)."""
        import time

        if self.t0 is None:
            self.ready_to_start()
            self.t0 = time.monotonic()
            _report_started(self.node)
        due = min(self.n_steps, int((time.monotonic() - self.t0) * self.pace_hz) + 1, self.acked + self.window)
        while self.next_step < due:
            self.send(self.next_step)
            self.next_step += 1
        if self.next_step >= self.n_steps:
            self.timer.cancel()

    def _ack(self, msg) -> None:
        if isinstance(msg, bytes):  # CDR: only its step and run id, read in place (a decode costs ~5 us per step)
            step, run_id = step_and_run_id(msg)
        else:
            step, run_id = int(msg.step), int(msg.run_id)
        if run_id != self.member.run_id and not self.member.accept("/fuel", run_id):
            return  # another run's acknowledgement
        self.acked = max(self.acked, step + 1)

    def on_fuel(self, msg) -> None:
        self._ack(msg)
        while (more := take_one(self.fuel_sub)) is not None:
            self._ack(more)
        self.after_wake()

    def after_wake(self) -> None:
        if not self.pace_hz and self.started:
            self.pump()
        if self.acked != self.reported_acked:
            now = time.monotonic()
            if now - self.reported_at >= PROGRESS_PERIOD_S or self.acked >= self.n_steps:
                _write_ready_file(self.node, PROGRESS_SUFFIX, str(self.acked), "the launcher counts /fuel itself")
                self.reported_acked, self.reported_at = self.acked, now
        if self.acked >= self.n_steps and not self.done_logged:
            self.done_logged = True
            self.node.get_logger().info(f"all {self.n_steps} {self.done_text} done")


def clock_readers(cycle_readers=frozenset()) -> frozenset[str]:
    """The nodes whose /clock reader the player waits for before step 0. Under the
    launcher: every /clock subscriber of the contract (teg_ros.ros.msgs.TOPICS), since the
    launcher expects every node of the contract, started by itself or by hand (a DAQ
    bridge's or a replayer's stand-ins read /clock as the nodes they replace do).
    Without it: the recorder, if the player's /cycle waits for it."""
    import os

    if os.environ.get(READY_DIR_ENV):
        return CONTRACT_SUBSCRIBER_NAMES["/clock"]
    return frozenset({"recorder"}) & frozenset(cycle_readers)
