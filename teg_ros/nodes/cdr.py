"""CDR encoding and decoding of the graph's messages in plain Python (struct), no rclpy objects.

rclpy turns every message taken into a Python object (the message, its Header, its Time:
three constructors with type-checking property setters) and every message published back
into C; at the graph's rate that is a large part of a node's CPU. A node of the graph only
needs the fields' values, so it takes messages serialized (``raw=True``) and decodes them
here, and publishes bytes it encoded here (rclpy's ``publish`` sends ``bytes`` as they are).

A :class:`Codec` is built from the message class's own field list
(``get_fields_and_field_types``), so fields added to msg_defs/ are handled, and checks
itself at construction against rclpy's serializer (``rclpy.serialization``) on a probe
message with a distinct value in every field: the encoding must have rclpy's length, and
decoding either encoding must give the probe's values (rclpy leaves its padding bytes
uninitialised; here they are zero). A type it cannot handle (arrays, sequences, wide strings) or a
mismatch raises :class:`CodecUnavailable`, and the node uses rclpy's messages instead.

The format: the 4-byte encapsulation header (CDR, little endian), then the fields in
order, each primitive aligned to its size (8 at most) counted from the end of that header,
strings as a uint32 length (with the terminating NUL), the bytes and the NUL.
"""

from __future__ import annotations

import struct
from collections import namedtuple
from types import SimpleNamespace
from typing import Any, Sequence

import numpy as np

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR little endian, no options

_PRIMS = {
    "double": "d", "float": "f", "int8": "b", "uint8": "B", "octet": "B", "char": "B", "int16": "h",
    "uint16": "H", "int32": "i", "uint32": "I", "int64": "q", "uint64": "Q", "boolean": "?",
}
_CONVERT = {"d": float, "f": float, "?": bool}
_STRING = "string"
_EMPTY_FRAME_ID = b"\x01\x00\x00\x00"  # CDR length of "" (its NUL), at payload offset 8

#: A decoded builtin_interfaces/Time (``.sec``, ``.nanosec`` as on the message).
Stamp = namedtuple("Stamp", "sec nanosec")


class CodecUnavailable(Exception):
    """The message type cannot be encoded here (the node falls back to rclpy messages)."""


def _message_class(type_name: str):
    import importlib

    pkg, name = type_name.split("/")[0], type_name.split("/")[-1]
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def _tree(cls) -> list[tuple[str, Any]]:
    """[(field, code or sub-tree)] of a message class; code is a struct code or 'string'."""
    out = []
    for field, ros_type in cls.get_fields_and_field_types().items():
        if ros_type in _PRIMS:
            out.append((field, _PRIMS[ros_type]))
        elif ros_type == _STRING:
            out.append((field, _STRING))
        elif "/" in ros_type and "<" not in ros_type and "[" not in ros_type:
            out.append((field, (ros_type, _tree(_message_class(ros_type)))))
        else:
            raise CodecUnavailable(f"{cls.__name__}.{field}: type {ros_type} is not handled")
    return out


def _leaves(tree, prefix=()) -> list[tuple[tuple[str, ...], str]]:
    out = []
    for field, kind in tree:
        if isinstance(kind, tuple):
            out += _leaves(kind[1], prefix + (field,))
        else:
            out.append((prefix + (field,), kind))
    return out


