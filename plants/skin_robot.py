"""Robotic skins on a stack of soft cylindrical segments: the chapter-8 truth model assembled
(seed sects. 8.1-8.3), with a first-order approach to equilibrium in time and the rig presets.

Public API (what the rig wiring uses)::

    robot = build_robot("skin-1seg", rng=np.random.default_rng(seed), material="smoothsil935")
    robot = SkinRobot(preset_params("skin-2seg"), rng=...)           # equivalent, two steps
    robot.n_actuators, robot.n_sensors
    robot.actuator_names   # ("skin1.A1", ..., "skin1.A4", "skin2.A1", ...)  order: skin, index
    robot.sensor_names     # ("skin1.S1", ..., "skin1.S6", ...); S1-S4 ride on A1-A4, S5-S6 go round
    robot.set_pressures_pa(gauge_pa)       # one gauge pressure per actuator (the regulators' chambers)
    robot.step(dt_s)                       # advance in virtual time; free when nothing changes
    robot.actuator_lengths_m()             # feed each into its chamber's McKibben.set_length_m
    robot.sensor_lengths_m(); robot.sensor_capacitances_f()
    robot.segment_states()                 # [(kappa_e1, kappa_e2, lambda, alpha), ...] per segment
    robot.curvatures_xy_per_m()            # [(kappa_x, kappa_y), ...] = (kappa_e1, kappa_e2)
    robot.tip_position_m()                 # top of the last end cap, base frame (m)
    robot.buckling_warnings()              # eq. 8.31 exceeded, one line per segment
    robot.equilibrate()                    # jump to the static equilibrium (tests, set-up)
    robot.sensor(name)                     # the CapacitiveSensor object (for the TensileFixture)
    robot.delta_skin_m()                   # per skin: the unobserved circumferential stretch (Ruler)

Instruments (``plants.skin_instruments``): Camera, TensileFixture, Ruler.

Model
-----
Each segment's state q = (kappa_e1, kappa_e2, lambda, alpha) (``plants.segment``). For a state, the
skin's curves are deformed (eq. 8.25), measured (eq. 8.26), and each interface's actuator/sensor
length follows from the interface force balance (eqs. 8.10, 8.11, 8.27). On the chapter-7 skin the
McKibbens ride over their sensors (sect. 7.2.3): the sensors' curves lie 1.2 mm and the actuators'
axes 6.6 mm outside the segment (``CH7_SENSOR_OFFSET_M``, ``CH7_ACTUATOR_OFFSET_M``), each element on
its own curve, the pair sharing the interface's stretch (``plants.skin``). The tension T_k acts on
the top cap along the deformed curve's tangent (eq. 8.20), plus the substrate's axial spring
(eq. 8.3c) and gravity (eq. 8.21) of everything above each section; the loads are transferred down
the stack (eqs. 8.22-8.24, written in base coordinates). The compliance law (eq. 8.19) gives the
state those loads predict, q_pred(q).

How the loads make a state (two modelling choices, stated):

- A skin's own interfaces load the segment like tendons that follow its surface: the internal moment
  is the same at every section, ``sum_k (x_k - p_top) x F_k`` resolved in the top section's axes.
  (Taking the moment of the top-end force about the *base*, as eq. 8.22 reads literally, makes the
  moment arm vanish at kappa ~ 2 r / l^2 = 3.5 m^-1, so no skin could reach the 4 m^-1 of Fig. 8.13.)
- Loads from outside the segment (weights of the caps and of the segments above, the segment's own
  distributed weight) bend it by their moment averaged over its length, i.e. about the centroid of its
  arc, which gives constant curvature the exact tip rotation of a linear beam. For the own weight
  (mass m along the arc x(u), u = s / l in [0, 1]) the moment at section u is that of the arc above
  it about x(u); averaged over u it is ``m (int_0^1 x(u) (2u - 1) du) x g`` (the double integral with
  its order swapped), for any direction of gravity: ``m g l / 6`` across a straight segment, and
  ``m g kappa l^2 / 12`` along one bent to kappa. The axial force is half the own weight (its
  average over the length).

Equilibrium is q = q_pred(q). As the seed found (sect. 8.3.8), jumping to q_pred oscillates or
diverges from the neutral state (the actuator force falls steeply as the segment bends towards it);
small damped steps towards q_pred, with the interface force balance solved inside every step, settle.
Here those steps are physical time: the elastomer is a Kelvin-Voigt solid with retardation time
``tau`` (force = K (q - q_eq) + K tau dq/dt), so

    dq/dt = (q_pred(q) - q) / tau,

in closed form between evaluations of the loads (below); the approach needs no stability limit on
the step (a mode whose load stiffens it by a ratio mu relaxes at (1 - mu)/tau; the stiffest load
found, mu ~ -3, is simply a fast mode).

tau = 70 ms (``SkinRobotParams.time_constant_s``): the seed's feedforward steps settle in 0.4 +- 0.5 s
(Table 7.2), of which the regulator's fill takes ~0.18 s (Table D.2); the remaining ~0.2 s is three
time constants of the structure. It is also of the order of the 100 mm silicone cylinder's first
bending period (~0.15-0.25 s with its caps), which the lossy elastomer overdamps.

``equilibrate()`` solves q = q_pred(q) directly: Newton's method with the Jacobian below and a
backtracking line search, warm-started from the current state, falling back to the seed's small
damped steps if Newton stalls. ``step(dt)`` with dt >= 6 tau equilibrates.

Speed: an evaluation of the loads (curve quadrature, interface Newton warm-started from the previous
lengths, weights) also gives their Jacobian in the state, by forward differences over a batch of
4 S + 1 states evaluated together, and their expansion to second order in the pressures. Between
evaluations the robot follows that linearisation exactly: the Kelvin-Voigt law becomes linear with
constant coefficients, solved in the eigenvectors of its matrix (``_linearisation``), so a step is one
elementwise product and one small matrix-vector product, and a pressure change one more; the outputs
(actuator and sensor lengths) are affine in the same coordinates and are those of the current state.
The loads are evaluated again after ``evaluation_interval_s`` (500 ms), or sooner when the state has
moved by ``RELINEARISE_DQ`` (0.15 m^-1), an actuator's pressure by ``RELINEARISE_DP_PA`` (2 psi), or
an actuator's force reaches zero (where eq. 8.6 is clipped). When only the pressures forced it and
the state is still within half of ``RELINEARISE_DQ`` of the last evaluation's, that evaluation's
geometry (curves, weights, compliance: the state's part, ``_geometry``) is kept and only the
interface balance and the loads are redone (``_relinearise_pressures``, about half the cost): the
regulators' bang-bang sawtooth (~6 kPa at ~50 Hz) carries a nearly slack McKibben across its kink
every cycle, which on the host's spiral forced half of all evaluations. The same sawtooth brings the
pressures back, so the linearisations made on one geometry are kept (``LINEARISATIONS_KEPT``), and a
pressure change that lands in an earlier one's range takes it again at no cost: on the closed-loop
skin-2seg spiral (60 s) 123 of 328 such changes, leaving 205 pressure-only evaluations of 497. A
step whose pressures equal the last ones and whose state has converged (|q_pred - q| below
tolerance at an evaluation) costs nothing.
Against RK4 on the exact loads (tests/plants/test_skin_robot.py, tests/benchmarks/bench_skin_plant.py)
the curvatures stay within ~0.005 m^-1 and the lengths within ~0.08 mm under pressures sweeping
0-25 psi in 3 s, within 0.002 m^-1 and 0.01 mm along the host's spiral. The largest of these come
from an evaluation that lands where an actuator's force is at its clip: the forward differences of
the Jacobian then straddle the kink, and the linearisation is off until the next evaluation (on
skin-2seg's eight-curve sweep, 0.0024 m^-1 and 0.056 mm for ~50 ms, against 0.0008 and 0.016 mm
elsewhere). Under pressures with the regulators' sawtooth on them, keeping the geometry moves the
largest curvature error from 0.0029 to 0.0039 m^-1 over 5 s, and taking kept linearisations again
brings it to 0.0033 with 171 evaluations instead of 205 (lengths unchanged, 0.065 mm).

Buckling (eq. 8.31) is checked against the compressive axial load of each segment and *reported*; the
plant does not buckle. (A skin's tension follows the surface, which is not an Euler load; the check is
the seed's design rule, sect. 8.2.)

Assumptions: quasi-static loads (no inertia), constant curvature and uniform twist per segment, rigid
caps, massless skin elements, the model's gravity direction fixed in the base frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
from scipy.linalg import expm

from .capacitive_sensor import CapacitiveSensor, SensorParams, fabricate
from .mckibben import McKibben
from .segment import MATERIALS, SegmentParams, segment_transform
from .skin_instruments import Camera, Ruler, TensileFixture
from .skin import (GL_NODES, GL_WEIGHTS, INTERFACE_STIFFNESS_N_M, TABLE_C1, TABLE_C2, TABLE_C3, ChouHannafordActuator,
                   CircumferentialSensorSpec, PolynomialActuator, SkinParams, SubstrateParams,
                   balance_circumferential, balance_fast, balance_interfaces, curve_geometry, ogden_terms, parallel_skin,
                   sensor_force_fast, sensor_table, skin_mckibben_params, twisting_skin)

__all__ = ["SkinRobotParams", "SkinRobot", "preset_params", "build_robot", "ACTUATOR_MODELS", "PRESETS",
           "SENSOR_SETS", "SKIN_PRESETS", "Camera", "Ruler", "TensileFixture"]

PSI_PA = 6894.757293168
#: quadrature weights of int_0^1 f(u) (2u - 1) du (the own weight's averaged moment, `_gravity`)
_OWN_WEIGHTS = GL_WEIGHTS * (2.0 * GL_NODES - 1.0)


class _Linearisation(NamedTuple):
    """One linearisation of the motion (``SkinRobot._linearisation``): the evaluation it was made
    from, its modes (lam None: no modal form, A instead), the pressure terms (z = zc + Z (p, p^2))
    and the pressures within which it holds (per actuator, in the pressures the force laws take,
    negative gauge pressures as 0: the limit rows of Z)."""
    ev: dict
    lam: np.ndarray | None
    Wy: np.ndarray
    Vi: np.ndarray | None
    A: np.ndarray
    Z: np.ndarray
    zc: np.ndarray
    p_lo: np.ndarray
    p_hi: np.ndarray


@dataclass(frozen=True)
class SkinRobotParams:
    """A stack of segments, one skin each, fixed at the base."""

    name: str
    segments: tuple[SegmentParams, ...]
    skins: tuple[SkinParams, ...]
    gravity_direction: tuple[float, float, float] = (0.0, 0.0, 1.0)
    """Unit vector of gravity in the base frame (eq. 8.21). +e3: the robot hangs from its base. The
    seed does not say whether its segments stood or hung; with the top segment on it the bottom
    segment's learned bending stiffness *rose* (105 -> 140 kN mm^2, sect. 7.4.3), which a restoring
    gravity moment explains and a destabilising one contradicts, so the presets hang."""
    gravity_m_s2: float = 9.81
    time_constant_s: float = 0.070
    """Kelvin-Voigt retardation time tau of the approach to equilibrium (see the module docstring)."""
    evaluation_interval_s: float = 0.500
    """Longest virtual time between two evaluations of the loads while the robot moves (in between it
    follows the last evaluation's linearisation in state and pressures; see the module docstring). The
    bounds on the state and the pressures decide the accuracy: along the host's spiral with the
    regulators' sawtooth on it, 6 s against RK4 on the exact loads, 200 ms gives 0.0077 m^-1 and 0.046
    mm with 89 evaluations, 500 ms and 1 s both 0.0076 and 0.046 with 75; on the closed-loop skin-2seg
    spiral 500 ms saves 130 of ~690 evaluations. What the age bound still does is find a held state's
    rest (``settled``) within one interval."""

    def __post_init__(self) -> None:
        if len(self.segments) != len(self.skins) or not self.segments:
            raise ValueError("one skin per segment, at least one segment")
        m = {len(s.interfaces) for s in self.skins}
        if len(m) != 1:
            raise ValueError("every skin must have the same number of interfaces")
        if self.time_constant_s <= 0:
            raise ValueError("time constant must be positive")


class SkinRobot:
    """The assembled robot (see the module docstring)."""

    TOL = np.array([1e-6, 1e-6, 1e-9, 1e-8])  # convergence of (kappa_e1, kappa_e2 m^-1, lambda, alpha rad)
    FD_STEP = np.array([1e-6, 1e-6, 1e-7, 1e-6])
    """Forward-difference steps of the Jacobian of q_pred (kappa m^-1, lambda, alpha rad). The loads at
    the moved states take no iteration (the interface balance enters through its exact derivative), so
    the differences carry no solver noise: truncation and rounding both stay near 1e-6 of an entry."""
    RELINEARISE_DQ = np.array([0.15, 0.15, 1.5e-3, 0.015])
    """State change since the last evaluation (kappa m^-1, lambda, alpha rad; the norm of the change in
    these units) after which the loads are evaluated again: the linearisation errs by its square."""
    RELINEARISE_DP_PA = 2.0 * PSI_PA
    """Pressure change of an actuator since the last evaluation after which the loads are evaluated
    again (the tensions are expanded to second order in the pressures, the cross terms with the state
    are left out)."""
    PRESSURE_ONLY_DQ = 0.5
    """Fraction of ``RELINEARISE_DQ`` within which the state must still be when a pressure change
    forces an evaluation, for that evaluation to keep the state's expansion and reuse its geometry
    (``_relinearise_pressures``). Past it the loads are evaluated at the present state: expanding
    the state further away errs by its square, and an actuator that went slack by the motion alone
    would keep the branch it had at the expansion (without this bound the fast path errs 7x more
    against RK4 on the 8-curve sweep of tests/plants/test_skin_robot.py). The host's closed-loop
    spiral (60 s, measured 2026-12-24 before linearisations were kept) cost 559 evaluations at 0.5,
    273 of them on a kept geometry; 0.4 and 0.75 cost more in all (a full evaluation is ~1.6 pressure-only
    ones)."""
    LINEARISATIONS_KEPT = 6
    """Linearisations kept per geometry for pressures that come back (``_relinearise_pressures``): on
    the host's closed-loop spiral 123 of the 328 pressure changes that leave a linearisation's range
    land in an earlier one's; keeping 3 or 12 instead cost the same within that run's spread."""
    MODAL_COND_MAX = 1e6
    """Largest entry of the inverse of the (unit-column) eigenvector matrix of the linearised dynamics,
    about its condition number, for the modal closed form; past it (near-defective modes) each step
    takes a matrix exponential instead."""

    def __init__(self, params: SkinRobotParams, rng: np.random.Generator | None = None):
        self.params = params
        S = len(params.segments)
        M = len(params.skins[0].interfaces)
        self._S, self._M = S, M
        segs = params.segments
        self._l = np.array([s.length_m for s in segs])
        self._ka = np.array([s.axial_stiffness_n for s in segs])
        self._kt = np.array([s.torsional_stiffness_n_m2 for s in segs])
        self._fb = np.array([s.buckling_force_n for s in segs])
        self._rho = np.array([[s.radius_m + i.radius_offset_m for i in sk.interfaces] for s, sk in zip(segs, params.skins)])
        rho_a = np.array([[s.radius_m + i.actuator_offset_m for i in sk.interfaces] for s, sk in zip(segs, params.skins)])
        # actuators on curves of their own (InterfaceSpec.actuator_radius_offset_m): the curves of
        # every interface are then evaluated twice, the pair's (sensor) then the actuator's
        self._split = bool(np.any(rho_a != self._rho))
        if self._split:
            self._rho = np.concatenate((self._rho, rho_a), axis=1)
        self._b0 = np.array([[i.beta0_rad_m for i in sk.interfaces] for sk in params.skins])
        self._winds = bool(self._b0.any())  # twisting skins: curves that wind round the segment
        self._b1 = np.array([[i.beta1_rad for i in sk.interfaces] for sk in params.skins])
        if self._split:
            self._b0 = np.concatenate((self._b0, self._b0), axis=1)
            self._b1 = np.concatenate((self._b1, self._b1), axis=1)
        self._kint = np.array([i.stiffness_n_m for sk in params.skins for i in sk.interfaces])

        # actuators -----------------------------------------------------------------------
        poly = np.zeros((S * M, 5))
        ch = np.full((S * M, 3), np.nan)
        has_act = np.zeros(S * M, bool)
        self._act_index = []  # flat interface index of each actuator, in (skin, index) order
        self.actuator_names = []
        self.actuator_rest_lengths_m = []
        for si, sk in enumerate(params.skins):
            for k, itf in enumerate(sk.interfaces):
                a = itf.actuator
                if a is None:
                    continue
                j = si * M + k
                has_act[j] = True
                if isinstance(a, PolynomialActuator):
                    poly[j] = a.coefficients
                else:
                    A, c = a.constants()
                    ch[j] = (A, c, a.rest_length_m)
                self._act_index.append(j)
                self.actuator_names.append(f"skin{si + 1}.A{k + 1}")
                self.actuator_rest_lengths_m.append(a.rest_length_m)
        self._poly, self._ch = poly, (ch if not np.isnan(ch[:, 0]).all() else None)
        # the actuator force as a quadratic in length whose coefficients are affine in the pressure:
        # F = a0 + a1 l + a2 l^2, a = aq[0] + aq[1] p (eq. 8.6: (c0 + c1 p) + (c2 + c3 p) l + c4 l^2;
        # eq. 8.5: A p (3 c l^2 / L0^2 - 1)); zero rows for interfaces without an actuator
        aq = np.zeros((2, S * M, 3))
        aq[0] = poly[:, [0, 2, 4]]
        aq[1, :, :2] = poly[:, [1, 3]]
        for j in np.flatnonzero(~np.isnan(ch[:, 0])):
            A, c, L0 = ch[j]
            aq[:, j] = ((0.0, 0.0, 0.0), (-A, 0.0, 3.0 * A * c / (L0 * L0)))
        self._aq = aq * has_act[:, None]
        self._has_act = has_act
        self._act_index = np.array(self._act_index, int)
        self.actuator_names = tuple(self.actuator_names)
        self.actuator_rest_lengths_m = tuple(self.actuator_rest_lengths_m)
        self.n_actuators = len(self.actuator_names)

        # sensors (fabricated with their own generators) ------------------------------------
        specs = []  # (name, SensorParams, interface flat index or None, circumferential spec)
        for si, sk in enumerate(params.skins):
            n = 0
            for k, itf in enumerate(sk.interfaces):
                if itf.sensor is not None:
                    n += 1
                    specs.append((f"skin{si + 1}.S{n}", itf.sensor, si * M + k, None, si))
            for c in sk.circumferential:
                n += 1
                specs.append((f"skin{si + 1}.S{n}", c.sensor, None, c, si))
        gens = rng.spawn(len(specs)) if rng is not None else [None] * len(specs)
        self._sensors = []
        for (name, sp, j, c, si), g in zip(specs, gens):
            built = fabricate(sp, g) if g is not None else sp
            self._sensors.append(CapacitiveSensor(built))
        self.sensor_names = tuple(s[0] for s in specs)
        self.n_sensors = len(self.sensor_names)
        self._sens_itf = np.array([s[2] if s[2] is not None else -1 for s in specs], int)
        has_sen = np.zeros(S * M, bool)
        wt = np.zeros(S * M)
        self._circ = []  # (sensor number, segment index, spec)
        for n, (name, sp, j, c, si) in enumerate(specs):
            if j is not None:
                has_sen[j] = True
                p = self._sensors[n].params
                wt[j] = p.width_m * p.thickness_m
            else:
                self._circ.append((n, si, c))
        self._has_sen, self._wt = has_sen, wt
        self._ogden = specs[0][1].ogden if specs else SensorParams().ogden
        self._c_seg = np.array([si for _, si, _ in self._circ], int)
        self._c_tab = np.array([c.tab_length_m for _, _, c in self._circ])
        self._c_r = np.array([segs[si].radius_m + c.radius_offset_m for _, si, c in self._circ])
        self._c_nu = np.array([segs[si].material.poisson_ratio for _, si, _ in self._circ])
        self._c_k1 = np.array([params.skins[si].substrate.k1_n_m for _, si, _ in self._circ])
        self._c_wt = np.array([self._sensors[n].params.width_m * self._sensors[n].params.thickness_m for n, _, _ in self._circ])
        self._terms = ogden_terms(self._ogden)
        self._stable = sensor_table(self._terms)
        self._wt23 = (2.0 / 3.0) * self._wt * self._has_sen
        self._ikint = 1.0 / self._kint
        self._sel_itf = self._sens_itf >= 0
        self._circ_n = np.array([n for n, _, _ in self._circ], int)
        self._c_per_m = np.array([s.params.rest_capacitance_f / s.params.initial_length_m for s in self._sensors])
        self._c_table_lam = np.linspace(0.8, 1.2, 401)
        self._c_table_inv = 400 / 0.4
        self._c_rows = np.arange(len(self._circ))
        self._sens_rev = None
        self._refresh_sensor_lengths()
        self._max_seen = np.array([s.max_length_m for s in self._sensors])

        # substrate, stiffness (eq. 8.4), masses ------------------------------------------
        self._k3 = np.array([sk.substrate.k3_n_m for sk in params.skins])
        self._lsub = np.array([sk.substrate.natural_axial_length_m or s.length_m for s, sk in zip(segs, params.skins)])
        self._kb_base = np.array([s.bending_stiffness_n_m2 for s in segs])
        self._a1 = np.array([sk.kb_subs_a1_n_m for sk in params.skins])
        self._kb = self._kb_base.copy()
        self._caplen = np.array([s.cap_length_m for s in segs])
        self._mcap = np.array([s.cap_mass_kg for s in segs])
        self._mel = np.array([s.elastomer_mass_kg + s.skin_mass_kg for s in segs])
        g = np.asarray(params.gravity_direction, float)
        self._gvec = g / np.linalg.norm(g) * params.gravity_m_s2 if np.linalg.norm(g) > 0 else np.zeros(3)
        self._has_gravity = bool(np.any(self._gvec))
        gx, gy, gz = self._gvec
        self._g_cross = np.array([[0.0, -gz, gy], [gz, 0.0, -gx], [-gy, gx, 0.0]])  # r @ it = r x g
        # mass above each section: its top cap and every segment above (two caps, elastomer and skin)
        body = 2.0 * self._mcap + self._mel
        self._m_above = np.cumsum(body[::-1])[::-1] - body + self._mcap
        self._halfcap = (self._caplen / 2.0)[:, None]
        # eq. 8.19 as a matrix on (M_d, M_b, M_t, F_t): the bending part depends on phi (set per state)
        self._c_template = np.zeros((S, 4, 4))
        self._c_template[:, 3, 2] = 1.0 / self._ka
        self._c_template[:, 2, 3] = self._l / self._kt
        if any(sk.kb_subs_a0_n_m for sk in params.skins):
            # Delta_1: the substrate's circumferential stretch, from the circumferential loops at rest
            d = self._circumferential_exact(np.ones(S))[1]
            for si, sk in enumerate(params.skins):
                sel = self._c_seg == si
                if sel.any():
                    self._kb_base[si] += sk.kb_subs_a0_n_m * float(np.mean(d[sel]))
            self._kb = self._kb_base.copy()

        # state --------------------------------------------------------------------------
        self.time_s = 0.0
        self.evaluations = 0  # of the loads (``_evaluate``): the plant's cost
        self.pressure_evaluations = 0  # of those, on the last one's geometry (``_relinearise_pressures``)
        self.linearisations_reused = 0  # pressure changes met by a linearisation kept on that geometry
        self._lins: list[_Linearisation] = []  # this geometry's linearisations, the latest first
        self._q = np.tile(np.array([0.0, 0.0, 1.0, 0.0]), (S, 1))
        self._p_itf = np.zeros(S * M)
        self._p_act = np.zeros(self.n_actuators)
        self._le = np.repeat(self._l, M) * 0.95
        self._fs_prev = None
        self._ev = None
        self._rows_cache = {}
        n, na = 4 * S, self.n_actuators
        self._n = n
        self._fd_h = np.tile(self.FD_STEP, S)
        self._fd_dq = np.vstack((np.zeros(n), np.diag(self._fd_h))).reshape(n + 1, S, 4)
        self._thr = np.tile(self.RELINEARISE_DQ, S)
        self._tol = np.tile(self.TOL, S)
        self._caps = None
        self._buckling_memo: tuple = (None, None, [])  # (evaluation, fraction, buckling())
        # where the linearisation's pieces go: q_pred's rows of each actuator's tension, output rows
        # (scaled state change, actuator lengths, sensor lengths) of each interface length
        act_seg = self._act_index // M
        self._jp_r = 4 * act_seg[:, None] + np.arange(4)
        self._jp_c = np.arange(na)[:, None]
        self._out_a = slice(n, n + na)
        self._out_s = slice(n + na, n + na + self.n_sensors)
        n_out = n + na + self.n_sensors
        self._sel_a = np.zeros((n_out, S * M))  # interface's actuator length -> output rows (actuators)
        self._sel_a[n + np.arange(na), self._act_index] = 1.0
        self._sel_s = np.zeros((n_out, S * M))  # interface's sensor length -> output rows (vertical sensors)
        self._sel_s[n + na + np.flatnonzero(self._sel_itf), self._sens_itf[self._sel_itf]] = 1.0
        self._sel = self._sel_a + self._sel_s
        self._sel_act = self._sel[:, self._act_index]  # output rows of each actuator's interface length
        self._wc_rows = n + na + self._circ_n
        self._wc_cols = 4 * self._c_seg + 2
        # the pressure limits' rows of ``_linearisation``'s Z: dp (upper limit) and -dp (lower limit)
        self._lim_rows = n + n_out + np.arange(2 * na)
        self._lim_cols = np.tile(np.arange(na), 2)
        self._lim_sign = np.repeat([1.0, -1.0], na)
        self._eye_n = np.eye(n)
        self._wq0 = np.zeros((n_out, n))
        self._wq0[:n] = np.diag(1.0 / self._thr)
        self._eval_dt = params.evaluation_interval_s
        self._since_eval = 0.0
        self._need_eval = True
        self._need_geometry = True  # the next evaluation must be at the current state (not only new pressures)
        self._lin = False
        self._settled = False
        self.equilibrate()

    # ---------------------------------------------------------------------------- inputs
    def set_pressures_pa(self, gauge_pa) -> None:
        """Gauge pressure of each actuator (Pa), in ``actuator_names`` order."""
        p = np.array(gauge_pa, dtype=float).reshape(-1)
        if p.shape[0] != self.n_actuators:
            raise ValueError(f"expected {self.n_actuators} pressures, got {p.shape[0]}")
        if self._settled:
            if np.array_equal(p, self._p_act):
                return
            self._settled = False
        self._p_act = p
        np.maximum(p, 0.0, out=self._u[:self.n_actuators])  # both force laws take p < 0 as 0
        self._set_forcing()

    @property
    def pressures_pa(self) -> np.ndarray:
        return self._p_act.copy()

    # ------------------------------------------------------------------------------ time
    def step(self, dt_s: float) -> None:
        """Advance by dt_s of virtual time (Kelvin-Voigt approach to equilibrium)."""
        if dt_s < 0:
            raise ValueError("dt must be >= 0")
        self.time_s += dt_s
        if dt_s == 0 or self._settled:
            return
        if dt_s >= 6.0 * self.params.time_constant_s:
            self.equilibrate()
            return
        while dt_s > 0.0:
            if self._since_eval >= self._eval_dt - 1e-9:
                self._need_geometry = True
            if self._need_eval and not self._need_geometry and self._near_expansion():
                self._relinearise_pressures()
            elif self._need_eval or self._need_geometry:
                q = self._current_q()
                ev = self._evaluate(q, jacobian=True)
                self._q = q
                self._linearise(ev)
                if np.all(np.abs(ev["r0"]) <= self._tol):
                    self._settled = True
                    return
            h = dt_s if dt_s <= self._eval_dt else self._eval_dt
            self._advance(h)
            self._since_eval += h
            dt_s -= h

    def _advance(self, h: float) -> None:
        """The linearised approach (see ``_linearisation``) over h at the present pressures, in closed form."""
        n = self._n
        if self._lam is not None:  # each mode's deviation from its equilibrium decays by exp(lambda h)
            if h != self._h:
                self._E = np.exp(self._lam * h)
                self._h = h
            self._y *= self._E
        else:  # dy/dt = A y + b: one matrix exponential of the system with its forcing
            X = np.zeros((n + 1, n + 1))
            X[:n, :n] = self._A * h
            X[:n, n] = self._ys * h
            E = expm(X)
            self._y = E[:n, :n] @ self._y + E[:n, n]
        out = (self._Wy @ self._y).real + self._off
        self._outv = out
        self._caps = None
        d = out[:n]
        if d @ d > 1.0:  # the state change, scaled by RELINEARISE_DQ: its norm
            self._need_eval = self._need_geometry = True

    def _current_q(self) -> np.ndarray:
        """The state now: the last evaluation's plus the linearised motion since."""
        if not self._lin:
            return self._q.copy()
        return self._q0 + (self._outvec()[:self._n] * self._thr).reshape(self._S, 4)

    def _outvec(self) -> np.ndarray:
        if self._outv is None:
            self._outv = (self._Wy @ self._y).real + self._off
        return self._outv

    def _linearise(self, ev: dict, same_geometry: bool = False) -> None:
        """Set up the motion until the next evaluation from an evaluation at (q0, p0) with its Jacobians
        (``_linearisation``), and keep it for ``_relinearise_pressures`` while the geometry lasts."""
        lin = self._linearisation(ev)
        if same_geometry:
            self._lins = [lin] + self._lins[:self.LINEARISATIONS_KEPT - 1]
        else:
            self._lins = [lin]
        self._install(lin)

    def _linearisation(self, ev: dict) -> _Linearisation:
        """The motion's closed form from an evaluation at (q0, p0) with its Jacobians.

        q_pred(q, p) ~ q0 + r0 + J (q - q0) + J_p (p - p0) (r0 = q_pred(q0, p0) - q0), so the
        Kelvin-Voigt law dq/dt = (q_pred - q) / tau becomes linear in y = q - q0 with constant
        coefficients while the pressures hold:

            dy/dt = A y + b(p),   A = (J - I) / tau,   b = (r0 + J_p (p - p0)) / tau.

        In the eigenvectors V of A (A = V diag(lambda) V^-1), the modal coordinates z = V^-1 y obey
        dz_i/dt = lambda_i (z_i - z*_i) with z* = -diag(lambda)^-1 V^-1 b, so with w = z - z* a step
        of any length h is w <- exp(lambda h) w: exact for the linear model, stable whatever h. The
        outputs (the state change scaled by ``RELINEARISE_DQ``, actuator and sensor lengths) are
        affine in (w, p): out = Re(W V (w + z*)) + W_p (p - p0) + out0, and so are the pressure
        limits' test values (p - p0 - mid) / half; what depends on p alone is computed once per
        pressure change (``_set_forcing``)."""
        S, M, n, na = self._S, self._M, self._n, self.n_actuators
        ai = self._act_index
        tau = self.params.time_constant_s
        # pressure terms to second order: u = (p - p0, (p - p0)^2), the tensions and lengths at a fixed
        # state from ``_evaluate``
        Jp = np.zeros((n, 2 * na))
        infl = ev["infl"].reshape(S * M, 4)[ai]
        Jp[self._jp_r, self._jp_c] = infl * ev["dT_dp"][ai, None]
        Jp[self._jp_r, self._jp_c + na] = infl * (0.5 * ev["d2T_dp2"][ai, None])
        if self._split:  # the actuator's and the sensor's lengths follow both curves (see ``_evaluate``)
            Wq = (self._wq0 + self._sel_a @ (ev["dla_dLa"][:, None] * ev["dL_dq"] + ev["dla_dLs"][:, None] * ev["dLs_dq"])
                  + self._sel_s @ (ev["dls_dLa"][:, None] * ev["dL_dq"] + ev["dls_dLs"][:, None] * ev["dLs_dq"]))
            out0 = self._sel_a @ ev["le"] + self._sel_s @ ev["ls"]
        else:
            Wq = self._wq0 + self._sel @ (ev["dle_dL"][:, None] * ev["dL_dq"])
            out0 = self._sel @ ev["le"]
        Wp = np.hstack((self._sel_act * ev["dle_dp"][ai], self._sel_act * (0.5 * ev["d2le_dp2"])[ai]))
        if self._circ:
            Wq[self._wc_rows, self._wc_cols] = ev["dlh"]
            out0[self._wc_rows] = ev["lh"]
        # pressures within which the linearisation holds: +-RELINEARISE_DP_PA, and no actuator's
        # unclipped force f + g dp crossing zero (where eq. 8.6 or 8.5 is clipped and its pressure
        # slope jumps); a force at zero counts as just below it
        g, f = ev["dfu_dp"][ai], ev["f_unclipped"][ai]
        f = np.where(f > 0.0, f, np.minimum(f, -1e-12))
        cross = np.divide(-f, g, out=np.full(na, np.inf), where=g != 0.0)
        dpm = self.RELINEARISE_DP_PA
        hi = np.where(cross > 0.0, np.minimum(cross, dpm), dpm)
        lo = np.where(cross < 0.0, np.maximum(cross, -dpm), -dpm)
        A = (ev["J"] - self._eye_n) / tau
        lam, V = np.linalg.eig(A)
        try:
            Vi = np.linalg.inv(V)
        except np.linalg.LinAlgError:
            Vi = np.full((n, n), np.inf)
        if np.abs(Vi).max() < self.MODAL_COND_MAX and np.abs(lam).min() > 1e-9 / tau:
            d = -1.0 / (tau * lam)
            Wy = Wq @ V
            fc, fp = d * (Vi @ ev["r0"]), d[:, None] * (Vi @ Jp)
            oc, op = Wy @ fc, Wy @ fp + Wp  # outputs at w = 0: z = z*
        else:
            lam, Wy, Vi = None, Wq, None
            fc, fp = ev["r0"] / tau, Jp / tau
            oc, op = np.zeros(Wq.shape[0]), Wp
        # everything affine in (dp, dp^2), dp = p - p0; the limits' rows are dp - hi and lo - dp
        no = Wq.shape[0]
        zc = np.concatenate((fc, oc + out0, -hi, lo))
        Z = np.zeros((n + no + 2 * na, 2 * na), dtype=np.result_type(fp, op))
        Z[:n], Z[n:n + no] = fp, op
        Z[self._lim_rows, self._lim_cols] = self._lim_sign
        # ... rewritten in (p, p^2), which saves forming p - p0 at every pressure change:
        # Z1 dp + Z2 dp^2 = (Z1 - 2 Z2 p0) p + Z2 p^2 + (Z2 p0^2 - Z1 p0)
        p0 = ev["p"][ai]
        Z1, Z2 = Z[:, :na], Z[:, na:]
        zc = zc + Z2 @ (p0 * p0) - Z1 @ p0
        Z1 -= 2.0 * Z2 * p0  # (a view: Z becomes the matrix on (p, p^2))
        return _Linearisation(ev, lam, Wy, Vi, A, Z, zc, p0 + lo, p0 + hi)

    def _install(self, lin: _Linearisation) -> None:
        """Follow `lin` from the state at its expansion (its modal equilibrium at the present pressures)."""
        n, na = self._n, self.n_actuators
        self._lam, self._Wy, self._Vi, self._A, self._Z, self._zc = lin.lam, lin.Wy, lin.Vi, lin.A, lin.Z, lin.zc
        self._y = np.zeros(n, complex) if lin.lam is not None else np.zeros(n)
        self._ev = lin.ev
        self._q0 = lin.ev["q"]
        self._u = np.zeros(2 * na)
        self._u[:na] = np.maximum(self._p_act, 0.0)
        self._h = None
        self._lin = True
        self._need_eval = self._need_geometry = False
        self._since_eval = 0.0
        self._ys = np.zeros(n, complex)  # at q0: z = 0, so w = -z*
        self._set_forcing()

    def _near_expansion(self) -> bool:
        """The state has moved less than ``PRESSURE_ONLY_DQ`` of ``RELINEARISE_DQ`` since the last
        evaluation of the geometry."""
        d = self._outvec()[:self._n]
        return bool(d @ d < self.PRESSURE_ONLY_DQ ** 2)

    def _relinearise_pressures(self) -> None:
        """The pressures left the range of the last linearisation (+-RELINEARISE_DP_PA, or past an
        actuator's kink) while the state stayed within its own: the loads again at the same state q0
        with the new pressures, on that evaluation's geometry (``_geometry``: the curves, the weights
        and the compliance do not depend on the pressures), linearised anew, and the motion carried on
        from where it has got to (its deviation from q0). Costs about half an evaluation; the state's
        expansion keeps its age (``evaluation_interval_s``) and range (``RELINEARISE_DQ``).

        The pressures often come back: the regulators' sawtooth carries an actuator to and fro across
        its kink every cycle. A linearisation already made on this geometry whose pressure range holds
        the present pressures is taken again instead (``LINEARISATIONS_KEPT``): it is the one a new
        evaluation would be, up to where in that range it was expanded."""
        y = (self._current_q() - self._q0).reshape(-1)
        since = self._since_eval
        u = self._u[:self.n_actuators]
        for k, lin in enumerate(self._lins):
            if np.all(u >= lin.p_lo) and np.all(u <= lin.p_hi):
                self.linearisations_reused += 1
                self._lins.insert(0, self._lins.pop(k))   # the latest used is the last let go
                self._install(lin)
                break
        else:
            self.pressure_evaluations += 1
            self._linearise(self._loads(self._ev["geometry"]), same_geometry=True)
        self._since_eval = since
        if self._lam is not None:   # modal coordinates: z = V^-1 y, held as w = z - z*
            self._y = self._y + self._Vi @ y
        else:
            self._y = y
        self._outv = None
        self._caps = None

    def _set_forcing(self) -> None:
        """Modal equilibrium z* (the deviation w keeps its value: the state is continuous), the
        outputs' offset and the pressure-limit test at the present pressures."""
        n, no = self._n, self._wq0.shape[0]
        u, na = self._u, self.n_actuators
        np.multiply(u[:na], u[:na], out=u[na:])
        z = self._zc + self._Z @ u
        ys = z[:n]
        if self._lam is not None:
            self._y += self._ys - ys
        self._ys = ys
        self._off = z[n:n + no].real
        self._outv = None
        self._caps = None
        if np.maximum.reduce(z[n + no:].real) > 0.0:  # (the ufunc: ndarray.max wraps it in Python)
            self._need_eval = True

    def equilibrate(self, max_iter: int = 40) -> None:
        """Solve q = q_pred(q) (Newton's method with the Jacobian of ``_evaluate`` and a backtracking
        line search; falls back to small damped steps), warm-started from the current state."""
        S, n = self._S, self._n
        scale = np.tile(np.array([1.0, 1.0, 100.0, 10.0]), S)  # residual weights: m^-1, -, rad
        tol = np.tile(self.TOL * 0.1, S)
        x = self._current_q().reshape(-1)
        ev = self._evaluate(x.reshape(S, 4), jacobian=True)
        ok = False
        for _ in range(max_iter):
            r = ev["r0"]
            if np.all(np.abs(r) <= tol):
                ok = True
                break
            try:
                dx = np.linalg.solve(ev["J"] - np.eye(n), -r)
            except np.linalg.LinAlgError:
                break
            f0 = np.linalg.norm(r * scale)
            le0, fs0 = self._le.copy(), self._fs_prev
            t = 1.0
            improved = False
            while t > 1e-4:
                xn = x + t * dx
                xn[2::4] = np.clip(xn[2::4], 0.5, 1.5)
                if np.linalg.norm(self._evaluate(xn.reshape(S, 4))["r0"] * scale) < (1.0 - 1e-4 * t) * f0:
                    x = xn
                    improved = True
                    break
                self._le, self._fs_prev = le0.copy(), fs0
                t *= 0.5
            if not improved:
                break
            ev = self._evaluate(x.reshape(S, 4), jacobian=True)
        if not ok:  # the seed's small damped steps
            for _ in range(20000):
                x = x + 0.1 * r
                r = self._evaluate(x.reshape(S, 4))["r0"]
                if np.all(np.abs(r) <= tol):
                    ok = True
                    break
            if not ok:
                raise RuntimeError(f"{self.params.name}: equilibrium did not converge (residual {np.abs(r).max():.3g})")
            ev = self._evaluate(x.reshape(S, 4), jacobian=True)
        self._q = x.reshape(S, 4)
        self._linearise(ev)
        self._settled = True

    # ----------------------------------------------------------------------------- model
    def _refresh_sensor_lengths(self) -> None:
        rev = tuple(s.max_length_m for s in self._sensors)
        if rev == self._sens_rev:
            return
        self._sens_rev = rev
        l0 = np.ones(self._S * self._M)
        for n, j in enumerate(self._sens_itf):
            if j >= 0:
                l0[j] = self._sensors[n].natural_length_m
        self._sens_l0 = l0
        self._inv_l0 = 1.0 / l0
        self._c_l0 = np.array([self._sensors[n].natural_length_m for n, _, _ in self._circ])
        if self._circ:  # circumferential sensors depend on lambda only: a table, exact at its nodes
            lam = self._c_table_lam
            lh = np.empty((len(self._circ), lam.size))
            for k in range(lam.size):
                lh[:, k] = self._circumferential_exact(np.full(self._S, lam[k]))[0]
            self._c_table = lh
        self._fs_prev = None
        self._need_eval = self._need_geometry = True  # the next step evaluates with the new natural lengths
        self._settled = False

    def _rows(self, B: int):
        """Interface placement tiled for a batch of B states, and a compliance matrix per state whose
        phi-dependent entries each evaluation writes (cached per B)."""
        r = self._rows_cache.get(B)
        if r is None:
            r = (np.tile(self._rho, (B, 1)), np.tile(self._b0, (B, 1)), np.tile(self._b1, (B, 1)), np.tile(self._l, B),
                 np.tile(self._c_template, (B, 1, 1, 1)))
            self._rows_cache[B] = r
        return r

    def _evaluate(self, q: np.ndarray, jacobian: bool = False) -> dict:
        """Loads and predicted state at a state (eqs. 8.19-8.27), at the current pressures, with their
        derivatives in the pressures; with ``jacobian`` also in the state: forward differences over a
        batch of states (q, then q with one component moved by ``FD_STEP``), evaluated together. The
        interface balance (eq. 8.11) is solved at q only; at the moved states the tensions follow its
        derivative, dT/dL = k_int T' / (k_int + T') (T' = dT/dl_e), exact to first order, which is all a
        derivative needs."""
        return self._loads(self._geometry(q, jacobian))

    def _geometry(self, q: np.ndarray, jacobian: bool) -> dict:
        """What of ``_evaluate`` depends on the state alone (the batch's curves, the loads of a unit
        tension, the substrate and the weights, the compliance, the circumferential sensors), so that a
        pressure change can reuse it (``_relinearise_pressures``)."""
        S, M = self._S, self._M
        Q = q[None] + self._fd_dq if jacobian else q[None]
        B = Q.shape[0]
        k1, k2, lam, alpha = Q[..., 0], Q[..., 1], Q[..., 2], Q[..., 3]
        kappa = np.hypot(k1, k2)
        phi = np.arctan2(k2, k1)
        rho, b0, b1, lrow, C = self._rows(B)
        L, off, tang, Th = curve_geometry(kappa.ravel(), phi.ravel(), lam.ravel(), alpha.ravel(), lrow, rho, b0, b1,
                                          winds=self._winds)
        M2 = 2 * M if self._split else M
        L = L.reshape(B, S, M2)
        # loads of a unit tension on the top cap, top-section axes (d, b, t): F = -t, M = off x F;
        # components (M_d, M_b, M_t, F_t)
        tg = tang.reshape(B, S, M2, 3)
        ud, ub = off[..., 0].reshape(B, S, M2), off[..., 1].reshape(B, S, M2)
        tx, ty, tz = tg[..., 0], tg[..., 1], tg[..., 2]
        unit = np.empty(tz.shape + (4,))  # (B, S, M2, 4)
        unit[..., 0] = -ub * tz
        unit[..., 1] = ud * tz
        unit[..., 2] = ub * tx - ud * ty
        unit[..., 3] = -tz
        if self._split:  # the pairs' (sensors') curves, then the actuators'
            Ls, L = L[..., :M], L[..., M:]
            unit_s, unit = unit[..., :M, :], unit[..., M:, :]
            d0 = (Ls[0] - L[0]).reshape(-1)  # the sensor's curve is longer than the actuator's by d0
        else:
            d0 = None
        g = {"q": q.copy(), "jacobian": jacobian, "L": L, "unit": unit, "d0": d0, "lam": lam}
        if self._split:
            g.update(Ls=Ls, unit_s=unit_s)
        # substrate, eq. 8.3c (fabric does not push)
        g["substrate"] = self._k3 * np.maximum(0.0, lam * self._l - self._lsub)
        g["gravity"] = self._gravity(kappa, phi, lam, alpha, Th.reshape(B, S)) if self._has_gravity else None
        # compliance, eq. 8.19, as a linear map of (M_d, M_b, M_t, F_t) in each segment's bending plane
        ikb = 1.0 / self._kb
        cpk, spk = np.cos(phi) * ikb, np.sin(phi) * ikb
        C[..., 0, 0], C[..., 1, 0], C[..., 0, 1], C[..., 1, 1] = spk, cpk, -cpk, spk
        g["C"] = C.copy()  # (the buffer is the next evaluation's)
        g["lh"], g["dlh"] = self._circumferential_table(lam[0]) if self._circ else (None, None)
        return g

    def _loads(self, g: dict) -> dict:
        """The rest of ``_evaluate``: the interface balance at the current pressures, the loads and the
        predicted state of the batch of ``_geometry``, and the derivatives."""
        S, M, n = self._S, self._M, self._n
        self.evaluations += 1
        q, L, unit, d0, lam, C = g["q"], g["L"], g["unit"], g["d0"], g["lam"], g["C"]
        if self._split:
            Ls, unit_s = g["Ls"], g["unit_s"]
        L0 = L[0].reshape(-1)
        p = self._p_itf
        p[self._act_index] = self._p_act
        a0, a1, a2 = self._quadratic(p)
        lstar = np.where(a2 > 0, -a1 / (2.0 * np.where(a2 > 0, a2, 1.0)), -np.inf)
        le, T, dT, fa, fs, ok = balance_fast(L0, self._ikint, a0, a1, a2, self._inv_l0, self._wt23, self._stable,
                                             self._le, self._fs_prev, lstar=lstar, shift=d0)
        if not ok:  # safeguarded general solve
            le, T, dT, fa, fs = balance_interfaces(L0, self._kint, p, self._poly, self._has_act, self._sens_l0,
                                                   self._wt, self._has_sen, le, self._terms, self._ch, sens_shift=d0)
        self._le = le
        self._fs_prev = fs
        den = 1.0 / (self._kint + dT)
        if self._split:
            # G(l, L_a, L_s) = l + (F_act(l) + F_sen(l + L_s - L_a)) / k_int - L_a = 0 at the moved states
            # to first order: with D = k + F_a' + F_s', dl/dL_a = (k + F_s') / D, dl/dL_s = -F_s' / D;
            # dF_act = F_a' dl, dF_sen = F_s' (dl + dL_s - dL_a)
            ls0 = le + d0
            dfs = sensor_force_fast(ls0, self._sens_l0, self._wt * self._has_sen, self._terms)[1]
            dfa = dT - dfs
            k = self._kint
            dLa, dLs = L - L[0], Ls - Ls[0]
            fa_b = fa.reshape(S, M) + (dfa * (k + dfs) * den).reshape(S, M) * dLa - (dfa * dfs * den).reshape(S, M) * dLs
            fs_b = fs.reshape(S, M) - (dfs * dfa * den).reshape(S, M) * dLa + (dfs * (k + dfa) * den).reshape(S, M) * dLs
            loads = (fa_b[..., None, :] @ unit)[..., 0, :] + (fs_b[..., None, :] @ unit_s)[..., 0, :]
        else:
            Tb = T.reshape(S, M) + (self._kint * dT * den).reshape(S, M) * (L - L[0])
            loads = (Tb[..., None, :] @ unit)[..., 0, :]
        loads[..., 3] -= g["substrate"]
        if g["gravity"] is not None:
            loads += g["gravity"]
        qp = (loads[..., None, :] @ C)[..., 0, :]
        qp[..., 2] += 1.0
        if self._split:  # a pressure change moves F_act by (k + F_s') / k and F_sen by -F_s' / k of dT
            wa = ((k + dfs) / k).reshape(S, M, 1, 1)
            ws = (dfs / k).reshape(S, M, 1, 1)
            infl = ((wa * unit[0][..., None, :] - ws * unit_s[0][..., None, :]) @ C[0][:, None])[..., 0, :]
        else:
            infl = unit[0] @ C[0]  # d q_pred / d T_k at the state, (S, M, 4)
        # pressures: dF/dp at a fixed length of the unclipped law (below the vertex l* eq. 8.6 is held
        # at l*, whose own motion does not change F there), then the interface balance (eq. 8.11,
        # G(l, p) = l + (F + F_sen) / k_int - L = 0) differentiated once and twice at a fixed path:
        # l' = -F_p / D, l'' = -(F_ll l'^2 + 2 F_lp l') / D, D = k_int + dT/dl (the sensor's F_sen'' is
        # left out: ~1e3 N/m^2 against the actuator's 2 c4 ~ 4e4 N/m^2)
        lp = np.maximum(le, lstar)
        f_un = a0 + lp * (a1 + a2 * lp)
        s0, s1, s2 = self._aq[1, :, 0], self._aq[1, :, 1], self._aq[1, :, 2]
        dfu = s0 + lp * (s1 + s2 * lp)
        on = fa > 0.0
        shaped = on & (le > lstar)
        dfdp = np.where(on, dfu, 0.0)
        le1 = -dfdp * den
        le2 = -(2.0 * a2 * le1 + 2.0 * (s1 + 2.0 * s2 * lp)) * le1 * den * shaped
        lam0 = lam[0]
        ev = {"q": q, "p": p.copy(), "geometry": g, "q_pred": qp[0], "r0": (qp[0] - q).reshape(-1), "le": le, "tension": T,
              "f_act": fa, "f_sen": fs, "dT_dl": dT, "paths": L0, "axial": loads[0, :, 3], "lam": lam0.copy(),
              "infl": infl, "dT_dp": -self._kint * le1, "dle_dp": le1, "d2le_dp2": le2, "d2T_dp2": -self._kint * le2,
              "dle_dL": self._kint * den,
              "dfu_dp": dfu, "f_unclipped": f_un}
        ev["lh"], ev["dlh"] = g["lh"], g["dlh"]
        if self._split:
            ev.update(ls=ls0, d=d0, dfa_dl=dfa, dfs_dl=dfs, dla_dLa=(k + dfs) * den, dla_dLs=-dfs * den,
                      dls_dLa=-dfa * den, dls_dLs=(k + dfa) * den)
        else:
            ev["ls"] = le
        if g["jacobian"]:
            h = self._fd_h[:, None]
            ev["J"] = ((qp[1:] - qp[0]).reshape(n, n) / h).T
            ev["dL_dq"] = ((L[1:] - L[0]).reshape(n, S * M) / h).T
            if self._split:
                ev["dLs_dq"] = ((Ls[1:] - Ls[0]).reshape(n, S * M) / h).T
        return ev

    def _quadratic(self, p):
        """(a0, a1, a2) of the actuator forces at gauge pressures p (see ``_aq``; p < 0 acts as 0)."""
        a = self._aq[0] + self._aq[1] * np.maximum(p, 0.0)[:, None]
        return a[:, 0], a[:, 1], a[:, 2]

    def _gravity(self, kappa, phi, lam, alpha, Th):
        """Loads (M_d, M_b, M_t, F_t) of the weights above each section, moments resolved along the top
        section's axes, for a batch of states ((B, S) arrays), eqs. 8.21-8.24: caps and segments above
        as point loads, the own weight lumped (module docstring). Each segment's points are placed in
        its base frame (eqs. 8.12-8.13, the arc's functions as in ``curve_geometry``), the frames chained
        up the stack (eq. 8.15)."""
        B, S = kappa.shape
        ks = kappa + 1e-300
        iks2 = 2.0 / ks
        sig = lam * self._l
        thn = (ks * sig)[..., None] * GL_NODES
        sh = np.sin(0.5 * thn)
        e = np.exp(1j * (phi[..., None] + alpha[..., None] * GL_NODES))
        arc_xy = (iks2[..., None] * sh * sh) * e                 # the arc at the nodes, x + i y
        arc_z = np.sin(thn) / ks[..., None]
        cxy = arc_xy @ GL_WEIGHTS                                # centroid of the arc
        cz = arc_z @ GL_WEIGHTS + self._caplen
        # the own weight's moment averaged over the length, per unit mass (module docstring)
        own_xy = arc_xy @ _OWN_WEIGHTS
        own_z = arc_z @ _OWN_WEIGHTS
        cT, sT = np.cos(Th), np.sin(Th)
        sh = np.sin(0.5 * Th)
        A = iks2 * sh * sh
        eps = np.exp(1j * (phi + alpha))
        c, s_ = eps.real, eps.imag
        # top-section axes (columns d, b, t) in the segment's base frame: Rz(phi + alpha) Ry(Theta)
        Rl = np.empty((B, S, 3, 3))
        Rl[..., 0, 0], Rl[..., 0, 1], Rl[..., 0, 2] = cT * c, -s_, sT * c
        Rl[..., 1, 0], Rl[..., 1, 1], Rl[..., 1, 2] = cT * s_, c, sT * s_
        Rl[..., 2, 0], Rl[..., 2, 1], Rl[..., 2, 2] = -sT, 0.0, cT
        t = Rl[..., :, 2]
        pts = np.empty((B, S, 4, 3))  # tip of the cylinder, centroid, top cap, next segment's origin
        pts[..., 0, 0], pts[..., 0, 1], pts[..., 0, 2] = A * c, A * s_, self._caplen + sT / ks
        pts[..., 1, 0], pts[..., 1, 1], pts[..., 1, 2] = cxy.real, cxy.imag, cz
        pts[..., 2, :] = pts[..., 0, :] + t * self._halfcap
        pts[..., 3, :] = pts[..., 0, :] + t * (2.0 * self._halfcap)
        bot = np.zeros((B, S, 3))  # bottom cap
        bot[..., 2] = self._halfcap[:, 0]
        # the own weight's averaged moment arm, a free vector (int (2u - 1) du = 0: no origin)
        own = np.empty((B, S, 3))
        own[..., 0], own[..., 1], own[..., 2] = own_xy.real, own_xy.imag, own_z
        ax = Rl.copy()
        if S > 1:
            cp, sp = np.cos(phi), np.sin(phi)
            Rz = np.zeros((B, S, 3, 3))  # top section's axes -> the next segment's base frame
            Rz[..., 0, 0], Rz[..., 0, 1], Rz[..., 1, 0], Rz[..., 1, 1], Rz[..., 2, 2] = cp, sp, -sp, cp, 1.0
            Rn = Rl @ Rz
            R, o = Rn[:, 0], pts[:, 0, 3]
            for i in range(1, S):
                pts[:, i] = o[:, None, :] + pts[:, i] @ np.swapaxes(R, -1, -2)
                own[:, i] = (R @ own[:, i, :, None])[..., 0]
                bot[:, i] = o + R[..., :, 2] * self._halfcap[i]
                ax[:, i] = R @ Rl[:, i]
                if i + 1 < S:
                    R, o = R @ Rn[:, i], pts[:, i, 3]
        tip, cen, top = pts[..., 0, :], pts[..., 1, :], pts[..., 2, :]
        mc, me = self._mcap[:, None], self._mel[:, None]
        first = mc * (bot + top) + me * cen  # first moment of each segment's caps and elastomer
        above = np.empty_like(first)  # of everything above each segment: the sum from the top down
        acc = first[:, S - 1]
        above[:, S - 1] = acc - first[:, S - 1]
        for i in range(S - 2, -1, -1):
            acc = acc + first[:, i]
            above[:, i] = acc - first[:, i]
        r = above + mc * top - cen * self._m_above[:, None] + own * me
        out = np.empty((B, S, 4))
        out[..., :3] = ((r @ self._g_cross)[..., None, :] @ ax)[..., 0, :]  # r x g along the top axes
        out[..., 3] = (ax[..., :, 2] @ self._gvec) * (self._m_above + self._mel / 2.0)
        return out

    def _circumferential_exact(self, lam):
        r = self._c_r * lam[self._c_seg] ** (-self._c_nu)
        loop = 2.0 * math.pi * r
        return balance_circumferential(loop, self._c_tab, self._c_k1, self._c_l0, self._c_wt, self._terms)

    def _circumferential_table(self, lam_per_segment):
        """Circumferential sensor lengths and d/dlambda from the lambda table (linear interpolation;
        spacing 1e-3 in lambda, error < 1e-9 m), exact outside it."""
        lam = lam_per_segment[self._c_seg]
        tl = self._c_table_lam
        if lam.min() < tl[0] or lam.max() >= tl[-1]:
            lh = self._circumferential_exact(lam_per_segment)[0]
            lh2 = self._circumferential_exact(lam_per_segment + 1e-6)[0]
            return lh, (lh2 - lh) / 1e-6
        u = (lam - tl[0]) * self._c_table_inv
        i0 = u.astype(int)
        w = u - i0
        rows = self._c_rows
        a, b = self._c_table[rows, i0], self._c_table[rows, i0 + 1]
        return a + (b - a) * w, (b - a) * self._c_table_inv

    def _interfaces_now(self):
        """(l_e, tension, actuator force) of every interface at the current state and pressures: the
        last evaluation, linearised (the tension through the balance's derivative, the actuator's
        force as the tension less the sensor's)."""
        ev = self._ev
        dq = (self._current_q() - ev["q"]).reshape(-1)
        dL = ev["dL_dq"] @ dq
        dp = np.zeros(self._S * self._M)
        dp[self._act_index] = np.maximum(self._p_act, 0.0)
        dp -= ev["p"]
        pterm = (ev["dle_dp"] + 0.5 * ev["d2le_dp2"] * dp) * dp
        if self._split:
            dLs = ev["dLs_dq"] @ dq
            le = ev["le"] + ev["dla_dLa"] * dL + ev["dla_dLs"] * dLs + pterm
            ls = ev["ls"] + ev["dls_dLa"] * dL + ev["dls_dLs"] * dLs + pterm
            T = (ev["tension"] + self._kint * (ev["dfa_dl"] * dL + ev["dfs_dl"] * dLs) / (self._kint + ev["dT_dl"])
                 + (ev["dT_dp"] + 0.5 * ev["d2T_dp2"] * dp) * dp)
        else:
            le = ev["le"] + ev["dle_dL"] * dL + pterm
            ls = le
            T = ev["tension"] + (ev["dT_dl"] * ev["dle_dL"]) * dL + (ev["dT_dp"] + 0.5 * ev["d2T_dp2"] * dp) * dp
        fs = sensor_force_fast(ls, self._sens_l0, self._wt * self._has_sen, self._terms)[0]
        return le, T, np.maximum(T - fs, 0.0) * self._has_act

    # --------------------------------------------------------------------------- outputs
    def actuator_lengths_m(self) -> np.ndarray:
        """Length of each actuator (m), ``actuator_names`` order (eq. 8.30)."""
        return self._outvec()[self._out_a].copy()

    def actuator_forces_n(self) -> np.ndarray:
        """Force of each actuator (N), ``actuator_names`` order."""
        return self._interfaces_now()[2][self._act_index]

    def interface_tensions_n(self) -> np.ndarray:
        """Tension through each interface (N), (skin, index) order."""
        return self._interfaces_now()[1]

    def sensor_lengths_m(self) -> np.ndarray:
        """Length of each sensor (m), ``sensor_names`` order (eq. 8.27; circumferential: sect. 7.4.1)."""
        out = self._outvec()[self._out_s].copy()
        if (out > self._max_seen).any():
            self._track_stretch(out)
        return out

    def _track_stretch(self, lengths) -> None:
        for s, l in zip(self._sensors, lengths):
            if l > s.max_length_m:
                s.set_length_m(l)
        self._max_seen = np.array([s.max_length_m for s in self._sensors])
        self._refresh_sensor_lengths()

    def sensor_capacitances_f(self) -> np.ndarray:
        """C = C0 l / l_init of each sensor (F). Kept until the robot moves: the boards read one at a time."""
        if self._caps is None:
            self._caps = self.sensor_lengths_m() * self._c_per_m
        return self._caps.copy()

    def sensor_skin(self, sensor: int) -> int:
        """Index of the skin (= segment) a sensor belongs to."""
        return int(self.sensor_names[sensor].split(".")[0][4:]) - 1

    def actuator_force_n(self, actuator: int, pressure_pa: float, length_m: float) -> float:
        """An actuator's own force law (eq. 8.5 or 8.6) at a pressure and length: what a load cell
        reads with the actuator held loose in a fixture (sect. 7.3.2)."""
        j = int(self._act_index[actuator])
        si, k = divmod(j, self._M)
        return float(self.params.skins[si].interfaces[k].actuator.force_n(pressure_pa, length_m))

    def check_loose_sensor_length(self, sensor: int, length_m: float) -> None:
        """Refuse a fixture length a sensor cannot be held at (not positive, or past 1.8 x its designed
        length, beyond the seed's largest characterisation stretch of 1.46 x)."""
        s = self._sensors[sensor]
        if not (0.0 < length_m <= 1.8 * s.params.initial_length_m):
            raise ValueError(f"{self.sensor_names[sensor]}: cannot hold a {s.params.initial_length_m * 1e3:.0f} mm "
                             f"sensor at {length_m * 1e3:.1f} mm (at most 1.8 x its length, "
                             f"{1.8 * s.params.initial_length_m * 1e3:.0f} mm: is the sweep meant for other sensors?)")

    def loose_sensor_capacitance_f(self, sensor: int, length_m: float) -> float:
        """Capacitance of a sensor held loose at a length (the Instron of sect. 7.3.1 / C.3.4); a stretch
        beyond any before grows its plastic set (eq. 8.8), which the skin then feels."""
        self.check_loose_sensor_length(sensor, length_m)
        s = self._sensors[sensor]
        if length_m > s.max_length_m:
            s.set_length_m(length_m)
            self._max_seen = np.array([x.max_length_m for x in self._sensors])
            self._refresh_sensor_lengths()
        return s.capacitance_f(length_m)

    def sensor(self, name: str) -> CapacitiveSensor:
        """The sensor object (its fabricated parameters and stretch history)."""
        return self._sensors[self.sensor_names.index(name)]

    def delta_skin_m(self) -> np.ndarray:
        """Per skin: mean unobserved circumferential stretch Delta_skin of its circumferential sensors."""
        if not self._circ:
            return np.zeros(self._S)
        _, d = self._circumferential_exact(self._current_q()[:, 2])
        return np.array([d[self._c_seg == i].mean() if np.any(self._c_seg == i) else 0.0 for i in range(self._S)])

    def segment_states(self) -> list[tuple[float, float, float, float]]:
        return [tuple(float(v) for v in row) for row in self._current_q()]

    def curvatures_xy_per_m(self) -> list[tuple[float, float]]:
        """(kappa_x, kappa_y) of each segment: (kappa_e1, kappa_e2), eq. 7.1's axes (see the layout)."""
        return [(float(r[0]), float(r[1])) for r in self._current_q()]

    def segment_transforms(self) -> list[np.ndarray]:
        """World pose of each segment's top (eqs. 8.14-8.15)."""
        out = []
        a = np.eye(4)
        for q, p in zip(self._current_q(), self.params.segments):
            a = a @ segment_transform(q, p)
            out.append(a)
        return out

    def tip_position_m(self) -> np.ndarray:
        """Centre of the top of the last end cap, in the base frame (m)."""
        return self.segment_transforms()[-1][:3, 3].copy()

    def axial_forces_n(self) -> np.ndarray:
        """Axial force on each segment (N, tension positive) at the evaluation of the loads the motion now
        follows (its state at most ``evaluation_interval_s`` ago, its pressures within that
        linearisation's range of the present ones)."""
        return self._ev["axial"].copy()

    def buckling(self, fraction: float = 1.0) -> list[tuple[int, float, float]]:
        """(segment index, compressive load N, Timoshenko buckling force N) of each segment whose
        compressive load exceeds `fraction` of the buckling force (eq. 8.31), at the evaluation of the
        loads the motion now follows (``axial_forces_n``)."""
        ev = self._ev
        memo = self._buckling_memo
        if memo[0] is not ev or memo[1] != fraction:  # the loads change only at an evaluation
            fb = self._fb
            self._buckling_memo = (ev, fraction, [(i, -f, fb[i]) for i, f in enumerate(ev["axial"]) if -f > fraction * fb[i]])
        return list(self._buckling_memo[2])

    def buckling_warnings(self) -> list[str]:
        """`buckling()` as one line per segment."""
        return [f"segment {i + 1} ({self.params.segments[i].material.name}): compressive load {load:.2f} N "
                f"exceeds the Timoshenko buckling force {limit:.2f} N (eq. 8.31)"
                for i, load, limit in self.buckling()]

    @property
    def settled(self) -> bool:
        return self._settled


# =============================================================================== presets
def _ch7_sensor(length_m=0.080, max_m=0.120) -> SensorParams:
    """Chapter-7 sensors: 80 mm gauge length (sect. 7.2.2), characterised in the skin up to 120 mm
    (sect. 7.3.1)."""
    return SensorParams(initial_length_m=length_m, max_prestretch_length_m=max_m)


def _ch8_sensor(length_m) -> SensorParams:
    """Chapter-8 sensors: 90 mm (pulled to 125 mm) or 60 mm (to 87.5 mm), appendix C.3.4."""
    return SensorParams(initial_length_m=length_m, max_prestretch_length_m=0.125 if length_m > 0.075 else 0.0875)


#: the actuator force laws a preset may use: eq. 8.6 (Tables C.2-C.3) or eq. 8.5
ACTUATOR_MODELS = ("polynomial", "chou-hannaford")
#: the vertical/circumferential sensor sets of the parallel skins (``preset_params``)
SENSOR_SETS = ("ch7", "ch8")


def _actuators(skin: str, model: str, rest: float):
    table = TABLE_C2 if skin.startswith("parallel") else TABLE_C3
    if model == "polynomial":
        return [PolynomialActuator(table[(skin, k)], rest) for k in range(1, 5)]
    if model == "chou-hannaford":
        return [ChouHannafordActuator(skin_mckibben_params(rest)) for _ in range(4)]
    raise ValueError(f"actuator model {model!r}: polynomial or chou-hannaford")


CH7_SKIN_KB_N_M2 = 0.0
"""K_b,subs (eq. 8.4a) of the chapter-7 two-layer skin; see ``preset_params``."""


_SPANDEX_LAYER_M = CircumferentialSensorSpec.radius_offset_m - SensorParams.thickness_m / 2.0
"""One spandex layer under a sensor: the circumferential sensor's 1.1 mm offset (chosen to give the
chapter-7 skin's measured r = 18.6 mm, sect. 7.4.1) less half the 2.0 mm sensor: 0.1 mm."""

CH7_SENSOR_OFFSET_M = 2.0 * _SPANDEX_LAYER_M + SensorParams.thickness_m / 2.0
"""Radius offset of the chapter-7 skin's vertical sensors (1.2 mm): they are in the top of its two
spandex layers (sect. 7.2.3), the circumferential ones in the bottom layer."""

CH7_ACTUATOR_OFFSET_M = (CH7_SENSOR_OFFSET_M + SensorParams.thickness_m / 2.0
                         + 0.5 * McKibben(skin_mckibben_params(0.120)).diameter_at_length_m(0.100))
"""Radius offset of the chapter-7 skin's McKibben axes (6.6 mm): "an actuator was ziptied in place
over each of the four vertical sensors" (sect. 7.2.3), so its axis lies the top of the sensor (1.2 +
1.0 mm) plus the braid's radius outside the segment. The braid (1/4" = 6.35 mm at its 120 mm rest
length, theta0 = pi/6, appendix C.1, C.3.3) held at the segment's 100 mm is 8.8 mm across (its
threads are inextensible: D = D0 sin(theta) / sin(theta0), cos(theta) = (l / L0) cos(theta0),
``plants.mckibben``); at the 91-95 mm it reaches when pressurised on a segment it is 9.2-9.5 mm, a
0.2-0.35 mm larger arm that is left out. Sect. 8.4.3's k_int was tuned with curves on the surface
(eq. 8.17), so the chapter-8 skins (``sensors="ch8"``, the twisting skins) keep that model."""


CH7_INTERFACE_STIFFNESS_N_M = INTERFACE_STIFFNESS_N_M
"""k_int (eq. 8.10) of the chapter-7 skin: sect. 8.4.3's 650 N/m, which the thesis tuned on parallel skin
1 of chapter 8, a single spandex layer. The chapter-7 skin is two layers ("the two layer approach
significantly increased the stiffness of the skin, so a single layer was used", sect. 8.4.1) snapped
together under every attachment (sect. 7.2.3), so two of 8.4.3's springs in parallel, 1300 N/m, is the
layer-count estimate; measured on the rig on 2026-12-15 (at 1300 N/m the 40 and 45 mm figures are the
host's procedure run on the plant directly) it was *not* adopted:

=================================  =============  =============  ==============
                                   650 N/m        1300 N/m       thesis
=================================  =============  =============  ==============
7.4.1, one actuator at 22 psi,     69, 107, 161   55, 83, 122    56, 82, 135
camera (35, 40, 45 mm DS)
7.4.2 learned DS, SS               65, 108        52, 83         65, 105
7.4.3 learned bottom, top          144, 66        109, 55        140, 55
7.4.2 generalized (Kb 60) vs       worse on SS,   better on SS,  worse on SS,
learned feedforward                better on DS   worse on DS    better on DS
=================================  =============  =============  ==============

No interface stiffness meets 7.4.1 and 7.4.2 together, because on this plant the point estimates of
eq. 7.2 rise with pressure for any k_int (why: tests/host/test_skin_fig_7_4.py): 7.4.1 wants the 22 psi
estimate at 0.86 of the learned 15-22 psi mean, the plant gives 1.05-1.06 with either spring. 650 N/m
keeps the learned figures and 7.4.2's orderings."""


def _parallel(skin: str, model: str, sensors: str) -> SkinParams:
    k1, k3 = TABLE_C1[skin]
    if sensors == "ch7":
        vs = [_ch7_sensor() for _ in range(4)]
        circ = [CircumferentialSensorSpec(_ch7_sensor(), tab_length_m=0.0275) for _ in range(2)]
        return parallel_skin(skin, _actuators(skin, model, 0.120), vs, circ, SubstrateParams(k1, k3),
                             sensor_radius_offset_m=CH7_SENSOR_OFFSET_M, actuator_radius_offset_m=CH7_ACTUATOR_OFFSET_M,
                             interface_stiffness_n_m=CH7_INTERFACE_STIFFNESS_N_M)
    vs = [_ch8_sensor(0.090) for _ in range(4)]
    circ = [CircumferentialSensorSpec(_ch8_sensor(0.060), tab_length_m=0.020) for _ in range(2)]
    return parallel_skin(skin, _actuators(skin, model, 0.120), vs, circ, SubstrateParams(k1, k3))


def _twisting(skin: str, model: str, length_m: float) -> SkinParams:
    k1, k3 = TABLE_C1[skin]
    ds = [_ch8_sensor(0.090) for _ in range(4)]
    circ = [CircumferentialSensorSpec(_ch8_sensor(0.060), tab_length_m=0.020) for _ in range(2)]
    return twisting_skin(skin, length_m, _actuators(skin, model, 0.140), ds, circ, SubstrateParams(k1, k3))


PRESETS = ("skin-1seg", "skin-2seg", "skin-twist")
SKIN_PRESETS = PRESETS


def preset_params(name: str, material: str = "dragonskin10", radius_m: float | None = None,
                  actuator_model: str = "polynomial", sensors: str | None = None,
                  skin_bending_stiffness_n_m2: float | None = None, **overrides) -> SkinRobotParams:
    """Parameters of a rig's robot.

    - ``skin-1seg``: the chapter-7 robot (sects. 7.2, 7.4): one segment (``material`` one of
      dragonskin10 / smoothsil935 / ecoflex0050, r = 17.5 mm, l = 100 mm), parallel skin 1: four
      120 mm McKibbens (Table C.2, parallel 1), four vertical sensors riding on them and two round
      the circumference (6 in all, sect. 7.2.3), 80 mm sensors (``sensors="ch7"``; ``"ch8"``: the
      90/60 mm sensors of appendix C.3.4), tabs c = 27.5 mm, substrate Table C.1 parallel 1.
    - ``skin-2seg``: sect. 7.4.3: Smooth-Sil 935 bottom (parallel skin 1) under Dragon Skin 10 Slow top
      (parallel skin 2): 8 actuators, 12 sensors.
    - ``skin-twist``: sects. 8.4-8.5.3: two EcoFlex 00-50 segments (r = 15 mm) with twisting skins 1 and
      2: 140 mm McKibbens (Table C.3), 90 mm diagonal and 60 mm circumferential sensors.

    ``skin_bending_stiffness_n_m2`` is K_b,subs (eq. 8.4a) added to every segment's E I."""
    kbs = CH7_SKIN_KB_N_M2 if skin_bending_stiffness_n_m2 is None else skin_bending_stiffness_n_m2
    if name == "skin-1seg":
        if material not in MATERIALS:
            raise ValueError(f"material {material!r}: one of {', '.join(MATERIALS)}")
        r = 0.0175 if radius_m is None else radius_m
        seg = SegmentParams(MATERIALS[material], r, 0.100, extra_bending_stiffness_n_m2=kbs)
        p = SkinRobotParams(f"skin-1seg[{material}]", (seg,), (_parallel("parallel1", actuator_model, sensors or "ch7"),))
    elif name == "skin-2seg":
        r = 0.0175 if radius_m is None else radius_m
        segs = (SegmentParams(MATERIALS["smoothsil935"], r, 0.100, extra_bending_stiffness_n_m2=kbs),
                SegmentParams(MATERIALS["dragonskin10"], r, 0.100, extra_bending_stiffness_n_m2=kbs))
        skins = (_parallel("parallel1", actuator_model, sensors or "ch7"),
                 _parallel("parallel2", actuator_model, sensors or "ch7"))
        p = SkinRobotParams("skin-2seg", segs, skins)
    elif name == "skin-twist":
        r = 0.015 if radius_m is None else radius_m
        segs = tuple(SegmentParams(MATERIALS["ecoflex0050"], r, 0.100, cap_length_m=0.015) for _ in range(2))
        skins = (_twisting("twisting1", actuator_model, 0.100), _twisting("twisting2", actuator_model, 0.100))
        p = SkinRobotParams("skin-twist", segs, skins)
    else:
        raise ValueError(f"unknown preset {name!r}: one of {', '.join(PRESETS)}")
    return replace(p, **overrides) if overrides else p


def build_robot(name: str, rng: np.random.Generator | None = None, **kw) -> SkinRobot:
    """``SkinRobot(preset_params(name, **kw), rng)``."""
    return SkinRobot(preset_params(name, **kw), rng=rng)
