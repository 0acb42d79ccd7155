"""A milling task from a CAM toolpath: the toolpath placed by the part frame, a bundled robot, the process.

The toolpath states the path, its feeds and (where it does) the tool and the spindle; what it does not
state -- the depth and width of cut, the cutter's teeth, the material, where the part sits in the cell --
comes from :class:`ToolpathOptions` (the command line's ``--depth-mm`` ..., an AML project, or a service
request's options). Nothing is guessed: a quantity neither the file nor the options give is an error
naming the option.

Each operation has its own process: its cutter (TLDATA, CUTTER, T word; ``tool_diameter_mm`` overrides),
its spindle speed, and its feed -- the programmed feed over most of its cut length (the length-weighted
median), which sets the feed per tooth of the force model. Stated simplification: the depth and width of
cut, the teeth and the material are the same for all (constant engagement per operation). The task's
``process`` is the operation that cuts most of the length; what was taken from where is in the notes.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from stiffmill.core._checks import Shown
from stiffmill.core.errors import InputError
from stiffmill.core.force import CuttingParameters, material
from stiffmill.core.frames import euler_zyx
from stiffmill.core.path_product import DEFAULT_RAPID_M_S, PathProduct
from stiffmill.core.process import ProcessModel
from stiffmill.core.task import MillingTask
from stiffmill.core.toolpath import Toolpath

from .resource_files import bundled_robots, load_resource
from .task_files import LoadedTask
from .units import deg_to_rad, m_to_mm, mm_to_m

__all__ = ["ToolpathOptions", "task_from_toolpath", "load_toolpath_task", "part_frame", "cut_feed",
           "operation_processes"]


@dataclass(frozen=True)
class ToolpathOptions:
    """What a toolpath task needs beyond the file, in the user's units (mm, deg, rpm).

    ``part_frame_mm_deg``: X, Y, Z (mm) and A, B, C (deg, KUKA's Z-Y'-X'') of the toolpath's origin in
    the robot's world; ``tool``: the spindle mount of the robot folder; ``tool_diameter_mm`` and
    ``spindle_rpm`` override the file's; ``units`` is the toolpath's length unit where the file does not
    state it; ``feed_mm_min`` the feed of a CSV point list without a feed column; ``configuration`` (KUKA Status) forces an IK branch, else the best of the eight is chosen.
    """

    robot: str = "kuka_kr270_r2700_ultra"
    tool: str = "spindle_across_a6"
    part_frame_mm_deg: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    material: str = "S235JR"
    depth_of_cut_mm: float | None = None
    width_of_cut_mm: float | None = None
    teeth: int | None = None
    spindle_rpm: float | None = None
    tool_diameter_mm: float | None = None
    units: str | None = None
    compliance_units: str | None = None
    configuration: int | None = None  # None: chosen over the eight branches (core.planning.configuration)
    rapid_mm_s: float = DEFAULT_RAPID_M_S * 1e3
    feed_mm_min: float | None = None  # a point list's feed where it has no feed column


def part_frame(xyz_abc) -> np.ndarray:
    """(4, 4) transform (m) of X, Y, Z (mm), A, B, C (deg, KUKA Z-Y'-X'')."""
    v = np.asarray(xyz_abc, dtype=float)
    if v.shape != (6,) or not np.all(np.isfinite(v)):
        raise InputError("--part-frame", [float(x) for x in np.ravel(v)], "must be six numbers X,Y,Z,A,B,C (mm, deg)")
    t = np.eye(4)
    t[:3, :3] = euler_zyx(*deg_to_rad(v[3:]))
    t[:3, 3] = mm_to_m(v[:3])
    return t


def cut_feed(tp: Toolpath) -> float:
    """The programmed feed over most of the cut length (m/s): the length-weighted median."""
    f = np.concatenate([s.feed_m_s[1:] for s in tp.segments])
    w = np.concatenate([np.linalg.norm(np.diff(s.points_m, axis=0), axis=1) for s in tp.segments])
    order = np.argsort(f)
    c = np.cumsum(w[order])
    return float(f[order][np.searchsorted(c, 0.5 * c[-1])])


def operation_processes(tp: Toolpath, base: ProcessModel, fixed=frozenset(),
                        width_of_cut_m: float | None = None) -> tuple[tuple, ProcessModel, list[str]]:
    """Each operation's process: ``base`` with the operation's own cutter (the first TLDATA/CUTTER diameter
    it states; else the program's most used one), spindle speed and direction where it states them, and
    its feed -- the programmed feed over most of its cut length. Fields named in ``fixed``
    (``tool_diameter_m``, ``spindle_speed_rpm``, ``spindle_direction``: given by the user) keep ``base``'s.
    ``width_of_cut_m`` is the user's a_e, the same for every operation but never more than its cutter
    (a full slot of a smaller one, noted); None: a full slot of each operation's own cutter.

    Returns (a process per segment, the process of the operation that cuts most of the length, notes).
    """
    by_d: dict = {}
    for s in tp.segments:
        if s.tool is not None and s.tool.diameter_m is not None:
            by_d[s.tool.diameter_m] = by_d.get(s.tool.diameter_m, 0.0) + s.length_m
    most_used = max(by_d, key=by_d.get) if by_d else None
    dirs_all = {s.spindle_direction for s in tp.segments if s.spindle_direction is not None}
    notes = []
    if len(dirs_all) > 1 and "spindle_direction" not in fixed:
        notes.append(f"{tp.source}: the toolpath turns the spindle both ways (M03 and M04); each operation's force "
                     "takes its own")
    processes: dict = {}
    length: dict = {}
    for op in tp.operations:
        segs = [s for s in tp.segments if s.operation == op]
        length[op] = sum(s.length_m for s in segs)
        c = base.cutting
        change: dict = {"feed_rate_m_s": cut_feed(Toolpath(tuple(segs), tp.source, tp.length_unit))}
        if "tool_diameter_m" not in fixed:
            d = [s.tool.diameter_m for s in segs if s.tool is not None and s.tool.diameter_m is not None]
            change["tool_diameter_m"] = d[0] if d else (most_used if most_used is not None else c.tool_diameter_m)
        d_op = change.get("tool_diameter_m", c.tool_diameter_m)
        change["width_of_cut_m"] = d_op if width_of_cut_m is None else min(width_of_cut_m, d_op)
        if width_of_cut_m is not None and width_of_cut_m > d_op * (1 + 1e-12):  # a_e <= d
            notes.append(f"{tp.source}: operation {op!r}: the width of cut {m_to_mm(width_of_cut_m):g} mm is more "
                         f"than its {m_to_mm(d_op):g} mm cutter: a full slot")
        rpms = [s.spindle_rpm for s in segs if s.spindle_rpm is not None]
        if rpms and "spindle_speed_rpm" not in fixed:
            change["spindle_speed_rpm"] = max(rpms)
        dirs = [s.spindle_direction for s in segs if s.spindle_direction is not None]
        if dirs and "spindle_direction" not in fixed:
            change["spindle_direction"] = dirs[0]
        processes[op] = replace(base, cutting=replace(c, **change))
        cc = processes[op].cutting
        notes.append(f"{tp.source}: operation {op!r}: tool {m_to_mm(cc.tool_diameter_m):g} mm, feed "
                     f"{m_to_mm(cc.feed_rate_m_s) * 60:g} mm/min (the feed over most of its cut), "
                     f"{cc.spindle_speed_rpm:g} rpm, process force {processes[op].force_magnitude_n:.0f} N")
    main = max(length, key=length.get)
    return tuple(processes[s.operation] for s in tp.segments), processes[main], notes


def task_from_toolpath(tp: Toolpath, options: ToolpathOptions = ToolpathOptions(), name: str = "") -> LoadedTask:
    """The milling task of a toolpath (see the module docstring); ``warnings`` carry the reader's and
    the notes on what was taken from where."""
    o = options
    notes = list(tp.warnings)
    states_tool = any(s.tool is not None and s.tool.diameter_m is not None for s in tp.segments)
    states_rpm = any(s.spindle_rpm is not None for s in tp.segments)
    missing = [opt for opt, given in (("--depth-mm", o.depth_of_cut_mm), ("--teeth", o.teeth),
                                      ("--tool-diameter-mm", o.tool_diameter_mm if not states_tool else 0),
                                      ("--spindle-rpm", o.spindle_rpm if not states_rpm else 0)) if given is None]
    if missing:
        raise InputError(", ".join(missing), InputError.NO_VALUE,
                         f"{tp.source} does not state {'it' if len(missing) == 1 else 'them'} (a toolpath never states "
                         "the depth of cut and the teeth): give them as options or in a process file (--process)")
    if o.robot not in bundled_robots() and not Path(o.robot).is_dir():
        raise InputError("--robot", o.robot, f"is no bundled robot ({', '.join(bundled_robots())}) nor a robot folder")
    rpm_all = {s.spindle_rpm for s in tp.segments if s.spindle_rpm is not None}
    d_stated = [s.tool.diameter_m for s in tp.segments if s.tool is not None and s.tool.diameter_m is not None]
    rpm = float(o.spindle_rpm) if o.spindle_rpm is not None else max(rpm_all)
    d_m = float(mm_to_m(o.tool_diameter_mm)) if o.tool_diameter_mm is not None else d_stated[0]
    base = ProcessModel(CuttingParameters(
        spindle_speed_rpm=rpm, feed_rate_m_s=cut_feed(tp), depth_of_cut_m=float(mm_to_m(o.depth_of_cut_mm)),
        teeth=o.teeth, tool_diameter_m=d_m), material(o.material))
    fixed = frozenset(f for f, given in (("tool_diameter_m", o.tool_diameter_mm), ("spindle_speed_rpm", o.spindle_rpm))
                      if given is not None)
    width = None if o.width_of_cut_mm is None else float(mm_to_m(o.width_of_cut_mm))
    if width is not None and o.tool_diameter_mm is not None and o.width_of_cut_mm > o.tool_diameter_mm * (1 + 1e-12):
        raise InputError("--width-mm", Shown(f"{o.width_of_cut_mm:g}"), f"is wider than the cutter, --tool-diameter-mm "
                         f"{o.tool_diameter_mm:g} (a_e <= d; a_e = d is a full slot)")
    per_segment, process, op_notes = operation_processes(tp, base, fixed, width)
    notes += op_notes
    notes.append(f"{tp.source}: depth {o.depth_of_cut_mm:g} mm, "
                 + (f"width {o.width_of_cut_mm:g} mm" if o.width_of_cut_mm is not None
                    else "full slot of each operation's cutter")
                 + f", {o.teeth} teeth, {o.material} for all operations (constant engagement per operation)")
    if not np.any(np.asarray(o.part_frame_mm_deg, dtype=float)):
        notes.append(f"{tp.source}: the part frame is the world's origin (0, 0, 0, 0, 0, 0): the program's origin "
                     "at the robot's base; --part-frame (part_frame in a process file or a request) places it")
    resource = load_resource(o.robot, o.tool, None, o.compliance_units)
    product = PathProduct(tp, part_frame(o.part_frame_mm_deg), float(mm_to_m(o.rapid_mm_s)))
    task = MillingTask(product, process, resource, name or tp.source, 2 if o.configuration is None else o.configuration,
                       per_segment)
    if o.configuration is None:  # the toolpath states none: the branch valid along the program, of least cost
        from stiffmill.core.planning.configuration import choose_configuration

        choice = choose_configuration(task)
        task = replace(task, configuration=choice.configuration)
        notes.append(f"{tp.source}: {choice.describe()}")
    return LoadedTask(task, tp.source, notes)


def load_toolpath_task(path: str | Path, options: ToolpathOptions = ToolpathOptions(), kind: str | None = None,
                       text: str | None = None) -> LoadedTask:
    """Read a toolpath file (or ``text`` with ``path`` as its name) and build its task."""
    from .toolpaths import read_toolpath

    # ToolpathOptions speak the command line's names (as task_from_toolpath's errors do)
    tp = read_toolpath(path if text is None else None, kind, text=text, source=None if text is None else str(path),
                       units=options.units, units_from="--units", feed_mm_min=options.feed_mm_min)
    return task_from_toolpath(tp, options, Path(str(path)).stem)
