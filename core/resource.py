"""The resource of a milling task: robot, tool, joint compliance and where the robot stands."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._checks import finite_array
from .compliance import JointCompliance
from .errors import InputError, ShapeError
from .frames import invert
from .robot import Robot, Tool

__all__ = ["Resource", "STANDARD_GRAVITY"]

STANDARD_GRAVITY = np.array([0.0, 0.0, -9.80665])


@dataclass(frozen=True)
class Resource:
    """Robot with its tool and joint compliance, placed in the world.

    ``base_in_world`` (4, 4) is the robot base ($ROBROOT) in the world frame (identity: world = base).
    ``gravity_world`` (3,) m/s^2; link weights act along it (seed: "negative z of the global frame").
    """

    robot: Robot
    tool: Tool
    compliance: JointCompliance
    base_in_world: np.ndarray = field(default_factory=lambda: np.eye(4))
    gravity_world: np.ndarray = field(default_factory=lambda: STANDARD_GRAVITY.copy())

    def __post_init__(self):
        t = finite_array("resource.base_in_world", self.base_in_world)
        if t.shape != (4, 4):
            raise ShapeError("resource.base_in_world", "(4, 4)", t.shape)
        if not np.allclose(t[:3, :3] @ t[:3, :3].T, np.eye(3), atol=1e-9) or np.linalg.det(t[:3, :3]) < 0:
            raise InputError("resource.base_in_world", t.tolist(), "is not a rigid transform")
        g = finite_array("resource.gravity_world", self.gravity_world)
        if g.shape != (3,):
            raise ShapeError("resource.gravity_world", "(3,)", g.shape)
        object.__setattr__(self, "base_in_world", t)
        object.__setattr__(self, "gravity_world", g)

    @property
    def world_in_base(self) -> np.ndarray:
        """(4, 4) the world frame in the robot base frame."""
        return invert(self.base_in_world)

    @property
    def gravity_base(self) -> np.ndarray:
        """(3,) gravity in the robot base frame."""
        return self.base_in_world[:3, :3].T @ self.gravity_world
