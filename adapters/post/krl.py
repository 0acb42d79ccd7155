"""KUKA KSS 8.x post-processor: a :class:`~stiffmill.core.planning.plan.Plan` as a ``.src`` program and a
``.dat`` data list.

What the program does, in order (every number from the plan or a :class:`~.PostOptions` option, and a
comment beside it saying what it is, in which unit):

* a header of comments: the plan (planner, objective, predicted deviations, the gain), which poses are
  programmed (nominal, or compensated by :mod:`stiffmill.core.compensation`), the frames and the motion;
* the INI fold of KUKA's program template (the stop-message interrupt and ``BAS(#INITMOV,0)``);
* tool, base and load: ``$TOOL = TOOL_DATA[n]``, ``$LOAD = LOAD_DATA[n]``, ``$BASE = BASE_DATA[m]``
  (``data="numbered"``, the default: a KUKA cell keeps its calibrated tool and base in numbered data
  sets, so the program selects them and writes stiffmill's values beside them as comments for the
  operator to enter or check) or stiffmill's values themselves (``data="program"``, declared in the .dat);
* PTP speed and acceleration per axis (``$VEL_AXIS[i]``/``$ACC_AXIS[i]``, % of the axis's maximum), the
  CP and orientation speeds and accelerations, ``$ORI_TYPE``, ``$APO.CDIS``, ``$ADVANCE``;
* ``PTP XSM_HOME`` (the HOME position of the options), the spindle on (a hook: an output, an analogue
  output, the cell's subroutines, or a HALT for the operator) and its wait, coolant if asked for;
* the approach: PTP to the safe height above the first point along the tool axis, LIN at the rapid speed
  to the plunge length above it, the plunge at its own feed;
* the cut: SPLINE blocks (``SPL`` segments by default: the path passes through every point; ``SLIN`` as
  an option; ``motion="lin"``: LIN with C_DIS) at the programmed feed, split into blocks at exact stops
  -- where the plan turns the spindle in place at a corner (LIN moves about the tool axis), where the path
  turns by more than ``corner_deg``, at the links between toolpath segments (retract along the tool axis,
  over to above the next start, down, plunge) -- and where the feed changes (``ENDSPLINE C_SPL``);
* the retract along the tool axis at the end, the spindle and coolant off, ``PTP XSM_HOME``.

Poses are POS aggregates (X, Y, Z in mm; A, B, C in deg, KUKA's Z-Y'-X'' angles; Status and Turn of the
planned joints; no external axes: the cell has none) of the TCP in the part frame: ``$BASE`` is the part
frame in the robot base (a toolpath's part frame; for edges, which are given in the world, the world
frame), so a part fixed elsewhere needs a new base, not a new program. Up to ``max_dat_points`` points
are declared in the .dat (XP1, XP2, ...); larger programs (CAM toolpaths of 10,000+ points) carry their
positions inline in the .src, which keeps the data list small enough to load. No ``-0.0000`` anywhere.

Why SPL and not SLIN in the spline blocks: two SLIN segments that meet at an angle make the robot stop
there (a SLIN-SLIN corner has no tangent), so a dense CAM path of SLINs would stop at every point where
it bends; SPL segments pass through the same points with a continuous tangent, and where the path really
has a corner (more than ``corner_deg``) the block ends there with an exact stop.
"""
from __future__ import annotations

import re

import numpy as np

from stiffmill.core.errors import InputError
from stiffmill.core.frames import euler_zyx_from_matrix, invert
from stiffmill.core.path_product import DEFAULT_RAPID_M_S
from stiffmill.core.planning.plan import Plan
from stiffmill.core.product import ProductModel

from ..units import m_to_mm, rad_to_deg
from . import PostOptions, part_frame, programmed_poses

__all__ = ["post", "krl_program", "module_name", "status_turn", "frame_text", "frame_texts", "pos_text", "pos_texts",
           "parse_e6pos", "parse_pos", "turn_bits_deg", "MAX_DAT_POINTS", "STOPMESS_INTERRUPT"]

