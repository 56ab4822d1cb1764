"""The DAQ bridge node behind a real graph: real processes, Fast DDS, UDP on 127.0.0.1, bags.

Each test runs the launcher in real-time mode without the nodes the bridge replaces, the
bridge (teg-ros-daq) started by hand in the same leased domain, and a /diagnostics
listener; the recorded bag must be complete and its bench topics must hold exactly what
teg_ros.io.daq.DaqProcessor makes of the same input (the oracle, fed in-process with every
datagram or row the test produced). Inputs: a live UDP stream with good, bad and fuzzed
datagrams; a TDMS file written with npTDMS; a CSV log with the TEG's measured voltage and
current (the bridge then publishes /teg); a CSV log that goes stale (on_stale: stop ends
the run, the bag keeps the steps before). 30 steps each (a 3 s cycle at 10 Hz).
"""

from __future__ import annotations

import json
import math
import os
import random
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from teg_ros.io import daq, daq_input, daq_map
from teg_ros.studies.analyze import analyze_bag
from teg_ros.io.bag_series import read_bag
from teg_ros.ros.ros_env import isolated_env

from procs import ProcessGroup

REPO = Path(__file__).resolve().parent.parent
PY = sys.executable
RUN_TIMEOUT_S = 240
N_STEPS = 30

LISTENER = r'''
import json, sys
import rclpy
from rclpy.executors import ExternalShutdownException
from diagnostic_msgs.msg import DiagnosticArray
rclpy.init()
node = rclpy.create_node("diag_listener")
def on(msg):
    out = {st.name: {"level": st.level[0] if isinstance(st.level, bytes) else int(st.level), "message": st.message,
                     "values": {kv.key: kv.value for kv in st.values}} for st in msg.status}
    print(json.dumps(out), flush=True)
node.create_subscription(DiagnosticArray, "/diagnostics", on, 10)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
'''

BENCH_MAP = {
    "sample_rate_hz": 50,
    "timestamp": "t",
    "resample": "linear",
    "hold_max_samples": 3,
    "on_stale": "stop",
    "channels": {
        "T_exh_in": {"field": "/exhaust.teg_inlet_temp_k", "unit": "degC", "range": [-40, 1000]},
        "m_exh": {"field": "/exhaust.mass_flow_kg_s", "unit": "g/s", "range": [0, 250]},
        "T_cyl": {"field": "/exhaust.cylinder_out_temp_k", "unit": "degC", "range": [-40, 1100], "on_stale": "nan"},
        "T_col_in": {"field": "/coolant.teg_coolant_inlet_temp_k", "unit": "degC", "range": [-40, 130]},
        "Q_col": {"field": "/coolant.teg_coolant_mass_flow_kg_s", "unit": "l/min", "range": [0, 60],
                  "density_kg_m3": 1040},
    },
}


def bench_values(t: float) -> dict[str, float]:
    return {"T_exh_in": round(450.0 + 30.0 * t, 6), "m_exh": round(15.0 + 2.0 * math.sin(t), 6),
            "T_cyl": round(600.0 + 20.0 * t, 6), "T_col_in": round(70.0 + t, 6), "Q_col": 12.0}


@pytest.fixture(scope="module")
def cycle_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cycle") / "bench3.csv"
    path.write_text("# initial_state: cold\ntime_s,speed_km_h\n0,0\n1,8\n2,20\n3,20\n")
    return path


class Procs(ProcessGroup):
    """The processes of one test (tests/procs.py), whose waits fail the test with the log."""

    def __init__(self, log_dir: Path, env: dict) -> None:
        super().__init__(log_dir, env, cwd=str(REPO))

    def wait_for(self, name: str, needle: str, timeout: float) -> str:
        text = self.find(name, needle, timeout)
        if text is None:
            pytest.fail(f"{name} never printed {needle!r}:\n{self.text(name)[-3000:]}")
        return text

    def wait(self, name: str, timeout: float) -> int:
        try:
            return self.procs[name].wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            pytest.fail(f"{name} did not finish in {timeout:g} s:\n{self.text(name)[-3000:]}")


def bridge_args(map_path: Path, report: Path, **params) -> list[str]:
    args = ["-m", "teg_ros.ros.nodes.daq", "--ros-args", "-p", f"map:={map_path}", "-p", f"report:={report}"]
    for key, value in params.items():
        args += ["-p", f"{key}:={value}"]
    return args


