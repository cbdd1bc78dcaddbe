"""Ground-motion input: recorded accelerograms and synthetic earthquakes.

All quantities are SI: time in s, ground acceleration in m/s^2, frequencies in rad/s
unless a name says Hz.

Recorded motions
----------------
:func:`read_at2` reads PEER NGA ``.AT2`` files (NGA-West1/West2 layout, 4 header lines),
:func:`read_text` reads plain one- or two-column text files, or one channel of a
multi-column file (``column=``). Both return a
:class:`GroundMotion` whose acceleration is in m/s^2 (records in g are converted with
:data:`STANDARD_GRAVITY`). Malformed files raise :class:`RecordFormatError`, whose message
names the file, the field or line, and the offending value.

Time convention: sample ``i`` is at ``t_i = i * dt`` for ``i = 0 .. n-1``. The first stored
sample is at ``t = 0`` and is kept as is; no zero is prepended (unlike OpenSees
``-prependZero``). A simulation driven by a motion starts from rest at ``t_0 = 0`` and sees
the first sample at that instant.

Synthetic motions
-----------------
:func:`synthetic_acceleration` draws a non-stationary filtered-white-noise earthquake from a
JAX PRNG key, entirely on device (it can run inside ``jax.jit`` / ``jax.vmap``, so every
training episode can draw a fresh motion). The model is the classic Clough-Penzien
(Kanai-Tajimi + high-pass) filter with a Jennings-Housner-Tsai envelope:

1. Gaussian white noise ``w(t)`` of unit intensity, ``E[w(t) w(t+tau)] = delta(tau)``
   [(m/s^2)^2 s], i.e. a two-sided PSD ``S0 = 1/(2 pi)`` (m/s^2)^2/(rad/s).
2. Kanai-Tajimi ground filter (Kanai 1957, Tajimi 1960)::

       x_g'' + 2 zeta_g omega_g x_g' + omega_g^2 x_g = -w(t)
       a_KT = -(2 zeta_g omega_g x_g' + omega_g^2 x_g)

   ``|H_KT(w)|^2 = (omega_g^4 + 4 zeta_g^2 omega_g^2 w^2) /
   ((omega_g^2 - w^2)^2 + 4 zeta_g^2 omega_g^2 w^2)``.
   ``omega_g = 15.6 rad/s``, ``zeta_g = 0.6`` are Kanai's/Tajimi's typical values for firm soil.
3. Clough-Penzien high-pass second stage (Clough & Penzien 1975), which removes the
   unrealistic low-frequency content of the Kanai-Tajimi spectrum (finite ground velocity
   and displacement variance)::

       x_f'' + 2 zeta_f omega_f x_f' + omega_f^2 x_f = a_KT
       a_CP = x_f'' = a_KT - (2 zeta_f omega_f x_f' + omega_f^2 x_f)

   ``|H_CP(w)|^2 = w^4 / ((omega_f^2 - w^2)^2 + 4 zeta_f^2 omega_f^2 w^2)``.
   ``omega_f = 1.6 rad/s`` (about ``0.1 omega_g``) and ``zeta_f = 0.6`` are common choices.
   ``omega_f = 0`` gives the pure Kanai-Tajimi model (the stage is dropped).
4. Jennings-Housner-Tsai envelope (Jennings, Housner & Tsai 1968)::

       e(t) = (t / t_rise)^2                      0 <= t < t_rise
              1                                   t_rise <= t <= t_strong_end
              exp(-decay (t - t_strong_end))       t > t_strong_end

5. Optional scaling of the whole draw so that ``max |a| = pga`` exactly.

Discretisation is exact: the combined filter is a linear system ``s' = A s + B w``,
``a = C s`` (no direct feed-through). Over one step ``dt`` the state evolves as
``s_{k+1} = Ad s_k + eta_k`` with ``Ad = expm(A dt)`` and ``eta_k ~ N(0, Qd)``,
``Qd = int_0^dt expm(A u) B B^T expm(A^T u) du`` (Van Loan 1978). ``Ad`` and a square root of
``Qd`` are computed on the host with SciPy (the spec is static), then a ``jax.lax.scan``
applies them; the samples are therefore exactly the continuous process sampled at
``t_k = k dt`` (up to float32 rounding), with no discretisation error in the spectrum other
than aliasing. The filter starts from rest at ``t = 0``.

The defaults (48 s, PGA 0.725 g, strong phase 2-15 s) are loosely modelled on the 1992
Landers, Lucerne 260 record (RSN879), but :func:`default_motion` is a *synthetic* motion,
not that record; in particular it has no near-fault velocity pulse.

References
----------
* K. Kanai (1957), Semi-empirical formula for the seismic characteristics of the ground.
  Bull. Earthquake Research Institute, Univ. of Tokyo, 35, 309-325.
* H. Tajimi (1960), A statistical method of determining the maximum response of a building
  structure during an earthquake. Proc. 2nd World Conf. Earthquake Eng., Tokyo, II, 781-798.
* R. W. Clough & J. Penzien (1975), Dynamics of Structures. McGraw-Hill.
* P. C. Jennings, G. W. Housner & N. C. Tsai (1968), Simulated earthquake motions.
  Earthquake Engineering Research Laboratory, California Institute of Technology.
* C. F. Van Loan (1978), Computing integrals involving the matrix exponential.
  IEEE Trans. Automatic Control 23(3), 395-404.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import re
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg

__all__ = [
    "STANDARD_GRAVITY",
    "RecordFormatError",
    "GroundMotion",
    "read_at2",
    "read_text",
    "resample",
    "scale_to_pga",
    "scale",
    "fit_length",
    "SyntheticMotionSpec",
    "synthetic_acceleration",
    "synthetic_motion",
    "default_motion",
    "load_motion",
]

STANDARD_GRAVITY = 9.80665  # m/s^2, the g used to convert records given in g

_UNIT_FACTORS = {"m/s2": 1.0, "g": STANDARD_GRAVITY, "cm/s2": 0.01}


class RecordFormatError(ValueError):
    """A ground-motion file is malformed.

    The message names the file path, the field or line, and the offending value.
    """


# --------------------------------------------------------------------------------------
# GroundMotion
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class GroundMotion:
    """A uniformly sampled ground-acceleration history.

    Attributes:
        dt: sample interval [s], finite and > 0.
        acceleration: ground acceleration [m/s^2]; stored as a read-only 1-D float64 copy.
            Sample ``i`` is at ``t = i * dt`` (the first sample at ``t = 0``).
        name: free-text description (event, station, component).
    """

    dt: float
    acceleration: np.ndarray
    name: str = ""

    def __post_init__(self) -> None:
        try:
            dt = float(self.dt)
        except (TypeError, ValueError):
            raise ValueError(f"GroundMotion.dt must be a number [s], got {self.dt!r}") from None
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"GroundMotion.dt must be finite and > 0 [s], got dt={self.dt!r}")
        try:
            acc = np.array(self.acceleration, dtype=np.float64, copy=True)
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"GroundMotion.acceleration must be numeric [m/s^2], got {type(self.acceleration).__name__}: {exc}"
            ) from None
        if acc.ndim != 1:
            raise ValueError(
                f"GroundMotion.acceleration must be 1-D, got shape {acc.shape} (ndim={acc.ndim})"
            )
        if acc.size == 0:
            raise ValueError("GroundMotion.acceleration must be non-empty, got 0 samples")
        finite = np.isfinite(acc)
        if not finite.all():
            i = int(np.argmin(finite))
            raise ValueError(
                f"GroundMotion.acceleration must be finite, got acceleration[{i}]={float(acc[i])!r}"
            )
        acc.setflags(write=False)
        object.__setattr__(self, "dt", dt)
        object.__setattr__(self, "acceleration", acc)
        object.__setattr__(self, "name", "" if self.name is None else str(self.name))

    # dataclass-generated __eq__/__hash__ would compare arrays elementwise / fail to hash.
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GroundMotion):
            return NotImplemented
        return (
            self.dt == other.dt
            and self.name == other.name
            and np.array_equal(self.acceleration, other.acceleration)
        )

    def __hash__(self) -> int:
        return hash((self.dt, self.name, self.acceleration.tobytes()))

    def __repr__(self) -> str:
        return (
            f"GroundMotion(name={self.name!r}, dt={self.dt!r}, n_samples={self.n_samples}, "
            f"duration={self.duration:.6g} s, pga={self.pga:.6g} m/s^2)"
        )

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.acceleration.shape[0])

    @property
    def duration(self) -> float:
        """Time of the last sample, ``(n_samples - 1) * dt`` [s]."""
        return (self.n_samples - 1) * self.dt

    @property
    def time(self) -> np.ndarray:
        """Sample times ``arange(n_samples) * dt`` [s]."""
        return np.arange(self.n_samples) * self.dt

    @property
    def pga(self) -> float:
        """Peak ground acceleration ``max |a|`` [m/s^2]."""
        return float(np.max(np.abs(self.acceleration)))


# --------------------------------------------------------------------------------------
# Parsing helpers
# --------------------------------------------------------------------------------------

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[EeDd][-+]?\d+)?"
_D_TO_E = str.maketrans("Dd", "Ee")
# NGA-West2 style: "NPTS=   9625, DT=   .0050 SEC," (comma optional, any spacing/case)
_RE_NPTS = re.compile(r"\bNPTS\s*[=:]\s*(\S*?)\s*(?:,|\s|$)", re.IGNORECASE)
_RE_DT = re.compile(r"(?<![A-Za-z])DT\s*[=:]\s*(\S*?)\s*(?:,|\s|SEC|$)", re.IGNORECASE)
# older style: "4000  .0050  NPTS, DT"
_RE_OLD = re.compile(
    rf"^\s*({_NUM})\s*,?\s+({_NUM})\s*,?\s*(?:SEC\s*,?\s*)?NPTS\s*,?\s*DT\b", re.IGNORECASE
)


def _to_float(token: str) -> float:
    return float(token.translate(_D_TO_E))


def _numbers(rows: list[str], linenos, path: str) -> np.ndarray:
    """The whitespace-separated numbers of ``rows`` (``linenos``: their line numbers in the file).

    Fast path: tokenise everything at once. Only on failure scan row by row to name the line and
    token in the error.
    """
    try:
        values = np.array(" ".join(rows).translate(_D_TO_E).split(), dtype=np.float64)
    except ValueError:
        values = None
    if values is not None and np.isfinite(values).all():
        return values
    for row, lineno in zip(rows, linenos):
        for tok in row.split():
            try:
                v = _to_float(tok)
            except ValueError:
                raise RecordFormatError(f"{path}: line {lineno}: non-numeric token {tok!r}") from None
            if not math.isfinite(v):
                raise RecordFormatError(f"{path}: line {lineno}: non-finite value {tok!r}")
    # np.array rejected something float() accepts (should not happen): be explicit.
    raise RecordFormatError(f"{path}: could not parse the values")  # pragma: no cover


def _read_lines(path) -> tuple[str, list[str]]:
    p = os.fspath(path)
    with open(p, "rb") as fh:
        raw = fh.read()
    text = raw.decode("latin-1")  # never fails; the numeric content is ASCII anyway
    if not text.strip():
        raise RecordFormatError(f"{p}: empty file")
    return p, text.splitlines()


def _units_from_header(line: str, path: str) -> float:
    """Factor to m/s^2 from an AT2 header line 3, e.g. 'ACCELERATION TIME SERIES IN UNITS OF G'."""
    u = line.upper()
    if ("VELOCITY" in u or "DISPLACEMENT" in u) and "ACCELERATION" not in u:
        raise RecordFormatError(
            f"{path}: line 3: not an acceleration record (units line {line.strip()!r})"
        )
    sq = r"\s*(?:/\s*S(?:EC)?\b|\^?\s*\*{0,2}\s*2|²)"
    found = set()
    if re.search(r"\bCM\s*/\s*S(?:EC)?" + sq, u) or re.search(r"\bGALS?\b", u):
        found.add("cm/s2")
    if re.search(r"(?<![A-Z])M\s*/\s*S(?:EC)?" + sq, u):
        found.add("m/s2")
    if re.search(r"(?<![A-Z0-9/])G(?![A-Z0-9/])", u):
        found.add("g")
    if len(found) != 1:
        what = "ambiguous" if found else "unknown"
        raise RecordFormatError(
            f"{path}: line 3: {what} units in {line.strip()!r} "
            "(expected units of G, CM/S/S or M/S/S)"
        )
    return _UNIT_FACTORS[found.pop()]


def _npts_dt_from_header(line: str, path: str) -> tuple[int, float]:
    hint = "line 4 should hold NPTS and DT, e.g. 'NPTS=  9625, DT=   .0050 SEC' or '4000  .0050  NPTS, DT'"
    m_old = _RE_OLD.match(line)
    if m_old:
        npts_s, dt_s = m_old.group(1), m_old.group(2)
    else:
        m_n, m_d = _RE_NPTS.search(line), _RE_DT.search(line)
        if not (m_n and m_d):
            raise RecordFormatError(f"{path}: no header: {hint}; found {line.strip()!r}")
        npts_s, dt_s = m_n.group(1), m_d.group(1)
    try:
        npts_f = _to_float(npts_s)
    except ValueError:
        raise RecordFormatError(
            f"{path}: no header: line 4 NPTS value {npts_s!r} is not a number"
        ) from None
    try:
        dt = _to_float(dt_s)
    except ValueError:
        raise RecordFormatError(
            f"{path}: no header: line 4 DT value {dt_s!r} is not a number"
        ) from None
    if not math.isfinite(npts_f) or npts_f != int(npts_f):
        raise RecordFormatError(f"{path}: line 4: NPTS={npts_s!r} is not an integer")
    npts = int(npts_f)
    if npts <= 0:
        raise RecordFormatError(f"{path}: line 4: NPTS={npts} must be > 0")
    if not (math.isfinite(dt) and dt > 0.0):
        raise RecordFormatError(f"{path}: line 4: DT={dt_s} must be finite and > 0 [s]")
    return npts, dt


# --------------------------------------------------------------------------------------
# Readers
# --------------------------------------------------------------------------------------


def read_at2(path) -> GroundMotion:
    """Read a PEER NGA ``.AT2`` acceleration record.

    Layout: 4 header lines, then the values.

    * line 1: database banner (``PEER NGA STRONG MOTION DATABASE RECORD``);
    * line 2: event, date, station, component -> ``GroundMotion.name``. If line 1 is not a
      PEER banner (non-PEER files in this layout, e.g. the textbook El Centro file, put the
      description on line 1 and format notes on line 2) line 1 is used instead; the file
      stem if both are blank;
    * line 3: units, e.g. ``ACCELERATION TIME SERIES IN UNITS OF G``. ``G`` (converted with
      :data:`STANDARD_GRAVITY` = 9.80665 m/s^2), ``CM/S/S`` (or ``CM/S^2``, ``GAL``) and
      ``M/S/S`` are understood; anything else is an error;
    * line 4: ``NPTS=  9625, DT=   .0050 SEC,`` (trailing comma optional, any spacing, any case)
      or the older ``4000  .0050  NPTS, DT``;
    * values: any number per line, whitespace separated, Fortran E/F format
      (``-.7119822E-02``, ``0.00630``, ``1.0D-02``).

    Convention: the first sample is at ``t = 0`` and is kept as is (no zero prepended); the
    simulation starts from rest at ``t_0``.

    Returns:
        GroundMotion with ``dt`` [s] and acceleration [m/s^2].

    Raises:
        RecordFormatError: empty file, missing/unparseable NPTS/DT header ("no header"),
            NPTS <= 0, DT <= 0, unknown units, a non-numeric token (line and token named), a
            non-finite value, or a value count different from NPTS (both numbers named).
        FileNotFoundError: the file does not exist.
    """
    p, lines = _read_lines(path)
    if len(lines) < 4:
        raise RecordFormatError(
            f"{p}: no header: expected 4 header lines with NPTS and DT on line 4, "
            f"file has {len(lines)} line(s)"
        )
    npts, dt = _npts_dt_from_header(lines[3], p)
    factor = _units_from_header(lines[2], p)
    values = _numbers(lines[4:], range(5, len(lines) + 1), p)
    if values.size != npts:
        raise RecordFormatError(
            f"{p}: value count {values.size} != NPTS {npts} given on header line 4"
        )
    # NGA files: line 1 is the "PEER ... DATABASE RECORD" banner, line 2 event/station/component.
    # Other files in this layout (e.g. the textbook El Centro digitisation) describe the record
    # on line 1 and use line 2 for format notes; name those by line 1.
    banner, line2 = lines[0].strip(), lines[1].strip()
    if "PEER" in banner.upper() or not banner:
        name = line2 or Path(p).stem
    else:
        name = banner
    return GroundMotion(dt=dt, acceleration=values * factor, name=name)


def read_text(
    path,
    dt: float | None = None,
    units: str = "m/s2",
    name: str | None = None,
    column: int | None = None,
) -> GroundMotion:
    """Read a plain-text acceleration history.

    Formats, when ``column`` is not given: one column (acceleration; ``dt`` [s] required) or
    two columns (time [s], acceleration). In the two-column form ``dt`` is taken from the
    time column, which must be increasing and uniform to 1e-6 relative; its origin is
    dropped (the first row becomes ``t = 0``). If ``dt`` is also passed it must agree with
    the time column to 1e-6 relative.

    With ``column=j`` every column is a channel (there is no time column, so ``dt`` [s] is
    required) and channel ``j`` (0-based) is read; the file may have any number of columns.
    This is the layout of e.g. the FDZ Kobe/Northridge files (fault-normal, fault-parallel).

    Values are separated by whitespace or commas; blank lines and lines starting with ``#``
    or ``%`` are comments.

    Args:
        path: file path.
        dt: sample interval [s] (needed for one-column files and with ``column``).
        units: units of the acceleration column, one of ``"m/s2"``, ``"g"``
            (x :data:`STANDARD_GRAVITY`) or ``"cm/s2"``.
        name: motion name; defaults to the file stem, with ``" [column j]"`` appended when
            ``column`` is given.
        column: 0-based channel to read from a multi-column file, or ``None``.

    Raises:
        RecordFormatError: empty file / no data, inconsistent column count, more than two
            columns (without ``column``), ``column`` beyond the file's columns, non-numeric
            or non-finite value (line named), missing ``dt`` for one column or with
            ``column``, non-uniform or non-increasing time column (row named).
        ValueError: unknown ``units``, invalid ``dt`` or ``column`` argument.
    """
    unit_key = str(units).strip().lower()
    if unit_key not in _UNIT_FACTORS:
        raise ValueError(f"read_text: units must be one of {sorted(_UNIT_FACTORS)}, got units={units!r}")
    dt_arg = None if dt is None else positive_float(dt, "read_text: dt [s]")
    if column is not None:
        if isinstance(column, bool) or not isinstance(column, (int, np.integer)) or column < 0:
            raise ValueError(
                f"read_text({os.fspath(path)}): column must be an integer >= 0 (0-based), got column={column!r}"
            )
        column = int(column)
    p, lines = _read_lines(path)
    table, linenos = _text_table(p, lines, channels_only=column is not None)
    if column is not None:
        if column >= table.shape[1]:
            raise RecordFormatError(
                f"{p}: line {linenos[0]}: column={column} is out of range, the file has "
                f"{table.shape[1]} column(s) (0..{table.shape[1] - 1})"
            )
        if dt is None:
            raise RecordFormatError(
                f"{p}: column={column} reads a channel (no time column) and needs dt [s]; got dt=None"
            )
        return GroundMotion(
            dt=dt_arg,
            acceleration=table[:, column] * _UNIT_FACTORS[unit_key],
            name=f"{Path(p).stem} [column {column}]" if name is None else name,
        )
    if table.shape[1] == 1:
        if dt is None:
            raise RecordFormatError(f"{p}: one-column file needs dt [s]; got dt=None")
        step, acc = dt_arg, table[:, 0]
    else:
        step, acc = _uniform_step(p, table[:, 0], linenos), table[:, 1]
        if dt is not None and abs(dt_arg - step) > 1e-6 * step:
            raise RecordFormatError(f"{p}: time column gives dt={step!r}, which disagrees with dt={dt!r}")
    return GroundMotion(
        dt=step,
        acceleration=acc * _UNIT_FACTORS[unit_key],
        name=Path(p).stem if name is None else name,
    )


def _text_table(p, lines, channels_only: bool = False):
    """The numeric (rows, columns) table of a text record and each row's line number.

    Without ``channels_only`` the table must have 1 or 2 columns (acceleration, or time and
    acceleration); with it, any number of channel columns is accepted.
    """
    data_lines, linenos = [], []
    for i, line in enumerate(lines, start=1):
        s = line.strip()
        if not s or s.startswith(("#", "%")):
            continue
        data_lines.append(s.replace(",", " "))
        linenos.append(i)
    if not data_lines:
        raise RecordFormatError(f"{p}: no data lines (only comments or blank lines)")
    counts = np.fromiter((len(s.split()) for s in data_lines), dtype=np.int64, count=len(data_lines))
    ncol = int(counts[0])
    bad = np.nonzero(counts != ncol)[0]
    if bad.size:
        j = int(bad[0])
        raise RecordFormatError(
            f"{p}: line {linenos[j]}: {int(counts[j])} column(s), but line {linenos[0]} has {ncol}"
        )
    if ncol not in (1, 2) and not channels_only:
        raise RecordFormatError(
            f"{p}: line {linenos[0]}: {ncol} columns; expected 1 (acceleration) or 2 (time, acceleration)"
        )
    flat = _numbers(data_lines, linenos, p)
    return flat.reshape(-1, ncol), linenos


def _uniform_step(p, t, linenos) -> float:
    """The sample interval of an increasing, uniform time column (to 1e-6 relative)."""
    if t.size < 2:
        raise RecordFormatError(f"{p}: two-column file needs at least 2 rows to define dt, got {t.size}")
    step = (t[-1] - t[0]) / (t.size - 1)
    if not step > 0.0:
        raise RecordFormatError(
            f"{p}: line {linenos[-1]}: time column must increase, last time {t[-1]!r} <= first {t[0]!r}"
        )
    dev = np.abs(np.diff(t) - step)
    badrows = np.nonzero(dev > 1e-6 * step)[0]
    if badrows.size:
        j = int(badrows[0]) + 1
        raise RecordFormatError(
            f"{p}: line {linenos[j]} (data row {j + 1}): non-uniform time column: t={t[j]!r} "
            f"after t={t[j - 1]!r} (step {t[j] - t[j - 1]!r}, mean dt {step!r}, tolerance 1e-6 relative)"
        )
    return step


# --------------------------------------------------------------------------------------
# Transformations
# --------------------------------------------------------------------------------------


def positive_float(value, what: str) -> float:
    """``value`` as a finite float > 0; a ValueError naming ``what`` otherwise."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{what} must be finite and > 0, got {value!r}")
    return v