#: default of :attr:`PostOptions.max_dat_points`: beyond this many points the positions go inline in the
#: .src (a .dat of 10,000 POS declarations is more than a KRC controller's data list takes)
MAX_DAT_POINTS = PostOptions.max_dat_points
#: the interrupt KUKA's program template (its INI fold) declares for stop messages (IR_STOPM)
STOPMESS_INTERRUPT = 3
#: moves shorter than this (mm) have no direction (corner test) and no share in the point spacing
_TINY_MM = 1e-6

_NEG_ZERO = re.compile(r"-(0\.0+)(?![0-9])")


def _no_negative_zero(text: str) -> str:
    """``-0.0000`` -> ``0.0000`` (a value that rounds to zero has no sign in the program)."""
    return _NEG_ZERO.sub(r"\1", text)


def _real(x: float, digits: int = 6) -> str:
    """A KRL REAL literal: fixed point (no exponent, which KRL does not read), trailing zeros dropped."""
    t = f"{float(x):.{digits}f}".rstrip("0")
    return _no_negative_zero(t + "0" if t.endswith(".") else t)


def module_name(name: str) -> str:
    """The KRL module name of a program name, as its files are named (the DEF line has it in upper case):
    letters, digits and _, starting with a letter (at most 24 characters, KRL's limit for names)."""
    n = re.sub(r"[^A-Za-z0-9_]", "_", str(name))
    if not n.strip("_"):
        n = "stiffmill"
    if not n[0].isalpha():
        n = "P" + n
    return n[:24]


def _pose_texts(t_mm: np.ndarray, fmt: str, *columns) -> list[str]:
    """``fmt`` % (X, Y, Z, A, B, C, *columns' values) for each of (N, 4, 4) transforms in mm: one ``%``-format
    over all of them, then one pass that drops the sign of zeros."""
    t = np.asarray(t_mm, dtype=float).reshape(-1, 4, 4)
    abc = rad_to_deg(euler_zyx_from_matrix(t[:, :3, :3]))
    n = min([t.shape[0], *(len(col) for col in columns)])  # as zip: the shortest
    cells = np.empty((n, 6 + len(columns)), dtype=object)
    cells[:, :3], cells[:, 3:6] = t[:n, :3, 3], abc[:n]
    for j, col in enumerate(columns):
        cells[:, 6 + j] = col[:n]
    return _no_negative_zero((fmt + "\n") * n % tuple(cells.ravel().tolist())).split("\n")[:-1]


def frame_texts(t_mm: np.ndarray) -> list[str]:
    """KRL FRAME aggregates {X, Y, Z, A, B, C} (mm, deg) of (N, 4, 4) transforms in mm."""
    return _pose_texts(t_mm, "{X %.4f,Y %.4f,Z %.4f,A %.4f,B %.4f,C %.4f}")


def frame_text(t_mm: np.ndarray) -> str:
    """A KRL FRAME aggregate {X, Y, Z, A, B, C} (mm, deg) of a (4, 4) transform in mm."""
    return frame_texts(t_mm)[0]


def pos_texts(t_mm: np.ndarray, status: int, turn) -> list[str]:
    """KRL POS aggregates (a FRAME with Status and Turn; no external axes) of (N, 4, 4) transforms in mm."""
    turn = [int(tn) for tn in np.atleast_1d(np.asarray(turn)).tolist()]
    fmt = "{X %.4f,Y %.4f,Z %.4f,A %.4f,B %.4f,C %.4f,S " + f"{int(status)}" + ",T %d}"
    return _pose_texts(t_mm, fmt, turn)


def pos_text(t_mm: np.ndarray, status: int, turn: int) -> str:
    return pos_texts(t_mm, status, [turn])[0]


def parse_e6pos(text: str) -> dict:
    """Fields of a FRAME/POS/E6POS/AXIS aggregate as numbers (for checking a program)."""
    return {k: float(v) for k, v in re.findall(r"([A-Z][A-Z0-9]*) (-?[0-9.]+(?:[eE][-+]?\d+)?)", text)}


parse_pos = parse_e6pos


def turn_bits_deg(q_deg) -> np.ndarray:
    """KUKA Turn of joint values in deg (..., 6): bit i set when axis i+1 is negative."""
    q = np.nan_to_num(np.asarray(q_deg, dtype=float))
    return np.sum((q < 0).astype(int) << np.arange(6), axis=-1)


