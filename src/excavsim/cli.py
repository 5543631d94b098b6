"""The command line, thin: parse, call the API, print.

::

    excavsim reproduce [--out DIR] [--quick]      the paper's Section 4: figures, claims, metrics
    excavsim run SCENARIO [--out DIR] [--format csv|parquet] [--animate [--fps N]]
    excavsim sweep SCENARIO (--vary KEY=LO:HI:N ... | --random KEY=LO:HI ... --samples N [--seed S]
                   [--design random|lhs|sobol|halton]) [--out results.parquet] [--resume]
                   [--workers W] [--chunk-size C] [--dask ADDRESS]
    excavsim sensitivity SCENARIO --vary KEY=LO:HI ... --metric NAME [--samples N] [--seed S]
                   [--out DIR] [--resume] [--workers W] [--chunk-size C] [--dask ADDRESS]
                                                  Sobol' indices of a metric (SALib), from one sweep
    excavsim tune SCENARIO [--set K=V] [--out F]  servo gains designed for GM >= 6 dB, PM >= 45 deg
    excavsim margins SCENARIO [--out DIR]         the servos' margins along the path: CSV and PNG
    excavsim scenarios                            the built-in scenarios
    excavsim show NAME                            a built-in's TOML, to copy and edit
    excavsim machines                             the built-in machines: class, mass, reach
    excavsim show-machine NAME                    a built-in machine's TOML, to copy and edit

Every command that writes figures takes ``--figure-format png|svg|pdf``.

Exit codes (the same for every command; docs/parts/reliability.md):

* 0 done;
* 1 a run left the model's valid range (the Stop message is printed);
* 2 bad input or an unusable output path: an unknown scenario, an invalid scenario or machine file,
  a bad option, an ``--out`` that is a file, under a file, not writable, or a disk that fills up
  while writing. One line on stderr, no traceback, and no output file changed or left half
  written (every file is written to a temporary name and renamed when complete);
* 3 an internal error (a bug): one line naming a log file that holds the traceback;
  ``excavsim --debug COMMAND ...`` (or ``EXCAVSIM_DEBUG=1``) shows the traceback instead;
* 130 interrupted (Ctrl-C or SIGTERM).

``sweep`` exits 0 when every run is in its table, including runs that left the valid range (rows
with status ``stopped`` and the reason); 130 when interrupted by Ctrl-C or SIGTERM (the workers are
ended, the finished chunks are kept, and ``--resume`` continues). ``sensitivity`` exits 1 when a
run of its design did not complete with a value of the metric: the indices need every run, so none
is computed (one line with the count); the runs' table is kept.

A run that stops early writes its truncated record under names that say so,
``signals.stopped.<ext>`` and ``metrics.stopped.json`` (``"complete": false`` and the Stop message
inside), never under the names of a complete run.
"""

from __future__ import annotations

import contextlib
import enum
import json
import math
import os
import sys
import tempfile
import time
import traceback
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    SpinnerColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table
from rich.text import Text

from excavsim.files.atomic import Writer, write_all_atomic, write_text_atomic

