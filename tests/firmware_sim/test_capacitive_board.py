"""The capacitive sensor board, behaviour by behaviour (../shared/specs/capacitive-board.md and the module
docstring), driven through a real I2C bus on the real simulator at advancing virtual times; the cross-talk
also through an Uno sketch reading the boards with Wire, as the lab's driver did."""

import logging
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from bus.clock import MS, US, Simulator
from bus.i2c import I2CBus
from firmware_sim.arduino import Sketch, Uno
from firmware_sim.capacitive_board import (CIRCUIT, COUNTER_OVERFLOW, COUPLING_FARADS, GAIN_SPREAD,
                                           NOISE_SIGMA_IC, READ_PAST_END_FILLER, SATURATED, STRAY_RANGE_F,
                                           TX_BUFFER, CapacitiveBoard, Circuit, SkinHarness)

K = CIRCUIT.gain_ic_per_farad
STRAY = 20e-12
NS_PER_IC = 125                      # 8 MHz instruction clock


def sensor(c0=45e-12, l0_mm=90.0):
    """The plant's model of a sensor (C = C0·l/l0) as a function of length in mm."""
    return lambda l_mm: c0 * l_mm / l0_mm


class Bench:
    """A simulator, a bus and boards on it; `caps[name]` is each board's sensor capacitance (F)."""

    def __init__(self):
        self.sim = Simulator()
        self.bus = I2CBus(lambda: self.sim.now)
        self.caps = {}
        self.calls = []

    def board(self, name="s1", address=0x10, c=60e-12, seed=1, ideal=True, **kw):
        self.caps[name] = c
        if ideal:
            kw.setdefault("gain_ic_per_farad", K)
            kw.setdefault("stray_farads", STRAY)
            kw.setdefault("noise_scale", 0.0)
        b = CapacitiveBoard(self.sim, lambda t, n=name: self._cap(n, t), np.random.default_rng(seed), address,
                            name=name, **kw)
        self.bus.attach(b)
        return b

    def _cap(self, name, t):
        self.calls.append((name, t, self.sim.now))
        return self.caps[name]

    def at(self, t):
        if t > self.sim.now:
            self.sim.run(until=t)
        assert self.sim.now == t

    def read(self, board, n=2, t=None):
        if t is not None:
            self.at(t)
        self.bus.start()
        ack, _ = self.bus.address(board.address, read=True)
        assert ack
        out = [self.bus.read(ack=i < n - 1)[0] for i in range(n)]
        self.bus.stop()
        return out

    def count(self, board, t=None):
        hi, lo = self.read(board, 2, t)
        return hi << 8 | lo

    def write(self, addr, *data):
        self.bus.start()
        ack, _ = self.bus.address(addr, read=False)
        acks = [self.bus.write(b)[0] for b in data]
        self.bus.stop()
        return ack, acks


def ideal(c):
    return math.floor(K * (c + STRAY))


# --- the circuit as data -------------------------------------------------------------------------------

def test_circuit_constants_give_the_gain_and_the_tables_centre():
    c = Circuit()
    # thresholds Vdd/21 and 11 Vdd/21: charge ln 2, discharge ln 11, one period R·C·ln 22
    assert c.ln_period == pytest.approx(math.log(22))
    assert c.gain_ic_per_farad == pytest.approx(8e6 * 16 * 953e3 * math.log(22))
    assert 3.7e14 < K < 3.85e14
    # the plant's sensors: 45 pF / 90 mm and 30 pF / 60 mm, both 0.5 pF/mm
    for c0, l0 in ((45e-12, 90.0), (30e-12, 60.0)):
        assert 152 < K * c0 / l0 < 228
    assert 5360 < K * STRAY < 10200
    # the older thresholds Vdd/3, 2 Vdd/3 give 2 ln 2 per period
    assert Circuit(v_low_frac=1 / 3, v_high_frac=2 / 3).ln_period == pytest.approx(2 * math.log(2))
    assert [(b.index, b.name) for b in TX_BUFFER] == [(0, "COUNT_HIGH"), (1, "COUNT_LOW")]


