"""The robotic-skin rigs of seed chapters 6-8: regulators' chambers <-> skin robot <-> capacitive boards."""

import pytest

from bus.clock import MS, S
from firmware_sim.pic_regulator import REG
from firmware_sim.rig import RigError, build_rig
from firmware_sim.skin_link import LENGTH_EPS_M

RIGS = ["skin-1seg", "skin-2seg", "skin-twist"]


def started(name="skin-1seg", **overrides):
    rig = build_rig(name, {k: str(v) for k, v in overrides.items()})
    rig.start()
    return rig


def read_count(rig, address):
    """A 2-byte read as the lab's driver does it; returns the board's previous count."""
    bus = rig.bus
    bus.start()
    ack, _ = bus.address(address, read=True)
    assert ack
    hi, _ = bus.read(True)
    lo, _ = bus.read(False)
    bus.stop()
    return hi * 256 + lo


def settled_count(rig, address):
    read_count(rig, address)                    # starts a measurement of the present length
    rig.sim.run(until=rig.sim.now + 20 * MS)    # longer than any measurement (8.2 ms)
    return read_count(rig, address)


def write_registers(rig, address, index, *values):
    bus = rig.bus
    bus.start()
    bus.address(address, read=False)
    for b in (index, *values):
        bus.write(b)
    bus.stop()


def manual(rig, address, state):
    """Manual mode and a valve state (0 release, 1 hold, 2 inflate), written as the host would."""
    write_registers(rig, address, REG["OPERATION_MODE"], 1)
    write_registers(rig, address, REG["DESIRED_STATE"], state)


INFLATE, HOLD = 2, 1


@pytest.mark.parametrize("name", RIGS)
def test_builtin_skin_rigs_build_and_describe(name):
    rig = started(name)
    robot = rig.skin_robots["robot"]
    d = rig.describe()
    kinds = [x["kind"] for x in d["devices"]]
    assert kinds.count("capacitive-board") == robot.n_sensors
    assert kinds.count("pic-regulator") == robot.n_actuators
    assert {"tensile_fixture", "actuator_fixture", "camera", "ruler"} <= set(d["instruments"])
    # every chamber takes its actuator's length from the robot
    for chamber, length in zip(rig.skin_links["robot"].chambers, robot.actuator_lengths_m()):
        assert chamber.imposed_length_m == pytest.approx(length, abs=LENGTH_EPS_M)


def test_material_is_a_bare_rig_parameter():
    rig = build_rig("skin-1seg", {"material": "smoothsil935"})
    assert rig.config["skin_robot"][0]["material"] == "smoothsil935"
    with pytest.raises(RigError, match="unknown segment material 'rubber'"):
        build_rig("skin-1seg", {"material": "rubber"})
    with pytest.raises(RigError, match="preset 'skin-2seg' fixes its segments' materials"):
        build_rig("skin-2seg", {"material": "smoothsil935"})
    segments = build_rig("skin-2seg").describe()["devices"]
    assert [d["segments"] for d in segments if d["kind"] == "skin-robot"] == [
        [build_rig("skin-1seg", {"material": "smoothsil935"}).skin_robots["robot"].params.segments[0].material.name,
         build_rig("skin-1seg").skin_robots["robot"].params.segments[0].material.name]]


def test_inflating_actuator_1_shortens_the_sensor_under_it_and_the_board_reads_it():
    rig = started()
    robot = rig.skin_robots["robot"]
    run = lambda s: rig.sim.run(until=rig.sim.now + int(s * S))  # noqa: E731
    run(1.0)
    before = settled_count(rig, 20)
    l_before = robot.sensor_lengths_m()[0]
    manual(rig, 10, INFLATE)                    # regulator 10 fills actuator 1 (over sensor 1)
    run(0.5)
    manual(rig, 10, HOLD)
    run(2.0)
    assert rig.actuators["skin1.a1"].pressure_pa > 20e3
    kx, ky = robot.curvatures_xy_per_m()[0]
    assert abs(ky) > 0.3                        # actuator 1 bends the segment about x (eq. 7.1b)
    assert robot.sensor_lengths_m()[0] < l_before - 1e-3
    after = settled_count(rig, 20)
    assert after < before - 150                 # ~190 IC/mm (Tables C.4-C.5)


def test_tensile_fixture_holds_a_loose_sensor_and_the_count_is_linear_in_length():
    rig = started()
    fixture = rig.instruments["tensile_fixture"]
    counts = []
    lengths = [0.095, 0.1075, 0.120]            # 7.3.1: 95 to 120 mm
    for length in lengths:
        fixture.hold(21, length)
        counts.append(settled_count(rig, 21))
    a0 = (counts[2] - counts[0]) / ((lengths[2] - lengths[0]) * 1e3)
    assert 140 < a0 < 240                       # IC/mm, Tables C.4-C.5 (152-228) with noise
    mid = (counts[0] + counts[2]) / 2
    assert counts[1] == pytest.approx(mid, abs=20)
    fixture.release()
    free = settled_count(rig, 21)
    assert abs(free - counts[0]) > 50           # back on the segment, at its own length
    with pytest.raises(ValueError, match="no capacitive board at I2C address 99"):
        fixture.hold(99, 0.1)


