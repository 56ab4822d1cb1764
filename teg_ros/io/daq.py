"""The DAQ bridge's core, plain Python (no ROS): a test bench's acquisition as graph steps.

A data acquisition system (DAQ) on an engine test bench samples named channels (exhaust
temperature and mass flow at the TEG inlet, coolant temperature and flow, optionally the
TEG's voltage and current) at its own rate and clock. This module (with daq_input and
daq_map) turns that stream into the fixed-rate steps of the node graph
(teg_ros.ros.nodes.daq publishes them), and nothing it cannot vouch for ever becomes data:

* **Input** (teg_ros.io.daq_input). UDP datagrams, one sample per datagram, in the line
  format of docs/daq.md (``t=12.345;T_exh_in=612.3;m_exh=21.5``: ``parse_datagram``); CSV
  logs (``read_csv``) and NI TDMS files (``read_tdms``, npTDMS), one sample per row.
* **Channel map** (teg_ros.io.daq_map.ChannelMap, YAML, config/daq/*.yaml): which DAQ channel is
  which message field, its unit (converted to the field's SI unit: degC -> K, g/s -> kg/s,
  l/min -> kg/s with a coolant density, mV -> V, kPa -> Pa ...), its valid range, the
  DAQ's sample rate, the resampling (hold or linear) and the bad-input policy. Checked at
  start; every error names the map file, the channel and the fix.
* **Time.** A sample's time is its DAQ timestamp, never its arrival time. Step k of the
  graph is the DAQ time ``t0 + k / rate_hz`` (t0: the first sample, or a given origin);
  each channel is resampled there (hold: the last value at or before; linear: between the
  samples around it) as soon as the stream has passed that time.
* **Bad input** (:class:`DaqProcessor`), each case counted and reported:

  - datagram level (the datagram is dropped): not from an allowed source address,
    oversized, malformed (not text, an item without ``=``, no or a bad timestamp, a
    channel twice), a timestamp equal to the previous one (duplicate) or before it (out
    of order), before the time origin;
  - item level (the item is dropped, the rest of the sample is used): an unknown channel;
  - channel level (the value is dropped): missing from a sample, not a number, NaN or
    infinite, outside the channel's range; a gap in the timestamps (more than 1.5 sample
    periods) counts its missing samples the same way.

  A dropped value is replaced by the channel's last good value for at most
  ``hold_max_samples`` samples in a row; after that the channel is **stale** until a good
  sample comes. A step that needs a stale channel is, by the map's ``on_stale`` policy
  (per channel if wanted), either the end of the run (``stop``: the bridge publishes no
  further step, so no stale value is ever published) or published with the field as NaN
  (``nan``: "not measured at this step", visible in the bag).
"""

from __future__ import annotations

import bisect
import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

from teg_ros.io.daq_input import MalformedSample, parse_datagram
from teg_ros.io.daq_map import Channel, ChannelMap, message_fields

#: A gap is a step between two timestamps longer than this many sample periods.
GAP_PERIODS = 1.5

#: Counters of the datagram / sample level (see the module docstring).
INPUT_COUNTERS = ("received", "accepted", "foreign_source", "oversized", "malformed", "duplicate_timestamp",
                  "out_of_order", "before_start", "unknown_channel", "gaps", "missing_samples")
CHANNEL_COUNTERS = ("good", "missing", "unparseable", "nan", "out_of_range", "held", "stale_episodes")