app = typer.Typer(
    name="excavsim",
    help="Simulate an electro-hydraulic excavator and the controllers of Reginald & Seo.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)

EXIT_DONE = 0
EXIT_STOPPED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 3
EXIT_INTERRUPTED = 130

#: Set by ``excavsim --debug``: an internal error shows its traceback instead of a log file.
_debug = False


@app.callback()
def _options(
    debug: Annotated[
        bool,
        typer.Option(
            "--debug",
            help="On an internal error (exit 3), print the Python traceback instead of writing "
            "it to a log file (also EXCAVSIM_DEBUG=1).",
        ),
    ] = False,
) -> None:
    """Simulate an electro-hydraulic excavator and the controllers of Reginald & Seo."""
    global _debug
    _debug = _debug or debug


class OutputFormat(enum.Enum):
    CSV = "csv"
    PARQUET = "parquet"
    MAT = "mat"


class FigureFormat(enum.Enum):
    """The figures' format (``--figure-format``): viz.pyplot_figures.FIGURE_FORMATS."""

    PNG = "png"
    SVG = "svg"
    PDF = "pdf"


def _figure_format_option(what: str):
    return typer.Option("--figure-format", help=f"Format of {what}.")


class BadInput(Exception):
    """Input the user can fix; reported on one line, exit code 2."""


def _stdout() -> Console:
    return Console(highlight=False)


def _stderr() -> Console:
    return Console(stderr=True, highlight=False)


def _one_line(message: object) -> str:
    return " ".join(str(message).split())


def _error(message: object) -> None:
    sys.stderr.write(f"excavsim: error: {_one_line(message)}\n")
    sys.stderr.flush()


@contextmanager
def _bad_input():
    """Turn the library's input errors into :class:`BadInput` (one line, exit 2)."""
    from excavsim.config.scenario import ScenarioError
    from excavsim.control.protocol import ControllerError
    from excavsim.model.environment import ContactModelError
    from excavsim.model.machine import MachineError
    from excavsim.study.variation import SweepError

    try:
        yield
    except (ScenarioError, MachineError, SweepError, ControllerError, ContactModelError) as exc:
        raise BadInput(str(exc)) from None


def _fail(exc: BadInput) -> typer.Exit:
    _error(exc)
    return typer.Exit(EXIT_BAD_INPUT)


def _check_out_dir(out: Path, option: str = "--out") -> None:
    """Refuse an output folder that cannot be made or written, before any work is done.

    The folder need not exist (it is made when the results are written); its nearest existing
    ancestor must be a writable folder.
    """
    existing = out
    while not existing.exists() and existing.parent != existing:
        existing = existing.parent
    if existing.exists() and not existing.is_dir():
        where = "exists and is not a folder" if existing == out else f"{existing} is a file"
        raise BadInput(f"{option} {out}: {where}; give a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise BadInput(
            f"{option} {out}: {existing} is not writable (permission denied or a read-only file "
            "system)"
        )


def _storage_message(exc: OSError, target: object = None) -> str:
    """One line for a file the system refused to read or write."""
    name = exc.filename if exc.filename is not None else target
    reason = exc.strerror or type(exc).__name__
    return f"cannot write {name}: {reason}" if name is not None else f"storage: {reason}"


@contextmanager
def _writing(target: object):
    """Turn a refused write (full disk, permission, read-only, not a folder) into
    :class:`BadInput` (one line, exit 2); the atomic writers leave nothing half written."""
    try:
        yield
    except OSError as exc:
        raise BadInput(_storage_message(exc, target)) from None


def _progress() -> Progress:
    return Progress(
        SpinnerColumn(),
        TextColumn("{task.description}"),
        BarColumn(),
        TimeElapsedColumn(),
        console=_stderr(),
        transient=True,
    )


#: The options of the commands that run a sweep (sweep, sensitivity).
WorkersOption = Annotated[
    int | None, typer.Option("--workers", help="Local worker processes \\[default: all cores].")
]
ChunkSizeOption = Annotated[
    int | None, typer.Option("--chunk-size", help="Runs per chunk \\[default: up to 50].")
]
DaskOption = Annotated[
    str | None,
    typer.Option("--dask", help="Run the chunks on the Dask scheduler at ADDRESS instead."),
]

#: ``--report/--no-report`` of run, sweep and reproduce (unset: when plotly is installed).
ReportOption = Annotated[
    bool | None,
    typer.Option(
        "--report/--no-report",
        help="Write the interactive HTML report (report.html, one self-contained file) "
        "\\[default: when plotly is installed, pip install 'excavsim\\[report]'].",
    ),
]


def _report_wanted(report: bool | None) -> bool:
    """Whether to write the HTML report: ``--report`` asks for it (without plotly: bad input),
    ``--no-report`` not; unset, when plotly is installed, else one warning line and no report."""
    if report is False:
        return False
    from excavsim.viz.html_page import plotly_missing

    missing = plotly_missing()
    if missing is None:
        return True
    if report:
        raise BadInput(f"--report: {missing}; or pass --no-report")
    sys.stderr.write(f"excavsim: warning: no report.html: {missing}; --no-report skips it\n")
    return False


# --- reproduce ----------------------------------------------------------------------------------


@app.command()
def reproduce(
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Directory for the figures and reports.")
    ] = Path("out/reproduce"),
    quick: Annotated[
        bool, typer.Option("--quick", help="Shortened runs for CI (verdicts labelled quick).")
    ] = False,
    figure_format: Annotated[
        FigureFormat, _figure_format_option("the figures fig05-fig12")
    ] = FigureFormat.PNG,
    report: ReportOption = None,
) -> None:
    """Run the paper's Section 4: fig05-fig12, claims.md, metrics.json, animation.mp4 (the
    levelling run's side view) and report.html; print the claims."""
    from excavsim.paper import reproduce as rep

    try:
        _check_out_dir(out)
        with_report = _report_wanted(report)
        with _bad_input(), _progress() as bar:
            task = bar.add_task("reproducing", total=1.0)

            def progress(description: str, fraction: float) -> None:
                bar.update(task, description=description, completed=fraction)

            with _writing(out):
                found = rep.reproduce(
                    out,
                    quick=quick,
                    progress=progress,
                    figure_format=figure_format.value,
                    report=with_report,
                )
    except BadInput as exc:
        raise _fail(exc) from None
    table = Table(title="Claims of Section 4" + (" (QUICK run)" if found.quick else ""))
    table.add_column("claim")
    table.add_column("verdict")
    table.add_column("key numbers")
    for claim in found.claims:
        verdict = Text("holds", style="green") if claim.holds else Text("fails", style="bold red")
        if found.quick:
            verdict.append(" (quick)")
        table.add_row(claim.id, verdict, Text(rep.key_numbers(claim)))
    console = _stdout()
    console.print(table)
    console.print(
        Text(
            f"{len(found.files)} files in {out} ({found.backend} backend, "
            f"{found.elapsed_s:.1f} s); reasons for failing claims in {out / 'claims.md'}"
            + (f", the report in {out / rep.REPORT_NAME}" if with_report else "")
        )
    )


# --- run ----------------------------------------------------------------------------------------


def _metric_rows(m: dict) -> list[tuple[str, str]]:
    """The few numbers worth printing after a run."""
    rows: list[tuple[str, str]] = []

    def fmt(value, unit: str) -> str:
        if value is None or not math.isfinite(value):
            return "not reached" if value is not None else "n/a"
        return f"{value:.4g} {unit}"

    if "joint" in m:  # a stroke step
        rows += [
            ("cylinder", f"{m['joint']} ({m['step_mm']:g} mm step at {m['step_time_s']:g} s)"),
            ("2 % settling time", fmt(m["settling_time_2pct_s"], "s")),
            ("5 % settling time", fmt(m["settling_time_5pct_s"], "s")),
            ("overshoot", fmt(m["overshoot_pct"], "%")),
        ]
        return rows
    rows.append(("architecture", str(m["architecture"])))
    if "contour_error_rms_mm" in m:
        w = m["tracking_window_s"]
        rows += [
            (f"RMS contour error [{w[0]:g}, {w[1]:g}] s", fmt(m["contour_error_rms_mm"], "mm")),
            (
                f"RMS tracking error |X_r - X| [{w[0]:g}, {w[1]:g}] s",
                fmt(m["tracking_error_rms_mm"]["norm"], "mm"),
            ),
            ("RMS servo contour error", fmt(m["servo_contour_error_rms_mm"], "mm")),
        ]
    for name, blocks in m["force"].items():
        b = blocks["scoring"]
        if b is None:
            continue
        w = b["window_s"]
        mean = ", ".join(f"{v:.3g}" for v in b["mean_error_N"])
        rms = ", ".join(f"{v:.3g}" for v in b["rms_error_N"])
        judged = " (judged)" if name == m["judged_force"] else ""
        rows.append(
            (
                f"{name} force error{judged} [{w[0]:g}, {w[1]:g}] s",
                f"mean ({mean}) N, RMS ({rms}) N, converged: {'yes' if b['converged'] else 'no'}",
            )
        )
    return rows


