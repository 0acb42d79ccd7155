"""The pictures of a toolpath plan name its operations where they start along k; an edge task's have none."""
from __future__ import annotations

from pathlib import Path

import pytest

from stiffmill.adapters import plots
from stiffmill.adapters.toolpath_task import ToolpathOptions, load_toolpath_task
from stiffmill.core.planning.plan import PlanOptions, plan_task

RECT = Path(__file__).resolve().parents[1] / "data" / "rect.nc"  # operations RECT FINISH and SECOND PASS


def _texts(picture, plan, monkeypatch) -> dict:
    figures = []
    monkeypatch.setattr(plots, "_png", lambda fig: figures.append(fig) or b"")
    picture(plan)
    fig, = figures
    ax = fig.axes[0]
    return {t.get_text(): t.get_position()[0] for t in ax.texts}


@pytest.mark.parametrize("picture", [plots.costmap_png, plots.deviation_png])
def test_a_toolpath_plan_names_its_operations_where_they_start(picture, monkeypatch):
    tf = load_toolpath_task(RECT, ToolpathOptions(part_frame_mm_deg=(1250.0, -20.0, 100.0, 30.0, 0.0, 0.0),
                                                  depth_of_cut_mm=1.0, teeth=4, tool_diameter_mm=8.0, configuration=2))
    plan = plan_task(tf.task, 2, PlanOptions(dalpha_step_deg=5))
    prod = tf.task.product
    starts = {s.operation: float(prod.segment_k[m, 0]) for m, s in reversed(list(enumerate(prod.toolpath.segments)))}
    assert list(starts) == ["SECOND PASS", "RECT FINISH"] and starts["RECT FINISH"] == 0.0
    assert _texts(picture, plan, monkeypatch) == pytest.approx(starts)


@pytest.mark.parametrize("picture", [plots.costmap_png, plots.deviation_png])
def test_the_legends_hide_neither_the_plot_nor_the_names_and_stay_in_the_picture(picture, monkeypatch):
    tf = load_toolpath_task(RECT, ToolpathOptions(part_frame_mm_deg=(1250.0, -20.0, 100.0, 30.0, 0.0, 0.0),
                                                  depth_of_cut_mm=1.0, teeth=4, tool_diameter_mm=8.0, configuration=2))
    plan = plan_task(tf.task, 2, PlanOptions(dalpha_step_deg=5, compensate=True))  # the longest legend
    figures = []
    monkeypatch.setattr(plots, "_png", lambda fig: figures.append(fig) or b"")
    picture(plan)
    fig, = figures
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    assert legends
    for legend in legends:
        box = legend.get_window_extent(renderer)
        assert fig.bbox.x0 <= box.x0 and box.x1 <= fig.bbox.x1 and fig.bbox.y0 <= box.y0 and box.y1 <= fig.bbox.y1
        for ax in fig.axes:
            assert not box.overlaps(ax.bbox), (legend, ax)
    for ax in fig.axes:  # the titles too
        t = ax.title.get_window_extent(renderer)
        assert fig.bbox.x0 <= t.x0 and t.x1 <= fig.bbox.x1, ax.title.get_text()


def test_an_edge_task_has_no_operation_names(square, monkeypatch):
    plan = plan_task(square.task, square.configuration, PlanOptions(dalpha_step_deg=5))
    assert _texts(plots.costmap_png, plan, monkeypatch) == {}


def test_an_operation_name_is_the_files_text_not_mathtext(tmp_path, monkeypatch):
    """A G-code comment names its operation; '$' in it is text (as mathtext it would not even parse)."""
    p = tmp_path / "dollar.nc"
    p.write_text(RECT.read_text().replace("(SECOND PASS)", "(PASS $^$ 2)"))
    tf = load_toolpath_task(p, ToolpathOptions(part_frame_mm_deg=(1250.0, -20.0, 100.0, 30.0, 0.0, 0.0),
                                               depth_of_cut_mm=1.0, teeth=4, tool_diameter_mm=8.0, configuration=2))
    plan = plan_task(tf.task, 2, PlanOptions(dalpha_step_deg=5))
    assert "PASS $^$ 2" in _texts(plots.costmap_png, plan, monkeypatch)
    monkeypatch.undo()
    assert plots.deviation_png(plan).startswith(b"\x89PNG")  # drawn whole
