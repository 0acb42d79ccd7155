"""KUKA KRL post-processor: a :class:`~stiffmill.core.planning.plan.Plan` as a ``.src`` program and ``.dat`` list.

Poses are E6POS (X, Y, Z in mm; A, B, C in deg, KUKA's Z-Y'-X'' angles; Status and Turn; no external
axes) of the TCP in the robot base frame, with ``$BASE`` = the robot base and ``$TOOL`` = the flange->TCP
frame of the tool. The program approaches above the start (PTP), plunges at ``plunge_m_s`` (the seed used
0.001 m/s), mills at the programmed feed as ``$VEL.CP`` with approximated LIN moves (exact stops where the
plan stops at a corner to turn the spindle), and retracts.
"""
from __future__ import annotations

import re

import numpy as np

from stiffmill.core.frames import euler_zyx_from_matrix
from stiffmill.core.planning.plan import Plan
from stiffmill.core.product import ProductModel

from .units import m_to_mm, rad_to_deg

__all__ = ["krl_program", "status_turn", "frame_text", "frame_texts", "e6pos_text", "e6pos_texts", "parse_e6pos",
           "turn_bits_deg"]


def _name(s: str) -> str:
    n = re.sub(r"[^A-Za-z0-9_]", "_", s).upper().strip("_") or "STIFFMILL"
    return ("P" + n if n[0].isdigit() else n)[:24]


def frame_texts(t_mm: np.ndarray) -> list[str]:
    """KRL FRAME aggregates {X, Y, Z, A, B, C} (mm, deg) of (N, 4, 4) transforms in mm, the angles in one
    vectorised pass."""
    return _pose_texts(t_mm, "{X %.4f,Y %.4f,Z %.4f,A %.4f,B %.4f,C %.4f}")


def _pose_texts(t_mm: np.ndarray, fmt: str, *columns) -> list[str]:
    """``fmt`` % (X, Y, Z, A, B, C, *columns' values) for each of (N, 4, 4) transforms in mm: one ``%``-format
    over all of them (``'%.4f' % x`` is ``f'{x:.4f}'``)."""
    t = np.asarray(t_mm, dtype=float).reshape(-1, 4, 4)
    abc = rad_to_deg(euler_zyx_from_matrix(t[:, :3, :3]))
    n = min([t.shape[0], *(len(col) for col in columns)])  # as zip: the shortest
    cells = np.empty((n, 6 + len(columns)), dtype=object)
    cells[:, :3], cells[:, 3:6] = t[:n, :3, 3], abc[:n]
    for j, col in enumerate(columns):
        cells[:, 6 + j] = col[:n]
    return ((fmt + "\n") * n % tuple(cells.ravel().tolist())).split("\n")[:-1]


def frame_text(t_mm: np.ndarray) -> str:
    """A KRL FRAME aggregate {X, Y, Z, A, B, C} (mm, deg) of a (4, 4) transform in mm."""
    return frame_texts(t_mm)[0]


def e6pos_texts(t_mm: np.ndarray, status: int, turn) -> list[str]:
    """E6POS aggregates (a FRAME with Status, Turn and no external axes) of (N, 4, 4) transforms in mm."""
    turn = [int(tn) for tn in np.atleast_1d(np.asarray(turn)).tolist()]
    fmt = "{X %.4f,Y %.4f,Z %.4f,A %.4f,B %.4f,C %.4f,S " + f"{status}".replace("%", "%%") + \
          ",T %d,E1 0.0,E2 0.0,E3 0.0,E4 0.0,E5 0.0,E6 0.0}"
    return _pose_texts(t_mm, fmt, turn)


def e6pos_text(t_mm: np.ndarray, status: int, turn: int) -> str:
    return e6pos_texts(t_mm, status, [turn])[0]


