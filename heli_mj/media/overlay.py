"""The text overlay of a video frame: lines on a dark translucent box, glyphs rasterised once.

:func:`draw_overlay` composites white text (PIL's default font) over a black box of opacity
140/255 in the frame's top-left corner, touching only the box's strip, so its cost does not
grow with the frame. :mod:`heli_mj.media.video` calls it on every frame it renders.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["draw_overlay"]


@functools.lru_cache(maxsize=8)
def _font(size: int) -> Any:
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


class _Glyphs:
    """PIL's default font at one size, each character rasterised once (coverage 0..1, offset, advance).

    A line is laid out by advancing the pen by each character's ``getlength`` (no kerning
    pairs) and placing the cached coverage masks: the same glyphs PIL draws, without
    re-rasterising them every frame (a 2-line overlay: ~1 ms with ``ImageDraw.text``, ~0.1 ms here).
    """

    def __init__(self, size: int) -> None:
        self.size = size
        self._font = _font(size)
        self._cache: dict[str, tuple[NDArray[np.float32], int, int, float]] = {}

    def glyph(self, char: str) -> tuple[NDArray[np.float32], int, int, float]:
        """Coverage mask (rows x cols, 0..1), x and y offset from the pen (px), advance (px)."""
        hit = self._cache.get(char)
        if hit is None:
            mask, (dx, dy) = self._font.getmask2(char, mode="L")
            w, h = mask.size
            cover = (
                np.asarray(mask, dtype=np.float32).reshape(h, w) / 255.0 if w and h else np.zeros((0, 0), np.float32)
            )
            hit = (cover, int(dx), int(dy), float(self._font.getlength(char)))
            self._cache[char] = hit
        return hit

    def width(self, line: str) -> float:
        """Advance of ``line``, px."""
        return sum(self.glyph(c)[3] for c in line)

    def stamp(self, cover: NDArray[np.float32], line: str, x: int, y: int) -> None:
        """Add ``line``'s coverage into ``cover`` (rows x cols) with its top-left pen at ``(x, y)``."""
        pen = float(x)
        rows, cols = cover.shape
        for char in line:
            mask, dx, dy, advance = self.glyph(char)
            x0, y0 = round(pen) + dx, y + dy
            pen += advance
            h, w = mask.shape
            if not (h and w) or x0 >= cols or y0 >= rows or x0 + w <= 0 or y0 + h <= 0:
                continue
            sx, sy = max(0, -x0), max(0, -y0)
            ex, ey = min(w, cols - x0), min(h, rows - y0)
            region = cover[y0 + sy : y0 + ey, x0 + sx : x0 + ex]
            np.maximum(region, mask[sy:ey, sx:ex], out=region)


@functools.lru_cache(maxsize=8)
def _glyphs(size: int) -> _Glyphs:
    return _Glyphs(size)


#: The overlay box's opacity (0..1): black at 140/255.
_BOX_ALPHA = 140 / 255


def draw_overlay(frame: NDArray[np.uint8], lines: list[str]) -> NDArray[np.uint8]:
    """Text lines in the top-left corner on a dark translucent box, drawn into ``frame``.

    White text of ``height // 28`` px (at least 10; PIL's default font, glyphs rasterised
    once per process) on a black box of opacity 140/255, composited over the box's strip
    only, so the cost does not grow with the frame. Returns ``frame``.
    """
    height, width = frame.shape[:2]
    size = max(10, height // 28)
    glyphs = _glyphs(size)
    pad, gap = size // 2, size // 4
    box_w = int(max((glyphs.width(line) for line in lines), default=0)) + 2 * pad
    box_h = pad * 2 + len(lines) * size + (len(lines) - 1) * gap
    rows, cols = min(height, box_h + 1), min(width, box_w + 1)
    cover = np.zeros((rows, cols), dtype=np.float32)
    for i, line in enumerate(lines):
        glyphs.stamp(cover, line, pad, pad + i * (size + gap))
    # Over the box (alpha a) the text (coverage c) makes a layer of colour 255 c and
    # alpha a + (1 - a) c; composited over the frame: out = 255 c A + frame (1 - A).
    alpha = _BOX_ALPHA + (1.0 - _BOX_ALPHA) * cover
    strip = frame[:rows, :cols]
    out = strip * (1.0 - alpha)[..., None] + (255.0 * cover * alpha)[..., None]
    np.copyto(strip, np.rint(out), casting="unsafe")
    return frame
