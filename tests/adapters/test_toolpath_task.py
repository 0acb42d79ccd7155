"""A milling task from a CAM toolpath, end to end: G-code and CL read, placed by the part frame, planned; the
TCP frames follow the program's points, errors speak in the file's terms, and the command line writes it all."""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from stiffmill.adapters.toolpath_task import ToolpathOptions, load_toolpath_task, part_frame
from stiffmill.core.errors import InputError, PlanningError
from stiffmill.core.frames import euler_zyx
from stiffmill.core.planning.plan import PlanOptions, plan_task

# two passes of a 60 x 40 mm rectangle's long sides, in mm, the tool pointing down (G17)
GCODE = (Path(__file__).resolve().parents[1] / "data" / "rect.nc").read_text()
FRAME = (1250.0, -20.0, 100.0, 30.0, 0.0, 0.0)  # X, Y, Z mm; A (about z) 30 deg


def _options(**kw):
    base = dict(part_frame_mm_deg=FRAME, depth_of_cut_mm=1.0, teeth=4, tool_diameter_mm=8.0)
    base.update(kw)
    return ToolpathOptions(**base)


@pytest.fixture(scope="module")
def rect(tmp_path_factory):
    p = tmp_path_factory.mktemp("tp") / "rect.nc"
    p.write_text(GCODE)
    return p


def test_the_frames_follow_the_program_through_the_part_frame(rect):
    tf = load_toolpath_task(rect, _options())
    plan = plan_task(tf.task, options=PlanOptions(dalpha_step_deg=2.0))
    assert plan.path.valid, plan.path.violations
    # the program's cutting points, placed by hand: rotate 30 deg about z, then translate
    c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    pts = np.array([[0, 0, -1], [60, 0, -1], [60, 40, -1], [0, 40, -1], [0, 0, -1],
                    [10, 10, -1], [50, 10, -1], [50, 30, -1]], dtype=float)
    world = pts @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T + FRAME[:3]
    base = np.linalg.inv(tf.task.resource.world_in_base)  # the TCP frames are in the robot base frame
    tcp = (base @ plan.path.tcp_frames)[:, :3, 3] * 1e3
    for p in world:  # every program point is a sample of the plan, to 1e-6 mm
        assert np.min(np.linalg.norm(tcp - p, axis=1)) < 1e-6
    np.testing.assert_allclose((base @ plan.path.tcp_frames)[:, :3, 2], np.tile([0, 0, -1.0], (len(tcp), 1)),
                               atol=1e-12)  # the tool points down everywhere
    tp = tf.task.product.toolpath
    assert tp.length_unit == "mm" and tp.operations == ["RECT FINISH", "SECOND PASS"]
    assert tf.task.process.cutting.spindle_speed_rpm == 6000  # the S word
    assert tf.task.process.cutting.feed_rate_m_s == pytest.approx(0.01)  # F600 mm/min over most of the cut
    assert len(plan.path.links) == 1 and plan.path.k[-1] == pytest.approx(200 + 60, abs=1e-3)  # mm of cut


def test_part_frame_is_kuka_abc():
    t = part_frame((100, 200, 300, 10, 20, 30))
    np.testing.assert_allclose(t[:3, :3], euler_zyx(*np.radians([10, 20, 30])))
    np.testing.assert_allclose(t[:3, 3], [0.1, 0.2, 0.3])
    with pytest.raises(InputError, match="--part-frame"):
        part_frame((1, 2, 3))


def test_what_the_toolpath_does_not_state_is_asked_for(rect):
    with pytest.raises(InputError, match="--depth-mm"):
        load_toolpath_task(rect, _options(depth_of_cut_mm=None))
    with pytest.raises(InputError, match="--teeth"):
        load_toolpath_task(rect, _options(teeth=None))
    with pytest.raises(InputError, match="--tool-diameter-mm"):
        load_toolpath_task(rect, _options(tool_diameter_mm=None))


