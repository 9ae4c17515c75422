"""PNG plots of beam runs, drawn with numpy and written with zlib: no plotting library.

The host layer may import only the standard library, pyserial, numpy and scipy (DESIGN.md, enforced
by ``tests/host/test_layering.py``), so matplotlib is out; these plots are plain but always
available: line charts of a run (angle and reference over time, and the two coils' PWM), the
estimated-versus-actual angles of a calibration (Fig. 4.7 style) and the measured-versus-fitted
scatter of a gain search (Fig. 4.9 style). Text uses a 3 × 5 pixel font
(upper-case letters, digits and a few signs), drawn at twice its size.
"""

from __future__ import annotations

import math
import struct
import zlib
from pathlib import Path
from typing import Sequence

import numpy as np

_FONT_ROWS = {
    "0": "### #.# #.# #.# ###", "1": ".#. ##. .#. .#. ###", "2": "### ..# ### #.. ###",
    "3": "### ..# ### ..# ###", "4": "#.# #.# ### ..# ..#", "5": "### #.. ### ..# ###",
    "6": "### #.. ### #.# ###", "7": "### ..# ..# ..# ..#", "8": "### #.# ### #.# ###",
    "9": "### #.# ### ..# ###", "-": "... ... ### ... ...", ".": "... ... ... ... .#.",
    "+": "... .#. ### .#. ...", "(": ".#. #.. #.. #.. .#.", ")": ".#. ..# ..# ..# .#.",
    ":": "... .#. ... .#. ...", "/": "..# ..# .#. #.. #..", ",": "... ... ... .#. #..",
    "=": "... ### ... ### ...", "%": "#.# ..# .#. #.. #.#", "°": ".#. #.# .#. ... ...",
    " ": "... ... ... ... ...",
    "A": ".#. #.# ### #.# #.#", "B": "##. #.# ##. #.# ##.", "C": ".## #.. #.. #.. .##",
    "D": "##. #.# #.# #.# ##.", "E": "### #.. ##. #.. ###", "F": "### #.. ##. #.. #..",
    "G": ".## #.. #.# #.# .##", "H": "#.# #.# ### #.# #.#", "I": "### .#. .#. .#. ###",
    "J": "..# ..# ..# #.# .#.", "K": "#.# #.# ##. #.# #.#", "L": "#.. #.. #.. #.. ###",
    "M": "#.# ### ### #.# #.#", "N": "##. #.# #.# #.# #.#", "O": ".#. #.# #.# #.# .#.",
    "P": "##. #.# ##. #.. #..", "Q": ".#. #.# #.# ##. .##", "R": "##. #.# ##. #.# #.#",
    "S": ".## #.. .#. ..# ##.", "T": "### .#. .#. .#. .#.", "U": "#.# #.# #.# #.# ###",
    "V": "#.# #.# #.# #.# .#.", "W": "#.# #.# ### ### #.#", "X": "#.# #.# .#. #.# #.#",
    "Y": "#.# #.# .#. .#. .#.", "Z": "### ..# .#. #.. ###",
}
_FONT = {c: np.array([[ch == "#" for ch in row] for row in rows.split()], dtype=bool)
         for c, rows in _FONT_ROWS.items()}
_SCALE = 2
_ADVANCE = 4 * _SCALE

WHITE = (255, 255, 255)
BLACK = (0, 0, 0)
GREY = (215, 215, 215)
BLUE = (31, 119, 180)
RED = (214, 39, 40)
GREEN = (44, 160, 44)
ORANGE = (255, 127, 14)


