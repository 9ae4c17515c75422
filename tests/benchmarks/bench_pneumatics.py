"""Cost of the pneumatic side of `skin-2seg` (benchmark item 6 of `tests/benchmarks/run.py`): the 8
asm-2018 regulators' firmware emulation (`firmware_sim/pic_regulator.py`), their links
(`firmware_sim/pneumatic_link.py`) and plants (`plants/pneumatics.py`), while the host tracks the
spiral under the combined controller.

Run from the repository root:  python -m tests.benchmarks.bench_pneumatics [--seconds S] [--repeat N]

Prints, for the tracked part only (the calibration before it is not counted):
- wall seconds in the pneumatic networks (every link sync and tick plan: plant steps plus board
  loops) against the whole run, best of N;
- deterministic counts per virtual second: link ticks (plant steps), chamber substeps, valve
  switches, skin-link shape changes passed on to the networks;
- a fingerprint of the run's pneumatic trace (plant time, channel, coils, manifold and chamber
  pressures at every valve command, and the plants' final states): equal fingerprints before and
  after a change mean the change is trace-identical on this run.
Asserts nothing about time. It counts and times by wrapping the classes' methods, which compiled
classes do not allow, so it runs the Python sources (`softloop_native.py`): its wall figures are
those of an uncompiled build.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import time

os.environ["SOFTLOOP_PURE"] = "1"      # before the first emulator import: see the docstring

from firmware_sim import pneumatic_link, skin_link
from plants import pneumatics
from tests.benchmarks import run as bench


def measure(seconds: float) -> dict:
    Link, Plant = pneumatic_link.PneumaticLink, pneumatics.PneumaticPlant
    saved = {name: getattr(Link, name) for name in ("__init__", "sync", "_plan", "shape_changed")}
    saved_command, saved_track = Plant.command, bench.track
    saved_advance = {"_advance": Plant._advance}
    links: list = []
    on = [False]
    n = {"switches": 0, "shape changes": 0, "substeps": 0, "ticks": 0}
    wall = {"pneumatic": 0.0, "tracked": 0.0}
    depth = [0]
    fp = hashlib.sha256()
    clock = time.perf_counter

    def init(self, *a, **k):
        saved["__init__"](self, *a, **k)
        links.append(self)

    def timed(name):
        inner = saved[name]

        def wrapper(self, *a, **k):
            if not on[0] or depth[0]:
                return inner(self, *a, **k)
            depth[0] += 1
            t0 = clock()
            try:
                return inner(self, *a, **k)
            finally:
                wall["pneumatic"] += clock() - t0
                depth[0] -= 1
        return wrapper

    def command(self, channel, inflate_on, release_on):
        c = self._ch[channel]
        if bool(inflate_on) != c.on_in or bool(release_on) != c.on_out:
            fp.update(repr((self.time_s, channel, bool(inflate_on), bool(release_on), c.pm,
                            self._pc[self.connections[channel]])).encode())
            if on[0]:
                n["switches"] += 1
        return saved_command(self, channel, inflate_on, release_on)

    def counted(name):
        inner = saved_advance[name]

        def wrapper(self, steps, h):
            if on[0]:
                n["substeps"] += steps * sum(1 for f in self._frozen if not f)
            return inner(self, steps, h)
        return wrapper

    def shape_changed(self):
        if on[0]:
            n["shape changes"] += 1
        return timed("shape_changed")(self)

    def track(*a, **k):
        t0 = sum(link.ticks for link in links)
        on[0] = True
        w0 = clock()
        try:
            return saved_track(*a, **k)
        finally:
            wall["tracked"] = clock() - w0
            on[0] = False
            n["ticks"] = sum(link.ticks for link in links) - t0

    Link.__init__, Link.sync, Link._plan = init, timed("sync"), timed("_plan")
    Link.shape_changed = shape_changed
    Plant.command = command
    for name in saved_advance:
        setattr(Plant, name, counted(name))
    bench.track = track
    try:
        [(v, _, _)] = bench.skin_spiral_rtf(seconds)
    finally:
        for name, f in saved.items():
            setattr(Link, name, f)
        for name, f in saved_advance.items():
            setattr(Plant, name, f)
        Plant.command, bench.track = saved_command, saved_track
    for link in links:
        p = link.plant
        fp.update(repr(([c.pm for c in p._ch], p._pc, p._mc, p._len, p.time_s)).encode())
    return {"virtual_s": v, **wall, **n, "fingerprint": fp.hexdigest()[:16]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    runs = [measure(a.seconds) for _ in range(a.repeat)]
    r = min(runs, key=lambda r: r["pneumatic"])
    v = r["virtual_s"]
    print(f"skin-2seg spiral, {v:.1f} s virtual tracked: pneumatic networks {r['pneumatic']:.2f} s wall of "
          f"{r['tracked']:.2f} s (best of {a.repeat}; all runs: "
          + ", ".join(f"{x['pneumatic']:.2f}/{x['tracked']:.2f}" for x in runs) + ")")
    print("per virtual second: " + ", ".join(f"{r[k] / v:.0f} {k}" for k in
                                             ("ticks", "substeps", "switches", "shape changes")))
    print(f"trace fingerprint {r['fingerprint']} (skin link tick {skin_link.TICK_NS / 1e6:.0f} ms)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
