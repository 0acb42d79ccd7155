"""The milling task: product, process and resource together (the seed's PPR model)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import InputError
from .path_product import PathProduct
from .process import ProcessModel
from .product import ProductModel
from .resource import Resource

__all__ = ["MillingTask"]


@dataclass(frozen=True)
class MillingTask:
    """A robotic milling task: what is milled (product), how (process) and by what (resource).

    The product is the seed's edges (:class:`ProductModel`) or a CAM toolpath (:class:`PathProduct`).

    ``configuration`` is the KUKA Status (0..7) of the IK branch the robot mills in, part of the task:
    one configuration along a continuous cut (default 2: A1 in front, elbow up, A5 > 0).
    """

    product: ProductModel | PathProduct
    process: ProcessModel
    resource: Resource
    name: str = ""
    configuration: int = 2
    #: a toolpath's process per cutting segment (its operation's cutting parameters: tool, feed, spindle);
    #: empty: ``process`` everywhere. ``process`` is then the one that cuts most of the length.
    segment_processes: tuple = ()
    _segment_forces_n: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        c = self.configuration
        if isinstance(c, bool) or not isinstance(c, (int, np.integer)) or not 0 <= int(c) <= 7:
            raise InputError("task.configuration", c, "must be a KUKA Status 0..7")
        object.__setattr__(self, "configuration", int(c))
        for attr, cls in (("product", (ProductModel, PathProduct)), ("process", (ProcessModel,)), ("resource", (Resource,))):
            if not isinstance(getattr(self, attr), cls):
                raise InputError(f"task.{attr}", getattr(self, attr), f"must be a {' or '.join(c.__name__ for c in cls)}")
        seg = tuple(self.segment_processes)
        if seg and (len(seg) != self.product.n or not all(isinstance(p, ProcessModel) for p in seg)):
            raise InputError("task.segment_processes", f"<{len(seg)} items>",
                             f"must be one ProcessModel per segment of the product ({self.product.n})")
        object.__setattr__(self, "segment_processes", seg)
        # the force of each segment's process in its feed frame, once (the state cost asks per chunk)
        object.__setattr__(self, "_segment_forces_n",
                           np.stack([p.force_world(np.eye(3)) for p in seg]) if seg else None)

    def collision_model(self, clearance_m: float):
        """The cell's :class:`~stiffmill.core.collision.CollisionModel`: the robot's link capsules, the
        tool's parts (in the flange frame) with the cutter (the diameter of the widest process), the
        resource's obstacles (with the workpiece's box where the task gives one) or else the workpiece
        mesh's bounding box; None if the robot has no collision shapes."""
        from .collision import CUTTER_PART, CUTTING_PART, Box, Capsule, CollisionModel

        res = self.resource
        robot, tool = res.robot, res.tool
        if robot.collision is None:
            return None

        def in_flange(c: Capsule) -> Capsule:
            t = tool.flange_to_tcp
            return Capsule(c.name, t[:3, :3] @ c.a + t[:3, 3], t[:3, :3] @ c.b + t[:3, 3], c.radius_m)

        parts = [in_flange(c) for c in tool.collision]
        if tool.cutter_length_m:
            r = max(p.cutting.tool_diameter_m for p in (self.segment_processes or (self.process,))) / 2
            cut = float(tool.cutting_length_m or tool.cutter_length_m)
            parts.append(in_flange(Capsule(CUTTING_PART, np.array([0.0, 0.0, -cut]), np.zeros(3), r)))
            if tool.cutter_length_m > cut:
                parts.append(in_flange(Capsule(CUTTER_PART, np.array([0.0, 0.0, -float(tool.cutter_length_m)]),
                                               np.array([0.0, 0.0, -cut]), r)))
        # compared in the robot's base frame (where joint_frames gives the links): the obstacles moved into it
        to_base = res.world_in_base
        obstacles = [Box(b.name, b.half_m, to_base @ b.pose, b.kind) for b in res.obstacles]
        wp = getattr(self.product, "workpiece", None)
        if wp is not None and len(wp.vertices) and not any(b.kind == "workpiece" for b in res.obstacles):
            # a mesh (an AML project's STL) as its bounding box in the world: conservative, and for a
            # part with pockets or steps too much so (a mesh narrow phase is not there yet)
            lo, hi = wp.bounds
            box = Box.from_bounds(wp.name, lo, hi)
            obstacles.append(Box(box.name, box.half_m, to_base @ box.pose, "workpiece"))
        return CollisionModel(tuple(robot.collision), tuple(parts), tuple(obstacles), float(clearance_m),
                              frozenset(tuple(p) for p in robot.collision_allowed))

    def force_feed_n(self, k) -> np.ndarray:
        """The process force (N) in the feed frame (feed, cross-feed, tool axis) at each k: (...) -> (..., 3);
        the process of k's segment where the task has one per segment."""
        k = np.asarray(k, dtype=float)
        if self._segment_forces_n is None:
            return np.broadcast_to(self.process.force_world(np.eye(3)), k.shape + (3,))
        return self._segment_forces_n[self.product.edge_index(k)]
