"""Gain search: the grid, the 3.3 Hz error sum, eq. (4.2)'s fit and fitted minimum, job ports."""

import math

import numpy as np
import pytest

from host.beam_control import Gains, Trace
from host.beam_tuning import (EQ42_TERMS, GRID_KD, GRID_KI, GRID_KP, eq42_design, error_sum, fit_eq42,
                              gain_grid, port_with_seed, signal_errors, tune)


def test_grid_is_the_thesis_subspace():
    grid = gain_grid()
    assert len(grid) == 27
    assert {g.kp for g in grid} == {10, 15, 20} and {g.ki for g in grid} == {0.1, 0.4, 0.8}
    assert {g.kd for g in grid} == {0.1, 0.4, 0.8}
    assert grid[0] == Gains(10, 0.1, 0.1) and grid[-1] == Gains(20, 0.8, 0.8)
    assert (GRID_KP, GRID_KI, GRID_KD) == ((10, 15, 20), (0.1, 0.4, 0.8), (0.1, 0.4, 0.8))
    with pytest.raises(ValueError, match="twice"):
        gain_grid([10, 10], [0.1], [0.1])
    with pytest.raises(ValueError, match="≥ 0"):
        Gains(-1, 0, 0)


def test_error_sum_at_3_3_hz():
    ref = np.full(30, 10.0)                        # 3 s at 10 Hz
    ang = np.arange(30, dtype=float)
    assert error_sum(ref, ang) == sum(abs(10 - k) for k in range(0, 30, 3))
    tr = Trace()
    for k in range(12):
        phase = "off" if k < 3 else ("a" if k < 9 else "b")
        tr.append(k / 10, phase, math.nan if phase == "off" else 5.0, 4.0, 2.5, 2.5, 0.0, 0, 0)
    assert signal_errors(tr, ["a", "b"]) == {"a": 2.0, "b": 1.0}     # 6 frames → 2 samples; 3 → 1


def test_eq42_terms_are_the_full_quadratic():
    assert EQ42_TERMS == ("1", "kp^2", "ki^2", "kd^2", "kp*ki", "kp*kd", "ki*kd", "kp", "ki", "kd")
    X = eq42_design([2.0], [3.0], [5.0])
    assert X.tolist() == [[1, 4, 9, 25, 6, 10, 15, 2, 3, 5]]


def true_surface(g: Gains) -> float:
    # a convex quadratic with its minimum inside the box, at (16, 0.35, 0.3)
    return (500 + 3 * (g.kp - 16) ** 2 + 800 * (g.ki - 0.35) ** 2 + 600 * (g.kd - 0.3) ** 2
            + 20 * (g.kp - 16) * (g.ki - 0.35))


def test_fit_recovers_known_coefficients_and_the_minimum():
    grid = gain_grid()
    rng = np.random.default_rng(1)
    coef = rng.normal(0, 5, 10)
    errors = eq42_design([g.kp for g in grid], [g.ki for g in grid], [g.kd for g in grid]) @ coef
    fit = fit_eq42(grid, errors)
    assert fit.coefficients == pytest.approx(tuple(coef), rel=1e-7, abs=1e-7)
    assert fit.r_squared == pytest.approx(1.0)
    errors = [true_surface(g) for g in grid]
    fit = fit_eq42(grid, errors)
    m = fit.minimum
    assert (m.kp, m.ki, m.kd) == pytest.approx((16, 0.35, 0.3), abs=1e-3)
    assert fit.minimum_error == pytest.approx(500, abs=1e-6)
    assert fit.predict(20, 0.8, 0.8)[0] == pytest.approx(true_surface(Gains(20, 0.8, 0.8)))


def test_fitted_minimum_stays_inside_the_box():
    grid = gain_grid()
    errors = [100 - 2 * g.kp + 10 * g.ki + 10 * g.kd for g in grid]      # falls towards kp → ∞
    m = fit_eq42(grid, errors).minimum
    assert (m.kp, m.ki, m.kd) == pytest.approx((20, 0.1, 0.1), abs=1e-6)


def test_fit_needs_ten_gain_sets():
    grid = gain_grid([10, 20], [0.1], [0.1])
    with pytest.raises(ValueError, match="at least three values"):
        fit_eq42(grid, [1.0, 2.0])


def test_job_ports():
    assert port_with_seed("softloop://sma-prismatic", 7) == "softloop://sma-prismatic?seed=7"
    assert port_with_seed("softloop://sma-prismatic?seed=3&ads1115.address=72", 9) == \
        "softloop://sma-prismatic?ads1115.address=72&seed=9"


def test_real_ports_run_one_job():
    from host.beam_calibration import fit_calibration
    cal = fit_calibration([0, 15, 30, 45], [1, 2, 3, 4.1], [4, 3.2, 2, 1])
    with pytest.raises(ValueError, match="one real bench"):
        tune("/dev/ttyACM0", cal, jobs=2)
    with pytest.raises(ValueError, match="jobs must be"):
        tune("softloop://sma-prismatic", cal, jobs=0)


def test_each_gain_set_reaches_the_caller_as_it_is_measured():
    """`on_result` gets every gain set's result when it is measured, before the search ends (the CLI
    writes it to --csv at once: a search stopped halfway keeps its rows)."""
    from host.beam_calibration import calibrate
    from host.beam_references import signals_by_name
    from host.firmata import Firmata
    with Firmata.open("softloop://sma-prismatic") as board:
        cal = calibrate(board, repetitions=1)
    got, said = [], []
    res = tune("softloop://sma-prismatic", cal, grid=[Gains(15, 0.4, 0.1), Gains(20, 0.4, 0.1)],
               signals=signals_by_name("a"), off_s=2.0, on_result=got.append,
               progress=lambda text: said.append((text, len(got))))
    assert [r.index for r in got] == [0, 1] and [r.total for r in got] == [r.total for r in res.results]
    assert [n for _, n in said] == [0, 1]          # each was told before its result was passed on
