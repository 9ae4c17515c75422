"""A robotic skin on a cylindrical segment: interfaces on space curves, McKibben actuators,
capacitive sensors, the spandex substrate and the skin-structure interface springs (seed sect. 8.1.1,
8.1.3, appendix C).

Interfaces (sect. 8.3.3): each holds an actuator, a sensor or an actuator-sensor pair, attached to
the segment's end caps along a space curve on the cylinder (eqs. 8.16-8.18)::

    R(s) = (rho cos(beta0 s + beta1), rho sin(beta0 s + beta1), s),   s in [0, l_cyl]

``beta0 = 0`` is the parallel skin of Fig. 8.11a, ``beta0 != 0`` the diagonals of the twisting skin
(Fig. 8.11b). The deformed curve (eq. 8.25) is the image of the curve's material points under the
segment's deformation evaluated *at each s*: the arc of eq. 8.13 up to ``lambda s`` followed by the
turn ``alpha s / l_cyl`` about the original axis (eq. 8.25 read with the transform of the part of the
cylinder below s; at s = l_cyl it is eq. 8.13 itself), so a helix stays a helix under twist. Its
length is eq. 8.26 (Gauss-Legendre quadrature, ``N_QUAD`` nodes: exact to 1e-9 for these smooth
curves) and the force direction is the tangent at the top (eq. 8.20).

Interface spring (eqs. 8.10, 8.11, 8.27): the actuator and sensor of a pair share one length (they are
zip-tied together, sect. 7.2.3) and sit in series with a linear spring ``k_int`` (650 N/m, tuned in
sect. 8.4.3), so with the path length ``L``::

    l_e + (F_act(p, l_e) + F_sen(l_e)) / k_int = L            (solved for l_e by safeguarded Newton)

An actuator may lie on a curve of its own, outside its sensor's (``actuator_radius_offset_m``: a
McKibben zip-tied over its sensor has its axis a sensor thickness and a braid radius further out). The
two still share the attachment points and so the interface's stretch, but each follows its own curve:
``l_act + (F_act(l_act) + F_sen(l_act + d)) / k_int = L_act``, ``l_sen = l_act + d``, d = L_sen - L_act,
and each pulls along its own curve's end tangent (eq. 8.20) at its own arm.

Actuators: the per-actuator polynomial (eq. 8.6, Tables C.2-C.3; force in N with p in Pa and l in m),
or Chou-Hannaford (eq. 8.5) through ``plants.mckibben`` with the skin's geometry (1/4" braid, D =
6.35 mm, theta0 = pi/6, appendix C.1). Neither can push: negative forces are zero.

Substrate (eq. 8.3, Table C.1): springs k1 (circumferential, e1) and k3 (axial, e3). The seed's skins
were designed so that the substrate is not strained on the segment (sect. 8.1.1); the axial spring
acts only when the segment is stretched beyond its length (eq. 8.3c, fabric does not push), and the
circumferential spring is the unobserved stretch Delta_skin in series with a circumferential sensor
(sect. 7.4.1, eq. 7.4): ``l_h + c + F_sen(l_h) / k1 = 2 pi r_h``, ``r_h = (r + offset) lambda^-nu``.

Assumptions: interfaces attached at the end caps (l_start = 0, l_end = l_cyl, as the seed's skins),
no friction between skin and segment, the hoop pressure of eq. 8.2 neglected on the incompressible
elastomer (sect. 8.1.1), massless skin elements, quasi-static forces.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .capacitive_sensor import SensorParams
from .mckibben import McKibben, McKibbenParams

__all__ = [
    "N_QUAD", "INTERFACE_STIFFNESS_N_M", "PolynomialActuator", "ChouHannafordActuator", "InterfaceSpec",
    "SubstrateParams", "CircumferentialSensorSpec", "SkinParams", "TABLE_C2", "TABLE_C3", "TABLE_C1",
    "curve_geometry", "balance_interfaces", "ogden_terms", "sensor_force_fast", "balance_fast", "sensor_table", "balance_circumferential", "parallel_skin", "twisting_skin",
    "skin_mckibben_params",
]

N_QUAD = 6
"""Gauss-Legendre nodes for the curve lengths of eq. 8.26 (the integrands are smooth trigonometric
functions of low order along the segment: 6 nodes integrate them to ~1e-8 of their length)."""

INTERFACE_STIFFNESS_N_M = 650.0
"""k_int of eq. 8.10, tuned to Fig. 8.12 on Dragon Skin 10 Slow with parallel skin 1 (sect. 8.4.3)."""

_GL_X, _GL_W = np.polynomial.legendre.leggauss(N_QUAD)
GL_NODES = 0.5 * (_GL_X + 1.0)
"""Quadrature nodes on [0, 1]."""
GL_WEIGHTS = 0.5 * _GL_W
"""Quadrature weights on [0, 1] (sum 1)."""

# ------------------------------------------------------------------------------------ data
TABLE_C2 = {  # 120 mm actuators, eq. 8.6: (c0 N, c1 N/Pa, c2 N/m, c3 N/(Pa m), c4 N/m^2)
    ("parallel1", 1): (204.0, -6.97e-4, -4.25e3, 8.19e-3, 2.15e4),
    ("parallel1", 2): (185.0, -7.44e-4, -3.74e3, 8.51e-3, 1.84e4),
    ("parallel1", 3): (228.0, -7.42e-4, -4.66e3, 8.59e-3, 2.33e4),
    ("parallel1", 4): (196.0, -7.51e-4, -4.01e3, 8.53e-3, 2.00e4),
    ("parallel2", 1): (231.0, -7.69e-4, -4.67e3, 8.84e-3, 2.29e4),
    ("parallel2", 2): (212.0, -7.01e-4, -4.39e3, 8.23e-3, 2.22e4),
    ("parallel2", 3): (232.0, -7.26e-4, -4.80e3, 8.40e-3, 2.42e4),
    ("parallel2", 4): (217.0, -7.56e-4, -4.32e3, 8.51e-3, 2.10e4),
}
"""Seed Table C.2 (parallel skins 1 and 2)."""

TABLE_C3 = {  # 140 mm actuators, eq. 8.6
    ("twisting1", 1): (185.0, -6.44e-4, -3.28e3, 6.44e-3, 1.43e4),
    ("twisting1", 2): (169.0, -6.66e-4, -2.99e3, 6.62e-3, 1.30e4),
    ("twisting1", 3): (184.0, -6.97e-4, -3.17e3, 6.97e-3, 1.33e4),
    ("twisting1", 4): (194.0, -6.57e-4, -3.40e3, 6.50e-3, 1.46e4),
    ("twisting2", 1): (126.0, -6.44e-4, -2.29e3, 6.64e-3, 9.94e3),
    ("twisting2", 2): (141.0, -5.60e-4, -2.69e3, 5.82e-3, 1.24e4),
    ("twisting2", 3): (166.0, -6.77e-4, -2.95e3, 6.87e-3, 1.27e4),
    ("twisting2", 4): (192.0, -6.83e-4, -3.47e3, 7.04e-3, 1.52e4),
}
"""Seed Table C.3 (twisting skins 1 and 2)."""

TABLE_C1 = {  # (k1 circumferential N/m, k3 axial N/m)
    "parallel1": (210.0, 130.0),
    "parallel2": (220.0, 150.0),
    "twisting1": (190.0, 150.0),  # k3 is not legible in the seed's table: 150 N/m, between the others
    "twisting2": (220.0, 160.0),
}
"""Seed Table C.1: substrate spring constants of eq. 8.3."""


def skin_mckibben_params(rest_length_m: float = 0.120) -> McKibbenParams:
    """The skins' McKibben for ``plants.mckibben`` (the regulators' chambers): 1/4" braid (D = 6.35 mm),
    theta0 = pi/6 (appendix C.1), 120 mm (parallel) or 140 mm (twisting) long (appendix C.3.3)."""
    return McKibbenParams(rest_length_m=rest_length_m, rest_diameter_m=0.00635,
                          rest_braid_angle_rad=math.pi / 6)


@dataclass(frozen=True)
class PolynomialActuator:
    """eq. 8.6: F = c0 + c1 p + c2 l + c3 p l + c4 l^2 (N; p gauge Pa, l m), clipped at zero.

    The fit is a parabola in l; below its vertex l* = -(c2 + c3 p) / (2 c4) it would make the force
    *rise* as the actuator shortens (at p = 0 it reaches c0 ~ 200 N at zero length), outside the 80-120
    mm (90-140 mm) range it was fitted on (appendix C.3.3). A McKibben's force falls as it contracts,
    so below l* the force is held at its value there (which is at or below zero in practice)."""

    coefficients: tuple[float, float, float, float, float]
    rest_length_m: float = 0.120
    """Unpressurised length (120 mm parallel, 140 mm twisting, appendix C.3.3)."""

    def force_n(self, p_pa, l_m):
        c0, c1, c2, c3, c4 = self.coefficients
        p = np.maximum(np.asarray(p_pa, dtype=float), 0.0)
        l = np.asarray(l_m, dtype=float)
        if c4 > 0:
            l = np.maximum(l, -(c2 + c3 * p) / (2.0 * c4))
        f = c0 + c1 * p + c2 * l + c3 * p * l + c4 * l * l
        return np.maximum(f, 0.0)


@dataclass(frozen=True)
class ChouHannafordActuator:
    """eq. 8.5 through ``plants.mckibben.McKibben.force_n`` (clipped at zero, p < 0 taken as 0)."""

    mckibben: McKibbenParams = field(default_factory=skin_mckibben_params)

    @property
    def rest_length_m(self) -> float:
        return self.mckibben.rest_length_m

    def constants(self) -> tuple[float, float]:
        """(A, c) with F = A p (3 c x^2 - 1), x = l / L0, as ``McKibben`` defines them."""
        m = McKibben(self.mckibben)
        return m.area_m2, m.cos2

    def force_n(self, p_pa, l_m):
        a, c = self.constants()
        x = np.asarray(l_m, dtype=float) / self.mckibben.rest_length_m
        return np.maximum(a * np.maximum(np.asarray(p_pa, dtype=float), 0.0) * (3.0 * c * x * x - 1.0), 0.0)


@dataclass(frozen=True)
class InterfaceSpec:
    """One interface (sect. 8.3.3): placement (eq. 8.17-8.18) and what it holds."""

    beta0_rad_m: float
    """Angular rate of the curve along the axis (0: parallel)."""
    beta1_rad: float
    """Angle of the curve at the bottom (s = 0)."""
    actuator: PolynomialActuator | ChouHannafordActuator | None = None
    sensor: SensorParams | None = None
    radius_offset_m: float = 0.0
    """The curve's radius is the segment's plus this (the seed puts curves on the surface: 0). The
    sensor's curve, and the actuator's unless ``actuator_radius_offset_m`` says otherwise."""
    actuator_radius_offset_m: float | None = None
    """The actuator's axis lies on its own curve of radius segment's plus this (None: on the pair's
    curve). A McKibben zip-tied over its sensor (sect. 7.2.3) has its axis a sensor thickness and a
    braid radius outside the sensor's centreline; the two share the interface spring (eq. 8.11: one
    stretch l_int = (F_act + F_sen) / k_int at the common attachment points) but not a length:
    l_act = L_act - l_int, l_sen = L_sen - l_int, with L the two curves' lengths (eq. 8.26)."""
    stiffness_n_m: float = INTERFACE_STIFFNESS_N_M
    """k_int (eq. 8.10)."""

    def __post_init__(self) -> None:
        if self.actuator is None and self.sensor is None:
            raise ValueError("an interface holds an actuator, a sensor or both")
        if self.stiffness_n_m <= 0:
            raise ValueError("interface stiffness must be positive")
        if self.actuator_radius_offset_m is not None and self.actuator is None:
            raise ValueError("an actuator radius offset needs an actuator")

    @property
    def actuator_offset_m(self) -> float:
        """Radius offset of the actuator's curve (that of the pair's curve unless set)."""
        return self.radius_offset_m if self.actuator_radius_offset_m is None else self.actuator_radius_offset_m


