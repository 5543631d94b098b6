"""Shared test set-up: pyplot figures the tests make are closed after each test, and the designs
made at set-up (files.design_cache) are kept in a folder of the session's own.

Figures are made through pyplot (excavsim.viz.pyplot_figures) so that they can be shown; a test
that draws one and does not close it would otherwise keep it for the whole session (and
matplotlib warns past 20). The leak tests of tests/test_animation.py count open figures within
one test, which this does not hide.

``EXCAVSIM_CACHE_DIR`` is set (unless it already is) to a fresh temporary folder for the session,
inherited by the command-line tests' subprocesses: the tests neither read designs a former run
left in the user's cache nor leave theirs there.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile

import pytest

_MADE_CACHE: list[str] = []


def pytest_configure(config):
    if "EXCAVSIM_CACHE_DIR" not in os.environ:
        _MADE_CACHE.append(tempfile.mkdtemp(prefix="excavsim-test-cache-"))
        os.environ["EXCAVSIM_CACHE_DIR"] = _MADE_CACHE[-1]


def pytest_unconfigure(config):
    for folder in _MADE_CACHE:
        shutil.rmtree(folder, ignore_errors=True)


@pytest.fixture(autouse=True)
def _close_pyplot_figures():
    yield
    pyplot = sys.modules.get("matplotlib.pyplot")
    if pyplot is not None:
        pyplot.close("all")
