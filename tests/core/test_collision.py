"""core/collision.py against python-fcl, computed independently, and against cases worked out by hand.

fcl is used two ways, each with the tolerance its algorithm earns (python-fcl 0.7, bundling fcl 0.7):

* ``EXACT_M`` (1e-9 m): fcl's closed forms -- capsule-capsule and sphere-capsule (segment closest
  points), sphere-box, and the triangle-triangle distance of BVH meshes (a box as 12 triangles, a
  segment as the degenerate triangle a, b, b). Ours are closed forms too (segment closest points; the
  piecewise-quadratic minimum along the segment for a box); the two agree to ~1e-14 m on unit-size
  scenes, so 1e-9 m is rounding with a wide margin, and far below anything a clearance (mm) cares about.
* ``GJK_M`` (1e-3 m), one-sided: fcl's capsule-box distance is libccd's GJK, which stops as soon as
  one step improves the distance by less than ``dist_tolerance`` (1e-6; python-fcl does not expose
  it) -- a stopping rule, not an error bound. On the capsule's round ends GJK converges slowly and
  stops above the true distance: by up to 3e-5 m on this file's cases (median 3e-8 m), by up to 4e-4 m
  on a larger sample of ~1800 similar ones; GJK_M leaves a margin for other fcl builds. Its
  value is the distance of a point of the Minkowski difference, so it is never below the truth:
  ``ours <= fcl + EXACT_M`` holds tightly, ``fcl - ours <= GJK_M`` loosely. The exact capsule-box
  check is the mesh comparison.

Overlapping shapes: fcl's distance is then version dependent (a signed value or a penetration depth),
so distances are compared only where both say the shapes are apart; where ``fcl.collide`` says they
meet, ours must be <= ``TOUCH_M``; where it says they do not, ours must be >= -``MPR_M`` (fcl's
primitive collide is libccd's MPR, which misses overlaps of up to a few 1e-7 m).
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

import fcl
from stiffmill.core.collision import (
    CUTTER_PART,
    CUTTING_PART,
    DEFAULT_CLEARANCE_MM,
    Box,
    Capsule,
    CollisionModel,
    clearances,
    point_box_distance,
    segment_box_distance,
    segment_distance,
)

SEED = 20170118
EXACT_M = 1e-9
GJK_M = 1e-3
TOUCH_M = 1e-9
MPR_M = 1e-6
HAND_M = 1e-12  # hand-worked numbers


# ---------------------------------------------------------------------------------------------------
# fcl helpers (nothing from core.collision is used to build the references)

def _z_onto(d) -> np.ndarray:
    """A rotation whose third column (the image of z) is d / |d|."""
    z = np.asarray(d, float) / np.linalg.norm(d)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = helper - (helper @ z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _quat_matrix(q) -> np.ndarray:
    """The rotation of the unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _fcl_capsule(p, q, r) -> fcl.CollisionObject:
    """fcl's capsule of the segment p-q and radius r (a sphere where p == q): fcl.Capsule(radius, lz)
    is centred at its origin along its z, so z is mapped onto q - p and the origin onto the midpoint."""
    p, q = np.asarray(p, float), np.asarray(q, float)
    length = np.linalg.norm(q - p)
    if length == 0.0:
        return fcl.CollisionObject(fcl.Sphere(r), fcl.Transform(np.eye(3), p))
    return fcl.CollisionObject(fcl.Capsule(r, length), fcl.Transform(_z_onto(q - p), (p + q) / 2))


def _fcl_box(half, rot, centre) -> fcl.CollisionObject:
    """fcl's box (full side lengths) at rot, centre; rot a 3x3 matrix or a quaternion (w, x, y, z)."""
    return fcl.CollisionObject(fcl.Box(*(2 * np.asarray(half, float))),
                               fcl.Transform(np.asarray(rot, float), np.asarray(centre, float)))


def _box_mesh(half, rot, centre) -> fcl.CollisionObject:
    """The box's surface as a BVH mesh of 12 triangles; vertex index 4*ix + 2*iy + iz, i = 0: -half."""
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    verts = (corners * half) @ np.asarray(rot).T + centre
    quads = [(0, 1, 3, 2), (4, 6, 7, 5),  # x = -h, +h
             (0, 4, 5, 1), (2, 3, 7, 6),  # y = -h, +h
             (0, 2, 6, 4), (1, 5, 7, 3)]  # z = -h, +h
    tris = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    mesh = fcl.BVHModel()
    mesh.beginModel(8, 12)
    mesh.addSubModel(verts, tris)
    mesh.endModel()
    return fcl.CollisionObject(mesh)


def _segment_mesh(a, b) -> fcl.CollisionObject:
    mesh = fcl.BVHModel()
    mesh.beginModel(3, 1)
    mesh.addSubModel(np.array([a, b, b], float), np.array([[0, 1, 2]]))
    mesh.endModel()
    return fcl.CollisionObject(mesh)


def _distance(o1, o2) -> float:
    return fcl.distance(o1, o2, fcl.DistanceRequest(), fcl.DistanceResult())


def _collide(o1, o2) -> bool:
    return fcl.collide(o1, o2, fcl.CollisionRequest(), fcl.CollisionResult()) > 0