def test_a_path_that_leaves_the_workspace_says_where_in_the_file(tmp_path):
    far = GCODE.replace("G21", "G20").replace("G1 X60 Y40", "G1 X60 Y200")  # inch: 5 m away
    p = tmp_path / "far.nc"
    p.write_text(far)
    tf = load_toolpath_task(p, _options(part_frame_mm_deg=(1250, -20, 100, 0, 0, 0)))
    with pytest.raises(PlanningError) as exc:
        plan_task(tf.task, options=PlanOptions(dalpha_step_deg=5.0))
    msg = str(exc.value)
    line = far.splitlines().index("G1 X60 Y200") + 1
    assert f"(operation 'RECT FINISH', on the move to point 3 of 5, line {line}, at (60, " in msg, msg
    assert ") inch)" in msg


def test_points_in_a_message_are_the_files_records_and_a_range_ends_in_file_terms(tmp_path):
    """An arc is one record of the file however many points interpolate it: the far move after it is point 4
    of 5 of its segment, not its index among the interpolated points; the unreachable range ends in the
    file's terms too."""
    far = "G21 G17 G90\n(ARCS)\nS6000 M3\nG0 X0 Y0 Z5\nG1 Z-1 F300\nG1 X10\nG2 X30 Y0 I10 J0\nG1 X30 Y5000\nG1 X40\nG0 Z5\n"
    p = tmp_path / "arc_far.nc"
    p.write_text(far)
    tf = load_toolpath_task(p, _options(part_frame_mm_deg=(1250, -20, 100, 0, 0, 0)))
    assert len(tf.task.product.toolpath.segments[0].points_m) > 10  # the arc's interpolated points
    with pytest.raises(PlanningError) as exc:
        plan_task(tf.task, options=PlanOptions(dalpha_step_deg=5.0))
    msg = str(exc.value)
    assert "(operation 'ARCS', on the move to point 4 of 5, line 8, at (30, " in msg, msg
    assert re.search(r"to k = [\d.]+ mm \(operation 'ARCS', (on the move to )?point [45] of 5, line [89], at", msg), msg


