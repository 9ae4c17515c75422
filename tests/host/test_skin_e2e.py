"""End to end over the emulated skin rigs (`softloop://skin-1seg`, issue 3 section 5): calibrate ->
learn -> estimate -> track through the host's drivers in fast virtual time, the evidence of seed
7.4.1-7.4.2, and the faults of section 6 made as on a bench (a board's wires come off mid-run).

The calibration here is shortened (2 sensor sweeps in 5 mm steps, actuator holds every 5 mm) to keep
the suite quick; the CLI test runs the same commands a lab would type.
"""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from host.firmata import Firmata

URL = "softloop://skin-1seg"


pytestmark = pytest.mark.slow

QUICK = dict(sensor_repeats=2, sensor_lengths_mm=[95.0 + 5.0 * k for k in range(6)],
             actuator_lengths_mm=[110.0 - 5.0 * k for k in range(9)])


class Robot:
    def __init__(self, material: str | None = None, url: str = URL, n_skins: int = 1):
        from host.skin import Skin, lab_layouts
        from host.skin_calibration import calibrate
        self.url = url if material is None else f"{url}?material={material}"
        self.board = Firmata.open(self.url, timeout_s=10)
        self.cal = calibrate(self.board, lab_layouts(n_skins), **QUICK)
        self.skins = [Skin(self.board, s.layout, s) for s in self.cal.skins]
        self._learned = None

    @property
    def learned(self):
        if self._learned is None:
            from dataclasses import replace
            from host.skin_learning import learn
            self._learned = learn(self.board, self.skins)
            for s, r in zip(self.skins, self._learned):
                s.calibration = replace(s.calibration, kb_n_m2=r.kb_n_m2)
        return self._learned

    def close(self):
        self.board.close()


@pytest.fixture(scope="module")
def dragon():
    r = Robot("dragonskin10")
    yield r
    r.close()


@pytest.fixture(scope="module")
def smooth():
    r = Robot("smoothsil935")
    yield r
    r.close()


def test_calibration_is_plausible(dragon):
    s = dragon.cal.skin(1)
    for f in s.sensors.values():
        assert f.a0 > 0 and f.rmse_ic < 100, f
    for f in s.actuators.values():
        # eq. 7.3's quadratic surface misses the plant's force collapse near 90 mm: 1.2-1.4 N RMS
        assert f.rmse_n < 2.0, f
    assert s.radius_m == pytest.approx(0.0186, abs=0.0015)          # 7.4.1 measured 18.6 +- 0.6 mm
    assert all(0.09 < l < 0.12 for l in s.rest_lengths_m)
    # each fit against what the board and its sensor are: IC = K (C_sensor(l) + C_stray) over the sweep
    rig = dragon.board.port.rig
    lengths = np.array(QUICK["sensor_lengths_mm"]) * 1e-3
    for c in rig.config["capsensor"]:
        board, robot = rig.capsensors[c["name"]], rig.skin_robots[c["robot"]]
        ic = [board.gain_ic_per_farad * (robot.loose_sensor_capacitance_f(c["sensor"], l) + board.stray_farads)
              for l in lengths]
        a0, a1 = np.polyfit(lengths * 1e3, ic, 1)
        f = s.sensors[c["address"]]
        assert f.a0 == pytest.approx(a0, rel=0.03) and f.a1 == pytest.approx(a1, rel=0.10), (f, a0, a1)
        assert f.a0 * 105.0 + f.a1 == pytest.approx(a0 * 105.0 + a1, rel=0.01)


def test_an_actuator_goes_back_on_its_skin_vented(caplog):
    """7.3.2 on the rig's fixture: the actuator is characterised off its skin and vented before it is
    put back, so the segment is not yanked (at 25 psi it would overload it past eq. 8.31's buckling
    force)."""
    from host.skin import LAB_LAYOUTS, Skin, instruments_of
    from host.regulator import PressureStream
    from host.skin_calibration import ActuatorFixture, characterize_actuator
    with Firmata.open(URL, timeout_s=10) as board:
        skin = Skin(board, LAB_LAYOUTS[0])
        skin.ensure_present()
        skin.setup_regulators()
        robot = board.port.rig.skin_robots["robot"]
        rest = robot.curvatures_xy_per_m()[0]
        reg = skin.regulators[0]
        with caplog.at_level("WARNING"):
            fixture = ActuatorFixture(instruments_of(board)["actuator_fixture"], None)
            fit = characterize_actuator(board, reg, "A1", fixture, pressures_psi=[15.0, 25.0],
                                        lengths_mm=[110.0, 100.0, 90.0])
        assert fit.address == reg.address
        assert reg.read_pressure("psi") < 1.0
        with PressureStream(board, [reg.address], 10) as ps:       # 2 s back on the skin
            ps.run_for(2.0)
        assert np.hypot(*np.subtract(robot.curvatures_xy_per_m()[0], rest)) < 0.1
    assert "exceeds the Timoshenko buckling force" not in caplog.text


