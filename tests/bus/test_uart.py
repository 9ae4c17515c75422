"""UART lines: 8N1 byte timing, queueing behind the byte on the wire, flush, baud mismatch."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from bus.clock import S, Simulator
from bus.uart import BITS_PER_FRAME, UartLine, byte_time_ns, received_byte


def line(baud=57600):
    sim = Simulator()
    got = []
    return sim, UartLine(sim, baud, lambda b: got.append((sim.now, b))), got


def test_byte_time_is_ten_bits():
    assert BITS_PER_FRAME == 10
    assert byte_time_ns(9600) == 1_041_667
    assert byte_time_ns(57600) == 173_611
    assert byte_time_ns(115200) == 86_806


def test_bytes_arrive_in_order_at_their_stop_bits():
    sim, uart, got = line()
    end = uart.send(b"abc")
    bt = byte_time_ns(57600)
    assert end == 3 * bt
    sim.run()
    assert got == [(bt, ord("a")), (2 * bt, ord("b")), (3 * bt, ord("c"))]


def test_sends_queue_behind_the_byte_on_the_wire():
    sim, uart, got = line()
    bt = uart.byte_ns
    uart.send(b"x")
    sim.run(until=bt // 2)
    uart.send(b"y")                       # the line is busy until bt: y follows it back to back
    sim.run()
    assert [t for t, _ in got] == [bt, 2 * bt]


def test_send_at_a_later_time_and_idle_at():
    sim, uart, got = line()
    bt = uart.byte_ns
    uart.send(b"z", at_ns=1000)
    assert uart.idle_at() == 1000 + bt
    sim.run()
    assert got == [(1000 + bt, ord("z"))]
    sim.run(until=10 * bt)
    assert uart.idle_at() == 10 * bt      # idle: now


def test_pending_counts_bytes_not_yet_delivered():
    sim, uart, got = line()
    bt = uart.byte_ns
    uart.send(b"12345")
    assert uart.pending() == 5
    sim.run(until=2 * bt)
    assert uart.pending() == 3
    sim.run()
    assert uart.pending() == 0


def test_flush_drops_what_is_not_delivered():
    sim, uart, got = line()
    bt = uart.byte_ns
    uart.send(b"12345")
    sim.run(until=2 * bt)
    uart.flush()
    sim.run()
    assert [b for _, b in got] == [ord("1"), ord("2")]
    uart.send(b"6")                       # the line is usable at once after a flush
    sim.run()
    assert got[-1] == (3 * bt, ord("6"))


def test_baud_change_applies_to_later_bytes_and_must_be_positive():
    sim, uart, got = line(9600)
    uart.baud = 115200
    uart.send(b"a")
    sim.run()
    assert got == [(byte_time_ns(115200), ord("a"))]
    with pytest.raises(ValueError):
        uart.baud = 0


def test_bytes_are_masked_to_eight_bits():
    sim, uart, got = line()
    uart.send([0x1FF, 0x100])
    sim.run()
    assert [b for _, b in got] == [0xFF, 0x00]


def test_a_second_of_traffic_at_9600_is_960_bytes():
    sim, uart, got = line(9600)
    uart.send(bytes(2000))
    # byte times are whole nanoseconds (1 041 667 ns at 9600): 960 bytes take 1 s + 320 ns
    sim.run(until=S + 1000)
    assert len(got) == 960


# --- baud mismatch ----------------------------------------------------------------------------
@given(st.integers(0, 255))
def test_same_rate_and_small_mismatch_read_every_byte_right(byte):
    assert received_byte(byte, 57600, 57600) == byte
    for ratio in (0.98, 0.99, 1.01, 1.02, 1.04):
        assert received_byte(byte, 57600 * ratio, 57600) == byte


def test_mismatch_beyond_about_five_percent_garbles_bytes():
    wrong = [b for b in range(256) if received_byte(b, 57600 * 1.08, 57600) != b]
    assert len(wrong) > 64
    # 9600 vs 57600 (a host on the default rate talking to StandardFirmata) garbles nearly all
    assert sum(received_byte(b, 9600, 57600) != b for b in range(256)) > 200


def test_all_ones_survive_a_moderate_mismatch_and_a_too_fast_start_bit_is_lost():
    # 0xFF is a start bit followed by ones: sampled anywhere after the start bit, it reads right
    assert received_byte(0xFF, 57600 * 1.1, 57600) == 0xFF
    assert received_byte(0xFF, 57600 / 1.1, 57600) == 0xFF
    # a receiver twice as fast reads the long start bit as a zero data bit
    assert received_byte(0xFF, 57600, 115200) == 0xFE
    # sent 2.5 times as fast, the start bit is over before the receiver samples its middle
    assert received_byte(0xFF, 115200 * 2.5, 115200) is None


def test_received_byte_rejects_non_positive_rates():
    with pytest.raises(ValueError):
        received_byte(0x55, 0, 9600)


def test_received_bytes_is_received_byte_over_a_chunk():
    from bus.uart import received_byte, received_bytes
    data = bytes(range(256)) * 2
    for tx, rx in [(57600, 58823.5), (9600, 58823.5), (58823.5, 9600), (115200, 57600), (57600, 57600)]:
        expect = bytes(b for b in (received_byte(x, tx, rx) for x in data) if b is not None)
        assert received_bytes(data, tx, rx) == expect
    assert received_bytes(b"same", 57600, 58823.5) == b"same"       # 2 % is within tolerance
    assert received_bytes(b"same", 9600, 57600) != b"same"
