"""Capacitive strain sensor: Ogden force (eq. 8.7), plastic set (eqs. 8.8-8.9), capacitance of a
stretched incompressible plate, seeded fabrication spread."""


import numpy as np
import pytest

from plants.capacitive_sensor import (EPS0_F_M, CapacitiveSensor, SensorParams, designed_length_m, fabricate,
                                      ogden_force_n, plastic_strain)
from plants.skin import ogden_terms, sensor_force_fast


def test_ogden_force_by_hand_at_lambda_1_25():
    # eq. 8.7a as printed, w = 6 mm, t = 2 mm, nu = 0.5 -> (1 - delta)^2 = lambda^-1:
    lam = 1.25
    s = sum(mu * (lam ** (a - 1) - (2 * lam ** (-(1 + a) / 2) + lam ** (1 + a)) * lam**-2 / 3)
            for mu, a in ((2960, 7.88), (50200, 0.689), (75700, 0.689)))
    assert s == pytest.approx(42506.94, rel=1e-6)
    f = 0.006 * 0.002 * s / lam
    assert f == pytest.approx(0.408067, rel=1e-5)
    assert ogden_force_n(0.1125, 0.090, 0.006, 0.002) == pytest.approx(f, rel=1e-12)


def test_sensor_buckles_below_its_natural_length_and_slope():
    assert ogden_force_n(0.089, 0.090, 0.006, 0.002) == 0.0
    assert ogden_force_n(0.090, 0.090, 0.006, 0.002) == 0.0
    f, df = ogden_force_n(0.100, 0.090, 0.006, 0.002, with_slope=True)
    h = 1e-7
    assert df == pytest.approx((ogden_force_n(0.1 + h, 0.09, 0.006, 0.002) - ogden_force_n(0.1 - h, 0.09, 0.006, 0.002)) / (2 * h), rel=1e-6)
    # the merged-exponent fast form used by the skin is the same function
    l = np.array([0.08, 0.095, 0.11, 0.13])
    ff, dff = sensor_force_fast(l, np.full(4, 0.09), 1.2e-5, ogden_terms(SensorParams().ogden))
    f2, df2 = ogden_force_n(l, 0.09, 0.006, 0.002, with_slope=True)
    assert np.allclose(ff, f2, rtol=1e-12) and np.allclose(dff, df2, rtol=1e-10)


def test_plastic_set_eq_8_8_and_design_eq_8_9():
    # 90 mm sensor pulled to 125 mm: eps_max = 35/90 = 0.388889; eps_p = 0.0679 * 0.388889 - 0.0093 = 0.0171056
    assert plastic_strain(35 / 90) == pytest.approx(0.0171056, rel=1e-5)
    assert plastic_strain(0.1) == 0.0  # below -d1/d0 = 0.137
    s = CapacitiveSensor(SensorParams(initial_length_m=0.090, max_prestretch_length_m=0.125))
    assert s.natural_length_m == pytest.approx(0.090 * 1.0171056, rel=1e-6)
    s.set_length_m(0.130)  # stretched further: the set grows
    assert s.natural_length_m == pytest.approx(0.090 * (1 + 0.0679 * 40 / 90 - 0.0093), rel=1e-9)
    # eq. 8.9 inverts eq. 8.8 (above the threshold): design for 92 mm natural after a 125 mm stretch
    li = designed_length_m(0.092, 0.125)
    # (0.092 - 0.0679 * 0.125) / (1 - 0.0679 - 0.0093) = 0.0835125 / 0.9228 = 90.499 mm
    assert li == pytest.approx(0.0904990, rel=1e-6)
    eps = 0.125 / li - 1
    assert li * (1 + 0.0679 * eps - 0.0093) == pytest.approx(0.092, rel=1e-12)


def test_capacitance_of_the_stretched_plate():
    p = SensorParams()
    # C0 = 1.5 eps0 eps_r w l / t_d = 1.5 * 8.8541878e-12 * 2.8 * 0.006 * 0.09 / 0.45e-3 = 44.625 pF
    assert p.rest_capacitance_f == pytest.approx(1.5 * EPS0_F_M * 2.8 * 0.006 * 0.09 / 0.45e-3)
    assert p.rest_capacitance_f == pytest.approx(44.625e-12, rel=1e-4)
    assert SensorParams(initial_length_m=0.060).rest_capacitance_f == pytest.approx(29.750e-12, rel=1e-4)
    s = CapacitiveSensor(p)
    assert s.capacitance_f(0.1125) == pytest.approx(1.25 * p.rest_capacitance_f)


def test_fabrication_spread_is_seeded_and_modest():
    p = SensorParams()
    a = [fabricate(p, g) for g in np.random.default_rng(7).spawn(200)]
    b = [fabricate(p, g) for g in np.random.default_rng(7).spawn(200)]
    assert a == b
    c0 = np.array([x.rest_capacitance_f for x in a])
    assert 0.03 < c0.std() / c0.mean() < 0.08
    assert abs(np.mean([x.initial_length_m for x in a]) - 0.09) < 1e-4
