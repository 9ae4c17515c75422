"""The ADS1115 model, rule by rule (SBAS444 and ../shared/specs/devices.md), driven through a real I2C bus
and the real simulator at advancing virtual times, as a master would drive the part."""

import logging
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from bus.clock import MS, S, US, Simulator
from bus.i2c import I2CBus
from firmware_sim.ads1115 import (ADS1115, ADDRESSES, CONFIG_FIELDS, DATA_RATES_SPS, FIELD, MUX_INPUTS,
                                  NOISE_TABLE_UV, PGA_FSR_V, POWER_UP_NS, RDY_PULSE_NS, REG, REGISTERS,
                                  noise_sigma_v)

CONV, CFG, LO, HI = 0, 1, 2, 3
AIN = (1.0, 0.25, 0.5, 0.125)


def cfg(os=0, mux=0b100, pga=0b010, mode=1, dr=0b100, cmode=0, pol=0, lat=0, que=0b11):
    return (os << 15 | mux << 12 | pga << 9 | mode << 8 | dr << 5 | cmode << 4 | pol << 3 | lat << 2 | que)


class Bench:
    """Simulator, bus and one ADS1115 whose inputs are `inputs` (a list, mutable) or `source(t)`."""

    def __init__(self, inputs=AIN, source=None, seed=1, noise_scale=0.0, **kw):
        self.sim = Simulator()
        self.bus = I2CBus(lambda: self.sim.now)
        self.inputs = list(inputs)
        self.calls = []
        self.source = source or (lambda t: tuple(self.inputs))
        self.chip = ADS1115(self.sim, self._src, np.random.default_rng(seed), noise_scale=noise_scale, **kw)
        self.bus.attach(self.chip)

    def _src(self, t):
        self.calls.append((t, self.sim.now))
        return self.source(t)

    def at(self, t):
        if t > self.sim.now:
            self.sim.run(until=t)
        assert self.sim.now == t

    def write(self, *data, addr=None):
        self.bus.start()
        ack, _ = self.bus.address(self.chip.address if addr is None else addr, read=False)
        acks = [self.bus.write(b)[0] for b in data]
        self.bus.stop()
        return ack, acks

    def write_reg(self, ptr, value):
        return self.write(ptr, value >> 8 & 0xFF, value & 0xFF)

    def read(self, n):
        self.bus.start()
        ack, _ = self.bus.address(self.chip.address, read=True)
        assert ack
        out = [self.bus.read(ack=i < n - 1)[0] for i in range(n)]
        self.bus.stop()
        return out

    def read_reg(self, ptr):
        self.write(ptr)
        msb, lsb = self.read(2)
        return msb << 8 | lsb

    def code(self):
        v = self.read_reg(CONV)
        return v - 0x10000 if v & 0x8000 else v

    def os_bit(self):
        return self.read_reg(CFG) >> 15

    def period(self, dr=None):
        return self.chip.conversion_period_ns(dr)

    def single_shot(self, t, **kw):
        """Start a single-shot conversion at `t`; returns its end time."""
        self.at(t)
        self.write_reg(CFG, cfg(os=1, mode=1, **kw))
        return t + POWER_UP_NS + self.period(kw.get("dr", 0b100))

    def convert(self, **kw):
        te = self.single_shot(max(self.sim.now, 1 * MS), **kw)
        self.at(te)
        return self.code()


def ideal(v, pga=0b010):
    return max(-32768, min(32767, math.floor(v / (PGA_FSR_V[pga] / 32768) + 0.5)))


# --- register map and bus protocol -------------------------------------------------------------------

def test_register_map_is_data_with_the_datasheet_resets():
    assert [(r.name, r.pointer, r.width, r.reset) for r in REGISTERS] == [
        ("Conversion", 0, 16, 0x0000), ("Config", 1, 16, 0x8583), ("Lo_thresh", 2, 16, 0x8000),
        ("Hi_thresh", 3, 16, 0x7FFF)]
    assert REG["Conversion"].access == "r" and REG["Config"].access == "rw"
    # the fields tile the 16 bits and their resets compose the register's reset
    masks = [f.mask for f in CONFIG_FIELDS]
    assert sum(masks) == 0xFFFF and all(a & b == 0 for i, a in enumerate(masks) for b in masks[i + 1:])
    assert sum(f.reset << f.lsb for f in CONFIG_FIELDS) == REG["Config"].reset
    assert [f.name for f in CONFIG_FIELDS] == ["OS", "MUX", "PGA", "MODE", "DR", "COMP_MODE", "COMP_POL",
                                               "COMP_LAT", "COMP_QUE"]
    b = Bench()
    assert [b.read_reg(p) for p in (CONV, CFG, LO, HI)] == [0x0000, 0x8583, 0x8000, 0x7FFF]


