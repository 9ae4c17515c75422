"""Feedforward (eqs. 7.5-7.7), the PD of eq. 7.8 (incremental, one side per axis, held inside the
pressure limits), the combined controller, saturation, the references of 7.4.2/8.5.2 and the
tracking metrics, against hand-computed cases."""

import math

import numpy as np
import pytest

from host.skin import LAB_LAYOUTS, Skin
from host.skin_calibration import ActuatorFit, SkinCalibration
from host.skin_control import (PD, SegmentController, SegmentTrace, actuator_lengths, error_per_second,
                               feedforward_forces, feedforward_pressures, segment_report)
from host.skin_estimation import State
from host.skin_references import by_name, kappa_for_offset, spiral, square, infinity, state_for_tip, step, tip_offset

R = 0.0175
KB = 0.060          # 60 kN mm²


def test_eq_7_7_forces():
    f1, f2, f3, f4 = feedforward_forces(2.0, -1.0, KB, R)
    assert (f2, f3) == (0.0, 0.0)
    assert f4 == pytest.approx(2.0 * 0.06 / 0.0175)        # 6.857 N
    assert f1 == pytest.approx(1.0 * 0.06 / 0.0175)        # 3.429 N
    assert feedforward_forces(0.0, 0.0, KB, R) == (0.0, 0.0, 0.0, 0.0)


def test_eq_7_6_lengths():
    assert actuator_lengths(2.0, -1.0, 0.1, R) == pytest.approx(
        (0.1 * (1 - R), 0.1 * (1 + 2 * R), 0.1 * (1 + R), 0.1 * (1 - 2 * R)))


def test_eq_7_5_pressures():
    fits = [ActuatorFit(0, "a", (-2.0, 0.5, 0.0, 0.0, 0.0))] * 4        # F = 0.5 p − 2
    p = feedforward_pressures(2.0, -1.0, KB, R, 0.1, fits)
    assert p[0] == pytest.approx((0.06 / 0.0175 + 2) / 0.5)             # 10.857 psi
    assert p[3] == pytest.approx((2 * 0.06 / 0.0175 + 2) / 0.5)         # 17.714 psi
    assert p[1] == p[2] == 0.0                                           # no force wanted: vented
    # a length-dependent fit: F = p (1 + 0.001 l[mm]); actuator 4 at 100 (1 − 2 · 0.0175) = 96.5 mm
    fits = [ActuatorFit(0, "a", (0.0, 1.0, 0.0, 0.001, 0.0))] * 4
    p = feedforward_pressures(2.0, 0.0, KB, R, 0.1, fits)
    assert p[3] == pytest.approx(2 * 0.06 / 0.0175 / 1.0965)


def test_eq_7_5_out_of_reach_lengths_saturate():
    """Where eq. 7.6 makes the actuator so short that eq. 7.3 no longer gains force with pressure
    (b1 + b3·l <= 0), or no longer than 0, no pressure gives the force: +inf, which the controller
    clamps at its limit and flags (not eq. 7.5's negative pressure, which would vent it)."""
    # F = p (l[mm] − 80) / 20: b1 + b3·l = 0 at 80 mm
    fits = [ActuatorFit(0, "a", (0.0, -4.0, 0.0, 0.05, 0.0))] * 4
    kappa = 0.15 / R                                     # actuator 4 at 100 (1 − 0.15) = 85 mm
    assert feedforward_pressures(kappa, 0.0, KB, R, 0.1, fits)[3] == pytest.approx(
        (kappa * KB / R) / (-4.0 + 0.05 * 85.0))
    for kappa in (0.2 / R, 0.5 / R, 1.0 / R, 3.0 / R):   # 80 mm, 50 mm, 0 mm, −200 mm
        p = feedforward_pressures(kappa, -kappa, KB, R, 0.1, fits)
        assert p[3] == math.inf and p[0] == math.inf, kappa
        assert p[1] == p[2] == 0.0
    ff = SegmentController(skin(kb=KB), "feedforward", step(1.0))
    ff.fits = fits
    p, sat = ff.command(0.5 / R, 0.0, state(0, 0), 0.1)
    assert p == [0.0, 0.0, 0.0, 25.0] and sat == [False, False, False, True]
    comb = SegmentController(skin(kb=KB), "combined", step(1.0))
    comb.fits = fits
    p, sat = comb.command(0.5 / R, 0.0, state(0, 0), 0.1)
    assert p == [0.0, 0.0, 0.0, 25.0] and sat[3]