def parse_e6pos(text: str) -> dict:
    """Fields of a FRAME/E6POS aggregate as numbers (for checking a program)."""
    return {k: float(v) for k, v in re.findall(r"([A-Z][A-Z0-9]*) (-?[0-9.]+(?:[eE][-+]?\d+)?)", text)}


def turn_bits_deg(q_deg) -> np.ndarray:
    """KUKA Turn of joint values in deg (..., 6): bit i set when axis i+1 is negative."""
    q = np.nan_to_num(np.asarray(q_deg, dtype=float))
    return np.sum((q < 0).astype(int) << np.arange(6), axis=-1)


def status_turn(plan: Plan) -> tuple[int, int | None]:
    """KUKA Status and Turn of a plan's motion (at its first reachable sample; the plan's configuration
    and None where no sample is reachable)."""
    from stiffmill.core.ik import status_of, turn_of

    q = plan.path.q
    reach = np.isfinite(q).all(axis=1)
    if not reach.any():
        return int(plan.configuration), None
    return int(status_of(plan.task.resource.robot, q[reach][0])), int(turn_of(q[reach][0]))


def _mm(t: np.ndarray) -> np.ndarray:
    t = np.array(t, dtype=float)
    t[..., :3, 3] = m_to_mm(t[..., :3, 3])
    return t


#: beyond this many points the positions are written inline in the .src: a .dat of 10,000 E6POS
#: declarations is more than a KRC controller's data list takes
MAX_DAT_POINTS = 1000


def _feeds_m_s(plan: Plan, k: np.ndarray) -> np.ndarray:
    """(N,) the speed of the move that ends at sample i: the process feed on an edge, the programmed feed
    on a toolpath (the first entry repeats the second)."""
    task = plan.task
    if isinstance(task.product, ProductModel):
        return np.full(k.size, float(task.process.cutting.feed_rate_m_s))
    v = 1e-3 / task.product.seconds_per_k(k)
    if k.size > 1:
        v[0] = v[1]
    return v


