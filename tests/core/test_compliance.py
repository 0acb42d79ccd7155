"""Eq. (6): the piecewise joint compliance with the seed's Tables 1 and 2."""
from __future__ import annotations

import numpy as np
import pytest

from stiffmill.core.compliance import JointCompliance, joint_deflections
from stiffmill.core.errors import InputError

# Table 1 and 2 typed in again here, independently of resource.json (rows A1..A6; S_a .. S_h)
TABLE_1 = np.array([
    [5.88e-09, 1.31e-03, 5.71e-09, -1.41e-03, -1.33e-18, 5.03e-16, 3.13e-08, -4.68e-05],
    [1.06e-08, -1.55e-03, 1.23e-08, 1.00e-03, 6.82e-21, -1.10e-14, 1.23e-08, 1e-03],
    [1.37e-08, 9.47e-04, 1.70e-08, -4.04e-03, -2.59e-20, -4.09e-14, 6.32e-09, 5.89e-04],
    [6.77e-08, -6.13e-03, 7.14e-08, -2.10e-03, 8.04e-18, -1.84e-14, 9.19e-09, -4.16e-03],
    [4.27e-08, 5.01e-04, 5.92e-08, 2.01e-03, 1.40e-19, -2.24e-14, 4.29e-08, 5.58e-04],
    [1.74e-07, -2.64e-03, 1.23e-07, 7.74e-06, 6.28e-17, 5.22e-12, 1.74e-07, -2.64e-03],
])
S_MIN = np.array([-0.8e5, 0, -9e5, -5e4, -1.5e5, -0.5e5])
S_MAX = np.array([0.8e5, 1e6, -1e5, 5e4, 1e5, 0])


def test_shipped_tables_equal_the_paper(resource):
    c = resource.compliance
    np.testing.assert_array_equal(c.coefficients, TABLE_1)
    np.testing.assert_array_equal(c.s_min, S_MIN)
    np.testing.assert_array_equal(c.s_max, S_MAX)
    assert (c.torque_unit, c.deflection_unit, c.units) == ("N.mm", "deg", "N.mm/deg")


@pytest.mark.parametrize("joint", range(6))
@pytest.mark.parametrize("limit", ["s_min", "s_max"])
def test_continuous_at_band_limits(resource, joint, limit):
    c = resource.compliance
    t = getattr(c, limit)[joint]
    eps = 1e-6 * max(1.0, abs(t))
    tau = np.zeros((2, 6))
    tau[:, joint] = [t - eps, t + eps]
    left, right = c.evaluate(tau)[:, joint]
    # printed to three digits, the pieces meet within 1 % of the value (worst: A2 at S_max, 0.8 %)
    assert abs(left - right) <= 1e-2 * max(abs(left), abs(right))


def test_values_by_hand():
    c = JointCompliance(TABLE_1, S_MIN, S_MAX, "N.m", "rad")
    tau = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                    [1e5, 2e6, 0.0, -6e4, 5e4, -1e4]])
    dq = joint_deflections(c, tau)
    # zero torque: A1 cubic band -> S_h; A2 at S_min = 0 (band) -> S_h; A3 above S_max -> S_b;
    # A4 band -> S_h; A5 band -> S_h; A6 at S_max = 0 (band) -> S_h
    np.testing.assert_allclose(dq[0], [-4.68e-05, 1e-03, 9.47e-04, -4.16e-03, 5.58e-04, -2.64e-03], rtol=1e-12)
    expected = [
        5.88e-09 * 1e5 + 1.31e-03,                          # A1 above S_max: S_a tau + S_b
        1.06e-08 * 2e6 - 1.55e-03,                          # A2 above S_max
        1.37e-08 * 0.0 + 9.47e-04,                          # A3: 0 is above its S_max = -1e5
        7.14e-08 * -6e4 - 2.10e-03,                         # A4 below S_min: S_c tau + S_d
        1.40e-19 * 5e4 ** 3 - 2.24e-14 * 5e4 ** 2 + 4.29e-08 * 5e4 + 5.58e-04,  # A5 in the band
        6.28e-17 * (-1e4) ** 3 + 5.22e-12 * 1e8 + 1.74e-07 * -1e4 - 2.64e-03,   # A6 in the band
    ]
    np.testing.assert_allclose(dq[1], expected, rtol=1e-12)


@pytest.mark.parametrize("units, tau_factor, dq_factor", [
    ("N.m/rad", 1.0, 1.0), ("N.mm/rad", 1000.0, 1.0),
    ("N.m/deg", 1.0, np.pi / 180), ("N.mm/deg", 1000.0, np.pi / 180)])
def test_the_four_readings(units, tau_factor, dq_factor):
    c = JointCompliance(TABLE_1, S_MIN, S_MAX, "N.mm", "deg").with_units(units)
    assert c.units == units
    tau = np.array([0.0, 0.0, 0.0, 0.0, 0.0, -20.0])  # A6: 20 N.m, in the band in every reading
    t = -20.0 * tau_factor
    by_hand = 6.28e-17 * t ** 3 + 5.22e-12 * t ** 2 + 1.74e-07 * t - 2.64e-03
    assert joint_deflections(c, tau)[5] == pytest.approx(by_hand * dq_factor, rel=1e-12)
    # A1's upper linear slope: 1 / S_a in table units, converted to N.m/rad by hand
    assert c.linear_stiffness_nm_rad()[0] == pytest.approx(1 / 5.88e-09 / tau_factor / dq_factor, rel=1e-12)


def test_default_reading_stiffness_is_in_the_literature_range():
    # N.mm/deg: 1 / (5.88e-9 N.mm^-1 deg * 1000 N.mm/N.m * pi/180 rad/deg) = 9.74e6 N.m/rad for A1
    k = JointCompliance(TABLE_1, S_MIN, S_MAX, "N.mm", "deg").linear_stiffness_nm_rad()
    np.testing.assert_allclose(k[:3], [9.744e6, 5.405e6, 4.182e6], rtol=1e-3)
    assert np.all((k[:3] > 1e6) & (k[:3] < 1e7))  # order of 240-270 kg robots' A1-A3 (Dumas et al. 2011)


def test_bad_tables():
    with pytest.raises(InputError, match="compliance.coefficients"):
        JointCompliance(TABLE_1[:, :7], S_MIN, S_MAX, "N.mm", "deg")
    with pytest.raises(InputError, match="torque_unit"):
        JointCompliance(TABLE_1, S_MIN, S_MAX, "kN.m", "deg")
    with pytest.raises(InputError, match="deflection_unit = 'arcmin'"):
        JointCompliance(TABLE_1, S_MIN, S_MAX, "N.mm", "arcmin")
    with pytest.raises(InputError, match="compliance.units = 'N.mm/grad'"):
        JointCompliance(TABLE_1, S_MIN, S_MAX, "N.mm", "deg").with_units("N.mm/grad")
    with pytest.raises(InputError, match="s_min"):
        JointCompliance(TABLE_1, S_MAX, S_MIN, "N.mm", "deg")
    bad = TABLE_1.copy()
    bad[2, 3] = np.nan
    with pytest.raises(InputError, match="finite"):
        JointCompliance(bad, S_MIN, S_MAX, "N.mm", "deg")
