"""Fixtures for the planning tests: the example's RMP space and grid (evaluated once)."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from stiffmill.core.planning import RmpGrid, RmpSpace, Validity, ValidityThresholds, evaluate_grid


@pytest.fixture(scope="session")
def space(square):
    return RmpSpace(square.task, square.configuration, ValidityThresholds())


@pytest.fixture(scope="session")
def grid(space):
    return evaluate_grid(space)


def _straight_space(square, length_m, l, dalpha_deg=(-180, 180)):
    """One straight edge of the example's block, with a chosen delta-alpha range."""
    from stiffmill.core.process import FrameConstraint, ProcessFrameConstraints
    from stiffmill.core.product import Edge, ProductModel

    edge = Edge([1.25, 0.0, 0.1], [1.25 + length_m, 0.0, 0.1], [0, 0, -1])
    lo, hi = np.radians(dalpha_deg)
    proc = replace(square.task.process, frame_constraints=ProcessFrameConstraints(A=FrameConstraint("A", "Range", 0.0, lo, hi)))
    task = replace(square.task, product=ProductModel((edge,), l), process=proc)
    return RmpSpace(task, square.configuration, ValidityThresholds())


def _synthetic_grid(space, k_step, dalpha_step_deg, cost):
    """A grid of the space with a made-up cost map (mm) and joint values in which only A1 moves,
    by a quarter of delta-alpha: the joint-speed limit then allows 4 x A1's 105 deg/s x dt."""
    k = space.task.product.k_grid(k_step)
    lo, hi = space.bounds[1]
    a = np.linspace(lo, hi, int(round(np.degrees(hi - lo) / dalpha_step_deg)) + 1)
    q = np.zeros((k.size, a.size, 6))
    q[..., 0] = a[None, :] / 4
    q[..., 1:] = np.radians([-60, 100, 0, 60, 0])
    validity = np.where(np.isfinite(cost), Validity.VALID, Validity.UNREACHABLE).astype(np.int8)
    return RmpGrid(space, k, a, np.asarray(cost, dtype=float), q, validity, 0.0)


@pytest.fixture()
def straight_space(square):
    """factory: (length_m, l, dalpha_deg=(lo, hi)) -> RmpSpace of one straight edge."""
    return lambda length_m, l, dalpha_deg=(-180, 180): _straight_space(square, length_m, l, dalpha_deg)


@pytest.fixture()
def synthetic_grid():
    """factory: (space, k_step, dalpha_step_deg, cost) -> RmpGrid with that cost map."""
    return _synthetic_grid
