"""Sketches for the emulated Arduino: ordinary Python modules, each exporting `SKETCH`."""
