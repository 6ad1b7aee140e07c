"""What every benchmark shares: provenance, the CPU's steal, and writing a result.

Every result JSON carries ``provenance()``: the commit (and whether the package or the
benchmarks differ from it), the date and time, the CPU model and core count, the Python,
jax and jaxlib versions, JAX's float precision, and the exact command. A result is stale
when its commit predates the last change to the code it exercises
(``benchmarks/tables.py --stale``).
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")


def cpu_counters(stat: str = "/proc/stat") -> tuple[int, int] | None:
    """``(steal, total)`` CPU time of all cores since boot, in jiffies, from the first line
    of ``/proc/stat`` (``None`` where there is no such file)."""
    try:
        with open(stat) as f:
            fields = [int(v) for v in f.readline().split()[1:9]]  # user .. steal (guest is inside user)
    except (OSError, ValueError):
        return None
    return (fields[7] if len(fields) == 8 else 0), sum(fields)


def steal_fraction(start: tuple[int, int] | None, end: tuple[int, int] | None = None) -> float | None:
    """Share of the CPU time from ``start`` to ``end`` (default: now), both
    ``cpu_counters()``, that the hypervisor gave to
    other guests ("steal"). On the shared 2-core VM it was 18 % (888 of 4,934 jiffies)
    during a dam-break run that took 1.5-1.9x its time of the same morning (2026-12-17), and
    near 0 when idle: a speed measured with a large steal is a slow spell, not the code."""
    end = cpu_counters() if end is None else end
    if start is None or end is None or end[1] <= start[1]:
        return None
    return (end[0] - start[0]) / (end[1] - start[1])


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            return next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), platform.processor())
    except OSError:
        return platform.processor()


def machine_info() -> tuple[dict, str]:
    """``(machine, device)``: the platform, CPU, cores, Python and jax, and the JAX device."""
    import jax

    dev = jax.devices()[0]
    machine = {"platform": platform.platform(), "cpu": cpu_model(), "cpus": os.cpu_count(),
               "python": platform.python_version(), "jax": jax.__version__}
    kind = str(getattr(dev, "device_kind", "") or "")
    return machine, dev.platform if kind in ("", dev.platform) else f"{dev.platform} ({kind})"


def _git(*args: str) -> str:
    try:
        return subprocess.run(["git", *args], cwd=HERE, capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


def provenance() -> dict:
    """The stamp every result carries (see the module docstring)."""
    import jax
    import jaxlib

    return {
        "commit": _git("rev-parse", "HEAD") or "unknown",
        "dirty": bool(_git("status", "--porcelain", "--", "../mpsjax", ".")),
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "cpu": cpu_model(), "cores": os.cpu_count(), "platform": platform.platform(),
        "python": platform.python_version(), "jax": jax.__version__, "jaxlib": jaxlib.__version__,
        "x64": bool(jax.config.jax_enable_x64),
        "command": " ".join([os.path.relpath(sys.argv[0], os.path.dirname(HERE))] + sys.argv[1:]),
    }


_STARTED: dict | None = None


def started() -> dict:
    """:func:`provenance` as it was at this process's first call: a long benchmark stamps
    the code it started with, not a tree edited while it ran."""
    global _STARTED
    if _STARTED is None:
        _STARTED = provenance()
    return _STARTED


def begin(out: str) -> dict:
    """A benchmark's start: stamp the code it runs (:func:`started`), turn on JAX's 64-bit
    mode (the float64 default), and return what ``out`` already holds (its rows are merged
    into), without the file's provenance."""
    started()
    import jax

    jax.config.update("jax_enable_x64", True)
    if not os.path.exists(out):
        return {}
    with open(out) as f:
        return {k: v for k, v in json.load(f).items() if k != "provenance"}


def row_stamp() -> dict:
    """The commit, dirtiness and start date of this process's code, for a row merged into a
    results file that other runs wrote (the file's own ``provenance`` is the last writer's)."""
    p = started()
    return {"commit": p["commit"], "dirty": p["dirty"], "date": p["date"]}


def write_result(path: str, payload: dict) -> None:
    """Write ``payload`` with the process's provenance (:func:`started`) to ``path`` (JSON)."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as f:
        json.dump({"provenance": started(), **payload}, f, indent=1)