def _status_turn(plan: Plan, q: np.ndarray) -> tuple[int, int | None]:
    from stiffmill.core.ik import status_of, turn_of

    reach = np.isfinite(q).all(axis=1)
    if not reach.any():
        return int(plan.configuration), None
    return int(status_of(plan.task.resource.robot, q[reach][0])), int(turn_of(q[reach][0]))


def status_turn(plan: Plan) -> tuple[int, int | None]:
    """KUKA Status and Turn of a plan's motion (at its first reachable sample; the plan's configuration
    and None where no sample is reachable)."""
    return _status_turn(plan, plan.path.q)


def _mm(t: np.ndarray) -> np.ndarray:
    t = np.array(t, dtype=float)
    t[..., :3, 3] = m_to_mm(t[..., :3, 3])
    return t


def _m(t_mm: np.ndarray) -> np.ndarray:
    t = np.array(t_mm, dtype=float)
    t[..., :3, 3] = t[..., :3, 3] * 1e-3
    return t


def _feeds_m_s(plan: Plan, k: np.ndarray) -> np.ndarray:
    """(N,) the speed of the move that ends at sample i: the process feed on an edge, the programmed feed
    on a toolpath (the first entry repeats the second)."""
    task = plan.task
    if isinstance(task.product, ProductModel):
        return np.full(k.size, float(task.process.cutting.feed_rate_m_s))
    with np.errstate(divide="ignore"):
        v = 1e-3 / task.product.seconds_per_k(k)
    if k.size > 1:
        v[0] = v[1]
    return v


def _spindle_rpm(plan: Plan, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N,) spindle speed (rpm) and (N,) counter-clockwise (M04) at each sample: its operation's on a
    toolpath, the process's on edges."""
    task = plan.task
    procs = task.segment_processes
    if not procs or isinstance(task.product, ProductModel):
        c = task.process.cutting
        return np.full(k.size, float(c.spindle_speed_rpm)), np.full(k.size, c.spindle_direction == "ccw")
    seg = np.asarray(task.product.edge_index(k), dtype=int)
    rpm = np.array([p.cutting.spindle_speed_rpm for p in procs], dtype=float)
    ccw = np.array([p.cutting.spindle_direction == "ccw" for p in procs])
    return rpm[seg], ccw[seg]


def _check_home(plan: Plan, home_deg) -> None:
    kin = plan.task.resource.robot.kinematics
    lo, hi = rad_to_deg(kin.lower), rad_to_deg(kin.upper)
    for j, a in enumerate(home_deg):
        if not lo[j] <= a <= hi[j]:
            raise InputError("home_deg", tuple(home_deg), f"A{j + 1} = {a:g} deg is outside the robot's range "
                                                          f"{_real(lo[j], 2)} .. {_real(hi[j], 2)} deg")


def _approach_turns(plan: Plan, base_m: np.ndarray, t_mm: np.ndarray, q_ref: np.ndarray, status: int) -> np.ndarray:
    """(M,) Turn of approach poses (M, 4, 4; part frame, mm): of the joints that reach them in the plan's
    configuration, turned (A1, A4, A6) nearest the joints ``q_ref`` (M, 6) of the cut they approach; the
    Turn of ``q_ref`` where a pose is out of reach. (PTP moves read Turn; LIN moves keep the robot's.)"""
    from stiffmill.core.ik import inverse_kinematics, nearest_turn

    res = plan.task.resource
    flange = base_m @ _m(t_mm) @ invert(res.tool.flange_to_tcp)
    q, reach = inverse_kinematics(res.robot, flange, status)
    ok = reach & np.isfinite(q_ref).all(axis=1)
    q = np.where(ok[:, None], nearest_turn(res.robot, q, np.nan_to_num(q_ref)), q_ref)
    return turn_bits_deg(rad_to_deg(q))


