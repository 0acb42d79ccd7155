"""The output files of a plan, drawn from the Plan: the KRL program and joints.csv checked against Pinocchio's
forward kinematics of the URDF, costmap.npz against single-state costs, and the zip the service sends them in."""
from __future__ import annotations

import csv
import io
import re
import sys
import zipfile

import numpy as np
import pinocchio as pin
import pytest

from stiffmill.adapters.krl import parse_e6pos
from stiffmill.adapters.outputs import (costmap_npz, joints_csv, pack_files, plan_files, program_name,
                                        unpack_files, write_outputs)
from stiffmill.adapters.post import post_program
from stiffmill.core.cost import state_cost
from stiffmill.core.frames import euler_zyx
from stiffmill.core.planning.plan import PlanOptions, plan_task


@pytest.fixture(scope="module")
def plan(square):
    return plan_task(square.task, square.configuration, PlanOptions(dalpha_step_deg=5))


@pytest.fixture(scope="module")
def fk(urdf_text, square):
    """The TCP in the base frame by Pinocchio's FK of the URDF composed with the tool, mm."""
    model = pin.buildModelFromXML(urdf_text)
    data = model.createData()
    fid = model.getFrameId("tool0")
    tool = square.task.resource.tool.flange_to_tcp

    def tcp_mm(q_rad):
        pin.framesForwardKinematics(model, data, np.asarray(q_rad, dtype=float))
        t = data.oMf[fid].homogeneous @ tool
        t[:3, 3] *= 1e3
        return t
    return tcp_mm


def test_krl_poses_are_the_fk_of_the_joint_path(plan, fk):
    """The program's points, placed by its $BASE, are the FK of the planned joints with the tool (Pinocchio)."""
    files = post_program(plan, "square")
    src, dat = files["square.src"], files["square.dat"]
    points = dict(re.findall(r"DECL POS (XP\d+)=(\{[^}]*\})", dat))
    b = parse_e6pos(re.search(r"; BASE_DATA\[1\] = (\{[^}]*\})", src).group(1))
    base = np.eye(4)
    base[:3, :3], base[:3, 3] = euler_zyx(*np.radians([b["A"], b["B"], b["C"]])), [b["X"], b["Y"], b["Z"]]
    q = plan.path.q
    assert len(points) == len(q) and src.count("SPL XP") + src.count("LIN XP") == len(q)
    for i in range(0, len(q), 7):
        p = parse_e6pos(points[f"XP{i + 1}"])
        t = np.linalg.inv(base) @ fk(q[i])  # the TCP in the program's base
        np.testing.assert_allclose([p["X"], p["Y"], p["Z"]], t[:3, 3], atol=1e-3)  # printed to 0.1 um
        np.testing.assert_allclose(euler_zyx(*np.radians([p["A"], p["B"], p["C"]])), t[:3, :3], atol=1e-5)
        assert p["T"] == sum(1 << j for j in range(6) if q[i, j] < 0)  # KUKA Turn: bit j for a negative axis
    # the turns of the spindle in place at a corner are LIN moves outside the spline blocks, their last step exact
    stops = [i for i in range(1, len(q)) if plan.path.k[i] == plan.path.k[i - 1]]
    for i in stops:
        last = i + 1 == len(q) or plan.path.k[i + 1] != plan.path.k[i]
        assert f"\n  LIN XP{i + 1}{'' if last else ' C_ORI'} ; turn the spindle in place" in src
    assert f"$VEL.CP = {plan.task.process.cutting.feed_rate_m_s:g} ; m/s programmed feed" in src


def test_joints_csv_rows_are_the_path(plan, fk, square):
    rows = list(csv.DictReader(io.StringIO(joints_csv(plan))))
    assert len(rows) == plan.path.k.size
    edge0 = square.task.product.edges[0]
    r = rows[0]
    q = np.radians([float(r[f"A{j}_deg"]) for j in range(1, 7)])
    # the first sample sits on the first corner of the square, whatever the spindle heading
    np.testing.assert_allclose(fk(q)[:3, 3], edge0.start * 1e3, atol=1e-3)
    assert float(r["k"]) == 0.0 and float(r["cost_mm"]) == pytest.approx(plan.path.cost_mm[0], abs=1e-6)


