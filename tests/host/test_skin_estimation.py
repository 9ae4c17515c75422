"""Eqs. 6.1, 6.2 and 7.1 in Fig. 7.1c's numbering, the reliable-sensor choice of 6.1.1, unique
initial lengths and the corrective offset of 7.4.1 / eq. 6.5, against hand-computed cases."""

import math

import pytest

from host.skin import LAB_LAYOUTS, lab_layouts
from host.skin_estimation import (EstimationError, Estimator, apply_offset, kappa_compressed, kappa_phi,
                                  kappa_stretched, kappa_two_sensors, tip_position)

R = 0.0175


def test_the_equations_by_hand():
    # eq. 6.1: (103.5 − 96.5) mm / (2 · 100 mm · 17.5 mm) = 7 / 3500 mm⁻¹ = 2 m⁻¹
    assert kappa_two_sensors(0.1035, 0.0965, 0.1, R) == pytest.approx(2.0)
    # eq. 6.2 / 7.1: 3.5 / (100 · 17.5) mm⁻¹ = 2 m⁻¹ from either side
    assert kappa_stretched(0.1035, 0.1, R) == pytest.approx(2.0)
    assert kappa_compressed(0.0965, 0.1, R) == pytest.approx(2.0)
    k, phi = kappa_phi(3.0, 4.0)
    assert k == 5.0 and phi == pytest.approx(math.atan2(4, 3))


def test_both_taut_sensors_use_eq_6_1():
    est = Estimator((0.1, 0.1, 0.1, 0.1), R, offset=0.0)
    s = est.estimate([0.1, 0.1007, 0.1, 0.0999])
    # ½(0.7/1.75 + 0.1/1.75) = 0.228571 m⁻¹ = eq. 6.1's (100.7 − 99.9)/(2 · 100 · 17.5) mm⁻¹
    assert s.kx == pytest.approx(0.0008 / 0.0035)
    assert s.equations == {"x": "6.1", "y": "6.1"} and s.used["x"] == (2, 4)
    assert s.ky == pytest.approx(0.0)


def test_a_slack_sensor_is_left_out_eq_6_2():
    est = Estimator((0.1, 0.1, 0.1, 0.1), R, offset=0.0)
    s = est.estimate([0.1, 0.1035, 0.1, 0.090])       # sensor 4 is 10 mm short: slack
    assert s.used["x"] == (2,) and s.equations["x"] == "6.2"
    assert s.kx == pytest.approx(2.0)
    assert 4 in s.excluded and "slack" in s.excluded[4]
    assert not s.degraded


def test_unique_initial_lengths():
    l0 = (0.1004, 0.1033, 0.1017, 0.0984)            # 7.4.1's initial lengths
    est = Estimator(l0, 0.0186, offset=0.0)
    s = est.estimate([0.1004, 0.1060, 0.1017, 0.0960])
    assert s.used["x"] == (2,)
    assert s.kx == pytest.approx((0.1060 - 0.1033) / (0.1033 * 0.0186))
    s2 = Estimator(l0, 0.0186, offset=0.0, unique_lengths=False).estimate([0.1004, 0.1060, 0.1017, 0.0960])
    lseg = sum(l0) / 4
    assert s2.kx == pytest.approx((0.1060 - lseg) / (lseg * 0.0186))


def test_corrective_offset():
    assert apply_offset(3.0, 0.0, 1.5) == pytest.approx((4.5, 0.0))
    assert apply_offset(3.0, 4.0, 1.5) == pytest.approx((3.9, 5.2))     # κ 5 → 6.5 along φ
    assert apply_offset(0.75, 0.0, 1.5) == pytest.approx((1.5, 0.0))    # phased in: 0.75 + 1.5 · 0.5
    assert apply_offset(0.0, 0.0, 1.5) == (0.0, 0.0)                    # a straight segment stays straight
    est = Estimator((0.1,) * 4, R)                                       # default offset 1.5
    s = est.estimate([0.1, 0.1035, 0.1, 0.090])
    assert (s.kx_raw, s.kx) == pytest.approx((2.0, 3.5))


def test_both_sensors_of_an_axis_slack_use_both():
    """Opposing actuators pulling together shorten the segment: both sensors of an axis slack by the
    same 3 mm are no bend (eq. 6.1's difference), where either alone (eq. 6.2) would read -1.6 1/m;
    a bend on top of the shortening shows as the difference."""
    est = Estimator((0.1,) * 4, R, offset=0.0)
    s = est.estimate([0.097] * 4)
    assert (s.kx, s.ky) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert s.used == {"x": (2, 4), "y": (1, 3)} and s.equations == {"x": "6.1", "y": "6.1"} and s.degraded
    s = est.estimate([0.097, 0.0985, 0.097, 0.0955])
    assert s.kx == pytest.approx(kappa_two_sensors(0.0985, 0.0955, 0.1, R)) and s.ky == pytest.approx(0.0)
    assert s.kx == pytest.approx(0.003 / (2 * 0.1 * R))


def test_missing_and_out_of_range_sensors():
    est = Estimator((0.1,) * 4, R, offset=0.0, ranges=((0.095, 0.12),) * 4)
    # sensor 2 lost; sensor 4 is the only one left on x, slack but used (eq. 6.2 allows it): degraded
    s = est.estimate({1: 0.1, 2: None, 3: 0.1, 4: 0.0965})
    assert s.used["x"] == (4,) and s.degraded and s.kx == pytest.approx(2.0)
    # an out-of-range length is not used
    s = est.estimate([0.1, 0.1035, 0.1, 0.070])
    assert s.used["x"] == (2,) and "calibrated range" in s.excluded[4]
    with pytest.raises(EstimationError, match="neither vertical sensor 2 nor vertical sensor 4"):
        est.estimate([0.1, None, 0.1, None])


def test_tip_position():
    assert tip_position(0.0, 0.0, 0.1) == (0.0, 0.0, 0.1)
    k = math.pi / 2 / 0.1                                   # a quarter circle
    x, y, z = tip_position(0.0, k, 0.1)
    assert (x, y, z) == pytest.approx((0.0, 1 / k, 1 / k))


def test_the_lab_layouts():
    one, two = LAB_LAYOUTS
    assert one.regulators == (10, 11, 12, 13) and one.vertical == (20, 21, 22, 23) and one.horizontal == (24, 25)
    assert two.regulators == (14, 15, 16, 17) and two.boards == (26, 27, 28, 29, 30, 31)
    assert one.sensor_name(21) == "vertical sensor 2 of skin 1"
    assert two.sensor_name(31) == "horizontal sensor 2 of skin 2"
    assert one.actuator_name(13) == "actuator 4 of skin 1"
    assert lab_layouts(1) == (one,)
    with pytest.raises(ValueError):
        lab_layouts(3)
