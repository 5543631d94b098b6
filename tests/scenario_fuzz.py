"""Mutated scenario files for the fuzz tests (tests/test_fuzz_scenarios.py), and a counter.

:func:`mutated_case` turns a ``random.Random`` into one case: a built-in scenario (and, sometimes,
a copy of its machine file) with a few mutations of its parsed tree (types, magnitudes, deletions,
unknown keys, deep nesting, long texts, machine overrides) or of its TOML text (deleted, repeated
or inserted characters, a long number, deep brackets), written to a folder. :func:`outcome` loads
it, runs it short and says how it ended: ``"loaded-error"`` (an input error), ``"ran"`` (completed
or stopped with a reason) or the class of anything else (a failure of the test).

``python tests/scenario_fuzz.py N [SEED]`` runs N cases and prints the outcomes by class (what the
reliability numbers of docs/parts/reliability.md were counted with).
"""

from __future__ import annotations

import dataclasses
import math
import random
import sys
import tomllib
import warnings
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

import excavsim
from excavsim.analysis.scoring import run_metrics, windows_for
from excavsim.config.scenario import ScenarioError, _render_toml, builtin_scenarios, builtin_source
from excavsim.control.protocol import ControllerError
from excavsim.model.environment import ContactModelError
from excavsim.model.machine import MachineError

INPUT_ERRORS = (ScenarioError, MachineError, ControllerError, ContactModelError)
SCENARIOS = tuple(builtin_scenarios())
MACHINE_TEXT = (resources.files("excavsim") / "data" / "machines" / "paper.toml").read_text(
    encoding="utf-8"
)
#: Each fuzzed run is at most this long [s] (and at most _MAX_SUBSTEPS plant steps).
RUN_CAP = 0.3
_MAX_SUBSTEPS = 40_000

_MAGNITUDES: tuple[Any, ...] = (
    0,
    0.0,
    -0.0,
    5e-324,
    1e-310,
    2.2250738585072014e-308,
    1e-19,
    1e-9,
    1e-6,
    0.1,
    -1,
    -1e9,
    1e9,
    4.5e8,
    6e6,
    6e4,
    1e15,
    1e300,
    -1e300,
    1.7976931348623157e308,
    -1.7976931348623157e308,
    math.inf,
    -math.inf,
    math.nan,
    10**300,
    -(10**300),
    2**63,
    2**64 + 1,
    True,
    False,
)
_TEXTS = (
    "",
    "x",
    "a" * 300,
    "a" * 300 + ".toml",
    "/nonexistent/machine.toml",
    "/",
    "/tmp",
    ".",
    "..",
    "machine.toml/x.toml",
    "paper",
    "npi",
    "line",
    "stroke-step",
    "boom",
    "mm",
    "kg",
    "km",
    "bar",
    "ms",
    "\u00e9\u00e8\u4e2d",
    "\x00",
)


def _deep(depth: int) -> Any:
    value: Any = 1.0
    for _ in range(depth):
        value = [value]
    return value


def _paths(tree: Any, prefix: tuple = ()) -> list[tuple]:
    """Every key/index path of a parsed tree (tables and lists), the root excluded."""
    out = []
    if isinstance(tree, dict):
        items = list(tree.items())
    elif isinstance(tree, list):
        items = list(enumerate(tree))
    else:
        return out
    for key, value in items:
        out.append((*prefix, key))
        out.extend(_paths(value, (*prefix, key)))
    return out


def _get(tree: Any, path: tuple) -> Any:
    for part in path:
        tree = tree[part]
    return tree


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _new_value(rng: random.Random, old: Any) -> Any:
    roll = rng.random()
    if isinstance(old, (int, float)) and not isinstance(old, bool) and roll < 0.35:
        scale = rng.choice((0.0, 0.1, 0.5, 0.99, 1.01, 2.0, 10.0, 1e3, 1e6, 1e-3, -1.0, 1e30))
        return old * scale
    if roll < 0.7:
        return rng.choice(_MAGNITUDES)
    if roll < 0.8:
        return rng.choice(_TEXTS)
    if roll < 0.85:
        return _deep(rng.choice((3, 40, 500)))
    if roll < 0.9:
        return rng.choice(([], {}, [1.0], [[1.0, 2.0]], {"value": 1.0}, [1.0, "x"], [True]))
    if isinstance(old, list):
        return [_new_value(rng, v) for v in old] if rng.random() < 0.5 else old * 3
    if isinstance(old, dict):
        return list(old.values())
    return [old, old]


