"""The bench protocols of the regulator paper (seed appendix D.5), run against a board.

- :func:`step_test` — Table D.2: per set point and trial, vent the actuator to atmosphere (manual
  mode, release), wait until the reading has settled there, write half band 2 and the set point
  (ignored in manual mode), then switch to automatic mode — that write is the step — and record
  `duration_s` (30 s in the paper) of readings; then settling time, overshoot and steady-state
  error (``host/metrics.py``).
- :func:`profile_test` — Fig. D.6: hold 0, 34, 69, 103, 138, 172 kPa for 5 s each going up, then
  down to 0 again, then a ramp 0 → 172 → 0 kPa over 45 s, the set point re-evaluated every sampling
  interval (written whenever its ADRESH count changes) or every `ramp_update_s`.
- :func:`disturbance_test` — Fig. D.7: one regulator servoing at 103 kPa, a second one in manual
  mode on the same actuator inflates for 1 s, holds, releases for 1 s, holds; reports the plateau
  during the inflation (the paper: ≈ +10 kPa, the servo's outflow cannot match the inflow) and the
  recovery after venting (the paper: back to 103 kPa).

Time is the board's cadence (:class:`host.regulator.PressureStream`): sample k after the step is at
k × interval. The step is written right after a report is received, and the board applies it
before its next report, so the first sample after a step is at one interval; settling times are
quantised to the interval and may overestimate by up to one interval (minus the ≈ 3 ms serial
turnaround). Use a short ``interval_ms`` (≥ 3 ms per streamed regulator) for finer resolution.

Every protocol leaves its regulators vented (manual mode, release) when it ends, also on errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from host import metrics
from host.csvcell import cell
from host.errors import ExperimentError
from host.firmata import Firmata
from host.regulator import (DEFAULT_INTERVAL_MS, PAPER_HALF_BAND, Mode, PressureStream, Regulator,
                            Sample, State, describe_address)
from host.units import ASDX_030PD

#: Table D.2: set point (kPa) → ((settling s, sd), (overshoot %, sd), (steady-state error kPa, sd))
PAPER_TABLE_D2: dict[float, tuple[tuple[float, float], tuple[float, float], tuple[float, float]]] = {
    34: ((0.08, 0.04), (10.0, 6.0), (-0.0, 0.4)),
    69: ((0.09, 0.01), (12.0, 4.0), (-1.0, 0.2)),
    103: ((0.27, 0.12), (6.0, 4.0), (-1.2, 0.1)),
    138: ((0.21, 0.14), (3.0, 2.0), (-1.5, 0.1)),
    172: ((0.17, 0.00), (0.0, 0.0), (-1.8, 0.1)),
}
PAPER_SETPOINTS_KPA = tuple(PAPER_TABLE_D2)
#: Fig. D.6 hold levels (kPa), 5 s each, up then down
PAPER_PROFILE_LEVELS_KPA = (0.0, 34.0, 69.0, 103.0, 138.0, 172.0)
#: the sensor's total error band (2 % of span), the paper's accuracy figure
SENSOR_ACCURACY_KPA = 8.3

Progress = Callable[[str], None]


def paper_row(setpoint_kpa: float):
    """Table D.2 row for a set point within 1 kPa of one of the paper's, else None."""
    for sp, row in PAPER_TABLE_D2.items():
        if abs(sp - setpoint_kpa) <= 1.0:
            return row
    return None


def _quiet(_: str) -> None:
    pass


# ---------------------------------------------------------------------------------------------
# building blocks


