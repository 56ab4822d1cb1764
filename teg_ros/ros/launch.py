"""What the launcher starts: the run's configuration (GraphConfig, a YAML launch file,
``--nodes``), its inputs resolved and checked before any node starts (prepare), and each
node's command line (a forked node gets the same arguments).
"""

from __future__ import annotations

import dataclasses
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from teg_ros.model import simulate
from teg_ros.io.cycles import load_cycle
from teg_ros.errors import InputError
from teg_ros.model.integration import effects_text, parse_effects
from teg_ros.ros.nodes import SIM_NODES
from teg_ros.model.params import scenario_parameters
from teg_ros.ros.run_identity import new_run_id

ALL_NODES = SIM_NODES + ("recorder",)
NODE_MODULES = {n: f"teg_ros.ros.nodes.{n}" for n in SIM_NODES} | {"recorder": "teg_ros.ros.recorder"}
#: Steps in flight by default: as fast as possible (bench/bench_graph.py --settings) ...
WINDOW_STEPS = 2048
#: ... and in real time, where the steps come at the rate anyway and a late DAQ should stop
#: the player within seconds, not minutes (docs/daq.md)
REALTIME_WINDOW_STEPS = 128


def window_steps(cfg: "GraphConfig") -> int:
    """The run's window of steps in flight: the one given, else the default of its mode."""
    if cfg.window is not None:
        return int(cfg.window)
    return REALTIME_WINDOW_STEPS if cfg.realtime else WINDOW_STEPS

@dataclass
class NodeSpec:
    """One process of the graph: how to start it, or that it is started by hand."""

    name: str
    start: bool = True
    command: list[str] | None = None  # replaces `python -m teg_ros.ros.nodes.<name>`
    parameters: dict[str, Any] = field(default_factory=dict)  # extra -p name:=value


@dataclass
class GraphConfig:
    cycle: str = "NEDC"
    scenario: str = "S1"
    rate_hz: float = simulate.DEFAULT_RATE_HZ
    effects: str = "all"
    start: str = "cycle"
    vehicle: str | None = None  # a shipped vehicle or a vehicle file (None: the default car)
    overrides: dict[str, Any] = field(default_factory=dict)
    bag: str | None = None
    realtime: bool = False
    # after a wake-up a node waits this long, then takes what is queued: several steps per
    # wake-up (nodes.common.BATCH_WAIT_PARAM); not in real time, where a step waits for none.
    # The window of steps in flight must cover the latency this adds (7 hops x 40 ms hold
    # ~300 steps at 1,000 steps/s): None is WINDOW_STEPS, or REALTIME_WINDOW_STEPS in real
    # time. The player's 2 x 2048-message start burst fits the shared-memory ports of
    # config/fastdds.xml (docs/graph.md, Speed)
    batch_wait_s: float = 0.04
    window: int | None = None
    nodes: dict[str, NodeSpec] = field(default_factory=lambda: {n: NodeSpec(n) for n in ALL_NODES})
    startup_timeout_s: float = 30.0
    appear_grace_s: float = 2.0  # see _Appearance
    stall_timeout_s: float = 30.0
    stop_timeout_s: float = 5.0
    run_info_grace_s: float = 5.0  # see _await_run_info
    # "fork": the nodes without a command of their own are forked from the launcher, which
    # has imported their modules (teg_ros.ros.forkstart; seconds less start-up); "spawn": each
    # is a new `python -m teg_ros.ros.nodes.<node>`
    start_method: str = "fork"
    progress: bool = True
    keep_logs: bool = False
    live: str | None = None  # [HOST:]PORT: serve the run to Foxglove as it happens (teg_ros.ros.live)

# -- launch files ------------------------------------------------------------------------

