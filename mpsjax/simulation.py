"""The forward driver: chunks of jitted steps, host checks between chunks, HDF5 output.

One chunk is a ``lax.while_loop`` that advances to the next output time (the time step
is split evenly so the chunk lands on it exactly, and never shrinks below half the
stable step). Between chunks the host

* reallocates the neighbour list on overflow (the count at the chunk's start times
  ``capacity_multiplier``, at least 1.15x the old capacity), or widens its packed copies
  (:func:`fit_packed_slots`), and **redoes the chunk from its starting state** (the overflow
  flag is sticky: every later step used a truncated list);
* stops with :class:`SimulationError` on a non-finite value, a particle leaving the
  domain, a CFL violation or a non-converged pressure solve, naming the step and the
  time, after writing the last good state as a frame;
* appends the chunk's per-step records and the frame to the HDF5 file and flushes it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import shutil
import signal
import sys
import threading
import time as _time
from typing import Any

import h5py
import jax
import jax.numpy as jnp
import numpy as np

from . import io
from .config import Config, ConfigError, Params
from .scene import Scene
from .state import State, Step, StepInfo
from .steps import build as build_step

GROWTH = 1.15
"""Least growth of the neighbour capacity, or of a packed copy's slots, on an overflow
(see :func:`simulate`)."""

# status codes returned by a chunk
OK, NONFINITE, OUT_OF_DOMAIN, CFL, DT_TOO_SMALL, CG_FAILED, OVERFLOW = range(7)
REASONS = {
    NONFINITE: "non-finite position, velocity or pressure",
    OUT_OF_DOMAIN: "a particle left the domain",
    CFL: "CFL violation: Courant number above courant_max",
    DT_TOO_SMALL: "CFL violation: the stable time step fell below dt_min",
    CG_FAILED: "pressure solve did not converge",
}


class SimulationError(RuntimeError):
    """A run stopped by a failed check; ``reason``, ``step`` and ``time`` say where."""

    def __init__(self, reason: str, step: int, time: float, detail: str = ""):
        self.reason, self.step, self.time = reason, step, time
        super().__init__(f"{reason} at step {step}, t = {time:.6g} s{': ' + detail if detail else ''}")


FRAME_FIELDS = ("time", "step", "position", "velocity", "pressure")


@dataclasses.dataclass
class Run:
    """A finished (or failed) run: its per-step records and final state in memory, and its
    frames (``frames[name]``, ``name`` in :data:`FRAME_FIELDS`, stacked over the frames).

    A run that wrote a file reads its frames back from it on first use (every frame of the
    file, so a resumed run's from time 0), instead of holding them while it runs: a frame
    of the seed's solitary wave is 2 MB, and its 190 frames grew the run's memory by 0.4 GB,
    plus as much again stacked at the end (docs/benchmarks.md, "peak_rss.py"). A run without
    a file holds its frames in ``memory_frames``.
    """

    scene: Scene
    config: Config
    params: Params
    memory_frames: dict[str, np.ndarray] | None
    steps: dict[str, np.ndarray]
    gauge_names: tuple[str, ...]
    probe_names: tuple[str, ...]
    stats: dict[str, Any]
    state: State
    path: str | None = None
    budget_names: tuple[str, ...] = ()

    @functools.cached_property
    def frames(self) -> dict[str, np.ndarray]:
        if self.memory_frames is not None:
            return self.memory_frames
        with h5py.File(self.path, "r") as f:
            return {name: f[f"frames/{name}"][()] for name in FRAME_FIELDS}

    def probe(self, name: str) -> np.ndarray:
        if name in self.gauge_names:
            return self.steps["gauges"][:, self.gauge_names.index(name)]
        return self.steps["probes"][:, self.probe_names.index(name)]

    def budget(self) -> dict[str, np.ndarray]:
        """Energy added by each mechanism since the start of this call (J/m, cumulative
        per step; requires ``Config.budget``)."""
        if not self.budget_names:
            raise ValueError("this run has no energy budget: run it with Config(budget=True)")
        totals = np.cumsum(self.steps["budget"], axis=0)
        return {name: totals[:, i] for i, name in enumerate(self.budget_names)}


def validate(scene: Scene, config: Config) -> None:
    """Reject a (scene, config) pair that cannot work, naming the field."""
    courant = scene.velocity_scale * config.dt / scene.l0
    if courant > config.courant_max:
        raise ConfigError(
            "dt", f"dt = {config.dt:g} s gives a Courant number {courant:.2f} > courant_max "
            f"= {config.courant_max} at the scene's velocity scale {scene.velocity_scale:.3g} m/s "
            f"and dx = {scene.l0:g} m; the CFL limit is dt <= {config.courant_max * scene.l0 / scene.velocity_scale:.3g} s")
    if config.output_every < config.dt:
        raise ConfigError("output_every", f"{config.output_every} s is shorter than dt = {config.dt} s")


def fit_packed_slots(model: Step, state: State, nbrs, crowded=(False, False)) -> tuple[int, int]:
    """Slots of the packed pair lists for a chunk from ``state``: at least what they have
    (the lattice's, :attr:`Step.lattice_capacity`, at the start), ``GROWTH`` times the
    most pairs a particle has within each radius at ``state``, and ``GROWTH`` times
    more for a copy that ran out (``crowded``) in the chunk being redone. Measured rather
    than grown step by step, so one redo covers both copies: on the dx 0.01 m solitary
    wave, 1.15x on the overflowing copy alone took three redone chunks and compiles (list,
    near copy, Laplacian copy), and made the whole 4 m run 16 % slower than sizing the
    copies from the reallocated list."""
    current = model.packed or model.packed_slots(model.lattice_capacity)
    counts = model.pair_counts(state.position, nbrs)
    return tuple(max(k, int(math.ceil(GROWTH * count)), int(math.ceil(GROWTH * k)) if full else k)
                 for k, count, full in zip(current, counts, crowded))


def state_at_frame(state: State, frame: dict, dtype) -> State:
    """``state`` with the position, velocity, pressure, time and step of a run file's frame
    (:func:`mpsjax.io.last_frame`): where a resumed run starts. A file holds the clamped
    pressure only, so the first solve starts from it (a few more CG iterations, once)."""
    pressure = jnp.asarray(frame["pressure"], dtype)
    return dataclasses.replace(
        state, position=jnp.asarray(frame["position"], dtype), velocity=jnp.asarray(frame["velocity"], dtype),
        pressure=pressure, time=jnp.asarray(frame["time"], state.time.dtype), step=jnp.asarray(frame["step"], jnp.int32),
        solved_pressure=None if state.solved_pressure is None else pressure)


def clock_tolerance(dtype) -> float:
    """The fraction of a step below which the clock counts as having reached an output
    time. float64: 1e-9. float32 (the clock of a run with JAX's 64-bit mode off): 1e-3,
    since ``t += dt`` accumulates ~1e-7 t of rounding per step, and a tolerance under
    that adds a sliver step at each output time (measured: 402 steps instead of 400 in
    0.1 s at dt 2.5e-4, shifting the state by 4e-3 l0)."""
    return 1e-9 if np.dtype(dtype) == np.float64 else 1e-3


@functools.lru_cache(maxsize=32)
def _chunk_fn(model: Step, buffer: int):
    """A jitted chunk for ``model``: steps until ``t_target``, a failure, or a full buffer."""
    c = model.config
    dt_min = c.minimum_dt

    def chunk(state: State, nbrs, params: Params, t_target):
        info_shape = jax.eval_shape(lambda: model.step(state, nbrs, params, jnp.asarray(c.dt))[2])
        records = jax.tree_util.tree_map(lambda s: jnp.zeros((buffer,) + s.shape, s.dtype), info_shape)
        tol = clock_tolerance(state.time.dtype)
        tol_t = tol * c.dt

        def cond(carry):
            st, _, _, count, status = carry
            return (st.time < t_target - tol_t) & (count < buffer) & (status == OK)

        def body(carry):
            st, nb, rec, count, _ = carry
            stable = model.stable_dt(st)
            remaining = t_target - st.time
            n = jnp.ceil(remaining / stable - tol)
            dt = remaining / jnp.maximum(n, 1.0)
            new, nb_new, info = model.step(st, nb, params, dt)
            status = jnp.select(
                [info.out_of_slots, info.nonfinite, info.out_of_domain,
                 (stable < dt_min) & c.adaptive_dt, info.courant > c.courant_max,
                 (info.cg_residual > c.cg_tol) & (info.cg_iterations >= c.cg_maxiter)],
                [OVERFLOW, NONFINITE, OUT_OF_DOMAIN, DT_TOO_SMALL, CFL, CG_FAILED], OK).astype(jnp.int32)
            rec = jax.tree_util.tree_map(lambda r, v: r.at[count].set(v), rec, info)
            accept = status == OK
            st = jax.tree_util.tree_map(lambda a, b: jnp.where(accept, a, b), new, st)
            nb = jax.tree_util.tree_map(lambda a, b: jnp.where(accept, a, b), nb_new, nb)
            return st, nb, rec, count + 1, status

        init = (state, nbrs, records, jnp.asarray(0, jnp.int32), jnp.asarray(OK, jnp.int32))
        state, nbrs, records, count, status = jax.lax.while_loop(cond, body, init)
        return state, nbrs, records, count, status

    return jax.jit(chunk)


def records_to_numpy(records: StepInfo, count: int) -> dict[str, np.ndarray]:
    """The first ``count`` per-step records as the numpy arrays :meth:`io.RunWriter.write_steps` takes."""
    out = {f.name: np.asarray(getattr(records, f.name))[:count] for f in dataclasses.fields(records)}
    out["rebuilds"] = out.pop("rebuilt").astype(np.int64)
    return out


class _DeferredInterrupt:
    """Ctrl-C (SIGINT) during a run takes effect at the end of the chunk in flight, once
    it is written and flushed: the file then ends on a whole chunk and its frame, and
    ``--resume`` continues from there. A second Ctrl-C interrupts at once. Only the main
    thread receives signals; elsewhere nothing is installed."""

    def __init__(self):
        self.requested = False
        self.previous = None
        if threading.current_thread() is threading.main_thread():
            self.previous = signal.getsignal(signal.SIGINT)
            signal.signal(signal.SIGINT, self._handle)

    def _handle(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        print("mpsjax: interrupt: stopping after the chunk in flight (Ctrl-C again to stop at once)",
              file=sys.stderr)

    def restore(self) -> None:
        if self.previous is not None:
            signal.signal(signal.SIGINT, self.previous)


def _open_output(scene: Scene, config: Config, params: Params, model: Step, state: State, out, resume,
                 budget_names) -> tuple[io.RunWriter | None, State, str | None]:
    """The run's writer (None for an in-memory run), its start state (the last frame of
    ``resume``, if given) and its file: a new ``out`` with the frame at t = 0, or
    ``resume`` (first copied to ``out`` when they differ) cut after its last frame."""
    writer = None
    if resume is not None and out is not None and os.path.abspath(out) != os.path.abspath(resume):
        io.check_run_file(resume, scene.name)
        if os.path.exists(out):
            raise ConfigError("out", f"{out} exists; to continue {resume} into another file, name a new one")
        shutil.copyfile(resume, out)
        resume = out
    if resume is not None:
        frame = io.last_frame(resume, scene.name)
        state = model.refresh(state_at_frame(state, frame, model.dtype))
        writer = io.RunWriter(resume, scene, config, params, resume=True, budget_names=budget_names)
        writer.truncate_after(frame["time"])
    elif out is not None:
        writer = io.RunWriter(out, scene, config, params, budget_names=budget_names)
        writer.write_frame(0.0, 0, scene.position, scene.velocity, np.zeros(scene.n))
        writer.flush()
    return writer, state, resume or out


def _output_times(config: Config) -> list[float]:
    """The frame times: every ``output_every`` to ``t_end``, and ``t_end`` itself."""
    n_outputs = int(round(config.t_end / config.output_every))
    times = [min(config.output_every * (k + 1), config.t_end) for k in range(n_outputs)]
    if not times or times[-1] < config.t_end - 1e-12:
        times.append(config.t_end)
    return times


class _Chunks:
    """The compiled chunks of one run (one per neighbour capacity and packed-slot sizes)
    and the neighbour list they carry; a chunk that runs out of slots is redone from its
    start with the list and the packed lists grown (:func:`fit_packed_slots`)."""

    def __init__(self, model: Step, state: State, capacity: int | None, buffer: int):
        self.nbrs = model.allocate(state, capacity)
        self.model = dataclasses.replace(model, packed=fit_packed_slots(model, state, self.nbrs))
        self.buffer = buffer
        self.compiled: dict[tuple, Any] = {}
        self.stats = {"reallocations": 0, "compile_time_s": 0.0, "capacity": int(self.nbrs.max_occupancy),
                      "packed_slots": self.model.packed}

    def run(self, state: State, params: Params, t_target: float):
        """Steps from ``state`` towards ``t_target``: ``(new state, records, count, status)``;
        the list moves on with the state (``self.nbrs``)."""
        while True:
            key = int(self.nbrs.max_occupancy), self.model.packed
            args = (state, self.nbrs, params, jnp.asarray(t_target, state.time.dtype))
            if key not in self.compiled:
                t0 = _time.perf_counter()
                self.compiled[key] = _chunk_fn(self.model, self.buffer).lower(*args).compile()
                self.stats["compile_time_s"] += _time.perf_counter() - t0
            new_state, new_nbrs, records, count, status = self.compiled[key](*args)
            status, count = int(status), int(count)
            if status != OVERFLOW:
                self.nbrs = new_nbrs
                return new_state, records, count, status
            failed_step = jax.tree_util.tree_map(lambda a: np.asarray(a[count - 1]), records)
            if failed_step.overflow:
                # the count at the chunk's start times capacity_multiplier, and at least
                # 15 % more slots than before: every pair sum runs over all slots, so
                # the old 1.5x (45 -> 68 at dx 0.01 m, where 55 hold) cost ~20 % per step
                self.nbrs = self.model.allocate(state, int(math.ceil(GROWTH * self.nbrs.max_occupancy)))
            packed = fit_packed_slots(self.model, state, self.nbrs, failed_step.crowded)
            self.model = dataclasses.replace(self.model, packed=packed)
            self.stats.update(reallocations=self.stats["reallocations"] + 1, capacity=int(self.nbrs.max_occupancy),
                              packed_slots=self.model.packed)


def simulate(
    scene: Scene,
    config: Config | None = None,
    params: Params | None = None,
    out: str | None = None,
    resume: str | None = None,
    progress: bool | None = None,
    capacity: int | None = None,
) -> Run:
    """Run ``scene`` to ``config.t_end``; write ``out`` (HDF5) as it goes.

    Args:
        scene: the set-up (``mpsjax.scenes.*`` or a custom :class:`Scene`).
        config: solver settings (default ``Config()``: the preset and the scene's step
            that ``mpsjax run SCENE`` takes; ``dt=None`` is the scene's step, the other
            fields are used as given, whereas the CLI also takes the scene's ``t_end``
            and ``output_every``).
        params: differentiable coefficients (defaults of :class:`Params`).
        out: HDF5 path, or ``None`` for an in-memory run.
        resume: an HDF5 file of an earlier run of the same scene: continue from its last
            frame, appending to it; with an ``out`` that differs, ``resume`` is copied to
            ``out`` first and left untouched (``out`` must not exist yet).
        progress: show a progress bar (default: when stderr is a terminal).
        capacity: neighbour slots per particle to start with (default: jax-md's count
            times ``capacity_multiplier``).

    Raises:
        ConfigError: the configuration cannot work with this scene.
        SimulationError: a check failed during the run (the file keeps what was done).
    """
    config = (config or Config()).for_scene(scene)
    params = params or Params()
    validate(scene, config)
    model = build_step(scene, config)
    config = model.config  # "auto" settings resolved for this scene
    state = model.initial_state(scene)
    budget_names = model.budget_names if config.budget else ()
    writer, state, path = _open_output(scene, config, params, model, state, out, resume, budget_names)

    gauge_names = tuple(g.name for g in scene.gauges)
    probe_names = tuple(p.name for p in scene.pressure_probes)
    frames = {k: [] for k in FRAME_FIELDS} if writer is None else None  # else the file holds them

    def keep_frame(st: State):
        if frames is None:
            return
        frames["time"].append(float(st.time))
        frames["step"].append(int(st.step))
        frames["position"].append(np.asarray(st.position))
        frames["velocity"].append(np.asarray(st.velocity))
        frames["pressure"].append(np.asarray(st.pressure))

    keep_frame(state)
    steps: list[dict[str, np.ndarray]] = []
    params_arr = params.astype(model.dtype)
    chunks = _Chunks(model, state, capacity, buffer=int(math.ceil(config.output_every / config.dt)) * 2 + 8)
    stats = chunks.stats

    if progress is None:
        progress = sys.stderr.isatty()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=config.t_end, initial=float(state.time), unit="s sim", bar_format=
                   "{l_bar}{bar}| {n:.3f}/{total:.3f} s [{elapsed}<{remaining}]")

    tol_t = clock_tolerance(state.time.dtype) * config.dt
    output_times = [t for t in _output_times(config) if t > float(state.time) + tol_t]

    wall_start = _time.perf_counter()
    status_text = "completed"
    interrupt = _DeferredInterrupt()
    try:
        for t_target in output_times:
            while float(state.time) < t_target - tol_t:
                new_state, records, count, status = chunks.run(state, params_arr, t_target)
                rec = records_to_numpy(records, count if status == OK else count - 1)
                steps.append(rec)
                if writer is not None:
                    writer.write_steps(rec, gauge_names, probe_names)
                state = new_state
                if status != OK:
                    bad = records_to_numpy(records, count)
                    detail = (f"max speed {bad['max_speed'][-1]:.3g} m/s, Courant {bad['courant'][-1]:.3g}, "
                              f"CG {bad['cg_iterations'][-1]} iterations, residual {bad['cg_residual'][-1]:.2e}")
                    err = SimulationError(REASONS[status], int(state.step) + 1, float(bad["time"][-1]), detail)
                    status_text = f"failed: {err}"
                    keep_frame(state)
                    if writer is not None:
                        writer.write_frame(float(state.time), int(state.step), state.position,
                                           state.velocity, state.pressure)
                    raise err
                if bar is not None:
                    bar.update(float(state.time) - bar.n)
            keep_frame(state)
            if writer is not None:
                writer.write_frame(float(state.time), int(state.step), state.position, state.velocity,
                                   state.pressure)
                writer.set_attrs("solver", reallocations=stats["reallocations"], capacity=stats["capacity"],
                                 packed_slots=stats["packed_slots"])
                writer.flush()
            if interrupt.requested:
                raise KeyboardInterrupt
    except BaseException as exc:
        if status_text == "completed":
            status_text = f"failed: {type(exc).__name__}: {exc}"
        raise
    finally:
        interrupt.restore()
        if bar is not None:
            bar.close()
        wall = _time.perf_counter() - wall_start
        stats["wall_time_s"] = wall
        stats["run_time_s"] = wall - stats["compile_time_s"]
        if writer is not None:
            writer.set_attrs("solver", reallocations=stats["reallocations"], capacity=stats["capacity"],
                             packed_slots=stats["packed_slots"], wall_time_s=wall, compile_time_s=stats["compile_time_s"])
            writer.close(status_text)

    merged = {k: np.concatenate([s[k] for s in steps]) for k in steps[0]} if steps else {}
    n_steps = len(merged.get("time", []))
    stats.update(steps=n_steps, particles=scene.n, fluid_particles=scene.n_fluid,
                 particle_steps_per_second=scene.n * n_steps / max(stats["run_time_s"], 1e-12))
    frames_np = {k: np.asarray(v) for k, v in frames.items()} if frames is not None else None
    return Run(scene=scene, config=config, params=params, memory_frames=frames_np, steps=merged,
               gauge_names=gauge_names, probe_names=probe_names, stats=stats, state=state, path=path,
               budget_names=budget_names)