class _Spindle:
    """The spindle's lines of a program from its hook (:class:`~.SpindleHook`) and the options."""

    def __init__(self, o: PostOptions):
        self.o, self.h = o, o.spindle

    def declarations(self) -> list[str]:
        h = self.h
        if h.kind != "subroutine":
            return []
        return [f"EXT {h.on} (REAL :IN) ; the cell's spindle-on subroutine: speed in rpm (negative: M04)",
                f"EXT {h.off} ( ) ; the cell's spindle-off subroutine",
                f"EXT {h.wait} ( ) ; the cell's subroutine that returns when the spindle runs at speed"]

    def _speed(self, rpm: float, ccw: bool) -> list[str]:
        h, turn = self.h, f"{rpm:g} rpm {'ccw (M04)' if ccw else 'cw (M03)'}"
        if h.kind == "output":
            return [f"  $OUT[{h.output}] = TRUE ; spindle on (hook output:{h.output}); {turn} set on the drive"]
        if h.kind == "analog":
            value = (-rpm if ccw else rpm) / h.full_scale_rpm
            if abs(value) > 1.0:
                raise InputError("spindle hook", h.describe(), f"{rpm:g} rpm is beyond the full scale "
                                                               f"{h.full_scale_rpm:g} rpm of the analogue output")
            return [f"  $ANOUT[{h.channel}] = {_real(value)} ; spindle {turn}: rpm / {h.full_scale_rpm:g} rpm "
                    "(full scale)"]
        if h.kind == "subroutine":
            return [f"  {h.on}({_real(-rpm if ccw else rpm, 3)}) ; spindle on: {turn}"]
        return [f"  ; no spindle hook (--spindle-hook): run the spindle at {turn}, then press Start",
                "  HALT"]

    def _wait(self) -> list[str]:
        h, o = self.h, self.o
        if h.kind == "none":
            return []
        if h.kind == "subroutine":
            return [f"  {h.wait}() ; wait for the spindle to run at speed"]
        if o.spindle_ready_input is not None:
            return [f"  WAIT FOR $IN[{o.spindle_ready_input}] ; the spindle drive reports its speed"]
        return [f"  WAIT SEC {_real(o.spindle_wait_s, 3)} ; s for the spindle to reach its speed"]

    def on(self, rpm: float, ccw: bool) -> list[str]:
        lines = self._speed(rpm, ccw) + self._wait()
        if self.o.coolant_output is not None:
            lines.append(f"  $OUT[{self.o.coolant_output}] = TRUE ; coolant on")
        return lines

    def change(self, rpm: float, ccw: bool) -> list[str]:
        """A new speed between two operations (above the part, before the plunge)."""
        if self.h.kind == "output":
            return [f"  ; the next operation runs the spindle at {rpm:g} rpm: set on the drive (hook output)"]
        return self._speed(rpm, ccw) + self._wait()

    def off(self) -> list[str]:
        h, o = self.h, self.o
        lines = [f"  $OUT[{o.coolant_output}] = FALSE ; coolant off"] if o.coolant_output is not None else []
        if h.kind == "output":
            lines.append(f"  $OUT[{h.output}] = FALSE ; spindle off")
        elif h.kind == "analog":
            lines.append(f"  $ANOUT[{h.channel}] = 0.0 ; spindle off")
        elif h.kind == "subroutine":
            lines.append(f"  {h.off}() ; spindle off")
        else:
            lines.append("  ; no spindle hook: stop the spindle")
        return lines


def _header(plan: Plan, status: int, n_comp: int | None, base_what: str, inline: bool, stem: str,
            motion_note: str, approx_note: str) -> list[str]:
    task, path, opts = plan.task, plan.path, plan.options
    base = plan.baseline
    head = [
        f"; stiffmill plan of {task.name or 'a milling task'}: KUKA KSS 8.x program (post krl)",
        f"; planner {opts.planner}, objective {opts.objective}, seed {opts.seed}; configuration S {status}",
        f"; predicted deviation: max {path.max_deviation_mm:.3f} mm, mean {path.mean_deviation_mm:.3f} mm "
        f"(baseline delta-alpha = 0: max {base.max_deviation_mm:.3f} mm, mean {base.mean_deviation_mm:.3f} mm)",
        f"; {plan.gain_note}",
        f"; compliance tables read in {task.resource.compliance.units}; process force model {task.process.force_model}",
    ]
    if n_comp is None:
        head.append("; programmed: the plan's nominal TCP poses")
    else:
        f = plan.compensation.figures_mm(path.k)
        head.append(f"; programmed: the COMPENSATED poses (stiffmill.core.compensation) at {n_comp} of {path.k.size} "
                    f"points, shifted against the predicted deviation (uncompensated max {f['uncompensated_max_mm']:.3f} mm, "
                    f"predicted residual max {f['residual_max_mm']:.4f} mm); the nominal poses elsewhere")
    head += [
        f"; poses: the TCP in the part frame $BASE = {base_what} (X, Y, Z mm; A, B, C deg, Z-Y'-X''), Status and "
        "Turn of the planned joints, no external axes; "
        + (f"{path.k.size} points inline" if inline else f"{path.k.size} points XP1..XP{path.k.size} in {stem}.dat"),
        motion_note, approx_note,
    ]
    return head


