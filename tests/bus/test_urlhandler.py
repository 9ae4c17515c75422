"""`softloop://` in process: URL parsing, registration, virtual-time reads, DTR, baud mismatch."""

import threading

import pytest
import serial
from serial import PortNotOpenError, SerialException

import echo_rig
from bus import urlhandler
from bus.clock import S
from bus.uart import byte_time_ns, received_byte
from bus.urlhandler import protocol_softloop
from bus.urlhandler.protocol_softloop import parse_url

BANNER = echo_rig.BANNER.encode() + b"\r\n"


@pytest.fixture
def registered():
    urlhandler.register()
    yield
    urlhandler.unregister()


def echo_port(url="softloop://echo", builder=echo_rig.build_echo_rig, **kw):
    kw.setdefault("timeout", 5.0)
    kw.setdefault("baudrate", 57600)
    return protocol_softloop.Serial(url, rig_builder=builder, **kw)


# --- URL format -------------------------------------------------------------------------------
@pytest.mark.parametrize("url, spec", [
    ("softloop://regulator-bench", "regulator-bench"),
    ("softloop:///abs/path/rig.toml", "/abs/path/rig.toml"),
    ("softloop://./my.toml", "./my.toml"),
    ("softloop://rigs/bench.toml", "rigs/bench.toml"),
    ("softloop:///tmp/My%20Rig%23.toml", "/tmp/My Rig#.toml"),
    ("SOFTLOOP://Bench", "Bench"),                  # the scheme is case-blind, the rest is not
])
def test_rig_spec_is_everything_before_the_query(url, spec):
    assert parse_url(url) == (spec, None, {})


def test_seed_and_overrides():
    spec, seed, overrides = parse_url(
        "softloop://regulator-bench?seed=0x2A&reg38.supply_kpa=150&uno.sketch=a%26b&note=")
    assert (spec, seed) == ("regulator-bench", 42)
    assert overrides == {"reg38.supply_kpa": "150", "uno.sketch": "a&b", "note": ""}


@pytest.mark.parametrize("url, message", [
    ("loop://", "expected a URL"),
    ("softloop://", "no rig named"),
    ("softloop://?seed=1", "no rig named"),
    ("softloop://x?seed=one", "seed must be an integer"),
    ("softloop://x?a=1&a=2", "given twice"),
    ("softloop://x?=1", "empty parameter name"),
    ("softloop://x?novalue", "bad query"),
])
def test_bad_urls_are_one_clear_serial_exception(url, message):
    with pytest.raises(SerialException, match=message):
        parse_url(url)


# --- registration and the rig builder ---------------------------------------------------------
def test_importing_registers_nothing_and_register_is_idempotent():
    urlhandler.unregister()
    assert "bus.urlhandler" not in serial.protocol_handler_packages
    with pytest.raises(ValueError, match="not known"):
        serial.serial_for_url("softloop://echo", do_not_open=True)
    urlhandler.register()
    urlhandler.register()
    try:
        assert serial.protocol_handler_packages.count("bus.urlhandler") == 1
        port = serial.serial_for_url("softloop://echo", do_not_open=True)
        assert isinstance(port, protocol_softloop.Serial)
    finally:
        urlhandler.unregister()


def test_serial_for_url_with_a_rig_builder(registered):
    port = serial.serial_for_url("softloop://echo", 57600, timeout=5, rig_builder=echo_rig.build_echo_rig)
    try:
        assert port.read_until(b"\n") == BANNER
    finally:
        port.close()


def test_the_builtin_builder_comes_from_the_entry_point():
    from firmware_sim.rig import build_rig
    assert protocol_softloop.load_rig_builder() is build_rig


def test_missing_entry_point_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(protocol_softloop.metadata, "entry_points", lambda group: [])
    with pytest.raises(SerialException, match="no rig builder installed.*softloop.rigs"):
        protocol_softloop.Serial("softloop://regulator-bench")


def test_a_failure_inside_the_emulation_fails_the_port_in_one_line():
    """A defect of the emulator (here an event that raises) is not the host's doing: the port fails
    as a real one would, one SerialException naming the virtual instant, whichever call met it."""
    def boom():
        raise ZeroDivisionError("division\nby zero")
    for call in (lambda p: p.read(100), lambda p: p.read_until(b"never"), lambda p: p.in_waiting):
        port = echo_port(timeout=5)
        try:
            port.read_until(b"\n")
            port.rig.sim.call_at(port.rig.sim.now + 1000, boom)
            with pytest.raises(SerialException) as e:
                while True:
                    call(port)
            text = str(e.value)
            assert "\n" not in text and text.startswith("softloop://echo: the emulated rig failed at t = ")
            assert text.endswith("s (virtual): ZeroDivisionError: division by zero")
        finally:
            port.close()


