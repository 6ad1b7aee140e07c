"""What a user of the package meets on import: JAX's configuration left alone, the public
names, and the float64 default's clear error when 64-bit mode is off."""

import subprocess
import sys
import textwrap


def _python(code: str) -> subprocess.CompletedProcess:
    """A fresh interpreter: the test session itself runs with 64-bit mode on (conftest)."""
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=600)


def test_import_leaves_64_bit_mode_off_and_float64_config_says_how_to_switch_it_on():
    r = _python("""
        import jax
        import mpsjax
        assert not jax.config.jax_enable_x64, "import mpsjax switched jax_enable_x64 on"
        scene = mpsjax.scenes.build("hydrostatic", width=0.16, depth=0.16, dx=0.04)
        try:
            mpsjax.simulate(scene, mpsjax.Config(t_end=0.01, output_every=0.01), progress=False)
        except mpsjax.ConfigError as exc:
            assert exc.field == "dtype" and "jax_enable_x64" in str(exc), exc
            print("refused")
    """)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "refused"


def test_float32_runs_with_64_bit_mode_off_and_agrees_with_float64(tmp_path):
    # 400 steps of a small tank (the start-up settling moves it at ~0.06 m/s): float32
    # with the float32 clock ends within 3e-3 l0 of the float64 run (measured 3.3e-4 l0;
    # an error in the float32 path, e.g. a clock that drifts a step, gives >= 1e-2 l0).
    import numpy as np

    import mpsjax

    out = str(tmp_path / "p32.npy")
    r = _python(f"""
        import jax, numpy as np
        import mpsjax
        scene = mpsjax.scenes.build("hydrostatic", width=0.16, depth=0.16, dx=0.04)
        run = mpsjax.simulate(scene, mpsjax.Config(t_end=0.1, output_every=0.05, dtype="float32", cg_tol=1e-6),
                              progress=False)
        assert run.state.position.dtype == np.float32 and run.state.time.dtype == np.float32
        assert abs(float(run.state.time) - 0.1) < 1e-6
        np.save({out!r}, np.asarray(run.state.position))
    """)
    assert r.returncode == 0, r.stderr
    scene = mpsjax.scenes.build("hydrostatic", width=0.16, depth=0.16, dx=0.04)
    run = mpsjax.simulate(scene, mpsjax.Config(t_end=0.1, output_every=0.05), progress=False)
    drift = np.abs(np.load(out) - np.asarray(run.state.position)).max() / scene.l0
    assert drift < 3e-3


def test_function_and_module_names_do_not_hide_each_other():
    import mpsjax
    from mpsjax import calibration, rollouts, simulation

    assert mpsjax.calibrate is calibration.calibrate and callable(mpsjax.calibrate)
    assert mpsjax.simulate is simulation.simulate
    assert mpsjax.rollout is rollouts.rollout
    assert callable(mpsjax.calibration.standing_wave_error)


def test_configure_jax_adds_the_cpu_flag_only_for_jax_0_11_and_keeps_the_users():
    from mpsjax.runtime import YNN_FLAG, recommended_xla_flags

    assert recommended_xla_flags("0.10.1") == []  # XLA aborts on flags it does not know
    assert recommended_xla_flags("0.11.2") == [YNN_FLAG] == recommended_xla_flags("0.12.0.dev20270101")
    r = _python("""
        import os
        os.environ["XLA_FLAGS"] = "--xla_cpu_experimental_ynn_fusion_type=reduce"
        import jax, mpsjax
        mpsjax.configure_jax()
        print(jax.config.jax_enable_x64, os.environ["XLA_FLAGS"])
    """)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["True", "--xla_cpu_experimental_ynn_fusion_type=reduce"]
