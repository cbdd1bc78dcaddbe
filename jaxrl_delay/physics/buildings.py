"""Benchmark buildings as data: lumped linear shear models with several control devices.

Units are SI: mass [kg], stiffness [N/m], damping [N s/m], length [m], force [N], ground
acceleration [m/s^2]; frequencies are in Hz where a name ends in ``_hz`` and in rad/s (circular)
where it says ``omega``.

Equation of motion, in floor displacements u [m] relative to the ground::

    M u'' + C u' + K u = -M r ag + D f

``r`` is the ground influence vector (ones for a shear building), ``D`` the device placement
matrix (column j is the force on each floor per newton of device j's force) and ``f`` the device
forces [N]. Floor 1 is the first floor above the ground; story i joins floor i-1 (or the ground)
to floor i. A device in story i pushes floor i by +f and floor i-1 by -f (its reaction on the
ground is not a floor force), so its stroke is the story drift u_i - u_{i-1}.

Presets (:func:`benchmark_building`):

* ``ohtori_3story``, ``ohtori_9story``, ``ohtori_20story``: the linear benchmark buildings of
  Ohtori, Christenson, Spencer & Dyke (2004), "Benchmark control problems for seismically
  excited nonlinear buildings", J. Eng. Mech. 130(4), reduced to lumped shear models: the
  published whole-building seismic floor masses, story stiffnesses fitted
  (:func:`fit_story_stiffness`) to the published first three natural frequencies, and 2 %
  Rayleigh damping in modes 1 and 2.
* ``eight_story``: the 8-story shear building widely used in the structural-control literature
  (not an Ohtori benchmark), with its published floor mass, story stiffness and story damping.

Users' own models: :func:`building_from_matrices` (M, K, C from files) and
:class:`StateSpaceModel` (a reduced-order continuous state space).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from os import PathLike
from pathlib import Path
from typing import Sequence

import numpy as np
import scipy.io
import scipy.linalg
import scipy.optimize

from .ground_motion import STANDARD_GRAVITY
from .structure import Structure, shear_building

__all__ = [
    "BENCHMARK_BUILDINGS",
    "DEFAULT_FORCE_CAP",
    "Building",
    "StateSpaceModel",
    "benchmark_building",
    "benchmark_fit_residuals",
    "building_from_matrices",
    "devices_matrix",
    "fit_story_stiffness",
    "rayleigh_coefficients",
]

DEFAULT_FORCE_CAP = 1.0e6  # N per device: this project's assumption, not a benchmark figure


# --------------------------------------------------------------------------------------
# Validation helpers: every message names the field (or file and key) and the value.
# --------------------------------------------------------------------------------------


def _show(value) -> str:
    return np.array2string(np.asarray(value), threshold=16, precision=6)


def _as_array(label: str, value) -> np.ndarray:
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{label}: must be numeric, got {value!r} ({err})") from None
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{label}: must be finite, got {_show(array)}")
    return array


def _check_square(label: str, value) -> np.ndarray:
    array = _as_array(label, value)
    if array.ndim != 2 or array.shape[0] != array.shape[1] or array.shape[0] == 0:
        raise ValueError(f"{label}: expected a non-empty square matrix, got shape {array.shape}")
    return array


def _check_matrix(label: str, value, n: int, *, semidefinite: bool = False) -> np.ndarray:
    """A finite symmetric (n, n) matrix, positive definite (or semi-definite)."""
    array = _check_square(label, value)
    if array.shape != (n, n):
        raise ValueError(f"{label}: expected shape ({n}, {n}), got {array.shape}")
    scale = max(np.abs(array).max(), np.finfo(float).tiny)
    if not np.allclose(array, array.T, rtol=1e-9, atol=1e-12 * scale):
        raise ValueError(f"{label}: must be symmetric, got {_show(array)}")
    eigenvalues = np.linalg.eigvalsh(array)
    if semidefinite:
        if eigenvalues.min() < -1e-9 * scale:
            raise ValueError(
                f"{label}: must be positive semi-definite, got eigenvalues {_show(eigenvalues)}"
            )
    elif eigenvalues.min() <= 0:
        what = "diagonal" if np.count_nonzero(array - np.diag(np.diag(array))) == 0 else "eigenvalues"
        shown = np.diag(array) if what == "diagonal" else eigenvalues
        raise ValueError(f"{label}: must be positive definite, got {what} {_show(shown)}")
    return array


def _check_vector(label: str, value, size: int, *, positive: bool = False) -> np.ndarray:
    array = _as_array(label, value)
    if array.shape != (size,):
        raise ValueError(f"{label}: expected shape ({size},), got {array.shape}: {_show(array)}")
    if positive and np.any(array <= 0):
        raise ValueError(f"{label}: must be positive, got {_show(array)}")
    return array


def _read_only(array: np.ndarray) -> np.ndarray:
    array = np.array(array, dtype=np.float64)
    array.setflags(write=False)
    return array


# --------------------------------------------------------------------------------------
# Damping, devices and the stiffness fit
# --------------------------------------------------------------------------------------


def rayleigh_coefficients(omega_i: float, omega_j: float, zeta: float) -> tuple[float, float]:
    """Return (a0 [1/s], a1 [s]) of C = a0 M + a1 K with damping ratio ``zeta`` [-] at ``omega_i``
    and ``omega_j`` [rad/s].

    C = a0 M + a1 K damps a mode of circular frequency w by zeta(w) = a0 / (2 w) + a1 w / 2;
    setting zeta(omega_i) = zeta(omega_j) = zeta gives a0 = 2 zeta wi wj / (wi + wj) and
    a1 = 2 zeta / (wi + wj). Modes between the two are damped less, modes outside more.
    """
    wi, wj, zeta = float(omega_i), float(omega_j), float(zeta)
    for label, value in (("omega_i", wi), ("omega_j", wj)):
        if not math.isfinite(value) or value <= 0:
            raise ValueError(f"rayleigh.{label}: must be positive and finite, got {value!r}")
    if not math.isfinite(zeta) or zeta < 0:
        raise ValueError(f"rayleigh.zeta: must be non-negative and finite, got {zeta!r}")
    return 2.0 * zeta * wi * wj / (wi + wj), 2.0 * zeta / (wi + wj)


def devices_matrix(n_floors: int, devices_per_story: Sequence[int]) -> np.ndarray:
    """Placement matrix D, shape (n_floors, n_devices), from a device count per story.

    Story i (1-based) joins floor i-1 (or the ground) to floor i; each of its devices is a column
    with +1 at floor i and -1 at floor i-1 (nothing for the ground). Zero counts are allowed; a
    story with two devices gives two identical columns, so each device keeps its own force and cap.
    """
    if isinstance(n_floors, bool) or int(n_floors) != n_floors or n_floors < 1:
        raise ValueError(f"building.n_floors: must be a positive integer, got {n_floors!r}")
    n = int(n_floors)
    counts = list(devices_per_story)
    if len(counts) != n:
        raise ValueError(
            f"building.devices_per_story: need one count per story ({n}), got {len(counts)}: {counts}"
        )
    for story, count in enumerate(counts, start=1):
        if isinstance(count, bool) or not float(count).is_integer() or count < 0:
            raise ValueError(
                f"building.devices_per_story: story {story} must have a non-negative integer "
                f"count, got {count!r} in {counts}"
            )
    columns = []
    for story, count in enumerate(counts):
        column = np.zeros(n)
        column[story] = 1.0
        if story > 0:
            column[story - 1] = -1.0
        columns.extend([column] * int(count))
    return np.stack(columns, axis=1) if columns else np.zeros((n, 0))


def _shear_frequencies_hz(floor_masses: np.ndarray, story_stiffnesses: np.ndarray) -> np.ndarray:
    # shear_building assembles K; zero damping keeps the eigen-problem the undamped one.
    structure = shear_building(floor_masses, story_stiffnesses, damping_ratio=0.0)
    return structure.natural_frequencies / (2.0 * np.pi)


def _bernstein_basis(s: np.ndarray, degree: int) -> np.ndarray:
    """Bernstein polynomials b_{j,d}(s) = C(d, j) s^j (1 - s)^(d - j), shape (len(s), d + 1)."""
    return np.stack(
        [math.comb(degree, j) * s**j * (1.0 - s) ** (degree - j) for j in range(degree + 1)], axis=1
    )


def _log_stiffness_profile(n_stories: int, n_targets: int):
    """Return (log_k(params), lower bounds) of the parametrisation ``fit_story_stiffness`` fits."""
    if n_targets == n_stories:  # as many unknowns as equations: each log k_i is a parameter
        return (lambda params: params), np.full(n_stories, -np.inf)
    if n_targets == 1:  # one frequency fixes one number: a uniform stiffness
        return (lambda params: np.full(n_stories, params[0])), np.array([-np.inf])
    degree = n_targets - 2
    basis = _bernstein_basis(np.linspace(0.0, 1.0, n_stories - 1), degree)

    def log_k(params):
        # params = [log k_2, log(k_1 / k_2), steps...]; the Bernstein coefficients start at log k_2
        # and go down by the non-negative steps, which makes the profile non-increasing.
        coefficients = params[0] - np.concatenate([[0.0], np.cumsum(params[2:])])
        return np.concatenate([[params[0] + params[1]], basis @ coefficients])

    return log_k, np.concatenate([[-np.inf, -np.inf], np.zeros(degree)])


def fit_story_stiffness(
    floor_masses: Sequence[float], target_frequencies_hz: Sequence[float]
) -> tuple[np.ndarray, float]:
    """Fit a shear building's story stiffnesses [N/m] to its first natural frequencies [Hz].

    Returns ``(story_stiffnesses, residual)``, the residual being the largest relative error
    ``max |f_i / target_i - 1|`` over the targets. The fit is ``scipy.optimize.least_squares`` on
    ``log f_i - log target_i`` from a fixed start (a uniform stiffness with the first target
    frequency), so it is deterministic. Log-frequencies weigh every target alike; log-stiffnesses
    keep every stiffness positive.

    With n stories and m targets (m <= n):

    * m == n: the n log-stiffnesses are solved for directly. The solution need not be unique (the
      Ohtori 3-story has two); the uniform start picks one.
    * m == 1: a uniform stiffness.
    * m < n, m >= 2: the first story has its own stiffness (parameter log(k_1 / k_2)) and stories
      2..n follow a smooth profile: log k is a Bernstein polynomial of degree m - 2 in the
      normalised index s of stories 2..n (0 at story 2, 1 at the roof story), with coefficients
      that start at log k_2 and only step down (the m - 2 steps are bounded below by zero), so
      the stiffness does not increase with height above the first story. For m = 3 that is a
      log-linear profile above a free first story.

    Why a free first story: the first story differs from the others (in the 9- and 20-story
    benchmarks it is 5.49 m tall against 3.96 m). A smooth non-increasing profile through all
    stories (log-quadratic, three parameters) misses the 9- and 20-story frequencies by 3.4 % and
    2.1 %; unconstrained it fits the 9-story only with a bulge (the stiffness rising nearly seven-fold
    to mid-height) and still misses the 20-story by 2.1 %. The free first story fits all three
    benchmarks to rounding (the stiffness above story 1 then decreases without the bound being
    active), with the first story about 4 to 7 times softer than the second.
    """
    masses = _as_array("fit.floor_masses", floor_masses)
    targets = _as_array("fit.target_frequencies_hz", target_frequencies_hz)
    if masses.ndim != 1 or masses.size == 0 or np.any(masses <= 0):
        raise ValueError(f"fit.floor_masses: need positive masses [kg], got {_show(masses)}")
    if targets.ndim != 1 or targets.size == 0 or np.any(targets <= 0) or np.any(np.diff(targets) <= 0):
        raise ValueError(
            f"fit.target_frequencies_hz: need positive, strictly increasing frequencies, "
            f"got {_show(targets)}"
        )
    n, m = masses.size, targets.size
    if m > n:
        raise ValueError(
            f"fit.target_frequencies_hz: a {n}-story shear building has {n} frequencies, got {m} targets"
        )
    log_k, lower = _log_stiffness_profile(n, m)
    # f scales with sqrt(k): the uniform stiffness whose first frequency is the first target.
    log_k_uniform = 2.0 * math.log(targets[0] / _shear_frequencies_hz(masses, np.ones(n))[0])
    start = np.zeros(lower.size)
    start[0] = log_k_uniform
    if m == n:
        start[:] = log_k_uniform

    def residuals(params):
        return np.log(_shear_frequencies_hz(masses, np.exp(log_k(params)))[:m] / targets)

    solution = scipy.optimize.least_squares(
        residuals, start, bounds=(lower, np.inf), xtol=1e-12, ftol=1e-12, gtol=1e-12
    )
    stiffnesses = np.exp(log_k(solution.x))
    frequencies = _shear_frequencies_hz(masses, stiffnesses)[:m]
    return stiffnesses, float(np.max(np.abs(frequencies / targets - 1.0)))


# --------------------------------------------------------------------------------------
# Building
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Building:
    """A linear building with several control devices.

    Attributes (arrays are float64 and read-only):
        mass: mass matrix M [kg], (n, n), symmetric positive definite.
        stiffness: stiffness matrix K [N/m], (n, n), symmetric positive definite.
        damping: damping matrix C [N s/m], (n, n), symmetric positive semi-definite.
        influence: ground influence vector r [-], (n,) (ones for a shear building).
        devices: placement matrix D [-], (n, n_devices): column j is the force on each floor per
            newton of device j's force (see :func:`devices_matrix`).
        force_caps: largest force of each device [N], (n_devices,), positive.
        story_heights: height of each story [m], (n,), positive, for drift ratios.
        name: a label for tables.
    """

    mass: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    influence: np.ndarray
    devices: np.ndarray
    force_caps: np.ndarray
    story_heights: np.ndarray
    name: str = ""

    def __post_init__(self):
        n = _check_square("building.mass", self.mass).shape[0]
        checked = {
            "mass": _check_matrix("building.mass", self.mass, n),
            "stiffness": _check_matrix("building.stiffness", self.stiffness, n),
            "damping": _check_matrix("building.damping", self.damping, n, semidefinite=True),
            "influence": _check_vector("building.influence", self.influence, n),
        }
        devices = _as_array("building.devices", self.devices)
        if devices.ndim != 2 or devices.shape[0] != n or devices.shape[1] == 0:
            raise ValueError(
                f"building.devices: expected shape ({n}, n_devices) with n_devices >= 1, "
                f"got {devices.shape}"
            )
        idle = np.flatnonzero(~np.any(devices != 0, axis=0))
        if idle.size:
            raise ValueError(f"building.devices: columns {idle.tolist()} are all zero (no force)")
        checked["devices"] = devices
        checked["force_caps"] = _check_vector(
            "building.force_caps", self.force_caps, devices.shape[1], positive=True
        )
        checked["story_heights"] = _check_vector(
            "building.story_heights", self.story_heights, n, positive=True
        )
        if not isinstance(self.name, str):
            raise ValueError(f"building.name: must be a string, got {self.name!r}")
        for field, value in checked.items():
            object.__setattr__(self, field, _read_only(value))

    @property
    def n_floors(self) -> int:
        return self.mass.shape[0]

    @property
    def n_devices(self) -> int:
        return self.devices.shape[1]

    @property
    def natural_frequencies_hz(self) -> np.ndarray:
        """Undamped natural frequencies [Hz], first to last."""
        eigenvalues = scipy.linalg.eigh(self.stiffness, self.mass, eigvals_only=True)
        return np.sqrt(eigenvalues) / (2.0 * np.pi)

    @property
    def damping_ratios(self) -> np.ndarray:
        """Modal damping ratios [-] from the undamped modes (exact for classical damping)."""
        eigenvalues, modes = scipy.linalg.eigh(self.stiffness, self.mass)
        return np.diag(modes.T @ self.damping @ modes) / (2.0 * np.sqrt(eigenvalues))

    @property
    def weight(self) -> float:
        """Seismic weight [N]: g r^T M r (g times the sum of the floor masses for a shear building)."""
        return float(STANDARD_GRAVITY * self.influence @ self.mass @ self.influence)

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (A, B, E) of x' = A x + B f + E ag, x = [u, u'] (2n,), f the device forces [N].

        A = [[0, I], [-M^-1 K, -M^-1 C]] [1/s, 1/s^2], B = [0; M^-1 D] (2n, n_devices) [1/kg],
        E = [0; -r] (2n,) [-] per m/s^2 of ground acceleration.
        """
        n = self.n_floors
        a = np.zeros((2 * n, 2 * n))
        a[:n, n:] = np.eye(n)
        a[n:, :n] = -np.linalg.solve(self.mass, self.stiffness)
        a[n:, n:] = -np.linalg.solve(self.mass, self.damping)
        b = np.zeros((2 * n, self.n_devices))
        b[n:] = np.linalg.solve(self.mass, self.devices)
        e = np.zeros(2 * n)
        e[n:] = -self.influence
        return a, b, e

    def interstory_drift_matrix(self) -> np.ndarray:
        """T (n, n) with story drifts d = T u [m]: d_1 = u_1, d_i = u_i - u_{i-1}.

        Drift ratios are d / story_heights. Device strokes are ``devices.T @ u``; for a device in
        story i that is the drift d_i.
        """
        return np.eye(self.n_floors) - np.eye(self.n_floors, k=-1)

    def structure(self) -> Structure:
        """The single-actuator :class:`Structure` with the same M, K and C, its actuator the first
        device's column and the roof monitored, so the existing tools (``discretise``,
        ``simulate``, the environment) can be reused. The other devices are left out.

        ``Structure`` takes the ground influence vector as all ones; a building with another
        ``influence`` is refused rather than silently changed.
        """
        if not np.all(self.influence == 1.0):
            raise ValueError(
                f"building.influence: structure() needs an all-ones influence vector "
                f"(Structure assumes r = 1), got {_show(self.influence)}"
            )
        return Structure(
            self.mass, self.stiffness, self.damping, self.devices[:, 0], monitored=-1, name=self.name
        )