def vent(regs: Sequence[Regulator], stream: PressureStream, *, watch: Regulator | None = None,
         timeout_s: float = 30.0, window_s: float = 0.5, spread_kpa: float | None = None,
         atmosphere_kpa: float = SENSOR_ACCURACY_KPA) -> float:
    """Put `regs` in manual release and wait until `watch`'s reading settles at atmosphere.

    Settled = over the last `window_s` the readings span at most `spread_kpa` (default one ADRESH
    count, ≈ 2 kPa) and their mean is within `atmosphere_kpa` of 0 (the sensor's zero may be off
    by up to its accuracy, ±8.3 kPa). Returns that mean.
    """
    watch = watch or regs[0]
    spread_kpa = watch.transfer.kpa_per_adresh if spread_kpa is None else spread_kpa
    for r in regs:
        r.set_mode(Mode.MANUAL)
        r.set_state(State.RELEASE)
    n = max(2, math.ceil(window_s / stream.interval_s))
    window: list[float] = []
    start = stream.tick
    limit = math.ceil(timeout_s / stream.interval_s)
    while True:
        s = stream.next()
        if s.address == watch.address:
            window.append(s.kpa)
            del window[:-n]
            if len(window) == n and max(window) - min(window) <= spread_kpa \
                    and abs(sum(window) / n) <= atmosphere_kpa:
                return sum(window) / n
        if stream.tick - max(start, 0) > limit:
            last = f"{window[-1]:.1f} kPa" if window else "no reading"
            raise ExperimentError(f"regulator {describe_address(watch.address)} did not vent to "
                                  f"atmosphere within {timeout_s:g} s (last reading {last})")


def _samples_of(samples: Sequence[Sample], address: int) -> list[Sample]:
    return [s for s in samples if s.address == address]


def _leave_vented(regs: Sequence[Regulator]) -> None:
    for r in regs:
        r.set_mode(Mode.MANUAL)
        r.set_state(State.RELEASE)


# ---------------------------------------------------------------------------------------------
# Table D.2


@dataclass
class StepTrial:
    setpoint_kpa: float
    setpoint_counts: int
    atmosphere_kpa: float
    t_s: np.ndarray          # time since the step
    kpa: np.ndarray
    counts10: np.ndarray
    metrics: metrics.StepMetrics

    def as_dict(self) -> dict:
        return {"atmosphere_kpa": self.atmosphere_kpa, **self.metrics.as_dict()}

    CSV_HEADER = ("setpoint_kpa", "trial", "setpoint_counts", "atmosphere_kpa", "settling_time_s",
                  "overshoot_pct", "steady_state_error_kpa")

    def csv_row(self, trial: int) -> tuple:
        """This trial's row (`trial` counts from 1; an unsettled trial's figures are empty: its
        overshoot, a peak before settling, is not defined either)."""
        m = self.metrics
        settled = m.settled
        return (f"{self.setpoint_kpa:g}", trial, self.setpoint_counts, f"{self.atmosphere_kpa:.2f}",
                cell(m.settling_time_s, 3), cell(m.overshoot_pct if settled else None, 2),
                cell(m.steady_state_error if settled else None, 3))


@dataclass
class StepResult:
    setpoint_kpa: float
    setpoint_counts: int
    trials: list[StepTrial]
    summary: metrics.Summary

    def as_dict(self) -> dict:
        row = paper_row(self.setpoint_kpa)
        paper = None
        if row is not None:
            paper = {"settling_time_s": list(row[0]), "overshoot_pct": list(row[1]),
                     "steady_state_error": list(row[2])}
        s = self.summary
        return {"setpoint_kpa": self.setpoint_kpa, "setpoint_counts": self.setpoint_counts,
                "setpoint_counts_kpa": ASDX_030PD.kpa_from_adresh(self.setpoint_counts),
                "trials": [t.as_dict() for t in self.trials], "unsettled": s.unsettled,
                "mean": {"settling_time_s": s.settling_time_s[0], "overshoot_pct": s.overshoot_pct[0],
                         "steady_state_error": s.steady_state_error[0]},
                "sd": {"settling_time_s": s.settling_time_s[1], "overshoot_pct": s.overshoot_pct[1],
                       "steady_state_error": s.steady_state_error[1]},
                "paper": paper}


