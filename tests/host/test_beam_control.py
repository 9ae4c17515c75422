"""The PID (anti-windup, side selection, cap), the SMA drivers, the angle limit, and closed- and
open-loop runs on the emulated SMA beam bench (`softloop://sma-prismatic`; the probes are
test_ads1115_driver's), including the sensor faults that must switch the coils off, made as they
happen on the bench: a general-call reset of the ADS1115, a hung or rebooting board, a converter
that is not at its address.

The assertions are the driver's (cadence, what is written to the coils and when, what is said),
not the plant's: the beam's angles and settling times are the end-to-end tests' business."""

import math

import numpy as np
import pytest

from bus.clock import MS, S
from host.beam import SAFE_MAX_PWM, SMADrivers, check_angle
from host.beam_calibration import calibrate
from host.beam_control import (PAPER_GAINS, PID, ControlStopped, Gains, open_loop_report, run_closed_loop,
                               run_open_loop, split_command, step_report)
from host.beam_references import Hold, Program, Phase, ReferenceSignal, ramp, step
from host.firmata import I2C_WRITE, I2CRequest

from test_ads1115_driver import ADC, open_bench, stall

PIN_MODE_PWM = 3
GAINS = Gains(20, 0.4, 0.1)


@pytest.fixture(scope="module")
def shared():
    b = open_bench()
    yield b
    b.close()


@pytest.fixture(scope="module")
def cal(shared):
    """Eq. 4.1 for this rig's beam (every bench of the rig and seed has the same one)."""
    c = calibrate(shared.board, repetitions=1)
    shared.board.sync()
    return c


@pytest.fixture
def bench(shared, cal):
    shared.clear()
    yield shared
    shared.board.sync()


def never_both(pwm_log) -> bool:
    """On the board: were coil pins 5 and 6 ever driven at the same time?"""
    level = {5: 0, 6: 0}
    for _, pin, value in pwm_log:
        level[pin] = value
        if level[5] and level[6]:
            return False
    return True


def replay_pid(trace, gains: Gains, limit: int = SAFE_MAX_PWM) -> list[float]:
    """The controller outputs the documented PID gives for the trace's errors and frame times."""
    pid, out, prev = PID(gains, limit=limit), [], None
    for t, phase, ref, angle in zip(trace.t_s, trace.phase, trace.reference_deg, trace.angle_deg):
        if phase != prev:
            pid.reset()
            prev = phase
        if math.isnan(ref):                # an off phase: no control
            out.append(math.nan)
            continue
        dt = 0.0 if pid.prev_error is None else t - last
        out.append(pid.update(ref - angle, dt))
        last = t
    return out


# ---- PID


def test_pid_terms():
    pid = PID(Gains(2.0, 0.5, 0.1), limit=1000)
    assert pid.update(10.0, 0.1) == pytest.approx(2 * 10 + 0.5 * 1.0)          # no derivative on the first
    assert pid.update(8.0, 0.1) == pytest.approx(2 * 8 + 0.5 * 1.8 + 0.1 * (-20))
    pid.reset()
    assert pid.integral == 0 and pid.prev_error is None


def test_pid_saturates_and_does_not_wind_up():
    g = Gains(10.0, 1.0, 0.0)
    clamped, naive = PID(g, limit=100), PID(g, limit=1e9)
    for _ in range(100):                              # 10 s of a 20° error: output far beyond 100
        assert clamped.update(20.0, 0.1) == 100.0
        naive.update(20.0, 0.1)
    assert clamped.saturated
    assert naive.integral == pytest.approx(200.0)
    assert clamped.integral < 20.0                    # conditional integration held it
    # the error reverses: the clamped controller leaves saturation at once, the naive one cannot
    u_clamped = clamped.update(-5.0, 0.1)
    u_naive = min(100.0, naive.update(-5.0, 0.1))
    assert u_clamped < 0 < u_naive


def test_pid_integrates_when_error_pulls_back_from_saturation():
    pid = PID(Gains(10.0, 1.0, 0.0), limit=50)
    pid.integral = 100.0                              # deep positive integral
    before = pid.integral
    pid.update(-1.0, 0.1)                             # unsaturated u = -10 + 99.9 > 50, but e < 0
    assert pid.integral == pytest.approx(before - 0.1)