@pytest.mark.parametrize("pin, addr", [("GND", 0x48), ("VDD", 0x49), ("SDA", 0x4A), ("SCL", 0x4B)])
def test_address_by_addr_pin(pin, addr):
    b = Bench(addr_pin=pin)
    assert b.chip.address == addr == ADDRESSES[pin]
    assert b.write(CFG, addr=addr)[0]
    others = set(ADDRESSES.values()) - {addr}
    assert not any(b.write(CFG, addr=a)[0] for a in others)


def test_explicit_address_and_bad_pin():
    assert Bench(address=0x33).chip.address == 0x33
    with pytest.raises(ValueError):
        Bench(addr_pin="NC")


def test_pointer_persists_and_reads_are_msb_first():
    b = Bench()
    ack, acks = b.write_reg(HI, 0x1234)
    assert ack and acks == [True, True, True]
    b.write(HI)
    assert b.read(2) == [0x12, 0x34]
    assert b.read(2) == [0x12, 0x34]          # no new pointer write: same register again
    b.write_reg(LO, 0xFEDC)                   # a write sets the pointer too
    assert b.read(2) == [0xFE, 0xDC]


def test_reads_past_two_bytes_repeat_the_register():
    b = Bench()
    b.write_reg(HI, 0x2468)
    b.write(HI)
    assert b.read(5) == [0x24, 0x68, 0x24, 0x68, 0x24]
    assert b.read(1) == [0x24]


def test_pointer_with_reserved_bits_is_acked_and_ignored(caplog):
    b = Bench()
    b.write(LO)
    with caplog.at_level(logging.WARNING):
        ack, acks = b.write(0x81, 0x12, 0x34)     # reserved bit 7 set: would be Config otherwise
    assert ack and acks == [True, True, True]
    assert "reserved" in caplog.text
    assert b.read(2) == [0x80, 0x00]              # pointer still Lo_thresh
    assert b.read_reg(CFG) == 0x8583              # nothing written


def test_conversion_register_read_only_and_partial_or_long_writes(caplog):
    b = Bench()
    with caplog.at_level(logging.WARNING):
        assert b.write_reg(CONV, 0x1234)[1] == [True, True, True]
        assert b.read_reg(CONV) == 0
        assert "read-only" in caplog.text
        b.write(HI, 0x11)                          # MSB only: nothing stored
        assert b.read_reg(HI) == 0x7FFF
        assert "ended after its MSB" in caplog.text
        assert b.write(HI, 0x01, 0x02, 0x03, 0x04)[1] == [True] * 5
        assert b.read_reg(HI) == 0x0102            # extra bytes discarded
        assert "after a register's two data bytes" in caplog.text


def test_general_call_reset_restores_registers_and_powers_down():
    b = Bench()
    b.at(1 * MS)
    b.write_reg(LO, 0x0100)
    b.write_reg(HI, 0x0200)
    b.write_reg(CFG, cfg(mode=0, dr=7, mux=0b101, que=0))
    b.at(10 * MS)
    assert b.code() == ideal(0.25)
    b.write(HI)                                    # leave the pointer elsewhere
    b.bus.start()
    assert b.bus.address(0x00, read=False)[0]     # the ADS1115 ACKs the general call
    assert b.bus.write(0x06)[0]
    b.bus.stop()
    assert b.read(2) == [0x00, 0x00]              # pointer back to Conversion, which is 0x0000
    assert [b.read_reg(p) for p in (CONV, CFG, LO, HI)] == [0x0000, 0x8583, 0x8000, 0x7FFF]
    b.at(50 * MS)                                  # powered down: no conversions any more
    assert b.read_reg(CONV) == 0 and b.os_bit() == 1
    assert b.chip.alert_level(b.sim.now) is True


def test_other_general_call_commands_are_ignored(caplog):
    b = Bench()
    b.write_reg(HI, 0x0200)
    b.bus.start()
    assert b.bus.address(0x00, read=False)[0]
    with caplog.at_level(logging.WARNING):
        b.bus.write(0x04)                         # "write programmable part of address": not supported
    b.bus.stop()
    assert b.read_reg(HI) == 0x0200
    assert "general-call command 0x04 is not one the ADS1115 acts on; ignored" in caplog.text


def test_reset_byte_to_the_own_address_is_an_invalid_pointer_not_a_reset(caplog):
    b = Bench()
    b.write_reg(HI, 0x0200)
    with caplog.at_level(logging.WARNING):
        assert b.write(0x06, 0x12, 0x34)[1] == [True] * 3   # ACKed, as every byte written
    assert "reserved bits" in caplog.text
    assert b.read_reg(HI) == 0x0200                          # no reset


