"""The DAQ bridge's inputs (teg_ros.io.daq), plain Python: the datagram line format of
docs/daq.md (``t=12.345;T_exh_in=612.3;m_exh=21.5``), CSV logs and NI TDMS files (npTDMS),
one sample per datagram or row, and the UDP socket the datagrams arrive on.
"""

from __future__ import annotations

import math
import socket
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

from teg_ros.errors import InputError
from teg_ros.io.daq_map import _hint

# -- the datagram line format ------------------------------------------------------------

class MalformedSample(ValueError):
    """A datagram or row that is not a sample; the message says why."""


def parse_datagram(data: bytes, timestamp: str = "t") -> tuple[float, dict[str, str]]:
    """``t=12.345;T_exh_in=612.3;m_exh=21.5`` -> (12.345, {"T_exh_in": "612.3", ...}).

    UTF-8 text, items ``name=value`` separated by ``;``, spaces around items and a final
    newline or ``;`` allowed. The values stay text: each channel checks its own. Raises
    MalformedSample when the datagram is not text, an item has no ``=`` or no name, a name
    comes twice, or the timestamp is missing or not a finite number."""
    if data[:4] == b"RTPS":  # a DDS packet: the bridge's port is one of a ROS domain's
        raise MalformedSample("an RTPS (DDS) packet: the bridge's port is a DDS port of a ROS domain on this host "
                              "(7400 + 250 id + a small offset); give the bridge another port, and keep "
                              "ROS_DOMAIN_ID at 0-101 (above, DDS ports lie in the range port 0 draws from)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise MalformedSample("not UTF-8 text") from None
    items: dict[str, str] = {}
    for item in text.split(";"):
        item = item.strip()
        if not item:
            continue
        name, sep, value = item.partition("=")
        if not sep:
            raise MalformedSample(f"item {item[:40]!r} has no '='")
        name = name.strip()
        if not name:
            raise MalformedSample("an item has no name")
        if name in items:
            raise MalformedSample(f"{name[:40]} is given twice")
        items[name] = value.strip()
    if not items:
        raise MalformedSample("empty")
    raw_t = items.pop(timestamp, None)
    if raw_t is None:
        raise MalformedSample(f"no timestamp {timestamp}=")
    try:
        t = float(raw_t)
    except ValueError:
        raise MalformedSample(f"timestamp {raw_t[:40]!r} is not a number") from None
    if not math.isfinite(t):
        raise MalformedSample(f"timestamp {raw_t[:40]!r} is not finite")
    return t, items


def format_datagram(t: float, values: Mapping[str, float], timestamp: str = "t") -> bytes:
    """The datagram of one sample (what scripts/daq_sender.py sends)."""
    return (";".join([f"{timestamp}={t!r}"] + [f"{k}={v!r}" for k, v in values.items()]) + "\n").encode()


# -- file inputs -------------------------------------------------------------------------

def read_csv(path: str | Path, timestamp: str = "t", channels: Sequence[str] = ()) -> Iterator:
    """Samples of a CSV log: a header row of channel names (one of them the timestamp, in
    seconds), then one sample per row. ``#`` lines are comments; the delimiter is ``,``,
    ``;`` or a tab (from the header). The header is checked at once (InputError naming the
    missing column); a bad row is yielded as a MalformedSample, never skipped unseen."""
    p = Path(path)
    try:
        f = open(p, newline="", encoding="utf-8", errors="replace")
    except FileNotFoundError:
        raise InputError(f"CSV log {path}", "does not exist", "give the path of the DAQ's CSV export") from None
    header: list[str] | None = None
    delim = ","
    lines = iter(f)
    lineno = 0
    for line in lines:
        lineno += 1
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        delim = max((",", ";", "\t"), key=s.count)
        header = [h.strip() for h in s.split(delim)]
        break
    if header is None:
        f.close()
        raise InputError(f"CSV log {path}", "has no header row", f"start with a row such as {timestamp},T_exh_in,...")
    _check_columns(f"CSV log {path}", header, timestamp, channels)
    return _csv_rows(f, lines, lineno, header, delim, timestamp)


def _check_columns(where: str, names: Sequence[str], timestamp: str, channels: Sequence[str]) -> None:
    if timestamp not in names:
        f = _hint(timestamp, names)
        raise InputError(where, f"has no timestamp column {timestamp!r}", f"{f} (or set timestamp: in the map)")
    missing = [c for c in channels if c not in names]
    if missing:
        raise InputError(where, f"has no column for channel(s) {', '.join(missing)} of the map",
                         f"its columns: {', '.join(names)}")


def _csv_rows(f, lines, lineno: int, header: list[str], delim: str, timestamp: str) -> Iterator:
    it = header.index(timestamp)
    n = len(header)
    with f:
        for line in lines:
            lineno += 1
            s = line.strip()
            if not s or s.startswith("#"):
                continue
            cells = [c.strip() for c in s.split(delim)]
            if len(cells) != n:
                yield MalformedSample(f"line {lineno}: {len(cells)} values for {n} columns")
                continue
            try:
                t = float(cells[it])
            except ValueError:
                yield MalformedSample(f"line {lineno}: timestamp {cells[it][:40]!r} is not a number")
                continue
            if not math.isfinite(t):
                yield MalformedSample(f"line {lineno}: timestamp {cells[it][:40]!r} is not finite")
                continue
            yield t, {h: c for k, (h, c) in enumerate(zip(header, cells)) if k != it}


def read_tdms(path: str | Path, timestamp: str = "t", channels: Sequence[str] = (), group: str | None = None) -> Iterator:
    """Samples of an NI TDMS file (npTDMS): the channels of one group (``group``, or the
    first group that has channels), one sample per index. The time is the group's
    ``timestamp`` channel (seconds, or absolute times taken relative to the first), or
    else the waveform properties of the channels (wf_start_offset + i * wf_increment)."""
    import numpy as np
    from nptdms import TdmsFile

    where = f"TDMS file {path}"
    try:
        tdms = TdmsFile.read(str(path))
    except FileNotFoundError:
        raise InputError(where, "does not exist", "give the path of the DAQ's .tdms file") from None
    except Exception as exc:  # noqa: BLE001 - npTDMS raises many kinds on a bad file
        raise InputError(where, f"cannot be read as TDMS ({type(exc).__name__}: {exc})", "") from None
    groups = [g for g in tdms.groups() if g.channels()]
    if not groups:
        raise InputError(where, "has no group with channels", "")
    if group is None:
        grp = groups[0]
    else:
        named = {g.name: g for g in groups}
        if group not in named:
            raise InputError(where, f"has no group {group!r}", f"groups: {', '.join(named)}")
        grp = named[group]
    data = {ch.name: ch for ch in grp.channels()}
    names = list(data)
    missing = [c for c in channels if c not in data]
    if missing:
        raise InputError(f"{where}, group {grp.name}", f"has no channel(s) {', '.join(missing)} of the map",
                         f"its channels: {', '.join(names)}")
    used = [c for c in names if c != timestamp]
    lengths = {c: len(data[c]) for c in names}
    if len(set(lengths.values())) > 1:
        raise InputError(f"{where}, group {grp.name}", "has channels of different lengths: "
                         + ", ".join(f"{c} {n}" for c, n in lengths.items()), "one sample per index in every channel")
    n = next(iter(lengths.values()))
    if timestamp in data:
        raw = data[timestamp][:]
        if np.issubdtype(raw.dtype, np.datetime64):
            times = (raw - raw[0]) / np.timedelta64(1, "ns") * 1e-9
        else:
            times = np.asarray(raw, dtype=float)
    else:
        props = data[used[0]].properties if used else {}
        inc = props.get("wf_increment")
        if inc is None:
            raise InputError(f"{where}, group {grp.name}", f"has no timestamp channel {timestamp!r} and no "
                             "wf_increment property", "write a time channel or waveform channels")
        times = float(props.get("wf_start_offset", 0.0)) + np.arange(n) * float(inc)
    columns = {c: np.asarray(data[c][:], dtype=float) for c in used}
    return _tdms_rows(times, columns)


def _tdms_rows(times, columns) -> Iterator:
    names = list(columns)
    cols = [columns[c].tolist() for c in names]
    for i, t in enumerate(times.tolist()):
        if not math.isfinite(t):
            yield MalformedSample(f"index {i}: timestamp {t!r} is not finite")
            continue
        yield t, {c: col[i] for c, col in zip(names, cols)}


# -- UDP ---------------------------------------------------------------------------------

def open_udp(bind: str = "127.0.0.1", port: int = 0, rcvbuf_bytes: int = 4 << 20) -> socket.socket:
    """A UDP socket bound to (bind, port): 127.0.0.1 unless another address is given
    explicitly; port 0 picks a free one (see ``getsockname()``)."""
    try:
        infos = socket.getaddrinfo(bind, port, type=socket.SOCK_DGRAM)
    except socket.gaierror as exc:
        raise InputError(f"bind address {bind!r}", f"is not an address of this host ({exc.strerror})",
                         "e.g. 127.0.0.1, or the bench network interface's address") from None
    family, _, _, _, addr = infos[0]
    sock = socket.socket(family, socket.SOCK_DGRAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, int(rcvbuf_bytes))
    except OSError:
        pass
    try:
        sock.bind(addr)
    except OSError as exc:
        sock.close()
        raise InputError(f"UDP {bind}:{port}", f"cannot be bound ({exc.strerror})",
                         "another program uses the port, or the address is not on this host") from None
    return sock


def parse_allow_from(value: Any) -> tuple[str, ...]:
    """The allowed source addresses: a list, or a comma-separated string; '' = any."""
    if value is None or value == "" or value == []:
        return ()
    items = value.split(",") if isinstance(value, str) else list(value)
    out = []
    for item in items:
        item = str(item).strip()
        if not item:
            continue
        try:
            infos = socket.getaddrinfo(item, None, type=socket.SOCK_DGRAM)
        except socket.gaierror:
            raise InputError(f"allow_from {item!r}", "is not an address", "give IP addresses, e.g. 192.0.2.10") from None
        out.extend(sorted({i[4][0] for i in infos}))
    return tuple(out)
