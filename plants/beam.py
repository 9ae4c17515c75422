"""The SMA-driven soft beam of seed chapter 4: a jointed elastomer beam bent by two antagonistic NiTi
coils, its joint angle read by two liquid-metal strain gauges.

The rig (seed sects. 4.2-4.5, appendix A.1): a 168 mm elastomer beam of 15 x 10 mm section lies on a
table (PTFE pads under the 3D-printed brackets, a printed angular scale under it, sect. 4.5.1), so it
bends in the horizontal plane and gravity does not act in the bending plane (not modelled; it only
presses the pads on the table: the friction below). One end is bolted to a ring stand through the two
brackets of the fixed bone. Three beams (sect. 4.2.1, Fig. 4.2, appendix A.1.1):

- ``prismatic``: one piece of Smooth-Sil 935;
- ``nonprismatic``: two 80 mm Smooth-Sil 935 bones joined by an 8 mm long joint (168 - 2 x 80) of the
  same material with reduced width;
- ``nonhomogeneous``: the same bones with the reduced-width joint cast in Dragon Skin 10 Slow.

Moduli are the seed's (Smooth-Sil 935 536 kPa, Dragon Skin 10 Slow 265 kPa, sects. 6, 7.2; linear
below 40 % strain). Two dimensions are not in the text and are chosen here: the joint's reduced width
(5 mm, half the width) and which side of the 15 x 10 mm section lies in the bending plane: 10 mm.
With 15 mm in the plane the prismatic span (17 mN m/rad) with the struts and gauges would need
~17 mN m at 30 deg, about all the coils' net torque there (~21 mN m at zero angle with one coil fully
austenitic, ~18 at 30 deg, falling as it shortens): the beam would only just reach 30 deg at full
current, while the seed bends all three beams to +-30 deg (Fig. 4.10) and calls the structure "very
deformable" (sect. 4.1).
The bending stiffnesses of the span are then 7.6 (prismatic), 4.7 (non-prismatic) and 3.2 mN m/rad
(non-homogeneous).

Brackets (sect. 4.2.3): the sensor brackets are pinned 40 mm from the ends of the bones (the middle of
each bone; 40 mm from each end of the prismatic beam), so 88 mm of beam lies between them: the *span*.
The gauges run between these brackets, one on each side. Each coil runs from a horn of the bracket
pinned 10 mm from the fixed bone's outer end (30 mm behind the fixed sensor bracket) to a horn of the
moving sensor bracket; the horns hold the coil away from the beam (sect. 4.4) at ``coil_offset_m``
from the neutral axis. Anchor to anchor is 118 mm at zero angle: the 97 mm installed coil (sect. 4.7)
plus 21 mm of crimps and leads.

Model
-----
One dynamic degree of freedom, the *span angle* ``theta``: the rotation of the moving sensor bracket
relative to the fixed one, positive towards the *left* side, where the left coil and the left gauge
are. It is what the two gauges span (``span_angle_rad``). The *scale angle* (``angle_rad``, what the
printed scale reads and the jig sets: the moving end relative to the clamp, sect. 4.5.1) is the span
angle plus the bending ``phi`` of the outside (``outside_deflection_rad``, below). The brackets and the
fixed part are rigid; the span bends under a uniform moment (the coil and gauge forces act at the
brackets), so its curvature is ``M / (E I(s))`` along it: the joint, the bones' parts inside the span, or
the whole span of the prismatic beam, each with ``I = t w^3 / 12`` (in-plane width ``w``, height
``t``). Hence

    k_b = 1 / sum_i (l_i / (E_i I_i))                         (bending stiffness of the span, N m/rad)

and each segment turns by its share of the compliance (``l_i / (E_i I_i)`` over the sum), from which
the anchor positions follow exactly (composed circular arcs). The anchor distances ``l_L(theta)``,
``l_R(theta) = l_L(-theta)`` are fitted once per beam by a polynomial (within 10 nm), so the step
needs no trigonometry. The equation of motion (virtual work on ``theta``)::

    J theta'' = - F_L l_L'(theta) - F_R l_R'(theta)             coils (tension along the chord)
                + y_g (T_gL - T_gR)                              gauges (surface-following, see below)
                - k_b theta - k_1 (theta - theta_v)              elastomer span, Zener (standard linear solid)
                - k_s theta                                      elastomer struts
                + M_kink(theta)                                  snap-through of the narrowed joint (below)
                + M_out                                          the outside, only while the jig holds it
                - c theta' - friction                            damping, PTFE pads on the table
    tau_v theta_v' = theta - theta_v                             creep of the span's Zener element

with ``|theta| <= 60 deg`` at hard stops (inelastic). The coils' forces come from ``plants.sma``
at their current lengths (they follow the span angle), the gauge tensions from
``plants.strain_gauge``.

The outside and the jig
-----------------------
Beyond the moving sensor bracket the moving bone runs on for 40 mm (its outer half; the prismatic
beam's last 40 mm, sect. 4.2.3). Nothing of the rig acts there: the coils end on the moving sensor
bracket's horns, the gauges on its pins, the struts sit beside the joint, and on the fixed side both
brackets (the SMA bracket at 10 mm and the sensor bracket at 40 mm) are bolted to the stand's bracket
(sect. 4.5.1: "this rigidly held the non-moving part of the structure in place"). So while the beam is
free the outside carries no moment and the scale reads the span angle exactly (apart from the
recovery of creep left by an earlier hold, below). The jig (``AngleJig``) clamps the moving bone
``jig_free_length_m`` beyond the bracket and holds *that* at the commanded scale angle; the bone
between the bracket and the clamp carries the whole holding torque and bends under it as a Zener
element of its own material (Smooth-Sil 935 on all three beams)::

    M_out = k_o phi + k_o1 (phi - phi_v),   phi = theta_jig - theta,   tau phi_v' = phi - phi_v
    k_o = E_bone I_bone / L_free,   k_o1 = c_SS k_o

(a uniform moment over ``L_free``). The span is then free behind it: after each move of the jig it
swings to a new equilibrium, stopping wherever the pads' static friction holds it (so the approach
matters: from below it stops short, from above beyond), and both Zener elements keep it creeping while
it is held, the span's relaxation against the outside's. One scale angle therefore maps to different
span angles - the gauges' readings - depending on how it was approached and what was held before:
the hysteresis of the structure that sect. 4.6 randomises its order against (the gauges themselves
stay exact, eq. 3.8). On release the outside springs back at once (massless) except for its creep,
which recovers with ``tau (1 + c_SS)`` (``angle_rad`` includes it).

Per unit length the outside of the prismatic beam is as compliant as its span (same section and
material; ``k_o L_free = k_b * 88 mm``), while the narrowed joint makes the jointed beams' spans 1.6
(non-prismatic) and 2.4 times (non-homogeneous) more compliant than the prismatic one's. With the struts,
gauges and cold coils in parallel with the span, though, the holding torque is 15-24 mN m/rad times
the span angle on all three beams, so the three behave much alike under the jig.

What this does to the calibration of sect. 4.6 (host/beam_calibration.py through the rig, 27 points,
0.5 s settling, 1 s averages), and why ``L_free`` is 2 mm:

- The fit maps the *held* span angle to the scale angle. Held, the span turns by only
  ``k_o / (k_o + K)`` of the scale angle (``K``: the span's total stiffness, 15-24 mN m/rad). Free, the
  outside is unloaded, so the calibrated host over-reads a free beam by the inverse: 1.07 (prismatic),
  1.06 (non-prismatic), 1.05 (non-homogeneous) with the jig's jaws 2 mm from the bracket; 1.33 / 1.28 /
  1.26 at 10 mm, 1.65 / 1.55 / 1.51 at 20 mm, 2.27 / 2.07 / 1.98 clamping the very end (40 mm) (scale
  over span angle 1.5 s into a 30 deg hold from rest). That is a consistent consequence of holding the
  beam beyond its bracket, and the closed loop feels it: the thesis's PID gains act on the calibrated
  angle, so the factor multiplies them and lowers the true angle a target stands for. Clamping the end,
  the prismatic beam hunts -4 / +1.4 deg about a 30 deg step (the host's e2e tests fail); at 20 mm it
  stays just inside their +-3 deg; at 10 mm the non-prismatic beam is held at ~25 deg, below its kink,
  and no longer oscillates more than the others (tests/host/test_beam_evidence.py; these three
  closed-loop figures were measured before the coils' de-twinning of plants/sma.py). So the jig is
  taken to clamp right next to the moving bracket (its position is not in the seed).
- The intervals (95 % prediction half-widths) come out at 0.18-0.29 / 0.33-0.43 / 0.24-0.33 deg
  (prismatic / non-prismatic / non-homogeneous, random orders 0-3 through the rig), against
  0.014-0.029 deg with the jig on the span itself (``jig_free_length_m`` 10 um: the gauges and the ADC
  alone); orders 0 and 1 gave 0.7-1.4 / 1.2-1.7 / 1.0-1.4 deg at 10 mm, 1.2-2.7 / 2.4-3.3 / 1.7-2.6 at
  20 mm and 2.4-4.4 / 2.5-4.7 / 2.7-4.4 at 40 mm (with the 1 mN m kink of the table below). Sect. 4.6
  reports 10.6 / 5.13 / 7.53 deg: larger, and
  ranked the other way round.

Where the scatter comes from (orders 0 and 1 through the rig, with one source at a time switched off
in a scratch copy of the model or left alone with all others off; "outside elastic" has all five
off; de-twinning off means critical stresses out of reach, so the cold coils stay elastic and taut
across the range, with no slack band; measured
with the non-prismatic kink at 1 mN m, before it was raised to 2.15 mN m, which gives the last row)::

                               prismatic     non-prismatic   non-homogeneous
    all sources                0.18  0.28    0.27  0.37      0.24  0.33
    without de-twinning        0.05  0.16    0.07  0.15      0.07  0.13
    without the kink           0.18  0.28    0.21  0.33      0.24  0.33
    without the outside creep  0.22  0.32    0.33  0.39      0.30  0.36
    coils' de-twinning alone   0.22  0.29    0.27  0.32      0.30  0.35
    outside creep alone        0.07  0.24    0.06  0.18      0.07  0.17
    span creep alone           0.05  0.10    0.03  0.06      0.05  0.09
    kink alone                 0.03  0.03    0.08  0.08      0.05  0.05
    pad friction alone         0.03  0.04    0.04  0.04      0.07  0.07
    outside elastic            0.03  0.03    0.02  0.02      0.05  0.05
    all sources, kink 2.15     0.18  0.29    0.33  0.43      0.24  0.33

Under the jig, ``theta_jig = theta + M / k_o`` for the held span: any torque ``M``
on the span shows in the scale angle as ``M / k_o`` against the same gauge reading, and ``k_o`` (the
2 mm of Smooth-Sil bone) is the same on all three beams. The part of ``M`` that is not linear in the
angle leaves a residual at each angle that eq. 4.1's straight line cannot fit (*linearity*: the rms
of the per-angle mean residuals, ``host.beam_calibration.Calibration.residual_split``); the part that
depends on the history, a scatter between the repeats of an angle (*repeatability*). Over orders 0-3
linearity is 0.07-0.09 / 0.13-0.17 / 0.09-0.12 deg (P / NP / NH) and repeatability 0.03-0.10 deg on
all three: the fixed pattern, an odd S-shape alike on the three beams, is the larger part on the
jointed beams, about as large as the history on the prismatic one, and it is what ranks them. Its
main part is the cold coils once de-twinned: the calibration's first visits to +-60 deg stretch each
coil along its plateau, after which both hang nearly slack at zero (0.02-0.04 N) and the shorter one
goes slack beyond 10-15 deg while the longer one pulls 0.05 N at 15 deg and 0.12 N at 60 deg, so the
coils' share of the held stiffness halves beyond ~12 deg (the "de-twinning" rows of the table). It
is nearly the same on each beam (their chord geometry ranks it P < NP < NH by 20-40 %), and the
history is not that of the first stretch: jumping the jig to +60, -60 and 0 deg before the points,
as a lab breaking the structure in would, moves the intervals by at most 0.034 deg (orders 0-3) and
leaves the repeatability at 0.02-0.09 deg. The
non-prismatic beam comes out largest because its kink (below) adds a fixed 2.15 mN m step in the held
torque at |theta| = 26-34 deg that eq. 4.1's straight line cannot follow. The one source ranked as in
4.6 is the span's creep, ``k_1`` = 1.14 / 0.70 / 0.76 mN m/rad: the all-Smooth-Sil prismatic span is
the stiffest, and the Dragon Skin joint creeping twice as much lifts the non-homogeneous beam above
the non-prismatic one. Alone it gives NP < NH < P with P/NP 1.7-1.9 and NH/NP 1.4-1.8 (4.6: 2.07 and
1.47), but it is a third of the outside's creep (the same bone on every beam, creeping by
``c = 0.15`` against the span side's ``k_1 / K`` = 0.025-0.05, since struts, gauges and coils do not
creep) and a fifth of the de-twinning. Nothing physically grounded that was tried puts the
non-prismatic beam lowest:

- Localization, the thesis's own argument (sect. 4.1: state "only needs to be sensed at the soft
  joints"), ranks the non-homogeneous beam best, not the non-prismatic one: the joint takes 0 / 44 /
  62 % of the span's rotation. Read on a radial scale centred at the joint, the tip's position and the
  bone's direction differ by 2.5 / 1.9 / 1.5 deg at 60 deg (tip 40 mm past the bracket; 3.2 / 2.4 / 1.9
  at 20 mm), which leaves 0.46 / 0.35 / 0.28 deg (0.59 / 0.45 / 0.36) of residual in eq. 4.1 if the
  angle is set by the tip's position: P > NP > NH. Every mechanism that scales with how much of the
  bending lies outside the gauges (or how unevenly the gauges strain) orders the beams by their joint
  compliance, and the Dragon Skin joint is the most compliant.
- Gauge-side hysteresis or relaxation is excluded by chapter 3 (sects. 3.4.4, 3.4.6, 3.4.7: the
  liquid-metal gauges follow the present strain, with no Mullins effect and no response to the
  body's stress relaxation), and under the jig it would see only the span angle, which the three
  beams follow alike (held span within 5-7 % of the jig's angle on all three).
- Three times the creep of both materials (0.45 / 0.90) keeps P < NH < NP (0.15-0.21 / 0.39-0.40 /
  0.28-0.31 deg); a second and third calibration on the same bench, the coils broken in, keep the
  order too.

Only a per-beam knob without a physical reason would give the thesis's order or spread; none is
added. And of 4.6's order only part is evidence: with 24 degrees of freedom per fit, two beams'
intervals differ at the 5 % level only beyond a ratio of 1.51 (the F(24, 24) quantile, square-rooted):
prismatic / non-prismatic 2.07 does (p = 0.0007), non-homogeneous / non-prismatic 1.47 (p = 0.07) and
prismatic / non-homogeneous 1.41 (p = 0.10) do not. Sizes: any compliance between where the angle is
set and the gauges gives scatter only in proportion to the part of the holding torque that is not
linear in the angle or depends on the history, and a free-use bias in proportion to all of it, so
thesis-sized intervals from the structure need such torques of the order of the elastic ones.
With the outside clamped at the very end, ~10 deg on the prismatic beam takes an outside creep
fraction near 1 at ~1.5 s, or pad friction of ~2.5 mN m (25 times the estimate below: the free beam
would stick 6-9 deg short of equilibrium and miss its 0.7 A and cooling behaviour). None of this is
calibrated in: creep and friction keep their estimates, and tests/host/test_beam_calibration_evidence.py
records the intervals, the order and both
gaps.

Why these terms:

- *Coils along their chords*: each coil is a string between anchors on different bodies, so its
  torque is ``-F dl/dtheta``: its lever arm (the offset, at zero angle) and the geometric softening of
  a tension member bridging a joint (``d^2 l / d theta^2 < 0``: the arm of the shorter coil grows as
  the joint bends towards it; this is the buckling of a column under the coils' compression). While a
  coil transforms it pulls with a nearly constant, temperature-set force (``plants.sma``), so only the
  structure and the antagonist's spring rate (which grows with the square of the offset) resist that
  softening: the "snapping" the seed saw "when the actuators were placed directly next to the
  elastomer beam", which moving them out on the horns cured (sect. 4.2.3), comes out of the model.
- *Gauges*: pre-strained gauges bridging the joint as free strings would snap the joint from side
  to side (sect. 4.2.3); the struts press them onto the joint, so each follows the surface
  (``Delta L = -/+ y theta``, ``plants.strain_gauge``) and their torque ``y_g (T_gL - T_gR)`` is a
  linear restoring stiffness ``2 E_g A_g y_g^2 / L_rest`` (1.2 mN m/rad).
- *Struts*: the elastomer struts beside the joint (sect. 4.2.3, Fig. 4.3) as a linear rotational
  spring. Their stiffness is not given. 14 mN m/rad keeps every beam's net stiffness positive while a
  coil transforms (so none snaps between the stops under a constant current), yet lets the stiffest
  (prismatic) beam reach 30 deg in 5.7 s at 0.7 A.
- *Zener creep*: silicone relaxes, and the open-loop steps drift (sect. 4.8: the closed-loop
  controllers "did not drift over time like some of the open-loop controllers"). Chapter 3 fits the
  Maxwell, Zener and Burgers models (eqs. 3.2-3.4) to the 3 h stress relaxation of Sylgard 184 and
  Smooth-Sil *950* (sect. 3.4.5: Zener and Burgers agree well, a "fast" creep stage over the first
  ~25 min and a slower one after it; EcoFlex 00-30 could not be fitted) and prints no coefficients; it
  does not test Smooth-Sil 935 or Dragon Skin 10 Slow at all. So both materials' Zener constants are
  estimates: Smooth-Sil 935 ``SMOOTH_SIL_935_CREEP_FRACTION`` (k_1 / k_b = 0.15) with 8 s (set for the
  open-loop drift, far shorter than chapter 3's stages), Dragon Skin 10 Slow assumed to creep twice as
  much (``DRAGON_SKIN_10_SLOW_CREEP_FRACTION``, 0.30: the Shore 10A silicone against the Shore 35A one;
  an assumption, not a seed figure). The span's element combines its segments (each material stiffens
  by its fraction: ``k_1 = 1 / sum(l_i / ((1 + c_i) E_i I_i)) - k_b``, with a compliance-weighted time),
  so the Dragon Skin joint gives the non-homogeneous span the largest relative creep (k_1 / k_b = 0.24
  against 0.15). Chapter 3 also found little hysteresis in cyclic loading (sect. 3.4.4) and a Mullins
  softening on first stretch (sect. 3.4.3, not modelled: the beams are taken as broken in).
- *Snap-through of the narrowed joint* (non-prismatic beam only): the seed found the non-prismatic
  beam "significantly harder to control", oscillating "around the desired angle rather than being
  able to maintain position", with snapping "most pronounced" in it, attributing this to "the
  reduced ratio of bending stiffness to compressive stiffness" of the narrowed joint; the softer joint
  of the same shape "reobtained a good response" (sect. 4.8). No mechanism the text gives makes the
  stiff narrowed joint less stable than the soft one of the same shape (a buckling load scales with
  ``E I``), so this term is phenomenological: around ``kink_angle_rad`` (30 deg, the seed's step
  targets) the joint's restoring moment drops by ``kink_moment_drop_nm`` (2.15 mN m) over
  ``kink_width_rad`` (8 deg, a smooth step): a band of negative joint stiffness that the beam jumps
  across and a controller cannot hold a target in. The drop is set by what 4.8 describes: under its
  optimal PID (kp 15, ki 0.4, kd 0.1) the beam hunts about a +-30 deg target (a standard deviation of
  0.94-0.97 deg, 2.5-3.2 deg peak to peak, on five rig seeds) and still settles within +-10 % in 6.3 /
  7.3-7.4 s (the thesis's 4.5-7.5 s). At 2.0 mN m it holds +30 deg still (0.19 deg); from 2.3 the hunt
  leaves the +-10 % band at -30 deg, and at 3 it swings +-6 deg. The other two beams have no such term.
- *Friction*: Coulomb torque of the PTFE pads (sect. 4.5.1), with sticking below the static friction
  near rest (Karnopp's zero-velocity band). It acts on the span angle (the pads are under the moving
  sensor bracket) whether the beam is free or held, so a held span stops within
  ``+-f_s / (K + k_o)`` of its equilibrium, on the side it came from.
- Not modelled: gravity (horizontal bending plane), shear and axial deformation of the span, the
  mass of the coils and gauges, the outside's inertia (a massless outside: unloaded while free), the
  struts' own nonlinearity and creep, out-of-plane motion.

Integration: linearly implicit Euler for the span angle with the restoring stiffness (with the
outside's while held) and the damping taken implicitly, an implicit Coulomb update (stick when the
free velocity change would reverse or stays below static friction), implicit creep of both Zener
elements; the coils are stepped first with their lengths at the step's start. Stable at dt = 10 ms and
beyond (the mechanical mode is ~4 Hz free, ~8 Hz held, the thermal time constant 3.79 s); pure float
arithmetic, ~5-6 us per step while anything moves or the jig holds the beam. A beam stuck at rest with both
coils unpowered and fully martensitic is *quiet*: its forces cannot change, so a step only lets the
coils cool and defers the creep (which cannot unstick it): ~1 us.

With the defaults (dt = 10 ms, from cold): one coil at ``OPEN_LOOP_STEP_CURRENT_A`` (0.605 A) settles
the prismatic / non-prismatic / non-homogeneous beams at 43.0 / 51.0 / 52.7 deg in 14.1 / 12.4 / 11.9 s
(2 % band; seed sect. 4.8: open-loop settling 7.5-42.3 s); a ramp to that current over 90 s shows no
motion for 76 s (until 0.51 A) and then goes from 10 to 90 % of its final angle in 10-12 s (the
activation threshold of sect. 4.8); 0.7 A bends them 30 deg in 5.7 / 5.0 / 4.8 s and, 10 s in, to
42 / 50 / 52 deg. The coils' de-twinning plateau (``plants.sma``) makes the cold antagonist pull ~0.12-0.16 N
instead of stiffening elastically, and it keeps the stretch: after a pull one way and cooling, a beam
rests 5-7 deg to that side until the other coil pulls.

Instruments (outside the host link, seed sects. 4.5.1, 4.6): ``AngleScale`` (the printed scale: the
scale angle plus reading noise, quantised to its divisions) and ``AngleJig`` (clamps the moving bone at
a commanded scale angle for the sensor calibration of sect. 4.6, then releases it; see above).

Drive (for the wiring layer, not modelled here): the coil drivers hold a shunt voltage equal to the
low-passed PWM output (0-5 V), saturating near 700 mA (sect. 4.5.2); the shunt is not given. If 255
meant 700 mA, the open-loop PWM of 30 (sect. 4.8) would be 82 mA, 1.9 % of the Joule power of Fig.
4.8's 0.6 A, a steady excess temperature of ~2 K: no coil can actuate at that (it needs ~65 K), so
the driver must saturate at a much smaller duty. A 1 ohm shunt gives 0.605 A at PWM 30 on a Timer0
pin (its fast PWM is high for 31 of 256 counts: 31/256 x 5 V, close to Fig. 4.8's 0.6 A) and
saturates from PWM 35 (``firmware_sim/sma_driver.py``): ``OPEN_LOOP_STEP_CURRENT_A`` is that value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from .sma import CoilParams, SMACoil
from .strain_gauge import GaugeParams, StrainGauge

__all__ = [
    "AngleJig",
    "AngleScale",
    "BEAMS",
    "Beam",
    "BeamParams",
    "OPEN_LOOP_STEP_CURRENT_A",
    "SMOOTH_SIL_935_PA",
    "SMOOTH_SIL_935_CREEP_FRACTION",
    "SMOOTH_SIL_935_CREEP_TIME_S",
    "DRAGON_SKIN_10_SLOW_PA",
    "DRAGON_SKIN_10_SLOW_CREEP_FRACTION",
]

SMOOTH_SIL_935_PA = 536e3
"""Young's modulus of Smooth-Sil 935 (seed sects. 6 and 7.2, ref. [291])."""

