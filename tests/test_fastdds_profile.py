"""Every teg_ros process loads config/fastdds.xml: its shared-memory ports are the larger ones.

A window of 2048 steps in flight overflowed Fast DDS's default shared-memory port (512
descriptors) under load (docs/graph.md, Speed). The profile raises it to 8192. What is
checked is what Fast DDS made: the size of the node's port files in /dev/shm, whose
header and ring of descriptors grow with the port's capacity. The node is a real one
(the engine), started as `ros2 run` would start it, once with a user's own profile file
(the defaults) and once with no profile variable at all (teg_ros sets its own).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from teg_ros.graph import clean_stale_shm
from teg_ros.ros_env import FASTDDS_PROFILE, FASTDDS_PROFILES_ENV, isolated_env, use_fastdds_profile

from procs import interrupt

SHM = Path("/dev/shm")
VENV = Path(sys.prefix)
NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}

pytestmark = pytest.mark.skipif(not SHM.is_dir(), reason="no /dev/shm: Fast DDS uses no shared memory here")


def _domain_ports(domain_id: int) -> dict[int, int]:
    """Size of every listening Fast DDS port of ``domain_id`` (RTPS port numbers 7400 + 250 d +
    10..249; listening: its lock file ``_el`` is there)."""
    base = 7400 + 250 * domain_id
    sizes = {}
    for path in SHM.glob("fastrtps_port*"):
        digits = path.name[len("fastrtps_port"):]
        if digits.isdigit() and base + 10 <= int(digits) < base + 250 and path.with_name(path.name + "_el").exists():
            try:
                sizes[int(digits)] = path.stat().st_size
            except FileNotFoundError:  # its last user just left
                pass
    return sizes


def _engine_port_sizes(domain_id: int, env: dict[str, str], tmp_path: Path) -> dict[int, int]:
    exe = VENV / "lib" / "teg_ros" / "engine"
    assert exe.is_file(), f"{exe} (run `make setup`)"
    log = (tmp_path / f"engine_{len(list(tmp_path.iterdir()))}.log").open("wb")
    proc = subprocess.Popen([str(exe)], env=env, stdin=subprocess.DEVNULL, stdout=log, stderr=log)
    try:
        deadline = time.monotonic() + 30
        sizes: dict[int, int] = {}
        while time.monotonic() < deadline and proc.poll() is None:
            sizes = _domain_ports(domain_id)
            if sizes:  # its user-data port (discovery runs over UDP under LOCALHOST)
                break
            time.sleep(0.05)
        assert proc.poll() is None, (tmp_path / log.name).read_text()
        assert sizes, f"no port files of domain {domain_id} in {SHM} after 30 s"
        return sizes
    finally:
        interrupt(proc)
        log.close()


def test_a_node_started_by_hand_gets_the_larger_shared_memory_ports(ros_domain_lease, tmp_path):
    clean_stale_shm()  # a port file left by a kill -9'd process would keep its old size
    plain_domain, our_domain = ros_domain_lease(), ros_domain_lease()  # port files outlive their node
    default_profile = tmp_path / "defaults.xml"  # a user's own profile that changes nothing
    default_profile.write_text(f'<?xml version="1.0" encoding="UTF-8" ?>\n<dds xmlns="{NS["f"]}"><profiles>'
                               '<participant profile_name="plain"><rtps/></participant></profiles></dds>\n')
    env = isolated_env(plain_domain)
    env[FASTDDS_PROFILES_ENV] = str(default_profile)
    plain = _engine_port_sizes(plain_domain, env, tmp_path)

    env = isolated_env(our_domain)
    del env[FASTDDS_PROFILES_ENV]  # as from a shell: the node itself sets config/fastdds.xml
    ours = _engine_port_sizes(our_domain, env, tmp_path)
    # 512 descriptors -> 8192: the ring of ~20-byte cells grows by ~150 kB per port
    assert min(ours.values()) > max(plain.values()) + 100_000, (plain, ours)


def test_isolated_env_names_the_profile_and_keeps_a_users_own(tmp_path):
    env = isolated_env(5, base={})
    assert env[FASTDDS_PROFILES_ENV] == str(FASTDDS_PROFILE)
    own = tmp_path / "mine.xml"
    assert isolated_env(5, base={FASTDDS_PROFILES_ENV: str(own)})[FASTDDS_PROFILES_ENV] == str(own)
    given = {FASTDDS_PROFILES_ENV: " "}  # blank is not a file name: ours is used
    assert use_fastdds_profile(given) == str(FASTDDS_PROFILE)


def test_the_profile_sets_what_docs_graph_md_relies_on():
    root = ET.parse(FASTDDS_PROFILE).getroot()
    shm = [t for t in root.iterfind(".//f:transport_descriptor", NS) if t.findtext("f:type", namespaces=NS) == "SHM"]
    assert len(shm) == 1
    assert int(shm[0].findtext("f:port_queue_capacity", namespaces=NS)) >= 2 * 2 * 2048  # the player's burst, twice
    participant = root.find(".//f:participant[@is_default_profile='true']", NS)
    used = [t.text for t in participant.iterfind(".//f:userTransports/f:transport_id", NS)]
    assert shm[0].findtext("f:transport_id", namespaces=NS) in used
    assert any(t.findtext("f:type", namespaces=NS) == "UDPv4" and t.findtext("f:transport_id", namespaces=NS) in used
               for t in root.iterfind(".//f:transport_descriptor", NS))  # discovery and by-hand nodes need UDP too


def test_orphan_port_files_go_and_listened_or_young_ones_stay(tmp_path):
    from teg_ros.graph import remove_orphan_ports

    old = time.time() - 120
    for name in ("fastrtps_port7411", "fastrtps_port7413", "fastrtps_port7413_el", "fastrtps_port7415",
                 "sem.fastrtps_port7411_mutex", "fastrtps_0123456789abcdef"):
        (tmp_path / name).write_bytes(b"x")
        os.utime(tmp_path / name, (old, old))
    (tmp_path / "fastrtps_port7417").write_bytes(b"x")  # just made: its lock may follow
    assert remove_orphan_ports(tmp_path) == ["fastrtps_port7411", "fastrtps_port7415"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "fastrtps_0123456789abcdef", "fastrtps_port7413", "fastrtps_port7413_el", "fastrtps_port7417"]
    assert remove_orphan_ports(tmp_path / "missing") == []
