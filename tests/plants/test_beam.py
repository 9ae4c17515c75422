"""SMA-driven soft beams (seed chapter 4): stiffness ordering, open-loop settling at the PWM-30
current, activation threshold, speed at full current, snap-through of the narrowed joint, stops,
jig and scale, the compliant outside (scale angle vs span angle), material-dependent creep, friction's
hysteresis under the jig, gauge calibration, stability at dt = 10 ms, quiet steps, determinism."""

import math
from dataclasses import replace

import numpy as np
import pytest

from plants.beam import (BEAMS, DRAGON_SKIN_10_SLOW_CREEP_FRACTION, OPEN_LOOP_STEP_CURRENT_A,
                         SMOOTH_SIL_935_CREEP_FRACTION, Beam, BeamParams)

NAMES = ("prismatic", "nonprismatic", "nonhomogeneous")
DEG = math.pi / 180


def run(beam, current_left, current_right=0.0, seconds=90.0, dt=0.01):
    """Constant (or callable of time) currents; the angle trace in degrees."""
    n = int(round(seconds / dt))
    out = np.empty(n)
    for k in range(n):
        t = (k + 1) * dt
        il = current_left(t) if callable(current_left) else current_left
        ir = current_right(t) if callable(current_right) else current_right
        out[k] = beam.step(dt, il, ir)
    return np.degrees(out)


def settling_time(trace_deg, dt, band_deg):
    """Last time the trace is outside +-band around its final value."""
    outside = np.nonzero(np.abs(trace_deg - trace_deg[-1]) > band_deg)[0]
    return 0.0 if len(outside) == 0 else (outside[-1] + 1) * dt


def test_presets_follow_section_4_2_1():
    p, n, h = (BEAMS[k] for k in NAMES)
    assert p.length_m == n.length_m == h.length_m == pytest.approx(0.168)
    assert p.joint_length_m == 0.0
    assert n.joint_length_m == h.joint_length_m == pytest.approx(0.008)  # 168 - 2 x 80 mm
    assert n.joint_width_m < n.width_m and h.joint_width_m == n.joint_width_m
    assert p.body_modulus_pa == n.joint_modulus_pa == 536e3  # Smooth-Sil 935
    assert h.joint_modulus_pa == 265e3  # Dragon Skin 10 Slow
    assert p.span_m == pytest.approx(0.088)  # sensor brackets 40 mm from the ends (sect. 4.2.3)
    assert p.lead_length_m == pytest.approx(0.021)  # 118 mm anchor to anchor, 97 mm of coil
    for name in NAMES:
        assert Beam(name).coil_lengths_m(0.0) == pytest.approx((0.097, 0.097), abs=1e-8)


def test_bending_stiffness_from_material_and_section():
    p = BEAMS["prismatic"]
    ei = 536e3 * p.thickness_m * p.width_m**3 / 12
    assert p.bending_stiffness_nm_rad == pytest.approx(ei / 0.088, rel=1e-12)
    h = BEAMS["nonhomogeneous"]
    ei_joint = 265e3 * h.thickness_m * h.joint_width_m**3 / 12
    assert h.bending_stiffness_nm_rad == pytest.approx(1 / (0.080 / ei + 0.008 / ei_joint), rel=1e-12)


def test_stiffness_ordering_nonhomogeneous_softest():
    k = [BEAMS[n].bending_stiffness_nm_rad for n in NAMES]
    assert k[0] > k[1] > k[2]
    # the whole joint with cold coils, gauges and struts, as the jig feels it at 30 deg (once the span
    # has settled behind the outside)
    torque = []
    for name in NAMES:
        b = Beam(name)
        b.jig.hold(30 * DEG)
        run(b, 0.0, seconds=3.0)
        torque.append(b.jig.torque_nm)
    assert torque[0] > torque[1] > torque[2] > 0.0


def test_nonhomogeneous_needs_less_force_and_power_for_the_same_angle():
    # the same current bends the soft joint further; a smaller one brings it to the prismatic's angle
    final = {}
    for name in ("prismatic", "nonhomogeneous"):
        final[name] = run(Beam(name), OPEN_LOOP_STEP_CURRENT_A, seconds=60.0)[-1]
    assert final["nonhomogeneous"] > final["prismatic"] + 5.0
    lo, hi = 0.45, OPEN_LOOP_STEP_CURRENT_A  # bisect the current that gives the prismatic angle
    for _ in range(7):
        mid = 0.5 * (lo + hi)
        if run(Beam("nonhomogeneous"), mid, seconds=60.0, dt=0.02)[-1] > final["prismatic"]:
            hi = mid
        else:
            lo = mid
    b = Beam("nonhomogeneous")
    run(b, hi, seconds=60.0)
    p = Beam("prismatic")
    run(p, OPEN_LOOP_STEP_CURRENT_A, seconds=60.0)
    assert b.electrical_power_w < 0.9 * p.electrical_power_w
    assert b.left_coil.force_n - b.right_coil.force_n < p.left_coil.force_n - p.right_coil.force_n


