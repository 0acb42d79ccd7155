"""The RMP space sampled on a regular (k, delta_alpha) grid: state costs, joint values and validity."""
from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from .._checks import finite_scalar
from ..cost import StateStatus, state_cost
from ..errors import InputError, PlanningError
from .objectives import STATE_COST_OF, check_objective
from .rmp import TURNABLE_JOINTS, RmpSpace, Validity, state_validity

__all__ = ["RmpGrid", "evaluate_grid", "invalid_k_ranges", "start_goal_columns"]


@dataclass(frozen=True)
class RmpGrid:
    """State costs over the grid (nk, na). ``cost_mm`` is nan where ``validity != VALID``.

    Attributes
    ----------
    k : (nk,) float;  dalpha : (na,) float, rad
    cost_mm : (nk, na) float -- state cost |dx| in mm (the planners' unit)
    q : (nk, na, 6) float -- joint values (rad), nan where unreachable
    validity : (nk, na) int8 -- :class:`~stiffmill.core.planning.rmp.Validity`
    seconds : float -- time taken to evaluate the grid
    deviation_product_mm : (nk, na, 3) float or None -- dx in the product frame (feed, contour, depth);
        on a refined grid None, and :meth:`deviation_product` refines it on first use
    process_mm : (nk, na) float or None -- |dx| of the process part alone (only when asked for)
    """

    space: RmpSpace
    k: np.ndarray
    dalpha: np.ndarray
    cost_mm: np.ndarray
    q: np.ndarray
    validity: np.ndarray
    seconds: float
    deviation_product_mm: np.ndarray | None = None
    process_mm: np.ndarray | None = None
    # on a grid evaluated exactly only on some columns: the deviation in the product frame refined onto
    # every column when first asked for (:meth:`deviation_product`) -- most objectives never need it
    refine_deviation_product: Callable[[], np.ndarray] | None = field(default=None, repr=False, compare=False)
    # and the joint values of the exact columns (nk, n_exact, 6), every ``exact_every``-th column of q: the
    # DP's row test reads them (q between them is their linear interpolation)
    q_exact: np.ndarray | None = field(default=None, repr=False, compare=False)
    exact_every: int = 1

    def deviation_product(self) -> np.ndarray | None:
        """(nk, na, 3) dx in the product frame (feed, contour, depth) in mm, nan where invalid; None if not
        evaluated."""
        if self.deviation_product_mm is not None or self.refine_deviation_product is None:
            return self.deviation_product_mm
        refined = self.__dict__.get("_deviation_product_refined")
        if refined is None:
            refined = self.refine_deviation_product()
            object.__setattr__(self, "_deviation_product_refined", refined)  # a cache: the grid stays as it was
        return refined

    @property
    def valid(self) -> np.ndarray:
        return self.validity == Validity.VALID

    def state_cost_of(self, objective: str) -> np.ndarray:
        """(nk, na) the state cost an objective works on (mm; nan where invalid), see ``STATE_COST_OF``."""
        kind = STATE_COST_OF[check_objective(objective)]
        if kind == "total":
            return self.cost_mm
        if kind == "process":
            if self.process_mm is None:
                raise InputError("objective", objective, "needs a grid evaluated with the deviation parts "
                                                         "(evaluate_grid(..., parts=True))")
            return self.process_mm
        dev = self.deviation_product()
        if dev is None:
            raise InputError("objective", objective, "needs the deviation in the product frame on the grid")
        return np.abs(dev[..., 1 if kind == "contour" else 2])

    @property
    def circular(self) -> bool:
        """True when delta-alpha spans a full turn, so that its first and last columns are one state."""
        return abs(self.dalpha[-1] - self.dalpha[0] - 2 * np.pi) < 1e-9

    @property
    def dalpha_step(self) -> float:
        return float(self.dalpha[1] - self.dalpha[0]) if self.dalpha.size > 1 else 0.0


