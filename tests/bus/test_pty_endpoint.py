"""The pty endpoint in process: open/close detection, no stale bytes, symlinks, shutdown."""

import os
import select
import stat
import termios

import pytest
import serial

import echo_rig
from bus.clock import S
from bus.endpoints import SerialDevice, SerialTrace
from bus.endpoints.pty import PtyEndpoint

BANNER = echo_rig.BANNER.encode() + b"\r\n"


@pytest.fixture(params=["inotify", "hangup"])
def served(request, running):
    r = running()
    ep = PtyEndpoint(r.sim, r.rig.usb, detect=request.param)
    r.start()
    yield r, ep
    ep.close()


def read_line(fd, limit_s=10.0):
    line = b""
    while not line.endswith(b"\n"):
        ready, _, _ = select.select([fd], [], [], limit_s)
        assert ready, f"no line, got {line!r}"
        line += os.read(fd, 1)
    return line


def open_port(ep):
    return serial.Serial(ep.port, 57600, timeout=10)


def test_the_uno_usb_bridge_is_a_serial_device(running):
    assert isinstance(running().rig.usb, SerialDevice)


def test_the_slave_is_a_raw_tty(served):
    r, ep = served
    assert ep.port == ep.slave_path and stat.S_ISCHR(os.stat(ep.port).st_mode)
    fd = os.open(ep.port, os.O_RDWR | os.O_NOCTTY)
    try:
        assert os.isatty(fd)
        lflag = termios.tcgetattr(fd)[3]
        assert not lflag & (termios.ECHO | termios.ICANON | termios.ISIG)
    finally:
        os.close(fd)


def test_open_resets_and_close_is_seen(served):
    r, ep = served
    port = open_port(ep)
    try:
        assert port.read_until(b"\n") == BANNER
        r.wait_until(lambda: ep.connected and r.rig.usb.opened, "the host open")
        port.write(b"ping")
        assert port.read(4) == b"ping"
    finally:
        port.close()
    r.wait_until(lambda: not ep.connected and not r.rig.usb.opened, "the host close")
    assert r.call(lambda: r.rig.uno.resets) == 2          # power-on, then the open


def test_fast_close_and_reopen_is_seen_with_inotify(served):
    r, ep = served
    if ep.detect != "inotify":
        pytest.skip("the POLLHUP fallback cannot see a close-reopen faster than its thread wakes")
    port = open_port(ep)
    try:
        for _ in range(20):
            port.close()
            port.open()
        assert port.read_until(b"\n") == BANNER
        r.wait_until(lambda: ep.sessions == 21, "21 host sessions")
    finally:
        port.close()
    r.wait_until(lambda: not ep.connected, "the last close")


def test_bytes_the_board_sends_while_the_port_is_closed_are_lost(served):
    r, ep = served
    port = open_port(ep)
    try:
        assert port.read_until(b"\n") == BANNER
        port.write(bytes([echo_rig.BUSY]) + b"abc")   # the board answers "3\r\nabc" 2 s later
    finally:
        port.close()
    r.wait_until(lambda: not ep.connected, "the host close")
    t = r.call(lambda: r.sim.now)
    r.wait_until(lambda: r.sim.now > t + 2.5 * S, "the busy sketch to answer into the void")
    fd = os.open(ep.port, os.O_RDWR | os.O_NOCTTY)     # no pyserial: nothing flushes on open
    try:
        assert read_line(fd) == BANNER                  # nothing stale before the banner
    finally:
        os.close(fd)


def test_bytes_a_host_left_unread_do_not_reach_the_next_host(served):
    r, ep = served
    if ep.detect != "inotify":
        pytest.skip("only the inotify mode holds the slave to flush it")
    fd = os.open(ep.port, os.O_RDWR | os.O_NOCTTY)
    try:
        r.wait_until(lambda: ep.connected, "the host open")
        t = r.call(lambda: r.sim.now)
        r.wait_until(lambda: r.sim.now > t + 1.2 * S, "the banner, left unread")
    finally:
        os.close(fd)
    r.wait_until(lambda: not ep.connected, "the host close")
    fd = os.open(ep.port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        with pytest.raises(BlockingIOError):
            os.read(fd, 100)                             # the old banner is gone
    finally:
        os.close(fd)


def test_bytes_written_just_before_close_are_delivered_before_the_close(running):
    r = running()
    records = []
    ep = PtyEndpoint(r.sim, SerialTrace(r.rig.usb, r.sim, records.append))
    r.start()
    try:
        port = open_port(ep)
        try:
            assert port.read_until(b"\n") == BANNER
            port.write(b"last words")
        finally:
            port.close()
        r.wait_until(lambda: not ep.connected, "the host close")
    finally:
        ep.close()
    events = [rec.get("event") or rec["dir"] for rec in records if rec.get("dir") != "to_host"]
    assert events[0] == "open" and events[-1] == "close"
    sent = b"".join(bytes(rec["data"]) for rec in records if rec.get("dir") == "to_device")
    assert sent == b"last words"


def test_symlink_is_made_replaced_when_stale_and_removed(running, tmp_path):
    r = running()
    link = tmp_path / "ttyUNO"
    os.symlink("/dev/null-stale", link)
    ep = PtyEndpoint(r.sim, r.rig.usb, link=str(link))
    r.start()
    try:
        assert ep.port == str(link)
        assert os.readlink(link) == ep.slave_path
        port = serial.Serial(str(link), 57600, timeout=10)
        try:
            assert port.read_until(b"\n") == BANNER
        finally:
            port.close()
    finally:
        ep.close()
    assert not os.path.lexists(link)


def test_a_regular_file_is_never_replaced_by_the_link(running, tmp_path):
    r = running()
    path = tmp_path / "precious"
    path.write_text("data")
    with pytest.raises(FileExistsError, match="not a symlink"):
        PtyEndpoint(r.sim, r.rig.usb, link=str(path))
    assert path.read_text() == "data"


def test_close_is_idempotent_and_ends_the_session(served):
    r, ep = served
    fd = os.open(ep.port, os.O_RDWR | os.O_NOCTTY)
    try:
        r.wait_until(lambda: ep.connected, "the host open")
        ep.close()
        ep.close()
        r.wait_until(lambda: not ep.connected and not r.rig.usb.opened, "the endpoint's close")
    finally:
        os.close(fd)
