"""The fits of 7.3.1 (IC = a0·l + a1) and eq. 7.3, eq. 7.4's radius, the calibration file, and the
operator's side of the procedure (prompts on stderr, answers on stdin), against hand-computed cases."""

import io
import json
import math

import numpy as np
import pytest

from host.errors import ExperimentError
from host.skin import LAB_LAYOUTS
from host.skin_calibration import (SENSOR_LENGTHS_MM, ACTUATOR_LENGTHS_MM, ActuatorFit, Calibration, Operator,
                                   SkinCalibration, TensileFixture, camera_offset, fit_actuator, fit_sensor,
                                   load_calibration, radius_eq_7_4)


def test_the_thesis_sweeps():
    assert SENSOR_LENGTHS_MM[0] == 95.0 and SENSOR_LENGTHS_MM[-1] == 120.0 and len(SENSOR_LENGTHS_MM) == 11
    assert ACTUATOR_LENGTHS_MM[0] == 110.0 and ACTUATOR_LENGTHS_MM[-1] == 70.0


def test_sensor_fit_by_hand():
    l = np.array(SENSOR_LENGTHS_MM) * 1e-3
    ic = 200.0 * l * 1e3 + 8000.0                       # 200 IC/mm, 8000 IC (inside Tables C.4-C.5)
    f = fit_sensor(l, ic, address=21, name="vertical sensor 2 of skin 1")
    assert (f.a0, f.a1) == pytest.approx((200.0, 8000.0))
    assert f.rmse_ic == pytest.approx(0.0, abs=1e-6)
    assert f.length_m(28000.0) == pytest.approx(0.100)   # (28000 − 8000)/200 mm
    assert f.counts(0.1) == pytest.approx(28000.0)
    assert (f.lo_m, f.hi_m) == pytest.approx((0.095, 0.120))
    with pytest.raises(ExperimentError, match="does not grow with length"):
        fit_sensor(l, -ic, name="vertical sensor 2 of skin 1")
    with pytest.raises(ValueError):
        fit_sensor([0.1, 0.1], [1.0, 2.0])


def test_actuator_fit_by_hand():
    b = (-3.0, 0.9, 0.02, -0.004, -0.0001)
    p, l = np.meshgrid([10.0, 15.0, 20.0, 25.0], ACTUATOR_LENGTHS_MM)
    p, l = p.ravel(), l.ravel()
    fit0 = ActuatorFit(10, "actuator 1", b)
    # eq. 7.3 at 20 psi, 100 mm: −3 + 18 + 2 − 8 − 1 = 8 N
    assert fit0.force_n(20.0, 100.0) == pytest.approx(8.0)
    # eq. 7.5 inverts it
    assert fit0.pressure_psi(8.0, 100.0) == pytest.approx(20.0)
    f = np.array([fit0.force_n(a, c) for a, c in zip(p, l)])
    fit = fit_actuator(p, l, f, address=10, name="actuator 1")
    assert fit.b == pytest.approx(b, rel=1e-6, abs=1e-9)
    with pytest.raises(ExperimentError, match="several pressures"):
        fit_actuator([10.0] * 6, [100.0] * 6, [1.0] * 6)


def test_eq_7_4():
    # r = 17.5 mm: circumference 110 mm = 82.5 mm of sensor + 27.5 mm of tabs
    assert radius_eq_7_4(0.0825) == pytest.approx(0.11 / (2 * math.pi))
    assert radius_eq_7_4(0.0825, 0.008) == pytest.approx(0.118 / (2 * math.pi))


def test_camera_offset():
    assert camera_offset([(3.0, 0.0), (0.0, 2.0)], [(4.5, 0.0), (0.0, 3.5)]) == pytest.approx(1.5)


def a_calibration():
    lay = LAB_LAYOUTS[0]
    sens = {a: fit_sensor([0.095, 0.12], [27000 + a, 32000 + a], address=a, name=lay.sensor_name(a))
            for a in lay.boards}
    acts = {a: ActuatorFit(a, lay.actuator_name(a), (1.0, 2.0, 3.0, 4.0, 5.0), 0.1, 68) for a in lay.regulators}
    return Calibration((SkinCalibration(lay, sens, acts, (0.09, 0.091), 0.0, 0.0185, (0.1004, 0.1033, 0.1017, 0.0984),
                                        1.5, 0.065),), {"port": "test"})


