"""The regulator driver's bytes and its refusals, on pyserial's `loop://` port: what the driver
writes comes back and is parsed, so the test reads the exact I2C requests; board replies are
written into the loop as the protocol document spells them."""

import pytest
import serial

from host import firmata as f
from host.errors import FirmataTimeout, NoDevice
from host.firmata import Firmata, I2CConfig, I2CReply, I2CRequest, StringData
from host.regulator import (Mode, PressureStream, Reg, Regulator, State, check_interval,
                            half_band_counts, setpoint_counts)
from host.units import ASDX_030PD


@pytest.fixture
def board():
    return Firmata(serial.serial_for_url("loop://", timeout=0.01), name="loop://", reply_timeout_s=0.3)


def sent(board) -> list:
    """Everything the host has written so far, parsed (the loop hands it back)."""
    board.port.timeout = 0.01
    data = board.port.read(10000)
    return f.parse(data, from_host=True)


def test_setpoint_bytes(board):
    reg = Regulator(board, 38)
    counts = reg.set_setpoint(34)                        # ADRESH 144 (test_units.py)
    assert counts == 144
    # 10-bit code at 34 kPa is 579 = 0b10_0100_0011: low two bits 11 -> SETPOINT_LOW 0xC0
    assert sent(board) == [I2CConfig(0), I2CRequest(38, f.I2C_WRITE, (16, 144, 0xC0))]
    assert (reg.setpoint_counts, reg.setpoint_kpa) == (144, 34)


def test_setpoint_in_psi(board):
    reg = Regulator(board, 38)
    assert reg.set_setpoint(5, "psi") == 145             # 5 psi -> code 580 -> ADRESH 145
    assert sent(board)[-1] == I2CRequest(38, f.I2C_WRITE, (16, 145, 0x00))


def test_out_of_range_setpoint_is_refused_before_sending(board):
    reg = Regulator(board, 38)
    with pytest.raises(ValueError, match=r"outside the ASDX 030PD sensor's range -206.8 to 206.8 kPa"):
        reg.set_setpoint(250)
    with pytest.raises(ValueError, match="range"):
        reg.set_setpoint(-31, "psi")
    assert sent(board) == []
    assert reg.setpoint_counts is None


def test_mode_state_band_bytes(board):
    reg = Regulator(board, 0x27)
    reg.set_mode("manual")
    reg.set_state("inflate")
    reg.set_half_band(4.0, "kPa")                        # 4 kPa / 2.02 kPa -> 2 counts
    reg.set_mode(Mode.AUTO)
    assert sent(board)[1:] == [I2CRequest(39, f.I2C_WRITE, (22, 1)), I2CRequest(39, f.I2C_WRITE, (18, 2)),
                               I2CRequest(39, f.I2C_WRITE, (21, 2)), I2CRequest(39, f.I2C_WRITE, (22, 0))]
    assert (reg.mode, reg.state, reg.half_band) == (Mode.AUTO, State.INFLATE, 2)


def test_refusals(board):
    reg = Regulator(board, 38)
    with pytest.raises(ValueError, match="half band must be 0..25"):
        reg.set_half_band(26)
    with pytest.raises(ValueError, match="whole number"):
        reg.set_half_band(2.5)
    with pytest.raises(ValueError, match="unknown mode"):
        reg.set_mode("turbo")
    with pytest.raises(ValueError, match="unknown state"):
        reg.set_state("explode")
    with pytest.raises(ValueError, match="overwrite PRESSURE"):
        reg.write_register(17, (1, 2, 3))
    with pytest.raises(ValueError):
        Regulator(board, 0)
    with pytest.raises(ValueError):
        Regulator(board, 128)
    assert sent(board) == []


def test_pressure_read(board):
    board.port.write(I2CReply(38, 19, b"\x91\x40").encode())
    r = Regulator(board, 38).read()
    # (0x9140 >> 6) = 37184 >> 6 = 581
    assert r.counts10 == 581 and r.adresh == 145
    assert r.kpa == pytest.approx(ASDX_030PD.kpa_from_counts10(581))
    assert I2CRequest(38, f.I2C_READ_ONCE, (19, 2)) in [m for m in board.inbox if isinstance(m, I2CRequest)]


