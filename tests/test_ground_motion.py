"""Tests for jaxrl_delay.physics.ground_motion (CPU, fast)."""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.signal

from jaxrl_delay.physics.ground_motion import (
    STANDARD_GRAVITY,
    GroundMotion,
    RecordFormatError,
    SyntheticMotionSpec,
    default_motion,
    fit_length,
    load_motion,
    read_at2,
    read_text,
    resample,
    scale_to_pga,
    synthetic_acceleration,
    synthetic_motion,
)

RECORDS = Path(__file__).resolve().parents[2] / "shared" / "data" / "records"

# From shared/data/README.md: file -> (name, dt [s], NPTS, PGA [g], PGA [m/s^2], t(PGA) [s])
README_TABLE = {
    "RSN879_LANDERS_LCN260.AT2": ("Landers, 6/28/1992, Lucerne, 260", 0.005, 9625, 0.72516, 7.1114, 10.470),
    "RSN879_LANDERS_LCN345.AT2": ("Landers, 6/28/1992, Lucerne, 345", 0.005, 9625, 0.78876, 7.7351, 14.860),
    "RSN6_IMPVALL.I_I-ELC180.AT2": (
        "Imperial Valley-02, 5/19/1940, El Centro Array #9, 180", 0.010, 5372, 0.28080, 2.7537, 2.180),
    "elCentro.AT2": (
        "Data for El Centro 1940 North South Component (Peknold Version)", 0.020, 1559, 0.31882, 3.1266, 2.020),
}


def _records_dir() -> Path:
    if not RECORDS.is_dir():
        pytest.skip(f"shared ground-motion records not found at {RECORDS} (../shared next to the repo)")
    return RECORDS


def _record(name: str) -> Path:
    p = _records_dir() / name
    if not p.is_file():
        pytest.skip(f"record {p} not present")
    return p


def _write(tmp_path: Path, text: str, name: str = "rec.AT2") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _at2(header4: str, body: str, units: str = "ACCELERATION TIME SERIES IN UNITS OF G",
         line2: str = "Test event, 1/1/2000, Station, 090") -> str:
    return f"PEER NGA STRONG MOTION DATABASE RECORD\n{line2}\n{units}\n{header4}\n{body}"


VALS = np.array([0.001, -0.002, 0.003, -0.004, 0.005, -0.006, 0.007, -0.008, 0.009, -0.010, 0.011])


def _body(values, per_line: int, fmt: str = "{:15.7E}") -> str:
    rows = [values[i:i + per_line] for i in range(0, len(values), per_line)]
    return "\n".join("".join(fmt.format(v) for v in r) for r in rows) + "\n"


# --------------------------------------------------------------------------------------
# Real records
# --------------------------------------------------------------------------------------


def test_records_folder_has_all_readme_files():
    d = _records_dir()
    present = {p.name for p in d.iterdir() if p.suffix.lower() == ".at2"}
    assert set(README_TABLE) <= present


@pytest.mark.parametrize("fname", sorted(README_TABLE))
def test_real_record_matches_readme(fname):
    name, dt, npts, pga_g, pga_si, t_pga = README_TABLE[fname]
    gm = read_at2(_record(fname))
    assert gm.n_samples == npts
    assert gm.dt == pytest.approx(dt, rel=1e-12)
    assert gm.pga == pytest.approx(pga_si, rel=1e-4)
    assert gm.pga / STANDARD_GRAVITY == pytest.approx(pga_g, rel=1e-4)
    assert gm.time[np.argmax(np.abs(gm.acceleration))] == pytest.approx(t_pga, abs=1e-9)
    assert gm.duration == pytest.approx((npts - 1) * dt)
    assert gm.name == name
    assert gm.acceleration.dtype == np.float64 and not gm.acceleration.flags.writeable


def test_every_file_in_records_folder_reads():
    files = sorted(p for p in _records_dir().iterdir() if p.is_file() and p.suffix.lower() == ".at2")
    assert files
    for p in files:
        gm = load_motion(str(p))
        assert gm.n_samples > 0 and np.isfinite(gm.acceleration).all() and gm.pga > 0


def test_lcn260_first_sample_kept_and_converted():
    gm = read_at2(_record("RSN879_LANDERS_LCN260.AT2"))
    # first value in the file is -.7119822E-02 g; no zero is prepended
    assert gm.acceleration[0] == pytest.approx(-0.7119822e-02 * STANDARD_GRAVITY, rel=1e-12)
    assert gm.time[0] == 0.0