@dataclass
class StepTestResult:
    address: int
    duration_s: float
    trials: int
    interval_ms: int
    half_band: int
    results: list[StepResult] = field(default_factory=list)

    def as_dict(self) -> dict:
        return {"address": self.address, "duration_s": self.duration_s, "trials": self.trials,
                "interval_ms": self.interval_ms, "half_band_counts": self.half_band,
                "steady_state_error_unit": "kPa", "setpoints": [r.as_dict() for r in self.results]}


def step_trial(reg: Regulator, stream: PressureStream, setpoint_kpa: float, duration_s: float, *,
               half_band: int = PAPER_HALF_BAND, pre_hold_s: float = 0.3) -> StepTrial:
    """One Table D.2 trial on a running stream (see the module docstring)."""
    counts = reg.setpoint_counts_for(setpoint_kpa)
    atmosphere = vent([reg], stream)
    # Still venting in manual mode: load the band and the set point, which the board ignores until
    # it is in automatic mode; then one write of OPERATION_MODE is the step. (Switching to auto
    # first would servo for a moment to whatever set point the previous trial left, and holding
    # "0 kPa" in auto would start the step from the sensor's zero rather than from atmosphere,
    # which differ by the sensor's offset, up to ±8.3 kPa.)
    reg.set_half_band(half_band)
    reg.set_setpoint(setpoint_kpa)
    stream.run_for(pre_hold_s)                           # the vented baseline before the step
    reg.set_mode(Mode.AUTO)                              # the step
    t0 = stream.now_s()
    samples = _samples_of(stream.run_for(duration_s), reg.address)
    t = np.array([s.t_s - t0 for s in samples])
    y = np.array([s.kpa for s in samples])
    c = np.array([s.counts10 for s in samples], dtype=int)
    return StepTrial(setpoint_kpa, counts, atmosphere, t, y, c, metrics.step_metrics(t, y, setpoint_kpa))


def step_test(firmata: Firmata, address: int, setpoints: Sequence[float] = PAPER_SETPOINTS_KPA, *,
              duration_s: float = 30.0, trials: int = 1, interval_ms: int = DEFAULT_INTERVAL_MS,
              half_band: int = PAPER_HALF_BAND, progress: Progress = _quiet,
              on_row: Callable[[tuple], None] | None = None) -> StepTestResult:
    """Table D.2 on the regulator at `address`; `on_row` gets each trial's CSV row
    (``StepTrial.csv_row``) as it ends, so a run that stops keeps the trials it finished."""
    if not (duration_s > 0 and math.isfinite(duration_s)):
        raise ValueError(f"duration must be a positive number of seconds, got {duration_s}")
    if not (isinstance(trials, int) and trials >= 1):
        raise ValueError(f"trials must be a whole number ≥ 1, got {trials!r}")
    reg = Regulator(firmata, address)
    for sp in setpoints:
        reg.setpoint_counts_for(sp)
        if sp <= 0:
            raise ValueError(f"step-test set points must be above atmosphere (> 0 kPa), got {sp:g}")
    reg.half_band_counts_for(half_band)
    reg.ensure_present()
    out = StepTestResult(address, duration_s, trials, interval_ms, half_band)
    stream = PressureStream(firmata, [address], interval_ms)
    with stream:
        try:
            for sp in setpoints:
                done = []
                for k in range(trials):
                    progress(f"set point {sp:g} kPa, trial {k + 1}/{trials}")
                    done.append(step_trial(reg, stream, sp, duration_s, half_band=half_band))
                    if on_row is not None:
                        on_row(done[-1].csv_row(k + 1))
                out.results.append(StepResult(sp, done[0].setpoint_counts, done,
                                              metrics.summarize([d.metrics for d in done])))
        finally:
            _leave_vented([reg])
    return out


# ---------------------------------------------------------------------------------------------
# Fig. D.6


