"""mpsjax: a differentiable MPS (Moving Particle Semi-implicit) free-surface solver in JAX.

Importing mpsjax leaves JAX's configuration alone. The particle arrays follow
``Config.dtype``: the default, float64, needs JAX's 64-bit mode, which is process-wide
and therefore the program's own choice::

    import jax
    jax.config.update("jax_enable_x64", True)   # before any array is made

or :func:`mpsjax.configure_jax`, which also sets the CPU flag recommended for jax >= 0.11
(the ``mpsjax`` command calls it). Without it, ``Config(dtype="float32")`` runs
(clock in float32 too) and a float64 config raises :class:`ConfigError` naming the fix.
docs/numerics.md ("Precision") says where float32 is measured to be enough.
"""

__version__ = "0.1.0"

from . import kernels, operators, scenes, schemes, theory
from .config import PRESETS, Config, ConfigError, Params, Schemes
from .scene import Gauge, PressureProbe, Scene, lattice, tank
from .simulation import Run, SimulationError, simulate
from .state import State, Step, StepInfo
from .step import Model
from .rollouts import Rollout, Trajectory, ensemble, rollout, stack_params
from .calibration import Calibration, calibrate
from .runtime import configure_jax

__all__ = [
    "Calibration", "Config", "ConfigError", "Gauge", "Model", "PRESETS", "Params", "PressureProbe",
    "Rollout", "Run", "Scene", "Schemes", "SimulationError", "State", "Step", "StepInfo", "Trajectory",
    "calibrate", "configure_jax", "ensemble", "kernels", "lattice", "operators", "rollout", "scenes", "schemes", "simulate",
    "stack_params", "tank", "theory",
]