def test_a_long_record_reads_every_sample(tmp_path):
    rng = np.random.default_rng(0)
    vals = rng.normal(scale=0.1, size=10_000)
    p = _write(tmp_path, _at2("NPTS=  10000, DT=   .0050 SEC,", _body(vals, 5)))
    gm = read_at2(p)
    assert gm.n_samples == 10_000 and gm.dt == 0.005
    written = np.array(_body(vals, 5).split(), dtype=float)  # the values as the file holds them
    np.testing.assert_allclose(gm.acceleration, written * STANDARD_GRAVITY, rtol=1e-12)


# --------------------------------------------------------------------------------------
# AT2 header / body variants
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "header4",
    [
        "NPTS=     11, DT=   .0050 SEC,",
        "NPTS=     11, DT=   .0050 SEC",
        "NPTS=11,DT=.0050SEC",
        "npts=  11, dt=  0.005 sec,",
        "NPTS=  11, DT= .00500 SEC                                      ",
        "  11  .0050  NPTS, DT",
        "     11    0.00500    NPTS, DT",
    ],
)
def test_header_variants(tmp_path, header4):
    gm = read_at2(_write(tmp_path, _at2(header4, _body(VALS, 5))))
    assert gm.n_samples == 11
    assert gm.dt == pytest.approx(0.005, rel=1e-12)
    np.testing.assert_allclose(gm.acceleration, VALS * STANDARD_GRAVITY, rtol=1e-6)
    assert gm.name == "Test event, 1/1/2000, Station, 090"


@pytest.mark.parametrize("per_line,fmt", [(8, "{:10.5f}"), (1, "{:15.7E}"), (5, "{:15.7E}"), (3, " {:.6e} ")])
def test_values_per_line(tmp_path, per_line, fmt):
    gm = read_at2(_write(tmp_path, _at2("NPTS=  11, DT=  .01 SEC", _body(VALS, per_line, fmt))))
    np.testing.assert_allclose(gm.acceleration, VALS * STANDARD_GRAVITY, rtol=1e-6, atol=1e-12)


def test_fortran_formats_and_d_exponent(tmp_path):
    body = "  -.7119822E-02   0.00630  1.0D-02  -2.5d-03  .5e+00\n  3  +4.0E1\n"
    gm = read_at2(_write(tmp_path, _at2("NPTS= 7, DT= .02 SEC", body)))
    expect = np.array([-0.7119822e-2, 0.0063, 1.0e-2, -2.5e-3, 0.5, 3.0, 40.0]) * STANDARD_GRAVITY
    np.testing.assert_allclose(gm.acceleration, expect, rtol=1e-12)


@pytest.mark.parametrize(
    "units,factor",
    [
        ("ACCELERATION TIME SERIES IN UNITS OF G", STANDARD_GRAVITY),
        ("The units are (g)", STANDARD_GRAVITY),
        ("ACCELERATION TIME SERIES IN UNITS OF CM/S/S", 0.01),
        ("ACCELERATION IN CM/SEC^2", 0.01),
        ("ACCELERATION TIME SERIES IN UNITS OF M/S/S", 1.0),
        ("acceleration in m/s2", 1.0),
    ],
)
def test_units_line(tmp_path, units, factor):
    gm = read_at2(_write(tmp_path, _at2("NPTS= 11, DT= .01 SEC", _body(VALS, 5), units=units)))
    np.testing.assert_allclose(gm.acceleration, VALS * factor, rtol=1e-6)


@pytest.mark.parametrize("units", ["ACCELERATION TIME SERIES IN UNITS OF FURLONGS", "VELOCITY TIME SERIES IN UNITS OF CM/S"])
def test_bad_units_rejected(tmp_path, units):
    p = _write(tmp_path, _at2("NPTS= 11, DT= .01 SEC", _body(VALS, 5), units=units))
    with pytest.raises(RecordFormatError, match="line 3") as exc:
        read_at2(p)
    assert str(p) in str(exc.value)


