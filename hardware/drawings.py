"""The hardware drawings of the Boombox, drawn from the code's own description of the box.

    python hardware/drawings.py                      # reads `boomboxd config`, writes hardware/*.svg
    python hardware/drawings.py --config CFG.toml    # a service config (what `boomboxd config` prints)
    python hardware/drawings.py --out DIR            # somewhere else

The numbers come from the `[box]` tables of a service config (`boomboxd config` prints the defaults:
`BoxGeometry::default()`, `MicLayout::default()`, `CameraModel::default()`), so the drawings show the
box the software assumes; `tests/test_hardware.py` regenerates them and compares them byte for byte.

- `mic_placement.svg`: the floor seen from above with the four walls folded out flat around it, each
  disc at its place (wall, along, height), the channel of each wall, dimensions in mm, the box frame.
- `wiring.svg`: disc -> shielded cable -> jack -> interface input, in channel order; the alternative of
  four USB dongles on a powered hub (`combine:`).
- `camera_rig.svg`: the camera above the floor in two side views, its view cropped to the floor, the
  mount.

Plain Python writing SVG text; every number is formatted the same way on every machine.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    sys.exit("hardware/drawings.py needs Python 3.11 or newer (tomllib)")

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
NAMES = ("mic_placement.svg", "wiring.svg", "camera_rig.svg")

# The wall of each channel, in channel order (boombox_core::geometry::Wall::BY_CHANNEL).
WALLS = ("minus_x", "plus_y", "plus_x", "minus_y")
WALL_PLANE = {"minus_x": "x = −L/2", "plus_y": "y = +W/2", "plus_x": "x = +L/2", "minus_y": "y = −W/2"}
OUTWARD = {"minus_x": (-1.0, 0.0), "plus_y": (0.0, 1.0), "plus_x": (1.0, 0.0), "minus_y": (0.0, -1.0)}

DISC_MM = 27.0  # the piezo disc's brass plate (Murata 7BB-27-4L0: 27 mm)
CERAMIC_MM = 19.7  # its ceramic element

FONT = "DejaVu Sans, Verdana, Arial, sans-serif"
INK = "#222222"
DIM = "#1f4e9a"
WALL_FILL = "#eaf1f8"
FLOOR_FILL = "#dcdcd6"
BRASS = "#c9a646"
CERAMIC = "#f4f1e6"


def num(v: float) -> str:
    """A number for the SVG text: at most two decimals, no trailing zeros, no "-0"."""
    text = f"{v:.2f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def mm(v_m: float) -> str:
    """Metres as a millimetre label: 0.0775 -> "77.5"."""
    return num(round(v_m * 1000.0, 1))


def esc(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


class Svg:
    """An SVG document built element by element."""

    def __init__(self, width: int, height: int, title: str) -> None:
        self.width, self.height = width, height
        self.parts: list[str] = []
        self.title = title

    def add(self, element: str) -> None:
        self.parts.append(element)

    def line(self, x1: float, y1: float, x2: float, y2: float, **style: Any) -> None:
        self.add(f'<line x1="{num(x1)}" y1="{num(y1)}" x2="{num(x2)}" y2="{num(y2)}"{attrs(style)}/>')

    def rect(self, x: float, y: float, w: float, h: float, **style: Any) -> None:
        self.add(f'<rect x="{num(x)}" y="{num(y)}" width="{num(w)}" height="{num(h)}"{attrs(style)}/>')

    def circle(self, cx: float, cy: float, r: float, **style: Any) -> None:
        self.add(f'<circle cx="{num(cx)}" cy="{num(cy)}" r="{num(r)}"{attrs(style)}/>')

    def path(self, d: str, **style: Any) -> None:
        self.add(f'<path d="{d}"{attrs(style)}/>')

    def polyline(self, points: Iterable[tuple[float, float]], **style: Any) -> None:
        pts = " ".join(f"{num(x)},{num(y)}" for x, y in points)
        self.add(f'<polyline points="{pts}"{attrs(style)}/>')

    def text(
        self,
        x: float,
        y: float,
        text: str,
        *,
        size: float = 13,
        anchor: str = "start",
        rotate: float = 0.0,
        weight: str = "normal",
        fill: str = INK,
        **extra: Any,
    ) -> None:
        transform = f' transform="rotate({num(rotate)} {num(x)} {num(y)})"' if rotate else ""
        self.add(
            f'<text x="{num(x)}" y="{num(y)}" font-size="{num(size)}" text-anchor="{anchor}" '
            f'font-weight="{weight}" fill="{fill}"{transform}{attrs(extra)}>{esc(text)}</text>'
        )

    def arrow(self, x1: float, y1: float, x2: float, y2: float, color: str = INK, width: float = 1.6) -> None:
        """A line from (x1, y1) with an arrowhead at (x2, y2)."""
        self.line(x1, y1, x2, y2, stroke=color, stroke_width=width)
        a = math.atan2(y2 - y1, x2 - x1)
        size = 4.0 + 2.5 * width
        p1 = (x2 - size * math.cos(a - 0.4), y2 - size * math.sin(a - 0.4))
        p2 = (x2 - size * math.cos(a + 0.4), y2 - size * math.sin(a + 0.4))
        self.path(f"M{num(x2)},{num(y2)} L{num(p1[0])},{num(p1[1])} L{num(p2[0])},{num(p2[1])} Z", fill=color)

    def dimension(
        self,
        a: tuple[float, float],
        b: tuple[float, float],
        label: str,
        *,
        offset: float = 0.0,
        side: int = 1,
        quantity: str,
        value_mm: str,
        channel: int | None = None,
        size: float = 12,
    ) -> None:
        """A dimension between points a and b, its line `offset` px off them (to the left of a->b for
        side 1), with extension lines, arrowheads at both ends and the label beside its middle. The
        label carries `data-dim` (what it measures), `data-mm` (the number) and `data-channel`."""
        (x1, y1), (x2, y2) = a, b
        length = math.hypot(x2 - x1, y2 - y1)
        ux, uy = (x2 - x1) / length, (y2 - y1) / length
        nx, ny = -uy * side, ux * side  # the side the dimension line lies on
        p1 = (x1 + nx * offset, y1 + ny * offset)
        p2 = (x2 + nx * offset, y2 + ny * offset)
        if offset:
            ext = offset + 4.0 * (1 if offset > 0 else -1)
            self.line(x1, y1, x1 + nx * ext, y1 + ny * ext, stroke=DIM, stroke_width=0.8)
            self.line(x2, y2, x2 + nx * ext, y2 + ny * ext, stroke=DIM, stroke_width=0.8)
        self.line(*p1, *p2, stroke=DIM, stroke_width=1.0)
        for (px, py), (dx, dy) in ((p1, (ux, uy)), (p2, (-ux, -uy))):
            q1 = (px + 7 * dx - 2.6 * dy, py + 7 * dy + 2.6 * dx)
            q2 = (px + 7 * dx + 2.6 * dy, py + 7 * dy - 2.6 * dx)
            self.path(f"M{num(px)},{num(py)} L{num(q1[0])},{num(q1[1])} L{num(q2[0])},{num(q2[1])} Z", fill=DIM)
        mx, my = (p1[0] + p2[0]) / 2, (p1[1] + p2[1]) / 2
        angle = math.degrees(math.atan2(uy, ux))
        if angle >= 90.0 or angle < -90.0:  # keep the text upright (vertical text reads upwards)
            angle += -180.0 if angle > 0 else 180.0
        # The label's centre lies beside the line's middle, on the dimension's side, and its text reads
        # along the line; (dx, dy) is the text's "down", to put its middle (not its baseline) there.
        gap = 0.5 * size + 3.0
        cx, cy = mx + nx * gap, my + ny * gap
        rad = math.radians(angle)
        dx, dy = -math.sin(rad), math.cos(rad)
        extra: dict[str, Any] = {"class": "dim", "data_dim": quantity, "data_mm": value_mm}
        if channel is not None:
            extra["data_channel"] = str(channel)
        self.text(cx + dx * 0.36 * size, cy + dy * 0.36 * size, label, size=size, anchor="middle", rotate=angle,
                  fill=DIM, **extra)  # fmt: skip

    def render(self) -> str:
        head = (
            '<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<svg xmlns="http://www.w3.org/2000/svg" width="{self.width}" height="{self.height}" '
            f'viewBox="0 0 {self.width} {self.height}" font-family="{FONT}">\n'
            f"<title>{esc(self.title)}</title>\n"
            f'<rect x="0" y="0" width="{self.width}" height="{self.height}" fill="#ffffff"/>\n'
        )
        return head + "\n".join(self.parts) + "\n</svg>\n"


def attrs(style: dict[str, Any]) -> str:
    """SVG attributes from keyword arguments (stroke_width -> stroke-width)."""
    return "".join(f' {k.replace("_", "-")}="{esc(str(v))}"' for k, v in style.items())


# --- the box as the config describes it ---


@dataclass(frozen=True)
class Mic:
    channel: int
    wall: str
    along: float  # m, along +y for the x walls and +x for the y walls, 0 at the wall's centre
    height: float  # m above the floor


@dataclass(frozen=True)
class Box:
    length: float
    width: float
    height: float
    mics: tuple[Mic, ...]
    camera: dict[str, Any]

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> Box:
        box = config["box"]
        g = box["geometry"]
        mics = tuple(
            Mic(c, m["wall"], float(m["along"]), float(m["height"])) for c, m in enumerate(box["mics"]["mics"])
        )
        return cls(float(g["length"]), float(g["width"]), float(g["height"]), mics, dict(box["camera"]))

    def half_length(self, wall: str) -> float:
        """Half the wall's length along the floor edge it stands on (W/2 for the x walls)."""
        return self.width / 2 if wall in ("minus_x", "plus_x") else self.length / 2

    def wall_offset(self, wall: str) -> float:
        return {"minus_x": -self.length / 2, "plus_x": self.length / 2, "plus_y": self.width / 2}.get(
            wall, -self.width / 2
        )

    def position(self, mic: Mic) -> tuple[float, float, float]:
        """The mic in the box frame (boombox_core::geometry::Mic::position)."""
        o = self.wall_offset(mic.wall)
        if mic.wall in ("minus_x", "plus_x"):
            return (o, mic.along, mic.height)
        return (mic.along, o, mic.height)

    def unfolded(self, mic: Mic) -> tuple[float, float]:
        """The mic with its wall folded out flat around the floor (Mic::unfolded)."""
        x, y, h = self.position(mic)
        nx, ny = OUTWARD[mic.wall]
        return (x + nx * h, y + ny * h)


