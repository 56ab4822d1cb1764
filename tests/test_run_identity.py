"""Run identity with real processes: a stray publisher joins a running graph, and a node
started by hand with other parameters than the run's (teg_ros.ros.run_identity)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time

from teg_ros.model import simulate
from teg_ros.ros.ros_env import isolated_env

from procs import interrupt
from test_graph import RUN_TIMEOUT_S, VENV_BIN, _progress_at_least, _start_printed_command, \
    _wait_for_line, cycle_csv, kill_tree, run_teg_ros, start_teg_ros

#: A forgotten bench script: a node of another name publishing /exhaust (the graph's exhaust
#: node publishes it too) -- N_NO_ID messages without a run id, N_OTHER of another run.
STRAY = r"""
import sys, time
import rclpy
from teg_msgs.msg import ExhaustState
from teg_ros.ros.ros_env import qos_lossless
n_no_id, n_other, other_id = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
rclpy.init()
node = rclpy.create_node("stray_bench")
pub = node.create_publisher(ExhaustState, "/exhaust", qos_lossless())
deadline = time.monotonic() + 30
while pub.get_subscription_count() < 2 and time.monotonic() < deadline:  # the TEG node and the recorder
    time.sleep(0.01)
time.sleep(0.5)
for k in range(n_no_id + n_other):
    msg = ExhaustState(step=k, run_id=0 if k < n_no_id else other_id, mass_flow_kg_s=1.0, teg_inlet_temp_k=2000.0)
    pub.publish(msg)
    time.sleep(0.01)
pub.wait_for_all_acked()
print("sent", n_no_id + n_other, flush=True)
time.sleep(1.0)
node.destroy_node()
rclpy.shutdown()
"""


def test_a_stray_publisher_mid_run_is_dropped_counted_and_named(ros_domain_id, tmp_path):
    """A stray /exhaust publisher joins a running real-time graph: the result equals the
    in-process run; the TEG node and the recorder drop every stray message, counted per
    run id, and the launcher's output and the bag's analysis name the stray."""
    env = isolated_env(ros_domain_id)
    cycle = cycle_csv(tmp_path / "cold30.csv", 30, "cold")
    n_no_id, n_other, other_id = 40, 10, 4242
    bag = tmp_path / "bag"
    launcher = start_teg_ros("graph", "--cycle", str(cycle), "--bag", str(bag), "--realtime",
                             "--rate", "20", "--json", env=env, text=True)
    stray = None
    try:
        _wait_for_line(launcher, _progress_at_least(40), RUN_TIMEOUT_S)
        stray = subprocess.Popen([sys.executable, "-c", STRAY, str(n_no_id), str(n_other), str(other_id)],
                                 env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        s_out, s_err = stray.communicate(timeout=60)
        assert f"sent {n_no_id + n_other}" in s_out, s_err[-2000:]
        out, err = launcher.communicate(timeout=RUN_TIMEOUT_S)
    finally:
        kill_tree(launcher)
        if stray is not None:
            interrupt(stray)
    assert launcher.returncode == 0, err[-3000:]
    assert json.loads(out) == simulate.simulate(str(cycle), "S1", rate_hz=20.0).summary()
    counts = f"/exhaust: {n_no_id + n_other} dropped (run id 0: {n_no_id}, run id {other_id}: {n_other}; " \
             "publishers not of this run: stray_bench)"
    assert "messages not of this run" in err and "node 'teg'" in err, err[-3000:]
    assert counts in err, err[-3000:]
    res = run_teg_ros(["analyze", str(bag), "--json"], env)
    assert res.returncode == 0, res.stderr
    foreign = json.loads(res.stdout)["foreign_messages"]
    assert foreign == {"/exhaust": {"dropped": n_no_id + n_other, "run_ids": {"0": n_no_id, str(other_id): n_other},
                                    "publishers": ["stray_bench"]}}
    assert "stray_bench" in res.stderr
    print(f"stray test: {counts}")


def test_a_node_by_hand_with_other_parameters_is_refused_and_one_with_the_runs_joins(ros_domain_id, tmp_path):
    """The run has 8 modules across the flow; a TEG node started by hand with its defaults
    (10) stops with an error naming itself, the parameter and both values; started with the
    command the launcher prints, it gives the 8-module result and leaves with the run."""
    env = isolated_env(ros_domain_id)
    env["PATH"] = f"{VENV_BIN}{os.pathsep}{env.get('PATH', '')}"
    cycle = cycle_csv(tmp_path / "hot25.csv", 25, "hot")
    launcher = start_teg_ros("graph", "--cycle", str(cycle), "--bag", str(tmp_path / "bag"),
                             "--set", "teg.modules_across_flow=8", "--json", "--no-progress",
                             "--nodes", "player,engine,coolant,exhaust,electrical,fuel", env=env, text=True)
    by_hand = None
    try:
        lines = _wait_for_line(launcher, "for node 'teg', to be started by hand", RUN_TIMEOUT_S)
        command = lines[-1].split("with the run's parameters: ", 1)[1]
        wrong = subprocess.run([str(VENV_BIN / "teg-ros-teg"), "--ros-args", "-r", "__node:=teg", "-p",
                                f"cycle:={cycle}"], env=env, capture_output=True, text=True, timeout=90)
        by_hand = _start_printed_command(command, env)
        out, err = launcher.communicate(timeout=RUN_TIMEOUT_S)
        t_end = time.monotonic()
        try:
            by_hand.wait(timeout=30)
        except subprocess.TimeoutExpired:
            interrupt(by_hand)
            raise AssertionError("the node started by hand did not leave with its run:\n"
                                 + by_hand.stderr.read()[-3000:]) from None
        left_after_s = time.monotonic() - t_end
    finally:
        kill_tree(launcher)
        if by_hand is not None:
            interrupt(by_hand)
    assert wrong.returncode == 2, wrong.stderr[-2000:]
    assert re.search(r"node 'teg': its parameters differ from those of run \d+: "
                     r"teg\.modules_across_flow = 10(\.0)? here, 8(\.0)? in the run", wrong.stderr), wrong.stderr
    assert launcher.returncode == 0, err[-3000:] + "\nthe node by hand:\n" + by_hand.stderr.read()[-3000:]
    assert json.loads(out) == simulate.simulate(str(cycle), "S1", overrides={"teg.modules_across_flow": 8}).summary()
    assert by_hand.returncode == 0 and left_after_s < 15, by_hand.stderr.read()[-2000:]
