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
length follows from the interface force balance (eqs. 8.10, 8.11, 8.27). The tension T_k acts on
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
  arc, which gives constant curvature the exact tip rotation of a linear beam. The own weight is
  lumped as a quarter of it at the top for the moment (exact to first order in kappa) and half of it
  for the axial force.

Equilibrium is q = q_pred(q). As the seed found (sect. 8.3.8), jumping to q_pred oscillates or
diverges from the neutral state (the actuator force falls steeply as the segment bends towards it);
small damped steps towards q_pred, with the interface force balance solved inside every step, settle.
Here those steps are physical time: the elastomer is a Kelvin-Voigt solid with retardation time
``tau`` (force = K (q - q_eq) + K tau dq/dt), so

    dq/dt = (q_pred(q) - q) / tau,

integrated with the exact exponential factor ``1 - exp(-h / tau)`` and substeps h <= 0.29 tau (the
relaxation factor stays <= 0.25; a mode whose load stiffens it by a ratio mu relaxes at (1 - mu)/tau,
stable for factor (1 - mu) < 2, and the stiffest load found, mu ~ -3, needs factor < 0.5).

tau = 70 ms (``SkinRobotParams.time_constant_s``): the seed's feedforward steps settle in 0.4 +- 0.5 s
(Table 7.2), of which the regulator's fill takes ~0.18 s (Table D.2); the remaining ~0.2 s is three
time constants of the structure. It is also of the order of the 100 mm silicone cylinder's first
bending period (~0.15-0.25 s with its caps), which the lossy elastomer overdamps.

``equilibrate()`` solves q = q_pred(q) directly: Newton's method on the residual with a finite-
difference Jacobian and a backtracking line search, warm-started from the current state, falling back
to the seed's small damped steps if Newton stalls. ``step(dt)`` with dt >= 6 tau equilibrates.

Speed: every step is one vectorised evaluation of all segments and interfaces (curve quadrature,
interface Newton warm-started from the previous lengths). A step whose pressures equal the last ones
and whose state has converged (|q_pred - q| below tolerance) costs nothing. Outputs (actuator and
sensor lengths, forces) are those of the evaluation at the start of the last step, i.e. they lag the
state by at most one step (<= 10 ms against tau = 70 ms).

