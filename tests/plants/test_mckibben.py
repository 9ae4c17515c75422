"""McKibben chamber: Chou-Hannaford force (seed eq. 8.5), braid volume, equilibrium length."""

import math

import pytest

from plants.mckibben import McKibben, McKibbenParams

# A 30 deg braid gives round hand numbers (the seed's appendix C.1 uses theta0 = pi/6).
P30 = McKibbenParams(rest_braid_angle_rad=math.pi / 6)


def test_chou_hannaford_force_at_a_hand_computed_point():
    # seed eq. 8.5 with D0 = 1 cm, theta0 = 30 deg, p = 100 kPa, eps = 0.1 (L = 81 mm):
    #   pi D0^2 p / 4           = pi * 1e-4 * 1e5 / 4 = 7.853982 N
    #   3 (1 - eps)^2 / tan^2   = 3 * 0.81 / (1/3)   = 7.29
    #   1 / sin^2(30 deg)       = 4
    #   F = 7.853982 * (7.29 - 4) = 25.8396 N
    m = McKibben(P30)
    assert m.force_n(100e3, 0.081) == pytest.approx(25.8396, rel=1e-5)
    # at rest (eps = 0): 7.853982 * (3 * 3 - 4) = 39.270 N
    assert m.force_n(100e3, 0.090) == pytest.approx(39.2699, rel=1e-5)
    # the braid force is linear in pressure
    assert m.force_n(50e3, 0.081) == pytest.approx(25.8396 / 2, rel=1e-5)


def test_braid_geometry_and_volume_formula():
    # b = L0 / cos(30 deg) = 0.09 / 0.866025 = 0.1039230 m; n = b sin(30) / (pi D0) = 1.653987
    assert P30.thread_length_m == pytest.approx(0.1039230, rel=1e-6)
    assert P30.thread_turns == pytest.approx(1.653987, rel=1e-6)
    m = McKibben(P30)
    # V(L0) = pi D0^2 L0 / 4 = pi * 1e-4 * 0.09 / 4 = 7.068583e-6 m^3 (a cylinder)
    assert m.braid_volume_m3(0.090) == pytest.approx(7.068583e-6, rel=1e-6)
    # V(L) = L (b^2 - L^2) / (4 pi n^2): 0.08 * (0.0108 - 0.0064) / 34.377468 = 1.0239265e-5 m^3
    assert m.braid_volume_m3(0.080) == pytest.approx(1.0239265e-5, rel=1e-6)
    # the diameter at L = 80 mm: D = b sin(theta)/(n pi), cos(theta) = 0.08 / b
    th = math.acos(0.08 / P30.thread_length_m)
    assert m.diameter_at_length_m(0.08) == pytest.approx(P30.thread_length_m * math.sin(th) / (math.pi * P30.thread_turns))
    assert m.diameter_at_length_m(0.09) == pytest.approx(0.010, rel=1e-9)


def test_empty_actuator_has_its_dead_volume():
    m = McKibben(McKibbenParams(dead_volume_m3=0.5e-6))
    v0 = m.volume_m3(0.0)
    assert v0 == pytest.approx(m.braid_volume_m3(0.090) + 0.5e-6, rel=1e-12)
    m.set_length_m(1e-6)  # braid nearly flat: only the dead volume is left
    assert m.volume_m3(0.0) == pytest.approx(0.5e-6, rel=1e-3)
    with pytest.raises(ValueError):
        McKibbenParams(dead_volume_m3=0.0)


def test_equilibrium_balances_force_and_load():
    m = McKibben()
    # (below F_net(p, L0) = A p (3 cos^2 - 1) a load cannot be carried: see the rest-length test)
    for p in (20e3, 69e3, 172e3):
        for load in (0.0, 1.0):
            length = m.equilibrium_length_m(p, load)
            assert m.net_force_n(p, length) == pytest.approx(load, abs=1e-9)
            assert length < m.params.rest_length_m
    # a load lengthens the actuator at a given pressure
    assert m.equilibrium_length_m(69e3, 5.0) > m.equilibrium_length_m(69e3, 0.0)


