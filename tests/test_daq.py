"""teg_ros.io.daq without ROS: the datagram format, the channel map and its errors, units,
resampling, and the bad-input policy (drop, hold at most N samples, then stale; stop or NaN).
"""

from __future__ import annotations

import copy
import math
import random
import socket
from pathlib import Path

import numpy as np
import pytest

from teg_ros.io import daq, daq_input, daq_map
from teg_ros.errors import InputError

REPO = Path(__file__).resolve().parent.parent

BASE_MAP = {
    "sample_rate_hz": 10,
    "timestamp": "t",
    "resample": "linear",
    "hold_max_samples": 2,
    "on_stale": "stop",
    "channels": {
        "T": {"field": "/exhaust.teg_inlet_temp_k", "unit": "degC", "range": [0, 1000]},
        "m": {"field": "/exhaust.mass_flow_kg_s", "unit": "g/s", "range": [0, 200]},
        "Tc": {"field": "/coolant.teg_coolant_inlet_temp_k", "unit": "K", "range": [200, 400]},
        "Q": {"field": "/coolant.teg_coolant_mass_flow_kg_s", "unit": "l/min", "density_kg_m3": 1000,
              "range": [0, 100]},
    },
}
GOOD = {"T": 500.0, "m": 20.0, "Tc": 350.0, "Q": 12.0}


def cmap(**changes) -> daq_map.ChannelMap:
    data = copy.deepcopy(BASE_MAP)
    data.update(changes)
    return daq_map.ChannelMap.from_dict(data, "test map")


def feed(proc: daq.DaqProcessor, t: float, **values) -> None:
    proc.feed_datagram(daq_input.format_datagram(t, {**GOOD, **values}), ("127.0.0.1", 1))


# -- the datagram format -------------------------------------------------------------------

def test_parse_datagram():
    t, items = daq_input.parse_datagram(b" t=12.345 ; T_exh_in=612.3;m_exh = 21.5;\n")
    assert t == 12.345 and items == {"T_exh_in": "612.3", "m_exh": "21.5"}
    t, items = daq_input.parse_datagram(b"time=1e3;a=x", "time")
    assert t == 1000.0 and items == {"a": "x"}  # values stay text: each channel checks its own


@pytest.mark.parametrize("data, why", [
    (b"\xff\xfet=1;a=2", "not UTF-8"),
    (b"", "empty"),
    (b" ; ;\n", "empty"),
    (b"t=1;abc", "has no '='"),
    (b"t=1;=5", "no name"),
    (b"t=1;a=1;a=2", "given twice"),
    (b"a=1;b=2", "no timestamp"),
    (b"t=x;a=1", "not a number"),
    (b"t=nan;a=1", "not finite"),
    (b"t=inf;a=1", "not finite"),
    # the head of a Fast DDS participant announcement (RTPS 2.3, vendor 01.0f), as a bridge
    # on port 0 in domain 118 once received on port 36918, that domain's unicast port
    (b"RTPS\x02\x03\x01\x0f\x01\x0f\xa4\x1b\x00\x00", r"RTPS \(DDS\) packet.*ROS_DOMAIN_ID at 0-101"),
])
def test_parse_datagram_malformed(data, why):
    with pytest.raises(daq_input.MalformedSample, match=why):
        daq_input.parse_datagram(data)


def test_format_datagram_roundtrip():
    t, items = daq_input.parse_datagram(daq_input.format_datagram(0.1 + 0.2, {"a": 1 / 3, "b": -0.0}))
    assert t == 0.1 + 0.2 and float(items["a"]) == 1 / 3 and items["b"] == "-0.0"


# -- the channel map -----------------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(p.name for p in (REPO / "config" / "daq").glob("*.yaml")))
def test_shipped_maps_load(name):
    m = daq_map.ChannelMap.load(REPO / "config" / "daq" / name)
    fields = set(m.by_field()) | set(m.constants)
    assert set(daq_map.REQUIRED_FIELDS) <= fields
    assert m.topics[:2] == ("/exhaust", "/coolant")