def test_no_device(board):
    board.port.write(StringData(f.TOO_FEW_BYTES).encode() + I2CReply(50, 19, b"").encode())
    with pytest.raises(NoDevice, match=r"^no device ACKs at I2C address 50 \(0x32\)$"):
        Regulator(board, 50).ensure_present()


def test_no_answer_at_all(board):
    with pytest.raises(FirmataTimeout):
        Regulator(board, 38).read()


def test_stream_ticks_follow_the_board_cadence(board):
    # two regulators, three ticks of the board's sampling loop: 38, 39, 38, 39, 38, 39
    replies = [I2CReply(a, 19, bytes((0x80 + k, 0x00))) for k in range(3) for a in (38, 39)]
    board.port.write(b"".join(r.encode() for r in replies))
    with PressureStream(board, [38, 39], interval_ms=20) as s:
        got = [s.next() for _ in range(6)]
    assert [(x.tick, x.address) for x in got] == [(0, 38), (0, 39), (1, 38), (1, 39), (2, 38), (2, 39)]
    assert [x.t_s for x in got] == pytest.approx([0, 0, 0.02, 0.02, 0.04, 0.04])
    assert got[2].counts10 == (0x81 << 2)


def test_stream_run_for_and_a_second_address_joining_late(board):
    # 39's query started one tick after 38's: 38, 38, 39, 38, 39
    seq = [38, 38, 39, 38, 39]
    board.port.write(b"".join(I2CReply(a, 19, b"\x80\x00").encode() for a in seq))
    s = PressureStream(board, [38, 39], interval_ms=10).start()
    out = s.run_for(0.02)
    assert [(x.tick, x.address) for x in out] == [(0, 38), (1, 38), (1, 39), (2, 38), (2, 39)]


def test_stream_with_a_handed_in_clock(board):
    board.port.write(I2CReply(38, 19, b"\x80\x00").encode() * 2)
    times = iter([10.0, 10.5])
    with PressureStream(board, [38], clock=lambda: next(times)) as s:
        assert [s.next().t_s, s.next().t_s] == [10.0, 10.5]


def test_stream_reports_a_vanished_regulator(board):
    board.port.write(I2CReply(38, 19, b"\x80\x00").encode() + I2CReply(38, 19, b"").encode())
    with PressureStream(board, [38]) as s:
        s.next()
        with pytest.raises(NoDevice):
            s.next()


def test_stream_requests_and_limits(board):
    with pytest.raises(ValueError, match="at most 8"):
        PressureStream(board, list(range(8, 17)))
    with pytest.raises(ValueError, match="too short"):
        PressureStream(board, [38, 39], interval_ms=5)
    with pytest.raises(ValueError, match="twice"):
        PressureStream(board, [38, 38])
    assert check_interval(6, 2) == 6
    s = PressureStream(board, [38], interval_ms=10).start()
    s.stop()
    assert sent(board) == [f.SamplingInterval(10), I2CConfig(0),
                           I2CRequest(38, f.I2C_READ_CONTINUOUSLY, (Reg.PRESSURE_HIGH, 2)),
                           I2CRequest(38, f.I2C_STOP_READING)]


def test_value_helpers():
    assert setpoint_counts(0) == 128
    assert setpoint_counts(172) == 213
    assert setpoint_counts(200, "counts") == 200
    with pytest.raises(ValueError):
        setpoint_counts(240, "counts")                  # beyond ADRESH 230 = +30 psi
    assert half_band_counts(10) == 10
    assert half_band_counts(6.0, "kPa") == 3


def test_no_device_with_a_padded_reply(board):
    # released StandardFirmata 2.5.x: the string, then a reply of the requested length padded with
    # stale buffer bytes; the string is what tells
    board.port.write(StringData(f.TOO_FEW_BYTES).encode() + I2CReply(50, 19, b"\x00\x00").encode())
    with pytest.raises(NoDevice, match=r"^no device ACKs at I2C address 50 \(0x32\)$"):
        Regulator(board, 50).read()
    # the mark applies to the one reply right after the string only
    board.port.write(I2CReply(38, 19, b"\x80\x00").encode())
    assert Regulator(board, 38).read().counts10 == 512
