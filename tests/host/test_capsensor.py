"""The capacitive-board driver: the wire format, the exponential filter of 7.2.2, the rejection of
saturated, zero and implausible counts, and the metronome-paced stream's schedule (on a small
stand-in for the Firmata client that records what is asked of it; the emulated boards are the
end-to-end tests' business)."""


import pytest

from host.capsensor import (ALPHA, SATURATED, CapSensor, CapStream, ExpFilter, decode_count, interleave,
                            measurement_s, plan_slots)
from host.errors import NoDevice
from host.firmata import I2CReply


def test_decode_is_big_endian():
    assert decode_count(0x4E, 0x20) == 20000
    assert decode_count(0xFF, 0xFF) == SATURATED
    assert decode_count(0x00, 0x01) == 1


def test_measurement_time_follows_the_count():
    assert measurement_s(20000) == pytest.approx(2.5e-3)
    assert measurement_s(65535) == pytest.approx(8.19e-3, rel=1e-3)


def test_filter_by_hand():
    f = ExpFilter()
    assert ALPHA == 0.8
    assert f.update(100) == 100                      # seeds
    assert f.update(200) == pytest.approx(180)       # 0.8·200 + 0.2·100
    assert f.update(180) == pytest.approx(180)
    assert f.update(0) == pytest.approx(36)          # 0.2·180
    with pytest.raises(ValueError):
        ExpFilter(0)


def sensor(**kw):
    return CapSensor(None, 21, "vertical sensor 2 of skin 1", **kw)


def test_saturated_and_zero_are_rejected_and_do_not_touch_the_filter():
    s = sensor()
    assert s.accept(20000).filtered == 20000
    r = s.accept(SATURATED)
    assert (r.ok, r.status, r.filtered) == (False, "saturated", None)
    assert s.accept(0).status == "zero"
    assert s.filter.value == 20000
    assert s.accept(20100).filtered == pytest.approx(20080)


def test_an_isolated_jump_is_rejected_a_confirmed_one_accepted():
    s = sensor(max_jump_ic=1000)
    s.accept(20000)
    assert s.accept(30000).status == "jump"           # a glitch
    assert s.accept(20010).ok                         # back: accepted, the glitch forgotten
    assert s.filter.value == pytest.approx(20008)
    # a real new level: three agreeing counts, then it is the filter's seed
    assert s.accept(26000).status == "jump"
    assert s.accept(26010).status == "jump"
    r = s.accept(26020)
    assert r.ok and r.filtered == pytest.approx(26010)
    assert s.accept(26010).filtered == pytest.approx(26010)


def test_no_answer_names_the_sensor():
    s = sensor()
    with pytest.raises(NoDevice, match=r"vertical sensor 2 of skin 1 \(capacitive board at I2C address 21 \(0x15\)\) "
                                       "does not answer"):
        s.decode_reply(I2CReply(21, 0, b"", short=True))
    assert s.decode_reply(I2CReply(21, 0, bytes((0x4E, 0x20)))) == 20000
    r = s.accept(None)
    assert r.status == "no answer" and s.missed == 1


def test_slot_plan():
    assert plan_slots(6) == (10, 10)        # one skin: 6 boards + 4 pressure slots of 10 ms
    assert plan_slots(4) == (10, 10)
    assert plan_slots(12) == (8, 12)        # two skins: 12 slots of 8 ms = 96 ms
    assert plan_slots(1, frame_ms=10) == (10, 1)
    with pytest.raises(ValueError, match="do not fit"):
        plan_slots(30)


def test_interleave():
    assert interleave([[20, 21, 22], [26, 27, 28]]) == [20, 26, 21, 27, 22, 28]
    assert interleave([[1, 2, 3]]) == [1, 2, 3]


class FakeBoard:
    """Enough of host.firmata.Firmata for CapStream: a metronome report per wait, read-once replies
    from a table, and a log of (tick, what) in the order asked."""

    name = "fake"

    def __init__(self, counts, missing=()):
        self.counts = dict(counts)
        self.missing = set(missing)
        self.tick = -1
        self.log = []
        self.interval = None

    def set_sampling_interval(self, ms):
        self.interval = ms

    def discard(self, pred):
        return 0

    def i2c_read_continuous(self, address, count, register=None):
        self.log.append(("continuous", address, register))

    def i2c_stop_reading(self, address):
        self.log.append(("stop", address))

    def wait_for(self, pred, timeout_s=None, what="", fail=None):
        self.tick += 1
        return I2CReply(10, 19, bytes((128, 0)))

    def i2c_read_once(self, address, count, register=None, timeout_s=None):
        self.log.append((self.tick, address))
        if address in self.missing:
            return I2CReply(address, 0, b"", short=True)
        if register == 19:
            return I2CReply(address, 19, bytes((128, 0)))
        c = self.counts[address]
        return I2CReply(address, 0, bytes((c >> 8, c & 0xFF)))


def test_stream_reads_one_board_per_slot_then_the_pressures():
    board = FakeBoard({a: 20000 + a for a in range(20, 26)})
    sensors = [CapSensor(board, a, f"s{a}") for a in range(20, 26)]
    with CapStream(board, sensors, metronome=10, regulators=[10, 11, 12, 13]) as st:
        f0, f1 = st.next_frame(), st.next_frame()
    assert board.interval == 10
    assert board.log[0] == ("continuous", 10, 19)
    reads = [e for e in board.log if isinstance(e[0], int)]
    # one read per metronome tick: boards 20..25 on ticks 0..5, then 11, 12, 13, 11 on ticks 6..9
    assert reads[:10] == [(0, 20), (1, 21), (2, 22), (3, 23), (4, 24), (5, 25), (6, 11), (7, 12), (8, 13), (9, 11)]
    assert reads[10] == (10, 20)
    assert (f0.t_s, f1.t_s) == (0.0, pytest.approx(0.1))
    assert f0.filtered(23) == 20023
    assert 10 in f0.pressures_psi and 13 in f0.pressures_psi
    assert f0.pressures_psi[10] == pytest.approx(0.0, abs=0.3)   # ADRESH 128: atmospheric
    assert ("stop", 10) in board.log


def test_stream_writes_at_most_two_per_slot():
    board = FakeBoard({20: 20000})
    sent = []
    with CapStream(board, [CapSensor(board, 20)], metronome=10, frame_ms=10) as st:
        for a in range(8):
            st.queue_write((a, 16), lambda a=a: sent.append((board.tick, a)))
        st.queue_write((3, 16), lambda: sent.append((board.tick, "3 again")))   # replaces the queued one
        st.next_frame()
        st.next_frame()
        assert st.writes_pending == 4
    ticks = [t for t, _ in sent]
    assert ticks[:4] == [0, 0, 1, 1]
    assert "3 again" in [a for _, a in sent] and 3 not in [a for _, a in sent]


def test_stream_missing_board_raises_or_reports():
    board = FakeBoard({20: 20000, 21: 21000}, missing={21})
    sensors = [CapSensor(board, 20), CapSensor(board, 21, "vertical sensor 2 of skin 1")]
    with CapStream(board, sensors, metronome=10) as st:
        with pytest.raises(NoDevice, match="vertical sensor 2 of skin 1"):
            st.next_frame()
    with CapStream(board, sensors, metronome=10, on_missing="report") as st:
        f = st.next_frame()
    assert f.missing == [21] and f.filtered(21) is None and f.filtered(20) == 20000
