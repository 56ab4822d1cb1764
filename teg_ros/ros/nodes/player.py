"""Drive-cycle player: owns simulated time; publishes /run_info, /clock and /cycle.

    teg-ros-player --ros-args -p cycle:=NEDC -p scenario:=S1 -p rate_hz:=10.0 \
        [-p window:=128] [-p realtime:=true] [--params-file FILE]

It publishes /run_info once (latched: the full resolved parameter set of the run, so the
bag is self-describing), then for each step k of simulate.run_steps (a preconditioning
pass first for a hot-start cycle) a /clock with the step's simulated time and the
CycleSample. At most ``window`` steps are in flight: step k is sent only once the fuel
accountant's /fuel of step k - window has arrived. As fast as the graph goes, or, with
``realtime``, paced on the wall clock at rate_hz (a test bench). It does not use sim time
itself (it is the clock); every other node does.
"""

from __future__ import annotations

import sys

from teg_ros import __version__
from teg_ros.model.integration import effects_text
from teg_ros.ros import msgs
from teg_ros.ros.nodes.cdr import ClockEncoder, StepEncoder
from teg_ros.ros.nodes.common import declare, graph_options, run_context
from teg_ros.ros.nodes.lossless import LosslessPublisher, StepWindow, watch_readiness
from teg_ros.ros.nodes.membership import RunMembership, context_digest, declared_run_id
from teg_ros.ros.nodes.messages import msg_class, step_stamp
from teg_ros.ros.run_identity import new_run_id
from teg_ros.ros.nodes.spin import run_node


class Player(StepWindow):
    def __init__(self, node) -> None:
        from teg_ros.ros.ros_env import qos_latched, qos_lossless

        self.node = node
        self.ctx = run_context(node)
        # the run's id: the launcher's, or a new one for a player started on its own
        self.run_id = declared_run_id(node) or new_run_id()
        self.member = RunMembership(node, None, listen=False).own(self.run_id)
        self.window = max(1, int(declare(node, "window", 128)))
        self.realtime = bool(declare(node, "realtime", False))
        opts = graph_options(node)
        run = self.ctx.run
        self.n_steps = run.n_steps
        # first: on an early stop the launcher waits for the recorder to have it (graph._await_run_info)
        self.info_pub = node.create_publisher(msg_class("/run_info"), "/run_info", qos_latched())
        self.publish_run_info()
        self.samples = [run.sample(k) for k in range(self.n_steps)]
        self.clock_pub = LosslessPublisher(node, "/clock", **{**opts, "min_subscribers": 0})
        self.cycle_pub = LosslessPublisher(node, "/cycle", **opts)
        watch_readiness(node, [self.cycle_pub])
        # CDR bytes (teg_ros.ros.nodes.cdr), no rclpy message objects
        self.clock_enc = ClockEncoder()
        self.cycle_enc = StepEncoder(msgs.topic_spec("/cycle").msg_type, self.run_id)
        self.fuel_sub = node.create_subscription(msg_class("/fuel"), "/fuel", self.on_fuel, qos_lossless(), raw=True)
        self.pace_hz = self.ctx.rate_hz if self.realtime else None
        self.start_window(node)

    def publish_run_info(self) -> None:
        ctx = self.ctx
        info = msg_class("/run_info")()
        info.run_id = self.run_id
        info.parameters_digest = context_digest(ctx)
        info.cycle = ctx.cycle.name
        info.scenario = ctx.scenario
        info.rate_hz = float(ctx.rate_hz)
        info.steps = self.n_steps
        info.effects = effects_text(ctx.effects)
        info.parameters_yaml = ctx.pset.to_yaml()
        info.teg_ros_version = __version__
        self.info_pub.publish(info)

    def ready(self) -> None:
        self.cycle_pub.wait_for_subscribers()

    def send(self, k: int) -> None:
        stamp = step_stamp(k, self.ctx.dt_s)
        self.clock_pub.publish(self.clock_enc.encode(stamp))
        self.cycle_pub.publish(self.cycle_enc.encode(self.samples[k], k, stamp))


def main() -> int:
    return run_node("player", Player)


if __name__ == "__main__":
    sys.exit(main())
