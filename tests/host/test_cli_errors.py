"""Every mistake a user can make on the command line: one line on stderr, exit 2 for usage and
value errors (nothing sent), 1 for port and device errors, never a traceback."""

import os
import pty
import subprocess
import sys
from pathlib import Path

import pytest

from host.cli import main

ROOT = Path(__file__).resolve().parents[2]
NO_PORT = "/dev/softloop-no-such-port"


@pytest.fixture(autouse=True)
def no_env_port(monkeypatch):
    monkeypatch.delenv("SOFTLOOP_PORT", raising=False)


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def one_line(err: str) -> str:
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("softloop: error: "), err
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("argv, code, text", [
    ([], 2, "required: COMMAND"),
    (["frobnicate"], 2, "invalid choice: 'frobnicate'"),
    (["regulator"], 2, "regulator: the following arguments are required: ACTION"),
    (["regulator", "read", "38"], 2, "no port given: use --port PORT or set SOFTLOOP_PORT"),
    (["--port", NO_PORT, "regulator", "read"], 2, "required: ADDRESS"),
    (["--port", NO_PORT, "regulator", "read", "abc"], 2, "not an I2C address: 'abc'"),
    (["--port", NO_PORT, "regulator", "read", "200"], 2, "I2C address must be 1..127"),
    (["--port", NO_PORT, "regulator", "read", "0x80"], 2, "I2C address must be 1..127"),
    (["--port", NO_PORT, "regulator", "read", "38", "--unit", "bar"], 2, "unit must be one of kPa, psi, counts"),
    # set points outside the sensor's range are refused before the port is even opened
    (["--port", NO_PORT, "regulator", "set", "38", "300"], 2, "outside the ASDX 030PD sensor's range"),
    (["--port", NO_PORT, "regulator", "set", "38", "31", "--unit", "psi"], 2, "-206.8 to 206.8 kPa"),
    (["--port", NO_PORT, "regulator", "set", "38", "-250"], 2, "outside"),
    (["--port", NO_PORT, "regulator", "set", "38", "nan"], 2, "not a finite number"),
    (["--port", NO_PORT, "regulator", "band", "38", "30"], 2, "half band must be 0..25 counts"),
    (["--port", NO_PORT, "regulator", "band", "38", "1.5"], 2, "whole number"),
    (["--port", NO_PORT, "regulator", "mode", "38", "turbo"], 2, "invalid choice: 'turbo'"),
    (["--port", NO_PORT, "regulator", "state", "38", "explode"], 2, "invalid choice: 'explode'"),
    (["--port", NO_PORT, "regulator", "step-test", "38", "--setpoints", "34,abc"], 2, "not a number: 'abc'"),
    (["--port", NO_PORT, "regulator", "step-test", "38", "--setpoints", "0"], 2, "above atmosphere"),
    (["--port", NO_PORT, "regulator", "step-test", "38", "--setpoints", "34,300"], 2, "outside"),
    (["--port", NO_PORT, "regulator", "step-test", "38", "--duration", "0"], 2, "must be positive"),
    (["--port", NO_PORT, "regulator", "step-test", "38", "--trials", "0"], 2, "at least 1"),
    (["--port", NO_PORT, "regulator", "step-test", "38", "--interval-ms", "2"], 2, "too short"),
    (["--port", NO_PORT, "regulator", "disturbance", "38", "38"], 2, "two different addresses"),
    (["--port", NO_PORT, "regulator", "disturbance", "38", "39", "--interval-ms", "5"], 2, "too short"),
    (["--port", NO_PORT, "regulator", "disturbance", "38", "39", "--setpoint", "400"], 2, "outside"),
    (["--port", NO_PORT, "regulator", "profile", "38", "--csv", "/no/such/dir/p.csv"], 2, "cannot write /no/such/dir/p.csv"),
    (["--port", NO_PORT, "log", "38"], 2, "required: --duration"),
    (["--port", NO_PORT, "log", "38", "38", "--duration", "1"], 2, "listed twice"),
    (["--port", NO_PORT, "log", "38", "--duration", "1", "--json", "--csv", "-"], 2, "both want stdout"),
    (["--port", NO_PORT, "--json", "regulator", "profile", "38", "--csv", "-"], 2, "both want stdout"),
    (["--port", NO_PORT, "--json", "regulator", "disturbance", "38", "39", "--csv", "-"], 2, "both want stdout"),
    (["--port", NO_PORT, "--json", "regulator", "step-test", "38", "--csv", "-"], 2, "both want stdout"),
    (["--port", NO_PORT, "--json", "skin", "learn", "--calibration", "c.json", "--csv", "-"], 2, "both want stdout"),
    (["--port", NO_PORT, "skin", "learn", "--calibration", "c.json", "--csv", "/no/such/dir/l.csv"], 2,
     "cannot write /no/such/dir/l.csv"),
    (["--port", NO_PORT, "skin", "learn", "--calibration", "c.json", "--out", "/dev/null"], 2,
     "cannot write /dev/null: not a regular file"),
    (["--port", NO_PORT, "regulator", "step-test", "38", "--csv", "/no/such/dir/t.csv"], 2,
     "cannot write /no/such/dir/t.csv"),
    (["--port", NO_PORT, "regulator", "step-test", "38", "--duration", "1e300"], 2, "at most 604800 s (a week)"),
    (["--port", NO_PORT, "--timeout", "1e9", "info"], 2, "--timeout: at most 604800 s (a week)"),
    (["--port", NO_PORT, "log", *map(str, range(8, 17)), "--duration", "1", "--interval-ms", "100"], 2,
     "at most 8"),
    (["--timeout", "-1", "--port", NO_PORT, "info"], 2, "must be positive"),
    # a missing value, or one argparse reads as an option (a list starting with '-' before Python
    # 3.14): the line says how to pass a value that starts with '-'
    (["--port", NO_PORT, "skin", "estimate", "--calibration", "c.json", "--pressures"], 2,
     "--pressures: expected one argument (if the value starts with '-', write --pressures=VALUE)"),
    (["--port", NO_PORT, "skin", "estimate", "--calibration", "c.json", "--pressures", "-x"], 2,
     "--pressures: expected one argument (if the value starts with '-', write --pressures=VALUE)"),
    (["--port", NO_PORT, "skin", "estimate", "--calibration", "c.json", "--pressures=-5,0,0,0"], 2,
     "pressure -5 psi is outside 0-30 psi"),
    # port errors: exit 1
    (["--port", NO_PORT, "info"], 1, f"cannot open {NO_PORT}: no such port"),
    (["--port", NO_PORT, "regulator", "read", "38"], 1, "no such port"),
    (["--port", NO_PORT, "regulator", "set", "38", "34"], 1, "no such port"),
    (["--port", "nosuch://thing", "scan"], 1, "unknown port scheme 'nosuch://'"),
    (["--port", "socket://127.0.0.1:1", "info"], 1, "cannot open socket://127.0.0.1:1"),
    # options after the command work too
    (["info", "--port", NO_PORT], 1, "no such port"),
])
def test_errors(capsys, argv, code, text):
    got, out, err = run(capsys, *argv)
    line = one_line(err)
    assert text in line
    assert got == code
    assert out == ""


