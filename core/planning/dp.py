"""Globally optimal motion on the RMP grid by dynamic programming.

The path visits every k column of the grid once, moving from column i to i+1 by a change of
delta_alpha of a few grid steps; at a corner the change is centred on the jump -phi_m that keeps the tool's
heading (see :mod:`.rmp`). A transition is allowed when both states are valid and every joint makes its
change in the time the feed takes for that stretch (the motion rule of :mod:`.rmp`, evaluated joint by
joint over whole rows in single precision for speed); the configuration is the grid's. Among all such grid
paths from the start to the goal state (Eq. 15) the one of least objective is found exactly: mechanical work and mean deviation are sums over transitions; the maximum
deviation is a bottleneck (minimax), ties broken by the mean. With free ends (every objective but the
mechanical work) the start and goal are part of the optimum instead of Eq. (15)'s.

Transitions are tried for |delta_alpha change| = 0, 1, 2, ... grid steps until two successive sizes
admit no transition anywhere (joint motion grows with the change, so larger ones are not feasible either),
or the sound bound sum_j(v_j) dt / d_alpha is reached.
"""
from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from ..errors import PlanningError
from .grid import RmpGrid, describe_ranges, invalid_k_ranges, start_goal_columns
from .objectives import DEFAULT_EPSILON, MEAN_OBJECTIVES, check_objective
from .rmp import joint_speed_limits, joint_within_limit

__all__ = ["DpResult", "plan_dp", "transition_shifts", "transition_steps"]


@dataclass(frozen=True)
class DpResult:
    """The optimal grid path as (row, column) index pairs, k never decreasing, and its objective value.

    Each k row appears once, except at corners where a stop is allowed: there the path lists the columns
    the tool turns through (same row).
    """

    rows: np.ndarray
    columns: np.ndarray
    value: float
    objective: str
    seconds: float
    max_shift: int


def transition_shifts(grid: RmpGrid) -> np.ndarray:
    """(nk - 1,) column shift that keeps the tool's heading from row i to i+1 (non-zero at corners)."""
    theta = grid.space.heading_offset(grid.k)
    return -np.rint(np.diff(theta) / grid.dalpha_step).astype(int)


def plan_dp(grid: RmpGrid, objective: str = "mechanical-work", epsilon: float = DEFAULT_EPSILON,
            start: int | None = None, goal: int | None = None, free_ends: bool | None = None) -> DpResult:
    """The optimal grid path for ``objective`` (see :data:`~.objectives.OBJECTIVES`): the mechanical work,
    the maximum deviation, or the mean of the objective's state cost (:meth:`RmpGrid.state_cost_of`).

    ``start``/``goal`` are column indices; by default those of Eq. (15). With ``free_ends`` (the default
    for every objective but the paper's mechanical work) the path may start and end at any valid
    delta-alpha, and the optimum is over all of them: every constant heading of the grid is then one of
    the paths the DP compares.

    The steps: the allowed transitions between neighbouring rows and their costs
    (:func:`transition_steps`), the forward pass over the rows with the turns at corner stops
    (:func:`_forward`), and the path read back from the goal (:func:`_backtrack`).
    """
    check_objective(objective)
    t0 = time.perf_counter()
    if free_ends is None:
        free_ends = objective != "mechanical-work" and start is None and goal is None
    s0, g0 = start_goal_columns(grid, objective)
    na = _columns(grid)
    start = (s0 if start is None else int(start)) % na
    goal = (g0 if goal is None else int(goal)) % na
    cost = np.where(grid.valid, grid.state_cost_of(objective), np.inf)[:, :na]
    offsets, step_all = transition_steps(grid, objective, epsilon)
    first = np.flatnonzero(np.isfinite(cost[0])) if free_ends else np.array([start])
    value, second, back, turns = _forward(grid, objective, epsilon, cost, offsets, step_all, first)
    if free_ends and np.isfinite(value[-1]).any():
        last = value[-1] if objective != "max" else np.where(value[-1] <= value[-1].min() * (1 + 1e-12), second[-1], np.inf)
        goal = int(np.argmin(last))
    if not np.isfinite(value[-1, goal]):
        raise PlanningError(f"the goal state (k = {grid.k[-1]:g}, delta-alpha = {np.degrees(grid.dalpha[goal]):g} deg) "
                            "cannot be reached by a valid motion from the start")
    rows, cols = _backtrack(grid, back, turns, goal)
    return DpResult(rows, cols, float(value[-1, goal]), objective, time.perf_counter() - t0,
                    int(np.max(np.abs(offsets))))