def test_state_estimation_over_table_7_1(dragon):
    from host.skin_control import TABLE_7_1_PSI, hold_pressures
    errors = []
    for row in TABLE_7_1_PSI:
        (d,) = hold_pressures(dragon.board, dragon.skins, [list(map(float, row))])
        errors.append(d["error_per_m"])
    print("Table 7.1 estimation errors (1/m):", [round(e, 2) for e in errors])
    assert max(errors) <= 1.0


def test_opposing_actuators_pulling_together_are_no_bend(dragon):
    """All four at 15 psi shorten the segment with every vertical sensor slack: eq. 6.1 on each pair
    cancels the common shortening (one sensor alone read 4.4 1/m of bend that was not there)."""
    from host.skin_control import hold_pressures
    (d,) = hold_pressures(dragon.board, dragon.skins, [[15.0, 15.0, 15.0, 15.0]])
    assert d["degraded"] and d["sensors"] == "x:2,4 y:1,3"
    assert d["error_per_m"] <= 0.7, d


def test_learned_stiffness_order_and_dragon_skin(dragon, smooth):
    kb_d = dragon.learned[0].kb_kn_mm2
    kb_s = smooth.learned[0].kb_kn_mm2
    print(f"learned Kb: Dragon Skin {kb_d:.1f}, Smooth-Sil {kb_s:.1f} kN mm^2 (thesis 65, 105)")
    assert kb_d < kb_s
    assert kb_d == pytest.approx(65.0, rel=0.25)


def test_learned_stiffness_smooth_sil_within_25_percent(smooth):
    """7.4.2: 105 +- 7 kN mm^2 on Smooth-Sil 935. The plant's McKibbens ride over their sensors (sect.
    7.2.3), their axes 6.6 mm outside the segment where eq. 7.2 takes the arm r: their moment is larger
    and they contract more than eq. 7.6 says, which offsets eq. 7.3's overstated force at eq. 7.6's length
    (the interface spring's stretch, eq. 8.11, is not in chapter 7's model)."""
    assert smooth.learned[0].kb_kn_mm2 == pytest.approx(105.0, rel=0.25)


def test_two_segments_the_bottom_learns_a_stiffer_segment_than_alone(smooth):
    """7.4.3: with the Dragon Skin segment on top, the Smooth-Sil segment below learns a larger Kb
    than on its own (thesis 140 against 100-105 kN mm^2): it carries the top's weight."""
    two = Robot(url="softloop://skin-2seg", n_skins=2)
    try:
        bottom, top = two.learned                  # skin 1 is the bottom segment's
        alone = smooth.learned[0].kb_kn_mm2
        print(f"skin-2seg learned Kb: bottom {bottom.kb_kn_mm2:.0f}, top {top.kb_kn_mm2:.0f} kN mm^2; "
              f"Smooth-Sil alone {alone:.0f}")
        assert bottom.kb_kn_mm2 > 1.1 * alone
        assert top.kb_kn_mm2 < bottom.kb_kn_mm2    # Dragon Skin is the softer segment
        # 7.4.3: one controller per segment, each on its own skin's four regulators
        from host.skin_control import track
        from host.skin_references import step
        res = track(two.board, two.skins, step(0.8, 0.0, 6.0, 1.0), "combined", truth=True)
        reports = res.report()
        print("skin-2seg combined step:", [(r["skin"], round(r["mean_error_per_m"], 3), r["settling_time_s"])
                                          for r in reports])
        assert [r["skin"] for r in reports] == [1, 2]
        for r, seg in zip(reports, res.segments):
            assert r["settling_time_s"] < 3.0 and r["mean_true_error_per_m"] < 0.4, r
            assert seg.kx[-1] == pytest.approx(0.8, abs=0.2) and abs(seg.ky[-1]) < 0.2
            assert max(p[3] for p in seg.p) > 5.0 and max(p[1] for p in seg.p) == 0.0   # actuator 4 bends +κx
    finally:
        two.close()


