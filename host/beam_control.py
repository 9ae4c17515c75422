"""Closed- and open-loop runs of the SMA soft beam (seed sects. 4.8, 4.9).

The PID of 4.8, at 10 Hz::

    u = kp·e + ki·∫e dt + kd·de/dt,     e = θ_ref − θ  (degrees),  t in seconds,  u in PWM counts

- one side at a time: u > 0 drives coil A (pin 5, towards +θ) with PWM = min(round(u), max PWM) and
  coil B at 0; u < 0 drives coil B with −u; u = 0 leaves both off (:func:`split_command`);
- saturation at ±max PWM (255, or a lower cap that keeps the coils from overheating) with
  anti-windup by *conditional integration* (clamping): the integral is not advanced on a step where
  the unsaturated output is beyond the limit and the error would push it further out; it resumes as
  soon as the error changes sign or the output comes back inside. (Back-calculation is not used.)
- the derivative is that of the error, taken over the frame's cadence interval (0 on the first
  frame of a signal, so a run does not start with a derivative kick from an old error);
- the controller state is reset at the start of each reference signal.

Timing: each frame of :class:`host.beam.BeamSensor` (both gauges, every 100 ms of the board's
cadence) is one control step; θ comes from the calibration (eq. 4.1), the PWM write follows the
frame at once. t = 0 is the first frame of a run. Nothing sleeps.

Faults: if the ADS1115 NACKs, stops reporting, loses its configuration, or a gauge input reads the
converter's full scale (a clipped code: an open gauge wire, an unwired reference) during a run, both SMA
drivers are set to 0 and :class:`ControlStopped` is raised with one line saying so (or saying that
the board did not confirm it: a hung or rebooting board may still drive a coil). Both drivers are
also set to 0 when a run ends, however it ends.
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import asdict, dataclass, field
from typing import Callable, Sequence

import numpy as np

from host import metrics
from host.ads1115 import StaleConversion
from host.beam import (PWM_MAX, SAFE_MAX_PWM, BeamSensor, ClippedReading, SMADrivers, check_angle, check_pwm,
                       parse_coil)
from host.beam_calibration import Calibration
from host.beam_references import Program, ReferenceSignal, single
from host.csvcell import cell
from host.errors import FirmataError, HostError, NoDevice, PortError
from host.firmata import Firmata

#: settling bands. The thesis gives none. Open loop, to within ±5 % of the final angle (the regulator
#: paper's band, host/metrics.py). Closed loop, to within ±10 % of the step: Fig. 4.10 (from which 4.9
#: reads 4.5-7.5 s) shows an 11-point moving average of three trials with a 95 % band several degrees
#: wide, and the SMA's activation threshold with the pads' stick-slip leaves a limit cycle of about a
#: degree around the target that ±5 % (±1.5° at 30°) would never admit for good. Never narrower than
#: SETTLING_FLOOR_DEG (it keeps gauge noise on small steps out of the band).
OPEN_LOOP_BAND_FRACTION = metrics.TOLERANCE
CLOSED_LOOP_BAND_FRACTION = 0.10
SETTLING_FLOOR_DEG = 1.0
#: open loop: the final angle is the mean over the last tenth of the run, at least this long
FINAL_WINDOW_S = 5.0


class ControlStopped(HostError):
    """A run stopped because the angle could no longer be measured; the coils were switched off."""


@dataclass(frozen=True)
class Gains:
    kp: float
    ki: float
    kd: float

    def __post_init__(self):
        for k in ("kp", "ki", "kd"):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{k} must be a finite number ≥ 0, got {v!r}")

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


#: the optimal gains of sect. 4.8, per beam
PAPER_GAINS = {
    "prismatic": Gains(20.0, 0.4, 0.1),
    "nonprismatic": Gains(15.0, 0.4, 0.1),
    "nonhomogeneous": Gains(20.0, 0.1, 0.8),
}


class PID:
    """u = kp·e + ki·∫e dt + kd·de/dt, saturated at ±`limit`, conditional-integration anti-windup."""

    def __init__(self, gains: Gains, limit: float = PWM_MAX):
        if not (limit > 0 and math.isfinite(limit)):
            raise ValueError(f"PID output limit must be positive, got {limit!r}")
        self.gains = gains
        self.limit = float(limit)
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0          # ∫e dt, degree-seconds
        self.prev_error: float | None = None
        self.unsaturated = 0.0       # the last output before saturation
        self.saturated = False

    def update(self, error: float, dt: float) -> float:
        """One step: the saturated output for `error` (degrees) `dt` seconds after the last one."""
        g = self.gains
        if self.prev_error is None or dt <= 0:
            deriv = 0.0
        else:
            deriv = (error - self.prev_error) / dt
        self.prev_error = error
        candidate = self.integral + (error * dt if dt > 0 else 0.0)
        u = g.kp * error + g.ki * candidate + g.kd * deriv
        if abs(u) > self.limit and error * u > 0:
            # saturated and the error pushes further out: hold the integral (conditional integration)
            u = g.kp * error + g.ki * self.integral + g.kd * deriv
        else:
            self.integral = candidate
        self.unsaturated = u
        self.saturated = abs(u) > self.limit
        return max(-self.limit, min(self.limit, u))


def split_command(u: float, max_pwm: int = PWM_MAX) -> tuple[int, int]:
    """Signed command → (PWM coil A, PWM coil B), one side at a time, capped at `max_pwm`."""
    check_pwm(max_pwm, "max PWM")
    if not math.isfinite(u):
        return 0, 0
    p = min(int(round(abs(u))), max_pwm)
    return (p, 0) if u > 0 else (0, p)


# ---------------------------------------------------------------------------------------------
# traces


@dataclass
class Trace:
    """One run, a row per control frame."""
    t_s: list[float] = field(default_factory=list)
    phase: list[str] = field(default_factory=list)
    reference_deg: list[float] = field(default_factory=list)   # NaN where there is none (off, open loop)
    angle_deg: list[float] = field(default_factory=list)       # NaN without a calibration
    v1: list[float] = field(default_factory=list)
    v2: list[float] = field(default_factory=list)
    u: list[float] = field(default_factory=list)               # controller output (NaN in open loop/off)
    pwm_a: list[int] = field(default_factory=list)
    pwm_b: list[int] = field(default_factory=list)
    #: gets each row's CSV form as it is recorded (a run that fails keeps what it recorded)
    on_row: Callable[[tuple], None] | None = field(default=None, repr=False, compare=False)

    CSV_HEADER = ("time_s", "phase", "reference_deg", "angle_deg", "v1", "v2", "u", "pwm_a", "pwm_b")

    def append(self, t, phase, ref, angle, v1, v2, u, a, b) -> None:
        self.t_s.append(t)
        self.phase.append(phase)
        self.reference_deg.append(ref)
        self.angle_deg.append(angle)
        self.v1.append(v1)
        self.v2.append(v2)
        self.u.append(u)
        self.pwm_a.append(a)
        self.pwm_b.append(b)
        if self.on_row is not None:
            self.on_row(self.csv_row(len(self) - 1))

    def __len__(self) -> int:
        return len(self.t_s)

    def array(self, name: str) -> np.ndarray:
        return np.asarray(getattr(self, name), dtype=float)

    def phase_indices(self) -> list[tuple[str, int, int]]:
        """(name, first, end) of each run of equal phase names, in order."""
        out: list[tuple[str, int, int]] = []
        for i, p in enumerate(self.phase):
            if out and out[-1][0] == p and out[-1][2] == i:
                out[-1] = (p, out[-1][1], i + 1)
            else:
                out.append((p, i, i + 1))
        return out

    def csv_row(self, i: int) -> tuple:
        return (f"{self.t_s[i]:.3f}", self.phase[i], cell(self.reference_deg[i], 3), cell(self.angle_deg[i], 3),
                f"{self.v1[i]:.6f}", f"{self.v2[i]:.6f}", cell(self.u[i], 3), self.pwm_a[i], self.pwm_b[i])


    def power_summary(self) -> dict[str, float]:
        """Mean PWM per coil (the host cannot tell the current: that depends on the driver's
        shunt and on the coil, neither of which it can see)."""
        a, b = self.array("pwm_a"), self.array("pwm_b")
        if a.size == 0:
            return {"mean_pwm_a": math.nan, "mean_pwm_b": math.nan}
        return {"mean_pwm_a": float(a.mean()), "mean_pwm_b": float(b.mean())}


# ---------------------------------------------------------------------------------------------
# running


def _faulted(exc: BaseException, drivers: SMADrivers) -> ControlStopped:
    ok = drivers.safe_off()
    what = "both SMA drivers set to 0" if ok else "could not reach the SMA drivers to switch them off"
    text = " ".join(str(exc).split())
    return ControlStopped(f"{text}: {what}, control stopped")


def _frames(firmata: Firmata, sensor: BeamSensor, drivers: SMADrivers, duration_s: float,
            step: Callable[[float, float, float], None]) -> None:
    """Check the ADS1115, then call `step(t, v1, v2)` for every frame from t = 0 to `duration_s`, then
    switch the coils off. Sensor failures (also a missing ADS1115 at the start) become
    :class:`ControlStopped` after both coils are set to 0."""
    try:
        sensor.ensure_present()
        with sensor.stream() as stream:
            for t, frame in stream.timed_frames(duration_s):
                sensor.check_frame(frame)
                step(t, frame.volts[0], frame.volts[1])
    except (NoDevice, StaleConversion, ClippedReading, FirmataError, PortError) as exc:
        # (a vanished port too: the seed's Uno runs on its own 12 V supply, sect. 4.5.2, so it keeps
        # driving its last PWM when the USB cable goes)
        raise _faulted(exc, drivers) from exc
    finally:
        drivers.safe_off()


def _check_inputs(sensor: BeamSensor, calibration: Calibration | None) -> None:
    """Eq. 4.1's coefficients hold for the voltages they were fitted to (``host.beam.GAUGE_INPUTS``), on
    the converter they were read from."""
    if calibration is None:
        return
    if sensor.inputs != calibration.inputs:
        raise ValueError(f"the calibration was made with {calibration.inputs} gauge inputs; the sensor reads "
                         f"{sensor.inputs} ones")
    if sensor.adc.address != calibration.address:
        raise ValueError(f"the calibration was made on the ADS1115 at 0x{calibration.address:02X}; the sensor "
                         f"reads the one at 0x{sensor.adc.address:02X}")


def _program_locator(program: Program):
    bounds = list(itertools.accumulate(p.duration_s for p in program.phases))

    def at(t: float) -> tuple[int, float]:
        i = bisect.bisect_right(bounds, t + 1e-9)
        i = min(i, len(program.phases) - 1)
        start = bounds[i - 1] if i > 0 else 0.0
        return i, t - start
    return at


def check_program(program: Program) -> None:
    """Refuse a program whose reference leaves ±60° (before anything is sent)."""
    for s in program.signals:
        lo, hi = s.extremes_deg
        check_angle(lo if abs(lo) > abs(hi) else hi, f"reference {s.name!r} angle")


def run_closed_loop(firmata: Firmata, calibration: Calibration, program: Program | ReferenceSignal,
                    gains: Gains, *, max_pwm: int = SAFE_MAX_PWM, sensor: BeamSensor | None = None,
                    progress: Callable[[str], None] = lambda s: None,
                    on_row: Callable[[tuple], None] | None = None) -> Trace:
    """Run `program` (or one signal) under the PID; returns the trace (`on_row`: see ``Trace``)."""
    if isinstance(program, ReferenceSignal):
        program = single(program)
    check_program(program)
    check_pwm(max_pwm, "max PWM")
    sensor = sensor or BeamSensor(firmata, address=calibration.address, inputs=calibration.inputs)
    _check_inputs(sensor, calibration)
    drivers = SMADrivers(firmata, max_pwm=max_pwm)
    drivers.setup()
    pid = PID(gains, limit=max_pwm)
    locate = _program_locator(program)
    trace = Trace(on_row=on_row)
    state = {"phase": -1, "t": 0.0}

    def step(t: float, v1: float, v2: float) -> None:
        i, tp = locate(t)
        ph = program.phases[i]
        angle = calibration.angle_deg(v1, v2)
        if i != state["phase"]:
            state["phase"] = i
            pid.reset()
            progress(f"{ph.name} ({ph.duration_s:g} s)")
        if ph.signal is None:
            drivers.off()
            trace.append(t, ph.name, math.nan, angle, v1, v2, math.nan, 0, 0)
        else:
            ref = ph.signal(tp)
            dt = t - state["t"] if pid.prev_error is not None else 0.0
            u = pid.update(ref - angle, dt)
            a, b = drivers.drive(*split_command(u, max_pwm))
            trace.append(t, ph.name, ref, angle, v1, v2, u, a, b)
        state["t"] = t

    _frames(firmata, sensor, drivers, program.duration_s, step)
    return trace


def run_open_loop(firmata: Firmata, coil: str, pwm: int, duration_s: float, *, ramp: bool = False,
                  calibration: Calibration | None = None, sensor: BeamSensor | None = None,
                  max_pwm: int = SAFE_MAX_PWM, on_row: Callable[[tuple], None] | None = None) -> Trace:
    """4.9's open-loop tests: `pwm` on one coil for `duration_s` (a step at t = 0), or with `ramp`
    a PWM growing linearly from 0 to `pwm` over `duration_s`, updated at every frame (10 Hz)."""
    coil = parse_coil(coil)
    check_pwm(pwm)
    check_pwm(max_pwm, "max PWM")
    if pwm > max_pwm:
        raise ValueError(f"PWM {pwm} is above the cap of {max_pwm}")
    if not (duration_s > 0 and math.isfinite(duration_s)):
        raise ValueError(f"duration must be a positive number of seconds, got {duration_s!r}")
    sensor = sensor or (BeamSensor(firmata) if calibration is None
                        else BeamSensor(firmata, address=calibration.address, inputs=calibration.inputs))
    _check_inputs(sensor, calibration)
    drivers = SMADrivers(firmata, max_pwm=max_pwm)
    drivers.setup()
    trace = Trace(on_row=on_row)
    name = "ramp" if ramp else "step"

    def step(t: float, v1: float, v2: float) -> None:
        p = int(round(pwm * min(1.0, t / duration_s))) if ramp else pwm
        a, b = drivers.drive_coil(coil, p)
        angle = calibration.angle_deg(v1, v2) if calibration is not None else math.nan
        trace.append(t, name, math.nan, angle, v1, v2, math.nan, a, b)

    _frames(firmata, sensor, drivers, duration_s, step)
    return trace


# ---------------------------------------------------------------------------------------------
# metrics


def settling_band(target_deg: float, fraction: float = CLOSED_LOOP_BAND_FRACTION) -> float:
    return max(fraction * abs(target_deg), SETTLING_FLOOR_DEG)


@dataclass(frozen=True)
class StepReport:
    target_deg: float
    settling_time_s: float        # NaN: never settled
    overshoot_pct: float          # beyond the target, in the step's direction, % of the step
    steady_state_error_deg: float  # target − mean angle after settling

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def step_report(t: Sequence[float], angle: Sequence[float], target_deg: float,
                band_deg: float | None = None) -> StepReport:
    """Settling time, overshoot and steady-state error of a step from 0° to `target_deg`
    (host/metrics.py's definitions, within ±`band_deg`, default :func:`settling_band`; mirrored
    for negative steps)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(angle, dtype=float)
    sign = -1.0 if target_deg < 0 else 1.0
    sp = sign * target_deg
    band = settling_band(target_deg) if band_deg is None else float(band_deg)
    ts = metrics.settling_time(t, sign * y, sp, band=band)
    ov = metrics.overshoot_pct(t, sign * y, sp, band=band) if sp else math.nan
    sse = metrics.steady_state_error(t, sign * y, sp, band=band)
    return StepReport(float(target_deg), ts, ov, sign * sse if math.isfinite(sse) else math.nan)


