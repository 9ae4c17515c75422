"""pyserial handler for `softloop://`: an emulated rig inside the caller's process, in fast mode.

URL format:    softloop://RIG[?seed=N[&KEY=VALUE...]]

- RIG is everything between `softloop://` and `?`, percent-decoded and handed to the rig builder
  as it is: a built-in rig's name (`softloop://regulator-bench`) or the path of a rig TOML file,
  absolute with three slashes (`softloop:///home/lab/bench.toml`) or relative to the current
  directory (`softloop://./bench.toml`, `softloop://rigs/bench.toml`).
- `seed=N` sets the rig's random seed (decimal, or 0x hex); without it the rig's own applies.
- Every other KEY=VALUE overrides the rig parameter named KEY; values are passed as strings and
  the rig parses them. A key may appear once. Percent-encode `&`, `=`, `#`, `+` and `%` in
  values and paths (`%26 %3D %23 %2B %25`); a `+` alone decodes to a space.

Nothing is registered on import: see `bus.urlhandler` for putting this handler on pyserial's list.
The rig builder comes from the entry point `builtin` of group `softloop.rigs` (declared in
softloop's pyproject.toml, present once softloop is installed, `pip install -e .` for a
checkout); `serial_for_url(url, rig_builder=f)` uses `f(spec, overrides, seed, sim)` instead.

Time
----
The rig runs on a fast-mode `bus.clock.Simulator` in the caller's thread, and virtual time moves
only while the host waits for the board:
- `read(n)` runs the emulation until n bytes have arrived or the *virtual* `timeout` has passed
  (`inter_byte_timeout` is virtual too). With `timeout=None` it runs until n bytes arrive, but
  raises `SerialException` instead of hanging when nothing at all is scheduled in the rig (an
  idle board that waits for input: no byte can ever come).
- every `in_waiting` advances one byte time at the port's baud rate (one turn of a host's
  polling loop), so `while not port.in_waiting: ...` and `while port.in_waiting < n: ...` loops
  make progress.
- `write()` returns at once, as with a USB port; the bytes enter the board's UART one after the
  other at its baud rate from the current virtual time.
- `port.virtual_time_s` is the rig's clock; `port.rig` is the rig itself (for tests, never for
  host code); `port.instruments` are the rig's ground-truth instruments by name (an angle jig, a
  scale), the separate channel a host calibration routine may use where a lab has an operator.

Open, close, DTR
----------------
The first `open()` builds the rig and powers it on, then opens the board's USB port: with DTR
asserted (pyserial's default) the Uno resets and its bootloader holds the sketch for about a
second. `dtr=False` before `open()` opens without the reset (a real Linux host cannot avoid it:
the kernel raises DTR on open; here the setting is honoured). On an open port, setting `dtr`
from False to True resets the board again. `close()` closes the USB port and keeps the rig: a
later `open()` of the same object resets the same board, whose plant has kept its state (time
does not pass while the port is closed). Changing `port` or making a new `Serial` builds a new
rig from scratch.

Baud rate: any positive rate is accepted. When the device tells its UART rate (`line_baud`),
bytes are garbled in both directions when the host's rate differs from it, as the Uno's USB
bridge and 328P would garble them (`bus.uart.received_byte`: beyond about 5 %). Devices that do
not tell their rate get no mismatch model.

Modem lines read CTS on, DSR, RI and CD off, as Linux's cdc-acm driver reports them for the
Uno's USB bridge (it sends no serial-state notifications). RTS, break and flow control settings
are accepted and have no effect. `reset_output_buffer()` discards only writes queued from another
thread (below): bytes already handed to the board's USB bridge cannot be recalled.

Threads: the port is meant to be used from one thread (virtual time is driven by that thread's
reads). A `write()` from another thread while a `read()` runs is queued and enters the board at
the next event of that read; `cancel_read()` and `close()` from another thread end a read.
"""

from __future__ import annotations

import threading
from collections import deque
from importlib import metadata
from typing import Any, Callable
from urllib.parse import parse_qsl, unquote

from serial.serialutil import LF, PortNotOpenError, SerialBase, SerialException, to_bytes

from bus.clock import S, Simulator, ns
from bus.endpoints import device_line_baud
from bus.uart import byte_time_ns, received_bytes

