"""The SMA current driver of seed Fig. 4.6(c), its PWM input and the shared bench supply."""

import math

import pytest

from bus.clock import MS, S
from firmware_sim.arduino.pins import FAST_PWM_PINS, OUTPUT, PWM_FREQUENCY_HZ, PinState, average_output_v
from firmware_sim.sma_driver import BenchSupply, SmaDriver
from firmware_sim.strain_conditioner import StrainConditioner

import numpy as np


def pwm(duty, pin=5):
    s = PinState(mode=OUTPUT)
    if duty == 255:
        s.level = 1
    elif duty:
        s.duty = duty
        s._freq = PWM_FREQUENCY_HZ[pin]       # what analogWrite sets on the board's pin
    return s


def exact_rms_a(pin: int, duty: int, coil_ohm: float, points: int = 20000) -> tuple[float, float]:
    """(RMS, mean) of the current of the exact periodic steady state: the 30 Hz RC filter driven by
    the pin's 0 / 5 V square wave (the high share of the period as the timer makes it), the current
    the shunt voltage over 1 ohm capped at 700 mA and by the 6 V supply through coil and shunt."""
    period = 1.0 / PWM_FREQUENCY_HZ[pin]
    d = (duty + 1) / 256 if pin in FAST_PWM_PINS else duty / 255
    tau = 1.0 / (2 * math.pi * 30.0)
    high, low = d * period, (1 - d) * period
    v_lo = 0.0
    for _ in range(400):                                  # the period map to its fixed point
        v_lo = (5.0 + (v_lo - 5.0) * math.exp(-high / tau)) * math.exp(-low / tau)
    s = (np.arange(points) + 0.5) / points
    rising = 5.0 + (v_lo - 5.0) * np.exp(-s * high / tau)
    falling = (5.0 + (v_lo - 5.0) * math.exp(-high / tau)) * np.exp(-s * low / tau)
    cap = min(0.700, (6.0 - 0.4) / (coil_ohm + 1.0))
    heat = d * np.mean(np.minimum(rising, cap) ** 2) + (1 - d) * np.mean(np.minimum(falling, cap) ** 2)
    return math.sqrt(heat), d * np.mean(np.minimum(rising, cap)) + (1 - d) * np.mean(np.minimum(falling, cap))


def test_timer0_pins_run_fast_pwm_and_the_others_phase_correct():
    assert average_output_v(5, pwm(30)) == pytest.approx(5.0 * 31 / 256)
    assert average_output_v(9, pwm(30)) == pytest.approx(5.0 * 30 / 255)
    assert average_output_v(5, pwm(255)) == 5.0 and average_output_v(5, pwm(0)) == 0.0
    assert average_output_v(5, PinState()) == 0.0          # an input drives nothing


def test_filter_is_first_order_at_30_hz():
    d = SmaDriver("a", 5)
    d.set_input_v(0, 1.0)
    tau = 1.0 / (2 * math.pi * 30.0)
    for t_s in (0.001, tau, 3 * tau):
        assert d.filter_v(int(t_s * S)) == pytest.approx(1.0 - math.exp(-t_s / tau), rel=1e-6)
    # a change part-way continues from where the filter was
    v_mid = d.filter_v(2 * MS)
    d.set_input_v(2 * MS, 0.0)
    assert d.filter_v(2 * MS) == pytest.approx(v_mid)
    assert d.filter_v(2 * MS + int(tau * S)) == pytest.approx(v_mid * math.exp(-1.0))


def test_current_follows_the_set_point_and_saturates_at_the_mosfet():
    d = SmaDriver("a", 5)
    d.set_input_v(0, average_output_v(5, pwm(30)))
    late = 1 * S
    assert d.demand_a(late, 6.0) == pytest.approx(5.0 * 31 / 256 / 1.0, rel=1e-6)   # ≈ 0.6 A (Fig. 4.8)
    d.set_input_v(late, average_output_v(5, pwm(200)))
    assert d.demand_a(2 * S, 6.0) == pytest.approx(0.700)
    # a coil too resistive for the 6 V supply gets what Ohm's law leaves
    assert d.demand_a(2 * S, 20.0) == pytest.approx((6.0 - 0.4) / 21.0)


@pytest.mark.parametrize("pin", [5, 9])
def test_the_coil_is_heated_by_the_rms_of_the_filtered_pwm_ripple(pin):
    """The filter leaves a sawtooth at the pin's PWM frequency (0.10 V peak to peak at PWM 30 on a
    976.6 Hz pin, 0.20 V on a 490.2 Hz one); the driver's current is its RMS (the coil feels I^2 R),
    with the MOSFET's cap clipping the peaks."""
    for duty in (1, 10, 30, 32, 33, 34, 35, 36, 40, 100, 254):
        d = SmaDriver("a", pin)
        d.set_input_v(0, average_output_v(pin, pwm(duty, pin)), pwm(duty, pin).pwm_hz)
        rms, _ = exact_rms_a(pin, duty, 2.0)
        assert d.demand_a(1 * S, 2.0) == pytest.approx(rms, rel=2e-4), duty
    # the ripple is there: more heat than the mean current alone ...
    d = SmaDriver("a", pin)
    d.set_input_v(0, average_output_v(pin, pwm(30, pin)), pwm(30, pin).pwm_hz)
    _, mean = exact_rms_a(pin, 30, 2.0)
    assert mean == pytest.approx(average_output_v(pin, pwm(30, pin)), rel=1e-6)
    assert d.demand_a(1 * S, 2.0) ** 2 > 1.002 * mean ** 2
    # ... and near the cap less: its peaks are clipped at 700 mA while its troughs are not
    d.set_input_v(1 * S, average_output_v(pin, pwm(35, pin)), pwm(35, pin).pwm_hz)
    assert d.demand_a(2 * S, 2.0) < 0.995 * min(0.700, average_output_v(pin, pwm(35, pin)))
    # a steady level has none
    d.set_input_v(2 * S, 5.0, None)
    assert d.demand_a(3 * S, 2.0) == 0.700


def test_the_supply_shares_its_1_a_limit_in_proportion():
    s = BenchSupply()
    assert s.share(0.3, 0.4) == (0.3, 0.4)
    a, b = s.share(0.7, 0.7)
    assert a + b == pytest.approx(1.0) and a == pytest.approx(b)


def test_conditioner_is_reference_plus_gain_times_drop_with_board_spread():
    boards = [StrainConditioner(f"g{i}", np.random.default_rng(i)) for i in range(20)]
    outs = [b.output_v(1.5) for b in boards]
    nominal = 2.5 + 5.0 * 0.1 * 1.5
    assert all(abs(v - nominal) < 0.03 for v in outs)         # within the stated tolerances
    assert len(set(round(v, 6) for v in outs)) == 20           # and each board its own
    b = boards[0]
    assert b.output_v(1.6) - b.output_v(1.5) == pytest.approx(b.gain * b.current_a * 0.1)
    assert b.output_v(1e3) == 4.95 and b.output_v(-1e3) == 0.05   # the amplifier's swing
    again = StrainConditioner("g0", np.random.default_rng(0))
    assert again.output_v(1.5) == b.output_v(1.5)
