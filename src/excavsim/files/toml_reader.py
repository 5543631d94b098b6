"""Reading ``{ value = ..., unit = "...", source = "..." }`` data files: the part machine and
scenario files share.

A :class:`Reader` walks a parsed TOML dict, converts each quantity to SI once (:func:`units.to_si`)
and raises the caller's error class with one line ``"<origin>: <dotted key>: <what is allowed>"``.
It remembers every ``source`` it reads, keyed by the dotted key. Every value is checked against
its physical range (:mod:`excavsim.files.bounds`) once in SI, and a parsed file against the limits
of its structure (nesting depth, texts, list lengths) before anything reads it.
"""

from __future__ import annotations

import functools
import math
import tomllib
from collections.abc import Callable, Mapping, Sequence
from collections.abc import Set as AbstractSet
from pathlib import Path
from typing import Any

import numpy as np

from excavsim.files.bounds import BOUNDS, MAX_DEPTH, MAX_INTEGER, MAX_LIST, MAX_TEXT, Bound
from excavsim.files.units import KINDS, UnitError, to_si

# Sign rules of a quantity: "+" strictly positive, "0+" not negative, "" any finite value.
POSITIVE, NON_NEGATIVE, ANY = "+", "0+", ""


@functools.lru_cache(maxsize=64)
def _parsed(text: str) -> dict[str, Any]:
    return tomllib.loads(text)


def copy_tree(value: Any) -> Any:
    """A deep copy of parsed TOML (dicts, lists, immutable leaves), ~3x faster than deepcopy."""
    if isinstance(value, dict):
        return {k: copy_tree(v) for k, v in value.items()}
    if isinstance(value, list):
        return [copy_tree(v) for v in value]
    return value  # str, numbers, bools, dates: immutable


def parse_toml(text: str) -> dict[str, Any]:
    """``tomllib.loads`` with a cache: sweeps re-read the same files thousands of times.

    Returns a fresh copy each time (callers edit the parsed tree); raises ``TOMLDecodeError``.
    """
    return copy_tree(_parsed(text))


#: The largest file read [bytes] (the built-ins are below 10 kB).
MAX_FILE_BYTES = 1_000_000


def load_toml(path: Path, error: type[ValueError], what: str) -> tuple[str, dict[str, Any]]:
    """Text and parsed content of a TOML file; a one-line ``error`` if it cannot be read, is not
    valid TOML or breaks the limits of :func:`structure_problem`."""
    try:
        if path.stat().st_size > MAX_FILE_BYTES:
            raise error(
                f"{what} file {path}: larger than {MAX_FILE_BYTES} bytes; not a {what} file"
            )
        raw = path.read_bytes()
    except (OSError, ValueError) as exc:
        if isinstance(exc, error):
            raise
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise error(f"{what} file {path}: cannot be read: {reason}") from None
    try:
        text = raw.decode("utf-8")
        data = parse_toml(text)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        first_line = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise error(f"{what} file {path}: not valid TOML (UTF-8 text): {first_line}") from None
    except RecursionError:
        raise error(
            f"{what} file {path}: tables or arrays nested too deeply (at most {MAX_DEPTH} levels)"
        ) from None
    problem = _text_problem(text)
    if problem:
        raise error(f"{what} file {path}: {problem}")
    return text, data


@functools.lru_cache(maxsize=64)
def _text_problem(text: str) -> str:
    """:func:`structure_problem` of a file's parsed content, kept by its text as the parse is
    (:func:`parse_toml`): a sweep reads the same machine file for every variant."""
    return structure_problem(_parsed(text))


