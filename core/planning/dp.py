"""Globally optimal motion on the RMP grid by dynamic programming.

The path visits every k column of the grid once, moving from column i to i+1 by a change of
delta_alpha of a few grid steps; at a corner the change is centred on the jump -phi_m that keeps the tool's
heading (see :mod:`.rmp`). A transition is allowed when both states are valid and every joint makes its
change in the time the feed takes for that stretch (the motion rule of :mod:`.rmp`, evaluated joint by
joint over whole rows in single precision for speed); the configuration is the grid's. Among all such grid
paths from the start to the goal state (Eq. 15) the one of least objective is found exactly: mechanical work and mean deviation are sums over transitions; the maximum
deviation is a bottleneck (minimax), ties broken by the mean. With free ends (every objective but the
mechanical work) the start and goal are part of the optimum instead of Eq. (15)'s.

Transitions are tried for |delta_alpha change| = 0, 1, 2, ... grid steps until two successive sizes
admit no transition within a block of rows (joint motion grows with the change, so larger ones are not
feasible either), or the sound bound sum_j(v_j) dt / d_alpha is reached. The transitions are computed
block by block in a second thread, one block ahead of the forward pass: the arrays of a block stay in
the processor's cache, and the two run side by side on two cores.

Mean-type objectives need no table for most rows: their step 0.5 dk (c_i + c_i+1) is a term of each
state, so where the row test clears every transition up to the bound (most rows of a toolpath), row i+1
is 0.5 dk c_i+1 plus the least of value_i + 0.5 dk c_i over each column's window, a sliding-window
minimum of a few whole-row operations; the backtrack finds those rows' picks again, first slot of least
value as the table's argmin would (the NX program's DP at 4 mm rows: 0.78 s tabulated, 0.55 s so).
"""
from __future__ import annotations

import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from ..errors import PlanningError
from .grid import RmpGrid, describe_ranges, invalid_k_ranges, start_goal_columns
from .objectives import DEFAULT_EPSILON, MEAN_OBJECTIVES, check_objective
from .rmp import TURNABLE_JOINTS, joint_speed_limits, joint_within_limit

__all__ = ["DpResult", "Transitions", "plan_dp", "transition_shifts"]


@dataclass(frozen=True)
class DpResult:
    """The optimal grid path as (row, column) index pairs, k never decreasing, and its objective value.

    Each k row appears once, except at corners where a stop is allowed: there the path lists the columns
    the tool turns through (same row).
    """

    rows: np.ndarray
    columns: np.ndarray
    value: float
    objective: str
    seconds: float
    max_shift: int


def transition_shifts(grid: RmpGrid) -> np.ndarray:
    """(nk - 1,) column shift that keeps the tool's heading from row i to i+1 (non-zero at corners)."""
    theta = grid.space.heading_offset(grid.k)
    return -np.rint(np.diff(theta) / grid.dalpha_step).astype(int)


def plan_dp(grid: RmpGrid, objective: str = "mechanical-work", epsilon: float = DEFAULT_EPSILON,
            start: int | None = None, goal: int | None = None, free_ends: bool | None = None) -> DpResult:
    """The optimal grid path for ``objective`` (see :data:`~.objectives.OBJECTIVES`): the mechanical work,
    the maximum deviation, or the mean of the objective's state cost (:meth:`RmpGrid.state_cost_of`).

    ``start``/``goal`` are column indices; by default those of Eq. (15). With ``free_ends`` (the default
    for every objective but the paper's mechanical work) the path may start and end at any valid
    delta-alpha, and the optimum is over all of them: every constant heading of the grid is then one of
    the paths the DP compares.

    The steps: the allowed transitions between neighbouring rows and their costs, block by block of rows
    (:class:`Transitions`, computed in a second thread one block ahead of the forward pass), the forward
    pass over the rows with the turns at corner stops (:func:`_forward`), and the path read back from the
    goal (:func:`_backtrack`).
    """
    check_objective(objective)
    t0 = time.perf_counter()
    if free_ends is None:
        free_ends = objective != "mechanical-work" and start is None and goal is None
    s0, g0 = start_goal_columns(grid, objective)
    na = _columns(grid)
    start = (s0 if start is None else int(start)) % na
    goal = (g0 if goal is None else int(goal)) % na
    if grid.k.size < 2:
        raise PlanningError("no valid motion between any two neighbouring k rows of the grid: it has one row")
    transitions = Transitions(grid, objective, epsilon)
    cost = transitions.cost
    first = np.flatnonzero(np.isfinite(cost[0])) if free_ends else np.array([start])
    value, second, back = _forward(grid, objective, epsilon, cost, transitions, first)
    if free_ends and np.isfinite(value[-1]).any():
        last = value[-1] if objective != "max" else np.where(value[-1] <= value[-1].min() * (1 + 1e-12), second[-1], np.inf)
        goal = int(np.argmin(last))
    if not np.isfinite(value[-1, goal]):
        raise PlanningError(f"the goal state (k = {grid.k[-1]:g}, delta-alpha = {np.degrees(grid.dalpha[goal]):g} deg) "
                            "cannot be reached by a valid motion from the start")
    rows, cols = _backtrack(grid, back, goal)
    return DpResult(rows, cols, float(value[-1, goal]), objective, time.perf_counter() - t0, back.max_shift)


