"""Driver for the addressable pneumatic regulator (seed appendix D), over Firmata I2C.

The board is an I2C slave exposing a 32-byte register array (``../shared/specs/pic-regulator.md``):

=====  ====================  ==========================================================
index  name                  meaning
=====  ====================  ==========================================================
16     SETPOINT_HIGH         set point in ADRESH counts (127 ≈ atmospheric)
17     SETPOINT_LOW          low byte of the set point (stored, unused by the control law)
18     DESIRED_STATE         manual mode: 0 release, 1 hold, 2 inflate
19     PRESSURE_HIGH         latest ADRESH
20     PRESSURE_LOW          latest ADRESL & 0xC0
21     HALF_BAND             half the bang-bang deadband, ADRESH counts
22     OPERATION_MODE        0 automatic (servo), 1 manual
23     ONLY_SEND_PRESSURE    2019 firmware: 1 = every read starts at index 19
=====  ====================  ==========================================================

A write is ``[index, byte, byte…]`` stored from `index` on; a read returns bytes from the last index
written. A pressure read is "write [19], read 2" — one Firmata I2C read with register 19 — and the
reading is ``((hi << 8) | lo) >> 6`` (10 bits). Writes are kept to at most index + 2 bytes so they
never reach the pressure bytes (the firmware's known race).

The firmware cannot be read back reliably (the 2019 firmware answers every read from index 19), so
the driver remembers what it wrote (:attr:`Regulator.mode`, :attr:`state`, :attr:`half_band`,
:attr:`setpoint_counts`; None until written).

Presence: StandardFirmata never reports a NACK. Writes to an absent board vanish silently, and a
read yields "I2C: Too few bytes received" and a reply that is empty or padded (see
:class:`host.firmata.I2CReply`), so :meth:`Regulator.ensure_present` does a 2-byte pressure read
and raises :class:`NoDevice` when it comes back short.

Timing of streams. :class:`PressureStream` asks the board for a continuous read of register 19
(2 bytes) of each regulator; StandardFirmata performs all its continuous reads once per sampling
interval (``if (millis() - previousMillis > samplingInterval) previousMillis += samplingInterval``,
so the long-run period is exactly the interval). The k-th report of an address is therefore taken
at k × interval after the first one, and that is the timestamp a sample carries: the board's
cadence is the clock, the host never sleeps and never reads the wall clock for experiment time.
(Reports of several addresses within one tick are a few ms apart on the wire; they share the tick's
timestamp.) A `clock` callable may be handed in instead, e.g. for a bench whose timing comes from
elsewhere.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from enum import IntEnum
from typing import Callable, Iterable, Iterator, Sequence

from host.errors import FirmataError, NoDevice
from host.firmata import I2C_REPLY, MAX_I2C_QUERIES, Firmata, I2CReply, malformed_of
from host.units import ASDX_030PD, SensorTransfer, decode_pressure, to_kpa, kpa_to_psi
from host.streams import ReportStream


class Reg(IntEnum):
    SETPOINT_HIGH = 16
    SETPOINT_LOW = 17
    DESIRED_STATE = 18
    PRESSURE_HIGH = 19
    PRESSURE_LOW = 20
    HALF_BAND = 21
    OPERATION_MODE = 22
    ONLY_SEND_PRESSURE = 23


class Mode(IntEnum):
    AUTO = 0     # the board's bang-bang servo tracks SETPOINT_HIGH
    MANUAL = 1   # the board applies DESIRED_STATE


class State(IntEnum):
    RELEASE = 0  # SOL 1 (RC4) open: actuator → atmosphere
    HOLD = 1     # both valves closed
    INFLATE = 2  # SOL 2 (RC5) open: supply → actuator


_MODE_NAMES = {"auto": Mode.AUTO, "automatic": Mode.AUTO, "servo": Mode.AUTO, "manual": Mode.MANUAL}
_STATE_NAMES = {"release": State.RELEASE, "vent": State.RELEASE, "hold": State.HOLD,
                "inflate": State.INFLATE, "fill": State.INFLATE}

#: largest half band accepted: with set points inside the sensor's range (ADRESH 25..230), a half
#: band up to 25 counts can never wrap the firmware's 8-bit top/bottom arithmetic
MAX_HALF_BAND = 25
#: the half band of the paper's tests (2 bits = 4 kPa band)
PAPER_HALF_BAND = 2
#: default streaming interval (the lab's sample driver polled every 10 ms)
DEFAULT_INTERVAL_MS = 10
#: time one continuous 2-byte read costs the board per tick: a 12-byte I2C_REPLY at 57600 baud
#: (2.08 ms) plus ≈ 0.6 ms of I2C at 100 kHz; the interval must leave room for all of them
MS_PER_STREAMED_ADDRESS = 3


def parse_mode(value: str | int | Mode) -> Mode:
    if isinstance(value, str):
        try:
            return _MODE_NAMES[value.lower()]
        except KeyError:
            raise ValueError(f"unknown mode {value!r}; use auto or manual") from None
    return Mode(value)


def parse_state(value: str | int | State) -> State:
    if isinstance(value, str):
        try:
            return _STATE_NAMES[value.lower()]
        except KeyError:
            raise ValueError(f"unknown state {value!r}; use release, hold or inflate") from None
    return State(value)


def half_band_counts(value: float, unit: str = "counts", transfer: SensorTransfer = ASDX_030PD) -> int:
    """Validate a half band and convert it to ADRESH counts (kPa are rounded to the nearest count)."""
    u = unit.lower()
    if not (isinstance(value, (int, float)) and math.isfinite(value)):
        raise ValueError(f"half band must be a finite number, got {value!r}")
    if u == "counts":
        if value != int(value):
            raise ValueError(f"half band in counts must be a whole number, got {value:g}")
        counts = int(value)
    elif u in ("kpa", "psi"):
        counts = transfer.adresh_from_kpa_delta(to_kpa(value, u))
    else:
        raise ValueError(f"unknown unit {unit!r} for a half band; use counts or kPa")
    if not 0 <= counts <= MAX_HALF_BAND:
        kpa = MAX_HALF_BAND * transfer.kpa_per_adresh
        raise ValueError(f"half band must be 0..{MAX_HALF_BAND} counts (0..{kpa:.1f} kPa), got "
                         f"{counts} counts: wider bands wrap the firmware's 8-bit band arithmetic")
    return counts


def setpoint_counts(value: float, unit: str = "kPa", transfer: SensorTransfer = ASDX_030PD) -> int:
    """Validate a set point, refusing pressures the sensor cannot read, and convert it to the
    ADRESH count the firmware compares with (``host/units.py`` explains the rounding)."""
    u = unit.lower()
    if u == "counts":
        lo, hi = (transfer.adresh_from_kpa(p) for p in transfer.range_kpa)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value == int(value)
                and lo <= value <= hi):
            raise ValueError(f"set point in counts must be a whole number {lo}..{hi} "
                             f"(the sensor's range), got {value!r}")
        return int(value)
    kpa = transfer.check_kpa(to_kpa(value, u))
    return transfer.adresh_from_kpa(kpa)


def check_address(address: int) -> int:
    if isinstance(address, bool) or not isinstance(address, int) or not 1 <= address <= 127:
        raise ValueError(f"I2C address must be 1..127 (7-bit), got {address!r}")
    return address


def describe_address(address: int) -> str:
    return f"{address} (0x{address:02X})"


@dataclass(frozen=True)
class Reading:
    address: int
    counts10: int
    kpa: float

    @property
    def psi(self) -> float:
        return kpa_to_psi(self.kpa)

    @property
    def adresh(self) -> int:
        return self.counts10 >> 2


@dataclass(frozen=True)
class Sample:
    """One streamed reading: `t_s` from the board's cadence (tick × interval) or a handed-in clock."""
    t_s: float
    tick: int
    address: int
    counts10: int
    kpa: float