def test_split_command_one_side_at_a_time():
    assert split_command(0.0) == (0, 0)
    assert split_command(12.4) == (12, 0)
    assert split_command(-12.6) == (0, 13)
    assert split_command(300.0) == (255, 0)
    assert split_command(-300.0, max_pwm=80) == (0, 80)
    assert split_command(math.nan) == (0, 0)
    for u in np.linspace(-400, 400, 81):
        a, b = split_command(float(u), 200)
        assert (a == 0 or b == 0) and 0 <= a <= 200 and 0 <= b <= 200


def test_drivers_never_drive_both_and_switch_off_first(bench):
    d = SMADrivers(bench.board, max_pwm=100)
    d.setup()
    bench.board.sync()
    firmata = bench.sketch.Firmata
    assert firmata.getPinMode(5) == firmata.getPinMode(6) == PIN_MODE_PWM
    d.drive(150, 0)                                    # capped
    bench.board.sync()
    assert (bench.pin_value(5), bench.pin_value(6)) == (100, 0)
    bench.clear()
    d.drive(0, 40)
    bench.board.sync()
    assert [(pin, v) for _, pin, v in bench.pwm] == [(5, 0), (6, 40)]   # on the board: A off, then B on
    bench.clear()
    d.drive(0, 40)
    assert bench.rx == b""                             # unchanged: not resent
    with pytest.raises(ValueError, match="one at a time"):
        d.drive(10, 10)
    with pytest.raises(ValueError, match="0..255"):
        d.drive(256, 0)
    assert d.safe_off() is True                        # the board confirmed it
    assert bench.pin_value(5) == bench.pin_value(6) == 0


def test_safe_off_says_so_when_the_board_does_not_confirm():
    b = open_bench()
    try:
        d = SMADrivers(b.board)
        d.setup()
        d.drive(30, 0)
        b.board.sync()
        stall(b)
        assert d.safe_off() is False                   # the writes went out, nothing carried them out
        assert b.pin_value(5) == 30 and b.sketch.hung is not None
    finally:
        b.close()


# ---- angle limit


def test_angle_limit():
    assert check_angle(60) == 60 and check_angle(-60.0) == -60
    with pytest.raises(ValueError, match=r"^commanded angle 60.5° is outside the beam's range of ±60°$"):
        check_angle(60.5)
    with pytest.raises(ValueError, match="finite"):
        check_angle(math.nan)
    with pytest.raises(ValueError, match="outside"):
        ReferenceSignal("x", (Hold(5, -61),))
    with pytest.raises(ValueError, match="outside"):
        step(75, 10)


def test_out_of_range_reference_is_refused_before_anything_is_sent(bench, cal):
    bad = Program((Phase("x", 5.0, ReferenceSignal.__new__(ReferenceSignal)),))
    object.__setattr__(bad.phases[0].signal, "name", "x")
    object.__setattr__(bad.phases[0].signal, "segments", (Hold(5, 70),))     # bypassing the constructor
    object.__setattr__(bad.phases[0].signal, "start_deg", 0.0)
    with pytest.raises(ValueError, match="70° is outside"):
        run_closed_loop(bench.board, cal, bad, PAPER_GAINS["prismatic"])
    assert bench.rx == b""                                                  # not one byte


# ---- closed loop on the bench


@pytest.mark.parametrize("target", [30.0, -30.0])
def test_step_is_the_pid_at_10_hz_one_coil_at_a_time(bench, cal, target):
    start = bench.scale.true_deg()
    trace = run_closed_loop(bench.board, cal, step(target, 6.0), GAINS)
    t = trace.array("t_s")
    assert t[0] == 0 and np.diff(t) == pytest.approx(np.full(t.size - 1, 0.1))   # the board's cadence
    assert t[-1] == pytest.approx(6.0)
    assert trace.angle_deg == pytest.approx(list(cal.angle_deg(trace.array("v1"), trace.array("v2"))))
    assert trace.u == pytest.approx(replay_pid(trace, GAINS), nan_ok=True)               # the PID of sect. 4.8 …
    a, b = trace.array("pwm_a"), trace.array("pwm_b")
    assert [split_command(u) for u in trace.u] == list(zip(trace.pwm_a, trace.pwm_b))   # … on the coils
    assert not np.any((a > 0) & (b > 0))
    first = next(i for i in range(len(trace)) if a[i] or b[i])
    assert (a[first] > 0) == (target > start)          # first the coil that pulls towards the target
    assert never_both(bench.pwm)                       # on the board too
    assert max(v for _, _, v in bench.pwm) > 0
    assert bench.pin_value(5) == bench.pin_value(6) == 0                    # off when the run ends