def structure_problem(tree: Any, depth: int = 0) -> str:
    """'' when a parsed file keeps the limits of :mod:`excavsim.files.bounds` (at most MAX_DEPTH
    levels of tables and lists, texts of at most MAX_TEXT characters, lists of at most MAX_LIST
    elements), else ``"<dotted key>: <what is allowed>"``. Iterative: a list nested 100,000 deep
    must not exhaust the stack. A node's dotted key is spelled only for the message: each node
    carries a link to its parent's (the check runs for every variant of a sweep). ``depth``: how
    deep ``tree`` sits in a file (a value written into one; the key the message names is then
    relative to ``tree``)."""
    stack: list[tuple[Any, Any, int]] = [(tree, None, depth)]
    while stack:
        node, path, depth = stack.pop()
        if isinstance(node, str):
            if len(node) > MAX_TEXT:
                return f"{_dotted(path)}: a text of at most {MAX_TEXT} characters, got {len(node)}"
            continue
        if isinstance(node, Mapping):
            children = [(v, (path, k, False)) for k, v in node.items()]
            children += [(k, (path, k, False)) for k in node]  # the keys' texts
        elif isinstance(node, list):
            if len(node) > MAX_LIST:
                return f"{_dotted(path)}: a list of at most {MAX_LIST} elements, got {len(node)}"
            children = [(v, (path, i, True)) for i, v in enumerate(node)]
        else:
            continue
        if depth >= MAX_DEPTH:
            return f"{_dotted(path)}: tables and lists nested at most {MAX_DEPTH} levels deep"
        stack.extend((value, sub, depth + 1) for value, sub in children)
    return ""


def _dotted(path) -> str:
    """The dotted key of a :func:`structure_problem` path link (parent link, key or index,
    whether an index)."""
    parts: list[str] = []
    while path is not None:
        path, step, index = path
        parts.append(f"[{step}]" if index else f".{step}")
    text = "".join(reversed(parts)).removeprefix(".")
    return text or "the file"


