"""A scenario's scoring windows reach every consumer: Result.metrics(), run_metrics, sweeps,
`excavsim run` (metrics.json and its table) and the overview figure all use the same windows."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from matplotlib.colors import to_rgba

from excavsim import cli
from excavsim.analysis.scoring import (
    FULL_WINDOWS,
    Windows,
    default_windows,
    run_metrics,
    windows_for,
    windows_of,
)
from excavsim.config.scenario import builtin_source, load_scenario
from excavsim.sim.backend import Backend
from excavsim.sim.simulate import simulate
from excavsim.study.batch import sweep
from excavsim.viz import plots

# A 3-s levelling run (the path ends at 2.5 s) and windows of its own, unlike the defaults
# tracking [1, 2.5] s, force [2, 3] s, after the motion [2.5, 3] s.
CUSTOM = Windows(tracking=(0.75, 2.25), force=(1.25, 2.75), after_motion=(2.25, 2.9))


def _short():
    s = load_scenario("paper-levelling")
    return s.with_value("path.end_time", 2.5).with_value("timing.duration", 3.0)


@pytest.fixture(scope="module")
def plain():
    return _short()


@pytest.fixture(scope="module")
def custom(plain):
    return plain.replace(scoring=CUSTOM)


@pytest.fixture(scope="module")
def custom_result(custom):
    return simulate(custom, backend=Backend.COMPILED)


def _shaded_spans(ax) -> list[tuple[float, float]]:
    """The x extents [s] of the grey window shadings on ``ax`` (data coordinates)."""
    grey = to_rgba("0.88")
    spans = []
    for patch in ax.patches:
        if patch.get_facecolor() != grey:
            continue
        xs = patch.get_patch_transform().transform(patch.get_path().vertices)[:, 0]
        spans.append((float(xs.min()), float(xs.max())))
    return spans


def test_the_rule_is_the_paper_windows_for_the_paper_task():
    assert default_windows(0.5, 8.5, 10.0) == FULL_WINDOWS
    assert default_windows(0.5, 8.5, 6.0) == Windows((1.0, 6.0), (2.0, 6.0), (6.0, 6.0))


def test_a_run_carries_its_scenarios_windows(plain, custom, custom_result):
    assert windows_for(plain) == Windows((1.0, 2.5), (2.0, 3.0), (2.5, 3.0))
    assert windows_for(custom) == CUSTOM
    assert windows_of(custom_result) == CUSTOM
    assert custom_result.meta["windows"] == dataclasses.asdict(CUSTOM)
    step = simulate(load_scenario("step-arm"), backend=Backend.COMPILED)
    assert windows_for(load_scenario("step-arm")) is None and step.meta["windows"] is None
    assert windows_of(step) == FULL_WINDOWS  # nothing to score on; the fallback is harmless


def test_result_metrics_score_on_the_scenarios_windows(plain, custom_result):
    m = custom_result.metrics()
    assert m == run_metrics(custom_result) == run_metrics(custom_result, CUSTOM)
    assert m["tracking_window_s"] == list(CUSTOM.tracking)
    assert m["force"]["model"]["scoring"]["window_s"] == list(CUSTOM.force)
    assert m["force"]["machine"]["after_motion"]["window_s"] == list(CUSTOM.after_motion)
    # the same run scored on the default windows differs: the windows matter
    default = run_metrics(custom_result, windows_for(plain))
    assert default["tracking_window_s"] == [1.0, 2.5]
    assert default["contour_error_rms_mm"] != m["contour_error_rms_mm"]
    # and the run of the scenario without [scoring] is scored on the defaults
    assert simulate(plain, backend=Backend.COMPILED).metrics() == default


def test_a_sweep_scores_on_the_scenarios_windows(custom, custom_result):
    table = sweep(custom, vary=["controller.contour.enabled=true"], workers=1)
    (row,) = table.to_pylist()
    m = custom_result.metrics()
    assert row["tracking_window_s[0]"] == CUSTOM.tracking[0]
    assert row["contour_error_rms_mm"] == m["contour_error_rms_mm"]
    assert row["force.model.scoring.window_s[1]"] == CUSTOM.force[1]


def test_a_sweep_varies_a_window_the_file_leaves_to_the_rule(plain):
    table = sweep(plain, vary=["scoring.force[0]=1.5,2"], workers=1)
    rows = table.to_pylist()
    assert [r["scoring.force[0]"] for r in rows] == [1.5, 2.0]
    assert table.schema.field("scoring.force[0]").metadata[b"unit"] == b"s"
    assert [r["force.model.scoring.window_s[0]"] for r in rows] == [1.5, 2.0]
    ends = [r["force.model.scoring.window_s[1]"] for r in rows]  # the rule's 3 s, clipped to
    assert ends[0] == ends[1] == pytest.approx(3.0, abs=0.005)  # the record's last tick
    assert [r["tracking_window_s[0]"] for r in rows] == [1.0, 1.0]  # not varied: the rule


def test_run_writes_and_draws_the_scenarios_windows(capsys, tmp_path, monkeypatch, custom_result):
    """metrics.json, the printed table and overview.png of `excavsim run` agree with
    Result.metrics() on a scenario file with its own [scoring] windows."""
    text = builtin_source("paper-levelling")
    text = text.replace("value = 8.5, unit", "value = 2.5, unit").replace(
        'duration = { value = 10, unit = "s"', 'duration = { value = 3, unit = "s"'
    )
    text += (
        "\n[scoring]\n"
        'tracking = { value = [750, 2250], unit = "ms" }\n'
        'force = { value = [1.25, 2.75], unit = "s" }\n'
        'after_motion = { value = [2.25, 2.9], unit = "s" }\n'
    )
    path = tmp_path / "custom.toml"
    path.write_text(text)
    assert load_scenario(path).scoring == CUSTOM
    figures = []
    real_writer = plots.writer

    def writer(fig, where, **kw):
        figures.append(fig)
        return real_writer(fig, where, **kw)

    monkeypatch.setattr(plots, "writer", writer)
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        cli.main(["run", str(path), "--out", str(out)])
    printed = capsys.readouterr()
    assert exc.value.code == 0, printed.err
    m = json.loads((out / "metrics.json").read_text())
    assert m["windows_s"] == {k: list(v) for k, v in dataclasses.asdict(CUSTOM).items()}
    expected = custom_result.metrics()
    assert m["tracking_window_s"] == expected["tracking_window_s"] == list(CUSTOM.tracking)
    assert m["contour_error_rms_mm"] == pytest.approx(expected["contour_error_rms_mm"], rel=1e-12)
    force = m["force"]["model"]["scoring"]
    assert force["window_s"] == list(CUSTOM.force)
    assert force["rms_error_N"] == pytest.approx(
        expected["force"]["model"]["scoring"]["rms_error_N"], rel=1e-12
    )
    assert "RMS contour error [0.75, 2.25] s" in printed.out
    assert "[1.25, 2.75] s" in printed.out  # the judged force error's row
    (fig,) = figures
    contour, force_axes = fig.axes[1], fig.axes[2]
    assert _shaded_spans(contour) == [CUSTOM.tracking]
    assert contour.get_title().startswith("RMS on [0.75, 2.25] s:")
    assert _shaded_spans(force_axes) == [CUSTOM.force]


def test_run_of_a_stroke_step_writes_no_windows(capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        cli.main(["run", "step-arm", "--no-figure", "--out", str(tmp_path)])
    assert exc.value.code == 0, capsys.readouterr().err
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["windows_s"] is None and m["joint"] == "arm"


def test_run_set_changes_a_window(capsys, tmp_path):
    args = ["run", "paper-levelling", "--no-figure", "--out", str(tmp_path)]
    args += ["--set", "scoring.force=3,7", "--set", "scoring.tracking[0]=1.5"]
    with pytest.raises(SystemExit) as exc:
        cli.main(args)
    assert exc.value.code == 0, capsys.readouterr().err
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["windows_s"] == {"tracking": [1.5, 8.5], "force": [3, 7], "after_motion": [8.5, 10]}
    assert m["force"]["model"]["scoring"]["window_s"] == [3.0, 7.0]
    assert m["tracking_window_s"] == [1.5, 8.5]  # the other end is the rule's: the path's end


def test_the_force_error_names_its_dominant_frequency():
    """A 2.5-Hz ripple on a force error is reported at 2.5 Hz (to the spectrum's resolution)."""
    from excavsim.analysis.scoring import _force_block

    t = np.arange(0.0, 10.0, 0.004)
    desired = np.tile([-5.0, -10.0], (t.size, 1))
    force = desired + np.column_stack(
        [0.3 + 2.0 * np.sin(2 * np.pi * 2.5 * t), 0.5 * np.sin(2 * np.pi * 0.7 * t)]
    )
    block = _force_block(t, force, desired, (2.0, 8.0))
    assert block["dominant_frequency_Hz"] == pytest.approx([2.5, 0.7], abs=1 / 6.0)
