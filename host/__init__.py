"""softloop host side: the code a lab runs on the PC against real boards (or softloop:// rigs).

Layers, bottom up: ``transport`` (open a port string), ``firmata`` (a Firmata 2.5 client),
``regulator`` (the pneumatic regulator driver), ``metrics`` and ``protocols`` (the seed's bench
tests), ``cli`` (the ``softloop`` command). Imports only the standard library, pyserial, numpy and
scipy; never the emulator (``bus``, ``firmware_sim``, ``plants``).
"""

from host.errors import (ExperimentError, FirmataError, FirmataTimeout, HostError, MalformedReply,
                         NoDevice, PortError)
from host.firmata import Firmata
from host.regulator import Mode, PressureStream, Regulator, State
from host.transport import open_port
from host.units import ASDX_030PD, SensorTransfer, kpa_to_psi, psi_to_kpa

__all__ = ["ASDX_030PD", "ExperimentError", "Firmata", "FirmataError", "FirmataTimeout", "HostError",
           "MalformedReply", "Mode", "NoDevice", "PortError", "PressureStream", "Regulator",
           "SensorTransfer", "State", "kpa_to_psi", "open_port", "psi_to_kpa"]
