"""Short runs of every step variant, recorded to check a refactor of the step bit for bit.

Each case is a scene and a configuration run for a few steps at a fixed dt through
:func:`mpsjax.simulate` (so the driver is in it too); the record is the final positions,
velocities and pressures, every step's CG count, and the budget where it is on. One
gradient of a :class:`mpsjax.Rollout` is recorded too.

    python tests/step_cases.py --record    # write tests/data/step_reference.npz (before a refactor)
    python tests/step_cases.py --compare   # compare this tree's runs with it, case by case

``tests/test_step_reference.py`` reads the record: equal to the last bit on the CPU and jax
version that wrote it, within round-off elsewhere.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
RECORD = os.path.join(HERE, "data", "step_reference.npz")
STEPS = 12

PRESETS = ["MPS", "MPS-HS", "MPS-HS-HL", "MPS-HS-HL-ECS", "MPS-HS-HL-ECS-GC", "MPS-HS-HL-ECS-GC-DS",
           "MPS-HS-HL-ECS-GC-DS-WEND", "EC"]
SCENES = {"wave": ("standing-wave", dict(dx=0.05), 1e-3), "dam": ("dam-break", dict(dx=0.02), 1e-3)}


def cases() -> dict[str, tuple[str, str, dict, dict]]:
    """name -> (scene key, preset, Schemes overrides, Config overrides)."""
    out = {}
    for scene in SCENES:
        for preset in PRESETS:
            out[f"{scene}/{preset}"] = (scene, preset, {}, {})
        out[f"{scene}/shifting"] = (scene, "MPS-HS-HL-ECS-GC-DS", {"shifting": True}, {})
        out[f"{scene}/mixed-source"] = (scene, "MPS-HS-HL-ECS-GC-DS", {"mixed_source": True}, {})
        # pairs closer than 0.99 l0 that approach: the collision model fires on the first steps
        out[f"{scene}/collision"] = (scene, "MPS-HS", {}, {"collision_distance": 0.99, "budget": True})
        out[f"{scene}/budget"] = (scene, "MPS-HS-HL-ECS-GC-DS", {}, {"budget": True})
        out[f"{scene}/budget-EC"] = (scene, "EC", {}, {"budget": True})
        out[f"{scene}/float32"] = (scene, "MPS-HS-HL-ECS-GC-DS", {}, {"dtype": "float32", "cg_tol": 1e-6})
        out[f"{scene}/velocity-DS-midpoint"] = (scene, "MPS-HS-HL-ECS-GC-DS", {"ds_form": "velocity",
                                                                             "gradient": "midpoint"}, {})
        out[f"{scene}/tic-no-clamp"] = (scene, "MPS-HS-HL", {"gradient": "tic", "clamp_negative": False}, {})
    out["piston/default"] = ("piston", "MPS-HS-HL-ECS-GC-DS", {}, {"budget": True})
    out["piston/EC"] = ("piston", "EC", {}, {})
    return out


def build_scene(key: str):
    from mpsjax import scenes

    if key == "piston":  # a moving wall: the solitary wave's paddle, a short flume
        return scenes.build("solitary-wave", dx=0.02, length=2.0), 1e-3
    name, options, dt = SCENES[key]
    return scenes.build(name, **options), dt


def run_case(name: str) -> dict[str, np.ndarray]:
    import mpsjax

    key, preset, switches, settings = cases()[name]
    scene, dt = build_scene(key)
    config = mpsjax.Config(schemes=mpsjax.Schemes.parse(preset, **switches), dt=dt, adaptive_dt=False,
                           t_end=STEPS * dt, output_every=STEPS * dt, **settings)
    run = mpsjax.simulate(scene, config, progress=False)
    out = {k: np.asarray(run.frames[k][-1]) for k in ("position", "velocity", "pressure")}
    out["cg_iterations"] = np.asarray(run.steps["cg_iterations"])
    if config.budget:
        out["budget"] = np.asarray(run.steps["budget"])
    return out


def gradient_case() -> dict[str, np.ndarray]:
    """d(sum of the final kinetic energy)/d(DS strength, relaxation) over a 6-step rollout."""
    import jax

    import mpsjax

    scene, dt = build_scene("wave")
    config = mpsjax.Config(schemes=mpsjax.Schemes.parse("MPS-HS-HL-ECS-GC-DS"), dt=dt, adaptive_dt=False)
    roll = mpsjax.Rollout.build(scene, config, n_steps=6)

    def loss(params):
        return roll(params).info.kinetic[-1]

    value, grads = jax.value_and_grad(loss)(mpsjax.Params())
    return {"value": np.asarray(value), "ds_strength": np.asarray(grads.ds_strength),
            "relaxation": np.asarray(grads.relaxation)}


def machine() -> str:
    """The CPU model, a digest of its feature flags (XLA's code, and so its rounding,
    depends on them: "AMD EPYC" names several generations) and the jax version."""
    import hashlib

    import jax

    cpu, flags = platform.processor() or platform.machine(), ""
    try:
        with open("/proc/cpuinfo") as f:
            info = f.read().splitlines()
        cpu = next(line.split(":", 1)[1].strip() for line in info if line.startswith("model name"))
        flags = next(line.split(":", 1)[1].strip() for line in info if line.startswith("flags"))
    except (OSError, StopIteration):
        pass
    return f"{cpu} | flags {hashlib.sha1(flags.encode()).hexdigest()[:10]} | jax {jax.__version__}"


def everything(only: str = "") -> dict[str, np.ndarray]:
    """Every case's arrays as ``"case:field"`` (only the cases whose name contains ``only``)."""
    arrays = {}
    for name in cases():
        if only in name:
            for k, v in run_case(name).items():
                arrays[f"{name}:{k}"] = v
    if only in "gradient":
        for k, v in gradient_case().items():
            arrays[f"gradient:{k}"] = v
    return arrays


def main() -> int:
    from mpsjax.runtime import configure_jax

    configure_jax()
    ap = argparse.ArgumentParser()
    ap.add_argument("--record", action="store_true")
    ap.add_argument("--compare", action="store_true")
    ap.add_argument("--only", default="", help="compare only the cases whose name contains this")
    args = ap.parse_args()
    if args.record:
        arrays = everything()
        os.makedirs(os.path.dirname(RECORD), exist_ok=True)
        np.savez_compressed(RECORD, machine=np.asarray(machine()), **arrays)
        print(f"wrote {RECORD}: {len(arrays)} arrays on {machine()}")
        return 0
    if args.compare:
        ref = np.load(RECORD)
        bad = 0
        for name, arr in everything(args.only).items():
            same = np.array_equal(ref[name], arr)
            diff = float(np.max(np.abs(ref[name].astype(float) - arr.astype(float)))) if ref[name].size else 0.0
            if not same:
                bad += 1
            print(f"{'same' if same else 'DIFFERS'} {name} (max |diff| {diff:.3g})")
        return 1 if bad else 0
    ap.print_help()
    return 2


if __name__ == "__main__":
    sys.exit(main())