def _fcl_segment_box(a, b, half, rot, centre) -> float:
    """Exact distance of segment a-b to the solid box, with fcl: 0 if the segment crosses the box's
    surface (mesh collision) or lies inside it (its end a, a sphere of radius 0, meets the box), else
    the triangle-triangle distance of the meshes (for a point, fcl's closed-form sphere-box)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if _collide(_fcl_capsule(a, a, 0.0), _fcl_box(half, rot, centre)):
        return 0.0
    if np.array_equal(a, b):
        return _distance(_fcl_capsule(a, a, 0.0), _fcl_box(half, rot, centre))
    seg, box = _segment_mesh(a, b), _box_mesh(half, rot, centre)
    return 0.0 if _collide(seg, box) else _distance(seg, box)


def _fcl_segment_segment(p1, q1, p2, q2) -> float:
    """Distance of two segments with fcl: two capsules of radius 0 (spheres of radius 0 for points)."""
    return _distance(_fcl_capsule(p1, q1, 0.0), _fcl_capsule(p2, q2, 0.0))


def _unit(v):
    return v / np.linalg.norm(v)


# ---------------------------------------------------------------------------------------------------
# random capsule pairs

@lru_cache(maxsize=1)
def _capsule_cases():
    """(kind, p1, q1, r1, p2, q2, r2) for ~460 pairs; the second segment is never a point (a
    test of its own below). Built once per session, from the seed."""
    rng = np.random.default_rng(SEED)
    cases = []
    u = rng.uniform
    for _ in range(150):  # anywhere in a unit cube
        p1, q1, p2, q2 = u(-1, 1, (4, 3))
        cases.append(("general", p1, q1, u(0.01, 0.3), p2, q2, u(0.01, 0.3)))
    for i in range(60):  # parallel and anti-parallel, some collinear, overlapping or not
        p1, q1 = u(-1, 1, (2, 3))
        off = _unit(rng.normal(size=3)) * u(0.05, 1.0) if i % 4 else (q1 - p1) * u(-2, 2)
        p2 = p1 + off
        q2 = p2 + (q1 - p1) * u(-1.5, 1.5)
        cases.append(("parallel", p1, q1, u(0.01, 0.2), p2, q2, u(0.01, 0.2)))
    for _ in range(60):  # crossing: closest points interior, `gap` apart along the common normal
        c = u(-0.5, 0.5, 3)
        d1, d2 = _unit(rng.normal(size=3)), _unit(rng.normal(size=3))
        n = _unit(np.cross(d1, d2))
        gap = u(0.0, 0.3)
        p1, q1 = c - u(0.1, 1) * d1, c + u(0.1, 1) * d1
        p2, q2 = c + gap * n - u(0.1, 1) * d2, c + gap * n + u(0.1, 1) * d2
        cases.append(("crossing", p1, q1, u(0.01, 0.2), p2, q2, u(0.01, 0.2)))
    for i in range(80):  # the first segment a point (and the second too, for every other case)
        p1, p2, q2 = u(-1, 1, (3, 3))
        if i % 2:
            q2 = p2.copy()
        cases.append(("point", p1, p1.copy(), u(0.01, 0.3), p2, q2, u(0.01, 0.3)))
    for i in range(100):  # touching: radii summing to the segments' distance, +- up to 1e-3 of it
        p1, q1, p2, q2 = u(-1, 1, (4, 3))
        d = _fcl_segment_segment(p1, q1, p2, q2)
        rel = 0.0 if i % 10 == 0 else rng.choice([-1.0, 1.0]) * 10 ** u(-9, -3)
        share = u(0.2, 0.8)
        total = d * (1 + rel)
        cases.append(("touching", p1, q1, share * total, p2, q2, (1 - share) * total))
    return cases


def _compare_capsules(cases):
    """Our signed capsule distances against fcl: (number compared, number colliding)."""
    compared = colliding = 0
    for kind, p1, q1, r1, p2, q2, r2 in cases:
        ours = float(segment_distance(p1, q1, p2, q2)) - r1 - r2
        o1, o2 = _fcl_capsule(p1, q1, r1), _fcl_capsule(p2, q2, r2)
        theirs = _distance(o1, o2)
        if _collide(o1, o2):
            colliding += 1
            assert ours <= TOUCH_M, (kind, p1, q1, r1, p2, q2, r2, ours)
        if theirs > 0 and ours > 0:
            compared += 1
            assert abs(ours - theirs) <= EXACT_M, (kind, p1, q1, r1, p2, q2, r2, ours, theirs)
    return compared, colliding


def test_capsule_capsule_matches_fcl():
    """segment_distance minus the radii equals fcl.distance of two fcl capsules (closed form in fcl,
    to EXACT_M) on general, parallel, crossing, point (first or both segments) and touching pairs,
    where both say they are apart; where fcl.collide says they meet, ours is <= TOUCH_M."""
    cases = _capsule_cases()
    compared, colliding = _compare_capsules(cases)
    assert compared > 250 and colliding > 50  # both rules were exercised


def test_crossing_segments_distance_is_the_gap():
    """Segments built to cross at interior points `gap` apart along their common normal: the distance
    is the gap (and fcl's radius-0 capsules agree)."""
    rng = np.random.default_rng(SEED)
    for _ in range(50):
        c = rng.uniform(-0.5, 0.5, 3)
        d1, d2 = _unit(rng.normal(size=3)), _unit(rng.normal(size=3))
        n = _unit(np.cross(d1, d2))
        gap = rng.uniform(0.0, 0.3)
        p1, q1 = c - 0.5 * d1, c + 0.7 * d1
        p2, q2 = c + gap * n - 0.4 * d2, c + gap * n + 0.6 * d2
        assert segment_distance(p1, q1, p2, q2) == pytest.approx(gap, abs=1e-12)
        assert _fcl_segment_segment(p1, q1, p2, q2) == pytest.approx(gap, abs=1e-12)


def test_capsule_vs_sphere_second_segment_a_point_matches_fcl():
    """segment_distance with the *second* segment a point (p2 == q2) against fcl's sphere-capsule
    distance, as in test_capsule_capsule_matches_fcl."""
    rng = np.random.default_rng(SEED)
    cases = []
    for _ in range(60):
        p1, q1, p2 = rng.uniform(-1, 1, (3, 3))
        cases.append(("point second", p1, q1, rng.uniform(0.01, 0.3), p2, p2.copy(), rng.uniform(0.01, 0.3)))
    _compare_capsules(cases)


def test_segment_distance_broadcasts():
    """A (2, 3, 3) batch of segment pairs gives (2, 3) distances, each fcl's for that pair."""
    rng = np.random.default_rng(SEED)
    p1, q1, p2, q2 = rng.uniform(-1, 1, (4, 2, 3, 3))
    batch = segment_distance(p1, q1, p2, q2)
    assert batch.shape == (2, 3)
    for i in range(2):
        for j in range(3):
            assert batch[i, j] == pytest.approx(_fcl_segment_segment(p1[i, j], q1[i, j], p2[i, j], q2[i, j]),
                                                abs=EXACT_M)


# ---------------------------------------------------------------------------------------------------
# random capsule-box cases

@lru_cache(maxsize=1)
def _box_cases():
    """(kind, a, b, radius, half, quaternion, centre) for 420 cases, built once from the seed."""
    rng = np.random.default_rng(SEED)
    u = rng.uniform
    cases = []
    for i in range(420):
        quat = _unit(rng.normal(size=4))
        half, centre = u(0.05, 0.5, 3), u(-0.3, 0.3, 3)
        rot = _quat_matrix(quat)
        r = u(0.01, 0.2)
        if i < 200:  # anywhere: mostly outside, some through
            kind = "random"
            a, b = u(-1, 1, (2, 3))
        elif i < 280:  # touching: the radius is the segment's distance, +- up to 1e-3 of it
            kind = "touching"
            while True:
                a, b = u(-1, 1, (2, 3))
                d = _fcl_segment_box(a, b, half, rot, centre)
                if d > 0.01:
                    break
            r = d * (1 + (0.0 if i % 10 == 0 else rng.choice([-1.0, 1.0]) * 10 ** u(-9, -3)))
        elif i < 340:  # through: a line through an inner point, both ends outside
            kind = "through"
            inner = centre + rot @ (u(-0.9, 0.9, 3) * half)
            d = _unit(rng.normal(size=3))
            a, b = inner - u(1.2, 2.0) * d, inner + u(1.2, 2.0) * d
        elif i < 370:  # wholly inside
            kind = "inside"
            a, b = (centre + rot @ (u(-0.9, 0.9, 3) * half) for _ in range(2))
        else:  # a point (fcl: a sphere)
            kind = "point"
            a = u(-1, 1, 3)
            b = a.copy()
        cases.append((kind, a, b, r, half, quat, centre))
    return cases


def _box(half, quat, centre) -> Box:
    pose = np.eye(4)
    pose[:3, :3] = _quat_matrix(quat)
    pose[:3, 3] = centre
    return Box("b", half, pose)


def test_capsule_box_matches_fcl_gjk():
    """segment_box_distance minus the radius against fcl.distance(Capsule, Box) (fcl.Box with full
    sides, its pose given to fcl as the quaternion, ours as its matrix): where both are apart, ours is
    never above fcl's GJK (<= fcl + EXACT_M) and at most GJK_M below; for a point (fcl's closed-form
    sphere-box) they agree to EXACT_M; where fcl.collide says they meet ours is <= TOUCH_M, where it
    says they do not, ours is >= -MPR_M; a segment through or inside the box has distance 0 (to TOUCH_M)."""
    compared = colliding = 0
    for kind, a, b, r, half, quat, centre in _box_cases():
        seg = float(segment_box_distance(a, b, _box(half, quat, centre)))
        ours = seg - r
        oc, ob = _fcl_capsule(a, b, r), _fcl_box(half, quat, centre)
        theirs = _distance(oc, ob)
        info = (kind, a, b, r, half, quat, centre, ours, theirs)
        if kind in ("through", "inside"):
            assert seg <= TOUCH_M, info  # 0 up to rounding (seen: 1e-16)
        if _collide(oc, ob):
            colliding += 1
            assert ours <= TOUCH_M, info
        else:
            assert ours >= -MPR_M, info
        if theirs > 0 and ours > 0:
            compared += 1
            assert ours <= theirs + EXACT_M, info
            assert theirs - ours <= (EXACT_M if kind == "point" else GJK_M), info
    assert compared > 200 and colliding > 150


def test_segment_box_matches_fcl_meshes_exactly():
    """segment_box_distance (radius 0) equals fcl's exact segment-box distance (the triangle-triangle
    distance of BVH meshes, 0 where the segment crosses or lies in the box) to EXACT_M in every case."""
    for kind, a, b, _r, half, quat, centre in _box_cases():
        ours = float(segment_box_distance(a, b, _box(half, quat, centre)))
        ref = _fcl_segment_box(a, b, half, _quat_matrix(quat), centre)
        assert abs(ours - ref) <= EXACT_M, (kind, a, b, half, quat, centre, ours, ref)


def test_segment_box_distance_broadcasts():
    """A (4, 5, 3) batch of segments against one box gives (4, 5) distances equal to the single ones."""
    rng = np.random.default_rng(SEED)
    quat = _unit(rng.normal(size=4))
    half, centre = np.array([0.3, 0.2, 0.1]), np.array([0.1, -0.1, 0.2])
    a, b = rng.uniform(-1, 1, (2, 4, 5, 3))
    box = _box(half, quat, centre)
    batch = segment_box_distance(a, b, box)
    assert batch.shape == (4, 5)
    for i in range(4):
        for j in range(5):
            assert batch[i, j] == pytest.approx(float(segment_box_distance(a[i, j], b[i, j], box)), abs=1e-15)
            assert batch[i, j] == pytest.approx(_fcl_segment_box(a[i, j], b[i, j], half, _quat_matrix(quat),
                                                                 centre), abs=EXACT_M)


def test_point_box_distance_matches_fcl():
    """point_box_distance of a (200, 3) batch of points (some inside) against a turned box equals fcl's
    closed-form sphere-box distance (radius 0) to EXACT_M, and 0 where fcl says the point is in it."""
    rng = np.random.default_rng(SEED)
    quat = _unit(rng.normal(size=4))
    half, centre = np.array([0.4, 0.25, 0.15]), np.array([0.1, -0.2, 0.3])
    points = rng.uniform(-1, 1, (200, 3)) * 0.5 + centre
    ours = point_box_distance(points, _box(half, quat, centre))
    assert ours.shape == (200,)
    inside = 0
    for p, d in zip(points, ours):
        sphere, box = _fcl_capsule(p, p, 0.0), _fcl_box(half, quat, centre)
        if _collide(sphere, box):
            inside += 1
            assert d == 0.0, (p, d)
        else:
            assert d == pytest.approx(_distance(sphere, box), abs=EXACT_M), p
    assert 10 < inside < 190


# ---------------------------------------------------------------------------------------------------
# hand-worked cases

def _v(*x):
    return np.array(x, dtype=float)


def test_parallel_unit_segments():
    """Two parallel unit segments along x, 0.3 apart in y: 0.3 (capsules of radius 0.1 each: 0.1);
    shifted by 1.4 along x they no longer overlap: the ends (1, 0) and (1.4, 0.3) are 0.5 apart
    (3-4-5); anti-parallel the same."""
    p1, q1 = _v(0, 0, 0), _v(1, 0, 0)
    assert segment_distance(p1, q1, _v(0, 0.3, 0), _v(1, 0.3, 0)) == pytest.approx(0.3, abs=HAND_M)
    assert segment_distance(p1, q1, _v(0, 0.3, 0), _v(1, 0.3, 0)) - 0.1 - 0.1 == pytest.approx(0.1, abs=HAND_M)
    assert segment_distance(p1, q1, _v(1.4, 0.3, 0), _v(2.4, 0.3, 0)) == pytest.approx(0.5, abs=HAND_M)
    assert segment_distance(p1, q1, _v(2.4, 0.3, 0), _v(1.4, 0.3, 0)) == pytest.approx(0.5, abs=HAND_M)
    # half overlapping (x 0.5..1.5): the overlap is 0.3 apart
    assert segment_distance(p1, q1, _v(1.5, 0.3, 0), _v(0.5, 0.3, 0)) == pytest.approx(0.3, abs=HAND_M)
    # collinear, 0.2 apart end to end
    assert segment_distance(p1, q1, _v(1.2, 0, 0), _v(2, 0, 0)) == pytest.approx(0.2, abs=HAND_M)


def test_skew_and_end_cases():
    """x from -1 to 1 and a y-parallel segment at z = 0.25 crossing over x = 0.3: 0.25; the same
    segment moved to x = 1.3 (past the first's end (1, 0, 0)): sqrt(0.3^2 + 0.25^2) = 0.390512...; two
    segments meeting at a point: 0."""
    p1, q1 = _v(-1, 0, 0), _v(1, 0, 0)
    assert segment_distance(p1, q1, _v(0.3, -1, 0.25), _v(0.3, 1, 0.25)) == pytest.approx(0.25, abs=HAND_M)
    assert segment_distance(p1, q1, _v(1.3, -1, 0.25), _v(1.3, 1, 0.25)) == pytest.approx(
        np.sqrt(0.09 + 0.0625), abs=HAND_M)
    assert segment_distance(p1, q1, _v(0.5, 0, 0), _v(0.5, 2, 3)) == pytest.approx(0.0, abs=HAND_M)


def test_point_first_and_two_points():
    """A point first: (0.5, 1, 0) to the x segment 0..1 is 1 (its foot (0.5, 0, 0) is interior);
    (2, 1, 0) is nearest the end (1, 0, 0): sqrt(2); two points (0, 0, 0), (0.3, 0.4, 0): 0.5."""
    p, a, b = _v(0.5, 1, 0), _v(0, 0, 0), _v(1, 0, 0)
    assert segment_distance(p, p, a, b) == pytest.approx(1.0, abs=HAND_M)
    assert segment_distance(_v(2, 1, 0), _v(2, 1, 0), a, b) == pytest.approx(np.sqrt(2), abs=HAND_M)
    assert segment_distance(a, a, _v(0.3, 0.4, 0), _v(0.3, 0.4, 0)) == pytest.approx(0.5, abs=HAND_M)


def test_point_second():
    """The point (0.5, 1, 0) as the *second* segment against the x segment 0..1: 1, as in the other
    order (the foot (0.5, 0, 0) is interior)."""
    p, a, b = _v(0.5, 1, 0), _v(0, 0, 0), _v(1, 0, 0)
    assert segment_distance(a, b, p, p) == pytest.approx(1.0, abs=HAND_M)


def test_segment_above_a_box_face():
    """Box of half sizes (0.5, 0.3, 0.2) at the origin: a segment at z = 0.5 over the top face (x, y
    inside the face) is 0.5 - 0.2 = 0.3 away; a tilted one rising from (-0.2, 0, 0.5) is nearest at
    that end: 0.3. The same box turned 90 deg about z and moved to (1, 2, 3) (world x half 0.3, y half
    0.5): a vertical segment at x = 1.4, y = 2.4 beside the +x face is 1.4 - 1.3 = 0.1 away; one 0.3
    over the top (z = 3.5) is 0.3; a capsule of radius 0.05 there: 0.25."""
    box = Box("b", _v(0.5, 0.3, 0.2))
    assert segment_box_distance(_v(-0.2, 0.1, 0.5), _v(0.3, -0.1, 0.5), box) == pytest.approx(0.3, abs=HAND_M)
    assert segment_box_distance(_v(-0.2, 0, 0.5), _v(0.2, 0, 0.9), box) == pytest.approx(0.3, abs=HAND_M)
    pose = np.eye(4)
    pose[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    pose[:3, 3] = (1, 2, 3)
    turned = Box("t", _v(0.5, 0.3, 0.2), pose)
    assert segment_box_distance(_v(1.4, 2.4, 2.9), _v(1.4, 2.4, 3.1), turned) == pytest.approx(0.1, abs=HAND_M)
    assert segment_box_distance(_v(0.8, 1.6, 3.5), _v(1.2, 2.4, 3.5), turned) == pytest.approx(0.3, abs=HAND_M)
    assert segment_box_distance(_v(0.8, 1.6, 3.5), _v(1.2, 2.4, 3.5), turned) - 0.05 == pytest.approx(
        0.25, abs=HAND_M)


def test_segment_past_a_box_edge_diagonally():
    """Unit cube (half 0.5) at the origin, its edge x = y = 0.5 along z: the segment (1.5, 0.5, -1) to
    (0.5, 1.5, 1) runs diagonally past it on the line x + y = 2; its point (1, 1, 0) is nearest, at
    sqrt(0.5^2 + 0.5^2) = 0.707107 from the edge (z = 0 within the edge). The cube turned 45 deg about z
    has an edge on the x axis at x = sqrt(0.5); the segment x = 1, z = 0.2, y from -1 to 1 passes it
    at 1 - sqrt(0.5) = 0.292893."""
    cube = Box("c", _v(0.5, 0.5, 0.5))
    assert segment_box_distance(_v(1.5, 0.5, -1), _v(0.5, 1.5, 1), cube) == pytest.approx(np.sqrt(0.5), abs=HAND_M)
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    pose = np.eye(4)
    pose[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    turned = Box("t", _v(0.5, 0.5, 0.5), pose)
    assert segment_box_distance(_v(1, -1, 0.2), _v(1, 1, 0.2), turned) == pytest.approx(1 - np.sqrt(0.5),
                                                                                       abs=HAND_M)


def test_segment_box_point_through_and_inside():
    """A point (a == b) at (0.8, 0, 0) is 0.8 - 0.5 = 0.3 from the unit cube; at (0.8, 0.9, 0) it is
    nearest the edge x = y = 0.5: sqrt(0.3^2 + 0.4^2) = 0.5; a segment through the cube and one inside
    it are at 0."""
    cube = Box("c", _v(0.5, 0.5, 0.5))
    p = _v(0.8, 0, 0)
    assert segment_box_distance(p, p, cube) == pytest.approx(0.3, abs=HAND_M)
    q = _v(0.8, 0.9, 0)
    assert segment_box_distance(q, q, cube) == pytest.approx(0.5, abs=HAND_M)
    assert segment_box_distance(_v(-2, 0.1, 0.2), _v(2, -0.3, 0.1), cube) == pytest.approx(0.0, abs=HAND_M)
    assert segment_box_distance(_v(-0.2, 0.1, 0.2), _v(0.1, -0.3, 0.1), cube) == pytest.approx(0.0, abs=HAND_M)


# ---------------------------------------------------------------------------------------------------
# clearances over a hand-built model

CLEARANCE_M = DEFAULT_CLEARANCE_MM / 1000.0  # 0.005
LINKS = (  # one capsule per link, in its joint frame
    (Capsule("column", _v(0, 0, 0), _v(0, 0, 0.5), 0.10),),
    (Capsule("arm", _v(0, 0, 0), _v(0.6, 0, 0), 0.08),),
    (Capsule("elbow", _v(0, 0, 0), _v(0.2, 0, 0), 0.07),),
    (Capsule("forearm", _v(0, 0, 0), _v(0.3, 0, 0), 0.06),),
    (Capsule("wrist", _v(0, 0, 0), _v(0.1, 0, 0), 0.05),),
    (Capsule("hand", _v(0, 0, 0), _v(0, 0, 0.1), 0.04),),
)
TOOL = (  # in the flange frame, along its z
    Capsule("holder", _v(0, 0, 0), _v(0, 0, 0.08), 0.04),
    Capsule(CUTTER_PART, _v(0, 0, 0.08), _v(0, 0, 0.15), 0.01),
    Capsule(CUTTING_PART, _v(0, 0, 0.15), _v(0, 0, 0.2), 0.01),
)
TABLE = Box("top", _v(1.5, 1.5, 0.1), np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -0.1], [0, 0, 0, 1.0]]),
            kind="table")  # top face z = 0