def test_non_peer_banner_names_by_line1(tmp_path):
    text = "My record description\n3 points at 0.01 s\nThe units are (g)\nNPTS=  3, DT= .01000 SEC\n 0.1 0.2 0.3"
    gm = read_at2(_write(tmp_path, text))
    assert gm.name == "My record description"
    np.testing.assert_allclose(gm.acceleration, [0.1 * STANDARD_GRAVITY, 0.2 * STANDARD_GRAVITY, 0.3 * STANDARD_GRAVITY])


# --------------------------------------------------------------------------------------
# Malformed AT2
# --------------------------------------------------------------------------------------


def _raises(path: Path, *fragments: str) -> str:
    with pytest.raises(RecordFormatError) as exc:
        read_at2(path)
    msg = str(exc.value)
    assert str(path) in msg, msg
    for frag in fragments:
        assert frag in msg, (frag, msg)
    return msg


def test_no_header(tmp_path):
    _raises(_write(tmp_path, _at2("THIS IS NOT A HEADER", _body(VALS, 5))), "no header", "THIS IS NOT A HEADER")
    _raises(_write(tmp_path, _at2("NPTS= abc, DT= .005 SEC", _body(VALS, 5)), "b.AT2"), "no header", "abc")
    _raises(_write(tmp_path, _at2("DT= .005 SEC", _body(VALS, 5)), "c.AT2"), "no header")
    _raises(_write(tmp_path, "PEER NGA\nevent\n", "d.AT2"), "no header")
    # values with no header at all
    _raises(_write(tmp_path, _body(VALS, 5), "e.AT2"), "no header")


def test_empty_file(tmp_path):
    _raises(_write(tmp_path, ""), "empty")
    _raises(_write(tmp_path, "  \n\n", "blank.AT2"), "empty")


def test_count_mismatch_names_both_numbers(tmp_path):
    _raises(_write(tmp_path, _at2("NPTS=  12, DT= .005 SEC", _body(VALS, 5))), "11", "12", "NPTS")
    _raises(_write(tmp_path, _at2("NPTS=  10, DT= .005 SEC", _body(VALS, 5)), "b.AT2"), "11", "10")
    _raises(_write(tmp_path, _at2("NPTS=  10, DT= .005 SEC", ""), "c.AT2"), "0", "10")


def test_non_numeric_token_names_line_and_token(tmp_path):
    body = "  .1E-02  .2E-02\n  .3E-02  .4X-02\n"
    _raises(_write(tmp_path, _at2("NPTS=  4, DT= .005 SEC", body)), "line 6", "'.4X-02'")
    body = "  .1E-02  .2E-02  .3E-02\n  *******\n"
    _raises(_write(tmp_path, _at2("NPTS=  4, DT= .005 SEC", body), "b.AT2"), "line 6", "*******")


@pytest.mark.parametrize("bad", ["NaN", "nan", "inf", "-Infinity"])
def test_non_finite_value(tmp_path, bad):
    body = f"  .1E-02  .2E-02\n  .3E-02 {bad}\n"
    _raises(_write(tmp_path, _at2("NPTS=  4, DT= .005 SEC", body)), "non-finite", bad, "line 6")


@pytest.mark.parametrize("header4,frag", [
    ("NPTS=  11, DT=   .0000 SEC", "DT"),
    ("NPTS=  11, DT=  -.0050 SEC", "-.0050"),
    ("  11  -.0050  NPTS, DT", "-.0050"),
    ("NPTS=   0, DT=   .0050 SEC", "NPTS=0"),
    ("NPTS=  -5, DT=   .0050 SEC", "NPTS=-5"),
    ("NPTS=  2.5, DT=   .0050 SEC", "2.5"),
])
def test_bad_dt_npts(tmp_path, header4, frag):
    _raises(_write(tmp_path, _at2(header4, _body(VALS, 5))), "line 4", frag)


def test_missing_file():
    with pytest.raises(FileNotFoundError):
        read_at2("/nonexistent/dir/rec.AT2")


# --------------------------------------------------------------------------------------
# GroundMotion
# --------------------------------------------------------------------------------------


