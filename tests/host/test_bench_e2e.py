"""End to end: the `softloop` CLI against the regulator bench, through a real pyserial port.

The port is `SOFTLOOP_PORT` when set (a real Uno with regulators at 38 and 39), else the emulated
`softloop://regulator-bench`; the disturbance test uses `SOFTLOOP_DISTURBANCE_PORT`, else
`softloop://regulator-disturbance` (two regulators on one actuator). Nothing here knows it may be
talking to an emulator: the assertions are the paper's (seed appendix D, Table D.2, Figs. D.6/D.7).

Run times are virtual with softloop:// (the emulator advances time while the host reads).
"""

import csv
import importlib.util
import io
import json
import math
import os

import pytest

from host.cli import main
from host.firmata import Firmata
from host.protocols import PAPER_TABLE_D2, SENSOR_ACCURACY_KPA
from host.regulator import Reg, Regulator

BENCH = os.environ.get("SOFTLOOP_PORT", "softloop://regulator-bench")
DISTURBANCE = os.environ.get("SOFTLOOP_DISTURBANCE_PORT",
                             None if "SOFTLOOP_PORT" in os.environ else "softloop://regulator-disturbance")


def _emulator_present() -> bool:
    try:
        return importlib.util.find_spec("bus.urlhandler.protocol_softloop") is not None
    except ModuleNotFoundError:
        return False


needs_bench = pytest.mark.skipif(BENCH.startswith("softloop://") and not _emulator_present(),
                                 reason="softloop:// handler (bus.urlhandler) not available")


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def run_json(capsys, *argv):
    code, out, err = run(capsys, "--json", *argv)
    assert code == 0, err
    return json.loads(out)


# ---- quick checks

@needs_bench
def test_info(capsys):
    doc = run_json(capsys, "--port", BENCH, "info")
    assert doc["firmware"]["name"] == "StandardFirmata.ino"
    assert doc["protocol_version"] == "2.5"


@needs_bench
def test_info_pins_of_an_uno(capsys):
    pins = run_json(capsys, "--port", BENCH, "info", "--pins")["pins"]
    assert len(pins) == 20
    assert [p["analog_channel"] for p in pins[14:]] == [0, 1, 2, 3, 4, 5]
    assert all(p["analog_channel"] is None for p in pins[:14])
    assert "I2C" in pins[18]["modes"] and "I2C" in pins[19]["modes"]
    assert {n for n, p in enumerate(pins) if "PWM" in p["modes"]} == {3, 5, 6, 9, 10, 11}


@needs_bench
def test_pin_state_query():
    with Firmata.open(BENCH) as board:
        board.set_pin_mode(13, "OUTPUT")
        board.digital_write(13, 1)
        state = board.query_pin_state(13)
        assert (state.pin, state.mode, state.state) == (13, 1, 1)


@needs_bench
def test_scan_finds_the_two_regulators(capsys):
    doc = run_json(capsys, "--port", BENCH, "scan")
    assert doc["addresses"] == [38, 39]


@needs_bench
def test_read_at_rest_is_atmospheric(capsys):
    doc = run_json(capsys, "--port", BENCH, "regulator", "read", "0x26")
    assert doc["address"] == 38
    assert abs(doc["kpa"]) <= SENSOR_ACCURACY_KPA          # vented actuator, within the sensor's accuracy
    assert doc["adresh"] == doc["counts10"] >> 2


@needs_bench
def test_no_device_at_address(capsys):
    code, out, err = run(capsys, "--port", BENCH, "regulator", "read", "50")
    assert code == 1 and out == ""
    assert err == "softloop: error: no device ACKs at I2C address 50 (0x32)\n"
    code, _, err = run(capsys, "--port", BENCH, "regulator", "set", "51", "34")
    assert code == 1 and "no device ACKs at I2C address 51" in err


@needs_bench
def test_out_of_range_setpoint_is_refused(capsys):
    code, out, err = run(capsys, "--port", BENCH, "regulator", "set", "38", "300")
    assert code == 2 and out == "" and err.count("\n") == 1 and "outside" in err
    # and at the driver level nothing reaches the board: the set point register keeps its value
    with Firmata.open(BENCH) as board:
        reg = Regulator(board, 38)
        counts = reg.set_setpoint(100)
        with pytest.raises(ValueError, match="range"):
            reg.set_setpoint(300)
        assert reg.read_registers(Reg.SETPOINT_HIGH, 1)[0] == counts