def test_units_to_si():
    m = cmap(channels={
        **BASE_MAP["channels"],
        "F": {"field": "/exhaust.cylinder_out_temp_k", "unit": "degF", "range": [0, 2000]},
        "P": {"field": "/teg.pressure_drop_pa", "unit": "mbar", "range": [0, 100]},
        "U": {"field": "/teg.voltage_v", "unit": "mV", "range": [0, 60000]},
        "I": {"field": "/teg.current_a", "unit": "A", "range": [0, 40], "scale": 2.0, "offset": 1.0},
        "th": {"field": "/coolant.thermostat_opening", "unit": "%", "range": [0, 100]},
    })
    ch = m.channels
    assert ch["T"].to_si(500.0) == 500.0 + 273.15
    assert ch["m"].to_si(20.0) == pytest.approx(0.020)
    assert ch["Q"].to_si(12.0) == pytest.approx(12.0 / 60.0 / 1000.0 * 1000.0)  # l/min at 1000 kg/m3 -> kg/s
    assert ch["F"].to_si(212.0) == pytest.approx(373.15)
    assert ch["P"].to_si(9.0) == pytest.approx(900.0)
    assert ch["U"].to_si(1500.0) == pytest.approx(1.5)
    assert ch["th"].to_si(50.0) == pytest.approx(0.5)
    assert m.measured_teg and m.topics == ("/exhaust", "/coolant", "/teg")
    proc = daq.DaqProcessor(m, 10.0)
    for k in range(3):
        feed(proc, k / 10, F=212.0, P=9.0, U=1500.0, I=3.0, th=50.0)
    s = proc.pop_steps()[0]
    assert s.values["/teg"]["current_a"] == 7.0  # raw * scale + offset, then the unit
    assert s.values["/teg"]["power_out_w"] == pytest.approx(1.5 * 7.0)  # V * I when not mapped
    assert math.isnan(s.values["/teg"]["hot_side_temp_max_k"])  # not measured
    assert s.values["/coolant"]["thermostat_opening"] == pytest.approx(0.5)


def _with(path, value):
    data = copy.deepcopy(BASE_MAP)
    node = data
    keys = path.split("/")
    for k in keys[:-1]:
        node = node[k]
    if value is KeyError:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return data


@pytest.mark.parametrize("path, value, words", [
    ("sample_rate", 10, ["sample_rate", "did you mean sample_rate_hz"]),
    ("sample_rate_hz", 0, ["sample_rate_hz", "must be positive"]),
    ("sample_rate_hz", "fast", ["sample_rate_hz", "must be a number"]),
    ("resample", "cubic", ["resample", "hold or linear"]),
    ("hold_max_samples", -1, ["hold_max_samples", ">= 0"]),
    ("hold_max_samples", 1.5, ["hold_max_samples", "whole number"]),
    ("on_stale", "ignore", ["on_stale", "stop or nan"]),
    ("timestamp", "T", ["channels.T", "name of the timestamp"]),
    ("channels", {}, ["channels", "must map"]),
    ("channels/T/field", "/exhaust.inlet_temp_k", ["channels.T.field", "did you mean /exhaust.teg_inlet_temp_k"]),
    ("channels/T/feild", 1, ["channels.T.feild", "not a key", "did you mean field"]),
    ("channels/T/unit", "kelvin", ["channels.T.unit", "'kelvin' is not a unit of temperature", "degC"]),
    ("channels/T/unit", KeyError, ["channels.T.unit", "missing"]),
    ("channels/m/unit", "l/min", ["channels.m.density_kg_m3", "is needed to turn l/min into kg/s"]),
    ("channels/Q/density_kg_m3", -3, ["channels.Q.density_kg_m3", "must be positive"]),
    ("channels/T/density_kg_m3", 1000, ["channels.T.density_kg_m3", "only for volume flows"]),
    ("channels/T/range", KeyError, ["channels.T.range", "is missing"]),
    ("channels/T/range", [5, 5], ["channels.T.range", "is empty"]),
    ("channels/T/range", [0, "hot"], ["channels.T.range", "must be a number"]),
    ("channels/T/on_stale", "maybe", ["channels.T.on_stale", "stop or nan"]),
    ("channels/m/field", "/exhaust.teg_inlet_temp_k", ["channels.m.field", "already given by channel T"]),
    ("channels/Tc", KeyError, ["channels", "no channel for /coolant.teg_coolant_inlet_temp_k"]),
    ("channels/x y", {"field": "/teg.voltage_v", "unit": "V", "range": [0, 1]}, ["channels.x y", "not a valid"]),
    ("channels/U", {"field": "/teg.voltage_v", "unit": "V", "range": [0, 60]},
     ["/teg.pressure_drop_pa", "is needed when the map gives /teg fields"]),
    ("constants", {"/teg.pressure_drop_pa": 900}, ["/teg", "needs power_out_w, or voltage_v and current_a"]),
    ("constants", {"/exhaust.teg_inlet_temp_k": 900}, ["constants./exhaust.teg_inlet_temp_k", "also given by channel T"]),
    ("constants", {"/exhaust.nothing": 1}, ["constants./exhaust.nothing", "not a field"]),
])
def test_map_errors_are_named(path, value, words):
    with pytest.raises(InputError) as err:
        daq_map.ChannelMap.from_dict(_with(path, value), "bench.yaml")
    text = str(err.value)
    assert text.startswith("bench.yaml"), text
    for w in words:
        assert w in text, text


