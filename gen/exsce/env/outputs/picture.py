"""Top view of a plan: SVG and PNG with spaces (named), walls, openings, columns/dividers and a scale bar."""

from __future__ import annotations

import io
import math
from xml.sax.saxutils import escape

import numpy as np
from PIL import Image, ImageDraw

from exsce.env.geometry import Geometry, apply

PX_PER_M = 40.0
MARGIN = 1.0  # m
BACKGROUND = "#d8d8d8"
PALETTE = [BACKGROUND, "#000000", "#ffffff", "#303030", "#4a90d9", "#8b5a2b", "#b0b0b0"]


class _View:
    def __init__(self, geom: Geometry, scale: float) -> None:
        xmin, ymin, _, xmax, ymax, _ = geom.bounds()
        self.x0, self.y1, self.s = xmin - MARGIN, ymax + MARGIN, scale
        self.w = math.ceil((xmax - xmin + 2 * MARGIN) * scale)
        self.h = math.ceil((ymax - ymin + 2 * MARGIN + 1.0) * scale)  # + room for the scale bar

    def px(self, pts: np.ndarray) -> list[tuple[float, float]]:
        return [(float((x - self.x0) * self.s), float((self.y1 - y) * self.s)) for x, y in pts]


def _layers(geom: Geometry) -> list[tuple[str, str, list[np.ndarray]]]:
    frames = {w.name: w for w in geom.walls}
    openings = []
    for o in geom.openings:
        wa = frames[o.walls[0]]
        c = next(c for c in wa.cuts if c.opening == o.name)
        rect = np.array([[c.x0, o.depth[0]], [c.x1, o.depth[0]], [c.x1, o.depth[1]], [c.x0, o.depth[1]]])
        openings.append(("#4a90d9" if o.kind == "window" else "#ffffff", o.name, [apply(wa.world, rect)]))
    return [
        *[("#ffffff", s.name, [s.polygon_world()]) for s in geom.spaces],
        *[("#303030", w.name, [w.footprint()]) for w in geom.walls],
        *openings,
        *[("#8b5a2b" if f.kind == "column" else "#b0b0b0", f.name, [f.polygon_world()]) for f in geom.features],
    ]


def _scale_bar(geom: Geometry) -> float:
    span = geom.bounds()[3] - geom.bounds()[0]
    return max(1.0, 10 ** math.floor(math.log10(max(span / 4, 1e-9))))


def svg_text(geom: Geometry, scale: float = PX_PER_M) -> str:
    """The top view as SVG (1 m = ``scale`` px)."""
    v = _View(geom, scale)
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{v.w}" height="{v.h}" viewBox="0 0 {v.w} {v.h}">']
    out.append(f'<rect width="{v.w}" height="{v.h}" fill="{BACKGROUND}"/>')
    for color, name, polys in _layers(geom):
        for p in polys:
            pts = " ".join(f"{x:.2f},{y:.2f}" for x, y in v.px(p))
            out.append(f'<polygon points="{pts}" fill="{color}"><title>{escape(name)}</title></polygon>')
    for s in geom.spaces:
        (cx, cy) = v.px(np.array([s.polygon_world().mean(axis=0)]))[0]
        out.append(f'<text x="{cx:.2f}" y="{cy:.2f}" font-size="12" text-anchor="middle">{escape(s.name)}</text>')
    bar = _scale_bar(geom)
    y = v.h - 0.5 * scale
    out.append(
        f'<line x1="{scale:.2f}" y1="{y:.2f}" x2="{scale * (1 + bar):.2f}" y2="{y:.2f}" '
        'stroke="#000" stroke-width="3"/>'
    )
    out.append(f'<text x="{scale:.2f}" y="{y - 5:.2f}" font-size="12">{bar:g} m</text>')
    out.append("</svg>")
    return "\n".join(out) + "\n"


def png_image(geom: Geometry, scale: float = PX_PER_M) -> Image.Image:
    """The top view as a Pillow image (same layout as the SVG)."""
    v = _View(geom, scale)
    img = Image.new("P", (v.w, v.h), PALETTE.index(BACKGROUND))  # a palette image: a third of RGB's bytes to encode
    img.putpalette([c for hexc in PALETTE for c in bytes.fromhex(hexc[1:])])
    draw = ImageDraw.Draw(img)
    for color, _, polys in _layers(geom):
        for p in polys:
            draw.polygon(v.px(p), fill=PALETTE.index(color))
    black = PALETTE.index("#000000")
    for s in geom.spaces:
        (cx, cy) = v.px(np.array([s.polygon_world().mean(axis=0)]))[0]
        draw.text((cx, cy), s.name, fill=black, anchor="mm")
    bar = _scale_bar(geom)
    y = v.h - 0.5 * scale
    draw.line([(scale, y), (scale * (1 + bar), y)], fill=black, width=3)
    draw.text((scale, y - 14), f"{bar:g} m", fill=black)
    return img


def files(geom: Geometry) -> dict[str, str | bytes]:
    """``picture/<name>.svg`` and ``picture/<name>.png``."""
    png = io.BytesIO()
    png_image(geom).save(png, format="PNG", compress_level=3)
    return {f"picture/{geom.name}.svg": svg_text(geom), f"picture/{geom.name}.png": png.getvalue()}