def _run(robot, controller, kb=None, ref=None):
    from host.skin_control import track
    from host.skin_references import step
    # 0.8 1/m: inside what one actuator reaches on either segment; the learning's states (one actuator
    # at 15-22 psi) are estimated at 0.9-1.4 1/m on Smooth-Sil and 1.3-2.0 1/m on Dragon Skin
    res = track(robot.board, robot.skins, ref or step(0.8, 0.0, 10.0, 1.0), controller, kb_n_m2=kb, truth=True)
    return res.report()[0]


def _four_runs(robot, label):
    """Generalized (Kb 60 kN mm^2) and learned feedforward, feedback and combined on `robot`."""
    robot.learned
    runs = {"generalized": _run(robot, "feedforward", kb=0.060), "feedforward": _run(robot, "feedforward"),
            "feedback": _run(robot, "feedback"), "combined": _run(robot, "combined")}
    for k, r in runs.items():
        print(f"{label} {k}: mean error {r['mean_error_per_m']:.3f} (camera {r['mean_true_error_per_m']:.3f}) 1/m, "
              f"settling {r['settling_time_s']} s")
    return runs


@pytest.fixture(scope="module")
def smooth_runs(smooth):
    return _four_runs(smooth, "Smooth-Sil")


def test_generalized_feedforward_is_worse_than_learned_on_smooth_sil(smooth_runs):
    assert smooth_runs["generalized"]["mean_error_per_m"] > smooth_runs["feedforward"]["mean_error_per_m"]
    assert smooth_runs["generalized"]["mean_true_error_per_m"] > smooth_runs["feedforward"]["mean_true_error_per_m"]


def test_combined_settles_faster_than_feedback_on_smooth_sil(smooth_runs):
    assert smooth_runs["combined"]["settling_time_s"] < smooth_runs["feedback"]["settling_time_s"]


@pytest.mark.xfail(strict=True, reason=(
    "measured 2026-12-15 on softloop://skin-1seg?material=smoothsil935, 0.8 1/m step at phi = 0 for 10 s: learned "
    "feedforward 0.108 (camera 0.161) 1/m, feedback 0.204 (camera 0.281), settling 0.3 s and 2.4 s (the figures "
    "after this sentence were measured before the own weight's moment was averaged exactly, at 0.118 against "
    "0.204). Feedforward's "
    "error is the learned stiffness's dependence on the state: the 12 point estimates are 86-93 kN mm^2 at 15 psi, "
    "102-114 at 18.5 and 121-132 at 22 (eq. 7.3 at eq. 7.6's length takes the force at a length longer than the "
    "actuator's by the interface's stretch T / k_int and its larger arm, times a McKibben slope that grows with "
    "pressure, plus eq. 7.3's fit of the zero-clipped force: tests/host/test_skin_fig_7_4.py), and the step "
    "needs ~15.5 psi, at the bottom of the learning's states (estimated 0.9-1.4 1/m), so Kb 107 overshoots it "
    "by 0.09 (camera 0.13) 1/m, less than feedback's 2.4 s transient costs. "
    "On Dragon Skin, whose learning states lie higher (1.3-2.0 1/m), the same step is further below them and the "
    "thesis's ordering holds (test_feedback_alone_beats_feedforward_alone_on_dragon_skin); on Smooth-Sil it holds "
    "at phi = 90 deg (0.187 against 0.217) and at 0.4 1/m (0.161 against 0.179), not at 0.6-1.2 1/m along "
    "+kappa_x nor averaged over the four directions at 0.8 1/m (0.191 against 0.170). A two-layer interface "
    "spring (1300 N/m, plants/skin_robot.py CH7_INTERFACE_STIFFNESS_N_M, not adopted) gives 0.180 against 0.185. "
    "The thesis does not give its reference's size"))
def test_feedback_alone_beats_feedforward_alone_on_smooth_sil(smooth_runs):
    assert smooth_runs["feedback"]["mean_error_per_m"] < smooth_runs["feedforward"]["mean_error_per_m"]