@needs_bench
@pytest.mark.skipif(not BENCH.startswith("softloop://"), reason="emulator rigs only")
def test_unknown_rig(capsys):
    code, out, err = run(capsys, "--port", "softloop://no-such-rig", "info")
    assert code == 1 and out == ""
    assert err.count("\n") == 1 and err.startswith("softloop: error: cannot open softloop://no-such-rig")
    assert "Traceback" not in err


@needs_bench
def test_log_csv_follows_the_board_cadence(capsys):
    code, out, err = run(capsys, "--port", BENCH, "log", "38", "39", "--duration", "0.5",
                         "--interval-ms", "10", "--csv", "-")
    assert code == 0, err
    rows = list(csv.DictReader(io.StringIO(out)))
    assert list(rows[0]) == ["time_s", "address", "counts10", "kPa"]
    assert {r["address"] for r in rows} == {"38", "39"}
    times = sorted({float(r["time_s"]) for r in rows})
    assert times[0] == 0.0 and times[-1] == pytest.approx(0.5)
    assert all(b - a == pytest.approx(0.01) for a, b in zip(times, times[1:]))


@needs_bench
@pytest.mark.skipif(not BENCH.startswith("softloop://"), reason="determinism of the emulator")
def test_same_seed_same_readings(capsys):
    port = BENCH + ("&" if "?" in BENCH else "?") + "seed=7"
    runs = []
    for _ in range(2):
        code, out, err = run(capsys, "--port", port, "log", "38", "--duration", "0.3", "--csv", "-")
        assert code == 0, err
        runs.append(out)
    assert runs[0] == runs[1]


@needs_bench
def test_set_mode_state_band(capsys):
    for argv in (["regulator", "mode", "38", "manual"], ["regulator", "state", "38", "release"],
                 ["regulator", "band", "38", "2"], ["regulator", "set", "38", "5", "--unit", "psi"]):
        code, out, err = run(capsys, "--port", BENCH, *argv)
        assert code == 0, err
        assert out.startswith("38 (0x26): ")


# ---- the paper's protocols

@needs_bench
@pytest.mark.slow
def test_table_d2(capsys):
    doc = run_json(capsys, "--port", BENCH, "regulator", "step-test", "38", "--duration", "5",
                   "--trials", "2")
    assert [row["setpoint_kpa"] for row in doc["setpoints"]] == list(PAPER_TABLE_D2)
    failures = []
    for row in doc["setpoints"]:
        sp = row["setpoint_kpa"]
        (_, _), (ov, ov_sd), (_, _) = PAPER_TABLE_D2[sp]
        for k, trial in enumerate(row["trials"]):
            ts, over, sse = trial["settling_time_s"], trial["overshoot_pct"], trial["steady_state_error"]
            if ts is None or not ts < 0.4:
                failures.append(f"{sp} kPa trial {k}: settling time {ts} s (want < 0.4 s)")
            if over is None or not ov - ov_sd - 5 <= over <= ov + ov_sd + 5:
                failures.append(f"{sp} kPa trial {k}: overshoot {over} % (paper {ov} +- {ov_sd}, +-5 points)")
            if sse is None or not -3.0 <= sse <= 1.0:
                failures.append(f"{sp} kPa trial {k}: steady-state error {sse} kPa (want -3 .. +1)")
    assert not failures, "\n".join(failures)


@needs_bench
def test_step_test_csv_has_a_row_per_trial_as_the_json_has(capsys, tmp_path):
    path = tmp_path / "d2.csv"
    doc = run_json(capsys, "--port", BENCH, "regulator", "step-test", "38", "--setpoints", "34,103",
                   "--duration", "2", "--trials", "2", "--csv", str(path))
    rows = list(csv.DictReader(path.open()))
    assert [(r["setpoint_kpa"], r["trial"]) for r in rows] == [("34", "1"), ("34", "2"), ("103", "1"), ("103", "2")]
    trials = [(sp, t) for sp in doc["setpoints"] for t in sp["trials"]]
    for r, (sp, t) in zip(rows, trials):
        assert int(r["setpoint_counts"]) == sp["setpoint_counts"]
        assert float(r["settling_time_s"]) == pytest.approx(t["settling_time_s"], abs=5e-4)
        assert float(r["overshoot_pct"]) == pytest.approx(t["overshoot_pct"], abs=5e-3)
        assert float(r["steady_state_error_kpa"]) == pytest.approx(t["steady_state_error"], abs=5e-4)


