"""Fixtures for the AML tests: the bundled project, the shared examples and schemas (when present)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared"
PROJECT = REPO / "examples" / "square" / "square.aml"


@pytest.fixture(scope="session")
def project():
    return PROJECT


def shared_file(relative: str, shared: Path | None = None) -> Path | None:
    """A file of the workplace's shared folder (``../shared``), or None in a clone without that folder.

    A user's clone has no ``../shared``: the checks that need it are skipped there. Where ``../shared``
    exists (this machine, CI), a missing file is a failure, never a skip: a skip would hide it.
    """
    shared = SHARED if shared is None else shared
    if not shared.is_dir():
        return None
    path = shared / relative
    if not path.exists():
        pytest.fail(f"{path} is missing, although the shared folder {shared} exists", pytrace=False)
    return path


def shared_or_skip(relative: str, what: str) -> Path:
    """:func:`shared_file`, skipping the test when there is no shared folder at all."""
    path = shared_file(relative)
    if path is None:
        pytest.skip(f"{what} is not here: {SHARED} is absent (a user's clone); it comes with the workplace's "
                    "shared folder")
    return path


@pytest.fixture(scope="session")
def caex3_schema():
    xsd = shared_or_skip("schema/CAEX_ClassModel_V.3.0.xsd", "the CAEX 3.0 schema")
    from lxml import etree

    return etree.XMLSchema(etree.parse(str(xsd)))


def shared_examples():
    folder = SHARED / "aml-examples"
    return sorted(folder.glob("*.aml")) if folder.is_dir() else []


def assert_same_task(a, b, tol=1e-12):
    """Two tasks describe the same milling job (all numbers within ``tol``)."""
    pa, pb = a.product, b.product
    assert pa.n == pb.n and pa.l == pb.l
    for ea, eb in zip(pa.edges, pb.edges):
        for f in ("start", "end", "tool_dir", "feed_dir"):
            np.testing.assert_allclose(getattr(ea, f), getattr(eb, f), atol=tol)
        assert ea.name == eb.name
    ca, cb = a.process.cutting, b.process.cutting
    for f in ("spindle_speed_rpm", "feed_rate_m_s", "depth_of_cut_m", "teeth", "tool_diameter_m", "width_of_cut_m"):
        assert getattr(ca, f) == pytest.approx(getattr(cb, f), rel=tol)
    assert a.process.material == b.process.material
    assert a.process.force_direction == pytest.approx(b.process.force_direction)
    assert a.process.teeth_engaged == b.process.teeth_engaged
    for ax in ("x", "y", "z", "A", "B", "C"):
        fa, fb = getattr(a.process.frame_constraints, ax), getattr(b.process.frame_constraints, ax)
        assert (fa.kind, fa.is_free) == (fb.kind, fb.is_free)
        assert fa.value == pytest.approx(fb.value, abs=tol)
        if fa.kind == "Range":
            assert (fa.minimum, fa.maximum) == pytest.approx((fb.minimum, fb.maximum), abs=tol)
    ra, rb = a.resource, b.resource
    ka, kb = ra.robot.kinematics, rb.robot.kinematics
    for f in ("placements", "axes", "flange", "lower", "upper", "velocity"):
        np.testing.assert_allclose(getattr(ka, f), getattr(kb, f), atol=tol)
    assert ra.robot.opw == rb.robot.opw or np.allclose(
        [getattr(ra.robot.opw, n) for n in "a1 a2 b c1 c2 c3 c4".split()],
        [getattr(rb.robot.opw, n) for n in "a1 a2 b c1 c2 c3 c4".split()], atol=tol)
    np.testing.assert_allclose(ra.robot.masses.masses_kg, rb.robot.masses.masses_kg, atol=tol)
    np.testing.assert_allclose(ra.robot.masses.com_m, rb.robot.masses.com_m, atol=tol)
    np.testing.assert_allclose(ra.compliance.coefficients, rb.compliance.coefficients, rtol=tol)
    np.testing.assert_allclose(ra.compliance.s_min, rb.compliance.s_min)
    np.testing.assert_allclose(ra.compliance.s_max, rb.compliance.s_max)
    assert ra.compliance.units == rb.compliance.units
    assert (ra.counterbalance is None) == (rb.counterbalance is None)
    if ra.counterbalance is not None:
        np.testing.assert_allclose(ra.counterbalance.angles_rad, rb.counterbalance.angles_rad, rtol=tol)
        np.testing.assert_allclose(ra.counterbalance.torques_nm, rb.counterbalance.torques_nm, rtol=tol)
    np.testing.assert_allclose(ra.tool.flange_to_tcp, rb.tool.flange_to_tcp, atol=tol)
    assert ra.tool.mass_kg == pytest.approx(rb.tool.mass_kg)
    np.testing.assert_allclose(ra.tool.com_m, rb.tool.com_m, atol=tol)
    np.testing.assert_allclose(ra.base_in_world, rb.base_in_world, atol=tol)
