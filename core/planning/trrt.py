"""T-RRT from OMPL with the mechanical-work objective (seed Section 5.3-5.4, Algorithm 2).

The planner runs in a child process: OMPL's 1.7.0 bindings crash at interpreter exit and seed their
random generator only before it is first used, so each plan gets a fresh process that seeds OMPL, plans,
sends the path back and leaves with ``os._exit``. A crash of the native library ends that plan with a
:class:`~stiffmill.core.errors.PlanningError`, not the caller.

The OMPL space is the RMP space in the heading chart (k, psi_deg) of :mod:`.rmp` (bounds Eq. 14, start
and goal Eq. 15): RealVectorStateSpace(2), a state validity checker, a directed motion validator
(k never decreases; the configuration is the grid's; joint speeds at the feed rate within the limits;
sampled every ``resolution`` units) and MechanicalWorkOptimizationObjective (Eq. 12) whose state cost is
the grid's, interpolated in the chart (``cost_source="grid"``), or the exact model (``"exact"``).
"""
from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, PlanningError
from ..product import ProductModel
from .grid import RmpGrid, start_goal_columns
from .objectives import DEFAULT_EPSILON
from .rmp import joint_difference, joint_step_ok

# T-RRT checks motions on joint values interpolated between grid nodes; its path is then resampled and
# evaluated exactly, where the joints' true motion differs a little from the interpolated one. A 5 %
# speed reserve in the chart keeps the exact motion within the limits (the only margin on top of
# ValidityThresholds.joint_speed_fraction, and only here).
CHART_SPEED_MARGIN = 0.95

__all__ = ["TrrtResult", "plan_trrt", "Chart"]


@dataclass(frozen=True)
class TrrtResult:
    """T-RRT's path: waypoints in the chart (k, psi_deg), and delta-alpha resampled on the grid's k."""

    waypoints: np.ndarray
    dalpha_on_grid: np.ndarray
    solve_seconds: float
    wall_seconds: float
    state_cost_calls: int
    motion_checks: int
    status: str
    seed: int


