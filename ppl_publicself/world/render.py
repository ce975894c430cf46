"""Pictures of the world: the bird's-eye view, the actor's first-person view, the observer's view.

All three are plain numpy RGB arrays (``uint8``, ``(H, W, 3)``) drawn without a display; the
actor's cone is painted with the same vectorised visibility test the models use, so what you see
is what the model computes.
"""

from __future__ import annotations

import itertools
import os
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from . import geometry
from .config import WorldConfig
from .physics import first_person_image
from .scenario import Scenario

__all__ = ["birds_eye", "actor_view", "observer_view", "frame", "save_gif", "save_png", "COLORS"]

COLORS = {
    "floor": (236, 238, 226),
    "grid": (222, 224, 210),
    "area": (196, 214, 240),
    "area_edge": (70, 110, 190),
    "cone": (255, 214, 90),
    "wall": (60, 60, 66),
    "apple": (214, 40, 48),
    "pear": (150, 190, 30),
    "actor": (40, 80, 200),
    "sky": (205, 225, 245),
    "ground": (214, 204, 180),
    "hidden": (120, 120, 128),
}
_KIND_COLOR = (COLORS["apple"], COLORS["pear"])


def _pixel_centres(config: WorldConfig, scale: int) -> np.ndarray:
    h, w = config.rows * scale, config.cols * scale
    ys = config.rows - (np.arange(h) + 0.5) / scale
    xs = (np.arange(w) + 0.5) / scale
    X, Y = np.meshgrid(xs, ys)
    return np.stack([X, Y], axis=-1)


def _blend(img, mask, color, alpha):
    img[mask] = (1 - alpha) * img[mask] + alpha * np.asarray(color, float)


def _disk(img, pix, centre, radius, color):
    d = np.hypot(pix[..., 0] - centre[0], pix[..., 1] - centre[1])
    img[d <= radius] = color


def _segment_mask(pix, p0, p1, width):
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    d = p1 - p0
    t = np.clip(((pix - p0) @ d) / max(d @ d, 1e-12), 0, 1)
    near = p0 + t[..., None] * d
    return np.hypot(*(pix - near).transpose(2, 0, 1)) <= width


def birds_eye(config: WorldConfig, scenario: Scenario, pose: Sequence[float], *, scale: int = 24,
              memory: Sequence[bool] | None = None, show_cone: bool = True) -> np.ndarray:
    """The whole field seen from above: observer area (blue), actor's cone (yellow), fruits
    (red apples, green pears; a dark ring marks fruits the actor remembers), the actor (blue disk
    with a white heading mark)."""
    pix = _pixel_centres(config, scale)
    img = np.empty(pix.shape[:2] + (3,), float)
    img[:] = COLORS["floor"]
    gx = (np.abs(pix[..., 0] - np.round(pix[..., 0])) < 0.5 / scale) | (np.abs(pix[..., 1] - np.round(pix[..., 1])) < 0.5 / scale)
    img[gx] = COLORS["grid"]
    area = geometry.in_area(pix, config.area_bounds())
    _blend(img, area, COLORS["area"], 0.55)
    x, y, h = (float(v) for v in pose[:3])
    if show_cone:
        cone = geometry.visible(np.array([x, y]), h, pix, config.true_fov, config.view_range, config.wall_array())
        _blend(img, cone, COLORS["cone"], 0.45)
    x0, x1, y0, y1 = config.area_bounds()
    edge = area & ~geometry.in_area(pix, (x0 + 1.5 / scale, x1 - 1.5 / scale, y0 + 1.5 / scale, y1 - 1.5 / scale))
    img[edge] = COLORS["area_edge"]
    for p0, p1 in config.walls:
        img[_segment_mask(pix, p0, p1, 2.0 / scale)] = COLORS["wall"]
    mem = np.zeros(len(scenario.fruits), bool) if memory is None else np.asarray(memory, bool)
    for i, f in enumerate(scenario.fruits):
        if mem[i]:
            _disk(img, pix, f.xy, config.fruit_radius + 2.5 / scale, (30, 30, 30))
        _disk(img, pix, f.xy, config.fruit_radius, _KIND_COLOR[f.kind_index])
    _disk(img, pix, (x, y), config.actor_radius, COLORS["actor"])
    tip = (x + 0.85 * config.actor_radius * np.cos(h), y + 0.85 * config.actor_radius * np.sin(h))
    img[_segment_mask(pix, (x, y), tip, 1.5 / scale)] = (255, 255, 255)
    out = img.astype(np.uint8)
    b = 2
    out = np.pad(out, ((b, b), (b, b), (0, 0)))
    out[:b], out[-b:], out[:, :b], out[:, -b:] = COLORS["wall"], COLORS["wall"], COLORS["wall"], COLORS["wall"]
    return out