def resample(gm: GroundMotion, dt: float) -> GroundMotion:
    """Linearly interpolate ``gm`` onto ``t = k * dt`` [s], ``k = 0, 1, ...`` while ``t <= duration``.

    Samples that fall on an original sample time (to 1e-9 of an old step) are copied exactly,
    e.g. resampling 0.005 s to 0.01 s keeps the even-index samples bit for bit. No
    anti-alias filter is applied when down-sampling.
    """
    new_dt = positive_float(dt, "resample: dt [s]")
    a = gm.acceleration
    n = gm.n_samples
    if n == 1:
        return GroundMotion(dt=new_dt, acceleration=a, name=gm.name)
    ratio = new_dt / gm.dt
    n_new = int(math.floor((n - 1) / ratio + 1e-9)) + 1
    u = np.arange(n_new) * ratio  # position in old sample indices
    r = np.rint(u)
    u = np.where(np.abs(u - r) < 1e-9, r, u)
    u = np.minimum(u, n - 1)
    i0 = np.minimum(np.floor(u).astype(np.int64), n - 2)
    w = u - i0
    out = a[i0] * (1.0 - w) + a[i0 + 1] * w
    return GroundMotion(dt=new_dt, acceleration=out, name=gm.name)


def scale_to_pga(gm: GroundMotion, pga: float) -> GroundMotion:
    """Scale ``gm`` so that its peak ground acceleration is ``pga`` [m/s^2] (> 0)."""
    target = positive_float(pga, "scale_to_pga: pga [m/s^2]")
    current = gm.pga
    if current == 0.0:
        raise ValueError(f"scale_to_pga: motion {gm.name!r} is identically zero (pga=0), cannot scale")
    return GroundMotion(dt=gm.dt, acceleration=gm.acceleration * (target / current), name=gm.name)


