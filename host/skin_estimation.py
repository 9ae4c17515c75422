"""State estimation of a skin-wrapped continuum segment from its vertical sensors: eqs. 6.1, 6.2, 7.1,
the reliable-sensor choice of 6.1.1 and the corrective offset of 7.4.1 / eq. 6.5.

Sensor numbering and axes are Fig. 7.1c's (``host/skin.py``). Chapter 6 writes its equations with
Fig. 6.2a's numbering; transposed to Fig. 7.1c (so that they agree with eq. 7.1) they read

    κx = (l_s,2 − l_s,4) / (2·l_seg·r),   κy = (l_s,1 − l_s,3) / (2·l_seg·r)                (6.1)

    κx = (l_s,2 − l_seg)/(l_seg·r) = (l_seg − l_s,4)/(l_seg·r)                             (6.2, 7.1a)
    κy = (l_s,1 − l_seg)/(l_seg·r) = (l_seg − l_s,3)/(l_seg·r)                             (6.2, 7.1b)

With *unique initial lengths* (7.4.1: "slight variations in the initial segment length can have a
large impact … unique initial sensor lengths were used … depending on which sensors are used")
each one-sensor form uses that sensor's own rest length l0,i for l_seg; the two-sensor form (6.1)
is then the mean of the two one-sensor forms, ½[(l2 − l0,2)/l0,2 + (l0,4 − l4)/l0,4]/r, which is
eq. 6.1 exactly when l0,2 = l0,4 = l_seg.

Which sensors are reliable (6.1.1): "unless the cylinder is being simultaneously strained and bent,
it is likely that only two or three sensors are giving reliable data while the other sensors are
buckled or slack". A sensor is *usable* when its reading was accepted (not saturated, not a jump,
it answered) and its length lies inside the calibrated range widened by `range_margin_m`; it is
*slack* when it is shorter than its rest length by more than `slack_m` (the side that an actuator
shortens: there the sensor may buckle). Per axis:

- both sensors usable and neither slack: eq. 6.1 (both);
- otherwise the usable sensors that are not slack, by eq. 6.2 / 7.1 (the stretched side; one
  sensor missing while the other is taut is the same case: eq. 6.2 allows a single sensor per axis);
- if the only usable sensors of an axis are slack, they are used all the same and the estimate is
  marked *degraded*: both, by eq. 6.1, when both are (the segment shortened as a whole, as when
  opposing actuators pull together: the difference cancels the common shortening, where one of
  them alone would read it as a bend); the one, by eq. 6.2, when only one sensor is usable;
- no usable sensor on an axis: the state cannot be estimated (:class:`EstimationError`).

Corrective offset (7.4.1: "the state estimation predicted by the sensors required a corrective
offset (1.5 m⁻¹ for this work)"; eq. 6.5: κ_estimated = √(κx² + κy²) + e): e is added to the
curvature's magnitude along φ. Added in full at rest it would report a 1.5 m⁻¹ bend of a straight
segment, so it is phased in over the first e of curvature: κ_c = κ + e·min(1, κ/e).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

from host.errors import HostError

#: 7.4.1's corrective offset, 1/m
THESIS_OFFSET_PER_M = 1.5
#: a sensor shorter than its rest length by more than this is treated as possibly slack (6.1.1)
SLACK_M = 1.0e-3
#: lengths this far outside the calibrated range are still trusted (the fit is linear, 7.3.1)
RANGE_MARGIN_M = 10.0e-3

#: sensors (1-based) that lengthen / shorten for positive curvature, per axis (Fig. 7.1c, eq. 7.1)
AXES = {"x": (2, 4), "y": (1, 3)}


class EstimationError(HostError):
    """The usable sensors cannot give the state (eq. 6.2 needs one sensor per axis)."""


# ---------------------------------------------------------------------------------------------
# the equations


def kappa_two_sensors(l_plus: float, l_minus: float, l_seg: float, r: float) -> float:
    """Eq. 6.1 (Fig. 7.1c numbering): κ = (l₊ − l₋)/(2·l_seg·r)."""
    return (l_plus - l_minus) / (2.0 * l_seg * r)


def kappa_stretched(l_plus: float, l_seg: float, r: float) -> float:
    """Eq. 6.2 / 7.1, the sensor that lengthens for positive κ: κ = (l₊ − l_seg)/(l_seg·r)."""
    return (l_plus - l_seg) / (l_seg * r)


def kappa_compressed(l_minus: float, l_seg: float, r: float) -> float:
    """Eq. 6.2 / 7.1, the sensor that shortens for positive κ: κ = (l_seg − l₋)/(l_seg·r)."""
    return (l_seg - l_minus) / (l_seg * r)


def kappa_phi(kx: float, ky: float) -> tuple[float, float]:
    """κ = √(κx² + κy²), φ = atan2(κy, κx) (6.1.1)."""
    return math.hypot(kx, ky), math.atan2(ky, kx)


def apply_offset(kx: float, ky: float, offset: float) -> tuple[float, float]:
    """Eq. 6.5 / 7.4.1's corrective offset, phased in over the first |offset| of curvature."""
    if offset == 0:
        return kx, ky
    k, phi = kappa_phi(kx, ky)
    if k == 0:
        return 0.0, 0.0
    kc = k + offset * min(1.0, k / abs(offset))
    kc = max(kc, 0.0)
    return kc * math.cos(phi), kc * math.sin(phi)


