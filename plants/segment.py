"""A cylindrical elastomer segment with rigid end caps: stiffness from geometry and the
constant-curvature-with-twist kinematics of seed chapter 8 (sect. 8.1.2, eqs. 8.12-8.15, 8.19, 8.31).

Geometry (seed sects. 7.2.4, 8.3.7, 8.4.2): a solid (optionally hollow) cylinder of outer radius
``r`` and length ``l_cyl`` between two rigid end caps of length ``l_cap``. Stiffnesses follow from
linear elasticity (the seed: the elastomers are linear below 40 % strain, sect. 6.3.3):

    I   = pi (r^4 - r_i^4) / 4,   A = pi (r^2 - r_i^2),   J = 2 I
    K_b = E I (+ K_b,subs, eq. 8.4),   K_a = E A,   K_t = G J,   G = E / (2 + 2 nu)

so that, with the applied load resolved in the segment's frame (eq. 8.19, signs below)::

    kappa_e1 = M_b / K_b ...,   lambda = 1 + F_3 / K_a,   alpha = l_cyl M_3 / K_t.

State: ``q = (kappa_e1, kappa_e2, lambda, alpha)`` (sect. 8.1.2): curvature components
(``kappa = hypot``, bending direction ``phi = atan2(kappa_e2, kappa_e1)``), stretch of the axis and
the twist angle of the top relative to the bottom. The cylinder's transform (eq. 8.13) bends it by
``theta = kappa lambda l_cyl`` towards ``phi`` (Webster and Jones' arc) and then turns the bent
shape by ``alpha`` about the original axis: ``1T2 = Rz(alpha) T_arc(kappa, phi, lambda l_cyl)``
(checked entry by entry against eq. 8.13 in the tests). The segment is cap, cylinder, cap
(eq. 8.14); a stack multiplies the segments' transforms (eq. 8.15).

Sign convention (stated because eq. 8.19 as printed with the *reaction* moment of eq. 8.22 would
bend a segment away from a contracting actuator): a positive moment about +e2 applied to the top
bends the segment towards +e1, i.e. ``kappa_e1 > 0`` puts the +e1 side on the inside of the bend,
as Fig. 8.7 shows for a contracting actuator.

Buckling (eq. 8.31): Timoshenko's critical load of a fixed-free column,
``F = (pi^2 E I / 4 l^2) / (1 + pi^2 E I / (4 K_s G A l^2))``, ``K_s = 6 (1 + nu) / (7 + 6 nu)``.

Assumptions: linear isotropic incompressible-ish elastomer (nu = 0.5), constant curvature and
uniform twist along the cylinder (sect. 8.1.2), rigid undeformed end caps (eq. 8.12), and
superposition of bending, stretch and twist. Units SI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Material", "MATERIALS", "SegmentParams", "cap_transform", "cylinder_transform",
    "segment_transform", "stack_transforms", "timoshenko_buckling_force_n",
]


@dataclass(frozen=True)
class Material:
    """An elastomer of the seed's segments."""

    name: str
    youngs_modulus_pa: float
    """Elastic modulus (seed sects. 7.2.4, 8.4.2, 8.5.1)."""
    density_kg_m3: float
    """Mass density (Smooth-On technical data sheets: specific gravity; not in the seed)."""
    poisson_ratio: float = 0.5
    """nu = 0.5 for rubber-like materials (seed sect. 8.2)."""

    def __post_init__(self) -> None:
        if self.youngs_modulus_pa <= 0 or self.density_kg_m3 <= 0:
            raise ValueError("modulus and density must be positive")
        if not (0.0 <= self.poisson_ratio <= 0.5):
            raise ValueError("Poisson ratio must lie in [0, 0.5]")

    @property
    def shear_modulus_pa(self) -> float:
        """G = E / (2 + 2 nu) (seed sect. 8.2)."""
        return self.youngs_modulus_pa / (2.0 + 2.0 * self.poisson_ratio)


