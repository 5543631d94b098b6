"""The chamber-pressure floor reported (issue 9, item 4): the share of the run each chamber sits at
p_min in the metrics, and one warning line per chamber above 5 % from `excavsim run` (the results
unchanged)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from excavsim import cli
from excavsim.analysis import metrics
from excavsim.analysis.scoring import (
    FLOOR_TOLERANCE,
    FLOOR_WARNING_PCT,
    floor_warnings,
    pressure_floor_metrics,
    run_metrics,
)
from excavsim.config.scenario import load_scenario
from excavsim.model.joints import JOINTS
from excavsim.sim.result import Result
from excavsim.sim.simulate import simulate

P_MIN = 1e5
# The stroke servos of the built-ins before commit 337a006 (docs/basis.md §9.6), no pressure feedback.
FORMER_SERVO = {
    "proportional_gain": [100.0, 160.0, 200.0],
    "integral_gain": [800.0, 2560.0, 3200.0],
    "feedforward_gain": [0.040, 0.0063, 0.0032],
    "pressure_feedback_gain": [0.0, 0.0, 0.0],
}


def _lumped_paper_levelling():
    """paper-levelling as it was before commit 337a006: the lumped cross-piston leak 3e-11
    m^3/(s Pa) on every joint and the former servo gains (with_value, so its source reloads)."""
    s = load_scenario("paper-levelling")
    for j in JOINTS:
        s = s.with_value(f"machine.{j}.leakage", 3e-11)
    for key, value in FORMER_SERVO.items():
        s = s.with_value(f"controller.servo.{key}", value)
    return s


def test_fraction_at_floor_is_a_time_share_within_the_tolerance():
    t = np.linspace(0.0, 10.0, 1001)
    p = np.where((t >= 2.0) & (t < 3.0), P_MIN - 300.0, 50e5)  # 1 s just below the floor
    assert metrics.fraction_at_floor(t, p, P_MIN, FLOOR_TOLERANCE) == pytest.approx(0.1, abs=2e-3)
    # within the tolerance counts, above it does not
    assert (
        metrics.fraction_at_floor(
            t, np.full_like(t, P_MIN + 0.9 * FLOOR_TOLERANCE), P_MIN, FLOOR_TOLERANCE
        )
        == 1.0
    )
    assert (
        metrics.fraction_at_floor(
            t, np.full_like(t, P_MIN + 1.1 * FLOOR_TOLERANCE), P_MIN, FLOOR_TOLERANCE
        )
        == 0.0
    )


def _record(floored: dict[str, float]) -> Result:
    """A 10-s record whose chambers (``"arm_head"``: share [-]) sit at the floor from t = 0."""
    t = np.arange(2501) * 4e-3
    signals = {}
    for j in JOINTS:
        for c in ("head", "rod"):
            share = floored.get(f"{j}_{c}", 0.0)
            signals[f"p_{c}_{j}"] = np.where(t < share * t[-1], P_MIN, 80e5)
    return Result(
        t=t, signals=signals, units={n: "Pa" for n in signals}, meta={"minimum_pressure": P_MIN}
    )


def test_the_metrics_give_each_chamber_its_share_and_warn_above_five_percent():
    r = _record({"arm_head": 0.2, "bucket_rod": 0.04})
    m = pressure_floor_metrics(r)
    assert m["pressure_floor_bar"] == 1.0 and m["pressure_floor_tolerance_bar"] == 0.1
    pct = m["pressure_floor_pct"]
    assert set(pct) == set(JOINTS) and all(set(v) == {"head", "rod"} for v in pct.values())
    assert pct["arm"]["head"] == pytest.approx(20.0, abs=0.1)
    assert pct["bucket"]["rod"] == pytest.approx(4.0, abs=0.1)
    assert pct["boom"]["head"] == pct["boom"]["rod"] == pct["arm"]["rod"] == 0.0
    (line,) = floor_warnings(m)  # 4 % is below the 5 % of the issue
    assert FLOOR_WARNING_PCT == 5.0
    assert line.startswith("arm cylinder head chamber at the pressure floor (1 bar) for 20.0 %")


def test_a_record_without_its_floor_has_no_floor_metrics():
    r = _record({})
    assert pressure_floor_metrics(Result(t=r.t, signals=r.signals, units=r.units)) == {}
    assert floor_warnings({}) == []


def test_a_simulation_reports_its_floor():
    """paper-levelling with the lumped leak 3e-11 and the former gains: the arm's head chamber,
    drained through the piston, sits at the floor while the arm retracts under its over-running
    load (t = 6.8-7.9 s and about 9.6 s), 10.0 % of the run; no other chamber does. The built-in
    (sealed piston 1e-13, designed servos) has no chamber at the floor."""
    builtin = simulate(load_scenario("paper-levelling")).metrics()["pressure_floor_pct"]
    assert all(builtin[j][c] == 0.0 for j in JOINTS for c in ("head", "rod"))
    result = simulate(_lumped_paper_levelling())
    m = result.metrics()
    assert m == run_metrics(result)
    pct = m["pressure_floor_pct"]
    assert 5.0 < pct["arm"]["head"] < 15.0
    assert all(
        pct[j][c] == 0.0 for j in JOINTS for c in ("head", "rod") if (j, c) != ("arm", "head")
    )
    floored = result["p_head_arm"] <= P_MIN + FLOOR_TOLERANCE
    assert np.min(result["p_head_arm"]) > P_MIN - FLOOR_TOLERANCE  # at or just below p_min
    assert np.all(np.diff(np.flatnonzero(floored))[:10] == 1)  # contiguous: it sits there


def test_run_prints_one_warning_line_per_floored_chamber(capsys, tmp_path):
    """`excavsim run` of paper-levelling with the lumped leak and the former gains (a file written
    from the scenario's source): one warning line, the arm's head chamber."""
    scenario_file = tmp_path / "lumped-paper-levelling.toml"
    scenario_file.write_text(_lumped_paper_levelling().source, encoding="utf-8")
    with pytest.raises(SystemExit) as exc:
        cli.main(["run", str(scenario_file), "--no-figure", "-o", str(tmp_path / "out")])
    assert exc.value.code == 0
    err = capsys.readouterr().err
    warned = [line for line in err.splitlines() if line.startswith("excavsim: warning: ")]
    floor = [line for line in warned if "at the pressure floor" in line]
    assert len(floor) == 1 and "arm cylinder head chamber at the pressure floor" in floor[0]
    written = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert written["pressure_floor_pct"]["arm"]["head"] > FLOOR_WARNING_PCT
    assert written["complete"] is True  # a warning, not a stop
