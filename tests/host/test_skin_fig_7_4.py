"""Seed sect. 7.4.1 / Fig. 7.4a on the emulated rig: "A single actuator was set to 22 psi, recorded the
horizontal sensor lengths, and captured photos of segment ... From the measured curvature, the bending
stiffness of the different segments was calculated as 56, 82, and 135 [kN mm^2] for the 35, 40, and 45 mm
diameter segments" (Dragon Skin 10 Slow; the printed "kPa" is a typo for the unit of 7.4.2's figures).

The host does what the lab did: calibrate (eq. 7.3 fits, the radius from the horizontal sensors by eq. 7.4
with the ruler's Delta_skin), then each actuator alone at 22 psi with the camera's curvature (ImageJ on
photos) in eq. 7.2, the force from the actuator's eq. 7.3 fit at its eq. 7.6 length. The thesis does not
say which actuator; the mean of the four is compared.

The three segments are the rig's `skin-1seg` with its `radius_mm` parameter
(`softloop://skin-1seg?material=dragonskin10&radius_mm=20` for the 40 mm one).
"""

from __future__ import annotations

import math

import pytest

from host.firmata import Firmata

pytestmark = pytest.mark.slow

QUICK = dict(sensor_repeats=2, sensor_lengths_mm=[95.0 + 5.0 * k for k in range(6)],
             actuator_lengths_mm=[110.0 - 5.0 * k for k in range(9)])

#: sect. 7.4.1: segment diameter (mm) -> K_b (kN mm^2)
THESIS_KB_KN_MM2 = {35: 56.0, 40: 82.0, 45: 135.0}


def fig_7_4a(board, psi: float = 22.0, learn_too: bool = False) -> dict:
    """Calibrate, then each actuator alone at `psi`: camera curvature -> eq. 7.2 (kN mm^2 per actuator);
    with `learn_too` also 7.4.2's learning sequence (sensor curvature, 12 points)."""
    from host.skin import Skin, lab_layouts
    from host.skin_calibration import calibrate
    from host.skin_control import hold_pressures
    from host.skin_learning import actuator_length_eq_7_6
    cal = calibrate(board, lab_layouts(1), **QUICK).skins[0]
    skins = [Skin(board, cal.layout, cal)]
    kbs = []
    for i in (1, 2, 3, 4):
        ps = [0.0] * 4
        ps[i - 1] = psi
        (d,) = hold_pressures(board, skins, [ps])
        kx, ky = d["kx_true_per_m"], d["ky_true_per_m"]
        length = actuator_length_eq_7_6(i, kx, ky, cal.rest_lengths_m[i - 1], cal.radius_m)
        kbs.append(cal.radius_m * cal.actuator(i).force_n(psi, length * 1e3) / math.hypot(kx, ky) * 1e3)
    out = {"radius_m": cal.radius_m, "delta_skin_m": cal.delta_skin_m, "kb_kn_mm2": kbs,
           "mean_kn_mm2": sum(kbs) / len(kbs)}
    if learn_too:
        from host.skin_learning import learn
        (res,) = learn(board, skins)
        points: dict[float, list[float]] = {}
        for pt in res.points:
            points.setdefault(pt.setpoint_psi, []).append(pt.kb_n_m2 * 1e3)
        out.update(learned_kn_mm2=res.kb_kn_mm2, points=points)
    return out


@pytest.fixture(scope="module")
def measured():
    out = {}
    for diameter in (35, 40, 45):
        with Firmata.open(f"softloop://skin-1seg?material=dragonskin10&radius_mm={diameter / 2:g}",
                          timeout_s=10) as board:
            out[diameter] = fig_7_4a(board, learn_too=diameter == 35)
    for d, m in out.items():
        print(f"Fig. 7.4a, {d} mm Dragon Skin: r {m['radius_m'] * 1e3:.2f} mm (Delta_skin {m['delta_skin_m'] * 1e3:.1f} mm), "
              f"Kb at 22 psi {', '.join(f'{k:.1f}' for k in m['kb_kn_mm2'])} -> {m['mean_kn_mm2']:.1f} kN mm^2 "
              f"(thesis {THESIS_KB_KN_MM2[d]:.0f})")
    print(f"learned on 35 mm: {out[35]['learned_kn_mm2']:.1f} kN mm^2 (thesis 65); points by pressure "
          + "; ".join(f"{p:g} psi: " + " ".join(f"{v:.0f}" for v in vs) for p, vs in out[35]["points"].items()))
    return out


