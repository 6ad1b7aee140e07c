"""Where the time of one step goes, and what the solver knobs buy (issue 6).

Writes ``benchmarks/results/profile.json``, ``profile.md`` (the tables) and
``profile.png`` (time per step against particle count, by part). Sections, each a
function below, each selectable with ``--only``:

* ``breakdown_multigrid``, ``breakdown_jacobi``: the hydrostatic tank (mostly fluid, like
  a flume) at about 2.5k, 5k, 10k, 20k, 40k and 80k particles, MPS-HS-HL-ECS-GC-DS,
  float64, cg_tol 1e-8, with each CG preconditioner. From a state a few steps after a
  hydrostatic start, each variant runs as the driver runs it: a jitted ``lax.scan`` of
  ``STEPS_PER_CALL`` steps; all sizes and variants are compiled first and then called in
  turn, ``--repeats`` rounds, each keeping its fastest call (``_fastest``), per step:

  - ``step``: one whole step (``Model.step``);
  - ``non_cg``: the same step with ``cg_maxiter = 1``, i.e. everything but the CG
    iterations (neighbour checks, operators, PPE assembly, one PCG iteration);
  - ``cg_per_iteration = (step - non_cg) / (iterations - 1)``;
  - ``neighbour_rebuild``: a step whose list is stale (so its first ``update`` rebuilds)
    minus ``step``.

  The ``cg_maxiter = 1`` scan moves the particles with an unconverged pressure; checked
  (2.5k and 20k, both preconditioners): neither it nor ``step`` rebuilds in its 10 steps,
  so ``non_cg`` holds no rebuild.

  Why a scan and not one jitted step per call (as up to 2026-12-17): a lone call allocates
  its temporary buffers afresh and pays for touching them every time, a scan once per call.
  Measured on the EPYC, 2.5k / 10k / 40k particles: 14.2 / 69.7 / 428 ms for a lone step
  against 12.8 / 45.4 / 296 ms per step in a 10-step scan; a lone neighbour rebuild, 28 ms
  at 6,930 particles, costs 13 ms inside a step. The tank is at rest, so its scan does
  not rebuild: the dam break rebuilds about every 5 steps (``core_dam_break.json``: 40
  rebuilds in 200 steps).
* ``cg_variants``: the standing wave (dx 0.02 m, 1 s, cg_tol 1e-8) with the multigrid,
  Jacobi or no preconditioner, warm-started from the last pressure or from zero.
* ``cg_tol``: the standing wave (dx 0.02 m, 2.5 s, MPS-HS-HL-ECS-GC-DS, default
  preconditioner) at cg_tol 1e-4,
  1e-6 and 1e-8: CG iterations, speed, rms_error_3T, and the largest difference of the
  centre elevation from the 1e-8 run (in units of the amplitude a).
* ``dtype``: the same run in float32 (cg_tol 1e-6, the tightest float32 can reach) and
  float64 (1e-6 and 1e-8), 10 s: speed and energy retention.
* ``skin``: the dam break at 2.5k particles, 200 steps, neighbour skin 0.25, 0.5, 1.0 l0:
  ms per step, rebuilds, slots per particle.
* ``format``: jax-md ``Dense`` against ``Sparse`` lists on the 10k tank: the list
  rebuild and one pair sum (the particle number density) in each format.

* ``layout``: the PPE product on a real step's operator, its slot sum chunked (the code),
  in one ``jnp.sum`` or slot-major (standing wave dx 0.01 m, tanks of 10k and 40k).
* ``small_preconditioner``: Jacobi against multigrid on the standing wave at 605-1,754
  particles (where ``auto`` switches).
* ``kernels``: where one step's time goes, per part of the step and per fused kernel, from
  a ``jax.profiler`` trace (standing wave dx 0.01 m, tanks of 2.5k, 10k, 40k particles).

    python benchmarks/profile.py                 # everything, about 35 min on 2 cores
    python benchmarks/profile.py --only breakdown_multigrid --sizes 2.5k,5k
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

import numpy as np

import jax
jax.config.update("jax_enable_x64", True)  # the float64 default needs it; mpsjax leaves it to the program

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from speed_vs_error import machine_info  # noqa: E402
from standing_wave import run_preset  # noqa: E402

PRESET = "MPS-HS-HL-ECS-GC-DS"
SIZES = {"2.5k": 2500, "5k": 5000, "10k": 10000, "20k": 20000, "40k": 40000, "80k": 80000}


STEPS_PER_CALL = 10


def _median_time(fn, *args, repeats: int) -> float:
    import jax

    jax.block_until_ready(fn(*args))  # compile
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _scan(model, params, dt, stale: bool):
    """A jitted ``lax.scan`` of ``STEPS_PER_CALL`` steps, returning the CG iterations of
    each (``stale``: the list's reference positions are moved away before every step, so
    each step rebuilds once)."""
    import jax

    def body(carry, _):
        st, nb = carry
        if stale:
            nb = nb.set(reference_position=nb.reference_position + 10.0 * model.l0)
        st, nb, info = model.step(st, nb, params, dt)
        return (st, nb), info.cg_iterations

    return jax.jit(lambda st, nb: jax.lax.scan(body, (st, nb), None, length=STEPS_PER_CALL)[1])


def _fastest(calls: dict, rounds: int) -> dict:
    """Fastest wall time of each ``calls[key]()`` over ``rounds`` rounds that call every
    one in turn.

    On the shared 2-core VM one call can take 1.5x its usual time, and slow spells last
    minutes (measured 2026-12-17: the same 5k-particle step 30 ms in one profile and 52 ms
    in the next, and a median of 5 calls once gave a negative rebuild cost). Interleaving
    all sizes and variants spreads the spells over all of them, and the fastest call is
    the cost of the work itself."""
    import jax

    best = {key: np.inf for key in calls}
    for _ in range(rounds):
        for key, call in calls.items():
            t0 = time.perf_counter()
            jax.block_until_ready(call())
            best[key] = min(best[key], time.perf_counter() - t0)
    return best


def _tank(target: int):
    """The hydrostatic tank (0.36 m wide, 0.48 m deep, aspect kept) with about
    ``target`` particles in all (fluid, wall and dummy)."""
    from mpsjax import scenes

    dx = 0.012
    for _ in range(6):  # fixed point: the particle count is ~ 1/dx^2 plus a wall term
        scene = scenes.build("hydrostatic", dx=dx)
        dx *= (scene.n / target) ** 0.5
    return scenes.build("hydrostatic", dx=dx)


def _warm_state(model, scene, params, nbrs, dt, steps: int):
    """``steps`` steps from a hydrostatic pressure guess, so the CG warm start is typical."""
    import jax
    import jax.numpy as jnp

    from mpsjax.operators import DUMMY

    state = model.initial_state(scene)
    top = scene.info["surface_height"]
    guess = jnp.where(state.kind != DUMMY, scene.rho * scene.g * jnp.clip(top - state.position[:, 1], 0.0), 0.0)
    state = type(state)(**{**{f: getattr(state, f) for f in state.__dataclass_fields__}, "pressure": guess})
    step = jax.jit(model.step)
    for _ in range(steps):
        state, nbrs, info = step(state, nbrs, params, dt)
    return state, nbrs, info


def breakdown(sizes: list[str], repeats: int, preconditioner: str) -> list[dict]:
    from mpsjax import Config, Params, Schemes
    from mpsjax.step import Model

    rows, calls = [], {}
    params = Params()
    for label in sizes:
        scene = _tank(SIZES[label])
        dt = scene.defaults["dt"]
        config = Config(schemes=Schemes.parse(PRESET), dt=dt, cg_preconditioner=preconditioner)
        model = Model.build(scene, config)
        nbrs = model.allocate(model.initial_state(scene))
        state, nbrs, _ = _warm_state(model, scene, params, nbrs, dt, steps=5)
        one_iteration = Model.build(scene, config.replace(cg_maxiter=1))
        for name, (variant, stale) in (("step", (model, False)), ("non_cg", (one_iteration, False)),
                                       ("stale", (model, True))):
            run = _scan(variant, params, dt, stale)
            iterations = run(state, nbrs)  # compiles
            calls[label, name] = lambda run=run, state=state, nbrs=nbrs: run(state, nbrs)
        rows.append({"size": label, "preconditioner": preconditioner, "particles": scene.n,
                     "fluid_particles": scene.n_fluid, "dx": scene.l0, "slots_per_particle": int(nbrs.idx.shape[1]),
                     "cg_iterations": float(np.mean(iterations))})
    best = _fastest(calls, repeats)
    for row in rows:
        t_step, t_non_cg, t_stale = (best[row["size"], name] / STEPS_PER_CALL for name in ("step", "non_cg", "stale"))
        row.update(step_s=t_step, non_cg_s=t_non_cg, cg_s=t_step - t_non_cg,
                   cg_per_iteration_s=(t_step - t_non_cg) / max(row["cg_iterations"] - 1, 1),
                   neighbour_rebuild_s=t_stale - t_step, particle_steps_per_second=row["particles"] / t_step)
        print(json.dumps(row), flush=True)
    return rows


def fit_exponents(rows: list[dict]) -> dict:
    n = np.log([r["particles"] for r in rows])
    out = {}
    for key in ("step_s", "non_cg_s", "cg_s", "cg_per_iteration_s", "cg_iterations", "neighbour_rebuild_s"):
        y = np.log([max(r[key], 1e-12) for r in rows])
        out[key] = float(np.polyfit(n, y, 1)[0]) if len(rows) > 1 else None
    return out


def _standing_wave(tag: str, t_end: float, extra: list[str], runs_dir: str, dx: float = 0.02) -> dict:
    import h5py

    from mpsjax import report

    path = os.path.join(runs_dir, f"profile_{tag}.h5")
    proc = run_preset(PRESET, dx, t_end, path, extra=extra)
    if proc.returncode:
        return {"tag": tag, "error": (proc.stderr.strip().splitlines() or [""])[-1]}
    m = report.report(path)
    with h5py.File(path, "r") as f:
        solver = dict(f["solver"].attrs)
        series = f["probes/time"][()], f["probes/elevation_x0.500"][()]
    run_s = float(solver["wall_time_s"]) - float(solver["compile_time_s"])
    row = {"tag": tag, "options": " ".join(extra), "dx": dx, "t_end": t_end, "particles": m["particles"], "steps": m["steps"],
           "run_time_s": run_s, "compile_time_s": float(solver["compile_time_s"]),
           "particle_steps_per_second": m["particles"] * m["steps"] / run_s,
           "cg_iterations_mean": m["cg_iterations_mean"], "cg_iterations_max": m["cg_iterations_max"],
           "rms_error_3T": m["rms_error_3T"], "energy_retention": m["energy_retention"],
           "energy_retention_profile": m["energy_retention_profile"],
           "_time": series[0], "_centre": series[1]}
    print(json.dumps({k: v for k, v in row.items() if not k.startswith("_")}), flush=True)
    return row


def _difference(row: dict, reference: dict, amplitude: float = 0.05) -> float:
    """max |eta - eta_ref| / a, the reference interpolated onto this run's times."""
    ref = np.interp(row["_time"], reference["_time"], reference["_centre"])
    return float(np.max(np.abs(row["_centre"] - ref)) / amplitude)