def load_launch_file(path: str | Path, base: GraphConfig | None = None) -> GraphConfig:
    """A GraphConfig from a YAML launch file (see config/launch/default.yaml)."""
    import yaml

    from teg_ros.io import yamlio

    p = Path(path)
    try:
        data = yamlio.safe_load(p.read_text()) or {}
    except FileNotFoundError:
        raise InputError(f"--launch {path}", "does not exist", "see config/launch/default.yaml") from None
    except yaml.YAMLError as exc:
        raise InputError(f"--launch {path}", f"is not valid YAML: {exc}".replace("\n", " "), "") from None
    if not isinstance(data, dict):
        raise InputError(f"--launch {path}", "must be a mapping", "see config/launch/default.yaml")
    cfg = dataclasses.replace(base) if base else GraphConfig()
    known = {"cycle", "scenario", "rate_hz", "effects", "start", "vehicle", "set", "bag", "realtime", "window", "nodes",
             "startup_timeout_s", "stall_timeout_s", "appear_grace_s", "start_method", "batch_wait_s"}
    bad = sorted(set(data) - known)
    if bad:
        raise InputError(f"--launch {path}", f"has unknown key(s) {', '.join(bad)}", f"known: {', '.join(sorted(known))}")
    for key in ("cycle", "scenario", "effects", "bag", "start", "vehicle"):
        if key in data and data[key] is not None:
            setattr(cfg, key, str(data[key]))
    for key in ("rate_hz", "startup_timeout_s", "stall_timeout_s", "appear_grace_s", "batch_wait_s"):
        if key in data:
            setattr(cfg, key, float(data[key]))
    if "start_method" in data:
        cfg.start_method = check_start_method(str(data["start_method"]), f"--launch {path}: start_method")
    if "realtime" in data:
        cfg.realtime = bool(data["realtime"])
    if "window" in data:
        cfg.window = None if data["window"] is None else int(data["window"])
    if data.get("set"):
        if not isinstance(data["set"], dict):
            raise InputError(f"--launch {path}: set", "must be a mapping name: value", "")
        cfg.overrides = {**cfg.overrides, **data["set"]}
    if "nodes" in data:
        nodes = data["nodes"] or {}
        if not isinstance(nodes, dict):
            raise InputError(f"--launch {path}: nodes", "must be a mapping node: {start, command, parameters}", "")
        specs = {}
        for name, entry in nodes.items():
            if name not in ALL_NODES:
                raise InputError(f"--launch {path}: nodes.{name}", "is not a node of the graph",
                                 f"nodes: {', '.join(ALL_NODES)}")
            entry = entry or {}
            cmd = entry.get("command")
            if isinstance(cmd, str):
                cmd = cmd.split()
            specs[name] = NodeSpec(name, bool(entry.get("start", True)), cmd, dict(entry.get("parameters") or {}))
        for name in ALL_NODES:
            specs.setdefault(name, NodeSpec(name))
        specs["recorder"].start = True
        cfg.nodes = specs
    return cfg


START_METHODS = ("fork", "spawn")


def check_start_method(value: str, where: str) -> str:
    if value not in START_METHODS:
        raise InputError(where, f"is {value!r}", f"use {' or '.join(START_METHODS)}")
    return value


def select_nodes(cfg: GraphConfig, names: str) -> None:
    """--nodes LIST: start only these (the recorder is always started)."""
    wanted = [n.strip() for n in names.split(",") if n.strip()]
    bad = [n for n in wanted if n not in ALL_NODES]
    if bad:
        raise InputError(f"--nodes {names}", f"has unknown node(s) {', '.join(bad)}", f"nodes: {', '.join(ALL_NODES)}")
    for name, spec in cfg.nodes.items():
        spec.start = name in wanted or name == "recorder"


def default_bag(cycle_name: str, scenario: str) -> Path:
    stamp = time.strftime("%Y%m%d_%H%M%S")
    base = Path("bags") / f"{cycle_name}_{scenario}_{stamp}"
    path, k = base, 1
    while path.exists():
        k += 1
        path = base.with_name(f"{base.name}_{k}")
    return path


@dataclass
class Prepared:
    cfg: GraphConfig
    cycle_name: str
    scenario: str
    n_steps: int
    bag: Path
    ros_parameters: dict[str, Any]


