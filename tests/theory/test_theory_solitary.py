"""Tests of mpsjax.theory.solitary against docs/benchmarks.md sections 2.2-2.4."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mpsjax.theory.solitary import (
    THETA0,
    GoringPaddle,
    celerity,
    energy,
    keulegan_ratio,
    profile,
    wavenumber,
)

H_DEPTH = 0.1  # docs/benchmarks.md sections 2.1-2.4 use h = 0.1 m
EPS_REPR = 1e-12  # margin for the binary representation of printed values
EPS32 = float(np.finfo(np.float32).eps)


def half_unit(printed: str) -> float:
    """Half a unit in the last printed digit: the rounding error of a printed value."""
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    return 0.5 * 10.0**-decimals


def assert_printed(value: float, printed: str) -> None:
    # Tolerance: the table's own rounding (half a unit in the last printed digit).
    assert abs(value - float(printed)) <= half_unit(printed) + EPS_REPR, (printed, value)


# ----------------------------------------------------------------------------- 2.2
@pytest.mark.parametrize(
    "ratio, printed", [(0.1, "1.039"), (0.2, "1.085"), (0.3, "1.129"), (0.4, "1.172"), (0.5, "1.213")]
)
def test_celerity_matches_section_2_2(ratio, printed):
    assert_printed(float(celerity(ratio * H_DEPTH, H_DEPTH)), printed)


def test_profile_crest_and_theta0_level():
    H, h, x0, t = 0.02, 0.1, 1.5, 0.7
    c, kappa = float(celerity(H, h)), float(wavenumber(H, h))
    crest = x0 + c * t
    # sech^2(0) = 1 at the crest; sech^2(theta0) = 0.002 by definition of theta0
    # (round-off tolerance, a few ulps).
    assert profile(crest, t, H, h, x0=x0) == pytest.approx(H, rel=1e-15)
    assert profile(crest + THETA0 / kappa, t, H, h, x0=x0) == pytest.approx(0.002 * H, rel=1e-12)
    assert profile(crest - THETA0 / kappa, t, H, h, x0=x0) == pytest.approx(0.002 * H, rel=1e-12)


def test_energy_is_twice_the_profile_potential_energy():
    # E_p = (rho g / 2) int eta^2 dx over the first-order profile, by the trapezoid rule on
    # +-40 decay lengths (the tails are below 1e-30 of the crest; tolerance: quadrature)
    H, h, rho, g = 0.03, H_DEPTH, 1000.0, 9.81
    x = np.linspace(-40.0, 40.0, 400_001) / float(wavenumber(H, h))
    potential = 0.5 * rho * g * np.trapezoid(profile(x, 0.0, H, h) ** 2, x)
    assert energy(H, h, rho, g) == pytest.approx(2.0 * potential, rel=1e-9)
    assert energy(H, h, rho, g) == pytest.approx(2.482, abs=5e-4)  # H/h = 0.3, h = 0.1 m


# ----------------------------------------------------------------------------- 2.3
# (H/h, H mm, kappa, c, S mm, S/h, T_p, max paddle u) as printed, h = 0.1 m.
TABLE_2_3 = [
    ("0.05", "5", "1.936", "1.0149", "51.6", "0.516", "3.92", "0.048"),
    ("0.10", "10", "2.739", "1.0388", "73.0", "0.730", "2.74", "0.094"),
    ("0.20", "20", "3.873", "1.0850", "103.3", "1.033", "1.90", "0.181"),
    ("0.30", "30", "4.743", "1.1293", "126.5", "1.265", "1.53", "0.261"),
    ("0.40", "40", "5.477", "1.1719", "146.1", "1.461", "1.31", "0.335"),
    ("0.50", "50", "6.124", "1.2131", "163.3", "1.633", "1.16", "0.404"),
]


def paddle(ratio_text: str) -> GoringPaddle:
    return GoringPaddle(height=float(ratio_text) * H_DEPTH, depth=H_DEPTH)


@pytest.mark.parametrize("row", TABLE_2_3, ids=lambda r: f"Hh{r[0]}")
def test_goring_constants_match_table_2_3(row):
    p = paddle(row[0])
    assert_printed(p.height * 1e3, row[1])
    assert_printed(p.kappa, row[2])
    assert_printed(p.celerity, row[3])
    assert_printed(p.stroke * 1e3, row[4])
    assert_printed(p.stroke / p.depth, row[5])
    assert_printed(p.duration, row[6])
    # stroke identity S = 2H/(kappa h) = h sqrt(16H/(3h)) (round-off)
    assert p.stroke == pytest.approx(p.depth * math.sqrt(16 * p.height / (3 * p.depth)), rel=1e-14)


@pytest.mark.parametrize("row", TABLE_2_3, ids=lambda r: f"Hh{r[0]}")
def test_goring_max_paddle_velocity_matches_table_2_3(row):
    p = paddle(row[0])
    t = np.linspace(0.0, p.duration, 20001)
    u = p.velocity(t)
    # Sampled maximum: the grid misses the peak by <= max|u''| dt^2/8 ~ 1e-7 m/s, far
    # below the printed 5e-4; the analytic peak c H/(h+H) is at chi = 0.
    assert_printed(float(u.max()), row[7])
    assert u.max() <= p.max_velocity * (1 + 1e-15)
    assert u.max() == pytest.approx(p.max_velocity, rel=1e-5)
    assert_printed(p.max_velocity, row[7])


def test_theta0_is_goring_start_level():
    # sech^2(theta0) = 0.002 (Goring's start level); printed as 3.80 / 3.8.
    assert 1.0 / math.cosh(THETA0) ** 2 == pytest.approx(0.002, rel=1e-14)
    assert_printed(THETA0, "3.80")


def _start_gap_bound(S: float, theta0: float = THETA0) -> float:
    # X >= 0 gives chi(0) = -kappa X - theta0 <= -theta0, hence
    # X(0) = (S/2)(1 + tanh chi) <= (S/2)(1 - tanh theta0) = (S/2)(1 - sqrt(1 - 0.002))
    # = 5.0025e-4 S. The same bound holds for S - X(T_p), because with
    # T_p = 2(theta0 + H/h)/(kappa c) and X <= S, chi(T_p) >= theta0.
    return 0.5 * S * (1.0 - math.tanh(theta0))


@pytest.mark.parametrize("ratio", ["0.05", "0.10", "0.30", "0.50", "0.78"])
def test_paddle_starts_near_zero(ratio):
    p = paddle(ratio)
    X0 = float(p.position(0.0))
    assert 0.0 < X0 <= _start_gap_bound(p.stroke) * (1 + 1e-12)
    assert X0 / p.stroke < 5.003e-4


@pytest.mark.parametrize("ratio", ["0.05", "0.10", "0.30", "0.50", "0.78"])
def test_paddle_ends_near_stroke(ratio):
    p = paddle(ratio)
    XT = float(p.position(p.duration))
    assert 0.0 < p.stroke - XT <= _start_gap_bound(p.stroke) * (1 + 1e-12)


def test_paddle_is_frozen_outside_motion():
    p = paddle("0.20")
    T = p.duration
    np.testing.assert_array_equal(p.position([-1.0, -1e-3]), p.position(0.0))
    np.testing.assert_array_equal(p.position([T + 1e-3, T + 5.0]), p.position(T))
    np.testing.assert_array_equal(p.velocity([-1.0, -1e-3, T + 1e-3, T + 5.0]), 0.0)


def test_paddle_position_monotone_and_vectorised():
    p = paddle("0.30")
    t = np.linspace(0.0, p.duration, 4000).reshape(40, 100)
    X = p.position(t)
    assert X.shape == (40, 100) and X.dtype == np.float64
    assert np.all(np.diff(X.ravel()) > 0)  # u_p > 0 throughout the motion
    assert np.all(p.velocity(t) > 0)


@pytest.mark.parametrize("ratio", ["0.05", "0.20", "0.50", "0.78"])
def test_position_derivative_equals_velocity(ratio):
    p = paddle(ratio)
    c, kc, eps = p.celerity, p.kappa * p.celerity, p.height / p.depth
    delta = 1e-4
    t = np.linspace(delta, p.duration - delta, 2001)
    dXdt = (p.position(t + delta) - p.position(t - delta)) / (2 * delta)
    # Central-difference truncation <= max|X'''| delta^2 / 6. With X' = c F(chi),
    # F = eps s/(1 + eps s), s = sech^2 (|s'| <= 4/(3 sqrt3), |s''| <= 2) and
    # chi' = kappa c (1 - F): |X'''| <= c (kappa c)^2 (|F''| + F'^2) <= c (kappa c)^2 eps (2 + 1.8 eps).
    # Round-off: Newton residual (~5e-16 S) and float64 eps on X, divided by delta.
    max_x3 = c * kc**2 * eps * (2 + 1.8 * eps)
    tol = max_x3 * delta**2 / 6 + 10 * np.finfo(float).eps * p.stroke / delta
    err = np.max(np.abs(dXdt - p.velocity(t)))
    assert err <= tol
    assert tol < 1e-5 * p.max_velocity  # the check is not vacuous (tol << u_max)


@pytest.mark.parametrize("ratio", ["0.05", "0.10", "0.30", "0.50", "0.78"])
def test_newton_residual_is_round_off(ratio):
    p = paddle(ratio)
    t = np.linspace(0.0, p.duration, 20001)
    X = p.position(t)
    chi = p.kappa * (p.celerity * t - X) - p.theta0
    f = X - 0.5 * p.stroke * np.tanh(chi) - 0.5 * p.stroke
    # 8 Newton iterations reach round-off (measured <= 5.5e-16 S for H/h <= 1); the
    # tolerance is 10 float64 eps of the stroke.
    assert np.max(np.abs(f)) <= 10 * np.finfo(float).eps * p.stroke


# ----------------------------------------------------------------------------- jax
@pytest.mark.parametrize("ratio", ["0.05", "0.20", "0.50"])
def test_jax_matches_numpy_float64(ratio):
    p = paddle(ratio)
    t = np.linspace(-0.2, p.duration + 0.2, 3001)
    with jax.enable_x64(True):
        X = np.asarray(jax.jit(p.position_jax)(jnp.asarray(t)))
        u = np.asarray(jax.jit(p.velocity_jax)(jnp.asarray(t)))
        assert X.dtype == np.float64 and u.dtype == np.float64
    # Same formulas, same iteration count, converged Newton: differences are ulps of
    # tanh/cosh implementations; the brief's bound 1e-10 (m, m/s) has ample margin.
    np.testing.assert_allclose(X, p.position(t), rtol=0, atol=1e-10)
    np.testing.assert_allclose(u, p.velocity(t), rtol=0, atol=1e-10)


@pytest.mark.parametrize("ratio", ["0.05", "0.20", "0.50"])
def test_jax_float32_under_jit(ratio):
    p = paddle(ratio)
    t32 = np.linspace(0.0, p.duration, 2001, dtype=np.float32)
    X = jax.jit(p.position_jax)(t32)
    u = jax.jit(p.velocity_jax)(t32)
    assert X.dtype == jnp.float32 and u.dtype == jnp.float32
    t64 = np.minimum(t32.astype(np.float64), p.duration)
    # float32 round-off: the phase kappa c t ~ 2(theta0 + H/h) ~ 9 carries ~9 eps32, and
    # dX/dchi <= S/2, du/dchi <= 0.77 c H/h; measured X error ~3e-7 S. Tolerances 20 eps32.
    np.testing.assert_allclose(np.asarray(X, np.float64), p.position(t64), rtol=0, atol=20 * EPS32 * p.stroke)
    np.testing.assert_allclose(
        np.asarray(u, np.float64), p.velocity(t64), rtol=0, atol=20 * EPS32 * p.celerity * p.height / p.depth
    )


def test_jax_scalar_traced_time():
    # Inside a jitted step the paddle sees a traced scalar time.
    p = paddle("0.20")
    step = jax.jit(lambda t: (p.position_jax(t), p.velocity_jax(t)))
    X, u = step(jnp.float32(0.5 * p.duration))
    assert X.shape == () and u.shape == ()
    assert float(X) == pytest.approx(float(p.position(0.5 * p.duration)), abs=20 * EPS32 * p.stroke)
    assert float(u) == pytest.approx(float(p.velocity(0.5 * p.duration)), abs=20 * EPS32 * p.celerity)


def test_jax_grad_of_position_is_velocity():
    p = paddle("0.30")
    t = np.linspace(0.05, p.duration - 0.05, 11)
    with jax.enable_x64(True):
        g = np.asarray(jax.vmap(jax.grad(p.position_jax))(jnp.asarray(t)))
    # Differentiating the converged Newton iterate gives the implicit derivative
    # f_t/f_X = u_p exactly up to round-off (the last update's derivative error is
    # O(residual) ~ 1e-16 S, times kappa c).
    np.testing.assert_allclose(g, p.velocity(t), rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- 2.4
def test_keulegan_coefficient_matches_section_2_4():
    # (H/h)^(-1/4) - (H0/h)^(-1/4) per unit x/h: printed 2.648e-4 for h = 0.1, nu = 1e-6.
    r0, dist = 0.2, 3.0
    r = keulegan_ratio(r0, dist, H_DEPTH) * r0
    coef = (r**-0.25 - r0**-0.25) / (dist / H_DEPTH)
    assert abs(coef - 2.648e-4) <= 0.5e-7 + 1e-15  # half a unit of the printed 4th digit


# (width b, H0/h, ratio at 2 m, 3 m, 9 m) with H0 at 1 m, as printed.
TABLE_2_4 = [
    (None, 0.1, "0.994", "0.988", "0.954"),
    (None, 0.2, "0.993", "0.986", "0.945"),
    (None, 0.3, "0.992", "0.984", "0.940"),
    (None, 0.4, "0.992", "0.983", "0.935"),
    (0.3, 0.2, "0.988", "0.977", "0.911"),
    (0.2, 0.2, "0.986", "0.972", "0.894"),
]


@pytest.mark.parametrize("row", TABLE_2_4, ids=lambda r: f"b{r[0]}-H0h{r[1]}")
def test_keulegan_matches_table_2_4(row):
    width, r0, *printed = row
    distances = np.array([2.0, 3.0, 9.0]) - 1.0  # gauges at 2, 3, 9 m; H0 at 1 m
    ratios = keulegan_ratio(r0, distances, H_DEPTH, nu=1e-6, width=width)
    assert ratios.shape == (3,)
    for value, text in zip(ratios, printed):
        assert_printed(float(value), text)


def test_keulegan_no_distance_no_decay():
    # ((r0^-1/4)^-4)/r0 = 1 up to a few ulps of round-off.
    assert keulegan_ratio(0.3, 0.0, H_DEPTH) == pytest.approx(1.0, rel=1e-15)
    assert keulegan_ratio(0.3, 5.0, H_DEPTH, width=0.3) < keulegan_ratio(0.3, 5.0, H_DEPTH)
