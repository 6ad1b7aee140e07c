"""Dynamic stabilisation (mpsjax.schemes.stabilisation)."""

import jax.numpy as jnp
import numpy as np

from mpsjax import operators
from mpsjax.operators import FLUID, WALL
from mpsjax.schemes import stabilisation


def pair(distance, kind_j=FLUID):
    position = jnp.asarray([[0.0, 0.0], [distance, 0.0]])
    idx = jnp.asarray([[1], [0]])
    return operators.pairs(position, idx), position, jnp.asarray([FLUID, kind_j])


def test_ds_moves_a_close_pair_apart_by_the_gap_share():
    """Two fluid particles at 0.5 l0 (d = 0.9 l0): each moves by s/n0 of the gap
    ``sqrt(d^2 - 0) - 0.5 l0 = 0.4 l0``, away from the other."""
    l0, s, n0 = 0.01, 0.5, 6.5
    pr, position, kind = pair(0.5 * l0)
    shift = stabilisation.ds_displacement(pr, position, kind, s, 0.9 * l0, n0)
    np.testing.assert_allclose(np.asarray(shift), [[-s / n0 * 0.4 * l0, 0.0], [s / n0 * 0.4 * l0, 0.0]], rtol=1e-12)


def test_ds_gap_uses_the_perpendicular_offset_after_the_correction():
    """Pair direction e = x at r* (0.5 l0 apart); after the correction the neighbour sits at
    (0.4, 0.3) l0: r_par 0.4 l0, r_perp 0.3 l0, gap sqrt(0.81 - 0.09) l0 - 0.4 l0 = 0.448528 l0
    (worked by hand), applied along e."""
    l0, s, n0 = 0.01, 0.5, 6.5
    pr, _, kind = pair(0.5 * l0)
    corrected = jnp.asarray([[0.0, 0.0], [0.4 * l0, 0.3 * l0]])
    shift = np.asarray(stabilisation.ds_displacement(pr, corrected, kind, s, 0.9 * l0, n0))
    gap = (np.sqrt(0.72) - 0.4) * l0
    np.testing.assert_allclose(shift[0], [-s / n0 * gap, 0.0], rtol=1e-12, atol=1e-15)
    assert abs(gap / l0 - 0.448528) < 1e-6


def test_ds_leaves_pairs_beyond_the_threshold_and_walls_alone():
    l0 = 0.01
    pr, position, kind = pair(0.95 * l0)
    assert np.all(np.asarray(stabilisation.ds_displacement(pr, position, kind, 0.5, 0.9 * l0, 6.5)) == 0.0)
    pr, position, kind = pair(0.5 * l0, kind_j=WALL)
    shift = np.asarray(stabilisation.ds_displacement(pr, position, kind, 0.5, 0.9 * l0, 6.5))
    # only the fluid particle moves, by the whole gap share (0.9 - 0.5) l0 s/n0
    np.testing.assert_allclose(shift[0], [-0.5 / 6.5 * 0.4 * l0, 0.0], rtol=1e-12)
    assert np.all(shift[1] == 0.0)


def test_ds_contact_removes_the_approach_velocity_only():
    """Fluid pair at 0.5 l0 approaching at 2 m/s: each loses 1 m/s along the pair (mu
    1/2: the pair's relative normal velocity goes to 0, momentum kept); receding: no change."""
    l0 = 0.01
    pr, position, kind = pair(0.5 * l0)
    approaching = jnp.asarray([[1.0, 0.3], [-1.0, 0.3]])
    dv = np.asarray(stabilisation.ds_contact_velocity(pr, position, approaching, kind, 0.9 * l0))
    np.testing.assert_allclose(dv, [[-1.0, 0.0], [1.0, 0.0]], rtol=1e-12)
    assert np.all(np.asarray(stabilisation.ds_contact_velocity(pr, position, -approaching, kind, 0.9 * l0)) == 0.0)
