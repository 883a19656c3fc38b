"""``convex_hull_2d`` (Qhull through scipy) against an independent hull: Andrew's monotone chain, the
hand-written hull locoqp used before, written out here as the oracle. Same vertices, same order
(counter-clockwise from the lexicographically smallest vertex), on random sets and on degenerate ones."""

import numpy as np
import pytest

from locoqp.robots.robot import convex_hull_2d, point_in_convex_polygon


def monotone_chain_hull(pts):
    """Andrew's monotone chain (Andrew 1979): CCW hull, collinear points dropped. Unlike locoqp's old copy it
    drops repeated points first (the old one returned [p, p] for a point given twice)."""
    P = sorted(set(map(tuple, np.asarray(pts, dtype=float))))
    if len(P) <= 2:
        return np.array(P)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in P:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(P):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


@pytest.mark.parametrize("seed", range(20))
def test_hull_equals_monotone_chain_on_random_points(seed):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-0.3, 0.3, size=(rng.integers(3, 40), 2))
    if seed % 4 == 0:  # the controller's case: foot corners, with repeated and interior points
        corners = np.array([[0.1, 0.05], [0.1, -0.05], [-0.1, -0.05], [-0.1, 0.05]])
        pts = np.vstack([corners, corners + [0.0, 0.2], corners[:2], [[0.0, 0.1]]])
    np.testing.assert_array_equal(convex_hull_2d(pts), monotone_chain_hull(pts))


@pytest.mark.parametrize("pts", [
    [[0.0, 0.0]],
    [[0.0, 0.0], [0.0, 0.0]],
    [[0.1, 0.2], [-0.1, 0.0]],
    [[0.0, 0.0], [0.1, 0.1], [0.2, 0.2], [0.3, 0.3]],  # collinear
    [[0.0, 0.0], [0.0, 0.2], [0.0, 0.1]],  # collinear, vertical
    [[0.5, 0.5]] * 5,  # one point repeated
], ids=["one", "one-twice", "two", "collinear", "collinear-vertical", "repeated"])
def test_degenerate_inputs_match_the_monotone_chain_and_contain_no_point(pts):
    hull = convex_hull_2d(np.array(pts))
    np.testing.assert_array_equal(hull, monotone_chain_hull(pts))
    assert len(hull) < 3
    assert not point_in_convex_polygon(np.mean(pts, axis=0), hull)


def test_hull_is_counter_clockwise_and_contains_its_centroid():
    square = np.array([[1.0, 1.0], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.5, 0.5]])
    hull = convex_hull_2d(square)
    np.testing.assert_array_equal(hull, [[0, 0], [1, 0], [1, 1], [0, 1]])
    assert point_in_convex_polygon(np.array([0.5, 0.5]), hull, margin=0.4)
    assert not point_in_convex_polygon(np.array([0.5, 0.5]), hull[::-1], margin=0.0)  # clockwise: no interior
