"""Reference states (κx,d, κy,d) for the skin controllers: a step (7.4.2, Fig. 7.5, Table 7.2) and the
three references of 8.5.2 (Fig. 8.13): the circular spiral, the square spiral and the infinity sign.

- *step*: (0, 0) for `delay_s`, then (κ cos φ, κ sin φ) to the end; the settling time is measured
  from the step.
- *spiral* (8.5.2): "the circular spiral follows the trace mapped out by κ ∈ [0, 4] m⁻¹ and
  φ ∈ [0, 4π]": κ = κmax·t/T, φ = 4π·t/T.
- *square* and *infinity*: "found by determining the state required to reach the desired end point
  position": the tip of the segment traces a path in the horizontal plane, and each point is turned
  into the state that puts the tip there (constant curvature, inverting the tip position of
  :func:`host.skin_estimation.tip_position`). The thesis gives only the names; the shapes chosen
  here: a square spiral of two turns whose half-width grows linearly to the tip offset of κmax
  (so its corners ask for √2 more than the circle: beyond reach, where the pressures saturate as in
  Fig. 8.13), and a Gerono lemniscate (x = a sin θ, y = a sin θ cos θ, two loops per turn) whose
  amplitude grows to the same offset over two turns.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable


TRAJECTORIES = ("step", "spiral", "square", "infinity")
#: 8.5.2's spiral: κ up to 4 m⁻¹, φ over 4π
SPIRAL_KAPPA_MAX = 4.0
SPIRAL_TURNS = 2.0


@dataclass(frozen=True)
class Reference:
    name: str
    duration_s: float
    at: Callable[[float], tuple[float, float]]      # t → (κx,d, κy,d), 1/m
    step_s: float | None = None                      # the time of the step (settling is from it)
    target: tuple[float, float] | None = None        # the step's final state

    def __call__(self, t: float) -> tuple[float, float]:
        return self.at(min(max(t, 0.0), self.duration_s))


def _check(duration_s: float, kappa: float) -> None:
    if not (duration_s > 0 and math.isfinite(duration_s)):
        raise ValueError(f"reference duration must be a positive number of seconds, got {duration_s!r}")
    if not (math.isfinite(kappa) and kappa >= 0):
        raise ValueError(f"curvature must be a finite number ≥ 0 1/m, got {kappa!r}")


#: the default step (1/m): the thesis does not give the size of 7.4.2's step; one actuator at 25 psi
#: bends the emulated Smooth-Sil segment to 1.4 1/m and the Dragon Skin one to 1.9 (the camera's
#: reading, `skin estimate --pressures 0,0,0,25`), so 1 1/m is inside reach on both
STEP_KAPPA_DEFAULT = 1.0


def step(kappa: float = STEP_KAPPA_DEFAULT, phi_rad: float = 0.0, duration_s: float = 10.0,
         delay_s: float = 1.0) -> Reference:
    _check(duration_s, kappa)
    if not 0 <= delay_s < duration_s:
        raise ValueError(f"the step must come inside the run (delay {delay_s:g} s, run {duration_s:g} s)")
    target = (kappa * math.cos(phi_rad), kappa * math.sin(phi_rad))
    return Reference("step", duration_s, lambda t: target if t >= delay_s else (0.0, 0.0), delay_s, target)


def spiral(duration_s: float = 40.0, kappa_max: float = SPIRAL_KAPPA_MAX, turns: float = SPIRAL_TURNS) -> Reference:
    _check(duration_s, kappa_max)

    def at(t: float) -> tuple[float, float]:
        u = t / duration_s
        k, phi = kappa_max * u, 2 * math.pi * turns * u
        return k * math.cos(phi), k * math.sin(phi)
    return Reference("spiral", duration_s, at)


def tip_offset(kappa: float, l_seg: float) -> float:
    """Horizontal distance of the tip from the axis: (1 − cos κl)/κ."""
    return 0.5 * kappa * l_seg ** 2 if kappa * l_seg < 1e-6 else (1 - math.cos(kappa * l_seg)) / kappa


def kappa_for_offset(rho: float, l_seg: float) -> float:
    """The curvature whose tip offset is `rho` (inverse of :func:`tip_offset` on κl ∈ [0, π])."""
    if rho <= 0:
        return 0.0
    top = math.pi / l_seg
    if rho >= tip_offset(top, l_seg):
        return top
    from scipy.optimize import brentq   # here, not at the top: scipy.optimize is 0.4 s of every CLI start
    return brentq(lambda k: tip_offset(k, l_seg) - rho, 0.0, top, xtol=1e-10)


def state_for_tip(x: float, y: float, l_seg: float) -> tuple[float, float]:
    """(κx, κy) that puts the tip over (x, y) (bending in the direction atan2(y, x))."""
    rho = math.hypot(x, y)
    k = kappa_for_offset(rho, l_seg)
    if rho == 0:
        return 0.0, 0.0
    return k * x / rho, k * y / rho


def _tip_path(name: str, duration_s: float, l_seg: float, kappa_max: float, turns: float,
              unit: Callable[[float], tuple[float, float]]) -> Reference:
    """A tip path of `turns` turns of the closed curve `unit(theta)` (unit size), growing linearly to
    the tip offset of `kappa_max`."""
    _check(duration_s, kappa_max)
    a_max = tip_offset(kappa_max, l_seg)

    def at(t: float) -> tuple[float, float]:
        u = t / duration_s
        x, y = unit(2 * math.pi * turns * u)
        return state_for_tip(a_max * u * x, a_max * u * y, l_seg)
    return Reference(name, duration_s, at)


def _unit_square(th: float) -> tuple[float, float]:
    c, s = math.cos(th), math.sin(th)
    m = max(abs(c), abs(s))
    return c / m, s / m


def square(duration_s: float = 40.0, l_seg: float = 0.1, kappa_max: float = SPIRAL_KAPPA_MAX,
           turns: float = SPIRAL_TURNS) -> Reference:
    return _tip_path("square", duration_s, l_seg, kappa_max, turns, _unit_square)


def infinity(duration_s: float = 40.0, l_seg: float = 0.1, kappa_max: float = SPIRAL_KAPPA_MAX,
             turns: float = SPIRAL_TURNS) -> Reference:
    return _tip_path("infinity", duration_s, l_seg, kappa_max, turns,
                     lambda th: (math.sin(th), math.sin(th) * math.cos(th)))


def by_name(name: str, *, duration_s: float | None = None, kappa: float | None = None, phi_rad: float = 0.0,
            l_seg: float = 0.1, delay_s: float = 1.0) -> Reference:
    """The reference `name` (one of ``TRAJECTORIES``). A curvature beyond a half circle of the segment
    (κ·l_seg > π: its tip would come back down past its base) is refused: no skin bends that far, and
    it is more likely a typo than a request to drive the regulators to their limit."""
    if kappa is not None and kappa * l_seg > math.pi:
        raise ValueError(f"curvature {kappa:g} 1/m is beyond a half circle of the {l_seg * 1e3:.0f} mm segment "
                         f"(at most π / l_seg = {math.pi / l_seg:.1f} 1/m)")
    n = name.lower()
    if n == "step":
        return step(STEP_KAPPA_DEFAULT if kappa is None else kappa, phi_rad,
                    10.0 if duration_s is None else duration_s, delay_s)
    k = SPIRAL_KAPPA_MAX if kappa is None else kappa
    d = 40.0 if duration_s is None else duration_s
    if n == "spiral":
        return spiral(d, k)
    if n == "square":
        return square(d, l_seg, k)
    if n == "infinity":
        return infinity(d, l_seg, k)
    raise ValueError(f"unknown trajectory {name!r}; one of {', '.join(TRAJECTORIES)}")


__all__ = ["Reference", "SPIRAL_KAPPA_MAX", "TRAJECTORIES", "by_name", "infinity", "kappa_for_offset", "spiral",
           "square", "state_for_tip", "step", "tip_offset"]
