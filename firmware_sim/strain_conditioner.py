"""The strain-gauge signal conditioning board of seed Fig. 4.6(a-b) (sect. 4.5.2).

Each liquid-metal gauge is read four-terminal: a constant-current source drives 100 mA through it
("These circuits provide a constant 100mA current to the sensors while measuring the voltage drop
across the resistive sensor element", 4.5.2) and a differencing amplifier measures the drop,
referred to the 2.50 V reference that a second bench supply provides (4.5.2):

    V_out = V_ref + G · (I_c · R_gauge) + V_os,     clipped to the amplifier's output swing.

Choices where the seed is silent (stated, not hidden):
- Gain G = 5: a 1-2 Ω gauge at 100 mA drops 0.1-0.2 V unstrained, so the output sits at 3.0-3.5 V
  (3.4-3.6 V on the emulated beams, whose gauges are pre-strained across the joint), inside the
  ADS1115's ±4.096 V range single-ended. Eq. 3.8 gives dR/dε = 2 R0 (1 + ε), so 1 % of strain moves
  the drop by 2-4 mV and the output by 10-20 mV: 80-160 counts of 125 µV at ±4.096 V.
- Per-board spread, drawn once from the board's generator: the current source within ±1 % of
  100 mA (a 1 % sense resistor), the gain within ±0.5 %, an output offset within ±2 mV; the
  host's calibration (eq. 4.1) absorbs all three, as the lab's did.
- Output swing 0.05 V to 4.95 V (a rail-to-rail amplifier on 5 V).
- The amplifier is fast against the ADC's conversions: its output follows the gauge statically.
- An open gauge (a lead come off its pin, or the liquid-metal channel broken: ``open_circuit``)
  leaves the current source nowhere to drive its current; it rises to its compliance and the
  differencing amplifier's output goes to its upper swing, 4.95 V: beyond the ADS1115's ±4.096 V
  single-ended and ±2.048 V differential ranges, so the converter reads its full-scale code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ConditionerParams", "StrainConditioner"]


@dataclass(frozen=True)
class ConditionerParams:
    current_a: float = 0.100         # seed 4.5.2: constant 100 mA through each sensor
    reference_v: float = 2.50        # seed 4.5.2: a KA3005D provides the 2.50 V reference
    gain: float = 5.0                # not given in the seed: see the module docstring
    current_tolerance: float = 0.01
    gain_tolerance: float = 0.005
    offset_max_v: float = 0.002
    swing_v: tuple[float, float] = (0.05, 4.95)


class StrainConditioner:
    """One channel: gauge resistance in, amplifier output voltage out."""

    def __init__(self, name: str, rng: np.random.Generator,
                 params: ConditionerParams = ConditionerParams()):
        self.name = name
        self.params = params
        p = params
        self.current_a = p.current_a * (1.0 + rng.uniform(-p.current_tolerance, p.current_tolerance))
        self.gain = p.gain * (1.0 + rng.uniform(-p.gain_tolerance, p.gain_tolerance))
        self.offset_v = rng.uniform(-p.offset_max_v, p.offset_max_v)
        self.is_open = False

    def open_circuit(self, is_open: bool = True) -> None:
        """The gauge's circuit opens (or, with False, is made good again)."""
        self.is_open = bool(is_open)

    def output_v(self, gauge_ohm: float) -> float:
        lo, hi = self.params.swing_v
        if self.is_open:
            return hi
        v = self.params.reference_v + self.gain * self.current_a * gauge_ohm + self.offset_v
        return lo if v < lo else hi if v > hi else v