Buckling (eq. 8.31) is checked against the compressive axial load of each segment and *reported*; the
plant does not buckle. (A skin's tension follows the surface, which is not an Euler load; the check is
the seed's design rule, sect. 8.2.)

Assumptions: quasi-static loads (no inertia), constant curvature and uniform twist per segment, rigid
caps, massless skin elements, the model's gravity direction fixed in the base frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .capacitive_sensor import CapacitiveSensor, SensorParams, fabricate
from .segment import MATERIALS, SegmentParams, segment_transform
from .skin_instruments import Camera, Ruler, TensileFixture
from .skin import (GL_NODES, GL_WEIGHTS, TABLE_C1, TABLE_C2, TABLE_C3, ChouHannafordActuator,
                   CircumferentialSensorSpec, PolynomialActuator, SkinParams, SubstrateParams,
                   balance_circumferential, balance_fast, balance_interfaces, curve_geometry, ogden_terms, parallel_skin, sensor_table,
                   skin_mckibben_params, twisting_skin)

__all__ = ["SkinRobotParams", "SkinRobot", "preset_params", "build_robot", "PRESETS", "SKIN_PRESETS", "Camera",
           "Ruler", "TensileFixture"]

PSI_PA = 6894.757293168


def _vers(theta: float) -> float:
    """(1 - cos theta) / theta, finite at 0."""
    if abs(theta) < 1e-4:
        return theta / 2.0 - theta**3 / 24.0
    return (1.0 - math.cos(theta)) / theta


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
    evaluation_interval_s: float = 0.010
    """Longest virtual time between two full evaluations of the loads while the robot moves (in
    between, the pressures act through the last evaluation's linearisation; see the module docstring)."""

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

    MAX_FACTOR = 0.25
    GRAVITY_REFRESH = np.array([0.05, 0.05, 5e-5, 5e-4])
    """State change (kappa m^-1, lambda, alpha rad) after which the weights' loads are recomputed while
    the robot moves (their moment then errs by < 7e-3 m^-1 of curvature); settled states and
    ``equilibrate`` always use loads of their own state."""
    TOL = np.array([1e-6, 1e-6, 1e-9, 1e-8])  # convergence of (kappa_e1, kappa_e2 m^-1, lambda, alpha rad)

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
        self._b0 = np.array([[i.beta0_rad_m for i in sk.interfaces] for sk in params.skins])
        self._b1 = np.array([[i.beta1_rad for i in sk.interfaces] for sk in params.skins])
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
        self._q = np.tile(np.array([0.0, 0.0, 1.0, 0.0]), (S, 1))
        self._p_itf = np.zeros(S * M)
        self._p_act = np.zeros(self.n_actuators)
        self._le = np.repeat(self._l, M) * 0.95
        self._ev = None
        self._out = None
        self._fs_prev = None
        self._grav = None
        self._grav_q = None
        self._eval_dt = params.evaluation_interval_s
        self._since_eval = 0.0
        self._settled = False
        self.equilibrate()

    # ---------------------------------------------------------------------------- inputs
    def set_pressures_pa(self, gauge_pa) -> None:
        """Gauge pressure of each actuator (Pa), in ``actuator_names`` order."""
        p = np.asarray(gauge_pa, dtype=float).reshape(-1)
        if p.shape[0] != self.n_actuators:
            raise ValueError(f"expected {self.n_actuators} pressures, got {p.shape[0]}")
        if np.array_equal(p, self._p_act):
            return
        self._p_act = p.copy()
        self._p_itf[self._act_index] = p
        self._out = None
        if self._settled:  # waking up: evaluate at once (a linearisation at rest may not see the change)
            self._since_eval = math.inf
        self._settled = False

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
            self._since_eval += dt_s
            return
        tau = self.params.time_constant_s
        if dt_s >= 6.0 * tau:
            self.equilibrate()
            return
        remaining = dt_s
        hmax = -tau * math.log1p(-self.MAX_FACTOR)
        while remaining > 1e-15:
            if self._ev is None or self._since_eval >= self._eval_dt - 1e-12:
                ev = self._evaluate(self._q)
                self._since_eval = 0.0
                if np.all(np.abs(ev["q_pred"] - self._q) <= self.TOL):
                    if self._grav is not None and np.any(self._grav_q != self._q):
                        self._grav = None  # settle only on loads of this very state
                        ev = self._evaluate(self._q)
                    if np.all(np.abs(ev["q_pred"] - self._q) <= self.TOL):
                        self._settled = True
                        self._out = None
                        return
            h = min(remaining, hmax, self._eval_dt - self._since_eval)
            a = -math.expm1(-h / tau)
            self._q = self._q + a * (self._q_pred_now() - self._q)
            self._since_eval += h
            remaining -= h
        self._out = None

    def _q_pred_now(self) -> np.ndarray:
        """q_pred at the current pressures: the last evaluation plus its pressure linearisation."""
        ev = self._ev
        dp = self._p_itf - ev["p"]
        if not dp.any():
            return ev["q_pred"]
        w = (ev["dT_dp"] * dp).reshape(self._S, self._M, 1)
        return ev["q_pred"] + (ev["infl"] * w).sum(axis=1)

    def equilibrate(self, max_iter: int = 40) -> None:
        """Solve q = q_pred(q) (damped Newton, finite-difference Jacobian, line search; falls back to
        small damped steps), warm-started from the current state."""
        S = self._S
        q = self._q.copy()
        scale = np.tile(np.array([1.0, 1.0, 100.0, 10.0]), S)  # residual weights: m^-1, -, rad
        tol = np.tile(self.TOL * 0.1, S)

        def res(qq):
            self._grav = None
            ev = self._evaluate(qq.reshape(S, 4))
            return (ev["q_pred"] - qq.reshape(S, 4)).reshape(-1), ev

        x = q.reshape(-1).copy()
        r, ev = res(x)
        ok = False
        for _ in range(max_iter):
            if np.all(np.abs(r) <= tol):
                ok = True
                break
            n = x.size
            J = np.empty((n, n))
            le0 = self._le.copy()
            fs0 = self._fs_prev
            for j in range(n):
                hj = 1e-6 if j % 4 != 2 else 1e-8
                xp = x.copy()
                xp[j] += hj
                rp, _ = res(xp)
                self._le, self._fs_prev = le0.copy(), fs0
                J[:, j] = (rp - r) / hj
            try:
                dx = np.linalg.solve(J, -r)
            except np.linalg.LinAlgError:
                break
            f0 = np.linalg.norm(r * scale)
            t = 1.0
            improved = False
            while t > 1e-4:
                xn = x + t * dx
                xn[2::4] = np.clip(xn[2::4], 0.5, 1.5)
                rn, evn = res(xn)
                if np.linalg.norm(rn * scale) < (1.0 - 1e-4 * t) * f0:
                    x, r, ev = xn, rn, evn
                    improved = True
                    break
                self._le, self._fs_prev = le0.copy(), fs0
                t *= 0.5
            if not improved:
                break
        if not ok:  # the seed's small damped steps
            for _ in range(20000):
                x = x + 0.1 * r
                r, ev = res(x)
                if np.all(np.abs(r) <= tol):
                    ok = True
                    break
            if not ok:
                raise RuntimeError(f"{self.params.name}: equilibrium did not converge (residual {np.abs(r).max():.3g})")
        self._q = x.reshape(S, 4)
        self._evaluate(self._q)
        self._since_eval = 0.0
        self._settled = True
        self._out = None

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
        self._ev = None
        self._out = None
        self._settled = False

    def _evaluate(self, q: np.ndarray) -> dict:
        """Loads and predicted state at a state (eqs. 8.19-8.27), at the current pressures, with the
        derivatives of the tensions and lengths in the pressures."""
        S, M = self._S, self._M
        k1, k2, lam, alpha = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
        kappa = np.hypot(k1, k2)
        phi = np.arctan2(k2, k1)
        lengths, off, tang, Th = curve_geometry(kappa, phi, lam, alpha, self._l, self._rho, self._b0, self._b1)
        p = self._p_itf
        a0, a1, a2 = self._quadratic(p)
        lstar = np.where(a2 > 0, -a1 / (2.0 * np.where(a2 > 0, a2, 1.0)), -np.inf)
        le, T, dT, fa, fs, ok = balance_fast(lengths.reshape(-1), self._ikint, a0, a1, a2, self._inv_l0,
                                             self._wt23, self._stable, self._le, self._fs_prev, lstar=lstar)
        if not ok:  # safeguarded general solve
            le, T, dT, fa, fs = balance_interfaces(lengths.reshape(-1), self._kint, p, self._poly, self._has_act,
                                                   self._sens_l0, self._wt, self._has_sen, le, self._terms, self._ch)
        self._le = le
        self._fs_prev = fs
        # unit-tension loads on the top cap in top-section axes (d, b, t): F = -t, M = off x F
        ud, ub = off[..., 0], off[..., 1]
        tx, ty, tz = tang[..., 0], tang[..., 1], tang[..., 2]
        mu_d, mu_b, mu_t = -ub * tz, ud * tz, -(ud * ty - ub * tx)
        Tm = T.reshape(S, M)
        Md = (Tm * mu_d).sum(axis=1)
        Mb = (Tm * mu_b).sum(axis=1)
        Mt = (Tm * mu_t).sum(axis=1)
        Ft = -(Tm * tz).sum(axis=1)
        # substrate, eq. 8.3c (fabric does not push)
        Ft = Ft - self._k3 * np.maximum(0.0, lam * self._l - self._lsub)
        if self._has_gravity:
            if self._grav is None or np.any(np.abs(q - self._grav_q) > self.GRAVITY_REFRESH):
                self._grav = self._gravity(kappa, phi, lam, alpha, Th)
                self._grav_q = q.copy()
            Mg, Fg = self._grav
            Md = Md + Mg[:, 0]
            Mb = Mb + Mg[:, 1]
            Mt = Mt + Mg[:, 2]
            Ft = Ft + Fg
        cp, sp = np.cos(phi), np.sin(phi)
        ikb = 1.0 / self._kb
        qp = np.empty_like(q)
        qp[:, 0] = (Mb * cp + Md * sp) * ikb
        qp[:, 1] = (Mb * sp - Md * cp) * ikb
        qp[:, 2] = 1.0 + Ft / self._ka
        qp[:, 3] = self._l * Mt / self._kt
        # pressure linearisation (between evaluations): dF/dp at fixed length, then through the spring
        dfdp = self._dforce_dp(le, fa)
        den = 1.0 / (self._kint + dT)
        infl = np.empty((S, M, 4))
        ikb2 = ikb[:, None]
        infl[..., 0] = (mu_b * cp[:, None] + mu_d * sp[:, None]) * ikb2
        infl[..., 1] = (mu_b * sp[:, None] - mu_d * cp[:, None]) * ikb2
        infl[..., 2] = -tz / self._ka[:, None]
        infl[..., 3] = (self._l / self._kt)[:, None] * mu_t
        if self._circ:
            lh, dlh = self._circumferential_table(lam)
        else:
            lh = dlh = None
        ev = {"lh": lh, "dlh": dlh, "q_pred": qp, "le": le, "tension": T, "f_act": fa, "f_sen": fs, "paths": lengths.reshape(-1),
              "axial": Ft, "p": p.copy(), "dT_dp": dfdp * self._kint * den, "dle_dp": -dfdp * den,
              "dfa_dp": dfdp, "dfa_dl": None, "lam": lam.copy(), "infl": infl}
        self._ev = ev
        self._out = None
        return ev

    def _quadratic(self, p):
        """Actuator force as a0 + a1 l + a2 l^2 at the current pressures (eq. 8.6; eq. 8.5 is
        A p (3 c l^2 / L0^2 - 1)); zero rows for interfaces without an actuator."""
        p = np.maximum(p, 0.0)
        c = self._poly
        a0 = (c[:, 0] + c[:, 1] * p) * self._has_act
        a1 = (c[:, 2] + c[:, 3] * p) * self._has_act
        a2 = c[:, 4] * self._has_act
        if self._ch is not None:
            use = ~np.isnan(self._ch[:, 0])
            A, cc, L0 = (np.where(use, self._ch[:, k], 1.0) for k in range(3))
            a0 = np.where(use, -A * p, a0)
            a1 = np.where(use, 0.0, a1)
            a2 = np.where(use, 3.0 * A * cc * p / (L0 * L0), a2)
        return a0, a1, a2

    def _dforce_dp(self, le, fa):
        pos = fa > 0.0
        c = self._poly
        p = np.maximum(self._p_itf, 0.0)
        lstar = np.where(c[:, 4] > 0, -(c[:, 2] + c[:, 3] * p) / (2.0 * np.where(c[:, 4] > 0, c[:, 4], 1.0)), -np.inf)
        d = c[:, 1] + c[:, 3] * np.maximum(le, lstar)  # envelope: at l < l*, dF(l*)/dp = c1 + c3 l*
        if self._ch is not None:
            use = ~np.isnan(self._ch[:, 0])
            x = le / np.where(use, self._ch[:, 2], 1.0)
            d = np.where(use, self._ch[:, 0] * (3.0 * self._ch[:, 1] * x * x - 1.0), d)
        return np.where(pos, d, 0.0)

    def _gravity(self, kappa, phi, lam, alpha, Th):
        """Mean moments (top-section axes) and axial forces of the weights above each section (eqs.
        8.21-8.24): caps and segments above as point loads, the own weight lumped (module docstring).
        Scalar arithmetic: the stack is short and the vectors are 3-long."""
        S = self._S
        sig = lam * self._l
        thn = (kappa * sig)[:, None] * GL_NODES[None, :]
        An = (sig[:, None] * GL_NODES) * (thn / 2) * np.sinc(thn / 2 / np.pi) ** 2
        Bn = (sig[:, None] * GL_NODES) * np.sinc(thn / np.pi)
        ang = phi[:, None] + alpha[:, None] * GL_NODES
        cen_l = np.stack(((An * np.cos(ang)) @ GL_WEIGHTS, (An * np.sin(ang)) @ GL_WEIGHTS, Bn @ GL_WEIGHTS), axis=1).tolist()
        gx, gy, gz = (float(v) for v in self._gvec)
        R = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))  # rows
        o = (0.0, 0.0, 0.0)
        frames, pts = [], []

        def mv(R, v):
            return (R[0][0] * v[0] + R[0][1] * v[1] + R[0][2] * v[2], R[1][0] * v[0] + R[1][1] * v[1] + R[1][2] * v[2],
                    R[2][0] * v[0] + R[2][1] * v[1] + R[2][2] * v[2])

        def mm(A, B):
            return tuple(tuple(A[i][0] * B[0][j] + A[i][1] * B[1][j] + A[i][2] * B[2][j] for j in range(3)) for i in range(3))

        for i in range(S):
            th, l_ = float(Th[i]), float(sig[i])
            cT, sT = math.cos(th), math.sin(th)
            A = l_ * float(_vers(th))
            Bv = l_ * float(np.sinc(th / math.pi))
            ps = float(phi[i] + alpha[i])
            c, s_ = math.cos(ps), math.sin(ps)
            cap = float(self._caplen[i])
            ez = (R[0][2], R[1][2], R[2][2])
            o1 = (o[0] + ez[0] * cap, o[1] + ez[1] * cap, o[2] + ez[2] * cap)
            axes_l = ((cT * c, -s_, sT * c), (cT * s_, c, sT * s_), (-sT, 0.0, cT))
            ax = mm(R, axes_l)
            tl = mv(R, (A * c, A * s_, Bv))
            tip = (o1[0] + tl[0], o1[1] + tl[1], o1[2] + tl[2])
            cl = mv(R, cen_l[i])
            cen = (o1[0] + cl[0], o1[1] + cl[1], o1[2] + cl[2])
            t = (ax[0][2], ax[1][2], ax[2][2])
            top = (tip[0] + t[0] * cap / 2, tip[1] + t[1] * cap / 2, tip[2] + t[2] * cap / 2)
            bot = (o1[0] - ez[0] * cap / 2, o1[1] - ez[1] * cap / 2, o1[2] - ez[2] * cap / 2)
            pts.append((bot, cen, top))
            frames.append((ax, tip, cen))
            o = (tip[0] + t[0] * cap, tip[1] + t[1] * cap, tip[2] + t[2] * cap)
            cp_, sp_ = math.cos(float(phi[i])), math.sin(float(phi[i]))
            R = mm(ax, ((cp_, sp_, 0.0), (-sp_, cp_, 0.0), (0.0, 0.0, 1.0)))
        Mg = np.empty((S, 3))
        Fg = np.empty(S)
        m_ab = 0.0
        mx = [0.0, 0.0, 0.0]
        mcap, mel = self._mcap.tolist(), self._mel.tolist()
        for i in range(S - 1, -1, -1):
            ax, tip, cen = frames[i]
            if i + 1 < S:
                b1, c1, _ = pts[i + 1]
                m_ab += mcap[i + 1] + mel[i + 1]
                for k in range(3):
                    mx[k] += mcap[i + 1] * b1[k] + mel[i + 1] * c1[k]
            top = pts[i][2]
            m_ab += mcap[i]
            for k in range(3):
                mx[k] += mcap[i] * top[k]
            q4 = mel[i] / 4.0
            r = [mx[k] - cen[k] * m_ab + (tip[k] - cen[k]) * q4 for k in range(3)]
            mom = (r[1] * gz - r[2] * gy, r[2] * gx - r[0] * gz, r[0] * gy - r[1] * gx)
            for k in range(3):  # resolve along the top axes (columns of ax)
                Mg[i, k] = ax[0][k] * mom[0] + ax[1][k] * mom[1] + ax[2][k] * mom[2]
            Fg[i] = (ax[0][2] * gx + ax[1][2] * gy + ax[2][2] * gz) * (m_ab + mel[i] / 2.0)
        return Mg, Fg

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

    def _circumferential(self, lam_per_segment):
        """(l_h, Delta_skin) of the circumferential sensors at a lambda per segment."""
        lh, _ = self._circumferential_table(lam_per_segment)
        lam = lam_per_segment[self._c_seg]
        loop = 2.0 * math.pi * self._c_r * lam ** (-self._c_nu)
        return lh, loop - self._c_tab - lh

    def _outputs(self) -> dict:
        """Interface lengths and forces at the current pressures (last evaluation + linearisation)."""
        if self._ev is None:
            self._evaluate(self._q)
        if self._out is None:
            ev = self._ev
            dp = self._p_itf - ev["p"]
            le = ev["le"] + ev["dle_dp"] * dp
            fa = np.maximum(0.0, ev["f_act"] + ev["dfa_dp"] * dp)
            t = ev["tension"] + ev["dT_dp"] * dp
            self._out = {"le": le, "f_act": fa, "tension": t}
        return self._out

    # --------------------------------------------------------------------------- outputs
    def actuator_lengths_m(self) -> np.ndarray:
        """Length of each actuator (m), ``actuator_names`` order (eq. 8.30)."""
        return self._outputs()["le"][self._act_index]

    def actuator_forces_n(self) -> np.ndarray:
        """Force of each actuator (N), ``actuator_names`` order."""
        return self._outputs()["f_act"][self._act_index]

    def interface_tensions_n(self) -> np.ndarray:
        """Tension through each interface (N), (skin, index) order."""
        return self._outputs()["tension"].copy()

    def sensor_lengths_m(self) -> np.ndarray:
        """Length of each sensor (m), ``sensor_names`` order (eq. 8.27; circumferential: sect. 7.4.1)."""
        le = self._outputs()["le"]
        out = np.empty(self.n_sensors)
        out[self._sel_itf] = le[self._sens_itf[self._sel_itf]]
        if self._circ:
            ev = self._ev
            out[self._circ_n] = ev["lh"] + ev["dlh"] * (self._q[self._c_seg, 2] - ev["lam"][self._c_seg])
        if np.any(out > self._max_seen):
            self._track_stretch(out)
        return out

    def _track_stretch(self, lengths) -> None:
        for s, l in zip(self._sensors, lengths):
            if l > s.max_length_m:
                s.set_length_m(l)
        self._max_seen = np.array([s.max_length_m for s in self._sensors])
        self._refresh_sensor_lengths()

    def sensor_capacitances_f(self) -> np.ndarray:
        """C = C0 l / l_init of each sensor (F)."""
        return self.sensor_lengths_m() * self._c_per_m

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
                             f"sensor at {length_m * 1e3:.1f} mm")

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
        _, d = self._circumferential_exact(self._q[:, 2])
        return np.array([d[self._c_seg == i].mean() if np.any(self._c_seg == i) else 0.0 for i in range(self._S)])

    def segment_states(self) -> list[tuple[float, float, float, float]]:
        return [tuple(float(v) for v in row) for row in self._q]

    def curvatures_xy_per_m(self) -> list[tuple[float, float]]:
        """(kappa_x, kappa_y) of each segment: (kappa_e1, kappa_e2), eq. 7.1's axes (see the layout)."""
        return [(float(r[0]), float(r[1])) for r in self._q]

    def segment_transforms(self) -> list[np.ndarray]:
        """World pose of each segment's top (eqs. 8.14-8.15)."""
        out = []
        a = np.eye(4)
        for q, p in zip(self._q, self.params.segments):
            a = a @ segment_transform(q, p)
            out.append(a)
        return out

    def tip_position_m(self) -> np.ndarray:
        """Centre of the top of the last end cap, in the base frame (m)."""
        return self.segment_transforms()[-1][:3, 3].copy()

    def axial_forces_n(self) -> np.ndarray:
        """Axial force on each segment (N, tension positive) at the current state."""
        if self._ev is None:
            self._evaluate(self._q)
        return self._ev["axial"].copy()

    def buckling_warnings(self) -> list[str]:
        """Segments whose compressive load exceeds the Timoshenko buckling force (eq. 8.31)."""
        out = []
        if self._ev is None:
            self._evaluate(self._q)
        for i, f in enumerate(self._ev["axial"]):
            if -f > self._fb[i]:
                out.append(f"segment {i + 1} ({self.params.segments[i].material.name}): compressive load "
                           f"{-f:.2f} N exceeds the Timoshenko buckling force {self._fb[i]:.2f} N (eq. 8.31)")
        return out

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


def _actuators(skin: str, model: str, rest: float):
    table = TABLE_C2 if skin.startswith("parallel") else TABLE_C3
    if model == "polynomial":
        return [PolynomialActuator(table[(skin, k)], rest) for k in range(1, 5)]
    if model == "chou-hannaford":
        return [ChouHannafordActuator(skin_mckibben_params(rest)) for _ in range(4)]
    raise ValueError(f"actuator model {model!r}: polynomial or chou-hannaford")


CH7_SKIN_KB_N_M2 = 0.0
"""K_b,subs (eq. 8.4a) of the chapter-7 two-layer skin; see ``preset_params``."""


def _parallel(skin: str, model: str, sensors: str) -> SkinParams:
    k1, k3 = TABLE_C1[skin]
    if sensors == "ch7":
        vs = [_ch7_sensor() for _ in range(4)]
        circ = [CircumferentialSensorSpec(_ch7_sensor(), tab_length_m=0.0275) for _ in range(2)]
    else:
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
