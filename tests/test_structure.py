"""Structures and the reference simulation, checked against independent solutions."""

import numpy as np
import pytest
import scipy.signal

from jaxrl_delay.physics.ground_motion import GroundMotion, read_at2
from jaxrl_delay.physics.simulation import simulate
from jaxrl_delay.physics.structure import (
    discretise,
    preset,
    sdof,
    sdof_from_period,
    shear_building,
)


def lsim_reference(structure, motion, interp):
    """Responses from scipy.signal.lsim on the continuous state space."""
    a, _, b_g = structure.continuous_state_space()
    n = structure.n_dof
    outs = structure.output_matrices()
    c = np.vstack([outs["displacement"][0], outs["velocity"][0], outs["absolute_acceleration"][0]])
    d = np.concatenate([outs["displacement"][2], outs["velocity"][2], outs["absolute_acceleration"][2]])
    system = scipy.signal.StateSpace(a, b_g[:, None], c, d[:, None])
    _, y, _ = scipy.signal.lsim(system, motion.acceleration, motion.time, interp=interp)
    y = y.reshape(len(motion.time), -1)
    return y[:, :n], y[:, n : 2 * n], y[:, 2 * n :]


@pytest.mark.parametrize("name", ["paper", "paper_matched", "three_story"])
@pytest.mark.parametrize("interpolation", ["linear", "hold"])
def test_uncontrolled_peaks_match_lsim_on_real_records(records, name, interpolation):
    structure = preset(name)
    for path in records:
        motion = read_at2(path)
        ours = simulate(structure, motion, interpolation=interpolation)
        u, v, acc = lsim_reference(structure, motion, interp=(interpolation == "linear"))
        for got, want in (
            (ours.displacement, u),
            (ours.velocity, v),
            (ours.absolute_acceleration, acc),
        ):
            np.testing.assert_allclose(np.abs(got).max(axis=0), np.abs(want).max(axis=0), rtol=1e-6)
            assert np.abs(got - want).max() <= 1e-6 * np.abs(want).max()


def test_free_vibration_matches_closed_form():
    for zeta in (0.01, 0.3, 0.994):
        structure = sdof_from_period(2000.0, 0.285, zeta)
        w = 2 * np.pi / 0.285
        wd = w * np.sqrt(1 - zeta**2)
        u0, v0 = 0.02, -0.3
        dt = 0.01
        model = discretise(structure, dt)
        x = np.array([u0, v0])
        t = np.arange(400) * dt
        got = []
        for _ in t:
            got.append(x[0])
            x = model.phi @ x
        want = np.exp(-zeta * w * t) * (u0 * np.cos(wd * t) + (v0 + zeta * w * u0) / wd * np.sin(wd * t))
        np.testing.assert_allclose(got, want, atol=1e-10 * abs(u0) + 1e-12)


def test_constant_force_step_response_closed_form():
    structure = sdof_from_period(2000.0, 0.285, 0.05)
    k = structure.stiffness[0, 0]
    w = 2 * np.pi / 0.285
    zeta = 0.05
    wd = w * np.sqrt(1 - zeta**2)
    motion = GroundMotion(dt=0.01, acceleration=np.zeros(300))
    f0 = 1000.0
    r = simulate(structure, motion, forces=np.full(300, f0))
    t = motion.time
    want = f0 / k * (1 - np.exp(-zeta * w * t) * (np.cos(wd * t) + zeta * w / wd * np.sin(wd * t)))
    np.testing.assert_allclose(r.displacement[:, 0], want, atol=1e-9 * f0 / k)


def test_presets_have_the_stated_properties():
    paper = preset("paper")
    assert paper.periods[0] == pytest.approx(0.1, abs=1e-3)
    assert paper.damping_ratios[0] == pytest.approx(250e3 / (2 * np.sqrt(7.9e6 * 2000)), rel=1e-12)
    matched = preset("paper_matched")
    assert matched.periods[0] == pytest.approx(0.285, rel=1e-12)
    assert matched.damping_ratios[0] == pytest.approx(0.01, rel=1e-12)
    three = preset("three_story")
    assert three.n_dof == 3 and three.periods[0] == pytest.approx(0.3, rel=1e-9)
    np.testing.assert_allclose(three.damping_ratios[:2], 0.02, rtol=1e-9)


def test_modal_damping_sets_every_mode():
    b = shear_building([1000, 1500, 2000], [2e6, 3e6, 4e6], damping_ratio=0.03, damping="modal")
    np.testing.assert_allclose(b.damping_ratios, 0.03, rtol=1e-9)


def test_shear_building_stiffness_matrix():
    b = shear_building([1.0, 1.0], [3.0, 2.0], damping_ratio=0.0)
    np.testing.assert_allclose(b.stiffness, [[5.0, -2.0], [-2.0, 2.0]])


def test_discretisation_is_stable_for_any_step():
    structure = preset("paper_matched")
    for dt in (1e-4, 0.01, 0.5, 10.0, 1000.0):
        model = discretise(structure, dt)
        assert np.max(np.abs(np.linalg.eigvals(model.phi))) < 1.0


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda: sdof(0.0, 1.0, 0.0), "mass"),
        (lambda: sdof(-1.0, 1.0, 0.0), "mass"),
        (lambda: sdof(1.0, 0.0, 0.0), "stiffness"),
        (lambda: sdof(1.0, 1.0, -5.0), "damping"),
        (lambda: sdof_from_period(1.0, -0.2, 0.01), "period"),
        (lambda: sdof_from_period(1.0, 0.2, -0.01), "damping_ratio"),
        (lambda: shear_building([1.0, -2.0], [1.0, 1.0]), "floor_masses[1]"),
        (lambda: shear_building([1.0], [1.0, 2.0]), "story_stiffnesses"),
        (lambda: preset("nope"), "preset"),
    ],
)
def test_bad_structures_are_refused_by_name(call, field):
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        call()


def test_simulate_shear_building_gives_one_column_per_floor(lucerne):
    r = simulate(preset("three_story"), lucerne)
    assert r.displacement.shape == (lucerne.n_samples, 3)
    # The roof moves more than the first floor in the first mode.
    assert np.abs(r.displacement[:, 2]).max() > np.abs(r.displacement[:, 0]).max()


def test_public_api_at_package_top_level(lucerne):
    import jaxrl_delay as jd

    s = jd.sdof(mass=2000.0, stiffness=7.9e6, damping=250e3)
    r = jd.simulate(s, lucerne)
    assert r.displacement.shape == (lucerne.n_samples, 1)
    assert r.velocity.shape == r.absolute_acceleration.shape == r.displacement.shape
    np.testing.assert_allclose(r.time[1], lucerne.dt)
    with pytest.raises(AttributeError):
        jd.no_such_thing
