"""The resource of a milling task: robot, tool, joint compliance and where the robot stands."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._checks import finite_array
from .compliance import JointCompliance
from .errors import InputError, ShapeError
from .frames import invert
from .robot import Robot, Tool

__all__ = ["Resource", "Counterbalance", "STANDARD_GRAVITY"]

STANDARD_GRAVITY = np.array([0.0, 0.0, -9.80665])


@dataclass(frozen=True)
class Counterbalance:
    """A weight counterbalance on A2 (heavy KUKA robots such as the KR 270 R2700 ultra carry a
    hydropneumatic one): the torque tau_cb(q2) it puts on A2, about A2's positive axis, in the sign of
    the load torques of :mod:`stiffmill.core.statics` (it works against the weight torque).

    Data, not a model: a table of A2 angles (rad, increasing) and torques (N.m), interpolated linearly
    and held constant beyond its ends. The seed has none (default: no counterbalance). For the KR 270
    the A2 weight torque is positive in this convention (2.6-4.0 kN.m on the example), so a real
    counterbalance's torques are negative; positive ones would add to the sag.
    """

    angles_rad: np.ndarray
    torques_nm: np.ndarray
    source: str = ""

    def __post_init__(self):
        a = finite_array("resource.counterbalance.angles", self.angles_rad)
        t = finite_array("resource.counterbalance.torques", self.torques_nm)
        if a.ndim != 1 or a.size < 2:
            raise ShapeError("resource.counterbalance.angles", "(n,) with n >= 2", a.shape)
        if t.shape != a.shape:
            raise ShapeError("resource.counterbalance.torques", f"({a.size},) like the angles", t.shape)
        if np.any(np.diff(a) <= 0):
            raise InputError("resource.counterbalance.angles", a.tolist(), "must increase strictly")
        object.__setattr__(self, "angles_rad", a)
        object.__setattr__(self, "torques_nm", t)

    def torque_nm(self, q2) -> np.ndarray:
        """tau_cb (N.m) at A2 angles q2 (rad), any shape."""
        return np.interp(np.asarray(q2, dtype=float), self.angles_rad, self.torques_nm)


@dataclass(frozen=True)
class Resource:
    """Robot with its tool and joint compliance, placed in the world.

    ``base_in_world`` (4, 4) is the robot base ($ROBROOT) in the world frame (identity: world = base).
    ``gravity_world`` (3,) m/s^2; link weights act along it (seed: "negative z of the global frame").
    ``counterbalance``: an optional A2 weight counterbalance (:class:`Counterbalance`), none in the seed.
    ``obstacles``: the table and fixtures of the cell (boxes in the world), checked for collisions.
    """

    robot: Robot
    tool: Tool
    compliance: JointCompliance
    base_in_world: np.ndarray = field(default_factory=lambda: np.eye(4))
    gravity_world: np.ndarray = field(default_factory=lambda: STANDARD_GRAVITY.copy())
    counterbalance: Counterbalance | None = None
    #: the cell around the robot: :class:`~stiffmill.core.collision.Box` obstacles (table, fixtures) in the world
    obstacles: tuple = ()

    def __post_init__(self):
        if self.counterbalance is not None and not isinstance(self.counterbalance, Counterbalance):
            raise InputError("resource.counterbalance", self.counterbalance, "must be a Counterbalance or None")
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