def krl_program(plan: Plan, name: str = "stiffmill", approach_mm: float = 50.0, plunge_m_s: float = 0.001,
                approximation_mm: float = 0.5, rapid_m_s: float = 0.2, clearance_mm: float = 2.0) -> tuple[str, str]:
    """(src, dat) texts of the KRL program of a plan.

    A toolpath's links between cutting segments become a retract (``approach_mm`` along the tool axis), a
    LIN at ``rapid_m_s`` (the product's rapid speed) to above the next segment's start, down at that
    speed to ``clearance_mm`` above it, and a plunge of that clearance at ``plunge_m_s``; programs of more
    than :data:`MAX_DAT_POINTS` points carry their positions inline in the .src.
    """
    prog = _name(name)
    path, task, opts = plan.path, plan.task, plan.options
    frames = _mm(path.tcp_frames)
    k = np.asarray(path.k, dtype=float)
    status, _ = status_turn(plan)
    turn = turn_bits_deg(rad_to_deg(path.q))
    tool_axis = frames[:, :3, 2]

    def above(i: int, mm: float = approach_mm) -> np.ndarray:
        t = frames[i].copy()
        t[:3, 3] -= tool_axis[i] * mm
        return t

    n = k.size
    stop = np.zeros(n, dtype=bool)  # exact stops: both samples of a turn in place at a corner
    stop[1:] = k[1:] == k[:-1]
    stop[:-1] |= stop[1:].copy()
    link_to = np.zeros(n + 1, dtype=bool)  # i: the move to sample i is a link between toolpath segments
    link_to[np.flatnonzero(task.product.links_between(k)) + 1] = True
    feeds = _feeds_m_s(plan, k)
    inline = k.size > MAX_DAT_POINTS
    base = plan.baseline
    head = [
        f"; stiffmill plan of {task.name or 'a milling task'}",
        f"; planner {opts.planner}, objective {opts.objective}, seed {opts.seed}; configuration S {status}",
        f"; predicted deviation: max {path.max_deviation_mm:.3f} mm, mean {path.mean_deviation_mm:.3f} mm "
        f"(baseline delta-alpha = 0: max {base.max_deviation_mm:.3f} mm, mean {base.mean_deviation_mm:.3f} mm)",
        f"; {plan.gain_note}",
        f"; compliance tables read in {task.resource.compliance.units}; process force model {task.process.force_model}",
        "; poses: TCP in the robot base frame ($BASE = robot base), mm and deg"
        + (f"; {k.size} points, written inline" if inline else ""),
    ]
    dat = ["&ACCESS RVP", "&REL 1", f"DEFDAT {prog} PUBLIC", *head,
           f"DECL FRAME SM_BASE={frame_text(np.eye(4))}",
           f"DECL FRAME SM_TOOL={frame_text(_mm(task.resource.tool.flange_to_tcp))}",
           f"DECL E6POS XSM_APPROACH={e6pos_text(above(0), status, int(turn[0]))}",
           f"DECL E6POS XSM_RETRACT={e6pos_text(above(k.size - 1), status, int(turn[-1]))}"]
    texts = e6pos_texts(frames, status, turn)
    if not inline:
        dat += [f"DECL E6POS XP{i + 1}={text}" for i, text in enumerate(texts)]
    dat.append("ENDDAT")

    pos = texts if inline else [f"XP{i + 1}" for i in range(n)]
    src = ["&ACCESS RVP", "&REL 1", f"DEF {prog}( )", *head,
           "  $BASE = SM_BASE", "  $TOOL = SM_TOOL", "  $ADVANCE = 3",
           f"  $VEL.CP = {rapid_m_s:g}", "  PTP XSM_APPROACH",
           f"  $VEL.CP = {plunge_m_s:g} ; plunge (m/s)", f"  LIN {pos[0]}",
           f"  $VEL.CP = {feeds[min(1, n - 1)]:g} ; programmed feed (m/s)", f"  $APO.CDIS = {approximation_mm:g}"]
    # each sample's LIN in one %-format: exact where the plan stops, at the end and before a link
    exact = stop.copy()
    exact[-1:] = True
    exact |= link_to[1:]
    cells = np.empty((n, 4), dtype=object)
    cells[:, 0] = pos
    cells[:, 1] = np.where(exact, "", " C_DIS")
    cells[:, 2] = k
    cells[:, 3] = np.where(stop, " stop: turn the spindle", "")
    lin = ("  LIN %s%s ; k %g%s\n" * n % tuple(cells.ravel().tolist())).split("\n")
    feed, link = feeds.tolist(), link_to.tolist()
    speed = feed[min(1, n - 1)]
    for i in range(1, n):
        if link[i]:  # leave the part, move above the next cut, plunge
            src += [f"  $VEL.CP = {rapid_m_s:g}", f"  LIN {e6pos_text(above(i - 1), status, int(turn[i - 1]))} ; retract",
                    f"  LIN {e6pos_text(above(i), status, int(turn[i]))} ; link",
                    f"  LIN {e6pos_text(above(i, clearance_mm), status, int(turn[i]))} ; approach",
                    f"  $VEL.CP = {plunge_m_s:g} ; plunge (m/s)", f"  LIN {pos[i]} ; k {k[i]:g} segment start",
                    f"  $VEL.CP = {feed[min(i + 1, n - 1)]:g} ; programmed feed (m/s)"]
            speed = feed[min(i + 1, n - 1)]
            continue
        if abs(feed[i] - speed) > 1e-12:
            src.append(f"  $VEL.CP = {feed[i]:g} ; programmed feed (m/s)")
            speed = feed[i]
        src.append(lin[i])
    src += [f"  $VEL.CP = {min(rapid_m_s, 0.05):g}", "  LIN XSM_RETRACT", "END"]
    return "\n".join(src) + "\n", "\n".join(dat) + "\n"