@pytest.mark.parametrize("name", NAMES)
def test_open_loop_step_settles_within_the_seed_range(name):
    # seed sect. 4.8: PWM 30 on one coil for 90 s; open-loop settling 7.5-42.3 s
    b = Beam(name)
    trace = run(b, OPEN_LOOP_STEP_CURRENT_A, seconds=90.0)
    final = trace[-1]
    assert 15.0 < final < 55.0  # a steady angle short of the stop
    ts = settling_time(trace, 0.01, band_deg=0.02 * final)
    assert 7.5 <= ts <= 45.0
    assert abs(b.angular_velocity) < 1e-3
    # the other coil mirrors it
    mirrored = run(Beam(name), 0.0, OPEN_LOOP_STEP_CURRENT_A, seconds=90.0)
    assert mirrored[-1] == pytest.approx(-final, abs=1e-9)


def test_activation_threshold_makes_a_slow_ramp_lag():
    # sect. 4.8: a ramp 0 -> PWM 30 over 90 s shows nothing until the coil reaches its transformation
    # temperature, then changes quickly
    for name in NAMES:
        i30 = OPEN_LOOP_STEP_CURRENT_A
        ramp = run(Beam(name), lambda t: i30 * min(t / 90.0, 1.0), seconds=120.0)
        step = run(Beam(name), i30, seconds=120.0)
        final = ramp[-1]
        assert final == pytest.approx(step[-1], abs=1.0)
        assert abs(ramp[int(60 / 0.01) - 1]) < 0.5  # two thirds of the ramp: no motion yet
        t10 = np.argmax(ramp > 0.1 * final) * 0.01
        t90 = np.argmax(ramp > 0.9 * final) * 0.01
        assert t10 > 60.0 and t90 - t10 < 20.0
        # tracking a ramp reference is much worse than a step's own approach
        ref = final * np.minimum(np.arange(1, len(ramp) + 1) * 0.01 / 90.0, 1.0)
        assert np.abs(ramp - ref)[: int(90 / 0.01)].mean() > 0.25 * final


@pytest.mark.parametrize("name", NAMES)
def test_full_current_moves_30_deg_within_a_few_seconds(name):
    trace = run(Beam(name), 0.7, seconds=10.0)
    t30 = (np.argmax(trace >= 30.0) + 1) * 0.01
    assert trace.max() >= 30.0
    assert 2.0 < t30 < 6.5


def test_cooling_returns_the_beam():
    # most of the way, not to zero: the antagonist was stretched on its de-twinning plateau and keeps
    # that stretch, while the cooled coil re-forms twinned martensite at its short length, so the beam
    # rests a few degrees towards the side that last pulled (sect. 4.8: "the system did not return to
    # 0 deg before it started the next test"); the next pull the other way brings it back
    b = Beam("prismatic")
    run(b, 0.7, seconds=6.0)
    peak = math.degrees(b.angle_rad)
    assert peak > 30.0
    trace = run(b, 0.0, seconds=30.0)
    assert 0.0 < trace[-1] < 0.2 * peak
    assert b.left_coil.martensite_fraction == 1.0
    assert b.right_coil.detwinned_fraction > b.left_coil.detwinned_fraction
    run(b, 0.0, 0.7, seconds=6.0)
    trace = run(b, 0.0, seconds=30.0)
    assert -0.2 * peak < trace[-1] < 0.0


