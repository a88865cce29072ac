"""The ASCII road renderer: golden text, lane changes, overlapping cars, limits, bad input."""

from __future__ import annotations

import dataclasses

import pytest

from wrappers.highway import DISTANCE_UNIT_M, VIEW_BEHIND_UNITS, RoadView, render_road

GOLDEN_CENTRE = """\
  ==============================================================================
0 . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . .
  ------------------------------------------------------------------------------
1         [==]
  --  --  --  --  --  --  --  --  --  --  --  --  --  --  --  --  --  --  --  --
2           [@@>      [==]
  --  --  --  --  --  --  --  --  --  --  --  --  --  --  --  --  --  --  --  --
3                                           [==]
  ------------------------------------------------------------------------------
4 . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . .
  ==============================================================================
    |-5       |0        |5        |10       |15       |20       |25       |30
  [@@> agent  [==] car  . . shoulder  ruler: distance units of 2.5 m"""

GOLDEN_CHANGE = """\
  ==============================================================================
0 . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . .
  ------------------------------------------------------------------------------
1 ]
    --  --  --  --  --  --  --  --  --  --  --  --  --  --  --  --  --  --  --
2
    --  --  [**>--  --  --  --  --  --  --  --  --  --  --  --  --  --  --  --
3            [==]               [====]
  ------------------------------------------------------------------------------
4 . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . . .
  ==============================================================================
    |-5       |0        |5        |10       |15       |20       |25       |30
  [@@> agent  [==] car  . . shoulder  ruler: distance units of 2.5 m"""

GOLDEN_NARROW = """\
  ======================================
0 . . . . . [@@>. . . . . . . . . . . .
  --------------------------------------
1           [==]
  --  --  --  --  --  --  --  --  --  --
2
  --  --  --  --  --  --  --  --  --  --
3
  --------------------------------------
4 . . . . . . . . . . . . . . . . . . .
  ======================================
    |-5       |0        |5        |10
  [@@> agent  [==] car  . . shoulder"""


def test_golden_agent_in_the_centre_lane():
    # A car 12.5 m (5 units) ahead sits on the "5" tick; one beside-behind in lane 1; one far right.
    view = RoadView(ego_lateral=2.0, cars=((2, 12.5), (1, -2.5), (3, 40.0)))
    assert "\n".join(render_road(view)) == GOLDEN_CENTRE


def test_golden_lane_change_contact_overlap_and_clipping():
    # Mid-way from lane 2 to 3 (drawn on the divider) touching a car; two lane-3 cars overlap
    # (one block); a lane-1 car mostly off the left edge, one beyond the right edge; markings scroll.
    view = RoadView(
        ego_lateral=2.75,
        cars=((3, 1.0), (3, 25.0), (3, 28.0), (1, -16.0), (1, 95.0)),
        collision=True,
        ego_x=3.7,
    )
    assert "\n".join(render_road(view)) == GOLDEN_CHANGE


def test_golden_narrow_on_the_left_shoulder():
    view = RoadView(ego_lateral=0.0, cars=((1, 0.0),))
    assert "\n".join(render_road(view, width=40)) == GOLDEN_NARROW


@pytest.mark.parametrize(
    "lateral, row",
    [(2.0, 5), (2.25, 6), (2.5, 6), (2.75, 6), (3.0, 7), (1.75, 4), (0.0, 1), (4.0, 9), (3.9, 9)],
)
def test_agent_row_follows_the_lateral_position(lateral, row):
    lines = render_road(RoadView(ego_lateral=lateral))
    assert [r for r, line in enumerate(lines[:11]) if "[@@>" in line] == [row]  # row 12 is the legend


@pytest.mark.parametrize("width", [40, 57, 80, 120])
def test_fits_the_width_and_14_rows(width):
    view = RoadView(ego_lateral=1.0, cars=tuple((lane, dx) for lane in (1, 2, 3) for dx in range(-30, 120, 7)))
    lines = render_road(view, width=width)
    assert len(lines) <= 14
    assert max(len(line) for line in lines) <= width
    assert all(line.isascii() and "\x1b" not in line for line in lines)


