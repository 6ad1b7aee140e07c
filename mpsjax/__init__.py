"""mpsjax: a differentiable MPS (Moving Particle Semi-implicit) free-surface solver in JAX.

Importing mpsjax enables 64-bit types in JAX (``jax_enable_x64``): the particle arrays
still follow ``Config.dtype`` (float64 by default), and the simulation clock is always
float64.
"""

__version__ = "0.1.0"

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from . import kernels, operators, scenes, theory  # noqa: E402
from .config import PRESETS, Config, ConfigError, Params, Schemes  # noqa: E402
from .scene import Gauge, PressureProbe, Scene, lattice, tank  # noqa: E402
from .simulate import Run, SimulationError, simulate  # noqa: E402
from .step import Model, State, StepInfo  # noqa: E402
from .rollout import Rollout, Trajectory, ensemble, rollout, stack_params  # noqa: E402
from .calibrate import Calibration, calibrate  # noqa: E402

__all__ = [
    "Calibration", "Config", "ConfigError", "Gauge", "Model", "PRESETS", "Params", "PressureProbe",
    "Rollout", "Run", "Scene", "Schemes", "SimulationError", "State", "StepInfo", "Trajectory",
    "calibrate", "ensemble", "kernels", "lattice", "operators", "rollout", "scenes", "simulate",
    "stack_params", "tank", "theory",
]
