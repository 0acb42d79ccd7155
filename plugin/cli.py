"""The ``stiffmill`` command line. Each subcommand calls one library function; failures exit non-zero
with a one-line reason."""
from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

from stiffmill.core.collision import DEFAULT_CLEARANCE_MM
from stiffmill.core.compliance import COMPLIANCE_UNITS
from stiffmill.core.errors import InputError, StiffmillError

EXAMPLES = """examples:
  stiffmill plan examples/square/square.aml --out out/square
  stiffmill inspect examples/square/square.aml
  stiffmill fmu examples/square/square.aml -o kr270_compliance.fmu --fmi 2
  stiffmill plan examples/square/task.json --out out/square
  stiffmill plan examples/square/task.json --out out/trrt --planner trrt --seed 7
  stiffmill demo examples/square/task.json
  stiffmill demo examples/square/task.json --compliance-units N.m/rad --dalpha-step-deg 2
  stiffmill state examples/square/task.json --k 150 --dalpha-deg 30
"""


def _toolpath_options(args, warnings: list):
    """The toolpath options of the command line over those of its ``--process`` file (None for commands
    without them); the process file's warnings go to ``warnings``."""
    from stiffmill.adapters.toolpath_task import ToolpathOptions

    if not hasattr(args, "depth_mm"):  # a command without the toolpath options
        return None
    base: dict = {}
    if args.process is not None:
        from stiffmill.adapters.process_files import load_process

        base, notes = load_process(args.process)
        warnings.extend(notes)
    fields = {"robot": args.robot, "material": args.material, "depth_of_cut_mm": args.depth_mm,
              "width_of_cut_mm": args.width_mm, "teeth": args.teeth, "spindle_rpm": args.spindle_rpm,
              "tool_diameter_mm": args.tool_diameter_mm, "units": args.units,
              "compliance_units": args.compliance_units, "rapid_mm_s": args.rapid_mm_s,
              "feed_mm_min": args.feed_mm_min}
    if args.part_frame is not None:
        try:
            fields["part_frame_mm_deg"] = tuple(float(x) for x in args.part_frame.split(","))
        except ValueError:
            raise InputError("--part-frame", args.part_frame, "must be six numbers X,Y,Z,A,B,C (mm, deg)") from None
        if len(fields["part_frame_mm_deg"]) != 6:
            raise InputError("--part-frame", args.part_frame, "must be six numbers X,Y,Z,A,B,C (mm, deg)")
    if args.configuration is not None:
        fields["configuration"] = args.configuration
    if args.feed_mm_min is not None and not (np.isfinite(args.feed_mm_min) and args.feed_mm_min > 0):
        raise InputError("--feed-mm-min", args.feed_mm_min, "must be a feed > 0 (mm/min)")
    return ToolpathOptions(**{**base, **{k: v for k, v in fields.items() if v is not None}})


def _load(path: str, compliance_units: str | None, args=None):
    """A task file: an AML project (.aml), a zipped project (.amlx/.zip), a CAM toolpath (.cl, .nc, .csv,
    ..., with the toolpath options of ``args``) or a stiffmill task (.json), read by the loader the planner
    service uses (:func:`stiffmill.plugin.projects.load_project`)."""
    from stiffmill.adapters.task_files import LoadedTask
    from stiffmill.plugin.projects import load_project, with_compliance_units

    warnings: list[str] = []
    try:
        options = None if args is None else _toolpath_options(args, warnings)
        task = load_project(path, warnings=warnings, toolpath_options=options)
    finally:  # the warnings so far (a process file's misspelt key) explain an error too
        for w in warnings:
            print(f"stiffmill: warning: {w}", file=sys.stderr)
    return LoadedTask(with_compliance_units(task, compliance_units, "--compliance-units"), path, warnings)


def cmd_demo(args) -> int:
    from stiffmill.plugin.demo import format_summary, summarise_cost_map

    tf = _load(args.task, args.compliance_units, args)
    cfg = tf.configuration if args.configuration is None else args.configuration
    s = summarise_cost_map(tf.task, cfg, args.k_step, args.dalpha_step_deg)
    print(format_summary(tf.task, cfg, s))
    return 0