def test_pd_eq_7_8_by_hand():
    pd = PD()
    # κx,d = 2 > 0: p2 = 0, p4 += 0.75 · 2 (no derivative on the first step)
    assert pd.update(2.0, 0.0, 0.0, 0.0, 0.1) == pytest.approx([0, 0, 0, 1.5])
    # e = 1: p4 += 0.75 · 1 + 0.005 · (1 − 2)/0.1 = 0.70
    assert pd.update(2.0, 0.0, 1.0, 0.0, 0.1) == pytest.approx([0, 0, 0, 2.2])
    # κy,d = −2 < 0: p1 −= 0.75 · (−2 − 0) → +1.5, p3 = 0
    # and on x, e = 1 again: ė = 0, p4 += 0.75
    assert pd.update(2.0, -2.0, 1.0, 0.0, 0.1) == pytest.approx([1.5, 0, 0, 2.95])
    # the sign of κx,d flips: p4 = 0 and p2 starts from 0
    out = pd.update(-1.0, -2.0, 0.0, 0.0, 0.1)
    assert out[3] == 0.0 and out[1] == pytest.approx(0.75)


def test_pd_is_held_inside_the_limits():
    pd = PD()
    for _ in range(100):
        out = pd.update(4.0, 0.0, 0.0, 0.0, 0.1, hi=25.0)
    assert out[3] == 25.0
    out = pd.update(4.0, 0.0, 5.0, 0.0, 0.1, hi=25.0)          # e = −1 comes off the limit at once
    assert out[3] < 25.0
    # on top of a feedforward base
    pd = PD()
    assert pd.update(2.0, 0.0, 0.0, 0.0, 0.1, base=(0, 0, 0, 10.0)) == pytest.approx([0, 0, 0, 11.5])
    pd = PD()
    assert pd.update(2.0, 0.0, 5.0, 0.0, 0.1, base=(0, 0, 0, 1.0)) == pytest.approx([0, 0, 0, 0.0])  # never < 0


def skin(kb=None):
    lay = LAB_LAYOUTS[0]
    acts = {a: ActuatorFit(a, f"actuator {i + 1}", (0.0, 0.2, 0.0, 0.0, 0.0)) for i, a in enumerate(lay.regulators)}
    from host.skin_calibration import SensorFit
    sens = {a: SensorFit(a, "s", 200.0, 0.0, 0.095, 0.12) for a in lay.boards}
    cal = SkinCalibration(lay, sens, acts, radius_m=R, rest_lengths_m=(0.1,) * 4, kb_n_m2=kb)
    return Skin(None, lay, cal)


def state(kx, ky):
    return State(kx, ky, kx, ky, 0.1)


def test_segment_controller_modes_and_saturation():
    ref = step(3.0)
    with pytest.raises(ValueError, match="needs a bending stiffness"):
        SegmentController(skin(), "feedforward", ref)
    ff = SegmentController(skin(), "feedforward", ref, kb_n_m2=KB)
    # F4 = 3 · 0.06 / 0.0175 = 10.29 N → 51.4 psi at 0.2 N/psi: beyond reach, clamped at 25
    p, sat = ff.command(3.0, 0.0, state(0, 0), 0.1)
    assert p == pytest.approx([0, 0, 0, 25.0]) and sat == [False, False, False, True]
    p, sat = ff.command(1.0, 0.0, state(0, 0), 0.1)
    assert p[3] == pytest.approx(0.06 / 0.0175 / 0.2) and not any(sat)
    fb = SegmentController(skin(), "feedback", ref)
    assert fb.command(1.0, 0.0, state(0, 0), 0.1)[0] == pytest.approx([0, 0, 0, 0.75])
    comb = SegmentController(skin(kb=KB), "combined", ref)                # the learned Kb
    p, _ = comb.command(1.0, 0.0, state(0.5, 0), 0.1)
    assert p[3] == pytest.approx(0.06 / 0.0175 / 0.2 + 0.375)
    with pytest.raises(ValueError, match="unknown controller"):
        SegmentController(skin(), "bang-bang", ref)


