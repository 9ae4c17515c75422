"""Control of skin-wrapped continuum segments (seed 7.4.2, 7.4.3): feedforward (eqs. 7.5–7.7), PD
feedback (eq. 7.8), and the two combined; one controller per segment on the two-segment robot.

Feedforward. For a desired state (κx,d, κy,d) the actuator forces are (7.7)

    κy,d > 0: F1 = 0, F3 = κy,d·Kb/r          κy,d < 0: F1 = −κy,d·Kb/r, F3 = 0
    κx,d > 0: F2 = 0, F4 = κx,d·Kb/r          κx,d < 0: F2 = −κx,d·Kb/r, F4 = 0

at the actuator lengths of eq. 7.6 (l_a,1 = l_seg(1 + κy,d r), l_a,2 = l_seg(1 + κx,d r),
l_a,3 = l_seg(1 − κy,d r), l_a,4 = l_seg(1 − κx,d r)), and each pressure follows from eq. 7.3 by
eq. 7.5: p_i = (F_i − b0 − b2 l − b4 l²)/(b1 + b3 l). An actuator asked for no force (F = 0, also
both actuators of an axis whose κd is exactly 0) is set to 0 psi rather than to eq. 7.5's
zero-force pressure; an eq. 7.5 pressure below 0 is 0. Kb is given (the generalized model,
60 kN·mm² in 7.4.2) or learned (``host/skin_learning.py``).

Feedback (7.8), incremental, with e = κd − κ per axis:

    κy,d > 0: p1 = 0, p3 += kp·e + kd·ė        κy,d < 0: p1 −= kp·e + kd·ė, p3 = 0
    κx,d > 0: p2 = 0, p4 += kp·e + kd·ė        κx,d < 0: p2 −= kp·e + kd·ė, p4 = 0

kp = 0.75 psi per m⁻¹ and kd = 0.005 psi·s per m⁻¹, at 10 Hz. The thesis prints the derivative
term as kd·(κd − κ)/Δt; a PD's derivative is that of the error, ė = (e_k − e_k−1)/Δt, which is
used here (with kd = 0.005 either reading changes the step by < 7 %). When κd changes sign on an
axis, the side that takes over starts from 0 and ė restarts.

Combined: p = p_ff + Δp, with Δp accumulated by eq. 7.8 on top of the feedforward pressures.

Limits: every pressure is clamped to [0, `max_psi`] (25 psi by default, the top of the actuators'
characterization, ``host/skin.py``); the feedback accumulator is held so that p_ff + Δp stays inside
(no wind-up). A desired state beyond reach therefore saturates the pressures at the limit; each
frame records which actuators were clamped high and the run reports it. Feedforward also finds a
state out of reach where eq. 7.6 makes an actuator so short that eq. 7.3 no longer gains force with
pressure (b1 + b3·l <= 0; with the lab's fits near 75-80 mm, κd·r ≈ 0.2) or no longer than 0
(κd·r >= 1): eq. 7.5 would there give a negative pressure (0 psi, a vented actuator, for the
largest curvatures) or none; that actuator is set to the limit and counts as clamped.

Timing: one control step per frame of the skin stream (every 100 ms of the board's cadence, 96 ms
with two skins' sensors; ``host/capsensor.py``); dt is the frames' cadence difference. Set points
go out through the stream's write queue, at most two per 10 ms slot. Nothing sleeps.

Faults: boards are read with `on_missing="report"`. A board that stops answering is named once
("vertical sensor 2 of skin 1 (capacitive board at I2C address 21 (0x15)) stopped answering at
t = 3.20 s; continuing without it"), the estimator falls back to the remaining sensors where eq. 6.2
allows; when it cannot (no usable sensor on an axis), or the board stops sampling, every actuator is
vented and :class:`ControlStopped` is raised with one line saying why. Every actuator is vented when
a run ends, however it ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from host import metrics
from host.csvcell import cell
from host.firmata import Firmata
from host.skin import MAX_PSI, MIN_PSI, REGULATOR_MAX_PSI, ControlStopped, Skin, instruments_of, venting
from host.skin_calibration import ActuatorFit, SkinCalibration, skin_stream
from host.skin_estimation import EstimationError, Estimator, State
from host.skin_learning import Commander, actuator_length_eq_7_6, frame_lengths
from host.skin_references import Reference

#: eq. 7.8's gains (7.4.2: tuned in simulation, Fig. 7.6, kept for every material)
KP = 0.75
KD = 0.005
CONTROL_HZ = 10.0
CONTROLLERS = ("feedforward", "feedback", "combined")
#: settling band: within 10 % of the step's curvature, never narrower than this (1/m)
SETTLING_FLOOR_PER_M = 0.3
SETTLING_FRACTION = 0.10


# ---------------------------------------------------------------------------------------------
# the equations


#: a desired curvature this close to 0 is 0 (a reference's cos(π/2)·κ is ~1e-16 κ): eq. 7.7 would
#: otherwise ask an actuator for a vanishing force, which eq. 7.5 turns into the ~7 psi at which
#: eq. 7.3's fit starts to pull (8.5.2's "quick jump to approximately 6-7 psi")
KAPPA_ZERO_PER_M = 1e-9


def feedforward_forces(kxd: float, kyd: float, kb: float, r: float) -> tuple[float, float, float, float]:
    """Eq. 7.7: (F1, F2, F3, F4) in N for Kb in N·m², r in m, κ in 1/m."""
    if -KAPPA_ZERO_PER_M < kxd < KAPPA_ZERO_PER_M:
        kxd = 0.0
    if -KAPPA_ZERO_PER_M < kyd < KAPPA_ZERO_PER_M:
        kyd = 0.0
    f1 = -kyd * kb / r if kyd < 0 else 0.0
    f3 = kyd * kb / r if kyd > 0 else 0.0
    f2 = -kxd * kb / r if kxd < 0 else 0.0
    f4 = kxd * kb / r if kxd > 0 else 0.0
    return f1, f2, f3, f4


def actuator_lengths(kxd: float, kyd: float, l_seg: float, r: float) -> tuple[float, float, float, float]:
    """Eq. 7.6 (m)."""
    return tuple(actuator_length_eq_7_6(i, kxd, kyd, l_seg, r) for i in (1, 2, 3, 4))  # type: ignore


def feedforward_pressures(kxd: float, kyd: float, kb: float, r: float, l_seg: float,
                          fits: Sequence[ActuatorFit]) -> list[float]:
    """Eqs. 7.5–7.7: the unclamped pressures (psi) of actuators 1–4 (0 where no force is wanted,
    ``math.inf`` where no pressure gives the force: see the module docstring's Limits)."""
    forces = feedforward_forces(kxd, kyd, kb, r)
    lengths = actuator_lengths(kxd, kyd, l_seg, r)
    out = []
    for f, length, fit in zip(forces, lengths, fits):
        if f <= 0:
            out.append(0.0)
            continue
        l_mm = length * 1e3
        b1, b3 = fit.b[1], fit.b[3]
        p = fit.pressure_psi(f, l_mm)
        if length <= 0.0 or not b1 + b3 * l_mm > 0.0 or not math.isfinite(p):
            # eq. 7.6 asks for an actuator no longer than 0, or one so short that eq. 7.3 no longer
            # gains force with pressure (b1 + b3·l <= 0: beyond the shortest length the actuator
            # was characterized at, where eq. 7.5's pressure turns negative): out of reach
            out.append(math.inf)
            continue
        out.append(max(0.0, p))
    return out


def clamp(p: float, lo: float, hi: float) -> tuple[float, bool]:
    """`p` inside [lo, hi], and whether it was clamped at the top."""
    if p > hi:
        return hi, True
    return max(lo, p), False


#: per axis: (actuator for κd < 0, actuator for κd > 0), 1-based (eq. 7.7, 7.8)
AXIS_ACTUATORS = {"y": (1, 3), "x": (2, 4)}


class PD:
    """Eq. 7.8, incremental, one segment (module docstring)."""

    def __init__(self, kp: float = KP, kd: float = KD):
        for name, v in (("kp", kp), ("kd", kd)):
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number ≥ 0, got {v!r}")
        self.kp, self.kd = float(kp), float(kd)
        self.reset()

    def reset(self) -> None:
        self.dp = [0.0, 0.0, 0.0, 0.0]
        self.prev: dict[str, float | None] = {"x": None, "y": None}
        self.branch = {"x": 0, "y": 0}

    def update(self, kxd: float, kyd: float, kx: float, ky: float, dt: float,
               base: Sequence[float] = (0.0, 0.0, 0.0, 0.0), lo: float = MIN_PSI,
               hi: float = MAX_PSI) -> list[float]:
        """One step: the pressures (psi) base + Δp, clamped to [lo, hi] with Δp held inside."""
        for axis, kd_, k_ in (("y", kyd, ky), ("x", kxd, kx)):
            neg, pos = (j - 1 for j in AXIS_ACTUATORS[axis])
            e = kd_ - k_
            sign = (kd_ > 0) - (kd_ < 0)
            if sign != self.branch[axis]:
                self.branch[axis] = sign
                self.prev[axis] = None
                self.dp[neg] = self.dp[pos] = 0.0
            prev = self.prev[axis]
            de = 0.0 if prev is None or dt <= 0 else (e - prev) / dt
            self.prev[axis] = e
            u = self.kp * e + self.kd * de
            if sign > 0:
                self.dp[neg] = 0.0
                self.dp[pos] += u
            elif sign < 0:
                self.dp[pos] = 0.0
                self.dp[neg] -= u
            else:
                self.dp[neg] = self.dp[pos] = 0.0
        out = []
        for j in range(4):
            # anti-windup: keep base + Δp inside the limits
            self.dp[j] = min(max(self.dp[j], lo - base[j]), hi - base[j])
            out.append(base[j] + self.dp[j])
        return out


# ---------------------------------------------------------------------------------------------
# one segment


@dataclass
class SegmentController:
    """The controller of one segment (its skin, calibration and reference)."""
    skin: Skin
    mode: str
    reference: Reference
    kb_n_m2: float | None = None
    max_psi: float = MAX_PSI
    kp: float = KP
    kd: float = KD

    def __post_init__(self):
        if self.mode not in CONTROLLERS:
            raise ValueError(f"unknown controller {self.mode!r}; one of {', '.join(CONTROLLERS)}")
        if self.skin.calibration is None:
            raise ValueError(f"skin {self.skin.number} has no calibration")
        if self.mode != "feedback":
            kb = self.kb_n_m2 if self.kb_n_m2 is not None else self.skin.calibration.kb_n_m2
            if kb is None:
                raise ValueError(f"the {self.mode} controller needs a bending stiffness for skin "
                                 f"{self.skin.number}: give --kb or learn it first (skin learn)")
            if not (kb > 0 and math.isfinite(kb)):
                raise ValueError(f"bending stiffness must be positive, got {kb!r}")
            self.kb_n_m2 = kb
        if not (0 < self.max_psi <= 30):
            raise ValueError(f"pressure limit must be in (0, 30] psi (the regulator's sensor), got {self.max_psi!r}")
        cal: SkinCalibration = self.skin.calibration
        self.cal = cal
        self.estimator: Estimator = cal.estimator()
        self.fits = [cal.actuator(i) for i in (1, 2, 3, 4)]
        self.pd = PD(self.kp, self.kd)

    def feedforward(self, kxd: float, kyd: float) -> list[float]:
        if self.mode == "feedback":
            return [0.0] * 4
        return feedforward_pressures(kxd, kyd, self.kb_n_m2, self.cal.radius_m, self.cal.l_seg_m, self.fits)

    def command(self, kxd: float, kyd: float, state: State, dt: float) -> tuple[list[float], list[bool]]:
        """Pressures (psi) for this frame and which ones were clamped at the top."""
        ff = self.feedforward(kxd, kyd)
        if self.mode == "feedforward":
            out, sat = zip(*(clamp(p, MIN_PSI, self.max_psi) for p in ff))
            return list(out), list(sat)
        base = [min(max(p, MIN_PSI), self.max_psi) for p in ff]
        out = self.pd.update(kxd, kyd, state.kx, state.ky, dt, base, MIN_PSI, self.max_psi)
        # feedback holds Δp inside the limits: a pressure sitting at the top is one it wanted beyond
        sat = tuple(p >= self.max_psi - 1e-9 for p in out)
        return list(out), list(sat)


# ---------------------------------------------------------------------------------------------
# traces


@dataclass
class SegmentTrace:
    skin: int
    t_s: list[float] = field(default_factory=list)
    kxd: list[float] = field(default_factory=list)
    kyd: list[float] = field(default_factory=list)
    kx: list[float] = field(default_factory=list)
    ky: list[float] = field(default_factory=list)
    p: list[list[float]] = field(default_factory=list)            # psi, actuators 1–4
    saturated: list[list[bool]] = field(default_factory=list)
    degraded: list[bool] = field(default_factory=list)
    sensors: list[str] = field(default_factory=list)              # e.g. "x:2,4 y:1"
    kx_true: list[float] = field(default_factory=list)            # camera, when asked for (NaN else)
    ky_true: list[float] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.t_s)

    def array(self, name: str) -> np.ndarray:
        return np.asarray(getattr(self, name), dtype=float)

    def error(self, truth: bool = False) -> np.ndarray:
        kx, ky = (self.array("kx_true"), self.array("ky_true")) if truth else (self.array("kx"), self.array("ky"))
        return np.hypot(self.array("kxd") - kx, self.array("kyd") - ky)


