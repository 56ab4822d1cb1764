"""A step node: the step protocol (StepNodeBase) and the watchers of a step node process.

Nodes are driven by their inputs, not by timers: a node buffers messages by their
``step`` until it holds every input of its next step k, computes step k, publishes, and
goes on with k+1; its state advances strictly in step order. Values cross topics as
float64 unchanged, in the exact numpy kinds of the in-process solver
(teg_ros.ros.nodes.messages), so the graph computes the very same floats.
"""

from __future__ import annotations

import time
from typing import Any

from teg_ros.ros import msgs
from teg_ros.ros.nodes.common import LAUNCHER_PID_ENV, READY_DIR_ENV, STALL_NOTE_S, WAITING_SUFFIX, _steady_clock, \
    _write_ready_file, batch_wait, graph_options, leave_spin, player_present, run_context
from teg_ros.ros.nodes.lossless import LosslessPublisher, take_one, watch_readiness
from teg_ros.ros.nodes.membership import RunMembership
from teg_ros.ros.nodes.messages import message_kinds, msg_class, stamp_pair
from teg_ros.ros.nodes.spin import run_node


def use_sim_time(node) -> None:
    """Run ``node`` on the player's time: every step node of the contract reads /clock
    (teg_ros.ros.msgs.TOPICS), and the player waits for that reader before step 0 -- also for
    a node started by hand with only the run's params file (use_sim_time is not in it)."""
    if not node.get_parameter("use_sim_time").value:
        from rclpy.parameter import Parameter

        node.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])