def test_references():
    s = step(3.0, math.pi / 2, 10.0, 1.0)
    assert s(0.5) == (0.0, 0.0)
    assert s(1.0) == pytest.approx((0.0, 3.0))
    # κx,d is 0 but for rounding: eq. 7.7 asks actuators 2 and 4 for nothing, and they stay vented
    fits = [ActuatorFit(0, "a", (-2.0, 0.5, 0.0, 0.0, 0.0))] * 4        # 4 psi for no force
    assert s(1.0)[0] != 0.0
    assert feedforward_pressures(*s(1.0), KB, R, 0.1, fits)[1::2] == [0.0, 0.0]
    sp = spiral(40.0)
    assert sp(10.0) == pytest.approx((-1.0, 0.0), abs=1e-12)             # κ = 1, φ = π
    assert math.hypot(*sp(40.0)) == pytest.approx(4.0)
    assert kappa_for_offset(tip_offset(3.0, 0.1), 0.1) == pytest.approx(3.0)
    assert state_for_tip(tip_offset(2.0, 0.1), 0.0, 0.1) == pytest.approx((2.0, 0.0))
    sq = square(40.0, 0.1)
    # the square's corner at the end of the first eighth turn asks for more than the circle
    assert math.hypot(*sq(2.5)) > math.hypot(*spiral(40.0)(2.5))
    inf = infinity(40.0, 0.1)
    assert inf(0.0) == (0.0, 0.0)
    assert by_name("spiral").duration_s == 40.0
    with pytest.raises(ValueError, match="unknown trajectory"):
        by_name("zigzag")


def test_metrics_by_hand():
    tr = SegmentTrace(1)
    ref = step(2.0, 0.0, 3.0, 1.0)
    for k in range(31):
        t = k * 0.1
        kxd, _ = ref(t)
        kx = 0.0 if t < 1.0 else min(2.0, 2.0 * (t - 1.0) / 0.5)     # reaches 2 after 0.5 s
        tr.t_s.append(t); tr.kxd.append(kxd); tr.kyd.append(0.0); tr.kx.append(kx); tr.ky.append(0.0)
        tr.p.append([0.0] * 4); tr.saturated.append([False, False, False, k > 25]); tr.degraded.append(False)
        tr.sensors.append("x:2"); tr.kx_true.append(math.nan); tr.ky_true.append(math.nan)
    rep = segment_report(tr, ref)
    # band max(0.1 · 2, 0.3) = 0.3: error 2 − 4 (t − 1) ≤ 0.3 from t = 1.425, first frame at 1.5 s
    assert rep["settling_band_per_m"] == 0.3
    from host.skin_references import spiral
    assert segment_report(tr, spiral(3.0))["settling_band_per_m"] is None      # a spiral does not settle
    assert rep["settling_time_s"] == pytest.approx(0.5)
    assert rep["clamped_s"] == {"4": pytest.approx(0.5)}
    e = tr.error()
    assert rep["mean_error_per_m"] == pytest.approx(e.mean())
    assert error_per_second(np.array([0, 0.5, 1.0, 1.5]), np.array([1.0, 3.0, 5.0, 7.0])) == [2.0, 6.0]
    # a 2 s run's last frame, at 2.000 s, closes the second second (no one-frame third second)
    assert error_per_second(np.array([0, 0.5, 1.0, 1.5, 2.0]), np.array([1.0, 3.0, 5.0, 7.0, 9.0])) == [2.0, 7.0]
    assert error_per_second(np.array([0, 1.0, 2.0, 2.5]), np.array([1.0, 3.0, 5.0, 7.0])) == [1.0, 3.0, 6.0]


