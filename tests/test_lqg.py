"""The multi-device LQR/LQG sample controller: Riccati solutions checked independently (residuals,
value iteration, scipy.signal's discretisation), the exact delay predictor, the filter's
convergence, and the benchmark 3-story building under a hand-made motion."""

from __future__ import annotations

import csv
import dataclasses

import numpy as np
import pytest
import scipy.signal

from jaxrl_delay.baselines.lqg import (
    LQGDesign,
    FullStateLQRController,
    choose_r_weight,
    kalman_filter,
    lqr_design,
    make_lqg,
    make_lqr,
    response_weights,
)
from jaxrl_delay.physics.building_response import Sensors, n_sensors, run_closed_loop, simulate_building
from jaxrl_delay.physics.buildings import Building, benchmark_building
from jaxrl_delay.physics.criteria import criteria, criteria_table
from jaxrl_delay.physics.ground_motion import GroundMotion, scale

DT = 0.01
DESIGN = LQGDesign(r_weight=2.0)


def two_story() -> Building:
    k1, k2, c1, c2 = 4.0e6, 3.0e6, 8.0e3, 6.0e3
    return Building(
        mass=np.diag([2.0e3, 1.5e3]),
        stiffness=np.array([[k1 + k2, -k2], [-k2, k2]]),
        damping=np.array([[c1 + c2, -c2], [-c2, c2]]),
        influence=np.ones(2),
        devices=np.array([[1.0, -1.0], [0.0, 1.0]]),
        force_caps=np.array([4.0e3, 3.0e3]),
        story_heights=np.array([3.5, 3.0]),
        name="two_story",
    )


def zoh_model(building: Building):
    """(phi, gamma_f) from scipy.signal.cont2discrete."""
    a, b, _ = building.state_space()
    n_x = a.shape[0]
    ad, bd, *_ = scipy.signal.cont2discrete((a, b, np.eye(n_x), np.zeros((n_x, b.shape[1]))), DT, method="zoh")
    return ad, bd


def value_iteration(phi, gamma, q, s, r, iterations=20000):
    """The Riccati difference equation run to its fixed point, from P = Q (no DARE solver)."""
    p = q.copy()
    for _ in range(iterations):
        gain = np.linalg.solve(r + gamma.T @ p @ gamma, gamma.T @ p @ phi + s.T)
        p_next = q + phi.T @ p @ phi - (phi.T @ p @ gamma + s) @ gain
        if np.abs(p_next - p).max() <= 1e-14 * np.abs(p).max():
            break
        p = p_next
    return p_next, gain


def pulse_motion(n_samples=600, pulse_s=0.5) -> GroundMotion:
    """A one-cycle 2 Hz ground pulse, then rest [m/s^2]."""
    t = np.arange(n_samples) * DT
    acc = np.where(t < pulse_s, 3.0 * np.sin(2 * np.pi * 2.0 * t), 0.0)
    return GroundMotion(dt=DT, acceleration=acc, name="pulse")


def sines(n_samples=800, seed=1) -> GroundMotion:
    rng = np.random.default_rng(seed)
    t = np.arange(n_samples) * DT
    freqs = np.array([0.9, 2.3, 4.1, 7.0])
    acc = np.sin(2 * np.pi * freqs[:, None] * t + rng.uniform(0, 6.3, (4, 1))).sum(axis=0)
    return GroundMotion(dt=DT, acceleration=2.0 * acc * np.minimum(t, 1.0), name="sines")


@pytest.mark.parametrize("delay", [0, 2])
def test_lqr_gain_solves_the_riccati_equation(delay):
    feedback = lqr_design(two_story(), DT, delay, DESIGN)
    phi, gamma, q, s, r, p = feedback.phi, feedback.gamma, feedback.q, feedback.s, feedback.r, feedback.riccati
    residual = phi.T @ p @ phi - p - (phi.T @ p @ gamma + s) @ np.linalg.solve(
        r + gamma.T @ p @ gamma, gamma.T @ p @ phi + s.T
    ) + q
    assert np.abs(residual).max() <= 1e-9 * np.abs(p).max()
    assert feedback.spectral_radius < 1.0
    p_iter, gain_iter = value_iteration(phi, gamma, q, s, r)
    np.testing.assert_allclose(p, p_iter, rtol=1e-6, atol=1e-9 * np.abs(p).max())
    np.testing.assert_allclose(feedback.gain, gain_iter, rtol=1e-6, atol=1e-9 * np.abs(gain_iter).max())