def _columns(grid: RmpGrid) -> int:
    """Distinct delta-alpha columns: a full turn is a circle, its last column is its first."""
    return grid.dalpha.size - 1 if grid.circular else grid.dalpha.size


def transition_steps(grid: RmpGrid, objective: str, epsilon: float = DEFAULT_EPSILON) -> tuple[np.ndarray, np.ndarray]:
    """The allowed transitions between neighbouring rows and their step costs.

    Transitions into (row i+1, column j) come from column j - shift_i - d of row i, for d = 0, +1, -1,
    +2, ... until two successive sizes |d| admit none (or the sound bound sum_j(v_j) dt / d_alpha). A
    transition is allowed where both states are valid and every joint satisfies the motion rule of
    :mod:`.rmp` (:func:`~.rmp.joint_within_limit`), tested densely joint by joint over cache-sized
    (nk-1, na) arrays in single precision (0.5 urad of rounding against steps of ~0.1 rad).

    Returns ``offsets`` (D,) and ``steps`` (nk-1, D, na), inf where a transition is not allowed.
    """
    space = grid.space
    circular = grid.circular
    na = _columns(grid)
    cost = np.where(grid.valid, grid.state_cost_of(objective), np.inf)[:, :na]
    q = grid.q[:, :na]
    shift = transition_shifts(grid)
    dk = np.diff(grid.k)
    dt = dk * space.seconds_per_k(grid.k[1:])
    theta_deg = np.degrees(space.heading_offset(grid.k))
    step_deg = np.degrees(grid.dalpha_step)
    v = joint_speed_limits(space.task, space.thresholds)
    links = space.link_rows(grid.k)  # rows across a link between toolpath segments: _link_relax plans them
    dt_cut = np.delete(dt, links)
    bound = int(min(na - 1, np.ceil(np.sum(v) * (dt_cut.max() if dt_cut.size else 0.0) / grid.dalpha_step)))
    cap = space.task.product.max_turn_deg_per_k  # a toolpath's planning bound on turns within a cut
    if cap is not None:
        dk_cut = np.delete(dk, links)
        bound = min(bound, int(np.ceil(cap * (dk_cut.max() if dk_cut.size else 0.0) / step_deg - 1e-9)))
    q_joint = [np.ascontiguousarray(q[..., jn], dtype=np.float32) for jn in range(6)]
    limit = (v[None, :] * dt[:, None]).astype(np.float32)  # (nk-1, 6) largest joint change per row
    corner_rows = np.flatnonzero(shift != 0)

    w = max(bound, 1)  # the widest column change tried: the padding each side needs

    def padded(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(``a`` with ``w`` columns on both sides -- its own far columns (circular) or nan --, ``a``), for
        shifting the rows by slicing."""
        if circular:
            return np.concatenate([a[:, na - w:], a, a[:, :w]], axis=1), a
        side = np.full((a.shape[0], w), np.nan, dtype=a.dtype)
        return np.concatenate([side, a, side], axis=1), a

    def shifted_row(a_row: np.ndarray, e: int) -> np.ndarray:
        """a_row[j - e] (wrapped, or nan outside) for any e: the corner rows' larger shifts."""
        if circular:
            return np.roll(a_row, e)
        out = np.full_like(a_row, np.nan)
        if -na < e < na:
            out[max(e, 0):na + min(e, 0)] = a_row[max(-e, 0):na - max(e, 0)]
        return out

    def minus_shifted(target: np.ndarray, pa: tuple, d: int) -> np.ndarray:
        """target[i, j] - a[i, j - shift_i - d], with ``pa = padded(a)``: a slice, fixed up at the corner rows."""
        p, a = pa
        with np.errstate(invalid="ignore"):
            out = target - p[:, w - d:w - d + na]
            for r in corner_rows:
                out[r] = target[r] - shifted_row(a[r], int(shift[r]) + d)
        return out

    c_to = cost[1:]
    c_pad = padded(cost[:-1])
    q_pad = [padded(qj[:-1]) for qj in q_joint]

    # the step costs of every column change d, written in place: slot 0 is d = 0, then +1, -1, +2, -2, ...
    # slot-major, so that only the slots used are ever touched (the allocation is for the sound bound)
    all_steps = np.empty((2 * bound + 1, grid.k.size - 1, na))

    def slot(d: int) -> int:
        return 2 * abs(d) - 1 if d > 0 else 2 * abs(d)

    def transitions(d: int) -> bool:
        """Step costs (inf where not allowed) of the transitions with column change d beyond the corner
        shift, into ``all_steps[slot(d)]``; whether any is allowed."""
        rise = minus_shifted(c_to, c_pad, d)  # c_dst - c_src; nan/inf where either is invalid
        ok = np.isfinite(rise)
        for jn in range(6):
            ok &= joint_within_limit(minus_shifted(q_joint[jn][1:], q_pad[jn], d), jn, limit[:, jn, None])
        target = all_steps[slot(d)]
        with np.errstate(invalid="ignore"):
            if objective == "mechanical-work":
                # heading change: the column change plus the corner turn (they cancel when d = 0)
                dpsi = (shift + d) * step_deg + np.diff(theta_deg)
                np.add(np.maximum(rise, 0.0), epsilon * np.hypot(dk, dpsi)[:, None], out=target)
            else:  # mean-type: trapezoid of the cost over k (also the tie-break of max): (2 c_dst - rise) / 2 dk
                np.multiply(c_to - 0.5 * rise, dk[:, None], out=target)
        target[~ok] = np.inf
        return bool(ok.any())

    used = 0  # slots up to the last size with an allowed transition (an empty size between is all inf)
    empty_run = 0
    sizes_per_batch = 2
    with ThreadPoolExecutor(max_workers=min(4, os.cpu_count() or 1)) as pool:
        size = 0
        while size <= bound and empty_run < 2:
            batch = list(range(size, min(size + sizes_per_batch, bound + 1)))
            ds = [d for sz in batch for d in ((0,) if sz == 0 else (sz, -sz))]
            results = dict(zip(ds, pool.map(transitions, ds)))
            for sz in batch:
                if any(results[d] for d in ((0,) if sz == 0 else (sz, -sz))):
                    empty_run = 0
                    used = 2 * sz + 1
                else:
                    empty_run += 1
                if empty_run >= 2:
                    break
            size += sizes_per_batch
    if used == 0:
        raise PlanningError("no valid motion between any two neighbouring k rows of the grid")
    steps = all_steps[:used].transpose(1, 0, 2)  # (nk-1, D, na)
    steps[links] = np.inf
    offsets = np.array([0] + [d for sz in range(1, (used + 1) // 2) for d in (sz, -sz)])
    return offsets, steps


def _forward(grid: RmpGrid, objective: str, epsilon: float, cost: np.ndarray, offsets: np.ndarray,
             step_all: np.ndarray, first: np.ndarray):
    """The forward pass: the best value of every state, row by row from the start columns ``first``.

    Returns (value, second, back, turns): the objective's value per state (and the tie-break of "max"),
    the column each state is reached from, and the turns in place at the corner stops.
    """
    space = grid.space
    nk = grid.k.size
    na = _columns(grid)
    circular = grid.circular
    shift = transition_shifts(grid)
    ar = np.arange(na)
    src_cache: dict[int, np.ndarray] = {}
    value = np.full((nk, na), np.inf)
    back = np.full((nk, na), -1, dtype=np.int64)
    second = np.full((nk, na), np.inf)
    if objective == "max":
        value[0, first] = cost[0, first]
        second[0, first] = 0.0
    else:
        value[0, first] = 0.0
    edge_of_row = space.task.product.edge_index(grid.k)
    corner_rows = set(np.flatnonzero(edge_of_row[1:] != edge_of_row[:-1]).tolist()) \
        if space.thresholds.corner_stops and space.task.product.stops_at_corners else set()
    link_rows = set(space.link_rows(grid.k).tolist())
    turns: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for i in range(nk - 1):
        if i in link_rows:
            value[i + 1], second[i + 1], back[i + 1] = _link_relax(grid, i, value[i], second[i], cost, objective,
                                                                   epsilon)
            if not np.isfinite(value[i + 1]).any():
                raise PlanningError(f"no valid state at the start of the next segment, {space.task.product.where(grid.k[i + 1])}"
                                    f", to link to from {space.task.product.where(grid.k[i])}", invalid_k_ranges(grid))
            continue
        if i in corner_rows:
            # a stop at the corner: the tool may turn about its axis in place, through valid states
            sec_row = second[i] if objective == "max" else None
            new_v, new_s, src, direction = _turn_in_place(value[i], sec_row, cost[i], objective, epsilon,
                                                          float(np.degrees(grid.dalpha_step)), circular)
            value[i] = new_v
            if objective == "max":
                second[i] = new_s
            turns[i] = (src, direction)
        s = src_cache.get(int(shift[i]))
        if s is None:
            s = ar[None, :] - shift[i] - offsets[:, None]
            s = s % na if circular else np.clip(s, 0, na - 1)
            src_cache[int(shift[i])] = s
        st = step_all[i]
        if objective == "max":
            prim = np.where(np.isfinite(st), np.maximum(value[i][s], cost[i + 1][None, :]), np.inf)
            best = prim.min(axis=0)
            sec = np.where(prim <= best * (1 + 1e-12), second[i][s] + st, np.inf)
            pick = np.argmin(sec, axis=0)
            value[i + 1] = prim[pick, ar]
            second[i + 1] = sec[pick, ar]
        else:
            cand = value[i][s] + st
            pick = np.argmin(cand, axis=0)
            value[i + 1] = cand[pick, ar]
        back[i + 1] = np.where(np.isfinite(value[i + 1]), s[pick, ar], -1)
        if not np.isfinite(value[i + 1]).any():
            ranges = describe_ranges(grid)
            raise PlanningError(f"no valid motion reaches {space.task.product.where(grid.k[i + 1])} (last reachable: "
                                f"{space.task.product.where(grid.k[i])})"
                                + (f"; k ranges with no valid state: {ranges}" if ranges else
                                   ": the joint speeds needed exceed the robot's limits there"), invalid_k_ranges(grid))
    return value, second, back, turns


def _link_relax(grid: RmpGrid, i: int, value: np.ndarray, second: np.ndarray, cost: np.ndarray, objective: str,
                epsilon: float):
    """Row i+1 from row i across a link between two toolpath segments: the tool is off the part, so any
    column may follow any other where both states are valid -- in the one configuration of the grid. The
    link lasts its programmed moves at the rapid speed, or longer where the joints need longer to
    re-orient the spindle (a robot slows a linking move down to its joint speeds; the evaluated path
    reports it). Returns (value, second, back) of row i+1."""
    na = _columns(grid)
    dk = float(grid.k[i + 1] - grid.k[i])
    c0, c1 = cost[i][:, None], cost[i + 1][None, :]
    ok = np.isfinite(c0) & np.isfinite(c1) & np.isfinite(value)[:, None]
    with np.errstate(invalid="ignore"):
        if objective == "mechanical-work":
            dpsi = np.degrees(grid.dalpha[None, :na] - grid.dalpha[:na, None])
            if grid.circular:  # the heading change the short way round, as the evaluation counts it
                dpsi = (dpsi + 180.0) % 360.0 - 180.0
            step = np.maximum(c1 - c0, 0.0) + epsilon * np.hypot(dk, dpsi)
        else:
            step = 0.5 * (c0 + c1) * dk
        if objective == "max":
            prim = np.where(ok, np.maximum(value[:, None], c1), np.inf)
            best = prim.min(axis=0)
            sec = np.where(ok & (prim <= best * (1 + 1e-12)), second[:, None] + step, np.inf)
            src = np.argmin(sec, axis=0)
            ar = np.arange(na)
            return prim[src, ar], sec[src, ar], np.where(np.isfinite(best), src, -1)
        cand = np.where(ok, value[:, None] + step, np.inf)
    src = np.argmin(cand, axis=0)
    v = cand[src, np.arange(na)]
    return v, np.full(na, np.inf), np.where(np.isfinite(v), src, -1)


def _backtrack(grid: RmpGrid, back: np.ndarray, turns: dict, goal: int) -> tuple[np.ndarray, np.ndarray]:
    """(rows, columns) of the path ending at ``goal``, with the columns of each turn at a corner stop."""
    nk = grid.k.size
    na = _columns(grid)
    circular = grid.circular
    cols = np.empty(nk, dtype=np.int64)
    cols[-1] = goal
    for i in range(nk - 1, 0, -1):
        arrived = int(turns[i][0][cols[i]]) if i in turns else int(cols[i])  # before the turn at a corner
        cols[i - 1] = back[i, arrived]
    rows_out, cols_out = [], []
    for i in range(nk):
        if i in turns:
            src, direction = turns[i]
            j_end = int(cols[i])
            j = int(src[j_end])
            rows_out.append(i)
            cols_out.append(j)
            while j != j_end:
                j = (j + int(direction[j_end])) % na if circular else j + int(direction[j_end])
                rows_out.append(i)
                cols_out.append(j)
        else:
            rows_out.append(i)
            cols_out.append(int(cols[i]))
    return np.array(rows_out), np.array(cols_out)


def _turn_in_place(value, second, cost, objective, epsilon, step_deg, circular):
    """Best value of each column of a corner row after an optional turn about the tool axis at a stop.

    A turn runs monotonically one way through neighbouring valid columns (a detour never pays). Returns
    the new values (and tie-break values for "max"), the column each turn starts from and its direction.
    """
    na = value.size
    tiny = 1e-9 * step_deg  # prefers the shorter turn where the objective does not care

    def sweep(order, d):
        v = value.copy()
        s2 = second.copy() if second is not None else None
        src = np.arange(na)
        for prev, cur in order:
            if not (np.isfinite(v[prev]) and np.isfinite(cost[cur])):
                continue
            if objective == "mechanical-work":
                cand = v[prev] + max(cost[cur] - cost[prev], 0.0) + epsilon * step_deg
                better = cand < v[cur]
            elif objective in MEAN_OBJECTIVES:
                cand = v[prev] + tiny
                better = cand < v[cur]
            else:
                cand = max(v[prev], cost[cur])
                cand2 = s2[prev] + tiny
                better = cand < v[cur] or (cand == v[cur] and cand2 < s2[cur])
            if better:
                v[cur] = cand
                if s2 is not None:
                    s2[cur] = cand2
                src[cur] = src[prev]
        return v, s2, src, d

    laps = 2 if circular else 1
    right = [((j - 1) % na, j % na) for j in range(1, na * laps)] if circular else [(j - 1, j) for j in range(1, na)]
    left = [((j + 1) % na, j % na) for j in range(na * laps - 2, -1, -1)] if circular else [(j + 1, j) for j in range(na - 2, -1, -1)]
    v0, s0 = value.copy(), (second.copy() if second is not None else None)
    src0, dir0 = np.arange(na), np.zeros(na, dtype=np.int64)
    for v, s2, src, d in (sweep(right, 1), sweep(left, -1)):
        if objective == "max":
            better = (v < v0) | ((v == v0) & (s2 < s0))
        else:
            better = v < v0
        better &= src != np.arange(na)
        v0 = np.where(better, v, v0)
        if s0 is not None:
            s0 = np.where(better, s2, s0)
        src0 = np.where(better, src, src0)
        dir0 = np.where(better, d, dir0)
    return v0, s0, src0, dir0
