"""Arduino Uno (ATmega328P at 16 MHz with the ATmega16U2 USB-serial bridge) running a sketch.

Follows the AVR Arduino core as restated in `../shared/specs/devices.md` ("Arduino Uno core and Wire").

How a sketch runs in virtual time
---------------------------------
The CPU keeps its own time line `t` (ns), which runs ahead of the scheduler's `now` while a pass of
`loop()` (or `setup()`) executes. Sketch code between API calls costs nothing; every API call
charges what the AVR core spends on it (`COST_NS`), and calls that block on hardware (`delay`, a
full serial TX ring, a TWI transaction) advance `t` by the time the hardware takes.

- Outputs are scheduled at the CPU time they happen: serial bytes enter the TX line at `t`, pin
  changes are events at `t`. A reset cancels outputs not yet due.
- Inputs and the bus need the world as it is at `t`: before reading a pin or the serial ring, and
  before a TWI transaction, the Uno runs the scheduler up to `t` (`sync()`), so regulators, plant
  and serial lines are exactly where they would be at that instant.
- `delay()` only advances `t`. A sketch that sits in `delay()` therefore does not hold up the rest
  of the world: the host keeps talking to the board, and bytes it sends meanwhile pile up in the RX
  ring (and overflow) exactly as on the chip. A pass that blocks for long *and then* reads an input
  or the bus makes the world catch up inside that pass; StandardFirmata's passes only do that for
  microseconds.

`loop()` is called back to back, each pass costing `LOOP_OVERHEAD_NS` (the core's `main()` loop
and `serialEventRun()`). A pass that produced no output and read only inputs that change at known
instants (serial RX, digital and analog pins set by the rig's wiring, `millis()`/`micros()`) is
followed by identical passes until one of those inputs changes, so the Uno sleeps until the first
pass that would see the change: the next `millis()` or `micros()` step it read, or a wake-up from
an input change. This is exact for sketches whose behaviour depends on inputs and time, which is
what Arduino sketches are written to do, provided a pass that changes the sketch's own variables
without I/O says so (`Sketch.state_changed()`); a sketch that counts loop passes as a clock must
set `spin_exact = True` and pays a Python call per pass.

A pass *with* an effect (a report, a consumed serial byte) is followed by a pass that runs in full,
and that pass is often idle: it only finds the RX ring empty and millis() short of the sampling
time, then sleeps. A sketch can say so (`Sketch.idle_path(key, wake_at_millis)`): the runtime then
*replays* that pass instead of running the sketch's code. The replay is the same event at the same
instant as the pass it stands for; it brings the world up to the instant of the pass's serial read
exactly as the sketch's read would (the same nested `sync()`, so the rest of the world, and a host
waiting on the port, see the same instants), looks at the ring and at millis(), and goes to sleep
with the pass length, read offset and millis() read of the last real idle pass on the same path.
If a byte is in the ring or millis() has reached the hint, it runs the sketch's pass from its
start instead (its first read then finds the world already at its instant). With no real idle
pass on that path seen since the sketch started, the pass runs for real. `replay_idle = False`
on a board (or `REPLAY_IDLE_PASSES` before it is built) turns replays off; the tests compare
complete traces both ways.

A host message arrives one byte per byte time (174 µs at 57600 baud), and each byte costs the
sleeping CPU a pass that reads it and the replayed idle pass after it. Most bytes only move the
sketch's parser along (`Sketch.absorbs`: StandardFirmata says so for every byte its
FirmataParser takes without running a command). Such a byte is *absorbed*: when it arrives, the
runtime works out both passes at once — the pass's start on the sleeping pass grid, as `wake()`
would schedule it, the sketch's state change (`Sketch.absorb`), the pass length and millis() read
learned from the first real pass since the sketch started that absorbed a byte on the same idle
path (its millis() read short of the sampling time it started with), then the idle pass with its
replay shape — and schedules only the pass after them. It does so only when that is certain to
be what the passes would have done: the byte alone in the ring, millis() short of the path's hint
at the idle pass's read (and so at the earlier one), no event due before the idle pass has read
the ring, and that read less than a byte time away (so no byte the host sends from now on can
arrive by then). Inputs that change before that read (a pin) find the CPU running, as they would
have. One thing differs: the scheduler's `now` is not carried to the passes' read instants by
nested catch-ups, so a caller that runs the scheduler to an instant inside them finds `now`
there, not a few µs past it. `absorb_bytes = False` (or `ABSORB_BYTES`) turns absorbing off.

Reset and bootloader
--------------------
Opening the USB port pulses DTR, which resets the 328P through its 100 nF capacitor. Optiboot then
listens for an STK500 upload for `BOOT_WINDOW_NS` (its 1 s watchdog timeout, within the 0.5-1.5 s
of `../shared/specs/devices.md`), swallowing whatever arrives, and starts the sketch. `millis()` counts from
the start of the sketch (Timer0 is set up by the core's `init()`).

Not modelled: interrupts from sketches (`attachInterrupt`), EEPROM, sleep modes, the watchdog. The
16U2's forwarding to USB (4.096 ms flushes) is modelled in `UsbSerial`; the host's USB polling and
OS latency are not.
"""

