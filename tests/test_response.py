"""Closed-loop building simulation, checked against scipy.signal (cont2discrete + dlsim, lsim) and
closed-form responses on a hand-built 2-story building."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from jaxrl_delay.physics.criteria import criteria
from jaxrl_delay.physics.ground_motion import GroundMotion
from jaxrl_delay.physics.plant import Plant
from jaxrl_delay.physics.response import run_closed_loop, simulate_building, substeps_for
from jaxrl_delay.physics.sensors import Sensors, measurement_matrices, measurement_noise_rms, n_sensors

MASSES = np.array([2.0e3, 1.5e3])  # kg
STORY_STIFFNESS = np.array([4.0e6, 3.0e6])  # N/m
STORY_DAMPING = np.array([8.0e3, 6.0e3])  # N s/m
HEIGHTS = np.array([3.5, 3.0])  # m
CAPS = np.array([4.0e3, 3.0e3])  # N
CONTROL_DT = 0.01


def hand_matrices():
    """M, K, C of the 2-story shear building, assembled by hand; devices in stories 1 and 2."""
    k1, k2 = STORY_STIFFNESS
    c1, c2 = STORY_DAMPING
    mass = np.diag(MASSES)
    stiffness = np.array([[k1 + k2, -k2], [-k2, k2]])
    damping = np.array([[c1 + c2, -c2], [-c2, c2]])
    devices = np.array([[1.0, -1.0], [0.0, 1.0]])  # device j in story j+1
    return mass, stiffness, damping, devices


def two_story() -> Building:
    mass, stiffness, damping, devices = hand_matrices()
    return Plant(mass, stiffness, damping, np.ones(2), devices, CAPS, HEIGHTS, name="two_story")


def hand_state_space():
    """(A, B, E, C_abs) written out from M, K, C, without the package: x = [u, u']."""
    mass, stiffness, damping, devices = hand_matrices()
    m_inv = np.linalg.inv(mass)
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-m_inv @ stiffness, -m_inv @ damping]])
    b = np.vstack([np.zeros((2, 2)), m_inv @ devices])
    e = np.concatenate([np.zeros(2), -np.ones(2)])
    c_abs = np.hstack([-m_inv @ stiffness, -m_inv @ damping])  # u'' + ag, with D_abs = M^-1 D
    return a, b, e, c_abs


class Sequence:
    """Commands a fixed force history, one row per step, whatever it measures; keeps what it saw."""

    def __init__(self, forces):
        self.forces = np.asarray(forces, dtype=np.float64)

    def reset(self):
        self.k = 0
        self.seen = []

    def command(self, y):
        self.seen.append(np.array(y))
        force = self.forces[min(self.k, len(self.forces) - 1)]
        self.k += 1
        return force


def quiet(n_samples: int, dt: float = CONTROL_DT) -> GroundMotion:
    return GroundMotion(dt=dt, acceleration=np.zeros(n_samples), name="at rest")


