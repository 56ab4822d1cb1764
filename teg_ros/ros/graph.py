"""The launcher: runs the node graph as processes, records it, reports the result.

``teg-ros graph`` (and ``teg-ros run``) resolve the run's inputs first (a bad cycle,
scenario, --set or --effects is an InputError: exit 2, nothing started), write the full
resolved parameter set as a ROS 2 params file, and start every node as its own process
(``python -m teg_ros.ros.nodes.<node> --ros-args -r __node:=<node> --params-file FILE``) in
one ROS domain of their own (ROS_DOMAIN_ID from the environment, else a leased free one)
with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. The recorder is always started (the bag is
the result); ``--nodes`` picks which of the simulation nodes the launcher starts, the
others are expected to be started by hand (same domain, same parameters).

While it runs the launcher watches: a started process that exits, a started process that
is alive but idle without having created its ROS node 2 s after the last of the others
appeared (watch._Appearance), an expected node that is not in the ROS graph after
--startup-timeout (or leaves it), or no step done for --stall-timeout seconds, is a
failure named on stderr (watch.RunWatch); the others are stopped (the
recorder closes the bag, so what was recorded stays readable; first it gets the player's
/run_info, _await_run_info) and the exit code is 1.
At the end (the recorder has every step and exits) the other nodes are stopped with
SIGINT (then SIGTERM, SIGKILL after timeouts) and the summary is computed from the bag
(teg_ros.studies.analyze), the same object ``teg-ros simulate`` prints.

launch.py holds what it starts and with what (GraphConfig, launch files, prepare, the
node commands), domain_look.py the look at the domain before any node starts, watch.py
the watch, shm.py the shared-memory clean.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

from teg_ros.ros import forkstart
from teg_ros.ros.domain_look import look_in_child
from teg_ros.ros.launch import (ALL_NODES, NODE_MODULES, GraphConfig, Prepared, node_command, node_ros_args,
                                prepare)
from teg_ros.ros.nodes import SIM_NODES
from teg_ros.ros.shm import clean_shm
from teg_ros.ros.watch import GraphFailure, Monitor, Progress, RunWatch

EXIT_FAILURE = 1


@dataclass
class GraphResult:
    bag: Path
    summary: dict[str, Any] | None
    steps_done: int
    n_steps: int
    elapsed_s: float
    log_dir: Path | None
    first_step_s: float | None = None  # from the launch to the first step done
    # CPU time of each process (nodes, recorder up to ~50 ms before it exits, the launcher) from the first step on
    cpu_s: dict[str, float] = field(default_factory=dict)
    cpu_startup_s: dict[str, float] = field(default_factory=dict)  # ... and before it
    live: dict[str, Any] | None = None  # the live view's report (teg_ros.ros.live), with --live


def _fork_plan(cfg: GraphConfig, order: Sequence[str]) -> set[str]:
    """The nodes to fork (start_method fork: those the launcher starts with the default
    command), their modules preloaded; none where forking is not safe here (the reason on
    stderr, and every node is spawned)."""
    names = {n for n in order if cfg.nodes[n].start and not cfg.nodes[n].command}
    if cfg.start_method != "fork" or not names:
        return set()
    why = forkstart.fork_unsafe_reason()
    if why:
        print(f"teg-ros graph: spawning the nodes, not forking them: {why}", file=sys.stderr)
        return set()
    forkstart.preload(sorted(NODE_MODULES[n] for n in names))
    return names


def _await_run_info(procs: Mapping[str, subprocess.Popen], ready_dir: Path, grace_s: float) -> None:
    """On a stop, wait (at most grace_s) until the recorder has the player's /run_info: the
    player publishes it once, latched, so stopped first it would take the only copy with it
    and the bag could not be recomputed (a stop soon after start-up, e.g. a node that never
    appears: the player may still be reading its cycle, or its writer not yet matched)."""
    from teg_ros.ros.nodes.common import RUN_INFO_SUFFIX

    player, recorder = procs.get("player"), procs.get("recorder")
    if player is None or recorder is None:
        return
    deadline = time.monotonic() + grace_s
    try:
        while not (ready_dir / f"recorder{RUN_INFO_SUFFIX}").exists() and time.monotonic() < deadline \
                and player.poll() is None and recorder.poll() is None:
            time.sleep(0.02)
    except KeyboardInterrupt:  # a second Ctrl-C: stop now
        pass


def _stop(procs: dict[str, subprocess.Popen], names: Sequence[str], timeout_s: float) -> None:
    """SIGINT, then SIGTERM, then SIGKILL, each after timeout_s."""
    alive = [procs[n] for n in names if n in procs and procs[n].poll() is None]
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        for p in alive:
            try:
                p.send_signal(sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + timeout_s
        for p in alive:
            try:
                p.wait(timeout=max(deadline - time.monotonic(), 0.01))
            except subprocess.TimeoutExpired:
                pass
        alive = [p for p in alive if p.poll() is None]
        if not alive:
            return


def _bag_state(bag: Path) -> str:
    """One line on what the bag holds (for a failure report)."""
    try:
        from teg_ros.studies.analyze import analyze_bag

        report = analyze_bag(bag)
    except Exception as exc:  # noqa: BLE001 - a report, never a second failure
        return f"bag: not readable ({type(exc).__name__}: {exc})"
    return f"bag: {report.error or 'complete'}"


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def run_graph_in_child(cfg: GraphConfig) -> GraphResult:
    """``run_graph`` in a forked child of this process, for a caller that runs many graphs
    (``teg-ros study --graph``): the launcher's own ROS node then lives and dies in the
    child, so this process never starts Fast DDS and every run can fork its nodes (after
    one in-process run it could not: forkstart.fork_unsafe_reason). The result, or the
    exception, comes back pickled. Where this process cannot fork, run_graph here."""
    import pickle

    if forkstart.fork_unsafe_reason() is not None:
        return run_graph(cfg)
    read_fd, write_fd = os.pipe()
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # the child: run, send the outcome, leave without the parent's atexit/finally
        code = 0
        try:
            os.close(read_fd)
            try:
                outcome: tuple[str, Any] = ("result", run_graph(cfg))
            except BaseException as exc:  # noqa: BLE001 - GraphFailure, InputError, Ctrl-C: re-raised in the parent
                outcome = ("error", exc)
            try:
                data = pickle.dumps(outcome)
                pickle.loads(data)
            except Exception:  # noqa: BLE001 - an exception that does not pickle: its text
                data = pickle.dumps(("error", GraphFailure(f"{type(outcome[1]).__name__}: {outcome[1]}")))
            with os.fdopen(write_fd, "wb") as f:
                f.write(data)
        except BaseException:  # noqa: BLE001
            code = 1
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)
    os.close(write_fd)
    data, interrupted = b"", False

    def forward_term(signum, frame):  # a SIGTERM to this process stops the child's graph cleanly
        os.kill(pid, signal.SIGTERM)

    old_term = signal.signal(signal.SIGTERM, forward_term) if _main_thread() else None
    with os.fdopen(read_fd, "rb") as f:
        while True:  # Ctrl-C reaches the child too (same process group): it stops its graph, we wait
            try:
                data = f.read()
                break
            except KeyboardInterrupt:
                interrupted = True
    while True:
        try:
            _, status = os.waitpid(pid, 0)
            break
        except KeyboardInterrupt:
            interrupted = True
    if old_term is not None:
        signal.signal(signal.SIGTERM, old_term)
    if not data:
        raise GraphFailure(f"the launcher's child (pid {pid}) ended with status {status} and sent no result")
    kind, value = pickle.loads(data)
    if kind == "error":
        raise value
    if interrupted:
        raise KeyboardInterrupt
    return value


def run_graph(cfg: GraphConfig, prepared: Prepared | None = None) -> GraphResult:
    """Run the graph to the end; GraphFailure (bag kept) if a node fails."""
    clean_shm()
    lease, domain_id, env = _join_domain()
    started_ms = int(time.time() * 1000)
    prep = _look_and_prepare(cfg, prepared, env, domain_id, lease, started_ms)
    log_dir, ready_dir, params_file = _run_dir(cfg, prep, env)
    procs: dict[str, subprocess.Popen] = {}
    logs: dict[str, Any] = {}
    progress = Progress(prep.n_steps, cfg.progress)
    t0 = time.monotonic()
    monitor = None
    watch = None
    failure: GraphFailure | None = None
    interrupted = False
    viewer = None
    if cfg.live is not None:  # a process beside the graph's, no node of its contract
        from teg_ros.ros.live import LiveChild

        viewer = LiveChild(cfg.live, env, log_dir, bag=prep.bag)  # it reads the bag as the recorder writes it
        viewer.start()

    stops: list[int] = []

    def on_stop(signum, frame):  # Ctrl-C, SIGTERM: a clean stop (bag closed)
        stops.append(signum)  # kept for the watch: an exception raised in a finaliser is lost
        raise KeyboardInterrupt

    old_handlers = {sig: signal.signal(sig, on_stop) for sig in (signal.SIGINT, signal.SIGTERM)} \
        if _main_thread() else {}
    try:
        if viewer is not None and (why := viewer.wait_serving()) is not None:
            print(f"teg-ros graph: the live view on {viewer.host}:{viewer.port} does not serve ({why}); "
                  "the run starts without it", file=sys.stderr, flush=True)
        _start_nodes(cfg, prep, env, log_dir, params_file, procs, logs)
        monitor = Monitor(env, started_ms)
        watch = RunWatch(cfg, prep, procs, monitor, ready_dir, log_dir, params_file, domain_id, t0)
        watch.stops = stops
        watch.run(progress)
        progress.update(prep.n_steps, final=True)
    except GraphFailure as exc:
        failure = exc
    except KeyboardInterrupt:
        interrupted = True
    finally:
        for sig, handler in old_handlers.items():  # a second Ctrl-C in the stop: stop now
            signal.signal(sig, handler)
        live_report = _stop_run(cfg, procs, ready_dir, monitor, logs, lease, viewer)
    _print_foreign(ready_dir, prep.ros_parameters.get("run_id"))
    elapsed = time.monotonic() - t0
    result = _outcome(cfg, prep, log_dir, elapsed, failure, interrupted, watch)
    result.live = live_report
    return result


def _print_foreign(ready_dir: Path, run_id: Any) -> None:
    """Name, on stderr, the messages each node dropped as not of this run (their .foreign
    files: nodes.membership), with their topics, run ids and publishers."""
    from teg_ros.ros.nodes.membership import FOREIGN_SUFFIX

    notes = []
    for path in sorted(ready_dir.glob(f"*{FOREIGN_SUFFIX}")):
        try:
            text = path.read_text().strip()
        except OSError:
            continue
        if text:
            lines = "\n    ".join(text.splitlines())
            notes.append(f"  node {path.name[:-len(FOREIGN_SUFFIX)]!r}:\n    {lines}")
    if notes:
        print(f"teg-ros graph: messages not of this run (run id {run_id}) were dropped; the result is this "
              "run's alone:\n" + "\n".join(notes), file=sys.stderr, flush=True)


def _join_domain() -> tuple[Any, int, dict[str, str]]:
    """The run's ROS domain (ROS_DOMAIN_ID, else a leased free one: the lease, else None) and
    the environment of its processes."""
    from teg_ros.ros.ros_env import DomainLease, isolated_env

    lease = None
    if os.environ.get("ROS_DOMAIN_ID", "").strip():
        domain_id = int(os.environ["ROS_DOMAIN_ID"])
    else:
        lease = DomainLease()
        domain_id = lease.domain_id
    env = isolated_env(domain_id)
    print(f"teg-ros graph: ROS_DOMAIN_ID={domain_id}, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST", file=sys.stderr)
    return lease, domain_id, env


def _look_and_prepare(cfg: GraphConfig, prepared: Prepared | None, env: Mapping[str, str], domain_id: int,
                      lease: Any, started_ms: int) -> Prepared:
    """The inputs resolved while a child looks at the domain (DomainInUse, InputError: the
    lease released)."""
    try:
        looked = look_in_child(env, cfg, domain_id, lease is not None, started_ms)  # while the inputs resolve
        try:
            prep = prepared or prepare(cfg)
        finally:
            looked()
    except BaseException:
        if lease is not None:
            lease.release()
        raise
    return prep


def _run_dir(cfg: GraphConfig, prep: Prepared, env: dict[str, str]) -> tuple[Path, Path, Path]:
    """The run's log directory, its ready directory (the nodes' ready, progress and by-hand
    files) and params file, named in ``env``; the bag's parent made."""
    from teg_ros.ros.nodes.common import BY_HAND_SUFFIX, LAUNCHER_PID_ENV, READY_DIR_ENV, params_file_text

    env[LAUNCHER_PID_ENV] = str(os.getpid())
    log_dir = Path(tempfile.mkdtemp(prefix="teg-ros-graph-"))
    ready_dir = log_dir / "ready"
    ready_dir.mkdir()
    for name in ALL_NODES:  # before any node starts: whose .inputs the writers cannot wait for
        if not cfg.nodes[name].start:
            (ready_dir / f"{name}{BY_HAND_SUFFIX}").touch()
    env[READY_DIR_ENV] = str(ready_dir)
    params_file = log_dir / "params.yaml"
    params_file.write_text(params_file_text(prep.ros_parameters))
    prep.bag.parent.mkdir(parents=True, exist_ok=True)
    return log_dir, ready_dir, params_file


