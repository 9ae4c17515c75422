"""End to end: the ADS1115 driver and the `softloop beam` commands against an SMA beam bench.

The port is `SOFTLOOP_BEAM_PORT` when set (a real Uno with the chapter-4 wiring; calibration then
asks an operator, so such a run is interactive), else the emulated `softloop://sma-prismatic`, in
fast virtual time. The assertions are the thesis's (seed chapter 4) and the host's contract:
calibration intervals below 11°, ±30° steps that settle, one-line errors and the coils switched
off when the ADS1115 is missing.

These tests skip only while the emulated rig does not exist yet (the check tries to open it).
"""

import csv
import functools
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

from host.ads1115 import ADS1115, Mux
from host.beam import BeamSensor
from host.beam_calibration import load_calibration
from host.cli import main
from host.errors import PortError
from host.firmata import Firmata

PORT = os.environ.get("SOFTLOOP_BEAM_PORT", "softloop://sma-prismatic")
EMULATED = PORT.startswith("softloop://")


@functools.lru_cache(maxsize=None)
def _rig_missing() -> str | None:
    """Why the bench cannot be used, or None."""
    try:
        Firmata.open(PORT).close()
    except PortError as exc:
        return str(exc)
    return None


needs_rig = pytest.mark.skipif(EMULATED and _rig_missing() is not None,
                               reason=f"{PORT} does not exist yet: {_rig_missing()}")
emulated_only = pytest.mark.skipif(not EMULATED, reason="rig overrides and instruments need softloop://")

pytestmark = needs_rig


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def run_json(capsys, *argv):
    code, out, err = run(capsys, "--json", *argv)
    assert code == 0, err
    return json.loads(out)


@pytest.fixture(scope="module")
def calibration_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("beam") / "prismatic.json"
    assert main(["--port", PORT, "beam", "calibrate", "--out", str(path), "--seed", "3"]) == 0
    return str(path)


# ---- the driver on the bench


def test_ads1115_single_shot_and_stream():
    with Firmata.open(PORT) as board:
        adc = ADS1115(board)
        cfg = adc.ensure_present()                                  # answers at 0x48
        if EMULATED:
            assert cfg.word == 0x8583                               # a fresh bench: power-on config
        v1 = adc.read_single(Mux.AIN0, 4.096, 128)
        v2 = adc.read_single(Mux.AIN1, 4.096, 128)
        for v in (v1, v2):                                          # 2.5 V reference + the gauge's share
            assert 2.5 < v < 4.096
        sensor = BeamSensor(board)
        with sensor.stream() as s:
            frames = s.frames_for(2.0)
        assert len(frames) == 20                                    # 10 Hz
        assert [f.t_s for f in frames] == pytest.approx([0.05 + 0.1 * k for k in range(20)])
        assert frames[-1].volts == pytest.approx((v1, v2), abs=0.02)


# ---- calibration


def test_calibrate(capsys, calibration_file):
    cal = load_calibration(calibration_file)
    assert cal.n == 27
    assert sorted(p.angle_deg for p in cal.points) == sorted([a for a in range(-60, 61, 15)] * 3)
    assert cal.interval95_deg < 11.0                                # the thesis: 5.13 … 10.6°
    angles = [p.angle_deg for p in cal.points]
    r1 = np.corrcoef(angles, [p.v1 for p in cal.points])[0, 1]
    r2 = np.corrcoef(angles, [p.v2 for p in cal.points])[0, 1]
    assert r1 * r2 < 0                                              # one gauge on each side of the joint
    for p in cal.points:
        assert abs(cal.angle_deg(p.v1, p.v2) - p.angle_deg) <= cal.interval95_deg
        if EMULATED:
            assert abs(p.scale_deg - p.angle_deg) <= 2.0             # the scale agrees with the jig
    saved = json.loads(Path(calibration_file).read_text())        # three repeats: the residual split
    assert set(saved["mean_residual_by_angle_deg"]) == {f"{a}" for a in range(-60, 61, 15)}
    assert saved["linearity_deg"] > 0 and saved["repeatability_deg"] > 0
    doc = run_json(capsys, "--port", PORT, "beam", "calibrate", "--repetitions", "1", "--seed", "5")
    assert doc["n"] == 9 and doc["interval95_deg"] < 11.0 and doc["file"] is None
    assert "linearity_deg" not in doc                               # one reading per angle: no split
    code, out, err = run(capsys, "--port", PORT, "beam", "calibrate", "--repetitions", "1")
    assert code == 0 and "95 % prediction interval" in out and "theta =" in out
    assert "single inputs, V1 = AIN0, V2 = AIN1" in out and "linearity" not in out
    code, out, err = run(capsys, "--port", PORT, "beam", "calibrate", "--repetitions", "2", "--seed", "1")
    assert code == 0 and re.search(r"by angle: linearity \d\.\d\d° rms .* repeatability \d\.\d\d° rms", out)


