"""Every teg_msgs type crosses Fast DDS between two OS processes with every field intact.

One publisher process and one subscriber process (tests/helpers/dds_pub.py, dds_sub.py;
real rclpy nodes over rmw_fastrtps_cpp, isolated by domain id and LOCALHOST discovery)
carry one message of each type found in msg_defs/teg_msgs/msg, on its topic of the contract
(teg_ros.ros.msgs.TOPICS) with that topic's QoS; /run_info is joined late, so its latched QoS
is tested too. The assertions are per type.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from teg_ros.ros.ros_env import isolated_env

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "helpers"))
import msgvalues  # noqa: E402  (tests/helpers: value policy, imports nothing of ROS)

REPO_ROOT = HERE.parent
MSG_NAMES = sorted(p.stem for p in (REPO_ROOT / "msg_defs" / "teg_msgs" / "msg").glob("*.msg"))
TIMEOUT_S = 30.0


def _events(text: str) -> list[dict]:
    out = []
    for line in text.splitlines():
        line = line.strip()
        if line.startswith("{"):
            out.append(json.loads(line))
    return out


@pytest.fixture(scope="module")
def dds_exchange(ros_domain_lease, ros_processes, tmp_path_factory):
    """Run the publisher/subscriber pair once; the logs and what each side saw."""
    env = isolated_env(ros_domain_lease())
    types = ",".join(MSG_NAMES)
    log_dir = tmp_path_factory.mktemp("dds")
    with ros_processes(log_dir) as procs:
        procs.start("sub", "dds_sub.py", "--types", types, "--timeout", str(TIMEOUT_S - 5), env=env)
        procs.start("pub", "dds_pub.py", "--types", types, "--timeout", str(TIMEOUT_S - 5), env=env)
        codes = procs.wait(TIMEOUT_S)
        result = {
            "codes": codes,
            "domain_id": env["ROS_DOMAIN_ID"],
            "logs": {n: (procs.output(n), procs.errors(n)) for n in ("pub", "sub")},
        }
    pub_events = _events(result["logs"]["pub"][0])
    sub_events = _events(result["logs"]["sub"][0])
    result["sent"] = {e["type"]: e for e in pub_events if e["event"] == "sent"}
    result["received"] = {}
    for e in sub_events:
        if e["event"] == "received":
            result["received"].setdefault(e["type"], []).append(e)
    return result


def _diagnostics(result: dict) -> str:
    parts = [f"exit codes {result['codes']} (None: killed at the {TIMEOUT_S:.0f} s timeout), "
             f"ROS_DOMAIN_ID={result['domain_id']}"]
    for name, (out, err) in result["logs"].items():
        tail = "\n".join(out.splitlines()[-3:])
        parts.append(f"--- {name} stdout (tail):\n{tail}\n--- {name} stderr:\n{err[-3000:]}")
    return "\n".join(parts)


def test_types_discovered():
    assert MSG_NAMES, "no .msg files found in msg_defs/teg_msgs/msg"


def test_processes_exit_cleanly(dds_exchange):
    assert dds_exchange["codes"] == {"sub": 0, "pub": 0}, _diagnostics(dds_exchange)


@pytest.mark.parametrize("name", MSG_NAMES)
def test_roundtrip_over_dds(name, dds_exchange):
    sent = dds_exchange["sent"].get(name)
    assert sent is not None, f"the publisher did not send {name}\n{_diagnostics(dds_exchange)}"
    got = dds_exchange["received"].get(name, [])
    assert len(got) == 1, (
        f"{name} on {sent['topic']} ({sent['qos']}): received {len(got)} copies, expected "
        f"exactly 1\n{_diagnostics(dds_exchange)}"
    )
    assert got[0]["topic"] == sent["topic"]

    # the rclpy type of the venv has the fields of the .msg file (else the venv is stale)
    from teg_ros.ros import msgs

    msg_fields = [f for f, _ in msgs.typestore().fielddefs[f"teg_msgs/msg/{name}"][1]]
    assert list(sent["fields"]) == msg_fields, (
        f"{name}: the venv's teg_msgs.msg.{name} has fields {list(sent['fields'])}, the .msg "
        f"file {msg_fields}: run `make setup` to rebuild teg_msgs")

    sent_flat = msgvalues.flatten(sent["fields"])
    default_flat = msgvalues.flatten(sent["defaults"])
    recv_flat = msgvalues.flatten(got[0]["fields"])

    # the publisher really filled every field with a non-default value
    assert sent_flat.keys() == default_flat.keys()
    still_default = [k for k in sent_flat if sent_flat[k] == default_flat[k]]
    assert not still_default, f"{name}: fields left at their default: {still_default}"
    assert "header.stamp.sec" in sent_flat and "header.frame_id" in sent_flat

    assert recv_flat.keys() == sent_flat.keys(), f"{name}: field sets differ"
    wrong = {k: (sent_flat[k], recv_flat[k]) for k in sent_flat if recv_flat[k] != sent_flat[k]}
    assert not wrong, f"{name}: fields changed in transit (sent, received): {wrong}"
    # exact equality includes the type: no int turned float or bool turned int
    assert all(type(recv_flat[k]) is type(sent_flat[k]) for k in sent_flat)


def test_isolated_env_and_domain_lease():
    from teg_ros.ros.ros_env import FASTDDS_PROFILE, DomainLease, free_domain_id

    env = isolated_env(42, base={"ROS_LOCALHOST_ONLY": "1", "PATH": "/bin"})
    assert env == {"PATH": "/bin", "ROS_DOMAIN_ID": "42",
                   "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                   "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
                   "FASTRTPS_DEFAULT_PROFILES_FILE": str(FASTDDS_PROFILE),
                   "RMW_FASTRTPS_PUBLICATION_MODE": "AUTO"}  # the profile's mode (asynchronous)
    # a user's own publication mode, and a user's own profile, are left as they are
    mine = isolated_env(42, base={"RMW_FASTRTPS_PUBLICATION_MODE": "SYNCHRONOUS"})
    assert mine["RMW_FASTRTPS_PUBLICATION_MODE"] == "SYNCHRONOUS"
    theirs = isolated_env(42, base={"FASTRTPS_DEFAULT_PROFILES_FILE": "/elsewhere/profile.xml"})
    assert theirs["FASTRTPS_DEFAULT_PROFILES_FILE"] == "/elsewhere/profile.xml"
    assert "RMW_FASTRTPS_PUBLICATION_MODE" not in theirs
    with pytest.raises(ValueError):
        isolated_env(233)
    assert isolated_env(232)["ROS_DOMAIN_ID"] == "232"  # a user's own id may be any ROS 2 allows
    assert all(1 <= free_domain_id() <= 101 for _ in range(50))
    with DomainLease(101) as a, DomainLease(101) as b:
        # a held id is skipped, wrapping within 1..101 (ids held by concurrent tests too)
        assert a == 101 and 1 <= b < 101
    with DomainLease(101) as c:
        assert c == 101  # released on exit


def test_the_leased_domains_ports_lie_below_the_ephemeral_ports():
    """A leased domain's DDS ports (the RTPS port formula: 7400 + 250 id + 10/11 + 2 per
    participant; the user ports 7400 + 250 id + 0/1) stay below this machine's ephemeral
    range, so no socket bound to port 0 (the DAQ bridge's, the tests') gets one, for up to
    50 participants per domain."""
    from teg_ros.ros.ros_env import DOMAIN_ID_MAX

    low = int(Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[0])
    assert 7400 + 250 * DOMAIN_ID_MAX + 11 + 2 * 50 < low, (DOMAIN_ID_MAX, low)
