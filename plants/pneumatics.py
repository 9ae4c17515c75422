"""Pneumatic network of the seed's addressable regulator (appendix D): supply, two 2-way valves,
a port manifold with the pressure sensor, tubing, and McKibben chambers.

One *channel* is one regulator board (seed Fig. D.2)::

    supply --[inflate valve, SOL 2]--> manifold (sensor) --[tube]--> chamber
                                          |
                                 [release valve, SOL 1] --> atmosphere

Several channels may feed one chamber (two regulators on one actuator, seed Fig. D.7).

Equations
---------
Valve and leak orifices, ISO 6358 (sonic conductance ``C``, critical pressure ratio ``b``), with
``K = C rho0 sqrt(T0 / Tu)`` and ``r = pd / pu`` (absolute pressures, ``pu >= pd``)::

    r <= b            mdot = K pu                                    (choked)
    b < r <= r_lam    mdot = K pu sqrt(1 - ((r - b) / (1 - b))^2)    (subsonic)
    r > r_lam         mdot = K phi(r_lam) (pu - pd) / (1 - r_lam)    (laminar end, r_lam = 0.999)

Reverse flow swaps the roles of the two ports (same ``C`` and ``b`` both ways). The laminar end
(as in the ISO 6358-based models of Simscape and Modelica) keeps the flow differentiable at zero
pressure difference. A valve's effective conductance is ``C * s`` with the opening ``s`` moving
linearly between 0 and 1 over the switching time after each coil change.

Tubing (length ``l``, bore ``d``, area ``A``), quasi-steady isothermal compressible pipe flow with the
gas density at the mean pressure, ``rho = (p1 + p2) / (2 R T)`` (so ``dp * rho = (p1^2 - p2^2)/(2RT)``)::

    dp = f (l / d) G^2 / (2 rho),  G = mdot / A,  Re = G d / mu,
    f = max(64 / Re, 0.3164 Re^-0.25)                 (Hagen-Poiseuille / Blasius)

which is inverted in closed form (``G = min(G_laminar(dp), G_turbulent(dp))``). Half of the tube's
volume is lumped into the manifold node, half into the chamber.

Manifold node (valve bodies, sensor port, board channels plus half the tube): isothermal at ambient
temperature, ``(V_m / R T) dp_m/dt = sum mdot``.

Chamber node (the McKibben plus half of each tube feeding it): ideal gas with mass and energy
balance. Inflow arrives at the tube (ambient) temperature, outflow leaves at the chamber temperature
``T = p V / (m R)``, the wall exchanges ``Q = h A (T_amb - T)`` with ``A = pi D L`` of the braid, and
the gas does work on the actuator, whose length ``L`` is a state (``plants.mckibben``)::

    dm/dt = sum mdot
    V dp/dt + gamma p (dV/dL) dL/dt = (gamma - 1) (sum cp T_x mdot + Q)
    c_d dL/dt = load - F_net(p, L)          (F_net: Chou-Hannaford force, seed eq. 8.5, minus bladder)

``h = 0`` is the adiabatic limit, ``h = inf`` the isothermal one (handled exactly: the chamber is
then advanced on ``p V = m R T_amb``); ``c_d = 0`` makes the actuator quasi-static.

Integration: linearly implicit (Rosenbrock-Euler) substeps of at most ``ACTIVE_SUBSTEP_S`` while a
valve is open or moving, ``QUIET_SUBSTEP_S`` otherwise. The manifold nodes hang off their chamber
like a star, so the linear solve eliminates each manifold (and the actuator length) onto its
chamber pressure: one division per node, stable for any stiffness (a manifold's time constant
through a 3.2 mm tube is ~10 us), first-order accurate, and deterministic.

Calibration (see ``INFLATE_VALVE`` and ``plants.mckibben.McKibbenParams``): driven by the firmware's
bang-bang rule (17.8 kHz, half band 2 counts, 10 ms host sampling) the defaults meet seed Table D.2
as settling time < 0.4 s, overshoot within the paper's mean +- sd widened by 5 points and
steady-state error within -3..+1 kPa at every set point, whether the set point is rounded to the
nearest ADRESH count or floored, and for static sensor offsets of -6..+6 kPa (the ASDX's error
band); in Fig. D.7 the manual inflate plateaus about 10 kPa above the 103 kPa set point, and while
the other board vents the servo keeps the actuator at 102 kPa on average (a 98-105 kPa sawtooth
between its thresholds). The seed's second flow figure (4.7 L/min through 90 cm of 1.6 mm tube) is not
reproduced: smooth-tube friction of that line costs only ~20 kPa at that flow, so this model gives
6.1 L/min; the seed's value suggests extra losses in that set-up (fittings, flow meter) that are
not part of the regulator.

Assumptions: supply is an ideal pressure source at ambient temperature; atmosphere at
101.325 kPa; manifold and tube gas isothermal (small bores, large wall area); no tube inertance
(no acoustic/water-hammer waves: the seed suspects them at 103-138 kPa, they are not modelled);
chamber walls at ambient temperature (large thermal mass); no humidity; the time never comes from
the wall clock (the caller advances the plant with ``step``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from .mckibben import McKibben

__all__ = [
    "Gas",
    "ValveParams",
    "ChannelParams",
    "PneumaticPlant",
    "iso6358_flow",
    "tube_flow",
    "open_tube_flow_anr_l_min",
    "ACTIVE_SUBSTEP_S",
    "QUIET_SUBSTEP_S",
]

ACTIVE_SUBSTEP_S = 400e-6
"""Longest internal substep while any valve is open or moving: the 3 ms opening ramp takes at least
7 substeps, the 10.5 ms closing one 26 (each substep averages the opening over its span exactly).
Halved substeps (200 us, the value until 2026-12-15) change no Table D.2 figure of ``softloop
demo`` and move the link's valve switches by at most 2 firmware samples
(``tests/firmware_sim/test_pneumatic_link.py``); the closed-loop skin spiral costs 45 % fewer
substeps than at 200 us."""

OPEN_VALVE_QUIET_DP_PA = 50.0
"""A fully open valve whose two sides differ by less than this carries no flow worth resolving at
``ACTIVE_SUBSTEP_S``: the linearly implicit quiet step settles it (a regulator left releasing at
atmosphere, as asm-2018 boots, costs no more than a closed one)."""

QUIET_SUBSTEP_S = 5e-3
"""Longest internal substep with every valve closed (only relaxation: implicit, so any size is stable)."""

LAMINAR_RATIO = 0.999
"""Pressure ratio above which an orifice is treated as laminar (linear in dp): ISO 6358-based
models (Simscape 'Orifice ISO 6358 (G)', Modelica) use 0.995-0.999."""

RATE_EPS_PA_S = 1.0
"""``active()`` is False once every node's pressure rate is below this (Pa/s)."""

