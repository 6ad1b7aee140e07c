import json
import subprocess
import sys

import numpy as np
import pytest

ARGS = ["hydrostatic", "--dx", "0.04", "--width", "0.24", "--depth", "0.24", "--t-end", "0.04",
        "--output-every", "0.02", "--no-progress"]


def mpsjax(*args):
    return subprocess.run([sys.executable, "-m", "mpsjax.cli", *args], capture_output=True, text=True, timeout=600)


def test_run_report_and_plot(tmp_path):
    out = str(tmp_path / "h.h5")
    r = mpsjax("run", *ARGS, "--out", out, "--budget")
    assert r.returncode == 0, r.stderr
    assert "particle-steps/s" in r.stdout
    assert "closure error" in r.stdout  # --budget: the report ends with the budget table
    rep = mpsjax("report", out, "--json")
    assert rep.returncode == 0, rep.stderr
    metrics = json.loads(rep.stdout)
    assert metrics["scene"] == "hydrostatic" and metrics["steps"] > 0
    assert abs(metrics["budget"]["closure_error"]) < 1e-9  # round-off (see test_budget)
    png = str(tmp_path / "h.png")
    assert mpsjax("plot", out, "--out", png).returncode == 0
    with open(png, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"


def test_scene_help_lists_scene_options():
    r = mpsjax("run", "dam-break", "--help")
    assert r.returncode == 0
    for flag in ("--column-width", "--dx", "--schemes", "--cg-tol", "--ds-strength", "--resume"):
        assert flag in r.stdout


def test_bad_option_is_a_clear_error(tmp_path):
    r = mpsjax("run", *ARGS, "--re-lap", "0.5", "--out", str(tmp_path / "x.h5"))
    assert r.returncode == 2
    assert "re_lap" in r.stderr


@pytest.mark.slow  # CI budget: see docs/development.md
def test_boolean_and_string_solver_options_reach_the_config(tmp_path):
    import h5py

    out = str(tmp_path / "c.h5")
    r = mpsjax("run", *ARGS, "--out", out, "--no-cg-warm-start", "--cg-preconditioner", "none")
    assert r.returncode == 0, r.stderr
    with h5py.File(out, "r") as f:
        config = json.loads(f.attrs["config"])
    assert config["cg_warm_start"] is False and config["cg_preconditioner"] == "none"


def test_preset_switches_are_kept_unless_given(tmp_path):
    """`--schemes EC` keeps the preset's gradient and clamp (the CLI's defaults do not
    override them); a flag given explicitly does."""
    import h5py

    out = str(tmp_path / "ec.h5")
    r = mpsjax("run", *ARGS, "--out", out, "--schemes", "EC", "--ds-form", "velocity")
    assert r.returncode == 0, r.stderr
    with h5py.File(out, "r") as f:
        schemes = json.loads(f.attrs["config"])["schemes"]
    assert (schemes["ppe"], schemes["gradient"], schemes["clamp_negative"]) == ("projection", "variational", False)
    assert schemes["ds_form"] == "velocity"


def _one_line_error(r, *words):
    """A bad input answers with exit code 2 and one line on stderr naming what is wrong."""
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    for word in words:
        assert word in lines[0], lines[0]


@pytest.fixture
def not_a_run(tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("not a run\n")
    import h5py

    other = tmp_path / "other.h5"  # HDF5, but no run in it
    with h5py.File(other, "w") as f:
        f["x"] = [1.0]
    return str(text), str(other)


def test_report_of_a_missing_file_is_one_line(tmp_path):
    _one_line_error(mpsjax("report", str(tmp_path / "missing.h5")), "missing.h5", "no such file")


def test_plot_and_xdmf_of_a_text_file_are_one_line(not_a_run, tmp_path):
    text, _ = not_a_run
    _one_line_error(mpsjax("plot", text, "--out", str(tmp_path / "x.png")), "notes.txt", "not an HDF5 file")
    _one_line_error(mpsjax("xdmf", text), "notes.txt", "not an HDF5 file")


def test_hdf5_without_a_run_is_one_line(not_a_run):
    _, other = not_a_run
    _one_line_error(mpsjax("report", other), "other.h5", "not an mpsjax run file", "frames/time")


def test_resume_from_a_text_file_is_one_line(not_a_run):
    text, _ = not_a_run
    _one_line_error(mpsjax("run", "dam-break", "--resume", text, "--no-progress"), "notes.txt")


def test_resume_a_run_of_another_scene_is_one_line(tmp_path):
    out = str(tmp_path / "h.h5")
    assert mpsjax("run", *ARGS, "--out", out).returncode == 0
    _one_line_error(mpsjax("run", "dam-break", "--resume", out, "--no-progress"),
                    "scene 'hydrostatic', not 'dam-break'")


@pytest.mark.parametrize("args, words", [
    (("standing-wave", "--dx", "0.5"), ("invalid dx", "needs >= 10")),  # 1 row over the depth
    (("standing-wave", "--amplitude", "0.01", "--dx", "0.02"), ("invalid amplitude", "below the particle spacing")),
    (("solitary-wave", "--dx", "0.05"), ("invalid dx", "needs >= 5")),  # 2 rows over h
])
def test_impossible_resolution_is_one_line(args, words, tmp_path):
    _one_line_error(mpsjax("run", *args, "--out", str(tmp_path / "x.h5")), *words)


@pytest.mark.slow  # CI budget: see docs/development.md (28-48 s in CI's slow spell of 2026-12-24)
def test_ensemble_writes_a_run_file_per_member_and_the_summary(tmp_path):
    """2 DS strengths x 2 amplitudes (a scene option: two groups of two): four ordinary run
    files, each with its own values, that ``mpsjax report`` reads, and ensemble.json."""
    import h5py

    out = tmp_path / "ens"
    r = mpsjax("ensemble", "standing-wave", "--dx", "0.05", "--vary", "ds_strength=0.2,0.5",
               "--vary", "amplitude=0.05,0.1", "--dt", "1e-3", "--t-end", "0.1", "--output-every", "0.05",
               "--out", str(out))
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "ensemble.json").read_text())
    assert [m["values"] for m in summary["members"]] == [
        {"ds_strength": 0.2, "amplitude": 0.05}, {"ds_strength": 0.2, "amplitude": 0.1},
        {"ds_strength": 0.5, "amplitude": 0.05}, {"ds_strength": 0.5, "amplitude": 0.1}]
    assert summary["devices"]["count"] >= 1 and summary["members_per_second"] > 0
    for m in summary["members"]:
        path = str(out / m["file"])
        with h5py.File(path) as f:
            assert json.loads(f.attrs["params"])["ds_strength"] == m["values"]["ds_strength"]
            assert json.loads(f.attrs["scene_options"])["amplitude"] == m["values"]["amplitude"]
            assert f.attrs["status"] == "completed"
            assert np.allclose(f["frames/time"][:], [0.0, 0.05, 0.1])  # a frame per output_every
            assert f["energy/time"].shape[0] == 100  # every fixed step (dt 1e-3) recorded
        rep = mpsjax("report", path, "--json")
        assert rep.returncode == 0, rep.stderr
        assert json.loads(rep.stdout)["steps"] == 100
    assert "member" in r.stdout and "rms_error_3T" in r.stdout  # the summary table