def scale(gm: GroundMotion, factor: float) -> GroundMotion:
    """``gm`` times an intensity ``factor`` (finite, > 0), e.g. 0.5, 1.0, 1.5 times the record.

    The benchmark runs each record at several such multiples of its recorded intensity
    (rather than at a target PGA, see :func:`scale_to_pga`). The result is named
    ``"<name> x<factor>"``, e.g. ``"kobe x0.5"``, so the intensity travels with the motion.
    """
    f = positive_float(factor, "scale: factor")
    return GroundMotion(dt=gm.dt, acceleration=gm.acceleration * f, name=f"{gm.name} x{f:g}")


def fit_length(gm: GroundMotion, n_samples: int) -> GroundMotion:
    """Return ``gm`` with exactly ``n_samples`` samples.

    Longer: trailing zeros are appended (free vibration after the record). Shorter: the
    record is cut after ``n_samples`` samples.
    """
    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)):
        raise ValueError(f"fit_length: n_samples must be an integer, got {n_samples!r}")
    n_samples = int(n_samples)
    if n_samples < 1:
        raise ValueError(f"fit_length: n_samples must be >= 1, got n_samples={n_samples}")
    a = gm.acceleration
    if n_samples <= a.size:
        out = a[:n_samples]
    else:
        out = np.concatenate([a, np.zeros(n_samples - a.size)])
    return GroundMotion(dt=gm.dt, acceleration=out, name=gm.name)


