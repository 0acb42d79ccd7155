"""A plan's output files: drawn from the :class:`~stiffmill.core.planning.plan.Plan`, written all or nothing.

:func:`plan_files` makes them by name (the same for ``stiffmill plan`` and for the planner service, which
sends them zipped: :func:`pack_files` / :func:`unpack_files`); :func:`write_outputs` writes every file
first into a temporary folder next to the target and only when all are complete moves them into place
(each move atomic), so an existing output is never left half-overwritten.
"""
from __future__ import annotations

import io
import os
import re
import shutil
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from stiffmill.core.errors import InputError
from stiffmill.core.planning.plan import Plan
from stiffmill.core.product import ProductModel

from .plan_json import plan_json_text
from .units import m_to_mm, rad_to_deg

__all__ = ["program_name", "joints_csv", "costmap_npz", "plan_files", "write_outputs", "pack_files", "unpack_files",
           "OUTPUT_LIMIT_BYTES"]

OUTPUT_LIMIT_BYTES = 256 * 2 ** 20  # what unpack_files accepts in all; a square plan's files are ~3 MB
_MAX_FILES = 32


def program_name(task_path: str | Path) -> str:
    """The name of a task file's program and its .src/.dat files: its stem in letters, digits, _ and -
    (at most 64), the same for ``stiffmill plan`` and ``stiffmill request``."""
    name = re.sub(r"[^A-Za-z0-9_-]", "_", Path(task_path).stem)[:64]
    return name if name.strip("_") else "stiffmill"


def path_time_s(plan: Plan) -> np.ndarray:
    """(N,) time from the start (s) at each sample: the feed's on cuts, the longer of the rapid and what the
    joints need on a link between toolpath segments (as planned: the KRL program's retract, approach and
    plunge around it add their own time); turns in place at corner stops count no time here."""
    p, prod = plan.path, plan.task.product
    if p.k.size < 2:
        return np.zeros(p.k.size)
    dt = np.diff(p.k) * prod.seconds_per_k(p.k[1:], plan.task.process.cutting.feed_rate_m_s)
    dt[np.diff(p.k) == 0] = 0.0
    for k_next, _, joints_s, _ in p.links:
        i = int(np.searchsorted(p.k, k_next)) - 1
        if 0 <= i < dt.size:
            dt[i] = joints_s
    return np.concatenate([[0.0], np.cumsum(dt)])


def joints_csv(plan: Plan) -> str:
    """One row per path sample: k, delta-alpha, A1..A6 (deg), state cost and deviation (mm), the time from
    the start (s), the TCP's path length from the start (mm), with compensation the commanded joints
    ``A1_commanded_deg``..``A6_commanded_deg`` (those the robot program moves to; ``A1_deg``.. stay the
    planned, nominal ones), and on a toolpath the operation; empty cells where a value is not defined (an
    unreachable sample)."""
    p, prod = plan.path, plan.task.product
    toolpath = not isinstance(prod, ProductModel)
    comp = plan.compensation
    head = ("k,dalpha_deg,A1_deg,A2_deg,A3_deg,A4_deg,A5_deg,A6_deg,cost_mm,dx_mm,dy_mm,dz_mm,time_s,path_mm"
            + ("".join(f",A{j}_commanded_deg" for j in range(1, 7)) if comp is not None else "")
            + (",operation" if toolpath else "") + "\n")
    tcp_mm = m_to_mm(p.tcp_frames[:, :3, 3])
    path_mm = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(tcp_mm, axis=0), axis=1))])
    table = np.column_stack([rad_to_deg(p.dalpha), rad_to_deg(p.q), p.cost_mm, m_to_mm(p.deviation_m),
                             path_time_s(plan), path_mm] + ([rad_to_deg(comp.q)] if comp is not None else []))
    ops = ([prod.toolpath.segments[m].operation.replace(",", " ") for m in prod.edge_index(p.k).tolist()]
           if toolpath else None)
    return head + _csv_rows(np.asarray(p.k, dtype=float), table, ops, "%.6f" if toolpath else "%.6g")