@dataclass
class TrackResult:
    controller: str
    reference: Reference
    segments: list[SegmentTrace]
    kb_n_m2: dict[int, float | None]
    max_psi: float
    events: list[str] = field(default_factory=list)

    @staticmethod
    def csv_header(skins: Sequence[int]) -> tuple[str, ...]:
        head = ["time_s"]
        for n in skins:
            head += [f"kxd_{n}", f"kyd_{n}", f"kx_{n}", f"ky_{n}", *(f"p{i}_{n}_psi" for i in (1, 2, 3, 4)),
                     f"clamped_{n}", f"sensors_{n}", f"kx_true_{n}", f"ky_true_{n}"]
        return tuple(head)

    def csv_row(self, k: int) -> tuple:
        """Frame k of every segment."""
        row = [f"{self.segments[0].t_s[k]:.3f}"]
        for s in self.segments:
            row += [cell(s.kxd[k], 4), cell(s.kyd[k], 4), cell(s.kx[k], 4), cell(s.ky[k], 4),
                    *(cell(p, 3) for p in s.p[k]), "".join(str(i + 1) for i, v in enumerate(s.saturated[k]) if v),
                    s.sensors[k], cell(s.kx_true[k], 4), cell(s.ky_true[k], 4)]
        return tuple(row)

    def report(self, band: float | None = None) -> list[dict[str, Any]]:
        return [segment_report(s, self.reference, band, self.max_psi) for s in self.segments]


