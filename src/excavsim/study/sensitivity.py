"""Sobol' sensitivity indices of one metric: which inputs drive it, alone and with the others.

::

    import excavsim

    found = excavsim.sensitivity(
        "realistic-levelling",
        vary=["machine.boom.mass=-20%:+20%", "controller.servo.proportional_gain=-30%:+30%"],
        metric="contour_error_rms_mm",
        samples=256, seed=1, out="out/sensitivity",
    )
    found.indices.rows()   # [{"input": KEY, "S1": ..., "S1_conf": ..., "ST": ..., "ST_conf": ...}]

The first-order index S1 of an input is the share of the metric's variance that the input explains
alone; the total index ST adds every interaction it takes part in, so ST - S1 is what it does only
together with others, and an input with ST ~ 0 may be fixed anywhere in its range.

How they are estimated:

1. **Samples**: Saltelli's scheme on a scrambled Sobol' sequence (the ``saltelli`` design,
   :mod:`excavsim.study.designs`, SALib's sampler), first and total order only
   (``calc_second_order=False``: N (D + 2) runs for N base samples and D inputs; the second-order
   indices would need N (2D + 2)). N must be a power of 2. Each input's column goes through its
   KEY's distribution as a sweep's would (``KEY=LO:HI`` uniform, ``KEY=normal:MEAN:SD``, ``%``
   relative to the file): the indices are of that input distribution.
2. **Runs**: those rows are one sweep (:func:`excavsim.study.batch.sweep`, design ``saltelli``):
   the same workers, chunks, ``resume`` and Dask, the table ``<out>/results.parquet`` with its
   summary figure. ``resume`` on a complete table simulates nothing, so the indices of another
   metric of the same runs cost no run.
3. **Indices**: ``SALib.analyze.sobol.analyze`` on the metric's column in run order, with bootstrap
   confidence intervals (``resamples`` resamples; ``S1_conf`` and ``ST_conf`` are the half-widths
   of the ``conf_level`` interval, z x the bootstrap SD), seeded from the sweep's seed.

**Runs without a value**: the estimator needs the metric of every run of the design; dropping runs
would break the A / AB / B structure it rests on, and leaving out the runs that left the valid range
would hide the very region where an input matters most. So when any run did not complete (a
``stopped`` run's metrics are of the part it ran, not of the run the design asked for; an
``invalid`` or ``refused`` one has none) or has no finite value (an unreached settling time),
:class:`IncompleteRunsError` says how many and why, and no index is computed: narrow the ranges to
where the machine stays in its valid range, or study a metric every run reaches. The sweep's table
is kept (it holds the runs that did not complete, with their reasons).

:func:`sobol_indices` and :func:`function_indices` are the same estimator on any outputs or any
Python function (``tests/test_sensitivity.py`` checks them on the Ishigami function's analytic
indices); :func:`table_indices` reads a ``saltelli`` sweep's table.
"""

from __future__ import annotations

import csv
import io
import json
import warnings
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from excavsim.config.scenario import Scenario, load_scenario
from excavsim.study.designs import Design
from excavsim.study.variation import (
    RandomAxis,
    SweepError,
    draw_columns,
    make_plan,
    parse_random,
)

if TYPE_CHECKING:
    import pyarrow as pa
    from matplotlib.figure import Figure

#: Bootstrap resamples of the confidence intervals (SALib's default is 100; 1000 steadies the
#: interval's own estimate at a cost of milliseconds).
RESAMPLES = 1000
CONF_LEVEL = 0.95
_OPTION = "--vary"


class IncompleteRunsError(ValueError):
    """Runs of the design that did not complete with a finite value of the metric: no index is
    computed (the module docstring says why). ``counts`` by status (``stopped``, ``invalid``, ...), ``table`` the runs."""

    def __init__(self, message: str, counts: Mapping[str, int], table: Any = None):
        super().__init__(message)
        self.counts = dict(counts)
        self.table = table