def test_stiffness_scales_with_the_diameter_as_fig_7_4a(measured):
    """The 40 and 45 mm segments' figures relative to the 35 mm one's: thesis 82 / 56 = 1.46 and 135 / 56
    = 2.41; measured 2026-12-15 1.55 and 2.34 (69, 107, 161) (E I alone, r^4: 1.71 and 2.73)."""
    kb = {d: measured[d]["mean_kn_mm2"] for d in (35, 40, 45)}
    for d in (35, 40, 45):
        assert measured[d]["radius_m"] == pytest.approx(d / 2e3 + 0.0011, abs=0.001)   # 7.4.1: r 18.6 on 17.5
    assert kb[35] < kb[40] < kb[45]
    for d in (40, 45):
        assert kb[d] / kb[35] == pytest.approx(THESIS_KB_KN_MM2[d] / THESIS_KB_KN_MM2[35], rel=0.10)


@pytest.mark.xfail(strict=True, reason=(
    "measured 2026-12-15: 69, 107 and 161 kN mm^2 at 22 psi on the 35, 40 and 45 mm segments against the thesis's "
    "56, 82 and 135 (+23, +30, +19 %). The host's eq. 7.3 fit of the plant's McKibben (Table C.2's polynomial, "
    "which reaches zero force at its free length, 90-93 mm at 15-25 psi, inside the 70-110 mm calibration sweep) "
    "overstates the force at the 92-96 mm where the actuator works by 0.7-1.9 N; with the polynomial itself the "
    "same procedure gives 58, 93 and 142 (tests/plants/test_skin_robot.py). A two-layer interface spring (1300 "
    "N/m, sect. 8.4.1) gives 55, 83 and 122 but lowers the learned means to 52 / 83 and reverses 7.4.2's "
    "generalized-versus-learned orderings (plants/skin_robot.py CH7_INTERFACE_STIFFNESS_N_M)"))
def test_stiffness_at_22_psi_by_camera_matches_fig_7_4a(measured):
    for d in (35, 40, 45):
        assert measured[d]["mean_kn_mm2"] == pytest.approx(THESIS_KB_KN_MM2[d], rel=0.15)


@pytest.mark.xfail(strict=True, reason=(
    "measured 2026-12-15 on the 35 mm segment: Kb at 22 psi by the camera 69 kN mm^2, learned (7.4.2's 12 points "
    "by the sensors) 65; the thesis's 56 is below its learned 65 (and 69, 55 in 7.4.2-7.4.3's other sessions). "
    "On this plant the point estimates rise with pressure (learned 49-54 at 15 psi, 60-70 at 18.5, 74-84 at 22): "
    "eq. 7.3 at eq. 7.6's length takes the force at a length longer than the actuator's by the interface's "
    "stretch T / k_int (eq. 8.11) and the McKibben's larger arm (6.6 against 1.1 mm outside the segment), and "
    "the McKibben's force-length slope, which multiplies that error, grows with pressure (Table C.2: 630 N/m at "
    "15 psi and 94 mm, 960 at 22 psi and 92 mm; eq. 8.5: dF/dl proportional to p); eq. 7.3's fit adds 0.7-1.9 N "
    "more at higher pressure. With the camera and the polynomial itself, on a rigid interface with the actuator "
    "on its sensor's curve and no gravity, the rise is 25.6 -> 28.0; as built it is 48.6 -> 68.7. No interface "
    "stiffness reverses it (1300 N/m: 40 -> 55 by the camera, learned 52). Chapter 6's Table 6.3 shows no "
    "monotonic trend either way (E 228, 195, 296 kPa at 10, 15, 20 psi on Dragon Skin)"))
def test_stiffness_at_22_psi_is_below_the_learned_mean(measured):
    assert measured[35]["mean_kn_mm2"] < measured[35]["learned_kn_mm2"]