def krl_program(plan: Plan, name: str = "stiffmill", options: PostOptions | None = None) -> tuple[str, str]:
    """(src, dat) texts of the KRL program of a plan (see the module docstring)."""
    o = PostOptions() if options is None else options
    if not isinstance(o, PostOptions):
        raise InputError("post options", o, "must be PostOptions")
    prog = module_name(name).upper()
    task, path = plan.task, plan.path
    _check_home(plan, o.home_deg)
    base_m, base_what = part_frame(plan)
    frames_base, q, n_comp = programmed_poses(plan)
    frames = _mm(invert(base_m) @ frames_base)
    k = np.asarray(path.k, dtype=float)
    n = k.size
    status, _ = _status_turn(plan, q)
    turn = turn_bits_deg(rad_to_deg(q))
    tool_axis = frames[:, :3, 2]
    rapid = float(o.rapid_m_s if o.rapid_m_s is not None else getattr(task.product, "rapid_m_s", DEFAULT_RAPID_M_S))

    # the moves: move i goes from sample i - 1 to sample i
    link = np.zeros(n, dtype=bool)
    link[1:] = task.product.links_between(k)
    spin = np.zeros(n, dtype=bool)  # a turn of the spindle in place (a corner stop of the plan)
    spin[1:] = (k[1:] == k[:-1]) & ~link[1:]
    cut = ~link & ~spin
    cut[0] = False  # the first point is the plunge's
    step = np.zeros(n)
    step[1:] = np.linalg.norm(np.diff(frames[:, :3, 3], axis=0), axis=1)
    moving = cut & (step > _TINY_MM)
    spacing = float(np.median(step[moving])) if moving.any() else float("nan")
    if o.approximation_mm is not None:
        approx = float(o.approximation_mm)
        approx_note = f"; approximation: $APO.CDIS = {approx:.4f} mm (option approximation_mm)"
    else:
        approx = o.approximation_fraction * spacing if np.isfinite(spacing) else 0.0
        approx_note = (f"; approximation: $APO.CDIS = {approx:.4f} mm = {o.approximation_fraction:g} x the median point "
                       f"spacing {spacing:.4f} mm (the controller approximates at most half a move)")
    # the turns in place: every step but a turn's last approximated by orientation (C_ORI)
    nxt_spin = np.zeros(n, dtype=bool)
    nxt_spin[:-1] = spin[1:]
    if spin.any():
        turn_step = np.degrees(np.abs(np.diff(np.unwrap(np.asarray(path.dalpha, dtype=float)))))
        turn_step = float(np.median(turn_step[spin[1:]]))
    else:
        turn_step = float("nan")
    approx_ori = o.approximation_fraction * turn_step if np.isfinite(turn_step) else 0.0
    # a corner: the path turns by more than corner_deg at sample i between two cutting moves
    corner = np.zeros(n, dtype=bool)
    if n > 2:
        d = np.diff(frames[:, :3, 3], axis=0)
        u = d / np.maximum(np.linalg.norm(d, axis=1), _TINY_MM)[:, None]
        cos = np.einsum("ij,ij->i", u[:-1], u[1:])
        corner[1:-1] = moving[1:-1] & moving[2:] & (cos < np.cos(np.radians(o.corner_deg)))
    feed = _feeds_m_s(plan, k)
    nxt_cut = np.zeros(n, dtype=bool)
    nxt_cut[:-1] = cut[1:]
    hard = cut & (~nxt_cut | corner)  # a run of cutting moves ends here with an exact stop
    new_feed = np.zeros(n, dtype=bool)
    new_feed[:-1] = np.abs(feed[1:] - feed[:-1]) > 1e-12
    soft = cut & nxt_cut & ~corner & new_feed  # ... or approximated into the next run at a new feed
    ends = np.flatnonzero(hard | soft)
    spline = o.motion == "spline"
    inline = n > o.max_dat_points
    rpm, ccw = _spindle_rpm(plan, k)
    spindle = _Spindle(o)

    n_spin, n_corner, n_link = int(spin.sum()), int(corner.sum()), int(link.sum())
    n_turns = int(np.count_nonzero(np.diff(np.concatenate([[0], spin.astype(np.int8)])) == 1))  # runs of turn points
    stops = (f"exact stops at {n_turns} turns of the spindle in place ({n_spin} LIN points, C_ORI but the last), "
             f"{n_corner} direction changes over "
             f"{o.corner_deg:g} deg, {n_link} links between segments and the end")
    motion_note = (f"; motion: SPLINE blocks of {o.spline_segment} segments (at most {o.spline_block_points} each) "
                   f"through every point; {stops}" if spline else
                   f"; motion: LIN with C_DIS; {stops}")
    head = _header(plan, status, n_comp, base_what, inline, module_name(name), motion_note, approx_note)

    # the poses: the samples, and the approach, link and end points beside them
    texts = pos_texts(frames, status, turn)
    target = texts if inline else [f"XP{i + 1}" for i in range(n)]

    links = np.flatnonzero(link)
    # per link j: up from the last point of the cut (i - 1), over the next start (i), down to the plunge
    aux_i = np.concatenate([[0, 0, n - 1], np.ravel(np.column_stack([links - 1, links, links]))]).astype(int)
    aux_mm = np.concatenate([[o.safe_height_mm, o.plunge_mm, o.safe_height_mm],
                             np.tile([o.safe_height_mm, o.safe_height_mm, o.plunge_mm], links.size)])
    aux_t = frames[aux_i].copy()
    aux_t[:, :3, 3] -= tool_axis[aux_i] * aux_mm[:, None]
    aux_turn = _approach_turns(plan, base_m, aux_t, q[aux_i], status)
    aux_names = ["XSM_SAFE", "XSM_ENTRY", "XSM_EXIT"] + [f"XSM_L{j + 1}_{w}" for j in range(links.size)
                                                         for w in ("UP", "OVER", "DOWN")]
    aux_texts = pos_texts(aux_t, status, aux_turn)

    tool = task.resource.tool
    tool_t = frame_text(_mm(tool.flange_to_tcp))
    com = m_to_mm(np.asarray(tool.com_m, dtype=float))
    load_t = _no_negative_zero(f"{{M {tool.mass_kg:.4f},CM {{X {com[0]:.4f},Y {com[1]:.4f},Z {com[2]:.4f},"
                               "A 0.0000,B 0.0000,C 0.0000},J {X 0.0000,Y 0.0000,Z 0.0000}}")
    base_t = frame_text(_mm(base_m))
    home = "{" + ",".join(f"A{j + 1} {_real(a, 4)}" for j, a in enumerate(o.home_deg)) + "}"

    dat = ["&ACCESS RVP", "&REL 1", f"DEFDAT {prog} PUBLIC",
           f"; the points of {prog} (stiffmill): POS in the part frame (mm, deg), HOME in deg",
           f"DECL AXIS XSM_HOME={home}"]
    dat += [f"DECL POS {nm}={tx}" for nm, tx in zip(aux_names, aux_texts)]
    if o.data == "program":
        dat += [f"DECL FRAME SM_TOOL={tool_t}", f"DECL FRAME SM_BASE={base_t}", f"DECL LOAD SM_LOAD={load_t}"]
    if not inline:
        dat += [f"DECL POS XP{i + 1}={text}" for i, text in enumerate(texts)]
    dat.append("ENDDAT")

    vel = rad_to_deg(task.resource.robot.kinematics.velocity)
    src = ["&ACCESS RVP", "&REL 1", f"DEF {prog}( )", *spindle.declarations(), *head,
           ";FOLD INI", "  ;FOLD BASISTECH INI",
           f"  GLOBAL INTERRUPT DECL {STOPMESS_INTERRUPT} WHEN $STOPMESS==TRUE DO IR_STOPM ( )",
           f"  INTERRUPT ON {STOPMESS_INTERRUPT}", "  BAS (#INITMOV,0 )", "  ;ENDFOLD (BASISTECH INI)", ";ENDFOLD (INI)"]
    if o.data == "numbered":
        src += [";FOLD TOOL, BASE, LOAD: the controller's numbered data sets (stiffmill's values to enter or check)",
                f"  ; TOOL_DATA[{o.tool_no}] = {tool_t} ; tool {tool.name}: the TCP in the flange frame (mm, deg)",
                f"  ; LOAD_DATA[{o.load}] = {load_t} ; its mass (kg) and centre of mass in the flange frame "
                "(mm); inertia not modelled (0 kg m^2)",
                f"  ; BASE_DATA[{o.base_no}] = {base_t} ; {base_what} in the robot base (mm, deg)",
                f"  $TOOL = TOOL_DATA[{o.tool_no}]", f"  $LOAD = LOAD_DATA[{o.load}]", f"  $BASE = BASE_DATA[{o.base_no}]"]
    else:
        src += [";FOLD TOOL, BASE, LOAD: stiffmill's values (declared in the .dat)",
                f"  $TOOL = SM_TOOL ; tool {tool.name}: the TCP in the flange frame (mm, deg)",
                "  $LOAD = SM_LOAD ; its mass (kg) and centre of mass in the flange frame (mm)",
                f"  $BASE = SM_BASE ; {base_what} in the robot base (mm, deg)"]
    src += ["  $IPO_MODE = #BASE ; the tool on the flange, the part in the base", ";ENDFOLD",
            ";FOLD SPEEDS: PTP in % of each axis's maximum, CP in m/s"]
    src += [f"  $VEL_AXIS[{j + 1}] = {_real(o.ptp_vel_pct, 3)} ; % (A{j + 1}: {o.ptp_vel_pct * vel[j] / 100:.1f} of "
            f"{vel[j]:.1f} deg/s)" for j in range(6)]
    src += [f"  $ACC_AXIS[{j + 1}] = {_real(o.ptp_acc_pct, 3)} ; % of A{j + 1}'s maximum acceleration" for j in range(6)]
    src += [f"  $VEL.CP = {_real(rapid)} ; m/s: the rapid speed of the approach and the links",
            f"  $ACC.CP = {_real(o.cp_acc_m_s2, 4)} ; m/s^2 path acceleration",
            f"  $VEL.ORI1 = {_real(o.ori_vel_deg_s, 3)} ; deg/s swivel speed of the tool axis",
            f"  $VEL.ORI2 = {_real(o.ori_vel_deg_s, 3)} ; deg/s rotation about the tool axis (the planned spindle turn)",
            f"  $ACC.ORI1 = {_real(o.ori_acc_deg_s2, 3)} ; deg/s^2",
            f"  $ACC.ORI2 = {_real(o.ori_acc_deg_s2, 3)} ; deg/s^2",
            f"  $ORI_TYPE = #{o.ori_type} ; orientation "
            + {"VAR": "interpolated along the path (the planned spindle heading)",
               "CONSTANT": "held constant (ignores the planned heading between points)",
               "JOINT": "interpolated in the wrist joints"}[o.ori_type],
            f"  $APO.CDIS = {_real(approx, 4)} ; mm approximation distance (see the header)",
            f"  $APO.CORI = {_real(approx_ori, 4)} ; deg approximation of the steps of a turn in place "
            f"({o.approximation_fraction:g} x the median step)",
            f"  $ADVANCE = {o.advance} ; motions planned ahead (approximation needs at least 1)", ";ENDFOLD",
            f"  PTP XSM_HOME ; HOME {home} deg (the cell's home position, options)"]
    src += spindle.on(float(rpm[0]), bool(ccw[0]))
    src += [f"  PTP XSM_SAFE ; {o.safe_height_mm:g} mm above the first point along the tool axis, at the PTP speed",
            f"  LIN XSM_ENTRY ; {o.plunge_mm:g} mm above the first point, at the rapid speed",
            f"  $VEL.CP = {_real(o.plunge_m_s)} ; m/s plunge feed over the last {o.plunge_mm:g} mm along the tool axis",
            f"  LIN {target[0]} ; plunge to the first point of the cut (k {k[0]:g})"]

    # every sample's line in one %-format (the comments of the few turns in place filled one by one)
    cells = np.empty((n, 3), dtype=object)
    if spline:
        cells[:, 0] = np.where(spin, "  LIN ", f"    {o.spline_segment} ")
        cells[:, 2] = np.where(spin & nxt_spin, " C_ORI", "")
    else:
        cells[:, 0] = "  LIN "
        cells[:, 2] = np.where(cut & ~hard, " C_DIS", np.where(spin & nxt_spin, " C_ORI", ""))
    cells[:, 1] = target
    comment = np.full(n, "", dtype=object)
    da = rad_to_deg(path.dalpha)
    for i in np.flatnonzero(spin).tolist():
        comment[i] = f" ; turn the spindle in place at k {k[i]:g}: delta-alpha {da[i]:.3f} deg"
    fmt_cells = np.column_stack([cells[:, 0], cells[:, 1], cells[:, 2], comment])
    lines = ("%s%s%s%s\n" * n % tuple(fmt_cells.ravel().tolist())).split("\n")[:-1]

    speed = o.plunge_m_s
    cur_rpm = float(rpm[0])
    i = 1
    while i < n:
        if link[i]:
            j = int(np.searchsorted(links, i)) + 1
            src += [f"  $VEL.CP = {_real(rapid)} ; m/s rapid speed: off the part and over the next segment",
                    f"  LIN XSM_L{j}_UP ; retract {o.safe_height_mm:g} mm along the tool axis",
                    f"  LIN XSM_L{j}_OVER ; link to {o.safe_height_mm:g} mm above the next segment's start"]
            if abs(rpm[i] - cur_rpm) > 1e-9 or ccw[i] != ccw[i - 1]:
                src += spindle.change(float(rpm[i]), bool(ccw[i]))
                cur_rpm = float(rpm[i])
            src += [f"  LIN XSM_L{j}_DOWN ; approach to {o.plunge_mm:g} mm above it",
                    f"  $VEL.CP = {_real(o.plunge_m_s)} ; m/s plunge feed",
                    f"  LIN {target[i]} ; plunge to the segment start (k {k[i]:.6g})"]
            speed = o.plunge_m_s
            i += 1
            continue
        if spin[i]:
            src.append(lines[i])
            i += 1
            continue
        e = int(ends[np.searchsorted(ends, i)])  # the run of cutting moves i..e
        if abs(feed[i] - speed) > 1e-12:
            src.append(f"  $VEL.CP = {_real(feed[i])} ; m/s programmed feed")
            speed = feed[i]
        if not spline:
            src += lines[i:e + 1]
        else:
            for a in range(i, e + 1, o.spline_block_points):
                b = min(a + o.spline_block_points - 1, e)
                joined = b < e or soft[e]
                src.append(f"  SPLINE ; k {k[a - 1]:.6g} .. {k[b]:.6g}, points {a + 1}..{b + 1}")
                src += lines[a:b + 1]
                src.append("  ENDSPLINE C_SPL ; approximated into the next block" if joined else "  ENDSPLINE")
        i = e + 1
    src += [f"  $VEL.CP = {_real(rapid)} ; m/s rapid speed",
            f"  LIN XSM_EXIT ; end of the cut: {o.safe_height_mm:g} mm up along the tool axis",
            *spindle.off(), "  PTP XSM_HOME ; HOME", "END"]
    return "\n".join(src) + "\n", "\n".join(dat) + "\n"


def post(plan: Plan, name: str, options: PostOptions) -> dict[str, str]:
    """The KRL program's files: ``<name>.src`` and ``<name>.dat`` (``name`` as a KRL module name, which the
    controller requires to be the file's name)."""
    src, dat = krl_program(plan, name, options)
    stem = module_name(name)
    return {f"{stem}.src": src, f"{stem}.dat": dat}