def _check_fps(fps: int) -> None:
    """Refuse an --fps the animation cannot honour (one line, exit 2)."""
    from excavsim.viz.animation import MAX_FPS, AnimationError, check_fps

    try:
        check_fps(fps)
    except AnimationError:
        raise BadInput(f"--fps {fps}: must be a whole number from 1 to {MAX_FPS}") from None


def _animation_target(out_dir: Path, name: str) -> Path:
    """``out_dir/<name>.mp4``, or ``.gif`` where no MP4 encoder is found."""
    from excavsim.viz.animation import default_path

    return default_path(out_dir, name)


def _animation_writer(result, out_dir: Path, name: str, fps: int, bar: Progress):
    """The writer of the run's animation (for write_all_atomic), its frames counted on ``bar``."""
    from excavsim.viz.animation import AnimationError, writer

    task = bar.add_task("drawing the animation", total=None)

    def progress(done: int, total: int) -> None:
        bar.update(task, completed=done, total=total)

    try:
        return writer(result, _animation_target(out_dir, name), fps=fps, progress=progress)
    except AnimationError as exc:
        raise BadInput(str(exc)) from None


def _run_report_writer(result, sc, m, settings, backend, contact, user, animation):
    """The writer of a run's report.html (the animation embedded when one was made)."""
    from excavsim.viz import report as html_report

    about = [("backend", backend.value), ("controller", m["controller"])]
    about.append(("contact model", contact or "the scenario's"))
    try:
        page = html_report.run_report(
            result,
            sc,
            metrics=m,
            settings=list(settings or []),
            run=about,
            margins=html_report.path_margins(sc) if user is None else None,
            animation=animation,
        )
    except html_report.ReportError as exc:
        raise BadInput(str(exc)) from None
    return html_report.text_writer(page)


@app.command()
def run(
    scenario: Annotated[str, typer.Argument(help="A built-in scenario name or a .toml file.")],
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Output directory \\[default: out/<scenario name>]."),
    ] = None,
    fmt: Annotated[
        OutputFormat, typer.Option("--format", "-f", help="Format of the signals file.")
    ] = OutputFormat.CSV,
    figure: Annotated[
        bool,
        typer.Option("--figure/--no-figure", help="Also draw overview.png: the run at a glance."),
    ] = True,
    figure_format: Annotated[
        FigureFormat, _figure_format_option("the overview figure")
    ] = FigureFormat.PNG,
    animate: Annotated[
        bool,
        typer.Option(
            "--animate",
            help="Also write animation.mp4 (animation.gif where no MP4 encoder is found): the "
            "machine's side view over the run, in real time.",
        ),
    ] = False,
    fps: Annotated[
        int, typer.Option("--fps", help="Frames per second of the animation (1 to 60).")
    ] = 25,
    settings: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            help="Change one value of the scenario, KEY=VALUE (KEY as for sweep --vary, VALUE in "
            "the file's unit, with its own unit (1.3t, 200bar) or in %; a vector's numbers as "
            "V1,V2,..., e.g. scoring.force=3,7); repeat for more.",
        ),
    ] = None,
    controller: Annotated[
        str | None,
        typer.Option(
            "--controller",
            help="Your own controller instead of the built-in one: FILE.py:NAME or "
            "module:NAME, a class (made without arguments) or an object with init(setup) and "
            "step(state, observation) (docs/architecture.md).",
        ),
    ] = None,
    contact: Annotated[
        str | None,
        typer.Option(
            "--contact",
            help="Your own contact model instead of the scenario's: FILE.py:NAME or "
            "module:NAME, a class (made without arguments) or an object with "
            "force(t, x, xdot, x_env, xdot_env); it runs in Python, with the plant in numpy "
            "(about 100x slower).",
        ),
    ] = None,
    report: ReportOption = None,
) -> None:
    """Run one scenario; write its signals, metrics.json, overview.png and report.html (and with
    --animate animation.mp4); print the key metrics."""
    from dataclasses import asdict

    from excavsim.analysis.scoring import floor_warnings, run_metrics, windows_for
    from excavsim.config.scenario import load_scenario
    from excavsim.config.user_code import load_contact, load_controller
    from excavsim.files.jsonable import jsonable
    from excavsim.sim.backend import default_backend
    from excavsim.sim.simulate import simulate
    from excavsim.study.batch import warning_text
    from excavsim.study.variation import with_settings

    try:
        with _bad_input():
            sc = with_settings(load_scenario(scenario), settings or [])
            user = None if controller is None else load_controller(controller)
            soil = None if contact is None else load_contact(contact)
        out_dir = out if out is not None else Path("out") / sc.name
        _check_out_dir(out_dir)
        with_report = _report_wanted(report)
        _check_fps(fps)
        backend = default_backend()
        with _bad_input(), _progress() as bar, warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            bar.add_task(f"simulating {sc.name} ({sc.timing.duration:g} s)", total=None)
            result = simulate(sc, backend=backend, controller=user, contact=soil)
    except BadInput as exc:
        raise _fail(exc) from None
    warned = warning_text(caught)
    ran = _as_run(sc)  # with the servos it ran (designed for its path where the file asks)
    if ran is not sc and user is None:
        sys.stderr.write(f"excavsim: note: {_designed_servo_note(result.meta['servo'])}\n")
    # the servo margin check (the built-in servos only) joins the run's one warning line
    margin_warning = _servo_margin_warning(ran) if user is None else ""
    admittance_warning = _admittance_margin_warning(ran) if user is None else ""
    line = "; ".join(
        w for w in (_one_line(warned) if warned else "", margin_warning, admittance_warning) if w
    )
    if line:
        sys.stderr.write(f"excavsim: warning: {line}\n")
    windows = windows_for(sc)  # the scenario's [scoring], else the default rule; None for a step
    m = run_metrics(result, windows)
    for line in floor_warnings(m):  # a warning, not an error: the results stand
        sys.stderr.write(f"excavsim: warning: {line}\n")
    m["backend"] = backend.value
    m["controller"] = result.meta.get("controller", "built-in")
    m["settings"] = list(settings or [])
    m["servo"] = result.meta["servo"]  # the gains run (SI), designed for the path or the file's
    m["warnings"] = warned
    # the windows the metrics were scored on (the overview shades the same); none for a stroke step
    m["windows_s"] = None if windows is None else {k: list(v) for k, v in asdict(windows).items()}
    suffix = "" if result.ok else ".stopped"
    signals = out_dir / f"signals{suffix}.{fmt.value}"
    write_signals = {
        OutputFormat.CSV: result.to_csv,
        OutputFormat.PARQUET: result.to_parquet,
        OutputFormat.MAT: result.to_mat,
    }[fmt]
    metrics_path = out_dir / f"metrics{suffix}.json"
    metrics_text = json.dumps(jsonable(m), indent=2, allow_nan=False) + "\n"
    writers: dict[str | Path, Writer] = {
        signals: write_signals,
        metrics_path: lambda tmp: tmp.write_text(metrics_text, encoding="utf-8"),
    }
    drawn = []
    if figure:
        from excavsim.viz import plots

        overview = out_dir / f"overview{suffix}.{figure_format.value}"
        drawn.append(plots.overview(result))
        writers[overview] = plots.writer(drawn[-1], overview)
    try:
        # all of the run's files, or none of them; the animation is encoded first, so that the
        # report can embed it
        with _writing(out_dir), _progress() as bar, contextlib.ExitStack() as stack:
            movie = None
            if animate:
                from excavsim.viz.animation import copier, encoded

                name = f"animation{suffix}"
                target = _animation_target(out_dir, name)
                movie = stack.enter_context(
                    encoded(_animation_writer(result, out_dir, name, fps, bar), target.suffix)
                )
                writers[target] = copier(movie)
            if with_report:
                writers[out_dir / f"report{suffix}.html"] = _run_report_writer(
                    result, sc, m, settings, backend, contact, user, movie
                )
            out_dir.mkdir(parents=True, exist_ok=True)
            written = write_all_atomic(writers)
    except BadInput as exc:
        raise _fail(exc) from None
    finally:
        if drawn:
            from excavsim.viz.pyplot_figures import close

            close(*drawn)  # saved only: pyplot need not keep it
    table = Table(title=f"{sc.name}" + ("" if result.ok else " (STOPPED)"))
    table.add_column("metric")
    table.add_column("value")
    for name, value in _metric_rows(m):
        table.add_row(Text(name), Text(value))
    console = _stdout()
    console.print(table)
    console.print(Text(f"wrote {', '.join(str(p) for p in written)}"))
    if result.stop is not None:
        _error(result.stop.message)
        raise typer.Exit(EXIT_STOPPED)