def test_joints_csv_of_a_compensated_plan_has_the_commanded_joints(square, fk):
    """The joints the robot program moves to, beside the planned ones: their FK (Pinocchio) is the commanded
    frame, which differs from the planned TCP by about the predicted deviation."""
    comp_plan = plan_task(square.task, square.configuration, PlanOptions(dalpha_step_deg=5, compensate=True))
    rows = list(csv.DictReader(io.StringIO(joints_csv(comp_plan))))
    assert list(rows[0])[-6:] == [f"A{j}_commanded_deg" for j in range(1, 7)]
    for i in (0, len(rows) // 3, len(rows) - 1):
        q_cmd = np.radians([float(rows[i][f"A{j}_commanded_deg"]) for j in range(1, 7)])
        q_nom = np.radians([float(rows[i][f"A{j}_deg"]) for j in range(1, 7)])
        np.testing.assert_allclose(fk(q_cmd)[:3, 3], comp_plan.compensation.tcp_frames[i, :3, 3] * 1e3, atol=1e-3)
        np.testing.assert_allclose(fk(q_nom)[:3, 3], comp_plan.path.tcp_frames[i, :3, 3] * 1e3, atol=1e-3)
        moved_mm = np.linalg.norm(fk(q_cmd)[:3, 3] - fk(q_nom)[:3, 3])
        dev_mm = np.linalg.norm([float(rows[i][c]) for c in ("dx_mm", "dy_mm", "dz_mm")])
        assert 0.1 < moved_mm and moved_mm == pytest.approx(dev_mm, rel=0.05)


def test_costmap_npz_holds_the_grid_and_the_paths(plan, square):
    z = np.load(io.BytesIO(costmap_npz(plan)), allow_pickle=False)
    assert z["state_cost_mm"].shape == (401, 73) == z["validity"].shape
    assert z["k"].tolist() == list(np.arange(401.0)) and z["dalpha_deg"][[0, -1]].tolist() == [-180.0, 180.0]
    for i, j in ((0, 0), (150, 20), (400, 72)):  # the grid against the single-state cost of Eq. 6-11
        one = state_cost(square.task, z["k"][i], np.radians(z["dalpha_deg"][j]), square.configuration)
        assert z["state_cost_mm"][i, j] == pytest.approx(one.cost_m * 1e3, rel=1e-6)  # float32
    np.testing.assert_array_equal(z["planned_k"], plan.path.k)
    assert "constant_heading_k" in z.files and np.all(z["delta_alpha_zero_dalpha_deg"][:101] == 0)


def test_plan_files_and_their_zip(plan, tmp_path):
    files = plan_files(plan, "square", warnings=["w1"])
    assert sorted(files) == ["cell.html", "cell.png", "costmap.npz", "costmap.png", "deviation.png", "joints.csv", "plan.json",
                             "square.dat", "square.src"]
    back = unpack_files(pack_files(files))
    assert sorted(back) == sorted(files)
    for name, content in files.items():
        assert back[name] == (content.encode() if isinstance(content, str) else content)
    written = write_outputs(back, tmp_path)
    assert len(written) == len(files) and b'"warnings":["w1"]' in (tmp_path / "plan.json").read_bytes()


def test_pictures_drawn_beside_are_the_same_files(plan):
    """plan_files(parallel=True) draws the pictures in a forked child: the same bytes as in the caller."""
    assert plan_files(plan, "square", parallel=True) == plan_files(plan, "square")


def test_pictures_drawn_by_a_standby_child_are_the_same_files(plan):
    """plan_files(standby=...) sends the pictures to a child made ready beforehand: the same bytes."""
    from stiffmill.adapters.background import Standby
    from stiffmill.adapters.outputs import prepare_pictures

    standby = Standby(prepare_pictures)
    try:
        assert plan_files(plan, "square", standby=standby) == plan_files(plan, "square")
    finally:
        standby.close()


def _getpid(*_):
    import os

    return os.getpid()


def _fails(message):
    raise ValueError(message)


def _exits_in_child(parent):
    import os

    if os.getpid() != parent:
        os._exit(3)
    return "done in the caller"


def test_standby_runs_its_job_in_the_child_and_falls_back_in_the_caller():
    import os

    from stiffmill.adapters.background import Standby

    linux = sys.platform.startswith("linux")
    parent = os.getpid()
    ready = Standby(lambda: None)
    assert (ready.run(_getpid)() != parent) == linux  # forked on Linux only
    with pytest.raises(ValueError, match="the picture's data is wrong"):
        Standby(lambda: None).run(_fails, "the picture's data is wrong")()
    assert Standby(lambda: None).run(_exits_in_child, parent)() == "done in the caller"
    assert Standby(lambda: 1 / 0).run(_getpid)() != parent or not linux  # a failed prepare: the job still runs
    assert Standby(lambda: None).run(lambda: "not picklable")() == "not picklable"  # a lambda: in the caller


def test_a_standby_gets_its_job_while_a_later_fork_holds_its_pipe():
    """The job goes with its length: a child forked after the standby (another standby here) keeps a
    copy of the job pipe open, and the standby must not wait for its end (found by a review)."""
    import time

    from stiffmill.adapters.background import Standby

    import threading

    first, second = Standby(lambda: None), Standby(lambda: time.sleep(30))
    unblock = threading.Timer(8.0, second.close)  # without the length the first would wait for this
    unblock.start()
    try:
        t0 = time.monotonic()
        assert first.run(_getpid)() != 0
        assert time.monotonic() - t0 < 5
    finally:
        unblock.cancel()
        second.close()
        first.close()


def test_standby_without_a_job_is_ended_and_reaped():
    import os
    import time

    from stiffmill.adapters.background import Standby

    if not sys.platform.startswith("linux"):
        pytest.skip("the standby child is forked on Linux only")
    standby = Standby(lambda: time.sleep(30))
    pid = standby.pid
    t0 = time.monotonic()
    standby.close()
    assert time.monotonic() - t0 < 5
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, os.WNOHANG)  # reaped: not even a zombie left
    standby.close()  # twice: nothing
    result = Standby(lambda: None).run(time.sleep, 30)  # a job the caller no longer wants
    t0 = time.monotonic()
    result.abandon()
    assert time.monotonic() - t0 < 5
    with pytest.raises(ChildProcessError):
        os.waitpid(result.pid, os.WNOHANG)