# ---------------------------------------------------------------------------------------------
# the whole loop on a model segment behind a stand-in for the Firmata client (the wiring of
# frames, estimation, set points and venting; the emulated rig is the end-to-end tests' business)

from host.errors import FirmataTimeout
from host.firmata import I2CReply
from host.skin_control import ControlStopped, track
from host.units import ASDX_030PD, kpa_to_psi


class ModelSegment:
    """Regulators 10-13 and boards 20-25 of skin 1 on a linear segment: F = 0.2 N/psi · p,
    κ = r·(F4 − F2)/Kb along x (and 3/1 along y), first-order lags of 0.1 s (pressure) and 0.2 s
    (shape); boards read IC = 200·l[mm] + 8000 of the sensor lengths l_i = 100 (1 ± κ r) mm."""

    name = "model"
    port = None
    reply_timeout_s = 1.0

    def __init__(self, kb=0.03, missing_after=None, silent_after=None):
        self.kb, self.tick, self.dt = kb, -1, 0.01
        self.set = {a: 0.0 for a in (10, 11, 12, 13)}
        self.p = dict(self.set)
        self.k = [0.0, 0.0]
        self.writes = []
        self.reads = []
        self.missing_after = missing_after or {}
        self.silent_after = silent_after      # from then on nothing answers at all (a hung board)

    def set_sampling_interval(self, ms):
        self.dt = ms / 1000

    def discard(self, pred):
        return 0

    def i2c_read_continuous(self, *a, **k):
        pass

    def i2c_stop_reading(self, a):
        pass

    def sync(self, timeout_s=None):
        pass

    def i2c_write(self, address, data):
        data = bytes(data)
        self.writes.append((self.tick, address, data))
        if data[0] == 16:
            self.set[address] = kpa_to_psi(ASDX_030PD.kpa_from_adresh(data[1]))
        if data[0] == 18 and data[1] == 0:
            self.set[address] = 0.0

    def wait_for(self, pred, timeout_s=None, what="", fail=None):
        self.tick += 1
        for a in self.p:
            self.p[a] += (self.set[a] - self.p[a]) * self.dt / 0.1
        f = {a: 0.2 * max(0.0, self.p[a]) for a in self.p}
        target = [R * (f[13] - f[11]) / self.kb, R * (f[12] - f[10]) / self.kb]
        for i in (0, 1):
            self.k[i] += (target[i] - self.k[i]) * self.dt / 0.2
        return I2CReply(10, 19, self._pressure_bytes(10))

    def _pressure_bytes(self, a):
        c = ASDX_030PD.counts10_from_kpa(max(0.0, self.p[a]) * 6.894757)
        return bytes(((c << 6) >> 8, (c << 6) & 0xC0))

    def i2c_read_once(self, address, count, register=None, timeout_s=None):
        self.reads.append((self.tick, address, timeout_s))
        if self.silent_after is not None and self.tick * self.dt >= self.silent_after:
            raise FirmataTimeout(f"no I2C reply from address {address} from {self.name} within {timeout_s:g} s")
        if address in self.missing_after and self.tick * self.dt >= self.missing_after[address]:
            return I2CReply(address, 0, b"", short=True)
        if register == 19:
            return I2CReply(address, 19, self._pressure_bytes(address))
        kx, ky = self.k
        l = {20: 1 + ky * R, 21: 1 + kx * R, 22: 1 - ky * R, 23: 1 - kx * R, 24: 0.9, 25: 0.9}[address] * 100.0
        c = int(round(200 * l + 8000))
        return I2CReply(address, 0, bytes((c >> 8, c & 0xFF)))


def model_skin(board, kb=None):
    from host.skin_calibration import SensorFit
    lay = LAB_LAYOUTS[0]
    acts = {a: ActuatorFit(a, f"actuator {i + 1}", (0.0, 0.2, 0.0, 0.0, 0.0)) for i, a in enumerate(lay.regulators)}
    sens = {a: SensorFit(a, lay.sensor_name(a), 200.0, 8000.0, 0.095, 0.12) for a in lay.boards}
    cal = SkinCalibration(lay, sens, acts, radius_m=R, rest_lengths_m=(0.1,) * 4, offset_per_m=0.0, kb_n_m2=kb)
    return Skin(board, lay, cal)


