"""All 64 scheme combinations on a small hydrostatic tank: compile time, survival, KE.

Writes benchmarks/results/all_combinations.json. The same check is the slow test
``pytest -m slow tests/test_schemes.py``.

    python benchmarks/all_combinations.py
"""

from __future__ import annotations

import itertools
import json
import os
import platform

import numpy as np

import jax

jax.config.update("jax_enable_x64", True)  # the float64 default needs it; mpsjax leaves it to the program

from mpsjax import Config, Schemes, SimulationError, scenes, simulate

HERE = os.path.dirname(os.path.abspath(__file__))


def main() -> None:
    scene = scenes.build("hydrostatic", width=0.24, depth=0.24, dx=0.03)
    mass = scene.rho * scene.l0**2 * scene.n_fluid
    g_h = 9.81 * 0.24
    rows = []
    for bits in itertools.product([False, True], repeat=5):
        for kernel in ("standard", "wendland"):
            schemes = Schemes(**dict(zip(("hs", "hl", "ecs", "gc", "ds"), bits)), kernel=kernel)
            row = {"schemes": schemes.label}
            try:
                run = simulate(scene, Config(dt=2e-3, t_end=0.5, output_every=0.25, schemes=schemes), progress=False)
                ke = float(run.steps["kinetic"].max() / mass)
                row.update(survived=True, reason="", compile_time_s=run.stats["compile_time_s"],
                           run_time_s=run.stats["run_time_s"], kinetic_energy_per_mass_max=ke,
                           bounded=ke < 0.05 * g_h,
                           finite=bool(np.all(np.isfinite(run.frames["position"]))))
            except SimulationError as exc:
                row.update(survived=False, reason=str(exc))
            rows.append(row)
            print(json.dumps(row), flush=True)
    out = os.path.join(HERE, "results", "all_combinations.json")
    machine = {"platform": platform.platform(), "cpus": os.cpu_count()}
    summary = {"combinations": len(rows), "survived": sum(r["survived"] for r in rows),
               "bounded": sum(bool(r.get("bounded")) for r in rows),
               "compile_time_s_mean": float(np.mean([r["compile_time_s"] for r in rows if r["survived"]]))}
    with open(out, "w") as f:
        json.dump({"machine": machine, "case": "hydrostatic 0.24 x 0.24 m, dx 0.03 m, 0.5 s",
                   "summary": summary, "runs": rows}, f, indent=1)
    print(summary)


if __name__ == "__main__":
    main()
