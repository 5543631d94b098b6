"""A user's own code named on the command line: ``FILE.py:NAME`` or ``package.module:NAME``.

``excavsim run SCENARIO --controller my_pid.py:StrokePID`` loads ``StrokePID`` from the file
``my_pid.py`` (or from an importable module), makes an instance when it is a class (called
without arguments), and checks that it has the controller protocol's ``init`` and ``step``
(:mod:`excavsim.control.protocol`); ``--contact my_soil.py:Soil`` does the same for a contact
model (``force``, :class:`excavsim.model.environment.ContactModel`). Every failure is one line:
:class:`~excavsim.control.protocol.ControllerError` or
:class:`~excavsim.model.environment.ContactModelError`.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path

from excavsim.control.protocol import ControllerError
from excavsim.model.environment import ContactModelError

_FORM = "give FILE.py:NAME or package.module:NAME"


def load_controller(spec: str) -> object:
    """The controller object ``spec`` names (see the module docstring)."""
    return _load(
        spec,
        "--controller",
        ("init", "step"),
        "a controller",
        "the protocol: init(setup) -> state, step(state, observation) -> (command, state)",
        ControllerError,
    )


def load_contact(spec: str) -> object:
    """The contact model ``spec`` names (see the module docstring)."""
    return _load(
        spec,
        "--contact",
        ("force",),
        "a contact model",
        "force(t, x, xdot, x_env, xdot_env) -> (fx, fy)",
        ContactModelError,
    )


def _load(
    spec: str, option: str, methods, what: str, protocol: str, error: type[Exception]
) -> object:
    where, sep, name = spec.rpartition(":")
    if not sep or not where or not name.isidentifier():
        raise error(f"{option} {spec!r}: {_FORM}")
    module = _module(spec, option, where, error)
    try:
        obj = getattr(module, name)
    except AttributeError:
        raise error(f"{option} {spec!r}: {where} has no {name!r}") from None
    if isinstance(obj, type):
        try:
            obj = obj()
        except (Exception, SystemExit) as exc:  # a user file may call sys.exit()
            raise error(f"{option} {spec!r}: {name}() raised {type(exc).__name__}: {exc}") from exc
    missing = [m for m in methods if not callable(getattr(obj, m, None))]
    if missing:
        raise error(
            f"{option} {spec!r}: {name} is not {what}: it has no {' or '.join(missing)} "
            f"({protocol})"
        )
    return obj


def _module(spec: str, option: str, where: str, error: type[Exception]):
    path = Path(where)
    if where.endswith(".py"):
        if not path.is_file():
            raise error(f"{option} {spec!r}: no such file {where}")
        module_name = f"excavsim_user_{abs(hash(str(path.resolve())))}"
        loader = importlib.util.spec_from_file_location(module_name, path)
        if loader is None or loader.loader is None:
            raise error(f"{option} {spec!r}: cannot load {where}")
        module = importlib.util.module_from_spec(loader)
        sys.modules[module_name] = module
        try:
            loader.loader.exec_module(module)
        except (Exception, SystemExit) as exc:  # a user file may call sys.exit()
            sys.modules.pop(module_name, None)
            raise error(
                f"{option} {spec!r}: loading {where} raised {type(exc).__name__}: {exc}"
            ) from exc
        return module
    try:
        return importlib.import_module(where)
    except (Exception, SystemExit) as exc:  # a user file may call sys.exit()
        raise error(
            f"{option} {spec!r}: importing {where} raised {type(exc).__name__}: {exc}; {_FORM}"
        ) from exc