# --- reads: last completed count -----------------------------------------------------------------------

def test_first_read_returns_zero_and_starts_the_first_measurement():
    b = Bench()
    s = b.board(c=60e-12)
    assert b.count(s, t=1 * MS) == 0                  # nothing measured since power-up
    assert s.measurements == 1 and s.measuring()


def test_read_returns_the_previous_reading_big_endian():
    b = Bench()
    s = b.board(c=60e-12)
    b.count(s, t=1 * MS)
    hi, lo = b.read(s, 2, t=20 * MS)
    assert hi * 256 + lo == ideal(60e-12) == 30164
    assert (hi, lo) == (30164 >> 8, 30164 & 0xFF)
    # the value returned is the one measured after the previous read, not the present capacitance
    b.caps["s1"] = 70e-12
    b.at(40 * MS)
    assert b.count(s) == ideal(60e-12)                # measured at 20 ms, with 60 pF
    assert b.count(s, t=60 * MS) == ideal(70e-12)


def test_read_during_a_measurement_returns_the_previous_count_never_a_partial_one():
    b = Bench()
    s = b.board(c=60e-12)
    b.count(s, t=1 * MS)
    b.count(s, t=10 * MS)                             # returns the 1 ms measurement, starts one
    b.caps["s1"] = 80e-12
    first = ideal(60e-12)
    b.count(s, t=20 * MS)                             # starts the 80 pF measurement
    end = 20 * MS + ideal(80e-12) * NS_PER_IC
    for t in (20 * MS + 1, 21 * MS, end - 1):
        assert s.measuring() or b.sim.now >= end
        assert b.count(s, t=t) == first               # the 60 pF count (the 10 ms one), whole
    b.at(end + 10 * MS)
    assert b.count(s) == ideal(80e-12)


def test_measurement_time_follows_from_the_count():
    for c in (20e-12, 60e-12, 110e-12):
        n = ideal(c)
        for probe, expect in ((n * NS_PER_IC - 1, 0), (n * NS_PER_IC, n)):
            b = Bench()
            s = b.board(c=c)
            b.count(s, t=5 * MS)
            assert b.count(s, t=5 * MS + probe) == expect
        m = s.last_completed
        assert m.count == n and m.duration_ns == n * NS_PER_IC and m.t_start == 5 * MS
    # a typical 110 mm sensor reading (55 pF): ~28,300 IC, ~3.5 ms
    assert 3.4 * MS < ideal(55e-12) * NS_PER_IC < 3.7 * MS


def test_reads_during_a_measurement_start_one_more_right_after_it():
    b = Bench()
    s = b.board(c=60e-12)
    b.count(s, t=1 * MS)
    end1 = 1 * MS + ideal(60e-12) * NS_PER_IC
    for t in (2 * MS, 2.5 * MS, 3 * MS):              # three reads, one flag
        b.count(s, t=int(t))
    assert s.measurements == 1
    b.caps["s1"] = 90e-12
    b.at(end1)
    assert s.measurements == 2 and s.measuring()      # the main loop started it as the first ended
    assert b.calls[-1] == ("s1", end1, end1)          # capacitance read at its start, at sim.now
    b.at(end1 + ideal(90e-12) * NS_PER_IC + 1)
    assert not s.measuring() and s.measurements == 2  # and no more
    assert b.count(s) == ideal(90e-12)


def test_capacitance_is_read_once_per_measurement_at_its_start():
    b = Bench()
    s = b.board(c=60e-12)
    b.at(50 * MS)
    assert b.calls == []                              # nothing while nobody reads
    for t in (50 * MS, 70 * MS, 90 * MS):
        b.count(s, t=t)
    assert b.calls == [("s1", t, t) for t in (50 * MS, 70 * MS, 90 * MS)]
    assert s.source_calls == 3


