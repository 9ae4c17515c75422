"""Seed chapter 4's results on the emulated SMA beams, through the host's own drivers and
controllers over `softloop://` (fast mode): open loop (4.9, Fig. 4.10) and the optimal PIDs (4.8).

The host's angle is the calibrated gauge estimate (eq. 4.1), as the lab's was; electrical power is
read off the rig's drivers (an instrument of the bench, not of the host)."""

import math

import numpy as np
import pytest

from host.beam_calibration import calibrate
from host.beam_control import (CLOSED_LOOP_BAND_FRACTION, PAPER_GAINS, open_loop_report, run_closed_loop,
                               run_open_loop, step_report)
from host.beam_references import ramp, step
from host.firmata import Firmata

BEAMS = ["prismatic", "nonprismatic", "nonhomogeneous"]


@pytest.fixture(scope="module", params=BEAMS)
def bench(request):
    """One calibrated bench per beam; each test gets it with both coils cold again."""
    name = request.param
    board = Firmata.open(f"softloop://sma-{name}", timeout_s=10)
    cal = calibrate(board)
    yield name, board, cal
    board.close()


def cool_down(board, seconds=30.0):
    """Both coils off for a while (the thesis left 10 s between runs; these tests want starts from
    a beam back near rest, so that runs on one bench compare)."""
    run_open_loop(board, "a", 0, seconds)


#: settling band for the closed-loop steps: the controller's default, ±10 % of the step (why:
#: host/beam_control.py, CLOSED_LOOP_BAND_FRACTION)
BAND_FRACTION = CLOSED_LOOP_BAND_FRACTION


def energy_j(board, name):
    return board.port.rig.beam_links[name].energy_j


def test_open_loop_pwm_30_settles_within_the_thesis_range(bench):
    name, board, cal = bench
    cool_down(board)
    tr = run_open_loop(board, "a", 30, 90.0, calibration=cal)
    rep = open_loop_report(tr.array("t_s"), tr.array("angle_deg"))
    assert 7.5 <= rep.settling_time_s <= 45.0, rep                 # 4.9: 7.5-42.3 s
    assert rep.final_angle_deg > 10.0


def test_open_loop_ramp_tracks_worse_than_the_step(bench):
    """4.9: "The open-loop ramps for all the beams were significantly worse than the open-loop
    steps" (the SMA's activation threshold). Each run is compared with what a linear actuator
    would do: the step's final angle at once, the ramp's final angle reached linearly."""
    name, board, cal = bench
    cool_down(board)
    st = run_open_loop(board, "a", 30, 90.0, calibration=cal)
    cool_down(board)
    rp = run_open_loop(board, "a", 30, 90.0, ramp=True, calibration=cal)
    t, y = st.array("t_s"), st.array("angle_deg")
    final = y[t >= t[-1] - 10].mean()
    step_err = np.abs(y - final).mean()
    tr, yr = rp.array("t_s"), rp.array("angle_deg")
    ramp_err = np.abs(yr - final * np.clip(tr / 90.0, 0, 1)).mean()
    assert ramp_err > 1.5 * step_err, (ramp_err, step_err)


#: History (issue 4): with flat minor loops and a linear martensite (plants/sma.py before its minor
#: loops and de-twinning plateau) the PID acted as a relay (kp 15-20 PWM/deg over the driver's 36-PWM
#: span to 0.7 A): after each cut the coil had to cross the 26 K hysteresis gap before anything moved,
#: and the non-prismatic (25.9-32.2 deg) and non-homogeneous (within +-10 % only from 23.8 s) beams
#: limit-cycled; the cold antagonist's elastic 0.37 N at 30 deg also kept the prismatic beam near
#: 33 deg at full current. Parameter searches could not fix it; the structural change did.


