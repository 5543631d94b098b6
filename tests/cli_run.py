"""Running the command line in-process for the tests (imported by the test modules that do)."""

from __future__ import annotations

import pytest

from excavsim import cli


def invoke(capsys, *args):
    """Run ``excavsim *args`` in-process through the console entry point: (code, stdout, stderr)."""
    with pytest.raises(SystemExit) as exc:
        cli.main(list(args))
    out = capsys.readouterr()
    return exc.value.code, out.out, out.err
