"""StandardFirmata on an Arduino Uno: the example sketch of the Firmata library 2.5.x (protocol 2.5).

Follows, function by function, `examples/StandardFirmata/StandardFirmata.ino` of Firmata 2.5.7/2.5.8
with the library parts it runs on: `FirmataParser` (the input state machine), `FirmataMarshaller`
(the 7-bit encodings of every message sent), `FirmataClass` (version blink, pin mode and state
tables), the ATmega328P block of `Boards.h` and, for SERVO mode, the bookkeeping of the AVR Servo
library. `../shared/specs/devices.md` ("StandardFirmata on the Uno") restates the facts a client relies on.
Names are the sketch's own (`setPinModeCallback`, `readAndReportData`, `queryIndex`, ...), so this
file can be read next to the C++.

Behaviour a stock client sees, including the real sketch's quirks:
- Start-up: `Serial.begin(57600)`, the version blink on pin 13 (2 then 5 strobes of 210 ms off /
  40 ms on, 250 ms and 125 ms pauses: 2.125 s of `delay()`, during which the 63-byte RX ring fills
  and drops the rest), then REPORT_VERSION `F9 02 05` and REPORT_FIRMWARE `F0 79 02 05
  "StandardFirmata.ino" F7`, then `systemResetCallback()`.
- Parser: MIDI-style commands with 1 or 2 data bytes, no running status; a command byte arriving
  while data bytes are awaited is executed and the pending command stays armed. Sysex data go
  into one 64-byte buffer (MAX_DATA_BYTES); bytes past it are dropped but still counted, and the
  count minus one, truncated to a byte, is the `argc` the sketch sees. A byte 0x80-0xFF inside a
  sysex is stored like data (FF there is not a reset). `F0 F7` dispatches whatever command byte
  is left in the buffer from an earlier message. SYSTEM_RESET clears the parser and the buffer.
- Digital inputs are scanned every loop pass and a port message goes out only when the port's
  value changes; REPORT_DIGITAL sends the port at once. REPORT_ANALOG sends the channel at once
  (even when the pin is not in ANALOG mode), then at every sampling interval while the pin is
  ANALOG. The interval test is `millis() - previousMillis > samplingInterval` with
  `previousMillis += samplingInterval`: a long average of exactly `samplingInterval` ms.
- I2C: I2C_CONFIG sets the read delay (a 0 never clears an earlier one) and, once, puts pins 18/19
  in I2C mode and calls `Wire.begin()`. A short read still sends an I2C_REPLY of the requested
  length, padded with whatever the 64-byte `i2cRxData` buffer held from earlier replies (zeros at
  boot). `endTransmission()` status is never looked at. STOP_READING with one query (or none)
  stops everything whatever the address; with several it removes the first query of that address
  or, if none matches, query 0.
- SYSTEM_RESET: queries and reporting stop; analog pins go to ANALOG, digital pins to OUTPUT. A
  pin's output level is only forced LOW when it leaves PWM mode: an OUTPUT pin left HIGH stays
  HIGH (its reported state becomes 0), as on the real board. No version message is sent.
- Unknown pin modes answer STRING_DATA "Unknown pin mode"; SERIAL mode (0x0A) is silently accepted
  and changes nothing, since SerialFirmata is not compiled into StandardFirmata. Unknown commands
  and sysex commands are ignored.
- An I2C write request whose `argc` byte is 255 (an empty `F0 F7` right after an I2C write request,
  or a 256-byte one) never leaves the sketch's `for (byte i = 2; i < argc; i += 2)`: the counter
  wraps from 254 to 0. The real board stops answering until it is reset; so does this one
  (`hung` says why, and only a board reset clears it).

Not modelled (the emulation picks a defined behaviour and documents it):
- Memory the C code reaches outside its arrays: a pin number >= 20 in SET_PIN_MODE (the real
  sketch writes `pinState[pin]` out of bounds), `argv` beyond the 64-byte parser buffer,
  I2C replies longer than `i2cRxData`, a servo write to a pin whose attach failed, and the
  decode of a zero-length STRING_DATA (which overruns RAM on the real board). Here out-of-range
  reads give 0 and out-of-range writes are dropped, and the sketch carries on.
- `readPort`/`writePort` access PIN/PORT registers directly (a few cycles); here they go through
  `digitalRead`/`digitalWrite` of the port's selected pins, which costs those calls' time and, like
  `digitalWrite`, stops a PWM the timer would still run on a pin taken PWM -> INPUT -> OUTPUT.
- Servo: attach/detach/write bookkeeping, pulse widths (`servo_pulse_us`) and "Max servos
  attached" are kept; no pulse train reaches the pin, Timer1 is not taken from pins 9/10, and the
  servo interrupt's CPU time is not charged.
- No EEPROM, no SerialFirmata, no `Firmata.disableBlinkVersion()`.

Messages are written a whole message per `Serial.write` call; the runtime charges and paces every
byte of it exactly as byte-by-byte `Firmata.write` calls would.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Callable, Sequence

from mypy_extensions import mypyc_attr

from firmware_sim.arduino.pins import INPUT, INPUT_PULLUP, LOW, HIGH, OUTPUT
from firmware_sim.arduino.uno import Sketch, Uno

log = logging.getLogger(__name__)

# --- FirmataConstants.h -----------------------------------------------------------------------
FIRMATA_PROTOCOL_MAJOR_VERSION = 2
FIRMATA_PROTOCOL_MINOR_VERSION = 5
FIRMATA_FIRMWARE_MAJOR_VERSION = 2
FIRMATA_FIRMWARE_MINOR_VERSION = 5
MAX_DATA_BYTES = 64

DIGITAL_MESSAGE = 0x90        # 90|port lsb msb
ANALOG_MESSAGE = 0xE0         # E0|pin lsb msb
REPORT_ANALOG = 0xC0          # C0|channel on/off
REPORT_DIGITAL = 0xD0         # D0|port on/off
START_SYSEX = 0xF0
SET_PIN_MODE = 0xF4           # pin mode
SET_DIGITAL_PIN_VALUE = 0xF5  # pin value
END_SYSEX = 0xF7
REPORT_VERSION = 0xF9
SYSTEM_RESET = 0xFF

SERIAL_MESSAGE = 0x60
SERVO_CONFIG = 0x70
STRING_DATA = 0x71
I2C_REQUEST = 0x76
I2C_REPLY = 0x77
I2C_CONFIG = 0x78
REPORT_FIRMWARE = 0x79
EXTENDED_ANALOG = 0x6F
PIN_STATE_QUERY = 0x6D
PIN_STATE_RESPONSE = 0x6E
CAPABILITY_QUERY = 0x6B
CAPABILITY_RESPONSE = 0x6C
ANALOG_MAPPING_QUERY = 0x69
ANALOG_MAPPING_RESPONSE = 0x6A
SAMPLING_INTERVAL = 0x7A

PIN_MODE_INPUT = 0x00
PIN_MODE_OUTPUT = 0x01
PIN_MODE_ANALOG = 0x02
PIN_MODE_PWM = 0x03
PIN_MODE_SERVO = 0x04
PIN_MODE_SHIFT = 0x05
PIN_MODE_I2C = 0x06
PIN_MODE_ONEWIRE = 0x07
PIN_MODE_STEPPER = 0x08
PIN_MODE_ENCODER = 0x09
PIN_MODE_SERIAL = 0x0A
PIN_MODE_PULLUP = 0x0B
PIN_MODE_IGNORE = 0x7F

# --- Boards.h, ATmega328P with NUM_ANALOG_INPUTS == 6 (the Uno) --------------------------------
TOTAL_PINS = 20
TOTAL_ANALOG_PINS = 6
TOTAL_PORTS = (TOTAL_PINS + 7) // 8
VERSION_BLINK_PIN = 13
DEFAULT_PWM_RESOLUTION = 8
MAX_SERVOS = 12               # Servo library: 12 per 16-bit timer, one timer (Timer1) on the 328P
_PWM_PINS = frozenset((3, 5, 6, 9, 10, 11))   # digitalPinHasPWM


def IS_PIN_DIGITAL(p: int) -> bool:
    return 2 <= p <= 19       # 0 and 1 are the UART


def IS_PIN_ANALOG(p: int) -> bool:
    return 14 <= p < 14 + TOTAL_ANALOG_PINS


def IS_PIN_PWM(p: int) -> bool:
    return p in _PWM_PINS


def IS_PIN_I2C(p: int) -> bool:
    return p == 18 or p == 19


def PIN_TO_ANALOG(p: int) -> int:
    return p - 14


#: (pin, analog channel) of every analog-capable pin, in pin order (the sampling loop's scan)
_ANALOG_PINS = tuple((p, PIN_TO_ANALOG(p)) for p in range(TOTAL_PINS) if IS_PIN_ANALOG(p))


# --- StandardFirmata.ino defines --------------------------------------------------------------
I2C_WRITE = 0b00000000
I2C_READ = 0b00001000
I2C_READ_CONTINUOUSLY = 0b00010000
I2C_STOP_READING = 0b00011000
I2C_READ_WRITE_MODE_MASK = 0b00011000
I2C_10BIT_ADDRESS_MODE_MASK = 0b00100000
I2C_END_TX_MASK = 0b01000000
I2C_STOP_TX = 1
I2C_RESTART_TX = 0
I2C_MAX_QUERIES = 8
I2C_REGISTER_NOT_SPECIFIED = -1
MINIMUM_SAMPLING_INTERVAL = 1
I2C_RX_DATA_SIZE = 64         # byte i2cRxData[64]

FIRMWARE_FILE = "StandardFirmata.ino"   # what __FILE__ leaves after setFirmwareNameAndVersion


# --- C integer helpers (AVR: int is 16 bits) -------------------------------------------------
def _int16(v: int) -> int:
    v &= 0xFFFF
    return v - 0x10000 if v & 0x8000 else v


def _int8(v: int) -> int:
    v &= 0xFF
    return v - 0x100 if v & 0x80 else v


def _cdiv(a: int, b: int) -> int:
    """C integer division (truncates toward zero)."""
    q = abs(a) // abs(b)
    return q if (a >= 0) == (b > 0) else -q


def encode_byte_stream(data: Sequence[int], max_bytes: int = 0) -> list[int]:
    """FirmataMarshaller::encodeByteStream: bytes as a stream of 7-bit groups, LSB first."""
    out: list[int] = []
    if not data:
        return out
    limit = max_bytes if max_bytes else 1 << 30
    outstanding_bits = 0
    cache = data[0] & 0xFF
    for b in data:
        if len(out) >= limit:
            break
        b &= 0xFF
        out.append((cache | (b << outstanding_bits)) & 0x7F)
        cache = (b >> (7 - outstanding_bits)) & 0xFF
        outstanding_bits += 1
        while outstanding_bits >= 7 and len(out) < limit:
            out.append(cache & 0x7F)
            cache >>= 7
            outstanding_bits -= 7
    if outstanding_bits and len(out) < limit:
        out.append(((1 << outstanding_bits) - 1) & cache)
    return out


class _Argv:
    """`byte *argv` = parser buffer + 1: indices past the 64-byte buffer read 0 (see docstring)."""

    __slots__ = ("_data",)

    def __init__(self, data: bytes):
        self._data = data

    def __getitem__(self, i: int) -> int:
        return self._data[i] if 0 <= i < len(self._data) else 0


# ================================================================================================
# FirmataParser
# ================================================================================================
class FirmataParser:
    """The input state machine of FirmataParser.cpp, with its 64-byte data buffer."""

    def __init__(self, firmata: "FirmataClass", size: int = MAX_DATA_BYTES):
        self.firmata = firmata
        self.dataBuffer = bytearray(size)
        self.dataBufferSize = size
        self.executeMultiByteCommand = 0
        self.multiByteChannel = 0
        self.waitForData = 0
        self.parsingSysex = False
        self.sysexBytesRead = 0

    def parse(self, inputData: int) -> None:
        inputData &= 0xFF
        if self.parsingSysex:
            if inputData == END_SYSEX:
                self.parsingSysex = False
                self.processSysexMessage()
            else:
                self.bufferDataAtPosition(inputData, self.sysexBytesRead)
                self.sysexBytesRead += 1
        elif self.waitForData > 0 and inputData < 128:
            self.waitForData -= 1
            self.bufferDataAtPosition(inputData, self.waitForData)
            if self.waitForData == 0 and self.executeMultiByteCommand:
                self._execute(self.executeMultiByteCommand)
                self.executeMultiByteCommand = 0
        else:
            if inputData < 0xF0:
                command = inputData & 0xF0
                self.multiByteChannel = inputData & 0x0F
            else:
                command = inputData
            if command in (ANALOG_MESSAGE, DIGITAL_MESSAGE, SET_PIN_MODE, SET_DIGITAL_PIN_VALUE):
                self.waitForData = 2
                self.executeMultiByteCommand = command
            elif command in (REPORT_ANALOG, REPORT_DIGITAL):
                self.waitForData = 1
                self.executeMultiByteCommand = command
            elif command == START_SYSEX:
                self.parsingSysex = True
                self.sysexBytesRead = 0
            elif command == SYSTEM_RESET:
                self.systemReset()
            elif command == REPORT_VERSION:
                self.firmata.printVersion()

    def silent(self, inputData: int) -> bool:
        """Whether `parse(inputData)` would only change the parser's state (no command run, no
        reply): a byte inside a sysex other than END_SYSEX, a data byte a command still waits
        beyond, or a command byte other than SYSTEM_RESET and REPORT_VERSION."""
        inputData &= 0xFF
        if self.parsingSysex:
            return inputData != END_SYSEX
        if self.waitForData > 0 and inputData < 128:
            return self.waitForData > 1 or not self.executeMultiByteCommand
        return inputData not in (SYSTEM_RESET, REPORT_VERSION)

    def _execute(self, command: int) -> None:
        buf, f = self.dataBuffer, self.firmata
        if command == ANALOG_MESSAGE:
            f.dispatch(ANALOG_MESSAGE, self.multiByteChannel, (buf[0] << 7) + buf[1])
        elif command == DIGITAL_MESSAGE:
            f.dispatch(DIGITAL_MESSAGE, self.multiByteChannel, (buf[0] << 7) + buf[1])
        elif command == SET_PIN_MODE:
            f.dispatch(SET_PIN_MODE, buf[1], buf[0])
        elif command == SET_DIGITAL_PIN_VALUE:
            f.dispatch(SET_DIGITAL_PIN_VALUE, buf[1], buf[0])
        elif command == REPORT_ANALOG:
            f.dispatch(REPORT_ANALOG, self.multiByteChannel, buf[0])
        elif command == REPORT_DIGITAL:
            f.dispatch(REPORT_DIGITAL, self.multiByteChannel, buf[0])

    def bufferDataAtPosition(self, data: int, pos: int) -> bool:
        """Store unless past the buffer; no overflow callback is attached by FirmataClass."""
        overflow = pos >= self.dataBufferSize
        if not overflow:
            self.dataBuffer[pos] = data & 0xFF
        return overflow

    def decodeByteStream(self, bytec: int, offset: int) -> int:
        """In-place 7-bit pair decode starting at `offset`. The C code walks `bytec` bytes
        whatever the buffer size; here reads past the buffer give 0 and writes there are
        dropped, so walking further than twice the buffer changes nothing and is cut short."""
        buf, size = self.dataBuffer, self.dataBufferSize
        bytec = min(bytec, 2 * size + 2)
        i = decoded = 0
        while i < bytec:
            lo = buf[offset + i] if offset + i < size else 0
            i += 1
            hi = buf[offset + i] if offset + i < size else 0
            if offset + decoded < size:
                buf[offset + decoded] = (lo | (hi << 7)) & 0xFF
            decoded += 1
            i += 1
        return decoded

    def processSysexMessage(self) -> None:
        buf = self.dataBuffer
        command = buf[0]                      # stale when the sysex was empty (F0 F7)
        if command == REPORT_FIRMWARE:
            if self.sysexBytesRead >= 3:
                end = 3 + self.decodeByteStream(self.sysexBytesRead - 3, 3)
                self.bufferDataAtPosition(0, end)
            self.firmata.printFirmwareVersion()
        elif command == STRING_DATA:
            # size_t arithmetic: an empty message underflows (the real board overruns RAM here)
            bytec = (self.sysexBytesRead - 1) & 0xFFFFFFFF
            end = 1 + self.decodeByteStream(bytec, 1)
            self.bufferDataAtPosition(0, end)
            self.firmata.dispatch_string(bytes(buf[1:min(end, self.dataBufferSize)]))
        else:
            argc = (self.sysexBytesRead - 1) & 0xFF     # the sketch's `byte argc`
            self.firmata.dispatch_sysex(command, argc, _Argv(bytes(buf[1:])))

    def systemReset(self) -> None:
        self.waitForData = 0
        self.executeMultiByteCommand = 0
        self.multiByteChannel = 0
        for i in range(self.dataBufferSize):
            self.dataBuffer[i] = 0
        self.parsingSysex = False
        self.sysexBytesRead = 0
        self.firmata.dispatch_system_reset()


# ================================================================================================
# FirmataClass (Firmata.cpp + FirmataMarshaller.cpp), bound to one sketch's Serial and pins
# ================================================================================================
@mypyc_attr(allow_interpreted_subclasses=True)   # tests record what it sends
class FirmataClass:
    def __init__(self, sketch: Sketch):
        self._sketch = sketch
        self.parser = FirmataParser(self)
        self.pinConfig = [0] * TOTAL_PINS     # C globals start at zero (= INPUT)
        self.pinState = [0] * TOTAL_PINS      # int, 16-bit
        self.firmwareVersionVector = b""
        self.blinkVersionDisabled = False
        self._callbacks: dict[int, Callable] = {}

    # --- set-up ---------------------------------------------------------------------------------
    def setFirmwareNameAndVersion(self, name: str, major: int, minor: int) -> None:
        base = name.replace("\\", "/").rsplit("/", 1)[-1]
        cut = base.find(".cpp")
        if cut >= 0:
            base = base[:cut]
        self.firmwareVersionVector = bytes((major & 0xFF, minor & 0xFF)) + base.encode("latin-1")

    def attach(self, command: int, callback: Callable) -> None:
        self._callbacks[command] = callback

    def begin(self, speed: int) -> None:
        self._sketch.Serial.begin(speed)
        self.blinkVersion()
        self.printVersion()
        self.printFirmwareVersion()

    def blinkVersion(self) -> None:
        if self.blinkVersionDisabled:
            return
        s = self._sketch
        s.pinMode(VERSION_BLINK_PIN, OUTPUT)
        self.strobeBlinkPin(VERSION_BLINK_PIN, FIRMATA_FIRMWARE_MAJOR_VERSION, 40, 210)
        s.delay(250)
        self.strobeBlinkPin(VERSION_BLINK_PIN, FIRMATA_FIRMWARE_MINOR_VERSION, 40, 210)
        s.delay(125)

    def strobeBlinkPin(self, pin: int, count: int, onInterval: int, offInterval: int) -> None:
        s = self._sketch
        for _ in range(count):
            s.delay(offInterval)
            s.digitalWrite(pin, HIGH)
            s.delay(onInterval)
            s.digitalWrite(pin, LOW)

    # --- input ----------------------------------------------------------------------------------
    def available(self) -> int:
        return self._sketch.Serial.available()

    def processInput(self) -> None:
        inputData = self._sketch.Serial.read()
        if inputData != -1:
            self.parser.parse(inputData)

    def dispatch(self, command: int, a: int, b: int) -> None:
        cb = self._callbacks.get(command)
        if cb is not None:
            cb(a, b)

    def dispatch_sysex(self, command: int, argc: int, argv: _Argv) -> None:
        cb = self._callbacks.get(START_SYSEX)
        if cb is not None:
            cb(command, argc, argv)

    def dispatch_string(self, text: bytes) -> None:
        cb = self._callbacks.get(STRING_DATA)   # StandardFirmata attaches none
        if cb is not None:
            cb(text.split(b"\0", 1)[0])

    def dispatch_system_reset(self) -> None:
        cb = self._callbacks.get(SYSTEM_RESET)
        if cb is not None:
            cb()

    # --- output (FirmataMarshaller) -------------------------------------------------------------
    def write(self, data: int | bytes | bytearray | list[int] | tuple[int, ...]) -> None:
        if isinstance(data, int):
            data = (data & 0xFF,)
        self._sketch.Serial.write(bytes(data))

    def printVersion(self) -> None:
        self.write((REPORT_VERSION, FIRMATA_PROTOCOL_MAJOR_VERSION, FIRMATA_PROTOCOL_MINOR_VERSION))

    def printFirmwareVersion(self) -> None:
        v = self.firmwareVersionVector
        if v:
            msg = [START_SYSEX, REPORT_FIRMWARE, v[0], v[1]]
            for c in v[2:]:
                msg += encode_byte_stream((c,))
            msg.append(END_SYSEX)
            self.write(msg)

    def sendAnalog(self, pin: int, value: int) -> None:
        pin &= 0xFF
        value &= 0xFFFF
        if pin <= 0xF and value <= 0x3FFF:
            self.write([ANALOG_MESSAGE | pin] + encode_byte_stream((value & 0xFF, value >> 8), 2))
        else:
            self.write([START_SYSEX, EXTENDED_ANALOG, pin]
                       + encode_byte_stream((value & 0xFF, value >> 8)) + [END_SYSEX])

    def sendDigitalPort(self, portNumber: int, portData: int) -> None:
        portData &= 0xFFFF
        self.write([DIGITAL_MESSAGE | (portNumber & 0xF)]
                   + encode_byte_stream((portData & 0xFF, portData >> 8), 2))

    def sendSysex(self, command: int, bytev: Sequence[int]) -> None:
        msg = [START_SYSEX, command]
        for b in bytev:
            b &= 0xFF
            msg += (b & 0x7F, b >> 7)    # encodeByteStream(1, bytev + i), inlined: LSB, MSB
        msg.append(END_SYSEX)
        self.write(msg)

    def sendString(self, string: str) -> None:
        self.sendSysex(STRING_DATA, string.encode("latin-1"))

    # --- pin tables -----------------------------------------------------------------------------
    def getPinMode(self, pin: int) -> int:
        return self.pinConfig[pin] if 0 <= pin < TOTAL_PINS else 0

    def setPinMode(self, pin: int, config: int) -> None:
        if 0 <= pin < TOTAL_PINS and self.pinConfig[pin] != PIN_MODE_IGNORE:
            self.pinConfig[pin] = config & 0xFF

    def getPinState(self, pin: int) -> int:
        return self.pinState[pin] if 0 <= pin < TOTAL_PINS else 0

    def setPinState(self, pin: int, state: int) -> None:
        if 0 <= pin < TOTAL_PINS:
            self.pinState[pin] = _int16(state)


# ================================================================================================
# The Servo library (AVR), as far as a Firmata host can observe it
# ================================================================================================
MIN_PULSE_WIDTH = 544
MAX_PULSE_WIDTH = 2400
DEFAULT_PULSE_WIDTH = 1500


class Servo:
    def __init__(self, sketch: Sketch):
        self._sketch = sketch
        self.pin: int | None = None
        self.isActive = False
        self.min = 0                  # int8: (MIN_PULSE_WIDTH - min) / 4
        self.max = 0
        self.pulse_us = DEFAULT_PULSE_WIDTH

    def attach(self, pin: int, min_us: int = MIN_PULSE_WIDTH, max_us: int = MAX_PULSE_WIDTH) -> None:
        self._sketch.pinMode(pin, OUTPUT)
        self.pin = pin
        self.min = _int8(_cdiv(_int16(MIN_PULSE_WIDTH - min_us), 4))
        self.max = _int8(_cdiv(_int16(MAX_PULSE_WIDTH - max_us), 4))
        self.isActive = True

    def detach(self) -> None:
        self.isActive = False

    def attached(self) -> bool:
        return self.isActive

    def _servo_min(self) -> int:
        return MIN_PULSE_WIDTH - self.min * 4

    def _servo_max(self) -> int:
        return MAX_PULSE_WIDTH - self.max * 4

    def write(self, value: int) -> None:
        if value < MIN_PULSE_WIDTH:   # angles in degrees
            value = max(0, min(180, value))
            lo, hi = self._servo_min(), self._servo_max()
            value = _cdiv(value * (hi - lo), 180) + lo     # map(value, 0, 180, lo, hi)
        self.writeMicroseconds(value)

    def writeMicroseconds(self, value: int) -> None:
        lo, hi = self._servo_min(), self._servo_max()
        if value < lo:
            value = lo
        elif value > hi:
            value = hi
        self.pulse_us = value


#: `Sketch.idle_path` key of the loop pass that reads nothing but the serial ring and millis()
_SERIAL_ONLY = "serial-only"


class _SketchHung(Exception):
    """The C code entered a loop it never leaves; unwinds to loop(), which then does nothing."""


@dataclass
class i2c_device_info:
    addr: int = 0       # byte
    reg: int = 0        # int
    bytes: int = 0      # byte
    stopTX: int = 0     # byte


# ================================================================================================
# StandardFirmata.ino
# ================================================================================================
class StandardFirmata(Sketch):
    def __init__(self, board: Uno):
        super().__init__(board)
        self.Firmata = FirmataClass(self)
        # the sketch's globals, zero-initialised like C globals
        self.analogInputsToReport = 0
        self.reportPINs = [0] * TOTAL_PORTS
        self.previousPINs = [0] * TOTAL_PORTS
        self.portConfigInputs = [0] * TOTAL_PORTS
        self.currentMillis = 0
        self.previousMillis = 0
        self.samplingInterval = 19
        self.query = [i2c_device_info() for _ in range(I2C_MAX_QUERIES)]
        self.i2cRxData = bytearray(I2C_RX_DATA_SIZE)
        self.isI2CEnabled = False
        self.queryIndex = -1
        self.i2cReadDelayTime = 0
        self.servos = [Servo(self) for _ in range(MAX_SERVOS)]
        self.servoPinMap = [0] * TOTAL_PINS
        self.detachedServos = [0] * MAX_SERVOS
        self.detachedServoCount = 0
        self.servoCount = 0
        self.isResetting = False
        #: why the sketch is stuck in a loop it never leaves (None while it runs normally)
        self.hung: str | None = None

    # --- for rigs and tests ---------------------------------------------------------------------
    def servo_pulse_us(self, pin: int) -> int | None:
        """Commanded pulse width of the servo attached to `pin`, or None."""
        if not 0 <= pin < TOTAL_PINS:
            return None
        idx = self.servoPinMap[pin]
        if idx < MAX_SERVOS and self.servos[idx].attached() and self.servos[idx].pin == pin:
            return self.servos[idx].pulse_us
        return None

    # --- servo bookkeeping ----------------------------------------------------------------------
    def attachServo(self, pin: int, minPulse: int, maxPulse: int) -> None:
        if self.servoCount < MAX_SERVOS:
            if self.detachedServoCount > 0:
                self.servoPinMap[pin] = self.detachedServos[self.detachedServoCount - 1]
                if self.detachedServoCount > 0:
                    self.detachedServoCount -= 1
            else:
                self.servoPinMap[pin] = self.servoCount
                self.servoCount += 1
            servo = self.servos[self.servoPinMap[pin]]
            if minPulse > 0 and maxPulse > 0:
                servo.attach(pin, minPulse, maxPulse)
            else:
                servo.attach(pin)
        else:
            self.Firmata.sendString("Max servos attached")

    def detachServo(self, pin: int) -> None:
        self.servos[self.servoPinMap[pin]].detach()
        # the real test compares with servoCount, not servoCount - 1: the "last servo" branch
        # never runs and every detached index goes to the reuse list
        if self.servoPinMap[pin] == self.servoCount and self.servoCount > 0:
            self.servoCount -= 1
        elif self.servoCount > 0:
            self.detachedServoCount += 1
            self.detachedServos[self.detachedServoCount - 1] = self.servoPinMap[pin]
        self.servoPinMap[pin] = 255

    # --- I2C ------------------------------------------------------------------------------------
    def enableI2CPins(self) -> None:
        for i in range(TOTAL_PINS):
            if IS_PIN_I2C(i):
                self.setPinModeCallback(i, PIN_MODE_I2C)
        self.isI2CEnabled = True
        self.Wire.begin()

    def disableI2CPins(self) -> None:
        self.isI2CEnabled = False
        self.queryIndex = -1

    def readAndReportData(self, address: int, theRegister: int, numBytes: int, stopTX: int) -> None:
        W = self.Wire
        if theRegister != I2C_REGISTER_NOT_SPECIFIED:
            W.beginTransmission(address)
            W.write(theRegister & 0xFF)
            W.endTransmission(bool(stopTX))
            if self.i2cReadDelayTime > 0:
                self.delayMicroseconds(self.i2cReadDelayTime)
        else:
            theRegister = 0
        W.requestFrom(address, numBytes)
        if numBytes < W.available():
            self.Firmata.sendString("I2C: Too many bytes received")
        elif numBytes > W.available():
            self.Firmata.sendString("I2C: Too few bytes received")
        rx = self.i2cRxData
        rx[0] = address & 0xFF
        rx[1] = theRegister & 0xFF
        i = 0
        while i < numBytes and W.available():
            b = W.read()
            if 2 + i < I2C_RX_DATA_SIZE:
                rx[2 + i] = b
            i += 1
        count = (numBytes + 2) & 0xFF          # sendSysex takes a byte count
        self.Firmata.sendSysex(I2C_REPLY, [rx[k] if k < I2C_RX_DATA_SIZE else 0
                                           for k in range(count)])

    # --- digital ports --------------------------------------------------------------------------
    def readPort(self, port: int, bitmask: int) -> int:
        """Boards.h readPort with ARDUINO_PINOUT_OPTIMIZE: the port's pins, masked (0/1 never)."""
        out = 0
        first = port * 8
        for bit in range(8):
            pin = first + bit
            if bitmask & (1 << bit) and IS_PIN_DIGITAL(pin) and self.digitalRead(pin):
                out |= 1 << bit
        return out

    def writePort(self, port: int, value: int, bitmask: int) -> None:
        first = port * 8
        for bit in range(8):
            pin = first + bit
            if bitmask & (1 << bit) and IS_PIN_DIGITAL(pin):
                self.digitalWrite(pin, HIGH if value & (1 << bit) else LOW)

    def outputPort(self, portNumber: int, portValue: int, forceSend: bool) -> None:
        portValue &= self.portConfigInputs[portNumber]
        if forceSend or self.previousPINs[portNumber] != portValue:
            self.Firmata.sendDigitalPort(portNumber, portValue)
            self.previousPINs[portNumber] = portValue

    def checkDigitalInputs(self) -> None:
        for port in range(TOTAL_PORTS):
            if self.reportPINs[port]:
                self.outputPort(port, self.readPort(port, self.portConfigInputs[port]), False)

    # --- callbacks ------------------------------------------------------------------------------
    def setPinModeCallback(self, pin: int, mode: int) -> None:
        F = self.Firmata
        if F.getPinMode(pin) == PIN_MODE_IGNORE:
            return
        if F.getPinMode(pin) == PIN_MODE_I2C and self.isI2CEnabled and mode != PIN_MODE_I2C:
            self.disableI2CPins()
        if IS_PIN_DIGITAL(pin) and mode != PIN_MODE_SERVO:
            idx = self.servoPinMap[pin]
            if idx < MAX_SERVOS and self.servos[idx].attached():
                self.detachServo(pin)
        if IS_PIN_ANALOG(pin):
            self.reportAnalogCallback(PIN_TO_ANALOG(pin), 1 if mode == PIN_MODE_ANALOG else 0)
        if IS_PIN_DIGITAL(pin):
            if mode == PIN_MODE_INPUT or mode == PIN_MODE_PULLUP:
                self.portConfigInputs[pin // 8] |= 1 << (pin & 7)
            else:
                self.portConfigInputs[pin // 8] &= ~(1 << (pin & 7)) & 0xFF
        F.setPinState(pin, 0)
        if mode == PIN_MODE_ANALOG:
            if IS_PIN_ANALOG(pin):
                if IS_PIN_DIGITAL(pin):
                    self.pinMode(pin, INPUT)
                F.setPinMode(pin, PIN_MODE_ANALOG)
        elif mode == PIN_MODE_INPUT:
            if IS_PIN_DIGITAL(pin):
                self.pinMode(pin, INPUT)
                F.setPinMode(pin, PIN_MODE_INPUT)
        elif mode == PIN_MODE_PULLUP:
            if IS_PIN_DIGITAL(pin):
                self.pinMode(pin, INPUT_PULLUP)
                F.setPinMode(pin, PIN_MODE_PULLUP)
                F.setPinState(pin, 1)
        elif mode == PIN_MODE_OUTPUT:
            if IS_PIN_DIGITAL(pin):
                if F.getPinMode(pin) == PIN_MODE_PWM:
                    self.digitalWrite(pin, LOW)       # disable PWM
                self.pinMode(pin, OUTPUT)
                F.setPinMode(pin, PIN_MODE_OUTPUT)
        elif mode == PIN_MODE_PWM:
            if IS_PIN_PWM(pin):
                self.pinMode(pin, OUTPUT)
                self.analogWrite(pin, 0)
                F.setPinMode(pin, PIN_MODE_PWM)
        elif mode == PIN_MODE_SERVO:
            if IS_PIN_DIGITAL(pin):
                F.setPinMode(pin, PIN_MODE_SERVO)
                idx = self.servoPinMap[pin]
                if idx == 255 or not (idx < MAX_SERVOS and self.servos[idx].attached()):
                    self.attachServo(pin, -1, -1)
        elif mode == PIN_MODE_I2C:
            if IS_PIN_I2C(pin):
                F.setPinMode(pin, PIN_MODE_I2C)
        elif mode == PIN_MODE_SERIAL:
            pass                                      # FIRMATA_SERIAL_FEATURE is not compiled in
        else:
            F.sendString("Unknown pin mode")

    def setPinValueCallback(self, pin: int, value: int) -> None:
        if pin < TOTAL_PINS and IS_PIN_DIGITAL(pin):
            if self.Firmata.getPinMode(pin) == PIN_MODE_OUTPUT:
                self.Firmata.setPinState(pin, value)
                self.digitalWrite(pin, value)

    def analogWriteCallback(self, pin: int, value: int) -> None:
        if pin < TOTAL_PINS:
            mode = self.Firmata.getPinMode(pin)
            if mode == PIN_MODE_SERVO:
                if IS_PIN_DIGITAL(pin):
                    idx = self.servoPinMap[pin]
                    if idx < MAX_SERVOS:          # 255 after a failed attach: see docstring
                        self.servos[idx].write(_int16(value))
                self.Firmata.setPinState(pin, value)
            elif mode == PIN_MODE_PWM:
                if IS_PIN_PWM(pin):
                    self.analogWrite(pin, _int16(value))
                self.Firmata.setPinState(pin, value)

    def digitalWriteCallback(self, port: int, value: int) -> None:
        F = self.Firmata
        if port < TOTAL_PORTS:
            pinWriteMask = 0
            mask = 1
            lastPin = min(port * 8 + 8, TOTAL_PINS)
            for pin in range(port * 8, lastPin):
                if IS_PIN_DIGITAL(pin):
                    mode = F.getPinMode(pin)
                    if mode == PIN_MODE_OUTPUT or mode == PIN_MODE_INPUT:
                        pinValue = 1 if (value & 0xFF) & mask else 0
                        if mode == PIN_MODE_OUTPUT:
                            pinWriteMask |= mask
                        elif pinValue == 1 and F.getPinState(pin) != 1:
                            self.pinMode(pin, INPUT_PULLUP)   # ARDUINO > 100
                        F.setPinState(pin, pinValue)
                mask <<= 1
            self.writePort(port, value & 0xFF, pinWriteMask)

    def reportAnalogCallback(self, analogPin: int, value: int) -> None:
        if analogPin < TOTAL_ANALOG_PINS:
            if value == 0:
                self.analogInputsToReport &= ~(1 << analogPin)
            else:
                self.analogInputsToReport |= 1 << analogPin
                if not self.isResetting:
                    self.Firmata.sendAnalog(analogPin, self.analogRead(analogPin))

    def reportDigitalCallback(self, port: int, value: int) -> None:
        if port < TOTAL_PORTS:
            self.reportPINs[port] = value & 0xFF
            if value:
                self.outputPort(port, self.readPort(port, self.portConfigInputs[port]), True)

    def sysexCallback(self, command: int, argc: int, argv: _Argv) -> None:
        F = self.Firmata
        if command == I2C_REQUEST:
            mode = argv[1] & I2C_READ_WRITE_MODE_MASK
            if argv[1] & I2C_10BIT_ADDRESS_MODE_MASK:
                F.sendString("10-bit addressing not supported")
                return
            slaveAddress = argv[0]
            stopTX = I2C_RESTART_TX if argv[1] & I2C_END_TX_MASK else I2C_STOP_TX
            if mode == I2C_WRITE:
                self.Wire.beginTransmission(slaveAddress)
                if argc == 255:
                    # byte i: 254 + 2 wraps to 0 < 255; Wire.write fails after 32 bytes, the
                    # loop goes on forever and endTransmission is never reached
                    for i in range(2, 2 + 2 * 32, 2):
                        self.Wire.write((argv[i] + (argv[i + 1] << 7)) & 0xFF)
                    raise _SketchHung("I2C_REQUEST write with argc 255: "
                                      "for (byte i = 2; i < argc; i += 2) never ends")
                for i in range(2, argc, 2):
                    self.Wire.write((argv[i] + (argv[i + 1] << 7)) & 0xFF)
                self.Wire.endTransmission()
                self.delayMicroseconds(70)
            elif mode == I2C_READ or mode == I2C_READ_CONTINUOUSLY:
                if mode == I2C_READ_CONTINUOUSLY and self.queryIndex + 1 >= I2C_MAX_QUERIES:
                    F.sendString("too many queries")
                    return
                if argc == 6:
                    slaveRegister = argv[2] + (argv[3] << 7)
                    data = (argv[4] + (argv[5] << 7)) & 0xFF
                else:
                    slaveRegister = I2C_REGISTER_NOT_SPECIFIED
                    data = (argv[2] + (argv[3] << 7)) & 0xFF
                if mode == I2C_READ:
                    self.readAndReportData(slaveAddress, slaveRegister, data, stopTX)
                else:
                    self.queryIndex += 1
                    q = self.query[self.queryIndex]
                    q.addr, q.reg, q.bytes, q.stopTX = slaveAddress, slaveRegister, data, stopTX
            else:                                             # I2C_STOP_READING
                if self.queryIndex <= 0:
                    self.queryIndex = -1
                else:
                    skip = 0
                    for i in range(self.queryIndex + 1):
                        if self.query[i].addr == slaveAddress:
                            skip = i
                            break
                    for i in range(skip, self.queryIndex + 1):
                        if i < I2C_MAX_QUERIES:
                            src = (self.query[i + 1] if i + 1 < I2C_MAX_QUERIES
                                   else i2c_device_info())
                            dst = self.query[i]
                            dst.addr, dst.reg, dst.bytes, dst.stopTX = (src.addr, src.reg,
                                                                        src.bytes, src.stopTX)
                    self.queryIndex -= 1
        elif command == I2C_CONFIG:
            delayTime = argv[0] + (argv[1] << 7)
            if delayTime > 0:
                self.i2cReadDelayTime = delayTime
            if not self.isI2CEnabled:
                self.enableI2CPins()
        elif command == SERVO_CONFIG:
            if argc > 4:
                pin = argv[0]
                minPulse = argv[1] + (argv[2] << 7)
                maxPulse = argv[3] + (argv[4] << 7)
                if IS_PIN_DIGITAL(pin):
                    idx = self.servoPinMap[pin]
                    if idx < MAX_SERVOS and self.servos[idx].attached():
                        self.detachServo(pin)
                    self.attachServo(pin, minPulse, maxPulse)
                    self.setPinModeCallback(pin, PIN_MODE_SERVO)
        elif command == SAMPLING_INTERVAL:
            if argc > 1:
                self.samplingInterval = argv[0] + (argv[1] << 7)
                if self.samplingInterval < MINIMUM_SAMPLING_INTERVAL:
                    self.samplingInterval = MINIMUM_SAMPLING_INTERVAL
        elif command == EXTENDED_ANALOG:
            if argc > 1:
                val = argv[1]
                if argc > 2:
                    val |= argv[2] << 7
                if argc > 3:
                    val |= argv[3] << 14
                self.analogWriteCallback(argv[0], _int16(val))
        elif command == CAPABILITY_QUERY:
            msg = [START_SYSEX, CAPABILITY_RESPONSE]
            for pin in range(TOTAL_PINS):
                if IS_PIN_DIGITAL(pin):
                    msg += [PIN_MODE_INPUT, 1, PIN_MODE_PULLUP, 1, PIN_MODE_OUTPUT, 1]
                if IS_PIN_ANALOG(pin):
                    msg += [PIN_MODE_ANALOG, 10]
                if IS_PIN_PWM(pin):
                    msg += [PIN_MODE_PWM, DEFAULT_PWM_RESOLUTION]
                if IS_PIN_DIGITAL(pin):
                    msg += [PIN_MODE_SERVO, 14]
                if IS_PIN_I2C(pin):
                    msg += [PIN_MODE_I2C, 1]
                msg.append(127)
            msg.append(END_SYSEX)
            F.write(msg)
        elif command == PIN_STATE_QUERY:
            if argc > 0:
                pin = argv[0]
                msg = [START_SYSEX, PIN_STATE_RESPONSE, pin]
                if pin < TOTAL_PINS:
                    state = F.getPinState(pin)                 # signed 16-bit
                    msg.append(F.getPinMode(pin))
                    msg.append(state & 0x7F)
                    if state & 0xFF80:
                        msg.append((state >> 7) & 0x7F)
                    if state & 0xC000:
                        msg.append((state >> 14) & 0x7F)
                msg.append(END_SYSEX)
                F.write(msg)
        elif command == ANALOG_MAPPING_QUERY:
            msg = [START_SYSEX, ANALOG_MAPPING_RESPONSE]
            msg += [PIN_TO_ANALOG(p) if IS_PIN_ANALOG(p) else 127 for p in range(TOTAL_PINS)]
            msg.append(END_SYSEX)
            F.write(msg)
        elif command == SERIAL_MESSAGE:
            pass                                      # FIRMATA_SERIAL_FEATURE is not compiled in

    def systemResetCallback(self) -> None:
        self.isResetting = True
        if self.isI2CEnabled:
            self.disableI2CPins()
        for i in range(TOTAL_PORTS):
            self.reportPINs[i] = 0
            self.portConfigInputs[i] = 0
            self.previousPINs[i] = 0
        for i in range(TOTAL_PINS):
            if IS_PIN_ANALOG(i):
                self.setPinModeCallback(i, PIN_MODE_ANALOG)
            elif IS_PIN_DIGITAL(i):
                self.setPinModeCallback(i, PIN_MODE_OUTPUT)
            self.servoPinMap[i] = 255
        self.analogInputsToReport = 0
        self.detachedServoCount = 0
        self.servoCount = 0
        self.isResetting = False

    # --- setup() and loop() ---------------------------------------------------------------------
    def setup(self) -> None:
        F = self.Firmata
        F.setFirmwareNameAndVersion(FIRMWARE_FILE, FIRMATA_FIRMWARE_MAJOR_VERSION,
                                    FIRMATA_FIRMWARE_MINOR_VERSION)
        F.attach(ANALOG_MESSAGE, self.analogWriteCallback)
        F.attach(DIGITAL_MESSAGE, self.digitalWriteCallback)
        F.attach(REPORT_ANALOG, self.reportAnalogCallback)
        F.attach(REPORT_DIGITAL, self.reportDigitalCallback)
        F.attach(SET_PIN_MODE, self.setPinModeCallback)
        F.attach(SET_DIGITAL_PIN_VALUE, self.setPinValueCallback)
        F.attach(START_SYSEX, self.sysexCallback)
        F.attach(SYSTEM_RESET, self.systemResetCallback)
        F.begin(57600)
        # while (!Serial) {}: on the Uno `Serial` is always true
        self.systemResetCallback()

    def absorbs(self, byte: int) -> bool:
        """On the serial-only path (no digital port reporting), a pass that finds one byte the
        parser takes silently, before the sampling time, reads it, parses it and sets
        currentMillis: nothing else (uno.py, `Sketch.absorbs`)."""
        return self.hung is None and self.Firmata.parser.silent(byte)

    def absorb(self, byte: int, millis_value: int) -> None:
        self.Firmata.parser.parse(byte)
        self.currentMillis = millis_value

    def loop(self) -> None:
        if self.hung is not None:
            return                   # spinning in the endless loop: reads nothing, sends nothing
        try:
            self._loop()
        except _SketchHung as stuck:
            self.hung = str(stuck)
            log.warning("%s: StandardFirmata is stuck (%s); only a reset recovers",
                        self.board.name, stuck)

    def _loop(self) -> None:
        self.checkDigitalInputs()
        while self.Firmata.available():
            self.Firmata.processInput()
        self.currentMillis = self.millis()
        # nothing below changes before millis() passes previousMillis + samplingInterval
        self.wake_at_millis(self.previousMillis + self.samplingInterval + 1)
        if (self.currentMillis - self.previousMillis) & 0xFFFFFFFF > self.samplingInterval:
            self.previousMillis = (self.previousMillis + self.samplingInterval) & 0xFFFFFFFF
            # the pass changed the sketch's state: the next pass is not identical to this one
            # even when nothing was reported, so the runtime must not skip it (uno.py)
            self.state_changed()
            # for (pin = 0; pin < TOTAL_PINS; pin++) if (IS_PIN_ANALOG(pin) …; the scan only reads
            # the pin tables, so with no analog input reporting it is skipped as a whole
            if self.analogInputsToReport:
                for pin, analogPin in _ANALOG_PINS:
                    if self.Firmata.getPinMode(pin) == PIN_MODE_ANALOG:
                        if self.analogInputsToReport & (1 << analogPin):
                            self.Firmata.sendAnalog(analogPin, self.analogRead(analogPin))
            if self.queryIndex > -1:
                for i in range(self.queryIndex + 1):
                    q = self.query[i]
                    self.readAndReportData(q.addr, q.reg, q.bytes, q.stopTX)
        if not any(self.reportPINs):
            # with no digital port reporting, the next pass only checks Serial.available() and
            # millis() unless a byte has come or the sampling time is due (`currentMillis`,
            # which that pass would set, is read nowhere but right after it is set)
            self.idle_path(_SERIAL_ONLY, self.previousMillis + self.samplingInterval + 1)


SKETCH = StandardFirmata
