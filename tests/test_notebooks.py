"""Every notebook in notebooks/ runs top to bottom without error (each checks physics with asserts).

The notebooks are small (coarse dx, about a second of simulated time), but compiling
dominates. Measured on the 2-core CI machine on 2026-12-16 (run alone): quickstart 34 s,
schemes 98 s (7 presets, 7 compiles), calibration 110 s. The quickstart runs in CI; the other
two would take CI past its 20 minutes on a slow day of this machine, so they run under
``-m slow``.
"""

import glob
import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NOTEBOOKS = sorted(glob.glob(os.path.join(ROOT, "notebooks", "*.ipynb")))


def test_notebooks_are_found():
    names = {os.path.basename(p) for p in NOTEBOOKS}
    assert {"calibration.ipynb", "quickstart.ipynb", "schemes.ipynb"} <= names


def test_notebooks_are_committed_without_outputs():
    nbformat = pytest.importorskip("nbformat")
    for path in NOTEBOOKS:
        nb = nbformat.read(path, as_version=4)
        for cell in nb.cells:
            if cell.cell_type == "code":
                assert not cell.outputs and cell.execution_count is None, f"{path}: clear the outputs"


IN_CI = {"quickstart.ipynb"}


@pytest.mark.parametrize("path", [
    p if os.path.basename(p) in IN_CI else pytest.param(p, marks=pytest.mark.slow)  # CI budget: README *Tests*
    for p in NOTEBOOKS], ids=os.path.basename)
def test_notebook_executes(path, tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()  # raises CellExecutionError (with the cell and traceback) on any error
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
