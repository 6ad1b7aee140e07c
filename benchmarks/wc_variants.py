"""Which elements of the weakly compressible step (`WC`) keep the standing wave: its radius,
its walls, the strength of the pressure diffusion, the kernel. The seed's wave (L 1 m,
d 0.5 m, a 0.05 m, mode 2) at dx 0.02 m to 5 s, one row per variant, with the energy budget
(J/m: what the walls and the integrator add, `pressure`; the elastic energy released,
`elastic`; what the diffusion removes, `pressure_diffusion`), the amplitude decay over the
first three periods and the wave energy kept (`mpsjax report`'s profile form).

    python benchmarks/wc_variants.py                    # every variant of VARIANTS
    python benchmarks/wc_variants.py --only "re 3.1"    # one

Rows are merged into benchmarks/results/wc_variants.json (keyed by variant).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

from common import RESULTS, begin, cpu_counters, row_stamp, steal_fraction, write_result

OUT = os.path.join(RESULTS, "wc_variants.json")
VARIANTS = {  # name: (Config fields, Schemes fields, Params fields)
    "re 2.1": (dict(re_wc=2.1), {}, {}),
    "re 3.1": (dict(re_wc=3.1), {}, {}),
    "re 4.0 (WC)": ({}, {}, {}),
    "re 4.0, dynamic walls": (dict(wc_walls="dynamic"), {}, {}),
    "re 3.1, dynamic walls": (dict(re_wc=3.1, wc_walls="dynamic"), {}, {}),
    "re 4.0, delta 0.03": ({}, {}, dict(pressure_diffusion=0.03)),
    "re 4.0, Wendland C6": ({}, dict(kernel="wendland6"), {}),
    "re 4.0, no diffusion": ({}, dict(pressure_diffusion=False), {}),
    "re 4.0, dt/2": (dict(acoustic_courant=0.1), {}, {}),  # the walls' gain or the integrator's?
}


def run(name: str, dx: float, t_end: float) -> dict:
    import mpsjax
    from mpsjax import report

    config_fields, scheme_fields, param_fields = VARIANTS[name]
    scene = mpsjax.scenes.build("standing-wave", dx=dx)
    config = mpsjax.Config(schemes=mpsjax.Schemes.parse("WC", **scheme_fields), t_end=t_end, output_every=0.02,
                           budget=True, **config_fields)
    row = dict(variant=name, dx=dx, t_end=t_end, particles=int(scene.n), stamp=row_stamp())
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "run.h5")
        start, counters = time.perf_counter(), cpu_counters()
        try:
            result = mpsjax.simulate(scene, config, mpsjax.Params(**param_fields), out=path, progress=False)
            row["status"] = "completed"
        except mpsjax.SimulationError as err:
            row.update(status="failed", error=str(err))
            return row
        finally:
            row.update(wall_s=time.perf_counter() - start, cpu_steal=steal_fraction(counters))
        metrics = report.report(path)
    row.update(dt=result.config.dt, steps=result.stats["steps"],
               particle_steps_per_second=result.stats["particle_steps_per_second"],
               budget={k: float(v[-1]) for k, v in result.budget().items()},
               **{k: metrics.get(k) for k in ("fit_3T_decay_rate", "energy_retention_profile", "fit_3T_frequency_ratio",
                                              "settling_over_l0")})
    t, eta = result.steps["time"], result.steps["gauges"][:, 0]
    period = 2 * np.pi / np.sqrt(9.81 * 2 * np.pi * np.tanh(2 * np.pi * 0.5))
    row["amplitude_per_period"] = [round(float(np.max(np.abs(eta[(t > k * period) & (t <= (k + 1) * period)]))), 4)
                                   for k in range(int(t[-1] / period))]
    return row


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", default=None, help="one variant's name")
    ap.add_argument("--dx", type=float, default=0.02)
    ap.add_argument("--t-end", type=float, default=5.0)
    ap.add_argument("--out", default=OUT)
    args = ap.parse_args()
    results = begin(args.out)
    rows = {r["variant"]: r for r in results.get("rows", [])}
    for name in [args.only] if args.only else VARIANTS:
        rows[name] = run(name, args.dx, args.t_end)
        print(rows[name], flush=True)
        write_result(args.out, {"rows": list(rows.values())})


if __name__ == "__main__":
    main()