def test_ensemble_rejects_an_unknown_name_in_one_line(tmp_path):
    _one_line_error(mpsjax("ensemble", "standing-wave", "--dx", "0.05", "--vary", "depthh=0.4,0.5",
                           "--out", str(tmp_path / "e")), "invalid vary", "depthh")


@pytest.mark.parametrize("scene, dx, seed_dt", [
    ("standing-wave", 0.01, 2.5e-4),  # the seed digest, 3.1: particle size 0.010 m, maximum time step 2.5e-4 s
    ("solitary-wave", 0.005, 2.5e-4),  # 3.2: particle size 0.0050 m, maximum time step 2.5e-4 s
])
def test_seed_settings_give_the_seed_study_step(scene, dx, seed_dt):
    import argparse

    from mpsjax import Config, cli, scenes

    parser = argparse.ArgumentParser()
    parser.add_argument("scene")
    args, options = cli._parse(parser, [scene, "--dx", str(dx), "--seed-settings"])
    config, _ = cli.build_config(args, scenes.build(scene, **options))
    assert config.dt == seed_dt
    # and the solver's own precision, not the solitary scene's float32 / 1e-6
    assert (config.dtype, config.cg_tol) == (Config().dtype, Config().cg_tol) == ("float64", 1e-8)


@pytest.mark.parametrize("flags, solver_precision, expected", [
    ([], False, ("float32", 1e-6)),  # the solitary scene's PRECISION
    ([], True, ("float64", 1e-8)),  # calibrate: the gradient's adjoint solve keeps the solver's
    (["--dtype", "float32", "--cg-tol", "1e-5"], True, ("float32", 1e-5)),  # flags given still win
])
def test_solitary_precision_is_the_scenes_for_a_run_and_the_solvers_for_a_gradient(flags, solver_precision,
                                                                                    expected):
    import argparse

    from mpsjax import cli, scenes

    parser = argparse.ArgumentParser()
    parser.add_argument("scene")
    args, options = cli._parse(parser, ["solitary-wave", "--dx", "0.02", *flags])
    config, _ = cli.build_config(args, scenes.build("solitary-wave", **options), solver_precision=solver_precision)
    assert (config.dtype, config.cg_tol) == expected


