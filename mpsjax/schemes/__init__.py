"""Schemes as pure functions of the pair geometry and the fields, one module per scheme.

Each module holds its scheme's equation, symbols and paper; :mod:`mpsjax.step` composes
them, and no scheme module imports the step or the driver.

* :mod:`~mpsjax.schemes.hs`: the PPE sources (standard PND source, HS, the mixed source).
* :mod:`~mpsjax.schemes.ecs`: the error-compensating source.
* :mod:`~mpsjax.schemes.hl`: the PPE's Laplacian coefficients (standard, HL).
* :mod:`~mpsjax.schemes.gradients`: the corrector's pressure-gradient forms.
* :mod:`~mpsjax.schemes.gc`: the corrected gradient.
* :mod:`~mpsjax.schemes.collision`: the collision model.
* :mod:`~mpsjax.schemes.stabilisation`: dynamic stabilisation (DS) in its dt-consistent form.
* :mod:`~mpsjax.schemes.shifting`: particle shifting.
* :mod:`~mpsjax.schemes.projection`: the exact pressure projection (``D``, ``G = D^T``,
  the PPE operator ``D G``) of the ``EC`` preset.
"""

from . import collision, ecs, gc, gradients, hl, hs, projection, shifting, stabilisation  # noqa: F401
