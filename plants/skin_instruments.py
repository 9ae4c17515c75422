"""Ground-truth instruments of the skin rigs, reached outside the host's link (DESIGN.md, Plants):
the camera the seed measured curvature with (ImageJ on photos, sects. 6.3.3, 7.4.1, 8.4.3), the
Instron that stretched loose sensors to commanded lengths (sect. 7.3.1, appendix C.3.4) and the
ruler for the unobserved skin stretch Delta_skin (sect. 7.4.1).

Noise is drawn from a numpy Generator the caller passes in (spawned from the rig seed).

- ``Camera(robot, rng)``: ``capture()`` -> per segment (kappa_x, kappa_y) and the tip position,
  with Gaussian image-level noise: 0.1 m^-1 on each curvature (a 100 mm arc photographed at ~0.1 mm
  per pixel, fitted by hand: the seed's 95 % intervals in Figs. 7.4, 8.12 are a few tenths of m^-1)
  and 0.3 mm on each tip coordinate.
- ``TensileFixture(sensor)``: holds a loose ``CapacitiveSensor`` at commanded lengths (its plastic set
  grows if stretched beyond anything before, eq. 8.8) and reads its capacitance and force.
- ``Ruler(robot, rng)``: Delta_skin per skin, read to the nearest 0.5 mm.
"""

from __future__ import annotations

import numpy as np

from .capacitive_sensor import CapacitiveSensor

__all__ = ["Camera", "TensileFixture", "Ruler"]


class Camera:
    """Photographs the robot: true curvatures and tip position plus image-level noise."""

    def __init__(self, robot, rng: np.random.Generator | None = None, curvature_sd_per_m: float = 0.1,
                 position_sd_m: float = 0.3e-3):
        self.robot = robot
        self.rng = rng
        self.curvature_sd_per_m = curvature_sd_per_m
        self.position_sd_m = position_sd_m

    def capture(self) -> dict:
        k = np.array(self.robot.curvatures_xy_per_m(), dtype=float)
        tip = self.robot.tip_position_m()
        if self.rng is not None:
            k = k + self.rng.normal(0.0, self.curvature_sd_per_m, k.shape)
            tip = tip + self.rng.normal(0.0, self.position_sd_m, 3)
        return {"time_s": self.robot.time_s, "curvatures_xy_per_m": [tuple(r) for r in k], "tip_position_m": tip}


class TensileFixture:
    """The Instron: stretches a loose sensor to commanded lengths."""

    def __init__(self, sensor: CapacitiveSensor):
        self.sensor = sensor

    def stretch_to(self, length_m: float) -> float:
        """Hold the sensor at a length; returns its capacitance (F)."""
        self.sensor.set_length_m(length_m)
        return self.sensor.capacitance_f()

    def force_n(self) -> float:
        return self.sensor.force_n()

    def capacitance_f(self) -> float:
        return self.sensor.capacitance_f()


class Ruler:
    """Measures Delta_skin (sect. 7.4.1) of each skin by hand, to 0.5 mm."""

    def __init__(self, robot, rng: np.random.Generator | None = None, resolution_m: float = 0.5e-3):
        self.robot = robot
        self.rng = rng
        self.resolution_m = resolution_m

    def delta_skin_m(self) -> np.ndarray:
        d = self.robot.delta_skin_m()
        if self.rng is not None:  # where the reader's eye falls inside one division
            d = d + self.rng.uniform(-0.5, 0.5, d.shape) * self.resolution_m
        return np.round(d / self.resolution_m) * self.resolution_m
