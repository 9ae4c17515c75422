"""Evidence: the sect. 4.6 calibration (eq. 4.1, host/beam_calibration.py) on the three emulated SMA
beam benches, compared with what the thesis reports.

Each bench is opened as the host opens a board (`softloop://sma-<beam>`) and calibrated with the jig
found through `port.instruments`: -60..60 deg in 15 deg steps, three times in a seeded random order,
0.5 s settling and 1 s averages per point, the coils off. The gauges are exact (eq. 3.8) and the ADC's
noise is ~0.01 deg, so the scatter measured here is the structure's: the jig holds the moving bone
beyond its bracket, the outside bends under the holding torque and the span behind it stops where the
pads' friction and the elastomer's creep leave it (plants/beam.py, "The outside and the jig").

What the thesis reports (sect. 4.6): 95 % intervals of 10.6 deg (prismatic), 5.13 deg (non-prismatic)
and 7.53 deg (non-homogeneous). The structure, with its estimated friction and creep and the jig
clamping next to the moving bracket, gives 0.18-0.29 / 0.33-0.43 / 0.24-0.33 deg over orders 0-3
(0.175 / 0.334 / 0.238 for order 0, 0.287 / 0.428 / 0.330 for order 1): prismatic < non-homogeneous <
non-prismatic, the non-prismatic beam largest where the thesis has it smallest. Split, the residual is
a fixed pattern over the angles (linearity 0.07-0.09 / 0.13-0.17 / 0.09-0.12 deg rms over orders 0-3)
and the structure's history (the repeats' spread, 0.03-0.10 deg on all three): the pattern ranks the
beams, and breaking the structure in first changes little. Measured one source at a time (plants/beam.py,
"Where the scatter comes from"): the cold coils, de-twinned by the first visits to +-60 deg, dominate
all three (0.22-0.35 deg alone, nearly the same on each: the shorter one goes slack beyond ~12 deg, so
the held torque changes slope there), the non-prismatic beam's kink adds a systematic
step eq. 4.1 cannot fit (0.08 deg alone against 0.02-0.05 at half its present size; at its present size,
set by the beam's hunting under PID, it lifts the beam's intervals by 0.06 deg), and the one source
ranked as in 4.6, the span's creep (non-prismatic < non-homogeneous < prismatic alone), is a third of
the outside's creep and a fifth of the de-twinning. Localization ranks the non-homogeneous beam best, so no physically
grounded mechanism found gives 4.6's order; two strict xfails record the two gaps, the sizes and the
order. Of 4.6's order only "prismatic about twice non-prismatic" is statistically significant with 27
points per fit: two intervals compare as an F(24, 24) ratio of variances, 1.51x at 5 % two-sided, so
P/NP = 2.07 (p = 0.0007) is, NH/NP = 1.47 (p = 0.066) and P/NH = 1.41 (p = 0.10) are not.
"""

import functools

import pytest

from host.beam_calibration import calibrate
from host.firmata import Firmata

BEAMS = ("prismatic", "nonprismatic", "nonhomogeneous")
THESIS_INTERVAL_DEG = {"prismatic": 10.6, "nonprismatic": 5.13, "nonhomogeneous": 7.53}   # sect. 4.6


@functools.lru_cache(maxsize=None)
def calibration(beam: str, seed: int, run: int = 0):
    """One full calibration of a fresh bench (`run` only makes a repeat a separate cache entry)."""
    with Firmata.open(f"softloop://sma-{beam}") as board:
        return calibrate(board, seed=seed)


@pytest.mark.parametrize("beam", BEAMS)
def test_intervals_below_11_deg_and_made_by_the_structure(beam):
    cal = calibration(beam, 0)
    assert cal.n == 27
    assert cal.interval95_deg < 11.0                       # the bound (the thesis: 5.13 ... 10.6)
    assert cal.interval95_deg > 0.03                       # the gauges and the ADC alone leave 0.01-0.02
    for p in cal.points:
        assert abs(p.scale_deg - p.angle_deg) <= 2.0      # the scale reads the jig's angle


@pytest.mark.parametrize("beam", BEAMS)
def test_same_seed_same_calibration(beam):
    a, b = calibration(beam, 0), calibration(beam, 0, run=1)
    assert a is not b
    assert (a.a0, a.a1, a.a2, a.interval95_deg) == (b.a0, b.a1, b.a2, b.interval95_deg)
    assert [(p.v1, p.v2) for p in a.points] == [(p.v1, p.v2) for p in b.points]