def tip_position(kx: float, ky: float, l_seg: float) -> tuple[float, float, float]:
    """Tip of a constant-curvature segment of arc length `l_seg` with curvature (κx, κy), base at
    the origin, axis +z, bending in the direction φ (Webster and Jones 2010's convention):
    ((1 − cos κl)/κ · cos φ, (1 − cos κl)/κ · sin φ, sin κl / κ)."""
    k, phi = kappa_phi(kx, ky)
    if k < 1e-12:
        return 0.0, 0.0, l_seg
    d = (1.0 - math.cos(k * l_seg)) / k
    return d * math.cos(phi), d * math.sin(phi), math.sin(k * l_seg) / k


# ---------------------------------------------------------------------------------------------
# the estimator


@dataclass(frozen=True)
class State:
    """An estimated state of one segment."""
    kx: float                     # 1/m, with the corrective offset
    ky: float
    kx_raw: float                 # 1/m, before the offset
    ky_raw: float
    l_seg: float                  # m, mean length of the sensors used (eq. 7.1's l_seg)
    used: dict[str, tuple[int, ...]] = field(default_factory=dict)   # axis → sensors (1-based)
    equations: dict[str, str] = field(default_factory=dict)          # axis → "6.1" | "6.2"
    degraded: bool = False
    excluded: dict[int, str] = field(default_factory=dict)           # sensor → why

    @property
    def kappa(self) -> float:
        return math.hypot(self.kx, self.ky)

    @property
    def phi(self) -> float:
        return math.atan2(self.ky, self.kx)

    def as_dict(self) -> dict:
        return {"kx_per_m": self.kx, "ky_per_m": self.ky, "kx_raw_per_m": self.kx_raw,
                "ky_raw_per_m": self.ky_raw, "kappa_per_m": self.kappa, "phi_rad": self.phi,
                "l_seg_m": self.l_seg, "sensors": {k: list(v) for k, v in self.used.items()},
                "equations": dict(self.equations), "degraded": self.degraded,
                "excluded": {str(k): v for k, v in self.excluded.items()}}


