"""Planning in the RMP space (seed Section 5, Eq. 12-15, Algorithm 2): the space and its validity, a
sampled grid, the global DP planner, T-RRT from OMPL, and the evaluated plan."""
from .dp import plan_dp
from .grid import RmpGrid, evaluate_grid, invalid_k_ranges
from .objectives import OBJECTIVES
from .path import EvaluatedPath, evaluate_path
from .plan import PLANNERS, Plan, PlanOptions, plan_task
from .rmp import RmpSpace, Validity, ValidityThresholds

__all__ = ["plan_dp", "RmpGrid", "evaluate_grid", "invalid_k_ranges", "OBJECTIVES", "EvaluatedPath",
           "evaluate_path", "PLANNERS", "Plan", "PlanOptions", "plan_task", "RmpSpace", "Validity",
           "ValidityThresholds"]
