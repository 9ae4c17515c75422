"""Driver for the capacitive strain-sensor boards of the robotic skins (seed 6.3.1, 7.2.2, 7.3.1, 8.4.1),
over Firmata I2C.

Each soft capacitive sensor has its own small PIC board on the skin's I2C bus
(``../shared/specs/capacitive-board.md``). The board counts MCU instruction cycles (IC) while its
sensor charges and discharges; the count is a proxy for capacitance and, after the per-sensor fit of
7.3.1 (``IC = a0·l + a1``, ``host/skin_calibration.py``), for the sensor's length.

=====================  =====================================================================
wire format            the master reads 2 bytes (no register); the board answers its previous
                       completed count, big-endian: ``count = hi·256 + lo`` (lab driver
                       ``cap_sensor_driver.ino``)
65535                  the 16-bit counter saturated: the reading says only "at least this much";
                       rejected (:data:`SATURATED`)
a NACK                 StandardFirmata sends "I2C: Too few bytes received" and a short reply:
                       :class:`host.errors.NoDevice` naming the sensor ("vertical sensor 2 of
                       skin 1 (capacitive board at I2C address 21 (0x15)) does not answer")
=====================  =====================================================================

Filtering (7.2.2): every accepted raw count updates an exponential filter
``s_f,t = α·s_r,t + (1 − α)·s_f,t−1`` with α = 0.8 (:class:`ExpFilter`). Readings that cannot be
trusted are *rejected* before the filter and never reach an estimator: a saturated count, a zero
count (a board that has not completed a measurement since it was reset), and an *implausible jump*:
a raw count further than `max_jump_ic` from the filtered value. A genuine fast change (a pressure
step) can exceed that too, so :data:`CONFIRM_JUMPS` consecutive rejected counts that agree with
each other (within `max_jump_ic`) are taken as the new level and re-seed the filter; an isolated
glitch never is.

Reading a set of boards: :class:`CapStream`. Its timing is a decision this module documents:

- The boards measure when asked: a read returns the last completed count and starts the next
  measurement, which takes count / 8 MHz (≈ 2.5–4 ms at a skin's working lengths, up to 8.2 ms at
  saturation). Measurements that overlap in time couple the sensors (8.4.1: "there is coupling
  between sensors if they are read as fast as possible, putting a delay in reading sensors, such
  as 10 ms, makes this coupling vanish").
- Firmata's continuous I2C reads are therefore not used for the boards: StandardFirmata performs
  all its continuous queries back to back in one sampling tick (≤ 2 ms apart, inside one
  measurement time), which is exactly the overlap of 8.4.1; and two skins have 12 boards, more than
  StandardFirmata's 8 continuous queries (``MAX_QUERIES``).
- Instead the stream keeps ONE continuous read going as a *metronome*: the pressure register of a
  regulator on the same bus, reported once per sampling interval (the *slot*, 10 ms by default).
  After each metronome report the host sends one read-once request, so consecutive board reads are
  one slot apart, timed by the board's own sampling clock; the host never sleeps. A *frame* is a
  fixed number of slots (100 ms / slot: the 10 Hz of 7.4.2): first one slot per capacitive board,
  then slots that read the other regulators' pressures, as many as fit. One skin: 6 board slots +
  4 regulator slots of 10 ms = 100 ms. Two skins: 12 board slots (interleaved skin 1, skin 2, …,
  so boards of one skin are 16 ms apart) of 8 ms = 96 ms frames, the regulator pressures coming
  only from the metronome (the regulators servo on board; control does not need them).
- Writes (set points) are queued and sent at most :data:`WRITES_PER_SLOT` per slot, so a burst of
  eight set points never overruns the Uno's 64-byte serial receive buffer.
- Time is the metronome's tick count × slot: the k-th report is at k × slot of the board's cadence.
- Age of a reading: a read returns the measurement that the *previous* read of that board started,
  so in a stream every count is one frame (100 ms) old, as with the lab's driver that read each
  board once per loop. Reading each board twice per frame would halve the frame rate's worth of
  boards a skin can have and is not done.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Sequence

from host.errors import FirmataError, FirmataTimeout, NoDevice
from host.firmata import I2C_REPLY, Firmata, I2CReply, malformed_of
from host.regulator import Reg, check_address, describe_address
from host.streams import ReportStream
from host.units import ASDX_030PD, decode_pressure, kpa_to_psi

#: a count the 16-bit counter reached without finishing: rejected
SATURATED = 0xFFFF
#: exponential filter decay rate of 7.2.2
ALPHA = 0.8
#: default largest plausible change of a raw count against the filtered value (≈ 25 mm of sensor
#: at the 152–228 IC/mm of Tables C.4–C.5; a 10 Hz frame never moves a sensor that far)
MAX_JUMP_IC = 5000
#: consecutive agreeing "implausible" counts that are accepted as a new level
CONFIRM_JUMPS = 3
#: instruction cycles per second of the boards' PIC16F1825 at 32 MHz
IC_PER_S = 8_000_000
#: the stream's default slot (Firmata sampling interval) and frame length
SLOT_MS = 10
FRAME_MS = 100
#: queued writes sent per slot (an 11-byte I2C write each)
WRITES_PER_SLOT = 2
#: smallest slot the stream accepts: a metronome report and a board reply (23 bytes at 57600 baud,
#: 4 ms) plus the request's way there must fit in one slot
MIN_SLOT_MS = 6


def decode_count(hi: int, lo: int) -> int:
    """The board's two bytes, big-endian."""
    return ((hi & 0xFF) << 8) | (lo & 0xFF)


