"""One serial contract, every endpoint (after python-can's back-to-back tests).

Each test runs against every pair of
- endpoint: `softloop://` in process (fast mode), a pty, raw TCP (`socket://`), RFC 2217
  (`rfc2217://`, through pyserial's client); the real-time ones are served by a `softloop-emu`
  subprocess (`python -m firmware_sim.emu_cli`), as a user would run it;
- rig: the tests' echo rig (`echo_rig.py`: an Uno running an echo sketch) and the built-in
  `regulator-bench` running StandardFirmata.

What every endpoint must do: opening resets the board and its start-up output arrives; bytes
make the round trip, in order and unaltered (all 256 values, where the sketch echoes); a burst
larger than the Uno's 63-byte RX ring, sent while the sketch is busy, is cut to 63 bytes; close and
reopen resets the board again; many opens and closes do not hurt the emulator.

Real-time runs are sped up (`SPEED`) so a reset costs a fraction of a second. Timeouts are only
failure bounds (virtual seconds in process, wall seconds otherwise); nothing asserts on timing.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import pytest
import serial

import echo_rig
from bus import urlhandler

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
SPEED = 5.0
TIMEOUT_S = 10.0          # a failure bound: virtual s in process, wall s for real-time endpoints


@dataclass(frozen=True)
class RigProfile:
    name: str
    spec: str
    builder: str | None                  # MODULE:FUNC, or None for the built-in rigs
    banner_end: bytes
    banner_ok: Callable[[bytes], bool]
    request: bytes
    response: bytes
    echoes: bool                         # the sketch echoes: transparency and busy tests apply


ECHO = RigProfile("echo", "echo", "echo_rig:build_echo_rig", b"\n",
                  lambda b: b == echo_rig.BANNER.encode() + b"\r\n", b"hello", b"hello", echoes=True)
FIRMATA = RigProfile("firmata", "regulator-bench", None, b"\xf7",
                     # REPORT_VERSION then REPORT_FIRMWARE F0 79 02 05 "StandardFirmata.ino" F7
                     lambda b: b.startswith(b"\xf9\x02\x05\xf0\x79\x02\x05") and b.endswith(b"\xf7"),
                     b"\xf9", b"\xf9\x02\x05", echoes=False)
PROFILES = [ECHO, FIRMATA]
ENDPOINTS = ["softloop", "pty", "tcp", "rfc2217"]
#: open/close cycles for the endurance test (pyserial's socket:// and rfc2217:// clients sleep
#: 0.3 s in every close, "in case of quick reconnects")
CYCLES = {"softloop": 50, "pty": 50, "tcp": 5, "rfc2217": 4}


def _builder(profile: RigProfile):
    if profile.builder is None:
        return None
    module, _, func = profile.builder.partition(":")
    assert module == "echo_rig"
    return getattr(echo_rig, func)


class InProcess:
    """`softloop://` through pyserial's URL handler mechanism."""

    kind = "softloop"

    def __init__(self, profile: RigProfile):
        self.profile = profile
        self.url = f"softloop://{profile.spec}"

    def open(self) -> serial.SerialBase:
        return serial.serial_for_url(self.url, 57600, timeout=TIMEOUT_S,
                                     rig_builder=_builder(self.profile))

    def close(self) -> None:
        pass


class Emulator:
    """A `softloop-emu` subprocess serving one endpoint."""

    FLAGS = {"pty": ["--pty"], "tcp": ["--tcp", "0"], "rfc2217": ["--rfc2217", "0"]}

    def __init__(self, kind: str, profile: RigProfile):
        self.kind = kind
        self.profile = profile
        cmd = [sys.executable, "-m", "firmware_sim.emu_cli", profile.spec, "--speed", str(SPEED),
               *self.FLAGS[kind]]
        if profile.builder:
            cmd += ["--builder", profile.builder]
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), str(HERE)]))
        self.stderr = tempfile.TemporaryFile(mode="w+")
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=self.stderr, text=True,
                                     env=env, cwd=ROOT)
        self.url = self.proc.stdout.readline().strip()
        if not self.url:
            self.proc.wait(timeout=10)
            pytest.fail(f"softloop-emu did not start (exit {self.proc.returncode}): {self.errors()}")

    def errors(self) -> str:
        self.stderr.seek(0)
        return self.stderr.read().strip()

    def open(self) -> serial.SerialBase:
        if self.proc.poll() is not None:
            pytest.fail(f"softloop-emu died (exit {self.proc.returncode}): {self.errors()}")
        return serial.serial_for_url(self.url, 57600, timeout=TIMEOUT_S)

    def close(self) -> tuple[int, str]:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            code = self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait()
        self.proc.stdout.close()
        errors = self.errors()
        self.stderr.close()
        return code, errors


