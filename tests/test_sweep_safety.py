"""A sweep's safety: one sweep at a time on an output, refused variants as rows, SIGTERM like Ctrl-C,
bounded seeds, no stale files after a kill, storage faults on one line, the __main__ guard, and the
rule that runs small sweeps in the process (docs/parts/sweeps.md)."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import textwrap
import time
import types
from pathlib import Path

import psutil
import pyarrow.parquet as pq
import pytest

from cli_run import invoke
from excavsim.config.scenario import Integrator, Timing, load_scenario
from excavsim.study import batch
from excavsim.study.batch import SweepError, sweep
from excavsim.study.lock import lock_path
from excavsim.study.main_guard import unguarded_line
from excavsim.study.store import parts_dir, remove_leftovers, temporaries_of

MASS = "machine.boom.mass"
SRC = Path(__file__).resolve().parents[1] / "src"
PATIENCE_S = 300  # how long a test waits for a subprocess at most (a stuck one fails, not hangs)


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory):
    """paper-levelling cut to 3 s (the force is scored on [2, 3] s), as a file for the CLI."""
    short = (
        load_scenario("paper-levelling")
        .with_value("path.end_time", 2.0)
        .with_value("timing.duration", 3.0)
    )
    path = tmp_path_factory.mktemp("scenario") / "short.toml"
    path.write_text(short.source, encoding="utf-8")
    return path


def _random(samples: int, seed: int) -> list[str]:
    return ["--random", f"{MASS}=-20%:+20%", "--samples", str(samples), "--seed", str(seed)]


def _env() -> dict[str, str]:
    path = os.pathsep.join(p for p in (str(SRC), os.environ.get("PYTHONPATH")) if p)
    return {**os.environ, "PYTHONPATH": path}


def _cli(*args: str, **kwargs) -> subprocess.Popen:
    """``python -m excavsim *args`` in a new process (this checkout's sources first)."""
    return subprocess.Popen(
        [sys.executable, "-m", "excavsim", *args],
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kwargs,
    )


def _python(code: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", code, *args],
        env=_env(),
        capture_output=True,
        text=True,
        timeout=PATIENCE_S,
    )


def _one_error_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("excavsim: error: "), err
    assert "Traceback" not in err
    return lines[0]


def _same_table(a: Path, b: Path) -> None:
    ta, tb = pq.read_table(a), pq.read_table(b)
    assert ta.equals(tb) and ta.schema.metadata == tb.schema.metadata


def _stale(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if p.name.endswith(".tmp") or p.name.endswith(".parts")]


@pytest.fixture(scope="module")
def reference(scenario_file, tmp_path_factory):
    """The table of an uninterrupted sweep of 6 samples, seed 3, in this process."""
    out = tmp_path_factory.mktemp("reference") / "results.parquet"
    sweep(str(scenario_file), random=[f"{MASS}=-20%:+20%"], samples=6, seed=3, out=out, workers=1)
    return out


# ------------------------------------------------------------------------ one sweep at a time
def test_a_sweep_on_an_output_another_process_holds_is_refused_at_once(
    capsys, tmp_path, scenario_file, reference
):
    out = tmp_path / "results.parquet"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys; from filelock import FileLock; lock = FileLock(sys.argv[1]); "
            "lock.acquire(); print('held', flush=True); sys.stdin.read()",
            str(lock_path(out)),
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        args = ["sweep", str(scenario_file), *_random(6, 3), "--workers", "1", "--out", str(out)]
        code, stdout, err = invoke(capsys, *args)
        assert code == 2 and stdout == ""
        line = _one_error_line(err)
        assert f"--out {out}: another sweep is writing it" in line
        assert not out.exists() and not parts_dir(out).exists()
    finally:
        assert holder.stdin is not None
        holder.stdin.close()  # the holder ends: the system releases its lock
        holder.wait(PATIENCE_S)
    code, _, err = invoke(capsys, *args)
    assert code == 0, err
    _same_table(out, reference)


def test_two_sweeps_started_together_on_one_output_are_never_mixed(tmp_path, scenario_file):
    out = tmp_path / "results.parquet"
    procs = {
        seed: _cli(
            "sweep", str(scenario_file), *_random(6, seed), "--workers", "1", "--out", str(out)
        )
        for seed in (3, 4)
    }
    results = {seed: p.communicate(timeout=PATIENCE_S) for seed, p in procs.items()}
    codes = {seed: p.returncode for seed, p in procs.items()}
    assert sorted(codes.values()) == [0, 2], results  # one ran; the other was refused
    winner = next(s for s, c in codes.items() if c == 0)
    loser = next(s for s, c in codes.items() if c == 2)
    line = _one_error_line(results[loser][1])
    # refused while the winner held the lock, or after it finished (then the table exists)
    assert "another sweep is writing it" in line or "exists; give --resume" in line
    table = pq.read_table(out)
    assert set(table.column("seed").to_pylist()) == {winner} and table.num_rows == 6
    ref = tmp_path / "ref.parquet"
    sweep(str(scenario_file), random=[f"{MASS}=-20%:+20%"], samples=6, seed=winner, out=ref)
    _same_table(out, ref)
    resumed = _cli(
        "sweep", str(scenario_file), *_random(6, loser), "--workers", "1", "--out", str(out),
        "--resume",
    )  # fmt: skip
    _, err = resumed.communicate(timeout=PATIENCE_S)
    assert resumed.returncode == 2 and "is a different sweep (seed:" in _one_error_line(err)
    _same_table(out, ref)


# ------------------------------------------------------------------------ refused variants
def test_a_refused_variant_is_a_row_and_the_sweep_completes(capsys, tmp_path, scenario_file):
    """An arm meter-out ratio of 1e-4 has no holding state on the sealed piston (the holding spool
    would open 3.4 times fully): simulate refuses it at set-up."""
    out = tmp_path / "results.parquet"
    args = ["sweep", str(scenario_file), "--vary", "machine.arm.meter_out_ratio=0.0001,1"]
    code, stdout, err = invoke(capsys, *args, "--workers", "1", "--out", str(out))
    assert code == 0, err
    refused, complete = pq.read_table(out).to_pylist()
    assert refused["status"] == "refused" and refused["contour_error_rms_mm"] is None
    assert "arm cylinder: holding at rest needs spool" in refused["reason"]
    assert complete["status"] == "complete"
    assert "refused" in stdout
    code, stdout, err = invoke(capsys, *args, "--workers", "1", "--out", str(out), "--resume")
    assert code == 0 and "0 simulated now" in stdout
    # the same rows from worker processes
    assert sweep(
        str(scenario_file), vary=["machine.arm.meter_out_ratio=0.0001,1"], workers=2, chunk_size=1
    ).equals(pq.read_table(out))


def test_a_refusal_keeps_the_message_and_names_other_errors():
    assert batch.refusal(ValueError("arm cylinder:\n no  holding")) == "arm cylinder: no holding"
    assert batch.refusal(IndexError("index 3")) == "IndexError: index 3"


# ------------------------------------------------------------------------ seeds
@pytest.mark.parametrize("seed", [str(2**63), str(2**64 + 5), "-1"])
def test_a_seed_out_of_range_is_one_line_before_any_run(capsys, tmp_path, scenario_file, seed):
    out = tmp_path / "results.parquet"
    code, stdout, err = invoke(
        capsys, "sweep", str(scenario_file), "--random", f"{MASS}=-20%:+20%", "--samples", "2",
        "--seed", seed, "--out", str(out),
    )  # fmt: skip
    assert code == 2 and stdout == ""
    assert f"--seed {seed}: must be a whole number from 0 to 2^63 - 1" in _one_error_line(err)
    assert list(tmp_path.iterdir()) == []


def test_the_largest_seed_runs_and_is_stored(scenario_file):
    table = sweep(
        str(scenario_file), random=[f"{MASS}=-20%:+20%"], samples=1, seed=2**63 - 1, workers=1
    )
    assert table.column("seed").to_pylist() == [2**63 - 1]
    with pytest.raises(SweepError, match="from 0 to 2"):
        sweep(str(scenario_file), random=[f"{MASS}=-20%:+20%"], samples=1, seed=2**63)


# ------------------------------------------------------------------------ SIGTERM
def _wait_for(condition, what: str) -> None:
    deadline = time.monotonic() + PATIENCE_S
    while not condition():
        assert time.monotonic() < deadline, f"gave up waiting for {what}"
        time.sleep(0.02)


def _running(process: psutil.Process) -> bool:
    """Alive and not a zombie (an ended child not yet reaped by whoever adopted it)."""
    try:
        return process.is_running() and process.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def test_sigterm_ends_the_workers_and_resume_gives_the_uninterrupted_table(
    capsys, tmp_path, scenario_file
):
    out = tmp_path / "results.parquet"
    args = ["sweep", str(scenario_file), *_random(120, 5), "--chunk-size", "1"]
    proc = _cli(*args, "--workers", "2", "--out", str(out))
    parent = psutil.Process(proc.pid)
    _wait_for(lambda: any(parts_dir(out).glob("part-*.parquet")), "the first chunk")
    workers = parent.children(recursive=True)
    assert proc.poll() is None, "the sweep ended before the test could interrupt it"
    assert len(workers) >= 2  # the worker processes (and multiprocessing's resource tracker)
    proc.send_signal(signal.SIGTERM)
    stdout, err = proc.communicate(timeout=PATIENCE_S)
    assert proc.returncode == 130 and stdout == ""
    line = _one_error_line(err)
    assert "terminated (SIGTERM)" in line and "--resume" in line
    _, alive = psutil.wait_procs(workers, timeout=60)
    assert [p for p in alive if _running(p)] == [], f"children left running: {alive}"
    kept = list(parts_dir(out).glob("part-*.parquet"))
    assert 1 <= len(kept) < 120 and not out.exists()
    code, _, err = invoke(capsys, *args, "--workers", "1", "--out", str(out), "--resume")
    assert code == 0, err
    ref = tmp_path / "uninterrupted.parquet"
    code, _, err = invoke(capsys, *args, "--workers", "1", "--out", str(ref))
    assert code == 0, err
    _same_table(out, ref)
    assert _stale(tmp_path) == []


# ------------------------------------------------------------------------ kills and leftovers
_DIE = """
import os, shutil, sys
from pathlib import Path
from excavsim.study.batch import sweep

where, scenario, out = sys.argv[1:]
replace, rmtree = os.replace, shutil.rmtree


def dying_replace(src, dst):
    if where == "table" and Path(dst).name == "results.parquet":
        os._exit(9)  # killed with the merged table written to its temporary name
    if where == "parts" and Path(src).name == "results.parquet.parts":
        os._exit(9)  # killed with the table in place, before the chunks are removed
    return replace(src, dst)


def dying_rmtree(path, *args, **kwargs):
    if where == "trash" and ".parts." in Path(path).name and Path(path).exists():
        next(Path(path).glob("part-*")).unlink()
        os._exit(9)  # killed while the chunks are removed
    return rmtree(path, *args, **kwargs)


os.replace, shutil.rmtree = dying_replace, dying_rmtree
if __name__ == "__main__":
    sweep(scenario, random=["machine.boom.mass=-20%:+20%"], samples=6, seed=3, out=out,
          workers=1, chunk_size=2)
"""


@pytest.mark.parametrize("where", ["table", "parts", "trash"])
def test_a_kill_during_the_merge_leaves_nothing_stale_after_resume(
    capsys, tmp_path, scenario_file, reference, where
):
    out = tmp_path / "results.parquet"
    killed = _python(_DIE, where, str(scenario_file), str(out))
    assert killed.returncode == 9, killed.stderr
    assert _stale(tmp_path) != []  # what the kill left: a temporary table, chunks, a trash folder
    args = ["sweep", str(scenario_file), *_random(6, 3), "--workers", "1", "--out", str(out)]
    code, stdout, err = invoke(capsys, *args, "--resume")
    assert code == 0, err
    assert "0 simulated now" in stdout  # every chunk had been written
    assert _stale(tmp_path) == []
    _same_table(out, reference)


def test_leftovers_are_only_those_of_this_output(tmp_path):
    out = tmp_path / "results.parquet"
    mine = [
        tmp_path / ".results.parquet.123-0123456789ab.tmp",
        tmp_path / ".results.png.77-ba9876543210.tmp",
    ]
    trash = tmp_path / ".results.parquet.parts.5-00000000000f.tmp"
    others = [
        tmp_path / ".results.parquet.x.123-0123456789ab.tmp",  # another output's temporary
        tmp_path / ".results.parquet.123.tmp",
        tmp_path / "notes.txt",
    ]
    for p in mine + others:
        p.write_text("x")
    trash.mkdir()
    (trash / "part-00000.parquet").write_text("x")
    assert temporaries_of(out) == [mine[0]] and temporaries_of(parts_dir(out)) == [trash]
    remove_leftovers(out, out, parts_dir(out), out.with_suffix(".png"))
    assert sorted(tmp_path.iterdir()) == sorted(others)


# ------------------------------------------------------------------------ storage faults
def test_out_under_a_file_is_one_line(capsys, tmp_path, scenario_file):
    a_file = tmp_path / "a-file"
    a_file.write_text("x")
    out = a_file / "sub" / "results.parquet"
    code, stdout, err = invoke(
        capsys, "sweep", str(scenario_file), *_random(2, 0), "--out", str(out)
    )
    assert code == 2 and stdout == ""
    assert f"--out {out}: {a_file} is a file, not a folder" in _one_error_line(err)


def test_permission_denied_on_a_chunk_is_one_line(capsys, tmp_path, scenario_file, monkeypatch):
    from excavsim.study import store

    def refuse(table, path):
        raise PermissionError(errno.EACCES, "Permission denied", str(path))

    monkeypatch.setattr(store, "_write_table", refuse)
    out = tmp_path / "results.parquet"
    code, stdout, err = invoke(
        capsys, "sweep", str(scenario_file), *_random(2, 0), "--workers", "1", "--out", str(out)
    )
    assert code == 2 and stdout == ""
    line = _one_error_line(err)
    assert f"--out {out}: cannot write {parts_dir(out) / 'part-00000.parquet'}" in line
    assert "(Permission denied); give --out a folder you may write" in line


@pytest.fixture
def tmpfs(tmp_path):
    """A small tmpfs mounted on a fresh folder (root only): real read-only and full-disk faults."""
    where = tmp_path / "mnt"
    where.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=48k", "tmpfs", str(where)], capture_output=True
    )
    if mounted.returncode != 0:
        pytest.skip("needs a tmpfs mount (root)")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def _remount(where: Path, options: str) -> None:
    subprocess.run(["mount", "-o", f"remount,{options}", str(where)], check=True)


