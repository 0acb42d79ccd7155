"""The command line as a user runs it: a real process."""
from __future__ import annotations

import subprocess
import sys


def _run(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "stiffmill.plugin.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_demo_on_the_example(square_path):
    r = _run("demo", str(square_path), "--dalpha-step-deg", "5")
    assert r.returncode == 0, r.stderr
    assert "F 142.5 N" in r.stdout
    assert "401 k x 73 delta-alpha = 29273 states" in r.stdout
    assert "baseline delta-alpha = 0" in r.stdout and "NOT valid" not in r.stdout


def test_state_command(square_path):
    r = _run("state", str(square_path), "--k", "150", "--dalpha-deg", "30")
    assert r.returncode == 0, r.stderr
    assert "VALID" in r.stdout and "state cost" in r.stdout


def test_bad_input_exits_nonzero_with_one_line(tmp_path):
    bad = tmp_path / "t.json"
    bad.write_text("{}")
    r = _run("demo", str(bad))
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "schema" in r.stderr and str(bad) in r.stderr


def test_plan_writes_outputs_all_or_nothing(square_path, tmp_path):
    import json

    out = tmp_path / "out"
    r = _run("plan", str(square_path), "--out", str(out), "--objective", "mean")
    assert r.returncode == 0, r.stderr
    assert "improvement" in r.stdout
    doc = json.loads((out / "plan.json").read_text())
    assert doc["summary"]["objective"] == "mean" and doc["summary"]["valid_motion"] is True
    rows = (out / "joints.csv").read_text().splitlines()
    assert len(rows) == 402 and rows[0].startswith("k,dalpha_deg,A1_deg")
    before = (out / "plan.json").read_bytes()
    # a failing run (a task that cannot be planned) leaves the previous outputs untouched
    bad = tmp_path / "bad.json"
    task = json.loads(square_path.read_text())
    task["process"]["frame_constraints"]["A"] = {"type": "Fixed", "value_deg": 0}
    bad.write_text(json.dumps(task))
    r = _run("plan", str(bad), "--out", str(out))
    assert r.returncode == 2 and "nothing to plan" in r.stderr
    assert (out / "plan.json").read_bytes() == before
    assert sorted(p.name for p in out.iterdir()) == ["joints.csv", "plan.json"]


def test_write_outputs_is_all_or_nothing(tmp_path):
    import pytest

    from stiffmill.adapters.outputs import write_outputs
    from stiffmill.core.errors import InputError

    (tmp_path / "a.txt").write_text("old")
    with pytest.raises(InputError):
        write_outputs({"a.txt": "new", "../escape.txt": "x"}, tmp_path)
    assert (tmp_path / "a.txt").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]
