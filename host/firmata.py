"""A small Firmata (protocol 2.5) client over a pyserial port, written for StandardFirmata on an Uno.

Wire format (firmata/protocol ``protocol.md``, ``i2c.md``): MIDI-shaped messages, a status byte
(bit 7 set) followed by 7-bit data bytes, and sysex frames ``F0 cmd data… F7`` whose data bytes are
all < 0x80, so 8-bit payloads travel as LSB/MSB pairs of 7 bits each.

=========  =====================================  ======================================
byte       message                                data
=========  =====================================  ======================================
``90|p``   digital port ``p``                     value LSB, MSB (8 pins of the port)
``E0|c``   analog channel ``c`` (or analog write) value LSB, MSB (14 bits)
``C0|c``   REPORT_ANALOG channel ``c``            0 / 1
``D0|p``   REPORT_DIGITAL port ``p``              0 / 1
``F4``     SET_PIN_MODE                           pin, mode
``F5``     SET_DIGITAL_PIN_VALUE                  pin, value
``F9``     REPORT_VERSION                         major, minor (board → host); none as a query
``FF``     SYSTEM_RESET                           none
=========  =====================================  ======================================

Sysex commands used here: 0x79 REPORT_FIRMWARE (empty = query; answer: major, minor, name as 7-bit
pairs), 0x6B/0x6C CAPABILITY query/response, 0x69/0x6A ANALOG_MAPPING, 0x6D/0x6E PIN_STATE,
0x6F EXTENDED_ANALOG, 0x71 STRING_DATA, 0x76 I2C_REQUEST, 0x77 I2C_REPLY, 0x78 I2C_CONFIG,
0x7A SAMPLING_INTERVAL.

How StandardFirmata reports I2C trouble: it never reports a NACK as such. A read from an address
where nothing answers sends STRING_DATA ``"I2C: Too few bytes received"`` and then an I2C_REPLY
(with zero data bytes in newer sketches, padded to the requested length with stale buffer bytes
in the released 2.5.x ones); a write is not answered at all. So "a device is present" means "a
read returned the requested number of bytes, not announced as too few": the client marks a reply
that follows the string as :attr:`I2CReply.short`. Strings are collected in :attr:`Firmata.strings`.

Time and pacing. The client never sleeps. :meth:`Firmata.wait_for` reads the port until a message
satisfies a predicate; the port's own read timeout is the pacing. Elapsed time for timeouts is the
larger of the wall-clock time and the time the port must have taken: every read that came back
empty waited one read timeout, and every byte took 10 bit times at the baud rate. With a real board
the wall clock dominates; with ``softloop://`` the emulator advances *virtual* time while the host
waits in ``read()``, wall time is tiny, and the accounted time makes timeouts virtual, so a 60 s
experiment runs in a fraction of a second. Experiment time itself comes from the board's cadence
(continuous I2C reads arrive once per sampling interval), see ``host/regulator.py``.

Opening the port of a real Uno pulses DTR and resets it: the bootloader runs for ≈ 0.5–1.5 s and
swallows (or misreads) bytes sent then, StandardFirmata blinks its version for ≈ 2.1 s and then
sends REPORT_VERSION and REPORT_FIRMWARE unprompted. :meth:`Firmata.connect` therefore listens
first, and only after :data:`FIRST_QUERY_S` of silence (past the bootloader window) asks with a
REPORT_FIRMWARE / REPORT_VERSION query, repeating every :data:`QUERY_RETRY_S`; boards that are not
reset by opening the port (a TCP bridge to a running emulator) answer the query.
"""

from __future__ import annotations

import re
import time
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Callable, ClassVar, Iterable

from host import transport
from host.errors import FirmataTimeout, MalformedReply

# ---------------------------------------------------------------------------------------------
# protocol constants

START_SYSEX = 0xF0
END_SYSEX = 0xF7

DIGITAL_MESSAGE = 0x90
ANALOG_MESSAGE = 0xE0
REPORT_ANALOG = 0xC0
REPORT_DIGITAL = 0xD0
SET_PIN_MODE = 0xF4
SET_DIGITAL_PIN_VALUE = 0xF5
REPORT_VERSION = 0xF9
SYSTEM_RESET = 0xFF

ANALOG_MAPPING_QUERY = 0x69
ANALOG_MAPPING_RESPONSE = 0x6A
CAPABILITY_QUERY = 0x6B
CAPABILITY_RESPONSE = 0x6C
PIN_STATE_QUERY = 0x6D
PIN_STATE_RESPONSE = 0x6E
EXTENDED_ANALOG = 0x6F
STRING_DATA = 0x71
I2C_REQUEST = 0x76
I2C_REPLY = 0x77
I2C_CONFIG = 0x78
REPORT_FIRMWARE = 0x79
SAMPLING_INTERVAL = 0x7A

#: pin modes of Firmata 2.5
PIN_MODES = {
    "INPUT": 0x00, "OUTPUT": 0x01, "ANALOG": 0x02, "PWM": 0x03, "SERVO": 0x04, "SHIFT": 0x05,
    "I2C": 0x06, "ONEWIRE": 0x07, "STEPPER": 0x08, "ENCODER": 0x09, "SERIAL": 0x0A,
    "PULLUP": 0x0B, "IGNORE": 0x7F,
}
PIN_MODE_NAMES = {v: k for k, v in PIN_MODES.items()}

#: I2C_REQUEST read/write mode (bits 4..3 of the second byte)
I2C_WRITE = 0
I2C_READ_ONCE = 1
I2C_READ_CONTINUOUSLY = 2
I2C_STOP_READING = 3
I2C_MODE_NAMES = {0: "write", 1: "read once", 2: "read continuously", 3: "stop reading"}

