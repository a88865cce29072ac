"""The half-block renderer on small known images: exact cells (golden), shrinking, growing, odd heights."""

from __future__ import annotations

import numpy as np
import pytest

from cbatui.halfblock import background, fit_size, halfblock_cells, halfblock_mono, halfblock_text, resize

R, G, B, K, W = (255, 0, 0), (0, 255, 0), (0, 0, 255), (0, 0, 0), (255, 255, 255)


def image(rows):
    return np.array(rows, dtype=np.uint8)


def test_golden_cells_of_a_four_by_three_image():
    img = image([[R, G, B],
                 [K, W, K],
                 [W, W, W],
                 [R, R, W]])
    assert halfblock_cells(img, cols=3, rows=2) == [
        [("▀", R, K), ("▀", G, W), ("▀", B, K)],
        [("▀", W, R), ("▀", W, R), (" ", W, W)],  # equal halves: a space on that background
    ]
    text = halfblock_text(img, cols=3, rows=2)
    assert text.plain == "▀▀▀\n▀▀ "
    styles = [(text.plain[s.start:s.end], str(s.style)) for s in text.spans]
    assert styles == [("▀", "#ff0000 on #000000"), ("▀", "#00ff00 on #ffffff"), ("▀", "#0000ff on #000000"),
                      ("▀▀", "#ffffff on #ff0000"), (" ", "on #ffffff")]  # a run of equal cells is one span


def test_golden_shapes_without_colour():
    img = image([[W, K, W],
                 [W, K, W],
                 [W, K, (250, 250, 250)],
                 [K, K, K]])
    assert halfblock_mono(img, cols=3, rows=2) == [" █ ", "▄█▄"]  # the faint grey is background


def test_shrinking_keeps_a_small_thing_and_averages_the_rest():
    img = np.full((8, 8, 3), 255, np.uint8)
    img[5, 6] = R                       # one red pixel
    img[0, 0] = img[0, 1] = (250, 250, 250)  # a faint smudge: too close to the white background to keep
    assert background(img) == W
    cells = halfblock_cells(img, cols=4, rows=2)  # 8x8 pixels in 4x4: blocks of 2x2
    assert cells == [
        [("▀", (253, 253, 253), W), (" ", W, W), (" ", W, W), (" ", W, W)],  # mean of 250, 250, 255, 255
        [(" ", W, W), (" ", W, W), (" ", W, W), ("▀", R, W)],               # the dot keeps its colour
    ]


def test_growing_repeats_pixels_and_an_odd_height_leaves_the_last_background_open():
    assert halfblock_cells(image([[R, B]]), cols=4, rows=1) == [[(" ", R, R), (" ", R, R), (" ", B, B), (" ", B, B)]]
    assert halfblock_cells(image([[R], [G], [B]]), cols=1, rows=2) == [[("▀", R, G)], [("▀", B, None)]]


def test_the_aspect_ratio_is_kept_within_the_space():
    assert fit_size(400, 600, cols=80, rows=14) == (28, 42)    # CartPole at 80x24: the height limits
    assert fit_size(400, 600, cols=30, rows=40) == (20, 30)    # a narrow space: the width limits
    assert fit_size(10, 10, cols=0, rows=5) == (1, 1)
    assert resize(image([[(100, 100, 100), (110, 110, 110)]]), 1, 1).tolist() == [[[105, 105, 105]]]  # the mean
    assert halfblock_cells(np.zeros((6, 6), np.uint8), cols=3, rows=3)[0][0] == (" ", K, K)  # greyscale


@pytest.mark.parametrize("bad", [np.zeros((4, 4, 2)), np.zeros((4,)), np.zeros((0, 3, 3)),
                                 np.array([[["a", "b", "c"]]])])
def test_a_frame_that_is_not_an_image_is_a_value_error(bad):
    with pytest.raises(ValueError, match="rgb frame"):
        halfblock_cells(bad, cols=4, rows=4)