# --- sweep --------------------------------------------------------------------------------------


def _sweep_rows(table, elapsed_s: float, ran: int) -> list[tuple[str, str]]:
    """The few lines worth printing after a sweep: counts, why runs stopped, headline metrics."""
    import numpy as np

    from excavsim.study.figures import headline_metrics

    status = table.column("status").to_pylist()
    rate = f", {ran / elapsed_s:.1f} runs/s" if ran else ""
    rows = [
        ("runs", f"{len(status)} in the table ({ran} simulated now in {elapsed_s:.1f} s{rate})")
    ]
    for name in ("complete", "stopped", "invalid", "refused"):
        rows.append((name, str(status.count(name))))
    causes = [c for c in table.column("stop_cause").to_pylist() if c]
    for cause in sorted(set(causes)):
        rows.append((f"  stopped: {cause}", str(causes.count(cause))))
    if "warnings" in table.column_names:
        warned = sum(1 for w in table.column("warnings").to_pylist() if w)
        if warned:
            rows.append(("with warnings", f"{warned} (see the warnings column)"))
    ok = np.array([s == "complete" for s in status])
    for column, label in headline_metrics(table):
        v = np.array([np.nan if x is None else float(x) for x in table.column(column).to_pylist()])
        v = v[ok & np.isfinite(v)]
        if v.size:
            rows.append(
                (label, f"median {np.median(v):.4g} (min {v.min():.4g}, max {v.max():.4g})")
            )
    return rows


