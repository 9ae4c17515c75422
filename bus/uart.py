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

from collections import deque
from functools import lru_cache
from typing import Callable

from bus.clock import Event, S, Simulator

BITS_PER_FRAME = 10  # 8N1


def byte_time_ns(baud: float) -> int:
    return int(round(BITS_PER_FRAME * S / baud))


class UartLine:
    """One direction of a serial link.

    With a `sink`, each byte is handed to `sink(byte)` at its stop bit (one event per byte). With
    `sink=None` the line is *collected*: the receiving chip looks at it at instants of its own
    choosing and `take(t)` hands over every byte whose stop bit has ended by `t`. Byte times are
    fixed when the bytes are sent, so a collected line needs no event per byte.
    """

    def __init__(self, sim: Simulator, baud: float, sink: Callable[[int], None] | None,
                 name: str = "uart", on_send: Callable[[], None] | None = None):
        self.sim = sim
        self.name = name
        self._deliver_cb = self._deliver  # bound once: a method read as a value is a new object each time
        self.sink = sink
        self.on_send = on_send
        #: probe on the wire (a logic analyzer, a trace): `tap(stop_bit_ns, byte)` for every byte
        #: when it is sent; a reset of the sender may still revoke bytes whose time has not come
        self.tap: Callable[[int, int], None] | None = None
        self.baud = baud
        self._busy_until = 0
        self._queue: deque[tuple[int, int, Event | None]] = deque()   # (stop-bit time, byte, event)

    @property
    def baud(self) -> float:
        return self._baud

    @baud.setter
    def baud(self, value: float) -> None:
        if not value > 0:
            raise ValueError(f"{self.name}: baud rate must be positive, got {value}")
        self._baud = value
        self.byte_ns = byte_time_ns(value)

    def send(self, data: bytes | bytearray | list[int] | tuple[int, ...], at_ns: int | None = None) -> int:
        """Queue bytes starting no earlier than `at_ns` (default now); returns when the last ends."""
        t = max(self.sim.now if at_ns is None else at_ns, self._busy_until)
        byte_ns, sink, tap = self.byte_ns, self.sink, self.tap
        append = self._queue.append
        for b in data:
            t += byte_ns
            b &= 0xFF
            append((t, b, None if sink is None else self.sim.call_at(t, self._deliver_cb)))
            if tap is not None:
                tap(t, b)
        self._busy_until = t
        if self.on_send is not None:
            self.on_send()
        return t

    def idle_at(self) -> int:
        """When the last queued byte's stop bit ends (now or earlier when idle)."""
        return max(self._busy_until, self.sim.now)

    def pending(self) -> int:
        """Bytes queued or on the wire whose stop bit has not ended yet."""
        now = self.sim.now
        return sum(1 for t, _, _ in self._queue if t > now)

    def stop_bit_ns(self, n: int) -> int | None:
        """When the n-th byte still on the line (1 = oldest) has arrived, or None."""
        return self._queue[n - 1][0] if len(self._queue) >= n else None

    def take(self, until_ns: int) -> bytes:
        """Collected line: the bytes whose stop bit ended by `until_ns`, oldest first."""
        q = self._queue
        if not q or q[0][0] > until_ns:
            return b""
        out = bytearray()
        pop = q.popleft
        while q and q[0][0] <= until_ns:
            out.append(pop()[1])
        return bytes(out)

    def flush(self) -> None:
        """Drop every byte whose stop bit has not ended yet (a reset of the sending chip)."""
        now = self.sim.now
        keep = deque(item for item in self._queue if item[0] <= now)
        for _, _, ev in self._queue:
            if ev is not None and ev.time > now:
                ev.cancel()
        self._queue = keep
        self._busy_until = now

    def _deliver(self) -> None:
        _, byte, _ = self._queue.popleft()
        assert self.sink is not None           # scheduled only on a line with a sink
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
    if tx_baud == rx_baud:
        return byte & 0xFF
    if not (tx_baud > 0 and rx_baud > 0):
        raise ValueError(f"baud rates must be positive, got {tx_baud} and {rx_baud}")
    return _reception_table(tx_baud / rx_baud)[byte & 0xFF]


def received_bytes(data: bytes, tx_baud: float, rx_baud: float) -> bytes:
    """`received_byte` over a whole chunk: what the receiver stores (glitches left out)."""
    if tx_baud == rx_baud:
        return data
    if not (tx_baud > 0 and rx_baud > 0):
        raise ValueError(f"baud rates must be positive, got {tx_baud} and {rx_baud}")
    table, lost = _translation(tx_baud / rx_baud)
    return data.translate(table, lost)


@lru_cache(maxsize=16)
def _translation(ratio: float) -> tuple[bytes, bytes]:
    """`bytes.translate` arguments for one rate ratio: the map and the bytes that vanish."""
    rx = _reception_table(ratio)
    return bytes(0 if r is None else r for r in rx), bytes(b for b, r in enumerate(rx) if r is None)


@lru_cache(maxsize=16)
def _reception_table(ratio: float) -> tuple[int | None, ...]:
    """`received_byte` for all 256 bytes at one rate ratio (tx bit cells per rx bit cell)."""
    def receive(byte: int) -> int | None:
        frame = (0,) + tuple((byte >> i) & 1 for i in range(8)) + (1,)

        def level(t_rx_bits: float) -> int:
            cell = int(t_rx_bits * ratio)
            return frame[cell] if cell < len(frame) else 1

        if level(0.5) != 0:
            return None
        return sum(1 << bit for bit in range(8) if level(bit + 1.5))
    return tuple(receive(b) for b in range(256))
