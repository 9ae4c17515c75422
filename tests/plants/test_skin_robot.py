"""The assembled robot (seed sects. 8.1-8.3, 7.4): presets, equilibrium, determinism, bending
directions and magnitudes against chapters 7-8, learned stiffness (eqs. 7.2, 7.3, 7.6), twist of the
twisting skin, saturation of a circular spiral (sect. 8.5.2), first-order approach in time, gravity
in the stack (sect. 7.4.3), buckling reports (eq. 8.31), instruments."""

import math

import numpy as np
import pytest

from plants.skin import TABLE_C2
from plants.skin_instruments import Camera, Ruler, TensileFixture
from plants.skin_robot import PSI_PA, build_robot, preset_params

P1 = [TABLE_C2[("parallel1", k)] for k in range(1, 5)]


def poly(c, p, l):
    c0, c1, c2, c3, c4 = c
    return max(0.0, c0 + c1 * p + c2 * l + c3 * p * l + c4 * l * l)


@pytest.fixture(scope="module")
def ds():
    return build_robot("skin-1seg", rng=np.random.default_rng(1))


def test_presets_shapes_and_names():
    r = build_robot("skin-1seg", material="ecoflex0050")
    assert (r.n_actuators, r.n_sensors) == (4, 6)
    assert r.actuator_names == ("skin1.A1", "skin1.A2", "skin1.A3", "skin1.A4")
    assert r.sensor_names[-2:] == ("skin1.S5", "skin1.S6")
    r2 = build_robot("skin-2seg")
    assert (r2.n_actuators, r2.n_sensors) == (8, 12)
    assert [r2.sensor_skin(i) for i in range(12)] == [0] * 6 + [1] * 6
    assert [s.material.name for s in r2.params.segments] == ["smoothsil935", "dragonskin10"]
    rt = build_robot("skin-twist")
    assert (rt.n_actuators, rt.n_sensors) == (8, 12) and rt.actuator_rest_lengths_m[0] == 0.140
    with pytest.raises(ValueError):
        preset_params("skin-1seg", material="granite")
    with pytest.raises(ValueError):
        r.set_pressures_pa([0, 0])


def test_rest_state_and_lengths(ds):
    (k1, k2, lam, al), = ds.segment_states()
    assert abs(k1) < 0.02 and abs(k2) < 0.02 and abs(al) < 1e-6
    assert 0.99 < lam < 1.0  # the pre-strained sensors compress the segment a little
    la = ds.actuator_lengths_m()
    ls = ds.sensor_lengths_m()
    # a pair shares the interface's stretch (eq. 8.27); the actuator's curve lies 5.4 mm outside the
    # sensor's, so at the rest state's residual bend (< 0.02 1/m) they differ by < 100 mm x 0.02 x 5.4 mm
    assert np.allclose(ls[:4], la, rtol=0, atol=1.2e-5)
    assert np.all((0.097 < la) & (la < 0.1))  # path 100 mm less the interface spring's stretch
    assert np.all((0.085 < ls[4:]) & (ls[4:] < 0.0895))  # 2 pi 18.6 mm - 27.5 mm - Delta_skin
    assert ds.buckling_warnings() == []


def test_chapter_7_actuators_ride_over_their_sensors_by_hand():
    """The chapter-7 skin's McKibbens lie over their sensors (sect. 7.2.3): sensors 1.2 mm, actuator
    axes 6.6 mm outside the segment (``CH7_*_OFFSET_M``). At an equilibrium without gravity, a parallel
    curve at angle beta of radius rho is lambda l (1 - kappa rho cos(beta - phi)) long (eq. 8.26), the
    sensor exceeds its actuator by the two curves' difference, and the bending moment is the sum of each
    element's force times its own arm, M = sum F rho cos(beta - phi) = K_b kappa (eq. 8.19)."""
    from dataclasses import replace
    from plants.skin import PARALLEL_ANGLES_RAD
    from plants.skin_robot import CH7_ACTUATOR_OFFSET_M, CH7_SENSOR_OFFSET_M, SkinRobot
    assert CH7_SENSOR_OFFSET_M == pytest.approx(0.0012)
    # 1.2 + 1.0 mm + half of D0 sin(theta) / sin(30 deg), cos(theta) = (100 / 120) cos(30 deg)
    d = 6.35e-3 * math.sqrt(1 - (100 / 120 * math.cos(math.pi / 6)) ** 2) / 0.5
    assert CH7_ACTUATOR_OFFSET_M == pytest.approx(0.0022 + d / 2, rel=1e-9)
    assert d == pytest.approx(8.79e-3, abs=1e-5)
    p = preset_params("skin-1seg", material="smoothsil935")
    r = SkinRobot(replace(p, gravity_direction=(0.0, 0.0, 0.0)), rng=np.random.default_rng(1))
    r.set_pressures_pa(np.array([0, 0, 0, 22]) * PSI_PA)
    r.equilibrate()
    (k1, k2, lam, _), = r.segment_states()
    kappa, phi = math.hypot(k1, k2), math.atan2(k2, k1)
    seg = p.segments[0]
    rs, ra = seg.radius_m + CH7_SENSOR_OFFSET_M, seg.radius_m + CH7_ACTUATOR_OFFSET_M
    c = np.cos(np.array(PARALLEL_ANGLES_RAD) - phi)
    la, ls = r.actuator_lengths_m(), r.sensor_lengths_m()[:4]
    assert np.allclose(ls - la, lam * seg.length_m * kappa * (ra - rs) * c, atol=1e-9)
    fa = r.actuator_forces_n()
    fs = r.interface_tensions_n() - fa
    assert la[3] + (fa[3] + fs[3]) / 650.0 == pytest.approx(lam * seg.length_m * (1 - kappa * ra * c[3]), abs=1e-8)
    moment = float(np.sum(fa * ra * c + fs * rs * c))
    assert moment == pytest.approx(seg.bending_stiffness_n_m2 * kappa, rel=1e-6)