RATE_SKIP_FACTOR = 10.0
"""``active()`` evaluates a chamber's rates explicitly only once its last substep moved it slower
than this many times ``RATE_EPS_PA_S``."""


@dataclass(frozen=True)
class Gas:
    """Air properties and the reference and ambient conditions."""

    r_j_kgk: float = 287.05
    """Specific gas constant of dry air (ISO 2533)."""
    gamma: float = 1.4
    """Ratio of specific heats of air."""
    mu_pa_s: float = 1.81e-5
    """Dynamic viscosity of air at 20 degC."""
    p_atm_pa: float = 101_325.0
    """Atmospheric pressure (standard atmosphere)."""
    t_amb_k: float = 293.15
    """Ambient (wall, supply) temperature: 20 degC, the seed's room-temperature tests (sect. D.5.2)."""
    rho_anr_kg_m3: float = 1.185
    """Density at ANR reference conditions (ISO 8778: 20 degC, 100 kPa, 65 % RH): ISO 6358 rho0."""
    t_anr_k: float = 293.15
    """ANR reference temperature T0 (ISO 8778)."""

    @property
    def cp(self) -> float:
        return self.gamma * self.r_j_kgk / (self.gamma - 1.0)

    @property
    def cv(self) -> float:
        return self.r_j_kgk / (self.gamma - 1.0)


@dataclass(frozen=True)
class ValveParams:
    """A 2-way solenoid valve (Parker X-Valve 912-000001-003, seed sect. D.4) as an ISO 6358 orifice."""

    sonic_conductance_m3_s_pa: float
    """Fully open sonic conductance C (ANR m^3 / (s Pa))."""
    critical_ratio: float
    """Critical pressure ratio b."""
    open_time_s: float
    """Time for the effective conductance to ramp 0 -> C after the coil is energised."""
    close_time_s: float
    """Time for the effective conductance to ramp C -> 0 after the coil is released."""

    def __post_init__(self) -> None:
        if self.sonic_conductance_m3_s_pa < 0 or not (0.0 <= self.critical_ratio < LAMINAR_RATIO):
            raise ValueError("valve needs C >= 0 and 0 <= b < 0.999")
        if self.open_time_s < 0 or self.close_time_s < 0:
            raise ValueError("valve switching times must be >= 0")


# Parker X-Valve 912-000001-003 on the regulator (seed sect. D.4), calibrated against the seed:
# - inflate C: the assembly passes 6.40 L/min (ANR) from 138 kPa through 30 cm of 3.2 mm tube to
#   atmosphere (seed sect. D.5.2); `open_tube_flow_anr_l_min` reproduces it.
# - release C: 9 % above the inflate C, so that in Fig. D.7 a manual regulator inflating into the
#   servo's actuator plateaus about 10 kPa above the 103 kPa set point (the seed: "the airflow into the
#   actuator from the manual regulator was higher than the airflow out from the servo-controlled
#   regulator").
# - b = 0.30: not published; a typical value for a small poppet valve (ISO 6358 tests of miniature
#   solenoid valves give 0.2-0.45). It sets how the flow falls near the supply pressure, and with it
#   the 0.17 s settling at 172 kPa (Table D.2).
# - switching times: no datasheet value was at hand. Opening 3 ms; closing 10.5 ms, the slower edge
#   as usual for a coil whose current decays through a flyback clamp. The closing time is what makes
#   a fill overshoot (the conductance ramps down while the flow continues): 10.5 ms gives the
#   Table D.2 overshoots at 34-69 kPa and none at 172 kPa; from about 12 ms on, the 4 kPa band of
#   the bang-bang servo turns into a limit cycle at low set points, which the seed did not see.
INFLATE_VALVE = ValveParams(
    sonic_conductance_m3_s_pa=4.53e-10,
    critical_ratio=0.30,
    open_time_s=3.0e-3,
    close_time_s=10.5e-3,
)
RELEASE_VALVE = ValveParams(
    sonic_conductance_m3_s_pa=4.95e-10,
    critical_ratio=0.30,
    open_time_s=3.0e-3,
    close_time_s=10.5e-3,
)


@dataclass(frozen=True)
class ChannelParams:
    """One regulator board's pneumatics: supply, valves, manifold and the tube to its chamber."""

    supply_gauge_pa: float = 190e3
    """In-line supply pressure: approximately 190 kPa (seed sect. D.5 and Fig. D.7)."""
    inflate: ValveParams = INFLATE_VALVE
    """Supply -> manifold valve (RC5 / SOL 2, seed Fig. D.2 and ../shared/specs/pic-regulator.md)."""
    release: ValveParams = RELEASE_VALVE
    """Manifold -> atmosphere valve (RC4 / SOL 1)."""
    manifold_volume_m3: float = 0.2e-6
    """Gas volume between the two valve seats and the tube barb, including the sensor port
    (0.2 mL: an estimate for two X-Valve bodies and the board's short internal tubing, seed
    Fig. D.2; the regulator package is 22 x 50 x 20 mm, sect. D.4)."""
    tube_length_m: float = 0.30
    """Tube to the chamber: 30 cm (seed sect. D.5.2)."""
    tube_bore_m: float = 3.2e-3
    """Tube inner diameter: 3.2 mm (1/8") (seed sect. D.5.2)."""

    def __post_init__(self) -> None:
        if self.manifold_volume_m3 <= 0 or self.tube_length_m <= 0 or self.tube_bore_m <= 0:
            raise ValueError("manifold volume, tube length and bore must be positive")

    @property
    def tube_volume_m3(self) -> float:
        return math.pi * self.tube_bore_m**2 / 4.0 * self.tube_length_m