def _reading_from_reply(reply: I2CReply, address: int, transfer: SensorTransfer) -> int:
    if reply.short or len(reply.data) == 0:
        raise NoDevice(f"no device ACKs at I2C address {describe_address(address)}")
    if len(reply.data) < 2:
        raise FirmataError(f"I2C address {describe_address(address)} answered {len(reply.data)} "
                           "of 2 bytes")
    return decode_pressure(reply.data[0], reply.data[1])


class Regulator:
    """One regulator board at a 7-bit I2C address, reached through a :class:`Firmata` client."""

    def __init__(self, firmata: Firmata, address: int, *, transfer: SensorTransfer = ASDX_030PD):
        self.firmata = firmata
        self.address = check_address(address)
        self.transfer = transfer
        self.mode: Mode | None = None
        self.state: State | None = None
        self.half_band: int | None = None
        self.setpoint_counts: int | None = None
        self.setpoint_kpa: float | None = None

    def __repr__(self) -> str:
        return f"Regulator({self.firmata.name!r}, address={self.address})"

    # ----- raw registers

    def write_register(self, index: int, values: Iterable[int]) -> None:
        """Write ``[index, *values]``; refuses writes that would reach the pressure registers."""
        values = bytes(values)
        if not 0 <= index <= 31:
            raise ValueError(f"register index must be 0..31, got {index}")
        if {Reg.PRESSURE_HIGH, Reg.PRESSURE_LOW} & set(range(index, index + len(values))):
            raise ValueError(f"a write of {len(values)} byte(s) at index {index} would overwrite "
                             "PRESSURE_HIGH/LOW (index 19, 20)")
        self.firmata.i2c_write(self.address, bytes((index,)) + values)

    def read_registers(self, index: int, count: int) -> bytes:
        """Write ``[index]`` and read `count` bytes. (The 2019 firmware with ONLY_SEND_PRESSURE = 1
        answers from index 19 whatever `index` is.)"""
        reply = self.firmata.i2c_read_once(self.address, count, register=index)
        if reply.short or not reply.data:
            raise NoDevice(f"no device ACKs at I2C address {describe_address(self.address)}")
        return reply.data

    # ----- presence and pressure

    def read_counts10(self, timeout_s: float | None = None) -> int:
        """The 10-bit pressure reading (write [19], read 2)."""
        reply = self.firmata.i2c_read_once(self.address, 2, register=Reg.PRESSURE_HIGH, timeout_s=timeout_s)
        return _reading_from_reply(reply, self.address, self.transfer)

    def ensure_present(self, timeout_s: float | None = None) -> None:
        """Raise :class:`NoDevice` unless a 2-byte pressure read returns 2 bytes."""
        self.read_counts10(timeout_s)

    def read(self) -> Reading:
        c = self.read_counts10()
        return Reading(self.address, c, self.transfer.kpa_from_counts10(c))

    def read_pressure(self, unit: str = "kPa") -> float:
        """Pressure in "kPa", "psi" or "counts" (the 10-bit reading)."""
        r = self.read()
        u = unit.lower()
        if u == "kpa":
            return r.kpa
        if u == "psi":
            return r.psi
        if u == "counts":
            return r.counts10
        raise ValueError(f"unknown unit {unit!r}; use kPa, psi or counts")

    # ----- commands

    def set_mode(self, mode: str | int | Mode) -> Mode:
        m = parse_mode(mode)
        self.write_register(Reg.OPERATION_MODE, (int(m),))
        self.mode = m
        return m

    def set_state(self, state: str | int | State) -> State:
        """DESIRED_STATE; the board applies it only in manual mode."""
        s = parse_state(state)
        self.write_register(Reg.DESIRED_STATE, (int(s),))
        self.state = s
        return s

    def half_band_counts_for(self, value: float, unit: str = "counts") -> int:
        return half_band_counts(value, unit, self.transfer)

    def set_half_band(self, value: float, unit: str = "counts") -> int:
        counts = self.half_band_counts_for(value, unit)
        self.write_register(Reg.HALF_BAND, (counts,))
        self.half_band = counts
        return counts

    def setpoint_counts_for(self, value: float, unit: str = "kPa") -> int:
        return setpoint_counts(value, unit, self.transfer)

    def set_setpoint(self, value: float, unit: str = "kPa") -> int:
        """Write SETPOINT_HIGH (and SETPOINT_LOW); returns the ADRESH count written.

        Out-of-range pressures raise ValueError before anything is sent.
        """
        counts = self.setpoint_counts_for(value, unit)
        if unit.lower() == "counts":
            kpa = self.transfer.kpa_from_adresh(counts)
            low = 0
        else:
            kpa = to_kpa(value, unit)
            low = (self.transfer.counts10_from_kpa(kpa) & 0x3) << 6  # same layout as PRESSURE_LOW
        self.write_register(Reg.SETPOINT_HIGH, (counts, low))
        self.setpoint_counts, self.setpoint_kpa = counts, kpa
        return counts

    # ----- streaming

    def stream(self, interval_ms: int = DEFAULT_INTERVAL_MS, *,
               clock: Callable[[], float] | None = None) -> "PressureStream":
        return PressureStream(self.firmata, [self.address], interval_ms, transfer=self.transfer,
                              clock=clock)