@dataclass(frozen=True)
class SubstrateParams:
    """Spandex substrate (eq. 8.3, Table C.1)."""

    k1_n_m: float = 210.0
    """Circumferential spring (e1)."""
    k3_n_m: float = 130.0
    """Axial spring (e3)."""
    natural_axial_length_m: float | None = None
    """Axial length at which the substrate is unstrained; None: the segment's length (sect. 8.1.1:
    the skins were designed so the substrate is not strained)."""


@dataclass(frozen=True)
class CircumferentialSensorSpec:
    """A sensor round the circumference (sects. 7.2.3, 8.4.1): inextensible tabs of length c
    (eq. 7.4) and the unobserved spandex stretch in series with it."""

    sensor: SensorParams
    tab_length_m: float = 0.0275
    """c of eq. 7.4: 27.5 mm of polystyrene tabs (sect. 7.4.1)."""
    radius_offset_m: float = 0.0011
    """The sensor's centreline lies outside the segment surface by this much. Chosen 1.1 mm: the
    chapter-7 skin measured r = 18.6 mm on a 17.5 mm segment (sect. 7.4.1)."""


@dataclass(frozen=True)
class SkinParams:
    """A skin: its interfaces, circumferential sensors and substrate."""

    name: str
    interfaces: tuple[InterfaceSpec, ...]
    circumferential: tuple[CircumferentialSensorSpec, ...] = ()
    substrate: SubstrateParams = field(default_factory=SubstrateParams)
    kb_subs_a0_n_m: float = 0.0
    """a0 of eq. 8.4b (N m^2 per m of circumferential substrate strain Delta_1)."""
    kb_subs_a1_n_m: float = 0.0
    """a1 of eq. 8.4b (N m^2 per m of axial substrate strain Delta_3)."""