def test_setter_and_unconnected_sensor(caplog):
    b = Bench()
    s = b.board(c=60e-12)
    s.sensor_capacitance_f = None
    with caplog.at_level(logging.WARNING):
        b.count(s, t=1 * MS)
        b.count(s, t=20 * MS)
        assert b.count(s, t=40 * MS) == ideal(0.0)    # the stray capacitance alone: a1
    assert sum("no sensor connected" in r.message for r in caplog.records) == 1
    s.sensor_capacitance_f = lambda t: 33e-12
    b.count(s, t=60 * MS)
    assert b.count(s, t=80 * MS) == ideal(33e-12)


def test_non_finite_or_negative_capacitance_is_logged_and_measured_as_zero(caplog):
    b = Bench()
    s = b.board(c=float("nan"))
    with caplog.at_level(logging.WARNING):
        b.count(s, t=1 * MS)
        b.caps["s1"] = -5e-12
        assert b.count(s, t=20 * MS) == ideal(0.0)
        assert b.count(s, t=40 * MS) == ideal(0.0)
    assert sum("not a capacitance" in r.message for r in caplog.records) == 1


# --- the count ---------------------------------------------------------------------------------------

def test_count_is_linear_in_capacitance():
    b = Bench()
    s = b.board(c=0.0)
    cs = np.linspace(10e-12, 100e-12, 10)
    counts = []
    t = 1 * MS
    b.count(s, t=t)
    for c in cs:
        b.caps["s1"] = float(c)
        t += 20 * MS
        b.count(s, t=t)                               # measures c
        t += 20 * MS
        counts.append(b.count(s, t=t))
    slope, icpt = np.polyfit(cs, counts, 1)
    assert slope == pytest.approx(K, rel=1e-4)
    assert icpt == pytest.approx(K * STRAY, abs=2)
    assert counts == [ideal(float(c)) for c in cs]


def test_calibration_spread_of_twelve_boards_lies_inside_tables_c4_c5():
    """Each board calibrated as C.3.4 does it: 90 mm sensors pulled 100...125 mm, 60 mm ones
    62.5...87.5 mm, in steps of 2.5 mm, three readings per step, a linear fit IC = a0·l + a1."""
    for c0, l0, lengths in ((45e-12, 90.0, np.arange(100.0, 125.1, 2.5)),
                            (30e-12, 60.0, np.arange(62.5, 87.6, 2.5))):
        a0s, a1s = [], []
        for seed in range(12):
            b = Bench()
            s = b.board(c=0.0, seed=seed, ideal=False)
            cap = sensor(c0, l0)
            t = 1 * MS
            b.count(s, t=t)
            xs, ys = [], []
            for l_mm in lengths:
                b.caps["s1"] = cap(l_mm)
                t += 20 * MS
                b.count(s, t=t)                       # the stale reading of the last length
                for _ in range(3):
                    t += 20 * MS
                    xs.append(l_mm)
                    ys.append(b.count(s, t=t))
            a0, a1 = np.polyfit(xs, ys, 1)
            # the fit recovers the board's own calibration, within the noise
            e0, e1 = s.calibration(c0 / l0)
            assert a0 == pytest.approx(e0, abs=1.0) and a1 == pytest.approx(e1, abs=110)
            a0s.append(a0)
            a1s.append(a1)
        assert all(152 <= a <= 228 for a in a0s), a0s
        assert all(5360 <= a <= 10200 for a in a1s), a1s
        # a spread like the tables', not twelve copies of one board
        assert max(a0s) - min(a0s) > 30 and max(a1s) - min(a1s) > 1500
        assert min(a0s) < 180 < 200 < max(a0s) and min(a1s) < 7000 < 8000 < max(a1s)


