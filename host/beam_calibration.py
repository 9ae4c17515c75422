"""Angle calibration of the soft beam's two strain gauges: seed sect. 4.6, eq. (4.1).

    θ = a0 + a1·V1 + a2·V2                                                    (4.1)

The procedure of 4.6: the beam is held at −60° … +60° in 15° steps, each angle three times, in a
randomized order (:func:`calibration_sequence`, seeded, so a run can be repeated), and the two gauge
voltages are read at each. The coefficients are fitted by least squares (the thesis says
"generalized least squares"; with no known error covariance that is ordinary least squares).

What 4.6 reports is "a 95 % confidence interval of 7.53° or 6.28 % of the full scale", drawn in
Fig. 4.7 as a band around the actual-versus-estimated line: the spread an angle *estimated from a new
reading* has around the true one, i.e. the half-width of the 95 % *prediction* interval of the fit,

    h(x0) = t(0.975, n − 3) · s · √(1 + x0ᵀ (XᵀX)⁻¹ x0),   x0 = (1, V1, V2),   s² = RSS / (n − 3),

in degrees and as a percentage of the 120° full scale (7.53 / 120 = 6.28 %). It varies a little with
x0 (largest at the ends of the range); :attr:`Calibration.interval95_deg` is its largest value over
the calibration points, the band that covers every calibrated angle. :meth:`Calibration.interval95_at`
gives it for any reading.

Positioning the beam: with a port that carries the bench's instruments (``port.instruments``, see
``host/beam.py``) the jig holds each angle and the scale is read for the record; on a real bench an
operator is asked on stderr ("set the beam to +15° on the scale and press Enter") and the answer is
read from stdin. The angle used in the fit is the commanded one either way (the jig holds it
exactly; an operator sets it on the scale); a scale reading is stored beside it.

Files: :meth:`Calibration.save` / :func:`load_calibration` (JSON, one document; the ``beam``
commands read it with ``--calibration FILE``).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Protocol, Sequence, TextIO

import numpy as np

from host.jsonfile import read_json, write_json
from host.ads1115 import ADDRESSES as ADS1115_ADDRESSES
from host.beam import (ADS1115_ADDRESS, ANGLE_LIMIT_DEG, FULL_SCALE_DEG, GAUGE_INPUTS,
                       BeamSensor, SMADrivers, check_angle, instruments_of)
from host.errors import ExperimentError
from host.firmata import Firmata

#: the calibration angles of 4.6: −60° … +60° in 15° steps
CALIBRATION_ANGLES_DEG = tuple(float(a) for a in range(-60, 61, 15))
DEFAULT_REPETITIONS = 3
FILE_FORMAT = "softloop-beam-calibration"
FILE_VERSION = 1


def calibration_sequence(repetitions: int = DEFAULT_REPETITIONS, seed: int = 0,
                         angles: Sequence[float] = CALIBRATION_ANGLES_DEG) -> list[float]:
    """Every angle `repetitions` times, in one random order drawn from `seed` (4.6's "randomized
    sequence to eliminate the effects of hysteresis")."""
    if isinstance(repetitions, bool) or not isinstance(repetitions, int) or repetitions < 1:
        raise ValueError(f"repetitions must be a whole number ≥ 1, got {repetitions!r}")
    for a in angles:
        check_angle(a, "calibration angle")
    seq = np.repeat(np.asarray(angles, dtype=float), repetitions)
    rng = np.random.default_rng(seed)
    return [float(a) for a in rng.permutation(seq)]


@dataclass(frozen=True)
class CalibrationPoint:
    order: int               # position in the randomized sequence
    angle_deg: float         # commanded angle (used in the fit)
    v1: float                # gauge 1 conditioning output, V (AIN0, or AIN0 - AIN3 differential)
    v2: float                # gauge 2, V (AIN1, or AIN1 - AIN3)
    scale_deg: float | None = None   # the angle scale's reading, when an instrument gave one


@dataclass(frozen=True)
class Calibration:
    """Eq. (4.1) fitted to calibration points."""
    a0: float
    a1: float
    a2: float
    residual_sd_deg: float          # s, with n − 3 degrees of freedom
    rmse_deg: float                 # √(RSS / n)
    interval95_deg: float           # largest 95 % prediction half-width over the points
    n: int
    xtx_inv: tuple[tuple[float, ...], ...]
    points: tuple[CalibrationPoint, ...] = ()
    meta: dict = field(default_factory=dict, compare=False)

    # ----- use

    @property
    def coefficients(self) -> tuple[float, float, float]:
        return self.a0, self.a1, self.a2

    @property
    def dof(self) -> int:
        return self.n - 3

    @property
    def inputs(self) -> str:
        """How the gauges were read (``host.beam.GAUGE_INPUTS``; files from before: single-ended)."""
        return self.meta.get("inputs", "single")

    @property
    def address(self) -> int:
        """The ADS1115's I2C address the gauges were read at (files from before: 0x48)."""
        return int(self.meta.get("address", ADS1115_ADDRESS))

    @property
    def interval95_pct_fs(self) -> float:
        """The 95 % interval as a percentage of the 120° full scale (as 4.6 quotes it)."""
        return 100.0 * self.interval95_deg / FULL_SCALE_DEG

    def angle_deg(self, v1, v2):
        """Eq. (4.1); works on scalars and arrays."""
        if isinstance(v1, float) and isinstance(v2, float):
            return self.a0 + self.a1 * v1 + self.a2 * v2
        if np.ndim(v1) or np.ndim(v2):
            return self.a0 + self.a1 * np.asarray(v1, dtype=float) + self.a2 * np.asarray(v2, dtype=float)
        return self.a0 + self.a1 * float(v1) + self.a2 * float(v2)

    def interval95_at(self, v1: float, v2: float) -> float:
        """95 % prediction half-width (degrees) of an angle estimated from (v1, v2)."""
        x = np.array([1.0, v1, v2])
        lev = float(x @ np.asarray(self.xtx_inv) @ x)
        return float(t_975(self.dof) * self.residual_sd_deg * math.sqrt(1.0 + lev))

    def fitted(self) -> np.ndarray:
        return np.array([self.angle_deg(p.v1, p.v2) for p in self.points])

    def residuals(self) -> np.ndarray:
        """Eq. 4.1's estimate minus the set angle at each point (degrees)."""
        return self.fitted() - np.array([p.angle_deg for p in self.points])

    def residual_by_angle(self) -> dict[float, float]:
        """Eq. 4.1's mean residual (degrees) at each calibration angle."""
        groups: dict[float, list[float]] = {}
        for p, r in zip(self.points, self.residuals()):
            groups.setdefault(p.angle_deg, []).append(float(r))
        return {a: sum(r) / len(r) for a, r in sorted(groups.items())}

    def residual_split(self) -> tuple[float, float] | None:
        """(linearity, repeatability), degrees rms: the per-angle mean residuals (what eq. 4.1's plane
        cannot follow, the same at every repeat) and the repeats' spread about their angle's mean
        (pooled, with n minus the number of angles degrees of freedom: hysteresis and noise, what
        4.6's randomized order is for). None without repeated angles. A mean of r repeats keeps
        1/sqrt(r) of their spread, so linearity is never quite zero (0.02 deg of the prismatic
        bench's 0.07)."""
        means = self.residual_by_angle()
        dof = len(self.points) - len(means)
        if not means or dof < 1:
            return None
        within = sum((float(r) - means[p.angle_deg]) ** 2 for p, r in zip(self.points, self.residuals()))
        return (math.sqrt(sum(m * m for m in means.values()) / len(means)), math.sqrt(within / dof))

    CSV_HEADER = ("order", "angle_deg", "v1", "v2", "scale_deg", "fit_deg", "residual_deg")

    @staticmethod
    def csv_row(p: CalibrationPoint, fit: float | None = None) -> tuple:
        """A point's row (`order` counts from 0, as in the JSON); `fit`: eq. 4.1's estimate once fitted."""
        return (p.order, f"{p.angle_deg:g}", f"{p.v1:.6f}", f"{p.v2:.6f}",
                "" if p.scale_deg is None else f"{p.scale_deg:.2f}",
                "" if fit is None else f"{fit:.3f}", "" if fit is None else f"{fit - p.angle_deg:.3f}")

    def csv_rows(self) -> Iterable[tuple]:
        """The points in the order they were taken, with eq. 4.1's estimate and its residual."""
        yield self.CSV_HEADER
        for p, fit in zip(self.points, self.fitted()):
            yield self.csv_row(p, float(fit))

    # ----- files

    def as_dict(self) -> dict[str, Any]:
        return {
            "format": FILE_FORMAT, "version": FILE_VERSION, "equation": "4.1: theta = a0 + a1*V1 + a2*V2",
            "coefficients": {"a0": self.a0, "a1": self.a1, "a2": self.a2},
            "units": {"theta": "deg", "V1": "V", "V2": "V"},
            "residual_sd_deg": self.residual_sd_deg, "rmse_deg": self.rmse_deg,
            "interval95_deg": self.interval95_deg, "interval95_pct_full_scale": self.interval95_pct_fs,
            "n": self.n, "dof": self.dof, "xtx_inv": [list(r) for r in self.xtx_inv],
            **self._split_doc(),
            **self.meta,
            "points": [{"order": p.order, "angle_deg": p.angle_deg, "v1": p.v1, "v2": p.v2,
                        "scale_deg": p.scale_deg, "fit_deg": float(fit), "residual_deg": float(fit - p.angle_deg)}
                       for p, fit in zip(self.points, self.fitted())],
        }

    def _split_doc(self) -> dict[str, Any]:
        split = self.residual_split()
        if split is None:
            return {}
        return {"linearity_deg": split[0], "repeatability_deg": split[1],
                "mean_residual_by_angle_deg": {f"{a:g}": m for a, m in self.residual_by_angle().items()}}

    def save(self, path: str | Path) -> None:
        write_json(path, self.as_dict())

    @classmethod
    def from_dict(cls, doc: Any, source: str = "calibration") -> "Calibration":
        def bad(why: str) -> ValueError:
            return ValueError(f"{source}: not a usable beam calibration ({why})")
        if not isinstance(doc, dict) or doc.get("format") != FILE_FORMAT:
            raise bad(f"no \"format\": \"{FILE_FORMAT}\"")
        if doc.get("version") != FILE_VERSION:
            raise bad(f"version {doc.get('version')!r}, this softloop reads version {FILE_VERSION}")
        def number(d: Any, key: str, where: str = "") -> float:
            if not isinstance(d, dict) or key not in d:
                raise bad(f"no {where}{key!r}")
            v = d[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise bad(f"{where}{key!r} is {v!r}, not a finite number")
            return float(v)

        def whole(d: Any, key: str, where: str = "") -> int:
            v = number(d, key, where)
            if not v.is_integer():
                raise bad(f"{where}{key!r} is {v!r}, not a whole number")
            return int(v)

        a = [number(doc.get("coefficients"), k, "coefficient ") for k in ("a0", "a1", "a2")]
        s, i95 = number(doc, "residual_sd_deg"), number(doc, "interval95_deg")
        n = whole(doc, "n")
        rmse = number(doc, "rmse_deg") if "rmse_deg" in doc else math.nan
        xtx_doc = doc.get("xtx_inv")
        if not (isinstance(xtx_doc, list) and len(xtx_doc) == 3
                and all(isinstance(r, list) and len(r) == 3 for r in xtx_doc)):
            raise bad("\"xtx_inv\" is not a 3 x 3 list of numbers")
        xtx = tuple(tuple(number(dict(enumerate(r)), j, "xtx_inv entry ") for j in range(3)) for r in xtx_doc)
        pts = doc.get("points", [])
        if not isinstance(pts, list):
            raise bad("\"points\" is not a list")
        points = tuple(CalibrationPoint(whole(p, "order", "point "), number(p, "angle_deg", "point "),
                                        number(p, "v1", "point "), number(p, "v2", "point "),
                                        None if p.get("scale_deg") is None else number(p, "scale_deg", "point "))
                       for p in pts)
        if n < 4:
            raise bad(f"{n} points: eq. 4.1's three coefficients need at least 4")
        meta = {k: doc[k] for k in ("beam", "inputs", "channels", "address", "pga_v", "seed", "repetitions",
                                    "port", "settle_s", "average_s") if k in doc}
        inputs = meta.get("inputs", "single")
        if inputs not in GAUGE_INPUTS:
            raise bad(f"unknown gauge inputs {inputs!r}")
        address = meta.get("address", ADS1115_ADDRESS)
        if isinstance(address, bool) or address not in ADS1115_ADDRESSES:
            raise bad(f"ADS1115 address {address!r} is not one of 0x48-0x4B (the ADDR pin's four)")
        pga_v = GAUGE_INPUTS[inputs][1].full_scale_v
        if "pga_v" in meta and meta["pga_v"] != pga_v:
            raise bad(f"made at ±{meta['pga_v']!r} V; {inputs} gauge inputs are read at ±{pga_v:g} V")
        return cls(*a, s, rmse, i95, n, xtx, points, meta)

    @classmethod
    def load(cls, path: str | Path) -> "Calibration":
        return cls.from_dict(read_json(path, "calibration"), str(path))


def t_975(dof: int) -> float:
    """Student's t 97.5 % quantile (the two-sided 95 % interval). scipy.special's inverse t CDF,
    imported here: scipy.stats would add a second to every `softloop` command's start."""
    from scipy.special import stdtrit
    return float(stdtrit(dof, 0.975))


#: fit_calibration refuses gauges whose readings explain less than this share of the angles' variance
MIN_R2 = 0.5


def load_calibration(path: str | Path) -> Calibration:
    return Calibration.load(path)


def fit_calibration(angles_deg: Sequence[float], v1: Sequence[float], v2: Sequence[float], *,
                    points: Sequence[CalibrationPoint] = (), meta: dict | None = None) -> Calibration:
    """Least-squares fit of eq. (4.1) and its 95 % prediction interval (module docstring)."""
    y = np.asarray(angles_deg, dtype=float)
    x1 = np.asarray(v1, dtype=float)
    x2 = np.asarray(v2, dtype=float)
    if not (y.shape == x1.shape == x2.shape) or y.ndim != 1:
        raise ValueError("angles, V1 and V2 must be 1-D and of equal length")
    n = y.size
    if n < 4:
        raise ValueError(f"eq. (4.1) has 3 coefficients: at least 4 points are needed, got {n}")
    X = np.column_stack([np.ones(n), x1, x2])
    if np.linalg.matrix_rank(X) < 3:
        raise ExperimentError("the gauge voltages do not vary independently (V1 and V2 are constant or "
                              "proportional): eq. (4.1) cannot be fitted; are the gauges connected?")
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    resid = y - X @ coef
    rss = float(resid @ resid)
    dof = n - 3
    tss = float(((y - y.mean()) ** 2).sum())
    if tss > 0 and rss > (1.0 - MIN_R2) * tss:
        # a beam left where it was while the angles were called out gives gauges that read noise: a
        # fit of it is no calibration (sect. 4.6's worst, 10.6 deg over -60..60 deg, explains 98 %)
        raise ExperimentError(f"the gauges do not follow the angle (eq. 4.1 explains {100 * (1 - rss / tss):.0f} % "
                              "of its variance): was the beam at each angle when it was read?")
    s = math.sqrt(rss / dof)
    xtx_inv = np.linalg.inv(X.T @ X)
    lev = np.einsum("ij,jk,ik->i", X, xtx_inv, X)
    half = t_975(dof) * s * np.sqrt(1.0 + lev)
    return Calibration(float(coef[0]), float(coef[1]), float(coef[2]), s, math.sqrt(rss / n),
                       float(half.max()), n, tuple(tuple(float(v) for v in r) for r in xtx_inv),
                       tuple(points), dict(meta or {}))


# ---------------------------------------------------------------------------------------------
# positioning the beam


class Positioner(Protocol):
    def move_to(self, angle_deg: float) -> float | None:
        """Put the beam at `angle_deg`; returns the scale's reading when there is one."""

    def release(self, read: int, of: int) -> None:
        """Let go of the beam, `read` of the `of` points read (fewer when the calibration failed)."""


class JigPositioner:
    """The bench's angle jig (and scale, if there is one), reached through ``port.instruments``."""

    def __init__(self, jig: Any, scale: Any | None = None):
        self.jig, self.scale = jig, scale

    def move_to(self, angle_deg: float) -> float | None:
        self.jig.hold_deg(angle_deg)
        return float(self.scale.read_deg()) if self.scale is not None else None

    def release(self, read: int, of: int) -> None:
        self.jig.release()


class OperatorPositioner:
    """A person at the bench: asks on `prompt_to` (stderr) and waits for Enter on `answers` (stdin)."""

    def __init__(self, answers: TextIO, prompt_to: TextIO):
        self.answers, self.prompt_to = answers, prompt_to

    def move_to(self, angle_deg: float) -> float | None:
        self.prompt_to.write(f"set the beam to {angle_deg:+g}° on the scale and press Enter\n")
        self.prompt_to.flush()
        line = self.answers.readline()
        if not line:
            raise ExperimentError(f"calibration needs an operator: input ended before the beam was set to "
                                  f"{angle_deg:+g}°")
        return None

    def release(self, read: int, of: int) -> None:
        done = "calibration readings done" if read == of else f"calibration stopped after {read} of {of} points"
        self.prompt_to.write(f"{done}: release the beam\n")
        self.prompt_to.flush()


def positioner_for(firmata: Firmata, *, answers: TextIO, prompt_to: TextIO) -> JigPositioner | OperatorPositioner:
    """The jig if the port carries one, else the operator."""
    inst = instruments_of(firmata)
    if inst is not None and inst.get("angle_jig") is not None:
        return JigPositioner(inst["angle_jig"], inst.get("angle_scale"))
    return OperatorPositioner(answers, prompt_to)


# ---------------------------------------------------------------------------------------------
# the procedure


def read_gauges(sensor: BeamSensor, settle_s: float, average_s: float) -> tuple[float, float]:
    """Start the gauge stream, drop `settle_s` of frames, average `average_s` of frames, stop. A
    reading at the converter's full scale is refused (``BeamSensor.check_frame``)."""
    with sensor.stream() as stream:
        if settle_s > 0:
            stream.frames_for(settle_s)
        frames = stream.frames_for(average_s)
    for f in frames:
        sensor.check_frame(f)
    v = np.array([f.volts for f in frames])
    return float(v[:, 0].mean()), float(v[:, 1].mean())


def calibrate(firmata: Firmata, positioner: Positioner | None = None, *,
              repetitions: int = DEFAULT_REPETITIONS, seed: int = 0,
              angles: Sequence[float] = CALIBRATION_ANGLES_DEG, settle_s: float = 0.5,
              average_s: float = 1.0, address: int = ADS1115_ADDRESS, inputs: str = "single",
              beam: str | None = None,
              answers: TextIO | None = None, prompt_to: TextIO | None = None,
              progress: Callable[[str], None] = lambda s: None,
              on_point: Callable[[CalibrationPoint], None] | None = None) -> Calibration:
    """Sect. 4.6 on the bench behind `firmata`; both SMA coils are kept off throughout. `beam`
    (prismatic, nonprismatic, nonhomogeneous) is recorded for the PID's default gains. `on_point`
    gets each point as it is read (a calibration that fails keeps them)."""
    order = calibration_sequence(repetitions, seed, angles)
    if not (settle_s >= 0 and average_s > 0 and math.isfinite(settle_s + average_s)):
        raise ValueError("settle time must be ≥ 0 and averaging time > 0 seconds")
    sensor = BeamSensor(firmata, address=address, inputs=inputs)
    sensor.ensure_present()
    drivers = SMADrivers(firmata)
    drivers.setup()
    if positioner is None:
        positioner = positioner_for(firmata, answers=answers or sys.stdin, prompt_to=prompt_to or sys.stderr)
    points: list[CalibrationPoint] = []
    try:
        for i, angle in enumerate(order):
            progress(f"point {i + 1}/{len(order)}: {angle:+g}°")
            scale = positioner.move_to(angle)
            v1, v2 = read_gauges(sensor, settle_s, average_s)
            points.append(CalibrationPoint(i, angle, v1, v2, scale))
            if on_point is not None:
                on_point(points[-1])
    finally:
        try:
            positioner.release(len(points), len(order))
        finally:
            drivers.safe_off()
    meta = {"inputs": sensor.inputs, "channels": {"v1": sensor.channels[0].name, "v2": sensor.channels[1].name},
            "address": address, "pga_v": sensor.pga.full_scale_v, "seed": seed, "repetitions": repetitions,
            "port": firmata.name, "settle_s": settle_s, "average_s": average_s}
    if beam is not None:
        meta["beam"] = beam
    return fit_calibration([p.angle_deg for p in points], [p.v1 for p in points], [p.v2 for p in points],
                           points=points, meta=meta)


__all__ = ["ANGLE_LIMIT_DEG", "CALIBRATION_ANGLES_DEG", "Calibration", "CalibrationPoint", "JigPositioner",
           "OperatorPositioner", "calibrate", "calibration_sequence", "fit_calibration", "load_calibration",
           "positioner_for", "read_gauges"]