class Chart:
    """The grid seen in the heading chart (k, psi_deg): validity, state cost and joint values of any point.

    Each grid row is read at its own delta-alpha = psi - theta(row), so cells that span a corner compare
    the same physical heading on both sides. A point is valid when the grid nodes around it are.
    """

    def __init__(self, grid: RmpGrid, speed_margin: float = CHART_SPEED_MARGIN):
        space = grid.space
        self.k0 = float(grid.k[0])
        self.dk = float(grid.k[1] - grid.k[0])
        self.nk = grid.k.size
        self.circular = grid.circular
        na = grid.dalpha.size - 1 if self.circular else grid.dalpha.size
        self.na = na
        self.a0 = float(np.degrees(grid.dalpha[0]))
        self.da = float(np.degrees(grid.dalpha_step))
        self.a_lo, self.a_hi = (float(np.degrees(b)) for b in space.bounds[1])
        self.valid = grid.valid[:, :na]
        self.cost = np.where(self.valid, grid.cost_mm[:, :na], 0.0)
        self.q = np.nan_to_num(grid.q[:, :na])
        self.theta_row = np.degrees(space.heading_offset(grid.k))  # (nk,)
        prod = space.task.product
        if not isinstance(prod, ProductModel):
            raise InputError("planner", "trrt", "T-RRT plans edge tasks (the paper's); plan a toolpath with the DP")
        self.l = prod.l
        self.n_edges = prod.n
        self.theta_edge = np.degrees(np.concatenate([[0.0], np.cumsum(space.corner_angles)]))
        self.sec_per_k_edge = np.array([e.length for e in prod.edges]) / prod.l / space.task.process.cutting.feed_rate_m_s
        self.task, self.thresholds, self.speed_margin = space.task, space.thresholds, float(speed_margin)
        self.k_max = float(prod.k_max)

    def edge(self, k):
        return np.clip(np.ceil(np.asarray(k) / self.l).astype(int) - 1, 0, self.n_edges - 1)

    def _rows(self, k):
        f = np.clip((np.asarray(k, dtype=float) - self.k0) / self.dk, 0, self.nk - 1)
        i0 = np.minimum(np.floor(f).astype(int), self.nk - 2)
        return i0, f - i0

    def _columns(self, row, psi):
        a = np.asarray(psi, dtype=float) - self.theta_row[row]
        if self.circular:
            a = self.a0 + np.mod(a - self.a0, 360.0)
            inside = np.ones(np.shape(a), dtype=bool)
        else:
            inside = (a >= self.a_lo - 1e-9) & (a <= self.a_hi + 1e-9)
        f = np.clip((a - self.a0) / self.da, 0, self.na - 1 + (1 if self.circular else 0))
        j0 = np.floor(f).astype(int)
        if not self.circular:
            j0 = np.minimum(j0, self.na - 2)
        v = f - j0
        j1 = (j0 + 1) % self.na if self.circular else j0 + 1
        return j0 % self.na, j1, v, inside

    def lookup(self, k, psi):
        """(valid (n,), cost_mm (n,), q (n, 6)) at chart points (n,), by bilinear interpolation."""
        k = np.atleast_1d(np.asarray(k, dtype=float))
        psi = np.atleast_1d(np.asarray(psi, dtype=float))
        i0, u = self._rows(k)
        i1 = i0 + 1
        valid = np.ones(k.shape, dtype=bool)
        cost = np.zeros(k.shape)
        q_rows = []
        for row, w in ((i0, 1.0 - u), (i1, u)):
            j0, j1, v, inside = self._columns(row, psi)
            valid &= inside & self.valid[row, j0] & self.valid[row, j1]
            cost += w * ((1 - v) * self.cost[row, j0] + v * self.cost[row, j1])
            qa, qb = self.q[row, j0], self.q[row, j1]
            qb = qa + joint_difference(qa, qb)
            q_rows.append(((1 - v)[:, None] * qa + v[:, None] * qb, w))
        (qa, wa), (qb, wb) = q_rows
        qb = qa + joint_difference(qa, qb)
        q = wa[:, None] * qa + wb[:, None] * qb
        return valid, cost, q

    def psi_of(self, k, dalpha_deg) -> float:
        return float(dalpha_deg + self.theta_row[int(round((k - self.k0) / self.dk))])

    def segment_ok(self, k1, p1, k2, p2, resolution: float) -> bool:
        """The directed motion (k1, p1) -> (k2, p2) is valid: forward, valid states, joint speeds."""
        if k2 < k1:
            return False
        dk, dp = k2 - k1, p2 - p1
        if dk == 0.0:
            return dp == 0.0
        n = int(math.ceil(max(abs(dk), abs(dp)) / resolution)) + 1
        ks = np.linspace(k1, k2, n)
        ps = np.linspace(p1, p2, n)
        valid, _, q = self.lookup(ks, ps)
        if not valid.all():
            return False
        dt = np.diff(ks) * self.sec_per_k_edge[self.edge(ks[1:])]
        return bool(np.all(joint_step_ok(self.task, q[:-1], q[1:], dt, self.thresholds, self.speed_margin)))


@dataclass(frozen=True)
class _Problem:
    grid: RmpGrid
    epsilon: float
    seed: int
    time_limit_s: float
    cost_source: str
    resolution: float
    simplify: bool
    trrt_range: float | None
    restarts: int
    shortcut_rounds: int