def test_calibration_bounds_hold_at_the_edges_of_the_draws():
    per_mm = 0.5e-12
    for u in (-GAIN_SPREAD, GAIN_SPREAD):
        for stray in STRAY_RANGE_F:
            a0 = K * (1 + u) * per_mm
            a1 = K * (1 + u) * stray
            assert 152 <= a0 <= 228 and 5360 <= a1 <= 10200


def test_noise_is_seeded_deterministic_and_a_few_ic():
    def series(seed, gap=20 * MS, n=200):
        b = Bench()
        s = b.board(c=60e-12, seed=seed, gain_ic_per_farad=K, stray_farads=STRAY, noise_scale=1.0)
        out, t = [], 1 * MS
        b.count(s, t=t)
        for _ in range(n):
            t += gap
            out.append(b.count(s, t=t) - ideal(60e-12))
        return out

    a = series(3)
    assert a == series(3)                             # same seed, same counts
    assert a != series(4)
    assert a == series(3, gap=11 * MS)                # the n-th measurement's noise, whenever it is read
    assert NOISE_SIGMA_IC * 0.8 < np.std(a) < NOISE_SIGMA_IC * 1.2
    assert abs(np.mean(a) + 0.5) < 1.0                # floor() of the count: mean -0.5
    assert max(map(abs, a)) < 20


def test_calibration_draws_are_seeded_per_board():
    b = Bench()
    s1 = b.board("a", 0x10, seed=5, ideal=False)
    s2 = b.board("b", 0x11, seed=5, ideal=False)
    s3 = b.board("c", 0x12, seed=6, ideal=False)
    assert (s1.gain_ic_per_farad, s1.stray_farads) == (s2.gain_ic_per_farad, s2.stray_farads)
    assert s1.gain_ic_per_farad != s3.gain_ic_per_farad
    assert abs(s1.gain_ic_per_farad / K - 1) <= GAIN_SPREAD


# --- saturation ---------------------------------------------------------------------------------------

def test_saturation_at_65535_counted_and_logged_once(caplog):
    b = Bench()
    s = b.board(c=300e-12)                            # K·320 pF ≈ 120,000 IC
    assert ideal(300e-12) > COUNTER_OVERFLOW
    with caplog.at_level(logging.WARNING):
        t = 1 * MS
        b.count(s, t=t)
        for _ in range(3):
            t += 20 * MS
            assert b.count(s, t=t) == SATURATED == 65535
    assert s.saturations == 3
    assert sum("overflows 16 bits" in r.message for r in caplog.records) == 1
    # the firmware stops at the timer's overflow: the measurement lasts 65536 IC = 8.192 ms
    assert s.last_completed.duration_ns == 65536 * NS_PER_IC == 8_192_000
    assert s.last_completed.saturated
    # back below the limit: counts again, the tally stays
    b.caps["s1"] = 60e-12
    assert b.count(s, t=t + 20 * MS) == SATURATED     # the one started before the change
    assert b.count(s, t=t + 40 * MS) == ideal(60e-12) and s.saturations == 4


def test_just_below_the_limit_is_not_saturated():
    c = (65535 + 0.5) / K - STRAY
    b = Bench()
    s = b.board(c=c)
    b.count(s, t=1 * MS)
    assert b.count(s, t=20 * MS) == 65535 and s.saturations == 0


# --- address and bus behaviour ------------------------------------------------------------------------

@pytest.mark.parametrize("addr", [0x08, 0x2A, 0x40, 0x77])
def test_address_is_configurable(addr):
    b = Bench()
    s = b.board(address=addr)
    assert s.address == addr
    assert b.write(addr)[0]
    assert not any(b.write(a)[0] for a in (0x08, 0x2A, 0x40, 0x77) if a != addr)


@pytest.mark.parametrize("bad", [-1, 128, 0x80, None, 1.5])
def test_address_must_be_seven_bit(bad):
    with pytest.raises(ValueError):
        CapacitiveBoard(Simulator(), lambda t: 0.0, np.random.default_rng(0), bad)


