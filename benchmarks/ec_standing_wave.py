"""`EC` on the standing wave against kernel, radius, start lattice, eps and dt: the fast
instrument of the stable-projection issue (dx 0.02 m to 2.5 s answers in minutes).

Each variant is a comma list of ``key=value`` (``kernel``, ``lattice``, ``re_pnd``,
``re_lap``, ``eps`` (projection_stabilisation), ``dt``, ``dx``, ``t_end``, ``budget``,
``collision``);
each row records the wave's ``fit_3T_decay_rate`` (amplitude decay, 1/s), its frequency
ratio to theory, the wave energy kept (settling-proof form), the settling, CG iterations,
and the lattice's long-wave shear stiffness under pressure
(:func:`mpsjax.theory.lattice_stability.shear_stiffness`), with the energy budget when
asked.

    python benchmarks/ec_standing_wave.py "kernel=wendland6,lattice=hex,re_pnd=3.1" "kernel=wendland"

Rows are merged into benchmarks/results/ec_standing_wave.json (keyed by the variant).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time

from common import RESULTS, begin, cpu_counters, row_stamp, steal_fraction, write_result

OUT = os.path.join(RESULTS, "ec_standing_wave.json")
DEFAULTS = dict(kernel="wendland", lattice="square", re_pnd=2.1, re_lap=3.1, eps=0.05, dt=None, dx=0.02,
                t_end=2.5, budget=False, collision=True, preset="EC")
KEYS = ("fit_3T_decay_rate", "fit_3T_frequency_ratio", "rms_error_3T", "energy_retention",
        "energy_retention_profile", "settling_over_l0", "cg_iterations_mean", "cg_iterations_max")


def parse(text: str) -> dict:
    v = dict(DEFAULTS)
    for part in filter(None, (p.strip() for p in text.split(","))):
        key, _, value = part.partition("=")
        if key not in DEFAULTS:
            raise SystemExit(f"unknown key {key!r}; one of {sorted(DEFAULTS)}")
        v[key] = value if key in ("kernel", "lattice", "preset") else (value.lower() in ("1", "true", "yes")
                                                                        if key in ("budget", "collision") else float(value))
    return v


def run(v: dict) -> dict:
    import mpsjax
    from mpsjax import report
    from mpsjax.kernels import Lattice
    from mpsjax.theory.lattice_stability import shear_stiffness

    scene = mpsjax.scenes.build("standing-wave", dx=v["dx"], lattice=v["lattice"])
    schemes = mpsjax.Schemes.parse(v["preset"], kernel=v["kernel"], collision=bool(v["collision"]))
    dt = v["dt"] or scene.defaults["dt"]
    config = mpsjax.Config(schemes=schemes, dt=dt, t_end=v["t_end"], output_every=0.02, dtype="float64",
                           re_pnd=v["re_pnd"], re_lap=v["re_lap"], budget=bool(v["budget"]))
    params = mpsjax.Params(projection_stabilisation=v["eps"])
    row = dict(v, dt=dt, label=schemes.label, particles=int(scene.n), stamp=row_stamp(),
               shear_stiffness=shear_stiffness(v["kernel"], v["re_pnd"], Lattice(v["lattice"])))
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "run.h5")
        start, counters = time.perf_counter(), cpu_counters()
        try:
            mpsjax.simulate(scene, config, params, out=path, progress=False)
            row["status"] = "completed"
        except mpsjax.SimulationError as err:
            row.update(status="failed", error=str(err))
        row["wall_s"] = time.perf_counter() - start
        row["cpu_steal"] = steal_fraction(counters)
        m = report.report(path)
        row.update({k: m.get(k) for k in KEYS})
        if "budget" in m:
            row["budget"] = m["budget"]
    return row


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("variants", nargs="+")
    ap.add_argument("--out", default=OUT)
    args = ap.parse_args()
    rows = {r["variant"]: r for r in begin(args.out).get("rows", [])}
    for text in args.variants:
        v = parse(text)
        key = json.dumps({k: v[k] for k in sorted(v)})
        row = {"variant": key, **run(v)}
        rows[key] = row
        print(json.dumps({k: row[k] for k in ("label", "lattice", "re_pnd", "eps", "dt", "dx", "shear_stiffness",
                                             "status", "wall_s", *KEYS)}), flush=True)
        write_result(args.out, {"rows": list(rows.values())})


if __name__ == "__main__":
    main()