def settling_band(reference: Reference) -> float:
    if reference.target is None:
        return SETTLING_FLOOR_PER_M
    return max(SETTLING_FRACTION * math.hypot(*reference.target), SETTLING_FLOOR_PER_M)


def error_per_second(t: np.ndarray, e: np.ndarray) -> list[float]:
    """Mean error in each second of the run (the thesis's "average error per second"): [k, k + 1) s
    from the first frame, the last second closed at its end (a run of 2 s has two seconds, its final
    frame at 2.000 s in the second) and a partial last second kept."""
    if t.size == 0:
        return []
    n = max(1, math.ceil(t[-1] - t[0] - 1e-9))
    k = np.minimum(np.floor(t - t[0]).astype(int), n - 1)
    return [float(e[k == i].mean()) for i in range(n) if (k == i).any()]


def segment_report(s: SegmentTrace, reference: Reference, band: float | None = None,
                   max_psi: float = MAX_PSI) -> dict[str, Any]:
    t = s.array("t_s")
    e = s.error()
    band = settling_band(reference) if band is None else band
    ts = math.nan
    if reference.step_s is not None and t.size:
        m = t >= reference.step_s - 1e-9
        if m.sum() > 1:
            ts = metrics.settling_time(t[m] - reference.step_s, e[m], 0.0, band=band)
    sat = np.asarray(s.saturated, dtype=bool).reshape(-1, 4) if len(s) else np.zeros((0, 4), bool)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    doc = {"skin": s.skin, "frames": len(s), "mean_error_per_m": float(e.mean()) if e.size else math.nan,
           "error_per_second_per_m": error_per_second(t, e), "settling_time_s": ts,
           "settling_band_per_m": band if reference.step_s is not None else None,
           "clamped_s": {str(i + 1): float(sat[:, i].sum() * dt) for i in range(4) if sat[:, i].any()},
           "max_psi": max_psi, "degraded_frames": int(np.sum(s.degraded))}
    if s.kx_true and np.isfinite(s.array("kx_true")).any():
        et = s.error(truth=True)
        doc["mean_true_error_per_m"] = float(np.nanmean(et))
        doc["mean_estimation_error_per_m"] = float(np.nanmean(np.hypot(
            s.array("kx") - s.array("kx_true"), s.array("ky") - s.array("ky_true"))))
        if reference.step_s is not None:
            m = t >= reference.step_s - 1e-9
            doc["true_settling_time_s"] = metrics.settling_time(t[m] - reference.step_s, et[m], 0.0, band=band) \
                if m.sum() > 1 else math.nan
    return doc


