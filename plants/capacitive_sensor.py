"""Soft capacitive strain sensor of the robotic skins: force (seed eqs. 8.7-8.9) and capacitance.

Force (seed sect. 8.1.1, "Sensor Model"): a three-term Ogden model fitted to Instron data, on the
current cross-section, zero when the sensor is shorter than its natural length (it buckles)::

    F = w t (1 - delta)^2 sum_i mu_i [lambda^(a_i - 1) - (2 lambda^(-(1 + a_i)/2) + lambda^(1 + a_i)) lambda^-2 / 3]
      = w t lambda^(-2 nu) (2/3) sum_i mu_i [lambda^(a_i - 1) - lambda^(-(a_i + 5)/2)]      (eq. 8.7a, simplified)
    delta = 1 - lambda^-nu,   lambda = l / l_0,   l_0 = l_init + l_plastic                   (eqs. 8.7b-d)

with mu = (2960, 50200, 75700) Pa, a = (7.88, 0.689, 0.689). Plastic set (eq. 8.8): after the
sensor has been stretched to a maximum strain eps_max (from its designed length l_init), its natural
length grows by eps_p l_init with eps_p = d0 eps_max + d1 above the threshold -d1/d0 (d0 = 0.0679,
d1 = -0.0093). eq. 8.9 gives the designed length for a wanted natural length after a pre-stretch.

Capacitance (a modelling choice, ``specs/capacitive-board.md``): the five-layer sensor (seed sects.
6.2.1, 7.2.2) is a signal electrode between two grounded shields. Rod-coated and folded over
(sect. 6.2.1), one dielectric is one coat thick and the other two coats thick, so

    C0 = eps0 eps_r w l_init (1/t_d + 1/(2 t_d)) = 1.5 eps0 eps_r w l_init / t_d.

Stretching an incompressible sheet uniaxially by lambda multiplies its area by lambda^(1/2) and
divides its thickness by lambda^(1/2), so ``C = C0 l / l_init`` (the count is linear in length, as
Tables C.4-C.5 find). Chosen dimensions (not in the seed): electrode width w = 6 mm, one coat
t_d = 0.45 mm of Dragon Skin 10 (eps_r = 2.8, a typical platinum silicone value), conducting layers
0.2 mm: C0 = 44.6 pF for a 90 mm sensor, 29.7 pF for a 60 mm one, 39.7 pF for the 80 mm sensors of
chapter 7. The mechanical width is the electrode width; the thickness 3 x 0.45 + 3 x 0.2 = 1.95 mm
(2.0 mm used). Stray capacitance belongs to the board, not to the sensor.

Fabrication spread (``fabricate``): the dielectric coat thickness (hence C0, relative s.d. 5 %) and
the cut length (s.d. 0.3 mm) vary from sensor to sensor; drawn from a numpy Generator the caller
passes in (one per sensor, spawned from the rig seed, so adding a sensor changes no other).

Assumptions: quasi-static hyperelastic force (no Mullins effect after the discarded first cycles,
no viscoelasticity), uniaxial stretch with equal lateral contraction, plastic set that only grows
with the largest stretch seen, capacitance independent of pressure (seed sect. 9.2 calls that small).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

__all__ = ["OgdenParams", "PlasticSetParams", "SensorParams", "CapacitiveSensor", "ogden_force_n",
           "plastic_strain", "designed_length_m", "fabricate", "EPS0_F_M"]

EPS0_F_M = 8.8541878128e-12
"""Vacuum permittivity (CODATA 2018)."""


@dataclass(frozen=True)
class OgdenParams:
    """Three-term Ogden fit of the sensor material (seed sect. 8.1.1, after eq. 8.7)."""

    mu_pa: tuple[float, ...] = (2960.0, 50200.0, 75700.0)
    alpha: tuple[float, ...] = (7.88, 0.689, 0.689)
    poisson_ratio: float = 0.5
    """nu of eq. 8.7b (incompressible silicone)."""


@dataclass(frozen=True)
class PlasticSetParams:
    """Plastic set of the sensor (seed eq. 8.8)."""

    d0: float = 0.0679
    d1: float = -0.0093


@dataclass(frozen=True)
class SensorParams:
    """One capacitive strain sensor."""

    initial_length_m: float = 0.090
    """Designed active length l_sen,init: 90 mm (vertical) or 60 mm (circumferential) sensors of
    chapter 8 (appendix C.3.4); 80 mm gauge length in chapter 7 (sect. 7.2.2)."""
    width_m: float = 0.006
    """Electrode (and mechanical) width w. Chosen: see the module docstring."""
    thickness_m: float = 0.0020
    """Sensor thickness t (five layers). Chosen: see the module docstring."""
    dielectric_coat_m: float = 0.45e-3
    """One rod-coated dielectric layer t_d. Chosen so that C0 ~ 45 pF for 90 mm."""
    relative_permittivity: float = 2.8
    """Dragon Skin 10 dielectric (typical platinum-cure silicone; not in the seed)."""
    max_prestretch_length_m: float | None = None
    """Longest length the sensor was stretched to before use (characterisation: 125 mm for the
    90 mm sensors, 87.5 mm for the 60 mm ones, appendix C.3.4). None: 1.39 x l_init (that ratio)."""
    ogden: OgdenParams = field(default_factory=OgdenParams)
    plastic: PlasticSetParams = field(default_factory=PlasticSetParams)

    def __post_init__(self) -> None:
        if min(self.initial_length_m, self.width_m, self.thickness_m, self.dielectric_coat_m) <= 0:
            raise ValueError("sensor dimensions must be positive")

    @property
    def rest_capacitance_f(self) -> float:
        """C0 = 1.5 eps0 eps_r w l_init / t_d (two dielectrics of one and two coats in parallel)."""
        return 1.5 * EPS0_F_M * self.relative_permittivity * self.width_m * self.initial_length_m / self.dielectric_coat_m

    @property
    def prestretch_length_m(self) -> float:
        if self.max_prestretch_length_m is not None:
            return self.max_prestretch_length_m
        return self.initial_length_m * (125.0 / 90.0)


def plastic_strain(eps_max, params: PlasticSetParams = PlasticSetParams()):
    """eq. 8.8b: eps_plastic = d0 eps_max + d1 above -d1/d0, else 0."""
    e = np.asarray(eps_max, dtype=float)
    out = np.where(e > -params.d1 / params.d0, params.d0 * e + params.d1, 0.0)
    return float(out) if out.ndim == 0 else out


def designed_length_m(natural_length_m: float, max_length_m: float,
                      params: PlasticSetParams = PlasticSetParams()) -> float:
    """eq. 8.9: the l_init that ends at a wanted natural length after a stretch to l_max."""
    return (natural_length_m - params.d0 * max_length_m) / (1.0 - params.d0 + params.d1)


def ogden_force_n(length_m, natural_length_m, width_m: float, thickness_m: float,
                  ogden: OgdenParams = OgdenParams(), with_slope: bool = False):
    """eq. 8.7: tensile force (N) at a length, zero below the natural length. Vectorised.

    With ``with_slope`` also returns dF/dl (N/m)."""
    lam = np.asarray(length_m, dtype=float) / np.asarray(natural_length_m, dtype=float)
    taut = lam >= 1.0
    lc = np.where(taut, lam, 1.0)
    nu = ogden.poisson_ratio
    s = np.zeros_like(lc)
    ds = np.zeros_like(lc)
    for mu, a in zip(ogden.mu_pa, ogden.alpha):
        p1 = lc ** (a - 1.0)
        p2 = lc ** (-(a + 5.0) / 2.0)
        s = s + mu * (p1 - p2)
        ds = ds + mu * ((a - 1.0) * p1 + (a + 5.0) / 2.0 * p2) / lc
    area = width_m * thickness_m * lc ** (-2.0 * nu)
    f = np.where(taut, (2.0 / 3.0) * area * s, 0.0)
    if not with_slope:
        return float(f) if f.ndim == 0 else f
    # d/dlam [lam^-2nu s] = lam^-2nu (ds - 2 nu s / lam)
    dfl = np.where(taut, (2.0 / 3.0) * area * (ds - 2.0 * nu * s / lc), 0.0) / np.asarray(natural_length_m)
    if f.ndim == 0:
        return float(f), float(dfl)
    return f, dfl


class CapacitiveSensor:
    """One sensor with its stretch history (the plastic set grows with the largest stretch)."""

    def __init__(self, params: SensorParams = SensorParams()):
        self.params = params
        self._max_length_m = max(params.prestretch_length_m, params.initial_length_m)
        self._length_m = params.initial_length_m

    @property
    def max_length_m(self) -> float:
        """Longest length seen (pre-stretch included)."""
        return self._max_length_m

    @property
    def natural_length_m(self) -> float:
        """l_sen,0 = l_init (1 + eps_plastic) (eqs. 8.7d, 8.8)."""
        p = self.params
        eps_max = self._max_length_m / p.initial_length_m - 1.0
        return p.initial_length_m * (1.0 + plastic_strain(eps_max, p.plastic))

    def set_length_m(self, length_m: float) -> None:
        """Impose the length (the skin or a tensile fixture holds the ends)."""
        length_m = float(length_m)
        if not length_m > 0:
            raise ValueError("sensor length must be positive")
        self._length_m = length_m
        if length_m > self._max_length_m:
            self._max_length_m = length_m

    @property
    def length_m(self) -> float:
        return self._length_m

    def force_n(self, length_m: float | None = None) -> float:
        """eq. 8.7 at a length (default: the current one), with the current plastic set."""
        p = self.params
        return ogden_force_n(self._length_m if length_m is None else length_m, self.natural_length_m,
                             p.width_m, p.thickness_m, p.ogden)

    def capacitance_f(self, length_m: float | None = None) -> float:
        """C = C0 l / l_init (stretched incompressible parallel plate)."""
        l = self._length_m if length_m is None else float(length_m)
        return self.params.rest_capacitance_f * l / self.params.initial_length_m


def fabricate(params: SensorParams, rng: np.random.Generator, capacitance_rel_sd: float = 0.05,
              length_sd_m: float = 0.3e-3) -> SensorParams:
    """One sensor's as-built parameters: dielectric coat and cut length drawn from ``rng``."""
    coat = params.dielectric_coat_m / max(0.5, 1.0 + capacitance_rel_sd * float(rng.standard_normal()))
    length = params.initial_length_m + length_sd_m * float(rng.standard_normal())
    return replace(params, dielectric_coat_m=coat, initial_length_m=length)
