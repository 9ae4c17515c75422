"""Honeywell ASDX analog pressure sensors (ASDXRRX030PDAA5 on the regulator board).

Follows `../shared/specs/pic-regulator.md` ("Hardware") and `../shared/specs/devices.md` ("Honeywell ASDX"):

    Vout = 0.8 · Vs · (P − Pmin) / (Pmax − Pmin) + 0.1 · Vs        (ratiometric, 10 % … 90 % of Vs)

`030PD` is ±30 psi differential (2.5 V at 0 psi with Vs = 5 V); `030PG` is 0 … 30 psi gauge.
The regulator paper gives the part's accuracy as 2 % of span, ±8.3 kPa (seed D.4); each part here
draws one static error from the rig seed, an offset uniform within ±(TEB − span error) plus a span
error uniform within ±0.5 % of span, so the sum stays inside the total error band. That error is
constant in time, as a calibration error is: the analog output's noise (well under one ADRESH count
of 19.5 mV) is not modelled, and nor are temperature effects inside the band.

Beyond the calibrated range the output keeps following the transfer function until it clips at
2.5 % and 97.5 % of Vs (the output stage's limits, a documented choice: the datasheet specifies
only the calibrated range).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PSI = 6894.757293168  # Pa per psi


@dataclass(frozen=True)
class AsdxPart:
    """A pressure range of the ASDX family (datasheet order code `RR X <range> <type> A A 5`)."""

    code: str
    p_min_pa: float
    p_max_pa: float
    #: total error band as a fraction of span (seed D.4: 2 % of span for the regulator's part)
    teb_fraction: float = 0.02


PARTS = {
    "030PD": AsdxPart("030PD", -30 * PSI, 30 * PSI),
    "030PG": AsdxPart("030PG", 0.0, 30 * PSI),
    "100PG": AsdxPart("100PG", 0.0, 100 * PSI),  # the 100 psi option named in seed D.4
}

OUTPUT_MIN_FRACTION = 0.025
OUTPUT_MAX_FRACTION = 0.975
#: share of the 2 % band given to span (gain) error: a modelling choice; the datasheet gives the
#: total band only
SPAN_ERROR_FRACTION = 0.005


class AsdxSensor:
    """One sensor: pressure (gauge, Pa) in, voltage out."""

    def __init__(self, part: str = "030PD", supply_v: float = 5.0, rng: np.random.Generator | None = None):
        if part not in PARTS:
            raise ValueError(f"unknown ASDX part {part!r}; known: {', '.join(sorted(PARTS))}")
        self.part = PARTS[part]
        self.supply_v = supply_v
        span = self.part.p_max_pa - self.part.p_min_pa
        if rng is None:
            self.offset_pa, self.span_error = 0.0, 0.0
        else:
            span_err = rng.uniform(-SPAN_ERROR_FRACTION, SPAN_ERROR_FRACTION)
            room = (self.part.teb_fraction - SPAN_ERROR_FRACTION) * span
            self.offset_pa, self.span_error = float(rng.uniform(-room, room)), float(span_err)
        self._gain = 0.8 * supply_v / span * (1.0 + self.span_error)
        # the transfer function's other constants, fixed with the part (output_v runs per sample)
        self._p_min = self.part.p_min_pa
        self._v_zero = 0.1 * supply_v
        self._v_lo, self._v_hi = OUTPUT_MIN_FRACTION * supply_v, OUTPUT_MAX_FRACTION * supply_v
        self.pressure_pa = 0.0

    def output_v(self, pressure_pa: float | None = None) -> float:
        p = self.pressure_pa if pressure_pa is None else pressure_pa
        v = self._gain * (p + self.offset_pa - self._p_min) + self._v_zero
        lo, hi = self._v_lo, self._v_hi
        return lo if v < lo else hi if v > hi else v

    def pressure_for_output_pa(self, volts: float) -> float:
        """The inverse transfer of this very part (for instruments and tests, not for host code)."""
        return (volts - self._v_zero) / self._gain + self._p_min - self.offset_pa