def test_equilibrium_is_deterministic_and_seeded():
    def states(seed):
        r = build_robot("skin-2seg", rng=np.random.default_rng(seed))
        r.set_pressures_pa(np.array([20, 0, 0, 5, 0, 10, 0, 0]) * PSI_PA)
        r.equilibrate()
        return np.array(r.segment_states()), r.sensor_capacitances_f()
    a, ca = states(5)
    b, cb = states(5)
    c, cc = states(6)
    assert np.array_equal(a, b) and np.array_equal(ca, cb)
    assert not np.array_equal(ca, cc)
    # the equilibrium is a fixed point of the load-to-state map
    r = build_robot("skin-2seg", rng=np.random.default_rng(5))
    r.set_pressures_pa(np.array([20, 0, 0, 5, 0, 10, 0, 0]) * PSI_PA)
    r.equilibrate()
    ev = r._evaluate(r._q)
    assert np.abs(ev["q_pred"] - r._q).max() < 1e-6


def test_bending_directions_follow_chapter_7_labels():
    # eqs. 7.1, 7.6, 7.7: actuator 4 makes kappa_x > 0 (sensor 2 lengthens, 4 shortens), 2 makes
    # kappa_x < 0, 3 makes kappa_y > 0 (sensor 1 lengthens), 1 makes kappa_y < 0
    r = build_robot("skin-1seg")
    l0 = r.sensor_lengths_m().copy()
    for i, (sx, sy) in enumerate(((0, -1), (-1, 0), (0, 1), (1, 0))):
        p = np.zeros(4)
        p[i] = 20 * PSI_PA
        r.set_pressures_pa(p)
        r.equilibrate()
        kx, ky = r.curvatures_xy_per_m()[0]
        k = math.hypot(kx, ky)
        assert k > 1.0
        assert (kx / k, ky / k) == pytest.approx((sx, sy), abs=0.02)
        dl = r.sensor_lengths_m() - l0
        assert dl[i] < 0 and dl[(i + 2) % 4] > 0
        assert abs(r.segment_states()[0][3]) < 1e-9  # the parallel skin does not twist


def curvature_sweep(material, psis, radius=0.015, sensors="ch8", model="polynomial"):
    r = build_robot("skin-1seg", material=material, radius_m=radius, sensors=sensors, actuator_model=model)
    out = []
    for psi in psis:
        r.set_pressures_pa([psi * PSI_PA, 0, 0, 0])
        r.equilibrate()
        out.append(math.hypot(*r.curvatures_xy_per_m()[0]))
    return np.array(out)


def test_curvature_vs_pressure_fig_8_12_conditions():
    # r = 15 mm, parallel skin 1, actuator 1 from 10 to 25 psi (sect. 8.4.3)
    psis = np.arange(10.0, 25.1, 2.5)
    k = {m: curvature_sweep(m, psis) for m in ("ecoflex0050", "dragonskin10", "smoothsil935")}
    for m, v in k.items():
        assert np.all(np.diff(v) > 0), m
    assert np.all(k["ecoflex0050"] > k["dragonskin10"]) and np.all(k["dragonskin10"] > k["smoothsil935"])
    assert 2.0 < k["dragonskin10"][-1] < 4.5  # the 4 m^-1 spiral of Fig. 8.13 saturates
    assert 1.5 < k["smoothsil935"][-1] < k["dragonskin10"][-1]
    # Chou-Hannaford overestimates the force (appendix C.1): more curvature at the same pressure
    ch = curvature_sweep("dragonskin10", [15.0], model="chou-hannaford")
    assert ch[0] > k["dragonskin10"][2]