@pytest.fixture(scope="module")
def dragon_runs(dragon):
    return _four_runs(dragon, "Dragon Skin")


def test_feedback_alone_beats_feedforward_alone_on_dragon_skin(dragon_runs):
    """7.4.2: "using only feedback control, the system is ... better controlled than the feedforward
    alone", and the combined controller settles faster than feedback (Table 7.2, Dragon Skin: 1.9 s
    feedback, 1.0 s combined). Measured 2026-12-15 with this module: feedforward 0.241, feedback 0.181,
    combined 0.088 1/m (the skin's estimate, as on Smooth-Sil; by the camera 0.209, 0.268, 0.164: the
    estimate reads the bent Dragon Skin ~0.1 1/m high and feedback follows it), settling 1.9 s and
    1.2 s."""
    assert dragon_runs["feedback"]["mean_error_per_m"] < dragon_runs["feedforward"]["mean_error_per_m"]
    assert dragon_runs["combined"]["settling_time_s"] < dragon_runs["feedback"]["settling_time_s"]


def test_generalized_feedforward_beats_learned_on_dragon_skin(dragon_runs):
    """7.4.2: "For the Dragon Skin 10 Slow segment, the learned feedforward model did not perform as
    well as the generalized feedforward model" (Kb 60 against the learned 65: the step lies below the
    learning's states, where the stiffness the plant shows is lower). Measured 2026-12-15 with this
    module: 0.202 against 0.241 1/m (camera 0.190 against 0.209; run alone 0.170 against 0.224)."""
    assert dragon_runs["generalized"]["mean_error_per_m"] < dragon_runs["feedforward"]["mean_error_per_m"]


def test_spiral_saturates_under_feedforward(dragon):
    from host.skin_control import track
    from host.skin_references import spiral
    dragon.learned
    res = track(dragon.board, dragon.skins, spiral(20.0, 4.0), "feedforward")      # 8.5.2's spiral
    rep = res.report()[0]
    assert rep["clamped_s"], rep
    # Fig. 8.13: the curvature follows the spiral until the pressures reach their limit, then stays
    # near the largest one actuator at 25 psi gives while the reference grows on
    tr = res.segments[0]
    kappa = np.hypot(tr.array("kx"), tr.array("ky"))
    kd = np.hypot(tr.array("kxd"), tr.array("kyd"))
    sat = np.asarray(tr.saturated, bool).any(axis=1)
    free = ~sat & (kd > 0.5)
    print(f"spiral: error {np.mean(np.abs(kd - kappa)[free]):.2f} 1/m unclamped, "
          f"{np.mean((kd - kappa)[sat]):.2f} behind when clamped; |kappa| {kappa[sat].min():.2f}-{kappa[sat].max():.2f}")
    q = len(sat) // 4
    print(f"clamped in the last quarter: {sat[-q:].mean():.0%}; kd {kd[-q]:.2f}-{kd[-1]:.2f}, "
          f"kappa {kappa[-q:][sat[-q:]].min():.2f}-{kappa[-q:][sat[-q:]].max():.2f}")
    assert not sat[:q].any() and sat[-q:].mean() > 0.6      # reachable at first, mostly out of reach at the end
    assert np.mean((kd - kappa)[sat]) > 3 * np.mean(np.abs(kd - kappa)[free])
    # a plateau (whose height depends on the direction: two actuators pull on the diagonals), not the
    # growing reference: the curvature hardly rises with the reference over the last quarter
    slope = np.polyfit(kd[-q:][sat[-q:]], kappa[-q:][sat[-q:]], 1)[0]
    print(f"d kappa / d kappa_d over the last quarter: {slope:.2f}")
    assert slope < 0.3


def _board_target(rig, address):
    [board] = [b for b in rig.capsensors.values() if b.address == address]
    return board


def test_a_board_lost_mid_run_is_named_and_estimation_goes_on(dragon):
    from bus.clock import S
    from host.skin_control import track
    from host.skin_references import step
    dragon.learned
    rig = dragon.board.port.rig
    target = _board_target(rig, 23)                       # vertical sensor 4: the compressed side of +κx
    rig.sim.call_at(rig.sim.now + 3 * S, rig.bus.detach, target)
    try:
        res = track(dragon.board, dragon.skins, step(1.0, 0.0, 6.0, 1.0), "combined")
    finally:
        rig.bus.attach(target)
    assert any("vertical sensor 4 of skin 1" in e and "0x17" in e for e in res.events), res.events
    assert len(res.segments[0]) >= 55