DRAGON_SKIN_10_SLOW_PA = 265e3
"""Young's modulus of Dragon Skin 10 Slow (seed sects. 6 and 7.2, ref. [291])."""

SMOOTH_SIL_935_CREEP_FRACTION = 0.15
"""Zener creep of Smooth-Sil 935: extra instantaneous stiffness over the relaxed one. Not measured in the
seed (chapter 3 fits Zener and Burgers models to Smooth-Sil *950*, sect. 3.4.5, without printing the
coefficients); an estimate, as before this constant existed."""

SMOOTH_SIL_935_CREEP_TIME_S = 8.0
"""Relaxation time of that Zener element (an estimate; see the module docstring)."""

DRAGON_SKIN_10_SLOW_CREEP_FRACTION = 0.30
"""Zener creep of Dragon Skin 10 Slow: assumed twice Smooth-Sil 935's (a Shore 10A against a Shore 35A
platinum silicone, sect. 4.3). Not from the seed: no chapter characterises this material's relaxation."""

_STICK_BAND = 1e-4  # rad/s: Karnopp's zero-velocity band for sticking

OPEN_LOOP_STEP_CURRENT_A = 5.0 * (30 + 1) / 256 / 1.0
"""Coil current of the open-loop step (PWM 30, sect. 4.8) through a driver holding the low-passed
PWM voltage (Timer0's fast PWM: (30 + 1)/256 of 5 V) on an assumed 1 ohm shunt: 0.605 A (see the
module docstring)."""


