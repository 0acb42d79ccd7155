"""State cost over the paper's RMP grid: vectorised path vs a naive per-state loop over Pinocchio calls.

Grid: 4 edges x l = 100 -> 401 k values, delta-alpha every 1 deg -> 361 values, 144,761 states
(the square task of examples/square). Prints states per second of both and their ratio.

    python benchmarks/bench_state_cost.py [--naive-states N] [--repeats R]
"""
from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from stiffmill.adapters.task_files import load_task
from stiffmill.core.compliance import joint_deflections
from stiffmill.core.cost import cost_map, tcp_frames
from stiffmill.core.ik import inverse_kinematics, within_limits
from stiffmill.core.robot import to_pinocchio

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "square" / "task.json"


def naive_state_cost(task, model, data, tcp_id, k, dalpha, configuration):
    """One state, the straightforward way: per-state IK and Pinocchio gravity, Jacobian and FK calls."""
    res = task.resource
    tcp = tcp_frames(task, k, dalpha)
    flange = res.world_in_base @ tcp @ res.tool.tcp_to_flange
    q, ok = inverse_kinematics(res.robot, flange, configuration)
    if not ok or not within_limits(res.robot, q):
        return np.nan
    force = res.world_in_base[:3, :3] @ task.process.force_world(task.product.rotation(k))
    g = pin.computeGeneralizedGravity(model, data, q)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    jac = pin.getFrameJacobian(model, data, tcp_id, pin.LOCAL_WORLD_ALIGNED)
    tau = -g + jac[:3].T @ force
    dq = joint_deflections(res.compliance, tau)
    x0 = data.oMf[tcp_id].translation.copy()
    pin.framesForwardKinematics(model, data, q + dq)
    return float(np.linalg.norm(data.oMf[tcp_id].translation - x0))


def main(naive_states: int = 2000, repeats: int = 5) -> None:
    tf = load_task(EXAMPLE)
    task, cfg = tf.task, tf.configuration
    k = task.product.k_grid(1.0)
    a = np.radians(np.arange(-180.0, 180.0 + 0.5, 1.0))
    n = k.size * a.size
    print(f"grid: {k.size} k x {a.size} delta-alpha = {n} states, configuration {cfg}")

    def timed(workers):
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            result = cost_map(task, k, a, cfg, workers=workers)
            times.append(time.perf_counter() - t0)
        return result, statistics.median(times), min(times)

    cm1, t_one, _ = timed(1)
    print(f"vectorised, 1 thread: median {t_one:.3f} s -> {n / t_one:,.0f} states/s")
    cm, t_vec, t_min = timed(None)
    print(f"vectorised, default threads: median {t_vec:.3f} s over {repeats} runs (min {t_min:.3f} s) "
          f"-> {n / t_vec:,.0f} states/s; {cm.valid.mean() * 100:.1f} % of states valid")
    assert np.array_equal(cm1.cost_m, cm.cost_m, equal_nan=True)

    res = task.resource
    model, tcp_id = to_pinocchio(res.robot, res.tool, res.gravity_base)
    data = model.createData()
    rng = np.random.default_rng(0)
    idx = rng.choice(n, size=min(naive_states, n), replace=False)
    ii, jj = np.unravel_index(idx, cm.cost_m.shape)
    t0 = time.perf_counter()
    naive = [naive_state_cost(task, model, data, tcp_id, k[i], a[j], cfg) for i, j in zip(ii, jj)]
    t_naive = (time.perf_counter() - t0) / len(idx)
    err = np.nanmax(np.abs(np.array(naive) - cm.cost_m[ii, jj]))
    print(f"naive loop: {t_naive * 1e6:.0f} us/state over {len(idx)} states -> {1 / t_naive:,.0f} states/s "
          f"(whole grid would take {t_naive * n:.1f} s); max |difference| {err:.2e} m")
    print(f"ratio vectorised / naive: {t_naive * n / t_vec:.0f}x (1 thread: {t_naive * n / t_one:.0f}x)")
    print(f"target: whole grid under 1 s (>= 150,000 states/s): {'met' if t_vec < 1.0 else 'NOT met'}")


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--naive-states", type=int, default=2000)
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args()
    main(args.naive_states, args.repeats)
