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
from teg_ros.integration import effects_text
from teg_ros.nodes.common import LosslessPublisher, StepWindow, declare, fill, graph_options, msg_class, \
    run_context, run_node, stamp_of, step_stamp, topic_codec, watch_readiness


class Player(StepWindow):
    def __init__(self, node) -> None:
        from teg_ros.ros_env import qos_latched, qos_lossless

        self.node = node
        self.ctx = run_context(node)
        self.window = max(1, int(declare(node, "window", 128)))
        self.realtime = bool(declare(node, "realtime", False))
        opts = graph_options(node)
        run = self.ctx.run
        self.n_steps = run.n_steps
        # first: on an early stop the launcher waits for the recorder to have it (graph._await_run_info)
        self.info_pub = node.create_publisher(msg_class("/run_info"), "/run_info", qos_latched())
        self.publish_run_info()
        self.samples = [run.sample(k) for k in range(self.n_steps)]
        self.cycle_cls = msg_class("/cycle")
        self.clock_cls = msg_class("/clock")
        self.clock_pub = LosslessPublisher(node, "/clock", **{**opts, "min_subscribers": 0})
        self.cycle_pub = LosslessPublisher(node, "/cycle", **opts)
        watch_readiness(node, [self.cycle_pub])
        # CDR bytes where teg_ros.nodes.cdr handles the types (no rclpy message objects)
        self.clock_codec = topic_codec("/clock")
        self.cycle_enc = self._encoder("/cycle")
        self.fuel_codec = topic_codec("/fuel")
        self.fuel_sub = node.create_subscription(msg_class("/fuel"), "/fuel", self.on_fuel, qos_lossless(),
                                                 raw=self.fuel_codec is not None)
        self.pace_hz = self.ctx.rate_hz if self.realtime else None
        self.start_window(node)

    @staticmethod
    def _encoder(topic: str):
        from teg_ros.nodes.cdr import CodecUnavailable, StampedEncoder

        codec = topic_codec(topic)
        try:
            return StampedEncoder(codec) if codec is not None else None
        except CodecUnavailable:
            return None

    def publish_run_info(self) -> None:
        ctx = self.ctx
        info = msg_class("/run_info")()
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
        if self.clock_codec is not None and self.cycle_enc is not None:
            stamp = step_stamp(k, self.ctx.dt_s)
            self.clock_pub.publish(self.clock_codec.encode(stamp))
            self.cycle_pub.publish(self.cycle_enc.encode(self.samples[k], k, stamp))
            return
        stamp = stamp_of(k, self.ctx.dt_s)
        clock = self.clock_cls()
        clock.clock = stamp
        self.clock_pub.publish(clock)
        self.cycle_pub.publish(fill(self.cycle_cls(), self.samples[k], k, stamp))


def main() -> int:
    return run_node("player", Player)


if __name__ == "__main__":
    sys.exit(main())