def test_groundmotion_validation():
    with pytest.raises(ValueError, match="dt"):
        GroundMotion(dt=-1, acceleration=np.zeros(3))
    with pytest.raises(ValueError, match="dt"):
        GroundMotion(dt=float("nan"), acceleration=np.zeros(3))
    with pytest.raises(ValueError, match="dt"):
        GroundMotion(dt=0.0, acceleration=np.zeros(3))
    with pytest.raises(ValueError, match="acceleration.*1-D"):
        GroundMotion(dt=0.01, acceleration=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="acceleration.*non-empty"):
        GroundMotion(dt=0.01, acceleration=np.zeros(0))
    with pytest.raises(ValueError, match=r"acceleration\[1\]=inf"):
        GroundMotion(dt=0.01, acceleration=[0.0, np.inf, 1.0])


def test_groundmotion_properties_and_immutability():
    src = np.array([1.0, -3.0, 2.0], dtype=np.float32)
    gm = GroundMotion(dt=0.5, acceleration=src, name="x")
    assert gm.n_samples == 3 and gm.duration == 1.0 and gm.pga == 3.0
    np.testing.assert_array_equal(gm.time, [0.0, 0.5, 1.0])
    assert gm.acceleration.dtype == np.float64
    with pytest.raises(ValueError):
        gm.acceleration[0] = 5.0
    src[0] = 99.0  # the motion holds its own copy
    assert gm.acceleration[0] == 1.0
    with pytest.raises(Exception):
        gm.dt = 1.0  # frozen
    assert gm == GroundMotion(dt=0.5, acceleration=[1.0, -3.0, 2.0], name="x")
    assert gm != GroundMotion(dt=0.5, acceleration=[1.0, -3.0, 2.5], name="x")
    assert hash(gm) == hash(GroundMotion(dt=0.5, acceleration=[1.0, -3.0, 2.0], name="x"))
    assert "n_samples=3" in repr(gm)


# --------------------------------------------------------------------------------------
# read_text
# --------------------------------------------------------------------------------------


def test_read_text_one_column(tmp_path):
    p = _write(tmp_path, "# acceleration in g\n0.1\n-0.2\n\n0.3\n", "one.txt")
    gm = read_text(p, dt=0.02, units="g")
    assert gm.dt == 0.02 and gm.name == "one"
    np.testing.assert_allclose(gm.acceleration, np.array([0.1, -0.2, 0.3]) * STANDARD_GRAVITY)
    with pytest.raises(RecordFormatError, match="dt"):
        read_text(p)
    gm = read_text(p, dt=0.02, units="cm/s2", name="custom")
    np.testing.assert_allclose(gm.acceleration, [0.001, -0.002, 0.003])
    assert gm.name == "custom"


def test_read_text_two_columns(tmp_path):
    t = np.arange(6) * 0.01
    a = np.array([0.0, 1.0, -2.0, 3.0, -4.0, 5.0])
    p = _write(tmp_path, "# time [s]  acc [m/s2]\n" + "".join(f"{ti:.4f}  {ai:.3e}\n" for ti, ai in zip(t, a)), "two.dat")
    gm = read_text(p)
    assert gm.dt == pytest.approx(0.01, rel=1e-12)
    np.testing.assert_allclose(gm.acceleration, a)
    # comma separated, time origin not zero -> shifted
    p2 = _write(tmp_path, "".join(f"{ti + 2.0:.4f}, {ai}\n" for ti, ai in zip(t, a)), "two.csv")
    gm2 = read_text(p2, units="g")
    np.testing.assert_allclose(gm2.acceleration, a * STANDARD_GRAVITY)
    assert gm2.time[0] == 0.0
    with pytest.raises(RecordFormatError, match="disagrees"):
        read_text(p, dt=0.02)


def test_read_text_non_uniform_time_rejected(tmp_path):
    lines = ["0.00 1.0", "0.01 2.0", "0.02 3.0", "0.035 4.0", "0.04 5.0"]
    p = _write(tmp_path, "# header\n" + "\n".join(lines) + "\n", "nu.txt")
    with pytest.raises(RecordFormatError, match="non-uniform") as exc:
        read_text(p)
    msg = str(exc.value)
    assert str(p) in msg and "line 5" in msg and "row 4" in msg


