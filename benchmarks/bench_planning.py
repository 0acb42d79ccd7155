"""Planning on the paper's square task (4 edges, l = 100, delta-alpha every 1 deg): quality and speed.

Prints: DP time including the cost map for each objective; T-RRT (OMPL, mechanical work) over N seeds with
its mechanical work as a ratio to the DP optimum and its planning time; T-RRT with exact state costs
instead of the grid for a few seeds; the baseline delta-alpha = 0 and the improvement.

    python benchmarks/bench_planning.py [--seeds 20] [--exact-seeds 3] [--repeats 5]
"""
from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from stiffmill.adapters.task_files import load_task
from stiffmill.core.planning import RmpSpace, ValidityThresholds, evaluate_grid, evaluate_path, plan_dp
from stiffmill.core.planning.path import baseline_samples
from stiffmill.core.planning.trrt import plan_trrt

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "square" / "task.json"


def _stats(xs) -> str:
    xs = list(xs)
    return f"median {statistics.median(xs):.3f}, min {min(xs):.3f}, max {max(xs):.3f}"


def main(seeds: int, exact_seeds: int, repeats: int) -> None:
    tf = load_task(EXAMPLE)
    space = RmpSpace(tf.task, tf.configuration, ValidityThresholds())
    print(f"task: {tf.task.name}; configuration {tf.configuration}; compliance read in {tf.task.resource.compliance.units}")

    optimum = {}
    for objective in ("mechanical-work", "mean", "max"):
        totals, grids, dps = [], [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            grid = evaluate_grid(space)
            t1 = time.perf_counter()
            r = plan_dp(grid, objective)
            t2 = time.perf_counter()
            totals.append(t2 - t0)
            grids.append(t1 - t0)
            dps.append(t2 - t1)
        path = evaluate_path(space, grid.k[r.rows], grid.dalpha[r.columns])
        optimum[objective] = (r, path)
        print(f"DP {objective:15s}: cost map + DP median {statistics.median(totals):.3f} s "
              f"(cost map {statistics.median(grids):.3f} s, DP {statistics.median(dps):.3f} s; target < 0.5 s); "
              f"{grid.cost_mm.size} states, transitions up to +-{r.max_shift} deg per step; "
              f"max {path.max_deviation_mm:.3f} mm, mean {path.mean_deviation_mm:.3f} mm, work {path.mechanical_work:.4f}, "
              f"valid {path.valid}")

    base = evaluate_path(space, *baseline_samples(space, grid.k))
    print(f"baseline delta-alpha = 0: max {base.max_deviation_mm:.3f} mm, mean {base.mean_deviation_mm:.3f} mm, "
          f"work {base.mechanical_work:.4f}, valid motion {base.valid}, stops {len(base.stops)}"
          + ("" if base.valid else f" ({'; '.join(base.violations)})"))
    no_stops = evaluate_path(space, grid.k, np.zeros_like(grid.k))
    print(f"  without corner stops it is {'valid' if no_stops.valid else 'not valid: ' + '; '.join(no_stops.violations)}")
    for objective, (_, path) in optimum.items():
        print(f"  improvement of DP {objective}: max {100 * (1 - path.max_deviation_mm / base.max_deviation_mm):.1f} %, "
              f"mean {100 * (1 - path.mean_deviation_mm / base.mean_deviation_mm):.1f} %")

    dp_work = optimum["mechanical-work"][1].mechanical_work
    for source, n in (("grid", seeds), ("exact", exact_seeds)):
        if n <= 0:
            continue
        ratios, solve, wall, calls, valid = [], [], [], [], 0
        for seed in range(1, n + 1):
            r = plan_trrt(grid, seed=seed, time_limit_s=60.0, cost_source=source)
            path = evaluate_path(space, grid.k, r.dalpha_on_grid)
            ratios.append(path.mechanical_work / dp_work)
            solve.append(r.solve_seconds)
            wall.append(r.wall_seconds)
            calls.append(r.state_cost_calls)
            valid += path.valid
        print(f"T-RRT ({source} state costs), {n} seeds: work / DP optimum {_stats(ratios)} (target: median <= 1.10); "
              f"planning time {_stats(solve)} s, with the process {_stats(wall)} s (target: median < 2 s; the paper: up to 180 s); "
              f"state-cost calls median {int(statistics.median(calls))}; valid motions {valid}/{n}")
        if source == "grid":
            print("  ratios by seed: " + " ".join(f"{x:.3f}" for x in ratios))


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--exact-seeds", type=int, default=3)
    p.add_argument("--repeats", type=int, default=5)
    a = p.parse_args()
    main(a.seeds, a.exact_seeds, a.repeats)