def measurement_s(count: int) -> float:
    """How long the board's measurement of `count` instruction cycles takes (8 M IC per second)."""
    return count / IC_PER_S


class ExpFilter:
    """s_f,t = α·s_r,t + (1 − α)·s_f,t−1 (7.2.2); the first value seeds the filter."""

    def __init__(self, alpha: float = ALPHA):
        if not (0 < alpha <= 1):
            raise ValueError(f"filter decay rate α must be in (0, 1], got {alpha!r}")
        self.alpha = float(alpha)
        self.value: float | None = None

    def reset(self, value: float | None = None) -> None:
        self.value = None if value is None else float(value)

    def update(self, raw: float) -> float:
        if self.value is None:
            self.value = float(raw)
        else:
            self.value = self.alpha * float(raw) + (1.0 - self.alpha) * self.value
        return self.value


@dataclass(frozen=True)
class CapReading:
    """One read of one board. `filtered` is None when the reading was rejected (`status` says why)."""
    address: int
    raw: int | None          # None: nothing answered
    filtered: float | None
    status: str              # "ok", "saturated", "zero", "jump", "no answer"

    @property
    def ok(self) -> bool:
        return self.status == "ok"


class CapSensor:
    """One capacitive board: its address, a name for messages, the exponential filter and the
    plausibility checks (module docstring)."""

    def __init__(self, firmata: Firmata, address: int, name: str | None = None, *,
                 alpha: float = ALPHA, max_jump_ic: float = MAX_JUMP_IC, confirm: int = CONFIRM_JUMPS):
        self.firmata = firmata
        self.address = check_address(address)
        self.name = name or f"capacitive sensor at I2C address {address}"
        self.filter = ExpFilter(alpha)
        if not max_jump_ic > 0:
            raise ValueError(f"largest plausible jump must be positive, got {max_jump_ic!r}")
        self.max_jump_ic = float(max_jump_ic)
        self.confirm = int(confirm)
        self._suspects: list[int] = []
        #: consecutive reads that got no answer
        self.missed = 0
        self.last: CapReading | None = None

    def __repr__(self) -> str:
        return f"CapSensor({self.name!r}, address={self.address})"

    @property
    def label(self) -> str:
        return f"{self.name} (capacitive board at I2C address {describe_address(self.address)})"

    def no_answer(self) -> NoDevice:
        return NoDevice(f"{self.label} does not answer")

    # ----- the wire

    def decode_reply(self, reply: I2CReply) -> int:
        if reply.short or len(reply.data) == 0:
            raise self.no_answer()
        if len(reply.data) < 2:
            raise FirmataError(f"{self.label} answered {len(reply.data)} of 2 bytes")
        return decode_count(reply.data[0], reply.data[1])

    def read_raw(self, timeout_s: float | None = None) -> int:
        """One 2-byte read: the board's previous completed count (raises NoDevice on a NACK)."""
        reply = self.firmata.i2c_read_once(self.address, 2, timeout_s=timeout_s)
        return self.decode_reply(reply)

    def ensure_present(self) -> None:
        self.read_raw()

    # ----- checks and filter

    def reset(self) -> None:
        self.filter.reset()
        self._suspects = []
        self.missed = 0
        self.last = None

    def accept(self, raw: int | None) -> CapReading:
        """Check one raw count (None: the board did not answer) and fold it into the filter."""
        if raw is None:
            self.missed += 1
            r = CapReading(self.address, None, None, "no answer")
        else:
            self.missed = 0
            r = self._check(int(raw))
        self.last = r
        return r

    def _check(self, raw: int) -> CapReading:
        if raw >= SATURATED:
            return CapReading(self.address, raw, None, "saturated")
        if raw <= 0:
            return CapReading(self.address, raw, None, "zero")
        f = self.filter.value
        if f is not None and abs(raw - f) > self.max_jump_ic:
            s = self._suspects
            if s and abs(raw - s[-1]) > self.max_jump_ic:
                s.clear()
            s.append(raw)
            if len(s) < self.confirm:
                return CapReading(self.address, raw, None, "jump")
            # a new level, confirmed: re-seed the filter on it
            self.filter.reset(sum(s) / len(s))
            s.clear()
            return CapReading(self.address, raw, self.filter.value, "ok")
        self._suspects = []
        return CapReading(self.address, raw, self.filter.update(raw), "ok")

    def read(self) -> CapReading:
        """Read once and filter; a NACK raises NoDevice, a rejected count comes back with `ok` False."""
        return self.accept(self.read_raw())