def cmd_state(args) -> int:
    from stiffmill.adapters.units import deg_to_rad, m_to_mm, rad_to_deg
    from stiffmill.core.cost import StateStatus, state_cost
    from stiffmill.core.path_product import PathProduct

    tf = _load(args.task, args.compliance_units, args)
    cfg = tf.configuration if args.configuration is None else args.configuration
    lo, hi = (float(x) for x in rad_to_deg(np.array(tf.task.process.frame_constraints.dalpha_bounds)))
    k_max = tf.task.product.k_max
    if not (np.isfinite(args.k) and 0 <= args.k <= k_max):  # k is the option's own unit: the product DoF
        raise InputError("--k", args.k, f"outside the product's k range [0, {k_max:g}]"
                         + (" mm of path length" if isinstance(tf.task.product, PathProduct) else ""))
    if not np.isfinite(args.dalpha_deg):
        raise InputError("--dalpha-deg", args.dalpha_deg, "must be a number of degrees")
    if not lo - 1e-9 <= args.dalpha_deg <= hi + 1e-9:  # in the option's unit (the core checks in rad)
        raise InputError("--dalpha-deg", args.dalpha_deg, f"outside the process's delta-alpha range [{lo:.9g}, {hi:.9g}] deg")
    # an end of the range as printed (180 for pi) is that end, not a hair beyond it in radians
    dalpha = float(np.clip(deg_to_rad(args.dalpha_deg), *tf.task.process.frame_constraints.dalpha_bounds))
    s = state_cost(tf.task, args.k, dalpha, cfg, parts=True)
    status = StateStatus(int(s.status[0]))
    print(f"state k = {args.k:g}, delta-alpha = {args.dalpha_deg:g} deg, configuration {cfg}: {status.name}")
    if status is StateStatus.VALID:
        print("  q (deg)       ", np.array2string(rad_to_deg(s.q[0]), precision=3, suppress_small=True))
        print("  force (N)     ", np.array2string(s.force_base_n[0], precision=2, suppress_small=True))
        print("  tau (N.m)     ", np.array2string(s.tau_nm[0], precision=2, suppress_small=True))
        print("  dq (mrad)     ", np.array2string(s.dq[0] * 1e3, precision=4, suppress_small=True))
        print("  dx (mm)       ", np.array2string(m_to_mm(s.deviation_m[0]), precision=4, suppress_small=True))
        for name in ("offset", "weight", "process"):
            v = m_to_mm(getattr(s.parts, f"{name}_m")[0])
            print(f"    {name + ' part':<12s}", np.array2string(v, precision=4, suppress_small=True),
                  f"|{np.linalg.norm(v):.4f}|")
        d = m_to_mm(s.deviation_product_m[0])
        print(f"  in the part   feed {d[0]:.4f}, contour {d[1]:.4f}, depth {d[2]:.4f} mm")
        print(f"  state cost    {m_to_mm(s.cost_m[0]):.4f} mm  (compliance read in {tf.task.resource.compliance.units}, "
              f"force model {tf.task.process.force_model})")
    return 0 if status is StateStatus.VALID else 3


def cmd_plan(args) -> int:
    import time

    from stiffmill.adapters.background import Standby
    from stiffmill.adapters.outputs import plan_files, prepare_pictures, program_name, write_outputs
    from stiffmill.core.planning.plan import PlanOptions, plan_task
    from stiffmill.core.planning.rmp import ValidityThresholds

    show = sys.stderr.isatty()
    started = time.perf_counter()

    def progress(stage: str, fraction: float):
        if show:
            print(f"  {stage:<12s} {'done' if fraction >= 1 else f'{fraction * 100:3.0f} %'}"
                  f"  ({time.perf_counter() - started:.2f} s)", file=sys.stderr, flush=True)

    post_options = _post_options(args)  # before planning: a bad option fails at once
    # the pictures' child imports matplotlib on the other core while this one reads and plans
    standby = Standby(prepare_pictures)
    try:
        t0 = time.perf_counter()
        tf = _load(args.task, args.compliance_units, args)
        t_import = time.perf_counter() - t0
        progress("import", 1.0)
        cfg = tf.configuration if args.configuration is None else args.configuration
        opts = PlanOptions(planner=args.planner, objective=args.objective, seed=args.seed,
                           time_limit_s=args.time_limit, k_step=args.k_step, dalpha_step_deg=args.dalpha_step_deg,
                           exact_dalpha_step_deg=args.exact_dalpha_step_deg,
                           thresholds=ValidityThresholds(clearance_mm=args.clearance_mm,
                                                         collisions=not args.no_collisions),
                           compensate=args.compensate)
        plan = plan_task(tf.task, cfg, opts, progress)
        t1 = time.perf_counter()
        files = plan_files(plan, program_name(args.task), {"import": round(t_import, 6)}, tf.warnings,
                           post=args.post, post_options=post_options, standby=standby)
    finally:
        standby.close()
    written = write_outputs(files, args.out)
    progress("output", 1.0)
    print(format_plan_summary(plan))
    print(f"wrote {', '.join(p.name for p in written)} to {args.out} ({time.perf_counter() - t1:.2f} s)")
    return 0


def cmd_inspect(args) -> int:
    from stiffmill.aml.inspect import inspect_aml

    print(inspect_aml(args.file))
    return 0