@dataclass(frozen=True)
class BeamParams:
    """Geometry, materials, mounting and dynamics of one beam with its coils and gauges."""

    name: str = "prismatic"

    length_m: float = 0.168
    """Overall length: 168 mm (seed sect. 4.2.1, appendix A.1.1; the same for all three beams)."""

    width_m: float = 0.010
    """In-plane width (the bending plane is the table's): 10 mm of the 15 x 10 mm section (appendix
    A.1.1, Fig. 4.2: "80mm x 10mm x 15mm" bones). Which side lies in the plane is not stated; see the
    module docstring for why 10 mm."""

    thickness_m: float = 0.015
    """Out-of-plane height: 15 mm."""

    body_modulus_pa: float = SMOOTH_SIL_935_PA
    """Young's modulus of the bones / the prismatic beam: Smooth-Sil 935 (sect. 4.2.1)."""

    joint_length_m: float = 0.0
    """Length of the joint between the bones: 8 mm = 168 - 2 x 80 mm (Fig. 4.2); 0 = prismatic."""

    joint_width_m: float = 0.010
    """In-plane width of the joint. Reduced for the jointed beams (sect. 4.2.1); the value is not in the
    text: 5 mm (half the width) is used for both jointed beams."""

    joint_modulus_pa: float = SMOOTH_SIL_935_PA
    """Young's modulus of the joint: Smooth-Sil 935 (non-prismatic) or Dragon Skin 10 Slow
    (non-homogeneous), sect. 4.2.1."""

    sensor_bracket_from_end_m: float = 0.040
    """Sensor brackets are pinned 40 mm from the ends of the bones (sect. 4.2.3)."""

    sma_bracket_from_end_m: float = 0.010
    """The coils' other bracket is pinned 10 mm from the (fixed) bone's end (sect. 4.2.3)."""

    coil_offset_m: float = 0.030
    """Distance of the coil anchors (the horns) from the neutral axis. Not given; 30 mm makes the coils'
    travel between -60 and +60 deg 61 % of their installed length, the "~60 % deformation required
    overall" of sect. 4.1 for the +-60 deg range and these attachment points."""

    strut_stiffness_nm_rad: float = 14e-3
    """Rotational stiffness of the elastomer struts beside the joint (sect. 4.2.3). Not given; sized so
    that no beam snaps between the stops while a coil transforms (its force then nearly constant),
    yet the stiffest (prismatic) beam still reaches 30 deg at 0.7 A (in 5.7 s)."""

    creep_fraction: float = SMOOTH_SIL_935_CREEP_FRACTION
    """Zener element of the bones' (the prismatic beam's) material, Smooth-Sil 935: extra instantaneous
    stiffness as a fraction of the relaxed one. Used for the bones' share of the span and for the
    outside (``jig_free_length_m``). An estimate: see ``SMOOTH_SIL_935_CREEP_FRACTION``."""

    creep_time_s: float = SMOOTH_SIL_935_CREEP_TIME_S
    """Relaxation time of that element (an estimate: ``SMOOTH_SIL_935_CREEP_TIME_S``)."""

    joint_creep_fraction: float = SMOOTH_SIL_935_CREEP_FRACTION
    """The joint material's creep fraction: Smooth-Sil 935 (non-prismatic) or Dragon Skin 10 Slow
    (non-homogeneous, ``DRAGON_SKIN_10_SLOW_CREEP_FRACTION``). Unused by the prismatic beam."""

    joint_creep_time_s: float = SMOOTH_SIL_935_CREEP_TIME_S
    """The joint material's relaxation time."""

    jig_free_length_m: float = 0.002
    """Length of the moving bone between the moving sensor bracket and the jig's clamp: the part of the
    outside that carries (and bends under) the jig's holding torque (up to the 40 mm to the end). The
    jig is not in the seed (sect. 4.6: the structure "was held"); its jaws are taken to close right
    next to the bracket. The module docstring gives what a longer free length does to the calibration
    and to the calibrated closed loop."""

    damping_nms_rad: float = 4e-4
    """Rotational viscous damping (elastomer loss, air). An estimate: damping ratio ~0.2 for the
    prismatic beam (the motion is paced by the coils' heating, not by this)."""

    inertia_kgm2: float = 4.1e-5
    """Moment of inertia of the moving part about the joint: an 80 x 15 x 10 mm bone of silicone
    (~1.2 g/cm^3, 14 g) from 4 to 84 mm plus a 3 g bracket at 44 mm (an estimate)."""

    friction_torque_nm: float = 1e-4
    """Coulomb torque of the PTFE pads under the moving bracket on the table (sect. 4.5.1). An estimate:
    the moving bone and bracket weigh ~18 g, PTFE's friction coefficient is ~0.04-0.1 and the pad sits
    ~44 mm from the joint, 1-8e-4 N m if the pads carried all of it; the low end is used."""

    static_friction_ratio: float = 1.1
    """Static over kinetic friction of the pads (PTFE's are nearly equal; an estimate). Below it, and
    below a crawl of 1e-4 rad/s, the beam sticks (Karnopp's stick band)."""

    angle_limit_rad: float = math.radians(60.0)
    """Range of motion, -60..+60 deg (sects. 4.1, 4.2.3), modelled as inelastic hard stops."""

    kink_angle_rad: float = math.radians(30.0)
    """Centre of the narrowed joint's snap-through (phenomenological, see the module docstring)."""

    kink_width_rad: float = math.radians(8.0)
    """Angular width over which the joint's restoring moment drops."""

    kink_moment_drop_nm: float = 0.0
    """Drop of the restoring moment beyond the kink (0 = no snap-through; 2.15 mN m for the non-prismatic
    preset: the joint's own moment-angle slope is then -18 mN m/rad at the centre)."""

    coil: CoilParams = field(default_factory=CoilParams)
    """Both coils (identical, sect. 4.7)."""

    gauge: GaugeParams = field(default_factory=GaugeParams)
    """Both gauges (identical)."""

    def __post_init__(self) -> None:
        if not (self.length_m > 0 and self.width_m > 0 and self.thickness_m > 0):
            raise ValueError("beam dimensions must be positive")
        if not (self.body_modulus_pa > 0 and self.joint_modulus_pa > 0):
            raise ValueError("moduli must be positive")
        if self.joint_length_m < 0 or not (0 < self.joint_width_m <= self.width_m):
            raise ValueError("joint length must be >= 0 and its width in (0, width]")
        if not (0 <= self.sma_bracket_from_end_m < self.sensor_bracket_from_end_m):
            raise ValueError("the SMA bracket must sit between the end and the sensor bracket")
        if self.span_m <= 0 or (self.joint_length_m > 0 and self.bone_in_span_m < 0):
            raise ValueError("the sensor brackets leave no span to bend")
        if self.coil_offset_m <= 0:
            raise ValueError("coil offset must be positive")
        if min(self.strut_stiffness_nm_rad, self.creep_fraction, self.joint_creep_fraction, self.damping_nms_rad, self.friction_torque_nm,
               self.kink_moment_drop_nm) < 0:
            raise ValueError("stiffness, creep, damping, friction and kink terms must be >= 0")
        if self.static_friction_ratio < 1.0:
            raise ValueError("static friction cannot be below the kinetic friction")
        if not (self.creep_time_s > 0 and self.joint_creep_time_s > 0 and self.inertia_kgm2 > 0
                and self.kink_width_rad > 0):
            raise ValueError("creep times, inertia and kink width must be positive")
        if not (0 < self.jig_free_length_m <= self.sensor_bracket_from_end_m):
            raise ValueError("the jig must clamp the moving bone between its sensor bracket and its end")
        if not (0 < self.angle_limit_rad < math.pi / 2):
            raise ValueError("angle limit must lie in (0, 90 deg)")
        if self.lead_length_m < 0:
            raise ValueError("the anchors are closer than the coil's installed length")

    # ----------------------------------------------------------------------------- derived geometry
    @property
    def span_m(self) -> float:
        """Beam length between the two sensor brackets (the part that bends): 88 mm."""
        return self.length_m - 2.0 * self.sensor_bracket_from_end_m

    @property
    def bone_in_span_m(self) -> float:
        """Length of each bone between its sensor bracket and the joint (jointed beams)."""
        return 0.5 * (self.span_m - self.joint_length_m)

    @property
    def coil_reach_behind_m(self) -> float:
        """Distance from the SMA bracket back from the fixed sensor bracket (30 mm)."""
        return self.sensor_bracket_from_end_m - self.sma_bracket_from_end_m

    @property
    def anchor_distance_m(self) -> float:
        """Anchor-to-anchor distance of each coil at zero angle."""
        return self.coil_reach_behind_m + self.span_m

    @property
    def lead_length_m(self) -> float:
        """Crimps and leads: anchor distance minus the coil's installed length (21 mm)."""
        return self.anchor_distance_m - self.coil.installed_length_m

    def segments(self) -> list[tuple[float, float]]:
        """(length, E I) of the span's segments from the fixed bracket to the moving one."""
        t = self.thickness_m
        ei_body = self.body_modulus_pa * t * self.width_m**3 / 12.0
        if self.joint_length_m == 0.0:
            return [(self.span_m, ei_body)]
        ei_joint = self.joint_modulus_pa * t * self.joint_width_m**3 / 12.0
        b = self.bone_in_span_m
        return [(b, ei_body), (self.joint_length_m, ei_joint), (b, ei_body)]

    @property
    def bending_stiffness_nm_rad(self) -> float:
        """k_b = 1 / sum(l_i / E_i I_i): relaxed bending stiffness of the span."""
        # float sums start at 0.0: compiled (softloop_native.py), sum() keeps its start's type
        return 1.0 / sum((l / ei for l, ei in self.segments()), 0.0)

    @property
    def creep_stiffness_nm_rad(self) -> float:
        """Extra instantaneous stiffness k_1 of the span's Zener element: each segment's material stiffens by its
        creep fraction, 1 / sum(l_i / ((1 + c_i) E_i I_i)) - k_b."""
        segs = self.segments()
        cs = [self.creep_fraction] * len(segs)
        if len(segs) == 3:
            cs[1] = self.joint_creep_fraction
        inst = 1.0 / sum((l / ((1.0 + c) * ei) for (l, ei), c in zip(segs, cs)), 0.0)
        return inst - self.bending_stiffness_nm_rad

    @property
    def span_creep_time_s(self) -> float:
        """Relaxation time of the span's Zener element: the materials' times weighted by their share of the
        span's creep compliance (one time for the prismatic beam)."""
        segs = self.segments()
        if len(segs) == 1:
            return self.creep_time_s
        (lb, eib), (lj, eij), _ = segs
        cb = self.creep_fraction
        cj = self.joint_creep_fraction
        wb = 2.0 * lb / eib * cb / (1.0 + cb)
        wj = lj / eij * cj / (1.0 + cj)
        if wb + wj == 0.0:
            return self.creep_time_s
        return (wb * self.creep_time_s + wj * self.joint_creep_time_s) / (wb + wj)

    @property
    def outside_stiffness_nm_rad(self) -> float:
        """E I / L of the moving bone's outer part, from the moving sensor bracket to the end."""
        return self.body_modulus_pa * self.thickness_m * self.width_m**3 / 12.0 / self.jig_free_length_m

    @property
    def gauge_stiffness_nm_rad(self) -> float:
        """2 E_g A_g y_g^2 / L_rest: restoring stiffness of the two surface-following gauges."""
        g = self.gauge
        return 2.0 * g.modulus_pa * g.section_m2 * g.offset_m**2 / g.rest_length_m


