"""The node graph end to end: real processes, real Fast DDS, real MCAP bags.

One graph run of a short hot-start user cycle (module fixture) is checked against the
in-process solver float for float, message by message and in its summary JSON; then a
node is killed mid-run, a node never appears, and bad inputs are refused. Every run has
its own leased ROS_DOMAIN_ID and a timeout; on a timeout the launcher and its nodes are
killed by pid.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from teg_ros.model import simulate
from teg_ros.studies.analyze import analyze_bag
from teg_ros.io.bag_series import read_bag
from teg_ros.io.cycles import load_cycle
from teg_ros.ros.shm import clean_shm
from teg_ros.model.params import ParameterSet, scenario_parameters
from teg_ros.ros.ros_env import isolated_env

from procs import interrupt

REPO = Path(__file__).resolve().parent.parent
VENV_BIN = Path(sys.executable).parent
TEG_ROS = str(VENV_BIN / "teg-ros") if (VENV_BIN / "teg-ros").exists() else None
RUN_TIMEOUT_S = 150
DATA_TOPICS = ("/cycle", "/engine", "/exhaust", "/coolant", "/teg", "/electrical", "/fuel")


def cycle_csv(path: Path, seconds: int, initial_state: str) -> Path:
    """A short user cycle: idle, accelerate to 50 km/h, brake to a stop, idle."""
    rows = [f"# initial_state: {initial_state}", "# phase: go 0 %d" % (seconds // 2),
            "# phase: stop %d %d" % (seconds // 2, seconds), "time_s,speed_km_h"]
    for t in range(seconds + 1):
        up = min(50.0, max(0.0, (t - 2) * 5.0))
        down = max(0.0, 50.0 - max(0, t - seconds // 2) * 6.0)
        rows.append(f"{t},{min(up, down):g}")
    path.write_text("\n".join(rows) + "\n")
    return path


def children_of(pid: int) -> list[int]:
    """The child processes of pid, from each of its threads' /proc children list (a thread
    that forks is the child's parent): a few small reads, cheap enough to repeat while a
    graph starts (a scan of every /proc/N/stat is not, on a busy machine)."""
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out.extend(int(c) for c in (task / "children").read_text().split())
        except OSError:
            continue
    return out


def cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def kill_tree(proc: subprocess.Popen) -> None:
    for child in children_of(proc.pid):
        try:
            os.kill(child, signal.SIGKILL)
        except ProcessLookupError:
            pass
    proc.kill()
    proc.wait()
    clean_shm()  # before the domain goes back to the lease


def teg_ros_cmd(*args: str) -> list[str]:
    return ([TEG_ROS] if TEG_ROS else [sys.executable, "-m", "teg_ros.cli"]) + list(args)


def start_teg_ros(*args: str, env: dict, text: bool = False) -> subprocess.Popen:
    """`teg-ros ARGS` started in the checkout, its stdout and stderr piped, no stdin."""
    return subprocess.Popen(teg_ros_cmd(*args), env=env, cwd=str(REPO), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=text)


def run_teg_ros(args: list[str], env: dict, timeout: float = RUN_TIMEOUT_S) -> subprocess.CompletedProcess:
    proc = start_teg_ros(*args, env=env, text=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        kill_tree(proc)
        out, err = proc.communicate()
        pytest.fail(f"teg-ros {' '.join(args)} did not finish in {timeout} s\n{err[-3000:]}")
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


@pytest.fixture(scope="module")
def short_cycle(tmp_path_factory) -> Path:
    return cycle_csv(tmp_path_factory.mktemp("cycle") / "hotshort.csv", 25, "hot")


@pytest.fixture(scope="module")
def graph_run(ros_domain_lease, tmp_path_factory, short_cycle):
    env = isolated_env(ros_domain_lease())
    bag = tmp_path_factory.mktemp("graph") / "bag"
    t0 = time.monotonic()
    res = run_teg_ros(["graph", "--cycle", str(short_cycle), "--scenario", "S1", "--bag", str(bag), "--json",
                       "--no-progress"], env)
    return {"res": res, "bag": bag, "elapsed": time.monotonic() - t0}


@pytest.fixture(scope="module")
def small_window_bag(ros_domain_lease, tmp_path_factory, short_cycle):
    """A bag of the short cycle recorded with 32 steps in flight. At the default window
    (2048) the whole short run is in flight at once: a loaded recorder may then get each
    topic's messages nearly together, so that no cut of the file holds a step complete
    before the very end (1 run in 9 beside two CPU hogs)."""
    env = isolated_env(ros_domain_lease())
    bag = tmp_path_factory.mktemp("graph_window_32") / "bag"
    res = run_teg_ros(["graph", "--cycle", str(short_cycle), "--scenario", "S1", "--bag", str(bag), "--json",
                       "--no-progress", "--window", "32"], env)
    assert res.returncode == 0, res.stderr[-4000:]
    return bag


@pytest.fixture(scope="module")
def in_process(short_cycle):
    return simulate.simulate(str(short_cycle), "S1")


def test_graph_run_succeeds(graph_run):
    res = graph_run["res"]
    assert res.returncode == 0, res.stderr[-4000:]
    assert (graph_run["bag"] / "metadata.yaml").exists()


def test_graph_summary_equals_simulate(graph_run, in_process):
    res = graph_run["res"]
    assert res.returncode == 0, res.stderr[-4000:]
    graph_summary = json.loads(res.stdout)
    assert graph_summary == in_process.summary()


def test_cli_simulate_json_equals_graph_json(graph_run, short_cycle, capsys):
    from teg_ros.cli import main as cli_main

    assert cli_main(["simulate", "--cycle", str(short_cycle), "--scenario", "S1", "--json"]) == 0
    assert capsys.readouterr().out == graph_run["res"].stdout


def test_every_recorded_series_equals_in_process_floats(graph_run, in_process):
    report = analyze_bag(graph_run["bag"])
    assert report.error is None
    assert report.series is not None
    for key, expected in in_process.series.data.items():
        got = report.series[key]
        assert got.shape == expected.shape, key
        assert np.array_equal(got, expected), f"{key}: max diff {np.max(np.abs(got - expected))}"


def test_message_counts_are_steps_times_topics(graph_run, in_process):
    contents = read_bag(graph_run["bag"])
    n = in_process.run.n_steps
    assert in_process.run.preconditioning.any()  # the hot start's preconditioning pass is in the run
    counts = {t: contents.count(t) for t in contents.messages}
    assert counts == {**{t: n for t in DATA_TOPICS}, "/clock": n, "/run_info": 1}
    for topic in DATA_TOPICS:
        assert [int(m.step) for m in contents.messages[topic]] == list(range(n)), topic
    pre = [bool(m.preconditioning) for m in contents.messages["/cycle"]]
    assert pre == in_process.run.preconditioning.tolist()


def test_bag_is_self_describing(graph_run, short_cycle):
    info = read_bag(graph_run["bag"]).run_info
    assert info.cycle == short_cycle.stem and info.scenario == "S1" and info.effects == "all"
    recorded = ParameterSet.from_yaml(info.parameters_yaml)
    assert recorded.values() == scenario_parameters("S1").values()


def test_analyze_cli_on_graph_bag(graph_run, tmp_path):
    env = dict(os.environ)
    res = run_teg_ros(["analyze", str(graph_run["bag"]), "--json", "--plots", str(tmp_path / "plots")], env, 120)
    assert res.returncode == 0, res.stderr
    got = json.loads(res.stdout)
    assert (got.pop("complete"), got.pop("steps_covered"), got.pop("steps_total")) == (True, 500, 500)
    assert got == json.loads(graph_run["res"].stdout)
    pngs = sorted(p.name for p in (tmp_path / "plots").glob("*.png"))
    assert pngs == ["exhaust_temperatures.png", "fuel_rates.png", "speed.png", "teg_power.png"]


def test_analyze_truncated_graph_bag(small_window_bag, in_process, tmp_path):
    """Cut the bag's MCAP at several points: each time analyze names the file and the
    damage, and gives the steps complete before it, equal to the in-process ones. (The
    recorder writes messages as they arrive: with many steps in flight the early part of
    the file holds the first topics' messages of those steps and the last topic's later;
    a cut may leave no step complete. Hence the bag of a small window: small_window_bag.)"""
    bag = tmp_path / "bag"
    shutil.copytree(small_window_bag, bag)
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    complete = []
    n = in_process.run.n_steps
    for i, fraction in enumerate(np.arange(0.5, 0.99, 0.02)):
        mcap.write_bytes(data[: int(len(data) * fraction)])
        if i == 0:  # the command line once; the rest in-process (the same function)
            res = run_teg_ros(["analyze", str(bag), "--json"], dict(os.environ), 120)
            assert res.returncode == 1
            assert mcap.name in res.stderr and "truncated" in res.stderr, res.stderr
        report = analyze_bag(bag)
        assert report.error is not None and mcap.name in report.error and "truncated" in report.error, report.error
        k = report.complete_steps
        assert 0 <= k <= n  # a cut in the summary section after the last message loses no step
        if k == 0:
            assert report.series is None and report.summary is None
        else:
            for key, expected in in_process.series.data.items():
                assert np.array_equal(report.series[key], expected[:k]), key
        complete.append(k)
    assert complete == sorted(complete) and any(0 < k < n for k in complete), complete


def _wait_for_line(proc: subprocess.Popen, needle, timeout: float) -> list[str]:
    """Read proc.stderr lines until one contains needle (a string, or a predicate on the
    line); the lines read."""
    import selectors

    lines: list[str] = []
    sel = selectors.DefaultSelector()
    sel.register(proc.stderr, selectors.EVENT_READ)
    deadline = time.monotonic() + timeout
    buf = ""
    while time.monotonic() < deadline:
        if not sel.select(timeout=0.2):
            if proc.poll() is not None:
                break
            continue
        chunk = os.read(proc.stderr.fileno(), 4096).decode(errors="replace")
        if not chunk:
            break
        buf += chunk
        while "\n" in buf:
            line, buf = buf.split("\n", 1)
            lines.append(line)
            if needle(line) if callable(needle) else needle in line:
                return lines
    raise AssertionError(f"no line with {needle!r} in {timeout} s:\n" + "\n".join(lines))


def _progress_at_least(steps: int):
    """A progress line ('graph: N/M steps') with N >= steps: the bar prints at every 10 %
    the count it has then, which may be past the round number."""
    pattern = re.compile(r"graph: (\d+)/\d+ steps")

    def check(line: str) -> bool:
        m = pattern.search(line)
        return m is not None and int(m.group(1)) >= steps

    check.__name__ = f"progress >= {steps}"
    return check


def test_killed_node_is_named_and_bag_stays_readable(ros_domain_id, tmp_path):
    csv = cycle_csv(tmp_path / "coldshort.csv", 30, "cold")
    bag = tmp_path / "bag"
    env = isolated_env(ros_domain_id)
    proc = start_teg_ros("graph", "--cycle", str(csv), "--bag", str(bag), "--realtime", "--json", env=env)
    try:
        lines = _wait_for_line(proc, _progress_at_least(30), 60)  # 10 % done, paced at 10 Hz
        victims = [p for p in children_of(proc.pid) if "teg_ros.ros.nodes.teg " in cmdline(p) + " "]
        assert len(victims) == 1, [cmdline(p) for p in children_of(proc.pid)]
        os.kill(victims[0], signal.SIGKILL)
        killed_at = time.monotonic()
        out, err = proc.communicate(timeout=30)
        stopped_s = time.monotonic() - killed_at
    except BaseException:
        kill_tree(proc)
        raise
    err = "\n".join(lines) + "\n" + err.decode()
    assert proc.returncode == 1, err
    assert "node 'teg'" in err and "exited with code -9" in err, err
    assert stopped_s < 10, f"the launcher took {stopped_s:.1f} s to stop after the kill"
    assert not [p for p in children_of(proc.pid)]
    report = analyze_bag(bag)
    assert report.error is not None and "incomplete" in report.error
    assert 30 <= report.complete_steps < 300
    expected = simulate.simulate(str(csv), "S1")
    k = report.complete_steps
    for key in ("teg.power_out_w", "fuel.fuel_teg_kg", "exhaust.teg_inlet_temp_k"):
        assert np.array_equal(report.series[key], expected.series[key][:k]), key
    assert report.summary is not None and report.summary["duration_s"] == pytest.approx(k * 0.1)


def test_node_that_never_appears_is_named(ros_domain_id, tmp_path, short_cycle):
    env = isolated_env(ros_domain_id)
    t0 = time.monotonic()
    res = run_teg_ros(["graph", "--cycle", str(short_cycle), "--bag", str(tmp_path / "bag"), "--nodes",
                       "player,engine,coolant,exhaust,teg,fuel", "--startup-timeout", "4", "--no-progress"], env, 60)
    assert res.returncode == 1, res.stderr
    assert "node 'electrical' (to be started by hand) never appeared" in res.stderr, res.stderr
    assert time.monotonic() - t0 < 30
    assert (tmp_path / "bag" / "metadata.yaml").exists()  # the recorder closed its (empty) bag


@pytest.mark.parametrize("stand_in", [
    "import time; time.sleep(300)",  # a process that never gets to ROS
    "import rclpy, time; rclpy.init(); time.sleep(300)",  # rclpy up, its node never created
], ids=["sleeps", "no-node"])
def test_started_node_that_never_appears_is_named_within_2_s(ros_domain_id, tmp_path, short_cycle, stand_in):
    """A launcher-started process that stays alive without creating its ROS node is named
    about 2 s after the last of the others appeared -- not at the (here 120 s) start-up
    timeout -- the rest is stopped, the bag is closed readable, the exit code is 1."""
    launch = tmp_path / "launch.yaml"
    launch.write_text(json.dumps({"cycle": str(short_cycle), "startup_timeout_s": 120,
                                  "nodes": {"teg": {"command": [sys.executable, "-c", stand_in]}}}))
    bag = tmp_path / "bag"
    t0 = time.monotonic()
    res = run_teg_ros(["graph", "--launch", str(launch), "--bag", str(bag), "--no-progress"],
                      isolated_env(ros_domain_id), 100)
    elapsed = time.monotonic() - t0
    assert res.returncode == 1, res.stderr
    import re

    m = re.search(r"node 'teg' \(pid \d+\) has not appeared: .* no ROS node and used no CPU for ([\d.]+) s, "
                  r"([\d.]+) s after the last of the other nodes appeared", res.stderr)
    assert m, res.stderr
    assert 2.0 <= float(m.group(2)) < 4.0, res.stderr  # named within 2 s (+ a 50 ms watch period, load)
    assert elapsed < 60, f"{elapsed:.0f} s: {res.stderr}"
    assert (bag / "metadata.yaml").exists(), res.stderr  # the recorder closed the bag
    report = analyze_bag(bag)  # readable; nothing went past the missing TEG
    assert report.error is not None and "incomplete" in report.error
    assert "bag: " in res.stderr


# The real player, slowed between creating its node and publishing /run_info the way a
# loaded CI machine slowed it (there it was still importing when the stop came).
SLOW_PLAYER = ("import sys, time; import teg_ros.ros.nodes.player as p; run_context = p.run_context; "
               "p.run_context = lambda node: (time.sleep(3.5), run_context(node))[1]; sys.exit(p.main())")


def test_a_stop_during_start_up_waits_for_the_players_run_info(ros_domain_id, tmp_path, short_cycle):
    """The launcher stops the graph ~2 s after the nodes appeared (a node that never does);
    the player has not published /run_info yet. It is the only copy, so the player is stopped
    only once the recorder has it: the bag says what run it was."""
    launch = tmp_path / "launch.yaml"
    launch.write_text(json.dumps({"cycle": str(short_cycle), "startup_timeout_s": 120, "nodes": {
        "teg": {"command": [sys.executable, "-c", "import time; time.sleep(300)"]},
        "player": {"command": [sys.executable, "-c", SLOW_PLAYER]}}}))
    bag = tmp_path / "bag"
    res = run_teg_ros(["graph", "--launch", str(launch), "--bag", str(bag), "--no-progress"],
                      isolated_env(ros_domain_id), 100)
    assert res.returncode == 1, res.stderr
    assert "node 'teg' (pid" in res.stderr and "has not appeared" in res.stderr, res.stderr
    report = analyze_bag(bag)
    assert report.run_info is not None, f"{report.error}\n{res.stderr}"
    assert report.n_steps == simulate.run_steps(load_cycle(str(short_cycle)), 10.0).n_steps
    assert "incomplete" in report.error and report.complete_steps == 0, report.error


@pytest.mark.parametrize("args, names", [
    (["--cycle", "NOSUCH"], "NOSUCH"),
    (["--scenario", "S9"], "S9"),
    (["--set", "vehicle.mass_kg"], "--set vehicle.mass_kg"),
    (["--set", "vehicle.no_such=1"], "vehicle.no_such"),
    (["--effects", "magic"], "magic"),
])
def test_bad_input_exits_2_with_one_line(args, names, tmp_path):
    res = run_teg_ros(["run", "--bag", str(tmp_path / "bag"), *args], dict(os.environ), 60)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and names in lines[0] and lines[0].startswith("teg-ros: error:"), res.stderr
    assert not (tmp_path / "bag").exists()


def test_a_node_started_by_hand_replaces_the_launchers(ros_domain_id, tmp_path, short_cycle, in_process):
    """--nodes without teg: the launcher waits for a TEG node; one started by hand (its
    console script, same domain) takes its place and the run is the in-process one."""
    env = isolated_env(ros_domain_id)
    launcher = start_teg_ros("graph", "--cycle", str(short_cycle), "--bag", str(tmp_path / "bag"),
                             "--nodes", "player,engine,coolant,exhaust,electrical,fuel", "--json",
                             "--no-progress", env=env, text=True)
    exe = VENV_BIN / "teg-ros-teg"
    by_hand = subprocess.Popen([str(exe) if exe.exists() else sys.executable,
                                *([] if exe.exists() else ["-m", "teg_ros.ros.nodes.teg"]),
                                "--ros-args", "-r", "__node:=teg", "-p", f"cycle:={short_cycle}",
                                "-p", "use_sim_time:=true"],
                               env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE)
    try:
        out, err = launcher.communicate(timeout=RUN_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        kill_tree(launcher)
        raise
    finally:
        interrupt(by_hand)
    assert launcher.returncode == 0, err
    assert json.loads(out) == in_process.summary()


def test_ctrl_c_stops_cleanly(ros_domain_id, tmp_path, short_cycle):
    env = isolated_env(ros_domain_id)
    bag = tmp_path / "bag"
    proc = start_teg_ros("graph", "--cycle", str(short_cycle), "--bag", str(bag), "--realtime", env=env)
    try:
        _wait_for_line(proc, _progress_at_least(50), 60)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    except BaseException:
        kill_tree(proc)
        raise
    assert proc.returncode != 0
    assert "interrupted" in err.decode()
    report = analyze_bag(bag)  # closed by the recorder: readable, incomplete
    assert (bag / "metadata.yaml").exists()
    k = report.complete_steps
    assert 50 <= k < 500 and "incomplete" in report.error
    # what a user sees of it: INCOMPLETE first, with the steps it covers; --json complete false
    res = run_teg_ros(["analyze", str(bag)], dict(os.environ), 120)
    assert res.returncode == 1 and "incomplete" in res.stderr
    assert res.stdout.startswith(f"INCOMPLETE: the bag covers steps 0..{k - 1} of 500 "), res.stdout
    res = run_teg_ros(["analyze", str(bag), "--json"], dict(os.environ), 120)
    got = json.loads(res.stdout)
    assert res.returncode == 1 and (got["complete"], got["steps_covered"], got["steps_total"]) == (False, k, 500)


def test_overrides_effects_and_start_reach_every_node(ros_domain_id, tmp_path, short_cycle):
    """--set, --effects and --start go to the nodes through the params file: the graph's
    summary is the in-process one for the same inputs (and differs from the defaults')."""
    env = isolated_env(ros_domain_id)
    args = ["--cycle", str(short_cycle), "--effects", "pump,dcdc", "--start", "cold",
            "--set", "integration.added_mass_kg=10", "--set", "teg.hot_hx.htc_scale=1.25"]
    res = run_teg_ros(["graph", *args, "--bag", str(tmp_path / "bag"), "--json", "--no-progress"], env)
    assert res.returncode == 0, res.stderr[-4000:]
    expected = simulate.simulate(str(short_cycle), "S1", "pump,dcdc",
                                 overrides={"integration.added_mass_kg": 10, "teg.hot_hx.htc_scale": 1.25},
                                 start="cold")
    assert json.loads(res.stdout) == expected.summary()
    assert not expected.run.preconditioning.any()
    info = read_bag(tmp_path / "bag").run_info
    recorded = ParameterSet.from_yaml(info.parameters_yaml)
    assert recorded["integration.added_mass_kg"] == 10 and info.effects == "pump,dcdc"


def test_options_run_through_the_graph_equal_in_process(ros_domain_id, tmp_path, short_cycle):
    """Every option of config/options.yaml on (--set), with a hot-side limit and a light-off
    the short cycle reaches: the nodes run the same controls, the bag carries the valve, the
    pump choice and the unused power, and analyze recomputes the same summary (the cap's
    arithmetic node by node: tests/test_kernels.py)."""
    env = isolated_env(ros_domain_id)
    sets = {"options.bypass_control": "module", "options.pump_control": "optimal",
            "options.electrical_load_cap": "true", "teg_module.hot_side_limit_k": "470",
            "catalyst.light_off_temp_k": "380", "engine.electrical_load_w": "0"}
    args = ["--cycle", str(short_cycle)] + [a for k, v in sets.items() for a in ("--set", f"{k}={v}")]
    res = run_teg_ros(["graph", *args, "--bag", str(tmp_path / "bag"), "--json", "--no-progress"], env)
    assert res.returncode == 0, res.stderr[-4000:]
    expected = simulate.simulate(str(short_cycle), "S1", overrides={
        "options.bypass_control": "module", "options.pump_control": "optimal", "options.electrical_load_cap": True,
        "teg_module.hot_side_limit_k": 470.0, "catalyst.light_off_temp_k": 380.0, "engine.electrical_load_w": 0.0})
    assert np.any(expected.series["teg.bypass_fraction"] > 0) and np.any(expected.series["teg.pump_power_w"] != 15.0)
    assert json.loads(res.stdout) == expected.summary()
    report = analyze_bag(tmp_path / "bag")
    assert report.error is None and report.summary == expected.summary()
    for key in ("teg.bypass_fraction", "teg.bypassed_heat_w", "teg.catalyst_inlet_temp_k", "teg.hot_side_limited",
                "teg.pump_power_w", "electrical.power_unused_w", "fuel.fuel_teg_kg"):
        assert np.array_equal(report.series[key], expected.series[key]), key


def test_a_second_launcher_in_the_domain_refuses_and_the_first_stays_exact(ros_domain_id, tmp_path):
    """Two graphs with the same ROS_DOMAIN_ID: the second refuses before it starts a node
    (exit 2, naming the domain, the other run's nodes and the fix); the first (in real
    time, so that it is still running), which it never touched, ends with the in-process
    result."""
    env = isolated_env(ros_domain_id)
    cold = cycle_csv(tmp_path / "cold20.csv", 20, "cold")  # a cold start runs the cycle once: 20 s
    first = start_teg_ros("graph", "--cycle", str(cold), "--scenario", "S1", "--bag",
                          str(tmp_path / "first"), "--json", "--realtime", env=env, text=True)
    try:
        _wait_for_line(first, _progress_at_least(1), RUN_TIMEOUT_S)  # its nodes run
        t0 = time.monotonic()
        second = run_teg_ros(["graph", "--cycle", "NEDC", "--scenario", "S2", "--bag", str(tmp_path / "second"),
                              "--json", "--no-progress"], env)
        refuse_s = time.monotonic() - t0
        out, err = first.communicate(timeout=RUN_TIMEOUT_S)
    finally:
        kill_tree(first)
    assert second.returncode == 2, second.stderr[-3000:]
    line = second.stderr.strip().splitlines()[-1]
    assert f"ROS domain {ros_domain_id} is in use by another run" in line, second.stderr
    # what of the other run discovery has shown by then: its nodes, publishers, launcher
    assert re.search(r"nodes '\w+'.* run there|published by '\w+'|another teg-ros graph \(pid \d+", line), line
    assert "Fix: unset ROS_DOMAIN_ID to lease a free domain, or pick another one" in line, line
    assert not (tmp_path / "second").exists()  # refused before its recorder started
    print(f"second launcher refused in {refuse_s:.1f} s (process start included)")
    assert first.returncode == 0, err[-3000:]
    assert json.loads(out) == simulate.simulate(str(cold), "S1").summary()


def _start_printed_command(command: str, env: dict) -> subprocess.Popen:
    """Run a shell command line of the form ``VAR=value ... program args`` as a shell would
    (the variables set for the program), the program itself the process."""
    import shlex

    words = shlex.split(command)
    env = dict(env)
    while words and re.match(r"^[A-Z_][A-Z0-9_]*=", words[0]):
        key, value = words.pop(0).split("=", 1)
        env[key] = value
    return subprocess.Popen([shutil.which(words[0], path=env["PATH"]) or words[0], *words[1:]], env=env,
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def test_the_launcher_names_the_command_of_a_node_to_start_by_hand(ros_domain_id, tmp_path, short_cycle, in_process):
    """--nodes without teg: while it waits, the launcher says for how long and prints the
    command that starts the node into this run; run as printed, it gives the exact result.
    The command names the run's ready directory: the node says there that its inputs
    matched, and its writers read there that their readers did (no settling time)."""
    env = isolated_env(ros_domain_id)
    env["PATH"] = f"{VENV_BIN}{os.pathsep}{env.get('PATH', '')}"
    launcher = start_teg_ros("graph", "--cycle", str(short_cycle), "--bag", str(tmp_path / "bag"),
                             "--nodes", "player,engine,coolant,exhaust,electrical,fuel", "--json",
                             "--no-progress", "--keep-logs", env=env, text=True)
    by_hand = None
    try:
        lines = _wait_for_line(launcher, "for node 'teg', to be started by hand", RUN_TIMEOUT_S)
        command = lines[-1].split("with the run's parameters: ", 1)[1]
        m = re.match(rf"ROS_DOMAIN_ID={ros_domain_id} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST "
                     r"TEG_ROS_READY_DIR=(\S+) teg-ros-teg ", command)
        assert m, command
        ready_dir = Path(m.group(1))
        assert ready_dir.is_dir()
        by_hand = _start_printed_command(command, env)
        out, err = launcher.communicate(timeout=RUN_TIMEOUT_S)
    finally:
        kill_tree(launcher)
        if by_hand is not None:
            interrupt(by_hand)
    assert launcher.returncode == 0, err
    assert json.loads(out) == in_process.summary()
    assert (ready_dir / "teg.inputs").exists()  # the node by hand said its inputs matched
    # a normal end is no error in any node's log (nodes.common.leave_spin)
    logs = {p.name: p.read_text() for p in ready_dir.parent.glob("*.log")}
    assert "recorder.log" in logs and not [n for n, text in logs.items() if "[FATAL]" in text], logs
    shutil.rmtree(ready_dir.parent, ignore_errors=True)


def test_a_stalled_run_names_what_each_node_waits_for(ros_domain_id, tmp_path):
    """The exhaust node (started by hand) freezes mid-run (SIGSTOP: it stays in the graph
    and sends nothing more): the TEG node logs, and the launcher's stall error quotes,
    the step it waits for, the input that lacks it and that input's publisher. The stall
    timeout (12 s) is well inside Fast DDS's 20 s lease, after which the frozen node would
    leave the graph instead."""
    env = isolated_env(ros_domain_id)
    env["PATH"] = f"{VENV_BIN}{os.pathsep}{env.get('PATH', '')}"
    cold = cycle_csv(tmp_path / "cold60.csv", 60, "cold")
    launcher = start_teg_ros("graph", "--cycle", str(cold), "--bag", str(tmp_path / "bag"),
                             "--realtime", "--stall-timeout", "12", "--keep-logs",
                             "--nodes", "player,engine,coolant,teg,electrical,fuel", env=env, text=True)
    exhaust = None
    try:
        lines = _wait_for_line(launcher, "for node 'exhaust', to be started by hand", RUN_TIMEOUT_S)
        command = lines[-1].split("with the run's parameters: ", 1)[1].split(" (or the DAQ bridge")[0]
        exhaust = _start_printed_command(command, env)
        _wait_for_line(launcher, _progress_at_least(60), RUN_TIMEOUT_S)
        os.kill(exhaust.pid, signal.SIGSTOP)
        out, err = launcher.communicate(timeout=RUN_TIMEOUT_S)
    finally:
        kill_tree(launcher)
        if exhaust is not None:
            os.kill(exhaust.pid, signal.SIGCONT)
            interrupt(exhaust)
    assert launcher.returncode == 1, err[-3000:]
    assert "no step done for 12 s" in err, err[-3000:]
    stuck = re.search(r"stuck at step (\d+) of", err).group(1)
    assert f"node 'teg' is waiting for step {stuck}: has /coolant; lacks /exhaust (publishers: exhaust" in err, \
        err[-3000:]
    log_dir = Path(re.search(r"node logs in (\S+)", err).group(1))
    assert "waiting for step" in (log_dir / "teg.log").read_text()


def test_a_recorder_that_lags_past_the_last_step_is_no_stall(ros_domain_id, tmp_path):
    """The recorder may lag the steps on a loaded machine: the steps are acknowledged by
    /fuel, not by the bag. Here it is held back by SIGSTOP/SIGCONT (about a fifth of the
    time running) so that it is still writing the run's messages longer after the last step
    than the stall timeout; while its count grows the launcher waits, and the bag is
    complete and exact."""
    import threading

    csv = cycle_csv(tmp_path / "hot300.csv", 300, "hot")
    bag = tmp_path / "bag"
    stall_s = 1.5
    env = isolated_env(ros_domain_id)
    proc = start_teg_ros("graph", "--cycle", str(csv), "--bag", str(bag), "--stall-timeout", str(stall_s),
                         "--json", env=env)
    stop, begun = threading.Event(), threading.Event()
    held: list[int] = []

    def hold_back_the_recorder() -> None:
        # found during start-up: a run of 300 steps can end before a scan of /proc begun at
        # its first step finds the recorder
        while not stop.is_set() and not held:
            held.extend(p for p in children_of(proc.pid) if "teg_ros.ros.recorder" in cmdline(p))
            time.sleep(0.05)
        # held back only once the run is under way: each writer's first publish waits for the
        # recorder's readers to match, and a recorder stopped then stalls the first steps
        begun.wait()
        while not stop.is_set():
            try:
                os.kill(held[0], signal.SIGSTOP)
                time.sleep(0.25)
                os.kill(held[0], signal.SIGCONT)
            except ProcessLookupError:
                return
            time.sleep(0.06)

    throttle = threading.Thread(target=hold_back_the_recorder, daemon=True)
    throttle.start()
    last_step_at = None
    err_lines = []
    n_steps = None
    try:
        for line in proc.stderr:  # the progress bar's lines, then the recorder's own
            text = line.decode(errors="replace").rstrip()
            err_lines.append(text)
            if n_steps is None and (m := re.search(r", (\d+) steps, bag ", text)):
                n_steps = int(m.group(1))  # the launcher's first line: the run's steps
            if (m := re.search(r"graph: (\d+)/(\d+) steps", text)) and int(m.group(1)) >= int(m.group(2)) // 10:
                begun.set()  # a tenth done: every writer has published (and matched the recorder) long since
            if last_step_at is None and f"{n_steps}/{n_steps} steps" in text:
                last_step_at = time.monotonic()
        out = proc.stdout.read()
        proc.wait(timeout=RUN_TIMEOUT_S)
        ended_at = time.monotonic()
    except BaseException:
        kill_tree(proc)
        raise
    finally:
        stop.set()
        begun.set()
        throttle.join(timeout=5)
        if held:
            try:
                os.kill(held[0], signal.SIGCONT)
            except ProcessLookupError:
                pass
    err = "\n".join(err_lines)
    assert held, "the recorder's process was not found"
    assert proc.returncode == 0, err
    assert last_step_at is not None, err
    lag_s = ended_at - last_step_at
    assert lag_s > stall_s, f"the recorder caught up {lag_s:.1f} s after the last step: not held back enough"
    report = analyze_bag(bag)
    assert report.error is None and report.complete_steps == n_steps, report.error
    expected = simulate.simulate(str(csv), "S1")
    assert json.loads(out) == expected.summary()
    for key in ("teg.power_out_w", "fuel.fuel_teg_kg"):
        assert np.array_equal(report.series[key], expected.series[key]), key
