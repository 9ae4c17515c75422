"""Calibration of a robotic skin (seed 7.3.1, 7.3.2, 7.4.1): sensor fits, actuator fits, radius,
segment length and unique initial lengths; saved as one JSON document.

Sensors (7.3.1). Each sensor's gauge length is stretched from 95 mm to 120 mm in steps of 2.5 mm;
three readings are taken at each step and the sweep is repeated ten times (30 readings per step).
The mean count at each step is fitted by least squares with

    IC_i = a0,i · l_s,i + a1,i          (7.3.1; l in mm, a0 in IC/mm, a1 in IC)

The board answers its *previous* measurement, so after each move the first
:data:`DISCARD_READINGS` readings are dropped (they may have been taken before the move).

Actuators (7.3.2). Each actuator is held at 110 mm, inflated to a constant pressure and contracted
to 70 mm, at 10, 15, 20 and 25 psi (the Instron's 40 mm/min sweep is taken here as holds every
2.5 mm, each read after the force has settled); the force is fitted with

    F_i = b0,i + b1,i·p_i + b2,i·l_a,i + b3,i·p_i·l_a,i + b4,i·l_a,i²      (7.3; F in N, p in psi,
                                                                             l in mm)

using the regulator's measured pressure over each hold (the set point is what the regulator aims
at; the reading is what the actuator had).

Radius (7.4.1):  r = (l_s,h + c + Δskin) / 2π   (7.4), with l_s,h the mean of the two horizontal
sensors, c = 27.5 mm the inextensible tabs and Δskin the unobserved stretch of the spandex ("measured
manually when needed"). Segment length and unique initial lengths (7.4.1): with every actuator
vented, the four vertical sensors' mean lengths are l0,1…l0,4 and l_seg is their mean.

Positioning and ground truth. On an emulated rig the port carries ``port.instruments`` (duck typed,
nothing imported):

- ``"tensile_fixture"``: ``hold(address, length_m)`` stretches the loose sensor of the board at
  `address` to that gauge length (the host then reads the board over I2C as usual); ``release()``;
- ``"actuator_fixture"``: ``hold(address, length_m)`` holds the actuator driven by the regulator at
  `address`; ``force_n()`` reads the load cell (the host sets pressures through the regulator);
- ``"ruler"``: ``delta_skin_m(skin) -> float``;
- ``"camera"``: ``capture() -> {"segments": [{"kx_per_m", "ky_per_m"}, …], "tip_m": [x, y, z]}``
  (used by the evidence tests and by :func:`camera_offset`, never by a controller).

On a real bench an operator is asked on stderr and answers on stdin (as ``host/beam_calibration.py``).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence, TextIO

import numpy as np

from host.jsonfile import read_json, write_json
from host.capsensor import SATURATED, CapSensor, CapStream, interleave
from host.errors import ExperimentError, HostError
from host.firmata import Firmata
from host.regulator import PressureStream, Regulator
from host.skin import LAB_LAYOUTS, Skin, SkinLayout, instruments_of, second_moment_m4, venting
from host.skin_estimation import THESIS_OFFSET_PER_M, Estimator
from host.units import psi_to_kpa

FILE_FORMAT = "softloop-skin-calibration"
FILE_VERSION = 1

#: 7.3.1: 95 … 120 mm in 2.5 mm steps, 3 readings × 10 repetitions
SENSOR_LENGTHS_MM = tuple(95.0 + 2.5 * k for k in range(11))
SENSOR_REPEATS = 10
READINGS_PER_STEP = 3
DISCARD_READINGS = 2
#: 7.3.2: 10, 15, 20, 25 psi, from 110 mm to 70 mm
ACTUATOR_PRESSURES_PSI = (10.0, 15.0, 20.0, 25.0)
ACTUATOR_LENGTHS_MM = tuple(110.0 - 2.5 * k for k in range(17))
#: 7.4 (eq. 7.4): the polystyrene tabs' inextensible length
TAB_LENGTH_M = 27.5e-3
#: pressure counts as reached when every reading of the last 0.5 s is within this many psi of the set
#: point (the regulator's bang-bang limit cycle spans ±0.9 psi with the paper's half band of 2 counts)
PRESSURE_BAND_PSI = 1.5


# ---------------------------------------------------------------------------------------------
# fits


@dataclass(frozen=True)
class SensorFit:
    """IC = a0·l + a1 (l in mm) of one board, and the range of lengths it was fitted over."""
    address: int
    name: str
    a0: float            # IC per mm
    a1: float            # IC
    lo_m: float
    hi_m: float
    rmse_ic: float = math.nan
    n: int = 0
    points: tuple[tuple[float, float], ...] = ()     # (length m, mean IC) per step

    def counts(self, length_m: float) -> float:
        return self.a0 * length_m * 1e3 + self.a1

    def length_m(self, counts: float) -> float:
        """The inverse of the fit: sensor length (m) of a count."""
        return (counts - self.a1) / self.a0 * 1e-3

    def as_dict(self) -> dict[str, Any]:
        return {"address": self.address, "name": self.name, "a0_ic_per_mm": self.a0, "a1_ic": self.a1,
                "range_m": [self.lo_m, self.hi_m], "rmse_ic": self.rmse_ic, "n": self.n,
                "points": [list(p) for p in self.points]}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "SensorFit":
        lo, hi = d["range_m"]
        a0, a1 = float(d["a0_ic_per_mm"]), float(d["a1_ic"])
        if not (math.isfinite(a0) and a0 > 0.0 and math.isfinite(a1)):
            raise ValueError(f"sensor fit at I2C address {d['address']}: a0 must be a finite count per mm > 0 "
                             f"and a1 finite (got {a0}, {a1})")
        if not 0.0 < float(lo) < float(hi):
            raise ValueError(f"sensor fit at I2C address {d['address']}: its calibrated range must run from a "
                             f"shorter to a longer length (got {lo} to {hi} m)")
        return cls(int(d["address"]), str(d["name"]), a0, a1,
                   float(lo), float(hi), float(d.get("rmse_ic") if d.get("rmse_ic") is not None else math.nan),
                   int(d.get("n", 0)), tuple(tuple(map(float, p)) for p in d.get("points", [])))


def fit_sensor(lengths_m: Sequence[float], counts: Sequence[float], *, address: int = 0,
               name: str = "") -> SensorFit:
    """Least-squares fit of IC = a0·l + a1 (7.3.1), l in mm."""
    l_mm = np.asarray(lengths_m, dtype=float) * 1e3
    y = np.asarray(counts, dtype=float)
    if l_mm.shape != y.shape or l_mm.ndim != 1:
        raise ValueError("lengths and counts must be 1-D and of equal length")
    if l_mm.size < 2 or np.ptp(l_mm) == 0:
        raise ValueError("the sensor fit needs at least two different lengths")
    X = np.column_stack([l_mm, np.ones_like(l_mm)])
    (a0, a1), *_ = np.linalg.lstsq(X, y, rcond=None)
    if not a0 > 0:
        raise ExperimentError(f"{name or 'sensor'}: its count does not grow with length "
                              f"(a0 = {a0:.3g} IC/mm); is the board on the sensor that was stretched?")
    resid = y - X @ np.array([a0, a1])
    return SensorFit(address, name, float(a0), float(a1), float(l_mm.min() * 1e-3), float(l_mm.max() * 1e-3),
                     float(math.sqrt(np.mean(resid ** 2))), int(y.size))


@dataclass(frozen=True)
class ActuatorFit:
    """Eq. 7.3 of one actuator: F = b0 + b1·p + b2·l + b3·p·l + b4·l² (F N, p psi, l mm)."""
    address: int
    name: str
    b: tuple[float, float, float, float, float]
    rmse_n: float = math.nan
    n: int = 0

    def force_n(self, p_psi: float, l_mm: float) -> float:
        """Eq. 7.3."""
        b0, b1, b2, b3, b4 = self.b
        return b0 + b1 * p_psi + b2 * l_mm + b3 * p_psi * l_mm + b4 * l_mm ** 2

    def pressure_psi(self, force_n: float, l_mm: float) -> float:
        """Eq. 7.5: the pressure that gives `force_n` at length `l_mm` (NaN where eq. 7.3 has no
        pressure dependence at that length)."""
        b0, b1, b2, b3, b4 = self.b
        den = b1 + b3 * l_mm
        if abs(den) < 1e-12:
            return math.nan
        return (force_n - b0 - b2 * l_mm - b4 * l_mm ** 2) / den

    def as_dict(self) -> dict[str, Any]:
        return {"address": self.address, "name": self.name,
                "b": dict(zip(("b0", "b1", "b2", "b3", "b4"), self.b)),
                "units": {"F": "N", "p": "psi", "l": "mm"}, "rmse_n": self.rmse_n, "n": self.n}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "ActuatorFit":
        b = d["b"]
        coefficients = tuple(float(b[k]) for k in ("b0", "b1", "b2", "b3", "b4"))
        if not all(math.isfinite(v) for v in coefficients):
            raise ValueError(f"actuator fit at I2C address {d['address']}: eq. 7.3 coefficients must be finite")
        return cls(int(d["address"]), str(d["name"]), coefficients,
                   float(d.get("rmse_n") if d.get("rmse_n") is not None else math.nan), int(d.get("n", 0)))


def fit_actuator(p_psi: Sequence[float], l_mm: Sequence[float], force_n: Sequence[float], *,
                 address: int = 0, name: str = "") -> ActuatorFit:
    """Least-squares fit of eq. 7.3."""
    p = np.asarray(p_psi, dtype=float)
    length = np.asarray(l_mm, dtype=float)
    f = np.asarray(force_n, dtype=float)
    if not (p.shape == length.shape == f.shape) or p.ndim != 1:
        raise ValueError("pressures, lengths and forces must be 1-D and of equal length")
    X = np.column_stack([np.ones_like(p), p, length, p * length, length ** 2])
    if p.size < 5 or np.linalg.matrix_rank(X) < 5:
        raise ExperimentError(f"{name or 'actuator'}: eq. 7.3 needs several pressures and lengths "
                              f"(got {p.size} points)")
    b, *_ = np.linalg.lstsq(X, f, rcond=None)
    resid = f - X @ b
    return ActuatorFit(address, name, tuple(float(v) for v in b), float(math.sqrt(np.mean(resid ** 2))),
                       int(f.size))


def radius_eq_7_4(l_sh_m: float, delta_skin_m: float = 0.0, c_m: float = TAB_LENGTH_M) -> float:
    """Eq. 7.4: r = (l_s,h + c + Δskin)/2π."""
    return (l_sh_m + c_m + delta_skin_m) / (2.0 * math.pi)


# ---------------------------------------------------------------------------------------------
# the calibration document


@dataclass(frozen=True)
class SkinCalibration:
    layout: SkinLayout
    sensors: dict[int, SensorFit]
    actuators: dict[int, ActuatorFit]
    horizontal_lengths_m: tuple[float, float] = (math.nan, math.nan)
    delta_skin_m: float = 0.0
    radius_m: float = math.nan
    rest_lengths_m: tuple[float, float, float, float] = (math.nan,) * 4
    offset_per_m: float = THESIS_OFFSET_PER_M
    kb_n_m2: float | None = None              # learned bending stiffness (host/skin_learning.py)
    learning: dict[str, Any] | None = None

    @property
    def l_seg_m(self) -> float:
        return float(np.mean(self.rest_lengths_m))

    def sensor(self, address: int) -> SensorFit:
        try:
            return self.sensors[address]
        except KeyError:
            raise ValueError(f"the calibration has no fit for the board at I2C address {address}") from None

    def vertical_fits(self) -> list[SensorFit]:
        return [self.sensor(a) for a in self.layout.vertical]

    def actuator(self, i: int) -> ActuatorFit:
        """Actuator i (1–4)."""
        a = self.layout.regulators[i - 1]
        try:
            return self.actuators[a]
        except KeyError:
            raise ValueError(f"the calibration has no eq. 7.3 fit for actuator {i} of skin "
                             f"{self.layout.skin}") from None

    def estimator(self, *, offset: float | None = None, **kw) -> Estimator:
        if not all(math.isfinite(v) for v in self.rest_lengths_m) or not math.isfinite(self.radius_m):
            raise ValueError(f"skin {self.layout.skin}: the calibration lacks the radius or the initial lengths")
        ranges = tuple((f.lo_m, f.hi_m) for f in self.vertical_fits())
        return Estimator(tuple(self.rest_lengths_m), self.radius_m,        # type: ignore[arg-type]
                         self.offset_per_m if offset is None else offset, ranges, **kw)

    @property
    def second_moment_m4(self) -> float:
        return second_moment_m4(self.radius_m)

    def as_dict(self) -> dict[str, Any]:
        return {"skin": self.layout.skin, "layout": self.layout.as_dict(),
                "sensors": [self.sensors[a].as_dict() for a in self.layout.boards if a in self.sensors],
                "actuators": [self.actuators[a].as_dict() for a in self.layout.regulators if a in self.actuators],
                "horizontal_lengths_m": list(self.horizontal_lengths_m), "delta_skin_m": self.delta_skin_m,
                "tab_length_m": TAB_LENGTH_M, "radius_m": self.radius_m,
                "rest_lengths_m": list(self.rest_lengths_m), "l_seg_m": self.l_seg_m,
                "offset_per_m": self.offset_per_m, "kb_n_m2": self.kb_n_m2,
                "kb_kn_mm2": None if self.kb_n_m2 is None else self.kb_n_m2 * 1e3,
                "learning": self.learning}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "SkinCalibration":
        layout = SkinLayout.from_dict(d["layout"])
        sensors = {f.address: f for f in (SensorFit.from_dict(s) for s in d.get("sensors", []))}
        acts = {f.address: f for f in (ActuatorFit.from_dict(a) for a in d.get("actuators", []))}
        nan = math.nan

        def num(v):
            return nan if v is None else float(v)
        n = layout.skin
        for what, fits, own in (("sensor", sensors, layout.boards), ("actuator", acts, layout.regulators)):
            stray = sorted(set(fits) - set(own))
            if stray:
                raise ValueError(f"skin {n}: a {what} fit at I2C address {stray[0]}, which is not one of the skin's")
        unfitted = [a for a in layout.vertical if a not in sensors]
        if unfitted:
            raise ValueError(f"skin {n}: no fit for {layout.sensor_name(unfitted[0])}")
        rest = tuple(num(v) for v in d.get("rest_lengths_m", [nan] * 4))
        radius, kb = num(d.get("radius_m")), None if d.get("kb_n_m2") is None else float(d["kb_n_m2"])
        if len(rest) != 4 or not all(math.isnan(v) or 0.0 < v < math.inf for v in rest):
            raise ValueError(f"skin {n}: four positive initial lengths are needed, got {list(rest)}")
        if not (math.isnan(radius) or 0.0 < radius < math.inf):
            raise ValueError(f"skin {n}: the segment radius must be positive, got {radius}")
        if kb is not None and not 0.0 < kb < math.inf:
            raise ValueError(f"skin {n}: the learned Kb must be positive, got {kb} N m^2")
        return cls(layout, sensors, acts, tuple(num(v) for v in d.get("horizontal_lengths_m", [nan, nan])),
                   float(d.get("delta_skin_m", 0.0)), radius, rest,   # type: ignore[arg-type]
                   float(d.get("offset_per_m", THESIS_OFFSET_PER_M)), kb, d.get("learning"))


@dataclass(frozen=True)
class Calibration:
    """Every skin of a robot (skin 1 = the bottom segment)."""
    skins: tuple[SkinCalibration, ...]
    meta: dict = field(default_factory=dict, compare=False)

    def skin(self, n: int) -> SkinCalibration:
        for s in self.skins:
            if s.layout.skin == n:
                return s
        raise ValueError(f"the calibration has no skin {n}")

    def with_skin(self, cal: SkinCalibration) -> "Calibration":
        return replace(self, skins=tuple(cal if s.layout.skin == cal.layout.skin else s for s in self.skins))

    def as_dict(self) -> dict[str, Any]:
        return {"format": FILE_FORMAT, "version": FILE_VERSION,
                "equations": {"sensor": "7.3.1: IC = a0*l + a1 (l in mm)",
                              "actuator": "7.3: F = b0 + b1*p + b2*l + b3*p*l + b4*l^2 (F N, p psi, l mm)",
                              "radius": "7.4: r = (l_sh + c + delta_skin)/(2*pi)"},
                **self.meta, "skins": [s.as_dict() for s in self.skins]}

    def save(self, path: str | Path) -> None:
        write_json(path, _finite(self.as_dict()))

    @classmethod
    def from_dict(cls, doc: Any, source: str = "calibration") -> "Calibration":
        if not isinstance(doc, dict) or doc.get("format") != FILE_FORMAT:
            raise ValueError(f"{source}: not a skin calibration (no \"format\": \"{FILE_FORMAT}\")")
        if doc.get("version") != FILE_VERSION:
            raise ValueError(f"{source}: version {doc.get('version')!r}, this softloop reads version {FILE_VERSION}")
        try:
            skins = tuple(SkinCalibration.from_dict(s) for s in doc["skins"])
        except (KeyError, TypeError, ValueError, OverflowError) as exc:   # (int() of an inf: Overflow)
            raise ValueError(f"{source}: not a usable skin calibration (missing or bad field: {exc})") from None
        if not skins:
            raise ValueError(f"{source}: no skins")
        meta = {k: doc[k] for k in ("port", "repeats", "seed", "offset_from") if k in doc}
        return cls(skins, meta)

    @classmethod
    def load(cls, path: str | Path) -> "Calibration":
        return cls.from_dict(read_json(path, "calibration"), str(path))


def _finite(obj):
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def load_calibration(path: str | Path) -> Calibration:
    return Calibration.load(path)


# ---------------------------------------------------------------------------------------------
# instruments or an operator


class Operator:
    """A person at the bench: asked on `prompt_to`, answering on `answers`."""

    def __init__(self, answers: TextIO, prompt_to: TextIO):
        self.answers, self.prompt_to = answers, prompt_to

    def ask(self, text: str) -> str:
        self.prompt_to.write(text + "\n")
        self.prompt_to.flush()
        line = self.answers.readline()
        if not line:
            raise ExperimentError(f"calibration needs an operator: input ended at \"{text}\"")
        return line.strip()

    def ask_number(self, text: str) -> float:
        while True:
            s = self.ask(text)
            try:
                v = float(s)
            except ValueError:
                self.prompt_to.write(f"not a number: {s!r}\n")
                continue
            if math.isfinite(v):
                return v


class TensileFixture:
    """Stretch one loose sensor to a gauge length: the rig's fixture, or an operator at the Instron."""

    def __init__(self, fixture: Any | None, operator: Operator | None):
        self.fixture, self.operator = fixture, operator

    def hold(self, sensor: CapSensor, length_m: float) -> None:
        if self.fixture is not None:
            self.fixture.hold(sensor.address, length_m)
        else:
            self.operator.ask(f"stretch {sensor.name} (board {sensor.address}) to a gauge length of "
                              f"{length_m * 1e3:.1f} mm and press Enter")

    def release(self, sensor: CapSensor | None = None, done: bool = True) -> None:
        """Let the sensor go; `done`: its sweeps were completed (an operator is told either way)."""
        if self.fixture is not None:
            rel = getattr(self.fixture, "release", None)
            if rel is not None:
                rel()
        elif self.operator is not None and sensor is not None:
            self.operator.prompt_to.write(f"{sensor.name}: {'done' if done else 'stopped'}, release it\n")