def test_loop_feedforward_with_the_true_kb_reaches_the_step():
    board = ModelSegment(kb=0.03)
    res = track(board, [model_skin(board, kb=0.03)], step(2.0, 0.0, 4.0, 0.5), "feedforward")
    s = res.segments[0]
    assert len(s) == 41 and s.t_s[1] == pytest.approx(0.1)        # 10 Hz on the board's cadence
    assert s.kx[-1] == pytest.approx(2.0, abs=0.05) and abs(s.ky[-1]) < 0.01
    assert s.p[-1][3] == pytest.approx(2.0 * 0.03 / R / 0.2, abs=0.01)
    # vented at the end: every regulator set to release in manual mode
    assert {a for _, a, d in board.writes if d == bytes((18, 0))} == {10, 11, 12, 13}


def test_loop_feedback_converges_and_combined_gets_there_sooner():
    """Both reach the step; combined (a learned Kb 10 % off) enters the band first. (On this model
    its settling is not shorter: eq. 7.8's increments accumulate while the segment lags the
    feedforward pressures and overshoot, 2.0 s against feedback's 1.8 s; the rig's figures are in
    test_skin_e2e.)"""
    first = {}
    for mode in ("feedback", "combined"):
        board = ModelSegment(kb=0.03)
        res = track(board, [model_skin(board)], step(2.0, 0.0, 8.0, 0.5), mode,
                    kb_n_m2=None if mode == "feedback" else 0.033)
        s = res.segments[0]
        assert s.kx[-1] == pytest.approx(2.0, abs=0.15)
        e = s.error()
        first[mode] = next(t for t, v in zip(s.t_s, e) if t > 0.5 and v < 0.3)
    assert first["combined"] < first["feedback"] - 0.5


def test_loop_beyond_reach_is_clamped_and_reported():
    board = ModelSegment(kb=0.03)
    res = track(board, [model_skin(board, kb=0.03)], step(6.0, 0.0, 3.0, 0.5), "feedforward")
    rep = res.report()[0]
    assert set(rep["clamped_s"]) == {"4"} and rep["clamped_s"]["4"] > 2.0
    assert max(p[3] for p in res.segments[0].p) == 25.0


def test_loop_a_lost_board_is_named_and_the_other_side_takes_over():
    board = ModelSegment(kb=0.03, missing_after={21: 2.0})
    res = track(board, [model_skin(board, kb=0.03)], step(2.0, 0.0, 4.0, 0.5), "combined")
    assert any("vertical sensor 2 of skin 1 (capacitive board at I2C address 21 (0x15)) stopped answering at "
               "t = 2.00 s" in e for e in res.events), res.events
    s = res.segments[0]
    assert s.sensors[-1].startswith("x:4") and s.kx[-1] == pytest.approx(2.0, abs=0.2)


def test_loop_losing_an_axis_stops_and_vents():
    board = ModelSegment(kb=0.03, missing_after={21: 2.0, 23: 2.0})
    with pytest.raises(ControlStopped) as e:
        track(board, [model_skin(board, kb=0.03)], step(2.0, 0.0, 4.0, 0.5), "combined")
    text = str(e.value)
    assert "\n" not in text
    assert "skin 1 at t = 2.00 s: vertical sensor 2 of skin 1, vertical sensor 4 of skin 1 not answering" in text
    assert text.endswith("actuators vented, control stopped")
    assert {a for _, a, d in board.writes if d == bytes((18, 0))} == {10, 11, 12, 13}


