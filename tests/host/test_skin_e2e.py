"""End to end over the emulated skin rigs (`softloop://skin-1seg`, issue 3 section 5): calibrate ->
learn -> estimate -> track through the host's drivers in fast virtual time, the evidence of seed
7.4.1-7.4.2, and the faults of section 6 made as on a bench (a board's wires come off mid-run).

The calibration here is shortened (2 sensor sweeps in 5 mm steps, actuator holds every 5 mm) to keep
the suite quick; the CLI test runs the same commands a lab would type.

These tests skip only while the emulated rig does not exist yet (the check tries to open it)."""

from __future__ import annotations

import functools
import json
import math

import pytest

from host.errors import PortError
from host.firmata import Firmata

URL = "softloop://skin-1seg"


@functools.lru_cache(maxsize=None)
def _rig_missing(url: str = URL) -> str | None:
    try:
        Firmata.open(url, timeout_s=10).close()
    except PortError as exc:
        return str(exc)
    return None


pytestmark = pytest.mark.skipif(_rig_missing() is not None, reason=f"{URL} does not open yet: {_rig_missing()}")

QUICK = dict(sensor_repeats=2, sensor_lengths_mm=[95.0 + 5.0 * k for k in range(6)],
             actuator_lengths_mm=[110.0 - 5.0 * k for k in range(9)])


class Robot:
    def __init__(self, material: str):
        from host.skin import Skin, lab_layouts
        from host.skin_calibration import calibrate
        self.url = f"{URL}?material={material}"
        self.board = Firmata.open(self.url, timeout_s=10)
        self.cal = calibrate(self.board, lab_layouts(1), **QUICK)
        self.skins = [Skin(self.board, s.layout, s) for s in self.cal.skins]
        self._learned = None

    @property
    def learned(self):
        if self._learned is None:
            from dataclasses import replace
            from host.skin_learning import learn
            self._learned = learn(self.board, self.skins)
            for s, r in zip(self.skins, self._learned):
                s.calibration = replace(s.calibration, kb_n_m2=r.kb_n_m2)
        return self._learned

    def close(self):
        self.board.close()


@pytest.fixture(scope="module")
def dragon():
    r = Robot("dragonskin10")
    yield r
    r.close()


@pytest.fixture(scope="module")
def smooth():
    r = Robot("smoothsil935")
    yield r
    r.close()


def test_calibration_is_plausible(dragon):
    s = dragon.cal.skin(1)
    for f in s.sensors.values():
        assert f.a0 > 0 and f.rmse_ic < 100, f
    for f in s.actuators.values():
        assert f.rmse_n < 0.5, f
    assert 0.012 < s.radius_m < 0.022
    assert all(0.09 < l < 0.12 for l in s.rest_lengths_m)


def test_state_estimation_over_table_7_1(dragon):
    from host.skin_control import TABLE_7_1_PSI, hold_pressures
    errors = []
    for row in TABLE_7_1_PSI:
        (d,) = hold_pressures(dragon.board, dragon.skins, [list(map(float, row))])
        errors.append(d["error_per_m"])
    print("Table 7.1 estimation errors (1/m):", [round(e, 2) for e in errors])
    assert max(errors) <= 1.0


def test_learned_stiffness_dragon_skin_and_smooth_sil(dragon, smooth):
    kb_d = dragon.learned[0].kb_kn_mm2
    kb_s = smooth.learned[0].kb_kn_mm2
    print(f"learned Kb: Dragon Skin {kb_d:.1f}, Smooth-Sil {kb_s:.1f} kN mm^2")
    assert kb_d < kb_s
    assert kb_d == pytest.approx(65.0, rel=0.25)
    assert kb_s == pytest.approx(105.0, rel=0.25)


def _run(robot, controller, kb=None, ref=None):
    from host.skin_control import track
    from host.skin_references import step
    res = track(robot.board, robot.skins, ref or step(3.0, 0.0, 10.0, 1.0), controller, kb_n_m2=kb, truth=True)
    return res.report()[0]