# ------------------------------------------------------------------------------------ flow laws
def iso6358_flow(
    c_m3_s_pa: float, b: float, p1_pa: float, p2_pa: float, t1_k: float, t2_k: float | None = None, gas: Gas = Gas()
) -> float:
    """ISO 6358 mass flow (kg/s) from port 1 to port 2 (negative when it runs backwards).

    Absolute pressures; ``t1_k``/``t2_k`` are the temperatures of the gas at each port (the
    upstream one enters the formula).
    """
    if t2_k is None:
        t2_k = t1_k
    if p1_pa >= p2_pa:
        q, _, _ = _orifice(c_m3_s_pa * gas.rho_anr_kg_m3 * math.sqrt(gas.t_anr_k / t1_k), b, p1_pa, p2_pa)
        return q
    q, _, _ = _orifice(c_m3_s_pa * gas.rho_anr_kg_m3 * math.sqrt(gas.t_anr_k / t2_k), b, p2_pa, p1_pa)
    return -q


def _orifice(k: float, b: float, pu: float, pd: float) -> tuple[float, float, float]:
    """Forward ISO 6358 flow for pu >= pd > 0: (mdot, d mdot/d pu, d mdot/d pd)."""
    r = pd / pu
    if r <= b:
        return k * pu, k, 0.0
    omb = 1.0 - b
    if r <= LAMINAR_RATIO:
        z = (r - b) / omb
        phi = math.sqrt(1.0 - z * z)
        dphi = -z / (omb * phi)
        return k * pu * phi, k * (phi - r * dphi), k * dphi
    z = (LAMINAR_RATIO - b) / omb
    kl = k * math.sqrt(1.0 - z * z) / (1.0 - LAMINAR_RATIO)
    return kl * (pu - pd), kl, -kl


def tube_flow(length_m: float, bore_m: float, p1_pa: float, p2_pa: float, gas: Gas = Gas()) -> float:
    """Quasi-steady isothermal mass flow (kg/s) through a smooth tube from end 1 to end 2."""
    q, _ = _tube(_tube_consts(length_m, bore_m, gas), p1_pa, p2_pa)
    return q


def _tube_consts(length_m: float, bore_m: float, gas: Gas) -> tuple[float, float]:
    """(kl, kt) with mdot_laminar = kl (p1 + p2) dp and mdot_Blasius = kt ((p1 + p2) dp)^(4/7)."""
    area = math.pi * bore_m**2 / 4.0
    rt2 = 2.0 * gas.r_j_kgk * gas.t_amb_k
    # laminar: mdot = A rho d^2 dp / (32 mu l)           -> kl * rho * dp
    kl = area * bore_m**2 / (32.0 * gas.mu_pa_s * length_m)
    # Blasius: dp = 0.1582 mu^0.25 l G^1.75 / (d^1.25 rho) -> mdot = kt * (rho dp)^(4/7)
    kt = area * (bore_m**1.25 / (0.1582 * gas.mu_pa_s**0.25 * length_m)) ** (4.0 / 7.0)
    return kl / rt2, kt / rt2 ** (4.0 / 7.0)


def _tube(consts: tuple[float, float], p1: float, p2: float) -> tuple[float, float]:
    """(mdot 1->2, d mdot / d p1); d mdot / d p2 = -that (density derivative neglected)."""
    kl, kt = consts
    dp = p1 - p2
    s = p1 + p2  # rho = s / (2 R T); kl, kt carry the 1/(2RT)
    ql = kl * s * dp
    if dp == 0.0:
        return 0.0, kl * s
    adp = dp if dp > 0.0 else -dp
    qt = kt * math.pow(s * adp, 0.5714285714285714)
    if dp > 0.0:
        if qt < ql:
            return qt, 0.5714285714285714 * qt / adp
        return ql, kl * s
    if qt < -ql:
        return -qt, 0.5714285714285714 * qt / adp
    return ql, kl * s


def open_tube_flow_anr_l_min(channel: ChannelParams, supply_gauge_pa: float | None = None, gas: Gas = Gas()) -> float:
    """Steady flow (L/min ANR) through the open inflate valve and the tube to atmosphere.

    This is the seed's flow measurement (sect. D.5.2: 6.4 L/min at 138 kPa with 30 cm of 3.2 mm tube;
    4.7 L/min with 90 cm of 1.6 mm). Solved by bisection on the manifold pressure.
    """
    ps = gas.p_atm_pa + (channel.supply_gauge_pa if supply_gauge_pa is None else supply_gauge_pa)
    k = channel.inflate.sonic_conductance_m3_s_pa * gas.rho_anr_kg_m3 * math.sqrt(gas.t_anr_k / gas.t_amb_k)
    tc = _tube_consts(channel.tube_length_m, channel.tube_bore_m, gas)
    lo, hi = gas.p_atm_pa, ps
    for _ in range(200):
        pm = 0.5 * (lo + hi)
        qv = _orifice(k, channel.inflate.critical_ratio, ps, pm)[0]
        qt = _tube(tc, pm, gas.p_atm_pa)[0]
        if qv > qt:
            lo = pm
        else:
            hi = pm
    q = _tube(tc, 0.5 * (lo + hi), gas.p_atm_pa)[0]
    return q / gas.rho_anr_kg_m3 * 60e3


