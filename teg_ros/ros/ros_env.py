"""The ROS 2 environment of teg_ros processes: isolation of runs and tests, and QoS.

Importing this module does not import rclpy; the QoS helpers import it when called.

Isolation. Every run and every test gets its own ``ROS_DOMAIN_ID`` and discovery limited
to this host (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``), so parallel runs (``pytest -n
2``, two engineers' test sessions on one machine, a ``teg-ros run`` beside them) never see
each other's topics. :func:`isolated_env` builds such an environment for a child process;
:func:`free_domain_id` draws an id unlikely to be in use; :class:`DomainLease` reserves an
id on this machine for as long as it is held (an advisory file lock), which is what the
test fixtures use, so two holders never share an id.

QoS. The node graph is lossless and deterministic: each node is driven by its inputs,
matched by ``step``, not by timers, so no message may be dropped:

* :func:`qos_lossless` -- data topics (/cycle, /engine, ..., /fuel): RELIABLE, KEEP_ALL,
  VOLATILE. The player bounds the number of steps in flight by waiting for /fuel, so the
  KEEP_ALL queues stay small.
* :func:`qos_latched` -- /run_info: RELIABLE, TRANSIENT_LOCAL, KEEP_LAST depth 1, so a
  subscriber (the recorder) that joins late still gets the one message of the run.

Transport. Every teg_ros process loads the Fast DDS profile config/fastdds.xml
(:func:`use_fastdds_profile`): shared-memory ports and segments large enough for a window
of 2048 steps in flight, and 100 ms heartbeats (the file says why, with its numbers).
"""

from __future__ import annotations

import errno
import os
import random
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Mapping, MutableMapping

from teg_ros.paths import SHIPPED_CONFIG_DIR

if TYPE_CHECKING:  # pragma: no cover
    from rclpy.qos import QoSProfile

#: RMW implementation teg_ros is built and tested with.
RMW_IMPLEMENTATION = "rmw_fastrtps_cpp"

#: Domain ids handed out by :func:`free_domain_id` and :class:`DomainLease`. 0 is the
#: default domain of every ROS 2 process started without ROS_DOMAIN_ID, so it is avoided;
#: above 101 a domain's DDS ports (7400 + 250 id + ...) lie in Linux's ephemeral range
#: (32768-60999), which the OS hands to any socket bound to port 0: a DAQ bridge on port 0
#: in domain 118 got port 36918, a participant's unicast port of that domain, and counted
#: its RTPS packets as malformed datagrams. ROS 2's "About Domain ID" page: 0-101 are safe.
DOMAIN_ID_MIN = 1
DOMAIN_ID_MAX = 101
#: The highest id ROS 2 can use at all (the UDP port limit); a user's own id may be up to it.
DOMAIN_ID_LIMIT = 232

# Variables that would widen or redirect discovery; dropped from the inherited environment.
DISCOVERY_VARS = ("ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS", "ROS_DISCOVERY_SERVER")

#: The variable Fast DDS 2.14 (ROS 2 Jazzy) reads its default XML profiles file from.
FASTDDS_PROFILES_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
#: teg_ros's Fast DDS profile (SHM port queue, segment size, heartbeat period, publication mode).
FASTDDS_PROFILE = SHIPPED_CONFIG_DIR / "fastdds.xml"
#: rmw_fastrtps's choice of publication mode: AUTO takes it from the profile (its writers
#: publish asynchronously, config/fastdds.xml says why); unset, rmw_fastrtps publishes
#: synchronously whatever the profile says.
PUBLICATION_MODE_ENV = "RMW_FASTRTPS_PUBLICATION_MODE"


def use_fastdds_profile(env: MutableMapping[str, str] | None = None) -> str:
    """Point ``env`` (default ``os.environ``) at :data:`FASTDDS_PROFILE`, unless it already
    names a profile file (a user's own profile wins); the file in use. With the profile,
    :data:`PUBLICATION_MODE_ENV` is set to AUTO unless it is set already, so that the
    profile's publication mode is the one used.

    Call it before rclpy.init: Fast DDS reads the variable when the first participant of
    the process is made.
    """
    env = os.environ if env is None else env
    given = env.get(FASTDDS_PROFILES_ENV, "").strip()
    if not given:
        if not FASTDDS_PROFILE.is_file():
            from teg_ros.errors import InputError

            raise InputError(str(FASTDDS_PROFILE), "is missing",
                             "restore config/fastdds.xml from the repository, or set "
                             f"{FASTDDS_PROFILES_ENV} to a Fast DDS profile of your own")
        given = env[FASTDDS_PROFILES_ENV] = str(FASTDDS_PROFILE)
    if Path(given).resolve() == FASTDDS_PROFILE.resolve():  # ours, set here or passed on (a by-hand command)
        env.setdefault(PUBLICATION_MODE_ENV, "AUTO")
    return given