def test_general_call_second_byte_is_never_a_register_write():
    b = Bench()
    b.write_reg(HI, 0x0200)
    b.bus.start()
    assert b.bus.address(0x00, read=False)[0]
    for byte in (0x03, 0x12, 0x34):                          # would be "Hi_thresh := 0x1234"
        b.bus.write(byte)
    b.bus.stop()
    assert b.read_reg(HI) == 0x0200


def test_unmodelled_smbus_alert_response_is_named(caplog):
    b = Bench()
    with caplog.at_level(logging.WARNING):
        b.chip.smbus_alert_response()
    assert "SMBus alert response" in caplog.text and "not modelled" in caplog.text


# --- MUX, PGA, codes -------------------------------------------------------------------------------

@pytest.mark.parametrize("mux", range(8))
def test_mux_selects_the_input_pair(mux):
    b = Bench()
    p, n = MUX_INPUTS[mux]
    v = AIN[p] - (AIN[n] if n is not None else 0.0)
    assert b.convert(mux=mux) == ideal(v)
    expected = {0: 0.75, 1: 0.875, 2: 0.125, 3: 0.375, 4: 1.0, 5: 0.25, 6: 0.5, 7: 0.125}[mux]
    assert b.code() == round(expected / 62.5e-6)


@pytest.mark.parametrize("pga", range(8))
def test_pga_full_scale_and_lsb(pga):
    fsr = (6.144, 4.096, 2.048, 1.024, 0.512, 0.256, 0.256, 0.256)[pga]
    b = Bench(inputs=(0.2, 0, 0, 0))
    assert b.convert(pga=pga) == math.floor(0.2 / (fsr / 32768) + 0.5)
    # full scale clips at 0x7FFF / 0x8000 (differential, both inputs within the rails)
    b.inputs = [fsr + 0.05, 0.0, 0, 0] if fsr < 5 else [5.3, 0.0, 0, 0]
    top = b.convert(pga=pga, mux=0b000)
    assert top == (32767 if fsr < 5 else ideal(5.3, pga))
    b.inputs = [0.0, fsr + 0.05, 0, 0] if fsr < 5 else [0.0, 5.3, 0, 0]
    assert b.convert(pga=pga, mux=0b000) == (-32768 if fsr < 5 else ideal(-5.3, pga))


def test_codes_clip_exactly_at_full_scale():
    b = Bench()
    lsb = 2.048 / 32768
    for v, code in [(32766 * lsb, 32766), (32767 * lsb, 32767), (32767.6 * lsb, 32767), (3.0, 32767),
                    (-32768 * lsb, -32768), (-32769 * lsb, -32768), (-lsb, -1), (lsb, 1), (0.0, 0)]:
        b.inputs = [v + 2.5, 2.5, 0, 0]           # AIN0 - AIN1 = v, both pins inside the rails
        assert b.convert(mux=0b000) == code, v
    assert b.read_reg(CONV) == 0x0000
    b.inputs = [3.0, 0.5, 0, 0]
    b.convert(mux=0b000)
    assert b.read_reg(CONV) == 0x7FFF
    b.inputs = [0.5, 3.0, 0, 0]
    b.convert(mux=0b000)
    assert b.read_reg(CONV) == 0x8000


def test_inputs_are_limited_to_the_rails_whatever_the_pga():
    b = Bench(inputs=(7.0, 0, 0, 0))
    assert b.convert(pga=0b000) == ideal(5.3, 0b000)        # VDD + 0.3 V, not 7 V, not full scale
    b.inputs = [-1.0, 0, 0, 0]
    assert b.convert(pga=0b000) == ideal(-0.3, 0b000)       # GND - 0.3 V
    assert b.convert(pga=0b101) == -32768                    # -0.3 V is beyond +-0.256 V
    b.inputs = [7.0, -1.0, 0, 0]
    assert b.convert(pga=0b000, mux=0b000) == ideal(5.6, 0b000)
    low = Bench(inputs=(7.0, 0, 0, 0), vdd_v=3.3)
    assert low.convert(pga=0b000) == ideal(3.6, 0b000)


