"""The live view (teg_ros.ros.live): a real graph run served over the Foxglove WebSocket protocol
to a real client on loopback, and the shipped Foxglove layout checked against the contract.

The client (tests/helpers/foxglove_client.py) speaks the protocol as the Foxglove app does:
subprotocol foxglove.sdk.v1, serverInfo and advertise, a subscribe to every channel, binary
messageData frames. Its /fuel payloads are decoded (rosbags' typestore of the project's
.msg files) and compared byte for byte with the bag's; the run's result stays the in-process one.
"""

from __future__ import annotations

import json
import re
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from teg_ros.errors import InputError
from teg_ros.model import simulate
from teg_ros.ros import live, msgs
from teg_ros.ros.replay import header_of, read_raw
from teg_ros.ros.ros_env import isolated_env

from test_graph import RUN_TIMEOUT_S, REPO, cycle_csv, kill_tree, run_teg_ros, teg_ros_cmd

HELPERS = Path(__file__).resolve().parent / "helpers"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# -- the address ----------------------------------------------------------------------------

@pytest.mark.parametrize("text, expected", [("8765", ("127.0.0.1", 8765)), ("127.0.0.1:9001", ("127.0.0.1", 9001)),
                                            ("0.0.0.0:0", ("0.0.0.0", 0)), ("[::1]:8765", ("::1", 8765))])
def test_address_is_host_and_port_loopback_by_default(text, expected):
    assert live.parse_address(text) == expected


@pytest.mark.parametrize("text", ["", "localhost:", "127.0.0.1:http", "70000", "a:b:c"])
def test_a_bad_address_names_the_input_and_the_form(text):
    with pytest.raises(InputError, match=r"--live .*\[HOST:\]PORT.*e\.g\. 127\.0\.0\.1:8765"):
        live.parse_address(text)