def test_pwm_cap_holds_in_closed_loop(bench, cal):
    trace = run_closed_loop(bench.board, cal, step(40.0, 3.0), GAINS, max_pwm=10)
    assert max(trace.pwm_a) == 10 and max(trace.pwm_b) <= 10
    assert max(abs(u) for u in trace.u) == 10
    assert max(v for _, _, v in bench.pwm) == 10                            # the board never saw more


def test_off_phases_switch_the_coils_off_and_reset_the_pid(bench, cal):
    prog = Program((Phase("a", 2.0, step(20, 2.0)), Phase("off", 1.0, None), Phase("b", 2.0, step(-20, 2.0))))
    trace = run_closed_loop(bench.board, cal, prog, GAINS)
    phases = trace.phase_indices()
    assert [n for n, _, _ in phases] == ["a", "off", "b"]
    _, off0, off1 = phases[1]
    assert all(trace.pwm_a[i] == 0 and trace.pwm_b[i] == 0 for i in range(off0, off1))
    assert all(math.isnan(trace.reference_deg[i]) and math.isnan(trace.u[i]) for i in range(off0, off1))
    for _, i, _ in (phases[0], phases[2]):             # a fresh PID: no integral, no derivative kick
        e = trace.reference_deg[i] - trace.angle_deg[i]
        assert trace.u[i] == pytest.approx(max(-SAFE_MAX_PWM, min(SAFE_MAX_PWM, GAINS.kp * e)))
    assert never_both(bench.pwm) and bench.pin_value(5) == bench.pin_value(6) == 0


def after_config_write(bench, t_ns: int, action, delay_ns: int = 5 * MS) -> list[int]:
    """Run `action` `delay_ns` after the first ADS1115 config write at or after `t_ns` (a MUX
    switch of the stream); returns [the instant], once it has happened."""
    done: list[int] = []

    def hook(rec: dict) -> None:
        if (not done and rec["addr"] == ADC and rec["rw"] == "w" and len(rec["data"]) == 3
                and rec["data"][0] == 1 and rec["t_ns"] >= t_ns):
            done.append(rec["t_ns"] + delay_ns)
            bench.sim.call_at(done[0], action)
    bench.on_i2c.append(hook)
    return done


@pytest.mark.parametrize("fault", ["chip reset", "board hung", "board rebooted"])
def test_sensor_fault_switches_the_coils_off_and_says_so(cal, fault):
    b = open_bench()
    try:
        t_fault = b.sim.now + 3 * S
        frozen: dict[int, int] = {}
        if fault == "chip reset":          # a general-call reset, by the board's own TWI, mid-interval
            when = after_config_write(b, t_fault, lambda: b.rig.usb.host_write(
                I2CRequest(0x00, I2C_WRITE, (0x06,)).encode()))
        elif fault == "board hung":
            def hang():
                stall(b)
                frozen.update({p: b.pin_value(p) for p in (5, 6)})
            b.sim.call_at(t_fault, hang)
        else:
            b.sim.call_at(t_fault, b.rig.uno.reset)                         # brown-out, reset button
        with pytest.raises(ControlStopped) as e:
            run_closed_loop(b.board, cal, step(30.0, 10.0), GAINS)
        msg = str(e.value)
        assert "\n" not in msg and msg.endswith(", control stopped")
        assert max(v for _, _, v in b.pwm) > 0                                # it was driving before
        if fault == "chip reset":
            assert msg.startswith("ADS1115 at I2C address 72 (0x48): config reads 0x8583, ")
            assert msg.endswith("was written (the chip was reset and stopped converting): "
                                "both SMA drivers set to 0, control stopped")
            # the reset chip's 0x0000 never reached the coils: after it only 0s were written
            assert all(v == 0 for t, _, v in b.pwm if t > when[0])
            assert b.pin_value(5) == b.pin_value(6) == 0
        else:
            assert msg == ("ADS1115 at I2C address 72 (0x48): no conversion report within 1 s: "
                           "could not reach the SMA drivers to switch them off, control stopped")
            if fault == "board hung":      # it is still driving what it drove when it hung: hence the words
                assert {p: b.pin_value(p) for p in (5, 6)} == frozen
            else:                          # the reset released the pins
                assert b.pin_value(5) == b.pin_value(6) == 0
    finally:
        b.close()


