"""Section 4.2.1: process force for the paper's experiment, against a hand calculation."""
from __future__ import annotations

import math

import pytest

from stiffmill.core.errors import InputError
from stiffmill.core.force import (CuttingParameters, cutting_speed_m_s, entry_angle_rad, feed_per_tooth_m,
                                  material, mean_chip_thickness_m, mean_teeth_engaged, process_force_n,
                                  specific_cutting_force_n_m2)

# Section 6.2: 8 mm, 4 teeth, 1000 rev/min, 0.005 m/s feed, 1 mm deep, full slot in ST-37
PAPER = CuttingParameters(spindle_speed_rpm=1000, feed_rate_m_s=0.005, depth_of_cut_m=0.001, teeth=4,
                          tool_diameter_m=0.008)


def test_paper_experiment_by_hand():
    # by hand, in mm: f_z = 300 mm/min / (1000 * 4) = 0.075 mm; full slot: cos dphi = 1 - 2 = -1 -> 180 deg
    fz = 300.0 / (1000 * 4)
    hm = 360.0 / (math.pi * 180.0) * 1.0 * fz  # = 2 fz / pi = 0.04775 mm
    kc = 1780.0 / hm ** 0.17  # N/mm^2
    force = 1.0 * hm * kc  # a_p = 1 mm
    assert feed_per_tooth_m(PAPER) == pytest.approx(0.075e-3, rel=1e-12)
    assert math.degrees(entry_angle_rad(PAPER)) == pytest.approx(180.0)
    assert mean_chip_thickness_m(PAPER) == pytest.approx(0.0477465e-3, rel=1e-6)
    assert specific_cutting_force_n_m2(material("ST-37"), mean_chip_thickness_m(PAPER)) / 1e6 == pytest.approx(kc, rel=1e-12)
    assert kc == pytest.approx(2985, abs=1)
    assert process_force_n(PAPER, material("ST-37")) == pytest.approx(force, rel=1e-12)
    assert force == pytest.approx(142.5, abs=0.1)
    # two teeth in a full slot on average
    assert mean_teeth_engaged(PAPER) == pytest.approx(2.0)
    assert process_force_n(PAPER, material("S235JR"), "mean") == pytest.approx(2 * force, rel=1e-12)
    assert cutting_speed_m_s(PAPER) * 60 == pytest.approx(math.pi * 0.008 * 1000, rel=1e-12)  # 25.1 m/min


def test_partial_engagement_by_hand():
    p = CuttingParameters(1000, 0.005, 0.001, 4, 0.008, width_of_cut_m=0.002)
    # a_e / d = 1/4: cos dphi = 0.5 -> dphi = 60 deg; h_m = 360 / (pi 60) * 0.25 * 0.075 mm = 0.0358 mm
    assert math.degrees(entry_angle_rad(p)) == pytest.approx(60.0)
    assert mean_chip_thickness_m(p) * 1e3 == pytest.approx(6 / math.pi * 0.25 * 0.075, rel=1e-12)


def test_materials_and_aliases():
    assert material("st37").name == material("S235JR").name == material("1.0038").name == "S235JR"
    al = material("EN AW-6082")
    assert al.kc1_1_n_mm2 < material("S235JR").kc1_1_n_mm2
    with pytest.raises(InputError, match="unknown material"):
        material("unobtainium")


@pytest.mark.parametrize("field, kwargs", [
    ("spindle_speed_rpm", dict(spindle_speed_rpm=-1000)),
    ("feed_rate_m_s", dict(feed_rate_m_s=0.0)),
    ("depth_of_cut_m", dict(depth_of_cut_m=float("nan"))),
    ("tool_diameter_m", dict(tool_diameter_m=float("inf"))),
    ("teeth", dict(teeth=2.5)),
    ("teeth", dict(teeth=0)),
    ("width_of_cut_m", dict(width_of_cut_m=0.009)),
])
def test_bad_cutting_parameters(field, kwargs):
    args = dict(spindle_speed_rpm=1000, feed_rate_m_s=0.005, depth_of_cut_m=0.001, teeth=4, tool_diameter_m=0.008)
    args.update(kwargs)
    with pytest.raises(InputError, match=field) as exc:
        CuttingParameters(**args)
    assert isinstance(exc.value, ValueError)