MATERIALS: dict[str, Material] = {
    # E = 265 kPa: seed sects. 6.3.3, 7.2.4, 8.4.2. Dragon Skin 10 Slow specific gravity 1.07 (TDS).
    "dragonskin10": Material("dragonskin10", 265e3, 1070.0),
    # E = 536 kPa: seed sects. 6.3.3, 7.2.4 (Smooth-Sil 935), 8.4.2 (Smooth-Sil 936, same value).
    # Specific gravity about 1.24 (Smooth-On TDS for the 93x family).
    "smoothsil935": Material("smoothsil935", 536e3, 1240.0),
    # E ~ 165 kPa: tuned by the seed's simulation to Fig. 8.12 (sect. 8.5.1). SG 1.07 (TDS).
    "ecoflex0050": Material("ecoflex0050", 165e3, 1070.0),
}


@dataclass(frozen=True)
class SegmentParams:
    """One cylindrical segment: elastomer cylinder between two rigid end caps."""

    material: Material = MATERIALS["dragonskin10"]
    radius_m: float = 0.0175
    """Outer radius: 17.5 mm in chapters 6-7 (sect. 7.2), 15 mm in chapter 8 (sect. 8.4.2)."""
    length_m: float = 0.100
    """Cylinder length l_cyl: 100 mm in chapters 6-8 (sects. 7.2, 8.4.2)."""
    inner_radius_m: float = 0.0
    """Hollow core (sect. 8.3.7: "the inner radius is set to zero" for the seed's segments)."""
    cap_length_m: float = 0.010
    """Length of each rigid end cap, l_cap in eq. 8.12. Not given in the seed: 10 mm chosen for the
    chapter-7 caps; the chapter-8 caps were "lengthened to allow room for the sensor boards"."""
    cap_mass_kg: float = 0.010
    """Mass of one end cap with its attachments. Not given: 10 g chosen (printed resin, porous
    where the elastomer infiltrates it, sect. 7.2.4)."""
    skin_mass_kg: float = 0.030
    """Mass of the skin wrapped round this segment (spandex, four McKibbens with fittings, six
    sensors with boards). Not given: 30 g chosen. Treated as distributed with the elastomer."""
    extra_bending_stiffness_n_m2: float = 0.0
    """K_b,subs of eq. 8.4a: bending stiffness the skin adds when strained into place. The seed's
    chapter-8 skins add none (sect. 8.1.1); see the presets for the chapter-7 two-layer skin."""

    def __post_init__(self) -> None:
        if not (self.radius_m > 0 and self.length_m > 0):
            raise ValueError("segment radius and length must be positive")
        if not (0.0 <= self.inner_radius_m < self.radius_m):
            raise ValueError("inner radius must lie in [0, radius)")
        if self.cap_length_m < 0 or self.cap_mass_kg < 0 or self.skin_mass_kg < 0:
            raise ValueError("cap length and masses must be >= 0")

    # --------------------------------------------------------------------------- geometry
    @property
    def area_m2(self) -> float:
        """Cross-section A = pi (r^2 - r_i^2)."""
        return math.pi * (self.radius_m**2 - self.inner_radius_m**2)

    @property
    def second_moment_m4(self) -> float:
        """I = pi (r^4 - r_i^4) / 4."""
        return math.pi * (self.radius_m**4 - self.inner_radius_m**4) / 4.0

    @property
    def polar_moment_m4(self) -> float:
        """J = pi (r^4 - r_i^4) / 2 (circular section: no warping)."""
        return 2.0 * self.second_moment_m4

    @property
    def elastomer_mass_kg(self) -> float:
        return self.material.density_kg_m3 * self.area_m2 * self.length_m

    # -------------------------------------------------------------------------- stiffness
    @property
    def structure_bending_stiffness_n_m2(self) -> float:
        """K_b,struct = E I (eq. 8.4a)."""
        return self.material.youngs_modulus_pa * self.second_moment_m4

    @property
    def bending_stiffness_n_m2(self) -> float:
        """K_b = K_b,struct + K_b,subs (eq. 8.4a)."""
        return self.structure_bending_stiffness_n_m2 + self.extra_bending_stiffness_n_m2

    @property
    def axial_stiffness_n(self) -> float:
        """K_a = E A (eq. 8.19c: lambda = 1 + F_3 / K_a)."""
        return self.material.youngs_modulus_pa * self.area_m2

    @property
    def torsional_stiffness_n_m2(self) -> float:
        """K_t = G J (eq. 8.19d: alpha = l_cyl M_3 / K_t)."""
        return self.material.shear_modulus_pa * self.polar_moment_m4

    @property
    def buckling_force_n(self) -> float:
        """Timoshenko critical compressive load of the fixed-free cylinder (eq. 8.31)."""
        return timoshenko_buckling_force_n(self.material.youngs_modulus_pa, self.material.poisson_ratio,
                                           self.second_moment_m4, self.area_m2, self.length_m)

    def predicted_state(self, moment_bend_n_m: tuple[float, float], axial_force_n: float,
                        twist_moment_n_m: float) -> tuple[float, float, float, float]:
        """eq. 8.19 for a load resolved in the segment's frame: bending moment (M_1, M_2), axial force
        F_3 (tension positive), twisting moment M_3. Returns (kappa_e1, kappa_e2, lambda, alpha)."""
        m1, m2 = moment_bend_n_m
        kb = self.bending_stiffness_n_m2
        return (m2 / kb, -m1 / kb, 1.0 + axial_force_n / self.axial_stiffness_n,
                self.length_m * twist_moment_n_m / self.torsional_stiffness_n_m2)