def test_a_read_only_folder_is_one_line(capsys, tmpfs, scenario_file):
    _remount(tmpfs, "ro")
    out = tmpfs / "results.parquet"
    code, stdout, err = invoke(
        capsys, "sweep", str(scenario_file), *_random(2, 0), "--out", str(out)
    )
    assert code == 2 and stdout == ""
    line = _one_error_line(err)
    assert f"--out {out}: cannot create the lock file {lock_path(out)}" in line
    assert "(Read-only file system); give --out a writable folder" in line


def test_a_full_disk_is_one_line_and_resume_completes(capsys, tmpfs, scenario_file, reference):
    out = tmpfs / "results.parquet"
    args = ["sweep", str(scenario_file), *_random(6, 3), "--workers", "1", "--chunk-size", "1"]
    code, stdout, err = invoke(capsys, *args, "--out", str(out))
    assert code == 2 and stdout == ""
    line = _one_error_line(err)
    assert f"--out {out}: cannot write" in line and "(No space left on device)" in line
    assert "free some space, then continue with --resume" in line
    assert [p for p in tmpfs.rglob("*.tmp")] == []  # the cut-off file was removed
    _remount(tmpfs, "size=8m")  # space freed
    code, _, err = invoke(capsys, *args, "--out", str(out), "--resume")
    assert code == 0, err
    _same_table(out, reference)


# ------------------------------------------------------------------------ the __main__ guard
def _run_as_main(monkeypatch, tmp_path, source: str):
    """Run ``source`` as the main script (its ``probe()`` calls record unguarded_line())."""
    path = tmp_path / "script.py"
    path.write_text(source, encoding="utf-8")
    main = types.ModuleType("__main__")
    main.__file__ = str(path)
    seen: list = []
    main.probe = lambda: seen.append(unguarded_line())  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "__main__", main)
    exec(compile(source, str(path), "exec"), vars(main))
    return str(path), seen


def test_the_guard_check_finds_a_top_level_call(monkeypatch, tmp_path):
    source = textwrap.dedent(
        """\
        import sys
        probe()

        def work():
            probe()

        work()
        if __name__ == "__main__":
            probe()
            work()
        """
    )
    path, seen = _run_as_main(monkeypatch, tmp_path, source)
    assert seen == [(path, 2), (path, 7), None, None]


def test_this_test_process_is_guarded():
    assert unguarded_line() is None  # pytest's own entry point has its guard


def test_an_unguarded_script_is_one_error_before_any_worker_starts(tmp_path, scenario_file):
    script = tmp_path / "unguarded.py"
    script.write_text(
        "from excavsim.study.batch import sweep\n"
        f"sweep({str(scenario_file)!r}, vary=['{MASS}=-10%,0%,10%,20%'], workers=2)\n",
        encoding="utf-8",
    )
    done = subprocess.run(
        [sys.executable, str(script)], env=_env(), capture_output=True, text=True,
        timeout=PATIENCE_S,
    )  # fmt: skip
    assert done.returncode == 1
    assert done.stderr.count("Traceback") == 1 and "spawn_main" not in done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith(f"excavsim.study.variation.SweepError: {script}, line 2: sweep() runs")
    assert "outside if __name__ == '__main__':" in last


# ------------------------------------------------------------------------ small sweeps in-process
class _NoPool(Exception):
    pass


def test_a_small_sweep_runs_in_the_process_unless_workers_are_given(monkeypatch, scenario_file):
    def no_pool(self, n):
        raise _NoPool(n)

    monkeypatch.setattr(batch._Local, "__init__", no_pool)
    vary = [f"{MASS}=-10%,0%,10%"]
    # 3 runs of 6000 steps: ~0.02 s estimated, far below IN_PROCESS_BELOW_S
    assert sweep(str(scenario_file), vary=vary, chunk_size=1).num_rows == 3
    with pytest.raises(_NoPool):
        sweep(str(scenario_file), vary=vary, chunk_size=1, workers=2)  # asked for: a pool
    monkeypatch.setattr(batch, "IN_PROCESS_BELOW_S", 0.0)
    monkeypatch.setattr(batch, "default_workers", lambda: 2)
    with pytest.raises(_NoPool):
        sweep(str(scenario_file), vary=vary, chunk_size=1)  # not small: on all cores


# ------------------------------------------------------------------------ the serial estimate
def _timing(integrator: str, plant_step: float = 0.5e-3, duration: float = 10.0) -> Timing:
    return Timing(duration, 4e-3, plant_step, Integrator(integrator))


def test_the_estimate_of_an_error_controlled_pair_counts_periods_not_plant_steps():
    # the pairs take about one step a period whatever plant_step says (it is the RK4 step)
    dp54 = batch.estimated_seconds(_timing("dp54"), 100)
    assert batch.estimated_seconds(_timing("dp54", plant_step=0.1e-3), 100) == dp54
    assert batch.estimated_seconds(_timing("bs32"), 100) == dp54
    per_run = batch.SECONDS_PER_RUN + 2500 * batch.SECONDS_PER_PERIOD
    assert dp54 == pytest.approx(100 * per_run)
    assert batch.estimated_seconds(_timing("dp54", duration=5.0), 100) < dp54


def test_the_estimate_of_fixed_rk4_grows_with_its_steps():
    dp54 = batch.estimated_seconds(_timing("dp54"), 100)
    rk4 = batch.estimated_seconds(_timing("rk4"), 100)
    fine = batch.estimated_seconds(_timing("rk4", plant_step=0.1e-3), 100)
    assert dp54 < rk4 < fine
    assert rk4 - dp54 == pytest.approx(100 * 20_000 * batch.SECONDS_PER_RK4_STEP)


def test_the_pool_starts_before_planning_only_when_it_is_sure_to_be_used(monkeypatch):
    started: list[int] = []

    class Started:
        def __init__(self, n):
            started.append(n)

    monkeypatch.setattr(batch, "_Local", Started)
    monkeypatch.setattr(batch, "default_workers", lambda: 2)
    many = batch.parse_axes([f"{MASS}=-20%:+20%"], "random")
    grid = batch.parse_axes([f"{MASS}=-10%:10%:3"], "grid")
    # small by the estimate's lower bound (runs x SECONDS_PER_RUN) or too few runs: not started
    assert batch._early_pool((), many, 10, None, None, False, None) is None
    assert batch._early_pool(grid, (), None, 2, None, False, None) is None  # 3 < 4 per worker
    # a client, a resume or chunks of the caller's size: _run decides
    assert batch._early_pool((), many, 1000, None, "tcp://x:1", False, None) is None
    assert batch._early_pool((), many, 1000, None, None, True, None) is None
    assert batch._early_pool((), many, 1000, None, None, False, 10) is None
    assert batch._early_pool((), many, 1000, 1, None, False, None) is None
    assert started == []
    assert isinstance(batch._early_pool((), many, 1000, None, None, False, None), Started)
    assert isinstance(batch._early_pool((), many, 8, 2, None, False, None), Started)
    assert started == [2, 2]