@app.command()
def sweep(
    scenario: Annotated[str, typer.Argument(help="A built-in scenario name or a .toml file.")],
    vary: Annotated[
        list[str] | None,
        typer.Option(
            "--vary",
            help="Grid axis KEY=LO:HI:N or KEY=V1,V2,...; repeat for a Cartesian product. KEY is "
            "a dotted key of the scenario file, KEY\\[i] an element; LO, HI may be in % of the "
            "file's value or carry a unit (1t:1.5t:6).",
        ),
    ] = None,
    random_: Annotated[
        list[str] | None,
        typer.Option(
            "--random",
            help="Random axis KEY=LO:HI (uniform), KEY=normal:MEAN:SD, or in %: KEY=-20%:+20%.",
        ),
    ] = None,
    samples: Annotated[
        int | None, typer.Option("--samples", help="Number of random runs (with --random).")
    ] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the random samples.")] = 0,
    design: Annotated[
        str | None,
        typer.Option(
            "--design",
            help="How --random samples are drawn: random (each KEY on its own, the default), or "
            "jointly by a scrambled space-filling design: lhs (Latin hypercube), sobol (--samples "
            "a power of 2), halton.",
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            "-o",
            help="Results table \\[default: out/<scenario>-sweep/results.parquet]; the figure goes "
            "beside it (.png).",
        ),
    ] = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="Continue the interrupted sweep under --out.")
    ] = False,
    workers: WorkersOption = None,
    chunk_size: ChunkSizeOption = None,
    dask: DaskOption = None,
    settings: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            help="Change one value of the scenario for every run, KEY=VALUE (as for run --set); "
            "a --vary or --random of the same KEY then varies around it.",
        ),
    ] = None,
    figure_format: Annotated[
        FigureFormat, _figure_format_option("the summary figure")
    ] = FigureFormat.PNG,
    report: ReportOption = None,
) -> None:
    """Run a grid or random samples of a scenario in parallel; one table row per run."""
    import time

    from excavsim.config.scenario import load_scenario
    from excavsim.study import batch as sw
    from excavsim.study.variation import with_settings

    state: dict = {}
    client = None
    target = out
    try:
        with _bad_input():
            sc = with_settings(load_scenario(scenario), settings or [])
        _study_design_note(sc, settings, [*(vary or []), *(random_ or [])])
        target = out if out is not None else Path("out") / f"{sc.name}-sweep" / "results.parquet"
        with_report = _report_wanted(report)
        bar, progress = _runs_progress(state, f"sweeping {sc.name}")
        start = time.perf_counter()
        with _bad_input():
            if dask is not None:
                client = sw.connect(dask)
            with bar:  # SIGTERM arrives as Ctrl-C (main's sigterm_as_interrupt): kept below
                table = sw.sweep(
                    sc,
                    vary=vary or None,
                    random=random_ or None,
                    samples=samples,
                    seed=seed if random_ else None,
                    workers=workers,
                    client=client,
                    out=target,
                    resume=resume,
                    progress=progress,
                    chunk_size=chunk_size,
                    report=with_report,
                    design=design,
                    figure_format=figure_format.value,
                    servo_design=_sets_servo_design(settings),
                )
    except BadInput as exc:
        raise _fail(exc) from None
    except KeyboardInterrupt as exc:
        kept = f" in {target}.parts" if target is not None else ""
        raise _runs_interrupted(exc, state.get("done", 0), kept) from None
    finally:
        if client is not None:
            client.close()
    elapsed = time.perf_counter() - start
    ran = state.get("done", 0) - state.get("first", 0)
    result = Table(title=f"sweep of {sc.name}")
    result.add_column("")
    result.add_column("value")
    for name, value in _sweep_rows(table, elapsed, ran):
        result.add_row(Text(name), Text(value))
    console = _stdout()
    console.print(result)
    figure_file = sw.figure_path(target, figure_format.value)
    written = [target, figure_file] + ([sw.report_path(target)] if with_report else [])
    console.print(Text(f"wrote {', '.join(str(p) for p in written[:-1])} and {written[-1]}"))


def _runs_progress(state: dict, description: str):
    """The progress bar of a study's runs (sweep, sensitivity) and the callback driving it: the
    bar starts at the runs a resume found, so the ETA is of the rest; ``state`` keeps ``done``
    and ``first`` (the runs found)."""
    bar = Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=_stderr(),
        transient=True,
    )

    def progress(done: int, total: int) -> None:
        if "task" not in state:
            state["task"] = bar.add_task(description, total=total, completed=done)
            state["first"] = done
        bar.update(state["task"], completed=done)
        state["done"] = done

    return bar, progress


def _runs_interrupted(exc: KeyboardInterrupt, done: int, kept: str) -> typer.Exit:
    """Say in one line that a study was stopped (Ctrl-C, or SIGTERM as :class:`Terminated`) and
    where its ``done`` runs are ``kept``; the exit to raise (:data:`EXIT_INTERRUPTED`)."""
    from excavsim.study.interrupt import Terminated

    how = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"
    _error(f"{how}: {done} runs kept{kept}; continue with the same command and --resume")
    return typer.Exit(EXIT_INTERRUPTED)


# --- sensitivity --------------------------------------------------------------------------------