def timoshenko_buckling_force_n(e_pa: float, nu: float, i_m4: float, a_m2: float, l_m: float) -> float:
    """eq. 8.31: (pi^2 E I / 4 l^2) / (1 + pi^2 E I / (4 K_s G A l^2)), K_s = 6 (1 + nu) / (7 + 6 nu)."""
    euler = math.pi**2 * e_pa * i_m4 / (4.0 * l_m**2)
    ks = 6.0 * (1.0 + nu) / (7.0 + 6.0 * nu)
    g = e_pa / (2.0 + 2.0 * nu)
    return euler / (1.0 + euler / (ks * g * a_m2))


# ------------------------------------------------------------------------------- kinematics
def _vers_over(theta: np.ndarray | float):
    """(1 - cos theta) / theta, smooth through 0."""
    h = np.asarray(theta) / 2.0
    return h * np.sinc(h / np.pi) ** 2


def cap_transform(cap_length_m: float) -> np.ndarray:
    """eq. 8.12: a rigid cap is a translation by l_cap along e3."""
    t = np.eye(4)
    t[2, 3] = cap_length_m
    return t


def cylinder_transform(q, length_m: float) -> np.ndarray:
    """eq. 8.13: the deformed cylinder, base frame 1 to top frame 2, for q = (k_e1, k_e2, lambda, alpha)."""
    k1, k2, lam, alpha = (float(v) for v in q)
    kappa = math.hypot(k1, k2)
    phi = math.atan2(k2, k1)
    s = lam * length_m
    th = kappa * s
    ct, st = math.cos(th), math.sin(th)
    vt = ct - 1.0
    cp, sp = math.cos(phi), math.sin(phi)
    ca, sa = math.cos(alpha), math.sin(alpha)
    cap_, sap = math.cos(alpha + phi), math.sin(alpha + phi)
    # kappa^-1 v_theta and kappa^-1 s_theta, finite as kappa -> 0
    v_over = -s * float(_vers_over(th))
    s_over = s * float(np.sinc(th / np.pi))
    return np.array([
        [cp * vt * cap_ + ca, cp * vt * sap - sa * ct, st * cap_, -v_over * cap_],
        [cp * vt * sap + sa, -cp * vt * cap_ + ca * ct, st * sap, -v_over * sap],
        [-cp * st, -sp * st, ct, s_over],
        [0.0, 0.0, 0.0, 1.0],
    ])


def segment_transform(q, params: SegmentParams) -> np.ndarray:
    """eq. 8.14: 0T3 = 0T1 1T2 2T3 (cap, deformed cylinder, cap)."""
    cap = cap_transform(params.cap_length_m)
    return cap @ cylinder_transform(q, params.length_m) @ cap


def stack_transforms(states, params_list) -> list[np.ndarray]:
    """eq. 8.15: world poses of each segment's top, 0A_i = 0A_{i-1} (i-1)A_i."""
    out = []
    a = np.eye(4)
    for q, p in zip(states, params_list):
        a = a @ segment_transform(q, p)
        out.append(a)
    return out