# ------------------------------------------------------------------------------------- the plant
class _Channel:
    """One channel's constants and state for the integrator. A class, not tuples and lists of
    floats: compiled, its fields are plain doubles, where list and tuple items are boxed floats
    to unbox (and box again) at every substep."""

    __slots__ = ("k_in", "b_in", "ib_in", "phil_in", "k_out", "b_out", "ib_out", "phil_out",
                 "r_in", "f_in", "r_out", "f_out", "cm", "tkl", "tkt",
                 "ps", "pm", "s_in", "s_out", "on_in", "on_out", "supplied", "vented")

    def __init__(self, ch: ChannelParams, kscale: float, gas: Gas):
        self.k_in: float = ch.inflate.sonic_conductance_m3_s_pa * kscale  # sonic conductance, mass
        self.b_in: float = ch.inflate.critical_ratio
        self.ib_in: float = 1.0 / (1.0 - ch.inflate.critical_ratio)
        self.phil_in: float = _laminar_factor(ch.inflate.critical_ratio)
        self.k_out: float = ch.release.sonic_conductance_m3_s_pa * kscale
        self.b_out: float = ch.release.critical_ratio
        self.ib_out: float = 1.0 / (1.0 - ch.release.critical_ratio)
        self.phil_out: float = _laminar_factor(ch.release.critical_ratio)
        self.r_in: float = _ramp_rate(ch.inflate.open_time_s)     # opening rate (1/s)
        self.f_in: float = _ramp_rate(ch.inflate.close_time_s)    # closing rate
        self.r_out: float = _ramp_rate(ch.release.open_time_s)
        self.f_out: float = _ramp_rate(ch.release.close_time_s)
        # manifold capacity (kg/Pa): the manifold and half the tube, isothermal
        self.cm: float = (ch.manifold_volume_m3 + 0.5 * ch.tube_volume_m3) / (gas.r_j_kgk * gas.t_amb_k)
        tkl, tkt = _tube_consts(ch.tube_length_m, ch.tube_bore_m, gas)
        self.tkl: float = tkl
        self.tkt: float = tkt
        self.ps: float = gas.p_atm_pa + ch.supply_gauge_pa        # supply, absolute (Pa)
        self.pm: float = gas.p_atm_pa                             # manifold, absolute (Pa)
        self.s_in: float = 0.0                                    # valve openings 0..1
        self.s_out: float = 0.0
        self.on_in: bool = False                                  # coil states
        self.on_out: bool = False
        self.supplied: float = 0.0    # cumulative mass through the inflate valve (kg)
        self.vented: float = 0.0      # cumulative mass through the release valve (kg)