def png_pixels(path) -> np.ndarray:
    """The RGB pixels of a PNG as host/beam_plot.py writes it (8-bit RGB, filter 0 on every row)."""
    import struct
    import zlib
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    chunks, k = {}, 8
    while k < len(data):
        n, kind = struct.unpack(">I4s", data[k:k + 8])
        chunks[kind] = chunks.get(kind, b"") + data[k + 8:k + 8 + n]
        k += 12 + n
    w, h = struct.unpack(">II", chunks[b"IHDR"][:8])
    rows = np.frombuffer(zlib.decompress(chunks[b"IDAT"]), np.uint8).reshape(h, 1 + 3 * w)
    assert (rows[:, 0] == 0).all()
    return rows[:, 1:].reshape(h, w, 3)


def test_calibrate_writes_its_points_as_csv_and_fig_4_7_as_png(capsys, tmp_path):
    csv_path, png, out_path = tmp_path / "points.csv", tmp_path / "cal.png", tmp_path / "cal.json"
    code, out, err = run(capsys, "--port", PORT, "beam", "calibrate", "--repetitions", "1", "--seed", "2",
                         "--out", str(out_path), "--csv", str(csv_path), "--plot", str(png))
    assert code == 0, err
    cal = load_calibration(out_path)
    rows = list(csv.reader(csv_path.open()))
    assert rows[0] == ["order", "angle_deg", "v1", "v2", "scale_deg", "fit_deg", "residual_deg"]
    assert len(rows) == 1 + 9
    for r, p in zip(rows[1:], cal.points):
        assert int(r[0]) == p.order and float(r[1]) == p.angle_deg
        assert float(r[2]) == pytest.approx(p.v1, abs=1e-6) and float(r[3]) == pytest.approx(p.v2, abs=1e-6)
        assert float(r[6]) == pytest.approx(cal.angle_deg(p.v1, p.v2) - p.angle_deg, abs=1e-3)
    px = png_pixels(png)
    assert px.shape == (640, 720, 3)
    blue = np.all(px == (31, 119, 180), axis=2)
    assert blue.sum() > 9 * 30                                      # nine points of radius 4 ...
    ys, xs = np.nonzero(blue[70:-60, 90:-30])                       # (below the legend)
    assert np.corrcoef(xs, -ys)[0, 1] > 0.99                        # ... along the 1:1 line
    code, out, err = run(capsys, "--port", PORT, "beam", "calibrate", "--repetitions", "1", "--csv", "-")
    assert code == 0 and out.splitlines()[0] == "order,angle_deg,v1,v2,scale_deg,fit_deg,residual_deg"
    assert len(out.splitlines()) == 10                              # only the CSV on stdout


