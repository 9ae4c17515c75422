"""Which of the emulator's modules are compiled, and when to run their Python source instead.

`pip install -e .` compiles the modules in `COMPILED` with mypyc (setup.py): the same source, run
2-3x faster (README, "Speed"). A compiled module is a shared library beside its `.py`, and Python
imports the library first, so an edit to the source would silently not run. The build records
each compiled source's SHA-256 in `STAMP`; `guard()`, called by `bus`, `firmware_sim` and `plants`
before any of their modules loads, compares. When any compiled module's source differs from what
was compiled, or when `SOFTLOOP_PURE` is set in the environment, every module of `COMPILED` is
loaded from its source. It is all or none, because
compiled modules call each other's compiled classes directly and cannot mix with interpreted
copies of them. A stale build says so once, with the command that rebuilds it.

Standard library only: every layer imports it.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import json
import os
import sys
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parent

#: the virtual clock and buses, the Uno's runtime and StandardFirmata, the chips the rigs poll
#: and the scalar plants: where the bench runs spend their time. The endpoints, the rig loader
#: and the numpy-bound skin equilibrium gain nothing from compiling and stay interpreted.
COMPILED = (
    "bus/clock.py", "bus/i2c.py", "bus/uart.py", "bus/trace.py", "bus/vcd.py",
    "firmware_sim/arduino/pins.py", "firmware_sim/arduino/uno.py", "firmware_sim/arduino/wire.py",
    "firmware_sim/arduino/hardware_serial.py", "firmware_sim/sketches/standard_firmata.py",
    "firmware_sim/ads1115.py", "firmware_sim/asdx.py", "firmware_sim/beam_link.py",
    "firmware_sim/capacitive_board.py", "firmware_sim/pic_regulator.py",
    "firmware_sim/pneumatic_link.py", "firmware_sim/skin_link.py", "firmware_sim/sma_driver.py",
    "firmware_sim/strain_conditioner.py",
    "plants/beam.py", "plants/mckibben.py", "plants/pneumatics.py", "plants/sma.py",
    "plants/strain_gauge.py",
)

#: written by the build: {source path: SHA-256 of the source that was compiled}
STAMP = ROOT / "bus" / "_compiled.json"

_MODULES = {p[:-3].replace("/", "."): ROOT / p for p in COMPILED}
_decided: bool | None = None


def digest(source: Path) -> str:
    return hashlib.sha256(source.read_bytes()).hexdigest()


def _library(source: Path) -> Path | None:
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        lib = source.with_name(source.stem + suffix)
        if lib.exists():
            return lib
    return None


def stale_sources() -> list[str]:
    """The compiled modules whose source is not the one that was compiled."""
    try:
        stamp = json.loads(STAMP.read_text())
    except (OSError, ValueError):
        stamp = {}
    return [path for path, source in zip(COMPILED, _MODULES.values())
            if _library(source) is not None and stamp.get(path) != digest(source)]


def compiled() -> bool:
    """True when the compiled modules are the ones that run."""
    guard()
    return not _decided and all(_library(s) is not None for s in _MODULES.values())


class _SourceFinder:
    """Finds the modules of `COMPILED` as their `.py` source, ahead of the path's libraries."""

    @staticmethod
    def find_spec(name, path=None, target=None):
        source = _MODULES.get(name)
        if source is None:
            return None
        return importlib.util.spec_from_file_location(name, source)


def guard() -> None:
    """Decide once, before the first compiled module loads, whether to run the sources."""
    global _decided
    if _decided is not None:
        return
    stale = stale_sources()
    _decided = bool(os.environ.get("SOFTLOOP_PURE")) or bool(stale)
    if not _decided:
        return
    if stale and not os.environ.get("SOFTLOOP_PURE"):
        warnings.warn(f"softloop: {stale[0]}{' and others' if len(stale) > 1 else ''} changed since "
                      "it was compiled: running the Python sources (slower); rebuild with "
                      "`pip install -e .`", RuntimeWarning, stacklevel=2)
    sys.meta_path.insert(0, _SourceFinder())