def _force_caps(force_cap, n_devices: int) -> np.ndarray:
    caps = _as_array("building.force_caps", force_cap)
    if caps.ndim == 0:
        return np.full(n_devices, float(caps))
    if caps.shape != (n_devices,):
        raise ValueError(
            f"building.force_caps: need one cap [N] or one per device ({n_devices}), got {_show(caps)}"
        )
    return caps


# --------------------------------------------------------------------------------------
# Presets
# --------------------------------------------------------------------------------------

# Ohtori et al. (2004): floor masses [kg] (floor 1 first), first three natural frequencies [Hz],
# the benchmark's story heights [m] (elevations: 13 ft stories, an 18 ft first story in the 9- and
# 20-story) and the default devices per story.
_OHTORI = {
    "ohtori_3story": (
        (9.57e5, 9.57e5, 1.04e6),
        (0.99, 3.06, 5.83),
        (3.96,) * 3,
        (1,) * 3,  # this project's default: one device per story
    ),
    "ohtori_9story": (
        (1.01e6,) + (9.89e5,) * 7 + (1.07e6,),
        (0.443, 1.18, 2.05),
        (5.49,) + (3.96,) * 8,
        (1,) * 9,  # this project's default: one device per story
    ),
    "ohtori_20story": (
        (1.13e6,) + (1.10e6,) * 18 + (1.17e6,),
        (0.261, 0.753, 1.30),
        (5.49,) + (3.96,) * 19,
        (4, 2, 2) + (1,) * 17,  # the benchmark sample controller's 25 actuators
    ),
}
_OHTORI_DAMPING_RATIO = 0.02  # Rayleigh, modes 1 and 2

