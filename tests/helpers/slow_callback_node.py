"""A node run by teg_ros.ros.nodes.spin.run_node whose one timer callback takes 1.5 s: it
prints {"in_callback": true} as it begins and {"callback_done": true} as it ends, then
stays until it is stopped; run_node's exit code is its own."""

from __future__ import annotations

import json
import sys
import time

from teg_ros.ros.nodes.common import _steady_clock
from teg_ros.ros.nodes.spin import run_node


def make(node):
    timer = None

    def slow() -> None:
        timer.cancel()
        print(json.dumps({"in_callback": True}), flush=True)
        time.sleep(1.5)
        print(json.dumps({"callback_done": True}), flush=True)

    timer = node.create_timer(0.05, slow, clock=_steady_clock())
    return object()


if __name__ == "__main__":
    sys.exit(run_node("slow_callback_node", make))