class StepNodeBase:
    """Mixin logic of a node driven by its inputs (see the module docstring).

    A subclass sets ``INPUTS`` (topics), ``OUTPUTS`` (topics) and implements
    ``compute(step, inputs) -> {topic: message}``; ``inputs`` maps each input topic to the
    message of that step, and ``self.output(topic, result, step, stamp)`` makes an output.

    Inputs are taken serialized and decoded by teg_ros.ros.nodes.cdr (rosbags' typestore) into
    messages with the fields as attributes (``.step``, ``.header.stamp.sec``, ...), outputs
    are encoded there and published as bytes: no rclpy message object per message. A
    message wakes the node; after the node's batch wait (BATCH_WAIT_PARAM) its callback
    takes every message queued on the inputs and computes every step that became complete."""

    INPUTS: tuple[str, ...] = ()
    OUTPUTS: tuple[str, ...] = ()

    def setup(self, node) -> "StepNodeBase":
        from teg_ros.ros.nodes.cdr import Decoder, StepEncoder
        from teg_ros.ros.ros_env import qos_lossless

        self.node = node
        self.ctx = run_context(node)
        self.ctx.model  # built now: a bad parameter is an error at start, not at the first step
        # the node's run (its run_id, its /run_info checked against its own parameters):
        # only its messages are buffered, nothing is computed before the check. A node
        # started by hand proves its parameters before it subscribes to anything: a refused
        # one never stood in the graph as a reader the run's writers could send to.
        self.member = RunMembership(node, self.ctx)
        if started_by_hand():
            self.member.wait(graph_options(node)["startup_timeout_s"])
        use_sim_time(node)
        self.kinds = message_kinds(self.INPUTS)
        self.batch_wait_s = batch_wait(node)
        opts = graph_options(node)
        self.pubs = {t: LosslessPublisher(node, t, **opts) for t in self.OUTPUTS}
        watch_readiness(node, self.pubs.values())
        self.encoders = {t: StepEncoder(msgs.topic_spec(t).msg_type) for t in self.OUTPUTS}
        self.buffers: dict[str, dict[int, Any]] = {t: {} for t in self.INPUTS}
        self.next_step = 0
        self.pending: list[tuple[str, Any]] = []  # inputs come before the run id is known
        self._run_id_box = [self.member.run_id or -1]  # the run id the fast path matches (_accepter)
        self._set_run_id(self.member.run_id)
        self.member.on_verified = self._on_verified
        self.decoders = {t: Decoder(msgs.topic_spec(t).msg_type) for t in self.INPUTS}
        self.accepters = {topic: self._accepter(topic) for topic in self.INPUTS}
        self.subs = {topic: node.create_subscription(msg_class(topic), topic, self._receiver(topic), qos_lossless(),
                                                     raw=True)
                     for topic in self.INPUTS}
        return self

    def _set_run_id(self, run_id: int) -> None:
        for enc in self.encoders.values():
            enc.run_id = run_id

    def _on_verified(self) -> None:
        self._set_run_id(self.member.run_id)
        pending, self.pending = self.pending, []
        for topic, msg in pending:
            self._keep(topic, msg)
        self.drain()

    def _keep(self, topic: str, msg) -> None:
        """Buffer ``msg`` if it is of this run (and not a step done already)."""
        member = self.member
        if not member.run_id:
            self.pending.append((topic, msg))
        elif member.accept(topic, msg.run_id) and msg.step >= self.next_step:
            self.buffers[topic][msg.step] = msg

    def output(self, topic: str, source: Any, step: int, stamp) -> Any:
        """The CDR bytes to publish on ``topic`` for ``step``."""
        return self.encoders[topic].encode(source, step, stamp_pair(stamp))

    def _receiver(self, topic: str):
        """The subscription callback of ``topic``: buffer the message, wait the batch wait,
        take every message queued on the inputs, compute the steps that became complete."""
        accept = self.accepters[topic]

        def receive(raw: bytes) -> None:
            accept(raw)
            if self.batch_wait_s:
                time.sleep(self.batch_wait_s)
            self.take_queued()
            self.drain()

        return receive

    def _accepter(self, topic: str):
        """``accept(raw)``: decode a message of ``topic`` and buffer it if it is of this run
        and not of a step done already; the common case inlined (a node takes 2-4 messages
        a step), the rest through _keep."""
        decode = self.decoders[topic].decode
        buffer = self.buffers[topic]
        run_id = self._run_id_box  # [-1] until the run id is known: no message matches it

        def accept(raw: bytes) -> None:
            msg = decode(raw)
            if msg.run_id == run_id[0] and msg.step >= self.next_step:
                buffer[msg.step] = msg
            else:
                self._keep(topic, msg)
                run_id[0] = self.member.run_id or -1

        return accept

    def take_queued(self) -> None:
        """Take every message already queued on the inputs (one executor wake-up for many)."""
        more = True
        while more:
            more = False
            for topic, sub in self.subs.items():
                raw = take_one(sub)
                if raw is not None:
                    self.accepters[topic](raw)
                    more = True

    def drain(self) -> None:
        if not self.member.verified:
            return
        buffers = self.buffers
        while True:
            k = self.next_step
            for b in buffers.values():
                if k not in b:
                    return
            inputs = {t: b.pop(k) for t, b in buffers.items()}
            for topic, msg in self.compute(k, inputs).items():
                self.pubs[topic].publish(msg)
            self.next_step = k + 1
            if k == 0:
                self.node.get_logger().info("step 0 done: the run has begun")

    def compute(self, step: int, inputs: dict[str, Any]) -> dict[str, Any]:  # pragma: no cover
        raise NotImplementedError


def waiting_for(logic: "StepNodeBase") -> str:
    """What a step node waits for, in words: its next step, which inputs have it and which
    lack it, and for those the publishers the domain has (none: nobody sends it)."""
    k = logic.next_step
    if not logic.member.verified:
        pubs = sorted(i.node_name for i in logic.node.get_publishers_info_by_topic("/run_info"))
        return (f"waiting for the /run_info of run {logic.member.run_id or '(any: no run_id parameter)'} before "
                f"step {k} (publishers of /run_info: {', '.join(pubs) or 'none'})")
    have = [t for t, b in logic.buffers.items() if k in b]
    lack = []
    for topic, buffer in logic.buffers.items():
        if k in buffer:
            continue
        pubs = sorted(i.node_name for i in logic.node.get_publishers_info_by_topic(topic))
        newest = max(buffer) if buffer else None
        lack.append(f"{topic} (publishers: {', '.join(pubs) or 'none'}"
                    + (f"; it has sent up to step {newest}" if newest is not None else "") + ")")
    return (f"waiting for step {k}: " + (f"has {', '.join(have)}; " if have else "")
            + f"lacks {'; '.join(lack) or 'nothing'}")