def cg_tolerance(runs_dir: str, t_end: float = 2.5) -> list[dict]:
    rows = [_standing_wave(f"cg_tol_{tol:g}", t_end, ["--cg-tol", f"{tol:g}"], runs_dir) for tol in (1e-8, 1e-6, 1e-4)]
    for r in rows:
        if "error" not in r:
            r["centre_difference_from_1e-8_over_a"] = _difference(r, rows[0])
    return rows


def cg_variants(runs_dir: str, t_end: float = 1.0) -> list[dict]:
    """What the warm start and the Jacobi preconditioner buy (iterations at cg_tol 1e-8)."""
    rows = []
    for pre in ("multigrid", "jacobi", "none"):
        for start in ("warm", "cold"):
            flag = "--cg-warm-start" if start == "warm" else "--no-cg-warm-start"
            rows.append(_standing_wave(f"cg_{pre}_{start}", t_end, ["--cg-preconditioner", pre, flag], runs_dir))
    return rows


def small_preconditioner(runs_dir: str, t_end: float = 1.0) -> list[dict]:
    """Multigrid against Jacobi on small scenes (the standing wave, dx 0.04 to 0.02 m, 605 to
    1,754 particles, 1 s, cg_tol 1e-8): where ``cg_preconditioner="auto"`` should switch."""
    return [_standing_wave(f"small_{pre}_dx{dx:g}", t_end, ["--cg-preconditioner", pre], runs_dir, dx=dx)
            for dx in (0.04, 0.025, 0.02) for pre in ("jacobi", "multigrid")]