def test_losing_both_sensors_of_an_axis_stops_and_vents(dragon):
    from bus.clock import S
    from host.skin_control import ControlStopped, track
    from host.skin_references import step
    dragon.learned
    rig = dragon.board.port.rig
    targets = [_board_target(rig, a) for a in (21, 23)]
    for t in targets:
        rig.sim.call_at(rig.sim.now + 3 * S, rig.bus.detach, t)
    rows = []
    try:
        with pytest.raises(ControlStopped) as e:
            track(dragon.board, dragon.skins, step(1.0, 0.0, 6.0, 1.0), "combined", on_row=rows.append)
    finally:
        for t in targets:
            rig.bus.attach(t)
    # the frames recorded until then reached the caller as they came (the CLI's --csv keeps them)
    assert 25 <= len(rows) <= 31 and float(rows[-1][0]) < 3.1 and rows[-1][1:3] == ("1.0000", "0.0000")
    text = str(e.value)
    assert "\n" not in text and "vertical sensor 2" in text and "vertical sensor 4" in text
    assert "actuators vented" in text


def _wetted(rig, addresses, farads=1e-9):
    """A board's sensor shorted by a drop of water (1 nF across it): its count saturates at 65535."""
    boards = [_board_target(rig, a) for a in addresses]
    before = [b.stray_farads for b in boards]

    def wet():
        for b in boards:
            b.stray_farads = farads

    def dry():
        for b, f in zip(boards, before):
            b.stray_farads = f
    return wet, dry


def test_a_saturating_board_is_named_and_not_fed_to_the_controller(dragon):
    from bus.clock import S
    from host.skin_control import track
    from host.skin_references import step
    dragon.learned
    rig = dragon.board.port.rig
    wet, dry = _wetted(rig, [23])                          # vertical sensor 4: the compressed side of +κx
    rig.sim.call_at(rig.sim.now + 3 * S, wet)
    said = []
    try:
        res = track(dragon.board, dragon.skins, step(1.0, 0.0, 6.0, 1.0), "combined", progress=said.append)
    finally:
        dry()
    [event] = [e for e in res.events if "vertical sensor 4 of skin 1" in e]
    assert event.startswith("vertical sensor 4 of skin 1 (capacitive board at I2C address 23 (0x17)): readings "
                            "rejected (saturated, raw 65535) since t = ") and event.endswith(" s, not used")
    assert said == [event]
    s = res.segments[0]
    assert len(s) >= 55 and s.sensors[-1].startswith("x:2 ")        # sensor 2 alone from then on
    assert res.report()[0]["mean_error_per_m"] < 0.5


def test_both_sensors_of_an_axis_saturating_stops_and_says_so(dragon):
    from bus.clock import S
    from host.skin_control import ControlStopped, track
    from host.skin_references import step
    dragon.learned
    rig = dragon.board.port.rig
    wet, dry = _wetted(rig, [21, 23])
    rig.sim.call_at(rig.sim.now + 3 * S, wet)
    try:
        with pytest.raises(ControlStopped) as e:
            track(dragon.board, dragon.skins, step(1.0, 0.0, 6.0, 1.0), "combined")
    finally:
        dry()
    text = str(e.value)
    assert "\n" not in text
    assert "vertical sensor 2 of skin 1 saturated, vertical sensor 4 of skin 1 saturated (readings rejected): " in text
    assert "κx cannot be estimated" in text and text.endswith("actuators vented, control stopped")


