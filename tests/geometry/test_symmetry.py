"""The step's symmetric views (design §1.2): involutions that commute, and an offset turns
with the points it describes."""

import itertools

import numpy as np

from mcstn.geometry import VIEWS, apply_offset, box_corners, view_offsets, view_points

ALL_VIEWS = list(VIEWS.values())


def test_every_view_is_its_own_inverse_and_the_views_commute():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(50, 3))
    offsets = rng.normal(size=(6, 4))
    for view in ALL_VIEWS:
        np.testing.assert_array_equal(view_points(view_points(points, *view), *view), points)
        np.testing.assert_array_equal(view_offsets(view_offsets(offsets, *view), *view), offsets)
    for a, b in itertools.combinations(ALL_VIEWS, 2):
        ab = view_points(view_points(points, *a), *b)
        np.testing.assert_array_equal(ab, view_points(view_points(points, *b), *a))
    assert view_points(points, False, False) is points  # the identity copies nothing
    np.testing.assert_array_equal(view_points(points, True, True)[:, :2], points[:, :2] * [-1, 1])


def test_an_offset_turns_with_the_box_it_describes():
    # the box at ``offset`` from the origin box, seen in a view, is the box at the viewed offset
    origin = np.array([0.0, 0.0, 0.0, 1.8, 4.2, 1.5, 0.0])
    offset = np.array([0.7, -0.3, 0.1, 0.25])
    for view in ALL_VIEWS:
        seen = view_points(box_corners(apply_offset(origin, offset)), *view)
        moved = box_corners(apply_offset(origin, view_offsets(offset, *view)))
        # the same eight corners (a box is symmetric under its own half turn and mirror)
        order = lambda c: c[np.lexsort(np.round(c, 9).T)]  # noqa: E731
        np.testing.assert_allclose(order(seen), order(moved), atol=1e-9)