class ActuatorFixture:
    def __init__(self, fixture: Any | None, operator: Operator | None):
        self.fixture, self.operator = fixture, operator

    def hold(self, address: int, name: str, length_m: float) -> None:
        if self.fixture is not None:
            self.fixture.hold(address, length_m)
        else:
            self.operator.ask(f"hold {name} (regulator {address}) at {length_m * 1e3:.1f} mm and press Enter")

    def force_n(self, name: str) -> float:
        if self.fixture is not None:
            return float(self.fixture.force_n())
        return self.operator.ask_number(f"{name}: type the load cell's force in N and press Enter")

    def release(self) -> None:
        if self.fixture is not None:
            rel = getattr(self.fixture, "release", None)
            if rel is not None:
                rel()


def _tools(firmata: Firmata, answers: TextIO | None, prompt_to: TextIO | None):
    inst = instruments_of(firmata) or {}
    op = Operator(answers or sys.stdin, prompt_to or sys.stderr)
    return inst, op


def delta_skin_m(firmata: Firmata, skin: int, *, answers: TextIO | None = None,
                 prompt_to: TextIO | None = None) -> float:
    """Δskin of eq. 7.4: the rig's ruler, or an operator's measurement (mm)."""
    inst, op = _tools(firmata, answers, prompt_to)
    ruler = inst.get("ruler")
    if ruler is not None:
        return float(ruler.delta_skin_m(skin))
    return op.ask_number(f"skin {skin}: measure the spandex stretch not covered by the horizontal "
                         "sensors (Δskin of eq. 7.4) and type it in mm") * 1e-3