def layout(repeats: int) -> list[dict]:
    """The PPE product ``A p`` three ways, on the operator of a real step (standing wave
    dx 0.01 m; tanks of 10k and 40k particles): summed over the slots in chunks of at most
    32 (:func:`mpsjax.operators.slot_sum`, what :class:`mpsjax.pressure.PoissonOperator`
    does), in one ``jnp.sum`` (up to 2026-12-20), and in one sum over slot-major ``(m, n)``
    copies of the arrays. 100 products per call in a ``fori_loop``, fastest of
    ``repeats`` interleaved rounds (:func:`_fastest`); the difference is from the chunked
    product, in Pa/m^2 (rounding: the order of the additions differs)."""
    import jax
    import jax.numpy as jnp

    from mpsjax import Config, Schemes, operators, pressure, scenes
    from mpsjax.step import Model

    rows, calls, values = [], {}, {}
    forms = ("chunked", "one sum", "slot-major")

    def products(op):
        j_slots, coupling_slots = jnp.asarray(op.j.T), jnp.asarray(op.coupling.T)  # (m, n) copies

        def off_diagonal(total):
            return lambda p: op.diagonal * p - jnp.where(op.unknown, total(p), 0.0)

        return {"chunked": op,
                "one sum": off_diagonal(lambda p: jnp.sum(op.coupling * p[op.j], axis=1)),
                "slot-major": off_diagonal(lambda p: jnp.sum(coupling_slots * p[j_slots], axis=0))}

    cases = [("standing wave dx 0.01", scenes.build("standing-wave", dx=0.01))]
    cases += [(f"tank {label}", _tank(SIZES[label])) for label in ("10k", "40k")]
    for name, scene in cases:
        dt = scene.defaults["dt"]
        model = Model.build(scene, Config(schemes=Schemes.parse("MPS"), dt=dt, adaptive_dt=False))  # Config()'s until 2026-12-25
        state = model.initial_state(scene)
        nbrs = model.allocate(state)
        pr = operators.pairs(state.position, nbrs.idx)
        non_dummy = state.kind != operators.DUMMY
        op = pressure.assemble(pr.j, model._laplacian_coefficient(pr, non_dummy[pr.j]), non_dummy, 0.0)
        p0 = jnp.asarray(state.position[:, 1])
        for form, product in products(op).items():
            loop = jax.jit(lambda p, f=product: jax.lax.fori_loop(0, 100, lambda _, x: 1e-6 * f(x) + 0.5 * x, p))
            calls[(name, form)] = lambda loop=loop, p0=p0: loop(p0)
            values[(name, form)] = np.asarray(product(p0))
        rows += [{"case": name, "particles": scene.n, "slots": int(nbrs.idx.shape[1]), "layout": form}
                 for form in forms]
    best = _fastest(calls, repeats + 1)  # the first round compiles
    for row in rows:
        key = (row["case"], row["layout"])
        row["product_ms"] = 1e3 * best[key] / 100
        row["max_difference"] = float(np.max(np.abs(values[key] - values[(row["case"], "chunked")])))
        print(json.dumps(row), flush=True)
    return rows


