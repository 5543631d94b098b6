"""Rigid-body dynamics: independent references (pinocchio, MuJoCo), analytic identities (Christoffel
symbols, energy gradient, kinetic energy) and conservation along a free motion."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from excavsim.model.dynamics import (
    acceleration,
    coriolis,
    gravity,
    kinetic_energy,
    link_com_positions,
    mass_matrix,
    potential_energy,
)
from excavsim.model.kinematics import forward, jacobian, jacobian_dot
from excavsim.model.machine import Machine

MACHINE = Machine.load("paper")
N_REFERENCE_STATES = 200
REL_TOL = 1e-9
ABS_FLOOR = 1e-6  # [N m] / [kg m^2]: where the reference is ~0, compare absolutely
FD_STEP = 1e-6  # [rad]
# The planar chain does not see the inertias about the link's own x and y axes; these keep the body
# physical (Ixx + Iyy >= Izz for MuJoCo) without mattering.
SIDE_INERTIA_FRACTION = 1e-6


def _random_state(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Any joint angles (the closed forms hold beyond the joint ranges) and velocities ~1 rad/s."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-math.pi, math.pi, size=3), rng.normal(scale=1.0, size=3)


def _relative_difference(value: np.ndarray, reference: np.ndarray) -> float:
    return float(np.linalg.norm(value - reference) / max(np.linalg.norm(reference), ABS_FLOOR))


def _free_motion(t, y):
    q, qd = y[:3], y[3:]
    return np.concatenate([qd, acceleration(MACHINE, q, qd, np.zeros(3), np.zeros(2))])


# ---------------------------------------------------------------- pinocchio


@pytest.fixture(scope="module")
def pinocchio_chain():
    """The same chain in pinocchio: revolute z joints, joint i+1 at (l_i, 0, 0), a tip frame."""
    model = pin.Model()
    parent = 0
    for i in range(3):
        offset = np.array([MACHINE.link_length[i - 1], 0.0, 0.0]) if i else np.zeros(3)
        parent = model.addJoint(parent, pin.JointModelRZ(), pin.SE3(np.eye(3), offset), f"j{i}")
        inertia_z = MACHINE.link_inertia[i]
        body = pin.Inertia(
            MACHINE.link_mass[i],
            np.array([MACHINE.com_distance[i], 0.0, 0.0]),
            np.diag([SIDE_INERTIA_FRACTION * inertia_z, inertia_z, inertia_z]),
        )
        model.appendBodyToJoint(parent, body, pin.SE3.Identity())
    tip = pin.SE3(np.eye(3), np.array([MACHINE.link_length[2], 0.0, 0.0]))
    model.addFrame(pin.Frame("tip", parent, 0, tip, pin.FrameType.OP_FRAME))
    model.gravity = pin.Motion(np.array([0.0, -MACHINE.gravity, 0.0]), np.zeros(3))
    return model, model.createData()


@pytest.mark.parametrize("seed", range(N_REFERENCE_STATES))
def test_rigid_body_terms_match_pinocchio(pinocchio_chain, seed):
    model, data = pinocchio_chain
    q, qd = _random_state(seed)
    upper = pin.crba(model, data, q)
    d_ref = np.triu(upper) + np.triu(upper, 1).T
    g_ref = pin.computeGeneralizedGravity(model, data, q).copy()
    h_ref = pin.rnea(model, data, q, qd, np.zeros(3)) - g_ref
    assert _relative_difference(mass_matrix(MACHINE, q), d_ref) <= REL_TOL
    assert _relative_difference(gravity(MACHINE, q), g_ref) <= REL_TOL
    assert _relative_difference(coriolis(MACHINE, q, qd), h_ref) <= REL_TOL


@pytest.mark.parametrize("seed", range(20))
def test_tip_kinematics_match_pinocchio(pinocchio_chain, seed):
    """An independent check of forward, jacobian and jacobian_dot on the tip frame (x, y, yaw)."""
    model, data = pinocchio_chain
    q, qd = _random_state(seed)
    frame = model.getFrameId("tip")
    pin.computeJointJacobiansTimeVariation(model, data, q, qd)
    pin.updateFramePlacements(model, data)
    placement = data.oMf[frame]
    yaw = math.atan2(placement.rotation[1, 0], placement.rotation[0, 0])
    pose = forward(MACHINE, q)
    np.testing.assert_allclose(pose[:2], placement.translation[:2], rtol=0.0, atol=1e-12)
    assert abs((pose[2] - yaw + math.pi) % (2.0 * math.pi) - math.pi) < 1e-12
    rows = [0, 1, 5]  # (vx, vy, wz) of the spatial Jacobian
    aligned = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    j_ref = pin.getFrameJacobian(model, data, frame, aligned)[rows]
    jd_ref = pin.getFrameJacobianTimeVariation(model, data, frame, aligned)[rows]
    np.testing.assert_allclose(jacobian(MACHINE, q), j_ref, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(jacobian_dot(MACHINE, q, qd), jd_ref, rtol=0.0, atol=1e-11)


# ---------------------------------------------------------------- MuJoCo

MUJOCO_TIMESTEP = 5e-4  # [s] RK4: 1.1e-10 rad at 5e-4, 1.7e-9 at 1e-3, 2.5e-8 at 2e-3 (~dt^4)
SWING_DURATION = 2.0  # [s]


def _mjcf(machine: Machine, timestep: float) -> str:
    """MJCF of the chain: hinges about z, no damping, armature or contact; gravity along -y."""

    def num(value) -> str:
        return repr(float(value))

    def body(i: int) -> str:
        pos = f"{num(machine.link_length[i - 1])} 0 0" if i else "0 0 0"
        inertia_z = num(machine.link_inertia[i])
        inertia_side = num(SIDE_INERTIA_FRACTION * machine.link_inertia[i])
        com, mass = num(machine.com_distance[i]), num(machine.link_mass[i])
        inner = body(i + 1) if i < 2 else ""
        return (
            f'<body name="link{i}" pos="{pos}">'
            f'<joint name="j{i}" type="hinge" axis="0 0 1" damping="0" armature="0"/>'
            f'<inertial pos="{com} 0 0" mass="{mass}" '
            f'diaginertia="{inertia_side} {inertia_z} {inertia_z}"/>{inner}</body>'
        )

    return (
        '<mujoco model="excavator">'
        f'<option gravity="0 {num(-machine.gravity)} 0" integrator="RK4" '
        f'timestep="{num(timestep)}">'
        '<flag contact="disable"/></option>'
        f"<worldbody>{body(0)}</worldbody></mujoco>"
    )


@pytest.fixture(scope="module")
def mujoco_chain():
    model = mujoco.MjModel.from_xml_string(_mjcf(MACHINE, MUJOCO_TIMESTEP))
    return model, mujoco.MjData(model)


RELEASE_POSES_DEG = {
    "task start": (40.89, -38.38, -92.51),  # held by the cylinders at t = 0; here released
    "arm out": (40.0, -60.0, -30.0),  # the boom falls through about 166 deg in 2 s
}


@pytest.mark.parametrize("pose", RELEASE_POSES_DEG.values(), ids=RELEASE_POSES_DEG.keys())
def test_passive_swing_matches_mujoco(mujoco_chain, pose):
    model, data = mujoco_chain
    q0 = np.radians(pose)
    mujoco.mj_resetData(model, data)
    data.qpos[:] = q0
    steps = round(SWING_DURATION / MUJOCO_TIMESTEP)
    q_mujoco = np.empty((steps + 1, 3))
    q_mujoco[0] = q0
    for k in range(steps):
        mujoco.mj_step(model, data)
        q_mujoco[k + 1] = data.qpos
    times = MUJOCO_TIMESTEP * np.arange(steps + 1)
    ours = solve_ivp(
        _free_motion,
        (0.0, times[-1]),
        np.concatenate([q0, np.zeros(3)]),
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        t_eval=times,
    )
    assert ours.success
    assert np.abs(q_mujoco[-1] - q0).max() > 0.1  # it really swings
    assert np.abs(ours.y[:3].T - q_mujoco).max() <= 1e-8


@pytest.mark.parametrize("seed", range(5))
def test_link_centres_of_mass_match_mujoco(mujoco_chain, seed):
    model, data = mujoco_chain
    q, _ = _random_state(seed)
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    np.testing.assert_allclose(link_com_positions(MACHINE, q), data.xipos[1:, :2], atol=1e-12)


# ---------------------------------------------------------------- analytic identities


@pytest.mark.parametrize("seed", range(20))
def test_mass_matrix_is_symmetric_positive_definite(seed):
    q, _ = _random_state(seed)
    d = mass_matrix(MACHINE, q)
    assert np.array_equal(d, d.T)
    assert np.linalg.eigvalsh(d).min() > 0.0


@pytest.mark.parametrize("seed", range(20))
def test_mass_matrix_gives_the_kinetic_energy(seed):
    """qd D qd / 2 equals the kinetic energy summed body by body (computed without D)."""
    q, qd = _random_state(seed)
    assert 0.5 * qd @ mass_matrix(MACHINE, q) @ qd == pytest.approx(
        kinetic_energy(MACHINE, q, qd), rel=1e-12
    )


def _mass_matrix_gradient(q: np.ndarray) -> np.ndarray:
    """dD_ij/dq_k by central differences, shape (3, 3, 3) indexed [i, j, k]."""
    grad = np.empty((3, 3, 3))
    for k in range(3):
        dq = np.zeros(3)
        dq[k] = FD_STEP
        grad[:, :, k] = (mass_matrix(MACHINE, q + dq) - mass_matrix(MACHINE, q - dq)) / (
            2 * FD_STEP
        )
    return grad


@pytest.mark.parametrize("seed", range(20))
def test_coriolis_equals_the_christoffel_form(seed):
    """h_i = sum_jk Gamma_ijk qd_j qd_k, Gamma_ijk = (dD_ij/dq_k + dD_ik/dq_j - dD_jk/dq_i) / 2."""
    q, qd = _random_state(seed)
    grad = _mass_matrix_gradient(q)
    christoffel = 0.5 * (grad + grad.transpose(0, 2, 1) - grad.transpose(2, 0, 1))
    reference = np.einsum("ijk,j,k->i", christoffel, qd, qd)
    assert _relative_difference(coriolis(MACHINE, q, qd), reference) <= 1e-7


@pytest.mark.parametrize("seed", range(20))
def test_passivity_of_the_velocity_terms(seed):
    """qd (Ddot - 2C) qd = 0, i.e. qd Ddot qd = 2 qd h: the velocity terms do no work."""
    q, qd = _random_state(seed)
    d_dot = np.einsum("ijk,k->ij", _mass_matrix_gradient(q), qd)
    power = qd @ d_dot @ qd
    assert power == pytest.approx(2.0 * qd @ coriolis(MACHINE, q, qd), rel=1e-7, abs=1e-6)


@pytest.mark.parametrize("seed", range(20))
def test_gravity_is_the_gradient_of_the_potential_energy(seed):
    q, _ = _random_state(seed)
    numeric = np.empty(3)
    for k in range(3):
        dq = np.zeros(3)
        dq[k] = FD_STEP
        numeric[k] = (potential_energy(MACHINE, q + dq) - potential_energy(MACHINE, q - dq)) / (
            2 * FD_STEP
        )
    assert _relative_difference(gravity(MACHINE, q), numeric) <= 1e-7


def test_potential_energy_is_zero_with_the_links_horizontal():
    assert potential_energy(MACHINE, [0.0, 0.0, 0.0]) == 0.0
    assert potential_energy(MACHINE, [0.0, math.pi, math.pi]) == pytest.approx(0.0, abs=1e-9)


def test_energy_is_conserved_along_a_free_motion():
    """Released at rest, no torque, no friction: KE + PE stays at its initial value."""
    q0 = np.radians([40.0, -60.0, -30.0])
    sol = solve_ivp(
        _free_motion,
        (0.0, SWING_DURATION),
        np.concatenate([q0, np.zeros(3)]),
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        t_eval=np.linspace(0.0, SWING_DURATION, 201),
    )
    assert sol.success
    energy = np.array(
        [kinetic_energy(MACHINE, y[:3], y[3:]) + potential_energy(MACHINE, y[:3]) for y in sol.y.T]
    )
    peak_kinetic = max(kinetic_energy(MACHINE, y[:3], y[3:]) for y in sol.y.T)
    assert peak_kinetic > 1e4  # a real exchange between kinetic and potential energy
    assert np.abs(energy - energy[0]).max() <= 1e-9 * peak_kinetic


def test_acceleration_holds_still_under_the_gravity_torque():
    """tau = G holds any pose at rest; a tip force is balanced by adding J_xy^T F_e."""
    q = np.radians([40.89, -38.38, -92.51])
    f_e = np.array([-5e3, -1e4])
    tau = gravity(MACHINE, q) + jacobian(MACHINE, q)[:2].T @ f_e
    np.testing.assert_allclose(acceleration(MACHINE, q, np.zeros(3), tau, f_e), 0.0, atol=1e-12)


def test_mass_matrix_of_many_poses_equals_one_at_a_time():
    rng = np.random.default_rng(4)
    q = rng.uniform(-math.pi, math.pi, size=(64, 3))
    many = mass_matrix(MACHINE, q)
    assert many.shape == (64, 3, 3)
    for k in range(len(q)):
        np.testing.assert_allclose(many[k], mass_matrix(MACHINE, q[k]), rtol=1e-14, atol=0.0)
    with pytest.raises(ValueError, match=r"q: expected shape \(3,\) or \(N, 3\)"):
        mass_matrix(MACHINE, np.zeros((4, 2)))
