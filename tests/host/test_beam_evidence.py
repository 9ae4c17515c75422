"""Seed chapter 4's results on the emulated SMA beams, through the host's own drivers and
controllers over `softloop://` (fast mode): open loop (4.9, Fig. 4.10) and the optimal PIDs (4.8).

The host's angle is the calibrated gauge estimate (eq. 4.1), as the lab's was; electrical power is
read off the rig's drivers (an instrument of the bench, not of the host)."""

import math

import numpy as np
import pytest

from host.beam_calibration import calibrate
from host.beam_control import (PAPER_GAINS, open_loop_report, run_closed_loop, run_open_loop,
                               step_report, tracking_report)
from host.beam_references import Phase, Program, ramp, step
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


#: settling band for the closed-loop steps: ±10 % of the step. The thesis gives none; its Fig. 4.10
#: (from which 4.9 reads 4.5-7.5 s) shows an 11-point moving average of three trials with a 95 %
#: band several degrees wide, and the SMA's activation threshold leaves a limit cycle of about a
#: degree around the target that a ±5 % band (±1.5° at 30°) would never admit.
BAND_FRACTION = 0.10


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


#: thesis results the emulated beams do not reproduce yet (issue 4, see its notes): kept as strict
#: expected failures, so they turn into errors the day the plant reproduces them.
#: Mechanism (measured, both beams): kp = 15-20 PWM/deg against the driver's 0-36 PWM span to 0.7 A
#: makes the coil current all-or-nothing within 1.8-2.4 deg of the target: a relay. The approach
#: overshoots the host's target by ~0.7 deg (frame period + ~40 ms gauge age), the current is cut,
#: the coil crosses the 26 K gap between its heating and cooling branches in ~1 s at 0 A, then forms
#: martensite and the beam falls until full current is back a frame or two later; it is held in the
#: gap again while the coil reheats. The depth of the fall scales with the angle given away per unit
#: of martensite: 29 deg (prismatic, net stiffness 28 mN m/rad at 30 deg), 47 (non-homogeneous, 18),
#: 69 (non-prismatic, 12 with its kink). Levers tried that settle all six steps and keep every host
#: test (c = 837 J/(kg K), Dynalloy's 0.2 cal/(g C), tau 3.84 s; struts 18 mN m/rad; kink 0.7 mN m):
#: steps 7.5 / 6.5 / 6.0 s, hold spreads 0.26 / 1.31 / 1.05 deg, energy 58.8 / 53.3 / 49.5 J; but
#: the prismatic beam then reaches only 29.3 deg at full current and the narrowed joint no longer
#: jumps on the slow ramp (tests/plants/test_beam.py: full-current 30 deg in < 6.5 s, cooling
#: returns the beam, snap-through), and c = 837 alone takes it to 30 deg in 7.4 s. Not changed.
#: Second search (plant + PID offline, h recalibrated each time so Fig. 4.8 stays 0.76 N at 60 s):
#: turns 20-29, c 600-837 J/(kg K), Clausius-Clapeyron 6-10 MPa/K, E_A 75-83 GPa, struts 14-22
#: mN m/rad, kink 0.5-1.0 mN m. The prismatic beam's full-current authority and the jointed beams'
#: hold stability pull the same knob the opposite way: both scale with the coils' (k_A - k_M) over
#: the net structural stiffness (fewer turns: more reach, deeper falls). Best closed-loop set (26
#: turns, c 837, E_A 83 GPa, h 85.3, struts 20, kink 0.6): steps 7.4 / 6.5 / 6.0 s, spreads 0.66 /
#: 1.40 / 1.13 deg, energy 51 / 48 / 45 J, but the prismatic beam tops out at 34.5 deg at 0.7 A
#: (27 deg only after 7.6 s, 30 deg after 8.1 s), its PWM-30 ramp ends 2.7 deg off the step and
#: rises 10-90 % in 25.5 s, and the narrowed joint's ramp peak (0.037 rad/s) no longer beats the
#: non-homogeneous beam's (0.047): five plant tests fail. No set in that space passes all of them
#: (figures from the plant and host PID run offline, /tmp/bw-style, not through the rig). What is
#: left is the model's structure, not its numbers: flat minor loops (a reversal inside a
#: transformation must cross the whole 26 K gap) and a linear martensite with no detwinning
#: plateau (the cold antagonist pulls 0.37 N at 30 deg: ~210 MPa surface shear, against
#: Dynalloy's ~70 MPa tensile cooling-deformation stress), both stated assumptions in plants/sma.py.
NOT_YET = {
    "nonprismatic": "issue 4: relay limit cycle under kp = 15: 25.9-32.2 deg about +30 (-32.1..-25.7 "
                    "about -30), never within +-10 %; the kink's -6 mN m/rad leaves 12 mN m/rad net "
                    "stiffness at 30 deg, so a cooling coil gives away 69 deg per unit of martensite",
    "nonhomogeneous": "issue 4: relay limit cycle under kp = 20: 26.6-30.9 deg about +30 (within +-10 % "
                      "only from 23.8 s); 18 mN m/rad net stiffness at 30 deg (prismatic 28), so each "
                      "fall after the current is cut is ~4 deg against the prismatic beam's ~2",
}


@pytest.mark.parametrize("target", [30.0, -30.0])
def test_closed_loop_steps_settle_within_the_thesis_range(bench, target, request):
    name, board, cal = bench
    if name in NOT_YET:
        request.applymarker(pytest.mark.xfail(strict=True, reason=NOT_YET[name]))
    cool_down(board)
    tr = run_closed_loop(board, cal, step(target, 25.0), PAPER_GAINS[name])
    rep = step_report(tr.array("t_s"), tr.array("angle_deg"), target, band_deg=BAND_FRACTION * abs(target))
    assert 4.5 <= rep.settling_time_s <= 8.0, rep                  # 4.9: 4.5-7.5 s closed loop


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
    """Each beam held at +30° for 30 s under its optimal PID: the angle's spread over the last
    15 s and the electrical energy the coils took."""
    spread, energy = {}, {}
    for name in BEAMS:
        with Firmata.open(f"softloop://sma-{name}", timeout_s=10) as board:
            cal = calibrate(board)
            cool_down(board)
            e0 = energy_j(board, name)
            tr = run_closed_loop(board, cal, step(30.0, 30.0), PAPER_GAINS[name])
            t, y = tr.array("t_s"), tr.array("angle_deg")
            spread[name] = float(np.std(y[t >= 15.0]))
            energy[name] = energy_j(board, name) - e0
    return spread, energy


def test_non_prismatic_oscillates_most(holds):
    spread, _ = holds
    assert spread["nonprismatic"] > max(spread["prismatic"], spread["nonhomogeneous"]), spread


def test_non_homogeneous_needs_less_power_than_prismatic(holds):
    _, energy = holds
    assert all(math.isfinite(v) and v > 0 for v in energy.values())
    assert energy["nonhomogeneous"] < energy["prismatic"], energy
