"""TCP endpoints: the emulated port served on a TCP socket, raw or with RFC 2217 port control.

URL format:    socket://HOST:PORT     (raw, `TcpEndpoint`)
               rfc2217://HOST:PORT    (RFC 2217, `Rfc2217Endpoint`)

These are the URLs pyserial's own `socket://` and `rfc2217://` handlers take; `endpoint.url` gives
the one to use. HOST is where the endpoint listens, 127.0.0.1 unless told otherwise (`bind`,
`--bind` on `softloop-emu`); PORT 0 picks a free port (read it back from `endpoint.address`).

One client at a time: a connection that arrives while another is being served is accepted and
closed at once (the client reads end-of-file), so it fails fast instead of waiting unseen.

Raw TCP has no control lines: a connection is an open of the port with DTR asserted (the Uno
resets) and the end of the connection is the close. The host's baud rate is unknown, so a mismatch
is not modelled.

RFC 2217 carries the port settings in Telnet sub-negotiations, handled by pyserial's
`serial.rfc2217.PortManager`. A connection opens the port with DTR not yet asserted; the client's
first DTR-on (pyserial's client sends it while opening unless told `dtr=False`) is the
inactive-to-active edge that resets the board, and so is every later off-to-on toggle. The baud
rate, data size, parity and stop bits are accepted and reported back; with a device that tells its
UART rate (`line_baud`) bytes are garbled when the client's rate differs from it (see
`bus.uart.received_byte`). The modem lines read CTS on, DSR, RI and CD off, as Linux's cdc-acm
driver reports them for the Uno's USB bridge. Break, RTS and flow control are accepted and have
no effect (the Uno has none of them on its USB port).

Bytes from the device go out as they come (TCP_NODELAY). A client that stops reading fills the
socket buffer; bytes beyond it are dropped (`dropped_to_host`) rather than stalling the emulator.
"""

from __future__ import annotations

import errno
import logging
import os
import select
import socket
import threading

import serial
from serial import rfc2217

from bus.clock import RealtimeSimulator
from bus.endpoints import RealtimeEndpoint, SerialDevice, device_line_baud
from bus.uart import received_bytes

log = logging.getLogger(__name__)

RECV_CHUNK = 4096
#: how long a send of a partly sent RFC 2217 escape may block before the client is dropped
SEND_TIMEOUT_S = 2.0
#: PortManager polls modem lines when asked; ours never change, but re-check now and then
MODEM_CHECK_S = 1.0


class TcpEndpoint(RealtimeEndpoint):
    """Raw TCP: serve `device` to one client at a time on (`bind`, `port`)."""

    scheme = "socket"

    def __init__(self, sim: RealtimeSimulator, device: SerialDevice, port: int,
                 bind: str = "127.0.0.1"):
        family = socket.AF_INET6 if ":" in bind else socket.AF_INET
        try:
            self._listener = socket.create_server((bind, port), family=family, backlog=4)
        except OSError as e:
            reason = os.strerror(e.errno) if e.errno else str(e)
            raise OSError(e.errno, f"cannot listen on {bind}:{port}: {reason}") from e
        super().__init__(sim, device)
        self.address: tuple[str, int] = self._listener.getsockname()[:2]
        self.refused = 0
        self._client: socket.socket | None = None
        self._lock = threading.Lock()
        self._wake_r, self._wake_w = socket.socketpair()
        self._closing = False
        self._closed = False
        self._thread = threading.Thread(target=self._serve, daemon=True,
                                        name=f"{self.scheme} endpoint {self.url}")
        self._thread.start()

    @property
    def url(self) -> str:
        host, port = self.address
        if ":" in host:
            host = f"[{host}]"
        return f"{self.scheme}://{host}:{port}"

    # --- serving thread -----------------------------------------------------------------------
    def _serve(self) -> None:
        try:
            while not self._closing:
                client = self._client
                watch = [self._listener, self._wake_r] + ([client] if client else [])
                ready, _, _ = select.select(watch, [], [], MODEM_CHECK_S)
                if self._wake_r in ready:
                    break
                # the old client's end first: a quick reconnect must not find it still "busy"
                if client is not None and client in ready:
                    try:
                        data = client.recv(RECV_CHUNK)
                    except OSError:
                        data = b""
                    if data:
                        self._received(data)
                    else:
                        self._disconnect()
                elif client is not None and not ready:
                    self._idle()
                if self._listener in ready:
                    self._accept()
        except BaseException as e:
            if not self._closing:
                self._fail(e)
        finally:
            if self._client is not None:
                self._disconnect()

    def _accept(self) -> None:
        try:
            conn, peer = self._listener.accept()
        except OSError:
            return
        if self._client is not None:
            self.refused += 1
            log.info("%s: refused %s: a client is connected", self.url, peer)
            conn.close()
            return
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conn.setblocking(True)            # sends use MSG_DONTWAIT; recv follows select
        with self._lock:
            self._client = conn
        self._connected(conn)

    def _disconnect(self) -> None:
        with self._lock:
            conn, self._client = self._client, None
        if conn is None:
            return
        try:
            conn.close()
        except OSError:
            pass
        self._post_close()

    # hooks for the RFC 2217 subclass
    def _connected(self, conn: socket.socket) -> None:
        self._post_open(dtr=True)

    def _received(self, data: bytes) -> None:
        self._post_data(data)

    def _idle(self) -> None:
        pass

    # --- simulation thread --------------------------------------------------------------------
    def _send_to_host(self, data: bytes) -> None:
        self._send(data)

    def _send(self, data: bytes) -> None:
        """Send without stalling the emulator; drop what the client's buffer cannot take."""
        with self._lock:
            conn = self._client
            if conn is None:
                self.dropped_to_host += len(data)
                return
            try:
                n = conn.send(data, socket.MSG_DONTWAIT)
            except BlockingIOError:
                n = 0
            except OSError:
                return                    # the serving thread will see the connection end
            if n == 0:
                self.dropped_to_host += len(data)
            elif n < len(data):
                # never leave half an RFC 2217 escape on the wire: finish this one
                _send_rest(conn, data[n:])

    # --- shutdown -----------------------------------------------------------------------------
    def close(self) -> None:
        """Stop listening and drop the client. Idempotent."""
        if self._closed:
            return
        self._closing = True
        self._closed = True
        try:
            self._wake_w.send(b"x")
        except OSError:
            pass
        self._thread.join(timeout=5)
        super().close()
        for s in (self._listener, self._wake_r, self._wake_w):
            try:
                s.close()
            except OSError:
                pass