def test_controller_ordering_on_smooth_sil(smooth):
    smooth.learned
    gen = _run(smooth, "feedforward", kb=0.060)
    ff = _run(smooth, "feedforward")
    fb = _run(smooth, "feedback")
    comb = _run(smooth, "combined")
    print("mean true error (1/m): generalized ff", gen["mean_true_error_per_m"], "learned ff",
          ff["mean_true_error_per_m"], "feedback", fb["mean_true_error_per_m"], "combined",
          comb["mean_true_error_per_m"])
    print("settling (s): ff", ff["settling_time_s"], "fb", fb["settling_time_s"], "combined", comb["settling_time_s"])
    assert gen["mean_true_error_per_m"] > ff["mean_true_error_per_m"]
    assert fb["mean_error_per_m"] < ff["mean_error_per_m"]
    assert comb["settling_time_s"] < fb["settling_time_s"]


def test_spiral_saturates_under_feedforward(dragon):
    from host.skin_control import track
    from host.skin_references import spiral
    dragon.learned
    res = track(dragon.board, dragon.skins, spiral(20.0, 6.0), "feedforward")
    rep = res.report()[0]
    assert rep["clamped_s"], rep


def _board_target(rig, address):
    for t in getattr(rig, "capsensors", {}).values():
        if getattr(t, "address", None) == address:
            return t
    for dev in rig.bus.targets.values() if isinstance(getattr(rig.bus, "targets", None), dict) else []:
        if getattr(dev, "address", None) == address:
            return dev
    pytest.skip("cannot find the board's I2C target in the rig")


def test_a_board_lost_mid_run_is_named_and_estimation_goes_on(dragon):
    from bus.clock import S
    from host.skin_control import track
    from host.skin_references import step
    dragon.learned
    rig = dragon.board.port.rig
    target = _board_target(rig, 23)                       # vertical sensor 4: the compressed side of +κx
    rig.sim.call_at(rig.sim.now + 3 * S, rig.bus.detach, target)
    try:
        res = track(dragon.board, dragon.skins, step(2.0, 0.0, 6.0, 1.0), "combined")
    finally:
        rig.bus.attach(target)
    assert any("vertical sensor 4 of skin 1" in e and "0x17" in e for e in res.events), res.events
    assert len(res.segments[0]) >= 55


def test_losing_both_sensors_of_an_axis_stops_and_vents(dragon):
    from bus.clock import S
    from host.skin_control import ControlStopped, track
    from host.skin_references import step
    dragon.learned
    rig = dragon.board.port.rig
    targets = [_board_target(rig, a) for a in (21, 23)]
    for t in targets:
        rig.sim.call_at(rig.sim.now + 3 * S, rig.bus.detach, t)
    try:
        with pytest.raises(ControlStopped) as e:
            track(dragon.board, dragon.skins, step(2.0, 0.0, 6.0, 1.0), "combined")
    finally:
        for t in targets:
            rig.bus.attach(t)
    text = str(e.value)
    assert "\n" not in text and "vertical sensor 2" in text and "vertical sensor 4" in text
    assert "actuators vented" in text


def test_cli_calibrate_learn_track(tmp_path, capsys):
    from host.cli import main
    cal = tmp_path / "skin.json"
    url = f"{URL}?material=smoothsil935"
    assert main(["--port", url, "skin", "calibrate", "--repeats", "1", "--sensor-step", "12.5",
                 "--actuator-step", "10", "--out", str(cal)]) == 0
    assert main(["--port", url, "skin", "learn", "--calibration", str(cal), "--out", str(cal)]) == 0
    capsys.readouterr()
    assert main(["--port", url, "--json", "skin", "track", "--calibration", str(cal), "--trajectory", "step",
                 "--controller", "combined", "--duration", "5", "--plot", str(tmp_path / "t.png"),
                 "--csv", str(tmp_path / "t.csv")]) == 0
    doc = json.loads(capsys.readouterr().out)
    seg = doc["segments"][0]
    assert seg["frames"] >= 45 and math.isfinite(seg["mean_error_per_m"])
    assert (tmp_path / "t.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "t.csv").read_text().startswith("time_s,kxd_1")
