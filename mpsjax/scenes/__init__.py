"""Built-in scenes. ``build(name, **options)`` makes one by its CLI name.

Every builder takes keyword options with defaults (the CLI exposes each of them as
``--option``); ``dx`` is the particle spacing.
"""

from __future__ import annotations

import inspect
from typing import Callable

from ..scene import Scene
from .dam_break import dam_break
from .hydrostatic import hydrostatic
from .rotating_patch import rotating_patch
from .solitary_wave import solitary_wave
from .standing_wave import standing_wave

SCENES: dict[str, Callable[..., Scene]] = {
    "hydrostatic": hydrostatic,
    "dam-break": dam_break,
    "standing-wave": standing_wave,
    "rotating-patch": rotating_patch,
    "solitary-wave": solitary_wave,
}


def register(name: str, builder: Callable[..., Scene]) -> None:
    SCENES[name] = builder


def build(name: str, **options) -> Scene:
    if name not in SCENES:
        raise ValueError(f"unknown scene {name!r}; choose from {sorted(SCENES)}")
    return SCENES[name](**options)


def options(name: str) -> dict[str, inspect.Parameter]:
    """The keyword options of a scene builder (name -> parameter with default)."""
    return dict(inspect.signature(SCENES[name]).parameters)


__all__ = ["SCENES", "build", "dam_break", "hydrostatic", "options", "register", "rotating_patch", "solitary_wave", "standing_wave"]