def test_free_contraction_approaches_the_braid_limit():
    # zero braid force at theta = 54.7 deg: eps_max = 1 - 1/(sqrt(3) cos theta0) = 1 - 1/(1.732051 * 0.766044)
    #   = 1 - 1/1.326828 = 1 - 0.753677 = 0.246323 for the default 40 deg braid
    m = McKibben()
    assert 1.0 - m.params.min_free_length_m / m.params.rest_length_m == pytest.approx(0.246323, rel=1e-5)
    eps = 1.0 - m.equilibrium_length_m(1e9) / m.params.rest_length_m
    assert 0.2455 < eps < 0.246323
    # the closed form: at 172 kPa with k_b = 600 N/m, A = pi D0^2 / (4 sin^2 40deg) = 1.900881e-4 m^2
    # (A p = 32.6952 N), c = cos^2 40deg = 0.586824:
    # 3 A p c x^2 + k_b L0 x - (A p + k_b L0) = 57.5589 x^2 + 54 x - 86.6952 = 0
    #   x = (-54 + sqrt(54^2 + 4 * 57.5589 * 86.6952)) / (2 * 57.5589) = (-54 + 151.2492) / 115.1178
    #     = 0.844780
    eps172 = 1.0 - m.equilibrium_length_m(172e3) / m.params.rest_length_m
    assert eps172 == pytest.approx(1.0 - 0.844780, abs=2e-6)


def test_volume_grows_with_pressure():
    m = McKibben()
    pressures = [0.0, 1e3, 5e3, 20e3, 34e3, 69e3, 103e3, 138e3, 172e3, 190e3]
    volumes = [m.volume_m3(p) for p in pressures]
    assert all(b > a for a, b in zip(volumes, volumes[1:]))
    assert volumes[-1] > 1.15 * volumes[0]  # contracting from 9 cm swells the braid
    # and the slope dV/dp is the derivative of that curve
    for p in (5e3, 50e3, 150e3):
        v, s = m.volume_and_slope(p)
        fd = (m.volume_m3(p + 1.0) - m.volume_m3(p - 1.0)) / 2.0
        assert s == pytest.approx(fd, rel=1e-4)


def test_large_load_holds_it_at_rest_length():
    # at 10 kPa the actuator pulls at most A p (3 c - 1) = 1.9e-4 m^2 * 1e4 Pa * 0.761 = 1.45 N at L0
    # (A = pi D0^2 / (4 sin^2 40deg) = 1.900881e-4 m^2, 3 cos^2 40deg - 1 = 0.760472)
    m = McKibben()
    assert m.net_force_n(10e3, 0.09) == pytest.approx(1.900881e-4 * 1e4 * 0.760472, rel=1e-5)
    m.set_load_n(5.0)
    assert m.equilibrium_length_m(10e3) == m.params.rest_length_m
    assert m.volume_and_slope(10e3)[1] == 0.0
    m.set_load_n(1.0)
    assert m.equilibrium_length_m(10e3) < m.params.rest_length_m


def test_imposed_length_overrides_the_equilibrium():
    m = McKibben()
    rev = m.revision
    m.set_length_m(0.085)
    assert m.revision != rev
    assert m.length_m == 0.085
    assert m.volume_m3(150e3) == pytest.approx(m.braid_volume_m3(0.085) + m.params.dead_volume_m3)
    assert m.volume_and_slope(150e3)[1] == 0.0
    m.set_length_m(None)
    m.settle(150e3)
    assert m.length_m == pytest.approx(m.equilibrium_length_m(150e3))
    assert m.contraction == pytest.approx(1.0 - m.length_m / 0.09)
    with pytest.raises(ValueError):
        m.set_length_m(0.2)  # longer than the thread


def test_load_setter_bumps_revision_and_changes_equilibrium():
    m = McKibben()
    l_free = m.equilibrium_length_m(100e3)
    rev = m.revision
    m.set_load_n(3.0)
    assert m.revision == rev + 1
    assert m.load_n == 3.0
    assert m.equilibrium_length_m(100e3) > l_free


def test_parameter_validation():
    with pytest.raises(ValueError):
        McKibbenParams(rest_braid_angle_rad=math.radians(60))  # not contractile
    with pytest.raises(ValueError):
        McKibbenParams(bladder_stiffness_n_m=0.0)
    with pytest.raises(ValueError):
        McKibbenParams(damping_n_s_m=-1.0)
