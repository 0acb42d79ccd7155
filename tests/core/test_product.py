"""Algorithm 1 / Eq. (1): product frames along a two-edge path, and bad edges."""
from __future__ import annotations

import numpy as np
import pytest

from stiffmill.core.errors import InputError
from stiffmill.core.product import Edge, ProductModel

# two edges of an L on a plane z = 0.5, tool pointing down
E1 = Edge([1.0, 0.0, 0.5], [1.2, 0.0, 0.5], [0, 0, -1])
E2 = Edge([1.2, 0.0, 0.5], [1.2, 0.1, 0.5], [0, 0, -1])
P = ProductModel((E1, E2), l=100)

# by hand: edge 1 feeds +x, tool -z -> y = z x x = (0,0,-1) x (1,0,0) = (0,-1,0)
R1 = np.array([[1, 0, 0], [0, -1, 0], [0, 0, -1]], dtype=float).T
# edge 2 feeds +y: y = (0,0,-1) x (0,1,0) = (1,0,0)
R2 = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]], dtype=float).T


@pytest.mark.parametrize("k, rotation, position", [
    (0.0, R1, [1.0, 0.0, 0.5]),
    (50.0, R1, [1.1, 0.0, 0.5]),      # l/2: middle of edge 1
    (100.0, R1, [1.2, 0.0, 0.5]),     # l: end of edge 1, still edge 1's orientation
    (100.0 + 1e-9, R2, [1.2, 1e-12, 0.5]),  # just past the corner: edge 2
    (150.0, R2, [1.2, 0.05, 0.5]),
    (200.0, R2, [1.2, 0.1, 0.5]),     # n l: end of the last edge
])
def test_frames_by_hand(k, rotation, position):
    t = P.frame(k)
    np.testing.assert_allclose(t[:3, :3], rotation, atol=1e-15)
    np.testing.assert_allclose(t[:3, 3], position, atol=1e-12)
    np.testing.assert_array_equal(t[3], [0, 0, 0, 1])


def test_vectorised_and_bounds():
    k = np.array([[0.0, 100.0], [150.0, 200.0]])
    t = P.frame(k)
    assert t.shape == (2, 2, 4, 4)
    np.testing.assert_array_equal(P.edge_index(k), [[0, 0], [1, 1]])
    assert P.k_max == 200.0
    np.testing.assert_allclose(P.k_grid(1.0), np.arange(201.0))
    with pytest.raises(InputError, match="outside the product bounds"):
        P.frame(200.5)
    with pytest.raises(InputError, match="k"):
        P.frame(np.nan)
    with pytest.raises(InputError, match="k_step"):
        P.k_grid(0.3)


def test_feed_direction_is_made_orthogonal_to_the_tool():
    e = Edge([0, 0, 0], [1, 0, 0.1], [0, 0, -1])  # edge slightly inclined to the tool's plane
    r = e.rotation
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(r[:, 2], [0, 0, -1])
    assert r[:, 0] @ [1, 0, 0] > 0.99


@pytest.mark.parametrize("kwargs, field", [
    (dict(start=[0, 0, 0], end=[0, 0, 0], tool_dir=[0, 0, -1]), "zero length"),
    (dict(start=[0, 0, 0], end=[0, 0, 1], tool_dir=[0, 0, -1]), "parallel to the feed"),
    (dict(start=[0, 0, 0], end=[1, 0, 0], tool_dir=[0, 0, 0]), "tool_dir"),
    (dict(start=[0, np.nan, 0], end=[1, 0, 0], tool_dir=[0, 0, -1]), "start"),
    (dict(start=[0, 0, 0], end=[1, 0, np.inf], tool_dir=[0, 0, -1]), "end"),
    (dict(start=[0, 0], end=[1, 0, 0], tool_dir=[0, 0, -1]), "start"),
])
def test_bad_edges(kwargs, field):
    with pytest.raises(InputError, match=field) as exc:
        Edge(**kwargs)
    assert isinstance(exc.value, ValueError)


def test_bad_product():
    with pytest.raises(InputError, match="at least one"):
        ProductModel(())
    with pytest.raises(InputError, match="product.l"):
        ProductModel((E1,), l=0)
