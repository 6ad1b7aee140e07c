"""Tests of mpsjax.theory.hydrostatic (docs/benchmarks.md section 4.2)."""

import numpy as np
import pytest

from mpsjax.theory.hydrostatic import pressure


def test_pressure_of_the_mps_basic_tank():
    # MPS-Basic hydrostatic tank: rho = 1000, g = 10, l0 = 0.012, 40 layers (0.48 m);
    # MPS convention H = top particle-row centre = (40 - 1/2) l0 = 0.474 m. Values worked
    # by hand: bottom row (y = 0.006 m) 1000 * 10 * 0.468 = 4680 Pa, row 20 (y = 0.234 m)
    # 2400 Pa, top row 0, each row 120 Pa below the next.
    l0, rho, g = 0.012, 1000.0, 10.0
    y = (np.arange(40) + 0.5) * l0
    p = pressure(y, 39.5 * l0, rho, g)
    assert p.shape == (40,) and p.dtype == np.float64
    assert p[0] == pytest.approx(4680.0, abs=1e-9)  # float64 round-off on ~5e3 Pa
    assert p[19] == pytest.approx(2400.0, abs=1e-9)
    assert p[-1] == pytest.approx(0.0, abs=1e-9)  # p = 0 at the surface-particle centre
    np.testing.assert_allclose(np.diff(p), -120.0, rtol=1e-12)


def test_pressure_sign():
    rho, g, H = 1000.0, 9.81, 0.5
    assert pressure(0.0, H, rho, g) == pytest.approx(4905.0, rel=1e-15)  # 1000 * 9.81 * 0.5
    assert pressure(0.2, H, rho, g) > 0.0  # below the surface: compression
    assert pressure(H, H, rho, g) == 0.0
    assert pressure(0.6, H, rho, g) == pytest.approx(-981.0, rel=1e-12)  # above: not clipped


def test_continuum_convention_offset():
    # A continuum column of N layers has H_c = N l0, l0/2 above the MPS reference; the two
    # pressures differ by rho g l0 / 2 = 60 Pa for l0 = 0.012, g = 10 (docs/benchmarks.md section 4.2).
    l0, rho, g, n = 0.012, 1000.0, 10.0, 40
    y = np.linspace(0.0, 0.4, 9)
    diff = pressure(y, n * l0, rho, g) - pressure(y, (n - 0.5) * l0, rho, g)
    np.testing.assert_allclose(diff, 60.0, rtol=1e-12)
