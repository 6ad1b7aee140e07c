"""The PPE's Laplacian pair coefficients: standard, or HL (Khayyer & Gotoh 2010, Appl.
Ocean Res. 32).

The Laplacian is ``L[p]_i = sum_j K_ij (p_j - p_i)`` with, for the standard operator
(Koshizuka & Oka 1996),

    K_ij = (2 d / (lambda n0)) w(r_ij),

(``d`` the dimension, ``lambda = sum r^2 w / sum w`` over the lattice) and, for HL, the
exact Laplacian of the kernel-weighted pressure,

    K_ij = (c / n0) (w''(r_ij) + (d - 3) w'(r_ij)/r_ij)   (2-D: ``w'' - w'/r``),

where ``c = 1`` is the paper's form (``hl_form="published"``) and ``c = c_HL`` scales it
so that the operator is exact for quadratics on the lattice (``"normalised"``;
:attr:`mpsjax.kernels.LatticeReference.hl_normalisation`). Dummies are left out where
``mask_j`` is False (their pressure is not solved for).
"""

from __future__ import annotations

from jaxtyping import Array, Bool, Float

from .. import kernels, operators
from ..operators import DIM


def laplacian_coefficient(pairs: operators.Pairs, kernel: str, radius: float, ref: kernels.LatticeReference,
                          hl: bool, hl_form: str, mask_j: Bool[Array, "n m"] | None) -> Float[Array, "n m"]:
    """``K_ij`` (1/m^2) on the slots within ``radius`` (and ``mask_j``), 0 elsewhere."""
    if not hl:
        w = pairs.kernel(kernel, radius, kernels.weight, mask_j)
        return (2 * DIM / (ref.lam * ref.n0)) * w
    k = pairs.kernel(kernel, radius, kernels.higher_order_laplacian_kernel, mask_j)
    scale = ref.hl_normalisation if hl_form == "normalised" else 1.0
    return (scale / ref.n0) * k