#: StandardFirmata's limit on continuous I2C queries (``MAX_QUERIES``)
MAX_I2C_QUERIES = 8
#: StandardFirmata's default sampling interval, ms
DEFAULT_SAMPLING_INTERVAL_MS = 19
#: Firmata's string for a read that got fewer bytes than requested (no ACK, or a short device)
TOO_FEW_BYTES = "I2C: Too few bytes received"

#: connect(): silence after opening before the first query (past the bootloader's window)
FIRST_QUERY_S = 2.0
#: connect(): interval between repeated queries
QUERY_RETRY_S = 1.0
#: default timeout for a board's answer to one request
DEFAULT_REPLY_TIMEOUT_S = 5.0
#: largest sysex frame the parser collects before giving up on it
MAX_SYSEX_BYTES = 4096
#: messages kept for wait_for(); the oldest are dropped beyond this
INBOX_LIMIT = 4096


# ---------------------------------------------------------------------------------------------
# 7-bit helpers

def _check7(name: str, value: int) -> int:
    if not (isinstance(value, int) and 0 <= value <= 0x7F):
        raise ValueError(f"{name} must be 0..127, got {value!r}")
    return value


def _check14(name: str, value: int) -> int:
    if not (isinstance(value, int) and 0 <= value <= 0x3FFF):
        raise ValueError(f"{name} must be 0..16383, got {value!r}")
    return value


def to_7bit_pairs(values: Iterable[int]) -> bytes:
    """Each value (0..16383, usually a byte) as LSB (bits 0-6), MSB (bits 7-13)."""
    values = tuple(values)
    for v in values:
        _check14("value", v)
    return bytes([b for v in values for b in (v & 0x7F, v >> 7)])


def from_7bit_pairs(data: bytes) -> list[int]:
    """Inverse of :func:`to_7bit_pairs`; `data` must have an even length."""
    if len(data) % 2:
        raise ValueError("odd number of 7-bit bytes")
    return [lo | (hi << 7) for lo, hi in zip(data[0::2], data[1::2])]


def _to_7bit_le(value: int, min_bytes: int = 1) -> bytes:
    """A non-negative integer as 7-bit little-endian bytes (EXTENDED_ANALOG, pin state)."""
    if not (isinstance(value, int) and value >= 0):
        raise ValueError(f"value must be a non-negative integer, got {value!r}")
    out = bytearray()
    while value or len(out) < min_bytes:
        out.append(value & 0x7F)
        value >>= 7
    return bytes(out)


def _from_7bit_le(data: bytes) -> int:
    return sum(b << (7 * i) for i, b in enumerate(data))


def _sysex(command: int, payload: bytes = b"") -> bytes:
    return bytes((START_SYSEX, command)) + payload + bytes((END_SYSEX,))


# ---------------------------------------------------------------------------------------------
# messages: one frozen dataclass per kind; encode() gives the bytes, the parser gives them back


class Message:
    """Base of every decoded Firmata message."""

    def encode(self) -> bytes:  # pragma: no cover - every subclass overrides
        raise NotImplementedError


@dataclass(frozen=True)
class DigitalMessage(Message):
    port: int
    value: int

    def encode(self) -> bytes:
        if not 0 <= self.port <= 15:
            raise ValueError(f"digital port must be 0..15, got {self.port}")
        _check14("port value", self.value)
        return bytes((DIGITAL_MESSAGE | self.port, self.value & 0x7F, self.value >> 7))


@dataclass(frozen=True)
class AnalogMessage(Message):
    """Board → host: an analog report of channel `pin`; host → board: analog (PWM) write."""
    pin: int
    value: int

    def encode(self) -> bytes:
        if not 0 <= self.pin <= 15:
            raise ValueError(f"analog message pin must be 0..15, got {self.pin}")
        _check14("analog value", self.value)
        return bytes((ANALOG_MESSAGE | self.pin, self.value & 0x7F, self.value >> 7))


@dataclass(frozen=True)
class ReportAnalog(Message):
    channel: int
    enable: int

    def encode(self) -> bytes:
        if not 0 <= self.channel <= 15:
            raise ValueError(f"analog channel must be 0..15, got {self.channel}")
        return bytes((REPORT_ANALOG | self.channel, _check7("enable", self.enable)))


@dataclass(frozen=True)
class ReportDigital(Message):
    port: int
    enable: int

    def encode(self) -> bytes:
        if not 0 <= self.port <= 15:
            raise ValueError(f"digital port must be 0..15, got {self.port}")
        return bytes((REPORT_DIGITAL | self.port, _check7("enable", self.enable)))


@dataclass(frozen=True)
class SetPinMode(Message):
    pin: int
    mode: int

    def encode(self) -> bytes:
        return bytes((SET_PIN_MODE, _check7("pin", self.pin), _check7("mode", self.mode)))


@dataclass(frozen=True)
class SetDigitalPinValue(Message):
    pin: int
    value: int

    def encode(self) -> bytes:
        return bytes((SET_DIGITAL_PIN_VALUE, _check7("pin", self.pin), _check7("value", self.value)))


@dataclass(frozen=True)
class ProtocolVersion(Message):
    """REPORT_VERSION from the board: the Firmata protocol version (2.5 for StandardFirmata 2.5)."""
    major: int
    minor: int

    def encode(self) -> bytes:
        return bytes((REPORT_VERSION, _check7("major", self.major), _check7("minor", self.minor)))


@dataclass(frozen=True)
class VersionQuery(Message):
    """REPORT_VERSION sent by the host (a lone ``F9``): asks for :class:`ProtocolVersion`."""

    def encode(self) -> bytes:
        return bytes((REPORT_VERSION,))