def _columns(grid: RmpGrid) -> int:
    """Distinct delta-alpha columns: a full turn is a circle, its last column is its first."""
    return grid.dalpha.size - 1 if grid.circular else grid.dalpha.size


# rows per block of transitions: the block's (rows, columns) arrays stay in the processor's cache
BLOCK_ROWS = 256


class Transitions:
    """The allowed transitions between neighbouring rows and their step costs, for a block of rows at a time.

    Transitions into (row i+1, column j) come from column j - shift_i - d of row i, for d = 0, +1, -1,
    +2, ... until the joints refuse every transition of two successive sizes |d| in the block (joint
    motion grows with the change, so larger ones are not feasible either; invalid states do not end the
    sizes: a gap of them may be crossed), or the sound bound sum_j(v_j) dt / d_alpha (on a toolpath
    also its turn cap). A transition is allowed where both states are valid and every joint satisfies the
    motion rule of :mod:`.rmp` (:func:`~.rmp.joint_within_limit`), in single precision (0.5 urad of
    rounding against steps of ~0.02 rad).

    Most rows need no joint test transition by transition: where a row's largest joint change to the next
    row plus ``bound`` times its largest change between neighbouring columns is within the joint's limit,
    every transition of the row is (the triangle inequality, with a margin for the rounding). Only the
    other rows -- near singularities, at corners, next to unreachable states -- are tested one by one.
    On a grid evaluated exactly every few columns (:attr:`RmpGrid.q_exact`) the row test reads the
    exact columns only (:meth:`_rows_to_test_exact`), and with the sliding window the blocks are then
    cheap enough to make in the forward pass's thread.
    """

    # rounding margin of the row test above (rad): float32 differences of values up to ~2 pi
    ROW_TEST_MARGIN_RAD = 1e-5

    #: mean-type objectives: rows the row test clears go to the forward pass's sliding-window minimum
    #: (their transitions are not tabulated); False tabulates every row (for tests comparing the two)
    WINDOW = True

    def __init__(self, grid: RmpGrid, objective: str, epsilon: float):
        space = grid.space
        self.objective, self.epsilon = objective, epsilon
        # a mean-type step 0.5 dk (c_from + c_to) splits into a term of each state: a sliding-window minimum
        self.window = self.WINDOW and objective in MEAN_OBJECTIVES
        self.light = self.window and grid.q_exact is not None  # blocks cheap enough to make in the pass
        self.circular = grid.circular
        self.na = na = _columns(grid)
        self.cost = np.where(grid.valid, grid.state_cost_of(objective), np.inf)[:, :na]
        self.q = grid.q
        self.q_exact, self.exact_every = grid.q_exact, grid.exact_every
        self.shift = transition_shifts(grid)
        self.dk = dk = np.diff(grid.k)
        dt = dk * space.seconds_per_k(grid.k[1:])
        self.dtheta_deg = np.diff(np.degrees(space.heading_offset(grid.k)))
        self.step_deg = float(np.degrees(grid.dalpha_step))
        v = joint_speed_limits(space.task, space.thresholds)
        links = space.link_rows(grid.k)  # rows across a link between toolpath segments: _link_relax plans them
        self.link = np.zeros(dk.size, dtype=bool)
        self.link[links] = True
        dt_cut = dt[~self.link]
        bound = int(min(na - 1, np.ceil(np.sum(v) * (dt_cut.max() if dt_cut.size else 0.0) / grid.dalpha_step)))
        cap = space.task.product.max_turn_deg_per_k  # a toolpath's planning bound on turns within a cut
        if cap is not None:
            dk_cut = dk[~self.link]
            bound = min(bound, int(np.ceil(cap * (dk_cut.max() if dk_cut.size else 0.0) / self.step_deg - 1e-9)))
        self.bound = bound
        self.w = max(bound, 1)  # the widest column change tried: the padding each side needs
        self.limit = (v[None, :] * dt[:, None]).astype(np.float32)  # (nk-1, 6) largest joint change per row

    def _padded(self, a: np.ndarray, fill: float) -> np.ndarray:
        """``a`` with ``w`` columns on both sides -- its own far columns (circular) or ``fill`` --, for
        shifting the rows by slicing."""
        w, na = self.w, self.na
        if self.circular:
            return np.concatenate([a[:, na - w:], a, a[:, :w]], axis=1)
        side = np.full((a.shape[0], w), fill, dtype=a.dtype)
        return np.concatenate([side, a, side], axis=1)

    def _source(self, padded: np.ndarray, a: np.ndarray, d: int, shift: np.ndarray, corners: np.ndarray,
                fill: float) -> np.ndarray:
        """a[i, j - shift_i - d] (wrapped, or ``fill`` outside), with ``padded`` from :meth:`_padded`: a
        slice, copied and fixed up at the corner rows (their shifts are larger than the padding)."""
        na, w = self.na, self.w
        out = padded[:, w - d:w - d + na]
        if corners.size:
            out = out.copy()
            for r in corners:
                e = int(shift[r]) + d
                if self.circular:
                    out[r] = np.roll(a[r], e)
                else:
                    out[r] = fill
                    if -na < e < na:
                        out[r, max(e, 0):na + min(e, 0)] = a[r, max(-e, 0):na - max(e, 0)]
        return out

    def _rows_to_test_exact(self, r0: int, r1: int, limit: np.ndarray, shift: np.ndarray) -> np.ndarray:
        """:meth:`_rows_to_test` of rows r0 .. r1-1 from the grid's exact columns, of which the columns
        between are the linear interpolation: a joint's change between neighbouring columns is its change
        over an exact interval / ``every``, and its change from row to row, linear along an interval, is
        at most the larger of its values at the interval's ends (the far one continued from the near one,
        so that a joint turning whole turns keeps the short way; wrapping only shortens it). Sound up to
        the float32 rounding of the columns between (0.5 urad a value), in the margin."""
        assert self.q_exact is not None
        qe = self.q_exact[r0:r1 + 1]  # (rows + 1, n_exact, 6)
        src, to = qe[:-1], qe[1:]
        turn = TURNABLE_JOINTS

        def short(d):
            d[..., turn] -= (2 * np.pi) * np.rint(d[..., turn] / (2 * np.pi))
            return d

        at_columns = short(to - src)  # (rows, n_exact, 6)
        step_src = short(np.diff(src, axis=1))  # (rows, n_exact - 1, 6) over each exact interval
        far = at_columns[:, :-1] + (short(np.diff(to, axis=1)) - step_src)
        with np.errstate(invalid="ignore"):
            along = np.maximum(np.max(np.abs(at_columns), axis=1), np.max(np.abs(far), axis=1))  # (rows, 6)
            across = np.max(np.abs(step_src), axis=1) / self.exact_every
            margin = self.ROW_TEST_MARGIN_RAD + self.bound * 1e-6  # the columns between rounded to float32
            ok = along + self.bound * across <= limit - margin
        return np.flatnonzero(~ok.all(axis=1) | (shift != 0))

    def _rows_to_test(self, q_src: np.ndarray, q_to: np.ndarray, limit: np.ndarray, shift: np.ndarray) -> np.ndarray:
        """Indices of the block's rows whose joint motions the row test (class docstring) cannot clear.
        ``q_src``, ``q_to``: (6, rows, na) joint planes of the rows and of their next rows."""
        two_pi = np.float32(2 * np.pi)

        def largest(d):  # (6, rows): per joint and row the largest change, the short way round; nan propagates
            turn = d[TURNABLE_JOINTS]
            d[TURNABLE_JOINTS] = turn - two_pi * np.rint(turn / two_pi)
            return np.max(np.abs(d), axis=2)

        along = largest(q_to - q_src)
        across = largest(np.roll(q_src, -1, axis=2) - q_src if self.circular else np.diff(q_src, axis=2))
        with np.errstate(invalid="ignore"):
            ok = along + self.bound * across <= limit.T - self.ROW_TEST_MARGIN_RAD
        return np.flatnonzero(~ok.all(axis=0) | (shift != 0))

    def block(self, r0: int, r1: int) -> tuple[np.ndarray, np.ndarray]:
        """The transitions from rows r0 .. r1-1 to their next rows: ``offsets`` (D,) -- the column changes
        d in slot order 0, +1, -1, +2, -2, ... -- and ``steps`` (D, r1 - r0, na), inf where not allowed."""
        offsets, steps, _ = self._block(r0, r1, False)
        return offsets, steps

    def block_for_forward(self, r0: int, r1: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`block` as the forward pass needs it: ``(offsets, steps, slot)`` with ``steps`` (D, T, na)
        of the rows tabulated and ``slot`` (r1 - r0,) each row's index into it, -1 for a row left to the
        sliding-window minimum (with :attr:`window`: every transition up to :attr:`bound` columns is
        allowed by the row test, so only the states' validity counts)."""
        return self._block(r0, r1, self.window)

    def _block(self, r0: int, r1: int, window: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        na = self.na
        shift, limit = self.shift[r0:r1], self.limit[r0:r1]
        if window and self.q_exact is not None:  # the row test from the exact columns, planes of the rest only
            test = self._rows_to_test_exact(r0, r1, limit, shift)
            planes = None
        else:
            planes = np.ascontiguousarray(self.q[r0:r1 + 1, :na].transpose(2, 0, 1), dtype=np.float32)  # (6, rows + 1, na)
            test = self._rows_to_test(planes[:, :-1], planes[:, 1:], limit, shift)
        slot = np.arange(r1 - r0)
        if window:  # only the tested rows (and any without feed) are tabulated
            test = np.union1d(test, np.flatnonzero(self.dk[r0:r1] == 0))
            slot = np.full(r1 - r0, -1)
            slot[test] = np.arange(test.size)
            sel = r0 + test
            c_to, c_src = self.cost[sel + 1], self.cost[sel]
            shift, limit, dk, dtheta = shift[test], limit[test], self.dk[sel], self.dtheta_deg[sel]
            if planes is None:
                q_src, q_to = (np.ascontiguousarray(self.q[rows, :na].transpose(2, 0, 1), dtype=np.float32)
                               for rows in (sel, sel + 1))
            else:
                q_src, q_to = planes[:, test], planes[:, test + 1]
            test = np.arange(test.size)
        else:
            assert planes is not None  # made above: the exact row test is for the window only
            c_to, c_src = self.cost[r0 + 1:r1 + 1], self.cost[r0:r1]
            dk, dtheta = self.dk[r0:r1], self.dtheta_deg[r0:r1]
            q_src, q_to = planes[:, :-1], planes[:, 1:]
        # rows the row test cleared allow every size up to the bound (left to the window, or tabulated)
        cleared = bool((slot < 0).any()) if window else test.size < r1 - r0
        offsets, steps = self._tabulated(c_to, c_src, shift, limit, dk, dtheta, q_src, q_to, test, keep_all=cleared)
        return offsets, steps, slot

    def _tabulated(self, c_to, c_src, shift, limit, dk, dtheta, q_src, q_to, test, keep_all: bool):
        """(offsets, steps) of the rows given (their costs, shifts, limits, dk, corner turns and joint
        planes; ``test`` the ones tested transition by transition). ``keep_all``: every size up to the
        bound is kept (rows the row test cleared use them all)."""
        na, objective = self.na, self.objective
        n_rows = c_to.shape[0]
        c_pad = self._padded(c_src, np.inf)
        corners = np.flatnonzero(shift != 0)
        if test.size:  # the rows tested transition by transition, joint by joint
            t_shift = shift[test]
            t_corners = np.flatnonzero(t_shift != 0)
            t_src = list(q_src[:, test])
            t_to = list(q_to[:, test])
            t_pad = [self._padded(a, np.nan) for a in t_src]
            t_limit = limit[test]

        steps = np.empty((2 * self.bound + 1, n_rows, na))
        used, empty_run, size = 0, 0, 0
        # the sizes stop where the joints refuse every transition of the block, not where its states are
        # invalid (a gap of invalid columns would end them too early)
        if keep_all:
            used = 2 * self.bound + 1
        while n_rows and size <= self.bound and empty_run < 2:
            any_ok = False
            for d in ((0,) if size == 0 else (size, -size)):
                target = steps[2 * size - (d > 0)]
                src = self._source(c_pad, c_src, d, shift, corners, np.inf)
                with np.errstate(invalid="ignore"):
                    if objective == "mechanical-work":
                        rise = c_to - src  # nan where both are invalid
                        # heading change: the column change plus the corner turn (they cancel when d = 0)
                        dpsi = (shift + d) * self.step_deg + dtheta
                        np.add(np.maximum(rise, 0.0), self.epsilon * np.hypot(dk, dpsi)[:, None], out=target)
                        target[~np.isfinite(rise)] = np.inf
                    else:  # mean-type: trapezoid of the cost over k (also the tie-break of max); inf if invalid
                        np.add(c_to, src, out=target)
                        target *= 0.5 * dk[:, None]
                if test.size:
                    ok = np.ones((test.size, na), dtype=bool)
                    for jn in range(6):
                        moved = t_to[jn] - self._source(t_pad[jn], t_src[jn], d, t_shift, t_corners, np.nan)
                        ok &= joint_within_limit(moved, jn, t_limit[:, jn, None])
                    rows = target[test]
                    rows[~ok] = np.inf
                    target[test] = rows
                    any_ok |= bool(ok.any())  # a joint motion allowed (nan: an unreachable state, not)
            if any_ok or keep_all:
                empty_run, used = 0, max(used, 2 * size + 1)
            else:
                empty_run += 1
            size += 1
        used = max(used, 1)  # d = 0 at least: a block without any allowed transition is all inf
        if n_rows == 0:
            steps[:used] = np.inf
        offsets = np.array([0] + [d for sz in range(1, (used + 1) // 2) for d in (sz, -sz)])
        return offsets, steps[:used]


@dataclass
class _BackPointers:
    """Where each state of the forward pass was reached from: the slot of its transition (``pick``, into
    the offsets of its block), or for the rows after a link the source column itself."""

    pick: np.ndarray  # (nk, na) int16; -1 on rows of the sliding-window minimum
    block_offsets: list  # per block: its offsets (D,)
    linked: dict  # row i+1 after a link -> (na,) source columns (-1: unreachable)
    shift: np.ndarray
    turns: dict
    # for the rows of the sliding-window minimum: the values, costs and dk the pick is found again from
    value: np.ndarray
    cost: np.ndarray
    dk: np.ndarray
    max_shift: int = 0

    def source(self, i: int, j: int, na: int, circular: bool) -> int:
        """The column of row i-1 that state (i, j) was reached from."""
        if i in self.linked:
            return int(self.linked[i][j])
        offsets = self.block_offsets[(i - 1) // BLOCK_ROWS]
        pick = int(self.pick[i, j])
        if pick < 0:  # the first slot of least value, as the forward pass's argmin would have picked
            h, cost, value = 0.5 * float(self.dk[i - 1]), self.cost[i - 1], self.value[i - 1]
            best, pick = np.inf, 0
            for slot, d in enumerate(offsets.tolist()):  # a few scalars: plain Python beats numpy's calls
                c = j - d
                if not 0 <= c < na:
                    if not circular:
                        continue
                    c %= na
                u = float(cost[c]) * h + float(value[c])  # as _Window's input: the same rounding
                if u < best:
                    best, pick = u, slot
        src = j - int(self.shift[i - 1]) - int(offsets[pick])
        return src % na if circular else min(max(src, 0), na - 1)


class _Here:
    """A pool of no threads: ``submit`` runs the work at once (for :func:`_forward`)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def submit(self, fn, *args):
        done: Future = Future()
        done.set_result(fn(*args))
        return done


class _Window:
    """The least of u over the columns j - b .. j + b for every column j (wrapped round on a circle, inf
    beyond the ends otherwise): a few whole-row minimums of shifted views (window sizes doubling)."""

    def __init__(self, na: int, b: int, circular: bool):
        self.na, self.b, self.circular = na, b, circular
        self.buf = np.full(na + 2 * b, np.inf)
        self.row = self.buf[b:b + na]  # the caller writes u here

    def least(self) -> np.ndarray:
        """(na,) the least of :attr:`row` over each column's window."""
        na, b, buf = self.na, self.b, self.buf
        u = self.row
        if self.circular and b:
            buf[:b] = u[na - b:]
            buf[b + na:] = u[:b]
        m, w, size = buf, 1, 2 * b + 1
        while 2 * w <= size:  # m[j] = least of buf[j : j + 2w]
            m = np.minimum(m[:-w], m[w:])
            w *= 2
        if w < size:  # two overlapping windows of w cover the 2 b + 1
            m = np.minimum(m[:m.size - (size - w)], m[size - w:])
        return m


def _forward(grid: RmpGrid, objective: str, epsilon: float, cost: np.ndarray, transitions: Transitions,
             first: np.ndarray):
    """The forward pass: the best value of every state, row by row from the start columns ``first``.

    Returns (value, second, back): the objective's value per state (and the tie-break of "max"), and the
    :class:`_BackPointers` with the turns in place at the corner stops.
    """
    space = grid.space
    nk = grid.k.size
    na = _columns(grid)
    circular = grid.circular
    shift = transitions.shift
    ar = np.arange(na)
    value = np.full((nk, na), np.inf)
    second = np.full((nk, na), np.inf) if objective == "max" else value[:0]
    back = _BackPointers(np.zeros((nk, na), dtype=np.int16), [], {}, shift, {}, value, cost, transitions.dk)
    window = _Window(na, transitions.bound, circular)
    u = window.row
    if objective == "max":
        value[0, first] = cost[0, first]
        second[0, first] = 0.0
    else:
        value[0, first] = 0.0
    edge_of_row = space.task.product.edge_index(grid.k)
    corner_rows = set(np.flatnonzero(edge_of_row[1:] != edge_of_row[:-1]).tolist()) \
        if space.thresholds.corner_stops and space.task.product.stops_at_corners else set()
    link_rows = set(np.flatnonzero(transitions.link).tolist())
    prod = space.task.product

    def check_reached(i0: int, i1: int) -> None:
        """Raise for the first row in i0 .. i1 that no valid motion reaches."""
        alive = np.isfinite(value[i0:i1 + 1]).any(axis=1)
        if alive.all():
            return
        i = i0 + int(np.argmin(alive))
        if i - 1 in link_rows:
            raise PlanningError(f"no valid state at the start of the next segment, {prod.where(grid.k[i])}"
                                f", to link to from {prod.where(grid.k[i - 1])}", invalid_k_ranges(grid))
        ranges = describe_ranges(grid)
        raise PlanningError(f"no valid motion reaches {prod.where(grid.k[i])} (last reachable: "
                            f"{prod.where(grid.k[i - 1])})"
                            + (f"; k ranges with no valid state: {ranges}" if ranges else
                               ": the joint speeds needed exceed the robot's limits there"), invalid_k_ranges(grid))

    starts = list(range(0, nk - 1, BLOCK_ROWS))
    # the next block's transitions beside this block's pass; where they are cheap (the window's rows and
    # the row test from the exact columns), here: the forward pass's small operations hold the GIL, and a
    # thread beside it would wait for it
    with ThreadPoolExecutor(max_workers=1) if not transitions.light else _Here() as pool:
        block = transitions.block_for_forward
        ahead = [pool.submit(block, r0, min(r0 + BLOCK_ROWS, nk - 1)) for r0 in starts[:2]]
        for b, r0 in enumerate(starts):
            r1 = min(r0 + BLOCK_ROWS, nk - 1)
            offsets, steps, slot = ahead.pop(0).result()
            if b + 2 < len(starts):
                ahead.append(pool.submit(block, starts[b + 2], min(starts[b + 2] + BLOCK_ROWS, nk - 1)))
            back.block_offsets.append(offsets)
            back.max_shift = max(back.max_shift, int(np.max(np.abs(offsets))))
            src_cache: dict[int, np.ndarray] = {}
            for i in range(r0, r1):
                if i in link_rows:
                    check_reached(r0, i)
                    value[i + 1], sec, back.linked[i + 1] = _link_relax(grid, i, value[i], second[i] if objective == "max"
                                                                        else value[i], cost, objective, epsilon)
                    if objective == "max":
                        second[i + 1] = sec
                    continue
                if i in corner_rows:
                    # a stop at the corner: the tool may turn about its axis in place, through valid states
                    sec_row = second[i] if objective == "max" else None
                    new_v, new_s, src, direction = _turn_in_place(value[i], sec_row, cost[i], objective, epsilon,
                                                                  transitions.step_deg, circular)
                    value[i] = new_v
                    if objective == "max":
                        second[i] = new_s
                    back.turns[i] = (src, direction)
                t = int(slot[i - r0])
                if t < 0:  # every transition up to the bound allowed: u = value + 0.5 dk c, least in the window
                    h = 0.5 * transitions.dk[i]
                    np.multiply(cost[i], h, out=u)
                    u += value[i]
                    np.multiply(cost[i + 1], h, out=value[i + 1])
                    value[i + 1] += window.least()
                    back.pick[i + 1] = -1
                    continue
                s = src_cache.get(int(shift[i]))
                if s is None:
                    s = ar[None, :] - shift[i] - offsets[:, None]
                    s = s % na if circular else np.clip(s, 0, na - 1)
                    src_cache[int(shift[i])] = s
                st = steps[:, t]
                if objective == "max":
                    prim = np.where(np.isfinite(st), np.maximum(value[i][s], cost[i + 1][None, :]), np.inf)
                    best = prim.min(axis=0)
                    sec = np.where(prim <= best * (1 + 1e-12), second[i][s] + st, np.inf)
                    pick = np.argmin(sec, axis=0)
                    value[i + 1] = prim[pick, ar]
                    second[i + 1] = sec[pick, ar]
                else:
                    cand = value[i][s]
                    cand += st
                    pick = cand.argmin(axis=0)
                    value[i + 1] = cand[pick, ar]
                back.pick[i + 1] = pick
            check_reached(r0 + 1, r1)
    return value, second, back


def _link_relax(grid: RmpGrid, i: int, value: np.ndarray, second: np.ndarray, cost: np.ndarray, objective: str,
                epsilon: float):
    """Row i+1 from row i across a link between two toolpath segments: the tool is off the part, so any
    column may follow any other where both states are valid -- in the one configuration of the grid. The
    link lasts its programmed moves at the rapid speed, or longer where the joints need longer to
    re-orient the spindle (a robot slows a linking move down to its joint speeds; the evaluated path
    reports it). Returns (value, second, back) of row i+1."""
    na = _columns(grid)
    dk = float(grid.k[i + 1] - grid.k[i])
    c0, c1 = cost[i][:, None], cost[i + 1][None, :]
    ok = np.isfinite(c0) & np.isfinite(c1) & np.isfinite(value)[:, None]
    with np.errstate(invalid="ignore"):
        if objective == "mechanical-work":
            dpsi = np.degrees(grid.dalpha[None, :na] - grid.dalpha[:na, None])
            if grid.circular:  # the heading change the short way round, as the evaluation counts it
                dpsi = (dpsi + 180.0) % 360.0 - 180.0
            step = np.maximum(c1 - c0, 0.0) + epsilon * np.hypot(dk, dpsi)
        else:
            step = 0.5 * (c0 + c1) * dk
        if objective == "max":
            prim = np.where(ok, np.maximum(value[:, None], c1), np.inf)
            best = prim.min(axis=0)
            sec = np.where(ok & (prim <= best * (1 + 1e-12)), second[:, None] + step, np.inf)
            src = np.argmin(sec, axis=0)
            ar = np.arange(na)
            return prim[src, ar], sec[src, ar], np.where(np.isfinite(best), src, -1)
        cand = np.where(ok, value[:, None] + step, np.inf)
    src = np.argmin(cand, axis=0)
    v = cand[src, np.arange(na)]
    return v, np.full(na, np.inf), np.where(np.isfinite(v), src, -1)


def _backtrack(grid: RmpGrid, back: _BackPointers, goal: int) -> tuple[np.ndarray, np.ndarray]:
    """(rows, columns) of the path ending at ``goal``, with the columns of each turn at a corner stop."""
    nk = grid.k.size
    na = _columns(grid)
    circular = grid.circular
    turns = back.turns
    cols = np.empty(nk, dtype=np.int64)
    cols[-1] = goal
    for i in range(nk - 1, 0, -1):
        arrived = int(turns[i][0][cols[i]]) if i in turns else int(cols[i])  # before the turn at a corner
        cols[i - 1] = back.source(i, arrived, na, circular)
    rows_out, cols_out = [], []
    for i in range(nk):
        if i in turns:
            src, direction = turns[i]
            j_end = int(cols[i])
            j = int(src[j_end])
            rows_out.append(i)
            cols_out.append(j)
            while j != j_end:
                j = (j + int(direction[j_end])) % na if circular else j + int(direction[j_end])
                rows_out.append(i)
                cols_out.append(j)
        else:
            rows_out.append(i)
            cols_out.append(int(cols[i]))
    return np.array(rows_out), np.array(cols_out)


def _turn_in_place(value, second, cost, objective, epsilon, step_deg, circular):
    """Best value of each column of a corner row after an optional turn about the tool axis at a stop.

    A turn runs monotonically one way through neighbouring valid columns (a detour never pays). Returns
    the new values (and tie-break values for "max"), the column each turn starts from and its direction.
    """
    na = value.size
    tiny = 1e-9 * step_deg  # prefers the shorter turn where the objective does not care

    def sweep(order, d):
        v = value.copy()
        s2 = second.copy() if second is not None else None
        src = np.arange(na)
        for prev, cur in order:
            if not (np.isfinite(v[prev]) and np.isfinite(cost[cur])):
                continue
            if objective == "mechanical-work":
                cand = v[prev] + max(cost[cur] - cost[prev], 0.0) + epsilon * step_deg
                better = cand < v[cur]
            elif objective in MEAN_OBJECTIVES:
                cand = v[prev] + tiny
                better = cand < v[cur]
            else:
                cand = max(v[prev], cost[cur])
                cand2 = s2[prev] + tiny
                better = cand < v[cur] or (cand == v[cur] and cand2 < s2[cur])
            if better:
                v[cur] = cand
                if s2 is not None:
                    s2[cur] = cand2
                src[cur] = src[prev]
        return v, s2, src, d

    laps = 2 if circular else 1
    right = [((j - 1) % na, j % na) for j in range(1, na * laps)] if circular else [(j - 1, j) for j in range(1, na)]
    left = [((j + 1) % na, j % na) for j in range(na * laps - 2, -1, -1)] if circular else [(j + 1, j) for j in range(na - 2, -1, -1)]
    v0, s0 = value.copy(), (second.copy() if second is not None else None)
    src0, dir0 = np.arange(na), np.zeros(na, dtype=np.int64)
    for v, s2, src, d in (sweep(right, 1), sweep(left, -1)):
        if objective == "max":
            better = (v < v0) | ((v == v0) & (s2 < s0))
        else:
            better = v < v0
        better &= src != np.arange(na)
        v0 = np.where(better, v, v0)
        if s0 is not None:
            s0 = np.where(better, s2, s0)
        src0 = np.where(better, src, src0)
        dir0 = np.where(better, d, dir0)
    return v0, s0, src0, dir0
