"""The launcher's watch over a run: its own ROS node (Monitor), which processes have
created their node (_Appearance), the progress bar, and the watch loop (RunWatch) that
names the first failure: a started process that exits, one alive but idle without its ROS
node, an expected node missing after the start-up timeout or leaving the graph, or no step
done for the stall timeout.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable, Mapping

from teg_ros.errors import TegRosError
from teg_ros.ros.launch import ALL_NODES, GraphConfig, Prepared, by_hand_command
from teg_ros.ros.nodes.common import PROGRESS_SUFFIX, RECORDED_SUFFIX, STARTED_SUFFIX

class GraphFailure(TegRosError):
    """A node of the graph failed; the message names it."""

    def __init__(self, text: str, node: str | None = None) -> None:
        super().__init__(text)
        self.node = node

    def __reduce__(self):  # pickles with its node (run_graph_in_child sends it)
        return (type(self), (str(self), self.node))


LAUNCHER_NODE = "teg_ros_launcher"


class Progress:
    """A progress bar of steps done on stderr (plain lines when stderr is not a tty)."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total = max(total, 1)
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        self.t0 = time.monotonic()
        self.last_pct = -1
        self.last_draw = 0.0

    def update(self, done: int, final: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        rate = done / max(now - self.t0, 1e-9)
        pct = int(100 * done / self.total)
        if self.tty:
            if final or now - self.last_draw > 0.1:
                width = 30
                fill = int(width * done / self.total)
                sys.stderr.write(f"\rgraph [{'#' * fill}{'.' * (width - fill)}] {done}/{self.total} steps "
                                 f"{pct:3d}% {rate:7.0f} steps/s")
                if final:
                    sys.stderr.write("\n")
                sys.stderr.flush()
                self.last_draw = now
        elif pct // 10 != self.last_pct // 10 or final:
            if not (final and pct == self.last_pct):
                sys.stderr.write(f"graph: {done}/{self.total} steps ({pct}%), {rate:.0f} steps/s\n")
                sys.stderr.flush()
            self.last_pct = pct


def _ready_value(ready_dir: Path, name: str, suffix: str, convert: Callable[[str], Any]) -> Any:
    """What node ``name`` keeps in its ``<name><suffix>`` ready file (nodes.common:
    STARTED_SUFFIX, PROGRESS_SUFFIX, RECORDED_SUFFIX), read by ``convert``; None before it
    wrote one."""
    try:
        return convert((ready_dir / (name + suffix)).read_text())
    except (OSError, ValueError):
        return None


class Monitor:
    """The launcher's own ROS node: node presence in the graph, and progress from /fuel
    until the player reports its own (a player started by hand may not: drop_fuel)."""

    def __init__(self, env: Mapping[str, str], started_ms: int | None = None, pid: int | None = None,
                 fuel: bool = True) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        from teg_ros.ros.nodes.messages import msg_class
        from teg_ros.ros.ros_env import DISCOVERY_VARS, FASTDDS_PROFILES_ENV

        # the launcher's own process joins the run's domain, as isolated_env made it
        for var in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", FASTDDS_PROFILES_ENV):
            os.environ[var] = env[var]
        for var in DISCOVERY_VARS:
            os.environ.pop(var, None)
        self.context = Context()
        from rclpy.signals import SignalHandlerOptions

        # no rclpy signal handlers: Ctrl-C stays a KeyboardInterrupt of the launcher
        rclpy.init(context=self.context, domain_id=int(env["ROS_DOMAIN_ID"]),
                   signal_handler_options=SignalHandlerOptions.NO)
        # the name carries this launcher's start (ms) and pid: of two launchers in one
        # domain, the later one refuses (look_before_start)
        self.started_ms = int(time.time() * 1000) if started_ms is None else started_ms
        self.pid = os.getpid() if pid is None else pid
        self.node = rclpy.create_node(f"{LAUNCHER_NODE}_{self.started_ms}_{self.pid}", context=self.context)
        self.created = time.monotonic()
        self.done = 0
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        # no callback: spin() takes what is queued (the latest /fuel is all the progress needs)
        self.fuel_sub = self.node.create_subscription(msg_class("/fuel"), "/fuel", lambda msg: None, qos) \
            if fuel else None

    def spin(self, timeout_s: float) -> None:
        """Sleep ``timeout_s``, then take every /fuel queued meanwhile. No executor: its
        spin_once returned after each /fuel, so the watch loop (process polls, a graph
        query) ran once per step, CPU taken from the nodes on a 2-core machine."""
        from teg_ros.ros.nodes.lossless import take_one

        time.sleep(timeout_s)
        while self.fuel_sub is not None and (msg := take_one(self.fuel_sub)) is not None:
            self.done = max(self.done, int(msg.step) + 1)

    def drop_fuel(self) -> None:
        """No /fuel reader any more (the player reports its progress): one delivery less per step."""
        if self.fuel_sub is not None:
            self.node.destroy_subscription(self.fuel_sub)
            self.fuel_sub = None

    def node_names(self) -> set[str]:
        return set(self.node.get_node_names())

    def close(self) -> None:
        import rclpy

        try:
            self.node.destroy_node()
        finally:
            rclpy.try_shutdown(context=self.context)


class _Appearance:
    """Which of the launcher's processes have created their ROS node, and which will not.

    A node has appeared when its ready file exists (teg_ros.ros.nodes.common.READY_DIR_ENV:
    written as soon as rclpy.create_node returns, no DDS discovery delay) or when it is in
    the ROS graph (a replacement command that does not write the file). A started process
    that has not appeared is named as hung once, for ``grace_s``, (a) no other node has
    appeared and at least one has, and (b) the process has used no CPU time. Both, because
    on a loaded 2-core machine Python + rclpy start-up alone takes ~1 s of CPU per process
    and the nodes come up seconds apart: a process still starting uses CPU (a runnable
    process gets CPU within milliseconds even at a load average of 10; /proc counts it in
    10 ms ticks), one blocked or sleeping before its node exists uses none. A process that
    spins without ever creating its node is left to the start-up timeout."""

    def __init__(self, procs: Mapping[str, subprocess.Popen], ready_dir: Path, grace_s: float) -> None:
        self.procs = procs
        self.ready_dir = ready_dir
        self.grace_s = grace_s
        self.appeared: dict[str, float] = {}
        self.cpu: dict[str, tuple[float, float]] = {}  # name -> (CPU s, when last changed)

    def update(self, now: float, graph_names: set[str]) -> None:
        for name, p in self.procs.items():
            if name in self.appeared:
                continue
            if name in graph_names or (self.ready_dir / name).exists():
                self.appeared[name] = now
                self.cpu.pop(name, None)
                continue
            c = _cpu_seconds(p.pid)
            if c is not None and (name not in self.cpu or self.cpu[name][0] != c):
                self.cpu[name] = (c, now)

    def hung(self, now: float) -> list[tuple[str, float, float]]:
        """(name, s without CPU, s since the last node appeared) of every hung process."""
        if not self.appeared:
            return []
        quiet = now - max(self.appeared.values())
        if quiet < self.grace_s:
            return []
        out = []
        for name, p in self.procs.items():
            if name in self.appeared or p.poll() is not None or name not in self.cpu:
                continue
            idle = now - self.cpu[name][1]
            if idle >= self.grace_s:
                out.append((name, idle, quiet))
        return out


def _cpu_seconds(pid: int) -> float | None:
    """user + system CPU time of a process (Linux /proc), None where unknown."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def _waiting_notes(ready_dir: Path) -> str:
    """What each stalled node said it waits for (nodes.base.watch_stall), one line each."""
    from teg_ros.ros.nodes.common import WAITING_SUFFIX

    notes = []
    for path in sorted(ready_dir.glob(f"*{WAITING_SUFFIX}")):
        try:
            notes.append(f"\n  node {path.name[:-len(WAITING_SUFFIX)]!r} is {path.read_text().strip()}")
        except OSError:
            pass
    return "".join(notes)


def _tail(path: Path, lines: int = 8) -> str:
    try:
        text = path.read_text(errors="replace").strip().splitlines()
    except OSError:
        return ""
    return "\n".join("    " + line for line in text[-lines:])



class RunWatch:
    """The watch over a started run, every 50 ms until the recorder has every step and
    exits with 0; the first failure seen is a GraphFailure naming the node. It also takes
    the run's first step (first_step_s, from the launch ``t0``) and the CPU time of each
    process then (cpu0) and at the end (cpu)."""

    def __init__(self, cfg: GraphConfig, prep: Prepared, procs: Mapping[str, subprocess.Popen], monitor: Monitor,
                 ready_dir: Path, log_dir: Path, params_file: Path, domain_id: int, t0: float) -> None:
        self.cfg, self.prep, self.procs, self.monitor = cfg, prep, procs, monitor
        self.ready_dir, self.log_dir, self.params_file, self.domain_id, self.t0 = \
            ready_dir, log_dir, params_file, domain_id, t0
        self.appearance = _Appearance(procs, ready_dir, cfg.appear_grace_s)
        self.expected = set(ALL_NODES)
        self.by_hand = {n for n in ALL_NODES if not cfg.nodes[n].start}
        self.next_by_hand_note = time.monotonic() + 2.0
        self.seen: set[str] = set()
        self.missing_since: dict[str, float] = {}
        self.last_done, self.last_progress = 0, time.monotonic()
        self.started = time.monotonic()
        self.first_step_s: float | None = None
        self.cpu: dict[str, float | None] = {}
        self.cpu0: dict[str, float | None] = {}
        self.cpu_rec_last: float | None = None
        self.stops: list[int] = []  # the stop signals received (run_graph's handler)
        self.last_recorded: int | None = None  # the recorder's count (RECORDED_SUFFIX)
        from teg_ros.ros import msgs

        self.messages_per_step = sum(spec.topic != "/run_info" for spec in msgs.TOPICS)

    def run(self, progress: Progress) -> None:
        while True:
            if self.stops:  # a Ctrl-C whose KeyboardInterrupt CPython dropped (raised in a __del__)
                raise KeyboardInterrupt
            self.monitor.spin(0.05)
            now = time.monotonic()
            done = self._steps_done(now, progress)
            if self._recorder_done(done):
                return
            names = self.monitor.node_names()
            self._note_nodes(now, names)
            self._check_hung(now, names)
            self._check_startup(now, names)
            self._check_left(now, names, done)
            self._check_stall(now, names, done)

    def _steps_done(self, now: float, progress: Progress) -> int:
        """The steps done (the player's report, else /fuel); the first step's time."""
        reported = _ready_value(self.ready_dir, "player", PROGRESS_SUFFIX, int)  # its steps done
        if reported is not None:
            self.monitor.drop_fuel()
        done = max(self.monitor.done, reported or 0)
        if self.first_step_s is None:
            # the player's first step (its time.monotonic()), if it said so
            started_at = _ready_value(self.ready_dir, "player", STARTED_SUFFIX, float)
            if started_at is not None or done:
                self.first_step_s = (started_at if started_at is not None else now) - self.t0
                self.cpu0 = {n: _cpu_seconds(p.pid) for n, p in self.procs.items()}
                self.cpu0["launcher"] = time.process_time()
        if done != self.last_done:
            self.last_done, self.last_progress = done, now
            progress.update(done)
        else:
            # the recorder may lag the steps (on a loaded machine), past the last step or
            # holding the writers back when their queues for it are full: while it is
            # behind the steps done and its count grows, the run is not stalled (ahead of
            # them, it is only recording what the nodes sent before a stall)
            recorded = _ready_value(self.ready_dir, "recorder", RECORDED_SUFFIX, int)
            if recorded is not None and recorded != self.last_recorded:
                self.last_recorded = recorded
                if recorded < done * self.messages_per_step + 1:  # + the run's one /run_info
                    self.last_progress = now
        return done

    def _recorder_done(self, done: int) -> bool:
        """True once the recorder has exited with 0 (the CPU times taken); a GraphFailure if
        any other exit is seen."""
        rec = self.procs["recorder"]
        rec_cpu = _cpu_seconds(rec.pid)  # the last reading before it exits (poll() reaps it)
        if rec_cpu is not None:
            self.cpu_rec_last = rec_cpu
        for name, p in self.procs.items():
            code = p.poll()
            if code is None:
                continue
            if name == "recorder" and code == 0:
                continue
            raise GraphFailure(f"node {name!r} (pid {p.pid}) exited with code {code} at step {done} of "
                               f"{self.prep.n_steps}\n{_tail(self.log_dir / f'{name}.log')}", name)
        if rec.poll() == 0:
            self.cpu = {n: _cpu_seconds(p.pid) for n, p in self.procs.items() if n != "recorder"}
            self.cpu["recorder"] = self.cpu_rec_last
            self.cpu["launcher"] = time.process_time()
            return True
        return False

    def _note_nodes(self, now: float, names: set[str]) -> None:
        """The nodes seen in the graph; every 5 s, how to start each one still missing by hand."""
        if self.seen != self.expected and self.seen | (names & self.expected) == self.expected:
            self.last_progress = now  # the stall clock starts once every node is there (one by hand may be late)
        self.seen |= names & self.expected
        if now >= self.next_by_hand_note:
            self.next_by_hand_note = now + 5.0
            for name in sorted(self.by_hand - names - self.seen):
                command = by_hand_command(self.cfg.nodes[name], self.params_file, self.prep.bag, self.domain_id,
                                          self.ready_dir)
                print(f"teg-ros graph: waiting {now - self.started:.0f} s for node {name!r}, to be started by hand "
                      f"with the run's parameters: {command}"
                      + (" (or the DAQ bridge standing in for it, docs/daq.md)" if name in ("exhaust", "coolant") else ""),
                      file=sys.stderr, flush=True)

    def _check_hung(self, now: float, names: set[str]) -> None:
        self.appearance.update(now, names)
        hung = self.appearance.hung(now)
        if hung:
            raise GraphFailure("; ".join(
                f"node {n!r} (pid {self.procs[n].pid}) has not appeared: its process is alive but has created "
                f"no ROS node and used no CPU for {idle:.1f} s, {quiet:.1f} s after the last of the other "
                f"nodes appeared" for n, idle, quiet in hung) + "".join(
                f"\n  {n}.log:\n{tail}" for n, _, _ in hung if (tail := _tail(self.log_dir / f"{n}.log"))),
                hung[0][0])

    def _check_startup(self, now: float, names: set[str]) -> None:
        cfg = self.cfg
        if now - self.started > cfg.startup_timeout_s:
            # every node still missing, those to be started by hand first (the likelier
            # cause); a started one may only be slow on a loaded machine
            late = sorted((n for n in self.expected if n not in names and n not in self.seen),
                          key=lambda n: (cfg.nodes[n].start, n))
            if late:
                raise GraphFailure("; ".join(
                    f"node {n!r} ({'started by the launcher' if cfg.nodes[n].start else 'to be started by hand'})"
                    f" never appeared in ROS domain {self.domain_id} within {cfg.startup_timeout_s:g} s"
                    for n in late), late[0])

    def _check_left(self, now: float, names: set[str], done: int) -> None:
        for name in sorted(self.expected):
            if name in names:
                self.missing_since.pop(name, None)
                continue
            if name in self.seen and name not in self.procs and done == 0 and self.first_step_s is None and \
                    now - self.missing_since.setdefault(name, now) > 1.0:
                # before the run began: a node started by hand that left (refused: its
                # parameters are not the run's) may be started again
                self.seen.discard(name)
                self.missing_since.pop(name, None)
                print(f"teg-ros graph: node {name!r}, started by hand, left the graph before the run began "
                      "(its own output says why); waiting for it again", file=sys.stderr, flush=True)
                continue
            if name in self.seen and name not in self.procs and done < self.prep.n_steps and \
                    now - self.missing_since.setdefault(name, now) > 1.0:
                # (a process the launcher started is watched through its exit instead)
                # a frozen process leaves too, once its DDS lease (Fast DDS: 20 s) runs out:
                # what the others wait for says which
                raise GraphFailure(f"node {name!r} left the ROS graph at step {done} of {self.prep.n_steps}"
                                   + _waiting_notes(self.ready_dir), name)

    def _check_stall(self, now: float, names: set[str], done: int) -> None:
        cfg = self.cfg
        # until the first step is done the nodes may still be setting up (imports, model, the
        # physics kernels loaded or compiled) and each writer's first publish waits for its
        # readers to match: the start-up time is allowed on top. (Not only until the player
        # sends step 0: on a loaded 2-CPU machine step 0 has taken more than 1.5 s to pass
        # through the graph, and a short --stall-timeout then failed a sound run.)
        allowed = cfg.stall_timeout_s + (cfg.startup_timeout_s if done == 0 else 0.0)
        if self.seen != self.expected or now - self.last_progress <= allowed:
            return
        if done >= self.prep.n_steps:
            recorded = self.last_recorded  # the recorder's count as _steps_done last read it
            expected = self.prep.n_steps * self.messages_per_step + 1
            raise GraphFailure(f"every step is done, but the recorder has recorded no message for {allowed:g} s "
                               f"({recorded if recorded is not None else 'none'} of the run's {expected} "
                               "recorded)" + _waiting_notes(self.ready_dir), "recorder")
        raise GraphFailure(f"no step done for {allowed:g} s (stuck at step {done} of "
                           f"{self.prep.n_steps}); nodes in the graph: {', '.join(sorted(names & self.expected))}"
                           + _waiting_notes(self.ready_dir))
