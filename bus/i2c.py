"""A virtual I2C bus: 7-bit addressing, ACK/NACK per byte, START / repeated START / STOP, general
call, clock stretching, and per-byte timing at the bus clock.

Targets are made only of hooks, in the manner of cocotbext-i2c's `I2cDevice`:

    on_start(read)      the target was addressed (after START or repeated START) for a read or write;
                        its `general_call` attribute says whether by the general-call address
    on_write(byte)      a data byte arrived; return True to ACK it
    on_read()           the master clocks a byte out of the target; return it (0..255)
    on_stop()           STOP, or a repeated START that ends the target's part in the transaction

The master (the Uno's TWI, `firmware_sim/arduino/wire.py`) drives the bus with `start`, `address`,
`write`, `read` and `stop`; each returns what it cost in virtual nanoseconds so the master's CPU can
account for it. The bus itself never advances the clock: the master calls it at the instant the
transaction starts and charges the returned duration to its own time line.

Timing: one byte is 9 SCL periods (8 data bits and the ACK bit); START and STOP cost one period
each; a target may stretch the clock after a byte (`stretch_ns`), as an MSSP slave with SEN set
holds SCL low until its firmware has handled the byte.

Misuse by a master (a byte with no START, a read from the general-call address) is logged and
NACKed, never raised: the emulator must survive whatever a host makes the master do.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Callable

from mypy_extensions import mypyc_attr

log = logging.getLogger(__name__)

#: 0x00-0x07 (general call, CBUS, HS-mode codes, ...) and 0x78-0x7F (10-bit prefix, reserved)
RESERVED_ADDRESSES = frozenset(range(0x00, 0x08)) | frozenset(range(0x78, 0x80))
GENERAL_CALL = 0x00


@mypyc_attr(allow_interpreted_subclasses=True)   # devices are written by users and tests
class I2CTarget:
    """Base class of every I2C target: override the hooks you need."""

    #: 7-bit address; set by the rig (the real boards take theirs from firmware constants or pins)
    address: int | None = None
    name: str = "target"
    #: targets that act on the general-call address (0x00), e.g. the ADS1115's reset
    responds_to_general_call: bool = False
    #: SCL held low after each byte while the target's firmware reacts
    stretch_ns: int = 0
    #: set by the bus before `on_start`: True when this segment was addressed to the general-call
    #: address (0x00) rather than to the target's own address
    general_call: bool = False

    def on_start(self, read: bool) -> None:
        pass

    def on_write(self, byte: int) -> bool:
        return True

    def on_read(self) -> int:
        return 0xFF

    def on_stop(self) -> None:
        pass


class DuplicateAddress(ValueError):
    pass


@dataclass
class I2CTransaction:
    """One addressed segment: START (or repeated START), address, data, ending at STOP or Sr."""

    t_ns: int
    bus: str
    address: int
    read: bool
    address_ack: bool
    data: list[int] = field(default_factory=list)
    acks: list[bool] = field(default_factory=list)
    end: str = "stop"  # "stop" or "restart"
    duration_ns: int = 0
    period_ns: int = 10_000
    stretch_ns: int = 0


    def as_record(self) -> dict:
        return {"t_ns": self.t_ns, "kind": "i2c", "bus": self.bus, "addr": self.address,
                "rw": "r" if self.read else "w", "addr_ack": self.address_ack,
                "data": list(self.data), "acks": list(self.acks), "end": self.end,
                "duration_ns": self.duration_ns, "period_ns": self.period_ns,
                "stretch_ns": self.stretch_ns}


class I2CBus:
    """One bus segment shared by a master and any number of targets."""

    def __init__(self, now: Callable[[], int], clock_hz: float = 100_000.0, name: str = "i2c0",
                 trace: Callable[[dict], None] | None = None):
        self._now = now
        self.name = name
        self.clock_hz = clock_hz
        self.trace = trace
        self._targets: dict[int, I2CTarget] = {}
        self._general: list[I2CTarget] = []
        self._active: list[I2CTarget] = []   # targets taking part in the current segment
        self._read = False
        self._in_transaction = False
        self._record: I2CTransaction | None = None   # kept only while tracing
        self._segment_open = False
        self._stretch_ns = 0
        self.transactions = 0

    # --- wiring -----------------------------------------------------------------------------
    def attach(self, target: I2CTarget, address: int | None = None) -> None:
        addr = target.address if address is None else address
        if addr is None or not 0 <= addr <= 0x7F:
            raise ValueError(f"{target.name}: I2C address must be 7-bit (0..127), got {addr!r}")
        if addr in self._targets:
            raise DuplicateAddress(f"I2C address {addr} (0x{addr:02X}) on {self.name} is claimed by both "
                                   f"{self._targets[addr].name} and {target.name}")
        if addr in RESERVED_ADDRESSES:
            log.warning("%s: %s uses reserved I2C address 0x%02X", self.name, target.name, addr)
        target.address = addr
        self._targets[addr] = target
        if target.responds_to_general_call:
            self._general.append(target)

    def detach(self, target: I2CTarget) -> None:
        """Take a target off the bus (a loose wire, a board unplugged): from the next segment on
        it answers nothing and its address NACKs. A segment it is part of ends for it at once."""
        if target.address is not None and self._targets.get(target.address) is target:
            del self._targets[target.address]
        if target in self._general:
            self._general.remove(target)
        if target in self._active:
            self._active = [t for t in self._active if t is not target]
            target.on_stop()

    def targets(self) -> dict[int, I2CTarget]:
        return dict(self._targets)

    # --- timing -----------------------------------------------------------------------------
    @property
    def clock_hz(self) -> float:
        return self._clock_hz

    @clock_hz.setter
    def clock_hz(self, value: float) -> None:
        if not value > 0:
            raise ValueError(f"{self.name}: SCL frequency must be positive, got {value}")
        self._clock_hz = value
        self.period_ns = int(round(1e9 / value))

    def byte_ns(self, target_stretch_ns: int = 0) -> int:
        return 9 * self.period_ns + target_stretch_ns

    # --- master primitives ------------------------------------------------------------------
    def start(self) -> int:
        """START, or a repeated START when a transaction is open."""
        if self._in_transaction:
            self._end_segment("restart")
        self._in_transaction = True
        return self.period_ns

    def address(self, addr: int, read: bool) -> tuple[bool, int]:
        if not self._in_transaction:
            log.warning("%s: address byte 0x%02X sent without START; ignored", self.name, addr)
            return False, self.byte_ns()
        if self._segment_open:
            # a second address byte without a START: the targets' part ends as at Sr
            log.warning("%s: address byte 0x%02X sent inside a transaction without a START", self.name, addr)
            self._end_segment("restart")
        addr &= 0x7F
        self._read = read
        if addr == GENERAL_CALL:
            if read:
                log.warning("%s: read from the general-call address; nobody answers", self.name)
                self._active = []
            else:
                self._active = list(self._general)
        else:
            target = self._targets.get(addr)
            self._active = [target] if target is not None else []
        ack = bool(self._active)
        active = self._active
        self._stretch_ns = (active[0].stretch_ns if len(active) == 1 else
                            max((t.stretch_ns for t in active), default=0))
        self._segment_open = True
        cost = self.byte_ns(self._stretch_ns)
        if self.trace is not None:
            self._record = I2CTransaction(self._now(), self.name, addr, read, ack,
                                          duration_ns=self.period_ns + cost, period_ns=self.period_ns,
                                          stretch_ns=self._stretch_ns)
        for t in self._active:
            t.general_call = addr == GENERAL_CALL
            t.on_start(read)
        return ack, cost

    def write(self, byte: int) -> tuple[bool, int]:
        byte &= 0xFF
        if not self._in_transaction or self._read or not self._active:
            if not self._in_transaction or self._read:
                log.warning("%s: data byte 0x%02X written outside a write transaction", self.name, byte)
            return False, self._note(byte, False, self.byte_ns())
        ack = False
        for t in self._active:
            ack = bool(t.on_write(byte)) or ack
        return ack, self._note(byte, ack, self.byte_ns(self._stretch_ns))

    def read(self, ack: bool) -> tuple[int, int]:
        """Clock one byte out of the target; `ack` is the master's answer (False on the last byte)."""
        if not self._in_transaction or not self._read or not self._active:
            if not self._in_transaction or not self._read:
                log.warning("%s: read clocked outside a read transaction", self.name)
            return 0xFF, self._note(0xFF, ack, self.byte_ns())  # SDA floats high: pull-ups read 0xFF
        byte = self._active[0].on_read() & 0xFF
        return byte, self._note(byte, ack, self.byte_ns(self._stretch_ns))

    def stop(self) -> int:
        if self._in_transaction:
            self._end_segment("stop")
        self._in_transaction = False
        return self.period_ns

    # --- internals --------------------------------------------------------------------------
    def _note(self, byte: int, ack: bool, cost_ns: int) -> int:
        if self._record is not None:
            self._record.data.append(byte)
            self._record.acks.append(ack)
            self._record.duration_ns += cost_ns
        return cost_ns

    def _end_segment(self, how: str) -> None:
        for t in self._active:
            t.on_stop()
        self._active = []
        if self._segment_open:
            self._segment_open = False
            self.transactions += 1
        rec = self._record
        self._record = None
        if rec is not None and self.trace is not None:
            rec.end = how
            rec.duration_ns += self.period_ns if how == "stop" else 0
            self.trace(rec.as_record())