def actor_view(config: WorldConfig, scenario: Scenario, pose: Sequence[float], *, height: int = 172,
               col_width: int = 4) -> np.ndarray:
    """The actor's first-person view, drawn from its ray-cast image strip: one column per ray,
    coloured by what the ray hits first, taller when nearer."""
    x, y, h = (float(v) for v in pose[:3])
    segs = np.concatenate([config.border_array(), config.wall_array()], axis=0)
    depth, hit = geometry.cast_rays(np.array([x, y]), h, config.true_fov, config.n_rays, config.view_range,
                                    segs, scenario.fruit_xy(), scenario.fruit_kinds(), config.fruit_radius)
    strip = first_person_image(depth, hit, config.view_range)
    return strip_to_image(strip, height=height, col_width=col_width)


def strip_to_image(strip: np.ndarray, *, height: int = 172, col_width: int = 4) -> np.ndarray:
    """Draw a ``(4, n_rays)`` first-person image strip as a pseudo-3D RGB picture."""
    n = strip.shape[1]
    img = np.empty((height, n * col_width, 3), np.uint8)
    img[: height // 2] = COLORS["sky"]
    img[height // 2:] = COLORS["ground"]
    rows = np.arange(height)[:, None]
    for j in range(n):
        if strip[0, j]:
            color, size = COLORS["apple"], 0.6
        elif strip[1, j]:
            color, size = COLORS["pear"], 0.6
        elif strip[2, j]:
            color, size = COLORS["wall"], 1.0
        else:
            continue
        dist = float(strip[3, j])
        half = size * height * 0.5 / (1.0 + 6.0 * dist)
        lo, hi = height / 2 - half * (2 - size), height / 2 + half * size
        col = ((rows >= lo) & (rows <= hi))[:, 0]
        shade = 1.0 - 0.45 * dist
        img[col, j * col_width:(j + 1) * col_width] = (np.asarray(color) * shade).astype(np.uint8)
    return img


def observer_view(config: WorldConfig, scenario: Scenario, pose: Sequence[float], *, scale: int = 24) -> np.ndarray:
    """What the observer sees: its area only, the fruits in it, and the actor when inside it."""
    x0, x1, y0, y1 = config.area_bounds()
    inside = bool(geometry.in_area(np.array(pose[:2], float), (x0, x1, y0, y1)))
    full = birds_eye(config, scenario, pose if inside else (-100.0, -100.0, 0.0), scale=scale,
                     show_cone=False)
    b = 2
    r_top = b + int(round((config.rows - y1) * scale))
    r_bot = b + int(round((config.rows - y0) * scale))
    c_lo, c_hi = b + int(round(x0 * scale)), b + int(round(x1 * scale))
    return full[r_top:r_bot, c_lo:c_hi].copy()


def _label(img: np.ndarray, text: str, band: int = 16) -> np.ndarray:
    from PIL import Image, ImageDraw

    canvas = Image.new("RGB", (img.shape[1], img.shape[0] + band), (255, 255, 255))
    canvas.paste(Image.fromarray(img), (0, band))
    ImageDraw.Draw(canvas).text((3, 2), text, fill=(20, 20, 20))
    return np.asarray(canvas)


def frame(config: WorldConfig, scenario: Scenario, pose: Sequence[float], *, t: int | None = None,
          memory: Sequence[bool] | None = None, scale: int = 24) -> np.ndarray:
    """Bird's-eye, actor and observer views side by side, labelled, as one RGB array."""
    be = _label(birds_eye(config, scenario, pose, scale=scale, memory=memory),
                "bird's-eye" + ("" if t is None else f"   t = {t}"))
    av = _label(actor_view(config, scenario, pose, height=be.shape[0] - 16), "actor (first person)")
    ov = _label(observer_view(config, scenario, pose, scale=scale), "observer")
    h = max(p.shape[0] for p in (be, av, ov))
    gap = np.full((h, 8, 3), 255, np.uint8)
    parts = []
    for p in (be, av, ov):
        pad = np.full((h - p.shape[0], p.shape[1], 3), 255, np.uint8)
        parts += [np.concatenate([p, pad], axis=0), gap]
    return np.concatenate(parts[:-1], axis=1)


def figure_formats() -> dict[str, str]:
    """The file types a matplotlib figure can be written as: suffix without the dot -> description."""
    from matplotlib.backend_bases import FigureCanvasBase

    return FigureCanvasBase.get_supported_filetypes()


def check_figure_path(path: str | os.PathLike, field: str = "path") -> Path:
    """Refuse a figure path whose suffix names no format matplotlib writes (the suffix picks the format)."""
    from ..errors import InputError

    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    formats = figure_formats()
    if fmt not in formats:
        raise InputError(field, str(path), "the suffix picks the figure's format; use one of "
                         + ", ".join(f".{k}" for k in sorted(formats)) + " (e.g. .png or .pdf)")
    return path


def save_png(img: np.ndarray, path: str | os.PathLike) -> None:
    """Write an RGB array as a PNG (through :mod:`ppl_publicself.output`: atomic, regular files only)."""
    from PIL import Image

    from ..output import output_path

    with output_path(path) as tmp:
        Image.fromarray(img).save(tmp, format="PNG")


def save_figure(fig, path: str | os.PathLike, dpi: int = 110) -> None:
    """Write a matplotlib figure in the format its suffix names (``.png``, ``.pdf``, ``.svg``, ...)
    through :mod:`ppl_publicself.output`, and close it."""
    import matplotlib.pyplot as plt

    from ..output import output_path

    try:
        path = check_figure_path(path)
        with output_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi, format=path.suffix.lower().lstrip("."))
    finally:
        plt.close(fig)


def save_gif(frames: Iterable[np.ndarray], path: str | os.PathLike, fps: float = 6.0) -> None:
    """Write RGB frames as a looping GIF (through :mod:`ppl_publicself.output`).

    ``frames`` may be any iterable, a generator included. The file is streamed: each frame is
    colour-quantised (its own palette of up to 256 colours) and written as it arrives, so memory
    does not grow with the number of frames."""
    from PIL import GifImagePlugin, Image

    from ..output import output_path

    ms = int(round(1000 / fps))
    it = iter(frames)
    try:
        first = next(it)
    except StopIteration:
        raise ValueError("save_gif needs at least one frame") from None
    with output_path(path) as tmp, open(tmp, "wb") as fh:
        for i, f in enumerate(itertools.chain([first], it)):
            im = Image.fromarray(np.ascontiguousarray(f, dtype=np.uint8)).convert("P", palette=Image.Palette.ADAPTIVE)
            if i == 0:
                header, _ = GifImagePlugin.getheader(im, info={"loop": 0, "duration": ms})
                fh.write(b"".join(header))
            elif im.size != size:
                raise ValueError(f"save_gif: frame {i} is {im.size[0]}x{im.size[1]} pixels, frame 0 {size[0]}x{size[1]}")
            size = im.size
            fh.write(b"".join(GifImagePlugin.getdata(im, duration=ms, include_color_table=i > 0)))
        fh.write(b";")  # GIF trailer