class Layout:
    """The CDR layout of a flat list of leaf codes (struct codes, or 'string'): runs of
    primitives and single strings, each primitive aligned to its size counted from the
    end of the encapsulation header. Plain struct, no ROS: the nodes' Codec and the
    post-processor's bag decoder (teg_ros.bag_series) share it."""

    def __init__(self, codes: Sequence[str]) -> None:
        self.codes = list(codes)
        # segments: runs of primitives, and single strings
        self.segments: list[tuple[str, int, int]] = []  # (kind, first leaf, end leaf)
        i = 0
        while i < len(self.codes):
            if self.codes[i] == _STRING:
                self.segments.append((_STRING, i, i + 1))
                i += 1
                continue
            j = i
            while j < len(self.codes) and self.codes[j] != _STRING:
                j += 1
            self.segments.append(("prim", i, j))
            i = j
        self._structs: dict[tuple[int, int], tuple[struct.Struct, int]] = {}
        self._fixed = len(self.segments) == 1 and self.segments[0][0] == "prim"

    def _struct(self, seg: int, offset: int) -> tuple[struct.Struct, int]:
        """The struct of primitive segment ``seg`` starting at payload ``offset`` (its
        padding depends on offset mod 8), and its size."""
        key = (seg, offset % 8)
        got = self._structs.get(key)
        if got is None:
            _, a, b = self.segments[seg]
            fmt, off = "<", offset
            for code in self.codes[a:b]:
                size = struct.calcsize("<" + code)
                pad = -off % size
                fmt += "x" * pad + code
                off += pad + size
            got = (struct.Struct(fmt), off - offset)
            self._structs[key] = got
        return got

    def encode(self, values: Sequence[Any]) -> bytes:
        """CDR bytes of the leaf values, in leaf order; numbers must already be of their
        Python type (see :meth:`Codec.converters`)."""
        if self._fixed:
            st, _ = self._struct(0, 0)
            return ENCAPSULATION + st.pack(*values)
        parts = [ENCAPSULATION]
        off = 0
        for seg, (kind, a, b) in enumerate(self.segments):
            if kind == _STRING:
                data = str(values[a]).encode() + b"\x00"
                pad = -off % 4
                parts.append(b"\x00" * pad + struct.pack("<I", len(data)) + data)
                off += pad + 4 + len(data)
            else:
                st, size = self._struct(seg, off)
                parts.append(st.pack(*values[a:b]))
                off += size
        return b"".join(parts)

    def decode_values(self, raw: bytes) -> list[Any]:
        return self.decode_values_end(raw)[0]

    def decode_values_end(self, raw: bytes) -> tuple[list[Any], int]:
        """The leaf values, and the payload offset where the last one ends (the message
        may be padded beyond it to a multiple of 4 bytes; a string cut short makes it
        pass the end). ValueError for another encapsulation, struct.error for primitives
        past the end."""
        if raw[:4] != ENCAPSULATION:
            raise ValueError(f"not little-endian plain CDR: {raw[:4]!r}")
        if self._fixed:
            st, size = self._struct(0, 0)
            return list(st.unpack_from(raw, 4)), size
        out: list[Any] = []
        off = 0
        for seg, (kind, a, b) in enumerate(self.segments):
            if kind == _STRING:
                off += -off % 4
                (n,) = struct.unpack_from("<I", raw, 4 + off)
                out.append(raw[8 + off:8 + off + n - 1].decode())
                off += 4 + n
            else:
                st, size = self._struct(seg, off)
                out += st.unpack_from(raw, 4 + off)
                off += size
        return out, off