def cmd_place(args) -> int:
    from stiffmill.plugin.placement import run_place
    from stiffmill.plugin.projects import project_kind

    warnings: list[str] = []
    toolpath = _toolpath_options(args, warnings) if project_kind(args.task) == "toolpath" else None
    return run_place(args, _load, toolpath)


def cmd_export(args) -> int:
    from stiffmill.aml.export import export_aml

    tf = _load(args.task, None)
    path = export_aml(tf.task, tf.configuration, args.out, args.name)
    print(f"wrote {path} and its referenced files")
    return 0


def _figures_line(label: str, path) -> str:
    f = path.figure
    return (f"  {label:<26s} max {path.max_deviation_mm:6.3f}  mean {path.mean_deviation_mm:6.3f}  "
            f"contour {f('contour'):6.3f}  depth {f('depth'):6.3f}  process {f('process'):6.3f}  weight {f('weight'):6.3f}"
            f"  offset {f('offset'):6.3f}")


def format_plan_summary(plan) -> str:
    p, b = plan.path, plan.baseline
    o = plan.options
    t = plan.task
    force = t.process.force_product_n
    lines = [
        f"planned with {o.planner} ({o.objective}, seed {o.seed}) in {plan.planning_time_s:.3f} s; "
        f"cost map {plan.timings['cost_map']:.3f} s; compliance read in {t.resource.compliance.units}; "
        f"force model {t.process.force_model}: ({force[0]:.1f}, {force[1]:.1f}, {force[2]:.1f}) N "
        "(feed, cross-feed, tool axis)",
        "  deviation (mm; contour, depth, process, weight, offset: means over k)",
        _figures_line("optimised", p),
    ]
    names = {"constant_heading": "best constant heading", "delta_alpha_zero": "delta-alpha = 0 (paper)",
             "input_orientation": "input orientation"}
    for key, label in names.items():
        ref = plan.baselines.get(key)
        if ref is None:
            continue
        if key == "constant_heading":
            label = (f"constant heading {plan.constant_heading_deg:.0f} deg" if not plan.constant_headings_deg else
                     f"a heading per operation ({len(plan.constant_headings_deg)})")
        imp = plan.improvement_over(key)
        own = "" if o.objective in ("mean", "max", "mechanical-work") else f", {o.objective} {imp['objective']:+.1f} %"
        lines.append(_figures_line(label, ref) + f"   -> plan: max {imp['max_deviation']:+.1f} %, "
                     f"mean {imp['mean_deviation']:+.1f} %{own}")
    lines.append(f"  {plan.gain_note}")
    for name, path in (("optimised", p), ("baseline", b)):
        if path.stops:
            lines.append(f"  {name}: stops at corners to turn the spindle: " + ", ".join(
                f"k {k:g} ({a0:.0f} -> {a1:.0f} deg)" for k, a0, a1 in path.stops))
    if p.links:
        slow = [(k, r, j) for k, r, j, _ in p.links if j > r * (1 + 1e-9)]
        lines.append(f"  optimised: {len(p.links)} links between cuts; the spindle re-orients by up to "
                     f"{max(d for *_, d in p.links):.0f} deg during them" + (
                         f"; {len(slow)} take longer than their rapid, for the joints (longest "
                         f"{max(j for *_, j in slow):.2f} s)" if slow else ""))
    c = p.clearance
    if c is not None:
        env = f"{c.min_mm:.1f} mm ({c.pair}, k {c.k:g})" if c.k is not None else "no obstacle in the cell"
        own = (f"robot parts at least {c.self_mm:.1f} mm apart" if c.self_mm >= 0 else
               f"robot parts overlapping by {-c.self_mm:.1f} mm") + f" ({c.self_pair})"
        lines.append(f"  optimised: least clearance {env}, asked {c.required_mm:g} mm; {own}")
    comp = plan.compensation
    if comp is not None:
        f = comp.figures_mm(p.k)
        lines.append(f"  compensated in {f['iterations']} iterations: predicted residual mean {f['residual_mean_mm']:.2g} mm, "
                     f"max {f['residual_max_mm']:.2g} mm (uncompensated mean {f['uncompensated_mean_mm']:.3f} mm)"
                     + (f"; {f['unreached']} commanded poses out of reach" if f["unreached"] else ""))
    if not p.valid:
        lines += ["  WARNING, the planned path is not a valid motion:"] + [f"    {v}" for v in p.violations]
    if not b.valid:
        lines += ["  the baseline is not a valid motion:"] + [f"    {v}" for v in b.violations]
    return "\n".join(lines)


def _stop_event():
    """An event set by SIGINT or SIGTERM."""
    import signal
    import threading

    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    return done