def test_writes_are_acked_ignored_and_start_nothing(caplog):
    b = Bench()
    s = b.board(c=60e-12)
    with caplog.at_level(logging.WARNING):
        assert b.write(s.address, 1, 2, 3) == (True, [True, True, True])
    assert sum("no writable registers" in r.message for r in caplog.records) == 1
    assert s.measurements == 0 and b.calls == []


def test_general_call_is_not_acked():
    b = Bench()
    s = b.board()
    assert b.write(0x00, 0x06) == (False, [False])
    assert s.measurements == 0


def test_read_lengths(caplog):
    b = Bench()
    s = b.board(c=60e-12)
    n = ideal(60e-12)
    assert b.read(s, 0, t=1 * MS) == []               # address only: a measurement starts all the same
    assert s.measurements == 1
    assert b.read(s, 1, t=20 * MS) == [n >> 8]        # one byte: the high byte
    with caplog.at_level(logging.WARNING):
        assert b.read(s, 5, t=40 * MS) == [n >> 8, n & 0xFF] + [READ_PAST_END_FILLER] * 3
    assert sum("read past" in r.message for r in caplog.records) == 1
    assert s.measurements == 3


def test_repeated_start_write_then_read_and_read_then_read():
    b = Bench()
    s = b.board(c=60e-12)
    b.count(s, t=1 * MS)
    b.at(20 * MS)
    # a register-style read (write a "pointer", Sr, read): the write is discarded, the read answers
    b.bus.start()
    assert b.bus.address(s.address, read=False)[0]
    assert b.bus.write(0x00)[0]
    b.bus.start()
    assert b.bus.address(s.address, read=True)[0]
    word = b.bus.read(True)[0] << 8 | b.bus.read(False)[0]
    # a second read after a repeated START in the same transaction: the same count, one more flag
    b.bus.start()
    assert b.bus.address(s.address, read=True)[0]
    again = b.bus.read(True)[0] << 8 | b.bus.read(False)[0]
    b.bus.stop()
    assert word == again == ideal(60e-12)
    assert s.measurements == 2                        # the second address match found it measuring
    b.at(20 * MS + 2 * ideal(60e-12) * NS_PER_IC)
    assert s.measurements == 3                        # ... and its flag started one more after it


def test_detach_mid_read_leaves_a_working_board():
    b = Bench()
    s = b.board(c=60e-12)
    b.at(1 * MS)
    b.bus.start()
    b.bus.address(s.address, read=True)
    b.bus.read(True)
    b.bus.detach(s)
    b.bus.stop()
    b.bus.attach(s)
    assert b.count(s, t=20 * MS) == ideal(60e-12)


# --- cross-talk -----------------------------------------------------------------------------------------

def skin(n=2, c=60e-12, coupling=COUPLING_FARADS, harness=None):
    b = Bench()
    h = harness or SkinHarness(coupling)
    boards = [b.board(f"s{i}", 0x10 + i, c=c, harness=h) for i in range(n)]
    return b, h, boards


def read_round(b, boards, t0, gap_ns):
    """Read every board once, `gap_ns` apart (the bus transaction's own length is not counted here)."""
    return [b.count(s, t=t0 + i * gap_ns) for i, s in enumerate(boards)]


def test_crosstalk_appears_when_measurements_overlap():
    b, h, (s0, s1) = skin()
    base = ideal(60e-12)
    d = base * NS_PER_IC
    read_round(b, (s0, s1), 1 * MS, 500 * US)        # both measure; s1 starts 0.5 ms after s0
    got = read_round(b, (s0, s1), 30 * MS, 500 * US)
    overlap = d - 500 * US
    expect = math.floor(K * (60e-12 + STRAY) + K * COUPLING_FARADS * overlap / d)
    assert got == [expect, expect]                    # symmetric: the same overlap for both
    extra = got[0] - base
    assert 100 < extra < 200                          # clearly visible next to 4 IC of noise
    assert s0.last_completed.coupling_ic == pytest.approx(K * COUPLING_FARADS * overlap / d)
    # the coupling lengthens the measurement with the count
    assert s0.last_completed.duration_ns == got[0] * NS_PER_IC


