"""Driver for the TI ADS1115 16-bit ADC (datasheet SBAS444), over the Firmata I2C transport.

Registers (Address Pointer register, bits 1..0; bits 7..2 are always written 0):

=======  ==========  =====  ======  =========================================================
pointer  name        width  reset   meaning
=======  ==========  =====  ======  =========================================================
0        CONVERSION  16     0x0000  last result, two's complement, read-only
1        CONFIG      16     0x8583  OS, MUX, PGA, MODE, DR, COMP_MODE, COMP_POL, COMP_LAT, COMP_QUE
2        LO_THRESH   16     0x8000  comparator low threshold
3        HI_THRESH   16     0x7FFF  comparator high threshold
=======  ==========  =====  ======  =========================================================

Config register (the fields below are :class:`Config`'s, named as in Table 8-3):

====  =========  =============================================================================
bits  field      values
====  =========  =============================================================================
15    OS         write 1 in power-down: start one conversion; read 0 converting, 1 idle
14:12 MUX        :class:`Mux` (AIN0-AIN1 … AIN3-GND)
11:9  PGA        :class:`Pga` full-scale range ±6.144 … ±0.256 V; LSB = FS / 32768
8     MODE       :class:`Mode` 0 continuous, 1 single-shot (power-down)
7:5   DR         :class:`DataRate` 8 … 860 SPS; one conversion takes 1/DR (the rate ±10 % per part)
4     COMP_MODE  :class:`CompMode` traditional / window
3     COMP_POL   :class:`CompPol` ALERT/RDY active low / high
2     COMP_LAT   :class:`CompLat` non-latching / latching
1:0   COMP_QUE   :class:`CompQue` assert after 1, 2, 4 conversions, or disable (11)
====  =========  =============================================================================

Wire format: a register write is ``[pointer, msb, lsb]``; a read writes ``[pointer]`` and reads two
bytes, MSB first — one Firmata read with ``register=pointer`` (:meth:`Firmata.i2c_read_once`).

Two ways to use the chip:

- *single-shot* (:meth:`ADS1115.read_single`): write the config with OS = 1 and MODE = 1, poll OS
  (one Firmata read of CONFIG per poll; each round trip costs the board's serial and I2C time, so
  the polling is paced by the board, never by a sleep) until it reads 1, then read CONVERSION.
  A chip whose OS bit never returns to 1 raises :class:`ConversionTimeout`.
- *continuous* (:class:`ADS1115Stream`): write MODE = 0 and let StandardFirmata read CONVERSION
  once per sampling interval (a Firmata continuous read). The k-th report is at k × interval of
  the board's cadence: that is the stream's clock. With several channels the stream rewrites MUX
  after each report, so successive reports cycle through the channels. The datasheet's rule for a
  config write in continuous mode (the running conversion finishes with the old settings, the next
  one uses the new ones) means a new channel's result is in CONVERSION at most two conversion times
  after the write reaches the chip; :func:`check_stream_interval` refuses intervals that leave less
  than that (at the part's slowest rate, −10 %) plus :data:`TURNAROUND_MS` for the report to reach
  the host and the write to come back. The first report after starting is not used: it may have
  been taken before the first conversion finished.

Errors. StandardFirmata never reports a NACK as such: a read from an address where nothing answers
comes back as STRING_DATA "I2C: Too few bytes received" and a short reply, which raises
:class:`host.errors.NoDevice` ("no ADS1115 ACKs at I2C address 72 (0x48)"). A conversion that is
stale *in general* (the same code repeated while the inputs move) cannot be told from a quiet
input; what can be detected is raised as :class:`StaleConversion`: in continuous use, no report
within the stream's timeout, or a CONFIG read-back (every `verify_every_s`) that no longer holds
what was written (the chip was reset, e.g. by a general call or a brown-out, and stopped
converting); in single-shot use, OS never returning to 1 (:class:`ConversionTimeout`). A reset
chip reports 0x0000 (the Conversion register's reset value), and with several channels the next
MUX write would reconfigure it and hide the reset: so a report of 0x0000 is followed at once by a
CONFIG read-back, before that write (unless `verify_every_s` is None: no read-backs at all).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace
from enum import IntEnum
from typing import Sequence

from host.errors import FirmataTimeout, HostError, NoDevice
from host.firmata import I2C_REPLY, Firmata, I2CReply, malformed_of
from host.streams import ReportStream

# ---------------------------------------------------------------------------------------------
# register map


class Register(IntEnum):
    CONVERSION = 0
    CONFIG = 1
    LO_THRESH = 2
    HI_THRESH = 3


RESET_VALUES = {Register.CONVERSION: 0x0000, Register.CONFIG: 0x8583,
                Register.LO_THRESH: 0x8000, Register.HI_THRESH: 0x7FFF}

#: address by the ADDR pin (Table 7-2)
ADDRESS_GND, ADDRESS_VDD, ADDRESS_SDA, ADDRESS_SCL = 0x48, 0x49, 0x4A, 0x4B
#: the four addresses the ADDR pin selects (GND, VDD, SDA, SCL)
ADDRESSES = (ADDRESS_GND, ADDRESS_VDD, ADDRESS_SDA, ADDRESS_SCL)
DEFAULT_ADDRESS = ADDRESS_GND

# bit positions of the Config register fields
OS_SHIFT, MUX_SHIFT, PGA_SHIFT, MODE_SHIFT, DR_SHIFT = 15, 12, 9, 8, 5
COMP_MODE_SHIFT, COMP_POL_SHIFT, COMP_LAT_SHIFT, COMP_QUE_SHIFT = 4, 3, 2, 0
OS_BIT = 1 << OS_SHIFT


class Mux(IntEnum):
    """Input multiplexer: differential pairs, then single-ended inputs against GND."""
    AIN0_AIN1 = 0b000
    AIN0_AIN3 = 0b001
    AIN1_AIN3 = 0b010
    AIN2_AIN3 = 0b011
    AIN0 = 0b100
    AIN1 = 0b101
    AIN2 = 0b110
    AIN3 = 0b111


class Pga(IntEnum):
    """Programmable gain amplifier: the full-scale range (codes 101..111 are all ±0.256 V)."""
    FS_6_144V = 0b000
    FS_4_096V = 0b001
    FS_2_048V = 0b010
    FS_1_024V = 0b011
    FS_0_512V = 0b100
    FS_0_256V = 0b101

    @property
    def full_scale_v(self) -> float:
        return FULL_SCALE_V[self]

    @property
    def lsb_v(self) -> float:
        """One code: FS / 32768."""
        return FULL_SCALE_V[self] / 32768.0


FULL_SCALE_V = {Pga.FS_6_144V: 6.144, Pga.FS_4_096V: 4.096, Pga.FS_2_048V: 2.048,
                Pga.FS_1_024V: 1.024, Pga.FS_0_512V: 0.512, Pga.FS_0_256V: 0.256}


class Mode(IntEnum):
    CONTINUOUS = 0
    SINGLE_SHOT = 1


class DataRate(IntEnum):
    SPS_8 = 0b000
    SPS_16 = 0b001
    SPS_32 = 0b010
    SPS_64 = 0b011
    SPS_128 = 0b100
    SPS_250 = 0b101
    SPS_475 = 0b110
    SPS_860 = 0b111

    @property
    def sps(self) -> int:
        return SAMPLES_PER_SECOND[self]

    @property
    def conversion_s(self) -> float:
        """Nominal conversion time, 1/DR."""
        return 1.0 / SAMPLES_PER_SECOND[self]


SAMPLES_PER_SECOND = {DataRate.SPS_8: 8, DataRate.SPS_16: 16, DataRate.SPS_32: 32, DataRate.SPS_64: 64,
                      DataRate.SPS_128: 128, DataRate.SPS_250: 250, DataRate.SPS_475: 475,
                      DataRate.SPS_860: 860}
#: the data rate of a part may be off by this fraction (Electrical Characteristics)
DATA_RATE_TOLERANCE = 0.10
#: single-shot power-up before the conversion (7.4.2.1)
POWER_UP_S = 25e-6


class CompMode(IntEnum):
    TRADITIONAL = 0
    WINDOW = 1


class CompPol(IntEnum):
    ACTIVE_LOW = 0
    ACTIVE_HIGH = 1


class CompLat(IntEnum):
    NON_LATCHING = 0
    LATCHING = 1


class CompQue(IntEnum):
    ONE = 0b00
    TWO = 0b01
    FOUR = 0b10
    DISABLE = 0b11


@dataclass(frozen=True)
class Config:
    """The Config register as fields; the defaults are the reset value 0x8583."""
    os: int = 1
    mux: Mux = Mux.AIN0_AIN1
    pga: Pga = Pga.FS_2_048V
    mode: Mode = Mode.SINGLE_SHOT
    dr: DataRate = DataRate.SPS_128
    comp_mode: CompMode = CompMode.TRADITIONAL
    comp_pol: CompPol = CompPol.ACTIVE_LOW
    comp_lat: CompLat = CompLat.NON_LATCHING
    comp_que: CompQue = CompQue.DISABLE

    @property
    def word(self) -> int:
        return ((self.os & 1) << OS_SHIFT | int(self.mux) << MUX_SHIFT | int(self.pga) << PGA_SHIFT
                | int(self.mode) << MODE_SHIFT | int(self.dr) << DR_SHIFT
                | int(self.comp_mode) << COMP_MODE_SHIFT | int(self.comp_pol) << COMP_POL_SHIFT
                | int(self.comp_lat) << COMP_LAT_SHIFT | int(self.comp_que) << COMP_QUE_SHIFT)

    @classmethod
    def from_word(cls, word: int) -> "Config":
        if not 0 <= word <= 0xFFFF:
            raise ValueError(f"config word must be 0..0xFFFF, got {word!r}")
        pga = (word >> PGA_SHIFT) & 0b111
        return cls(os=word >> OS_SHIFT & 1, mux=Mux(word >> MUX_SHIFT & 0b111),
                   pga=Pga(min(pga, Pga.FS_0_256V)), mode=Mode(word >> MODE_SHIFT & 1),
                   dr=DataRate(word >> DR_SHIFT & 0b111), comp_mode=CompMode(word >> COMP_MODE_SHIFT & 1),
                   comp_pol=CompPol(word >> COMP_POL_SHIFT & 1), comp_lat=CompLat(word >> COMP_LAT_SHIFT & 1),
                   comp_que=CompQue(word >> COMP_QUE_SHIFT & 0b11))

    def with_(self, **changes) -> "Config":
        return replace(self, **changes)


RESET_CONFIG = Config()
assert RESET_CONFIG.word == RESET_VALUES[Register.CONFIG]


# ---------------------------------------------------------------------------------------------
# codes and volts


def signed16(msb: int, lsb: int) -> int:
    """Two bytes MSB first as a two's-complement code."""
    v = (msb << 8) | lsb
    return v - 0x10000 if v & 0x8000 else v