def cmd_serve(args) -> int:
    import logging

    from stiffmill.plugin.service import PlannerService
    from stiffmill.plugin.zconfig import DEFAULT_ENDPOINT, zenoh_config

    listen = args.listen or ([] if args.config else [DEFAULT_ENDPOINT])
    cfg = zenoh_config("peer", listen, args.connect or [], args.config)
    if args.workers < 1 or args.queue < 1 or args.max_states < 1:
        raise InputError("--workers/--queue/--max-states", (args.workers, args.queue, args.max_states), "must be >= 1")
    done = _stop_event()
    # the service's log (stderr): warnings and errors, each with its request id (INTERNAL details go here)
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    with PlannerService(cfg, workers=args.workers, queue_size=args.queue, max_states=args.max_states) as svc:
        ids = ", ".join(w.id for w in svc.workers)
        print(f"stiffmill planner service on {', '.join(listen) or '(config)'}: workers {ids}; "
              f"queue {args.queue} per worker, BUSY beyond; at most {args.max_states:,} grid states a request",
              flush=True)
        done.wait()
        print("stiffmill: stopping", flush=True)
    return 0


def cmd_router(args) -> int:
    import zenoh

    from stiffmill.plugin.zconfig import DEFAULT_ENDPOINT, zenoh_config

    listen = args.listen or ([] if args.config else [DEFAULT_ENDPOINT])
    cfg = zenoh_config("router", listen, args.connect or [], args.config)
    done = _stop_event()
    with zenoh.open(cfg):  # cfg: zenoh_config -- loopback only, multicast and gossip scouting off
        print(f"stiffmill Zenoh router on {', '.join(listen) or '(config)'}", flush=True)
        done.wait()
    return 0


REQUEST_EXIT = """exit codes:
  0  the plan was written
  2  bad input: the project cannot be read (found here, with the same message as `stiffmill plan`; nothing
     is sent), the service answered BAD_REQUEST, or a bad option or output folder
  3  service error: the service answered UNREACHABLE, TIMEOUT, CANCELLED, BUSY or INTERNAL, or no service
     answered (none running, or it vanished and no other took the request)

examples:
  stiffmill request examples/square/square.aml --out out/square
  stiffmill request part.nc --part-frame 1250,-20,100,0,0,0 --depth-mm 1 --teeth 4 --out out/part
  stiffmill request part.cl --process part.process.json --dalpha-step-deg 2 --out out/part
"""


def cmd_request(args) -> int:
    from stiffmill.adapters.outputs import program_name, write_outputs
    from stiffmill.plugin.client import PlannerClient, pack_request
    from stiffmill.plugin.projects import project_kind
    from stiffmill.plugin.protocol import ServiceError
    from stiffmill.plugin.zconfig import DEFAULT_ENDPOINT, zenoh_config

    if not (np.isfinite(args.timeout) and args.timeout > 0):
        raise InputError("--timeout", args.timeout, "must be a number of seconds > 0")
    # client mode: it reaches the workers whether it connects to a service directly or through a router
    cfg = zenoh_config("client", [], args.connect or ([] if args.config else [DEFAULT_ENDPOINT]), args.config)
    options = {"planner": args.planner, "seed": args.seed, "time_limit_s": args.time_limit}
    if args.objective:
        options["objective"] = args.objective
    if args.compliance_units:
        options["compliance_units"] = args.compliance_units
    for name in ("k_step", "dalpha_step_deg", "configuration"):
        if getattr(args, name) is not None:
            options[name] = getattr(args, name)
    options["clearance_mm"], options["collisions"] = args.clearance_mm, not args.no_collisions
    if args.compensate:
        options["compensate"] = True
    show = sys.stderr.isatty()

    def progress(msg):
        if show:
            print(f"  {msg['stage']:<12s} {msg['fraction'] * 100:3.0f} %  (worker {msg['worker']})", file=sys.stderr, flush=True)

    # read the project before any Zenoh session: a broken one fails here as `stiffmill plan` does (exit 2); a
    # toolpath is checked with its options, which go as options.process (toolpath options for other projects
    # are ignored, as by `stiffmill plan`)
    warnings: list[str] = []
    toolpath = _toolpath_options(args, warnings) if project_kind(args.task) == "toolpath" else None
    for w in warnings:  # the process file's: not sent
        print(f"stiffmill: warning: {w}", file=sys.stderr)
    payload, encoding, options = pack_request(args.task, options, toolpath)
    try:
        client = PlannerClient(cfg)
    except Exception as exc:  # zenoh's own error: no router or service at the endpoint
        reason = str(exc).split("  at ", 1)[0].strip()  # zenoh appends where in its sources it failed
        print(f"stiffmill: error: cannot reach the planner service: {reason}", file=sys.stderr)
        return 3
    with client:
        try:
            # the worker draws every output from its plan; this side only writes them
            files, meta = client.request_files(payload, encoding, options, program_name(args.task),
                                               timeout_s=args.timeout, progress=progress)
        except ServiceError as exc:
            for w in (exc.details or {}).get("warnings", []):  # what the service had noted before it failed
                print(f"stiffmill: warning: {w}", file=sys.stderr)
            print(f"stiffmill: error: {exc.code}: {exc.message}", file=sys.stderr)
            return 2 if exc.code == "BAD_REQUEST" else 3
    written = write_outputs(files, args.out)
    doc = json.loads(files["plan.json"])
    for w in doc.get("warnings", []):  # the service's notes, as `stiffmill plan` prints its own
        print(f"stiffmill: warning: {w}", file=sys.stderr)
    sm = doc["summary"]
    print(f"planned by worker {meta.get('worker')} in {meta.get('planning_time_s', 0):.3f} s: max {sm['max_deviation_mm']:.3f} mm, "
          f"mean {sm['mean_deviation_mm']:.3f} mm (delta-alpha = 0: {sm['baseline']['max_deviation_mm']:.3f} / "
          f"{sm['baseline']['mean_deviation_mm']:.3f} mm)")
    print(f"  {sm.get('gain_note', '')}")
    print(f"wrote {', '.join(p.name for p in written)} to {args.out}")
    return 0