def test_map_file_errors(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        daq_map.ChannelMap.load(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("channels: [unclosed\n")
    with pytest.raises(InputError, match="not valid YAML"):
        daq_map.ChannelMap.load(bad)
    bad.write_text("- a list\n")
    with pytest.raises(InputError, match="must be a mapping"):
        daq_map.ChannelMap.load(bad)


# -- resampling ------------------------------------------------------------------------------

def test_linear_resampling_between_samples():
    m = cmap(sample_rate_hz=4)
    proc = daq.DaqProcessor(m, 10.0, time_origin=0.0)
    for k in range(6):  # T ramps 2 degC per 0.25 s sample
        feed(proc, k * 0.25, T=400.0 + 2.0 * k)
    steps = proc.pop_steps()
    assert [s.step for s in steps] == list(range(13))  # covered up to t = 1.25 s
    for s in steps:
        tau = s.step / 10.0
        assert s.daq_time_s == tau
        assert s.values["/exhaust"]["teg_inlet_temp_k"] == pytest.approx(400.0 + 8.0 * tau + 273.15, abs=1e-9)
        assert s.values["/coolant"]["teg_coolant_mass_flow_kg_s"] == pytest.approx(0.2)
        assert not s.held and not s.stale


def test_hold_resampling_takes_the_last_sample():
    proc = daq.DaqProcessor(cmap(resample="hold", sample_rate_hz=4), 10.0, time_origin=0.0)
    for k in range(5):
        feed(proc, k * 0.25, T=400.0 + k)
    got = [s.values["/exhaust"]["teg_inlet_temp_k"] - 273.15 for s in proc.pop_steps()]
    assert got == pytest.approx([400, 400, 400, 401, 401, 402, 402, 402, 403, 403, 404])


def test_a_step_waits_until_the_stream_passed_it():
    proc = daq.DaqProcessor(cmap(), 10.0)
    feed(proc, 5.0)
    assert [s.step for s in proc.pop_steps()] == [0]  # the first sample is step 0 (time_origin first)
    feed(proc, 5.1)
    feed(proc, 5.15)  # 1.5 periods would be a gap; 0.05 s is not
    assert [s.step for s in proc.pop_steps()] == [1]
    assert proc.pop_steps() == []
    feed(proc, 5.25)
    assert [s.step for s in proc.pop_steps(max_step=1)] == []  # limited by the graph's player
    assert [s.step for s in proc.pop_steps(max_step=5)] == [2]


# -- the bad-input policy ----------------------------------------------------------------------

@pytest.mark.parametrize("bad, counter", [("nan", "nan"), ("inf", "nan"), ("-1e9", "out_of_range"),
                                          ("2000", "out_of_range"), ("12,5", "unparseable"), (None, "missing")])
def test_bad_values_are_held_then_stale_then_stop(bad, counter):
    proc = daq.DaqProcessor(cmap(hold_max_samples=2, resample="hold"), 10.0, time_origin=0.0)
    feed(proc, 0.0, T=500.0)
    for k in range(1, 5):  # four bad samples of T: two held, then stale
        values = {**GOOD}
        if bad is None:
            del values["T"]
        else:
            values["T"] = bad
        proc.feed_datagram(daq_input.format_datagram(k / 10, values).replace(b"'", b""), ("127.0.0.1", 1))
    steps = proc.pop_steps()
    assert [s.step for s in steps] == [0, 1, 2]
    assert [s.values["/exhaust"]["teg_inlet_temp_k"] for s in steps] == [773.15] * 3  # the last good value
    assert [s.held for s in steps] == [(), ("T",), ("T",)]
    assert proc.stopped and "channel T (/exhaust.teg_inlet_temp_k) is stale at step 3" in proc.stopped
    feed(proc, 0.5, T=501.0)  # good again, but the run has stopped: nothing after
    assert proc.pop_steps() == []
    rep = proc.report()
    assert rep["channels"]["T"][counter] == 4
    assert rep["channels"]["T"]["held"] == 2 and rep["channels"]["T"]["stale_episodes"] == 1
    assert rep["steps"] == {"published": 3, "held": 2, "stale": 0}
    assert rep["channels"]["m"]["good"] == 6


def test_on_stale_nan_publishes_nan_and_recovers():
    data = copy.deepcopy(BASE_MAP)
    data["channels"]["T"]["on_stale"] = "nan"
    proc = daq.DaqProcessor(daq_map.ChannelMap.from_dict(data), 10.0, time_origin=0.0)
    feed(proc, 0.0, T=500.0)
    for k in range(1, 5):
        feed(proc, k / 10, T="nan")
    for k in range(5, 8):
        feed(proc, k / 10, T=510.0)
    steps = proc.pop_steps()
    t_exh = [s.values["/exhaust"]["teg_inlet_temp_k"] for s in steps]
    assert t_exh[:3] == [773.15] * 3
    assert all(math.isnan(v) for v in t_exh[3:5])  # stale: NaN, never a made-up value
    assert [s.stale for s in steps[3:5]] == [("T",), ("T",)]
    assert t_exh[5:] == [783.15] * 3 and proc.stopped is None
    assert proc.report()["steps"]["stale"] == 2


def test_datagram_level_drops_are_counted_and_never_used():
    proc = daq.DaqProcessor(cmap(), 10.0, time_origin=0.0, allow_from=("127.0.0.1",), max_datagram_bytes=200)
    feed(proc, 0.0, T=500.0)
    feed(proc, 0.1, T=501.0)
    feed(proc, 0.1, T=999.0)  # duplicate timestamp
    feed(proc, 0.05, T=999.0)  # out of order
    proc.feed_datagram(daq_input.format_datagram(0.2, {**GOOD, "T": 999.0}), ("10.1.2.3", 5))  # foreign source
    proc.feed_datagram(daq_input.format_datagram(0.2, {**GOOD, "T": 999.0, "pad": "x" * 300}), ("127.0.0.1", 1))
    proc.feed_datagram(b"t=0.2;T=999;garbage", ("127.0.0.1", 1))  # malformed
    feed(proc, 0.2, T=502.0, extra=1.0, other=2.0)  # unknown channels: dropped, the rest used
    assert [s.values["/exhaust"]["teg_inlet_temp_k"] - 273.15 for s in proc.pop_steps()] == \
        pytest.approx([500.0, 501.0, 502.0])
    rep = proc.report()
    assert rep["input"] == {"received": 8, "accepted": 3, "foreign_source": 1, "oversized": 1, "malformed": 1,
                            "duplicate_timestamp": 1, "out_of_order": 1, "before_start": 0, "unknown_channel": 2,
                            "gaps": 0, "missing_samples": 0}
    assert rep["dropped"] == 5 and rep["unknown_channels"] == ["extra", "other"]
    assert "no '='" in rep["last_malformed"]


def test_before_start_and_fixed_origin():
    proc = daq.DaqProcessor(cmap(), 10.0, accepting=False)
    feed(proc, 0.0)
    proc.start()
    feed(proc, 3.0)
    assert proc.t0 == 3.0 and proc.counts["before_start"] == 1
    proc = daq.DaqProcessor(cmap(), 10.0, time_origin=1.0)
    feed(proc, 0.5)
    feed(proc, 1.0)
    assert proc.counts["before_start"] == 1 and [s.daq_time_s for s in proc.pop_steps()] == [1.0]


def test_gaps_within_the_budget_are_held_beyond_stale():
    proc = daq.DaqProcessor(cmap(hold_max_samples=3, resample="hold"), 10.0, time_origin=0.0)
    feed(proc, 0.0, T=500.0)
    feed(proc, 0.4, T=504.0)  # 3 samples missing: held
    steps = proc.pop_steps()
    assert [s.values["/exhaust"]["teg_inlet_temp_k"] - 273.15 for s in steps] == pytest.approx([500] * 4 + [504])
    assert [bool(s.held) for s in steps] == [False, True, True, True, False]
    assert proc.report()["input"]["gaps"] == 1 and proc.report()["input"]["missing_samples"] == 3
    feed(proc, 1.0, T=510.0)  # 5 missing: 3 held, stale from the 4th (t = 0.8)
    steps = proc.pop_steps()
    assert [s.step for s in steps] == [5, 6, 7] and proc.stopped and "since 0.8 s" in proc.stopped


def test_silence_advances_the_stream_and_goes_stale():
    proc = daq.DaqProcessor(cmap(hold_max_samples=2, resample="hold"), 10.0, time_origin=0.0)
    feed(proc, 0.0)
    feed(proc, 0.1)
    proc.silence(0.15)  # not yet a gap
    assert [s.step for s in proc.pop_steps()] == [0, 1]
    proc.silence(0.6)  # nothing came for 0.5 s of DAQ time: 2 held, stale from 0.4
    steps = proc.pop_steps()
    assert [s.step for s in steps] == [2, 3] and all(s.held for s in steps)
    assert proc.stopped and "since 0.4 s" in proc.stopped
    feed(proc, 0.55)  # the stream passed it already
    assert proc.counts["out_of_order"] == 1


def test_silence_after_the_runs_last_step_is_no_gap():
    """A DAQ that stops once it has sent the run's last step leaves no gap, however late the
    graph pumps; silence that begins within the run counts only the samples due in it."""
    proc = daq.DaqProcessor(cmap(hold_max_samples=2, resample="hold"), time_origin=0.0)
    proc.set_rate(10.0, n_steps=3)  # steps at 0.0, 0.1, 0.2
    for k in range(4):
        feed(proc, k / 10)
    proc.silence(2.5)  # 2.2 s of silence after the last sample, all of it after the run
    assert proc.counts["gaps"] == 0 and proc.counts["missing_samples"] == 0
    assert [s.step for s in proc.pop_steps(2)] == [0, 1, 2] and not proc.stopped

    short = daq.DaqProcessor(cmap(hold_max_samples=2, resample="hold"), time_origin=0.0)
    short.set_rate(10.0, n_steps=6)  # the last step at 0.5 s
    feed(short, 0.0)
    feed(short, 0.1)
    short.silence(3.0)  # the samples of 0.2 .. 0.5 s are missing; those after the run are not counted
    assert short.counts["gaps"] == 1 and short.counts["missing_samples"] == 4


def test_end_of_input_holds_then_stops():
    proc = daq.DaqProcessor(cmap(hold_max_samples=2, resample="linear"), 10.0, time_origin=0.0)
    for k in range(3):
        feed(proc, k / 10, T=500.0 + k)
    proc.end_of_input()
    steps = proc.pop_steps()
    assert [s.step for s in steps] == [0, 1, 2, 3, 4]
    assert [s.values["/exhaust"]["teg_inlet_temp_k"] - 273.15 for s in steps] == pytest.approx([500, 501, 502, 502, 502])
    assert proc.stopped and "the input ended at 0.2 s" in proc.stopped


def test_fuzzed_datagrams_never_raise_and_are_all_accounted():
    rng = random.Random(5)
    proc = daq.DaqProcessor(cmap(), 10.0, max_datagram_bytes=256)
    good = daq_input.format_datagram(0.0, GOOD)
    for k in range(3000):
        kind = k % 3
        if kind == 0:
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 300)))
        elif kind == 1:  # a good datagram with random bytes changed
            data = bytearray(daq_input.format_datagram(k * 0.01, GOOD))
            for _ in range(rng.randrange(1, 4)):
                data[rng.randrange(len(data))] = rng.randrange(256)
            data = bytes(data)
        else:
            data = good.replace(b"t=0.0", f"t={k * 0.01!r}".encode())
        proc.feed_datagram(data, ("127.0.0.1", 1))
        for s in proc.pop_steps():
            for topic in s.values.values():
                for v in topic.values():
                    assert v != v or np.isfinite(v)
    rep = proc.report()["input"]
    assert rep["received"] == 3000
    assert rep["received"] == rep["accepted"] + proc.report()["dropped"]
    # a changed digit of a timestamp can jump the stream ahead: later samples are then out of order
    assert rep["accepted"] >= 300 and rep["malformed"] > 500 and rep["out_of_order"] > 0