def learned_kb(robot, r=0.0175, lseg=0.100):
    """Chapter 7's learning sequence (sect. 7.4.2): each actuator at 15.0, 18.5, 22.0 psi, Kb = r F / kappa
    (eq. 7.2) with F from the actuator's polynomial (eq. 7.3 = eq. 8.6) at l_a = l_seg (1 - kappa r)
    (eqs. 7.6), kappa from the camera (true state)."""
    est = []
    for i in range(4):
        for psi in (15.0, 18.5, 22.0):
            p = np.zeros(robot.n_actuators)
            p[i] = psi * PSI_PA
            robot.set_pressures_pa(p)
            robot.equilibrate()
            k = math.hypot(*robot.curvatures_xy_per_m()[0])
            est.append(r * poly(P1[i], psi * PSI_PA, lseg * (1 - k * r)) / k)
    robot.set_pressures_pa(np.zeros(robot.n_actuators))
    robot.equilibrate()
    return float(np.mean(est))


def test_learned_bending_stiffness_near_the_thesis_values():
    kb_ds = learned_kb(build_robot("skin-1seg", material="dragonskin10"))
    kb_ss = learned_kb(build_robot("skin-1seg", material="smoothsil935"))
    # seed sect. 7.4.2: 65 +- 4 and 105 +- 7 kN mm^2 (1 kN mm^2 = 1e-3 N m^2); E I is 19.5 and 39.5
    assert kb_ds == pytest.approx(65e-3, rel=0.25)
    assert kb_ss == pytest.approx(105e-3, rel=0.25)
    assert kb_ss > kb_ds


def fig_7_4a_kb(robot, psi=22.0):
    """Sect. 7.4.1 on the plant: each actuator alone at 22 psi, kappa from the camera (true state), r from
    the horizontal sensors by eq. 7.4 (r = (l_s,h + c + Delta_skin) / 2 pi, c = 27.5 mm), eq. 7.2 with the
    actuator's polynomial (the truth eq. 7.3 fits) at eq. 7.6's length from the sensors' rest lengths.
    Returns the four actuators' K_b (N m^2)."""
    ls = robot.sensor_lengths_m()
    r = (ls[4:6].mean() + 0.0275 + robot.delta_skin_m()[0]) / (2 * math.pi)
    out = []
    for i in range(4):
        p = np.zeros(robot.n_actuators)
        p[i] = psi * PSI_PA
        robot.set_pressures_pa(p)
        robot.equilibrate()
        k = math.hypot(*robot.curvatures_xy_per_m()[0])
        out.append(r * poly(P1[i], psi * PSI_PA, ls[i] * (1 - k * r)) / k)
    robot.set_pressures_pa(np.zeros(robot.n_actuators))
    robot.equilibrate()
    return np.array(out)


def test_fig_7_4a_stiffness_of_three_dragon_skin_diameters():
    """Sect. 7.4.1: one actuator at 22 psi on Dragon Skin 10 Slow segments of 35, 40 and 45 mm, curvature
    from photos: K_b = 56, 82 and 135 kN mm^2. With the actuators' own polynomial as eq. 7.3 the plant
    gives 58, 93 and 142 (measured 2026-12-15). The host's eq. 7.3 *fit* of that polynomial, clipped at
    zero below the McKibben's free length (~90-93 mm at 15-25 psi), overstates the force at the
    operating lengths (92-96 mm) and gives 69, 107 and 161 on the rig (tests/host/test_skin_fig_7_4.py)."""
    kbs = [fig_7_4a_kb(build_robot("skin-1seg", material="dragonskin10", radius_m=r)).mean()
           for r in (0.0175, 0.020, 0.0225)]
    for kb, thesis in zip(kbs, (56e-3, 82e-3, 135e-3)):
        assert kb == pytest.approx(thesis, rel=0.15)
    assert kbs[0] < kbs[1] < kbs[2]


def test_gravity_of_the_top_segment_raises_the_bottom_segments_learned_stiffness():
    kb_single = learned_kb(build_robot("skin-1seg", material="smoothsil935"))
    kb_bottom = learned_kb(build_robot("skin-2seg"))  # actuators 1-4 are the bottom (Smooth-Sil) skin's
    assert kb_bottom > kb_single  # sect. 7.4.3: 105 -> 140 kN mm^2