@dataclass(frozen=True)
class OpenLoopReport:
    final_angle_deg: float
    settling_time_s: float       # to within the open-loop band of the final angle, and staying
    peak_angle_deg: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def open_loop_report(t: Sequence[float], angle: Sequence[float], band_deg: float | None = None) -> OpenLoopReport:
    """Final angle (mean of the last tenth, at least :data:`FINAL_WINDOW_S`), settling time to
    within ±`band_deg` of it (default ±5 % of the final angle, at least 1°), largest angle."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(angle, dtype=float)
    if y.size == 0 or np.isnan(y).all():
        return OpenLoopReport(math.nan, math.nan, math.nan)
    window = max(FINAL_WINDOW_S, 0.1 * (t[-1] - t[0]))
    final = float(y[t >= t[-1] - window].mean())
    band = settling_band(final, OPEN_LOOP_BAND_FRACTION) if band_deg is None else band_deg
    ts = metrics.settling_time(t, y, final, band=band)
    peak = float(y[np.argmax(np.abs(y))])
    return OpenLoopReport(final, ts, peak)


#: open-loop ramp: the beam has begun to move once it is this far from where it started (degrees)
ONSET_DEG = 1.0


@dataclass(frozen=True)
class RampReport:
    end_angle_deg: float          # the last frame's angle
    peak_angle_deg: float
    onset_s: float                # first frame ONSET_DEG from the start (NaN: it never moved)
    onset_pwm: float              # the PWM then: where the coil's activation threshold lies

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def open_loop_ramp_report(trace: Trace) -> RampReport:
    """4.9's open-loop ramp: a PWM ramp moves nothing until the coil passes its activation
    threshold (the reason the thesis gives for its ramps tracking worse than its steps), so the
    ramp's figures are where the angle ended, its largest value, and when (at which PWM) the
    beam began to move."""
    t, y = trace.array("t_s"), trace.array("angle_deg")
    if y.size == 0 or np.isnan(y).all():
        return RampReport(math.nan, math.nan, math.nan, math.nan)
    moved = np.flatnonzero(np.abs(y - y[0]) >= ONSET_DEG)
    pwm = trace.array("pwm_a") + trace.array("pwm_b")          # one coil at a time
    onset_s, onset_pwm = (float(t[moved[0]]), float(pwm[moved[0]])) if moved.size else (math.nan, math.nan)
    return RampReport(float(y[-1]), float(y[np.argmax(np.abs(y))]), onset_s, onset_pwm)


def tracking_report(trace: Trace) -> dict[str, float]:
    """Angle minus reference over the frames that have a reference (host/metrics.py)."""
    ref = trace.array("reference_deg")
    ang = trace.array("angle_deg")
    m = ~np.isnan(ref)
    return metrics.tracking_error(ang[m], ref[m])
