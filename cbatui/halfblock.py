"""An ``rgb_array`` frame in the terminal: half-block characters, two pixel rows per character cell.

Each cell is ``▀`` (upper half block) with the top pixel as its foreground colour and the bottom
pixel as its background, so a cell shows two square-ish pixels; a cell whose two pixels are the
same colour is a space on that background (it looks the same, with fewer bytes). The frame is
scaled to fit ``cols`` x ``rows`` cells keeping its aspect ratio, enlarged by repeating pixels, shrunk block by
block: a block of source pixels that holds something clearly unlike the frame's background (its
most common colour) shows the pixel most unlike it, so a thin line or a small object keeps its
colour instead of fading into the background (CartPole's pole, a ball); any other block shows
its mean colour. Pure numpy; `halfblock_text` wraps the cells as Rich ``Text`` (true colour; Rich
and Textual reduce it to what the terminal has). Without colour (``NO_COLOR``), `halfblock_mono`
draws each pixel that stands out from the background as half a block (``▀ ▄ █``), so the shapes
remain (and read in a plain-text capture of the screen).

Example:
    >>> import numpy as np
    >>> img = np.zeros((2, 1, 3), np.uint8); img[0, 0] = (255, 0, 0)   # red above black
    >>> halfblock_cells(img, cols=1, rows=1)
    [[('▀', (255, 0, 0), (0, 0, 0))]]
    >>> halfblock_cells(np.zeros((2, 1, 3), np.uint8), cols=1, rows=1)
    [[(' ', (0, 0, 0), (0, 0, 0))]]
"""

from __future__ import annotations

import numpy as np

__all__ = ["UPPER_HALF", "BLANK", "SALIENT", "fit_size", "background", "resize", "halfblock_cells", "halfblock_text",
           "halfblock_mono"]

UPPER_HALF = "▀"
BLANK = " "
#: How far (the sum of the three channel differences) a pixel must be from the background for its
#: block to show it rather than the block's mean.
SALIENT = 48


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


def _starts(n, size):
    return (np.arange(n) * size) // n


def _mean_axis(a, n, axis):
    size = a.shape[axis]
    if n >= size:
        return np.take(a, (np.arange(n) * size) // n, axis=axis)  # repeat pixels
    starts = _starts(n, size)
    sums = np.add.reduceat(a, starts, axis=axis)
    shape = [1] * a.ndim
    shape[axis] = n
    return sums / np.diff(np.append(starts, size)).astype(np.float64).reshape(shape)


def _max_axis(key, n, axis):
    size = key.shape[axis]
    if n >= size:
        return np.take(key, (np.arange(n) * size) // n, axis=axis)
    return np.maximum.reduceat(key, _starts(n, size), axis=axis)


def background(image) -> tuple:
    """The most common colour of ``image`` (h, w, 3), from every 4th pixel of every 4th row; ties go
    to the smallest packed value.

    Example:
        >>> import numpy as np
        >>> background(np.full((8, 8, 3), 7, np.uint8))
        (7, 7, 7)
    """
    a = _rgb(image)[::4, ::4].astype(np.int64)
    packed = (a[..., 0] << 16) | (a[..., 1] << 8) | a[..., 2]
    values, counts = np.unique(packed.ravel(), return_counts=True)
    v = int(values[int(np.argmax(counts))])
    return (v >> 16) & 255, (v >> 8) & 255, v & 255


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
    """``image`` (h, w, 3) as a ``height`` x ``width`` uint8 image (see the module for how it shrinks).

    Example:
        >>> import numpy as np
        >>> white, grey = [255, 255, 255], [250, 250, 250]
        >>> resize(np.array([[white, white, white, [255, 0, 0]]], np.uint8), 1, 1).tolist()   # a red dot stays red
        [[[255, 0, 0]]]
        >>> resize(np.array([[white, white, grey, grey]], np.uint8), 1, 1).tolist()           # else the mean
        [[[253, 253, 253]]]
    """
    a = _rgb(image)
    a = np.clip(a, 0, 255).astype(np.int64) if not np.issubdtype(a.dtype, np.integer) else a.astype(np.int64)
    height, width = int(height), int(width)
    mean = _mean_axis(_mean_axis(a.astype(np.float64), height, 0), width, 1)
    mean = np.clip(np.floor(mean + 0.5), 0, 255).astype(np.int64)
    if height >= a.shape[0] and width >= a.shape[1]:
        return mean.astype(np.uint8)
    bg = np.array(background(a), dtype=np.int64)
    score = np.abs(a - bg).sum(axis=-1)
    key = (score << 24) | (a[..., 0] << 16) | (a[..., 1] << 8) | a[..., 2]  # the most unlike pixel wins
    best = _max_axis(_max_axis(key, height, 0), width, 1)
    salient = np.stack([(best >> 16) & 255, (best >> 8) & 255, best & 255], axis=-1)
    out = np.where(((best >> 24) > SALIENT)[..., None], salient, mean)
    return out.astype(np.uint8)


def halfblock_cells(image, cols: int, rows: int) -> list[list[tuple[str, tuple, tuple | None]]]:
    """The frame as rows of ``(char, fg, bg)`` cells fitting ``cols`` x ``rows`` (see the module).

    ``fg`` is the upper pixel's ``(r, g, b)``, ``bg`` the lower one's; with an odd number of pixel
    rows the last row's ``bg`` is None (the terminal's own background). ``char`` is `UPPER_HALF`,
    or `BLANK` where ``fg == bg``.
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
        row = []
        for x in range(w):
            fg, bg = tuple(top[x]), None if bottom is None else tuple(bottom[x])
            row.append((BLANK if fg == bg else UPPER_HALF, fg, bg))
        out.append(row)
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
        for char, fg, bg in row:
            if (char, fg, bg) != key and run:
                text.append(key[0] * run, styles[key])
                run = 0
            key = (char, fg, bg)
            if key not in styles:
                styles[key] = Style(color=None if char == BLANK else Color.from_rgb(*fg),
                                    bgcolor=None if bg is None else Color.from_rgb(*bg))
            run += 1
        if run:
            text.append(key[0] * run, styles[key])
    return text


def halfblock_mono(image, cols: int, rows: int) -> list[str]:
    """The frame without colour: each pixel unlike the background (farther than `SALIENT`) is half a
    block, so the shapes remain (``▀`` upper, ``▄`` lower, ``█`` both, space neither).

    Example:
        >>> import numpy as np
        >>> img = np.full((4, 2, 3), 255, np.uint8); img[1:, 0] = 0     # a black bar on white
        >>> halfblock_mono(img, cols=2, rows=2)
        ['▄ ', '█ ']
    """
    a = _rgb(image)
    h, w = fit_size(a.shape[0], a.shape[1], int(cols), int(rows))
    if h == 0:
        return []
    bg = np.array(background(a), dtype=np.int64)
    ink = (np.abs(resize(a, h, w).astype(np.int64) - bg).sum(axis=-1) > SALIENT).tolist()
    chars = {(False, False): " ", (True, False): "▀", (False, True): "▄", (True, True): "█"}
    return ["".join(chars[(ink[y][x], y + 1 < h and ink[y + 1][x])] for x in range(w)) for y in range(0, h, 2)]