from __future__ import annotations

import logging
from typing import Callable

from mypy_extensions import mypyc_attr

from bus.clock import MS, US, Event, Simulator
from bus.i2c import I2CBus
from bus.uart import UartLine

from firmware_sim.arduino.hardware_serial import HardwareSerial
from firmware_sim.arduino.pins import PinBank
from firmware_sim.arduino.wire import TwoWire

log = logging.getLogger(__name__)

F_CPU = 16_000_000
#: Timer0 overflows every 64 * 256 cycles = 1.024 ms; millis() adds 1 per overflow plus a
#: correction every 125/3 overflows (the core's FRACT_INC = 3, FRACT_MAX = 125)
TIMER0_OVERFLOW_NS = 64 * 256 * 1_000_000_000 // F_CPU
#: micros() resolution: Timer0 ticks every 64 cycles = 4 µs
MICROS_TICK_NS = 64 * 1_000_000_000 // F_CPU

#: the core's main() loop plus serialEventRun() between two loop() calls (~16 cycles: estimate)
LOOP_OVERHEAD_NS = 1 * US
#: CPU time of API calls that do not block: estimates from the AVR core's code paths at 16 MHz,
#: rounded (not measurements; analogRead follows the ATmega328P datasheet's 13 ADC clocks)
COST_NS = {
    "pinMode": 3 * US,
    "digitalWrite": 3_500,        # ~56 cycles: pin-to-port lookups, PWM turn-off, SREG save
    "digitalRead": 3_000,
    "analogWrite": 6 * US,
    "analogRead": 112 * US,       # 13 ADC clocks at 125 kHz (prescaler 128) plus set-up
    "serial_read": 2 * US,
    "serial_write": 5 * US,       # ring-buffer insert with interrupts off
    "clock": 2 * US,              # millis() / micros(): SREG save, cli, read, restore
}

_CLOCK_NS = COST_NS["clock"]


def overflows_to_millis(value: int) -> int:
    """The first Timer0 overflow count n at which millis() (n + 3n/125, unwrapped) is `value`
    or more."""
    n = (value * 125) // 128          # millis grows by 128/125 per overflow
    while n + (3 * n) // 125 < value:
        n += 1
    while n > 0 and (n - 1) + (3 * (n - 1)) // 125 >= value:
        n -= 1
    return n


BOOT_WINDOW_NS = 1000 * MS
CPU_PRIORITY = 10   # after the hardware events of the same instant
#: defaults of `Uno.replay_idle` and `Uno.absorb_bytes` (see "How a sketch runs in virtual time")
REPLAY_IDLE_PASSES = True
ABSORB_BYTES = True


class BoardReset(Exception):
    """Unwinds a sketch that was running when the board was reset."""


#: the 16U2's usbserial firmware sends what the 328P transmitted to USB when its Timer0 (clk/256)
#: overflows, every 4.096 ms, or at once when more than BUFFER_NEARLY_FULL bytes wait in its
#: 128-byte ring (LUFA Arduino-usbserial); the host therefore receives the board's output in bursts
USB_FLUSH_PERIOD_NS = 256 * 256 * 1_000_000_000 // F_CPU
USB_BUFFER_NEARLY_FULL = 96


