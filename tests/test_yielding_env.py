"""The yielding-frame env (envs/yielding.py) against independent runs of the frame: the open-loop
``nonlinear_frame.simulate`` on the same ground history (with no force, and with the env's recorded
applied forces summed per story here), the delay line's definition, vmap against separate runs, and
a short TD3 training on it."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxrl_delay.envs import contract
from jaxrl_delay.envs import yielding
from jaxrl_delay.learn import targets
from jaxrl_delay.learn.td3 import TD3Config
from jaxrl_delay.learn.trainer import RunParams, TrainSpec, make_batched
from jaxrl_delay.physics import nonlinear_frame as nf
from jaxrl_delay.physics.ground_motion import GroundMotion

STEPS = 200  # 2 s: a strong pulse that yields the frame (peak drift ratio ~2.5 %)
DEVICES = (4, 2, 2) + (1,) * 17
HEIGHTS = np.array((5.4864,) + (3.9624,) * 19)


def pulse(scale=4.0):
    t = np.arange(0.0, 3.0, 0.005)
    return GroundMotion(dt=0.005, acceleration=scale * np.sin(2 * np.pi * 0.8 * t) * np.exp(-0.2 * t), name="pulse")


def rollout(env, params, actions, key=jax.random.PRNGKey(0)):
    obs0, state = env.reset(key, params)

    def body(state, action):
        obs, state, reward, term, trunc, info = env.step(key, state, action, params)
        return state, (obs, reward, trunc, info)

    return obs0, jax.lax.scan(body, state, actions)


@pytest.fixture(scope="module")
def frame32():
    return nf.benchmark_frame(dtype=jnp.float32)


def story_sums(device_forces):
    """(T, 25) device forces -> (T, 20) story forces, summed by the layout (4, 2, 2, 1, ...)."""
    edges = np.concatenate([[0], np.cumsum(DEVICES)[:-1]])
    return np.add.reduceat(np.asarray(device_forces, np.float64), edges, axis=1)


def test_reset_step_shapes_and_the_contract(frame32):
    config = yielding.YieldingEnvConfig(episode_steps=STEPS, d_max_steps=4, observe_pending=True)
    env = yielding.make_env(frame32, config)
    contract.check_environment(env)
    assert contract.is_continuous(env) and env.action_dim == 25 and isinstance(env, contract.HasStepMetrics)
    assert isinstance(env, contract.HasDelayFreeState) and env.delay_free_size == 6
    params = yielding.make_params(frame32, pulse(), config, 0.02)
    obs, state = env.reset(jax.random.PRNGKey(0), params)
    assert obs.shape == (env.observation_size,) == (6 + 4 * 25,) and obs.dtype == jnp.float32
    obs, state, reward, term, trunc, info = env.step(jax.random.PRNGKey(1), state, jnp.ones(25) * 0.5, params)
    assert obs.shape == (6 + 100,) and reward.shape == () and reward.dtype == jnp.float32
    assert info["drift"].shape == (20,) and info["absolute_acceleration"].shape == (20,)
    assert info["force_applied"].shape == (25,) and info["story_force"].shape == (20,)
    assert not bool(term) and not bool(trunc) and int(state.t) == 1
    # delay 2: the command just issued acts two steps on (pending slot 1, over its cap: 0.5); slot 0 holds
    # the line's zero fill that acts next; slots 2, 3 are beyond the delay
    pending = np.asarray(obs[6:]).reshape(4, 25)
    np.testing.assert_array_equal(pending[[0, 2, 3]], 0.0)
    np.testing.assert_allclose(pending[1], 0.5)
    metrics = env.step_metrics(info, params)
    assert set(metrics) == {"drift_ratio", "absolute_acceleration", "force", "ductility"}
    with pytest.raises(ValueError, match="shape \\(25,\\)"):
        env.step(None, state, jnp.zeros(20), params)


@pytest.mark.parametrize("kwargs, field", [
    ({"control_dt": 0.005}, "control_dt"), ({"accelerometer_floors": (20,)}, "accelerometer_floors"),
    ({"reward_weights": (1.0,)}, "reward_weights"), ({"noise_rms": -0.1}, "noise_rms"),
    ({"devices_per_story": (1,) * 19}, "devices_per_story"), ({"force_cap": 0.0}, "force_cap"),
    ({"accelerometer_floors": (), "observe_ground": False}, "accelerometer_floors")])
def test_bad_config_is_refused_by_name(kwargs, field):
    with pytest.raises(ValueError, match=f"env.{field}"):
        yielding.YieldingEnvConfig(**kwargs)


def test_bad_delays_are_refused(frame32):
    config = yielding.YieldingEnvConfig(episode_steps=50, d_max_steps=3)
    for delay, match in ((0.04, "exceeds"), (0.015, "whole number"), (-0.01, "non-negative")):
        with pytest.raises(ValueError, match=match):
            config.delay_steps(delay)


def test_zero_actions_are_the_open_loop_frame_in_float64():
    with jax.enable_x64(True):
        frame = nf.benchmark_frame()
        config = yielding.YieldingEnvConfig(episode_steps=STEPS, d_max_steps=2)
        env = yielding.make_env(frame, config)
        params = yielding.make_params(frame, pulse(), config, 0.02)
        ground = nf.resample(pulse().acceleration, 0.005, duration=STEPS * 0.01)
        reference = jax.tree.map(np.asarray, nf.simulate(frame, jnp.asarray(ground)))
        _, (_, (obs, reward, trunc, info)) = jax.jit(lambda p: rollout(env, p, jnp.zeros((STEPS, 25))))(params)
        info = jax.tree.map(np.asarray, info)
    drift, acceleration = reference.drift[1:], reference.acceleration[1:]
    q_drift, q_acc = np.abs(reference.drift / HEIGHTS).max(), np.abs(reference.acceleration).max()
    assert q_drift > 0.015  # the pulse yields the frame
    assert int((reference.peak_ductility > 1).sum()) > 10
    assert np.abs(info["drift"] - drift).max() <= 1e-6 * np.abs(drift).max()
    assert np.abs(info["absolute_acceleration"] - acceleration).max() <= 1e-6 * np.abs(acceleration).max()
    # the normalisers are the uncontrolled peaks, the reward the peak form
    np.testing.assert_allclose(np.asarray(params.reward_scale), [q_drift, q_acc], rtol=1e-9)
    worst_d = np.abs(drift / HEIGHTS).max(axis=1) / q_drift
    worst_a = np.abs(acceleration).max(axis=1) / q_acc
    np.testing.assert_allclose(np.asarray(reward), (1 - worst_d) + (1 - worst_a), atol=1e-6)
    sensors = np.abs(reference.acceleration[:, [3, 7, 11, 15, 19]]).max(axis=0)
    np.testing.assert_allclose(np.asarray(params.sensor_scale[:5]), sensors, rtol=1e-9)
    np.testing.assert_allclose(np.asarray(obs[:, :5]), acceleration[:, [3, 7, 11, 15, 19]] / sensors, atol=1e-6)
    assert np.asarray(trunc)[-1] and not np.asarray(trunc)[:-1].any()


def test_random_forces_arrive_d_steps_late_and_act_as_the_open_loop_frame_under_them():
    delay = 3
    actions = jax.random.uniform(jax.random.PRNGKey(7), (STEPS, 25), minval=-1.2, maxval=1.2)
    with jax.enable_x64(True):
        frame = nf.benchmark_frame()
        config = yielding.YieldingEnvConfig(episode_steps=STEPS, d_max_steps=5)
        env = yielding.make_env(frame, config)
        params = yielding.make_params(frame, pulse(), config, delay * 0.01)
        _, (_, (_, _, _, info)) = jax.jit(lambda p, a: rollout(env, p, a))(params, actions.astype(jnp.float64))
        info = jax.tree.map(np.asarray, info)
        forces = story_sums(info["force_applied"])
        ground = nf.resample(pulse().acceleration, 0.005, duration=STEPS * 0.01)
        reference = jax.tree.map(np.asarray, nf.simulate(frame, jnp.asarray(ground), jnp.asarray(forces)))
    commanded = np.clip(np.asarray(actions, np.float64), -1, 1) * 1e6
    np.testing.assert_allclose(info["force_commanded"], commanded, rtol=1e-7)
    np.testing.assert_array_equal(info["force_applied"][:delay], 0.0)
    np.testing.assert_array_equal(info["force_applied"][delay:], info["force_commanded"][:-delay])
    np.testing.assert_allclose(info["story_force"], forces, rtol=1e-12, atol=1e-6)
    for key, ref in (("drift", reference.drift[1:]), ("absolute_acceleration", reference.acceleration[1:]),
                     ("displacement", reference.displacement[1:])):
        assert np.abs(info[key] - ref).max() <= 1e-6 * np.abs(ref).max(), key


def test_vmap_over_two_delays_is_one_program_equal_to_separate_runs(frame32):
    steps = 60
    config = yielding.YieldingEnvConfig(episode_steps=steps, d_max_steps=4)
    env = yielding.make_env(frame32, config)
    runs = [yielding.make_params(frame32, pulse(), config, d * 0.01) for d in (0, 4)]
    actions = jax.random.uniform(jax.random.PRNGKey(3), (steps, 25), minval=-1, maxval=1)
    play = jax.jit(lambda p: rollout(env, p, actions)[1][1][3]["drift"])
    together = np.asarray(jax.vmap(play)(yielding.stack_params(runs)))
    for i, params in enumerate(runs):
        np.testing.assert_allclose(together[i], np.asarray(play(params)), rtol=1e-5,
                                   atol=1e-5 * np.abs(together[i]).max())
    assert np.abs(together[0] - together[1]).max() > 1e-3 * np.abs(together[0]).max()  # the delay matters


def test_td3_trains_on_it_with_finite_numbers(frame32):
    config = yielding.YieldingEnvConfig(episode_steps=100, d_max_steps=2, observe_pending=True, force_penalty=0.01)
    env = yielding.make_env(frame32, config)
    delays = (0, 2)
    runs = RunParams(env=yielding.stack_params([yielding.make_params(frame32, pulse(), config, d * 0.01)
                                                for d in delays]),
                     target=targets.stack([targets.one_step(0.99, 1)] * len(delays)),
                     seed=jnp.arange(len(delays), dtype=jnp.uint32))
    agent = TD3Config(hidden=(16, 16), batch_size=32, train_every=4, buffer_transitions=1000, learning_rate=1e-3)
    spec = TrainSpec(env=env, agent=agent, n_episodes=3)
    init, chunk = make_batched(spec)
    states, metrics = chunk(init(runs), runs, 0, spec.n_episodes)
    metrics = jax.tree.map(np.asarray, metrics)
    assert np.all(np.isfinite(metrics["loss"][:, agent.learning_starts_episodes:]))
    assert np.all(np.isfinite(metrics["return"])) and np.all(metrics["length"] == 100)
    for name in ("peak_drift_ratio", "peak_absolute_acceleration", "peak_force", "peak_ductility"):
        assert np.all(np.isfinite(metrics[name])) and np.all(metrics[name] > 0), name
    assert all(np.all(np.isfinite(np.asarray(leaf))) for leaf in jax.tree.leaves(states.learner.params))
    assert metrics["peak_force"].max() <= 1e6 * (1 + 1e-6)


@pytest.mark.parametrize("delay_steps", [0, 2])
def test_a_zero_correction_is_the_sample_controller_closed_around_the_frame(delay_steps):
    """The residual env with a zero action against ``nonlinear_sample.closed_loop`` (a separate loop
    of the same controller, unquantised, noise-free) on a yielding pulse, in float64: the story
    forces and the floors' response agree to rounding; with the compensator switched off
    (``without_base_law``) it is the uncontrolled frame."""
    from jaxrl_delay.baselines import nonlinear_sample

    with jax.enable_x64(True):
        frame = nf.benchmark_frame()
        controller = nonlinear_sample.sample_controller()
        config = yielding.YieldingEnvConfig(episode_steps=STEPS, d_max_steps=2, residual=True, correction_scale=0.5)
        env = yielding.make_env(frame, config)
        law = yielding.compensator_from_controller(controller, config)
        params = yielding.make_params(frame, pulse(), config, delay_steps * 0.01, compensator=law)
        zeros = jnp.zeros((STEPS, 25))
        _, (_, (_, _, _, info)) = rollout(env, params, zeros)
        ground = jnp.asarray(yielding.ground_history(params.ground_windows))
        loop = nonlinear_sample.closed_loop(frame, controller, ground, delay_steps=delay_steps, quantise=False)
        story = np.asarray(info["story_force"])
        assert np.abs(story).max() > 1e5  # the controller acts
        np.testing.assert_allclose(story, np.asarray(loop.story_force), rtol=0, atol=1e-6 * np.abs(story).max())
        np.testing.assert_allclose(np.asarray(info["displacement"]), np.asarray(loop.response.displacement)[1:],
                                   rtol=0, atol=1e-9)
        _, (_, (_, _, _, off)) = rollout(env, yielding.without_base_law(params), zeros)
        free = nf.simulate(frame, ground)
        assert np.abs(np.asarray(off["story_force"])).max() == 0
        np.testing.assert_allclose(np.asarray(off["displacement"]), np.asarray(free.displacement)[1:], rtol=0,
                                   atol=1e-12)


def test_a_residual_needs_its_compensator_and_a_plain_env_refuses_one(frame32):
    config = yielding.YieldingEnvConfig(episode_steps=STEPS, residual=True)
    with pytest.raises(ValueError, match="compensator"):
        yielding.make_params(frame32, pulse(), config)
    with pytest.raises(ValueError, match="env.correction_scale"):
        yielding.YieldingEnvConfig(correction_scale=0.5)
