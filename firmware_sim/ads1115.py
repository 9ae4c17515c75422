"""TI ADS1115: 16-bit, 4-input delta-sigma ADC with PGA, digital comparator and ALERT/RDY pin.

Follows `../shared/specs/devices.md` ("TI ADS1115") and the TI datasheet SBAS444 (ADS1113/4/5; section
numbers below are those of revision E, Dec 2024, whose noise table is Table 6-1; revision D calls the same
table "Table 1" and its ENOB companion "Table 2").

The chip on the I2C bus
-----------------------
- Address by the ADDR pin: GND 0x48, VDD 0x49, SDA 0x4A, SCL 0x4B (Table 7-2), or an explicit address.
- A write's first byte is the Address Pointer register; P[1:0] select the register (`REGISTERS`). The next two
  bytes are the register's MSB and LSB; the register is written when the LSB arrives (7.5.2.1). The pointer
  persists across transactions, so a read returns the register the last pointer write selected (7.5.3).
- Every byte is ACKed: the datasheet's write timing (Figure 7-10) shows the ADS111x acknowledging every byte
  and describes no NACK. Choices where the datasheet is silent, all logged as misuse:
  * pointer bits 7..2 must be 0 ("always write 000000b", Table 8-1). A pointer byte with any of them set is
    ACKed and *ignored*: the pointer keeps its old value and the rest of the transaction's bytes are ACKed
    and discarded.
  * bytes after the LSB are ACKed and discarded; a write that ends after the MSB stores nothing.
  * the Conversion register is read-only; a write to it is discarded.
- A read returns the selected register MSB first. The 16-bit word is latched when the chip is addressed for
  the read; a master that clocks more than two bytes gets the same word again (MSB, LSB, MSB, LSB, ...), the
  behaviour commonly reported for the part (the datasheet only shows two-byte reads).
- General call (7.5.1.2, 7.4.1): address 0x00 followed by 0x06 resets every register, aborts a conversion and
  powers the chip down, as at power-up; the pointer goes back to 00 (Conversion). Other general-call
  commands (e.g. 0x04, "write programmable part of address") are ACKed and ignored with a warning. Written to
  the chip's own address, 0x06 is an invalid pointer byte (bit 2 is reserved) and falls under the pointer rule.

Conversions
-----------
- MUX: the 8 input pairs of Table 8-3 (`MUX_INPUTS`); single-ended inputs are measured against GND.
- Every input pin is limited to GND - 0.3 V ... VDD + 0.3 V whatever the PGA (Equation 3; beyond that the ESD
  diodes conduct): a source voltage beyond a rail is clamped to it before the difference is taken. VDD is a
  constructor parameter (`vdd_v`, default 5.0 V). With VDD = 5 V and FSR = +-6.144 V a full-scale code cannot
  be reached, as the datasheet says (7.3.3).
- PGA: +-6.144, +-4.096, +-2.048, +-1.024, +-0.512, +-0.256 V (codes 101-111 all +-0.256 V); LSB = FSR/32768.
  Code = round-half-up(V / LSB), clipped to 0x7FFF / 0x8000 (7.5.4; the table there fixes the codes at 0 and
  +-FS/2^15 but not where the transitions lie: a mid-tread quantiser is the choice).
- A conversion's input is the differential voltage sampled at the conversion's midpoint (a delta-sigma
  converter with a single-cycle-settling filter averages over the conversion; the midpoint is the centre of
  that window and exact for inputs linear over one conversion). Noise is added to it before quantisation.
- Noise: Gaussian, input-referred, from the chip's own generator. Table 6-1 gives, per FSR and data rate, the
  noise in uVrms and (uVpp). Its rms column is exactly one LSB everywhere: noise below one LSB is reported as
  one LSB after quantisation, so using it as the analog sigma would give six times the table's peak-to-peak
  at low rates. The analog sigma is therefore uVpp / 6.6 (the usual Gaussian peak-to-peak over rms), which
  reproduces both columns: at 8..128 SPS codes rarely leave one value, at 860 SPS they spread over a few
  LSBs. `NOISE_TABLE_UV` holds the table as printed (VDD = 3.3 V; used at every VDD). The noise of
  conversion n (counted from construction) is the n-th draw of one stream, so a result does not depend on
  when the host happened to look.
- Data rate: 8 ... 860 SPS; conversion time 1/DR (7.3.6). The oscillator of each part is off by a rate error
  drawn once, uniformly within +-10 % (Electrical Characteristics, "data rate variation": the variation of
  the rate, not of its period), from the chip's generator, so the part converts at DR (1 + error) and every
  conversion takes 1 / (DR (1 + error)), rounded to the nanosecond.
- Single-shot (MODE = 1, power-down): writing OS = 1 in power-down starts one conversion after a 25 us
  power-up (7.4.2.1); the result is in the Conversion register at the end of the conversion and the chip
  powers down again. OS reads 0 from the write (the power-up counts as converting: a driver polling OS can
  never see "idle" before the result exists) until the result is there, then 1. OS = 1 written while a
  conversion is running has no effect (Table 8-3).
- Continuous (MODE = 0): conversions back to back, each result placed in the Conversion register at its
  end. Entered from power-down, the first conversion starts after the 25 us power-up (assumed to be the same
  as for single-shot; the datasheet gives it only there). A Config write lets the running conversion finish
  with the old MUX/PGA/DR and starts the next one, with the new settings, at its end (7.4.2.2); writing
  MODE = 1 lets it finish and then powers down. OS reads 0 throughout: the chip is always converting
  (Table 8-3, read literally).
- Comparator and thresholds are evaluated at the end of each conversion with the settings in force at that
  instant (a write to them does not re-evaluate the last result).

Comparator and ALERT/RDY (7.3.7 - 7.3.9)
----------------------------------------
- Traditional: asserts when a conversion > Hi_thresh, de-asserts when a conversion < Lo_thresh. Window:
  asserts when a conversion > Hi_thresh or < Lo_thresh, de-asserts when one is back inside [Lo, Hi].
  Thresholds are two's complement and compared with the code (the datasheet warns they must be rewritten
  when the PGA changes: nothing rescales them).
- COMP_QUE 00/01/10: assert only after 1, 2 or 4 *consecutive* conversions beyond the threshold (a counter
  saturating at that number, reset by any conversion that is not beyond). De-assertion is immediate.
  COMP_QUE 11: comparator disabled, the pin high-impedance: it reads as pulled up (high); the counter and
  the assertion are cleared when it is written.
- COMP_LAT = 1: an assertion holds until the Conversion register is read (cleared when its first byte is
  clocked out) or an SMBus alert response (unmodelled, below). The counter is not cleared by the read, so
  "if conversion data exceed the threshold values after being cleared, the pin reasserts" at the next
  conversion beyond the threshold.
- COMP_POL: 0 active low, 1 active high. `alert_level(t)` gives the pin level, True = high.
- Conversion-ready mode (Hi_thresh MSB = 1, Lo_thresh MSB = 0, COMP_QUE != 11): COMP_MODE/COMP_LAT do
  nothing; in continuous mode the pin asserts for 8 us at the end of each conversion; in single-shot mode
  it "outputs the OS bit" (8.1.4): asserted while the chip is idle, de-asserted from the start of a
  conversion, asserting again at its end ("asserts low at the end of a conversion if COMP_POL = 0", 7.3.8).
  Scope captures reported for the part agree once a polarity bug in the library used is accounted for
  (RobTillaart/ADS1X15 issues 76 and 80, adafruit/Adafruit_ADS1X15 issue 98).
  Which shape applies is decided by the MODE bit at the instant.

Time and cost
-------------
The chip is built with the simulator and an input source `source(t_ns) -> (AIN0, AIN1, AIN2, AIN3)` in
volts, supplied by the rig's wiring (the chip never imports a plant). Conversions are computed lazily: each
bus hook first brings the chip up to `sim.now`, taking every conversion that completed since in order, so the
comparator's queue and latch are exact without an event per conversion. Only conversions whose code can
matter call `source`: every conversion while the comparator is live, the last `COMP_QUE` ones once a latched
assertion holds, and otherwise only the last (evaluated at the next bus touch). `source` is therefore called
for past instants - as far back as the last bus touch - in non-decreasing order.
When the wiring sets `on_alert(level, t_ns)`, the chip schedules simulator events at the instants its pin can
change (conversion ends, ready-pulse ends) and calls the listener at exactly those virtual times, with
`sim.now == t_ns`; while the pin cannot change (high-impedance, or latched) it schedules nothing.

Not modelled
------------
Offset, gain error, INL and their drifts; the input impedance and what an overdriven input does to the
other channels (the clamp above is the whole model); the reference and oscillator drift with temperature
(the rate error is fixed per part); the SMBus alert response and the I2C bus timeout of 25 ms and
high-speed mode (`UNMODELLED`: touching one logs a warning naming it); the byte-level timing inside one
transaction (the bus does not advance the clock inside it, so a register write takes effect at the
transaction's start instant); power-supply current.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from bus.clock import Event, S, US
from bus.i2c import I2CTarget

log = logging.getLogger(__name__)


# --- register map (SBAS444 section 8) ------------------------------------------------------------------

@dataclass(frozen=True)
class Register:
    name: str
    pointer: int
    width: int
    access: str
    reset: int
    meaning: str


REGISTERS = (
    Register("Conversion", 0b00, 16, "r", 0x0000, "last conversion result, two's complement (8.1.2)"),
    Register("Config", 0b01, 16, "rw", 0x8583, "OS, MUX, PGA, MODE, DR and comparator fields (8.1.3)"),
    Register("Lo_thresh", 0b10, 16, "rw", 0x8000, "comparator low threshold, two's complement (8.1.4)"),
    Register("Hi_thresh", 0b11, 16, "rw", 0x7FFF, "comparator high threshold, two's complement (8.1.4)"),
)
REG = {r.name: r for r in REGISTERS}
CONVERSION, CONFIG, LO_THRESH, HI_THRESH = (r.pointer for r in REGISTERS)

#: Address Pointer register (8.1.1): bits 7..2 reserved, "always write 000000b"
POINTER_RESERVED_MASK = 0b1111_1100
#: general-call second byte: software reset (7.5.1.2)
GENERAL_CALL_RESET = 0x06


@dataclass(frozen=True)
class Field:
    name: str
    msb: int
    lsb: int
    reset: int
    meaning: str

    @property
    def mask(self) -> int:
        return ((1 << (self.msb - self.lsb + 1)) - 1) << self.lsb

    def get(self, word: int) -> int:
        return (word & self.mask) >> self.lsb


#: Config register fields (Figure 8-5, Table 8-3)
CONFIG_FIELDS = (
    Field("OS", 15, 15, 0b1, "write 1: start a single conversion (power-down only); read 0 converting, 1 idle"),
    Field("MUX", 14, 12, 0b000, "input pair, see MUX_INPUTS"),
    Field("PGA", 11, 9, 0b010, "full-scale range, see PGA_FSR_V"),
    Field("MODE", 8, 8, 0b1, "0 continuous conversion, 1 single-shot / power-down"),
    Field("DR", 7, 5, 0b100, "data rate, see DATA_RATES_SPS"),
    Field("COMP_MODE", 4, 4, 0b0, "0 traditional comparator, 1 window comparator"),
    Field("COMP_POL", 3, 3, 0b0, "ALERT/RDY polarity: 0 active low, 1 active high"),
    Field("COMP_LAT", 2, 2, 0b0, "0 non-latching, 1 latching (cleared by a Conversion read)"),
    Field("COMP_QUE", 1, 0, 0b11, "assert after 1 (00), 2 (01), 4 (10) conversions; 11 disabled, pin Hi-Z"),
)
FIELD = {f.name: f for f in CONFIG_FIELDS}
_OS, _MUX, _PGA, _MODE, _DR = (FIELD[n] for n in ("OS", "MUX", "PGA", "MODE", "DR"))
_CMODE, _CPOL, _CLAT, _CQUE = (FIELD[n] for n in ("COMP_MODE", "COMP_POL", "COMP_LAT", "COMP_QUE"))

#: MUX code -> (AINp, AINn); None is GND (Table 8-3)
MUX_INPUTS = {0b000: (0, 1), 0b001: (0, 3), 0b010: (1, 3), 0b011: (2, 3),
              0b100: (0, None), 0b101: (1, None), 0b110: (2, None), 0b111: (3, None)}
#: PGA code -> full-scale range in volts (Table 8-3; 101-111 all +-0.256 V)
PGA_FSR_V = (6.144, 4.096, 2.048, 1.024, 0.512, 0.256, 0.256, 0.256)
#: DR code -> nominal data rate (Table 8-3)
DATA_RATES_SPS = (8, 16, 32, 64, 128, 250, 475, 860)
#: COMP_QUE code -> consecutive conversions beyond the threshold needed to assert (11: disabled)
QUEUE_LENGTH = {0b00: 1, 0b01: 2, 0b10: 4}
COMP_DISABLED = 0b11

#: SBAS444 Table 6-1 (rev D: Table 1), noise in uVrms (uVpp) at VDD = 3.3 V, inputs shorted, 25 degC.
#: Rows: data rate in SPS; columns: FSR +-6.144, +-4.096, +-2.048, +-1.024, +-0.512, +-0.256 V.
NOISE_TABLE_UV = {
    8: ((187.5, 187.5), (125, 125), (62.5, 62.5), (31.25, 31.25), (15.62, 15.62), (7.81, 7.81)),
    16: ((187.5, 187.5), (125, 125), (62.5, 62.5), (31.25, 31.25), (15.62, 15.62), (7.81, 7.81)),
    32: ((187.5, 187.5), (125, 125), (62.5, 62.5), (31.25, 31.25), (15.62, 15.62), (7.81, 7.81)),
    64: ((187.5, 187.5), (125, 125), (62.5, 62.5), (31.25, 31.25), (15.62, 15.62), (7.81, 7.81)),
    128: ((187.5, 187.5), (125, 125), (62.5, 62.5), (31.25, 31.25), (15.62, 15.62), (7.81, 12.35)),
    250: ((187.5, 252.09), (125, 148.28), (62.5, 84.03), (31.25, 39.54), (15.62, 16.06), (7.81, 18.53)),
    475: ((187.5, 266.92), (125, 227.38), (62.5, 79.08), (31.25, 56.84), (15.62, 32.13), (7.81, 25.95)),
    860: ((187.5, 430.06), (125, 266.93), (62.5, 118.63), (31.25, 64.26), (15.62, 40.78), (7.81, 35.83)),
}
#: peak-to-peak over rms of Gaussian noise, as TI's noise tables use it
PP_PER_RMS = 6.6

ADDRESSES = {"GND": 0x48, "VDD": 0x49, "SDA": 0x4A, "SCL": 0x4B}
POWER_UP_NS = 25 * US          # 7.4.2.1: "powers up in approximately 25 us"
RDY_PULSE_NS = 8 * US          # 7.3.8: "approximately 8-us conversion-ready pulse"
RATE_ERROR_MAX = 0.10          # Electrical Characteristics: data rate variation -10 % ... +10 %
RAIL_MARGIN_V = 0.3            # Equation 3: GND - 0.3 V < V(AINx) < VDD + 0.3 V
NOISE_CHUNK = 4096             # standard normals drawn at a time from the chip's generator

UNMODELLED = {
    "SMBus alert response": "the ARA read (0x0C) that clears a latched ALERT and returns the address (7.3.9)",
    "I2C high-speed mode": "the Hs master code and the 3.4 MHz filters (7.5.1.3)",
    "I2C bus timeout": "the 25 ms idle-bus timeout (7.5.1)",
}


def fsr_v(pga_code: int) -> float:
    return PGA_FSR_V[pga_code & 0b111]


def lsb_v(pga_code: int) -> float:
    return fsr_v(pga_code) / 32768.0


def noise_sigma_v(pga_code: int, dr_code: int) -> float:
    """Input-referred analog noise sigma: Table 6-1's peak-to-peak figure / 6.6 (see module docstring)."""
    _rms, pp = NOISE_TABLE_UV[DATA_RATES_SPS[dr_code & 0b111]][min(pga_code & 0b111, 5)]
    return pp * 1e-6 / PP_PER_RMS


