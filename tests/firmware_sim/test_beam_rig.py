"""The SMA beam rigs of seed chapter 4: Uno pins → drivers → coils → beam → gauges → ADS1115 inputs."""

import logging
import math

import pytest

from bus.clock import MS, S
from firmware_sim.beam_link import HISTORY_NS, MAX_STEP_NS
from firmware_sim.rig import RigError, build_rig

RIGS = ["sma-prismatic", "sma-nonprismatic", "sma-nonhomogeneous"]


def started(name="sma-prismatic", **overrides):
    records = []
    rig = build_rig(name, {k: str(v) for k, v in overrides.items()}, trace=records.append)
    rig.start()
    return rig, records


def run_to(rig, t_ns):
    rig.sim.run(until=t_ns)


@pytest.mark.parametrize("name", RIGS)
def test_pwm_on_pin_5_heats_the_left_coil_and_bends_the_beam_positive(name):
    rig, _ = started(name)
    link = rig.beam_links[name.split("-")[1]]
    run_to(rig, 1 * S)
    rig.uno.pins.analog_write(5, 30)
    run_to(rig, 20 * S)
    link.advance_to(rig.sim.now)
    beam = link.beam
    # settled filter: the mean 31/256 x 5 V over 1 ohm, and the RMS of the ripple on it (+0.12 %)
    assert beam.left_coil.current_a == pytest.approx(5.0 * 31 / 256 * 1.0012, rel=2e-4)
    assert beam.right_coil.current_a == 0.0
    assert beam.angle_rad > math.radians(5)
    rig.uno.pins.analog_write(5, 0)
    rig.uno.pins.analog_write(6, 30)
    run_to(rig, 60 * S)
    link.advance_to(rig.sim.now)
    assert beam.angle_rad < 0


def test_both_coils_share_the_bench_supplys_1_a():
    """Sect. 4.5.2: one KA3005D at 6.00 V / 1.00 A feeds both drivers. Each alone takes its 700 mA
    (the MOSFET's limit); both at once ask for 1.4 A, and the supply in constant current gives
    each half of its 1 A."""
    rig, _ = started()
    link = rig.beam_links["prismatic"]
    beam = link.beam
    rig.uno.pins.analog_write(5, 100)
    run_to(rig, 1 * S)
    link.advance_to(rig.sim.now)
    assert beam.left_coil.current_a == pytest.approx(0.700) and beam.right_coil.current_a == 0.0
    rig.uno.pins.analog_write(6, 100)
    run_to(rig, 2 * S)
    link.advance_to(rig.sim.now)
    assert beam.left_coil.current_a == pytest.approx(0.500) and beam.right_coil.current_a == pytest.approx(0.500)
    rig.uno.pins.analog_write(5, 0)
    run_to(rig, 3 * S)
    link.advance_to(rig.sim.now)
    assert beam.left_coil.current_a < 1e-9 and beam.right_coil.current_a == pytest.approx(0.700)   # filter decayed


def test_converter_inputs_are_the_conditioned_gauges():
    rig, _ = started()
    link = rig.beam_links["prismatic"]
    rig.uno.pins.analog_write(5, 40)
    run_to(rig, 10 * S)
    v = link.ain_v(rig.sim.now)
    r_left, r_right = link.beam.gauge_resistances_ohm()
    assert v[0] == pytest.approx(link.conditioners[0].output_v(r_left))
    assert v[1] == pytest.approx(link.conditioners[1].output_v(r_right))
    assert v[2] == 0.0                                           # an unwired input is grounded
    assert v[3] == link.conditioners[0].params.reference_v == 2.5   # AIN3: the board's reference
    assert r_left != r_right                                     # bent: one stretched, one relaxed
    unwired = build_rig("sma-prismatic", {"reference_ain": "-1"})
    assert unwired.beam_links["prismatic"].ain_v(0)[3] == 0.0


def test_past_instants_are_interpolated_from_the_history():
    rig, _ = started()
    link = rig.beam_links["prismatic"]
    rig.uno.pins.analog_write(5, 60)
    run_to(rig, 3 * S)
    link.advance_to(rig.sim.now)
    h = list(link._history)
    (t0, a0, _), (t1, a1, _) = h[-3], h[-2]
    mid = (t0 + t1) // 2
    r = link._resistances_at(mid)[0]
    assert min(a0, a1) <= r <= max(a0, a1)
    assert h[-1][0] - h[0][0] <= HISTORY_NS + MAX_STEP_NS      # the history stays short


def test_nothing_is_scheduled_for_the_beam_and_steps_follow_virtual_time():
    rig, _ = started()
    link = rig.beam_links["prismatic"]
    rig.uno.pins.analog_write(5, 30)
    run_to(rig, 10 * S)
    link.advance_to(rig.sim.now)
    assert link.steps == pytest.approx(10 * S / MAX_STEP_NS, abs=5)


