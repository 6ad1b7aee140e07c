"""Command line: ``mpsjax run | calibrate | report | plot | xdmf``.

``mpsjax run SCENE --help`` lists the scene's own options (generated from the scene
builder's signature) beside the solver options, each with its default.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import math
import os
import sys



def _solver_options(parser: argparse.ArgumentParser) -> None:
    from .config import DEFAULT_PRESET, DS_FORMS, GRADIENTS, Config, Params
    from .kernels import KERNELS

    c = Config()
    g = parser.add_argument_group("solver")
    g.add_argument("--schemes", default=DEFAULT_PRESET,  # Config()'s: one default for Python and the CLI
                   help=f"preset name (EC: the energy-conserving projection; WC: the explicit weakly compressible step), comma list of HS,HL,ECS,GC,DS,WEND, "
                        f"'all' or 'none' (default {DEFAULT_PRESET})")
    g.add_argument("--hl-form", default="normalised", choices=["normalised", "published"])
    g.add_argument("--kernel", default=None, choices=list(KERNELS),
                   help="weight function (default: the preset's; WEND in --schemes is 'wendland', Wendland C2)")
    g.add_argument("--gradient", default=None, choices=list(GRADIENTS), help="(default: the preset's; pmin)")
    g.add_argument("--ds-form", default=None, choices=list(DS_FORMS),
                   help="DS applied as a displacement ('position', default) or as a velocity kick ('velocity')")
    g.add_argument("--shifting", action="store_true", help="particle shifting after each step")
    g.add_argument("--mixed-source", action="store_true", help="with HS: add the PND-error term (mixed source)")
    g.add_argument("--no-collision", action="store_true", help="disable the collision model")
    g.add_argument("--no-clamp", action="store_true", help="keep negative pressures")
    g.add_argument("--t-end", type=float, default=None, help="end time, s (default: the scene's)")
    g.add_argument("--output-every", type=float, default=None, help="frame interval, s (default: the scene's)")
    g.add_argument("--dt", type=float, default=None, help="maximum time step, s (default: the scene's)")
    g.add_argument("--fixed-dt", action="store_true", help="do not adapt dt to the CFL condition")
    g.add_argument("--seed-settings", action="store_true",
                   help="the seed study's time step (standing-wave, solitary-wave) and the solver's float64 and CG "
                        "tolerance 1e-8 instead of the scene's defaults, to reproduce the study exactly")
    g.add_argument("--budget", action="store_true",
                   help="record the energy budget per mechanism (HDF5 group budget/)")
    for f in dataclasses.fields(Config):
        if f.name in ("schemes", "dt", "adaptive_dt", "t_end", "output_every", "dt_min", "budget"):
            continue
        default = getattr(c, f.name)
        kind = dict(action=argparse.BooleanOptionalAction) if isinstance(default, bool) else dict(type=type(default))
        g.add_argument("--" + f.name.replace("_", "-"), default=None, help=f"(default {default})", **kind)
    p = Params()
    g = parser.add_argument_group("differentiable parameters")
    for f in dataclasses.fields(Params):
        g.add_argument("--" + f.name.replace("_", "-"), type=float, default=None,
                       help=f"(default {getattr(p, f.name)})")


def _scene_options(parser: argparse.ArgumentParser, scene: str) -> None:
    from . import scenes

    g = parser.add_argument_group(f"scene '{scene}'")
    for name, param in scenes.options(scene).items():
        flag = "--" + name.replace("_", "-")
        g.add_argument(flag, type=type(param.default), default=param.default, dest=f"scene_{name}",
                       help=f"(default {param.default})")


def _parse(parser: argparse.ArgumentParser, argv: list[str]) -> tuple[argparse.Namespace, dict]:
    """Add the solver options and the options of the scene named on the command line
    (read before the full parse), parse, and return the arguments and the scene options."""
    from . import scenes

    _solver_options(parser)
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("scene", nargs="?")
    given = pre.parse_known_args(argv)[0].scene
    if given in scenes.SCENES:
        _scene_options(parser, given)
    args = parser.parse_args(argv)
    for key, value in vars(args).items():  # nan and inf by name, not by the traceback of whatever uses them
        if isinstance(value, float) and not math.isfinite(value):
            name = key[len("scene_"):] if key.startswith("scene_") else key
            print(f"{parser.prog}: error: invalid {name}: must be a finite number, got {value}", file=sys.stderr)
            sys.exit(2)
    return args, {k[len("scene_"):]: v for k, v in vars(args).items() if k.startswith("scene_")}


def build_config(args, scene, solver_precision: bool = False):
    """The run's ``Config`` and ``Params``: the scene's defaults, then the flags given.
    ``solver_precision`` (and ``--seed-settings``) keep the solver's own float64 and CG
    tolerance 1e-8 instead of a scene's (the solitary wave's float32 / 1e-6): a gradient
    solves the adjoint system at the forward tolerance (docs/numerics.md section 4)."""
    from .config import Config, Params, Schemes

    given = dict(gradient=args.gradient, ds_form=args.ds_form, kernel=args.kernel,  # only the switches given override the preset
                 shifting=args.shifting or None, mixed_source=args.mixed_source or None,
                 collision=False if args.no_collision else None, clamp_negative=False if args.no_clamp else None)
    schemes = Schemes.parse(args.schemes, hl_form=args.hl_form, **{k: v for k, v in given.items() if v is not None})
    values = {k: v for k, v in scene.defaults.items()}
    if schemes.method == "weakly-compressible":
        values.pop("dt", None)  # the scene's step is the semi-implicit one's; WC takes its acoustic limit
    if args.seed_settings:
        if "seed_dt" not in scene.info:
            raise ValueError(f"invalid seed_settings: the scene '{scene.name}' is not one of the seed study's "
                             f"(standing-wave, solitary-wave), so it has no seed settings")
        if args.dt is not None:
            raise ValueError("invalid dt: --dt and --seed-settings both set the time step; give one")
        values["dt"] = scene.info["seed_dt"]
    if args.seed_settings or solver_precision:
        for key in ("dtype", "cg_tol"):
            values.pop(key, None)
    for key in ("t_end", "output_every", "dt"):
        if getattr(args, key) is not None:
            values[key] = getattr(args, key)
    for f in dataclasses.fields(Config):
        v = getattr(args, f.name, None)
        if f.name not in ("schemes", "dt", "t_end", "output_every", "budget") and v is not None:
            values[f.name] = v
    values["adaptive_dt"] = not args.fixed_dt
    values["budget"] = args.budget
    config = Config(schemes=schemes, **values)
    pvals = {f.name: getattr(args, f.name) for f in dataclasses.fields(Params) if getattr(args, f.name) is not None}
    return config, Params(**pvals)


def cmd_run(argv: list[str]) -> int:
    from . import scenes

    parser = argparse.ArgumentParser(prog="mpsjax run", description="Run a scene and write HDF5.")
    parser.add_argument("scene", choices=sorted(scenes.SCENES), help="scene name")
    parser.add_argument("--out", default=None, help="HDF5 output file (default SCENE.h5)")
    parser.add_argument("--resume", default=None, help="continue a run from the last frame of this file")
    parser.add_argument("--overwrite", action="store_true", help="replace --out if it exists (default: refuse)")
    parser.add_argument("--no-progress", action="store_true")
    args, options = _parse(parser, argv)
    return run_from_args(args, options)


def run_from_args(args, options: dict) -> int:
    from . import io, report, scenes, xdmf
    from .config import ConfigError
    from .simulation import SimulationError, simulate

    try:
        if args.resume:
            frame = io.last_frame(args.resume, args.scene)
            options = frame["scene_options"]
        scene = scenes.build(args.scene, **options)
        config, params = build_config(args, scene)
        if args.resume:
            from .config import Config, Params

            stored = Config.from_dict(frame["config"])
            config = stored.replace(t_end=args.t_end if args.t_end is not None else stored.t_end)
            params = Params(**frame["params"])
    except (ConfigError, ValueError) as exc:
        print(f"mpsjax run: error: {exc}", file=sys.stderr)
        return 2
    out = args.out or args.resume or f"{args.scene}.h5"
    problem = _unwritable(out, args)
    if problem:
        print(f"mpsjax run: error: invalid out: {problem}", file=sys.stderr)
        return 2
    print(f"mpsjax run {args.scene}: {scene.n} particles ({scene.n_fluid} fluid), dx = {scene.l0} m, "
          f"schemes {config.schemes.label}, t_end = {config.t_end} s -> {out}")
    try:
        run = simulate(scene, config, params, out=out, resume=args.resume,
                       progress=False if args.no_progress else None)
    except ConfigError as exc:
        print(f"mpsjax run: error: {exc}", file=sys.stderr)
        return 2
    except SimulationError as exc:
        xdmf.write_xdmf(out)
        print(f"mpsjax run: stopped: {exc}\n  the file {out} keeps everything up to the last good state",
              file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        # simulate() stops at the end of a chunk (a second Ctrl-C at once): the file ends on a frame
        if not os.path.exists(out):
            print("mpsjax run: interrupted before the first chunk was written", file=sys.stderr)
            return 130
        xdmf.write_xdmf(out)
        print(f"mpsjax run: interrupted; {out} keeps every chunk up to the interrupt: continue with "
              f"`mpsjax run {args.scene} --resume {out} --t-end T`", file=sys.stderr)
        return 130
    xdmf.write_xdmf(out)
    st = run.stats
    print(f"  steps {st['steps']}, wall {st['wall_time_s']:.1f} s (compile {st['compile_time_s']:.1f} s), "
          f"{st['particle_steps_per_second']:.3g} particle-steps/s, neighbour reallocations {st['reallocations']} "
          f"(slots {st['capacity']}, packed {st['packed_slots'][0]} and {st['packed_slots'][1]})")
    for line in report.summary_lines(report.report(out)):
        print(line)
    return 0


def _unwritable(out: str, args) -> str | None:
    """Why ``mpsjax run`` cannot write ``out``, or None: its folder is missing, or it is a
    file that the run would replace (a finished run is hours of work; ``--overwrite``
    replaces it, ``--resume`` continues it)."""
    folder = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(folder):
        return f"the folder {os.path.dirname(out) or '.'!r} of {out!r} does not exist (create it first)"
    same_as_resume = args.resume is not None and os.path.abspath(out) == os.path.abspath(args.resume)
    if os.path.exists(out) and not same_as_resume and not getattr(args, "overwrite", False):
        return (f"{out!r} exists; give --overwrite to replace it, --resume {out} to continue it, "
                f"or another --out")
    return None


def cmd_calibrate(argv: list[str]) -> int:
    from . import scenes
    from .calibration import DEFAULT_LOSS, LOSSES, calibrate
    from .config import PARAM_NAMES, ConfigError
    from .simulation import SimulationError

    parser = argparse.ArgumentParser(
        prog="mpsjax calibrate",
        description="Tune coefficients by gradient (Adam, log space) against a built-in loss (the standing "
                    "wave's error against theory, the solitary wave's crest against Keulegan); the rollout "
                    "uses --dt as a fixed step.")
    parser.add_argument("scene", choices=sorted(DEFAULT_LOSS), help="scene (each has a default loss)")
    parser.add_argument("--loss", default=None, choices=sorted(LOSSES),
                        help=f"built-in loss (default: the scene's, {DEFAULT_LOSS})")
    parser.add_argument("--param", action="append", choices=PARAM_NAMES, required=True,
                        help="a coefficient to calibrate (repeat for several)")
    parser.add_argument("--horizon", type=float, required=True, help="training horizon, s")
    parser.add_argument("--iters", type=int, default=20, help="optimiser iterations (default 20)")
    parser.add_argument("--lr", type=float, default=0.05, help="Adam learning rate in log space (default 0.05)")
    parser.add_argument("--validate-horizon", type=float, default=None,
                        help="horizon of the validation run, s (default 3x --horizon)")
    parser.add_argument("--checkpoint", type=int, default=1, help="steps per checkpoint (0: none; default 1)")
    parser.add_argument("--members", type=int, default=1,
                        help="ensemble loss: mean over this many perturbed initial states (default 1)")
    parser.add_argument("--perturbation", type=float, default=0.0,
                        help="std of the members' initial fluid displacements, in particle spacings")
    parser.add_argument("--seed", type=int, default=0, help="random seed of the perturbations (default 0)")
    parser.add_argument("--out", required=True, help="JSON result file")
    args, options = _parse(parser, argv)
    try:
        scene = scenes.build(args.scene, **options)
        args.fixed_dt = True
        config, params = build_config(args, scene, solver_precision=True)
        result = calibrate(scene, config, tuple(args.param), loss=args.loss, params=params, horizon=args.horizon,
                           iters=args.iters, learning_rate=args.lr, validate_horizon=args.validate_horizon,
                           checkpoint=args.checkpoint or None, members=args.members,
                           perturbation=args.perturbation, seed=args.seed)
    except (ConfigError, ValueError) as exc:
        print(f"mpsjax calibrate: error: {exc}", file=sys.stderr)
        return 2
    except SimulationError as exc:
        print(f"mpsjax calibrate: stopped: {exc}", file=sys.stderr)
        return 3
    with open(args.out, "w") as f:
        json.dump({"scene": args.scene, "scene_options": options, "config": config.to_dict(),
                   **result.to_dict()}, f, indent=1)
    print(f"wrote {args.out}")
    return 0


def _parse_vary(texts: list[str], scene: str) -> dict[str, list]:
    """``NAME=V1,V2,...`` (repeatable) -> ``{name: [values]}``; scene options keep their type."""
    from . import scenes
    from .config import ConfigError

    options = scenes.options(scene)
    vary: dict[str, list] = {}
    for text in texts:
        name, sep, values = text.partition("=")
        name = name.strip().replace("-", "_")
        if not sep or not values.strip():
            raise ConfigError("vary", f"expected NAME=V1,V2,..., got {text!r}")
        kind = type(options[name].default) if name in options else float
        try:
            vary[name] = [kind(v) for v in values.split(",") if v.strip()]
        except ValueError:
            raise ConfigError("vary", f"{name}: values must be {kind.__name__}s, got {values!r}") from None
    return vary


def cmd_ensemble(argv: list[str]) -> int:
    from . import report, scenes
    from .config import ConfigError
    from .ensembles import run_ensemble
    from .simulation import SimulationError

    parser = argparse.ArgumentParser(
        prog="mpsjax ensemble",
        description="Run members that differ in Params fields or scene options, together (fixed dt, the "
                    "members spread over the devices); one run file per member and ensemble.json.")
    parser.add_argument("scene", choices=sorted(scenes.SCENES))
    parser.add_argument("--vary", action="append", required=True, metavar="NAME=V1,V2,...",
                        help="a Params field or scene option and its values (repeat: the Cartesian product)")
    parser.add_argument("--devices", type=int, default=None, help="devices to use (default: all of jax.devices())")
    parser.add_argument("--per-device", default="map", choices=["map", "vmap"],
                        help="a device runs its members one after the other (map, default) or batched (vmap)")
    parser.add_argument("--out", required=True, help="output folder (member_NNN.h5, ensemble.json)")
    args, options = _parse(parser, argv)
    import jax

    try:
        vary = _parse_vary(args.vary, args.scene)
        fixed = {k: v for k, v in options.items() if k not in vary}
        args.fixed_dt = True
        config, params = build_config(args, scenes.build(args.scene, **fixed))
        available = jax.devices()
        if args.devices is not None and not 1 <= args.devices <= len(available):
            raise ConfigError("devices", f"{args.devices} requested, {len(available)} available")
        devices = available[:args.devices] if args.devices else available
        print(f"mpsjax ensemble {args.scene}: {len(list(itertools.product(*vary.values())))} members "
              f"on {len(devices)} {devices[0].platform} device(s), schemes {config.schemes.label}, "
              f"dt = {config.dt} s (fixed), t_end = {config.t_end} s -> {args.out}/")
        result = run_ensemble(args.scene, vary, config, params, fixed, args.out, devices, args.per_device)
    except ConfigError as exc:
        print(f"mpsjax ensemble: error: {exc}", file=sys.stderr)
        return 2
    except (SimulationError, ValueError) as exc:
        print(f"mpsjax ensemble: stopped: {exc}", file=sys.stderr)
        return 3
    headline = HEADLINE.get(args.scene, ())
    names = list(vary)
    print(f"  wall {result['wall_time_s']:.1f} s (compile {result['compile_time_s']:.1f} s), "
          f"{result['members_per_second']:.3g} members/s, {result['particle_steps_per_second']:.3g} particle-steps/s")
    print("  " + "  ".join(["member"] + names + ["status", "cg_mean"] + list(headline)))
    for row in result["members"]:
        m = report.report(os.path.join(args.out, row["file"]))
        cells = [f"{row['member']:6d}"] + [f"{row['values'][n]:g}" for n in names] + [
            row["status"].split(":")[0], f"{m['cg_iterations_mean']:.1f}"] + [
            f"{m[h]:.4g}" if m.get(h) is not None else "-" for h in headline]
        print("  " + "  ".join(cells))
    return 0 if all(r["status"] == "completed" for r in result["members"]) else 3


HEADLINE = {"standing-wave": ("rms_error_3T", "fit_3T_decay_rate", "energy_retention_profile"),
            "solitary-wave": ("decay_vs_keulegan", "celerity"),
            "hydrostatic": ("pressure_profile_error_continuum_linf", "kinetic_energy_per_mass_max_late"),
            "dam-break": ("front_speed_max", "energy_rise_max_over_available")}


def cmd_report(argv: list[str]) -> int:
    from . import report

    parser = argparse.ArgumentParser(prog="mpsjax report", description="Metrics of a run against theory.")
    parser.add_argument("file")
    parser.add_argument("--json", action="store_true", help="print all metrics as JSON")
    parser.add_argument("--until", type=float, default=None,
                        help="report the run as it stood at this time, s (e.g. 10 of a 25 s run)")
    args = parser.parse_args(argv)
    if args.until is not None and args.until <= 0:
        parser.error(f"--until must be > 0, got {args.until}")
    metrics = report.report(args.file, until=args.until)
    if args.json:
        print(json.dumps(metrics, indent=1))
    else:
        print("\n".join(report.summary_lines(metrics)))
    return 0


def cmd_plot(argv: list[str]) -> int:
    from . import plot

    parser = argparse.ArgumentParser(prog="mpsjax plot", description="Figures of a run.")
    parser.add_argument("file")
    parser.add_argument("--out", required=True, help="PNG file")
    args = parser.parse_args(argv)
    print(plot.plot(args.file, args.out))
    return 0


def cmd_xdmf(argv: list[str]) -> int:
    from . import xdmf

    return xdmf.main(argv)


COMMANDS = {"run": cmd_run, "ensemble": cmd_ensemble, "calibrate": cmd_calibrate, "report": cmd_report, "plot": cmd_plot, "xdmf": cmd_xdmf}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in COMMANDS:
        print("usage: mpsjax {run,ensemble,calibrate,report,plot,xdmf} ...\n"
              "  run SCENE [options]   run a scene (mpsjax run SCENE --help for its options)\n"
              "  ensemble SCENE --vary NAME=V1,V2 [--devices N] --out DIR   members together\n"
              "  calibrate SCENE [--loss NAME] --param NAME --horizon T --iters N --out FILE.json\n"
              "  report FILE.h5 [--json] [--until T]\n"
              "  plot FILE.h5 --out FIG.png\n"
              "  xdmf FILE.h5 [-o FILE.xdmf]   ParaView sidecar (mpsjax run writes one)")
        return 0 if argv and argv[0] in ("-h", "--help") else 2
    from .io import RunFileError
    from .runtime import configure_jax

    # The command owns its process, so it takes mpsjax's JAX settings (64-bit mode for the
    # float64 default; the jax >= 0.11 CPU flag); the library never sets them by itself.
    configure_jax()
    try:
        return COMMANDS[argv[0]](argv[1:])
    except RunFileError as exc:  # a file given on the command line is not a usable run file
        print(f"mpsjax {argv[0]}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