BLOCK = Box.from_bounds("block", (0.8, -0.3, 0.0), (1.4, 0.3, 0.2))  # workpiece, top face z = 0.2
MODEL = CollisionModel(LINKS, TOOL, (TABLE, BLOCK))

I3 = np.eye(3)
DOWN = np.diag([1.0, -1.0, -1.0])  # z -> -z (about x by 180 deg)
BACK = np.array([[0.0, 0, -1], [0, 1, 0], [1, 0, 0]])  # z -> -x (about y by -90 deg)
RZ90 = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])


def _flange(rot, org):
    f = np.eye(4)
    f[:3, :3], f[:3, 3] = rot, org
    return f


def _states():
    """Four states (rot (4, 6, 3, 3), org (4, 6, 3), flange (4, 4, 4)), world positions by hand:

    0 reach: column z 0.2..0.7 at x = y = 0; arm, elbow, forearm, wrist along x at z = 0.7 (x 0..0.6,
      0.6..0.8, 0.8..1.1, 1.1..1.2); hand down from (1.25, 0, 0.7) to the flange (1.25, 0, 0.6); tool
      down: holder z 0.6..0.52, shank 0.52..0.45, cutting length 0.45..0.40.
    1 turned: state 0 turned 90 deg about the world z (the arm along +y).
    2 milling: state 0 with links 2..6 and the flange 0.23 lower: cutting length z 0.22..0.17 (into
      the block, top 0.2), shank 0.29..0.22, holder 0.37..0.29.
    3 folded: state 0 with the tool pointing back (-x) from the flange at (1.25, 0, 0.65): holder x
      1.25..1.17, shank 1.17..1.10, cutting 1.10..1.05, all at z = 0.65, under the wrist (z 0.7).
    """
    rot0 = np.stack([I3, I3, I3, I3, I3, DOWN])
    org0 = np.array([[0, 0, 0.2], [0, 0, 0.7], [0.6, 0, 0.7], [0.8, 0, 0.7], [1.1, 0, 0.7], [1.25, 0, 0.7]])
    fl0 = _flange(DOWN, (1.25, 0, 0.6))
    rot1 = RZ90 @ rot0
    org1 = org0 @ RZ90.T
    fl1 = _flange(RZ90 @ DOWN, RZ90 @ fl0[:3, 3])
    org2 = org0 + np.array([[0, 0, 0]] + [[0, 0, -0.23]] * 5)  # frame 1 (the column) stays
    fl2 = _flange(DOWN, (1.25, 0, 0.37))
    fl3 = _flange(BACK, (1.25, 0, 0.65))
    rot = np.stack([rot0, rot1, rot0, rot0])
    org = np.stack([org0, org1, org2, org0])
    return rot, org, np.stack([fl0, fl1, fl2, fl3])


