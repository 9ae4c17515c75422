"""Cost of the chapter-8 skin plant alone (plants/skin_robot.py): 60 s of `skin-2seg` virtual time
driven the way the rig drives it (skin_link.py: pressures in, robot.step(5 ms), actuator lengths and
sensor capacitances out at every tick), with the pressures changing as the host's feedforward makes
them (new values every 10 ms):

1. spiral: eqs. 7.5-7.7 on both segments along the spiral of sect. 8.5.2 (kappa 0-4 m^-1, phi 0-4 pi
   in 60 s), clamped at 0-25 psi;
2. fast curves: each of the 8 regulators on its own raised cosine 0-25 psi, periods 2.6-6.9 s;
3. settled: the robot at rest under constant pressures.

Run from the repository root:  python -m tests.benchmarks.bench_skin_plant [--repeat N] [--accuracy]
Prints plant CPU and wall seconds (best of N), load evaluations, and with --accuracy the deviation of
the first 5 s of the fast curves from RK4 on the exact loads (tests/plants/test_skin_robot.py).
Asserts nothing about time.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from plants.skin import TABLE_C2
from plants.skin_robot import PSI_PA, build_robot
from tests.plants.test_skin_robot import exact_motion, fast_motion, smooth_pressures


def spiral_pressures(t: float, duration_s: float = 60.0) -> np.ndarray:
    """Feedforward (eqs. 7.5-7.7, Kb 105 and 65 kN mm^2) of the spiral on both segments, the top
    half a radian ahead, clamped to the regulators' 0-25 psi."""
    t = math.floor(t / 0.01 + 1e-9) * 0.01
    s = min(t / duration_s, 1.0)
    kd, ph = 4.0 * s, 4.0 * math.pi * s
    rad, lseg = 0.0175, 0.100
    out = []
    for skin, kb, ph0 in (("parallel1", 105e-3, 0.0), ("parallel2", 65e-3, 0.5)):
        kx, ky = kd * math.cos(ph + ph0), kd * math.sin(ph + ph0)
        la = (lseg * (1 + ky * rad), lseg * (1 + kx * rad), lseg * (1 - ky * rad), lseg * (1 - kx * rad))
        f = (max(0.0, -ky) * kb / rad, max(0.0, -kx) * kb / rad, max(0.0, ky) * kb / rad, max(0.0, kx) * kb / rad)
        for i in range(4):
            c0, c1, c2, c3, c4 = TABLE_C2[(skin, i + 1)]
            p = (f[i] - c0 - c2 * la[i] - c4 * la[i] ** 2) / (c1 + c3 * la[i]) if f[i] > 0 else 0.0
            out.append(min(max(p, 0.0), 25 * PSI_PA))
    return np.array(out)


def run(pressures, virtual_s: float = 60.0, dt: float = 0.005) -> dict:
    robot = build_robot("skin-2seg", rng=np.random.default_rng(1))
    n = int(round(virtual_s / dt))
    e0 = robot.evaluations
    w0, c0 = time.perf_counter(), time.process_time()
    for i in range(n):
        robot.set_pressures_pa(pressures(i * dt))
        robot.step(dt)
        robot.actuator_lengths_m()
        robot.sensor_capacitances_f()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    return {"wall_s": wall, "cpu_s": cpu, "steps": n, "evaluations": robot.evaluations - e0, "robot": robot}


def best(pressures, repeat: int, **kw) -> dict:
    runs = [run(pressures, **kw) for _ in range(repeat)]
    return min(runs, key=lambda r: r["cpu_s"]) | {"wall_s": min(r["wall_s"] for r in runs)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--accuracy", action="store_true")
    a = ap.parse_args(argv)
    for name, fn in (("spiral", spiral_pressures), ("fast curves", smooth_pressures)):
        r = best(fn, a.repeat)
        # the pressure curves' own cost, measured alone
        c0 = time.process_time()
        for i in range(r["steps"]):
            fn(i * 0.005)
        own = time.process_time() - c0
        cpu = r["cpu_s"] - own
        print(f"skin-2seg plant, 60 s {name}: {cpu:.3f} s CPU ({r['wall_s'] - own:.3f} s wall, "
              f"pressure curves' own {own:.3f} s taken out), {r['evaluations']} load evaluations for "
              f"{r['steps']} steps of 5 ms ({cpu / r['steps'] * 1e6:.1f} us per step on average)")
    robot = run(lambda t: spiral_pressures(20.0), virtual_s=3.0)["robot"]
    p = spiral_pressures(20.0)
    e0, c0 = robot.evaluations, time.process_time()
    for _ in range(12000):
        robot.set_pressures_pa(p)
        robot.step(0.005)
        robot.actuator_lengths_m()
        robot.sensor_capacitances_f()
    print(f"skin-2seg plant, 60 s settled: {time.process_time() - c0:.3f} s CPU, "
          f"{robot.evaluations - e0} load evaluations (settled: {robot.settled})")
    if a.accuracy:
        fast = build_robot("skin-2seg", rng=np.random.default_rng(1))
        ref = build_robot("skin-2seg", rng=np.random.default_rng(1))
        k, la, ls = fast_motion(fast, smooth_pressures, 5.0)
        k0, la0, ls0 = exact_motion(ref, smooth_pressures, 5.0)
        print(f"fast curves, first 5 s against RK4 on the exact loads (1 ms): curvature within "
              f"{np.abs(k - k0).max():.4f} m^-1, actuator lengths {np.abs(la - la0).max() * 1e3:.4f} mm, "
              f"sensor lengths {np.abs(ls - ls0).max() * 1e3:.4f} mm")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