def test_a_port_in_use_is_refused_before_the_run(tmp_path, short_cycle):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        res = subprocess.run(teg_ros_cmd("graph", "--cycle", str(short_cycle), "--bag", str(tmp_path / "bag"),
                                         "--live", f"127.0.0.1:{port}"),
                             cwd=str(REPO), capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and f"--live 127.0.0.1:{port}" in lines[0] and "cannot be served" in lines[0], res.stderr
    assert not (tmp_path / "bag").exists()


def test_the_launcher_starts_a_run_only_once_its_viewer_serves(tmp_path, ros_domain_id):
    """LiveChild.wait_serving returns once the viewer's server takes connections (the graph
    starts its nodes after it: a short replay was once over before a client could subscribe),
    and names the viewer's error when it cannot serve."""
    env = isolated_env(ros_domain_id)
    port = free_port()
    first = live.LiveChild(f"127.0.0.1:{port}", env, tmp_path / "first")
    second = live.LiveChild(f"127.0.0.1:{port}", env, tmp_path / "second")
    (tmp_path / "first").mkdir()
    (tmp_path / "second").mkdir()
    try:
        first.start()
        assert first.wait_serving(RUN_TIMEOUT_S) is None, first.log_text()
        with socket.create_connection(("127.0.0.1", port), timeout=1.0):
            pass  # the server listens as soon as the wait returns
        second.start()  # the same port: its server cannot bind
        why = second.wait_serving(RUN_TIMEOUT_S)
        assert why is not None and f"live 127.0.0.1:{port}" in why and "cannot be served" in why, why
    finally:
        for child in (first, second):
            child.stop()


# -- a run served live ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def short_cycle(tmp_path_factory) -> Path:
    return cycle_csv(tmp_path_factory.mktemp("cycle") / "hotshort.csv", 25, "hot")


@pytest.fixture(scope="module")
def live_run(ros_domain_lease, tmp_path_factory, short_cycle):
    """The short cycle run by the launcher with --live, a Foxglove client connected from
    before its first step to the end (the live view closes the connection when the run ends)."""
    env = isolated_env(ros_domain_lease())
    work = tmp_path_factory.mktemp("live")
    port = free_port()
    client_out = work / "client.json"
    client = subprocess.Popen([sys.executable, str(HELPERS / "foxglove_client.py"), f"ws://127.0.0.1:{port}",
                               str(client_out), "--connect-timeout", str(RUN_TIMEOUT_S), "--keep", "/fuel"],
                              stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        res = run_teg_ros(["graph", "--cycle", str(short_cycle), "--scenario", "S1", "--bag", str(work / "bag"),
                           "--json", "--no-progress", "--live", f"127.0.0.1:{port}"], env)
        _, client_err = client.communicate(timeout=30)
    except BaseException:
        kill_tree(client)
        raise
    assert client.returncode == 0, client_err
    return {"res": res, "bag": work / "bag", "port": port, "client": json.loads(client_out.read_text())}


def test_the_run_served_live_is_exact(live_run, short_cycle):
    res = live_run["res"]
    assert res.returncode == 0, res.stderr[-4000:]
    assert json.loads(res.stdout) == simulate.simulate(str(short_cycle), "S1").summary()


def test_the_client_gets_server_info_and_every_topic_with_its_bag_schema(live_run):
    got = live_run["client"]
    assert got["subprotocol"] == "foxglove.sdk.v1"
    assert got["server_info"]["op"] == "serverInfo" and got["server_info"]["name"] == "teg_ros"
    channels = {c["topic"]: c for c in got["channels"]}
    assert set(channels) == {t for t, _ in live.served_topics()} == {s.topic for s in msgs.TOPICS} | {"/diagnostics"}
    bag_schemas = {}
    from teg_ros.io.bag_series import mcap_messages
    from teg_ros.ros.replay import mcap_path

    for topic, msgtype, _data, schema in mcap_messages(mcap_path(live_run["bag"])):
        bag_schemas.setdefault(topic, (msgtype, schema))
    for topic, msg_type in live.served_topics():
        c = channels[topic]
        assert (c["encoding"], c["schemaEncoding"], c["schemaName"]) == ("cdr", "ros2msg", msg_type), c
        assert c["schema"] == live.ros2msg_schema(msg_type).decode()
        if topic in bag_schemas:  # the recorder's MCAP: the same type and schema text
            assert bag_schemas[topic][0] == msg_type
            assert bag_schemas[topic][1].decode() == c["schema"], topic


def test_fuel_frames_decode_in_step_order_and_equal_the_bag(live_run):
    got = live_run["client"]
    frames = [bytes.fromhex(h) for h in got["kept"]["/fuel"]]
    assert frames, got["counts"]
    store = msgs.typestore()
    steps = [int(store.deserialize_cdr(raw, "teg_msgs/msg/FuelAccount").step) for raw in frames]
    assert steps == sorted(set(steps)), steps[:50]  # strictly increasing
    recorded = {header_of(raw)[2]: raw for raw in read_raw(live_run["bag"], ("/fuel",)).raw["/fuel"]}
    for step, raw in zip(steps, frames):
        assert raw == recorded[step], step  # the recorded CDR bytes, unchanged


def test_the_launcher_reports_what_the_viewer_dropped(live_run):
    err = live_run["res"].stderr
    m = re.search(r"live view ws://127\.0\.0\.1:(\d+): forwarded (\d+) messages; dropped for the viewer only "
                  r"\(not the run\): (\d+) messages of (\d+) steps per topic \((.*)\)", err)
    assert m, err[-3000:]
    assert int(m.group(1)) == live_run["port"]
    n_steps = int(m.group(4))
    per_topic = dict(item.rsplit(" ", 1) for item in m.group(5).split(", "))
    assert set(per_topic) == {s.topic for s in msgs.TOPICS} - {"/run_info"}
    assert int(m.group(3)) == sum(int(v) for v in per_topic.values())
    # every /fuel step is either forwarded or counted as dropped; the client got what was forwarded
    got = live_run["client"]["counts"].get("/fuel", 0)
    assert 0 < got <= n_steps - int(per_topic["/fuel"])


def test_at_real_time_the_viewer_gets_every_step_from_the_first(ros_domain_id, tmp_path):
    """--realtime at 10 Hz: the launcher starts the nodes once the viewer's readers exist,
    and nothing overflows its queue: the client gets every /fuel step, 0 to the last, and
    the launcher reports 0 dropped."""
    cycle = tmp_path / "three.csv"
    cycle.write_text("# initial_state: cold\ntime_s,speed_km_h\n0,0\n1,8\n2,20\n3,20\n")
    port = free_port()
    client_out = tmp_path / "client.json"
    client = subprocess.Popen([sys.executable, str(HELPERS / "foxglove_client.py"), f"ws://127.0.0.1:{port}",
                               str(client_out), "--connect-timeout", str(RUN_TIMEOUT_S), "--keep", "/fuel"],
                              stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        res = run_teg_ros(["graph", "--cycle", str(cycle), "--bag", str(tmp_path / "bag"), "--json", "--no-progress",
                           "--realtime", "--live", f"127.0.0.1:{port}"], isolated_env(ros_domain_id))
        _, client_err = client.communicate(timeout=30)
    except BaseException:
        kill_tree(client)
        raise
    assert res.returncode == 0, res.stderr[-4000:]
    assert json.loads(res.stdout) == simulate.simulate(str(cycle), "S1").summary()
    n = simulate.simulate(str(cycle), "S1").run.n_steps
    got = json.loads(client_out.read_text())
    store = msgs.typestore()
    steps = [int(store.deserialize_cdr(bytes.fromhex(h), "teg_msgs/msg/FuelAccount").step) for h in got["kept"]["/fuel"]]
    assert steps == list(range(n)), (steps, res.stderr[-2000:])
    assert f"dropped for the viewer only (not the run): 0 messages of {n} steps" in res.stderr, res.stderr[-2000:]


def test_a_replay_is_served_live_and_stays_exact(live_run, ros_domain_id, tmp_path, short_cycle):
    """teg-ros replay --live: the replayed run's /fuel reaches a client subscribed to /fuel
    alone (and nothing else does); the result is the recorded run's (the replayed /coolant
    is what the live coolant node would compute)."""
    port = free_port()
    client_out = tmp_path / "client.json"
    client = subprocess.Popen([sys.executable, str(HELPERS / "foxglove_client.py"), f"ws://127.0.0.1:{port}",
                               str(client_out), "--connect-timeout", str(RUN_TIMEOUT_S), "--keep", "/fuel",
                               "--topics", "/fuel"],
                              stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        res = run_teg_ros(["replay", str(live_run["bag"]), "--topics", "/coolant", "--cycle", str(short_cycle),
                           "--bag", str(tmp_path / "out"), "--json", "--no-progress", "--live", f"127.0.0.1:{port}"],
                          isolated_env(ros_domain_id))
        client.communicate(timeout=30)
    except BaseException:
        kill_tree(client)
        raise
    assert res.returncode == 0, res.stderr[-4000:]
    assert json.loads(res.stdout) == json.loads(live_run["res"].stdout)
    got = json.loads(client_out.read_text())
    assert set(got["counts"]) == {"/fuel"}
    frames = got["kept"]["/fuel"]
    steps = [header_of(bytes.fromhex(h))[2] for h in frames]
    assert steps and steps == sorted(set(steps))
    assert f"live view ws://127.0.0.1:{port}: forwarded" in res.stderr


def test_the_bag_tail_reads_a_growing_bag_as_it_is_written(live_run, tmp_path):
    """BagTail on a copy of the run's MCAP written piece by piece, cut anywhere (inside
    records, inside chunks): after each piece it gives the messages completed so far, in
    the end every message of the bag once, in file order."""
    import random

    from teg_ros.io.bag_series import mcap_messages
    from teg_ros.ros.replay import mcap_path

    src = mcap_path(live_run["bag"])
    data = src.read_bytes()
    expected = [(topic, bytes(raw)) for topic, _t, raw, _s in mcap_messages(src)]
    (tmp_path / "grow").mkdir()
    dst = tmp_path / "grow" / src.name
    tail = live.BagTail(tmp_path / "grow")
    assert tail.poll() == {}  # no file yet
    rng = random.Random(7)
    cuts = sorted(rng.sample(range(1, len(data)), 40)) + [len(data)]
    got: list[tuple[str, bytes]] = []
    with open(dst, "wb") as f:
        done = 0
        for cut in cuts:
            f.write(data[done:cut])
            f.flush()
            done = cut
            for topic, raws in tail.poll().items():
                got += [(topic, bytes(r)) for r in raws]
    tail.close()
    assert tail.ended and tail.error is None
    assert sorted(got) == sorted(expected) and len(got) == len(expected)
    for topic in {t for t, _ in expected}:  # per topic in file order
        assert [r for t, r in got if t == topic] == [r for t, r in expected if t == topic]


def test_the_bag_tail_follows_the_recorders_writer_as_it_writes(tmp_path):
    """BagTail on a bag while teg_ros.ros.bag_writer writes it: the writer streams each
    chunk's records into the file behind a header it completes when the chunk is done, so
    the tail, polled between writes, must wait for the finished header and read the chunk
    again. Every message arrives once, in order, each chunk as it is closed."""
    from teg_ros.ros.bag_writer import BagWriter

    writer = BagWriter(tmp_path / "bag", chunk_bytes=16 * 1024)
    channel = writer.add_topic("/fuel", msgs.topic_spec("/fuel").msg_type, msgs.topic_spec("/fuel").qos)
    tail = live.BagTail(tmp_path / "bag")
    sent, got = [], []
    for k in range(3000):
        raw = b"\x00\x01\x00\x00" + k.to_bytes(8, "little") * 24
        writer.write(channel, 1_000_000 * k, raw)
        sent.append(raw)
        if k % 37 == 0:
            got += [bytes(r) for r in tail.poll().get("/fuel", [])]
        if k == 1500:
            writer.flush()  # the recorder's chunk_s: what is written so far reaches the tail
            got += [bytes(r) for r in tail.poll().get("/fuel", [])]
            assert got == sent[:len(got)] and len(got) == 1501
    writer.close()
    got += [bytes(r) for r in tail.poll().get("/fuel", [])]
    tail.close()
    assert tail.ended and tail.error is None
    assert got == sent


# -- the layout ----------------------------------------------------------------------------------

def layout_paths(layout: dict) -> list[tuple[str, str]]:
    """(panel id, message path) of every topic or message path a panel of the layout names."""
    out = []
    for panel, config in layout["configById"].items():
        for key in ("topicPath", "path", "topicToRender", "topic"):
            if isinstance(config.get(key), str) and config[key]:
                out.append((panel, config[key]))
        for series in config.get("paths", []):
            out.append((panel, series["value"]))
    return out


def field_exists(msg_type: str, fields: list[str]) -> bool:
    """Whether ``msg_type`` has the field path ``fields`` (nested messages, sequences of them)."""
    store = msgs.typestore()
    current: str | None = msg_type
    for name in fields:
        if current is None:  # a base type has no fields
            return False
        known = dict(store.fielddefs[current][1])
        if name not in known:
            return False
        kind, detail = known[name]
        if kind.name == "NAME":
            current = detail
        elif kind.name in ("SEQUENCE", "ARRAY") and detail[0][0].name == "NAME":
            current = detail[0][1]
        else:
            current = None
    return True


def test_the_layout_names_only_topics_and_fields_of_the_contract():
    layout = json.loads(live.LAYOUT.read_text())
    served = dict(live.served_topics())
    paths = layout_paths(layout)
    assert len(paths) >= 8
    panels_in_tree = set(re.findall(r'"([A-Za-z0-9]+![A-Za-z0-9_-]+)"', json.dumps(layout["layout"])))
    assert panels_in_tree == set(layout["configById"])  # every configured panel is shown, none unconfigured
    for panel, path in paths:
        topic, _, rest = path.partition(".")
        assert topic in served, f"{panel}: {path}: {topic} is not a served topic"
        fields = [f.split("[")[0].split("{")[0] for f in rest.split(".")] if rest else []
        assert field_exists(served[topic], fields), f"{panel}: {path}: no such field of {served[topic]}"


def test_the_layout_shows_what_a_bench_engineer_watches():
    named = {path for _, path in layout_paths(json.loads(live.LAYOUT.read_text()))}
    for path in ("/cycle.speed_m_s", "/engine.gear", "/teg.power_out_w", "/electrical.power_mod_w",
                 "/teg.hot_side_temp_mean_k", "/teg.cold_side_temp_mean_k", "/exhaust.teg_inlet_temp_k",
                 "/fuel.fuel_saving_pct", "/diagnostics"):
        assert path in named, path


def test_field_check_tells_a_wrong_field():
    assert field_exists("teg_msgs/msg/FuelAccount", ["fuel_saving_pct"])
    assert field_exists("teg_msgs/msg/FuelAccount", ["header", "stamp", "sec"])
    assert not field_exists("teg_msgs/msg/FuelAccount", ["fuel_saving"])
    assert not field_exists("teg_msgs/msg/FuelAccount", ["fuel_saving_pct", "x"])
    assert field_exists("diagnostic_msgs/msg/DiagnosticArray", ["status", "values", "value"])


# -- the DAQ bridge's live view ------------------------------------------------------------------

def test_the_daq_bridge_serves_its_channel_states_live(tmp_path, ros_domain_id):
    """teg-ros-daq -p live:=...: its /diagnostics (a status per channel) reach a Foxglove
    client and decode; the bridge stops its live view with itself and reports its counts."""
    import yaml

    from test_daq_node import BENCH_MAP

    env = isolated_env(ros_domain_id)
    map_path = tmp_path / "bench.yaml"
    map_path.write_text(yaml.safe_dump(BENCH_MAP))
    port = free_port()
    client_out = tmp_path / "client.json"
    bridge = subprocess.Popen([sys.executable, "-m", "teg_ros.ros.nodes.daq", "--ros-args", "-p", f"map:={map_path}",
                               "-p", "follow_graph:=false", "-p", "port:=0", "-p", "diagnostics_period_s:=0.2",
                               "-p", f"report:={tmp_path / 'report.json'}", "-p", f"live:=127.0.0.1:{port}"],
                              env=env, cwd=str(REPO), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    try:
        client = subprocess.run([sys.executable, str(HELPERS / "foxglove_client.py"), f"ws://127.0.0.1:{port}",
                                 str(client_out), "--connect-timeout", "60", "--duration", "6",
                                 "--topics", "/diagnostics", "--keep", "/diagnostics"],
                                capture_output=True, text=True, timeout=120)
        bridge.send_signal(2)
        _, err = bridge.communicate(timeout=30)
    except BaseException:
        kill_tree(bridge)
        raise
    assert client.returncode == 0, client.stderr
    got = json.loads(client_out.read_text())
    frames = [bytes.fromhex(h) for h in got["kept"]["/diagnostics"]]
    assert len(frames) >= 2, (got["counts"], err[-2000:])  # every 0.2 s once discovery has matched
    store = msgs.typestore()
    names = {st.name for st in store.deserialize_cdr(frames[-1], "diagnostic_msgs/msg/DiagnosticArray").status}
    assert {f"teg_ros daq: channel {c}" for c in BENCH_MAP["channels"]} <= names, names
    assert re.search(r"teg-ros-daq: live view ws://127\.0\.0\.1:%d: forwarded \d+ messages" % port, err), err[-2000:]
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["live_view"]["topics"]["/diagnostics"]["forwarded"] >= len(frames)