def _solve(problem: _Problem):
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.RNG.setSeed(int(problem.seed))
    ou.setLogLevel(ou.LOG_ERROR)
    grid = problem.grid
    chart = Chart(grid)
    j_start, j_goal = start_goal_columns(grid)
    a_start, a_goal = np.degrees(grid.dalpha[j_start]), np.degrees(grid.dalpha[j_goal])
    p_start = chart.psi_of(grid.k[0], a_start)
    p_goal = chart.psi_of(grid.k[-1], a_goal)
    if chart.circular:
        p_goal = p_start + ((p_goal - p_start + 180.0) % 360.0) - 180.0
        lo, hi = p_start - 180.0, p_start + 180.0
        if not lo <= p_goal <= hi:
            p_goal -= 360.0 * np.sign(p_goal - p_start)
    else:
        lo = chart.a_lo + float(chart.theta_edge.min())
        hi = chart.a_hi + float(chart.theta_edge.max())

    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, 0.0)
    bounds.setHigh(0, chart.k_max)
    bounds.setLow(1, lo)
    bounds.setHigh(1, hi)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    counters = {"cost": 0, "motion": 0}

    exact_task = grid.space.task if problem.cost_source == "exact" else None
    if exact_task is not None:
        from ..cost import state_cost

        cfg = grid.space.configuration

    def is_valid(state):
        k, p = state[0], state[1]
        return bool(chart.lookup(k, p)[0][0])

    def cost_of(k, p):
        counters["cost"] += 1
        if exact_task is None:
            return float(chart.lookup(k, p)[1][0])
        a = math.radians(p - chart.theta_edge[int(chart.edge(k))])
        a = (a + math.pi) % (2 * math.pi) - math.pi if chart.circular else a
        c = state_cost(exact_task, k, a, cfg).cost_m[0] * 1e3
        return float(c) if math.isfinite(c) else 1e3

    class DirectedMotionValidator(ob.MotionValidator):
        def checkMotion(self, s1, s2, *rest):
            counters["motion"] += 1
            return chart.segment_ok(s1[0], s1[1], s2[0], s2[1], problem.resolution)

    class MechanicalWork(ob.MechanicalWorkOptimizationObjective):
        def stateCost(self, s):
            return ob.Cost(cost_of(s[0], s[1]))

    si.setStateValidityChecker(ob.StateValidityCheckerFn(is_valid))
    validator = DirectedMotionValidator(si)
    si.setMotionValidator(validator)
    si.setup()
    start, goal = ob.State(space), ob.State(space)
    start[0], start[1] = float(grid.k[0]), float(p_start)
    goal[0], goal[1] = float(grid.k[-1]), float(p_goal)
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(start, goal, 1e-6)
    objective = MechanicalWork(si, float(problem.epsilon))
    pdef.setOptimizationObjective(objective)
    planner = og.TRRT(si)
    if problem.trrt_range:
        planner.setRange(float(problem.trrt_range))
    planner.setProblemDefinition(pdef)
    planner.setup()
    simplifier = og.PathSimplifier(si, pdef.getGoal(), objective)

    def work(states) -> float:
        """Eq. (12) along the path, densified to the motion check's resolution, with the chart's costs."""
        w = np.array([[st[0], st[1]] for st in states])
        seg = np.hypot(np.diff(w[:, 0]), np.diff(w[:, 1]))
        n = np.maximum(np.ceil(seg / problem.resolution).astype(int), 1)
        ks = np.concatenate([np.linspace(w[i, 0], w[i + 1, 0], n[i] + 1)[:-1] for i in range(len(seg))] + [w[-1:, 0]])
        ps = np.concatenate([np.linspace(w[i, 1], w[i + 1, 1], n[i] + 1)[:-1] for i in range(len(seg))] + [w[-1:, 1]])
        c = chart.lookup(ks, ps)[1]
        return float(np.maximum(np.diff(c), 0).sum() + problem.epsilon * seg.sum())

    t0 = time.perf_counter()
    best, best_work, status, runs = None, np.inf, "no run", 0
    deadline = t0 + problem.time_limit_s
    while runs < problem.restarts and time.perf_counter() < deadline:
        if runs:
            planner.clear()
            pdef.clearSolutionPaths()
        status = str(planner.solve(max(deadline - time.perf_counter(), 1e-3)))
        runs += 1
        if not pdef.hasExactSolution():
            continue
        path = pdef.getSolutionPath()
        raw = [path.getState(i) for i in range(path.getStateCount())]
        w_raw = work(raw)
        candidate = np.array([[st[0], st[1]] for st in raw])
        if problem.simplify:
            # OMPL's shortcuts; each change is checked by the directed motion validator. Keep the result
            # only if the mechanical work did not grow (vertex reduction and rope shortcuts ignore costs).
            for _ in range(problem.shortcut_rounds):
                simplifier.partialShortcutPath(path)
            simplified = [path.getState(i) for i in range(path.getStateCount())]
            w_simple = work(simplified)
            if w_simple <= w_raw:
                candidate, w_raw = np.array([[st[0], st[1]] for st in simplified]), w_simple
        if w_raw < best_work:
            best, best_work = candidate, w_raw
    return best, f"{status} ({runs} runs)", time.perf_counter() - t0, counters