def shaking(n_samples: int, dt: float, seed: int = 3) -> GroundMotion:
    """Smooth broadband ground acceleration [m/s^2]: a few sines with random phases."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_samples) * dt
    freqs = np.array([0.7, 1.9, 3.3, 6.1])
    phases = rng.uniform(0, 2 * np.pi, freqs.size)
    acc = np.sin(2 * np.pi * freqs[:, None] * t[None, :] + phases[:, None]).sum(axis=0)
    return GroundMotion(dt=dt, acceleration=acc * np.minimum(t / 0.5, 1.0), name="sines")


def test_force_step_matches_cont2discrete_dlsim():
    a, b, e, c_abs = hand_state_space()
    n_steps = 300
    step = np.array([3.0e3, -2.0e3])  # within the caps
    forces = np.zeros((n_steps, 2))
    forces[40:] = step
    controller = Sequence(forces)
    history = run_closed_loop(two_story(), quiet(n_steps), controller, CONTROL_DT)
    ad, bd, _, _, _ = scipy.signal.cont2discrete((a, b, np.eye(4), np.zeros((4, 2))), CONTROL_DT, method="zoh")
    _, _, x_ref = scipy.signal.dlsim((ad, bd, np.eye(4), np.zeros((4, 2)), CONTROL_DT), forces)
    got = history.response
    scale = np.abs(x_ref).max()
    np.testing.assert_allclose(got.displacement, x_ref[:, :2], atol=1e-10 * scale)
    np.testing.assert_allclose(got.velocity, x_ref[:, 2:], atol=1e-10 * scale * 100)
    np.testing.assert_array_equal(got.device_force, forces)
    acc_ref = x_ref @ c_abs.T + forces @ (np.linalg.inv(np.diag(MASSES)) @ hand_matrices()[3]).T
    np.testing.assert_allclose(got.absolute_acceleration, acc_ref, atol=1e-9 * np.abs(acc_ref).max())
    devices = hand_matrices()[3]
    np.testing.assert_array_equal(got.device_stroke, got.displacement @ devices)
    np.testing.assert_array_equal(got.device_velocity, got.velocity @ devices)


def test_static_limit_of_a_held_force():
    """A force held long enough settles at K u = D f (closed form)."""
    mass, stiffness, damping, devices = hand_matrices()
    force = np.array([2.5e3, 1.0e3])
    history = run_closed_loop(two_story(), quiet(6000), Sequence([force]), CONTROL_DT)
    np.testing.assert_allclose(history.response.displacement[-1], np.linalg.solve(stiffness, devices @ force), rtol=1e-6)


@pytest.mark.parametrize("record_dt", [CONTROL_DT, CONTROL_DT / 2, CONTROL_DT / 4])
def test_ground_response_matches_foh_dlsim(record_dt):
    """Linear ground between record samples: cont2discrete(..., 'foh') + dlsim at the record's step,
    read at the control steps."""
    a, b, e, c_abs = hand_state_space()
    motion = shaking(int(round(4.0 / record_dt)) + 1, record_dt)
    response = simulate_building(two_story(), motion, None, CONTROL_DT)
    c = np.vstack([np.eye(4), c_abs])
    ad, bd, cd, dd, _ = scipy.signal.cont2discrete((a, e[:, None], c, np.zeros((6, 1))), record_dt, method="foh")
    _, y_ref, _ = scipy.signal.dlsim((ad, bd, cd, dd, record_dt), motion.acceleration)
    every = substeps_for(record_dt, CONTROL_DT)
    y_ref = y_ref[::every][: response.n_samples]
    assert response.n_samples == (motion.n_samples - 1) // every + 1
    for got, want in (
        (response.displacement, y_ref[:, :2]),
        (response.velocity, y_ref[:, 2:4]),
        (response.absolute_acceleration, y_ref[:, 4:]),
    ):
        np.testing.assert_allclose(got, want, atol=1e-9 * np.abs(want).max())


def test_coarse_record_is_linear_between_its_samples():
    """A record coarser than the control step: lsim of the continuous model on the linearly
    interpolated record."""
    a, _, e, _ = hand_state_space()
    motion = shaking(201, 0.02)
    response = simulate_building(two_story(), motion, None, CONTROL_DT)
    t = np.arange(response.n_samples) * CONTROL_DT
    ground = np.interp(t, motion.time, motion.acceleration)
    system = scipy.signal.StateSpace(a, e[:, None], np.eye(4), np.zeros((4, 1)))
    _, x_ref, _ = scipy.signal.lsim(system, ground, t, interp=True)
    np.testing.assert_allclose(response.displacement, x_ref[:, :2], atol=1e-8 * np.abs(x_ref[:, :2]).max())


@pytest.mark.parametrize("delay", [1, 3, 7])
def test_pure_delay_shifts_the_force_history_exactly(delay):
    rng = np.random.default_rng(11)
    n_steps = 200
    commands = rng.uniform(-1, 1, (n_steps, 2)) * CAPS
    motion = shaking(n_steps, CONTROL_DT)
    plain = run_closed_loop(two_story(), motion, Sequence(commands), CONTROL_DT, delay_steps=0)
    late = run_closed_loop(two_story(), motion, Sequence(commands), CONTROL_DT, delay_steps=delay)
    np.testing.assert_array_equal(late.command, commands)
    np.testing.assert_array_equal(late.response.device_force[:delay], 0.0)
    np.testing.assert_array_equal(late.response.device_force[delay:], commands[:-delay])
    np.testing.assert_array_equal(plain.response.device_force, commands)
    # The response to the delayed forces is the open-loop response to the shifted history.
    shifted = run_closed_loop(two_story(), motion, Sequence(late.response.device_force), CONTROL_DT)
    np.testing.assert_allclose(late.response.displacement, shifted.response.displacement, rtol=0, atol=1e-15)


def test_actuator_lag_follows_the_first_order_step_response():
    tau = 0.05
    force = np.array([3.0e3, -1.5e3])
    n_steps = 100
    history = run_closed_loop(two_story(), quiet(n_steps), Sequence([force]), CONTROL_DT, actuator_lag_s=tau)
    t = np.arange(n_steps) * CONTROL_DT
    expected = force[None, :] * (1.0 - np.exp(-t / tau))[:, None]
    np.testing.assert_allclose(history.response.device_force, expected, rtol=1e-12, atol=1e-9)
    # With a delay, the same curve starts d steps later.
    delay = 4
    late = run_closed_loop(two_story(), quiet(n_steps), Sequence([force]), CONTROL_DT, delay, actuator_lag_s=tau)
    t_late = np.maximum(t - delay * CONTROL_DT, 0.0)
    np.testing.assert_allclose(late.response.device_force, force * (1.0 - np.exp(-t_late / tau))[:, None],
                               rtol=1e-12, atol=1e-9)


def test_actuator_lag_structure_matches_lsim():
    """The building driven through the lag: lsim of the continuous system [x, f] with the command held."""
    a, b, e, _ = hand_state_space()
    taus = np.array([0.03, 0.08])
    n_steps = 300
    rng = np.random.default_rng(5)
    commands = np.repeat(rng.uniform(-1, 1, (n_steps // 20, 2)) * CAPS, 20, axis=0)
    history = run_closed_loop(two_story(), quiet(n_steps), Sequence(commands), CONTROL_DT, actuator_lag_s=taus)
    a_big = np.block([[a, b], [np.zeros((2, 4)), -np.diag(1 / taus)]])
    b_big = np.vstack([np.zeros((4, 2)), np.diag(1 / taus)])
    t = np.arange(n_steps) * CONTROL_DT
    _, _, x_ref = scipy.signal.lsim((a_big, b_big, np.eye(6), np.zeros((6, 2))), commands, t, interp=False)
    got = np.hstack([history.response.displacement, history.response.velocity, history.response.device_force])
    scale = np.abs(x_ref).max(axis=0)
    np.testing.assert_allclose(got / scale, x_ref / scale, atol=1e-8)


def test_forces_are_clipped_to_each_cap():
    huge = np.array([[1e9, -1e9], [-1e9, 1e9], [5e2, 1e2]] * 20)
    history = run_closed_loop(two_story(), shaking(60, CONTROL_DT), Sequence(huge), CONTROL_DT, delay_steps=2)
    forces = history.response.device_force
    assert np.all(np.abs(forces) <= CAPS)
    np.testing.assert_array_equal(history.command[0], [CAPS[0], -CAPS[1]])
    np.testing.assert_array_equal(history.command[2], [5e2, 1e2])
    np.testing.assert_array_equal(forces[2], [CAPS[0], -CAPS[1]])
    lagged = run_closed_loop(two_story(), shaking(60, CONTROL_DT), Sequence(huge), CONTROL_DT, actuator_lag_s=0.02)
    assert np.all(np.abs(lagged.response.device_force) <= CAPS)


def test_uncontrolled_criteria_against_itself_are_one():
    building = two_story()
    motion = shaking(400, CONTROL_DT)
    unc = simulate_building(building, motion)
    np.testing.assert_array_equal(unc.device_force, 0.0)
    zero = simulate_building(building, motion, Sequence([np.zeros(2)]))
    np.testing.assert_array_equal(zero.displacement, unc.displacement)
    j = criteria(unc, unc, MASSES, HEIGHTS, n_sensors=0)
    for name in ("J1", "J2", "J3", "J4", "J5", "J6"):
        assert j[name] == 1.0
    assert j["J11"] == 0.0 and j["J15"] == 2


def test_measurement_is_the_state_derivative_plus_ground():
    """Absolute acceleration = relative acceleration (from x' = A x + B f + E ag) + r ag; the force in
    the measurement is the one held just before t_k (the previous step's)."""
    a, b, e, _ = hand_state_space()
    sensors = Sensors(acceleration_floors=(1, 0), drift_stories=(1, 0), ground=True)
    rng = np.random.default_rng(2)
    commands = rng.uniform(-1, 1, (250, 2)) * CAPS
    history = run_closed_loop(two_story(), shaking(250, CONTROL_DT), Sequence(commands), CONTROL_DT,
                              sensors=sensors)
    x = np.hstack([history.response.displacement, history.response.velocity])
    before = np.vstack([np.zeros((1, 2)), history.response.device_force[:-1]])
    ground = history.ground
    relative = (x @ a.T + before @ b.T + np.outer(ground, e))[:, 2:]
    y = history.measurement
    np.testing.assert_allclose(y[:, 0], relative[:, 1] + ground, atol=1e-9)
    np.testing.assert_allclose(y[:, 1], relative[:, 0] + ground, atol=1e-9)
    u = history.response.displacement
    np.testing.assert_allclose(y[:, 2], u[:, 1] - u[:, 0], atol=1e-15)
    np.testing.assert_allclose(y[:, 3], u[:, 0], atol=1e-15)
    np.testing.assert_array_equal(y[:, 4], ground)
    assert n_sensors(two_story(), sensors) == 5
    c_y, d_y, f_y = measurement_matrices(two_story(), sensors)
    assert c_y.shape == (5, 4) and d_y.shape == (5, 2)
    np.testing.assert_array_equal(f_y, [0, 0, 0, 0, 1])


def test_absolute_acceleration_by_finite_differences():
    """Uncontrolled, smooth ground: the central difference of the velocity plus ag."""
    motion = shaking(2001, 0.001)
    fine = run_closed_loop(two_story(), motion, Sequence([np.zeros(2)]), 0.001, sensors=Sensors(acceleration_floors=(0, 1)))
    v = fine.response.velocity
    relative = (v[2:] - v[:-2]) / (2 * 0.001)
    absolute = relative + fine.ground[1:-1, None]
    np.testing.assert_allclose(fine.measurement[1:-1], absolute, atol=2e-4 * np.abs(absolute).max())
    np.testing.assert_allclose(fine.response.absolute_acceleration, fine.measurement, atol=1e-12)


def test_full_state_sensors_see_the_state():
    history = run_closed_loop(two_story(), shaking(100, CONTROL_DT), Sequence([np.array([1e3, 0.0])]), CONTROL_DT)
    np.testing.assert_array_equal(history.measurement, history.state)
    assert n_sensors(two_story(), Sensors.full_state()) == 4


def test_measurement_noise_has_its_rms_and_its_own_seed():
    sensors = Sensors(acceleration_floors=(0, 1), drift_stories=(0,), ground=True,
                      acceleration_noise_rms=0.05, drift_noise_rms=1e-4, ground_noise_rms=0.02)
    motion = shaking(3000, CONTROL_DT)
    clean = run_closed_loop(two_story(), motion, Sequence([np.zeros(2)]), CONTROL_DT,
                            sensors=Sensors(acceleration_floors=(0, 1), drift_stories=(0,), ground=True))
    noisy = run_closed_loop(two_story(), motion, Sequence([np.zeros(2)]), CONTROL_DT, sensors=sensors, noise_seed=7)
    again = run_closed_loop(two_story(), motion, Sequence([np.zeros(2)]), CONTROL_DT, sensors=sensors, noise_seed=7)
    other = run_closed_loop(two_story(), motion, Sequence([np.zeros(2)]), CONTROL_DT, sensors=sensors, noise_seed=8)
    noise = noisy.measurement - clean.measurement
    expected = measurement_noise_rms(two_story(), sensors)
    np.testing.assert_allclose(expected, [0.05, 0.05, 1e-4, 0.02])
    np.testing.assert_allclose(noise.std(axis=0), expected, rtol=0.05)
    np.testing.assert_array_equal(noisy.measurement, again.measurement)
    assert not np.array_equal(noisy.measurement, other.measurement)
    # The noise reaches the controller only: the building moves the same.
    np.testing.assert_array_equal(noisy.response.displacement, clean.response.displacement)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"acceleration_floors": (0, 0)}, "sensors.acceleration_floors"),
        ({"drift_stories": (-1,)}, "sensors.drift_stories"),
        ({"acceleration_floors": (0,), "acceleration_noise_rms": -1.0}, "sensors.acceleration_noise_rms"),
        ({}, "at least one"),
    ],
)
def test_bad_sensors_name_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Sensors(**kwargs)


def test_bad_inputs_name_the_field_and_value():
    with pytest.raises(ValueError, match=r"sensors.acceleration_floors: index 2 .*\(0, 2\)"):
        measurement_matrices(two_story(), Sensors(acceleration_floors=(0, 2)))
    with pytest.raises(ValueError, match="delay_steps: .* -1"):
        simulate_building(two_story(), quiet(10), None, delay_steps=-1)
    with pytest.raises(ValueError, match="actuator_lag_s"):
        simulate_building(two_story(), quiet(10), None, actuator_lag_s=0.0)
    with pytest.raises(ValueError, match=r"controller.command: step 0 returned shape \(3,\)"):
        simulate_building(two_story(), quiet(10), Sequence([np.zeros(3)]))
    with pytest.raises(ValueError, match="control_dt"):
        simulate_building(two_story(), quiet(10), None, control_dt=0.0)
