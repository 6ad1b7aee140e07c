"""mpsjax's neighbour lists: how jax-md is loaded, and the rebuild."""

import dataclasses
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np

from mpsjax import Config, scenes
from mpsjax.neighbours import partition
from mpsjax.step import Model


def test_mpsjax_loads_only_the_jax_md_modules_it_uses_and_jax_md_stays_whole():
    # jax_md/__init__.py imports everything, and jax_md.rigid_body runs jitted code at
    # import (12 of the 15 s `import mpsjax` took on the CI machine)
    code = ("import sys, mpsjax; print('jax_md.rigid_body' in sys.modules, 'jax_md' in sys.modules); "
            "import jax_md; print(jax_md.partition is mpsjax.neighbours.partition, hasattr(jax_md, 'energy'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False", "True", "True"]


def _jittered(model, state, updates: int, seed: int = 0):
    """The initial positions displaced by fresh noise of 0.1 l0 at each update: some particle
    is then farther than half the skin (0.25 l0) from where the list was built at most
    updates, and the particles stay as close as the lattice (no row overflows)."""
    rng = np.random.default_rng(seed)
    for _ in range(updates):
        yield state.position + jnp.asarray(rng.normal(0.0, 0.1 * model.l0, state.position.shape))


def test_update_rebuilds_the_list_jax_md_builds_in_its_order():
    # the rebuild packs each row itself (neighbours.rebuild) but must give jax-md's list to
    # the bit, so results do not move: same ids in the same slots, same reference positions
    scene = scenes.build("standing-wave", dx=0.05)
    model = Model.build(scene, Config())
    state = model.initial_state(scene)
    ours = theirs = model.allocate(state)
    update = jax.jit(model.search.update)
    jax_md_update = jax.jit(lambda p, nbrs: nbrs.update(p - jnp.asarray(model.search.origin, p.dtype)))
    rebuilds = 0
    for position in _jittered(model, state, 30):
        before = ours.reference_position
        ours, theirs = update(position, ours), jax_md_update(position, theirs)
        rebuilds += bool(jnp.any(ours.reference_position != before))
        np.testing.assert_array_equal(np.asarray(ours.idx), np.asarray(theirs.idx))
        np.testing.assert_array_equal(np.asarray(ours.reference_position), np.asarray(theirs.reference_position))
        assert int(ours.error.code) == int(theirs.error.code) == 0
    assert rebuilds >= 5


def test_update_flags_a_row_with_more_neighbours_than_slots():
    scene = scenes.build("standing-wave", dx=0.05)
    model = Model.build(scene, Config())
    state = model.initial_state(scene)
    nbrs = model.allocate(state)
    most = int(jnp.max(jnp.sum(nbrs.idx < scene.n, axis=1)))
    short = dataclasses.replace(nbrs, idx=nbrs.idx[:, :most - 1], max_occupancy=most - 1)
    moved = state.position + 0.3 * model.l0  # more than half the skin: rebuilt
    assert bool(model.search.update(moved, short).error.code & partition.PartitionErrorCode.NEIGHBOR_LIST_OVERFLOW)
    assert not bool(model.search.update(moved, nbrs).did_buffer_overflow)