# ---------------------------------------------------------------------------------------------
# the stream


@dataclass
class Frame:
    """One pass over the boards. `t_s`: cadence time of the frame's first slot."""
    t_s: float
    index: int
    readings: dict[int, CapReading] = field(default_factory=dict)     # by board address
    pressures_psi: dict[int, float] = field(default_factory=dict)     # by regulator address

    def filtered(self, address: int) -> float | None:
        r = self.readings.get(address)
        return None if r is None or not r.ok else r.filtered

    @property
    def missing(self) -> list[int]:
        return [a for a, r in self.readings.items() if r.status == "no answer"]


def interleave(groups: Sequence[Sequence[int]]) -> list[int]:
    """Board addresses of several skins in the order a, b, a, b, … (so one skin's boards are read
    as far apart as possible)."""
    out: list[int] = []
    longest = max((len(g) for g in groups), default=0)
    for i in range(longest):
        for g in groups:
            if i < len(g):
                out.append(g[i])
    return out


def plan_slots(n_boards: int, frame_ms: int = FRAME_MS, slot_ms: int | None = None) -> tuple[int, int]:
    """(slot_ms, slots per frame): 10 ms slots when the boards fit, else the frame shared evenly."""
    if n_boards < 1:
        raise ValueError("no capacitive boards to read")
    if slot_ms is None:
        slot_ms = SLOT_MS if n_boards * SLOT_MS <= frame_ms else frame_ms // n_boards
    if not isinstance(slot_ms, int) or slot_ms < MIN_SLOT_MS:
        raise ValueError(f"{n_boards} capacitive boards do not fit a {frame_ms} ms frame: a slot needs at "
                         f"least {MIN_SLOT_MS} ms (a metronome report and a board reply on the serial line)")
    slots = max(n_boards, frame_ms // slot_ms)
    return slot_ms, slots


class CapStream(ReportStream):
    """Staggered reads of a set of capacitive boards, paced by a metronome (module docstring).

    `sensors` are read in the given order, one per slot; `regulators` (addresses) fill the slots
    left in a frame with pressure reads; `metronome` is a regulator address whose pressure register
    is read continuously (its pressure is in every frame). Use as a context manager::

        with CapStream(board, sensors, metronome=10, regulators=[11, 12, 13]) as s:
            frame = s.next_frame()
    """

    def __init__(self, firmata: Firmata, sensors: Sequence[CapSensor], *, metronome: int,
                 regulators: Sequence[int] = (), frame_ms: int = FRAME_MS, slot_ms: int | None = None,
                 timeout_s: float | None = None, on_missing: str = "raise"):
        if not sensors:
            raise ValueError("no capacitive boards to read")
        addrs = [s.address for s in sensors]
        if len(set(addrs)) != len(addrs):
            raise ValueError("a capacitive board is listed twice")
        self.firmata = firmata
        self.sensors = list(sensors)
        self.metronome = check_address(metronome)
        self.slot_ms, self.slots = plan_slots(len(self.sensors), frame_ms, slot_ms)
        self.interval_s = self.slot_ms / 1000.0
        self.frame_s = self.slots * self.interval_s
        regs = [check_address(a) for a in regulators if a != self.metronome]
        self.regulators = regs
        # pressure slots: the regulators round-robin over frames, as many per frame as fit
        self.pressure_slots = self.slots - len(self.sensors)
        self._reg_next = 0
        if on_missing not in ("raise", "report"):
            raise ValueError("on_missing is 'raise' or 'report'")
        self.on_missing = on_missing
        self.timeout_s = timeout_s if timeout_s is not None else max(1.0, 20 * self.frame_s)
        self.tick = -1
        self.frame_index = -1
        self._pending: deque = deque()
        self._writes: dict[tuple[int, int], Callable[[], None]] = {}
        self._started = False
        self.metronome_psi = math.nan
        self.pressures_psi: dict[int, float] = {}

    # ----- lifecycle

    def start(self) -> "CapStream":
        fm = self.firmata
        fm.set_sampling_interval(self.slot_ms)
        fm.discard(lambda m: isinstance(m, I2CReply) and m.address == self.metronome)
        fm.i2c_read_continuous(self.metronome, 2, register=Reg.PRESSURE_HIGH)
        self._started = True
        return self

    def stop(self) -> None:
        """Stop the metronome, then send the writes still queued (the board is idle by then)."""
        if self._started:
            self._started = False
            try:
                self.firmata.i2c_stop_reading(self.metronome)
            finally:
                self.flush_writes()

    # ----- writes

    def queue_write(self, key: tuple[int, int], send: Callable[[], None]) -> None:
        """Queue `send` (an I2C write); a later write with the same key replaces it."""
        self._writes.pop(key, None)
        self._writes[key] = send

    def flush_writes(self, limit: int | None = None) -> int:
        n = 0
        while self._writes and (limit is None or n < limit):
            key = next(iter(self._writes))
            self._writes.pop(key)()
            n += 1
        return n

    @property
    def writes_pending(self) -> int:
        return len(self._writes)

    # ----- slots

    def _metronome_report(self) -> I2CReply:
        try:
            reply = self.firmata.wait_for(
                lambda m: isinstance(m, I2CReply) and m.address == self.metronome, self.timeout_s,
                "metronome report", fail=malformed_of(I2C_REPLY, "malformed I2C_REPLY"))
        except FirmataTimeout:
            raise FirmataTimeout(f"no continuous I2C report from the regulator at "
                                 f"{describe_address(self.metronome)} within {self.timeout_s:g} s: "
                                 "the board stopped sampling") from None
        self.tick += 1
        if not reply.short and len(reply.data) >= 2:
            self.metronome_psi = kpa_to_psi(ASDX_030PD.kpa_from_counts10(decode_pressure(*reply.data[:2])))
        else:
            self.metronome_psi = math.nan
        return reply  # type: ignore[return-value]

    def _slot(self) -> None:
        """Wait for the next metronome tick, then send up to WRITES_PER_SLOT queued writes."""
        self._metronome_report()
        self.flush_writes(WRITES_PER_SLOT)

    def _read_board(self, sensor: CapSensor) -> CapReading:
        reply = self.firmata.i2c_read_once(sensor.address, 2, timeout_s=self.timeout_s)
        if reply.short or len(reply.data) == 0:
            r = sensor.accept(None)
            if self.on_missing == "raise":
                raise sensor.no_answer()
            return r
        return sensor.accept(sensor.decode_reply(reply))

    def _read_pressure(self, address: int) -> float:
        reply = self.firmata.i2c_read_once(address, 2, register=Reg.PRESSURE_HIGH, timeout_s=self.timeout_s)
        if reply.short or len(reply.data) < 2:
            return math.nan
        return kpa_to_psi(ASDX_030PD.kpa_from_counts10(decode_pressure(reply.data[0], reply.data[1])))

    def _read(self) -> Frame:
        self.frame_index += 1
        frame: Frame | None = None
        for s in self.sensors:
            self._slot()
            if frame is None:
                frame = Frame(self.tick * self.interval_s, self.frame_index)
            frame.readings[s.address] = self._read_board(s)
        assert frame is not None
        for _ in range(self.pressure_slots):
            self._slot()
            if self.regulators:
                a = self.regulators[self._reg_next % len(self.regulators)]
                self._reg_next += 1
                self.pressures_psi[a] = self._read_pressure(a)
        self.pressures_psi[self.metronome] = self.metronome_psi
        frame.pressures_psi = dict(self.pressures_psi)
        return frame

    def next_frame(self) -> Frame:
        return self.next()



__all__ = ["ALPHA", "CONFIRM_JUMPS", "CapReading", "CapSensor", "CapStream", "ExpFilter", "Frame",
           "MAX_JUMP_IC", "SATURATED", "decode_count", "interleave", "measurement_s",
           "plan_slots"]