def dtype(runs_dir: str, t_end: float = 10.0) -> list[dict]:
    rows = [_standing_wave(tag, t_end, extra, runs_dir) for tag, extra in (
        ("float64_1e-8", ["--dtype", "float64", "--cg-tol", "1e-8"]),
        ("float64_1e-6", ["--dtype", "float64", "--cg-tol", "1e-6"]),
        ("float32_1e-6", ["--dtype", "float32", "--cg-tol", "1e-6"]))]
    for r in rows:
        if "error" not in r:
            r["centre_difference_from_float64_over_a"] = _difference(r, rows[0])
    return rows


def skin(steps: int = 200) -> list[dict]:
    from mpsjax import Config, Schemes, scenes, simulate

    scene = scenes.build("dam-break", dx=0.0073)
    dt = scene.defaults["dt"]
    rows = []
    for s in (0.25, 0.5, 1.0):
        config = Config(dt=dt, t_end=dt * steps, output_every=dt * steps, schemes=Schemes.parse(PRESET), skin=s)
        simulate(scene, config.replace(t_end=2 * dt, output_every=2 * dt), progress=False)  # compile
        run = simulate(scene, config, progress=False)
        n_steps = len(run.steps["dt"])
        row = {"skin_over_l0": s, "particles": scene.n, "steps": n_steps,
               "ms_per_step": 1e3 * run.stats["run_time_s"] / n_steps,
               "neighbour_rebuilds": int(run.steps["rebuilds"].sum()), "slots_per_particle": run.stats["capacity"],
               "cg_iterations_mean": float(run.steps["cg_iterations"].mean())}
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


