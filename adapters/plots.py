"""Pictures of a plan: the RMP cost map with the planned path and the baselines (seed Figures 11 and 13),
and the TCP deviations along the path (seed Figure 14). PNG bytes, drawn from the
:class:`~stiffmill.core.planning.plan.Plan` with matplotlib's object API (no pyplot state, Agg canvas)."""
from __future__ import annotations

import functools
import math
import struct
import zlib

import numpy as np

from stiffmill.core.planning.path import EvaluatedPath
from stiffmill.core.planning.plan import Plan
from stiffmill.core.planning.rmp import Validity
from stiffmill.core.product import ProductModel

from .units import m_to_mm, rad_to_deg

__all__ = ["costmap_png", "deviation_png"]


def _figure(width_in: float, height_in: float):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=110)
    _canvas_class()(fig)
    return fig


def text_at_once() -> bool:
    """Whether the pictures draw their texts a string at a time (:func:`_renderer_class`): on the
    matplotlib release that renderer's shortcuts were checked against (3.11; it reaches into
    RendererAgg's own font handling), else matplotlib's own way."""
    import matplotlib

    return tuple(int(x) for x in matplotlib.__version__.split(".")[:2]) == (3, 11)


@functools.cache
def _canvas_class():
    """FigureCanvasAgg drawing on a :func:`_renderer_class` renderer (:func:`text_at_once`), else
    FigureCanvasAgg itself."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    if not text_at_once():
        return FigureCanvasAgg

    class Canvas(FigureCanvasAgg):
        def get_renderer(self):  # FigureCanvasAgg's, with the renderer below
            w, h = self.get_width_height(physical=True)
            key = w, h, self.figure.dpi
            if self._lastKey != key:
                self.renderer = _renderer_class()(w, h, self.figure.dpi)
                self._lastKey = key
            return self.renderer

    return Canvas


@functools.cache
def _renderer_class():
    """RendererAgg drawing each string as one bitmap, laid out once, as matplotlib did up to 3.10.

    matplotlib 3.11 draws text glyph by glyph from Python (a transform, a FreeType render and a blit
    each: three to ten times its own string-at-once ``set_text`` + ``draw_glyphs_to_bitmap``) after laying
    the string out again, and reads the font's tables at every layout of a text. Here the bitmap made
    when a string is measured is kept (per renderer, that is per picture) and drawn at the whole pixel
    nearest its place, as up to 3.10 (3.11 places a string to the 1/64 pixel: the same glyphs, up to half
    a pixel apart); the table figures are read once per font and size. Mathtext, TeX, aliased text and
    text with font features or a language take matplotlib's own way."""
    from matplotlib.backends.backend_agg import RendererAgg, get_hinting_flag
    from matplotlib.font_manager import fontManager, get_font

    class Renderer(RendererAgg):
        def __init__(self, width, height, dpi):
            super().__init__(width, height, dpi)
            self._strings: dict = {}

        def _string(self, s, prop):
            """(width, height, descent) in pixels, the string's bitmap and its offset (26.6)."""
            key = (s, hash(prop), get_hinting_flag())
            got = self._strings.get(key)
            if got is None:
                font = self._prepare_font(prop)
                font.set_text(s, 0.0, flags=get_hinting_flag())
                w, h = font.get_width_height()
                d = font.get_descent()
                font.draw_glyphs_to_bitmap(antialiased=True)
                got = self._strings[key] = (w / 64.0, h / 64.0, d / 64.0, np.array(font.get_image()),
                                            font.get_bitmap_offset())
            return got

        def get_text_width_height_descent(self, s, prop, ismath):
            if ismath:
                return super().get_text_width_height_descent(s, prop, ismath)
            return self._string(s, prop)[:3]  # RendererAgg's figures, from the same set_text

        def draw_text(self, gc, x, y, s, prop, angle, ismath=False, mtext=None):
            if ismath or not gc.get_antialiased() or mtext is not None and (
                    getattr(mtext, "get_fontfeatures", lambda: None)() or getattr(mtext, "get_language", lambda: None)()):
                return super().draw_text(gc, x, y, s, prop, angle, ismath=ismath, mtext=mtext)
            _, _, d, image, (xo, yo) = self._string(s, prop)
            # matplotlib 3.10's placement: the bitmap's left at the whole pixel nearest the ink's, its
            # bottom a pixel below the descent, both along the text
            xo, yo, d = xo / 64.0, yo / 64.0, d + 1
            cos, sin = math.cos(math.radians(angle)), math.sin(math.radians(angle))
            self._renderer.draw_text_image(image, round(x + xo * cos - yo * sin + d * sin),
                                           round(y - xo * sin - yo * cos + d * cos), angle, gc)

        def _get_font_height_metrics(self, prop):
            """(least ascent, least descent, line gap) in pixels: what matplotlib 3.11's
            ``Text._get_layout`` reads from the font's OS/2 or hhea table when the renderer has not."""
            key = ("height metrics", hash(prop), self.dpi)
            got = self._strings.get(key)
            if got is None:
                font = get_font(fontManager._find_fonts_by_props(prop))
                got = (None, None, None)  # no table: Text measures "lp"
                for table, gap, ascent, descent in (("OS/2", "sTypoLineGap", "sTypoAscender", "sTypoDescender"),
                                                    ("hhea", "lineGap", "ascent", "descent")):
                    values = font.get_sfnt_table(table)
                    if values is not None:
                        scale = 1 / font.get_sfnt_table("head")["unitsPerEm"] * prop.get_size_in_points() * self.dpi / 72
                        got = (values[ascent] * scale, -values[descent] * scale, values[gap] * scale)
                        break
                self._strings[key] = got
            return got

    return Renderer