def _start_nodes(cfg: GraphConfig, prep: Prepared, env: Mapping[str, str], log_dir: Path, params_file: Path,
                 procs: dict[str, subprocess.Popen], logs: dict[str, Any]) -> None:
    """Start the nodes the launcher starts, the recorder first and the player last, into
    ``procs`` (each log in ``logs``) as they start: a failure midway stops those started."""
    order = ["recorder"] + [n for n in SIM_NODES if n != "player"] + ["player"]
    forked = _fork_plan(cfg, order)
    for name in order:
        spec = cfg.nodes[name]
        if not spec.start:
            continue
        logs[name] = open(log_dir / f"{name}.log", "w")
        if name in forked:
            procs[name] = forkstart.fork_node(NODE_MODULES[name], node_ros_args(spec, params_file, prep.bag),
                                              env, logs[name].fileno())
        else:
            procs[name] = subprocess.Popen(node_command(spec, params_file, prep.bag), env=env,
                                           stdin=subprocess.DEVNULL, stdout=logs[name],
                                           stderr=subprocess.STDOUT, start_new_session=True)


def _stop_run(cfg: GraphConfig, procs: dict[str, subprocess.Popen], ready_dir: Path, monitor: Monitor | None,
              logs: Mapping[str, Any], lease: Any, viewer=None) -> dict[str, Any] | None:
    """Stop the nodes, then the live view (its report returned), let go of the monitor, the
    logs and the domain; clean the shared memory after a node had to be killed."""
    others = [n for n in procs if n != "recorder"]
    # stop the simulation first, then the recorder (which closes the bag)
    _await_run_info(procs, ready_dir, cfg.run_info_grace_s)
    _stop(procs, others, cfg.stop_timeout_s)
    _stop(procs, ["recorder"], cfg.stop_timeout_s)
    live_report = viewer.stop_and_report("teg-ros graph") if viewer is not None else None
    if monitor is not None:
        monitor.close()
    for f in logs.values():
        f.close()
    if lease is not None:
        lease.release()
    if any(p.returncode is not None and p.returncode < 0 and -p.returncode == signal.SIGKILL
           for p in procs.values()):
        clean_shm()
    return live_report


