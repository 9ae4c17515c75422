"""Eq. 7.2 (Kb = rF/κ), eq. 6.4 (E = rF/(Iκ)), eq. 7.6's actuator lengths and the 12-point average of
7.4.2, against hand-computed cases."""

import math

import pytest

from host.skin import LAB_LAYOUTS
from host.skin_calibration import ActuatorFit, SkinCalibration
from host.skin_estimation import Estimator
from host.skin_learning import (actuator_length_eq_7_6, actuator_side, kb_eq_7_2, kn_mm2_to_n_m2, modulus_eq_6_4,
                                n_m2_to_kn_mm2, point_from_states, summarize)

R = 0.0175


def test_eq_7_2_and_units():
    # 17.5 mm · 2 N / 0.5 m⁻¹ = 0.07 N m² = 70 kN mm²
    assert kb_eq_7_2(R, 2.0, 0.5) == pytest.approx(0.07)
    assert n_m2_to_kn_mm2(0.07) == pytest.approx(70.0)
    assert kn_mm2_to_n_m2(65.0) == pytest.approx(0.065)
    with pytest.raises(ValueError):
        kb_eq_7_2(R, 2.0, 0.0)


def test_eq_6_4():
    i = math.pi * R ** 4 / 4                      # 7.366e-8 m⁴ (73 662 mm⁴)
    assert i * 1e12 == pytest.approx(73662, rel=1e-4)
    assert modulus_eq_6_4(R, 2.0, 0.5) == pytest.approx(0.07 / i)
    # the thesis's 65 kN mm² on r = 17.5 mm: E ≈ 882 kPa (skin and segment together)
    assert 0.065 / i == pytest.approx(882e3, rel=1e-3)


def test_eq_7_6_and_sides():
    assert actuator_length_eq_7_6(1, 2.0, 1.0, 0.1, R) == pytest.approx(0.1 * (1 + 1.0 * R))
    assert actuator_length_eq_7_6(2, 2.0, 1.0, 0.1, R) == pytest.approx(0.1 * (1 + 2.0 * R))
    assert actuator_length_eq_7_6(3, 2.0, 1.0, 0.1, R) == pytest.approx(0.1 * (1 - 1.0 * R))
    assert actuator_length_eq_7_6(4, 2.0, 1.0, 0.1, R) == pytest.approx(0.1 * (1 - 2.0 * R))
    assert [actuator_side(i) for i in (1, 2, 3, 4)] == [("y", -1), ("x", -1), ("y", 1), ("x", 1)]


def calibration(b=(0.0, 0.2, 0.0, 0.0, 0.0)):
    lay = LAB_LAYOUTS[0]
    acts = {a: ActuatorFit(a, f"actuator {i + 1}", b) for i, a in enumerate(lay.regulators)}
    return SkinCalibration(lay, {}, acts, radius_m=R, rest_lengths_m=(0.1, 0.1, 0.1, 0.1), offset_per_m=0.0)


def test_one_learning_point_by_hand():
    cal = calibration()
    est = Estimator((0.1,) * 4, R, offset=0.0)
    # actuator 4 at 20 psi bends to κx = 4 m⁻¹: sensor 2 at 100 (1 + 4 · 0.0175) = 107 mm, sensor 4 slack
    st = est.estimate([0.1, 0.107, 0.1, 0.09])
    assert st.kx == pytest.approx(4.0)
    p = point_from_states(4, 20.0, [20.0, 20.2], [st], [0.09], cal)
    # F = 0.2 N/psi · 20.1 psi = 4.02 N; sensor 4 excluded → eq. 7.6: 100 (1 − 4 · 0.0175) = 93 mm
    assert p.length_from == "eq. 7.6" and p.length_m == pytest.approx(0.093)
    assert p.force_n == pytest.approx(4.02)
    assert p.kb_n_m2 == pytest.approx(R * 4.02 / 4.0)
    # no measured pressure: the set point
    assert point_from_states(4, 20.0, [None], [st], [0.09], cal).pressure_psi == 20.0


