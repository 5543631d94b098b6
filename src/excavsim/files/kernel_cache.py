"""Keep numba's on-disk cache of the compiled kernels true to the sources.

numba keys a cached function on its own file only: when a law in one module changes (an edit, a
``git pull``, an upgrade in place), a cached caller in another module would go on running the old
law, silently. :func:`refresh` keys the whole package's cache on the content of every source
file: when any of them differs from the last time, it deletes the package's cached kernels
(numba compiles them again, once) and records the new fingerprint. It costs about a millisecond
and runs when ``excavsim`` is imported. A cache it cannot write (a read-only install) is left to
numba; a ``NUMBA_CACHE_DIR`` is cleaned of excavsim's kernels as well.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from excavsim.files.atomic import write_text_atomic

PACKAGE = Path(__file__).resolve().parents[1]
STAMP = PACKAGE / "__pycache__" / "kernel-sources.sha256"


def fingerprint(package: Path = PACKAGE) -> str:
    """SHA-256 over the names and contents of the package's ``.py`` files."""
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(str(path.relative_to(package)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def refresh(package: Path = PACKAGE, stamp: Path = STAMP) -> bool:
    """Delete the cached kernels when the sources changed; True when it did."""
    try:
        current = fingerprint(package)
        if stamp.is_file() and stamp.read_text() == current:
            return False
        folders = [package]
        extra = os.environ.get("NUMBA_CACHE_DIR")
        if extra:
            folders.append(Path(extra))
        for folder in folders:
            for pattern in ("*.nbi", "*.nbc"):
                for cached in folder.rglob(pattern):
                    if folder == package or "excavsim" in cached.parts:
                        cached.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        # no fsync: a stamp lost in a crash only means one more clean-up
        write_text_atomic(stamp, current, fsync=False)
        return True
    except OSError:  # a read-only install: numba's own per-file check is all there is
        return False