def volts(code: int, pga: Pga) -> float:
    """A conversion code in volts: code × FS / 32768."""
    return code * Pga(pga).lsb_v


def code_for_volts(v: float, pga: Pga) -> int:
    """The code nearest to `v`, clipped to the code range (for thresholds)."""
    c = int(round(v / Pga(pga).lsb_v))
    return max(-0x8000, min(0x7FFF, c))


def parse_mux(value: "str | int | Mux") -> Mux:
    """``"AIN0"``, ``"AIN0-AIN1"``, ``"ain2_ain3"``, a Mux or its code."""
    if isinstance(value, str):
        key = value.strip().upper().replace("-", "_")
        key = key.removesuffix("_GND")
        try:
            return Mux[key]
        except KeyError:
            raise ValueError(f"unknown ADS1115 input {value!r}; use AIN0..AIN3 or a pair such as "
                             "AIN0-AIN1") from None
    return Mux(value)


def parse_pga(value: "float | Pga") -> Pga:
    """A full-scale range in volts (4.096) or a Pga."""
    if isinstance(value, Pga):
        return value
    for pga, fs in FULL_SCALE_V.items():
        if isinstance(value, (int, float)) and abs(fs - float(value)) < 1e-9:
            return pga
    raise ValueError(f"ADS1115 full-scale range must be one of "
                     f"{', '.join(f'{v:g}' for v in FULL_SCALE_V.values())} V, got {value!r}")


