"""DQN's update against a plain reference DQN update on the same batch.

The DQN learner runs :class:`jaxrl_delay.learn.dqn_update.Update` (flat parameters, per-episode tables,
last layer evaluated for the taken action only); :func:`_reference.update` is the textbook step
through ``QNetwork.apply``. Every combination of double DQN, target precomputation and
observation packing is checked, with a small observation and with one of about 1000 inputs
(the width of the observation that carries the forces in flight).
"""

from __future__ import annotations

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _probes import ConstantRewardEnv
from _reference import batch_at
from _reference import update as reference_update

from jaxrl_delay.learn import dqn, replay
from jaxrl_delay.learn.dqn_learner import make_update
from jaxrl_delay.learn.dqn_update import (
    BatchDoubleTarget,
    BatchTarget,
    PackedObs,
    PrecomputedDoubleTarget,
    PrecomputedTarget,
    ReplayObs,
)
from jaxrl_delay.learn.trainer import TrainSpec

STEPS, EPISODES, BATCH = 24, 3, 32


def _filled_replay(obs_size, rng):
    buf = replay.init(EPISODES, STEPS, obs_size)
    for _ in range(EPISODES):
        boot = np.minimum(np.arange(STEPS) + rng.integers(1, 5, STEPS), STEPS)
        buf = replay.add_episode(
            buf,
            jnp.asarray(rng.normal(size=(STEPS + 1, obs_size)), jnp.float32),
            jnp.asarray(rng.integers(0, 3, STEPS), jnp.int32),
            jnp.asarray(rng.normal(size=STEPS) * 2.0, jnp.float32),
            jnp.asarray(boot, jnp.int32),
            jnp.asarray(rng.uniform(0.0, 1.0, STEPS), jnp.float32),
        )
    return buf


def _learner(spec, rng):
    """Online and target nets that differ (so the double-DQN argmax matters) and a used optimiser."""
    obs = jnp.zeros((spec.env.observation_size,), jnp.float32)
    params = spec.learner.network.init(jax.random.PRNGKey(int(rng.integers(1 << 30))), obs)
    target = spec.learner.network.init(jax.random.PRNGKey(int(rng.integers(1 << 30))), obs)
    optimizer = dqn.make_optimizer(spec.agent)
    opt_state = optimizer.init(params)
    # One step on some gradient so Adam's moments are not zero.
    grads = jax.tree.map(lambda x: jnp.full_like(x, 0.01), params)
    _, opt_state = optimizer.update(grads, opt_state, params)
    return dqn.LearnerState(params=params, target_params=target, opt_state=opt_state), optimizer


# Each flag on and off, and both observation sizes, in the fast tests; the other combinations run with
# the slow ones.
FAST_UPDATES = {(False, False, False, 6), (True, True, True, 1006)}
UPDATES = [pytest.param(*flags, obs_size, marks=() if (*flags, obs_size) in FAST_UPDATES else pytest.mark.slow)
           for obs_size in (6, 1006) for flags in itertools.product([False, True], repeat=3)]


@pytest.mark.parametrize("double,precompute,pack_obs,obs_size", UPDATES)
def test_the_dqn_update_equals_a_plain_dqn_update(obs_size, double, precompute, pack_obs):
    rng = np.random.default_rng(obs_size + 2 * double + 4 * precompute + 8 * pack_obs)
    agent = dqn.DQNConfig(hidden=(16, 16), double=double, batch_size=BATCH, train_every=4,
                          learning_rate=3e-3, loss="huber", huber_delta=0.7)
    spec = TrainSpec(env=ConstantRewardEnv(episode_steps=STEPS, n_actions=3, observation_size=obs_size),
                     agent=agent, n_episodes=5)
    update = make_update(spec, precompute=precompute, pack_obs=pack_obs)
    assert isinstance(update.obs_source, PackedObs if pack_obs else ReplayObs)
    expected_target = {(True, False): PrecomputedTarget, (True, True): PrecomputedDoubleTarget,
                       (False, False): BatchTarget, (False, True): BatchDoubleTarget}[(precompute, double)]
    assert type(update.target_source) is expected_target
    buf = _filled_replay(obs_size, rng)
    learner, optimizer = _learner(spec, rng)
    index = replay.draw_transitions(buf, jax.random.PRNGKey(3), (BATCH,))

    got, loss, q = jax.jit(update.apply)(learner, buf, index)
    want, want_loss, want_q = reference_update(learner, batch_at(buf, index), spec.learner.network, optimizer, agent)

    np.testing.assert_allclose(float(loss), float(want_loss), rtol=2e-5)
    np.testing.assert_allclose(float(q), float(want_q), rtol=2e-5, atol=1e-6)
    for a, b in zip(jax.tree.leaves(got.params), jax.tree.leaves(want.params)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-6)
    for a, b in zip(jax.tree.leaves(got.opt_state), jax.tree.leaves(want.opt_state)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-4, atol=1e-8)
    # The step moved the parameters (so the comparison above is not of two no-ops).
    moved = max(float(jnp.max(jnp.abs(a - b))) for a, b in
                zip(jax.tree.leaves(got.params), jax.tree.leaves(learner.params)))
    assert moved > 1e-4


def test_the_dqn_learner_chooses_its_sources_by_size():
    small = make_update(TrainSpec(env=ConstantRewardEnv(episode_steps=STEPS, observation_size=6),
                      agent=dqn.DQNConfig(train_every=4, buffer_transitions=STEPS * 3), n_episodes=2))
    wide = make_update(TrainSpec(env=ConstantRewardEnv(episode_steps=STEPS, observation_size=1006),
                                 agent=dqn.DQNConfig(train_every=4, buffer_transitions=STEPS * 100, double=True),
                                 n_episodes=2))
    assert isinstance(small.obs_source, PackedObs) and type(small.target_source) is PrecomputedTarget
    assert isinstance(wide.obs_source, ReplayObs) and type(wide.target_source) is BatchDoubleTarget
