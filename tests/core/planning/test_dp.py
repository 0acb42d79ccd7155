"""The global DP planner: exact on a hand-made valley, never worse than the baseline, valid motions."""
from __future__ import annotations


import numpy as np
import pytest

from stiffmill.core.ik import status_of, within_limits
from stiffmill.core.planning import Validity, evaluate_path, plan_dp
from stiffmill.core.planning.objectives import max_deviation, mean_deviation, mechanical_work
from stiffmill.core.planning.path import baseline_samples


def test_dp_follows_a_known_valley_exactly(square, straight_space, synthetic_grid):
    space = straight_space(0.344, 400.0)  # 0.172 s per unit of k: up to 4 x 18 deg per step
    k = space.task.product.k_grid(1.0)
    a_deg = np.arange(-180.0, 180.5, 1.0)
    valley = 60.0 * np.sin(2 * np.pi * k / 400.0)
    cost = 1.0 + ((a_deg[None, :] - valley[:, None]) / 30.0) ** 2
    g = synthetic_grid(space, 1.0, 1.0, cost)
    best = np.argmin(cost[:, :-1], axis=1)  # the valley floor, row by row: feasible (< 1 deg per step)
    for objective in ("mean", "max"):
        np.testing.assert_array_equal(plan_dp(g, objective).columns, best)
    # the mechanical work only counts rises: the floor between grid columns makes it stray by at most one
    assert np.max(np.abs(plan_dp(g, "mechanical-work").columns - best)) <= 1


@pytest.mark.parametrize("objective", ["mean", "max", "mechanical-work"])
def test_dp_equals_exhaustive_search_on_a_small_problem(square, objective, straight_space, synthetic_grid):
    import itertools

    from stiffmill.core.planning.grid import start_goal_columns

    # 7 rows x 7 columns (-30..30 deg by 10); A1 = delta-alpha / 4 may move 105 deg/s x dt = 5.25 deg per row,
    # i.e. delta-alpha 21 deg: transitions of at most 2 columns; one state made invalid
    space = straight_space(0.05 * 0.005 * 6, 6.0, (-30, 30))  # 0.05 s per unit of k
    dt = space.seconds_per_k(1.0)
    max_cols = int(np.floor(np.degrees(space.task.resource.robot.kinematics.velocity[0]) * dt * 4 / 10 + 1e-9))
    rng = np.random.default_rng(7)
    cost = rng.uniform(1.0, 2.0, size=(7, 7))
    cost[3, 3] = np.nan
    g = synthetic_grid(space, 1.0, 10.0, cost)
    start, goal = start_goal_columns(g)
    eps = 0.01

    def value(seq):
        c = cost[np.arange(7), seq]
        if objective == "mean":
            return np.sum((c[1:] + c[:-1]) / 2)
        if objective == "max":
            return np.max(c)
        dpsi = np.diff(np.array(seq) * 10.0)
        return np.sum(np.maximum(np.diff(c), 0)) + eps * np.sum(np.hypot(1.0, dpsi))

    best = np.inf
    for mid in itertools.product(range(7), repeat=5):
        seq = (start, *mid, goal)
        if np.any(np.abs(np.diff(seq)) > max_cols) or not np.all(np.isfinite(cost[np.arange(7), seq])):
            continue
        best = min(best, value(seq))
    r = plan_dp(g, objective, epsilon=eps, free_ends=False)
    assert max_cols == 2
    assert r.value == pytest.approx(best, rel=1e-12)
    assert value(tuple(r.columns)) == pytest.approx(best, rel=1e-12)
    if objective != "mechanical-work":
        # free ends (the default beyond the paper's objective): the optimum over every start and goal
        best_free = np.inf
        for seq in itertools.product(range(7), repeat=7):
            if np.any(np.abs(np.diff(seq)) > max_cols) or not np.all(np.isfinite(cost[np.arange(7), seq])):
                continue
            best_free = min(best_free, value(seq))
        free = plan_dp(g, objective, epsilon=eps)
        assert free.value == pytest.approx(best_free, rel=1e-12) and best_free <= best


def test_dp_objectives_are_never_worse_than_baseline_or_trrt_like_paths(grid, space):
    for objective, figure in (("mechanical-work", "mechanical_work"), ("mean", "mean_deviation_mm"),
                              ("max", "max_deviation_mm")):
        r = plan_dp(grid, objective)
        k = grid.k[r.rows]  # a row appears more than once where the path turns at a corner stop
        path = evaluate_path(space, k, grid.dalpha[r.columns])
        base = evaluate_path(space, *baseline_samples(space, grid.k))
        assert path.valid, path.violations
        assert base.valid, base.violations
        assert getattr(path, figure) <= getattr(base, figure) + 1e-9
        # DP's value is the objective of its own path, computed again from the samples
        c = grid.cost_mm[r.rows, r.columns]
        recomputed = {"mechanical-work": mechanical_work(k, path.psi_deg, c),
                      "mean": mean_deviation(k, c) * (grid.k[-1] - grid.k[0]),
                      "max": max_deviation(c)}[objective]
        assert r.value == pytest.approx(recomputed, rel=1e-9)