def parse_data_rate(value: "int | DataRate") -> DataRate:
    """A rate in samples per second (128) or a DataRate."""
    if isinstance(value, DataRate):
        return value
    for dr, sps in SAMPLES_PER_SECOND.items():
        if value == sps:
            return dr
    raise ValueError(f"ADS1115 data rate must be one of {', '.join(map(str, SAMPLES_PER_SECOND.values()))} "
                     f"SPS, got {value!r}")


def describe_address(address: int) -> str:
    return f"{address} (0x{address:02X})"


# ---------------------------------------------------------------------------------------------
# errors


class StaleConversion(HostError):
    """The ADS1115 stopped delivering new conversions (no report in time, or it lost its setup)."""


class ConversionTimeout(StaleConversion):
    """A single-shot conversion never finished (OS never returned to 1)."""


# ---------------------------------------------------------------------------------------------
# the driver


class ADS1115:
    """One ADS1115 at a 7-bit I2C address, reached through a :class:`Firmata` client."""

    def __init__(self, firmata: Firmata, address: int = DEFAULT_ADDRESS):
        if isinstance(address, bool) or not isinstance(address, int) or not 1 <= address <= 127:
            raise ValueError(f"I2C address must be 1..127 (7-bit), got {address!r}")
        self.firmata = firmata
        self.address = address
        #: the last config word written (None until written)
        self.config: Config | None = None

    def __repr__(self) -> str:
        return f"ADS1115({self.firmata.name!r}, address={describe_address(self.address)})"

    # ----- registers

    def _no_device(self) -> NoDevice:
        return NoDevice(f"no ADS1115 ACKs at I2C address {describe_address(self.address)}")

    def write_register(self, register: Register, value: int) -> None:
        """``[pointer, msb, lsb]``."""
        register = Register(register)
        if register == Register.CONVERSION:
            raise ValueError("the ADS1115 Conversion register is read-only")
        if not 0 <= value <= 0xFFFF:
            raise ValueError(f"register value must be 0..0xFFFF, got {value!r}")
        self.firmata.i2c_write(self.address, (int(register), value >> 8, value & 0xFF))

    def decode_reply(self, reply: I2CReply) -> int:
        """The 16-bit word of a 2-byte reply (raises :class:`NoDevice` for a NACKed read)."""
        if reply.short or len(reply.data) == 0:
            raise self._no_device()
        if len(reply.data) < 2:
            raise NoDevice(f"ADS1115 at I2C address {describe_address(self.address)} answered "
                           f"{len(reply.data)} of 2 bytes")
        return (reply.data[0] << 8) | reply.data[1]

    def read_register(self, register: Register, timeout_s: float | None = None) -> int:
        """Write ``[pointer]``, read 2 bytes MSB first; the unsigned 16-bit word."""
        reply = self.firmata.i2c_read_once(self.address, 2, register=int(Register(register)),
                                           timeout_s=timeout_s)
        return self.decode_reply(reply)

    def ensure_present(self) -> Config:
        """Read CONFIG; raises :class:`NoDevice` when nothing ACKs. Returns what the chip holds."""
        return Config.from_word(self.read_register(Register.CONFIG))

    def write_config(self, config: Config) -> None:
        self.write_register(Register.CONFIG, config.word)
        self.config = config

    def read_config(self) -> Config:
        return Config.from_word(self.read_register(Register.CONFIG))

    def read_code(self) -> int:
        """The Conversion register as a signed code."""
        w = self.read_register(Register.CONVERSION)
        return w - 0x10000 if w & 0x8000 else w

    def set_thresholds(self, lo_code: int, hi_code: int) -> None:
        for name, c in (("low", lo_code), ("high", hi_code)):
            if not -0x8000 <= c <= 0x7FFF:
                raise ValueError(f"{name} threshold must be a 16-bit signed code, got {c!r}")
        self.write_register(Register.LO_THRESH, lo_code & 0xFFFF)
        self.write_register(Register.HI_THRESH, hi_code & 0xFFFF)

    def conversion_ready_pin(self) -> None:
        """ALERT/RDY as conversion-ready: Hi_thresh MSB = 1, Lo_thresh MSB = 0 (and COMP_QUE ≠ 11)."""
        self.write_register(Register.HI_THRESH, 0x8000)
        self.write_register(Register.LO_THRESH, 0x0000)

    # ----- single-shot

    def read_single(self, mux: "Mux | str" = Mux.AIN0, pga: "Pga | float" = Pga.FS_4_096V,
                    data_rate: "DataRate | int" = DataRate.SPS_128, *,
                    timeout_s: float | None = None) -> float:
        """One single-shot conversion, in volts."""
        return volts(self.read_single_code(mux, pga, data_rate, timeout_s=timeout_s), parse_pga(pga))

    def read_single_code(self, mux: "Mux | str" = Mux.AIN0, pga: "Pga | float" = Pga.FS_4_096V,
                         data_rate: "DataRate | int" = DataRate.SPS_128, *,
                         timeout_s: float | None = None) -> int:
        """Start one conversion (OS = 1, MODE = single-shot), poll OS until 1, read the code.

        `timeout_s` (board time as the Firmata client accounts it) defaults to ten nominal
        conversion times plus 0.5 s for the round trips; past it, :class:`ConversionTimeout`.
        """
        mux, pga, dr = parse_mux(mux), parse_pga(pga), parse_data_rate(data_rate)
        cfg = Config(os=1, mux=mux, pga=pga, mode=Mode.SINGLE_SHOT, dr=dr)
        limit = 10 * dr.conversion_s + 0.5 if timeout_s is None else timeout_s
        self.write_config(cfg)
        start = self.firmata.now()
        polls = 0
        while True:
            word = self.read_register(Register.CONFIG)
            polls += 1
            if word & OS_BIT:
                break
            if self.firmata.now() - start >= limit:
                raise ConversionTimeout(
                    f"ADS1115 at I2C address {describe_address(self.address)}: single-shot conversion "
                    f"not finished after {polls} polls ({limit:g} s): OS never returned to 1")
        return self.read_code()

    # ----- continuous

    def stream(self, channels: Sequence["Mux | str"] = (Mux.AIN0,), interval_ms: int = 50, *,
               pga: "Pga | float" = Pga.FS_4_096V, data_rate: "DataRate | int" = DataRate.SPS_128,
               timeout_s: float | None = None, verify_every_s: float | None = 1.0) -> "ADS1115Stream":
        return ADS1115Stream(self, channels, interval_ms, pga=pga, data_rate=data_rate,
                             timeout_s=timeout_s, verify_every_s=verify_every_s)