# --------------------------------------------------------------------------------------
# Synthetic motions
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class SyntheticMotionSpec:
    """Parameters of the Clough-Penzien / Jennings-Housner-Tsai synthetic earthquake.

    Attributes:
        dt: sample interval [s].
        duration: time of the last sample [s]; ``n_samples = floor(duration/dt) + 1``.
        omega_g: Kanai-Tajimi ground frequency [rad/s] (> 0; 15.6 = firm soil).
        zeta_g: Kanai-Tajimi damping ratio [-] (> 0).
        omega_f: Clough-Penzien high-pass frequency [rad/s] (>= 0; 0 = pure Kanai-Tajimi).
        zeta_f: Clough-Penzien damping ratio [-] (> 0 when omega_f > 0).
        t_rise: end of the quadratic rise of the envelope [s] (> 0).
        t_strong_end: end of the strong-motion plateau [s] (>= t_rise).
        decay: exponential decay rate of the tail [1/s] (>= 0).
        pga: peak ground acceleration [m/s^2] the draw is scaled to exactly;
            ``None`` or 0 keeps the unit-intensity white-noise scale.
    """

    dt: float = 0.005
    duration: float = 48.0
    omega_g: float = 15.6
    zeta_g: float = 0.6
    omega_f: float = 1.6
    zeta_f: float = 0.6
    t_rise: float = 2.0
    t_strong_end: float = 15.0
    decay: float = 0.18
    pga: float | None = 0.725 * STANDARD_GRAVITY

    def __post_init__(self) -> None:
        def num(field: str) -> float:
            value = getattr(self, field)
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"SyntheticMotionSpec.{field} must be a number, got {field}={value!r}") from None
            if not math.isfinite(v):
                raise ValueError(f"SyntheticMotionSpec.{field} must be finite, got {field}={value!r}")
            object.__setattr__(self, field, v)
            return v

        def require(ok: bool, field: str, rule: str) -> None:
            if not ok:
                raise ValueError(
                    f"SyntheticMotionSpec.{field} must be {rule}, got {field}={getattr(self, field)!r}"
                )

        for f in ("dt", "duration", "omega_g", "zeta_g", "omega_f", "zeta_f", "t_rise", "t_strong_end", "decay"):
            num(f)
        require(self.dt > 0, "dt", "> 0 [s]")
        require(self.duration > 0, "duration", "> 0 [s]")
        require(self.duration >= self.dt, "duration", f">= dt={self.dt} [s]")
        require(self.omega_g > 0, "omega_g", "> 0 [rad/s]")
        require(self.zeta_g > 0, "zeta_g", "> 0")
        require(self.omega_f >= 0, "omega_f", ">= 0 [rad/s]")
        require(self.zeta_f >= 0, "zeta_f", ">= 0")
        if self.omega_f > 0:
            require(self.zeta_f > 0, "zeta_f", "> 0 when omega_f > 0")
        require(self.t_rise > 0, "t_rise", "> 0 [s]")
        require(self.t_strong_end >= self.t_rise, "t_strong_end", f">= t_rise={self.t_rise} [s]")
        require(self.decay >= 0, "decay", ">= 0 [1/s]")
        if self.pga is None:
            object.__setattr__(self, "pga", 0.0)
        num("pga")
        require(self.pga >= 0, "pga", ">= 0 [m/s^2] (0 or None = unscaled)")

    @property
    def n_samples(self) -> int:
        """Number of samples, ``floor(duration/dt) + 1`` (``t = 0 .. duration``)."""
        return int(math.floor(self.duration / self.dt + 1e-9)) + 1


