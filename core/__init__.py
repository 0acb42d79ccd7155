"""stiffmill.core -- the seed's models, pure and vectorised (no file, network or FMI I/O).

Modules follow the paper: :mod:`.product` (Alg. 1, Eq. 1), :mod:`.process` (Eq. 2), :mod:`.force`
(Section 4.2.1), :mod:`.robot` and :mod:`.ik` (Section 4.3.1), :mod:`.statics` (Eq. 3-5),
:mod:`.compliance` (Eq. 6, 8), :mod:`.cost` (Eq. 7-11).
"""
from .compliance import JointCompliance, joint_deflections
from .cost import CostMap, StateCosts, StateStatus, cost_map, state_cost, tcp_frames
from .errors import InputError, PlanningError, ShapeError, StiffmillError
from .force import CuttingParameters, Material, material
from .process import FrameConstraint, ProcessFrameConstraints, ProcessModel
from .product import Edge, ProductModel
from .resource import Resource
from .robot import Kinematics, LinkMasses, OpwParameters, Robot, Tool, kinematics_from_urdf
from .task import MillingTask

__all__ = [
    "JointCompliance", "joint_deflections", "CostMap", "StateCosts", "StateStatus", "cost_map",
    "state_cost", "tcp_frames", "InputError", "PlanningError", "ShapeError", "StiffmillError",
    "CuttingParameters", "Material", "material", "FrameConstraint", "ProcessFrameConstraints",
    "ProcessModel", "Edge", "ProductModel", "Resource", "Kinematics", "LinkMasses", "OpwParameters",
    "Robot", "Tool", "kinematics_from_urdf", "MillingTask",
]