class Canvas:
    def __init__(self, width: int, height: int):
        self.w, self.h = width, height
        self.px = np.full((height, width, 3), 255, dtype=np.uint8)

    def _set(self, xs: np.ndarray, ys: np.ndarray, color) -> None:
        m = (xs >= 0) & (xs < self.w) & (ys >= 0) & (ys < self.h)
        self.px[ys[m], xs[m]] = color

    def line(self, x0: float, y0: float, x1: float, y1: float, color, width: int = 1,
             dash: int = 0) -> None:
        n = int(max(abs(x1 - x0), abs(y1 - y0))) + 1
        t = np.linspace(0.0, 1.0, n)
        xs = np.rint(x0 + (x1 - x0) * t).astype(int)
        ys = np.rint(y0 + (y1 - y0) * t).astype(int)
        if dash:
            keep = (np.arange(n) // dash) % 2 == 0
            xs, ys = xs[keep], ys[keep]
        for dx in range(-(width // 2), width - width // 2):
            for dy in range(-(width // 2), width - width // 2):
                self._set(xs + dx, ys + dy, color)

    def polyline(self, xs: Sequence[float], ys: Sequence[float], color, width: int = 2, dash: int = 0) -> None:
        xs, ys = np.asarray(xs, float), np.asarray(ys, float)
        for i in range(len(xs) - 1):
            if np.isfinite([xs[i], ys[i], xs[i + 1], ys[i + 1]]).all():
                self.line(xs[i], ys[i], xs[i + 1], ys[i + 1], color, width, dash)

    def rect(self, x0: int, y0: int, x1: int, y1: int, color) -> None:
        for a, b, c, d in ((x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)):
            self.line(a, b, c, d, color)

    def fill(self, x0: int, y0: int, x1: int, y1: int, color) -> None:
        self.px[max(0, y0):max(0, y1), max(0, x0):max(0, x1)] = color

    def dot(self, x: float, y: float, color, r: int = 3) -> None:
        xi, yi = int(round(x)), int(round(y))
        yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
        m = xx ** 2 + yy ** 2 <= r * r
        self._set(xi + xx[m], yi + yy[m], color)

    def text(self, x: int, y: int, s: str, color=BLACK, anchor: str = "left") -> None:
        s = s.upper()
        width = len(s) * _ADVANCE
        if anchor == "right":
            x -= width
        elif anchor == "centre":
            x -= width // 2
        for k, ch in enumerate(s):
            g = _FONT.get(ch, _FONT[" "])
            big = np.kron(g, np.ones((_SCALE, _SCALE), dtype=bool))
            ys, xs = np.nonzero(big)
            self._set(xs + x + k * _ADVANCE, ys + y, color)

    def png(self, title: str = "") -> bytes:
        def chunk(kind: bytes, data: bytes) -> bytes:
            return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        raw = b"".join(b"\x00" + self.px[r].tobytes() for r in range(self.h))
        out = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", self.w, self.h, 8, 2, 0, 0, 0))
        if title:
            out += chunk(b"tEXt", b"Title\x00" + title.encode("latin-1", "replace"))
        return out + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")


def nice_ticks(lo: float, hi: float, n: int = 5) -> list[float]:
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        return [lo]
    raw = (hi - lo) / max(1, n)
    mag = 10 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw)
    first = math.ceil(lo / step - 1e-9) * step
    return [first + k * step for k in range(int((hi - first) / step + 1e-9) + 1)]


def _fmt_tick(v: float) -> str:
    if abs(v) < 1e-12:
        return "0"
    return f"{v:.6g}"


class Axes:
    """A panel: data limits mapped into a pixel box, with grid, ticks and labels."""

    def __init__(self, canvas: Canvas, box: tuple[int, int, int, int], xlim, ylim, xlabel: str = "",
                 ylabel: str = ""):
        self.c = canvas
        self.x0, self.y0, self.x1, self.y1 = box
        self.xlim, self.ylim = self._pad(xlim, 0.0), self._pad(ylim, 0.05)
        for v in nice_ticks(*self.xlim):
            px = self.px_x(v)
            self.c.line(px, self.y0, px, self.y1, GREY)
            self.c.text(int(px), self.y1 + 6, _fmt_tick(v), anchor="centre")
        for v in nice_ticks(*self.ylim):
            py = self.px_y(v)
            self.c.line(self.x0, py, self.x1, py, GREY)
            self.c.text(self.x0 - 6, int(py) - 5, _fmt_tick(v), anchor="right")
        self.c.rect(self.x0, self.y0, self.x1, self.y1, BLACK)
        if xlabel:
            self.c.text((self.x0 + self.x1) // 2, self.y1 + 22, xlabel, anchor="centre")
        if ylabel:
            self.c.text(self.x0, self.y0 - 14, ylabel)

    @staticmethod
    def _pad(lim, frac):
        lo, hi = (float(v) for v in lim)
        if not (math.isfinite(lo) and math.isfinite(hi)):
            lo, hi = 0.0, 1.0
        if hi - lo < 1e-12:
            lo, hi = lo - 1.0, hi + 1.0
        pad = (hi - lo) * frac
        return lo - pad, hi + pad

    def px_x(self, v):
        lo, hi = self.xlim
        return self.x0 + (np.asarray(v, float) - lo) / (hi - lo) * (self.x1 - self.x0)

    def px_y(self, v):
        lo, hi = self.ylim
        return self.y1 - (np.asarray(v, float) - lo) / (hi - lo) * (self.y1 - self.y0)

    def plot(self, x, y, color, width: int = 2, dash: int = 0) -> None:
        self.c.polyline(self.px_x(x), self.px_y(y), color, width, dash)

    def scatter(self, x, y, color, r: int = 3) -> None:
        for a, b in zip(self.px_x(x), self.px_y(y)):
            if np.isfinite([a, b]).all():
                self.c.dot(a, b, color, r)

    def legend(self, items: Sequence[tuple[str, tuple]]) -> None:
        x = self.x0 + 8
        for label, color in items:
            self.c.fill(x, self.y0 + 8, x + 14, self.y0 + 12, color)
            self.c.text(x + 18, self.y0 + 5, label)
            x += 18 + len(label) * _ADVANCE + 14


def _limits(*arrays) -> tuple[float, float]:
    vals = np.concatenate([np.asarray(a, float).ravel() for a in arrays]) if arrays else np.zeros(0)
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return 0.0, 1.0
    return float(vals.min()), float(vals.max())


def _write(path: str | Path, canvas: Canvas, title: str) -> None:
    try:
        Path(path).write_bytes(canvas.png(title))
    except OSError as exc:
        raise ValueError(f"cannot write {path}: {exc.strerror or exc}") from None


def plot_trace(trace, path: str | Path, title: str = "") -> None:
    """Angle (and reference) over time above, the two coils' PWM below."""
    W, H = 960, 640
    c = Canvas(W, H)
    c.text(W // 2, 10, title, anchor="centre")
    t = trace.array("t_s")
    ang, ref = trace.array("angle_deg"), trace.array("reference_deg")
    v = trace.array("v1") - trace.array("v2")
    have_angle = np.isfinite(ang).any()
    top_y = ang if have_angle else v
    ax = Axes(c, (80, 50, W - 30, 370), _limits(t), _limits(top_y, ref),
              ylabel="ANGLE (DEG)" if have_angle else "V1 - V2 (V)")
    if np.isfinite(ref).any():
        ax.plot(t, ref, BLACK, 2)
    ax.plot(t, top_y, BLUE, 2)
    ax.legend(([("REFERENCE", BLACK)] if np.isfinite(ref).any() else [])
              + [("ANGLE" if have_angle else "V1 - V2", BLUE)])
    a, b = trace.array("pwm_a"), trace.array("pwm_b")
    bx = Axes(c, (80, 430, W - 30, H - 50), _limits(t), (0.0, max(1.0, float(np.nanmax(np.r_[a, b, 1])))),
              xlabel="TIME (S)", ylabel="PWM")
    bx.plot(t, a, RED, 2)
    bx.plot(t, b, GREEN, 2)
    bx.legend([("COIL A (PIN 5)", RED), ("COIL B (PIN 6)", GREEN)])
    _write(path, c, title)


def plot_tuning(result, path: str | Path, title: str = "") -> None:
    """Measured against fitted error per gain set, with the 1:1 line (Fig. 4.9)."""
    W, H = 720, 640
    c = Canvas(W, H)
    c.text(W // 2, 10, title, anchor="centre")
    measured = np.array([r.total for r in result.results])
    fitted = np.array([result.fitted_error(r) for r in result.results])
    if not np.isfinite(fitted).any():
        fitted = measured.copy()
    lim = _limits(measured, fitted)
    ax = Axes(c, (90, 50, W - 30, H - 60), lim, lim, xlabel="FITTED ERROR (EQ. 4.2)", ylabel="MEASURED ERROR")
    ax.plot(list(lim), list(lim), BLACK, 1)
    ax.scatter(fitted, measured, BLUE, 4)
    best = result.best
    ax.scatter([result.fitted_error(best) if result.fit else best.total], [best.total], ORANGE, 6)
    ax.legend([("GAIN SETS", BLUE), ("BEST", ORANGE)])
    _write(path, c, title)


def plot_calibration(cal, path: str | Path, title: str = "") -> None:
    """Eq. 4.1's estimate against the angle each point was held at, with the 1:1 line and the 95 %
    prediction interval either side of it (Fig. 4.7)."""
    W, H = 720, 640
    c = Canvas(W, H)
    c.text(W // 2, 10, title, anchor="centre")
    actual = np.array([p.angle_deg for p in cal.points])
    fitted = cal.fitted()
    lim = _limits(actual, fitted, actual - cal.interval95_deg, actual + cal.interval95_deg)
    ax = Axes(c, (90, 50, W - 30, H - 60), lim, lim, xlabel="ACTUAL ANGLE (DEG)", ylabel="ESTIMATED ANGLE (DEG)")
    ends = np.array(lim)
    ax.plot(ends, ends, BLACK, 1)
    for side in (-1.0, 1.0):
        ax.plot(ends, ends + side * cal.interval95_deg, ORANGE, 1, dash=6)
    ax.scatter(actual, fitted, BLUE, 4)
    ax.legend([("POINTS", BLUE), ("95 % INTERVAL", ORANGE)])
    _write(path, c, title)
