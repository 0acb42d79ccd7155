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


# ---- plausible ranges, upward tools, messages ---------------------------------------------------------

def test_edge_length_range():
    from stiffmill.core.errors import RangeError

    Edge([0, 0, 0], [1e-5, 0, 0], [0, 0, -1])  # 0.01 mm: the shortest
    Edge([0, 0, 0], [20.0, 0, 0], [0, 0, -1])  # 20 m: the longest
    with pytest.raises(RangeError, match=r"edge 'e'.length = 0.005 mm: from \(0, 0, 0\) to \(0.005, 0, 0\) mm, "
                                         r"outside the plausible range 0.01 mm..20 m of the length of an edge"):
        Edge([0, 0, 0], [5e-6, 0, 0], [0, 0, -1], name="e")
    with pytest.raises(RangeError, match=r"= 21,000 mm: from \(0, 0, 0\) to \(21,000, 0, 0\) mm, .*0.01 mm..20 m"):
        Edge([0, 0, 0], [21.0, 0, 0], [0, 0, -1], name="e")
    with pytest.raises(InputError, match="more than 1000 m from the world origin"):
        Edge([0, 0, 1e300], [1, 0, 1e300], [0, 0, -1])


@pytest.mark.parametrize("tool", [[0, 0, 1], [0, 0.9, 0.2], [1, 0, 0.15]])
def test_an_upward_tool_is_refused_unless_allowed(tool):
    up = Edge([1.2, 0.0, 0.5], [1.2, 0.1, 0.5], tool, name="B-C")
    assert up.tool_dir[2] > 0.1
    with pytest.raises(InputError) as exc:
        ProductModel((E1, up))
    msg = str(exc.value)
    assert msg.startswith("edge 2 of 2 'B-C'.tool_dir = (")
    assert "the tool points upward" in msg and "set allow_upward_tool on the edge or the product" in msg
    assert exc.value.edge_number == 2
    assert ProductModel((E1, up), allow_upward_tool=True).allow_upward_tool
    allowed = Edge([1.2, 0.0, 0.5], [1.2, 0.1, 0.5], tool, name="B-C", allow_upward_tool=True)
    assert ProductModel((E1, allowed)).edges[1].allow_upward_tool


def test_a_horizontal_or_slightly_raised_tool_is_not_upward():
    side = Edge([1.2, 0.0, 0.5], [1.2, 0.1, 0.5], [1, 0, 0.1])  # z = 0.0995 after normalising: at the limit
    ProductModel((side,))


def test_l_range():
    from stiffmill.core.errors import RangeError

    with pytest.raises(RangeError, match=r"product.l = 1000000000000.0: outside the plausible range 0.1..10,000"):
        ProductModel((E1,), l=1e12)
    ProductModel((E1,), l=6.0)


@pytest.mark.parametrize("kwargs, text", [
    (dict(start=np.array([0, np.nan, 0]), end=[1, 0, 0], tool_dir=[0, 0, -1]), "edge 'x'.start = (0, nan, 0)"),
    (dict(start=np.zeros(3), end=np.array([1.0, 0, 0]), tool_dir=np.array([1.0, 0, 0])),
     "edge 'x'.tool_dir = (1, 0, 0): is parallel to the feed direction (1, 0, 0)"),
    (dict(start=np.zeros(3), end=np.zeros(3), tool_dir=np.array([0, 0, -1.0])), "edge 'x'.end = (0, 0, 0) m"),
    (dict(start=np.zeros(3), end=np.array([1.0, 0, 0]), tool_dir=np.zeros(3)), "edge 'x'.tool_dir = [0.0, 0.0, 0.0]"),
])
def test_edge_messages_have_no_numpy_reprs(kwargs, text):
    with pytest.raises(InputError) as exc:
        Edge(**kwargs, name="x")
    assert text in str(exc.value)
    assert "array(" not in str(exc.value) and "np.float" not in str(exc.value)