# --------------------------------------------------------------------------------- geometry
_NODES_TOP = np.append(GL_NODES, 1.0)


def curve_geometry(kappa, phi, lam, alpha, length, rho, beta0, beta1, nodes=GL_NODES, winds=None):
    """Deformed curves of interfaces (vectorised). Shapes: segment arrays (S,), interface arrays
    (S, M). Returns (lengths (S, M), end offset (S, M, 3), end tangent (S, M, 3), Theta (S,)) with the
    vectors in the *tip basis rotated back by the bend*: components along (d_tip, b_tip, t_tip), the
    top section's axes (d: towards the bend, b: bending axis, t: the axis), offset measured from the
    top's centre. ``nodes`` are fractions of the length on [0, 1] (the last is the top, s = l).

    The arc's (1 - cos theta) / kappa and sin theta / kappa are taken as 2 sin^2(theta/2) / kappa' and
    sin theta / kappa' with theta = kappa' sigma, kappa' = kappa + 1e-300: the same numbers for any
    kappa > 1e-290, and the straight segment's limits (0 and sigma) at kappa = 0, with no cancellation
    at small curvature. ``winds``: whether any beta0 is non-zero, if the caller knows (saves a test)."""
    ks = (np.asarray(kappa, float) + 1e-300)[:, None, None]
    phi_ = np.asarray(phi, float)[:, None, None]
    lam_ = np.asarray(lam, float)[:, None, None]
    l_ = np.asarray(length, float)[:, None, None]
    a = np.asarray(alpha, float)[:, None, None] / l_
    s0 = l_ * (_NODES_TOP if nodes is GL_NODES else np.append(nodes, 1.0))  # (S,1,Q+1)
    th = ks * (lam_ * s0)
    ct, st = np.cos(th), np.sin(th)
    sh = np.sin(0.5 * th)
    A = (2.0 / ks) * sh * sh  # (1 - cos th) / kappa
    rho_ = rho[:, :, None]
    winds = bool(beta0.any()) if winds is None else winds
    b0 = beta0[:, :, None]
    psi = beta1[:, :, None] - phi_
    if winds:
        psi = psi + b0 * s0
    cps, sps = np.cos(psi), np.sin(psi)  # (S, M, Q+1), or (S, M, 1) on a parallel skin
    ud = rho_ * cps
    ub = rho_ * sps
    f = lam_ - (lam_ * ks) * ud
    if winds:
        w = rho_ * b0
        wsps = w * sps
        dd = f * st - wsps * ct - a * ub
        db = w * cps + a * (A + ud * ct)
        d3 = f * ct + wsps * st
    else:  # a parallel skin: the curves do not wind (eq. 8.17 with beta0 = 0)
        dd = f * st - a * ub
        db = a * (A + ud * ct)
        d3 = f * ct
    speed = np.sqrt(dd * dd + db * db + d3 * d3)
    q = len(nodes)
    wq = GL_WEIGHTS if q == N_QUAD else np.full(q, 1.0 / q)
    lengths = l_[:, :, 0] * (speed[:, :, :q] @ wq)
    # top: express offset and tangent along the top section's axes (d_tip, b, t_tip)
    cT, sT = ct[:, :, q], st[:, :, q]
    tx, ty, tz = dd[:, :, q], db[:, :, q], d3[:, :, q]
    inv = 1.0 / speed[:, :, q]
    tang = np.empty(tx.shape + (3,))
    tang[..., 0] = (tx * cT - tz * sT) * inv
    tang[..., 1] = ty * inv
    tang[..., 2] = (tx * sT + tz * cT) * inv
    off = np.zeros(tang.shape)
    off[..., 0] = ud[:, :, -1]
    off[..., 1] = ub[:, :, -1]
    return lengths, off, tang, th[:, 0, q]


