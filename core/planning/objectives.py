"""Path objectives on the RMP space: the seed's mechanical work (Eq. 12), mean and maximum deviation.

A path is a sequence of states (k_i, psi_i) with state costs c_i (mm); psi is the heading coordinate of
:mod:`stiffmill.core.planning.rmp`, in degrees, so that distances mix k and the tool's rotation on a
comparable scale (1 unit of k ~ 1 deg; the paper's grid has 400 x 360 units).

* mechanical work (Eq. 12): ``sum_i max(0, c_{i+1} - c_i) + epsilon * sum_i |(dk_i, dpsi_i)|`` -- only
  rises of the cost count (OMPL's MechanicalWorkOptimizationObjective), plus a small length penalty;
* mean deviation: ``(1 / (k_n - k_0)) * integral c dk`` (trapezoid rule);
* maximum deviation: ``max_i c_i``;
* contour, depth, process: the mean (as above) of another state cost -- the deviation across the path
  in the cut plane (contour error), along the tool axis (depth error), or the part of the deviation the
  process force adds to the weight sag (see :mod:`stiffmill.core.cost`). The offset of Eq. (6) and the
  weight sag are static and repeatable, and a controller's accuracy package or an offline correction
  removes most of them; the process part is what the rotation about the tool axis acts on.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["OBJECTIVES", "MEAN_OBJECTIVES", "check_objective", "mechanical_work", "mean_deviation", "max_deviation",
           "DEFAULT_EPSILON", "DEFAULT_OBJECTIVE", "STATE_COST_OF"]

OBJECTIVES = ("mechanical-work", "mean", "max", "contour", "depth", "process")
# objectives that integrate a state cost over k (the DP's additive case)
MEAN_OBJECTIVES = ("mean", "contour", "depth", "process")
# the state cost each objective works on: |dx|, |dx . y_product|, |dx . z_product| or |dx_process|
STATE_COST_OF = {"mechanical-work": "total", "mean": "total", "max": "total", "contour": "contour",
                 "depth": "depth", "process": "process"}
DEFAULT_OBJECTIVE = "mean"
# Length penalty of Eq. 12 per unit of RMP distance (mm of cost per unit): "low in relation to the motion
# cost values" (seed 6.1): a 400-unit path adds 0.04 mm to a work of the order of 1 mm.
DEFAULT_EPSILON = 1e-4


def check_objective(name: str) -> str:
    if name not in OBJECTIVES:
        raise InputError("objective", name, f"must be one of {', '.join(OBJECTIVES)}")
    return name


def mechanical_work(k, psi_deg, cost_mm, epsilon: float = DEFAULT_EPSILON) -> float:
    """Eq. (12) along a discrete path: positive cost variations plus epsilon times the path length."""
    c = np.asarray(cost_mm, dtype=float)
    rises = np.maximum(np.diff(c), 0.0).sum()
    length = np.hypot(np.diff(np.asarray(k, dtype=float)), np.diff(np.asarray(psi_deg, dtype=float))).sum()
    return float(rises + epsilon * length)


def mean_deviation(k, cost_mm) -> float:
    """Mean state cost over the path, integrated in k (mm)."""
    k = np.asarray(k, dtype=float)
    c = np.asarray(cost_mm, dtype=float)
    if k.size < 2 or k[-1] == k[0]:
        return float(np.mean(c))
    return float(np.sum((c[1:] + c[:-1]) * np.diff(k)) / 2.0 / (k[-1] - k[0]))


def max_deviation(cost_mm) -> float:
    """Largest state cost on the path (mm)."""
    return float(np.max(cost_mm))
