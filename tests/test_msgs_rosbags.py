"""The bag side of the topic contract works with rosbags alone, from the .msg files.

tests/helpers/bag_roundtrip.py runs in its own process with every ROS Python module
(rclpy, the generated teg_msgs, rosidl, ...) blocked from importing: it registers the
types through teg_ros.ros.msgs.typestore(), writes one message of each teg_msgs type to a
rosbag2 (version 9) MCAP bag, on the topic and QoS of the contract, and reads it back.
The assertions are per type; the bag is also opened with the `mcap` package.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "helpers"))
import msgvalues  # noqa: E402  (tests/helpers: value policy, imports nothing of ROS)

REPO_ROOT = HERE.parent
MSG_DIR = REPO_ROOT / "msg_defs" / "teg_msgs" / "msg"
MSG_NAMES = sorted(p.stem for p in MSG_DIR.glob("*.msg"))


@pytest.fixture(scope="module")
def bag_roundtrip(venv_python, tmp_path_factory):
    bag = tmp_path_factory.mktemp("bag") / "roundtrip"
    proc = subprocess.run(
        [venv_python, str(HERE / "helpers" / "bag_roundtrip.py"), str(bag)],
        capture_output=True, text=True, timeout=120, cwd=str(HERE / "helpers"),
    )
    assert proc.returncode == 0, f"bag_roundtrip.py failed:\n{proc.stdout}\n{proc.stderr}"
    result = json.loads(proc.stdout)
    result["bag"] = bag
    return result


def test_no_ros_python_needed(bag_roundtrip):
    assert bag_roundtrip["ros_modules"] == [], "ROS Python modules loaded on the bag side"
    assert bag_roundtrip["blocked"] == [], (
        f"the bag side tried to import ROS Python modules: {bag_roundtrip['blocked']}")


def test_every_type_written(bag_roundtrip):
    assert sorted(bag_roundtrip["types"]) == MSG_NAMES


@pytest.mark.parametrize("name", MSG_NAMES)
def test_roundtrip_through_bag(name, bag_roundtrip):
    entry = bag_roundtrip["types"][name]
    assert len(entry.get("received", [])) == 1, f"{name}: read back {entry.get('received')}"
    assert entry["read_topic"] == entry["topic"]
    sent = msgvalues.flatten(entry["sent"])
    dflt = msgvalues.flatten(entry["defaults"])
    got = msgvalues.flatten(entry["received"][0])
    assert sent.keys() == dflt.keys() == got.keys()
    still_default = [k for k in sent if sent[k] == dflt[k]]
    assert not still_default, f"{name}: fields left at their default: {still_default}"
    wrong = {k: (sent[k], got[k]) for k in sent if got[k] != sent[k]}
    assert not wrong, f"{name}: fields changed through the bag (written, read): {wrong}"
    assert all(type(got[k]) is type(sent[k]) for k in sent)
    # the connection carries the definition and hash of the typestore, and the contract's QoS
    assert entry["digest_ok"] and entry["msgdef_ok"]
    expected_qos = {"lossless": ["RELIABLE", "VOLATILE", "KEEP_ALL", 0],
                    "latched": ["RELIABLE", "TRANSIENT_LOCAL", "KEEP_LAST", 1]}[entry["qos"]]
    assert entry["read_qos"] == [expected_qos]


def test_bag_layout_and_mcap(bag_roundtrip):
    from mcap.reader import make_reader

    bag = bag_roundtrip["bag"]
    assert (bag / "metadata.yaml").is_file()
    files = list(bag.glob("*.mcap"))
    assert len(files) == 1, files
    with files[0].open("rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == len(MSG_NAMES)
        schemas = {s.name: s.encoding for s in summary.schemas.values()}
        assert schemas == {f"teg_msgs/msg/{n}": "ros2msg" for n in MSG_NAMES}
        topics = {c.topic for c in summary.channels.values()}
        assert topics == {e["topic"] for e in bag_roundtrip["types"].values()}
        assert sum(1 for _ in reader.iter_messages()) == len(MSG_NAMES)


# --- the registry itself (rosbags only, in the test process) -------------------------------

def test_typestore_is_cached_and_complete():
    from teg_ros.ros import msgs

    store = msgs.typestore()
    assert msgs.typestore() is store
    for name in MSG_NAMES:
        assert f"teg_msgs/msg/{name}" in store.types
    assert "rosgraph_msgs/msg/Clock" in store.types  # the Jazzy store underneath


def test_msg_dir_is_the_checkout_copy():
    from teg_ros.ros import msgs

    assert msgs.msg_dir() == MSG_DIR
    assert msgs.msg_types() == [f"teg_msgs/msg/{n}" for n in MSG_NAMES]


@pytest.mark.parametrize("name", MSG_NAMES)
def test_type_hash_matches_rosidl(name):
    """RIHS01 of the bag side == the hash rosidl generated for the rclpy side (so a bag
    written by rosbags is accepted by ros2 bag / rclpy readers, and vice versa)."""
    from teg_ros.ros import msgs

    generated = Path(sys.prefix) / "share" / "teg_msgs" / "msg" / f"{name}.json"
    assert generated.is_file(), f"{generated} missing: run `make setup` (builds teg_msgs)"
    hashes = json.loads(generated.read_text())["type_hashes"]
    rosidl = next(h["hash_string"] for h in hashes if h["type_name"] == f"teg_msgs/msg/{name}")
    assert msgs.typestore().hash_rihs01(f"teg_msgs/msg/{name}") == rosidl, (
        f"{name}: rosbags and rosidl disagree on the type hash; is the venv's teg_msgs "
        "stale? (`make setup` rebuilds it)")


def test_contract_covers_every_type():
    """Every teg_msgs type has a topic in teg_ros.ros.msgs.TOPICS, and every topic's type exists."""
    from teg_ros.ros import msgs

    store = msgs.typestore()
    used = {s.msg_type for s in msgs.TOPICS}
    assert {f"teg_msgs/msg/{n}" for n in MSG_NAMES} <= used
    for spec in msgs.TOPICS:
        assert spec.msg_type in store.types, spec
        assert spec.qos in (msgs.QOS_LOSSLESS, msgs.QOS_LATCHED), spec
        assert spec.publisher in msgs.NODES and set(spec.subscribers) <= set(msgs.NODES), spec
        assert "recorder" in spec.subscribers, spec
    assert len({s.topic for s in msgs.TOPICS}) == len(msgs.TOPICS)
    assert msgs.topic_spec("/run_info").qos == msgs.QOS_LATCHED
    assert "player" in msgs.topic_spec("/fuel").subscribers


