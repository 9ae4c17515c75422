"""Units of the pneumatic regulator: kPa, psi, and the counts of its ADC.

The regulator's sensor is a Honeywell ASDX RR X 030PD A A 5 (±30 psi differential, 5 V supply,
ratiometric). Its transfer function (datasheet; ``../shared/specs/pic-regulator.md``) is

    Vout = 0.8·Vs·(P − Pmin)/(Pmax − Pmin) + 0.1·Vs,    Pmin = −30 psi, Pmax = +30 psi, Vs = 5 V,

so 0 psi → 2.5 V and the output spans 0.5 V (−30 psi) … 4.5 V (+30 psi), 15 psi per volt. The PIC's
10-bit ADC uses Vref = Vdd = 5 V and left-justifies its result: ADRESH holds the 8 most
significant bits, ADRESL bits 7..6 the two least. The firmware controls on ADRESH (the set point
and the half band are in ADRESH counts) and reports PRESSURE_HIGH = ADRESH, PRESSURE_LOW =
ADRESL & 0xC0, so a host reads the 10-bit value as ``((hi << 8) | lo) >> 6``.

Conventions used here (all exact, no fitted constants):

- The ADC is ideal: code = floor(V / Vref · 1024), clamped to 0..1023; ADRESH = code >> 2, which
  equals floor(V / Vref · 256). Worked example, 0 psi: V = 0.8·5·(0 + 30)/60 + 0.5 = 2.5 V;
  2.5 / 5 · 1024 = 512 exactly → 10-bit code 512 = 0b10_0000_0000 → ADRESH = 128, ADRESL = 0x00.
  0 psi sits exactly on the boundary between ADRESH 127 and 128 (any pressure a hair below zero
  reads 127, which is why the firmware comments call 126–127 "atmospheric").
- One ADRESH count is Vref/256 = 19.53 mV = 0.29297 psi = 2.0199 kPa (the paper's "1 bit = 2 kPa");
  one 10-bit count is a quarter of that, 0.505 kPa.
- A reading (counts) is converted to pressure at the *centre* of its code's bin, V = (code + ½)·LSB,
  so that a reading is unbiased when the pressure is uniformly spread inside the bin.
- A set point in kPa becomes the ADRESH count the sensor would read at exactly that pressure,
  floor(V(P)/Vref·256); that count's bin centre is the nearest bin centre to P, so the quantisation
  error of a set point is at most half a count (±1.01 kPa).
- Pressure outside the sensor's range (±30 psi = ±206.84 kPa) is refused for set points
  (:meth:`SensorTransfer.check_kpa`): the firmware could be given such a count, but the sensor can
  never read it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: 1 psi in kPa (1 lbf/in² = 4.4482216152605 N / 0.00064516 m²)
KPA_PER_PSI = 6.894757293168361


def psi_to_kpa(psi: float) -> float:
    return psi * KPA_PER_PSI


def kpa_to_psi(kpa: float) -> float:
    return kpa / KPA_PER_PSI


def to_kpa(value: float, unit: str) -> float:
    """`value` in `unit` ("kPa" or "psi", any case) as kPa."""
    u = unit.lower()
    if u == "kpa":
        return float(value)
    if u == "psi":
        return psi_to_kpa(value)
    raise ValueError(f"unknown pressure unit {unit!r}; use kPa or psi")


@dataclass(frozen=True)
class SensorTransfer:
    """A Honeywell ASDX-style analog pressure sensor read by a left-justified 10-bit ADC."""

    pmin_psi: float = -30.0
    pmax_psi: float = 30.0
    supply_v: float = 5.0      # Vs of the sensor
    vref_v: float = 5.0        # ADC reference (Vdd on the regulator board)
    adc_bits: int = 10
    name: str = "ASDX 030PD"

    # ----- analog

    def volts_from_psi(self, psi: float) -> float:
        vs = self.supply_v
        return 0.8 * vs * (psi - self.pmin_psi) / (self.pmax_psi - self.pmin_psi) + 0.1 * vs

    def psi_from_volts(self, volts: float) -> float:
        vs = self.supply_v
        return (volts - 0.1 * vs) * (self.pmax_psi - self.pmin_psi) / (0.8 * vs) + self.pmin_psi

    def volts_from_kpa(self, kpa: float) -> float:
        return self.volts_from_psi(kpa_to_psi(kpa))

    def kpa_from_volts(self, volts: float) -> float:
        return psi_to_kpa(self.psi_from_volts(volts))

    # ----- ADC

    @property
    def full_scale(self) -> int:
        return 1 << self.adc_bits

    def code_from_volts(self, volts: float) -> int:
        """Ideal ADC: floor(V/Vref · 2^bits), clamped to the code range."""
        code = math.floor(volts / self.vref_v * self.full_scale)
        return min(max(code, 0), self.full_scale - 1)

    def counts10_from_kpa(self, kpa: float) -> int:
        """The full 10-bit ADC code the sensor gives at `kpa`."""
        return self.code_from_volts(self.volts_from_kpa(kpa))

    def adresh_from_kpa(self, kpa: float) -> int:
        """The 8-bit ADRESH count at `kpa` (what the firmware compares with its set point)."""
        return self.counts10_from_kpa(kpa) >> (self.adc_bits - 8)

    def kpa_from_counts10(self, code: float) -> float:
        """Pressure at the centre of a 10-bit code's bin."""
        return self.kpa_from_volts((code + 0.5) * self.vref_v / self.full_scale)

    def kpa_from_adresh(self, adresh: float) -> float:
        """Pressure at the centre of an ADRESH count's bin."""
        return self.kpa_from_volts((adresh + 0.5) * self.vref_v / 256)

    @property
    def kpa_per_adresh(self) -> float:
        """kPa per ADRESH count (≈ 2.02 kPa for the 030PD at 5 V)."""
        return psi_to_kpa(self.vref_v / 256 * (self.pmax_psi - self.pmin_psi) / (0.8 * self.supply_v))

    @property
    def kpa_per_count10(self) -> float:
        return self.kpa_per_adresh * 256 / self.full_scale

    def adresh_from_kpa_delta(self, kpa: float) -> int:
        """A pressure *difference* (a half band) in whole ADRESH counts, rounded to the nearest."""
        return int(round(kpa / self.kpa_per_adresh))

    # ----- range

    @property
    def range_kpa(self) -> tuple[float, float]:
        return psi_to_kpa(self.pmin_psi), psi_to_kpa(self.pmax_psi)

    def check_kpa(self, kpa: float, what: str = "set point") -> float:
        """Raise ValueError (one line naming the range) unless `kpa` is inside the sensor's range."""
        lo, hi = self.range_kpa
        if not (isinstance(kpa, (int, float)) and math.isfinite(kpa)):
            raise ValueError(f"{what} must be a finite number, got {kpa!r}")
        if not lo <= kpa <= hi:
            raise ValueError(f"{what} {kpa:g} kPa ({kpa_to_psi(kpa):.4g} psi) is outside the {self.name} "
                             f"sensor's range {lo:.1f} to {hi:.1f} kPa ({self.pmin_psi:g} to "
                             f"{self.pmax_psi:+g} psi)")
        return float(kpa)


#: the regulator board's sensor
ASDX_030PD = SensorTransfer()


def decode_pressure(hi: int, lo: int) -> int:
    """PRESSURE_HIGH and PRESSURE_LOW (left-justified ADC result) → the 10-bit reading."""
    return ((hi << 8) | lo) >> 6