# ---------------------------------------------------------------------------------------------
# the procedures


def _metronome(firmata: Firmata, layout: SkinLayout) -> int:
    return layout.regulators[0]


def _reading(stream: CapStream, sensor: CapSensor, discard: int, n: int, what: str) -> list[int]:
    sensor.reset()
    for _ in range(discard):
        stream.next()
    out = []
    for _ in range(n):
        frame = stream.next()
        r = frame.readings[sensor.address]
        if r.raw is None:
            raise sensor.no_answer()
        if r.raw >= SATURATED or r.raw <= 0:
            raise ExperimentError(f"{sensor.label} reads {r.raw} at {what}: "
                                  f"{'saturated' if r.raw >= SATURATED else 'no measurement'}")
        out.append(int(r.raw))
    return out


def calibrate_sensor(firmata: Firmata, sensor: CapSensor, fixture: TensileFixture, *, metronome: int,
                     lengths_mm: Sequence[float] = SENSOR_LENGTHS_MM, repeats: int = SENSOR_REPEATS,
                     readings: int = READINGS_PER_STEP, discard: int = DISCARD_READINGS,
                     progress: Callable[[str], None] = lambda s: None) -> SensorFit:
    """7.3.1 for one sensor: `repeats` sweeps over `lengths_mm`, `readings` per step."""
    if repeats < 1 or readings < 1:
        raise ValueError("repeats and readings must be at least 1")
    sums: dict[float, list[int]] = {float(l): [] for l in lengths_mm}
    sensor.ensure_present()
    progress(f"{sensor.name}: {repeats} sweeps of {len(lengths_mm)} lengths")
    swept = False
    try:
        with CapStream(firmata, [sensor], metronome=metronome, frame_ms=10, slot_ms=10) as stream:
            for rep in range(repeats):
                for l_mm in lengths_mm:
                    fixture.hold(sensor, l_mm * 1e-3)
                    sums[float(l_mm)] += _reading(stream, sensor, discard, readings, f"{l_mm:g} mm")
        swept = True
    finally:
        fixture.release(sensor, swept)
        sensor.reset()
    ls = sorted(sums)
    fit = fit_sensor([l * 1e-3 for l in ls], [float(np.mean(sums[l])) for l in ls],
                     address=sensor.address, name=sensor.name)
    return replace(fit, points=tuple((l * 1e-3, float(np.mean(sums[l]))) for l in ls),
                   n=sum(len(v) for v in sums.values()))


