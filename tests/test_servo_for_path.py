"""The stroke servos designed at set-up for the run's own path (sim.servo_for_path) and the
cache that keeps the designs (files.design_cache)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import excavsim
from cli_run import invoke
from excavsim.analysis import servo_design as sd
from excavsim.analysis.scoring import machine_force_error_percent
from excavsim.config.scenario import ScenarioError, ServoDesignMode
from excavsim.files import design_cache
from excavsim.sim import servo_for_path
from excavsim.study.variation import with_settings

DESIGNED = [
    "realistic-levelling",
    "paper-levelling-wellposed",
    "hydraulic-levelling",
    "fixed-ground-levelling",
    "realistic-levelling-mini-5t",
    "realistic-levelling-medium-20t",
]
OUTWARD = ["path.points[0]=4.5,-0.5", "path.points[1]=6.5,-0.5"]
GAINS = ("proportional_gain", "integral_gain", "feedforward_gain")
PRESSURE = ("pressure_feedback_gain", "pressure_feedback_cutoff")


def _servo(scenario) -> dict:
    sv = scenario.controller.servo
    return {k: np.asarray(getattr(sv, k), dtype=float) for k in GAINS + PRESSURE}


@pytest.mark.parametrize("name", DESIGNED)
def test_a_builtin_on_its_own_path_runs_its_file(name):
    """Each built-in that asks for the design holds the design of its own path in its file: the
    set-up design returns the scenario itself (so these runs are the file's, bit for bit)."""
    sc = excavsim.load_scenario(name)
    assert sc.controller.servo.design is ServoDesignMode.PI_AND_PRESSURE_FEEDBACK
    assert servo_for_path.designed(sc) is sc


def test_another_path_gets_the_design_of_tune_and_tracks_the_force():
    """On a line away from the machine the built-in gains let the tip lag (x RMS ~50 % of F_d);
    designed at set-up, the run has the gains `excavsim tune --pressure-feedback` gives there
    and the machine's force is inside 10 % / 20 % of |F_d|."""
    sc = with_settings(excavsim.load_scenario("realistic-levelling"), OUTWARD)
    run = servo_for_path.designed(sc)
    want = sd.tuned_scenario(
        sc, sd.design_servo(sc, n_poses=servo_for_path.DESIGN_POSES, pressure_feedback=True)
    )
    for key, value in _servo(want).items():
        np.testing.assert_array_equal(_servo(run)[key], value, err_msg=key)
    assert not np.array_equal(_servo(run)["integral_gain"], _servo(sc)["integral_gain"])
    result = excavsim.simulate(sc)
    assert result.ok
    for key, value in _servo(want).items():
        np.testing.assert_array_equal(np.asarray(result.meta["servo"][key]), value, err_msg=key)
    error = machine_force_error_percent(result, sc.scoring.force)
    for axis in "xy":
        mean, rms = error[axis]
        assert abs(mean) <= 10.0 and rms <= 20.0, (axis, mean, rms)
    # the file's gains on the same line: the tip lags, the force fails (the reason for the design)
    fixed = excavsim.simulate(sc.with_value("controller.servo.design", "none"))
    assert machine_force_error_percent(fixed, sc.scoring.force)["x"][1] > 30.0


def test_design_pi_keeps_the_pressure_feedback():
    sc = with_settings(
        excavsim.load_scenario("realistic-levelling"), [*OUTWARD, "controller.servo.design=pi"]
    )
    run = servo_for_path.designed(sc)
    for key in PRESSURE:
        np.testing.assert_array_equal(_servo(run)[key], _servo(sc)[key])
    assert not np.array_equal(_servo(run)["integral_gain"], _servo(sc)["integral_gain"])


def test_the_key_follows_what_the_design_reads():
    sc = excavsim.load_scenario("realistic-levelling")
    key = servo_for_path.design_key(sc)
    same = [
        "environment.stiffness_x.offset=+50%",
        "environment.offset=0.004,0",
        "force.desired=-50%",
        "timing.duration=11",
    ]
    for change in same:  # the ground, F_d and the run's length do not enter the design
        assert servo_for_path.design_key(with_settings(sc, [change])) == key, change
    other = [
        OUTWARD[0],
        "machine.arm.mass=+10%",
        "controller.servo.integral_gain=400,367,2570",
        "controller.servo.design=pi",
        "path.orientation=+5%",
    ]
    for change in other:
        assert servo_for_path.design_key(with_settings(sc, [change])) != key, change


def test_a_design_is_kept_in_memory_and_on_disk(monkeypatch, tmp_path):
    """Designed once: the same inputs find it (in memory, then on disk after the memory is
    cleared) with the same bits; a file that is not the design it should be is designed again."""
    monkeypatch.setenv("EXCAVSIM_CACHE_DIR", str(tmp_path))
    design_cache.clear_memory()
    calls = []
    real = servo_for_path._design

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(servo_for_path, "_design", counted)
    sc = with_settings(excavsim.load_scenario("paper-levelling-wellposed"), OUTWARD)
    first = _servo(servo_for_path.designed(sc))
    assert len(calls) == 1
    files = list((tmp_path / "designs").glob("servo-*.json"))
    assert len(files) == 1
    assert json.loads(files[0].read_text())["key"] == servo_for_path.design_key(sc)
    again = _servo(servo_for_path.designed(sc))
    design_cache.clear_memory()
    from_disk = _servo(servo_for_path.designed(sc))
    assert len(calls) == 1
    for key in first:
        assert first[key].tobytes() == again[key].tobytes() == from_disk[key].tobytes()
    files[0].write_text('{"key": "x", "design": ', encoding="utf-8")  # cut short
    design_cache.clear_memory()
    servo_for_path.designed(sc)
    assert len(calls) == 2
    assert json.loads(files[0].read_text())["key"] == servo_for_path.design_key(sc)
    design_cache.clear_memory()


def test_an_unwritable_cache_keeps_the_design_in_memory(monkeypatch, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("EXCAVSIM_CACHE_DIR", str(blocker))
    design_cache.clear_memory()
    sc = with_settings(excavsim.load_scenario("realistic-levelling"), OUTWARD)
    assert servo_for_path.designed(sc) is not sc
    design_cache.clear_memory()


def test_a_failed_design_warns_and_keeps_the_file_gains(monkeypatch):
    monkeypatch.setattr(servo_for_path, "DESIGN_PHASE_MARGIN_DEG", 89.0)
    sc = excavsim.load_scenario("step-arm").with_value("controller.servo.design", "pi")
    with pytest.warns(
        UserWarning, match="servo design for the run.s path: boom, arm, bucket: no single K_p"
    ):
        run = servo_for_path.designed(sc)
    assert _servo(run)["proportional_gain"][1] == _servo(sc)["proportional_gain"][1]


def test_design_none_is_the_file():
    sc = with_settings(excavsim.load_scenario("paper-levelling"), OUTWARD)
    assert sc.controller.servo.design is ServoDesignMode.NONE
    assert servo_for_path.designed(sc) is sc


def test_a_bad_design_value_is_one_line():
    with pytest.raises(ScenarioError, match="controller.servo.design") as exc:
        with_settings(
            excavsim.load_scenario("realistic-levelling"), ["controller.servo.design=auto"]
        )
    assert "\n" not in str(exc.value) and "pi-and-pressure-feedback" in str(exc.value)


def test_run_says_which_gains_were_designed(capsys, tmp_path):
    args = ["run", "realistic-levelling", "-o", str(tmp_path / "o"), "--no-figure", "--no-report"]
    code, _, err = invoke(capsys, *args, *(f"--set={s}" for s in OUTWARD))
    assert code == 0
    assert "note: the stroke servos are designed for this run's path" in err and "K_i 616" in err
    metrics = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert metrics["servo"]["design"] == "pi-and-pressure-feedback"
    assert metrics["servo"]["integral_gain"][0] == 616.0
    code, _, err = invoke(
        capsys,
        "run",
        "realistic-levelling",
        "-o",
        str(tmp_path / "p"),
        "--no-figure",
        "--no-report",
    )
    assert code == 0 and "note:" not in err


@pytest.mark.parametrize(
    "change",
    [
        lambda sc: with_settings(sc, ["controller.servo.proportional_gain=+10%"]),
        lambda sc: with_settings(sc, ["controller.servo.integral_gain[1]=400"]),
        lambda sc: sc.with_value("controller.servo.feedforward_gain", [0.1, 0.05, 0.01]),
        lambda sc: sc.replace(controller__servo__pressure_feedback_cutoff=30.0),
    ],
)
def test_a_servo_value_you_set_is_the_value_run(change):
    """Setting a value the design would write (--set, a sweep's KEY, with_value, replace) turns
    the design off with it: the run has the value set, not a design over it."""
    sc = change(excavsim.load_scenario("realistic-levelling"))
    assert sc.controller.servo.design is ServoDesignMode.NONE
    assert servo_for_path.designed(sc) is sc


def test_a_servo_value_with_the_design_given_keeps_the_design():
    sc = with_settings(
        excavsim.load_scenario("realistic-levelling"),
        ["controller.servo.proportional_gain=+10%", "controller.servo.design=pi"],
    )
    assert sc.controller.servo.design is ServoDesignMode.PI


def test_a_sweep_over_a_servo_gain_runs_its_values():
    from excavsim.study.variation import make_plan, parse_grid

    plan = make_plan(
        excavsim.load_scenario("realistic-levelling"),
        vary=[parse_grid("controller.servo.proportional_gain[0]=100,120", "--vary")],
    )
    gains = [plan.variant(i).controller.servo for i in range(2)]
    assert [g.proportional_gain[0] for g in gains] == [100.0, 120.0]
    assert all(g.design is ServoDesignMode.NONE for g in gains)


def test_a_studys_variants_run_the_files_gains_unless_the_design_is_an_axis():
    """A sweep (or sensitivity study, or randomised environment) measures the scenario's
    controller as given: its variants have design "none", even on another path; with the design
    as an axis of its own they keep it."""
    from excavsim.study.variation import make_plan, parse_grid

    base = excavsim.load_scenario("realistic-levelling")
    plan = make_plan(base, vary=[parse_grid("path.points[0][1]=-0.5", "--vary")])
    assert plan.variant(0).controller.servo.design is ServoDesignMode.NONE
    plan = make_plan(
        base,
        vary=[
            parse_grid("path.points[1][1]=-0.5", "--vary"),
            parse_grid("controller.servo.design=pi-and-pressure-feedback", "--vary"),
        ],
    )
    assert plan.variant(0).controller.servo.design is ServoDesignMode.PI_AND_PRESSURE_FEEDBACK
    # one run's --set is designed for
    assert with_settings(base, OUTWARD).controller.servo.design is not ServoDesignMode.NONE


def test_a_sweep_designs_for_its_variants_when_its_set_asks(capsys, tmp_path):
    """`excavsim sweep ... --set controller.servo.design=...` keeps the design for every variant
    (the outward line then passes); without it the variants run the file's gains."""
    import pyarrow.parquet as pq

    common = [
        "sweep",
        "realistic-levelling",
        "--vary",
        "path.points[1][0]=6.5",
        *(f"--set={s}" for s in OUTWARD[:1]),
        "--workers",
        "1",
        "--no-report",
    ]
    rows = {}
    for label, extra in (("file", []), ("designed", ["--set=controller.servo.design=pi"])):
        out = tmp_path / label / "t.parquet"
        code, _, err = invoke(capsys, *common, *extra, "--out", str(out))
        assert code in (0, None), err
        rows[label] = pq.read_table(out).to_pylist()[0]
    key = "force.machine.scoring.rms_error_N[0]"
    assert rows["designed"][key] < 0.5 * rows["file"][key], (
        rows["designed"][key],
        rows["file"][key],
    )


def test_margins_report_the_servos_a_run_uses(capsys, tmp_path):
    """`excavsim margins` of a file that designs its servos, on another line: the designed gains
    (the arm's K_i 716.1 on the outward line), not the file's 367."""
    sc = with_settings(excavsim.load_scenario("realistic-levelling"), OUTWARD)
    path = tmp_path / "away.toml"
    path.write_text(sc.source, encoding="utf-8")
    code, out, err = invoke(capsys, "margins", str(path), "-o", str(tmp_path / "m"), "--poses", "5")
    assert code in (0, None), err
    assert "716.1" in out and "367" not in out
