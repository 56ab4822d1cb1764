"""Stopping a process a test started, as a user's Ctrl-C would."""

from __future__ import annotations

import signal
import subprocess


def interrupt(proc: subprocess.Popen, timeout_s: float = 10.0) -> None:
    """SIGINT (if still running), then wait; SIGKILL if it has not left within ``timeout_s``."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
