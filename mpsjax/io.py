"""HDF5 output, written as the run goes, and read back for reports and resume.

Layout (stable; see README "HDF5 layout"):

* root attributes: ``config`` (resolved configuration, JSON), ``params`` (JSON),
  ``scene``, ``scene_options`` (JSON), ``mpsjax_version``, ``kinds`` (JSON name->code),
  ``l0``, ``rho``, ``g``, ``status`` (``running``, ``completed`` or ``failed: ...``).
* ``frames/time (F,)``, ``frames/step (F,)``, ``frames/position (F,N,2)``,
  ``frames/velocity (F,N,2)``, ``frames/pressure (F,N)``, ``frames/kind (N,)``.
* ``energy/time``, ``energy/kinetic``, ``energy/potential`` (S,): fluid only, J/m, every step.
* ``probes/time (S,)`` and ``probes/<name> (S,)`` with attributes ``x`` (and ``y``).
* ``solver/time``, ``solver/dt``, ``solver/cg_iterations``, ``solver/cg_residual``,
  ``solver/rebuilds`` (1 where the neighbour list was rebuilt), ``solver/courant``,
  ``solver/surface_particles`` (S,); attributes ``reallocations`` (of the list or of a
  packed copy), ``capacity`` (list slots) and ``packed_slots`` (near, Laplacian).
* ``budget/`` (only with ``Config.budget``): ``budget/time (S,)`` and one dataset per
  mechanism (``gravity``, ``viscosity``, ``collision``, ``pressure``, ``p_min``,
  ``clamp``, ``ds``, ``wall_motion`` as switched on; see :mod:`mpsjax.budget`): the mechanical energy
  it has added since ``t = 0`` (J/m, cumulative); attributes ``initial_kinetic`` and
  ``initial_potential`` (J/m) and ``mechanisms`` (JSON list, the order) so that ``sum(budget) = E(t) - E(0)`` can be checked.

Every chunk is appended and flushed, so a crash loses at most the chunk in flight.
"""

from __future__ import annotations

import json
import os
from typing import Any

import h5py
import numpy as np

from . import __version__
from .operators import KIND_CODES

STEP_GROUPS = {
    "energy": ("kinetic", "potential"),
    "solver": ("dt", "cg_iterations", "cg_residual", "rebuilds", "courant", "surface_particles"),
}


class RunFileError(ValueError):
    """A file given as a run file is missing, not HDF5, or not a run mpsjax wrote; the
    message names the file and what is wrong, in one line."""


REQUIRED = ("frames/time", "frames/position", "frames/kind", "energy/time", "solver/time")
REQUIRED_ATTRS = ("scene", "config", "params", "scene_options")


def check_run_file(path: str, scene: str | None = None) -> None:
    """Raise :class:`RunFileError` unless ``path`` is a run file (of ``scene``, if given).

    Checks, in order: the file exists; it is HDF5; it holds the groups and attributes a
    run writes (:data:`REQUIRED`, :data:`REQUIRED_ATTRS`); it has at least one frame; and
    with ``scene``, that it is a run of that scene (for ``--resume``).
    """
    if not os.path.exists(path):
        raise RunFileError(f"{path}: no such file")
    if os.path.isdir(path):
        raise RunFileError(f"{path}: is a directory, not a run file")
    if not h5py.is_hdf5(path):
        raise RunFileError(f"{path}: not an HDF5 file (an mpsjax run file is HDF5, written by `mpsjax run`)")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:  # locked by a running writer, truncated, no permission
        raise RunFileError(f"{path}: cannot be opened as HDF5 ({exc})") from None
    with f:
        missing = [name for name in REQUIRED if name not in f] + [
            f"attribute {name}" for name in REQUIRED_ATTRS if name not in f.attrs]
        if missing:
            raise RunFileError(f"{path}: HDF5 but not an mpsjax run file (missing {', '.join(missing)})")
        if f["frames/time"].shape[0] == 0:
            raise RunFileError(f"{path}: a run file with no frame yet")
        if scene is not None and str(f.attrs["scene"]) != scene:
            raise RunFileError(f"{path}: a run of scene '{f.attrs['scene']}', not '{scene}'")