def balance_interfaces(path_m, k_int, pressure_pa, poly, has_act, sens_l0, sens_wt, has_sen, guess,
                       ogden, ch_consts=None, tol_m=1e-10, max_iter=40, sens_shift=None):
    """Solve eq. 8.11 with eq. 8.27 for every interface at once: l_e + F(l_e) / k_int = L.

    With ``sens_shift`` d (the sensor's curve longer than the actuator's by d, see
    ``InterfaceSpec.actuator_radius_offset_m``) the sensor's force is taken at l_e + d: l_e is then the
    actuator's length and ``path_m`` the actuator's curve.

    ``poly`` (n, 5) polynomial coefficients (rows unused where ``has_act`` is False), ``ch_consts``
    optional (n, 3) (A, c, L0) rows for Chou-Hannaford actuators (NaN rows: polynomial), ``ogden`` an
    ``OgdenParams`` or ``ogden_terms(...)``. Newton from the guess; a bracketed (bisection-safeguarded)
    Newton when plain steps do not converge. Returns (l_e, tension, dtension/dl_e, F_act, F_sen)."""
    L = path_m
    d = 0.0 if sens_shift is None else sens_shift
    terms = ogden if isinstance(ogden, tuple) else ogden_terms(ogden)
    wt = np.where(has_sen, sens_wt, 0.0)
    x = np.minimum(np.maximum(guess, 0.5 * L), L)
    for it in range(3):
        fa, dfa = _actuator_force(pressure_pa, x, poly, has_act, ch_consts)
        fs, dfs = sensor_force_fast(x + d, sens_l0, wt, terms)
        g = x + (fa + fs) / k_int - L
        dx = g / (1.0 + (dfa + dfs) / k_int)
        x = x - dx
        if np.max(np.abs(dx)) < tol_m:
            break
    else:
        x = _bracketed(L, k_int, pressure_pa, poly, has_act, sens_l0, wt, terms, ch_consts, x, tol_m, max_iter, d)
    fa, dfa = _actuator_force(pressure_pa, x, poly, has_act, ch_consts)
    fs, dfs = sensor_force_fast(x + d, sens_l0, wt, terms)
    return x, fa + fs, dfa + dfs, fa, fs