def _zip(members: dict) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for n, c in members.items():
            z.writestr(n, c)
    return buf.getvalue()


@pytest.mark.parametrize("data, words", [
    (b"not a zip", "not a zip"),
    (_zip({"../escape.txt": "x"}), "no plain file name"),
    (_zip({"sub/a.txt": "x"}), "no plain file name"),
    (_zip({f"f{i}.txt": "x" for i in range(40)}), "more than 32"),
    (_zip({"big.bin": b"0" * 5000}), "more than 4096 bytes"),
])
def test_unpack_refuses_what_is_no_output_bundle(data, words):
    with pytest.raises(ValueError, match=words):
        unpack_files(data, limit_bytes=4096)


def test_program_name_is_one_rule_for_plan_and_request():
    assert program_name("examples/square/square.aml") == "square"
    assert program_name("/x/my part (v2).amlx") == "my_part__v2_"
    assert program_name("...aml") == "stiffmill" and len(program_name("a" * 100 + ".json")) == 64


def test_joints_csv_has_time_and_path_length(plan):
    rows = list(csv.DictReader(io.StringIO(joints_csv(plan))))
    t = np.array([float(r["time_s"]) for r in rows])
    s = np.array([float(r["path_mm"]) for r in rows])
    # the square: 4 x 86 mm at 5 mm/s, the spindle turns at the corner stops count no time
    assert t[-1] == pytest.approx(4 * 86 / 5.0, rel=1e-9) and np.all(np.diff(t) >= 0)
    assert s[-1] == pytest.approx(344.0, rel=1e-9)
