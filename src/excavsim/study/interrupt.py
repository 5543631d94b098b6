"""SIGTERM handled like Ctrl-C: what ``timeout`` and batch schedulers send ends a sweep cleanly.

Inside :func:`sigterm_as_interrupt`, a SIGTERM raises :class:`Terminated` (a
:class:`KeyboardInterrupt`) in the main thread, so the sweep stops as on Ctrl-C: its worker
processes are ended, its finished chunks kept, and ``--resume`` continues. Outside the main thread
(where Python cannot set handlers) it changes nothing.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["Terminated", "sigterm_as_interrupt"]


class Terminated(KeyboardInterrupt):
    """Raised by a SIGTERM inside :func:`sigterm_as_interrupt`."""


def _raise(signum: int, frame: object) -> None:
    raise Terminated(f"signal {signal.Signals(signum).name}")


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`Terminated`; the old handler is restored after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