def test_delay_zero_design_is_the_plain_lqr_on_scipy_signal_model():
    """With delay 0 the augmented design is the plain one: the plant from cont2discrete, the cost
    from the response weights, the Riccati equation by value iteration."""
    building = two_story()
    feedback = lqr_design(building, DT, 0, DESIGN)
    phi, gamma = zoh_model(building)
    h_x, h_f, weights = response_weights(building, DT, DESIGN)
    q = h_x.T @ (weights[:, None] * h_x)
    s = h_x.T @ (weights[:, None] * h_f)
    r = h_f.T @ (weights[:, None] * h_f) + DESIGN.r_weight * np.diag(1 / building.force_caps**2)
    _, gain = value_iteration(phi, gamma, q, s, r)
    np.testing.assert_allclose(feedback.gain, gain, rtol=1e-6, atol=1e-9 * np.abs(gain).max())
    assert feedback.phi.shape == (4, 4)


@pytest.mark.parametrize("delay", [1, 3])
def test_augmented_gain_is_the_plain_gain_on_the_predicted_state(delay):
    """The optimal law with d commands in flight is K_plain x[k+d|k] (certainty equivalence)."""
    building = two_story()
    plain = lqr_design(building, DT, 0, DESIGN).gain
    augmented = lqr_design(building, DT, delay, DESIGN).gain
    phi, gamma = zoh_model(building)
    n_x, n_dev = gamma.shape
    np.testing.assert_allclose(augmented[:, :n_x], plain @ np.linalg.matrix_power(phi, delay), rtol=1e-6,
                               atol=1e-8 * np.abs(plain).max())
    for j in range(delay):
        block = augmented[:, n_x + j * n_dev : n_x + (j + 1) * n_dev]
        want = plain @ np.linalg.matrix_power(phi, delay - 1 - j) @ gamma
        np.testing.assert_allclose(block, want, rtol=1e-6, atol=1e-8 * np.abs(want).max())


def test_predictor_commands_the_gain_on_the_actual_future_state():
    """In free vibration (no ground after the pulse) the prediction is exact: the command at k
    is -K_plain x[k+d], read off the simulated future state."""
    building = dataclasses.replace(two_story(), force_caps=np.array([1e12, 1e12]))
    delay = 3
    controller = make_lqr(building, DT, delay, DESIGN)
    history = run_closed_loop(building, pulse_motion(), controller, DT, delay_steps=delay)
    plain = lqr_design(building, DT, 0, DESIGN).gain
    after = np.arange(60, history.command.shape[0] - delay)  # the pulse ends at step 50
    want = -(history.state[after + delay] @ plain.T)
    np.testing.assert_allclose(history.command[after], want, atol=1e-6 * np.abs(want).max())


def test_kalman_filter_solves_its_riccati_equation():
    building = two_story()
    sensors = Sensors(acceleration_floors=(1,), ground=True)
    kf = kalman_filter(building, sensors, DT, DESIGN)
    a, _, e = building.state_space()
    # The first-order-hold form: the state shifted by the ground's feedthrough, with dd the
    # ground's direct term on y.
    phi, gamma_w, _, dd, _ = scipy.signal.cont2discrete((a, e[:, None], kf.c, kf.f[:, None]), DT, method="foh")
    shifted_f = dd[:, 0]
    np.testing.assert_allclose(kf.shifted_f, shifted_f, rtol=1e-10, atol=1e-12 * np.abs(shifted_f).max())
    var = DESIGN.ground_rms**2
    q = var * gamma_w @ gamma_w.T
    s = var * gamma_w @ shifted_f[None, :]
    r = var * np.outer(shifted_f, shifted_f) + np.diag(kf.noise_rms**2)
    p_iter, _ = value_iteration(phi.T, kf.c.T, q, s, r)
    np.testing.assert_allclose(kf.covariance, p_iter, rtol=1e-6, atol=1e-9 * np.abs(p_iter).max())
    innovation = kf.c @ p_iter @ kf.c.T + r
    np.testing.assert_allclose(kf.gain, p_iter @ kf.c.T @ np.linalg.inv(innovation), rtol=1e-5,
                               atol=1e-9 * np.abs(kf.gain).max())


class Recording:
    """Keeps the controller's state estimate after each command."""

    def __init__(self, controller):
        self.controller = controller

    def reset(self):
        self.controller.reset()
        self.estimates = []

    def command(self, y):
        force = self.controller.command(y)
        self.estimates.append(self.controller.estimate.copy())
        return force


