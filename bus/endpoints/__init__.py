"""Endpoints: the ways a host program reaches one emulated serial port.

An endpoint joins a *device* (the emulated side of a serial port, for instance the Uno's USB bridge
`firmware_sim.arduino.uno.UsbSerial`) to something a host program can open with pyserial:

    bus/urlhandler/protocol_softloop.py   softloop://RIG        in process, fast (virtual) time
    bus/endpoints/pty.py                  /dev/pts/N            real time
    bus/endpoints/tcp.py                  socket://HOST:PORT    real time, raw TCP
                                          rfc2217://HOST:PORT   real time, RFC 2217 (baud rate, DTR)

`bus/` may not import `firmware_sim`, so a device is anything shaped like `SerialDevice`. All calls
into a device happen in the simulation thread: the real-time endpoints hand work in with
`RealtimeSimulator.post()`, and the device delivers bytes bound for the host to its sinks in that
thread, one call per byte at the byte's stop bit.

Opening and DTR: a device resets its board on `host_open(dtr=True)`, as an Uno does when the host's
open asserts DTR. A host that asserts DTR again on an open port (an inactive-to-active edge) gets
`host_open(dtr=True)` once more, which is the same reset.
"""

from __future__ import annotations

import json
from typing import IO, Any, Callable, Protocol, runtime_checkable

from bus.clock import RealtimeSimulator, Simulator

__all__ = ["SerialDevice", "RealtimeEndpoint", "EndpointError", "SerialTrace"]


@runtime_checkable
class SerialDevice(Protocol):
    """The emulated side of one serial port, as endpoints use it (simulation thread only)."""

    def attach(self, sink: Callable[[bytes], None]) -> None:
        """Register a receiver of bytes bound for the host."""

    def detach(self, sink: Callable[[bytes], None]) -> None:
        """Remove a receiver registered with `attach`."""

    def host_write(self, data: bytes) -> None:
        """Bytes from the host, entering the device at the current virtual time."""

    def host_open(self, dtr: bool = True) -> None:
        """The host opened the port (or asserted DTR again when `dtr` is true on an open port)."""

    def host_close(self) -> None:
        """The host closed the port."""

    # Optional: `line_baud` (int | None), the rate the device's own UART runs at. Endpoints that
    # know the host's baud rate use it to garble bytes on a mismatch (`bus.uart.received_byte`).


def device_line_baud(device: Any) -> float | None:
    """The device's UART rate if it tells (`line_baud`), else None: mismatch is not modelled."""
    baud = getattr(device, "line_baud", None)
    return baud if baud else None


class RealtimeEndpoint:
    """What the pty and TCP endpoints share: the simulation-thread side of one host connection.

    Subclasses run their own I/O threads and call `_post_open`, `_post_data` and `_post_close`
    from them; `_send_to_host(data)` is called in the simulation thread for each device byte while
    a host is connected and must not block.
    """

    def __init__(self, sim: RealtimeSimulator, device: SerialDevice):
        self.sim = sim
        self.device = device
        #: the simulation thread's view: a host has opened and not yet closed the port
        self.connected = False
        #: host sessions seen (opens)
        self.sessions = 0
        #: device bytes thrown away because the host was not reading fast enough
        self.dropped_to_host = 0
        device.attach(self._from_device)

    # --- called from I/O threads --------------------------------------------------------------
    def _post_open(self, dtr: bool = True) -> None:
        self.sim.post(self._on_open, dtr)

    def _post_data(self, data: bytes) -> None:
        if data:
            self.sim.post(self._on_data, bytes(data))

    def _post_close(self) -> None:
        self.sim.post(self._on_close)

    def _fail(self, exc: BaseException) -> None:
        """An I/O thread died: make the simulator's run() raise it (nothing is swallowed)."""
        def reraise() -> None:
            raise EndpointError(f"{type(self).__name__}: I/O thread failed: {exc!r}") from exc
        self.sim.post(reraise)

    def _post_dtr(self) -> None:
        """The host asserted DTR on an open port (an inactive-to-active edge): reset."""
        self.sim.post(self._on_dtr)

    # --- simulation thread --------------------------------------------------------------------
    def _on_open(self, dtr: bool) -> None:
        self.connected = True
        self.sessions += 1
        self.device.host_open(dtr=dtr)

    def _on_data(self, data: bytes) -> None:
        if self.connected:
            self.device.host_write(data)

    def _on_dtr(self) -> None:
        if self.connected:
            self.device.host_open(dtr=True)

    def _on_close(self) -> None:
        if self.connected:
            self.connected = False
            self.device.host_close()

    def _from_device(self, data: bytes) -> None:
        if self.connected:
            self._send_to_host(data)

    def _send_to_host(self, data: bytes) -> None:
        raise NotImplementedError

    def close(self) -> None:
        """Stop serving; the device keeps running. Idempotent."""
        self.device.detach(self._from_device)


class EndpointError(RuntimeError):
    """An endpoint's I/O thread failed; raised out of the simulator's run()."""


class SerialTrace:
    """JSON-lines trace of one serial port: every byte with its virtual timestamp, opens, closes.

    Wraps a device: endpoints talk to the wrapper, which records and forwards. Records look like
    the I2C bus's (`bus.i2c.I2CTransaction.as_record`):
    `{"t_ns": 1000173611, "kind": "serial", "port": "usb", "dir": "to_host", "data": [101]}`.
    """

    def __init__(self, device: SerialDevice, sim: Simulator, write: Callable[[dict], None],
                 port: str = "usb"):
        self.device = device
        self.sim = sim
        self.port = port
        self._write = write
        self._sinks: list[Callable[[bytes], None]] = []
        device.attach(self._to_host)

    def __getattr__(self, name: str) -> Any:  # line_baud and anything else optional
        return getattr(self.device, name)

    def _record(self, **fields: Any) -> None:
        self._write({"t_ns": self.sim.now, "kind": "serial", "port": self.port, **fields})

    def attach(self, sink: Callable[[bytes], None]) -> None:
        self._sinks.append(sink)

    def detach(self, sink: Callable[[bytes], None]) -> None:
        if sink in self._sinks:
            self._sinks.remove(sink)

    def host_write(self, data: bytes) -> None:
        self._record(dir="to_device", data=list(data))
        self.device.host_write(data)

    def host_open(self, dtr: bool = True) -> None:
        self._record(event="open", dtr=bool(dtr))
        self.device.host_open(dtr=dtr)

    def host_close(self) -> None:
        self._record(event="close")
        self.device.host_close()

    def _to_host(self, data: bytes) -> None:
        self._record(dir="to_host", data=list(data))
        for sink in list(self._sinks):
            sink(data)


def json_lines_writer(stream: IO[str]) -> Callable[[dict], None]:
    """A trace sink writing one compact JSON object per line."""

    def write(record: dict) -> None:
        stream.write(json.dumps(record, separators=(",", ":")) + "\n")

    return write
