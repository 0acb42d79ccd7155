"""KUKA KRL post-processor: a plan as a ``.src`` program with its ``.dat`` data list.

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
from stiffmill.core.ik import status_of, turn_of
from stiffmill.core.planning.plan import Plan

__all__ = ["krl_program", "frame_text", "e6pos_text", "parse_e6pos"]


def _name(s: str) -> str:
    n = re.sub(r"[^A-Za-z0-9_]", "_", s).upper().strip("_") or "STIFFMILL"
    return ("P" + n if n[0].isdigit() else n)[:24]


def frame_text(t: np.ndarray) -> str:
    """A KRL FRAME aggregate {X, Y, Z, A, B, C} (mm, deg) of a (4, 4) transform in m."""
    a, b, c = np.degrees(euler_zyx_from_matrix(t[:3, :3]))
    x, y, z = t[:3, 3] * 1e3
    return f"{{X {x:.4f},Y {y:.4f},Z {z:.4f},A {a:.4f},B {b:.4f},C {c:.4f}}}"


def e6pos_text(t: np.ndarray, status: int, turn: int) -> str:
    return frame_text(t)[:-1] + f",S {status},T {turn},E1 0.0,E2 0.0,E3 0.0,E4 0.0,E5 0.0,E6 0.0}}"


def parse_e6pos(text: str) -> dict:
    """Fields of a FRAME/E6POS aggregate as numbers (for checking a program)."""
    return {k: float(v) for k, v in re.findall(r"([A-Z][A-Z0-9]*) (-?[0-9.]+(?:[eE][-+]?\d+)?)", text)}


def krl_program(plan: Plan, name: str = "stiffmill", approach_mm: float = 50.0, plunge_m_s: float = 0.001,
                approximation_mm: float = 0.5) -> tuple[str, str]:
    """(src, dat) texts of the KRL program for ``plan``."""
    prog = _name(name)
    path, task = plan.path, plan.task
    robot = task.resource.robot
    reach = np.isfinite(path.q).all(axis=1)
    status = status_of(robot, np.where(reach[:, None], path.q, 0.0))
    turn = turn_of(np.where(reach[:, None], path.q, 0.0))
    tool_axis = path.tcp_frames[:, :3, 2]
    up_start = path.tcp_frames[0].copy()
    up_start[:3, 3] -= tool_axis[0] * approach_mm * 1e-3
    up_end = path.tcp_frames[-1].copy()
    up_end[:3, 3] -= tool_axis[-1] * approach_mm * 1e-3
    stop_idx = {i for i in range(1, path.k.size) if path.k[i] == path.k[i - 1]}
    stop_idx |= {i - 1 for i in stop_idx}
    feed = task.process.cutting.feed_rate_m_s
    o = plan.options
    head = [
        f"; stiffmill plan of {task.name or 'a milling task'}",
        f"; planner {o.planner}, objective {o.objective}, seed {o.seed}; configuration S {plan.configuration}",
        f"; predicted deviation: max {path.max_deviation_mm:.3f} mm, mean {path.mean_deviation_mm:.3f} mm "
        f"(baseline delta-alpha = 0: max {plan.baseline.max_deviation_mm:.3f} mm, mean {plan.baseline.mean_deviation_mm:.3f} mm)",
        f"; compliance tables read in {task.resource.compliance.torque_unit}",
        "; poses: TCP in the robot base frame ($BASE = robot base), mm and deg",
    ]
    dat = ["&ACCESS RVP", "&REL 1", f"DEFDAT {prog} PUBLIC", *head,
           f"DECL FRAME SM_BASE={frame_text(np.eye(4))}",
           f"DECL FRAME SM_TOOL={frame_text(task.resource.tool.flange_to_tcp)}",
           f"DECL E6POS XSM_APPROACH={e6pos_text(up_start, int(status[0]), int(turn[0]))}",
           f"DECL E6POS XSM_RETRACT={e6pos_text(up_end, int(status[-1]), int(turn[-1]))}"]
    for i in range(path.k.size):
        dat.append(f"DECL E6POS XP{i + 1}={e6pos_text(path.tcp_frames[i], int(status[i]), int(turn[i]))}")
    dat.append("ENDDAT")
    src = ["&ACCESS RVP", "&REL 1", f"DEF {prog}( )", *head,
           "  $BASE = SM_BASE", "  $TOOL = SM_TOOL", "  $ADVANCE = 3",
           "  $VEL.CP = 0.2", "  PTP XSM_APPROACH",
           f"  $VEL.CP = {plunge_m_s:g} ; plunge (m/s)", "  LIN XP1",
           f"  $VEL.CP = {feed:g} ; programmed feed (m/s)", f"  $APO.CDIS = {approximation_mm:g}"]
    for i in range(1, path.k.size):
        exact = i in stop_idx or i == path.k.size - 1
        comment = f" ; k {path.k[i]:g}" + (" stop: turn the spindle" if i in stop_idx else "")
        src.append(f"  LIN XP{i + 1}{'' if exact else ' C_DIS'}{comment}")
    src += ["  $VEL.CP = 0.05", "  LIN XSM_RETRACT", "END"]
    return "\n".join(src) + "\n", "\n".join(dat) + "\n"