def test_differential_inputs_from_calibrate_to_pid(capsys, tmp_path):
    path = tmp_path / "diff.json"
    doc = run_json(capsys, "--port", PORT, "beam", "calibrate", "--repetitions", "1", "--inputs", "differential",
                   "--out", str(path))
    assert doc["inputs"] == "differential" and doc["channels"] == {"v1": "AIN0_AIN3", "v2": "AIN1_AIN3"}
    assert doc["interval95_deg"] < 11.0
    doc = run_json(capsys, "--port", PORT, "beam", "pid", "--calibration", str(path), "--step", "30",
                   "--duration", "12", "--band", "3")
    step = doc["step"]
    assert step["settling_time_s"] is not None and abs(step["steady_state_error_deg"]) < 1.5, step
    code, out, err = run(capsys, "--port", PORT, "beam", "calibrate", "--inputs", "quadrature")
    assert code == 2 and "invalid choice: 'quadrature'" in err
    assert "note:" not in run(capsys, "--port", PORT, "beam", "pid", "--calibration", str(path), "--step", "10",
                              "--duration", "1")[2]


def test_the_calibration_names_its_beam_and_pid_takes_its_gains(capsys, tmp_path):
    path = tmp_path / "nh.json"
    assert run(capsys, "--port", PORT, "beam", "calibrate", "--repetitions", "1", "--beam", "nonhomogeneous",
               "--out", str(path))[0] == 0
    doc = run_json(capsys, "--port", PORT, "beam", "pid", "--calibration", str(path), "--step", "10",
                   "--duration", "1")
    assert doc["beam"] == "nonhomogeneous" and doc["gains"] == {"kp": 20.0, "ki": 0.1, "kd": 0.8}   # sect. 4.8
    doc = run_json(capsys, "--port", PORT, "beam", "pid", "--calibration", str(path), "--step", "10",
                   "--duration", "1", "--beam", "nonprismatic", "--kd", "0.3")
    assert doc["beam"] == "nonprismatic" and doc["gains"] == {"kp": 15.0, "ki": 0.4, "kd": 0.3}


@pytest.mark.skipif(not EMULATED, reason="needs two benches")
def test_a_calibration_from_another_bench_is_noted(capsys, calibration_file):
    code, out, err = run(capsys, "--port", "softloop://sma-nonhomogeneous", "beam", "pid", "--calibration",
                         calibration_file, "--step", "10", "--duration", "1")
    assert code == 0
    assert err.strip().splitlines() == [f"softloop: note: the calibration was made on {PORT}; this run is on "
                                        "softloop://sma-nonhomogeneous"]


# ---- closed loop


@pytest.mark.parametrize("target", [30, -30])
def test_pid_step_settles(capsys, calibration_file, tmp_path, target):
    """The thesis's closed-loop steps settled in 4.5-7.5 s; it does not say within which band.
    Under the optimal gains the beam hunts about ±1° around the target (the SMA's activation
    threshold and the pads' stick-slip make a small limit cycle), so the default band, ±5 % of the
    step (±1.5°), is not met for good: this test asks for ±10 % (±3°) and bounds the hunting."""
    csv_path, png = tmp_path / "trace.csv", tmp_path / "trace.png"
    doc = run_json(capsys, "--port", PORT, "beam", "pid", "--calibration", calibration_file,
                   "--step", str(target), "--duration", "20", "--band", "3", "--csv", str(csv_path),
                   "--plot", str(png))
    assert doc["gains"] == {"kp": 20.0, "ki": 0.4, "kd": 0.1}       # the thesis's prismatic optimum
    assert doc["settling_band_deg"] == 3
    step = doc["step"]
    assert step["settling_time_s"] is not None and step["settling_time_s"] < 10.0, step
    assert abs(step["steady_state_error_deg"]) < 1.5
    if target > 0:
        assert doc["mean_pwm_a"] > 0 and doc["mean_pwm_b"] < doc["mean_pwm_a"]
    else:
        assert doc["mean_pwm_b"] > 0 and doc["mean_pwm_a"] < doc["mean_pwm_b"]
    rows = list(csv.reader(csv_path.open()))
    assert rows[0] == ["time_s", "phase", "reference_deg", "angle_deg", "v1", "v2", "u", "pwm_a", "pwm_b"]
    assert len(rows) == 1 + 201
    late = [float(r[3]) for r in rows[1:] if float(r[0]) >= 10]
    assert max(abs(a - target) for a in late) < 3.0                # the hunting stays inside ±3°
    assert all(r[7] == "0" or r[8] == "0" for r in rows[1:])       # one coil at a time
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_pid_ramp_and_table(capsys, calibration_file):
    code, out, err = run(capsys, "--port", PORT, "beam", "pid", "--calibration", calibration_file,
                         "--ramp", "30", "--ramp-time", "10", "--duration", "16", "--max-pwm", "200")
    assert code == 0, err
    assert "tracking error, RMS" in out and "PWM cap 200" in out