@pytest.mark.parametrize("sensors", [Sensors(acceleration_floors=(1,)), Sensors(acceleration_floors=(0, 1), ground=True)])
@pytest.mark.parametrize("delay", [0, 2])
def test_kalman_estimate_converges_to_the_true_state_without_noise(sensors, delay):
    building = two_story()
    controller = Recording(make_lqg(building, sensors, DT, delay, DESIGN))
    history = run_closed_loop(building, pulse_motion(900), controller, DT, delay, sensors=sensors)
    error = np.abs(np.array(controller.estimates) - history.state)
    scale = np.abs(history.state).max(axis=0)
    assert np.all(error[-100:].max(axis=0) <= 1e-6 * scale)
    assert np.all(error[:50].max(axis=0) > 1e-6 * scale)  # it has something to converge from


def test_lqg_with_full_state_noiseless_sensors_matches_the_lqr():
    building = two_story()
    design = dataclasses.replace(DESIGN, sensor_noise_fraction=1e-4)
    for delay in (0, 2):
        motion = sines()
        lqg = simulate_building(building, motion, make_lqg(building, Sensors.full_state(), DT, delay, design),
                                DT, delay, sensors=Sensors.full_state())
        lqr = simulate_building(building, motion, make_lqr(building, DT, delay, design), DT, delay)
        np.testing.assert_allclose(lqg.device_force, lqr.device_force, atol=1e-5 * np.abs(lqr.device_force).max())
        np.testing.assert_allclose(lqg.displacement, lqr.displacement, atol=1e-5 * np.abs(lqr.displacement).max())


def test_controller_clips_to_the_caps():
    building = two_story()
    controller = make_lqr(building, DT, 0, LQGDesign(r_weight=1e-6))
    history = run_closed_loop(building, sines(), controller, DT)
    assert np.all(np.abs(history.command) <= building.force_caps)
    assert np.any(np.abs(history.command) == building.force_caps)


def test_choose_r_weight_meets_its_target_on_the_design_motion():
    """The rule's r makes the delay-free unclipped LQR's peak force over its cap equal the
    target, measured here in the closed-loop simulation."""
    building = two_story()
    motion = sines(600, seed=4)
    design = LQGDesign(design_motion=motion, peak_force_fraction=0.4)
    r = choose_r_weight(building, DT, design)
    unclipped = dataclasses.replace(building, force_caps=building.force_caps * 1e9)
    feedback = lqr_design(building, DT, 0, dataclasses.replace(design, r_weight=r))
    response = simulate_building(unclipped, motion, FullStateLQRController(feedback, unclipped.force_caps), DT)
    peak = np.max(np.abs(response.device_force) / building.force_caps)
    np.testing.assert_allclose(peak, 0.4, rtol=1e-4)
    lower = choose_r_weight(building, DT, dataclasses.replace(design, peak_force_fraction=0.2))
    assert lower > r  # a smaller force needs a dearer force


def test_lqg_reduces_drift_on_the_three_story_benchmark():
    building = benchmark_building("ohtori_3story")
    t = np.arange(1501) * DT
    f1 = building.natural_frequencies_hz[0]
    motion = GroundMotion(dt=DT, acceleration=3.0 * np.sin(2 * np.pi * f1 * t) * np.exp(-((t - 5.0) / 3.0) ** 2),
                          name="first-mode burst")
    sensors = Sensors(acceleration_floors=(0, 1, 2), ground=True)
    design = LQGDesign(design_motion=motion, peak_force_fraction=1.0)
    controller = make_lqg(building, sensors, DT, 0, design)
    controlled = simulate_building(building, motion, controller, DT, sensors=sensors)
    uncontrolled = simulate_building(building, motion, None, DT)
    j = criteria(controlled, uncontrolled, np.diag(building.mass), building.story_heights, n_sensors(building, sensors))
    assert j["J1"] < 1.0 and j["J2"] < 1.0
    assert j["J16"] == 4 and j["J15"] == 3
    assert 0.0 < j["J11"] <= building.force_caps.max() / building.weight + 1e-12


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"r_weight": 0.0}, "design.r_weight"),
        ({"drift_weight": 0.0, "acceleration_weight": 0.0}, "must not both be 0"),
        ({"ground_rms": -1.0}, "design.ground_rms"),
        ({"sensor_noise_fraction": float("nan")}, "design.sensor_noise_fraction"),
    ],
)
def test_bad_design_names_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        LQGDesign(**kwargs)


def test_bad_delay_and_measurement_name_the_field():
    with pytest.raises(ValueError, match="delay_steps: .*-2"):
        lqr_design(two_story(), DT, -2, DESIGN)
    controller = make_lqg(two_story(), Sensors(acceleration_floors=(1,)), DT, 0, DESIGN)
    with pytest.raises(ValueError, match=r"LQGController.command: y must have shape \(1,\)"):
        controller.command(np.zeros(3))


