"""The graph's messages as CDR bytes through rosbags' typestore, no rclpy message objects.

rclpy turns every message taken into a Python object (the message, its Header, its Time:
three constructors with type-checking property setters) and every message published back
into C. A node of the graph only needs the fields' values, so it takes its inputs
serialized (``raw=True``) and decodes them with the typestore's ``deserialize_cdr``, and
publishes the bytes of the typestore's ``serialize_cdr`` (rclpy's ``publish`` sends
``bytes`` as they are). The typestore is teg_ros.ros.msgs.typestore(): the very .msg files
rosidl builds rclpy's types from, so both sides have one definition;
tests/test_cdr.py holds the bytes to rclpy's serializer on every topic.
"""

from __future__ import annotations

from typing import Any, Callable

from numpy import ndarray

from teg_ros.ros import msgs
from teg_ros.errors import TegRosError

#: The Python type a field of each ROS base type holds (every other base type: an integer).
_BASE_TYPES = {"float32": float, "float64": float, "bool": bool, "string": str}


class Decoder:
    """``decode(raw)``: the typestore's message of CDR bytes of ``msg_type`` (its fields as
    attributes: ``.step``, ``.header.stamp.sec``, ...; a float64 is the very double sent).
    rosbags' SerdeError for bytes that are not one such message."""

    def __init__(self, msg_type: str) -> None:
        self.msg_type = msg_type
        self._deserialize = msgs.typestore().deserialize_cdr

    def decode(self, raw: bytes) -> Any:
        return self._deserialize(raw, self.msg_type)


PROTOCOL_FIELDS = msgs.PROTOCOL_FIELDS


class StepEncoder:
    """``encode(source, step, stamp)``: the CDR bytes of a message of the step protocol -- a
    std_msgs/Header (``stamp`` = (sec, nanosec), an empty frame_id), ``step``, the run's id
    ``run_id`` (teg_ros.ros.run_identity), then flat fields -- filled from a step result
    (attributes) or a dict, as nodes.messages.fill fills an rclpy message: a 1-element
    array gives its element, every value is converted to its field's Python type (float,
    int, bool, str), a missing field keeps its default (0 / False / "")."""

    def __init__(self, msg_type: str, run_id: int = 0) -> None:
        store = msgs.typestore()
        _, fields = store.fielddefs[msg_type]
        if tuple(name for name, _ in fields[:3]) != PROTOCOL_FIELDS or fields[0][1][1] != "std_msgs/msg/Header":
            raise TegRosError(f"{msg_type}: not a message of the step protocol (std_msgs/Header header, "
                              "uint64 step, uint64 run_id, then the fields)")
        self.msg_type = msg_type
        self.run_id = int(run_id)
        self.fields: list[tuple[str, Callable[[Any], Any], Any]] = []
        for name, (_, spec) in fields[3:]:
            if not (isinstance(spec, tuple) and isinstance(spec[0], str)):
                raise TegRosError(f"{msg_type}.{name}: not a base type; a step message holds flat fields only")
            convert = _BASE_TYPES.get(spec[0], int)
            self.fields.append((name, convert, convert()))
        # one message object, refilled by every encode (the typestore's classes are plain
        # dataclasses): constructing the message, its Header and its Time cost ~2.9 us of an
        # encode's ~9 us, and a node encodes each output message once per step
        time_type, header_type = store.types["builtin_interfaces/msg/Time"], store.types["std_msgs/msg/Header"]
        self._msg = store.types[msg_type](header_type(time_type(0, 0), ""), 0, 0,
                                          *(default for _, _, default in self.fields))
        self._serialize = store.serialize_cdr

    def encode(self, source: Any, step: int, stamp: tuple[int, int]) -> bytes:
        msg = self._msg
        time_of = msg.header.stamp
        time_of.sec, time_of.nanosec = stamp
        msg.step = int(step)
        msg.run_id = self.run_id
        is_dict = isinstance(source, dict)
        for name, convert, default in self.fields:
            value = source.get(name) if is_dict else getattr(source, name, None)
            if value is None:
                setattr(msg, name, default)
            else:
                setattr(msg, name, convert(value.item(0) if isinstance(value, ndarray) else value))
        return bytes(self._serialize(msg, self.msg_type))


class ClockEncoder:
    """``encode(stamp)``: the CDR bytes of a rosgraph_msgs/Clock at ``stamp`` = (sec, nanosec)."""

    msg_type = "rosgraph_msgs/msg/Clock"

    def __init__(self) -> None:
        store = msgs.typestore()
        self._msg = store.types[self.msg_type](store.types["builtin_interfaces/msg/Time"](0, 0))  # refilled (StepEncoder)
        self._serialize = store.serialize_cdr

    def encode(self, stamp: tuple[int, int]) -> bytes:
        msg = self._msg
        msg.clock.sec, msg.clock.nanosec = stamp
        return bytes(self._serialize(msg, self.msg_type))
