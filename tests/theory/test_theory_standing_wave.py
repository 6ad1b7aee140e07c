"""Tests of mpsjax.theory.standing_wave against docs/benchmarks.md sections 1.2-1.5."""

import math

import numpy as np
import pytest

from mpsjax.theory.standing_wave import StandingWave


def half_unit(printed: str) -> float:
    """Half a unit in the last printed digit: the rounding error of a printed value."""
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    return 0.5 * 10.0**-decimals


# Rounding tolerance plus a 1e-12 margin for binary representation of the printed value.
EPS_REPR = 1e-12

# docs/benchmarks.md section 1.3: (L, d, a, m, k, omega, T, omega2, a^2 k/(8 th^3)), values as printed.
TABLE_1_3 = [
    (1.0, 0.5, 0.05, 1, "3.1416", "5.3166", "1.1818", "7.8363", "0.00127"),
    (1.0, 0.5, 0.05, 2, "6.2832", "7.8363", "0.8018", "11.1029", "0.00199"),
    (1.0, 0.5, 0.10, 1, "3.1416", "5.3166", "1.1818", "7.8363", "0.00509"),
    (2.0, 1.0, 0.10, 1, "1.5708", "3.7594", "1.6713", "5.5411", "0.00255"),
    (2.0, 1.0, 0.10, 2, "3.1416", "5.5411", "1.1339", "7.8510", "0.00397"),
]


@pytest.mark.parametrize("row", TABLE_1_3, ids=lambda r: f"L{r[0]}-d{r[1]}-a{r[2]}-m{r[3]}")
def test_constants_match_table_1_3(row):
    L, d, a, m, *printed = row
    w = StandingWave(length=L, depth=d, amplitude=a, mode=m)
    computed = [w.k, w.omega, w.period, w.omega2, w.eta2_coefficient]
    for value, text in zip(computed, printed):
        # Tolerance: half a unit in the printed last digit (the table's rounding).
        assert abs(value - float(text)) <= half_unit(text) + EPS_REPR, (text, value)


def test_omega2_identity():
    # omega_2^2 = 2 g k tanh(2kd) = 4 omega^2/(1 + th^2) (double-angle identity for tanh);
    # tolerance: a few float64 ulps of omega_2^2 ~ 61.
    for m in (1, 2, 3):
        w = StandingWave(length=1.0, depth=0.5, amplitude=0.05, mode=m)
        assert w.omega2**2 == pytest.approx(4 * w.omega**2 / (1 + w.th**2), rel=1e-14)


def test_eta2_vanishes_at_t0():
    w = StandingWave(length=1.0, depth=0.5, amplitude=0.05, mode=1)
    x = np.linspace(0.0, 1.0, 101)
    # Bracket at t=0: th^2 + th^4 + (3 - th^2) - (3 + th^4) = 0 exactly; the float64
    # sum of O(3) terms leaves <= ~4 ulp(3) ~ 2e-15, times the coefficient 1.3e-3.
    assert np.max(np.abs(w.eta2(x, 0.0))) <= 1e-17
    np.testing.assert_allclose(w.elevation(x, 0.0), 0.05 * np.cos(np.pi * x), rtol=0, atol=1e-17)


@pytest.mark.parametrize("mode", [1, 2, 3])
def test_eta2_tank_mean_is_zero(mode):
    w = StandingWave(length=1.0, depth=0.5, amplitude=0.05, mode=mode)
    n = 2001
    x = np.linspace(0.0, w.length, n)
    t = np.array([0.3, 0.77, 1.9, 4.2])
    eta2 = w.eta2(x[:, None], t[None, :])
    mean = np.trapezoid(eta2, x, axis=0) / w.length
    # cos(2 m pi x / L) integrated over whole periods: the trapezoid rule is exact for a
    # periodic trigonometric polynomial of degree < n, so only round-off remains:
    # ~ n * eps * max|eta2| ~ 2e3 * 2.2e-16 * 1e-2 ~ 5e-15 m.
    assert np.max(np.abs(mean)) <= n * np.finfo(float).eps * np.max(np.abs(eta2))
    assert np.max(np.abs(eta2)) > 1e-4  # the integrand is not trivially zero


def test_linear_limit_eta2_over_eta1_is_order_ka():
    L, d = 1.0, 0.5
    x = np.linspace(0.0, L, 201)[:, None]
    t = np.linspace(0.0, 5.0, 501)[None, :]
    ratios = []
    for a in (1e-2, 1e-3, 1e-4, 1e-5):
        w = StandingWave(length=L, depth=d, amplitude=a)
        ratio = np.max(np.abs(w.eta2(x, t))) / np.max(np.abs(w.eta1(x, t)))
        ka = w.k * a
        # |bracket| <= th^2 + th^4 + |3 - th^2| + |3 + th^4| = 6 + 2 th^4, so
        # max|eta2| / a <= ka (3 + th^4) / (4 th^3).
        assert ratio <= ka * (3 + w.th**4) / (4 * w.th**3)
        ratios.append(ratio / ka)
    # eta2 / eta1 = O(ka) with an a-independent constant: equal to round-off (1e-12 rel).
    np.testing.assert_allclose(ratios, ratios[0], rtol=1e-12)
    assert ratios[-1] * StandingWave(L, d, 1e-5).k * 1e-5 < 1e-4  # -> 0 as a -> 0