@dataclass
class HoldResult:
    setpoint_kpa: float
    setpoint_counts: int
    settling_time_s: float
    mean_error_kpa: float      # reading − set point, after settling
    max_abs_error_kpa: float   # after settling

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class ProfileResult:
    address: int
    interval_ms: int
    hold_s: float
    ramp_s: float
    ramp_top_kpa: float
    holds: list[HoldResult]
    ramp_error: dict[str, float]
    t_s: np.ndarray
    reference_kpa: np.ndarray
    kpa: np.ndarray
    counts10: np.ndarray
    phase: list[str]

    def as_dict(self) -> dict:
        return {"address": self.address, "interval_ms": self.interval_ms, "hold_s": self.hold_s,
                "ramp_s": self.ramp_s, "ramp_top_kpa": self.ramp_top_kpa,
                "holds": [h.as_dict() for h in self.holds], "ramp_error_kpa": self.ramp_error}

    CSV_HEADER = ("time_s", "phase", "setpoint_kpa", "counts10", "kPa")

    @staticmethod
    def csv_row(t_s: float, phase: str, setpoint_kpa: float, counts10: int, kpa: float) -> tuple:
        return (f"{t_s:.4f}", phase, f"{setpoint_kpa:.3f}", str(int(counts10)), f"{kpa:.3f}")



def hold_band_kpa(setpoint_kpa: float, half_band: int, kpa_per_count: float) -> float:
    """Settling band used for the profile's holds: ±5 % of the set point, but never narrower than
    what the bang-bang deadband lets the reading wander, (half band + 1) ADRESH counts (a band of
    ±5 % of 0 kPa or of 34 kPa is narrower than one count)."""
    return max(metrics.TOLERANCE * abs(setpoint_kpa), (half_band + 1) * kpa_per_count)


def profile_schedule(levels: Sequence[float]) -> list[float]:
    """Up through `levels`, then back down: 0, 34, …, 172, 138, …, 0."""
    levels = list(levels)
    return levels + levels[-2::-1]


def triangle(t: float, period_s: float, top: float) -> float:
    """0 → top → 0 over `period_s`."""
    if t <= 0 or t >= period_s:
        return 0.0
    return top * (1.0 - abs(2.0 * t / period_s - 1.0))


def profile_test(firmata: Firmata, address: int, *, levels: Sequence[float] = PAPER_PROFILE_LEVELS_KPA,
                 hold_s: float = 5.0, ramp_s: float = 45.0, ramp_top_kpa: float | None = None,
                 interval_ms: int = DEFAULT_INTERVAL_MS, half_band: int = PAPER_HALF_BAND,
                 ramp_update_s: float | None = None, progress: Progress = _quiet,
                 on_row: Callable[[tuple], None] | None = None) -> ProfileResult:
    """Fig. D.6 on the regulator at `address`; `on_row` gets each sample's CSV row (``ProfileResult``)
    as it arrives, so a run that fails keeps what it measured."""
    reg = Regulator(firmata, address)
    top = max(levels) if ramp_top_kpa is None else ramp_top_kpa
    for level in list(levels) + [top]:
        reg.setpoint_counts_for(level)
    if not (hold_s > 0 and ramp_s > 0):
        raise ValueError("hold and ramp durations must be positive")
    reg.ensure_present()
    t_all: list[float] = []
    ref_all: list[float] = []
    y_all: list[float] = []
    c_all: list[int] = []
    phase_all: list[str] = []
    holds: list[HoldResult] = []

    def record(t: float, ref: float, s: Sample, phase: str) -> None:
        t_all.append(t)
        ref_all.append(ref)
        y_all.append(s.kpa)
        c_all.append(s.counts10)
        phase_all.append(phase)
        if on_row is not None:
            on_row(ProfileResult.csv_row(t, phase, ref, s.counts10, s.kpa))
    stream = PressureStream(firmata, [address], interval_ms)
    with stream:
        try:
            vent([reg], stream)
            reg.set_half_band(half_band)
            reg.set_setpoint(0.0)
            reg.set_mode(Mode.AUTO)
            start = stream.now_s()
            for i, level in enumerate(profile_schedule(levels)):
                progress(f"hold {level:g} kPa")
                counts = reg.set_setpoint(level)
                t0 = stream.now_s()
                samples = []
                for s in stream.iter_for(hold_s):
                    if s.address == address:
                        samples.append(s)
                        record(s.t_s - start, level, s, f"hold{i}")
                t = np.array([s.t_s - t0 for s in samples])
                y = np.array([s.kpa for s in samples])
                band = hold_band_kpa(level, half_band, reg.transfer.kpa_per_adresh)
                ts = metrics.settling_time(t, y, level, band=band)
                if math.isnan(ts):
                    mean_e = max_e = math.nan
                else:
                    after = y[t >= ts] - level
                    mean_e, max_e = float(after.mean()), float(np.abs(after).max())
                holds.append(HoldResult(level, counts, ts, mean_e, max_e))
            progress(f"ramp 0 → {top:g} → 0 kPa over {ramp_s:g} s")
            t_ramp0 = stream.now_s()
            last_update = -math.inf
            ramp_t: list[float] = []
            ramp_ref: list[float] = []
            ramp_y: list[float] = []
            current = None
            while True:
                tr = stream.now_s() - t_ramp0
                if ramp_update_s is None or tr - last_update >= ramp_update_s - 1e-9:
                    target = triangle(tr, ramp_s, top)
                    counts = reg.setpoint_counts_for(target)
                    if counts != current:
                        reg.set_setpoint(target)
                        current = counts
                    last_update = tr
                if tr >= ramp_s:
                    break
                s = stream.next()
                if s.address != address:
                    continue
                t_s = s.t_s - t_ramp0
                ref = triangle(t_s, ramp_s, top)
                ramp_t.append(t_s)
                ramp_ref.append(ref)
                ramp_y.append(s.kpa)
                record(s.t_s - start, ref, s, "ramp")
        finally:
            _leave_vented([reg])
    ramp_error = metrics.tracking_error(ramp_y, ramp_ref)
    return ProfileResult(address, interval_ms, hold_s, ramp_s, top, holds, ramp_error,
                         np.array(t_all), np.array(ref_all), np.array(y_all), np.array(c_all, dtype=int),
                         phase_all)