def test_narrowed_joint_snaps_through():
    # the non-prismatic joint alone has a negative-stiffness band around its kink; the others do not
    def joint_slope(name, th):
        b = Beam(name)
        p = b.params
        h = 1e-5
        m = lambda x: p.bending_stiffness_nm_rad * x - b._kink_torque(x)[0]  # restoring moment
        return (m(th + h) - m(th - h)) / (2 * h)

    kink = BEAMS["nonprismatic"].kink_angle_rad
    assert joint_slope("nonprismatic", kink) < 0.0
    assert joint_slope("nonprismatic", -kink) < 0.0
    assert joint_slope("nonprismatic", 0.0) > 0.0
    for name in ("prismatic", "nonhomogeneous"):
        assert BEAMS[name].kink_moment_drop_nm == 0.0
    # in operation: on a slow ramp the non-prismatic beam jumps across the band (the fastest motion)
    peak = {}
    for name in NAMES:
        b = Beam(name)
        w = 0.0
        i30 = OPEN_LOOP_STEP_CURRENT_A
        for k in range(1, 10001):
            b.step(0.01, i30 * min(k * 0.01 / 90.0, 1.0), 0.0)
            w = max(w, abs(b.angular_velocity))
        peak[name] = w
    assert peak["nonprismatic"] > 1.3 * max(peak["prismatic"], peak["nonhomogeneous"])


def test_hard_stops_at_the_angle_limit():
    p = replace(BEAMS["nonhomogeneous"], angle_limit_rad=20 * DEG)
    b = Beam(p)
    trace = run(b, 0.7, seconds=15.0)
    assert trace.max() == pytest.approx(20.0, abs=1e-9)
    assert b.angle_rad == pytest.approx(20 * DEG)
    assert b.angular_velocity == 0.0
    trace = run(b, 0.0, 0.7, seconds=25.0)
    assert trace.min() == pytest.approx(-20.0, abs=1e-9)
    # the default range is +-60 deg and is never exceeded
    b = Beam("nonhomogeneous")
    for _ in range(4):
        assert np.abs(run(b, 0.7, 0.0, seconds=8.0)).max() <= 60.0 + 1e-9
        assert np.abs(run(b, 0.0, 0.7, seconds=8.0)).max() <= 60.0 + 1e-9


def test_jig_hold_and_release():
    b = Beam("nonprismatic")
    b.jig.hold(45 * DEG)
    assert b.held and b.jig.holding
    run(b, 0.0, seconds=2.0)
    cold = b.span_angle_rad
    for _ in range(500):
        b.step(0.01, 0.7, 0.0)  # the coil heats against the jig
    # the jig holds the scale angle; the span, behind the outside, turned less, and the hot coil pulls it
    # further (loading the outside more)
    assert b.angle_rad == 45 * DEG and b.angular_velocity == 0.0
    th = b.span_angle_rad
    assert 0.0 < cold < th < 45 * DEG and b.outside_deflection_rad == pytest.approx(45 * DEG - th)
    assert b.left_coil.length_m == pytest.approx(b.coil_lengths_m(th)[0], rel=1e-3)  # they follow the span
    run(b, 0.0, seconds=30.0)  # cooled again, at rest, ~0.5 deg on: the heated coil's de-twinning memory
    th = b.span_angle_rad
    assert b.span_angular_velocity == 0.0 and th == pytest.approx(cold, abs=0.6 * DEG)
    # at rest the jig's torque (through the outside) balances the span's, up to the pads' friction
    p = b.params
    assert abs(b.jig.torque_nm + b.static_torque_nm()) <= p.friction_torque_nm * p.static_friction_ratio + 1e-12
    rl, rr = b.gauge_resistances_ohm()
    assert rl == pytest.approx(b.left_gauge.resistance_at(th))  # the gauges read the span
    assert rr > rl  # the convex (right) side is stretched
    b.jig.release()
    assert not b.held and b.jig.torque_nm == 0.0
    run(b, 0.0, seconds=30.0)
    assert 0.0 < b.angle_rad < 10 * DEG  # back but for the antagonist's de-twinned stretch
    with pytest.raises(ValueError):
        b.jig.hold(61 * DEG)


