"""numba's on-disk kernel cache, invalidated by a change of any kernel source.

numba keys the cache of a module's ``@njit(cache=True)`` functions on that file's
modification time and size alone, but kernels.py's compiled code holds the teg_kernel
functions it inlines. After an edit, or a ``git pull``, that changes teg_kernel.py but
not kernels.py, the cached fused run (simulate_steps) would keep the old TEG step while
a node's teg_step_kernel compiles the new one: no error, different floats.
:func:`ensure_fresh` runs before either module's functions are compiled or loaded: it
compares a hash of every kernel source with the one recorded beside the cache and, when
they differ, deletes the cache files of those modules (numba then compiles afresh).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

#: The modules whose compiled code is inlined into each other's (teg_ros/<name>.py).
KERNEL_MODULES = ("teg_kernel", "kernels")
STAMP_NAME = "kernels.sources.sha256"


def sources_digest(package_dir: Path) -> str:
    h = hashlib.sha256()
    for name in KERNEL_MODULES:
        h.update(name.encode() + b"\0" + (package_dir / f"{name}.py").read_bytes() + b"\0")
    return h.hexdigest()


def ensure_fresh(package_dir: Path | None = None) -> bool:
    """Delete the kernel modules' numba cache files in ``package_dir/__pycache__`` if
    they were compiled from other sources; True if it deleted any. Where the directory
    cannot be written numba cannot cache there either, and nothing is done."""
    package_dir = Path(__file__).resolve().parent if package_dir is None else package_dir
    cache_dir = package_dir / "__pycache__"
    stamp = cache_dir / STAMP_NAME
    digest = sources_digest(package_dir)
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    deleted = False
    for name in KERNEL_MODULES:
        for f in list(cache_dir.glob(f"{name}.*.nbi")) + list(cache_dir.glob(f"{name}.*.nbc")):
            try:
                f.unlink()
                deleted = True
            except FileNotFoundError:  # another process cleaned it up at the same time
                pass
            except OSError:
                return deleted
    try:
        cache_dir.mkdir(exist_ok=True)
        tmp = cache_dir / f".{STAMP_NAME}.{os.getpid()}"
        tmp.write_text(digest)
        os.replace(tmp, stamp)
    except OSError:
        pass
    return deleted