# docs/benchmarks.md section 1.4: L = 1.0, d = 0.5, a = 0.05; (t, m=1 centre eta2, m=1 left wall eta,
# m=2 centre eta), printed to 1e-5 m.
TABLE_1_4 = [
    ("0.00", "0.00000", "+0.05000", "-0.05000"),
    ("0.25", "-0.00132", "+0.01329", "+0.02740"),
    ("0.50", "-0.00690", "-0.03738", "+0.03378"),
    ("0.75", "+0.00270", "-0.03585", "-0.03566"),
    ("1.00", "-0.00091", "+0.02932", "-0.00179"),
    ("1.25", "-0.00842", "+0.05518", "+0.05145"),
    ("1.50", "+0.00394", "-0.00997", "-0.02607"),
    ("2.00", "-0.00463", "-0.01310", "+0.06560"),
    ("2.50", "+0.00118", "+0.03625", "-0.02572"),
    ("3.00", "-0.00465", "-0.04389", "+0.00511"),
    ("3.50", "-0.00753", "+0.05608", "+0.03339"),
    ("4.00", "+0.00240", "-0.03983", "-0.04920"),
    ("4.50", "-0.00350", "+0.02124", "+0.03505"),
    ("5.00", "+0.00111", "+0.00491", "-0.00845"),
]


@pytest.mark.parametrize("row", TABLE_1_4, ids=lambda r: f"t{r[0]}")
def test_time_series_matches_table_1_4(row):
    t = float(row[0])
    m1 = StandingWave(length=1.0, depth=0.5, amplitude=0.05, mode=1)
    m2 = StandingWave(length=1.0, depth=0.5, amplitude=0.05, mode=2)
    # m=1 centre is a first-order node: eta1 = 0 there (to round-off, cos(pi/2) ~ 6e-17).
    assert abs(m1.eta1(0.5, t)) <= 1e-17
    computed = [m1.elevation(0.5, t), m1.elevation(0.0, t), m2.elevation(0.5, t)]
    for value, text in zip(computed, row[1:]):
        # Tolerance: half a unit of the printed 5th decimal (5e-6 m), i.e. the table's rounding.
        assert abs(value - float(text)) <= half_unit(text) + EPS_REPR, (text, value)


@pytest.mark.parametrize("kd", [2.0, 3.0, 5.0, 8.0])
def test_deep_water_limit(kd):
    # Deep-water limit (1.2): eta2 -> (a^2 k/8) cos 2kx [2 + 2 cos 2wt - 4 cos(sqrt2 w t)].
    L, a = 1.0, 0.01
    w = StandingWave(length=L, depth=kd * L / np.pi, amplitude=a)
    x = np.linspace(0.0, L, 51)[:, None]
    t = np.linspace(0.0, 2 * w.period, 401)[None, :]
    deep = (a**2 * w.k / 8) * np.cos(2 * w.k * x) * (
        2 + 2 * np.cos(2 * w.omega * t) - 4 * np.cos(np.sqrt(2) * w.omega * t)
    )
    delta = 1.0 - w.th  # ~ 2 exp(-2kd)
    # First-order expansion in delta: coefficient 1/th^3 -> 8 * 3 delta; bracket constants
    # 6 delta + 2 delta + 4 delta; omega_2 = sqrt(2) omega (1 + delta/2) gives a phase error
    # sqrt(2) omega t delta/2 <= sqrt(2) 2 pi delta per period, times 4, over 2 periods:
    # |diff| <= (a^2 k/8) delta (24 + 12 + 16 sqrt(2) pi) ~ (a^2 k/8) * 107 delta.
    bound = (a**2 * w.k / 8) * delta * (24 + 12 + 16 * math.sqrt(2) * math.pi) * 1.01
    assert np.max(np.abs(w.eta2(x, t) - deep)) <= bound + 1e-18


def test_elevation_broadcasts():
    w = StandingWave(length=1.0, depth=0.5, amplitude=0.05)
    x = np.linspace(0.0, 1.0, 7)
    t = np.linspace(0.0, 2.0, 5)
    grid = w.elevation(x[:, None], t[None, :])
    assert grid.shape == (7, 5) and grid.dtype == np.float64
    np.testing.assert_array_equal(grid[:, 3], w.elevation(x, t[3]))
    np.testing.assert_array_equal(grid, w.eta1(x[:, None], t) + w.eta2(x[:, None], t))


@pytest.mark.parametrize("a, printed", [(0.05, "6.13"), (0.10, "24.5")])
def test_wave_energy_matches_section_1_5(a, printed):
    w = StandingWave(length=1.0, depth=0.5, amplitude=a)
    # rho g a^2 L / 4 with rho = 1000; tolerance: half a unit of the printed digit.
    assert abs(w.wave_energy(1000.0) - float(printed)) <= half_unit(printed)