def _bracketed(L, k_int, p, poly, has_act, l0, wt, terms, ch_consts, x, tol_m, max_iter, d=0.0):
    lo = np.zeros_like(L)
    hi = L.copy()
    x = np.minimum(np.maximum(x, 0.5 * L), L)
    for _ in range(max_iter):
        fa, dfa = _actuator_force(p, x, poly, has_act, ch_consts)
        fs, dfs = sensor_force_fast(x + d, l0, wt, terms)
        g = x + (fa + fs) / k_int - L
        lo = np.where(g < 0, np.maximum(lo, x), lo)
        hi = np.where(g > 0, np.minimum(hi, x), hi)
        xn = x - g / np.maximum(1.0 + (dfa + dfs) / k_int, 1e-6)
        xn = np.where((xn <= lo) | (xn >= hi), 0.5 * (lo + hi), xn)
        done = np.max(np.abs(xn - x)) < tol_m
        x = xn
        if done:
            break
    return x


def _actuator_force(p, l, poly, has_act, ch_consts):
    c0, c1, c2, c3, c4 = poly[:, 0], poly[:, 1], poly[:, 2], poly[:, 3], poly[:, 4]
    p = np.maximum(p, 0.0)
    lstar = np.where(c4 > 0, -(c2 + c3 * p) / (2.0 * np.where(c4 > 0, c4, 1.0)), -np.inf)
    above = l > lstar
    l = np.maximum(l, lstar)
    f = c0 + c1 * p + c2 * l + c3 * p * l + c4 * l * l
    df = (c2 + c3 * p + 2.0 * c4 * l) * above
    if ch_consts is not None:
        use = ~np.isnan(ch_consts[:, 0])
        if use.any():
            A, c, L0 = ch_consts[:, 0], ch_consts[:, 1], ch_consts[:, 2]
            x = l / L0
            fch = A * p * (3.0 * c * x * x - 1.0)
            dfch = A * p * 6.0 * c * x / L0
            f = np.where(use, fch, f)
            df = np.where(use, dfch, df)
    pos = has_act & (f > 0.0)
    return np.where(pos, f, 0.0), np.where(pos, df, 0.0)


