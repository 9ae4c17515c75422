"""Physics plants: numpy/scipy/stdlib only, SI units inside, never the wall clock."""

import softloop_native

softloop_native.guard()   # before any module of the package loads: compiled or source

from .mckibben import McKibben, McKibbenParams
from .pneumatics import ChannelParams, Gas, PneumaticPlant, ValveParams

__all__ = ["ChannelParams", "Gas", "McKibben", "McKibbenParams", "PneumaticPlant", "ValveParams"]