def _chunk(tag: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))


def _png(fig) -> bytes:
    """The figure as PNG, as ``savefig`` writes it (RGBA, the resolution and matplotlib's Software entry):
    drawn on its canvas, each row after the first as its difference from the row above (PNG's "up"
    filter, exact and vectorised), deflated at zlib's fast level 1. Pillow's row by row filter choice
    took as long again as the deflate, for a larger file."""
    import matplotlib

    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())
    h, w = rgba.shape[:2]
    rows = rgba.reshape(h, 4 * w)
    filtered = np.empty((h, 1 + 4 * w), dtype=np.uint8)  # each row: its filter type, then its bytes
    filtered[:, 0] = 2  # up
    filtered[0, 1:] = rows[0]
    np.subtract(rows[1:], rows[:-1], out=filtered[1:, 1:])  # modulo 256, as PNG's filter
    ppm = int(fig.dpi / 0.0254 + 0.5)
    software = f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/".encode("latin-1")
    return b"".join((b"\x89PNG\r\n\x1a\n",
                     _chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0)),  # 8-bit RGBA
                     _chunk(b"tEXt", b"Software\0" + software),
                     _chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1)),  # pixels per metre
                     _chunk(b"IDAT", zlib.compress(filtered, 1)),
                     _chunk(b"IEND", b"")))