def evaluate_grid(space: RmpSpace, k_step: float = 1.0, dalpha_step_deg: float = 1.0,
                  workers: int | None = None, parts: bool = False,
                  exact_dalpha_step_deg: float | None = None) -> RmpGrid:
    """Evaluate state costs and validity on the grid of the RMP bounds (Eq. 14) with the given steps.

    ``parts`` also evaluates the process part of the deviation (for the ``process`` objective).
    ``exact_dalpha_step_deg`` (a whole multiple of the grid step, dividing the range): the state cost is
    evaluated exactly on those columns only and interpolated between them -- cubic (Catmull-Rom) for the
    costs, linear for the joint values; a column between two exact ones is valid where both are. The
    state cost is smooth in delta-alpha (0.03 % of it at most from 6 deg on the seed's square), and
    every planned path is evaluated exactly; None evaluates every column exactly.
    """
    import time

    finite_scalar("dalpha_step_deg", dalpha_step_deg, positive=True)
    task = space.task
    k = task.product.k_grid(k_step)
    lo, hi = space.bounds[1]
    count = (hi - lo) / np.radians(dalpha_step_deg)
    if abs(count - round(count)) > 1e-6 or round(count) < 1:
        raise InputError("dalpha_step_deg", dalpha_step_deg,
                         f"does not divide the delta-alpha range [{np.degrees(lo):.9g}, {np.degrees(hi):.9g}] deg into whole steps")
    na = int(round(count)) + 1
    a = np.linspace(lo, hi, na)
    every = 1
    if exact_dalpha_step_deg is not None:
        ratio = finite_scalar("exact_dalpha_step_deg", exact_dalpha_step_deg, positive=True) / dalpha_step_deg
        every = int(round(ratio))
        if abs(ratio - every) > 1e-6 or (na - 1) % max(every, 1):
            raise InputError("exact_dalpha_step_deg", exact_dalpha_step_deg,
                             f"must be a whole multiple of dalpha_step_deg = {dalpha_step_deg:g} that divides the range")
    t0 = time.perf_counter()
    cols = a[::every]
    kk, aa = np.meshgrid(k, cols, indexing="ij")
    s = state_cost(task, kk, aa, space.configuration, workers, parts=parts)
    shape = kk.shape
    validity = state_validity(task, s.q, s.status != StateStatus.UNREACHABLE, space.thresholds).reshape(shape)
    ok = validity == Validity.VALID
    cost = np.where(ok, s.cost_m.reshape(shape) * 1e3, np.nan)
    dev_product = np.where(ok[..., None], s.deviation_product_m.reshape(shape + (3,)) * 1e3, np.nan)
    q = s.q.reshape(shape + (6,))
    process = None
    if s.parts is not None:
        process = np.where(ok, np.linalg.norm(s.parts.process_m, axis=-1).reshape(shape) * 1e3, np.nan)
    refine_later = None
    dev_fine: np.ndarray | None = dev_product
    q_exact = None
    if every > 1:
        circular = abs(hi - lo - 2 * np.pi) < 1e-9
        q_exact = q
        cost, q, validity, process, cubic = _refine(every, circular, cost, q, validity, process)
        refine_later, dev_fine = partial(cubic, dev_product), None  # most objectives never need it
    return RmpGrid(space, k, a, cost, q, validity, time.perf_counter() - t0, dev_fine, process, refine_later,
                   q_exact, every)


def _neighbours(v: np.ndarray, circular: bool):
    """(p0, p1, p2, p3) for the intervals b = 0 .. n-2 of the exact columns of v: columns b-1, b, b+1, b+2
    (wrapped or clamped)."""
    p1, p2 = v[:, :-1], v[:, 1:]
    if circular:  # the last exact column is the first
        body = v[:, :-1]
        p0 = np.concatenate([body[:, -1:], body[:, :-1]], axis=1)
        p3 = np.concatenate([v[:, 2:], v[:, 1:2]], axis=1)
    else:
        p0 = np.concatenate([v[:, :1], v[:, :-2]], axis=1)
        p3 = np.concatenate([v[:, 2:], v[:, -1:]], axis=1)
    return p0, p1, p2, p3


def _cubic(v: np.ndarray, every: int, circular: bool, out: np.ndarray) -> None:
    """The exact columns v (rows, n, ...) onto every column of ``out`` (rows, (n - 1) * every + 1, ...):
    Catmull-Rom where the four neighbours are finite, linear where only the two are."""
    p0, p1, p2, p3 = _neighbours(v, circular)
    out[:, 0:-1:every] = p1  # the exact columns themselves (0 * nan of an invalid neighbour is nan)
    for r in range(1, every):
        u = r / every
        w0, w1, w2, w3 = (-u + 2 * u * u - u ** 3) / 2, (2 - 5 * u * u + 3 * u ** 3) / 2, \
            (u + 4 * u * u - 3 * u ** 3) / 2, (-u * u + u ** 3) / 2
        c = w0 * p0 + w1 * p1 + w2 * p2 + w3 * p3
        bad = ~np.isfinite(c)
        if bad.any():
            c[bad] = (p1 + u * (p2 - p1))[bad]
        out[:, r:-1:every] = c
    out[:, -1] = v[:, -1]


def _linear_angles(v: np.ndarray, every: int, out: np.ndarray) -> None:
    """Joint values v (rows, n, 6) linearly onto every column of ``out`` (float32), the joints that turn
    whole turns the short way round (values may leave (-pi, pi]): the motion checks of the DP use them so
    (0.5 urad of rounding against steps of ~0.02 rad)."""
    p1, p2 = v[:, :-1], v[:, 1:]
    d = p2 - p1
    turn = TURNABLE_JOINTS
    d[..., turn] -= (2 * np.pi) * np.rint(d[..., turn] / (2 * np.pi))
    out[:, 0:-1:every] = p1
    for r in range(1, every):
        out[:, r:-1:every] = p1 + (r / every) * d
    out[:, -1] = v[:, -1]