def test_outside_is_exact_while_free_and_bends_under_the_jig():
    # free, nothing acts beyond the moving bracket: the scale reads the span exactly, whatever the coils do
    for name in NAMES:
        b = Beam(name)
        rng = np.random.default_rng(3)
        for _ in range(2000):
            il, ir = rng.uniform(0, 0.7, 2)
            b.step(0.01, il, ir)
            assert b.angle_rad == b.span_angle_rad and b.outside_deflection_rad == 0.0
            assert b.angular_velocity == b.span_angular_velocity
    # held, the outside carries the holding torque and bends by it (k_o = E I / L_free once its creep
    # has relaxed): the scale angle is the span angle plus that
    for name in NAMES:
        b = Beam(name)
        p = b.params
        assert p.outside_stiffness_nm_rad == pytest.approx(
            p.body_modulus_pa * p.thickness_m * p.width_m**3 / 12 / p.jig_free_length_m, rel=1e-12)
        b.jig.hold(40 * DEG)
        run(b, 0.0, seconds=120.0)
        phi = b.outside_deflection_rad
        assert phi > 1 * DEG and b.span_angle_rad + phi == pytest.approx(40 * DEG, abs=1e-12)
        assert phi == pytest.approx(b.jig.torque_nm / p.outside_stiffness_nm_rad, rel=1e-3)
        b.jig.hold(-40 * DEG)
        run(b, 0.0, seconds=5.0)
        assert b.outside_deflection_rad < -1 * DEG  # the other way round: symmetric
    # per unit length the prismatic beam's outside is as compliant as its span; the narrowed joints make
    # the jointed spans more compliant, so the same jig angle bends their spans further
    pr = BEAMS["prismatic"]
    assert pr.outside_stiffness_nm_rad * pr.jig_free_length_m == pytest.approx(pr.bending_stiffness_nm_rad * pr.span_m)
    span = {}
    for name in NAMES:
        b = Beam(name)
        assert b.params.outside_stiffness_nm_rad == pytest.approx(pr.outside_stiffness_nm_rad)  # the same bone
        b.jig.hold(30 * DEG)
        run(b, 0.0, seconds=3.0)
        span[name] = b.span_angle_rad
    assert span["prismatic"] < span["nonprismatic"] < span["nonhomogeneous"] < 30 * DEG


def test_outside_creep_recovers_after_release():
    a = Beam("prismatic")
    a.jig.hold(50 * DEG)
    run(a, 0.0, seconds=20.0)
    a.jig.release()
    run(a, 0.0, seconds=0.05)
    left = a.outside_deflection_rad
    assert left > 0.05 * DEG  # the outside springs back at once but for its creep, which recovers slowly
    assert a.angle_rad == pytest.approx(a.span_angle_rad + left, abs=1e-15)
    run(a, 0.0, seconds=60.0)
    assert abs(a.outside_deflection_rad) < 0.01 * left


def test_quiet_path_recovers_the_outside_like_the_full_step():
    a, b = Beam("nonhomogeneous"), Beam("nonhomogeneous")
    for x in (a, b):
        x.jig.hold(35 * DEG)
        run(x, 0.0, seconds=10.0)
        x.jig.release()
    for _ in range(4000):
        a.step(0.01, 0.0, 0.0)
        b._quiet = False
        b.step(0.01, 0.0, 0.0)
    assert a._quiet
    assert a.outside_deflection_rad != 0.0
    assert a.outside_deflection_rad == pytest.approx(b.outside_deflection_rad, rel=1e-9)
    assert a.angle_rad == pytest.approx(b.angle_rad, abs=1e-12)


def test_dragon_skin_creeps_more_than_smooth_sil():
    nh = BEAMS["nonhomogeneous"]
    assert nh.joint_creep_fraction == DRAGON_SKIN_10_SLOW_CREEP_FRACTION > SMOOTH_SIL_935_CREEP_FRACTION
    twin = replace(nh, joint_creep_fraction=SMOOTH_SIL_935_CREEP_FRACTION)  # the same joint in Smooth-Sil
    assert nh.creep_stiffness_nm_rad / nh.bending_stiffness_nm_rad > 0.2
    assert twin.creep_stiffness_nm_rad / twin.bending_stiffness_nm_rad == pytest.approx(SMOOTH_SIL_935_CREEP_FRACTION)
    pr = BEAMS["prismatic"]
    assert pr.creep_stiffness_nm_rad == pytest.approx(SMOOTH_SIL_935_CREEP_FRACTION * pr.bending_stiffness_nm_rad)

    # held at a fixed scale angle, the structure relaxes: the jig's torque falls further with Dragon Skin
    def relaxation(params):
        b = Beam(params)
        b.jig.hold(45 * DEG)
        run(b, 0.0, seconds=0.5)
        m0 = b.jig.torque_nm
        run(b, 0.0, seconds=30.0)
        return 1.0 - b.jig.torque_nm / m0

    assert relaxation(nh) > 1.15 * relaxation(twin) > 0.0


