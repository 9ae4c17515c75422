"""The Arduino Uno runtime: time, Serial, Wire, pins, reset, and idle skipping, in virtual time."""

from bus.clock import MS, S, US, Simulator
from bus.i2c import I2CBus, I2CTarget
from firmware_sim.arduino import HIGH, LOW, OUTPUT, Sketch, Uno
from firmware_sim.arduino.uno import BOOT_WINDOW_NS, TIMER0_OVERFLOW_NS


class Store(I2CTarget):
    name = "store"

    def __init__(self):
        self.data = []

    def on_write(self, byte):
        self.data.append(byte)
        return byte != 0xEE          # NACK this one value, to test status 3

    def on_read(self):
        return 0x5A


def rig(sketch_class):
    sim = Simulator()
    bus = I2CBus(lambda: sim.now)
    uno = Uno(sim, bus, sketch_class)
    out = []
    uno.usb.attach(lambda d: out.append((sim.now, d)))
    return sim, bus, uno, out


class Echo(Sketch):
    """Echoes every byte it receives at 57600 baud."""

    def setup(self):
        self.Serial.begin(57600)

    def loop(self):
        while self.Serial.available():
            self.Serial.write(self.Serial.read())


def text(out):
    return b"".join(d for _, d in out)


def test_millis_follows_timer0_overflows():
    class S0(Sketch):
        pass
    sim, _, uno, _ = rig(S0)
    uno.power_on()
    sim.run(until=0)
    # after n overflows millis = n + floor(3n/125): 1000 overflows (1.024 s) -> 1024 ms
    uno.t = 1000 * TIMER0_OVERFLOW_NS
    assert uno.millis() == 1024
    uno.t = 41 * TIMER0_OVERFLOW_NS
    assert uno.millis() == 41 + 0   # 3*41 = 123 < 125: no correction yet
    uno.t = 42 * TIMER0_OVERFLOW_NS
    assert uno.millis() == 43       # the skip every ~42 ms
    uno.t = 1 * S
    assert uno.micros() == 1_000_000


def test_serial_echo_costs_baud_time_and_keeps_order():
    sim, _, uno, out = rig(Echo)
    uno.power_on()
    sim.run(until=1 * MS)
    uno.usb.host_write(b"hello")
    sim.run(until=10 * MS)
    assert text(out) == b"hello"
    byte = 10 * S // 58823        # the core runs "57600" at 16e6 / (16 * 17) = 58823.5 baud
    # first echo byte: received after one byte time, sent out after another
    assert out[0][0] >= 1 * MS + 2 * byte
    assert all(b[0] - a[0] >= byte - 1 for a, b in zip(out, out[1:]))


def test_rx_ring_drops_beyond_63_bytes():
    class Busy(Sketch):
        def setup(self):
            self.Serial.begin(115200)
            self.delay(100)              # not reading while the burst arrives

        def loop(self):
            while self.Serial.available():
                self.Serial.write(self.Serial.read())
    sim, _, uno, out = rig(Busy)
    uno.power_on()
    sim.run(until=1 * MS)
    burst = bytes(range(100))
    uno.usb.host_write(burst)
    sim.run(until=300 * MS)
    assert text(out) == burst[:63]
    assert uno.serial.rx_dropped == 37


def test_tx_blocks_when_ring_full():
    class Talker(Sketch):
        def setup(self):
            self.Serial.begin(9600)
            self.start = self.board.t
            self.Serial.write(bytes(200))
            self.elapsed = self.board.t - self.start
    sim, _, uno, out = rig(Talker)
    uno.power_on()
    sim.run(until=1 * S)
    byte = 10 * S // 9615          # 16e6 / (8 * 208)
    # 200 bytes, 65 may be in flight: the writer waits for about 135 to leave
    assert 130 * byte < uno.sketch.elapsed < 140 * byte
    sim.run(until=3 * S)
    assert len(text(out)) == 200


def test_bootloader_swallows_early_bytes_after_dtr_reset():
    sim, _, uno, out = rig(Echo)
    uno.power_on()
    sim.run(until=10 * MS)
    uno.usb.host_open()
    uno.usb.host_write(b"early")
    sim.run(until=sim.now + BOOT_WINDOW_NS + 10 * MS)
    uno.usb.host_write(b"late")
    sim.run(until=sim.now + 10 * MS)
    assert text(out) == b"late"
    assert uno.serial.rx_swallowed == 5


def test_reset_unwinds_a_sketch_blocked_in_delay():
    class Slow(Sketch):
        def setup(self):
            self.Serial.begin(57600)
            self.Serial.write(b"A")
            self.delay(5000)
            self.Serial.write(b"never")
    sim, _, uno, out = rig(Slow)
    uno.power_on()
    sim.call_at(2 * S, uno.reset)
    sim.run(until=2 * S + BOOT_WINDOW_NS + 10 * MS)   # the 16U2 forwards within 4.1 ms
    assert text(out) == b"AA"       # restarted after the bootloader, "never" never sent
    assert uno.resets == 2