def test_loop_a_missing_regulator_stops_and_its_vent_is_not_claimed():
    # StandardFirmata reports no write's NACK: a regulator that does not answer cannot be
    # confirmed vented, and the message must not say it was; the others are read back and are
    board = ModelSegment(kb=0.03, missing_after={11: -1.0})   # from the start
    with pytest.raises(ControlStopped) as e:
        track(board, [model_skin(board, kb=0.03)], step(2.0, 0.0, 4.0, 0.5), "combined")
    text = str(e.value)
    assert "\n" not in text and "actuators vented" not in text
    assert text.endswith("vent not confirmed for actuator 2 of skin 1 at 11 (0x0B), control stopped"), text
    assert {a for _, a, d in board.writes if d == bytes((18, 0))} == {10, 11, 12, 13}


def test_loop_a_silent_board_stops_and_the_vent_does_not_wait_on_every_regulator():
    board = ModelSegment(kb=0.03, silent_after=2.0)
    with pytest.raises(ControlStopped) as e:
        track(board, [model_skin(board, kb=0.03)], step(2.0, 0.0, 4.0, 0.5), "combined")
    text = str(e.value)
    assert "\n" not in text and text.startswith("no I2C reply from address")
    assert text.endswith("vent not confirmed for actuator 1 of skin 1 at 10 (0x0A), actuator 2 of skin 1 at 11 (0x0B), "
                         "actuator 3 of skin 1 at 12 (0x0C), actuator 4 of skin 1 at 13 (0x0D), control stopped"), text
    assert {a for _, a, d in board.writes if d == bytes((18, 0))} == {10, 11, 12, 13}   # the vents were sent
    # the loop's read that found the board silent, then the vent's first confirmation (at most 1 s),
    # and no more: the others are not waited for
    assert board.reads[-2:] == [(board.tick, 20, 2.0), (board.tick, 10, 1.0)]


def test_vent_of_two_skins_on_a_silent_board_waits_once():
    from host.skin import vent_all
    board = ModelSegment(kb=0.03, silent_after=-1.0)
    skins = [model_skin(board, kb=0.03), Skin(board, LAB_LAYOUTS[1])]
    unconfirmed = vent_all(skins)
    assert unconfirmed == [f"actuator {i % 4 + 1} of skin {i // 4 + 1} at {a} (0x{a:02X})" for i, a in enumerate(range(10, 18))]
    assert {a for _, a, d in board.writes if d == bytes((18, 0))} == set(range(10, 18))
    assert board.reads == [(board.tick, 10, 1.0)]          # one read of at most 1 s for the eight


def test_hold_a_lost_board_is_named_and_the_estimate_goes_on():
    from host.skin_control import hold_pressures
    board = ModelSegment(kb=0.03, missing_after={21: 1.0})
    said = []
    [doc] = hold_pressures(board, [model_skin(board, kb=0.03)], [[0.0, 0.0, 0.0, 10.0]], settle_s=2.0,
                           average_s=1.0, progress=said.append)
    assert doc["lost_sensors"] == ["vertical sensor 2 of skin 1"] and doc["degraded"]
    assert doc["sensors"].startswith("x:4")
    assert said == ["vertical sensor 2 of skin 1 (capacitive board at I2C address 21 (0x15)) stopped answering "
                    "at t = 1.00 s"]
    assert doc["kx_per_m"] > 0.5                 # still the bend actuator 4 makes, from sensor 4 alone


def test_hold_losing_an_axis_stops_and_vents():
    from host.skin_control import hold_pressures
    board = ModelSegment(kb=0.03, missing_after={21: 1.0, 23: 1.0})
    with pytest.raises(ControlStopped) as e:
        hold_pressures(board, [model_skin(board, kb=0.03)], [[0.0, 0.0, 0.0, 10.0]], settle_s=0.5, average_s=1.0)
    text = str(e.value)
    assert "\n" not in text
    assert "skin 1 at t = 1.00 s: vertical sensor 2 of skin 1, vertical sensor 4 of skin 1 not answering" in text, text
    assert text.endswith("actuators vented, estimate stopped")
    vents = [a for _, a, d in board.writes if d == bytes((18, 0))]
    assert sorted(vents) == [10, 11, 12, 13]                  # each actuator vented, once