def _thin(x, y, columns: int):
    """A long line (a toolpath's tens of thousands of samples) as the picture's pixels show it: in each of
    ``columns`` bins of x (the axes' width in pixels), the samples at its least and greatest y in their
    order, each bin's first and last, and the ends of every gap (nan); short lines are returned whole."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.size <= 4 * columns:
        return x, y
    span = np.nanmax(x) - np.nanmin(x)
    col = np.floor((x - np.nanmin(x)) / (span if span > 0 else 1.0) * columns)
    gap = np.isnan(y) | np.isnan(col)
    run = np.concatenate([[0], np.cumsum((col[1:] != col[:-1]) | (gap[1:] != gap[:-1]))])  # bins, gaps apart
    keep = np.zeros(x.size, dtype=bool)
    change = np.flatnonzero(run[1:] != run[:-1])
    keep[[0, -1]] = True
    keep[change] = keep[change + 1] = True
    starts = np.concatenate([[0], change + 1])
    for extreme in (np.fmin, np.fmax):  # each run's first sample at its least and at its greatest y
        hit = np.flatnonzero(y == extreme.reduceat(y, starts)[run])  # none in a gap
        keep[hit[np.concatenate([[True], run[hit][1:] != run[hit][:-1]])[:hit.size]]] = True
    return x[keep], y[keep]


def _wrap_breaks(k, a_deg):
    """Insert gaps (a nan at the next sample's k) where delta-alpha wraps around +-180 so lines do not
    cross the picture."""
    k, a = np.asarray(k, dtype=float), np.asarray(a_deg, dtype=float)
    jumps = np.flatnonzero(np.abs(np.diff(a)) > 180)
    return np.insert(k, jumps + 1, k[jumps + 1]), np.insert(a, jumps + 1, np.nan)


def _line(ax, x, y, **style):
    """``ax.plot`` of a line thinned to the axes' pixels."""
    return ax.plot(*_thin(x, y, int(ax.bbox.width)), **style)


def _corners(ax, plan: Plan) -> None:
    """Lines at the corners of the edges, or at the links between toolpath segments (at most 200)."""
    ck = np.asarray(plan.task.product.corner_k, dtype=float)
    _vertical_lines(ax, ck[:: max(1, ck.size // 200)])


def _operations(ax, plan: Plan) -> None:
    """A toolpath's operation names along the top of the axes, each at the k where it starts, written
    upwards; of several that start within a few pixels, the first."""
    prod = plan.task.product
    tp = getattr(prod, "toolpath", None)
    if tp is None:
        return
    ops = [s.operation for s in tp.segments]
    k0, k1 = ax.get_xlim()
    px = ax.bbox.width / (k1 - k0) if k1 > k0 else 0.0
    last = -math.inf
    for m in [0] + [m for m in range(1, len(ops)) if ops[m] != ops[m - 1]]:
        k = float(prod.segment_k[m, 0])
        if (k - k0) * px - last < 9:  # a label's height at 6 pt, and some
            continue
        last = (k - k0) * px
        name = ops[m] if len(ops[m]) <= 28 else ops[m][:27] + "\u2026"
        ax.text(k, 0.985, name, transform=ax.get_xaxis_transform(), rotation=90, ha="left", va="top", fontsize=6,
                parse_math=False,  # a name is the file's text: '$' is no mathtext
                color="0.1", clip_on=True, zorder=3, bbox=dict(boxstyle="square,pad=0.15", fc="white", ec="none", alpha=0.75))


def _vertical_lines(ax, k) -> None:
    """Thin lines across the axes at ``k`` as ``axvline`` draws them, in one collection (not an artist each)."""
    from matplotlib.collections import LineCollection

    lines = LineCollection([[(x, 0.0), (x, 1.0)] for x in np.asarray(k, dtype=float).tolist()], colors="k",
                           linewidths=0.6, alpha=0.5, transform=ax.get_xaxis_transform(), zorder=2)
    ax.add_collection(lines, autolim=False)  # x in data, y across the axes; the k range is the lines'


def _pixels(cost: np.ndarray, ax) -> np.ndarray:
    """The grid's rows (k) that ``imshow``'s nearest resampling shows in the axes' pixel columns, when there
    are more rows than pixels (a toolpath's thousands): the row under each column's centre, the lower one
    where the centre falls on the edge between two (as Agg picks), without handing it the whole grid."""
    width = int(np.ceil(ax.bbox.width - 1e-6))  # the image's width in pixels (836.0000000000001 is 836)
    n = cost.shape[0]
    if n <= width:
        return cost
    return cost[((2 * np.arange(width) + 1) * n - 1) // (2 * width)]


def _state_costs(ax, cost: np.ndarray, extent, cmap, lo: float, hi: float):
    """``imshow`` of the costs (their rows the delta-alpha, nan and infinities "bad") in ``cmap`` from
    ``lo`` to ``hi``; returns what the colour bar reads. The colours are looked up here and the image
    handed over as RGBA bytes: the same pixels as imshow's own scaling, resampling and look-up of the
    floats, which costs several times as much."""
    if not np.isfinite(lo):  # no valid state: imshow's own scaling of nothing
        return ax.imshow(np.ma.masked_invalid(cost), origin="lower", aspect="auto", cmap=cmap, extent=extent,
                         interpolation="nearest")
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    scale = ScalarMappable(norm=Normalize(vmin=float(lo), vmax=float(hi)), cmap=cmap)
    if np.isinf(cost).any():  # nan is "bad" as a masked cost is; an infinity would be the end colour
        cost = np.where(np.isinf(cost), np.nan, cost)
    ax.imshow(scale.to_rgba(cost, bytes=True), origin="lower", aspect="auto", extent=extent, interpolation="nearest")
    return scale


def _k_label(plan: Plan) -> str:
    return "k (product DoF)" if isinstance(plan.task.product, ProductModel) else "k: path length along the cut (mm)"


def _reference(plan: Plan) -> tuple[str, EvaluatedPath]:
    """The headline baseline: the best constant heading, delta-alpha = 0 where there is none."""
    ch = plan.baselines.get("constant_heading")
    return ("constant heading", ch) if ch is not None else ("delta-alpha = 0", plan.baseline)


def costmap_png(plan: Plan) -> bytes:
    """The grid's state cost with the planned path, delta-alpha = 0 and the best constant heading."""
    from matplotlib import colormaps

    g = plan.grid
    a_deg = rad_to_deg(g.dalpha)
    fig = _figure(10, 5.2)
    ax = fig.add_axes((0.07, 0.11, 0.76, 0.8))
    cax = fig.add_axes((0.85, 0.11, 0.02, 0.8))
    cmap = colormaps["viridis"].with_extremes(bad="0.75")
    lo, hi = np.fmin.reduce(g.cost_mm, axis=None), np.fmax.reduce(g.cost_mm, axis=None)  # nan only if all are
    im = _state_costs(ax, _pixels(g.cost_mm, ax).T, (g.k[0], g.k[-1], a_deg[0], a_deg[-1]), cmap, lo, hi)
    fig.colorbar(im, cax=cax, label="state cost |dx| (mm)")
    collided = (_pixels(g.validity, ax) == Validity.COLLISION).astype(float)
    if collided.any():  # collisions in their own colour over the grey of the invalid states
        over = np.zeros(collided.T.shape + (4,))
        over[collided.T > 0] = (0.85, 0.2, 0.6, 1.0)
        ax.imshow(over, origin="lower", aspect="auto", extent=(g.k[0], g.k[-1], a_deg[0], a_deg[-1]),
                  interpolation="nearest")
    paths = [(plan.baseline, dict(color="white", ls="--", lw=1.2), "delta-alpha = 0 (paper)")]
    ch = plan.baselines.get("constant_heading")
    if ch is not None:
        paths.append((ch, dict(color="orange", ls="-.", lw=1.2),
                      f"best constant heading ({plan.constant_heading_deg:.0f} deg)" if not plan.constant_headings_deg
                      else "best heading per operation"))
    paths.append((plan.path, dict(color="red", lw=1.6), f"planned ({plan.options.planner}, {plan.options.objective})"))
    for path, style, label in paths:
        _line(ax, *_wrap_breaks(path.k, rad_to_deg(path.dalpha)), label=label, **style)
    _corners(ax, plan)
    _operations(ax, plan)
    ax.set_xlabel(_k_label(plan))
    ax.set_ylabel("delta-alpha (deg)")
    ax.set_title(f"RMP cost map ({plan.task.resource.compliance.units} reading); grey: invalid states"
                 + ("; magenta: collisions" if collided.any() else ""), pad=24)
    # above the grid, under the title: inside it hid the cost and a toolpath's operation names
    # on the grey of invalid states: the white of delta-alpha = 0 shows
    ax.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=len(paths), fontsize=8, facecolor="0.72",
              edgecolor="none", framealpha=1.0, borderaxespad=0.2)
    return _png(fig)


def deviation_png(plan: Plan) -> bytes:
    """The deviation along k in the part's terms (seed Figure 14, as contour, depth and feed errors) and
    the part the process force adds, planned (solid) against the headline baseline (dotted)."""
    fig = _figure(11, 7.5)
    ax = fig.add_axes((0.08, 0.55, 0.68, 0.4))  # the legends to the right: inside they hid the lines and names
    bx = fig.add_axes((0.08, 0.07, 0.68, 0.4), sharex=ax)
    path = plan.path
    ref_name, ref = _reference(plan)
    pd, rd = m_to_mm(path.deviation_product_m), m_to_mm(ref.deviation_product_m)
    for j, (name, color) in enumerate((("feed", "tab:green"), ("contour", "tab:red"), ("depth", "tab:blue"))):
        _line(ax, path.k, pd[:, j], color=color, label=f"{name} planned")
        _line(ax, ref.k, rd[:, j], color=color, ls=":", lw=1, label=f"{name} {ref_name}")
    title = (f"|dx|: planned max {path.max_deviation_mm:.3f} mm, mean {path.mean_deviation_mm:.3f} mm; "
             f"{ref_name} max {ref.max_deviation_mm:.3f}, mean {ref.mean_deviation_mm:.3f}")
    comp = plan.compensation
    if comp is not None:  # what compensation leaves of the planned deviation, beside it
        _line(ax, path.k, m_to_mm(np.linalg.norm(path.deviation_m, axis=-1)), color="0.3", lw=1.2,
              label="|dx| planned, uncompensated")
        _line(ax, path.k, m_to_mm(np.linalg.norm(comp.residual_m, axis=-1)), color="k", lw=1.6,
              label="|dx| planned, compensated")
        f = comp.figures_mm(path.k)
        title += f"\ncompensated ({f['iterations']} iterations): predicted residual mean {f['residual_mean_mm']:.2g} mm, " \
                 f"max {f['residual_max_mm']:.2g} mm"
    _corners(ax, plan)
    _operations(ax, plan)
    ax.set_ylabel("TCP deviation (mm, part frame)")
    ax.set_title(title, fontsize=10)
    # fixed places: matplotlib's "best" searches every line at each draw (0.1 s on a toolpath's)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False)
    ax.grid(alpha=0.3)
    for name, color in (("offset", "0.5"), ("weight", "tab:purple"), ("process", "tab:orange")):
        _line(bx, path.k, path.measure_mm(name), color=color, label=f"{name} part, planned")
    _line(bx, ref.k, ref.measure_mm("process"), color="tab:orange", ls=":", lw=1, label=f"process part, {ref_name}")
    _corners(bx, plan)
    bx.set_xlabel(_k_label(plan))
    bx.set_ylabel("|part of dx| (mm)")
    bx.set_title(f"by load ({plan.task.resource.compliance.units} reading, {plan.task.process.force_model} force): "
                 "the offset of Eq. 6 and the weight sag are static; the process part is what planning acts on",
                 fontsize=9)
    bx.grid(alpha=0.3)
    bx.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False)
    return _png(fig)