def cmd_fmu(args) -> int:
    import tempfile
    from pathlib import Path

    from stiffmill.adapters.fmu_build import build_fmu

    if args.task is None and args.plan is None:
        raise InputError("task", None, "give a project (the compliance FMU), --plan plan.json (the path FMU), or both")
    if args.ssp and (args.task is None or args.plan is None):
        raise InputError("--ssp", args.ssp, "needs the project (for the compliance FMU) and --plan (for the path FMU)")
    if args.plan is None:
        tf = _load(args.task, args.compliance_units, args)
        path = build_fmu(tf.task.resource, args.out, fmi=args.fmi)
        res = tf.task.resource
        print(f"wrote {path}: FMI {args.fmi}.0 Model Exchange + Co-Simulation, {res.robot.name} with tool "
              f"{res.tool.name}, compliance read in {res.compliance.units}")
        return 0
    from stiffmill.adapters.fmu_path import build_path_fmu, build_ssp

    path = build_path_fmu(args.plan, args.out, fmi=args.fmi, turn_deg_s=args.turn_deg_s)
    print(f"wrote {path}: FMI {args.fmi}.0 Co-Simulation, the planned path of {args.plan} over time")
    if args.ssp:
        tf = _load(args.task, args.compliance_units, args)
        with tempfile.TemporaryDirectory(prefix="stiffmill-ssp-") as tmp:
            compliance = build_fmu(tf.task.resource, Path(tmp) / "compliance.fmu", fmi=args.fmi)
            ssp = build_ssp(path, compliance, args.ssp)
        print(f"wrote {ssp}: SSP 1.0, the path FMU driving the compliance FMU of {tf.task.resource.robot.name}")
    return 0


def _objective_option(sp):
    from stiffmill.core.planning.objectives import DEFAULT_OBJECTIVE, OBJECTIVES

    sp.add_argument("--objective", choices=OBJECTIVES, default=None,
                    help="what the DP minimises: mean or max deviation, the mean contour (across the path) or depth "
                         "(along the tool axis) error, the mean process part, or the mechanical work of Eq. 12 "
                         f"(T-RRT's, its only one); default {DEFAULT_OBJECTIVE} for the DP")


def _units_option(sp):
    sp.add_argument("--compliance-units", choices=COMPLIANCE_UNITS, metavar="TORQUE/DEFLECTION",
                    help="reading of the compliance tables (Tables 1-2): " + ", ".join(COMPLIANCE_UNITS)
                         + " (default: the resource's, N.mm/deg for the bundled robot)")


def _configuration_option(sp):
    sp.add_argument("--configuration", type=int, choices=range(8), metavar="0..7",
                    help="KUKA Status of the IK branch (default: the task's)")