# -- files -----------------------------------------------------------------------------------

def test_read_csv(tmp_path):
    log = tmp_path / "log.csv"
    log.write_text("# bench log\ntime;T;m;Tc;Q;note\n0.0;500;20;350;12;a\n0.1;501;20;350\n0.2;x;20;350;12;b\n"
                   "zz;1;2;3;4;5\n\n0.3;503;20;350;12;c\n")
    rows = list(daq_input.read_csv(log, "time", ["T", "m", "Tc", "Q"]))
    assert rows[0] == (0.0, {"T": "500", "m": "20", "Tc": "350", "Q": "12", "note": "a"})
    assert isinstance(rows[1], daq_input.MalformedSample) and "line 4: 4 values for 6 columns" in str(rows[1])
    assert rows[2][1]["T"] == "x"  # a bad value is the channel's to judge
    assert isinstance(rows[3], daq_input.MalformedSample) and "timestamp 'zz'" in str(rows[3])
    assert rows[4][0] == 0.3
    proc = daq.DaqProcessor(cmap(timestamp="time"), 10.0)
    for row in daq_input.read_csv(log, "time"):
        proc.feed_row(row)
    rep = proc.report()
    assert rep["input"]["malformed"] == 2 and rep["channels"]["T"]["unparseable"] == 1
    assert rep["input"]["unknown_channel"] == 3  # the note column, once per sample