def test_twisting_skin_twists_where_the_parallel_skin_does_not():
    r = build_robot("skin-twist")
    r.set_pressures_pa(np.array([1, 0, 1, 0, 1, 0, 1, 0]) * 25 * PSI_PA)
    r.equilibrate()
    right = [s[3] for s in r.segment_states()]
    r.set_pressures_pa(np.array([0, 1, 0, 1, 0, 1, 0, 1]) * 25 * PSI_PA)
    r.equilibrate()
    left = [s[3] for s in r.segment_states()]
    assert all(a < -0.2 for a in right) and all(a > 0.2 for a in left)
    # the counter-twist gait of sect. 8.5.3: segments twist opposite ways
    r.set_pressures_pa(np.array([1, 0, 1, 0, 0, 1, 0, 1]) * 25 * PSI_PA)
    r.equilibrate()
    a1, a2 = (s[3] for s in r.segment_states())
    assert a1 < -0.2 and a2 > 0.2
    p = build_robot("skin-1seg", material="ecoflex0050")
    p.set_pressures_pa(np.array([1, 0, 1, 0]) * 25 * PSI_PA)
    p.equilibrate()
    assert abs(p.segment_states()[0][3]) < 1e-9


def test_circular_spiral_under_feedforward_saturates():
    # eqs. 7.5-7.7 with Kb = 65 kN mm^2 along kappa in [0, 4] m^-1, phi in [0, 4 pi] (sect. 8.5.2),
    # pressures clamped at the regulators' 25 psi
    r = build_robot("skin-1seg", material="smoothsil935")
    kb, rad, lseg, pmax = 65e-3, 0.0175, 0.100, 25 * PSI_PA
    ach, sat = [], []
    n = 400
    for j in range(n + 1):
        s = j / n
        kd, ph = 4.0 * s, 4 * math.pi * s
        kx, ky = kd * math.cos(ph), kd * math.sin(ph)
        la = [lseg * (1 + ky * rad), lseg * (1 + kx * rad), lseg * (1 - ky * rad), lseg * (1 - kx * rad)]
        f = [max(0.0, -ky) * kb / rad, max(0.0, -kx) * kb / rad, max(0.0, ky) * kb / rad, max(0.0, kx) * kb / rad]
        p = []
        for i in range(4):
            c0, c1, c2, c3, c4 = P1[i]
            pi_ = (f[i] - c0 - c2 * la[i] - c4 * la[i] ** 2) / (c1 + c3 * la[i]) if f[i] > 0 else 0.0
            p.append(min(max(pi_, 0.0), pmax))
        r.set_pressures_pa(p)
        for _ in range(15):
            r.step(0.01)  # 6 s per turn of the spiral... 60 s in all
        ach.append(math.hypot(*r.curvatures_xy_per_m()[0]))
        sat.append(max(p) >= pmax)
    ach = np.array(ach)
    sat = np.array(sat)
    assert ach[: n // 4].max() < 2.0 and sat[-n // 8:].mean() > 0.5  # pressures hit their limit late
    plateau = ach[sat]
    assert plateau.max() < 4.0 and plateau.std() < 0.25 * plateau.mean()  # it cannot bend further


def test_first_order_approach_in_time_and_quiet_steps():
    r = build_robot("skin-1seg")
    r.set_pressures_pa([0, 0, 0, 20 * PSI_PA])
    goal = build_robot("skin-1seg")
    goal.set_pressures_pa([0, 0, 0, 20 * PSI_PA])
    goal.equilibrate()
    kgoal = goal.curvatures_xy_per_m()[0][0]
    tau = r.params.time_constant_s
    trace = []
    for _ in range(int(round(10 * tau / 0.002))):
        r.step(0.002)
        trace.append(r.curvatures_xy_per_m()[0][0])
    trace = np.array(trace)
    frac_at_tau = trace[int(round(tau / 0.002)) - 1] / kgoal
    assert 0.55 < frac_at_tau < 0.95  # ~1 - 1/e, faster where the actuator's load stiffens the mode
    assert trace.max() < 1.005 * kgoal  # no overshoot to speak of (the 10 ms hold of the loads' state dependence)
    assert trace[-1] == pytest.approx(kgoal, rel=1e-3)
    # settled: a step costs no evaluation
    for _ in range(200):
        r.step(0.01)
    assert r.settled
    ev = r._ev
    r.step(0.01)
    assert r._ev is ev
    # dt independence: 2 ms vs 10 ms steps end at the same state
    a, b = build_robot("skin-1seg"), build_robot("skin-1seg")
    for x, dt in ((a, 0.002), (b, 0.01)):
        x.set_pressures_pa([0, 12 * PSI_PA, 0, 0])
        for _ in range(int(round(0.2 / dt))):
            x.step(dt)
    assert a.curvatures_xy_per_m()[0][0] == pytest.approx(b.curvatures_xy_per_m()[0][0], rel=0.03)


def test_buckling_is_reported():
    r = build_robot("skin-1seg", material="ecoflex0050", radius_m=0.015, sensors="ch8")
    assert r.buckling_warnings() == []
    r.set_pressures_pa(np.full(4, 25 * PSI_PA))
    r.equilibrate()
    w = r.buckling_warnings()
    assert len(w) == 1 and "eq. 8.31" in w[0] and "ecoflex0050" in w[0]


def test_instruments():
    r = build_robot("skin-1seg", rng=np.random.default_rng(2))
    r.set_pressures_pa([18 * PSI_PA, 0, 0, 0])
    r.equilibrate()
    cam = Camera(r, np.random.default_rng(3))
    shots = [cam.capture() for _ in range(200)]
    ky = np.array([s["curvatures_xy_per_m"][0][1] for s in shots])
    assert ky.mean() == pytest.approx(r.curvatures_xy_per_m()[0][1], abs=0.03) and 0.05 < ky.std() < 0.15
    tip = r.tip_position_m()
    assert tip[1] < 0 and 0.11 < tip[2] < 0.121  # bent towards -y, caps 2 x 10 mm + 100 mm
    fx = TensileFixture(r.sensor("skin1.S1"))
    c = [fx.stretch_to(l) for l in np.arange(0.095, 0.1201, 0.0025)]
    assert np.all(np.diff(c) > 0) and np.allclose(np.diff(c), np.diff(c)[0], rtol=1e-9)  # linear in length
    # the rig's fixture calls: loose capacitance (plastic set grows past the pre-stretch), load cell
    assert r.sensor_skin(5) == 0
    c0 = r.loose_sensor_capacitance_f(0, 0.100)
    assert c0 == pytest.approx(r.sensor("skin1.S1").capacitance_f(0.100))
    l0 = r.sensor("skin1.S1").natural_length_m
    r.loose_sensor_capacitance_f(0, 0.130)
    assert r.sensor("skin1.S1").natural_length_m > l0
    with pytest.raises(ValueError):
        r.check_loose_sensor_length(0, 0.2)
    assert r.actuator_force_n(0, 25 * PSI_PA, 0.1) == pytest.approx(15.0290, rel=1e-4)
    ruler = Ruler(r)
    d = ruler.delta_skin_m()
    assert d.shape == (1,) and 0.0 <= d[0] <= 0.003 and d[0] % 0.0005 == pytest.approx(0.0, abs=1e-12)


def exact_motion(robot, pressures, t_end, dt=0.005, substeps=5):
    """Reference for the fast path: dq/dt = (q_pred(q, p) - q) / tau by classical RK4 with the exact
    loads (``_evaluate`` at every stage, no linearisation), substeps of dt / substeps, ``pressures(t)``
    held over each dt. Returns per dt the curvatures (kappa_e1, kappa_e2 of each segment) and the
    actuator and sensor lengths at the exact interface balance."""
    tau = robot.params.time_constant_s
    q = robot._current_q()
    out = []
    h = dt / substeps

    def f(x):
        return (robot._evaluate(x)["q_pred"] - x) / tau

    for i in range(int(round(t_end / dt))):
        robot._p_act = np.asarray(pressures(i * dt), float)
        for _ in range(substeps):
            k1 = f(q)
            k2 = f(q + h / 2 * k1)
            k3 = f(q + h / 2 * k2)
            k4 = f(q + h * k3)
            q = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        ev = robot._evaluate(q)
        ls = np.empty(robot.n_sensors)
        ls[robot._sel_itf] = ev["ls"][robot._sens_itf[robot._sel_itf]]
        ls[robot._circ_n] = ev["lh"]
        out.append((q[:, :2].ravel(), ev["le"][robot._act_index], ls))
    return [np.array(x) for x in zip(*out)]


def fast_motion(robot, pressures, t_end, dt=0.005):
    out = []
    for i in range(int(round(t_end / dt))):
        robot.set_pressures_pa(pressures(i * dt))
        robot.step(dt)
        out.append((np.array(robot.curvatures_xy_per_m()).ravel(), robot.actuator_lengths_m(), robot.sensor_lengths_m()))
    return [np.array(x) for x in zip(*out)]


def smooth_pressures(t, periods=(3.1, 4.3, 5.7, 2.6, 6.9, 3.7, 4.9, 2.9)):
    """Each of 8 regulators on its own raised cosine 0-25 psi, as the host's feedforward updates them
    every 10 ms (held in between)."""
    t = math.floor(t / 0.01 + 1e-9) * 0.01
    ph = np.linspace(0.0, 2 * math.pi, 8, endpoint=False) + math.pi
    return 12.5 * PSI_PA * (1 - np.cos(2 * math.pi * t / np.array(periods) + ph))


def test_fast_path_follows_the_exact_motion():
    # 1.5 s of skin-2seg under 8 pressure curves (actuators switching on and off): the linearised
    # closed-form steps against RK4 on the exact loads
    fast = build_robot("skin-2seg", rng=np.random.default_rng(4))
    ref = build_robot("skin-2seg", rng=np.random.default_rng(4))
    k, la, ls = fast_motion(fast, smooth_pressures, 1.5)
    k0, la0, ls0 = exact_motion(ref, smooth_pressures, 1.5)
    assert np.abs(k - k0).max() < 0.01  # m^-1
    # (the worst instants follow an evaluation at an actuator's clip: plants/skin_robot.py, Speed)
    assert np.abs(la - la0).max() < 0.08e-3 and np.abs(ls - ls0).max() < 0.08e-3
    assert fast.evaluations < 0.4 * 300  # far fewer evaluations than 5 ms steps


def sawtooth_pressures(t, periods=(3.1, 4.3, 5.7, 2.6, 6.9, 3.7, 4.9, 2.9)):
    """Slow raised cosines 4-14 psi with the regulators' bang-bang sawtooth on them (about 6 kPa
    peak to peak, 21 ms period, each regulator at its own phase), held over the host's 10 ms: it
    carries the nearly slack actuators back and forth across their kinks."""
    t = math.floor(t / 0.01 + 1e-9) * 0.01
    ph = np.linspace(0.0, 2 * math.pi, 8, endpoint=False) + math.pi
    base = 5 * PSI_PA * (1 - np.cos(2 * math.pi * t / np.array(periods) + ph)) + 4 * PSI_PA
    return base + 0.9 * PSI_PA * ((t / 0.021 + np.arange(8) / 8) % 1.0 - 0.5)


def test_fast_path_keeps_the_geometry_for_pressure_changes_and_follows_the_exact_motion():
    # pressure-forced evaluations near the last one reuse its geometry (_relinearise_pressures), and
    # pressures that come back to an earlier linearisation's range on that geometry take it again;
    # the motion stays on RK4's (measured 2026-12-24 over 2 s: 0.0029 m^-1 and 0.065 mm, with 69
    # evaluations of which 22 on the kept geometry and 14 linearisations taken again, against 83, 36
    # and none when none is kept; over 5 s 0.0033 against 0.0039 m^-1, 171 against 205 evaluations)
    fast = build_robot("skin-2seg", rng=np.random.default_rng(4))
    ref = build_robot("skin-2seg", rng=np.random.default_rng(4))
    k, la, ls = fast_motion(fast, sawtooth_pressures, 2.0)
    k0, la0, ls0 = exact_motion(ref, sawtooth_pressures, 2.0)
    assert fast.pressure_evaluations >= 10
    assert fast.linearisations_reused >= 5
    assert fast.evaluations < 0.4 * 400
    assert np.abs(k - k0).max() < 0.006  # m^-1
    assert np.abs(la - la0).max() < 0.08e-3 and np.abs(ls - ls0).max() < 0.08e-3


def test_fast_path_settles_on_the_exact_equilibrium_along_a_pressure_trajectory():
    # pressures move along a trajectory and hold at points of it; at each hold the fast path must
    # come to rest on the equilibrium equilibrate() solves directly, then cost nothing
    r = build_robot("skin-2seg", rng=np.random.default_rng(5))
    exact = build_robot("skin-2seg", rng=np.random.default_rng(5))
    t = 0.0
    for hold in (0.7, 1.9, 3.2, 4.4):
        while t < hold:
            r.set_pressures_pa(smooth_pressures(t))
            r.step(0.005)
            t += 0.005
        p = smooth_pressures(hold)
        r.set_pressures_pa(p)
        for _ in range(600):
            r.step(0.005)
        assert r.settled
        exact.set_pressures_pa(p)
        exact.equilibrate()
        assert np.abs(np.array(r.segment_states()) - np.array(exact.segment_states())).max() < 1e-4
        assert np.abs(r.sensor_lengths_m() - exact.sensor_lengths_m()).max() < 1e-7
        n = r.evaluations
        for _ in range(100):
            r.set_pressures_pa(p)
            r.step(0.005)
            r.actuator_lengths_m()
        assert r.evaluations == n


def test_matrix_exponential_fallback_matches_the_modal_steps():
    a, b = build_robot("skin-2seg"), build_robot("skin-2seg")
    b.MODAL_COND_MAX = 0.0  # every linearisation takes the fallback
    ka, la, _ = fast_motion(a, smooth_pressures, 0.5)
    kb, lb, _ = fast_motion(b, smooth_pressures, 0.5)
    assert b._lam is None and a._lam is not None
    assert np.abs(ka - kb).max() < 1e-8 and np.abs(la - lb).max() < 1e-10  # rounding apart


def _gravity_loads(robot, kappa, phi=0.0, lam=1.0, alpha=0.0):
    """(M_d, M_b, M_t, F_t) of the weights at one state (per segment), from the robot's eq. 8.21-8.24 code."""
    S = len(robot.params.segments)
    k = np.full((1, S), kappa, float) if np.isscalar(kappa) else np.asarray(kappa, float)[None, :]
    ph, la, al = (np.full((1, S), v, float) for v in (phi, lam, alpha))
    return robot._gravity(k, ph, la, al, (k + 1e-300) * la * robot._l)[0]   # Theta as curve_geometry gives it


def test_eqs_8_21_to_8_24_weights_of_one_segment_by_hand():
    """The weights' loads on one segment, averaged over its length (module docstring): the top cap
    (mass m_c, its centre half a cap beyond the cylinder) as a point load, the segment's own weight m_e
    distributed along the arc. Straight and across gravity: M_b = g (m_c (l/2 + c/2) + m_e l / 6).
    Bent to kappa in the x-z plane and along gravity: M_b = g (m_c (x_top - x_cen) + m_e I) with
    x_cen = (1 - sin(Theta)/Theta)/kappa, x_top = (1 - cos Theta)/kappa + sin(Theta) c/2 and
    I = (2 (1 - cos Theta) - Theta sin Theta) / (kappa^3 l^2); F_t = g cos(Theta) (m_c + m_e / 2)."""
    from dataclasses import replace
    from plants.skin_robot import SkinRobot
    p = preset_params("skin-1seg")
    seg = p.segments[0]
    g, l, c = p.gravity_m_s2, seg.length_m, seg.cap_length_m
    mc, me = seg.cap_mass_kg, seg.elastomer_mass_kg + seg.skin_mass_kg
    across = SkinRobot(replace(p, gravity_direction=(1.0, 0.0, 0.0)), rng=np.random.default_rng(1))
    (md, mb, mt, ft), = _gravity_loads(across, 0.0)
    assert mb == pytest.approx(g * (mc * (l / 2 + c / 2) + me * l / 6), rel=1e-9)
    assert abs(md) < 1e-12 and abs(mt) < 1e-12 and abs(ft) < 1e-12
    along = SkinRobot(p, rng=np.random.default_rng(1))            # hanging: gravity along +z
    kappa = 3.0
    th = kappa * l
    x_cen = (1 - math.sin(th) / th) / kappa
    x_top = (1 - math.cos(th)) / kappa + math.sin(th) * c / 2
    own = (2 * (1 - math.cos(th)) - th * math.sin(th)) / (kappa ** 3 * l ** 2)
    (md, mb, mt, ft), = _gravity_loads(along, kappa)
    # r x g with g = (0, 0, g) and r in the x-z plane is -g r_x along y, the top section's b axis
    assert mb == pytest.approx(-g * (mc * (x_top - x_cen) + me * own), rel=1e-7)
    assert own == pytest.approx(kappa * l ** 2 / 12, rel=0.01)    # m g kappa l^2 / 12 to first order
    assert abs(md) < 1e-12 and abs(mt) < 1e-12
    assert ft == pytest.approx(g * math.cos(th) * (mc + me / 2), rel=1e-9)


def test_eqs_8_22_to_8_24_weights_transferred_down_the_stack_by_hand():
    """Two segments: the bottom one carries its own weight and everything above it (its top cap, the
    top segment's caps and elastomer), each mass's moment taken about the bottom arc's centroid.
    Straight and across gravity, the masses sit on the axis at their heights. With the bottom segment
    bent along gravity, the top segment's masses follow its top frame (eq. 8.15: the arc's end, turned
    by Theta about y)."""
    from dataclasses import replace
    from plants.skin_robot import SkinRobot
    p = preset_params("skin-2seg")
    g = p.gravity_m_s2
    (s0, s1) = p.segments
    l0, l1, c0, c1 = s0.length_m, s1.length_m, s0.cap_length_m, s1.cap_length_m
    mc0, mc1 = s0.cap_mass_kg, s1.cap_mass_kg
    me0, me1 = s0.elastomer_mass_kg + s0.skin_mass_kg, s1.elastomer_mass_kg + s1.skin_mass_kg
    across = SkinRobot(replace(p, gravity_direction=(1.0, 0.0, 0.0)), rng=np.random.default_rng(1))
    (_, mb0, _, ft0), (_, mb1, _, _) = _gravity_loads(across, [0.0, 0.0])
    cen0 = c0 + l0 / 2
    top0 = c0 + l0 + c0 / 2                        # the bottom segment's top cap
    base1 = c0 + l0 + c0                           # the top segment's frame origin
    masses = [(mc0, top0), (mc1, base1 + c1 / 2), (me1, base1 + c1 + l1 / 2), (mc1, base1 + c1 + l1 + c1 / 2)]
    assert mb0 == pytest.approx(g * (sum(m * (z - cen0) for m, z in masses) + me0 * l0 / 6), rel=1e-9)
    assert mb1 == pytest.approx(g * (mc1 * (l1 / 2 + c1 / 2) + me1 * l1 / 6), rel=1e-9)
    assert abs(ft0) < 1e-12
    # the bottom segment bent to kappa in x-z, the top one straight, hanging along +z
    along = SkinRobot(p, rng=np.random.default_rng(1))
    kappa = 3.0
    th = kappa * l0
    end = np.array([(1 - math.cos(th)) / kappa, 0.0, c0 + math.sin(th) / kappa])
    t = np.array([math.sin(th), 0.0, math.cos(th)])     # the top section's axis
    cen = np.array([(1 - math.sin(th) / th) / kappa, 0.0, c0 + (1 - math.cos(th)) / (kappa * l0)])
    own = np.array([(2 * (1 - math.cos(th)) - th * math.sin(th)) / (kappa ** 3 * l0 ** 2), 0.0,
                    (2 * math.sin(th) - th * (1 + math.cos(th))) / (kappa ** 3 * l0 ** 2)])
    base1 = end + t * c0
    pts = [(mc0, end + t * c0 / 2), (mc1, base1 + t * c1 / 2), (me1, base1 + t * (c1 + l1 / 2)),
           (mc1, base1 + t * (c1 + l1 + c1 / 2))]
    r = sum(m * (x - cen) for m, x in pts) + me0 * own
    moment = np.cross(r, [0.0, 0.0, g])
    d = np.array([math.cos(th), 0.0, -math.sin(th)])
    (md0, mb0, mt0, ft0), (md1, mb1, mt1, ft1) = _gravity_loads(along, [kappa, 0.0])
    assert (md0, mb0, mt0) == pytest.approx((moment @ d, moment[1], moment @ t), rel=1e-7, abs=1e-12)
    assert ft0 == pytest.approx(g * t[2] * (mc0 + 2 * mc1 + me1 + me0 / 2), rel=1e-9)
    # the top segment, straight but tilted by Theta with the bottom one's top: its own weight and top
    # cap across its axis by g sin(Theta), about the y axis (its b axis), along it by g cos(Theta)
    assert mb1 == pytest.approx(-g * math.sin(th) * (mc1 * (l1 / 2 + c1 / 2) + me1 * l1 / 6), rel=1e-7)
    assert abs(md1) < 1e-12 and abs(mt1) < 1e-12
    assert ft1 == pytest.approx(g * math.cos(th) * (mc1 + me1 / 2), rel=1e-9)


def test_eq_8_3c_the_substrate_pulls_back_a_stretched_segment_by_hand():
    """Eq. 8.3c: F_subs . e3 = -k3 Delta_3, the spandex's axial spring (Table C.1, parallel 1: k3) once
    the segment is longer than the substrate's natural length (and nothing while shorter: fabric does
    not push). Through eq. 8.19 the predicted lambda moves by -k3 Delta_3 / (E A)."""
    from dataclasses import replace
    from plants.skin import TABLE_C1
    from plants.skin_robot import SkinRobot
    p = replace(preset_params("skin-1seg"), gravity_direction=(0.0, 0.0, 0.0))
    skin = p.skins[0]
    k3 = skin.substrate.k3_n_m
    assert k3 == TABLE_C1["parallel1"][1]
    def robot(**substrate):
        sk = replace(skin, substrate=replace(skin.substrate, **substrate))
        return SkinRobot(replace(p, skins=(sk,)), rng=np.random.default_rng(1))
    none = robot(k3_n_m=0.0)                                  # the baseline: no axial spring
    seg = p.segments[0]
    for natural, r in ((seg.length_m, robot()), (0.095, robot(natural_axial_length_m=0.095))):
        for lam in (1.0, 1.02, 0.94):
            q = np.array([[0.3, -0.2, lam, 0.0]])                 # (segments, state)
            dq = (r._evaluate(q)["q_pred"] - none._evaluate(q)["q_pred"]).ravel()
            delta3 = max(0.0, lam * seg.length_m - natural)
            assert dq[2] == pytest.approx(-k3 * delta3 / seg.axial_stiffness_n, rel=1e-6, abs=1e-12), (natural, lam)
            assert np.abs(dq[[0, 1, 3]]).max() < 1e-7          # (within the interface balance's tolerance)
