"""Execute the notebooks in place, so that they show their outputs and figures where the
repository is browsed.

    python benchmarks/run_notebooks.py                  # all of notebooks/*.ipynb
    python benchmarks/run_notebooks.py quickstart       # one

Rerun it whenever a notebook or the code it shows changes. Each notebook records in its
metadata (``mpsjax``) the date, the commit it ran on, the CPU, and a hash of its code cells;
``tests/test_notebooks.py`` fails when the committed outputs are missing or when a code
cell changed after the notebook last ran. (CI also executes each notebook from its source,
outputs aside.) Each runs in a temporary folder: the files it writes are not kept.
"""

from __future__ import annotations

import argparse
import datetime
import glob
import hashlib
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
NOTEBOOKS = os.path.join(ROOT, "notebooks")


def source_hash(nb) -> str:
    """SHA-256 of the code cells' sources, in order (outputs and markdown excluded)."""
    text = "\n\x00\n".join(c.source for c in nb.cells if c.cell_type == "code")
    return hashlib.sha256(text.encode()).hexdigest()


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def execute(path: str, timeout: int = 600) -> float:
    import nbclient
    import nbformat

    from speed_vs_error import machine_info

    nb = nbformat.read(path, as_version=4)
    os.environ.pop("MPLBACKEND", None)  # the kernel's inline backend embeds the figures
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as work:
        nbclient.NotebookClient(nb, timeout=timeout, kernel_name="python3",
                                resources={"metadata": {"path": work}}).execute()
    wall = time.perf_counter() - start
    nb.metadata["mpsjax"] = {
        "executed": datetime.datetime.now().isoformat(timespec="minutes"),
        "commit": _commit(),
        "cpu": machine_info()[0]["cpu"],
        "wall_time_s": round(wall, 1),
        "source_sha256": source_hash(nb),
    }
    nbformat.write(nb, path)
    return wall


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="notebook names without .ipynb (default: all)")
    args = ap.parse_args(argv)
    paths = ([os.path.join(NOTEBOOKS, f"{n}.ipynb") for n in args.names] if args.names
             else sorted(glob.glob(os.path.join(NOTEBOOKS, "*.ipynb"))))
    for path in paths:
        wall = execute(path)
        print(f"{os.path.relpath(path, ROOT)}: executed in {wall:.0f} s")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, HERE)
    sys.exit(main())
