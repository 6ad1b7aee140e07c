"""Peak memory of one ``mpsjax run``, two commits in turn: does this change use less?

Each revision's package is extracted (``git archive``, ``ab_step.extract``) to its own
folder and run as its own process (``python -m mpsjax.cli run ...`` with that folder first on
``PYTHONPATH``), the two revisions alternating for ``--rounds`` rounds; ``os.wait4`` gives
each child's own peak resident set size. The run files of the two revisions are compared
frame by frame, so a change that saves memory is also shown to leave the answer alone.

    python benchmarks/peak_rss.py 20ca7ab HEAD --rounds 2 -- solitary-wave --dx 0.005 --length 4 \\
        --t-end 1.0 --dt 1e-3 --output-every 0.005

Writes ``--out`` (default ``benchmarks/results/peak_rss.json``; rows are appended per run).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from ab_step import extract  # noqa: E402
from speed_vs_error import machine_info  # noqa: E402


def peak_rss(root: str, run_args: list[str], out: str) -> tuple[float, str]:
    """Peak RSS (GB) of one CLI run of the package under ``root``, and its summary line."""
    cmd = [sys.executable, "-m", "mpsjax.cli", "run", *run_args, "--out", out, "--no-progress"]
    with tempfile.TemporaryFile("w+") as stdout, tempfile.TemporaryFile("w+") as stderr:
        proc = subprocess.Popen(cmd, env={**os.environ, "PYTHONPATH": root}, stdout=stdout, stderr=stderr, cwd=root)
        _, status, usage = os.wait4(proc.pid, 0)  # this child's own rusage
        proc.returncode = os.waitstatus_to_exitcode(status)
        stdout.seek(0), stderr.seek(0)
        text, errors = stdout.read(), stderr.read()
    if proc.returncode:
        raise RuntimeError(f"{' '.join(cmd)} failed: {errors.strip()[-400:]}")
    summary = next((ln.strip() for ln in text.splitlines() if "particle-steps/s" in ln), "")
    return usage.ru_maxrss / 1e6, summary  # ru_maxrss is in kB on Linux


def same_frames(a: str, b: str) -> bool:
    import h5py

    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        return all(np.array_equal(fa[f"frames/{k}"][()], fb[f"frames/{k}"][()])
                   for k in ("time", "position", "velocity", "pressure"))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--out", default=os.path.join(HERE, "results", "peak_rss.json"))
    argv = sys.argv[1:]
    split = argv.index("--") if "--" in argv else len(argv)
    args, run_args = ap.parse_args(argv[:split]), argv[split + 1:]  # after --: the `mpsjax run` arguments
    machine, device = machine_info()
    with tempfile.TemporaryDirectory() as tmp:
        roots = {}
        for label, rev in (("old", args.old), ("new", args.new)):
            roots[label] = os.path.join(tmp, label)
            os.makedirs(roots[label])
            roots[label + "_commit"] = extract(rev, roots[label])
        peaks = {"old": [], "new": []}
        summaries = {}
        for _ in range(args.rounds):
            for label in ("old", "new"):
                gb, summaries[label] = peak_rss(roots[label], run_args, os.path.join(tmp, f"{label}.h5"))
                peaks[label].append(round(gb, 3))
                print(f"{label} {roots[label + '_commit'][:7]}: peak RSS {gb:.3f} GB; {summaries[label]}", flush=True)
        row = {"old": roots["old_commit"], "new": roots["new_commit"], "run": " ".join(run_args),
               "peak_rss_gb": peaks, "summary": summaries,
               "same_frames": same_frames(os.path.join(tmp, "old.h5"), os.path.join(tmp, "new.h5")),
               "cpu": machine["cpu"], "date": datetime.date.today().isoformat()}
    rows = []
    if os.path.exists(args.out):
        with open(args.out) as f:
            rows = json.load(f)["runs"]
    rows.append(row)
    with open(args.out, "w") as f:
        json.dump({"machine": machine, "device": device, "runs": rows}, f, indent=1)
    print(json.dumps(row))


if __name__ == "__main__":
    main()
