"""Fuzzing the front door: mutated built-in scenarios (tests/scenario_fuzz.py: types, magnitudes
such as 0, denormals, 1e300, inf, nan and 400-digit integers, deletions, unknown keys, deep nesting,
long texts, machine overrides and machine files, text-level corruptions of the TOML) through
``load_scenario`` and a short ``simulate`` (and its metrics), and through ``excavsim run``.

Each case must load or raise an input error (one line); a loaded case must run to its end, stop
with a reason in words, or raise an input error at set-up; the command line must exit 0, 1 or 2
with no traceback. Anything else fails the test, which shows the case's file.

Profiles: the default is fast (200 library cases, 30 command-line cases, derandomized: the same
cases every run). ``EXCAVSIM_FUZZ=long`` runs 10,000 library cases and 500 command-line cases,
random each time (about an hour on one core)::

    EXCAVSIM_FUZZ=long python -m pytest tests/test_fuzz_scenarios.py -q
"""

from __future__ import annotations

import os
import random
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cli_run import invoke
from scenario_fuzz import mutated_case, outcome

LONG = os.environ.get("EXCAVSIM_FUZZ", "fast") == "long"
CASES = 10_000 if LONG else 200
CLI_CASES = 500 if LONG else 30
ALLOWED = ("loaded-error", "ran", "set-up-error")
_SETTINGS = {
    "deadline": None,
    "derandomize": not LONG,
    "database": None,
    "suppress_health_check": [HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
}


@settings(max_examples=CASES, **_SETTINGS)
@given(rng=st.randoms(use_true_random=False))
def test_fuzzed_scenarios_load_and_run_or_say_why(rng: random.Random):
    with tempfile.TemporaryDirectory() as tmp:
        path = mutated_case(rng, Path(tmp))
        got = outcome(path)
        assert got in ALLOWED, f"{got}\n--- the case:\n{path.read_text(errors='replace')[:4000]}"


@settings(max_examples=CLI_CASES, **_SETTINGS)
@given(rng=st.randoms(use_true_random=False))
def test_fuzzed_scenarios_through_the_command_line(rng: random.Random, capsys):
    with tempfile.TemporaryDirectory() as tmp:
        path = mutated_case(rng, Path(tmp), short=True)
        code, out, err = invoke(capsys, "run", str(path), "--out", f"{tmp}/out", "--no-figure")
        shown = (
            f"exit {code}\n{err[-2000:]}\n--- the case:\n{path.read_text(errors='replace')[:3000]}"
        )
        assert code in (0, 1, 2), shown
        assert "Traceback" not in out + err, shown