@dataclass
class ChannelState:
    """One channel's resampling points and its bad-input state.

    ``times``/``values``/``held`` are the points the resampler uses: good samples, the
    held value in place of a dropped one, and NaN markers where the channel went stale."""

    ch: Channel
    times: list[float] = field(default_factory=list)
    values: list[float] = field(default_factory=list)
    held: list[bool] = field(default_factory=list)
    state: str = "waiting"  # waiting (no sample yet), ok, held, stale
    bad_run: int = 0  # dropped samples in a row
    last_good: float | None = None
    last_value: float | None = None  # last good value in SI, for diagnostics
    stale_since: float | None = None
    counts: Counter = field(default_factory=Counter)

    def _point(self, t: float, v: float, held: bool) -> None:
        h = self.held
        if held and len(h) >= 2 and h[-1] and h[-2] and self.values[-1] == v:
            self.times[-1] = t  # a held run is one flat segment: its first and last points
            return
        self.times.append(t)
        self.values.append(v)
        self.held.append(held)

    def good(self, t: float, v: float) -> None:
        self.counts["good"] += 1
        self.bad_run = 0
        self.state = "ok"
        self.last_good = v
        self.last_value = v
        self.stale_since = None
        self._point(t, v, False)

    def bad(self, t: float, hold_max: int) -> None:
        """A dropped sample at time ``t``: held (the last good value) or, past the budget, stale."""
        if self.state == "stale":
            return
        if self.last_good is not None and self.bad_run < hold_max:
            self.bad_run += 1
            self.counts["held"] += 1
            self.state = "held"
            self._point(t, self.last_good, True)
        else:
            self._mark_stale(t)

    def bad_span(self, t_first: float, period: float, n: int, hold_max: int) -> None:
        """``n`` missing samples at t_first, t_first + period, ... (a gap)."""
        if self.state == "stale" or n <= 0:
            return
        room = hold_max - self.bad_run if self.last_good is not None else 0
        held = min(n, room)
        if held > 0:
            self.bad_run += held
            self.counts["held"] += held
            self.state = "held"
            self._point(t_first, self.last_good, True)  # type: ignore[arg-type]
            if held > 1:
                self._point(t_first + (held - 1) * period, self.last_good, True)  # type: ignore[arg-type]
        if n > room:
            self._mark_stale(t_first + room * period)

    def _mark_stale(self, t: float) -> None:
        self.state = "stale"
        self.stale_since = t
        self.counts["stale_episodes"] += 1
        self.times.append(t)
        self.values.append(math.nan)
        self.held.append(False)

    def value_at(self, tau: float, linear: bool) -> tuple[float, bool]:
        """(SI value, held) at DAQ time tau; NaN if stale there. tau must be covered."""
        times = self.times
        i = bisect.bisect_right(times, tau) - 1
        if i < 0:
            return math.nan, False
        v = self.values[i]
        if v != v:  # NaN marker: stale
            return math.nan, False
        if not linear or times[i] == tau:
            return v, self.held[i]
        if i + 1 >= len(times):
            return v, True  # the stream passed tau with this channel held (silence)
        w = self.values[i + 1]
        if w != w:
            return v, True  # stale after tau: hold the last value up to it
        t0, t1 = times[i], times[i + 1]
        return v + (w - v) * ((tau - t0) / (t1 - t0)), self.held[i] or self.held[i + 1]

    def stale_from(self, tau: float) -> float | None:
        """When the stale stretch around tau began (its marker), None if not stale there."""
        i = bisect.bisect_right(self.times, tau) - 1
        return self.times[i] if i >= 0 and self.values[i] != self.values[i] else None

    def prune(self, tau_next: float) -> None:
        """Drop the points no later step can use."""
        i = bisect.bisect_right(self.times, tau_next) - 1
        if i > 64:
            del self.times[:i], self.values[:i], self.held[:i]


@dataclass
class StepValues:
    """One step of the bench: every field of every DAQ topic (SI; NaN = not measured)."""

    step: int
    daq_time_s: float
    values: dict[str, dict[str, float]]
    held: tuple[str, ...] = ()  # channels whose value came from a held sample
    stale: tuple[str, ...] = ()  # channels stale at this step (on_stale: nan)