def die_with_parent() -> None:
    """Ask Linux to end this process when its parent ends (no orphans planning on); elsewhere a no-op."""
    try:
        import ctypes
        import signal

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _child(conn, problem: _Problem) -> None:
    die_with_parent()
    try:
        waypoints, status, seconds, counters = _solve(problem)
        conn.send(("ok", (waypoints, status, seconds, counters)))
    except BaseException as exc:  # report anything, then leave without OMPL's exit-time crash
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)


def _resample(grid: RmpGrid, waypoints: np.ndarray) -> np.ndarray:
    """delta-alpha (rad) at every grid k from chart waypoints (linear in (k, psi) between them)."""
    k, p = waypoints[:, 0], waypoints[:, 1]
    keep = np.r_[True, np.diff(k) > 0]
    psi = np.interp(grid.k, k[keep], p[keep])
    a = np.radians(psi) - grid.space.heading_offset(grid.k)
    lo, hi = grid.space.bounds[1]
    if grid.circular:
        a = lo + np.mod(a - lo, 2 * np.pi)
        a = np.where(a >= hi - 1e-12, a - 2 * np.pi, a)
    return a


def plan_trrt(grid: RmpGrid, epsilon: float = DEFAULT_EPSILON, seed: int = 1, time_limit_s: float = 10.0,
              cost_source: str = "grid", resolution: float = 0.5, simplify: bool = True,
              trrt_range: float | None = None, restarts: int = 4, shortcut_rounds: int = 3) -> TrrtResult:
    """Plan with OMPL's T-RRT and mechanical work in a child process; same seed, same path.

    T-RRT stops at its first solution; it is run ``restarts`` times (within ``time_limit_s``, each run
    continuing the seeded random sequence), each path is shortened by ``shortcut_rounds`` rounds of OMPL's
    cost-aware partial shortcuts (if ``simplify``), and the path of least mechanical work is kept.
    """
    if cost_source not in ("grid", "exact"):
        raise InputError("cost_source", cost_source, "must be 'grid' or 'exact'")
    import multiprocessing as mp

    if isinstance(restarts, bool) or not isinstance(restarts, int) or restarts < 1:
        raise InputError("restarts", restarts, "must be a whole number >= 1")
    problem = _Problem(grid, float(epsilon), int(seed), float(time_limit_s), cost_source, float(resolution),
                       bool(simplify), trrt_range, restarts, int(shortcut_rounds))
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe(duplex=False)
    t0 = time.perf_counter()
    proc = ctx.Process(target=_child, args=(child, problem), daemon=True)
    proc.start()
    child.close()
    try:
        if not parent.poll(time_limit_s + 60.0):
            raise PlanningError(f"T-RRT did not answer within {time_limit_s + 60.0:g} s")
        kind, payload = parent.recv()
    except EOFError:
        proc.join(5.0)
        raise PlanningError(f"the T-RRT process died (exit code {proc.exitcode}) before returning a path") from None
    finally:
        if proc.is_alive():
            proc.kill()
        proc.join(5.0)
        parent.close()
    wall = time.perf_counter() - t0
    if kind == "error":
        raise PlanningError(f"T-RRT failed: {payload}")
    waypoints, status, seconds, counters = payload
    if waypoints is None:
        raise PlanningError(f"T-RRT found no exact solution within {time_limit_s:g} s (status {status})")
    return TrrtResult(waypoints, _resample(grid, waypoints), seconds, wall, counters["cost"], counters["motion"],
                      status, int(seed))
