"""Cylindrical segment (seed sect. 8.1.2): stiffness from geometry, Timoshenko buckling (eq. 8.31),
constant-curvature kinematics with twist (eqs. 8.12-8.15), compliance law (eq. 8.19)."""

import math

import numpy as np
import pytest

from plants.segment import (MATERIALS, SegmentParams, cap_transform, cylinder_transform, segment_transform,
                            stack_transforms, timoshenko_buckling_force_n)

DS = SegmentParams(MATERIALS["dragonskin10"], 0.0175, 0.100)


def test_stiffness_of_the_chapter7_dragon_skin_segment_by_hand():
    # I = pi r^4 / 4 = pi * 0.0175^4 / 4 = 7.366176e-8 m^4
    assert DS.second_moment_m4 == pytest.approx(7.366176e-8, rel=1e-6)
    # K_b = E I = 265e3 * 7.366176e-8 = 0.0195204 N m^2 = 19.52 kN mm^2 (seed: learned 65, sect. 7.4.2)
    assert DS.bending_stiffness_n_m2 == pytest.approx(0.0195204, rel=1e-5)
    # K_a = E A = 265e3 * pi * 0.0175^2 = 254.960 N; K_t = G J, G = E/3, J = 2 I -> 0.0130136 N m^2
    assert DS.axial_stiffness_n == pytest.approx(254.960, rel=1e-5)
    assert DS.torsional_stiffness_n_m2 == pytest.approx(0.0130136, rel=1e-5)
    # Smooth-Sil: ratio of the moduli
    ss = SegmentParams(MATERIALS["smoothsil935"], 0.0175, 0.100)
    assert ss.bending_stiffness_n_m2 / DS.bending_stiffness_n_m2 == pytest.approx(536 / 265)


def test_hollow_core_and_extra_skin_stiffness():
    h = SegmentParams(MATERIALS["dragonskin10"], 0.0175, 0.1, inner_radius_m=0.009)
    assert h.second_moment_m4 == pytest.approx(math.pi * (0.0175**4 - 0.009**4) / 4)
    assert h.area_m2 == pytest.approx(math.pi * (0.0175**2 - 0.009**2))
    e = SegmentParams(MATERIALS["dragonskin10"], 0.0175, 0.1, extra_bending_stiffness_n_m2=0.01)
    assert e.bending_stiffness_n_m2 == pytest.approx(0.0295204, rel=1e-5)  # eq. 8.4a


def test_timoshenko_buckling_eq_8_31_by_hand():
    # pi^2 E I / (4 l^2) = 9.8696 * 0.0195204 / 0.04 = 4.81646 N; K_s = 6 * 1.5 / 10 = 0.9;
    # K_s G A = 0.9 * 88333 * 9.62113e-4 = 76.4880 N; F = 4.81646 / (1 + 4.81646 / 76.4880) = 4.53113 N
    assert DS.buckling_force_n == pytest.approx(4.53113, rel=1e-5)
    assert timoshenko_buckling_force_n(265e3, 0.5, DS.second_moment_m4, DS.area_m2, 0.1) == DS.buckling_force_n


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def test_eq_8_13_is_the_arc_turned_by_alpha_about_the_original_axis():
    k1, k2, lam, alpha, l = 3.0, -2.0, 0.97, 0.4, 0.1
    T = cylinder_transform((k1, k2, lam, alpha), l)
    kappa, phi = math.hypot(k1, k2), math.atan2(k2, k1)
    th = kappa * lam * l
    # Webster & Jones arc: Rz(phi) Ry(theta) Rz(-phi), tip at ((1 - cos th) / kappa along phi, sin th / kappa)
    ry = np.array([[math.cos(th), 0, math.sin(th)], [0, 1, 0], [-math.sin(th), 0, math.cos(th)]])
    R = _rz(alpha) @ _rz(phi) @ ry @ _rz(-phi)
    p = _rz(alpha) @ np.array([math.cos(phi) * (1 - math.cos(th)) / kappa, math.sin(phi) * (1 - math.cos(th)) / kappa,
                               math.sin(th) / kappa])
    assert np.allclose(T[:3, :3], R, atol=1e-12)
    assert np.allclose(T[:3, 3], p, atol=1e-12)
    # a printed entry of eq. 8.13: (1,1) = c_phi v_theta c_(alpha+phi) + c_alpha
    assert T[0, 0] == pytest.approx(math.cos(phi) * (math.cos(th) - 1) * math.cos(alpha + phi) + math.cos(alpha))


def test_straight_and_pure_twist_limits():
    T = cylinder_transform((0.0, 0.0, 0.9, 0.0), 0.1)
    assert np.allclose(T, np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.09], [0, 0, 0, 1]]))
    T = cylinder_transform((0.0, 0.0, 1.0, 0.3), 0.1)
    assert np.allclose(T[:3, :3], _rz(0.3)) and T[2, 3] == pytest.approx(0.1)
    # tiny curvature is continuous with zero curvature
    assert np.allclose(cylinder_transform((1e-9, 0, 1, 0), 0.1), cylinder_transform((0, 0, 1, 0), 0.1), atol=1e-9)


def test_end_caps_and_stacking_eqs_8_12_8_14_8_15():
    assert np.allclose(cap_transform(0.01)[:3, 3], (0, 0, 0.01))
    p = SegmentParams(cap_length_m=0.01)
    assert segment_transform((0, 0, 1, 0), p)[2, 3] == pytest.approx(0.12)
    # eq. 8.14 z entry: kappa^-1 s_theta + (1 + c_theta) l_cap
    k = 5.0
    T = segment_transform((k, 0, 1, 0), p)
    assert T[2, 3] == pytest.approx(math.sin(0.5) / k + (1 + math.cos(0.5)) * 0.01)
    assert T[0, 3] == pytest.approx((1 - math.cos(0.5)) / k + math.sin(0.5) * 0.01)
    two = stack_transforms([(k, 0, 1, 0), (k, 0, 1, 0)], [p, p])
    assert np.allclose(two[1], T @ T)
    # by hand: the second segment's top is the first's offset (x1, z1) turned by the first's 0.5 rad
    # about y and added to it; the two bends add up to 1 rad
    th, x1, z1 = 0.5, T[0, 3], T[2, 3]
    assert two[1][0, 3] == pytest.approx(x1 + math.cos(th) * x1 + math.sin(th) * z1, rel=1e-12)
    assert two[1][2, 3] == pytest.approx(z1 - math.sin(th) * x1 + math.cos(th) * z1, rel=1e-12)
    assert two[1][0, 2] == pytest.approx(math.sin(1.0), rel=1e-12) and two[1][2, 2] == pytest.approx(math.cos(1.0))


def test_compliance_law_sign_convention():
    # a moment about +e2 bends towards +e1; about +e1 towards -e2; tension stretches; +M3 twists +alpha
    k1, k2, lam, al = DS.predicted_state((0.0, 0.01), 2.0, 0.001)
    assert k1 == pytest.approx(0.01 / DS.bending_stiffness_n_m2) and k2 == 0.0
    assert lam == pytest.approx(1 + 2.0 / DS.axial_stiffness_n)
    assert al == pytest.approx(0.1 * 0.001 / DS.torsional_stiffness_n_m2)
    assert DS.predicted_state((0.01, 0.0), 0.0, 0.0)[1] < 0
