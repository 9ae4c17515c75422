"""PNG plots of skin runs, drawn with ``host/beam_plot.py``'s canvas (numpy + zlib, no plotting
library; the host may not import matplotlib, DESIGN.md): per segment, κx and κy against their
references (Fig. 7.5 style) and the four actuator pressures (Fig. 8.13 style)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from host.beam_plot import BLACK, BLUE, GREEN, ORANGE, RED, Axes, Canvas, _limits, _write

ACTUATOR_COLORS = (BLUE, RED, GREEN, ORANGE)


def plot_track(result, path: str | Path, title: str = "") -> None:
    n = len(result.segments)
    W, panel = 960, 300
    H = 40 + n * 2 * (panel + 20)
    c = Canvas(W, H)
    c.text(W // 2, 10, title, anchor="centre")
    y = 50
    for s in result.segments:
        t = s.array("t_s")
        kx, ky, kxd, kyd = (s.array(k) for k in ("kx", "ky", "kxd", "kyd"))
        ax = Axes(c, (80, y, W - 30, y + panel - 40), _limits(t), _limits(kx, ky, kxd, kyd),
                  ylabel=f"SKIN {s.skin}: CURVATURE (1/M)")
        ax.plot(t, kxd, BLACK, 1, dash=6)
        ax.plot(t, kyd, BLACK, 1)
        ax.plot(t, kx, BLUE, 2)
        ax.plot(t, ky, RED, 2)
        ax.legend([("REF: KX DASHED, KY SOLID", BLACK), ("KX", BLUE), ("KY", RED)])
        y += panel + 20
        p = np.asarray(s.p, dtype=float).reshape(-1, 4)
        bx = Axes(c, (80, y, W - 30, y + panel - 40), _limits(t), (0.0, max(1.0, result.max_psi)),
                  xlabel="TIME (S)", ylabel=f"SKIN {s.skin}: PRESSURE (PSI)")
        for i in range(4):
            bx.plot(t, p[:, i], ACTUATOR_COLORS[i], 2)
        bx.legend([(f"P{i + 1}", ACTUATOR_COLORS[i]) for i in range(4)])
        y += panel + 20
    _write(path, c, title)


__all__ = ["plot_track"]
