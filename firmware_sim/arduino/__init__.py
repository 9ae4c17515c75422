"""The Arduino runtime: an Uno that runs sketches written against the Arduino API."""

from firmware_sim.arduino.pins import HIGH, INPUT, INPUT_PULLUP, LOW, OUTPUT
from firmware_sim.arduino.uno import Sketch, Uno

LED_BUILTIN = 13
A0, A1, A2, A3, A4, A5 = range(14, 20)

__all__ = ["Sketch", "Uno", "HIGH", "LOW", "INPUT", "OUTPUT", "INPUT_PULLUP", "LED_BUILTIN",
           "A0", "A1", "A2", "A3", "A4", "A5"]
