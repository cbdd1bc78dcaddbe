"""Tests for jaxrl_delay.envs.response_filter: the impulse probe and the reflexive gamma function.

The probe is checked against the closed-form response of an SDOF oscillator to a unit force held
over one control step. The filter is checked against the analytic envelope.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxrl_delay.envs import response_filter as RF
from jaxrl_delay.envs import structural as E
from jaxrl_delay.learn import targets
from jaxrl_delay.physics import presets as S
from jaxrl_delay.physics.ground_motion import GroundMotion

DT = 0.01
MASS = 2000.0
PERIOD = 0.285
DELAYS = (0, 5, 30)
CASES = {"critical": 1.0, "light": 0.01}

# Any non-zero motion will do: the probe replaces the ground motion by zeros. It is only needed
# because make_params computes the reward normalisers from it.
MOTION = GroundMotion(DT, np.sin(0.1 * np.arange(1000)), "sine")


# --------------------------------------------------------------------------------------
# Closed-form SDOF responses
# --------------------------------------------------------------------------------------


def step_response(t, m, omega, zeta):
    """Displacement [m] under a unit force (1 N) switched on at t = 0, from rest; 0 for t <= 0."""
    t = np.asarray(t, dtype=np.float64)
    out = np.zeros_like(t)
    on = t > 0
    tt = t[on]
    k = m * omega**2
    if zeta < 1.0:
        root = math.sqrt(1.0 - zeta**2)
        wd = omega * root
        out[on] = (1.0 - np.exp(-zeta * omega * tt) * (np.cos(wd * tt) + zeta / root * np.sin(wd * tt))) / k
    elif zeta == 1.0:
        out[on] = (1.0 - np.exp(-omega * tt) * (1.0 + omega * tt)) / k
    else:
        raise NotImplementedError("overdamped closed form not needed here")
    return out


def analytic_probe(n, delay, m, omega, zeta, dt=DT):
    """Entry j: displacement at the end of step j, (j + 1) dt, with 1 N held over [delay dt, (delay + 1) dt]."""
    j = np.arange(n)
    t = (j + 1 - delay) * dt
    return step_response(t, m, omega, zeta) - step_response(t - dt, m, omega, zeta)


def _setup(zeta, delay, dtype=jnp.float32):
    structure = S.sdof_from_period(MASS, PERIOD, zeta)
    config = E.EnvConfig(control_dt=DT)
    env = E.make_env(structure, config)
    params = E.make_params(structure, MOTION, config, delay_s=delay * DT, dtype=dtype)
    return structure, env, params


def _omega():
    return 2.0 * math.pi / PERIOD


# --------------------------------------------------------------------------------------
# The probe
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("delay", DELAYS)
@pytest.mark.parametrize("case", sorted(CASES))
def test_impulse_response_matches_closed_form(case, delay):
    zeta = CASES[case]
    _, env, params = _setup(zeta, delay)
    n = 1200 if case == "light" else 120
    probe = RF.impulse_response(env, params, n)
    exact = analytic_probe(n, delay, MASS, _omega(), zeta)
    assert probe.dtype == np.float64 and probe.shape == (n,)
    scale = np.abs(exact).max()
    np.testing.assert_allclose(probe, exact, rtol=0, atol=1e-5 * scale)
    # Nothing moves before the command leaves the delay line; it moves during step `delay`.
    assert np.all(probe[:delay] == 0.0)
    assert probe[delay] != 0.0


def test_impulse_response_float64_is_exact():
    with jax.enable_x64(True):
        _, env, params = _setup(0.01, 5, dtype=jnp.float64)
        probe = RF.impulse_response(env, params, 1500)
    exact = analytic_probe(1500, 5, MASS, _omega(), 0.01)
    np.testing.assert_allclose(probe, exact, rtol=0, atol=1e-10 * np.abs(exact).max())


def test_impulse_response_ignores_ground_motion_and_force_levels():
    # A stronger motion and other force levels change nothing: the probe uses 0 / 1 N and no ground.
    structure = S.preset("paper_matched")
    config = E.EnvConfig(force_max=5e3, n_actions=3)
    env = E.make_env(structure, config)
    p1 = E.make_params(structure, MOTION, config, delay_s=0.05)
    loud = GroundMotion(DT, 10.0 * np.cos(0.3 * np.arange(1000)), "loud")
    p2 = E.make_params(structure, loud, E.EnvConfig(), delay_s=0.05)
    np.testing.assert_array_equal(RF.impulse_response(env, p1, 200), RF.impulse_response(env, p2, 200))


def test_impulse_response_rejects_batched_params():
    _, env, params = _setup(0.01, 0)
    batched = E.stack_params([params, params])
    with pytest.raises(ValueError, match="one environment"):
        RF.impulse_response(env, batched, 10)
    with pytest.raises(ValueError, match="n_steps"):
        RF.impulse_response(env, params, 0)


# --------------------------------------------------------------------------------------
# The filter against the analytic envelope
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("delay", DELAYS)
def test_filter_light_damping(delay):
    zeta = 0.01
    omega = _omega()
    _, env, params = _setup(zeta, delay)
    f = RF.build_filter(env, params)
    exact = np.abs(analytic_probe(4000, delay, MASS, omega, zeta))
    assert f.start_index == delay
    assert abs(f.peak_index - int(np.argmax(exact))) <= 1
    # Peak envelope exp(-zeta omega t): it falls to 15 % ln(1/0.15)/(zeta omega) after the peak.
    period_steps = PERIOD / DT
    expected_cut = f.peak_index + math.log(1.0 / 0.15) / (zeta * omega * DT)
    assert abs(f.length - expected_cut) <= period_steps, (f.length, expected_cut)
    w = f.weights
    assert w.dtype == np.float64 and w.shape == (f.length,)
    assert w.max() == 1.0 and w[f.peak_index] == 1.0
    assert np.all(w[: delay] == 0.0)
    assert np.all(w[f.peak_index :] >= 0.15)
    assert f.after_cut_value < 0.15 and f.after_cut_value > 0.14
    # Between the peaks the weights are the envelope, not the oscillation: they decay smoothly
    # and match exp(-zeta omega t) closely.
    tail = w[f.peak_index :]
    assert np.all(np.diff(tail) <= 1e-12)
    t = np.arange(tail.size) * DT
    np.testing.assert_allclose(tail, np.exp(-zeta * omega * t), atol=0.01)
    # The weights sum to hundreds, as DESIGN.md warns.
    assert 300 < f.total < 500


@pytest.mark.parametrize("delay", DELAYS)
def test_filter_critical_damping(delay):
    omega = _omega()
    _, env, params = _setup(1.0, delay)
    f = RF.build_filter(env, params)
    exact = np.abs(analytic_probe(400, delay, MASS, omega, 1.0))
    exact /= exact.max()
    peak = int(np.argmax(exact))
    cut = peak + 1 + int(np.argmax(exact[peak + 1 :] < 0.15))
    assert f.start_index == delay
    assert abs(f.peak_index - peak) <= 1
    assert f.length == cut
    # A single hump: the envelope is the response itself, the t e^{-omega t}-like shape.
    np.testing.assert_allclose(f.weights, exact[:cut], atol=1e-5)
    np.testing.assert_allclose(f.after_cut_value, exact[cut], atol=1e-5)
    assert f.after_cut_value < 0.15
    assert f.weights.max() == 1.0
    # The shape of the continuous pulse response, (t e^{-omega t})' integrated over one step, falls
    # to 15 % of its peak about 4.4/omega after the start (x e^{1-x} = 0.15 at x = 4.4).
    assert abs((f.length - delay) * DT - 4.4 / omega) < 2 * DT


def test_filter_paper_preset_heavy_damping_with_oscillation():
    # zeta = 0.994: the second peak is ~1e-13 of the first, 46 steps later. The geometric envelope
    # follows the fast decay; a straight line between the two peaks would not.
    structure = S.preset("paper")
    config = E.EnvConfig()
    env = E.make_env(structure, config)
    params = E.make_params(structure, MOTION, config)
    f = RF.build_filter(env, params)
    probe = np.abs(RF.impulse_response(env, params, 60))
    probe /= probe.max()
    first_below = f.peak_index + 1 + int(np.argmax(probe[f.peak_index + 1 :] < 0.15))
    assert f.length == first_below
    assert f.length < 10
    linear = RF.build_filter(env, params, interpolation="linear")
    assert linear.length > 30  # the literal straight-line reading; kept as an option


def test_filter_too_short_probe_raises():
    _, env, params = _setup(0.01, 5)
    # 300 steps: several peaks resolved, envelope still ~0.5; the last partial half-cycle must not
    # be mistaken for a decay.
    with pytest.raises(ValueError, match="raise the probe length"):
        RF.build_filter(env, params, max_steps=300)
    # The command has not even arrived.
    _, env, params = _setup(0.01, 30)
    with pytest.raises(ValueError, match="probe length"):
        RF.build_filter(env, params, max_steps=20)
    # Still rising at the end.
    with pytest.raises(ValueError, match="raise the probe length"):
        RF.build_filter(env, params, max_steps=33)


def test_default_probe_is_long_enough_for_presets():
    for name in S.PRESETS:
        structure = S.preset(name)
        config = E.EnvConfig()
        env = E.make_env(structure, config)
        for delay_s in (0.0, 5.0):
            params = E.make_params(structure, MOTION, config, delay_s=delay_s)
            f = RF.build_filter(env, params)
            delay = int(round(delay_s / config.control_dt))
            assert f.start_index == delay
            assert f.peak_index > delay - 1
            assert f.length <= RF.default_probe_steps(params)
            # The filter feeds the filtered target directly.
            spec = targets.filtered(f.weights, f.length + 1, after_cut_value=f.after_cut_value)
            assert int(spec.bootstrap_offset) == f.length


# --------------------------------------------------------------------------------------
# The envelope on synthetic signals
# --------------------------------------------------------------------------------------


def test_envelope_of_damped_cosine_is_its_exponential():
    t = np.arange(3000) * DT
    sigma, wd = 0.3, 2 * math.pi / 0.4
    signal = np.exp(-sigma * t) * np.cos(wd * t)
    f = RF.reflexive_gamma(signal, threshold=0.2)
    assert f.start_index == 0 and f.peak_index == 0
    # Peaks of |cos| at multiples of 0.2 s lie on the grid exactly, so the geometric envelope is exact.
    np.testing.assert_allclose(f.weights, np.exp(-sigma * t[: f.length]), rtol=1e-9)
    # exp(-0.3 t) < 0.2 from t = ln(5)/0.3 = 5.365 s on: first at step 537.
    assert f.length == 537
    assert f.weights[-1] >= 0.2 > f.after_cut_value


def test_envelope_rules():
    # Rise (with leading zeros) is kept; after the last peak a falling tail is followed.
    r = np.array([0.0, 0.0, 0.5, 2.0, 1.0, 1.5, 0.9, 0.2, 0.1])
    env = RF.peak_envelope(r, "linear")
    np.testing.assert_allclose(env, [0, 0, 0.5, 2.0, 1.75, 1.5, 0.9, 0.2, 0.1])
    f = RF.reflexive_gamma(r, threshold=0.3, interpolation="linear")
    assert (f.start_index, f.peak_index, f.length) == (2, 3, 7)
    np.testing.assert_allclose(f.weights, np.array([0, 0, 0.5, 2.0, 1.75, 1.5, 0.9]) / 2.0)
    assert f.after_cut_value == pytest.approx(0.1)
    # Geometric interpolation between the two peaks.
    env = RF.peak_envelope(r)
    assert env[4] == pytest.approx(math.sqrt(2.0 * 1.5))
    # A tail that rises again (an unresolved next peak) is undefined, not a cut.
    r2 = np.array([0.0, 1.0, 0.5, 0.1, 0.3])
    assert np.isnan(RF.peak_envelope(r2)[2:]).all()
    with pytest.raises(ValueError, match="raise the probe length"):
        RF.reflexive_gamma(r2, threshold=0.2)
    # A peak at index 0 (zero delay, peak within the first step) counts.
    f = RF.reflexive_gamma(np.array([1.0, 0.5, 0.05]), threshold=0.1)
    assert (f.peak_index, f.length) == (0, 2)
    # Sign does not matter.
    f_neg = RF.reflexive_gamma(-r, threshold=0.3, interpolation="linear")
    np.testing.assert_array_equal(f_neg.weights, RF.reflexive_gamma(r, 0.3, "linear").weights)


def test_reflexive_gamma_validation():
    with pytest.raises(ValueError, match="all zeros"):
        RF.reflexive_gamma(np.zeros(10))
    with pytest.raises(ValueError, match="threshold"):
        RF.reflexive_gamma(np.ones(10), threshold=0.0)
    with pytest.raises(ValueError, match="threshold"):
        RF.reflexive_gamma(np.ones(10), threshold=1.5)
    with pytest.raises(ValueError, match="interpolation"):
        RF.reflexive_gamma(np.array([0, 1.0, 0.0]), interpolation="cubic")
    with pytest.raises(ValueError, match="finite"):
        RF.reflexive_gamma(np.array([0, np.nan, 0.0]))
    f = RF.reflexive_gamma(np.array([0.0, 1.0, 0.0]))
    assert f.weights.flags.writeable is False
    assert f.length == 2
