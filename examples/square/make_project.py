"""Generate the bundled AML project of the paper's square (examples/square/square.aml and its files).

The task is examples/square/task.json; this adds the workpiece -- a 200 x 200 x 100 mm block of ST-37 whose
top face carries the square -- and writes the project with stiffmill's exporter:

    python examples/square/make_project.py

Writes square.aml (CAEX 3.0), square_workpiece.stl (mm), square_process.xml (seed Listing 1) and
square_robot.urdf next to this file.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from stiffmill.adapters.stl import box_mesh
from stiffmill.adapters.task_files import load_task
from stiffmill.aml.export import export_aml
from stiffmill.core.product import ProductModel, Workpiece

HERE = Path(__file__).resolve().parent
BLOCK_MM = ((1200.0, -100.0, 0.0), (1400.0, 100.0, 100.0))  # lower and upper corner, base frame


def main() -> Path:
    tf = load_task(HERE / "task.json")
    v, t = box_mesh(*BLOCK_MM)
    block = Workpiece("ST-37 block 200 x 200 x 100 mm", v * 1e-3, t)
    task = replace(tf.task, product=ProductModel(tf.task.product.edges, tf.task.product.l, block))
    return export_aml(task, tf.configuration, HERE, "square")


if __name__ == "__main__":
    print(main())