def _toolpath_group(sp, robots: str = "bundled robot or robot folder"):
    """The options of what a CAM toolpath does not state (read by :func:`_toolpath_options`)."""
    from stiffmill.core.force import MATERIALS

    tp = sp.add_argument_group("toolpath tasks", "what a CAM toolpath does not state")
    tp.add_argument("--process", metavar="FILE.json",
                    help="a stiffmill.process/1 file with the values below (the options given here override it)")
    tp.add_argument("--robot", help=f"{robots} (default kuka_kr270_r2700_ultra)")
    tp.add_argument("--part-frame", metavar="X,Y,Z,A,B,C",
                    help="the toolpath's origin in the robot's world: mm and deg (KUKA A, B, C)")
    tp.add_argument("--depth-mm", type=float, help="depth of cut a_p (mm)")
    tp.add_argument("--width-mm", type=float, help="width of cut a_e (mm; default: a full slot)")
    tp.add_argument("--teeth", type=int, help="teeth of the cutter")
    tp.add_argument("--material", help="work material, one of the force model's (core.force.MATERIALS: "
                                       f"{', '.join(sorted(MATERIALS))}; default S235JR)")
    tp.add_argument("--spindle-rpm", type=float, help="spindle speed (default: the toolpath's)")
    tp.add_argument("--tool-diameter-mm", type=float, help="cutter diameter (default: the toolpath's)")
    tp.add_argument("--units", choices=["mm", "inch"], help="length unit of a toolpath that does not state it")
    tp.add_argument("--rapid-mm-s", type=float, help="speed of the linking moves between cuts (default 250)")
    tp.add_argument("--feed-mm-min", type=float,
                    help="the feed of all moves of a CSV point list without a feed column (mm/min)")


def _collision_options(sp) -> None:
    """--clearance-mm and --no-collisions, the same for ``plan`` and ``request``."""
    sp.add_argument("--clearance-mm", type=float, default=DEFAULT_CLEARANCE_MM,
                    help="distance every robot and tool part keeps from the cell's obstacles (table, fixtures, "
                         f"workpiece; default {DEFAULT_CLEARANCE_MM:g} mm); robot parts may not touch")
    sp.add_argument("--no-collisions", action="store_true", help="do not check collisions")


def _post_group(sp) -> None:
    """The robot program's options on ``plan`` (:class:`stiffmill.adapters.post.PostOptions`; the rest keep
    their defaults)."""
    from stiffmill.adapters.post import MOTIONS, POSTS, PostOptions

    d = PostOptions()
    g = sp.add_argument_group("robot program", "the post-processor and the options that matter most "
                                               "(README: 'The robot program')")
    g.add_argument("--post", choices=list(POSTS), default="krl", help="post-processor (default krl: KUKA KSS 8.x)")
    g.add_argument("--tool-no", type=int, default=d.tool_no, help=f"TOOL_DATA number (default {d.tool_no})")
    g.add_argument("--base-no", type=int, default=d.base_no,
                   help=f"BASE_DATA number: the part frame (default {d.base_no})")
    g.add_argument("--load-no", type=int, default=None, help="LOAD_DATA number (default: the tool's)")
    g.add_argument("--post-data", choices=["numbered", "program"], default=d.data,
                   help="numbered: select the controller's TOOL/BASE/LOAD_DATA, stiffmill's values as comments "
                        "(default); program: assign stiffmill's values in the program")
    g.add_argument("--spindle-hook", default="none", metavar="output:N|analog:N:RPM|sub:ON,OFF,WAIT|none",
                   help="how the program switches the spindle: a digital output, an analogue output with the rpm "
                        "at full scale, the cell's subroutines (on(rpm), off(), wait()), or none: a HALT for the "
                        "operator (default none)")
    g.add_argument("--spindle-wait-s", type=float, default=d.spindle_wait_s,
                   help=f"seconds for the spindle to reach its speed (default {d.spindle_wait_s:g})")
    g.add_argument("--coolant-output", type=int, default=None, help="digital output of the coolant (default: none)")
    g.add_argument("--motion", choices=list(MOTIONS), default=d.motion,
                   help="spline: SPLINE blocks of SPL segments (default); lin: LIN with C_DIS")
    g.add_argument("--approximation-mm", type=float, default=None,
                   help=f"$APO.CDIS (default: {d.approximation_fraction:g} x the median point spacing)")
    g.add_argument("--safe-height-mm", type=float, default=d.safe_height_mm,
                   help=f"approach and retract height along the tool axis (default {d.safe_height_mm:g} mm)")
    g.add_argument("--plunge-mm", type=float, default=d.plunge_mm,
                   help=f"the last stretch of the approach at the plunge feed (default {d.plunge_mm:g} mm)")
    g.add_argument("--ptp-vel-pct", type=float, default=d.ptp_vel_pct,
                   help=f"PTP speed, %% of each axis's maximum (default {d.ptp_vel_pct:g})")


