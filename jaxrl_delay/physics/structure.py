"""Linear structures: SDOF oscillators and N-story shear buildings.

Units are SI throughout: mass [kg], stiffness [N/m], damping [N s/m], period [s],
displacement [m] (relative to the ground), velocity [m/s], acceleration [m/s^2], force [N].

Equation of motion (relative coordinates, ground acceleration ``ag``)::

    M u'' + C u' + K u = -M r ag + L f

``r`` is the influence vector (all ones for a shear building under horizontal shaking), ``L``
the actuator's location vector and ``f`` the actuator force. A positive ``f`` pushes the floor
it acts on in the positive displacement direction.

Continuous state space with ``x = [u, u']``::

    x' = A x + B_f f + B_g ag

``discretise`` turns this into an exact discrete-time map (matrix exponential): the control
force is held over each control step (zero-order hold) and the ground acceleration is either
linear between record samples (first-order hold, the default) or held. Because the map comes
from the matrix exponential it is stable for any step size.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np
import scipy.linalg


@dataclasses.dataclass(frozen=True)
class Structure:
    """A linear structure with lumped masses.

    Attributes:
        mass: mass matrix M [kg], shape (n, n).
        stiffness: stiffness matrix K [N/m], shape (n, n).
        damping: damping matrix C [N s/m], shape (n, n).
        actuator: actuator location vector L, shape (n,): the force on each floor per newton of
            actuator force.
        monitored: index of the degree of freedom that is observed and rewarded (the roof).
        name: a label for tables.
    """

    mass: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    actuator: np.ndarray
    monitored: int = -1
    name: str = ""

    def __post_init__(self):
        for field in ("mass", "stiffness", "damping", "actuator"):
            value = np.array(getattr(self, field), dtype=np.float64)
            value.setflags(write=False)
            object.__setattr__(self, field, value)
        n = self.mass.shape[0]
        for field in ("mass", "stiffness", "damping"):
            value = getattr(self, field)
            if value.shape != (n, n):
                raise ValueError(f"structure.{field}: expected shape ({n}, {n}), got {value.shape}")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"structure.{field}: must be finite, got {value.tolist()}")
            if not np.allclose(value, value.T):
                raise ValueError(f"structure.{field}: must be symmetric, got {value.tolist()}")
        if self.actuator.shape != (n,):
            raise ValueError(f"structure.actuator: expected shape ({n},), got {self.actuator.shape}")
        if not -n <= self.monitored < n:
            raise ValueError(f"structure.monitored: must index one of {n} floors, got {self.monitored}")
        object.__setattr__(self, "monitored", int(self.monitored) % n)
        eig_m = np.linalg.eigvalsh(self.mass)
        if eig_m.min() <= 0:
            raise ValueError(f"structure.mass: must be positive definite, got eigenvalues {eig_m.tolist()}")
        eig_k = np.linalg.eigvalsh(self.stiffness)
        if eig_k.min() <= 0:
            raise ValueError(
                f"structure.stiffness: must be positive definite, got eigenvalues {eig_k.tolist()}"
            )
        eig_c = np.linalg.eigvalsh(self.damping)
        if eig_c.min() < -1e-9 * max(1.0, abs(eig_c).max()):
            raise ValueError(
                f"structure.damping: must be positive semi-definite (no negative damping), "
                f"got eigenvalues {eig_c.tolist()}"
            )

    @property
    def n_dof(self) -> int:
        return self.mass.shape[0]

    @property
    def natural_frequencies(self) -> np.ndarray:
        """Undamped circular natural frequencies [rad/s], ascending."""
        eig = scipy.linalg.eigh(self.stiffness, self.mass, eigvals_only=True)
        return np.sqrt(eig)

    @property
    def periods(self) -> np.ndarray:
        """Undamped natural periods [s], longest first."""
        return 2.0 * np.pi / self.natural_frequencies

    @property
    def damping_ratios(self) -> np.ndarray:
        """Modal damping ratios, from the undamped mode shapes (exact for classical damping)."""
        eig, phi = scipy.linalg.eigh(self.stiffness, self.mass)
        c_modal = np.diag(phi.T @ self.damping @ phi)
        return c_modal / (2.0 * np.sqrt(eig))

    def continuous_state_space(self):
        """Return (A, B_f, B_g) of x' = A x + B_f f + B_g ag with x = [u, u'].

        Units: A [1/s, 1/s^2], B_f [1/kg], B_g [-] (per m/s^2 of ground acceleration).
        """
        n = self.n_dof
        m_inv = np.linalg.inv(self.mass)
        a = np.zeros((2 * n, 2 * n))
        a[:n, n:] = np.eye(n)
        a[n:, :n] = -m_inv @ self.stiffness
        a[n:, n:] = -m_inv @ self.damping
        b_f = np.zeros(2 * n)
        b_f[n:] = m_inv @ self.actuator
        b_g = np.zeros(2 * n)
        b_g[n:] = -1.0
        return a, b_f, b_g

    def output_matrices(self):
        """Matrices that map (x, f, ag) to responses of every floor.

        Returns a dict of (C_x, D_f, D_g) triples with ``y = C_x x + D_f f + D_g ag`` for
        ``displacement`` [m], ``velocity`` [m/s], ``relative_acceleration`` [m/s^2] and
        ``absolute_acceleration`` [m/s^2] (relative plus ground acceleration).
        """
        n = self.n_dof
        a, b_f, b_g = self.continuous_state_space()
        zeros_n = np.zeros(n)
        rel_x, rel_f, rel_g = a[n:], b_f[n:], b_g[n:]
        return {
            "displacement": (np.hstack([np.eye(n), np.zeros((n, n))]), zeros_n, zeros_n),
            "velocity": (np.hstack([np.zeros((n, n)), np.eye(n)]), zeros_n, zeros_n),
            "relative_acceleration": (rel_x, rel_f, rel_g),
            "absolute_acceleration": (rel_x, rel_f, rel_g + 1.0),
        }


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"structure.{name}: must be positive and finite, got {value!r}")
    return value


def _non_negative(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"structure.{name}: must be non-negative and finite, got {value!r}")
    return value


def sdof(mass: float, stiffness: float, damping: float, name: str = "sdof") -> Structure:
    """Single-degree-of-freedom oscillator from mass [kg], stiffness [N/m], damping [N s/m]."""
    m = _positive("mass", mass)
    k = _positive("stiffness", stiffness)
    c = _non_negative("damping", damping)
    return Structure(
        mass=np.array([[m]]),
        stiffness=np.array([[k]]),
        damping=np.array([[c]]),
        actuator=np.array([1.0]),
        monitored=0,
        name=name,
    )


def sdof_from_period(mass: float, period: float, damping_ratio: float, name: str = "sdof") -> Structure:
    """SDOF oscillator from mass [kg], undamped period T [s] and damping ratio zeta [-].

    k = m (2 pi / T)^2 and c = 2 zeta sqrt(k m).
    """
    m = _positive("mass", mass)
    t = _positive("period", period)
    zeta = _non_negative("damping_ratio", damping_ratio)
    k = m * (2.0 * np.pi / t) ** 2
    return sdof(m, k, 2.0 * zeta * math.sqrt(k * m), name=name)


def shear_building(
    floor_masses: Sequence[float],
    story_stiffnesses: Sequence[float],
    damping_ratio: float = 0.02,
    damping: str = "rayleigh",
    rayleigh_modes: tuple[int, int] = (0, 1),
    actuator_floor: int = 0,
    monitored_floor: int = -1,
    name: str = "shear_building",
) -> Structure:
    """N-story shear building with lumped floor masses [kg] and story stiffnesses [N/m].

    Floor 0 is the first floor above the ground; story i connects floor i-1 (or the ground) to
    floor i. ``damping`` is ``"rayleigh"`` (C = a0 M + a1 K with ``damping_ratio`` in the two
    ``rayleigh_modes``) or ``"modal"`` (``damping_ratio`` in every mode). The actuator acts
    between the ground and ``actuator_floor`` (a force vector with one non-zero entry);
    ``monitored_floor`` is the floor that is observed and rewarded (the roof by default).
    """
    masses = np.asarray(floor_masses, dtype=np.float64)
    stiff = np.asarray(story_stiffnesses, dtype=np.float64)
    if masses.ndim != 1 or masses.size == 0:
        raise ValueError(f"structure.floor_masses: need a non-empty list, got {floor_masses!r}")
    if stiff.shape != masses.shape:
        raise ValueError(
            f"structure.story_stiffnesses: need one per floor ({masses.size}), got {stiff.size}"
        )
    for i, m in enumerate(masses):
        _positive(f"floor_masses[{i}]", m)
    for i, k in enumerate(stiff):
        _positive(f"story_stiffnesses[{i}]", k)
    zeta = _non_negative("damping_ratio", damping_ratio)
    n = masses.size
    if not -n <= actuator_floor < n:
        raise ValueError(f"structure.actuator_floor: must be in [0, {n}), got {actuator_floor}")
    m_mat = np.diag(masses)
    k_mat = np.zeros((n, n))
    for i in range(n):
        k_mat[i, i] += stiff[i]
        if i + 1 < n:
            k_mat[i, i] += stiff[i + 1]
            k_mat[i, i + 1] -= stiff[i + 1]
            k_mat[i + 1, i] -= stiff[i + 1]
    eig, phi = scipy.linalg.eigh(k_mat, m_mat)
    omega = np.sqrt(eig)
    if damping == "rayleigh":
        if n == 1:
            c_mat = 2.0 * zeta * omega[0] * m_mat
        else:
            i, j = rayleigh_modes
            wi, wj = omega[i], omega[j]
            a0 = 2.0 * zeta * wi * wj / (wi + wj)
            a1 = 2.0 * zeta / (wi + wj)
            c_mat = a0 * m_mat + a1 * k_mat
    elif damping == "modal":
        # C = M Phi diag(2 zeta w) Phi^T M, with mass-normalised modes.
        c_mat = m_mat @ phi @ np.diag(2.0 * zeta * omega) @ phi.T @ m_mat
    else:
        raise ValueError(f"structure.damping: must be 'rayleigh' or 'modal', got {damping!r}")
    c_mat = 0.5 * (c_mat + c_mat.T)
    actuator = np.zeros(n)
    actuator[actuator_floor] = 1.0
    return Structure(m_mat, k_mat, c_mat, actuator, monitored=monitored_floor, name=name)


def preset(name: str) -> Structure:
    """Named structures.

    - ``paper``: m = 2000 kg, k = 7.9e6 N/m, c = 250e3 N s/m, exactly as the paper states
      (T = 0.100 s, damping ratio 0.994: nearly critically damped).
    - ``paper_matched``: m = 2000 kg, T = 0.285 s, damping ratio 1 %: a lightly damped
      oscillator whose Lucerne-260 peaks are close to the paper's reported uncontrolled peaks.
    - ``three_story``: a 3-story shear building, 2000 kg per floor, story stiffness chosen so
      the first period is 0.3 s, 2 % Rayleigh damping in modes 1 and 2, actuator between the
      ground and the first floor, roof monitored.
    """
    if name == "paper":
        return sdof(2000.0, 7.9e6, 250e3, name="paper")
    if name == "paper_matched":
        return sdof_from_period(2000.0, 0.285, 0.01, name="paper_matched")
    if name == "three_story":
        base = shear_building([1.0, 1.0, 1.0], [1.0, 1.0, 1.0])
        scale = 2000.0 * (base.periods[0] / 0.3) ** 2
        return shear_building(
            [2000.0] * 3, [scale] * 3, damping_ratio=0.02, actuator_floor=0, name="three_story"
        )
    raise ValueError(f"structure.preset: unknown preset {name!r}; choose from {PRESETS}")


PRESETS = ("paper", "paper_matched", "three_story")


@dataclasses.dataclass(frozen=True)
class DiscreteModel:
    """Exact discrete-time model over one step of length ``dt`` [s].

    ``x[k+1] = phi x[k] + gamma_f f[k] + gamma_g0 ag[k] + gamma_g1 ag[k+1]``, with f held over
    the step and ag linear between samples (``interpolation="linear"``, then
    gamma_g1 != 0) or held (``"hold"``, gamma_g1 = 0).

    Shapes: phi (n_x, n_x); gamma_g0 and gamma_g1 (n_x,). gamma_f is (n_x,) from
    :func:`discretise` (one actuator) and (n_x, n_inputs) from :func:`discretise_state_space`.
    """

    dt: float
    phi: np.ndarray
    gamma_f: np.ndarray
    gamma_g0: np.ndarray
    gamma_g1: np.ndarray
    interpolation: str


def discretise_state_space(
    a: np.ndarray, b: np.ndarray, e: np.ndarray, dt: float, interpolation: str = "linear"
) -> DiscreteModel:
    """Discretise ``x' = a x + b f + e ag`` exactly over steps of ``dt`` seconds.

    ``a`` (n_x, n_x), ``b`` (n_x, n_inputs) for the held inputs f (e.g. device forces [N]),
    ``e`` (n_x,) for the ground acceleration ag [m/s^2], linear between samples
    (``interpolation="linear"``) or held (``"hold"``). The returned ``gamma_f`` is
    (n_x, n_inputs).

    The augmented-matrix exponential gives, in one call, the state transition Phi = e^{A dt},
    the zero-order-hold input matrix G0 = int_0^dt e^{A s} ds B and the first-order-hold
    correction G1 = int_0^dt e^{A s} (dt - s)/dt ds B. For an input that is linear over the
    step, x[k+1] = Phi x[k] + (G0 - G1) w[k] + G1 w[k+1]; for a held input, G0 w[k].
    """
    dt = float(dt)
    if not math.isfinite(dt) or dt <= 0:
        raise ValueError(f"dt: must be positive and finite, got {dt!r}")
    if interpolation not in ("linear", "hold"):
        raise ValueError(f"interpolation: must be 'linear' or 'hold', got {interpolation!r}")
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    e = np.asarray(e, dtype=np.float64)
    n = a.shape[0]
    if a.shape != (n, n):
        raise ValueError(f"a: expected a square matrix, got shape {a.shape}")
    if b.ndim != 2 or b.shape[0] != n:
        raise ValueError(f"b: expected shape ({n}, n_inputs), got {b.shape}")
    if e.shape != (n,):
        raise ValueError(f"e: expected shape ({n},), got {e.shape}")
    for label, value in (("a", a), ("b", b), ("e", e)):
        if not np.all(np.isfinite(value)):
            raise ValueError(f"{label}: must be finite, got {value.tolist()}")
    # The ground column goes last so that one actuator gives the (n, 2) input block that the
    # single-actuator discretisation has always used, keeping its results bit for bit.
    inputs = np.concatenate([b, e[:, None]], axis=1)
    m = inputs.shape[1]
    big = np.zeros((n + 2 * m, n + 2 * m))
    big[:n, :n] = a * dt
    big[:n, n : n + m] = inputs * dt
    big[n : n + m, n + m :] = np.eye(m)
    exp_big = scipy.linalg.expm(big)
    phi = exp_big[:n, :n]
    g0 = exp_big[:n, n : n + m]
    g1 = exp_big[:n, n + m :]
    ground = m - 1
    if interpolation == "linear":
        gamma_g0, gamma_g1 = g0[:, ground] - g1[:, ground], g1[:, ground]
    else:
        gamma_g0, gamma_g1 = g0[:, ground], np.zeros(n)
    return DiscreteModel(dt, phi, g0[:, :ground], gamma_g0, gamma_g1, interpolation)


def discretise(structure: Structure, dt: float, interpolation: str = "linear") -> DiscreteModel:
    """Discretise ``structure`` exactly over steps of ``dt`` seconds.

    See :func:`discretise_state_space`; the one actuator's ``gamma_f`` is returned as (2n,).
    """
    a, b_f, b_g = structure.continuous_state_space()
    model = discretise_state_space(a, b_f[:, None], b_g, dt, interpolation)
    return dataclasses.replace(model, gamma_f=model.gamma_f[:, 0])
