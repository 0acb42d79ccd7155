"""Which IK configuration (KUKA Status) to mill a task in: all eight branches compared on a coarse grid.

One configuration holds along a whole program (a change of branch is a large motion through a
singularity, which no link between cuts can hide). Each branch is screened on a coarse grid of the
RMP space -- a few hundred rows, 10 deg columns, the state cost exact every 30 deg -- for the share of
rows with a valid state and, where every row has one, the least objective a DP finds there. The branch
valid along the whole program with the lowest value is chosen; where none is, the one valid on most of
it (the plan then reports where it is not).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import PlanningError
from ..ik import N_BRANCHES
from ..task import MillingTask
from .dp import plan_dp
from .grid import evaluate_grid
from .objectives import DEFAULT_OBJECTIVE, MEAN_OBJECTIVES
from .rmp import RmpSpace, ValidityThresholds

__all__ = ["ConfigurationChoice", "choose_configuration"]


@dataclass(frozen=True)
class ConfigurationChoice:
    """The chosen configuration and what every branch scored: ``valid_share`` (rows with a valid state),
    ``value`` (the DP's objective on the coarse grid -- for mean-type objectives the mean over the path in
    mm -- inf where it found no motion)."""

    configuration: int
    valid_share: dict
    value: dict

    def describe(self) -> str:
        """One line for the console and plan.json."""
        parts = []
        for c in range(N_BRANCHES):
            share, v = self.valid_share[c], self.value[c]
            if share == 0:
                continue
            parts.append(f"{c}: {v:.3g}" if np.isfinite(v) else f"{c}: valid on {share * 100:.0f} % of the path")
        none = [str(c) for c in range(N_BRANCHES) if self.valid_share[c] == 0]
        return (f"configuration {self.configuration} chosen from the eight IK branches (objective on a coarse grid by branch: "
                + ("; ".join(parts) or "none valid") + (f"; no valid state at all: {', '.join(none)}" if none else "")
                + ")")


def choose_configuration(task: MillingTask, objective: str = DEFAULT_OBJECTIVE, rows: int = 300,
                         thresholds: ValidityThresholds | None = None) -> ConfigurationChoice:
    """Screen the eight IK branches of ``task`` (see the module docstring) and return the choice."""
    thr = thresholds or ValidityThresholds()
    prod = task.product
    n = max(1, min(rows, int(float(prod.k_max) / float(prod.default_k_step))))
    step = float(prod.k_max) / n  # divides an edge task's n l
    share, value = {}, {}
    for c in range(N_BRANCHES):
        space = RmpSpace(task, c, thr)
        grid = evaluate_grid(space, step, 10.0, exact_dalpha_step_deg=30.0)
        alive = grid.valid.any(axis=1)
        share[c] = float(alive.mean())
        value[c] = float("inf")
        if alive.all():
            try:
                v = float(plan_dp(grid, objective).value)
                # mean-type objectives: the DP's integral over k as the mean over the path (mm)
                value[c] = v / float(prod.k_max) if objective in MEAN_OBJECTIVES else v
            except PlanningError:
                pass
    ranked = sorted(range(N_BRANCHES), key=lambda c: (not np.isfinite(value[c]), -share[c], value[c],
                                                      c != task.configuration))
    return ConfigurationChoice(ranked[0], share, value)