def test_span_creep_stiffness_by_hand_ranks_the_beams_as_4_6():
    """k_1 = 1 / sum(l_i / ((1 + c_i) E_i I_i)) - k_b by hand, with E I = E t w^3 / 12 (t 15 mm):
    bones 536e3 * 0.015 * 0.010^3 / 12 = 6.7e-4 N m^2, Smooth-Sil joint (w 5 mm) 8.375e-5, Dragon Skin
    joint 265e3 * 0.015 * 0.005^3 / 12 = 4.1406e-5. Prismatic: 0.15 * 6.7e-4 / 0.088 = 1.1420e-3 N m/rad.
    Non-prismatic: compliance 0.080 / 6.7e-4 + 0.008 / 8.375e-5 = 119.40 + 95.52 = 214.93 (N m)^-1,
    k_b 4.6527e-3, one material so k_1 = 0.15 k_b = 6.979e-4. Non-homogeneous: 119.40 + 193.21 = 312.61,
    k_b 3.1989e-3; instantaneous 1 / (119.40 / 1.15 + 193.21 / 1.30) = 1 / 252.45 = 3.9612e-3, k_1 =
    7.623e-4. The span's creep is the one modelled source of calibration scatter that ranks the beams
    as sect. 4.6 does (non-prismatic < non-homogeneous < prismatic; plants/beam.py, "Where the scatter
    comes from")."""
    k1 = {name: BEAMS[name].creep_stiffness_nm_rad for name in NAMES}
    assert k1["prismatic"] == pytest.approx(1.1420e-3, rel=1e-3)
    assert k1["nonprismatic"] == pytest.approx(6.979e-4, rel=1e-3)
    assert k1["nonhomogeneous"] == pytest.approx(7.623e-4, rel=1e-3)
    assert BEAMS["nonhomogeneous"].bending_stiffness_nm_rad == pytest.approx(3.1989e-3, rel=1e-3)
    assert k1["nonprismatic"] < k1["nonhomogeneous"] < k1["prismatic"]


def test_friction_makes_the_approach_direction_matter():
    def span_at_30(params, start_deg):
        b = Beam(params)
        b.jig.hold(start_deg * DEG)
        run(b, 0.0, seconds=2.0)
        for deg in np.linspace(start_deg, 30.0, 41):  # the jig creeps up to 30 deg in 0.05 deg moves
            b.jig.hold(deg * DEG)
            run(b, 0.0, seconds=0.2)
        return b.span_angle_rad

    # a jig clamping 20 mm out (a softer outside) makes the band wide enough for 0.05 deg moves
    base = replace(BEAMS["prismatic"], creep_fraction=0.0, jig_free_length_m=0.020)
    for f in (1e-4, 1e-3):  # the pads' estimate, and ten times it
        p = replace(base, friction_torque_nm=f)
        below, above = span_at_30(p, 28.0), span_at_30(p, 32.0)
        # the span stops short of its equilibrium on the side it came from: 2 f_s / (K + k_o) apart
        k_held = (p.bending_stiffness_nm_rad + p.strut_stiffness_nm_rad + p.gauge_stiffness_nm_rad
                  + p.outside_stiffness_nm_rad)
        expected = 2 * f * p.static_friction_ratio / k_held
        assert 0.5 * expected < above - below < 1.5 * expected
    # without friction only the cold coils' de-twinning remembers the approach (the antagonist stretched
    # further from above keeps that stretch and pulls less): a small difference, the same way round as
    # friction's; with coils that never de-twin there is none
    p = replace(base, friction_torque_nm=0.0)
    below, above = span_at_30(p, 28.0), span_at_30(p, 32.0)
    assert 0.0 < above - below < 0.3 * DEG
    stiff = replace(p.coil, detwin_start_shear_pa=1e9, detwin_finish_shear_pa=2e9)
    p = replace(p, coil=stiff)
    assert span_at_30(p, 28.0) == pytest.approx(span_at_30(p, 32.0), abs=0.01 * DEG)
    # with the default clamp the same holds on a smaller scale: moves finer than the band
    p = replace(BEAMS["prismatic"], creep_fraction=0.0)
    b_lo, b_hi = Beam(p), Beam(p)
    for b, start in ((b_lo, 29.0), (b_hi, 31.0)):
        b.jig.hold(start * DEG)
        run(b, 0.0, seconds=2.0)
        for deg in np.linspace(start, 30.0, 201):
            b.jig.hold(deg * DEG)
            run(b, 0.0, seconds=0.05)
    assert b_lo.span_angle_rad < b_hi.span_angle_rad


