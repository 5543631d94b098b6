"""Old and new code side by side: what ``bench_side_by_side.py`` and ``bench_units.py`` share.

The ``src/`` of a git commit is extracted into a folder (:func:`extract_src`), a job script runs
in a fresh process on either source tree and prints one JSON line (:func:`run_job`), in rounds
that take turns (:func:`interleaved_rounds`), and the
interleaved rounds are summed up as medians, their ratios new / old and the median of each
round's own ratio (:func:`summary`; old and new ran back to back in a round, so a slow drift of
the shared machine's speed cancels in that last one).
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tarfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def extract_src(commit: str, folder: Path) -> Path:
    """``src/`` of ``commit`` extracted into ``folder`` (made if missing); its path."""
    folder.mkdir(parents=True, exist_ok=True)
    archive = folder / "src.tar"
    with open(archive, "wb") as f:
        subprocess.run(["git", "archive", commit, "src"], cwd=ROOT, check=True, stdout=f)
    with tarfile.open(archive) as tar:
        tar.extractall(folder, filter="data")
    return folder / "src"


def run_job(src: Path, script: Path, *args: str) -> dict:
    """The JSON of the last line ``script`` prints, run with ``args`` on the source tree ``src``."""
    env = dict(os.environ, PYTHONPATH=str(src))
    done = subprocess.run(
        [sys.executable, str(script), *args],
        env=env,
        check=True,
        capture_output=True,
        text=True,
        cwd=script.parent,
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def interleaved_rounds(
    sources: dict[str, Path], worker: str, folder: Path, rounds: int, *args: str, log=False
) -> dict[str, list[dict]]:
    """The job ``worker`` (a script's text, written into ``folder``) on each source tree of
    ``sources`` ({label: src}), first once with ``"0"`` to warm the numba caches of each tree,
    then ``rounds`` times with ``args``, the trees taking turns; each run's JSON by label.
    ``log``: print each run's result as it comes."""
    script = folder / "job.py"
    script.write_text(worker)
    for src in sources.values():  # warm the numba caches of both before timing
        run_job(src, script, "0")
    out: dict[str, list[dict]] = {label: [] for label in sources}
    for i in range(rounds):
        for label, src in sources.items():
            out[label].append(run_job(src, script, *args))
            if log:
                print(f"round {i + 1} {label}: {out[label][-1]}", flush=True)
    return out


def summary(rounds: dict[str, list[dict]]) -> dict[str, dict]:
    """``median`` (per label and key), ``ratio_new_over_old`` of the medians and
    ``ratio_new_over_old_median_of_rounds`` of rounds ``{"old": [...], "new": [...]}``."""
    medians = {
        label: {key: statistics.median(r[key] for r in runs) for key in runs[0]}
        for label, runs in rounds.items()
    }
    return {
        "median": medians,
        "ratio_new_over_old": {
            key: medians["new"][key] / medians["old"][key] for key in medians["new"]
        },
        "ratio_new_over_old_median_of_rounds": {
            key: statistics.median(
                n[key] / o[key] for o, n in zip(rounds["old"], rounds["new"], strict=True)
            )
            for key in medians["new"]
        },
    }