def _post_options(args):
    """The command line's :class:`~stiffmill.adapters.post.PostOptions`; a bad value names its flag."""
    from stiffmill.adapters.post import PostOptions, SpindleHook

    try:
        return PostOptions(tool_no=args.tool_no, base_no=args.base_no, load_no=args.load_no, data=args.post_data,
                           spindle=SpindleHook.parse(args.spindle_hook), spindle_wait_s=args.spindle_wait_s,
                           coolant_output=args.coolant_output, motion=args.motion,
                           approximation_mm=args.approximation_mm, safe_height_mm=args.safe_height_mm,
                           plunge_mm=args.plunge_mm, ptp_vel_pct=args.ptp_vel_pct)
    except InputError as exc:
        flag = "--spindle-hook" if exc.field.startswith("spindle hook") else \
            "--post-data" if exc.field == "data" else "--" + exc.field.replace("_", "-")
        raise InputError(flag, exc.value, exc.problem) from None


def _compensate_option(sp) -> None:
    sp.add_argument("--compensate", action="store_true",
                    help="program each pose shifted against its predicted deviation (iterated until the loaded "
                         "robot's predicted landing stops moving); plan.json gets both poses and the residual")


def build_parser() -> argparse.ArgumentParser:
    from stiffmill.plugin.worker import DEFAULT_MAX_STATES

    p = argparse.ArgumentParser(prog="stiffmill", description="Stiffness-optimal motion for robotic milling.",
                                epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)

    def common(sp):
        sp.add_argument("task", help="task file: an AML project (.aml, or zipped as .amlx/.zip), a CAM toolpath "
                                     "(APT CL .cl/.apt/.cls, G-code .nc/.ngc/.gcode/.tap, points .csv) or a "
                                     "stiffmill task (.json)")
        _units_option(sp)
        _configuration_option(sp)
        _toolpath_group(sp)

    d = sub.add_parser("demo", help="evaluate and summarise the state-cost map of a task")
    common(d)
    d.add_argument("--k-step", type=float, default=1.0, help="grid step in k (default 1)")
    d.add_argument("--dalpha-step-deg", type=float, default=1.0, help="grid step in delta-alpha (default 1 deg)")
    d.set_defaults(func=cmd_demo)

    sv = sub.add_parser("serve", help="run the planner service over Zenoh (loopback only by default)")
    sv.add_argument("--config", help="a Zenoh JSON5 config file replacing the loopback-only default")
    sv.add_argument("--listen", action="append", help="endpoint to listen on (default tcp/127.0.0.1:7447)")
    sv.add_argument("--connect", action="append", help="endpoint to connect to (e.g. a router)")
    sv.add_argument("--workers", type=int, default=1, help="planning processes (default 1)")
    sv.add_argument("--queue", type=int, default=4, help="requests waiting per worker before BUSY (default 4)")
    sv.add_argument("--max-states", type=int, default=DEFAULT_MAX_STATES,
                    help="most (k, delta-alpha) grid states one request may ask for: (k_max/k_step + 1) x "
                         f"(delta-alpha range/dalpha_step + 1); BAD_REQUEST beyond (default {DEFAULT_MAX_STATES})")
    sv.set_defaults(func=cmd_serve)

    pc = sub.add_parser("place", help="search where to put the part: each placement planned in full, coarse to fine")
    common(pc)
    pc.add_argument("--region", required=True, metavar="X0:X1,Y0:Y1[,Z0:Z1]",
                    help="offsets of the part from where the project puts it (mm, world)")
    pc.add_argument("--rotations", default="0", metavar="DEG,...",
                    help="turns of the part about the vertical through its centre to try (deg; default 0)")
    pc.add_argument("--step-mm", type=float, default=100.0, help="the coarse grid's step (mm; default 100)")
    pc.add_argument("--levels", type=int, default=2, help="refinement levels at half the step each (default 2)")
    pc.add_argument("--refine", type=int, default=3, help="best cells refined per level (default 3)")
    pc.add_argument("--workers", type=int, default=2, help="local planning processes (default 2)")
    pc.add_argument("--connect", action="append",
                    help="plan the candidates on the planner service at this endpoint (e.g. tcp/127.0.0.1:7447) "
                         "instead of locally, spread over all its workers")
    _objective_option(pc)
    pc.add_argument("--seed", type=int, default=1)
    pc.add_argument("--k-step", type=float, default=None, help="planning grid step in k (default: the product's)")
    pc.add_argument("--search-dalpha-step-deg", type=float, default=5.0,
                    help="delta-alpha step of the candidates' plans (default 5 deg; the best is planned at 1 deg)")
    _collision_options(pc)
    pc.add_argument("--out", required=True)
    pc.set_defaults(func=cmd_place)

    ro = sub.add_parser("router", help="run a Zenoh router (for workers on several machines)")
    ro.add_argument("--config")
    ro.add_argument("--listen", action="append")
    ro.add_argument("--connect", action="append")
    ro.set_defaults(func=cmd_router)

    rq = sub.add_parser("request", help="ask the planner service for a plan and write the same outputs as plan",
                        epilog=REQUEST_EXIT, formatter_class=argparse.RawDescriptionHelpFormatter)
    rq.add_argument("task", help="an AML project (sent zipped with its files), a .zip/.amlx, a JSON task, or a CAM "
                                 "toolpath (APT CL .cl/.apt/.cls, G-code .nc/.ngc/.gcode/.tap, points .csv; sent "
                                 "as text with the toolpath options below)")
    rq.add_argument("--connect", action="append", help="service endpoint (default tcp/127.0.0.1:7447)")
    rq.add_argument("--config")
    rq.add_argument("--out", required=True)
    rq.add_argument("--planner", choices=["dp", "trrt"], default="dp")
    _objective_option(rq)
    rq.add_argument("--seed", type=int, default=1)
    rq.add_argument("--time-limit", type=float, default=10.0)
    rq.add_argument("--k-step", type=float, default=None,
                    help="grid step in k (default: the service's, 1 on edge tasks, 4 mm of cut on toolpaths)")
    rq.add_argument("--dalpha-step-deg", type=float, default=None,
                    help="grid step in delta-alpha (default: the service's, 1 deg)")
    _units_option(rq)
    _configuration_option(rq)
    _toolpath_group(rq, "a robot bundled with the service")
    _collision_options(rq)
    _compensate_option(rq)
    rq.add_argument("--timeout", type=float, default=120.0, help="seconds to wait for the plan (default 120)")
    rq.set_defaults(func=cmd_request)

    fm = sub.add_parser("fmu", help="package the project's robot compliance model, or a planned path, as an FMU (C, no Python inside)")
    fm.add_argument("task", nargs="?", help="an AML project (.aml) or a stiffmill task (.json): its compliance FMU")
    fm.add_argument("-o", "--out", required=True, help="the .fmu file to write")
    fm.add_argument("--fmi", type=int, choices=[2, 3], default=2, help="FMI version (default 2)")
    fm.add_argument("--plan", help="a plan.json: write its planned path as a Co-Simulation FMU instead")
    fm.add_argument("--ssp", help="with a project and --plan: also write this .ssp wiring the path FMU to the compliance FMU")
    fm.add_argument("--turn-deg-s", type=float, default=10.0,
                    help="with --plan: the spindle-heading rate of a turn in place at a stop (deg/s, default 10)")
    _units_option(fm)
    fm.set_defaults(func=cmd_fmu)

    ins = sub.add_parser("inspect", help="print the PPR structure of any CAEX/AML file")
    ins.add_argument("file")
    ins.set_defaults(func=cmd_inspect)

    ex = sub.add_parser("export", help="write a task as a CAEX 3.0 AML project")
    ex.add_argument("task", help="task file (.aml or .json)")
    ex.add_argument("--out", "-o", required=True, help="output folder")
    ex.add_argument("--name", default="project", help="base name of the files (default: project)")
    ex.set_defaults(func=cmd_export)

    pl = sub.add_parser("plan", help="plan the stiffest motion of a task; write plan.json, joints.csv, KRL, plots")
    common(pl)
    pl.add_argument("--out", required=True, help="output folder (created; files in it are replaced whole)")
    pl.add_argument("--planner", choices=["dp", "trrt"], default="dp")
    _objective_option(pl)
    pl.add_argument("--seed", type=int, default=1)
    pl.add_argument("--time-limit", type=float, default=10.0, help="T-RRT time limit in s (default 10)")
    pl.add_argument("--k-step", type=float, default=None,
                    help="planning grid step in k (default: 1 on edge tasks; 4 mm of cut on toolpaths)")
    pl.add_argument("--dalpha-step-deg", type=float, default=1.0, help="planning grid step in delta-alpha (default 1 deg)")
    pl.add_argument("--exact-dalpha-step-deg", type=float, default=None,
                    help="evaluate the state cost exactly every this many deg and interpolate between (default: "
                         "every grid step on edge tasks, 12 deg on toolpaths)")
    _collision_options(pl)
    _compensate_option(pl)
    _post_group(pl)
    pl.set_defaults(func=cmd_plan)

    s = sub.add_parser("state", help="evaluate one state (k, delta-alpha) in detail")
    common(s)
    s.add_argument("--k", type=float, required=True)
    s.add_argument("--dalpha-deg", type=float, required=True)
    s.set_defaults(func=cmd_state)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        rc = args.func(args)
        sys.stdout.flush()  # a block-buffered stdout's last write fails here, not after main() returned
        return rc
    except StiffmillError as exc:
        print(f"stiffmill: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader of our output went away (`| head`): as a Unix tool does, quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit's flush
        return 141
    except OSError as exc:
        print(f"stiffmill: error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("stiffmill: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
