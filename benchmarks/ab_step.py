"""A/B of the step between two commits, in one process: is this change faster?

The CI VM's speed drifts 2x within minutes and between days (``docs/development.md``), so
two timings taken one after the other, or on two days, do not compare. This script
exports the package of each revision (``git archive``) under its own name
(``mpsjax_a``, ``mpsjax_b``), builds the same scene and step with each, and times
``--steps``-step ``lax.scan`` calls of both in turn, ``--rounds`` rounds: a slow spell
hits both. It reports the fastest and the median call per step and the ratio of each.

    python benchmarks/ab_step.py 9545cfc HEAD --scene standing-wave --dx 0.01 --dt 1e-3
    python benchmarks/ab_step.py 9545cfc HEAD --schemes EC --out benchmarks/results/ab_step_ec.json
    python benchmarks/ab_step.py HEAD HEAD --scene solitary-wave --dx 0.005 --scene-options length=10.5 \
        --a-config dtype=float64,cg_tol=1e-8 --b-config dtype=float32,cg_tol=1e-6

``--a-config`` / ``--b-config`` set ``Config`` fields of one side (two settings of one
revision); ``--scene-options`` the scene's.

Writes ``--out`` (default ``benchmarks/results/ab_step.json``; rows are appended per run).
"""

from __future__ import annotations

import argparse
import importlib
import io
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time

import numpy as np

import jax
jax.config.update("jax_enable_x64", True)  # the float64 default needs it; mpsjax leaves it to the program

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from speed_vs_error import machine_info  # noqa: E402


def extract(revision: str, root: str) -> str:
    """The ``mpsjax`` package of ``revision`` under ``root``; its commit hash."""
    commit = subprocess.run(["git", "rev-parse", revision], capture_output=True, text=True, check=True,
                            cwd=HERE).stdout.strip()
    archive = subprocess.run(["git", "archive", commit, "mpsjax"], capture_output=True, check=True,
                             cwd=os.path.dirname(HERE)).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(root, filter="data")
    return commit


def export(revision: str, name: str, root: str) -> str:
    """The ``mpsjax`` package of ``revision`` as the package ``name`` under ``root`` (two
    revisions in one process); its commit hash."""
    commit = extract(revision, root)
    os.rename(os.path.join(root, "mpsjax"), os.path.join(root, name))
    for folder, _, files in os.walk(os.path.join(root, name)):  # absolute self-imports
        for f in files:
            if f.endswith(".py"):
                path = os.path.join(folder, f)
                with open(path) as fh:
                    text = fh.read()
                with open(path, "w") as fh:
                    fh.write(text.replace("from mpsjax.", f"from {name}.").replace("import mpsjax.", f"import {name}."))
    return commit


def settings(text: str, defaults=None) -> dict:
    """``"key=value,..."`` as a dict, each value of the type of ``defaults``'s field (floats
    without ``defaults``)."""
    out = {}
    for item in filter(None, text.split(",")):
        key, value = item.split("=")
        if defaults is not None and not hasattr(defaults, key):
            sys.exit(f"invalid setting {key!r}: not a field of {type(defaults).__name__}")
        kind = float if defaults is None else type(getattr(defaults, key))
        if kind is bool:
            out[key] = value.lower() in ("1", "true", "yes")
        else:
            out[key] = kind(float(value)) if kind is int else kind(value)
    return out


def timed_scan(package: str, args, config_options: str = ""):
    pk = importlib.import_module(package)
    step_module = importlib.import_module(f"{package}.step")
    scene = pk.scenes.build(args.scene, dx=args.dx, **settings(args.scene_options))
    dt = args.dt or scene.defaults["dt"]
    options = {"schemes": pk.Schemes.parse(args.schemes)} if args.schemes else {}
    options.update(settings(config_options, pk.Config()))
    model = step_module.Model.build(scene, pk.Config(dt=dt, adaptive_dt=False, **options))
    state = model.initial_state(scene)
    params = pk.Params()

    def one(carry, _):
        st, nb = carry
        st, nb, info = model.step(st, nb, params, dt)
        # revisions before 759ec1f flag a crowded packed copy in info.overflow itself
        return (st, nb), (info.cg_iterations, getattr(info, "out_of_slots", info.overflow))

    run = jax.jit(lambda st, nb: jax.lax.scan(one, (st, nb), None, length=args.steps))
    t0 = time.perf_counter()
    carry, _ = jax.block_until_ready(run(state, model.allocate(state)))
    compile_s = time.perf_counter() - t0
    return scene.n, run, carry, compile_s, model.config, scene.l0