def graph_args(cycle: Path, bag: Path, nodes: str, launch: Path | None = None) -> list[str]:
    args = ["-m", "teg_ros.cli", "graph", "--cycle", str(cycle), "--scenario", "S1", "--realtime", "--nodes", nodes,
            "--bag", str(bag), "--json", "--no-progress", "--stall-timeout", "90"]
    return args + (["--launch", str(launch)] if launch else [])


def last_diagnostics(procs: Procs) -> dict:
    lines = [ln for ln in procs.text("diag", "out").splitlines() if ln.strip()]
    assert lines, "no /diagnostics message received"
    return json.loads(lines[-1])


def bag_values(bag: Path, topic: str) -> list:
    return sorted(read_bag(bag).messages[topic], key=lambda m: int(m.step))


def assert_bench_topics_equal(bag: Path, oracle_steps, topics=("/exhaust", "/coolant")) -> None:
    assert [s.step for s in oracle_steps] == list(range(N_STEPS))
    for topic in topics:
        msgs = bag_values(bag, topic)
        assert [int(m.step) for m in msgs] == list(range(N_STEPS))
        for m, s in zip(msgs, oracle_steps):
            for f, v in s.values[topic].items():
                got = float(getattr(m, f))
                assert (math.isnan(got) and math.isnan(v)) or got == v, f"{topic}.{f} step {s.step}: {got} != {v}"


