"""teg_ros.ros.nodes.cdr (rosbags' typestore): the bytes the nodes publish and the messages they
read agree with rclpy's serializer and rclpy's message of fill() on every step topic."""

from __future__ import annotations

import random
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from teg_ros.ros import msgs  # noqa: E402
from teg_ros.errors import TegRosError  # noqa: E402
from teg_ros.ros.nodes.cdr import ClockEncoder, Decoder, StepEncoder  # noqa: E402
from teg_ros.ros.nodes.messages import fill, msg_class, stamp_of  # noqa: E402

STEP_TOPICS = [spec.topic for spec in msgs.TOPICS if spec.topic not in ("/clock", "/run_info")]


def _type(topic: str) -> str:
    return msgs.topic_spec(topic).msg_type


def _fields(topic: str) -> list[tuple[str, str]]:
    """(name, ROS type) of the step fields of the topic's rclpy message (header, step aside)."""
    return [(f, t) for f, t in msg_class(topic).get_fields_and_field_types().items() if f not in ("header", "step")]


def _random_source(topic: str, rng: random.Random, attributes: bool):
    """A step result as the nodes make one: 1-element arrays, numpy and Python scalars,
    some fields missing (their default)."""
    source = {}
    for f, ros_type in _fields(topic):
        if rng.random() < 0.1:
            continue
        if ros_type == "double":
            v = rng.uniform(-1e5, 1e5)
            v = rng.choice([np.array([v]), np.float64(v), v])
        elif ros_type == "boolean":
            v = rng.random() < 0.5
            v = rng.choice([np.array([v]), np.bool_(v), v])
        elif ros_type == "string":
            v = rng.choice(["", "urban", "extra_urban"])
        else:
            v = rng.randint(0, 5)
            v = rng.choice([np.array([v], dtype=np.int8), np.int64(v), v])
        source[f] = v
    return SimpleNamespace(**source) if attributes else source


@pytest.mark.parametrize("topic", STEP_TOPICS)
def test_step_encoder_gives_what_fill_puts_in_rclpys_message(topic):
    enc = StepEncoder(_type(topic))
    rng = random.Random(topic)
    for trial in range(40):
        source = _random_source(topic, rng, attributes=trial % 2 == 0)
        step, (sec, nanosec) = rng.randrange(10**6), (rng.randrange(10**4), rng.randrange(10**9))
        got = enc.encode(source, step, (sec, nanosec))
        assert isinstance(got, bytes)  # rclpy's publish sends bytes as they are
        expected = fill(msg_class(topic)(), source, step, Time(sec=sec, nanosec=nanosec))
        assert deserialize_message(got, msg_class(topic)) == expected, trial
        assert len(got) == len(serialize_message(expected))


@pytest.mark.parametrize("topic", STEP_TOPICS + ["/clock"])
def test_decoder_reads_rclpys_bytes(topic):
    """Any frame_id, any values: the decoded message has rclpy's fields and values."""
    rng = random.Random("decode" + topic)
    dec = Decoder(_type(topic))
    for trial in range(30):
        if topic == "/clock":
            msg = msg_class(topic)()
            msg.clock = stamp_of(rng.randrange(10**5), 0.1)
            got = dec.decode(serialize_message(msg))
            assert (got.clock.sec, got.clock.nanosec) == (msg.clock.sec, msg.clock.nanosec)
            continue
        msg = fill(msg_class(topic)(), _random_source(topic, rng, attributes=False), rng.randrange(10**6),
                   stamp_of(rng.randrange(10**5), 0.1))
        msg.header.frame_id = "" if trial % 2 else "frame" * (trial % 3)
        got = dec.decode(serialize_message(msg))
        assert got.step == msg.step and got.header.frame_id == msg.header.frame_id
        assert (got.header.stamp.sec, got.header.stamp.nanosec) == (msg.header.stamp.sec, msg.header.stamp.nanosec)
        for f, _ in _fields(topic):
            assert getattr(got, f) == getattr(msg, f), (trial, f)
            assert type(getattr(got, f)) is type(getattr(msg, f)), (trial, f)


def test_clock_encoder_gives_rclpys_clock():
    enc = ClockEncoder()
    for sec, nanosec in ((0, 0), (12, 300_000_000), (2**31 - 1, 999_999_999)):
        back = deserialize_message(enc.encode((sec, nanosec)), msg_class("/clock"))
        assert (back.clock.sec, back.clock.nanosec) == (sec, nanosec)


def test_step_encoder_refuses_a_type_outside_the_step_protocol():
    with pytest.raises(TegRosError, match="RunInfo: not a message of the step protocol"):
        StepEncoder("teg_msgs/msg/RunInfo")


def _good_coolant() -> tuple[Decoder, bytes]:
    return Decoder(_type("/coolant")), StepEncoder(_type("/coolant"), run_id=5).encode({}, 3, (1, 2))


@pytest.mark.parametrize("bad", ["empty", "truncated", "trailing bytes"])
def test_decoder_refuses_what_the_typestore_refuses(bad):
    """Bytes that are no message of the type: rosbags' SerdeError, as Decoder promises."""
    from rosbags.serde import SerdeError

    dec, good = _good_coolant()
    raw = {"empty": b"", "truncated": b"\x00\x01\x00\x00\x01\x02", "trailing bytes": good + b"\x00" * 16}[bad]
    with pytest.raises(SerdeError):
        dec.decode(raw)


def test_decoder_reads_big_endian_cdr_as_the_same_message():
    """Big-endian CDR (valid, never from rclpy here) reads as the same message."""
    dec, good = _good_coolant()
    big = bytes(msgs.typestore().serialize_cdr(dec.decode(good), _type("/coolant"), little_endian=False))
    assert big[:2] == b"\x00\x00"
    assert dec.decode(big) == dec.decode(good)
