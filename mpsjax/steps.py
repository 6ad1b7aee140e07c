"""The kinds of step, and the one function that picks the step of a configuration.

* :class:`mpsjax.step.Model`: the semi-implicit MPS step (a pressure Poisson equation or
  the exact projection solved every step), every preset but ``WC``;
* :class:`mpsjax.weakly_compressible.WeaklyCompressible`: the explicit weakly compressible
  step of the ``WC`` preset.

Both implement :class:`mpsjax.state.Step`, which is all the driver, :class:`mpsjax.Rollout`,
the ensembles and the HDF5 writer use.
"""

from __future__ import annotations

from .config import Config
from .scene import Scene
from .state import Step
from .step import Model
from .weakly_compressible import WeaklyCompressible


def build(scene: Scene, config: Config) -> Step:
    """The step of ``config`` for ``scene``."""
    if config.schemes.method == "weakly-compressible":
        return WeaklyCompressible.build(scene, config)
    return Model.build(scene, config)