class PneumaticPlant:
    """Regulator channels, tubes and chambers, advanced in virtual time by ``step``."""

    def __init__(
        self,
        channels: Sequence[ChannelParams],
        chambers: Sequence[McKibben],
        connections: Sequence[int],
        gas: Gas = Gas(),
    ):
        if len(connections) != len(channels):
            raise ValueError("connections must give one chamber index per channel")
        for k in connections:
            if not (0 <= int(k) < len(chambers)):
                raise ValueError(f"connection to chamber {k} out of range")
        if len(set(map(id, chambers))) != len(chambers):
            raise ValueError("the same McKibben object appears twice among the chambers")
        self.channels = tuple(channels)
        self.chambers = tuple(chambers)
        self.connections = tuple(int(k) for k in connections)
        self.gas = gas
        g = gas
        self._R = g.r_j_kgk
        self._T = g.t_amb_k
        self._g = g.gamma
        self._patm = g.p_atm_pa
        self._kscale = g.rho_anr_kg_m3 * math.sqrt(g.t_anr_k / g.t_amb_k)
        self.time_s = 0.0

        n = len(self.channels)
        self._ch = [_Channel(ch, self._kscale, g) for ch in self.channels]

        nc = len(self.chambers)
        self._feeds = [tuple(i for i in range(n) if self.connections[i] == k) for k in range(nc)]
        # chamber constants: (A, c, L0, k_b, c_d, dead + half tubes, thread length, turns, wall htc)
        self._mk = []
        for k, c in enumerate(self.chambers):
            prm = c.params
            vt = sum((0.5 * self.channels[i].tube_volume_m3 for i in self._feeds[k]), 0.0)
            self._mk.append(
                (c.area_m2, c.cos2, prm.rest_length_m, prm.bladder_stiffness_n_m, prm.damping_n_s_m,
                 prm.dead_volume_m3 + vt, prm.thread_length_m, prm.thread_turns, prm.wall_htc_w_m2k)
            )
        self._vt = [self._mk[k][5] - c.params.dead_volume_m3 for k, c in enumerate(self.chambers)]
        self._pc = [g.p_atm_pa] * nc
        self._len = [c.length_m for c in self.chambers]
        self._rev = [-1] * nc
        self._load = [0.0] * nc
        self._imp = [False] * nc
        self._mc = [0.0] * nc
        self._ha = [0.0] * nc
        self._ha_len = [-1.0] * nc  # length at which the wall conductance was last computed
        self._kleak = [c.params.leak_sonic_conductance_m3_s_pa * self._kscale for c in self.chambers]
        self._bleak = [c.params.leak_critical_ratio for c in self.chambers]
        self._leaked = [0.0] * nc  # cumulative mass through each leak orifice (kg)
        for k, c in enumerate(self.chambers):
            self._read_shape(k)
            self._mc[k] = self._patm * self._volume(k) / (self._R * self._T)
            c._set_state(0.0, self._len[k])
        self._update_heat_conductances()
        self._rate = [0.0] * nc  # largest |dp/dt| (Pa/s) of each chamber's last substep
        self._quiet = False  # True after active() found equilibrium and snapped the state
        self._frozen = [False] * nc  # chambers snapped at equilibrium, skipped by the integrator
        self._moving = False  # some valve open or ramping

    # ---------------------------------------------------------------------------- inputs
    def command(self, channel: int, inflate_on: bool, release_on: bool) -> None:
        """Set the two valve coils of a channel; the openings follow with the switching times."""
        inflate_on = bool(inflate_on)
        release_on = bool(release_on)
        c = self._ch[channel]
        if inflate_on != c.on_in or release_on != c.on_out:
            c.on_in = inflate_on
            c.on_out = release_on
            self._quiet = False
            self._frozen[self.connections[channel]] = False
            self._moving = True

    def set_supply_pa(self, channel: int, gauge_pa: float) -> None:
        """Change a channel's supply gauge pressure."""
        self._ch[channel].ps = self._patm + float(gauge_pa)
        self._quiet = False
        self._frozen[self.connections[channel]] = False

    # ---------------------------------------------------------------------------- outputs
    def port_pressure_pa(self, channel: int) -> float:
        """Gauge pressure at the regulator's sensor (the manifold)."""
        return self._ch[channel].pm - self._patm

    def chamber_pressure_pa(self, chamber: int) -> float:
        """Gauge pressure in a chamber."""
        return self._pc[chamber] - self._patm

    def chamber_temperature_k(self, chamber: int) -> float:
        return self._pc[chamber] * self._volume(chamber) / (self._mc[chamber] * self._R)

    def chamber_mass_kg(self, chamber: int) -> float:
        return self._mc[chamber]

    def chamber_volume_m3(self, chamber: int) -> float:
        """Gas volume of the chamber node (McKibben plus half of each tube feeding it)."""
        return self._volume(chamber)

    def manifold_mass_kg(self, channel: int) -> float:
        c = self._ch[channel]
        return c.cm * c.pm

    def total_mass_kg(self) -> float:
        """All gas in the network (chambers, manifolds and tubes)."""
        # float sums start at 0.0: compiled (softloop_native.py), sum() keeps its start's type
        return sum(self._mc, 0.0) + sum((c.cm * c.pm for c in self._ch), 0.0)

    def valve_opening(self, channel: int) -> tuple[float, float]:
        """Openings (0..1) of the (inflate, release) valves."""
        c = self._ch[channel]
        return c.s_in, c.s_out

    def valve_flow_kg_s(self, channel: int) -> tuple[float, float]:
        """Present mass flows (kg/s) through the (inflate, release) valves, positive supply -> port and
        port -> atmosphere."""
        cc = self._ch[channel]
        pm = cc.pm
        ps = cc.ps
        patm = self._patm
        kin = cc.k_in * cc.s_in
        kout = cc.k_out * cc.s_out
        qin = 0.0
        if kin > 0.0:
            b = cc.b_in
            qin = _orifice(kin, b, ps, pm)[0] if ps >= pm else -_orifice(kin, b, pm, ps)[0]
        qout = 0.0
        if kout > 0.0:
            b = cc.b_out
            qout = _orifice(kout, b, pm, patm)[0] if pm >= patm else -_orifice(kout, b, patm, pm)[0]
        return qin, qout

    def tube_flow_kg_s(self, channel: int) -> float:
        """Present mass flow (kg/s) from the manifold into the chamber."""
        c = self._ch[channel]
        return _tube((c.tkl, c.tkt), c.pm, self._pc[self.connections[channel]])[0]

    def supplied_mass_kg(self, channel: int) -> float:
        """Cumulative mass that came in through a channel's inflate valve."""
        return self._ch[channel].supplied

    def vented_mass_kg(self, channel: int) -> float:
        """Cumulative mass that left through a channel's release valve."""
        return self._ch[channel].vented

    def leaked_mass_kg(self, chamber: int) -> float:
        """Cumulative mass that left a chamber through its leak orifice."""
        return self._leaked[chamber]

    def max_quiet_step_s(self) -> float:
        """A step the caller may take while every valve is closed (only slow relaxation)."""
        return QUIET_SUBSTEP_S

    def settled(self, chamber: int) -> bool:
        """True while chamber `chamber` sits snapped at equilibrium (as of the last `active()`):
        the integrator skips it until a command, supply or shape change reaches it."""
        return self._frozen[chamber]

    def flowing(self) -> bool:
        """True while a valve ramps or an open valve carries flow (the last step's view): the
        caller should then look at least every millisecond."""
        return self._moving

    # ---------------------------------------------------------------------------- chamber shape
    def _volume(self, k: int) -> float:
        a, c, l0, _, _, dead, _, _, _ = self._mk[k]
        x = self._len[k] / l0
        return a * l0 * x * (1.0 - c * x * x) + dead

    def _read_shape(self, k: int) -> None:
        ch = self.chambers[k]
        self._rev[k] = ch.revision
        self._load[k] = ch.load_n
        imp = ch.imposed_length_m
        self._imp[k] = imp is not None
        if imp is not None:
            self._len[k] = imp

    def _absorb_shape_changes(self) -> None:
        """Load or imposed length changed. An imposed length jumps the volume: adiabatic (or
        isothermal) compression of the chamber gas, mass kept."""
        for k, ch in enumerate(self.chambers):
            if ch.revision == self._rev[k]:
                continue
            v_old = self._volume(k)
            self._read_shape(k)
            v_new = self._volume(k)
            if v_new != v_old:
                iso = self._ha[k] == math.inf
                self._pc[k] = self._pc[k] * math.pow(v_old / v_new, 1.0 if iso else self._g)  # (see _advance)
            ch._set_state(self._pc[k] - self._patm, self._len[k])
            self._frozen[k] = False
        self._quiet = False

    # ---------------------------------------------------------------------------- activity
    def active(self) -> bool:
        """False when nothing will change until an input changes: no valve ramping, every pressure
        rate below ``RATE_EPS_PA_S`` (flows, leak and heat exchange ~0, actuator at rest).

        On the transition to False the state is snapped to its equilibrium (manifolds equal to their
        chamber, chamber gas at ambient temperature, actuator at its static length; with every valve
        shut, mass is conserved), so nothing drifts while the caller stops stepping.
        """
        if self._revisions_changed():
            self._quiet = False
            return True
        if self._quiet:
            return False
        # chambers settle one by one: a settled chamber is snapped and skipped by the integrator
        # until one of its inputs changes, so quiet chambers cost nothing while others move
        frozen = self._frozen
        # (the last substep's implicit rate estimates the rate at the present state: when that is
        # well above the threshold, the explicit evaluation is not needed to say the chamber moves)
        rate = self._rate
        for k, feeds in enumerate(self._feeds):
            if (frozen[k] or self._ramping(feeds) or rate[k] > RATE_SKIP_FACTOR * RATE_EPS_PA_S
                    or self._chamber_rate(k) > RATE_EPS_PA_S):
                continue
            self._snap(k)
            frozen[k] = True
        if not all(frozen):
            return True
        self._quiet = True
        return False

    def _revisions_changed(self) -> bool:
        for k, c in enumerate(self.chambers):
            if c.revision != self._rev[k]:
                return True
        return False

    def _ramping(self, channels: tuple[int, ...]) -> bool:
        for i in channels:
            c = self._ch[i]
            if c.s_in != (1.0 if c.on_in else 0.0):
                return True
            if c.s_out != (1.0 if c.on_out else 0.0):
                return True
        return False

    def _valve_open(self, i: int) -> bool:
        c = self._ch[i]
        return c.s_in > 0.0 or c.s_out > 0.0

    def _chamber_rate(self, k: int) -> float:
        """Largest |dp/dt| (Pa/s) in chamber k and its manifolds, evaluated explicitly from the
        present state (for ``active``)."""
        worst = 0.0
        g = self._g
        R, T, patm = self._R, self._T, self._patm
        feeds = self._feeds[k]
        p = self._pc[k]
        v = self._volume(k)
        m = self._mc[k]
        t = p * v / (m * R)
        phi = 0.0
        for i in feeds:
            qin, qout = self.valve_flow_kg_s(i)
            c = self._ch[i]
            qt = _tube((c.tkl, c.tkt), c.pm, p)[0]
            worst = max(worst, abs(qin - qout - qt) / c.cm)
            phi += g * R * (T if qt > 0 else t) * qt
        kl = self._kleak[k]
        if kl > 0.0 and p != patm:
            if p > patm:
                ql = _orifice(kl * math.sqrt(T / t), self._bleak[k], p, patm)[0]
                phi -= g * R * t * ql
            else:
                ql = _orifice(kl, self._bleak[k], patm, p)[0]
                phi += g * R * T * ql
        ha = self._ha[k]
        if ha == math.inf:
            if abs(t - T) > 1e-9 * T:
                return math.inf
        else:
            phi += (g - 1.0) * ha * (T - t)
        # actuator motion (1e6: 1 um/s counts like 1 Pa/s)
        vl, e, fp, fl = self._mech(k, p)
        cd = self._mk[k][4]
        if self._imp[k]:
            worst = max(worst, abs(phi) / v)
        elif self._len[k] >= self._mk[k][2] and e >= 0.0:
            worst = max(worst, abs(phi) / v)
        elif cd > 0.0:
            ldot = e / cd
            worst = max(worst, abs(phi - g * p * vl * ldot) / v, abs(ldot) * 1e6)
        else:
            worst = max(worst, abs(phi) / (v - g * p * vl * fp / fl), abs(e) / fl * 1e6)
        return worst

    def _mech(self, k: int, p: float) -> tuple[float, float, float, float]:
        """(dV/dL, load - F_net, dF/dp, dF/dL) of chamber k at absolute pressure p."""
        a, c, l0, kb, _, _, _, _, _ = self._mk[k]
        length = self._len[k]
        x = length / l0
        vl = a * (1.0 - 3.0 * c * x * x)
        pg = p - self._patm
        if pg > 0.0:
            fp = a * (3.0 * c * x * x - 1.0)
            f = pg * fp - kb * (l0 - length)
            fl = pg * a * 6.0 * c * x / l0 + kb
        else:
            fp = 0.0
            f = -kb * (l0 - length)
            fl = kb
        return vl, self._load[k] - f, fp, fl

    def _snap(self, k: int) -> None:
        """Put chamber k and its manifolds at equilibrium: manifolds at the chamber pressure,
        gas at ambient temperature, a free actuator at its static length. A chamber whose valves
        are all shut keeps its total mass (Newton on the isothermal mass balance)."""
        R, T, patm = self._R, self._T, self._patm
        feeds = self._feeds[k]
        ch = self.chambers[k]
        p = self._pc[k]
        if not any(self._valve_open(i) for i in feeds):
            mass = self._mc[k] + sum((self._ch[i].cm * self._ch[i].pm for i in feeds), 0.0)
            cm = sum((self._ch[i].cm for i in feeds), 0.0)
            vt = self._vt[k]
            for _ in range(60):  # Newton on p (V(p) + vt) / (R T) + cm p = mass
                v, s = ch.volume_and_slope(p - patm)
                v += vt
                f = p * v / (R * T) + cm * p - mass
                dp = f / ((v + p * s) / (R * T) + cm)
                p -= dp
                if abs(dp) < 1e-9:
                    break
        if not self._imp[k]:
            self._len[k] = ch.equilibrium_length_m(p - patm)
        self._pc[k] = p
        self._mc[k] = p * self._volume(k) / (R * T)
        for i in feeds:
            self._ch[i].pm = p
        ch._set_state(p - patm, self._len[k])
        self._update_heat_conductances()

    def _update_heat_conductances(self) -> None:
        """h * (pi D L) of every chamber at its present length (the integrator refreshes it whenever
        the length has moved by more than 0.1 mm, a 0.2 % change of the area)."""
        for k in range(len(self.chambers)):
            _, _, _, _, _, _, b, turns, hwall = self._mk[k]
            length = self._len[k]
            if hwall == math.inf:
                self._ha[k] = math.inf
            else:
                d = b * math.sqrt(max(0.0, 1.0 - (length / b) ** 2)) / (math.pi * turns)
                self._ha[k] = hwall * math.pi * d * length
            self._ha_len[k] = length

    # ---------------------------------------------------------------------------- integration
    def step(self, dt_s: float) -> None:
        """Advance the whole network by ``dt_s`` seconds (any size; substepped internally)."""
        if dt_s <= 0.0:
            if dt_s < 0.0:
                raise ValueError("dt must be >= 0")
            return
        chambers = self.chambers
        rev = self._rev
        changed = False
        for k in range(len(chambers)):
            if chambers[k].revision != rev[k]:
                self._absorb_shape_changes()
                changed = True
                break
        if self._quiet and not changed:
            self.time_s += dt_s     # snapped to equilibrium by active(): nothing moves until an input
            return
        hmax = ACTIVE_SUBSTEP_S if self._moving else QUIET_SUBSTEP_S
        if dt_s <= hmax:
            self._advance(1, dt_s)
        else:
            n = int(math.ceil(dt_s / hmax - 1e-9))
            self._advance(n, dt_s / n)
        self.time_s += dt_s
        patm = self._patm
        pc = self._pc
        ln = self._len
        for k in range(len(chambers)):
            c = chambers[k]
            c._pressure_pa = pc[k] - patm
            c._length_m = ln[k]

    def _advance(self, n: int, h: float) -> None:
        """``n`` linearly implicit substeps of ``h`` seconds (see the module docstring)."""
        # (list items are updated as x[i] = x[i] + y: compiled, x[i] += y is a generic object add)
        R = self._R
        T = self._T
        g = self._g
        gR = g * R
        gm1 = g - 1.0
        rt = R * T
        patm = self._patm
        ch_l = self._ch
        leaked = self._leaked
        pc_l = self._pc
        mc_l = self._mc
        len_l = self._len
        ha_l = self._ha
        ha_len = self._ha_len
        feeds_l = self._feeds
        mk_l = self._mk
        imp_l = self._imp
        load_l = self._load
        kleak_l = self._kleak
        bleak_l = self._bleak
        inf = math.inf
        frozen = self._frozen
        rate_l = self._rate
        moving = False
        # a chamber and its manifolds are independent of the other chambers: each runs its n
        # substeps in turn, on locals
        for k in range(len(feeds_l)):
            if frozen[k]:
                continue
            feeds = feeds_l[k]
            single = len(feeds) == 1
            a_k, c_k, l0, kb, cd, vdead, bthr, turns, hwall = mk_l[k]
            imposed = imp_l[k]
            load = load_l[k]
            kl_leak = kleak_l[k]
            b_leak = bleak_l[k]
            p = pc_l[k]
            m = mc_l[k]
            length = len_l[k]
            ha = ha_l[k]
            ha_at = ha_len[k]
            for _ in range(n):
                mv = False
                rk = 0.0
                x = length / l0
                x2 = x * x
                v = a_k * l0 * x * (1.0 - c_k * x2) + vdead
                tk = p * v / (m * R)
                # ---- actuator: dL = lam0 - lam1 dp  (linearly implicit c_d dL/dt = load - F_net)
                if imposed:
                    vl = lam0 = lam1 = 0.0
                else:
                    vl = a_k * (1.0 - 3.0 * c_k * x2)
                    pg = p - patm
                    if pg > 0.0:
                        fp = a_k * (3.0 * c_k * x2 - 1.0)
                        e = load - pg * fp + kb * (l0 - length)
                        fl = pg * a_k * 6.0 * c_k * x / l0 + kb
                    else:
                        fp = 0.0
                        e = load + kb * (l0 - length)
                        fl = kb
                    if length >= l0 and e >= 0.0:
                        lam0 = l0 - length
                        lam1 = 0.0
                    else:
                        den = cd + h * fl
                        lam0 = h * e / den
                        lam1 = h * fp / den
                phi = 0.0  # explicit (gamma - 1) (enthalpy + heat) rate
                jc = 0.0  # its derivative with respect to the chamber pressure
                sja = 0.0
                sjb = 0.0
                qsum = 0.0  # explicit net mass flow into the chamber
                if not single:
                    # (feed, alpha, beta, qt, gp, qin, ain, qout, aout) of each manifold
                    lin: list[tuple[_Channel, float, float, float, float, float, float, float, float]] = []
                for i in feeds:
                    c = ch_l[i]
                    pmi = c.pm
                    kin, b_in, ib_in, phil_in = c.k_in, c.b_in, c.ib_in, c.phil_in
                    kout, b_out, ib_out, phil_out = c.k_out, c.b_out, c.ib_out, c.phil_out
                    r_in, f_in, r_out, f_out, cm, tkl, tkt = c.r_in, c.f_in, c.r_out, c.f_out, c.cm, c.tkl, c.tkt
                    f = 0.0  # net mass flow into the manifold
                    a = 0.0  # its derivative with respect to the manifold pressure
                    qin = qout = 0.0
                    # ---- inflate valve: opening averaged over the substep (linear ramp)
                    s0 = c.s_in
                    if c.on_in:
                        # an open valve across which the pressures have equalised is quiet
                        if s0 < 1.0 or abs(c.ps - pmi) > OPEN_VALVE_QUIET_DP_PA:
                            mv = True
                    elif s0 > 0.0:
                        mv = True
                    c.s_in, sa = _valve_ramp(c.on_in, s0, h, r_in, f_in)
                    if sa > 0.0:
                        kk = kin * sa
                        pu = c.ps
                        if pu >= pmi:  # forward: supply -> manifold
                            r = pmi / pu
                            if r <= b_in:
                                q = kk * pu
                            elif r <= LAMINAR_RATIO:
                                z = (r - b_in) * ib_in
                                ph = math.sqrt(1.0 - z * z)
                                q = kk * pu * ph
                                a -= kk * z * ib_in / ph
                            else:
                                kl = kk * phil_in
                                q = kl * (pu - pmi)
                                a -= kl
                        else:
                            q, dqu, _ = _orifice(kk, b_in, pmi, pu)
                            q = -q
                            a -= dqu
                        f += q
                        qin = q
                    ain = a
                    # ---- release valve
                    s0 = c.s_out
                    if c.on_out:
                        if s0 < 1.0 or abs(pmi - patm) > OPEN_VALVE_QUIET_DP_PA:
                            mv = True
                    elif s0 > 0.0:
                        mv = True
                    c.s_out, sa = _valve_ramp(c.on_out, s0, h, r_out, f_out)
                    if sa > 0.0:
                        kk = kout * sa
                        if pmi >= patm:  # forward: manifold -> atmosphere
                            r = patm / pmi
                            if r <= b_out:
                                q = kk * pmi
                                a -= kk
                            elif r <= LAMINAR_RATIO:
                                z = (r - b_out) * ib_out
                                ph = math.sqrt(1.0 - z * z)
                                dph = -z * ib_out / ph
                                q = kk * pmi * ph
                                a -= kk * (ph - r * dph)
                            else:
                                kl = kk * phil_out
                                q = kl * (pmi - patm)
                                a -= kl
                        else:
                            q, _, dqd = _orifice(kk, b_out, patm, pmi)
                            q = -q
                            a += dqd
                        f -= q
                        qout = q
                    aout = a - ain
                    # ---- tube (quasi-steady, laminar / Blasius); d qt / d pm = gp = -d qt / d p
                    dp = pmi - p
                    sp = pmi + p
                    if dp > 0.0:
                        qt = tkl * sp * dp
                        qb = tkt * math.pow(sp * dp, 0.5714285714285714)
                        if qb < qt:
                            qt = qb
                            gp = 0.5714285714285714 * qb / dp
                        else:
                            gp = tkl * sp
                    elif dp < 0.0:
                        qt = tkl * sp * dp
                        qb = tkt * math.pow(-sp * dp, 0.5714285714285714)
                        if qb < -qt:
                            qt = -qb
                            gp = -0.5714285714285714 * qb / dp
                        else:
                            gp = tkl * sp
                    else:
                        qt = 0.0
                        gp = tkl * sp
                    # ---- eliminate the manifold: dpm = alpha + beta * dpc
                    d = cm / h - a + gp
                    alpha = (f - qt) / d
                    beta = gp / d
                    w = gR * (T if qt > 0.0 else tk)
                    wg = w * gp
                    phi += w * qt
                    jc -= wg
                    sja += wg * alpha
                    sjb += wg * beta
                    qsum += qt
                    if not single:
                        lin.append((c, alpha, beta, qt, gp, qin, ain, qout, aout))
                # ---- leak orifice to atmosphere
                ql = 0.0
                dql = 0.0
                kl = kl_leak
                if kl > 0.0 and p != patm:
                    if p > patm:
                        ql, dql, _ = _orifice(kl * math.sqrt(T / tk), b_leak, p, patm)
                        w = gR * tk
                    else:
                        ql, _, dqd = _orifice(kl, b_leak, patm, p)
                        ql = -ql
                        dql = -dqd
                        w = gR * T
                    phi -= w * ql
                    jc -= w * dql
                    qsum -= ql
                # ---- wall heat and the chamber solve
                if ha_at != length and hwall != inf:
                    if abs(ha_at - length) > 1e-4:
                        dw = bthr * math.sqrt(1.0 - (length / bthr) ** 2) / (math.pi * turns)
                        ha = hwall * math.pi * dw * length
                        ha_at = length
                pvl = p * vl
                if ha == inf:
                    # isothermal: d(pV) / (R T) = residual + h * (linearised net inflow)
                    num = m - (p * v + pvl * lam0) / rt + h * qsum
                    den = (v - pvl * lam1) / rt + h * dql
                    if single:
                        num += h * gp * alpha
                        den += h * gp * (1.0 - beta)
                    else:
                        for _i, al, be, _q, gg, _a, _b, _c, _d in lin:
                            num += h * gg * al
                            den += h * gg * (1.0 - be)
                    dpc = num / den
                else:
                    if ha > 0.0:
                        mer = (m + h * qsum) * R
                        phi += gm1 * ha * (T - (p * v + pvl * lam0) / mer)
                        jc -= gm1 * ha * (v - pvl * lam1) / mer
                    dpc = (h * (phi + sja) - g * pvl * lam0) / (v - g * pvl * lam1 - h * (jc + sjb))
                # ---- update
                dm = -(ql + dql * dpc)
                leaked[k] = leaked[k] + h * (ql + dql * dpc)
                if single:
                    dpm = alpha + beta * dpc
                    c.pm += dpm
                    dm += qt + gp * (dpm - dpc)
                    c.supplied += h * (qin + ain * dpm)
                    c.vented += h * (qout - aout * dpm)
                    if dpm < 0.0:
                        dpm = -dpm
                    if dpm > rk:
                        rk = dpm
                else:
                    for cf, al, be, q, gg, q_in, a_in, q_out, a_out in lin:
                        dpm = al + be * dpc
                        cf.pm += dpm
                        dm += q + gg * (dpm - dpc)
                        cf.supplied += h * (q_in + a_in * dpm)
                        cf.vented += h * (q_out - a_out * dpm)
                        if dpm < 0.0:
                            dpm = -dpm
                        if dpm > rk:
                            rk = dpm
                p += dpc
                m += h * dm
                length += lam0 - lam1 * dpc
                if length > l0:
                    length = l0
                if dpc < 0.0:
                    dpc = -dpc
                if dpc > rk:
                    rk = dpc
            pc_l[k] = p
            mc_l[k] = m
            len_l[k] = length
            ha_l[k] = ha
            ha_len[k] = ha_at
            if mv:
                moving = True
            rate_l[k] = rk / h
        self._moving = moving


