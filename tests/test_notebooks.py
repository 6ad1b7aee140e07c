"""Every notebook in notebooks/ runs top to bottom without error (each checks physics with asserts).

The notebooks are small (coarse dx, about a second of simulated time), but compiling
dominates. Measured on the 2-core CI machine, run alone: quickstart 34 s, schemes 98 s
(7 presets, 7 compiles), calibration 110 s on the Intel Xeon (2026-12-16); 15 s, 38 s and
45 s on the AMD EPYC (2026-12-17). Quickstart and schemes run in CI (the schemes notebook
is also CI's check that the 7 presets run: ``tests/test_schemes.py`` runs them on a tank at
rest under ``-m slow``); the calibration notebook would take CI on the Xeon to about 20 min
(its gradient is checked in CI by ``tests/test_rollouts.py``), so it runs under ``-m slow``.
"""

import glob
import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NOTEBOOKS = sorted(glob.glob(os.path.join(ROOT, "notebooks", "*.ipynb")))


def test_notebooks_are_found():
    names = {os.path.basename(p) for p in NOTEBOOKS}
    assert {"calibration.ipynb", "quickstart.ipynb", "schemes.ipynb"} <= names


def test_committed_notebooks_show_outputs_of_their_current_code():
    """Committed executed (``python benchmarks/run_notebooks.py``): every code cell ran,
    each notebook shows a figure, and no code cell changed after it last ran."""
    import nbformat

    sys.path.insert(0, os.path.join(ROOT, "benchmarks"))
    from run_notebooks import source_hash

    for path in NOTEBOOKS:
        nb = nbformat.read(path, as_version=4)
        name = os.path.basename(path)
        code = [c for c in nb.cells if c.cell_type == "code"]
        assert all(c.execution_count is not None for c in code), f"{name}: run benchmarks/run_notebooks.py"
        images = [o for c in code for o in c.outputs if "image/png" in o.get("data", {})]
        assert images, f"{name}: no figure in the committed outputs"
        recorded = nb.metadata.get("mpsjax", {}).get("source_sha256")
        assert recorded == source_hash(nb), f"{name}: code changed since it ran; rerun benchmarks/run_notebooks.py"


IN_CI = {"quickstart.ipynb", "schemes.ipynb"}


@pytest.mark.parametrize("path", [
    p if os.path.basename(p) in IN_CI else pytest.param(p, marks=pytest.mark.slow)  # CI budget: docs/development.md
    for p in NOTEBOOKS], ids=os.path.basename)
def test_notebook_executes(path, tmp_path, monkeypatch):
    import nbclient  # test dependencies (pyproject [test]): missing means a broken install, not a skip
    import nbformat

    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()  # raises CellExecutionError (with the cell and traceback) on any error
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