@needs_bench
@pytest.mark.slow
def test_fig_d6_profile(capsys, tmp_path):
    trace = tmp_path / "profile.csv"
    doc = run_json(capsys, "--port", BENCH, "regulator", "profile", "38", "--csv", str(trace))
    levels = [h["setpoint_kpa"] for h in doc["holds"]]
    assert levels == [0, 34, 69, 103, 138, 172, 138, 103, 69, 34, 0]
    for h in doc["holds"]:
        assert h["settling_time_s"] is not None and h["settling_time_s"] < 5.0, h
        assert h["max_abs_error_kpa"] <= SENSOR_ACCURACY_KPA, h
    assert doc["ramp_error_kpa"]["rms"] <= SENSOR_ACCURACY_KPA
    rows = list(csv.DictReader(trace.open()))
    assert rows[0].keys() == {"time_s", "phase", "setpoint_kpa", "counts10", "kPa"}
    ramp = [r for r in rows if r["phase"] == "ramp"]
    assert float(ramp[-1]["time_s"]) - float(ramp[0]["time_s"]) == pytest.approx(45.0, abs=0.05)
    assert max(float(r["setpoint_kpa"]) for r in ramp) == pytest.approx(172.0, abs=0.5)


@pytest.mark.skipif(DISTURBANCE is None, reason="no disturbance rig (set SOFTLOOP_DISTURBANCE_PORT)")
@needs_bench
@pytest.mark.slow
def test_fig_d7_disturbance(capsys):
    found = run_json(capsys, "--port", DISTURBANCE, "scan")["addresses"]
    assert len(found) == 2
    servo, manual = found
    doc = run_json(capsys, "--port", DISTURBANCE, "regulator", "disturbance", str(servo), str(manual))
    sp = doc["setpoint_kpa"]
    band = 0.05 * sp
    # before the disturbance the servo holds its set point
    assert abs(doc["baseline_error_kpa"]) <= band
    # inflating from the supply through the other regulator: the servo cannot fully compensate,
    # the pressure plateaus above the set point (the paper: on the order of +10 kPa)
    assert 2.0 < doc["inflate_plateau_kpa"] < 40.0
    # and recovers once the disturbance stops
    assert doc["inflate_recovery_s"] is not None and doc["inflate_recovery_s"] < 2.0
    # venting through the other regulator: a dip, then back to the set point
    assert doc["release_dip_kpa"] < 0
    assert doc["release_recovery_s"] is not None and not math.isnan(doc["release_recovery_s"])
    assert abs(doc["final_error_kpa"]) <= band


@needs_bench
@pytest.mark.slow
def test_demo_prints_the_table_beside_the_paper(capsys):
    argv = ["demo", "--duration", "2", "--setpoints", "103"]
    if not BENCH.startswith("softloop://"):
        argv += ["--port", BENCH]
    code, out, err = run(capsys, *argv)
    assert code == 0, err
    assert out.startswith("Table D.2 step test: regulator 38 (0x26)")
    assert "0.27 ± 0.12" in out or "0.27 +/- 0.12" in out       # the paper's column
    row = next(line.split() for line in out.splitlines() if line.split()[:1] == ["103"])
    assert 0.0 < float(row[2]) < 0.4                             # the measured settling time


@needs_bench
def test_close_waits_until_the_board_has_carried_out_the_writes():
    from host.transport import open_port
    port = open_port(BENCH)
    board = Firmata(port, name=BENCH)
    board.connect()
    Regulator(board, 38).set_setpoint(100)
    board.close()
    if BENCH.startswith("softloop://"):
        # the same emulated rig, reopened: the regulator kept what was written before the close
        port.open()
        again = Firmata(port, name=BENCH)
        again.connect()
        assert Regulator(again, 38).read_registers(Reg.SETPOINT_HIGH, 1)[0] == \
            Regulator(again, 38).setpoint_counts_for(100)
        again.close()