@dataclass(frozen=True)
class SystemReset(Message):
    def encode(self) -> bytes:
        return bytes((SYSTEM_RESET,))


@dataclass(frozen=True)
class FirmwareQuery(Message):
    def encode(self) -> bytes:
        return _sysex(REPORT_FIRMWARE)


@dataclass(frozen=True)
class FirmwareReport(Message):
    """REPORT_FIRMWARE answer: the sketch's version and file name (e.g. StandardFirmata.ino)."""
    major: int
    minor: int
    name: str

    def encode(self) -> bytes:
        return _sysex(REPORT_FIRMWARE, bytes((_check7("major", self.major), _check7("minor", self.minor)))
                      + to_7bit_pairs(ord(c) for c in self.name))


@dataclass(frozen=True)
class StringData(Message):
    text: str

    def encode(self) -> bytes:
        return _sysex(STRING_DATA, to_7bit_pairs(ord(c) for c in self.text))


@dataclass(frozen=True)
class CapabilityQuery(Message):
    def encode(self) -> bytes:
        return _sysex(CAPABILITY_QUERY)


@dataclass(frozen=True)
class CapabilityResponse(Message):
    """Per pin, the (mode, resolution) pairs it supports."""
    pins: tuple[tuple[tuple[int, int], ...], ...]

    def encode(self) -> bytes:
        out = bytearray()
        for modes in self.pins:
            for mode, resolution in modes:
                if _check7("mode", mode) == 0x7F:
                    raise ValueError("mode 0x7F cannot appear in a capability list")
                out += bytes((mode, _check7("resolution", resolution)))
            out.append(0x7F)
        return _sysex(CAPABILITY_RESPONSE, bytes(out))

    def modes_of(self, pin: int) -> dict[int, int]:
        return dict(self.pins[pin])


@dataclass(frozen=True)
class AnalogMappingQuery(Message):
    def encode(self) -> bytes:
        return _sysex(ANALOG_MAPPING_QUERY)


@dataclass(frozen=True)
class AnalogMappingResponse(Message):
    """Per pin, its analog channel, or None for a pin without one."""
    channels: tuple[int | None, ...]

    def encode(self) -> bytes:
        out = bytearray()
        for ch in self.channels:
            if ch is None:
                out.append(0x7F)
            elif _check7("channel", ch) == 0x7F:
                raise ValueError("channel 127 means 'no channel'; use None")
            else:
                out.append(ch)
        return _sysex(ANALOG_MAPPING_RESPONSE, bytes(out))


@dataclass(frozen=True)
class PinStateQuery(Message):
    pin: int

    def encode(self) -> bytes:
        return _sysex(PIN_STATE_QUERY, bytes((_check7("pin", self.pin),)))


@dataclass(frozen=True)
class PinStateResponse(Message):
    pin: int
    mode: int
    state: int

    def encode(self) -> bytes:
        return _sysex(PIN_STATE_RESPONSE, bytes((_check7("pin", self.pin), _check7("mode", self.mode)))
                      + _to_7bit_le(self.state))


@dataclass(frozen=True)
class ExtendedAnalog(Message):
    """Analog write to any pin with any resolution (value as 7-bit little-endian bytes)."""
    pin: int
    value: int

    def encode(self) -> bytes:
        return _sysex(EXTENDED_ANALOG, bytes((_check7("pin", self.pin),)) + _to_7bit_le(self.value))


@dataclass(frozen=True)
class SamplingInterval(Message):
    ms: int

    def encode(self) -> bytes:
        _check14("sampling interval", self.ms)
        return _sysex(SAMPLING_INTERVAL, bytes((self.ms & 0x7F, self.ms >> 7)))


@dataclass(frozen=True)
class I2CConfig(Message):
    """Enables I2C on the board; `delay_us` is waited between a register write and the read."""
    delay_us: int = 0
    extra: bytes = b""

    def encode(self) -> bytes:
        _check14("I2C read delay", self.delay_us)
        for b in self.extra:
            _check7("I2C config byte", b)
        return _sysex(I2C_CONFIG, bytes((self.delay_us & 0x7F, self.delay_us >> 7)) + self.extra)


@dataclass(frozen=True)
class I2CRequest(Message):
    """An I2C transaction for the board to perform.

    `mode` is one of :data:`I2C_WRITE`, :data:`I2C_READ_ONCE`, :data:`I2C_READ_CONTINUOUSLY`,
    :data:`I2C_STOP_READING`. `values` are the data words: for a write, the bytes to send; for a
    read, ``(count,)`` or ``(register, count)``; for stop, empty.
    """
    address: int
    mode: int
    values: tuple[int, ...] = ()
    auto_restart: bool = False
    ten_bit: bool = False

    def encode(self) -> bytes:
        if not 0 <= self.address <= 0x3FF:
            raise ValueError(f"I2C address must be 0..1023, got {self.address}")
        if self.mode not in I2C_MODE_NAMES:
            raise ValueError(f"I2C mode must be 0..3, got {self.mode}")
        second = (self.mode << 3) | (self.address >> 7) | (0x40 if self.auto_restart else 0) \
            | (0x20 if self.ten_bit else 0)
        return _sysex(I2C_REQUEST, bytes((self.address & 0x7F, second)) + to_7bit_pairs(self.values))

    @property
    def register(self) -> int | None:
        return self.values[0] if self.mode in (I2C_READ_ONCE, I2C_READ_CONTINUOUSLY) \
            and len(self.values) == 2 else None