@emulated_only
def test_pid_when_the_ads1115_is_elsewhere(capsys, calibration_file):
    """The ADS1115 strapped to 0x49: nothing ACKs at 0x48; the coils are switched off, one line, exit 1."""
    port = PORT + "?ads1115.address=73"
    code, out, err = run(capsys, "--port", port, "beam", "pid", "--calibration", calibration_file,
                         "--step", "30", "--duration", "5")
    assert code == 1 and out == ""
    assert err == (f"softloop: note: the calibration was made on {PORT}; this run is on {port}\n"    # another bench
                   "softloop: error: no ADS1115 ACKs at I2C address 72 (0x48): both SMA drivers set to 0, "
                   "control stopped\n")
    code, out, err = run(capsys, "--port", port, "beam", "calibrate")
    assert code == 1 and err == "softloop: error: no ADS1115 ACKs at I2C address 72 (0x48)\n"
    code, out, err = run(capsys, "--port", port, "beam", "open-loop", "--coil", "a", "--duration", "2")
    assert code == 1 and err.count("\n") == 1 and "both SMA drivers set to 0" in err


@emulated_only
def test_a_run_that_loses_its_converter_keeps_its_csv_rows(capsys, calibration_file, tmp_path):
    """The rig's `adc.disconnect_s`: the ADS1115's wires come off 12 s into the rig's life. The PID
    stops both coils, says so in one line with exit 1, and the CSV holds every frame until then."""
    trace = tmp_path / "trace.csv"
    code, out, err = run(capsys, "--port", f"{PORT}?adc.disconnect_s=12", "beam", "pid", "--calibration",
                         calibration_file, "--step", "30", "--duration", "30", "--csv", str(trace))
    note, error = err.splitlines()           # (the URL differs from the calibration's: a note first)
    assert note.startswith("softloop: note: the calibration was made on ") and "disconnect_s=12" in note
    assert code == 1 and "both SMA drivers set to 0, control stopped" in error, err
    rows = list(csv.reader(trace.open()))
    assert rows[0][0] == "time_s" and len(rows) > 50
    t = [float(r[0]) for r in rows[1:]]
    assert t == sorted(t) and t[-1] < 12.0 and all(r[8] in ("0", "") or r[7] == "0" for r in rows[1:])


def test_out_of_range_angle_is_refused(capsys, calibration_file):
    code, out, err = run(capsys, "--port", PORT, "beam", "pid", "--calibration", calibration_file, "--step", "65")
    assert code == 2 and out == "" and err.count("\n") == 1 and "outside the beam's range of ±60°" in err


# ---- open loop


def test_open_loop_step_each_coil(capsys, calibration_file):
    a = run_json(capsys, "--port", PORT, "beam", "open-loop", "--coil", "a", "--pwm", "30", "--duration", "30",
                 "--calibration", calibration_file)
    b = run_json(capsys, "--port", PORT, "beam", "open-loop", "--coil", "b", "--pwm", "30", "--duration", "30",
                 "--calibration", calibration_file)
    assert a["final_angle_deg"] > 5 and b["final_angle_deg"] < -5    # coil A → +θ, coil B → −θ
    assert a["mean_pwm_a"] == 30 and a["mean_pwm_b"] == 0