class DaqProcessor:
    """Samples in (any order, any quality), steps out. Not thread-safe: lock around it.

    ``rate_hz``: the graph's step rate (may be set later with :meth:`set_rate`, before the
    first step, with the run's step count: silence after the run's last step is no gap). ``time_origin``: the DAQ time of step 0; None takes the first accepted
    sample's time. ``allow_from``: source addresses accepted (empty: any).
    ``max_datagram_bytes``: larger datagrams are dropped. Feed with :meth:`feed_datagram`
    or :meth:`feed_sample`; take the steps with :meth:`pop_steps`."""

    def __init__(self, cmap: ChannelMap, rate_hz: float | None = None, *, time_origin: float | None = None,
                 allow_from: Sequence[str] = (), max_datagram_bytes: int = 4096, accepting: bool = True) -> None:
        self.cmap = cmap
        self.rate_hz = rate_hz
        self.t0 = time_origin
        self.fixed_origin = time_origin is not None
        self.allow_from = frozenset(allow_from)
        self.max_datagram_bytes = int(max_datagram_bytes)
        self.accepting = accepting
        self.period = 1.0 / cmap.sample_rate_hz
        self.linear = cmap.resample == "linear"
        self.counts: Counter = Counter()
        self.channels = {name: ChannelState(ch) for name, ch in cmap.channels.items()}
        self._chan_items = list(self.channels.items())
        self.unknown_names: list[str] = []
        self.last_malformed: str | None = None
        self.t_last: float | None = None  # last accepted sample
        self.t_stream: float = -math.inf  # nothing at or before this time can still come
        self.missing_done = 0  # missing samples already accounted after t_last (silence)
        self.n_steps: int | None = None  # the run's steps, when known (set_rate)
        self.next_step = 0
        self.held_steps = 0
        self.stale_steps = 0
        self.stopped: str | None = None
        self.ended = False
        self._fields = message_fields()
        self._by_field = cmap.by_field()

    # -- input --

    def start(self) -> None:
        """Begin accepting samples (the graph's step 0 is there); earlier ones were before_start."""
        self.accepting = True

    def set_rate(self, rate_hz: float, n_steps: int | None = None) -> None:
        if self.next_step and rate_hz != self.rate_hz:
            raise ValueError("the step rate cannot change after the first step")
        self.rate_hz = float(rate_hz)
        self.n_steps = n_steps

    def feed_datagram(self, data: bytes, addr: Any = None) -> None:
        self.counts["received"] += 1
        if self.allow_from and (addr is None or addr[0] not in self.allow_from):
            self.counts["foreign_source"] += 1
            return
        if len(data) > self.max_datagram_bytes:
            self.counts["oversized"] += 1
            return
        try:
            t, items = parse_datagram(data, self.cmap.timestamp)
        except MalformedSample as exc:
            self.counts["malformed"] += 1
            self.last_malformed = str(exc)
            return
        self.feed_sample(t, items, counted=True)

    def feed_row(self, row: Any) -> None:
        """A file reader's item: a sample tuple or a MalformedSample."""
        self.counts["received"] += 1
        if isinstance(row, MalformedSample):
            self.counts["malformed"] += 1
            self.last_malformed = str(row)
            return
        self.feed_sample(row[0], row[1], counted=True)

    def feed_sample(self, t: float, items: Mapping[str, Any], counted: bool = False) -> None:
        if not counted:
            self.counts["received"] += 1
        if not self.accepting:
            self.counts["before_start"] += 1
            return
        if self.t0 is None:
            self.t0 = t
        elif t < self.t0:
            self.counts["before_start"] += 1
            return
        last = self.t_last
        if last is not None:
            if t == last:
                self.counts["duplicate_timestamp"] += 1
                return
            if t < last or t <= self.t_stream:
                self.counts["out_of_order"] += 1
                return
            missing = int(round((t - last) * self.cmap.sample_rate_hz)) - 1 if t - last > GAP_PERIODS * self.period \
                else 0
            if missing > self.missing_done:
                self._account_missing(last, missing)
        elif t <= self.t_stream:
            self.counts["out_of_order"] += 1
            return
        self.counts["accepted"] += 1
        hold_max = self.cmap.hold_max_samples
        for name, cs in self._chan_items:
            token = items.get(name)
            if token is None:
                cs.counts["missing"] += 1
                cs.bad(t, hold_max)
                continue
            ch = cs.ch
            if isinstance(token, str):
                try:
                    x = float(token)
                except ValueError:
                    cs.counts["unparseable"] += 1
                    cs.bad(t, hold_max)
                    continue
            else:
                x = float(token)
            if not math.isfinite(x):
                cs.counts["nan"] += 1
                cs.bad(t, hold_max)
                continue
            x = x * ch.scale + ch.offset
            if not ch.low <= x <= ch.high:
                cs.counts["out_of_range"] += 1
                cs.bad(t, hold_max)
                continue
            cs.good(t, x * ch.si_scale + ch.si_offset)
        channels = self.channels
        for k in items:
            if k not in channels:
                self.counts["unknown_channel"] += 1
                if len(self.unknown_names) < 16 and k[:40] not in self.unknown_names:
                    self.unknown_names.append(k[:40])
        self.t_last = t
        self.t_stream = t
        self.missing_done = 0

    def _account_missing(self, last: float, upto: int, count: bool = True) -> None:
        """Missing samples missing_done+1 .. upto after the sample at ``last`` (a gap)."""
        n = upto - self.missing_done
        if count:
            if self.missing_done == 0:
                self.counts["gaps"] += 1
            self.counts["missing_samples"] += n
        first = last + (self.missing_done + 1) * self.period
        for cs in self.channels.values():
            cs.bad_span(first, self.period, n, self.cmap.hold_max_samples)
        self.missing_done = upto

    def silence(self, t_now: float) -> None:
        """No sample has come although the DAQ clock is now at least ``t_now`` (estimated
        by the caller from the wall clock): the samples due up to then are missing, and
        none at or before ``t_now`` will be accepted any more."""
        if self.t_last is None or t_now <= self.t_stream:
            return
        t_end = self._run_end()
        if self.t_stream >= t_end:
            return  # the stream covered the run's last step: a DAQ stopped after it leaves no gap in the run
        t_count = min(t_now, t_end)  # count only the samples due within the run
        missing = int(math.floor((t_count - self.t_last) * self.cmap.sample_rate_hz + 1e-9))
        if (t_count - self.t_last) > GAP_PERIODS * self.period and missing > self.missing_done:
            self._account_missing(self.t_last, missing)
        self.t_stream = t_now

    def _run_end(self) -> float:
        """The DAQ time of the run's last step (inf while the run's length or origin is unknown)."""
        if self.n_steps is None or self.t0 is None or self.rate_hz is None:
            return math.inf
        return self.step_time(self.n_steps - 1)

    def end_of_input(self) -> None:
        """The input is over (end of a file): every later sample is missing."""
        if self.ended:
            return
        self.ended = True
        if self.t_last is not None:
            hold = self.cmap.hold_max_samples
            self._account_missing(self.t_last, self.missing_done + hold + 1, count=False)
        self.t_stream = math.inf

    # -- output --

    def step_time(self, k: int) -> float:
        return self.t0 + k / self.rate_hz  # type: ignore[operator]

    def pop_steps(self, max_step: int | None = None) -> list[StepValues]:
        """Every step up to ``max_step`` (inclusive; None: no limit) that the stream has
        covered, in order. At the first step a channel with ``on_stale: stop`` is stale at,
        :attr:`stopped` is set (the reason) and no step from there on is ever returned."""
        out: list[StepValues] = []
        if self.stopped or self.t0 is None or self.rate_hz is None:
            return out
        while max_step is None or self.next_step <= max_step:
            k = self.next_step
            tau = self.step_time(k)
            if tau > self.t_stream:
                break
            step = self._step(k, tau)
            if step is None:
                break
            out.append(step)
            self.next_step = k + 1
            nxt = self.step_time(k + 1)
            for cs in self._chan_items:
                cs[1].prune(nxt)
        return out

    def _step(self, k: int, tau: float) -> StepValues | None:
        values = {t: {f: math.nan for f in self._fields[t]} for t in self.cmap.topics}
        for fname, v in self.cmap.constants.items():
            topic, attr = fname.split(".", 1)
            values[topic][attr] = v
        held, stale = [], []
        for name, cs in self.channels.items():
            v, was_held = cs.value_at(tau, self.linear)
            ch = cs.ch
            if v != v:
                if ch.on_stale == "stop":
                    since = cs.stale_from(tau)
                    why = f", since {since:.6g} s" if since is not None else ""
                    if self.ended and self.t_last is not None and tau > self.t_last:
                        why += f"; the input ended at {self.t_last:.6g} s"
                    self.stopped = (f"channel {name} ({ch.topic}.{ch.field}) is stale at step {k} (DAQ time "
                                    f"{tau:.6g} s{why}): on_stale is stop, so no further step is published")
                    return None
                stale.append(name)
            elif was_held:
                held.append(name)
            values[ch.topic][ch.field] = v
        teg = values.get("/teg")
        if teg is not None and "/teg.power_out_w" not in self._by_field and "/teg.power_out_w" not in self.cmap.constants:
            teg["power_out_w"] = teg["voltage_v"] * teg["current_a"]
        if held:
            self.held_steps += 1
        if stale:
            self.stale_steps += 1
        return StepValues(k, tau, values, tuple(held), tuple(stale))

    # -- reporting --

    def report(self) -> dict[str, Any]:
        """Every counter and channel state, as plain data (diagnostics, the report file)."""
        return {
            "input": {c: int(self.counts[c]) for c in INPUT_COUNTERS},
            "dropped": int(sum(self.counts[c] for c in ("foreign_source", "oversized", "malformed",
                                                        "duplicate_timestamp", "out_of_order", "before_start"))),
            "unknown_channels": list(self.unknown_names),
            "last_malformed": self.last_malformed,
            "time_origin_s": self.t0,
            "last_sample_s": self.t_last,
            "steps": {"published": self.next_step, "held": self.held_steps, "stale": self.stale_steps},
            "stopped": self.stopped,
            "ended": self.ended,
            "channels": {name: {"field": f"{cs.ch.topic}.{cs.ch.field}", "state": cs.state,
                                "last_value_si": cs.last_value, "stale_since_s": cs.stale_since,
                                **{c: int(cs.counts[c]) for c in CHANNEL_COUNTERS}}
                         for name, cs in self.channels.items()},
        }
