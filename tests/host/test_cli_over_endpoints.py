"""The lab's workflow end to end, each side its own process: `softloop-emu regulator-bench` serves
the Uno on a pty and on RFC 2217, a terminal program and the `softloop` CLI talk to it."""

import json
import shutil
import signal
import subprocess
import sys
import time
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


def _rows(path: Path) -> int:
    try:
        return len(path.read_text().splitlines())
    except FileNotFoundError:
        return 0


def _vanishing(rig: str, csv_path: Path, lines: int, *args) -> subprocess.CompletedProcess:
    """`softloop ARGS --csv CSV_PATH` against `rig` served on a pty by an emulator process that is
    killed (SIGKILL: the USB cable pulled) once the CSV has `lines` lines, whatever the machine's
    speed; the CLI's result."""
    emu = subprocess.Popen([sys.executable, "-m", "firmware_sim.emu_cli", rig, "--pty", "--speed", "5"], cwd=ROOT,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    host = None
    try:
        pty = emu.stdout.readline().strip()
        assert pty.startswith("/dev/pts/"), pty
        host = subprocess.Popen([sys.executable, "-m", "host.cli", "--port", pty, "--timeout", "20", *args,
                                 "--csv", str(csv_path)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
        deadline = time.monotonic() + 120
        while _rows(csv_path) < lines and host.poll() is None:
            assert time.monotonic() < deadline, f"{csv_path.name}: {_rows(csv_path)} lines after 120 s"
            time.sleep(0.02)
        assert host.poll() is None, host.communicate()       # still running when the port goes
        emu.kill()
        out, err = host.communicate(timeout=60)
        return subprocess.CompletedProcess(host.args, host.returncode, out, err)
    finally:
        for proc in (emu, host):
            if proc is not None and proc.poll() is None:
                proc.kill()
        emu.communicate(timeout=60)


def test_a_port_that_vanishes_mid_log_keeps_the_rows_logged(tmp_path):
    """`softloop log` streams to a CSV when the emulator serving the pty dies: one line, exit 1, and
    every row logged until then is in the file (rows are written as they come, not at the end)."""
    csv_path = tmp_path / "log.csv"
    log = _vanishing("regulator-bench", csv_path, 500, "log", "38", "--duration", "600")
    assert log.returncode == 1 and log.stderr.count("\n") == 1 and "vanished" in log.stderr, log.stderr
    rows = csv_path.read_text().splitlines()
    assert rows[0] == "time_s,address,counts10,kPa" and len(rows) >= 500
    times = [float(r.split(",")[0]) for r in rows[1:]]
    assert times == sorted(times) and times[-1] - times[0] == pytest.approx(0.01 * (len(times) - 1), rel=0.05)
    for r in rows[1:]:
        t, a, c, k = r.split(",")
        assert a == "38" and 0 <= int(c) < 1024


def test_a_port_that_vanishes_under_the_beam_pid_says_the_coils_may_be_on(tmp_path):
    """The seed's Uno has its own 12 V supply (sect. 4.5.2): with the USB cable gone it keeps driving
    its last PWM, so the error says the drivers could not be switched off; the rows are kept."""
    from host.beam_calibration import calibrate
    from host.firmata import Firmata
    cal_path, csv_path = tmp_path / "cal.json", tmp_path / "pid.csv"
    with Firmata.open("softloop://sma-prismatic") as board:
        calibrate(board, repetitions=1).save(cal_path)
    run = _vanishing("sma-prismatic", csv_path, 21, "beam", "pid", "--calibration", str(cal_path), "--step", "30",
                     "--duration", "600")
    last = run.stderr.splitlines()[-1]
    assert run.returncode == 1 and "Traceback" not in run.stderr, run.stderr
    assert last.startswith("softloop: error: port ") and "vanished" in last, last
    assert last.endswith("could not reach the SMA drivers to switch them off, control stopped"), last
    rows = csv_path.read_text().splitlines()
    assert rows[0].startswith("time_s,") and len(rows) >= 21           # 10 Hz until the port went


def test_a_port_that_vanishes_under_skin_tracking_says_the_vent_is_not_confirmed(tmp_path):
    """With the regulators on their own supply a lost USB link leaves them at their set points: the
    error says which vents were not confirmed; the rows are kept."""
    from host.skin import lab_layouts
    from host.skin_calibration import calibrate
    from host.firmata import Firmata
    cal_path, csv_path = tmp_path / "skin.json", tmp_path / "track.csv"
    with Firmata.open("softloop://skin-1seg", timeout_s=10) as board:
        calibrate(board, lab_layouts(1), sensor_repeats=1, sensor_lengths_mm=[95.0, 105.0, 115.0],
                  actuator_lengths_mm=[110.0, 100.0, 90.0, 80.0]).save(cal_path)
    run = _vanishing("skin-1seg", csv_path, 21, "skin", "track", "--calibration", str(cal_path), "--kb", "60",
                     "--duration", "600")
    last = run.stderr.splitlines()[-1]
    assert run.returncode == 1 and "Traceback" not in run.stderr, run.stderr
    assert last.startswith("softloop: error: port ") and "vanished" in last, last
    assert "vent not confirmed for actuator 1 of skin 1" in last and last.endswith("control stopped"), last
    rows = csv_path.read_text().splitlines()
    assert rows[0].startswith("time_s,") and len(rows) >= 21


def test_a_port_that_vanishes_mid_step_test_keeps_the_trials_finished(tmp_path):
    """Table D.2's trials go to --csv as each ends: the trials finished before the port went are in
    the file."""
    csv_path = tmp_path / "d2.csv"
    run = _vanishing("regulator-bench", csv_path, 3, "regulator", "step-test", "38", "--setpoints", "34,69,103",
                     "--duration", "4", "--trials", "2")
    assert run.returncode == 1 and run.stderr.count("\n") == 1 and "vanished" in run.stderr, run.stderr
    rows = csv_path.read_text().splitlines()
    assert rows[0] == "setpoint_kpa,trial,setpoint_counts,atmosphere_kpa,settling_time_s,overshoot_pct," \
                      "steady_state_error_kpa"
    assert [r.split(",")[:2] for r in rows[1:3]] == [["34", "1"], ["34", "2"]] and len(rows) < 7