def test_dp_path_is_a_valid_milling_motion(grid, space):
    task = space.task
    r = plan_dp(grid, "mean")
    path = evaluate_path(space, grid.k[r.rows], grid.dalpha[r.columns])
    dk = np.diff(path.k)
    assert np.all(dk >= 0)  # forward
    corner = np.isin(path.k[1:], [100.0, 200.0, 300.0])
    assert np.all(corner[dk == 0])  # it stops only at corners
    assert np.all(status_of(task.resource.robot, path.q) == space.configuration)  # one configuration
    assert np.all(within_limits(task.resource.robot, path.q))  # joint limits, after unwrapping
    moving = dk > 0
    dt = dk[moving] * space.seconds_per_k(path.k[1:][moving])
    speed = np.abs(np.diff(path.q, axis=0)[moving]) / dt[:, None]
    assert np.all(speed <= task.resource.robot.kinematics.velocity + 1e-9)  # joint speeds while feeding
    # the same figures from the state costs of the exact model (not the grid)
    np.testing.assert_allclose(path.cost_mm, grid.cost_mm[r.rows, r.columns], rtol=1e-12)


def test_a_turn_at_a_corner_stop_when_the_way_on_needs_it(grid, space):
    from dataclasses import replace as dc_replace

    from stiffmill.core.errors import PlanningError
    from stiffmill.core.planning import RmpSpace, ValidityThresholds

    free = plan_dp(grid, "mean")
    col = {int(i): int(c) for i, c in zip(free.rows, free.columns)}
    validity = grid.validity.copy()
    # before the corner only a narrow lane around the free path; after it only a band 100 deg away from
    # the heading-keeping continuation: no motion at the feed rate joins them, a turn at the stop does
    for row in range(95, 100):
        lane = np.zeros(grid.dalpha.size, dtype=bool)
        lane[(col[row] + np.arange(-3, 4)) % 360] = True
        validity[row, ~lane] = Validity.UNREACHABLE
    band = np.zeros(grid.dalpha.size, dtype=bool)
    band[(col[101] + 100 + np.arange(-3, 4)) % 360] = True
    validity[101, ~band] = Validity.UNREACHABLE
    blocked = dc_replace(grid, validity=validity, cost_mm=np.where(validity == 0, grid.cost_mm, np.nan))
    r = plan_dp(blocked, "mean")
    at_corner = r.columns[r.rows == 100]
    assert len(at_corner) > 10  # the path turns at k = 100, column by column
    assert np.all(np.abs(np.diff(at_corner) % 360) == 1) or np.all(np.abs(np.diff(at_corner) % 360) == 359)
    path = evaluate_path(space, grid.k[r.rows], grid.dalpha[r.columns])
    assert 100.0 in [s[0] for s in path.stops]
    no_stops = dc_replace(blocked, space=RmpSpace(space.task, space.configuration, ValidityThresholds(corner_stops=False)))
    with pytest.raises(PlanningError, match="no valid motion reaches k = 101"):
        plan_dp(no_stops, "mean")


def _transitions_by_brute_force(grid, tr, rows, d):
    """Rows i -> i + 1 with column change d, each transition on its own, by fancy indexing in float32
    arithmetic: (allowed (rows, na), mean-type step cost (rows, na))."""
    from stiffmill.core.planning.rmp import TURNABLE_JOINTS

    na = tr.na
    i = np.asarray(rows)[:, None]
    j = np.arange(na)[None, :]
    src = j - tr.shift[i] - d
    inside = (src >= 0) & (src < na)
    src = src % na if grid.circular else np.clip(src, 0, na - 1)
    q = np.asarray(grid.q[:, :na], dtype=np.float32)
    moved = q[i + 1, j] - q[i, src]  # (rows, na, 6)
    two_pi = np.float32(2 * np.pi)
    moved[..., TURNABLE_JOINTS] -= two_pi * np.rint(moved[..., TURNABLE_JOINTS] / two_pi)
    joints_ok = np.all(np.abs(moved) <= tr.limit[i] + 1e-9, axis=-1)
    c = tr.cost
    allowed = (inside | grid.circular) & np.isfinite(c[i, src]) & np.isfinite(c[i + 1, j]) & joints_ok
    return allowed, 0.5 * (c[i + 1, j] + c[i, src]) * tr.dk[i]


