"""`softloop beam …` mistakes: one line on stderr, exit 2 for usage and value errors (nothing sent,
the port is not even opened), 1 for port and device errors."""

import json

import pytest

from host.cli import main

NO_PORT = "/dev/softloop-no-such-port"


@pytest.fixture(autouse=True)
def no_env_port(monkeypatch):
    monkeypatch.delenv("SOFTLOOP_PORT", raising=False)


@pytest.fixture
def cal_file(tmp_path):
    from host.beam_calibration import fit_calibration
    cal = fit_calibration([-30, 0, 30, 45], [2.0, 2.5, 3.0, 3.3], [3.0, 2.5, 2.1, 1.7])
    path = tmp_path / "cal.json"
    cal.save(path)
    return str(path)


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("argv, code, text", [
    (["beam"], 2, "beam: the following arguments are required: ACTION"),
    (["beam", "pid", "--step", "30"], 2, "required: --calibration"),
    (["beam", "pid", "--calibration", "CAL"], 2, "one of the arguments --step --ramp is required"),
    (["beam", "pid", "--calibration", "CAL", "--step", "30", "--ramp", "20"], 2, "not allowed with argument"),
    (["beam", "pid", "--calibration", "CAL", "--step", "70"], 2,
     "commanded angle 70° is outside the beam's range of ±60°"),
    (["beam", "pid", "--calibration", "CAL", "--ramp", "-60.5"], 2, "outside the beam's range"),
    (["beam", "pid", "--calibration", "CAL", "--step", "30", "--max-pwm", "0"], 2,
     "argument --max-pwm: a PWM cap of 0 leaves both coils off"),
    (["beam", "pid", "--calibration", "CAL", "--step", "abc"], 2, "not a number: 'abc'"),
    (["beam", "pid", "--calibration", "CAL", "--step", "30", "--kp", "-1"], 2, "gains must be ≥ 0"),
    (["beam", "pid", "--calibration", "CAL", "--step", "30", "--max-pwm", "300"], 2, "PWM must be 0..255"),
    (["beam", "pid", "--calibration", "CAL", "--step", "30", "--ramp-time", "5"], 2, "--ramp-time goes with --ramp"),
    (["beam", "pid", "--calibration", "CAL", "--ramp", "30", "--ramp-time", "50", "--duration", "20"], 2,
     "longer than the run"),
    (["beam", "pid", "--calibration", "/no/such/cal.json", "--step", "30"], 2, "cannot read calibration"),
    (["beam", "pid", "--calibration", "CAL", "--step", "30", "--csv", "-", "--json"], 2, "both want stdout"),
    (["beam", "pid", "--calibration", "CAL", "--step", "30", "--plot", "/no/such/dir/p.png"], 2,
     "cannot write /no/such/dir/p.png: no such directory"),
    (["beam", "open-loop", "--coil", "c"], 2, "invalid choice: 'c'"),
    (["beam", "open-loop", "--pwm", "30"], 2, "required: --coil"),
    (["beam", "open-loop", "--coil", "a", "--pwm", "256"], 2, "PWM must be 0..255"),
    (["beam", "open-loop", "--coil", "a", "--pwm", "100", "--max-pwm", "50"], 2, "above the cap of 50"),
    (["beam", "open-loop", "--coil", "a", "--duration", "0"], 2, "must be positive"),
    (["beam", "open-loop", "--coil", "a", "--ramp", "--band", "2"], 2, "--band goes with a step"),
    (["beam", "calibrate", "--repetitions", "0"], 2, "at least 1"),
    (["beam", "calibrate", "--out", "/no/such/dir/c.json"], 2, "cannot write /no/such/dir/c.json"),
    (["beam", "calibrate", "--out", "/dev/null"], 2, "cannot write /dev/null: not a regular file"),
    (["beam", "tune", "--calibration", "CAL", "--jobs", "2"], 2, "one real bench: gain sets run one after the other"),
    (["beam", "tune", "--calibration", "CAL", "--seed", "3"], 2, "a seed applies to softloop:// rigs only"),
    (["beam", "tune", "--calibration", "CAL", "--signals", "a,z"], 2, "unknown reference signal 'z'"),
    (["beam", "tune", "--calibration", "CAL", "--kp", "10,x"], 2, "not a number: 'x'"),
    (["beam", "tune", "--calibration", "CAL", "--kp", "10,10"], 2, "listed twice"),
    # port errors: exit 1
    (["beam", "calibrate"], 1, f"cannot open {NO_PORT}: no such port"),
    (["beam", "pid", "--calibration", "CAL", "--step", "30"], 1, "no such port"),
    (["beam", "open-loop", "--coil", "b"], 1, "no such port"),
    (["beam", "tune", "--calibration", "CAL"], 1, "no such port"),
])
def test_errors(capsys, cal_file, argv, code, text):
    argv = [a.replace("CAL", cal_file) if a == "CAL" else a for a in argv]
    got, out, err = run(capsys, "--port", NO_PORT, *argv)
    lines = err.splitlines()
    assert got == code, err
    assert out == ""
    assert len(lines) == 1 and lines[0].startswith("softloop: error: ") and "Traceback" not in err, err
    assert text in lines[0]


def test_bad_calibration_file_is_one_line(capsys, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "softloop-beam-calibration", "version": 1}))
    code, out, err = run(capsys, "--port", NO_PORT, "beam", "pid", "--calibration", str(bad), "--step", "10")
    assert code == 2 and err.count("\n") == 1 and "not a usable beam calibration" in err


def test_help_lists_the_beam_commands(capsys):
    code, out, _ = run(capsys, "beam", "--help")
    assert code == 0
    for action in ("calibrate", "open-loop", "pid", "tune"):
        assert action in out