def load_config(path: Path | None, boomboxd: Path | None) -> dict[str, Any]:
    """The service config: the file given, else what `boomboxd config` prints (the defaults)."""
    if path is not None:
        return tomllib.loads(Path(path).read_text())
    exe = boomboxd or find_boomboxd()
    done = subprocess.run([str(exe), "config"], capture_output=True, text=True, check=False)
    if done.returncode != 0:
        sys.exit(f"{exe} config failed ({done.returncode}): {done.stderr.strip()}")
    return tomllib.loads(done.stdout)


def find_boomboxd() -> Path:
    if "BOOMBOXD" in os.environ:
        return Path(os.environ["BOOMBOXD"])
    for build in ("release", "debug"):
        exe = ROOT / "target" / build / "boomboxd"
        if exe.is_file():
            return exe
    sys.exit("no boomboxd binary: build it (cargo build --release -p boomboxd) or give --config / BOOMBOXD")


# --- mic_placement.svg ---


def mic_placement(box: Box) -> str:
    L, W, H = box.length * 1000, box.width * 1000, box.height * 1000  # noqa: N806 (the code's names)
    s = min(780.0 / (L + 2 * H), 600.0 / (W + 2 * H))  # px per mm
    left, top = 150.0, 130.0
    ox, oy = left + (H + L / 2) * s, top + (H + W / 2) * s  # the floor's centre

    def p(x: float, y: float) -> tuple[float, float]:
        """Box-frame mm -> px (y up on the page)."""
        return (ox + x * s, oy - y * s)

    svg = Svg(
        int(round(left + (L + 2 * H) * s + 150)),
        int(round(top + (W + 2 * H) * s + 225)),
        "Boombox: microphone placement",
    )
    svg.text(24, 34, "Boombox — where the four contact microphones go", size=20, weight="bold")
    svg.text(
        24,
        58,
        "Top view of the bin's inner floor with its four walls folded out flat (inner faces up). "
        "Drawn to scale; dimensions in mm.",
        size=13,
    )
    svg.text(
        24,
        78,
        "From the code's defaults (boomboxd config: [box.geometry], [box.mics]); "
        "regenerate with python hardware/drawings.py.",
        size=13,
        fill="#555555",
    )

    # Walls, folded out.
    walls = {
        "minus_x": ((-L / 2 - H, -W / 2), (-L / 2, W / 2)),
        "plus_x": ((L / 2, -W / 2), (L / 2 + H, W / 2)),
        "plus_y": ((-L / 2, W / 2), (L / 2, W / 2 + H)),
        "minus_y": ((-L / 2, -W / 2 - H), (L / 2, -W / 2)),
    }
    for (x0, y0), (x1, y1) in walls.values():
        a, b = p(x0, y1), p(x1, y0)
        svg.rect(a[0], a[1], b[0] - a[0], b[1] - a[1], fill=WALL_FILL, stroke=INK, stroke_width=1.2)
    a, b = p(-L / 2, W / 2), p(L / 2, -W / 2)
    svg.rect(a[0], a[1], b[0] - a[0], b[1] - a[1], fill=FLOOR_FILL, stroke=INK, stroke_width=1.2)
    svg.rect(a[0], a[1], b[0] - a[0], b[1] - a[1], fill="none", stroke="#555555", stroke_width=1.6,
             stroke_dasharray="7 4")  # fmt: skip
    fx, fy = p(0, -W / 2 + 14)
    svg.text(fx, fy, "floor (inside)", size=12, anchor="middle", fill="#555555")

    # Wall labels, at each wall's rim (its outer edge once folded out).
    for channel, wall in enumerate(WALLS):
        nx, ny = OUTWARD[wall]
        if wall in ("minus_x", "plus_x"):
            x, y = p(nx * (L / 2 + H - 16), 0)
            rot = -90.0 if wall == "minus_x" else 90.0
            svg.text(x, y, f"channel {channel}", size=18, weight="bold", anchor="middle", rotate=rot)
            x2, y2 = p(nx * (L / 2 + H - 34), 0)
            svg.text(x2, y2, f"wall {wall} ({WALL_PLANE[wall]})", size=12, anchor="middle", rotate=rot)
        else:
            x, y = p(-L / 2 + 8, ny * (W / 2 + H - 16))
            svg.text(x, y + 6, f"channel {channel}", size=18, weight="bold")
            svg.text(x + 110, y + 6, f"wall {wall} ({WALL_PLANE[wall]})", size=12)
    # "rim" and "fold" tags on one wall, to say which edge is which.
    rx, ry = p(L / 2 - 6, W / 2 + H - 6)
    svg.text(rx, ry + 10, "rim", size=11, anchor="end", fill="#555555")
    rx, ry = p(L / 2 - 6, W / 2 + 4)
    svg.text(rx, ry, "fold: wall meets floor", size=11, anchor="end", fill="#555555")

    # Overall dimensions: floor length above the +y wall, floor width left of the -x wall, wall
    # height in the empty corner at (+x, -y).
    svg.dimension(p(-L / 2, W / 2 + H), p(L / 2, W / 2 + H), f"{mm(box.length)} mm  (L, inner length)",
                  offset=22, side=-1, quantity="length", value_mm=mm(box.length), size=13)  # fmt: skip
    svg.dimension(p(-L / 2 - H, -W / 2), p(-L / 2 - H, W / 2), f"{mm(box.width)} mm  (W, inner width)",
                  offset=22, side=-1, quantity="width", value_mm=mm(box.width), size=13)  # fmt: skip
    svg.dimension(p(L / 2, -W / 2), p(L / 2, -W / 2 - H), f"{mm(box.height)} mm  (wall height)",
                  offset=28, side=-1, quantity="height", value_mm=mm(box.height), size=13)  # fmt: skip
    # the same wall height on the +x wall, folded out sideways
    svg.dimension(p(L / 2, W / 2 + 0.0), p(L / 2 + H, W / 2 + 0.0), f"{mm(box.height)} (wall)",
                  offset=10, side=-1, quantity="wall-height", value_mm=mm(box.height), size=11)  # fmt: skip

    # The discs and their dimensions.
    r = DISC_MM / 2
    for mic in box.mics:
        ux, uy = box.unfolded(mic)
        ux, uy = ux * 1000, uy * 1000
        cx, cy = p(ux, uy)
        svg.circle(cx, cy, r * s, fill=BRASS, stroke="#7a5f12", stroke_width=1.0)
        svg.circle(cx, cy, CERAMIC_MM / 2 * s, fill=CERAMIC, stroke="#9b8a55", stroke_width=0.8)
        svg.text(cx, cy + 6, str(mic.channel), size=17, weight="bold", anchor="middle")
        nx, ny = OUTWARD[mic.wall]
        h = mic.height * 1000
        half = box.half_length(mic.wall) * 1000
        along = mic.along * 1000
        offset_label = mm(box.half_length(mic.wall) + mic.along)
        if mic.wall in ("minus_x", "plus_x"):
            fold_x = nx * L / 2
            # height: from the fold line to the disc's centre, beside the disc (towards +y)
            yd = along + r + 9
            svg.dimension(p(fold_x, yd), p(fold_x + nx * h, yd), f"{mm(mic.height)}", offset=0, side=1,
                          quantity="mic-height", value_mm=mm(mic.height), channel=mic.channel)  # fmt: skip
            svg.line(*p(ux, uy), *p(ux, yd + 3), stroke=DIM, stroke_width=0.6, stroke_dasharray="2 2")
            # offset: from the wall's -y end to the disc's centre, outside the disc (towards the rim)
            xd = fold_x + nx * (h + r + 12)
            svg.dimension(p(xd, -half), p(xd, along), f"{offset_label}", offset=0, side=1,
                          quantity="mic-offset", value_mm=offset_label, channel=mic.channel)  # fmt: skip
            svg.line(*p(ux, uy), *p(xd + nx * 3, uy), stroke=DIM, stroke_width=0.6, stroke_dasharray="2 2")
        else:
            fold_y = ny * W / 2
            xd = along + r + 9
            svg.dimension(p(xd, fold_y), p(xd, fold_y + ny * h), f"{mm(mic.height)}", offset=0, side=1,
                          quantity="mic-height", value_mm=mm(mic.height), channel=mic.channel)  # fmt: skip
            svg.line(*p(ux, uy), *p(xd + 3, uy), stroke=DIM, stroke_width=0.6, stroke_dasharray="2 2")
            yd = fold_y + ny * (h + r + 12)
            svg.dimension(p(-half, yd), p(along, yd), f"{offset_label}", offset=0, side=1,
                          quantity="mic-offset", value_mm=offset_label, channel=mic.channel)  # fmt: skip
            svg.line(*p(ux, uy), *p(ux, yd + ny * 3), stroke=DIM, stroke_width=0.6, stroke_dasharray="2 2")

    # The box frame at the floor's centre.
    x0, y0 = p(0, 0)
    arm = 42.0 * s
    svg.arrow(x0, y0, x0 + arm, y0, color="#b00020", width=2.0)
    svg.arrow(x0, y0, x0, y0 - arm, color="#0a7d28", width=2.0)
    svg.circle(x0, y0, 6.5, fill="#ffffff", stroke="#1f3fa0", stroke_width=1.6)
    svg.circle(x0, y0, 2.0, fill="#1f3fa0")
    svg.text(x0 + arm + 4, y0 + 5, "x", size=15, weight="bold", fill="#b00020")
    svg.text(x0 - 5, y0 - arm - 6, "y", size=15, weight="bold", fill="#0a7d28", anchor="middle")
    svg.text(x0 - 10, y0 + 20, "z up (out of the page)", size=11, fill="#1f3fa0", anchor="end")
    svg.text(x0 + 8, y0 + 20, "origin: centre of the floor", size=11, fill="#555555")

    # Legend and the table of positions.
    y = top + (W + 2 * H) * s + 40
    svg.circle(40, y - 5, r * s * 0.7, fill=BRASS, stroke="#7a5f12")
    svg.circle(40, y - 5, CERAMIC_MM / 2 * s * 0.7, fill=CERAMIC, stroke="#9b8a55")
    svg.text(
        62,
        y,
        f"a {num(DISC_MM)} mm piezo disc (drawn to scale): its centre on the mark, on the outside of the wall, "
        "brass side on the wall; the number is its channel.",
        size=12,
    )
    svg.text(
        62,
        y + 18,
        "Heights from the inner floor (mark inside, carry through to the outside). Offsets from the wall's "
        "−x or −y end to the disc's centre (along + half the wall).",
        size=12,
    )
    svg.text(
        62,
        y + 36,
        "Channel c is box channel c: input c+1 of a four-input interface, or the part mapped to c in combine:.",
        size=12,
    )
    ty = y + 70
    cols = (40, 130, 260, 380, 500, 640)
    heads = ("channel", "wall", "along (mm)", "height (mm)", "offset (mm)", "position x, y, z (mm)")
    for cx, head in zip(cols, heads, strict=True):
        svg.text(cx, ty, head, size=12, weight="bold")
    svg.line(36, ty + 6, cols[-1] + 220, ty + 6, stroke=INK, stroke_width=0.8)
    for i, mic in enumerate(box.mics):
        row = ty + 24 + 19 * i
        px, py, pz = box.position(mic)
        cells = (
            str(mic.channel),
            mic.wall,
            mm(mic.along),
            mm(mic.height),
            mm(box.half_length(mic.wall) + mic.along),
            f"{mm(px)}, {mm(py)}, {mm(pz)}",
        )
        for cx, cell in zip(cols, cells, strict=True):
            svg.text(cx, row, cell, size=12)
    return svg.render()