def test_the_command_line_plans_a_toolpath_with_a_process_file(rect, tmp_path):
    proc = tmp_path / "rect.process.json"
    proc.write_text(json.dumps({"schema": "stiffmill.process/1", "depth_of_cut_mm": 1, "teeth": 4,
                                "tool_diameter_mm": 8, "part_frame": {"xyz_mm": FRAME[:3], "abc_deg": FRAME[3:]}}))
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "stiffmill.plugin.cli", "plan", str(rect), "--process", str(proc),
                        "--teeth", "3", "--dalpha-step-deg", "2", "--out", str(out)], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    doc = json.loads((out / "plan.json").read_text())
    assert doc["task"]["k_unit"] == "mm of path length" and doc["task"]["process"]["teeth"] == 3  # the flag wins
    assert doc["task"]["toolpath"]["operations"] == ["RECT FINISH", "SECOND PASS"]
    assert doc["task"]["toolpath"]["part_frame_mm_deg"] == pytest.approx(list(FRAME))
    assert len(doc["summary"]["links"]) == 1
    src = (out / "rect.src").read_text()
    assert src.count("; retract") == 1 and src.count("; link") == 1  # the rapid between the passes
    assert "links between cuts" in r.stdout
    r = subprocess.run([sys.executable, "-m", "stiffmill.plugin.cli", "plan", str(rect), "--out", str(tmp_path / "o2")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and not (tmp_path / "o2").exists()
    assert r.stderr.startswith("stiffmill: error: --depth-mm, --teeth, --tool-diameter-mm: rect.nc does not state them")


def test_the_configuration_is_chosen_over_the_eight_branches(rect):
    """No --configuration: the branch valid along the program with the least coarse objective; its full plan
    is within 2 % of the best full plan over all branches valid along the program (screened coarsely)."""
    tf = load_toolpath_task(rect, _options())
    note = next(w for w in tf.warnings if "chosen from the eight IK branches" in w)
    chosen = tf.task.configuration
    assert f"configuration {chosen} chosen" in note
    means = {}
    for c in range(8):
        try:
            p = plan_task(tf.task, c, PlanOptions(dalpha_step_deg=5.0))
        except PlanningError:
            continue
        if p.path.valid:
            means[c] = p.path.mean_deviation_mm
    assert chosen in means and means[chosen] <= min(means.values()) * 1.02, (chosen, means)
    forced = load_toolpath_task(rect, _options(configuration=2))
    assert forced.task.configuration == 2 and not any("IK branches" in w for w in forced.warnings)


CL_TWO_TOOLS = """UNITS/MM
TOOL PATH/ROUGH,TOOL,D16
TLDATA/MILL,16.0000,0.0000,50.0000,0.0000,0.0000
SPINDL/RPM,4000,CLW
FEDRAT/MMPM,800
GOTO/0,0,0
GOTO/60,0,0
GOTO/60,30,0
END-OF-PATH
TOOL PATH/FINISH,TOOL,D6
TLDATA/MILL,6.0000,0.0000,30.0000,0.0000,0.0000
SPINDL/RPM,9000,CLW
RAPID
GOTO/0,40,10
RAPID
GOTO/0,40,0
FEDRAT/MMPM,300
GOTO/60,40,0
GOTO/60,50,0
END-OF-PATH
"""


def test_each_operation_cuts_with_its_own_tool_feed_and_spindle(tmp_path):
    """Two operations with a 16 and a 6 mm cutter: each segment's force is its operation's process, and a
    state there costs what it costs in a task of that process alone."""
    from dataclasses import replace

    from stiffmill.core.cost import state_cost

    p = tmp_path / "two.cl"
    p.write_text(CL_TWO_TOOLS)
    tf = load_toolpath_task(p, _options(tool_diameter_mm=None, configuration=2))
    task = tf.task
    rough, finish = task.segment_processes[0], task.segment_processes[-1]
    assert (rough.cutting.tool_diameter_m, finish.cutting.tool_diameter_m) == pytest.approx((0.016, 0.006))
    assert (rough.cutting.feed_rate_m_s, finish.cutting.feed_rate_m_s) == pytest.approx((800 / 60e3, 300 / 60e3))
    assert (rough.cutting.spindle_speed_rpm, finish.cutting.spindle_speed_rpm) == (4000, 9000)
    assert task.process is rough  # the one that cuts most of the length (90 mm against 70 mm)
    k_finish = task.product.segment_k[-1].mean()
    both = state_cost(task, [k_finish, 10.0], [0.3, 0.3], 2)
    alone = state_cost(replace(task, process=finish, segment_processes=()), [k_finish], [0.3], 2)
    np.testing.assert_allclose(both.cost_m[0], alone.cost_m[0], rtol=1e-12)
    assert abs(both.cost_m[0] - state_cost(replace(task, segment_processes=()), [k_finish], [0.3], 2).cost_m[0]) > 1e-7
    assert any("operation 'FINISH': tool 6 mm, feed 300 mm/min (the feed over most of its cut), 9000 rpm" in w
               for w in tf.warnings), tf.warnings  # the file's FEDRAT/MMPM,300, in its unit


def _swapped(cl: str) -> str:
    """The two operations of ``cl`` in the other order (the 6 mm cutter first)."""
    head, rough, finish = cl.split("TOOL PATH/")
    return head + "TOOL PATH/" + finish + "TOOL PATH/" + rough


@pytest.mark.parametrize("order", ["16 mm first", "6 mm first"])
def test_each_operation_is_a_full_slot_of_its_own_cutter_unless_a_width_is_given(tmp_path, order):
    """No --width-mm: every operation's a_e is its own cutter's diameter, whichever comes first (the first
    cutter's a_e once leaked into the next operation, halving a larger cutter's force), and nothing is noted
    as too wide. A width wider than one cutter is that cutter's full slot, noted, in either order; it is
    never an error naming an internal field."""
    from dataclasses import replace

    from stiffmill.core.process import ProcessModel

    p = tmp_path / "two.cl"
    p.write_text(CL_TWO_TOOLS if order == "16 mm first" else _swapped(CL_TWO_TOOLS))
    tf = load_toolpath_task(p, _options(tool_diameter_mm=None, configuration=2))
    by_d = {pr.cutting.tool_diameter_m: pr for pr in tf.task.segment_processes}
    assert sorted(by_d) == pytest.approx([0.006, 0.016])
    for d, pr in by_d.items():
        assert pr.cutting.width_of_cut_m == d
        alone = ProcessModel(replace(pr.cutting, width_of_cut_m=None), pr.material)  # a full slot by definition
        assert pr.force_magnitude_n == pytest.approx(alone.force_magnitude_n, rel=1e-12)
    assert not any("more than its" in w for w in tf.warnings)
    assert any("full slot of each operation's cutter" in w for w in tf.warnings)

    tf = load_toolpath_task(p, _options(tool_diameter_mm=None, configuration=2, width_of_cut_mm=10.0))
    widths = {pr.cutting.tool_diameter_m: pr.cutting.width_of_cut_m for pr in tf.task.segment_processes}
    assert widths == pytest.approx({0.006: 0.006, 0.016: 0.010})
    assert [w for w in tf.warnings if "more than its" in w] == [
        f"{p.name}: operation 'FINISH': the width of cut 10 mm is more than its 6 mm cutter: a full slot"]


def test_a_point_list_without_a_feed_column_takes_the_feed_option(tmp_path):
    """A CSV without a feed column is planned with --feed-mm-min (ToolpathOptions.feed_mm_min, a process
    file's feed_mm_min); without it the error names the option. The option reaches the service's payloads
    as options.process.feed_mm_min, the same document the process file is."""
    from stiffmill.adapters.process_files import process_from_dict
    from stiffmill.plugin.projects import load_project, process_document, request_toolpath_options

    p = tmp_path / "pts.csv"
    text = "x_mm,y_mm,z_mm\n0,0,0\n60,0,0\n60,40,0\n"
    p.write_text(text)
    with pytest.raises(InputError, match=r"pts\.csv:1 = x_mm,y_mm,z_mm: no feed column .*--feed-mm-min"):
        load_toolpath_task(p, _options(spindle_rpm=6000, configuration=2))
    options = _options(spindle_rpm=6000, configuration=2, feed_mm_min=600.0)
    tf = load_toolpath_task(p, options)
    np.testing.assert_allclose(tf.task.product.toolpath.segments[0].feed_m_s, 0.01)
    kwargs, warnings = process_from_dict({"schema": "stiffmill.process/1", "feed_mm_min": 600})
    assert kwargs == {"feed_mm_min": 600.0} and warnings == []
    with pytest.raises(InputError, match=r"feed_mm_min = 0: must be greater than zero"):
        process_from_dict({"schema": "stiffmill.process/1", "feed_mm_min": 0})
    assert request_toolpath_options(process_document(options)).feed_mm_min == 600.0
    sent = load_project(text.encode(), "text/csv", toolpath_options=request_toolpath_options(process_document(options)))
    np.testing.assert_array_equal(sent.product.frame(np.linspace(0, 100, 5)), tf.task.product.frame(np.linspace(0, 100, 5)))


def test_a_width_wider_than_the_given_cutter_is_an_error_naming_both_options(rect):
    with pytest.raises(InputError, match=r"^--width-mm = 20: is wider than the cutter, --tool-diameter-mm 8 "):
        load_toolpath_task(rect, _options(width_of_cut_mm=20.0, configuration=2))


def test_t_rrt_on_a_toolpath_and_a_seed_beyond_ompls_are_input_errors(rect):
    """Said before the cost map, as the option's error (not "T-RRT failed: InputError" from its child)."""
    tf = load_toolpath_task(rect, _options(configuration=2))
    with pytest.raises(InputError, match=r"^planner = 'trrt': T-RRT plans edge tasks .*--planner dp\)$"):
        plan_task(tf.task, options=PlanOptions(planner="trrt"))
    with pytest.raises(InputError, match=r"^seed = 18446744073709551616: must be a whole number 0\.\.2\^64 - 1"):
        PlanOptions(seed=2 ** 64)
    assert PlanOptions(seed=2 ** 64 - 1).seed == 2 ** 64 - 1
