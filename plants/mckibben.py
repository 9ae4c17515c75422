"""A McKibben (braided pneumatic muscle) chamber: force, length and gas volume.

Follows the Chou-Hannaford model the seed uses (seed eq. 8.5, refs [290, 305]) for a braid of
inextensible threads of length ``b`` wound ``n`` times around the bladder:

    L = b cos(theta),  D = b sin(theta) / (n pi)                          (braid geometry)
    V_braid(L) = pi D^2 L / 4 = L (b^2 - L^2) / (4 pi n^2)                (volume inside the braid)
    F_CH = (pi D0^2 p / 4) (3 (1 - eps)^2 / tan^2 theta0 - 1 / sin^2 theta0),
           eps = 1 - L / L0                                               (seed eq. 8.5)

with ``L0, D0, theta0`` the rest (unpressurised) length, diameter and fibre angle, so that
``b = L0 / cos(theta0)`` and ``n = b sin(theta0) / (pi D0)``. Writing ``x = L / L0``,
``c = cos^2(theta0)`` and ``A = pi D0^2 / (4 sin^2 theta0)``:

    F_CH = A p (3 c x^2 - 1),      V_braid = A L0 x (1 - c x^2).

The seed's actuator (appendix D, Fig. D.4 and sect. D.5) is 1 cm in diameter and 9 cm long at rest.
The fibre angle is not given. theta0 = 40 deg is used: near rest a 40 deg braid gains 1.8 % of volume
per 1 % of contraction (a 30 deg braid, the appendix C.1 value, gains 5 %), so it can contract a
plausible 15 % while its volume grows only as much as the fill times of Table D.2 allow with the
valve that passes the seed's 6.4 L/min (sect. D.5.2). Its braid-limited free contraction is
1 - 1/(sqrt(3) cos theta0) = 24.6 %; with the default bladder the free actuator contracts 6.5 % at
34 kPa and 15.5 % at 172 kPa, and its gas volume grows from 7.4 mL at rest to 8.7 mL.

Force balance on the ends (tension positive, ``load`` pulls the actuator longer)::

    F_net(p, L) = F_CH(p, L) - k_b (L0 - L),      c_d dL/dt = load - F_net(p, L)

``k_b`` lumps the latex bladder's elasticity into an axial spring (without it an unloaded
Chou-Hannaford actuator would jump to full contraction at any positive pressure); ``c_d`` lumps the
braid's friction and the latex's viscoelasticity into a viscous damper (seed sect. 6.3.2: the theory
"does not account for friction or expansion of the balloon"). ``c_d = 0`` is the quasi-static
actuator, always at ``F_net = load``; its equilibrium has the closed form

    3 A p c x^2 + k_b L0 x - (A p + k_b L0 + load) = 0.

Assumptions (stated, not hidden):
- Massless actuator (first-order length dynamics; quasi-static when ``c_d = 0``).
- Thin bladder always in contact with the braid: the gas volume is the braid volume plus a fixed
  dead volume (end plug bore, barb, tube stub), so an empty actuator is not zero volume.
- The actuator cannot be stretched beyond its rest length (end fittings and the straightened
  bladder act as a stop): a load larger than the pressure force leaves it at L0.
- Gauge pressures below zero are treated as zero in the force (the braid cannot push).

Units are SI throughout; pressures are gauge (Pa above atmosphere) at this interface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["McKibbenParams", "McKibben"]


@dataclass(frozen=True)
class McKibbenParams:
    """Geometry, bladder, thermal and leak parameters of one McKibben chamber."""

    rest_length_m: float = 0.090
    """Active length at rest: 9 cm (seed sect. D.5, Fig. D.4)."""

    rest_diameter_m: float = 0.010
    """Braid diameter at rest: 1 cm (seed sect. D.5, Fig. D.4)."""

    rest_braid_angle_rad: float = math.radians(40.0)
    """Unactuated fibre angle theta0 to the actuator axis. Not given by the seed; 40 deg chosen so
    the volume growth matches the fill time of Table D.2 (see the module docstring)."""

    bladder_stiffness_n_m: float = 600.0
    """Lumped axial stiffness of the latex bladder. Calibrated against seed Table D.2, not measured: it
    sets how the volume grows with pressure (7.4 -> 8.7 mL up to 172 kPa), hence the fill times
    (95 % of 172 kPa after 0.18 s; the seed: 0.17 s) and how steeply the creep after a fill varies
    with pressure. The free actuator then contracts 15.5 % at 172 kPa, 63 % of its braid limit (the
    lab's 120 mm McKibbens reach 29 % of a 33 % limit "fully actuated", seed sects. 6.2.2, 7.2.1)."""

    damping_n_s_m: float = 20.0
    """Lumped viscous damping of braid friction and latex viscoelasticity (0 = quasi-static).
    Calibrated against seed Table D.2: the length time constant c_d / (dF_net/dL) is 24 ms at 34 kPa
    and 12 ms at 172 kPa, so after a fast low-pressure fill the actuator keeps contracting, its volume
    grows and the 34 kPa reading falls back into its 5 % band (seed: -0.0 kPa steady-state error),
    while at high pressure, where the braid is near its limit, the creep hardly moves the pressure."""

    dead_volume_m3: float = 0.3e-6
    """Gas volume outside the braid: end plug bore, barb and tube stub inside the zip-tied end
    (0.3 mL, an estimate for an 1/8" plug; seed sect. 7.2.1 describes the end fittings)."""

    wall_htc_w_m2k: float = 475.0
    """Gas-to-wall heat-transfer coefficient over the braid surface pi D L. 0 gives adiabatic
    air, ``math.inf`` isothermal air. Calibrated against seed Table D.2: the gas heats while it fills
    and the cooling afterwards (thermal time constant 8 ms at 34 kPa, 17 ms at 172 kPa) takes back
    part of the valve-closing overshoot, which sets the steady-state errors."""

    leak_sonic_conductance_m3_s_pa: float = 0.0
    """Optional leak orifice to atmosphere, ISO 6358 sonic conductance (0 = no leak)."""

    leak_critical_ratio: float = 0.5
    """Critical pressure ratio b of the leak orifice (ISO 6358; 0.5 is a sharp-edged hole)."""

    def __post_init__(self) -> None:
        if not (self.rest_length_m > 0 and self.rest_diameter_m > 0):
            raise ValueError("McKibben rest length and diameter must be positive")
        if not (0.0 < self.rest_braid_angle_rad < math.atan(math.sqrt(2.0))):
            raise ValueError("rest braid angle must lie in (0, 54.7 deg) for a contractile actuator")
        if self.bladder_stiffness_n_m <= 0:
            raise ValueError("bladder stiffness must be positive")
        if self.damping_n_s_m < 0:
            raise ValueError("damping must be >= 0")
        if self.dead_volume_m3 <= 0:
            raise ValueError("dead volume must be positive (an empty actuator is not zero volume)")
        if self.wall_htc_w_m2k < 0 or self.leak_sonic_conductance_m3_s_pa < 0:
            raise ValueError("heat-transfer coefficient and leak conductance must be >= 0")
        if not (0.0 <= self.leak_critical_ratio < 1.0):
            raise ValueError("leak critical ratio must lie in [0, 1)")

    # derived braid geometry -------------------------------------------------------------------
    @property
    def thread_length_m(self) -> float:
        """Braid thread length b = L0 / cos(theta0)."""
        return self.rest_length_m / math.cos(self.rest_braid_angle_rad)

    @property
    def thread_turns(self) -> float:
        """Turns n of one thread around the actuator: n = b sin(theta0) / (pi D0)."""
        return self.thread_length_m * math.sin(self.rest_braid_angle_rad) / (math.pi * self.rest_diameter_m)

    @property
    def min_free_length_m(self) -> float:
        """Length at which the braid force vanishes (theta = 54.7 deg): L0 / (sqrt(3) cos theta0)."""
        return self.rest_length_m / (math.sqrt(3.0) * math.cos(self.rest_braid_angle_rad))


class McKibben:
    """One McKibben chamber. The pneumatic plant owns its gas; this object owns its shape.

    The length is a state: the pneumatic plant integrates it (``c_d dL/dt = load - F_net``) and
    writes it back after every step. Another plant may impose it with ``set_length_m``
    (``set_length_m(None)`` frees it again). Used on its own, ``settle(p)`` puts it at the
    quasi-static equilibrium of a gauge pressure.
    """

    def __init__(self, params: McKibbenParams = McKibbenParams(), load_n: float = 0.0):
        self.params = params
        self._load_n = float(load_n)
        self._imposed_length_m: float | None = None
        self.revision = 0  # bumped when the load or the imposed length changes (the plant watches it)
        p = params
        s2 = math.sin(p.rest_braid_angle_rad) ** 2
        self.cos2 = math.cos(p.rest_braid_angle_rad) ** 2  # c = cos^2 theta0
        self.area_m2 = math.pi * p.rest_diameter_m**2 / (4.0 * s2)  # A: F_CH = A p (3 c x^2 - 1)
        self._pressure_pa = 0.0
        self._length_m = p.rest_length_m

    # ----------------------------------------------------------------------------- external inputs
    @property
    def load_n(self) -> float:
        """External tensile load on the actuator (N, positive pulls it longer)."""
        return self._load_n

    def set_load_n(self, load_n: float) -> None:
        self._load_n = float(load_n)
        self.revision += 1

    def set_length_m(self, length_m: float | None) -> None:
        """Impose the length (another plant holds the ends), or ``None`` to free it."""
        if length_m is not None:
            length_m = float(length_m)
            if not (0.0 < length_m < self.params.thread_length_m):
                raise ValueError(f"length {length_m} m outside the braid's range (0, {self.params.thread_length_m:.4f})")
            self._length_m = length_m
        self._imposed_length_m = length_m
        self.revision += 1

    @property
    def imposed_length_m(self) -> float | None:
        return self._imposed_length_m

    # ------------------------------------------------------------------------------ model equations
    def force_n(self, p_gauge_pa: float, length_m: float | None = None) -> float:
        """Chou-Hannaford braid force (seed eq. 8.5) at a pressure and length (default: current)."""
        p = self.params
        if length_m is None:
            length_m = self.length_m
        eps = 1.0 - length_m / p.rest_length_m
        th = p.rest_braid_angle_rad
        return (math.pi * p.rest_diameter_m**2 * p_gauge_pa / 4.0) * (
            3.0 * (1.0 - eps) ** 2 / math.tan(th) ** 2 - 1.0 / math.sin(th) ** 2
        )

    def bladder_force_n(self, length_m: float) -> float:
        """Lumped bladder spring force resisting contraction: k_b (L0 - L)."""
        return self.params.bladder_stiffness_n_m * (self.params.rest_length_m - length_m)

    def net_force_n(self, p_gauge_pa: float, length_m: float | None = None) -> float:
        """Tension the actuator exerts on its ends: braid force minus bladder spring."""
        if length_m is None:
            length_m = self.length_m
        return self.force_n(max(p_gauge_pa, 0.0), length_m) - self.bladder_force_n(length_m)

    def braid_volume_m3(self, length_m: float) -> float:
        """Volume inside the braid at a length: L (b^2 - L^2) / (4 pi n^2)."""
        b = self.params.thread_length_m
        n = self.params.thread_turns
        return length_m * (b * b - length_m * length_m) / (4.0 * math.pi * n * n)

    def gas_volume_at_length_m3(self, length_m: float) -> float:
        """Braid volume plus the dead volume."""
        return self.braid_volume_m3(length_m) + self.params.dead_volume_m3

    def _free_x(self, p_gauge_pa: float, load_n: float) -> float:
        """Equilibrium x = L/L0 of the free actuator: root of 3 A p c x^2 + K x - (A p + K + load) = 0."""
        k = self.params.bladder_stiffness_n_m * self.params.rest_length_m
        if p_gauge_pa <= 0.0:
            return 1.0
        a = self.area_m2 * p_gauge_pa
        ac3 = 3.0 * a * self.cos2
        x = (-k + math.sqrt(k * k + 4.0 * ac3 * (a + k + load_n))) / (2.0 * ac3)
        return 1.0 if x > 1.0 else x

    def equilibrium_length_m(self, p_gauge_pa: float, load_n: float | None = None) -> float:
        """Quasi-static length at a gauge pressure under a load (default: the current load)."""
        if self._imposed_length_m is not None and load_n is None:
            return self._imposed_length_m
        return self.params.rest_length_m * self._free_x(p_gauge_pa, self._load_n if load_n is None else load_n)

    def volume_and_slope(self, p_gauge_pa: float) -> tuple[float, float]:
        """Quasi-static gas volume (m^3) and dV/dp (m^3/Pa) for the current load or imposed length."""
        dead = self.params.dead_volume_m3
        if self._imposed_length_m is not None:
            return self.braid_volume_m3(self._imposed_length_m) + dead, 0.0
        c = self.cos2
        l0 = self.params.rest_length_m
        vk = self.area_m2 * l0
        if p_gauge_pa <= 0.0:
            x = self._free_x(0.0, self._load_n)
            return vk * x * (1.0 - c * x * x) + dead, 0.0
        x = self._free_x(p_gauge_pa, self._load_n)
        if x >= 1.0:  # held at the rest-length stop by the load
            return vk * (1.0 - c) + dead, 0.0
        a = self.area_m2 * p_gauge_pa
        k = self.params.bladder_stiffness_n_m * l0
        # implicit derivative of G(x, p) = 3 A p c x^2 + K x - A p - K - load = 0
        dx_dp = -(3.0 * c * x * x - 1.0) * self.area_m2 / (6.0 * a * c * x + k)
        return vk * x * (1.0 - c * x * x) + dead, vk * (1.0 - 3.0 * c * x * x) * dx_dp

    def volume_m3(self, p_gauge_pa: float) -> float:
        """Quasi-static gas volume at a gauge pressure for the current load (or imposed length)."""
        return self.volume_and_slope(p_gauge_pa)[0]

    def wall_area_m2(self, length_m: float | None = None) -> float:
        """Heat-exchange area pi D L of the braid at a length (default: current)."""
        if length_m is None:
            length_m = self.length_m
        return math.pi * self.diameter_at_length_m(length_m) * length_m

    def diameter_at_length_m(self, length_m: float) -> float:
        """Braid diameter D = b sin(theta) / (n pi) with cos(theta) = L / b."""
        b = self.params.thread_length_m
        s = math.sqrt(max(0.0, 1.0 - (length_m / b) ** 2))
        return b * s / (math.pi * self.params.thread_turns)

    # ----------------------------------------------------------------------------------- state
    def settle(self, p_gauge_pa: float) -> None:
        """Set the pressure and put a free actuator at its quasi-static length (stand-alone use)."""
        self._pressure_pa = float(p_gauge_pa)
        if self._imposed_length_m is None:
            self._length_m = self.equilibrium_length_m(p_gauge_pa)

    def _set_state(self, p_gauge_pa: float, length_m: float) -> None:
        """Written by the pneumatic plant after each step."""
        self._pressure_pa = p_gauge_pa
        self._length_m = length_m

    @property
    def pressure_pa(self) -> float:
        """Gauge pressure (last written by the pneumatic plant, or by ``settle``)."""
        return self._pressure_pa

    @property
    def length_m(self) -> float:
        """Current length: imposed, or the state length."""
        return self._imposed_length_m if self._imposed_length_m is not None else self._length_m

    @property
    def contraction(self) -> float:
        """Strain eps = 1 - L/L0 (seed eq. 8.5), positive when contracted."""
        return 1.0 - self.length_m / self.params.rest_length_m

    @property
    def diameter_m(self) -> float:
        return self.diameter_at_length_m(self.length_m)