# ---------------------------------------------------------------------------------------------
# Fig. D.7


@dataclass
class DisturbanceResult:
    servo: int
    manual: int
    setpoint_kpa: float
    interval_ms: int
    pulse_s: float
    baseline_error_kpa: float        # mean(reading − set point) before the first pulse
    inflate_plateau_kpa: float       # mean(reading − set point) over the second half of the inflation
    inflate_peak_kpa: float          # max(reading − set point) from inflation start to release start
    inflate_recovery_s: float        # from the end of the inflation until settled within ±5 %
    release_dip_kpa: float           # min(reading − set point) from the release start on
    release_plateau_kpa: float       # mean(reading − set point) over the second half of the release
    release_recovery_s: float        # from the start of the release until settled within ±5 %
    final_error_kpa: float           # mean(reading − set point) over the last second
    t_s: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    kpa: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    manual_kpa: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    phase: list[str] = field(repr=False, default_factory=list)

    def as_dict(self) -> dict:
        keys = ("servo", "manual", "setpoint_kpa", "interval_ms", "pulse_s", "baseline_error_kpa",
                "inflate_plateau_kpa", "inflate_peak_kpa", "inflate_recovery_s", "release_dip_kpa",
                "release_plateau_kpa", "release_recovery_s", "final_error_kpa")
        return {k: getattr(self, k) for k in keys}

    CSV_HEADER = ("time_s", "phase", "servo_kPa", "manual_kPa")

    @staticmethod
    def csv_row(t_s: float, phase: str, kpa: float, manual_kpa: float) -> tuple:
        return (f"{t_s:.4f}", phase, f"{kpa:.3f}", f"{manual_kpa:.3f}")



