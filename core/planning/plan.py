"""Plan a task: grid, planner, the exact evaluation of the result and of the baselines it is measured by.

Baselines (each evaluated exactly, like the plan):

* ``delta_alpha_zero`` -- the seed's motion without optimisation: the product convention, delta-alpha = 0,
  with the spindle turning at each corner stop (seed Figure 9);
* ``constant_heading`` -- the spindle held at one heading in the world along the whole path, the best such
  heading on the grid (what a CAM post that fixes the spindle orientation gives). This is the strongest
  simple alternative a user has, and the headline improvement is measured against it;
* ``input_orientation`` -- the orientation the task's input carries, where it carries one: an edge task's
  nominal orientation is the product convention with the process frame's A, i.e. ``delta_alpha_zero``,
  so it is None there (:data:`INPUT_ORIENTATION_NOTE`); CAM toolpaths with their own orientation fill it.

Where the plan is no better than the best constant heading, :attr:`Plan.gain_note` says so.
"""
from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from ..compensation import Compensation, compensate
from ..errors import InputError, PlanningError
from ..path_product import PathProduct
from ..product import ProductModel
from ..task import MillingTask
from .dp import plan_dp, transition_shifts
from .grid import RmpGrid, evaluate_grid
from .objectives import DEFAULT_EPSILON, DEFAULT_OBJECTIVE, STATE_COST_OF, check_objective
from .path import EvaluatedPath, baseline_samples, constant_heading_samples, evaluate_path
from .rmp import RmpSpace, ValidityThresholds

__all__ = ["PLANNERS", "PlanOptions", "Plan", "plan_task", "improvement_pct", "best_constant_heading",
           "constant_heading_values", "BASELINES"]

BASELINES = ("delta_alpha_zero", "constant_heading", "input_orientation")
INPUT_ORIENTATION_NOTE = ("the task carries no spindle orientation of its own: its nominal orientation is the "
                          "product convention with the process frame's A, which is delta_alpha_zero")

PLANNERS = ("dp", "trrt")


@dataclass(frozen=True)
class PlanOptions:
    """How to plan: planner, objective, seed and limits, grid resolution, validity thresholds."""

    planner: str = "dp"
    objective: str = ""  # empty (or None): DEFAULT_OBJECTIVE for the DP, Eq. 12's mechanical work for T-RRT
    seed: int = 1
    time_limit_s: float = 10.0
    epsilon: float = DEFAULT_EPSILON
    trrt_restarts: int = 4
    k_step: float | None = None  # None: the product's (1 per k on edges, 2 mm on a toolpath)
    dalpha_step_deg: float = 1.0
    thresholds: ValidityThresholds = field(default_factory=ValidityThresholds)
    # the state cost is evaluated exactly every this many deg of delta-alpha and interpolated between
    # (None: the product's -- every grid column on edges, every 12 deg on a toolpath; see evaluate_grid)
    exact_dalpha_step_deg: float | None = None
    # program each pose shifted against its predicted deviation (core.compensation), the result in Plan.compensation
    compensate: bool = False

    def __post_init__(self):
        if not isinstance(self.compensate, (bool, np.bool_)):
            raise InputError("compensate", self.compensate, "must be true or false")
        if self.planner not in PLANNERS:
            raise InputError("planner", self.planner, f"must be one of {', '.join(PLANNERS)}")
        if not self.objective:
            object.__setattr__(self, "objective", "mechanical-work" if self.planner == "trrt" else DEFAULT_OBJECTIVE)
        check_objective(self.objective)
        if self.planner == "trrt" and self.objective != "mechanical-work":
            raise InputError("objective", self.objective, "T-RRT plans with the mechanical work (Eq. 12) only; use --planner dp")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or not 0 <= self.seed < 2 ** 64:
            raise InputError("seed", self.seed, "must be a whole number 0..2^64 - 1 (OMPL's seed is an unsigned 64-bit "
                                                "integer)")
        if not (isinstance(self.time_limit_s, (int, float)) and 0 < self.time_limit_s <= 3600):
            raise InputError("time_limit_s", self.time_limit_s, "must be in (0, 3600] s")
        if not (isinstance(self.epsilon, (int, float)) and 0 <= self.epsilon < 1e3):
            raise InputError("epsilon", self.epsilon, "must be >= 0")
        if isinstance(self.trrt_restarts, bool) or not isinstance(self.trrt_restarts, int) or not 1 <= self.trrt_restarts <= 1000:
            raise InputError("trrt_restarts", self.trrt_restarts, "must be a whole number in 1..1000")