class UsbSerial:
    """The 16U2 bridge as the host sees it: bytes in from USB, bytes out to USB, DTR."""

    def __init__(self, uno: "Uno"):
        self.uno = uno
        self._sinks: list[Callable[[bytes], None]] = []
        self._flush_event: Event | None = None
        self._flush_cb = self._flush  # bound once: a method read as a value is a new object each time
        self.opened = False

    @property
    def line_baud(self) -> float | None:
        """The rate the bridge's UART runs at (the sketch's `Serial.begin`), None before it."""
        return None if self.uno.serial.baud is None else self.uno.tx_line.baud

    def attach(self, sink: Callable[[bytes], None]) -> None:
        """Register a receiver of bytes bound for the host (called in the simulation thread)."""
        self._sinks.append(sink)

    def detach(self, sink: Callable[[bytes], None]) -> None:
        if sink in self._sinks:
            self._sinks.remove(sink)

    def host_write(self, data: bytes) -> None:
        """Bytes from the host, entering the 328P's RX line at the current virtual time."""
        self.uno.rx_line.send(data)

    def host_open(self, dtr: bool = True) -> None:
        """The host opened the port; with DTR asserted (pyserial's default) the board resets.

        What the 328P sent before the open and the bridge still holds is discarded, so a host
        never reads output from before its own open (a documented choice: a real host may read
        up to a ring's worth of such stale bytes, depending on its driver)."""
        self.opened = True
        self.uno.tx_line.take(self.uno.sim.now)
        if dtr:
            self.uno.reset()

    def host_close(self) -> None:
        self.opened = False

    def schedule_flush(self) -> None:
        """Called when the 328P queues bytes: plan the USB flush that will carry them."""
        line = self.uno.tx_line
        first = line.stop_bit_ns(1)
        if first is None:
            return
        when = -(-first // USB_FLUSH_PERIOD_NS) * USB_FLUSH_PERIOD_NS
        full = line.stop_bit_ns(USB_BUFFER_NEARLY_FULL + 1)
        if full is not None:
            when = min(when, full)
        when = max(when, self.uno.sim.now)
        if self._flush_event is not None:
            if self._flush_event.time <= when:
                return
            self._flush_event.cancel()
        self._flush_event = self.uno.sim.call_at(when, self._flush_cb)

    def _flush(self) -> None:
        self._flush_event = None
        data = self.uno.tx_line.take(self.uno.sim.now)
        if data:
            for sink in list(self._sinks):
                sink(data)
        self.schedule_flush()


@mypyc_attr(allow_interpreted_subclasses=True)   # sketches are ordinary Python modules
class Sketch:
    """Base class of sketches: subclass it, write `setup()` and `loop()` with the Arduino API.

    The API is reached through the sketch itself (`self.millis()`, `self.Serial`, `self.Wire`,
    `self.digitalWrite(...)`), so one sketch class can run on many boards at once.
    """

    #: set True if the sketch uses loop passes as a clock (see the module docstring)
    spin_exact = False

    def __init__(self, board: "Uno"):
        self.board = board
        self.Serial = board.serial
        self.Wire = board.wire

    def setup(self) -> None:
        pass

    def loop(self) -> None:
        pass

    def wake_at_millis(self, value: int) -> None:
        """Performance hint: nothing this pass read through `millis()` matters until `millis()`
        reaches `value` (mod 2**32). An idle pass then sleeps until the first pass that sees
        that value instead of waking at every millis step; behaviour is unchanged provided the
        hint is true (a sketch's `if (millis() - last > interval)` gives `last + interval + 1`)."""
        self.board.hint_millis(value)

    def idle_path(self, key: object, wake_at_millis: int) -> None:
        """Performance hint, given at the end of a pass: unless a serial byte is in the RX ring by
        the next pass's serial read, or millis() has reached `wake_at_millis` (mod 2**32) when
        that pass reads it, the next pass runs the idle path named `key` (any hashable that
        names all the state that path depends on). A pass on an idle path reads exactly one
        event-driven input, `Serial.available()` (or `read`/`peek`), finds the ring empty, reads
        `millis()` after it, gives `wake_at_millis(wake_at_millis)`, and does nothing else that
        costs time, has an effect or changes the sketch's state; its costs depend on `key`
        only. Give the hint in every pass it holds for, idle ones included: the runtime learns
        the path's timing from a real idle pass and replays it after passes with an effect
        (see the module docstring). A sketch that never calls this is run pass by pass."""
        self.board.hint_idle_path(key, wake_at_millis)

    def absorbs(self, byte: int) -> bool:
        """Performance hint for a serial byte that arrives while the CPU sleeps on an idle path
        (`idle_path`): True if the pass that then finds `byte` alone in the RX ring, with
        millis() short of the path's `wake_at_millis`, reads it, changes the sketch's own state
        as `absorb(byte, …)` does and otherwise runs as every such pass on that path does: the
        same calls at the same costs, no effect, the same idle path announced again (the costs
        depend on the path's key only). The runtime learns the timing from one real such pass
        and then works those passes out at once (see the module docstring). Must not change
        anything itself. The default says False: every pass is run."""
        return False

    def absorb(self, byte: int, millis_value: int) -> None:
        """The state change of a pass that `absorbs(byte)`; `millis_value` is what its millis()
        read returned."""
        raise NotImplementedError("a sketch whose absorbs() can say True must define absorb()")

    def state_changed(self) -> None:
        """Tell the runtime that this pass changed the sketch's own state without any I/O (for
        example `previousMillis += interval` catching up), so the next pass is not assumed to
        be identical to it and skipped."""
        self.board.output()

    # --- the Arduino API, delegated to the board ----------------------------------------------
    def millis(self) -> int:
        return self.board.millis()

    def micros(self) -> int:
        return self.board.micros()

    def delay(self, ms: int) -> None:
        self.board.delay_ns(int(ms) * MS)

    def delayMicroseconds(self, us: int) -> None:
        self.board.delay_ns(int(us) * US)

    def pinMode(self, pin: int, mode: int) -> None:
        self.board.pin_mode(pin, mode)

    def digitalWrite(self, pin: int, value: int) -> None:
        self.board.digital_write(pin, value)

    def digitalRead(self, pin: int) -> int:
        return self.board.digital_read(pin)

    def analogRead(self, pin: int) -> int:
        return self.board.analog_read(pin)

    def analogWrite(self, pin: int, value: int) -> None:
        self.board.analog_write(pin, value)


class Uno:
    """One Arduino Uno on a scheduler, with its TWI on `i2c` and its USB port as `usb`."""

    def __init__(self, sim: Simulator, i2c: I2CBus, sketch_class: type[Sketch], name: str = "uno"):
        self.sim = sim
        self.name = name
        self.sketch_class = sketch_class
        self.i2c = i2c
        self.t = 0
        self.usb = UsbSerial(self)
        self.pins = PinBank(self)
        self.serial = HardwareSerial(self)
        self._rx_ring = self.serial.rx_ring()
        self.wire = TwoWire(self, i2c)
        # the 16U2 runs its UART at whatever the sketch's Serial.begin() chose
        self.rx_line = UartLine(sim, 9600, self.serial.on_rx_byte, name=f"{name}.rx")
        self.tx_line = UartLine(sim, 9600, None, name=f"{name}.tx", on_send=self.usb.schedule_flush)
        self.sketch: Sketch | None = None
        self.resets = 0
        self._sketch_start = 0
        self._cpu_event: Event | None = None
        # bound once: a method read as a value is a new object each time
        self._loop_pass_cb, self._replay_pass_cb = self._loop_pass, self._replay_pass
        self._sleeping = False
        self._reset_pending = False
        self._outputs: list[Event] = []
        self._pass_output = False
        self._pass_start = 0
        self._pass_len = LOOP_OVERHEAD_NS
        self._millis_wake: int | None = None
        self._micros_wake: int | None = None
        self._running = False
        self._read_offset: int | None = None
        self._millis_read_t = 0
        self._millis_hint: int | None = None
        self._hint_target = -1          # the last hint's unwrapped millis() value, and
        self._hint_overflows = 0        # overflows_to_millis() of it
        self.booting = False
        #: replay idle passes a sketch announced with `Sketch.idle_path` (False: run them all)
        self.replay_idle = REPLAY_IDLE_PASSES
        #: let a catch-up with nothing due only move the clock (`_catch_up`; False: every
        #: catch-up a nested `Simulator.run`, the tests' reference)
        self.shortcut_catch_up = True
        #: passes replayed instead of run, and replays that ran the sketch's pass after all (a
        #: byte in the ring, the millis() hint reached): for tests and benchmarks
        self.replayed_passes = 0
        self.replay_fallbacks = 0
        self._idle_key: object = None
        self._idle_wake_at = 0
        #: key -> (read offset, millis() read offset, length before LOOP_OVERHEAD_NS) of the last
        #: real idle pass on that path since the sketch started
        self._idle_shapes: dict[object, tuple[int, int, int]] = {}
        self._replay: tuple[tuple[int, int, int], int, object] | None = None
        #: work out passes that absorb a serial byte at once (`Sketch.absorbs`; needs replay_idle)
        self.absorb_bytes = ABSORB_BYTES
        #: passes absorbed instead of run, for tests and benchmarks
        self.absorbed_passes = 0
        #: key -> (millis() read offset, length before LOOP_OVERHEAD_NS) of the first real pass on
        #: that idle path that absorbed one byte
        self._absorb_shapes: dict[object, tuple[int, int]] = {}
        self._sleep_key: object = None      # the idle path the sleeping CPU is on
        self._absorb_key: object = None     # this pass may be one that absorbs a byte on this path
        self._absorb_wake_at = 0            # ... if its millis() read is short of this
        self._absorbed_until = -1           # the CPU runs absorbed passes up to this instant
        #: called after every pass, run, replayed or absorbed, with its start, its end, whether the
        #: CPU sleeps after it, and when the next pass is due (None: at the next wake()); for tests
        self.on_pass: Callable[[int, int, bool, int | None], None] | None = None

    # --- reset and boot ---------------------------------------------------------------------
    def power_on(self) -> None:
        """Power-on reset. Optiboot waits only after an external reset (MCUSR.EXTRF), so the
        sketch starts at once."""
        self._reset(bootloader=False)

    def reset(self) -> None:
        """External reset (DTR pulse or the reset button): Optiboot runs first."""
        self._reset(bootloader=True)

    def _reset(self, bootloader: bool) -> None:
        self.resets += 1
        if self._cpu_event is not None:
            self._cpu_event.cancel()
            self._cpu_event = None
        self._reset_pending = self.sketch is not None and self._running
        self.sketch = None
        self._sleeping = False
        self._sleep_key = None
        self._absorbed_until = -1
        self.t = self.sim.now
        for ev in self._outputs:
            ev.cancel()
        self._outputs.clear()
        self.tx_line.flush()
        self.serial.reset()
        self.wire.reset()
        self.pins.reset()
        self.booting = bootloader
        start = self.sim.now + (BOOT_WINDOW_NS if bootloader else 0)
        self._cpu_event = self.sim.call_at(start, self._start_sketch, priority=CPU_PRIORITY)

    def _start_sketch(self) -> None:
        self.booting = False
        self._reset_pending = False
        self._cpu_event = None
        self.t = self.sim.now
        self._sketch_start = self.sim.now
        self.sketch = self.sketch_class(self)
        self._idle_shapes.clear()
        self._absorb_shapes.clear()
        self._begin_pass()
        assert self.sketch is not None
        self._run(self.sketch.setup, first_loop=True)

    def _loop_pass(self) -> None:
        self._cpu_event = None
        self._sleeping = False
        self.t = max(self.t, self.sim.now)
        key = self._sleep_key
        self._sleep_key = None
        self._begin_pass()
        sketch = self.sketch
        assert sketch is not None            # passes are scheduled only while a sketch runs
        if key is not None and key not in self._absorb_shapes and self.replay_idle:
            # a pass that may absorb a byte on this path: learn its timing (see `_run`)
            ring = self._rx_ring
            if len(ring) == 1 and sketch.absorbs(ring[0]):
                self._absorb_key = key
                self._absorb_wake_at = self._idle_wake_at    # the sampling time this pass is short of
        self._run(sketch.loop, overhead=LOOP_OVERHEAD_NS)

    def _replay_pass(self) -> None:
        """The pass after one with an effect, on an idle path the sketch announced."""
        self._cpu_event = None
        self._sleeping = False
        self._sleep_key = None
        self.t = max(self.t, self.sim.now)
        self._begin_pass()
        self._run(self._replay_idle, overhead=LOOP_OVERHEAD_NS)

    def _replay_idle(self) -> None:
        """The body of a replayed pass: the idle pass's serial read and millis() read at their
        offsets, or, when the pass turns out not to be idle, the sketch's own pass."""
        assert self._replay is not None and self.sketch is not None
        (read_offset, millis_offset, length), wake_at, key = self._replay
        start = self._pass_start
        self.t = start
        self.read_input(read_offset)      # what the sketch's Serial.available() does here
        if not self.serial.rx_waiting():
            self.t = start + millis_offset - COST_NS["clock"]
            ahead = (wake_at - self.millis()) & 0xFFFFFFFF
            if 0 < ahead < 0x80000000:    # not reached: the pass is idle
                self._millis_hint = wake_at
                self._idle_key = key
                self.t = start + length
                self.replayed_passes += 1
                return
        # a byte to read or the hint reached: the sketch's pass, from its start (the world is
        # already at its first read, where that read's sync() finds nothing left to do)
        self.replay_fallbacks += 1
        self.t = start
        self._begin_pass()
        self.sketch.loop()

    def _begin_pass(self) -> None:
        self._pass_start = self.t
        self._pass_output = False
        self._millis_wake = None        # from the last millis() read to its next step
        self._micros_wake = None
        self._read_offset = None
        self._millis_hint = None
        self._idle_key = None
        self._absorb_key = None

    def _run(self, body: Callable[[], None], overhead: int = 0, first_loop: bool = False) -> None:
        """Run setup() or one loop() pass, then schedule the next pass (`first_loop`: after
        setup(), which is never skipped as idle)."""
        self._running = True
        try:
            body()
        except BoardReset:
            return
        finally:
            self._running = False
        length = self.t - self._pass_start
        self.t += overhead
        assert self.sketch is not None
        idle = not (first_loop or self._pass_output or self.sketch.spin_exact)
        key = self._idle_key
        callback = self._loop_pass_cb
        if key is not None and self.replay_idle:
            if idle:
                # a real pass on the announced path: remember its timing
                if (self._read_offset is not None and self._micros_wake is None
                        and self._millis_wake is not None
                        and self._millis_read_t - self._pass_start >= self._read_offset):
                    self._idle_shapes[key] = (self._read_offset,
                                              self._millis_read_t - self._pass_start, length)
            else:
                if (key == self._absorb_key and self._micros_wake is None
                        and self._millis_wake is not None and not self.serial.rx_waiting()
                        and self._idle_wake_at == self._absorb_wake_at
                        and self._short_of(self._millis_read_t, self._absorb_wake_at)):
                    # it absorbed the byte (the sketch said it would) and did nothing else
                    self._absorb_shapes[key] = (self._millis_read_t - self._pass_start, length)
                shape = self._idle_shapes.get(key)
                if shape is not None:
                    self._replay = (shape, self._idle_wake_at, key)
                    callback = self._replay_pass_cb
        self._sleep_key = None
        when = None
        now = self.sim.now
        if idle:
            # identical passes of this length would follow; wake at the first one that sees a
            # change in what this one read
            self._sleeping = True
            self._sleep_key = key
            self._pass_len = max(self.t - self._pass_start, 1)
            delay = self._millis_wake
            if delay is not None and self._millis_hint is not None:
                delay = self._millis_wake = self._millis_hint_delay()
            micros = self._micros_wake
            if micros is not None and (delay is None or micros < delay):
                delay = micros
            if delay is not None:
                when = self._pass_start + -(-delay // self._pass_len) * self._pass_len
            # else: nothing this pass read can change on its own: wait for wake()
        else:
            when = self.t
        if when is not None:
            # another CPU's catch-up (a second Uno on the scheduler) may have carried `now` past
            # this one's time line: it then continues from `now`
            when = max(when, now)
            self._cpu_event = self.sim.call_at(when, callback, priority=CPU_PRIORITY)
        if self.on_pass is not None:
            self.on_pass(self._pass_start, self.t, self._sleeping, when)

    def serial_arrived(self) -> None:
        """A byte entered the RX ring: absorb it if the sketch says the pass that reads it would
        only do that (`Sketch.absorbs`), else wake the CPU for that pass."""
        if not (self._sleeping and self._sleep_key is not None and self._absorb()):
            self.wake()

    def _absorb(self) -> bool:
        """The pass that reads the byte just received and the replayed idle pass after it, worked
        out at once instead of as two scheduler events; False (nothing done) unless both are
        certain to run exactly as the learned ones did: the byte is alone in the ring and
        absorbed, millis() stays short of the path's hint in both, and nothing else happens in
        the world before the replayed pass has read the ring (no event is due by then, and a
        host byte sent from now on cannot arrive sooner than a byte time)."""
        key = self._sleep_key
        shape = self._absorb_shapes.get(key)
        ring = self._rx_ring
        sketch = self.sketch
        if (shape is None or sketch is None or len(ring) != 1
                or not (self.replay_idle and self.absorb_bytes) or not sketch.absorbs(ring[0])):
            return False
        now = self.sim.now
        start = self._wake_time(now)
        event = self._cpu_event
        if event is not None and event.time <= start:
            return False
        idle_shape = self._idle_shapes.get(key)
        if idle_shape is None:
            return False
        millis_offset, length = shape
        idle_read, idle_millis, idle_length = idle_shape
        replay = start + length + LOOP_OVERHEAD_NS
        read_at = replay + idle_read
        # millis() short of the sampling time at the replayed pass's read, and so (it only grows)
        # at the absorbing pass's earlier one
        wake_at = self._idle_wake_at
        if read_at - now >= self.rx_line.byte_ns or not self._short_of(replay + idle_millis, wake_at):
            return False
        if event is not None:
            event.cancel()
            self._cpu_event = None
        due = self.sim.peek()
        if due is not None and due <= read_at:
            return False                # the world acts meanwhile: run the passes (wake())
        # the absorbing pass
        self._sleeping = False
        self._pass_start = start
        self.t = replay
        self._pass_output = True
        sketch.absorb(ring.popleft(), self._millis_at(start + millis_offset))
        self.absorbed_passes += 1
        if self.on_pass is not None:
            self.on_pass(start, replay, False, replay)
        # the replayed idle pass, as `_replay_idle` and the end of `_run` leave it
        self._pass_start = replay
        self._pass_output = False
        self._read_offset = idle_read
        self._micros_wake = None
        self._millis_read_t = replay + idle_millis
        self._millis_hint = wake_at
        self.t = replay + idle_length + LOOP_OVERHEAD_NS
        self.replayed_passes += 1
        self._sleeping = True
        self._pass_len = self.t - replay
        delay = self._millis_wake = self._millis_hint_delay()
        when = replay + -(-delay // self._pass_len) * self._pass_len
        self._cpu_event = self.sim.call_at(when, self._loop_pass_cb, priority=CPU_PRIORITY)
        self._absorbed_until = read_at
        if self.on_pass is not None:
            self.on_pass(replay, self.t, True, when)
        return True

    def wake(self) -> None:
        """An input changed (serial byte, pin level): a sleeping CPU resumes at the first pass
        that would have read it."""
        if not self._sleeping or self.sketch is None or self.sim.now < self._absorbed_until:
            return              # (running, or in passes already worked out by `_absorb`)
        when = self._wake_time(self.sim.now)
        if self._cpu_event is not None:
            if self._cpu_event.time <= when:
                return
            self._cpu_event.cancel()
        self._cpu_event = self.sim.call_at(when, self._loop_pass_cb, priority=CPU_PRIORITY)

    def _wake_time(self, now: int) -> int:
        """When a sleeping CPU's first pass that reads an input changed at `now` starts: the pass
        that would first have read it may have begun before the input arrived; it starts now at
        the latest (off by less than the read's offset into the pass)."""
        k = max(1, -(-(now - self._pass_start - (self._read_offset or 0)) // self._pass_len))
        return max(self._pass_start + k * self._pass_len, now)

    # --- time -------------------------------------------------------------------------------
    def charge(self, cost_ns: int) -> None:
        self.t += cost_ns

    def output(self) -> None:
        """Mark the current loop pass as having had an effect (no idle skipping after it)."""
        self._pass_output = True

    def sync(self) -> None:
        """Bring the rest of the world up to the CPU's time before touching it."""
        if self.t > self.sim.now:
            self._catch_up(self.t)
        if self._reset_pending:
            raise BoardReset()

    def _catch_up(self, t: int) -> None:
        """`sim.run(until=t)` for `sync()`; almost always nothing is due by `t` (a serial
        check a microsecond after the last), and then only the clock moves."""
        sim = self.sim
        if (self.shortcut_catch_up and not sim.paced and not self._reset_pending
                and ((due := sim.peek()) is None or due > t)):
            sim.now = t         # nothing is due by `t`: all that `run(until=t)` would do
        else:
            sim.run(until=t, stop=self._reset_is_pending)

    def _reset_is_pending(self) -> bool:
        return self._reset_pending

    def note_input(self) -> None:
        """The sketch read an event-driven input (serial RX, a pin) at the current CPU time."""
        if self._read_offset is None:
            self._read_offset = self.t - self._pass_start

    def read_input(self, cost_ns: int) -> None:
        """`charge(cost_ns)`, `sync()`, `note_input()`: what every read of an event-driven
        input does first (one call: these are the runtime's hottest lines)."""
        t = self.t = self.t + cost_ns
        if t > self.sim.now:
            self._catch_up(t)
        if self._reset_pending:
            raise BoardReset()
        if self._read_offset is None:
            self._read_offset = t - self._pass_start



    def elapsed_ns(self) -> int:
        return self.t - self._sketch_start

    def hint_millis(self, value: int) -> None:
        self._millis_hint = value & 0xFFFFFFFF

    def hint_idle_path(self, key: object, wake_at_millis: int) -> None:
        self._idle_key = key
        self._idle_wake_at = wake_at_millis & 0xFFFFFFFF

    def _millis_hint_delay(self) -> int:
        """From the pass's last millis() read to the overflow at which millis() reaches the hint."""
        n_now = (self._millis_read_t - self._sketch_start) // TIMER0_OVERFLOW_NS
        m_now = n_now + (3 * n_now) // 125
        assert self._millis_hint is not None    # asked for only once the pass gave a hint
        ahead = (self._millis_hint - m_now) & 0xFFFFFFFF
        if ahead == 0 or ahead > 0x7FFFFFFF:
            return 1                    # already reached (or behind): look again at once
        target = m_now + ahead
        if target != self._hint_target:
            self._hint_target, self._hint_overflows = target, overflows_to_millis(target)
        return self._sketch_start + self._hint_overflows * TIMER0_OVERFLOW_NS - self._millis_read_t

    def _millis_at(self, t: int) -> int:
        """What millis() returns when read at CPU time `t`."""
        n = (t - self._sketch_start) // TIMER0_OVERFLOW_NS
        return (n + (3 * n) // 125) & 0xFFFFFFFF

    def _short_of(self, t: int, value: int) -> bool:
        """millis() read at `t` has not reached `value` (mod 2**32)."""
        return 0 < ((value - self._millis_at(t)) & 0xFFFFFFFF) < 0x80000000

    def millis(self) -> int:
        t = self._millis_read_t = self.t = self.t + _CLOCK_NS
        n = (t - self._sketch_start) // TIMER0_OVERFLOW_NS
        self._millis_wake = self._sketch_start + (n + 1) * TIMER0_OVERFLOW_NS - t
        return (n + (3 * n) // 125) & 0xFFFFFFFF

    def micros(self) -> int:
        self.charge(COST_NS["clock"])
        ticks = self.elapsed_ns() // MICROS_TICK_NS
        self._micros_wake = self._sketch_start + (ticks + 1) * MICROS_TICK_NS - self.t
        return (ticks * 4) & 0xFFFFFFFF

    def delay_ns(self, duration_ns: int) -> None:
        self.output()
        if duration_ns > 0:
            self.t += duration_ns

    def at_cpu_time(self, action: Callable[..., None], *args) -> None:
        """Apply an output at the CPU's current time (now, or as an event when running ahead)."""
        self.output()
        if self.t <= self.sim.now:
            action(*args)
            return
        self._outputs = [e for e in self._outputs if not e.cancelled and e.time >= self.sim.now]
        self._outputs.append(self.sim.call_at(self.t, action, *args))

    # --- pins -------------------------------------------------------------------------------
    def pin_mode(self, pin: int, mode: int) -> None:
        self.charge(COST_NS["pinMode"])
        self.at_cpu_time(self.pins.set_mode, pin, mode)

    def digital_write(self, pin: int, value: int) -> None:
        self.charge(COST_NS["digitalWrite"])
        self.at_cpu_time(self.pins.write, pin, value)

    def digital_read(self, pin: int) -> int:
        self.read_input(COST_NS["digitalRead"])
        return self.pins.read(pin)

    def analog_read(self, pin: int) -> int:
        self.read_input(COST_NS["analogRead"])
        return self.pins.analog_read(pin)

    def analog_write(self, pin: int, value: int) -> None:
        self.charge(COST_NS["analogWrite"])
        self.at_cpu_time(self.pins.analog_write, pin, value)
