"""Table D.2 metrics on hand-made traces, with the answers worked out by hand in the comments."""

import math

import numpy as np
import pytest

from host import metrics
from host.metrics import StepMetrics


def test_oscillating_step():
    # set point 100, band +-5 -> [95, 105]
    t = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    y = [0.0, 50.0, 112.0, 104.0, 93.0, 101.0, 99.0]
    # outside the band: samples 0, 1, 2 (112) and 4 (93); 104 at 0.3 s is inside but does not stay
    assert metrics.settling_index(t, y, 100) == 5
    assert metrics.settling_time(t, y, 100) == pytest.approx(0.5)
    # peak before (and at) settling: 112 -> 12 %
    assert metrics.overshoot_pct(t, y, 100) == pytest.approx(12.0)
    # mean after settling: (101 + 99)/2 = 100 -> 0
    assert metrics.steady_state_error(t, y, 100) == pytest.approx(0.0)


def test_creeping_step_has_no_overshoot():
    # set point 172, band +-8.6 -> [163.4, 180.6]
    t = np.arange(8) * 0.1
    y = [0.0, 100.0, 160.0, 165.0, 170.0, 173.0, 174.0, 174.0]
    assert metrics.settling_time(t, y, 172) == pytest.approx(0.3)     # 165 at 0.3 s, and stays
    assert metrics.overshoot_pct(t, y, 172) == 0.0                     # max before settling 165 < 172
    # 172 - mean(165, 170, 173, 174, 174) = 172 - 171.2 = 0.8
    assert metrics.steady_state_error(t, y, 172) == pytest.approx(0.8)


def test_reading_above_setpoint_gives_negative_error():
    # as in every row of Table D.2: SSE = set point - mean, negative when the pressure sits above
    t = [0.0, 0.1, 0.2, 0.3]
    y = [10.0, 35.0, 36.0, 35.0]
    # band for 34: +-1.7 -> [32.3, 35.7]; 36 at 0.2 s is outside -> settles at 0.3 s
    assert metrics.settling_time(t, y, 34) == pytest.approx(0.3)
    assert metrics.steady_state_error(t, y, 34) == pytest.approx(-1.0)
    # overshoot: max(10, 35, 36, 35) = 36 -> 2/34 = 5.882 %
    assert metrics.overshoot_pct(t, y, 34) == pytest.approx(200 / 34)


def test_never_settles():
    t = [0.0, 0.1, 0.2]
    y = [0.0, 90.0, 120.0]
    assert metrics.settling_index(t, y, 100) is None
    assert math.isnan(metrics.settling_time(t, y, 100))
    assert math.isnan(metrics.steady_state_error(t, y, 100))
    assert metrics.overshoot_pct(t, y, 100) == pytest.approx(20.0)    # whole trace when unsettled
    m = metrics.step_metrics(t, y, 100)
    assert not m.settled


def test_inside_from_the_first_sample():
    t = [0.01, 0.02, 0.03]
    y = [99.0, 100.0, 101.0]
    assert metrics.settling_index(t, y, 100) == 0
    assert metrics.settling_time(t, y, 100) == pytest.approx(0.01)


def test_samples_before_the_step_are_ignored():
    t = [-0.2, -0.1, 0.0, 0.1, 0.2]
    y = [0.0, 0.0, 40.0, 100.0, 100.0]
    assert metrics.settling_time(t, y, 100) == pytest.approx(0.1)
    assert metrics.steady_state_error(t, y, 100) == pytest.approx(0.0)


def test_absolute_band():
    t = [0.0, 1.0, 2.0, 3.0]
    y = [10.0, 3.0, -2.5, 1.0]
    assert metrics.settling_time(t, y, 0.0, band=3.0) == pytest.approx(1.0)
    assert math.isnan(metrics.overshoot_pct(t, y, 0.0))   # undefined for a zero set point


def test_bad_input():
    with pytest.raises(ValueError):
        metrics.settling_time([0, 1], [1, 2, 3], 1)
    with pytest.raises(ValueError):
        metrics.settling_time([1, 0], [1, 2], 1)
    assert metrics.settling_index([], [], 1) is None


def test_summarize():
    trials = [StepMetrics(0.1, 10.0, -1.0), StepMetrics(0.3, 6.0, -2.0),
              StepMetrics(math.nan, 50.0, math.nan)]
    s = metrics.summarize(trials)
    assert s.n == 3 and s.unsettled == 1
    # the unsettled trial is left out: means of the two others; sd with ddof=1
    assert s.settling_time_s == (pytest.approx(0.2), pytest.approx(math.sqrt(0.02)))
    assert s.overshoot_pct == (pytest.approx(8.0), pytest.approx(math.sqrt(8.0)))
    assert s.steady_state_error == (pytest.approx(-1.5), pytest.approx(math.sqrt(0.5)))
    one = metrics.summarize([StepMetrics(0.1, 1.0, 0.5)])
    assert one.settling_time_s[0] == 0.1 and math.isnan(one.settling_time_s[1])


def test_tracking_error():
    e = metrics.tracking_error([1.0, 2.0, 3.0], [1.0, 1.0, 1.0])
    assert e["mean"] == pytest.approx(1.0)
    assert e["rms"] == pytest.approx(math.sqrt(5 / 3))
    assert e["max_abs"] == pytest.approx(2.0)