@pytest.mark.parametrize("args, words", [
    (["--seed-settings"], ["seed_settings", "hydrostatic"]),  # not a scene of the seed study
    (["--seed-settings", "--dt", "1e-3"], ["dt", "--seed-settings"]),
])
def test_seed_settings_errors_are_one_line(args, words, tmp_path):
    scene = "hydrostatic" if "--dt" not in args else "standing-wave"
    _one_line_error(mpsjax("run", scene, "--dx", "0.05", *args, "--out", str(tmp_path / "x.h5")), *words)


def test_an_interrupted_run_keeps_its_chunks_and_resumes(tmp_path):
    """Ctrl-C: the run stops at the end of the chunk in flight (frames every 0.5 s here) with
    exit code 130 and a last line naming the resume command; the file keeps every chunk, so
    `--resume` goes on from the last frame."""
    import signal
    import time

    import h5py

    out = str(tmp_path / "i.h5")
    # 600 s of flow (minutes of wall time): still running when the signal comes; chunks of 0.5 s
    # (a fraction of a second of wall time each), so the file is mostly idle when it is polled
    args = ["hydrostatic", "--dx", "0.04", "--width", "0.24", "--depth", "0.24", "--t-end", "600",
            "--output-every", "0.5", "--no-progress"]
    proc = subprocess.Popen([sys.executable, "-m", "mpsjax.cli", "run", *args, "--out", out],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    frames, deadline = 0, time.monotonic() + 300
    while frames < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.5)
        try:
            with h5py.File(out, "r", locking=False) as f:
                frames = len(f["frames/time"])
        except (OSError, KeyError):  # not created yet, or caught mid-write
            pass
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 130, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 2 and "after the chunk in flight" in lines[0] and "--resume" in lines[1], stderr
    with h5py.File(out, "r") as f:
        kept = float(f["frames/time"][-1])
    assert kept >= 0.5 - 1e-9  # at least the frame seen before the interrupt
    r = mpsjax("run", "hydrostatic", "--resume", out, "--t-end", f"{kept + 0.5:.2f}", "--no-progress")
    assert r.returncode == 0, r.stderr
    with h5py.File(out, "r") as f:
        assert float(f["frames/time"][-1]) == pytest.approx(kept + 0.5, abs=1e-9)


@pytest.mark.parametrize("value", ["nan", "inf"])
def test_a_non_finite_number_is_one_line(value, tmp_path):
    _one_line_error(mpsjax("run", "standing-wave", "--dx", value, "--out", str(tmp_path / "x.h5")),
                    "invalid dx", "finite")


def test_an_out_in_a_missing_folder_is_one_line(tmp_path):
    _one_line_error(mpsjax("run", *ARGS, "--out", str(tmp_path / "missing" / "x.h5")), "invalid out", "does not exist")


def test_an_existing_out_is_not_replaced_without_overwrite(tmp_path):
    """A repeated command must not silently replace a finished run (hours of work)."""
    out = tmp_path / "x.h5"
    out.write_bytes(b"a finished run")
    _one_line_error(mpsjax("run", *ARGS, "--out", str(out)), "invalid out", "exists", "--overwrite", "--resume")
    assert out.read_bytes() == b"a finished run"


@pytest.mark.parametrize("scene_name", ["standing-wave", "dam-break"])
def test_python_and_the_command_line_have_one_default(scene_name):
    """`Config()` and `mpsjax run SCENE` give the same solver and, for the scene, the same
    step (docs/scenes.md: "default" is the preset DEFAULT_PRESET at the scene's step)."""
    import argparse

    from mpsjax import Config, cli, scenes

    parser = argparse.ArgumentParser()
    parser.add_argument("scene")
    args, options = cli._parse(parser, [scene_name, "--dx", "0.05"])
    scene = scenes.build(scene_name, **options)
    from_cli, _ = cli.build_config(args, scene)
    from_python = Config().for_scene(scene)
    assert from_python.schemes == from_cli.schemes
    assert from_python.schemes.preset == "MPS-HS-HL-ECS-GC-DS"
    assert from_python.dt == from_cli.dt == scene.defaults["dt"]


def test_wc_takes_its_acoustic_step_and_refuses_a_larger_one_in_one_line(tmp_path):
    import argparse

    from mpsjax import cli, scenes
    from mpsjax.schemes import wc

    parser = argparse.ArgumentParser()
    parser.add_argument("scene")
    args, options = cli._parse(parser, ["standing-wave", "--dx", "0.05", "--schemes", "WC"])
    scene = scenes.build("standing-wave", **options)
    config, _ = cli.build_config(args, scene)
    # the scene's step (the semi-implicit one's) is not WC's: its own limit, 0.2 l0 / c0
    assert config.for_scene(scene).dt == pytest.approx(0.2 * 0.05 / wc.sound_speed(scene, 10.0))
    _one_line_error(mpsjax("run", "standing-wave", "--dx", "0.05", "--schemes", "WC", "--dt", "0.01",
                           "--out", str(tmp_path / "x.h5")), "invalid dt", "limit")
