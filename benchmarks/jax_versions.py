"""The jax 0.10 -> 0.11 CPU slowdown (issue 25 item 3): a self-contained reproducer.

Round 1 measured the solver's step 1.4-2.2x slower on CPU under jax 0.11.2 (what pip gives
on Python >= 3.12) than under jax 0.10.1. This script times the step's dominant pattern
without importing mpsjax, so that it runs unchanged in a bare venv with only jax and numpy:

* ``pnd_laplacian``: ~10k particles on a jittered 2-D lattice (spacing 1), a padded
  neighbour index array of shape (N, 45) (neighbours within 3.1 spacings, padding = N, as
  jax-md's ``Dense`` format), and a jitted function that gathers neighbour positions and
  values, computes ``w(r) = re/r - 1`` for ``r < re`` and reduces per particle: the
  particle number density (re = 2.1) and a Laplacian-like sum ``sum_j w (phi_j - phi_i)``
  (re = 3.1);
* ``cg30``: a matrix-free product ``A p = d p - sum_j K_ij p_j`` (the PPE's
  ``PoissonOperator``) inside 30 conjugate-gradient iterations in ``lax.fori_loop``
  (matvec, two dot products, three axpys per iteration).

Both run in float64. Each kernel is compiled separately (``lower().compile()`` timed), then
warmed up, then timed as the median of ``--repeats`` calls with ``block_until_ready``.

    python benchmarks/jax_versions.py                 # this interpreter's jax, JSON on stdout
    python benchmarks/jax_versions.py --out f.json    # ... to a file
    python benchmarks/jax_versions.py --compare       # both versions, alternating, in venvs

``--compare`` creates (or reuses) venvs under /tmp: Python 3.11 + jax 0.10.1, Python 3.12 +
the newest jax 0.11.x that pip offers, and Python 3.12 + jax 0.10.1 (a control that tells
the jax version from the Python version), runs this file in each as a separate process,
alternating the versions for ``--rounds`` rounds so that machine drift hits all of them (each
round also runs both versions with ``--xla_cpu_experimental_ynn_fusion_type=``, which turns
off the YNNPACK reduction fusions that jax 0.11's XLA:CPU emits), then runs each version
once more under two other XLA settings (one intra-op thread; the old non-thunk runtime) and
writes ``benchmarks/results/jax_versions.json``.

Finding (docs/development.md, "jax versions"): the slowdown is jax's, not Python's (Python 3.12 + jax
0.10.1 runs as fast as 3.11 + 0.10.1), and it comes from XLA:CPU's YNNPACK fusions: jax 0.11
turns ``reduce_sum`` over the neighbour axis into ``__ynn_fusion`` custom fusions, which
materialise the gathered (N*45) neighbour arrays instead of fusing the gather into the loop.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULT = ROOT / "benchmarks" / "results" / "jax_versions.json"

PY311 = "/root/.pyenv/versions/3.11.7/bin/python"
PY312 = "/root/.pyenv/versions/3.12.1/bin/python"
# name -> (interpreter, pip requirement(s))
ENVS = {
    "py3.11-jax0.10.1": (PY311, ["jax==0.10.1", "jaxlib==0.10.1"]),
    "py3.12-jax0.11": (PY312, ["jax>=0.11,<0.12", "jaxlib>=0.11,<0.12"]),
    "py3.12-jax0.10.1": (PY312, ["jax==0.10.1", "jaxlib==0.10.1"]),
}
BASELINE, NEW = "py3.11-jax0.10.1", "py3.12-jax0.11"

# XLA settings (name -> extra environment). ``no_ynn_fusion`` empties the list of ops that
# XLA:CPU hands to YNNPACK (jax 0.11 offloads reductions there by default; 0.10.1 does not):
# it runs in every round; the others once per version after the rounds.
ROUND_VARIANTS = {"no_ynn_fusion": {"XLA_FLAGS": "--xla_cpu_experimental_ynn_fusion_type="}}
VARIANTS = {
    "one_thread": {
        "XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
    },
    "no_thunk_runtime": {"XLA_FLAGS": "--xla_cpu_use_thunk_runtime=false"},
}


# --------------------------------------------------------------------------- machine facts
def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def cpu_times() -> list[int] | None:
    """The aggregate ``cpu`` line of /proc/stat (user nice system idle iowait irq softirq
    steal ...), in jiffies."""
    try:
        with open("/proc/stat") as f:
            return [int(v) for v in f.readline().split()[1:]]
    except OSError:
        return None


def steal_fraction(before, after) -> float | None:
    if before is None or after is None:
        return None
    delta = [a - b for a, b in zip(after, before)]
    total = sum(delta[:8])  # guest time is already counted in user
    return delta[7] / total if total > 0 else None


# --------------------------------------------------------------------------- the benchmark
def build_problem(n_side: int = 100, jitter: float = 0.1, radius: float = 3.1, m: int = 45,
                  seed: int = 0):
    """Jittered ``n_side x n_side`` lattice and its padded (N, m) neighbour index array."""
    import numpy as np

    rng = np.random.default_rng(seed)
    ii, jj = np.meshgrid(np.arange(n_side), np.arange(n_side), indexing="ij")
    lattice = np.stack([ii.ravel(), jj.ravel()], axis=1)
    n = lattice.shape[0]
    pos = lattice + rng.uniform(-jitter, jitter, size=(n, 2))
    cell = {tuple(c): k for k, c in enumerate(lattice)}
    reach = int(np.ceil(radius + 2 * jitter))
    offsets = [(a, b) for a in range(-reach, reach + 1) for b in range(-reach, reach + 1)]
    idx = np.full((n, m), n, dtype=np.int32)
    most = 0
    for k, c in enumerate(lattice):
        cand = [cell.get((c[0] + a, c[1] + b)) for a, b in offsets]
        cand = np.array([q for q in cand if q is not None and q != k])
        d = np.linalg.norm(pos[cand] - pos[k], axis=1)
        near = cand[d < radius]
        most = max(most, near.size)
        idx[k, : near.size] = near[:m]
    if most > m:
        raise ValueError(f"{most} neighbours exceed capacity {m}")
    return pos, idx, most


def run_benchmark(repeats: int, warmup: int, cg_iterations: int) -> dict:
    import numpy as np

    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import jaxlib

    stat0 = cpu_times()
    t_start = time.time()
    pos_np, idx_np, most = build_problem()
    n, m = idx_np.shape
    pos = jnp.asarray(pos_np, dtype=jnp.float64)
    idx = jnp.asarray(idx_np)
    phi = jnp.asarray(np.sin(pos_np[:, 0] / 7.0) * np.cos(pos_np[:, 1] / 5.0))

    def weight(r, re):
        inside = r < re
        r_safe = jnp.where(inside, r, re)
        return jnp.where(inside, re / r_safe - 1.0, 0.0)

    def pair_geometry(position, nbr):
        present = nbr < position.shape[0]
        j = jnp.where(present, nbr, 0)
        dx = position[j] - position[:, None, :]
        r2 = jnp.sum(dx * dx, axis=-1)
        valid = present & (r2 > 0)
        r = jnp.where(valid, jnp.sqrt(jnp.where(valid, r2, 1.0)), 1e9)
        return j, r

    @jax.jit
    def pnd_laplacian(position, nbr, values):
        j, r = pair_geometry(position, nbr)
        pnd = jnp.sum(weight(r, 2.1), axis=1)
        w = weight(r, 3.1)
        lap = jnp.sum(w * (values[j] - values[:, None]), axis=1)
        return pnd, lap

    @jax.jit
    def cg30(position, nbr, b):
        j, r = pair_geometry(position, nbr)
        coupling = weight(r, 3.1)
        diagonal = jnp.sum(coupling, axis=1) + 1.0  # SPD: diagonally dominant

        def matvec(p):
            return diagonal * p - jnp.sum(coupling * p[j], axis=1)

        x0 = jnp.zeros_like(b)
        r0 = b - matvec(x0)
        init = (x0, r0, r0, jnp.vdot(r0, r0))

        def body(_, carry):
            x, res, d, rr = carry
            ad = matvec(d)
            step = rr / jnp.vdot(d, ad)
            x = x + step * d
            res = res - step * ad
            rr_new = jnp.vdot(res, res)
            d = res + (rr_new / rr) * d
            return x, res, d, rr_new

        x, res, _, rr = jax.lax.fori_loop(0, cg_iterations, body, init)
        return x, jnp.sqrt(rr)

    kernels = {"pnd_laplacian": (pnd_laplacian, (pos, idx, phi)),
               "cg30": (cg30, (pos, idx, phi))}
    out = {}
    for name, (fn, args) in kernels.items():
        t0 = time.perf_counter()
        compiled = fn.lower(*args).compile()
        compile_s = time.perf_counter() - t0
        for _ in range(warmup):
            jax.block_until_ready(compiled(*args))
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(compiled(*args))
            times.append(time.perf_counter() - t0)
        q = statistics.quantiles(times, n=4)
        out[name] = {
            "compile_s": compile_s,
            "median_ms": 1e3 * statistics.median(times),
            "min_ms": 1e3 * min(times),
            "q1_ms": 1e3 * q[0],
            "q3_ms": 1e3 * q[2],
            "calls": repeats,
        }
    _, res = cg30(pos, idx, phi)
    stat1 = cpu_times()
    return {
        "python": platform.python_version(),
        "jax": jax.__version__,
        "jaxlib": jaxlib.__version__,
        "backend": jax.default_backend(),
        "devices": [str(d) for d in jax.devices()],
        "cpu_model": cpu_model(),
        "cpu_count": os.cpu_count(),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "particles": int(n),
        "slots": int(m),
        "max_neighbours": int(most),
        "cg_iterations": cg_iterations,
        "cg_residual_norm": float(res),
        "kernels": out,
        "wall_s": time.time() - t_start,
        "steal_fraction": steal_fraction(stat0, stat1),
        "loadavg_1min": os.getloadavg()[0],
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }


# --------------------------------------------------------------------------- --compare
def venv_python(name: str) -> Path:
    return Path("/tmp") / f"mpsjax-jaxbench-{name}" / "bin" / "python"


def ensure_venv(name: str) -> Path:
    interpreter, reqs = ENVS[name]
    py = venv_python(name)
    if not py.exists():
        subprocess.run([interpreter, "-m", "venv", str(py.parent.parent)], check=True)
    probe = subprocess.run([str(py), "-c", "import jax, numpy"], capture_output=True)
    if probe.returncode != 0:
        subprocess.run([str(py), "-m", "pip", "install", "-q", *reqs, "numpy"], check=True)
    return py


def run_child(py: Path, args, extra_env=None) -> dict:
    env = dict(os.environ)
    env.pop("XLA_FLAGS", None)
    env["JAX_PLATFORMS"] = "cpu"
    env.update(extra_env or {})
    cmd = [str(py), str(Path(__file__).resolve()), "--repeats", str(args.repeats),
           "--warmup", str(args.warmup), "--cg-iterations", str(args.cg_iterations)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd="/tmp")
    if proc.returncode != 0:
        return {"error": (proc.stderr or proc.stdout)[-1500:], "returncode": proc.returncode}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def compare(args) -> dict:
    stat0 = cpu_times()
    load0 = os.getloadavg()[0]
    names = list(ENVS) if not args.no_control else [BASELINE, NEW]
    pythons = {name: ensure_venv(name) for name in names}
    runs = []

    def measure(name, variant, extra, rnd):
        res = run_child(pythons[name], args, extra)
        res.update(env=name, round=rnd, variant=variant)
        runs.append(res)
        k = res.get("kernels", {})
        label = f"round {rnd} {variant}" if rnd is not None else variant
        print(f"{label} {name}: " + (", ".join(f"{kn} {kv['median_ms']:.2f} ms" for kn, kv in k.items())
                                    or res.get("error", "")[-300:]), file=sys.stderr, flush=True)

    for rnd in range(args.rounds):
        order = names if rnd % 2 == 0 else names[::-1]
        configs = [(name, "default", {}) for name in order]
        configs += [(name, v, extra) for v, extra in ROUND_VARIANTS.items()
                    for name in ((BASELINE, NEW) if rnd % 2 == 0 else (NEW, BASELINE))]
        for name, variant, extra in configs:
            measure(name, variant, extra, rnd)
    for variant, extra in VARIANTS.items():
        for name in (BASELINE, NEW):
            measure(name, variant, extra, None)

    summary = {}
    keys = [(name, "default") for name in names]
    keys += [(name, v) for v in ROUND_VARIANTS for name in (BASELINE, NEW)]
    for name, variant in keys:
        ok = [r for r in runs if r["env"] == name and r["variant"] == variant and "kernels" in r]
        if not ok:
            continue
        label = name if variant == "default" else f"{name} {variant}"
        summary[label] = {
            "xla_flags": ok[0]["xla_flags"],
            "python": ok[0]["python"], "jax": ok[0]["jax"], "jaxlib": ok[0]["jaxlib"],
            "median_ms": {k: statistics.median(r["kernels"][k]["median_ms"] for r in ok)
                          for k in ok[0]["kernels"]},
            "per_round_median_ms": {k: [round(r["kernels"][k]["median_ms"], 3) for r in ok]
                                    for k in ok[0]["kernels"]},
            "min_ms": {k: min(r["kernels"][k]["min_ms"] for r in ok) for k in ok[0]["kernels"]},
            "compile_s": {k: statistics.median(r["kernels"][k]["compile_s"] for r in ok)
                          for k in ok[0]["kernels"]},
        }
    ratios = {}
    for label in summary:
        if label != BASELINE and BASELINE in summary:
            ratios[f"{label} / {BASELINE}"] = {
                k: summary[label]["median_ms"][k] / summary[BASELINE]["median_ms"][k]
                for k in summary[BASELINE]["median_ms"]}
            ratios[f"{label} / {BASELINE} (fastest call)"] = {
                k: summary[label]["min_ms"][k] / summary[BASELINE]["min_ms"][k]
                for k in summary[BASELINE]["min_ms"]}
    variants = {}
    for r in runs:
        if r["variant"] in VARIANTS:
            variants.setdefault(r["variant"], {})[r["env"]] = (
                {k: v["median_ms"] for k, v in r["kernels"].items()} if "kernels" in r
                else {"error": r["error"].strip().splitlines()[-1][:300]})
    return {
        "description": "benchmarks/jax_versions.py --compare: median ms per call of the two "
                       "kernels (median over rounds of each run's median)",
        "cpu_model": cpu_model(),
        "cpu_count": os.cpu_count(),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "rounds": args.rounds,
        "repeats_per_run": args.repeats,
        "steal_fraction": steal_fraction(stat0, cpu_times()),
        "loadavg_1min_start_end": [load0, os.getloadavg()[0]],
        "note": "the machine has 2 cores shared with other work: the per-round medians swing up "
                "to 2x with the other core's load (steal stays near 0); compare the median over "
                "rounds and the fastest call, not single rounds",
        "summary": summary,
        "ratios": ratios,
        "xla_variants_median_ms": variants,
        "runs": runs,
    }


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--compare", action="store_true", help="run in the venvs, alternating")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--repeats", type=int, default=50)
    p.add_argument("--warmup", type=int, default=5)
    p.add_argument("--cg-iterations", type=int, default=30)
    p.add_argument("--no-control", action="store_true", help="skip the py3.12 + jax 0.10.1 env")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    if args.compare:
        result = compare(args)
        out = args.out or RESULT
        out.parent.mkdir(parents=True, exist_ok=True)
        if out.exists():  # keep the hand-run solver-step check (docs/development.md, "jax versions")
            old = json.loads(out.read_text())
            if "solver_step_check" in old:
                result["solver_step_check"] = old["solver_step_check"]
        out.write_text(json.dumps(result, indent=2) + "\n")
        print(json.dumps({"summary": result["summary"], "ratios": result["ratios"],
                          "xla_variants_median_ms": result["xla_variants_median_ms"],
                          "steal_fraction": result["steal_fraction"]}, indent=2))
    else:
        result = run_benchmark(args.repeats, args.warmup, args.cg_iterations)
        text = json.dumps(result)
        if args.out:
            args.out.write_text(json.dumps(result, indent=2) + "\n")
        print(text)


if __name__ == "__main__":
    main()
