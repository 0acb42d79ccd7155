"""The collision check of a whole cost map: its time against the cost map's, and against python-fcl.

On the fixture example (examples/fixture/task.json: the paper's square, the block on a table, a clamp;
401 x 361 = 144,761 states): the grid evaluated with and without the collision check (median of
``--repeats``), so the check's own time and its ratio to the cost map (the target: at most 3x); and the
same validity test written the way a python-fcl user would -- the link and tool capsules as fcl
objects, moved per state to the frames of the batched forward kinematics, every pair queried with
``fcl.collide`` against the obstacles inflated by the clearance and with each other -- on a sample of
states, extrapolated to the grid. Both verdicts are compared on the sample.

    python benchmarks/bench_collision.py [--repeats 3] [--sample 2000]
"""
from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from stiffmill.adapters.task_files import load_task
from stiffmill.core.collision import CUTTER_PART, CUTTING_PART, state_clearances
from stiffmill.core.planning import RmpSpace, Validity, ValidityThresholds, evaluate_grid
from stiffmill.core.robot import _compose, joint_frames

TASK = Path(__file__).resolve().parents[1] / "examples" / "fixture" / "task.json"


def fcl_verdicts(task, q: np.ndarray, clearance_m: float) -> np.ndarray:
    """Per state: True where python-fcl finds a collision (obstacles inflated by the clearance)."""
    import fcl

    model = task.collision_model(clearance_m)
    rot, org = joint_frames(task.resource.robot, q)
    flange = _compose(rot[:, 5], org[:, 5], task.resource.robot.kinematics.flange)
    parts = []
    for frame, c in model.parts:
        v = c.b - c.a
        length = float(np.linalg.norm(v))
        z = v / length
        x = np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0])
        x /= np.linalg.norm(x)
        local = np.eye(4)
        local[:3, :3] = np.column_stack([x, np.cross(z, x), z])
        local[:3, 3] = (c.a + c.b) / 2
        parts.append((frame, c.name, fcl.CollisionObject(fcl.Capsule(c.radius_m, length)), local))
    def box(b, grow):
        return fcl.CollisionObject(fcl.Box(*(2 * b.half_m + 2 * grow)), fcl.Transform(b.pose[:3, :3], b.pose[:3, 3]))

    boxes = [(b, box(b, clearance_m), box(b, 0.0)) for b in model.obstacles]  # inflated, as they are
    pairs = model.self_pairs()
    out = np.zeros(len(q), dtype=bool)
    req = fcl.CollisionRequest()
    for n in range(len(q)):
        for frame, _name, obj, local in parts:
            world = (np.block([[rot[n, frame], org[n, frame][:, None]], [0, 0, 0, 1]]) if frame < 6 else flange[n]) @ local
            obj.setTransform(fcl.Transform(world[:3, :3], world[:3, 3]))
        hit = False
        for _frame, name, obj, _ in parts:
            for b, grown, plain in boxes:
                if b.kind == "workpiece" and name == CUTTING_PART:
                    continue  # the cutting length is there to touch the part
                other = plain if (b.kind == "workpiece" and name == CUTTER_PART) else grown  # the shank: not touch
                hit = hit or bool(fcl.collide(obj, other, req, fcl.CollisionResult()))
        for m, k in pairs:
            hit = hit or bool(fcl.collide(parts[m][2], parts[k][2], req, fcl.CollisionResult()))
        out[n] = hit
    return out


def main(repeats: int, sample: int) -> None:
    task = load_task(TASK).task
    on = RmpSpace(task, task.configuration, ValidityThresholds())
    off = RmpSpace(task, task.configuration, ValidityThresholds(collisions=False))
    t_on, t_off = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        g = evaluate_grid(off)
        t_off.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        g_on = evaluate_grid(on)
        t_on.append(time.perf_counter() - t0)
    a, b = statistics.median(t_off), statistics.median(t_on)
    n = g.cost_mm.size
    collided = int((g_on.validity == Validity.COLLISION).sum())
    print(f"cost map of {n:,} states: {a:.3f} s without the collision check, {b:.3f} s with it: the check takes "
          f"{b - a:.3f} s = {(b - a) / a:.2f}x the cost map (target <= 3x); {collided:,} states collide")
    rng = np.random.default_rng(0)
    q = g.q.reshape(-1, 6)
    idx = rng.choice(np.flatnonzero(g.valid.reshape(-1)), size=min(sample, int(g.valid.sum())), replace=False)
    t0 = time.perf_counter()
    ours = state_clearances(task, q[idx], 0.005, exact_within_m=0.0).margin_m < 0
    t_ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    theirs = fcl_verdicts(task, q[idx], 0.005)
    t_fcl = time.perf_counter() - t0
    per_fcl = t_fcl / idx.size
    print(f"python-fcl per state (capsules moved, fcl.collide per pair), {idx.size} states: {per_fcl * 1e6:.0f} us/state, "
          f"{per_fcl * n:.1f} s for the grid -> stiffmill's batched check {per_fcl * n / (b - a):.0f}x faster "
          f"(on the sample: {t_ours * 1e3:.1f} ms vs {t_fcl * 1e3:.0f} ms)")
    print(f"verdicts on the sample: {int((ours == theirs).sum())} of {idx.size} agree, {int(ours.sum())} collide for "
          f"stiffmill, {int(theirs.sum())} for fcl, every stiffmill collision also fcl's: {bool(np.all(theirs[ours]))} "
          f"(fcl's boxes grown by the clearance keep sharp edges where the clearance is round: it may say more)")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--sample", type=int, default=2000)
    a = ap.parse_args()
    main(a.repeats, a.sample)