# ---------------------------------------------------------------------------------------------
# running


def _camera_truth(camera: Any, n: int) -> list[tuple[float, float]]:
    shot = camera.capture()
    segs = shot.get("segments", [])
    return [(float(segs[i]["kx_per_m"]), float(segs[i]["ky_per_m"])) if i < len(segs) else (math.nan, math.nan)
            for i in range(n)]


def _sensor_text(state: State) -> str:
    return " ".join(f"{axis}:{','.join(map(str, used))}" for axis, used in sorted(state.used.items()))


def _prepare(skins: Sequence[Skin]) -> None:
    """Before a run: every board answers, the regulators are set up, the sensors' filters start anew."""
    for s in skins:
        s.ensure_present()
        s.setup_regulators()
        for sensor in s.all_sensors():
            sensor.reset()


#: a board whose readings have been rejected (saturated, zero) this long is named in the run's events
REJECTED_NOTE_S = 1.0


class _BoardFaults:
    """The boards that stopped answering during a run, and those whose readings were rejected for
    REJECTED_NOTE_S on end (never fed to the controller), each named once (through `progress`)."""

    def __init__(self, skins: Sequence[Skin], progress: Callable[[str], None]):
        self.skins, self.progress = skins, progress
        self.events: list[str] = []
        self.addresses: list[int] = []              # stopped answering
        self._rejected_since: dict[int, float] = {}
        self._rejected_named: set[int] = set()

    def skin_of(self, address: int) -> Skin:
        return next(s for s in self.skins if address in s.layout.boards)

    def _event(self, msg: str) -> None:
        self.events.append(msg)
        self.progress(msg)

    def note(self, t: float, frame: Any) -> None:
        for a, r in frame.readings.items():
            if r.status == "no answer":
                if a not in self.addresses:
                    self.addresses.append(a)
                    self._event(f"{self.skin_of(a).sensors[a].label} stopped answering at t = {t:.2f} s")
            elif r.ok:
                self._rejected_since.pop(a, None)
            else:
                since = self._rejected_since.setdefault(a, t)
                if t - since >= REJECTED_NOTE_S - 1e-9 and a not in self._rejected_named:
                    self._rejected_named.add(a)
                    self._event(f"{self.skin_of(a).sensors[a].label}: readings rejected ({r.status}, raw "
                                f"{r.raw}) since t = {since:.2f} s, not used")

    def names(self, skin: Skin) -> list[str]:
        return [skin.sensors[a].name for a in self.addresses if a in skin.layout.boards]