@dataclass(frozen=True)
class Indices:
    """First-order and total Sobol' indices of one metric, with their confidence half-widths."""

    metric: str
    names: tuple[str, ...]
    S1: tuple[float, ...]
    S1_conf: tuple[float, ...]
    ST: tuple[float, ...]
    ST_conf: tuple[float, ...]
    samples: int  # N, the base samples
    runs: int  # N (D + 2)
    conf_level: float
    seed: int
    scenario: str | None = None
    units: dict[str, str] = field(default_factory=dict)
    notes: tuple[str, ...] = ()  # cautions about the estimate (:func:`design_notes`)

    def rows(self) -> list[dict[str, Any]]:
        """One dict per input: ``input``, ``S1``, ``S1_conf``, ``ST``, ``ST_conf``."""
        return [
            {"input": n, "S1": a, "S1_conf": b, "ST": c, "ST_conf": d}
            for n, a, b, c, d in zip(
                self.names, self.S1, self.S1_conf, self.ST, self.ST_conf, strict=True
            )
        ]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the indices per input and how they were estimated."""
        return {
            "metric": self.metric,
            "scenario": self.scenario,
            "method": "Sobol' indices, Saltelli sampling (first and total order), SALib "
            "sobol.analyze with bootstrap confidence intervals",
            "samples": self.samples,
            "runs": self.runs,
            "conf_level": self.conf_level,
            "seed": self.seed,
            "units": dict(self.units),
            "notes": list(self.notes),
            "indices": self.rows(),
        }

    def json_text(self) -> str:
        return json.dumps(self.to_dict(), indent=2) + "\n"

    def csv_text(self) -> str:
        """``metric,input,S1,S1_conf,ST,ST_conf``, one line per input (full precision)."""
        text = io.StringIO()
        out = csv.writer(text, lineterminator="\n")
        out.writerow(["metric", "input", "S1", "S1_conf", "ST", "ST_conf"])
        for row in self.rows():
            out.writerow([self.metric, row["input"], *(repr(row[k]) for k in list(row)[1:])])
        return text.getvalue()


@dataclass(frozen=True)
class Sensitivity:
    """What :func:`sensitivity` found: the indices, the runs' table, the files it wrote."""

    indices: Indices
    table: pa.Table
    written: tuple[Path, ...] = ()


# ------------------------------------------------------------------------------ the estimator
def _bootstrap_seed(seed: int) -> int:
    """SALib seeds its bootstrap only from a true (non-zero) seed: one derived from the sweep's."""
    return int(np.random.default_rng([seed, zlib.crc32(b"bootstrap")]).integers(1, 2**62))


#: Above this |correlation| between a column of the design's A and B samples, the estimate is
#: flagged: AB_j then differs little from A in column j, and the indices of that input shrink.
MAX_AB_CORRELATION = 0.1


def design_notes(names: Sequence[str], x: np.ndarray) -> tuple[str, ...]:
    """Cautions about Saltelli's rows ``x`` (N (D + 2), D): an input whose A and B samples
    correlate. Scrambled Sobol' points of 2D dimensions have such pairs for small N and many
    inputs (at D = 6: r = 0.76 at N = 32, 0.39 at N = 64, 0.02 from N = 128 on, seed 1)."""
    d = len(names)
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != d or x.shape[0] % (d + 2) or x.shape[0] < 3 * (d + 2):
        return ()
    blocks = x.reshape(-1, d + 2, d)
    a, b = blocks[:, 0], blocks[:, -1]
    notes = []
    for j, name in enumerate(names):
        if np.ptp(a[:, j]) == 0.0 or np.ptp(b[:, j]) == 0.0:
            continue
        r = float(np.corrcoef(a[:, j], b[:, j])[0, 1])
        if abs(r) > MAX_AB_CORRELATION:
            notes.append(
                f"the design's A and B samples of {name} correlate (r = {r:.2f}) at "
                f"N = {blocks.shape[0]}: its indices are biased toward 0; take a larger N"
            )
    return tuple(notes)


