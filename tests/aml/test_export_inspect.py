"""The exporter (CAEX 3.0, schema-valid, round trip) and `inspect` on every shared AML example."""
from __future__ import annotations

from pathlib import Path

import pytest

from stiffmill.aml.export import export_aml
from stiffmill.aml.inspect import inspect_aml
from stiffmill.aml.ppr import import_aml

from .conftest import assert_same_task, shared_examples, shared_or_skip


def test_export_validates_and_reimports(project, tmp_path, caex3_schema):
    from lxml import etree

    imp = import_aml(project)
    out = export_aml(imp.task, imp.configuration, tmp_path, "again")
    assert caex3_schema.validate(etree.parse(str(out))), caex3_schema.error_log
    again = import_aml(out)
    assert again.configuration == imp.configuration
    assert_same_task(again.task, imp.task)


def test_the_bundled_example_validates(project, caex3_schema):
    from lxml import etree

    assert caex3_schema.validate(etree.parse(str(project))), caex3_schema.error_log


def test_the_bundled_example_is_what_make_project_writes(project, tmp_path, monkeypatch):
    """examples/square is generated; it must not drift from the code that generates it."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_project", project.parent / "make_project.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    monkeypatch.setattr(mod, "HERE", tmp_path)
    (tmp_path / "task.json").write_text((project.parent / "task.json").read_text())
    mod.main()
    for name in ("square.aml", "square_process.xml", "square_robot.urdf", "square_workpiece.stl"):
        assert (tmp_path / name).read_bytes() == (project.parent / name).read_bytes(), name


def test_inspect_the_example(project):
    text = inspect_aml(project)
    assert "CAEX 3.0" in text
    assert "milling task: Paper square" in text and "4 edges" in text
    assert "WorkpieceToMilling [PPRConnector]" in text


@pytest.mark.parametrize("path", shared_examples(), ids=lambda p: p.name)
def test_inspect_every_shared_example(path: Path):
    text = inspect_aml(path)
    assert text.splitlines()[0].startswith(str(path))
    assert "milling task: none" in text


def test_shared_examples_are_there_or_skipped():
    shared_or_skip("aml-examples", "../shared/aml-examples (the inspect tests above did not run)")
    assert len(shared_examples()) >= 6


def test_a_counterbalance_survives_export_and_import(project, tmp_path, caex3_schema):
    from dataclasses import replace

    import numpy as np
    from lxml import etree

    from stiffmill.core.resource import Counterbalance

    imp = import_aml(project)
    cb = Counterbalance(np.radians([-140.0, -90.0, -5.0]), np.array([-1500.0, -2600.0, -4000.0]), "test table")
    task = replace(imp.task, resource=replace(imp.task.resource, counterbalance=cb))
    out = export_aml(task, imp.configuration, tmp_path, "cb")
    assert caex3_schema.validate(etree.parse(str(out))), caex3_schema.error_log
    again = import_aml(out).task
    assert again.resource.counterbalance.source == "test table"
    assert_same_task(again, task)


def test_an_allowed_upward_tool_survives_export_and_import(project, tmp_path, caex3_schema):
    from dataclasses import replace

    import numpy as np
    from lxml import etree

    from stiffmill.core.product import Edge, ProductModel

    imp = import_aml(project)
    e = imp.task.product.edges[0]
    up = Edge(e.start, e.end, -np.asarray(e.tool_dir), e.feed_dir, name=e.name, allow_upward_tool=True)
    prod = ProductModel((up, *imp.task.product.edges[1:]), imp.task.product.l, imp.task.product.workpiece)
    out = export_aml(replace(imp.task, product=prod), imp.configuration, tmp_path, "up")
    assert caex3_schema.validate(etree.parse(str(out))), caex3_schema.error_log
    again = import_aml(out).task.product
    assert again.edges[0].allow_upward_tool and not again.edges[1].allow_upward_tool
    np.testing.assert_allclose(again.edges[0].tool_dir, [0, 0, 1])
