"""Physics plants: numpy/scipy/stdlib only, SI units inside, never the wall clock."""

from .mckibben import McKibben, McKibbenParams
from .pneumatics import ChannelParams, Gas, PneumaticPlant, ValveParams

__all__ = ["ChannelParams", "Gas", "McKibben", "McKibbenParams", "PneumaticPlant", "ValveParams"]
