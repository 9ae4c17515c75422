"""`Wire` on the ATmega328P's TWI, with the AVR core's semantics (`../shared/specs/devices.md`).

- SCL = F_CPU / (16 + 2·TWBR) with prescaler 1. `begin()` sets 100 kHz (TWBR = 72); `setClock(f)`
  uses the core's integer formula TWBR = ((F_CPU / f) - 16) / 2, so the bus runs at the rate that
  formula really gives. Before `begin()` TWBR is 0 and a transaction still runs (the core's
  `twi_writeTo` sets TWEN itself), at F_CPU / 16 = 1 MHz.
- 32-byte buffers (BUFFER_LENGTH): `write()` beyond 32 bytes sets the write error and returns 0
  (the bytes that fitted are kept and sent); `requestFrom` clamps the count to 32.
- `endTransmission()` returns 0 ok, 2 NACK on address, 3 NACK on data, 4 other, 5 timeout. Code 1
  (data too long) exists in the core's `twi_writeTo` for lengths beyond its own 32-byte buffer,
  which Wire's 32-byte buffer never passes on, so as on the chip it is never returned here. Data bytes after a NACKed one are not sent (the TWI state machine stops).
- `requestFrom()` returns the number of bytes read: 0 when the address is NACKed (a STOP is sent).
  The master ACKs every byte but the last.
- `endTransmission(False)` / `requestFrom(..., False)` keep the bus: the next transaction starts
  with a repeated START.
- The timeout (`setWireTimeout`) is off by default as in the classic core. Targets here never hold
  the bus indefinitely, so it never fires; the flag API exists so sketches that use it run.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from bus.i2c import I2CBus

if TYPE_CHECKING:
    from firmware_sim.arduino.uno import Uno

BUFFER_LENGTH = 32
F_CPU = 16_000_000
#: CPU time of twi_writeTo / twi_readFrom around the bus time: set-up and state polling (an
#: estimate of ~160 cycles of the core's code at 16 MHz, not a measurement)
TWI_CALL_NS = 10_000


def scl_hz(twbr: int) -> float:
    return F_CPU / (16 + 2 * twbr)


class TwoWire:
    def __init__(self, uno: "Uno", bus: I2CBus):
        self.uno = uno
        self.bus = bus
        self._scl: tuple[int | None, float] = (None, 0.0)   # (TWBR, SCL Hz) last computed
        self._holding = False
        self.reset()

    def reset(self) -> None:
        if self._holding:
            self.bus.stop()
        self.twbr = 0
        self._holding = False          # bus kept after a no-STOP transaction
        self._tx_addr = 0
        self._tx: list[int] = []
        self._transmitting = False
        self._rx: list[int] = []
        self._rx_index = 0
        self.write_error = False
        self.timeout_us = 0
        self.timeout_reset = False
        self.timeout_flag = False

    # --- configuration ----------------------------------------------------------------------
    def begin(self) -> None:
        self.uno.output()
        self.twbr = 72
        # twi_init() turns on the internal pull-ups of SDA (18) and SCL (19)
        self.uno.at_cpu_time(self.uno.pins.write, 18, 1)
        self.uno.at_cpu_time(self.uno.pins.write, 19, 1)

    def end(self) -> None:
        self.uno.output()

    def setClock(self, frequency: int) -> None:
        self.uno.output()
        self.twbr = max(0, min(255, ((F_CPU // int(frequency)) - 16) // 2))

    def setWireTimeout(self, timeout_us: int = 25_000, reset_with_timeout: bool = False) -> None:
        self.timeout_us = timeout_us
        self.timeout_reset = reset_with_timeout

    def getWireTimeoutFlag(self) -> bool:
        return self.timeout_flag

    def clearWireTimeoutFlag(self) -> None:
        self.timeout_flag = False

    @property
    def clock_hz(self) -> float:
        return scl_hz(self.twbr)

    # --- master transmit --------------------------------------------------------------------
    def beginTransmission(self, address: int) -> None:
        self._tx_addr = int(address) & 0x7F
        self._tx = []
        self._transmitting = True
        self.write_error = False

    def write(self, data: int | bytes | bytearray | list[int]) -> int:
        values = [data] if isinstance(data, int) else list(data)
        if not self._transmitting:
            return 0   # the core's slave-transmit path; a master-only emulation stores nothing
        for v in values:
            if len(self._tx) >= BUFFER_LENGTH:
                self.write_error = True   # the core's write(byte) returns 0; write(buf, n) still n
                return 0 if len(values) == 1 else len(values)
            self._tx.append(int(v) & 0xFF)
        return len(values)

    def getWriteError(self) -> int:
        return int(self.write_error)

    def endTransmission(self, send_stop: bool = True) -> int:
        self._transmitting = False
        status = self._transfer(self._tx_addr, self._tx, None, send_stop)
        self._tx = []
        return status

    # --- master receive ---------------------------------------------------------------------
    def requestFrom(self, address: int, quantity: int, send_stop: bool = True) -> int:
        quantity = max(0, min(BUFFER_LENGTH, int(quantity)))
        self._rx, self._rx_index = [], 0
        if quantity == 0:
            return 0
        got: list[int] = []
        self._transfer(int(address) & 0x7F, got, quantity, send_stop)
        self._rx = got
        return len(got)

    def available(self) -> int:
        return len(self._rx) - self._rx_index

    def read(self) -> int:
        if self._rx_index >= len(self._rx):
            return -1
        b = self._rx[self._rx_index]
        self._rx_index += 1
        return b

    def peek(self) -> int:
        return self._rx[self._rx_index] if self._rx_index < len(self._rx) else -1

    # --- internals --------------------------------------------------------------------------
    def _transfer(self, address: int, data: list[int], quantity: int | None, send_stop: bool) -> int:
        """One master transaction: write `data`, or (`quantity` given) read that many bytes
        into `data`."""
        uno = self.uno
        uno.output()
        uno.charge(TWI_CALL_NS)
        uno.sync()
        bus = self.bus
        if self._scl[0] != self.twbr:             # setClock() changed TWBR
            self._scl = (self.twbr, self.clock_hz)
        if bus.clock_hz != self._scl[1]:          # (another master may share the bus)
            bus.clock_hz = self._scl[1]
        cost = bus.start()
        if quantity is None:
            status, body_cost = self._write_bytes(address, data)
        else:
            status, body_cost = self._read_bytes(address, quantity, data)
        cost += body_cost
        if send_stop or status != 0:   # the core's TWI ISR sends STOP on any NACK
            cost += bus.stop()
            self._holding = False
        else:
            self._holding = True
        uno.charge(cost)
        return status

    def _write_bytes(self, address: int, data: list[int]) -> tuple[int, int]:
        ack, cost = self.bus.address(address, read=False)
        if not ack:
            return 2, cost
        for b in data:
            ack, c = self.bus.write(b)
            cost += c
            if not ack:
                return 3, cost
        return 0, cost

    def _read_bytes(self, address: int, quantity: int, out: list[int]) -> tuple[int, int]:
        ack, cost = self.bus.address(address, read=True)
        if not ack:
            return 2, cost
        for i in range(quantity):
            b, c = self.bus.read(ack=i < quantity - 1)
            out.append(b)
            cost += c
        return 0, cost

