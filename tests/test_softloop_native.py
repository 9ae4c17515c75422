"""The compiled build (`softloop_native.py`, setup.py): compiled modules behave exactly as their
sources do, and an edited source is never shadowed by a library compiled from an older one.

Each check runs Python in a subprocess, because which modules load is decided once per process."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import softloop_native

ROOT = Path(softloop_native.__file__).resolve().parent
needs_build = pytest.mark.skipif(not softloop_native.compiled(),
                                 reason="this install runs the sources: no compiled build to check")

#: a short run of each kind of rig through softloop://, printing every trace record of the rig
#: (every I2C transaction at its virtual instant, the plants' records), every byte the host
#: receives, and what the host computed
SCENARIOS = textwrap.dedent("""
    import collections, hashlib
    import softloop_native
    from bus.urlhandler import protocol_softloop
    from firmware_sim.rig import build_rig
    from host.firmata import Firmata

    log, kinds = hashlib.sha256(), collections.Counter()
    def record(r):
        log.update(repr(sorted(r.items())).encode())
        kinds[r.get("kind", "i2c")] += 1
    def builder(spec, overrides, seed, sim):
        rig = build_rig(spec, overrides, seed, sim, trace=record)
        rig.uno.usb.attach(lambda data: log.update(b"usb %d %s" % (sim.now, bytes(data))))
        return rig
    protocol_softloop.load_rig_builder = lambda: builder

    from host import protocols
    with Firmata.open("softloop://regulator-bench", timeout_s=10) as board:
        print(protocols.profile_test(board, 38, levels=(0.0, 100.0, 172.0), hold_s=0.6, ramp_s=1.5))

    from host.beam_calibration import calibrate
    from host.beam_control import PAPER_GAINS, run_closed_loop
    from host.beam_references import Phase, Program, step
    with Firmata.open("softloop://sma-nonprismatic", timeout_s=10) as board:
        cal = calibrate(board)
        program = Program(tuple(Phase(f"step {a:+g}", 1.5, step(a, 1.5)) for a in (30.0, -30.0)))
        print(cal, run_closed_loop(board, cal, program, PAPER_GAINS["nonprismatic"]))

    from host.skin import Skin, lab_layouts
    from host.skin_calibration import calibrate as skin_calibrate
    from host.skin_control import track
    from host.skin_learning import kn_mm2_to_n_m2
    from host.skin_references import spiral
    with Firmata.open("softloop://skin-2seg", timeout_s=10) as board:   # its spiral buckles the top
        cal = skin_calibrate(board, lab_layouts(2), sensor_repeats=1,
                             sensor_lengths_mm=[95.0, 105.0, 115.0], actuator_lengths_mm=[110.0, 100.0, 90.0])
        skins = [Skin(board, s.layout, s) for s in cal.skins]
        print(track(board, skins, spiral(8.0), "combined", kb_n_m2=kn_mm2_to_n_m2(60.0)))
    print("records", sorted(kinds.items()))
    print("trace", log.hexdigest(), "compiled", softloop_native.compiled())
""")


def python(code: str, cwd: Path = ROOT, pure: bool = False) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "SOFTLOOP_PURE"}
    if pure:
        env["SOFTLOOP_PURE"] = "1"
    return subprocess.run([sys.executable, "-W", "always", "-c", code], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


@needs_build
def test_compiled_runs_are_identical_to_the_sources():
    compiled, source = python(SCENARIOS), python(SCENARIOS, pure=True)
    assert compiled.returncode == 0, compiled.stderr
    assert source.returncode == 0, source.stderr
    assert compiled.stdout.endswith("compiled True\n")
    assert "('buckling', " in compiled.stdout      # the skin's buckling records are compared too
    assert source.stdout.endswith("compiled False\n")
    def what(out: str) -> str:      # the results' reprs name their reference functions by address
        return re.sub(r" at 0x[0-9a-f]+", "", out.rsplit(" compiled ", 1)[0])
    assert what(compiled.stdout) == what(source.stdout)


def copy_of_the_build(to: Path) -> Path:
    """The emulator's packages with their compiled libraries, outside the install."""
    for package in ("bus", "firmware_sim", "plants"):
        shutil.copytree(ROOT / package, to / package, ignore=shutil.ignore_patterns("__pycache__"))
    for lib in ROOT.glob("*__mypyc*"):
        shutil.copy2(lib, to / lib.name)
    shutil.copy2(ROOT / "softloop_native.py", to / "softloop_native.py")
    return to


WHICH = "import bus.clock, plants.sma; print(bus.clock.__file__); print(plants.sma.__file__)"


@needs_build
def test_an_unchanged_build_runs_compiled(tmp_path):
    out = python(WHICH, cwd=copy_of_the_build(tmp_path))
    assert out.returncode == 0, out.stderr
    assert all(not line.endswith(".py") for line in out.stdout.split()), out.stdout
    assert str(tmp_path) in out.stdout and "changed since" not in out.stderr


@needs_build
def test_an_edited_source_runs_every_module_from_source_and_says_so(tmp_path):
    tree = copy_of_the_build(tmp_path)
    clock = tree / "bus" / "clock.py"
    clock.write_text(clock.read_text() + "\n# edited after the build\n")
    out = python(WHICH, cwd=tree)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [str(clock), str(tree / "plants" / "sma.py")]
    assert "bus/clock.py changed since it was compiled" in out.stderr
    assert "pip install -e ." in out.stderr


@needs_build
def test_softloop_pure_runs_the_sources_silently(tmp_path):
    tree = copy_of_the_build(tmp_path)
    out = python(WHICH, cwd=tree, pure=True)
    assert out.returncode == 0, out.stderr
    assert all(line.endswith(".py") for line in out.stdout.split())
    assert "changed since" not in out.stderr


def test_every_compiled_module_exists_and_the_packages_guard_before_loading():
    for path in softloop_native.COMPILED:
        assert (ROOT / path).is_file(), path
    for package in ("bus", "firmware_sim", "plants"):
        init = (ROOT / package / "__init__.py").read_text()
        code = init.split('"""', 2)[2]
        first = [line for line in code.splitlines() if line.strip() and not line.startswith("#")][:2]
        assert first[0] == "import softloop_native", package
        assert first[1].startswith("softloop_native.guard()"), package
