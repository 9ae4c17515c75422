"""NiTi coil: Fig. 4.8 blocking force, hysteresis with minor loops, stress shift, the cold martensite's
de-twinning plateau, phase-dependent resistance, cooling, overheating, stability at dt = 10 ms,
determinism."""

import math

import numpy as np
import pytest

from plants.sma import CoilParams, SMACoil, celsius

P = CoilParams()


def blocked(current_a, seconds, dt=0.01, coil=None):
    """An isolated coil held at its installed length (the Instron test of seed sect. 4.7)."""
    c = coil or SMACoil(P)
    trace = []
    for _ in range(int(round(seconds / dt))):
        trace.append(c.step(dt, current_a, P.installed_length_m))
    return c, trace


def test_blocking_force_at_0p6_a_reproduces_fig_4_8():
    c, f = blocked(0.6, 60.0)
    # seed sect. 4.7: end value 0.756 N (its 95 % interval 0.0764 N is 10.1 % of the average)
    assert f[-1] == pytest.approx(0.756, rel=0.10)
    # the non-zero initial value: the cold (martensite) coil stretched to 97 mm still pulls, on its
    # de-twinning plateau (the seed gives no figure for it: only that it is not zero)
    cold = SMACoil(P).force_n
    assert P.detwin_start_force_n < cold < P.detwin_finish_force_n
    assert 0.05 < cold < 0.5 * f[-1]
    # a rise over seconds, not a jump: still cold after 1 s, half-way after ~10 s, near the end by 30 s
    assert f[99] == pytest.approx(cold, abs=1e-9)
    assert cold < f[999] < f[2999] <= f[-1] + 1e-9
    assert f[2999] > 0.9 * f[-1]
    assert all(b >= a - 1e-12 for a, b in zip(f, f[1:]))  # monotone while heating


def test_fig_4_8_is_reached_by_transformation_not_by_running_out_of_austenite():
    # at 60 s the blocked coil is still partly martensite: the force is set by temperature and stress
    c, _ = blocked(0.6, 60.0)
    assert 0.0 < c.martensite_fraction < 0.3
    full_austenite = P.rate_austenite_n_m * (P.installed_length_m - P.free_length_m)
    assert c.force_n < full_austenite


def test_spring_formula_and_phase_weighted_modulus():
    d, dm, n = P.wire_diameter_m, P.mean_diameter_m, P.active_turns
    assert dm == pytest.approx(3.45e-3)
    ext = P.installed_length_m - P.free_length_m
    c = SMACoil(P, detwinned_fraction=0.0)  # twinned martensite: the elastic spring of G_M
    assert c.force_n == pytest.approx(P.shear_modulus_martensite_pa * d**4 * ext / (8 * dm**3 * n), rel=1e-12)
    c.set_state(martensite_fraction=0.0)
    assert c.force_n == pytest.approx(P.shear_modulus_austenite_pa * d**4 * ext / (8 * dm**3 * n), rel=1e-12)
    c.set_state(martensite_fraction=0.25, detwinned_fraction=0.0)
    g = 0.25 * P.shear_modulus_martensite_pa + 0.75 * P.shear_modulus_austenite_pa
    assert c.force_n == pytest.approx(g * d**4 * ext / (8 * dm**3 * n), rel=1e-12)
    # de-twinned martensite lengthens the spring by delta_L per unit: F = k(xi) (L - L_f - delta_L xi_s)
    c.set_state(martensite_fraction=1.0, detwinned_fraction=0.05)
    assert P.detwin_extension_m == pytest.approx(math.sqrt(3) * P.transformation_strain * math.pi * n * dm**2 / d)
    assert c.force_n == pytest.approx(P.rate_martensite_n_m * (ext - 0.05 * P.detwin_extension_m), rel=1e-12)
    assert c.force_at(P.free_length_m - 1e-3) == 0.0  # a slack coil carries nothing
    with pytest.raises(ValueError):
        c.set_state(martensite_fraction=0.5, detwinned_fraction=0.6)


