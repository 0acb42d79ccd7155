"""State cost over the paper's RMP grid: stiffmill's vectorised path vs a per-state Pinocchio loop.

Grid: 4 edges x l = 100 -> 401 k values, delta-alpha every 1 deg -> 361 values, 144,761 states
(the square task of examples/square).

stiffmill: ``cost_map`` (``state_cost``, seed Eq. 7-11: IK -> joint torques from the weights and the
process force -> Eq. 6 compliance -> dq -> FK(q + dq) - FK(q) at the TCP) over the whole grid, median
over repeats, with the default threads and with one thread (``workers=1``).

Baseline: the loop a competent Pinocchio user would write, one state at a time, given each state's
joint values q. IK is not its job: q (and the process force in the base frame) come from stiffmill's
IK result (``state_cost(...).q``, ``.force_base_n``), computed once outside the timed loop, so the
baseline is timed *without* IK while stiffmill's grid time *includes* it (the ratio favours the
baseline). Per state::

    g   = pin.computeGeneralizedGravity(model, data, q)        # weight torques: load torque = -g(q)
    pin.computeJointJacobians(model, data, q)                  # (runs the forward kinematics at q)
    pin.updateFramePlacements(model, data)
    J   = pin.getFrameJacobian(model, data, tcp, pin.LOCAL_WORLD_ALIGNED)
    x0  = data.oMf[tcp].translation                            # TCP at q
    tau = -g + J[:3].T @ F            (+ the A2 counterbalance torque, if the resource has one)
    dq  = compliance.evaluate(tau * torque_scale) * deflection_scale     # Eq. 6 on the 6 values
    pin.forwardKinematics(model, data, q + dq); pin.updateFramePlacements(model, data)
    dx  = data.oMf[tcp].translation - x0

The TCP at q is read after computeJointJacobians, which has already run the forward kinematics at q; a
second forwardKinematics at q would only redo that work. The benchmark asserts that the loop's dx (and
|dx|) equals stiffmill's on every sampled state, times the loop over a random sample of valid states
(median over repeats) and extrapolates to the grid's valid states.

    python benchmarks/bench_state_cost.py [--pin-states N] [--repeats R]
"""
from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from stiffmill.adapters.task_files import load_task
from stiffmill.core.cost import cost_map, state_cost
from stiffmill.core.robot import to_pinocchio

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "square" / "task.json"

# |dx| of the loop vs stiffmill's cost_m: both are double-precision evaluations of the same model
# (deflections are ~1e-4..1e-3 m), so they must agree to rounding; 1e-12 m + 1e-9 relative is far above
# rounding and far below anything physical.
ATOL_M, RTOL = 1e-12, 1e-9


def pinocchio_loop(model, data, tcp_id, resource, q_states: np.ndarray, force_base: np.ndarray) -> np.ndarray:
    """dx (N, 3) m at the TCP, base frame, one state at a time with Pinocchio; q (N, 6) rad, force (N, 3) N."""
    compliance, cb = resource.compliance, resource.counterbalance
    torque_scale, deflection_scale = compliance.torque_scale, compliance.deflection_scale
    dx = np.empty((q_states.shape[0], 3))
    for n, (q, force) in enumerate(zip(q_states, force_base)):
        g = pin.computeGeneralizedGravity(model, data, q)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        jac = pin.getFrameJacobian(model, data, tcp_id, pin.LOCAL_WORLD_ALIGNED)
        x0 = data.oMf[tcp_id].translation.copy()
        tau = -g + jac[:3].T @ force
        if cb is not None:
            tau[1] += cb.torque_nm(q[1])
        dq = compliance.evaluate(tau * torque_scale) * deflection_scale
        pin.forwardKinematics(model, data, q + dq)
        pin.updateFramePlacements(model, data)
        dx[n] = data.oMf[tcp_id].translation - x0
    return dx