# ---------------------------------------------------------------------------------------------
# continuous streams

#: what a report takes to reach the host and a config write to come back and reach the chip,
#: with margin (two 10-byte sysex frames at 57600 baud are 3.5 ms; USB adds ≈ 1-2 ms each way)
TURNAROUND_MS = 10


def check_stream_interval(interval_ms: int, data_rate: "DataRate | int", n_channels: int) -> int:
    """Refuse sampling intervals too short to switch MUX between two reports (one channel needs none)."""
    if isinstance(interval_ms, bool) or not isinstance(interval_ms, int) or not 1 <= interval_ms <= 0x3FFF:
        raise ValueError(f"sampling interval must be a whole number of ms, 1..16383, got {interval_ms!r}")
    dr = parse_data_rate(data_rate)
    slowest = dr.conversion_s / (1.0 - DATA_RATE_TOLERANCE)
    need = (math.ceil(TURNAROUND_MS + 2000.0 * slowest) if n_channels > 1
            else math.ceil(1000.0 * slowest))
    if interval_ms < need:
        raise ValueError(f"a {interval_ms} ms interval is too short for {n_channels} ADS1115 channel(s) at "
                         f"{dr.sps} SPS: a channel switch needs up to two conversions plus the round trip "
                         f"(use at least {need} ms)")
    return interval_ms