def _append(ds: h5py.Dataset, values: np.ndarray) -> None:
    n = ds.shape[0]
    ds.resize(n + len(values), axis=0)
    ds[n:] = values


def _series(group: h5py.Group, name: str, dtype, **attrs) -> h5py.Dataset:
    ds = group.require_dataset(name, shape=(0,), maxshape=(None,), dtype=dtype, chunks=(4096,))
    for k, v in attrs.items():
        ds.attrs[k] = v
    return ds


class RunWriter:
    """Streams one run into an HDF5 file (new, or appended to on resume)."""

    def __init__(self, path: str, scene, config, params, resume: bool = False,
                 budget_names: tuple[str, ...] = ()):
        self.path = path
        self.file = h5py.File(path, "a" if resume else "w")
        self.budget_names = tuple(budget_names)
        f = self.file
        f.attrs["config"] = config.to_json()
        f.attrs["params"] = json.dumps(params.to_dict())
        f.attrs["status"] = "running"
        if resume:
            return
        f.attrs["scene"] = scene.name
        f.attrs["scene_options"] = json.dumps(scene.options)
        f.attrs["scene_info"] = json.dumps(scene.info)
        f.attrs["mpsjax_version"] = __version__
        f.attrs["kinds"] = json.dumps(KIND_CODES)
        f.attrs["l0"] = scene.l0
        f.attrs["rho"] = scene.rho
        f.attrs["g"] = scene.g
        n = scene.n
        frames = f.create_group("frames")
        frames.create_dataset("kind", data=scene.kind)
        frames.create_dataset("time", shape=(0,), maxshape=(None,), dtype="f8")
        frames.create_dataset("step", shape=(0,), maxshape=(None,), dtype="i8")
        for name, shape in (("position", (n, 2)), ("velocity", (n, 2)), ("pressure", (n,))):
            frames.create_dataset(name, shape=(0, *shape), maxshape=(None, *shape), dtype="f8",
                                  chunks=(1, *shape), compression="gzip", compression_opts=1)
        for group, names in STEP_GROUPS.items():
            g = f.create_group(group)
            _series(g, "time", "f8")
            for name in names:
                _series(g, name, "i8" if name in ("cg_iterations", "rebuilds", "surface_particles") else "f8")
        probes = f.create_group("probes")
        _series(probes, "time", "f8")
        for gauge in scene.gauges:
            _series(probes, gauge.name, "f8", x=gauge.x)
        for probe in scene.pressure_probes:
            _series(probes, probe.name, "f8", x=probe.x, y=probe.y)
        if self.budget_names:
            budget = f.create_group("budget")
            fluid = scene.kind == 0
            m = scene.particle_mass
            budget.attrs["initial_kinetic"] = 0.5 * m * float(np.sum(scene.velocity[fluid] ** 2))
            budget.attrs["initial_potential"] = m * scene.g * float(np.sum(scene.position[fluid, 1]))
            budget.attrs["mechanisms"] = json.dumps(self.budget_names)
            for name in ("time",) + self.budget_names:
                _series(budget, name, "f8")
        self.file.flush()

    def truncate_after(self, time: float) -> None:
        """Drop step records later than ``time`` (a partial chunk before a crash)."""
        for group in ("energy", "solver", "probes") + (("budget",) if "budget" in self.file else ()):
            g = self.file[group]
            keep = int(np.searchsorted(g["time"][:], time, side="right"))
            for ds in g.values():
                ds.resize(keep, axis=0)

    def write_frame(self, time: float, step: int, position, velocity, pressure) -> None:
        frames = self.file["frames"]
        _append(frames["time"], np.asarray([time]))
        _append(frames["step"], np.asarray([step]))
        _append(frames["position"], np.asarray(position, float)[None])
        _append(frames["velocity"], np.asarray(velocity, float)[None])
        _append(frames["pressure"], np.asarray(pressure, float)[None])

    def write_steps(self, records: dict[str, np.ndarray], gauge_names, probe_names) -> None:
        if len(records["time"]) == 0:
            return
        f = self.file
        _append(f["energy/time"], records["time"])
        _append(f["energy/kinetic"], records["kinetic"])
        _append(f["energy/potential"], records["potential"])
        _append(f["solver/time"], records["time"])
        for name in STEP_GROUPS["solver"]:
            _append(f[f"solver/{name}"], records[name])
        _append(f["probes/time"], records["time"])
        for i, name in enumerate(gauge_names):
            _append(f[f"probes/{name}"], records["gauges"][:, i])
        for i, name in enumerate(probe_names):
            _append(f[f"probes/{name}"], records["probes"][:, i])
        if self.budget_names:
            _append(f["budget/time"], records["time"])
            for i, name in enumerate(self.budget_names):
                ds = f[f"budget/{name}"]
                start = ds[-1] if ds.shape[0] else 0.0
                _append(ds, start + np.cumsum(records["budget"][:, i]))

    def set_attrs(self, group: str = "/", **attrs: Any) -> None:
        for k, v in attrs.items():
            self.file[group].attrs[k] = v

    def flush(self) -> None:
        self.file.flush()

    def close(self, status: str) -> None:
        self.file.attrs["status"] = status
        self.file.close()


