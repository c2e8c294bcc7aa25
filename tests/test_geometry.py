"""Tests for the shared planar helpers (``mdmp_drake.geometry``) and the planner's attempt
ladder."""

import math

import numpy as np
import pytest

import mdmp_drake.geometry as mut
from mdmp_drake.planning import Attempt, Start, attempt_ladder

#: Closed-form values compared to a few ulps of unit-sized inputs.
ATOL = 1e-12


@pytest.mark.parametrize("angle, wrapped", [(0.0, 0.0), (3 * math.pi / 2, -math.pi / 2),
                                            (-3 * math.pi / 2, math.pi / 2),
                                            (7.0, 7.0 - 2 * math.pi), (math.pi, -math.pi)])
def test_wrap_angle(angle, wrapped):
    assert mut.wrap_angle(angle) == pytest.approx(wrapped, abs=ATOL)


def test_rotation_2d_turns_x_into_the_direction_of_theta():
    for theta in (0.0, 0.3, -2.0, math.pi):
        R = mut.rotation_2d(theta)
        np.testing.assert_allclose(R @ [1.0, 0.0], [math.cos(theta), math.sin(theta)],
                                   rtol=0, atol=ATOL)
        np.testing.assert_allclose(R.T @ R, np.eye(2), rtol=0, atol=ATOL)


def test_sagitta():
    # A chord of length r sqrt(3) (half r sqrt(3) / 2) leaves r / 2 to the arc.
    assert mut.sagitta(1.0, math.sqrt(3)) == pytest.approx(0.5, abs=ATOL)
    assert mut.sagitta(0.2, 0.0) == 0.0
    # The diameter and longer chords: the whole radius.
    assert mut.sagitta(0.2, 0.4) == pytest.approx(0.2, abs=ATOL)
    assert mut.sagitta(0.2, 1.0) == pytest.approx(0.2, abs=ATOL)


def test_polygon_distance():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    pts = np.array([[0.5, 0.5], [2.0, 0.5], [2.0, 2.0], [-0.5, 0.0]])
    np.testing.assert_allclose(mut.polygon_distance(square, pts),
                               [0.0, 1.0, math.sqrt(2), 0.5], rtol=0, atol=ATOL)


def test_zero_displacement():
    assert mut.zero_displacement("translate") == [0.0, 0.0]
    assert mut.zero_displacement("rotate") == [0.0]
    assert mut.zero_displacement("fixed") == []


def test_attempt_ladder():
    assert attempt_ladder("snopt") == (
        Attempt("snopt", Start.WARM), Attempt("snopt", Start.COLD),
        Attempt("snopt", Start.STAY), Attempt("ipopt", Start.STAY))
    assert [a.label() for a in attempt_ladder("ipopt")] == [
        "ipopt", "ipopt-cold", "ipopt-stay", "snopt-stay"]