def _settle_pressure(firmata: Firmata, reg: Regulator, target_psi: float, *, timeout_s: float = 10.0,
                     hold_s: float = 0.5) -> None:
    """Stream the regulator until its pressure has stayed within the band for `hold_s`."""
    with PressureStream(firmata, [reg.address], 10) as ps:
        inside = 0.0
        t_end = None
        for s in ps:
            if t_end is None:
                t_end = s.t_s + timeout_s
            psi = s.kpa / psi_to_kpa(1.0)
            inside = inside + ps.interval_s if abs(psi - target_psi) <= PRESSURE_BAND_PSI else 0.0
            if inside >= hold_s:
                return
            if s.t_s > t_end:
                raise ExperimentError(f"the regulator at I2C address {reg.address} did not reach "
                                      f"{target_psi:g} psi within {timeout_s:g} s (reads {psi:.1f} psi)")


def _hold_reading(firmata: Firmata, reg: Regulator, name: str, fixture: "ActuatorFixture",
                  seconds: float) -> tuple[float, float]:
    """Mean pressure (psi) and force (N) over `seconds` of 10 ms pressure samples: the bang-bang
    regulator's limit cycle moves both, so the load cell is read at every sample (an operator
    reads it once)."""
    forces = []
    with PressureStream(firmata, [reg.address], 10) as ps:
        samples = ps.run_for(seconds)
        if fixture.fixture is not None:
            forces.append(fixture.force_n(name))
            for _ in range(len(samples) - 1):
                samples.append(ps.next())
                forces.append(fixture.force_n(name))
    if not forces:
        forces.append(fixture.force_n(name))
    return float(np.mean([s.kpa for s in samples])) / psi_to_kpa(1.0), float(np.mean(forces))