# The 8-story shear building: published per-floor mass, per-story stiffness and damping.
_EIGHT_STORY_MASS = 345.6e3  # kg
_EIGHT_STORY_STIFFNESS = 3.444e8  # N/m
_EIGHT_STORY_DAMPING = 2.937e6  # N s/m
_EIGHT_STORY_HEIGHT = 3.0  # m, not published; see benchmark_building
_EIGHT_STORY_DEVICES = (1, 1, 1, 0, 0, 0, 0, 0)  # this project's placement

BENCHMARK_BUILDINGS = ("ohtori_3story", "ohtori_9story", "ohtori_20story", "eight_story")


@functools.lru_cache(maxsize=None)
def _fitted_stiffness(name: str) -> tuple[tuple[float, ...], float]:
    masses, frequencies_hz, _, _ = _OHTORI[name]
    stiffness, residual = fit_story_stiffness(masses, frequencies_hz)
    return tuple(stiffness.tolist()), residual


def benchmark_fit_residuals() -> dict[str, float]:
    """Largest relative error of each fitted preset's first three frequencies [-].

    Only the Ohtori presets are fitted; ``eight_story`` uses its published values as they are.
    """
    return {name: _fitted_stiffness(name)[1] for name in _OHTORI}


def benchmark_building(
    name: str,
    devices_per_story: Sequence[int] | None = None,
    force_cap: float | Sequence[float] = DEFAULT_FORCE_CAP,
) -> Building:
    """A benchmark building as a lumped linear shear model.

    ``name`` is one of :data:`BENCHMARK_BUILDINGS`. ``devices_per_story`` replaces the preset's
    device layout; ``force_cap`` [N] is one cap for every device or one per device. Its default,
    1.0e6 N per device, is this project's assumption, not a benchmark figure.

    * ``ohtori_3story``: floor masses 9.57e5, 9.57e5, 1.04e6 kg; fitted to 0.99, 3.06, 5.83 Hz;
      story heights 3.96 m (the benchmark's elevations); one device per story (this project's
      default).
    * ``ohtori_9story``: 1.01e6 kg at floor 1, 9.89e5 kg at floors 2-8, 1.07e6 kg at floor 9;
      fitted to 0.443, 1.18, 2.05 Hz; story heights 5.49 m for story 1 and 3.96 m above (the
      benchmark's elevations); one device per story (this project's default).
    * ``ohtori_20story``: 1.13e6 kg at floor 1, 1.10e6 kg at floors 2-19, 1.17e6 kg at floor 20;
      fitted to 0.261, 0.753, 1.30 Hz; story heights 5.49 m for story 1 and 3.96 m above (the
      benchmark's elevations); the benchmark sample controller's 25 devices: 4 in story 1, 2 in
      stories 2 and 3, 1 in each of stories 4-20.

      The Ohtori stiffnesses come from :func:`fit_story_stiffness` (see
      :func:`benchmark_fit_residuals`) and the damping is 2 % Rayleigh in modes 1 and 2.
    * ``eight_story``: 345.6e3 kg per floor, 3.444e8 N/m and 2.937e6 N s/m per story (damping
      proportional to stiffness; f1 = 0.927 Hz, zeta1 = 2.5 %), used as published. Devices in
      stories 1, 2 and 3: this project's placement. Its story heights are not published; this
      model uses 3.0 m for every story. With uniform heights the drift ratio is the drift over
      one constant, so the normalised drift criterion (peak drift ratio over the uncontrolled
      one) does not depend on the value.
    """
    if name in _OHTORI:
        masses, _, story_heights, default_devices = _OHTORI[name]
        stiffness = np.array(_fitted_stiffness(name)[0])
        structure = shear_building(masses, stiffness, damping_ratio=0.0)
        omega = structure.natural_frequencies
        a0, a1 = rayleigh_coefficients(omega[0], omega[1], _OHTORI_DAMPING_RATIO)
        damping = a0 * structure.mass + a1 * structure.stiffness
    elif name == "eight_story":
        masses = (_EIGHT_STORY_MASS,) * 8
        structure = shear_building(masses, (_EIGHT_STORY_STIFFNESS,) * 8, damping_ratio=0.0)
        # Dampers in each story assemble exactly like springs in each story.
        damping = shear_building(masses, (_EIGHT_STORY_DAMPING,) * 8, damping_ratio=0.0).stiffness
        story_heights = (_EIGHT_STORY_HEIGHT,) * 8
        default_devices = _EIGHT_STORY_DEVICES
    else:
        raise ValueError(f"building.name: unknown benchmark {name!r}; choose from {BENCHMARK_BUILDINGS}")
    devices = devices_matrix(len(masses), default_devices if devices_per_story is None else devices_per_story)
    return Building(
        mass=structure.mass,
        stiffness=structure.stiffness,
        damping=damping,
        influence=np.ones(len(masses)),
        devices=devices,
        force_caps=_force_caps(force_cap, devices.shape[1]),
        story_heights=story_heights,
        name=name,
    )


