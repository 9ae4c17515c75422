"""A shape-memory-alloy (NiTi) coil spring: Joule heating, convective cooling, a hysteretic martensite
fraction with stress-shifted transformation temperatures and rescaled minor loops, a de-twinning
plateau of the cold martensite, and the coil's tension.

The coil is the actuator of the seed's soft-beam rig (seed chapter 4, appendix A.1.3): 0.25 mm NiTi
wire (Dynalloy Flexinol, "~70 C" at no load, sect. 4.2.2) programmed into a counter-wound coil of
3.2 mm inner diameter, 26.2 mm long when free, installed stretched to 97.0 mm (sect. 4.7).

Equations
---------
Geometry (wire diameter ``d``, mean coil diameter ``D = D_inner + d``, ``n`` active turns, free
length ``L_f``), the close-coiled helical spring, with the martensite fraction ``xi`` split into a
twinned part and a de-twinned (stress-induced, oriented) part ``xi_s <= xi`` (Brinson 1993)::

    F = k(xi) (L - L_f - delta_L xi_s)            (> 0; a coil shorter than that is slack and carries nothing)
    k(xi) = G(xi) d^4 / (8 D^3 n),  G(xi) = xi G_M + (1 - xi) G_A
    tau = beta F,  beta = 8 D / (pi d^3)          (shear stress at the wire surface)
    delta_L = gamma_L pi n D^2 / d,  gamma_L = sqrt 3 eps_L

(the surface shear strain of the spring is ``gamma = d delta / (pi n D^2)``, so ``delta_L`` is the
extension that de-twinning all the martensite would give: 0.50 m here, seven times the installed
stretch). The austenite remembers the free length; twinned martensite is the soft elastic phase;
de-twinned martensite carries its transformation strain, which heating recovers.

De-twinning (the cold coil's plateau): the de-twinned share only grows, to what the stress demands,

    xi_s >= xi G((F - F_s(T)) / (F_f - F_s)),   G(y) = (1 - cos(pi y)) / 2 on [0, 1] (0 below, 1 above)
    F_s,f(T) = tau_s,f / beta + max(0, T - Ms) / kappa

with Brinson's critical stresses (100 and 170 MPa in tension, 57.7 and 98.1 MPa in shear by von
Mises; Dynalloy's spring data use ~70 MPa for the cold "deformation force") and, above Ms, Brinson's
rise of the critical stress along the Clausius-Clapeyron line (``kappa`` below), so a hot coil's
martensite does not de-twin under its own blocking force. Solved as one monotone scalar equation
(``F`` falls as ``xi_s`` rises). A cold coil pulled out is elastic (``k_M``) up to 0.103 N, then
stretches on a plateau of 0.103-0.175 N at a tangent stiffness of ~0.14 N/m (against 4.3 N/m
elastic); unloaded it springs back elastically and keeps the stretch (or goes slack); heating
recovers it: ``xi_s`` reverts in proportion to ``xi`` (Brinson's ``xi_s = xi_s0 xi / xi_0``), and
martensite formed on cooling is twinned until the stress de-twins it. Installed at 97 mm from cold,
the coil sits on the plateau: 0.116 N, ``xi_s`` = 0.087 (surface shear 65 MPa).

Electrical and thermal (wire length ``l_w = pi D n``, section ``A_w = pi d^2 / 4``, lumped wire
temperature ``T``, mass ``m = rho A_w l_w``, surface ``S = pi d l_w``)::

    R(xi) = (xi rho_M + (1 - xi) rho_A) l_w / A_w
    m c dT/dt = I^2 R(xi) - h S (T - T_amb) + m H dxi/dt

with ``H`` the latent heat (forming austenite, ``dxi < 0``, absorbs it). The cooling is first order
in ``T`` (free convection, as sect. 4.7 observed for the current-off response). De-twinning's own
dissipation is neglected.

Phase kinetics: cosine curves (Liang & Rogers 1990) in the stress-shifted temperature ``u = T -
kappa F``, one Clausius-Clapeyron slope ``C`` for both transformations applied to an effective
uniaxial stress ``sigma = (2 / sqrt 3) tau``::

    kappa = (2 / sqrt 3) beta / C                                   (K per N)
    major heating   xi = H((u - As) / (Af - As))                    H(x) = (1 + cos(pi x)) / 2 on [0, 1],
    major cooling   xi = H((u - Mf) / (Ms - Mf))                    1 below, 0 above

Minor loops (Liang & Rogers' rescaling of the branches for partial transformations): a reversal
inside a transformation, at the point ``(u_r, xi_r)``, starts a new branch through that point,
scaled to the fraction left to transform and ending where the opposite major branch ends::

    cooling from (u_r, xi_r):  xi = xi_r + (1 - xi_r) H((u - Mf) / (u_r - Mf))
    heating from (u_r, xi_r):  xi = xi_r H((u - u_r) / (Af - u_r))

so the fraction turns back at once (with zero slope at the reversal, the cosine's end) instead of
holding until the wire has crossed the whole hysteresis (26 K between the branches' middles). From
full martensite (``xi = 1``) heating follows the major branch, from full austenite cooling does: a
complete transformation wipes the minor-loop memory out (no nested return-point memory is kept).
Each branch spans at least 1 K (a reversal right at a major finish).

Integration, per step of length ``dt`` at current ``I`` and length ``L`` (both held over the step):
backward Euler in ``T`` with ``R`` from the previous phase, which gives a prediction
``T* = (T0 + dt I^2 R / (m c) + b T_amb) / (1 + b)``, ``b = dt h S / (m c)``, and the implicit
coupling ``T = T* + lambda (xi - xi0)``, ``lambda = H / (c (1 + b))``. The branch in force is
tested at the old phase; if it (or, failing that, the branch of a reversal at the present point)
moves the fraction, ``xi = B(T* + lambda (xi - xi0) - kappa F(xi))`` is solved by safeguarded Newton:
``F`` falls as ``xi`` rises (softer, and on heating the de-twinned share shrinks with ``xi``), so the
root is unique. The de-twinning update follows. Unconditionally stable (dt = 10 ms against 1 ms
within 0.5 % on Fig. 4.8) and cheap: pure float arithmetic, a few comparisons when nothing moves.

Calibration (seed sect. 4.7, Fig. 4.8: an isolated coil held at 97.0 mm in an Instron, 0.6 A for
60 s, 120 s off; end value 0.756 N, whose 95 % interval 0.0764 N is "10.1 % of the average"; the
current-off response "roughly a first-order response ... from free convection"; a non-zero initial
value). The turn count is not in the seed; ``active_turns = 29`` and ``htc_w_m2k = 89`` give at
0.6 A (dt = 10 ms, from cold)::

    t (s)   0     2     4     5     6     8     10    15    20    30    40    50    60
    F (N)   0.116 0.116 0.120 0.165 0.214 0.311 0.399 0.562 0.656 0.732 0.752 0.757 0.758
    T (C)   22    56    76    81    85    92    99    111   118   124   125   126   126
    xi      1.00  1.00  0.99  0.89  0.78  0.62  0.48  0.28  0.17  0.09  0.07  0.06  0.06

The blocked coil is still 6 % martensite at 60 s: its force is set by its temperature through the
stress shift (constrained recovery); the rise of the resistance as austenite forms keeps raising the
temperature, hence the slow tail. The temperature's time constant ``m c / (h S)`` is 3.79 s. After
the current is cut the force falls at once along the minor branch (0.65 N after 1 s, 0.28 N after
5 s) and is back at its cold value (0.114 N, the plateau) within 10 s; the temperature decays
exponentially (22.8 C after 20 s). The cold force is 15 % of the end value. Fully austenitic, the
coil would pull 0.82 N at 97 mm (0.7 A reaches it: steady 165 C). The wire (29 turns, 0.31 m) is
5.1 ohm cold and 6.4 ohm hot, so 0.7 A needs 4.5 V of the rig's 6.00 V supply (sect. 4.5.2),
consistent with the driver saturating "near 700 mA".

What the two structural terms do in the beam (plants/beam.py): the cold antagonist no longer pulls
its elastic 0.37 N at 30 deg but ~0.16 N on its plateau, so the hot coil bends the prismatic beam to
~42 deg at 0.7 A (it reached ~33 deg with a linear martensite); and when the host's PID cuts the
current near its target the fraction turns back within tenths of a second, so the loop regulates
instead of limit-cycling across the hysteresis. The price is history: a coil stretched cold keeps
its stretch, so after a pull one way the beam rests a few degrees to that side (sect. 4.8: the
system "did not return to 0 deg before it started the next test").

Assumptions (stated, not hidden):
- One lumped wire temperature (Biot number ~1e-3); no conduction into the crimps or leads.
- Linear convection coefficient ``h`` (free convection plus radiation lumped, no dependence on the
  temperature difference), still air at ``T_amb``.
- Resistivity depends on phase only (no temperature coefficient within a phase).
- One lumped stress for the whole wire section (the surface shear stress for de-twinning, its
  von Mises equivalent for the stress shift): the torsional stress gradient is folded into the
  smooth start and finish of the plateau. De-twinning never reverses mechanically (only heating
  recovers it); no plasticity, no functional fatigue; the austenite's memorised length is the free
  length.
- Minor loops without nested return-point memory (each reversal's branch runs to the major
  finish), and a reversal of a barely-started transformation already turns back at once.
- Quasi-static mechanics of the coil itself (massless spring, current and length held over a step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["CoilParams", "SMACoil", "celsius"]


def celsius(t_c: float) -> float:
    """Kelvin from degrees Celsius."""
    return t_c + 273.15


@dataclass(frozen=True)
class CoilParams:
    """Geometry, alloy, thermal and transformation parameters of one NiTi coil spring."""

    wire_diameter_m: float = 0.25e-3
    """NiTi wire diameter: 0.25 mm (seed appendix A.1.3)."""

    inner_diameter_m: float = 3.2e-3
    """Coil inner diameter: 3.2 mm (seed appendix A.1.3); the mean diameter adds one wire diameter."""

    free_length_m: float = 26.2e-3
    """Free (programmed, austenite) length of the coil: 26.2 mm (seed sect. 4.7)."""

    installed_length_m: float = 97.0e-3
    """Length of the coil in the neutral configuration of the beam, also the length the Instron held
    it at for Fig. 4.8: 97.0 mm (seed sect. 4.7)."""

    active_turns: float = 29.0
    """Active turns of both counter-wound halves together. Not given by the seed: calibrated so the
    blocking force at 0.6 A after 60 s is 0.76 N (seed Fig. 4.8, sect. 4.7; 0.758 N here); see the
    module docstring. The resulting wire resistance (5.1-6.4 ohm) fits the 6.00 V supply of sect. 4.5.2."""

    shear_modulus_austenite_pa: float = 28.2e9
    """Austenite shear modulus: E_A = 75 GPa (typical NiTi handbook range 75-83 GPa) with Poisson ratio
    0.33 (Dynalloy F1140), G = E / (2 (1 + nu))."""

    shear_modulus_martensite_pa: float = 10.5e9
    """Martensite shear modulus: E_M = 28 GPa (typical NiTi handbook range 28-41 GPa) with nu = 0.33."""

    resistivity_martensite_ohm_m: float = 80e-8
    """Electrical resistivity of the martensite: 80 micro-ohm cm (Dynalloy F1140, approx.)."""

    resistivity_austenite_ohm_m: float = 100e-8
    """Electrical resistivity of the austenite: 100 micro-ohm cm (Dynalloy F1140, approx.)."""

    density_kg_m3: float = 6450.0
    """NiTi density: 6.45 g/cm^3 (Dynalloy F1140)."""

    specific_heat_j_kgk: float = 837.0
    """Specific heat: 0.2 cal/(g C) (Dynalloy F1140). With the flat minor loops and linear martensite
    of the earlier model 0.60 had been used to make the closed loop fast enough; with the minor loops
    and the de-twinning plateau the data-sheet value gives the seed's closed-loop settling (sect. 4.8,
    4.5-7.5 s). Only time scales depend on it (with ``htc_w_m2k``: m c / (h S) = 3.79 s)."""

    latent_heat_j_kg: float = 24.2e3
    """Latent heat of transformation: 5.78 cal/g (Dynalloy F1140)."""

    martensite_finish_k: float = celsius(42.0)
    """Mf at zero stress. Dynalloy's 70 C "LT" Flexinol (As about 70 C: seed sect. 4.2.2 gives "approximately
    70 C at no load"); Mf/Ms/As/Af = 42/52/68/78 C are the manufacturer's typical figures."""

    martensite_start_k: float = celsius(52.0)
    """Ms at zero stress (Dynalloy LT typical)."""

    austenite_start_k: float = celsius(68.0)
    """As at zero stress (Dynalloy LT typical; the seed's "transition temperature ~70 C", sect. 4.2.2)."""

    austenite_finish_k: float = celsius(78.0)
    """Af at zero stress (Dynalloy LT typical)."""

    clausius_clapeyron_pa_k: float = 10e6
    """Stress-temperature slope of both transformations, 10 MPa/K (NiTi: roughly 6-15 MPa/K). The seed
    states the direction only: "Higher stress causes the transition temperature to increase"
    (sect. 4.2.2). One slope for both keeps the hysteresis width independent of stress."""

    htc_w_m2k: float = 89.0
    """Convection (plus radiation) coefficient over the wire surface. Not measured by the seed. Free
    convection from a horizontal 0.25 mm cylinder at ~100 K excess: Ra ~ 0.08, Nu = 1.02 Ra^0.148 ~ 0.7
    (Morgan's correlation), h ~ 84 W/(m^2 K), plus ~2-4 of radiation; at 97 mm the coil's turns are
    3.3 mm (13 wire diameters) apart, so it is treated as a wire. 89 is the value that, with
    ``active_turns``, gives Fig. 4.8's end value (0.758 N); it sets the steady temperatures (126 C
    blocked at 0.6 A, 165 C at 0.7 A) and, with ``specific_heat_j_kgk``, the time constant (3.79 s)."""

    detwin_start_shear_pa: float = 100e6 / math.sqrt(3.0)
    """Surface shear stress at which the cold (twinned) martensite starts to de-twin: Brinson's critical
    stress for the start of stress-induced (detwinned) martensite, sigma_s^cr = 100 MPa in tension
    (Brinson 1993, J. Intell. Mater. Syst. Struct. 4:229, Table 1), as a shear stress by von Mises,
    100 / sqrt 3 = 57.7 MPa. Above Ms it rises with the Clausius-Clapeyron line (Brinson's
    sigma_cr + C_M (T - Ms)), so a hot coil's martensite does not de-twin under the blocking force."""

    detwin_finish_shear_pa: float = 170e6 / math.sqrt(3.0)
    """Surface shear stress at which de-twinning is complete: Brinson's sigma_f^cr = 170 MPa (same
    table), 98.1 MPa in shear. Dynalloy's Flexinol actuator-spring data put the cold spring's
    "cooling deformation force" at ~70 MPa (10 ksi), inside this band."""

    transformation_strain: float = 0.067
    """Maximum recoverable (de-twinning) strain epsilon_L in tension: 6.7 % (Brinson 1993, Table 1), as a
    surface shear strain gamma_L = sqrt 3 epsilon_L (von Mises). On the plateau it only sets how far the
    cold coil stretches per unit of de-twinned martensite (``detwin_extension_m``, 0.50 m: the coil
    never gets near full de-twinning); the plateau's force is set by the stresses above."""

    ambient_k: float = celsius(22.0)
    """Room temperature (the seed's lab; not stated)."""

    overheat_limit_k: float = celsius(150.0)
    """Temperature above which ``SMACoil.overheated`` is set. A configurable check, not physics (the
    coils were shape-set at 390 C, appendix A.1.3; long stays far above Af degrade the memory). The
    seed's own 60 s at 0.6 A stays below it (126-127 C steady); full current held for about 12 s from
    cold trips it (165 C steady)."""

    def __post_init__(self) -> None:
        if not (self.wire_diameter_m > 0 and self.inner_diameter_m > 0 and self.active_turns > 0):
            raise ValueError("coil wire diameter, inner diameter and turns must be positive")
        if not (0 < self.free_length_m < self.installed_length_m):
            raise ValueError("the installed length must exceed the free length (an extension spring)")
        if not (0 < self.shear_modulus_martensite_pa < self.shear_modulus_austenite_pa):
            raise ValueError("need 0 < G_M < G_A (the martensite is the soft phase)")
        if not (self.resistivity_martensite_ohm_m > 0 and self.resistivity_austenite_ohm_m > 0):
            raise ValueError("resistivities must be positive")
        if not (self.density_kg_m3 > 0 and self.specific_heat_j_kgk > 0 and self.htc_w_m2k > 0):
            raise ValueError("density, specific heat and heat-transfer coefficient must be positive")
        if self.latent_heat_j_kg < 0:
            raise ValueError("latent heat must be >= 0")
        if not (self.martensite_finish_k < self.martensite_start_k <= self.austenite_start_k < self.austenite_finish_k):
            raise ValueError("need Mf < Ms <= As < Af (the branches must not cross)")
        if not (0 < self.detwin_start_shear_pa < self.detwin_finish_shear_pa):
            raise ValueError("need 0 < de-twinning start stress < finish stress")
        if not (0 < self.transformation_strain < 0.1):
            raise ValueError("the transformation strain must lie in (0, 0.1)")
        if self.clausius_clapeyron_pa_k <= 0:
            raise ValueError("the Clausius-Clapeyron slope must be positive")

    # ----------------------------------------------------------------------------- derived values
    @property
    def mean_diameter_m(self) -> float:
        """Mean coil diameter D = inner diameter + wire diameter."""
        return self.inner_diameter_m + self.wire_diameter_m

    @property
    def wire_length_m(self) -> float:
        """Wire length pi D n."""
        return math.pi * self.mean_diameter_m * self.active_turns

    @property
    def wire_area_m2(self) -> float:
        return math.pi * self.wire_diameter_m**2 / 4.0

    @property
    def rate_per_modulus_m(self) -> float:
        """d^4 / (8 D^3 n): the spring rate per pascal of shear modulus (k = G times this)."""
        return self.wire_diameter_m**4 / (8.0 * self.mean_diameter_m**3 * self.active_turns)

    @property
    def rate_austenite_n_m(self) -> float:
        return self.shear_modulus_austenite_pa * self.rate_per_modulus_m

    @property
    def rate_martensite_n_m(self) -> float:
        return self.shear_modulus_martensite_pa * self.rate_per_modulus_m

    @property
    def resistance_martensite_ohm(self) -> float:
        return self.resistivity_martensite_ohm_m * self.wire_length_m / self.wire_area_m2

    @property
    def resistance_austenite_ohm(self) -> float:
        return self.resistivity_austenite_ohm_m * self.wire_length_m / self.wire_area_m2

    @property
    def heat_capacity_j_k(self) -> float:
        """m c of the wire."""
        return self.density_kg_m3 * self.wire_area_m2 * self.wire_length_m * self.specific_heat_j_kgk

    @property
    def conductance_w_k(self) -> float:
        """h S: convective conductance of the wire surface to ambient."""
        return self.htc_w_m2k * math.pi * self.wire_diameter_m * self.wire_length_m

    @property
    def thermal_time_constant_s(self) -> float:
        """m c / (h S): the first-order heating/cooling time constant outside a transformation."""
        return self.heat_capacity_j_k / self.conductance_w_k

    @property
    def shift_k_per_n(self) -> float:
        """kappa: rise of the transformation temperatures per newton of coil force."""
        d = self.wire_diameter_m
        tau_per_n = 8.0 * self.mean_diameter_m / (math.pi * d**3)
        return (2.0 / math.sqrt(3.0)) * tau_per_n / self.clausius_clapeyron_pa_k

    @property
    def shear_per_newton_pa(self) -> float:
        """beta = 8 D / (pi d^3): surface shear stress per newton of coil force."""
        return 8.0 * self.mean_diameter_m / (math.pi * self.wire_diameter_m**3)

    @property
    def detwin_extension_m(self) -> float:
        """delta_L = gamma_L pi n D^2 / d: the coil's extension when all its martensite is de-twinned
        (the surface shear strain of a close-coiled spring is gamma = d delta / (pi n D^2))."""
        gamma_l = math.sqrt(3.0) * self.transformation_strain
        return gamma_l * math.pi * self.active_turns * self.mean_diameter_m**2 / self.wire_diameter_m

    @property
    def detwin_start_force_n(self) -> float:
        """Coil force at which cold martensite starts to de-twin (below Ms)."""
        return self.detwin_start_shear_pa / self.shear_per_newton_pa

    @property
    def detwin_finish_force_n(self) -> float:
        """Coil force at which cold martensite is fully de-twinned (below Ms)."""
        return self.detwin_finish_shear_pa / self.shear_per_newton_pa

    def surface_shear_stress_pa(self, force_n: float) -> float:
        """tau = 8 F D / (pi d^3)."""
        return 8.0 * force_n * self.mean_diameter_m / (math.pi * self.wire_diameter_m**3)

    def steady_temperature_k(self, current_a: float, martensite_fraction: float = 0.0) -> float:
        """Temperature at which I^2 R(xi) balances convection (default: hot, austenite resistance)."""
        r = (martensite_fraction * self.resistance_martensite_ohm
             + (1.0 - martensite_fraction) * self.resistance_austenite_ohm)
        return self.ambient_k + current_a * current_a * r / self.conductance_w_k


