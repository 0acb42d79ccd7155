"""Process model: the process frame T_p^proc(delta_alpha) of seed Eq. (2) and its constraints.

The process frame is placed on the product frame by constants ``(x, y, z, A, B, C)`` and turned by the
process DoF ``delta_alpha`` about the tool axis::

    T_p^proc(delta_alpha) = [ R_eul(A + delta_alpha, B, C)   (x, y, z) ]
                            [ 0                              1         ]

with KUKA's Euler convention ``R_eul(A, B, C) = Rz(A) Ry(B) Rx(C)`` (see :mod:`stiffmill.core.frames`).
For milling, all constants are zero: the tool must follow the product path; only A is free.

The constraints come from the process description (seed Listing 1): each of X, Y, Z, A, B, C is
``Fixed`` at a value or a ``Range`` [min, max]. A Range on A gives the bounds of delta_alpha,
``[min - A, max - A]`` (Eq. 14). Free translations or tilts (a Range with min < max on X, Y, Z, B, C)
are not a milling DoF in this version and are rejected.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ._checks import finite_array, finite_scalar
from .errors import InputError
from .frames import euler_zyx

if TYPE_CHECKING:  # force imports process at run time for the frame constraints' users; no cycle here
    from .force import CuttingParameters, Material

__all__ = ["FrameConstraint", "ProcessFrameConstraints", "ProcessModel", "AXES", "FORCE_MODELS"]

AXES = ("x", "y", "z", "A", "B", "C")
_ANGULAR = {"A", "B", "C"}


@dataclass(frozen=True)
class FrameConstraint:
    """One component of the process frame: ``Fixed`` at ``value`` or ``Range`` [minimum, maximum].

    Translations in m, rotations in rad.
    """

    axis: str
    kind: str = "Fixed"
    value: float = 0.0
    minimum: float | None = None
    maximum: float | None = None

    def __post_init__(self):
        field = f"process.frame_constraints.{self.axis}"
        if self.axis not in AXES:
            raise InputError(f"{field}.axis", self.axis, f"must be one of {', '.join(AXES)}")
        if self.kind not in ("Fixed", "Range"):
            raise InputError(f"{field}.type", self.kind, "must be 'Fixed' or 'Range'")
        object.__setattr__(self, "value", finite_scalar(f"{field}.value", self.value))
        if self.kind == "Range":
            if self.minimum is None or self.maximum is None:
                raise InputError(f"{field}", (self.minimum, self.maximum), "a Range needs min and max")
            lo = finite_scalar(f"{field}.min", self.minimum)
            hi = finite_scalar(f"{field}.max", self.maximum)
            if lo > hi:
                raise InputError(f"{field}.min", lo, f"is greater than max = {hi}")
            if self.axis in _ANGULAR and hi - lo > 2 * np.pi + 1e-9:
                raise InputError(f"{field}.max", hi, f"range [{lo}, {hi}] rad spans more than a full turn")
            object.__setattr__(self, "minimum", lo)
            object.__setattr__(self, "maximum", hi)

    @property
    def is_free(self) -> bool:
        """True for a Range of positive width."""
        return self.kind == "Range" and self.maximum is not None and self.minimum is not None \
            and self.maximum > self.minimum


@dataclass(frozen=True)
class ProcessFrameConstraints:
    """The six process-frame constraints; ``A`` about the tool axis is the milling DoF delta_alpha."""

    x: FrameConstraint = FrameConstraint("x")
    y: FrameConstraint = FrameConstraint("y")
    z: FrameConstraint = FrameConstraint("z")
    A: FrameConstraint = FrameConstraint("A", "Range", 0.0, -np.pi, np.pi)
    B: FrameConstraint = FrameConstraint("B")
    C: FrameConstraint = FrameConstraint("C")

    def __post_init__(self):
        for axis in AXES:
            c = getattr(self, axis)
            if not isinstance(c, FrameConstraint) or c.axis != axis:
                raise InputError(f"process.frame_constraints.{axis}", c, f"must be a FrameConstraint for {axis}")
            if axis != "A" and c.is_free:
                raise InputError(f"process.frame_constraints.{axis}", (c.minimum, c.maximum),
                                 "only the rotation about the tool axis (A) can be a free milling DoF")

    @property
    def dof(self) -> int:
        """Number of process DoF (0 or 1: delta_alpha)."""
        return int(self.A.is_free)

    @property
    def dalpha_bounds(self) -> tuple[float, float]:
        """(delta_alpha_min, delta_alpha_max) in rad (Eq. 14); (0, 0) when A is fixed."""
        a = self.A
        if a.kind != "Range" or a.minimum is None or a.maximum is None:  # a Range always has both
            return 0.0, 0.0
        return a.minimum - a.value, a.maximum - a.value

    def process_frame(self, dalpha) -> np.ndarray:
        """T_p^proc(delta_alpha) of Eq. (2): (...) rad -> (..., 4, 4)."""
        da = finite_array("dalpha", dalpha)
        t = np.zeros(da.shape + (4, 4))
        t[..., :3, :3] = euler_zyx(self.A.value + da, self.B.value, self.C.value)
        t[..., :3, 3] = (self.x.value, self.y.value, self.z.value)
        t[..., 3, 3] = 1.0
        return t


FORCE_MODELS = ("mechanistic", "paper")


@dataclass(frozen=True)
class ProcessModel:
    """The milling process: frame constraints, cutting parameters, work material and force model.

    ``force_model="mechanistic"`` (default): the process force is the mean cutting-force vector of
    :func:`stiffmill.core.force.mean_cutting_force_n` (its direction follows from the milling mode,
    spindle direction and the material's force ratios); ``force_direction`` and ``teeth_engaged`` are
    then ignored (still validated). ``force_model="paper"``: the seed's scalar force
    (``teeth_engaged`` "paper" = one tooth, or "mean") along ``force_direction``, a direction in the
    product frame (x feed, y = z x x, z tool axis); the default ``(-1, 0, 0)`` opposes the feed.
    """

    cutting: "CuttingParameters"
    material: "Material"
    frame_constraints: ProcessFrameConstraints = ProcessFrameConstraints()
    force_direction: tuple[float, float, float] = (-1.0, 0.0, 0.0)
    teeth_engaged: str = "paper"
    force_model: str = "mechanistic"

    def __post_init__(self):
        from .force import CuttingParameters, Material, force_direction, process_force_n

        if not isinstance(self.cutting, CuttingParameters):
            raise InputError("process.cutting", self.cutting, "must be CuttingParameters")
        if not isinstance(self.material, Material):
            raise InputError("process.material", self.material, "must be a Material (see force.material())")
        if not isinstance(self.frame_constraints, ProcessFrameConstraints):
            raise InputError("process.frame_constraints", self.frame_constraints, "must be ProcessFrameConstraints")
        if self.force_model not in FORCE_MODELS:
            raise InputError("process.force_model", self.force_model, "must be 'mechanistic' or 'paper'")
        object.__setattr__(self, "force_direction", tuple(force_direction(self.force_direction).tolist()))
        process_force_n(self.cutting, self.material, self.teeth_engaged)  # validates teeth_engaged

    @property
    def force_product_n(self) -> np.ndarray:
        """Process force on the tool in the product frame (3,) in N."""
        from .force import mean_cutting_force_n, process_force_n

        if self.force_model == "paper":
            return process_force_n(self.cutting, self.material, self.teeth_engaged) * np.asarray(self.force_direction)
        return mean_cutting_force_n(self.cutting, self.material)

    @property
    def force_magnitude_n(self) -> float:
        """|F_Proc| (N): the seed's scalar (Section 4.2.1) or the norm of the mechanistic mean force."""
        from .force import process_force_n

        if self.force_model == "paper":
            # straight from the scalar, so it stays bit-for-bit the seed's number
            return process_force_n(self.cutting, self.material, self.teeth_engaged)
        return float(np.linalg.norm(self.force_product_n))

    def force_world(self, product_rotation) -> np.ndarray:
        """Process force on the tool (N) in the world frame for product rotations (..., 3, 3) -> (..., 3)."""
        r = np.asarray(product_rotation, dtype=float)
        if self.force_model == "paper":
            return self.force_magnitude_n * (r @ np.asarray(self.force_direction))
        return r @ self.force_product_n