def disturbance_test(firmata: Firmata, servo: int, manual: int, *, setpoint_kpa: float = 103.0,
                     interval_ms: int = DEFAULT_INTERVAL_MS, settle_s: float = 3.0, pulse_s: float = 1.0,
                     recover_s: float = 2.0, half_band: int = PAPER_HALF_BAND,
                     progress: Progress = _quiet, on_row: Callable[[tuple], None] | None = None
                     ) -> DisturbanceResult:
    """Fig. D.7: `servo` holds `setpoint_kpa`; `manual` (same actuator) inflates, then vents.
    `on_row` gets each servo sample's CSV row (``DisturbanceResult``) as it arrives."""
    if servo == manual:
        raise ValueError("the servo and the manual regulator must be two different addresses")
    rs, rm = Regulator(firmata, servo), Regulator(firmata, manual)
    rs.setpoint_counts_for(setpoint_kpa)
    if setpoint_kpa <= 0:
        raise ValueError(f"the servo set point must be above atmosphere, got {setpoint_kpa:g} kPa")
    rs.ensure_present()
    rm.ensure_present()
    phases: list[tuple[str, float, State | None]] = [
        ("settle", settle_s, None), ("inflate", pulse_s, State.INFLATE), ("hold1", recover_s, State.HOLD),
        ("release", pulse_s, State.RELEASE), ("hold2", recover_s, State.HOLD)]
    t_list: list[float] = []
    y_list: list[float] = []
    m_list: list[float] = []
    ph_list: list[str] = []
    starts: dict[str, float] = {}
    stream = PressureStream(firmata, [servo, manual], interval_ms)
    with stream:
        try:
            vent([rs, rm], stream, watch=rs)
            rm.set_state(State.HOLD)
            rs.set_half_band(half_band)
            rs.set_setpoint(0.0)
            rs.set_mode(Mode.AUTO)
            rs.set_setpoint(setpoint_kpa)
            t0 = stream.now_s()
            last_manual = math.nan
            for name, dur, state in phases:
                progress(f"{name} ({dur:g} s)")
                if state is not None:
                    rm.set_state(state)
                starts[name] = stream.now_s() - t0
                for s in stream.iter_for(dur):
                    if s.address == manual:
                        last_manual = s.kpa
                        continue
                    t_list.append(s.t_s - t0)
                    y_list.append(s.kpa)
                    m_list.append(last_manual)
                    ph_list.append(name)
                    if on_row is not None:
                        on_row(DisturbanceResult.csv_row(s.t_s - t0, name, s.kpa, last_manual))
        finally:
            _leave_vented([rs, rm])
    t = np.array(t_list)
    e = np.array(y_list) - setpoint_kpa
    end = t[-1] if t.size else 0.0

    def window(a: float, b: float) -> np.ndarray:
        return (t >= a - 1e-9) & (t < b - 1e-9)

    def mean_of(mask: np.ndarray) -> float:
        return float(e[mask].mean()) if mask.any() else math.nan

    ti, th1, tr, th2 = starts["inflate"], starts["hold1"], starts["release"], starts["hold2"]
    band = metrics.TOLERANCE * setpoint_kpa

    def recovery(from_t: float, to_t: float) -> float:
        m = window(from_t, to_t)
        ts = metrics.settling_time(t[m] - from_t, e[m] + setpoint_kpa, setpoint_kpa, band=band)
        return ts

    return DisturbanceResult(
        servo, manual, setpoint_kpa, interval_ms, pulse_s,
        baseline_error_kpa=mean_of(window(max(0.0, ti - 1.0), ti)),
        inflate_plateau_kpa=mean_of(window(ti + pulse_s / 2, th1)),
        inflate_peak_kpa=float(e[window(ti, tr)].max()) if window(ti, tr).any() else math.nan,
        inflate_recovery_s=recovery(th1, tr),
        release_dip_kpa=float(e[window(tr, end + 1)].min()) if window(tr, end + 1).any() else math.nan,
        release_plateau_kpa=mean_of(window(tr + pulse_s / 2, th2)),
        release_recovery_s=recovery(tr, end + 1),
        final_error_kpa=mean_of(window(end - 1.0 + 1e-9, end + 1)),
        t_s=t, kpa=e + setpoint_kpa, manual_kpa=np.array(m_list), phase=ph_list)
