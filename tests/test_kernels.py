import numpy as np
import pytest

from mpsjax import kernels

# lattice sums over the square 2-D lattice, 4 decimals (docs/numerics.md table 5.1; the same
# values are printed by MPS-Basic refvalues.cpp and polymps setParameters)
TABLE = [
    ("standard", 2.1, 6.5397, 1.3884), ("standard", 2.4, 9.7747, 1.7708),
    ("standard", 3.1, 18.9764, 2.4485), ("standard", 4.0, 35.6092, 3.7071),
    ("wendland", 2.1, 1.0428, 1.1614), ("wendland", 2.4, 1.6315, 1.2609),
    ("wendland", 3.1, 3.3330, 1.7282), ("wendland", 4.0, 6.1894, 2.5768),
]


@pytest.mark.parametrize("kernel,re,n0,lam", TABLE)
def test_lattice_reference_matches_table(kernel, re, n0, lam):
    ref = kernels.lattice_reference(kernel, re * 0.01, 0.01)
    assert ref.n0 == pytest.approx(n0, abs=5e-5)  # half a unit of the 4th printed decimal
    assert ref.lam / 0.01**2 == pytest.approx(lam, abs=5e-5)


@pytest.mark.parametrize("kernel,re,kappa", [("standard", 2.1, 1.4175), ("standard", 3.1, 1.238),
                                              ("wendland", 2.1, 1.860), ("wendland", 3.1, 1.290)])
def test_hs_lattice_factor_kappa(kernel, re, kappa):
    # kappa = -sum w'(r_j) r_j / (d n0) on the lattice (docs/numerics.md 5.1); by hand for the
    # standard kernel at 2.1 l0: sum(re/r) / (2 n0) = 18.5397 / 13.0794 = 1.41747. Half a unit
    # of the last printed digit.
    tol = 5e-5 if kernel == "standard" and re == 2.1 else 5e-4
    assert kernels.lattice_reference(kernel, re, 1.0).kappa == pytest.approx(kappa, abs=tol)


@pytest.mark.parametrize("kernel,re,ratio", [("standard", 2.1, 2.126), ("standard", 3.1, 1.857),
                                              ("wendland", 2.1, 3.691), ("wendland", 3.1, 2.563)])
def test_published_hl_overpredicts_laplacian_by_table_ratio(kernel, re, ratio):
    # published 2-D HL of x^2 over the exact 2 (docs/numerics.md 5.4; 1.126 relative error is the
    # "constant-factor mismatch" reported in OpenMps issue 30 for 2.1 l0)
    assert kernels.lattice_reference(kernel, re, 1.0).hl_lattice_ratio == pytest.approx(ratio, abs=5e-4)


@pytest.mark.parametrize("kernel", kernels.KERNELS)
def test_derivatives_match_finite_differences(kernel):
    re = 1.0
    r = np.linspace(0.2, 0.95, 16)
    h = 1e-5
    w = lambda x: np.asarray(kernels.weight(kernel, x, re))  # noqa: E731
    dw = np.asarray(kernels.weight_derivative(kernel, r, re))
    d2w = np.asarray(kernels.weight_second_derivative(kernel, r, re))
    np.testing.assert_allclose(dw, (w(r + h) - w(r - h)) / (2 * h), rtol=1e-6)  # O(h^2) ~ 1e-10
    np.testing.assert_allclose(d2w, (w(r + h) - 2 * w(r) + w(r - h)) / h**2, rtol=1e-4, atol=1e-4)  # eps/h^2 ~ 1e-6


def test_wendland_hl_kernel_is_seed_equation_4():
    re, r = 1.0, np.linspace(0.1, 0.9, 9)
    q = r / re
    seed = 60 * r * (1 - q) ** 2 / re**3
    np.testing.assert_allclose(np.asarray(kernels.higher_order_laplacian_kernel("wendland", r, re)), seed, rtol=1e-12)


def test_gauge_smoothing_kernel_has_unit_integral():
    x = np.linspace(-3, 3, 200001)
    total = np.trapezoid(np.asarray(kernels.smoothing_kernel_1d(x, 1.0)), x)
    assert total == pytest.approx(1.0, abs=1e-8)  # trapezoid error on a C2 kernel, h = 3e-5
