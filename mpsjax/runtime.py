"""Process-wide JAX settings that mpsjax recommends, applied only when the program asks.

``import mpsjax`` changes nothing in JAX. :func:`configure_jax` is the one call a program
(or the ``mpsjax`` command, which owns its process) makes to get mpsjax's defaults:

* ``jax_enable_x64``: the float64 default of ``Config.dtype`` needs it;
* on jax >= 0.11, ``XLA_FLAGS=--xla_cpu_experimental_ynn_fusion_type=`` (an empty list):
  jax 0.11's XLA:CPU hands per-particle reductions to YNNPACK, which materialises the
  gathered neighbour arrays instead of fusing them; measured 1.3-1.6x slower per solver
  step at 10k particles and 1.4-3.3x on the gather-reduce kernel
  (``benchmarks/jax_versions.py``, docs/development.md "jax versions"). The flag takes
  effect only if no JAX computation has run yet, and is left alone if the user's
  ``XLA_FLAGS`` already names it.
"""

from __future__ import annotations

import os

YNN_FLAG = "--xla_cpu_experimental_ynn_fusion_type="


def _version(text: str) -> tuple[int, ...]:
    parts = []
    for piece in text.split(".")[:3]:
        digits = "".join(ch for ch in piece if ch.isdigit())
        parts.append(int(digits or 0))
    return tuple(parts)


def recommended_xla_flags(jax_version: str) -> list[str]:
    """XLA flags mpsjax recommends for this jax version (CPU; ignored by other backends)."""
    return [YNN_FLAG] if _version(jax_version) >= (0, 11) else []


def configure_jax(x64: bool = True) -> None:
    """Switch on JAX's 64-bit mode (``x64``) and add :func:`recommended_xla_flags` to
    ``XLA_FLAGS``. Call it at the start of the program, before any array is made."""
    import jax

    flags = os.environ.get("XLA_FLAGS", "")
    extra = [f for f in recommended_xla_flags(jax.__version__) if f.split("=")[0] not in flags]
    if extra:
        os.environ["XLA_FLAGS"] = " ".join([flags, *extra]).strip()
    if x64:
        jax.config.update("jax_enable_x64", True)