def neighbour_format(repeats: int) -> list[dict]:
    import jax
    import jax.numpy as jnp
    from jax_md import partition, space

    from mpsjax import kernels

    scene = _tank(SIZES["10k"])
    re = 2.1 * scene.l0
    position = jnp.asarray(scene.position) - jnp.asarray(scene.domain_lo) + 3.2 * scene.l0
    box = jnp.asarray(scene.domain_hi) - jnp.asarray(scene.domain_lo) + 6.4 * scene.l0
    displacement, _ = space.free()
    rows = []
    for name, fmt in (("Dense", partition.Dense), ("Sparse", partition.Sparse)):
        fns = partition.neighbor_list(displacement, box, 3.1 * scene.l0, dr_threshold=0.5 * scene.l0,
                                      capacity_multiplier=1.5, format=fmt)
        nbrs = fns.allocate(position)
        stale = nbrs.set(reference_position=nbrs.reference_position + 10.0 * scene.l0)
        t_rebuild = _median_time(jax.jit(fns.update), position, stale, repeats=repeats)
        n = position.shape[0]

        if fmt is partition.Dense:
            def density(pos, idx):
                rij = pos[jnp.minimum(idx, n - 1)] - pos[:, None, :]
                r = jnp.sqrt(jnp.sum(rij**2, -1) + 1e-30)
                inside = (idx < n) & (r < re) & (r > 0)
                return jnp.sum(jnp.where(inside, kernels.weight("standard", jnp.where(inside, r, re), re), 0.0), 1)
        else:
            def density(pos, idx):
                i, j = idx
                rij = pos[jnp.minimum(j, n - 1)] - pos[jnp.minimum(i, n - 1)]
                r = jnp.sqrt(jnp.sum(rij**2, -1) + 1e-30)
                inside = (i < n) & (r < re) & (r > 0)
                w = jnp.where(inside, kernels.weight("standard", jnp.where(inside, r, re), re), 0.0)
                return jax.ops.segment_sum(w, jnp.minimum(i, n - 1), n)
        t_density = _median_time(jax.jit(density), position, nbrs.idx, repeats=repeats)
        value = np.asarray(jax.jit(density)(position, nbrs.idx))
        rows.append({"format": name, "particles": n, "slots": int(np.prod(nbrs.idx.shape[-1:]) if name == "Sparse"
                                                                    else nbrs.idx.shape[1]),
                     "rebuild_s": t_rebuild, "number_density_s": t_density, "_value": value})
        print(json.dumps({k: v for k, v in rows[-1].items() if not k.startswith("_")}), flush=True)
    rows[1]["max_difference_from_dense"] = float(np.max(np.abs(rows[1]["_value"] - rows[0]["_value"])))
    return rows


# the step's parts for ``kernels``: (owner, attribute, part); a kernel is charged to the
# outermost part it was traced in, and to "CG iterations" inside the CG's while loop
PARTS = (("mpsjax.pressure", "solve", "PPE solve"), ("mpsjax.multigrid:Multigrid", "build", "multigrid build"),
         ("mpsjax.step:Model", "_packed_pairs", "packed pairs"), ("mpsjax.operators", "pairs", "pair geometry"),
         ("mpsjax.step:Model", "_pressure_gradient", "pressure gradient, GC"),
         ("mpsjax.schemes.stabilisation", "ds_displacement", "DS"), ("mpsjax.schemes.stabilisation", "ds_contact_velocity", "DS"),
         ("mpsjax.operators", "density_rate", "HS rate"), ("mpsjax.operators", "laplacian", "viscosity"),
         ("mpsjax.step:Model", "_laplacian_coefficient", "PPE assembly"), ("mpsjax.pressure", "assemble", "PPE assembly"),
         ("mpsjax.schemes.projection", "assemble", "PPE assembly"), ("mpsjax.step:Model", "_surface", "free surface"),
         ("mpsjax.step:Model", "_info", "step report"))


def _scope_parts():
    """Wrap each of :data:`PARTS` in a ``jax.named_scope`` (the trace's kernels carry it in
    their metadata); returns the undo."""
    import functools
    import importlib

    undo = []
    for target, name, part in PARTS:
        module, _, cls = target.partition(":")
        owner = importlib.import_module(module)
        owner = getattr(owner, cls) if cls else owner
        raw = owner.__dict__[name] if cls else getattr(owner, name)
        fn = raw.__func__ if isinstance(raw, classmethod) else raw
        tag = "part_" + part.replace(" ", "_").replace(",", "")

        def wrapped(*a, _fn=fn, _tag=tag, **k):
            with jax.named_scope(_tag):
                return _fn(*a, **k)

        functools.update_wrapper(wrapped, fn)
        setattr(owner, name, classmethod(wrapped) if isinstance(raw, classmethod) else wrapped)
        undo.append((owner, name, raw))
    return lambda: [setattr(o, n, r) for o, n, r in reversed(undo)]


