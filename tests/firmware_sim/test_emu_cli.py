"""`softloop-emu`: describe, one-line errors, endpoints' lines on stdout, clean exits, trace."""

import json
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import serial

from firmware_sim import emu_cli

ROOT = Path(__file__).resolve().parents[2]
TESTS_BUS = ROOT / "tests" / "bus"
ECHO = ["echo", "--builder", "echo_rig:build_echo_rig"]


@pytest.fixture
def echo_importable(monkeypatch):
    monkeypatch.syspath_prepend(str(TESTS_BUS))


def run_main(capsys, *argv):
    code = emu_cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def spawn(*argv):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), str(TESTS_BUS)]))
    return subprocess.Popen([sys.executable, "-m", "firmware_sim.emu_cli", *argv], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(proc, sig=signal.SIGTERM):
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=20)
    return proc.returncode, out, err


# --- describe -----------------------------------------------------------------------------------
def test_describe_prints_the_rig_as_json(capsys):
    code, out, err = run_main(capsys, "regulator-bench", "--describe")
    assert code == 0 and err == ""
    rig = json.loads(out)
    assert rig["rig"] == "regulator-bench"
    kinds = {d["kind"] for d in rig["devices"]}
    assert "arduino-uno" in kinds and "pic-regulator" in kinds


def test_describe_with_seed_overrides_and_a_python_builder(capsys, echo_importable):
    code, out, err = run_main(capsys, *ECHO, "--seed", "9", "--set", "baud=115200", "--describe")
    assert code == 0, err
    rig = json.loads(out)
    assert rig["seed"] == 9 and rig["devices"][0]["baud"] == 115200


# --- errors: one line, non-zero -------------------------------------------------------------------
@pytest.mark.parametrize("argv, status, message", [
    (["no-such-rig", "--describe"], 1, "no-such-rig"),
    (["regulator-bench", "--set", "novalue", "--describe"], 2, "--set wants KEY=VALUE"),
    (["regulator-bench", "--set", "nosuch.field=1", "--describe"], 1, "nosuch"),
    (["regulator-bench", "--link", "/tmp/x"], 2, "--link needs --pty"),
    (["regulator-bench", "--speed", "0"], 2, "must be a positive number"),
    (["regulator-bench", "--speed", "inf"], 2, "must be a positive number"),
    (["regulator-bench", "--duration", "1e300"], 2, "at most 604800 s (a week)"),
    (["regulator-bench", "--duration", "nan"], 2, "must be a positive number"),
    (["regulator-bench", "--tcp", "70000"], 2, "out of range"),
    (["regulator-bench", "--builder", "nocolon", "--describe"], 2, "MODULE:FUNC"),
    (["regulator-bench", "--builder", "no_such_module:f", "--describe"], 1, "no_such_module"),
    (["echo", "--builder", "echo_rig:build_echo_rig", "--describe"], 0, None),
    (["echo", "--builder", "echo_rig:build_echo_rig", "--set", "baud=fast", "--describe"], 1,
     "baud must be an integer"),
    ([], 2, "required"),
])
def test_every_error_is_one_line_and_a_non_zero_exit(capsys, echo_importable, argv, status, message):
    code, out, err = run_main(capsys, *argv)
    assert code == status
    if message is None:
        return
    assert out == ""
    assert err.count("\n") == 1 and err.startswith("softloop-emu: error: ")
    assert message in err


def test_port_in_use_is_one_line(capsys, echo_importable):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        code, out, err = run_main(capsys, *ECHO, "--tcp", str(port), "--duration", "1")
    assert code == 1 and out == ""
    assert err == f"softloop-emu: error: cannot listen on 127.0.0.1:{port}: Address already in use\n"


# --- running --------------------------------------------------------------------------------------
def test_duration_ends_the_run_with_a_lateness_summary(capsys, echo_importable):
    code, out, err = run_main(capsys, *ECHO, "--tcp", "0", "--speed", "50", "--duration", "2")
    assert code == 0
    assert out.startswith("socket://127.0.0.1:") and out.count("\n") == 1
    assert "ran 2.000 s of virtual time at speed 50" in err and "late" in err


def test_pty_path_alone_on_the_first_line_then_the_tcp_urls():
    proc = spawn(*ECHO, "--pty", "--tcp", "0", "--rfc2217", "0", "--speed", "5")
    try:
        path = proc.stdout.readline().rstrip("\n")
        tcp = proc.stdout.readline().strip()
        rfc = proc.stdout.readline().strip()
        assert path.startswith("/dev/pts/") and os.path.exists(path)
        assert tcp.startswith("socket://127.0.0.1:") and rfc.startswith("rfc2217://127.0.0.1:")
        port = serial.Serial(path, 57600, timeout=10)
        try:
            assert port.read_until(b"\n") == b"echo ready\r\n"
        finally:
            port.close()
    finally:
        code, out, err = finish(proc)
    assert code == 0, err
    assert err.count("\n") == 1 and "of virtual time" in err


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signals_stop_cleanly_and_remove_the_link(tmp_path, sig):
    link = tmp_path / "ttyUNO"
    proc = spawn(*ECHO, "--pty", "--link", str(link))
    try:
        assert proc.stdout.readline().strip() == str(link)
        assert os.readlink(link).startswith("/dev/pts/")
    finally:
        code, out, err = finish(proc, sig)
    assert code == 0, err
    assert not os.path.lexists(link)


def test_trace_records_the_port_traffic_with_virtual_times(tmp_path):
    trace = tmp_path / "trace.jsonl"
    proc = spawn(*ECHO, "--tcp", "0", "--speed", "5", "--trace", str(trace))
    try:
        url = proc.stdout.readline().strip()
        port = serial.serial_for_url(url, 57600, timeout=10)
        try:
            assert port.read_until(b"\n") == b"echo ready\r\n"
            port.write(b"hi")
            assert port.read(2) == b"hi"
        finally:
            port.close()
    finally:
        code, out, err = finish(proc)
    assert code == 0, err
    records = [json.loads(line) for line in trace.read_text().splitlines()]
    assert all(r["kind"] == "serial" and r["port"] == "usb" for r in records)
    times = [r["t_ns"] for r in records]
    assert times == sorted(times)
    events = [i for i, r in enumerate(records) if "event" in r]
    assert [records[i]["event"] for i in events] == ["open", "close"]
    opened = records[events[0]]
    assert opened == {"t_ns": opened["t_ns"], "kind": "serial", "port": "usb", "event": "open",
                      "dtr": True}
    session = records[events[0]:events[1]]
    to_host = b"".join(bytes(r["data"]) for r in session if r.get("dir") == "to_host")
    to_device = b"".join(bytes(r["data"]) for r in session if r.get("dir") == "to_device")
    # (the board talks whether or not a host listens: the power-on banner is traced too)
    assert to_host.endswith(b"echo ready\r\nhi") and to_device == b"hi"
