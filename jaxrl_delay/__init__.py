"""jaxrl_delay: reinforcement learning under action-effect delays, as one JAX program.

The public API is imported lazily, so ``python -m jaxrl_delay`` can configure XLA (the number of
host devices) before jax is first imported::

    import jaxrl_delay as jd
    gm = jd.read_at2(path)                               # GroundMotion: dt [s], acceleration [m/s^2]
    s = jd.sdof(mass=2000.0, stiffness=7.9e6, damping=250e3)
    r = jd.simulate(s, gm)                               # uncontrolled unless forces=... is given
    r.displacement, r.velocity, r.absolute_acceleration  # (n_samples, n_dof) histories
"""

from __future__ import annotations

import importlib

from .renamed import warn_renamed

__version__ = "0.1.0"

_EXPORTS = {
    "physics.plant": ["Plant", "sdof", "sdof_from_period", "shear_building"],
    "physics.presets": ["preset", "PRESETS"],
    "physics.ground_motion": [
        "GroundMotion", "RecordFormatError", "read_at2", "read_text", "resample", "scale_to_pga", "fit_length",
        "SyntheticMotionSpec", "synthetic_acceleration", "synthetic_motion", "default_motion", "load_motion",
        "STANDARD_GRAVITY",
    ],
    "physics.response": ["simulate", "discretise"],
    "physics.criteria": ["Response"],
    "envs.structural": ["Env", "EnvConfig", "BuildingEnvConfig", "EnvParams", "EnvState", "make_env", "make_params",
                        "stack_params"],
    "envs.discrete": ["DiscreteForces"],
    "learn.targets": ["TargetSpec"],
    "envs.response_filter": ["build_filter", "impulse_response", "reflexive_gamma", "FilterWeights"],
    "learn.dqn": ["DQNConfig", "QNetwork"],
    "learn.td3": ["TD3Config", "TD3Learner"],
    "learn.sac": ["SACConfig", "SACLearner"],
    "learn.contract": ["Learner", "CanAbstain"],
    "learn.registry": ["register", "LearnerEntry"],
    "learn.trainer": ["TrainSpec", "RunParams", "make_train", "make_batched"],
    "baselines.lqg": ["make_lqr", "lqr_gain", "lqr_policy_rollout"],
    "baselines.bounds": ["clairvoyant_bound", "tuned_lqr", "score_lqr"],
    "envs.contract": ["Environment", "HasStepMetrics", "HasCommandWindow", "action_dim_of"],
    "envs.gymnax_delay": ["DelayedAction", "DelayedObservation"],  # these two modules need the gymnax extra
    "envs.gymnax_envs": ["make", "StructuralControl", "GymnaxTask"],
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}
__all__ = sorted(_WHERE)
# Old names kept for one release: each use warns and names the new one.
_RENAMED = {"causal_bound": "tuned_lqr"}  # the tuned LQR is a baseline, not a bound


def __getattr__(name):
    if name in _RENAMED:
        new = _RENAMED[name]
        warn_renamed(f"jaxrl_delay.{name}", f"jaxrl_delay.{new}", "the tuned LQR is a baseline, not a bound")
        return __getattr__(new)
    if name in _WHERE:
        value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'jaxrl_delay' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + __all__)
