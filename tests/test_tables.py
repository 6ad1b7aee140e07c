"""The docs' results tables are the committed results: regenerating them changes nothing."""

import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_docs_tables_match_the_results_json():
    done = subprocess.run([sys.executable, os.path.join(ROOT, "benchmarks", "tables.py"), "--check"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def _tables(tmp_path, monkeypatch):
    sys.path.insert(0, os.path.join(ROOT, "benchmarks"))
    import tables

    if not tables.history_available():
        import pytest

        pytest.skip("a shallow clone has no history to check staleness against")
    monkeypatch.setattr(tables, "RESULTS", str(tmp_path))
    return tables


def _write(tmp_path, name, payload):
    import json

    (tmp_path / name).write_text(json.dumps(payload))
    return name


def test_a_result_is_stale_once_mpsjax_changed_after_its_commit(tmp_path, monkeypatch):
    """d01743f precedes 8b711c0, which changed mpsjax/ (kernels, scenes) and is not in EQUIVALENT."""
    tables = _tables(tmp_path, monkeypatch)
    name = _write(tmp_path, "old.json", {"provenance": {"commit": "d01743f"}, "runs": [{"x": 1}]})
    assert tables.staleness(name).startswith("stale:")


def test_a_result_of_the_current_code_is_fresh_and_one_without_a_commit_is_unstamped(tmp_path, monkeypatch):
    tables = _tables(tmp_path, monkeypatch)
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    assert tables.staleness(_write(tmp_path, "new.json", {"provenance": {"commit": head}, "rows": [{}]})) == ""
    assert tables.staleness(_write(tmp_path, "none.json", {"runs": [{"x": 1}]})).startswith("unstamped")
    # an older row kept by a later writer is not the writer's: it counts as unstamped
    kept = {"provenance": {"commit": head, "date": "2026-12-25T07:00"}, "runs": [{"date": "2026-12-20"}, {}]}
    assert tables.staleness(_write(tmp_path, "kept.json", kept)) == "1 of 2 rows unstamped"
