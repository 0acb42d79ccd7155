"""The pictures' shortcuts show what matplotlib's own way shows: the PNG writer is the canvas exactly; text
drawn a string at a time measures the same and sits within a pixel (two where turned) of matplotlib 3.11's
glyph by glyph text; the cost map's colours looked up beforehand are imshow's pixels; a scatter dot filled
to its outer size is the default dot; and whole pictures differ from a stock Agg canvas's only in their texts."""
from __future__ import annotations

import io

import numpy as np
import pytest
from matplotlib import colormaps, rcParams
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg
from matplotlib.font_manager import FontProperties
from matplotlib.text import Text
from PIL import Image

from stiffmill.adapters import cell_plot, plots
from stiffmill.core.planning.plan import PlanOptions, plan_task

STRINGS = ["0", "5000", "25000", "\N{MINUS SIGN}0.75", "0.50", "\N{MINUS SIGN}150", "Wg|jp", "T", "Av",
           "k: path length along the cut (mm)", "delta-alpha (deg)", "robot at the middle (k 18506.7)",
           "by load (N.mm/deg reading, mechanistic force): the offset of Eq. 6 and the weight sag are static"]


@pytest.fixture(scope="module")
def plan(square):
    return plan_task(square.task, square.configuration, PlanOptions(dalpha_step_deg=5))


def _ink(renderer) -> np.ndarray:
    return np.asarray(renderer.buffer_rgba())[..., 3].astype(int)


@pytest.mark.parametrize("opaque", [True, False])
def test_the_png_is_the_canvas_as_savefig_describes_it(opaque):
    fig = plots._figure(4, 3)
    if not opaque:
        fig.patch.set_alpha(0.3)
    ax = fig.add_axes((0.1, 0.1, 0.8, 0.8))
    ax.plot([0, 1], [0, 1], color="tab:red")
    ax.imshow(np.random.default_rng(1).random((20, 30)), extent=(0, 1, 0, 1), aspect="auto")
    ax.set_title("a title")
    png = plots._png(fig)
    image = Image.open(io.BytesIO(png))
    image.load()
    assert image.mode == "RGBA" and image.size == (440, 330)
    assert image.info["Software"].startswith("Matplotlib version") and image.info["dpi"] == pytest.approx((110, 110), abs=0.01)
    np.testing.assert_array_equal(np.asarray(image), np.asarray(fig.canvas.buffer_rgba()))


@pytest.mark.skipif(not plots.text_at_once(), reason="matplotlib is not 3.11: its own text drawing is used")
@pytest.mark.parametrize("size", [7, 8, 10])
def test_strings_measure_as_matplotlib_measures_them(size):
    prop = FontProperties(size=size)
    ours, stock = plots._renderer_class()(300, 100, 110), RendererAgg(300, 100, 110)
    for s in STRINGS:
        assert ours.get_text_width_height_descent(s, prop, False) == stock.get_text_width_height_descent(s, prop, False)
    # the font table figures read once: the same layouts, one and two lines, as Text computes them itself
    fig = plots._figure(3, 1)
    for s in ("5000", "two\nlines (mm)", "Wg|jp"):
        text = Text(10, 20, s, fontproperties=prop)
        text.set_figure(fig)
        assert text.get_window_extent(ours).bounds == text.get_window_extent(stock).bounds


@pytest.mark.skipif(not plots.text_at_once(), reason="matplotlib is not 3.11: its own text drawing is used")
@pytest.mark.parametrize("angle, pixels", [(0, 1), (90, 2)])  # turned: FreeType's outline or Agg's bitmap
def test_a_string_drawn_at_once_is_matplotlibs_within_a_pixel_or_two(angle, pixels):
    prop = FontProperties(size=10)
    for s in STRINGS:
        ours, stock = plots._renderer_class()(700, 700, 110), RendererAgg(700, 700, 110)
        for r in (ours, stock):
            r.draw_text(r.new_gc(), 200.0, 600.0, s, prop, angle)
        a, b = _ink(ours), _ink(stock)
        assert abs(a.sum() - b.sum()) <= 0.05 * b.sum(), s  # the same glyphs
        for axis in (0, 1):  # the same place
            ia, ib = np.flatnonzero(a.any(axis=axis)), np.flatnonzero(b.any(axis=axis))
            assert abs(ia[0] - ib[0]) <= pixels and abs(ia[-1] - ib[-1]) <= pixels, s