def mutate_tree(rng: random.Random, tree: dict, overrides: bool = True) -> None:
    """Apply one mutation to a parsed TOML tree, in place."""
    paths = _paths(tree)
    choice = rng.random()
    if overrides and choice < 0.2:
        machine = tomllib.loads(MACHINE_TEXT)
        quantities = [p for p in _paths(machine) if isinstance(_get(machine, p), dict)]
        quantities = [p for p in quantities if "value" in _get(machine, p)]
        path = rng.choice(quantities)
        entry = dict(_get(machine, path))
        entry["value"] = _new_value(rng, entry["value"])
        node = tree.setdefault("machine_overrides", {})
        if not isinstance(node, dict):
            return
        for part in path[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                return
        node[path[-1]] = entry
        return
    if not paths:
        return
    numbers = [p for p in paths if _is_number(_get(tree, p))]
    if numbers and choice < 0.55:  # a plausible change: a number scaled (most such files run)
        path = rng.choice(numbers)
        parent = _get(tree, path[:-1])
        parent[path[-1]] *= rng.choice((0.0, 0.1, 0.5, 0.9, 1.1, 2.0, 10.0, -1.0))
        return
    path = rng.choice(paths)
    parent = _get(tree, path[:-1])
    key = path[-1]
    if choice < 0.35:  # delete
        del parent[key]
    elif choice < 0.45 and isinstance(parent, dict):  # unknown key
        parent[rng.choice(("extra", "Value", "unit ", "a" * 300))] = rng.choice(_MAGNITUDES)
    else:
        parent[key] = _new_value(rng, parent[key])


_TEXT_BITS = ("[", "]", "{", "}", "=", '"', "\n", ",", ".", "#", "9" * 400, "1e999", "nan", "x")


def mutate_text(rng: random.Random, text: str) -> str:
    """One text-level corruption of a TOML file."""
    i = rng.randrange(len(text))
    roll = rng.random()
    if roll < 0.2:
        return text[:i] + text[i + rng.randint(1, 40) :]
    if roll < 0.35:
        return text[:i]
    if roll < 0.6:
        return text[:i] + rng.choice(_TEXT_BITS) + text[i:]
    if roll < 0.7:
        lines = text.splitlines(keepends=True)
        j = rng.randrange(len(lines))
        return "".join(lines[: j + 1] + lines[j:])
    if roll < 0.8:
        return text + "\nx = " + "[" * 500 + "]" * 500 + "\n"
    digits = [k for k, c in enumerate(text) if c.isdigit()]
    if not digits:
        return text
    k = rng.choice(digits)
    return text[:k] + rng.choice(("9" * 400, "0000", "e300", ".5e-320", "e-330")) + text[k:]


def _render(tree: dict) -> str:
    """TOML text of a tree (deeply nested arrays need more than Python's default recursion)."""
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 5000))
    try:
        return _render_toml(tree)
    finally:
        sys.setrecursionlimit(limit)


def _short_tree(tree: dict) -> None:
    """A built-in's tree made a 1 s run (for the command line, which runs the whole file)."""
    tree["timing"]["duration"] = {"value": 1.0, "unit": "s"}
    if "start_time" in tree["path"]:
        tree["path"]["start_time"] = {"value": 0.1, "unit": "s"}
        tree["path"]["end_time"] = {"value": 0.8, "unit": "s"}
    if "stroke_step" in tree:
        tree["stroke_step"]["time"] = {"value": 0.3, "unit": "s"}
    tree.pop("scoring", None)


def mutated_case(rng: random.Random, folder: Path, short: bool = False) -> Path:
    """Write one mutated scenario (and maybe its mutated machine file) into ``folder``;
    ``short``: from a 1 s run of the built-in."""
    name = rng.choice(SCENARIOS)
    text = builtin_source(name)
    tree = tomllib.loads(text)
    if short:
        _short_tree(tree)
        text = _render(tree)
    if rng.random() < 0.2:  # a machine file of the user's, mutated
        machine_text = MACHINE_TEXT
        if rng.random() < 0.5:
            machine = tomllib.loads(MACHINE_TEXT)
            for _ in range(rng.randint(1, 2)):
                mutate_tree(rng, machine, overrides=False)
            machine_text = _render(machine)
        else:
            machine_text = mutate_text(rng, MACHINE_TEXT)
        (folder / "machine.toml").write_text(machine_text, encoding="utf-8")
        tree["machine"] = "machine.toml"
    if rng.random() < 0.75:
        for _ in range(rng.randint(1, 3)):
            mutate_tree(rng, tree)
        out = _render(tree)
    else:
        out = _render(tree) if tree["machine"] != "paper" else text
        for _ in range(rng.randint(1, 2)):
            out = mutate_text(rng, out)
    path = folder / "scenario.toml"
    path.write_text(out, encoding="utf-8")
    return path