def test_actuator_fixture_reads_a_force_that_grows_with_pressure():
    rig = started()
    fixture = rig.instruments["actuator_fixture"]
    rest = rig.skin_robots["robot"].curvatures_xy_per_m()[0]
    fixture.hold(11, 0.100)                     # the actuator regulator 11 fills, held at 100 mm
    assert rig.actuators["skin1.a2"].length_m == pytest.approx(0.100)
    f0 = fixture.force_n()
    manual(rig, 11, INFLATE)
    rig.sim.run(until=rig.sim.now + int(0.3 * S))
    manual(rig, 11, HOLD)
    rig.sim.run(until=rig.sim.now + int(1.0 * S))
    assert rig.actuators["skin1.a2"].length_m == pytest.approx(0.100)   # the robot no longer moves it
    assert fixture.force_n() > f0 + 5.0
    # off its skin, the inflated actuator does not bend the segment
    assert rig.skin_robots["robot"].curvatures_xy_per_m()[0] == pytest.approx(rest, abs=1e-3)
    fixture.release()
    rig.sim.run(until=rig.sim.now + int(0.1 * S))
    robot_len = rig.skin_robots["robot"].actuator_lengths_m()[1]
    assert rig.actuators["skin1.a2"].length_m == pytest.approx(robot_len, abs=LENGTH_EPS_M)


def test_camera_and_ruler_speak_the_hosts_format():
    rig = started("skin-2seg")
    shot = rig.instruments["camera"].capture()
    assert len(shot["segments"]) == 2 and set(shot["segments"][0]) == {"kx_per_m", "ky_per_m"}
    assert len(shot["tip_m"]) == 3
    ruler = rig.instruments["ruler"]
    assert ruler.delta_skin_m(1) >= 0.0 and ruler.delta_skin_m(2) >= 0.0
    with pytest.raises(ValueError, match="skins 1..2"):
        ruler.delta_skin_m(3)


SKIN = """name = "s"
seed = 1
[[skin_robot]]
name = "robot"
preset = "skin-1seg"
""" + "".join(f"""
[[regulator]]
name = "r{k}"
address = {10 + k}
actuator = "a{k}"

[[actuator]]
name = "a{k}"
rest_length_m = 0.12
diameter_m = 0.00635
robot = "robot"
robot_actuator = {k}
""" for k in range(4)) + """
[[capsensor]]
name = "c0"
address = 20
robot = "robot"
sensor = 0
"""


@pytest.mark.parametrize("change, msg", [
    (('preset = "skin-1seg"', 'preset = "skin-9seg"'), r"rig.toml:5: unknown skin robot preset 'skin-9seg'"),
    (("sensor = 0", "sensor = 6"), r"rig.toml:\d+: robot 'robot' has sensors 0..5, not 6"),
    (('robot = "robot"\nsensor', 'robot = "robo"\nsensor'), r"rig.toml:\d+: capsensor 'c0' reads unknown skin robot"),
    (('robot = "robot"\nrobot_actuator = 3\n', ''), r"robot 'robot' has actuators without a chamber: skin1.A4"),
    (("robot_actuator = 3", "robot_actuator = 7"), r"rig.toml:\d+: robot 'robot' has actuators 0..3, not 7"),
    (("address = 20", "address = 13"), r"rig.toml:\d+: .*13"),
    (("robot_actuator = 3", "robot_actuator = 0"), r"rig.toml:\d+: actuator 0 of robot 'robot' is taken by both 'a0' and 'a3'"),
])
def test_broken_skin_rig_files_name_file_and_line(tmp_path, change, msg):
    path = tmp_path / "rig.toml"
    path.write_text(SKIN.replace(*change))
    with pytest.raises(RigError, match=msg):
        build_rig(str(path))


def test_a_good_hand_written_skin_rig_builds(tmp_path):
    path = tmp_path / "rig.toml"
    path.write_text(SKIN)
    rig = build_rig(str(path))
    assert sorted(rig.bus.targets()) == [10, 11, 12, 13, 20]


def test_the_twisting_skin_twists_the_segment_and_the_parallel_skin_does_not():
    """Issue 3 / Fig. 8.11: the same pair of actuators inflated through their regulators (manual
    inflate, then hold) twists the segment under a twisting skin and leaves it untwisted under a
    parallel one."""
    twist = {}
    for name in ("skin-twist", "skin-2seg"):
        rig = started(name)
        for address in (10, 12):                # actuators 1 and 3 of the first skin
            manual(rig, address, INFLATE)
        rig.sim.run(until=rig.sim.now + int(0.3 * S))
        for address in (10, 12):
            manual(rig, address, HOLD)
        rig.sim.run(until=rig.sim.now + int(1.5 * S))
        assert rig.actuators["skin1.a1"].pressure_pa > 50e3
        twist[name] = rig.skin_robots["robot"].segment_states()[0][3]      # alpha, rad
    assert abs(twist["skin-twist"]) > 0.1
    assert abs(twist["skin-2seg"]) < 1e-6