def _outcome(cfg: GraphConfig, prep: Prepared, log_dir: Path, elapsed: float, failure: GraphFailure | None,
             interrupted: bool, watch: RunWatch | None) -> GraphResult:
    """The stopped run's result from its bag, or its GraphFailure (naming the bag kept)."""
    if interrupted:
        raise GraphFailure(f"interrupted; the bag so far is in {prep.bag}, node logs in {log_dir}")
    if failure is not None:
        raise GraphFailure(f"{failure}\n{_bag_state(prep.bag)}\nthe bag so far is in {prep.bag}; "
                           f"node logs in {log_dir}", failure.node)
    from teg_ros.studies.analyze import analyze_bag

    report = analyze_bag(prep.bag)
    if not cfg.keep_logs:
        shutil.rmtree(log_dir, ignore_errors=True)
    if report.error:
        raise GraphFailure(f"the recorded bag {prep.bag} is not complete: {report.error}")
    cpu, cpu0 = watch.cpu, watch.cpu0
    return GraphResult(prep.bag, report.summary, prep.n_steps, prep.n_steps, elapsed,
                       None if not cfg.keep_logs else log_dir, watch.first_step_s,
                       {n: c - cpu0[n] for n, c in cpu.items() if c is not None and cpu0.get(n) is not None},
                       {n: c for n, c in cpu0.items() if c is not None})
