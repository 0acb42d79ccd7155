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
    assert "mechanistic mean force" in r.stdout and "cross-feed" in r.stdout
    assert "401 k x 73 delta-alpha = 29273 states" in r.stdout
    assert "baseline delta-alpha = 0" in r.stdout and "NOT valid" not in r.stdout


def test_state_command(square_path):
    r = _run("state", str(square_path), "--k", "150", "--dalpha-deg", "30")
    assert r.returncode == 0, r.stderr
    assert "VALID" in r.stdout and "state cost" in r.stdout
    assert "process part" in r.stdout and "weight part" in r.stdout and "contour" in r.stdout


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
    assert "best constant heading" in r.stdout or "constant heading" in r.stdout
    doc = json.loads((out / "plan.json").read_text())
    assert doc["summary"]["objective"] == "mean" and doc["summary"]["valid_motion"] is True
    assert doc["summary"]["compliance_units"] == "N.mm/deg" and doc["summary"]["force_model"] == "mechanistic"
    assert doc["summary"]["improvement_against"] == "constant_heading"
    rows = (out / "joints.csv").read_text().splitlines()
    assert len(rows) == len(doc["rmp_path"]) + 1 and rows[0].startswith("k,dalpha_deg,A1_deg")
    before = (out / "plan.json").read_bytes()
    # a failing run (a task that cannot be planned) leaves the previous outputs untouched
    bad = tmp_path / "bad.json"
    task = json.loads(square_path.read_text())
    task["process"]["frame_constraints"]["A"] = {"type": "Fixed", "value_deg": 0}
    bad.write_text(json.dumps(task))
    r = _run("plan", str(bad), "--out", str(out))
    assert r.returncode == 2 and "nothing to plan" in r.stderr
    assert (out / "plan.json").read_bytes() == before
    assert sorted(p.name for p in out.iterdir()) == ["costmap.png", "deviation.png", "joints.csv", "plan.json",
                                                     "task.dat", "task.src"]


def test_write_outputs_is_all_or_nothing(tmp_path):
    import pytest

    from stiffmill.adapters.outputs import write_outputs
    from stiffmill.core.errors import InputError

    (tmp_path / "a.txt").write_text("old")
    with pytest.raises(InputError):
        write_outputs({"a.txt": "new", "../escape.txt": "x"}, tmp_path)
    assert (tmp_path / "a.txt").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


def test_plan_an_aml_project_end_to_end(tmp_path):
    """stiffmill plan on the bundled AML project: all outputs, and the KRL poses are the plan's TCP frames."""
    import json
    import re
    from pathlib import Path

    import numpy as np

    from stiffmill.adapters.krl import parse_e6pos
    from stiffmill.core.frames import euler_zyx

    project = Path(__file__).resolve().parents[2] / "examples" / "square" / "square.aml"
    out = tmp_path / "out"
    r = _run("plan", str(project), "--out", str(out))
    assert r.returncode == 0, r.stderr
    names = sorted(p.name for p in out.iterdir())
    assert names == ["costmap.png", "deviation.png", "joints.csv", "plan.json", "square.dat", "square.src"]
    for png in ("costmap.png", "deviation.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads((out / "plan.json").read_text())
    frames = np.array(doc["tcp_frames"])
    dat = (out / "square.dat").read_text()
    points = dict(re.findall(r"DECL E6POS (XP\d+)=(\{[^}]*\})", dat))
    assert len(points) == len(frames)
    for i, t in enumerate(frames):
        p = parse_e6pos(points[f"XP{i + 1}"])
        np.testing.assert_allclose([p["X"], p["Y"], p["Z"]], t[:3, 3], atol=1e-3)  # mm, printed to 0.1 um
        r_krl = euler_zyx(*np.radians([p["A"], p["B"], p["C"]]))
        np.testing.assert_allclose(r_krl, t[:3, :3], atol=1e-5)
        assert p["S"] == doc["configuration"]["status"]
    src = (out / "square.src").read_text()
    assert src.count("LIN XP") == len(frames) and "$VEL.CP = 0.005" in src
    assert "DEF SQUARE( )" in src and src.rstrip().endswith("END")
    tool = parse_e6pos(re.search(r"DECL FRAME SM_TOOL=(\{[^}]*\})", dat).group(1))
    np.testing.assert_allclose([tool["X"], tool["Y"], tool["Z"]], np.array(doc["flange_to_tcp"])[:3, 3], atol=1e-3)
    assert "constant heading" in r.stdout and "baseline: stops at corners" in r.stdout


def test_inspect_command(tmp_path):
    from pathlib import Path

    project = Path(__file__).resolve().parents[2] / "examples" / "square" / "square.aml"
    r = _run("inspect", str(project))
    assert r.returncode == 0 and "milling task: Paper square" in r.stdout
    bad = tmp_path / "x.aml"
    bad.write_text("<CAEXFile><oops></CAEXFile>")
    r = _run("inspect", str(bad))
    assert r.returncode == 2 and "not well-formed" in r.stderr and r.stderr.count("\n") == 1


def test_plan_a_zipped_project(tmp_path):
    from pathlib import Path

    from stiffmill.plugin.protocol import zip_project

    project = Path(__file__).resolve().parents[2] / "examples" / "square" / "square.aml"
    amlx = tmp_path / "square.amlx"
    amlx.write_bytes(zip_project(project))
    r = _run("plan", str(amlx), "--out", str(tmp_path / "out"), "--objective", "max")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out" / "square.src").is_file()
    bad = tmp_path / "bad.amlx"
    bad.write_bytes(b"PK\x03\x04 not really a zip")
    r = _run("plan", str(bad), "--out", str(tmp_path / "out2"))
    assert r.returncode == 2 and "not a zip archive" in r.stderr