def _world_parts(model, rot, org, flange):
    """Per part: (frame, capsule name, part name, a, b, radius), a and b in the world, for one state."""
    out = []
    for frame, caps in list(enumerate(model.links)) + [(6, model.tool)]:
        R, o = (rot[frame], org[frame]) if frame < 6 else (flange[:3, :3], flange[:3, 3])
        for c in caps:
            name = f"link {frame + 1} {c.name}" if frame < 6 else f"tool {c.name}"
            out.append((frame, c.name, name, o + R @ c.a, o + R @ c.b, c.radius_m))
    return out


def _fcl_clearances(model, rot, org, flange):
    """Per state with fcl: (env distance, env pair, self distance, self pair, margin), the env pair the one
    of least margin (its distance less what it must keep: the clearance, none for the cutter's shank
    against the workpiece)."""
    out = []
    for s in range(rot.shape[0]):
        parts = _world_parts(model, rot[s], org[s], flange[s])
        env = []
        for _f, cname, name, a, b, r in parts:
            for box in model.obstacles:
                if box.kind == "workpiece" and cname == CUTTING_PART:
                    continue
                d = _fcl_segment_box(a, b, box.half_m, box.pose[:3, :3], box.pose[:3, 3]) - r
                keep = 0.0 if box.kind == "workpiece" and cname == CUTTER_PART else model.clearance_m
                env.append((d - keep, d, (name, f"{box.kind} {box.name}")))
        own = [(_fcl_segment_segment(a1, b1, a2, b2) - r1 - r2, (n1, n2))
               for m, (f1, _c1, n1, a1, b1, r1) in enumerate(parts)
               for (f2, _c2, n2, a2, b2, r2) in parts[m + 1:] if abs(f1 - f2) >= 2]
        e, o = min(env, key=lambda x: x[0]), min(own, key=lambda x: x[0])
        out.append((e[1], e[2], o[0], o[1], min(e[0], o[0])))
    return out


