"""Classical baseline without learning: discrete-time LQR with full state feedback.

Design
------
The gain comes from the exact zero-order-hold model of one control step,
``x[k+1] = phi x[k] + gamma_f f[k]`` (:func:`jaxrl_delay.physics.structure.discretise` at ``control_dt``),
and the discrete algebraic Riccati equation (``scipy.linalg.solve_discrete_are``)::

    minimise  sum_k  x[k]^T Q x[k] + R f[k]^2,       f[k] = -K x[k],
    K = (R + gamma_f^T P gamma_f)^{-1} gamma_f^T P phi.

Weights. The reward normalises the monitored floor's displacement and velocity by their
uncontrolled peaks ``u_max`` and ``v_max``. The gain must not depend on the record, so the LQR
uses the structure's own scales instead: a reference displacement ``u_ref``, the velocity
``omega_1 u_ref`` of the fundamental mode at that amplitude (for the narrow-band response of a
lightly damped structure ``v_max ~ omega_1 u_max``), and the force ``k_ref u_ref`` that holds
the monitored floor statically at ``u_ref``. Here ``k_ref = 1 / (e_m^T K^{-1} L)`` is the static
stiffness seen from the actuator at the monitored floor, and is ``k`` for an SDOF. The cost per step::

    q_u (u_m / u_ref)^2 + q_v (v_m / (omega_1 u_ref))^2 + r (f / (k_ref u_ref))^2

is dimensionless, and ``u_ref`` cancels out of the gain. So::

    Q = k_ref^2 (q_u e_u e_u^T + q_v / omega_1^2 e_v e_v^T),     R = r.

For an SDOF this is ``Q = k diag(q_u k, q_v m)``: twice the potential and kinetic energy, times
``k``. ``r`` is then the price of a force equal to the static stiffness force ``k u``, relative to
the displacement ``u`` itself. Only the monitored floor is weighted, for an MDOF structure too. A
shear building's roof moves in every mode, so ``(phi, Q)`` is detectable and the Riccati solution
stabilises the structure. A structure for which that fails makes scipy raise.

Default ``r`` (:data:`DEFAULT_R_WEIGHT` = 1): on ``paper_matched`` under Lucerne 260 at zero
delay the unsaturated, unquantised LQR force then peaks at 8.2 kN. That is of the order of
``EnvConfig().force_max`` = 10 kN, so with the default action set the LQR never saturates at zero
delay. For comparison, r = 0.3 gives 10.1 kN and r = 10 gives 5.5 kN. ``tests/test_lqr.py`` checks
this figure.

Rollout
-------
:func:`lqr_policy_rollout` runs one episode of the JAX environment. How the LQR force becomes
the command is the controller's ``force`` mode (:data:`FORCE_MODES`):

* ``"levels"`` (the default): the same discrete action set as the learners. The LQR force,
  clipped to ``force_max``, is rounded to the nearest of ``params.force_levels`` and sent as
  that action index.
* ``"continuous"``: the LQR force clipped to ``[-force_max, force_max]`` is commanded as it is
  [N], with no rounding to levels. It goes through the env's own ``step`` (delay line, plant,
  reward, info) by :func:`step_force`, which only swaps the looked-up force level for it, so it
  does not need a continuous-action env.

The state is known exactly (full state feedback). With a delay of ``d`` steps, the command
issued now acts ``d`` steps later. With ``predictor=True`` the controller predicts the state at
that time. It rolls ``phi, gamma_f`` forward through the ``d``
commands already in the delay line, with zero ground motion in the prediction because the
future earthquake is unknown::

    x_hat = phi^d x + sum_{j<d} phi^(d-1-j) gamma_f p_j        (p_j acts j+1 steps from now)

and commands ``-K x_hat``. This is the exact state ``d`` steps ahead when there is no ground
motion. ``predictor=False`` commands ``-K x`` from the current state. The prediction is the
env's own (:meth:`jaxrl_delay.envs.structural.Env.predicted_state`): ``phi^d`` and the ``phi^k gamma_f`` rows
are built per delay into the params (in float64, by :func:`jaxrl_delay.envs.structural.prediction_operators`),
so one program serves every delay and vmap over params with different delays works.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg

from ..envs.structural import Env, EnvConfig, EnvParams, prediction_operators
from ..physics.structure import Structure, discretise

__all__ = [
    "DEFAULT_R_WEIGHT",
    "FORCE_MODES",
    "LQRController",
    "lqr_weights",
    "lqr_gain",
    "make_lqr",
    "predict_state",
    "step_force",
    "make_rollout",
    "lqr_policy_rollout",
]

# Dimensionless force weight r (see the module docstring).
DEFAULT_R_WEIGHT = 1.0

# How the LQR force becomes the command (see "Rollout" in the module docstring): rounded to the
# nearest of the env's force levels, or clipped to +-force_max and applied as it is.
FORCE_MODES = ("levels", "continuous")


def _check_force(force, where: str) -> str:
    if force not in FORCE_MODES:
        raise ValueError(f"{where}: force must be one of {FORCE_MODES}, got {force!r}")
    return force


@dataclasses.dataclass(frozen=True)
class LQRController:
    """A state-feedback law ``f = -gain @ x_hat`` with its prediction model.

    Attributes:
        gain: (2n,) [N per state unit: N/m for displacements, N s/m for velocities].
        phi: (2n, 2n) one control step's state transition (float64).
        gamma_f: (2n,) one control step's response to a held unit force [per N] (float64).
        force_max: saturation [N].
        force: ``"levels"`` (the clipped force rounded to the nearest env force level) or
            ``"continuous"`` (the clipped force itself); see :data:`FORCE_MODES`.
    """

    gain: np.ndarray
    phi: np.ndarray
    gamma_f: np.ndarray
    force_max: float
    force: str = "levels"

    def __post_init__(self):
        for name in ("gain", "phi", "gamma_f"):
            value = np.array(getattr(self, name), dtype=np.float64, copy=True)
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        n2 = self.phi.shape[0]
        if self.phi.shape != (n2, n2) or self.gain.shape != (n2,) or self.gamma_f.shape != (n2,):
            raise ValueError(
                f"LQRController: need gain (2n,), phi (2n, 2n), gamma_f (2n,); got "
                f"{self.gain.shape}, {self.phi.shape}, {self.gamma_f.shape}"
            )
        force_max = float(self.force_max)
        if not (math.isfinite(force_max) and force_max >= 0):
            raise ValueError(f"LQRController.force_max: must be non-negative [N], got {self.force_max!r}")
        object.__setattr__(self, "force_max", force_max)
        _check_force(self.force, "LQRController")

    @property
    def closed_loop(self) -> np.ndarray:
        """phi - gamma_f gain^T, the delay-free closed-loop transition."""
        return self.phi - np.outer(self.gamma_f, self.gain)

    @property
    def spectral_radius(self) -> float:
        return float(np.abs(np.linalg.eigvals(self.closed_loop)).max())


def lqr_weights(structure: Structure, q_weights: Sequence[float] = (1.0, 1.0), r_weight: float | None = None):
    """The (Q, R) of the module docstring: Q (2n, 2n) [N^2/m^2, N^2 s^2/m^2], R [-]."""
    q_u, q_v = (float(q) for q in q_weights)
    r = DEFAULT_R_WEIGHT if r_weight is None else float(r_weight)
    if not (math.isfinite(q_u) and math.isfinite(q_v) and q_u >= 0 and q_v >= 0 and q_u + q_v > 0):
        raise ValueError(f"lqr.q_weights: need two non-negative weights, not both zero, got {q_weights!r}")
    if not (math.isfinite(r) and r > 0):
        raise ValueError(f"lqr.r_weight: must be positive, got {r_weight!r}")
    n = structure.n_dof
    m = structure.monitored
    flex = np.linalg.solve(structure.stiffness, structure.actuator)[m]
    if not flex > 0:
        raise ValueError(
            "lqr: the actuator does not push the monitored floor statically in its own direction "
            f"(flexibility {flex!r}); the weights' reference stiffness is undefined"
        )
    k_ref = 1.0 / flex
    omega_1 = float(structure.natural_frequencies[0])
    q = np.zeros((2 * n, 2 * n))
    q[m, m] = q_u * k_ref**2
    q[n + m, n + m] = q_v * k_ref**2 / omega_1**2
    return q, r


def lqr_gain(
    structure: Structure,
    control_dt: float,
    q_weights: Sequence[float] = (1.0, 1.0),
    r_weight: float | None = None,
    interpolation: str = "linear",
) -> np.ndarray:
    """Discrete LQR gain K (2n,) with ``f = -K x`` on the exact model of one control step.

    ``interpolation`` only affects the ground-motion terms of the model, not ``phi`` or
    ``gamma_f``. It is accepted so callers can pass the env's setting through.
    """
    model = discretise(structure, control_dt, interpolation)
    q, r = lqr_weights(structure, q_weights, r_weight)
    b = model.gamma_f[:, None]
    p = scipy.linalg.solve_discrete_are(model.phi, b, q, np.array([[r]]))
    gain = np.linalg.solve(np.array([[r]]) + b.T @ p @ b, b.T @ p @ model.phi)
    return gain[0]


def make_lqr(structure: Structure, env_config: EnvConfig, *, force: str = "levels", **kw) -> LQRController:
    """An LQR controller for ``structure`` at ``env_config``'s control step and force limit.

    ``force`` is the command mode (:data:`FORCE_MODES`): ``"levels"`` rounds the clipped LQR
    force to the nearest of ``env_config.levels``, ``"continuous"`` commands the clipped force
    itself. Either way ``force_max`` is the largest |level|. ``kw`` goes to :func:`lqr_gain`
    (``q_weights``, ``r_weight``, ``interpolation``; the last defaults to the env's
    ``ground_interpolation``).
    """
    _check_force(force, "make_lqr")
    kw.setdefault("interpolation", env_config.ground_interpolation)
    gain = lqr_gain(structure, env_config.control_dt, **kw)
    model = discretise(structure, env_config.control_dt, kw["interpolation"])
    force_max = float(np.abs(env_config.levels).max())
    return LQRController(gain=gain, phi=model.phi, gamma_f=model.gamma_f, force_max=force_max, force=force)


# --------------------------------------------------------------------------------------
# Prediction and rollout (JAX)
# --------------------------------------------------------------------------------------


def predict_state(x, pending, phi, gamma_f, delay, d_max: int):
    """State ``delay`` steps ahead of ``x`` after the ``pending`` commands, with no ground motion.

    ``pending`` (d_max,): entry j acts during the (j+1)-th step from now (as
    :func:`jaxrl_delay.envs.delay.pending` returns it); entries j >= delay are ignored. Host-side
    (``delay`` concrete), with the operators the env builds into its params
    (:func:`jaxrl_delay.envs.structural.prediction_operators`); inside a rollout use
    :meth:`jaxrl_delay.envs.structural.Env.predicted_state`.
    """
    phi_d, g = prediction_operators(phi, gamma_f, int(delay), d_max)
    return phi_d @ np.asarray(x, np.float64) + np.asarray(pending, np.float64) @ g


def step_force(env: Env, state, force, params: EnvParams):
    """``env.step`` with the commanded force ``force`` [N] instead of an action index.

    The env looks the command up as ``params.force_levels[action]``; here every level is replaced
    by ``force`` and action 0 is taken, so the delay line, the plant, the reward and the info are
    the env's own. A continuous-action env gets ``force / force_max`` as its action (it commands
    ``clip(a, -1, 1) * force_max``); ``force`` is applied as given (clip it first), also in a
    residual env, whose base law is switched off here.
    """
    if env.action_dim:  # a continuous env takes the force as a fraction of its cap
        fraction = force / jnp.maximum(params.force_max, jnp.finfo(params.force_max.dtype).tiny)
        params = params.replace(base_gain=jnp.zeros_like(params.base_gain))
        return env.step(None, state, jnp.reshape(fraction, (env.action_dim,)), params)
    levels = jnp.full_like(params.force_levels, force)
    return env.step(None, state, 0, params.replace(force_levels=levels))


def make_rollout(env: Env, controller: LQRController, predictor: bool = True, force: str | None = None):
    """A pure JAX function ``params -> info histories`` (each (T, ...)) for one episode.

    ``force`` (default: ``controller.force``) picks the command mode of :data:`FORCE_MODES`.
    It can be jitted and vmapped over params, including params with different delays.
    """
    predictor = bool(predictor)
    mode = _check_force(controller.force if force is None else force, "make_rollout")

    def rollout(params: EnvParams):
        dtype = params.phi.dtype
        gain = jnp.asarray(controller.gain, dtype)
        levels = params.force_levels
        f_max = jnp.asarray(controller.force_max, dtype)
        _, state = env.reset(jax.random.PRNGKey(0), params)

        def body(state, _):
            # The predictor is the env's own (the plant's exact model, built into params).
            x = env.predicted_state(state.x, state.line, params) if predictor else state.x
            command = jnp.clip(-gain @ x, -f_max, f_max)
            if mode == "continuous":
                _, state, _, _, _, info = step_force(env, state, command, params)
            else:
                action = jnp.argmin(jnp.abs(levels - command))
                _, state, _, _, _, info = env.step(None, state, action, params)
            return state, info

        _, info = jax.lax.scan(body, state, None, length=env.episode_steps)
        return info

    return rollout


def lqr_policy_rollout(env: Env, params: EnvParams, controller: LQRController, predictor: bool = True,
                       force: str | None = None) -> dict:
    """One episode under the LQR law; numpy histories with env.step's info keys.

    ``force`` (default: ``controller.force``): ``"levels"`` (quantised) or ``"continuous"``
    (clipped only); see :data:`FORCE_MODES`.

    Each history is (T, ...). Params stacked along a leading run axis (e.g.
    :func:`jaxrl_delay.envs.structural.stack_params`) run in one vmapped call and give (R, T, ...).
    """
    fn = make_rollout(env, controller, predictor, force)
    batched = np.ndim(params.delay) == 1
    if np.ndim(params.delay) > 1:
        raise ValueError(f"lqr_policy_rollout: params.delay must be a scalar or 1-D, got shape {np.shape(params.delay)}")
    fn = jax.jit(jax.vmap(fn) if batched else fn)
    info = fn(params)
    return {k: np.asarray(v) for k, v in info.items()}
