"""The lab's workflow end to end, each side its own process: `softloop-emu regulator-bench` serves
the Uno on a pty and on RFC 2217, a terminal program and the `softloop` CLI talk to it."""

import json
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SPEED = "4"     # virtual seconds per wall second: each CLI open costs ~3.1 s of boot and blink


@pytest.fixture(scope="module")
def emulator():
    proc = subprocess.Popen([sys.executable, "-m", "firmware_sim.emu_cli", "regulator-bench", "--pty",
                             "--rfc2217", "0", "--speed", SPEED], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        pty = proc.stdout.readline().strip()
        rfc = proc.stdout.readline().strip()
        assert pty.startswith("/dev/pts/") and rfc.startswith("rfc2217://127.0.0.1:"), (pty, rfc)
        yield pty, rfc
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0


def cli(port, *args):
    out = subprocess.run([sys.executable, "-m", "host.cli", "--port", port, "--timeout", "20", *args],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout


@pytest.mark.parametrize("which", ["pty", "rfc2217"])
def test_scan_and_a_set_read_round_trip(emulator, which):
    port = emulator[0] if which == "pty" else emulator[1]
    found = json.loads(cli(port, "--json", "scan"))
    assert found["addresses"] == [38, 39]
    cli(port, "regulator", "band", "38", "2")
    cli(port, "regulator", "set", "38", "69", "--unit", "kPa")
    cli(port, "regulator", "mode", "38", "auto")
    reading = json.loads(cli(port, "--json", "regulator", "read", "38"))
    assert abs(reading["kpa"] - 69.0) < 8.3        # servoed there, within the sensor's accuracy
    cli(port, "regulator", "set", "38", "0", "--unit", "kPa")   # vent for the next test


@pytest.mark.skipif(shutil.which("picocom") is None, reason="picocom not installed (.ci/run installs it)")
def test_a_terminal_program_sees_the_firmata_banner(emulator):
    pty = emulator[0]
    out = subprocess.run(["picocom", "-b", "57600", "-q", "--imap", "8bithex,spchex", "-x", "4000", pty],
                         stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=30)
    # picocom's open resets the board: 1 s bootloader, 2.1 s blink, then REPORT_VERSION and the
    # firmware name as 7-bit pairs
    assert "[f9][02][05]" in out.stdout
    assert "S[00]t[00]a[00]n[00]d[00]a[00]r[00]d[00]F[00]i[00]r[00]m[00]a[00]t[00]a" in out.stdout


def test_a_port_that_vanishes_mid_log_keeps_the_rows_logged(tmp_path):
    """The emulator serving the pty stops for good 30 virtual seconds in (its `--duration`) while
    `softloop log` streams to a CSV: one line, exit 1, and every row logged until then is in the file
    (rows are written as they come, not at the end)."""
    emu = subprocess.Popen([sys.executable, "-m", "firmware_sim.emu_cli", "regulator-bench", "--pty", "--speed", "10",
                            "--duration", "30"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    csv_path = tmp_path / "log.csv"
    try:
        pty = emu.stdout.readline().strip()
        assert pty.startswith("/dev/pts/"), pty
        log = subprocess.run([sys.executable, "-m", "host.cli", "--port", pty, "--timeout", "20", "log", "38",
                              "--duration", "600", "--csv", str(csv_path)], cwd=ROOT, capture_output=True,
                             text=True, timeout=120)
    finally:
        emu.communicate(timeout=60)
    assert log.returncode == 1 and log.stderr.count("\n") == 1 and "vanished" in log.stderr, log.stderr
    rows = csv_path.read_text().splitlines()
    assert rows[0] == "time_s,address,counts10,kPa" and len(rows) > 1000     # ~25 s at 10 ms
    for r in rows[1:]:
        t, a, c, k = r.split(",")
        assert a == "38" and 0 <= int(c) < 1024 and float(t) < 30.0
