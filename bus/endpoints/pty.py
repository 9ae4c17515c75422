"""A pseudo-terminal endpoint: the emulated port appears as a tty that any program can open.

URL format: the slave's path, e.g. `/dev/pts/7`, or the symlink given as `link` (`--link PATH`
on `softloop-emu`), e.g. `/tmp/ttyUNO`. Open it as a serial port: `serial.Serial("/dev/pts/7")`,
`picocom /dev/pts/7`, `screen /dev/pts/7`.

Opens and closes: a pty has no DTR line, so opening the slave counts as opening the port with DTR
asserted (the Uno resets, as it does when Linux opens `/dev/ttyACM0`), and the last close of the
slave closes it. Two ways to see them (`detect`):
- "inotify" (Linux, the default): an inotify watch on the slave's device node reports every open
  (IN_OPEN) and every last close of an open file description (IN_CLOSE_WRITE/NOWRITE); their
  running count going 0 -> 1 is a host open, 1 -> 0 a host close. Exact, however fast a host
  closes and reopens, and without polling. The endpoint keeps a slave descriptor of its own
  (opened before the watch, so it is not counted) to flush, at every host open and close, what is
  waiting in the slave's input: a pty would hand bytes the last host left unread to the next
  process that opens it, where a USB port starts empty.
- "hangup" (fallback when inotify is unavailable): Linux reports POLLHUP on the master while no
  process holds the slave open. The reader watches for POLLHUP to clear (checked every
  `HANGUP_POLL_S`: poll returns at once while the master is hung up) and for it to come back
  (immediate). A close followed by a reopen faster than the reader thread wakes (pyserial's
  `close(); open()` is) is missed, and bytes left unread by a host are seen by the next one.
Bytes a host writes just before closing are delivered, before the close.

Not modelled on a pty: DTR and RTS (pyserial's `port.dtr = ...` raises ENOTTY on any pty, this
one included), the host's baud rate (ignored: no mismatch garbling), break.

Bytes from the device are written to the master only while a host has the slave open (a pty
would otherwise keep them for the next process to open it, which a USB port never does).
When the host does not read and the pty's buffer fills, bytes are dropped (`dropped_to_host`), as
the Uno's USB bridge drops what the host does not collect.
"""

from __future__ import annotations

import ctypes
import errno
import os
import select
import struct
import termios
import threading
import tty

from bus.clock import RealtimeSimulator
from bus.endpoints import RealtimeEndpoint, SerialDevice

#: how often to look for a host opening the slave while none has it open
HANGUP_POLL_S = 0.005
READ_CHUNK = 4096