def kernels(steps: int = 10, calls: int = 3) -> list[dict]:
    """Where one step's time goes, per part and per fused kernel, from a ``jax.profiler``
    trace of ``calls`` scans of ``steps`` steps: the standing wave at dx 0.01 m (dt 1e-3)
    and the hydrostatic tank at 2.5k, 10k and 40k particles, default preset. Kernel times
    are summed from the trace's events; the two cores run some kernels side by side, and
    the trace adds its own cost, so the traced sum is not the wall time (both recorded)."""
    import collections
    import glob
    import gzip
    import re
    import tempfile

    import mpsjax
    from mpsjax.step import Model

    undo = _scope_parts()
    rows = []
    try:
        cases = [("standing wave dx 0.01", mpsjax.scenes.build("standing-wave", dx=0.01), 1e-3)]
        cases += [(f"tank {size}", _tank(SIZES[size]), None) for size in ("2.5k", "10k", "40k")]
        for label, scene, dt in cases:
            dt = dt or scene.defaults["dt"]
            model = Model.build(scene, mpsjax.Config(dt=dt, adaptive_dt=False, schemes=mpsjax.Schemes.parse(PRESET)))
            params = mpsjax.Params()

            def one(carry, _):
                st, nb = carry
                st, nb, info = model.step(st, nb, params, dt)
                return (st, nb), info.cg_iterations

            run = jax.jit(lambda st, nb: jax.lax.scan(one, (st, nb), None, length=steps))
            state = model.initial_state(scene)
            carry, _ = jax.block_until_ready(run(state, model.allocate(state)))
            metadata = dict(re.findall(r"%(\S+) = [^\n]*?op_name=\"([^\"]*)\"", run.lower(*carry).compile().as_text()))
            wall = []
            for _ in range(calls):
                t0 = time.perf_counter()
                carry, iterations = jax.block_until_ready(run(*carry))
                wall.append((time.perf_counter() - t0) / steps)
            folder = tempfile.mkdtemp(prefix="mpsjax_trace_")
            jax.profiler.start_trace(folder, create_perfetto_trace=True)
            for _ in range(calls):
                carry, _ = jax.block_until_ready(run(*carry))
            jax.profiler.stop_trace()
            with gzip.open(glob.glob(os.path.join(folder, "**", "*.json.gz"), recursive=True)[0]) as f:
                events = json.load(f)
            events = events["traceEvents"] if isinstance(events, dict) else events
            per_kernel = collections.Counter()
            for e in events:
                # control flow (the CG's while, a cond) spans the kernels it runs: not counted
                if e.get("ph") == "X" and e.get("name") in metadata and not re.match(r"(while|cond|conditional)\b", e["name"]):
                    per_kernel[e["name"]] += e["dur"] * 1e-3 / (calls * steps)  # ms per step
            parts = collections.Counter()
            for name, ms in per_kernel.items():
                path = metadata[name]
                tags = re.findall(r"part_(\w+)", path)
                part = tags[0].replace("_", " ") if tags else "rest of the step"
                if part == "PPE solve" and path.count("while/body") >= 2:
                    part = "CG iterations"
                parts[part] += ms
            rows.append({"case": label, "particles": scene.n, "slots": int(carry[1].idx.shape[1]),
                         "cg_iterations_mean": float(np.mean(np.asarray(iterations))),
                         "wall_ms_per_step": 1e3 * min(wall), "traced_ms_per_step": sum(per_kernel.values()),
                         "kernels_per_step": sum(1 for e in events if e.get("ph") == "X" and e.get("name") in per_kernel)
                         / (calls * steps),
                         "parts_ms_per_step": dict(parts.most_common()),
                         "top_kernels": [{"kernel": k, "ms_per_step": v, "op": metadata[k][-80:]}
                                         for k, v in per_kernel.most_common(8)]})
            print(json.dumps({k: v for k, v in rows[-1].items() if k != "top_kernels"}), flush=True)
    finally:
        undo()
    return rows