@app.command()
def sensitivity(
    scenario: Annotated[str, typer.Argument(help="A built-in scenario name or a .toml file.")],
    vary: Annotated[
        list[str] | None,
        typer.Option(
            "--vary",
            help="An input KEY=LO:HI (uniform), KEY=normal:MEAN:SD, or in %: KEY=-20%:+20%; "
            "repeat for each input. KEY as for sweep.",
        ),
    ] = None,
    metric: Annotated[
        str | None,
        typer.Option(
            "--metric",
            help="The metric column to explain, e.g. contour_error_rms_mm or "
            "force.machine.scoring.rms_error_N\\[1].",
        ),
    ] = None,
    samples: Annotated[
        int,
        typer.Option("--samples", help="N base samples, a power of 2: N (inputs + 2) runs."),
    ] = 256,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the design and bootstrap.")] = 0,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            "-o",
            help="Folder for results.parquet (the runs), results.png, indices.csv, indices.json "
            "and indices.png \\[default: out/<scenario>-sensitivity].",
        ),
    ] = None,
    resume: Annotated[
        bool,
        typer.Option(
            "--resume",
            help="Continue the study's interrupted sweep; on a finished one, only the indices "
            "(e.g. of another --metric) are computed.",
        ),
    ] = False,
    workers: WorkersOption = None,
    chunk_size: ChunkSizeOption = None,
    dask: DaskOption = None,
    settings: Annotated[
        list[str] | None,
        typer.Option("--set", help="Change one value of the scenario for every run, KEY=VALUE."),
    ] = None,
) -> None:
    """Sobol' indices (first order and total) of one metric for the inputs --vary, from one sweep."""
    from excavsim.config.scenario import load_scenario
    from excavsim.study import batch as sw
    from excavsim.study import sensitivity as sa
    from excavsim.study.variation import with_settings

    state: dict = {}
    client = None
    folder: Path = out if out is not None else Path("out")
    try:
        with _bad_input():
            sc = with_settings(load_scenario(scenario), settings or [])
        _study_design_note(sc, settings, vary)
        folder = out if out is not None else Path("out") / f"{sc.name}-sensitivity"
        _check_out_dir(folder)
        bar, progress = _runs_progress(state, f"sampling {sc.name}")

        with _bad_input():
            if dask is not None:
                client = sw.connect(dask)
            with bar:
                found = sa.sensitivity(
                    sc,
                    vary=vary or [],
                    metric=metric or "",
                    samples=samples,
                    seed=seed,
                    workers=workers,
                    client=client,
                    out=folder,
                    resume=resume,
                    progress=progress,
                    chunk_size=chunk_size,
                    servo_design=_sets_servo_design(settings),
                )
    except BadInput as exc:
        raise _fail(exc) from None
    except sa.IncompleteRunsError as exc:
        _error(f"{exc} (the runs: {sa.output_paths(folder)['table']})")
        raise typer.Exit(EXIT_STOPPED) from None
    except KeyboardInterrupt as exc:
        kept = f" in {sa.output_paths(folder)['table']}.parts"
        raise _runs_interrupted(exc, state.get("done", 0), kept) from None
    finally:
        if client is not None:
            client.close()
    ind = found.indices
    result = Table(
        title=f"Sobol' indices of {ind.metric} in {sc.name} (N = {ind.samples}, {ind.runs} runs, "
        f"+- {100 * ind.conf_level:g} % confidence)"
    )
    for name in ("input", "S1 (alone)", "ST (total)"):
        result.add_column(name)
    for row in ind.rows():
        result.add_row(
            Text(row["input"]),
            *(
                Text(f"{round(row[k], 3) + 0.0:.3f} +- {row[k + '_conf']:.3f}")
                for k in ("S1", "ST")
            ),
        )
    console = _stdout()
    console.print(result)
    for note in ind.notes:
        sys.stderr.write(f"excavsim: warning: {note}\n")
    paths = sa.output_paths(folder)
    console.print(
        Text(
            f"wrote {paths['table']}, {sw.figure_path(paths['table'])}, "
            f"{', '.join(str(p) for p in found.written)}"
        )
    )


# --- scenarios, show ----------------------------------------------------------------------------


@app.command()
def scenarios() -> None:
    """List the built-in scenarios with their descriptions."""
    from excavsim.config.scenario import ScenarioError, builtin_scenarios, load_scenario

    table = Table(title="Built-in scenarios (excavsim show NAME prints one)")
    table.add_column("name")
    table.add_column("description")
    for name in builtin_scenarios():
        try:
            description = load_scenario(name).description
        except ScenarioError as exc:  # a broken built-in should not hide the others
            description = f"(invalid: {_one_line(exc)})"
        table.add_row(Text(name), Text(description))
    _stdout().print(table)


@app.command()
def show(name: Annotated[str, typer.Argument(help="A built-in scenario name.")]) -> None:
    """Print a built-in scenario's TOML, to copy and edit."""
    from excavsim.config.scenario import builtin_source

    try:
        with _bad_input():
            text = builtin_source(name)
    except BadInput as exc:
        raise _fail(exc) from None
    typer.echo(text, nl=not text.endswith("\n"))


@app.command()
def machines() -> None:
    """List the built-in machines: class (operating mass), front mass (boom + arm + bucket) and
    reach (l1 + l2 + l3 from the boom foot)."""
    from excavsim.model.machine import Machine, MachineError, builtin_machines

    table = Table(title="Built-in machines (excavsim show-machine NAME prints one)")
    for column in ("name", "class", "front mass", "reach", "description"):
        table.add_column(column)
    for name in builtin_machines():
        try:
            m = Machine.load(name)
        except MachineError as exc:  # a broken built-in should not hide the others
            table.add_row(Text(name), "", "", "", Text(f"(invalid: {_one_line(exc)})"))
            continue
        mass = f"{m.operating_mass / 1e3:.3g} t" if m.operating_mass > 0.0 else "not given"
        front, reach = float(m.link_mass.sum()), float(m.link_length.sum())
        table.add_row(Text(name), mass, f"{front:,.0f} kg", f"{reach:.2f} m", Text(m.description))
    _stdout().print(table)


@app.command("show-machine")
def show_machine(name: Annotated[str, typer.Argument(help="A built-in machine name.")]) -> None:
    """Print a built-in machine's TOML, to copy and edit (a scenario's `machine` takes its path)."""
    from excavsim.model.machine import builtin_machine_source

    try:
        with _bad_input():
            text = builtin_machine_source(name)
    except BadInput as exc:
        raise _fail(exc) from None
    typer.echo(text, nl=not text.endswith("\n"))


# --- servo margins and design ------------------------------------------------------------------

#: Poses the run's margin check looks at (ends included): cheap, and the margins change slowly.
RUN_CHECK_POSES = 5


def _study_design_note(sc, settings, specs) -> None:
    """One ``note:`` line when a study varies what a set-up servo design reads (the path, the
    machine, the control period) of a scenario that designs its servos, and runs the file's
    gains instead (study.variation.make_plan)."""
    from excavsim.config.scenario import ServoDesignMode
    from excavsim.sim.servo_for_path import DESIGN_INPUT_KEYS

    if sc.controller.servo.design is ServoDesignMode.NONE or _sets_servo_design(settings):
        return
    keys = [str(spec).split("=", 1)[0].strip() for spec in specs or []]
    if any(k.startswith(DESIGN_INPUT_KEYS) for k in keys):
        sys.stderr.write(
            "excavsim: note: the variants run the file's servo gains, not ones designed for each "
            "variant's path or machine (--set controller.servo.design="
            f"{sc.controller.servo.design.value} designs each, seconds per design: "
            "docs/parts/controllers.md)\n"
        )


