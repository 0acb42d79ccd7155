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