def sobol_indices(
    names: Sequence[str],
    y: Sequence[float] | np.ndarray,
    seed: int = 0,
    metric: str = "y",
    conf_level: float = CONF_LEVEL,
    resamples: int = RESAMPLES,
    scenario: str | None = None,
    units: Mapping[str, str] | None = None,
    x: np.ndarray | None = None,
) -> Indices:
    """The indices of outputs ``y`` of Saltelli's rows (first and total order) for inputs
    ``names``: ``len(y) = N (D + 2)``, every value finite and not all equal; ``ValueError`` else.
    ``x``, the rows' inputs (N (D + 2), D), if given, is checked by :func:`design_notes`."""
    try:
        from SALib.analyze import sobol as analyze
    except ImportError:
        raise SweepError(
            "Sobol' indices need SALib; install it with pip install 'excavsim[sensitivity]'"
        ) from None
    names = tuple(names)
    d = len(names)
    y = np.asarray(y, dtype=float)
    if d < 1 or y.ndim != 1 or y.size == 0 or y.size % (d + 2):
        raise ValueError(f"{y.size} outputs are not N (D + 2) rows of Saltelli's scheme, D = {d}")
    if not np.all(np.isfinite(y)):
        raise ValueError(f"{int(np.sum(~np.isfinite(y)))} of {y.size} outputs are not finite")
    if np.ptp(y) == 0.0:
        raise ValueError(f"{metric} is {y[0]:g} in every run: there is no variance to apportion")
    if not 0.0 < conf_level < 1.0:
        raise ValueError(f"conf_level {conf_level}: must be between 0 and 1")
    problem = {"num_vars": d, "names": list(names), "bounds": [[0.0, 1.0]] * d}
    found = analyze.analyze(
        problem,
        y,
        calc_second_order=False,
        num_resamples=int(resamples),
        conf_level=conf_level,
        seed=_bootstrap_seed(seed),
    )

    def column(key: str) -> tuple[float, ...]:
        return tuple(float(v) for v in np.asarray(found[key], dtype=float))

    return Indices(
        metric=metric,
        names=names,
        S1=column("S1"),
        S1_conf=column("S1_conf"),
        ST=column("ST"),
        ST_conf=column("ST_conf"),
        samples=y.size // (d + 2),
        runs=y.size,
        conf_level=conf_level,
        seed=seed,
        scenario=scenario,
        units=dict(units or {}),
        notes=() if x is None else design_notes(names, x),
    )


def parse_inputs(vary: Sequence[str] | Mapping[str, str]) -> tuple[RandomAxis, ...]:
    """The inputs, ``["KEY=LO:HI", "KEY=normal:MEAN:SD", "KEY=-20%:+20%"]`` or ``{KEY: "LO:HI"}``,
    parsed as random axes (one-line :class:`SweepError`s naming ``--vary``)."""
    if isinstance(vary, str):
        vary = [vary]
    specs = [f"{k}={v}" for k, v in vary.items()] if isinstance(vary, Mapping) else list(vary)
    if not specs:
        raise SweepError("nothing to vary; give --vary KEY=LO:HI for each input")
    axes = tuple(parse_random(s, _OPTION) for s in specs)
    keys = [a.key for a in axes]
    if len(set(keys)) != len(keys):
        twice = next(k for k in keys if keys.count(k) > 1)
        raise SweepError(f"{twice}: varied twice; give each KEY once")
    return axes


def design_inputs(axes: Sequence[RandomAxis], samples: int, seed: int = 0) -> np.ndarray:
    """The inputs of every run, (N (D + 2), D), as a sensitivity sweep's rows list them (the
    ``saltelli`` design mapped through each axis's distribution; the values as written)."""
    if isinstance(samples, bool) or not isinstance(samples, int | np.integer) or samples < 1:
        raise SweepError(f"--samples {samples}: must be a whole number >= 1")
    if samples & (samples - 1):
        low = 1 << (int(samples).bit_length() - 1)
        raise SweepError(f"--samples {samples}: must be a power of 2; give {low} or {2 * low}")
    columns = draw_columns(list(axes), int(samples), int(seed), Design.SALTELLI)
    return np.column_stack(columns)


def function_indices(
    fn: Callable[[np.ndarray], Any],
    vary: Sequence[str] | Mapping[str, str],
    samples: int,
    seed: int = 0,
    conf_level: float = CONF_LEVEL,
    resamples: int = RESAMPLES,
) -> Indices:
    """The indices of any function ``fn(X) -> y`` of the inputs ``X`` (runs, D), the columns in
    the order of ``vary`` (KEY names are free here): the sweep's sampling and estimator without a
    simulation, e.g. for a closed-form check."""
    axes = parse_inputs(vary)
    x = design_inputs(axes, samples, seed)
    y = np.asarray(fn(x), dtype=float).reshape(-1)
    if y.size != x.shape[0]:
        raise ValueError(f"fn gave {y.size} outputs for {x.shape[0]} rows")
    return sobol_indices([a.key for a in axes], y, seed, "y", conf_level, resamples, x=x)