def test_rig_errors_become_serial_exceptions():
    with pytest.raises(SerialException, match="unknown rig 'nope'"):
        echo_port("softloop://nope")
    with pytest.raises(SerialException, match="unknown parameter 'colour'"):
        echo_port("softloop://echo?colour=red")
    with pytest.raises(SerialException, match="unknown rig|no such|not found|regulator-bench"):
        protocol_softloop.Serial("softloop://no-such-rig-anywhere")


def test_overrides_and_seed_reach_the_rig():
    port = echo_port("softloop://echo?seed=7&banner=hi+there")
    try:
        assert port.rig.seed == 7
        assert port.read_until(b"\n") == b"hi there\r\n"
    finally:
        port.close()


# --- time -------------------------------------------------------------------------------------
def test_the_bootloader_runs_before_the_start_up_output():
    port = echo_port()
    try:
        assert port.virtual_time_s == 0.0
        assert port.read_until(b"\n") == BANNER
        # DTR reset at t=0, 1 s of Optiboot, then setup(): the banner's 12 bytes at 57600 baud,
        # forwarded by the 16U2 at its next 4.096 ms flush
        assert 1.0 + 12 * byte_time_ns(58824) / S < port.virtual_time_s < 1.0 + 12 * byte_time_ns(58824) / S + 4.1e-3
    finally:
        port.close()


def test_read_timeout_is_virtual_and_exact():
    port = echo_port(timeout=5.0)
    try:
        assert port.read_until(b"\n") == BANNER
        port.timeout = 0.25
        t0 = port.virtual_time_s
        assert port.read(1) == b""
        assert port.virtual_time_s == pytest.approx(t0 + 0.25, abs=1e-9)
        port.timeout = 60.0                 # a minute of host patience costs no wall time
        assert port.read(1) == b""
        assert port.virtual_time_s == pytest.approx(t0 + 60.25, abs=1e-9)
    finally:
        port.close()


def test_timeout_none_reads_what_comes_and_refuses_to_hang_on_an_idle_board():
    port = echo_port(timeout=None)
    try:
        assert port.read(len(BANNER)) == BANNER
        port.write(b"abc")
        assert port.read(3) == b"abc"
        with pytest.raises(SerialException, match="nothing is scheduled"):
            port.read(1)
    finally:
        port.close()


def test_timeout_zero_returns_only_what_is_due():
    port = echo_port(timeout=0)
    try:
        assert port.read(100) == b""       # the bootloader is still running at t=0
        assert port.virtual_time_s == 0.0
    finally:
        port.close()


def test_inter_byte_timeout_is_virtual():
    port = echo_port(timeout=10.0, inter_byte_timeout=0.01)
    try:
        assert port.read(1000) == BANNER     # the banner, then a 10 ms gap ends the read
        assert port.virtual_time_s < 1.1
    finally:
        port.close()


def test_in_waiting_advances_one_byte_time_per_poll():
    port = echo_port()
    try:
        port.read_until(b"\n")
        bt = byte_time_ns(57600) / S
        t0 = port.virtual_time_s
        assert port.in_waiting == 0
        assert port.virtual_time_s == pytest.approx(t0 + bt, abs=1e-9)
        port.write(b"xyz")
        polls = 0
        while port.in_waiting < 3:          # the usual polling loops make progress
            polls += 1
        # 3 bytes in, 3 echoed, then up to one 4.096 ms USB flush period of the 16U2: ~30 polls
        assert 6 <= polls < 6 + 4.1e-3 / bt + 2
        assert port.read(3) == b"xyz"
        port.write(b"q")
        while not port.in_waiting:
            pass
        assert port.read(port.in_waiting) == b"q"
    finally:
        port.close()


def test_write_returns_at_once_and_bytes_enter_the_board_at_its_baud_rate():
    port = echo_port()
    try:
        port.read_until(b"\n")
        t0 = port.virtual_time_s
        assert port.write(bytes(100)) == 100
        assert port.virtual_time_s == t0
        assert port.read(100) == bytes(100)
        # 100 bytes in at the 328P's rate (57600 nominal, 58824 from its divisor), the last one
        # echoed back: at least 101 byte times
        line = port.rig.uno.rx_line
        assert line.baud != 57600
        assert port.virtual_time_s - t0 >= 101 * line.byte_ns / S
    finally:
        port.close()