# --- wiring.svg ---


def _disc(svg: Svg, x: float, y: float, r: float = 22.0) -> None:
    svg.circle(x, y, r, fill=BRASS, stroke="#7a5f12", stroke_width=1.2)
    svg.circle(x, y, r * CERAMIC_MM / DISC_MM, fill=CERAMIC, stroke="#9b8a55", stroke_width=1.0)


def _cable(svg: Svg, x1: float, x2: float, y: float) -> None:
    """A shielded cable: the braid (grey, dashed) around the core."""
    svg.line(x1, y, x2, y, stroke="#6b6b6b", stroke_width=9, stroke_linecap="round")
    svg.line(x1, y, x2, y, stroke="#bdbdbd", stroke_width=6.5, stroke_dasharray="3 2")
    svg.line(x1, y, x2, y, stroke="#c0392b", stroke_width=1.6)


def _ts_plug(svg: Svg, x: float, y: float, label: str) -> None:
    """A jack plug seen from the side: sleeve, insulator, tip."""
    svg.rect(x, y - 9, 34, 18, rx=3, fill="#3a3a3a")
    svg.rect(x + 34, y - 5, 30, 10, fill="#b9b9b9", stroke="#555555", stroke_width=0.6)
    svg.rect(x + 64, y - 5, 4, 10, fill="#222222")
    svg.path(f"M{num(x + 68)},{num(y - 5)} L{num(x + 76)},{num(y - 3)} L{num(x + 76)},{num(y + 3)} "
             f"L{num(x + 68)},{num(y + 5)} Z", fill="#d4d4d4", stroke="#555555", stroke_width=0.6)  # fmt: skip
    svg.text(x + 38, y - 12, label, size=11, anchor="middle")