def test_cli_calibrate_learn_track(tmp_path, capsys):
    from host.cli import main
    cal = tmp_path / "skin.json"
    url = f"{URL}?material=smoothsil935"
    assert main(["--port", url, "skin", "calibrate", "--repeats", "1", "--sensor-step", "12.5",
                 "--actuator-step", "10", "--out", str(cal)]) == 0
    learned = tmp_path / "learn.csv"
    assert main(["--port", url, "skin", "learn", "--calibration", str(cal), "--out", str(cal),
                 "--csv", str(learned)]) == 0
    capsys.readouterr()
    rows = list(csv.DictReader(learned.open()))
    assert [(r["actuator"], r["setpoint_psi"]) for r in rows] == [(str(i), p) for i in "1234"
                                                                  for p in ("15", "18.5", "22")]
    kb = json.loads(cal.read_text())["skins"][0]["kb_n_m2"] * 1e3
    assert sum(float(r["kb_kn_mm2"]) for r in rows) / 12 == pytest.approx(kb, abs=0.01)
    # the same mid-calibration: one line, the actuators vented, and the file given to --out untouched
    before = cal.read_bytes()
    assert main(["--port", f"{url}&skin1.v1.disconnect_s=8", "skin", "calibrate", "--repeats", "1",
                 "--sensor-step", "12.5", "--actuator-step", "10", "--out", str(cal)]) == 1
    error = capsys.readouterr().err.splitlines()[-1]
    assert error.startswith("softloop: error: ") and error.endswith("actuators vented, calibration stopped"), error
    assert cal.read_bytes() == before
    # a board whose wires come off mid-learning: the learning stops with one line, the actuators
    # vented, and the estimates made until then are kept
    cut = tmp_path / "cut.csv"
    assert main(["--port", f"{url}&skin1.v1.disconnect_s=30", "skin", "learn", "--calibration", str(cal),
                 "--csv", str(cut)]) == 1
    error = capsys.readouterr().err.splitlines()[-1]
    assert error.startswith("softloop: error: ") and error.endswith("actuators vented, learning stopped"), error
    assert 2 <= len(list(csv.DictReader(cut.open()))) < 12
    assert main(["--port", url, "--json", "skin", "track", "--calibration", str(cal), "--trajectory", "step",
                 "--controller", "combined", "--duration", "5", "--plot", str(tmp_path / "t.png"),
                 "--csv", str(tmp_path / "t.csv")]) == 0
    doc = json.loads(capsys.readouterr().out)
    seg = doc["segments"][0]
    assert seg["frames"] >= 45 and math.isfinite(seg["mean_error_per_m"])
    assert (tmp_path / "t.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "t.csv").read_text().startswith("time_s,kxd_1")
    assert "note:" not in capsys.readouterr().err            # the bench it was calibrated on
    # beyond reach (one actuator at 25 psi bends Smooth-Sil to ~1.4 1/m): the CLI says so, on stderr
    # when the CSV has stdout
    argv = ["--port", url, "skin", "track", "--calibration", str(cal), "--trajectory", "step", "--kappa", "3",
            "--controller", "feedforward", "--duration", "3"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "note: skin 1: desired states beyond reach: pressures clamped at 25 psi on actuator 4 for " in out
    assert main(argv + ["--csv", "-"]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("time_s,kxd_1") and "note" not in out
    assert err.startswith("softloop: note: skin 1: desired states beyond reach: pressures clamped at 25 psi on "
                          "actuator 4 for "), err
    # both sensors of the x axis lose their wires 14 s into the rig's life (its `disconnect_s`): control
    # stops and vents with one line, exit 1, and the CSV keeps every frame until then
    gone = f"{url}&skin1.v2.disconnect_s=14&skin1.v4.disconnect_s=14"
    trace = tmp_path / "stopped.csv"
    assert main(["--port", gone, "skin", "track", "--calibration", str(cal), "--trajectory", "step",
                 "--controller", "feedback", "--duration", "30", "--csv", str(trace)]) == 1
    note, error = capsys.readouterr().err.splitlines()   # (another URL than the calibration's: a note first)
    assert note.startswith("softloop: note: the calibration was made on ")
    assert "not answering" in error and "actuators vented, control stopped" in error, error
    rows = trace.read_text().splitlines()
    assert rows[0].startswith("time_s,kxd_1") and len(rows) > 20
    # on another bench the run goes ahead, with one line that says so
    assert main(["--port", "softloop://skin-2seg", "--json", "skin", "estimate", "--calibration", str(cal),
                 "--pressures=0,0,0,0", "--settle", "0.5", "--average", "0.5"]) == 0
    err = capsys.readouterr().err
    assert err.splitlines() == [f"softloop: note: the calibration was made on {url}; this run is on "
                                "softloop://skin-2seg"], err