def test_file_round_trip(tmp_path):
    cal = a_calibration()
    path = tmp_path / "skin.json"
    cal.save(path)
    doc = json.loads(path.read_text())
    assert doc["format"] == "softloop-skin-calibration" and doc["skins"][0]["kb_kn_mm2"] == pytest.approx(65.0)
    back = load_calibration(path)
    s = back.skin(1)
    assert s.sensors[21].a0 == pytest.approx(cal.skin(1).sensors[21].a0)
    assert s.actuator(4).b == (1.0, 2.0, 3.0, 4.0, 5.0)
    assert s.l_seg_m == pytest.approx(0.100950)
    assert s.estimator().rest_lengths == (0.1004, 0.1033, 0.1017, 0.0984)
    assert s.kb_n_m2 == 0.065


def test_bad_files(tmp_path):
    p = tmp_path / "x.json"
    p.write_text("{")
    with pytest.raises(ValueError, match="not JSON"):
        load_calibration(p)
    p.write_bytes(b"\xff\xfe\x00")  # a UTF-16 file, or not text at all: still one line naming the file
    with pytest.raises(ValueError, match=r"x\.json: not JSON \(not UTF-8 text: byte 0xFF at offset 0\)"):
        load_calibration(p)
    p.write_text(json.dumps({"format": "softloop-beam-calibration"}))
    with pytest.raises(ValueError, match="not a skin calibration"):
        load_calibration(p)
    with pytest.raises(ValueError, match="cannot read"):
        load_calibration(tmp_path / "missing.json")


@pytest.mark.parametrize("spoil, msg", [
    (lambda d: d["skins"][0]["sensors"][0].update(a0_ic_per_mm=0.0), "a0 must be a finite count per mm > 0"),
    (lambda d: d["skins"][0]["sensors"][0].update(a1_ic=float("nan")), "a1 finite"),
    (lambda d: d["skins"][0]["actuators"][0]["b"].update(b3=float("inf")), "coefficients must be finite"),
    (lambda d: d["skins"][0]["sensors"][0].update(range_m=[0.12, 0.095]), "from a shorter to a longer length"),
    (lambda d: d["skins"][0].update(sensors=[]), "skin 1: no fit for vertical sensor 1 of skin 1"),
    (lambda d: d["skins"][0]["sensors"][0].update(address=99), "a sensor fit at I2C address 99, which is not one"),
    (lambda d: d["skins"][0]["actuators"][0].update(address=999), "actuator fit at I2C address 999, which is not"),
    (lambda d: d["skins"][0]["layout"].update(vertical=[20, 21, 22, 999]), "I2C address 999 is not 7-bit"),
    (lambda d: d["skins"][0].update(rest_lengths_m=[0.1, 0.1, 0.1]), "four positive initial lengths"),
    (lambda d: d["skins"][0].update(radius_m=0.0), "segment radius must be positive"),
    (lambda d: d["skins"][0].update(kb_n_m2=-0.065), "learned Kb must be positive"),
    (lambda d: d["skins"][0]["sensors"][0].update(n=float("inf")), "cannot convert float infinity to integer"),
])
def test_a_hand_edited_calibration_that_cannot_be_used_is_refused_on_loading(tmp_path, spoil, msg):
    path = tmp_path / "skin.json"
    a_calibration().save(path)
    doc = json.loads(path.read_text())
    spoil(doc)
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=msg) as e:
        load_calibration(path)
    assert "\n" not in str(e.value)


class Loose:
    name = "vertical sensor 3 of skin 1"
    address = 22


def test_operator_prompts():
    err = io.StringIO()
    op = Operator(io.StringIO("\nabc\n12.5\n"), err)
    fx = TensileFixture(None, op)
    fx.hold(Loose(), 0.0975)
    assert "stretch vertical sensor 3 of skin 1 (board 22) to a gauge length of 97.5 mm" in err.getvalue()
    assert op.ask_number("force?") == 12.5          # "abc" is refused, asked again
    assert "not a number" in err.getvalue()
    with pytest.raises(ExperimentError, match="needs an operator"):
        op.ask("one more")
