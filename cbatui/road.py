"""The highway's road as the apps show it: the ASCII road of `wrappers.highway.render_road`, with
the lanes named as everywhere else in the app (LS L C R RS, left to right).

The road's text comes from the env (``env.render()`` in ``ansi`` mode, plain ASCII with lane rows
labelled 0..4); this module only restyles it for the terminal, so the env's golden text and the
recordings stay as they are.

Example:
    >>> from wrappers.highway import RoadView, render_road
    >>> text = "\\n".join(render_road(RoadView(ego_lateral=2.0, cars=((2, 12.5),))))
    >>> print(road_text(text).plain.splitlines()[5][:26])
    C           [@@>      [==]
"""

from __future__ import annotations

from rich.text import Text

__all__ = ["LANE_ROW_LABELS", "road_text"]

#: The lane rows' labels on the road, by lane (the panel and the evaluation use the same names).
LANE_ROW_LABELS = ("LS", "L ", "C ", "R ", "RS")


def road_text(text: str) -> Text:
    """The road's ASCII text as a `rich.text.Text` for the view: the lane rows (lines 1, 3, 5, 7, 9,
    labelled ``0 `` .. ``4 `` by the renderer) labelled `LANE_ROW_LABELS`."""
    lines = text.split("\n")
    for lane, label in enumerate(LANE_ROW_LABELS):
        row = 1 + 2 * lane
        if row < len(lines) and lines[row][:2] in (f"{lane} ", str(lane)):
            lines[row] = label + lines[row][2:]
    return Text("\n".join(lines), no_wrap=True, overflow="crop")