# --- timing ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("dr", range(8))
def test_single_shot_os_reads_zero_for_exactly_one_conversion_period(dr):
    b = Bench(seed=10 + dr)
    T = b.period(dr)
    nominal = S / DATA_RATES_SPS[dr]
    assert T == round(nominal / (1 + b.chip.rate_error))
    assert abs(nominal / T - 1) <= 0.10 + 1e-9    # the rate within +-10 % (a period of 0.909-1.111 x 1/DR)
    t = 3 * MS
    assert b.os_bit() == 1
    te = b.single_shot(t, dr=dr)
    assert te == t + POWER_UP_NS + T
    assert b.os_bit() == 0                         # converting (power-up included) from the write on
    b.at(te - 1)
    assert b.os_bit() == 0 and b.read_reg(CONV) == 0
    b.at(te)
    assert b.os_bit() == 1 and b.code() == ideal(1.0)


def test_rate_error_is_one_uniform_draw_per_part():
    errs = [ADS1115(Simulator(), lambda t: (0, 0, 0, 0), np.random.default_rng(s)).rate_error
            for s in range(300)]
    assert all(-0.10 <= e <= 0.10 for e in errs)
    assert min(errs) < -0.08 and max(errs) > 0.08 and len(set(errs)) == 300
    for s in (int(np.argmin(errs)), int(np.argmax(errs))):      # the extreme parts, at 860 SPS
        chip = ADS1115(Simulator(), lambda t: (0, 0, 0, 0), np.random.default_rng(s))
        rate = S / chip.conversion_period_ns(0b111)
        assert rate == pytest.approx(860 * (1 + errs[s]), rel=1e-6) and 0.90 * 860 <= rate <= 1.10 * 860
    again = ADS1115(Simulator(), lambda t: (0, 0, 0, 0), np.random.default_rng(17)).rate_error
    assert again == errs[17]


def ramp(t):
    return (0.2 + 10.0 * t / S, 0, 0, 0)          # 10 V/s on AIN0


@pytest.mark.parametrize("dr", range(8))
def test_continuous_results_change_at_the_conversion_period(dr):
    b = Bench(source=ramp, seed=30 + dr)
    T = b.period(dr)
    tw = 1 * MS
    b.at(tw)
    b.write_reg(CFG, cfg(mode=0, dr=dr, pga=0b000))
    t0 = tw + POWER_UP_NS
    for k in range(4):
        te = t0 + (k + 1) * T
        b.at(te - 1)
        before = b.code()
        b.at(te)
        mid = t0 + k * T + T // 2
        assert b.code() == ideal(ramp(mid)[0], 0b000) != before
        assert b.os_bit() == 0                     # continuous: always converting


def test_single_shot_semantics():
    b = Bench(source=ramp)
    T = b.period()
    b.at(1 * MS)
    b.write_reg(CFG, cfg(os=0, mode=1))           # OS = 0: no conversion
    b.at(20 * MS)
    assert b.os_bit() == 1 and b.read_reg(CONV) == 0
    t = 20 * MS
    te = b.single_shot(t)
    b.at(t + 2 * MS)
    b.write_reg(CFG, cfg(os=1, mode=1))           # OS = 1 while converting: no effect
    b.at(te - 1)
    assert b.os_bit() == 0
    b.at(te)
    mid = t + POWER_UP_NS + T // 2                 # the input at the conversion's midpoint
    assert b.os_bit() == 1 and b.code() == ideal(ramp(mid)[0])
    b.at(te + 50 * MS)                             # powered down: the result stays
    assert b.code() == ideal(ramp(mid)[0]) and b.os_bit() == 1


