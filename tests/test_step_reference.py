"""The step reproduces its recorded runs (tests/step_cases.py, tests/data/step_reference.npz).

The record was written before the step became a composition of scheme modules (issue 44);
a refactor must leave every array equal to the last bit on the CPU and jax version that
wrote it (``machine`` in the record: CPU model, a digest of its feature flags, jax).
Elsewhere XLA's code generation rounds differently, and CG, which stops at a relative
residual of 1e-8 (1e-6 in float32), may stop an iteration earlier or later: the check is
then 1e-5 relative to each array's largest value (1e-3 in float32; the pressure's
difference at CG's tolerance is ~1e-7 relative) and CG's counts within 2 a step. A change of
the physics rewrites the record on purpose: ``python tests/step_cases.py --record``.
"""

import numpy as np
import pytest

import step_cases

FAST = ["wave/budget", "wave/EC", "piston/default"]  # the default preset with its budget, EC, a moving wall


@pytest.fixture(scope="module")
def record():
    return np.load(step_cases.RECORD)


def _check(record, name: str, arrays: dict) -> None:
    exact = str(record["machine"]) == step_cases.machine()
    for field, value in arrays.items():
        expected = record[f"{name}:{field}"]
        if exact:
            np.testing.assert_array_equal(value, expected, err_msg=f"{name}:{field}")
        elif field == "cg_iterations":
            np.testing.assert_allclose(value, expected, atol=2, err_msg=f"{name}:{field}")
        else:
            rtol = 1e-3 if value.dtype == np.float32 else 1e-5
            np.testing.assert_allclose(value, expected, rtol=0, atol=rtol * np.max(np.abs(expected)),
                                       err_msg=f"{name}:{field}")


@pytest.mark.parametrize("name", FAST)
def test_a_run_reproduces_its_record(record, name):
    _check(record, name, step_cases.run_case(name))


@pytest.mark.slow  # every variant: ~4 min on 2 cores (docs/development.md)
@pytest.mark.parametrize("name", [n for n in step_cases.cases() if n not in FAST])
def test_every_variant_reproduces_its_record(record, name):
    _check(record, name, step_cases.run_case(name))


def test_a_rollout_gradient_reproduces_its_record(record):
    _check(record, "gradient", step_cases.gradient_case())
