"""Opening the serial port that leads to a board.

The host talks to boards through a port string and nothing else, so the same code runs against a
real Arduino and against the emulator:

=============================  ==========================================================
``/dev/ttyACM0``, ``COM3``      a real board (USB CDC); opening it pulses DTR and resets the Uno
``/dev/pts/7``                  a pseudo-terminal (e.g. one the emulator serves)
``socket://host:port``          raw TCP (pyserial's ``protocol_socket``)
``rfc2217://host:port``         telnet with RFC 2217 port control (pyserial's ``protocol_rfc2217``)
``softloop://RIG?seed=N&k=v``   the emulator in-process, served by ``bus.urlhandler.protocol_softloop``
=============================  ==========================================================

``softloop://`` is resolved by pyserial's URL handler mechanism: :func:`serial.serial_for_url` looks
up ``<package>.protocol_<scheme>`` for every package *name* in ``serial.protocol_handler_packages``.
We append the name ``"bus.urlhandler"`` to that list and never import it ourselves. The host must
never import the emulator (``tests/host/test_layering.py`` enforces it): code that runs against a
real board cannot depend on the emulator being installed, and a host that imported it could
accidentally reach into the emulated chips instead of talking to them over the wire. pyserial
imports the handler only when a ``softloop://`` URL is actually opened; if the emulator is not
installed, that one scheme fails with a clear :class:`PortError` and every other port still works.

Errors: :func:`open_port` turns every way opening can fail (no such device, busy or locked,
permission, refused TCP connection, unknown scheme or rig) into a :class:`PortError` whose message
is one line. Reads and writes that fail later (the USB cable pulled, the emulator gone) are mapped
to ``PortError("port X vanished ...")`` (:func:`vanished`) by the Firmata client.
"""

from __future__ import annotations

import errno
import importlib.util
from pathlib import Path

import serial

from host.errors import PortError

#: pyserial URL handler package of the emulator; a *name*, resolved by pyserial on demand
SOFTLOOP_HANDLER_PACKAGE = "bus.urlhandler"

#: StandardFirmata's baud rate
FIRMATA_BAUD = 57600

#: default read timeout of the port: the granularity at which the client notices silence. With
#: ``softloop://`` a read that times out advances *virtual* time by this much.
DEFAULT_READ_TIMEOUT_S = 0.05


def register_softloop_handler() -> None:
    """Make ``softloop://`` URLs resolvable by pyserial, without importing the emulator."""
    if SOFTLOOP_HANDLER_PACKAGE not in serial.protocol_handler_packages:
        serial.protocol_handler_packages.append(SOFTLOOP_HANDLER_PACKAGE)


def scheme_of(port: str) -> str | None:
    """``"softloop"`` for ``softloop://bench``; None for a device path."""
    if "://" in port:
        return port.split("://", 1)[0].lower()
    return None


def _emulator_state() -> str:
    """Why pyserial found no ``softloop://`` handler: the emulator is absent, or present but its
    import failed (pyserial swallows the ImportError). Told apart without importing it: only the
    top-level package is looked up, which runs none of its code."""
    top, *inner = SOFTLOOP_HANDLER_PACKAGE.split(".")
    try:
        spec = importlib.util.find_spec(top)
    except (ImportError, ValueError):
        spec = None
    # another project's package of the same name is not the emulator: look for the handler's file
    handler = Path(*inner, "protocol_softloop.py")
    where = next((Path(d) for d in (spec.submodule_search_locations or []) if (Path(d) / handler).is_file()),
                 None) if spec is not None else None
    if where is None:
        return f"(package {SOFTLOOP_HANDLER_PACKAGE}), which is not installed"
    return (f"(package {SOFTLOOP_HANDLER_PACKAGE}), which is installed at {where} but does not import: a "
            "module it needs is missing, or the install is older than the sources (pip install -e . again)")


def _open_failure_message(port: str, exc: BaseException) -> str:
    """One line describing why `port` could not be opened."""
    text = " ".join(str(exc).split())  # one line, whatever the backend put in the message
    code = getattr(exc, "errno", None)
    scheme = scheme_of(port)
    if isinstance(exc, ValueError) and "protocol" in text and "not known" in text:
        if scheme == "softloop":
            return f"cannot open {port}: softloop:// ports need the softloop emulator {_emulator_state()}"
        return f"cannot open {port}: unknown port scheme '{scheme}://'"
    if code == errno.ENOENT or "FileNotFoundError" in text or "No such file" in text:
        return f"cannot open {port}: no such port"
    if code in (errno.EBUSY, errno.EAGAIN, errno.EWOULDBLOCK) or "exclusively lock" in text \
            or "Resource busy" in text:
        return f"cannot open {port}: port is busy (another program has it open)"
    if code == errno.EACCES or "PermissionError" in text or "Permission denied" in text:
        # Windows reports a port held by another program as PermissionError
        return f"cannot open {port}: permission denied (or the port is in use)"
    if code == errno.ENXIO or code == errno.ENODEV:
        return f"cannot open {port}: no device behind this port"
    if text.startswith(f"{port}: "):
        text = text[len(port) + 2:]   # a backend that names the port itself (softloop://'s rig errors)
    return f"cannot open {port}: {text or type(exc).__name__}"


def open_port(port: str, baudrate: int = FIRMATA_BAUD,
              timeout_s: float = DEFAULT_READ_TIMEOUT_S) -> serial.Serial:
    """Open `port` (a device path or a pyserial URL) and return the open pyserial object.

    The port is opened with ``exclusive=True`` where the backend supports it (POSIX device paths
    take an advisory lock), so a second program on the same board fails at once with
    "port is busy" instead of stealing half of the bytes. `timeout_s` is the read timeout; it must
    be finite so that silence is noticed (the client counts timed-out reads as elapsed time).

    Raises :class:`PortError` with a one-line message on any failure.
    """
    if not isinstance(port, str) or not port.strip():
        raise PortError("no port given")
    if not (timeout_s is not None and 0 <= timeout_s < float("inf")):
        raise ValueError(f"port read timeout must be a finite number of seconds, got {timeout_s}")
    register_softloop_handler()
    try:
        try:
            ser = serial.serial_for_url(port, baudrate=baudrate, timeout=timeout_s,
                                        exclusive=True, do_not_open=True)
        except (TypeError, ValueError) as exc:
            if "exclusive" not in str(exc):
                raise
            # a backend that does not know the `exclusive` keyword
            ser = serial.serial_for_url(port, baudrate=baudrate, timeout=timeout_s,
                                        do_not_open=True)
        ser.open()
    except PortError:
        raise
    except Exception as exc:  # the boundary to every pyserial backend: all of it is "cannot open"
        raise PortError(_open_failure_message(port, exc)) from exc
    return ser


def vanished(port: str, exc: BaseException) -> PortError:
    """The error for a port that fails after it was opened."""
    detail = " ".join(str(exc).split())
    return PortError(f"port {port} vanished" + (f" ({detail})" if detail else ""))


#: what a failing open port raises (the Firmata client maps them to `vanished`)
try:  # pyserial's POSIX backend lets termios.error (not an OSError) out of flush() and friends
    import termios
    IO_ERRORS: tuple[type[BaseException], ...] = (serial.SerialException, OSError, termios.error)
except ImportError:  # Windows
    IO_ERRORS = (serial.SerialException, OSError)