@pytest.mark.parametrize("rows", [5000, 1672, 401, 61])
def test_the_cost_colours_looked_up_beforehand_are_imshows_pixels(rng, rows):
    cost = np.cumsum(rng.normal(size=(rows, 73)), axis=0)
    for share, value in ((0.05, np.nan), (0.01, np.inf), (0.01, -np.inf)):
        cost[rng.random(cost.shape) < share] = value
    finite = cost[np.isfinite(cost)]
    pictures = []
    for ours in (False, True):
        fig = plots._figure(10, 5.2)
        ax = fig.add_axes((0.07, 0.11, 0.76, 0.8))
        cmap = colormaps["viridis"].with_extremes(bad="0.75")
        shown = plots._pixels(cost, ax).T
        if ours:
            plots._state_costs(ax, shown, (0, 2500, -180, 180), cmap, finite.min(), finite.max())
        else:
            ax.imshow(np.ma.masked_invalid(shown), origin="lower", aspect="auto", cmap=cmap, extent=(0, 2500, -180, 180),
                      interpolation="nearest", vmin=finite.min(), vmax=finite.max())
        fig.canvas.draw()
        pictures.append(np.asarray(fig.canvas.buffer_rgba()).copy())
    np.testing.assert_array_equal(pictures[0], pictures[1])


def test_a_dot_filled_to_its_outer_size_is_the_default_dot(rng):
    x, y, c = rng.random(3000) * 100, rng.random(3000) * 40, rng.random(3000)
    pictures = []
    for style in (dict(s=4), dict(s=(2 + rcParams["patch.linewidth"]) ** 2, linewidths=0)):
        fig = plots._figure(6, 3)
        ax = fig.add_axes((0.05, 0.1, 0.9, 0.8))
        ax.set_axis_off()
        ax.scatter(x, y, c=c, cmap="viridis", **style)
        fig.canvas.draw()
        pictures.append(np.asarray(fig.canvas.buffer_rgba()).astype(int))
    assert np.abs(pictures[0] - pictures[1]).max() <= 16


@pytest.mark.skipif(not plots.text_at_once(), reason="matplotlib is not 3.11: its own text drawing is used")
@pytest.mark.parametrize("picture", ["costmap", "deviation", "cell"])
def test_a_picture_differs_from_stock_aggs_only_in_its_texts(plan, picture, monkeypatch):
    figures = []
    monkeypatch.setattr(plots, "_png", lambda fig: figures.append(fig) or b"")
    monkeypatch.setattr(cell_plot, "_png", plots._png)
    {"costmap": plots.costmap_png, "deviation": plots.deviation_png, "cell": cell_plot.cell_png}[picture](plan)
    fig, = figures
    drawn = []
    for canvas in (plots._canvas_class(), FigureCanvasAgg):
        canvas(fig)
        fig.canvas.draw()
        drawn.append(np.asarray(fig.canvas.buffer_rgba()).astype(int))
    differ = np.abs(drawn[0] - drawn[1]).max(axis=-1) > 0
    assert 0 < differ.mean() < 0.05
    texts = np.zeros(differ.shape, dtype=bool)  # where the stock canvas drew text, a pixel around
    h = differ.shape[0]
    for t in fig.findobj(Text):
        if t.get_visible() and t.get_text():
            b = t.get_window_extent(fig.canvas.get_renderer())
            texts[max(0, int(h - b.y1) - 2):int(np.ceil(h - b.y0)) + 2, max(0, int(b.x0) - 2):int(np.ceil(b.x1)) + 2] = True
    assert not (differ & ~texts).any()