def test_cold_coil_stretches_on_a_detwinning_plateau():
    # a cold coil pulled out from its free length: elastic (G_M) up to the de-twinning stress, then a
    # plateau of low tangent stiffness (Brinson's stress-induced martensite; Dynalloy's spring data:
    # "cooling deformation force" ~70 MPa); unloading is elastic and keeps the stretch
    c = SMACoil(P, length_m=P.free_length_m, detwinned_fraction=0.0)
    lengths = np.linspace(P.free_length_m, 0.130, 400)
    forces = [c.step(0.01, 0.0, L) for L in lengths]
    tau = [P.surface_shear_stress_pa(f) for f in forces]
    assert max(tau) < P.detwin_finish_shear_pa  # never beyond the plateau's top
    assert 55e6 < P.surface_shear_stress_pa(SMACoil(P).force_n) < 100e6  # the installed cold coil
    k_m = P.rate_martensite_n_m
    early = np.searchsorted(lengths, P.free_length_m + 0.5 * P.detwin_start_force_n / k_m)
    assert forces[early] == pytest.approx(k_m * (lengths[early] - P.free_length_m), rel=1e-9)  # elastic
    tangent = (forces[-1] - forces[-50]) / (lengths[-1] - lengths[-50])
    assert 0.0 < tangent < 0.1 * k_m  # the plateau
    assert c.detwinned_fraction > 0.05 and c.martensite_fraction == 1.0
    xs = c.detwinned_fraction
    f_back = c.step(0.01, 0.0, 0.110)  # unloading: elastic, the de-twinning stays
    assert c.detwinned_fraction == xs
    assert f_back == pytest.approx(forces[-1] - k_m * 0.020, rel=1e-9)
    assert c.step(0.01, 0.0, 0.060) == 0.0  # shorter than its de-twinned length: slack
    # heating recovers the stretch (the shape memory): the hot coil pulls from its free length again
    for _ in range(3000):
        c.step(0.01, 0.7, 0.060)
    assert c.martensite_fraction < 0.01 and c.detwinned_fraction < 0.001
    assert c.force_n > 0.8 * P.rate_austenite_n_m * (0.060 - P.free_length_m)
    # a hot coil's martensite does not de-twin under the blocking force (the critical stress rises
    # with temperature above Ms, Brinson's C_M (T - Ms))
    b, _ = blocked(0.6, 20.0)
    assert 0.0 < b.martensite_fraction and b.detwinned_fraction < 0.1 * b.martensite_fraction


def test_resistance_changes_with_phase():
    area = math.pi * P.wire_diameter_m**2 / 4
    length = math.pi * P.mean_diameter_m * P.active_turns
    c = SMACoil(P)
    assert c.resistance_ohm == pytest.approx(80e-8 * length / area, rel=1e-12)
    c.set_state(martensite_fraction=0.0)
    assert c.resistance_ohm == pytest.approx(100e-8 * length / area, rel=1e-12)
    # heating through the transformation raises the resistance by the resistivity ratio
    c, _ = blocked(0.7, 30.0)
    assert c.martensite_fraction < 0.05
    assert c.resistance_ohm / SMACoil(P).resistance_ohm == pytest.approx(1.25, abs=0.02)
    assert c.voltage_v == pytest.approx(0.7 * c.resistance_ohm)
    assert c.power_w == pytest.approx(0.49 * c.resistance_ohm)


def crossing_temperatures(length_m):
    """Temperatures at which xi passes 0.5 on a slow current ramp up and back down (quasi-static)."""
    c = SMACoil(P, length_m=length_m)
    dt, ramp = 0.02, 200.0
    up = down = None
    steps = int(ramp / dt)
    for k in range(2 * steps):
        i = 0.75 * (k / steps if k < steps else 2.0 - k / steps)
        xi0 = c.martensite_fraction
        c.step(dt, i)
        if up is None and xi0 > 0.5 >= c.martensite_fraction:
            up = (c.temperature_k, c.force_n)
        if up is not None and down is None and xi0 < 0.5 <= c.martensite_fraction:
            down = (c.temperature_k, c.force_n)
    return up, down


