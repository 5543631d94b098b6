"""A user's own code named on the command line: ``FILE.py:NAME`` or ``package.module:NAME``.

``excavsim run SCENARIO --controller my_pid.py:StrokePID`` loads ``StrokePID`` from the file
``my_pid.py`` (or from an importable module), makes an instance when it is a class (called
without arguments), and checks that it has the controller protocol's ``init`` and ``step``
(:mod:`excavsim.control.protocol`). Every failure is one :class:`ControllerError` line.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path

from excavsim.control.protocol import ControllerError

_FORM = "give FILE.py:NAME or package.module:NAME"


def load_controller(spec: str) -> object:
    """The controller object ``spec`` names (see the module docstring)."""
    where, sep, name = spec.rpartition(":")
    if not sep or not where or not name.isidentifier():
        raise ControllerError(f"--controller {spec!r}: {_FORM}")
    module = _module(spec, where)
    try:
        obj = getattr(module, name)
    except AttributeError:
        raise ControllerError(f"--controller {spec!r}: {where} has no {name!r}") from None
    if isinstance(obj, type):
        try:
            obj = obj()
        except Exception as exc:
            raise ControllerError(
                f"--controller {spec!r}: {name}() raised {type(exc).__name__}: {exc}"
            ) from exc
    missing = [m for m in ("init", "step") if not callable(getattr(obj, m, None))]
    if missing:
        raise ControllerError(
            f"--controller {spec!r}: {name} is not a controller: it has no {' or '.join(missing)} "
            "(the protocol: init(setup) -> state, step(state, observation) -> (command, state))"
        )
    return obj


def _module(spec: str, where: str):
    path = Path(where)
    if where.endswith(".py"):
        if not path.is_file():
            raise ControllerError(f"--controller {spec!r}: no such file {where}")
        module_name = f"excavsim_user_{abs(hash(str(path.resolve())))}"
        loader = importlib.util.spec_from_file_location(module_name, path)
        if loader is None or loader.loader is None:
            raise ControllerError(f"--controller {spec!r}: cannot load {where}")
        module = importlib.util.module_from_spec(loader)
        sys.modules[module_name] = module
        try:
            loader.loader.exec_module(module)
        except Exception as exc:
            sys.modules.pop(module_name, None)
            raise ControllerError(
                f"--controller {spec!r}: loading {where} raised {type(exc).__name__}: {exc}"
            ) from exc
        return module
    try:
        return importlib.import_module(where)
    except Exception as exc:
        raise ControllerError(
            f"--controller {spec!r}: importing {where} raised {type(exc).__name__}: {exc}; {_FORM}"
        ) from exc