def test_open_loop_ramp_reports_where_the_beam_began_to_move(capsys, calibration_file):
    """4.9: the ramps track worse than the steps because of the coil's activation threshold; the
    ramp's report says when, and at which PWM, the beam began to move (the report of a step, a
    final angle and a settling time, means nothing for a ramp). The threshold is the coil's: two
    ramps of different lengths start moving the beam at the same PWM, about 25 (0.5 A; plants/beam.py:
    a 90 s ramp to 0.605 A shows nothing until 0.51 A)."""
    onset = {}
    for seconds in (60, 120):
        doc = run_json(capsys, "--port", PORT, "beam", "open-loop", "--coil", "a", "--pwm", "30", "--ramp",
                       "--duration", str(seconds), "--calibration", calibration_file)
        assert doc["kind"] == "ramp" and "settling_time_s" not in doc
        assert doc["end_angle_deg"] > 5.0 and doc["peak_angle_deg"] >= doc["end_angle_deg"] - 0.5
        assert 0.6 * seconds < doc["onset_s"] < seconds                # nothing moves for most of the ramp
        onset[seconds] = doc["onset_pwm"]
    assert all(22 <= v <= 28 for v in onset.values()) and abs(onset[60] - onset[120]) <= 2, onset
    code, out, err = run(capsys, "--port", PORT, "beam", "open-loop", "--coil", "a", "--pwm", "30", "--ramp",
                         "--duration", "60", "--calibration", calibration_file)
    assert code == 0 and "began to move at (s)" in out and "settling" not in out


def test_a_ramp_too_short_to_hold_prints_no_settling(capsys, calibration_file):
    code, out, err = run(capsys, "--port", PORT, "beam", "pid", "--calibration", calibration_file, "--ramp", "30",
                         "--duration", "0.05")
    assert code == 0 and "tracking error" in out and "settling" not in out


def test_open_loop_ramp_csv_to_stdout(capsys):
    code, out, err = run(capsys, "--port", PORT, "beam", "open-loop", "--coil", "a", "--pwm", "30", "--ramp",
                         "--duration", "5", "--csv", "-")
    assert code == 0, err
    rows = list(csv.reader(out.splitlines()))
    assert rows[0][0] == "time_s" and rows[1][7] == "0" and rows[-1][7] == "30"
    assert all(r[3] == "" for r in rows[1:])                        # no calibration: no angle


# ---- gain search


@emulated_only
def test_tune_two_gain_sets_in_parallel(capsys, calibration_file, tmp_path):
    png, grid_csv = tmp_path / "tune.png", tmp_path / "grid.csv"
    doc = run_json(capsys, "--port", PORT, "beam", "tune", "--calibration", calibration_file, "--jobs", "2",
                   "--kp", "15,20", "--ki", "0.4", "--kd", "0.1", "--signals", "a", "--off", "2",
                   "--seed", "11", "--plot", str(png), "--csv", str(grid_csv))
    rows = list(csv.reader(grid_csv.open()))
    assert rows[0] == ["index", "kp", "ki", "kd", "error_a", "total_error", "fitted_error"]
    assert sorted((r[1], float(r[5])) for r in rows[1:]) == sorted(
        (f"{g['kp']:g}", pytest.approx(g["total_error"], abs=1e-3)) for g in doc["grid"])
    assert [(g["kp"], g["ki"], g["kd"]) for g in doc["grid"]] == [(15, 0.4, 0.1), (20, 0.4, 0.1)]
    assert [g["port"] for g in doc["grid"]] == [f"{PORT}?seed=11"] * 2   # one bench, fresh each time
    assert all(g["total_error"] > 0 for g in doc["grid"])
    assert doc["best"]["total_error"] == min(g["total_error"] for g in doc["grid"])
    assert doc["eq42"] is None and "at least three values" in doc["eq42_note"]
    assert png.read_bytes()[:4] == b"\x89PNG"
    # the same gain set gives the same error whether it ran in a worker or here (same seed)
    one = run_json(capsys, "--port", PORT, "beam", "tune", "--calibration", calibration_file,
                   "--kp", "20", "--ki", "0.4", "--kd", "0.1", "--signals", "a", "--off", "2", "--seed", "11")
    assert one["grid"][0]["total_error"] == doc["grid"][1]["total_error"]