def test_clearances_hand_values():
    """The four states' clearances, worked by hand (clearance 0.005):
    0: env 0.1 (column bottom z 0.2 over the table top, radius 0.1), self sqrt(0.05^2 + 0.1^2) - 0.05
       - 0.04 = 0.021803 (wrist end (1.2, 0, 0.7) to holder top (1.25, 0, 0.6); frame indices 4 and 6,
       two apart), margin min(0.1 - 0.005, 0.021803) = 0.021803;
    1: the same (the table is square about z, the robot moved rigidly);
    2: env 0.02 - 0.01 = 0.01 (shank bottom z 0.22 over the block's top 0.2: no clearance asked of it,
       so its margin is its distance 0.01, the least of the state), self 0.021803, margin 0.01;
    3: env 0.1, self 0.05 - 0.05 - 0.04 = -0.04 (wrist z 0.7 over the holder z 0.65, x 1.17..1.2 in
       common), margin -0.04 (a collision)."""
    rot, org, flange = _states()
    c = clearances(MODEL, rot, org, flange)
    wrist_holder = np.hypot(0.05, 0.1) - 0.05 - 0.04
    np.testing.assert_allclose(c.env_m, [0.1, 0.1, 0.01, 0.1], atol=1e-9)
    np.testing.assert_allclose(c.self_m, [wrist_holder, wrist_holder, wrist_holder, -0.04], atol=1e-9)
    np.testing.assert_allclose(c.margin_m, [wrist_holder, wrist_holder, 0.01, -0.04], atol=1e-9)
    assert [c.pair_name(i) for i in c.env_pair] == [
        "link 1 column / table top", "link 1 column / table top",
        f"tool {CUTTER_PART} / workpiece block", "link 1 column / table top"]
    assert [c.pair_name(i) for i in c.self_pair] == ["link 5 wrist / tool holder"] * 4
    np.testing.assert_allclose(c.env_margin_m, [0.1 - CLEARANCE_M, 0.1 - CLEARANCE_M, 0.01, 0.1 - CLEARANCE_M], atol=1e-9)
    which, dist = c.nearest()
    assert [c.pair_name(i) for i in which] == ["link 5 wrist / tool holder"] * 2 + [
        f"tool {CUTTER_PART} / workpiece block", "link 5 wrist / tool holder"]
    np.testing.assert_allclose(dist, [wrist_holder, wrist_holder, 0.01, -0.04], atol=1e-9)