def test_continuous_config_write_finishes_the_running_conversion_with_old_settings():
    b = Bench(inputs=(1.0, 0.5, 0, 0))
    T4 = b.period(4)
    T7 = b.period(7)
    tw = 1 * MS
    b.at(tw)
    b.write_reg(CFG, cfg(mode=0, dr=4, mux=0b100))
    t0 = tw + POWER_UP_NS
    b.at(t0 + 2 * T4 + T4 // 2)                   # in the middle of conversion 2
    b.write_reg(CFG, cfg(mode=0, dr=7, mux=0b101))
    b.at(t0 + 3 * T4 - 1)
    assert b.code() == ideal(1.0)
    b.at(t0 + 3 * T4)                              # conversion 2 ends: AIN0, old settings
    assert b.code() == ideal(1.0)
    b.at(t0 + 3 * T4 + T7 - 1)
    assert b.code() == ideal(1.0)
    b.at(t0 + 3 * T4 + T7)                         # the first new conversion, at the new rate
    assert b.code() == ideal(0.5)
    b.inputs = [1.0, 0.25, 0, 0]
    b.at(t0 + 3 * T4 + 3 * T7)
    assert b.code() == ideal(0.25)


def test_continuous_to_single_shot_finishes_then_powers_down():
    b = Bench(source=ramp)
    T = b.period(4)
    tw = 1 * MS
    b.at(tw)
    b.write_reg(CFG, cfg(mode=0))
    t0 = tw + POWER_UP_NS
    b.at(t0 + T + T // 3)
    b.write_reg(CFG, cfg(mode=1, os=1))           # not in power-down: OS = 1 has no effect
    b.at(t0 + 2 * T - 1)
    assert b.os_bit() == 0
    b.at(t0 + 2 * T)
    last = b.code()
    assert last == ideal(ramp(t0 + T + T // 2)[0]) and b.os_bit() == 1
    b.at(t0 + 10 * T)
    assert b.code() == last and b.os_bit() == 1


# --- comparator ------------------------------------------------------------------------------------

V_LOW, V_MID, V_HIGH = 0.25, 0.75, 1.25           # Lo = 0.5 V (8000), Hi = 1.0 V (16000)


class ComparatorBench(Bench):
    """Continuous 860 SPS conversions of AIN0 whose k-th conversion sees seq[k] volts."""

    def __init__(self, seq, listen=False, seed=1, noise_scale=0.0, lo=8000, hi=16000, **fields):
        super().__init__(source=self._step, seed=seed, noise_scale=noise_scale)
        self.seq = list(seq)
        self.T = self.period(7)
        self.events = []
        if listen:
            self.chip.on_alert = lambda level, t: self.events.append((level, t, self.sim.now))
        self.at(1 * MS)
        self.write_reg(LO, lo & 0xFFFF)
        self.write_reg(HI, hi & 0xFFFF)
        self.tw = 2 * MS
        self.at(self.tw)
        self.t0 = self.tw + POWER_UP_NS
        self.write_reg(CFG, cfg(mode=0, dr=7, **fields))

    def _step(self, t):
        k = (t - self.t0) // self.T
        return (self.seq[min(k, len(self.seq) - 1)], 0, 0, 0)

    def end(self, k):
        return self.t0 + (k + 1) * self.T

    def levels(self):
        out = []
        for k in range(len(self.seq)):
            self.at(self.end(k))
            out.append(self.chip.alert_level(self.sim.now))
        return out


def test_comparator_traditional_hysteresis():
    seq = [V_LOW, V_HIGH, V_MID, V_LOW, V_MID, V_HIGH, V_MID]
    asserted = [False, True, True, False, False, True, True]
    b = ComparatorBench(seq, que=0b00)
    assert b.chip.alert_level(b.sim.now) is True          # active low, nothing asserted yet
    assert b.levels() == [not a for a in asserted]


def test_comparator_window():
    seq = [V_MID, V_HIGH, V_MID, V_LOW, V_MID, V_LOW]
    asserted = [False, True, False, True, False, True]
    assert ComparatorBench(seq, que=0b00, cmode=1).levels() == [not a for a in asserted]


def test_comparator_threshold_edges_are_strict():
    # exactly at Hi does not exceed it; exactly at Lo is not below it
    lsb = 2.048 / 32768
    seq = [16000 * lsb, 16001 * lsb, 8000 * lsb, 7999 * lsb]
    assert ComparatorBench(seq, que=0b00).levels() == [True, False, False, True]


def test_comparator_polarity_active_high():
    seq = [V_LOW, V_HIGH, V_MID, V_LOW]
    assert ComparatorBench(seq, que=0b00, pol=1).levels() == [False, True, True, False]


def test_comparator_latching_holds_until_a_conversion_read():
    seq = [V_MID, V_HIGH, V_MID, V_MID, V_MID, V_HIGH, V_HIGH, V_HIGH, V_MID]
    b = ComparatorBench(seq, que=0b00, lat=1, cmode=1)
    got = []
    for k in range(len(seq)):
        b.at(b.end(k))
        got.append(b.chip.alert_level(b.sim.now))
        if k == 3:
            b.write(HI)
            b.read(2)                                      # reading another register does not clear
            assert b.chip.alert_level(b.sim.now) is False
            b.code()                                       # a Conversion read does
            assert b.chip.alert_level(b.sim.now) is True
        if k == 5:
            b.code()                                       # cleared, but still beyond: reasserts
            assert b.chip.alert_level(b.sim.now) is True
    assert got == [True, False, False, False, True, False, False, False, False]


def test_comparator_traditional_latching_ignores_lo():
    seq = [V_HIGH, V_LOW, V_LOW]
    assert ComparatorBench(seq, que=0b00, lat=1).levels() == [False, False, False]


@pytest.mark.parametrize("que, n", [(0b00, 1), (0b01, 2), (0b10, 4)])
def test_comparator_queue_needs_consecutive_conversions(que, n):
    seq = [V_HIGH] * (n - 1) + [V_MID] + [V_HIGH] * n + [V_MID, V_LOW]
    asserted = [False] * (2 * n - 1) + [True, True, False]
    if n == 1:
        asserted = [False, True, True, False]              # seq = [MID, HIGH, MID, LOW]
    assert ComparatorBench(seq, que=que).levels() == [not a for a in asserted]


def test_comparator_disabled_pin_is_high_impedance():
    seq = [V_HIGH] * 6
    b = ComparatorBench(seq, que=0b11, pol=1)
    assert b.levels() == [True] * 6                        # Hi-Z reads as the pull-up, whatever COMP_POL
    b = ComparatorBench(seq, que=0b00)
    b.at(b.end(1))
    assert b.chip.alert_level(b.sim.now) is False
    b.write_reg(CFG, cfg(mode=0, dr=7, que=0b11))         # disabling releases the pin at once
    assert b.chip.alert_level(b.sim.now) is True


def test_ready_pin_pulses_8us_after_each_continuous_conversion():
    b = ComparatorBench([V_MID] * 8, listen=True, lo=0x0000, hi=0x8000, que=0b00)
    b.at(b.end(4) + 4 * US)
    assert b.chip.alert_level(b.sim.now) is False          # inside the 5th pulse (active low)
    b.at(b.end(4) + RDY_PULSE_NS)
    assert b.chip.alert_level(b.sim.now) is True
    expected = []
    for k in range(5):
        expected += [(False, b.end(k), b.end(k)), (True, b.end(k) + RDY_PULSE_NS, b.end(k) + RDY_PULSE_NS)]
    assert b.events == expected
    # the lazy answer agrees with the events, without a listener
    lazy = ComparatorBench([V_MID] * 8, lo=0x0000, hi=0x8000, que=0b00, pol=1)
    for k in range(3):
        for dt, level in [(-1, False), (0, True), (RDY_PULSE_NS - 1, True), (RDY_PULSE_NS, False)]:
            lazy.at(lazy.end(k) + dt)
            assert lazy.chip.alert_level(lazy.sim.now) is level


def test_ready_pin_in_single_shot_follows_the_os_bit():
    b = Bench()
    events = []
    b.chip.on_alert = lambda level, t: events.append((level, t, b.sim.now))
    b.write_reg(LO, 0x0000)
    b.write_reg(HI, 0x8000)
    b.write_reg(CFG, cfg(mode=1, que=0b00))                # RDY mode, idle: asserted (low)
    assert b.chip.alert_level(b.sim.now) is False
    t = 5 * MS
    te = b.single_shot(t, que=0b00)
    assert b.chip.alert_level(t) is True                   # converting: released
    b.at(te + 10 * MS)
    assert b.chip.alert_level(b.sim.now) is False          # asserted low at the end, and stays
    assert events == [(False, 0, 0), (True, t, t), (False, te, te)]


def test_listener_sees_comparator_transitions_at_conversion_ends():
    seq = [V_LOW, V_HIGH, V_MID, V_LOW, V_HIGH, V_HIGH]
    b = ComparatorBench(seq, listen=True, que=0b00)
    b.at(b.end(len(seq) - 1) + 1 * MS)
    assert b.events == [(False, b.end(1), b.end(1)), (True, b.end(3), b.end(3)),
                        (False, b.end(4), b.end(4))]


def level_from_events(events, t, initial=True):
    level = initial
    for lv, te, _ in events:
        if te > t:
            break
        level = lv
    return level


def test_listener_and_lazy_evaluation_agree():
    """The event-driven pin (listener set) and the lazy one (state brought up to date only when the bus
    or `alert_level` looks, skipping evaluations while latched) give the same pin and the same codes."""
    rng = np.random.default_rng(5)
    seq = list(rng.choice([V_LOW, V_MID, V_HIGH, 0.49, 1.01], size=120))
    kw = dict(que=0b01, lat=1, cmode=1, noise_scale=1.0, seed=9)
    reads = list(range(3, 120, 7))
    ev, dense, sparse = (ComparatorBench(seq, listen=True, **kw), ComparatorBench(seq, **kw),
                         ComparatorBench(seq, **kw))
    out = {id(b): [] for b in (ev, dense, sparse)}
    for k in range(120):
        te = ev.end(k)
        for b in (ev, dense):                              # look at every conversion end
            b.at(te)
            out[id(b)].append(b.chip.alert_level(te))
        if k in reads:                                     # the host reads now and then
            for b in (ev, dense, sparse):
                b.at(te + 100 * US)
                out[id(b)].append((b.chip.alert_level(b.sim.now), b.code()))
    assert out[id(ev)] == out[id(dense)]
    assert [x for x in out[id(ev)] if isinstance(x, tuple)] == out[id(sparse)]
    assert len(ev.events) > 4 and all(t == now for _, t, now in ev.events)
    ends = [x for x in out[id(ev)] if not isinstance(x, tuple)]
    assert ends == [level_from_events(ev.events, ev.end(k)) for k in range(120)]
    assert len(sparse.calls) < len(dense.calls)


def test_no_events_are_scheduled_without_a_listener():
    b = ComparatorBench([V_HIGH] * 4, que=0b00)
    assert b.sim.peek() is None                            # lazy: nothing on the heap
    b.chip.on_alert = lambda level, t: None
    assert b.sim.peek() == b.end(0)


def test_listener_schedules_nothing_while_the_pin_cannot_change():
    b = ComparatorBench([V_HIGH] * 50, listen=True, que=0b11)
    assert b.sim.peek() is None                            # high-impedance: no events
    b.at(b.end(10))
    assert b.chip.conversions == 0                         # lazy: nothing has looked yet
    assert b.chip.alert_level(b.sim.now) is True
    assert b.chip.conversions == 11 and b.events == []
    b = ComparatorBench([V_HIGH] * 50, listen=True, que=0b00, lat=1)
    b.at(b.end(0))
    assert b.events == [(False, b.end(0), b.end(0))]
    assert b.sim.peek() is None                            # latched: nothing until the latch clears
    b.at(b.end(5) + 10 * US)
    b.code()                                               # clears; the next conversion reasserts
    assert b.sim.peek() == b.end(6)
    b.at(b.end(6))
    assert b.events[-2:] == [(True, b.end(5) + 10 * US, b.end(5) + 10 * US), (False, b.end(6), b.end(6))]


# --- cost ------------------------------------------------------------------------------------------

def test_lazy_conversions_call_source_only_when_the_result_can_matter():
    b = ComparatorBench([V_MID], que=0b11)
    for i in range(1, 11):                                 # a host reading at 10 Hz for 1 s
        b.at(b.tw + i * 100 * MS)
        b.code()
    assert b.chip.conversions > 800
    assert len(b.calls) <= 10
    assert all(t <= now for t, now in b.calls)
    assert [t for t, _ in b.calls] == sorted(t for t, _ in b.calls)
    live = ComparatorBench([V_MID], que=0b00)              # a live comparator needs every conversion
    live.at(live.tw + 100 * MS)
    live.code()
    assert len(live.calls) == live.chip.conversions > 80


def test_latched_comparator_evaluates_only_the_queue_tail():
    b = ComparatorBench([V_HIGH], que=0b10, lat=1)
    b.at(b.tw + 10 * MS)
    b.code()                                               # asserted; the read clears the latch...
    b.at(b.tw + 20 * MS)
    b.code()
    calls = len(b.calls)
    b.at(b.tw + 120 * MS)                                  # ...which reasserts at once and holds
    assert b.chip.alert_level(b.sim.now) is False
    b.at(b.tw + 220 * MS)
    b.chip.alert_level(b.sim.now)
    assert len(b.calls) - calls <= 2 * (4 + 1)
    assert b.chip.conversions > 180


# --- noise -----------------------------------------------------------------------------------------

def noisy_codes(seed, n=60, dr=7, pga=0b101, v=0.1, every=1):
    b = Bench(inputs=(v, 0, 0, 0), seed=seed, noise_scale=1.0)
    T = b.period(dr)
    b.at(1 * MS)
    b.write_reg(CFG, cfg(mode=0, dr=dr, pga=pga))
    t0 = 1 * MS + POWER_UP_NS
    out = []
    for k in range(n):
        b.at(t0 + (k + 1) * T)
        if k % every == every - 1:
            out.append(b.code())
    return out


def test_noise_is_seeded():
    a, a2, c = noisy_codes(3), noisy_codes(3), noisy_codes(4)
    assert a == a2
    assert a != c
    assert len(set(a)) > 3                                 # 860 SPS at +-0.256 V: several codes


def test_noise_of_a_conversion_does_not_depend_on_when_the_host_looked():
    every = noisy_codes(8, n=40, every=1)
    sparse = noisy_codes(8, n=40, every=10)
    assert sparse == every[9::10]


def test_noise_magnitude_follows_the_datasheet_table():
    assert NOISE_TABLE_UV[860][5] == (7.81, 35.83) and NOISE_TABLE_UV[8][0] == (187.5, 187.5)
    assert noise_sigma_v(0b101, 7) == pytest.approx(35.83e-6 / 6.6)
    assert noise_sigma_v(0b111, 7) == noise_sigma_v(0b101, 7)
    lsb = 0.256 / 32768
    v = 12800 * lsb                                        # at a code centre
    fast = np.array(noisy_codes(11, n=300, v=v)) - 12800
    sigma = math.sqrt((35.83e-6 / 6.6 / lsb) ** 2 + 1 / 12)
    assert abs(fast.mean()) < 0.3
    assert 0.75 * sigma < fast.std() < 1.25 * sigma
    slow = np.array(noisy_codes(11, n=60, dr=0, v=v)) - 12800
    assert np.count_nonzero(slow) <= 2                     # 8 SPS: below one LSB


def test_field_names_cover_the_spec():
    assert set(FIELD) == {"OS", "MUX", "PGA", "MODE", "DR", "COMP_MODE", "COMP_POL", "COMP_LAT", "COMP_QUE"}


# --- random use: the event-driven and the lazy chip are the same chip ----------------------------------

def wave(t):
    x = t / S
    return (1.0 + 0.9 * math.sin(2 * math.pi * 13 * x), 0.6 + 0.5 * math.sin(2 * math.pi * 5 * x + 1),
            2.0 * x % 3.0, 0.3)


master_ops = st.lists(st.one_of(
    st.tuples(st.just("wait"), st.integers(0, 30 * MS)),
    st.tuples(st.just("reg"), st.sampled_from([CFG, LO, HI]), st.integers(0, 0xFFFF)),
    st.tuples(st.just("cfg"), st.integers(0, 1), st.integers(0, 7), st.integers(0, 1), st.integers(0, 1),
              st.integers(0, 3)),
    st.tuples(st.just("rdy"), st.booleans()),
    st.tuples(st.just("read"), st.integers(0, 3), st.integers(1, 3)),
    st.tuples(st.just("gc"), st.sampled_from([0x06, 0x04])),
    st.tuples(st.just("raw"), st.lists(st.integers(0, 255), max_size=4)),
), max_size=40)


@settings(max_examples=120, deadline=None)
@given(seq=master_ops)
def test_random_use_event_driven_and_lazy_agree(seq):
    benches = [Bench(source=wave, seed=3, noise_scale=1.0) for _ in range(2)]
    ev = benches[0]
    events = []
    ev.chip.on_alert = lambda level, t: events.append((level, t, ev.sim.now))
    outs = [[], []]
    for op in seq:
        for b, out in zip(benches, outs):
            kind = op[0]
            if kind == "wait":
                b.at(b.sim.now + op[1])
            elif kind == "reg":
                b.write_reg(op[1], op[2])
            elif kind == "cfg":
                mode, dr, cmode, lat, que = op[1:]
                b.write_reg(CFG, cfg(os=1, mode=mode, dr=dr, cmode=cmode, lat=lat, que=que, mux=0b000))
            elif kind == "rdy":
                b.write_reg(LO, 0x0000 if op[1] else 8000)
                b.write_reg(HI, 0x8000 if op[1] else 16000)
            elif kind == "read":
                b.write(op[1])
                out.append(tuple(b.read(op[2])))
            elif kind == "gc":
                b.bus.start()
                b.bus.address(0x00, read=False)
                b.bus.write(op[1])
                b.bus.stop()
            else:
                b.write(*op[1])
            level = b.chip.alert_level(b.sim.now)
            out.append(level)
            if b is ev:                        # the listener has been told every change so far
                assert (events[-1][0] if events else True) == level
    assert outs[0] == outs[1]
    assert all(t == now for _, t, now in events)
    assert [t for _, t, _ in events] == sorted(t for _, t, _ in events)
    assert all(a[0] != b[0] for a, b in zip(events, events[1:]))          # transitions only
    assert level_from_events(events, ev.sim.now) == ev.chip.alert_level(ev.sim.now)


def test_peek_and_reset_without_the_bus():
    b = Bench()
    te = b.single_shot(1 * MS)
    assert b.chip.peek("Config") >> 15 == 0
    b.at(te)
    assert b.chip.peek("Conversion") == ideal(1.0) and b.chip.peek("Config") == cfg(os=1, mode=1)
    b.write_reg(LO, 0x1234)
    b.chip.reset()
    assert [b.chip.peek(r.name) for r in REGISTERS] == [0x0000, 0x8583, 0x8000, 0x7FFF]


def test_non_finite_input_is_logged_and_converted_as_zero(caplog):
    b = Bench(inputs=(float("nan"), 0, 0, 0))
    with caplog.at_level(logging.WARNING):
        assert b.convert() == 0
    assert "AIN0" in caplog.text