SCHEME = "softloop"
ENTRY_POINT_GROUP = "softloop.rigs"
ENTRY_POINT_NAME = "builtin"
#: events between two asks of a read's stop condition (`_read`): a few hundred microseconds of wall
#: time, well inside the GIL's 5 ms switch interval, at a cost a read never notices
STOP_EVERY = 256

RigBuilder = Callable[[str, "dict[str, str]", "int | None", Simulator], Any]


def parse_url(url: str) -> tuple[str, int | None, dict[str, str]]:
    """Split a softloop:// URL into (rig spec, seed, overrides); raises SerialException."""
    prefix = f"{SCHEME}://"
    if not url.lower().startswith(prefix):
        raise SerialException(f"expected a URL of the form {prefix}RIG[?seed=N&KEY=VALUE...], got {url!r}")
    rest = url[len(prefix):]
    spec, _, query = rest.partition("?")
    spec = unquote(spec)
    if not spec:
        raise SerialException(f"{url}: no rig named (softloop://RIG: a built-in rig or a TOML path)")
    seed: int | None = None
    overrides: dict[str, str] = {}
    if query:
        try:
            pairs = parse_qsl(query, keep_blank_values=True, strict_parsing=True)
        except ValueError as e:
            raise SerialException(f"{url}: bad query: {e}") from None
        seen: set[str] = set()
        for key, value in pairs:
            if not key:
                raise SerialException(f"{url}: empty parameter name in the query")
            if key in seen:
                raise SerialException(f"{url}: parameter {key!r} given twice")
            seen.add(key)
            if key == "seed":
                try:
                    seed = int(value, 0)
                except ValueError:
                    raise SerialException(f"{url}: seed must be an integer, got {value!r}") from None
            else:
                overrides[key] = value
    return spec, seed, overrides


def load_rig_builder() -> RigBuilder:
    """The rig builder registered under the `softloop.rigs` entry-point group."""
    eps = metadata.entry_points(group=ENTRY_POINT_GROUP)
    if not eps:
        raise SerialException(
            f"{SCHEME}://: no rig builder installed (entry-point group {ENTRY_POINT_GROUP!r} is "
            "empty); install softloop (`pip install -e .` in a checkout)")
    if ENTRY_POINT_NAME in eps.names:
        ep = eps[ENTRY_POINT_NAME]
    elif len(eps) == 1:
        (ep,) = eps
    else:
        raise SerialException(f"{SCHEME}://: several rig builders and none named "
                              f"{ENTRY_POINT_NAME!r}: {sorted(eps.names)}")
    try:
        return ep.load()
    except Exception as e:
        raise SerialException(f"{SCHEME}://: cannot load rig builder {ep.value!r}: {e}") from e


