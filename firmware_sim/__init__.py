"""Emulated chips, board firmware, the Arduino runtime, sketches and rigs."""

import softloop_native

softloop_native.guard()   # before any module of the package loads: compiled or source