def ogden_terms(ogden) -> tuple[np.ndarray, np.ndarray, float]:
    """(unique alpha, summed mu per alpha, nu) of an Ogden fit, for ``sensor_force_fast``."""
    al = np.unique(np.asarray(ogden.alpha, float))
    mu = np.array([sum(m for m, a in zip(ogden.mu_pa, ogden.alpha) if a == x) for x in al])
    return al, mu, float(ogden.poisson_ratio)


def sensor_force_fast(l, l0, wt, terms):
    """eq. 8.7 (as ``ogden_force_n``) and dF/dl for arrays, with equal exponents merged; wt = w t."""
    al, mu, nu = terms
    lam = l / l0
    taut = lam > 1.0
    lg = np.log(np.where(taut, lam, 1.0))
    s = 0.0
    ds = 0.0
    for a, m in zip(al, mu):
        p1 = np.exp((a - 1.0) * lg)
        p2 = np.exp(-0.5 * (a + 5.0) * lg)
        s = s + m * (p1 - p2)
        ds = ds + m * ((a - 1.0) * p1 + 0.5 * (a + 5.0) * p2)
    k = (2.0 / 3.0) * wt * np.exp(-2.0 * nu * lg)
    inv = 1.0 / np.where(taut, lam, 1.0)
    f = np.where(taut, k * s, 0.0)
    df = np.where(taut, k * (ds - 2.0 * nu * s) * inv / l0, 0.0)
    return f, df