class PressureStream(ReportStream):
    """Continuous pressure reads of one or more regulators, timed by the board's cadence.

    Use as a context manager (the continuous reads are stopped on exit)::

        with PressureStream(board, [38, 39], interval_ms=10) as s:
            for sample in s.run_for(5.0):
                ...
    """

    def __init__(self, firmata: Firmata, addresses: Sequence[int], interval_ms: int = DEFAULT_INTERVAL_MS,
                 *, transfer: SensorTransfer = ASDX_030PD, clock: Callable[[], float] | None = None,
                 timeout_s: float | None = None):
        addresses = [check_address(a) for a in addresses]
        if not addresses:
            raise ValueError("no addresses to stream")
        if len(set(addresses)) != len(addresses):
            raise ValueError("an address is listed twice")
        if len(addresses) > MAX_I2C_QUERIES:
            raise ValueError(f"at most {MAX_I2C_QUERIES} addresses can be streamed at once "
                             "(StandardFirmata's MAX_QUERIES)")
        check_interval(interval_ms, len(addresses))
        self.firmata = firmata
        self.addresses = list(addresses)
        self.interval_ms = interval_ms
        self.interval_s = interval_ms / 1000.0
        self.transfer = transfer
        self.clock = clock
        self.timeout_s = timeout_s
        self.tick = -1
        self._seen: set[int] = set()
        self._pending: deque[Sample] = deque()
        self._started = False

    # ----- lifecycle

    def start(self) -> "PressureStream":
        fm = self.firmata
        fm.set_sampling_interval(self.interval_ms)
        wanted = set(self.addresses)
        fm.discard(lambda m: isinstance(m, I2CReply) and m.address in wanted)
        for a in self.addresses:
            fm.i2c_read_continuous(a, 2, register=Reg.PRESSURE_HIGH)
        self._started = True
        return self

    def stop(self) -> None:
        if self._started:
            self._started = False
            for a in self.addresses:
                self.firmata.i2c_stop_reading(a)


    # ----- samples


    def now_s(self) -> float:
        """The stream's notion of "now": the handed-in clock, else the latest report's cadence time."""
        return self.clock() if self.clock is not None else self.t_s

    def _read(self) -> Sample:
        wanted = set(self.addresses)
        reply = self.firmata.wait_for(
            lambda m: isinstance(m, I2CReply) and m.address in wanted, self.timeout_s,
            "continuous I2C report", fail=malformed_of(I2C_REPLY, "malformed I2C_REPLY"))
        assert isinstance(reply, I2CReply)
        if self.tick < 0 or reply.address in self._seen:  # a new tick of the board's sampling loop
            self.tick += 1
            self._seen = set()
        self._seen.add(reply.address)
        counts = _reading_from_reply(reply, reply.address, self.transfer)
        t = self.clock() if self.clock is not None else self.tick * self.interval_s
        return Sample(t, self.tick, reply.address, counts, self.transfer.kpa_from_counts10(counts))

    def run_for(self, seconds: float) -> list[Sample]:
        """The samples of :meth:`iter_for`, as a list."""
        return list(self.iter_for(seconds))

    def iter_for(self, seconds: float) -> Iterator[Sample]:
        """Samples, each as it arrives, until the cadence has advanced by `seconds` (⌈seconds /
        interval⌉ ticks past the latest tick received; from tick 0 if nothing was received yet).
        Ends as soon as every address has reported for the last tick, so the caller acts right
        after it."""
        if self.tick < 0:
            yield self.next()
        end_tick = self.tick + max(1, math.ceil(seconds / self.interval_s - 1e-9))
        everyone = set(self.addresses)
        while True:
            s = self.next()
            if s.tick > end_tick:  # a report of the tick after: leave it for the next caller
                self._pending.appendleft(s)
                return
            yield s
            if s.tick == end_tick and self._seen >= everyone and not self._pending:
                return


def check_interval(interval_ms: int, n_addresses: int = 1) -> int:
    """Refuse sampling intervals the board cannot keep with `n_addresses` continuous reads."""
    if isinstance(interval_ms, bool) or not isinstance(interval_ms, int) or not 1 <= interval_ms <= 0x3FFF:
        raise ValueError(f"sampling interval must be a whole number of ms, 1..16383, got {interval_ms!r}")
    need = MS_PER_STREAMED_ADDRESS * n_addresses
    if interval_ms < need:
        raise ValueError(f"a {interval_ms} ms interval is too short for {n_addresses} streamed "
                         f"regulator(s): each report costs the board ≈ {MS_PER_STREAMED_ADDRESS} ms "
                         f"(use at least {need} ms)")
    return interval_ms