# --------------------------------------------------------------------------------------
# Users' own models from files
# --------------------------------------------------------------------------------------


def _read_keyed(path: Path, keys: Sequence[str]) -> dict[str, tuple[str, np.ndarray]]:
    """Arrays ``keys`` of a ``.npz`` or ``.mat`` file, each with a label naming file and key."""
    suffix = path.suffix.lower()
    if suffix == ".npz":
        with np.load(path) as data:
            found = {key: np.array(data[key]) for key in data.files}
    elif suffix == ".mat":
        found = {key: value for key, value in scipy.io.loadmat(path).items() if not key.startswith("__")}
    else:
        raise ValueError(f"{path}: unsupported file type {suffix!r}; use .npz or .mat")
    missing = [key for key in keys if key not in found]
    if missing:
        raise ValueError(f"{path}: missing key {missing[0]!r} (the file has {sorted(found)})")
    return {key: (f"{path}[{key!r}]", found[key]) for key in keys}


def _read_text_matrix(path: Path) -> np.ndarray:
    try:
        return np.loadtxt(path, delimiter="," if path.suffix.lower() == ".csv" else None, ndmin=2)
    except ValueError as err:
        raise ValueError(f"{path}: cannot read a numeric matrix ({err})") from None


def _read_matrices(source) -> dict[str, tuple[str, np.ndarray]]:
    keys = ("M", "K", "C")
    if isinstance(source, Mapping):
        missing = [key for key in keys if key not in source]
        if missing:
            raise ValueError(f"arrays: missing key {missing[0]!r} (got {sorted(source)})")
        return {key: (f"arrays[{key!r}]", source[key]) for key in keys}
    if isinstance(source, (str, PathLike)):
        return _read_keyed(Path(source), keys)
    paths = [Path(p) for p in source]
    if len(paths) != 3:
        raise ValueError(f"building_from_matrices: need three text files (M, K, C), got {len(paths)}")
    return {key: (f"{path} ({key})", _read_text_matrix(path)) for key, path in zip(keys, paths)}


