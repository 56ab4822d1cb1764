"""The recorder's per-message MCAP write (recorder.MessageWriter) against rosbags' own.

Two bags get the same messages -- several topics, out-of-order stamps, enough data to close
rosbags' 1 MiB chunks and a few chunk closes by hand, as the recorder's flush does -- one
through rosbags' Writer.write, one through MessageWriter; the files must be identical byte
for byte, and the fast one must read back with every message.
"""

from __future__ import annotations

import random

import pytest
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer

from teg_ros import msgs
from teg_ros.recorder import MessageWriter, message_writer

TOPICS = (("/engine", "teg_msgs/msg/EngineState"), ("/teg", "teg_msgs/msg/TegState"),
          ("/fuel", "teg_msgs/msg/FuelAccount"))


def _messages(n: int) -> list[tuple[int, int, bytes]]:
    rng = random.Random(7)
    out = []
    for k in range(n):
        ts = k * 100_000_000 + rng.randrange(-3, 4)  # near-monotonic, with a few steps back
        for i in range(len(TOPICS)):
            size = rng.choice((60, 148, 300, 4000))
            out.append((i, max(ts, 0), bytes(rng.randrange(256) for _ in range(size))))
    return out


def _write(path, messages, fast: bool, close_every: int) -> bytes:
    store = msgs.typestore()
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    conns = [writer.add_connection(t, m, typestore=store) for t, m in TOPICS]
    writes = [MessageWriter(writer, c) if fast else (lambda ts, d, c=c: writer.write(c, ts, d)) for c in conns]
    for j, (i, ts, data) in enumerate(messages):
        writes[i](ts, data)
        if close_every and j % close_every == close_every - 1:
            writer.storage.close_chunk()
    writer.close()
    return (path / f"{path.name}.mcap").read_bytes(), (path / "metadata.yaml").read_text()


@pytest.mark.parametrize("close_every", [0, 97])
def test_fast_message_write_gives_rosbags_bytes(tmp_path, close_every):
    messages = _messages(900)  # ~1.4 MiB: rosbags closes a chunk past 1 MiB by itself
    # the same bag name: it is in the bag's metadata
    (tmp_path / "slow").mkdir()
    (tmp_path / "fast").mkdir()
    slow = _write(tmp_path / "slow" / "bag", messages, fast=False, close_every=close_every)
    fast = _write(tmp_path / "fast" / "bag", messages, fast=True, close_every=close_every)
    assert fast[0] == slow[0]
    assert fast[1] == slow[1]
    with Reader(tmp_path / "fast" / "bag") as reader:
        got = [(c.topic, ts, bytes(d)) for c, ts, d in reader.messages()]
    assert len(got) == len(messages)
    assert sorted(got) == sorted((TOPICS[i][0], ts, d) for i, ts, d in messages)


def test_a_compressed_writer_keeps_its_own_write(tmp_path):
    writer = Writer(tmp_path / "z", version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.FILE if hasattr(CompressionMode, "FILE") else CompressionMode.STORAGE,
                           CompressionFormat.ZSTD)
    writer.open()
    conn = writer.add_connection("/engine", "teg_msgs/msg/EngineState", typestore=msgs.typestore())
    write = message_writer(writer, conn)
    assert not isinstance(write, MessageWriter)
    write(5, b"\x00\x01\x00\x00" + bytes(60))
    writer.close()
    with Reader(tmp_path / "z") as reader:
        assert [ts for _, ts, _ in reader.messages()] == [5]