def _estimate(skin: Skin, estimator: Estimator, frame: Any, t: float) -> State:
    """The skin's state from a frame; :class:`ControlStopped` naming the boards that are not answering
    or whose readings were rejected (and why) when eq. 6.2 has no sensor left on an axis."""
    try:
        return estimator.estimate(frame_lengths(frame, skin, skin.calibration))
    except EstimationError as exc:
        missing = [skin.sensors[a].name for a in frame.missing if a in skin.layout.vertical]
        rejected = [f"{skin.sensors[a].name} {r.status}" for a, r in frame.readings.items()
                    if a in skin.layout.vertical and not r.ok and r.status != "no answer"]
        parts = ([f"{', '.join(missing)} not answering"] if missing else []) + \
                ([f"{', '.join(rejected)} (readings rejected)"] if rejected else [])
        why = "".join(f"{p}: " for p in parts)
        raise ControlStopped(f"skin {skin.number} at t = {t:.2f} s: {why}{exc}") from None


def track(firmata: Firmata, skins: Sequence[Skin], reference: Reference | Sequence[Reference],
          controller: str, *, kb_n_m2: float | None | Sequence[float | None] = None, max_psi: float = MAX_PSI,
          truth: bool = False, kp: float = KP, kd: float = KD,
          progress: Callable[[str], None] = lambda s: None,
          on_row: Callable[[tuple], None] | None = None) -> TrackResult:
    """Run one controller per segment over `reference` (one for all, or one per skin); `on_row` gets
    each frame's CSV row (``TrackResult.csv_row``) as it is recorded, so a run that stops keeps it."""
    refs = list(reference) if isinstance(reference, (list, tuple)) else [reference] * len(skins)
    kbs = list(kb_n_m2) if isinstance(kb_n_m2, (list, tuple)) else [kb_n_m2] * len(skins)
    if len(refs) != len(skins) or len(kbs) != len(skins):
        raise ValueError("one reference and one Kb per skin")
    ctrls = [SegmentController(s, controller, r, kb, max_psi, kp, kd) for s, r, kb in zip(skins, refs, kbs)]
    camera = (instruments_of(firmata) or {}).get("camera") if truth else None
    traces = [SegmentTrace(s.number) for s in skins]
    result = TrackResult(controller, refs[0], traces, {s.number: c.kb_n_m2 for s, c in zip(skins, ctrls)},
                         max_psi)
    faults = _BoardFaults(skins, progress)
    duration = max(r.duration_s for r in refs)
    with venting(skins, "control"):
        _prepare(skins)
        with skin_stream(firmata, skins, vertical_only=True, on_missing="report") as stream:
            cmd = Commander(stream, skins)
            t_prev = None
            for t, frame in stream.timed_frames(duration):
                dt = 0.0 if t_prev is None else t - t_prev
                t_prev = t
                faults.note(t, frame)
                truths = _camera_truth(camera, len(skins)) if camera is not None else None
                for k, (s, c, tr) in enumerate(zip(skins, ctrls, traces)):
                    kxd, kyd = c.reference(t)
                    state = _estimate(s, c.estimator, frame, t)
                    p, sat = c.command(kxd, kyd, state, dt)
                    for i, psi in enumerate(p):
                        cmd.set_psi(s.layout.regulators[i], psi)
                    tr.t_s.append(t)
                    tr.kxd.append(kxd)
                    tr.kyd.append(kyd)
                    tr.kx.append(state.kx)
                    tr.ky.append(state.ky)
                    tr.p.append(p)
                    tr.saturated.append(sat)
                    tr.degraded.append(state.degraded)
                    tr.sensors.append(_sensor_text(state))
                    kt = truths[k] if truths is not None else (math.nan, math.nan)
                    tr.kx_true.append(kt[0])
                    tr.ky_true.append(kt[1])
                if on_row is not None:
                    on_row(result.csv_row(len(traces[0]) - 1))
    result.events += faults.events
    for a in sorted(faults.addresses):
        result.events.append(f"{faults.skin_of(a).sensors[a].name}: estimation continued on the remaining sensors "
                             "(eq. 6.2)")
    return result