def improvement_pct(baseline: float, planned: float) -> float:
    """How much smaller ``planned`` is than ``baseline``, in % of the baseline."""
    if not np.isfinite(baseline) or baseline == 0:
        return float("nan")
    return float((baseline - planned) / baseline * 100.0)


def _improvements(reference: EvaluatedPath | None, path: EvaluatedPath, objective: str) -> dict:
    """% gains of ``path`` over ``reference``: max and mean deviation, and ``objective`` -- the gain in the
    accuracy measure the objective stands for (its own; the mean deviation for the mechanical work, whose
    value is no accuracy figure and which the constant heading is not chosen by)."""
    if reference is None:
        return {"max_deviation": float("nan"), "mean_deviation": float("nan"), "objective": float("nan")}
    measure = _selection_objective(objective)
    return {"max_deviation": improvement_pct(reference.max_deviation_mm, path.max_deviation_mm),
            "mean_deviation": improvement_pct(reference.mean_deviation_mm, path.mean_deviation_mm),
            "objective": improvement_pct(reference.objective_value(measure), path.objective_value(measure))}


@dataclass(frozen=True)
class Plan:
    """The stiffest motion found for a task, with its baselines beside it (see the module docstring).

    ``baseline`` is the delta-alpha = 0 motion (the paper's); ``baselines`` holds all three by name
    (None where a task has no such reference); ``constant_heading_deg`` is the heading the best constant
    baseline holds (delta-alpha on the first edge, deg).
    """

    task: MillingTask
    configuration: int
    options: PlanOptions
    path: EvaluatedPath
    baseline: EvaluatedPath
    planning_time_s: float
    timings: dict
    grid: RmpGrid
    baselines: dict = field(default_factory=dict)
    constant_heading_deg: float | None = None
    constant_headings_deg: dict = field(default_factory=dict)  # a toolpath's: per operation
    #: with ``options.compensate``: the compensated program of ``path`` (:class:`~stiffmill.core.compensation.Compensation`)
    compensation: Compensation | None = None

    @property
    def improvement(self) -> dict:
        """Improvement in % over the headline baseline, the best constant heading (delta-alpha = 0 if
        there is none): of the maximum and mean deviation and of the plan's objective."""
        ref = self.baselines.get("constant_heading") or self.baseline
        return _improvements(ref, self.path, self.options.objective)

    def improvement_over(self, baseline: str) -> dict:
        """Improvement in % over one of :data:`BASELINES` (nan where the task has none)."""
        return _improvements(self.baselines.get(baseline), self.path, self.options.objective)

    @property
    def gain_note(self) -> str:
        """One plain sentence on the gain over the best constant heading."""
        ref = self.baselines.get("constant_heading")
        if ref is None:
            return ("no constant spindle heading is valid along the whole path"
                    + ("" if isinstance(self.task.product, ProductModel) else " (nor one per operation)")
                    + "; the gain is against delta-alpha = 0")
        measure = _selection_objective(self.options.objective)
        gain = self.improvement["objective"]
        label = "mean deviation" if measure == "mean" else f"{measure} deviation" if measure == "max" else f"mean {measure} error" \
            if measure in ("contour", "depth") else "mean process part"
        held = (f"{self.constant_heading_deg:.0f} deg" if not self.constant_headings_deg else
                f"the best heading of each of the {len(self.constant_headings_deg)} operations")
        if not np.isfinite(gain) or gain < 0.5:
            return (f"the planned path is no better than holding the spindle at {held} "
                    f"({label} {gain:+.1f} %): a constant heading is enough for this task")
        if self.constant_headings_deg:
            return f"{gain:.1f} % less {label} than holding the spindle at {held}"
        return (f"{gain:.1f} % less {label} than the best constant spindle heading "
                f"({self.constant_heading_deg:.0f} deg)")


def _selection_objective(objective: str) -> str:
    """The accuracy figure a constant heading is chosen by: the objective's, the mean deviation for Eq. 12."""
    return "mean" if objective == "mechanical-work" else objective


