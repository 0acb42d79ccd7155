"""Arc and helix interpolation to a chord tolerance, shared by the APT and G-code readers.

An arc runs from a start point around a centre and an axis to an end point. The direction of travel is
the right-hand rule about ``axis`` (counter-clockwise seen from the tip of ``axis``); a reader whose format
says otherwise passes the negated axis. The part of the motion along the axis (a helix) is interpolated
linearly, and so is a small difference between the start and end radii (CAM files round their
coordinates), so that the first and last points are the given ones exactly.

All lengths are in one unit of the caller's choice (the readers use m); angles in rad. Everything is
vectorised: one arc of any number of points costs a few numpy calls.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["ArcError", "ArcFrame", "arc_frame", "max_step_angle", "interpolate_arc", "centre_from_radius",
           "MAX_STEP_ANGLE"]

MAX_STEP_ANGLE = math.pi / 2  # rad: no chord spans more than a quarter turn, however loose the tolerance

_TINY = 1e-12


class ArcError(ValueError):
    """The geometry of an arc is inconsistent (readers turn it into an InputError at the record's line)."""


@dataclass(frozen=True)
class ArcFrame:
    """The circle an arc lies on, seen from its start point.

    ``centre`` (3,), ``axis`` (3,) unit; ``u`` (3,) the unit radial direction of the start point and
    ``v = axis x u``, so that a point at angle phi is ``centre + h axis + rho (cos phi u + sin phi v)``;
    ``r0``, ``r1`` the radii of the start and end points, ``h0``, ``h1`` their heights along the axis;
    ``partial`` the angle from start to end in [0, 2 pi), right-handed about ``axis``.
    """

    centre: np.ndarray
    axis: np.ndarray
    u: np.ndarray
    v: np.ndarray
    r0: float
    r1: float
    h0: float
    h1: float
    partial: float

    @property
    def closed(self) -> bool:
        """True when the end point lies at the start point's angle (a full circle, or whole turns)."""
        return self.partial < 1e-12 or self.partial > 2 * math.pi - 1e-12


def arc_frame(start, end, centre, axis) -> ArcFrame:
    """The :class:`ArcFrame` of an arc from ``start`` to ``end`` about ``centre`` and ``axis`` (all (3,)).

    Raises :class:`ArcError` when the axis is a zero vector or the start or end point lies on the axis.
    (Plain floats: for one 3-vector, numpy's per-call cost dominates.)
    """
    sx, sy, sz = (float(x) for x in start)
    ex, ey, ez = (float(x) for x in end)
    cx, cy, cz = (float(x) for x in centre)
    ax, ay, az = (float(x) for x in axis)
    n = math.sqrt(ax * ax + ay * ay + az * az)
    if n < _TINY:
        raise ArcError("the arc's axis is a zero vector")
    ax, ay, az = ax / n, ay / n, az / n
    rs = (sx - cx, sy - cy, sz - cz)
    re = (ex - cx, ey - cy, ez - cz)
    h0 = rs[0] * ax + rs[1] * ay + rs[2] * az
    h1 = re[0] * ax + re[1] * ay + re[2] * az
    ps = (rs[0] - h0 * ax, rs[1] - h0 * ay, rs[2] - h0 * az)
    pe = (re[0] - h1 * ax, re[1] - h1 * ay, re[2] - h1 * az)
    r0, r1 = math.sqrt(ps[0] ** 2 + ps[1] ** 2 + ps[2] ** 2), math.sqrt(pe[0] ** 2 + pe[1] ** 2 + pe[2] ** 2)
    if r0 < _TINY or r1 < _TINY:
        raise ArcError("the arc's " + ("start" if r0 < _TINY else "end") + " point lies on its axis (radius 0)")
    u = (ps[0] / r0, ps[1] / r0, ps[2] / r0)
    v = (ay * u[2] - az * u[1], az * u[0] - ax * u[2], ax * u[1] - ay * u[0])  # axis x u
    partial = math.atan2(pe[0] * v[0] + pe[1] * v[1] + pe[2] * v[2],
                         pe[0] * u[0] + pe[1] * u[1] + pe[2] * u[2]) % (2 * math.pi)
    return ArcFrame(np.array((cx, cy, cz)), np.array((ax, ay, az)), np.array(u), np.array(v), r0, r1, h0, h1,
                    partial)


def max_step_angle(radius: float, chord_tol: float) -> float:
    """The largest angle (rad) a chord may span on a circle of ``radius`` to stay within ``chord_tol``.

    The chord's sagitta ``r (1 - cos(dphi / 2))`` equals the tolerance at ``dphi = 2 acos(1 - tol / r)``;
    capped at :data:`MAX_STEP_ANGLE`.
    """
    if chord_tol <= 0:
        raise ArcError(f"the chord tolerance must be > 0, got {chord_tol}")
    if chord_tol >= radius:
        return MAX_STEP_ANGLE
    return min(2.0 * math.acos(1.0 - chord_tol / radius), MAX_STEP_ANGLE)


def interpolate_arc(frame: ArcFrame, end, sweep: float, chord_tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Points along an arc after its start, to the chord tolerance, and their parameter t in (0, 1].

    Parameters
    ----------
    frame : ArcFrame
        From :func:`arc_frame`.
    end : (3,) float
        The end point; the last point returned is exactly this.
    sweep : float
        The angle travelled (rad, > 0; more than 2 pi for several turns), right-handed about the axis.
    chord_tol : float
        The largest distance of the arc from the chords, in the unit of the points.

    Returns
    -------
    t : (n,) float
        The arc parameter of each point, ``k / n`` for k = 1..n.
    points : (n, 3) float
        The points; the start point is not among them.
    """
    if not sweep > 0:
        raise ArcError(f"the arc's sweep must be > 0, got {sweep}")
    step = max_step_angle(max(frame.r0, frame.r1), chord_tol)
    n = max(1, math.ceil(sweep / step - 1e-9))
    t = np.arange(1, n + 1, dtype=float) / n
    phi = t * sweep
    rho = frame.r0 + (frame.r1 - frame.r0) * t
    # (n, 3) = [h, rho cos phi, rho sin phi] @ [axis; u; v], plus the centre
    coef = np.stack((frame.h0 + (frame.h1 - frame.h0) * t, rho * np.cos(phi), rho * np.sin(phi)), axis=1)
    pts = coef @ np.stack((frame.axis, frame.u, frame.v)) + frame.centre
    pts[-1] = end
    return t, pts


def centre_from_radius(start, end, axis, radius: float, tol: float) -> np.ndarray:
    """The centre of the arc of signed ``radius`` from ``start`` to ``end``, right-handed about ``axis``.

    ``radius > 0`` gives the arc of at most half a turn, ``radius < 0`` the longer one (G-code's R word).
    The chord is measured in the plane normal to ``axis``; a chord longer than ``2 |radius|`` by at most
    ``tol`` puts the centre at its middle. Raises :class:`ArcError` for a zero chord (no full circle with
    R) or a radius too small for the chord.
    """
    start, end, axis = (np.asarray(x, dtype=float) for x in (start, end, axis))
    a = axis / np.linalg.norm(axis)
    chord = end - start
    chord = chord - (chord @ a) * a
    d = float(np.linalg.norm(chord))
    r = abs(float(radius))
    if d < _TINY:
        raise ArcError("an arc given by its radius cannot end where it starts (use the centre for a full circle)")
    if r < _TINY:
        raise ArcError("the arc's radius is zero")
    h2 = r * r - 0.25 * d * d
    if h2 < 0:
        if d / 2 - r > tol:
            raise ArcError(f"the radius {r:.6g} is too small for the chord {d:.6g} to the end point "
                           f"(needs at least {d / 2:.6g})")
        h2 = 0.0
    mid = start + 0.5 * chord
    c = chord / d
    left = np.array((a[1] * c[2] - a[2] * c[1], a[2] * c[0] - a[0] * c[2], a[0] * c[1] - a[1] * c[0]))
    # a x c: the centre of the shorter right-handed arc lies to the chord's left
    return mid + math.copysign(math.sqrt(h2), radius) * left