def test_same_url_same_host_bytes_same_result():
    def session():
        port = protocol_softloop.Serial("softloop://regulator-bench?seed=5", baudrate=57600, timeout=5)
        try:
            out = [port.read_until(b"\xf7")]
            for req in (b"\xf9", b"\xf0\x79\xf7", b"\xf9"):
                port.write(req)
                out.append(port.read_until(b"\xf7" if req[0] == 0xF0 else b"\x05"))
            return out, port.virtual_time_s
        finally:
            port.close()

    assert session() == session()


# --- open, close, DTR -------------------------------------------------------------------------
def test_close_keeps_the_rig_and_reopen_resets_the_same_board():
    port = echo_port()
    try:
        port.read_until(b"\n")
        rig, t_closed = port.rig, port.virtual_time_s
        port.close()
        with pytest.raises(PortNotOpenError):
            port.read(1)
        port.open()
        assert port.rig is rig and port.virtual_time_s == t_closed   # time stood still
        assert port.read_until(b"\n") == BANNER
        assert port.virtual_time_s > t_closed + 1.0                  # another bootloader run
        assert rig.uno.resets == 3                                   # power-on, two DTR resets
    finally:
        port.close()


def test_changing_the_port_builds_a_new_rig():
    port = echo_port()
    try:
        first = port.rig
        port.port = "softloop://echo?banner=second"
        assert port.is_open and port.rig is not first and port.virtual_time_s == 0.0
        assert port.read_until(b"\n") == b"second\r\n"
    finally:
        port.close()


def test_dtr_false_opens_without_a_reset_and_raising_dtr_resets():
    port = protocol_softloop.Serial(rig_builder=echo_rig.build_echo_rig, baudrate=57600, timeout=3.0)
    port.port = "softloop://echo"
    port.dtr = False
    port.open()
    try:
        # no reset: the board powered on when the rig was built, a moment ago, and runs on
        assert port.read_until(b"\n") == BANNER
        assert port.virtual_time_s < 0.01    # no bootloader second before it
        assert port.rig.uno.resets == 1
        port.write(b"k")
        assert port.read(1) == b"k"          # the sketch has been running all along
        t = port.virtual_time_s
        port.dtr = True                      # inactive -> active: the Uno resets
        assert port.read_until(b"\n") == BANNER
        assert port.virtual_time_s > t + 1.0
        port.dtr = False
        port.dtr = False
        assert port.rig.uno.resets == 2      # lowering DTR does nothing
        port.dtr = True
        assert port.read_until(b"\n") == BANNER
        assert port.rig.uno.resets == 3
    finally:
        port.close()


def test_bytes_sent_during_the_bootloader_are_swallowed():
    port = echo_port()
    try:
        port.write(b"early")                 # t=0: Optiboot has the UART
        assert port.read_until(b"\n") == BANNER
        port.write(b"late")
        assert port.read(4) == b"late"
    finally:
        port.close()


def test_buffers_and_modem_lines():
    port = echo_port()
    try:
        port.read_until(b"\n")
        port.write(b"abc")
        while port.in_waiting < 3:
            pass
        port.reset_input_buffer()
        assert port.in_waiting == 0
        port.reset_output_buffer()
        port.flush()
        assert port.out_waiting == 0
        assert (port.cts, port.dsr, port.ri, port.cd) == (True, False, False, False)
        port.rts = False
        port.break_condition = True
        port.break_condition = False
        port.write(b"ok")
        assert port.read(2) == b"ok"
    finally:
        port.close()
    with pytest.raises(PortNotOpenError):
        port.cts
    with pytest.raises(PortNotOpenError):
        port.in_waiting


# --- baud rate --------------------------------------------------------------------------------
class _TellsItsBaud:
    """The Uno's USB bridge plus the `line_baud` a device may tell (UsbSerial does not yet)."""

    def __init__(self, usb):
        self._usb = usb

    def __getattr__(self, name):
        return getattr(self._usb, name)

    @property
    def line_baud(self):
        return self._usb.uno.serial.baud


