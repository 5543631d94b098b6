"""One sweep at a time on an output: an exclusive lock on ``<out>.lock`` beside the table.

A sweep with ``out`` takes the lock before it looks at what is on disk and holds it until its table
and figure are written, so two sweeps started at the same instant on one ``out`` can never both
pass the start check: the second is refused at once (it does not wait) with a one-line
:class:`SweepError`. The lock is the operating system's (``flock`` through the ``filelock``
library): it is released when the sweep ends, and also when its process is killed, so a dead
sweep never blocks the next one. The empty lock file stays beside the table; removing a lock file
while another process may be opening it would let two processes hold "the" lock, so it is not
removed.

Taking the lock also creates the folder of ``out``; a folder that cannot be created or written
(read-only, permission denied, a part of the path that is a file) is a :class:`StorageError`.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from filelock import FileLock, Timeout

from excavsim.study.faults import StorageError, storage
from excavsim.study.variation import SweepError

__all__ = ["lock_path", "output_lock"]


def lock_path(out: Path) -> Path:
    """The lock file of a sweep writing ``out``: ``<out>.lock``."""
    return out.with_name(out.name + ".lock")


def _make_folder(out: Path) -> None:
    folder = out.parent
    for part in (folder, *folder.parents):  # the nearest part of the path that exists
        if part.exists():
            if not part.is_dir():
                raise StorageError(f"--out {out}: {part} is a file, not a folder")
            break
    with storage(out, "create the folder", folder):
        folder.mkdir(parents=True, exist_ok=True)


@contextmanager
def output_lock(out: Path) -> Iterator[None]:
    """Hold the lock of ``out`` (its folder created first); :class:`SweepError` if another
    process holds it."""
    _make_folder(out)
    path = lock_path(out)
    lock = FileLock(path, timeout=0)
    with storage(out, "create the lock file", path):
        try:
            lock.acquire()
        except Timeout:  # an OSError (TimeoutError): caught before storage() sees it
            raise SweepError(
                f"--out {out}: another sweep is writing it (it holds {path}); wait for that "
                "sweep to end, or give another --out"
            ) from None
    try:
        yield
    finally:
        lock.release()
