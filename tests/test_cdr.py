"""teg_ros.nodes.cdr: the nodes' own CDR codec agrees with rclpy's serializer on every topic."""

from __future__ import annotations

import random

import numpy as np
import pytest

pytest.importorskip("rclpy")

from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from teg_ros import msgs  # noqa: E402
from teg_ros.nodes.cdr import Codec, StampedEncoder, as_message, codec_for  # noqa: E402
from teg_ros.nodes.common import fill, msg_class, stamp_msg  # noqa: E402

TOPICS = [spec.topic for spec in msgs.TOPICS]


def random_values(codec: Codec, rng: random.Random) -> list:
    out = []
    for code in codec.codes:
        if code == "string":
            out.append("".join(rng.choice("abcxyz-") for _ in range(rng.randrange(0, 12))))
        elif code == "?":
            out.append(rng.random() < 0.5)
        elif code in "df":
            v = rng.uniform(-1e6, 1e6)
            out.append(v if code == "d" else float(np.float32(v)))
        else:
            lo, hi = {"b": (-128, 127), "B": (0, 255), "h": (-2**15, 2**15 - 1), "H": (0, 2**16 - 1),
                      "i": (-2**31, 2**31 - 1), "I": (0, 2**32 - 1), "q": (-2**63, 2**63 - 1),
                      "Q": (0, 2**64 - 1)}[code]
            out.append(rng.randint(lo, hi))
    return out




@pytest.mark.parametrize("topic", TOPICS)
def test_every_topic_has_a_codec(topic):
    assert codec_for(msg_class(topic)) is not None  # no silent fall-back to rclpy messages


@pytest.mark.parametrize("topic", TOPICS)
def test_codec_round_trips_with_rclpy(topic):
    codec = codec_for(msg_class(topic))
    rng = random.Random(topic)
    for _ in range(50):
        values = random_values(codec, rng)
        msg = as_message(codec, values)
        assert codec.decode_values(serialize_message(msg)) == values
        back = deserialize_message(codec.encode(values), codec.cls)
        assert back == msg


@pytest.mark.parametrize("topic", TOPICS)
def test_decode_reads_rclpy_bytes_with_an_empty_or_any_frame_id(topic):
    """decode has a one-struct path for the empty frame_id every node sends; with that
    frame_id, and with any other, it must give the fields rclpy's message has."""
    codec = codec_for(msg_class(topic))
    rng = random.Random("decode" + topic)
    for trial in range(60):
        values = random_values(codec, rng)
        if codec.paths[2:3] == [("header", "frame_id")] and trial % 2 == 0:
            values[2] = ""
        msg = as_message(codec, values)
        ns = codec.decode(serialize_message(msg))
        for path, value in zip(codec.paths, values):
            got = ns
            for name in path:
                got = getattr(got, name)
            assert got == value, (trial, path)
    assert (codec._flat is not None) == (topic not in ("/cycle", "/run_info", "/clock")), \
        "the one-struct path covers the step topics (a string beside the frame_id: the general path)"


@pytest.mark.parametrize("topic", ["/cycle", "/engine", "/teg", "/fuel"])
def test_stamped_encoder_matches_fill(topic):
    """What a node publishes as bytes is what fill() would have put in a message."""
    codec = codec_for(msg_class(topic))
    enc = StampedEncoder(codec)
    fields = [(p[0], c) for p, c in zip(codec.paths, codec.codes) if len(p) == 1 and p[0] != "step"]
    rng = random.Random(1)
    source = {}
    for f, code in fields:
        if code == "d":
            source[f] = np.array([rng.uniform(0, 1000)]) if rng.random() < 0.5 else np.float64(rng.uniform(0, 9))
        elif code == "?":
            source[f] = rng.random() < 0.5
        elif code == "string":
            source[f] = "urban"
        else:
            source[f] = rng.randint(-1, 5)
    source.pop(fields[-1][0])  # a missing field keeps its default
    stamp = (12, 300_000_000)
    expected = fill(msg_class(topic)(), source, 4321, stamp_msg(stamp))
    assert deserialize_message(enc.encode(source, 4321, stamp), codec.cls) == expected
    ns = codec.decode(enc.encode(source, 4321, stamp))
    assert ns.step == 4321 and ns.header.stamp.sec == 12 and ns.header.stamp.nanosec == 300_000_000


@pytest.mark.parametrize("topic", [spec.topic for spec in msgs.TOPICS if spec.topic not in ("/clock", "/run_info")])
def test_generated_encoder_gives_the_plan_loop_bytes(topic):
    """StampedEncoder.encode (generated, one struct) against encode_any (the plan loop) on
    step results with attributes: 1-element arrays, numpy and Python scalars, missing fields."""
    from types import SimpleNamespace

    codec = codec_for(msg_class(topic))
    enc = StampedEncoder(codec)
    fields = [(p[0], c) for p, c in zip(codec.paths, codec.codes) if len(p) == 1 and p[0] != "step"]
    rng = random.Random(topic)
    for trial in range(40):
        source = SimpleNamespace()
        for f, code in fields:
            if rng.random() < 0.1:
                continue  # missing: its default
            if code in "df":
                v = rng.uniform(-1e5, 1e5)
                v = rng.choice([np.array([v]), np.float64(v), v])
            elif code == "?":
                v = rng.random() < 0.5
                v = rng.choice([np.array([v]), np.bool_(v), v])
            elif code == "string":
                v = rng.choice(["", "urban", "extra_urban"])
            else:
                v = rng.randint(0, 5)
                v = rng.choice([np.array([v], dtype=np.int8), np.int64(v), v])
            setattr(source, f, v)
        step, stamp = rng.randrange(10**6), (rng.randrange(10**4), rng.randrange(10**9))
        got = enc.encode(source, step, stamp)
        assert got == enc.encode_any(source, step, stamp), trial
        assert deserialize_message(got, codec.cls) == fill(msg_class(topic)(), source, step, stamp_msg(stamp))
