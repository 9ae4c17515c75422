"""Wiring between a skin robot (`plants/skin_robot.py`), the regulators' McKibben chambers and the
capacitive sensor boards, in virtual time.

- Pressures in, lengths out: at each tick the pneumatic side is brought up to now, the chambers'
  gauge pressures go to the robot, the robot moves towards its equilibrium for the elapsed time, and
  its actuator lengths are imposed on the chambers (so a bending segment changes the gas volume the
  regulators fill). A length change smaller than `LENGTH_EPS_M` is not passed on: 20 um of a 120 mm
  McKibben changes its gas volume by under 0.03 % and its pressure by under 80 Pa at 25 psi, a
  twelfth of the regulator's 1-count quantum (~1 kPa), while every change passed on wakes that
  chamber's pneumatic network.
- Capacitances out: a board's measurement takes its sensor's capacitance from the robot's state
  at the last tick (a zero-order hold of the robot at the tick rate).
- Ticks every `TICK_NS`. 10 ms is a seventh of the robot's 70 ms approach time to equilibrium
  (`plants/skin_robot.py`, which steps that lag exactly whatever the step), the host's 10 ms
  board slot (`host/capsensor.py`), and five of the regulators' 2 ms pneumatic ticks, whose pressures it samples.

Buckling: after each tick the robot's segments are checked against eq. 8.31 (`SkinRobot.buckling`);
a segment whose compressive load exceeds its Timoshenko buckling force is logged once per episode
and written to the rig's trace as a `{"kind": "buckling", ...}` record. An episode ends when the
load falls below `BUCKLING_CLEAR_FRACTION` of the force, so a load that hovers at the limit (a
spiral passing by) is one episode, not a warning per crossing. The plant itself does not buckle
(`plants/skin_robot.py`): the record says where its constant-curvature model leaves the seed's
design rule (sect. 8.2).

Instruments (`TensileFixtureControl`, `ActuatorFixtureControl`): the Instron of seed 7.3.1/7.3.2
addressed by the I2C address of the board the host knows the part by. While the fixture holds a
sensor, its board measures the loose sensor at the fixture's length instead of the skin's; while it
holds an actuator, the regulator's chamber keeps the fixture's length, the fixture's load cell
reads the actuator's force at the chamber's pressure, and the actuator is off its skin: the segment
feels no pull from it, whatever its pressure (the lab characterised loose actuators, 7.3.2).
`CameraControl` and `RulerControl` give the plant's camera and ruler (`plants/skin_instruments.py`)
the form the host reads: per segment curvatures and the tip, and Delta_skin of a skin numbered from 1.
"""

from __future__ import annotations

import logging
from typing import Any, Callable, Sequence

from bus.clock import MS, S, Event, Simulator
from firmware_sim.pneumatic_link import PneumaticLink
from plants.mckibben import McKibben

log = logging.getLogger(__name__)

#: how often the robot follows the pressures
TICK_NS = 10 * MS
#: smallest actuator length change passed on to the pneumatic chambers (see the module docstring)
LENGTH_EPS_M = 20e-6
#: a buckling episode ends below this fraction of the buckling force (see the module docstring)
BUCKLING_CLEAR_FRACTION = 0.9


