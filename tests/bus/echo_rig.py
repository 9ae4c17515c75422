"""A tiny rig for endpoint tests: an Uno alone on its bus, running a serial echo sketch.

The sketch is a real component on the real Uno runtime (no mocks):
- `setup()`: `Serial.begin(BAUD)`, then the banner `echo ready\\r\\n`.
- `loop()`: echoes every byte it reads, except BUSY (0x1A): then it sits in `delay(2000)`
  (bytes pile up in the 63-byte RX ring and the rest are dropped), prints how many bytes the ring
  holds (`63\\r\\n` after a long burst), and carries on echoing.

`build_echo_rig(spec, overrides, seed, sim)` has the signature of `firmware_sim.rig.build_rig`;
spec must be `echo`. Overrides: `baud` (the sketch's rate, default 57600), `banner` (its text).
"""

from __future__ import annotations

from bus.clock import Simulator
from bus.i2c import I2CBus
from firmware_sim.arduino import Sketch, Uno

BAUD = 57600
BANNER = "echo ready"
BUSY = 0x1A
BUSY_MS = 2000


class EchoRigError(ValueError):
    pass


RigError = EchoRigError          # what softloop-emu --builder reports as one line


def echo_sketch(baud: int = BAUD, banner: str = BANNER) -> type[Sketch]:
    class EchoSketch(Sketch):
        def setup(self) -> None:
            self.Serial.begin(baud)
            self.Serial.println(banner)

        def loop(self) -> None:
            if self.Serial.available():
                b = self.Serial.read()
                if b == BUSY:
                    self.delay(BUSY_MS)
                    self.Serial.println(self.Serial.available())
                else:
                    self.Serial.write(b)

    return EchoSketch


class EchoRig:
    def __init__(self, sim: Simulator, seed: int, baud: int, banner: str):
        self.sim = sim
        self.seed = seed
        self.baud = baud
        self.bus = I2CBus(lambda: sim.now)
        self.uno = Uno(sim, self.bus, echo_sketch(baud, banner))
        self.started = False

    @property
    def usb(self):
        return self.uno.usb

    def start(self) -> None:
        if not self.started:
            self.started = True
            self.uno.power_on()

    def describe(self) -> dict:
        return {"rig": "echo", "seed": self.seed,
                "devices": [{"name": self.uno.name, "kind": "arduino-uno", "sketch": "echo",
                             "baud": self.baud, "serial": "usb"}]}


def build_echo_rig(spec: str, overrides: dict[str, str] | None, seed: int | None,
                   sim: Simulator) -> EchoRig:
    if spec != "echo":
        raise EchoRigError(f"unknown rig {spec!r} (this builder knows only 'echo')")
    params = {"baud": str(BAUD), "banner": BANNER}
    for key, value in (overrides or {}).items():
        if key not in params:
            raise EchoRigError(f"unknown parameter {key!r} (echo has: {', '.join(params)})")
        params[key] = value
    try:
        baud = int(params["baud"])
    except ValueError:
        raise EchoRigError(f"baud must be an integer, got {params['baud']!r}") from None
    return EchoRig(sim, 0 if seed is None else seed, baud, params["banner"])