def shortened(scenario):
    """The scenario with a run of at most RUN_CAP s and _MAX_SUBSTEPS plant steps (its timing
    replaced as is, past its validation: the fuzzed run is cut short like a run that stops)."""
    t = scenario.timing
    cap = min(RUN_CAP, _MAX_SUBSTEPS * t.plant_step)
    cap = max(cap, t.control_period)
    if t.duration <= cap:
        return scenario
    return dataclasses.replace(scenario, timing=dataclasses.replace(t, duration=cap))


def check_run(scenario) -> str:
    """Run the scenario (shortened) and score it; "ran", or raise what went wrong."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            result = excavsim.simulate(shortened(scenario))
        except INPUT_ERRORS as exc:
            assert "\n" not in str(exc), f"a multi-line error: {exc}"
            return "set-up-error"
        run_metrics(result, windows_for(scenario))
    n = len(result.t)
    expected = int(
        math.floor(shortened(scenario).timing.duration / scenario.timing.control_period + 1e-9)
    )
    if result.stop is None:
        assert n == expected, f"the run ended after {n} of {expected} ticks without a stop"
    else:
        assert result.stop.message and "state component" not in result.stop.message
    for name, values in result.signals.items():
        values = np.asarray(values)
        if name.startswith(("ref_", "env_", "desired_force")):
            assert np.all(np.isfinite(values)), f"{name}: not finite before the stop"
    return "ran"


def outcome(path: Path) -> str:
    """How one case ends: an allowed outcome, or the exception's class (a failure)."""
    try:
        try:
            scenario = excavsim.load_scenario(path)
        except INPUT_ERRORS as exc:
            assert "\n" not in str(exc), f"a multi-line error: {exc}"
            return "loaded-error"
        return check_run(scenario)
    except AssertionError as exc:
        return f"AssertionError: {str(exc)[:80]}"
    except Exception as exc:  # noqa: BLE001 - the fuzzer classifies everything else
        return f"{type(exc).__name__}: {str(exc)[:80]}"


def _warm_up() -> None:
    """Compile (or load) the kernels before the first timed case."""
    for name in ("step-boom", "paper-levelling"):
        excavsim.simulate(shortened(excavsim.load_scenario(name)))


def _case(seed: int) -> tuple[str, float]:
    import tempfile
    import time

    with tempfile.TemporaryDirectory() as tmp:
        path = mutated_case(random.Random(seed), Path(tmp))
        start = time.perf_counter()
        got = outcome(path)
        return got, time.perf_counter() - start


def main(argv: list[str]) -> None:
    """Count N cases' outcomes by class, each in a worker with a 60 s limit (a hang)."""
    import collections
    import multiprocessing

    n = int(argv[0]) if argv else 200
    seed = int(argv[1]) if len(argv) > 1 else 0
    counts: collections.Counter[str] = collections.Counter()
    examples: dict[str, list[int]] = collections.defaultdict(list)
    times: list[tuple[float, int]] = []
    pool = multiprocessing.Pool(1, initializer=_warm_up)
    for i in range(n):
        case_seed = seed * 1_000_003 + i
        try:
            got, took = pool.apply_async(_case, (case_seed,)).get(timeout=60)
        except multiprocessing.TimeoutError:
            pool.terminate()
            pool = multiprocessing.Pool(1, initializer=_warm_up)
            got, took = "hang (> 60 s)", 60.0
        counts[got.split(":")[0]] += 1
        examples[got].append(case_seed)
        times.append((took, case_seed))
    pool.terminate()
    for key, count in counts.most_common():
        print(f"{count:6d}  {key}")
    for key, seeds in examples.items():
        if key not in ("loaded-error", "ran", "set-up-error"):
            print(f"  {len(seeds):5d}  {key}  (seeds {seeds[:3]})")
    times.sort(reverse=True)
    print("slowest:", [(round(s, 2), i) for s, i in times[:5]])


if __name__ == "__main__":
    main(sys.argv[1:])