@pytest.mark.parametrize("beam", BEAMS)
def test_another_order_gives_a_different_but_similar_interval(beam):
    a, b = calibration(beam, 0), calibration(beam, 1)
    assert [p.angle_deg for p in a.points] != [p.angle_deg for p in b.points]
    assert a.interval95_deg != b.interval95_deg            # the structure remembers the order
    assert 0.25 < b.interval95_deg / a.interval95_deg < 4.0


@pytest.mark.parametrize("beam", BEAMS)
def test_the_residual_is_mostly_a_fixed_pattern_over_the_angles(beam):
    """What eq. 4.1 leaves is mostly the same at each repeat of an angle (the held torque's
    nonlinearity), with a smaller spread between the repeats (the structure's history): measured
    2026-12-24 on order 0, linearity 0.067 / 0.134 / 0.093 deg rms, repeatability 0.033 / 0.039 /
    0.040 (P / NP / NH; 18 degrees of freedom). On orders 1-3 the repeatability is 0.04-0.10 deg, as
    large as the prismatic beam's linearity on order 1."""
    cal = calibration(beam, 0)
    means = cal.residual_by_angle()
    assert sorted(means) == [-60 + 15 * k for k in range(9)]
    fixed, history = cal.residual_split()
    print(f"{beam}: per-angle means {fixed:.3f} deg rms, repeats within {history:.3f}")
    assert 0.005 < history < 0.7 * fixed
    # odd in the angle: the two coils and the two gauges are mirror images
    assert sum(means[a] * means[-a] for a in means if a > 0) < 0


def test_breaking_the_structure_in_first_changes_little():
    """The history in the residual is not the coils' first stretch: with the jig taken to +60, -60 and
    0 deg before the points (the coils de-twinned from the first point on) the intervals move by
    0.022 / 0.034 / 0.031 deg (P / NP / NH, order 0; at most 0.034 on orders 0-3) and keep their order."""
    from host.beam import BeamSensor
    from host.beam_calibration import positioner_for, read_gauges
    broken_in = {}
    for beam in BEAMS:
        with Firmata.open(f"softloop://sma-{beam}") as board:
            jig = positioner_for(board, answers=None, prompt_to=None)
            sensor = BeamSensor(board)
            sensor.ensure_present()
            for angle in (60.0, -60.0, 0.0):
                jig.move_to(angle)
                read_gauges(sensor, 1.0, 0.5)
            broken_in[beam] = calibrate(board, jig, seed=0).interval95_deg
    for beam in BEAMS:
        assert broken_in[beam] != calibration(beam, 0).interval95_deg
        assert broken_in[beam] == pytest.approx(calibration(beam, 0).interval95_deg, abs=0.06)
    assert broken_in["prismatic"] < broken_in["nonhomogeneous"] < broken_in["nonprismatic"]


@pytest.mark.xfail(strict=True, reason="sizes: the structure (outside compliance under the jig, pad friction "
                   "and creep at their estimates, the coils' de-twinning) gives 0.18-0.43 deg, not sect. 4.6's "
                   "5-11 deg; thesis-sized scatter needs torques not linear in the angle, or history torques, of the "
                   "order of the elastic ones, or a "
                   "compliant hold whose free-use over-read breaks the calibrated loop (plants/beam.py, 'The "
                   "outside and the jig')")
def test_thesis_interval_sizes():
    got = {beam: calibration(beam, 0).interval95_deg for beam in BEAMS}
    for beam, want in THESIS_INTERVAL_DEG.items():
        assert abs(got[beam] - want) <= 0.35 * want, got


@pytest.mark.xfail(strict=True, reason="order: 0.175 / 0.334 / 0.238 deg (P / NP / NH): the de-twinned "
                   "cold coils' slack beyond ~12 deg (a fixed nonlinearity, nearly beam-independent) "
                   "dominates, the kink adds a systematic step to the non-prismatic beam, and span creep, "
                   "the one source ranked as 4.6, is a fifth of it; localization ranks the non-homogeneous beam best (plants/beam.py, 'Where the scatter "
                   "comes from')")
def test_thesis_order_non_prismatic_smallest():
    got = {beam: calibration(beam, 0).interval95_deg for beam in BEAMS}
    assert got["nonprismatic"] < min(got["prismatic"], got["nonhomogeneous"]), got
