"""`mpsjax report` metrics on synthetic records whose answer is known."""

import numpy as np
import pytest

from mpsjax import report
from mpsjax.theory import GoringPaddle, keulegan_ratio

DEPTH, HEIGHT, NU, G = 0.1, 0.03, 1e-6, 9.81


def solitary_record(level_offset: float) -> dict:
    """Gauges at 1..9 m recording sech^2 crests (the target wave's width kappa) whose
    heights decay exactly as Keulegan predicts, riding on a still level raised by
    ``level_offset`` (m), sampled every 1 ms."""
    paddle = GoringPaddle(height=HEIGHT, depth=DEPTH, g=G)
    gauges = [float(x) for x in range(1, 10)]
    t = np.arange(0.0, paddle.passed_time(gauges[-1]) + 0.05, 1e-3)
    data = {
        "attrs": {"scene": "solitary-wave", "status": "completed", "l0": 0.01, "g": G,
                  "params": {"viscosity": NU}, "config": {"schemes": {"label": "synthetic"}},
                  "scene_info": {"depth": DEPTH, "height": HEIGHT, "gauges": gauges}},
        "probes/time": t,
        "frames/time": t[::100], "frames/kind": np.zeros(10, np.int32),
        **{f"solver/{k}": np.ones(3) for k in ("dt", "cg_iterations", "cg_residual", "rebuilds")},
    }
    for x in gauges:
        H = HEIGHT * float(keulegan_ratio(HEIGHT / DEPTH, x - 1.0, DEPTH, nu=NU, g=G))
        crest = 0.5 * paddle.duration + x / paddle.celerity
        # H sech^2(kappa (x - c t)) seen at a fixed gauge, crest at T_p/2 + x/c
        data[f"probes/height_x{x:.3f}"] = DEPTH + level_offset + H / np.cosh(
            paddle.kappa * paddle.celerity * (t - crest)) ** 2
    return data


def test_solitary_decay_against_keulegan_is_one_for_a_keulegan_wave():
    m = report.solitary_wave(solitary_record(level_offset=0.0))
    # 1 ms sampling puts the sampled crest within kappa c dt/2 = 0.003 in phase of the
    # true one: a relative height error below 1e-5
    assert m["decay_vs_keulegan"] == pytest.approx(1.0, abs=1e-3)
    assert m["a_over_h"][0] == pytest.approx(HEIGHT / DEPTH, rel=1e-3)
    assert m["celerity"] == pytest.approx(np.sqrt(G * (DEPTH + HEIGHT)), rel=1e-3)
    # the wave only decays: the largest later crest is the 2 m one, Keulegan's 1 m decay
    expected = float(keulegan_ratio(HEIGHT / DEPTH, 1.0, DEPTH, nu=NU, g=G))
    assert m["crest_growth"] == pytest.approx(expected, rel=1e-3) and m["crest_growth"] < 1


def test_crest_growth_flags_a_spike():
    data = solitary_record(level_offset=0.0)
    paddle = GoringPaddle(height=HEIGHT, depth=DEPTH, g=G)
    t = data["probes/time"]
    spike_time = 0.5 * paddle.duration + 3.0 / paddle.celerity + 0.05  # on the 3 m crest's back
    data["probes/height_x3.000"] = data["probes/height_x3.000"] + 0.5 * HEIGHT * (np.abs(t - spike_time) < 2e-3)
    m = report.solitary_wave(data)
    assert m["crest_growth"] > 1.2  # a noisy surface's maximum, as MPS-HS-HL-ECS's 1.49 at 3 m


def test_still_level_removes_an_expanded_lattice():
    offset = 0.004  # the 0.100 -> 0.104 m rise measured in the dx 0.01 flume before the wave
    m = report.solitary_wave(solitary_record(level_offset=offset))
    # the 0.2 s window before the 1 %-of-H front still holds 0.4 % of H of the wave (the
    # mean of sech^2 over phases 3 to 3 + 0.2 kappa c = 4.1): 1.2e-4 m, 0.0012 in a/h
    assert np.allclose(m["still_level"], DEPTH + offset, atol=1.5e-4)
    assert m["a_over_h"][0] == pytest.approx(HEIGHT / DEPTH + offset / DEPTH, rel=1e-3)
    assert m["a_over_h_above_still"][0] == pytest.approx(HEIGHT / DEPTH, abs=1.5e-3)
    assert m["decay_vs_keulegan_above_still"] == pytest.approx(1.0, abs=2e-3)
    # from the bed, both crests read offset/h higher: the ratio is no longer one
    a1, a9 = (HEIGHT + offset) / DEPTH, (HEIGHT * float(keulegan_ratio(HEIGHT / DEPTH, 8.0, DEPTH, nu=NU, g=G))
                                         + offset) / DEPTH
    biased = a9 / (a1 * float(keulegan_ratio(a1, 8.0, DEPTH, nu=NU, g=G)))
    assert biased > 1.005
    assert m["decay_vs_keulegan"] == pytest.approx(biased, abs=1e-3)


def test_standing_wave_fit_recovers_damping_phase_and_level():
    from mpsjax.theory import StandingWave

    wave = StandingWave(length=1.0, depth=0.5, amplitude=0.05, mode=2, g=G)
    t = np.arange(0.0, 3 * wave.period, 1e-3)
    theory = lambda s: wave.elevation(0.5, s)  # noqa: E731
    # the dx = 0.01 m default preset's fitted values (1.04, 0.175 1/s, +0.4 %, 1.5 mm)
    record = 1.04 * np.exp(-0.175 * t) * theory(1.004 * t) + 0.0015
    fit = report.fit_standing_wave(t, record, theory)
    # an exact model: the fit is limited only by the solver's tolerance
    assert fit["amplitude"] == pytest.approx(1.04, rel=1e-6)
    assert fit["decay_rate"] == pytest.approx(0.175, rel=1e-5)
    assert fit["frequency_ratio"] == pytest.approx(1.004, rel=1e-8)
    assert fit["offset"] == pytest.approx(0.0015, rel=1e-5)
    assert fit["rms_residual"] < 1e-8
