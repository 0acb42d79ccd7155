"""Plan a task: grid, planner, the exact evaluation of the result and of the delta-alpha = 0 baseline."""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..task import MillingTask
from .dp import plan_dp
from .grid import RmpGrid, evaluate_grid
from .objectives import DEFAULT_EPSILON, check_objective
from .path import EvaluatedPath, baseline_samples, evaluate_path
from .rmp import RmpSpace, ValidityThresholds

__all__ = ["PLANNERS", "PlanOptions", "Plan", "plan_task", "improvement_pct"]

PLANNERS = ("dp", "trrt")


@dataclass(frozen=True)
class PlanOptions:
    """How to plan: planner, objective, seed and limits, grid resolution, validity thresholds."""

    planner: str = "dp"
    objective: str = "mechanical-work"
    seed: int = 1
    time_limit_s: float = 10.0
    epsilon: float = DEFAULT_EPSILON
    trrt_restarts: int = 4
    k_step: float = 1.0
    dalpha_step_deg: float = 1.0
    thresholds: ValidityThresholds = field(default_factory=ValidityThresholds)

    def __post_init__(self):
        if self.planner not in PLANNERS:
            raise InputError("planner", self.planner, f"must be one of {', '.join(PLANNERS)}")
        check_objective(self.objective)
        if self.planner == "trrt" and self.objective != "mechanical-work":
            raise InputError("objective", self.objective, "T-RRT plans with the mechanical work (Eq. 12) only; use --planner dp")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise InputError("seed", self.seed, "must be a whole number >= 0")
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


@dataclass(frozen=True)
class Plan:
    """The stiffest motion found for a task, with the baseline delta-alpha = 0 beside it."""

    task: MillingTask
    configuration: int
    options: PlanOptions
    path: EvaluatedPath
    baseline: EvaluatedPath
    planning_time_s: float
    timings: dict
    grid: RmpGrid

    @property
    def improvement(self) -> dict:
        """Improvement over the baseline in %: of the maximum and of the mean deviation."""
        return {"max_deviation": improvement_pct(self.baseline.max_deviation_mm, self.path.max_deviation_mm),
                "mean_deviation": improvement_pct(self.baseline.mean_deviation_mm, self.path.mean_deviation_mm)}


def plan_task(task: MillingTask, configuration: int, options: PlanOptions = PlanOptions(),
              progress=None) -> Plan:
    """Algorithm 2: interpret the task into the RMP space, sample it, plan, and evaluate the result.

    ``progress(stage, fraction)`` is called as stages complete, if given. Raises
    :class:`~stiffmill.core.errors.PlanningError` when no valid motion exists (with the k ranges).
    """
    report = progress or (lambda stage, fraction: None)
    timings = {}
    t0 = time.perf_counter()
    space = RmpSpace(task, configuration, options.thresholds)
    grid = evaluate_grid(space, options.k_step, options.dalpha_step_deg)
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
    path = evaluate_path(space, k, dalpha, options.epsilon)
    baseline = evaluate_path(space, *baseline_samples(space, grid.k), options.epsilon)
    timings["evaluation"] = time.perf_counter() - t2
    report("evaluation", 1.0)
    return Plan(task, configuration, options, path, baseline, planning, timings, grid)
