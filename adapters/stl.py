"""STL meshes: read (binary and ASCII) and write (binary). Units are the caller's (the file has none)."""
from __future__ import annotations

import struct

import numpy as np

from stiffmill.core.errors import InputError

__all__ = ["read_stl", "write_stl", "box_mesh"]

MAX_TRIANGLES = 5_000_000


def read_stl(data: bytes, source: str = "<stl>") -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) and triangles (m, 3) of an STL file; identical vertices are merged."""
    if len(data) >= 84:
        (count,) = struct.unpack_from("<I", data, 80)
        if 84 + 50 * count == len(data):
            if count > MAX_TRIANGLES:
                raise InputError(source, count, f"has more than {MAX_TRIANGLES} triangles")
            rec = np.frombuffer(data, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]),
                                count=count, offset=84)
            corners = rec["v"].astype(float).reshape(-1, 3)
            return _index(corners, source)
    text = data.decode("ascii", errors="replace")
    if not text.lstrip().startswith("solid"):
        raise InputError(source, f"{len(data)} bytes", "is neither a binary STL (size does not match its triangle count) nor an ASCII STL")
    rows = [ln.split()[1:4] for ln in text.splitlines() if ln.strip().startswith("vertex")]
    try:
        corners = np.array(rows, dtype=float)
    except ValueError:
        raise InputError(source, "vertex", "has a vertex line that is not three numbers") from None
    if corners.size == 0 or len(corners) % 3:
        raise InputError(source, len(corners), "ASCII STL needs a multiple of three vertices")
    return _index(corners, source)


def _index(corners: np.ndarray, source: str):
    if not np.all(np.isfinite(corners)):
        raise InputError(source, "vertex", "has a NaN or infinite coordinate")
    vertices, inverse = np.unique(corners, axis=0, return_inverse=True)
    return vertices, inverse.reshape(-1, 3).astype(np.int64)


def write_stl(vertices: np.ndarray, triangles: np.ndarray, name: str = "stiffmill") -> bytes:
    """Binary STL of a mesh (normals from the winding)."""
    v = np.asarray(vertices, dtype=float)
    t = np.asarray(triangles, dtype=np.int64)
    tri = v[t]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)
    rec = np.zeros(len(t), dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]))
    rec["n"], rec["v"] = n, tri
    header = name.encode("ascii", "replace")[:80].ljust(80, b" ")
    return header + struct.pack("<I", len(t)) + rec.tobytes()


def box_mesh(lower, upper) -> tuple[np.ndarray, np.ndarray]:
    """A closed box between two corners: 8 vertices, 12 outward-facing triangles."""
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    v = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    # vertex index = 4 ix + 2 iy + iz
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    t = [tri for a, b, c, d in quads for tri in ((a, b, c), (a, c, d))]
    return v, np.array(t, dtype=np.int64)