class _RigTellingBaud:
    def __init__(self, rig):
        self._rig = rig
        self.usb = _TellsItsBaud(rig.usb)

    def __getattr__(self, name):
        return getattr(self._rig, name)


def build_echo_rig_telling_baud(spec, overrides, seed, sim):
    return _RigTellingBaud(echo_rig.build_echo_rig(spec, overrides, seed, sim))


def test_baud_rate_changes_are_accepted_and_garble_when_they_differ_from_the_board():
    port = echo_port(baudrate=57600)         # the sketch runs 57600 (58 823 baud on the 328P)
    try:
        assert port.read_until(b"\n") == BANNER
        port.baudrate = 9600
        port.write(b"same")
        assert port.read(4) != b"same"       # the Uno's bridge reads a 9600 host as garbage
        port.baudrate = 57600
        port.reset_input_buffer()
        port.write(b"same")
        assert port.read(4) == b"same"
        with pytest.raises(ValueError):
            port.baudrate = -1
    finally:
        port.close()


def test_a_mismatched_baud_rate_garbles_both_ways():
    port = echo_port(builder=build_echo_rig_telling_baud, baudrate=57600, timeout=2.0)
    try:
        assert port.read_until(b"\n") == BANNER
        port.baudrate = 57600 * 1.02          # within tolerance: clean
        port.baudrate = int(57600 * 1.02)
        port.write(b"fine")
        assert port.read(4) == b"fine"
        port.baudrate = 9600                  # the classic mistake
        line = port.rig.usb.line_baud         # 58824: what the 328P's divisor makes of 57600
        text = b"hello, board"
        expected = bytes(r for r in (received_byte(b, 9600, line) for b in text)
                         if r is not None)
        expected = bytes(r for r in (received_byte(b, line, 9600) for b in expected)
                         if r is not None)
        port.write(text)
        got = port.read(100)
        assert got == expected and got != text
    finally:
        port.close()


# --- threads ----------------------------------------------------------------------------------
def test_a_write_from_another_thread_reaches_a_running_read():
    port = protocol_softloop.Serial("softloop://regulator-bench", baudrate=57600, timeout=600.0)
    try:
        assert port.read_until(b"\xf7").startswith(b"\xf9\x02\x05")
        got = {}
        started = threading.Event()

        def reader():
            started.set()
            got["data"] = port.read(3)       # StandardFirmata polls millis(): time keeps moving

        th = threading.Thread(target=reader)
        th.start()
        started.wait(10)
        port.write(b"\xf9")
        th.join(60)
        assert got["data"] == b"\xf9\x02\x05"
        assert port.virtual_time_s < 600
    finally:
        port.close()


def test_cancel_read_from_another_thread_ends_the_read():
    port = protocol_softloop.Serial("softloop://regulator-bench", baudrate=57600, timeout=None)
    try:
        port.read_until(b"\xf7")
        got = {}
        th = threading.Thread(target=lambda: got.setdefault("data", port.read(10)))
        th.start()
        while "data" not in got and th.is_alive():
            port.cancel_read()
            th.join(0.01)
        th.join(10)
        assert got["data"] == b""
    finally:
        port.close()


def test_close_from_another_thread_ends_the_read_and_closes():
    port = protocol_softloop.Serial("softloop://regulator-bench", baudrate=57600, timeout=None)
    port.read_until(b"\xf7")
    got = {}
    started = threading.Event()

    def reader():
        started.set()
        got["data"] = port.read(10)           # nothing comes: only the close can end it

    th = threading.Thread(target=reader)
    th.start()
    started.wait(10)
    port.close()
    th.join(10)
    assert not th.is_alive() and got["data"] == b""
    assert not port.is_open


def test_a_read_ends_at_the_event_that_delivers_its_bytes():
    # the bytes' own delivery stops the run (Simulator.request_stop from _from_device); the stop
    # predicate, asked at every event, is the reference: the same virtual time to the nanosecond
    def answer_time():
        port = protocol_softloop.Serial("softloop://regulator-bench", baudrate=57600, timeout=5.0)
        try:
            port.read_until(b"\xf7")
            port.write(b"\xf9")                # REPORT_VERSION
            assert port.read(3) == b"\xf9\x02\x05"
            return port._sim.now
        finally:
            port.close()

    fast = answer_time()
    every = protocol_softloop.STOP_EVERY
    protocol_softloop.STOP_EVERY = 1
    try:
        assert answer_time() == fast
    finally:
        protocol_softloop.STOP_EVERY = every
