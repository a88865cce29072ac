"""An ``rgb_array`` frame in the terminal: half-block characters, two pixel rows per character cell.

Each cell is ``▀`` (upper half block) with the top pixel as its foreground colour and the bottom
pixel as its background, so a cell shows two square-ish pixels. The frame is scaled to fit
``cols`` x ``rows`` cells keeping its aspect ratio: shrunk by averaging each block of source
pixels (a thin line blends into its neighbours instead of vanishing), enlarged by repeating
pixels. Pure numpy; `halfblock_text` wraps the cells as Rich ``Text`` (true colour; Rich and
Textual reduce it to what the terminal has).

Example:
    >>> import numpy as np
    >>> img = np.zeros((2, 1, 3), np.uint8); img[0, 0] = (255, 0, 0)   # red above black
    >>> halfblock_cells(img, cols=1, rows=1)
    [[('▀', (255, 0, 0), (0, 0, 0))]]
"""

from __future__ import annotations

import numpy as np

__all__ = ["UPPER_HALF", "fit_size", "resize", "halfblock_cells", "halfblock_text"]

UPPER_HALF = "▀"


def fit_size(height: int, width: int, cols: int, rows: int) -> tuple[int, int]:
    """``(pixel rows, pixel columns)`` of a ``height`` x ``width`` image scaled to fit ``cols`` x
    ``rows`` cells (``2 * rows`` pixel rows), keeping its aspect ratio; at least 1 x 1.

    Example:
        >>> fit_size(400, 600, cols=80, rows=15)    # CartPole's frame in an 80x24 terminal
        (30, 45)
    """
    if min(height, width) < 1 or min(cols, rows) < 1:
        return (1, 1) if min(height, width) >= 1 else (0, 0)
    scale = min(cols / width, 2 * rows / height)
    return max(1, min(2 * rows, int(height * scale))), max(1, min(cols, int(width * scale)))


def _axis(a, n, axis):
    size = a.shape[axis]
    if n == size:
        return a
    if n < size:  # average each block of source pixels
        starts = (np.arange(n) * size) // n
        sums = np.add.reduceat(a, starts, axis=axis)
        counts = np.diff(np.append(starts, size)).astype(np.float64)
        shape = [1] * a.ndim
        shape[axis] = n
        return sums / counts.reshape(shape)
    return np.take(a, (np.arange(n) * size) // n, axis=axis)  # repeat pixels


def _rgb(image) -> np.ndarray:
    a = np.asarray(image)
    if a.ndim == 2:
        a = np.stack([a] * 3, axis=-1)
    if a.ndim != 3 or a.shape[2] not in (3, 4) or a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"an rgb frame must be an array of shape (height, width, 3), got shape {a.shape}")
    if not np.issubdtype(a.dtype, np.number):
        raise ValueError(f"an rgb frame must hold numbers, got dtype {a.dtype}")
    return a[:, :, :3]


def resize(image, height: int, width: int) -> np.ndarray:
    """``image`` (h, w, 3) as a ``height`` x ``width`` uint8 image (block averages when shrinking).

    Example:
        >>> import numpy as np
        >>> resize(np.array([[[0, 0, 0], [255, 255, 255]]], np.uint8), 1, 1).tolist()
        [[[128, 128, 128]]]
    """
    a = _rgb(image).astype(np.float64)
    a = _axis(_axis(a, int(height), 0), int(width), 1)
    return np.clip(np.floor(a + 0.5), 0, 255).astype(np.uint8)


def halfblock_cells(image, cols: int, rows: int) -> list[list[tuple[str, tuple, tuple | None]]]:
    """The frame as rows of ``(char, fg, bg)`` cells fitting ``cols`` x ``rows`` (see the module).

    ``fg`` is the upper pixel's ``(r, g, b)``, ``bg`` the lower one's; with an odd number of pixel
    rows the last row's ``bg`` is None (the terminal's own background).
    """
    a = _rgb(image)
    h, w = fit_size(a.shape[0], a.shape[1], int(cols), int(rows))
    if h == 0:
        return []
    px = resize(a, h, w).tolist()
    out = []
    for y in range(0, h, 2):
        top = px[y]
        bottom = px[y + 1] if y + 1 < h else None
        out.append([(UPPER_HALF, tuple(top[x]), None if bottom is None else tuple(bottom[x])) for x in range(w)])
    return out


def halfblock_text(image, cols: int, rows: int):
    """The frame as Rich ``Text``, one line per cell row, runs of equal colours as one span."""
    from rich.color import Color
    from rich.style import Style
    from rich.text import Text

    styles: dict = {}
    text = Text(no_wrap=True, overflow="crop")
    for i, row in enumerate(halfblock_cells(image, cols, rows)):
        if i:
            text.append("\n")
        run, key = 0, None
        for _, fg, bg in row:
            if (fg, bg) != key and run:
                text.append(UPPER_HALF * run, styles[key])
                run = 0
            key = (fg, bg)
            if key not in styles:
                styles[key] = Style(color=Color.from_rgb(*fg), bgcolor=None if bg is None else Color.from_rgb(*bg))
            run += 1
        if run:
            text.append(UPPER_HALF * run, styles[key])
    return text