def isolated_env(domain_id: int, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Return an environment for a ROS 2 process that only talks within ``domain_id`` on this host.

    ``base`` defaults to ``os.environ`` (so LD_LIBRARY_PATH set by the wheels' bootstrapper,
    PATH, etc. are kept). Sets ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and
    RMW_IMPLEMENTATION=rmw_fastrtps_cpp and the Fast DDS profile (:func:`use_fastdds_profile`);
    removes ROS_LOCALHOST_ONLY (deprecated, conflicts with the discovery range),
    ROS_STATIC_PEERS and ROS_DISCOVERY_SERVER.
    """
    domain_id = int(domain_id)
    if not 0 <= domain_id <= DOMAIN_ID_LIMIT:
        raise ValueError(f"ROS_DOMAIN_ID must be in 0..{DOMAIN_ID_LIMIT}, got {domain_id}")
    env = dict(os.environ if base is None else base)
    for var in DISCOVERY_VARS:
        env.pop(var, None)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["RMW_IMPLEMENTATION"] = RMW_IMPLEMENTATION
    use_fastdds_profile(env)
    return env


def free_domain_id() -> int:
    """Draw a domain id in 1..101 that is unlikely to collide with another run.

    Mixes the process id into a random draw, so processes started at the same moment (e.g.
    pytest-xdist workers) do not draw alike. It is a draw, not a reservation: use
    :class:`DomainLease` where two holders of one id must be impossible.
    """
    span = DOMAIN_ID_MAX - DOMAIN_ID_MIN + 1
    draw = random.SystemRandom().randrange(span)
    return DOMAIN_ID_MIN + (draw + os.getpid()) % span


def _lock_dir() -> Path:
    path = Path(tempfile.gettempdir()) / "teg_ros-domain-locks"
    path.mkdir(mode=0o777, exist_ok=True)
    return path


class DomainLease:
    """A domain id reserved on this machine while the lease is held.

    Each id has a lock file under ``<tmp>/teg_ros-domain-locks``; acquiring takes an
    exclusive non-blocking ``flock`` on the first free id, starting at ``preferred`` (or a
    :func:`free_domain_id` draw) and going up, wrapping in 1..101. The kernel drops the lock
    when the holder exits, even on kill -9, so no stale reservation survives a crash.

    Use as a context manager or call :meth:`release`::

        with DomainLease() as domain_id:
            env = isolated_env(domain_id)
    """

    def __init__(self, preferred: int | None = None) -> None:
        import fcntl

        span = DOMAIN_ID_MAX - DOMAIN_ID_MIN + 1
        start = free_domain_id() if preferred is None else int(preferred)
        start = DOMAIN_ID_MIN + (start - DOMAIN_ID_MIN) % span
        lock_dir = _lock_dir()
        for k in range(span):
            candidate = DOMAIN_ID_MIN + (start - DOMAIN_ID_MIN + k) % span
            fd = os.open(lock_dir / f"{candidate}.lock", os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                os.close(fd)
                if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                    continue
                raise
            self.domain_id = candidate
            self._fd: int | None = fd
            return
        raise RuntimeError(f"all ROS domain ids {DOMAIN_ID_MIN}..{DOMAIN_ID_MAX} are leased")

    def release(self) -> None:
        """Give the id back (idempotent)."""
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor drops the flock
            self._fd = None

    def __enter__(self) -> int:
        return self.domain_id

    def __exit__(self, *exc: object) -> None:
        self.release()

    def __del__(self) -> None:  # pragma: no cover - safety net only
        try:
            self.release()
        except Exception:
            pass


def qos_lossless() -> "QoSProfile":
    """QoS of the data topics: RELIABLE + KEEP_ALL + VOLATILE.

    Nothing is dropped (KEEP_ALL with reliable delivery), and a late joiner gets no history
    (VOLATILE): the nodes and the recorder are all up before the player's first step.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def qos_latched() -> "QoSProfile":
    """QoS of /run_info: RELIABLE + TRANSIENT_LOCAL + KEEP_LAST depth 1.

    The single self-description of a run stays with the publisher and is delivered to
    subscribers that join later. Subscribers must use the same profile to get it.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )
