"""Batch studies: N variants of a scenario, in parallel, one table row per run.

::

    from excavsim.study.batch import sweep

    table = sweep("paper-levelling", vary=["controller.servo.proportional_gain[1]=100:220:7"])
    table = sweep(
        "paper-levelling",
        random=["machine.boom.mass=-20%:+20%", "machine.hydraulics.bulk_modulus=normal:0%:10%"],
        samples=1000, seed=1, out="out/robust/results.parquet",
    )
    table = sweep("paper-levelling", random=[...], samples=256, design="sobol")  # space-filling

The KEY syntax, the sampling and how a variant is built: :mod:`excavsim.study.variation`; the
space-filling designs of random axes: :mod:`excavsim.study.designs`. Each run is
validated like a file, simulated with the compiled closed loop (:func:`excavsim.sim.simulate.simulate`,
no Python per step) and scored by :func:`excavsim.analysis.scoring.run_metrics`. A row holds the run id,
its status (``complete``, ``stopped``: it left the model's valid range, ``invalid``: the variant is
not a valid scenario, ``refused``: the simulator refused it at set-up, e.g. no holding state), the
reason, its warnings, the varied values, the seed and every metric, flattened to
dotted column names (``tracking_error_rms_mm.norm``, ``force.model.scoring.mean_error_N[1]``).

Runs go out in chunks: to a local process pool (``workers`` processes, all cores by default, or
this process when the sweep is small: :data:`IN_PROCESS_BELOW_S`, :func:`estimated_seconds`; one
worker runs in this process; a pool sure to be used starts before the runs are planned, so its
workers import excavsim meanwhile) or to a Dask cluster (``client``: a ``dask.distributed.Client`` or a scheduler address). With
``out`` the sweep holds the output's lock (:mod:`excavsim.study.lock`: one sweep at a time) and
every finished chunk is written at once (:mod:`excavsim.study.store`), so an interrupted sweep
keeps its chunks and ``resume=True`` runs only the missing ones; the merged table and its summary
figure (:mod:`excavsim.study.figures`) are written beside each other. An interrupt or an error
ends the worker processes at once; the runs in flight are lost, the written chunks kept.

Why processes and not threads: the kernel releases the GIL, but each run also has ~6 ms of Python
(its variant, setup, signals and metrics) beside ~7 ms in the kernel (the default integrator);
threads measured no faster than processes on 2 cores and would stop scaling on more
(docs/parts/sweeps.md).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import ctypes
import functools
import hashlib
import importlib
import math
import multiprocessing
import os
import signal
import sys
import threading
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from excavsim.config.scenario import Integrator, Scenario, ScenarioError, Timing, load_scenario
from excavsim.study.variation import Plan, SweepError, Variants, make_plan, parse_axes

if TYPE_CHECKING:  # pyarrow is the parent's (tables); a worker process never imports it
    import pyarrow as pa

__all__ = ["SweepError", "Progress", "sweep", "run_chunk", "figure_path", "report_path"]

#: ``progress(done, total)``: runs finished (including those found on resume) out of all runs.
Progress = Callable[[int, int], None]

_MAX_CHUNK = 50  # runs per chunk at most: ~1 s of work for a 10-s run, so little is lost on a stop
_DROPPED = {"scenario", "complete", "stop"}  # metrics the leading columns already say
_PR_SET_PDEATHSIG = 1  # linux/prctl.h: the signal a process gets when its parent dies


# ------------------------------------------------------------------------------------ one run
def _flatten(value: Any, prefix: str, out: dict) -> None:
    if isinstance(value, Mapping):
        for k, v in value.items():
            _flatten(v, f"{prefix}.{k}" if prefix else str(k), out)
    elif isinstance(value, list | tuple | np.ndarray):
        for i, v in enumerate(value):
            _flatten(v, f"{prefix}[{i}]", out)
    elif value is None:  # e.g. a force block of a window the run did not reach: null anyway
        return
    elif isinstance(value, np.generic):
        out[prefix] = value.item()
    else:
        out[prefix] = value


def run_one(variants: Variants, seed: int | None, run_id: int, values: Sequence[Any]) -> dict:
    """One run of a sweep: build the variant, simulate it (compiled), score it; its row."""
    from excavsim.analysis.scoring import run_metrics, windows_for
    from excavsim.sim.backend import Backend
    from excavsim.sim.simulate import simulate

    row: dict[str, Any] = {"run_id": run_id, "status": "complete", "reason": None}
    row.update(warnings=None, stop_cause=None, stop_time_s=None, stop_where=None, seed=seed)
    row.update({a.key: v for a, v in zip(variants.axes, values, strict=True)})
    try:
        scenario = variants.build(values, run_id)
    except ScenarioError as exc:
        row.update(status="invalid", reason=" ".join(str(exc).split()))
        return row
    with warnings.catch_warnings(record=True) as caught:  # into the row, not onto the terminal
        warnings.simplefilter("always")
        try:
            result = simulate(scenario, backend=Backend.COMPILED)
        except Exception as exc:  # refused at set-up (no holding state, ...): a row, not an abort
            row.update(status="refused", reason=refusal(exc), warnings=warning_text(caught))
            return row
    row["warnings"] = warning_text(caught)
    if result.stop is not None:
        stop = result.stop
        row.update(status="stopped", reason=stop.message, stop_cause=stop.cause.value)
        row.update(stop_time_s=float(stop.time), stop_where=stop.where)
    try:
        metrics = run_metrics(result, windows_for(scenario))
    except ValueError as exc:  # e.g. a stroke step stopped before its step: nothing to score
        row["reason"] = "; ".join(filter(None, [row["reason"], f"no metrics: {exc}"]))
        return row
    row.update(metric_columns(metrics))
    return row


def metric_columns(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """``run_metrics`` flattened to a row's metric columns (``tracking_error_rms_mm.norm``,
    ``force.model.scoring.mean_error_N[1]``), without those the leading columns already say."""
    flat: dict[str, Any] = {}
    _flatten({k: v for k, v in metrics.items() if k not in _DROPPED}, "", flat)
    return flat


def refusal(exc: Exception) -> str:
    """The reason of a refused run on one line: the message of the simulator's error (a
    ValueError, as its set-up checks raise), other errors with their type in front."""
    message = " ".join(str(exc).split())
    return message if isinstance(exc, ValueError) else f"{type(exc).__name__}: {message}"


def warning_text(caught: Sequence[warnings.WarningMessage]) -> str | None:
    """The distinct messages of ``caught`` warnings on one line ("; "-joined), None if none."""
    messages = dict.fromkeys(" ".join(str(w.message).split()) for w in caught)
    return "; ".join(messages) or None


def run_chunk(
    variants: Variants, seed: int | None, runs: Sequence[tuple[int, Sequence[Any]]]
) -> list[dict]:
    """Rows of ``runs`` ((run_id, values), ...); the function sent to the workers."""
    return [run_one(variants, seed, run_id, values) for run_id, values in runs]


def _worker_start(parent: int) -> None:
    """Pool worker start: Ctrl-C and SIGTERM are the parent's to handle (it ends the workers; a
    terminal's Ctrl-C and ``timeout``'s SIGTERM reach the whole process group), and on Linux the
    worker is killed with its parent, so a killed sweep leaves no orphans running."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):  # no prctl: the parent still ends its workers itself
            pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
    # the modules of a run, imported now: a pool started early (:func:`_early_pool`) does this
    # while the parent is still planning, not when the first chunk arrives; and numba's lowering
    # registries, which it loads at a process's first compiled call (~0.5 s), by one small call
    importlib.import_module("excavsim.analysis.scoring")
    importlib.import_module("excavsim.sim.simulate")
    importlib.import_module("excavsim.model.hydraulic_laws").orifice_law(0.0, 1.0)