def _csv_rows(k: np.ndarray, table: np.ndarray, ops: list[str] | None, k_fmt: str) -> str:
    """Rows ``k,<table's cells as %.6f, empty where nan>[,op]``: the text of ``np.savetxt(fmt="%.6f")`` with
    its nans blanked, in one ``%``-format over the whole table (savetxt formats row by row)."""
    n, m = table.shape
    if n == 0:
        return ""
    cells = np.empty((n, m + 1 + (ops is not None)), dtype=object)
    cells[:, 0] = k.tolist()
    cells[:, 1:m + 1] = table
    if ops is not None:
        cells[:, m + 1] = ops
    tail = ",%s\n" if ops is not None else "\n"
    rows = [",".join([k_fmt] + ["%.6f"] * m) + tail] * n
    blank = np.zeros(cells.shape, dtype=bool)  # unreachable samples: their undefined cells empty
    blank[:, 1:m + 1] = np.isnan(table)
    for i in np.flatnonzero(blank.any(axis=1)).tolist():
        rows[i] = ",".join([k_fmt] + ["" if b else "%.6f" for b in blank[i, 1:m + 1].tolist()]) + tail
    return "".join(rows) % tuple(cells[~blank].tolist())


def costmap_npz(plan: Plan) -> bytes:
    """The planning grid as a NumPy ``.npz``: ``k`` (nk,), ``dalpha_deg`` (na,), ``state_cost_mm``
    (nk, na, float32; nan where invalid), ``validity`` (nk, na; :class:`~stiffmill.core.planning.rmp.Validity`
    codes), and each drawn path as ``<name>_k`` / ``<name>_dalpha_deg`` (planned, delta_alpha_zero,
    constant_heading where there is one). ``np.load`` reads it without pickles."""
    g = plan.grid
    # single precision, uncompressed: a toolpath's grid is millions of states (compressing 60 MB took 1.4 s)
    arrays = {"k": g.k, "dalpha_deg": rad_to_deg(g.dalpha), "state_cost_mm": g.cost_mm.astype(np.float32),
              "validity": np.asarray(g.validity, dtype=np.int8)}
    paths = {"planned": plan.path, **{n: p for n, p in plan.baselines.items() if n != "input_orientation"}}
    for name, path in paths.items():
        if path is not None:
            arrays[f"{name}_k"], arrays[f"{name}_dalpha_deg"] = path.k, rad_to_deg(path.dalpha)
    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in arrays.items()})
    return buf.getvalue()


def plan_files(plan: Plan, name: str = "stiffmill", timings: dict | None = None,
               warnings: list[str] | None = None, parallel: bool = False, post: str = "krl",
               post_options=None, standby=None) -> dict[str, str | bytes]:
    """All outputs of a plan by file name: plan.json (with ``timings`` added and the import's
    ``warnings``), joints.csv, the robot program of post-processor ``post`` with ``post_options``
    (:func:`~.post.post_program`; KRL: ``<name>.src``/``.dat``), costmap.npz and the pictures
    (cell.png and cell.html where the robot has collision shapes). ``parallel`` draws the pictures in a forked child
    while the rest is written, ``standby`` in that :class:`~.background.Standby`'s child (made ready by
    :func:`prepare_pictures` beforehand); the same files."""
    from .background import Standby
    from .post import post_program

    program = post_program(plan, name, post, post_options)  # first: a bad option fails before any drawing
    if standby is None and parallel:
        standby = Standby(lambda: None)
    pictures = (lambda: _pictures(plan)) if standby is None else standby.run(_pictures, _for_pictures(plan))
    try:
        files: dict[str, str | bytes] = {
            "plan.json": plan_json_text(plan, timings, warnings=warnings), "joints.csv": joints_csv(plan),
            **program, "costmap.npz": costmap_npz(plan)}
    except BaseException:
        getattr(pictures, "abandon", lambda: None)()  # no child left drawing for nobody
        raise
    files.update(pictures())
    return files