def wiring(box: Box) -> str:
    svg = Svg(1180, 1010, "Boombox: wiring")
    svg.text(24, 34, "Boombox — wiring the four contact microphones", size=20, weight="bold")
    svg.text(
        24,
        58,
        "Channel order is the code's: channel 0 the wall at x = −L/2, 1 at y = +W/2, 2 at x = +L/2, 3 at y = −W/2.",
        size=13,
    )

    # The disc's two connections, large.
    svg.text(24, 96, "Each disc", size=15, weight="bold")
    _disc(svg, 110, 160, 44)
    svg.text(110, 222, "27 mm disc, leads soldered on", size=11, anchor="middle")
    svg.circle(110, 160, 3.5, fill="#c0392b")
    svg.circle(110 + 38, 160 + 14, 3.5, fill="#111111")
    svg.path("M110,160 C140,140 170,140 210,146", fill="none", stroke="#c0392b", stroke_width=2.2)
    svg.path("M148,174 C170,176 185,172 210,166", fill="none", stroke="#111111", stroke_width=2.2)
    svg.text(216, 140, "red lead: ceramic (centre) = signal → cable core → plug tip", size=12)
    svg.text(216, 180, "black lead: brass plate (rim) = ground → cable shield → plug sleeve", size=12)
    svg.text(
        216,
        206,
        "Tie the cable down next to the disc (mic_clamp.scad's clip): the leads must not carry the cable's pull.",
        size=12,
        fill="#555555",
    )

    # A: one four-input interface.
    top = 262
    svg.rect(14, top - 24, 1152, 360, fill="none", stroke="#999999", stroke_width=1.0, rx=6)
    svg.text(30, top, "A. One four-input USB audio interface (one clock: the recommended setup)", size=15,
             weight="bold")  # fmt: skip
    ix, iy, iw = 820, top + 20, 170
    svg.rect(ix, iy, iw, 4 * 70 - 10, fill="#2f3b4c", rx=8)
    svg.text(ix + iw / 2, iy + 22, "audio interface", size=13, anchor="middle", fill="#ffffff", weight="bold")
    svg.text(ix + iw / 2, iy + 40, "inputs set to INST / Hi-Z", size=11, anchor="middle", fill="#dfe6ee")
    svg.text(ix + iw / 2, iy + 4 * 70 - 20, "gain: no clipping", size=11, anchor="middle", fill="#dfe6ee")
    for c in range(4):
        y = iy + 68 + 55 * c
        wall = box.mics[c].wall if c < len(box.mics) else WALLS[c]
        _disc(svg, 60, y, 20)
        svg.text(60, y + 5, str(c), size=14, weight="bold", anchor="middle")
        svg.text(92, y - 12, f"channel {c}: wall {wall}", size=12)
        _cable(svg, 92, 740, y)
        svg.text(400, y - 9, "shielded cable, ≤ 3 m", size=11, anchor="middle", fill="#555555")
        _ts_plug(svg, 744, y, '1/4" TS')
        svg.circle(ix + 18, y, 9, fill="#111111", stroke="#aab4c0", stroke_width=2)
        svg.text(ix + 36, y + 5, f"input {c + 1}", size=13, fill="#ffffff")
    svg.line(ix + iw, iy + 130, ix + iw + 60, iy + 130, stroke="#111111", stroke_width=4)
    svg.text(ix + iw + 6, iy + 122, "USB", size=11)
    svg.rect(ix + iw + 60, iy + 100, 100, 60, fill="#e8e8e8", stroke=INK, rx=4)
    svg.text(ix + iw + 110, iy + 127, "computer", size=12, anchor="middle")
    svg.text(ix + iw + 110, iy + 145, "boomboxd", size=11, anchor="middle", fill="#555555")
    svg.text(30, top + 306, "Each plug: tip = cable core (the disc's ceramic, red lead); sleeve = shield (the brass, "
             "black lead). Mono (TS) plugs: a TRS plug would leave the ring floating.", size=12)  # fmt: skip
    svg.text(30, top + 328, "boomboxd run --source alsa:hw:CARD=NAME   (the interface's name from boomboxd devices; "
             "input 1 is channel 0)", size=12, font_family="DejaVu Sans Mono, monospace")  # fmt: skip

    # B: four dongles on a powered hub.
    top = 660
    svg.rect(14, top - 24, 1152, 360, fill="none", stroke="#999999", stroke_width=1.0, rx=6)
    svg.text(30, top, "B. Alternative: four USB sound dongles on a powered USB hub (four clocks, combined)",
             size=15, weight="bold")  # fmt: skip
    hx, hy = 860, top + 40
    svg.rect(hx, hy, 110, 4 * 55 + 10, fill="#5a5a5a", rx=8)
    svg.text(hx + 55, hy + 22, "powered", size=12, anchor="middle", fill="#ffffff", weight="bold")
    svg.text(hx + 55, hy + 38, "USB hub", size=12, anchor="middle", fill="#ffffff", weight="bold")
    for c in range(4):
        y = top + 70 + 55 * c
        wall = box.mics[c].wall if c < len(box.mics) else WALLS[c]
        _disc(svg, 60, y, 20)
        svg.text(60, y + 5, str(c), size=14, weight="bold", anchor="middle")
        svg.text(92, y - 12, f"channel {c}: wall {wall}", size=12)
        _cable(svg, 92, 570, y)
        _ts_plug(svg, 574, y, "3.5 mm")
        svg.rect(650, y - 16, 120, 32, fill="#d9d9d9", stroke=INK, rx=5)
        svg.text(710, y + 5, f"dongle D{c + 1} (mic in)", size=11, anchor="middle")
        svg.line(770, y, hx, y, stroke="#111111", stroke_width=3)
    svg.line(hx + 110, top + 150, hx + 160, top + 150, stroke="#111111", stroke_width=4)
    svg.rect(hx + 160, top + 120, 100 - 6, 60, fill="#e8e8e8", stroke=INK, rx=4)
    svg.text(hx + 207, top + 147, "computer", size=12, anchor="middle")
    svg.text(hx + 207, top + 165, "boomboxd", size=11, anchor="middle", fill="#555555")
    svg.text(30, top + 290, "boomboxd run --source 'combine:alsa:plughw:CARD=D1=0;alsa:plughw:CARD=D2=1;"
             "alsa:plughw:CARD=D3=2;alsa:plughw:CARD=D4=3'", size=12,
             font_family="DejaVu Sans Mono, monospace")  # fmt: skip
    svg.text(
        30,
        top + 308,
        "Each dongle runs on its own crystal: combine: aligns the parts at the drops (offset and drift per part). "
        "Mic inputs are low-impedance:",
        size=12,
        fill="#555555",
    )
    svg.text(30, top + 324, "expect less bass than on a Hi-Z input (see hardware/README.md).", size=12,
             fill="#555555")  # fmt: skip
    return svg.render()