def characterize_actuator(firmata: Firmata, reg: Regulator, name: str, fixture: ActuatorFixture, *,
                          pressures_psi: Sequence[float] = ACTUATOR_PRESSURES_PSI,
                          lengths_mm: Sequence[float] = ACTUATOR_LENGTHS_MM, settle_s: float = 0.3,
                          average_s: float = 0.5,
                          progress: Callable[[str], None] = lambda s: None) -> ActuatorFit:
    """7.3.2 for one actuator: for each pressure, hold it from 110 mm down to 70 mm and read the force."""
    reg.ensure_present()
    ps, ls, fs = [], [], []
    swept = False
    try:
        reg.set_mode("auto")
        for p in pressures_psi:
            progress(f"{name}: {p:g} psi")
            fixture.hold(reg.address, name, lengths_mm[0] * 1e-3)
            reg.set_setpoint(p, "psi")
            _settle_pressure(firmata, reg, p)
            for l_mm in lengths_mm:
                fixture.hold(reg.address, name, l_mm * 1e-3)
                _hold_reading(firmata, reg, name, fixture, settle_s)          # let the chamber settle
                p_meas, f_meas = _hold_reading(firmata, reg, name, fixture, average_s)
                ps.append(p_meas)
                fs.append(f_meas)
                ls.append(float(l_mm))
        swept = True
    finally:
        try:
            reg.set_setpoint(0.0, "psi")
            try:        # vented before it goes back on the skin (full, it would yank the segment)
                _settle_pressure(firmata, reg, 0.0)
            except HostError:
                if swept:
                    raise   # (after a failed sweep the error in flight is the one to report)
        finally:
            fixture.release()
    return fit_actuator(ps, ls, fs, address=reg.address, name=name)