def test_help_exits_zero(capsys):
    assert main(["--help"]) == 0
    out, _ = capsys.readouterr()
    assert "usage: softloop" in out
    assert main(["regulator", "step-test", "--help"]) == 0
    out, _ = capsys.readouterr()
    assert "--setpoints" in out and "--interval-ms" in out


def test_every_commands_help_prints(capsys):
    """Each command's --help renders (argparse formats its help strings with %: a stray one breaks it)."""
    import argparse
    from host.cli import build_parser

    def commands(parser, path):
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs:
            yield path
        for a in subs:
            for name, sub in a.choices.items():
                yield from commands(sub, path + [name])
    paths = list(commands(build_parser(), []))
    assert ["beam", "calibrate"] in paths and ["skin", "track"] in paths and len(paths) >= 20
    for path in paths:
        assert main(path + ["--help"]) == 0, path
        out, err = capsys.readouterr()
        assert out.startswith("usage: softloop") and err == "", path


def test_port_from_environment(capsys, monkeypatch):
    monkeypatch.setenv("SOFTLOOP_PORT", NO_PORT)
    code, _, err = run(capsys, "info")
    assert code == 1 and f"cannot open {NO_PORT}" in one_line(err)


def test_silent_port_is_a_firmata_timeout(capsys):
    master, slave = pty.openpty()
    try:
        path = os.ttyname(slave)
        code, out, err = run(capsys, "--port", path, "--timeout", "0.3", "info")
        assert code == 1
        assert one_line(err) == f"softloop: error: no Firmata answer on {path} within 0.3 s"
    finally:
        os.close(master)
        os.close(slave)