def watch_stall(node, logic: "StepNodeBase") -> None:
    """Once a step has been awaited STALL_NOTE_S (after step 0 or the first input; before any
    input, 2 STALL_NOTE_S after the node started), log what the node waits for every
    STALL_NOTE_S, and keep it in the ready dir for the launcher's stall error."""
    import os

    ready_dir = os.environ.get(READY_DIR_ENV)
    path = os.path.join(ready_dir, node.get_name() + WAITING_SUFFIX) if ready_dir else None
    created = time.monotonic()
    n_steps = logic.ctx.run.n_steps
    state = {"step": -1, "since": created, "noted": 0.0}

    def check() -> None:
        now = time.monotonic()
        k = logic.next_step
        # a new step awaited, or every step done (the node waits for nothing, though it stays
        # until the run ends): what it said it waits for is gone
        if k != state["step"] or k >= n_steps:
            if state["noted"] and path:
                try:
                    os.unlink(path)
                except OSError:
                    pass
            state.update(step=k, since=now, noted=0.0)
            return
        # before any input: only after 2 STALL_NOTE_S (a graph's start takes seconds)
        begun = k > 0 or any(logic.buffers.values()) or now - created >= 2 * STALL_NOTE_S
        if not begun or now - state["since"] < STALL_NOTE_S or now - state["noted"] < STALL_NOTE_S:
            return
        state["noted"] = now
        text = f"{waiting_for(logic)} ({now - state['since']:.0f} s)"
        node.get_logger().warning(text)
        if path:
            _write_ready_file(node, WAITING_SUFFIX, text, "the launcher's stall error cannot quote it")

    node.create_timer(1.0, check, clock=_steady_clock())


def started_by_hand() -> bool:
    """No launcher started this node process (it sets LAUNCHER_PID_ENV)."""
    import os

    return not os.environ.get(LAUNCHER_PID_ENV)


def _watch_run_end(node, joined: bool = False) -> None:
    """A node started by hand (no launcher started it): say so, and leave once the run is
    over -- its player was in the graph and has left it for 2 s -- instead of waiting for a
    Ctrl-C long after the launcher has ended. ``joined``: the node has the /run_info of its
    run already, so the player was there: a short run may end before the first check. The
    player is there while its node name or a /run_info writer is in the graph."""
    import os

    if not started_by_hand():
        return
    log = node.get_logger()
    log.info(f"started by hand in ROS domain {os.environ.get('ROS_DOMAIN_ID', '0')}: waiting for the run's "
             "player; this node leaves when the run ends")
    state = {"seen": joined, "gone_since": None}

    def check() -> None:
        present = player_present(node)
        if present:
            if not state["seen"]:
                log.info("the run's player is there")
            state["seen"], state["gone_since"] = True, None
            return
        if not state["seen"]:
            return
        now = time.monotonic()
        if state["gone_since"] is None:
            state["gone_since"] = now
        elif now - state["gone_since"] >= 2.0:
            log.info("the run ended (its player left the graph): leaving")
            leave_spin(node)

    node.create_timer(1.0, check, clock=_steady_clock())


def step_node_main(name: str, cls: type) -> int:
    """``main()`` of a step node class (a StepNodeBase subclass)."""
    def make(node):
        logic = cls()
        logic.setup(node)
        _watch_run_end(node, joined=logic.member.verified)
        watch_stall(node, logic)
        return logic

    return run_node(name, make)