class Codec(Layout):
    """Encode a value list to CDR bytes and decode CDR bytes to a namespace, for one type."""

    def __init__(self, cls) -> None:
        self.cls = cls
        self.tree = _tree(cls)
        leaves = _leaves(self.tree)
        self.paths = [p for p, _ in leaves]
        super().__init__([k for _, k in leaves])
        layout = self._empty_frame_id_layout()
        self._flat, self._frame_id_at = layout if layout is not None else (None, None)
        self._frame_id_leaf = self.paths.index(("header", "frame_id")) if layout is not None else None
        self._build = self._compile_builder()
        self._build_flat = self._compile_builder(empty_frame_id=True) if layout is not None else None
        self._check()

    def converters(self):
        """Per leaf, the conversion rclpy's setters would accept (float, int, bool, str)."""
        return [_CONVERT.get(c, str if c == _STRING else int) for c in self.codes]

    # -- decoding -----------------------------------------------------------------------

    def decode(self, raw: bytes) -> SimpleNamespace:
        """The message as a namespace: ``.step``, ``.header.stamp.sec``, ... (a nested
        builtin_interfaces/Time is a :data:`Stamp`)."""
        flat, at = self._flat, self._frame_id_at
        if flat is not None and raw[4 + at:8 + at] == _EMPTY_FRAME_ID and raw[:4] == ENCAPSULATION:
            return self._build_flat(flat.unpack_from(raw, 4))
        return self._build(self.decode_values(raw))

    def _empty_frame_id_layout(self) -> tuple[struct.Struct, int] | None:
        """For a message whose only string is its header's frame_id, and for the case that
        it is empty (what every node sends): one struct for the whole payload, with the
        string's uint32 length 1 in its place and its NUL a pad byte, and the payload
        offset of that length. The decoder and StampedEncoder share it. None otherwise."""
        strings = [self.paths[i] for i, code in enumerate(self.codes) if code == _STRING]
        if strings != [("header", "frame_id")]:
            return None
        fmt, off, at = "<", 0, 0
        for seg, (kind, _, _) in enumerate(self.segments):
            if kind == _STRING:
                pad = -off % 4
                fmt += "x" * pad + "Ix"
                at = off + pad
                off = at + 5
            else:
                st, size = self._struct(seg, off)
                fmt += st.format[1:]
                off += size
        return struct.Struct(fmt), at

    def _compile_builder(self, empty_frame_id: bool = False):
        """A function values -> namespace, generated from the tree (field names are ROS
        identifiers), so decoding builds the objects in one expression. With
        ``empty_frame_id`` the header's frame_id leaf is the literal "" (see _empty_frame_id_layout)."""
        counter = iter(range(len(self.codes)))
        frame_id_leaf = self._frame_id_leaf

        def expr(tree) -> str:
            parts = []
            for field, kind in tree:
                if isinstance(kind, tuple):
                    if kind[0].endswith("/Time"):
                        parts.append(f"{field}=Stamp(v[{next(counter)}], v[{next(counter)}])")
                    else:
                        parts.append(f"{field}={expr(kind[1])}")
                else:
                    i = next(counter)
                    parts.append(f"{field}=''" if empty_frame_id and i == frame_id_leaf else f"{field}=v[{i}]")
            return "NS(" + ", ".join(parts) + ")"

        scope = {"NS": SimpleNamespace, "Stamp": Stamp}
        exec(f"def build(v):\n    return {expr(self.tree)}\n", scope)  # noqa: S102 - generated from field names
        return scope["build"]

    # -- self-check ---------------------------------------------------------------------

    def _probe_values(self) -> list[Any]:
        out = []
        for k, code in enumerate(self.codes):
            if code == _STRING:
                out.append("p" * (k % 5))
            elif code == "?":
                out.append(k % 2 == 1)
            elif code in "df":
                out.append(k + 0.25)
            else:
                out.append(k % 100)
        return out

    def _check(self) -> None:
        from rclpy.serialization import serialize_message

        values = self._probe_values()
        expected = serialize_message(as_message(self, values))
        got = self.encode(values)
        # rclpy's serializer leaves its padding bytes uninitialised, so compare the layout:
        # the same length, and the probe's distinct values read back from both
        if len(got) != len(expected):
            raise CodecUnavailable(f"{self.cls.__name__}: {len(got)} bytes, rclpy's {len(expected)}")
        if self.decode_values(expected) != values or self.decode_values(got) != values:
            raise CodecUnavailable(f"{self.cls.__name__}: the values do not read back as rclpy's "
                                   f"({got.hex()} vs {expected.hex()})")
        if self._flat is not None:  # the empty-frame_id path must read rclpy's bytes as the general one
            values[self._frame_id_leaf] = ""
            raw = serialize_message(as_message(self, values))
            if self._build_flat(self._flat.unpack_from(raw, 4)) != self._build(values):
                raise CodecUnavailable(f"{self.cls.__name__}: the empty-frame_id decoder reads {raw.hex()} otherwise")


_CODECS: dict[type, Codec | None] = {}


def codec_for(cls) -> Codec | None:
    """The (cached) codec of a message class, or None where it is unavailable."""
    if cls not in _CODECS:
        try:
            _CODECS[cls] = Codec(cls)
        except CodecUnavailable:
            _CODECS[cls] = None
    return _CODECS[cls]