def _sensor_force(l, l0, wt, has_sen, ogden):
    terms = ogden if isinstance(ogden, tuple) else ogden_terms(ogden)
    f, df = sensor_force_fast(l, l0, np.where(has_sen, wt, 0.0), terms)
    return f, df


def balance_circumferential(loop_m, tab_m, k1_n_m, l0, wt, ogden, guess=None, tol_m=1e-11):
    """Circumferential sensors: l_h + c + F_sen(l_h) / k1 = loop (sect. 7.4.1). Returns (l_h, Delta_skin)."""
    avail = loop_m - tab_m
    x = avail.copy() if guess is None else np.minimum(guess, avail)
    lo = np.zeros_like(avail)
    hi = avail.copy()
    terms = ogden if isinstance(ogden, tuple) else ogden_terms(ogden)
    for _ in range(60):
        f, df = sensor_force_fast(x, l0, wt, terms)
        g = x + f / k1_n_m - avail
        lo = np.where(g < 0, np.maximum(lo, x), lo)
        hi = np.where(g > 0, np.minimum(hi, x), hi)
        xn = x - g / (1.0 + df / k1_n_m)
        xn = np.where((xn <= lo) | (xn >= hi), 0.5 * (lo + hi), xn)
        done = np.max(np.abs(xn - x)) < tol_m
        x = xn
        if done:
            break
    return x, avail - x


def sensor_table(terms):
    """(exponents e_j, coefficients c_j) with F = (2/3) w t sum_j c_j lambda^e_j for lambda >= 1
    (eq. 8.7a times the current area lambda^-2nu), for ``balance_fast``."""
    al, mu, nu = terms
    e = np.concatenate([al - 1.0 - 2.0 * nu, -0.5 * (al + 5.0) - 2.0 * nu])
    c = np.concatenate([mu, -mu])
    return e, c


def _sensor_fd(x, inv_l0, wt23, table):
    e, c = table
    lam = x * inv_l0
    lg = np.log(np.maximum(lam, 1.0))
    P = np.exp(lg[:, None] * e[None, :])
    f = wt23 * (P @ c)
    df = wt23 * (P @ (c * e)) * inv_l0 / np.maximum(lam, 1.0) * (lam > 1.0)
    return f, df


def balance_fast(L, ik, a0, a1, a2, inv_l0, wt23, table, guess, fs_guess=None, tol_m=1e-9, lstar=None,
                 shift=None):
    """eq. 8.11 for actuators whose force is quadratic in length at a fixed pressure,
    F_act = max(0, a0 + a1 l' + a2 l'^2), l' = max(l, l*) (eq. 8.6 held flat below its vertex l*, see
    ``PolynomialActuator``; eq. 8.5 is such a quadratic with l* = 0), plus the sensor's Ogden force.
    The root with the sensor force frozen at the guess (``fs_guess``: its value there, if known) is
    closed-form; Newton steps on the full balance then remove the sensor's part (its slope is ~3 % of
    k_int). ``shift`` d: the sensor's force at l_e + d (as ``balance_interfaces``' ``sens_shift``).
    Returns (l_e, T, dT/dl, F_act, F_sen, converged)."""
    if lstar is None:
        lstar = np.full_like(L, -np.inf)
    d = 0.0 if shift is None else shift
    fs0 = _sensor_fd(guess + d, inv_l0, wt23, table)[0] if fs_guess is None else fs_guess
    B = 1.0 + a1 * ik
    C = (a0 + fs0) * ik - L
    disc = np.maximum(B * B - 4.0 * (a2 * ik) * C, 0.0)
    x = -2.0 * C / (B + np.sqrt(disc))
    ls = np.maximum(lstar, 0.0)
    fstar = np.maximum(a0 + ls * (a1 + a2 * ls), 0.0)
    flat = (x < lstar) | (a0 + x * (a1 + a2 * x) < 0.0)
    x = np.where(flat, L - (np.where(x < lstar, fstar, 0.0) + fs0) * ik, x)
    for _ in range(5):
        le = np.maximum(x, lstar)
        fa = a0 + le * (a1 + a2 * le)
        pos = fa > 0.0
        fa = fa * pos
        fs, dfs = _sensor_fd(x + d, inv_l0, wt23, table)
        dfa = (a1 + 2.0 * a2 * le) * (pos & (x > lstar))
        g = x + (fa + fs) * ik - L
        if np.max(np.abs(g)) < tol_m:
            return x, fa + fs, dfa + dfs, fa, fs, True
        x = x - g / (1.0 + (dfa + dfs) * ik)
    return x, fa + fs, dfa + dfs, fa, fs, False