def timing(variant: dict) -> dict:
    """The fastest and median time per step (ms) of ``variant["times"]`` (s per step, one
    per call), with its mean CG count and compile time."""
    t = np.asarray(variant["times"])
    return {"fastest_ms": 1e3 * t.min(), "median_ms": 1e3 * float(np.median(t)),
            "cg_iterations_mean": variant["cg"], "compile_s": variant["compile_s"]}


def append_row(path: str, row: dict) -> None:
    """Print ``row`` and append it to the JSON list in ``path``."""
    print(json.dumps(row, indent=1))
    rows = []
    if os.path.exists(path):
        with open(path) as f:
            rows = json.load(f)
    with open(path, "w") as f:
        json.dump(rows + [row], f, indent=1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--scene", default="standing-wave")
    ap.add_argument("--dx", type=float, default=0.01)
    ap.add_argument("--dt", type=float, default=None)
    ap.add_argument("--schemes", default="MPS-HS-HL-ECS-GC-DS", help="preset (default: the CLI's, MPS-HS-HL-ECS-GC-DS)")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=20)
    ap.add_argument("--scene-options", default="", help="scene options, e.g. 'length=10.5'")
    ap.add_argument("--a-config", default="", help="Config fields of side a, e.g. 'dtype=float64,cg_tol=1e-8'")
    ap.add_argument("--b-config", default="", help="Config fields of side b")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "ab_step.json"))
    args = ap.parse_args()
    root = tempfile.mkdtemp(prefix="mpsjax_ab_")
    sys.path.insert(0, root)
    runs = {}
    for label, revision in (("a", args.a), ("b", args.b)):
        commit = export(revision, f"mpsjax_{label}", root)
        options = getattr(args, f"{label}_config")
        particles, run, carry, compile_s, config, l0 = timed_scan(f"mpsjax_{label}", args, options)
        runs[label] = {"revision": revision, "commit": commit, "config": options, "run": run, "carry": carry,
                       "times": [], "compile_s": compile_s}
    for _ in range(args.rounds):
        for r in runs.values():
            t0 = time.perf_counter()
            r["carry"], (iterations, overflow) = jax.block_until_ready(r["run"](*r["carry"]))
            r["times"].append((time.perf_counter() - t0) / args.steps)
            r["cg"] = float(np.mean(np.asarray(iterations)))
            if np.any(np.asarray(overflow)):  # the scan has no reallocation: it would go on with pairs lost
                sys.exit(f"{r['revision']}: the neighbour list overflowed; rerun with a larger capacity_multiplier")
    machine, device = machine_info()
    row = {"date": time.strftime("%Y-%m-%d %H:%M"), "machine": machine, "device": device, "scene": args.scene,
           "dx": args.dx, "scene_options": args.scene_options, "dt": args.dt, "schemes": config.schemes.label, "particles": particles,
           "steps_per_call": args.steps, "rounds": args.rounds}
    for label, r in runs.items():
        row[label] = {"revision": r["revision"], "commit": r["commit"], "config": r["config"], **timing(r)}
    # both sides ran the same steps from the same state: how far apart they ended (0: the same to the bit)
    row["steps_run"] = args.steps * (args.rounds + 1)
    row["max_position_difference_l0"] = float(np.max(np.abs(np.asarray(runs["a"]["carry"][0].position, float)
                                                            - np.asarray(runs["b"]["carry"][0].position, float)))) / l0
    row["speedup_fastest"] = row["a"]["fastest_ms"] / row["b"]["fastest_ms"]
    row["speedup_median"] = row["a"]["median_ms"] / row["b"]["median_ms"]
    append_row(args.out, row)


if __name__ == "__main__":
    main()
