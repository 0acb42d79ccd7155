"""Planning in the RMP space (seed Section 5, Eq. 12-15, Algorithm 2): the space and its validity, a
sampled grid, the global DP planner, T-RRT from OMPL, and the evaluated plan.

The one named exception to SI in ``core``: the planning chart. State costs are in mm (``cost_mm``) and
the heading psi in deg, so that one unit of k is comparable to one degree of the tool's rotation (the
paper's grid is 400 x 360 units) and Eq. (12)'s length penalty epsilon is per unit of (k, psi_deg).
Everything a planner hands out -- paths, joint values, frames -- is SI again (rad, m).
"""
from .dp import plan_dp
from .grid import RmpGrid, evaluate_grid, invalid_k_ranges
from .objectives import OBJECTIVES
from .path import EvaluatedPath, evaluate_path
from .plan import PLANNERS, Plan, PlanOptions, plan_task
from .rmp import RmpSpace, Validity, ValidityThresholds

__all__ = ["plan_dp", "RmpGrid", "evaluate_grid", "invalid_k_ranges", "OBJECTIVES", "EvaluatedPath",
           "evaluate_path", "PLANNERS", "Plan", "PlanOptions", "plan_task", "RmpSpace", "Validity",
           "ValidityThresholds"]