def prepare_pictures() -> None:
    """The imports of the pictures (matplotlib's take 0.7 s): what a :class:`~.background.Standby` child
    runs while the caller reads and plans."""
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401

    from . import cell_html, cell_plot, plots  # noqa: F401


def _for_pictures(plan: Plan) -> Plan:
    """The plan without its grid's joint values (the pictures do not draw them; most of what a
    :class:`~.background.Standby` child would be sent)."""
    from dataclasses import replace

    return replace(plan, grid=replace(plan.grid, q=plan.grid.q[:0], q_exact=None))


def _pictures(plan: Plan) -> dict[str, str | bytes]:
    """The pictures: the cost map, the deviations, and where the robot has collision shapes the cell
    (cell.png, and cell.html: the motion in 3-D in a browser)."""
    from .cell_html import cell_html
    from .cell_plot import cell_png
    from .plots import costmap_png, deviation_png

    files: dict[str, str | bytes] = {"costmap.png": costmap_png(plan), "deviation.png": deviation_png(plan)}
    cell = cell_png(plan)
    if cell is not None:
        files["cell.png"] = cell
    page = cell_html(plan)
    if page is not None:
        files["cell.html"] = page
    return files


def _plain(name: str) -> str:
    if not name or Path(name).name != name or name in (".", ".."):
        raise InputError("output name", name, "must be a plain file name")
    return name


def write_outputs(files: dict[str, str | bytes], out_dir: str | Path) -> list[Path]:
    """Write ``{name: content}`` into ``out_dir`` (created if needed), all or nothing."""
    for name in files:
        _plain(name)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError("--out", str(out), "exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".stiffmill-", dir=out))
    try:
        for name, content in files.items():
            mode = "wb" if isinstance(content, bytes) else "w"
            with open(tmp / name, mode, **({} if mode == "wb" else {"encoding": "utf-8", "newline": ""})) as f:
                f.write(content)
                f.flush()
                os.fsync(f.fileno())
        written = []
        for name in files:
            os.replace(tmp / name, out / name)
            written.append(out / name)
        return written
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def pack_files(files: dict[str, str | bytes]) -> bytes:
    """Output files as one zip (text as UTF-8; the PNGs and the npz stored, they are compressed already)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for name, content in files.items():
            data = content.encode("utf-8") if isinstance(content, str) else content
            packed = name.endswith((".png", ".npz"))
            z.writestr(_plain(name), data, zipfile.ZIP_STORED if packed else zipfile.ZIP_DEFLATED)
    return buf.getvalue()


def unpack_files(data: bytes, limit_bytes: int = OUTPUT_LIMIT_BYTES) -> dict[str, bytes]:
    """The files of :func:`pack_files`' zip by name, as bytes. Raises ValueError naming what is wrong when
    the zip is broken, holds anything but plain file names, or unpacks to more than ``limit_bytes``."""
    try:
        z = zipfile.ZipFile(io.BytesIO(data))
    except zipfile.BadZipFile as exc:
        raise ValueError(f"the outputs are not a zip: {exc}") from None
    with z:
        infos = z.infolist()
        if len(infos) > _MAX_FILES:
            raise ValueError(f"the outputs hold {len(infos)} files, more than {_MAX_FILES}")
        files: dict[str, bytes] = {}
        total = 0
        for info in infos:
            name = info.filename
            if not name or Path(name).name != name or name in (".", "..") or name in files:
                raise ValueError(f"the outputs hold a member {name!r}, which is no plain file name or a repeat")
            try:
                with z.open(info) as f:  # read at most the limit, whatever the header claims
                    content = f.read(limit_bytes - total + 1)
            except (zipfile.BadZipFile, EOFError, OSError) as exc:
                raise ValueError(f"the outputs' member {name} is broken: {exc}") from None
            total += len(content)
            if total > limit_bytes:
                raise ValueError(f"the outputs unpack to more than {limit_bytes} bytes")
            files[name] = content
    return files