class Serial(SerialBase):
    """A serial port onto an emulated rig, in the caller's process and virtual time."""

    #: what Linux's cdc-acm reports for the Uno's 16U2 (see the module docstring)
    MODEM_LINES = {"cts": True, "dsr": False, "ri": False, "cd": False}

    def __init__(self, *args: Any, rig_builder: RigBuilder | None = None, **kwargs: Any):
        self._rig_builder = rig_builder
        self._rig: Any = None
        self._sim: Simulator | None = None
        self._device: Any = None
        self._world_url: str | None = None
        self._rx = bytearray()
        self._last_rx_ns = 0
        self._inbox: deque[bytes] = deque()
        self._lock = threading.RLock()
        self._cancel_read = False
        self._want: int | None = None     # bytes the running read waits for (`_from_device` stops it)
        self._applied_dtr = False
        super().__init__(*args, **kwargs)

    # --- the world ----------------------------------------------------------------------------
    @property
    def rig(self) -> Any:
        """The rig behind the port (None before the first open): for tests, never host code."""
        return self._rig

    @property
    def instruments(self) -> dict[str, Any]:
        """The rig's ground-truth instruments (an angle jig, a scale, ...) by name: the separate
        channel a calibration routine may use on an emulated rig (a real port has none; the
        lab's operator plays their part). Empty before the first open."""
        return dict(getattr(self._rig, "instruments", {}) or {}) if self._rig is not None else {}

    @property
    def virtual_time_s(self) -> float:
        """The rig's virtual clock in seconds (0.0 before the first open)."""
        return self._sim.now / S if self._sim is not None else 0.0

    def _build_world(self) -> None:
        spec, seed, overrides = parse_url(self._port)
        builder = self._rig_builder or load_rig_builder()
        sim = Simulator()
        try:
            rig = builder(spec, overrides, seed, sim)
            device = rig.usb
            device.attach(self._from_device)
            rig.start()
        except SerialException:
            raise
        except Exception as e:
            raise SerialException(f"{self._port}: {e}") from e
        self._discard_world()
        self._sim, self._rig, self._device, self._world_url = sim, rig, device, self._port

    def _discard_world(self) -> None:
        if self._device is not None:
            self._device.detach(self._from_device)
        self._sim = self._rig = self._device = self._world_url = None

    # --- open / close -------------------------------------------------------------------------
    def open(self) -> None:
        if self.is_open:
            raise SerialException("Port is already open.")
        if self._port is None:
            raise SerialException("Port must be configured before it can be used.")
        with self._lock:
            if self._rig is None or self._world_url != self._port:
                self._build_world()
            self._reconfigure_port()
            self._rx.clear()
            self._inbox.clear()
            # with DSR/DTR flow control DTR is the driver's, and asserted on open
            self._applied_dtr = True if self._dsrdtr else bool(self._dtr_state)
            self.is_open = True
            self._device.host_open(dtr=self._applied_dtr)

    def close(self) -> None:
        if self.is_open:
            self.cancel_read()            # a read in another thread holds the lock: end it first
            with self._lock:
                self._drain_inbox()
                self.is_open = False
                self._device.host_close()
                self._rx.clear()

    def _reconfigure_port(self) -> None:
        if not isinstance(self._baudrate, int) or self._baudrate <= 0:
            raise ValueError(f"invalid baudrate: {self._baudrate!r}")

    # --- device side (runs inside the simulator, in the reading thread) ----------------------
    def _from_device(self, data: bytes) -> None:
        if not self.is_open:
            return                       # nobody has the port open: the bridge drops it
        data = self._garble(data, to_device=False)
        if data:
            self._rx += data
            self._last_rx_ns = self._sim.now
            if self._want is not None and len(self._rx) >= self._want:
                self._sim.request_stop()        # the read waiting for these has them

    def _garble(self, data: bytes, to_device: bool) -> bytes:
        line = device_line_baud(self._device)
        host = self._baudrate
        if line is None or line == host:
            return data
        tx, rx = (host, line) if to_device else (line, host)
        return received_bytes(data, tx, rx)

    def _inject(self, data: bytes) -> None:
        data = self._garble(data, to_device=True)
        if data:
            self._device.host_write(data)

    def _drain_inbox(self) -> None:
        while self._inbox:
            self._inject(self._inbox.popleft())

    # --- reading ------------------------------------------------------------------------------
    def _deadline(self) -> int | None:
        return None if self._timeout is None else self._sim.now + ns(self._timeout)

    def _read(self, size: int, deadline: int | None) -> bytes:
        sim = self._sim
        rx = self._rx
        ibt = None if self._inter_byte_timeout is None else ns(self._inter_byte_timeout)
        self._cancel_read = False
        self._drain_inbox()
        if deadline is not None and deadline <= sim.now:
            sim.run(until=sim.now)        # what is due now, no more (timeout=0)
        while len(rx) < size:
            if not self.is_open or self._cancel_read:
                break
            limit = deadline
            if ibt is not None and rx:
                gap_end = self._last_rx_ns + ibt
                limit = gap_end if limit is None else min(limit, gap_end)
            if limit is not None and sim.now >= limit:
                break
            if limit is None and sim.peek() is None and not self._inbox:
                raise SerialException(
                    f"{self._port}: read() with timeout=None cannot return: {len(rx)} of {size} "
                    "bytes have arrived and nothing is scheduled in the rig (the board waits for "
                    "input); set a timeout or write first")
            # enough bytes, or with an inter-byte timeout any new byte: `_from_device` asks the run
            # to stop once rx holds them, as do a write from another thread and `cancel_read` (a
            # request left over from before this read only makes one more turn of this loop).
            # `stop` says the same, asked every STOP_EVERY events only: compiled, the run holds the
            # GIL throughout, and this Python call is where it lets the other thread in
            self._want = size if ibt is None else min(size, len(rx) + 1)
            want, inbox = self._want, self._inbox

            def stop() -> bool:
                return len(rx) >= want or bool(inbox) or self._cancel_read or not self.is_open

            try:
                sim.run(until=limit, stop=stop, until_request=True, stop_every=STOP_EVERY)
            finally:
                self._want = None
            self._drain_inbox()
        data = bytes(rx[:size])
        del rx[:size]
        return data

    def read(self, size: int = 1) -> bytes:
        if not self.is_open:
            raise PortNotOpenError()
        if size <= 0:
            return b""
        with self._lock:
            try:
                return self._read(size, self._deadline())
            except SerialException:
                raise
            except Exception as e:
                raise self._failed(e) from e

    def read_until(self, expected: bytes = LF, size: int | None = None) -> bytes:
        """As pyserial's, with one virtual `timeout` for the whole line (not one per byte)."""
        if not self.is_open:
            raise PortNotOpenError()
        expected = to_bytes(expected)
        line = bytearray()
        with self._lock:
            deadline = self._deadline()
            while size is None or len(line) < size:
                try:
                    c = self._read(1, deadline)
                except SerialException:
                    raise
                except Exception as e:
                    raise self._failed(e) from e
                if not c:
                    break
                line += c
                if expected and line.endswith(expected):
                    break
        return bytes(line)

    @property
    def in_waiting(self) -> int:
        if not self.is_open:
            raise PortNotOpenError()
        with self._lock:
            try:
                self._drain_inbox()
                self._sim.run(until=self._sim.now + byte_time_ns(self._baudrate))
            except Exception as e:
                raise self._failed(e) from e
            return len(self._rx)

    def _failed(self, exc: Exception) -> SerialException:
        """An exception from inside the emulation (a defect of the emulator, never of the bytes the
        host sent): the port fails as a real one would, in one line that says where."""
        text = " ".join(str(exc).split())
        return SerialException(f"{self._port}: the emulated rig failed at t = {self._sim.now / 1e9:.6f} s "
                               f"(virtual): {type(exc).__name__}: {text}")

    def cancel_read(self) -> None:
        self._cancel_read = True
        sim = self._sim                   # (read once: another thread may rebuild the world)
        if sim is not None:
            sim.request_stop()

    def cancel_write(self) -> None:
        pass                              # writes never block

    # --- writing ------------------------------------------------------------------------------
    def write(self, data: Any) -> int:
        if not self.is_open:
            raise PortNotOpenError()
        data = to_bytes(data)
        if self._lock.acquire(blocking=False):
            try:
                self._drain_inbox()
                self._inject(data)
            except Exception as e:
                raise self._failed(e) from e
            finally:
                self._lock.release()
        else:
            self._inbox.append(data)      # another thread is running the rig: it picks this up
            sim = self._sim
            if sim is not None:
                sim.request_stop()
        return len(data)

    def flush(self) -> None:
        if not self.is_open:
            raise PortNotOpenError()
        with self._lock:
            self._drain_inbox()

    @property
    def out_waiting(self) -> int:
        if not self.is_open:
            raise PortNotOpenError()
        return sum(len(d) for d in list(self._inbox))

    def reset_input_buffer(self) -> None:
        if not self.is_open:
            raise PortNotOpenError()
        with self._lock:
            self._rx.clear()

    def reset_output_buffer(self) -> None:
        if not self.is_open:
            raise PortNotOpenError()
        self._inbox.clear()

    # --- control lines ------------------------------------------------------------------------
    def _update_dtr_state(self) -> None:
        if not self.is_open:
            return
        dtr = bool(self._dtr_state)
        if dtr and not self._applied_dtr:
            with self._lock:
                self._device.host_open(dtr=True)   # an inactive-to-active edge resets the Uno
        self._applied_dtr = dtr

    def _update_rts_state(self) -> None:
        pass

    def _update_break_state(self) -> None:
        pass

    def _line(self, name: str) -> bool:
        if not self.is_open:
            raise PortNotOpenError()
        return self.MODEM_LINES[name]

    cts = property(lambda self: self._line("cts"))
    dsr = property(lambda self: self._line("dsr"))
    ri = property(lambda self: self._line("ri"))
    cd = property(lambda self: self._line("cd"))