def skin_stream(firmata: Firmata, skins: Sequence[Skin], *, vertical_only: bool = False, **kw) -> CapStream:
    """One stream over the boards of every skin (interleaved), metronome = skin 1's first regulator."""
    groups = [list(s.layout.vertical if vertical_only else s.layout.boards) for s in skins]
    order = interleave(groups)
    by_addr = {a: s.sensors[a] for s in skins for a in s.layout.boards}
    regs = [a for s in skins for a in s.layout.regulators]
    return CapStream(firmata, [by_addr[a] for a in order], metronome=regs[0], regulators=regs[1:], **kw)


def rest_lengths(firmata: Firmata, skins: Sequence[Skin], fits: Mapping[int, SensorFit], *,
                 seconds: float = 2.0, settle_s: float = 1.0) -> dict[int, float]:
    """Mean length (m) of every board, actuators vented (7.4.1)."""
    for s in skins:
        for a in s.layout.boards:
            s.sensors[a].reset()
    with skin_stream(firmata, skins) as stream:
        stream.frames_for(settle_s)
        frames = stream.frames_for(seconds)
    out = {}
    for s in skins:
        for a in s.layout.boards:
            vals = [f.filtered(a) for f in frames]
            vals = [v for v in vals if v is not None]
            if not vals:
                raise ExperimentError(f"{s.sensors[a].label}: no usable reading at rest")
            out[a] = fits[a].length_m(float(np.mean(vals)))
    return out