def test_read_csv_checks_the_header(tmp_path):
    log = tmp_path / "log.csv"
    log.write_text("tim,T,m\n0,1,2\n")
    with pytest.raises(InputError, match="has no timestamp column 'time'.*did you mean tim"):
        daq_input.read_csv(log, "time")
    with pytest.raises(InputError, match=r"no column for channel\(s\) Tc, Q of the map"):
        daq_input.read_csv(log, "tim", ["T", "m", "Tc", "Q"])
    with pytest.raises(InputError, match="does not exist"):
        daq_input.read_csv(tmp_path / "none.csv")


def test_read_tdms_time_channel_and_waveform(tmp_path):
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    path = tmp_path / "run.tdms"
    t = np.arange(5) * 0.1
    with TdmsWriter(str(path)) as w:
        w.write_segment([RootObject(), GroupObject("bench"),
                         ChannelObject("bench", "t", t),
                         ChannelObject("bench", "T", 500.0 + t),
                         ChannelObject("bench", "m", np.full(5, 20.0))])
        w.write_segment([GroupObject("wave"),
                         ChannelObject("wave", "T", np.array([1.0, 2.0, 3.0]),
                                       properties={"wf_increment": 0.5, "wf_start_offset": 10.0})])
    rows = list(daq_input.read_tdms(path, "t", ["T", "m"]))
    assert [r[0] for r in rows] == t.tolist() and rows[2][1] == {"T": 500.0 + t[2], "m": 20.0}
    rows = list(daq_input.read_tdms(path, "t", ["T"], group="wave"))
    assert rows == [(10.0, {"T": 1.0}), (10.5, {"T": 2.0}), (11.0, {"T": 3.0})]
    with pytest.raises(InputError, match=r"group bench.*has no channel\(s\) Q"):
        daq_input.read_tdms(path, "t", ["T", "Q"])
    with pytest.raises(InputError, match="has no group 'x'"):
        daq_input.read_tdms(path, "t", [], group="x")
    short = tmp_path / "short.tdms"
    with TdmsWriter(str(short)) as w:
        w.write_segment([GroupObject("g"), ChannelObject("g", "t", t), ChannelObject("g", "T", t[:3])])
    with pytest.raises(InputError, match="different lengths"):
        daq_input.read_tdms(short, "t", ["T"])
    junk = tmp_path / "junk.tdms"
    junk.write_bytes(b"not a tdms file at all")
    with pytest.raises(InputError, match="cannot be read as TDMS|has no group with channels"):
        daq_input.read_tdms(junk)


# -- UDP -------------------------------------------------------------------------------------

def test_open_udp_binds_loopback_by_default():
    sock = daq_input.open_udp(port=0)
    try:
        host, port = sock.getsockname()
        assert host == "127.0.0.1" and port > 0
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            tx.sendto(b"t=1;a=2", ("127.0.0.1", port))
        sock.settimeout(2.0)
        assert sock.recvfrom(2048)[0] == b"t=1;a=2"
        with pytest.raises(InputError, match="cannot be bound"):
            daq_input.open_udp("127.0.0.1", port)
    finally:
        sock.close()
    with pytest.raises(InputError, match="is not an address of this host"):
        daq_input.open_udp("no-such-host.invalid", 0)


def test_parse_allow_from():
    assert daq_input.parse_allow_from("") == ()
    assert daq_input.parse_allow_from("127.0.0.1, 127.0.0.2") == ("127.0.0.1", "127.0.0.2")
    assert daq_input.parse_allow_from(["127.0.0.3"]) == ("127.0.0.3",)
    with pytest.raises(InputError, match="is not an address"):
        daq_input.parse_allow_from("no-such-host.invalid")
