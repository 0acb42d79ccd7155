"""The ``stiffmill`` command line. Each subcommand calls one library function; failures exit non-zero
with a one-line reason."""
from __future__ import annotations

import argparse
import sys

import numpy as np

from stiffmill.core.errors import StiffmillError

EXAMPLES = """examples:
  stiffmill demo examples/square/task.json
  stiffmill demo examples/square/task.json --torque-unit N.mm --dalpha-step-deg 2
  stiffmill state examples/square/task.json --k 150 --dalpha-deg 30
"""


def _load(path: str, torque_unit: str | None):
    from dataclasses import replace

    from stiffmill.adapters.task_files import load_task

    tf = load_task(path)
    if torque_unit:
        res = tf.task.resource
        tf = replace(tf, task=replace(tf.task, resource=replace(res, compliance=res.compliance.with_torque_unit(torque_unit))))
    return tf


def cmd_demo(args) -> int:
    from stiffmill.plugin.demo import format_summary, summarise_cost_map

    tf = _load(args.task, args.torque_unit)
    cfg = tf.configuration if args.configuration is None else args.configuration
    s = summarise_cost_map(tf.task, cfg, args.k_step, args.dalpha_step_deg)
    print(format_summary(tf.task, cfg, s))
    return 0


def cmd_state(args) -> int:
    from stiffmill.core.cost import StateStatus, state_cost

    tf = _load(args.task, args.torque_unit)
    cfg = tf.configuration if args.configuration is None else args.configuration
    s = state_cost(tf.task, args.k, np.radians(args.dalpha_deg), cfg)
    status = StateStatus(int(s.status[0]))
    print(f"state k = {args.k:g}, delta-alpha = {args.dalpha_deg:g} deg, configuration {cfg}: {status.name}")
    if status is StateStatus.VALID:
        print("  q (deg)       ", np.array2string(np.degrees(s.q[0]), precision=3, suppress_small=True))
        print("  force (N)     ", np.array2string(s.force_base_n[0], precision=2, suppress_small=True))
        print("  tau (N.m)     ", np.array2string(s.tau_nm[0], precision=2, suppress_small=True))
        print("  dq (mrad)     ", np.array2string(s.dq[0] * 1e3, precision=4, suppress_small=True))
        print("  dx (mm)       ", np.array2string(s.deviation_m[0] * 1e3, precision=4, suppress_small=True))
        print(f"  state cost    {s.cost_m[0] * 1e3:.4f} mm")
    return 0 if status is StateStatus.VALID else 3


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="stiffmill", description="Stiffness-optimal motion for robotic milling.",
                                epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)

    def common(sp):
        sp.add_argument("task", help="task file (stiffmill.task/1 JSON)")
        sp.add_argument("--torque-unit", choices=["N.m", "N.mm"], help="reading of the compliance tables")
        sp.add_argument("--configuration", type=int, choices=range(8), metavar="0..7",
                        help="KUKA Status of the IK branch (default: the task's)")

    d = sub.add_parser("demo", help="evaluate and summarise the state-cost map of a task")
    common(d)
    d.add_argument("--k-step", type=float, default=1.0, help="grid step in k (default 1)")
    d.add_argument("--dalpha-step-deg", type=float, default=1.0, help="grid step in delta-alpha (default 1 deg)")
    d.set_defaults(func=cmd_demo)

    s = sub.add_parser("state", help="evaluate one state (k, delta-alpha) in detail")
    common(s)
    s.add_argument("--k", type=float, required=True)
    s.add_argument("--dalpha-deg", type=float, required=True)
    s.set_defaults(func=cmd_state)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except StiffmillError as exc:
        print(f"stiffmill: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
