"""Step-response metrics of the regulator paper's Table D.2 (seed appendix D.5.2).

The paper's definitions, which these functions follow literally:

- *settling time*: "how long it takes the system to reach and stay within 5 % of the set point" —
  the time, after the step, of the first sample from which every later sample lies within
  ±5 % of the set point (|y − sp| ≤ 0.05·|sp|);
- *percent overshoot*: "the maximum value before the settling time", as a percentage of the set
  point: 100·(max(y up to and including the settling sample) − sp)/sp, floored at 0 (a response
  that creeps up to the set point from below has 0 % overshoot; the paper's 172 kPa row);
- *steady-state error*: "the set point minus the average pressure … using the data after the
  system is considered settled": sp − mean(y from the settling sample on). Negative when the
  pressure sits above the set point (as in every row of Table D.2).

All functions take the time since the step `t` (s) and the readings `y` as equal-length 1-D
arrays (samples before the step, t < 0, are ignored) and return NaN where a metric is undefined
(a trace that never settles; overshoot of a zero set point).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np

#: the ±5 % band of the paper
TOLERANCE = 0.05


def _prepare(t, y) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or y.ndim != 1 or t.shape != y.shape:
        raise ValueError("t and y must be 1-D arrays of the same length")
    keep = t >= 0
    t, y = t[keep], y[keep]
    if t.size and np.any(np.diff(t) < 0):
        raise ValueError("t must be non-decreasing")
    return t, y


def settling_index(t, y, setpoint: float, tol: float = TOLERANCE, band: float | None = None) -> int | None:
    """Index (into the t ≥ 0 samples) of the first sample from which the trace stays in the band.

    The band is ±`tol`·|setpoint|, or ±`band` (absolute, same unit as y) when given.
    None when the last sample is outside the band (never settled) or there are no samples.
    """
    t, y = _prepare(t, y)
    if y.size == 0:
        return None
    half = abs(setpoint) * tol if band is None else band
    outside = np.flatnonzero(np.abs(y - setpoint) > half)
    if outside.size == 0:
        return 0
    last = int(outside[-1])
    return None if last == y.size - 1 else last + 1


def settling_time(t, y, setpoint: float, tol: float = TOLERANCE, band: float | None = None) -> float:
    i = settling_index(t, y, setpoint, tol, band)
    if i is None:
        return math.nan
    t, _ = _prepare(t, y)
    return float(t[i])


def overshoot_pct(t, y, setpoint: float, tol: float = TOLERANCE, band: float | None = None) -> float:
    """Percent overshoot: peak before settling relative to the set point, floored at 0.

    When the trace never settles, the peak of the whole trace is used.
    """
    if setpoint == 0:
        return math.nan
    tt, yy = _prepare(t, y)
    if yy.size == 0:
        return math.nan
    i = settling_index(t, y, setpoint, tol, band)
    window = yy if i is None else yy[: i + 1]
    return max(0.0, float((window.max() - setpoint) / abs(setpoint) * 100.0))


def steady_state_error(t, y, setpoint: float, tol: float = TOLERANCE, band: float | None = None) -> float:
    """Set point minus the mean of the readings from the settling sample on (NaN if never settled)."""
    i = settling_index(t, y, setpoint, tol, band)
    if i is None:
        return math.nan
    _, yy = _prepare(t, y)
    return float(setpoint - yy[i:].mean())


@dataclass(frozen=True)
class StepMetrics:
    settling_time_s: float
    overshoot_pct: float
    steady_state_error: float   # same unit as the readings (kPa for the regulator)

    @property
    def settled(self) -> bool:
        return not math.isnan(self.settling_time_s)

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def step_metrics(t, y, setpoint: float, tol: float = TOLERANCE) -> StepMetrics:
    """All three Table D.2 metrics of one step trace."""
    return StepMetrics(settling_time(t, y, setpoint, tol), overshoot_pct(t, y, setpoint, tol),
                       steady_state_error(t, y, setpoint, tol))


@dataclass(frozen=True)
class Summary:
    """Mean and sample standard deviation (ddof = 1; NaN for a single trial) over trials; trials
    that never settled are left out of the means and counted in `unsettled`."""
    n: int
    unsettled: int
    settling_time_s: tuple[float, float]
    overshoot_pct: tuple[float, float]
    steady_state_error: tuple[float, float]


def _mean_sd(values: Sequence[float]) -> tuple[float, float]:
    v = np.asarray([x for x in values if not math.isnan(x)], dtype=float)
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), (float(v.std(ddof=1)) if v.size > 1 else math.nan)


def summarize(trials: Sequence[StepMetrics]) -> Summary:
    settled = [m for m in trials if m.settled]
    return Summary(
        n=len(trials), unsettled=len(trials) - len(settled),
        settling_time_s=_mean_sd([m.settling_time_s for m in settled]),
        overshoot_pct=_mean_sd([m.overshoot_pct for m in settled]),
        steady_state_error=_mean_sd([m.steady_state_error for m in settled]))


def tracking_error(y, reference) -> dict[str, float]:
    """Error statistics of readings against a reference of the same length: mean (y − ref),
    RMS and the largest absolute error."""
    y = np.asarray(y, dtype=float)
    r = np.asarray(reference, dtype=float)
    if y.shape != r.shape:
        raise ValueError("readings and reference must have the same shape")
    if y.size == 0:
        return {"mean": math.nan, "rms": math.nan, "max_abs": math.nan}
    e = y - r
    return {"mean": float(e.mean()), "rms": float(np.sqrt(np.mean(e ** 2))),
            "max_abs": float(np.abs(e).max())}