def constant_heading_values(grid: RmpGrid, objective: str) -> np.ndarray:
    """(na,) the objective's figure on the grid for the spindle held at each grid heading (column j on the
    first edge, shifted back by the corner angles passed): the trapezoid integral over k of the state cost
    (max for "max", mean deviation for the mechanical work); inf where a heading meets an invalid state."""
    sel = _selection_objective(objective)
    cost = grid.state_cost_of(sel)
    nk, na_grid = cost.shape
    circular = grid.circular
    na = na_grid - 1 if circular else na_grid
    # the column heading j has at each row, shifted at each corner exactly as the DP's transitions are
    # (d = 0 beyond the corner shift), so that every heading here is a path the DP compares
    offset = np.concatenate([[0], np.cumsum(transition_shifts(grid))]) if nk > 1 else np.zeros(1, dtype=int)
    cols = np.arange(na)[None, :] + offset[:, None]  # (nk, na)
    if circular:
        inside = np.ones(cols.shape, dtype=bool)
        cols = cols % na
    else:
        inside = (cols >= 0) & (cols < na)
        cols = np.clip(cols, 0, na - 1)
    c = np.where(inside, cost[np.arange(nk)[:, None], cols], np.nan)
    ok = np.all(np.isfinite(c), axis=0)
    return np.where(ok, _heading_figure(c, np.diff(grid.k), sel), np.inf)


def _heading_figure(c: np.ndarray, dk: np.ndarray, sel: str) -> np.ndarray:
    """Per column of a held heading: the max of the costs c (rows, na) for "max", else their trapezoid
    integral over the row steps dk (rows - 1,) (0 where a step does not count)."""
    if sel == "max":
        return np.max(c, axis=0)
    return np.sum((c[1:] + c[:-1]) * dk[:, None], axis=0) / 2.0


def best_heading_per_operation(grid: RmpGrid, objective: str) -> tuple[dict, EvaluatedPath] | None:
    """A toolpath's best constant heading per operation: ({operation: psi (rad)}, its exact path).

    What a CAM post that fixes the spindle orientation of each operation gives (the spindle re-orients in
    the links between operations): for each operation the grid heading of least objective over its rows
    (all its states valid), then the whole program evaluated exactly. None if an operation has no such
    heading, or the result is no valid motion."""
    space = grid.space
    prod = space.task.product
    assert isinstance(prod, PathProduct), "edge tasks have one heading: best_constant_heading"
    sel = _selection_objective(objective)
    cost = grid.state_cost_of(sel)[:, :grid.dalpha.size - 1 if grid.circular else grid.dalpha.size]
    seg_ops = [s.operation for s in prod.toolpath.segments]
    row_seg = prod.edge_index(grid.k)
    link = prod.links_between(grid.k)
    headings: dict = {}
    for op in dict.fromkeys(seg_ops):
        rows = np.isin(row_seg, [i for i, o in enumerate(seg_ops) if o == op])
        c = cost[rows]
        ok = np.all(np.isfinite(c), axis=0)
        if not ok.any():
            return None
        # steps between successive rows of the operation; across a link or a gap they do not count
        idx = np.flatnonzero(rows)
        dk = np.where((np.diff(idx) == 1) & ~link[idx[:-1]], np.diff(grid.k[idx]), 0.0)
        value = _heading_figure(c, dk, sel)
        headings[op] = float(grid.dalpha[int(np.argmin(np.where(ok, value, np.inf)))])
    k = prod.samples(grid.k)
    ops = np.array(seg_ops, dtype=object)[prod.edge_index(k)]
    da = np.array([headings[o] for o in ops])
    path = evaluate_path(space, k, da)
    return (headings, path) if path.valid else None


def best_constant_heading(grid: RmpGrid, objective: str, candidates: int = 5,
                          max_tries: int = 60) -> tuple[float, EvaluatedPath] | None:
    """The constant spindle heading psi (rad) of least objective, with its exactly evaluated path.

    All headings of the grid are compared at once (:func:`constant_heading_values`); the best
    ``candidates`` are evaluated exactly (off the grid where a corner angle is no multiple of the grid
    step) and the best valid motion is kept; if none of them is valid, further headings are tried in
    order, up to ``max_tries``. None if no constant heading is a valid motion within the process range.
    """
    space = grid.space
    sel = _selection_objective(objective)
    value = constant_heading_values(grid, objective)
    lo, hi = space.bounds[1]
    best = None
    for n, j in enumerate(np.argsort(value, kind="stable")[:max_tries]):
        if not np.isfinite(value[j]) or (n >= candidates and best is not None):
            break
        psi = float(grid.dalpha[j])
        k, da = constant_heading_samples(space, space.task.product.samples(grid.k), psi)
        if np.any(da < lo - 1e-12) or np.any(da > hi + 1e-12):
            continue  # off the grid, the exact heading leaves the process range on some edge
        path = evaluate_path(space, k, da)
        if path.valid and (best is None or path.objective_value(sel) < best[1].objective_value(sel)):
            best = (psi, path)
    return best


