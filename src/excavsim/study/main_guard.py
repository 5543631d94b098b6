"""A script that would re-run in every worker: found in the parent, before any worker starts.

The sweep's worker processes are *spawned*: each starts a fresh interpreter and imports the main
script (as ``__mp_main__``) to find what it defines. A script that calls ``sweep()`` at its top
level, outside ``if __name__ == "__main__":``, would call it again in every worker, where
multiprocessing refuses and each worker prints a traceback before the parent learns a worker
died. :func:`check_main_guard` reads the script instead: it finds the top-level statement of the
main module that is running the call (from the call stack) and raises a one-line
:class:`SweepError` unless that statement is an ``if`` on ``__name__``. Whatever it cannot read
(an interactive session, ``python -c``, a script it cannot parse) it lets through.

:func:`in_worker_bootstrap` is the fallback for a call the check let through: true while a
spawned worker is importing the main script, where ``sweep()`` then exits quietly instead.
"""

from __future__ import annotations

import ast
import multiprocessing
import sys
from pathlib import Path
from types import FrameType

from excavsim.study.variation import SweepError

__all__ = ["check_main_guard", "in_worker_bootstrap"]


def _module_frame(main_globals: dict) -> FrameType | None:
    """The frame running the main module's top-level code that leads to this call, if any."""
    frame: FrameType | None = sys._getframe(1)
    while frame is not None:
        if frame.f_code.co_name == "<module>" and frame.f_globals is main_globals:
            return frame
        frame = frame.f_back
    return None


def _tests_name(node: ast.stmt) -> bool:
    """``if`` on ``__name__`` (``if __name__ == "__main__":`` and its variants)."""
    return isinstance(node, ast.If) and any(
        isinstance(n, ast.Name) and n.id == "__name__" for n in ast.walk(node.test)
    )


def unguarded_line() -> tuple[str, int] | None:
    """(script, line) of a top-level call outside ``if __name__ ...`` in the main script."""
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if main is None or not isinstance(path, str):
        return None  # interactive, python -c, a notebook: the workers do not re-run anything
    frame = _module_frame(vars(main))
    if frame is None:
        return None
    line = frame.f_lineno
    try:
        tree = ast.parse(Path(path).read_text(encoding="utf-8"), filename=path)
    except (OSError, SyntaxError, ValueError):
        return None
    for node in tree.body:
        if node.lineno <= line <= (node.end_lineno or node.lineno):
            return None if _tests_name(node) else (path, line)
    return None


def check_main_guard() -> None:
    """:class:`SweepError` if the main script calls the sweep outside its ``__main__`` guard."""
    where = unguarded_line()
    if where is not None:
        path, line = where
        raise SweepError(
            f"{path}, line {line}: sweep() runs at the top level of the script, outside "
            "if __name__ == '__main__':, and each worker process would run the script again; "
            "put the call under that guard, or give workers=1"
        )


def in_worker_bootstrap() -> bool:
    """True while a spawned worker process imports the main script (multiprocessing's flag)."""
    process = multiprocessing.current_process()
    return multiprocessing.parent_process() is not None and bool(
        getattr(process, "_inheriting", False)
    )