def test_gauges_calibrate_with_equation_4_1():
    # sect. 4.6: jig at -60..60 deg in 15 deg steps, theta = a0 + a1 V1 + a2 V2 by least squares. Against
    # the span angle eq. 3.8 makes it exact; against the jig's angle the outside and the structure's
    # history (friction, creep) leave a scatter
    for name in NAMES:
        b = Beam(name)
        rows, angles, spans = [], [], []
        order = np.random.default_rng(1).permutation(np.repeat(np.arange(-60, 61, 15), 3))
        for deg in order:
            b.jig.hold(deg * DEG)
            run(b, 0.0, seconds=1.5)
            v1, v2 = (0.1 * r for r in b.gauge_resistances_ohm())  # 100 mA sensor current (sect. 4.5.2)
            rows.append((1.0, v1, v2))
            angles.append(deg)
            spans.append(math.degrees(b.span_angle_rad))
        X = np.array(rows)
        coef, *_ = np.linalg.lstsq(X, np.array(spans), rcond=None)
        assert np.abs(X @ coef - spans).max() < 1e-6  # the gauges are exact
        coef, *_ = np.linalg.lstsq(X, np.array(angles, dtype=float), rcond=None)
        resid = X @ coef - angles
        assert 0.02 < np.abs(resid).max() < 3.0  # the structure's part: small, not nil
        assert coef[1] < 0 < coef[2] or coef[2] < 0 < coef[1]  # one gauge on each side


def test_angle_scale_reads_with_resolution_and_noise():
    b = Beam("prismatic", rng=1)
    b.jig.hold(12.3 * DEG)
    readings = np.array([b.scale.read_deg() for _ in range(2000)])
    assert np.allclose(readings, np.round(readings))  # 1 deg divisions
    assert readings.mean() == pytest.approx(12.3, abs=0.1)
    assert 0.4 < readings.std() < 0.8
    b.scale.noise_rad = 0.0
    assert b.scale.read_deg() == pytest.approx(12.0)


@pytest.mark.parametrize("name", NAMES)
def test_stable_at_10_ms(name):
    def pattern(t):
        return (0.7 if t < 4 else 0.45 if t < 20 else 0.0), (0.0 if t < 20 else 0.6 if t < 28 else 0.0)

    traces = {}
    for dt in (0.001, 0.01):
        b = Beam(name)
        n = int(round(40 / dt))
        tr = []
        for k in range(n):
            il, ir = pattern((k + 1) * dt)
            b.step(dt, il, ir)
            if (k + 1) % int(round(1 / dt)) == 0:
                tr.append(math.degrees(b.angle_rad))
        traces[dt] = np.array(tr)
        assert np.all(np.isfinite(tr))
    assert np.abs(traces[0.01] - traces[0.001]).max() < 1.0


def test_quiet_steps_are_skipped_and_equivalent():
    a, b = Beam("prismatic"), Beam("prismatic")
    run(a, 0.7, seconds=5.0)
    run(b, 0.7, seconds=5.0)
    # cool down to rest: a takes its quiet path, b is forced through the full step every time
    for _ in range(6000):
        a.step(0.01, 0.0, 0.0)
        b._quiet = False
        b.step(0.01, 0.0, 0.0)
    assert a._quiet
    assert a.angle_rad == b.angle_rad and a.time_s == pytest.approx(b.time_s)
    assert a.coil_temperatures_k() == pytest.approx(b.coil_temperatures_k(), abs=1e-9)
    assert a.static_torque_nm() == pytest.approx(b.static_torque_nm(), abs=1e-12)
    ta, tb = run(a, 0.6, seconds=20.0), run(b, 0.6, seconds=20.0)
    assert ta[-1] > 20.0
    assert np.abs(ta - tb).max() < 1e-6
    # a coil state change wakes a quiet beam
    run(a, 0.0, seconds=60.0)
    assert a._quiet
    a.left_coil.set_state(martensite_fraction=0.0)
    a.step(0.01, 0.0, 0.0)
    assert not a._quiet


def test_deterministic_for_a_seed():
    def go(seed):
        b = Beam("nonprismatic", rng=seed)
        rng = np.random.default_rng(5)
        out = []
        for _ in range(3000):
            il, ir = rng.uniform(0, 0.7, 2)
            out.append(b.step(0.01, il, ir))
            out.append(b.scale.read_rad())
        return out

    assert go(7) == go(7)
    assert go(7) != go(8)  # only the scale noise differs
    assert go(7)[0::2] == go(8)[0::2]


def test_parameter_validation():
    with pytest.raises(ValueError):
        BeamParams(joint_width_m=0.02)
    with pytest.raises(ValueError):
        BeamParams(angle_limit_rad=math.radians(95))
    with pytest.raises(KeyError):
        Beam("wobbly")