def read(path: str) -> dict[str, Any]:
    """Load a run file into plain numpy arrays and parsed attributes.

    Raises:
        RunFileError: ``path`` is not a run file (:func:`check_run_file`).
    """
    check_run_file(path)
    out: dict[str, Any] = {}
    with h5py.File(path, "r") as f:
        attrs = dict(f.attrs)
        for key in ("config", "params", "scene_options", "scene_info", "kinds"):
            if key in attrs:
                attrs[key] = json.loads(attrs[key])
        out["attrs"] = attrs

        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                out[name] = obj[()]

        f.visititems(visit)
        if "budget" in f:
            out["budget_attrs"] = {k: json.loads(v) if k == "mechanisms" else float(v)
                                   for k, v in f["budget"].attrs.items()}
    return out


_PER_PARTICLE = ("frames/kind",)  # constants of the run, not records


def until(data: dict[str, Any], t_end: float) -> dict[str, Any]:
    """The run ``data`` (from :func:`read`) as it stood at time ``t_end``.

    Every group with a ``time`` record (frames, energy, probes, solver, budget) keeps the
    records with ``time <= t_end``; per-particle constants (``frames/kind``) and the
    attributes are unchanged. A report of the result is the report the run would have
    given had it stopped at ``t_end`` (e.g. energy retention at 10 s of a 25 s run).
    """
    frame_time = data["frames/time"]
    if not len(frame_time) or t_end < frame_time[0]:
        raise ValueError(f"until {t_end} s: the run has no frame at or before it")
    out = dict(data)
    eps = 1e-9 * max(1.0, abs(t_end))
    for name, value in data.items():
        group = name.rpartition("/")[0]
        time = data.get(f"{group}/time")
        if (time is not None and name not in _PER_PARTICLE and isinstance(value, np.ndarray)
                and value.ndim and value.shape[0] == time.shape[0]):
            out[name] = value[time <= t_end + eps]
    return out


def last_frame(path: str, scene: str | None = None) -> dict[str, Any]:
    """The last frame of a run file (for ``--resume``); with ``scene``, the file must be a
    run of it (:class:`RunFileError` otherwise)."""
    check_run_file(path, scene)
    with h5py.File(path, "r") as f:
        return {
            "time": float(f["frames/time"][-1]),
            "step": int(f["frames/step"][-1]),
            "position": f["frames/position"][-1],
            "velocity": f["frames/velocity"][-1],
            "pressure": f["frames/pressure"][-1],
            "config": json.loads(f.attrs["config"]),
            "params": json.loads(f.attrs["params"]),
            "scene": str(f.attrs["scene"]),
            "scene_options": json.loads(f.attrs["scene_options"]),
        }
