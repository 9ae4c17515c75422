"""Which of the emulator's modules are compiled, and when to run their Python source instead.

`pip install -e .` compiles the modules in `COMPILED` with mypyc (setup.py): the same source,
run 1.5-4 times faster (README, "The compiled build" and "Benchmarks"). A compiled module is a
shared library beside its `.py`, and Python imports the library first, so an edit to the source
would silently not run. Once it has compiled, the build records each source's SHA-256 in
`STAMP`. `guard()` is called by `bus`, `firmware_sim` and `plants` before any of their modules
loads, and checks the build. Every module of `COMPILED` is then loaded from its source when any
of these holds:
- a source differs from what was compiled;
- a library or the stamp is missing, or a library was left by another build;
- `SOFTLOOP_PURE` is set in the environment (to anything but empty, 0, false or no).

It is all or none, because compiled modules call each other's compiled classes directly and
cannot mix with interpreted copies of them. A build that must not run says why, once, with the
command that rebuilds it.

Standard library only: every layer imports it.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import json
import os
import logging
import sys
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

#: the packages whose modules may be compiled
PACKAGES = ("bus", "firmware_sim", "plants")



def stamp_path(root: Path = ROOT) -> Path:
    """Where the build writes its stamp under `root`: {"group": the shared library's file name,
    "sources": {source path: SHA-256 of the source that was compiled}}."""
    return root / "bus" / "_compiled.json"


STAMP = stamp_path()

_SOURCES = {p: ROOT / p for p in COMPILED}
_run_sources: bool | None = None      # guard()'s decision, once made


def digest(source: Path) -> str:
    return hashlib.sha256(source.read_bytes()).hexdigest()


def library(source: Path) -> Path | None:
    """The compiled library beside `source`, if there is one."""
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        lib = source.with_name(source.stem + suffix)
        if lib.exists():
            return lib
    return None


def built_libraries(root: Path = ROOT) -> list[Path]:
    """Every library a build left under `root`: any extension module in the packages (one
    compiled by an earlier build counts too) and the shared one (`*__mypyc*`)."""
    libs = {lib for package in PACKAGES for suffix in importlib.machinery.EXTENSION_SUFFIXES
            for lib in (root / package).rglob("*" + suffix)}
    return sorted(libs | set(root.glob("*__mypyc*")))


def pure_requested() -> bool:
    """`SOFTLOOP_PURE` set to anything but empty, 0, false or no."""
    return os.environ.get("SOFTLOOP_PURE", "").strip().lower() not in ("", "0", "false", "no")


def build_problem() -> str | None:
    """Why the libraries here must not run (None: they may): a library missing or left by
    another build, no stamp, a source edited since the build. Nothing built at all is no
    problem: the sources simply run."""
    libs = built_libraries()
    if not libs:
        return None
    missing = [p for p, s in _SOURCES.items() if library(s) is None]
    if missing:
        return f"{missing[0]} has no compiled library (a partial build)"
    ours = {library(s) for s in _SOURCES.values()}
    strays = [lib for lib in libs if lib not in ours and "__mypyc" not in lib.name]
    if strays:
        return f"{strays[0].relative_to(ROOT)} was left by another build"
    try:
        stamp = json.loads(STAMP.read_text())
        group, sources = stamp["group"], stamp["sources"]
    except (OSError, ValueError, KeyError, TypeError):
        return f"the build's stamp ({STAMP.name}) is missing or unreadable"
    if not (ROOT / group).exists():
        return f"the shared library {group} is missing"
    if sorted(sources) != sorted(COMPILED):
        return "the stamp lists other modules than softloop_native.COMPILED"
    changed = [p for p, s in _SOURCES.items() if sources[p] != digest(s)]
    if changed:
        return f"{changed[0]}{' and others' if len(changed) > 1 else ''} changed since it was compiled"
    return None


def compiled() -> bool:
    """True when the compiled modules are the ones that run."""
    guard()
    return not _run_sources and bool(built_libraries())


class _SourceFinder:
    """Finds every module of the packages as its `.py` source, ahead of the path's libraries."""

    @staticmethod
    def find_spec(name, path=None, target=None):
        if name.split(".", 1)[0] not in PACKAGES:
            return None
        source = ROOT.joinpath(*name.split(".")).with_suffix(".py")
        if not source.is_file():
            return None                 # a package (its __init__.py) or no such module
        return importlib.util.spec_from_file_location(name, source)


def guard() -> None:
    """Decide once, before the first compiled module loads, whether to run the sources."""
    global _run_sources
    if _run_sources is not None:
        return
    problem = None if pure_requested() else build_problem()
    _run_sources = pure_requested() or problem is not None
    if not _run_sources:
        return
    if problem is not None:
        logging.getLogger("softloop").warning(
            "softloop: %s: running the Python sources (slower); rebuild with `pip install -e .` "
            "(or reinstall the package)", problem)
    sys.meta_path.insert(0, _SourceFinder())