def write_map(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


# -- live UDP ----------------------------------------------------------------------------------

def test_udp_bridge_with_good_bad_and_fuzzed_datagrams(tmp_path, ros_domain_id, cycle_file):
    map_path = write_map(tmp_path / "map.yaml", BENCH_MAP)
    report, bag = tmp_path / "report.json", tmp_path / "bag"
    procs = Procs(tmp_path, isolated_env(ros_domain_id))
    sent: list[tuple[bytes, tuple[str, int]]] = []
    try:
        procs.start("diag", ["-c", LISTENER])
        procs.start("bridge", bridge_args(map_path, report, port=0, time_origin=0.0, allow_from="127.0.0.1",
                                          max_datagram_bytes=512, input_timeout_s=600.0))
        text = procs.wait_for("bridge", "listening on udp 127.0.0.1:", 60)
        port = int(text.split("listening on udp 127.0.0.1:")[1].split()[0])
        procs.start("graph", graph_args(cycle_file, bag, "player,engine,teg,electrical,fuel"))
        rng = random.Random(7)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx, \
                socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as foreign:
            tx.bind(("127.0.0.1", 0))
            foreign.bind(("127.0.0.2", 0))
            me, other = tx.getsockname(), foreign.getsockname()

            def send(data: bytes, sock=tx, addr=me) -> None:
                sock.sendto(data, ("127.0.0.1", port))
                sent.append((data, addr))

            t_start = time.monotonic()
            for k in range(180):  # 3.6 s of DAQ time at 50 Hz, paced at twice real time
                t = k / 50
                values = bench_values(t)
                if k in (100, 101):
                    continue  # a gap of two samples: held
                if 120 <= k < 150:
                    del values["T_cyl"]  # an optional channel missing 30 samples: stale -> NaN
                if k == 70:
                    values["T_exh_in"] = "nan"
                if k == 80:
                    values["m_exh"] = -5.0  # out of range
                if k == 90:
                    values["T_col_in"] = "abc"
                if k == 60:
                    values["foo"] = 1.0  # unknown channel
                data = daq_input.format_datagram(t, values).replace(b"'", b"")
                if k == 110:
                    send(data, foreign, other)  # from a source not allowed
                    continue
                send(data)
                if k == 20:
                    send(b"t=0.41;T_exh_in")  # malformed
                if k == 30:
                    send(data[:-1] + b";pad=" + b"x" * 600 + b"\n")  # oversized
                if k == 40:
                    send(daq_input.format_datagram(t, {**values, "T_exh_in": 999.0}))  # duplicate timestamp
                if k == 50:
                    send(daq_input.format_datagram(t - 0.03, values))  # out of order
                if k % 4 == 1:  # fuzz: random bytes, and a good datagram with a byte changed after t=
                    send(b"\xff" + bytes(rng.randrange(256) for _ in range(rng.randrange(0, 200))))
                    mutated = bytearray(daq_input.format_datagram(t + 0.01, values))
                    cut = mutated.index(b";")
                    mutated[rng.randrange(cut + 1, len(mutated))] = rng.randrange(256)
                    send(bytes(mutated))
                wait = t_start + (k + 1) / 100 - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
        code = procs.wait("graph", RUN_TIMEOUT_S)
        assert code == 0, procs.text("graph")[-4000:] + procs.text("bridge")[-3000:]
        assert procs.wait("bridge", 60) == 0, procs.text("bridge")[-3000:]
        time.sleep(0.5)
        procs.stop("diag")
    finally:
        procs.close()

    cmap = daq_map.ChannelMap.load(map_path)
    oracle = daq.DaqProcessor(cmap, 10.0, time_origin=0.0, allow_from=("127.0.0.1",), max_datagram_bytes=512)
    for data, addr in sent:
        oracle.feed_datagram(data, addr)
    steps = oracle.pop_steps(N_STEPS - 1)
    expected = oracle.report()
    got = json.loads(report.read_text())
    logs = f"\nbridge:\n{procs.text('bridge')[-2500:]}\nlauncher:\n{procs.text('graph')[-2500:]}"
    assert got["input"] == expected["input"], logs  # every datagram arrived and was judged alike
    assert got["channels"] == expected["channels"] and got["steps"]["published"] == N_STEPS, logs
    inp = got["input"]
    assert inp["received"] == len(sent) and inp["foreign_source"] == 1 and inp["oversized"] == 1
    assert inp["malformed"] >= 46 and inp["duplicate_timestamp"] >= 1 and inp["out_of_order"] >= 1
    assert inp["unknown_channel"] >= 1 and inp["gaps"] >= 1 and "foo" in got["unknown_channels"]
    ch = got["channels"]
    assert ch["T_exh_in"]["nan"] >= 1 and ch["m_exh"]["out_of_range"] >= 1 and ch["T_col_in"]["unparseable"] >= 1
    assert ch["T_cyl"]["stale_episodes"] >= 1

    report_ = analyze_bag(bag)
    assert report_.error is None and report_.summary is not None, logs  # the TEG, DC-DC and fuel ran on it
    assert_bench_topics_equal(bag, steps)
    exh = bag_values(bag, "/exhaust")
    stale = [int(m.step) for m in exh if math.isnan(m.cylinder_out_temp_k)]
    assert stale and all(120 / 50 < k / 10 < 150 / 50 for k in stale)  # NaN where T_cyl was stale, only there
    assert all(math.isfinite(m.teg_inlet_temp_k) for m in exh)
    assert exh[5].teg_inlet_temp_k == 450.0 + 30.0 * 0.5 + 273.15  # a sample at the step time, in K
    teg = bag_values(bag, "/teg")
    assert all(math.isfinite(m.power_out_w) and math.isfinite(m.hot_side_temp_max_k) for m in teg)
    diag = last_diagnostics(procs)
    assert diag["teg_ros daq: input"]["values"]["received"] == str(inp["received"]), (diag, logs)
    assert diag["teg_ros daq: input"]["level"] == 1  # WARN: datagrams were dropped
    assert diag["teg_ros daq: steps"]["message"].startswith(f"{N_STEPS} of {N_STEPS} steps published")
    assert set(diag) >= {f"teg_ros daq: channel {c}" for c in cmap.channels}


# -- files -------------------------------------------------------------------------------------

def run_file_bridge(tmp_path, domain_id, cycle_file, map_data, source, file, nodes, launch=None, **params):
    map_path = write_map(tmp_path / "map.yaml", map_data)
    report, bag = tmp_path / "report.json", tmp_path / "bag"
    procs = Procs(tmp_path, isolated_env(domain_id))
    try:
        procs.start("bridge", bridge_args(map_path, report, source=source, file=file, **params))
        procs.wait_for("bridge", "DAQ bridge:", 60)
        procs.start("graph", graph_args(cycle_file, bag, nodes, launch))
        graph_code = procs.wait("graph", RUN_TIMEOUT_S)
        bridge_code = procs.wait("bridge", 60)
    finally:
        procs.close()
    return {"map": daq_map.ChannelMap.load(map_path), "report": json.loads(report.read_text()), "bag": bag,
            "graph": (graph_code, procs.text("graph"), procs.text("graph", "out")),
            "bridge": (bridge_code, procs.text("bridge"))}


def file_oracle(cmap, rows):
    """teg_ros.io.daq.DaqProcessor fed in-process with a file's rows: (processor, its steps)."""
    oracle = daq.DaqProcessor(cmap, 10.0)
    for row in rows:
        oracle.feed_row(row)
    oracle.end_of_input()
    return oracle, oracle.pop_steps(N_STEPS - 1)


def test_tdms_file_through_the_bridge(tmp_path, ros_domain_id, cycle_file):
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    n = 3 * 20 + 10  # 3.5 s at 20 Hz
    t = np.arange(n) / 20
    cols = {name: np.array([bench_values(x)[name] for x in t]) for name in BENCH_MAP["channels"]}
    cols["T_exh_in"][13] = np.nan  # one bad sample: held
    path = tmp_path / "bench.tdms"
    with TdmsWriter(str(path)) as w:
        w.write_segment([RootObject({"title": "bench run"}), GroupObject("daq"), ChannelObject("daq", "t", t)]
                        + [ChannelObject("daq", name, v, properties={"unit_string": "x"}) for name, v in cols.items()])
    map_data = {**BENCH_MAP, "sample_rate_hz": 20}
    res = run_file_bridge(tmp_path, ros_domain_id, cycle_file, map_data, "tdms", path,
                          "player,engine,teg,electrical,fuel", pace=2.0)
    assert res["graph"][0] == 0, res["graph"][1][-4000:] + res["bridge"][1][-3000:]
    assert res["bridge"][0] == 0, res["bridge"][1][-3000:]
    oracle, steps = file_oracle(res["map"], daq_input.read_tdms(path, "t", list(res["map"].channels)))
    assert res["report"]["channels"] == oracle.report()["channels"]
    t_exh = res["report"]["channels"]["T_exh_in"]
    assert t_exh["nan"] == 1 and t_exh["held"] == 1 + 3  # the NaN, and the hold budget after the end of the file
    assert_bench_topics_equal(res["bag"], steps)
    exh = bag_values(res["bag"], "/exhaust")
    assert [m.teg_inlet_temp_k for m in exh] == [cols["T_exh_in"][2 * k] + 273.15 for k in range(N_STEPS)]
    assert analyze_bag(res["bag"]).error is None


def test_csv_log_with_the_measured_teg(tmp_path, ros_domain_id, cycle_file):
    map_data = yaml.safe_load((REPO / "config" / "daq" / "bench_teg_measured.yaml").read_text())
    log = tmp_path / "bench.csv"
    rows = ["# exported by the bench DAQ", "t;T_exh_in;m_exh;T_col_in;Q_col;U_teg;I_teg;dp_teg;T_exh_out;comment"]
    for i in range(int(3.5 * 50)):
        x = i / 50
        u, cur = round(8.0 + x, 4), round(4.0 + 0.5 * x, 4)
        rows.append(f"{x!r};{450 + 30 * x:.4f};{54 + 3 * x:.4f};{70 + x:.4f};12;{u};{cur};9.5;{300 + 10 * x:.4f};ok")
    rows[40] = rows[40].replace(";9.5;", ";150;")  # a Delta p out of range: held
    log.write_text("\n".join(rows) + "\n")
    res = run_file_bridge(tmp_path, ros_domain_id, cycle_file, map_data, "csv", log, "player,engine,electrical,fuel",
                          pace=0.0)
    assert res["graph"][0] == 0, res["graph"][1][-4000:] + res["bridge"][1][-3000:]
    assert res["bridge"][0] == 0, res["bridge"][1][-3000:]
    oracle, steps = file_oracle(res["map"], daq_input.read_csv(log, "t", list(res["map"].channels)))
    assert res["report"]["channels"] == oracle.report()["channels"]
    assert res["report"]["channels"]["dp_teg"]["out_of_range"] == 1
    assert_bench_topics_equal(res["bag"], steps, ("/exhaust", "/coolant", "/teg"))
    teg = bag_values(res["bag"], "/teg")
    for k, m in enumerate(teg):  # hold: the sample at the step time (every 5th row)
        x = (5 * k) / 50
        assert m.power_out_w == pytest.approx(round(8.0 + x, 4) * round(4.0 + 0.5 * x, 4), rel=1e-12)
        assert m.pressure_drop_pa == pytest.approx(950.0)
        assert math.isnan(m.hot_side_temp_max_k)  # not measured: NaN, never a made-up value
    summary = json.loads(res["graph"][2])
    assert summary["teg_power_out_avg_w"] == pytest.approx(np.mean([m.power_out_w for m in teg]), rel=1e-12)
    assert summary["pressure_drop_avg_pa"] == pytest.approx(950.0)


def write_stale_log(path: Path) -> Path:
    lines = ["t,T_exh_in,m_exh,T_cyl,T_col_in,Q_col"]
    for i in range(int(3.5 * 50)):
        x = i / 50
        v = bench_values(x)
        if x >= 1.5:
            v["m_exh"] = "nan"  # the mass flow meter fails at 1.5 s: 3 samples held, then stale
        lines.append(",".join([repr(x)] + [str(v[c]) for c in ("T_exh_in", "m_exh", "T_cyl", "T_col_in", "Q_col")]))
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("slow_engine", [False, True], ids=["graph-in-step", "graph-behind"])
def test_a_stale_channel_stops_the_run_and_the_bag_keeps_the_steps_before(tmp_path, ros_domain_id, cycle_file,
                                                                          slow_engine):
    """graph-behind: the engine's first /engine waits 4 s (settle_s), so the bridge goes
    stale (at 1.6 s) before the graph has accounted a single step; it must wait for the
    graph to finish the 16 steps it published before it leaves (drain_timeout_s)."""
    log = write_stale_log(tmp_path / "stale.csv")
    launch = None
    if slow_engine:
        launch = tmp_path / "launch.yaml"
        launch.write_text(yaml.safe_dump({"nodes": {"engine": {"parameters": {"settle_s": 4.0}}}}))
    res = run_file_bridge(tmp_path, ros_domain_id, cycle_file, BENCH_MAP, "csv", log,
                          "player,engine,teg,electrical,fuel", launch=launch, pace=0.0)
    bridge_code, bridge_err = res["bridge"]
    assert bridge_code == 1, bridge_err[-3000:]
    assert "channel m_exh (/exhaust.mass_flow_kg_s) is stale at step 16" in bridge_err
    if slow_engine:  # (in step, the graph may still be a step behind on a loaded machine)
        assert "waiting for the graph to finish the 16 step(s) published" in bridge_err, bridge_err
    graph_code, graph_err, _ = res["graph"]
    assert graph_code == 1 and "left the ROS graph" in graph_err, graph_err[-3000:]
    rep = analyze_bag(res["bag"])
    assert rep.error is not None and rep.complete_steps == 16, rep.error  # steps 0..15, none made up after
    assert res["report"]["stopped"].startswith("channel m_exh") and res["report"]["steps"]["published"] == 16
    exh = bag_values(res["bag"], "/exhaust")
    assert len(exh) == 16 and all(math.isfinite(m.mass_flow_kg_s) for m in exh)


def test_a_second_publisher_of_the_bench_topics_is_refused(tmp_path, ros_domain_id):
    """Two bridges (as a bridge beside the graph's own exhaust node would be): each sees
    the other's /exhaust publisher before its first step and exits 1 naming the topic."""
    map_path = write_map(tmp_path / "map.yaml", BENCH_MAP)
    procs = Procs(tmp_path, isolated_env(ros_domain_id))
    try:
        ports = []
        for name in ("a", "b"):
            procs.start(name, bridge_args(map_path, tmp_path / f"{name}.json", port=0, follow_graph="false",
                                          time_origin=0.0, settle_s=2.0))
        for name in ("a", "b"):
            text = procs.wait_for(name, "listening on udp 127.0.0.1:", 60)
            ports.append(int(text.split("listening on udp 127.0.0.1:")[1].split()[0]))
        time.sleep(3.0)  # both discovered each other
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            for k in range(20):
                for port in ports:
                    tx.sendto(daq_input.format_datagram(k / 50, bench_values(k / 50)), ("127.0.0.1", port))
        codes = {name: procs.wait(name, 60) for name in ("a", "b")}
    finally:
        procs.close()
    for name, code in codes.items():
        err = procs.text(name)
        assert code == 1, err[-2000:]
        assert "/exhaust has 1 other publisher(s): is the exhaust node of the graph running?" in err, err[-2000:]



MISMATCHED_TEG = r'''
import sys
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.executors import ExternalShutdownException
from teg_msgs.msg import ExhaustState
rclpy.init()
node = rclpy.create_node("teg")
# TRANSIENT_LOCAL asks more than the lossless writer's VOLATILE offers: they never match
node.create_subscription(ExhaustState, "/exhaust", lambda m: None,
                         QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                    durability=DurabilityPolicy.TRANSIENT_LOCAL))
print("subscribed", file=sys.stderr, flush=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
'''

EXHAUST_WRITER = r'''
import sys
import rclpy
from teg_ros.ros.nodes.common import GraphError
from teg_ros.ros.nodes.lossless import LosslessPublisher
rclpy.init()
node = rclpy.create_node("exhaust")
# the contract's /exhaust readers by name (min_subscribers -1), as the bridge's behind a graph
pub = LosslessPublisher(node, "/exhaust", -1, 4.0, 10.0)
try:
    pub.wait_for_subscribers()
except GraphError as exc:
    print(f"error: {exc}", file=sys.stderr, flush=True)
    sys.exit(1)
sys.exit(0)
'''


def test_a_writer_that_cannot_match_names_the_missing_readers_and_why(tmp_path, ros_domain_id):
    """The /exhaust readers of the contract are the TEG node and the recorder: here the
    recorder is not running and the 'teg' reader asks for a durability the writer does not
    offer. The /exhaust writer (the bridge's, the exhaust node's) gives up naming both,
    each with its reason."""
    procs = Procs(tmp_path, isolated_env(ros_domain_id))
    try:
        procs.start("teg", ["-c", MISMATCHED_TEG])
        procs.wait_for("teg", "subscribed", 60)
        procs.start("writer", ["-c", EXHAUST_WRITER])
        code = procs.wait("writer", 60)
    finally:
        procs.close()
    err = procs.text("writer")
    assert code == 1, err[-2000:]
    assert "/exhaust: only 0 of 2 subscribers matched after 4 s" in err, err[-2000:]
    assert "no reader in the domain from recorder (not running, or in another ROS_DOMAIN_ID" in err, err[-2000:]
    assert "1 of the 1 readers in the domain (teg) have not matched this writer (their QoS" in err, err[-2000:]



@pytest.mark.parametrize("cause", ["stale", "no_reader"])
def test_a_live_bridge_that_fails_while_the_daq_still_sends_stops_cleanly(tmp_path, ros_domain_id, cause):
    """On its own (follow_graph false), the bridge ends with an error while the DAQ goes
    on sending: a gap in the stream makes a channel stale (on_stale: stop), or its /exhaust
    finds no reader (min_subscribers 1, startup_timeout_s 3). Exit 1 with the cause named,
    and no traceback from its input thread (which used to wake a node already gone)."""
    map_path = write_map(tmp_path / "map.yaml", BENCH_MAP)
    params = {"min_subscribers": 1, "startup_timeout_s": 3.0} if cause == "no_reader" else {}
    procs = Procs(tmp_path, isolated_env(ros_domain_id))
    try:
        procs.start("bridge", bridge_args(map_path, tmp_path / "b.json", port=0, follow_graph="false", **params))
        text = procs.wait_for("bridge", "listening on udp 127.0.0.1:", 60)
        port = int(text.split("listening on udp 127.0.0.1:")[1].split()[0])
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            start = time.monotonic()  # the DAQ's clock: its seconds are wall seconds
            k = 0
            while procs.procs["bridge"].poll() is None and time.monotonic() < start + 30:
                t = time.monotonic() - start
                tx.sendto(daq_input.format_datagram(t, bench_values(t)), ("127.0.0.1", port))
                k += 1
                time.sleep(2.0 if (k == 50 and cause == "stale") else 0.02)  # the gap: after about 1 s of data
        code = procs.wait("bridge", 60)
    finally:
        procs.close()
    err = procs.text("bridge")
    assert code == 1, err[-2000:]
    if cause == "stale":
        assert "is stale at step" in err and "on_stale is stop" in err, err[-2000:]
    else:
        assert "/exhaust: only 0 of 1 subscribers matched after 3 s" in err, err[-2000:]
    assert "Traceback" not in err, err[-3000:]


def test_the_input_threads_drain_does_not_wait_on_a_socket_with_a_timeout():
    """The drain under the bridge's lock takes what is queued and stops: on a socket with a
    timeout (the input thread's) an empty receive(False) is BlockingIOError at once, not a
    wait for the next datagram (which held the lock for a whole stream)."""
    from teg_ros.ros.nodes.daq import _receiver

    rx = daq_input.open_udp(port=0)
    rx.settimeout(30.0)  # a wait would end in TimeoutError, not BlockingIOError
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        receive = _receiver(rx, 2048)
        tx.sendto(b"time=1.0;A=1\n", rx.getsockname())
        tx.sendto(b"time=1.1;A=2\n", rx.getsockname())
        assert receive(True)[0] == b"time=1.0;A=1\n"
        data, _addr, received_ns = receive(False)
        assert data == b"time=1.1;A=2\n" and received_ns > 0
        with pytest.raises(BlockingIOError):
            receive(False)
    finally:
        tx.close()
        rx.close()