def test_crosstalk_vanishes_with_a_10_ms_gap():
    b, h, boards = skin(n=6)
    base = ideal(60e-12)
    t = 1 * MS
    for _ in range(3):
        got = read_round(b, boards, t, 10 * MS)
        t += 60 * MS
    assert got == [base] * 6
    assert all(s.last_completed.coupling_ic == 0 for s in boards)


def test_crosstalk_grows_with_overlap_and_neighbours():
    b, h, boards = skin(n=6)
    base = ideal(60e-12)
    read_round(b, boards, 1 * MS, 400 * US)
    got = read_round(b, boards, 30 * MS, 400 * US)
    extra = [g - base for g in got]
    # a board in the middle of the burst overlaps more neighbours than one at an end
    assert extra[2] > extra[0] and extra[3] > extra[5]
    assert 200 < max(extra) < 800                     # "tens to hundreds of IC"
    # partial overlap (3 ms apart, windows ~3.8 ms long): smaller than full
    b2, _, (a, c) = skin()
    read_round(b2, (a, c), 1 * MS, 3 * MS)
    small = read_round(b2, (a, c), 30 * MS, 3 * MS)[0] - base
    assert 0 < small < extra[0]


def test_crosstalk_only_within_one_skin_and_per_pair():
    b = Bench()
    h1, h2 = SkinHarness(), SkinHarness()
    a = b.board("a", 0x10, harness=h1)
    c = b.board("c", 0x11, harness=h2)
    read_round(b, (a, c), 1 * MS, 200 * US)
    assert read_round(b, (a, c), 30 * MS, 200 * US) == [ideal(60e-12)] * 2
    # on one skin, a pair set to 0 F does not couple, the others do
    b, h, (s0, s1, s2) = skin(n=3)
    h.set_coupling(s0, s1, 0.0)
    read_round(b, (s0, s1), 1 * MS, 200 * US)
    assert read_round(b, (s0, s1), 30 * MS, 200 * US) == [ideal(60e-12)] * 2
    read_round(b, (s0, s2), 60 * MS, 200 * US)
    assert all(v > ideal(60e-12) + 50 for v in read_round(b, (s0, s2), 90 * MS, 200 * US))


def test_harness_keeps_only_recent_windows():
    b, h, boards = skin(n=4)
    t = 1 * MS
    for _ in range(200):
        read_round(b, boards, t, 300 * US)
        t += 5 * MS
    assert len(h.windows()) <= 2 * len(boards)
    # a board nobody reads any more does not make the others keep its old windows
    for _ in range(50):
        read_round(b, boards[:2], t, 300 * US)
        t += 5 * MS
    assert len(h.windows()) <= 2 * len(boards)


def test_crosstalk_through_an_uno_reading_as_fast_as_possible_and_with_10_ms_pauses():
    """The lab's driver loop on the Uno's Wire: requestFrom(addr, 2) for each board in turn, back to back
    or with delay(10) between reads (seed 8.4.1)."""

    def run(pause_ms):
        class Reader(Sketch):
            def setup(self):
                self.Wire.begin()
                self.readings = []

            def loop(self):
                row = []
                for addr in (0x10, 0x11, 0x12):
                    self.Wire.requestFrom(addr, 2)
                    row.append(self.Wire.read() << 8 | self.Wire.read())
                    if pause_ms:
                        self.delay(pause_ms)
                self.readings.append(row)
                if not pause_ms:
                    self.delay(20)            # the boards measure between rounds; the reads in a round race
        sim = Simulator()
        bus = I2CBus(lambda: sim.now)
        h = SkinHarness()
        boards = [CapacitiveBoard(sim, lambda t: 60e-12, np.random.default_rng(i), 0x10 + i, name=f"s{i}",
                                  harness=h, gain_ic_per_farad=K, stray_farads=STRAY, noise_scale=0.0)
                  for i in range(3)]
        for s in boards:
            bus.attach(s)
        uno = Uno(sim, bus, Reader)
        uno.power_on()
        sim.run(until=700 * MS)
        return uno.sketch.readings

    base = ideal(60e-12)
    fast = run(0)
    assert fast[0] == [0, 0, 0] and len(fast) > 5
    assert all(v > base + 100 for row in fast[2:] for v in row)
    slow = run(10)
    assert slow[0] == [0, 0, 0] and len(slow) > 5
    assert all(row == [base] * 3 for row in slow[1:])


