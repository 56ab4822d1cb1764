"""teg_ros.kernel_cache: numba's cache files of the kernel modules go when any kernel
source changes (numba itself would only notice a change of each module's own file)."""

from __future__ import annotations

from pathlib import Path

from teg_ros import kernel_cache


def _package(tmp_path: Path) -> Path:
    pkg = tmp_path / "pkg"
    (pkg / "__pycache__").mkdir(parents=True)
    for name in kernel_cache.KERNEL_MODULES:
        (pkg / f"{name}.py").write_text(f"# {name} v1\n")
    return pkg


def _cache_files(pkg: Path) -> list[Path]:
    files = []
    for name in kernel_cache.KERNEL_MODULES:
        for suffix in ("run_kernel-800.py311.nbi", "run_kernel-800.py311.1.nbc"):
            f = pkg / "__pycache__" / f"{name}.{suffix}"
            f.write_bytes(b"compiled")
            files.append(f)
    (pkg / "__pycache__" / "cycles.cpython-311.pyc").write_bytes(b"other")  # not a kernel cache: kept
    return files


def test_an_edit_of_teg_kernel_alone_drops_the_kernels_cache(tmp_path):
    pkg = _package(tmp_path)
    files = _cache_files(pkg)
    assert kernel_cache.ensure_fresh(pkg)  # no stamp yet: compiled from unknown sources
    assert not any(f.exists() for f in files)
    assert (pkg / "__pycache__" / "cycles.cpython-311.pyc").exists()
    files = _cache_files(pkg)  # numba compiles and caches again
    assert not kernel_cache.ensure_fresh(pkg)  # same sources: the cache stays
    assert all(f.exists() for f in files)
    (pkg / "teg_kernel.py").write_text("# teg_kernel v2\n")  # kernels.py untouched
    assert kernel_cache.ensure_fresh(pkg)
    assert not any(f.exists() for f in files)
    assert not kernel_cache.ensure_fresh(pkg)


def test_the_package_stamp_matches_its_sources():
    """Importing the kernels left the stamp of the sources as they are."""
    from teg_ros import kernels  # noqa: F401

    pkg = Path(kernel_cache.__file__).resolve().parent
    stamp = pkg / "__pycache__" / kernel_cache.STAMP_NAME
    assert stamp.read_text() == kernel_cache.sources_digest(pkg)