def write_markdown(results: dict, path: str) -> None:
    m = results["machine"]
    measured = results.get("measured_on", {})
    cpus = sorted({v["cpu"] for v in measured.values()} or {m["cpu"]})
    lines = [f"# Profile of one step ({' and '.join(cpus)}, {m['cpus']} cores, {results['device']}, jax {m['jax']})", "",
             "Written by `python benchmarks/profile.py`; numbers in `profile.json`.", ""]

    def on(key: str) -> list[str]:  # which CPU and day measured a section
        return [f"Measured on the {measured[key]['cpu']}, {measured[key]['date']}.", ""] if key in measured else []
    for pre in ("multigrid", "jacobi"):
        key = f"breakdown_{pre}"
        if key not in results:
            continue
        lines += [f"## Where one step's time goes: {pre} preconditioner (hydrostatic tank, {PRESET}, float64, "
                  "cg_tol 1e-8)", "", *on(key),
                  "| particles | slots | CG its | step ms | non-CG ms | CG ms (share) | ms / CG it | "
                  "nbr rebuild ms | particle-steps/s |", "|---|---|---|---|---|---|---|---|---|"]
        for r in results[key]:
            lines.append(
                f"| {r['particles']:,} | {r['slots_per_particle']} | {r['cg_iterations']:.1f} | {1e3 * r['step_s']:.1f} | "
                f"{1e3 * r['non_cg_s']:.1f} | {1e3 * r['cg_s']:.1f} ({r['cg_s'] / r['step_s']:.0%}) | "
                f"{1e3 * r['cg_per_iteration_s']:.3f} | {1e3 * r['neighbour_rebuild_s']:.1f} | "
                f"{r['particle_steps_per_second']:.3g} |")
        e = results[f"exponents_{pre}"]
        lines += ["", "Fitted exponents (time ~ N^k): " + ", ".join(
            f"{k} {v:.2f}" for k, v in e.items() if v is not None), ""]
    if "cg_variants" in results:
        lines += ["## Preconditioner and warm start (standing wave, dx 0.02 m, 1,754 particles, 1 s, cg_tol 1e-8)", "", *on("cg_variants"),
                  "| run | CG its mean / max | particle-steps/s |", "|---|---|---|"]
        lines += [f"| {r['tag']} | " + (f"failed: {r['error']} | |" if "error" in r else
                  f"{r['cg_iterations_mean']:.1f} / {r['cg_iterations_max']} | {r['particle_steps_per_second']:.3g} |")
                  for r in results["cg_variants"]]
        lines.append("")
    for key, title, extra in (("cg_tol", "CG tolerance (standing wave, dx 0.02 m, 2.5 s)",
                               "centre_difference_from_1e-8_over_a"),
                              ("dtype", "float32 against float64 (standing wave, dx 0.02 m, 10 s)",
                               "centre_difference_from_float64_over_a")):
        if key not in results:
            continue
        lines += [f"## {title}", "", *on(key), "| run | CG its mean / max | particle-steps/s | rms_error_3T | "
                  "E_w/E_w0 | E_w/E_w0 (profile) | max diff of centre eta / a |", "|---|---|---|---|---|---|---|"]
        for r in results[key]:
            if "error" in r:
                lines.append(f"| {r['tag']} | failed: {r['error']} | | | | | |")
                continue
            lines.append(f"| {r['tag']} | {r['cg_iterations_mean']:.1f} / {r['cg_iterations_max']} | "
                         f"{r['particle_steps_per_second']:.3g} | {r['rms_error_3T']:.4f} | {r['energy_retention']:.4f} | "
                         f"{r['energy_retention_profile']:.4f} | {r.get(extra, 0.0):.2e} |")
        lines.append("")
    if "skin" in results:
        lines += ["## Neighbour skin (dam break, 2,464 particles, 200 steps)", "", *on("skin"),
                  "| skin / l0 | ms per step | rebuilds | slots | CG its |", "|---|---|---|---|---|"]
        lines += [f"| {r['skin_over_l0']} | {r['ms_per_step']:.1f} | {r['neighbour_rebuilds']} | "
                  f"{r['slots_per_particle']} | {r['cg_iterations_mean']:.1f} |" for r in results["skin"]]
        lines.append("")
    if "format" in results:
        lines += ["## jax-md list format (10k tank, cutoff 3.1 l0)", "", *on("format"),
                  "| format | capacity (slots per particle / pairs) | rebuild ms | number density ms |", "|---|---|---|---|"]
        lines += [f"| {r['format']} | {r['slots']:,} | {1e3 * r['rebuild_s']:.1f} | {1e3 * r['number_density_s']:.2f} |"
                  for r in results["format"]]
        lines.append("")
    if "layout" in results:
        lines += ["## The PPE product's sum over the slots (float64, 100 products per call)", "",
                  *on("layout"), "| case | particles | slots | sum | ms per product | max difference |",
                  "|---|---|---|---|---|---|"]
        lines += [f"| {r['case']} | {r['particles']:,} | {r['slots']} | {r['layout']} | {r['product_ms']:.3f} | "
                  f"{r['max_difference']:.1e} |" for r in results["layout"]]
        lines.append("")
    if "small_preconditioner" in results:
        lines += ["## Preconditioner on small scenes (standing wave, 1 s, cg_tol 1e-8)", "",
                  *on("small_preconditioner"),
                  "| dx (m) | particles | preconditioner | CG its mean / max | particle-steps/s | compile s |",
                  "|---|---|---|---|---|---|"]
        lines += [f"| {r['dx']:g} | {r['particles']:,} | {r['options'].split()[-1]} | {r['cg_iterations_mean']:.1f} / "
                  f"{r['cg_iterations_max']} | {r['particle_steps_per_second']:.3g} | {r['compile_time_s']:.1f} |"
                  for r in results["small_preconditioner"] if "error" not in r]
        lines.append("")
    if "kernels" in results:
        rows = results["kernels"]
        parts = sorted({p for r in rows for p in r["parts_ms_per_step"]}, key=lambda p: -rows[0]["parts_ms_per_step"].get(p, 0))
        lines += [f"## Where one step's time goes ({PRESET}, ms per step, `jax.profiler` trace)", "",
                  *on("kernels"),
                  "Kernel times summed from the trace (the two cores run some kernels side by side, and "
                  "the trace costs time, so the sum is not the wall time).", "",
                  "| part | " + " | ".join(f"{r['case']} ({r['particles']:,})" for r in rows) + " |",
                  "|---|" + "---|" * len(rows)]
        for key, label in (("wall_ms_per_step", "wall time per step (untraced)"),
                           ("traced_ms_per_step", "kernel time summed"), ("kernels_per_step", "kernels per step"),
                           ("cg_iterations_mean", "CG iteration count")):
            lines.append(f"| {label} | " + " | ".join(f"{r[key]:.3g}" for r in rows) + " |")
        for part in parts:
            lines.append(f"| {part} | " + " | ".join(f"{r['parts_ms_per_step'].get(part, 0):.2f}" for r in rows) + " |")
        lines.append("")
    with open(path, "w") as f:
        f.write("\n".join(lines))


