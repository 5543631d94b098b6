"""numba's cache of the compiled kernels follows every source file, not only a kernel's own."""

from __future__ import annotations

from excavsim.files import kernel_cache


def _package(tmp_path):
    package = tmp_path / "pkg"
    (package / "sub" / "__pycache__").mkdir(parents=True)
    (package / "law.py").write_text("def law(x):\n    return 2 * x\n")
    (package / "sub" / "loop.py").write_text("from pkg.law import law\n")
    cached = [
        package / "sub" / "__pycache__" / "loop.run-1.py311.nbi",
        package / "sub" / "__pycache__" / "loop.run-1.py311.1.nbc",
    ]
    return package, cached


def test_a_changed_law_in_another_file_clears_the_cached_callers(tmp_path):
    package, cached = _package(tmp_path)
    stamp = package / "__pycache__" / "stamp"
    for path in cached:
        path.write_bytes(b"compiled")
    assert kernel_cache.refresh(package, stamp)  # first time: no fingerprint yet
    assert not any(p.exists() for p in cached)
    for path in cached:
        path.write_bytes(b"compiled")
    assert not kernel_cache.refresh(package, stamp)  # nothing changed: the cache stays
    assert all(p.exists() for p in cached)
    (package / "law.py").write_text("def law(x):\n    return 3 * x\n")  # the callee changes
    assert kernel_cache.refresh(package, stamp)
    assert not any(p.exists() for p in cached)


def test_the_fingerprint_follows_content_and_names(tmp_path):
    package, _ = _package(tmp_path)
    first = kernel_cache.fingerprint(package)
    assert kernel_cache.fingerprint(package) == first
    (package / "law.py").rename(package / "other.py")
    assert kernel_cache.fingerprint(package) != first
