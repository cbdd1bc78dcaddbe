"""The delayed-actuator environment: physics, delay line, vmap over delays, bad input."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxrl_delay.envs import delay as delay_line
from jaxrl_delay.envs.structural import EnvConfig, make_env, make_params, stack_params
from jaxrl_delay.physics.ground_motion import GroundMotion, fit_length
from jaxrl_delay.physics.simulation import simulate
from jaxrl_delay.physics.structure import preset

SMALL = EnvConfig(episode_steps=300, d_max_steps=40)


def quiet_motion(n=301, dt=0.01):
    return GroundMotion(dt=dt, acceleration=np.sin(np.arange(n) * dt * 7.0))


def rollout(env, params, actions):
    _, state = env.reset(jax.random.PRNGKey(0), params)

    def body(state, action):
        obs, state, reward, term, trunc, info = env.step(None, state, action, params)
        return state, (obs, reward, trunc, info)

    return jax.lax.scan(body, state, actions)


@pytest.mark.parametrize("name", ["paper_matched", "three_story"])
def test_uncontrolled_env_matches_reference_simulation(lucerne, name):
    structure = preset(name)
    config = EnvConfig(episode_steps=4000)
    params = make_params(structure, lucerne, config)
    env = make_env(structure, config)
    zero = int(np.argmin(np.abs(config.levels)))
    _, (_, _, _, info) = rollout(env, params, jnp.full(config.episode_steps, zero))
    reference = simulate(structure, lucerne)
    # The record (dt 0.005 s) has two samples per control step; compare at control steps 1..T.
    idx = 2 * np.arange(1, config.episode_steps + 1)
    for key in ("displacement", "velocity", "absolute_acceleration", "relative_acceleration"):
        want = getattr(reference, key)[idx]
        got = np.asarray(info[key])
        assert np.abs(got - want).max() <= 2e-4 * np.abs(want).max(), key


def test_reward_normalisers_are_the_uncontrolled_peaks(lucerne):
    structure = preset("paper_matched")
    config = EnvConfig()
    params = make_params(structure, lucerne, config)
    padded = fit_length(lucerne, 2 * config.episode_steps + 1)
    reference = simulate(structure, padded)
    at_control_steps = slice(0, None, 2)  # two record samples per control step
    np.testing.assert_allclose(
        params.response_max,
        [
            np.abs(reference.displacement[at_control_steps]).max(),
            np.abs(reference.velocity[at_control_steps]).max(),
            np.abs(reference.relative_acceleration[at_control_steps]).max(),
        ],
        rtol=1e-5,
    )


def test_force_commanded_at_t_arrives_at_t_plus_d_for_every_delay():
    structure = preset("paper_matched")
    config = SMALL
    env = make_env(structure, config)
    delays = np.arange(config.d_max_steps + 1)
    params = stack_params([make_params(structure, quiet_motion(), config, d * config.control_dt) for d in delays])
    levels = config.levels
    # Distinct command at every step: index cycles over all force levels.
    actions = jnp.asarray(np.arange(config.episode_steps) % len(levels))
    _, (_, _, _, info) = jax.vmap(rollout, in_axes=(None, 0, None))(env, params, actions)
    applied = np.asarray(info["force_applied"])
    commanded = levels[np.asarray(actions)]
    for d in delays:
        np.testing.assert_allclose(applied[d, d:], commanded[: config.episode_steps - d], rtol=1e-6)
        np.testing.assert_array_equal(applied[d, :d], 0.0)


def test_different_delays_compile_once():
    structure = preset("paper_matched")
    env = make_env(structure, SMALL)
    traces = []

    @jax.jit
    def run(params):
        traces.append(1)
        return rollout(env, params, jnp.zeros(SMALL.episode_steps, jnp.int32))[1][1]

    for d in (0, 5, 17, 40):
        jax.block_until_ready(run(make_params(structure, quiet_motion(), SMALL, d * 0.01)))
    batched = stack_params([make_params(structure, quiet_motion(), SMALL, d * 0.01) for d in (0, 5, 40)])
    jax.block_until_ready(jax.jit(jax.vmap(run.__wrapped__ if hasattr(run, "__wrapped__") else run))(batched))
    assert len(traces) == 2  # one trace for the single-run program, one for the vmapped one


def test_reset_refills_the_delay_line():
    structure = preset("paper_matched")
    env = make_env(structure, SMALL)
    params = make_params(structure, quiet_motion(), SMALL, 0.2)
    state, _ = rollout(env, params, jnp.full(50, len(SMALL.levels) - 1))
    assert np.abs(np.asarray(state.line.buffer)).max() > 0
    _, fresh = env.reset(jax.random.PRNGKey(1), params)
    np.testing.assert_array_equal(np.asarray(fresh.line.buffer), 0.0)
    assert int(fresh.t) == 0 and np.all(np.asarray(fresh.x) == 0)


def test_delay_line_push_read_pending():
    line = delay_line.init(4)
    for value in (1.0, 2.0, 3.0):
        line = delay_line.push(line, value)
    assert float(delay_line.read(line, 0)) == 3.0
    assert float(delay_line.read(line, 2)) == 1.0
    assert float(delay_line.read(line, 3)) == 0.0  # nothing commanded that long ago
    # Delay 2: the command applied next step is 2.0 (pushed one before the newest), then 3.0.
    np.testing.assert_array_equal(np.asarray(delay_line.pending(line, 2)), [2.0, 3.0, 0.0, 0.0])


def test_observation_with_pending_commands():
    structure = preset("paper_matched")
    config = dataclasses.replace(SMALL, observe_pending=True)
    env = make_env(structure, config)
    params = make_params(structure, quiet_motion(), config, 3 * 0.01)
    assert env.observation_size == 6 + config.d_max_steps
    actions = jnp.asarray([10, 0, 7, 3, 5])
    _, (obs, _, _, _) = rollout(env, params, actions)
    last = np.asarray(obs[-1])
    scale = config.levels.max()
    # After 5 commands with delay 3, the next three applied forces are commands 2, 3, 4.
    np.testing.assert_allclose(last[6:9], config.levels[[7, 3, 5]] / scale, rtol=1e-6)
    np.testing.assert_array_equal(last[9:], 0.0)


@pytest.mark.parametrize("name", ["paper_matched", "three_story"])
def test_predicted_observation_is_the_response_when_the_current_command_first_acts(name):
    """observe_predicted: (u, v) of the monitored floor `delay` steps ahead, from the state and the
    commands in flight, checked against scipy.signal.lsim of the continuous structure (ground at rest)."""
    import scipy.signal

    structure = preset(name)
    config = dataclasses.replace(SMALL, observe_predicted=True)
    env = make_env(structure, config)
    delay, n_before = 25, 60
    zero = GroundMotion(dt=0.01, acceleration=np.zeros(301))
    response_max = np.array([0.04, 0.9, 20.0])
    params = make_params(structure, zero, config, delay * 0.01, response_max=response_max)
    assert env.observation_size == 6 + 2
    actions = jnp.asarray(np.random.default_rng(1).integers(0, config.n_actions, n_before + delay))
    _, (obs, _, _, _) = rollout(env, params, actions)
    predicted = np.asarray(obs[n_before - 1, 6:8]) * response_max[:2]  # the observation at t = n_before

    # Reference: the applied force over step t is the command of step t - delay (0 before), held.
    n, mon = structure.n_dof, structure.monitored
    minv = np.linalg.inv(structure.mass)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ structure.stiffness, -minv @ structure.damping]])
    b = np.concatenate([np.zeros(n), minv @ structure.actuator])[:, None]
    c = np.eye(2 * n)[[mon, n + mon]]
    steps = n_before + delay
    applied = np.zeros(steps + 1)
    applied[delay:steps] = config.levels[np.asarray(actions)[: steps - delay]]
    t = np.arange(steps + 1) * 0.01
    _, y, _ = scipy.signal.lsim((a, b, c, np.zeros((2, 1))), applied, t, interp=False)
    np.testing.assert_allclose(predicted, y[steps], rtol=2e-4, atol=1e-4 * np.abs(y[:, 0]).max())
    # The state then: the prediction is not the current state (the forces in flight move it).
    assert not np.allclose(predicted, y[n_before], rtol=0.05)


def test_observation_is_the_papers_state(lucerne):
    structure = preset("paper_matched")
    config = dataclasses.replace(EnvConfig(episode_steps=500), normalise_observation=False)
    env = make_env(structure, config)
    params = make_params(structure, lucerne, config)
    _, (obs, _, _, info) = rollout(env, params, jnp.full(500, 5))
    obs, u = np.asarray(obs), np.asarray(info["displacement"][:, 0])
    np.testing.assert_allclose(obs[10, 0], u[10])
    np.testing.assert_allclose(obs[10, 1], u[9])
    np.testing.assert_allclose(obs[10, 2], u[8])
    np.testing.assert_allclose(obs[10, 3], info["velocity"][10, 0])
    np.testing.assert_allclose(obs[10, 4], info["relative_acceleration"][10, 0])
    np.testing.assert_allclose(obs[10, 5], info["ground_acceleration"][10])


def test_reward_is_the_papers_with_a_penalty(lucerne):
    structure = preset("paper_matched")
    config = EnvConfig(episode_steps=2000)
    env = make_env(structure, config)
    params = make_params(structure, lucerne, config)
    _, (_, reward, trunc, info) = rollout(env, params, jnp.full(2000, 5))
    reward = np.asarray(reward)
    u = np.abs(np.asarray(info["displacement"][:, 0])) / float(params.response_max[0])
    v = np.abs(np.asarray(info["velocity"][:, 0])) / float(params.response_max[1])
    a = np.abs(np.asarray(info["relative_acceleration"][:, 0])) / float(params.response_max[2])
    np.testing.assert_allclose(reward, 3 - u - v - a, atol=1e-5)
    assert reward.min() >= -1e-5 and reward.max() <= 3 + 1e-6
    assert bool(trunc[-1]) and not bool(np.asarray(trunc[:-1]).any())
    # A non-zero force lowers the reward by penalty * |f| (kN by default).
    full_force = jnp.full(5, len(config.levels) - 1)  # +10 kN
    penalised = rollout(env, params, full_force)[1][1]
    free = rollout(env, params.replace(force_penalty_per_newton=params.force_penalty_per_newton * 0), full_force)[1][1]
    np.testing.assert_allclose(free - penalised, config.force_penalty * 10.0, rtol=1e-4)


@pytest.mark.parametrize(
    "kwargs, delay, match",
    [
        ({}, -0.5, "delay"),
        ({}, 0.015, "whole number"),
        ({"episode_steps": 100, "d_max_steps": 50}, 1.5, "episode"),
        ({"d_max_steps": 10}, 0.5, "d_max_steps"),
    ],
)
def test_bad_delays_are_refused(kwargs, delay, match):
    config = EnvConfig(**kwargs)
    with pytest.raises(ValueError, match=match):
        make_params(preset("paper_matched"), quiet_motion(), config, delay)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"force_levels": ()}, "force_levels"),
        ({"force_penalty": -1.0}, "force_penalty"),
        ({"force_unit": "lbf"}, "force_unit"),
        ({"control_dt": 0.0}, "control_dt"),
        ({"d_max_steps": -1}, "d_max_steps"),
        ({"acceleration": "jerk"}, "acceleration"),
    ],
)
def test_bad_env_config_is_refused_by_name(kwargs, field):
    with pytest.raises(ValueError, match=f"env.{field}"):
        EnvConfig(**kwargs)


def test_zero_ground_motion_is_refused_without_normalisers():
    motion = GroundMotion(dt=0.01, acceleration=np.zeros(100))
    with pytest.raises(ValueError, match="response_max"):
        make_params(preset("paper_matched"), motion, SMALL)