def building_from_matrices(
    path_or_arrays,
    *,
    story_heights: Sequence[float],
    devices: np.ndarray | None = None,
    devices_per_story: Sequence[int] | None = None,
    influence: Sequence[float] | None = None,
    force_caps: float | Sequence[float] = DEFAULT_FORCE_CAP,
    name: str = "",
) -> Building:
    """A :class:`Building` from a user's own M [kg], K [N/m] and C [N s/m].

    ``path_or_arrays`` is a ``.npz`` or ``.mat`` file (read with ``scipy.io.loadmat``) with keys
    ``M``, ``K`` and ``C``; three text files (M, K, C in that order, whitespace-separated, or
    comma-separated for ``.csv``); or a mapping with those keys. Give the placement either as
    ``devices`` (n, n_devices) or as ``devices_per_story`` (see :func:`devices_matrix`).
    ``influence`` defaults to ones (a shear building); ``force_caps`` [N] is one value or one per
    device; ``story_heights`` [m] has one entry per story. Errors name the file and the key.
    """
    matrices = _read_matrices(path_or_arrays)
    label, m = matrices["M"]
    n = _check_square(f"{label} (building.mass)", m).shape[0]
    mass = _check_matrix(f"{label} (building.mass)", m, n)
    label, k = matrices["K"]
    stiffness = _check_matrix(f"{label} (building.stiffness)", k, n)
    label, c = matrices["C"]
    damping = _check_matrix(f"{label} (building.damping)", c, n, semidefinite=True)
    if (devices is None) == (devices_per_story is None):
        raise ValueError(
            "building_from_matrices: give exactly one of devices and devices_per_story, got "
            f"devices={devices!r}, devices_per_story={devices_per_story!r}"
        )
    if devices is None:
        placement = devices_matrix(n, devices_per_story)
    else:
        placement = _as_array("building.devices", devices)
    n_devices = placement.shape[1] if placement.ndim == 2 else 0
    return Building(
        mass=mass,
        stiffness=stiffness,
        damping=damping,
        influence=np.ones(n) if influence is None else influence,
        devices=placement,
        force_caps=_force_caps(force_caps, n_devices),
        story_heights=story_heights,
        name=name,
    )


