"""Task geometry (docs/protocol.md 5.1): the arena polygon test and the arm frames, on hand-made points."""

import numpy as np
import pytest

from octobench.tasks import forage_2arm, forage_4arm
from octobench.tasks.geometry import ARENA_TOLERANCE, arm_frames, inside_polygon

HEXAGON = np.array(forage_2arm().arena)
SQUARE = np.array(forage_4arm().arena)


def test_scenario_polygons_are_the_spec_ones():
    np.testing.assert_array_equal(HEXAGON, [[0, 0], [2, 0], [6, 4], [6, 6], [4, 6], [0, 2]])
    np.testing.assert_array_equal(SQUARE, [[-3, -3], [3, -3], [3, 3], [-3, 3]])


@pytest.mark.parametrize("point", [(1, 1), (3, 3), (5, 5), (0.1, 0.1), (5.9, 4.1), (2.5, 4.4)])
def test_hexagon_inside(point):
    assert inside_polygon(np.array(point, dtype=float), HEXAGON)


@pytest.mark.parametrize("point", [(-0.1, 0), (0, -0.1), (3, 0.5), (1, 4), (6.1, 5), (5, 6.1), (7, 7),
                                   (6, 3.9), (-1, 1), (2.1, 0)])
def test_hexagon_outside(point):
    assert not inside_polygon(np.array(point, dtype=float), HEXAGON)


@pytest.mark.parametrize("point", [(1, 0), (4, 2), (6, 5), (5, 6), (2, 4), (0, 1)])
def test_hexagon_edges_count_as_inside(point):
    assert inside_polygon(np.array(point, dtype=float), HEXAGON)


def test_polygon_vertices_count_as_inside():
    assert inside_polygon(HEXAGON, HEXAGON).all()
    assert inside_polygon(SQUARE, SQUARE).all()


def test_boundary_tolerance():
    # Just outside the edge (0,0)-(2,0) of the hexagon: within the tolerance in, beyond it out.
    assert inside_polygon(np.array([1.0, -0.5 * ARENA_TOLERANCE]), HEXAGON)
    assert not inside_polygon(np.array([1.0, -1e-6]), HEXAGON)
    # Just outside the slanted edge (2,0)-(6,4) (outward normal (1, -1) / sqrt 2).
    assert not inside_polygon(np.array([4.0 + 1e-6, 2.0 - 1e-6]), HEXAGON)
    assert inside_polygon(np.array([4.0 - 1e-6, 2.0 + 1e-6]), HEXAGON)


def test_square():
    inside = [(0, 0), (2.9, -2.9), (-2.999, 2.999)]
    edges = [(3, 0), (0, -3), (-3, 1), (1.5, 3)]
    outside = [(3.01, 0), (0, -3.2), (4, 4), (-3.0001, 0), (3.1, 3.1)]
    assert inside_polygon(np.array(inside, dtype=float), SQUARE).all()
    assert inside_polygon(np.array(edges, dtype=float), SQUARE).all()
    assert not inside_polygon(np.array(outside, dtype=float), SQUARE).any()


def test_batched_shapes_and_unbounded_arena():
    points = np.array([[[0.0, 0.0], [4.0, 4.0], [-1.0, 0.0]],
                       [[2.0, 0.0], [6.0, 6.0], [7.0, 0.0]]])
    out = inside_polygon(points, HEXAGON)
    assert out.shape == (2, 3) and out.dtype == bool
    np.testing.assert_array_equal(out, [[True, True, False], [True, True, False]])
    unbounded = inside_polygon(points * 1e6, None)
    assert unbounded.shape == (2, 3) and unbounded.all()
    assert inside_polygon(np.zeros((0, 2)), SQUARE).shape == (0,)


def test_cardinal_directions_are_exact():
    np.testing.assert_array_equal(forage_4arm().directions, [[1, 0], [0, 1], [-1, 0], [0, -1]])


def test_arm_frames_for_the_four_cardinal_directions():
    directions = forage_4arm().directions
    # world (x, y, z); the head at (x, z) = (0.5, 0.5): relative horizontal offset (1.5, 0.5)
    food = np.array([[[2.0, 0.7, 1.0], [0.5, 0.1, 2.5], [0.5, 0.3, 0.5]]])
    head = np.array([[0.5, 0.5]])
    forward, lateral = arm_frames(food, head, directions)
    assert forward.shape == lateral.shape == (1, 4, 3)
    # lateral is d rotated by +90 degrees: (-d_z, d_x)
    np.testing.assert_allclose(forward[0, :, 0], [1.5, 0.5, -1.5, -0.5])
    np.testing.assert_allclose(lateral[0, :, 0], [0.5, -1.5, -0.5, 1.5])
    # item 1 lies on the +z line ahead of the head: forward 2 for +z, lateral 0 exactly
    np.testing.assert_allclose(forward[0, :, 1], [0.0, 2.0, 0.0, -2.0])
    np.testing.assert_allclose(lateral[0, :, 1], [2.0, 0.0, -2.0, 0.0])
    assert lateral[0, 1, 1] == 0.0
    # item 2 sits at the head's own point: zero in every frame
    assert np.all(forward[0, :, 2] == 0.0) and np.all(lateral[0, :, 2] == 0.0)


def test_arm_frames_batched_over_heads():
    directions = np.array([[1.0, 0.0], [0.0, 1.0]])
    food = np.array([[[1.0, 0.0, 0.0]], [[1.0, 0.0, 0.0]]])
    head = np.array([[0.0, 0.0], [1.0, -2.0]])
    forward, lateral = arm_frames(food, head, directions)
    np.testing.assert_allclose(forward[:, :, 0], [[1.0, 0.0], [0.0, 2.0]])
    np.testing.assert_allclose(lateral[:, :, 0], [[0.0, -1.0], [2.0, 0.0]])
