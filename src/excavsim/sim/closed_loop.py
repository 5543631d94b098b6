"""A run's setup and record: what the closed loop needs from a scenario, and its Result.

:func:`build` derives everything a run needs from a scenario once (the controller's parameters,
the task's references at every tick, the machine at rest at the path's first point with its
holding pressures, the contact block); :func:`assemble` turns the recorded states and tick
outputs into a :class:`~excavsim.sim.result.Result` of named signals with units. The loops that
run between the two are :mod:`excavsim.sim.compiled_loop` (all in numba) and
:mod:`excavsim.sim.simulator` (a controller in Python at every tick); ``excavsim.simulate``
(:mod:`excavsim.sim.simulate`) chooses.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from excavsim.analysis import force_loop
from excavsim.control import cascade, force_sensing, impedance, servo, tde
from excavsim.control.tick_outputs import OUTPUT_COLUMNS, TICK_OUTPUTS
from excavsim.model import dynamics, integration, kinematics, linkage, plant
from excavsim.model.environment import FixedGround
from excavsim.model.joints import JOINTS
from excavsim.model.valid_range import StopCause
from excavsim.sim.open_loop import substeps
from excavsim.sim.result import Result

if TYPE_CHECKING:  # the scenario module imports this one's users; a type only
    from excavsim.config.scenario import Scenario


@dataclass(frozen=True, eq=False)
class Setup:
    """Everything a run needs, derived from a scenario once (SI)."""

    scenario: Scenario
    params: cascade.CascadeParams
    t: np.ndarray  # (N,) tick times [s]
    n_sub: int
    ref_position: np.ndarray  # (N, 2) X_r
    ref_velocity: np.ndarray  # (N, 2)
    ref_acceleration: np.ndarray  # (N, 2)
    direction: np.ndarray  # (N, 2) (C_x, C_y) per tick
    env_position: np.ndarray  # (N, 2) X_e = X_r + offset
    env_velocity: np.ndarray  # (N, 2)
    stroke_ref: np.ndarray  # (N, 3) stroke references (stroke mode), else NaN
    orientation: float
    x0: np.ndarray  # (18,) initial plant state
    u0: np.ndarray  # (3,) holding command [V]
    contact_params: np.ndarray  # flat contact array of the compiled core
    sensor: force_sensing.ForceSensorParams  # the force the controller is given
    sensor_params: np.ndarray  # its block (force_sensing.FORCE_SENSOR)
    force_noise: np.ndarray  # (N, 2) the sensor's noise at every tick [N]
    integrator: np.ndarray  # how the plant advances over a period (model.integration.INTEGRATOR)


def build(scenario) -> Setup:
    """Derive the controller parameters, references and the initial state of a scenario.

    What cannot be known before this set-up (the start pose in reach, the pressures that hold it
    at rest, the time-delay estimate's model, the designed force loop, finite references) raises
    :class:`~excavsim.config.scenario.ScenarioError`, one line naming the scenario and the check.
    """
    from excavsim.config.scenario import ScenarioError

    try:
        setup = _build(scenario)
    except ScenarioError:
        raise
    except (ValueError, ArithmeticError) as exc:  # LinAlgError, UnreachableError are ValueErrors
        text = " ".join(str(exc).split()) or type(exc).__name__
        raise ScenarioError(f"scenario {scenario.name!r}: cannot set up the run: {text}") from None
    for name in ("ref_position", "ref_velocity", "ref_acceleration", "env_position"):
        if not np.all(np.isfinite(getattr(setup, name))):
            raise ScenarioError(
                f"scenario {scenario.name!r}: cannot set up the run: the path's {name} is not "
                "finite (path.points, path.start_time, path.end_time)"
            )
    return setup


def _build(scenario) -> Setup:
    from excavsim.config.scenario import PathKind, ServoDesignMode, ServoKind

    if scenario.controller.servo.design is not ServoDesignMode.NONE:
        from excavsim.sim.servo_for_path import designed

        scenario = designed(scenario)  # the servos of the run's own path (setup.scenario has them)
    m = scenario.machine
    timing = scenario.timing
    n_sub = substeps(timing.control_period, timing.plant_step)
    delta = timing.control_period
    n = int(math.floor(timing.duration / delta + 1e-9))
    t = np.arange(n) * delta
    ctrl = scenario.controller
    contact = scenario.contact()
    cartesian = scenario.path.kind is not PathKind.STROKE_STEP

    if cartesian:
        path = scenario.path_object()
        orientation = scenario.path.orientation
        ref_position = np.asarray(path.position(t), dtype=float).reshape(n, 2)
        ref_velocity = np.asarray(path.velocity(t), dtype=float).reshape(n, 2)
        ref_acceleration = np.asarray(path.acceleration(t), dtype=float).reshape(n, 2)
        tangent = np.asarray(path.tangent(t), dtype=float).reshape(n, 2)
        direction = np.column_stack([tangent[:, 1], tangent[:, 0]])  # C_x = t_y, C_y = t_x (Eq. 16)
        q0 = kinematics.inverse(m, ref_position[0, 0], ref_position[0, 1], orientation)
        stroke_ref = np.full((n, 3), np.nan)
    else:
        step_spec = scenario.stroke_step
        orientation = math.nan
        ref_position = ref_velocity = ref_acceleration = np.zeros((n, 2))
        direction = np.zeros((n, 2))
        q0 = np.asarray(step_spec.pose, dtype=float)
        stroke_ref = np.tile(linkage.stroke(m, q0), (n, 1))
        stroke_ref[t >= step_spec.time - 1e-12, step_spec.joint] += step_spec.size
    offset = np.asarray(scenario.environment.offset, dtype=float)
    env_position = ref_position + offset
    env_velocity = ref_velocity.copy()

    x0 = plant.holding_state(m, q0)
    u0 = plant.holding_command(m, x0)
    sv = ctrl.servo
    leak = np.full(3, math.inf) if sv.kind is ServoKind.PI else sv.leak_constant
    servo_params = servo.StrokeServoParams(
        sv.proportional_gain,
        sv.integral_gain,
        sv.feedforward_gain,
        leak,
        delta,
        m.max_command,
        pressure_feedback_gain=sv.pressure_feedback_gain,
        pressure_feedback_cutoff=sv.pressure_feedback_cutoff,
    )
    d_q0 = dynamics.mass_matrix(m, q0)
    model_tde = tde.TimeDelayParams(
        tde.scaled_diagonal_estimate(d_q0, ctrl.reference_model.inertia_estimate_scale), delta
    )
    ff = ctrl.tde_feedforward
    feedforward_static = ff.enabled and ff.load is cascade.FeedforwardLoad.STATIC
    feedforward_tde = (
        tde.TimeDelayParams(tde.scaled_diagonal_estimate(d_q0, ff.inertia_estimate_scale), delta)
        if ff.enabled and not feedforward_static
        else None
    )
    architecture = ctrl.architecture
    if cartesian and (architecture is cascade.Architecture.PAPER or feedforward_tde is not None):
        _check_tde(m, path, orientation, model_tde if feedforward_tde is None else feedforward_tde)
    params = cascade.CascadeParams(
        machine=m,
        architecture=architecture,
        period=delta,
        plant_step=timing.plant_step,
        impedance=impedance.ImpedanceParams(*force_loop.impedance_for_ground(scenario), delta),
        desired_force=np.asarray(scenario.desired_force, dtype=float),
        servo=servo_params,
        contour_weights=np.asarray(
            ctrl.contour.weights if ctrl.contour.enabled else (0.0, 0.0), dtype=float
        ),
        orientation_kp=ctrl.reference_model.orientation_kp,
        orientation_kd=ctrl.reference_model.orientation_kd,
        model_tde=model_tde,
        feedforward_tde=feedforward_tde,
        contact=contact,
        cartesian=cartesian,
        reference_timing=ctrl.reference_timing,
        force_loop_gain=_force_loop_gain(scenario, cartesian),
        feedforward_static=feedforward_static,
    )
    sensor = scenario.force_sensor
    return Setup(
        scenario=scenario,
        params=params,
        t=t,
        n_sub=n_sub,
        ref_position=ref_position,
        ref_velocity=ref_velocity,
        ref_acceleration=ref_acceleration,
        direction=direction,
        env_position=env_position,
        env_velocity=env_velocity,
        stroke_ref=stroke_ref,
        orientation=orientation,
        x0=x0,
        u0=u0,
        contact_params=plant.contact_params(contact),
        sensor=sensor,
        sensor_params=force_sensing.pack_sensor(sensor, delta),
        force_noise=sensor.noise_samples(n),
        integrator=integrator_block(m, timing, n_sub),
    )


def _servo_meta(servo) -> dict:
    """The stroke servos' gains a run used (SI) and whether they were designed for its path."""
    from excavsim.config.scenario import DESIGNED_SERVO_KEYS

    names = [key.rsplit(".", 1)[1] for key in DESIGNED_SERVO_KEYS]
    return {
        "design": servo.design.value,
        **{k: np.asarray(getattr(servo, k), dtype=float).tolist() for k in names},
    }


def integrator_block(machine, timing, n_sub: int) -> np.ndarray:
    """The integrator block of a scenario's ``[timing]`` (model.integration.pack_integrator)."""
    return integration.pack_integrator(
        timing.integrator.value,
        timing.control_period,
        timing.plant_step,
        n_sub,
        timing.rtol,
        integration.absolute_tolerances(
            timing.atol, machine.supply_pressure, machine.spool_natural_frequency
        ),
    )


def _force_loop_gain(scenario, cartesian: bool) -> np.ndarray:
    """k_F (2,) [1/s] of the outer force loop: the file's, or designed from the model
    (analysis.force_loop) when it gives none; zeros when the loop is off or does not apply (the
    hydraulic architecture closes its force loop through the machine already). A given gain that
    misses the margins on the scenario's loop is warned about."""
    fb = scenario.controller.force_feedback
    paper = scenario.controller.architecture is cascade.Architecture.PAPER
    if not (fb.enabled and paper and cartesian and scenario.environment.enabled):
        return np.zeros(2)
    if fb.integral_gain is None:
        from excavsim.config.scenario import ScenarioError

        try:
            gain, _ = force_loop.design_for(scenario)
        except ValueError as e:
            raise ScenarioError(
                f"scenario {scenario.name!r}: [controller.force_feedback]: {e}"
            ) from None
        return gain
    for problem in force_loop.check_for(scenario, fb.integral_gain):
        warnings.warn(f"scenario {scenario.name!r}: {problem}", stacklevel=3)
    return np.asarray(fb.integral_gain, dtype=float)


def _check_tde(machine, path, orientation, tde_params) -> None:
    """Warn (tde.check_tde_stability) when rho(I - D^-1 D~) >= 1 somewhere along the path."""
    samples = np.linspace(path.t0, path.t1, 41)
    points = np.asarray(path.position(samples), dtype=float).reshape(-1, 2)
    joint_path = kinematics.inverse_batch(machine, points, orientation)  # reachable: validated
    tde.check_tde_stability(machine, joint_path, tde_params.inertia_estimate)


def _step_meta(setup: Setup) -> dict:
    """A stroke step's joint, time [s] and size [m], for its metrics (a run that stops before
    the step, or a step at t = 0, shows no step in its record)."""
    step = setup.scenario.stroke_step
    if setup.params.cartesian or step is None:
        return {}
    joint = JOINTS[step.joint]
    return {"stroke_step": {"joint": joint, "time": float(step.time), "size": float(step.size)}}


def unreachable_detail(machine, commands) -> str | None:
    """Words for a stop of the built-in controller's tip command out of reach: the last command
    that was reached (the failing tick's is not recorded) and the machine's reach; None when no
    command was recorded."""
    finite = np.flatnonzero(np.all(np.isfinite(commands), axis=1))
    if finite.size == 0:
        return None
    x, y = (float(v) for v in commands[finite[-1]])
    reach = float(np.sum(machine.link_length))
    return (
        f"no joint angles reach the next command; the last one reached was the tip at "
        f"({x:.3f}, {y:.3f}) m, {math.hypot(x, y):.3f} m from the boom joint (links "
        f"{reach:.3f} m in all)"
    )


def stop_of(setup: Setup, status, where, ticks, state, outputs, stop_detail=None):
    """The :class:`~excavsim.model.valid_range.Stop` of a run after ``ticks`` ticks (None inside
    the valid range); a tip command out of reach is worded by ``stop_detail`` when the caller
    knows more (a controller's own message), else by :func:`unreachable_detail` of the recorded
    commands ``outputs`` (ticks, TICK_OUTPUTS)."""
    m = setup.params.machine
    stop = plant.stop_from_status(m, status, where, ticks * setup.params.period, state)
    if stop is not None and stop.cause is StopCause.UNREACHABLE:
        if stop_detail is None and setup.params.cartesian:
            stop_detail = unreachable_detail(m, TICK_OUTPUTS.view(outputs, "command"))
        if stop_detail is not None:
            stop = dataclasses.replace(stop, detail=stop_detail)
    return stop


def assemble(
    setup: Setup, states, outputs, status, where, ticks, backend, stop_detail: str | None = None
) -> Result:
    """Build the Result of a run from its recorded arrays; ``stop_detail`` words the stop where
    the caller knows more than the status code (a tip command out of reach: the per-tick
    stepping knows the command or the controller's message; otherwise the recorded commands
    give the last one reached)."""
    from excavsim.sim.open_loop import plant_signals

    m = setup.params.machine
    t = setup.t[:ticks]
    rec = states[:ticks]  # the state at each tick, before its command acts
    out = outputs[:ticks]
    stop = stop_of(setup, status, where, ticks, states[ticks], out, stop_detail)
    u = TICK_OUTPUTS.view(out, "u")
    signals, units = plant_signals(m, rec, u, None, t, None)
    output_units = TICK_OUTPUTS.units()
    for col, name in enumerate(OUTPUT_COLUMNS):
        if name.startswith("u_"):
            continue  # the commands are plant signals already
        signals[name] = np.ascontiguousarray(out[:, col])
        units[name] = output_units[name]
    for axis, i in (("x", 0), ("y", 1)):
        signals[f"ref_{axis}"] = setup.ref_position[:ticks, i].copy()
        signals[f"env_{axis}"] = setup.env_position[:ticks, i].copy()
        signals[f"desired_force_{axis}"] = np.full(ticks, setup.params.desired_force[i])
        units[f"ref_{axis}"] = units[f"env_{axis}"] = "m"
        units[f"desired_force_{axis}"] = "N"
    ground = setup.params.contact
    if isinstance(ground, FixedGround):  # the surface below the tip, not the reference's X_e
        signals["env_x"] = signals["tip_x"].copy()
        signals["env_y"] = np.asarray(ground.height(signals["tip_x"]), dtype=float)
    if setup.params.cartesian:
        path = setup.scenario.path_object()
        assert path is not None  # a Cartesian task has a path
        tip = np.column_stack([signals["tip_x"], signals["tip_y"]])
        signals["contour_error"] = np.asarray(path.contour_error(tip), dtype=float).reshape(-1)
        units["contour_error"] = "m"
    meta_windows = None
    if setup.params.cartesian:
        from dataclasses import asdict

        from excavsim.analysis.scoring import windows_for

        windows = windows_for(setup.scenario)  # the scenario's [scoring], else the default rule
        assert windows is not None  # only a stroke step has none
        meta_windows = asdict(windows)
    return Result(
        t=t,
        signals=signals,
        units=units,
        stop=stop,
        meta={
            "windows": meta_windows,
            "scenario": setup.scenario.name,
            "architecture": setup.params.architecture.value,
            "plant_step": setup.params.plant_step,
            "integrator": setup.scenario.timing.integrator.value,
            "control_period": setup.params.period,
            "backend": backend.value,
            "minimum_pressure": m.minimum_pressure,  # the chamber-pressure floor [Pa]
            "servo": _servo_meta(setup.scenario.controller.servo),  # the gains run, designed or not
            # what the run's side view is drawn from (excavsim.viz.side_view)
            "machine": m,
            "contact": setup.params.contact,
            "path": setup.scenario.path_object() if setup.params.cartesian else None,
            **_step_meta(setup),
        },
    )