def _exact_step(default_deg: float, step_deg: float, bounds) -> float | None:
    """The largest whole multiple of the grid step up to ``default_deg`` that divides the delta-alpha range
    (None: every column)."""
    columns = int(round((bounds[1] - bounds[0]) / np.radians(step_deg)))
    m = max(1, int(default_deg / step_deg + 1e-9))
    while m > 1 and columns % m:
        m -= 1
    return None if m == 1 else m * step_deg


def on_samples(space: RmpSpace, k: np.ndarray, dalpha: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A grid path (k, dalpha) at the product's evaluation samples (:meth:`samples`): the same path on
    edges; on a toolpath, delta-alpha interpolated (the short way round) at every point of the toolpath."""
    ks = space.task.product.samples(k)
    lo, hi = space.bounds[1]
    if ks.size == k.size and np.array_equal(ks, k):
        return _turns_in_steps(k, dalpha, lo if hi - lo >= 2 * np.pi - 1e-9 else None)
    if hi - lo >= 2 * np.pi - 1e-9:  # a full turn: the short way round, wrapped back into the range
        da = np.interp(ks, k, np.unwrap(dalpha))
        da = lo + np.mod(da - lo, 2 * np.pi)
    else:  # a range: as it is (a link may re-orient by more than half a turn within it)
        da = np.interp(ks, k, dalpha)
    return ks, np.clip(da, lo, hi)


def _turns_in_steps(k: np.ndarray, dalpha: np.ndarray, circle_lo: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A path's turns in place (successive samples at one k, a corner stop) listed in steps of at most
    MAX_TURN_STEP_DEG: a grid coarser than that turns a column at a time (the same turn, more states).
    ``circle_lo``: the lower end of a full-turn delta-alpha range, whose two ends are one heading; a step
    between its samples is the short way round (a turn from -179 to 179 deg is 2 deg, not 358)."""
    from .path import MAX_TURN_STEP_DEG

    k, dalpha = np.asarray(k, dtype=float), np.asarray(dalpha, dtype=float)
    if k.size < 2:
        return k, dalpha
    along = np.unwrap(dalpha) if circle_lo is not None else dalpha
    step = np.diff(along)
    pieces = np.where(np.diff(k) == 0, np.ceil(np.abs(np.degrees(step)) / MAX_TURN_STEP_DEG - 1e-9), 1).astype(int)
    pieces = np.maximum(pieces, 1)
    if (pieces == 1).all():
        return k, dalpha
    # sample i, then pieces[i] - 1 states between it and the next, evenly along the turn
    at = np.concatenate([[0.0], np.cumsum(pieces)])
    fine = np.arange(int(at[-1]) + 1, dtype=float)
    da = np.interp(fine, at, along)
    if circle_lo is not None:
        da = circle_lo + np.mod(da - circle_lo, 2 * np.pi)
    da[at.astype(int)] = dalpha  # the path's own samples as they are
    return np.interp(fine, at, k), da


# rounds of blocking the grid states where a planned motion collides between its samples, and planning again
MOTION_REPAIR_ROUNDS = 4


def _around_motion_collisions(grid: RmpGrid, path: EvaluatedPath, options: PlanOptions) -> EvaluatedPath:
    """The DP sees only the grid's states; the evaluated path checks the motions between its samples
    continuously. Where one collides in between during a cut, the grid states at its two ends (the grid
    cells nearest them) are blocked, on a copy of the grid's validity, and the DP plans again, while that
    removes collisions and keeps the path valid otherwise, for at most MOTION_REPAIR_ROUNDS rounds. A
    link's motion between two cuts is left as reported: its joints' swing comes from the turns the joints
    take between the cuts, which the grid's columns do not choose. The plan keeps the grid as evaluated.
    Returns the best path found."""
    from dataclasses import replace as with_

    from .rmp import Validity

    space = grid.space
    links = space.task.product.links_between
    work = with_(grid, validity=grid.validity.copy())
    na = grid.dalpha.size

    def in_cuts(p: EvaluatedPath) -> list:
        return [m for m in p.motion_collisions if not links(np.array([m[0], m[2]]))[0]]

    def cell(k: float, a: float) -> tuple[int, int]:
        d = grid.dalpha - a
        if grid.circular:  # the nearest column the short way round
            d = np.angle(np.exp(1j * d))
        return int(np.argmin(np.abs(grid.k - k))), int(np.argmin(np.abs(d)))

    best = path
    for _ in range(MOTION_REPAIR_ROUNDS):
        todo = in_cuts(best)
        if not todo:
            return best
        for k0, a0, k1, a1 in todo:
            for r, c in (cell(k0, a0), cell(k1, a1)):
                work.validity[r, c] = Validity.COLLISION
                if grid.circular and c in (0, na - 1):  # the first and last column are one state
                    work.validity[r, 0] = work.validity[r, na - 1] = Validity.COLLISION
        try:
            again = plan_dp(work, options.objective, options.epsilon)
        except PlanningError:
            return best  # no way around: the collision stays reported on the path planned before
        k, dalpha = on_samples(space, grid.k[again.rows], grid.dalpha[again.columns])
        path = evaluate_path(space, k, dalpha, options.epsilon)
        if len(in_cuts(path)) >= len(todo) or len(path.violations) > len(best.violations):
            return best
        best = path
    return best


def plan_task(task: MillingTask, configuration: int | None = None, options: PlanOptions = PlanOptions(),
              progress=None) -> Plan:
    """Algorithm 2: interpret the task into the RMP space, sample it, plan, and evaluate the result.

    ``configuration`` (KUKA Status) overrides the task's own (:attr:`MillingTask.configuration`) if given.

    ``progress(stage, fraction)`` is called as stages complete, if given. Raises
    :class:`~stiffmill.core.errors.PlanningError` when no valid motion exists (with the k ranges).
    """
    report = progress or (lambda stage, fraction: None)
    configuration = task.configuration if configuration is None else configuration
    timings: dict = {}
    t0 = time.perf_counter()
    space = RmpSpace(task, configuration, options.thresholds)
    prod = task.product
    if options.planner == "trrt" and not isinstance(prod, ProductModel):  # said before the cost map, not by its child
        raise InputError("planner", "trrt", "T-RRT plans edge tasks (the paper's); plan a toolpath with the DP "
                                            "(--planner dp)")
    k_step = prod.default_k_step if options.k_step is None else options.k_step
    exact = options.exact_dalpha_step_deg
    if exact is None and prod.default_exact_dalpha_step_deg is not None:
        exact = _exact_step(prod.default_exact_dalpha_step_deg, options.dalpha_step_deg, space.bounds[1])
    grid = evaluate_grid(space, k_step, options.dalpha_step_deg,
                         parts=STATE_COST_OF[options.objective] == "process", exact_dalpha_step_deg=exact)
    timings["cost_map"] = time.perf_counter() - t0
    report("cost_map", 1.0)

    t1 = time.perf_counter()
    if options.planner == "dp":
        r = plan_dp(grid, options.objective, options.epsilon)
        k, dalpha = grid.k[r.rows], grid.dalpha[r.columns]
    else:
        from .trrt import plan_trrt

        k, dalpha = grid.k, plan_trrt(grid, options.epsilon, options.seed, options.time_limit_s,
                                      restarts=options.trrt_restarts).dalpha_on_grid
    planning = time.perf_counter() - t1
    timings["planning"] = planning
    report("planning", 1.0)

    t2 = time.perf_counter()
    k, dalpha = on_samples(space, k, dalpha)  # a toolpath's plan at every point of the toolpath

    def evaluate_baseline() -> EvaluatedPath:
        k0, dalpha0 = baseline_samples(space, prod.samples(grid.k))
        return evaluate_path(space, k0, dalpha0, options.epsilon)

    with ThreadPoolExecutor(max_workers=1) as pool:  # the baseline beside the plan: half their time is numpy's
        baseline_job = pool.submit(evaluate_baseline)
        path = evaluate_path(space, k, dalpha, options.epsilon)
        if options.planner == "dp":
            path = _around_motion_collisions(grid, path, options)
        baseline = baseline_job.result()
    headings: dict = {}
    if isinstance(prod, ProductModel):
        constant = best_constant_heading(grid, options.objective)
    else:  # a toolpath: one heading per operation, what a CAM post gives
        per_op = best_heading_per_operation(grid, options.objective)
        constant = None if per_op is None else (next(iter(per_op[0].values())), per_op[1])
        headings = {} if per_op is None else {o: float(np.degrees(h)) for o, h in per_op[0].items()}
    baselines = {"delta_alpha_zero": baseline, "constant_heading": None if constant is None else constant[1],
                 "input_orientation": None}
    timings["evaluation"] = time.perf_counter() - t2
    report("evaluation", 1.0)
    compensation = None
    if options.compensate:
        t3 = time.perf_counter()
        compensation = compensate(task, path.tcp_frames, path.q, path.force_base_n, configuration)
        timings["compensation"] = time.perf_counter() - t3
        report("compensation", 1.0)
    return Plan(task, configuration, options, path, baseline, planning, timings, grid, baselines,
                None if constant is None else float(np.degrees(constant[0])), headings, compensation)
