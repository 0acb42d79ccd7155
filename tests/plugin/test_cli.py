"""The command line as a user runs it: a real process."""
from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

PROJECT = Path(__file__).resolve().parents[2] / "examples" / "square" / "square.aml"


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
    assert doc["summary"]["valid_motion"] is True
    assert doc["summary"]["compliance_units"] == "N.mm/deg" and doc["summary"]["force_model"] == "mechanistic"
    assert doc["summary"]["improvement_against"] == "constant_heading"
    # --objective reached the planner: the path is the one the library plans for "mean", not for "max"
    from stiffmill.adapters.task_files import load_task
    from stiffmill.core.planning import PlanOptions, plan_task

    tf = load_task(square_path)
    mean = plan_task(tf.task, tf.configuration, PlanOptions(objective="mean")).path
    worst = plan_task(tf.task, tf.configuration, PlanOptions(objective="max")).path
    assert doc["summary"]["mean_deviation_mm"] == pytest.approx(mean.mean_deviation_mm, rel=1e-9)
    assert mean.mean_deviation_mm != pytest.approx(worst.mean_deviation_mm, rel=1e-6)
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
    assert sorted(p.name for p in out.iterdir()) == ["cell.html", "cell.png", "costmap.npz", "costmap.png", "deviation.png",
                                                     "joints.csv", "plan.json", "task.dat", "task.src"]