def test_read_text_errors(tmp_path):
    with pytest.raises(ValueError, match="units"):
        read_text(_write(tmp_path, "1\n2\n", "u.txt"), dt=0.01, units="ft/s2")
    with pytest.raises(RecordFormatError, match=r"line 3.*'abc'"):
        read_text(_write(tmp_path, "1\n2\nabc\n", "a.txt"), dt=0.01)
    with pytest.raises(RecordFormatError, match=r"line 2.*non-finite.*nan"):
        read_text(_write(tmp_path, "1\nnan\n", "n.txt"), dt=0.01)
    with pytest.raises(RecordFormatError, match=r"line 3: 2 column"):
        read_text(_write(tmp_path, "1\n2\n3 4\n", "c.txt"), dt=0.01)
    with pytest.raises(RecordFormatError, match="3 columns"):
        read_text(_write(tmp_path, "1 2 3\n", "c3.txt"), dt=0.01)
    with pytest.raises(RecordFormatError, match="no data"):
        read_text(_write(tmp_path, "# only a comment\n", "e.txt"), dt=0.01)
    with pytest.raises(RecordFormatError, match="empty"):
        read_text(_write(tmp_path, "", "z.txt"), dt=0.01)
    with pytest.raises(RecordFormatError, match="increase"):
        read_text(_write(tmp_path, "0.02 1\n0.01 2\n0.0 3\n", "d.txt"))
    with pytest.raises(ValueError, match="dt"):
        read_text(_write(tmp_path, "1\n", "neg.txt"), dt=-0.01)


# --------------------------------------------------------------------------------------
# resample / scale_to_pga / fit_length
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("new_dt", [0.01, 0.003, 0.0125, 0.05])
def test_resample_linear_ramp_exact(new_dt):
    gm = GroundMotion(dt=0.005, acceleration=3.0 * np.arange(2001) * 0.005 - 1.0)  # 10 s ramp
    rs = resample(gm, new_dt)
    assert rs.dt == new_dt
    assert rs.time[-1] <= gm.duration + 1e-12 and gm.duration - rs.time[-1] < new_dt
    np.testing.assert_allclose(rs.acceleration, 3.0 * rs.time - 1.0, rtol=0, atol=1e-12)


def test_resample_lcn260_keeps_even_samples():
    gm = read_at2(_record("RSN879_LANDERS_LCN260.AT2"))
    rs = resample(gm, 0.01)
    assert rs.n_samples == 4813 and rs.duration == pytest.approx(48.12)
    np.testing.assert_array_equal(rs.acceleration, gm.acceleration[::2])
    assert rs.name == gm.name


def test_scale_to_pga():
    gm = GroundMotion(dt=0.01, acceleration=[0.5, -2.0, 1.0], name="s")
    s = scale_to_pga(gm, 3.0)
    assert s.pga == pytest.approx(3.0, rel=1e-14)
    np.testing.assert_allclose(s.acceleration, [0.75, -3.0, 1.5])
    assert s.dt == gm.dt and s.name == "s"
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="pga"):
            scale_to_pga(gm, bad)
    with pytest.raises(ValueError, match="zero"):
        scale_to_pga(GroundMotion(dt=0.01, acceleration=[0.0, 0.0]), 1.0)


def test_fit_length():
    gm = GroundMotion(dt=0.01, acceleration=[1.0, 2.0, 3.0])
    longer = fit_length(gm, 5)
    np.testing.assert_array_equal(longer.acceleration, [1.0, 2.0, 3.0, 0.0, 0.0])
    np.testing.assert_array_equal(fit_length(gm, 2).acceleration, [1.0, 2.0])
    assert fit_length(gm, 3) == gm
    assert longer.dt == gm.dt
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="n_samples"):
            fit_length(gm, bad)
    assert fit_length(gm, np.int64(4)).n_samples == 4


# --------------------------------------------------------------------------------------
# Synthetic motions
# --------------------------------------------------------------------------------------

SHORT = SyntheticMotionSpec(duration=20.0, t_rise=2.0, t_strong_end=8.0, decay=0.5)
_jit_draw = jax.jit(synthetic_acceleration, static_argnums=1)


def test_spec_validation():
    assert SyntheticMotionSpec().n_samples == 9601
    assert SyntheticMotionSpec(dt=0.01, duration=1.0).n_samples == 101
    for field, value in [("dt", 0.0), ("dt", -0.01), ("duration", -1.0), ("omega_g", 0.0),
                         ("zeta_g", -0.1), ("omega_f", -1.0), ("t_rise", 0.0), ("decay", -0.1),
                         ("pga", -1.0), ("dt", float("nan")), ("duration", "long")]:
        with pytest.raises(ValueError, match=field) as exc:
            SyntheticMotionSpec(**{field: value})
        assert repr(value) in str(exc.value)
    with pytest.raises(ValueError, match="t_strong_end"):
        SyntheticMotionSpec(t_rise=5.0, t_strong_end=3.0)
    assert SyntheticMotionSpec(pga=None).pga == 0.0
    assert hash(SyntheticMotionSpec()) == hash(SyntheticMotionSpec())