def _by_rows(fill, v: np.ndarray, out: np.ndarray, workers: int = 2) -> np.ndarray:
    """``fill(v[rows], out[rows])`` over bands of rows in ``workers`` threads (numpy releases the GIL on
    whole-array arithmetic); returns ``out``."""
    if out.size < 1_000_000:  # a small grid (the configuration's screening): threads cost more than they give
        workers = 1
    bands = np.array_split(np.arange(v.shape[0]), max(1, min(workers, v.shape[0])))
    spans = [(int(b[0]), int(b[-1]) + 1) for b in bands if b.size]
    if len(spans) == 1:
        fill(v, out)
        return out
    with ThreadPoolExecutor(max_workers=len(spans)) as pool:
        for f in [pool.submit(fill, v[a:b], out[a:b]) for a, b in spans]:
            f.result()
    return out


def _refine(every: int, circular: bool, cost, q, validity, process):
    """The exact columns (every ``every``-th of the grid) interpolated onto every column.

    Column ``b * every + r`` lies at u = r / every between exact columns b and b + 1: for each r the
    weights are scalars, so each output is a few multiply-adds of whole (nk, n - 1) slices."""
    nk, n_exact = cost.shape
    n_fine = (n_exact - 1) * every + 1
    fine_validity = np.empty((nk, n_fine), dtype=validity.dtype)
    v1, v2 = validity[:, :-1], validity[:, 1:]
    between = np.where((v1 == Validity.VALID) & (v2 == Validity.VALID), Validity.VALID, np.maximum(v1, v2))
    fine_validity[:, 0:-1:every] = v1
    for r in range(1, every):
        fine_validity[:, r:-1:every] = between
    fine_validity[:, -1] = validity[:, -1]
    ok = fine_validity == Validity.VALID

    q_f = _by_rows(lambda a, o: _linear_angles(a, every, o), q, np.empty((nk, n_fine, 6), dtype=np.float32))
    cubic = partial(_refined, every=every, circular=circular, ok=ok)
    return cubic(cost), q_f, fine_validity, (None if process is None else cubic(process)), cubic


def _refined(v: np.ndarray, every: int, circular: bool, ok: np.ndarray) -> np.ndarray:
    """The exact columns v (nk, n, ...) cubic onto every column, nan where the fine validity ``ok`` is not."""
    out = _by_rows(lambda a, o: _cubic(a, every, circular, o), v, np.empty(ok.shape + v.shape[2:], v.dtype))
    out[~ok] = np.nan
    return out


def invalid_k_ranges(grid: RmpGrid) -> list[tuple[float, float, str]]:
    """The stretches of k where no delta-alpha gives a valid state, with the most common reason."""
    dead = np.asarray(~grid.valid.any(axis=1))
    out = []
    i = 0
    while i < dead.size:
        if not dead[i]:
            i += 1
            continue
        j = i
        while j + 1 < dead.size and dead[j + 1]:
            j += 1
        codes = grid.validity[i:j + 1].ravel()
        reason = Validity(int(np.bincount(codes[codes != 0]).argmax())).name if np.any(codes) else "INVALID"
        out.append((float(grid.k[i]), float(grid.k[j]), reason))
        i = j + 1
    return out


def describe_ranges(grid: RmpGrid, most: int = 3) -> str:
    """The first ``most`` stretches of :func:`invalid_k_ranges` for a message, each from where it starts
    (in the file's terms for a toolpath) to its last k, with the reason; for collisions also the pair
    that collides at the start of the stretch, at its freest delta-alpha."""
    ranges = invalid_k_ranges(grid)
    prod = grid.space.task.product
    text = "; ".join(f"from {prod.where(a)} to {prod.where(b)}: {r}"
                     f"{_collision_detail(grid, a) if r == 'COLLISION' else ''}" for a, b, r in ranges[:most])
    return text + (f"; and {len(ranges) - most} more" if len(ranges) > most else "")


def _collision_detail(grid: RmpGrid, k: float) -> str:
    """`` (pair, overlap)`` of the row at k where it collides least."""
    from ..collision import state_clearances

    i = int(np.argmin(np.abs(grid.k - k)))
    q = np.asarray(grid.q[i], dtype=float)
    thr = grid.space.thresholds
    c = state_clearances(grid.space.task, q, thr.clearance_mm / 1000.0)
    colliding = grid.validity[i, :q.shape[0]] == Validity.COLLISION
    if c is None or not colliding.any():
        return ""
    j = int(np.nanargmax(np.where(colliding, c.margin_m, -np.inf)))
    return f" ({c.describe(j)} at the freest delta-alpha, {np.degrees(grid.dalpha[j]):g} deg)"


# Eq. 15
def start_goal_columns(grid: RmpGrid, objective: str = "mechanical-work") -> tuple[int, int]:
    """Eq. (15): the delta-alpha columns of least state cost among the valid states at k_min and k_max
    (the state cost the objective works on, :meth:`RmpGrid.state_cost_of`; |dx| for the paper's)."""
    for row, name in ((0, "start (k = 0)"), (-1, "goal (k = n l)")):
        if not grid.valid[row].any():
            raise PlanningError(f"no valid state at the {name}; k ranges with no valid state: {describe_ranges(grid)}",
                                invalid_k_ranges(grid))
    c = grid.state_cost_of(objective)
    c = np.where(grid.valid & np.isfinite(c), c, np.inf)
    return int(np.argmin(c[0])), int(np.argmin(c[-1]))
