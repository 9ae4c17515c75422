"""TCP endpoints in process: one client at a time, DTR over RFC 2217, baud rate, modem lines."""

import socket

import pytest
import serial

import echo_rig
from bus.endpoints import EndpointError
from bus.endpoints.tcp import Rfc2217Endpoint, TcpEndpoint
from bus.uart import received_byte

BANNER = echo_rig.BANNER.encode() + b"\r\n"


def read_line(sock, limit_s=10.0):
    sock.settimeout(limit_s)
    line = b""
    while not line.endswith(b"\n"):
        chunk = sock.recv(1)
        assert chunk, f"connection ended after {line!r}"
        line += chunk
    return line


def recv_exactly(sock, n, limit_s=10.0):
    sock.settimeout(limit_s)
    data = b""
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        assert chunk, f"connection ended after {data!r}"
        data += chunk
    return data


@pytest.fixture
def raw(running):
    r = running()
    ep = TcpEndpoint(r.sim, r.rig.usb, 0)
    r.start()
    yield r, ep
    ep.close()


@pytest.fixture
def rfc(running):
    r = running()
    ep = Rfc2217Endpoint(r.sim, r.rig.usb, 0)
    r.start()
    yield r, ep
    ep.close()


def test_listens_on_loopback_by_default_and_tells_its_url(raw):
    r, ep = raw
    host, port = ep.address
    assert host == "127.0.0.1" and port > 0
    assert ep.url == f"socket://127.0.0.1:{port}"


def test_raw_connect_resets_and_disconnect_closes(raw):
    r, ep = raw
    with socket.create_connection(ep.address) as c:
        assert read_line(c) == BANNER
        c.sendall(b"ping")
        assert recv_exactly(c, 4) == b"ping"
        assert r.call(lambda: r.rig.usb.opened)
    r.wait_until(lambda: not ep.connected and not r.rig.usb.opened, "the disconnect")
    assert r.call(lambda: r.rig.uno.resets) == 2


def test_a_second_client_is_turned_away_while_the_first_keeps_working(raw):
    r, ep = raw
    with socket.create_connection(ep.address) as first:
        assert read_line(first) == BANNER
        with socket.create_connection(ep.address) as second:
            second.settimeout(10)
            assert second.recv(100) == b""          # accepted and closed at once: EOF
        first.sendall(b"still here")
        assert recv_exactly(first, 10) == b"still here"
    assert ep.refused == 1
    assert r.call(lambda: r.rig.uno.resets) == 2    # the refused client did not reset the board


def test_a_quick_reconnect_is_not_refused(raw):
    r, ep = raw
    for _ in range(5):
        c = socket.create_connection(ep.address)
        c.close()
    with socket.create_connection(ep.address) as c:
        assert read_line(c) == BANNER
    assert ep.refused == 0


def test_port_in_use_is_a_clear_error(running):
    r = running()
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(OSError, match=f"cannot listen on 127.0.0.1:{port}: Address already in use"):
            TcpEndpoint(r.sim, r.rig.usb, port)


def test_rfc2217_client_with_dtr_off_does_not_reset_and_dtr_on_does(rfc):
    r, ep = rfc
    port = serial.serial_for_url(ep.url, 57600, timeout=10, do_not_open=True)
    port.dtr = False
    port.open()
    try:
        r.wait_until(lambda: ep.connected, "the connection")
        assert r.call(lambda: r.rig.uno.resets) == 1    # only the power-on
        port.write(b"k")
        assert port.read(1) == b"k"                     # the sketch has been running all along
        port.dtr = True                                 # the inactive-to-active edge
        assert port.read_until(b"\n") == BANNER
        assert r.call(lambda: r.rig.uno.resets) == 2
        port.dtr = False
        port.dtr = True
        assert port.read_until(b"\n") == BANNER
        assert r.call(lambda: r.rig.uno.resets) == 3
    finally:
        port.close()


def test_rfc2217_modem_lines_and_settings(rfc):
    r, ep = rfc
    port = serial.serial_for_url(ep.url, 57600, timeout=10)
    try:
        assert port.read_until(b"\n") == BANNER
        assert (port.cts, port.dsr, port.ri, port.cd) == (True, False, False, False)
        port.baudrate = 115200
        port.parity = serial.PARITY_EVEN
        port.stopbits = serial.STOPBITS_TWO
        port.bytesize = serial.SEVENBITS
        port.rts = False
        port.break_condition = True
        port.break_condition = False
        port.reset_input_buffer()
        port.reset_output_buffer()
        assert ep._host_baud == 115200
        port.baudrate = 57600
        port.write(b"\xff\xfe\xff")                     # IAC escaping both ways
        assert port.read(3) == b"\xff\xfe\xff"
    finally:
        port.close()


class _TellsItsBaud:
    def __init__(self, usb):
        self._usb = usb

    def __getattr__(self, name):
        return getattr(self._usb, name)

    @property
    def line_baud(self):
        return self._usb.uno.serial.baud


def test_rfc2217_baud_mismatch_garbles_when_the_device_tells_its_rate(running):
    r = running()
    ep = Rfc2217Endpoint(r.sim, _TellsItsBaud(r.rig.usb), 0)
    r.start()
    try:
        port = serial.serial_for_url(ep.url, 57600, timeout=10)
        try:
            assert port.read_until(b"\n") == BANNER
            port.baudrate = 9600
            line = r.call(lambda: r.rig.uno.serial.baud)
            text = b"hello, board"
            there = [received_byte(b, 9600, line) for b in text]
            back = [received_byte(b, line, 9600) for b in there if b is not None]
            expected = bytes(b for b in back if b is not None)
            port.write(text)
            assert port.read(len(expected)) == expected != text
        finally:
            port.close()
    finally:
        ep.close()


def test_an_io_thread_failure_stops_the_simulator(running):
    r = running()
    ep = TcpEndpoint(r.sim, r.rig.usb, 0)

    def broken(data):
        raise RuntimeError("parser exploded")

    ep._received = broken
    r.start()
    try:
        with socket.create_connection(ep.address) as c:
            c.sendall(b"x")
            r._thread.join(10)
        assert isinstance(r.error, EndpointError)
        assert "parser exploded" in str(r.error)
        r.error = None                      # seen: do not re-raise it at teardown
    finally:
        ep.close()
