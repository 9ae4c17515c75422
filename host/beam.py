"""The SMA soft-beam bench of seed chapter 4, as the host sees it: its wiring, the two SMA current
drivers and the two strain gauges read through an ADS1115.

Wiring (seed sect. 4.5.2, Fig. 4.6):

=====================  ========================================================================
signal                 where
=====================  ========================================================================
gauge 1 conditioning   ADS1115 (0x48, ADDR → GND) AIN0, single-ended: 2.5 V + gain × V(gauge 1)
gauge 2 conditioning   ADS1115 AIN1, single-ended
coil A driver          Uno PWM pin 5 → 30 Hz low-pass → current set point; pulls towards +θ
coil B driver          Uno PWM pin 6; pulls towards −θ
=====================  ========================================================================

A higher PWM sets a higher coil current, up to the driver's ≈700 mA (the MOSFET saturates there;
how many PWM counts that takes depends on the driver's shunt, which the host cannot see); both
coils share a 6 V / 1 A supply. The beam's angle range is ±60° (sect. 4.2.3); commanded angles outside it are
refused (:func:`check_angle`) before anything is sent.

Sensing: :class:`BeamSensor` streams AIN0 and AIN1 in continuous mode at a 50 ms sampling interval,
so a frame with both gauges arrives every 100 ms: the 10 Hz of the thesis's controller. Time is the
board's cadence (frame k at k × 100 ms); nothing here sleeps or reads the wall clock.

Ground truth (the calibration jig and the printed angle scale, sect. 4.5.1/4.6) is not on the
serial link. A port may carry it as ``port.instruments`` (a dict with ``"angle_jig"``:
``hold_deg(angle)``, ``release()``, and ``"angle_scale"``: ``read_deg()``), as an emulated bench
does; :func:`instruments_of` finds it by duck typing and never imports anything. A real bench has
none: then a person positions the beam (``host/beam_calibration.py``).
"""

from __future__ import annotations

import math
from typing import Any, Mapping

from host.ads1115 import ADS1115, ADS1115Stream, DataRate, Frame, Mux, Pga
from host.errors import ExperimentError
from host.firmata import Firmata

#: the beam's range of motion, degrees either way (sect. 4.2.3)
ANGLE_LIMIT_DEG = 60.0
#: full scale of the angle, for the "% of full scale" the thesis quotes (−60° … +60°)
FULL_SCALE_DEG = 2 * ANGLE_LIMIT_DEG

ADS1115_ADDRESS = 0x48
#: how the two gauges reach the ADS1115 (issue: "two single-ended or differential channels"):
#: - ``single``: AIN0 and AIN1 against GND. The conditioning outputs are 2.5 V + the amplified
#:   gauge voltage (3.4-3.6 V on the emulated beams over ±60°), inside ±4.096 V (125 µV per count).
#: - ``differential``: AIN0 and AIN1 each against AIN3, where the board's 2.50 V reference is wired:
#:   only the amplified gauge voltage (0.9-1.1 V), inside ±2.048 V (62.5 µV per count), and the
#:   reference's own drift cancels. Eq. 4.1 is fitted to whichever voltages were read, so a
#:   calibration holds only for the inputs it was made with (it records them).
GAUGE_INPUTS: dict[str, tuple[tuple[Mux, Mux], Pga]] = {
    "single": ((Mux.AIN0, Mux.AIN1), Pga.FS_4_096V),
    "differential": ((Mux.AIN0_AIN3, Mux.AIN1_AIN3), Pga.FS_2_048V),
}
GAUGE_DATA_RATE = DataRate.SPS_128
#: Firmata sampling interval; with two channels a frame (both gauges) every 2 × 50 ms = 10 Hz
SAMPLING_INTERVAL_MS = 50
CONTROL_HZ = 1000.0 / (SAMPLING_INTERVAL_MS * 2)

COIL_A_PIN = 5      # towards positive angles
COIL_B_PIN = 6      # towards negative angles
PWM_MAX = 255
#: the host's current cap (default for every driving command): the highest PWM whose coil current
#: the 0.25 mm coils carry continuously below the bench's 150 °C overheating limit. Through the
#: driver of Fig. 4.6(c) with its 1 Ω shunt, PWM 32 on a Timer0 pin sets (33/256)·5 V = 0.645 A,
#: a steady ~143 °C in still air; PWM 33 (0.664 A) settles at ~151 °C, and the MOSFET's 700 mA
#: (from PWM 35) at ~165 °C, which the thesis's gains would hold for as long as a target stays out
#: of reach (firmware_sim/sma_driver.py, plants/sma.py). Fig. 4.8's 0.6 A is PWM 30. A bench with
#: another shunt or wire needs its own cap (--max-pwm).
SAFE_MAX_PWM = 32

COILS = {"a": COIL_A_PIN, "b": COIL_B_PIN}
#: how long :meth:`SMADrivers.safe_off` waits for the board to confirm the coils are off
OFF_CONFIRM_S = 1.0


def check_angle(angle_deg: float, what: str = "commanded angle") -> float:
    """Refuse an angle outside ±60° (one line, ValueError)."""
    if not (isinstance(angle_deg, (int, float)) and math.isfinite(angle_deg)):
        raise ValueError(f"{what} must be a finite number of degrees, got {angle_deg!r}")
    if abs(angle_deg) > ANGLE_LIMIT_DEG + 1e-9:
        raise ValueError(f"{what} {angle_deg:g}° is outside the beam's range of ±{ANGLE_LIMIT_DEG:g}°")
    return float(angle_deg)


