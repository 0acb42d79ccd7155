"""Hot-path kernels in structure-of-arrays form.

A batch of 3x3 matrices is a nested list ``m[r][c]`` and a batch of 3-vectors a list ``v[r]``, each
entry either a contiguous (N,) array or a Python float (a constant of the model). Products skip the
zeros and ones of the constant entries (joint axes along coordinate axes give many), so the chain of
6 joints costs a few dozen contiguous vector operations instead of stacked small-matrix products,
which numpy does slowly. These functions are private; the public API is in robot, statics and cost.
"""
from __future__ import annotations

import numpy as np


def _is_const(a) -> bool:
    return type(a) is float


def mul(a, b):
    """a * b for floats or arrays, folding constants 0 and +-1."""
    if _is_const(a):
        if a == 0.0:
            return 0.0
        if a == 1.0:
            return b
        if a == -1.0:
            return -b
        if _is_const(b):
            return a * b
    if _is_const(b):
        if b == 0.0:
            return 0.0
        if b == 1.0:
            return a
        if b == -1.0:
            return -a
    return a * b


def add(a, b):
    """a + b for floats or arrays, folding a constant 0."""
    if _is_const(a) and a == 0.0:
        return b
    if _is_const(b) and b == 0.0:
        return a
    return a + b


def sub(a, b):
    return add(a, mul(-1.0, b))


def const_vector(v) -> list:
    return [float(v[r]) for r in range(3)]


def matmul(a, b) -> list:
    return [[add(add(mul(a[r][0], b[0][c]), mul(a[r][1], b[1][c])), mul(a[r][2], b[2][c])) for c in range(3)]
            for r in range(3)]


def matvec(a, v) -> list:
    return [add(add(mul(a[r][0], v[0]), mul(a[r][1], v[1])), mul(a[r][2], v[2])) for r in range(3)]


def vadd(a, b) -> list:
    return [add(a[i], b[i]) for i in range(3)]


def vsub(a, b) -> list:
    return [sub(a[i], b[i]) for i in range(3)]


def vscale(s, v) -> list:
    return [mul(s, v[i]) for i in range(3)]


def cross(a, b) -> list:
    return [sub(mul(a[1], b[2]), mul(a[2], b[1])),
            sub(mul(a[2], b[0]), mul(a[0], b[2])),
            sub(mul(a[0], b[1]), mul(a[1], b[0]))]


def dot(a, b):
    return add(add(mul(a[0], b[0]), mul(a[1], b[1])), mul(a[2], b[2]))


def chain(constants, q: np.ndarray, joints: int = 6):
    """Joint frames of a serial chain. ``q`` (6, N) contiguous rows; returns lists of 6 rotations, origins.

    ``constants`` are (A, B, C, p) of :class:`~stiffmill.core.robot.Kinematics`: joint i's placement
    rotation times its rotation by q_i is ``A + sin(q_i) B + (1 - cos(q_i)) C``, its origin ``p`` in the
    parent joint frame.
    """
    a, b, c, pp = constants
    rots, orgs = [], []
    r_prev = None
    o_prev = None
    for i in range(joints):
        s = np.sin(q[i])
        v = 1.0 - np.cos(q[i])
        m = [[add(add(float(a[i, r, col]), mul(float(b[i, r, col]), s)), mul(float(c[i, r, col]), v))
              for col in range(3)] for r in range(3)]
        if r_prev is None:
            o = const_vector(pp[i])
            r_new = m
        else:
            o = vadd(o_prev, matvec(r_prev, const_vector(pp[i])))
            r_new = matmul(r_prev, m)
        rots.append(r_new)
        orgs.append(o)
        r_prev, o_prev = r_new, o
    return rots, orgs


def materialise(x, n: int) -> np.ndarray:
    """An entry (float or (N,) array) as an (N,) array."""
    return np.full(n, x) if _is_const(x) else x


def stack_vectors(vs, n: int) -> np.ndarray:
    """List of 3-vectors (SoA) -> (N, len, 3) array."""
    return np.stack([np.stack([materialise(v[i], n) for i in range(3)], axis=-1) for v in vs], axis=1)


def stack_matrices(ms, n: int) -> np.ndarray:
    """List of 3x3 matrices (SoA) -> (N, len, 3, 3) array."""
    return np.stack([np.stack([np.stack([materialise(m[r][c], n) for c in range(3)], axis=-1)
                               for r in range(3)], axis=-2) for m in ms], axis=1)