def _signed16(word: int) -> int:
    return word - 0x10000 if word & 0x8000 else word


class _Run:
    """Back-to-back conversions with one setting: conversion i spans [t0 + i*period, t0 + (i+1)*period]."""

    __slots__ = ("t0", "period", "mux", "pga", "dr", "count", "done")

    def __init__(self, t0: int, period: int, mux: int, pga: int, dr: int, count: int | None):
        self.t0, self.period, self.mux, self.pga, self.dr = t0, period, mux, pga, dr
        self.count = count      # None: until a Config write truncates it
        self.done = 0           # conversions already taken into the chip's state

    def end_of(self, i: int) -> int:
        return self.t0 + (i + 1) * self.period

    def completed_by(self, t: int) -> int:
        n = (t - self.t0) // self.period if t >= self.t0 else 0
        return n if self.count is None else min(n, self.count)


_POINTER, _MSB, _LSB, _EXTRA, _IGNORE = range(5)


class ADS1115(I2CTarget):
    """One ADS1115 on an I2C bus, converting the voltages `source(t_ns)` gives for AIN0..AIN3."""

    responds_to_general_call = True
    stretch_ns = 0                       # the ADS111x never stretches the clock (9.1.1)
    _pointer: int                        # set by _reset() (declared here for the type checker)
    _cmp_asserted: bool

    def __init__(self, sim, source: Callable[[int], tuple[float, float, float, float]],
                 rng: np.random.Generator, addr_pin: str = "GND", address: int | None = None,
                 vdd_v: float = 5.0, name: str = "ads1115", noise_scale: float = 1.0):
        if address is None:
            if addr_pin not in ADDRESSES:
                raise ValueError(f"{name}: ADDR pin must be one of {', '.join(ADDRESSES)}, got {addr_pin!r}")
            address = ADDRESSES[addr_pin]
        if not 0 <= address <= 0x7F:
            raise ValueError(f"{name}: I2C address must be 7-bit, got {address!r}")
        if not vdd_v > 0:
            raise ValueError(f"{name}: VDD must be positive, got {vdd_v}")
        self.name = name
        self.address = address
        self.sim = sim
        self.source = source
        self.rng = rng
        self.vdd_v = float(vdd_v)
        #: multiplies the datasheet noise (1.0); 0 gives an ideal, noiseless converter
        self.noise_scale = float(noise_scale)
        #: this part's oscillator error: it converts at DR (1 + rate_error)
        self.rate_error = float(rng.uniform(-RATE_ERROR_MAX, RATE_ERROR_MAX))
        #: conversions completed since construction (the index of the noise stream)
        self.conversions = 0
        #: calls made to `source` (a cost figure for tests and benchmarks)
        self.source_calls = 0
        self._z = np.empty(0)
        self._z_base = 0
        self._on_alert: Callable[[bool, int], None] | None = None
        self._alert_event: Event | None = None
        self._alert_emitted = True
        self._alert_t = sim.now              # latest instant the listener has been told about
        self._warned: set[str] = set()
        self._by_general_call = False        # the segment being written was addressed to 0x00
        self._t = sim.now
        self._reset()

    # --- public API ----------------------------------------------------------------------------
    def conversion_period_ns(self, dr_code: int | None = None) -> int:
        """This part's real conversion time at DR code `dr_code` (default: the Config register's)."""
        if dr_code is None:
            dr_code = _DR.get(self._config)
        return int(round(S / (DATA_RATES_SPS[dr_code & 0b111] * (1.0 + self.rate_error))))

    def alert_level(self, now_ns: int) -> bool:
        """Level of the open-drain ALERT/RDY pin at `now_ns` (True = high; high-impedance reads high)."""
        self._advance(now_ns)
        return self._level(now_ns)

    @property
    def on_alert(self) -> Callable[[bool, int], None] | None:
        """Listener `on_alert(level, t_ns)` called at each change of the ALERT/RDY level, at its virtual
        time; setting it makes the chip schedule its pin transitions on the simulator."""
        return self._on_alert

    @on_alert.setter
    def on_alert(self, listener: Callable[[bool, int], None] | None) -> None:
        self._advance(self.sim.now)
        self._on_alert = listener
        self._alert_emitted = self._level(self._t)
        self._alert_t = self._t
        self._plan_alert()

    def peek(self, name: str) -> int:
        """A register's value as a read would return it now, without a read's side effects."""
        self._touch()
        return self._register_value(REG[name].pointer)

    def reset(self) -> None:
        """Power-on / general-call reset at `sim.now`."""
        self._touch()
        self._reset()
        self._changed()

    def smbus_alert_response(self) -> None:
        """The SMBus alert response is not modelled: logs a warning naming it, changes nothing."""
        self._unmodelled("SMBus alert response")

    # --- I2C target hooks -----------------------------------------------------------------------
    def on_start(self, read: bool) -> None:
        self._touch()
        self._reading = read
        self._by_general_call = self.general_call
        self._read_index = 0
        self._wstate = _POINTER
        if read:
            self._read_word = self._register_value(self._pointer)

    def on_write(self, byte: int) -> bool:
        self._touch()
        byte &= 0xFF
        state = self._wstate
        if state == _POINTER and self._by_general_call:
            if byte == GENERAL_CALL_RESET:
                log.info("%s: general-call reset (0x%02X)", self.name, byte)
                self._reset()
                self._changed()
            else:
                log.warning("%s: general-call command 0x%02X is not one the ADS1115 acts on; ignored",
                            self.name, byte)
            self._wstate = _IGNORE
        elif state == _POINTER:
            if byte & POINTER_RESERVED_MASK:
                log.warning("%s: pointer byte 0x%02X has reserved bits 7..2 set (always write 000000b); "
                            "pointer left at %d and the rest of the write ignored", self.name, byte, self._pointer)
                self._wstate = _IGNORE
            else:
                self._pointer = byte
                self._wstate = _MSB
        elif state == _MSB:
            self._msb = byte
            self._wstate = _LSB
        elif state == _LSB:
            self._wstate = _EXTRA
            self._write_register(self._pointer, (self._msb << 8) | byte)
        elif state == _EXTRA:
            log.warning("%s: byte 0x%02X after a register's two data bytes; ignored", self.name, byte)
            self._wstate = _IGNORE
        return True

    def on_read(self) -> int:
        i = self._read_index
        self._read_index = i + 1
        if i == 0 and self._pointer == CONVERSION:
            self._touch()
            if _CLAT.get(self._config) and self._cmp_asserted:
                self._cmp_asserted = False      # a latched assertion clears when conversion data are read
                self._changed()
        word = self._read_word
        return (word >> 8) & 0xFF if i % 2 == 0 else word & 0xFF

    def on_stop(self) -> None:
        if not self._reading and self._wstate == _LSB:
            log.warning("%s: write to register %d ended after its MSB; nothing stored", self.name, self._pointer)
        self._wstate = _POINTER
        self._reading = False

    # --- registers ------------------------------------------------------------------------------
    def _reset(self) -> None:
        self._conversion = REG["Conversion"].reset
        self._config = REG["Config"].reset & ~_OS.mask   # OS is status on read, a command on write
        self._lo = REG["Lo_thresh"].reset
        self._hi = REG["Hi_thresh"].reset
        self._pointer = CONVERSION
        self._run: _Run | None = None
        # last completed conversion not evaluated yet: (run, index, global index)
        self._pending: tuple[_Run, int, int] | None = None
        self._last_end: int | None = None    # end of the last completed conversion
        self._cmp_count = 0
        self._cmp_asserted = False
        self._reading = False
        self._read_index = 0
        self._read_word = 0
        self._wstate = _POINTER
        self._msb = 0

    def _register_value(self, pointer: int) -> int:
        if pointer == CONVERSION:
            self._resolve_pending()
            return self._conversion
        if pointer == CONFIG:
            return self._config | (0 if self._run is not None else _OS.mask)
        return self._lo if pointer == LO_THRESH else self._hi

    def _write_register(self, pointer: int, value: int) -> None:
        if pointer == CONVERSION:
            log.warning("%s: write 0x%04X to the read-only Conversion register ignored", self.name, value)
            return
        t = self._t
        if pointer == CONFIG:
            self._write_config(value, t)
        elif pointer == LO_THRESH:
            self._lo = value
        else:
            self._hi = value
        self._changed()

    def _write_config(self, value: int, t: int) -> None:
        self._config = value & ~_OS.mask
        single = _MODE.get(value)
        run = self._run
        if run is None:                                   # power-down
            if not single:
                self._start_run(t + POWER_UP_NS, None)
            elif _OS.get(value):
                self._start_run(t + POWER_UP_NS, 1)
        else:
            if run.count is None:
                # continuous: the running conversion (or the one about to start after the power-up)
                # finishes with the old settings; what follows is decided by the Config at its end
                run.count = run.completed_by(t) + 1
            if single and _OS.get(value):
                log.debug("%s: OS=1 written while converting: no effect", self.name)
        if _CQUE.get(value) == COMP_DISABLED:
            self._cmp_count = 0
            self._cmp_asserted = False

    def _start_run(self, t0: int, count: int | None) -> None:
        cfg = self._config
        dr = _DR.get(cfg)
        self._run = _Run(t0, self.conversion_period_ns(dr), _MUX.get(cfg), _PGA.get(cfg), dr, count)

    # --- conversions ------------------------------------------------------------------------------
    def _touch(self) -> None:
        """A bus hook: bring the chip up to now and evaluate the last result while its input is recent."""
        self._advance(self.sim.now)
        self._resolve_pending()
        if self._on_alert is not None:
            self._plan_alert()

    def _advance(self, t: int) -> None:
        """Take every conversion that has completed by `t` into the chip's state, in order."""
        if t <= self._t:
            return
        listening = self._on_alert is not None
        while self._run is not None:
            run = self._run
            n = run.completed_by(t)
            if n <= run.done:
                break
            # with a listener, one conversion at a time so each pin change is reported at its instant
            i1 = run.done + 1 if listening and not self._pin_frozen() else n
            te = run.end_of(i1 - 1)
            if listening:
                self._emit_pulse_end(te)
            self._process(run, run.done, i1)
            if run.count is not None and run.done >= run.count:
                self._run = None
                if not _MODE.get(self._config):           # continuous: the next settings start now
                    self._start_run(te, None)
            if listening:
                self._emit(te)
        self._t = t
        if listening:
            self._emit_pulse_end(t)

    def _process(self, run: _Run, i0: int, i1: int) -> None:
        """Conversions i0..i1-1 of `run` have completed: update the result and the comparator."""
        g0 = self.conversions
        if self._comparator_live():
            n_queue = QUEUE_LENGTH[_CQUE.get(self._config)]
            i = i0
            while i < i1:
                if _CLAT.get(self._config) and self._cmp_asserted:
                    # latched: the pin holds whatever comes; only the queue counter at the end matters,
                    # and that depends on the last n_queue conversions only
                    i = max(i, i1 - n_queue)
                    for k in range(i, i1):
                        self._compare(self._evaluate(run, k, g0 + k - i0))
                    break
                self._compare(self._evaluate(run, i, g0 + i - i0))
                i += 1
            self._pending = None
        else:
            self._pending = (run, i1 - 1, g0 + i1 - 1 - i0)
        self.conversions += i1 - i0
        run.done = i1
        self._last_end = run.end_of(i1 - 1)

    def _resolve_pending(self) -> None:
        if self._pending is not None:
            run, k, g = self._pending
            self._pending = None
            self._evaluate(run, k, g)

    def _evaluate(self, run: _Run, k: int, g: int) -> int:
        """Code of conversion k of `run` (global index g); stores it in the Conversion register."""
        t_mid = run.t0 + k * run.period + run.period // 2
        volts = self.source(t_mid)
        self.source_calls += 1
        p_pin, n_pin = MUX_INPUTS[run.mux]
        v = self._pin_v(volts, p_pin) - (self._pin_v(volts, n_pin) if n_pin is not None else 0.0)
        if self.noise_scale:
            v += self.noise_scale * noise_sigma_v(run.pga, run.dr) * self._normal(g)
        code = math.floor(v / lsb_v(run.pga) + 0.5)
        code = 32767 if code > 32767 else -32768 if code < -32768 else code
        self._conversion = code & 0xFFFF
        return code

    def _pin_v(self, volts, pin: int) -> float:
        v = float(volts[pin])
        if not math.isfinite(v):
            log.warning("%s: AIN%d is %r; converted as 0 V", self.name, pin, v)
            return 0.0
        lo, hi = -RAIL_MARGIN_V, self.vdd_v + RAIL_MARGIN_V
        return lo if v < lo else hi if v > hi else v

    def _normal(self, g: int) -> float:
        """The g-th standard normal of this chip's noise stream (g never decreases between calls)."""
        while g >= self._z_base + len(self._z):
            self._z_base += len(self._z)
            self._z = self.rng.standard_normal(NOISE_CHUNK)
        return float(self._z[g - self._z_base])

    # --- comparator and pin -------------------------------------------------------------------------
    def _rdy_mode(self) -> bool:
        return bool(self._hi & 0x8000) and not (self._lo & 0x8000)

    def _comparator_live(self) -> bool:
        return _CQUE.get(self._config) != COMP_DISABLED and not self._rdy_mode()

    def _pin_frozen(self) -> bool:
        """True while no conversion can change the pin level (high-impedance, or a latched assertion)."""
        cfg = self._config
        if _CQUE.get(cfg) == COMP_DISABLED:
            return True
        return not self._rdy_mode() and bool(_CLAT.get(cfg)) and self._cmp_asserted

    def _compare(self, code: int) -> None:
        cfg = self._config
        n_queue = QUEUE_LENGTH[_CQUE.get(cfg)]
        hi, lo = _signed16(self._hi), _signed16(self._lo)
        window = _CMODE.get(cfg)
        beyond = code > hi or (window and code < lo)
        self._cmp_count = min(n_queue, self._cmp_count + 1) if beyond else 0
        if self._cmp_count >= n_queue:
            self._cmp_asserted = True
        elif self._cmp_asserted and not _CLAT.get(cfg):
            if (window and not beyond) or (not window and code < lo):
                self._cmp_asserted = False

    def _level(self, t: int) -> bool:
        cfg = self._config
        if _CQUE.get(cfg) == COMP_DISABLED:
            return True                                    # high-impedance: the pull-up
        if self._rdy_mode():
            if _MODE.get(cfg):
                asserted = self._run is None               # single-shot: the OS bit
            else:
                e = self._last_end
                asserted = e is not None and e <= t < e + RDY_PULSE_NS
        else:
            asserted = self._cmp_asserted
        return asserted if _CPOL.get(cfg) else not asserted

    # --- pin events (only with a listener) ---------------------------------------------------------
    def _changed(self) -> None:
        if self._on_alert is not None:
            self._emit(self._t)
            self._plan_alert()

    def _emit(self, t: int) -> None:
        if t > self._alert_t:
            self._alert_t = t
        level = self._level(t)
        if level != self._alert_emitted and self._on_alert is not None:
            self._alert_emitted = level
            self._on_alert(level, t)

    def _emit_pulse_end(self, limit: int) -> None:
        e = self._last_end
        if e is not None and self._alert_t < e + RDY_PULSE_NS <= limit:
            self._emit(e + RDY_PULSE_NS)

    def _plan_alert(self) -> None:
        nxt = None
        if self._on_alert is not None and _CQUE.get(self._config) != COMP_DISABLED:
            run = self._run
            if run is not None and not self._pin_frozen():
                nxt = run.end_of(run.done)
            e = self._last_end
            if e is not None and self._rdy_mode() and not _MODE.get(self._config) and e + RDY_PULSE_NS > self._t:
                nxt = e + RDY_PULSE_NS if nxt is None else min(nxt, e + RDY_PULSE_NS)
        ev = self._alert_event
        if ev is not None:
            if nxt is not None and ev.time == max(nxt, self.sim.now) and not ev.cancelled:
                return
            ev.cancel()
            self._alert_event = None
        if nxt is not None:
            self._alert_event = self.sim.call_at(max(nxt, self.sim.now), self._alert_tick)

    def _alert_tick(self) -> None:
        self._alert_event = None
        self._advance(self.sim.now)
        self._plan_alert()

    # --- misc ---------------------------------------------------------------------------------------
    def _unmodelled(self, feature: str) -> None:
        log.warning("%s: %s is not modelled (%s)", self.name, feature, UNMODELLED[feature])
