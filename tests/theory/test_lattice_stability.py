"""The lattice-stability analysis against the tables it was first computed for.

Square-lattice values of docs/numerics.md 2.1 (computed 2026-12-20 by a separate script) and
the square / triangular table of the stable-projection issue (2026-12-25, a 48-point grid).
Negative minima sit at finite k and do not depend on the grid: matched to the 2 printed
digits (half a unit of the last one). Positive minima sit at the grid's smallest k: matched
on the same grid to 5 % (their second printed digit), and checked to scale as 1/points^2.
"""

import numpy as np
import pytest

from mpsjax import kernels
from mpsjax.kernels import Lattice
from mpsjax.theory.lattice_stability import shear_stiffness, stability_minimum

SQUARE, HEX = Lattice("square"), Lattice("hex")

UNSTABLE = [  # (kernel, re/l0, lattice, printed minimum)
    ("standard", 2.1, SQUARE, -0.83), ("standard", 3.1, SQUARE, -0.28), ("standard", 4.0, SQUARE, -0.17),
    ("standard", 2.1, HEX, -0.24), ("standard", 3.1, HEX, -0.11), ("standard", 4.0, HEX, -0.063),
    ("wendland", 2.1, SQUARE, -3.6e-3), ("wendland", 2.5, SQUARE, -9.9e-2), ("wendland", 3.5, SQUARE, -1.1e-2),
    ("wendland", 2.1, HEX, -3.7e-2), ("wendland", 4.0, HEX, -3.6e-3),
    ("wendland4", 2.1, SQUARE, -0.32), ("wendland4", 3.1, SQUARE, -1.2e-2), ("wendland4", 3.5, HEX, -8.7e-6),
    ("wendland6", 2.1, SQUARE, -1.81), ("wendland6", 2.5, SQUARE, -0.18), ("wendland6", 4.0, SQUARE, -2.1e-3),
]

STABLE = [
    ("wendland", 4.0, SQUARE, 3.6e-5), ("wendland", 2.5, HEX, 1.1e-3), ("wendland", 3.5, HEX, 2.3e-4),
    ("wendland4", 2.1, HEX, 3.9e-3), ("wendland4", 3.1, HEX, 1.8e-4), ("wendland4", 4.0, HEX, 4.0e-5),
    ("wendland6", 2.1, HEX, 1.6e-2), ("wendland6", 3.1, HEX, 2.2e-4), ("wendland6", 4.0, HEX, 1.4e-5),
]


@pytest.mark.parametrize("kernel,re,lattice,printed", UNSTABLE)
def test_unstable_minimum_matches_table(kernel, re, lattice, printed):
    digits = 10.0 ** (np.floor(np.log10(abs(printed))) - 1)  # 2 significant digits printed
    assert stability_minimum(kernel, re, lattice) == pytest.approx(printed, abs=0.5 * digits * 1.01)


@pytest.mark.parametrize("kernel,re,lattice,printed", STABLE)
def test_stable_minimum_matches_table(kernel, re, lattice, printed):
    assert stability_minimum(kernel, re, lattice) == pytest.approx(printed, rel=0.05)


def test_stable_minimum_is_the_long_wave_shear_mode():
    # a positive minimum sits at the smallest grid k = 2 pi / (points l0) and is mu |k|^2
    # there (mu the shear stiffness): doubling the grid divides it by 4 to O(k^2) ~ 1 %
    coarse, fine = (stability_minimum("wendland6", 2.1, HEX, points=n) for n in (48, 96))
    assert coarse / fine == pytest.approx(4.0, rel=0.02)
    mu = shear_stiffness("wendland6", 2.1, HEX)
    k_min = 2 * np.pi / 96 * np.linalg.norm(np.linalg.inv(HEX.basis()).T, axis=1).min()
    assert fine == pytest.approx(mu * k_min**2, rel=0.05)


def test_hex_lattice_has_unit_area_and_six_nearest_neighbours():
    b = HEX.basis(0.01)
    assert abs(np.linalg.det(b)) == pytest.approx(1e-4, rel=1e-12)
    r = kernels.lattice_distances(1.1 * kernels.HEX_SPACING * 0.01, 0.01, HEX)
    np.testing.assert_allclose(r, kernels.HEX_SPACING * 0.01, rtol=1e-12)
    assert r.size == 6