def _sets_servo_design(settings) -> bool:
    """True when a study's ``--set`` asks for ``controller.servo.design``: its variants are then
    designed for (a study otherwise runs the file's servo gains, study.variation.make_plan)."""
    return any(s.split("=", 1)[0].strip() == "controller.servo.design" for s in settings or [])


def _as_run(sc):
    """``sc`` with the servos a run of it uses: designed for its path when
    ``[controller.servo] design`` asks (sim.servo_for_path; the design is cached by then)."""
    from excavsim.sim.servo_for_path import designed

    try:
        return designed(sc)
    except ValueError:  # a pose the design cannot hold: the run itself reported it
        return sc


def _designed_servo_note(servo: dict) -> str:
    """The one line saying which gains were designed for the run's path."""

    def three(key: str) -> str:
        return ", ".join(f"{v:.4g}" for v in servo[key])

    return (
        f"the stroke servos are designed for this run's path (controller.servo.design = "
        f"{servo['design']}): K_p {three('proportional_gain')} V/m, K_i "
        f"{three('integral_gain')} V/(m s), K_ff {three('feedforward_gain')} s^2"
        + (
            f", K_pf {three('pressure_feedback_gain')} V/Pa, omega_pf "
            f"{servo['pressure_feedback_cutoff']:.4g} rad/s"
            if servo["design"] == "pi-and-pressure-feedback"
            else ""
        )
    )


def _servo_margin_warning(sc) -> str:
    """One line when the scenario's servos miss GM 6 dB / PM 45 deg on its path, else ""."""
    from excavsim.analysis.servo_margins import servo_margins

    try:
        found = servo_margins(sc, n_poses=RUN_CHECK_POSES).violations()
    except ValueError:  # a pose the linearisation cannot hold: the run itself reports it
        return ""
    if not found:
        return ""
    return (
        "stroke servo below GM 6 dB / PM 45 deg on the path (linearised): "
        + "; ".join(found)
        + f" (excavsim margins {sc.name}; excavsim tune designs gains that hold, at a lower "
        "bandwidth: docs/parts/controllers.md)"
    )


def _admittance_margin_warning(sc) -> str:
    """One line when a ``hydraulic``-architecture scenario's admittance, as the run uses it on
    its ground, misses GM 6 dB / PM 45 deg (linearised), else ""."""
    from excavsim.analysis import admittance_design as ad

    try:
        found = ad.run_margins(sc)
    except ValueError:  # a pose the linearisation cannot hold: the run itself reports it
        return ""
    if found is None:
        return ""
    low = [
        f"{axis} GM {m.gain_margin_db:.1f} dB / PM {m.phase_margin_deg:.0f} deg"
        for axis, m in zip("xy", found, strict=True)
        if m is not None and not m.holds(ad.GAIN_MARGIN_DB, ad.PHASE_MARGIN_DEG)
    ]
    if not low:
        return ""
    return (
        "Mode A admittance below GM 6 dB / PM 45 deg on this ground (linearised): "
        + "; ".join(low)
        + f" (excavsim tune {sc.name} designs one for it: docs/parts/controllers.md)"
    )


def _margin_table(title: str, margins) -> Table:
    from excavsim.viz.margin_report import summary_rows

    table = Table(title=title)
    for column in (
        "cylinder",
        "K_p [V/m]",
        "K_i [V/(m s)]",
        "worst GM [dB]",
        "worst PM [deg]",
        "at",
    ):
        table.add_column(column)
    for row in summary_rows(margins):
        table.add_row(*(Text(c) for c in row))
    return table


@app.command()
def tune(
    scenario: Annotated[str, typer.Argument(help="A built-in scenario name or a .toml file.")],
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", "-o", help="The scenario file to write \\[default: out/<name>-tuned.toml]."
        ),
    ] = None,
    poses: Annotated[
        int, typer.Option("--poses", help="Poses along the path (ends included).")
    ] = 51,
    pressure_feedback: Annotated[
        bool,
        typer.Option(
            "--pressure-feedback",
            help="Also design the dynamic pressure feedback (K_pf, omega_pf) for a damped "
            "hydraulic mode, and the PI with it.",
        ),
    ] = False,
    settings: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            help="Change one value of the scenario before the design, KEY=VALUE as for run "
            "(e.g. another line: path.points[0]=4.5,-0.5); repeat for more.",
        ),
    ] = None,
) -> None:
    """Design the stroke servos' K_p, K_i, K_ff for GM >= 6 dB and PM >= 45 deg at every pose of
    the path; write the scenario with them and print the margins before and after."""
    from excavsim.analysis.servo_design import design_servo, tuned_scenario
    from excavsim.config.scenario import load_scenario
    from excavsim.control.cascade import Architecture
    from excavsim.study.variation import with_settings

    try:
        with _bad_input():
            sc = with_settings(load_scenario(scenario), settings or [])
            target = out if out is not None else Path("out") / f"{sc.name}-tuned.toml"
            if target.exists() and target.is_dir():
                raise BadInput(f"--out {target}: is a directory; give a .toml file")
            _check_out_dir(target.parent)
            if poses < 2:
                raise BadInput(f"--poses {poses}: must be at least 2")
            with _progress() as bar:
                bar.add_task(f"designing the servos of {sc.name}", total=None)
                try:
                    design = design_servo(sc, n_poses=poses, pressure_feedback=pressure_feedback)
                except ValueError as exc:
                    raise BadInput(f"scenario {sc.name!r}: {exc}") from None
                tuned = tuned_scenario(sc, design)
                admittance = None
                if sc.controller.architecture is Architecture.HYDRAULIC and sc.stroke_step is None:
                    from excavsim.analysis import admittance_design

                    try:  # Mode A: the admittance around the designed servos
                        admittance = admittance_design.design_admittance(tuned)
                    except ValueError as exc:
                        raise BadInput(f"scenario {sc.name!r}: admittance: {exc}") from None
                    tuned = admittance_design.designed_scenario(tuned, admittance)
        with _writing(target):
            target.parent.mkdir(parents=True, exist_ok=True)
            write_text_atomic(target, tuned.source)
    except BadInput as exc:
        raise _fail(exc) from None
    console = _stdout()
    console.print(_margin_table(f"{sc.name}: the scenario's servo gains", design.before))
    console.print(_margin_table(f"{sc.name}: designed gains", design.margins))
    if pressure_feedback:
        console.print(
            "pressure feedback: K_pf "
            + ", ".join(f"{g:.3g}" for g in design.pressure_feedback_gain)
            + f" V/Pa, omega_pf {design.pressure_feedback_cutoff:g} rad/s; worst damping "
            + ", ".join(
                f"{a:.3f} -> {b:.3f}"
                for a, b in zip(design.damping_before, design.damping_after, strict=True)
            )
        )
    if admittance is not None:
        console.print(
            "admittance (Mode A): M "
            + ", ".join(f"{v:g}" for v in admittance.mass)
            + " kg, B "
            + ", ".join(f"{v:g}" for v in admittance.damping)
            + f" N s/m, eta {admittance.adaptation_gain:g}; worst GM / PM "
            + ", ".join(
                f"{m.gain_margin_db:.1f} dB / {m.phase_margin_deg:.0f} deg"
                for m in admittance.worst
            )
            + " (x, y)"
        )
    for c in design.cylinders:
        if not c.feasible:
            sys.stderr.write(f"excavsim: warning: {_one_line(c.reason)}\n")
    console.print(Text(f"wrote {target}"))