class PtyEndpoint(RealtimeEndpoint):
    """Serve `device` on a new pseudo-terminal; `port` is the path for hosts to open."""

    def __init__(self, sim: RealtimeSimulator, device: SerialDevice, link: str | None = None,
                 detect: str = "auto"):
        """`detect`: "inotify" (Linux), "hangup" (POLLHUP only), or "auto" (inotify if it works)."""
        if detect not in ("auto", "inotify", "hangup"):
            raise ValueError(f"detect must be 'auto', 'inotify' or 'hangup', got {detect!r}")
        self._master, slave = os.openpty()
        self._inotify: _Inotify | None = None
        self.link: str | None = None
        try:
            self.slave_path = os.ttyname(slave)
            tty.setraw(slave)            # no echo, no line editing, no CR/LF mapping, 8 bits
            attrs = termios.tcgetattr(slave)
            attrs[2] |= termios.CLOCAL   # no modem control: a hang-up of the host is not a signal
            termios.tcsetattr(slave, termios.TCSANOW, attrs)
            if detect != "hangup":
                try:
                    self._inotify = _Inotify(self.slave_path)
                except OSError:
                    if detect == "inotify":
                        raise
            if link is not None:
                self._make_link(link)
        except BaseException:
            os.close(self._master)
            os.close(slave)
            if self._inotify is not None:
                self._inotify.close()
            raise
        if self._inotify is not None:
            # inotify counts the hosts' opens; holding the slave lets us flush what a host left
            # unread when it closed (a pty keeps it for the next process, a USB port does not)
            self._slave: int | None = slave
        else:
            os.close(slave)              # from now on POLLHUP means "no host has it open"
            self._slave = None
        os.set_blocking(self._master, False)
        #: how opens and closes are detected: "inotify" or "hangup"
        self.detect = "inotify" if self._inotify is not None else "hangup"
        super().__init__(sim, device)
        self._hangup = select.poll()
        self._hangup.register(self._master, 0)   # POLLHUP is always reported
        self._host_open = False
        self._wake_r, self._wake_w = os.pipe()
        self._closing = False
        self._closed = False
        self._thread = threading.Thread(target=self._reader, name=f"pty reader {self.slave_path}",
                                        daemon=True)
        self._thread.start()

    @property
    def port(self) -> str:
        """What a host opens: the symlink if one was made, else the slave's path."""
        return self.link or self.slave_path

    # --- symlink ------------------------------------------------------------------------------
    def _make_link(self, link: str) -> None:
        if os.path.lexists(link):
            if not os.path.islink(link):
                raise FileExistsError(f"{link} exists and is not a symlink; not replacing it")
            os.unlink(link)              # a stale link from an earlier run
        os.symlink(self.slave_path, link)
        self.link = link

    def _remove_link(self) -> None:
        if self.link is not None:
            try:
                if os.readlink(self.link) == self.slave_path:
                    os.unlink(self.link)
            except OSError:
                pass

    # --- reader thread ------------------------------------------------------------------------
    def _reader(self) -> None:
        try:
            if self._inotify is not None:
                self._watch_inotify()
            else:
                self._watch_hangup()
        except BaseException as e:
            if not self._closing:
                self._fail(e)
        finally:
            if self._host_open:
                self._host_open = False
                self._post_close()

    def _host_opened(self) -> None:
        if not self._host_open:
            self._host_open = True
            self._post_open(dtr=True)

    def _host_closed(self) -> None:
        if self._host_open:
            self._read_available()       # what the host wrote before closing belongs to it
            if self._slave is not None:
                self._flush_to_host()    # what it left unread goes, before anyone can reopen
            self._host_open = False
            self._post_close()

    def _watch_inotify(self) -> None:
        """Count the slave's open file descriptions from IN_OPEN / IN_CLOSE events."""
        ino = self._inotify
        poller = select.poll()
        poller.register(self._wake_r, select.POLLIN)
        poller.register(ino.fd, select.POLLIN)
        poller.register(self._master, select.POLLIN)   # never hung up: we hold the slave
        opens = 0
        while not self._closing:
            events = dict(poller.poll(None))
            if self._wake_r in events:
                break
            if ino.fd in events:
                for mask in ino.read():
                    if mask & _IN_Q_OVERFLOW:
                        # events were lost: a host may or may not be there; assume the state
                        # we are in continues
                        continue
                    if mask & _IN_OPEN:
                        opens += 1
                    elif mask & (_IN_CLOSE_WRITE | _IN_CLOSE_NOWRITE):
                        opens = max(0, opens - 1)
                    if opens > 0 and not self._host_open:
                        self._flush_to_host()      # nothing from before this open
                        self._host_opened()
                    elif opens == 0 and self._host_open:
                        self._host_closed()
            if self._host_open and events.get(self._master, 0) & select.POLLIN:
                self._read_available()

    def _flush_to_host(self) -> None:
        try:
            termios.tcflush(self._slave, termios.TCIFLUSH)
        except termios.error:
            pass

    def _watch_hangup(self) -> None:
        """Without inotify: POLLHUP on the master means no slave is open (see the docstring)."""
        poller = select.poll()
        poller.register(self._master, select.POLLIN)
        poller.register(self._wake_r, select.POLLIN)
        while not self._closing:
            if not self._host_open:
                events = dict(poller.poll(0))
                if self._wake_r in events:
                    break
                ev = events.get(self._master, 0)
                if ev & select.POLLHUP and not ev & select.POLLIN:
                    # poll() returns at once while the master is hung up, so nap instead
                    select.select([self._wake_r], [], [], HANGUP_POLL_S)
                    continue
                self._host_opened()
            events = dict(poller.poll(None))
            if self._wake_r in events:
                break
            ev = events.get(self._master, 0)
            if ev & select.POLLIN and self._read_available():
                continue
            if ev & (select.POLLHUP | select.POLLERR):
                self._host_closed()

    def _hung_up(self) -> bool:
        return any(ev & select.POLLHUP for _, ev in self._hangup.poll(0))

    def _read_available(self) -> bool:
        """Read what the host wrote; False when there was nothing (or only the hang-up)."""
        got = False
        while True:
            try:
                data = os.read(self._master, READ_CHUNK)
            except BlockingIOError:
                return got
            except OSError as e:
                if e.errno == errno.EIO:      # no slave open and nothing left to read
                    return got
                raise
            if not data:
                return got
            got = True
            self._post_data(data)

    # --- simulation thread --------------------------------------------------------------------
    def _send_to_host(self, data: bytes) -> None:
        if self._closed:
            return
        # without inotify, the reader thread notices a close within a poll: check here too so
        # that no byte is left in the pty for the next process that opens it
        if self._slave is None and self._hung_up():
            self.dropped_to_host += len(data)
            return
        try:
            n = os.write(self._master, data)
        except BlockingIOError:
            n = 0
        except OSError as e:
            if e.errno != errno.EIO:
                raise
            n = 0
        self.dropped_to_host += len(data) - n

    # --- shutdown -----------------------------------------------------------------------------
    def close(self) -> None:
        """Stop the reader, close the pty and remove the symlink. Idempotent."""
        if self._closed:
            return
        self._closing = True
        os.write(self._wake_w, b"x")
        self._thread.join(timeout=5)
        self._closed = True
        super().close()
        self._remove_link()
        for fd in (self._master, self._wake_r, self._wake_w, self._slave):
            if fd is None:
                continue
            try:
                os.close(fd)
            except OSError:
                pass
        if self._inotify is not None:
            self._inotify.close()