class Reader:
    """Reads quantities of one file, converts them to SI and remembers each source.

    Parameters
    ----------
    origin : prefix of every message (usually the file's path)
    error : the exception class raised (``MachineError``, ``ScenarioError``)
    source_required : whether every quantity must carry ``source = "..."``
    """

    def __init__(self, origin: str, error: type[ValueError], source_required: bool = True):
        self.origin = origin
        self.error = error
        self.source_required = source_required
        self.sources: dict[str, str] = {}

    @property
    def template(self) -> str:
        """How a quantity is written, for messages."""
        if self.source_required:
            return '{ value = ..., unit = "...", source = "..." }'
        return '{ value = ..., unit = "..." }'

    def fail(self, where: str, message: str) -> ValueError:
        return self.error(f"{self.origin}: {where}: {message}")

    def check_keys(self, table: Mapping[str, Any], where: str, allowed: AbstractSet[str]) -> None:
        for key in table:
            if key not in allowed:
                name = f"{where}.{key}" if where else key
                raise self.fail(name, f"unknown key; allowed: {', '.join(sorted(allowed))}")

    def section(self, data: Mapping[str, Any], name: str, prefix: str = "") -> Mapping[str, Any]:
        if name not in data:
            raise self.fail(prefix + name, f"missing section; add a [{prefix}{name}] table")
        section = data[name]
        if not isinstance(section, Mapping):
            raise self.fail(prefix + name, f"must be a table [{prefix}{name}], got {section!r}")
        return section

    def entry(self, section: Mapping[str, Any], where: str, key: str, kind: str) -> Mapping:
        """The ``{value, unit, source}`` table at ``section[key]``, its parts checked."""
        if key not in section:
            raise self.fail(where, f"missing; give {self.template} with {KINDS[kind].hint}")
        entry = section[key]
        if not isinstance(entry, Mapping):
            raise self.fail(where, f"must be a table {self.template}")
        extra = set(entry) - {"value", "unit", "source"}
        if extra:
            raise self.fail(
                where, f"unknown entry {sorted(extra)[0]!r}; allowed: value, unit, source"
            )
        required = ("value", "unit", "source") if self.source_required else ("value", "unit")
        for part in required:
            if part not in entry:
                expected = {
                    "value": "a number",
                    "unit": KINDS[kind].hint,
                    "source": "a text: the paper's table or the assumption and its reason",
                }
                raise self.fail(where, f"missing {part}; give {part} = {expected[part]}")
        if "source" in entry:
            if not self.source_required and not isinstance(entry["source"], str):
                raise self.fail(where, f"source must be a text, got {entry['source']!r}")
            self.sources[where] = str(entry["source"])
        return entry

    def number(self, where: str, value: Any, what: str | Callable[[], str] = "value") -> float:
        """A finite TOML number (not a bool, no integer beyond 2^63); ``what`` (or ``what()``)
        names it in a message."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            name = what() if callable(what) else what
            raise self.fail(where, f"{name} must be a number, got {_shown(value)}")
        if isinstance(value, int) and abs(value) > MAX_INTEGER:
            name = what() if callable(what) else what
            raise self.fail(
                where,
                f"{name} must be at most 2^63 in size, got {_shown(value)} ({len(str(value))} digits)",
            )
        if not math.isfinite(value):
            name = what() if callable(what) else what
            raise self.fail(where, f"{name} must be finite, got {value!r}")
        return float(value)

    def convert(self, where: str, kind: str, value: float, unit: Any) -> float:
        """``value`` in ``unit`` (a text pint reads, of ``kind``'s dimension) in SI."""
        if not isinstance(unit, str):
            raise self.fail(where, f"unit must be a text, {KINDS[kind].hint}; got {_shown(unit)}")
        try:
            return to_si(kind, float(value), unit)
        except UnitError as exc:
            raise self.fail(where, exc.args[0]) from None

    def check_sign(self, where: str, si: float, rule: str, shown: Callable[[], str]) -> None:
        """Raise unless ``si`` obeys ``rule``; ``shown()`` words the value as written."""
        if rule == POSITIVE and not si > 0.0:
            raise self.fail(where, f"must be positive (> 0), got {shown()}")
        if rule == NON_NEGATIVE and si < 0.0:
            raise self.fail(where, f"must not be negative (>= 0), got {shown()}")

    def check_bound(
        self, where: str, si: float, kind: str, rule: str, shown: Callable[[], str],
        bound: Bound | None = None,
    ) -> None:  # fmt: skip
        """Raise unless ``si`` lies in ``bound`` (default: its kind's, files.bounds.BOUNDS)."""
        b = bound if bound is not None else BOUNDS[kind]
        problem = b.problem(si, rule)
        if problem:
            raise self.fail(where, f"{problem}, got {shown()}")

    def quantity(
        self,
        section: Mapping[str, Any],
        where: str,
        key: str,
        kind: str,
        rule: str = ANY,
        bound: Bound | None = None,
    ) -> float:
        """A scalar quantity in SI, within ``bound`` (default: its kind's)."""
        entry = self.entry(section, where, key, kind)
        value = self.number(where, entry["value"])
        si = self.convert(where, kind, value, entry["unit"])

        def shown() -> str:
            return f"{entry['value']!r} {entry['unit']}"

        self.check_sign(where, si, rule, shown)
        self.check_bound(where, si, kind, rule, shown, bound)
        return si

    def vector(
        self,
        section: Mapping[str, Any],
        where: str,
        key: str,
        kind: str,
        length: int | None,
        rule: str = ANY,
        names: Sequence[str] = (),
        bound: Bound | None = None,
    ) -> np.ndarray:
        """A list quantity, every element converted to SI; shape (length,), read-only.

        ``names`` label the elements in messages (e.g. ``("boom", "arm", "bucket")``).
        """
        entry = self.entry(section, where, key, kind)
        values, unit = entry["value"], entry["unit"]
        labels = f" ({', '.join(names)})" if names else ""
        if not isinstance(values, list):
            count = f"{length} numbers" if length is not None else "numbers"
            raise self.fail(where, f"value must be a list of {count}{labels}, got {_shown(values)}")
        if length is not None and len(values) != length:
            raise self.fail(
                where,
                f"value must be a list of {length} numbers{labels}, got {len(values)}: "
                f"{_shown(values)}",
            )
        out = np.empty(len(values))
        for i, v in enumerate(values):
            label = names[i] if i < len(names) else f"element {i + 1}"
            # messages worded only on failure (a sweep reads these thousands of times)
            item = self.number(where, v, what=functools.partial("value ({})".format, label))
            out[i] = self.convert(where, kind, item, unit)
            shown = functools.partial("{!r} {} ({})".format, values, unit, label)
            self.check_sign(where, out[i], rule, shown)
            self.check_bound(where, out[i], kind, rule, shown, bound)
        out.setflags(write=False)
        return out


def _shown(value: Any) -> str:
    """``repr(value)`` cut to 80 characters (a 400-digit number or a long list in a message)."""
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."