class SkinLink:
    """One skin robot, its actuators' chambers (in the robot's actuator order) and, chamber by
    chamber, the pneumatic link of the regulators that fill it."""

    def __init__(self, sim: Simulator, robot: Any, chambers: Sequence[McKibben],
                 pneumatics: Sequence[PneumaticLink], name: str = "robot",
                 trace: Callable[[dict], None] | None = None):
        if not len(chambers) == len(pneumatics) == robot.n_actuators:
            raise ValueError(f"the robot has {robot.n_actuators} actuators: give as many chambers "
                             f"({len(chambers)}) and pneumatic links ({len(pneumatics)})")
        self.sim = sim
        self.robot = robot
        self.name = name
        self.trace = trace
        self._buckled: set[int] = set()               # segments in a buckling episode
        self.chambers = list(chambers)
        self.pneumatics = list(pneumatics)
        self.t = sim.now
        self.ticks = 0
        self._event: Event | None = None
        self._tick_cb = self._tick  # bound once: a method read as a value is a new object each time
        self._held_sensors: dict[int, float] = {}     # sensor index -> fixture length (m)
        self._held_actuators: dict[int, float] = {}   # actuator index -> fixture length (m)
        self._impose()

    def start(self) -> None:
        if self._event is None:
            self._event = self.sim.call_at(self.sim.now + TICK_NS, self._tick_cb)

    def _tick(self) -> None:
        self._event = None
        self.advance_to(self.sim.now)
        self.start()

    def advance_to(self, t_ns: int) -> None:
        """Bring the robot up to `t_ns` under the chambers' present pressures."""
        if t_ns <= self.t:
            return
        for link in self.pneumatics:
            link.sync()
        held = self._held_actuators
        self.robot.set_pressures_pa([0.0 if i in held else c.pressure_pa for i, c in enumerate(self.chambers)])
        self.robot.step((t_ns - self.t) / S)
        self.t = t_ns
        self.ticks += 1
        self._impose()
        near = self.robot.buckling(BUCKLING_CLEAR_FRACTION)
        if near or self._buckled:
            self._watch_buckling(near)

    def _watch_buckling(self, near: list[tuple[int, float, float]]) -> None:
        """`near`: the segments above the clearing fraction; those over the force itself start an
        episode unless one is running."""
        for i, load, limit in near:
            if load > limit and i not in self._buckled:
                material = self.robot.params.segments[i].material.name
                log.warning("%s: segment %d (%s) at %.2f s: compressive load %.2f N exceeds the Timoshenko "
                            "buckling force %.2f N (eq. 8.31)", self.name, i + 1, material, self.t / S, load,
                            limit)
                if self.trace is not None:
                    self.trace({"t_ns": self.t, "kind": "buckling", "robot": self.name, "segment": i + 1,
                                "load_n": round(float(load), 3), "limit_n": round(float(limit), 3)})
                self._buckled.add(i)
        self._buckled &= {i for i, _, _ in near}

    def _impose(self) -> None:
        """Each chamber takes its actuator's length; the network of a chamber that moved plans anew.
        (As Python floats: numpy scalars would make each comparison a numpy operation.)"""
        lengths: list[float] = self.robot.actuator_lengths_m().tolist()
        for i, (chamber, length) in enumerate(zip(self.chambers, lengths)):
            if i in self._held_actuators:
                continue
            if abs(chamber.length_m - length) > LENGTH_EPS_M or chamber.imposed_length_m is None:
                chamber.set_length_m(length)
                self.pneumatics[i].shape_changed()

    # --- what the boards read -----------------------------------------------------------------
    def capacitance_source(self, sensor: int) -> Callable[[int], float]:
        """The `sensor_capacitance_f(t_ns)` of the board wired to the robot's sensor `sensor`."""
        if not 0 <= sensor < self.robot.n_sensors:
            raise ValueError(f"the robot has sensors 0..{self.robot.n_sensors - 1}, not {sensor}")

        def source(t_ns: int) -> float:
            held = self._held_sensors.get(sensor)
            if held is not None:
                return float(self.robot.loose_sensor_capacitance_f(sensor, held))
            return float(self.robot.sensor_capacitances_f()[sensor])
        return source

    # --- the fixtures -------------------------------------------------------------------------
    def hold_sensor(self, sensor: int, length_m: float) -> None:
        self.robot.check_loose_sensor_length(sensor, length_m)
        self._held_sensors[sensor] = float(length_m)

    def release_sensors(self) -> None:
        self._held_sensors.clear()

    def hold_actuator(self, actuator: int, length_m: float) -> None:
        self.advance_to(self.sim.now)
        self.chambers[actuator].set_length_m(float(length_m))
        self._held_actuators[actuator] = float(length_m)
        self.pneumatics[actuator].shape_changed()

    def release_actuators(self) -> None:
        self._held_actuators.clear()
        self.advance_to(self.sim.now)
        self._impose()

    def actuator_force_n(self, actuator: int) -> float:
        """What a load cell on a held actuator reads: its force at the chamber's pressure and the
        fixture's length (the robot's own actuator force law)."""
        self.advance_to(self.sim.now)
        self.pneumatics[actuator].sync()
        chamber = self.chambers[actuator]
        return float(self.robot.actuator_force_n(actuator, chamber.pressure_pa, chamber.length_m))


class TensileFixtureControl:
    """The Instron of seed 7.3.1 as a rig instrument: stretches the sensor of the board at an I2C
    address to a gauge length (the host then reads that board as usual)."""

    def __init__(self, link: SkinLink, sensor_of_address: dict[int, int]):
        self._link = link
        self._sensor = dict(sensor_of_address)

    def hold(self, address: int, length_m: float) -> None:
        if address not in self._sensor:
            raise ValueError(f"no capacitive board at I2C address {address} in this rig")
        self._link.hold_sensor(self._sensor[address], length_m)

    def release(self) -> None:
        self._link.release_sensors()


class ActuatorFixtureControl:
    """The Instron of seed 7.3.2: holds the actuator that the regulator at an I2C address fills at
    a length and reads its force (the host sets the pressure through the regulator)."""

    def __init__(self, link: SkinLink, actuator_of_address: dict[int, int]):
        self._link = link
        self._actuator = dict(actuator_of_address)
        self._held: int | None = None

    def hold(self, address: int, length_m: float) -> None:
        if address not in self._actuator:
            raise ValueError(f"no regulator at I2C address {address} feeds an actuator of this skin")
        self._link.hold_actuator(self._actuator[address], length_m)
        self._held = address

    def force_n(self) -> float:
        if self._held is None:
            raise RuntimeError("the actuator fixture holds no actuator (hold one first)")
        return self._link.actuator_force_n(self._actuator[self._held])

    def release(self) -> None:
        self._link.release_actuators()
        self._held = None


class CameraControl:
    """The lab's camera (seed 7.4.1: photographs measured in ImageJ): each segment's curvatures and
    the tip position, as the host's calibration and evidence read them."""

    def __init__(self, camera: Any):
        self._camera = camera

    def capture(self) -> dict:
        shot = self._camera.capture()
        return {"time_s": shot["time_s"],
                "segments": [{"kx_per_m": float(kx), "ky_per_m": float(ky)} for kx, ky in shot["curvatures_xy_per_m"]],
                "tip_m": [float(v) for v in shot["tip_position_m"]]}


class RulerControl:
    """The ruler of seed 7.4.1: the spandex stretch Delta_skin of skin `skin` (1, 2, ...)."""

    def __init__(self, ruler: Any):
        self._ruler = ruler

    def delta_skin_m(self, skin: int) -> float:
        d = self._ruler.delta_skin_m()
        if not 1 <= skin <= len(d):
            raise ValueError(f"this robot has skins 1..{len(d)}, not {skin}")
        return float(d[skin - 1])