def test_clearances_match_fcl():
    """env_m, self_m, margin_m and the names of the nearest pairs equal those computed pair by pair with
    fcl (exact segment-box via meshes, segment-segment via radius-0 capsules, radii subtracted), and the
    pair list is every part against every box (less the cutting length against the workpiece), then
    every two parts on frames two or more apart. With ``exact_within_m`` inf the margins are the same;
    with 0 (exact only where the broad phase cannot rule out a collision) env_m and self_m are lower
    bounds of fcl's and state 3's collision is still found."""
    rot, org, flange = _states()
    c = clearances(MODEL, rot, org, flange)
    ref = _fcl_clearances(MODEL, rot, org, flange)
    for s, (env, env_pair, own, own_pair, margin) in enumerate(ref):
        assert c.env_m[s] == pytest.approx(env, abs=EXACT_M)
        assert c.self_m[s] == pytest.approx(own, abs=EXACT_M)
        assert c.margin_m[s] == pytest.approx(margin, abs=EXACT_M)
        assert c.pairs[c.env_pair[s]] == env_pair
        assert c.pairs[c.self_pair[s]] == own_pair
    # measured exactly everywhere: the same; measured only where a collision cannot be ruled out: lower
    # bounds, and still the collision of state 3
    everywhere = clearances(MODEL, rot, org, flange, exact_within_m=np.inf)
    np.testing.assert_allclose(everywhere.margin_m, [r[4] for r in ref], atol=EXACT_M)
    bounds = clearances(MODEL, rot, org, flange, exact_within_m=0.0)
    assert np.all(bounds.env_m <= np.array([r[0] for r in ref]) + EXACT_M)
    assert np.all(bounds.self_m <= np.array([r[2] for r in ref]) + EXACT_M)
    assert bounds.margin_m[3] == pytest.approx(-0.04, abs=EXACT_M)
    parts = _world_parts(MODEL, rot[0], org[0], flange[0])
    expected = [(n, f"{b.kind} {b.name}") for _f, cn, n, *_ in parts for b in MODEL.obstacles
                if not (b.kind == "workpiece" and cn == CUTTING_PART)]
    expected += [(n1, n2) for m, (f1, _c1, n1, *_r1) in enumerate(parts)
                 for (f2, _c2, n2, *_r2) in parts[m + 1:] if abs(f1 - f2) >= 2]
    assert c.pairs == tuple(expected)