@dataclass(frozen=True)
class I2CReply(Message):
    """Bytes read from `address`. `register` is the one written before the read (StandardFirmata
    reports 0 when the request named none).

    A read that got fewer bytes than requested (on an AVR: nothing ACKed the address) is announced
    by STRING_DATA "I2C: Too few bytes received" right before the reply; :class:`Firmata` then sets
    `short`. The reply itself differs between StandardFirmata versions: newer ones send only the
    bytes received (none), released 2.5.x sketches send the requested count padded with whatever
    their receive buffer held. So `short` or a short `data` both mean "no device". (`short` is
    not part of the wire format and does not take part in comparisons.)
    """
    address: int
    register: int
    data: bytes
    short: bool = field(default=False, compare=False)

    def encode(self) -> bytes:
        _check14("address", self.address)
        _check14("register", self.register)
        return _sysex(I2C_REPLY, to_7bit_pairs((self.address, self.register)) + to_7bit_pairs(self.data))


@dataclass(frozen=True)
class Sysex(Message):
    """A sysex frame of a command this client does not decode."""
    command: int
    data: bytes

    def encode(self) -> bytes:
        return _sysex(_check7("command", self.command), bytes(_check7("data", b) for b in self.data))


@dataclass(frozen=True)
class Malformed(Message):
    """A sysex frame that cannot be decoded; `raw` holds what arrived (F0 …, with or without F7)."""
    command: int | None
    reason: str
    raw: bytes

    def encode(self) -> bytes:
        return self.raw


# ---------------------------------------------------------------------------------------------
# decoding sysex payloads

def _decode_sysex(command: int, data: bytes, frame: bytes) -> Message:
    """The message of a sysex frame (`frame`: its bytes between START_SYSEX and END_SYSEX, `command`
    its first and `data` the rest)."""
    def bad(reason: str) -> Malformed:
        return Malformed(command, reason, bytes((START_SYSEX,)) + frame + bytes((END_SYSEX,)))

    n = len(data)
    if command == REPORT_FIRMWARE:
        if n == 0:
            return FirmwareQuery()
        if n < 2 or n % 2:
            return bad("REPORT_FIRMWARE needs major, minor and the name as 7-bit pairs")
        return FirmwareReport(data[0], data[1], "".join(chr(v) for v in from_7bit_pairs(data[2:])))
    if command == STRING_DATA:
        if n % 2:
            return bad("STRING_DATA with an odd number of bytes")
        return StringData("".join(chr(v) for v in from_7bit_pairs(data)))
    if command == I2C_REPLY:
        if n < 4 or n % 2:
            return bad("I2C_REPLY needs address and register pairs and data as 7-bit pairs")
        words = from_7bit_pairs(data)
        if any(v > 0xFF for v in words[2:]):
            return bad("I2C_REPLY data word larger than a byte")
        return I2CReply(words[0], words[1], bytes(words[2:]))
    if command == I2C_REQUEST:
        if n < 2 or n % 2:
            return bad("I2C_REQUEST needs address, mode and data as 7-bit pairs")
        mode_byte = data[1]
        return I2CRequest(address=data[0] | ((mode_byte & 0x07) << 7), mode=(mode_byte >> 3) & 0x03,
                          values=tuple(from_7bit_pairs(data[2:])), auto_restart=bool(mode_byte & 0x40),
                          ten_bit=bool(mode_byte & 0x20))
    if command == I2C_CONFIG:
        if n < 2:
            return bad("I2C_CONFIG needs the read delay as LSB, MSB")
        return I2CConfig(data[0] | (data[1] << 7), bytes(data[2:]))
    if command == SAMPLING_INTERVAL:
        if n != 2:
            return bad("SAMPLING_INTERVAL needs exactly LSB, MSB")
        return SamplingInterval(data[0] | (data[1] << 7))
    if command == CAPABILITY_QUERY:
        return CapabilityQuery() if n == 0 else bad("CAPABILITY_QUERY takes no data")
    if command == CAPABILITY_RESPONSE:
        pins: list[tuple[tuple[int, int], ...]] = []
        modes: list[tuple[int, int]] = []
        i = 0
        while i < n:
            if data[i] == 0x7F:
                pins.append(tuple(modes))
                modes = []
                i += 1
            elif i + 1 < n:
                modes.append((data[i], data[i + 1]))
                i += 2
            else:
                return bad("CAPABILITY_RESPONSE ends inside a (mode, resolution) pair")
        if modes:
            return bad("CAPABILITY_RESPONSE: last pin's list is not terminated by 0x7F")
        return CapabilityResponse(tuple(pins))
    if command == ANALOG_MAPPING_QUERY:
        return AnalogMappingQuery() if n == 0 else bad("ANALOG_MAPPING_QUERY takes no data")
    if command == ANALOG_MAPPING_RESPONSE:
        return AnalogMappingResponse(tuple(None if b == 0x7F else b for b in data))
    if command == PIN_STATE_QUERY:
        return PinStateQuery(data[0]) if n == 1 else bad("PIN_STATE_QUERY takes exactly one pin")
    if command == PIN_STATE_RESPONSE:
        if n < 3:
            return bad("PIN_STATE_RESPONSE needs pin, mode and state")
        return PinStateResponse(data[0], data[1], _from_7bit_le(data[2:]))
    if command == EXTENDED_ANALOG:
        if n < 2:
            return bad("EXTENDED_ANALOG needs pin and at least one value byte")
        return ExtendedAnalog(data[0], _from_7bit_le(data[1:]))
    return Sysex(command, bytes(data))


# ---------------------------------------------------------------------------------------------
# the parser


#: any status byte (bit 7 set): what ends the data bytes of a sysex frame
_STATUS_BYTE = re.compile(rb"[\x80-\xff]")