def test_wire_status_codes_and_timing():
    class Master(Sketch):
        def setup(self):
            self.Wire.begin()
            w = self.Wire
            self.results = []
            t0 = self.board.t
            w.beginTransmission(0x26); w.write(1); w.write(2)
            self.results.append(w.endTransmission())
            self.bus_ns = self.board.t - t0
            w.beginTransmission(0x27)
            self.results.append(w.endTransmission())
            w.beginTransmission(0x26); w.write(0xEE); w.write(3)
            self.results.append(w.endTransmission())
            w.beginTransmission(0x26)
            self.results.append(w.write(bytes(40)))
            self.results.append((w.getWriteError(), w.endTransmission()))
            self.results.append(w.requestFrom(0x26, 3))
            self.results.append([w.read() for _ in range(4)])
            self.results.append(w.requestFrom(0x27, 3))
            self.results.append(w.requestFrom(0x26, 50))
    sim, bus, uno, _ = rig(Master)
    store = Store()
    bus.attach(store, 0x26)
    uno.power_on()
    sim.run(until=1 * S)
    r = uno.sketch.results
    assert r[:3] == [0, 2, 3]
    assert r[3] == 40 and r[4] == (1, 0)        # 32 bytes kept and sent, the write error set
    assert store.data[3:] == [0] * 32
    assert r[5] == 3 and r[6] == [0x5A, 0x5A, 0x5A, -1]
    assert r[7] == 0 and r[8] == 32             # NACK -> 0; clamp to BUFFER_LENGTH
    assert store.data[:3] == [1, 2, 0xEE]       # the byte after the NACKed one was not sent
    # START + 3 bytes + STOP at 100 kHz = 290 µs of bus time, plus the core's overhead
    assert 290 * US <= uno.sketch.bus_ns < 320 * US


def test_set_clock_uses_the_twbr_formula():
    class Fast(Sketch):
        def setup(self):
            self.Wire.begin()
            self.Wire.setClock(400_000)
    sim, bus, uno, _ = rig(Fast)
    uno.power_on()
    sim.run(until=1 * MS)
    assert uno.wire.twbr == 12 and uno.wire.clock_hz == 400_000
    uno.wire.setClock(300_000)            # (16e6/3e5 - 16)/2 = 18 (integer) -> 16e6/52
    assert abs(uno.wire.clock_hz - 16e6 / 52) < 1e-6


def test_pins_and_pwm():
    seen = []

    class Pins(Sketch):
        def setup(self):
            self.pinMode(13, OUTPUT)
            self.digitalWrite(13, HIGH)
            self.analogWrite(9, 100)
            self.analogWrite(7, 200)
            self.analogWrite(5, 0)
            self.level = self.digitalRead(9)      # turns the PWM off, reads the PORT bit
            self.adc = self.analogRead(14)
    sim, _, uno, _ = rig(Pins)
    uno.pins.on_change(lambda pin, st: seen.append((pin, st.mode, st.level, st.duty)))
    uno.pins.set_input_voltage_v(14, 2.5)
    uno.power_on()
    sim.run(until=10 * MS)
    st13, st9, st7 = uno.pins.state(13), uno.pins.state(9), uno.pins.state(7)
    assert st13.level == HIGH and st7.level == HIGH and st7.duty is None
    assert (9, OUTPUT, LOW, 100) in seen and st9.duty is None
    assert uno.pins.state(5).level == LOW
    assert uno.sketch.adc == 512


def test_idle_loop_sleeps_until_millis_changes_equivalently():
    """An idle-skipping run and a pass-by-pass run send the same bytes at the same times."""
    class Ticker(Sketch):
        def setup(self):
            self.Serial.begin(115200)
            self.last = 0

        def loop(self):
            now = self.millis()
            if now - self.last >= 7:
                self.last = now
                self.Serial.write(now & 0xFF)

    class ExactTicker(Ticker):
        spin_exact = True

    class HintedTicker(Ticker):
        def loop(self):
            now = self.millis()
            self.wake_at_millis(self.last + 7)
            if now - self.last >= 7:
                self.last = now
                self.Serial.write(now & 0xFF)

    results = []
    for cls in (Ticker, ExactTicker, HintedTicker):
        sim, _, uno, out = rig(cls)
        uno.power_on()
        sim.run(until=200 * MS)
        results.append(out)
    assert results[0] == results[1] == results[2] and len(results[0]) > 20


def test_an_idle_setup_still_starts_loop():
    class Quiet(Sketch):
        def setup(self):
            self.passes = 0

        def loop(self):
            self.passes += 1
            self.state_changed()
            self.delay(1)
    sim, _, uno, _ = rig(Quiet)
    uno.power_on()
    sim.run(until=50 * MS)
    assert 40 < uno.sketch.passes <= 51


def test_a_reset_while_asleep_never_runs_loop_inside_setup():
    events = []

    class Watch(Sketch):
        def setup(self):
            self.Serial.begin(57600)
            events.append(("setup-start", self.board.t))
            self.delay(5)
            self.Serial.available()            # syncs: the byte below arrives during setup()
            events.append(("setup-end", self.board.t))

        def loop(self):
            events.append(("loop", self.board.t))
            self.Serial.available()
            self.delay(1)
    sim, _, uno, _ = rig(Watch)
    uno.power_on()
    sim.run(until=20 * MS)                     # asleep between passes
    uno.reset()
    start = sim.now + BOOT_WINDOW_NS
    sim.call_at(start + 1 * MS, uno.usb.host_write, b"x")
    sim.run(until=start + 20 * MS)
    after = [e for e in events if e[1] >= start]
    assert after[0][0] == "setup-start" and after[1][0] == "setup-end"
    loops = [t for name, t in after if name == "loop"]
    assert loops and loops[0] >= after[1][1]                 # loop() only after setup() ended
    assert len(loops) == len(set(loops))                     # one chain of passes, not two


def test_overflows_to_millis_is_the_first_overflow_reaching_a_value():
    from firmware_sim.arduino.uno import overflows_to_millis

    def millis_after(n):
        return n + (3 * n) // 125
    n = 0
    for value in range(0, 20_000):
        while millis_after(n) < value:
            n += 1
        assert overflows_to_millis(value) == n
    for value in (2**32 - 1, 2**32, 2**32 + 7, 3 * 2**32 + 12345):
        n = overflows_to_millis(value)
        assert millis_after(n) >= value > millis_after(n - 1)