def test_cutting_length_exempt_cutter_shank_without_clearance():
    """Milling (state 2): the cutting length is 0.03 deep in the block, yet exempt (no such pair; it is
    still checked against the table: 0.17 - 0.01 = 0.16); the shank keeps no clearance from the
    block: its margin and its env distance are its plain distance 0.01. Renamed, the
    same parts lose their roles: an ordinary cutting part would give -0.01 (0 to the box, less its
    radius), an ordinary shank the margin 0.01 - 0.005 = 0.005."""
    rot, org, flange = _states()
    c = clearances(MODEL, rot[2:3], org[2:3], flange[2:3])
    names = [" / ".join(p) for p in c.pairs]
    assert f"tool {CUTTING_PART} / workpiece block" not in names
    assert f"tool {CUTTING_PART} / table top" in names
    assert f"tool {CUTTER_PART} / workpiece block" in names
    assert c.margin_m[0] == pytest.approx(0.01, abs=1e-9)
    assert c.env_m[0] == pytest.approx(0.01, abs=1e-9)
    # the cutting part against the table alone, with fcl
    cut = _world_parts(MODEL, rot[2], org[2], flange[2])[-1]
    assert cut[1] == CUTTING_PART
    assert _fcl_segment_box(cut[3], cut[4], TABLE.half_m, TABLE.pose[:3, :3], TABLE.pose[:3, 3]) - cut[5] == \
        pytest.approx(0.16, abs=1e-9)

    def renamed(old, new):
        tool = tuple(Capsule(new, t.a, t.b, t.radius_m) if t.name == old else t for t in TOOL)
        return CollisionModel(LINKS, tool, MODEL.obstacles)

    plain_cut = clearances(renamed(CUTTING_PART, "cutting length"), rot[2:3], org[2:3], flange[2:3])
    assert plain_cut.env_m[0] == pytest.approx(-0.01, abs=1e-9)
    assert plain_cut.pair_name(plain_cut.env_pair[0]) == "tool cutting length / workpiece block"
    plain_shank = clearances(renamed(CUTTER_PART, "shank"), rot[2:3], org[2:3], flange[2:3])
    assert plain_shank.env_m[0] == pytest.approx(0.01, abs=1e-9)
    assert plain_shank.margin_m[0] == pytest.approx(0.01 - CLEARANCE_M, abs=1e-9)