# --- inotify, through libc (Linux) -------------------------------------------------------------
_IN_CLOSE_WRITE = 0x00000008
_IN_CLOSE_NOWRITE = 0x00000010
_IN_OPEN = 0x00000020
_IN_Q_OVERFLOW = 0x00004000
_EVENT = struct.Struct("iIII")      # wd, mask, cookie, len (then len bytes of name)


class _Inotify:
    """An inotify instance watching one file for opens and closes."""

    def __init__(self, path: str):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            init, add_watch = libc.inotify_init1, libc.inotify_add_watch
        except (OSError, AttributeError) as e:
            raise OSError(errno.ENOSYS, f"inotify not available: {e}") from None
        add_watch.argtypes = (ctypes.c_int, ctypes.c_char_p, ctypes.c_uint32)
        self.fd = init(os.O_NONBLOCK | os.O_CLOEXEC)
        if self.fd < 0:
            err = ctypes.get_errno()
            raise OSError(err, f"inotify_init1: {os.strerror(err)}")
        if add_watch(self.fd, os.fsencode(path), _IN_OPEN | _IN_CLOSE_WRITE | _IN_CLOSE_NOWRITE) < 0:
            err = ctypes.get_errno()
            os.close(self.fd)
            raise OSError(err, f"inotify_add_watch {path}: {os.strerror(err)}")

    def read(self) -> list[int]:
        """The masks of the events queued so far, in order."""
        masks = []
        while True:
            try:
                data = os.read(self.fd, 4096)
            except BlockingIOError:
                return masks
            offset = 0
            while offset + _EVENT.size <= len(data):
                _, mask, _, length = _EVENT.unpack_from(data, offset)
                masks.append(mask)
                offset += _EVENT.size + length

    def close(self) -> None:
        try:
            os.close(self.fd)
        except OSError:
            pass
