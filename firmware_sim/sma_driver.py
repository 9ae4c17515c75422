"""The SMA current driver of seed Fig. 4.6(c) and the bench supply it shares (seed sect. 4.5.2).

The Uno's PWM output (pins 5 and 6 run at 976.6 Hz: the "1 kHz signal" of 4.5.2) passes a first-
order RC low-pass with a 30 Hz cutoff; an OPA347 drives an IRF510 so that the voltage across a
shunt resistor equals the filtered set point. The current through the coil is therefore

    I = V_set / R_shunt,   limited by the MOSFET (≈ 700 mA at V_GS = 5 V, 4.5.2) and by what the
                           supply can push through coil + shunt,

and the bench supply (Korad KA3005D at 6.00 V with a 1.00 A limit, 4.5.2) is shared by both
drivers: when their demands add up to more than 1 A the supply goes into constant current and the
available current is shared in proportion to the demands.

Choices where the seed is silent (stated, not hidden):
- R_shunt = 1.0 Ω, so PWM 30/255 on a Timer0 pin sets (31/256)·5 V / 1 Ω = 0.61 A, the 0.6 A of
  Fig. 4.8 and the open-loop tests of 4.8, and the 700 mA MOSFET limit is reached from PWM 35.
- The op-amp loop is fast against everything here (µs against the filter's 5.3 ms): the current
  follows the filtered set point statically.
- The PWM's ripple: the filter's mean output follows the pin's mean voltage (`pins.average_output_v`),
  in closed form; around it rides the filter's steady response to the square wave at the pin's
  frequency (976.6 Hz on pins 5 and 6, 490.2 Hz on 3, 9, 10, 11; not attenuated ~30x as the
  fundamental alone would suggest: the exponential segments of a 5.3 ms filter over a 1.02 ms
  period leave 0.10 V peak to peak at PWM 30, a sawtooth of ±8 % of its 0.61 A). The coil only
  feels the current through its Joule heat, I^2 R, so `demand_a` returns the current's RMS over a
  PWM period (each segment sampled at RIPPLE_POINTS midpoints, the samples' mean removed so the
  uncapped mean is the mean model's exactly), with the MOSFET's cap and Ohm's law applied to the
  instantaneous current. Against the mean current alone that is +0.24 % of heat at PWM 30 on pin
  5, and near the cap the clipped peaks take up to 3.8 % of it away (PWM 35, whose mean alone is
  right at 700 mA; 7.6 % on a 490 Hz pin). tests/firmware_sim/test_sma_driver.py checks the RMS
  against the exact waveform (within 2e-4 at eleven duties from 1 to 254, through the cap). The
  ripple's own start-up after a change of duty (one filter time constant) is not followed, and
  the shared supply sees the RMS demands.
- The MOSFET's saturation is a hard limit, not a soft knee.

Time is lazy: the filter state is kept as (instant, voltage, target) and evaluated in closed form,
so nothing is scheduled; `current_a(t_ns, ...)` may be asked for any instant after the last change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bus.clock import S
from firmware_sim.arduino.pins import VCC_V

__all__ = ["SmaDriverParams", "SmaDriver", "BenchSupply"]

#: midpoints per PWM segment (high, low) at which the filtered ripple is sampled
RIPPLE_POINTS = 16


@dataclass(frozen=True)
class SmaDriverParams:
    filter_cutoff_hz: float = 30.0        # seed 4.5.2: "a low-pass filter with a cutoff frequency of 30Hz"
    shunt_ohm: float = 1.0                # not given in the seed: see the module docstring
    mosfet_limit_a: float = 0.700         # seed 4.5.2: "nominally be able to supply 700mA when V_GS = 5V"


@dataclass(frozen=True)
class BenchSupply:
    """Korad KA3005D as set in seed 4.5.2."""

    voltage_v: float = 6.00
    current_limit_a: float = 1.00
    #: IRF510 drain-source voltage the loop needs to stay in control (its R_DS(on) ≈ 0.54 Ω at 0.7 A)
    headroom_v: float = 0.4

    def share(self, left_a: float, right_a: float) -> tuple[float, float]:
        """Currents delivered for the two drivers' demands (constant-current mode shares the
        limit)."""
        total = left_a + right_a
        if total <= self.current_limit_a or total <= 0.0:
            return left_a, right_a
        k = self.current_limit_a / total
        return left_a * k, right_a * k


class SmaDriver:
    """One current driver: filtered PWM in, coil current out."""

    def __init__(self, name: str, pin: int, params: SmaDriverParams = SmaDriverParams(),
                 supply: BenchSupply = BenchSupply()):
        self.name = name
        self.pin = pin
        self.params = params
        self.supply = supply
        self._tau_ns = S / (2.0 * math.pi * params.filter_cutoff_hz)
        # demand_a's constants: the MOSFET's limit, the supply's volts
        self._limit_a = params.mosfet_limit_a
        self._drive_v = max(0.0, supply.voltage_v - supply.headroom_v)
        self._t0 = 0
        self._v0 = 0.0            # filter output at _t0
        self._target_v = 0.0      # the PWM's mean voltage since _t0
        self._ripple: list[float] = []     # the filtered ripple's samples about the mean (V) ...
        self._weights: list[float] = []    # ... and their shares of the PWM period
        self._ripple_ms = 0.0              # their mean square (V^2)
        self._ripple_lo = 0.0              # and extremes (V): between them the RMS is closed-form
        self._ripple_hi = 0.0

    def set_input_v(self, t_ns: int, mean_v: float, pwm_hz: float | None = None) -> None:
        """The pin's mean voltage changed at `t_ns` (an `analogWrite`); `pwm_hz`: its PWM
        frequency (None: a steady level, no ripple)."""
        self._v0 = self.filter_v(t_ns)
        self._t0 = t_ns
        self._target_v = mean_v
        self._ripple, self._weights = self._ripple_of(mean_v, pwm_hz)
        self._ripple_ms = sum(w * r * r for r, w in zip(self._ripple, self._weights))
        self._ripple_lo = min(self._ripple, default=0.0)
        self._ripple_hi = max(self._ripple, default=0.0)

    def _ripple_of(self, mean_v: float, pwm_hz: float | None) -> tuple[list[float], list[float]]:
        """The filter's periodic steady state for a 0 / VCC square wave of mean `mean_v`: rising
        from v_lo to v_hi while high (duty D of the period T), falling back while low."""
        if pwm_hz is None or not 0.0 < mean_v < VCC_V:
            return [], []
        tau = self._tau_ns / S
        period = 1.0 / pwm_hz
        high = period * mean_v / VCC_V
        low = period - high
        v_hi = VCC_V * (1.0 - math.exp(-high / tau)) / (1.0 - math.exp(-period / tau))
        v_lo = v_hi * math.exp(-low / tau)
        n = RIPPLE_POINTS
        ripple: list[float] = []
        weights: list[float] = []
        for k in range(n):
            s = (k + 0.5) / n
            ripple.append(VCC_V + (v_lo - VCC_V) * math.exp(-s * high / tau))
            weights.append(high / period / n)
        for k in range(n):
            s = (k + 0.5) / n
            ripple.append(v_hi * math.exp(-s * low / tau))
            weights.append(low / period / n)
        mean = sum(v * w for v, w in zip(ripple, weights))
        return [v - mean for v in ripple], weights

    def filter_v(self, t_ns: int) -> float:
        """The RC filter's output (the shunt set point) at `t_ns`."""
        dt = t_ns - self._t0
        if dt <= 0:
            return self._v0
        return self._target_v + (self._v0 - self._target_v) * math.exp(-dt / self._tau_ns)

    def demand_a(self, t_ns: int, coil_ohm: float) -> float:
        """The current the loop would set at `t_ns` through a coil of `coil_ohm`, before the
        supply's own limit: set point over shunt, capped by the MOSFET and by Ohm's law; with PWM
        ripple, the RMS over a period of that instantaneous current (what heats the coil)."""
        v = self.filter_v(t_ns)
        shunt = self.params.shunt_ohm
        limit = min(self._limit_a, self._drive_v / (coil_ohm + shunt))
        if not self._ripple:
            if v <= 0.0:
                return 0.0
            want = v / shunt
            return want if want < limit else limit
        if v + self._ripple_lo >= 0.0 and v + self._ripple_hi <= limit * shunt:
            # nothing clipped: the ripple's mean is zero, so its mean square adds to the mean's
            return math.sqrt(v * v + self._ripple_ms) / shunt
        heat = 0.0
        for r, w in zip(self._ripple, self._weights):
            i = (v + r) / shunt
            if i > limit:
                i = limit
            elif i < 0.0:
                i = 0.0
            heat += w * i * i
        return math.sqrt(heat)