def _valve_ramp(on: bool, s0: float, h: float, rise: float, fall: float) -> tuple[float, float]:
    """A valve's opening after a substep of ``h`` seconds from ``s0``, and its mean over the substep:
    the opening ramps linearly at ``rise`` (1/s) up to 1 while the coil is energised and at ``fall``
    down to 0 while it is not (see the module docstring)."""
    if on:
        if s0 >= 1.0:
            return 1.0, 1.0
        t_full = (1.0 - s0) / rise
        if h <= t_full:
            s1 = min(s0 + rise * h, 1.0)     # (rounding at h == t_full must not leave it past 1)
            return s1, 0.5 * (s0 + s1)
        return 1.0, (0.5 * (s0 + 1.0) * t_full + (h - t_full)) / h
    if s0 <= 0.0:
        return 0.0, 0.0
    t_zero = s0 / fall
    if h <= t_zero:
        s1 = max(s0 - fall * h, 0.0)     # (nor below 0: a valve left at -1e-18 would never be quiet)
        return s1, 0.5 * (s0 + s1)
    return 0.0, 0.5 * s0 * t_zero / h


def _laminar_factor(b: float) -> float:
    """phi(r_lam) / (1 - r_lam): the laminar-end flow is K * this * (pu - pd)."""
    z = (LAMINAR_RATIO - b) / (1.0 - b)
    return math.sqrt(1.0 - z * z) / (1.0 - LAMINAR_RATIO)


def _ramp_rate(t_s: float) -> float:
    return math.inf if t_s == 0.0 else 1.0 / t_s