def _started() -> None:
    """A task that does nothing: one sent per worker makes the pool start them all now."""


# ------------------------------------------------------------------------------------ executors
class _Serial:
    """One worker: the runs in this process, no pool (also the reference the tests compare)."""

    def submit(self, fn, *args):
        future: cf.Future = cf.Future()
        future.set_result(fn(*args))
        return future

    def as_completed(self, futures):
        return iter(futures)

    def release(self):
        pass

    def terminate(self):
        pass

    def close(self):
        pass


class _Local:
    """A pool of ``n`` worker processes on this machine (spawned: no fork of a threaded parent)."""

    def __init__(self, n: int):
        ctx = multiprocessing.get_context("spawn")
        self.n = n
        self.manager = None
        self.pool = cf.ProcessPoolExecutor(
            n, mp_context=ctx, initializer=_worker_start, initargs=(os.getpid(),)
        )
        for _ in range(n):  # a spawning pool starts a worker per task sent: all of them, now
            self.pool.submit(_started)

    def submit(self, fn, *args):
        return self.pool.submit(fn, *args)

    def as_completed(self, futures):
        return cf.as_completed(futures)

    def release(self):
        """Let the idle workers exit without waiting for them (close() waits)."""
        # the pool's manager thread joins the worker processes; shutdown(wait=False) forgets it
        self.manager = getattr(self.pool, "_executor_manager_thread", None)
        self.pool.shutdown(wait=False)

    def terminate(self):
        """End the workers now (an interrupt or an error): their runs in flight are lost anyway."""
        for process in list((getattr(self.pool, "_processes", None) or {}).values()):
            with contextlib.suppress(OSError, ValueError):
                process.kill()

    def close(self):
        self.pool.shutdown(wait=True, cancel_futures=True)
        if self.manager is not None:
            self.manager.join()