def test_buckling_is_logged_once_per_episode_and_traced(caplog):
    """Eq. 8.31: all four McKibbens of skin-1seg pulling hard load the Dragon Skin segment beyond its
    Timoshenko buckling force (4.5 N); the link says so once, and again only after the load has
    fallen back below and risen again."""
    import logging
    records = []
    rig = build_rig("skin-1seg", trace=records.append)
    rig.start()
    robot = rig.skin_robots["robot"]
    with caplog.at_level(logging.WARNING, logger="firmware_sim.skin_link"):
        for episode in range(2):
            for a in (10, 11, 12, 13):
                manual(rig, a, INFLATE)
            rig.sim.run(until=rig.sim.now + 4 * S)
            [(segment, load, limit)] = robot.buckling()
            assert segment == 0 and load > limit == pytest.approx(robot.params.segments[0].buckling_force_n)
            for a in (10, 11, 12, 13):
                manual(rig, a, 0)
            rig.sim.run(until=rig.sim.now + 4 * S)
            assert robot.buckling() == []
    hits = [r for r in records if r.get("kind") == "buckling"]
    assert len(hits) == 2 and {r["segment"] for r in hits} == {1}
    assert all(r["load_n"] > r["limit_n"] for r in hits) and hits[1]["t_ns"] > hits[0]["t_ns"] + 4 * S
    assert caplog.text.count("exceeds the Timoshenko buckling force") == 2


def test_rig_chooses_radius_actuator_law_and_sensors():
    """`radius_mm`, `actuator_model` (eq. 8.6 polynomial or eq. 8.5 Chou-Hannaford) and `sensors`
    (ch7 / ch8) reach the plant, also as overrides of a built-in rig; bad values are one line."""
    from plants.skin import ChouHannafordActuator, PolynomialActuator
    rig = build_rig("skin-1seg", {"radius_mm": "20", "actuator_model": "chou-hannaford", "sensors": "ch8"})
    robot = rig.skin_robots["robot"]
    assert robot.params.segments[0].radius_m == pytest.approx(0.020)
    assert all(isinstance(i.actuator, ChouHannafordActuator) for i in robot.params.skins[0].interfaces)
    assert robot.params.skins[0].interfaces[0].sensor.initial_length_m == pytest.approx(0.090)    # ch8: 90 mm
    [desc] = [d for d in rig.describe()["devices"] if d["kind"] == "skin-robot"]
    assert desc["radius_mm"] == [20.0] and desc["actuator_model"] == "chou-hannaford"
    plain = build_rig("skin-1seg").skin_robots["robot"]
    assert plain.params.segments[0].radius_m == pytest.approx(0.0175)
    assert all(isinstance(i.actuator, PolynomialActuator) for i in plain.params.skins[0].interfaces)
    assert plain.params.skins[0].interfaces[0].sensor.initial_length_m == pytest.approx(0.080)    # ch7
    for key, value, msg in (("radius_mm", "200", "radius_mm must be 5..50 mm"),
                            ("actuator_model", "hydraulic", "unknown actuator model 'hydraulic'"),
                            ("sensors", "ch9", "unknown sensor set 'ch9'")):
        with pytest.raises(RigError) as e:
            build_rig("skin-1seg", {key: value})
        assert msg in str(e.value) and "skin-1seg.toml:" in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(RigError, match="skin-twist carries its own sensors"):
        build_rig("skin-twist", {"sensors": "ch7"})


def test_a_load_hovering_at_the_buckling_force_is_one_episode(caplog):
    """An episode ends only below BUCKLING_CLEAR_FRACTION of the force (a spiral that passes the
    limit back and forth draws one warning, not one per crossing)."""
    import logging
    from firmware_sim.skin_link import BUCKLING_CLEAR_FRACTION
    records = []
    rig = build_rig("skin-1seg", trace=records.append)
    link = rig.skin_links["robot"]
    limit = 4.5
    between = (BUCKLING_CLEAR_FRACTION + 1.0) / 2 * limit      # below the force, above the clearing level
    hover = [(0, 1.02 * limit, limit), (0, between, limit), (0, 1.01 * limit, limit)]
    with caplog.at_level(logging.WARNING, logger="firmware_sim.skin_link"):
        for near in hover:
            link._watch_buckling([near])
        assert len(records) == 1
        link._watch_buckling([])                      # below the clearing fraction: the episode ends
        link._watch_buckling([(0, 1.05 * limit, limit)])
    assert len(records) == 2 and caplog.text.count("exceeds the Timoshenko buckling force") == 2