@pytest.mark.parametrize("target", [30.0, -30.0])
def test_closed_loop_steps_settle_within_the_thesis_range(bench, target):
    """Each step from rest on a fresh bench of the same beam, with the module bench's calibration
    and the host's default current cap (SAFE_MAX_PWM: 7.3 / 6.5 / 6.2 s; at 0.7 A the prismatic and
    non-homogeneous beams take 5.3 / 4.6 s and the non-prismatic one hunts outside the band)
    (same rig and seed, so the same gauges): a de-twinned coil keeps the stretch of earlier runs
    (sect. 4.8: the beam "did not return to 0°"), so a bench that has run before would start each
    step from wherever its history left it, and the figure would depend on the tests' order."""
    name, _, cal = bench
    with Firmata.open(f"softloop://sma-{name}", timeout_s=10) as fresh:
        tr = run_closed_loop(fresh, cal, step(target, 25.0), PAPER_GAINS[name])
        true_deg = fresh.port.instruments["angle_scale"].true_deg()
    rep = step_report(tr.array("t_s"), tr.array("angle_deg"), target, band_deg=BAND_FRACTION * abs(target))
    assert 4.5 <= rep.settling_time_s <= 8.0, rep                  # 4.9: 4.5-7.5 s closed loop
    # the printed scale agrees within the band: the calibrated host over-reads a free beam by ~7 %
    # (plants/beam.py, "The outside and the jig"), so the beam stands a little short of the target
    assert 0.0 < (target - true_deg) / target < BAND_FRACTION, true_deg


def test_closed_loop_ramp_is_tracked(bench):
    name, board, cal = bench
    cool_down(board)
    tr = run_closed_loop(board, cal, ramp(30.0, 20.0, 25.0), PAPER_GAINS[name])
    t = tr.array("t_s")
    err = tr.array("angle_deg") - tr.array("reference_deg")
    late = np.abs(err[t >= 8.0])                     # past the first heating of the coil
    assert late.mean() < BAND_FRACTION * 30.0, late.mean()


@pytest.fixture(scope="module")
def holds():
    """Each beam held at +30° and at -30° for 30 s under its optimal PID (from a cooled beam): the
    angle's spread over the last 15 s and the electrical energy the coils took, by target."""
    spread, energy = {}, {}
    for name in BEAMS:
        with Firmata.open(f"softloop://sma-{name}", timeout_s=10) as board:
            cal = calibrate(board)
            for target in (30.0, -30.0):
                cool_down(board)
                e0 = energy_j(board, name)
                tr = run_closed_loop(board, cal, step(target, 30.0), PAPER_GAINS[name])
                t, y = tr.array("t_s"), tr.array("angle_deg")
                spread[name, target] = float(np.std(y[t >= 15.0]))
                energy[name, target] = energy_j(board, name) - e0
    print("hold spread (deg):", {k: round(v, 3) for k, v in spread.items()})
    print("hold energy (J):", {k: round(v, 1) for k, v in energy.items()})
    return spread, energy


@pytest.mark.parametrize("target", [30.0, -30.0])
def test_non_prismatic_oscillates_most(holds, target):
    """4.8: the non-prismatic beam "oscillated around the desired angle rather than being able to
    maintain position as in the case of a prismatic beam"; the non-homogeneous one "closely matched"
    the prismatic. Measured 2026-12-24: a standard deviation of 0.94-0.97° over the hold's last 15 s
    (the snap band of the narrowed joint: plants/beam.py), against 0.08° and 0.02-0.05°."""
    spread, _ = holds
    others = max(spread["prismatic", target], spread["nonhomogeneous", target])
    assert spread["nonprismatic", target] > 0.5 and spread["nonprismatic", target] > 4 * others, spread


@pytest.mark.parametrize("target", [30.0, -30.0])
def test_non_homogeneous_needs_less_power_than_prismatic(holds, target):
    _, energy = holds
    assert all(math.isfinite(v) and v > 0 for v in energy.values())
    assert energy["nonhomogeneous", target] < energy["prismatic", target], energy