def check_pwm(value: int, what: str = "PWM") -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= PWM_MAX:
        raise ValueError(f"{what} must be a whole number 0..{PWM_MAX}, got {value!r}")
    return value


def parse_coil(name: str) -> str:
    c = str(name).strip().lower()
    if c not in COILS:
        raise ValueError(f"unknown coil {name!r}; use a (pin {COIL_A_PIN}, +θ) or b (pin {COIL_B_PIN}, −θ)")
    return c


def instruments_of(firmata: Firmata) -> Mapping[str, Any] | None:
    """The port's ground-truth instruments, if it has any (duck typing; None on a real bench)."""
    inst = getattr(firmata.port, "instruments", None)
    return inst if isinstance(inst, Mapping) else None


class SMADrivers:
    """The two SMA current drivers: one coil at a time, PWM capped at `max_pwm`.

    Writes go out only when a value changes; switching sides sets the active coil to 0 before the
    other one is driven, so the two are never on together.
    """

    def __init__(self, firmata: Firmata, *, max_pwm: int = SAFE_MAX_PWM,
                 pin_a: int = COIL_A_PIN, pin_b: int = COIL_B_PIN):
        self.firmata = firmata
        self.max_pwm = check_pwm(max_pwm, "max PWM")
        self.pins = {"a": pin_a, "b": pin_b}
        self.pwm = {"a": None, "b": None}      # None: not written yet

    def setup(self) -> None:
        """Both pins to PWM mode, both coils off."""
        for pin in self.pins.values():
            self.firmata.set_pin_mode(pin, "PWM")
        self.pwm = {"a": None, "b": None}
        self.off()

    def _write(self, coil: str, value: int) -> None:
        if self.pwm[coil] != value:
            self.firmata.analog_write(self.pins[coil], value)
            self.pwm[coil] = value

    def drive(self, pwm_a: int, pwm_b: int) -> tuple[int, int]:
        """Set both coils (one must be 0); values above the cap are clamped to it. Returns what was set."""
        a = min(check_pwm(pwm_a, "coil A PWM"), self.max_pwm)
        b = min(check_pwm(pwm_b, "coil B PWM"), self.max_pwm)
        if a and b:
            raise ValueError("the SMA coils are driven one at a time: one of the two PWMs must be 0")
        # the coil going to 0 first, so both are never on together
        for coil, v in sorted((("a", a), ("b", b)), key=lambda cv: cv[1]):
            self._write(coil, v)
        return a, b

    def drive_coil(self, coil: str, pwm: int) -> tuple[int, int]:
        return self.drive(pwm, 0) if parse_coil(coil) == "a" else self.drive(0, pwm)

    def off(self) -> None:
        for coil in ("a", "b"):
            self._write(coil, 0)

    def safe_off(self) -> bool:
        """Both coils to 0, ignoring any error (for cleanup paths). True only if the board then
        answered a query (:meth:`Firmata.sync`, within :data:`OFF_CONFIRM_S`): StandardFirmata
        handles its input in order, so the answer means the writes were carried out. A board
        that stopped answering (hung, rebooting) may still be driving a coil."""
        try:
            self.pwm = {"a": None, "b": None}
            self.off()
            self.firmata.sync(min(self.firmata.reply_timeout_s, OFF_CONFIRM_S))
            return True
        except Exception:
            return False


def parse_inputs(name: str) -> str:
    n = str(name).strip().lower()
    if n not in GAUGE_INPUTS:
        raise ValueError(f"unknown gauge inputs {name!r}; one of {', '.join(GAUGE_INPUTS)}")
    return n


class ClippedReading(ExperimentError):
    """A gauge input reads the converter's full scale: the code is not the gauge's voltage, and eq. 4.1
    on it would give an angle the beam is not at."""


class BeamSensor:
    """The two strain gauges through the ADS1115 (`inputs`: see ``GAUGE_INPUTS``), streamed at
    10 Hz frames."""

    def __init__(self, firmata: Firmata, *, address: int = ADS1115_ADDRESS, inputs: str = "single",
                 interval_ms: int = SAMPLING_INTERVAL_MS, timeout_s: float | None = None):
        self.adc = ADS1115(firmata, address)
        self.inputs = parse_inputs(inputs)
        self.channels, self.pga = GAUGE_INPUTS[self.inputs]
        self.interval_ms = interval_ms
        self.timeout_s = timeout_s
        self._stream: ADS1115Stream | None = None

    def ensure_present(self) -> None:
        """Raises :class:`host.errors.NoDevice` unless the ADS1115 answers."""
        self.adc.ensure_present()

    def stream(self) -> ADS1115Stream:
        return self.adc.stream(self.channels, self.interval_ms, pga=self.pga, data_rate=GAUGE_DATA_RATE,
                               timeout_s=self.timeout_s)

    def check_frame(self, frame: Frame) -> None:
        """Raise :class:`ClippedReading` if a channel of `frame` reads the converter's full scale
        (+32767 or -32768). A gauge in working order never gets there (3.4-3.6 V on the single-ended
        inputs' ±4.096 V, within ±0.2 V of the reference on the differential ones' ±2.048 V); an open
        gauge wire drives the conditioning output to its rail, and an unwired reference leaves AIN3
        floating."""
        for mux, code in zip(self.channels, frame.codes):
            if code in (0x7FFF, -0x8000):
                hint = ("is the conditioning board's 2.5 V reference wired to AIN3?" if self.inputs == "differential"
                        else "is a gauge wire open, or the conditioning output above the converter's range?")
                raise ClippedReading(f"ADS1115 {mux.name} reads its full scale ({code:+d}, "
                                     f"±{self.pga.full_scale_v:g} V): {hint}")
