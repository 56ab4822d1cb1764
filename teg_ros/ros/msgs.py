"""The topic contract of teg_ros, and the bag-side (rosbags) registry of its message types.

This module must not import rclpy: the bag tools (recorder post-processing, analysis,
tests) read and write bags with rosbags alone. The message definitions are the .msg files
of the ``teg_msgs`` interface package -- the very files CMake/rosidl build the rclpy types
from (see :func:`msg_dir`), so the bag side and the DDS side cannot drift apart.

Topics (one message per step at the player's fixed rate, default 10 Hz; /run_info once):
player -> /cycle -> engine, fuel; engine -> /engine -> exhaust, coolant, electrical, fuel;
exhaust -> /exhaust -> teg; coolant -> /coolant -> exhaust, teg; teg -> /teg -> electrical;
electrical -> /electrical -> fuel; fuel -> /fuel -> player (step acknowledgement);
player -> /clock -> every node (use_sim_time); player -> /run_info (latched). The recorder
subscribes to every topic. :data:`TOPICS` is the machine-readable form.

The nodes are driven by their inputs, matched by ``step``, not by timers; the fuel
accountant's /fuel is the acknowledgement of a step, so the player keeps a bounded window
of steps in flight. See docs/topics.md.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

from teg_ros.errors import TegRosError
from teg_ros.paths import SHIPPED_MSG_DEFS_DIR

if TYPE_CHECKING:  # pragma: no cover
    from rosbags.interfaces import Qos
    from rosbags.typesys.store import Typestore

#: The interface package of the project.
PACKAGE = "teg_msgs"

#: QoS kinds of :attr:`TopicSpec.qos`; the rclpy profiles are built by
#: ``teg_ros.ros.ros_env.qos_lossless()`` / ``qos_latched()``.
QOS_LOSSLESS = "lossless"  # RELIABLE + KEEP_ALL + VOLATILE
QOS_LATCHED = "latched"  # RELIABLE + TRANSIENT_LOCAL + KEEP_LAST(1)

#: The leading fields of every data message (the step protocol), before the step's values:
#: the header (its stamp: the step's time), the step, and the run's id (run_identity).
PROTOCOL_FIELDS = ("header", "step", "run_id")

#: Names of the processes of the graph, as used in :class:`TopicSpec`.
NODES = ("player", "engine", "exhaust", "coolant", "teg", "electrical", "fuel", "recorder")


@dataclass(frozen=True)
class TopicSpec:
    """One topic of the graph: who publishes it, who subscribes, with which QoS, and why."""

    topic: str
    msg_type: str  # full ROS 2 name, e.g. "teg_msgs/msg/TegState"
    publisher: str
    subscribers: tuple[str, ...]
    qos: str  # QOS_LOSSLESS or QOS_LATCHED
    why: str


def _t(name: str) -> str:
    return f"{PACKAGE}/msg/{name}"


_SIM_NODES = ("engine", "exhaust", "coolant", "teg", "electrical", "fuel")

#: Every topic of the graph, in data-flow order. The recorder subscribes to all of them.
TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec(
        "/clock", "rosgraph_msgs/msg/Clock", "player", _SIM_NODES + ("recorder",), QOS_LOSSLESS,
        "simulated time: the player publishes the step's time, the nodes run with "
        "use_sim_time (rclpy's time source subscribes best-effort, depth 1, which a "
        "reliable publisher serves); no computation depends on it, steps are matched by "
        "`step`",
    ),
    TopicSpec(
        "/cycle", _t("CycleSample"), "player", ("engine", "fuel", "recorder"), QOS_LOSSLESS,
        "the driving cycle, one sample per step: the input of the engine model and the "
        "distance/time base of the fuel account",
    ),
    TopicSpec(
        "/engine", _t("EngineState"), "engine",
        ("exhaust", "coolant", "electrical", "fuel", "recorder"), QOS_LOSSLESS,
        "the baseline operating point (no TEG): drives the exhaust and coolant models, the "
        "alternator relief and the baseline fuel flow",
    ),
    TopicSpec(
        "/exhaust", _t("ExhaustState"), "exhaust", ("teg", "recorder"), QOS_LOSSLESS,
        "the hot-side input of the TEG: gas mass flow and temperature at its inlet",
    ),
    TopicSpec(
        "/coolant", _t("CoolantState"), "coolant", ("exhaust", "teg", "recorder"), QOS_LOSSLESS,
        "the engine coolant's state: its temperature for the exhaust line's head conduction, "
        "and the cold-side input of the TEG (coolant flow and temperature at its inlet)",
    ),
    TopicSpec(
        "/teg", _t("TegState"), "teg", ("electrical", "recorder"), QOS_LOSSLESS,
        "the TEG's electrical output and pressure drop, input of the electrical model",
    ),
    TopicSpec(
        "/electrical", _t("ElectricalState"), "electrical", ("fuel", "recorder"), QOS_LOSSLESS,
        "net power after DC-DC, pump and back-pressure; the engine torque of the car with TEG",
    ),
    TopicSpec(
        "/fuel", _t("FuelAccount"), "fuel", ("player", "recorder"), QOS_LOSSLESS,
        "the fuel account and the result; for the player it is the acknowledgement of a "
        "step, so it keeps a bounded window of steps in flight",
    ),
    TopicSpec(
        "/run_info", _t("RunInfo"), "player", ("recorder",), QOS_LATCHED,
        "published once by the launcher or the player: everything needed to recompute the "
        "run from its bag; latched so the recorder gets it whenever it joins",
    ),
)


def topic_spec(topic: str) -> TopicSpec:
    """The :class:`TopicSpec` of ``topic`` (KeyError if the graph has no such topic)."""
    for spec in TOPICS:
        if spec.topic == topic:
            return spec
    raise KeyError(topic)


def msg_dir() -> Path:
    """Directory of the teg_msgs ``.msg`` files.

    The shipped ones (the checkout's ``msg_defs/teg_msgs/msg``, or the installed package's
    copy), else ``<sys.prefix>/share/teg_msgs/msg``, where the CMake build installs them.
    """
    shipped = SHIPPED_MSG_DEFS_DIR / PACKAGE / "msg"
    installed = Path(sys.prefix) / "share" / PACKAGE / "msg"
    for candidate in (shipped, installed):
        if candidate.is_dir() and any(candidate.glob("*.msg")):
            return candidate
    raise TegRosError(
        f"no {PACKAGE} .msg files in {shipped} or {installed} "
        "(run `make setup`, which builds and installs teg_msgs)"
    )


def msg_files() -> list[Path]:
    """The ``.msg`` files of teg_msgs, sorted by name."""
    return sorted(msg_dir().glob("*.msg"))


def msg_types() -> list[str]:
    """Full names (``teg_msgs/msg/<Name>``) of all teg_msgs message types, sorted."""
    return [_t(path.stem) for path in msg_files()]


@lru_cache(maxsize=None)
def typestore() -> "Typestore":
    """A rosbags typestore of ROS 2 Jazzy with the teg_msgs types registered.

    The types are parsed from the .msg text of :func:`msg_dir`, so the bag definitions and
    hashes (RIHS01) are those rosidl computes for the rclpy side. Built once per process;
    callers must not register further types into it.
    """
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict = {}
    for path in msg_files():
        types.update(get_types_from_msg(path.read_text(encoding="utf-8"), _t(path.stem)))
    store.register(types)
    return store


def bag_qos(kind: str) -> "list[Qos]":
    """The offered QoS profile of a topic of QoS ``kind``, as rosbags writes it in a bag."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    never = QosTime(sec=0, nsec=0)  # rosbag2 writes 0 for "infinite"/"default"
    if kind == QOS_LOSSLESS:
        history, depth, durability = QosHistory.KEEP_ALL, 0, QosDurability.VOLATILE
    elif kind == QOS_LATCHED:
        history, depth, durability = QosHistory.KEEP_LAST, 1, QosDurability.TRANSIENT_LOCAL
    else:
        raise ValueError(f"unknown QoS kind {kind!r}")
    return [
        Qos(
            history=history,
            depth=depth,
            reliability=QosReliability.RELIABLE,
            durability=durability,
            deadline=never,
            lifespan=never,
            liveliness=QosLiveliness.AUTOMATIC,
            liveliness_lease_duration=never,
            avoid_ros_namespace_conventions=False,
        )
    ]