def test_self_pairs_skip_adjacent_frames():
    """self_pairs() is every two parts on frames two or more apart (the tool is frame 6, beside link 6
    on frame 5): frames one apart and parts of one body are skipped. In state 0 the adjacent pairs
    overlap (fcl.collide: arm/elbow, wrist/hand, hand/holder, ...) and yet self_m is positive; counting
    them, fcl's least distance would be negative."""
    frames = [f for f, _ in MODEL.parts]
    assert frames == [0, 1, 2, 3, 4, 5, 6, 6, 6]
    expected = [(m, n) for m in range(9) for n in range(m + 1, 9) if abs(frames[m] - frames[n]) >= 2]
    assert MODEL.self_pairs() == expected
    assert (4, 6) in expected and (5, 6) not in expected and (6, 7) not in expected  # wrist/holder in
    rot, org, flange = _states()
    parts = _world_parts(MODEL, rot[0], org[0], flange[0])
    adjacent = [(p, q) for m, p in enumerate(parts) for q in parts[m + 1:] if abs(p[0] - q[0]) == 1]
    overlapping = [(p[2], q[2]) for p, q in adjacent
                   if _collide(_fcl_capsule(p[3], p[4], p[5]), _fcl_capsule(q[3], q[4], q[5]))]
    assert ("link 2 arm", "link 3 elbow") in overlapping and ("link 6 hand", "tool holder") in overlapping
    c = clearances(MODEL, rot[:1], org[:1], flange[:1])
    assert c.self_m[0] > 0.02
    with_adjacent = min(_fcl_segment_segment(p[3], p[4], q[3], q[4]) - p[5] - q[5] for p, q in adjacent)
    assert with_adjacent < 0


def test_allowed_frame_pairs_are_not_checked():
    """``allowed`` frame pairs (either order) drop out of self_pairs(): allowing frames 4 and 6 (wrist,
    tool), state 3's self distance is no longer the wrist/holder -0.04 but the forearm (z 0.7, radius
    0.06) over the shank or cutting length (z 0.65, radius 0.01) at x = 1.1: 0.05 - 0.07 = -0.02."""
    rot, org, flange = _states()
    for allowed in ({(4, 6)}, {(6, 4)}):
        model = CollisionModel(LINKS, TOOL, MODEL.obstacles, allowed=frozenset(allowed))
        assert model.self_pairs() == [(m, n) for m, n in MODEL.self_pairs() if (m, n) not in ((4, 6), (4, 7), (4, 8))]
        c = clearances(model, rot[3:], org[3:], flange[3:])
        assert c.self_m[0] == pytest.approx(-0.02, abs=1e-9)
        assert c.pair_name(c.self_pair[0]) in (f"link 4 forearm / tool {CUTTER_PART}",
                                               f"link 4 forearm / tool {CUTTING_PART}")  # a tie


def test_clearances_without_obstacles():
    """Without obstacles env_m is inf with no pair (-1, named ""), and the margin is self_m."""
    rot, org, flange = _states()
    c = clearances(CollisionModel(LINKS, TOOL), rot, org, flange)
    assert np.all(np.isinf(c.env_m)) and np.all(c.env_pair == -1) and c.pair_name(-1) == ""
    np.testing.assert_array_equal(c.margin_m, c.self_m)


def test_clearances_sphere_tool_part_matches_fcl():
    """A tool part that is a sphere (a == b: a probe ball of radius 0.03 at (1.25, 0, 0.5) in state 0)
    against the only link capsule, the wrist (x 1.1..1.2 at z 0.7, radius 0.05; frames two apart): self_m
    is sqrt(0.05^2 + 0.2^2) - 0.05 - 0.03 = 0.126155 (nearest point (1.2, 0, 0.7)), as fcl's
    sphere-capsule distance."""
    wrist = LINKS[4]
    model = CollisionModel(((), (), (), (), wrist, ()), (Capsule("probe ball", _v(0, 0, 0.1), _v(0, 0, 0.1), 0.03),))
    rot, org, flange = _states()
    c = clearances(model, rot[:1], org[:1], flange[:1])
    theirs = _distance(_fcl_capsule(_v(1.25, 0, 0.5), _v(1.25, 0, 0.5), 0.03),
                       _fcl_capsule(_v(1.1, 0, 0.7), _v(1.2, 0, 0.7), 0.05))
    assert theirs == pytest.approx(np.hypot(0.05, 0.2) - 0.08, abs=EXACT_M)
    assert c.pair_name(c.self_pair[0]) == "link 5 wrist / tool probe ball"
    assert c.self_m[0] == pytest.approx(theirs, abs=EXACT_M)