# ---------------------------------------------------------------------------------- layouts
PARALLEL_ANGLES_RAD = tuple(math.radians(a) for a in (270.0, 180.0, 90.0, 0.0))
"""Angles of actuator-sensor pairs 1-4 of a parallel skin. Chosen to match chapter 7's labels
(Fig. 7.1c, eqs. 7.1, 7.6, 7.7): pair 2 lengthens and pair 4 shortens when kappa_x > 0, pair 1
lengthens and pair 3 shortens when kappa_y > 0, with kappa_x = kappa_e1 and kappa_y = kappa_e2."""


def parallel_skin(name: str, actuators, vertical_sensors, circumferential=(), substrate=SubstrateParams(),
                  angles_rad=PARALLEL_ANGLES_RAD, sensor_radius_offset_m: float = 0.0,
                  actuator_radius_offset_m: float | None = None,
                  interface_stiffness_n_m: float = INTERFACE_STIFFNESS_N_M, **kw) -> SkinParams:
    """Four actuator-sensor pairs parallel to the axis (Fig. 8.11a, chapter 7), the sensors' curves
    ``sensor_radius_offset_m`` and the actuators' ``actuator_radius_offset_m`` outside the segment,
    each pair in series with the interface spring ``interface_stiffness_n_m`` (see ``InterfaceSpec``)."""
    ifs = tuple(InterfaceSpec(0.0, ang, actuator=a, sensor=s, radius_offset_m=sensor_radius_offset_m,
                              actuator_radius_offset_m=actuator_radius_offset_m if a is not None else None,
                              stiffness_n_m=interface_stiffness_n_m)
                for ang, a, s in zip(angles_rad, actuators, vertical_sensors))
    return SkinParams(name, ifs, tuple(circumferential), substrate, **kw)


def twisting_skin(name: str, length_m: float, actuators, diagonal_sensors, circumferential=(),
                  substrate=SubstrateParams(), turn_rad: float = math.pi, **kw) -> SkinParams:
    """Two "X"s of actuator-sensor pairs (Fig. 8.11b), each X on half of the circumference: pair 1
    runs from 0 to +turn, pair 2 from +turn back to 0, pair 3 from pi to pi + turn, pair 4 from
    pi + turn back to pi. Pairs 1 and 3 are right-handed helices, 2 and 4 left-handed; a contracting
    helix unwinds, so pairs 1 and 3 twist the top by alpha < 0 (clockwise seen from the top) and pairs 2
    and 4 by alpha > 0. With turn = pi (chosen; the seed gives
    the layout only as a figure) a diagonal on a 15 mm cylinder is 110.5 mm long, so the 140 mm
    actuators start 21 % short of rest as the parallel skin's 120 mm actuators on 100 mm (17 %)."""
    b = turn_rad / length_m
    place = ((b, 0.0), (-b, turn_rad), (b, math.pi), (-b, math.pi + turn_rad))
    ifs = tuple(InterfaceSpec(b0, b1, actuator=a, sensor=s)
                for (b0, b1), a, s in zip(place, actuators, diagonal_sensors))
    return SkinParams(name, ifs, tuple(circumferential), substrate, **kw)