@pytest.mark.parametrize("tight", [False, True])
@pytest.mark.parametrize("bound", [None, 3])
def test_transitions_of_a_block_equal_a_test_of_every_transition(grid, tight, bound):
    """The DP's blocks of transitions (the row test that clears whole rows, the transition-by-transition
    test of the rest, corners) against every transition tested on its own. The example's sound bound
    (~125 columns) leaves every row to the one-by-one test; a bound of 3 (a toolpath's turn cap) lets the
    row test clear most rows. ``tight`` cuts the joint limits to the median joint change, so that the row
    test fails and many transitions are refused."""
    from stiffmill.core.planning.dp import Transitions

    tr = Transitions(grid, "mean", 1e-4)
    if bound is not None:
        tr.bound, tr.w = bound, bound
    if tight:
        moved = np.abs(np.diff(np.asarray(grid.q[:, :tr.na], dtype=np.float32), axis=0))
        tr.limit = np.nanmedian(moved, axis=1).astype(np.float32)
    nk = grid.k.size
    checked = refused = 0
    for r0 in range(0, nk - 1, 97):  # blocks of an odd size, corners inside
        r1 = min(r0 + 97, nk - 1)
        rows = np.arange(r0, r1)
        offsets, steps = tr.block(r0, r1)
        for slot, d in enumerate(offsets):
            allowed, cost = _transitions_by_brute_force(grid, tr, rows, int(d))
            got = steps[slot]
            np.testing.assert_array_equal(np.isfinite(got), allowed, err_msg=f"rows {r0}..{r1}, d = {d}")
            np.testing.assert_allclose(got[allowed], cost[allowed], rtol=1e-12)
            checked += allowed.sum()
            refused += (~allowed & np.isfinite(cost)).sum()
        size = (offsets.size + 1) // 2  # the stopping rule: two sizes beyond the last allowed admit none
        for d in [e for sz in (size, size + 1) if sz <= tr.bound for e in (sz, -sz)]:
            assert not _transitions_by_brute_force(grid, tr, rows, d)[0].any()
    assert checked > 0 and (refused > 0 or not tight)


def _square_toolpath(square, segments=2):
    """The example's square as a toolpath of ``segments`` cuts (a link between them), its grid at CAM
    scale (4 mm rows, exact every 12 deg)."""
    from dataclasses import replace

    from stiffmill.core.path_product import PathProduct
    from stiffmill.core.planning import evaluate_grid
    from stiffmill.core.planning.rmp import RmpSpace, ValidityThresholds
    from stiffmill.core.toolpath import CuttingSegment, Toolpath

    e = square.task.product.edges
    pts = np.array([e[0].start] + [x.end for x in e])
    pieces, lift = [], np.array([0.0, 0.0, 0.0])
    for m in range(segments):  # the same square again, 1 mm higher, after a link
        p = pts + lift
        d = np.broadcast_to([0.0, 0.0, -1.0], p.shape)
        pieces.append(CuttingSegment(p, d, np.full(len(p), 0.005), np.arange(1, len(p) + 1) + 10 * m, f"op{m}"))
        lift = lift + [0.0, 0.0, 0.001]
    task = replace(square.task, product=PathProduct(Toolpath(tuple(pieces), "square.cl")))
    return evaluate_grid(RmpSpace(task, 2, ValidityThresholds()), 4.0, 1.0, exact_dalpha_step_deg=12.0)


@pytest.mark.parametrize("objective", ["mean", "contour", "depth"])
def test_the_sliding_window_pass_finds_the_tabulated_passs_path(square, objective, monkeypatch, straight_space,
                                                                 synthetic_grid):
    """Mean-type objectives: rows the row test clears take the least of value + 0.5 dk c over a window
    of columns instead of every transition tabulated; the same path and value, on a circle (the square as
    a toolpath, with a link) and on a range (-90..90 deg, inf beyond its ends; turns capped at 3 columns
    per row, as on a toolpath, so that the row test clears rows)."""
    from stiffmill.core.planning import dp
    from stiffmill.core.product import ProductModel

    monkeypatch.setattr(ProductModel, "max_turn_deg_per_k", 3.0, raising=False)
    space = straight_space(0.344, 400.0, (-90, 90))
    k = space.task.product.k_grid(1.0)
    a_deg = np.arange(-90.0, 90.5, 1.0)
    rng = np.random.default_rng(3)
    cost = 1.0 + ((a_deg[None, :] - 40 * np.sin(k / 60.0)[:, None]) / 30.0) ** 2 + 0.05 * rng.random((k.size, a_deg.size))
    cost[150:160, 60:120] = np.nan  # invalid states the window must not pass through
    ranged = synthetic_grid(space, 1.0, 1.0, cost)
    calls = []
    least = dp._Window.least
    monkeypatch.setattr(dp._Window, "least", lambda self: calls.append(1) or least(self))
    for g, obj in ((_square_toolpath(square), objective), (ranged, "mean")):
        calls.clear()
        window = plan_dp(g, obj)
        assert len(calls) > 0.5 * g.k.size  # most rows go through the window
        monkeypatch.setattr(dp.Transitions, "WINDOW", False)
        tabulated = plan_dp(g, obj)
        monkeypatch.setattr(dp.Transitions, "WINDOW", True)
        np.testing.assert_array_equal(window.columns, tabulated.columns)
        np.testing.assert_array_equal(window.rows, tabulated.rows)
        assert window.value == pytest.approx(tabulated.value, rel=1e-12)