@dataclasses.dataclass(frozen=True)
class StateSpaceModel:
    """A user's continuous reduced-order model: x' = A x + B f + E ag, y = C x + D f.

    Shapes: A (n, n), B (n, p) for p device forces [N], E (n,) or (n, q) for the ground
    acceleration(s) [m/s^2], C (r, n), D (r, p); units are those of the user's model. Only shapes
    and finiteness are checked.
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    C: np.ndarray
    D: np.ndarray

    def __post_init__(self):
        a = _check_square("state_space.A", self.A)
        n = a.shape[0]
        b, e, c, d = (_as_array(f"state_space.{f}", getattr(self, f)) for f in ("B", "E", "C", "D"))
        if b.ndim != 2 or b.shape[0] != n:
            raise ValueError(f"state_space.B: expected shape ({n}, p), got {b.shape}")
        if e.ndim not in (1, 2) or e.shape[0] != n:
            raise ValueError(f"state_space.E: expected shape ({n},) or ({n}, q), got {e.shape}")
        if c.ndim != 2 or c.shape[1] != n:
            raise ValueError(f"state_space.C: expected shape (r, {n}), got {c.shape}")
        if d.shape != (c.shape[0], b.shape[1]):
            raise ValueError(f"state_space.D: expected shape {(c.shape[0], b.shape[1])}, got {d.shape}")
        for field, value in zip("ABECD", (a, b, e, c, d)):
            object.__setattr__(self, field, _read_only(value))

    @classmethod
    def from_file(cls, path: str | PathLike) -> StateSpaceModel:
        """Read A, B, E, C, D from a ``.npz`` or ``.mat`` file; errors name the file and key."""
        keyed = _read_keyed(Path(path), ("A", "B", "E", "C", "D"))
        arrays = {key: value for key, (_, value) in keyed.items()}
        n = np.shape(arrays["A"])[0]
        if n > 1 and np.shape(arrays["E"]) == (1, n):  # savemat stores a 1-D vector as a (1, n) row
            arrays["E"] = arrays["E"][0]
        try:
            return cls(**arrays)
        except ValueError as err:
            raise ValueError(f"{path}: {err}") from None

    @property
    def natural_frequencies_hz(self) -> np.ndarray:
        """Undamped natural frequencies [Hz] of the oscillatory modes, ascending: |lambda| / 2 pi
        for each eigenvalue pair of A (for a damped mode, |lambda| is its undamped frequency).
        Non-oscillatory (real) eigenvalues are left out."""
        eigenvalues = np.linalg.eigvals(self.A)
        oscillatory = eigenvalues[eigenvalues.imag > 1e-12 * np.abs(eigenvalues)]
        return np.sort(np.abs(oscillatory)) / (2.0 * np.pi)