def _anchor_chord(p: BeamParams, theta: float, side: float) -> float:
    """Exact anchor-to-anchor distance of the coil on ``side`` (+1 left, -1 right) at angle theta."""
    segs = p.segments()
    comp = [l / ei for l, ei in segs]
    total = sum(comp, 0.0)
    x = y = a = 0.0
    for (l, _), c in zip(segs, comp):
        phi = theta * c / total
        if abs(phi) < 1e-9:
            dx, dy = l, l * phi / 2.0
        else:
            dx, dy = l * math.sin(phi) / phi, l * (1.0 - math.cos(phi)) / phi
        x += dx * math.cos(a) - dy * math.sin(a)
        y += dx * math.sin(a) + dy * math.cos(a)
        a += phi
    off = side * p.coil_offset_m
    bx = x - off * math.sin(a)
    by = y + off * math.cos(a)
    ax, ay = -p.coil_reach_behind_m, off
    return math.hypot(bx - ax, by - ay)


@lru_cache(maxsize=32)
def _fit_chord(p: BeamParams) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Even and odd polynomial parts of the left coil's anchor distance in theta,
    chord_L(theta) = E(theta^2) + theta O(theta^2), least squares on Chebyshev nodes over 1.05 times the
    angle range. Degree 8 is within 10 nm of the exact geometry for the three beams (checked here:
    the fit is refused beyond 1 um)."""
    lim = p.angle_limit_rad * 1.05
    n = 201
    th = lim * np.cos(np.pi * (np.arange(n) + 0.5) / n)  # Chebyshev nodes
    ch = np.array([_anchor_chord(p, float(t), +1.0) for t in th])
    coef = np.polynomial.polynomial.polyfit(th, ch, 8)
    grid = np.linspace(-lim, lim, 241)
    exact = np.array([_anchor_chord(p, float(t), +1.0) for t in grid])
    err = float(np.max(np.abs(np.polynomial.polynomial.polyval(grid, coef) - exact)))
    if err > 1e-6:
        raise ValueError(f"coil geometry fit error {err:.2e} m: geometry too far from smooth")
    return tuple(float(c) for c in coef[0::2]), tuple(float(c) for c in coef[1::2])


class Beam:
    """One beam on the rig with its two coils and two gauges.

    ``step(dt_s, current_left_a, current_right_a)`` advances the rig by ``dt_s`` with the two coil
    currents held; the left coil bends the beam to positive angles. Observables: ``angle_rad`` (the
    scale angle) and ``angular_velocity``, ``span_angle_rad`` (what the gauges span),
    ``span_angular_velocity``, ``outside_deflection_rad`` (their difference), ``left_coil`` / ``right_coil`` (``plants.sma.SMACoil``),
    ``left_gauge`` / ``right_gauge`` (``plants.strain_gauge.StrainGauge``) and
    ``gauge_resistances_ohm()``. Instruments: ``scale`` (``AngleScale``) and ``jig`` (``AngleJig``).
    ``rng`` (a ``numpy.random.Generator``, an int seed or None for seed 0) feeds the scale's noise.
    """

    def __init__(self, params: BeamParams | str = "prismatic", rng: np.random.Generator | int | None = None):
        if isinstance(params, str):
            params = BEAMS[params]
        self.params = p = params
        self.left_coil = SMACoil(p.coil, length_m=p.coil.installed_length_m)
        self.right_coil = SMACoil(p.coil, length_m=p.coil.installed_length_m)
        self.left_gauge = StrainGauge(p.gauge, side=+1)
        self.right_gauge = StrainGauge(p.gauge, side=-1)
        self._even, self._odd = _fit_chord(p)
        self._lead = p.lead_length_m
        self._kb = p.bending_stiffness_nm_rad
        self._k1 = p.creep_stiffness_nm_rad
        self._ks = p.strut_stiffness_nm_rad
        self._kbs = self._kb + self._ks
        g = p.gauge
        self._gy = g.offset_m
        self._gea = g.modulus_pa * g.section_m2
        self._gyea = self._gy * self._gea
        self._gpre = g.prestrain
        self._gk = g.offset_m / g.rest_length_m
        self._kg = 2.0 * self._gea * self._gk * self._gy
        self._j = p.inertia_kgm2
        self._c = p.damping_nms_rad
        self._fr = p.friction_torque_nm
        self._stat = p.static_friction_ratio
        self._lim = p.angle_limit_rad
        self._tv = p.span_creep_time_s
        self._to = p.creep_time_s
        self._kout = p.outside_stiffness_nm_rad
        self._ko1 = p.creep_fraction * self._kout
        self._ro = self._kout / ((self._kout + self._ko1) * self._to)  # free recovery rate, 1/s
        self._phi_v = 0.0  # creep state of the outside
        self._kink = p.kink_moment_drop_nm
        self._kink_lo = p.kink_angle_rad - 0.5 * p.kink_width_rad
        self._kink_w = p.kink_width_rad
        self._theta = 0.0
        self._omega = 0.0
        self._theta_v = 0.0
        self._held: float | None = None
        self._jig_torque = 0.0
        self._quiet = False  # stuck at rest with unpowered martensitic coils: steps are cheap
        self._quiet_creep = 1.0
        self._rev_l = self._rev_r = -1
        self.time_s = 0.0
        if rng is None or isinstance(rng, (int, np.integer)):
            rng = np.random.default_rng(0 if rng is None else int(rng))
        self.rng = rng
        child = rng.spawn(1)[0] if hasattr(rng, "spawn") else np.random.default_rng(int(rng.integers(2**63)))
        self.scale = AngleScale(self, rng=child)
        self.jig = AngleJig(self)

    # ------------------------------------------------------------------------------- geometry
    def _chords(self, th: float) -> tuple[float, float, float, float]:
        """Anchor distances of the left and right coils and their derivatives at angle th."""
        e0, e1, e2, e3, e4 = self._even
        o0, o1, o2, o3 = self._odd
        u = th * th
        ev = e0 + u * (e1 + u * (e2 + u * (e3 + u * e4)))
        dev = 2.0 * th * (e1 + u * (2.0 * e2 + u * (3.0 * e3 + u * 4.0 * e4)))
        od = o0 + u * (o1 + u * (o2 + u * o3))
        dod = od + 2.0 * u * (o1 + u * (2.0 * o2 + u * 3.0 * o3))
        to = th * od
        return ev + to, dev + dod, ev - to, dev - dod

    def coil_lengths_m(self, theta_rad: float | None = None) -> tuple[float, float]:
        """Lengths of the left and right coils at an angle (default: the present one)."""
        th = self._theta if theta_rad is None else theta_rad
        cl, _, cr, _ = self._chords(th)
        return cl - self._lead, cr - self._lead

    # ------------------------------------------------------------------------------- dynamics
    def _kink_torque(self, th: float) -> tuple[float, float]:
        """Snap-through torque (in the direction of th) and its slope d/d|th| (<= 0 means softening)."""
        a = th if th >= 0.0 else -th
        x = (a - self._kink_lo) / self._kink_w
        if x <= 0.0:
            return 0.0, 0.0
        if x >= 1.0:
            m = self._kink
            return (m if th >= 0.0 else -m), 0.0
        m = self._kink * x * x * (3.0 - 2.0 * x)
        s = self._kink * 6.0 * x * (1.0 - x) / self._kink_w
        return (m if th >= 0.0 else -m), s

    def static_torque_nm(self, theta_rad: float | None = None) -> float:
        """Net torque on the span at rest at a span angle (default: the present one) with the coils'
        present phases: coils, gauges, span, struts, kink and the span's creep in its present state; no
        damping, no friction and not the outside (the jig's torque, ``jig_torque_nm``)."""
        th = self._theta if theta_rad is None else theta_rad
        cl, dl, cr, dr = self._chords(th)
        fl = self.left_coil.force_at(cl - self._lead)
        fr = self.right_coil.force_at(cr - self._lead)
        eg = self._gpre
        tl = eg - self._gk * th
        tr = eg + self._gk * th
        tq = -fl * dl - fr * dr + self._gy * self._gea * ((tl if tl > 0 else 0.0) - (tr if tr > 0 else 0.0))
        thv = self._theta_v
        if self._quiet:
            thv = self._theta + (thv - self._theta) * self._quiet_creep
        tq -= (self._kb + self._ks) * th + self._k1 * (th - thv)
        if self._kink:
            tq += self._kink_torque(th)[0]
        return tq

    def step(self, dt_s: float, current_left_a: float, current_right_a: float) -> float:
        """Advance by ``dt_s`` with the coil currents held; return the span angle (rad)."""
        lc = self.left_coil
        rc = self.right_coil
        if self._quiet:
            if (current_left_a == 0.0 and current_right_a == 0.0
                    and lc._rev == self._rev_l and rc._rev == self._rev_r):
                # stuck by friction with both coils unpowered and all martensite: their forces are
                # fixed, only their temperatures fall (exactly as SMACoil.step would) and the creep
                # relaxes (deferred, one factor per step), which cannot unstick the beam
                lc._t = lc._tamb + (lc._t - lc._tamb) / (1.0 + dt_s * lc._hs / lc._mc)
                rc._t = rc._tamb + (rc._t - rc._tamb) / (1.0 + dt_s * rc._hs / rc._mc)
                lc._current = rc._current = 0.0
                self._quiet_creep /= 1.0 + dt_s / self._tv
                if self._phi_v:
                    self._phi_v /= 1.0 + dt_s * self._ro
                self.time_s += dt_s
                return self._theta
            self._wake()
        th = self._theta
        chord_l, dl, chord_r, dr = self._chords(th)   # coil anchor distances and their slopes
        lead = self._lead
        fl = lc.step(dt_s, current_left_a, chord_l - lead)
        fr = rc.step(dt_s, current_right_a, chord_r - lead)
        # creep state (implicit): relaxes towards the present angle
        a = dt_s / self._tv
        thv = (self._theta_v + a * th) / (1.0 + a)
        self._theta_v = thv
        eg = self._gpre
        gk = self._gk
        tl = eg - gk * th
        tr = eg + gk * th
        tq = -fl * dl - fr * dr + self._gyea * ((tl if tl > 0.0 else 0.0) - (tr if tr > 0.0 else 0.0))
        k1 = self._k1
        kb = self._kbs
        tq -= kb * th + k1 * (th - thv)
        if self._kink and (th > self._kink_lo or th < -self._kink_lo):
            tq += self._kink_torque(th)[0]
        self.time_s += dt_s
        # restoring stiffness taken implicitly: span, struts, creep, gauges, coil spring rates
        kimp = kb + k1 / (1.0 + a) + self._kg
        kimp += lc._kt * dl * dl + rc._kt * dr * dr  # the coils' tangent rates (the plateau's if de-twinning)
        held = self._held
        if held is not None:
            # the jig holds the moving bone L_free beyond the bracket; the bone between them bends under
            # the holding torque (a Zener element of its own: the bone's elasticity and creep)
            phi = held - th
            ao = dt_s / self._to
            phv = (self._phi_v + ao * phi) / (1.0 + ao)
            self._phi_v = phv
            ko1 = self._ko1
            tq += self._kout * phi + ko1 * (phi - phv)
            kimp += self._kout + ko1 / (1.0 + ao)
        j = self._j
        w = self._omega
        den = 1.0 + dt_s * (self._c + dt_s * kimp) / j
        wf = (w + dt_s * tq / j) / den
        df = dt_s * self._fr / (j * den)
        if -_STICK_BAND < w < _STICK_BAND and -df * self._stat < wf < df * self._stat:
            w = 0.0  # at (or crawling near) rest below the static friction: stuck (Karnopp)
        elif wf > df:
            w = wf - df
        elif wf < -df:
            w = wf + df
        else:
            w = 0.0
        th += dt_s * w
        lim = self._lim
        if th > lim:
            th = lim
            if w > 0.0:
                w = 0.0
        elif th < -lim:
            th = -lim
            if w < 0.0:
                w = 0.0
        self._theta = th
        self._omega = w
        if held is not None:
            phi = held - th
            self._jig_torque = self._kout * phi + self._ko1 * (phi - self._phi_v)
        elif self._phi_v:
            # free: nothing loads the outside; its creep recovers (massless Zener at zero moment)
            phv = self._phi_v / (1.0 + dt_s * self._ro)
            self._phi_v = phv if (phv > 1e-12 or phv < -1e-12) else 0.0
        if (w == 0.0 and current_left_a == 0.0 and current_right_a == 0.0 and self._held is None
                and lc._xi == 1.0 and rc._xi == 1.0):
            # stuck now and still stuck once the creep has fully relaxed: the torque moves
            # monotonically between the two, so the beam stays put until something changes
            fr = self._fr * self._stat
            relaxed = tq + k1 * (th - thv)
            if -fr < tq < fr and -fr < relaxed < fr:
                self._quiet = True
                self._quiet_creep = 1.0
                self._rev_l = lc._rev
                self._rev_r = rc._rev
        return th

    def _wake(self) -> None:
        """Leave the quiet state: apply the creep relaxation deferred over the skipped steps."""
        th = self._theta
        self._theta_v = th + (self._theta_v - th) * self._quiet_creep
        self._quiet = False

    # ----------------------------------------------------------------------------- observables
    @property
    def angle_rad(self) -> float:
        """Scale angle (rad): the moving end relative to the clamp, positive towards the left coil."""
        if self._held is not None:
            return self._held
        return self._theta + self.outside_deflection_rad

    @property
    def outside_deflection_rad(self) -> float:
        """Bending of the moving bone's outer part (scale angle minus span angle)."""
        if self._held is not None:
            return self._held - self._theta
        phv = self._phi_v
        return 0.0 if phv == 0.0 else self._ko1 * phv / (self._kout + self._ko1)

    @property
    def span_angle_rad(self) -> float:
        """Angle the gauges span: the moving sensor bracket relative to the fixed one."""
        return self._theta

    @property
    def angular_velocity(self) -> float:
        """d(scale angle)/dt (rad/s): 0 while the jig holds the end."""
        return self._omega if self._held is None else 0.0

    @property
    def span_angular_velocity(self) -> float:
        """d(span angle)/dt (rad/s)."""
        return self._omega

    @property
    def coils(self) -> tuple[SMACoil, SMACoil]:
        """(left, right)."""
        return self.left_coil, self.right_coil

    @property
    def gauges(self) -> tuple[StrainGauge, StrainGauge]:
        """(left, right)."""
        return self.left_gauge, self.right_gauge

    def gauge_resistances_ohm(self) -> tuple[float, float]:
        """Resistances of the left and right gauges at the present angle (seed eq. 3.8)."""
        th = self._theta
        self.left_gauge.set_angle_rad(th)
        self.right_gauge.set_angle_rad(th)
        return self.left_gauge.resistance_ohm, self.right_gauge.resistance_ohm

    def coil_temperatures_k(self) -> tuple[float, float]:
        return self.left_coil.temperature_k, self.right_coil.temperature_k

    @property
    def electrical_power_w(self) -> float:
        """Joule power in both coils at the last step's currents."""
        return self.left_coil.power_w + self.right_coil.power_w

    @property
    def held(self) -> bool:
        """True while the jig holds the beam."""
        return self._held is not None

    @property
    def jig_torque_nm(self) -> float:
        """Torque the jig applies to hold the beam: the moment the outside carries (0 when released)."""
        return self._jig_torque if self._held is not None else 0.0

    # ------------------------------------------------------------------------ instrument access
    def _hold(self, angle_rad: float) -> None:
        a = float(angle_rad)
        if not (-self._lim <= a <= self._lim):
            raise ValueError(f"jig angle {math.degrees(a):.1f} deg outside the +-{math.degrees(self._lim):.0f} deg range")
        if self._quiet:
            self._wake()
        self._held = a
        phi = a - self._theta
        self._jig_torque = self._kout * phi + self._ko1 * (phi - self._phi_v)

    def _release(self) -> None:
        if self._quiet:
            self._wake()
        self._held = None
        self._jig_torque = 0.0


class AngleScale:
    """The printed angular scale under the beam (seed sects. 4.5.1, 4.6): reads the true angle with a
    Gaussian reading error, rounded to the scale's divisions. Both are estimates (the seed gives
    neither): 1 deg divisions, 0.5 deg reading noise."""

    def __init__(self, beam: Beam, resolution_rad: float = math.radians(1.0), noise_rad: float = math.radians(0.5),
                 rng: np.random.Generator | None = None):
        if resolution_rad < 0 or noise_rad < 0:
            raise ValueError("scale resolution and noise must be >= 0")
        self.beam = beam
        self.resolution_rad = float(resolution_rad)
        self.noise_rad = float(noise_rad)
        self.rng = np.random.default_rng(0) if rng is None else rng

    def read_rad(self) -> float:
        """One reading of the joint angle (rad)."""
        a = self.beam.angle_rad
        if self.noise_rad:
            a += self.noise_rad * float(self.rng.standard_normal())
        if self.resolution_rad:
            a = round(a / self.resolution_rad) * self.resolution_rad
        return a

    def read_deg(self) -> float:
        return math.degrees(self.read_rad())


class AngleJig:
    """The calibration jig (seed sect. 4.6: the structure "was held at angles between -60 and 60 deg"):
    ``hold(angle_rad)`` clamps the moving bone ``jig_free_length_m`` beyond its sensor bracket at a scale
    angle (at once: the span then follows behind the compliant outside), ``release()`` frees it."""

    def __init__(self, beam: Beam):
        self.beam = beam

    def hold(self, angle_rad: float) -> None:
        self.beam._hold(angle_rad)

    def release(self) -> None:
        self.beam._release()

    @property
    def holding(self) -> bool:
        return self.beam.held

    @property
    def torque_nm(self) -> float:
        """Torque the jig applies to the beam."""
        return self.beam.jig_torque_nm


_JOINTED: dict[str, Any] = dict(joint_length_m=0.008, joint_width_m=0.005)

BEAMS: dict[str, BeamParams] = {
    "prismatic": BeamParams(name="prismatic"),
    "nonprismatic": BeamParams(name="nonprismatic", joint_modulus_pa=SMOOTH_SIL_935_PA, **_JOINTED,
                               kink_moment_drop_nm=2.15e-3),
    "nonhomogeneous": BeamParams(name="nonhomogeneous", joint_modulus_pa=DRAGON_SKIN_10_SLOW_PA, **_JOINTED,
                                 joint_creep_fraction=DRAGON_SKIN_10_SLOW_CREEP_FRACTION),
}
"""The three beams of seed sect. 4.2.1."""