def test_hysteresis_heating_and_cooling_temperatures_differ():
    # a slack coil (shorter than its free length) carries no stress: the zero-stress temperatures
    (t_up, f_up), (t_down, f_down) = crossing_temperatures(P.free_length_m * 0.9)
    assert f_up == f_down == 0.0
    mid_a = (P.austenite_start_k + P.austenite_finish_k) / 2
    mid_m = (P.martensite_start_k + P.martensite_finish_k) / 2
    assert t_up == pytest.approx(mid_a, abs=1.5)
    assert t_down == pytest.approx(mid_m, abs=1.5)
    assert t_up - t_down > 20.0


def test_stress_raises_the_transformation_temperatures():
    (t_free, _), (t_free_down, _) = crossing_temperatures(P.free_length_m * 0.9)
    (t_up, f_up), (t_down, f_down) = crossing_temperatures(P.installed_length_m)
    assert f_up > 0.3 and f_down > 0.3
    # Clausius-Clapeyron: the crossing moves up by kappa * F at the crossing (to within the ramp's lag)
    assert t_up - t_free == pytest.approx(P.shift_k_per_n * f_up, abs=2.0)
    assert t_down - t_free_down == pytest.approx(P.shift_k_per_n * f_down, abs=2.0)
    assert t_up - t_free > 15.0
    # and the shifted temperatures the coil reports
    c = SMACoil(P)
    mf, ms, as_, af = c.transformation_temperatures_k()
    assert as_ - P.austenite_start_k == pytest.approx(P.shift_k_per_n * c.force_n)
    assert mf < ms <= as_ < af


def test_current_off_response_is_first_order():
    c, _ = blocked(0.6, 60.0)
    tau = P.thermal_time_constant_s
    assert 1.5 < tau < 5.0  # the rise and fall of Fig. 4.8 take seconds, well inside 60 s / 120 s
    dt = 0.01
    temps = []
    for _ in range(int(120 / dt)):
        c.step(dt, 0.0)
        temps.append(c.temperature_k - P.ambient_k)
    assert c.martensite_fraction == 1.0  # fully back before the next cycle (120 s off)
    # after the reverse transformation (below Mf', ~60 C) the decay is exponential with m c / (h S)
    i1 = next(i for i, t in enumerate(temps) if t < 20.0)
    i2 = i1 + int(round(tau / dt))
    assert temps[i2] / temps[i1] == pytest.approx(math.exp(-1.0), rel=0.02)


def test_steady_temperatures_and_overheating_flag():
    assert P.steady_temperature_k(0.6) < P.overheat_limit_k < P.steady_temperature_k(0.7)
    c, _ = blocked(0.6, 60.0)
    assert not c.overheated
    c, _ = blocked(0.7, 60.0)
    assert c.overheated
    assert c.temperature_k == pytest.approx(P.steady_temperature_k(0.7, c.martensite_fraction), abs=0.5)
    strict = CoilParams(overheat_limit_k=celsius(100.0))
    c, _ = blocked(0.6, 60.0, coil=SMACoil(strict))
    assert c.overheated