# --- docs/topics.md: the generated part ---------------------------------------------------

DOCS_BEGIN = "<!-- BEGIN GENERATED by `python -m teg_ros.ros.msgs --write-docs docs/topics.md` -->"
DOCS_END = "<!-- END GENERATED -->"

_QOS_TEXT = {
    QOS_LOSSLESS: "RELIABLE, KEEP_ALL, VOLATILE",
    QOS_LATCHED: "RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1",
}


def parse_msg(text: str) -> tuple[str, list[tuple[str, str, str]]]:
    """(description, [(type, name, comment), ...]) of a .msg text; constants included,
    shown with their value as ``name=value``. Only for documentation: rosidl and rosbags
    are the parsers that count."""
    description: list[str] = []
    fields: list[tuple[str, str, str]] = []
    for raw in text.splitlines():
        line, _, comment = raw.partition("#")
        line, comment = line.strip(), comment.strip()
        if not line:
            if not fields and comment:
                description.append(comment)
            continue
        ftype, _, rest = line.partition(" ")
        rest = rest.strip()
        if "=" in rest:  # constant
            name, _, value = rest.partition("=")
            rest = f"{name.strip()}={value.strip()}"
        else:
            rest = rest.split()[0]
        fields.append((ftype, rest, comment))
    return " ".join(description), fields