# --- camera_rig.svg ---


def camera_rig(box: Box) -> str:
    cam = box.camera
    L, W, H = box.length * 1000, box.width * 1000, box.height * 1000  # noqa: N806
    Hc = float(cam["height"]) * 1000  # noqa: N806 (optical centre above the floor)
    s = min(1.0, 470.0 / (Hc + 80))
    svg = Svg(1180, 800, "Boombox: camera rig")
    svg.text(24, 34, "Boombox — the top-down RGB-D camera (for collecting training images)", size=20, weight="bold")
    svg.text(
        24,
        58,
        f"From the code's camera ([box.camera], CameraModel::default()): optical centre {num(Hc)} mm above the "
        f"floor's centre, looking straight down;",
        size=13,
    )
    svg.text(
        24,
        76,
        f"the {cam['width']} x {cam['height_px']} px image is the crop of the floor "
        f"(fx {num(float(cam['fx']))} px, fy {num(float(cam['fy']))} px, cx {num(float(cam['cx']))}, "
        f"cy {num(float(cam['cy']))}). Drawn to scale; mm.",
        size=13,
    )
    floor_y = 130 + (Hc + 60) * s

    def view(x_centre: float, span: float, axis: str, title: str, mount_side: int) -> None:
        """One side view: the bin's section across `span` (its inner size along `axis`), the camera,
        the rays to the floor's edges (the crop) and the mount."""

        def p(u: float, z: float) -> tuple[float, float]:
            return (x_centre + u * s, floor_y - z * s)

        svg.text(x_centre, 110, title, size=15, weight="bold", anchor="middle")
        # table, then the bin (2 mm walls drawn 3 px) and its inner floor
        tx0, ty0 = p(-span / 2 - 150, -4)
        svg.rect(tx0, ty0, (span + 300) * s, 14, fill="#b89b72", stroke="#7b6543")
        svg.text(tx0 + 6, ty0 + 28, "table", size=11, fill="#555555")
        wall = 3.0
        bx0, by0 = p(-span / 2, H)
        bx1, by1 = p(span / 2, 0)
        svg.rect(bx0 - wall, by0, wall, by1 - by0 + wall, fill="#8aa6c1")
        svg.rect(bx1, by0, wall, by1 - by0 + wall, fill="#8aa6c1")
        svg.rect(bx0 - wall, by1, bx1 - bx0 + 2 * wall, wall, fill="#8aa6c1")
        # the rays from the optical centre to the floor's edges: what the image shows
        ox, oy = p(0, Hc)
        fl, fr = p(-span / 2, 0), p(span / 2, 0)
        svg.path(f"M{num(ox)},{num(oy)} L{num(fl[0])},{num(fl[1])} L{num(fr[0])},{num(fr[1])} Z",
                 fill="#f3c742", fill_opacity="0.22", stroke="none")  # fmt: skip
        svg.line(ox, oy, *fl, stroke="#c58b00", stroke_width=1.4)
        svg.line(ox, oy, *fr, stroke="#c58b00", stroke_width=1.4)
        half_angle = math.degrees(math.atan2(span / 2, Hc))
        arc_r = 110.0
        ax, ay = ox + arc_r * math.sin(math.radians(half_angle)), oy + arc_r * math.cos(math.radians(half_angle))
        svg.path(f"M{num(ox)},{num(oy + arc_r)} A{num(arc_r)},{num(arc_r)} 0 0 0 {num(ax)},{num(ay)}",
                 fill="none", stroke="#8a6100", stroke_width=1.0)  # fmt: skip
        svg.text(ax + 6, ay + 4, f"±{num(round(half_angle, 1))}°", size=12, fill="#8a6100")
        # the camera: a body, its lens on the optical centre
        cw, ch = 42.0 * s * 1.6, 26.0 * s * 1.4
        svg.rect(ox - cw / 2, oy - ch - 3, cw, ch, fill="#333333", rx=3)
        svg.rect(ox - 7, oy - 4, 14, 5, fill="#111111")
        svg.circle(ox, oy, 2.5, fill="#f3c742")
        lx = ox - mount_side * (cw / 2 + 8)
        svg.text(lx, oy - ch / 2 + 4, "RGB-D camera", size=12, anchor="start" if mount_side < 0 else "end")
        # the mount: a post beside the bin and an arm over it
        post_u = mount_side * (span / 2 + 90)
        px0, py0 = p(post_u, -4)
        px1, py1 = p(post_u, Hc + 40)
        svg.rect(px0 - 6, py1, 12, py0 - py1, fill="#9aa0a6", stroke="#5f6368")
        svg.rect(px0 - 30, py0 - 6, 60, 8, fill="#5f6368")
        ax0 = min(px0, ox)
        svg.rect(ax0 - 6, py1, abs(px0 - ox) + 12, 10, fill="#9aa0a6", stroke="#5f6368")
        svg.line(ox, py1 + 10, ox, oy - ch - 3, stroke="#5f6368", stroke_width=4)
        svg.text(px0 + mount_side * 14, py1 + 40, "mount", size=12, anchor="start" if mount_side > 0 else "end")
        # dimensions
        svg.dimension(p(0, 0), p(0, Hc), f"{num(Hc)} mm (optical centre above the floor)", offset=0, side=-1,
                      quantity="camera-height", value_mm=num(Hc), size=12)  # fmt: skip
        svg.dimension(p(-span / 2, 0), p(span / 2, 0), f"{num(span)} mm ({axis})", offset=40, side=1,
                      quantity=f"floor-{axis}", value_mm=num(span), size=12)  # fmt: skip
        svg.dimension(p(-mount_side * span / 2, 0), p(-mount_side * span / 2, H), f"{num(H)}",
                      offset=18, side=-mount_side, quantity="wall-height", value_mm=num(H), size=12)  # fmt: skip
        pixels = cam["width"] if axis.endswith("x") else cam["height_px"]
        svg.text(x_centre, floor_y + 82, f"the image spans the floor's {axis.split(',')[0]}: {pixels} px", size=12,
                 anchor="middle", fill="#555555")  # fmt: skip

    view(300, L, "length, x", "side view (x–z): looking along +y", -1)
    view(860, W, "width, y", "end view (y–z): looking along −x", 1)

    y = floor_y + 112
    notes = (
        "The camera is only needed to collect training images (its frames label each drop); "
        "the service runs from the microphones alone.",
        "Measure the height from the bin's inner floor to the camera's optical centre (the data sheet says "
        "how far behind the front cover the depth origin lies).",
        "The camera sees more than the floor: its frames are cropped to the floor, the "
        f"{cam['width']} x {cam['height_px']} image above (pixels are not square: "
        f"{num(L / float(cam['width']))} x {num(W / float(cam['height_px']))} mm at the floor).",
        "Centre it over the floor's centre, image rows along the length (u along +x, v along −y); "
        "a rigid mount: the crop assumes the camera does not move.",
    )
    for i, line in enumerate(notes):
        svg.text(24, y + 19 * i, line, size=12)
    return svg.render()


DRAWINGS = {"mic_placement.svg": mic_placement, "wiring.svg": wiring, "camera_rig.svg": camera_rig}


def draw_all(config: dict[str, Any]) -> dict[str, str]:
    """Each drawing's SVG text, by file name."""
    box = Box.from_config(config)
    return {name: draw(box) for name, draw in DRAWINGS.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", type=Path, default=None, help="a service config TOML (default: boomboxd config)")
    parser.add_argument("--boomboxd", type=Path, default=None, help="the boomboxd binary to ask for its config")
    parser.add_argument("--out", type=Path, default=HERE, help="where to write the SVGs (default: hardware/)")
    args = parser.parse_args(argv)
    config = load_config(args.config, args.boomboxd)
    args.out.mkdir(parents=True, exist_ok=True)
    for name, text in draw_all(config).items():
        (args.out / name).write_text(text, encoding="utf-8", newline="\n")
        print(args.out / name)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