def test_the_view_reaches_view_behind_units_behind_the_agent():
    def lane_row(units_behind):  # a car of 2 units centred that far behind, in the lane above the agent
        return render_road(RoadView(ego_lateral=2.0, cars=((1, -units_behind * DISTANCE_UNIT_M),)))[3][2:]

    assert "[==]" in lane_row(VIEW_BEHIND_UNITS - 2.0)
    assert "]" in lane_row(VIEW_BEHIND_UNITS - 0.5)        # its front still in view, cut by the edge
    assert lane_row(VIEW_BEHIND_UNITS + 1.0).strip() == ""  # its front at the edge: nothing drawn


def test_shoulders_look_different_from_traffic_lanes():
    lines = render_road(RoadView(ego_lateral=2.0))
    assert lines[1].startswith("0 . .") and lines[9].startswith("4 . .")
    assert lines[3] == "1" and lines[7] == "3"  # empty traffic lanes are blank
    assert set(lines[2].strip()) == {"-"} and set(lines[4].strip()) == {"-", " "}


def test_pure_function_of_the_view():
    view = RoadView(ego_lateral=3.0, cars=((1, 3.0),), ego_x=17.0)
    assert render_road(view) == render_road(dataclasses.replace(view))
    assert render_road(view) != render_road(dataclasses.replace(view, ego_x=18.0))  # markings scroll


def test_view_is_frozen_and_validated():
    view = RoadView(ego_lateral=2.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        view.ego_lateral = 1.0
    with pytest.raises(ValueError, match="ego_lateral"):
        RoadView(ego_lateral=4.5)
    with pytest.raises(ValueError, match="lane"):
        RoadView(ego_lateral=2.0, cars=((0, 1.0),))
    with pytest.raises(ValueError, match="distance"):
        RoadView(ego_lateral=2.0, cars=((1, float("inf")),))


def test_bad_arguments():
    with pytest.raises(TypeError, match="RoadView"):
        render_road({"ego_lateral": 2.0})
    with pytest.raises(ValueError, match="width"):
        render_road(RoadView(ego_lateral=2.0), width=30)


# -- the sensed view: what the agent senses, one car a traffic lane ------------------------------

def test_the_sensed_view_draws_each_lane_s_observed_car_and_nothing_where_it_reads_25():
    from wrappers.highway import sensed_view

    view = sensed_view([2.0, 4.0, 25.0, -3.0], ego_lateral=2.0, ego_x=7.0)
    assert view.cars == ((1, 4.0 * DISTANCE_UNIT_M), (3, -3.0 * DISTANCE_UNIT_M)) and view.mark_behind
    lines = render_road(view)
    assert lines[3].strip().endswith("[==]") and lines[5].count("[") == 1  # the centre lane: the agent only
    assert "<" not in "".join(lines)  # both cars are in view: no marker
    # the road's own markings and the agent are as on the road view of the same place
    plain = render_road(RoadView(ego_lateral=2.0, ego_x=7.0, cars=view.cars))
    assert lines[:11] == plain[:11]


@pytest.mark.parametrize("units, mark", [(-9.5, "<9.5"), (-9.3, "<9.5"), (-12.0, "<12"), (-25.0, "<25")])
def test_a_sensed_car_wholly_behind_the_view_is_marked_with_its_distance(units, mark):
    from wrappers.highway import sensed_view

    row = render_road(sensed_view([2.0, units, 25.0, 25.0], ego_lateral=2.0))[3]
    assert row[2:].startswith(mark) and "[" not in row and "]" not in row


def test_a_sensed_car_partly_in_view_is_drawn_not_marked():
    from wrappers.highway import sensed_view

    row = render_road(sensed_view([2.0, -VIEW_BEHIND_UNITS + 0.5, 25.0, 25.0], ego_lateral=2.0))[3]
    assert "<" not in row and "]" in row
    # the road view never marks a car behind, however far
    assert "<" not in "".join(render_road(RoadView(ego_lateral=2.0, cars=((1, -20 * DISTANCE_UNIT_M),))))


def test_the_sensed_view_refuses_what_is_not_an_observation():
    from wrappers.highway import sensed_view

    with pytest.raises(ValueError, match=r"observation must be \(lane, d_l, d_c, d_r\)"):
        sensed_view([2.0, 1.0], ego_lateral=2.0)
    with pytest.raises(ValueError, match=r"observation must be \(lane, d_l, d_c, d_r\), finite"):
        sensed_view([2.0, float("nan"), 1.0, 1.0], ego_lateral=2.0)
    with pytest.raises(ValueError, match="ego_lateral"):
        sensed_view([2.0, 1.0, 1.0, 1.0], ego_lateral=7.0)