@app.command()
def margins(
    scenario: Annotated[str, typer.Argument(help="A built-in scenario name or a .toml file.")],
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Output directory \\[default: out/<scenario name>]."),
    ] = None,
    poses: Annotated[
        int, typer.Option("--poses", help="Poses along the path (ends included).")
    ] = 51,
    figure_format: Annotated[
        FigureFormat, _figure_format_option("the margins figure")
    ] = FigureFormat.PNG,
) -> None:
    """Write the stroke servos' margin report: margins.csv (every pose and cylinder) and
    margins.png (GM and PM along the path, the 6 dB / 45 deg limits drawn); print the worst."""
    from excavsim.analysis.servo_margins import servo_margins
    from excavsim.config.scenario import load_scenario
    from excavsim.viz.margin_report import write_report

    try:
        with _bad_input():
            sc = load_scenario(scenario)
            out_dir = out if out is not None else Path("out") / sc.name
            _check_out_dir(out_dir)
            if poses < 2:
                raise BadInput(f"--poses {poses}: must be at least 2")
            try:  # the servos a run uses: designed for the path where the scenario asks
                found = servo_margins(_as_run(sc), n_poses=poses)
            except ValueError as exc:
                raise BadInput(f"scenario {sc.name!r}: {exc}") from None
        with _writing(out_dir):
            written = write_report(found, out_dir, sc.name, figure_format.value)
    except BadInput as exc:
        raise _fail(exc) from None
    console = _stdout()
    console.print(
        _margin_table(f"{sc.name}: stroke servo margins ({len(found.poses.q)} poses)", found)
    )
    verdict = "hold" if found.holds() else "do NOT hold"
    console.print(Text(f"GM >= 6 dB and PM >= 45 deg {verdict} at every pose"))
    console.print(Text(f"wrote {', '.join(str(p) for p in written)}"))


# --- entry point --------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> None:
    """Console entry point (``excavsim``, ``python -m excavsim``); exits with the command's code.

    Usage errors (unknown command or option, bad option value) are printed on one line of stderr
    with exit code 2, instead of click's multi-line usage block.
    """
    global _debug
    _debug = bool(os.environ.get("EXCAVSIM_DEBUG"))
    # the commands only save figures: no GUI window (unless the user's MPLBACKEND asks for one)
    os.environ.setdefault("MPLBACKEND", "agg")
    from excavsim.study.interrupt import sigterm_as_interrupt

    command = typer.main.get_command(app)
    try:
        with sigterm_as_interrupt():  # SIGTERM (timeout, kill, a scheduler) ends it as Ctrl-C
            code = command.main(args=argv, prog_name="excavsim", standalone_mode=False)
    except typer.TyperException as exc:  # click's ClickException and its UsageError
        if type(exc).__name__ == "NoArgsIsHelpError":
            sys.stderr.write(exc.format_message() + "\n")
        else:
            _error(exc.format_message())
        raise SystemExit(EXIT_BAD_INPUT) from None
    except typer.Abort:
        raise SystemExit(EXIT_INTERRUPTED) from None
    except OSError as exc:  # a storage fault no command caught: still one line, exit 2
        if _debug:
            raise
        _error(_storage_message(exc))
        raise SystemExit(EXIT_BAD_INPUT) from None
    except Exception as exc:  # a bug: one line and a log file with the traceback
        if _debug:
            raise
        _error(
            f"internal error: {_one_line(f'{type(exc).__name__}: {exc}')[:300]} ({_crash_log()})"
        )
        raise SystemExit(EXIT_INTERNAL) from None
    raise SystemExit(code if isinstance(code, int) else EXIT_DONE)


def _crash_log() -> str:
    """Write the current exception's traceback to a log file; where it is, in words."""
    text = (
        f"excavsim internal error, {time.strftime('%Y-%m-%d %H:%M:%S')}\n"
        f"command: {' '.join(sys.argv)}\n\n{traceback.format_exc()}"
    )
    folder = Path(tempfile.gettempdir()) / "excavsim-logs"
    path = folder / f"error-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.log"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        write_text_atomic(path, text, fsync=False)
    except OSError:
        sys.stderr.write(text)
        return "the traceback is above; please report it"
    return f"the traceback is in {path}; please report it, or rerun with excavsim --debug"


if __name__ == "__main__":  # pragma: no cover
    main()