class FirmataParser:
    """Incremental parser: feed it any bytes, get back only complete, well-formed messages.

    - A status byte (bit 7 set) always starts a new message; a MIDI message cut short by one is
      dropped (its bytes are counted in :attr:`discarded`).
    - Data bytes outside a message (noise, the tail of a dropped message) are discarded.
    - A sysex frame runs from F0 to F7; a status byte inside it aborts the frame (reported as
      :class:`Malformed`) and is then parsed as the start of the next message, so a lost F7 costs
      one frame, not the rest of the stream. Frames longer than :data:`MAX_SYSEX_BYTES` are
      reported as :class:`Malformed` and skipped.
    - Sysex frames of known commands that do not fit their format become :class:`Malformed`
      messages (so a caller waiting for an I2C reply can report "malformed reply" rather than a
      timeout); unknown commands become :class:`Sysex`.

    `from_host=True` parses the other direction (what a host sends a board): there ``F9`` is a
    one-byte :class:`VersionQuery` instead of a three-byte :class:`ProtocolVersion`.
    """

    _MIDI_LENGTHS: ClassVar[dict[int, int]] = {
        DIGITAL_MESSAGE: 2, ANALOG_MESSAGE: 2, REPORT_ANALOG: 1, REPORT_DIGITAL: 1,
    }

    def __init__(self, *, from_host: bool = False, max_sysex: int = MAX_SYSEX_BYTES):
        self.from_host = from_host
        self.max_sysex = max_sysex
        self.discarded = 0
        self._status: int | None = None
        self._need = 0
        self._buf = bytearray()
        self._in_sysex = False
        self._skipping_sysex = False

    def reset(self) -> None:
        self._status = None
        self._buf.clear()
        self._in_sysex = False
        self._skipping_sysex = False

    def _length_of(self, status: int) -> int | None:
        if status < 0xF0:
            return self._MIDI_LENGTHS.get(status & 0xF0)
        if status in (SET_PIN_MODE, SET_DIGITAL_PIN_VALUE):
            return 2
        if status == REPORT_VERSION:
            return 0 if self.from_host else 2
        if status == SYSTEM_RESET:
            return 0
        return None

    def _complete(self) -> Message:
        s, d = self._status, self._buf
        assert s is not None
        hi = s & 0xF0
        if hi == DIGITAL_MESSAGE:
            return DigitalMessage(s & 0x0F, d[0] | (d[1] << 7))
        if hi == ANALOG_MESSAGE:
            return AnalogMessage(s & 0x0F, d[0] | (d[1] << 7))
        if hi == REPORT_ANALOG:
            return ReportAnalog(s & 0x0F, d[0])
        if hi == REPORT_DIGITAL:
            return ReportDigital(s & 0x0F, d[0])
        if s == SET_PIN_MODE:
            return SetPinMode(d[0], d[1])
        if s == SET_DIGITAL_PIN_VALUE:
            return SetDigitalPinValue(d[0], d[1])
        if s == REPORT_VERSION:
            return VersionQuery() if self.from_host else ProtocolVersion(d[0], d[1])
        return SystemReset()

    def feed(self, data: bytes | bytearray | Iterable[int]) -> list[Message]:
        out: list[Message] = []
        data = bytes(data)
        i, n = 0, len(data)
        while i < n:
            if self._in_sysex:
                # a frame's data bytes run up to the next status byte: take them as one slice
                # (the I2C replies of a stream are mostly such runs)
                m = _STATUS_BYTE.search(data, i)
                j = n if m is None else m.start()
                if j > i:
                    self._sysex_data(data[i:j], out)
                    i = j
                    if i == n:
                        break
                b = data[i]
                if b == END_SYSEX:
                    i += 1
                    if self._skipping_sysex:
                        self.discarded += 1
                    elif not self._buf:
                        out.append(Malformed(None, "empty sysex frame", bytes((START_SYSEX, END_SYSEX))))
                    else:
                        frame = bytes(self._buf)
                        out.append(_decode_sysex(frame[0], frame[1:], frame))
                    self.reset()
                    continue
                # a status byte inside a sysex frame: the frame is lost, the byte starts anew
                if not self._skipping_sysex:
                    command = self._buf[0] if self._buf else None
                    out.append(Malformed(command, f"sysex frame interrupted by 0x{b:02X}",
                                         bytes((START_SYSEX,)) + bytes(self._buf)))
                self.reset()
            b = data[i]
            i += 1
            if b >= 0x80:
                if self._status is not None:  # a message cut short
                    self.discarded += 1 + len(self._buf)
                self._status = None
                self._buf.clear()
                if b == START_SYSEX:
                    self._in_sysex = True
                    continue
                need = self._length_of(b)
                if need is None:  # unknown status byte, or a stray F7
                    self.discarded += 1
                    continue
                self._status, self._need = b, need
                if need == 0:
                    out.append(self._complete())
                    self._status = None
                continue
            if self._status is None:
                self.discarded += 1
                continue
            self._buf.append(b)
            if len(self._buf) == self._need:
                out.append(self._complete())
                self._status = None
                self._buf.clear()
        return out

    def _sysex_data(self, run: bytes, out: list[Message]) -> None:
        """Data bytes inside a sysex frame: stored up to `max_sysex`; the byte that finds the
        frame full reports it as Malformed and the rest of the frame is skipped."""
        if self._skipping_sysex:
            self.discarded += len(run)
            return
        buf = self._buf
        room = self.max_sysex - len(buf)
        if len(run) <= room:
            buf += run
            return
        buf += run[:room]
        out.append(Malformed(buf[0], f"sysex frame longer than {self.max_sysex} bytes",
                             bytes((START_SYSEX,)) + bytes(buf[:64])))
        self.discarded += len(buf) + 2 + (len(run) - room - 1)
        buf.clear()
        self._skipping_sysex = True


