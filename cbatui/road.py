"""The highway's road as the apps show it: the ASCII road of `wrappers.highway.render_road`, with the
lanes named as everywhere else in the app (LS L C R RS, left to right), each kind of thing in its own
style, and cars cut by the view's edges marked as cut.

The road's text comes from the env (``env.render()`` in ``ansi`` mode: plain ASCII, lane rows
labelled 0..4); this module only restyles it for the terminal, so the env's golden text and the
recordings stay as they are. The styles are the `Road` widget's component classes, coloured in
``app.tcss``; every kind of thing also has its own shape, so the view reads the same under
``NO_COLOR`` (the agent ``[@@>`` in reverse video, ``[**>`` when it touches a car, other cars
``[==]`` in bold, the shoulders dotted).

- a car cut by the left edge shows ``«`` where it is cut (``«=]``), one cut by the right edge ``»``
  (``[=»``): never a stray bracket;
- the last line is the legend in the road's own styles (`LEGEND`; the sensed view's, `SENSED_LEGEND`, or
  `SENSED_AHEAD_LEGEND` with the features ahead);
- the sensed view (`wrappers.highway.sensed_view`) marks a car behind the view as ``<9.5`` (9.5 units
  behind), styled as a car.

Example:
    >>> from wrappers.highway import RoadView, render_road
    >>> text = "\\n".join(render_road(RoadView(ego_lateral=2.0, cars=((2, 12.5), (1, -14.0)))))
    >>> lines = road_text(text).plain.splitlines()
    >>> print(lines[5][:26])
    C           [@@>      [==]
    >>> print(lines[3][:6])
    L «=]
"""

from __future__ import annotations

import re

from rich.style import Style
from rich.text import Text

__all__ = ["LANE_ROW_LABELS", "ROAD_STYLES", "LEGEND", "SENSED_LEGEND", "SENSED_AHEAD_LEGEND", "road_text"]

#: The lane rows' labels on the road, by lane (the panel and the evaluation use the same names).
LANE_ROW_LABELS = ("LS", "L ", "C ", "R ", "RS")
#: The kinds of things on the road, by the `Road` widget's component class that styles them.
ROAD_STYLES = ("road--agent", "road--contact", "road--car", "road--shoulder", "road--line", "road--divider",
               "road--edge", "road--label", "road--ruler")
#: The legend under the road: (text, style) pieces.
LEGEND = (("[@@>", "road--agent"), (" agent  ", "road--ruler"), ("[==]", "road--car"), (" car  ", "road--ruler"),
          ("[**>", "road--contact"), (" contact  ", "road--ruler"), (". .", "road--shoulder"),
          (" shoulder  ", "road--ruler"), ("«=]", "road--car"), (" cut by the edge", "road--ruler"))
#: The legend of the sensed view: what the agent senses, one car per traffic lane.
SENSED_LEGEND = (("sensed: ", "road--ruler"), ("[==]", "road--car"), (" nearest car per lane, noisy  ", "road--ruler"),
                 ("<9.5", "road--car"), (" 9.5 units behind  ", "road--ruler"), ("[**>", "road--contact"),
                 (" contact", "road--ruler"))
#: The sensed view's legend with ``features="ahead"``: the nearest car not wholly behind, so no ``<N``.
SENSED_AHEAD_LEGEND = (("sensed: ", "road--ruler"), ("[==]", "road--car"),
                       (" nearest car ahead per lane, noisy  ", "road--ruler"), ("[**>", "road--contact"),
                       (" contact", "road--ruler"))

_THINGS = re.compile(r"\[@@>|\[\*\*>|\[=+\]|\[=+(?=\[@@>|\[\*\*>)|(?<=\[@@>|\[\*\*>)=*\]|<\d+(?:\.5)?")
_ROW_STYLE = {0: "road--edge", 10: "road--edge", 1: "road--shoulder", 9: "road--shoulder", 2: "road--line",
              8: "road--line", 4: "road--divider", 6: "road--divider"}
#: The columns of a road line's lane label (the renderer's ``0`` .. ``4``, shown as `LANE_ROW_LABELS`).
LABEL_COLUMNS = 2


def _clip_edges(road: str, width: int) -> str:
    """A car cut by the view's left or right edge gets ``«`` / ``»`` where it is cut."""
    chars = list(road)
    if chars and chars[0] in "=]":  # the car's rear is beyond the left edge
        chars[0] = "«"
    if len(chars) == width and chars[-1] in "[=" and "[" in road[-width:]:
        start = road.rfind("[")
        if "]" not in road[start:]:  # the car's front is beyond the right edge
            chars[-1] = "»"
    return "".join(chars)


def road_text(text: str, styles=None, legend=LEGEND) -> Text:
    """The road's ASCII text as a `rich.text.Text`: lanes relabelled `LANE_ROW_LABELS`, cut cars
    marked, each kind of thing styled by ``styles`` (`ROAD_STYLES` name -> a `rich.style.Style`
    or style string; None: unstyled, for tests of the text), and ``legend`` ((text, style) pieces)
    as the last line."""
    styles = dict(styles or {})

    def style(name):
        s = styles.get(name)
        return Style.parse(s) if isinstance(s, str) else s

    lines = text.split("\n")
    width = max((len(line) for line in lines[:11]), default=0) - LABEL_COLUMNS
    out = Text(no_wrap=True, overflow="crop")
    for r, line in enumerate(lines):
        if r:
            out.append("\n")
        if r == len(lines) - 1 and len(lines) >= 13:  # the renderer's legend: ours, in the road's styles
            out.append(" " * LABEL_COLUMNS)
            for piece, name in legend:
                out.append(piece, style(name))
            continue
        label, road = line[:LABEL_COLUMNS], line[LABEL_COLUMNS:]
        if r % 2 == 1 and r < 11:
            lane = r // 2
            if label in (f"{lane} ", str(lane)):
                label = LANE_ROW_LABELS[lane]
            if lane in (1, 2, 3):
                road = _clip_edges(road, width)
        out.append(label, style("road--label"))
        start = len(out)
        out.append(road, style(_ROW_STYLE.get(r, "road--ruler" if r >= 11 else "")))
        for m in _THINGS.finditer(road):
            kind = "road--agent" if m.group() == "[@@>" else "road--contact" if m.group() == "[**>" else "road--car"
            out.stylize(style(kind) or "", start + m.start(), start + m.end())
        if r % 2 == 1 and r < 11:
            for i, ch in enumerate(road):
                if ch in "«»":
                    out.stylize(style("road--car") or "", start + i, start + i + 1)
                    j = i + 1
                    while j < len(road) and road[j] in "=]":
                        j += 1
                    k = i
                    while k > 0 and road[k - 1] in "[=":
                        k -= 1
                    out.stylize(style("road--car") or "", start + k, start + j)
    return out
