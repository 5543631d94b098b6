"""The paper's figures on small hand-built Results: the right artists, labels, units and files."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from excavsim.analysis import metrics, scoring
from excavsim.model.valid_range import Stop, StopCause
from excavsim.sim.result import Result
from excavsim.viz import plots

DT = 0.01
JOINTS = ("boom", "arm", "bucket")


def levelling(arch="paper", lag=0.2, force_scale=1.0, name="paper-levelling", t_end=10.0, blow=0):
    """A levelling record: the tip lags a line by ``lag`` s, pressed (-5, -10) mm into it.

    ``blow`` > 0 adds a large excursion after t = 9 s (as when k_ey reaches 0).
    """
    t = np.arange(0.0, t_end, DT)
    p0, p1 = np.array([6.0, 1.5]), np.array([4.5, 0.0])

    def path(tt):
        s = np.clip((tt - 0.5) / 8.0, 0.0, 1.0)
        s = s**3 * (10 - 15 * s + 6 * s**2)
        return p0 + s[:, None] * (p1 - p0)

    ref = path(t)
    tip = path(t - lag) + np.array([-0.005, -0.010])
    tip[:, 1] -= blow * np.clip(t - 9.0, 0.0, None)
    normal = np.array([1.0, -1.0]) / math.sqrt(2.0)
    s = {
        "ref_x": ref[:, 0],
        "ref_y": ref[:, 1],
        "tip_x": tip[:, 0],
        "tip_y": tip[:, 1],
        "contour_error": (p0 - tip) @ normal,
        "servo_contour_error": np.full(t.size, 1e-3),
    }
    fd = np.array([-5.0, -10.0]) * force_scale
    for i, a in enumerate("xy"):
        s[f"desired_force_{a}"] = np.full(t.size, fd[i])
        s[f"force_{a}"] = fd[i] * (1.0 - np.exp(-t)) + 0.1 * force_scale * np.sin(3 * t)
        model = fd[i] * (1.0 - np.exp(-3.0 * t))
        s[f"model_force_{a}"] = model if arch == "paper" else np.full(t.size, np.nan)
    for j in JOINTS:
        s[f"stroke_{j}"] = np.full(t.size, 0.5)
        s[f"stroke_ref_{j}"] = np.full(t.size, 0.5)
    units = {k: "N" if "force" in k else "m" for k in s}
    return Result(t=t, signals=s, units=units, meta={"scenario": name, "architecture": arch})


def step(joint="arm", tau=0.1, t_end=3.0, size=0.02, stop_at=None):
    """A first-order stroke response of ``joint`` to a ``size`` step at 0.5 s."""
    t = np.arange(0.0, t_end, DT)
    x0 = 0.4
    after = np.clip(t - 0.5, 0.0, None)
    y = x0 + size * (1.0 - np.exp(-after / tau)) * (t >= 0.5)
    s = {}
    for j in JOINTS:
        s[f"stroke_ref_{j}"] = (
            np.where(t >= 0.5, x0 + size, x0) if j == joint else np.full(t.size, x0)
        )
        s[f"stroke_{j}"] = y if j == joint else np.full(t.size, x0)
    stop = None
    if stop_at is not None:
        keep = t < stop_at
        t = t[keep]
        s = {k: v[keep] for k, v in s.items()}
        stop = Stop(stop_at, StopCause.RELIEF, "arm cylinder rod chamber")
    return Result(
        t=t,
        signals=s,
        units={k: "m" for k in s},
        stop=stop,
        meta={"scenario": f"step-{joint}", "architecture": "hydraulic"},
    )


def legend_texts(ax):
    legend = ax.get_legend()
    assert legend is not None, "every figure has a legend"
    return [t.get_text() for t in legend.get_texts()]


def has_units(label: str) -> bool:
    return "[" in label and "]" in label


@pytest.mark.parametrize(("fig", "axis"), [(plots.fig05, "y"), (plots.fig06, "x")])
def test_force_figure_in_paper_architecture_shows_model_and_machine_force(fig, axis):
    f = fig(levelling("paper"))
    (ax,) = f.axes
    texts = legend_texts(ax)
    assert any("reference model (judged)" in t for t in texts)
    assert any("machine" in t for t in texts)
    assert any("desired" in t for t in texts)
    assert any("scoring window [2, 8] s" in t for t in texts)
    assert len(ax.get_lines()) == 3  # model, machine, F_d
    assert ax.get_ylabel() == f"force $F_{axis}$ [N]"
    assert has_units(ax.get_xlabel())
    assert ("Fig. 5" if axis == "y" else "Fig. 6") in ax.get_title()
    assert "paper architecture" in ax.get_title()


def test_force_figure_labels_carry_the_window_error():
    r = levelling("paper")
    (ax,) = plots.fig05(r).axes
    stats = metrics.force_error_stats(r.t, r["model_force_y"], r["desired_force_y"], (2.0, 8.0))
    model_label = next(t for t in legend_texts(ax) if "reference model" in t)
    assert f"mean err {float(stats.mean):.3g} N" in model_label
    assert f"RMS {float(stats.rms):.3g} N" in model_label


def test_force_figure_in_hydraulic_architecture_shows_the_machine_force_only():
    (ax,) = plots.fig05(levelling("hydraulic", name="hydraulic-levelling")).axes
    texts = legend_texts(ax)
    assert not any("reference model" in t for t in texts)
    assert any("machine" in t for t in texts)
    assert len(ax.get_lines()) == 2


def test_large_forces_are_drawn_in_kilonewton():
    r = levelling("paper", force_scale=200.0, name="realistic-levelling")
    (ax,) = plots.fig06(r).axes
    assert ax.get_ylabel() == "force $F_x$ [kN]"
    desired_line = next(line for line in ax.get_lines() if "desired" in line.get_label())
    np.testing.assert_allclose(desired_line.get_ydata(), -1.0)  # -1000 N drawn as -1 kN


@pytest.mark.parametrize(("fig", "axis"), [(plots.fig07, "y"), (plots.fig08, "x")])
def test_position_figures_compare_with_and_without_compensation(fig, axis):
    with_c, without = levelling(lag=0.05), levelling(lag=0.2)
    f = fig(with_c, without)
    top, bottom = f.axes
    assert top.get_ylabel() == f"tip {axis} [m]"
    assert bottom.get_ylabel() == f"tracking error $e_{axis} = X_r - X$ [mm]"
    assert has_units(bottom.get_xlabel())
    top_texts = legend_texts(top)
    assert "reference $X_r$" in top_texts
    assert any("with contour compensation" in t for t in top_texts)
    assert any("without contour compensation" in t for t in top_texts)
    # the error panel is in mm and its labels carry the RMS on the window
    e = with_c[f"ref_{axis}"] - with_c[f"tip_{axis}"]
    rms_mm = float(metrics.rms(with_c.t, e, (1.0, 8.5))) * 1e3
    assert any(f"(RMS {rms_mm:.2f} mm)" in t for t in legend_texts(bottom))
    np.testing.assert_allclose(bottom.get_lines()[0].get_ydata(), e * 1e3)


def test_running_rms_figures():
    with_c, without = levelling(lag=0.05), levelling(lag=0.2)
    for fig, quantity in ((plots.fig09, "contour error"), (plots.fig10, "tracking error")):
        (ax,) = fig(with_c, without, labels=("with", "without")).axes
        assert quantity in ax.get_ylabel() and ax.get_ylabel().endswith("[mm]")
        texts = legend_texts(ax)
        assert any(t.startswith("with (RMS on window") for t in texts)
        assert any(t.startswith("without (RMS on window") for t in texts)
        lines = ax.get_lines()
        assert len(lines) == 2
        # the larger lag gives the larger running RMS at the end
        assert lines[1].get_ydata()[-1] > lines[0].get_ydata()[-1]
    # fig09's curve is the running RMS of contour_error, in mm
    (ax,) = plots.fig09(with_c, without).axes
    expected = metrics.running_rms(with_c.t, with_c["contour_error"]) * 1e3
    np.testing.assert_allclose(ax.get_lines()[0].get_ydata(), expected)


def test_a_blow_up_after_the_window_does_not_squash_the_window():
    blown = levelling(lag=0.05, blow=2.0)  # 2 m/s dive after t = 9 s
    _, bottom = plots.fig07(blown, levelling(lag=0.2)).axes
    lo, hi = bottom.get_ylim()
    assert hi - lo < 200.0  # mm: fitted to the window, not to the 2 m dive
    assert any("fitted to the scoring window" in t.get_text() for t in bottom.texts)
    _, bottom = plots.fig07(levelling(lag=0.05), levelling(lag=0.2)).axes
    assert not bottom.texts  # nothing to clip, nothing announced


@pytest.mark.parametrize(("fig", "joint"), [(plots.fig11, "arm"), (plots.fig12, "boom")])
def test_stroke_step_figures(fig, joint):
    npi, pi = step(joint, tau=0.1), step(joint, tau=0.4)
    (ax,) = fig(npi, pi).axes
    assert joint in ax.get_ylabel().lower() and ax.get_ylabel().endswith("[mm]")
    assert has_units(ax.get_xlabel())
    texts = legend_texts(ax)
    assert "reference $x_{pd}$" in texts
    assert any("2 % band" in t for t in texts)
    m = metrics.step_response_metrics(npi.t, npi[f"stroke_{joint}"], 0.4, 0.42, 0.5)
    npi_label = next(t for t in texts if t.startswith("nonlinear PI"))
    assert f"2 % settling {m.settling_time_2pct:.2f} s" in npi_label
    assert any(t.startswith("linear PI") for t in texts)
    reference = next(line for line in ax.get_lines() if line.get_label() == "reference $x_{pd}$")
    assert max(reference.get_ydata()) == pytest.approx(20.0)  # the step, in mm from the start


def test_stroke_step_of_reads_the_step():
    s = scoring.stroke_step_of(step("arm"), "arm")
    assert s.time == pytest.approx(0.5)
    assert (s.initial, s.final) == pytest.approx((0.4, 0.42))
    with pytest.raises(ValueError, match="no step"):
        scoring.stroke_step_of(step("arm"), "boom")


def test_a_stopped_run_is_marked():
    (ax,) = plots.fig11(step("arm", stop_at=1.0), step("arm", tau=0.4)).axes
    assert "run stopped" in legend_texts(ax)
    label = next(t for t in legend_texts(ax) if t.startswith("nonlinear PI"))
    assert "n/a" in label  # never settled before the stop


def test_save_writes_a_png_atomically(tmp_path):
    path = plots.save(plots.fig11(step("arm"), step("arm", tau=0.4)), tmp_path / "fig11.png")
    assert path == tmp_path / "fig11.png"
    data = path.read_bytes()
    assert len(data) > 10_000
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig11.png"]  # no temporary left


def test_save_leaves_nothing_when_writing_fails(tmp_path):
    fig = plots.fig11(step("arm"), step("arm", tau=0.4))
    with pytest.raises(ValueError):
        plots.save(fig, tmp_path / "fig11.notaformat")
    assert list(tmp_path.iterdir()) == []


def _overview_titles(fig):
    return [ax.get_title() for ax in fig.axes]


def test_overview_of_a_levelling_run():
    fig = plots.overview(levelling())
    axes = fig.axes
    assert len(axes) == 6
    path = axes[0]
    assert path.get_title() == "tip path" and path.get_aspect() == 1.0
    assert legend_texts(path)[:2] == ["reference X_r", "tip X"]
    assert axes[1].get_title().startswith("RMS on [1, 8.5] s:")
    # the record has no pressures or commands: those panels say so instead of drawing nothing
    texts = [t.get_text() for ax in axes for t in ax.texts]
    assert "no chamber pressure in this record" in texts
    assert "no valve command in this record" in texts
    for ax in axes:
        if ax.get_lines():
            assert has_units(ax.get_ylabel()), ax.get_title()
    force = axes[2]
    labels = legend_texts(force)
    assert "F_e,y reference model" in labels and "F_d,x" in labels


def _shaded_spans(ax) -> list[tuple[float, float]]:
    """The x extents [s] of the grey window shadings on ``ax`` (data coordinates)."""
    from matplotlib.colors import to_rgba

    spans = []
    for patch in ax.patches:
        if patch.get_facecolor() == to_rgba("0.88"):
            xs = patch.get_patch_transform().transform(patch.get_path().vertices)[:, 0]
            spans.append((float(xs.min()), float(xs.max())))
    return spans


def test_overview_shades_the_runs_own_windows():
    windows = scoring.Windows(tracking=(1.5, 7.0), force=(3.0, 6.5), after_motion=(7.0, 9.0))
    r = levelling()
    r = dataclasses.replace(r, meta={**r.meta, "windows": dataclasses.asdict(windows)})
    fig = plots.overview(r)
    contour, force = fig.axes[1], fig.axes[2]
    assert _shaded_spans(contour) == [windows.tracking]
    assert contour.get_title().startswith("RMS on [1.5, 7] s:")
    assert _shaded_spans(force) == [windows.force]
    # a window beyond the record is shaded where the record reaches
    late = dataclasses.replace(windows, tracking=(5.0, 12.0))
    r = dataclasses.replace(r, meta={**r.meta, "windows": dataclasses.asdict(late)})
    assert _shaded_spans(plots.overview(r).axes[1]) == [(5.0, float(r.t[-1]))]


def test_overview_of_a_result_without_windows_shades_the_papers():
    fig = plots.overview(levelling())  # built by hand: no meta["windows"]
    assert _shaded_spans(fig.axes[1]) == [plots.TRACKING_WINDOW] == [(1.0, 8.5)]
    assert _shaded_spans(fig.axes[2]) == [plots.FORCE_WINDOW] == [(2.0, 8.0)]


def test_overview_of_a_real_stroke_step_run():
    import excavsim

    result = excavsim.simulate(excavsim.load_scenario("step-arm"))
    fig = plots.overview(result)
    titles = _overview_titles(fig)
    assert titles == [
        "stepped stroke",
        "",
        "",
        "strokes",
        "chamber pressures",
        "valve commands",
    ]
    stepped = fig.axes[0]
    assert legend_texts(stepped) == ["arm reference", "arm"]
    # the stroke change ends at the 20-mm step
    arm = stepped.get_lines()[1].get_ydata()
    assert arm[-1] == pytest.approx(20.0, abs=0.5)
    assert "no contact force (free space) in this record" in [
        t.get_text() for t in fig.axes[2].texts
    ]
    assert len(fig.axes[4].get_lines()) == 6  # head and rod of three cylinders
    assert "complete" in fig._suptitle.get_text()


def test_overview_marks_a_stopped_run():
    fig = plots.overview(step(stop_at=1.5))
    assert "STOPPED" in fig._suptitle.get_text()
    assert any("run stopped" in legend_texts(ax) for ax in fig.axes if ax.get_legend())


def test_overview_names_a_user_controller():
    import excavsim

    class Hold:
        name = "hold-valves"

        def init(self, setup):
            return setup.u0

        def step(self, state, obs):
            return state, state

    scenario = excavsim.load_scenario("step-arm").with_value("timing.duration", 0.8)
    fig = plots.overview(excavsim.simulate(scenario, controller=Hold()))
    assert "(controller hold-valves)" in fig.get_suptitle()