def test_jig_holds_the_beam_and_refuses_angles_outside_its_range():
    rig, _ = started()
    jig, scale = rig.instruments["angle_jig"], rig.instruments["angle_scale"]
    jig.hold_deg(30.0)
    run_to(rig, 2 * S)
    assert scale.true_deg() == pytest.approx(30.0, abs=1e-6)
    assert abs(scale.read_deg() - 30.0) <= 2.5                    # the printed scale, read by eye
    with pytest.raises(ValueError, match="-60..60"):
        jig.hold_deg(75.0)
    jig.release()
    assert not jig.holding


def test_overheating_is_logged_once_and_traced(caplog):
    rig, records = started(**{"prismatic.overheat_c": 60.0})
    with caplog.at_level(logging.WARNING):
        rig.uno.pins.analog_write(5, 255)
        run_to(rig, 30 * S)
        rig.beam_links["prismatic"].advance_to(rig.sim.now)
    hot = [r for r in records if r.get("kind") == "overheat"]
    assert len(hot) == 1 and hot[0]["coil"] == "left" and hot[0]["temperature_k"] > 333.15
    assert caplog.text.count("left coil overheated") == 1


def test_same_seed_same_readings():
    def codes(seed):
        rig = build_rig("sma-prismatic", seed=seed)
        rig.start()
        rig.uno.pins.analog_write(5, 50)
        out = []
        for k in range(1, 6):
            rig.sim.run(until=k * S)
            out.append(rig.beam_links["prismatic"].ain_v(rig.sim.now))
        return out
    assert codes(1) == codes(1)
    assert codes(1) != codes(2)                      # per-board spread comes from the seed


@pytest.mark.parametrize("key,value,message", [
    ("beam.type", "banana", "unknown beam type 'banana'"),
    ("beam.ads1115", "nope", "feeds unknown ads1115 'nope'"),
    ("beam.left_pin", "7", "left_pin 7 is not a PWM pin"),
    ("beam.right_pin", "5", "pin 5 drives both"),
    ("beam.right_ain", "0", "AIN0 is wired twice"),
    ("beam.left_ain", "4", "must be an ADS1115 input 0..3"),
    ("beam.reference_ain", "2", "reference_ain must be 3 (the ADS1115's differential pairs"),
    ("beam.reference_ain", "7", "reference_ain must be 3"),
    ("beam.left_ain", "3", "AIN3 is wired twice"),
    ("beam.overheat_c", "-400", "overheat_c must lie between the 22 °C room and the 390 °C"),
    ("beam.overheat_c", "500", "overheat_c must lie between"),
    ("ads1115.vdd_v", "9", "within the ADS1115's 2.0..5.5 V"),
])
def test_bad_beam_wiring_is_one_line_with_file_and_line(key, value, message):
    with pytest.raises(RigError) as e:
        build_rig("sma-prismatic", {key: value})
    text = str(e.value)
    assert message in text and "sma-prismatic.toml:" in text and "\n" not in text


def test_the_converter_address_can_be_moved_so_a_host_finds_nobody_at_0x48():
    rig = build_rig("sma-prismatic", {"ads1115.address": "0x49"})
    assert set(rig.bus.targets()) == {0x49}


def test_the_step_size_costs_little_against_millisecond_steps(monkeypatch):
    import firmware_sim.beam_link as bl

    def trajectory():
        rig = build_rig("sma-nonprismatic")
        rig.start()
        link = rig.beam_links["nonprismatic"]
        rig.uno.pins.analog_write(5, 30)
        out = []
        for k in range(1, 41):
            if k == 25:
                rig.uno.pins.analog_write(5, 0)
                rig.uno.pins.analog_write(6, 60)
            rig.sim.run(until=k * S)
            link.advance_to(rig.sim.now)
            out.append(math.degrees(link.beam.angle_rad))
        return out

    coarse = trajectory()
    monkeypatch.setattr(bl, "MAX_STEP_NS", 1 * MS)
    fine = trajectory()
    # under 2.5 deg: the worst instants are the fast swings (~35 deg/s through zero: the cold antagonist
    # gives on its de-twinning plateau, plants/sma.py) into the narrowed joint's snap band at 26-34 deg
    # (plants/beam.py), where the 10 ms steps' first-order lag shows as where the swing stops (2.0 deg;
    # 2 ms steps are within 0.26 deg). Closed loop the hunting in that band is the same at 1, 2 and
    # 10 ms (SD 0.95-1.0 deg about +-30 deg targets).
    assert max(abs(a - b) for a, b in zip(coarse, fine)) < 2.5
    assert max(fine) > 20 and min(fine) < -10          # the run does swing both ways