# --- any traffic over time ------------------------------------------------------------------------------

traffic = st.lists(st.one_of(
    st.tuples(st.just("wait"), st.integers(0, 12 * MS)),
    st.tuples(st.just("read"), st.integers(0, 2), st.integers(0, 4)),
    st.tuples(st.just("write"), st.integers(0, 2), st.integers(0, 3)),
    st.tuples(st.just("sr-read"), st.integers(0, 2)),
), max_size=40)


@settings(max_examples=150, deadline=None)
@given(ops=traffic)
def test_any_traffic_over_time_keeps_the_firmware_rules(ops):
    """Reads, writes and repeated STARTs at random instants on three boards of one skin: every 2-byte
    read is a count completed by then (or 0 before the first); a board's measurements never overlap
    each other, each starts at a read or at the end of the one before, and none is shorter than the
    capacitance alone gives (the cross-talk only adds)."""
    every = []                                      # every measurement, as the harness is told of it

    class Recording(SkinHarness):
        def _register(self, m, now):
            every.append(m)
            super()._register(m, now)

    b, h, boards = skin(n=3, harness=Recording(COUPLING_FARADS))
    starts = {s.name: [] for s in boards}          # instants of address matches for a read
    for op in ops:
        if op[0] == "wait":
            b.at(b.sim.now + op[1])
        elif op[0] == "read":
            s = boards[op[1]]
            s.last_count                            # resolves what has ended (the lazy board)
            now = b.sim.now
            ended = [m for m in every if m.board is s and m.resolved and m.t_end <= now]
            got = b.read(s, op[2])
            starts[s.name].append(now)
            if op[2] >= 2:
                assert got[0] << 8 | got[1] == (ended[-1].count if ended else 0)
        elif op[0] == "write":
            assert b.write(boards[op[1]].address, *range(op[2]))[0]
        else:
            s = boards[op[1]]
            b.bus.start()
            b.bus.address(s.address, read=False)
            b.bus.start()
            b.bus.address(s.address, read=True)
            b.bus.read(False)
            b.bus.stop()
            starts[s.name].append(b.sim.now)
    b.at(b.sim.now + 30 * MS)                       # every measurement over
    for s in boards:
        last = s.last_count                         # (lazy: the board resolves its measurement when asked)
        done = [m for m in every if m.board is s]
        assert len(done) == s.measurements and all(m.resolved for m in done)
        assert s.measurements == 0 or s.last_completed is done[-1]
        assert all(m.count >= ideal(60e-12) and m.t_end - m.t_start == m.count * NS_PER_IC for m in done)
        assert last == (done[-1].count if done else 0)
        assert all(m.t_start in starts[s.name] for m in done[:1])
        for prev, nxt in zip(done, done[1:]):
            assert nxt.t_start >= prev.t_end
            reads = starts[s.name]
            # a read while one runs starts one more right at its end; otherwise the next read starts it
            if any(prev.t_start < t < prev.t_end for t in reads):
                assert nxt.t_start == prev.t_end
            elif nxt.t_start not in reads:
                assert nxt.t_start == prev.t_end and prev.t_start in reads
