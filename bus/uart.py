"""Asynchronous serial lines in virtual time.

A `UartLine` carries bytes one way at a baud rate with 8N1 framing: every byte occupies 10 bit
times (start, 8 data, stop), so at 57600 baud a byte takes 173.6 µs. Bytes handed to the line while
it is busy queue behind the one on the wire; each is delivered to the receiving side at the instant
its stop bit ends. The line has no buffer limit of its own: limits belong to the chips at either end
(the ATmega328P's 64-byte receive ring drops what it cannot hold, see
`firmware_sim/arduino/hardware_serial.py`; the USB-serial bridge in front of it throttles the
host through USB flow control, so nothing is lost before the 328P).
"""

from __future__ import annotations

from typing import Callable

from bus.clock import S, Simulator

BITS_PER_FRAME = 10  # 8N1


def byte_time_ns(baud: float) -> int:
    return int(round(BITS_PER_FRAME * S / baud))


class UartLine:
    """One direction of a serial link: `send()` at `sim.now`, `sink(byte)` at each stop bit."""

    def __init__(self, sim: Simulator, baud: float, sink: Callable[[int], None], name: str = "uart"):
        self.sim = sim
        self.name = name
        self.sink = sink
        self.baud = baud
        self._busy_until = 0
        self._events: list = []

    @property
    def baud(self) -> float:
        return self._baud

    @baud.setter
    def baud(self, value: float) -> None:
        if not value > 0:
            raise ValueError(f"{self.name}: baud rate must be positive, got {value}")
        self._baud = value
        self.byte_ns = byte_time_ns(value)

    def send(self, data: bytes | bytearray | list[int], at_ns: int | None = None) -> int:
        """Queue bytes starting no earlier than `at_ns` (default now); returns when the last ends."""
        t = max(self.sim.now if at_ns is None else at_ns, self._busy_until)
        for b in data:
            t += self.byte_ns
            self._events.append(self.sim.call_at(t, self._deliver, b & 0xFF))
        self._busy_until = t
        return t

    def idle_at(self) -> int:
        """When the last queued byte's stop bit ends (now or earlier when idle)."""
        return max(self._busy_until, self.sim.now)

    def pending(self) -> int:
        """Bytes queued or on the wire, not yet delivered."""
        self._events = [e for e in self._events if not e.cancelled and e.time > self.sim.now]
        return len(self._events)

    def flush(self) -> None:
        """Drop everything not yet delivered (a reset of the sending chip)."""
        for e in self._events:
            e.cancel()
        self._events.clear()
        self._busy_until = self.sim.now

    def _deliver(self, byte: int) -> None:
        if self._events and self._events[0].time <= self.sim.now:
            self._events.pop(0)
        self.sink(byte)


def received_byte(byte: int, tx_baud: float, rx_baud: float) -> int | None:
    """What a receiver clocked at `rx_baud` reads from one 8N1 frame sent at `tx_baud`.

    The receiver synchronises on the start bit's falling edge and samples every bit in the middle
    of its own bit cell (the AVR USART votes three samples there; one sample is the same at this
    level). When the rates differ, the sampling points drift through the frame: beyond roughly 5 %
    the last data bits are read from a neighbouring cell and the byte comes out garbled. Returns
    the byte read, or None when the start bit is no longer low at its middle (the receiver takes it
    for a glitch). A stop bit sampled low is a framing error, but the byte is still returned, as the
    AVR core's RX interrupt stores it (it checks parity errors only).

    The line is taken to be idle (high) after the frame; the extra frames a large mismatch would
    make a receiver see in back-to-back traffic are not modelled: one frame in, at most one out.
    """
    byte &= 0xFF
    if tx_baud == rx_baud:
        return byte
    if not (tx_baud > 0 and rx_baud > 0):
        raise ValueError(f"baud rates must be positive, got {tx_baud} and {rx_baud}")
    ratio = tx_baud / rx_baud          # transmitter bit cells per receiver bit cell
    frame = (0,) + tuple((byte >> i) & 1 for i in range(8)) + (1,)

    def level(t_rx_bits: float) -> int:
        cell = int(t_rx_bits * ratio)
        return frame[cell] if cell < len(frame) else 1

    if level(0.5) != 0:
        return None
    value = 0
    for bit in range(8):
        if level(bit + 1.5):
            value |= 1 << bit
    return value