def prepare(cfg: GraphConfig) -> Prepared:
    """Resolve and check every input (InputError on the first bad one); start nothing."""
    from teg_ros.ros.nodes.common import BATCH_WAIT_MAX_S, ros_parameters

    cycle = load_cycle(cfg.cycle)
    effects = parse_effects(cfg.effects)
    pset = scenario_parameters(cfg.scenario, cfg.overrides, vehicle=cfg.vehicle)
    model = simulate.Model.from_parameters(pset)  # a bad override fails here, not in six nodes
    run = simulate.run_steps(cycle, cfg.rate_hz, cfg.start)
    if window_steps(cfg) < 1:
        raise InputError(f"window {cfg.window}", "must be at least 1", "")
    if not 0.0 <= cfg.batch_wait_s <= BATCH_WAIT_MAX_S:
        raise InputError(f"batch_wait_s {cfg.batch_wait_s:g}", f"must be 0..{BATCH_WAIT_MAX_S:g} s",
                         "0 takes every message at once")
    if cfg.live is not None:
        from teg_ros.ros import live

        live.check_address(*live.parse_address(cfg.live))
    scenario = str(pset.get("scenario.name", cfg.scenario))
    bag = Path(cfg.bag) if cfg.bag else default_bag(cycle.name, scenario)
    if bag.exists():
        raise InputError(f"--bag {bag}", "already exists", "give a new directory; the recorder creates it")
    cycle_arg = str(Path(cfg.cycle).resolve()) if Path(cfg.cycle).is_file() else cfg.cycle
    params = ros_parameters(pset, {"cycle": cycle_arg, "scenario": scenario, "vehicle": str(pset["vehicle.name"]),
                                   "rate_hz": float(cfg.rate_hz),
                                   "effects": effects_text(effects), "start": cfg.start, "window": window_steps(cfg),
                                   "realtime": bool(cfg.realtime),
                                   "batch_wait_s": 0.0 if cfg.realtime else float(cfg.batch_wait_s),
                                   # the run's id (teg_ros.ros.run_identity): its nodes take only its messages
                                   "run_id": new_run_id()})
    from teg_ros.ros.nodes.common import RunContext
    from teg_ros.ros.nodes.messages import warm_up

    warm_up(RunContext(cycle, cfg.cycle, scenario, cfg.rate_hz, effects, cfg.effects, pset, run, model))
    return Prepared(cfg, cycle.name, scenario, run.n_steps, bag, params)


def node_ros_args(spec: NodeSpec, params_file: Path, bag: Path) -> list[str]:
    """The arguments a node gets after its program (a forked node gets the same)."""
    args = ["--ros-args", "-r", f"__node:={spec.name}", "--params-file", str(params_file)]
    if spec.name not in ("player", "recorder"):  # the player is the clock; the recorder reads no time
        args += ["-p", "use_sim_time:=true"]
    if spec.name == "recorder":
        args += ["-p", f"bag:={bag}"]
    for key, value in spec.parameters.items():
        args += ["-p", f"{key}:={value}"]
    return args


def by_hand_command(spec: NodeSpec, params_file: Path, bag: Path, domain_id: int, ready_dir: Path) -> str:
    """The shell command that starts node ``spec`` by hand into the run of ``params_file``.
    With the run's ``ready_dir`` the node's writers wait until the run's readers say they
    have matched, as the launcher's own do, instead of a settling time (on this machine;
    elsewhere the node falls back to it: nodes.spin)."""
    import shlex

    from teg_ros.ros.nodes.common import READY_DIR_ENV

    program = " ".join(shlex.quote(a) for a in spec.command) if spec.command else f"teg-ros-{spec.name}"
    return (f"ROS_DOMAIN_ID={domain_id} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST "
            f"{READY_DIR_ENV}={shlex.quote(str(ready_dir))} {program} "
            + " ".join(shlex.quote(a) for a in node_ros_args(spec, params_file, bag)))


def node_command(spec: NodeSpec, params_file: Path, bag: Path) -> list[str]:
    program = list(spec.command) if spec.command else [sys.executable, "-m", NODE_MODULES[spec.name]]
    return program + node_ros_args(spec, params_file, bag)
