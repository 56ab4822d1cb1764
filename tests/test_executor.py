"""nodes.spin.spin_events (rclpy's EventsExecutor) and simulated time: a node with
use_sim_time follows /clock; it stops on SIGINT and SIGTERM.

A real node process (tests/helpers/sim_clock_node.py) and this process's publishers of
/clock and /probe, over Fast DDS.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

HELPER = Path(__file__).resolve().parent / "helpers" / "sim_clock_node.py"


def _start(env, *args, helper: Path = HELPER) -> subprocess.Popen:
    """The helper node (sim_clock_node.py unless ``helper``), its output (both streams) as text."""
    return subprocess.Popen([sys.executable, str(helper), *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _reap(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
    proc.wait()


def _json_lines(out: str) -> list:
    return [json.loads(x) for x in out.splitlines() if x.startswith("{")]


@pytest.fixture
def probe_node(isolated_ros_env):
    proc = _start(isolated_ros_env, "--count", "4")
    yield proc
    _reap(proc)


def test_sim_time_node_follows_clock(probe_node, ros_domain_id):
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import UInt64

    from teg_ros.ros.ros_env import qos_lossless

    assert json.loads(probe_node.stdout.readline()) == {"ready": True}
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain_id, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("clock_source", context=ctx)
        clock_pub = node.create_publisher(Clock, "/clock", qos_lossless())
        probe_pub = node.create_publisher(UInt64, "/probe", qos_lossless())
        deadline = time.monotonic() + 20
        while (clock_pub.get_subscription_count() < 1 or probe_pub.get_subscription_count() < 1) \
                and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.5)  # the reader side matches too
        expected = []
        for k in range(1, 5):
            # a burst of /clock ...
            for j in range(40):
                msg = Clock()
                msg.clock.sec, msg.clock.nanosec = k, j * 1000
                clock_pub.publish(msg)
                time.sleep(0.002)
            time.sleep(0.1)
            # ... then a probe: the node must see the newest of them
            probe_pub.publish(UInt64(data=k))
            expected.append({"data": k, "now_ns": k * 1_000_000_000 + 39 * 1000})
            time.sleep(0.1)
        out, _ = probe_node.communicate(timeout=20)
    finally:
        rclpy.try_shutdown(context=ctx)
    assert _json_lines(out)[:4] == expected, out


def test_a_publisher_that_waits_for_no_reader_can_wait_for_the_known_ones(probe_node, ros_domain_id):
    """LosslessPublisher.wait_for_known_readers (the player's /clock before its first step):
    it returns once the writer has matched every reader the graph knows of, and names a
    reader node that never comes."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    from teg_ros.ros.nodes.common import GraphError
    from teg_ros.ros.nodes.lossless import LosslessPublisher

    assert json.loads(probe_node.stdout.readline()) == {"ready": True}
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain_id, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("clock_source", context=ctx)
        pub = LosslessPublisher(node, "/clock", min_subscribers=0, startup_timeout_s=20.0, publish_timeout_s=5.0)
        assert pub.poll()  # ready at once: it waits for no subscriber
        t0 = time.monotonic()
        pub.wait_for_known_readers({"sim_clock_node"})
        assert time.monotonic() - t0 < 20.0
        infos = node.get_subscriptions_info_by_topic("/clock")
        assert "sim_clock_node" in {i.node_name for i in infos}
        assert pub.pub.get_subscription_count() >= len(infos) >= 1
        with pytest.raises(GraphError, match="missing: recorder"):
            pub.wait_for_known_readers({"sim_clock_node", "recorder"}, timeout_s=0.5)
    finally:
        rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize("executor", ["events", "single"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_the_spin_ends_on_a_signal(isolated_ros_env, sig, executor):
    """The executor's own spin() would not end on a shutdown; spin_events' loop does, with a
    timer firing meanwhile (the helper prints its count of timer calls, then leaves 0). So
    does spin_single_threaded's (the DAQ bridge's), whose executor fails with RCLError when
    spun on the shut-down context (SIGTERM): the same end, not a traceback."""
    proc = _start(isolated_ros_env, "--count", "1000", "--executor", executor)
    try:
        assert json.loads(proc.stdout.readline()) == {"ready": True}
        time.sleep(1.0)
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=10)
    finally:
        _reap(proc)
    assert proc.returncode == 0, out
    assert _json_lines(out)[-1]["ticks"] >= 5, out  # a 0.1 s steady timer ran during the second


@pytest.mark.parametrize("executor", ["events", "single"])
def test_a_node_that_leaves_from_its_timer_ends_its_spin(isolated_ros_env, executor):
    """A node's own end (nodes.common.leave_spin from a callback: the DAQ bridge once every
    step is sent) ends the spin with 0 under either executor; rclpy's SingleThreadedExecutor
    spun on the shut-down context fails making its timeout timer (RCLError), which the
    loop takes for the same end."""
    proc = _start(isolated_ros_env, "--count", "1000", "--executor", executor, "--leave-after-ticks", "3")
    try:
        out, _ = proc.communicate(timeout=30)
    finally:
        _reap(proc)
    assert proc.returncode == 0, out
    assert "Traceback" not in out, out
    assert _json_lines(out)[-1] == {"ticks": 3}, out


def test_a_sigint_inside_a_callback_ends_the_spin_after_it(isolated_ros_env):
    """The launcher's stop (SIGINT) can come while a node is inside a callback (the player,
    in its last /fuel callback at the end of a run): the callback ends, then the node leaves
    with 0, and no "[FATAL] Exception in ... callback" is logged (nodes.common.StopSignal)."""
    helper = Path(__file__).resolve().parent / "helpers" / "slow_callback_node.py"
    proc = _start(isolated_ros_env, helper=helper)
    try:
        deadline = time.monotonic() + 30
        line = ""
        while "in_callback" not in line and time.monotonic() < deadline:
            line = proc.stdout.readline()
            assert line or proc.poll() is None, "the node left before its callback"
        assert "in_callback" in line
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=10)
    finally:
        _reap(proc)
    assert proc.returncode == 0, out
    assert '{"callback_done": true}' in out, out
    assert "FATAL" not in out and "Traceback" not in out, out