def test_synthetic_jit_vmap_determinism_and_pga():
    keys = jax.random.split(jax.random.PRNGKey(0), 3)
    batch = jax.jit(jax.vmap(synthetic_acceleration, in_axes=(0, None)), static_argnums=1)(keys, SHORT)
    assert batch.shape == (3, SHORT.n_samples) and batch.dtype == jnp.float32
    batch = np.asarray(batch)
    assert np.isfinite(batch).all()
    # vmap agrees with single draws; same key -> identical
    single = np.asarray(_jit_draw(keys[1], SHORT))
    np.testing.assert_allclose(batch[1], single, rtol=1e-5, atol=1e-5 * SHORT.pga)
    np.testing.assert_array_equal(single, np.asarray(_jit_draw(keys[1], SHORT)))
    # different keys differ
    assert not np.allclose(batch[0], batch[1]) and not np.allclose(batch[1], batch[2])
    # scaled to exactly the requested PGA
    np.testing.assert_allclose(np.abs(batch).max(axis=1), SHORT.pga, rtol=1e-5)
    # new-style typed keys work too
    typed = np.asarray(_jit_draw(jax.random.key(5), SHORT))
    assert np.abs(typed).max() == pytest.approx(SHORT.pga, rel=1e-5)


def test_synthetic_envelope_shape():
    spec = SyntheticMotionSpec()  # 48 s, rise 2 s, strong to 15 s, decay 0.18/s
    a = np.asarray(_jit_draw(jax.random.PRNGKey(3), spec), dtype=np.float64)
    t = np.arange(a.size) * spec.dt
    rms = lambda m: np.sqrt(np.mean(a[m] ** 2))  # noqa: E731
    strong = rms((t >= 2.0) & (t <= 15.0))
    assert rms(t < 0.5) < 0.1 * strong
    assert rms(t > 44.0) < 0.02 * strong  # envelope exp(-0.18*29) ~ 5e-3
    # the PGA falls in the strong phase (envelope >= 0.5 there only up to ~18.9 s)
    assert 1.0 <= t[np.argmax(np.abs(a))] <= 19.0


def _kt_h2(w, wg, zg):
    return (wg**4 + 4 * zg**2 * wg**2 * w**2) / ((wg**2 - w**2) ** 2 + 4 * zg**2 * wg**2 * w**2)


def _cp_h2(w, wf, zf):
    return w**4 / ((wf**2 - w**2) ** 2 + 4 * zf**2 * wf**2 * w**2)


def _welch_smoothed(a, dt):
    f, p = scipy.signal.welch(a, fs=1.0 / dt, nperseg=2048)
    k = np.ones(5) / 5.0  # ~0.5 Hz running mean
    return f, np.convolve(p, k, mode="same")


