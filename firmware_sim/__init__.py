"""Emulated chips, board firmware, the Arduino runtime, sketches and rigs."""