@dataclass(frozen=True)
class Estimator:
    """Eqs. 6.1/6.2/7.1 with the reliable-sensor choice and the corrective offset (module docstring).

    `rest_lengths` are the unique initial lengths l0,1…l0,4 (m), `radius` r (m), `ranges` the
    calibrated (min, max) length of each vertical sensor (m; None: no range check).
    """
    rest_lengths: tuple[float, float, float, float]
    radius: float
    offset: float = THESIS_OFFSET_PER_M
    ranges: tuple[tuple[float, float], ...] | None = None
    slack_m: float = SLACK_M
    range_margin_m: float = RANGE_MARGIN_M
    unique_lengths: bool = True

    def __post_init__(self):
        if len(self.rest_lengths) != 4 or not all(v > 0 and math.isfinite(v) for v in self.rest_lengths):
            raise ValueError(f"four positive rest lengths are needed, got {self.rest_lengths!r}")
        if not (self.radius > 0 and math.isfinite(self.radius)):
            raise ValueError(f"segment radius must be positive, got {self.radius!r}")

    @property
    def l_seg(self) -> float:
        return sum(self.rest_lengths) / 4.0

    def rest(self, i: int) -> float:
        return self.rest_lengths[i - 1] if self.unique_lengths else self.l_seg

    def why_unusable(self, i: int, length: float | None) -> str | None:
        if length is None or not math.isfinite(length):
            return "no accepted reading"
        if self.ranges is not None:
            lo, hi = self.ranges[i - 1]
            if not (lo - self.range_margin_m <= length <= hi + self.range_margin_m):
                return (f"length {length * 1e3:.1f} mm outside its calibrated range "
                        f"{lo * 1e3:.1f}-{hi * 1e3:.1f} mm")
        return None

    def is_slack(self, i: int, length: float) -> bool:
        return length < self.rest(i) - self.slack_m

    def estimate(self, lengths: Sequence[float | None] | Mapping[int, float | None]) -> State:
        """The state from the four vertical sensor lengths (m; None for a rejected or missing
        reading). `lengths` is a sequence l1…l4 or a mapping sensor number → length."""
        if isinstance(lengths, Mapping):
            ls = [lengths.get(i) for i in (1, 2, 3, 4)]
        else:
            ls = list(lengths)
            if len(ls) != 4:
                raise ValueError("four vertical sensor lengths are needed")
        excluded: dict[int, str] = {}
        usable: dict[int, float] = {}
        for i, length in enumerate(ls, start=1):
            why = self.why_unusable(i, length)
            if why is None:
                usable[i] = float(length)   # type: ignore[arg-type]
            else:
                excluded[i] = why
        r = self.radius
        k: dict[str, float] = {}
        used: dict[str, tuple[int, ...]] = {}
        eqs: dict[str, str] = {}
        degraded = False
        lengths_used: list[float] = []
        for axis, (plus, minus) in AXES.items():
            cand = [i for i in (plus, minus) if i in usable]
            taut = [i for i in cand if not self.is_slack(i, usable[i])]
            for i in cand:
                if i not in taut:
                    excluded.setdefault(i, f"slack: {usable[i] * 1e3:.1f} mm, "
                                           f"{(self.rest(i) - usable[i]) * 1e3:.1f} mm below its rest length")
            if taut:
                chosen = taut
            elif cand:
                chosen = cand
                degraded = True
                for i in chosen:
                    excluded.pop(i, None)
            else:
                names = " nor ".join(f"vertical sensor {i}" for i in (plus, minus))
                raise EstimationError(f"κ{axis} cannot be estimated: neither {names} has a usable reading "
                                      f"({'; '.join(str(i) + ': ' + excluded.get(i, '?') for i in (plus, minus))})")
            est = []
            for i in chosen:
                l0 = self.rest(i)
                if i == plus:
                    est.append(kappa_stretched(usable[i], l0, r))
                else:
                    est.append(kappa_compressed(usable[i], l0, r))
                lengths_used.append(l0)
            k[axis] = sum(est) / len(est)
            used[axis] = tuple(chosen)
            eqs[axis] = "6.1" if len(chosen) == 2 else "6.2"
        kx, ky = apply_offset(k["x"], k["y"], self.offset)
        return State(kx, ky, k["x"], k["y"], sum(lengths_used) / len(lengths_used), used, eqs,
                     degraded, excluded)


__all__ = ["AXES", "EstimationError", "Estimator", "State", "THESIS_OFFSET_PER_M", "apply_offset",
           "kappa_compressed", "kappa_phi", "kappa_stretched", "kappa_two_sensors",
           "tip_position"]
