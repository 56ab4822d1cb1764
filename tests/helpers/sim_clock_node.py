"""A node with use_sim_time spun by teg_ros.nodes.common.spin_lean: for every /probe
(std_msgs/UInt64) it prints one JSON line with the data and its ROS time (ns); it leaves
after --count probes. Counts its wake-ups (after_wake calls) and prints them at the end.
--batch-wait: spin_lean waits that long after each wake-up before it takes."""

from __future__ import annotations

import argparse
import json
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.parameter import Parameter
from std_msgs.msg import UInt64

from teg_ros.nodes.common import spin_lean
from teg_ros.ros_env import qos_lossless


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--count", type=int, required=True)
    ap.add_argument("--batch-wait", type=float, default=0.0, help="spin_lean's batch_wait_s")
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("sim_clock_node", parameter_overrides=[Parameter("use_sim_time", value=True)])
    seen = []
    wakes = [0]

    def on_probe(msg) -> None:
        seen.append(msg.data)
        print(json.dumps({"data": msg.data, "now_ns": node.get_clock().now().nanoseconds}), flush=True)
        if len(seen) >= args.count:
            print(json.dumps({"wakes": wakes[0]}), flush=True)
            raise ExternalShutdownException()

    def count_wake() -> None:
        wakes[0] += 1

    node.create_subscription(UInt64, "/probe", on_probe, qos_lossless())
    print(json.dumps({"ready": True}), flush=True)
    try:
        spin_lean([node], after_wake=[count_wake], max_wait_s=30.0, batch_wait_s=args.batch_wait)
    except ExternalShutdownException:
        pass
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
