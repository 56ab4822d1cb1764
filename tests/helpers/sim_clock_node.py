"""A node with use_sim_time spun by teg_ros.ros.nodes.spin.spin_events (or, --executor
single, spin_single_threaded): for every /probe
(std_msgs/UInt64) it prints one JSON line with the data and its ROS time (ns); it leaves
after --count probes. A 0.1 s steady timer counts its calls; at the end (the count reached,
or SIGINT/SIGTERM) it prints them ({"ticks": n}) and exits 0."""

from __future__ import annotations

import argparse
import json
import sys

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.parameter import Parameter
from std_msgs.msg import UInt64

from teg_ros.ros.nodes.common import leave_spin
from teg_ros.ros.nodes.spin import spin_events, spin_single_threaded
from teg_ros.ros.ros_env import qos_lossless


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--count", type=int, required=True)
    ap.add_argument("--executor", choices=("events", "single"), default="events")
    ap.add_argument("--leave-after-ticks", type=int, default=0,
                    help="leave the spin from the timer (nodes.common.leave_spin) after this many ticks")
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("sim_clock_node", parameter_overrides=[Parameter("use_sim_time", value=True)])
    seen = []
    ticks = [0]

    def on_probe(msg) -> None:
        seen.append(msg.data)
        print(json.dumps({"data": msg.data, "now_ns": node.get_clock().now().nanoseconds}), flush=True)
        if len(seen) >= args.count:
            raise ExternalShutdownException()

    def tick() -> None:
        ticks[0] += 1
        if args.leave_after_ticks and ticks[0] >= args.leave_after_ticks:
            leave_spin(node)

    node.create_subscription(UInt64, "/probe", on_probe, qos_lossless())
    node.create_timer(0.1, tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
    print(json.dumps({"ready": True}), flush=True)
    try:
        (spin_single_threaded if args.executor == "single" else spin_events)([node])
    except (ExternalShutdownException, KeyboardInterrupt):
        pass
    finally:
        print(json.dumps({"ticks": ticks[0]}), flush=True)
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