@dataclass(frozen=True)
class Sample:
    """One streamed conversion: `t_s` = tick × interval of the board's cadence."""
    t_s: float
    tick: int
    mux: Mux
    code: int
    volts: float


@dataclass(frozen=True)
class Frame:
    """One reading of every channel of a stream, in the stream's channel order; `t_s` is the
    cadence time of the frame's last report (its first is (n − 1) intervals earlier)."""
    t_s: float
    tick: int
    volts: tuple[float, ...]
    codes: tuple[int, ...]


class ADS1115Stream(ReportStream):
    """Continuous conversions of one or more ADS1115 inputs, timed by the board's cadence.

    Use as a context manager (the continuous read is stopped and the chip powered down on exit)::

        with ADS1115(board).stream(["AIN0", "AIN1"], interval_ms=50) as s:
            for frame in s.frames_for(5.0):        # a frame per 100 ms: both channels
                ...
    """

    def __init__(self, adc: ADS1115, channels: Sequence["Mux | str"] = (Mux.AIN0,), interval_ms: int = 50,
                 *, pga: "Pga | float" = Pga.FS_4_096V, data_rate: "DataRate | int" = DataRate.SPS_128,
                 timeout_s: float | None = None, verify_every_s: float | None = 1.0):
        chans = [parse_mux(c) for c in channels]
        if not chans:
            raise ValueError("no ADS1115 channels to stream")
        if len(set(chans)) != len(chans):
            raise ValueError("an ADS1115 channel is listed twice")
        self.adc = adc
        self.firmata = adc.firmata
        self.channels = chans
        self.pga = parse_pga(pga)
        self.data_rate = parse_data_rate(data_rate)
        self.interval_ms = check_stream_interval(interval_ms, self.data_rate, len(chans))
        self.interval_s = interval_ms / 1000.0
        #: a report must arrive within this (board time); default max(1 s, 10 intervals)
        self.timeout_s = max(1.0, 10 * self.interval_s) if timeout_s is None else timeout_s
        self.verify_every_s = verify_every_s
        self.tick = -1
        self._next = 0              # index of the channel the next report holds
        self._warmup = 0
        self._started = False
        self._last_verify = -math.inf
        self._pending: deque[Sample] = deque()

    def config_for(self, mux: Mux) -> Config:
        return Config(os=0, mux=mux, pga=self.pga, mode=Mode.CONTINUOUS, dr=self.data_rate)

    @property
    def frame_s(self) -> float:
        """Cadence of complete frames: one interval per channel."""
        return self.interval_s * len(self.channels)

    # ----- lifecycle

    def start(self) -> "ADS1115Stream":
        fm, a = self.firmata, self.adc.address
        fm.set_sampling_interval(self.interval_ms)
        self.adc.write_config(self.config_for(self.channels[0]))
        fm.discard(lambda m: isinstance(m, I2CReply) and m.address == a)
        fm.i2c_read_continuous(a, 2, register=int(Register.CONVERSION))
        self._next = 0
        self._warmup = 1            # the first report may precede the first conversion's end
        self._pending.clear()
        self._started = True
        return self

    def stop(self, power_down: bool = True) -> None:
        """Stop the continuous read and (best effort) put the chip back into single-shot power-down."""
        if self._started:
            self._started = False
            self.firmata.i2c_stop_reading(self.adc.address)
            if power_down:
                self.adc.write_config(self.config_for(self.channels[0]).with_(mode=Mode.SINGLE_SHOT))


    # ----- samples


    def _stale(self, why: str) -> StaleConversion:
        return StaleConversion(f"ADS1115 at I2C address {describe_address(self.adc.address)}: {why}")

    def _report(self) -> I2CReply:
        a = self.adc.address
        try:
            reply = self.firmata.wait_for(
                lambda m: isinstance(m, I2CReply) and m.address == a and m.register == Register.CONVERSION,
                self.timeout_s, "continuous I2C report", fail=malformed_of(I2C_REPLY, "malformed I2C_REPLY"))
        except FirmataTimeout:
            raise self._stale(f"no conversion report within {self.timeout_s:g} s") from None
        assert isinstance(reply, I2CReply)
        return reply

    def _verify(self) -> None:
        """Read CONFIG back and compare with the last write (OS reads 0 in continuous mode)."""
        expected = self.adc.config
        got = self.adc.read_register(Register.CONFIG)
        if expected is not None and (got & ~OS_BIT) != (expected.word & ~OS_BIT):
            raise self._stale(f"config reads 0x{got:04X}, 0x{expected.word & ~OS_BIT:04X} was written "
                              "(the chip was reset and stopped converting)")

    def _read(self) -> Sample:
        if not self._started:
            raise RuntimeError("the ADS1115 stream is not started")
        while True:
            word = self.adc.decode_reply(self._report())
            if not self._warmup:
                break
            self._warmup -= 1
        self.tick += 1
        if word == RESET_VALUES[Register.CONVERSION] and self.verify_every_s is not None:
            self._verify()          # a reset chip reads 0x0000: look before a MUX write repairs it
        mux = self.channels[self._next]
        code = word - 0x10000 if word & 0x8000 else word
        sample = Sample(self.tick * self.interval_s, self.tick, mux, code, volts(code, self.pga))
        self._next = (self._next + 1) % len(self.channels)
        if len(self.channels) > 1:
            self.adc.write_config(self.config_for(self.channels[self._next]))
        if self.verify_every_s is not None and sample.t_s - self._last_verify >= self.verify_every_s:
            self._last_verify = sample.t_s
            self._verify()
        return sample

    def next_frame(self) -> Frame:
        """The next complete frame (one sample per channel, in channel order)."""
        n = len(self.channels)
        samples: list[Sample] = []
        while len(samples) < n:
            s = self.next()
            if not samples and s.mux != self.channels[0]:
                continue                    # the stream was left mid-frame: resynchronise
            samples.append(s)
        last = samples[-1]
        return Frame(last.t_s, last.tick, tuple(s.volts for s in samples), tuple(s.code for s in samples))