def _metric_values(table: pa.Table, metric: str) -> tuple[np.ndarray, list[str]]:
    """The metric (NaN where missing) and the status of every run, in run order."""
    ids = table.column("run_id").to_pylist()
    order = np.argsort(ids)
    every = table.column("status").to_pylist()
    raw = table.column(metric).to_pylist() if metric in table.column_names else [None] * len(ids)
    y = np.array([np.nan if raw[i] is None else float(raw[i]) for i in order], dtype=float)
    return y, [every[i] for i in order]


def table_indices(
    table: pa.Table,
    metric: str,
    conf_level: float = CONF_LEVEL,
    resamples: int = RESAMPLES,
) -> Indices:
    """The indices of ``metric`` from the table of a ``saltelli`` sweep; :class:`SweepError` for
    another sweep, :class:`IncompleteRunsError` when a run has no finite value."""
    from excavsim.study.store import manifest_of

    manifest = manifest_of(table)
    if manifest is None or manifest.get("design") != Design.SALTELLI.value:
        raise SweepError("not the table of a sensitivity sweep (a sweep of the saltelli design)")
    keys = manifest["keys"]
    if table.num_rows != manifest["runs"]:
        raise SweepError(f"the table has {table.num_rows} of the design's {manifest['runs']} runs")
    y, status = _metric_values(table, metric)
    # a stopped run keeps the metrics of the part it ran: not the run the design asked for
    missing = ~np.isfinite(y) | np.array([s != "complete" for s in status])
    if np.any(missing):
        counts: dict[str, int] = {}
        for s, m in zip(status, missing, strict=True):
            if m:
                key = s if s != "complete" else "complete but not finite"
                counts[key] = counts.get(key, 0) + 1
        how = ", ".join(f"{n} {s}" for s, n in counts.items())
        raise IncompleteRunsError(
            f"{int(missing.sum())} of {y.size} runs did not complete with a finite {metric} "
            f"({how}); Sobol' indices need every run of the design: narrow the --vary ranges to "
            "where the runs stay in the valid range, or choose a metric every run reaches",
            counts,
            table,
        )
    return sobol_indices(
        keys,
        y,
        int(manifest["seed"]),
        metric,
        conf_level,
        resamples,
        scenario=manifest.get("scenario"),
        units=manifest.get("units", {}),
        x=_inputs(table, keys),
    )


def _inputs(table: pa.Table, keys: Sequence[str]) -> np.ndarray | None:
    """The table's input columns in run order, (runs, D); None if one is not numeric."""
    order = np.argsort(table.column("run_id").to_pylist())
    try:
        return np.column_stack(
            [np.asarray(table.column(k).to_pylist(), float)[order] for k in keys]
        )
    except (TypeError, ValueError, KeyError):
        return None


# ------------------------------------------------------------------------------ the study
def available_metrics(scenario: Scenario) -> list[str]:
    """The numeric metric columns a sweep row of ``scenario`` has: those of its nominal run
    (compiled, scored like a sweep's); :class:`SweepError` if the simulator refuses it."""
    from excavsim.analysis.scoring import run_metrics, windows_for
    from excavsim.sim.backend import Backend
    from excavsim.sim.simulate import simulate
    from excavsim.study.batch import metric_columns, refusal

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the sweep's rows record them; the check needs none
        try:
            result = simulate(scenario, backend=Backend.COMPILED)
        except Exception as exc:
            raise SweepError(
                f"{scenario.name}: the nominal run was refused: {refusal(exc)}"
            ) from None
    try:
        metrics = run_metrics(result, windows_for(scenario))
    except ValueError as exc:
        raise SweepError(f"{scenario.name}: the nominal run has no metrics: {exc}") from None
    return [
        k
        for k, v in metric_columns(metrics).items()
        if isinstance(v, int | float) and not isinstance(v, bool)
    ]


def check_metric(scenario: Scenario, metric: str) -> None:
    """:class:`SweepError` (one line, listing the available metrics) if ``metric`` is not one."""
    names = available_metrics(scenario)
    if not isinstance(metric, str) or not metric.strip():
        raise SweepError(f"give --metric NAME; the metrics of {scenario.name}: {', '.join(names)}")
    if metric not in names:
        raise SweepError(
            f"--metric {metric}: not a metric of {scenario.name}; the metrics: {', '.join(names)}"
        )


