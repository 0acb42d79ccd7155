"""The RMP space of a milling task (seed Eq. 13-15) and the validity of its states and motions.

Dimensions (Eq. 13): dim_RMP = DoF_product (k) + DoF_process (delta_alpha) + DoF_resource (0) = 2.
Bounds (Eq. 14): k in [0, n l]; delta_alpha in [delta_alpha_min, delta_alpha_max] of the process.
Start and goal (Eq. 15): k = 0 and k = n l, each with the delta_alpha of least state cost there among
the valid states.

What the seed leaves implicit, and stiffmill enforces:

* a valid **state** is reached by the chosen IK configuration within the joint limits less a margin, and
  keeps a distance from the wrist (A5 = 0), elbow (A3 at the stretched arm) and shoulder (wrist centre
  on the A1 axis) singularities;
* a valid **motion** moves the tool forward (k never decreases), keeps the configuration, and needs joint
  speeds under the robot's limits at the programmed feed rate: moving from k1 to k2 takes the time the
  feed needs for that stretch of path, and every joint must cover its change in that time.

Corners. At k = m l the product frame turns with the next edge (about the tool axis, by the corner angle
phi_m). The robot's own motion is continuous there only if delta_alpha jumps by -phi_m, which keeps the
tool's heading. The *heading* psi = delta_alpha + theta(k), with theta the sum of the corner angles passed,
is therefore the coordinate in which motions are interpolated and planned; paths are reported in
(k, delta_alpha), where they show the paper's steps at the corners (seed Figure 11).
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from .._checks import finite_scalar
from ..errors import InputError, PlanningError
from ..collision import DEFAULT_CLEARANCE_MM, Clearances, state_clearances
from ..ik import elbow_threshold, shoulder_distance_m, within_limits
from ..task import MillingTask

__all__ = ["Validity", "ValidityThresholds", "RmpSpace", "state_validity", "joint_step_ok",
           "TURNABLE_JOINTS", "joint_difference", "joint_speed_limits", "joint_motion", "joint_within_limit",
           "SPEED_TOLERANCE_RAD"]

TURNABLE_JOINTS = np.array([True, False, False, True, False, True])  # A1, A4, A6 wrap by whole turns


class Validity(IntEnum):
    """Why a state is (not) valid, in order of precedence."""

    VALID = 0
    UNREACHABLE = 1
    JOINT_LIMIT = 2
    WRIST_SINGULARITY = 3
    ELBOW_SINGULARITY = 4
    SHOULDER_SINGULARITY = 5
    COLLISION = 6  # a robot or tool part nearer an obstacle than the clearance, or two robot parts touching


@dataclass(frozen=True)
class ValidityThresholds:
    """Margins of a valid state and the speed budget of a valid motion.

    ``joint_margin_deg``: distance from every joint limit; ``wrist_deg``: minimum |A5|;
    ``elbow_deg``: minimum |A3 - A3_stretched|; ``shoulder_m``: minimum distance of the wrist centre from
    the A1 axis; ``joint_speed_fraction``: share of each joint's rated speed a motion may use;
    ``corner_stops``: whether the tool may stop at a corner (k = m l) and turn about its axis in place, as
    a KRL LIN without approximation stops there anyway (the turn then passes through valid states only);
    ``clearance_mm``: the distance every robot and tool part keeps from the cell's obstacles (the table,
    fixtures, the workpiece; see :mod:`stiffmill.core.collision`), ``collisions``: whether to check them.
    """

    joint_margin_deg: float = 1.0
    wrist_deg: float = 5.0
    elbow_deg: float = 5.0
    shoulder_m: float = 0.1
    joint_speed_fraction: float = 1.0
    corner_stops: bool = True
    clearance_mm: float = DEFAULT_CLEARANCE_MM
    collisions: bool = True

    def __post_init__(self):
        for name in ("joint_margin_deg", "wrist_deg", "elbow_deg", "shoulder_m", "clearance_mm"):
            finite_scalar(f"validity.{name}", getattr(self, name), nonnegative=True)
        if not isinstance(self.collisions, (bool, np.bool_)):
            raise InputError("validity.collisions", self.collisions, "must be true or false")
        f = finite_scalar("validity.joint_speed_fraction", self.joint_speed_fraction, positive=True)
        if f > 1.0:
            raise InputError("validity.joint_speed_fraction", f, "cannot exceed 1 (the rated speed)")


def state_validity(task: MillingTask, q: np.ndarray, reachable: np.ndarray,
                   thresholds: ValidityThresholds, clearances: Clearances | None = None) -> np.ndarray:
    """Validity code (...) of states with joint values q (..., 6) and IK reachability (...).

    ``clearances`` of all the states (flattened), where the caller has them already; else the states
    valid otherwise are measured here."""
    robot = task.resource.robot
    q = np.asarray(q, dtype=float)
    out = np.full(q.shape[:-1], Validity.VALID, dtype=np.int8)
    with np.errstate(invalid="ignore"):
        shoulder = shoulder_distance_m(robot, q) < thresholds.shoulder_m
        elbow = np.abs(np.sin(q[..., 2] - elbow_threshold(robot.opw))) < np.sin(np.radians(thresholds.elbow_deg))
        wrist = np.abs(np.sin(q[..., 4])) < np.sin(np.radians(thresholds.wrist_deg))
        limits = ~within_limits(robot, q, np.radians(thresholds.joint_margin_deg))
    # lowest code wins: write from the last to the first reason
    for mask, code in ((shoulder, Validity.SHOULDER_SINGULARITY), (elbow, Validity.ELBOW_SINGULARITY),
                       (wrist, Validity.WRIST_SINGULARITY), (limits, Validity.JOINT_LIMIT),
                       (~np.asarray(reachable, dtype=bool), Validity.UNREACHABLE)):
        out[mask] = code
    if thresholds.collisions and task.resource.robot.collision is not None:
        flat = out.reshape(-1)
        idx = np.flatnonzero(flat == Validity.VALID)  # only states valid otherwise are measured
        if clearances is not None:
            flat[idx[clearances.margin_m[idx] < 0]] = Validity.COLLISION
        elif idx.size:
            c = state_clearances(task, q.reshape(-1, 6)[idx], thresholds.clearance_mm / 1000.0, exact_within_m=0.0)
            if c is not None:
                flat[idx[c.margin_m < 0]] = Validity.COLLISION
    return out


# The motion-validity rule, one place for every planner and the path check: a joint's motion between two
# states is its difference, the short way round for A1, A4 and A6, and it must fit into the time the feed
# takes, at the joint's allowed speed: |dq_j| <= v_j dt (+ SPEED_TOLERANCE_RAD).
SPEED_TOLERANCE_RAD = 1e-9


def joint_speed_limits(task: MillingTask, thresholds: ValidityThresholds, margin: float = 1.0) -> np.ndarray:
    """(6,) the speed each joint may use (rad/s): rated x ``joint_speed_fraction`` x ``margin``."""
    return task.resource.robot.kinematics.velocity * thresholds.joint_speed_fraction * margin


def joint_motion(d, joint: int):
    """A difference of joint ``joint``'s values, the short way round if the joint turns whole turns.

    Keeps the dtype of ``d`` (the DP tests in single precision)."""
    if not TURNABLE_JOINTS[joint]:
        return d
    two_pi = np.asarray(2 * np.pi, dtype=np.asarray(d).dtype)
    return d - two_pi * np.rint(d / two_pi)


def joint_within_limit(d, joint: int, limit):
    """True where joint ``joint`` covers the difference ``d`` within ``limit`` (rad; v_j dt)."""
    with np.errstate(invalid="ignore"):
        return np.abs(joint_motion(d, joint)) <= limit + SPEED_TOLERANCE_RAD


def joint_difference(q_from: np.ndarray, q_to: np.ndarray) -> np.ndarray:
    """Joint motion q_to - q_from (..., 6), the short way round for the joints that turn whole turns
    (:func:`joint_motion` on all joints at once)."""
    d = np.asarray(q_to, dtype=float) - np.asarray(q_from, dtype=float)
    turn = d[..., TURNABLE_JOINTS]
    d[..., TURNABLE_JOINTS] = turn - (2 * np.pi) * np.rint(turn / (2 * np.pi))
    return d


def joint_step_ok(task: MillingTask, q_from, q_to, dt_s, thresholds: ValidityThresholds,
                  margin: float = 1.0) -> np.ndarray:
    """True where every joint covers q_to - q_from within dt_s at its allowed speed: (..., 6) -> (...).

    The rule of :func:`joint_within_limit` for all joints at once. ``margin`` < 1 keeps a reserve, for
    motions checked on interpolated joint values (T-RRT's chart)."""
    v = joint_speed_limits(task, thresholds, margin)
    limit = v * np.asarray(dt_s, dtype=float)[..., None]
    with np.errstate(invalid="ignore"):
        return np.all(np.abs(joint_difference(q_from, q_to)) <= limit + SPEED_TOLERANCE_RAD, axis=-1)


@dataclass(frozen=True)
class RmpSpace:
    """The RMP space of a task: dimension, bounds, corner angles and the feed's timing (Eq. 13-14)."""

    task: MillingTask
    configuration: int
    thresholds: ValidityThresholds

    def __post_init__(self):
        if self.task.process.frame_constraints.dof != 1:
            raise PlanningError("the process fixes delta-alpha (A is not a Range): there is nothing to plan")

    # Eq. 13
    @property
    def dimension(self) -> int:
        """dim_RMP = DoF_product + DoF_process + DoF_resource."""
        return 1 + self.task.process.frame_constraints.dof + 0

    # Eq. 14
    @property
    def bounds(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """((k_min, k_max), (dalpha_min, dalpha_max)) with delta_alpha in rad."""
        return (0.0, self.task.product.k_max), self.task.process.frame_constraints.dalpha_bounds

    @property
    def corner_angles(self) -> np.ndarray:
        """(n - 1,) angle phi_m (rad) the product frame turns about the tool axis at corner m (k = m l);
        zeros for a toolpath, whose reference direction does not jump."""
        return self.task.product.corner_angles

    def heading_offset(self, k) -> np.ndarray:
        """theta(k) (rad): the corner angles passed up to k, so that psi = delta_alpha + theta(k)."""
        m = self.task.product.edge_index(k)
        theta = np.concatenate([[0.0], np.cumsum(self.corner_angles)])
        return theta[m]

    def seconds_per_k(self, k_to) -> np.ndarray:
        """Time (s) the motion needs per unit of k on the stretch that ends at ``k_to``: the feed on a cut
        (the process's on an edge, the program's on a toolpath), the rapid on a link between segments."""
        return self.task.product.seconds_per_k(k_to, self.task.process.cutting.feed_rate_m_s)

    def link_rows(self, k: np.ndarray) -> np.ndarray:
        """Indices i of the rows k[i] -> k[i+1] that span a link between two toolpath segments (none for edges)."""
        return np.flatnonzero(self.task.product.links_between(k))