class _PortSettings(serial.SerialBase):
    """The serial object `PortManager` drives: settings and control lines of one connection.

    It reuses pyserial's validation (an unsupported baud rate or parity raises ValueError, which
    PortManager reports back to the client as the old value). Called in the serving thread; all
    it does to the device goes through `RealtimeSimulator.post`.
    """

    def __init__(self, endpoint: "Rfc2217Endpoint"):
        self._endpoint = endpoint
        super().__init__(baudrate=9600)
        self._dtr_state = False            # the port has just been opened: lines not set yet
        self._rts_state = False
        self.is_open = True                # so that setters reach the hooks below

    # hooks SerialBase calls from its setters
    def _reconfigure_port(self) -> None:
        self._endpoint._set_host_baud(self._baudrate)

    def _update_dtr_state(self) -> None:
        if self._dtr_state and not self._applied_dtr:
            self._endpoint._post_dtr()
        self._applied_dtr = self._dtr_state

    _applied_dtr = False

    def _update_rts_state(self) -> None:
        pass                               # RTS is not wired on the Uno's bridge

    def _update_break_state(self) -> None:
        pass                               # break: not modelled

    def reset_input_buffer(self) -> None:
        pass                               # nothing is held back: bytes go out as they come

    def reset_output_buffer(self) -> None:
        pass                               # bytes already handed to the device cannot be recalled

    cts = property(lambda self: True)
    dsr = property(lambda self: False)
    ri = property(lambda self: False)
    cd = property(lambda self: False)

    def close(self) -> None:
        self.is_open = False


class Rfc2217Endpoint(TcpEndpoint):
    """RFC 2217: serve `device` with baud rate and DTR control to one client at a time."""

    scheme = "rfc2217"

    def __init__(self, sim: RealtimeSimulator, device: SerialDevice, port: int,
                 bind: str = "127.0.0.1"):
        self._manager: rfc2217.PortManager | None = None
        self._settings: _PortSettings | None = None
        self._host_baud: float | None = None
        super().__init__(sim, device, port, bind)

    # --- serving thread -----------------------------------------------------------------------
    def _connected(self, conn: socket.socket) -> None:
        self._host_baud = None
        self._post_open(dtr=False)
        self._settings = _PortSettings(self)
        self._manager = rfc2217.PortManager(self._settings, _Connection(self, conn),
                                            logger=log if log.isEnabledFor(logging.DEBUG) else None)

    def _received(self, data: bytes) -> None:
        payload = b"".join(self._manager.filter(data))
        self._post_data(payload)

    def _idle(self) -> None:
        if self._manager is not None:
            self._manager.check_modem_lines()

    def _set_host_baud(self, baud: float) -> None:
        self._host_baud = baud

    # --- simulation thread --------------------------------------------------------------------
    def _on_data(self, data: bytes) -> None:
        if self.connected:
            self.device.host_write(self._garble(data, to_device=True))

    def _send_to_host(self, data: bytes) -> None:
        data = self._garble(data, to_device=False)
        if data:
            self._send(data.replace(rfc2217.IAC, rfc2217.IAC_DOUBLED))

    def _garble(self, data: bytes, to_device: bool) -> bytes:
        host = self._host_baud
        line = device_line_baud(self.device)
        if host is None or line is None or host == line:
            return data
        tx, rx = (host, line) if to_device else (line, host)
        return received_bytes(data, tx, rx)


class _Connection:
    """PortManager's `connection`: a thread-safe write of Telnet commands to the client."""

    def __init__(self, endpoint: TcpEndpoint, conn: socket.socket):
        self._endpoint = endpoint
        self._conn = conn

    def write(self, data: bytes) -> None:
        with self._endpoint._lock:
            _send_rest(self._conn, bytes(data))


def _send_rest(conn: socket.socket, data: bytes) -> None:
    """Send all of `data`, waiting at most SEND_TIMEOUT_S for room each time; a client that
    takes nothing for that long is cut off (the serving thread then sees the end)."""
    while data:
        try:
            writable = select.select([], [conn], [], SEND_TIMEOUT_S)[1]
            if not writable:
                raise TimeoutError("client not reading")
            data = data[conn.send(data, socket.MSG_DONTWAIT):]
        except BlockingIOError:
            continue
        except ValueError:                 # closed under us
            return
        except OSError as e:
            if not isinstance(e, TimeoutError) and e.errno in (errno.EPIPE, errno.ECONNRESET, errno.EBADF):
                return
            log.warning("dropping TCP client: %s", e)
            try:
                conn.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            return