def test_subprocess_one_line_no_traceback():
    env = {k: v for k, v in os.environ.items() if k != "SOFTLOOP_PORT"}
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    p = subprocess.run([sys.executable, "-m", "host.cli", "--port", NO_PORT, "regulator", "read", "38"],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 1
    assert p.stderr == f"softloop: error: cannot open {NO_PORT}: no such port\n"
    assert p.stdout == ""
    p = subprocess.run([sys.executable, "-m", "host", "regulator", "set", "38", "999", "--port", NO_PORT],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and "outside" in p.stderr


def test_a_terminal_without_unicode_still_gets_the_output():
    # an ASCII-only stdout (PYTHONIOENCODING, an old locale) must not cost a run its printed results
    env = {k: v for k, v in os.environ.items() if k != "SOFTLOOP_PORT"}
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONIOENCODING"] = "ascii"
    p = subprocess.run([sys.executable, "-m", "host", "beam", "pid", "--help"], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and p.stderr == ""
    assert "step from 0\\xb0 to DEG" in p.stdout


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs Linux's /dev/full")
def test_a_result_file_that_cannot_be_written_to_the_end_is_one_line(capsys):
    # the path opens (so the run starts), the writes fail (a full disk): exit 1, the file named
    code, out, err = run(capsys, "--port", "softloop://regulator-bench", "log", "38", "--duration", "0.5",
                         "--csv", "/dev/full")
    assert code == 1
    assert one_line(err) == "softloop: error: cannot write /dev/full: No space left on device (the file is incomplete)"


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs Linux's /dev/full")
def test_a_result_file_failing_to_close_does_not_hide_the_error_that_ended_the_run(capsys):
    # the header row waits in the file's buffer; the run ends on a missing board and the close then
    # fails too: the board's error is the one the user needs
    code, out, err = run(capsys, "--port", "softloop://regulator-bench", "log", "38", "99", "--duration", "0.5",
                         "--csv", "/dev/full")
    assert code == 1 and one_line(err) == "softloop: error: no device ACKs at I2C address 99 (0x63)"


@pytest.mark.parametrize("argv", [
    ["regulator", "profile", "50"],
    ["log", "50", "--duration", "1"],
    ["regulator", "disturbance", "38", "50"],
])
def test_a_run_that_fails_before_its_first_row_leaves_an_existing_csv_alone(capsys, tmp_path, argv):
    keep = tmp_path / "keep.csv"
    keep.write_text("yesterday's run\n")
    code, out, err = run(capsys, "--port", "softloop://regulator-bench", *argv, "--csv", str(keep))
    assert code == 1 and one_line(err) == "softloop: error: no device ACKs at I2C address 50 (0x32)"
    assert keep.read_text() == "yesterday's run\n"


def test_a_csv_in_a_directory_that_cannot_be_written_is_refused_before_the_run(capsys, tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):          # root writes anywhere, but not into /proc/sys
            locked = Path("/proc/sys")
            if not locked.is_dir() or os.access(locked, os.W_OK):
                pytest.skip("no directory here that this user cannot write")
        code, out, err = run(capsys, "--port", NO_PORT, "log", "38", "--duration", "1", "--csv",
                             str(locked / "log.csv"))
        assert code == 2 and one_line(err) == f"softloop: error: cannot write {locked / 'log.csv'}: permission denied"
    finally:
        (tmp_path / "locked").chmod(0o700)


def test_an_os_error_no_command_expected_is_one_line(capsys, monkeypatch):
    import host.cli as cli

    def boom(args, out):
        raise PermissionError(13, "Permission denied", "/var/lab/run.lock")
    monkeypatch.setattr(cli, "cmd_info", boom)
    code, out, err = run(capsys, "--port", NO_PORT, "info")
    assert code == 1 and one_line(err) == "softloop: error: /var/lab/run.lock: Permission denied"


def test_an_emulator_that_does_not_import_is_told_from_a_missing_one(tmp_path):
    # pyserial swallows the handler's ImportError; the message must not call a broken install absent
    bus = tmp_path / "bus"
    (bus / "urlhandler").mkdir(parents=True)
    (bus / "__init__.py").write_text("import softloop_module_that_is_not_there\n")
    (bus / "urlhandler" / "__init__.py").write_text("")
    (bus / "urlhandler" / "protocol_softloop.py").write_text("")
    env = {k: v for k, v in os.environ.items() if k != "SOFTLOOP_PORT"}
    env["PYTHONPATH"] = os.pathsep.join((str(tmp_path), str(ROOT), env.get("PYTHONPATH", "")))
    p = subprocess.run([sys.executable, "-m", "host", "--port", "softloop://regulator-bench", "info"], cwd=tmp_path,
                       env=env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 1 and p.stdout == ""
    assert p.stderr == ("softloop: error: cannot open softloop://regulator-bench: softloop:// ports need the softloop "
                        f"emulator (package bus.urlhandler), which is installed at {bus} but does not import: a "
                        "module it needs is missing, or the install is older than the sources (pip install -e . "
                        "again)\n")
    # another project's `bus` (no softloop handler in it) is not a broken emulator
    (bus / "urlhandler" / "protocol_softloop.py").unlink()
    p = subprocess.run([sys.executable, "-m", "host", "--port", "softloop://regulator-bench", "info"], cwd=tmp_path,
                       env=env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 1
    assert p.stderr == ("softloop: error: cannot open softloop://regulator-bench: softloop:// ports need the softloop "
                        "emulator (package bus.urlhandler), which is not installed\n")
