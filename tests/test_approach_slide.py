"""bayesgrasp_core.approach_slide: a grasp closing along the view slides away from the camera as far as the seen front
allows; across the view, or with nothing seen between the fingers, it stays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bayesgrasp_core.approach import HandGeometry
from bayesgrasp_core.approach_slide import ViewSlide, closing_axis_S, slide_from_view

CAMERA_S = np.array([0.8, 0.15, 0.4])  # looks along -x at the grasp point
TABLE_Z = 0.05
GRASP_S = np.array([0.15, 0.15, 0.07])
ALONG_VIEW_YAW = math.pi / 2  # closing axis (sin, -cos) = (1, 0): along x, the view
ACROSS_VIEW_YAW = 0.0  # closing axis (0, -1): across the view


def _front_face(x_front_m: float) -> np.ndarray:
    """Seen points of an object's front face at x = x_front_m (the camera's side), 2 cm tall, 2 cm wide."""
    y, z = np.meshgrid(np.linspace(0.14, 0.16, 9), np.linspace(0.055, 0.075, 9))
    return np.column_stack([np.full(y.size, x_front_m), y.ravel(), z.ravel()])


def test_the_closing_axis_is_the_tcp_y_axis() -> None:
    assert np.allclose(closing_axis_S(0.0), [0.0, -1.0, 0.0]) and np.allclose(closing_axis_S(math.pi / 2), [1, 0, 0])


def test_a_grasp_along_the_view_slides_back_until_the_margin_to_the_seen_front() -> None:
    slide, hand = ViewSlide(margin_m=0.01, max_slide_m=0.05), HandGeometry()
    # the front face 1 cm in front of the grasp point (towards the camera): u = -0.01 along the axis away from it
    x = slide_from_view(_front_face(0.16), GRASP_S, ALONG_VIEW_YAW, CAMERA_S, TABLE_Z, slide, hand)
    expected_m = -0.01 + hand.opening_m / 2 - slide.margin_m  # 2 cm
    assert x[0] == pytest.approx(GRASP_S[0] - expected_m) and x[1:] == pytest.approx(GRASP_S[1:])
    capped = slide_from_view(_front_face(0.16), GRASP_S, ALONG_VIEW_YAW, CAMERA_S, TABLE_Z, ViewSlide(), hand)
    assert capped[0] == pytest.approx(GRASP_S[0] - ViewSlide().max_slide_m)
    # the same face closer to the near finger than the margin: no slide (never towards the camera)
    flush = slide_from_view(_front_face(0.15 + 0.035), GRASP_S, ALONG_VIEW_YAW, CAMERA_S, TABLE_Z, slide, hand)
    assert flush == pytest.approx(GRASP_S)


def test_across_the_view_below_the_table_or_without_points_the_grasp_stays() -> None:
    face = _front_face(0.16)
    assert slide_from_view(face, GRASP_S, ACROSS_VIEW_YAW, CAMERA_S, TABLE_Z) == pytest.approx(GRASP_S)
    table = face.copy()
    table[:, 2] = TABLE_Z + 0.001  # the table's own pixels are not a front
    assert slide_from_view(table, GRASP_S, ALONG_VIEW_YAW, CAMERA_S, TABLE_Z) == pytest.approx(GRASP_S)
    beside = face + np.array([0.0, 0.05, 0.0])  # outside the corridor the fingers close over
    assert slide_from_view(beside, GRASP_S, ALONG_VIEW_YAW, CAMERA_S, TABLE_Z) == pytest.approx(GRASP_S)
    above = np.array([0.8, 0.15, 0.07])  # the camera straight along the closing axis's other sign: same slide
    assert slide_from_view(face, GRASP_S, -ALONG_VIEW_YAW, above, TABLE_Z)[0] < GRASP_S[0]


@pytest.mark.parametrize("bad", [dict(margin_m=-0.01), dict(max_slide_m=-1.0), dict(max_view_angle_rad=2.0)])
def test_a_bad_slide_is_refused_with_its_values(bad: dict) -> None:
    with pytest.raises(ValueError, match="ViewSlide needs"):
        ViewSlide(**bad)