def test_stable_and_consistent_at_10_ms_and_beyond():
    _, f1 = blocked(0.6, 60.0, dt=0.001)
    _, f10 = blocked(0.6, 60.0, dt=0.01)
    _, f100 = blocked(0.6, 60.0, dt=0.1)
    assert f10[-1] == pytest.approx(f1[-1], rel=0.005)
    assert f100[-1] == pytest.approx(f1[-1], rel=0.02)
    # at the same instants the 10 ms run follows the 1 ms one
    for t in (3.0, 5.0, 10.0, 20.0):
        assert f10[int(t / 0.01) - 1] == pytest.approx(f1[int(t / 0.001) - 1], abs=0.01)
    # a hot coil switched off at dt = 0.1 s cools without overshoot below ambient
    c, _ = blocked(0.7, 20.0, dt=0.1)
    for _ in range(600):
        c.step(0.1, 0.0)
        assert c.temperature_k >= P.ambient_k - 1e-9
        assert 0.0 <= c.martensite_fraction <= 1.0


def test_stretching_a_hot_coil_induces_martensite_at_once():
    c, _ = blocked(0.6, 60.0)
    xi = c.martensite_fraction
    # inside a transformation a small stretch lowers the stress-shifted temperature a little and the
    # fraction follows a minor branch at once (no waiting for the major cooling branch)
    a = SMACoil(P)
    a.set_state(temperature_k=c.temperature_k, martensite_fraction=xi, detwinned_fraction=c.detwinned_fraction)
    a.step(0.001, 0.6, P.installed_length_m)
    a.step(0.001, 0.6, P.installed_length_m + 0.005)
    small = a.martensite_fraction - xi
    c.step(0.001, 0.6, P.installed_length_m + 0.04)
    large = c.martensite_fraction - xi
    assert 0.0 < small < large
    assert large > 0.01  # past the hysteresis too: stress-induced martensite


def test_minor_loops_respond_at_once_and_rejoin_the_major_loop():
    # heat a blocked coil partway through its transformation, then cut the current: on the flat minor
    # loops of a major-loop envelope nothing moved until the wire had cooled across the hysteresis
    # (~26 K); with the rescaled (Liang-Rogers) branches the fraction turns back at once
    c, _ = blocked(0.6, 10.0)
    xi_r, t_r = c.martensite_fraction, c.temperature_k
    assert 0.2 < xi_r < 0.9
    trace = []
    while c.temperature_k > t_r - 5.0:
        c.step(0.01, 0.0)
        trace.append(c.martensite_fraction)
    assert trace[-1] > xi_r + 0.01  # 5 K of cooling already re-forms martensite
    assert all(b >= a for a, b in zip(trace, trace[1:]))
    # and reheating turns it back at once too
    xi_c = c.martensite_fraction
    c.step(0.01, 0.6)
    for _ in range(20):
        c.step(0.01, 0.6)
    assert c.martensite_fraction < xi_c
    # a complete transformation wipes the minor loops out: the next cooling is the major branch
    slack = P.free_length_m * 0.9  # no stress: the major loop's own temperatures
    c = SMACoil(P, length_m=slack)
    for _ in range(3000):
        c.step(0.01, 0.7)
    assert c.martensite_fraction == 0.0
    while c.temperature_k > P.martensite_start_k + 0.5:
        c.step(0.01, 0.0)
        assert c.martensite_fraction == 0.0
    for _ in range(2000):
        c.step(0.01, 0.0)
    assert c.martensite_fraction == 1.0


def test_deterministic():
    a = [SMACoil(P), SMACoil(P)]
    for k in range(3000):
        i = 0.7 if (k // 500) % 2 == 0 else 0.1
        length = P.installed_length_m - 0.01 * math.sin(k / 300)
        fa = a[0].step(0.01, i, length)
        fb = a[1].step(0.01, i, length)
        assert fa == fb
    assert a[0].temperature_k == a[1].temperature_k


def test_parameter_validation():
    with pytest.raises(ValueError):
        CoilParams(installed_length_m=0.02)
    with pytest.raises(ValueError):
        CoilParams(martensite_start_k=celsius(70.0))  # Ms above As: branches would cross
    with pytest.raises(ValueError):
        CoilParams(shear_modulus_martensite_pa=40e9)
    with pytest.raises(ValueError):
        SMACoil(P, martensite_fraction=1.5)