def calibrate(firmata: Firmata, layouts: Sequence[SkinLayout] = LAB_LAYOUTS[:1], *,
              sensor_repeats: int = SENSOR_REPEATS, sensor_lengths_mm: Sequence[float] = SENSOR_LENGTHS_MM,
              actuator_pressures_psi: Sequence[float] = ACTUATOR_PRESSURES_PSI,
              actuator_lengths_mm: Sequence[float] = ACTUATOR_LENGTHS_MM,
              offset_per_m: float | None = None, answers: TextIO | None = None,
              prompt_to: TextIO | None = None, progress: Callable[[str], None] = lambda s: None) -> Calibration:
    """The whole of 7.3.1, 7.3.2 and 7.4.1 for every skin: the actuators are vented throughout and
    at the end, however it ends. The corrective offset is `offset_per_m` when given; else measured
    with the rig's camera when there is one (:func:`measure_offset`), else 7.4.1's 1.5 m⁻¹."""
    inst, op = _tools(firmata, answers, prompt_to)
    tensile = TensileFixture(inst.get("tensile_fixture"), op)
    act_fix = ActuatorFixture(inst.get("actuator_fixture"), op)
    skins = [Skin(firmata, lay) for lay in layouts]
    with venting(skins, "calibration"):
        for s in skins:
            s.ensure_present()
            s.setup_regulators()
        sensor_fits: dict[int, SensorFit] = {}
        act_fits: dict[int, ActuatorFit] = {}
        for s in skins:
            for sensor in s.all_sensors():
                sensor_fits[sensor.address] = calibrate_sensor(
                    firmata, sensor, tensile, metronome=s.layout.regulators[0], lengths_mm=sensor_lengths_mm,
                    repeats=sensor_repeats, progress=progress)
            for i, reg in enumerate(s.regulators):
                act_fits[reg.address] = characterize_actuator(
                    firmata, reg, s.layout.actuator_name(reg.address), act_fix,
                    pressures_psi=actuator_pressures_psi, lengths_mm=actuator_lengths_mm, progress=progress)
        progress("rest lengths and radius, actuators vented")
        for s in skins:
            for reg in s.regulators:
                reg.set_setpoint(0.0, "psi")
        rest = rest_lengths(firmata, skins, sensor_fits)
        cals = []
        for s in skins:
            lay = s.layout
            lh = tuple(rest[a] for a in lay.horizontal)
            d = delta_skin_m(firmata, lay.skin, answers=answers, prompt_to=prompt_to)
            r = radius_eq_7_4(float(np.mean(lh)), d)
            cals.append(SkinCalibration(lay, {a: sensor_fits[a] for a in lay.boards},
                                        {a: act_fits[a] for a in lay.regulators}, lh, d, r,
                                        tuple(rest[a] for a in lay.vertical),
                                        THESIS_OFFSET_PER_M if offset_per_m is None else offset_per_m))
        offset_note = "given" if offset_per_m is not None else "7.4.1"
        if offset_per_m is None and inst.get("camera") is not None:
            progress("corrective offset against the camera")
            for s, c in zip(skins, cals):
                s.calibration = replace(c, offset_per_m=0.0)
            offsets = measure_offset(firmata, skins, inst["camera"])
            cals = [replace(c, offset_per_m=e) for c, e in zip(cals, offsets)]
            offset_note = "camera"
    return Calibration(tuple(cals), {"port": firmata.name, "repeats": sensor_repeats, "offset_from": offset_note})


