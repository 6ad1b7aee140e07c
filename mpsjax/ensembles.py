"""Ensembles on disk: members of one scene that differ in coefficients or scene options,
run together and written as ordinary run files (``mpsjax ensemble``).

The members are the Cartesian product of the varied values. Members that share a scene
(they differ only in :class:`~mpsjax.Params` fields) run as one :func:`mpsjax.ensemble`
call, spread over the devices; a varied scene option (``amplitude``, ``mode``, ``dx``)
changes the particle set, so each of its values is a group of its own, run in turn.
Each member gets ``member_NNN.h5``: a normal run file (frames every ``output_every``,
per-step records, its own values in the ``params`` attribute) that ``mpsjax report``,
``plot`` and ``xdmf`` read; the steps are the fixed-``dt`` steps of a
:class:`~mpsjax.Rollout` (not the adaptive step of :func:`~mpsjax.simulate`), a chunk of
``output_every`` per call, appended and flushed after each, so a crash loses at most the
chunk in flight. ``ensemble.json`` lists the members, their values and files, the
devices and the timings.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import time
from typing import Any

import jax
import numpy as np

from . import io, scenes
from .config import PARAM_NAMES, Config, ConfigError, Params
from .rollouts import Rollout, ensemble, stack_params
from .simulation import REASONS, SimulationError, records_to_numpy


def members(vary: dict[str, list[float]]) -> list[dict[str, float]]:
    """The Cartesian product of the varied values, the last name varying fastest."""
    names = list(vary)
    return [dict(zip(names, values)) for values in itertools.product(*(vary[n] for n in names))]


def run_ensemble(
    scene_name: str,
    vary: dict[str, list[float]],
    config: Config,
    params: Params | None = None,
    scene_options: dict[str, Any] | None = None,
    out_dir: str = "ensemble",
    devices=None,
    per_device: str = "map",
) -> dict[str, Any]:
    """Run every member of ``vary`` and write ``out_dir/member_NNN.h5`` and
    ``out_dir/ensemble.json``; return the JSON's content.

    Args:
        scene_name: a built-in scene (``mpsjax.scenes.SCENES``).
        vary: ``{name: [values]}``; a name is a :class:`Params` field or an option of the
            scene's builder.
        config: solver settings; ``dt`` is the fixed step, ``t_end`` and
            ``output_every`` (a multiple of ``dt``) the record.
        params: coefficients the members start from (default :class:`Params`).
        scene_options: the scene's options that are not varied.
        devices: passed to :func:`mpsjax.ensemble` (``None``: ``jax.devices()``). A group
            whose member count is not a multiple of the device count is padded with
            copies of its last member, whose results are discarded.
        per_device: passed to :func:`mpsjax.ensemble`.

    Raises:
        ConfigError: a varied name is neither a Params field nor a scene option, or the
            record does not fit the fixed step.
        SimulationError: a neighbour list overflowed (rerun with a larger
            ``capacity_multiplier``); the files keep what was done. A member whose run
            fails otherwise (non-finite values, CFL) is marked ``failed`` in its file and
            in the JSON; the others go on.
    """
    params = params or Params()
    scene_options = dict(scene_options or {})
    options = scenes.options(scene_name)
    for name in vary:
        if name not in PARAM_NAMES and name not in options:
            raise ConfigError("vary", f"{name!r} is neither a Params field {list(PARAM_NAMES)} nor an option of "
                                      f"scene {scene_name!r} {sorted(options)}")
        if not vary[name]:
            raise ConfigError("vary", f"{name!r} has no values")
    devices = list(jax.devices() if devices is None else devices)
    if config.dt is None:  # the members share one fixed step: the scene's with the options not varied
        dt = config.for_scene(scenes.build(scene_name, **scene_options)).dt
        if config.schemes.method == "weakly-compressible":  # its limit, shortened to divide the frame interval
            dt = config.output_every / math.ceil(config.output_every / dt * (1 - 1e-12))
        config = config.replace(dt=dt)
    steps_per_chunk = int(round(config.output_every / config.dt))
    chunks = int(round(config.t_end / config.output_every))
    if steps_per_chunk < 1 or abs(steps_per_chunk * config.dt - config.output_every) > 1e-9 * config.output_every:
        raise ConfigError("output_every", f"{config.output_every} s is not a multiple of the fixed dt {config.dt} s")
    if chunks < 1 or abs(chunks * config.output_every - config.t_end) > 1e-9 * config.t_end:
        raise ConfigError("t_end", f"{config.t_end} s is not a multiple of output_every = {config.output_every} s")
    config = config.replace(adaptive_dt=False)
    os.makedirs(out_dir, exist_ok=True)
    everyone = members(vary)
    groups: dict[tuple, list[int]] = {}
    for index, member in enumerate(everyone):
        groups.setdefault(tuple((k, v) for k, v in member.items() if k not in PARAM_NAMES), []).append(index)

    rows: list[dict[str, Any]] = [{} for _ in everyone]
    timing = {"compile_time_s": 0.0, "run_time_s": 0.0, "particle_steps": 0}
    start = time.perf_counter()
    for scene_values, indices in groups.items():
        scene = scenes.build(scene_name, **{**scene_options, **dict(scene_values)})
        # forward only, so the coarse levels are carried as in simulate (nothing stores them per step)
        roll = Rollout.build(scene, config, steps_per_chunk, checkpoint=None, keep_coarse_levels=True)
        member_params = [Params(**{**params.to_dict(), **{k: v for k, v in everyone[i].items() if k in PARAM_NAMES}})
                         for i in indices]
        padded = member_params + [member_params[-1]] * (-len(member_params) % len(devices))
        stacked = stack_params(padded)
        budget = roll.model.budget_names if config.budget else ()
        writers = []
        for i, p in zip(indices, member_params):
            path = os.path.join(out_dir, f"member_{i:03d}.h5")
            writer = io.RunWriter(path, scene, config, p, budget_names=budget)
            writer.write_frame(0.0, 0, scene.position, scene.velocity, np.zeros(scene.n))
            writer.flush()
            writers.append(writer)
            rows[i] = {"member": i, "values": everyone[i], "file": os.path.basename(path), "status": "running"}
        states = jax.tree_util.tree_map(lambda a: np.broadcast_to(a, (len(padded),) + a.shape), roll.initial)
        t0 = time.perf_counter()
        run = jax.jit(lambda p, s: ensemble(roll, p, devices, per_device, s)).lower(stacked, states).compile()
        timing["compile_time_s"] += time.perf_counter() - t0
        gauges = tuple(g.name for g in scene.gauges)
        probes = tuple(p.name for p in scene.pressure_probes)
        try:
            for _ in range(chunks):
                t0 = time.perf_counter()
                trajectory = jax.block_until_ready(run(stacked, states))
                timing["run_time_s"] += time.perf_counter() - t0
                timing["particle_steps"] += scene.n * steps_per_chunk * len(indices)
                host = jax.device_get(trajectory)
                if np.any(host.overflow[:len(indices)]):
                    raise SimulationError("neighbour list overflow", int(host.state.step.max()),
                                          float(host.state.time.max()),
                                          "rerun with a larger --capacity-multiplier")
                for k, (i, writer) in enumerate(zip(indices, writers)):
                    if rows[i]["status"] != "running":
                        continue
                    info = jax.tree_util.tree_map(lambda a: a[k], host.info)
                    if host.failed[k]:
                        ok = int(host.first_failure[k])
                        writer.write_steps(records_to_numpy(info, ok), gauges, probes)
                        reason = REASONS.get(int(host.reason[k]), "failed check")
                        rows[i]["status"] = f"failed: {reason} at t = {float(info.time[ok]):.6g} s"
                        writer.close(rows[i]["status"])
                        continue
                    writer.write_steps(records_to_numpy(info, steps_per_chunk), gauges, probes)
                    final = jax.tree_util.tree_map(lambda a: a[k], host.state)
                    writer.write_frame(float(final.time), int(final.step), final.position, final.velocity,
                                       final.pressure)
                    writer.flush()
                states = host.state  # host arrays: the compiled call takes what it was lowered with
        except SimulationError as exc:
            for i, writer in zip(indices, writers):
                if rows[i]["status"] == "running":
                    rows[i]["status"] = f"failed: {exc}"
                    writer.close(rows[i]["status"])
            raise
        for i, writer in zip(indices, writers):
            if rows[i]["status"] == "running":
                rows[i]["status"] = "completed"
                writer.close("completed")
    wall = time.perf_counter() - start
    result = {
        "scene": scene_name, "scene_options": scene_options, "vary": vary, "config": config.to_dict(),
        "params": params.to_dict(), "members": rows,
        "devices": {"count": len(devices), "kinds": sorted({str(d.device_kind) for d in devices}),
                    "platform": devices[0].platform},
        "per_device": per_device, "wall_time_s": wall, **timing,
        "members_per_second": len(everyone) / timing["run_time_s"] if timing["run_time_s"] else None,
        "particle_steps_per_second": timing["particle_steps"] / timing["run_time_s"] if timing["run_time_s"] else None,
    }
    with open(os.path.join(out_dir, "ensemble.json"), "w") as f:
        json.dump(result, f, indent=1)
    return result
