"""The building env's predicted state (``observe_predicted``, ``agent.observe=predicted``).

Checked against two things the prediction does not compute: the delay-augmented LQR's own Riccati
gain, which by certainty equivalence is the delay-free gain on the predicted state (so the
prediction operators must turn one into the other), and the env's future state in free vibration,
where nothing but the commands in flight moves the building (the trajectory itself is checked
against SciPy in ``test_building_env.py``)."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxrl_delay.baselines.lqg import LQGDesign, choose_r_weight, design_model, lqr_design, make_lqg
from jaxrl_delay.envs.building import (BuildingEnvConfig, base_law_from_lqg, make_building_env,
                                       make_building_params, prediction_operators)
from jaxrl_delay.physics.building_response import Sensors
from jaxrl_delay.physics.buildings import benchmark_building
from jaxrl_delay.physics.ground_motion import GroundMotion

DT = 0.01  # s
STEPS = 500
SHAKING_S = 1.5  # s of ground motion, then free vibration
BUILDING = benchmark_building("ohtori_3story")
SENSORS = Sensors(acceleration_floors=(0, 1, 2), drift_stories=(0, 1, 2), ground=True)
DESIGN = dataclasses.replace(LQGDesign(), r_weight=choose_r_weight(BUILDING, DT, LQGDesign()))


def config(**kw):
    return BuildingEnvConfig(control_dt=DT, episode_steps=STEPS, d_max_steps=6, accelerometer_floors=(0, 1, 2),
                             drift_stories=(0, 1, 2), observe_ground=True, **kw)


def motion():
    """1.5 s of a decaying 1.1 Hz pulse [m/s^2], then zero."""
    t = np.arange(0, STEPS * DT + 1e-9, 0.005)
    shaking = 3.0 * np.sin(2 * np.pi * 1.1 * t) * np.exp(-0.3 * t) * (t < SHAKING_S)
    return GroundMotion(dt=0.005, acceleration=shaking, name="pulse, then free vibration")


def estimator(delay_steps, residual: bool):
    law = base_law_from_lqg(make_lqg(BUILDING, SENSORS, DT, delay_steps, DESIGN), 6)
    return law if residual else {**law, "feedback": np.zeros_like(law["feedback"])}


def rollout(env, params, actions):
    obs0, state = env.reset(jax.random.PRNGKey(0), params)

    def body(state, action):
        obs, state, _, _, _, info = env.step(jax.random.PRNGKey(1), state, action, params)
        return state, (obs, info)

    return obs0, jax.tree.map(np.asarray, jax.lax.scan(body, state, actions)[1])


@pytest.mark.parametrize("delay_steps", [1, 3, 6])
def test_the_delayed_lqr_is_the_delay_free_gain_on_the_prediction(delay_steps):
    model = design_model(BUILDING, DT)
    phi_d, in_flight = prediction_operators(model.phi, model.gamma_f, delay_steps, delay_steps)
    free = lqr_design(BUILDING, DT, 0, DESIGN).gain
    delayed = lqr_design(BUILDING, DT, delay_steps, DESIGN).gain
    want = np.hstack([free @ phi_d, free @ in_flight.T])
    assert np.abs(delayed - want).max() < 1e-7 * np.abs(delayed).max()


@pytest.mark.parametrize("delay_steps", [0, 4])
def test_in_free_vibration_the_prediction_is_where_the_building_will_be(delay_steps):
    cfg = config(observe_predicted=True)
    env = make_building_env(BUILDING, cfg)
    params = make_building_params(BUILDING, motion(), cfg, delay_steps * DT, base_law=estimator(delay_steps, False))
    actions = np.random.default_rng(0).uniform(-1, 1, (STEPS, BUILDING.n_devices)).astype(np.float32)
    _, (obs, info) = rollout(env, params, jnp.asarray(actions))
    n = BUILDING.n_floors
    assert obs.shape[1] == env.observation_size == env.n_sensors + 2 * n
    predicted = obs[:, env.n_sensors:] * np.asarray(params.state_scale)
    # obs[i] is at t_(i+1); a command issued then acts over step i+1+d, from x_(i+1+d) = info[i+d].
    future = np.hstack([info["displacement"], info["velocity"]])
    calm = np.arange(int(SHAKING_S / DT) + 100, STEPS - delay_steps)  # 1 s after the shaking ends
    scale = np.abs(future).max(axis=0)
    error = np.abs(predicted[calm] - future[calm + delay_steps]).max(axis=0) / scale
    assert np.abs(info["force_applied"][calm]).max() > 0.3 * BUILDING.force_caps.min()  # the commands move it
    assert error.max() < 5e-4, f"prediction error over each state's peak: {error}"
    # While the ground shakes the prediction (zero ground ahead) is off, so the check above has teeth.
    shaking = np.arange(delay_steps, int(SHAKING_S / DT) - delay_steps)
    if delay_steps:
        miss = np.abs(predicted[shaking] - future[shaking + delay_steps]).max(axis=0) / scale
        assert miss.max() > 10 * error.max()


def test_a_residual_observing_the_prediction_commands_the_delay_free_gain_on_it():
    delay_steps = 3
    cfg = config(observe_predicted=True, residual=True)
    env = make_building_env(BUILDING, cfg)
    weak = dataclasses.replace(DESIGN, r_weight=50 * DESIGN.r_weight)  # no clipping, so the law is linear
    law = base_law_from_lqg(make_lqg(BUILDING, SENSORS, DT, delay_steps, weak), 6)
    params = make_building_params(BUILDING, motion(), cfg, delay_steps * DT, base_law=law)
    _, (obs, info) = rollout(env, params, jnp.zeros((STEPS, BUILDING.n_devices)))
    predicted = obs[:, env.n_sensors:] * np.asarray(params.state_scale)
    commanded = info["force_commanded"]
    assert np.abs(commanded).max() < BUILDING.force_caps.min()
    free = lqr_design(BUILDING, DT, 0, weak).gain
    # obs[i]'s estimate is what the base law of step i+1 feeds back on.
    want = -predicted[:-1] @ free.T
    assert np.abs(commanded[1:] - want).max() < 1e-3 * np.abs(commanded).max()


def test_the_prediction_only_appends_to_the_observation_and_leaves_the_residual_as_it_was():
    delay_steps = 2
    actions = jnp.asarray(np.random.default_rng(3).uniform(-1, 1, (STEPS, BUILDING.n_devices)), jnp.float32)
    runs = {}
    for predicted in (False, True):
        cfg = config(observe_predicted=predicted, observe_pending=True, residual=True, correction_scale=0.5)
        env = make_building_env(BUILDING, cfg)
        params = make_building_params(BUILDING, motion(), cfg, delay_steps * DT, base_law=estimator(delay_steps, True))
        runs[predicted] = (env, rollout(env, params, actions))
    (plain_env, (plain0, (plain_obs, plain_info))), (_, (obs0, (obs, info))) = runs[False], runs[True]
    np.testing.assert_array_equal(np.asarray(obs0)[:plain_env.observation_size], np.asarray(plain0))
    np.testing.assert_array_equal(obs[:, :plain_env.observation_size], plain_obs)
    np.testing.assert_array_equal(info["force_commanded"], plain_info["force_commanded"])


def test_a_predicting_env_needs_its_estimator_and_a_plain_env_refuses_one():
    with pytest.raises(ValueError, match="observe_predicted"):
        make_building_params(BUILDING, motion(), config(observe_predicted=True), 0.0)
    with pytest.raises(ValueError, match="only a residual env"):
        make_building_params(BUILDING, motion(), config(), 0.0, base_law=estimator(0, False))