def test_benchmark_analysis_writes_the_criteria_it_computes(tmp_path, monkeypatch):
    """The analysis on a tiny case: its markdown tables and CSV carry what criteria() gives for
    runs made here."""
    from jaxrl_delay.run import benchmark_lqg as bench

    building = two_story()
    motion = sines(300)
    sensors = Sensors(acceleration_floors=(1,), ground=True)
    case = bench.BuildingCase("tiny", building, sensors, "roof accelerometer and ground", DESIGN)
    monkeypatch.setattr(bench, "benchmark_cases", lambda: [case])
    monkeypatch.setattr(bench, "RECORDS", (bench.RecordSpec("sines", "sines.txt", lambda path: motion, (0.5, 1.0), "test"),))
    monkeypatch.setattr(bench, "DELAY_RECORD", ("sines", 1.0))
    records = tmp_path / "records"
    records.mkdir()
    (records / "sines.txt").write_text("read by the patched reader\n")
    markdown, table = bench.run(tmp_path / "out", records, clairvoyant=("tiny",))

    masses, heights = np.diag(building.mass), building.story_heights
    expected = {}
    for intensity in (0.5, 1.0):
        shaken = scale(motion, intensity)
        uncontrolled = simulate_building(building, shaken)
        controlled = simulate_building(building, shaken, make_lqg(building, sensors, DT, 0, DESIGN), DT, sensors=sensors)
        expected[("sines", intensity)] = criteria(controlled, uncontrolled, masses, heights, 2)
    delayed = simulate_building(building, motion, make_lqg(building, sensors, DT, 2, DESIGN), DT, 2, sensors=sensors)
    expected_delay = criteria(delayed, simulate_building(building, motion), masses, heights, 2)

    text = markdown.read_text()
    for line in criteria_table(expected):
        assert line in text
    assert f"20 ms: J1 {expected_delay['J1']:#.3g}, J2 {expected_delay['J2']:#.3g}" in text
    assert "Hachinohe" in text and "fault-normal" in text

    with open(table, newline="") as f:
        rows = list(csv.DictReader(f))
    assert set(rows[0]) == {"building", "controller", "delay_s", "record", "intensity", "criterion", "value"}
    plain = [r for r in rows if r["controller"] == "LQG" and float(r["delay_s"]) == 0.0]
    assert len(plain) == 2 * 12
    for row in plain:
        assert float(row["value"]) == expected[(row["record"], float(row["intensity"]))][row["criterion"]]
    late = {r["criterion"]: float(r["value"]) for r in rows if r["controller"] == "LQG" and float(r["delay_s"]) == 0.02}
    assert late["J1"] == expected_delay["J1"] and late["J16"] == 2
    assert {float(r["delay_s"]) for r in rows} == {0.0, 0.01, 0.02, 0.05}
    # The hindsight LQR: chosen on each column, so never above the full-state LQR of the rule, nor 1.
    def j1(controller, delay_s):
        return {(r["record"], float(r["intensity"])): float(r["value"]) for r in rows
                if r["controller"] == controller and float(r["delay_s"]) == delay_s and r["criterion"] == "J1"}

    bound, lqr = j1(bench.LQR_HINDSIGHT, 0.0), j1(bench.LQR, 0.0)
    assert set(bound) == set(lqr) == set(expected)
    for key in bound:
        assert bound[key] <= min(lqr[key], 1.0)
    assert set(j1(bench.LQR_HINDSIGHT, 0.05)) == {("sines", 1.0)}
    assert f"### {bench.LQR_HINDSIGHT}, delay 0" in text and "per column: sines x0.5: " in text
    # The clairvoyant bound (asked for): J1 rows only, never above the hindsight LQR (no causal law beats it).
    seen = j1(bench.CLAIRVOYANT, 0.0)
    assert set(seen) == set(expected) and all(seen[key] <= bound[key] for key in seen)
    assert j1(bench.CLAIRVOYANT, 0.05)[("sines", 1.0)] <= j1(bench.LQR_HINDSIGHT, 0.05)[("sines", 1.0)]
    assert {r["criterion"] for r in rows if r["controller"] == bench.CLAIRVOYANT} == {"J1"}
    assert f"### {bench.CLAIRVOYANT}" in text and "--clairvoyant tiny" in text
    with pytest.raises(ValueError, match="--clairvoyant: unknown building"):
        bench.run(tmp_path / "other", records, clairvoyant=("nine",))


def test_benchmark_analysis_names_an_absent_records_folder(tmp_path):
    from jaxrl_delay.run import benchmark_lqg as bench

    missing = tmp_path / "no_records"
    with pytest.raises(SystemExit, match=str(missing)):
        bench.main([str(tmp_path / "out"), "--records", str(missing)])
    assert not (tmp_path / "out").exists()