class _Dask:
    """Chunks sent to a Dask cluster; the rows come back here and are written here."""

    def __init__(self, client):
        self.client = client

    def submit(self, fn, *args):
        return self.client.submit(fn, *args, pure=False)

    def as_completed(self, futures):
        from distributed import as_completed

        return as_completed(futures)

    def release(self):
        pass

    def terminate(self):
        pass

    def close(self):
        pass


def connect(address: str):
    """A ``dask.distributed.Client`` for a scheduler ``address``; :class:`SweepError` if none."""
    try:
        from distributed import Client
    except ImportError:
        raise SweepError(
            "--dask needs dask.distributed; install it with pip install 'excavsim[dask]'"
        ) from None
    try:
        return Client(address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise SweepError(
            f"--dask {address}: cannot connect ({' '.join(str(exc).split())})"
        ) from None


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


# ------------------------------------------------------------------------------------ the sweep
def _manifest(plan: Plan, base: Scenario) -> dict:
    return {
        "format": 1,
        "scenario": plan.name,
        "scenario_sha256": hashlib.sha256(base.source.encode("utf-8")).hexdigest(),
        "kind": plan.kind,
        "specs": [a.spec for a in plan.axes],
        "keys": list(plan.keys),
        "samples": plan.samples,
        "seed": plan.seed,
        "design": None if plan.design is None else plan.design.value,
        "runs": len(plan),
        "units": _units(plan),
        "duration_s": base.timing.duration,
        "plant_step_s": base.timing.plant_step,
    }


def _units(plan: Plan) -> dict[str, str]:
    return {
        a.key: "%" if a.relative else (t.unit or "")
        for a, t in zip(plan.axes, plan.targets, strict=True)
        if a.relative or t.unit
    }


def _chunks(ids: Sequence[int], size: int, guided_workers: int = 0) -> Iterator[list[int]]:
    """``ids`` in chunks of ``size``; with ``guided_workers``, the chunks shrink toward the end
    (never above a quarter of what is left per worker, at least 2 runs), so the workers finish
    together instead of one running a last full chunk while the others wait."""
    i = 0
    while i < len(ids):
        n = size
        if guided_workers:
            left = len(ids) - i
            n = min(size, max(2, math.ceil(left / (4 * guided_workers))))
        yield list(ids[i : i + n])
        i += n


def figure_path(out: str | Path, figure_format: str = "png") -> Path:
    """Where the summary figure of a sweep written to ``out`` goes: ``out`` with the suffix of
    ``figure_format`` (png, svg or pdf)."""
    from excavsim.viz.pyplot_figures import check_figure_format

    return Path(out).with_suffix(f".{check_figure_format(figure_format)}")


def report_path(out: str | Path) -> Path:
    """Where the HTML report of a sweep written to ``out`` goes: ``report.html`` beside a table
    named ``results.*`` (the default), else ``<stem>.report.html``, so two sweeps in one folder
    keep their own."""
    out = Path(out)
    return out.with_name("report.html" if out.stem == "results" else f"{out.stem}.report.html")


def sweep(
    scenario: str | Path | Scenario,
    vary: Sequence[str] | Mapping[str, Any] | None = None,
    random: Sequence[str] | Mapping[str, str] | None = None,
    samples: int | None = None,
    seed: int | None = None,
    workers: int | None = None,
    client: Any = None,
    out: str | Path | None = None,
    resume: bool = False,
    progress: Progress | None = None,
    chunk_size: int | None = None,
    figure: bool = True,
    figure_format: str = "png",
    report: bool = False,
    design: str | None = None,
    servo_design: bool = False,
) -> pa.Table:
    """Run every variant of ``scenario`` a grid or random samples ask for; one row per run.

    Parameters
    ----------
    scenario : a built-in name, a scenario file, or a :class:`Scenario`
    vary : grid axes, ``["KEY=LO:HI:N", "KEY=V1,V2"]`` or ``{KEY: "LO:HI:N" or [values]}``;
        combined as a Cartesian product (:mod:`excavsim.study.variation`)
    random : random axes, ``["KEY=LO:HI", "KEY=normal:MEAN:SD", "KEY=-20%:+20%"]``; not with ``vary``
    samples : number of random runs; ``seed`` (default 0) seeds them
    design : how the random axes are drawn: ``"random"`` (default: each KEY on its own),
        ``"lhs"``, ``"sobol"`` (``samples`` a power of 2), ``"halton"``, or ``"saltelli"``
        (``samples`` N base samples, N (D + 2) runs: :func:`excavsim.study.sensitivity.sensitivity`);
        :mod:`excavsim.study.designs`. Recorded in the manifest: a resume must give the same.
    servo_design : keep ``scenario``'s ``[controller.servo] design`` for every variant (each
        designed for its own path and machine at set-up, seconds per distinct design); False
        (default): the variants run the file's servo gains, unless ``controller.servo.design``
        is an axis (:func:`excavsim.study.variation.make_plan`)
    workers : local worker processes (default: every core, or this process when the estimated
        serial time is below :data:`IN_PROCESS_BELOW_S`); 1 runs in this process
    client : a ``dask.distributed.Client`` or a scheduler address: run the chunks there instead
    out : the results table (``.parquet``); chunks go to ``<out>.parts/`` while the sweep runs,
        the summary figure to ``<out>`` with ``.png`` (or ``figure_format``'s suffix). None:
        nothing is written.
    resume : continue the sweep already under ``out`` (the same sweep, checked), skipping its runs;
        another sweep writing ``out`` at the same time is refused (:mod:`excavsim.study.lock`)
    progress : called as ``progress(done, total)`` after each chunk; an exception it raises stops
        the sweep (the chunks written so far stay)
    chunk_size : runs per chunk (default: up to 50, at least 4 chunks per worker, smaller toward
        the end so the workers finish together)
    figure : write the summary figure beside ``out``
    figure_format : its format, ``"png"``, ``"svg"`` or ``"pdf"``
    report : write the interactive HTML report beside ``out`` (:func:`report_path`,
        :mod:`excavsim.study.sweep_report`; needs plotly, ``excavsim[report]``), with the figure

    Returns
    -------
    pyarrow.Table sorted by ``run_id``; the sweep's definition in the schema metadata
    (``excavsim.sweep``), the varied KEYs' units in their fields' metadata.

    Raises :class:`SweepError` or :class:`ScenarioError` (one line) before any run for bad input
    (a ``seed`` outside 0 to 2^63 - 1, an ``out`` another sweep holds, an unguarded script with
    workers); :class:`~excavsim.study.faults.StorageError`, a :class:`SweepError`, when ``out``
    cannot be written (read-only, permission denied, under a file, a full disk).
    """
    from excavsim.study.main_guard import in_worker_bootstrap

    if in_worker_bootstrap():  # a worker importing a script that calls sweep() unguarded
        raise SystemExit(1)  # quietly: the parent reports the dead worker on one line
    grid, randoms = parse_axes(vary, "grid"), parse_axes(random, "random")
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise SweepError(f"--workers {workers}: must be a whole number >= 1")
    if chunk_size is not None and (
        isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1
    ):
        raise SweepError(f"--chunk-size {chunk_size}: must be a whole number >= 1")
    early = _early_pool(grid, randoms, samples, workers, client, resume, chunk_size)
    try:
        return _planned(
            scenario, grid, randoms, samples, seed, design, workers, client, out, resume,
            progress, chunk_size, figure, figure_format, report, early, servo_design,
        )  # fmt: skip
    except BaseException:
        if early is not None:
            early.terminate()
        raise
    finally:
        if early is not None:
            early.close()


def _early_pool(grid, randoms, samples, workers, client, resume, chunk_size) -> _Local | None:
    """The local pool a sweep will run on, started before the scenario is read and the runs
    planned (its workers import excavsim meanwhile), when that pool is sure to be used: no
    client, no resume, the default chunks, and at least 4 runs per worker, a number of runs
    whose estimate (:func:`estimated_seconds`) cannot be below :data:`IN_PROCESS_BELOW_S` when
    ``workers`` is left to the default. None otherwise: :func:`_run` decides then."""
    from excavsim.study.main_guard import check_main_guard

    n_workers = workers or default_workers()
    if client is not None or resume or chunk_size is not None or n_workers < 2:
        return None
    if randoms:
        if isinstance(samples, bool) or not isinstance(samples, int | np.integer):
            return None  # make_plan words the error
        runs = int(samples)  # at least: a Saltelli design runs more
    else:
        runs = math.prod(len(a.values) for a in grid) if grid else 0
    if runs < 4 * n_workers or (workers is None and runs * SECONDS_PER_RUN < IN_PROCESS_BELOW_S):
        return None
    check_main_guard()  # before any worker starts: each would re-run an unguarded script
    return _Local(n_workers)


def _planned(
    scenario, grid, randoms, samples, seed, design, workers, client, out, resume, progress,
    chunk_size, figure, figure_format, report, early, servo_design,
) -> pa.Table:  # fmt: skip
    """:func:`sweep` from reading the scenario on, its axes parsed; ``early`` the pool started
    before (:func:`_early_pool`) or None."""
    base = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    plan = make_plan(base, grid, randoms, samples, seed, design, servo_design=servo_design)
    if resume and out is None:
        raise SweepError("resume needs out, the results file of the sweep to continue")
    try:
        figure_file = None if out is None else figure_path(out, figure_format)
    except ValueError as exc:
        raise SweepError(f"--figure-format: {exc}") from None
    manifest = _manifest(plan, base)
    page: Callable[[pa.Table], str] | None = None
    if report and out is not None:
        from excavsim.study.sweep_report import sweep_report
        from excavsim.viz.html_page import ReportError, require_plotly

        try:
            require_plotly()  # before any run
        except ReportError as exc:
            raise SweepError(f"report: {exc}") from None
        page = functools.partial(sweep_report, scenario=base)

    run = functools.partial(
        _connected, plan, manifest, base.timing, client=client, workers=workers,
        progress=progress, chunk_size=chunk_size, early=early,
    )  # fmt: skip
    if out is None:
        return run(None, None, None)
    from excavsim.study.lock import output_lock
    from excavsim.study.store import ChunkStore, parts_dir, remove_leftovers

    out = Path(out)
    assert figure_file is not None
    if figure_file == out:
        raise SweepError(
            f"--out {out}: the table needs another suffix than the figure's {out.suffix}"
        )
    outputs = (figure_file if figure else None, page)
    with output_lock(out):  # the checks below and every write: one sweep at a time on out
        remove_leftovers(out, out, parts_dir(out), figure_file, report_path(out))
        store = ChunkStore(out, manifest, resume)
        return run(store, out, outputs)


def _connected(
    plan, manifest, timing, store, out, outputs, *, client, workers, progress, chunk_size, early
):
    """:func:`_run` with ``client`` connected first when it is an address (closed after);
    ``outputs`` is (where the summary figure goes or None, the report's page builder or None)."""
    own_client = isinstance(client, str)
    if own_client:
        client = connect(client)
    try:
        return _run(
            plan, manifest, timing, store, client, workers, progress, chunk_size, out, outputs,
            early,
        )  # fmt: skip
    finally:
        if own_client:
            client.close()


#: What a run of a sweep costs in this process beside its ticks [s]: validating the variant, its
#: set-up, the record and the metrics (measured on the 2-core machine, docs/parts/sweeps.md).
SECONDS_PER_RUN = 6e-3
#: What each control period of a run costs [s]: the controller's tick, its share of the record
#: and the metrics, and the plant over the period with an error-controlled pair (``dp54``,
#: ``bs32``), which takes about one step a period at the default tolerances (docs/model.md).
SECONDS_PER_PERIOD = 4e-6
#: What each plant step of fixed-step RK4 (``integrator = "rk4"``, h = ``plant_step``) adds [s].
SECONDS_PER_RK4_STEP = 0.8e-6
#: Below this estimated serial time a sweep with ``workers`` unset runs in this process: starting
#: worker processes costs ~0.7 s on every core (docs/parts/sweeps.md), which 2 workers win back
#: only on about 1.5 s of runs and more on a loaded machine (24 10-s runs: 3.1 s in the process,
#: 4.7 s on 2 workers; 100 runs: 8.7 s and 9.1 s, with the cores shared).
IN_PROCESS_BELOW_S = 2.0


def estimated_seconds(timing: Timing, n_runs: int) -> float:
    """The serial time of ``n_runs`` runs with ``timing`` (a scenario's ``[timing]``): per run
    :data:`SECONDS_PER_RUN`, plus :data:`SECONDS_PER_PERIOD` per control period, plus
    :data:`SECONDS_PER_RK4_STEP` per plant step when the integrator is fixed-step RK4. (A pair at
    a tighter tolerance than the default takes more steps a period than the estimate counts.)"""
    periods = timing.duration / timing.control_period
    per_run = SECONDS_PER_RUN + periods * SECONDS_PER_PERIOD
    if timing.integrator is Integrator.RK4:
        per_run += periods * timing.substeps * SECONDS_PER_RK4_STEP
    return n_runs * per_run


def _run(
    plan, manifest, timing, store, client, workers, progress, chunk_size, out, outputs, early
) -> pa.Table:
    """Every run not yet in ``store``; the merged table. ``outputs`` is (figure, page): whether
    to draw the summary figure, and the HTML report's builder (None: no report); ``early`` a
    pool started already (:func:`_early_pool`), used when it is the pool these runs need."""
    figure = bool(outputs and outputs[0])
    units = manifest["units"]
    done_ids = store.finished_ids() if store is not None else set()
    todo = [i for i in range(len(plan)) if i not in done_ids]
    n_workers = workers or default_workers()
    if client is not None:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
    elif workers is None and estimated_seconds(timing, len(todo)) < IN_PROCESS_BELOW_S:
        n_workers = 1  # small: faster here than on freshly started workers
    size = chunk_size or max(1, min(_MAX_CHUNK, math.ceil(len(todo) / (4 * n_workers))))
    guided = 0 if chunk_size else n_workers
    tables: list[pa.Table] = []  # the chunks without a store, each a table as it comes in
    total = len(plan)
    done = total - len(todo)
    if progress is not None:
        progress(done, total)
    if todo:
        executor = _executor(client, n_workers, len(todo), size, early)
        if store is not None:
            store.start()
        if out is not None and figure is not None and not isinstance(executor, _Serial):
            # matplotlib's import (~0.3 s) while the workers run, not after the last run
            threading.Thread(
                target=importlib.import_module, args=("excavsim.study.figures",)
            ).start()
        args = (plan.variants, plan.seed)
        futures: list = []
        try:
            # One worker: each chunk runs when the loop asks for it, so a stop takes effect at once.
            if isinstance(executor, _Serial):
                finished: Iterator = (
                    executor.submit(run_chunk, *args, _runs(plan, c)) for c in _chunks(todo, size)
                )
            else:
                futures = [
                    executor.submit(run_chunk, *args, _runs(plan, c))
                    for c in _chunks(todo, size, guided)
                ]
                finished = executor.as_completed(futures)
            for future in finished:
                try:
                    chunk = future.result()
                except BrokenProcessPool:
                    raise SweepError(
                        "a worker process died before finishing its runs (killed, out of "
                        "memory, or a script calling sweep() outside if __name__ == "
                        "'__main__':); the finished runs are kept: continue with --resume"
                    ) from None
                if store is not None:
                    store.write(chunk)
                else:  # a table while the workers run (pyarrow imported then), not at the end
                    from excavsim.study.store import rows_to_table

                    tables.append(rows_to_table(chunk))
                done += len(chunk)
                if progress is not None:
                    progress(done, total)
            executor.release()  # every run is in: the workers exit while the table is merged
            return _finish(store, tables, manifest, units, out, outputs)
        except BaseException:  # Ctrl-C, SIGTERM, a full disk: end the workers, keep the chunks
            executor.terminate()
            raise
        finally:
            for f in futures:
                f.cancel()
            executor.close()
    return _finish(store, tables, manifest, units, out, outputs)


def _finish(store, tables, manifest, units, out, outputs) -> pa.Table:
    """The merged table, written to ``out``; then its figure and its report when asked for
    (``outputs``: (figure path, page builder)), together: both or neither."""
    from excavsim.study.store import concat, rows_to_table, with_metadata

    if store is not None:
        table = store.merge(units)
    else:
        table = with_metadata(concat(tables) if tables else rows_to_table([]), manifest, units)
    figure, page = outputs if outputs else (None, None)
    if out is not None and (figure is not None or page is not None):
        from excavsim.files.atomic import write_all_atomic
        from excavsim.study.faults import storage
        from excavsim.viz import plots
        from excavsim.viz.pyplot_figures import close

        writers: dict = {}
        drawn = None
        try:
            if figure is not None:
                from excavsim.study.figures import summary_figure

                drawn = summary_figure(table)
                writers[figure] = plots.writer(drawn, figure)
            if page is not None:
                text = page(table)
                writers[report_path(out)] = lambda tmp: tmp.write_text(text, encoding="utf-8")
            with storage(out, "write", Path(" and ".join(str(p) for p in writers))):
                write_all_atomic(writers)
        finally:
            if drawn is not None:
                close(drawn)  # saved only: pyplot need not keep it
    return table


def _executor(client, n_workers: int, n_runs: int, size: int, early: _Local | None = None):
    """Where the chunks run; ``early``, a pool started before planning, when it has the workers
    wanted (else it is ended here: its workers have run nothing)."""
    wanted = 0 if client is not None or n_workers == 1 or n_runs <= size else n_workers
    wanted = min(wanted, math.ceil(n_runs / size))
    if early is not None and early.n == wanted:
        return early
    if early is not None:
        early.terminate()
        early.close()
    if client is not None:
        return _Dask(client)
    if not wanted:
        return _Serial()
    from excavsim.study.main_guard import check_main_guard

    check_main_guard()  # before any worker starts: each would re-run an unguarded script
    return _Local(wanted)


def _runs(plan: Plan, ids: Sequence[int]) -> list[tuple[int, tuple]]:
    return [(i, plan.values[i]) for i in ids]