#: states the corrective offset is measured in: each actuator alone at these pressures (6.1's
#: pressure sweep, ch. 8.4.3's 10-25 psi on one actuator); not Table 7.1's states
OFFSET_PRESSURES_PSI = (10.0, 20.0)


def measure_offset(firmata: Firmata, skins: Sequence[Skin], camera: Any, *,
                   pressures_psi: Sequence[float] = OFFSET_PRESSURES_PSI, settle_s: float = 3.0,
                   average_s: float = 1.0) -> list[float]:
    """Eq. 6.5's constant error e per skin: each actuator of each skin alone at `pressures_psi`, the
    raw estimate (the skins' calibrations must carry offset 0) against the camera's curvature."""
    from host.skin_control import hold_pressures   # (control imports this module)
    pairs: dict[int, tuple[list, list]] = {s.number: ([], []) for s in skins}
    for k, s in enumerate(skins):
        for i in range(4):
            for p in pressures_psi:
                cond = [[0.0] * 4 for _ in skins]
                cond[k][i] = p
                for d in hold_pressures(firmata, skins, cond, settle_s=settle_s, average_s=average_s):
                    if d["skin"] == s.number and "kx_true_per_m" in d:
                        pairs[s.number][0].append((d["kx_per_m"], d["ky_per_m"]))
                        pairs[s.number][1].append((d["kx_true_per_m"], d["ky_true_per_m"]))
    return [camera_offset(*pairs[s.number]) for s in skins]


def camera_offset(estimates: Iterable[tuple[float, float]], truths: Iterable[tuple[float, float]]) -> float:
    """Eq. 6.5's constant error e = mean(κ_true − κ_est) (curvature magnitudes, 1/m), from paired
    raw estimates and camera truths."""
    e = [math.hypot(*t) - math.hypot(*s) for s, t in zip(estimates, truths)]
    if not e:
        raise ValueError("no states to fit the corrective offset on")
    return float(np.mean(e))


__all__ = ["ACTUATOR_LENGTHS_MM", "ACTUATOR_PRESSURES_PSI", "ActuatorFit", "Calibration", "SENSOR_LENGTHS_MM",
           "SensorFit", "SkinCalibration", "TAB_LENGTH_M", "calibrate", "calibrate_sensor", "camera_offset",
           "characterize_actuator", "fit_actuator", "fit_sensor", "load_calibration", "radius_eq_7_4",
           "rest_lengths", "skin_stream"]