@pytest.fixture(scope="module", params=[(e, p) for p in PROFILES for e in ENDPOINTS],
                ids=[f"{e}-{p.name}" for p in PROFILES for e in ENDPOINTS])
def harness(request):
    kind, profile = request.param
    if kind == "softloop":
        urlhandler.register()
        h = InProcess(profile)
        yield h
        urlhandler.unregister()
        return
    h = Emulator(kind, profile)
    yield h
    code, errors = h.close()
    # the emulator survived the whole module and stops cleanly on SIGTERM
    assert code == 0, errors
    assert "of virtual time" in errors


@contextmanager
def opened(h):
    port = h.open()
    try:
        yield port
    finally:
        port.close()


def read_banner(port, profile: RigProfile) -> bytes:
    banner = port.read_until(profile.banner_end, size=4096)
    assert profile.banner_ok(banner), f"start-up output {banner!r}"
    return banner


def exchange(port, profile: RigProfile, request: bytes | None = None, response: bytes | None = None):
    request = profile.request if request is None else request
    response = profile.response if response is None else response
    port.write(request)
    got = port.read(len(response))
    assert got == response


# --- the contract -----------------------------------------------------------------------------
def test_open_resets_the_board_and_start_up_output_arrives(harness):
    with opened(harness) as port:
        read_banner(port, harness.profile)


def test_round_trip(harness):
    with opened(harness) as port:
        read_banner(port, harness.profile)
        exchange(port, harness.profile)
        exchange(port, harness.profile)


def test_bytes_arrive_in_order_and_unaltered(harness):
    profile = harness.profile
    with opened(harness) as port:
        read_banner(port, profile)
        if profile.echoes:
            # every byte value (IAC 0xFF for RFC 2217, NUL, CR, LF, XON/XOFF for a tty) but the
            # sketch's BUSY command, in writes of several sizes
            data = bytes(b for b in range(256) if b != echo_rig.BUSY) * 2
            start = 0
            for size in (1, 7, 60, 200, 242):
                port.write(data[start:start + size])
                start += size
            assert start == len(data)
            assert port.read(len(data)) == data
        else:
            port.write(profile.request * 20)
            assert port.read(len(profile.response) * 20) == profile.response * 20


def test_close_and_reopen_resets_the_board_again(harness):
    profile = harness.profile
    port = harness.open()
    try:
        read_banner(port, profile)
        exchange(port, profile)
        port.close()
        port.open()
        read_banner(port, profile)           # the board rebooted: start-up output again
        exchange(port, profile)
    finally:
        port.close()


def test_a_burst_beyond_the_rx_ring_while_busy_is_cut_to_63_bytes(harness):
    profile = harness.profile
    if not profile.echoes:
        pytest.skip("needs a sketch that can be told to be busy")
    burst = bytes(0x21 + i % 90 for i in range(200))
    with opened(harness) as port:
        read_banner(port, profile)
        port.write(bytes([echo_rig.BUSY]) + burst)
        assert port.read_until(b"\n") == b"63\r\n"    # what the ring held when the sketch looked
        assert port.read(63) == burst[:63]           # the rest was dropped
        exchange(port, profile)                      # and nothing else is left in the pipe


def test_many_opens_and_closes_do_not_hurt_the_emulator(harness):
    for _ in range(CYCLES[harness.kind]):
        port = harness.open()
        port.close()
    with opened(harness) as port:
        read_banner(port, harness.profile)
        exchange(port, harness.profile)
