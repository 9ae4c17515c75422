"""`softloop skin …`: usage and value errors are one line and exit 2 before a port is opened."""

import pytest

from host.cli import main
from host.skin import LAB_LAYOUTS
from host.skin_calibration import ActuatorFit, Calibration, SkinCalibration, fit_sensor


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def cal_file(tmp_path):
    lay = LAB_LAYOUTS[0]
    sens = {a: fit_sensor([0.095, 0.12], [27000, 32000], address=a, name=lay.sensor_name(a)) for a in lay.boards}
    acts = {a: ActuatorFit(a, lay.actuator_name(a), (0.0, 0.2, 0.0, 0.0, 0.0)) for a in lay.regulators}
    p = tmp_path / "cal.json"
    Calibration((SkinCalibration(lay, sens, acts, (0.09, 0.09), 0.0, 0.0175, (0.1,) * 4),)).save(p)
    return p


def test_feedforward_without_a_stiffness_is_refused(capsys, cal_file):
    code, _, err = run(capsys, "--port", "/dev/nonexistent-port", "skin", "track", "--calibration", str(cal_file),
                       "--controller", "feedforward")
    assert code == 2 and err.count("\n") == 1 and "has no learned Kb" in err


def test_bad_values(capsys, cal_file, tmp_path):
    code, _, err = run(capsys, "--port", "x", "skin", "track", "--calibration", str(cal_file), "--trajectory", "zigzag")
    assert code == 2 and "invalid choice" in err
    code, _, err = run(capsys, "--port", "x", "skin", "track", "--calibration", str(cal_file), "--controller",
                       "feedback", "--kb", "60")
    assert code == 2 and "--kb is for the feedforward" in err
    # options that would be ignored are refused
    code, _, err = run(capsys, "--port", "x", "skin", "track", "--calibration", str(cal_file), "--learn", "--kb", "60")
    assert code == 2 and err.count("\n") == 1 and "give --kb (a generalized model) or --learn, not both" in err
    code, _, err = run(capsys, "--port", "x", "skin", "track", "--calibration", str(cal_file), "--learn",
                       "--controller", "feedback")
    assert code == 2 and "--learn is for the feedforward and combined controllers" in err
    code, _, err = run(capsys, "--port", "x", "skin", "track", "--calibration", str(cal_file), "--kb", "1e300")
    assert code == 2 and err.count("\n") == 1 and "is not a soft segment's bending stiffness (at most 10000" in err
    for extra, message in ((["--trajectory", "spiral", "--phi", "45"], "--phi goes with --trajectory step"),
                           (["--trajectory", "square", "--band", "0.5"], "--band goes with --trajectory step"),
                           (["--kappa", "1e9"], "curvature 1e+09 1/m is beyond a half circle of the 100 mm segment "
                                                "(at most π / l_seg = 31.4 1/m)")):
        code, _, err = run(capsys, "--port", "x", "skin", "track", "--calibration", str(cal_file), "--kb", "60", *extra)
        assert code == 2 and err.count("\n") == 1 and message in err, err
    code, _, err = run(capsys, "--port", "/dev/nonexistent-port", "skin", "estimate", "--calibration", str(cal_file),
                       "--pressures=31,0,0,0")
    assert code == 2 and err.count("\n") == 1 and "pressure 31 psi is outside 0-30 psi" in err, err
    code, _, err = run(capsys, "--port", "/dev/nonexistent-port", "skin", "track", "--calibration", str(cal_file),
                       "--kb", "60", "--max-psi", "31")
    assert code == 2 and "--max-psi 31 is above the regulator sensor's 30 psi" in err, err
    code, _, err = run(capsys, "--port", "x", "skin", "estimate", "--calibration", str(cal_file), "--pressures", "1,2,3")
    assert code == 2 and "four pressures" in err
    code, _, err = run(capsys, "--port", "x", "skin", "learn", "--calibration", str(tmp_path / "none.json"))
    assert code == 2 and "cannot read calibration" in err
    code, _, err = run(capsys, "--port", "x", "skin", "track", "--calibration", str(cal_file), "--kb", "60",
                       "--csv", str(tmp_path / "no" / "such.csv"))
    assert code == 2 and "no such directory" in err