def check_hold_pressures(pressures_psi: Sequence[Sequence[float]]) -> None:
    """Four pressures per skin, each within what a regulator can hold (ValueError otherwise)."""
    for ps in pressures_psi:
        if len(ps) != 4:
            raise ValueError("four pressures per skin (actuators 1-4)")
        for p in ps:
            if not (MIN_PSI <= p <= REGULATOR_MAX_PSI):
                raise ValueError(f"pressure {p:g} psi is outside {MIN_PSI:g}-{REGULATOR_MAX_PSI:g} psi (the "
                                 "regulators' sensor range)")


def hold_pressures(firmata: Firmata, skins: Sequence[Skin], pressures_psi: Sequence[Sequence[float]], *,
                   settle_s: float = 3.0, average_s: float = 1.0, truth: bool = True,
                   progress: Callable[[str], None] = lambda s: None) -> list[dict[str, Any]]:
    """Set fixed pressures (one list of four per skin), wait `settle_s`, and average the estimated
    state over `average_s` (with the camera's state, when there is one and `truth`). The actuators
    are vented afterwards. For `skin estimate` and Table 7.1.

    A board that stops answering is named through `progress` and in the skin's ``lost_sensors``;
    the estimate goes on from the remaining sensors where eq. 6.2 allows (``degraded``), and
    otherwise :class:`ControlStopped` says which sensors are missing."""
    if len(pressures_psi) != len(skins):
        raise ValueError("one list of four pressures per skin")
    check_hold_pressures(pressures_psi)
    camera = (instruments_of(firmata) or {}).get("camera") if truth else None
    faults = _BoardFaults(skins, progress)
    with venting(skins, "estimate"):
        _prepare(skins)
        with skin_stream(firmata, skins, vertical_only=True, on_missing="report") as stream:
            cmd = Commander(stream, skins)
            for s, ps in zip(skins, pressures_psi):
                for a, p in zip(s.layout.regulators, ps):
                    cmd.set_psi(a, p)
            frames = stream.frames_for(settle_s)
            t0 = frames[0].t_s
            for fr in frames:
                faults.note(fr.t_s - t0, fr)
            ests = {s.number: s.calibration.estimator() for s in skins}
            states: dict[int, list[State]] = {s.number: [] for s in skins}
            truths: dict[int, list[tuple[float, float]]] = {s.number: [] for s in skins}
            for fr in stream.frames_for(average_s):
                t = fr.t_s - t0
                faults.note(t, fr)
                tr = _camera_truth(camera, len(skins)) if camera is not None else None
                for k, s in enumerate(skins):
                    states[s.number].append(_estimate(s, ests[s.number], fr, t))
                    if tr is not None:
                        truths[s.number].append(tr[k])
    out = []
    for s, ps in zip(skins, pressures_psi):
        st = states[s.number]
        kx = float(np.mean([x.kx for x in st]))
        ky = float(np.mean([x.ky for x in st]))
        doc = {"skin": s.number, "pressures_psi": list(ps), "kx_per_m": kx, "ky_per_m": ky,
               "kx_sd_per_m": float(np.std([x.kx for x in st])), "ky_sd_per_m": float(np.std([x.ky for x in st])),
               "sensors": _sensor_text(st[-1]), "degraded": any(x.degraded for x in st),
               "lost_sensors": faults.names(s)}
        if truths[s.number]:
            tx = float(np.mean([v[0] for v in truths[s.number]]))
            ty = float(np.mean([v[1] for v in truths[s.number]]))
            doc.update({"kx_true_per_m": tx, "ky_true_per_m": ty, "error_per_m": math.hypot(kx - tx, ky - ty)})
        out.append(doc)
    return out


#: Table 7.1: the seven state-estimation conditions (psi, actuators 1–4)
TABLE_7_1_PSI = ((20, 0, 0, 0), (0, 15, 0, 0), (0, 15, 15, 0), (20, 0, 0, 10), (0, 0, 17, 0), (10, 0, 0, 15),
                 (0, 0, 0, 22))


__all__ = ["CONTROLLERS", "ControlStopped", "KD", "KP", "PD", "SegmentController", "TABLE_7_1_PSI", "TrackResult",
           "actuator_lengths", "check_hold_pressures", "error_per_second", "feedforward_forces",
           "feedforward_pressures", "hold_pressures", "segment_report", "settling_band", "track"]
