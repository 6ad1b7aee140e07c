"""Stability map: each hard case x the seed's 7 presets x dt at 0.5, 1 and 2 times the default.

Writes ``benchmarks/results/stability.json`` as ``{"sizes": ..., "runs": [...]}``; each run
has ``case, preset, dt_factor, dt, survived, reason, step, time, metric`` (and the case's
other measures). The time step is **fixed** (``adaptive_dt=False``) so that the factor is
the step actually taken; the in-run CFL check (``courant_max = 0.5``) and the up-front
check at the scene's velocity scale stay on. Sizes are chosen so that the whole map runs
in about 20 minutes on 2 CPU cores, plus 11 min for ``dam-break-fine`` (recorded in ``sizes``):

* ``rotating-patch``: side 1 m, omega = 1 rad/s, dx = 0.05 m (400 particles), to
  t omega = 5, ``gradient="midpoint"`` (central pair forces: conserves angular momentum),
  ``clamp_negative=False`` (docs/benchmarks.md section 5.3). Metric: ``|L(t)/L(0) - 1|`` at the end or
  at the last good frame. Also ``kinetic_ratio`` and ``detached_fraction``.
* ``rotating-patch-shifting``: the same with particle shifting on, dt factor 1 only.
* ``rotating-patch-tic`` (and ``-tic-shifting``): the same with the tensile instability
  control of Sun et al. 2018 (``gradient="tic"``), dt factor 1 only.
* ``rotating-patch-pmin``: the same with the preset's p_min gradient, dt factor 1 only.
* ``hydrostatic-perturbed``: tank 0.24 x 0.24 m, dx = 0.03 m, positions perturbed by
  0.05 dx (seed 0), 20 s, default dt 5e-3 s (0.17 dx). Metric: late/early mean kinetic
  energy (last vs first 10 % of the steps; < 1 means the perturbation decays); also the
  late kinetic energy per unit mass over the 1e-4 g H limit and the pressure noise (RMS
  residual of a linear fit p(y) over interior particles / rho g H) early and late.
* ``dam-break``: the KO96 column (a = 0.146 m) at dx = 0.0146 m (200 fluid particles:
  the finest whose 21 runs fit the map's time budget; the fine resolution is the next case), to
  0.6 s (impact on the far wall at t ~ 0.3 s, the run-up and the start of the plunge). Survived also requires the right-wall probe
  pressure (first fluid row) finite and >= 0 throughout. Metric: its peak / (rho g 2a).
* ``dam-break-fine``: the issue's fine resolution, the scene's defaults (dx = 7.3 mm, 2,464
  particles, to 1.0 s: impact, splash and the re-entry of the plunging jet), dt factor 1
  only (about 2 min per preset), the same survival test and metric.
* ``cfl``: the same dam break to 0.3 s with dt = factor x the CFL limit
  ``0.5 dx / (2 sqrt(g 2a))`` (the shallow-water front speed); the up-front check is
  bypassed (scene velocity scale lowered) so the in-run check is what stops it. Metric:
  the largest Courant number of an accepted step.

    python benchmarks/stability.py [--cases rotating-patch,cfl] [--presets MPS,MPS-HS]
        [--previous rows.jsonl]   # rows printed by an interrupted run, kept as they are
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import tempfile
import time

import h5py
import numpy as np

import jax

jax.config.update("jax_enable_x64", True)  # the float64 default needs it; mpsjax leaves it to the program

from mpsjax import PRESETS, Config, ConfigError, Schemes, SimulationError, diagnostics, scenes, simulate

HERE = os.path.dirname(os.path.abspath(__file__))
DT_FACTORS = (0.5, 1.0, 2.0)

PATCH = dict(scene=dict(side=1.0, omega=1.0, dx=0.05), t_end=5.0, output_every=0.25)
SIZES = {
    "rotating-patch": dict(PATCH, gradient="midpoint"),
    "rotating-patch-shifting": dict(PATCH, gradient="midpoint", shifting=True, dt_factors=(1.0,)),
    "rotating-patch-tic": dict(PATCH, gradient="tic", dt_factors=(1.0,)),
    "rotating-patch-tic-shifting": dict(PATCH, gradient="tic", shifting=True, dt_factors=(1.0,)),
    "rotating-patch-pmin": dict(PATCH, gradient="pmin", dt_factors=(1.0,)),
    "hydrostatic-perturbed": dict(scene=dict(width=0.24, depth=0.24, dx=0.03, perturbation=0.05, seed=0),
                                  t_end=20.0, output_every=1.0, dt=5e-3),
    "dam-break": dict(scene=dict(dx=0.0146), t_end=0.6, output_every=0.05),
    "dam-break-fine": dict(scene=dict(dx=0.0073), t_end=1.0, output_every=0.05, dt_factors=(1.0,)),
    "cfl": dict(scene=dict(dx=0.0146), t_end=0.3, output_every=0.05),
}


def _read(path: str) -> dict[str, np.ndarray]:
    with h5py.File(path) as f:
        out = {k: f[k][()] for k in ("frames/time", "frames/position", "frames/velocity", "frames/pressure",
                                     "energy/kinetic", "energy/time", "solver/courant")
               if k in f}
        out.update({f"probes/{k}": f["probes"][k][()] for k in f["probes"]})
    return out


def _pressure_noise(position, pressure, fluid, rho_g_h) -> float:
    """RMS residual of a linear fit ``p = a + b y`` over fluid particles with ``p > 0``."""
    y, p = position[fluid, 1], pressure[fluid]
    inside = p > 0
    if inside.sum() < 3:
        return float("nan")
    coeff = np.polyfit(y[inside], p[inside], 1)
    return float(np.sqrt(np.mean((p[inside] - np.polyval(coeff, y[inside])) ** 2)) / rho_g_h)


def _metrics(case: str, scene, data) -> dict:
    fluid = scene.kind == 0
    if case.startswith("rotating-patch"):
        l_first = float(diagnostics.angular_momentum(data["frames/position"][0], data["frames/velocity"][0],
                                                     fluid, scene.particle_mass))
        l_last = float(diagnostics.angular_momentum(data["frames/position"][-1], data["frames/velocity"][-1],
                                                    fluid, scene.particle_mass))
        ke = data["energy/kinetic"]
        return dict(metric=abs(l_last / l_first - 1.0), angular_momentum_drift=l_last / l_first - 1.0,
                    kinetic_ratio=float(ke[-1] / ke[0]) if len(ke) else float("nan"),
                    detached_fraction=diagnostics.detached_fraction(data["frames/position"][-1], fluid, scene.l0),
                    metric_time=float(data["frames/time"][-1]))
    if case == "hydrostatic-perturbed":
        ke = data["energy/kinetic"] / (scene.particle_mass * scene.n_fluid)
        k = max(len(ke) // 10, 1)
        h = scene.info["surface_height"]
        rho_g_h = scene.rho * scene.g * h
        frames = data["frames/position"]
        noise = [_pressure_noise(frames[i], data["frames/pressure"][i], fluid, rho_g_h) for i in (1, len(frames) - 1)]
        spread = [diagnostics.number_density_spread(frames[i], scene.kind, scene.l0) for i in (0, len(frames) - 1)]
        return dict(metric=float(ke[-k:].mean() / ke[:k].mean()) if len(ke) >= 2 else float("nan"),
                    kinetic_per_mass_late_over_limit=float(ke[-k:].max() / (1e-4 * scene.g * h)),
                    pressure_noise_early=noise[0], pressure_noise_late=noise[1],
                    pnd_spread_initial=spread[0], pnd_spread_final=spread[1],
                    metric_time=float(data["frames/time"][-1]))
    if case.startswith("dam-break") or case == "cfl":
        probe = data[f"probes/{scene.pressure_probes[0].name}"]
        rho_g_h = scene.rho * scene.g * scene.info["column_height"]
        out = dict(peak_wall_pressure=float(np.max(probe)) / rho_g_h if len(probe) else float("nan"),
                   min_wall_pressure=float(np.min(probe)) / rho_g_h if len(probe) else float("nan"),
                   max_courant=float(np.max(data["solver/courant"])) if "solver/courant" in data else float("nan"),
                   metric_time=float(data["frames/time"][-1]))
        out["metric"] = out["max_courant"] if case == "cfl" else out["peak_wall_pressure"]
        return out
    raise ValueError(case)


def run_case(case: str, preset: str, dt_factor: float, workdir: str) -> dict:
    size = SIZES[case]
    builder = "rotating-patch" if case.startswith("rotating-patch") else \
        "hydrostatic" if case.startswith("hydrostatic") else "dam-break"
    scene = scenes.build(builder, **size["scene"])
    overrides = {}
    if builder == "rotating-patch":
        overrides = dict(clamp_negative=False, gradient=size["gradient"], shifting=size.get("shifting", False))
    schemes = Schemes.parse(preset, **overrides)
    if case == "cfl":
        base = 0.5 * scene.l0 / (2.0 * math.sqrt(scene.g * scene.info["column_height"]))
        scene.velocity_scale = 1e-3  # bypass the up-front check: the run must stop itself
    else:
        base = size.get("dt", scene.defaults["dt"])
    dt = dt_factor * base
    config = Config(dt=dt, adaptive_dt=False, t_end=size["t_end"], output_every=max(size["output_every"], dt),
                    schemes=schemes)
    path = os.path.join(workdir, f"{case}_{preset}_{dt_factor}.h5")
    row = dict(case=case, preset=preset, dt_factor=dt_factor, dt=dt, survived=True, reason="", step=None,
               time=None)
    start = time.perf_counter()
    try:
        simulate(scene, config, out=path, progress=False)
    except SimulationError as exc:
        row.update(survived=False, reason=exc.reason, step=exc.step, time=exc.time)
    except ConfigError as exc:
        row.update(survived=False, reason=f"rejected up front: {exc}", step=0, time=0.0)
    row["wall_time_s"] = time.perf_counter() - start
    if os.path.exists(path):
        data = _read(path)
        row.update(_metrics(case, scene, data))
        if case.startswith("dam-break") and row["survived"] and not (np.all(np.isfinite(
                data[f"probes/{scene.pressure_probes[0].name}"])) and row["min_wall_pressure"] >= 0):
            row.update(survived=False, reason="wall pressure negative or non-finite")
        os.remove(path)
    else:
        row["metric"] = None
    return row


def table(rows: list[dict]) -> str:
    """Markdown: one line per (case, dt factor), one column per preset: ``ok`` or the
    failure (C = CFL, D = left the domain, N = non-finite, P = negative wall pressure,
    R = rejected up front, G = pressure solve) with its time (s), then the metric."""
    codes = {"CFL": "C", "a particle": "D", "non-finite": "N", "wall pressure": "P", "rejected": "R",
             "pressure solve": "G"}
    lines_of = sorted({(r["case"], r["dt_factor"]) for r in rows}, key=lambda c: (list(SIZES).index(c[0]), c[1]))
    short = [p.replace("MPS-HS-HL-ECS-GC-DS", "...-DS") for p in PRESETS]
    lines = ["| case | dt | " + " | ".join(short) + " |", "|---|---|" + "---|" * len(PRESETS)]
    for case, factor in lines_of:
        cells = []
        for preset in PRESETS:
            r = next((r for r in rows if r["case"] == case and r["dt_factor"] == factor and r["preset"] == preset),
                     None)
            if r is None:
                cells.append("")
                continue
            metric = r.get("metric")
            value = f"{metric:.3g}" if isinstance(metric, (int, float)) else "-"
            if r["survived"]:
                cells.append(f"ok {value}")
            else:
                code = next((v for k, v in codes.items() if r["reason"].startswith(k)), "?")
                cells.append(f"{code} {r['time']:.3g}: {value}")
        lines.append(f"| {case} | x{factor:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=",".join(SIZES))
    parser.add_argument("--presets", default=",".join(PRESETS))
    parser.add_argument("--out", default=os.path.join(HERE, "results", "stability.json"))
    parser.add_argument("--previous", default=None, help="JSON lines of rows from an earlier, interrupted run")
    parser.add_argument("--table", action="store_true", help="print the README table of --out and stop")
    args = parser.parse_args()
    if args.table:
        with open(args.out) as f:
            print(table(json.load(f)["runs"]))
        return
    rows = []
    if args.previous:
        with open(args.previous) as f:
            rows = [json.loads(line) for line in f if line.startswith("{")]
    with tempfile.TemporaryDirectory() as workdir:
        for case in args.cases.split(","):
            for preset in args.presets.split(","):
                for factor in SIZES[case].get("dt_factors", DT_FACTORS):
                    row = run_case(case, preset, factor, workdir)
                    rows.append(row)
                    print(json.dumps(row), flush=True)
    machine = {"platform": platform.platform(), "cpus": os.cpu_count()}
    with open(args.out, "w") as f:
        json.dump({"machine": machine, "sizes": SIZES, "dt_factors": DT_FACTORS,
                   "total_wall_time_s": sum(r["wall_time_s"] for r in rows), "runs": rows}, f, indent=1, default=str)
    print(f"{sum(r['survived'] for r in rows)}/{len(rows)} survived in {sum(r['wall_time_s'] for r in rows):.0f} s")


if __name__ == "__main__":
    main()