def test_docs_topics_md_in_sync(capsys):
    from teg_ros.ros import msgs

    rc = msgs.main(["--check-docs", str(REPO_ROOT / "docs" / "topics.md")])
    assert rc == 0, capsys.readouterr().err


def test_the_contract_names_every_reader_of_the_step_nodes():
    """Each step node's INPUTS are the topics whose contract lists it as a subscriber, and
    its OUTPUTS those it publishes: a writer waits for the readers the contract names before
    its first message (nodes.lossless.LosslessPublisher), so a node that reads a topic the
    contract does not give it can miss the first steps (the exhaust's /coolant did: a graph
    stuck at step 0 now and then, its /coolant buffer holding steps 1-2047)."""
    import importlib

    from teg_ros.ros import msgs

    for name in ("engine", "exhaust", "coolant", "teg", "electrical", "fuel"):
        module = importlib.import_module(f"teg_ros.ros.nodes.{name}")
        cls = next(v for v in vars(module).values() if isinstance(v, type) and getattr(v, "INPUTS", None)
                   and v.__module__ == module.__name__)
        reads = {s.topic for s in msgs.TOPICS if name in s.subscribers and s.topic not in ("/clock",)}
        writes = {s.topic for s in msgs.TOPICS if s.publisher == name}
        assert set(cls.INPUTS) == reads, f"{name}: reads {sorted(cls.INPUTS)}, the contract gives it {sorted(reads)}"
        assert set(cls.OUTPUTS) == writes, f"{name}: writes {sorted(cls.OUTPUTS)}, the contract {sorted(writes)}"
