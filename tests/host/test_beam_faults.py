"""Issue 4's faults on a running beam, from real mechanisms on the emulated bench: the ADS1115's
wire comes loose mid-run (its address NACKs from then on), and a coil that overheats when the
host does not cap the current (seen in the rig's trace), which the host's PWM cap prevents."""

import pytest

from bus.clock import S
from host.beam import SAFE_MAX_PWM
from host.beam_calibration import calibrate
from host.beam_control import PAPER_GAINS, ControlStopped, run_closed_loop
from host.beam_references import step
from host.firmata import Firmata


@pytest.fixture
def bench():
    board = Firmata.open("softloop://sma-prismatic", timeout_s=10)
    yield board, calibrate(board)
    board.close()


def test_converter_lost_mid_run_stops_both_coils_and_says_so(bench):
    board, cal = bench
    rig = board.port.rig
    adc = rig.adcs["adc"]
    rig.sim.call_at(rig.sim.now + 6 * S, rig.bus.detach, adc)      # the ADS1115's wires come off
    rows = []
    with pytest.raises(ControlStopped) as e:
        run_closed_loop(board, cal, step(30.0, 20.0), PAPER_GAINS["prismatic"], on_row=rows.append)
    # the rows recorded until then reached the caller as they came (the CLI's --csv keeps them)
    assert 55 <= len(rows) <= 61 and rows[0][:3] == ("0.000", "step +30°", "30.000") and float(rows[-1][0]) < 6.1
    text = str(e.value)
    assert "\n" not in text and "0x48" in text and "set to 0" in text
    pins = rig.uno.pins
    assert pins.state(5).duty is None and pins.state(5).level == 0      # both coils off on the board
    assert pins.state(6).duty is None and pins.state(6).level == 0


def test_an_open_gauge_mid_run_stops_both_coils_and_says_so(bench):
    """A gauge's lead comes off its pin: the conditioning output goes to its rail and the ADS1115
    reads its full scale. Eq. 4.1 on that code would give an angle the beam is not at (the loop
    would drive one coil at its cap for good), so the controller refuses it."""
    board, cal = bench
    rig = board.port.rig
    link = rig.beam_links["prismatic"]
    rig.sim.call_at(rig.sim.now + 6 * S, link.conditioners[1].open_circuit)
    with pytest.raises(ControlStopped) as e:
        run_closed_loop(board, cal, step(30.0, 20.0), PAPER_GAINS["prismatic"])
    text = str(e.value)
    assert "\n" not in text
    assert text.startswith("ADS1115 AIN1 reads its full scale (+32767, ±4.096 V): is a gauge wire open")
    assert text.endswith("both SMA drivers set to 0, control stopped")
    pins = rig.uno.pins
    assert pins.state(5).duty is None and pins.state(5).level == 0
    assert pins.state(6).duty is None and pins.state(6).level == 0


def test_an_uncapped_coil_overheats_visibly_and_the_cap_prevents_it():
    """A target beyond the beam's reach keeps the PID saturated. Uncapped (PWM 255: the driver's
    700 mA), the coil passes the rig's 150 °C limit and the rig's trace says so; under
    the host's default cap (SAFE_MAX_PWM: 0.645 A) it never does, and the beam still bends as far
    as that current takes it (sect. 4.8's open-loop 0.6 A reaches ~43°)."""
    def run(max_pwm=None):
        records = []
        with Firmata.open("softloop://sma-prismatic", timeout_s=10) as board:
            cal = calibrate(board)
            board.port.rig.beam_links["prismatic"].trace = records.append   # what --trace writes
            kw = {} if max_pwm is None else {"max_pwm": max_pwm}
            trace = run_closed_loop(board, cal, step(58.0, 40.0), PAPER_GAINS["prismatic"], **kw)
            temps = board.port.rig.beam_links["prismatic"].beam.coil_temperatures_k()
        return [r for r in records if r.get("kind") == "overheat"], trace, temps

    hot, _, _ = run(255)
    assert hot and hot[0]["coil"] == "left" and hot[0]["temperature_k"] > 150 + 273.15
    cool, trace, temps = run()
    assert cool == []
    assert max(trace.angle_deg) > 40.0 and max(trace.pwm_a) == SAFE_MAX_PWM
    assert 130 + 273.15 < max(temps) < 150 + 273.15        # held near its steady ~143 °C, not above
