"""The robotic skins of seed chapters 6–7 as the host sees them: which board sits at which I2C address,
and a :class:`Skin` that joins a layout with its calibration and its drivers.

A skin (7.2.3) wraps one continuum segment: four McKibben actuators, each driven by its own
pneumatic regulator, and six capacitive sensors, each on its own board: four *vertical* sensors
along the segment (numbered as in Fig. 7.1c; actuator i lies over vertical sensor i) and two
*horizontal* ones around it (for the radius, eq. 7.4). The lab's addresses, as data:

=====  ==================  ==========================  ====================
skin   regulators (act.    vertical sensors 1–4        horizontal sensors
       1–4)
=====  ==================  ==========================  ====================
1      10, 11, 12, 13      20, 21, 22, 23              24, 25
2      14, 15, 16, 17      26, 27, 28, 29              30, 31
=====  ==================  ==========================  ====================

On the two-segment robot (7.4.3) skin 1 is the bottom segment. Axes (Fig. 7.1c, eq. 7.1):
sensor 2 lengthens for κx > 0 and sensor 4 shortens; sensor 1 lengthens for κy > 0 and sensor 3
shortens; so actuator 4 bends towards +κx, actuator 2 towards −κx, actuator 3 towards +κy and
actuator 1 towards −κy (eqs. 7.6–7.7).

Ground truth is not on the serial link: an emulated rig's port may carry ``port.instruments``
(``host/skin_calibration.py`` lists what is used); :func:`instruments_of` finds it by duck typing.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping, Sequence

from host.capsensor import CapSensor
from host.errors import FirmataError, FirmataTimeout, HostError, NoDevice, PortError
from host.firmata import Firmata
from host.regulator import PAPER_HALF_BAND, Mode, Regulator, State, describe_address
from host.units import ASDX_030PD, kpa_to_psi

if TYPE_CHECKING:  # pragma: no cover
    from host.skin_calibration import SkinCalibration

#: the actuators' pressure range used by the host: 0 psi (vented) to the top of the actuators'
#: characterization (7.3.2: 10, 15, 20, 25 psi); set points beyond it are clamped and reported
MIN_PSI = 0.0
MAX_PSI = 25.0
#: the most a regulator can be asked for: the top of its ASDX 030PD sensor's range (30 psi); `track
#: --max-psi` may raise the clamp up to it, and `estimate` holds pressures up to it
REGULATOR_MAX_PSI = round(kpa_to_psi(ASDX_030PD.range_kpa[1]), 6)


@dataclass(frozen=True)
class SkinLayout:
    """I2C addresses of one skin's boards."""
    skin: int
    regulators: tuple[int, int, int, int]     # actuators 1–4
    vertical: tuple[int, int, int, int]       # vertical sensors 1–4 (Fig. 7.1c)
    horizontal: tuple[int, int]               # the two horizontal sensors

    def __post_init__(self):
        addrs = self.addresses
        if len(set(addrs)) != len(addrs):
            raise ValueError(f"skin {self.skin}: an address is used twice")
        if len(self.regulators) != 4 or len(self.vertical) != 4 or len(self.horizontal) != 2:
            raise ValueError(f"skin {self.skin}: a skin has 4 regulators, 4 vertical and 2 horizontal sensors")
        for a in addrs:
            if not 1 <= a <= 127:
                raise ValueError(f"skin {self.skin}: I2C address {a} is not 7-bit (1..127)")

    @property
    def boards(self) -> tuple[int, ...]:
        """All six capacitive boards: vertical 1–4, then horizontal 1–2."""
        return tuple(self.vertical) + tuple(self.horizontal)

    @property
    def addresses(self) -> tuple[int, ...]:
        return tuple(self.regulators) + self.boards

    def sensor_name(self, address: int) -> str:
        if address in self.vertical:
            return f"vertical sensor {self.vertical.index(address) + 1} of skin {self.skin}"
        if address in self.horizontal:
            return f"horizontal sensor {self.horizontal.index(address) + 1} of skin {self.skin}"
        raise ValueError(f"I2C address {address} is not a capacitive board of skin {self.skin}")

    def actuator_name(self, address: int) -> str:
        return f"actuator {self.regulators.index(address) + 1} of skin {self.skin}"

    def as_dict(self) -> dict[str, Any]:
        return {"skin": self.skin, "regulators": list(self.regulators), "vertical": list(self.vertical),
                "horizontal": list(self.horizontal)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "SkinLayout":
        return cls(int(d["skin"]), tuple(int(a) for a in d["regulators"]),   # type: ignore[arg-type]
                   tuple(int(a) for a in d["vertical"]), tuple(int(a) for a in d["horizontal"]))


#: the lab's skins (the built-in rigs use these addresses)
LAB_LAYOUTS = (
    SkinLayout(1, (10, 11, 12, 13), (20, 21, 22, 23), (24, 25)),
    SkinLayout(2, (14, 15, 16, 17), (26, 27, 28, 29), (30, 31)),
)


def lab_layouts(n_skins: int) -> tuple[SkinLayout, ...]:
    if n_skins not in (1, 2):
        raise ValueError(f"the lab's robots have 1 or 2 skins, got {n_skins!r}")
    return LAB_LAYOUTS[:n_skins]


def detect_skins(firmata: Firmata) -> tuple[SkinLayout, ...]:
    """The lab's layouts whose first regulator answers (skin 1 must be there)."""
    found = []
    for layout in LAB_LAYOUTS:
        try:
            Regulator(firmata, layout.regulators[0]).ensure_present()
        except NoDevice:
            if layout.skin == 1:
                raise NoDevice(f"no skin found: the regulator of actuator 1 of skin 1 "
                               f"({describe_address(layout.regulators[0])}) does not answer") from None
            break
        found.append(layout)
    return tuple(found)


def instruments_of(firmata: Firmata) -> Mapping[str, Any] | None:
    """The port's ground-truth instruments, if it has any (duck typing; None on a real bench)."""
    inst = getattr(firmata.port, "instruments", None)
    return inst if isinstance(inst, Mapping) else None


def second_moment_m4(radius_m: float) -> float:
    """I = π r⁴ / 4 of a solid circular cross-section (for eq. 6.4)."""
    return math.pi * radius_m ** 4 / 4.0


class Skin:
    """One skin on the bus: its layout, its calibration (None until calibrated) and its drivers."""

    def __init__(self, firmata: Firmata, layout: SkinLayout, calibration: "SkinCalibration | None" = None):
        self.firmata = firmata
        self.layout = layout
        self.calibration = calibration
        self.sensors = {a: CapSensor(firmata, a, layout.sensor_name(a)) for a in layout.boards}
        self.regulators = [Regulator(firmata, a) for a in layout.regulators]

    def __repr__(self) -> str:
        return f"Skin({self.layout.skin}, calibrated={self.calibration is not None})"

    @property
    def number(self) -> int:
        return self.layout.skin

    @property
    def vertical_sensors(self) -> list[CapSensor]:
        return [self.sensors[a] for a in self.layout.vertical]

    @property
    def horizontal_sensors(self) -> list[CapSensor]:
        return [self.sensors[a] for a in self.layout.horizontal]

    def all_sensors(self) -> list[CapSensor]:
        return [self.sensors[a] for a in self.layout.boards]

    def ensure_present(self) -> None:
        """Every regulator and board answers (NoDevice names the first one that does not)."""
        for i, reg in enumerate(self.regulators):
            try:
                reg.ensure_present()
            except NoDevice:
                raise NoDevice(f"the regulator of actuator {i + 1} of skin {self.number} at I2C address "
                               f"{describe_address(reg.address)} does not answer") from None
        for s in self.all_sensors():
            s.ensure_present()

    def setup_regulators(self, half_band: int = PAPER_HALF_BAND) -> None:
        """Every regulator to automatic mode at 0 psi with the paper's half band."""
        for reg in self.regulators:
            reg.set_half_band(half_band, "counts")
            reg.set_setpoint(0.0, "psi")
            reg.set_mode(Mode.AUTO)

    def _send_vent(self) -> list[bool]:
        """The vent writes (manual mode, release) to every regulator, ignoring errors; per regulator,
        whether they went out."""
        sent = []
        for reg in self.regulators:
            try:
                reg.set_setpoint(0.0, "psi")
                reg.set_state(State.RELEASE)
                reg.set_mode(Mode.MANUAL)
                sent.append(True)
            except Exception:
                sent.append(False)
        return sent


def vent_all(skins: Sequence[Skin]) -> list[str]:
    """Every actuator of every skin to atmosphere, ignoring errors. Returns the actuators whose vent
    is not confirmed (empty: all vented). StandardFirmata reports no write's NACK, so once all the
    writes are out each regulator is read once (at most 1 s each): one that answers has taken them.
    Once a read gets no answer at all the board is silent, and the rest go unconfirmed without
    waiting."""
    sent = [(s, i, reg, ok) for s in skins for (i, reg), ok in zip(enumerate(s.regulators), s._send_vent())]
    unconfirmed, silent = [], False
    for s, i, reg, ok in sent:
        confirmed = False
        if ok and not silent:
            try:
                reg.ensure_present(min(s.firmata.reply_timeout_s, 1.0))
                confirmed = True
            except FirmataTimeout:
                silent = True
            except Exception:
                pass
        if not confirmed:
            unconfirmed.append(f"actuator {i + 1} of skin {s.number} at {describe_address(reg.address)}")
    return unconfirmed


class ControlStopped(HostError):
    """A run stopped because the state could no longer be measured, or the board or its port was
    lost; the actuators were vented (or the message says which could not be)."""


@contextlib.contextmanager
def venting(skins: Sequence[Skin], what: str):
    """Vent every actuator once when the block ends, however it ends; a lost state, board or port
    stops the block with one line (``ControlStopped``) that says whether the vent was confirmed: with
    the regulators on their own supply, a pulled USB cable leaves them at their set points."""
    vented = False
    try:
        yield
    except (ControlStopped, NoDevice, FirmataError, PortError) as exc:
        vented = True
        unconfirmed = vent_all(skins)
        text = " ".join(str(exc).split())
        done = "actuators vented" if not unconfirmed else f"vent not confirmed for {', '.join(unconfirmed)}"
        raise ControlStopped(f"{text}; {done}, {what} stopped") from (None if isinstance(exc, ControlStopped) else exc)
    finally:
        if not vented:
            vent_all(skins)


def clamp_psi(p: float, lo: float = MIN_PSI, hi: float = MAX_PSI) -> tuple[float, bool]:
    """`p` inside [lo, hi] and whether it had to be clamped (NaN → lo, clamped)."""
    if not math.isfinite(p):
        return lo, True
    if p < lo:
        return lo, p < lo - 1e-12
    if p > hi:
        return hi, True
    return float(p), False


__all__ = ["LAB_LAYOUTS", "MAX_PSI", "MIN_PSI", "ControlStopped", "Skin", "SkinLayout", "clamp_psi",
           "detect_skins", "instruments_of", "lab_layouts", "second_moment_m4", "vent_all", "venting"]