class StampedEncoder:
    """Encodes a message of the step protocol -- ``header`` (stamp, empty frame_id),
    ``step`` and top-level fields -- from a step result (attributes) or a dict, converting
    values as :func:`teg_ros.nodes.common.fill` does (a 1-element array gives its element;
    a missing field keeps its default, 0 / False / "")."""

    def __init__(self, codec: Codec) -> None:
        self.codec = codec
        self.slots = []  # per leaf: ('stamp', 0|1) | ('frame',) | ('step',) | ('field', name, conv, default)
        for path, conv in zip(codec.paths, codec.converters()):
            if path == ("header", "stamp", "sec"):
                self.slots.append(("stamp", 0))
            elif path == ("header", "stamp", "nanosec"):
                self.slots.append(("stamp", 1))
            elif path == ("header", "frame_id"):
                self.slots.append(("const", ""))
            elif path == ("step",):
                self.slots.append(("step",))
            elif len(path) == 1:
                self.slots.append(("field", path[0], conv, conv()))
            else:
                raise CodecUnavailable(f"{codec.cls.__name__}.{'.'.join(path)}: nested field not in a header")
        self._plan = tuple(self.slots)
        self.encode = self._compile()

    def _compile(self):
        """``encode`` generated from the plan (field names are ROS identifiers): for a step
        result (attributes), one expression per field and one struct pack, instead of a loop
        over the plan; a dict source takes the loop (:meth:`encode_any`)."""
        flat = self.codec._flat  # the one struct of an empty frame_id, when it is the only string
        lines = ["def encode(source, step, stamp):",
                 "    if isinstance(source, dict):",
                 "        return encode_any(source, step, stamp)"]
        args = []
        scope: dict[str, Any] = {"encode_any": self.encode_any, "ndarray": np.ndarray, "ENC": ENCAPSULATION}
        for i, slot in enumerate(self._plan):
            kind = slot[0]
            if kind == "field":
                _, name, conv, default = slot
                scope[f"c{i}"], scope[f"d{i}"] = conv, default
                lines.append(f"    v{i} = getattr(source, {name!r}, None)")
                # a 1-element array gives its element, as fill() takes it
                lines.append(f"    v{i} = d{i} if v{i} is None else c{i}(v{i}.item(0) if isinstance(v{i}, ndarray) "
                             f"else v{i})")
                args.append(f"v{i}")
            elif kind == "stamp":
                args.append(f"stamp[{slot[1]}]")
            elif kind == "step":
                args.append("int(step)")
            elif flat is not None:  # the constant empty frame_id: its length
                args.append("1")
            else:
                scope[f"k{i}"] = slot[1]
                args.append(f"k{i}")
        if flat is not None:
            scope["pack"] = flat.pack
            lines.append(f"    return ENC + pack({', '.join(args)})")
        else:
            scope["encode_values"] = self.codec.encode
            lines.append(f"    return encode_values([{', '.join(args)}])")
        exec("\n".join(lines) + "\n", scope)  # noqa: S102 - generated from field names
        return scope["encode"]

    def encode_any(self, source: Any, step: int, stamp: tuple[int, int]) -> bytes:
        """``encode`` for any source, a dict or attributes (the reference of the generated one)."""
        get = source.get if isinstance(source, dict) else (lambda f, d=None: getattr(source, f, d))
        values = []
        append = values.append
        for slot in self._plan:
            kind = slot[0]
            if kind == "field":
                v = get(slot[1], None)
                if v is None:
                    append(slot[3])
                    continue
                if isinstance(v, np.ndarray):
                    v = v.reshape(-1)[0]
                append(slot[2](v))
            elif kind == "stamp":
                append(stamp[slot[1]])
            elif kind == "step":
                append(int(step))
            else:
                append(slot[1])
        return self.codec.encode(values)


def as_message(codec: Codec, values: list):
    """The rclpy message holding ``values`` in the codec's field order (its self-check's
    reference, and the tests')."""
    msg = codec.cls()
    for path, value in zip(codec.paths, values):
        target = msg
        for name in path[:-1]:
            target = getattr(target, name)
        setattr(target, path[-1], value)
    return msg