@pytest.mark.parametrize("omega_f", [0.0, 1.6])
def test_synthetic_spectrum_matches_analytic(omega_f):
    """Stationary draw (flat envelope, unscaled): Welch PSD vs the analytic filter PSD.

    Unit-intensity white noise has a one-sided PSD of 2 (m/s^2)^2/Hz, so the output's
    one-sided PSD is 2 |H_KT|^2 (|H_CP|^2), independent of the implementation.
    """
    spec = SyntheticMotionSpec(duration=600.0, omega_f=omega_f, t_rise=1e-6, t_strong_end=600.0, pga=None)
    a = np.asarray(_jit_draw(jax.random.PRNGKey(7), spec), dtype=np.float64)
    a = a[int(10.0 / spec.dt):]  # drop the start-from-rest transient
    f, p = _welch_smoothed(a, spec.dt)
    w = 2 * np.pi * f
    g = 2.0 * _kt_h2(w, spec.omega_g, spec.zeta_g)
    if omega_f > 0:
        g = g * _cp_h2(w, spec.omega_f, spec.zeta_f)
    f_kt = spec.omega_g / (2 * np.pi)
    band = (f > 0.3) & (f < 0.3 * f_kt * 10)
    f_peak = f[band][np.argmax(p[band])]
    f_peak_analytic = f[band][np.argmax(g[band])]
    if omega_f == 0.0:
        assert abs(f_peak - f_kt) < 0.3 * f_kt, (f_peak, f_kt)
    assert abs(f_peak - f_peak_analytic) < 0.25 * f_peak_analytic, (f_peak, f_peak_analytic)
    shape = (f > 0.5) & (f < 12.0)
    ratio = p[shape] / g[shape]
    assert 0.75 < ratio.min() and ratio.max() < 1.33, (ratio.min(), ratio.max())
    assert np.mean(ratio) == pytest.approx(1.0, abs=0.1)
    if omega_f > 0:
        # the high-pass stage removes low frequencies relative to Kanai-Tajimi (|H_KT| ~ 1 there)
        f_raw, p_raw = scipy.signal.welch(a, fs=1.0 / spec.dt, nperseg=8192)
        low = (f_raw > 0.03) & (f_raw < 0.1)  # below omega_f/(2 pi) = 0.25 Hz
        kt_low = 2.0 * _kt_h2(2 * np.pi * f_raw[low], spec.omega_g, spec.zeta_g)
        assert np.mean(p_raw[low]) < 0.1 * np.mean(kt_low)


def test_synthetic_motion_wrapper():
    gm = synthetic_motion(seed=4, spec=SHORT)
    assert isinstance(gm, GroundMotion) and gm.acceleration.dtype == np.float64
    assert gm.dt == SHORT.dt and gm.n_samples == SHORT.n_samples
    assert gm.pga == pytest.approx(SHORT.pga, rel=1e-5)
    np.testing.assert_array_equal(gm.acceleration, synthetic_motion(seed=4, spec=SHORT).acceleration)
    assert "4" in gm.name
    assert synthetic_motion(seed=4, spec=SHORT, name="n").name == "n"


def test_default_motion():
    a, b = default_motion(), default_motion()
    assert a == b
    np.testing.assert_array_equal(a.acceleration, synthetic_motion(seed=1992).acceleration)
    assert np.isfinite(a.acceleration).all()
    assert a.name == "synthetic Clough-Penzien, Landers-like (seed 1992, PGA 0.725 g, 48 s)"
    assert a.dt == 0.005 and a.n_samples == 9601 and a.duration == pytest.approx(48.0)
    assert a.pga == pytest.approx(0.725 * STANDARD_GRAVITY, rel=1e-5)
    assert not a.acceleration.flags.writeable


# --------------------------------------------------------------------------------------
# load_motion
# --------------------------------------------------------------------------------------


def test_load_motion_dispatch(tmp_path):
    assert load_motion("default") == default_motion()
    p = _write(tmp_path, _at2("NPTS= 11, DT= .01 SEC", _body(VALS, 5)), "x.at2")
    assert load_motion(str(p)) == read_at2(p)
    q = _write(tmp_path, "1\n2\n3\n", "x.txt")
    gm = load_motion(str(q), dt=0.1, units="g")
    np.testing.assert_allclose(gm.acceleration, np.array([1.0, 2.0, 3.0]) * STANDARD_GRAVITY)
    missing = str(tmp_path / "nope.AT2")
    with pytest.raises(FileNotFoundError, match="nope.AT2"):
        load_motion(missing)
    with pytest.raises(FileNotFoundError, match="defaultt"):
        load_motion("defaultt")


# --------------------------------------------------------------------------------------
# Multi-column channel files, intensity factors
# --------------------------------------------------------------------------------------

from jaxrl_delay.physics.ground_motion import scale  # noqa: E402

# FDZ-style file: '%' comment lines, two channel columns (no time column), cm/s^2
CHANNELS = np.array([[0.0, 0.0], [-10.5, -20.4], [30.0, 19.6], [-40.2, 5.0], [12.0, -50.0]])


def _channel_file(tmp_path: Path) -> Path:
    text = "%Test event. First column FN, second FP.\n%Acc. in cm/sec^2 and dt=0.005 sec.\n"
    text += "".join(f"{fn:.2E}\t\t{fp:.2E}\n" for fn, fp in CHANNELS)
    return _write(tmp_path, text, "fdz_like.txt")