def plot(results: dict, path: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5))
    for pre, style in (("jacobi", "--"), ("multigrid", "-")):
        rows = results.get(f"breakdown_{pre}")
        if not rows:
            continue
        n = [r["particles"] for r in rows]
        for (key, label), colour in zip((("step_s", "whole step"), ("cg_s", "CG iterations"),
                                         ("non_cg_s", "everything else")), ("C0", "C1", "C2")):
            ax.loglog(n, [1e3 * r[key] for r in rows], "o" + style, color=colour, label=f"{label} ({pre})")
    first = (results.get("breakdown_multigrid") or results["breakdown_jacobi"])[0]
    xs = [r["particles"] for r in (results.get("breakdown_multigrid") or results["breakdown_jacobi"])]
    ax.loglog(xs, [1e3 * first["step_s"] * (x / xs[0]) for x in xs], "k:", lw=1, label="~ N")
    ax.set_xlabel("particles")
    ax.set_ylabel("ms")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", default="breakdown_multigrid,breakdown_jacobi,cg_variants,cg_tol,dtype,skin,format,"
                                      "layout,small_preconditioner,kernels")
    ap.add_argument("--sizes", default=",".join(SIZES))
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default=os.path.join(HERE, "results", "profile.json"))
    ap.add_argument("--runs-dir", default=os.path.join(HERE, "results", "runs"))
    args = ap.parse_args()
    import jax

    jax.config.update("jax_enable_x64", True)
    os.makedirs(args.runs_dir, exist_ok=True)
    machine, device = machine_info()
    results = {"machine": machine, "device": device}
    if os.path.exists(args.out):  # sections not re-run are kept, with the CPU and day that measured them
        with open(args.out) as f:
            results = {**json.load(f), "machine": machine, "device": device}
    stamp = {"cpu": machine["cpu"], "date": time.strftime("%Y-%m-%d")}
    measured = results.setdefault("measured_on", {})
    only = args.only.split(",")

    def save():
        clean = {k: ([{a: b for a, b in r.items() if not a.startswith("_")} for r in v] if isinstance(v, list) else v)
                 for k, v in results.items()}
        with open(args.out, "w") as f:
            json.dump(clean, f, indent=1)
        write_markdown(clean, os.path.splitext(args.out)[0] + ".md")

    for pre in ("multigrid", "jacobi"):
        if f"breakdown_{pre}" in only:
            results[f"breakdown_{pre}"] = breakdown(args.sizes.split(","), args.repeats, pre)
            results[f"exponents_{pre}"] = fit_exponents(results[f"breakdown_{pre}"])
            measured[f"breakdown_{pre}"] = stamp
            plot(results, os.path.splitext(args.out)[0] + ".png",
                 f"one step, hydrostatic tank, {PRESET}, float64, {machine['cpu']} ({machine['cpus']} cores)")
            save()
    for name, fn in (("cg_variants", lambda: cg_variants(args.runs_dir)), ("cg_tol", lambda: cg_tolerance(args.runs_dir)), ("dtype", lambda: dtype(args.runs_dir)),
                     ("skin", skin), ("format", lambda: neighbour_format(args.repeats)),
                     ("layout", lambda: layout(args.repeats)),
                     ("small_preconditioner", lambda: small_preconditioner(args.runs_dir)),
                     ("kernels", kernels)):
        if name in only:
            results[name] = fn()
            measured[name] = stamp
            save()
    print("wrote", args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