def test_write_outputs_is_all_or_nothing(tmp_path):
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
    import numpy as np

    from stiffmill.adapters.krl import parse_e6pos
    from stiffmill.core.frames import euler_zyx

    project = Path(__file__).resolve().parents[2] / "examples" / "square" / "square.aml"
    out = tmp_path / "out"
    r = _run("plan", str(project), "--out", str(out))
    assert r.returncode == 0, r.stderr
    names = sorted(p.name for p in out.iterdir())
    assert names == ["cell.html", "cell.png", "costmap.npz", "costmap.png", "deviation.png", "joints.csv", "plan.json",
                     "square.dat", "square.src"]
    for png in ("costmap.png", "deviation.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads((out / "plan.json").read_text())
    frames = np.array(doc["tcp_frames"])  # the robot base frame
    dat = (out / "square.dat").read_text()
    src = (out / "square.src").read_text()
    points = dict(re.findall(r"DECL POS (XP\d+)=(\{[^}]*\})", dat))
    assert len(points) == len(frames)
    b = parse_e6pos(re.search(r"; BASE_DATA\[1\] = (\{[^}]*\})", src).group(1))  # the part frame: here the world
    base = np.eye(4)
    base[:3, :3], base[:3, 3] = euler_zyx(*np.radians([b["A"], b["B"], b["C"]])), [b["X"], b["Y"], b["Z"]]
    frames = np.linalg.inv(base) @ frames
    for i, t in enumerate(frames):
        p = parse_e6pos(points[f"XP{i + 1}"])
        np.testing.assert_allclose([p["X"], p["Y"], p["Z"]], t[:3, 3], atol=1e-3)  # mm, printed to 0.1 um
        r_krl = euler_zyx(*np.radians([p["A"], p["B"], p["C"]]))
        np.testing.assert_allclose(r_krl, t[:3, :3], atol=1e-5)
        assert p["S"] == doc["configuration"]["status"]
    assert src.count("SPL XP") + src.count("LIN XP") == len(frames) and "$VEL.CP = 0.005" in src
    assert "DEF SQUARE( )" in src and src.rstrip().endswith("END") and "BAS (#INITMOV,0 )" in src
    assert "$TOOL = TOOL_DATA[1]" in src and "$LOAD = LOAD_DATA[1]" in src and "$BASE = BASE_DATA[1]" in src
    tool = parse_e6pos(re.search(r"; TOOL_DATA\[1\] = (\{[^}]*\})", src).group(1))
    np.testing.assert_allclose([tool["X"], tool["Y"], tool["Z"]], np.array(doc["flange_to_tcp"])[:3, 3], atol=1e-3)
    assert "constant heading" in r.stdout and "baseline: stops at corners" in r.stdout


def test_plan_writes_the_robot_program_its_flags_ask_for(tmp_path):
    """--post and the robot program's flags reach the KRL program; a bad one fails before planning, naming it."""
    project = Path(__file__).resolve().parents[2] / "examples" / "square" / "square.aml"
    out = tmp_path / "out"
    r = _run("plan", str(project), "--out", str(out), "--dalpha-step-deg", "5", "--post", "krl", "--tool-no", "3",
             "--base-no", "4", "--load-no", "5", "--spindle-hook", "analog:2:20000", "--coolant-output", "8",
             "--motion", "lin", "--approximation-mm", "0.2", "--safe-height-mm", "30", "--plunge-mm", "1.5")
    assert r.returncode == 0, r.stderr
    src = (out / "square.src").read_text()
    for line in ("  $TOOL = TOOL_DATA[3]", "  $BASE = BASE_DATA[4]", "  $LOAD = LOAD_DATA[5]", "  $ANOUT[2] = 0.05 ;",
                 "  $OUT[8] = TRUE ; coolant on", "  $APO.CDIS = 0.2 ;", "  PTP XSM_SAFE ; 30 mm above",
                 "  LIN XSM_ENTRY ; 1.5 mm above"):
        assert line in src, line
    assert "SPLINE" not in src and " C_DIS" in src
    for bad, words in ((("--tool-no", "0"), "--tool-no = 0: must be a whole number in 1..16"),
                       (("--spindle-hook", "relay"), "--spindle-hook = 'relay': must be none, output:N"),
                       (("--post", "rapid"), "invalid choice: 'rapid'")):
        r = _run("plan", str(project), "--out", str(tmp_path / "o2"), *bad)
        assert r.returncode == 2 and words in r.stderr, r.stderr
        assert not (tmp_path / "o2").exists()


def test_inspect_command(tmp_path):
    project = Path(__file__).resolve().parents[2] / "examples" / "square" / "square.aml"
    r = _run("inspect", str(project))
    assert r.returncode == 0 and "milling task: Paper square" in r.stdout
    bad = tmp_path / "x.aml"
    bad.write_text("<CAEXFile><oops></CAEXFile>")
    r = _run("inspect", str(bad))
    assert r.returncode == 2 and "not well-formed" in r.stderr and r.stderr.count("\n") == 1


def test_plan_a_zipped_project(tmp_path):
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
    assert "BAD_REQUEST" not in r.stderr and r.stderr.count("\n") == 1  # the CLI's error, not the service's
    big = tmp_path / "big.zip"
    with open(big, "wb") as f:
        f.truncate(64 * 1024 * 1024 + 1)  # sparse: refused by its size, never read
    r = _run("plan", str(big), "--out", str(tmp_path / "out3"))
    assert r.returncode == 2 and "over the 67108864 byte limit" in r.stderr and r.stderr.count("\n") == 1


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_request_on_a_broken_project_fails_locally_as_plan_does(tmp_path):
    """No service runs at the endpoint: the broken project is found before any connection is tried."""
    from stiffmill.plugin.protocol import zip_project

    nowhere = f"tcp/127.0.0.1:{_free_port()}"
    copy = tmp_path / "p"
    shutil.copytree(PROJECT.parent, copy)
    amlx = tmp_path / "p.amlx"
    amlx.write_bytes(zip_project(copy / "square.aml"))
    (copy / "square_workpiece.stl").unlink()
    corrupt = tmp_path / "c.amlx"
    data = amlx.read_bytes()
    i = data.index(b"square_workpiece.stl") + 60
    corrupt.write_bytes(data[:i] + bytes([data[i] ^ 0xFF]) + data[i + 1:])
    for project, expect in ((copy / "square.aml", "square_workpiece.stl, which does not exist"),
                            (corrupt, "c.amlx: ")):
        plan = _run("plan", str(project), "--out", str(tmp_path / "o1"))
        req = _run("request", str(project), "--out", str(tmp_path / "o2"), "--connect", nowhere)
        assert plan.returncode == req.returncode == 2, (plan.stderr, req.stderr)
        assert expect in plan.stderr and plan.stderr.count("\n") == 1
        assert req.stderr == plan.stderr
    assert not (tmp_path / "o2").exists()


def test_request_without_a_service_exits_3(tmp_path):
    out = tmp_path / "out"
    r = _run("request", str(PROJECT), "--out", str(out), "--connect", f"tcp/127.0.0.1:{_free_port()}", timeout=60)
    assert r.returncode == 3 and "cannot reach the planner service" in r.stderr and r.stderr.count("\n") == 1
    assert not out.exists()


def test_request_help_documents_its_exit_codes():
    r = _run("request", "--help")
    assert r.returncode == 0
    text = " ".join(r.stdout.split())
    assert "0 the plan was written" in text and "2 bad input" in text and "3 service error" in text


def test_import_warnings_are_shown_and_recorded_in_plan_json(tmp_path):
    import json
    import shutil
    from pathlib import Path

    src = Path(__file__).resolve().parents[2] / "examples" / "square"
    for f in src.iterdir():
        if f.suffix in (".aml", ".stl", ".urdf", ".xml"):
            shutil.copy(f, tmp_path / f.name)
    aml = tmp_path / "square.aml"
    text = aml.read_text()
    # an attribute the importer does not know, next to a known one: a warning, not an error
    text = text.replace('<Attribute Name="ToolDiameter"', '<Attribute Name="Coolant" AttributeDataType="xs:string">'
                        '<Value>flood</Value></Attribute><Attribute Name="ToolDiameter"', 1)
    aml.write_text(text)
    r = _run("plan", str(aml), "--out", str(tmp_path / "out"))
    assert r.returncode == 0, r.stderr
    assert "stiffmill: warning:" in r.stderr and "Coolant" in r.stderr
    doc = json.loads((tmp_path / "out" / "plan.json").read_text())
    assert any("Coolant" in w for w in doc["warnings"])


def test_bad_toolpath_options_and_files_are_named_as_the_user_wrote_them(tmp_path):
    """The command line's own checks: --part-frame and --feed-mm-min as written, a misspelt key of the
    process file said before the error it explains, a file of an unknown suffix said to be one; exit 2, no
    output folder."""
    nc = tmp_path / "rect.nc"
    nc.write_text((Path(__file__).resolve().parents[1] / "data" / "rect.nc").read_text())
    typo = tmp_path / "typo.process.json"
    typo.write_text('{"schema": "stiffmill.process/1", "depht_of_cut_mm": 1, "teeth": 4, "tool_diameter_mm": 8}')
    txt = tmp_path / "rect.txt"
    txt.write_text(nc.read_text())
    base = ["--depth-mm", "1", "--teeth", "4", "--tool-diameter-mm", "8"]
    cases = [([str(nc), "--part-frame", "1250,0,100,0,0", *base], "error: --part-frame = '1250,0,100,0,0': must be six"),
             ([str(nc), "--feed-mm-min", "0", *base], "error: --feed-mm-min = 0.0: must be a feed > 0"),
             ([str(nc), "--process", str(typo)], "did you mean 'depth_of_cut_mm'?\nstiffmill: error: --depth-mm: "),
             ([str(txt)], "(read as a JSON task: its suffix .txt is none of .aml, .amlx, .zip, .cl,")]
    for i, (args, said) in enumerate(cases):
        r = _run("plan", *args, "--out", str(tmp_path / f"o{i}"))
        assert r.returncode == 2 and said in r.stderr, (args, r.stderr)
        assert "Traceback" not in r.stderr and not (tmp_path / f"o{i}").exists()


def test_a_reader_that_goes_away_ends_the_command_quietly(square_path):
    """`stiffmill state ... | head -1`: the closed pipe ends the command (141, as a Unix tool) without an
    error line of its own, whether stdout is line-buffered or (as without PYTHONUNBUFFERED into a pipe)
    block-buffered, where the failing write is the last flush."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    cmd = f"{sys.executable} -m stiffmill.plugin.cli state {square_path} --k 100 --dalpha-deg 30"
    r = subprocess.run(f"{cmd} | head -1", shell=True, capture_output=True, text=True, timeout=120, env=env)
    assert r.stdout.startswith("state k = 100") and r.stdout.count("\n") == 1
    assert "error" not in r.stderr and "Broken pipe" not in r.stderr, r.stderr
    for unbuffered in ("", "1"):  # `| true` reads nothing: every write of ours meets a closed pipe
        r = subprocess.run(f"{cmd} | true; echo rc=${{PIPESTATUS[0]}}", shell=True, executable="/bin/bash",
                           capture_output=True, text=True, timeout=120, env={**env, "PYTHONUNBUFFERED": unbuffered})
        assert r.stdout.strip() == "rc=141" and r.stderr == "", (unbuffered, r.stdout, r.stderr)


def test_state_refuses_a_delta_alpha_outside_the_range_in_degrees(square_path):
    r = _run("state", str(square_path), "--k", "100", "--dalpha-deg", "400")
    assert r.returncode == 2 and r.stderr.strip() == ("stiffmill: error: --dalpha-deg = 400.0: outside the process's "
                                                      "delta-alpha range [-180, 180] deg")
    for option, value, said in (("--dalpha-deg", "nan", "must be a number of degrees"),
                                ("--k", "1e9", "outside the product's k range [0, 400]"),
                                ("--k", "nan", "outside the product's k range [0, 400]")):
        args = {"--k": "100", "--dalpha-deg": "30", option: value}
        r = _run("state", str(square_path), *[x for kv in args.items() for x in kv])
        assert r.returncode == 2 and r.stderr.strip() == f"stiffmill: error: {option} = {float(value)}: {said}"
    # the end of the range as written (180 deg, pi printed to 9 digits) is that end, a hair over it too
    r = _run("state", str(square_path), "--k", "100", "--dalpha-deg", "180.0000000005")
    assert r.returncode == 0 and r.stdout.startswith("state k = 100, delta-alpha = 180 deg"), r.stderr


def test_request_refuses_a_timeout_that_is_no_time_before_it_connects(square_path, tmp_path):
    for bad in ("0", "-5", "nan"):
        r = _run("request", str(square_path), "--connect", "tcp/127.0.0.1:9", "--timeout", bad, "--out",
                 str(tmp_path / "out"))
        assert not (tmp_path / "out").exists()
        assert r.returncode == 2 and r.stderr.startswith(f"stiffmill: error: --timeout = {float(bad)}: must be a "
                                                         "number of seconds > 0"), r.stderr