@pytest.mark.parametrize("edge", [False, True])
def test_the_row_test_from_the_exact_columns_clears_only_rows_whose_every_transition_is_allowed(square, edge):
    """The row test read from the grid's exact columns (every 12 deg; the joints between them are their
    linear interpolation): it leaves at least the rows the test on every column leaves, and on each row it
    clears, every transition up to the bound passes the one-by-one joint test. ``edge``: no column change
    (bound 0) and each row's limits just below (every other row) or just above its largest joint change
    on any column, so that the test must tell them apart."""
    from stiffmill.core.planning.dp import BLOCK_ROWS, Transitions
    from stiffmill.core.planning.rmp import joint_difference

    g = _square_toolpath(square)
    assert g.q_exact is not None and g.exact_every == 12
    tr = Transitions(g, "mean", 1e-4)
    if edge:
        tr.bound = tr.w = 0
        q = np.asarray(g.q[:, :tr.na], dtype=np.float32)
        largest = np.nanmax(np.abs(joint_difference(q[:-1], q[1:])), axis=1)  # (nk - 1, 6)
        below = (np.arange(largest.shape[0]) % 2 == 0)[:, None]
        tr.limit = np.where(below, 0.999 * largest, largest + 2e-5).astype(np.float32)
    cleared = left = 0
    for r0 in range(0, g.k.size - 1, BLOCK_ROWS):
        r1 = min(r0 + BLOCK_ROWS, g.k.size - 1)
        shift, limit = tr.shift[r0:r1], tr.limit[r0:r1]
        planes = np.ascontiguousarray(tr.q[r0:r1 + 1, :tr.na].transpose(2, 0, 1), dtype=np.float32)
        every_column = set(tr._rows_to_test(planes[:, :-1], planes[:, 1:], limit, shift).tolist())
        exact = set(tr._rows_to_test_exact(r0, r1, limit, shift).tolist())
        assert every_column <= exact
        rows = np.array([r0 + r for r in range(r1 - r0) if r not in exact and not tr.link[r0 + r]])
        left += len(exact)
        if rows.size:
            cleared += rows.size
            for d in range(-tr.bound, tr.bound + 1):
                allowed, _ = _transitions_by_brute_force(g, tr, rows, d)
                both = np.isfinite(tr.cost[rows][:, (np.arange(tr.na) - d) % tr.na]) & np.isfinite(tr.cost[rows + 1])
                assert allowed[both].all(), d
    assert cleared > 0.3 * g.k.size and (left > 0.4 * g.k.size if edge else left < 0.1 * g.k.size)


@pytest.mark.parametrize("window", [True, False])
def test_a_gap_of_invalid_columns_does_not_end_the_transitions_sizes(monkeypatch, straight_space, synthetic_grid,
                                                                     window):
    """The last row valid only 3 columns beyond where the row before it is (a turn cap of 3 allows it):
    the tabulated pass used to stop its sizes at the first two without a valid transition and find no
    path; both passes cross the gap (found by a review)."""
    from stiffmill.core.planning import dp
    from stiffmill.core.product import ProductModel

    monkeypatch.setattr(ProductModel, "max_turn_deg_per_k", 3.0, raising=False)
    monkeypatch.setattr(dp.Transitions, "WINDOW", window)
    space = straight_space(0.257, 257.0, (-90, 90))
    k = space.task.product.k_grid(1.0)
    cost = 1.0 + 0.01 * np.random.default_rng(1).random((k.size, 181))
    cost[-1, :102] = np.nan
    cost[-2, 100:] = np.nan  # row nk-2 valid on columns <= 99, row nk-1 on >= 102
    r = plan_dp(synthetic_grid(space, 1.0, 1.0, cost), "mean")
    assert r.columns[-2] <= 99 and r.columns[-1] >= 102 and r.columns[-1] - r.columns[-2] <= 3