def test_missing_adc_is_refused_before_driving(cal):
    b = open_bench("ads1115.address=73")
    try:
        with pytest.raises(ControlStopped, match=r"^no ADS1115 ACKs at I2C address 72 \(0x48\): both SMA "
                                                 r"drivers set to 0, control stopped$"):
            run_closed_loop(b.board, cal, step(30, 5), GAINS)
        assert b.pwm and all(v == 0 for _, _, v in b.pwm)                   # only switched off
        assert b.link.energy_j == 0
    finally:
        b.close()


def test_ramp_reference_is_followed_frame_by_frame(bench, cal):
    sig = ramp(30.0, 3.0, 4.0)
    trace = run_closed_loop(bench.board, cal, sig, GAINS)
    ref = trace.array("reference_deg")
    assert ref[0] == 0 and ref[-1] == 30 and np.all(np.diff(ref) >= -1e-9)
    assert list(ref) == pytest.approx([sig(t) for t in trace.t_s])
    assert trace.u == pytest.approx(replay_pid(trace, GAINS), nan_ok=True)
    assert never_both(bench.pwm)


# ---- open loop


def test_open_loop_step_and_ramp(bench, cal):
    tr = run_open_loop(bench.board, "a", 10, 3.0, calibration=cal)
    assert set(tr.pwm_a) == {10} and set(tr.pwm_b) == {0}
    assert tr.t_s == pytest.approx([0.1 * k for k in range(31)])
    assert tr.angle_deg == pytest.approx(list(cal.angle_deg(tr.array("v1"), tr.array("v2"))))
    assert math.isfinite(open_loop_report(tr.t_s, tr.angle_deg).final_angle_deg)
    assert [(pin, v) for _, pin, v in bench.pwm if v] == [(5, 10)]          # set once, held
    assert bench.pin_value(5) == bench.pin_value(6) == 0
    bench.clear()
    tr = run_open_loop(bench.board, "b", 30, 3.0, ramp=True)
    assert tr.pwm_b[0] == 0 and tr.pwm_b[-1] == 30 and np.all(np.diff(tr.pwm_b) >= 0)
    assert set(tr.pwm_a) == {0}
    assert np.isnan(tr.array("angle_deg")).all()                              # no calibration: no angles
    on_b = [v for _, pin, v in bench.pwm if pin == 6]
    assert on_b[:-1] == sorted(on_b[:-1]) and max(on_b) == 30 and on_b[-1] == 0
    assert all(v == 0 for _, pin, v in bench.pwm if pin == 5)
    with pytest.raises(ValueError, match="unknown coil"):
        run_open_loop(bench.board, "c", 30, 5)
    with pytest.raises(ValueError, match="above the cap"):
        run_open_loop(bench.board, "a", 100, 5, max_pwm=50)


def test_step_report_mirrors_negative_steps():
    t = np.arange(0, 10, 0.1)
    y = -30 * (1 - np.exp(-t)) - 3 * np.exp(-t) * np.sin(3 * t)
    rep = step_report(t, y, -30)
    rep_pos = step_report(t, -y, 30)
    assert rep.settling_time_s == rep_pos.settling_time_s
    assert rep.overshoot_pct == pytest.approx(rep_pos.overshoot_pct)
    assert rep.steady_state_error_deg == pytest.approx(-rep_pos.steady_state_error_deg)