def main(pin_states: int = 4000, repeats: int = 5) -> None:
    tf = load_task(EXAMPLE)
    task, cfg = tf.task, tf.configuration
    res = task.resource
    k = task.product.k_grid(1.0)
    a = np.radians(np.arange(-180.0, 180.0 + 0.5, 1.0))
    n = k.size * a.size
    print(f"grid: {k.size} k x {a.size} delta-alpha = {n} states, configuration {cfg}; "
          f"compliance {res.compliance.units}, counterbalance {'yes' if res.counterbalance is not None else 'none'}")

    # --- stiffmill, vectorised, whole grid (includes IK) ---
    def timed(workers):
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            result = cost_map(task, k, a, cfg, workers=workers)
            times.append(time.perf_counter() - t0)
        return result, statistics.median(times), min(times)

    cm1, t_one, t_one_min = timed(1)
    print(f"vectorised, 1 thread: median {t_one:.3f} s over {repeats} runs (min {t_one_min:.3f} s) "
          f"-> {n / t_one:,.0f} states/s")
    cm, t_vec, t_min = timed(None)
    valid = cm.valid
    n_valid = int(valid.sum())
    print(f"vectorised, default threads: median {t_vec:.3f} s over {repeats} runs (min {t_min:.3f} s) "
          f"-> {n / t_vec:,.0f} states/s; {valid.mean() * 100:.1f} % of states valid")
    assert np.array_equal(cm1.cost_m, cm.cost_m, equal_nan=True)

    # --- inputs of the Pinocchio loop: a random sample of valid states, q from stiffmill's IK (untimed) ---
    rng = np.random.default_rng(0)
    flat_valid = np.flatnonzero(valid.ravel())
    idx = np.sort(rng.choice(flat_valid, size=min(pin_states, flat_valid.size), replace=False))
    ii, jj = np.unravel_index(idx, valid.shape)
    s = state_cost(task, k[ii], a[jj], cfg)
    assert s.valid.all()
    assert np.array_equal(s.cost_m, cm.cost_m[ii, jj]) and np.array_equal(s.q, cm.q[ii, jj])
    q_states = np.ascontiguousarray(s.q)
    force_base = np.ascontiguousarray(s.force_base_n)

    model, tcp_id = to_pinocchio(res.robot, res.tool, res.gravity_base)
    data = model.createData()

    # --- same thing? (this call is also the warm-up) ---
    dx = pinocchio_loop(model, data, tcp_id, res, q_states, force_base)
    cost_pin = np.linalg.norm(dx, axis=-1)
    diff = np.abs(cost_pin - s.cost_m)
    rel = diff / s.cost_m
    diff_vec = float(np.max(np.abs(dx - s.deviation_m)))
    ok = np.abs(cost_pin - s.cost_m) <= ATOL_M + RTOL * s.cost_m
    assert ok.all(), (f"Pinocchio loop and stiffmill disagree on {int((~ok).sum())} of {ok.size} states: "
                      f"max |d cost| {diff.max():.3e} m, max relative {rel.max():.3e}")
    assert np.allclose(dx, s.deviation_m, rtol=0.0, atol=ATOL_M + RTOL * float(s.cost_m.max()))
    print(f"check on {idx.size} sampled valid states: Pinocchio |dx| == stiffmill cost_m "
          f"(max |difference| {diff.max():.2e} m, max relative {rel.max():.2e}; dx vectors {diff_vec:.2e} m; "
          f"cost {s.cost_m.min() * 1e3:.3f}..{s.cost_m.max() * 1e3:.3f} mm; tol {ATOL_M:g} m + {RTOL:g} rel)")

    # --- time the Pinocchio loop ---
    per_state = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        pinocchio_loop(model, data, tcp_id, res, q_states, force_base)
        per_state.append((time.perf_counter() - t0) / idx.size)
    t_pin = statistics.median(per_state)
    t_pin_grid = t_pin * n_valid
    print(f"Pinocchio per-state loop (IK excluded: q from stiffmill's IK, computed outside the timed loop): "
          f"median {t_pin * 1e6:.1f} us/state over {repeats} runs of {idx.size} states "
          f"(min {min(per_state) * 1e6:.1f} us) -> {1 / t_pin:,.0f} states/s; "
          f"projected grid ({n_valid} valid states) {t_pin_grid:.1f} s")
    print(f"ratio Pinocchio loop / stiffmill (grid time, stiffmill incl. IK): {t_pin_grid / t_vec:.0f}x default threads "
          f"({t_vec:.3f} s), {t_pin_grid / t_one:.0f}x one thread ({t_one:.3f} s)")
    print(f"target: whole grid under 1 s (>= 150,000 states/s): {'met' if t_vec < 1.0 else 'NOT met'}")


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--pin-states", "--naive-states", dest="pin_states", type=int, default=4000,
                   help="valid states in the timed Pinocchio sample (default 4000)")
    p.add_argument("--repeats", type=int, default=5, help="repeats of each timing; medians are printed (default 5)")
    args = p.parse_args()
    main(args.pin_states, args.repeats)