_MIN_SPAN_K = 1.0  # narrowest temperature span of a minor branch (a reversal right at a major finish)


def _hcos(x: float) -> float:
    """H(x) = 1 for x <= 0, (1 + cos(pi x)) / 2 on [0, 1], 0 for x >= 1 (decreasing)."""
    if x <= 0.0:
        return 1.0
    if x >= 1.0:
        return 0.0
    return 0.5 + 0.5 * math.cos(math.pi * x)


class SMACoil:
    """One NiTi coil spring. Inputs: the current through it and its length (imposed by whatever holds
    its ends); outputs: tension, temperature, resistance, martensite fraction (and its de-twinned part).

    ``step(dt_s, current_a, length_m=None)`` advances the state over ``dt_s`` with the current and
    the length (``None``: keep the last one) held constant, and returns the tension at the end.
    The coil starts cold (ambient, fully martensite) at its installed length unless told otherwise,
    de-twinned as far as being stretched cold to that length leaves it (on the de-twinning plateau).
    """

    __slots__ = ("params", "_rev", "_len", "_t", "_xi", "_xs", "_current", "_lf", "_ka", "_km", "_dk", "_ra",
                 "_rm", "_mc", "_hs", "_tamb", "_lat", "_kappa", "_as", "_af", "_wa", "_ms", "_mf", "_wm", "_tmax",
                 "_dl", "_fds", "_fdw", "_heating", "_c0", "_c1", "_o", "_w", "_kt")

    def __init__(self, params: CoilParams = CoilParams(), length_m: float | None = None,
                 temperature_k: float | None = None, martensite_fraction: float = 1.0,
                 detwinned_fraction: float | None = None):
        self.params = p = params
        if not (0.0 <= martensite_fraction <= 1.0):
            raise ValueError("martensite fraction must lie in [0, 1]")
        self._len = float(p.installed_length_m if length_m is None else length_m)
        self._t = float(p.ambient_k if temperature_k is None else temperature_k)
        self._xi = float(martensite_fraction)
        self._xs = 0.0
        self._current = 0.0
        self._rev = 0  # bumped by set_length_m / set_state (a structure watching the coil sees it)
        # cached constants (the step is pure float arithmetic on locals)
        self._lf = p.free_length_m
        self._ka = p.rate_austenite_n_m
        self._km = p.rate_martensite_n_m
        self._dk = self._km - self._ka
        self._ra = p.resistance_austenite_ohm
        self._rm = p.resistance_martensite_ohm
        self._mc = p.heat_capacity_j_k
        self._hs = p.conductance_w_k
        self._tamb = p.ambient_k
        self._lat = p.latent_heat_j_kg / p.specific_heat_j_kgk  # H / c, kelvin per unit of xi
        self._kappa = p.shift_k_per_n
        self._as = p.austenite_start_k
        self._af = p.austenite_finish_k
        self._wa = p.austenite_finish_k - p.austenite_start_k
        self._ms = p.martensite_start_k
        self._mf = p.martensite_finish_k
        self._wm = p.martensite_start_k - p.martensite_finish_k
        self._tmax = p.overheat_limit_k
        self._dl = p.detwin_extension_m
        self._fds = p.detwin_start_force_n
        self._fdw = p.detwin_finish_force_n - p.detwin_start_force_n
        self._kt = 0.0
        if detwinned_fraction is None:
            self._detwin()
        else:
            self._set_detwinned(detwinned_fraction)
        self._anchor_here()

    # ----------------------------------------------------------------------------- branches
    def _force(self, xi: float, xs: float, ext: float) -> float:
        e = ext - self._dl * xs
        return (self._ka + self._dk * xi) * e if e > 0.0 else 0.0

    def _set_heating(self, u: float, xi: float) -> None:
        """Heating branch from the point (u, xi): the major one from full martensite, else a minor
        one from u to Af scaled to xi (Liang-Rogers rescaling through the reversal point)."""
        self._heating = True
        if xi >= 1.0:
            self._c0, self._c1, self._o, self._w = 0.0, 1.0, self._as, self._wa
        else:
            f = self._af if self._af > u + _MIN_SPAN_K else u + _MIN_SPAN_K
            self._c0, self._c1, self._o, self._w = 0.0, xi, u, f - u

    def _set_cooling(self, u: float, xi: float) -> None:
        """Cooling branch from (u, xi): the major one from full austenite, else a minor one from u down
        to Mf scaled to the austenite left (1 - xi)."""
        self._heating = False
        if xi <= 0.0:
            self._c0, self._c1, self._o, self._w = 0.0, 1.0, self._mf, self._wm
        else:
            f = self._mf if self._mf < u - _MIN_SPAN_K else u - _MIN_SPAN_K
            self._c0, self._c1, self._o, self._w = xi, 1.0 - xi, f, u - f

    def _position(self, xi: float) -> float:
        """The stress-shifted temperature u at which the present branch passes through xi."""
        c1 = self._c1
        h = (xi - self._c0) / c1 if c1 > 0.0 else 1.0
        if h >= 1.0:
            return self._o
        if h <= 0.0:
            return self._o + self._w
        return self._o + self._w * math.acos(2.0 * h - 1.0) / math.pi

    def _u_now(self) -> float:
        return self._t - self._kappa * self._force(self._xi, self._xs, self._len - self._lf)

    def _anchor_here(self) -> None:
        """Start from the present state: full martensite heats along the major branch, full austenite
        cools along it, a partial state anchors minor branches at its present point."""
        if self._xi <= 0.0:
            self._set_cooling(0.0, 0.0)
        else:
            self._set_heating(self._u_now(), self._xi)

    def _set_detwinned(self, xs: float) -> None:
        if not (0.0 <= xs <= self._xi):
            raise ValueError("de-twinned fraction must lie in [0, martensite fraction]")
        self._xs = float(xs)

    def _detwin(self) -> None:
        """De-twin the martensite as far as the present stress demands (never back: only heating
        recovers it). Target xi_s >= xi G((F - F_s(T)) / (F_f - F_s)), G the rising cosine, with
        F_s(T) = F_s + max(0, T - Ms) / kappa (Brinson's critical stress above Ms)."""
        xi = self._xi
        ext = self._len - self._lf
        xs = self._xs
        k = self._ka + self._dk * xi
        dl = self._dl
        e = ext - dl * xs
        if e <= 0.0:
            self._kt = 0.0
            return
        self._kt = k
        if xi <= 0.0:
            return
        fs = self._fds
        if self._t > self._ms:
            fs += (self._t - self._ms) / self._kappa
        y = (k * e - fs) / self._fdw
        if y <= 0.0:
            return
        g = 1.0 if y >= 1.0 else 0.5 - 0.5 * math.cos(math.pi * y)
        hi = xi * g
        if hi <= xs:
            return
        # q(x) = x - xi G((k (ext - dl x) - fs) / w): increasing in x; root in [xs, hi]
        lo = xs
        w = self._fdw
        x = hi
        for _ in range(60):
            e = ext - dl * x
            y = (k * e - fs) / w if e > 0.0 else -1.0
            if y <= 0.0:
                g, dg = 0.0, 0.0
            elif y >= 1.0:
                g, dg = 1.0, 0.0
            else:
                g = 0.5 - 0.5 * math.cos(math.pi * y)
                dg = 0.5 * math.pi * math.sin(math.pi * y) * (-k * dl / w)
            q = x - xi * g
            if q > 0.0:
                hi = x
            elif q < 0.0:
                lo = x
            else:
                break
            xn = x - q / (1.0 - xi * dg)
            if not (lo < xn < hi):
                xn = 0.5 * (lo + hi)
            if abs(xn - x) < 1e-14:
                x = xn
                break
            x = xn
        self._xs = x = x if x < xi else xi
        # tangent of a continued stretch on the plateau: dL = dF / k + dl xi G'(F) dF
        e = ext - dl * x
        y = (k * e - fs) / w if e > 0.0 else -1.0
        if 0.0 < y < 1.0:
            self._kt = k / (1.0 + k * dl * xi * 0.5 * math.pi * math.sin(math.pi * y) / w)
        elif e <= 0.0:
            self._kt = 0.0

    # --------------------------------------------------------------------------------- dynamics
    def step(self, dt_s: float, current_a: float, length_m: float | None = None) -> float:
        """Advance by ``dt_s`` at ``current_a`` (either sign heats) and ``length_m``; return the tension."""
        if length_m is not None:
            self._len = length_m
        ext = self._len - self._lf
        xi0 = self._xi
        xs0 = self._xs
        mc = self._mc
        # thermal prediction (backward Euler in T, resistance of the phase at the start of the step)
        self._current = current_a
        power = current_a * current_a * (self._ra + (self._rm - self._ra) * xi0)
        b = dt_s * self._hs / mc
        tstar = (self._t + dt_s * power / mc + b * self._tamb) / (1.0 + b)
        kappa = self._kappa
        dl = self._dl
        e0 = ext - dl * xs0
        f0 = (self._ka + self._dk * xi0) * e0 if e0 > 0.0 else 0.0
        u0 = tstar - kappa * f0
        xi = xi0
        g = self._c0 + self._c1 * _hcos((u0 - self._o) / self._w)
        move = g < xi0 if self._heating else g > xi0
        if not move and 0.0 <= xi0 <= 1.0:
            # a reversal: the opposite branch starts at the present point (minor loop)
            if self._heating and xi0 < 1.0:
                p = self._position(xi0)
                if u0 < p - 1e-9 or xi0 <= 0.0:
                    saved = (self._c0, self._c1, self._o, self._w)
                    self._set_cooling(p, xi0)
                    g = self._c0 + self._c1 * _hcos((u0 - self._o) / self._w)
                    move = g > xi0
                    if not move:
                        self._heating = True
                        self._c0, self._c1, self._o, self._w = saved
            elif not self._heating and xi0 > 0.0:
                p = self._position(xi0)
                if u0 > p + 1e-9 or xi0 >= 1.0:
                    saved = (self._c0, self._c1, self._o, self._w)
                    self._set_heating(p, xi0)
                    g = self._c0 + self._c1 * _hcos((u0 - self._o) / self._w)
                    move = g < xi0
                    if not move:
                        self._heating = False
                        self._c0, self._c1, self._o, self._w = saved
        lam = self._lat / (1.0 + b)
        if move:
            xi = self._solve(tstar, lam, xi0, xs0, ext, g)
            self._xi = xi
            if self._heating and xi0 > 0.0:
                self._xs = xs0 * xi / xi0  # the de-twinned share reverts with the rest
            self._t = tstar + lam * (xi - xi0)
        elif current_a == 0.0 and -1e-9 < tstar - self._tamb < 1e-9:
            self._t = self._tamb  # cooled to ambient (within a nanokelvin): settle exactly
        else:
            self._t = tstar
        self._detwin()
        e = ext - dl * self._xs
        return (self._ka + self._dk * xi) * e if e > 0.0 else 0.0

    def _solve(self, tstar: float, lam: float, xi0: float, xs0: float, ext: float, g0: float) -> float:
        """Root of h(x) = x - B(u(x)) on the active branch B, u(x) = tstar + lam (x - xi0) - kappa F(x):
        F falls as x rises (softer, and on heating the de-twinned share shrinks with x), so u rises and
        B falls: h is strictly increasing and the root unique. Safeguarded Newton."""
        heating = self._heating
        c0, c1, o, w = self._c0, self._c1, self._o, self._w
        ka, dk, dl, kappa = self._ka, self._dk, self._dl, self._kappa
        eta = xs0 / xi0 if (heating and xi0 > 0.0) else 0.0
        if heating:
            lo, hi = 0.0, xi0
        else:
            lo, hi = xi0, 1.0
        x = g0 if lo <= g0 <= hi else xi0
        a = math.pi / w
        for _ in range(60):
            if heating:
                e = ext - dl * eta * x
                de = -dl * eta
            else:
                e = ext - dl * xs0
                de = 0.0
            if e > 0.0:
                f = (ka + dk * x) * e
                df = dk * e + (ka + dk * x) * de
            else:
                f = df = 0.0
            u = tstar + lam * (x - xi0) - kappa * f
            du = lam - kappa * df
            s = (u - o) / w
            if s <= 0.0:
                bv, db = c0 + c1, 0.0
            elif s >= 1.0:
                bv, db = c0, 0.0
            else:
                bv = c0 + c1 * (0.5 + 0.5 * math.cos(math.pi * s))
                db = -0.5 * c1 * a * math.sin(math.pi * s) * du
            h = x - bv
            if h > 0.0:
                hi = x
            elif h < 0.0:
                lo = x
            else:
                return x
            xn = x - h / (1.0 - db)
            if not (lo < xn < hi):
                xn = 0.5 * (lo + hi)
            if abs(xn - x) < 1e-13:
                return xn
            x = xn
        return x

    def set_length_m(self, length_m: float) -> None:
        """Impose the length (the structure holding the ends moved) without advancing time."""
        self._len = float(length_m)
        self._rev += 1

    def set_state(self, temperature_k: float | None = None, martensite_fraction: float | None = None,
                  detwinned_fraction: float | None = None) -> None:
        """Put the coil in a given thermal/phase state (test set-ups, warm starts). The de-twinned
        fraction is kept (capped at the martensite fraction) unless given; the hysteresis branches
        restart from the new state."""
        if temperature_k is not None:
            self._t = float(temperature_k)
        if martensite_fraction is not None:
            if not (0.0 <= martensite_fraction <= 1.0):
                raise ValueError("martensite fraction must lie in [0, 1]")
            self._xi = float(martensite_fraction)
            if self._xs > self._xi:
                self._xs = self._xi
        if detwinned_fraction is not None:
            self._set_detwinned(detwinned_fraction)
        self._anchor_here()
        self._rev += 1

    # ------------------------------------------------------------------------------ observables
    def force_at(self, length_m: float) -> float:
        """Tension at another length with the present phase and de-twinning (no time passes)."""
        e = length_m - self._lf - self._dl * self._xs
        if e <= 0.0:
            return 0.0
        return (self._ka + self._dk * self._xi) * e

    @property
    def force_n(self) -> float:
        """Tension the coil pulls its ends together with (N, >= 0)."""
        return self.force_at(self._len)

    @property
    def stiffness_n_m(self) -> float:
        """Elastic dF/dL at the present phase (0 when slack; on the de-twinning plateau the tangent
        of a continued stretch is lower)."""
        if self._len - self._lf - self._dl * self._xs <= 0.0:
            return 0.0
        return self._ka + self._dk * self._xi

    @property
    def tangent_stiffness_n_m(self) -> float:
        """dF/dL of a continued stretch as of the last step: the elastic rate, the plateau's much lower
        one while the martensite de-twins, 0 when slack."""
        return self._kt

    @property
    def length_m(self) -> float:
        return self._len

    @property
    def temperature_k(self) -> float:
        """Lumped wire temperature (K)."""
        return self._t

    @property
    def martensite_fraction(self) -> float:
        """xi in [0, 1]: 1 is all martensite (cold, soft), 0 all austenite (hot, contracted)."""
        return self._xi

    @property
    def detwinned_fraction(self) -> float:
        """xi_s in [0, xi]: the stress-induced (de-twinned) part of the martensite."""
        return self._xs

    @property
    def resistance_ohm(self) -> float:
        """Wire resistance at the present phase."""
        return self._ra + (self._rm - self._ra) * self._xi

    @property
    def current_a(self) -> float:
        """Current of the last step."""
        return self._current

    @property
    def voltage_v(self) -> float:
        """Voltage across the wire at the last step's current."""
        return self._current * self.resistance_ohm

    @property
    def power_w(self) -> float:
        """Joule power I^2 R at the last step's current."""
        return self._current * self._current * self.resistance_ohm

    @property
    def overheated(self) -> bool:
        """True while the wire is above ``params.overheat_limit_k``."""
        return self._t > self._tmax

    def transformation_temperatures_k(self, force_n: float | None = None) -> tuple[float, float, float, float]:
        """(Mf, Ms, As, Af) of the major loop shifted by a tension (default: the present one)."""
        p = self.params
        s = self._kappa * (self.force_n if force_n is None else force_n)
        return (p.martensite_finish_k + s, p.martensite_start_k + s, p.austenite_start_k + s, p.austenite_finish_k + s)