_IMPLIED = {
    "header": "stamp: the simulated time of the step",
    "step": "step index, 0-based; the same on every topic of a step",
    "run_id": "the run this message belongs to: /run_info's run_id",
}


def _rate(spec: TopicSpec) -> str:
    return "once per run" if spec.qos == QOS_LATCHED else "1 per step (10 Hz default)"


def render_docs() -> str:
    """The generated block of docs/topics.md: the topic table and every message's fields."""
    cell = lambda s: s.replace("|", "\\|")  # noqa: E731
    out = [DOCS_BEGIN, "", "## Topics", "",
           "| topic | type | publisher | subscribers | rate | QoS | why |",
           "| --- | --- | --- | --- | --- | --- | --- |"]
    for spec in TOPICS:
        out.append(
            f"| `{spec.topic}` | `{spec.msg_type}` | {spec.publisher} | "
            f"{', '.join(spec.subscribers)} | {_rate(spec)} | {_QOS_TEXT[spec.qos]} | "
            f"{cell(spec.why)} |")
    out += ["", "## Messages", ""]
    topics_of: dict[str, list[str]] = {}
    for spec in TOPICS:
        topics_of.setdefault(spec.msg_type, []).append(f"`{spec.topic}`")
    for path in msg_files():
        description, fields = parse_msg(path.read_text(encoding="utf-8"))
        full = _t(path.stem)
        where = ", ".join(topics_of.get(full, [])) or "no topic"
        out += [f"### {path.stem} (`{full}`, on {where})", ""]
        if description:
            out += [cell(description), ""]
        out += ["| field | type | meaning |", "| --- | --- | --- |"]
        out += [f"| `{name}` | `{ftype}` | {cell(comment or _IMPLIED.get(name, ''))} |"
                for ftype, name, comment in fields]
        out.append("")
    out.append(DOCS_END)
    return "\n".join(out) + "\n"


def _splice_docs(text: str) -> str:
    start, end = text.find(DOCS_BEGIN), text.find(DOCS_END)
    if start < 0 or end < start:
        raise TegRosError(f"docs: markers {DOCS_BEGIN!r} ... {DOCS_END!r} not found")
    return text[:start] + render_docs() + text[end + len(DOCS_END):].lstrip("\n")


def main(argv: list[str] | None = None) -> int:
    """``python -m teg_ros.ros.msgs [--write-docs PATH | --check-docs PATH]``."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m teg_ros.ros.msgs", description=main.__doc__)
    group = ap.add_mutually_exclusive_group()
    group.add_argument("--write-docs", metavar="PATH", help="regenerate the block in PATH")
    group.add_argument("--check-docs", metavar="PATH", help="exit 1 if PATH is out of date")
    args = ap.parse_args(argv)
    if args.write_docs:
        path = Path(args.write_docs)
        path.write_text(_splice_docs(path.read_text(encoding="utf-8")), encoding="utf-8")
        return 0
    if args.check_docs:
        text = Path(args.check_docs).read_text(encoding="utf-8")
        if _splice_docs(text) != text:
            print(f"{args.check_docs} is out of date: run python -m teg_ros.ros.msgs "
                  f"--write-docs {args.check_docs}", file=sys.stderr)
            return 1
        return 0
    print(render_docs(), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