def parse(data: bytes, *, from_host: bool = False) -> list[Message]:
    """Parse a complete byte string (convenience for tests and tools)."""
    return FirmataParser(from_host=from_host).feed(data)


# ---------------------------------------------------------------------------------------------
# the client


@dataclass
class _PortTime:
    """Elapsed time as seen through the port (see the module docstring)."""
    byte_s: float
    read_timeout_s: float
    wall0: float = field(default_factory=time.monotonic)
    accounted: float = 0.0

    def count(self, nbytes: int) -> None:
        self.accounted += nbytes * self.byte_s if nbytes else self.read_timeout_s

    def now(self) -> float:
        return max(time.monotonic() - self.wall0, self.accounted)


class Firmata:
    """A Firmata client on an open pyserial port (anything with ``read``, ``write``,
    ``in_waiting`` and ``timeout``).

    Typical use::

        with Firmata.open("softloop://regulator-bench") as board:
            print(board.firmware.name, board.version)
            reply = board.i2c_read_once(38, 2, register=19)

    Every message the board sends is parsed, folded into the state attributes (:attr:`version`,
    :attr:`firmware`, :attr:`strings`, :attr:`analog`, :attr:`digital`) and queued; :meth:`wait_for`
    takes the first queued message that matches and leaves the others for later callers.
    """

    def __init__(self, port, *, name: str | None = None,
                 reply_timeout_s: float = DEFAULT_REPLY_TIMEOUT_S):
        self.port = port
        self.name = name or getattr(port, "port", None) or repr(port)
        self.reply_timeout_s = reply_timeout_s
        baud = getattr(port, "baudrate", None) or transport.FIRMATA_BAUD
        timeout = getattr(port, "timeout", None)
        self._time = _PortTime(byte_s=10.0 / baud, read_timeout_s=float(timeout or 0.0))
        self.parser = FirmataParser()
        self.inbox: deque[Message] = deque(maxlen=INBOX_LIMIT)
        self._received = 0          # messages ever queued (wait_for resumes by it)
        #: every STRING_DATA text the board sent, oldest first (bounded)
        self.strings: deque[str] = deque(maxlen=1000)
        #: Malformed frames seen (bounded)
        self.malformed: deque[Malformed] = deque(maxlen=100)
        self.version: ProtocolVersion | None = None
        self.firmware: FirmwareReport | None = None
        self.analog: dict[int, int] = {}
        self.digital: dict[int, int] = {}
        self.sampling_interval_ms = DEFAULT_SAMPLING_INTERVAL_MS
        self.bytes_received = 0
        self._i2c_enabled = False
        self._too_few_pending = False
        self._unsynced = False
        self._queries: dict[int, tuple[int, int | None]] = {}

    # ----- opening and closing

    @classmethod
    def open(cls, port: str, *, timeout_s: float = DEFAULT_REPLY_TIMEOUT_S,
             baudrate: int = transport.FIRMATA_BAUD) -> "Firmata":
        """Open `port`, wait for StandardFirmata to announce itself, return the client."""
        ser = transport.open_port(port, baudrate=baudrate)
        board = cls(ser, name=port, reply_timeout_s=timeout_s)
        try:
            board.connect(timeout_s)
        except BaseException:
            board.close()
            raise
        return board

    def connect(self, timeout_s: float | None = None) -> tuple[ProtocolVersion | None, FirmwareReport]:
        """Wait for REPORT_VERSION and REPORT_FIRMWARE, querying after a quiet period.

        Returns (version, firmware); `version` may be None if only the firmware answered.
        Raises :class:`FirmataTimeout` ``"no Firmata answer on PORT within N s"``.
        """
        timeout_s = self.reply_timeout_s if timeout_s is None else timeout_s
        start = self.now()
        next_query = start + FIRST_QUERY_S
        while not (self.version and self.firmware):
            t = self.now()
            if t - start >= timeout_s:
                break
            if t >= next_query:
                if self.firmware is None:
                    self.send(FirmwareQuery())
                if self.version is None:
                    self.send(VersionQuery())
                next_query = t + QUERY_RETRY_S
            self.poll()
        if self.firmware is None:
            extra = ""
            if self.bytes_received:
                extra = f" ({self.bytes_received} bytes received, none of them a Firmata version report)"
            raise FirmataTimeout(f"no Firmata answer on {self.name} within {timeout_s:g} s{extra}")
        # the answers are in; drop them from the queue (they are kept in .version / .firmware)
        self.discard(lambda m: isinstance(m, (ProtocolVersion, FirmwareReport)))
        return self.version, self.firmware

    def sync(self, timeout_s: float | None = None) -> None:
        """Return once the board has handled everything sent so far.

        StandardFirmata handles its input in order, so the answer to a query sent now (a
        PIN_STATE_QUERY of pin 0, which changes nothing) means every earlier command, I2C writes
        included, has been carried out. With ``softloop://`` this also lets virtual time run until
        then, as it would have run on a real board.
        """
        self.discard(lambda m: isinstance(m, PinStateResponse) and m.pin == 0)
        self.send(PinStateQuery(0))
        self.wait_for(lambda m: isinstance(m, PinStateResponse) and m.pin == 0, timeout_s,
                      "answer to a PIN_STATE_QUERY")
        self._unsynced = False

    def close(self) -> None:
        """Stop the continuous reads this client started, wait until the board has carried out
        what was sent (:meth:`sync`, best effort) and close the port."""
        try:
            for address in list(self._queries):
                self.i2c_stop_reading(address)
            if self._unsynced and self.firmware is not None:
                self.sync(min(self.reply_timeout_s, 1.0))
        except Exception:  # the port may already be gone; closing must not raise over it
            pass
        try:
            self.port.close()
        except Exception:
            pass

    def __enter__(self) -> "Firmata":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ----- low-level I/O

    def now(self) -> float:
        """Seconds since the client was made, as far as the port can tell (see module docstring)."""
        return self._time.now()

    def send(self, message: Message | bytes) -> None:
        data = message if isinstance(message, (bytes, bytearray)) else message.encode()
        self._unsynced = True
        port = self.port
        try:
            port.write(data)
            flush = getattr(port, "flush", None)
            if flush is not None:
                flush()
        except transport.IO_ERRORS as exc:
            raise transport.vanished(self.name, exc) from exc

    def poll(self) -> list[Message]:
        """One read from the port (blocking at most one read timeout) and what arrived with it;
        returns the new messages."""
        port = self.port
        try:
            waiting = port.in_waiting
            data = port.read(waiting or 1)
            if not waiting and data:
                # the first byte of a burst (a USB packet carries several): take the rest with it
                more = port.in_waiting
                if more:
                    data += port.read(more)
        except transport.IO_ERRORS as exc:
            raise transport.vanished(self.name, exc) from exc
        self._time.count(len(data))
        self.bytes_received += len(data)
        messages = self.parser.feed(data)
        for m in messages:
            self._dispatch(m)
        return messages

    def _dispatch(self, m: Message) -> None:
        if isinstance(m, I2CReply) and self._too_few_pending:
            m = replace(m, short=True)   # announced by the string that came right before it
        self._too_few_pending = isinstance(m, StringData) and m.text == TOO_FEW_BYTES
        if isinstance(m, (ProtocolVersion, FirmwareReport)):
            if isinstance(m, ProtocolVersion):
                self.version = m
            else:
                self.firmware = m
            # a newer report supersedes a queued one (the start-up blink and the answers to the
            # queries connect() sent would otherwise linger in front of every later wait)
            self.discard(lambda old: type(old) is type(m))
        elif isinstance(m, StringData):
            self.strings.append(m.text)
        elif isinstance(m, AnalogMessage):
            self.analog[m.pin] = m.value
        elif isinstance(m, DigitalMessage):
            self.digital[m.port] = m.value
        elif isinstance(m, Malformed):
            self.malformed.append(m)
        self.inbox.append(m)
        self._received += 1

    def _take(self, predicate: Callable[[Message], bool], start: int = 0) -> Message | None:
        """Take the first queued message from index `start` on that satisfies `predicate`."""
        inbox = self.inbox
        for i in range(start, len(inbox)):
            m = inbox[i]
            if predicate(m):
                del inbox[i]
                return m
        return None

    def discard(self, predicate: Callable[[Message], bool]) -> int:
        """Drop queued messages that match; returns how many."""
        keep = [m for m in self.inbox if not predicate(m)]
        dropped = len(self.inbox) - len(keep)
        self.inbox.clear()
        self.inbox.extend(keep)
        return dropped

    def wait_for(self, predicate: Callable[[Message], bool], timeout_s: float | None = None,
                 what: str = "answer", fail: Callable[[Message], str | None] | None = None) -> Message:
        """Read until a message satisfies `predicate` and return it (taken off the queue).

        `fail` may map a message to an error text; such a message raises :class:`MalformedReply`.
        Raises :class:`FirmataTimeout` ``"no WHAT from PORT within N s"`` when time runs out.
        """
        timeout_s = self.reply_timeout_s if timeout_s is None else timeout_s

        def match(m: Message) -> bool:
            return predicate(m) or (fail is not None and fail(m) is not None)

        start = self.now()
        tried = None    # messages received when the queue was last looked through
        while True:
            # only what arrived since the last look needs trying (the queue may have lost
            # entries meanwhile, to a full queue or a superseded report: count from its end)
            new = len(self.inbox) if tried is None else self._received - tried
            m = self._take(match, max(0, len(self.inbox) - new))
            tried = self._received
            if m is not None:
                reason = fail(m) if fail is not None else None
                if reason is not None and not predicate(m):
                    raise MalformedReply(f"{reason} from {self.name}")
                return m
            if self.now() - start >= timeout_s:
                raise FirmataTimeout(f"no {what} from {self.name} within {timeout_s:g} s")
            self.poll()

    # ----- queries

    def query_firmware(self, timeout_s: float | None = None) -> FirmwareReport:
        self.send(FirmwareQuery())
        m = self.wait_for(lambda m: isinstance(m, FirmwareReport), timeout_s, "REPORT_FIRMWARE answer")
        return m  # type: ignore[return-value]

    def query_version(self, timeout_s: float | None = None) -> ProtocolVersion:
        self.send(VersionQuery())
        return self.wait_for(lambda m: isinstance(m, ProtocolVersion), timeout_s,  # type: ignore
                             "REPORT_VERSION answer")

    def query_capabilities(self, timeout_s: float | None = None) -> CapabilityResponse:
        self.send(CapabilityQuery())
        return self.wait_for(lambda m: isinstance(m, CapabilityResponse), timeout_s,  # type: ignore
                             "CAPABILITY_RESPONSE",
                             fail=malformed_of(CAPABILITY_RESPONSE, "malformed CAPABILITY_RESPONSE"))

    def query_analog_mapping(self, timeout_s: float | None = None) -> AnalogMappingResponse:
        self.send(AnalogMappingQuery())
        return self.wait_for(lambda m: isinstance(m, AnalogMappingResponse), timeout_s,  # type: ignore
                             "ANALOG_MAPPING_RESPONSE")

    def query_pin_state(self, pin: int, timeout_s: float | None = None) -> PinStateResponse:
        self.send(PinStateQuery(pin))
        return self.wait_for(lambda m: isinstance(m, PinStateResponse) and m.pin == pin,  # type: ignore
                             timeout_s, f"PIN_STATE_RESPONSE for pin {pin}",
                             fail=malformed_of(PIN_STATE_RESPONSE, "malformed PIN_STATE_RESPONSE"))

    # ----- pins and reporting

    def set_pin_mode(self, pin: int, mode: int | str) -> None:
        if isinstance(mode, str):
            try:
                mode = PIN_MODES[mode.upper()]
            except KeyError:
                raise ValueError(f"unknown pin mode {mode!r}; one of {', '.join(PIN_MODES)}") from None
        self.send(SetPinMode(pin, mode))

    def digital_write(self, pin: int, value: int | bool) -> None:
        self.send(SetDigitalPinValue(pin, 1 if value else 0))

    def digital_port_write(self, port: int, mask: int) -> None:
        self.send(DigitalMessage(port, mask & 0xFF))

    def report_analog(self, channel: int, enable: bool = True) -> None:
        self.send(ReportAnalog(channel, 1 if enable else 0))

    def report_digital(self, port: int, enable: bool = True) -> None:
        self.send(ReportDigital(port, 1 if enable else 0))

    def analog_write(self, pin: int, value: int) -> None:
        """PWM / analog output: the short ANALOG message where it fits, else EXTENDED_ANALOG."""
        if 0 <= pin <= 15 and 0 <= value <= 0x3FFF:
            self.send(AnalogMessage(pin, value))
        else:
            self.extended_analog(pin, value)

    def extended_analog(self, pin: int, value: int) -> None:
        self.send(ExtendedAnalog(pin, value))

    def set_sampling_interval(self, ms: int) -> None:
        """How often the board reports analog inputs and continuous I2C reads (1..16383 ms)."""
        if not (isinstance(ms, int) and 1 <= ms <= 0x3FFF):
            raise ValueError(f"sampling interval must be 1..16383 ms, got {ms}")
        self.send(SamplingInterval(ms))
        self.sampling_interval_ms = ms

    def system_reset(self) -> None:
        """SYSTEM_RESET: the board stops I2C queries and reporting and resets its pins."""
        self.send(SystemReset())
        self._queries.clear()
        self._i2c_enabled = False

    # ----- I2C

    def i2c_config(self, delay_us: int = 0) -> None:
        """I2C_CONFIG: enables I2C on the board (StandardFirmata calls ``Wire.begin()`` here)."""
        self.send(I2CConfig(delay_us))
        self._i2c_enabled = True

    def _ensure_i2c(self) -> None:
        if not self._i2c_enabled:
            self.i2c_config()

    @staticmethod
    def _check_address(address: int) -> None:
        if not (isinstance(address, int) and 0 <= address <= 0x7F):
            raise ValueError(f"I2C address must be 0..127 (7-bit), got {address!r}")

    def i2c_write(self, address: int, data: Iterable[int]) -> None:
        """Write bytes to `address`. StandardFirmata does not answer writes, even unacknowledged."""
        self._check_address(address)
        data = bytes(data)
        self._ensure_i2c()
        self.send(I2CRequest(address, I2C_WRITE, tuple(data)))

    def _read_values(self, count: int, register: int | None) -> tuple[int, ...]:
        if not (isinstance(count, int) and 1 <= count <= 32):
            raise ValueError(f"I2C read count must be 1..32 (the Wire buffer), got {count!r}")
        if register is None:
            return (count,)
        if not (isinstance(register, int) and 0 <= register <= 0xFF):
            raise ValueError(f"I2C register must be 0..255, got {register!r}")
        return (register, count)

    def i2c_read_once(self, address: int, count: int, register: int | None = None,
                      timeout_s: float | None = None) -> I2CReply:
        """Read `count` bytes (after writing `register`, if given) and return the reply.

        Nothing acknowledged at the address when the reply is :attr:`I2CReply.short` or its data
        is shorter than `count` (see :class:`I2CReply`).
        """
        self._check_address(address)
        values = self._read_values(count, register)
        self._ensure_i2c()
        want_register = 0 if register is None else register

        def mine(m: Message) -> bool:
            return isinstance(m, I2CReply) and m.address == address and m.register == want_register

        self.discard(mine)  # stale replies (e.g. of a stopped continuous read)
        self.send(I2CRequest(address, I2C_READ_ONCE, values))
        return self.wait_for(mine, timeout_s, f"I2C reply from address {address}",  # type: ignore
                             fail=malformed_of(I2C_REPLY, "malformed I2C_REPLY"))

    def i2c_read_continuous(self, address: int, count: int, register: int | None = None) -> None:
        """Ask the board to read `address` once per sampling interval and report each result."""
        self._check_address(address)
        values = self._read_values(count, register)
        if address not in self._queries and len(self._queries) >= MAX_I2C_QUERIES:
            raise ValueError(f"at most {MAX_I2C_QUERIES} continuous I2C reads at once "
                             "(StandardFirmata's MAX_QUERIES)")
        self._ensure_i2c()
        self.send(I2CRequest(address, I2C_READ_CONTINUOUSLY, values))
        self._queries[address] = (count, register)

    def i2c_stop_reading(self, address: int) -> None:
        self._check_address(address)
        self.send(I2CRequest(address, I2C_STOP_READING))
        self._queries.pop(address, None)

    @property
    def continuous_reads(self) -> dict[int, tuple[int, int | None]]:
        """address → (count, register) of the continuous reads this client started."""
        return dict(self._queries)


def malformed_of(command: int, text: str) -> Callable[[Message], str | None]:
    def check(m: Message) -> str | None:
        if isinstance(m, Malformed) and m.command == command:
            return f"{text} ({m.reason})"
        return None
    return check