def test_a_trusted_sensor_under_the_actuator_gives_the_length():
    """7.3.2: l_a,i = l_s,i, the length of the sensor under the actuator, where the estimator used it
    (a sensor shortened by less than the estimator's slack margin, 1 mm, stays in: a small bend)."""
    cal = calibration()
    est = Estimator((0.1,) * 4, R, offset=0.0)
    # κx = 0.4 m⁻¹: sensor 2 at 100 (1 + 0.4 · 0.0175) = 100.7 mm, sensor 4 at 99.3 mm, both used
    st = est.estimate([0.1, 0.1007, 0.1, 0.0993])
    assert 4 not in st.excluded and 4 in st.used["x"] and st.kx == pytest.approx(0.4)
    p = point_from_states(4, 20.0, [20.0], [st], [0.0993], cal)
    assert p.length_from == "sensor" and p.length_m == pytest.approx(0.0993)
    # a length-dependent fit sees that length: F = 0.2 p + 0.01 l[mm]
    cal = calibration((0.0, 0.2, 0.01, 0.0, 0.0))
    p = point_from_states(4, 20.0, [20.0], [st], [0.0993], cal)
    assert p.force_n == pytest.approx(4.0 + 0.993)
    assert p.kb_n_m2 == pytest.approx(R * 4.993 / 0.4)
    # the sensor trusted in too few of the frames: eq. 7.6 instead
    slack = est.estimate([0.1, 0.107, 0.1, 0.09])
    assert point_from_states(4, 20.0, [20.0], [st, slack, slack, slack], [0.0993, 0.09, 0.09, 0.09],
                             cal).length_from == "eq. 7.6"


def test_twelve_points_averaged():
    cal = calibration()
    est = Estimator((0.1,) * 4, R, offset=0.0)
    st = est.estimate([0.1, 0.107, 0.1, 0.09])
    pts = [point_from_states(4, p, [p], [st], [None], cal) for p in (15.0, 18.5, 22.0) * 4]
    res = summarize(1, R, pts)
    kbs = [R * 0.2 * p / 4.0 for p in (15.0, 18.5, 22.0)]
    assert res.kb_n_m2 == pytest.approx(sum(kbs) / 3)
    assert res.modulus_pa == pytest.approx(res.kb_n_m2 / (math.pi * R ** 4 / 4))
    assert len(res.points) == 12 and res.as_dict()["kb_kn_mm2"] == pytest.approx(res.kb_n_m2 * 1e3)


def test_the_sequence_on_a_model_segment():
    """7.4.2's sequence through the stream and the regulators of a model segment (a stand-in
    Firmata client, test_skin_control's): 12 points, each actuator at 15.0, 18.5 and 22.0 psi, and
    the model's Kb back."""
    from host.skin_learning import learn
    from test_skin_control import ModelSegment, model_skin
    board = ModelSegment(kb=0.03)
    (res,) = learn(board, [model_skin(board)])
    assert [(p.actuator, p.setpoint_psi) for p in res.points] == [(i, p) for i in (1, 2, 3, 4)
                                                                   for p in (15.0, 18.5, 22.0)]
    assert res.kb_n_m2 == pytest.approx(0.03, rel=0.02)
    assert all(p.length_from == "eq. 7.6" for p in res.points)        # the sensor under it shortens
    assert {a for _, a, d in board.writes if d == bytes((18, 0))} == {10, 11, 12, 13}   # vented


def test_holding_pressures_on_a_model_segment():
    from host.skin_control import hold_pressures
    from test_skin_control import ModelSegment, model_skin
    board = ModelSegment(kb=0.03)
    (d,) = hold_pressures(board, [model_skin(board)], [[0.0, 0.0, 10.0, 15.0]])
    # κy = r · 0.2 · 10 / Kb = 1.1667, κx = r · 0.2 · 15 / Kb = 1.75
    assert (d["kx_per_m"], d["ky_per_m"]) == pytest.approx((1.75, 0.0175 * 2 / 0.03), abs=0.02)
    assert "kx_true_per_m" not in d