def output_paths(out: str | Path) -> dict[str, Path]:
    """The files of a study written to the folder ``out``."""
    folder = Path(out)
    return {
        "table": folder / "results.parquet",
        "csv": folder / "indices.csv",
        "json": folder / "indices.json",
        "figure": folder / "indices.png",
    }


def sensitivity(
    scenario: str | Path | Scenario,
    vary: Sequence[str] | Mapping[str, str],
    metric: str,
    samples: int = 256,
    seed: int = 0,
    workers: int | None = None,
    client: Any = None,
    out: str | Path | None = None,
    resume: bool = False,
    progress: Callable[[int, int], None] | None = None,
    chunk_size: int | None = None,
    conf_level: float = CONF_LEVEL,
    resamples: int = RESAMPLES,
    figure: bool = True,
    servo_design: bool = False,
) -> Sensitivity:
    """The Sobol' indices of ``metric`` for the inputs ``vary`` of ``scenario`` (see the module
    docstring).

    Parameters
    ----------
    scenario : a built-in name, a scenario file, or a :class:`Scenario`
    vary : the inputs, ``["KEY=LO:HI", "KEY=normal:MEAN:SD", "KEY=-20%:+20%"]``, as a sweep's
        random axes
    metric : a numeric metric column of the sweep's table (``contour_error_rms_mm``,
        ``force.machine.scoring.rms_error_N[1]``); checked on the nominal run before any sweep run
    samples : N base samples, a power of 2: N (D + 2) runs
    seed : seeds the design and the bootstrap
    workers, client, resume, progress, chunk_size : as :func:`excavsim.study.batch.sweep`
    out : a folder: ``results.parquet`` (the runs) and ``results.png`` (their summary figure),
        ``indices.csv``, ``indices.json`` and ``indices.png`` (first-order and total indices with
        their confidence bars); None: nothing is written
    conf_level, resamples : the bootstrap confidence intervals
    figure : draw the figures
    servo_design : keep the scenario's ``[controller.servo] design`` for the samples (as
        :func:`excavsim.study.batch.sweep`; False: the file's servo gains)

    Raises :class:`SweepError` or :class:`ScenarioError` (one line) before any run for bad input,
    an unknown metric included; :class:`IncompleteRunsError` after the runs when one has no value
    of the metric (the table is written, the indices are not).
    """
    from excavsim.study.batch import sweep

    base = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    axes = parse_inputs(vary)
    # the KEYs, N and the seed checked before the nominal run
    make_plan(
        base, random=axes, samples=samples, seed=seed, design=Design.SALTELLI, servo_design=True
    )
    check_metric(base, metric)
    paths = output_paths(out) if out is not None else None
    table = sweep(
        base,
        random=[a.spec for a in axes],
        samples=samples,
        seed=seed,
        design=Design.SALTELLI.value,
        workers=workers,
        client=client,
        out=None if paths is None else paths["table"],
        resume=resume,
        progress=progress,
        chunk_size=chunk_size,
        figure=figure,
        servo_design=servo_design,
    )
    indices = table_indices(table, metric, conf_level, resamples)
    written: tuple[Path, ...] = ()
    if paths is not None:
        written = _write(indices, paths, figure)
    return Sensitivity(indices, table, written)


def _write(indices: Indices, paths: Mapping[str, Path], figure: bool) -> tuple[Path, ...]:
    """indices.csv, indices.json and the figure, all or none (renamed once all are written)."""
    from excavsim.files.atomic import Writer, write_all_atomic
    from excavsim.study.faults import storage

    def text(content: str):
        return lambda tmp: Path(tmp).write_text(content, encoding="utf-8")

    writers: dict[str | Path, Writer] = {
        paths["csv"]: text(indices.csv_text()),
        paths["json"]: text(indices.json_text()),
    }
    fig: Figure | None = None
    if figure:
        from excavsim.study.sensitivity_figure import indices_figure
        from excavsim.viz import plots

        fig = indices_figure(indices)
        writers[paths["figure"]] = plots.writer(fig, paths["figure"], 120)
    folder = paths["json"].parent
    try:
        with storage(folder, "write the indices in", folder):
            return tuple(write_all_atomic(writers))
    finally:
        if fig is not None:
            from excavsim.viz.pyplot_figures import close

            close(fig)  # saved only: pyplot need not keep it