@functools.lru_cache(maxsize=64)
def _filter_matrices(dt: float, omega_g: float, zeta_g: float, omega_f: float, zeta_f: float):
    """Exact discretisation of the (Clough-Penzien) filter: (Ad, L, C), Qd = L L^T.

    State s = [x_g, x_g', x_f, x_f'] (or [x_g, x_g'] when omega_f == 0), input w with unit
    intensity. Computed on the host in float64 (Van Loan 1978).
    """
    kg, cg = omega_g**2, 2.0 * zeta_g * omega_g
    if omega_f > 0.0:
        kf, cf = omega_f**2, 2.0 * zeta_f * omega_f
        A = np.array(
            [
                [0.0, 1.0, 0.0, 0.0],
                [-kg, -cg, 0.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
                [-kg, -cg, -kf, -cf],  # x_f'' = a_KT - cf x_f' - kf x_f, a_KT = -(cg x_g' + kg x_g)
            ]
        )
        B = np.array([[0.0], [-1.0], [0.0], [0.0]])
        C = np.array([-kg, -cg, -kf, -cf])  # a_CP = x_f''
    else:
        A = np.array([[0.0, 1.0], [-kg, -cg]])
        B = np.array([[0.0], [-1.0]])
        C = np.array([-kg, -cg])  # a_KT
    m = A.shape[0]
    M = np.zeros((2 * m, 2 * m))
    M[:m, :m] = -A
    M[:m, m:] = B @ B.T
    M[m:, m:] = A.T
    E = scipy.linalg.expm(M * dt)
    Ad = E[m:, m:].T
    Qd = Ad @ E[:m, m:]
    Qd = 0.5 * (Qd + Qd.T)
    lam, V = np.linalg.eigh(Qd)
    L = V * np.sqrt(np.clip(lam, 0.0, None))
    return Ad.astype(np.float32), L.astype(np.float32), C.astype(np.float32)


def _envelope(t: jax.Array, spec: SyntheticMotionSpec) -> jax.Array:
    rise = (t / spec.t_rise) ** 2
    tail = jnp.exp(-spec.decay * jnp.maximum(t - spec.t_strong_end, 0.0))
    return jnp.where(t < spec.t_rise, rise, jnp.where(t <= spec.t_strong_end, 1.0, tail))


def synthetic_acceleration(key: jax.Array, spec: SyntheticMotionSpec) -> jax.Array:
    """Draw a synthetic ground acceleration [m/s^2], float32, shape ``(spec.n_samples,)``.

    Pure function of ``key`` (a ``jax.random.PRNGKey``/``jax.random.key``): works under
    ``jax.jit(synthetic_acceleration, static_argnums=1)`` and ``jax.vmap`` over keys. White
    noise -> Kanai-Tajimi -> Clough-Penzien filter (exact discretisation, ``lax.scan``),
    times the Jennings-Housner-Tsai envelope, scaled to ``spec.pga`` if it is > 0. See the
    module docstring for the model. Sample ``k`` is at ``t = k * spec.dt``; the filter starts
    from rest. Memory: the noise draw is ``n_samples x 4`` float32 per motion.
    """
    if not isinstance(spec, SyntheticMotionSpec):
        raise TypeError(f"spec must be a SyntheticMotionSpec, got {type(spec).__name__}")
    Ad_np, L_np, C_np = _filter_matrices(spec.dt, spec.omega_g, spec.zeta_g, spec.omega_f, spec.zeta_f)
    n, m = spec.n_samples, Ad_np.shape[0]
    Ad, L, C = jnp.asarray(Ad_np), jnp.asarray(L_np), jnp.asarray(C_np)
    z = jax.random.normal(key, (n, m), dtype=jnp.float32)

    def step(s, zk):
        y = jnp.dot(C, s)
        return jnp.dot(Ad, s) + jnp.dot(L, zk), y

    _, y = jax.lax.scan(step, jnp.zeros((m,), jnp.float32), z)
    t = jnp.arange(n, dtype=jnp.float32) * jnp.float32(spec.dt)
    a = y * _envelope(t, spec).astype(jnp.float32)
    if spec.pga > 0.0:
        peak = jnp.max(jnp.abs(a))
        a = a * (jnp.float32(spec.pga) / jnp.maximum(peak, jnp.finfo(jnp.float32).tiny))
    return a.astype(jnp.float32)


_synthetic_jit = jax.jit(synthetic_acceleration, static_argnums=1)


def synthetic_motion(
    seed: int = 1992, spec: SyntheticMotionSpec = SyntheticMotionSpec(), name: str | None = None
) -> GroundMotion:
    """Host convenience: :func:`synthetic_acceleration` for ``jax.random.PRNGKey(seed)``.

    Runs on the CPU backend (so the result does not depend on which accelerator is present)
    and returns a float64 :class:`GroundMotion` [m/s^2] with ``dt = spec.dt`` [s].
    """
    cpu = jax.devices("cpu")[0]
    with jax.default_device(cpu):
        a = _synthetic_jit(jax.random.PRNGKey(int(seed)), spec)
        a = np.asarray(jax.device_get(a), dtype=np.float64)
    if name is None:
        name = f"synthetic Clough-Penzien (seed {int(seed)}, {spec.duration:g} s)"
    return GroundMotion(dt=spec.dt, acceleration=a, name=name)


DEFAULT_MOTION_NAME = "synthetic Clough-Penzien, Landers-like (seed 1992, PGA 0.725 g, 48 s)"


@functools.lru_cache(maxsize=1)
def default_motion() -> GroundMotion:
    """The embedded default motion used when no record file is given.

    ``synthetic_motion(seed=1992)`` with the default :class:`SyntheticMotionSpec`: 48 s at
    dt = 0.005 s (9601 samples), PGA 0.725 g = 7.11 m/s^2, strong phase 2-15 s. It is
    *synthetic* (Clough-Penzien filtered noise), loosely Landers-like in duration and PGA; it
    is NOT the real Landers/Lucerne record (RSN879), which is not shipped with the package.
    Deterministic (computed on the CPU backend; cached, the array is read-only).
    """
    return synthetic_motion(seed=1992, spec=SyntheticMotionSpec(), name=DEFAULT_MOTION_NAME)


def load_motion(source: str, factor: float | None = None, **kw) -> GroundMotion:
    """Load a motion by name or path, optionally times an intensity ``factor``.

    * ``"default"`` -> :func:`default_motion` (no reader keyword arguments);
    * a path ending in ``.AT2`` (any case) -> :func:`read_at2` (no reader keyword arguments);
    * any other existing file -> :func:`read_text` with ``**kw`` (``dt``, ``units``, ``name``,
      ``column``).

    ``factor`` is not a reader option: it applies to every source, as :func:`scale` after
    reading (``None`` leaves the motion, and its name, as read).

    Raises:
        FileNotFoundError: ``source`` is not ``"default"`` and no such file exists.
    """
    motion = _read_source(source, **kw)
    return motion if factor is None else scale(motion, factor)


def _read_source(source: str, **kw) -> GroundMotion:
    if isinstance(source, str) and source.strip() == "default":
        if kw:
            raise TypeError(f"load_motion('default') takes no keyword arguments, got {sorted(kw)}")
        return default_motion()
    path = Path(os.fspath(source)).expanduser()
    if not path.is_file():
        from .. import data

        if data.searched_by_default(path):  # a record named by file name (${record:NAME}): say where to get it
            raise data.RecordNotFound(data.missing_message(path.name))
        raise FileNotFoundError(f"ground-motion file not found: {str(path)!r} (source={source!r})")
    if path.suffix.lower() == ".at2":
        if kw:
            raise TypeError(f"load_motion: .AT2 files take no keyword arguments, got {sorted(kw)}")
        return read_at2(path)
    return read_text(path, **kw)
