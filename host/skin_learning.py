"""Stiffness learning (seed 7.4.2, eqs. 7.2, 7.3, 6.4): the skin learns the bending stiffness of the
segment it is wrapped around.

    K_b = r·F / κ                    (7.2; κ = √(κx² + κy²))
    E   = r·F / (I·κ) = K_b / I      (6.4; I = π r⁴ / 4 of the solid segment)

with F from eq. 7.3 (``host/skin_calibration.py``) at the actuator's measured pressure and length.
The length: 7.3.2 assumes l_a,i ≡ l_s,i, the length of the sensor under the actuator; that sensor is
on the shortened side and may be slack (6.1.1), so when the estimator excluded it the length comes
from the estimated state by eq. 7.6 (l_a,i = l_seg(1 ∓ κ r), the actuator's side).

The sequence (7.4.2): "each actuator was sequentially pressurized to 15.0, 18.5, and 22.0 psi. Using
the sensors to measure the curvature, a stiffness value was calculated at each condition for a total
of 12 stiffness measurements. These measurements were then averaged together." Each condition is
held for `settle_s` (the segment comes to rest), then κ, the pressure and the length are averaged
over `average_s` of 10 Hz frames; the actuator is vented for `vent_s` before the next one. On the
two-segment robot each skin learns in turn, bottom first (7.4.3).

Pressure: the regulator's measured pressure where the stream has it, else the set point.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Callable, Sequence

import numpy as np

from host.capsensor import CapStream, Frame
from host.csvcell import cell
from host.errors import ExperimentError
from host.firmata import Firmata
from host.skin import Skin, second_moment_m4, venting
from host.skin_calibration import SkinCalibration, skin_stream
from host.skin_estimation import EstimationError, Estimator, State

#: 7.4.2
LEARNING_PRESSURES_PSI = (15.0, 18.5, 22.0)
#: the thesis's learned figures on one segment, kN·mm² (7.4.2)
THESIS_KB_KN_MM2 = {"dragonskin10": 65.0, "smoothsil935": 105.0}
#: the generalized model's bending stiffness, kN·mm² (7.4.2: "the bending stiffness was set at
#: Kb = 60 kN mm²")
GENERALIZED_KB_KN_MM2 = 60.0


def kn_mm2_to_n_m2(kb: float) -> float:
    """kN·mm² → N·m² (1 kN·mm² = 10³ N × 10⁻⁶ m² = 10⁻³ N·m²)."""
    return kb * 1e-3


def n_m2_to_kn_mm2(kb: float) -> float:
    return kb * 1e3


def kb_eq_7_2(r_m: float, force_n: float, kappa_per_m: float) -> float:
    """Eq. 7.2: K_b = r·F/κ (N·m²)."""
    if not kappa_per_m > 0:
        raise ValueError(f"eq. 7.2 needs a positive curvature, got {kappa_per_m!r}")
    return r_m * force_n / kappa_per_m


def modulus_eq_6_4(r_m: float, force_n: float, kappa_per_m: float, i_m4: float | None = None) -> float:
    """Eq. 6.4: E = r·F/(I·κ) (Pa), I of a solid circle of radius r unless given."""
    i = second_moment_m4(r_m) if i_m4 is None else i_m4
    return kb_eq_7_2(r_m, force_n, kappa_per_m) / i


def actuator_side(i: int) -> tuple[str, int]:
    """(axis, sign) of the curvature actuator i (1–4) produces (eq. 7.7): 4 → +κx, 2 → −κx,
    3 → +κy, 1 → −κy."""
    return {1: ("y", -1), 2: ("x", -1), 3: ("y", +1), 4: ("x", +1)}[i]


def actuator_length_eq_7_6(i: int, kx: float, ky: float, l_seg: float, r: float) -> float:
    """Eq. 7.6: l_a,1 = l_seg(1 + κy r), l_a,2 = l_seg(1 + κx r), l_a,3 = l_seg(1 − κy r),
    l_a,4 = l_seg(1 − κx r)."""
    return {1: l_seg * (1 + ky * r), 2: l_seg * (1 + kx * r), 3: l_seg * (1 - ky * r),
            4: l_seg * (1 - kx * r)}[i]


@dataclass(frozen=True)
class LearningPoint:
    actuator: int
    setpoint_psi: float
    pressure_psi: float
    length_m: float
    length_from: str          # "sensor" or "eq. 7.6"
    force_n: float
    kx: float
    ky: float
    kappa: float
    kb_n_m2: float

    def as_dict(self) -> dict:
        d = asdict(self)
        d["kb_kn_mm2"] = n_m2_to_kn_mm2(self.kb_n_m2)
        return d

    CSV_HEADER = ("skin", "actuator", "setpoint_psi", "pressure_psi", "length_mm", "length_from", "force_n",
                  "kx_per_m", "ky_per_m", "kappa_per_m", "kb_kn_mm2")

    def csv_row(self, skin: int) -> tuple:
        return (skin, self.actuator, f"{self.setpoint_psi:g}", cell(self.pressure_psi, 3),
                cell(self.length_m * 1e3, 3), self.length_from, cell(self.force_n, 4), cell(self.kx, 4),
                cell(self.ky, 4), cell(self.kappa, 4), cell(n_m2_to_kn_mm2(self.kb_n_m2), 2))


@dataclass(frozen=True)
class LearningResult:
    skin: int
    radius_m: float
    points: tuple[LearningPoint, ...]
    kb_n_m2: float                    # mean of the points (7.4.2)
    kb_sd_n_m2: float
    i_m4: float
    modulus_pa: float                 # eq. 6.4, Kb / I

    @property
    def kb_kn_mm2(self) -> float:
        return n_m2_to_kn_mm2(self.kb_n_m2)

    def as_dict(self) -> dict:
        return {"skin": self.skin, "radius_m": self.radius_m, "kb_n_m2": self.kb_n_m2,
                "kb_kn_mm2": self.kb_kn_mm2, "kb_sd_kn_mm2": n_m2_to_kn_mm2(self.kb_sd_n_m2),
                "second_moment_m4": self.i_m4, "modulus_pa": self.modulus_pa,
                "points": [p.as_dict() for p in self.points]}


def summarize(skin: int, radius_m: float, points: Sequence[LearningPoint]) -> LearningResult:
    """The mean of the point stiffnesses (7.4.2) and E by eq. 6.4."""
    kbs = np.array([p.kb_n_m2 for p in points], dtype=float)
    kbs = kbs[np.isfinite(kbs)]
    if kbs.size == 0:
        raise ExperimentError(f"skin {skin}: no stiffness estimate could be made (no curvature measured)")
    i = second_moment_m4(radius_m)
    kb = float(kbs.mean())
    return LearningResult(skin, radius_m, tuple(points), kb, float(kbs.std(ddof=1)) if kbs.size > 1 else math.nan,
                          i, kb / i)


def point_from_states(i: int, setpoint: float, pressures: Sequence[float], states: Sequence[State],
                      sensor_lengths: Sequence[float | None], cal: SkinCalibration) -> LearningPoint:
    """One condition of the sequence: mean state, pressure and length → eq. 7.3 force → eq. 7.2."""
    if not states:
        raise ExperimentError(f"skin {cal.layout.skin}, actuator {i}: no state could be estimated")
    kx = float(np.mean([s.kx for s in states]))
    ky = float(np.mean([s.ky for s in states]))
    kappa = math.hypot(kx, ky)
    p = [v for v in pressures if v is not None and math.isfinite(v)]
    p_psi = float(np.mean(p)) if p else float(setpoint)
    r = cal.radius_m
    # eq. 7.3's length: the sensor under the actuator when the estimator trusted it, else eq. 7.6
    trusted = [l for l, s in zip(sensor_lengths, states)
               if l is not None and i not in s.excluded and any(i in u for u in s.used.values())]
    if trusted and len(trusted) >= len(states) // 2:
        length, src = float(np.mean(trusted)), "sensor"
    else:
        length, src = actuator_length_eq_7_6(i, kx, ky, cal.rest_lengths_m[i - 1], r), "eq. 7.6"
    force = cal.actuator(i).force_n(p_psi, length * 1e3)
    kb = r * force / kappa if kappa > 0 else math.nan
    return LearningPoint(i, float(setpoint), p_psi, length, src, force, kx, ky, kappa, kb)


class Commander:
    """Set points of a set of regulators through a stream's write queue, sent only when the ADRESH
    count changes."""

    def __init__(self, stream: CapStream, skins: Sequence[Skin]):
        self.stream = stream
        self.regs = {r.address: r for s in skins for r in s.regulators}
        self.counts: dict[int, int | None] = {a: None for a in self.regs}

    def set_psi(self, address: int, psi: float) -> None:
        reg = self.regs[address]
        c = reg.setpoint_counts_for(psi, "psi")
        if self.counts.get(address) != c:
            self.counts[address] = c
            self.stream.queue_write((address, 16), lambda reg=reg, psi=psi: reg.set_setpoint(psi, "psi"))


def frame_lengths(frame: Frame, skin: Skin, cal: SkinCalibration) -> list[float | None]:
    """Vertical sensor lengths (m) of a frame; None for rejected or missing readings."""
    out: list[float | None] = []
    for a in skin.layout.vertical:
        f = frame.filtered(a)
        out.append(None if f is None else cal.sensor(a).length_m(f))
    return out


def learn(firmata: Firmata, skins: Sequence[Skin], *, pressures_psi: Sequence[float] = LEARNING_PRESSURES_PSI,
          settle_s: float = 3.0, average_s: float = 1.0, vent_s: float = 3.0,
          progress: Callable[[str], None] = lambda s: None,
          on_row: Callable[[tuple], None] | None = None) -> list[LearningResult]:
    """7.4.2's learning sequence on each skin in turn (bottom first); the actuators are vented at the
    end however it ends. The skins must carry calibrations. `on_row` gets each estimate's CSV row
    (``LearningPoint.csv_row``) as it is made, so a run that stops keeps them."""
    for s in skins:
        if s.calibration is None:
            raise ValueError(f"skin {s.number} has no calibration")
    results: list[LearningResult] = []
    with venting(skins, "learning"):
        for s in skins:
            s.ensure_present()
            s.setup_regulators()
        with skin_stream(firmata, skins, vertical_only=True, on_missing="raise") as stream:
            cmd = Commander(stream, skins)
            ests = {s.number: s.calibration.estimator() for s in skins}
            stream.frames_for(vent_s)
            for s in skins:
                cal = s.calibration
                est: Estimator = ests[s.number]
                points: list[LearningPoint] = []
                for i in (1, 2, 3, 4):
                    addr = s.layout.regulators[i - 1]
                    for p in pressures_psi:
                        progress(f"skin {s.number}, actuator {i}: {p:g} psi")
                        cmd.set_psi(addr, p)
                        stream.frames_for(settle_s)
                        states, pressures, lengths = [], [], []
                        for fr in stream.frames_for(average_s):
                            ls = frame_lengths(fr, s, cal)
                            try:
                                states.append(est.estimate(ls))
                            except EstimationError:
                                continue
                            lengths.append(ls[i - 1])
                            pressures.append(fr.pressures_psi.get(addr))
                        points.append(point_from_states(i, p, pressures, states, lengths, cal))
                        if on_row is not None:
                            on_row(points[-1].csv_row(s.number))
                    cmd.set_psi(addr, 0.0)
                    stream.frames_for(vent_s)
                results.append(summarize(s.number, cal.radius_m, points))
    return results


__all__ = ["GENERALIZED_KB_KN_MM2", "LEARNING_PRESSURES_PSI", "LearningPoint", "LearningResult",
           "THESIS_KB_KN_MM2", "actuator_length_eq_7_6", "actuator_side", "kb_eq_7_2", "learn",
           "modulus_eq_6_4", "point_from_states", "summarize"]