@pytest.mark.parametrize("column", [0, 1])
def test_read_text_channel_column(tmp_path, column):
    p = _channel_file(tmp_path)
    gm = read_text(p, dt=0.005, units="cm/s2", column=column)
    assert gm.dt == 0.005 and gm.n_samples == 5
    np.testing.assert_allclose(gm.acceleration, CHANNELS[:, column] * 0.01, rtol=1e-12)  # cm/s^2 -> m/s^2
    assert gm.name == f"fdz_like [column {column}]"
    assert read_text(p, dt=0.005, units="cm/s2", column=column, name="n").name == "n"
    # load_motion passes column through, and the intensity factor after reading
    lm = load_motion(str(p), dt=0.005, units="cm/s2", column=column, factor=1.5)
    np.testing.assert_allclose(lm.acceleration, CHANNELS[:, column] * 0.015, rtol=1e-12)
    assert lm.name == f"fdz_like [column {column}] x1.5"


def test_read_text_channel_column_errors(tmp_path):
    p = _channel_file(tmp_path)
    with pytest.raises(RecordFormatError) as exc:
        read_text(p, dt=0.005, units="cm/s2", column=2)
    msg = str(exc.value)
    assert str(p) in msg and "line 3" in msg and "column=2" in msg and "2 column(s)" in msg
    for bad in (-1, 1.0, True, "0"):
        with pytest.raises(ValueError, match=rf"column={bad!r}") as exc:
            read_text(p, dt=0.005, column=bad)
        assert str(p) in str(exc.value)
    with pytest.raises(RecordFormatError, match="needs dt") as exc:
        read_text(p, column=0)
    assert str(p) in str(exc.value)
    # a channel file read without column is still taken as (time, acceleration): time decreases
    with pytest.raises(RecordFormatError, match="time column"):
        read_text(p, units="cm/s2")


def test_read_text_percent_comments_without_column(tmp_path):
    p = _write(tmp_path, "% acceleration in g\n0.1\n# another comment\n-0.2\n", "pc.txt")
    np.testing.assert_allclose(read_text(p, dt=0.01, units="g").acceleration, np.array([0.1, -0.2]) * STANDARD_GRAVITY)


def test_read_text_channel_column_any_width(tmp_path):
    p = _write(tmp_path, "% three channels\n1 2 3\n4 5 6\n", "three.txt")
    np.testing.assert_array_equal(read_text(p, dt=0.01, column=2).acceleration, [3.0, 6.0])
    with pytest.raises(RecordFormatError, match="3 columns"):
        read_text(p, dt=0.01)  # without column the 1-or-2 column rule still holds


def test_scale_by_intensity_factor():
    gm = GroundMotion(dt=0.01, acceleration=[0.5, -2.0, 1.0], name="kobe")
    half = scale(gm, 0.5)
    assert half.pga == 0.5 * gm.pga
    np.testing.assert_array_equal(half.acceleration, [0.25, -1.0, 0.5])
    assert half.dt == gm.dt and half.name == "kobe x0.5"
    assert scale(gm, 1.0).name == "kobe x1" and scale(gm, 1.5).pga == pytest.approx(3.0)
    for bad in (0.0, -0.5, float("nan"), float("inf"), "big"):
        with pytest.raises(ValueError, match="factor") as exc:
            scale(gm, bad)
        assert repr(bad) in str(exc.value)
    assert load_motion("default", factor=0.5).pga == pytest.approx(0.5 * default_motion().pga)
    assert load_motion("default").name == default_motion().name  # no factor: name unchanged


# file -> PGA of column 0 (fault-normal) and column 1 (fault-parallel) [cm/s^2], from shared/data/README.md
FDZ_RECORDS = {
    "FDZ_kobe_JMA_FN_FP.txt": (825.0, 619.0),
    "FDZ_northridge_sylmar_FN_FP.txt": (858.0, 593.0),
}


@pytest.mark.parametrize("fname", sorted(FDZ_RECORDS))
def test_real_fdz_records(fname):
    path = _record(fname)
    for column, pga_cm in enumerate(FDZ_RECORDS[fname]):
        gm = read_text(path, dt=0.005, units="cm/s2", column=column)
        assert gm.n_samples == 6000 and gm.dt == 0.005
        assert gm.duration == pytest.approx(29.995)
        assert gm.pga == pytest.approx(pga_cm * 0.01, rel=1e-12)  # m/s^2
